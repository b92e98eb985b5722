//! Cholesky factor L L^T of a small symmetric matrix on plain arrays, and its substitutions.

#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0)` is true for NaN as well: the negation is the point"
)]
#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices and fixed-size arrays indexed by constants or by loops over their own dimensions: cannot panic"
)]

use crate::scalar::Real;

/// A Cholesky factor L L^T = a + shift I of a symmetric N x N matrix, on plain arrays: the
/// fixed-point path (and the floating-point fallback), where square-root pivots keep every
/// entry of L within sqrt(a_ii).
pub(super) struct Factor<T, const N: usize> {
    /// Row-major lower triangle: `l[i][k]` for k <= i; above the diagonal zero.
    l: [[T; N]; N],
    /// 1 / l[i][i]: the substitutions then multiply instead of dividing.
    inv_diag: [T; N],
}

#[allow(
    clippy::needless_range_loop,
    reason = "triangular loops: the index bounds are the algorithm"
)]
impl<T: Real, const N: usize> Factor<T, N> {
    /// A factor of nothing yet: room for [`Factor::refactor`], which its owner reuses.
    pub(super) fn zeroed() -> Self {
        Factor {
            l: [[T::zero(); N]; N],
            inv_diag: [T::zero(); N],
        }
    }

    /// Factors `a + shift I` in place; false where a pivot is not positive (as nalgebra's
    /// `Cholesky::new` returns `None`), the factor then unusable. In place because the
    /// factor is 168 bytes in fixed point: returned by value it was built and copied on a
    /// stack whose peak is the Load's preflight and the tick's solve.
    pub(super) fn refactor(&mut self, a: &[[T; N]; N], shift: T) -> bool {
        // Only the lower triangle is written, all of it: the upper stays zero from `zeroed`.
        let Factor { l, inv_diag } = self;
        for j in 0..N {
            let d = (a[j][j] + shift).minus_products(l[j][..j].iter().map(|&x| (x, x)));
            if !(d > T::zero()) {
                return false;
            }
            let (ljj, r) = d.root_and_reciprocal();
            // A pivot is at least the smallest eigenvalue of a + shift I: the shift (1e-4,
            // see `shift_for`) in the inverse iteration, and with adaptive damping
            // sigma^2 + lambda^2 >= min(threshold, max)^2 (4e-4 by default) in the solve,
            // so 1 / l_jj stays within 100, inside the fixed-point range. Undamped least
            // squares near its singular tolerance saturates here (fixed point's reciprocal
            // does not trap), as its joint rates would anyway.
            l[j][j] = ljj;
            inv_diag[j] = r;
            for i in j + 1..N {
                let (li, lj) = (&l[i][..j], &l[j][..j]);
                let x = a[i][j].minus_products(li.iter().copied().zip(lj.iter().copied()));
                l[i][j] = x.times(r);
            }
        }
        true
    }

    /// x <- (L L^T)^-1 x: forward, then back substitution.
    pub(super) fn solve_mut(&self, x: &mut [T; N]) {
        self.forward_mut(x);
        self.back_mut(x);
    }

    /// x <- L^-1 x.
    pub(super) fn forward_mut(&self, x: &mut [T; N]) {
        for i in 0..N {
            let s = x[i].minus_products((0..i).map(|k| (self.l[i][k], x[k])));
            x[i] = s.times(self.inv_diag[i]);
        }
    }

    /// x <- L^-T x.
    pub(super) fn back_mut(&self, x: &mut [T; N]) {
        for i in (0..N).rev() {
            let s = x[i].minus_products((i + 1..N).map(|k| (self.l[k][i], x[k])));
            x[i] = s.times(self.inv_diag[i]);
        }
    }
}
