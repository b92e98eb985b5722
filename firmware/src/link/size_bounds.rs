//! Largest postcard encodings, summed field by field (varints at their widest:
//! u16 3 bytes, u32 5, u64 10; f32 4; enum tags, Option tags and short lengths 1).
//! `postcard`'s own `MaxSize` is experimental and has no heapless 0.9 support; the sums
//! are checked by tests that encode worst-case values and compare exactly.

#[cfg(doc)]
use super::{Envelope, Reply};

use crate::motion::MAX_WAYPOINTS;

use super::request::MAX_KEEP_OUT_BOXES;

const TAG: usize = 1;
const U8: usize = 1;
const U16: usize = 3;
const U32: usize = 5;
const F32: usize = 4;
const VEC3: usize = 3 * F32;
const JOINTS: usize = crate::robot::JOINTS * F32;

// crate::motion: the largest variant of each enum.
const PITCH: usize = TAG + 3 * F32;
const ROLL: usize = TAG + 3 * F32;
const ORIENTATION: usize = PITCH + ROLL;
const LINE: usize = VEC3 + VEC3 + F32 + ORIENTATION;
const CIRCLE: usize = VEC3 + F32 + VEC3 + VEC3 + 3 * F32 + ORIENTATION;
const JOINT_VELOCITY: usize = JOINTS + F32;
const JOINT_WAYPOINTS: usize = TAG + MAX_WAYPOINTS * (JOINTS + F32) + TAG;
const CARTESIAN_WAYPOINTS: usize = TAG + MAX_WAYPOINTS * (VEC3 + 3 * F32) + TAG;
pub(crate) const MOTION: usize = TAG
    + max(
        max(LINE, CIRCLE),
        max(JOINT_VELOCITY, max(JOINT_WAYPOINTS, CARTESIAN_WAYPOINTS)),
    );

const TRACKER: usize = TAG + 2 * F32;
const LOAD_OPTIONS: usize = TRACKER + 4 * F32 + TAG;
const KEEP_OUT: usize = TAG + F32 + TAG + MAX_KEEP_OUT_BOXES * 2 * VEC3;
/// `Option<GravityModel>`: three segments of mass, along and offset, and the payload.
const GRAVITY: usize = TAG + 3 * 3 * F32 + F32;
const CONFIGURATION: usize = U32 + U16 + KEEP_OUT + GRAVITY;
// crate::servo: channel u8, zero f32, ratio f32, direction i8 (one byte), two u16.
/// `Option<Holding>`: compliance, dead band, stall torque, lag.
const HOLDING: usize = TAG + 4 * F32;
const JOINT_CHANNEL: usize = U8 + 2 * F32 + 1 + 2 * U16 + HOLDING;
const GRIPPER_CHANNEL: usize = U8 + 2 * F32 + 2 * U16;
pub(crate) const CALIBRATION: usize = crate::robot::JOINTS * JOINT_CHANNEL + GRIPPER_CHANNEL;
const REQUEST: usize = TAG
    + max(
        max(U16, MOTION + LOAD_OPTIONS),
        max(
            U32 + TAG + JOINTS,
            max(CONFIGURATION, max(TAG, CALIBRATION)),
        ),
    );
/// Largest encoded [`Envelope`].
const ENVELOPE: usize = U16 + REQUEST;

const INVALID_FIELD: usize = TAG + TAG + U8 + F32 + TAG + F32;
const PREFLIGHT: usize = TAG + F32 + TAG + U8 + TAG + VEC3 + 2 * F32;
const FAULT: usize = TAG + max(VEC3 + F32, max(U8 + 2 * F32, 2 * U32));
const NACK_REASON: usize = TAG + max(max(2 * TAG, INVALID_FIELD), max(PREFLIGHT, 2 * U16));
const NOT_EXECUTED_REASON: usize = TAG + max(TAG, FAULT);
/// Largest encoded [`crate::link::Counters`].
pub(crate) const COUNTERS: usize = crate::link::Counters::FIELDS * U32;
const STATUS: usize = U32
    + TAG
    + F32
    + TAG
    + JOINTS
    + JOINTS
    + 3 * F32
    + (TAG + FAULT)
    + (TAG + PREFLIGHT)
    + COUNTERS
    + U32;
/// Largest encoded [`Reply`].
const REPLY: usize = TAG
    + max(
        max(U16 + 3 * U8 + TAG, U16 + NACK_REASON),
        max(STATUS, max(U16 + NOT_EXECUTED_REASON, COUNTERS)),
    );

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}

/// Largest postcard encoding of an [`Envelope`] (bytes, before CRC and COBS).
pub const MAX_REQUEST_LEN: usize = ENVELOPE;
/// Largest postcard encoding of a [`Reply`] (bytes, before CRC and COBS).
pub const MAX_REPLY_LEN: usize = REPLY;
