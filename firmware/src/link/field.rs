//! The vocabulary of error reports on the wire: which field ([`Field`]), which rule its
//! value broke ([`Rule`]), and the report itself ([`InvalidField`]).

use core::fmt;

use serde::{Deserialize, Serialize};

use crate::gravity::{GravityError, GravityField, SegmentName};
use crate::servo::{CalibrationError, CalibrationField};
use crate::trajectory::{MIN_AXIS_DISTANCE, Parameter, TrajectoryError};

/// A field of a message or of the running loop, for error reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[allow(missing_docs)] // each variant is the field of the same (snake_case) name
pub enum Field {
    // Motion specifications.
    Start,
    End,
    Duration,
    Center,
    Radius,
    AxisU,
    AxisV,
    Omega,
    Phase,
    Pitch,
    Roll,
    Qdot,
    MaxDuration,
    Waypoints,
    WaypointPosition,
    WaypointQ,
    WaypointDuration,
    // Load options.
    KPosition,
    KOrientation,
    LimitMargin,
    SpeedScale,
    Gripper,
    Lead,
    // Configuration.
    ControlPeriod,
    WatchdogTicks,
    FloorZ,
    BoxMin,
    BoxMax,
    // Calibration (the index is the SSC-32 channel).
    Channel,
    Direction,
    ZeroUs,
    DegPerUs,
    MmPerUs,
    MinUs,
    MaxUs,
    Compliance,
    DeadbandUs,
    StallTorque,
    LagS,
    // Gravity model (the index is the segment: 0 upper arm, 1 forearm, 2 hand).
    Mass,
    Along,
    Offset,
    Payload,
    // Ticks and the running loop.
    Feedback,
    QCommand,
    QdotCommand,
    Twist,
}

impl Field {
    /// The field's name, as written in the protocol documentation.
    pub fn name(self) -> &'static str {
        match self {
            Field::Start => "start",
            Field::End => "end",
            Field::Duration => "duration",
            Field::Center => "center",
            Field::Radius => "radius",
            Field::AxisU => "u",
            Field::AxisV => "v",
            Field::Omega => "omega",
            Field::Phase => "phase",
            Field::Pitch => "pitch",
            Field::Roll => "roll",
            Field::Qdot => "qdot",
            Field::MaxDuration => "max_duration",
            Field::Waypoints => "waypoints",
            Field::WaypointPosition => "waypoint.position",
            Field::WaypointQ => "waypoint.q",
            Field::WaypointDuration => "waypoint.duration",
            Field::KPosition => "k_position",
            Field::KOrientation => "k_orientation",
            Field::LimitMargin => "limit_margin",
            Field::SpeedScale => "speed_scale",
            Field::Gripper => "gripper",
            Field::Lead => "lead",
            Field::ControlPeriod => "control_period_us",
            Field::WatchdogTicks => "watchdog_ticks",
            Field::FloorZ => "floor_z",
            Field::BoxMin => "box.min",
            Field::BoxMax => "box.max",
            Field::Channel => "channel",
            Field::Direction => "direction",
            Field::ZeroUs => "zero_us",
            Field::DegPerUs => "deg_per_us",
            Field::MmPerUs => "mm_per_us",
            Field::MinUs => "min_us",
            Field::MaxUs => "max_us",
            Field::Compliance => "holding.compliance",
            Field::DeadbandUs => "holding.deadband_us",
            Field::StallTorque => "holding.stall_torque",
            Field::LagS => "holding.lag_s",
            Field::Mass => "gravity.mass",
            Field::Along => "gravity.along",
            Field::Offset => "gravity.offset",
            Field::Payload => "gravity.payload",
            Field::Feedback => "feedback",
            Field::QCommand => "q_cmd",
            Field::QdotCommand => "qdot_cmd",
            Field::Twist => "twist",
        }
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The rule a value broke, relative to the limit of an [`InvalidField`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Rule {
    /// Must be <= limit.
    AtMost,
    /// Must be >= limit.
    AtLeast,
    /// Must be > limit.
    Above,
    /// Must be < limit.
    Below,
    /// Must be finite (the limit is unused).
    Finite,
    /// Must differ from every other element's (the limit is unused).
    Unique,
    /// Must be +1 or -1 (the limit is unused).
    Sign,
}

/// A field whose value is out of its range: names the field, the value and the limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InvalidField {
    /// Which field.
    pub field: Field,
    /// Which element (joint, waypoint, box) when the field has several.
    pub index: Option<u8>,
    /// The value found.
    pub value: f32,
    /// The rule it broke.
    pub rule: Rule,
    /// The limit of the rule.
    pub limit: f32,
}

impl fmt::Display for InvalidField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.field)?;
        if let Some(i) = self.index {
            write!(f, "[{i}]")?;
        }
        write!(f, " = {}", self.value)?;
        match self.rule {
            Rule::AtMost => write!(f, ", must be at most {}", self.limit),
            Rule::AtLeast => write!(f, ", must be at least {}", self.limit),
            Rule::Above => write!(f, ", must be above {}", self.limit),
            Rule::Below => write!(f, ", must be below {}", self.limit),
            Rule::Finite => f.write_str(", must be finite"),
            Rule::Unique => f.write_str(", already used"),
            Rule::Sign => f.write_str(", must be +1 or -1"),
        }
    }
}

impl core::error::Error for InvalidField {}

/// Checks one value against one rule; NaN breaks every rule.
pub fn check(
    field: Field,
    index: Option<u8>,
    value: f32,
    rule: Rule,
    limit: f32,
) -> Result<(), InvalidField> {
    let ok = value.is_finite()
        && match rule {
            Rule::AtMost => value <= limit,
            Rule::AtLeast => value >= limit,
            Rule::Above => value > limit,
            Rule::Below => value < limit,
            Rule::Finite => true,
            Rule::Unique => false,
            Rule::Sign => value == 1.0 || value == -1.0,
        };
    if ok {
        Ok(())
    } else {
        Err(InvalidField {
            field,
            index,
            value,
            rule,
            limit,
        })
    }
}

impl From<Parameter> for Field {
    /// The wire field a motion parameter belongs to: a derived quantity (a speed, a total
    /// phase) is reported as the parameter that sets it.
    fn from(p: Parameter) -> Self {
        match p {
            Parameter::Duration | Parameter::TotalDuration | Parameter::LineSpeed => {
                Field::Duration
            }
            // A sample time is bounded by the motion's duration.
            Parameter::Time => Field::Duration,
            Parameter::Start => Field::Start,
            Parameter::End => Field::End,
            Parameter::Center => Field::Center,
            Parameter::Radius => Field::Radius,
            Parameter::AxisU => Field::AxisU,
            Parameter::AxisV => Field::AxisV,
            Parameter::Omega | Parameter::CircleSpeed | Parameter::CirclePhase => Field::Omega,
            Parameter::Phase => Field::Phase,
            Parameter::Qdot => Field::Qdot,
            Parameter::MaxDuration => Field::MaxDuration,
            Parameter::WaypointPosition => Field::WaypointPosition,
            Parameter::WaypointQ => Field::WaypointQ,
            Parameter::WaypointDuration | Parameter::SegmentSpeed => Field::WaypointDuration,
            Parameter::Pitch
            | Parameter::WaypointPitch
            | Parameter::PitchOffset
            | Parameter::PitchAmplitude
            | Parameter::PitchOmega
            | Parameter::PitchPhase => Field::Pitch,
            Parameter::WaypointRoll
            | Parameter::RollStart
            | Parameter::RollRate
            | Parameter::RollTotal
            | Parameter::RollOffset
            | Parameter::RollAmplitude
            | Parameter::RollOmega
            | Parameter::RollPhase => Field::Roll,
        }
    }
}

impl From<TrajectoryError> for InvalidField {
    /// The wire form of a refused motion.
    fn from(e: TrajectoryError) -> Self {
        match e {
            TrajectoryError::NotFinite { field } => InvalidField {
                field: field.into(),
                index: None,
                value: f32::NAN,
                rule: Rule::Finite,
                limit: 0.0,
            },
            TrajectoryError::OutOfRange {
                field,
                value,
                limit,
            } => InvalidField {
                field: field.into(),
                index: None,
                value,
                rule: if value < limit {
                    Rule::AtLeast
                } else {
                    Rule::AtMost
                },
                limit,
            },
            TrajectoryError::TooFewWaypoints { count } => InvalidField {
                field: Field::Waypoints,
                index: None,
                value: count as f32,
                rule: Rule::AtLeast,
                limit: 2.0,
            },
            TrajectoryError::NotOrthonormal { deviation } => InvalidField {
                field: Field::AxisV,
                index: None,
                value: deviation,
                rule: Rule::AtMost,
                limit: 1e-3,
            },
            TrajectoryError::OnBaseAxis { distance, .. } => InvalidField {
                field: Field::Start,
                index: None,
                value: distance,
                rule: Rule::AtLeast,
                limit: MIN_AXIS_DISTANCE as f32,
            },
            TrajectoryError::Orientation(_) => InvalidField {
                field: Field::Pitch,
                index: None,
                value: f32::NAN,
                rule: Rule::Finite,
                limit: 0.0,
            },
        }
    }
}

impl From<CalibrationField> for Field {
    fn from(f: CalibrationField) -> Self {
        match f {
            CalibrationField::ZeroUs => Field::ZeroUs,
            CalibrationField::DegPerUs => Field::DegPerUs,
            CalibrationField::MmPerUs => Field::MmPerUs,
            CalibrationField::MinUs => Field::MinUs,
            CalibrationField::MaxUs => Field::MaxUs,
            CalibrationField::Compliance => Field::Compliance,
            CalibrationField::DeadbandUs => Field::DeadbandUs,
            CalibrationField::StallTorque => Field::StallTorque,
            CalibrationField::LagS => Field::LagS,
        }
    }
}

impl From<GravityError> for InvalidField {
    /// The wire form of a refused gravity model: the index is the segment (0 upper arm,
    /// 1 forearm, 2 hand); the payload has none.
    fn from(e: GravityError) -> Self {
        let segment = |s: SegmentName| match s {
            SegmentName::UpperArm => 0,
            SegmentName::Forearm => 1,
            SegmentName::Hand => 2,
        };
        let (field, index) = match e.field {
            GravityField::Mass(s) => (Field::Mass, Some(segment(s))),
            GravityField::Along(s) => (Field::Along, Some(segment(s))),
            GravityField::Offset(s) => (Field::Offset, Some(segment(s))),
            GravityField::Payload => (Field::Payload, None),
        };
        let (rule, limit) = if e.value.is_nan() {
            (Rule::Finite, 0.0)
        } else if e.value < e.range[0] {
            (Rule::AtLeast, e.range[0])
        } else {
            (Rule::AtMost, e.range[1])
        };
        InvalidField {
            field,
            index,
            value: e.value,
            rule,
            limit,
        }
    }
}

impl From<CalibrationError> for InvalidField {
    /// The wire form of a refused calibration: the index is the SSC-32 channel; a ratio
    /// is reported by its magnitude, the quantity its range bounds.
    fn from(e: CalibrationError) -> Self {
        let range = |field, channel, value: f32, min: f32, max: f32| InvalidField {
            field,
            index: Some(channel),
            value,
            rule: if value < min {
                Rule::AtLeast
            } else {
                Rule::AtMost
            },
            limit: if value < min { min } else { max },
        };
        match e {
            CalibrationError::ChannelOutOfRange { value, limit, .. } => InvalidField {
                field: Field::Channel,
                index: None,
                value: f32::from(value),
                rule: Rule::AtMost,
                limit: f32::from(limit),
            },
            CalibrationError::DuplicateChannel { channel, .. } => InvalidField {
                field: Field::Channel,
                index: Some(channel),
                value: f32::from(channel),
                rule: Rule::Unique,
                limit: 0.0,
            },
            CalibrationError::NotFinite { channel, field, .. } => InvalidField {
                field: Field::from(field),
                index: Some(channel),
                value: f32::NAN,
                rule: Rule::Finite,
                limit: 0.0,
            },
            CalibrationError::OutOfRange {
                channel,
                field,
                value,
                min,
                max,
                measured,
                ..
            } => range(Field::from(field), channel, measured.read(value), min, max),
            CalibrationError::BadDirection { channel, value, .. } => InvalidField {
                field: Field::Direction,
                index: Some(channel),
                value: f32::from(value),
                rule: Rule::Sign,
                limit: 0.0,
            },
            CalibrationError::PulseLimitOutOfRange {
                channel,
                field,
                value,
                min,
                max,
                ..
            } => range(
                Field::from(field),
                channel,
                f32::from(value),
                f32::from(min),
                f32::from(max),
            ),
            CalibrationError::EmptyPulseRange {
                channel, min, max, ..
            } => InvalidField {
                field: Field::MaxUs,
                index: Some(channel),
                value: f32::from(max),
                rule: Rule::Above,
                limit: f32::from(min),
            },
            CalibrationError::ZeroOutsideRange {
                channel,
                value,
                min,
                max,
                ..
            } => range(
                Field::ZeroUs,
                channel,
                value,
                f32::from(min),
                f32::from(max),
            ),
        }
    }
}
