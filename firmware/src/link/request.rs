//! What the host asks ([`Envelope`], [`Request`]), with the ranges the firmware checks
//! the request's data against.

use core::fmt;

use heapless::Vec;
use serde::{Deserialize, Serialize};

use super::field::{Field, InvalidField, Rule, check};
use crate::gravity::GravityModel;
use crate::motion::MotionSpec;
use crate::robot::{JOINTS, RobotDescription};
use crate::servo::Calibration;

#[cfg(doc)]
use super::{Fault, PROTOCOL_VERSION, Reply};

/// Most axis-aligned keep-out boxes one configuration may carry.
pub const MAX_KEEP_OUT_BOXES: usize = 4;

/// Shortest control period the firmware accepts (us): a six-channel SSC-32 group move is
/// about 60 bytes, 5.2 ms at 115200 baud.
pub const MIN_CONTROL_PERIOD_US: u32 = 5_000;
/// Longest control period the firmware accepts (us): beyond 0.1 s a servo's own slew
/// dominates and the loop no longer tracks.
pub const MAX_CONTROL_PERIOD_US: u32 = 100_000;
/// Largest preflight joint-limit margin (rad): more would leave joint 1 under 2 rad of range.
pub const MAX_LIMIT_MARGIN: f32 = 0.35;

/// A host request with the id its replies name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// Chosen by the host; a retransmission keeps it.
    pub id: u16,
    /// What is asked.
    pub request: Request,
}

/// What the host asks (host -> firmware).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Request {
    /// Opens a session; the firmware answers [`Reply::Hello`] (after the Ack).
    Hello {
        /// The host's [`PROTOCOL_VERSION`].
        protocol: u16,
    },
    /// Validates and preflights a motion, and arms it (state Armed). Does not move.
    Load {
        /// What to do.
        motion: MotionSpec,
        /// How to do it.
        options: LoadOptions,
    },
    /// Starts the loaded motion.
    Start,
    /// Decelerates within the speed limits and holds where the arm comes to rest.
    Stop,
    /// Freezes the commanded position at once (no deceleration); resumable.
    Hold,
    /// Continues a held or stopped motion from where it is.
    Resume,
    /// Moves to q = 0 (joint-space quintic within the speed limits).
    Home,
    /// Freezes the servos where they are and latches [`Fault::EmergencyStop`]: see the
    /// module documentation.
    EmergencyStop,
    /// Clears a latched fault (state Faulted -> Idle) once its cause has gone.
    ClearFault,
    /// One control period, and joint feedback if the host has some. The firmware's clock is
    /// the ticks themselves (one per control period), so no host time is sent.
    Tick {
        /// Increments by one per tick; a gap is a missed tick.
        seq: u32,
        /// Measured joint angles (rad), when the host measures them.
        feedback: Option<[f32; JOINTS]>,
    },
    /// Sets the control period, the watchdog and the keep-out zones. Idle only.
    Configure(Configuration),
    /// Asks for a report; answered by the reply of that kind.
    Query(QueryKind),
    /// Replaces the firmware's belief of the SSC-32 calibration (pulse per angle of each
    /// channel). Idle only.
    SetCalibration(Calibration),
}

/// A [`Request`] without its data: for naming requests in replies and faults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RequestKind {
    /// [`Request::Hello`].
    Hello,
    /// [`Request::Load`].
    Load,
    /// [`Request::Start`].
    Start,
    /// [`Request::Stop`].
    Stop,
    /// [`Request::Hold`].
    Hold,
    /// [`Request::Resume`].
    Resume,
    /// [`Request::Home`].
    Home,
    /// [`Request::EmergencyStop`].
    EmergencyStop,
    /// [`Request::ClearFault`].
    ClearFault,
    /// [`Request::Tick`].
    Tick,
    /// [`Request::Configure`].
    Configure,
    /// [`Request::Query`].
    Query,
    /// [`Request::SetCalibration`].
    SetCalibration,
}

impl Request {
    /// The request's kind.
    pub fn kind(&self) -> RequestKind {
        match self {
            Request::Hello { .. } => RequestKind::Hello,
            Request::Load { .. } => RequestKind::Load,
            Request::Start => RequestKind::Start,
            Request::Stop => RequestKind::Stop,
            Request::Hold => RequestKind::Hold,
            Request::Resume => RequestKind::Resume,
            Request::Home => RequestKind::Home,
            Request::EmergencyStop => RequestKind::EmergencyStop,
            Request::ClearFault => RequestKind::ClearFault,
            Request::Tick { .. } => RequestKind::Tick,
            Request::Configure(_) => RequestKind::Configure,
            Request::Query(_) => RequestKind::Query,
            Request::SetCalibration(_) => RequestKind::SetCalibration,
        }
    }
}

impl fmt::Display for RequestKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            RequestKind::Hello => "Hello",
            RequestKind::Load => "Load",
            RequestKind::Start => "Start",
            RequestKind::Stop => "Stop",
            RequestKind::Hold => "Hold",
            RequestKind::Resume => "Resume",
            RequestKind::Home => "Home",
            RequestKind::EmergencyStop => "EmergencyStop",
            RequestKind::ClearFault => "ClearFault",
            RequestKind::Tick => "Tick",
            RequestKind::Configure => "Configure",
            RequestKind::Query => "Query",
            RequestKind::SetCalibration => "SetCalibration",
        })
    }
}

/// How the firmware turns the reference into joint commands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Tracker {
    /// The seed's open loop: inverse kinematics for the position, inverse velocity
    /// kinematics for the rates.
    FeedForward,
    /// Closed-loop resolved rate: qdot = J+ (xi_ref + K e), e the pose error.
    ResolvedRate {
        /// Position gain (1/s).
        k_position: f32,
        /// Orientation gain (1/s).
        k_orientation: f32,
    },
}

/// How to run a loaded motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoadOptions {
    /// The tracker.
    pub tracker: Tracker,
    /// Preflight refuses a motion that comes closer than this to a joint limit (rad).
    pub limit_margin: f32,
    /// Time scale of the motion in (0, 1]: 0.5 runs it at half speed, twice as long.
    pub speed_scale: f32,
    /// Gripper opening held during the motion (m).
    pub gripper: f32,
    /// Servo latency to lead by (s, 0..=MAX_LEAD): the servo targets are the commanded
    /// joints extrapolated this far ahead, so the arm arrives when the reference does.
    pub lead: f32,
    /// Whether the motion may run slower than planned: the trackers stretch time near
    /// singularities and at speed limits. Preflight then accepts joint rates up to
    /// 1 / (the slowest time scale) times the limits; without it, the motion must keep
    /// its schedule within the limits.
    pub may_slow_down: bool,
}

/// Largest tracker gain (1/s): beyond the control rate it only amplifies noise, and it
/// keeps the products inside fixed-point range.
pub const MAX_GAIN: f32 = 100.0;
/// Smallest time scale of a motion (a motion 1000 times slower than written).
pub const MIN_SPEED_SCALE: f32 = 1e-3;
/// Largest |coordinate| of a keep-out zone (m).
pub const MAX_KEEP_OUT_COORDINATE: f32 = 10.0;

/// Longest servo latency a motion may lead by (s).
pub const MAX_LEAD: f32 = 0.2;

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            tracker: Tracker::FeedForward,
            limit_margin: 0.0,
            speed_scale: 1.0,
            gripper: 0.0,
            lead: 0.0,
            may_slow_down: false,
        }
    }
}

impl LoadOptions {
    /// Checks every field against its range (the gripper against `robot`'s).
    pub fn validate(&self, robot: &RobotDescription) -> Result<(), InvalidField> {
        if let Tracker::ResolvedRate {
            k_position,
            k_orientation,
        } = self.tracker
        {
            check(Field::KPosition, None, k_position, Rule::AtLeast, 0.0)?;
            check(Field::KPosition, None, k_position, Rule::AtMost, MAX_GAIN)?;
            check(
                Field::KOrientation,
                None,
                k_orientation,
                Rule::AtMost,
                MAX_GAIN,
            )?;
            check(Field::KOrientation, None, k_orientation, Rule::AtLeast, 0.0)?;
        }
        check(
            Field::LimitMargin,
            None,
            self.limit_margin,
            Rule::AtLeast,
            0.0,
        )?;
        check(
            Field::LimitMargin,
            None,
            self.limit_margin,
            Rule::AtMost,
            MAX_LIMIT_MARGIN,
        )?;
        check(Field::Lead, None, self.lead, Rule::AtLeast, 0.0)?;
        check(Field::Lead, None, self.lead, Rule::AtMost, MAX_LEAD)?;
        check(
            Field::SpeedScale,
            None,
            self.speed_scale,
            Rule::AtLeast,
            MIN_SPEED_SCALE,
        )?;
        check(Field::SpeedScale, None, self.speed_scale, Rule::AtMost, 1.0)?;
        check(
            Field::Gripper,
            None,
            self.gripper,
            Rule::AtLeast,
            robot.gripper[0],
        )?;
        check(
            Field::Gripper,
            None,
            self.gripper,
            Rule::AtMost,
            robot.gripper[1],
        )
    }
}

/// An axis-aligned box in frame 0 (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Lowest corner.
    pub min: [f32; 3],
    /// Highest corner.
    pub max: [f32; 3],
}

/// Where the tool and the links must not go, in frame 0 (m).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KeepOut {
    /// Nothing may go below this height (the table), if set.
    pub floor_z: Option<f32>,
    /// Boxes nothing may enter.
    pub boxes: Vec<Aabb, MAX_KEEP_OUT_BOXES>,
}

impl KeepOut {
    /// Checks that every number is within +-MAX_KEEP_OUT_COORDINATE and every box has
    /// min <= max on each axis.
    pub fn validate(&self) -> Result<(), InvalidField> {
        let m = MAX_KEEP_OUT_COORDINATE;
        if let Some(z) = self.floor_z {
            check(Field::FloorZ, None, z, Rule::Finite, 0.0)?;
            check(Field::FloorZ, None, z, Rule::AtLeast, -m)?;
            check(Field::FloorZ, None, z, Rule::AtMost, m)?;
        }
        for (i, b) in (0u8..).zip(self.boxes.iter()) {
            for (lo, hi) in b.min.iter().zip(b.max.iter()) {
                check(Field::BoxMin, Some(i), *lo, Rule::Finite, 0.0)?;
                check(Field::BoxMin, Some(i), *lo, Rule::AtLeast, -m)?;
                check(Field::BoxMax, Some(i), *hi, Rule::AtMost, m)?;
                check(Field::BoxMax, Some(i), *hi, Rule::AtLeast, *lo)?;
            }
        }
        Ok(())
    }
}

/// The firmware's run-time configuration ([`Request::Configure`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Configuration {
    /// Control period (us); 20 000 is the SSC-32 frame.
    pub control_period_us: u32,
    /// Ticks that may be missed in a row before [`Fault::Watchdog`] (at least 1).
    pub watchdog_ticks: u16,
    /// Keep-out zones that preflight and the running checks enforce.
    pub keep_out: KeepOut,
    /// The arm's weight, and a payload's: with it (and the servos' [`crate::servo::Holding`])
    /// the firmware pre-compensates the servos' sag, and preflight refuses a load a servo
    /// cannot hold. `None`: no compensation, no load check.
    pub gravity: Option<GravityModel>,
}

impl Default for Configuration {
    /// 20 ms period, watchdog after 5 missed ticks (0.1 s, the usual command timeout of
    /// servo loops), no keep-out.
    fn default() -> Self {
        Configuration {
            control_period_us: 20_000,
            watchdog_ticks: 5,
            keep_out: KeepOut::default(),
            gravity: None,
        }
    }
}

impl Configuration {
    /// Checks the period and watchdog ranges and the keep-out zones.
    pub fn validate(&self) -> Result<(), InvalidField> {
        // u32 -> f32 is exact below 2^24 and the limits are far below: the report stays exact.
        let period = self.control_period_us as f32;
        check(
            Field::ControlPeriod,
            None,
            period,
            Rule::AtLeast,
            MIN_CONTROL_PERIOD_US as f32,
        )?;
        check(
            Field::ControlPeriod,
            None,
            period,
            Rule::AtMost,
            MAX_CONTROL_PERIOD_US as f32,
        )?;
        check(
            Field::WatchdogTicks,
            None,
            f32::from(self.watchdog_ticks),
            Rule::AtLeast,
            1.0,
        )?;
        self.keep_out.validate()?;
        if let Some(g) = &self.gravity {
            g.check()?;
        }
        Ok(())
    }
}

/// Which report a [`Request::Query`] asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum QueryKind {
    /// A [`Reply::Status`].
    Status,
    /// A [`Reply::Hello`] (protocol, firmware version, scalar).
    Version,
    /// A [`Reply::Counters`].
    Counters,
}
