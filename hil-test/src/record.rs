//! What a scenario run leaves behind: the time series sampled every control period and the
//! summary, in SI units (m, rad, s). The harness fills these; [`crate::report`] writes them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// One control period of a run, as recorded at the end of the period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Harness time since the start of the run (s).
    pub t: f64,
    /// The firmware's motion time (s), from its Status (0 during an approach).
    pub motion_t: f64,
    /// The firmware's state name (Idle, Armed, Running, Done, Stopped, Faulted).
    pub state: String,
    /// Reference tool point in frame 0 at the firmware's motion time (m), for Cartesian motions.
    pub tool_ref: Option<[f64; 3]>,
    /// Tool point measured in the plant, frame 0 (m).
    pub tool_measured: [f64; 3],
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
    /// The preflight refusal, if any.
    pub preflight: Option<String>,
    /// Scenario-specific figures (e.g. "angle_deg_joint3", "stop_joint", "stop_time").
    pub metrics: BTreeMap<String, f64>,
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
