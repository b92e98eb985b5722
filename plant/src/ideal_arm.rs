//! A perfect kinematic arm: each joint is where its pulse says, at once, through the
//! physical calibration; no dynamics, no contacts. Its tool pose comes from the URDF's own
//! kinematics, like the plant's.

use crate::arm::Arm;
use crate::arm_model::ArmModel;
use crate::config::{CHANNELS, JOINTS, MAX_PAYLOAD, PhysicalCalibration, PlantConfig};
use crate::error::{PlantError, PulseError};
use crate::part::PartState;
use crate::plant::{Clearances, Contact, DT, check_range};
use crate::pose::Pose;

/// The arm of the seed's simulations: joints follow the pulses exactly.
#[derive(Clone, Debug)]
pub struct IdealArm {
    model: ArmModel,
    calibration: PhysicalCalibration,
    q: [f64; JOINTS],
    opening: f64,
    steps: u64,
}

impl IdealArm {
    /// An ideal arm of `config`'s URDF and calibration, standing at `config.start`. Loose
    /// parts and a payload are refused: without dynamics nothing could move or feel them.
    pub fn new(config: &PlantConfig) -> Result<Self, PlantError> {
        if !config.parts.is_empty() {
            return Err(PlantError::PartsNeedPhysics {
                count: config.parts.len(),
            });
        }
        // A bad value is named as such, as the plant names it, before the arm's own refusal.
        check_range("payload", config.payload, 0.0, MAX_PAYLOAD)?;
        if config.payload > 0.0 {
            return Err(PlantError::PayloadNeedsPhysics {
                mass: config.payload,
            });
        }
        Ok(IdealArm {
            model: ArmModel::load(&config.urdf)?,
            calibration: config.calibration,
            q: config.start,
            opening: config.gripper_start,
            steps: 0,
        })
    }
}

impl Arm for IdealArm {
    fn set_pulses(&mut self, pulses: &[f64; CHANNELS]) -> Result<(), PulseError> {
        for (j, q) in self.q.iter_mut().enumerate() {
            let p = pulses[j];
            // A limp servo (no pulse) leaves the joint where it was: there is no gravity here.
            if p > 0.0
                && let Some(a) = self.calibration.angle_of_pulse(j, p)
            {
                *q = a;
            }
        }
        if pulses[5] > 0.0 {
            self.opening = self.calibration.opening_of_pulse(pulses[5]);
        }
        Ok(())
    }
    fn step(&mut self) {
        self.steps += 1;
    }
    fn time(&self) -> f64 {
        self.steps as f64 * DT
    }
    fn all_finite(&self) -> bool {
        self.q.iter().all(|x| x.is_finite())
    }
    fn joint_angles(&self) -> [f64; JOINTS] {
        self.q
    }
    fn gripper_opening(&self) -> f64 {
        self.opening
    }
    fn tool_pose(&self) -> Pose {
        self.model.tool_pose(&self.q)
    }
    fn contacts(&self) -> Vec<Contact> {
        Vec::new()
    }
    fn clearances(&self) -> Clearances {
        // Nothing around it, and no geometry of its own.
        Clearances {
            environment: None,
            self_links: None,
            parts: None,
        }
    }
    fn servo_torques(&self) -> [f64; CHANNELS] {
        [0.0; CHANNELS]
    }
    fn parts(&self) -> Vec<PartState> {
        // `new` refuses parts.
        Vec::new()
    }
}
