//! The SSC-32 servo wire, firmware side: per-channel calibration and command encoding.
//!
//! A servo is driven by a pulse width in microseconds. Each channel's calibration maps the
//! joint angle onto that pulse, `pulse = zero_us + direction * degrees(angle) / deg_per_us`
//! (ARCHITECTURE.md, calibration), bounded to the channel's `[min_us, max_us]`, itself inside the
//! SSC-32's 500..=2500 us.
//!
//! [`Calibration`] is the plain data (stored in a file, sent on the host link);
//! [`Servos`] is the validated form that does the conversions. A [`Pulse`] can only come out
//! of those conversions, which clamp into the channel's range, so a pulse outside the
//! calibrated range cannot be expressed, let alone sent. A NaN input is refused with
//! [`ConvertError::NotANumber`] rather than mapped to any pulse: the caller decides (the
//! safe reaction is to hold the last pulse sent, or to send [`Command::Stop`]).
//! Infinities saturate at the range's ends, like every other out-of-range value.
//!
//! The per-call arithmetic is done in `f32` whatever the scalar `T` of the caller: the
//! wire is integer microseconds, and `f32` resolves 1/4000 us at 2500 us.
//!
//! [`Command`] encodes the SSC-32U ASCII commands into a caller-provided buffer, all or
//! nothing: either the whole command is written and its length returned, or nothing is
//! written and [`EncodeError::BufferFull`] says how many bytes it needed.

use core::fmt;
use core::num::NonZeroU16;

use crate::robot::{JOINTS, Joints};
use crate::scalar::{Real, from_f32, to_f32};

mod calibration;
mod conversion;
mod ssc32;
#[cfg(test)]
mod tests;

pub use calibration::{
    COMPLIANCE_MAX, Calibration, CalibrationError, CalibrationField, DEADBAND_MAX_US,
    GripperChannel, Holding, JointChannel, LAG_MAX_S, Measured, STALL_TORQUE_MAX, STALL_TORQUE_MIN,
};
pub use conversion::{ArmMove, ChannelMove, GripperServo, GripperTarget, JointServo, Servos};
pub use ssc32::{Command, EncodeError, Limp};

/// Number of servo channels of the SSC-32 (numbered 0..=31).
pub const CHANNELS: u8 = 32;
/// Shortest pulse the SSC-32 outputs (us).
pub const PULSE_MIN_US: u16 = 500;
/// Longest pulse the SSC-32 outputs (us).
pub const PULSE_MAX_US: u16 = 2500;
/// Servo channels of the arm: the joints and the gripper.
pub const ARM_CHANNELS: usize = JOINTS + 1;

/// Smallest accepted joint ratio (deg/us): below it a 2000 us sweep turns less than 20 deg.
pub const DEG_PER_US_MIN: f32 = 0.01;
/// Largest accepted joint ratio (deg/us): above it one microsecond turns more than 1 deg.
/// The two bounds catch unit slips (rad/us, us/deg) in a calibration file.
pub const DEG_PER_US_MAX: f32 = 1.0;
/// Smallest accepted gripper ratio magnitude (mm/us).
pub const MM_PER_US_MIN: f32 = 0.001;
/// Largest accepted gripper ratio magnitude (mm/us).
pub const MM_PER_US_MAX: f32 = 1.0;

const DEG_PER_RAD: f32 = 180.0 / core::f32::consts::PI;
const RAD_PER_DEG: f32 = core::f32::consts::PI / 180.0;
const MM_PER_M: f32 = 1000.0;

/// Names of the arm's servos in error messages, in calibration order.
const SERVO_NAMES: [&str; ARM_CHANNELS] = [
    "joint 1", "joint 2", "joint 3", "joint 4", "joint 5", "gripper",
];

/// An SSC-32 channel number, 0..=31.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Channel(u8);

/// A channel number beyond the SSC-32's 32 channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelError {
    /// The refused number.
    pub value: u8,
}

impl fmt::Display for ChannelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "servo channel {} is beyond the SSC-32's highest channel {}",
            self.value,
            CHANNELS - 1
        )
    }
}

impl core::error::Error for ChannelError {}

impl Channel {
    /// The channel `number`, if the SSC-32 has it.
    pub const fn new(number: u8) -> Result<Channel, ChannelError> {
        if number < CHANNELS {
            Ok(Channel(number))
        } else {
            Err(ChannelError { value: number })
        }
    }

    /// The channel's number, 0..=31.
    pub const fn number(self) -> u8 {
        self.0
    }
}

/// A conversion refused its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvertError {
    /// The input is NaN: no pulse or speed is made, the caller decides (hold the last pulse).
    NotANumber {
        /// The servo's channel.
        channel: u8,
        /// What was converted: "angle", "speed", "opening", "gripper speed".
        quantity: &'static str,
    },
}

impl fmt::Display for ConvertError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ConvertError::NotANumber { channel, quantity } => write!(
                f,
                "servo channel {channel}: {quantity} is NaN, no pulse made (hold the last one)"
            ),
        }
    }
}

impl core::error::Error for ConvertError {}

/// A pulse width for one channel, inside that channel's calibrated range: made only by the
/// conversions of [`JointServo`] and [`GripperServo`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pulse {
    channel: Channel,
    us: u16,
}

impl Pulse {
    /// The channel this pulse is for.
    pub const fn channel(self) -> Channel {
        self.channel
    }

    /// The pulse width (us), within the channel's `[min_us, max_us]`.
    pub const fn us(self) -> u16 {
        self.us
    }
}

/// An SSC-32 `S` value: speed of the pulse width in us/s, at least 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Speed(NonZeroU16);

impl Speed {
    /// A speed of `us_per_s` us/s (any non-zero value is a legal `S`).
    pub const fn new(us_per_s: NonZeroU16) -> Speed {
        Speed(us_per_s)
    }

    /// The speed in us/s.
    pub const fn us_per_s(self) -> u16 {
        self.0.get()
    }

    /// `|value| / ratio` us/s rounded to nearest, at least 1 and at most 65535.
    fn from_rate(
        channel: u8,
        quantity: &'static str,
        us_per_s: f32,
    ) -> Result<Speed, ConvertError> {
        if us_per_s.is_nan() {
            return Err(ConvertError::NotANumber { channel, quantity });
        }
        let s = libm::roundf(us_per_s.abs()).clamp(1.0, f32::from(u16::MAX));
        // `as` saturates; `s` is already whole and in 1..=65535.
        Ok(Speed(NonZeroU16::new(s as u16).unwrap_or(NonZeroU16::MIN)))
    }
}

/// The pulse width in microseconds of a `QP` reply byte (the board answers pw / 10).
pub const fn query_reply_us(reply: u8) -> u16 {
    reply as u16 * 10
}
