//! The arm's static gravity model: what its weight, and a payload's, asks of each servo.
//!
//! Joints 2, 3 and 4 turn about parallel horizontal axes, so the torque gravity puts on each
//! is the weight of everything beyond it times its horizontal distance from the axis, in the
//! arm's plane. Joint 1 turns about the vertical and joint 5 about the approach axis, on
//! which the model's masses lie: gravity puts no torque on either.
//!
//! [`GravityModel`] is the plain `f32` data a host sends (`Configuration::gravity`); [`Gravity`]
//! is it validated, in the firmware's scalar. Each segment's centre of mass is given in its
//! own frame: `along` from its joint towards the next, `offset` square to that in the arm's
//! plane, towards the top when the segment points forward level.

use core::fmt;

use serde::{Deserialize, Serialize};

use crate::robot::{Joints, Robot};
use crate::scalar::{Real, from_f32};

/// Standard gravity (m/s^2).
pub const STANDARD_GRAVITY: f32 = 9.806_65;
/// Heaviest segment or payload a model may give (kg): beyond any AL5D-class arm.
pub const MAX_MASS: f32 = 5.0;
/// Farthest a centre of mass may lie from its joint (m), along or across.
pub const MAX_REACH: f32 = 1.0;

/// One moving segment's mass and where its centre is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Mass (kg).
    pub mass: f32,
    /// Centre of mass from the segment's joint towards the next joint (m).
    pub along: f32,
    /// Centre of mass square to `along` in the arm's plane (m), towards the top when the
    /// segment points forward level.
    pub offset: f32,
}

/// The masses gravity pulls on, beyond the shoulder, in plain `f32`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GravityModel {
    /// Shoulder to elbow: turns with q2.
    pub upper_arm: Segment,
    /// Elbow to wrist: turns with q2 + q3.
    pub forearm: Segment,
    /// Wrist to fingers, the gripper included: turns with q2 + q3 + q4.
    pub hand: Segment,
    /// A mass held at the tool point (kg): a part in the gripper, a tool.
    pub payload: f32,
}

impl GravityModel {
    /// The Lynx arm as `assets/lynx.urdf` describes it (its links' `inertial` masses and
    /// origins): link2 is the upper arm, link3 the forearm, and link4, link5 and both fingers
    /// together the hand, whose centre is their masses' mean (0.1505 kg, 42.05 mm beyond the
    /// wrist). No payload.
    pub const LYNX: GravityModel = GravityModel {
        upper_arm: Segment {
            mass: 0.2,
            along: 0.113_19,
            offset: 0.0,
        },
        forearm: Segment {
            mass: 0.115,
            along: 0.138_46,
            offset: 0.0,
        },
        hand: Segment {
            mass: 0.1505,
            along: 0.042_047,
            offset: 0.0,
        },
        payload: 0.0,
    };

    /// The same arm holding `payload` kg at the tool point.
    pub const fn with_payload(mut self, payload: f32) -> GravityModel {
        self.payload = payload;
        self
    }

    /// Checks every field against its range; the first bad field is named.
    pub fn check(&self) -> Result<(), GravityError> {
        let reach = [-MAX_REACH, MAX_REACH];
        for (s, name) in [
            (&self.upper_arm, SegmentName::UpperArm),
            (&self.forearm, SegmentName::Forearm),
            (&self.hand, SegmentName::Hand),
        ] {
            check(GravityField::Mass(name), s.mass, [0.0, MAX_MASS])?;
            check(GravityField::Along(name), s.along, reach)?;
            check(GravityField::Offset(name), s.offset, reach)?;
        }
        check(GravityField::Payload, self.payload, [0.0, MAX_MASS])
    }
}

/// The fields of a [`GravityModel`], as errors name them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum GravityField {
    /// A segment's `mass`.
    Mass(SegmentName),
    /// A segment's `along`.
    Along(SegmentName),
    /// A segment's `offset`.
    Offset(SegmentName),
    /// The `payload`.
    Payload,
}

/// The three segments of a [`GravityModel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SegmentName {
    /// `upper_arm`.
    UpperArm,
    /// `forearm`.
    Forearm,
    /// `hand`.
    Hand,
}

impl fmt::Display for GravityField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let segment = |s: &SegmentName| match s {
            SegmentName::UpperArm => "upper_arm",
            SegmentName::Forearm => "forearm",
            SegmentName::Hand => "hand",
        };
        match self {
            GravityField::Mass(s) => write!(f, "gravity.{}.mass", segment(s)),
            GravityField::Along(s) => write!(f, "gravity.{}.along", segment(s)),
            GravityField::Offset(s) => write!(f, "gravity.{}.offset", segment(s)),
            GravityField::Payload => f.write_str("gravity.payload"),
        }
    }
}

/// Why a gravity model was refused: the field, its value and the range it must lie in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GravityError {
    /// The field.
    pub field: GravityField,
    /// Its value.
    pub value: f32,
    /// The range it must lie in, inclusive.
    pub range: [f32; 2],
}

impl fmt::Display for GravityError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} = {} is outside [{}, {}]",
            self.field, self.value, self.range[0], self.range[1]
        )
    }
}

impl core::error::Error for GravityError {}

fn check(field: GravityField, value: f32, range: [f32; 2]) -> Result<(), GravityError> {
    // `contains` is false for NaN, so a NaN is refused with its field too.
    if (range[0]..=range[1]).contains(&value) {
        Ok(())
    } else {
        Err(GravityError {
            field,
            value,
            range,
        })
    }
}

/// A segment in the firmware's scalar, its weight folded in (N and m).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Weight<T: Real> {
    newtons: T,
    along: T,
    offset: T,
}

/// A validated gravity model in the firmware's scalar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gravity<T: Real> {
    upper_arm: Weight<T>,
    forearm: Weight<T>,
    hand: Weight<T>,
    payload: T,
}

impl<T: Real> Gravity<T> {
    /// Checks every field of `model` and converts it; the first bad field is named.
    pub fn new(model: &GravityModel) -> Result<Self, GravityError> {
        model.check()?;
        let g = from_f32::<T>(STANDARD_GRAVITY);
        let weight = |s: &Segment| Weight {
            newtons: from_f32::<T>(s.mass) * g,
            along: from_f32(s.along),
            offset: from_f32(s.offset),
        };
        let upper_arm = weight(&model.upper_arm);
        let forearm = weight(&model.forearm);
        let hand = weight(&model.hand);
        Ok(Gravity {
            upper_arm,
            forearm,
            hand,
            payload: from_f32::<T>(model.payload) * g,
        })
    }

    /// The torque gravity puts on each joint at `q` (N m): positive turns the joint towards
    /// larger angles, so a servo holding still sags that way.
    // Not inlined: the control step and preflight share one copy of its sines and cosines.
    #[inline(never)]
    pub fn torques(&self, robot: &Robot<T>, q: &Joints<T>) -> Joints<T> {
        // Only the pitch joints' sums matter: three sines and cosines, not Trig's six.
        let pitch = |n: usize| q.iter().skip(1).take(n).fold(T::zero(), |a, &b| a + b);
        let (s2, c2) = pitch(1).sincos();
        let (s23, c23) = pitch(2).sincos();
        let (s234, c234) = pitch(3).sincos();
        // Horizontal distances from the base axis in the arm's plane (m). The upper arm
        // points along (s2, c2) in (forward, up) and its square along (-c2, s2); the forearm
        // along (c23, -s23), square (s23, c23); the hand the same at q2 + q3 + q4.
        let (u, f, h) = (&self.upper_arm, &self.forearm, &self.hand);
        // `times`: `*`'s bits, without the M0's 64-bit multiply calls (once a tick).
        let elbow = robot.a2.times(s2);
        let wrist = elbow + robot.a3.times(c23);
        let tool = wrist + robot.d5.times(c234);
        let upper_x = u.along.times(s2) - u.offset.times(c2);
        let fore_x = f.along.times(c23) + f.offset.times(s23);
        let hand_x = h.along.times(c234) + h.offset.times(s234);
        // Each joint carries the moments of everything beyond it about its own axis.
        let at_wrist = h.newtons.times(hand_x) + self.payload.times(tool - wrist);
        let beyond_wrist = h.newtons + self.payload;
        let at_elbow = f.newtons.times(fore_x) + at_wrist + beyond_wrist.times(wrist - elbow);
        let beyond_elbow = f.newtons + beyond_wrist;
        let at_shoulder = u.newtons.times(upper_x) + at_elbow + beyond_elbow.times(elbow);
        let mut tau = Joints::zeros();
        for (slot, value) in tau
            .iter_mut()
            .zip([T::zero(), at_shoulder, at_elbow, at_wrist])
        {
            *slot = value;
        }
        tau
    }
}
