//! The parameters of a motion that its checks name, in the words of the motion's wire form
//! ([`crate::motion::MotionSpec`]).

use core::fmt;

/// A parameter of a motion, or a quantity derived from its parameters, that a
/// [`super::TrajectoryError`] names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Parameter {
    /// The duration of a line or circle.
    Duration,
    /// The sum of the waypoints' durations.
    TotalDuration,
    /// The start of a line.
    Start,
    /// The end of a line.
    End,
    /// The speed of a line, (end - start) / duration.
    LineSpeed,
    /// The center of a circle.
    Center,
    /// The radius of a circle.
    Radius,
    /// The first axis of a circle's plane.
    AxisU,
    /// The second axis of a circle's plane.
    AxisV,
    /// The angular rate of a circle.
    Omega,
    /// The tool speed of a circle, radius * omega.
    CircleSpeed,
    /// The total phase of a circle, omega * duration.
    CirclePhase,
    /// The start phase of a circle.
    Phase,
    /// The joint rates of a joint-velocity motion.
    Qdot,
    /// The longest duration of a joint-velocity motion.
    MaxDuration,
    /// A Cartesian waypoint's position.
    WaypointPosition,
    /// A joint waypoint's angles.
    WaypointQ,
    /// A waypoint's segment duration.
    WaypointDuration,
    /// The speed of a Cartesian segment, its length / its duration.
    SegmentSpeed,
    /// A Cartesian waypoint's pitch.
    WaypointPitch,
    /// A Cartesian waypoint's roll.
    WaypointRoll,
    /// A constant pitch.
    Pitch,
    /// The offset of a sine pitch.
    PitchOffset,
    /// The amplitude of a sine pitch.
    PitchAmplitude,
    /// The angular rate of a sine pitch.
    PitchOmega,
    /// The total phase of a sine pitch, omega * duration.
    PitchPhase,
    /// The start of a linear roll.
    RollStart,
    /// The rate of a linear roll.
    RollRate,
    /// The total angle of a linear roll, rate * duration.
    RollTotal,
    /// The offset of a sine roll.
    RollOffset,
    /// The amplitude of a sine roll.
    RollAmplitude,
    /// The angular rate of a sine roll.
    RollOmega,
    /// The total phase of a sine roll, omega * duration.
    RollPhase,
    /// The time a motion is sampled at.
    Time,
}

impl Parameter {
    /// The parameter's name, as a motion's errors write it.
    pub fn name(self) -> &'static str {
        match self {
            Parameter::Duration => "duration",
            Parameter::TotalDuration => "total duration",
            Parameter::Start => "start",
            Parameter::End => "end",
            Parameter::LineSpeed => "(end - start) / duration",
            Parameter::Center => "center",
            Parameter::Radius => "radius",
            Parameter::AxisU => "u",
            Parameter::AxisV => "v",
            Parameter::Omega => "omega",
            Parameter::CircleSpeed => "radius * omega",
            Parameter::CirclePhase => "omega * duration",
            Parameter::Phase => "phase",
            Parameter::Qdot => "qdot",
            Parameter::MaxDuration => "max_duration",
            Parameter::WaypointPosition => "points.position",
            Parameter::WaypointQ => "points.q",
            Parameter::WaypointDuration => "points.duration",
            Parameter::SegmentSpeed => "segment length / points.duration",
            Parameter::WaypointPitch => "points.pitch",
            Parameter::WaypointRoll => "points.roll",
            Parameter::Pitch => "pitch",
            Parameter::PitchOffset => "pitch.offset",
            Parameter::PitchAmplitude => "pitch.amplitude",
            Parameter::PitchOmega => "pitch.omega",
            Parameter::PitchPhase => "pitch.omega * duration",
            Parameter::RollStart => "roll.start",
            Parameter::RollRate => "roll.rate",
            Parameter::RollTotal => "roll.rate * duration",
            Parameter::RollOffset => "roll.offset",
            Parameter::RollAmplitude => "roll.amplitude",
            Parameter::RollOmega => "roll.omega",
            Parameter::RollPhase => "roll.omega * duration",
            Parameter::Time => "t",
        }
    }
}

impl fmt::Display for Parameter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
