//! What a test bench needs of an arm, whatever stands behind it: pulse widths in, one 1 ms
//! step at a time; joints, the tool pose, contacts, clearance, servo torques and loose parts out.
//!
//! [`crate::Plant`] is the arm in physics; [`crate::IdealArm`] is a perfect kinematic arm
//! (every servo at its commanded angle at once), which separates what the firmware and the
//! board do from what the servos add.

use crate::config::{CHANNELS, JOINTS};
use crate::error::PulseError;
use crate::part::PartState;
use crate::plant::{Clearances, Contact};
use crate::pose::Pose;

/// An arm driven by servo pulses.
pub trait Arm {
    /// Sets the pulse width (us) of every channel; 0 makes that servo limp.
    fn set_pulses(&mut self, pulses: &[f64; CHANNELS]) -> Result<(), PulseError>;
    /// Advances by one step of [`crate::DT`].
    fn step(&mut self);
    /// Simulated time (s).
    fn time(&self) -> f64;
    /// False once any state went NaN or infinite.
    fn all_finite(&self) -> bool;
    /// Joint angles q1..q5 (rad).
    fn joint_angles(&self) -> [f64; JOINTS];
    /// Gripper opening (m).
    fn gripper_opening(&self) -> f64;
    /// The tool frame in frame 0, from the URDF's kinematics at the joint angles.
    fn tool_pose(&self) -> Pose;
    /// Pairs touching or penetrating now.
    fn contacts(&self) -> Vec<Contact>;
    /// The smallest distances from the arm to its surroundings and between its own links
    /// not joined by a joint, with the pairs.
    fn clearances(&self) -> Clearances;
    /// Torque each servo delivered in the last step (N m).
    fn servo_torques(&self) -> [f64; CHANNELS];
    /// The loose parts after the last step: pose and whether the fingers hold each.
    fn parts(&self) -> Vec<PartState>;
}

impl Arm for crate::Plant {
    fn set_pulses(&mut self, pulses: &[f64; CHANNELS]) -> Result<(), PulseError> {
        crate::Plant::set_pulses(self, pulses)
    }
    fn step(&mut self) {
        crate::Plant::step(self);
    }
    fn time(&self) -> f64 {
        crate::Plant::time(self)
    }
    fn all_finite(&self) -> bool {
        crate::Plant::all_finite(self)
    }
    fn joint_angles(&self) -> [f64; JOINTS] {
        crate::Plant::joint_angles(self)
    }
    fn gripper_opening(&self) -> f64 {
        crate::Plant::gripper_opening(self)
    }
    fn tool_pose(&self) -> Pose {
        crate::Plant::tool_pose(self)
    }
    fn contacts(&self) -> Vec<Contact> {
        crate::Plant::contacts(self)
    }
    fn clearances(&self) -> Clearances {
        crate::Plant::clearances(self)
    }
    fn servo_torques(&self) -> [f64; CHANNELS] {
        crate::Plant::servo_torques(self)
    }
    fn parts(&self) -> Vec<PartState> {
        crate::Plant::parts(self)
    }
}
