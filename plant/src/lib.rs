//! The Lynx arm in physics: a rapier3d multibody built from `assets/lynx.urdf`.
//!
//! [`Plant`] stands in for an AL5D on a bench: six hobby servos driven by pulse widths
//! through their physical calibration, gravity, joint and speed limits, stall torques, a
//! table, a pedestal and obstacles, with contacts and clearances as readouts. Its public
//! API speaks plain `f64` arrays and serde structs, never rapier's math types.

pub mod arm;
mod arm_model;
pub mod config;
pub mod error;
pub mod geometry;
mod ideal_arm;
pub mod kinematics;
pub mod part;
mod plant;
pub mod pose;
pub mod servo;
pub mod servo_datasheet;

pub use arm::Arm;
pub use arm_model::ArmModel;
pub use config::{
    CHANNELS, JOINTS, MAX_PAYLOAD, Obstacle, PhysicalCalibration, PlantConfig, PlantSpeed,
    ServoModel, Shape, Table,
};
pub use error::{PlantError, PulseError};
pub use geometry::{ArmGeometry, LinkGeometry, LinkShape};
pub use ideal_arm::IdealArm;
pub use part::{Part, PartShape, PartState};
pub use plant::{Clearance, Clearances, Contact, DT, FINGER_LINKS, Limits, LinkPose, Plant, TABLE};
pub use pose::Pose;
pub use servo_datasheet::{ARM_SERVOS, ServoDatasheet, ServoModels};
