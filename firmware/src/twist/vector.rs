//! Small dense-vector helpers on plain arrays: dot products, largest entry, unit vectors.

#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0)` is true for NaN as well: the negation is the point"
)]
#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices and fixed-size arrays indexed by constants or by loops over their own dimensions: cannot panic"
)]

use crate::scalar::{Real, sqrt};

pub(super) fn dot<T: Real, const N: usize>(a: &[T; N], b: &[T; N]) -> T {
    T::sum_of_products(a.iter().copied().zip(b.iter().copied()))
}

pub(super) fn amax<T: Real, const N: usize>(v: &[T; N]) -> T {
    v.iter().fold(T::zero(), |m, &x| m.max(x.abs()))
}

/// The unit vector along `v`, or `None` for a zero (or non-finite) one.
pub(super) fn normalize<T: Real, const N: usize>(v: &[T; N]) -> Option<[T; N]> {
    // Scale by the largest entry first: keeps the squares in range in fixed point. One
    // reciprocal instead of N divisions (64-bit ones on the M0): its rounding scales every
    // entry alike, which the division by the norm below takes out again, and each product
    // rounds as a quotient would. The fixed-point iterates it sees are within [1/4, 100]
    // (see `smallest_eigenvalue_shifted`), where the reciprocal is in range.
    let m = amax(v);
    if !(m > T::zero()) {
        return None;
    }
    let rm = m.reciprocal();
    let s = v.map(|x| x * rm);
    let n = sqrt(dot(&s, &s));
    if !(n > T::zero()) {
        return None;
    }
    // n is in [1, sqrt(N)]: its reciprocal is exact enough in every scalar.
    let r = n.reciprocal();
    Some(s.map(|x| x * r))
}
