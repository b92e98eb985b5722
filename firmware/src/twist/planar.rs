//! The joint-space solve in the arm's plane, where the normal matrix is block diagonal.
//!
//! In the plane ([`PlaneJacobian`]) joints 2 to 4 act on rows (vx, vz, wy) alone and
//! joints 1 and 5 on (vy, wx, wz) alone. With weights that a turn about z leaves alone
//! (equal on vx and vy, and on wx and wy: every weighting the controller uses), J^T W J is
//! a 3x3 block for (q2, q3, q4) and a 2x2 block for (q1, q5): 9 dot products of three terms
//! instead of 15 of six, and the blocks' own factors and substitutions. The smallest
//! eigenvalue is the smaller of the blocks': the 3x3 block's by inverse iteration on its
//! own vector, the 2x2 block's in closed form. One iteration over the whole would let
//! rounding zero the part of the vector in the block whose eigenvalue is the larger, and
//! never find that block's again when it became the smaller (nothing couples the blocks to
//! bring it back). The solution is the general form's in exact arithmetic (least squares
//! does not depend on the frame; the tests hold it to nalgebra's SVD and Cholesky in f64),
//! with the residual turned back into frame 0.

#![allow(
    clippy::indexing_slicing,
    reason = "fixed-size arrays indexed by constants or by loops over their own dimensions: cannot panic"
)]

use super::cholesky::Factor;
use super::inverse_iteration::smallest_eigenvalue_shifted;
use super::ldl::Ldl;
use super::outcome::{Outcome, Rates, Solutions};
use super::{
    Form, General, MAX_REQUESTS, Prepared, Solution, SolveError, SolverConfig, Workspace, diagonal,
    screen_inputs, shift_for, sigma_and_damping, solve_columns, wide_range,
};
use crate::jacobian::{PlaneJacobian, Twist};
use crate::robot::JOINTS;
use crate::scalar::{Real, half, to_f32};

/// The rows a block acts on, every other one: (vx, vz, wy) for (q2, q3, q4), then
/// (vy, wx, wz) for (q1, q5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rows {
    /// Rows 0, 2 and 4.
    Pitch,
    /// Rows 1, 3 and 5.
    Turn,
}
/// The joints of each block.
const PITCH_JOINTS: [usize; 3] = [1, 2, 3];
const TURN_JOINTS: [usize; 2] = [0, 4];

/// The dot product over `rows`, the only ones where a block's columns are not zero.
// Out of line: inlined wherever it is used, it took 1.4 KB more of the M0's flash.
#[inline(never)]
fn dot_rows<T: Real>(a: &[T; 6], b: &[T; 6], rows: Rows) -> T {
    // The first row from a two-way choice: its rows are then known to be in range, and
    // the indexing has no bounds check (a panic site) left.
    let r = match rows {
        Rows::Pitch => 0,
        Rows::Turn => 1,
    };
    T::sum_of_products([(a[r], b[r]), (a[r + 2], b[r + 2]), (a[r + 4], b[r + 4])])
}

/// A block of the normal matrix: `joints`' weighted columns dotted over `rows`.
fn block<T: Real, const N: usize>(
    jw: &[[T; 6]; JOINTS],
    joints: [usize; N],
    rows: Rows,
) -> [[T; N]; N] {
    let mut a = [[T::zero(); N]; N];
    for r in 0..N {
        for c in r..N {
            let d = dot_rows(&jw[joints[r]], &jw[joints[c]], rows);
            a[r][c] = d;
            a[c][r] = d;
        }
    }
    a
}

/// [`super::solve`] at the Jacobian `p`, given in the arm's plane; the request is in frame 0.
pub fn solve_in_plane<T: Real>(
    p: &PlaneJacobian<T>,
    xi: &Twist<T>,
    config: &SolverConfig<T>,
    ws: &mut Workspace<T>,
) -> Result<Solution<T>, SolveError> {
    let [s] = solve_each_in_plane(p, [xi], config, ws)?;
    Ok(s)
}

/// [`solve_each_in_plane`]'s joint rates, smallest singular value and damping, bit for
/// bit, without the residuals and qualities: for a caller that reads neither (the
/// trackers).
pub fn rates_each_in_plane<T: Real, const K: usize>(
    p: &PlaneJacobian<T>,
    requests: [&Twist<T>; K],
    config: &SolverConfig<T>,
    ws: &mut Workspace<T>,
) -> Result<Rates<T, K>, SolveError> {
    solve_each_in::<_, K, Rates<T, K>>(p, requests, config, ws, blocks_for(config))
}

/// [`super::solve_each`] at the Jacobian `p`, given in the arm's plane; requests and
/// residuals in frame 0. Fixed point solves on the blocks; floating point keeps the general
/// form in frame 0, whose one factor of the whole serves its inverse iteration and its
/// solve: on the M4F the blocks' own square roots (libm's, in software) and the turns cost
/// more than the smaller matrices save. Weights that a turn about z changes (unequal on vx
/// and vy, or on wx and wy) couple the blocks, and go to the general form too. A request or
/// Jacobian that is not finite is named as in the frame it was solved in.
pub fn solve_each_in_plane<T: Real, const K: usize>(
    p: &PlaneJacobian<T>,
    requests: [&Twist<T>; K],
    config: &SolverConfig<T>,
    ws: &mut Workspace<T>,
) -> Result<[Solution<T>; K], SolveError> {
    solve_each_in::<_, K, Solutions>(p, requests, config, ws, blocks_for(config))
}

/// Whether a solve in the plane takes the blocks: fixed point, with turn-invariant weights.
fn blocks_for<T: Real>(config: &SolverConfig<T>) -> bool {
    !wide_range::<T>() && turn_invariant(config)
}

/// Whether a turn about z leaves the task's weights alone.
pub(super) fn turn_invariant<T: Real>(config: &SolverConfig<T>) -> bool {
    config
        .weights
        .as_ref()
        .is_none_or(|w| w[0] == w[1] && w[3] == w[4])
}

/// [`solve_each_in_plane`] on the blocks (`blocks`, for turn-invariant weights: the caller
/// checks) or in frame 0 by the general form, finished as `O`.
pub(super) fn solve_each_in<T: Real, const K: usize, O: Outcome<T, K>>(
    p: &PlaneJacobian<T>,
    requests: [&Twist<T>; K],
    config: &SolverConfig<T>,
    ws: &mut Workspace<T>,
    blocks: bool,
) -> Result<O::Output, SolveError> {
    const { assert!(K >= 1 && K <= MAX_REQUESTS, "1 to MAX_REQUESTS requests") };
    if blocks {
        let xis = requests.map(|xi| p.to_plane(&xi.data.0[0]));
        solve_columns::<_, K, _, O>(&p.columns(), xis, ArmPlane(p), config, ws)
    } else {
        let xis = requests.map(|xi| xi.data.0[0]);
        solve_columns::<_, K, _, O>(&p.in_frame_0().data.0, xis, General, config, ws)
    }
}

/// Columns in the arm's plane, with turn-invariant weights: the two blocks.
#[derive(Debug, Clone, Copy)]
struct ArmPlane<'a, T: Real>(&'a PlaneJacobian<T>);

impl<T: Real> Form<T> for ArmPlane<'_, T> {
    #[inline(always)]
    fn joint_space(
        self,
        jw: &[[T; 6]; JOINTS],
        requests: &[Prepared<T>],
        cols: &[[T; 6]; JOINTS],
        config: &SolverConfig<T>,
        ws: &mut Workspace<T>,
        rates: &mut [[T; JOINTS]],
    ) -> Result<(T, T), SolveError> {
        joint_space(jw, requests, cols, config, &mut ws.arm_plane, rates)
    }

    #[inline(always)]
    fn to_frame_0(self, r: [T; 6]) -> [T; 6] {
        self.0.to_frame_0(&r)
    }
}

/// The joint-space normal equations of [`super::joint_space`] on the blocks: `jw` are the
/// weighted columns in the plane, `cols` as given, for the error that names a bad input.
/// `v` is the 3x3 block's iteration vector, for (q2, q3, q4).
#[inline(never)]
fn joint_space<T: Real>(
    jw: &[[T; 6]; JOINTS],
    requests: &[Prepared<T>],
    cols: &[[T; 6]; JOINTS],
    config: &SolverConfig<T>,
    v: &mut [T; 3],
    rates: &mut [[T; JOINTS]],
) -> Result<(T, T), SolveError> {
    let pitch = block(jw, PITCH_JOINTS, Rows::Pitch);
    let turn = block(jw, TURN_JOINTS, Rows::Turn);
    let mut rp = [[T::zero(); 3]; MAX_REQUESTS];
    let mut rt = [[T::zero(); 2]; MAX_REQUESTS];
    for ((p, bp), bt) in requests.iter().zip(rp.iter_mut()).zip(rt.iter_mut()) {
        screen_inputs(diagonal(&pitch).chain(diagonal(&turn)), &p.xw, &p.xi, cols)?;
        *bp = PITCH_JOINTS.map(|j| dot_rows(&jw[j], &p.xs, Rows::Pitch));
        *bt = TURN_JOINTS.map(|j| dot_rows(&jw[j], &p.xs, Rows::Turn));
    }
    let n = requests.len().min(MAX_REQUESTS);
    let blocks = Blocks {
        pitch: &pitch,
        turn: &turn,
    };
    let (sigma, lambda) = blocks.solve(&mut rp[..n], &mut rt[..n], config, v)?;
    for ((q, bp), bt) in rates.iter_mut().zip(&rp[..n]).zip(&rt[..n]) {
        for (&j, &x) in PITCH_JOINTS.iter().zip(bp) {
            q[j] = x;
        }
        for (&j, &x) in TURN_JOINTS.iter().zip(bt) {
            q[j] = x;
        }
    }
    Ok((sigma, lambda))
}

/// The smallest eigenvalue of the symmetric positive semi-definite [[a, b], [b, c]], in
/// closed form: det / lambda_max, where the larger root has no cancellation. The entries
/// are first scaled by the power of two that brings the largest into [1/2, 1) (exact), so
/// that det's products stay within fixed point's range for any weights; in fixed point det
/// is exact before its one rounding.
fn smallest_eigenvalue_2x2<T: Real>(m: &[[T; 2]; 2]) -> T {
    let (a, b, c) = (m[0][0], m[0][1], m[1][1]);
    let big = a.abs().max(b.abs()).max(c.abs());
    if !(big > T::zero()) {
        return T::zero();
    }
    let k = big.unit_exponent();
    let [a, b, c] = [a, b, c].map(|x| x.scale_by_power_of_two(k));
    let det = T::sum_of_products([(a, c), (-b, b)]);
    // lambda_max >= the largest entry's magnitude >= 1/2: the quotient is in range.
    let lambda_max = half::<T>() * (a + c) + (half::<T>() * (a - c)).hypotenuse(b);
    let lambda_min = det.quotient(lambda_max);
    if lambda_min > T::zero() {
        lambda_min.scale_by_power_of_two(-k)
    } else {
        T::zero()
    }
}

/// The normal matrix's two blocks.
struct Blocks<'a, T> {
    pitch: &'a [[T; 3]; 3],
    turn: &'a [[T; 2]; 2],
}

impl<T: Real> Blocks<'_, T> {
    /// [`super::conditioned_solve`] on both blocks: the smaller of their smallest
    /// eigenvalues gives sigma and the damping, and each block's requests are solved with
    /// it. Floating point factors each block itself where it can, the first request riding
    /// along the 3x3 block's iteration; otherwise the 3x3 block's shifted matrix is
    /// iterated on, and each block's damped one factored.
    fn solve(
        &self,
        rp: &mut [[T; 3]],
        rt: &mut [[T; 2]],
        config: &SolverConfig<T>,
        vp: &mut [T; 3],
    ) -> Result<(T, T), SolveError> {
        if wide_range::<T>()
            && let Some(done) = self.solve_unshifted(rp, rt, config, vp)
        {
            return done;
        }
        let (mut fp, mut ft) = (Factor::zeroed(), Factor::zeroed());
        let shift = shift_for(&config.damping);
        let sp = smallest_eigenvalue_shifted(self.pitch, shift, config.iterations, vp, &mut fp);
        let st = smallest_eigenvalue_2x2(self.turn);
        let (sigma, lambda) = sigma_and_damping(config, if sp < st { sp } else { st })?;
        let lambda2 = lambda * lambda;
        if !(fp.refactor(self.pitch, lambda2) && ft.refactor(self.turn, lambda2)) {
            return Err(SolveError::Singular {
                sigma_min: to_f32(sigma),
            });
        }
        rp.iter_mut().for_each(|r| fp.solve_mut(r));
        rt.iter_mut().for_each(|r| ft.solve_mut(r));
        Ok((sigma, lambda))
    }

    /// The floating-point path on the blocks' own factors; `None` where a block has none
    /// (or its iterate left the range), for the shifted path.
    fn solve_unshifted(
        &self,
        rp: &mut [[T; 3]],
        rt: &mut [[T; 2]],
        config: &SolverConfig<T>,
        vp: &mut [T; 3],
    ) -> Option<Result<(T, T), SolveError>> {
        let (fp, ft) = (
            Ldl::new(self.pitch, T::zero())?,
            Ldl::new(self.turn, T::zero())?,
        );
        let (sp, up) = fp.smallest_eigenvalue_and_solve(config.iterations, vp, rp.first()?)?;
        let st = smallest_eigenvalue_2x2(self.turn);
        let mut ut = *rt.first()?;
        ft.solve_mut(&mut ut);
        let (sigma, lambda) = match sigma_and_damping(config, if sp < st { sp } else { st }) {
            Ok(x) => x,
            Err(e) => return Some(Err(e)),
        };
        let lambda2 = lambda * lambda;
        if !(lambda2 > T::zero()) {
            rp[0] = up;
            rt[0] = ut;
            rp[1..].iter_mut().for_each(|r| fp.solve_mut(r));
            rt[1..].iter_mut().for_each(|r| ft.solve_mut(r));
            return Some(Ok((sigma, lambda)));
        }
        let damped = Ldl::new(self.pitch, lambda2).zip(Ldl::new(self.turn, lambda2));
        let Some((dp, dt)) = damped else {
            return Some(Err(SolveError::Singular {
                sigma_min: to_f32(sigma),
            }));
        };
        rp.iter_mut().for_each(|r| dp.solve_mut(r));
        rt.iter_mut().for_each(|r| dt.solve_mut(r));
        Some(Ok((sigma, lambda)))
    }
}

#[cfg(test)]
mod tests;
