//! The seed's Euler parametrisation of the tool orientation, its inverse, the rate matrix W,
//! and the rotation error used by closed-loop tracking.
//!
//! R = R0 Rx(theta) Ry(phi) Rz(psi), R0 = `[[0,0,1],[0,-1,0],[1,0,0]]` (the tool frame at
//! q = 0). Here theta = q1, phi = -(q2 + q3 + q4), psi = q5 (ARCHITECTURE.md, erratum 3). The
//! angular velocity in frame 0 is omega = W (theta', phi', psi') with
//!
//! ```text
//! W = [[0,  s_theta, c_theta c_phi],
//!      [0, -c_theta, s_theta c_phi],
//!      [1,  0,       s_phi        ]]      det W = c_phi
//! ```
//!
//! (the seed prints W transposed: ARCHITECTURE.md, erratum 4). At phi = +-pi/2 the approach axis is
//! vertical, theta and psi turn about the same line, and W is singular.

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use core::fmt;

use nalgebra::{Matrix3, Vector3};

use crate::fk::euler_rotation;
use crate::scalar::{Real, atan2, from_f64, hypot, matrix_product, to_f32};

/// Euler angles of the tool orientation (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Euler<T: Real> {
    /// Yaw about z0 (for this arm always atan2(y, x) of the tool point).
    pub theta: T,
    /// Pitch of the approach axis above the horizontal.
    pub phi: T,
    /// Roll about the approach axis.
    pub psi: T,
}

/// Why an orientation computation has no answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OrientationError {
    /// |cos phi| is below the tolerance: the approach axis is vertical, W is singular and
    /// theta and psi are not separable.
    PitchSingular {
        /// The pitch (rad).
        phi: f32,
        /// Smallest |cos phi| accepted.
        limit: f32,
    },
}

impl fmt::Display for OrientationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OrientationError::PitchSingular { phi, limit } => write!(
                f,
                "pitch phi = {phi:.4} rad is at +-pi/2 (|cos phi| < {limit:.1e}): Euler rates are undefined there"
            ),
        }
    }
}

impl core::error::Error for OrientationError {}

/// Smallest |cos phi| accepted by the conversions that divide by it.
pub fn pitch_tolerance<T: Real>() -> T {
    from_f64(1e-4)
}

/// The sines and cosines of a set of Euler angles: a trajectory's sample needs R, W and
/// c_phi at the same angles, from one `sincos` of each angle (written out, where the
/// sample asked for six and left the optimiser to merge the repeated calls).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerTrig<T: Real> {
    /// sin theta.
    pub st: T,
    /// cos theta.
    pub ct: T,
    /// sin phi.
    pub sp: T,
    /// cos phi.
    pub cp: T,
    /// sin psi.
    pub ss: T,
    /// cos psi.
    pub cs: T,
}

impl<T: Real> EulerTrig<T> {
    /// The sines and cosines of `e`'s three angles.
    pub fn new(e: &Euler<T>) -> Self {
        let (st, ct) = e.theta.sincos();
        let (sp, cp) = e.phi.sincos();
        let (ss, cs) = e.psi.sincos();
        EulerTrig {
            st,
            ct,
            sp,
            cp,
            ss,
            cs,
        }
    }

    /// R = R0 Rx(theta) Ry(phi) Rz(psi): [`rotation`].
    pub fn rotation(&self) -> Matrix3<T> {
        euler_rotation(self.st, self.ct, self.sp, self.cp, self.ss, self.cs)
    }

    /// omega in frame 0 from Euler rates: [`angular_velocity`].
    pub fn angular_velocity(&self, rates: &Vector3<T>) -> Vector3<T> {
        let w = rate_matrix(self.st, self.ct, self.sp, self.cp);
        // nalgebra's `w * rates` term by term, in its order (the first column's product,
        // then the others added): the same bits in floating point, and each product by
        // `times`, without the M0's 64-bit multiply calls.
        Vector3::from_fn(|r, _| {
            (1..3).fold(w[(r, 0)].times(rates[0]), |acc, k| {
                acc + w[(r, k)].times(rates[k])
            })
        })
    }
}

/// R = R0 Rx(theta) Ry(phi) Rz(psi).
pub fn rotation<T: Real>(e: &Euler<T>) -> Matrix3<T> {
    EulerTrig::new(e).rotation()
}

/// The angles of R (the inverse of [`rotation`]); an error where phi = +-pi/2.
pub fn euler<T: Real>(r: &Matrix3<T>) -> Result<Euler<T>, OrientationError> {
    // Third column (c_theta c_phi, s_theta c_phi, s_phi); third row (c_phi c_psi, -c_phi s_psi, s_phi).
    let cp = hypot(r[(0, 2)], r[(1, 2)]);
    let phi = atan2(r[(2, 2)], cp);
    if cp < pitch_tolerance() {
        return Err(OrientationError::PitchSingular {
            phi: to_f32(phi),
            limit: to_f32(pitch_tolerance::<T>()),
        });
    }
    Ok(Euler {
        theta: atan2(r[(1, 2)], r[(0, 2)]),
        phi,
        psi: atan2(-r[(2, 1)], r[(2, 0)]),
    })
}

/// The rate matrix W at the given angles: omega = W (theta', phi', psi').
pub fn w_matrix<T: Real>(e: &Euler<T>) -> Matrix3<T> {
    let (st, ct) = e.theta.sincos();
    let (sp, cp) = e.phi.sincos();
    rate_matrix(st, ct, sp, cp)
}

/// W from the sines and cosines of theta and phi.
fn rate_matrix<T: Real>(st: T, ct: T, sp: T, cp: T) -> Matrix3<T> {
    let (z, o) = (T::zero(), T::one());
    // `times`: `*`'s bits, without the M0's 64-bit multiply calls.
    Matrix3::new(z, st, ct.times(cp), z, -ct, st.times(cp), o, z, sp)
}

/// omega in frame 0 from Euler rates.
pub fn angular_velocity<T: Real>(e: &Euler<T>, rates: &Vector3<T>) -> Vector3<T> {
    EulerTrig::new(e).angular_velocity(rates)
}

/// Euler rates from omega (W^-1 omega); an error where W is singular.
pub fn euler_rates<T: Real>(
    e: &Euler<T>,
    omega: &Vector3<T>,
) -> Result<Vector3<T>, OrientationError> {
    let (st, ct) = e.theta.sincos();
    let (sp, cp) = e.phi.sincos();
    if cp.abs() < pitch_tolerance() {
        return Err(OrientationError::PitchSingular {
            phi: to_f32(e.phi),
            limit: to_f32(pitch_tolerance::<T>()),
        });
    }
    // Closed-form inverse of W (det W = c_phi).
    let psi_rate = (ct * omega[0] + st * omega[1]).quotient(cp);
    let phi_rate = st * omega[0] - ct * omega[1];
    let theta_rate = omega[2] - sp * psi_rate;
    Ok(Vector3::new(theta_rate, phi_rate, psi_rate))
}

/// The rotation vector e with `exp([e]x) R = R_ref`: the orientation error in frame 0, so that
/// omega = K e turns R towards R_ref. Accurate for every angle up to pi.
pub fn rotation_error<T: Real>(r_ref: &Matrix3<T>, r: &Matrix3<T>) -> Vector3<T> {
    let m = matrix_product(r_ref, &r.transpose());
    let vee = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    );
    let two: T = from_f64(2.0);
    // 2 sin(angle) axis = vee; 2 cos(angle) = trace - 1.
    let s2 = vee.norm();
    let c2 = m.trace() - T::one();
    let angle = atan2(s2, c2);
    let tiny: T = from_f64(1e-6);
    if s2 > tiny {
        return vee * angle.quotient(s2);
    }
    if c2 > T::zero() {
        // Identity (or nearly): first order.
        return vee / two;
    }
    // Angle pi: the axis from the symmetric part, (M + I) / 2 = a a^T.
    let sym = (m + Matrix3::identity()) / two;
    let (mut k, mut best) = (0, sym[(0, 0)]);
    for i in 1..3 {
        if sym[(i, i)] > best {
            best = sym[(i, i)];
            k = i;
        }
    }
    let col = sym.column(k).into_owned();
    let n = col.norm();
    if n > T::zero() {
        col * (T::pi() / n)
    } else {
        Vector3::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::tool_pose;
    use crate::robot::{Joints, Robot};
    use crate::scalar::Fixed;
    use crate::test_rng::uniform;

    /// The shared sines and cosines give `w_matrix(e) * rates` bit for bit, down to the sign
    /// of zero: angles and rates drawn over the arm's range, some of them exactly zero.
    fn shared_trig_gives_w_times_rates<T: Real>() {
        let same = |a: T, b: T| a == b && a.is_sign_negative() == b.is_sign_negative();
        let mut seed = 5u64;
        let mut draw = |scale: f64| {
            let u = uniform(&mut seed);
            // One draw in eight exactly zero, of either sign in floating point.
            match (u * 8.0) as u32 {
                0 => from_f64::<T>(0.0),
                1 => -from_f64::<T>(0.0),
                _ => from_f64::<T>((2.0 * u - 1.0) * scale),
            }
        };
        for _ in 0..5_000 {
            let e = Euler {
                theta: draw(3.1),
                phi: draw(1.5),
                psi: draw(3.1),
            };
            let rates = Vector3::new(draw(4.0), draw(4.0), draw(4.0));
            let got = EulerTrig::new(&e).angular_velocity(&rates);
            let want = w_matrix(&e) * rates;
            for r in 0..3 {
                assert!(
                    same(got[r], want[r]),
                    "{e:?} {rates:?}: {got:?} vs {want:?}"
                );
            }
        }
    }

    #[test]
    fn the_shared_trig_gives_w_times_the_rates_bit_for_bit() {
        shared_trig_gives_w_times_rates::<f32>();
        shared_trig_gives_w_times_rates::<f64>();
        shared_trig_gives_w_times_rates::<Fixed>();
    }

    #[test]
    fn euler_angles_of_the_arm_are_q1_minus_q234_and_q5() {
        let r = Robot::<f64>::lynx();
        let q = Joints::from_row_slice(&[0.4, 0.3, -0.5, 0.6, -0.9]);
        let e = euler(&tool_pose(&r, &q).rotation).unwrap();
        assert!((e.theta - 0.4).abs() < 1e-12);
        assert!((e.phi + (0.3 - 0.5 + 0.6)).abs() < 1e-12);
        assert!((e.psi + 0.9).abs() < 1e-12);
    }

    #[test]
    fn rotation_and_euler_are_inverse() {
        for (t, p, s) in [
            (0.3f64, -0.7f64, 1.1f64),
            (-2.0, 1.2, -3.0),
            (3.0, 0.0, 0.0),
        ] {
            let e = Euler {
                theta: t,
                phi: p,
                psi: s,
            };
            let back = euler(&rotation(&e)).unwrap();
            assert!(
                (back.theta - t).abs() < 1e-12
                    && (back.phi - p).abs() < 1e-12
                    && (back.psi - s).abs() < 1e-12
            );
        }
        let e = Euler {
            theta: 0.2,
            phi: core::f64::consts::FRAC_PI_2,
            psi: 0.1,
        };
        assert!(matches!(
            euler(&rotation(&e)),
            Err(OrientationError::PitchSingular { .. })
        ));
    }

    #[test]
    fn w_maps_euler_rates_to_the_angular_velocity_of_r() {
        // omega from central differences of R(t) along a path in Euler angles.
        let path = |t: f64| Euler {
            theta: 0.3 + 0.5 * t,
            phi: 0.2 * (2.0 * t).sin(),
            psi: 5.0 * t,
        };
        let rates = |t: f64| Vector3::new(0.5, 0.4 * (2.0 * t).cos(), 5.0);
        let h = 1e-6;
        for k in 0..20 {
            let t = k as f64 * 0.1;
            let m = rotation(&path(t + h)) * rotation(&path(t - h)).transpose();
            let a = (m - m.transpose()) * 0.5;
            let fd = Vector3::new(a[(2, 1)], a[(0, 2)], a[(1, 0)]) / (2.0 * h);
            let w = angular_velocity(&path(t), &rates(t));
            assert!((w - fd).amax() < 1e-6, "t = {t}: {w:?} vs {fd:?}");
            let back = euler_rates(&path(t), &w).unwrap();
            assert!((back - rates(t)).amax() < 1e-12);
        }
    }

    #[test]
    fn the_seeds_printed_w_is_the_transpose_and_only_agrees_at_zero() {
        let e = Euler {
            theta: 0.5,
            phi: 0.3,
            psi: 0.0,
        };
        let w = w_matrix(&e);
        let (st, ct, sp, cp) = (0.5f64.sin(), 0.5f64.cos(), 0.3f64.sin(), 0.3f64.cos());
        let seed = Matrix3::new(0.0, 0.0, 1.0, st, -ct, 0.0, ct * cp, st * cp, sp);
        assert!((w - seed.transpose()).amax() < 1e-15);
        assert!((w - seed).amax() > 0.1);
        let z = Euler {
            theta: 0.0,
            phi: 0.0,
            psi: 0.0,
        };
        let ws = Matrix3::new(0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.0);
        assert!((w_matrix(&z) - ws).amax() < 1e-15);
    }

    #[test]
    fn rotation_error_is_the_log_of_r_ref_r_transpose() {
        let r = rotation(&Euler {
            theta: 0.3,
            phi: 0.2,
            psi: -0.4,
        });
        for axis_angle in [
            Vector3::new(0.01, -0.02, 0.03),
            Vector3::new(1.0, 2.0, -0.5),
            Vector3::new(0.0, 3.0, 0.0),
        ] {
            let delta = nalgebra::Rotation3::from_scaled_axis(axis_angle);
            let r_ref = delta.matrix() * r;
            let e = rotation_error(&r_ref, &r);
            let want = if axis_angle.norm() > core::f64::consts::PI {
                delta.scaled_axis()
            } else {
                axis_angle
            };
            assert!((e - want).amax() < 1e-9, "{e:?} vs {want:?}");
        }
        // Exactly pi.
        let r_ref =
            nalgebra::Rotation3::from_scaled_axis(Vector3::new(0.0, 0.0, core::f64::consts::PI))
                .matrix()
                * r;
        let e = rotation_error(&r_ref, &r);
        assert!((e.norm() - core::f64::consts::PI).abs() < 1e-9 && e[2].abs() > 3.0);
    }
}
