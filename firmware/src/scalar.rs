//! The scalar the firmware computes in, and the few functions whose library versions are
//! unsafe for fixed point.
//!
//! Every algorithm is generic over [`Real`]: `f32`, `f64`, or one of simba's fixed-point
//! types ([`Fixed`] is the one this project validates). Two traps of the fixed types are
//! handled here once: cordic's `atan2` divides `y / x` before reducing the angle (and
//! overflows when `|y| >> |x|`), and its `sqrt` misbehaves on large inputs; [`atan2`] and
//! [`sqrt`] below keep their arguments in the range where every scalar is accurate.

#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0)` is true for NaN as well: the negation is the point"
)]

use nalgebra::RealField;

/// A scalar the firmware can compute in: nalgebra's `RealField`, by value.
pub trait Real: RealField + Copy {}

impl<T: RealField + Copy> Real for T {}

/// The fixed-point type the firmware is validated in: 32 bits, 16 fractional bits
/// (resolution 15 um in metres, range +-32768). See the crate README for measured error
/// bounds against `f64`.
pub type Fixed = simba::scalar::FixedI16F16;

/// Converts a constant into the scalar. For set-up paths (robot description, messages):
/// hot loops use values converted once.
#[inline]
pub fn from_f64<T: Real>(x: f64) -> T {
    T::from_subset(&x)
}

/// Converts a wire value (`f32`) into the scalar.
#[inline]
pub fn from_f32<T: Real>(x: f32) -> T {
    T::from_subset(&(x as f64))
}

/// Converts the scalar to `f64` (reports, host side, tests).
#[inline]
pub fn to_f64<T: Real>(x: T) -> f64 {
    x.to_subset().unwrap_or(f64::NAN)
}

/// Converts the scalar to `f32` (wire).
#[inline]
pub fn to_f32<T: Real>(x: T) -> f32 {
    to_f64(x) as f32
}

/// `2` in the scalar.
#[inline]
pub fn two<T: Real>() -> T {
    T::one() + T::one()
}

/// `1/2` in the scalar.
#[inline]
pub fn half<T: Real>() -> T {
    T::one() / two::<T>()
}

/// Four-quadrant arctangent that only ever evaluates `atan` on a ratio in [-1, 1], so it
/// neither overflows nor loses precision in fixed point. `atan2(0, 0) = 0`.
pub fn atan2<T: Real>(y: T, x: T) -> T {
    let ay = y.abs();
    let ax = x.abs();
    if ax.is_zero() && ay.is_zero() {
        return T::zero();
    }
    let pi = T::pi();
    let half_pi = T::frac_pi_2();
    // The octant reduction: atan(|small| / |large|) is in [0, pi/4].
    let base = if ay <= ax {
        (ay / ax).atan()
    } else {
        half_pi - (ax / ay).atan()
    };
    let angle = if x < T::zero() { pi - base } else { base };
    if y < T::zero() { -angle } else { angle }
}

/// Square root, zero for negative (or NaN) input, evaluated on a rescaled argument when the
/// input is large so that fixed-point implementations stay in range.
#[inline]
pub fn sqrt<T: Real>(x: T) -> T {
    // Written as a negated comparison so that a NaN also yields zero.
    if !(x > T::zero()) {
        return T::zero();
    }
    if x > from_f64(256.0) {
        sqrt_large(x)
    } else {
        x.sqrt()
    }
}

/// The rescaled branch of [`sqrt`], kept out of line so that the common one inlines.
#[cold]
fn sqrt_large<T: Real>(x: T) -> T {
    let scaled = x / from_f64::<T>(256.0);
    // Only infinity is unchanged by the division: its root is itself (and the recursion
    // would not end).
    if scaled == x {
        return x;
    }
    // sqrt(x) = 16 sqrt(x / 256): keeps the library's argument small.
    let sixteen: T = from_f64(16.0);
    sixteen * sqrt(scaled)
}

/// `sqrt(a^2 + b^2)` without overflowing the intermediate squares in fixed point.
pub fn hypot<T: Real>(a: T, b: T) -> T {
    let aa = a.abs();
    let ab = b.abs();
    let (big, small) = if aa >= ab { (aa, ab) } else { (ab, aa) };
    if big.is_zero() {
        return T::zero();
    }
    let r = small / big;
    big * sqrt(T::one() + r * r)
}

/// Wraps an angle into (-pi, pi] in constant time (one floor, no loop), for any finite input.
pub fn wrap_angle<T: Real>(a: T) -> T {
    let pi = T::pi();
    let two_pi = T::two_pi();
    let turns = ((a + pi) / two_pi).floor();
    let w = a - turns * two_pi;
    // Rounding can leave w at exactly -pi (or a hair below): the range is half-open.
    if w <= -pi {
        w + two_pi
    } else if w > pi {
        w - two_pi
    } else {
        w
    }
}

/// True when the value is a usable number (not NaN, not infinite). Fixed point is always finite.
#[inline]
pub fn is_finite<T: Real>(x: T) -> bool {
    to_f64(x).is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_matches_std_in_every_quadrant() {
        for i in 0..360 {
            let a = (i as f64).to_radians() * 1.0 - core::f64::consts::PI + 1e-3;
            for r in [1e-3, 0.5, 3.0] {
                let (y, x) = (r * a.sin(), r * a.cos());
                let got = atan2(y, x);
                assert!((got - y.atan2(x)).abs() < 1e-12, "{y} {x}: {got}");
            }
        }
        assert_eq!(atan2(0.0f64, 0.0), 0.0);
        assert!((atan2(1.0f64, 0.0) - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((atan2(0.0f64, -1.0) - core::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn atan2_in_fixed_point_survives_steep_ratios() {
        // cordic's own atan2 overflows here (y / x = 2e4 > I16F16 range).
        let y: Fixed = from_f64(2.0);
        let x: Fixed = from_f64(0.0001);
        let got = to_f64(atan2(y, x));
        assert!((got - 2.0f64.atan2(0.0001)).abs() < 1e-3, "{got}");
    }

    #[test]
    fn sqrt_and_hypot_stay_in_range_in_fixed_point() {
        let x: Fixed = from_f64(20000.0);
        assert!((to_f64(sqrt(x)) - 20000f64.sqrt()).abs() < 1e-2);
        let h: Fixed = hypot(from_f64(150.0), from_f64(200.0));
        assert!((to_f64(h) - 250.0).abs() < 1e-2);
        assert_eq!(sqrt(-1.0f64), 0.0);
        assert_eq!(sqrt(f64::NAN), 0.0);
        assert_eq!(sqrt(f32::INFINITY), f32::INFINITY);
        assert_eq!(sqrt(1e30f32), 1e15);
    }

    #[test]
    fn wrap_angle_is_bounded_for_huge_input() {
        assert!((wrap_angle(3.0 * core::f64::consts::PI) - core::f64::consts::PI).abs() < 1e-12);
        let w = wrap_angle(1e30f64);
        assert!(w.is_finite() && w.abs() <= core::f64::consts::PI);
        for k in -40..40 {
            let a = 0.3 + k as f64 * core::f64::consts::TAU;
            assert!((wrap_angle(a) - 0.3).abs() < 1e-9, "{a}");
        }
        let f: Fixed = wrap_angle(from_f64(628.0));
        assert!((to_f64(f) - (628.0f64 - 100.0 * core::f64::consts::TAU)).abs() < 2e-3);
    }
}
