//! The lockstep run: each control period the host sends the firmware a tick (and any
//! request), the firmware answers through its port, the virtual SSC-32 turns the servo
//! bytes into pulses, and the arm steps at 1 kHz on those pulses. Nothing runs ahead of
//! anything else. What the run saw is a [`RunLog`]; the judge turns it into a verdict.
//!
//! Power-up model: until the board drives a channel, that servo holds the plant's start
//! angle (the arm was left powered there); once driven, the board's pulse is what it sees,
//! and a pulse of 0 makes it limp.

mod exchange;
mod period;
pub mod wording;

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use lynx_firmware::link::{Configuration, Reply, Request, Status};
use lynx_firmware::robot::RobotDescription;
use lynx_firmware::servo::Calibration;
use lynx_plant::{Arm, Clearance, DT, IdealArm, Plant};

use crate::bench::arm_calibration::ArmCalibration;
use crate::bench::fault_injector::{FaultInjector, FaultSchedule};
use crate::bench::firmware_port::{FirmwarePort, Resources};
use crate::bench::host::Host;
use crate::bench::one_line_port::LineStatistics;
use crate::bench::ssc32::VirtualSsc32;
use crate::record::{Agreement, Sample};
use crate::scenario::Scenario;
use crate::scenario::contact_pair::ContactPair;

use exchange::MotionResult;

/// Everything a run observed, in the order it happened: the judge's only input besides the
/// scenario.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// One sample per control period with a Status.
    pub samples: Vec<Sample>,
    /// What the board reported each period cost, with whether the motion itself ran.
    pub costs: Vec<(u32, bool)>,
    /// The same by phase (wire in, control, wire out, other).
    pub phase_costs: Vec<([u32; 4], bool)>,
    /// Ticks the host sent.
    pub ticks_sent: u64,
    /// Status replies the host received.
    pub statuses: u64,
    /// Frames from the firmware that did not decode.
    pub link_errors: u32,
    /// Lines the virtual SSC-32 could not parse.
    pub board_line_errors: u64,
    /// The smallest clearance to the environment over the run, with its pair.
    pub closest: Option<Clearance>,
    /// The smallest clearance between the arm's own links not joined by a joint.
    pub closest_self: Option<Clearance>,
    /// Contact pairs and the steps they touched in: the arm's collisions.
    pub contacts: BTreeMap<ContactPair, usize>,
    /// A part's contacts with the fingers, the table, obstacles or other parts, and their
    /// steps: not the arm's collisions (the judge tells handling from a part astray).
    pub part_contacts: BTreeMap<ContactPair, usize>,
    /// What happened on the way (resets...).
    pub notes: Vec<String>,
    /// The preflight's refusal, when the firmware refused a motion.
    pub rejected: Option<String>,
    /// A motion that did not run to its end, and why.
    pub failures: Vec<String>,
    /// The joints commanded when each motion was loaded (its start, for joint motions).
    pub motion_starts: Vec<[f64; 5]>,
    /// Memory the board used.
    pub resources: Option<Resources>,
    /// The board against the in-process firmware, when a board ran.
    pub agreement: Option<Agreement>,
    /// What the serial line to the board did, when the board is behind one.
    pub line: Option<LineStatistics>,
    /// The last Status.
    pub last_status: Option<Status>,
    /// The period in which the first timed fault struck.
    pub fault_period: Option<u64>,
    /// The period in which the host saw it detected.
    pub detected_period: Option<u64>,
    /// Control period (s).
    pub period: f64,
    /// Simulated time (s).
    pub sim_time: f64,
    /// Wall time of the run (s).
    pub wall_time: f64,
    /// The firmware that ran, for reports: "in-process (f64)".
    pub firmware: String,
}

/// One run in progress.
pub(crate) struct Run<'a> {
    scenario: &'a Scenario,
    port: Box<dyn FirmwarePort>,
    schedule: FaultSchedule,
    host: Host,
    board: VirtualSsc32,
    arm: Box<dyn Arm>,
    start_pulses: [f64; 6],
    driven: [bool; 6],
    steps_per_period: usize,
    t: f64,
    periods: u64,
    status: Option<Status>,
    /// Whether a Status arrived this period (a lost one leaves the last, stale).
    fresh_status: bool,
    last_q: Option<[f64; 5]>,
    /// The motion running, for the samples.
    motion: Option<usize>,
    reset_done: bool,
    log: RunLog,
}

impl<'a> Run<'a> {
    fn new(
        scenario: &'a Scenario,
        port: Box<dyn FirmwarePort>,
        firmware: String,
        arm: Option<&ArmCalibration>,
    ) -> Result<Self> {
        let mut plant_config = scenario.plant_config();
        if let Some(a) = arm {
            plant_config.calibration = a.physical;
        }
        let calibration = plant_config.calibration;
        let arm: Box<dyn Arm> = if scenario.plant.physics {
            Box::new(Plant::new(&plant_config).context("building the plant")?)
        } else {
            Box::new(IdealArm::new(&plant_config).context("building the ideal arm")?)
        };
        let mut start_pulses = [0.0; 6];
        for (i, p) in start_pulses.iter_mut().enumerate().take(5) {
            *p = calibration
                .pulse_of_angle(i, scenario.plant.start[i])
                .unwrap_or(1500.0);
        }
        start_pulses[5] = calibration.pulse_of_opening(plant_config.gripper_start);
        let period = scenario.firmware.control_period;
        Ok(Run {
            scenario,
            port: Box::new(FaultInjector::new(port, &scenario.faults)),
            schedule: FaultSchedule::new(&scenario.faults),
            host: Host::default(),
            board: VirtualSsc32::new(),
            arm,
            start_pulses,
            driven: [false; 6],
            steps_per_period: (period / DT).round() as usize,
            t: 0.0,
            periods: 0,
            status: None,
            fresh_status: false,
            last_q: None,
            motion: None,
            reset_done: false,
            log: RunLog {
                period,
                firmware,
                ..RunLog::default()
            },
        })
    }

    fn period_length(&self) -> f64 {
        self.log.period
    }

    /// Ends the run: what the host and the board counted, the board's memory.
    fn finish(mut self, started: Instant) -> Result<RunLog> {
        self.log.resources = self
            .port
            .resources()
            .context("asking the board for its resources")?;
        self.log.agreement = self.port.agreement();
        self.log.line = self.port.line_statistics();
        self.log.ticks_sent = self.host.ticks_sent;
        self.log.statuses = self.host.statuses;
        self.log.link_errors = self.host.link_errors();
        self.log.board_line_errors = self.board.errors().total();
        self.log.last_status = self.status;
        self.log.sim_time = self.t;
        self.log.wall_time = started.elapsed().as_secs_f64();
        Ok(self.log)
    }
}

/// Runs one scenario with the firmware behind `port` (at power-up) and returns what the run
/// saw; `firmware` names it in reports.
pub fn observe(
    scenario: &Scenario,
    port: Box<dyn FirmwarePort>,
    firmware: String,
) -> Result<RunLog> {
    observe_arm(scenario, port, firmware, None)
}

/// Like [`observe`], on an arm of its own calibration when `arm` is given: the firmware is
/// told it (`SetCalibration`) and the plant's servos have it.
pub fn observe_arm(
    scenario: &Scenario,
    port: Box<dyn FirmwarePort>,
    firmware: String,
    arm: Option<&ArmCalibration>,
) -> Result<RunLog> {
    let started = Instant::now();
    let mut run = Run::new(scenario, port, firmware, arm)?;
    let configuration = Configuration {
        control_period_us: (scenario.firmware.control_period * 1e6).round() as u32,
        watchdog_ticks: scenario.firmware.watchdog_ticks,
        keep_out: scenario.keep_out(),
        gravity: scenario.gravity_model(),
    };
    let (cid, replies) = run.exchange(Request::Configure(configuration))?;
    if !replies.contains(&Reply::Ack { id: cid }) {
        bail!("the firmware refused the configuration: {replies:?}");
    }
    // The servos' holding figures go with the calibration when the firmware compensates.
    let told = arm.map(|a| a.firmware);
    let told = match (scenario.firmware.sag_compensation, told) {
        (true, told) => Some(scenario.believed_calibration(&told.unwrap_or(Calibration::LEGEND))),
        (false, told) => told,
    };
    if let Some(cal) = told {
        let (id, replies) = run.exchange(Request::SetCalibration(cal))?;
        if !replies.contains(&Reply::Ack { id }) {
            bail!("the firmware refused the calibration: {replies:?}");
        }
    }
    let robot = RobotDescription::LYNX;
    for (i, m) in scenario.motions.iter().enumerate() {
        let spec = m.spec(&robot)?;
        match run.run_motion(i, &spec)? {
            MotionResult::Executed => {}
            MotionResult::Rejected(msg) => {
                run.log.rejected = Some(msg);
                break;
            }
            MotionResult::Failed(msg) => {
                run.log.failures.push(msg);
                break;
            }
        }
    }
    // Let the arm settle on its last command.
    run.motion = None;
    for _ in 0..(0.1 / run.period_length()).ceil() as usize {
        run.period()?;
    }
    run.finish(started)
}
