//! Building a motion from its wire form: every field checked, then converted to the scalar.
//!
//! One builder per kind of motion, each `#[inline(never)]`: they run once per motion, not
//! per tick, and inlined into `Firmware::poll` they cost the M0 image 5 KB more than apart.

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use super::*;

fn finite(field: Parameter, x: f32) -> Result<f32, TrajectoryError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(TrajectoryError::NotFinite { field })
    }
}

fn bounded(field: Parameter, x: f32, limit: f32) -> Result<f32, TrajectoryError> {
    let x = finite(field, x)?;
    if x.abs() > limit {
        return Err(TrajectoryError::OutOfRange {
            field,
            value: x,
            limit: if x > 0.0 { limit } else { -limit },
        });
    }
    Ok(x)
}

fn duration(field: Parameter, x: f32) -> Result<f32, TrajectoryError> {
    let x = finite(field, x)?;
    if x < MIN_DURATION {
        return Err(TrajectoryError::OutOfRange {
            field,
            value: x,
            limit: MIN_DURATION,
        });
    }
    if x > MAX_DURATION {
        return Err(TrajectoryError::OutOfRange {
            field,
            value: x,
            limit: MAX_DURATION,
        });
    }
    Ok(x)
}

fn point<T: Real>(field: Parameter, p: &[f32; 3]) -> Result<Vector3<T>, TrajectoryError> {
    for &c in p.iter() {
        bounded(field, c, MAX_COORDINATE)?;
    }
    Ok(Vector3::new(from_f32(p[0]), from_f32(p[1]), from_f32(p[2])))
}

/// Distance of two wire points, in f32: their coordinates are bounded by
/// [`MAX_COORDINATE`], so the squares cannot overflow.
fn distance(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let sq: f32 = a.iter().zip(b.iter()).map(|(x, y)| (x - y) * (x - y)).sum();
    libm::sqrtf(sq)
}

fn speed_bound(field: Parameter, dist: f32, duration: f32) -> Result<(), TrajectoryError> {
    let speed = dist / duration;
    // NaN fails too.
    if speed.is_nan() || speed > MAX_SPEED {
        return Err(TrajectoryError::OutOfRange {
            field,
            value: speed,
            limit: MAX_SPEED,
        });
    }
    Ok(())
}

fn phase_bound(field: Parameter, omega: f32, total: f32) -> Result<(), TrajectoryError> {
    let phase = omega.abs() * total;
    if phase > MAX_PHASE {
        return Err(TrajectoryError::OutOfRange {
            field,
            value: phase,
            limit: MAX_PHASE,
        });
    }
    Ok(())
}

fn orientation_law<T: Real>(
    o: &Orientation,
    d1: T,
    total: f32,
) -> Result<OrientationLaw<T>, TrajectoryError> {
    let pitch = match o.pitch {
        Pitch::Constant(p) => {
            PitchLaw::Constant(from_f32(bounded(Parameter::Pitch, p, MAX_ANGLE)?))
        }
        Pitch::Sine {
            offset,
            amplitude,
            omega,
        } => {
            bounded(Parameter::PitchOffset, offset, MAX_ANGLE)?;
            bounded(Parameter::PitchAmplitude, amplitude, MAX_ANGLE)?;
            bounded(Parameter::PitchOmega, omega, MAX_RATE)?;
            phase_bound(Parameter::PitchPhase, omega, total)?;
            PitchLaw::Sine {
                offset: from_f32(offset),
                amplitude: from_f32(amplitude),
                omega: from_f32(omega),
            }
        }
        Pitch::MaxWorkspace => PitchLaw::MaxWorkspace { d1 },
    };
    let roll = match o.roll {
        Roll::Linear { start, rate } => {
            bounded(Parameter::RollStart, start, MAX_ANGLE)?;
            bounded(Parameter::RollRate, rate, MAX_RATE)?;
            phase_bound(Parameter::RollTotal, rate, total)?;
            RollLaw::Linear {
                start: from_f32(start),
                rate: from_f32(rate),
            }
        }
        Roll::Sine {
            offset,
            amplitude,
            omega,
        } => {
            bounded(Parameter::RollOffset, offset, MAX_ANGLE)?;
            bounded(Parameter::RollAmplitude, amplitude, MAX_ANGLE)?;
            bounded(Parameter::RollOmega, omega, MAX_RATE)?;
            phase_bound(Parameter::RollPhase, omega, total)?;
            RollLaw::Sine {
                offset: from_f32(offset),
                amplitude: from_f32(amplitude),
                omega: from_f32(omega),
            }
        }
    };
    Ok(OrientationLaw { pitch, roll })
}

/// A line from `a` to `b` in `d` seconds.
#[inline(never)]
fn line<T: Real>(
    (a, b): (&[f32; 3], &[f32; 3]),
    d: f32,
    orientation: &Orientation,
    robot: &Robot<T>,
) -> Result<Motion<T>, TrajectoryError> {
    let d = duration(Parameter::Duration, d)?;
    let (start, end) = (point(Parameter::Start, a)?, point(Parameter::End, b)?);
    speed_bound(Parameter::LineSpeed, distance(a, b), d)?;
    Ok(Motion {
        kind: Kind::Line {
            start,
            end,
            orientation: orientation_law(orientation, robot.d1, d)?,
        },
        duration: from_f32(d),
        stopping_joint: None,
    })
}

/// Checks that a circle's axes are orthonormal, in f32, the wire's precision: the
/// tolerance is 1e-3.
fn orthonormal(u: &[f32; 3], v: &[f32; 3]) -> Result<(), TrajectoryError> {
    let (uu, vv) = (
        point::<f32>(Parameter::AxisU, u)?,
        point::<f32>(Parameter::AxisV, v)?,
    );
    let dev = (uu.norm() - 1.0)
        .abs()
        .max((vv.norm() - 1.0).abs())
        .max(uu.dot(&vv).abs());
    if dev > 1e-3 {
        return Err(TrajectoryError::NotOrthonormal { deviation: dev });
    }
    Ok(())
}

/// A circle's wire fields, borrowed from its [`MotionSpec::Circle`].
struct CircleFields<'a> {
    center: &'a [f32; 3],
    radius: f32,
    u: &'a [f32; 3],
    v: &'a [f32; 3],
    omega: f32,
    phase: f32,
    duration: f32,
    orientation: &'a Orientation,
}

/// A circle, checked field by field.
#[inline(never)]
fn circle<T: Real>(c: CircleFields<'_>, robot: &Robot<T>) -> Result<Motion<T>, TrajectoryError> {
    let CircleFields {
        center,
        radius,
        u,
        v,
        omega,
        phase,
        duration: d,
        orientation,
    } = c;
    let d = duration(Parameter::Duration, d)?;
    let r = bounded(Parameter::Radius, radius, MAX_COORDINATE)?;
    if r <= 0.0 {
        return Err(TrajectoryError::OutOfRange {
            field: Parameter::Radius,
            value: r,
            limit: 0.0,
        });
    }
    bounded(Parameter::Omega, omega, MAX_RATE)?;
    speed_bound(Parameter::CircleSpeed, r * omega.abs(), 1.0)?;
    phase_bound(Parameter::CirclePhase, omega, d)?;
    bounded(Parameter::Phase, phase, MAX_ANGLE)?;
    orthonormal(u, v)?;
    Ok(Motion {
        kind: Kind::Circle {
            center: point(Parameter::Center, center)?,
            radius: from_f32(r),
            u: point(Parameter::AxisU, u)?,
            v: point(Parameter::AxisV, v)?,
            omega: from_f32(omega),
            phase: from_f32(phase),
            orientation: orientation_law(orientation, robot.d1, d)?,
        },
        duration: from_f32(d),
        stopping_joint: None,
    })
}

/// Constant joint rates `qdot` from `start` for at most `max_duration`; the first joint to
/// reach its limit ends the motion (seed 4.4).
#[inline(never)]
fn joint_velocity<T: Real>(
    qdot: &[f32],
    max_duration: f32,
    robot: &Robot<T>,
    start: &Joints<T>,
) -> Result<Motion<T>, TrajectoryError> {
    let max_d = duration(Parameter::MaxDuration, max_duration)?;
    for &x in qdot.iter() {
        bounded(Parameter::Qdot, x, MAX_RATE)?;
    }
    let qd: Joints<T> = Joints::from_fn(|i, _| from_f32(qdot.get(i).copied().unwrap_or(0.0)));
    let mut end = from_f32::<T>(max_d);
    let mut stopping_joint = None;
    for i in 0..JOINTS {
        let rate = qd[i];
        if rate.is_zero() {
            continue;
        }
        let limit = if rate > T::zero() {
            robot.upper[i]
        } else {
            robot.lower[i]
        };
        // Compared before dividing: a tiny rate would make the quotient overflow fixed
        // point; a limit that is not reached in time does not end the motion. Distance to
        // that limit in the direction of motion.
        let room = (limit - start[i]).abs();
        if room <= rate.abs() * end {
            let t = room / rate.abs();
            if t < end {
                end = t;
                stopping_joint = Some(i);
            }
        }
    }
    Ok(Motion {
        kind: Kind::JointVelocity {
            start: *start,
            qdot: qd,
        },
        duration: end,
        stopping_joint,
    })
}

/// The checked duration of the segment that ends at waypoint `k`: 0 for the first, which
/// is where the motion starts.
fn waypoint_duration(k: usize, d: f32) -> Result<f32, TrajectoryError> {
    if k == 0 {
        Ok(0.0)
    } else {
        duration(Parameter::WaypointDuration, d)
    }
}

/// A waypoint motion needs somewhere to go: two points at least.
fn enough_waypoints(count: usize) -> Result<(), TrajectoryError> {
    if count < 2 {
        return Err(TrajectoryError::TooFewWaypoints { count });
    }
    Ok(())
}

/// Checks the sum of the segments' durations against [`MAX_DURATION`].
fn total_duration<T: Real>(total: T) -> Result<T, TrajectoryError> {
    if total > from_f32(MAX_DURATION) {
        return Err(TrajectoryError::OutOfRange {
            field: Parameter::TotalDuration,
            value: to_f32(total),
            limit: MAX_DURATION,
        });
    }
    Ok(total)
}

/// Joint-space waypoints, timed by `scaling`.
#[inline(never)]
fn joint_waypoints<T: Real>(
    points: &[JointWaypoint],
    scaling: TimeScaling,
) -> Result<Motion<T>, TrajectoryError> {
    enough_waypoints(points.len())?;
    let mut out: Vec<JointPoint<T>, MAX_WAYPOINTS> = Vec::new();
    let mut total = T::zero();
    for (k, JointWaypoint { q, duration: d }) in points.iter().enumerate() {
        for &x in q.iter() {
            bounded(Parameter::WaypointQ, x, MAX_ANGLE)?;
        }
        let d = waypoint_duration(k, *d)?;
        total += from_f32(d);
        let jp = JointPoint {
            q: Joints::from_fn(|i, _| from_f32(q.get(i).copied().unwrap_or(0.0))),
            duration: from_f32(d),
        };
        // Capacity equals the spec's.
        let _ = out.push(jp);
    }
    Ok(Motion {
        kind: Kind::JointWaypoints {
            points: out,
            scaling,
        },
        duration: total_duration(total)?,
        stopping_joint: None,
    })
}

/// Cartesian waypoints, timed by `scaling`; each segment's speed is bounded.
#[inline(never)]
fn cartesian_waypoints<T: Real>(
    points: &[CartesianWaypoint],
    scaling: TimeScaling,
) -> Result<Motion<T>, TrajectoryError> {
    enough_waypoints(points.len())?;
    let mut out: Vec<CartesianPoint<T>, MAX_WAYPOINTS> = Vec::new();
    let mut total = T::zero();
    for (k, p) in points.iter().enumerate() {
        let d = waypoint_duration(k, p.duration)?;
        if let Some(prev) = k.checked_sub(1).and_then(|j| points.get(j)) {
            let dist = distance(&prev.position, &p.position);
            speed_bound(Parameter::SegmentSpeed, dist, d)?;
        }
        total += from_f32(d);
        let cp = CartesianPoint {
            position: point(Parameter::WaypointPosition, &p.position)?,
            pitch: from_f32(bounded(Parameter::WaypointPitch, p.pitch, MAX_ANGLE)?),
            roll: from_f32(bounded(Parameter::WaypointRoll, p.roll, MAX_ANGLE)?),
            duration: from_f32(d),
        };
        // Capacity equals the spec's.
        let _ = out.push(cp);
    }
    Ok(Motion {
        kind: Kind::CartesianWaypoints {
            points: out,
            scaling,
        },
        duration: total_duration(total)?,
        stopping_joint: None,
    })
}

impl<T: Real> Motion<T> {
    /// Validates `spec` and converts it. `start` is where the arm is (joint-velocity motions
    /// start there); `robot` gives d1 and the joint limits.
    pub fn new(
        spec: &MotionSpec,
        robot: &Robot<T>,
        start: &Joints<T>,
    ) -> Result<Self, TrajectoryError> {
        match spec {
            MotionSpec::Line {
                start: a,
                end: b,
                duration: d,
                orientation,
            } => line((a, b), *d, orientation, robot),
            MotionSpec::Circle {
                center,
                radius,
                u,
                v,
                omega,
                phase,
                duration,
                orientation,
            } => circle(
                CircleFields {
                    center,
                    radius: *radius,
                    u,
                    v,
                    omega: *omega,
                    phase: *phase,
                    duration: *duration,
                    orientation,
                },
                robot,
            ),
            MotionSpec::JointVelocity { qdot, max_duration } => {
                joint_velocity(qdot, *max_duration, robot, start)
            }
            MotionSpec::JointWaypoints { points, scaling } => joint_waypoints(points, *scaling),
            MotionSpec::CartesianWaypoints { points, scaling } => {
                cartesian_waypoints(points, *scaling)
            }
        }
    }

    /// A joint-space quintic move from rest at `from` to rest at `to`, its peak rate
    /// `fraction` of the speed limits. `None` when the two are within `tolerance`.
    pub fn blend(
        robot: &Robot<T>,
        from: &Joints<T>,
        to: &Joints<T>,
        fraction: T,
        tolerance: T,
    ) -> Option<Self> {
        if (to - from).amax() <= tolerance {
            return None;
        }
        // A quintic's peak rate is 1.875 times its mean.
        let mut duration = from_f64::<T>(0.1);
        for i in 0..JOINTS {
            // `ratio`: `/`'s bits without its panic (the speed is validated positive).
            let t = (from_f64::<T>(1.875) * (to[i] - from[i]).abs())
                .ratio(fraction * robot.max_speed[i]);
            if t > duration {
                duration = t;
            }
        }
        Some(Motion {
            kind: Kind::Blend {
                from: *from,
                to: *to,
            },
            duration,
            stopping_joint: None,
        })
    }

    /// For a joint-velocity motion: the joint (0-based) whose limit ends it, if any.
    pub fn stopping_joint(&self) -> Option<usize> {
        self.stopping_joint
    }

    /// True for motions that start and end at speed (line, circle, constant joint rates):
    /// the trackers soften their start and end ([`crate::control::ControlConfig::ramp`]).
    pub fn is_abrupt(&self) -> bool {
        matches!(
            self.kind,
            Kind::Line { .. } | Kind::Circle { .. } | Kind::JointVelocity { .. }
        )
    }

    /// True for joint-space motions (their samples are [`Sample::Joint`]).
    pub fn is_joint_space(&self) -> bool {
        matches!(
            self.kind,
            Kind::JointVelocity { .. } | Kind::JointWaypoints { .. } | Kind::Blend { .. }
        )
    }

    /// True for position control through waypoints ([`TimeScaling::Step`]): the target
    /// jumps and the servos move at their speed limit.
    pub fn is_step(&self) -> bool {
        matches!(
            self.kind,
            Kind::JointWaypoints {
                scaling: TimeScaling::Step,
                ..
            } | Kind::CartesianWaypoints {
                scaling: TimeScaling::Step,
                ..
            }
        )
    }
}
