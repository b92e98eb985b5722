//! Small dense-vector helpers on plain arrays: dot products, largest entry, scaling.

#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0)` is true for NaN as well: the negation is the point"
)]
#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices and fixed-size arrays indexed by constants or by loops over their own dimensions: cannot panic"
)]

use crate::scalar::{Real, is_finite};

pub(super) fn dot<T: Real, const N: usize>(a: &[T; N], b: &[T; N]) -> T {
    T::sum_of_products(a.iter().copied().zip(b.iter().copied()))
}

pub(super) fn amax<T: Real, const N: usize>(v: &[T; N]) -> T {
    v.iter().fold(T::zero(), |m, &x| m.max(x.abs()))
}

/// `v` scaled by a power of two so that its largest entry is in [1/2, 1) (exact: a shift
/// in fixed point), or `None` for a zero (or non-finite) one. The inverse iteration needs
/// only a direction of a known size: this gives one without a square root or a
/// reciprocal (in fixed point about a thousand instructions fewer on the M0).
pub(super) fn scale_to_unit_max<T: Real, const N: usize>(v: &[T; N]) -> Option<[T; N]> {
    let m = amax(v);
    if !(m > T::zero() && is_finite(m)) {
        return None;
    }
    let k = m.unit_exponent();
    Some(v.map(|x| x.scale_by_power_of_two(k)))
}
