//! Scenarios: TOML files that say what to run and what to expect (`hil-test/scenarios/`).
//!
//! Every key is checked: an unknown key is an error that names it (and the keys allowed),
//! and a value out of range names the key, the value and the range. Positions are in
//! metres, angles in radians, times in seconds. Motion coordinates are in frame 0 (`frame =
//! "base"`, on the mounting surface) or measured from the shoulder (`frame = "shoulder"`,
//! as the seed writes them: z + d1 in frame 0). Obstacles are in the world frame of the
//! bench (table top at z = 0; the base stands on a pedestal of `mount.pedestal_height`).

pub mod contact_pair;
mod convert;
pub mod faults;
pub mod parts;
mod servo_load;
mod validate;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use lynx_firmware::motion::{CartesianWaypoint, JointWaypoint, TimeScaling};
use lynx_plant::Shape;
use serde::{Deserialize, Serialize};

use crate::record::Outcome;
use contact_pair::ContactPair;
pub use parts::{PartEntry, PlaceTarget};

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// One line saying what this is.
    pub title: String,
    /// The seed's section it reproduces ("4.5.1"), or "beyond" for the project's own.
    #[serde(default)]
    pub seed_section: String,
    /// Longer explanation for the report.
    #[serde(default)]
    pub description: String,
    /// `pass`, `preflight_reject`, `collision`, `fault_detected`, `part_dropped` or
    /// `part_fell`.
    pub expected: Expected,
    /// For `expected = "collision"` (or a fault that is a first contact): the pair that
    /// must touch, as contacts name it (`"finger_left / table"`; either order).
    #[serde(default)]
    pub expected_contact: Option<ContactPair>,
    /// The arm's mount.
    #[serde(default)]
    pub mount: Mount,
    /// Table and obstacles.
    #[serde(default)]
    pub environment: Environment,
    /// How the firmware runs.
    #[serde(default)]
    pub firmware: FirmwareSettings,
    /// The plant's set-up.
    #[serde(default)]
    pub plant: PlantSettings,
    /// The motions, run one after the other.
    pub motions: Vec<MotionEntry>,
    /// What counts as accurate enough.
    #[serde(default)]
    pub tolerances: Tolerances,
    /// Extra evaluation of the seed's experiments.
    #[serde(default)]
    pub analysis: Option<Analysis>,
    /// Faults to inject.
    #[serde(default)]
    pub faults: faults::Faults,
    /// Name (file stem), filled in by the loader.
    #[serde(skip)]
    pub name: String,
}

/// The outcome a scenario expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Expected {
    /// Runs to its end within the tolerances.
    Pass,
    /// The firmware refuses it before moving.
    PreflightReject,
    /// The plant reports a contact.
    Collision,
    /// An injected fault is detected (by the firmware, or by the host for a reset) within
    /// `faults.detect_within_ticks`, and the arm is held.
    FaultDetected,
    /// A part the fingers held slips out of them before it is let go.
    PartDropped,
    /// A part let go where it cannot stand falls: it ends tipped or below its place target.
    PartFell,
}

impl Expected {
    /// As a record outcome.
    pub fn outcome(self) -> Outcome {
        match self {
            Expected::Pass => Outcome::Pass,
            Expected::PreflightReject => Outcome::PreflightReject,
            Expected::Collision => Outcome::Collision,
            Expected::FaultDetected => Outcome::FaultDetected,
            Expected::PartDropped => Outcome::PartDropped,
            Expected::PartFell => Outcome::PartFell,
        }
    }

    /// Whether the outcome is judged on the parts.
    pub fn is_about_parts(self) -> bool {
        matches!(self, Expected::PartDropped | Expected::PartFell)
    }
}

/// Where the arm stands.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mount {
    /// Height of the pedestal under the base (m), 0..=0.5.
    pub pedestal_height: f64,
}

impl Default for Mount {
    fn default() -> Self {
        Mount {
            pedestal_height: 0.08,
        }
    }
}

/// The bench around the arm.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Environment {
    /// Whether there is a table (top at world z = 0).
    pub table: bool,
    /// Whether the firmware is told about the table (a keep-out floor at the table top).
    pub floor_keep_out: bool,
    /// Obstacles.
    pub obstacles: Vec<ObstacleEntry>,
    /// Loose parts for the gripper.
    pub parts: Vec<PartEntry>,
}

impl Default for Environment {
    fn default() -> Self {
        Environment {
            table: true,
            floor_keep_out: true,
            obstacles: Vec::new(),
            parts: Vec::new(),
        }
    }
}

/// An obstacle on the bench.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleEntry {
    /// Name, as contacts report it.
    pub name: String,
    /// Its shape (`{ type = "box", half_extents = [..] }`, `cylinder`, `sphere`).
    pub shape: Shape,
    /// Centre in the world frame (m).
    pub position: [f64; 3],
    /// Whether the firmware is told about it (its bounding box becomes a keep-out zone).
    #[serde(default = "yes")]
    pub known_to_firmware: bool,
}

fn yes() -> bool {
    true
}

/// The firmware's settings for the run.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FirmwareSettings {
    /// `f64`, `f32` or `fixed`.
    pub scalar: ScalarChoice,
    /// `feed_forward` (the seed's IK + IVK) or `resolved_rate`.
    pub tracker: TrackerChoice,
    /// Position gain of the resolved-rate tracker (1/s).
    pub k_position: f32,
    /// Orientation gain of the resolved-rate tracker (1/s).
    pub k_orientation: f32,
    /// Control period (s), 0.005..=0.1.
    pub control_period: f64,
    /// Preflight joint-limit margin (rad).
    pub limit_margin: f32,
    /// Time scale in (0, 1].
    pub speed_scale: f32,
    /// Servo latency the firmware leads by (s), 0..=0.2.
    pub lead: f32,
    /// Whether the trackers may slow the motion down (near singularities, at speed limits).
    pub may_slow_down: bool,
    /// Missed ticks before the watchdog faults.
    pub watchdog_ticks: u16,
    /// Whether ticks carry the plant's measured joints.
    pub feedback: bool,
    /// Whether the firmware is told the arm's gravity model and the servos' holding figures,
    /// and so pre-compensates the servos' sag (and refuses loads they cannot hold).
    pub sag_compensation: bool,
    /// The payload the firmware is told it holds (kg), if not the plant's `payload`.
    pub payload: Option<f64>,
    /// Whether the firmware is told the servos' loop lag, so that it takes the dead band on
    /// the side of the motion as well as the load's (`false`: the load's alone, the model
    /// the 1 us servos' figures were tuned with).
    pub band_follows_motion: bool,
}

impl Default for FirmwareSettings {
    fn default() -> Self {
        FirmwareSettings {
            scalar: ScalarChoice::F64,
            tracker: TrackerChoice::FeedForward,
            k_position: 10.0,
            k_orientation: 10.0,
            control_period: 0.02,
            limit_margin: 0.0,
            speed_scale: 1.0,
            lead: 0.016,
            may_slow_down: false,
            watchdog_ticks: 5,
            feedback: false,
            sag_compensation: true,
            payload: None,
            band_follows_motion: true,
        }
    }
}

/// The firmware's scalar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ScalarChoice {
    /// f64.
    F64,
    /// f32.
    F32,
    /// Fixed point (`lynx_firmware::scalar::Fixed`).
    Fixed,
}

impl ScalarChoice {
    /// The name used in scenario files and reports.
    pub fn name(self) -> &'static str {
        match self {
            ScalarChoice::F64 => "f64",
            ScalarChoice::F32 => "f32",
            ScalarChoice::Fixed => "fixed",
        }
    }
}

/// The tracker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackerChoice {
    /// The seed's workflow.
    FeedForward,
    /// Closed-loop resolved rate.
    ResolvedRate,
}

/// The plant's settings.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSettings {
    /// Joint angles at the start (rad); the firmware is told through the first tick's
    /// feedback (if enabled) or starts believing q = 0.
    pub start: [f64; 5],
    /// How far each servo's physical zero is from the firmware's belief (deg).
    pub calibration_error_deg: [f64; 5],
    /// rapier substeps per 1 ms step, if not the plant's default.
    pub solver_iterations: Option<usize>,
    /// Whether to simulate at all: `false` runs the firmware against a perfect kinematic
    /// arm (the commanded joints are the measured ones), e.g. for the seed's Figure 4.
    pub physics: bool,
    /// Which servo model the plant's servos follow, if not its default (`datasheet`: the
    /// Hitec datasheets' no-load speeds, stall torques and dead band): `urdf` caps the speeds
    /// at the URDF's limits with a 1 us dead band.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub servo_model: Option<lynx_plant::ServoModels>,
    /// Velocity-loop gain of the arm's servos (1/s), if not the plant's default (applies to
    /// either servo model).
    pub servo_gain: Option<f64>,
    /// How the plant spends its work per step, if not its default (`reference`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed: Option<lynx_plant::PlantSpeed>,
    /// A mass held at the tool point (kg), loading the servos.
    pub payload: f64,
}

impl Default for PlantSettings {
    fn default() -> Self {
        PlantSettings {
            start: [0.0; 5],
            calibration_error_deg: [0.0; 5],
            solver_iterations: None,
            physics: true,
            servo_model: None,
            servo_gain: None,
            speed: None,
            payload: 0.0,
        }
    }
}

/// Pass/fail thresholds.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tolerances {
    /// Tool position error RMS over the motion (m).
    pub position_rms: f64,
    /// Tool position error max (m).
    pub position_max: f64,
    /// Orientation error max (rad).
    pub orientation_max: f64,
    /// Smallest clearance to the environment a passing run keeps (m).
    pub min_clearance: f64,
    /// Largest allowed joint-limit excursion in the plant (rad).
    pub limit_excursion: f64,
    /// Largest measured joint speed over its limit (ratio).
    pub speed_ratio: f64,
    /// Farthest a part may end from its place target (m).
    pub place_position: f64,
    /// Largest angle between a part's final orientation and its place target's (rad); a
    /// part tipped further is not upright.
    pub place_orientation: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        // 2 mm RMS, 3 mm max: what the default servo model allows at the seed's speeds (it
        // sags ~0.6-1 mm at rest under gravity, and the SSC-32's 20 ms frames make a
        // staircase the servos ripple on); see the README.
        Tolerances {
            position_rms: 0.002,
            position_max: 0.003,
            orientation_max: 0.05,
            min_clearance: 0.005,
            limit_excursion: 0.001,
            speed_ratio: 1.05,
            place_position: 0.005,
            place_orientation: 0.1,
        }
    }
}

/// Evaluations beyond tracking.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Analysis {
    /// Seed 4.2: the measured tool twist while one joint moves points along that joint's
    /// Jacobian column; reports the angle between them.
    SingleJointTwist {
        /// The joint moving (1..=5).
        joint: usize,
        /// Largest angle allowed between measured and Jacobian twist (deg).
        max_angle_deg: f64,
    },
    /// Seed 4.4 / Figure 4: with the joint limits ignored, the tool path of constant joint
    /// rates (kinematics only) closes on itself after 2 pi / rate.
    KinematicClosedLoop {
        /// The common joint rate (rad/s).
        rate: f64,
    },
    /// Seed 4.3: the smallest singular value, the rank and the slowdown along the run.
    Singularity {
        /// Largest measured joint speed allowed, as a ratio of its limit.
        max_speed_ratio: f64,
    },
    /// Seed section 5: smoothness figures (tool acceleration, overshoot past the circle).
    Smoothness {
        /// The reference circle's centre in frame 0 (m), for the overshoot.
        center: [f64; 3],
        /// Its radius (m).
        radius: f64,
    },
}

/// One motion of a scenario: `kind` and the keys that kind takes (every other key is an
/// error naming it).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MotionEntry {
    /// `line`, `circle`, `joint_velocity`, `joint_waypoints` or `cartesian_waypoints`.
    pub kind: KindName,
    /// Frame of its coordinates.
    #[serde(default)]
    pub frame: Frame,
    /// Gripper opening during the motion (m).
    #[serde(default)]
    pub gripper: f32,
    /// line: start (m).
    pub start: Option<[f32; 3]>,
    /// line: end (m).
    pub end: Option<[f32; 3]>,
    /// line, circle: duration (s).
    pub duration: Option<f32>,
    /// circle: centre (m).
    pub center: Option<[f32; 3]>,
    /// circle: radius (m).
    pub radius: Option<f32>,
    /// circle: first in-plane axis.
    pub u: Option<[f32; 3]>,
    /// circle: second in-plane axis.
    pub v: Option<[f32; 3]>,
    /// circle: rate (rad/s).
    pub omega: Option<f32>,
    /// circle: phase (rad).
    pub phase: Option<f32>,
    /// line, circle: pitch law (a number, "max_workspace", or { sine = {..} }).
    pub pitch: Option<PitchEntry>,
    /// line, circle: roll law (a number, { linear = {..} } or { sine = {..} }).
    pub roll: Option<RollEntry>,
    /// joint_velocity: rates (rad/s).
    pub qdot: Option<[f32; 5]>,
    /// joint_velocity: longest duration (s).
    pub max_duration: Option<f32>,
    /// joint_waypoints: `[{ q = [..], duration = .. }, ..]`.
    pub joint_points: Option<Vec<JointWaypoint>>,
    /// cartesian_waypoints: `[{ position = [..], pitch = .., roll = .., duration = .. }, ..]`.
    pub points: Option<Vec<CartesianWaypoint>>,
    /// waypoints: `quintic`, `trapezoidal` or `step`.
    pub scaling: Option<TimeScaling>,
}

/// The motion kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KindName {
    /// A straight line at constant speed.
    Line,
    /// center + radius (cos(omega t + phase) u + sin(omega t + phase) v).
    Circle,
    /// Constant joint rates until the first limit (seed 4.4).
    JointVelocity,
    /// Joint-space waypoints.
    JointWaypoints,
    /// Cartesian waypoints.
    CartesianWaypoints,
}

impl KindName {
    fn name(self) -> &'static str {
        match self {
            KindName::Line => "line",
            KindName::Circle => "circle",
            KindName::JointVelocity => "joint_velocity",
            KindName::JointWaypoints => "joint_waypoints",
            KindName::CartesianWaypoints => "cartesian_waypoints",
        }
    }

    fn keys(self) -> &'static [&'static str] {
        match self {
            KindName::Line => &["start", "end", "duration", "pitch", "roll"],
            KindName::Circle => &[
                "center", "radius", "u", "v", "omega", "phase", "duration", "pitch", "roll",
            ],
            KindName::JointVelocity => &["qdot", "max_duration"],
            KindName::JointWaypoints => &["joint_points", "scaling"],
            KindName::CartesianWaypoints => &["points", "scaling"],
        }
    }
}

/// Frame of a motion's coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Frame {
    /// Frame 0, on the mounting surface.
    #[default]
    Base,
    /// z measured from the shoulder axis (the seed's convention).
    Shoulder,
}

/// A pitch law in a scenario: a number, `"max_workspace"`, or `{ sine = {..} }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum PitchEntry {
    /// Constant pitch (rad).
    Constant(f32),
    /// `"max_workspace"`.
    Named(NamedPitch),
    /// `{ sine = { offset, amplitude, omega } }`.
    Sine {
        /// The law.
        sine: Periodic,
    },
}

/// The named pitch laws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NamedPitch {
    /// The seed's equation 7 in frame 0.
    MaxWorkspace,
}

/// A roll law: a number, `{ linear = { start, rate } }` or `{ sine = {..} }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum RollEntry {
    /// Constant roll (rad).
    Constant(f32),
    /// A ramp.
    Linear {
        /// The law.
        linear: Ramp,
    },
    /// An oscillation.
    Sine {
        /// The law.
        sine: Periodic,
    },
}

/// offset + amplitude sin(omega t).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Periodic {
    /// Mean (rad).
    pub offset: f32,
    /// Amplitude (rad).
    pub amplitude: f32,
    /// Angular frequency (rad/s).
    pub omega: f32,
}

/// start + rate t.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Ramp {
    /// At t = 0 (rad).
    pub start: f32,
    /// Rate (rad/s).
    pub rate: f32,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scenario")
            .to_string();
        Self::parse(&name, &text).with_context(|| format!("scenario {}", path.display()))
    }

    /// Parses and validates scenario text.
    pub fn parse(name: &str, text: &str) -> Result<Scenario> {
        let mut s: Scenario = toml::from_str(text)?;
        s.name = name.to_string();
        s.validate()?;
        Ok(s)
    }
}

/// The scenario files in a folder, sorted by name.
pub fn list(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    Ok(v)
}

/// The folder of the shipped scenarios.
pub fn shipped_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

#[cfg(test)]
mod tests {
    use super::*;
    use lynx_firmware::motion::MotionSpec;
    use lynx_firmware::robot::RobotDescription;

    const LINE: &str = r#"
title = "line"
expected = "pass"
[[motions]]
kind = "line"
frame = "shoulder"
start = [0.3, -0.15, -0.1]
end = [0.3, 0.0, 0.1]
duration = 1.0
"#;

    #[test]
    fn a_minimal_scenario_parses_with_defaults_and_the_shoulder_frame_adds_d1() {
        let s = Scenario::parse("line", LINE).unwrap();
        assert_eq!(s.mount.pedestal_height, 0.08);
        let spec = s.motions[0].spec(&RobotDescription::LYNX).unwrap();
        let MotionSpec::Line { start, .. } = spec else {
            panic!()
        };
        assert!((start[2] - (-0.1 + 0.0762)).abs() < 1e-6);
        assert_eq!(s.keep_out().floor_z, Some(-0.08));
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = Scenario::parse(
            "x",
            &LINE.replace("duration = 1.0", "duration = 1.0\nspeed = 3"),
        )
        .unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("unknown field `speed`"), "{msg}");
        let e = Scenario::parse("x", &format!("{LINE}\n[mount]\nheight = 1")).unwrap_err();
        assert!(format!("{e:#}").contains("unknown field `height`"), "{e:#}");
    }

    #[test]
    fn bad_values_name_the_key_the_value_and_the_range() {
        let e =
            Scenario::parse("x", &format!("{LINE}\n[mount]\npedestal_height = 2.0")).unwrap_err();
        assert_eq!(
            format!("{e:#}"),
            "`mount.pedestal_height` = 2 is out of range: allowed 0 ..= 0.5"
        );
        let e =
            Scenario::parse("x", &LINE.replace("duration = 1.0", "duration = -1.0")).unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("motions[0]") && msg.contains("duration") && msg.contains("-1"),
            "{msg}"
        );
        let e = Scenario::parse(
            "x",
            &LINE.replace("duration = 1.0", "duration = 1.0\nradius = 0.1"),
        )
        .unwrap_err();
        assert!(
            format!("{e:#}").contains("`radius` does not apply to kind \"line\""),
            "{e:#}"
        );
        let e = Scenario::parse("x", &LINE.replace("duration = 1.0", "")).unwrap_err();
        assert!(
            format!("{e:#}").contains("kind \"line\" needs `duration`"),
            "{e:#}"
        );
        let e = Scenario::parse("x", &LINE.replace("\"pass\"", "\"maybe\"")).unwrap_err();
        assert!(format!("{e:#}").contains("maybe"), "{e:#}");
    }

    #[test]
    fn servo_model_datasheet_is_the_default_and_urdf_the_capped_model_and_the_gain_key_holds() {
        let default = Scenario::parse("x", LINE).unwrap().plant_config();
        assert_eq!(default.servos, lynx_plant::ServoModels::Datasheet.models());
        let text = format!("{LINE}\n[plant]\nservo_model = \"urdf\"");
        let urdf = Scenario::parse("x", &text).unwrap().plant_config();
        assert_eq!(urdf.servos, lynx_plant::ServoModels::Urdf.models());
        let text = format!("{LINE}\n[plant]\nservo_model = \"datasheet\"\nservo_gain = 300.0");
        let config = Scenario::parse("x", &text).unwrap().plant_config();
        let datasheet = lynx_plant::ServoModels::Datasheet.models();
        for (got, sheet) in config.servos.iter().zip(datasheet.iter()).take(5) {
            assert_eq!(got.deadband_us, 8.0);
            assert_eq!(got.speed_limit, sheet.speed_limit);
            assert_eq!(got.stall_torque, sheet.stall_torque);
            assert_eq!(got.gain, 300.0);
        }
        assert_eq!(config.servos[5], datasheet[5]);
    }

    #[test]
    fn a_bad_servo_model_names_the_key_the_value_and_the_models() {
        let e =
            Scenario::parse("x", &format!("{LINE}\n[plant]\nservo_model = \"hitec\"")).unwrap_err();
        let msg = format!("{e:#}");
        for part in ["servo_model", "hitec", "`datasheet`", "`urdf`"] {
            assert!(msg.contains(part), "{part} missing from: {msg}");
        }
    }

    #[test]
    fn a_payload_out_of_range_names_its_key_the_value_and_the_limits() {
        for (text, parts) in [
            ("[plant]\npayload = 2.5", ["plant.payload", "2.5", "2"]),
            (
                "[firmware]\npayload = -0.1",
                ["firmware.payload", "-0.1", "0"],
            ),
        ] {
            let e = Scenario::parse("x", &format!("{LINE}\n{text}")).unwrap_err();
            let msg = format!("{e:#}");
            for part in parts {
                assert!(msg.contains(part), "{part} missing from: {msg}");
            }
        }
    }

    #[test]
    fn the_firmware_is_told_the_arms_weight_with_the_payload_it_believes() {
        let told = |text: &str| {
            Scenario::parse("x", &format!("{LINE}\n{text}"))
                .unwrap()
                .gravity_model()
        };
        let lynx = lynx_firmware::gravity::GravityModel::LYNX;
        assert_eq!(told(""), Some(lynx));
        assert_eq!(told("[plant]\npayload = 0.1"), Some(lynx.with_payload(0.1)));
        assert_eq!(
            told("[plant]\npayload = 0.1\n[firmware]\npayload = 0.0"),
            Some(lynx)
        );
        assert_eq!(told("[firmware]\nsag_compensation = false"), None);
    }

    #[test]
    fn the_servos_holding_figures_are_the_plant_models() {
        use lynx_firmware::servo::Calibration;
        let holding = |text: &str| {
            let s = Scenario::parse("x", &format!("{LINE}\n{text}")).unwrap();
            s.believed_calibration(&Calibration::LEGEND)
                .joints
                .map(|j| j.holding.unwrap())
        };
        let urdf = holding("[plant]\nservo_model = \"urdf\"");
        let datasheet = holding("");
        for (i, (d, sheet)) in urdf.iter().zip(datasheet.iter()).enumerate() {
            // 1 / (10 N m s/rad x 500 1/s), the model's holding stiffness.
            assert!((d.compliance - 2e-4).abs() < 1e-9, "joint {}: {d:?}", i + 1);
            assert_eq!((d.deadband_us, sheet.deadband_us), (1.0, 8.0));
            // One over the loop's 500 1/s gain, in both models.
            assert_eq!((d.lag_s, sheet.lag_s), (0.002, 0.002));
            let stall = lynx_plant::ARM_SERVOS[i].stall_torque.value as f32;
            assert_eq!((d.stall_torque, sheet.stall_torque), (stall, stall));
        }
        let still = holding("[firmware]\nband_follows_motion = false");
        for h in still {
            assert_eq!(h.lag_s, 0.0);
        }
    }

    #[test]
    fn holding_figures_measured_on_the_arm_win_over_the_plant_models() {
        use lynx_firmware::servo::{Calibration, Holding};
        let measured = Holding {
            compliance: 3e-4,
            deadband_us: 5.0,
            stall_torque: 1.1,
            lag_s: 0.003,
        };
        let mut base = Calibration::LEGEND;
        base.joints[2].holding = Some(measured);
        let s = Scenario::parse("x", LINE).unwrap();
        let believed = s.believed_calibration(&base);
        assert_eq!(believed.joints[2].holding, Some(measured));
        assert_ne!(believed.joints[1].holding, Some(measured));
    }

    #[test]
    fn an_expected_contact_is_a_pair_of_bodies_named_in_either_order() {
        let collision = LINE.replace(r#"expected = "pass""#, r#"expected = "collision""#);
        let with = |pair: &str| {
            Scenario::parse("x", &format!("expected_contact = \"{pair}\"\n{collision}"))
        };
        let s = with("table / finger_left").unwrap();
        let pair = s.expected_contact.expect("a pair");
        assert!(pair.same_bodies(&ContactPair::new("finger_left", "table")));
        let msg = format!("{:#}", with("table").unwrap_err());
        assert!(
            msg.contains("expected_contact") && msg.contains("body / body"),
            "{msg}"
        );
    }

    #[test]
    fn every_shipped_scenario_loads() {
        let files = list(&shipped_dir()).unwrap();
        assert!(!files.is_empty());
        for f in files {
            Scenario::load(&f).unwrap();
        }
    }
}
