//! Trajectories: the motions of [`crate::motion`] as functions of time that give the
//! reference pose (or joint angles) and its rates.
//!
//! A [`Motion`] is built once from a [`MotionSpec`] (validated: every parameter finite and
//! in range, so that sampling never overflows in fixed point) and then sampled at any t.
//! Cartesian motions give position, velocity, the Euler angles (theta, phi, psi) with their
//! rates, the rotation and omega = W (theta', phi', psi') in frame 0. theta is never free:
//! it is atan2(y, x) of the tool point (the seed's equation 5) and its rate equation 6,
//! theta' = (x y' - y x') / (x^2 + y^2). Before t = 0 a motion holds its start, after its
//! duration its end.

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use core::fmt;

use heapless::Vec;
use nalgebra::Vector3;

use crate::motion::{
    CartesianWaypoint, JointWaypoint, MAX_WAYPOINTS, MotionSpec, Orientation, Pitch, Roll,
    TimeScaling,
};
use crate::orientation::{Euler, EulerTrig, OrientationError};
use crate::robot::{JOINTS, Joints, Robot};
use crate::scalar::{Real, atan2, from_f32, from_f64, hypot, is_finite, to_f32, wrap_angle};

mod law;
mod parameter;
mod scaling;
#[cfg(test)]
mod tests;
mod validation;

pub use parameter::Parameter;

/// Largest |coordinate| of a point in a motion (m).
pub const MAX_COORDINATE: f32 = 10.0;
/// Longest duration of a motion or segment (s).
pub const MAX_DURATION: f32 = 600.0;
/// Shortest duration of a motion or segment (s).
pub const MIN_DURATION: f32 = 1e-3;
/// Largest |angular rate| of a circle, pitch or roll oscillation, or roll ramp (rad/s).
pub const MAX_RATE: f32 = 100.0;
/// Largest |angle| parameter (rad).
pub const MAX_ANGLE: f32 = 100.0;
/// Largest total phase |omega| * duration of a periodic term (rad): 100 turns.
pub const MAX_PHASE: f32 = 628.0;
/// Largest tool speed a Cartesian motion may ask for (m/s): far beyond the arm (about
/// 1 m/s at its speed limits), and it keeps fixed-point products in range.
pub const MAX_SPEED: f32 = 10.0;
/// Closest the tool point may come to the base axis, where theta = atan2(y, x) is undefined (m).
pub const MIN_AXIS_DISTANCE: f64 = 1e-3;

/// Why a motion was refused or could not be sampled. Every variant names the field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrajectoryError {
    /// A parameter is NaN or infinite.
    NotFinite {
        /// The field.
        field: Parameter,
    },
    /// A parameter is outside its range.
    OutOfRange {
        /// The field.
        field: Parameter,
        /// Its value.
        value: f32,
        /// The bound it passes.
        limit: f32,
    },
    /// Too few waypoints (at least 2).
    TooFewWaypoints {
        /// How many were given.
        count: usize,
    },
    /// The circle's axes u and v are not orthonormal.
    NotOrthonormal {
        /// Largest deviation of |u|, |v| from 1 and of u.v from 0.
        deviation: f32,
    },
    /// The tool point passes the base axis, where the yaw theta = atan2(y, x) is undefined.
    OnBaseAxis {
        /// Time of the sample (s).
        t: f32,
        /// Distance from the axis (m).
        distance: f32,
    },
    /// The pitch reaches +-pi/2.
    Orientation(OrientationError),
}

impl fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TrajectoryError::NotFinite { field } => {
                write!(f, "motion field `{field}` is not a finite number")
            }
            TrajectoryError::OutOfRange {
                field,
                value,
                limit,
            } => {
                write!(
                    f,
                    "motion field `{field}` = {value} is beyond its limit {limit}"
                )
            }
            TrajectoryError::TooFewWaypoints { count } => {
                write!(f, "motion has {count} waypoints, at least 2 needed")
            }
            TrajectoryError::NotOrthonormal { deviation } => {
                write!(
                    f,
                    "circle axes u, v are not orthonormal (deviation {deviation:.2e} > 1e-3)"
                )
            }
            TrajectoryError::OnBaseAxis { t, distance } => write!(
                f,
                "at t = {t:.3} s the tool point is {:.2} mm from the base axis, where theta = atan2(y, x) is undefined",
                distance * 1e3
            ),
            TrajectoryError::Orientation(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for TrajectoryError {}

/// A Cartesian reference at one instant, frame 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianSample<T: Real> {
    /// Tool point (m).
    pub position: Vector3<T>,
    /// Its velocity (m/s).
    pub velocity: Vector3<T>,
    /// Euler angles (theta = atan2(y, x)).
    pub euler: Euler<T>,
    /// Their rates (rad/s).
    pub euler_rates: Vector3<T>,
    /// R = R0 Rx(theta) Ry(phi) Rz(psi).
    pub rotation: nalgebra::Matrix3<T>,
    /// Angular velocity, omega = W euler_rates (rad/s).
    pub omega: Vector3<T>,
}

/// A joint-space reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSample<T: Real> {
    /// Joint angles (rad).
    pub q: Joints<T>,
    /// Joint rates (rad/s); zero for [`TimeScaling::Step`], whose target jumps.
    pub qdot: Joints<T>,
}

/// A reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sample<T: Real> {
    /// Tool pose and twist.
    Cartesian(CartesianSample<T>),
    /// Joint angles and rates.
    Joint(JointSample<T>),
}

/// Anything that gives a reference at time t.
pub trait Trajectory<T: Real> {
    /// Duration (s); samples after it hold the end.
    fn duration(&self) -> T;
    /// The reference at `t` (s).
    fn sample(&self, t: T) -> Result<Sample<T>, TrajectoryError>;
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum PitchLaw<T: Real> {
    Constant(T),
    Sine { offset: T, amplitude: T, omega: T },
    MaxWorkspace { d1: T },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RollLaw<T: Real> {
    Linear { start: T, rate: T },
    Sine { offset: T, amplitude: T, omega: T },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct OrientationLaw<T: Real> {
    pitch: PitchLaw<T>,
    roll: RollLaw<T>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct CartesianPoint<T: Real> {
    position: Vector3<T>,
    pitch: T,
    roll: T,
    duration: T,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct JointPoint<T: Real> {
    q: Joints<T>,
    duration: T,
}

#[derive(Debug, Clone, PartialEq)]
enum Kind<T: Real> {
    Line {
        start: Vector3<T>,
        end: Vector3<T>,
        orientation: OrientationLaw<T>,
    },
    Circle {
        center: Vector3<T>,
        radius: T,
        u: Vector3<T>,
        v: Vector3<T>,
        omega: T,
        phase: T,
        orientation: OrientationLaw<T>,
    },
    JointVelocity {
        start: Joints<T>,
        qdot: Joints<T>,
    },
    Blend {
        from: Joints<T>,
        to: Joints<T>,
    },
    JointWaypoints {
        points: Vec<JointPoint<T>, MAX_WAYPOINTS>,
        scaling: TimeScaling,
    },
    CartesianWaypoints {
        points: Vec<CartesianPoint<T>, MAX_WAYPOINTS>,
        scaling: TimeScaling,
    },
}

/// A validated motion in the firmware's scalar: one of the built-ins of [`MotionSpec`].
#[derive(Debug, Clone, PartialEq)]
pub struct Motion<T: Real> {
    kind: Kind<T>,
    duration: T,
    /// For [`MotionSpec::JointVelocity`]: the joint whose limit ends the motion, if one does.
    stopping_joint: Option<usize>,
}

/// The seed's motions, for tests across the crate.
#[cfg(test)]
pub(crate) mod tests_support {
    use crate::motion::{MotionSpec, Orientation, Pitch, Roll};

    /// The seed's line (section 4.5.1) in frame 0, its z measured from `z0` (d1 for the
    /// shoulder frame, 0 for the base frame as written).
    pub(crate) fn seed_line(z0: f32) -> MotionSpec {
        MotionSpec::Line {
            start: [0.3, -0.15, -0.1 + z0],
            end: [0.3, 0.0, 0.1 + z0],
            duration: 1.0,
            orientation: Orientation::LEVEL,
        }
    }

    /// The seed's circle (section 4.5.2), z from `z0`.
    pub(crate) fn seed_circle(z0: f32) -> MotionSpec {
        MotionSpec::Circle {
            center: [0.3, 0.0, z0],
            radius: 0.1,
            u: [0.0, 0.0, 1.0],
            v: [0.0, 1.0, 0.0],
            omega: 2.0,
            phase: 0.0,
            duration: core::f32::consts::PI,
            orientation: Orientation::LEVEL,
        }
    }

    /// The seed's orientation circle (section 4.5.3), z from the shoulder.
    pub(crate) fn seed_orientation_circle() -> MotionSpec {
        let mut c = seed_circle(0.0762);
        if let MotionSpec::Circle { orientation, .. } = &mut c {
            *orientation = Orientation {
                pitch: Pitch::Sine {
                    offset: 0.0,
                    amplitude: core::f32::consts::PI / 8.0,
                    omega: 2.0,
                },
                roll: Roll::Linear {
                    start: 0.0,
                    rate: 5.0,
                },
            };
        }
        c
    }
}
