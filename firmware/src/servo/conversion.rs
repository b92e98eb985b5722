//! Validated servo channels: joint angles, speeds and gripper openings to pulses and back.

use super::calibration::{check_channel, check_holding, check_pulses, check_range};
use super::*;

/// Clamps a pulse (us, not NaN) into `[min, max]` and rounds it to the nearest microsecond.
pub(super) fn clamp_round(us: f32, min: u16, max: u16) -> u16 {
    // Comparisons rather than `max` / `min` and `roundf`: library calls on an FPU core,
    // for what here is a compare and a convert. A NaN goes to `min`, as `max` sends it.
    let (lo, hi) = (f32::from(min), f32::from(max));
    let c = if us >= lo {
        if us <= hi { us } else { hi }
    } else {
        lo
    };
    // Truncated, then up when the fraction (exact: `c` and its whole part are close) is a
    // half or more: `roundf` for `c >= 0`. Not `(c + 0.5) as u16`, which takes 0.49999997
    // up to 1. No overflow: a fraction means `c < max`.
    let whole = c as u16;
    if c - f32::from(whole) >= 0.5 {
        whole + 1
    } else {
        whole
    }
}

/// 2^16: the scale of the fixed-point path's microseconds.
const Q16: f32 = 65536.0;

/// Clamps microseconds with 16 fractional bits into `[min, max]` and rounds them to the
/// nearest (halves up, as `roundf` rounds positive pulses): the fixed-point path of
/// [`clamp_round`], in integers.
fn round_q16(us_q16: i64, min: u16, max: u16) -> u16 {
    // `max` and `min`, not `clamp`, whose check of its bounds is a panic site.
    let c = us_q16.max(i64::from(min) << 16).min(i64::from(max) << 16);
    ((c + 0x8000) >> 16) as u16
}

/// A validated joint servo channel: converts angles and joint speeds to the wire.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointServo {
    cal: JointChannel,
    channel: Channel,
    /// `direction / deg_per_us` (us per degree, signed), computed once.
    us_per_deg: f32,
    /// The same per radian and `zero_us`, with 16 fractional bits: the fixed-point path.
    /// Within range: |us per rad| <= 57.3 / `DEG_PER_US_MIN` = 5730 < 2^15, and the zero
    /// within the pulse range below 2^12.
    us_per_rad_q16: i32,
    zero_us_q16: i32,
    /// The pulse at zero angle, computed once.
    home_us: u16,
}

impl JointServo {
    /// Validates one joint channel; `servo` names it in errors.
    pub fn new(servo: &'static str, cal: &JointChannel) -> Result<JointServo, CalibrationError> {
        let channel = check_channel(servo, cal.channel)?;
        // Positive: the sign belongs in `direction`, and a negative ratio would flip it twice.
        check_range(
            servo,
            cal.channel,
            CalibrationField::DegPerUs,
            cal.deg_per_us,
            (DEG_PER_US_MIN, DEG_PER_US_MAX),
            Measured::Value,
        )?;
        if cal.direction != 1 && cal.direction != -1 {
            return Err(CalibrationError::BadDirection {
                servo,
                channel: cal.channel,
                value: cal.direction,
            });
        }
        check_pulses(servo, cal.channel, cal.zero_us, cal.min_us, cal.max_us)?;
        if let Some(h) = &cal.holding {
            check_holding(servo, cal.channel, h)?;
        }
        Ok(JointServo::of_checked(cal, channel))
    }

    /// The channel of a calibration already checked, with its ratios computed once.
    fn of_checked(cal: &JointChannel, channel: Channel) -> JointServo {
        let us_per_deg = f32::from(cal.direction) / cal.deg_per_us;
        JointServo {
            cal: *cal,
            channel,
            us_per_deg,
            us_per_rad_q16: libm::roundf(us_per_deg * DEG_PER_RAD * Q16) as i32,
            zero_us_q16: libm::roundf(cal.zero_us * Q16) as i32,
            home_us: clamp_round(cal.zero_us, cal.min_us, cal.max_us),
        }
    }

    /// The channel.
    pub const fn channel(&self) -> Channel {
        self.channel
    }

    /// The calibration this was built from.
    pub const fn calibration(&self) -> &JointChannel {
        &self.cal
    }

    /// The pulse for `angle` (rad): `zero_us + direction * degrees(angle) / deg_per_us`,
    /// clamped to `[min_us, max_us]` (infinities included), rounded to the nearest us.
    /// NaN is refused.
    pub fn angle_to_pulse<T: Real>(&self, angle: T) -> Result<Pulse, ConvertError> {
        if let Some(offset) = angle.product_q16(self.us_per_rad_q16) {
            return Ok(self.pulse(round_q16(
                offset + i64::from(self.zero_us_q16),
                self.cal.min_us,
                self.cal.max_us,
            )));
        }
        let a = to_f32(angle);
        if a.is_nan() {
            return Err(ConvertError::NotANumber {
                channel: self.channel.0,
                quantity: "angle",
            });
        }
        // An infinite angle gives an infinite `us`, which clamps; zero_us and the ratio are
        // finite and non-zero, so only a NaN angle could make a NaN pulse.
        let us = self.cal.zero_us + a * DEG_PER_RAD * self.us_per_deg;
        self.clamped(us, "angle")
    }

    /// The angle (rad) this channel's servo takes at pulse `us` (any value: the inverse map,
    /// e.g. of a `QP` reply, is not clamped).
    pub fn pulse_to_angle<T: Real>(&self, us: u16) -> T {
        let deg = (f32::from(us) - self.cal.zero_us) * self.cal.deg_per_us;
        from_f32(f32::from(self.cal.direction) * deg * RAD_PER_DEG)
    }

    /// The angle (rad, unsigned) that a pulse width of `us` spans on this channel: a dead
    /// band, a step.
    pub fn span_of(&self, us: f32) -> f32 {
        us * self.cal.deg_per_us * RAD_PER_DEG
    }

    /// The pulse nearest to `us` inside this channel's range (for raw values: feedback,
    /// scripted positions).
    pub fn clamp_us(&self, us: u16) -> Pulse {
        self.pulse(us.clamp(self.cal.min_us, self.cal.max_us))
    }

    /// The pulse at zero angle (rounded, inside the range by validation).
    pub fn home(&self) -> Pulse {
        self.pulse(self.home_us)
    }

    /// The SSC-32 `S` value for a joint speed (rad/s, sign ignored): `|degrees(speed)| /
    /// deg_per_us` us/s, rounded, at least 1, saturating at 65535. NaN is refused.
    pub fn speed<T: Real>(&self, rad_per_s: T) -> Result<Speed, ConvertError> {
        let w = to_f32(rad_per_s);
        Speed::from_rate(
            self.channel.0,
            "speed",
            w * DEG_PER_RAD / self.cal.deg_per_us,
        )
    }

    /// The lowest and highest angle (rad) this channel can reach inside its pulse range.
    pub fn reach<T: Real>(&self) -> (T, T) {
        let a = self.pulse_to_angle::<f32>(self.cal.min_us);
        let b = self.pulse_to_angle::<f32>(self.cal.max_us);
        (from_f32(a.min(b)), from_f32(a.max(b)))
    }

    const fn pulse(&self, us: u16) -> Pulse {
        Pulse {
            channel: self.channel,
            us,
        }
    }

    fn clamped(&self, us: f32, quantity: &'static str) -> Result<Pulse, ConvertError> {
        if us.is_nan() {
            return Err(ConvertError::NotANumber {
                channel: self.channel.0,
                quantity,
            });
        }
        Ok(self.pulse(clamp_round(us, self.cal.min_us, self.cal.max_us)))
    }
}

/// A validated gripper servo channel: converts openings (m) to the wire.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperServo {
    cal: GripperChannel,
    channel: Channel,
    /// The pulse at zero opening, computed once: every group move starts from it.
    home_us: u16,
}

impl GripperServo {
    /// Validates the gripper channel.
    pub fn new(cal: &GripperChannel) -> Result<GripperServo, CalibrationError> {
        let servo = "gripper";
        let channel = check_channel(servo, cal.channel)?;
        check_range(
            servo,
            cal.channel,
            CalibrationField::MmPerUs,
            cal.mm_per_us,
            (MM_PER_US_MIN, MM_PER_US_MAX),
            Measured::Magnitude,
        )?;
        check_pulses(servo, cal.channel, cal.zero_us, cal.min_us, cal.max_us)?;
        Ok(GripperServo::of_checked(cal, channel))
    }

    /// The channel of a calibration already checked, with its home pulse computed once.
    fn of_checked(cal: &GripperChannel, channel: Channel) -> GripperServo {
        GripperServo {
            cal: *cal,
            channel,
            home_us: clamp_round(cal.zero_us, cal.min_us, cal.max_us),
        }
    }

    /// The channel.
    pub const fn channel(&self) -> Channel {
        self.channel
    }

    /// The calibration this was built from.
    pub const fn calibration(&self) -> &GripperChannel {
        &self.cal
    }

    /// The pulse for an opening (m): `zero_us + 1000 opening / mm_per_us`, clamped and
    /// rounded like [`JointServo::angle_to_pulse`]. NaN is refused.
    pub fn opening_to_pulse<T: Real>(&self, metres: T) -> Result<Pulse, ConvertError> {
        let m = to_f32(metres);
        if m.is_nan() {
            return Err(ConvertError::NotANumber {
                channel: self.channel.0,
                quantity: "opening",
            });
        }
        let us = self.cal.zero_us + m * MM_PER_M / self.cal.mm_per_us;
        self.clamped(us, "opening")
    }

    /// The opening (m) at pulse `us` (not clamped).
    pub fn pulse_to_opening<T: Real>(&self, us: u16) -> T {
        from_f32((f32::from(us) - self.cal.zero_us) * self.cal.mm_per_us / MM_PER_M)
    }

    /// The pulse nearest to `us` inside this channel's range.
    pub fn clamp_us(&self, us: u16) -> Pulse {
        self.pulse(us.clamp(self.cal.min_us, self.cal.max_us))
    }

    /// The pulse at zero opening.
    pub fn home(&self) -> Pulse {
        self.pulse(self.home_us)
    }

    /// The `S` value for an opening speed (m/s, sign ignored), like [`JointServo::speed`].
    pub fn speed<T: Real>(&self, metres_per_s: T) -> Result<Speed, ConvertError> {
        let v = to_f32(metres_per_s);
        Speed::from_rate(
            self.channel.0,
            "gripper speed",
            v * MM_PER_M / self.cal.mm_per_us,
        )
    }

    const fn pulse(&self, us: u16) -> Pulse {
        Pulse {
            channel: self.channel,
            us,
        }
    }

    fn clamped(&self, us: f32, quantity: &'static str) -> Result<Pulse, ConvertError> {
        if us.is_nan() {
            return Err(ConvertError::NotANumber {
                channel: self.channel.0,
                quantity,
            });
        }
        Ok(self.pulse(clamp_round(us, self.cal.min_us, self.cal.max_us)))
    }
}

/// A gripper target for [`Servos::arm_move`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperTarget<T> {
    /// Opening (m).
    pub opening: T,
    /// Opening speed (m/s), or `None` for the board's full speed (or the group's `T`).
    pub speed: Option<T>,
}

/// One channel of a group move: where to, and optionally how fast.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelMove {
    /// Target pulse.
    pub pulse: Pulse,
    /// `S` speed limit of this channel, if any.
    pub speed: Option<Speed>,
}

/// The channel moves of the whole arm (joints, then the gripper if asked), ready for
/// [`Command::Move`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArmMove {
    moves: [ChannelMove; ARM_CHANNELS],
    len: usize,
}

impl ArmMove {
    /// The channel moves, joint 1 first.
    pub fn as_slice(&self) -> &[ChannelMove] {
        self.moves.get(..self.len).unwrap_or(&self.moves)
    }
}

/// The validated calibration of an arm: one [`JointServo`] per joint and the gripper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Servos {
    joints: [JointServo; JOINTS],
    gripper: GripperServo,
}

impl Servos {
    /// Validates every channel of `cal`, and that no two share a channel.
    pub fn new(cal: &Calibration) -> Result<Servos, CalibrationError> {
        let [j1, j2, j3, j4, j5] = &cal.joints;
        let [n1, n2, n3, n4, n5, _] = SERVO_NAMES;
        let joints = [
            JointServo::new(n1, j1)?,
            JointServo::new(n2, j2)?,
            JointServo::new(n3, j3)?,
            JointServo::new(n4, j4)?,
            JointServo::new(n5, j5)?,
        ];
        let gripper = GripperServo::new(&cal.gripper)?;
        let channels = [
            j1.channel,
            j2.channel,
            j3.channel,
            j4.channel,
            j5.channel,
            cal.gripper.channel,
        ];
        for (i, (&c, &servo)) in channels.iter().zip(SERVO_NAMES.iter()).enumerate() {
            let earlier = channels.iter().zip(SERVO_NAMES.iter()).take(i);
            if let Some((_, &other)) = earlier.into_iter().find(|&(&e, _)| e == c) {
                return Err(CalibrationError::DuplicateChannel {
                    servo,
                    other,
                    channel: c,
                });
            }
        }
        Ok(Servos { joints, gripper })
    }

    /// The Legend arm of [`Calibration::LEGEND`].
    pub fn legend() -> Servos {
        match Servos::new(&Calibration::LEGEND) {
            Ok(s) => s,
            // LEGEND is valid (a test guards it); this arm keeps the path free of panics.
            Err(_) => Servos {
                joints: Calibration::LEGEND
                    .joints
                    .map(|c| JointServo::of_checked(&c, Channel(c.channel % CHANNELS))),
                gripper: GripperServo::of_checked(
                    &Calibration::LEGEND.gripper,
                    Channel(Calibration::LEGEND.gripper.channel % CHANNELS),
                ),
            },
        }
    }

    /// The joint servos, joint 1 first.
    pub const fn joints(&self) -> &[JointServo; JOINTS] {
        &self.joints
    }

    /// The gripper servo.
    pub const fn gripper(&self) -> &GripperServo {
        &self.gripper
    }

    /// The group move that sends the arm to `q` (rad), each joint limited to the speed
    /// `qdot` (rad/s) if given, and the gripper to its target if given. Pulses clamp as in
    /// [`JointServo::angle_to_pulse`]; any NaN refuses the whole move.
    pub fn arm_move<T: Real>(
        &self,
        q: &Joints<T>,
        qdot: Option<&Joints<T>>,
        gripper: Option<GripperTarget<T>>,
    ) -> Result<ArmMove, ConvertError> {
        let mut moves = [ChannelMove {
            pulse: self.gripper.home(),
            speed: None,
        }; ARM_CHANNELS];
        for (i, (slot, servo)) in moves.iter_mut().zip(self.joints.iter()).enumerate() {
            let angle = q.get(i).copied().unwrap_or_else(T::zero);
            let speed = match qdot.and_then(|v| v.get(i).copied()) {
                Some(w) => Some(servo.speed(w)?),
                None => None,
            };
            *slot = ChannelMove {
                pulse: servo.angle_to_pulse(angle)?,
                speed,
            };
        }
        let mut len = JOINTS;
        if let Some(g) = gripper {
            let speed = match g.speed {
                Some(v) => Some(self.gripper.speed(v)?),
                None => None,
            };
            if let Some(slot) = moves.get_mut(JOINTS) {
                *slot = ChannelMove {
                    pulse: self.gripper.opening_to_pulse(g.opening)?,
                    speed,
                };
                len = ARM_CHANNELS;
            }
        }
        Ok(ArmMove { moves, len })
    }
}
