//! Time scalings: where along a segment the motion is at time t, and how fast it moves.

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use super::*;

/// s(tau) and ds/dt on one segment of length `d` at local time `tau` in [0, d].
pub(super) fn scaling<T: Real>(scaling: TimeScaling, tau: T, d: T) -> (T, T) {
    let x = tau.quotient(d).clamp(T::zero(), T::one());
    match scaling {
        TimeScaling::Quintic => {
            let (x2, x3) = (x * x, x * x * x);
            let s = x3 * (from_f64::<T>(10.0) - from_f64::<T>(15.0) * x + from_f64::<T>(6.0) * x2);
            let ds = (from_f64::<T>(30.0) * x2 * (T::one() - x) * (T::one() - x)).quotient(d);
            (s, ds)
        }
        TimeScaling::Trapezoidal => {
            // Accelerate over the first quarter, cruise, decelerate over the last quarter:
            // peak rate 4 / (3 d), acceleration 16 / (3 d^2).
            let q: T = from_f64(0.25);
            let vmax = from_f64::<T>(4.0 / 3.0);
            if x < q {
                let s = vmax * x * x / (from_f64::<T>(2.0) * q);
                // `quotient` where the divisor is not a constant, as in the quintic: no
                // 64-bit division (in fixed point) and no panic site.
                (s, (vmax * x / q).quotient(d))
            } else if x > T::one() - q {
                let r = T::one() - x;
                (
                    T::one() - vmax * r * r / (from_f64::<T>(2.0) * q),
                    (vmax * r / q).quotient(d),
                )
            } else {
                (vmax * (x - q / from_f64::<T>(2.0)), vmax.quotient(d))
            }
        }
        TimeScaling::Step => {
            if tau > T::zero() {
                (T::one(), T::zero())
            } else {
                (T::zero(), T::zero())
            }
        }
    }
}

/// Finds the segment holding `t`: (index of the segment's end point, local time).
pub(super) fn segment<T: Real>(durations: impl Iterator<Item = T>, t: T) -> Option<(usize, T, T)> {
    let mut start = T::zero();
    let mut last = None;
    for (i, d) in durations.enumerate().skip(1) {
        if t <= start + d {
            return Some((i, t - start, d));
        }
        start += d;
        last = Some((i, d, d));
    }
    last
}

/// The waypoints around time `tc` and the time scaling there: (segment start, segment end,
/// s, ds/dt). ds/dt is zero outside the motion (`moving` false) and before t = 0.
pub(super) fn waypoint_segment<T: Real, P: Copy>(
    points: &[P],
    duration: impl Fn(&P) -> T,
    sc: TimeScaling,
    t: T,
    tc: T,
    moving: bool,
) -> Result<(P, P, T, T), TrajectoryError> {
    let too_few = TrajectoryError::TooFewWaypoints {
        count: points.len(),
    };
    let (i, tau, d) = segment(points.iter().map(&duration), tc).ok_or(too_few)?;
    let (Some(a), Some(b)) = (points.get(i - 1), points.get(i)) else {
        return Err(too_few);
    };
    let (s, ds) = if t <= T::zero() {
        (T::zero(), T::zero())
    } else {
        scaling(sc, tau, d)
    };
    Ok((*a, *b, s, if moving { ds } else { T::zero() }))
}
