//! The lockstep harness: each control period the host sends the firmware a tick (and any
//! request), the firmware answers through its ports, the virtual SSC-32 turns the servo
//! bytes into pulses, and the plant steps at 1 kHz on those pulses. Nothing runs ahead of
//! anything else.
//!
//! Power-up model: until the board drives a channel, that servo holds the plant's start
//! angle (the arm was left powered there); once driven, the board's pulse is what it sees,
//! and a pulse of 0 makes it limp.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use lynx_firmware::fk::{Pose as FwPose, tool_pose};
use lynx_firmware::ik::IkConfig;
use lynx_firmware::link::{
    Configuration, Decoder, Envelope, MAX_FRAME_LEN, NackReason, Reply, Request, State, Status,
    encode,
};
use lynx_firmware::motion::MotionSpec;
use lynx_firmware::nalgebra::{Matrix3, Vector3};
use lynx_firmware::orientation::rotation_error;
use lynx_firmware::preflight::joints_of;
use lynx_firmware::robot::{Joints, Robot, RobotDescription};
use lynx_firmware::trajectory::{Motion, Sample as RefSample, Trajectory};
use lynx_plant::{DT, PhysicalCalibration, Plant};

use crate::board::VirtualSsc32;
use crate::faults::Injector;
use crate::port::{FirmwareChoice, FirmwarePort, in_process};
use crate::record::{Agreement, CostStats, Outcome, RunRecord, Sample, Summary};
use crate::scenario::{Analysis, Expected, ScalarChoice, Scenario};

/// Largest difference of commanded joints between a board and the in-process firmware that
/// still counts as agreement (rad).
pub const AGREEMENT_LIMIT: f64 = 1e-6;

/// The host side of the link: request ids, tick numbers, framing.
pub struct Host {
    next_id: u16,
    seq: u32,
    decoder: Decoder<MAX_FRAME_LEN>,
    outgoing: Vec<u8>,
    /// Ticks sent.
    pub ticks_sent: u64,
    /// Status replies received.
    pub statuses: u64,
}

impl Default for Host {
    fn default() -> Self {
        Host {
            next_id: 1,
            seq: 0,
            decoder: Decoder::new(),
            outgoing: Vec::new(),
            ticks_sent: 0,
            statuses: 0,
        }
    }
}

impl Host {
    fn push(&mut self, env: &Envelope) -> Result<()> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(env, &mut buf)
            .map_err(|e| anyhow::anyhow!("encoding {:?}: {e}", env.request.kind()))?;
        self.outgoing.extend_from_slice(&buf[..n]);
        Ok(())
    }

    /// Queues a request for the next period; returns its id.
    pub fn request(&mut self, request: Request) -> Result<u16> {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        self.push(&Envelope { id, request })?;
        Ok(id)
    }

    /// Queues a retransmission of request `id` (same id: the firmware answers it again
    /// without acting twice).
    pub fn resend(&mut self, id: u16, request: Request) -> Result<()> {
        self.push(&Envelope { id, request })
    }

    /// Queues the tick of the next period.
    pub fn tick(&mut self, time: f64, feedback: Option<[f32; 5]>) -> Result<()> {
        self.seq += 1;
        self.ticks_sent += 1;
        let time_us = (time * 1e6).round() as u64;
        self.push(&Envelope {
            id: 0,
            request: Request::Tick {
                seq: self.seq,
                time_us,
                feedback,
            },
        })
    }

    /// The bytes queued for the firmware.
    pub fn take(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.outgoing)
    }

    /// Decodes the firmware's bytes.
    pub fn replies(&mut self, bytes: &[u8]) -> Vec<Reply> {
        let mut out = Vec::new();
        self.decoder.push::<Reply>(bytes, |r| {
            if let Ok(r) = r {
                out.push(r);
            }
        });
        self.statuses += out.iter().filter(|r| matches!(r, Reply::Status(_))).count() as u64;
        out
    }

    /// Decodes bytes that are whole frames without touching this host's decoder or counts.
    fn replies_of(mut self, bytes: &[u8]) -> Vec<Reply> {
        self.replies(bytes)
    }

    /// Frames from the firmware that did not decode.
    pub fn link_errors(&self) -> u32 {
        self.decoder.counters().errors()
    }
}

/// The arm being driven: the physical plant, or a perfect kinematic arm.
enum Arm {
    Physical(Box<Plant>),
    Kinematic {
        q: [f64; 5],
        calibration: PhysicalCalibration,
        t: f64,
    },
}

/// One run in progress.
struct Run<'a> {
    scenario: &'a Scenario,
    firmware: FirmwareChoice,
    scalar: ScalarChoice,
    port: Box<dyn FirmwarePort>,
    /// The in-process firmware fed the same bytes, when the firmware runs on a board: what
    /// it answers is compared with the board's every period.
    shadow: Option<(Box<dyn FirmwarePort>, Host)>,
    agreement: Agreement,
    /// What the board reported each period cost, with whether a motion was running.
    costs: Vec<(u32, bool)>,
    host: Host,
    board: VirtualSsc32,
    arm: Arm,
    robot: Robot<f64>,
    start_pulses: [f64; 6],
    driven: [bool; 6],
    period: f64,
    steps_per_period: usize,
    t: f64,
    samples: Vec<Sample>,
    status: Option<Status>,
    last_q: Option<[f64; 5]>,
    contact_names: BTreeMap<String, usize>,
    reference: Option<Motion<f64>>,
    notes: Vec<String>,
    injector: Injector,
    /// Periods run so far.
    periods: u64,
    /// The period in which the first timed fault struck.
    fault_period: Option<u64>,
    /// The period in which it was detected.
    detected_period: Option<u64>,
    reset_done: bool,
    /// Whether a Status arrived this period (a lost one leaves the last, stale).
    fresh_status: bool,
}

fn joints(a: &[f64; 5]) -> Joints<f64> {
    Joints::from_row_slice(a)
}

fn angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    rotation_error(a, b).norm()
}

impl<'a> Run<'a> {
    fn new(scenario: &'a Scenario, firmware: &FirmwareChoice) -> Result<Self> {
        let plant_config = scenario.plant_config();
        let calibration = plant_config.calibration;
        let arm = if scenario.plant.physics {
            Arm::Physical(Box::new(
                Plant::new(&plant_config).context("building the plant")?,
            ))
        } else {
            Arm::Kinematic {
                q: scenario.plant.start,
                calibration,
                t: 0.0,
            }
        };
        let mut start_pulses = [0.0; 6];
        for (i, p) in start_pulses.iter_mut().enumerate().take(5) {
            *p = calibration
                .pulse_of_angle(i, scenario.plant.start[i])
                .unwrap_or(1500.0);
        }
        start_pulses[5] = calibration.pulse_of_opening(plant_config.gripper_start);
        let period = scenario.firmware.control_period;
        let scalar = firmware.scalar(scenario.firmware.scalar);
        let shadow = match firmware {
            FirmwareChoice::InProcess => None,
            FirmwareChoice::Qemu { .. } => Some((in_process(scalar)?, Host::default())),
        };
        Ok(Run {
            scenario,
            firmware: firmware.clone(),
            scalar,
            port: firmware.start(scalar)?,
            shadow,
            agreement: Agreement::default(),
            costs: Vec::new(),
            host: Host::default(),
            board: VirtualSsc32::new(),
            arm,
            robot: Robot::lynx(),
            start_pulses,
            driven: [false; 6],
            period,
            steps_per_period: (period / DT).round() as usize,
            t: 0.0,
            samples: Vec::new(),
            status: None,
            last_q: None,
            contact_names: BTreeMap::new(),
            reference: None,
            notes: Vec::new(),
            injector: Injector::new(&scenario.faults),
            periods: 0,
            fault_period: None,
            detected_period: None,
            reset_done: false,
            fresh_status: false,
        })
    }

    fn measured_q(&self) -> [f64; 5] {
        match &self.arm {
            Arm::Physical(p) => p.joint_angles(),
            Arm::Kinematic { q, .. } => *q,
        }
    }

    fn measured_tool(&self) -> FwPose<f64> {
        match &self.arm {
            Arm::Physical(p) => {
                let pose = p.tool_pose();
                FwPose {
                    rotation: Matrix3::from_fn(|r, c| pose.rotation[r][c]),
                    translation: Vector3::from_row_slice(&pose.translation),
                }
            }
            Arm::Kinematic { q, .. } => tool_pose(&self.robot, &joints(q)),
        }
    }

    /// One control period; returns the replies.
    fn period(&mut self) -> Result<Vec<Reply>> {
        let feedback = self
            .scenario
            .firmware
            .feedback
            .then(|| self.measured_q().map(|x| x as f32));
        if self.injector.resets_now(self.t, self.period) && !self.reset_done {
            // Power cycle: a fresh firmware that knows nothing of the motion.
            self.port = self.firmware.start(self.scalar)?;
            if let Some(shadow) = &mut self.shadow {
                *shadow = (in_process(self.scalar)?, Host::default());
            }
            self.reset_done = true;
            self.notes
                .push(format!("firmware reset at t = {:.2} s", self.t));
        }
        if self.injector.ticking(self.t) {
            self.host.tick(self.t, feedback)?;
        }
        let bytes = self.injector.to_firmware(self.host.take());
        let out = self.port.period(&bytes).with_context(|| {
            format!(
                "firmware period {} ({})",
                self.periods,
                self.port.describe()
            )
        })?;
        if let Some((shadow, shadow_host)) = &mut self.shadow {
            let expected = shadow
                .period(&bytes)
                .context("in-process firmware period")?;
            let board = Host::default().replies_of(&out.host);
            let own = shadow_host.replies(&expected.host);
            self.agreement
                .compare(&board, &own, out.servo == expected.servo);
        }
        let host_bytes = self.injector.to_host(&out.host);
        let replies = self.host.replies(&host_bytes);
        if let Some(cost) = out.cost {
            // The motion's own ticks: an approach to its start is a joint interpolation.
            let running = replies
                .iter()
                .any(|r| matches!(r, Reply::Status(s) if s.state == State::Running && !s.approach));
            self.costs.push((cost, running));
        }
        self.fresh_status = false;
        for r in &replies {
            if let Reply::Status(s) = r {
                self.status = Some(*s);
                self.fresh_status = true;
            }
        }
        let first_contact =
            self.scenario.faults.from_first_contact && !self.contact_names.is_empty();
        if self.fault_period.is_none()
            && (first_contact
                || self
                    .scenario
                    .faults
                    .strikes_at()
                    .is_some_and(|at| self.t >= at))
        {
            self.fault_period = Some(self.periods);
        }
        if self.fault_period.is_some() && self.detected_period.is_none() {
            let faulted = replies.iter().any(|r| {
                matches!(
                    r,
                    Reply::NotExecuted {
                        reason: lynx_firmware::link::NotExecutedReason::Faulted(_),
                        ..
                    }
                ) || matches!(r, Reply::Status(s) if s.last_fault.is_some())
            });
            // After a reset the host sees a firmware that is Idle when it should be running.
            let reset_seen = self.reset_done
                && replies
                    .iter()
                    .any(|r| matches!(r, Reply::Status(s) if s.state == State::Idle));
            if faulted || reset_seen {
                self.detected_period = Some(self.periods);
            }
        }
        // The board answers queries on the servo port's receive line; this firmware sends
        // none, so its replies are dropped here.
        let servo_bytes = self.injector.to_board(&out.servo);
        let _ = self.board.feed(&servo_bytes);
        let mut contacts_this_period = 0usize;
        for _ in 0..self.steps_per_period {
            self.board
                .advance(Duration::from_micros((DT * 1e6).round() as u64));
            let board = self.board.pulses6();
            let mut pulses = [0.0; 6];
            for ch in 0..6 {
                if board[ch] > 0.0 {
                    self.driven[ch] = true;
                }
                pulses[ch] = if self.driven[ch] {
                    board[ch]
                } else {
                    self.start_pulses[ch]
                };
            }
            if let Some(ch) = self.injector.limp(self.t) {
                // Brown-out: that servo gets no pulse.
                pulses[ch] = 0.0;
            }
            match &mut self.arm {
                Arm::Physical(p) => {
                    p.set_pulses(&pulses)
                        .map_err(|e| anyhow::anyhow!("plant pulses: {e}"))?;
                    p.step();
                    if !p.all_finite() {
                        bail!(
                            "the plant produced a non-finite state at t = {:.3} s",
                            p.time()
                        );
                    }
                    let c = p.contacts();
                    if !c.is_empty() {
                        contacts_this_period = contacts_this_period.max(c.len());
                        for k in c {
                            *self
                                .contact_names
                                .entry(format!("{} / {}", k.body_a, k.body_b))
                                .or_insert(0) += 1;
                        }
                    }
                }
                Arm::Kinematic { q, calibration, t } => {
                    for (j, x) in q.iter_mut().enumerate() {
                        if let Some(a) = calibration.angle_of_pulse(j, pulses[j])
                            && pulses[j] > 0.0
                        {
                            *x = a;
                        }
                    }
                    *t += DT;
                }
            }
        }
        self.t += self.period;
        self.periods += 1;
        self.record(contacts_this_period);
        Ok(replies)
    }

    fn record(&mut self, contacts: usize) {
        let Some(s) = self.status else { return };
        let q_measured = self.measured_q();
        let qdot_measured = match self.last_q {
            Some(prev) => std::array::from_fn(|i| (q_measured[i] - prev[i]) / self.period),
            None => [0.0; 5],
        };
        self.last_q = Some(q_measured);
        let tool = self.measured_tool();
        let (clearance, torque) = match &self.arm {
            Arm::Physical(p) => {
                let c = p.clearances().environment.map(|c| c.distance);
                let tq = p.servo_torques();
                (c, [tq[0], tq[1], tq[2], tq[3], tq[4]])
            }
            Arm::Kinematic { .. } => (None, [0.0; 5]),
        };
        let in_motion =
            matches!(s.state, State::Running | State::Done | State::Stopped) && !s.approach;
        let q_cmd = s.q_cmd.map(f64::from);
        let mut tool_ref = None;
        let mut position_error = None;
        let mut orientation_error = None;
        let mut q_ref = None;
        // Against a stale Status (the last one lost on the link) the reference time is wrong.
        if let (true, true, Some(m)) = (in_motion, self.fresh_status, &self.reference) {
            match m.sample(f64::from(s.t)) {
                Ok(RefSample::Cartesian(c)) => {
                    tool_ref = Some([c.position[0], c.position[1], c.position[2]]);
                    position_error = Some((tool.translation - c.position).norm());
                    orientation_error = Some(angle_between(&c.rotation, &tool.rotation));
                    let sample = RefSample::Cartesian(c);
                    if let Ok(q) =
                        joints_of(&self.robot, &sample, &joints(&q_cmd), &IkConfig::default())
                    {
                        q_ref = Some([q[0], q[1], q[2], q[3], q[4]]);
                    }
                }
                Ok(RefSample::Joint(j)) => {
                    let p = tool_pose(&self.robot, &j.q);
                    tool_ref = Some([p.translation[0], p.translation[1], p.translation[2]]);
                    position_error = Some((tool.translation - p.translation).norm());
                    orientation_error = Some(angle_between(&p.rotation, &tool.rotation));
                    q_ref = Some([j.q[0], j.q[1], j.q[2], j.q[3], j.q[4]]);
                }
                Err(_) => {}
            }
        }
        self.samples.push(Sample {
            t: self.t,
            motion_t: f64::from(s.t),
            state: format!("{}{}", s.state, if s.approach { " (approach)" } else { "" }),
            tool_ref,
            tool_measured: [
                tool.translation[0],
                tool.translation[1],
                tool.translation[2],
            ],
            position_error,
            orientation_error,
            q_ref,
            q_cmd,
            q_measured,
            qdot_cmd: s.qdot_cmd.map(f64::from),
            qdot_measured,
            torque,
            slowdown: f64::from(s.slowdown),
            sigma_min: f64::from(s.conditioning),
            clearance,
            contacts,
        });
    }

    /// Sends a request with this period's tick; returns the replies.
    /// Sends a request with this period's tick and resends it (same id) while no Ack or
    /// Nack comes back, up to 8 periods; returns the id and every reply seen.
    fn exchange(&mut self, request: Request) -> Result<(u16, Vec<Reply>)> {
        let id = self.host.request(request.clone())?;
        let mut all = Vec::new();
        for attempt in 0..8 {
            if attempt > 0 {
                self.host.resend(id, request.clone())?;
            }
            let replies = self.period()?;
            let answered = replies
                .iter()
                .any(|r| matches!(r, Reply::Ack { id: i } | Reply::Nack { id: i, .. } if *i == id));
            all.extend(replies);
            if answered {
                break;
            }
        }
        Ok((id, all))
    }
}

/// What happened to one motion.
enum MotionResult {
    Executed,
    Rejected(String),
    Failed(String),
}

fn run_motion(run: &mut Run<'_>, index: usize, spec: &MotionSpec) -> Result<MotionResult> {
    let options = run.scenario.load_options(index);
    let (id, replies) = run.exchange(Request::Load {
        motion: spec.clone(),
        options,
    })?;
    let mut ok = false;
    for r in &replies {
        match r {
            Reply::Ack { id: i } if *i == id => ok = true,
            Reply::Nack { id: i, reason } if *i == id => {
                return Ok(match reason {
                    NackReason::PreflightFailed(f) => {
                        MotionResult::Rejected(format!("motion {index}: {f}"))
                    }
                    other => MotionResult::Failed(format!("motion {index}: load refused: {other}")),
                });
            }
            _ => {}
        }
    }
    if !ok {
        return Ok(MotionResult::Failed(format!(
            "motion {index}: no answer to Load"
        )));
    }
    // The reference, from where the firmware stands now.
    let q_now = run
        .status
        .map(|s| s.q_cmd.map(f64::from))
        .unwrap_or([0.0; 5]);
    let reference = Motion::<f64>::new(spec, &run.robot, &joints(&q_now))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let budget = reference.duration() / f64::from(options.speed_scale)
        * if options.may_slow_down { 10.0 } else { 1.0 }
        + 15.0;
    run.reference = Some(reference);
    let (_, replies) = run.exchange(Request::Start)?;
    if replies.iter().any(|r| matches!(r, Reply::Nack { .. })) {
        return Ok(MotionResult::Failed(format!(
            "motion {index}: Start refused"
        )));
    }
    let limit = (budget / run.period).ceil() as usize;
    for _ in 0..limit {
        let replies = run.period()?;
        if run.detected_period.is_some() && run.reset_done {
            return Ok(MotionResult::Failed(format!(
                "motion {index} lost: the firmware was reset"
            )));
        }
        for r in &replies {
            match r {
                Reply::Executed { id: i } if *i == id => return Ok(MotionResult::Executed),
                Reply::NotExecuted { id: i, reason } if *i == id => {
                    return Ok(MotionResult::Failed(format!(
                        "motion {index} not executed: {reason}"
                    )));
                }
                _ => {}
            }
        }
    }
    Ok(MotionResult::Failed(format!(
        "motion {index} did not finish within {budget:.1} s"
    )))
}

fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

fn max_of(v: impl Iterator<Item = f64>) -> Option<f64> {
    v.fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
}

/// The summary of a scenario the harness could not run at all.
pub fn error_summary(s: &Scenario, error: &str) -> Summary {
    Summary {
        name: s.name.clone(),
        title: s.title.clone(),
        seed_section: s.seed_section.clone(),
        expected: s.expected.outcome(),
        actual: Outcome::Fail,
        passed: false,
        notes: vec![format!("harness error: {error}")],
        sim_time: 0.0,
        wall_time: 0.0,
        position_rms: None,
        position_max: None,
        orientation_max: None,
        min_clearance: None,
        contact_periods: 0,
        limit_excursion: 0.0,
        speed_ratio: 0.0,
        ticks: (0, 0),
        fault: None,
        preflight: None,
        metrics: BTreeMap::new(),
        firmware: String::new(),
        tick_cost: None,
        agreement: None,
        resources: None,
    }
}

/// Runs one scenario to its record, with the firmware in this process.
pub fn run_scenario(scenario: &Scenario) -> Result<RunRecord> {
    run_scenario_with(scenario, &FirmwareChoice::InProcess)
}

/// Runs one scenario to its record with the firmware `firmware`.
pub fn run_scenario_with(scenario: &Scenario, firmware: &FirmwareChoice) -> Result<RunRecord> {
    let started = Instant::now();
    let mut run = Run::new(scenario, firmware)?;
    let robot_desc = RobotDescription::LYNX;
    let configuration = Configuration {
        control_period_us: (scenario.firmware.control_period * 1e6).round() as u32,
        watchdog_ticks: scenario.firmware.watchdog_ticks,
        keep_out: scenario.keep_out(),
    };
    let (cid, replies) = run.exchange(Request::Configure(configuration))?;
    if !replies.contains(&Reply::Ack { id: cid }) {
        bail!("the firmware refused the configuration: {replies:?}");
    }
    let mut rejected = None;
    let mut failures = Vec::new();
    for (i, m) in scenario.motions.iter().enumerate() {
        let spec = m.spec(&robot_desc)?;
        match run_motion(&mut run, i, &spec)? {
            MotionResult::Executed => {}
            MotionResult::Rejected(msg) => {
                rejected = Some(msg);
                break;
            }
            MotionResult::Failed(msg) => {
                failures.push(msg);
                break;
            }
        }
    }
    // Let the arm settle on its last command.
    run.reference = None;
    for _ in 0..(0.1 / run.period).ceil() as usize {
        run.period()?;
    }
    let resources = run
        .port
        .resources()
        .context("asking the board for its resources")?;
    let record = evaluate(
        run,
        rejected,
        failures,
        resources,
        started.elapsed().as_secs_f64(),
    )?;
    Ok(record)
}

fn evaluate(
    mut run: Run<'_>,
    rejected: Option<String>,
    failures: Vec<String>,
    resources: Option<crate::port::Resources>,
    wall: f64,
) -> Result<RunRecord> {
    let s = run.scenario;
    let tol = &s.tolerances;
    let samples = &run.samples;
    let errors: Vec<f64> = samples.iter().filter_map(|x| x.position_error).collect();
    let position_rms = rms(&errors);
    let position_max = max_of(errors.iter().copied());
    let orientation_max = max_of(samples.iter().filter_map(|x| x.orientation_error));
    let min_clearance = samples
        .iter()
        .filter_map(|x| x.clearance)
        .fold(None, |m: Option<f64>, c| Some(m.map_or(c, |m| m.min(c))));
    let contact_periods = samples.iter().filter(|x| x.contacts > 0).count();
    let robot = &run.robot;
    let limit_excursion = samples
        .iter()
        .flat_map(|x| {
            (0..5).map(move |i| {
                (x.q_measured[i] - robot.upper[i])
                    .max(robot.lower[i] - x.q_measured[i])
                    .max(0.0)
            })
        })
        .fold(0.0, f64::max);
    let speed_ratio = samples
        .iter()
        .skip(1)
        .flat_map(|x| (0..5).map(move |i| x.qdot_measured[i].abs() / robot.max_speed[i]))
        .fold(0.0, f64::max);
    let last = run.status;
    let fault = last.and_then(|st| st.last_fault).map(|f| f.to_string());
    let mut notes = std::mem::take(&mut run.notes);
    notes.extend(failures.iter().cloned());
    let mut metrics = BTreeMap::new();
    let mut checks_ok = failures.is_empty() && fault.is_none();
    if let Some(f) = &fault {
        notes.push(format!("fault: {f}"));
    }
    let faults = &s.faults;
    let lossy = faults.host_link_faulty() || faults.reset_at.is_some();
    if run.host.ticks_sent != run.host.statuses && !lossy {
        checks_ok = false;
        notes.push(format!(
            "{} ticks sent, {} answered",
            run.host.ticks_sent, run.host.statuses
        ));
    }
    if run.host.link_errors() > 0 {
        notes.push(format!(
            "{} frames from the firmware did not decode",
            run.host.link_errors()
        ));
    }
    let mut check = |ok: bool, what: String| {
        if !ok {
            checks_ok = false;
            notes.push(what);
        }
    };
    if let (Some(r), Some(m)) = (position_rms, position_max) {
        check(
            r <= tol.position_rms,
            format!(
                "position RMS {:.2} mm > {:.2} mm",
                r * 1e3,
                tol.position_rms * 1e3
            ),
        );
        check(
            m <= tol.position_max,
            format!(
                "position max {:.2} mm > {:.2} mm",
                m * 1e3,
                tol.position_max * 1e3
            ),
        );
    }
    if let Some(o) = orientation_max {
        check(
            o <= tol.orientation_max,
            format!(
                "orientation max {:.4} rad > {:.4} rad",
                o, tol.orientation_max
            ),
        );
    }
    check(
        limit_excursion <= tol.limit_excursion,
        format!("joint limit passed by {:.4} rad", limit_excursion),
    );
    check(
        speed_ratio <= tol.speed_ratio,
        format!("measured joint speed {:.2}x its limit", speed_ratio),
    );
    if let Some(c) = min_clearance {
        check(
            c >= tol.min_clearance,
            format!(
                "clearance {:.1} mm < {:.1} mm",
                c * 1e3,
                tol.min_clearance * 1e3
            ),
        );
    }
    let agreement = run.shadow.is_some().then_some(run.agreement);
    if let Some(a) = &agreement {
        check(
            a.agrees(AGREEMENT_LIMIT),
            format!(
                "the board and the in-process firmware disagree: {}",
                a.describe()
            ),
        );
    }
    if let Some(r) = &resources
        && r.stack_peak >= r.stack_size
    {
        check(
            false,
            format!(
                "the board's stack overflowed its {} bytes (painted stack all used)",
                r.stack_size
            ),
        );
    }
    for (pair, n) in &run.contact_names {
        notes.push(format!("contact {pair} in {n} steps"));
    }
    let mut paths = BTreeMap::new();
    if let Some(a) = &s.analysis {
        analyse(
            a,
            &run,
            &mut metrics,
            &mut paths,
            &mut checks_ok,
            &mut notes,
        )?;
    }
    if faults.describe() != "none" {
        notes.push(format!("faults injected: {}", faults.describe()));
        metrics.insert(
            "board_line_errors".into(),
            run.board.errors().total() as f64,
        );
        metrics.insert(
            "link_frames_dropped_at_host".into(),
            f64::from(run.host.link_errors()),
        );
    }
    let detected_after = match (run.fault_period, run.detected_period) {
        (Some(f), Some(d)) => Some(d.saturating_sub(f)),
        _ => None,
    };
    if let Some(n) = detected_after {
        metrics.insert("fault_detected_after_ticks".into(), n as f64);
    }
    let detected_in_time = match (detected_after, faults.detect_within_ticks) {
        (Some(n), Some(limit)) => n <= limit,
        _ => false,
    };
    let actual = if rejected.is_some() {
        Outcome::PreflightReject
    } else if s.expected == Expected::FaultDetected && detected_in_time {
        // Detected and held: a contact the fault caused before that is reported in notes.
        Outcome::FaultDetected
    } else if contact_periods > 0 {
        Outcome::Collision
    } else if checks_ok {
        Outcome::Pass
    } else {
        Outcome::Fail
    };
    if let Some(r) = &rejected {
        notes.push(r.clone());
    }
    let passed = actual == s.expected.outcome() && (s.expected != Expected::Pass || checks_ok);
    let summary = Summary {
        name: s.name.clone(),
        title: s.title.clone(),
        seed_section: s.seed_section.clone(),
        expected: s.expected.outcome(),
        actual,
        passed,
        notes,
        sim_time: run.t,
        wall_time: wall,
        position_rms,
        position_max,
        orientation_max,
        min_clearance,
        contact_periods,
        limit_excursion,
        speed_ratio,
        ticks: (run.host.ticks_sent, run.host.statuses),
        fault,
        preflight: rejected,
        metrics,
        firmware: format!("{} ({})", run.firmware.name(), run.scalar.name()),
        tick_cost: CostStats::of_running(&run.costs),
        agreement,
        resources,
    };
    Ok(RunRecord {
        summary,
        samples: run.samples,
        paths,
    })
}

fn analyse(
    a: &Analysis,
    run: &Run<'_>,
    metrics: &mut BTreeMap<String, f64>,
    paths: &mut BTreeMap<String, Vec<[f64; 3]>>,
    ok: &mut bool,
    notes: &mut Vec<String>,
) -> Result<()> {
    let samples = &run.samples;
    let robot = &run.robot;
    match *a {
        Analysis::SingleJointTwist {
            joint,
            max_angle_deg,
        } => {
            // Measured twist between consecutive periods, against J's column at the
            // measured configuration: angles of the linear and angular parts.
            let mut worst_v: f64 = 0.0;
            let mut worst_w: f64 = 0.0;
            let moving: Vec<&Sample> = samples
                .iter()
                .filter(|x| x.state.starts_with("Running") && x.tool_ref.is_some())
                .collect();
            let mut counted = 0;
            // Central differences over four periods, J at the middle sample: the servos'
            // 50 Hz staircase excites a ~25 Hz ripple that a one-period difference would see.
            for win in moving.windows(5).skip(5) {
                let (p0, p1, p2) = (&win[0], &win[2], &win[4]);
                let dt2 = 4.0 * run.period;
                let v = (Vector3::from_row_slice(&p2.tool_measured)
                    - Vector3::from_row_slice(&p0.tool_measured))
                    / dt2;
                let r0 = tool_pose(robot, &joints(&p0.q_measured)).rotation;
                let r2 = tool_pose(robot, &joints(&p2.q_measured)).rotation;
                let w = rotation_error(&r2, &r0) / dt2;
                let j = lynx_firmware::jacobian::jacobian(robot, &joints(&p1.q_measured));
                let col = j.column(joint - 1);
                let (jv, jw) = (
                    Vector3::new(col[0], col[1], col[2]),
                    Vector3::new(col[3], col[4], col[5]),
                );
                if w.norm() < 0.05 {
                    continue;
                }
                counted += 1;
                let ang = |a: &Vector3<f64>, b: &Vector3<f64>| {
                    (a.dot(b) / (a.norm() * b.norm()))
                        .clamp(-1.0, 1.0)
                        .acos()
                        .to_degrees()
                };
                if jv.norm() > 1e-3 && v.norm() > 1e-4 {
                    worst_v = worst_v.max(ang(&v, &jv));
                }
                worst_w = worst_w.max(ang(&w, &jw));
            }
            metrics.insert("twist_angle_v_deg".into(), worst_v);
            metrics.insert("twist_angle_omega_deg".into(), worst_w);
            metrics.insert("twist_samples".into(), counted as f64);
            if counted == 0 || worst_v > max_angle_deg || worst_w > max_angle_deg {
                *ok = false;
                notes.push(format!(
                    "measured twist of joint {joint} off its Jacobian column by {worst_v:.2} deg (v), {worst_w:.2} deg (omega) over {counted} samples; limit {max_angle_deg} deg"
                ));
            }
        }
        Analysis::KinematicClosedLoop { rate } => {
            let q0 = joints(&run.scenario.plant.start);
            let period = std::f64::consts::TAU / rate.abs().max(1e-6);
            let n = 400;
            let mut path = Vec::with_capacity(n + 1);
            for k in 0..=n {
                let t = period * k as f64 / n as f64;
                let q = q0 + Joints::repeat(rate * t);
                let p = tool_pose(robot, &q).translation;
                path.push([p[0], p[1], p[2]]);
            }
            let closure =
                (Vector3::from_row_slice(&path[n]) - Vector3::from_row_slice(&path[0])).norm();
            metrics.insert("closed_loop_period_s".into(), period);
            metrics.insert("closed_loop_gap_m".into(), closure);
            paths.insert(
                format!("limits ignored, {rate} rad/s on every joint (kinematics only)"),
                path,
            );
            if closure > 1e-9 {
                *ok = false;
                notes.push(format!(
                    "the kinematic loop does not close: gap {closure:.3e} m"
                ));
            }
            // Where the run itself stopped: the first joint at its limit.
            if let Some(last) = samples.iter().rev().find(|x| x.state.starts_with("Done")) {
                let q = last.q_cmd;
                let (j, d) = (0..5)
                    .map(|i| {
                        (
                            i,
                            (q[i] - robot.upper[i])
                                .abs()
                                .min((q[i] - robot.lower[i]).abs()),
                        )
                    })
                    .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b });
                metrics.insert("stop_joint".into(), (j + 1) as f64);
                metrics.insert("stop_joint_distance_to_limit_rad".into(), d);
                metrics.insert("stop_time_s".into(), last.motion_t);
            }
        }
        Analysis::Singularity { max_speed_ratio } => {
            // Cartesian commands only: joint-space ones (approaches) report no sigma.
            let moving: Vec<&Sample> = samples
                .iter()
                .filter(|x| {
                    x.state.starts_with("Running") && x.tool_ref.is_some() && x.sigma_min > 0.0
                })
                .collect();
            let (mut min_sigma, mut min_slow, mut at) = (f64::INFINITY, f64::INFINITY, None);
            for x in &moving {
                if x.sigma_min < min_sigma {
                    min_sigma = x.sigma_min;
                    at = Some(x.q_cmd);
                }
                min_slow = min_slow.min(x.slowdown);
            }
            let speed = moving
                .iter()
                .flat_map(|x| (0..5).map(move |i| x.qdot_cmd[i].abs() / robot.max_speed[i]))
                .fold(0.0, f64::max);
            metrics.insert("min_sigma".into(), min_sigma);
            metrics.insert("min_slowdown".into(), min_slow);
            metrics.insert("max_commanded_speed_ratio".into(), speed);
            if let Some(q) = at {
                let an =
                    lynx_firmware::singularity::analyse(robot, &joints(&q), &Default::default());
                metrics.insert("rank_at_min_sigma".into(), an.rank as f64);
                notes.push(format!(
                    "closest to singular: sigma_min {min_sigma:.4}, rank {}, kind {}",
                    an.rank,
                    an.kind.name()
                ));
            }
            if speed > max_speed_ratio {
                *ok = false;
                notes.push(format!(
                    "commanded joint speed {speed:.2}x its limit > {max_speed_ratio}"
                ));
            }
        }
        Analysis::Smoothness { center, radius } => {
            let moving: Vec<&Sample> = samples
                .iter()
                .filter(|x| x.state.starts_with("Running") && !x.state.contains("approach"))
                .collect();
            let mut acc = Vec::new();
            for w in moving.windows(3) {
                let p = |s: &Sample| Vector3::from_row_slice(&s.tool_measured);
                let a = (p(w[2]) - 2.0 * p(w[1]) + p(w[0])) / (run.period * run.period);
                acc.push(a.norm());
            }
            let c = Vector3::from_row_slice(&center);
            let overshoot = moving
                .iter()
                .map(|s| (Vector3::from_row_slice(&s.tool_measured) - c).norm() - radius)
                .fold(0.0, f64::max);
            metrics.insert(
                "tool_accel_max".into(),
                max_of(acc.iter().copied()).unwrap_or(0.0),
            );
            metrics.insert("tool_accel_rms".into(), rms(&acc).unwrap_or(0.0));
            metrics.insert("overshoot_m".into(), overshoot);
        }
    }
    Ok(())
}
