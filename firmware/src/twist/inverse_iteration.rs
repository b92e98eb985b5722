//! The smallest eigenvalue of J^T J by shifted inverse iteration, warm-started.

#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0)` is true for NaN as well: the negation is the point"
)]
#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices and fixed-size arrays indexed by constants or by loops over their own dimensions: cannot panic"
)]

use super::cholesky::Factor;
use super::vector::{dot, scale_to_unit_max};
use crate::scalar::Real;

/// Smallest eigenvalue of the symmetric positive semi-definite `a`, by inverse iteration
/// on `a + shift I` (the shift keeps the solves bounded; eigenvectors do not change).
/// Updates the warm-start vector (scaled, its largest entry in [1/2, 1)). Returns the
/// Rayleigh quotient v^T a v / v^T v. `f` is room for the factor of `a + shift I`, left
/// there.
pub(super) fn smallest_eigenvalue_shifted<T: Real, const N: usize>(
    a: &[[T; N]; N],
    shift: T,
    iterations: usize,
    v: &mut [T; N],
    f: &mut Factor<T, N>,
) -> T {
    if !f.refactor(a, shift) {
        return T::zero();
    }
    let mut x = *v;
    // Each substitution multiplies a vector's length by at most 1 / sqrt(shift) (100 for
    // the default shift): scaling the largest entry into [1/2, 1) between the two keeps
    // every iterate within 100 sqrt(N) (245), inside the fixed-point range (+-1024), where
    // the whole solve would reach 1 / shift. Only the direction matters, so the extra
    // scaling changes nothing else.
    'iterate: for _ in 0..iterations.max(1) {
        let mut y = x;
        for half_step in [Factor::forward_mut, Factor::back_mut] {
            half_step(f, &mut y);
            match scale_to_unit_max(&y) {
                Some(n) => y = n,
                None => break 'iterate,
            }
        }
        x = y;
    }
    *v = x;
    // The Rayleigh quotient x^T a x / x^T x; x^T x is in [1/4, N].
    let ax: [T; N] = core::array::from_fn(|i| dot(&a[i], &x));
    let xx = dot(&x, &x);
    if !(xx > T::zero()) {
        return T::zero();
    }
    let rq = dot(&x, &ax).quotient(xx);
    if rq > T::zero() { rq } else { T::zero() }
}
