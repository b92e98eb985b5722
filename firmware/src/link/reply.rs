//! What the firmware answers ([`Reply`]): acknowledgements, refusals and their reasons,
//! the state, the faults, and the report of each control period ([`Status`]).

use core::fmt;

use serde::{Deserialize, Serialize};

use super::field::{Field, InvalidField};
use super::frame::Counters;
use super::request::RequestKind;
use crate::robot::JOINTS;

#[cfg(doc)]
use super::{FIRMWARE_VERSION, PROTOCOL_VERSION, QueryKind, Request};

/// The scalar the firmware computes in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ScalarKind {
    /// IEEE single precision.
    F32,
    /// IEEE double precision.
    F64,
    /// Fixed point ([`crate::scalar::Fixed`]).
    Fixed,
}

/// The state of the firmware.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum State {
    /// Nothing loaded; holding position.
    Idle,
    /// A motion is loaded and preflighted; waiting for Start.
    Armed,
    /// A motion (or Home) is running.
    Running,
    /// The motion ended; holding its last point.
    Done,
    /// Stopped or held by request; Resume continues.
    Stopped,
    /// A fault is latched; only ClearFault, EmergencyStop, Tick and Query are accepted.
    Faulted,
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            State::Idle => "Idle",
            State::Armed => "Armed",
            State::Running => "Running",
            State::Done => "Done",
            State::Stopped => "Stopped",
            State::Faulted => "Faulted",
        })
    }
}

/// What a preflight check tested.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Check {
    /// The tool point is within reach.
    Reachability,
    /// Every joint stays inside its limits minus the margin.
    JointLimit,
    /// Every joint rate stays inside its speed limit.
    SpeedLimit,
    /// The Jacobian stays well conditioned.
    Singularity,
    /// Tool and links stay out of the keep-out zones.
    KeepOut,
    /// The requested orientation is one a 5-DOF arm can take (theta = atan2(y, x)).
    OrientationInfeasible,
    /// The motion's own parameters (durations, radii, unit axes...).
    Parameters,
    /// Every servo holds the load gravity puts on it (N m): value the torque, limit the stall
    /// torque.
    Load,
}

impl fmt::Display for Check {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Check::Reachability => "reachability",
            Check::JointLimit => "joint limit",
            Check::SpeedLimit => "speed limit",
            Check::Singularity => "singularity",
            Check::KeepOut => "keep-out",
            Check::OrientationInfeasible => "orientation feasibility",
            Check::Parameters => "parameters",
            Check::Load => "servo load (N m)",
        })
    }
}

/// The first point at which a motion failed preflight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PreflightFailure {
    /// The check that failed.
    pub check: Check,
    /// Motion time of the failure (s).
    pub t: f32,
    /// The joint concerned, if one is.
    pub joint: Option<u8>,
    /// The tool (or link) point concerned, frame 0 (m), if one is.
    pub point: Option<[f32; 3]>,
    /// The value that broke the limit (rad, rad/s, m, or a condition number).
    pub value: f32,
    /// The limit.
    pub limit: f32,
}

impl fmt::Display for PreflightFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "preflight {} failed at t = {} s", self.check, self.t)?;
        if let Some(j) = self.joint {
            write!(f, ", joint {}", u16::from(j) + 1)?;
        }
        if let Some([x, y, z]) = self.point {
            write!(f, ", point ({x}, {y}, {z}) m")?;
        }
        write!(f, ": value {}, limit {}", self.value, self.limit)
    }
}

impl core::error::Error for PreflightFailure {}

/// A fault: the firmware stopped on its own. Latched until [`Request::ClearFault`].
/// Joints are numbered from 0 on the wire (joint 1 of the seed is 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Fault {
    /// No tick for more than the configured number of periods while moving.
    Watchdog {
        /// Ticks missed in a row.
        missed_ticks: u16,
    },
    /// A NaN or infinity appeared (in feedback, or in a computed command).
    NonFinite {
        /// Where.
        field: Field,
    },
    /// [`Request::EmergencyStop`] was received.
    EmergencyStop,
    /// Feedback strayed too far from the command.
    Tracking {
        /// The joint (0-based).
        joint: u8,
        /// |q_measured - q_cmd| (rad).
        error: f32,
        /// The largest error allowed (rad).
        limit: f32,
    },
    /// A commanded joint reached its limit.
    JointLimit {
        /// The joint (0-based).
        joint: u8,
        /// The commanded angle (rad).
        value: f32,
        /// The limit it passed (rad).
        limit: f32,
    },
    /// A commanded joint rate exceeded its speed limit.
    SpeedLimit {
        /// The joint (0-based).
        joint: u8,
        /// The commanded rate (rad/s).
        value: f32,
        /// The limit (rad/s).
        limit: f32,
    },
    /// The Jacobian became too badly conditioned to go on.
    Singularity {
        /// Its conditioning (sigma_min / sigma_max, 0 = singular).
        conditioning: f32,
        /// The lowest allowed.
        limit: f32,
    },
    /// The tool or a link entered a keep-out zone.
    KeepOut {
        /// The offending point, frame 0 (m).
        point: [f32; 3],
        /// Its signed clearance (m, negative inside).
        clearance: f32,
    },
    /// Ticks came out of order (a seq went back, or time went backwards).
    TickOrder {
        /// The seq expected (last + 1).
        expected: u32,
        /// The seq received.
        received: u32,
    },
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Fault::Watchdog { missed_ticks } => {
                write!(f, "watchdog: {missed_ticks} ticks missed")
            }
            Fault::NonFinite { field } => write!(f, "{field} is not finite"),
            Fault::EmergencyStop => f.write_str("emergency stop"),
            Fault::Tracking {
                joint,
                error,
                limit,
            } => write!(
                f,
                "tracking error of joint {} = {error} rad exceeds limit {limit} rad",
                u16::from(joint) + 1
            ),
            Fault::JointLimit {
                joint,
                value,
                limit,
            } => write!(
                f,
                "joint {} command {value} rad passes its limit {limit} rad",
                u16::from(joint) + 1
            ),
            Fault::SpeedLimit {
                joint,
                value,
                limit,
            } => write!(
                f,
                "joint {} rate {value} rad/s exceeds its limit {limit} rad/s",
                u16::from(joint) + 1
            ),
            Fault::Singularity {
                conditioning,
                limit,
            } => write!(f, "conditioning {conditioning} below limit {limit}"),
            Fault::KeepOut {
                point: [x, y, z],
                clearance,
            } => write!(
                f,
                "point ({x}, {y}, {z}) m inside a keep-out zone (clearance {clearance} m, limit 0)"
            ),
            Fault::TickOrder { expected, received } => {
                write!(f, "tick seq {received} received, {expected} expected")
            }
        }
    }
}

/// Why a request was refused ([`Reply::Nack`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum NackReason {
    /// The request is not accepted in the current state.
    WrongState {
        /// The current state.
        state: State,
        /// The request refused.
        request: RequestKind,
    },
    /// The firmware cannot take it now (e.g. a preflight is still running).
    Busy,
    /// A field of the motion or of its options is out of range.
    InvalidMotion(InvalidField),
    /// A field of a configuration or calibration is out of range.
    InvalidConfiguration(InvalidField),
    /// The motion failed preflight.
    PreflightFailed(PreflightFailure),
    /// The firmware does not implement this request (or this option of it).
    Unsupported {
        /// The request refused.
        request: RequestKind,
    },
    /// The host speaks another protocol version.
    ProtocolMismatch {
        /// The firmware's [`PROTOCOL_VERSION`].
        supported: u16,
        /// The host's.
        requested: u16,
    },
}

impl fmt::Display for NackReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NackReason::WrongState { state, request } => {
                write!(f, "{request} not accepted in state {state}")
            }
            NackReason::Busy => f.write_str("busy"),
            NackReason::InvalidMotion(e) => write!(f, "invalid motion: {e}"),
            NackReason::InvalidConfiguration(e) => write!(f, "invalid configuration: {e}"),
            NackReason::PreflightFailed(e) => e.fmt(f),
            NackReason::Unsupported { request } => write!(f, "{request} is not supported"),
            NackReason::ProtocolMismatch {
                supported,
                requested,
            } => write!(
                f,
                "protocol version {requested} requested, {supported} supported"
            ),
        }
    }
}

/// Why an acknowledged command was not carried out ([`Reply::NotExecuted`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum NotExecutedReason {
    /// Another request came first (a Stop, an EmergencyStop, a new Load).
    Preempted {
        /// The request that preempted it.
        by: RequestKind,
    },
    /// A fault stopped it.
    Faulted(Fault),
}

impl fmt::Display for NotExecutedReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NotExecutedReason::Preempted { by } => write!(f, "preempted by {by}"),
            NotExecutedReason::Faulted(fault) => write!(f, "fault: {fault}"),
        }
    }
}

/// The firmware's report of one control period ([`Reply::Status`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// The seq of the tick this answers.
    pub seq: u32,
    /// The state after the tick.
    pub state: State,
    /// Motion time (s), 0 when no motion runs.
    pub t: f32,
    /// True while the arm is brought to the motion's start (before motion time runs).
    pub approach: bool,
    /// Commanded joint angles (rad).
    pub q_cmd: [f32; JOINTS],
    /// Commanded joint rates (rad/s).
    pub qdot_cmd: [f32; JOINTS],
    /// Commanded gripper opening (m).
    pub gripper: f32,
    /// Time-scale factor applied near singularities and limits (1 = full speed).
    pub slowdown: f32,
    /// Smallest singular value of the 6x5 Jacobian at the command (mixed units, m and rad;
    /// 0 = singular; ~0.06 typical for the Lynx), for Cartesian motions; 0 otherwise.
    pub conditioning: f32,
    /// The latched fault, if any.
    pub last_fault: Option<Fault>,
    /// Why the last Load failed preflight, if it did.
    pub preflight: Option<PreflightFailure>,
    /// The link's counters.
    pub counters: Counters,
    /// Cost of the last tick (instructions or cycles, as the board measures; 0 = unknown).
    pub tick_cost: u32,
}

/// What the firmware answers (firmware -> host).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Reply {
    /// Answers [`Request::Hello`] and [`QueryKind::Version`].
    Hello {
        /// The firmware's [`PROTOCOL_VERSION`].
        protocol: u16,
        /// [`FIRMWARE_VERSION`].
        firmware: [u8; 3],
        /// The scalar it computes in.
        scalar: ScalarKind,
    },
    /// The request `id` is accepted.
    Ack {
        /// The request's id.
        id: u16,
    },
    /// The request `id` is refused and has no effect.
    Nack {
        /// The request's id.
        id: u16,
        /// Why.
        reason: NackReason,
    },
    /// One control period's report (answers a Tick or [`QueryKind::Status`]).
    Status(Status),
    /// The acknowledged request `id` has been carried out (a motion ran to its end).
    Executed {
        /// The request's id.
        id: u16,
    },
    /// The acknowledged request `id` will not be carried out.
    NotExecuted {
        /// The request's id.
        id: u16,
        /// Why.
        reason: NotExecutedReason,
    },
    /// Answers [`QueryKind::Counters`].
    Counters(Counters),
}
