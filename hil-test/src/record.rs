//! What a scenario run leaves behind: the time series sampled every control period and the
//! summary, in SI units (m, rad, s). The harness fills these; the report writes them.

use std::collections::BTreeMap;

use lynx_firmware::link::{Reply, State, Status};
use lynx_plant::PartState;
use serde::{Deserialize, Serialize};

use crate::bench::one_line_port::LineStatistics;

/// Memory a board's firmware used, as the board measured it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Resources {
    /// Most stack bytes in use at any time since boot (painted stack).
    pub stack_peak: u32,
    /// Bytes reserved for the stack.
    pub stack_size: u32,
    /// Statics in RAM (`.data + .bss + .uninit` of the image).
    #[serde(default)]
    pub static_ram: u64,
    /// Flash the image takes (`.vector_table + .text + .rodata + .data`).
    #[serde(default)]
    pub flash: u64,
}

impl Resources {
    /// RAM in use at the stack's high-water mark: statics plus the deepest stack.
    pub fn ram_peak(&self) -> u64 {
        self.static_ram + u64::from(self.stack_peak)
    }
}

/// The firmware's state as its Status reported it, with whether it was approaching the
/// motion's start (a joint interpolation before the motion itself).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FirmwareState {
    /// The state.
    pub state: State,
    /// True while the firmware moves to the motion's start.
    pub approach: bool,
}

impl FirmwareState {
    /// True while the motion itself runs (not its approach).
    pub fn in_motion(self) -> bool {
        self.state == State::Running && !self.approach
    }

    /// True once the motion ran to its end.
    pub fn done(self) -> bool {
        self.state == State::Done
    }
}

impl std::fmt::Display for FirmwareState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.state)?;
        if self.approach {
            f.write_str(" (approach)")?;
        }
        Ok(())
    }
}

/// One control period of a run, as recorded at the end of the period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Harness time since the start of the run (s).
    pub t: f64,
    /// The firmware's motion time (s), from its Status (0 during an approach).
    pub motion_t: f64,
    /// The firmware's state.
    pub state: FirmwareState,
    /// The scenario's motion this period belongs to, while one runs or just ended.
    pub motion: Option<usize>,
    /// Reference tool point in frame 0 at the firmware's motion time (m), for Cartesian motions.
    pub tool_ref: Option<[f64; 3]>,
    /// Tool point measured in the plant, frame 0 (m).
    pub tool_measured: [f64; 3],
    /// Tool rotation measured in the plant, frame 0 (rows).
    pub tool_rotation: [[f64; 3]; 3],
    /// |tool_measured - tool_ref| (m).
    pub position_error: Option<f64>,
    /// Angle between reference and measured tool rotations (rad).
    pub orientation_error: Option<f64>,
    /// Reference joints (IK of the reference), rad.
    pub q_ref: Option<[f64; 5]>,
    /// Joints the firmware commanded (rad), from its Status.
    pub q_cmd: [f64; 5],
    /// Joints measured in the plant (rad).
    pub q_measured: [f64; 5],
    /// Commanded joint rates (rad/s).
    pub qdot_cmd: [f64; 5],
    /// Measured joint rates (finite differences, rad/s).
    pub qdot_measured: [f64; 5],
    /// Servo torques computed by the plant (N m).
    pub torque: [f64; 5],
    /// Time scale the firmware applied (1 = full speed).
    pub slowdown: f64,
    /// Smallest singular value of J the firmware reported.
    pub sigma_min: f64,
    /// Smallest clearance robot-environment (m), when measured this period.
    pub clearance: Option<f64>,
    /// Number of real contacts (penetration) this period.
    pub contacts: usize,
    /// Measured gripper opening (m).
    #[serde(default)]
    pub gripper_opening: f64,
    /// Where the contacts were, world frame (m): those of the period's step with the most.
    #[serde(default)]
    pub contact_points: Vec<[f64; 3]>,
    /// The closest points of [`Sample::clearance`] (robot side first), world frame (m).
    #[serde(default)]
    pub clearance_points: Option<[[f64; 3]; 2]>,
    /// The loose parts at the end of the period, world frame, and whether each is held.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<PartState>,
}

/// The expected or actual outcome of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Ran to its end within the tolerances, no contact, no limit exceeded.
    Pass,
    /// Refused by the firmware's preflight before moving.
    PreflightReject,
    /// A contact was reported in the plant.
    Collision,
    /// An injected fault was detected in time and the arm held.
    FaultDetected,
    /// A part the fingers held slipped out of them before it was let go.
    PartDropped,
    /// A part let go ended tipped over or below its place target.
    PartFell,
    /// The run missed a tolerance or a check.
    Fail,
}

impl Outcome {
    /// The name used in scenario files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Pass => "pass",
            Outcome::PreflightReject => "preflight_reject",
            Outcome::Collision => "collision",
            Outcome::FaultDetected => "fault_detected",
            Outcome::PartDropped => "part_dropped",
            Outcome::PartFell => "part_fell",
            Outcome::Fail => "fail",
        }
    }
}

/// Figures of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name (file stem).
    pub name: String,
    /// One-line description.
    pub title: String,
    /// Which part of the seed it reproduces (e.g. "4.5.1").
    pub seed_section: String,
    /// What the scenario expects.
    pub expected: Outcome,
    /// What happened.
    pub actual: Outcome,
    /// True when actual == expected and every check passed.
    pub passed: bool,
    /// Why it did not pass, or notes (preflight message, fault...).
    pub notes: Vec<String>,
    /// Simulated time (s).
    pub sim_time: f64,
    /// Wall time of the run (s).
    pub wall_time: f64,
    /// Tool position error RMS over the motion (m).
    pub position_rms: Option<f64>,
    /// Tool position error max over the motion (m).
    pub position_max: Option<f64>,
    /// Orientation error max (rad).
    pub orientation_max: Option<f64>,
    /// Smallest clearance robot-environment (m).
    pub min_clearance: Option<f64>,
    /// Periods with at least one real contact.
    pub contact_periods: usize,
    /// Largest excursion of a measured joint beyond its limit (rad, 0 = none).
    pub limit_excursion: f64,
    /// Largest measured joint speed over its limit, as a ratio (<= 1 is within).
    pub speed_ratio: f64,
    /// Ticks sent and Status replies received.
    pub ticks: (u64, u64),
    /// The firmware's fault, if one latched.
    pub fault: Option<String>,
    /// The faults the bench injected, described (`None` when none).
    #[serde(default)]
    pub faults_injected: Option<String>,
    /// The preflight refusal, if any.
    pub preflight: Option<String>,
    /// Scenario-specific figures (e.g. "angle_deg_joint3", "stop_joint", "stop_time").
    pub metrics: BTreeMap<String, f64>,
    /// Which firmware ran, and its scalar (e.g. "in-process (f64)", "qemu-m4f (f32)").
    #[serde(default)]
    pub firmware: String,
    /// Instructions per control tick while a motion ran (approaches to its start left out),
    /// as the board measured them.
    #[serde(default)]
    pub tick_cost: Option<CostStats>,
    /// How the board's answers compared with the in-process firmware's, when on a board.
    #[serde(default)]
    pub agreement: Option<Agreement>,
    /// Memory the board's firmware used.
    #[serde(default)]
    pub resources: Option<Resources>,
    /// What the serial line to the board did (requests sent again, spoilt frames).
    #[serde(default)]
    pub line: Option<LineStatistics>,
}

/// Minimum, median and maximum of a cost over the ticks that ran a motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CostStats {
    /// Ticks measured.
    pub ticks: usize,
    /// Cheapest tick.
    pub min: u32,
    /// Median tick (the lower middle for an even count).
    pub median: u32,
    /// Dearest tick.
    pub max: u32,
    /// The same ticks by phase, when the board measured them.
    #[serde(default)]
    pub phases: Option<PhaseStats>,
}

/// Median and maximum of each phase of a tick (wire in, control, wire out, other), over
/// the ticks that ran a motion; each phase on its own (the medians come from different
/// ticks, so they need not sum to the median tick).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PhaseStats {
    /// Median of each phase.
    pub median: [u32; 4],
    /// Maximum of each phase.
    pub max: [u32; 4],
}

impl PhaseStats {
    /// The statistics of the phase costs flagged as running a motion; `None` when there
    /// are none.
    pub fn of_running(costs: &[([u32; 4], bool)]) -> Option<PhaseStats> {
        let running: Vec<[u32; 4]> = costs.iter().filter(|c| c.1).map(|c| c.0).collect();
        if running.is_empty() {
            return None;
        }
        let stat = |i: usize| {
            let mut v: Vec<u32> = running.iter().map(|p| p[i]).collect();
            v.sort_unstable();
            (v[(v.len() - 1) / 2], v[v.len() - 1])
        };
        let s: [(u32, u32); 4] = core::array::from_fn(stat);
        Some(PhaseStats {
            median: s.map(|x| x.0),
            max: s.map(|x| x.1),
        })
    }
}

impl CostStats {
    /// The statistics of the costs flagged as running a motion; `None` when there are none.
    pub fn of_running(costs: &[(u32, bool)]) -> Option<CostStats> {
        CostStats::of(costs.iter().filter(|c| c.1).map(|c| c.0).collect())
    }

    /// The statistics of `costs`, whatever ticks they are; `None` when there are none.
    pub fn of(mut v: Vec<u32>) -> Option<CostStats> {
        v.sort_unstable();
        Some(CostStats {
            ticks: v.len(),
            min: *v.first()?,
            median: v[(v.len() - 1) / 2],
            max: *v.last()?,
            phases: None,
        })
    }

    /// The same statistics with the phases of the same ticks.
    pub fn with_phases(self, phases: &[([u32; 4], bool)]) -> CostStats {
        CostStats {
            phases: PhaseStats::of_running(phases),
            ..self
        }
    }
}

/// A board's answers against the in-process firmware's, period by period.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Agreement {
    /// Periods compared.
    pub periods: u64,
    /// Largest difference of a commanded joint between the two Status replies (rad).
    pub q_cmd_max: f64,
    /// Periods whose servo bytes differed.
    pub servo_mismatches: u64,
    /// Periods whose replies differed in anything but the commanded joints and tick cost.
    pub reply_mismatches: u64,
}

impl Agreement {
    /// Compares one period: the board's replies, the in-process ones, and whether the
    /// servo bytes were the same.
    pub fn compare(&mut self, board: &[Reply], own: &[Reply], servo_same: bool) {
        self.periods += 1;
        if !servo_same {
            self.servo_mismatches += 1;
        }
        let mut same = board.len() == own.len();
        for (b, o) in board.iter().zip(own) {
            match (b, o) {
                (Reply::Status(b), Reply::Status(o)) => {
                    for (x, y) in b.q_cmd.iter().zip(&o.q_cmd) {
                        self.q_cmd_max = self.q_cmd_max.max(f64::from((x - y).abs()));
                    }
                    let b = Status {
                        tick_cost: 0,
                        q_cmd: o.q_cmd,
                        ..*b
                    };
                    same &= same_status(&b, o);
                }
                _ => same &= b == o,
            }
        }
        if !same {
            self.reply_mismatches += 1;
        }
    }

    /// True when the commanded joints agree within `limit` and nothing else differed.
    pub fn agrees(&self, limit: f64) -> bool {
        self.q_cmd_max <= limit && self.servo_mismatches == 0 && self.reply_mismatches == 0
    }

    /// One line for reports.
    pub fn describe(&self) -> String {
        format!(
            "{} periods, commanded joints within {:.1e} rad, {} servo and {} reply mismatches",
            self.periods, self.q_cmd_max, self.servo_mismatches, self.reply_mismatches
        )
    }
}

/// Status equality where NaN equals NaN (a field the firmware leaves undefined).
fn same_status(a: &Status, b: &Status) -> bool {
    a == b || format!("{a:?}") == format!("{b:?}")
}

/// A whole run: what to plot and what to summarise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The figures.
    pub summary: Summary,
    /// One entry per control period.
    pub samples: Vec<Sample>,
    /// Extra named curves for scenario-specific plots, e.g. the kinematic-only closed loop
    /// of the seed's Figure 4: name -> points (x, y, z) in frame 0 (m).
    pub paths: BTreeMap<String, Vec<[f64; 3]>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use lynx_firmware::link::{Counters, State};

    #[test]
    fn cost_stats_take_only_the_running_ticks() {
        let costs = [
            (900, false),
            (5000, true),
            (4000, true),
            (7000, true),
            (100, false),
        ];
        assert_eq!(
            CostStats::of_running(&costs),
            Some(CostStats {
                ticks: 3,
                min: 4000,
                median: 5000,
                max: 7000,
                phases: None,
            })
        );
        // Even count: the lower middle.
        let even = [(10, true), (40, true), (20, true), (30, true)];
        assert_eq!(CostStats::of_running(&even).map(|c| c.median), Some(20));
        assert_eq!(CostStats::of_running(&[(5, false)]), None);
    }

    #[test]
    fn phase_stats_take_each_phase_of_the_running_ticks_on_its_own() {
        let phases = [
            ([1, 2, 3, 4], false),
            ([10, 300, 20, 5], true),
            ([30, 100, 10, 6], true),
            ([20, 200, 30, 7], true),
        ];
        assert_eq!(
            PhaseStats::of_running(&phases),
            Some(PhaseStats {
                median: [20, 200, 20, 6],
                max: [30, 300, 30, 7],
            })
        );
        assert_eq!(PhaseStats::of_running(&phases[..1]), None);
    }

    fn status(q0: f32, cost: u32) -> Reply {
        Reply::Status(Status {
            seq: 3,
            state: State::Running,
            t: 0.5,
            approach: false,
            q_cmd: [q0, 0.1, 0.2, 0.3, 0.4],
            qdot_cmd: [0.0; 5],
            gripper: 0.01,
            slowdown: 1.0,
            conditioning: f32::NAN,
            last_fault: None,
            preflight: None,
            counters: Counters::default(),
            tick_cost: cost,
        })
    }

    #[test]
    fn agreement_tracks_joint_differences_and_ignores_the_tick_cost() {
        let mut a = Agreement::default();
        // Same answer but for the board's measured cost (and a NaN field): agreement.
        a.compare(&[status(0.5, 4321)], &[status(0.5, 0)], true);
        assert!(a.agrees(1e-6), "{}", a.describe());
        // A joint 2e-6 rad off: disagreement by the limit, not by the reply check.
        a.compare(&[status(0.5 + 2e-6, 1)], &[status(0.5, 0)], true);
        assert!(!a.agrees(1e-6));
        assert!(a.q_cmd_max > 1.5e-6 && a.q_cmd_max < 2.5e-6);
        assert_eq!(a.reply_mismatches, 0);
        // Different servo bytes, or a missing reply, count as mismatches.
        a.compare(&[status(0.5, 1)], &[status(0.5, 0)], false);
        a.compare(&[], &[status(0.5, 0)], true);
        assert_eq!(
            (a.periods, a.servo_mismatches, a.reply_mismatches),
            (4, 1, 1)
        );
    }
}
