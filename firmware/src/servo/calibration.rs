//! Calibration of the arm's servo channels: the plain data a user edits, and its checks.

use core::fmt;

use serde::{Deserialize, Serialize};

use super::*;

/// Calibration of one joint's servo channel, plain data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointChannel {
    /// SSC-32 channel, 0..=31.
    pub channel: u8,
    /// Pulse at zero angle (us).
    pub zero_us: f32,
    /// Degrees turned per microsecond of pulse, > 0 (the sign lives in `direction`).
    pub deg_per_us: f32,
    /// +1 when a longer pulse turns the joint positively, -1 when it turns it negatively.
    pub direction: i8,
    /// Shortest pulse this channel may be sent (us, 500..=2500).
    pub min_us: u16,
    /// Longest pulse this channel may be sent (us, 500..=2500).
    pub max_us: u16,
    /// How the servo holds a load, if measured: the firmware then pre-compensates its sag
    /// under the arm's weight, and preflight refuses a load beyond its stall torque.
    #[serde(default)]
    pub holding: Option<Holding>,
}

/// How a joint's servo holds a load at its output, plain data.
///
/// A hobby servo loaded by a torque rests short of its pulse: half its dead band (it does
/// not drive inside it), plus the torque over its holding stiffness beyond the band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Holding {
    /// Deflection per N m of load beyond the dead band (rad / N m): one over the holding
    /// stiffness, 0..=`COMPLIANCE_MAX`.
    pub compliance: f32,
    /// The whole dead band (us), 0..=`DEADBAND_MAX_US`.
    pub deadband_us: f32,
    /// Stall torque (N m), the most the servo holds, `STALL_TORQUE_MIN`..=`STALL_TORQUE_MAX`.
    pub stall_torque: f32,
    /// Time constant of the servo's position loop (s), 0..=`LAG_MAX_S`: one over its gain.
    /// Moving at a speed, the servo needs an error of that speed times this, and its motor
    /// gives `lag_s / compliance` N m per rad/s it falls behind; which side of its dead band
    /// it runs on is then the motion's as much as the load's. 0: the load's alone.
    pub lag_s: f32,
}

/// Largest [`Holding::compliance`] (rad / N m): a servo softer than 10 N m/rad holds nothing.
pub const COMPLIANCE_MAX: f32 = 0.1;
/// Largest [`Holding::deadband_us`] (us): hobby servos give 1..8 us.
pub const DEADBAND_MAX_US: f32 = 50.0;
/// Largest [`Holding::lag_s`] (s): a loop slower than 0.1 s would not follow the 20 ms frames.
pub const LAG_MAX_S: f32 = 0.1;
/// Smallest [`Holding::stall_torque`] (N m).
pub const STALL_TORQUE_MIN: f32 = 0.01;
/// Largest [`Holding::stall_torque`] (N m): beyond the largest hobby servos.
pub const STALL_TORQUE_MAX: f32 = 50.0;

/// Calibration of the gripper's servo channel, plain data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GripperChannel {
    /// SSC-32 channel, 0..=31.
    pub channel: u8,
    /// Pulse at zero opening (us).
    pub zero_us: f32,
    /// Millimetres of opening per microsecond of pulse, signed (negative: a longer pulse closes).
    pub mm_per_us: f32,
    /// Shortest pulse this channel may be sent (us, 500..=2500).
    pub min_us: u16,
    /// Longest pulse this channel may be sent (us, 500..=2500).
    pub max_us: u16,
}

/// The SSC-32 calibration of one arm: the five joints, then the gripper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Joint channels, joint 1 (base) first.
    pub joints: [JointChannel; JOINTS],
    /// The gripper channel.
    pub gripper: GripperChannel,
}

impl Calibration {
    /// The one real arm ("Legend", ARCHITECTURE.md, calibration), on channels 0..=5.
    ///
    /// Pulse limits are the tightest whole microseconds that hold the joint limits of
    /// [`crate::robot::RobotDescription::LYNX`] (floor of the lower, ceiling of the upper
    /// limit's pulse), cut to 500..=2500:
    ///
    /// | servo   | limits (rad)  | their pulses (us) | min..max (us) | reachable (rad) |
    /// |---------|---------------|-------------------|---------------|-----------------|
    /// | joint 1 | -1.4 .. 1.4   | 593.6 .. 2166.4   | 593 .. 2167   | all             |
    /// | joint 2 | -1.2 .. 1.4   | 825.2 .. 2243.9   | 825 .. 2244   | all             |
    /// | joint 3 | -1.8 .. 1.7   | 553.8 .. 2393.6   | 553 .. 2394   | all             |
    /// | joint 4 | -1.9 .. 1.7   | 304.1 .. 2475.3   | 500 .. 2476   | -1.575 .. 1.7   |
    /// | joint 5 | -2.0 .. 1.5   | 296.6 .. 2262.6   | 500 .. 2263   | -1.638 .. 1.5   |
    /// | gripper | 30 .. -15 mm  | 828.6 .. 2435.7   | 828 .. 2436   | all             |
    ///
    /// With this calibration joints 4 and 5 cannot reach their lower limits: 500 us is
    /// -90.25 deg (-1.575 rad) on joint 4 and -93.84 deg (-1.638 rad) on joint 5. Angles
    /// below those are clamped to 500 us.
    pub const LEGEND: Calibration = Calibration {
        joints: [
            JointChannel {
                channel: 0,
                zero_us: 1380.0,
                deg_per_us: 0.102,
                direction: 1,
                min_us: 593,
                max_us: 2167,
                holding: None,
            },
            JointChannel {
                channel: 1,
                zero_us: 1480.0,
                deg_per_us: 0.105,
                direction: 1,
                min_us: 825,
                max_us: 2244,
                holding: None,
            },
            JointChannel {
                channel: 2,
                zero_us: 1500.0,
                deg_per_us: 0.109,
                direction: 1,
                min_us: 553,
                max_us: 2394,
                holding: None,
            },
            JointChannel {
                channel: 3,
                zero_us: 1450.0,
                deg_per_us: 0.095,
                direction: 1,
                min_us: 500,
                max_us: 2476,
                holding: None,
            },
            JointChannel {
                channel: 4,
                zero_us: 1420.0,
                deg_per_us: 0.102,
                direction: 1,
                min_us: 500,
                max_us: 2263,
                holding: None,
            },
        ],
        gripper: GripperChannel {
            channel: 5,
            zero_us: 1900.0,
            mm_per_us: -0.028,
            min_us: 828,
            max_us: 2436,
        },
    };
}

impl Default for Calibration {
    fn default() -> Self {
        Self::LEGEND
    }
}

/// A field of a servo channel's calibration that a [`CalibrationError`] names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CalibrationField {
    /// [`JointChannel::zero_us`], [`GripperChannel::zero_us`].
    ZeroUs,
    /// [`JointChannel::deg_per_us`].
    DegPerUs,
    /// [`GripperChannel::mm_per_us`].
    MmPerUs,
    /// [`JointChannel::min_us`], [`GripperChannel::min_us`].
    MinUs,
    /// [`JointChannel::max_us`], [`GripperChannel::max_us`].
    MaxUs,
    /// [`Holding::compliance`].
    Compliance,
    /// [`Holding::deadband_us`].
    DeadbandUs,
    /// [`Holding::stall_torque`].
    StallTorque,
    /// [`Holding::lag_s`].
    LagS,
}

impl CalibrationField {
    /// The field's name, as the calibration's plain data spells it.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationField::ZeroUs => "zero_us",
            CalibrationField::DegPerUs => "deg_per_us",
            CalibrationField::MmPerUs => "mm_per_us",
            CalibrationField::MinUs => "min_us",
            CalibrationField::MaxUs => "max_us",
            CalibrationField::Compliance => "holding.compliance",
            CalibrationField::DeadbandUs => "holding.deadband_us",
            CalibrationField::StallTorque => "holding.stall_torque",
            CalibrationField::LagS => "holding.lag_s",
        }
    }
}

impl fmt::Display for CalibrationField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a calibration was refused. Every variant names the servo, its channel, the field,
/// the value and the limit it broke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CalibrationError {
    /// The channel number is beyond 31.
    ChannelOutOfRange {
        /// Which servo ("joint 1".."joint 5", "gripper").
        servo: &'static str,
        /// The channel number.
        value: u8,
        /// The highest channel.
        limit: u8,
    },
    /// Two servos share a channel.
    DuplicateChannel {
        /// The later servo.
        servo: &'static str,
        /// The earlier servo on the same channel.
        other: &'static str,
        /// The shared channel.
        channel: u8,
    },
    /// A field is NaN or infinite.
    NotFinite {
        /// Which servo.
        servo: &'static str,
        /// Its channel.
        channel: u8,
        /// The field.
        field: CalibrationField,
    },
    /// A ratio or a holding figure is outside its range.
    OutOfRange {
        /// Which servo.
        servo: &'static str,
        /// Its channel.
        channel: u8,
        /// The field.
        field: CalibrationField,
        /// The value.
        value: f32,
        /// Lowest accepted value (or magnitude).
        min: f32,
        /// Highest accepted value (or magnitude).
        max: f32,
        /// Whether the value or its magnitude was checked.
        measured: Measured,
    },
    /// `direction` is neither +1 nor -1.
    BadDirection {
        /// Which servo.
        servo: &'static str,
        /// Its channel.
        channel: u8,
        /// The value.
        value: i8,
    },
    /// A pulse limit is outside the SSC-32's 500..=2500 us.
    PulseLimitOutOfRange {
        /// Which servo.
        servo: &'static str,
        /// Its channel.
        channel: u8,
        /// [`CalibrationField::MinUs`] or [`CalibrationField::MaxUs`].
        field: CalibrationField,
        /// The value (us).
        value: u16,
        /// 500.
        min: u16,
        /// 2500.
        max: u16,
    },
    /// `min_us` is not below `max_us`.
    EmptyPulseRange {
        /// Which servo.
        servo: &'static str,
        /// Its channel.
        channel: u8,
        /// `min_us`.
        min: u16,
        /// `max_us`.
        max: u16,
    },
    /// The zero pulse lies outside `[min_us, max_us]`.
    ZeroOutsideRange {
        /// Which servo.
        servo: &'static str,
        /// Its channel.
        channel: u8,
        /// `zero_us`.
        value: f32,
        /// `min_us`.
        min: u16,
        /// `max_us`.
        max: u16,
    },
}

/// What of a field's value a range check reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measured {
    /// The value itself.
    Value,
    /// Its magnitude: the gripper's ratio, whose sign says which way the fingers open.
    Magnitude,
}

impl Measured {
    /// What the range check compares with its limits: `value` itself or its magnitude.
    pub fn read(self, value: f32) -> f32 {
        match self {
            Measured::Value => value,
            Measured::Magnitude => value.abs(),
        }
    }
}

impl fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            CalibrationError::ChannelOutOfRange {
                servo,
                value,
                limit,
            } => write!(
                f,
                "calibration of {servo}: field `channel` = {value} exceeds the highest channel {limit}"
            ),
            CalibrationError::DuplicateChannel {
                servo,
                other,
                channel,
            } => write!(
                f,
                "calibration of {servo}: field `channel` = {channel} is already used by {other}"
            ),
            CalibrationError::NotFinite {
                servo,
                channel,
                field,
            } => write!(
                f,
                "calibration of {servo} (channel {channel}): field `{field}` is not a finite number"
            ),
            CalibrationError::OutOfRange {
                servo,
                channel,
                field,
                value,
                min,
                max,
                measured,
            } => {
                let what = match measured {
                    Measured::Value => "is",
                    Measured::Magnitude => "has a magnitude",
                };
                write!(
                    f,
                    "calibration of {servo} (channel {channel}): field `{field}` = {value} {what} outside {min}..={max}"
                )
            }
            CalibrationError::BadDirection {
                servo,
                channel,
                value,
            } => write!(
                f,
                "calibration of {servo} (channel {channel}): field `direction` = {value} must be +1 or -1"
            ),
            CalibrationError::PulseLimitOutOfRange {
                servo,
                channel,
                field,
                value,
                min,
                max,
            } => write!(
                f,
                "calibration of {servo} (channel {channel}): field `{field}` = {value} us is outside the SSC-32's {min}..={max} us"
            ),
            CalibrationError::EmptyPulseRange {
                servo,
                channel,
                min,
                max,
            } => write!(
                f,
                "calibration of {servo} (channel {channel}): field `min_us` = {min} us must be below `max_us` = {max} us"
            ),
            CalibrationError::ZeroOutsideRange {
                servo,
                channel,
                value,
                min,
                max,
            } => write!(
                f,
                "calibration of {servo} (channel {channel}): field `zero_us` = {value} us is outside min_us..=max_us = {min}..={max} us"
            ),
        }
    }
}

impl core::error::Error for CalibrationError {}

pub(super) fn check_channel(servo: &'static str, channel: u8) -> Result<Channel, CalibrationError> {
    Channel::new(channel).map_err(|e| CalibrationError::ChannelOutOfRange {
        servo,
        value: e.value,
        limit: CHANNELS - 1,
    })
}

pub(super) fn check_pulses(
    servo: &'static str,
    channel: u8,
    zero_us: f32,
    min_us: u16,
    max_us: u16,
) -> Result<(), CalibrationError> {
    for (field, value) in [
        (CalibrationField::MinUs, min_us),
        (CalibrationField::MaxUs, max_us),
    ] {
        if !(PULSE_MIN_US..=PULSE_MAX_US).contains(&value) {
            return Err(CalibrationError::PulseLimitOutOfRange {
                servo,
                channel,
                field,
                value,
                min: PULSE_MIN_US,
                max: PULSE_MAX_US,
            });
        }
    }
    if min_us >= max_us {
        return Err(CalibrationError::EmptyPulseRange {
            servo,
            channel,
            min: min_us,
            max: max_us,
        });
    }
    if !zero_us.is_finite() {
        return Err(CalibrationError::NotFinite {
            servo,
            channel,
            field: CalibrationField::ZeroUs,
        });
    }
    if zero_us < f32::from(min_us) || zero_us > f32::from(max_us) {
        return Err(CalibrationError::ZeroOutsideRange {
            servo,
            channel,
            value: zero_us,
            min: min_us,
            max: max_us,
        });
    }
    Ok(())
}

/// Checks that `value` (or its magnitude) is finite and inside `min..=max`.
pub(super) fn check_range(
    servo: &'static str,
    channel: u8,
    field: CalibrationField,
    value: f32,
    (min, max): (f32, f32),
    measured: Measured,
) -> Result<(), CalibrationError> {
    if !value.is_finite() {
        return Err(CalibrationError::NotFinite {
            servo,
            channel,
            field,
        });
    }
    if !(min..=max).contains(&measured.read(value)) {
        return Err(CalibrationError::OutOfRange {
            servo,
            channel,
            field,
            value,
            min,
            max,
            measured,
        });
    }
    Ok(())
}

pub(super) fn check_holding(
    servo: &'static str,
    channel: u8,
    holding: &Holding,
) -> Result<(), CalibrationError> {
    for (field, value, range) in [
        (
            CalibrationField::Compliance,
            holding.compliance,
            (0.0, COMPLIANCE_MAX),
        ),
        (
            CalibrationField::DeadbandUs,
            holding.deadband_us,
            (0.0, DEADBAND_MAX_US),
        ),
        (
            CalibrationField::StallTorque,
            holding.stall_torque,
            (STALL_TORQUE_MIN, STALL_TORQUE_MAX),
        ),
        (CalibrationField::LagS, holding.lag_s, (0.0, LAG_MAX_S)),
    ] {
        check_range(servo, channel, field, value, range, Measured::Value)?;
    }
    Ok(())
}
