//! What the host asks the arm to do, as plain data: the motion specifications that travel on
//! the host link and that [`crate::trajectory`] turns into samplers.
//!
//! Everything here is in frame 0 (the base, d1 included), SI units, `f32` on the wire
//! whatever scalar the firmware computes in. A spec says *what*, never *how*: validation
//! and sampling live in [`crate::trajectory`].

use heapless::Vec;
use serde::{Deserialize, Serialize};

/// Most waypoints one motion may carry (the start counts as one).
pub const MAX_WAYPOINTS: usize = 8;

/// Pitch of the approach axis (the seed's Euler angle phi) along a Cartesian motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Pitch {
    /// phi held constant (rad).
    Constant(f32),
    /// phi(t) = offset + amplitude sin(omega t) (rad, rad, rad/s); the seed's pi/8 sin 2t.
    Sine {
        /// Mean pitch (rad).
        offset: f32,
        /// Amplitude (rad).
        amplitude: f32,
        /// Angular frequency (rad/s).
        omega: f32,
    },
    /// The seed's 'maximum workspace' pitch (its equation 7, written for frame 0): the
    /// approach axis points through the shoulder, phi = atan2(z - d1, sqrt(x^2 + y^2)).
    MaxWorkspace,
}

/// Roll about the approach axis (the seed's Euler angle psi) along a Cartesian motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Roll {
    /// psi(t) = start + rate t (rad, rad/s); constant when rate = 0, the seed's 5t when 5.
    Linear {
        /// psi at t = 0 (rad).
        start: f32,
        /// d psi / dt (rad/s).
        rate: f32,
    },
    /// psi(t) = offset + amplitude sin(omega t).
    Sine {
        /// Mean roll (rad).
        offset: f32,
        /// Amplitude (rad).
        amplitude: f32,
        /// Angular frequency (rad/s).
        omega: f32,
    },
}

/// Orientation along a Cartesian motion. The yaw theta is not free: a 5-DOF Lynx can only
/// point its approach axis through the base axis, so theta = atan2(y, x) always.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Orientation {
    /// Pitch phi.
    pub pitch: Pitch,
    /// Roll psi.
    pub roll: Roll,
}

impl Orientation {
    /// Approach axis horizontal, no roll: the seed's phi = psi = 0.
    pub const LEVEL: Orientation = Orientation {
        pitch: Pitch::Constant(0.0),
        roll: Roll::Linear {
            start: 0.0,
            rate: 0.0,
        },
    };
}

/// How a point-to-point segment is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeScaling {
    /// Quintic polynomial: zero velocity and acceleration at both ends.
    Quintic,
    /// Trapezoidal velocity: constant acceleration for the first and last quarter of the
    /// segment, cruise between.
    Trapezoidal,
    /// Position control as the seed describes it: the target jumps to the next waypoint at
    /// the start of each segment and the servos get there as fast as they can.
    Step,
}

/// One Cartesian waypoint: where to be, how to be oriented, and how long the segment that
/// ends here lasts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartesianWaypoint {
    /// Tool point in frame 0 (m).
    pub position: [f32; 3],
    /// Pitch phi at this waypoint (rad).
    pub pitch: f32,
    /// Roll psi at this waypoint (rad).
    pub roll: f32,
    /// Duration of the segment that ends here (s); ignored for the first waypoint.
    pub duration: f32,
}

/// One joint-space waypoint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointWaypoint {
    /// Joint angles (rad).
    pub q: [f32; 5],
    /// Duration of the segment that ends here (s); ignored for the first waypoint.
    pub duration: f32,
}

/// A motion, as the host sends it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MotionSpec {
    /// Straight line from `start` to `end` at constant speed over `duration` (seed 4.5.1).
    Line {
        /// Start of the tool point (m).
        start: [f32; 3],
        /// End of the tool point (m).
        end: [f32; 3],
        /// Duration (s).
        duration: f32,
        /// Orientation along the line.
        orientation: Orientation,
    },
    /// Circle p(t) = center + radius (cos(omega t + phase) u + sin(omega t + phase) v)
    /// (seed 4.5.2 and 4.5.3: u = z0, v = y0, omega = 2 rad/s).
    Circle {
        /// Centre (m).
        center: [f32; 3],
        /// Radius (m).
        radius: f32,
        /// First in-plane unit axis.
        u: [f32; 3],
        /// Second in-plane unit axis, orthogonal to `u`.
        v: [f32; 3],
        /// Angular rate (rad/s).
        omega: f32,
        /// Phase at t = 0 (rad).
        phase: f32,
        /// Duration (s).
        duration: f32,
        /// Orientation along the circle.
        orientation: Orientation,
    },
    /// Every joint at a constant rate from where the arm is, until the first joint reaches
    /// its limit or `max_duration` passes (seed 4.4).
    JointVelocity {
        /// Joint rates (rad/s).
        qdot: [f32; 5],
        /// Upper bound on the duration (s).
        max_duration: f32,
    },
    /// Point-to-point moves through joint-space waypoints.
    JointWaypoints {
        /// The waypoints; the first is where the motion starts.
        points: Vec<JointWaypoint, MAX_WAYPOINTS>,
        /// Timing of every segment.
        scaling: TimeScaling,
    },
    /// Point-to-point straight lines through Cartesian waypoints.
    CartesianWaypoints {
        /// The waypoints; the first is where the motion starts.
        points: Vec<CartesianWaypoint, MAX_WAYPOINTS>,
        /// Timing of every segment.
        scaling: TimeScaling,
    },
}
