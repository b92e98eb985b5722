//! The plant's options as data: environment, servo models and the arm's physical calibration.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::part::Part;
use crate::pose::Pose;
use crate::servo_datasheet::ServoModels;

/// Number of servo channels: joints 1..5 on channels 0..4, the gripper on channel 5.
pub const CHANNELS: usize = 6;
/// Number of arm joints.
pub const JOINTS: usize = 5;

/// A primitive shape of an obstacle, centred on its pose; a cylinder's axis is its local z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Shape {
    /// A box with the given half extents (m).
    Box {
        /// Half extents along x, y, z (m).
        half_extents: [f64; 3],
    },
    /// A cylinder along its local z.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Half of the length along z (m).
        half_height: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
}

/// A fixed obstacle in the world frame (table top at z = 0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// Name used in contacts and clearances.
    pub name: String,
    /// Its shape.
    pub shape: Shape,
    /// Pose of the shape's centre in the world frame.
    pub pose: Pose,
}

/// A table whose top face is the world plane z = 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// Half extents of the top along world x and y (m).
    pub half_extents: [f64; 2],
    /// Thickness of the top (m), below z = 0.
    pub thickness: f64,
    /// Centre of the top in world x, y (m).
    pub centre: [f64; 2],
}

impl Default for Table {
    fn default() -> Self {
        Self {
            half_extents: [0.6, 0.6],
            thickness: 0.03,
            centre: [0.15, 0.0],
        }
    }
}

/// How one hobby servo turns its position error into motion.
///
/// The servo is a velocity loop on the position error, as a hobby servo's amplifier drives its
/// motor harder the further it is from the target: `v* = clamp(gain * e, +-speed_limit)`,
/// where `e` is the error beyond the deadband. rapier enforces `v*` with an implicit
/// force-based velocity motor whose force is capped at the stall torque, so the servo slows
/// and sags when its load needs more than that.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ServoModel {
    /// Velocity-loop gain (1/s): commanded speed per unit of position error.
    pub gain: f64,
    /// Total deadband width (us of pulse); no drive while the error is inside half of it.
    pub deadband_us: f64,
    /// Speed limit (rad/s, m/s for the gripper fingers); `None` takes the URDF `velocity`.
    pub speed_limit: Option<f64>,
    /// Stall torque (N m, N for each gripper finger); `None` takes the URDF `effort`.
    pub stall_torque: Option<f64>,
    /// Viscosity of the velocity motor (N m s/rad): the torque per unit of speed error.
    /// Large values make the loop stiff (the servo holds its speed up to the stall torque).
    pub motor_damping: f64,
    /// Fraction of the speed limit the velocity loop stays under: the soft motor runs
    /// faster than asked by up to torque / motor_damping when a load drives the joint.
    pub speed_margin: f64,
    /// Viscous friction of the gear train (N m s/rad), acting always, limp or not.
    pub gear_damping: f64,
}

/// The estimates every arm servo shares (loop gain, motor damping, speed margin, gear
/// friction) with the URDF's speeds and stall torques and a 1 us dead band: the
/// [`ServoModels::Urdf`] model, and the base the default [`ServoModels::Datasheet`] model
/// puts the datasheets' figures on. Not the plant's default servo.
impl Default for ServoModel {
    fn default() -> Self {
        Self {
            gain: 500.0,
            deadband_us: 1.0,
            speed_limit: None,
            stall_torque: None,
            motor_damping: 10.0,
            speed_margin: 0.05,
            gear_damping: 0.002,
        }
    }
}

impl ServoModel {
    /// The default model for the gripper fingers (prismatic: N s/m units).
    pub fn gripper() -> Self {
        Self {
            gain: 100.0,
            deadband_us: 2.0,
            speed_limit: None,
            stall_torque: None,
            motor_damping: 3.0,
            speed_margin: 0.05,
            gear_damping: 0.05,
        }
    }
}

/// The pulse-to-angle law of the arm's servos as they really are (which the firmware may
/// believe differently): `angle_deg = direction * (pulse - zero_us) * deg_per_us`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhysicalCalibration {
    /// Pulse width at zero angle (us), channels 0..5 (5 = gripper closed).
    pub zero_us: [f64; CHANNELS],
    /// Degrees per us of pulse, joints 1..5.
    pub deg_per_us: [f64; JOINTS],
    /// Direction of each joint servo (+1 or -1).
    pub direction: [f64; JOINTS],
    /// Gripper opening per us of pulse (mm/us).
    pub gripper_mm_per_us: f64,
}

impl Default for PhysicalCalibration {
    /// One real arm's calibration ("Legend", ARCHITECTURE.md, calibration).
    fn default() -> Self {
        Self {
            zero_us: [1380.0, 1480.0, 1500.0, 1450.0, 1420.0, 1900.0],
            deg_per_us: [0.102, 0.105, 0.109, 0.095, 0.102],
            direction: [1.0; JOINTS],
            gripper_mm_per_us: -0.028,
        }
    }
}

impl PhysicalCalibration {
    /// Radians per us of joint `i` (0-based), with its direction; `None` past joint 5.
    pub fn rad_per_us(&self, joint: usize) -> Option<f64> {
        let deg = self.deg_per_us.get(joint)?;
        let dir = self.direction.get(joint)?;
        Some(dir * deg.to_radians())
    }

    /// The angle (rad) a joint servo goes to for a pulse (us); `None` past joint 5.
    pub fn angle_of_pulse(&self, joint: usize, pulse_us: f64) -> Option<f64> {
        let zero = self.zero_us.get(joint)?;
        Some((pulse_us - zero) * self.rad_per_us(joint)?)
    }

    /// The pulse (us) that puts a joint at an angle (rad); `None` past joint 5.
    pub fn pulse_of_angle(&self, joint: usize, angle: f64) -> Option<f64> {
        let zero = self.zero_us.get(joint)?;
        Some(zero + angle / self.rad_per_us(joint)?)
    }

    /// The gripper opening (m) for a pulse (us).
    pub fn opening_of_pulse(&self, pulse_us: f64) -> f64 {
        (pulse_us - self.zero_us[5]) * self.gripper_mm_per_us * 1e-3
    }

    /// The pulse (us) for a gripper opening (m).
    pub fn pulse_of_opening(&self, opening: f64) -> f64 {
        self.zero_us[5] + opening * 1e3 / self.gripper_mm_per_us
    }
}

/// How much work a plant step spends away from contacts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantSpeed {
    /// Every step runs `solver_iterations` substeps of `pgs_iterations` sweeps: the model the
    /// shipped figures come from.
    #[default]
    Reference,
    /// Steps with no contact point within 1 cm run one substep (of more sweeps), about 1.5x
    /// faster; steps near a contact run as [`PlantSpeed::Reference`] does. Free motion is
    /// integrated more coarsely: the judged position RMS of the shipped scenarios that touch
    /// nothing moves by up to about 0.4 mm (1.2 mm where latency jitter is injected, 3.6 mm
    /// in position control, whose base overshoots its jumping targets) and their max by up
    /// to 1.6 mm (4.6 mm; 18 mm); the scenarios that collide touch the same pairs,
    /// after which their figures part by up to 0.3 mm (`lynx-hil bench --agreement`). For
    /// quick exploration, not for the judged figures.
    Fast,
}

/// Everything needed to build a [`crate::Plant`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlantConfig {
    /// The arm's URDF.
    pub urdf: PathBuf,
    /// Height of the pedestal under the arm's base (m); frame 0 of the arm sits at
    /// world (0, 0, pedestal_height). No pedestal collider when 0.
    pub pedestal_height: f64,
    /// Radius of the (cylindrical) pedestal (m).
    pub pedestal_radius: f64,
    /// Optional table, top at world z = 0.
    pub table: Option<Table>,
    /// Fixed obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Loose parts, free to be grasped, pushed and dropped.
    #[serde(default)]
    pub parts: Vec<Part>,
    /// Servo model per channel (5 = gripper).
    pub servos: [ServoModel; CHANNELS],
    /// The servos' real calibration.
    pub calibration: PhysicalCalibration,
    /// Initial joint angles (rad); the servos start holding them if no pulse is set.
    pub start: [f64; JOINTS],
    /// Initial gripper opening (m).
    pub gripper_start: f64,
    /// Gravity in the world frame (m/s^2).
    pub gravity: [f64; 3],
    /// Substeps per 1 ms step (rapier's `num_solver_iterations`). Each one rebuilds the
    /// multibody's mass matrix and joint constraints, so the step costs about this many times
    /// the work of one.
    pub solver_iterations: usize,
    /// Gauss-Seidel sweeps per substep (rapier's `num_internal_pgs_iterations`): they converge
    /// the coupled servo motors for a fraction of a substep's cost.
    #[serde(default = "default_pgs_iterations")]
    pub pgs_iterations: usize,
    /// Whether free motion takes the cheaper step (default: no).
    #[serde(default)]
    pub speed: PlantSpeed,
    /// Mass (kg) held rigidly at the tool point, the origin of the URDF link `tool` (the
    /// gripper centre), as if clamped in the fingers: gravity on it loads the servos and it
    /// adds to the hand's inertia. It has no collider. 0 (the default) for none; at most
    /// [`MAX_PAYLOAD`]. The ideal arm refuses a payload, having no dynamics to carry it.
    #[serde(default)]
    pub payload: f64,
}

/// Heaviest payload (kg): as heavy as the heaviest loose part, far past what the elbow holds
/// at full reach (about 0.32 kg), so overload can be studied without absurd masses.
pub const MAX_PAYLOAD: f64 = crate::part::MAX_MASS;

/// Two sweeps converge the coupled shoulder and elbow motors within two substeps as well as
/// four substeps of one sweep did (the servo tests hold with either).
fn default_pgs_iterations() -> usize {
    2
}

impl PlantConfig {
    /// The URDF shipped with the workspace (`assets/lynx.urdf`).
    pub fn default_urdf() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join("assets")
            .join("lynx.urdf")
    }
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            urdf: Self::default_urdf(),
            pedestal_height: 0.08,
            pedestal_radius: 0.06,
            table: Some(Table::default()),
            obstacles: Vec::new(),
            parts: Vec::new(),
            servos: ServoModels::default().models(),
            calibration: PhysicalCalibration::default(),
            start: [0.0; JOINTS],
            gripper_start: 0.0,
            gravity: [0.0, 0.0, -9.81],
            solver_iterations: 2,
            pgs_iterations: default_pgs_iterations(),
            speed: PlantSpeed::default(),
            payload: 0.0,
        }
    }
}
