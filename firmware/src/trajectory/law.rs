//! The laws of motion: sampling a validated motion at time t.

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use super::scaling::{scaling, waypoint_segment};
use super::*;
use crate::scalar::scaled;

pub(super) fn periodic<T: Real>(offset: T, amplitude: T, omega: T, t: T) -> (T, T) {
    // `times` and `scaled` in the Cartesian laws: `*`'s bits, without the M0's 64-bit
    // multiply calls. The joint laws keep `*`: their ticks cost a third of a Cartesian
    // one's, and their products written out would add 0.8 KB of flash.
    let (s, c) = wrap_angle(omega.times(t)).sincos();
    (offset + amplitude.times(s), amplitude.times(omega).times(c))
}

pub(super) fn cartesian<T: Real>(
    position: Vector3<T>,
    velocity: Vector3<T>,
    pitch: (T, T),
    roll: (T, T),
    t: T,
) -> Result<Sample<T>, TrajectoryError> {
    let (x, y) = (position[0], position[1]);
    let r = hypot(x, y);
    if r < from_f64(MIN_AXIS_DISTANCE) {
        return Err(TrajectoryError::OnBaseAxis {
            t: to_f32(t),
            distance: to_f32(r),
        });
    }
    let theta = atan2(y, x);
    // Equation 6, with the division by r^2 split to stay in fixed-point range.
    let mut unit = [x, y];
    T::divide_all(&mut unit, r);
    let theta_rate = (unit[0].times(velocity[1]) - unit[1].times(velocity[0])).quotient(r);
    let euler = Euler {
        theta,
        phi: pitch.0,
        psi: roll.0,
    };
    let rates = Vector3::new(theta_rate, pitch.1, roll.1);
    let trig = EulerTrig::new(&euler);
    if trig.cp.abs() < crate::orientation::pitch_tolerance() {
        return Err(TrajectoryError::Orientation(
            OrientationError::PitchSingular {
                phi: to_f32(pitch.0),
                limit: to_f32(crate::orientation::pitch_tolerance::<T>()),
            },
        ));
    }
    Ok(Sample::Cartesian(CartesianSample {
        position,
        velocity,
        euler,
        euler_rates: rates,
        rotation: trig.rotation(),
        omega: trig.angular_velocity(&rates),
    }))
}

pub(super) fn law_angles<T: Real>(
    law: &OrientationLaw<T>,
    position: &Vector3<T>,
    velocity: &Vector3<T>,
    t: T,
) -> ((T, T), (T, T)) {
    let pitch = match law.pitch {
        PitchLaw::Constant(p) => (p, T::zero()),
        PitchLaw::Sine {
            offset,
            amplitude,
            omega,
        } => periodic(offset, amplitude, omega, t),
        PitchLaw::MaxWorkspace { d1 } => {
            // phi = atan2(z - d1, r), approach through the shoulder: ARCHITECTURE.md, erratum 9.
            let (x, y, z) = (position[0], position[1], position[2] - d1);
            let r = hypot(x, y);
            let rdot = if r > T::zero() {
                (x.times(velocity[0]) + y.times(velocity[1])) / r
            } else {
                T::zero()
            };
            let rho = hypot(r, z);
            let rate = if rho > T::zero() {
                ((velocity[2].times(r) - z.times(rdot)) / rho) / rho
            } else {
                T::zero()
            };
            (atan2(z, r), rate)
        }
    };
    let roll = match law.roll {
        RollLaw::Linear { start, rate } => (start + rate.times(t), rate),
        RollLaw::Sine {
            offset,
            amplitude,
            omega,
        } => periodic(offset, amplitude, omega, t),
    };
    (pitch, roll)
}

impl<T: Real> Trajectory<T> for Motion<T> {
    fn duration(&self) -> T {
        self.duration
    }

    fn sample(&self, t: T) -> Result<Sample<T>, TrajectoryError> {
        if !is_finite(t) {
            return Err(TrajectoryError::NotFinite {
                field: Parameter::Time,
            });
        }
        // Inside [0, duration] the motion's own rates (one-sided at the ends, so a tracker
        // starting at t = 0 knows how fast the motion starts); outside, at rest.
        let moving = t >= T::zero() && t <= self.duration;
        let tc = t.clamp(T::zero(), self.duration);
        match &self.kind {
            Kind::Line {
                start,
                end,
                orientation,
            } => {
                // The fraction done and the rate by one divisor (fixed point: one reciprocal).
                let d = end - start;
                let mut per_duration = [tc, d[0], d[1], d[2]];
                T::divide_all(&mut per_duration, self.duration);
                let [x, vx, vy, vz] = per_duration;
                let p = start + scaled(&d, x);
                let v = if moving {
                    Vector3::new(vx, vy, vz)
                } else {
                    Vector3::zeros()
                };
                let (pitch, roll) = law_angles(orientation, &p, &v, tc);
                let (pitch, roll) = if moving {
                    (pitch, roll)
                } else {
                    ((pitch.0, T::zero()), (roll.0, T::zero()))
                };
                cartesian(p, v, pitch, roll, tc)
            }
            Kind::Circle {
                center,
                radius,
                u,
                v,
                omega,
                phase,
                orientation,
            } => {
                let (s, c) = wrap_angle(omega.times(tc) + *phase).sincos();
                let p = center + scaled(&(scaled(u, c) + scaled(v, s)), *radius);
                let vel = if moving {
                    scaled(&(scaled(v, c) - scaled(u, s)), radius.times(*omega))
                } else {
                    Vector3::zeros()
                };
                let (pitch, roll) = law_angles(orientation, &p, &vel, tc);
                let (pitch, roll) = if moving {
                    (pitch, roll)
                } else {
                    ((pitch.0, T::zero()), (roll.0, T::zero()))
                };
                cartesian(p, vel, pitch, roll, tc)
            }
            Kind::Blend { from, to } => {
                let (x, dx) = scaling(TimeScaling::Quintic, tc, self.duration);
                let dq = to - from;
                Ok(Sample::Joint(JointSample {
                    q: from + dq * x,
                    qdot: if moving { dq * dx } else { Joints::zeros() },
                }))
            }
            Kind::JointVelocity { start, qdot } => {
                let q = start + qdot * tc;
                Ok(Sample::Joint(JointSample {
                    q,
                    qdot: if moving { *qdot } else { Joints::zeros() },
                }))
            }
            Kind::JointWaypoints {
                points,
                scaling: sc,
            } => {
                let (a, b, s, ds) = waypoint_segment(points, |p| p.duration, *sc, t, tc, moving)?;
                let dq = b.q - a.q;
                Ok(Sample::Joint(JointSample {
                    q: a.q + dq * s,
                    qdot: dq * ds,
                }))
            }
            Kind::CartesianWaypoints {
                points,
                scaling: sc,
            } => {
                let (a, b, s, ds) = waypoint_segment(points, |p| p.duration, *sc, t, tc, moving)?;
                let d = b.position - a.position;
                let p = a.position + scaled(&d, s);
                let v = scaled(&d, ds);
                let (dp, dr) = (b.pitch - a.pitch, b.roll - a.roll);
                let pitch = (a.pitch + dp.times(s), dp.times(ds));
                let roll = (a.roll + dr.times(s), dr.times(ds));
                cartesian(p, v, pitch, roll, tc)
            }
        }
    }
}
