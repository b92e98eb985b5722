//! Velocity kinematics: the tool twist from joint rates (xi = J qdot), and joint rates from a
//! requested twist by weighted least squares, optionally damped near singularities.
//!
//! A 6x5 Jacobian has rank 5 at best, so a 5-DOF arm cannot follow an arbitrary 6-D twist
//! (ARCHITECTURE.md, erratum 7). The solver therefore reports, with every solution, the part of the
//! request it could not do (the least-squares residual) and how well conditioned the arm
//! is (the smallest singular value), and sums that up as a [`Quality`]:
//! [`Quality::Exact`] (feasible, undamped), [`Quality::Degraded`] (damped near a
//! singularity) or [`Quality::Infeasible`] (the twist is not one this arm can make).
//! A caller that reads only the joint rates and the conditioning (the trackers, every tick)
//! asks for [`Rates`] ([`rates_each_in_plane`]): the same rates, without the residuals.
//!
//! Everything runs through a Cholesky factorisation (no SVD), so it works in fixed point.
//! The smallest singular value comes from inverse iteration, warm-started from the previous
//! call's eigenvector kept in a [`Workspace`] (the per-call data of a model/data split:
//! nothing here allocates). In floating point the iteration runs on an L D L^T factor of
//! the normal matrix itself, which also solves the undamped problem, so a call away from
//! singularities factors once; fixed point, whose range cannot hold that inverse, iterates
//! on the shifted matrix with L L^T and factors again for the solve. The factors are
//! hand-written on fixed-size arrays (5x5 or 6x6), with no generic-matrix overhead.

#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0)` is true for NaN as well: the negation is the point"
)]
#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices and fixed-size arrays indexed by constants or by loops over their own dimensions: cannot panic"
)]

use core::fmt;

use nalgebra::{Cholesky, RealField, SMatrix, SVector};

use crate::jacobian::{Jacobian, Twist};
use crate::robot::{JOINTS, Joints};
use crate::scalar::{Real, from_f64, is_finite, sqrt, to_f32};

mod cholesky;
mod inverse_iteration;
mod ldl;
mod outcome;
mod planar;
#[cfg(test)]
mod tests;
mod vector;

use cholesky::Factor;
use inverse_iteration::smallest_eigenvalue_shifted;
use ldl::Ldl;
use outcome::{Outcome, Solutions, Solved};
use vector::{amax, dot};

pub use outcome::Rates;
pub use planar::{rates_each_in_plane, solve_each_in_plane, solve_in_plane};

/// xi = J qdot: the tool twist (v, omega) in frame 0 produced by joint rates `qdot`.
pub fn forward<T: Real>(j: &Jacobian<T>, qdot: &Joints<T>) -> Twist<T> {
    j * qdot
}

/// How the normal equations are damped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Damping<T: Real> {
    /// Plain least squares, J+ = (J^T J)^-1 J^T: fails with [`SolveError::Singular`] where
    /// J^T J cannot be factored.
    None,
    /// Damped least squares whose damping rises smoothly from zero as the smallest singular
    /// value sigma falls below `threshold`: lambda^2 = max^2 (1 - (sigma / threshold)^2).
    /// Zero far from singularities, `max` at one.
    Adaptive {
        /// sigma below which damping starts.
        threshold: T,
        /// Damping lambda at sigma = 0.
        max: T,
    },
}

/// Solver settings (constants of the caller; the solver keeps no state here).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverConfig<T: Real> {
    /// Task weights, one per twist component (v then omega), each >= 0. `None` weighs all
    /// six equally. Position only is `[1, 1, 1, 0, 0, 0]`: with fewer than five positive
    /// weights the task is under-determined and the minimum-norm solution is returned.
    pub weights: Option<SVector<T, 6>>,
    /// Damping policy.
    pub damping: Damping<T>,
    /// Inverse-iteration steps for the smallest singular value (2 is enough when the
    /// workspace is warm from the previous control period).
    pub iterations: usize,
    /// Relative residual |r| / |xi| above which the request counts as infeasible.
    pub feasibility_tolerance: T,
    /// Undamped least squares refuses configurations whose smallest singular value is
    /// below this ([`SolveError::Singular`]).
    pub singular_tolerance: T,
}

impl<T: Real> SolverConfig<T> {
    /// Plain least squares, equal weights.
    pub fn least_squares() -> Self {
        SolverConfig {
            weights: None,
            damping: Damping::None,
            iterations: 4,
            feasibility_tolerance: from_f64(1e-3),
            singular_tolerance: from_f64(1e-4),
        }
    }

    /// Damped least squares with the project's default thresholds: damping starts at
    /// sigma = 0.02 and reaches 0.02 at the singularity. Measured over 2000 random in-limit
    /// configurations of the Lynx, the smallest singular value (mixed units: m and rad) has
    /// median 0.056 and maximum 0.103; it falls to 0.025 at 0.37 rad from the elbow
    /// singularity (q3 = -1.2) and to 0.011 at 0.17 rad, so damping acts within ~0.35 rad
    /// of it.
    pub fn damped() -> Self {
        SolverConfig {
            weights: None,
            damping: Damping::Adaptive {
                threshold: from_f64(0.02),
                max: from_f64(0.02),
            },
            iterations: 2,
            feasibility_tolerance: from_f64(1e-3),
            singular_tolerance: from_f64(1e-4),
        }
    }
}

/// How the solution relates to the request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
// A word, not a byte: a `Solution` is then words without padding, which the M0 copies a
// word at a time; with a byte, its copies started at the padding and went byte by byte.
#[repr(u32)]
pub enum Quality {
    /// The twist is feasible and was solved without damping.
    Exact,
    /// Damping was applied near a singularity: the joint rates are bounded but the twist is
    /// followed only approximately.
    Degraded,
    /// The request is not a twist this arm can make; `residual` is the part left undone.
    Infeasible,
}

/// Joint rates for a requested twist, with what a caller needs to judge them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution<T: Real> {
    /// Joint rates (rad/s).
    pub qdot: Joints<T>,
    /// xi - J qdot: the part of the request not achieved (unweighted).
    pub residual: Twist<T>,
    /// |W^1/2 residual| / |W^1/2 xi| (0 for a zero request).
    pub relative_residual: T,
    /// Smallest singular value of the (weighted) task Jacobian.
    pub sigma_min: T,
    /// The damping lambda that was applied (0 when none).
    pub damping: T,
    /// Summary.
    pub quality: Quality,
}

/// Why no joint rates could be computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolveError {
    /// An input is NaN or infinite.
    NotFinite {
        /// Which input.
        field: &'static str,
        /// Its index.
        index: usize,
    },
    /// A task weight is negative.
    NegativeWeight {
        /// The index (0..6).
        index: usize,
        /// Its value.
        value: f32,
    },
    /// Undamped least squares at a singular configuration: J^T J is not invertible.
    Singular {
        /// Smallest singular value found.
        sigma_min: f32,
    },
}

impl fmt::Display for SolveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SolveError::NotFinite { field, index } => {
                write!(f, "{field}[{index}] is not a finite number")
            }
            SolveError::NegativeWeight { index, value } => {
                write!(f, "weights[{index}] = {value} must be >= 0")
            }
            SolveError::Singular { sigma_min } => write!(
                f,
                "J^T J is singular (smallest singular value {sigma_min:.3e}): use damped least squares"
            ),
        }
    }
}

impl core::error::Error for SolveError {}

/// Per-call working data kept between calls: the last eigenvector of the smallest
/// eigenvalue, which warm-starts the next inverse iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace<T: Real> {
    // The start vectors (unit), then the last iterates (unit in floating point; in the
    // shifted iteration scaled so that their largest entry is in [1/2, 1)): the next
    // iteration starts from them as they are.
    joint_space: [T; JOINTS],
    task_space: [T; 6],
    /// The arm plane's 3x3 block's, for (q2, q3, q4) ([`planar`]).
    arm_plane: [T; 3],
}

impl<T: Real> Default for Workspace<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> Workspace<T> {
    /// A cold workspace.
    pub fn new() -> Self {
        // A start vector with unequal components: an all-equal one is exactly orthogonal to
        // the null vector at some symmetric configurations (the elbow singularity at q = 0).
        // (0.61, 0.47, 0.37, 0.29, 0.23, 0.17), normalised over its first five components and
        // over all six (in f64, here as constants: no run-time double in an f32 build).
        const JOINT: [f64; JOINTS] = [
            0.6551569214804618,
            0.5047930378619951,
            0.39739026384880466,
            0.3114680446382523,
            0.24702638023033804,
        ];
        const TASK: [f64; 6] = [
            0.644502054277794,
            0.49658355001731663,
            0.3909274755455472,
            0.30640261596813156,
            0.24300897128506987,
            0.17961532660200819,
        ];
        // (0.75, -0.63, -0.17), normalised: over the 3000 in-limit configurations of the
        // fixed-point test, within 37 degrees of the block's smallest eigenvector (cosine
        // 0.798 at worst; the first five of JOINT come within 0.033 of orthogonal to it).
        const ARM_PLANE: [f64; 3] = [0.7544263795743845, -0.633718158842483, -0.17100331270352717];
        Workspace {
            joint_space: JOINT.map(from_f64),
            task_space: TASK.map(from_f64),
            arm_plane: ARM_PLANE.map(from_f64),
        }
    }
}

/// Whether the scalar has floating-point range. The unshifted inverse iteration grows its
/// iterate by up to 1/sigma^2 per solve, and an L D L^T factor holds ratios up to
/// 1/sqrt(pivot): floats hold both for any matrix a factor exists for, fixed point (largest
/// value 1024 in [`crate::scalar::Fixed`]) not near a singularity, so it keeps to the shifted matrix and
/// L L^T. Constant per type: the branch folds away.
fn wide_range<T: Real>() -> bool {
    <T as RealField>::max_value().is_some_and(|m| to_f32(m) > 1e30)
}

fn damping_for<T: Real>(damping: &Damping<T>, sigma: T) -> T {
    match *damping {
        Damping::None => T::zero(),
        Damping::Adaptive { threshold, max } => {
            if sigma >= threshold || !(threshold > T::zero()) {
                T::zero()
            } else {
                let r = sigma.quotient(threshold);
                max * sqrt(T::one() - r * r)
            }
        }
    }
}

fn shift_for<T: Real>(damping: &Damping<T>) -> T {
    // Large enough that (a + shift I)^-1 stays far inside fixed-point range, small enough
    // that inverse iteration separates the smallest eigenvalue well.
    let floor: T = from_f64(1e-4);
    match *damping {
        Damping::Adaptive { threshold, .. } if threshold * threshold > floor => {
            threshold * threshold / from_f64(4.0)
        }
        _ => floor,
    }
}

/// sigma and lambda from the smallest eigenvalue; refuses a singular undamped solve.
fn sigma_and_damping<T: Real>(config: &SolverConfig<T>, sigma2: T) -> Result<(T, T), SolveError> {
    let sigma = sqrt(sigma2);
    if matches!(config.damping, Damping::None) && sigma < config.singular_tolerance {
        return Err(SolveError::Singular {
            sigma_min: to_f32(sigma),
        });
    }
    Ok((sigma, damping_for(&config.damping, sigma)))
}

/// The smallest singular value of the task (the square root of the normal matrix `a`'s
/// smallest eigenvalue) and the damping it calls for; each of `rhs` becomes
/// (a + lambda^2 I)^-1 rhs (one or more requests on the same task: one factorisation).
///
/// In floating point, away from singularities (the control loop's usual case), one
/// factorisation serves both: the inverse iteration runs on the factor of `a` itself, and
/// the first undamped solve rides along with it. The shifted matrix is factored where that
/// factor does not exist, and in fixed point (see [`wide_range`]); a second factorisation
/// follows only when the damping is not zero.
// Out of line: inlined for both sizes, its locals would add up in the caller's frame.
#[inline(never)]
fn conditioned_solve<T: Real, const N: usize>(
    a: &[[T; N]; N],
    rhs: &mut [[T; N]],
    config: &SolverConfig<T>,
    v: &mut [T; N],
) -> Result<(T, T), SolveError> {
    let Some((first, more)) = rhs.split_first_mut() else {
        return Ok((T::zero(), T::zero()));
    };
    if wide_range::<T>()
        && let Some(f) = Ldl::new(a, T::zero())
        && let Some((sigma2, u)) = f.smallest_eigenvalue_and_solve(config.iterations, v, first)
    {
        let (sigma, lambda) = sigma_and_damping(config, sigma2)?;
        let lambda2 = lambda * lambda;
        if !(lambda2 > T::zero()) {
            *first = u;
            for r in more {
                f.solve_mut(r);
            }
            return Ok((sigma, lambda));
        }
        let damped = Ldl::new(a, lambda2).ok_or(SolveError::Singular {
            sigma_min: to_f32(sigma),
        })?;
        damped.solve_mut(first);
        for r in more {
            damped.solve_mut(r);
        }
        return Ok((sigma, lambda));
    }
    // One factor's room for both: the inverse iteration's, then the damped solve's.
    let mut f = Factor::zeroed();
    let shift = shift_for(&config.damping);
    let sigma2 = smallest_eigenvalue_shifted(a, shift, config.iterations, v, &mut f);
    let (sigma, lambda) = sigma_and_damping(config, sigma2)?;
    if !f.refactor(a, lambda * lambda) {
        return Err(SolveError::Singular {
            sigma_min: to_f32(sigma),
        });
    }
    f.solve_mut(first);
    for r in more {
        f.solve_mut(r);
    }
    Ok((sigma, lambda))
}

/// Every input finite, or the first one that is not: xi, then the Jacobian in the order
/// `Jacobian::iter` numbers its entries.
fn first_not_finite<T: Real>(xi: &[T; 6], cols: &[[T; 6]; JOINTS]) -> Result<(), SolveError> {
    if let Some(index) = xi.iter().position(|&x| !is_finite(x)) {
        return Err(SolveError::NotFinite { field: "xi", index });
    }
    match cols.iter().flatten().position(|&x| !is_finite(x)) {
        Some(index) => Err(SolveError::NotFinite {
            field: "jacobian",
            index,
        }),
        None => Ok(()),
    }
}

/// The up-front check of the inputs, done on values the solver forms anyway: each diagonal
/// entry of the normal matrix is a sum of squares of one column (or row) of W^1/2 J, so
/// it is NaN or infinite when any of them is (squares never cancel), and W^1/2 xi is NaN
/// or infinite where xi is (0 times infinity is NaN). x * 0 is zero for every finite x and
/// NaN otherwise: one branch-free sum screens them all. Fixed point is always finite, and
/// skips it.
fn screen_inputs<T: Real>(
    diagonal: impl IntoIterator<Item = T>,
    xw: &[T; 6],
    xi: &[T; 6],
    cols: &[[T; 6]; JOINTS],
) -> Result<(), SolveError> {
    if !wide_range::<T>() {
        return Ok(());
    }
    let zero = T::zero();
    let screen = diagonal
        .into_iter()
        .chain(xw.iter().copied())
        .fold(zero, |acc, v| acc + v * zero);
    if screen == zero {
        return Ok(());
    }
    // Something is not finite (or a finite input overflowed, which is no input error).
    first_not_finite(xi, cols)
}

/// The diagonal entries of `a`.
fn diagonal<T: Real, const N: usize>(a: &[[T; N]; N]) -> impl Iterator<Item = T> + '_ {
    a.iter().enumerate().map(|(i, row)| row[i])
}

/// Solves J qdot ~= xi in the weighted least-squares sense (damped per `config`).
pub fn solve<T: Real>(
    j: &Jacobian<T>,
    xi: &Twist<T>,
    config: &SolverConfig<T>,
    ws: &mut Workspace<T>,
) -> Result<Solution<T>, SolveError> {
    let [s] = solve_each(j, [xi], config, ws)?;
    Ok(s)
}

/// The most requests [`solve_each`] takes at once.
pub const MAX_REQUESTS: usize = 2;

/// [`solve`] for each of `requests` on the same Jacobian: one normal matrix, one
/// factorisation and one inverse iteration for all (the smallest singular value and the
/// damping are the task's), then a pair of substitutions per request. Each solution is
/// the one [`solve`] gives for its request with the same damping. At most
/// [`MAX_REQUESTS`] (checked when compiling).
pub fn solve_each<T: Real, const K: usize>(
    j: &Jacobian<T>,
    requests: [&Twist<T>; K],
    config: &SolverConfig<T>,
    ws: &mut Workspace<T>,
) -> Result<[Solution<T>; K], SolveError> {
    const { assert!(K >= 1 && K <= MAX_REQUESTS, "1 to MAX_REQUESTS requests") };
    // Column-major storage: `j.data.0[c]` is column c of J.
    let xis = requests.map(|xi| xi.data.0[0]);
    solve_columns::<_, K, _, Solutions>(&j.data.0, xis, General, config, ws)
}

/// What the joint-space form may assume of the columns it is given, and the frame their
/// residuals go back to: a type, so that each form compiles to its own code.
trait Form<T: Real>: Copy {
    /// [`joint_space`] for these columns.
    fn joint_space(
        self,
        jw: &[[T; 6]; JOINTS],
        requests: &[Prepared<T>],
        cols: &[[T; 6]; JOINTS],
        config: &SolverConfig<T>,
        ws: &mut Workspace<T>,
        rates: &mut [[T; JOINTS]],
    ) -> Result<(T, T), SolveError>;

    /// A residual in the columns' frame, in frame 0.
    fn to_frame_0(self, r: [T; 6]) -> [T; 6];
}

/// Columns in frame 0, assumed nothing of: the full normal matrix.
#[derive(Debug, Clone, Copy)]
struct General;

impl<T: Real> Form<T> for General {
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
        joint_space(jw, requests, cols, config, &mut ws.joint_space, rates)
    }

    #[inline(always)]
    fn to_frame_0(self, r: [T; 6]) -> [T; 6] {
        r
    }
}

/// The solve of `xis` on the columns `cols` of J, both in one frame, finished as `O`.
fn solve_columns<T: Real, const K: usize, F: Form<T>, O: Outcome<T, K>>(
    cols: &[[T; 6]; JOINTS],
    xis: [[T; 6]; K],
    form: F,
    config: &SolverConfig<T>,
    ws: &mut Workspace<T>,
) -> Result<O::Output, SolveError> {
    let sw = square_root_weights(config, &xis, cols)?;
    let active = config
        .weights
        .as_ref()
        .map_or(6, |w| w.iter().filter(|&&x| x > T::zero()).count());
    let weighted: [[T; 6]; JOINTS];
    let jw = match &sw {
        Some(sw) => {
            weighted = cols.map(|c| core::array::from_fn(|r| sw[r] * c[r]));
            &weighted
        }
        None => cols,
    };
    // Filled in place: built by value, each request's 76 bytes went through four
    // temporaries on the M0, a `memcpy` call each.
    let mut prepared = [Prepared::empty(); K];
    for (p, &xi) in prepared.iter_mut().zip(&xis) {
        p.prepare(xi, sw.as_ref());
    }
    let mut rates = [[T::zero(); JOINTS]; K];
    let (sigma, lambda) = if active >= JOINTS {
        form.joint_space(jw, &prepared, cols, config, ws, &mut rates)?
    } else {
        task_space(
            jw,
            sw.as_ref(),
            &prepared,
            cols,
            config,
            &mut ws.task_space,
            &mut rates,
        )?
    };
    Ok(O::finish(&Solved {
        prepared: &prepared,
        rates: &rates,
        cols,
        form,
        sw: sw.as_ref(),
        conditioning: (sigma, lambda),
        config,
    }))
}

/// The square roots of the task weights (`None` without weights: no square roots of ones),
/// or why they cannot be used. A bad xi or Jacobian is reported first.
fn square_root_weights<T: Real>(
    config: &SolverConfig<T>,
    xis: &[[T; 6]],
    cols: &[[T; 6]; JOINTS],
) -> Result<Option<[T; 6]>, SolveError> {
    let Some(w) = &config.weights else {
        return Ok(None);
    };
    for (index, &wi) in w.iter().enumerate() {
        if !is_finite(wi) || wi < T::zero() {
            for x in xis {
                first_not_finite(x, cols)?;
            }
        }
        if !is_finite(wi) {
            return Err(SolveError::NotFinite {
                field: "weights",
                index,
            });
        }
        if wi < T::zero() {
            return Err(SolveError::NegativeWeight {
                index,
                value: to_f32(wi),
            });
        }
    }
    let [w] = w.data.0;
    Ok(Some(w.map(sqrt)))
}

/// One request as the two forms take it.
#[derive(Clone, Copy)]
struct Prepared<T: Real> {
    /// xi as given.
    xi: [T; 6],
    /// W^1/2 xi (xi without weights).
    xw: [T; 6],
    /// `xw` scaled by 2^exponent: in fixed point into [1/2, 1) (exact: a shift). The solve
    /// is linear, so nothing changes but the range: the substitutions grow a vector by up
    /// to 1 / sigma_min (1 / lambda near a singularity), and a request of tens of rad/s
    /// would leave +-1024 on the way to joint rates that are themselves in range; a small
    /// request keeps all its digits.
    xs: [T; 6],
    exponent: i32,
}

impl<T: Real> Prepared<T> {
    /// A zero request, to be [`prepare`](Self::prepare)d.
    fn empty() -> Self {
        Prepared {
            xi: [T::zero(); 6],
            xw: [T::zero(); 6],
            xs: [T::zero(); 6],
            exponent: 0,
        }
    }

    /// Prepares `xi` with the square roots of the weights `sw`, in place.
    fn prepare(&mut self, xi: [T; 6], sw: Option<&[T; 6]>) {
        self.xi = xi;
        self.xw = match sw {
            Some(sw) => core::array::from_fn(|r| sw[r] * xi[r]),
            None => xi,
        };
        self.exponent = if wide_range::<T>() {
            0
        } else {
            amax(&self.xw).unit_exponent()
        };
        self.xs = if self.exponent == 0 {
            self.xw
        } else {
            self.xw.map(|v| v.scale_by_power_of_two(self.exponent))
        };
    }

    /// The joint rates from the scaled ones the form solved for.
    #[inline(always)]
    fn unscaled(&self, scaled: [T; JOINTS]) -> [T; JOINTS] {
        if self.exponent == 0 {
            scaled
        } else {
            scaled.map(|v| v.scale_by_power_of_two(-self.exponent))
        }
    }

    /// The solution from the scaled rates the form solved for.
    #[inline(always)]
    fn solution<F: Form<T>>(
        &self,
        scaled: [T; JOINTS],
        cols: &[[T; 6]; JOINTS],
        form: F,
        sw: Option<&[T; 6]>,
        (sigma, lambda): (T, T),
        config: &SolverConfig<T>,
    ) -> Solution<T> {
        let qdot = self.unscaled(scaled);
        // xi - J qdot, unweighted (then weighted for the relative residual), column by
        // column: each step is one independent update of all six rows.
        let residual: [T; 6] = cols.iter().zip(&qdot).fold(self.xi, |acc, (c, &q)| {
            core::array::from_fn(|r| acc[r] - c[r].times(q))
        });
        let rw = match sw {
            Some(sw) => core::array::from_fn(|r| sw[r] * residual[r]),
            None => residual,
        };
        let relative_residual = self.relative(&rw);
        let quality = if relative_residual > config.feasibility_tolerance {
            Quality::Infeasible
        } else if lambda > T::zero() {
            Quality::Degraded
        } else {
            Quality::Exact
        };
        Solution {
            qdot: Joints::from(qdot),
            residual: Twist::from(form.to_frame_0(residual)),
            relative_residual,
            sigma_min: sigma,
            damping: lambda,
            quality,
        }
    }

    /// |rw| / |xw| (0 for a zero request).
    fn relative(&self, rw: &[T; 6]) -> T {
        let xw = &self.xw;
        let denom = amax(xw);
        if !(denom > T::zero()) {
            return T::zero();
        }
        // Squared only in floating point: in fixed point |xi|^2 may leave the range.
        let xx = if wide_range::<T>() {
            dot(xw, xw)
        } else {
            T::zero()
        };
        if wide_range::<T>() && xx > from_f64(1e-30) && xx < from_f64(1e30) {
            // Floating point needs no scaling while the squares stay well inside its range.
            return (dot(rw, rw) / xx).sqrt();
        }
        // Ratio of norms computed on vectors scaled by the power of two that brought the
        // request into [1/2, 1) (a shift, no divisions); |rw| <= |xw| for a (damped)
        // least-squares residual, so the squares stay in range.
        let k = if self.exponent == 0 {
            denom.unit_exponent()
        } else {
            self.exponent
        };
        let rs = rw.map(|v| v.scale_by_power_of_two(k));
        let xs = xw.map(|v| v.scale_by_power_of_two(k));
        sqrt(dot(&rs, &rs).quotient(dot(&xs, &xs)))
    }
}

/// Joint-space normal equations: (Jw^T Jw + lambda^2 I) qdot = Jw^T xs, for a task that
/// weighs every row; the scaled rates of each request go to `rates` (one per request).
/// `cols` is J as given, for the error that names a bad input.
/// Each form is out of line: inlined, both forms' matrices shared the solver's frame.
#[inline(never)]
fn joint_space<T: Real>(
    jw: &[[T; 6]; JOINTS],
    requests: &[Prepared<T>],
    cols: &[[T; 6]; JOINTS],
    config: &SolverConfig<T>,
    v: &mut [T; JOINTS],
    rates: &mut [[T; JOINTS]],
) -> Result<(T, T), SolveError> {
    // J^T J is symmetric: 15 dot products, mirrored.
    let mut a = [[T::zero(); JOINTS]; JOINTS];
    for r in 0..JOINTS {
        for c in r..JOINTS {
            let d = dot(&jw[r], &jw[c]);
            a[r][c] = d;
            a[c][r] = d;
        }
    }
    for (p, b) in requests.iter().zip(rates.iter_mut()) {
        screen_inputs(diagonal(&a), &p.xw, &p.xi, cols)?;
        *b = jw.map(|c| dot(&c, &p.xs));
    }
    conditioned_solve(&a, rates, config, v)
}

/// Under-determined task (some rows weighted zero): minimum-norm form
/// qdot = Jw^T (Jw Jw^T + lambda^2 I)^-1 xs, with the unweighted rows decoupled by a
/// diagonal entry larger than any eigenvalue. `sw` are the rows' square-root weights.
#[inline(never)]
fn task_space<T: Real>(
    jw: &[[T; 6]; JOINTS],
    sw: Option<&[T; 6]>,
    requests: &[Prepared<T>],
    cols: &[[T; 6]; JOINTS],
    config: &SolverConfig<T>,
    v: &mut [T; 6],
    rates: &mut [[T; JOINTS]],
) -> Result<(T, T), SolveError> {
    let rows: [[T; JOINTS]; 6] = core::array::from_fn(|r| jw.map(|c| c[r]));
    let mut a = [[T::zero(); 6]; 6];
    for r in 0..6 {
        for c in r..6 {
            let d = dot(&rows[r], &rows[c]);
            a[r][c] = d;
            a[c][r] = d;
        }
    }
    let mut ys = [[T::zero(); 6]; MAX_REQUESTS];
    for (p, y) in requests.iter().zip(ys.iter_mut()) {
        screen_inputs(diagonal(&a), &p.xw, &p.xi, cols)?;
        *y = p.xs;
    }
    let big = (0..6).fold(T::one(), |t, i| t + a[i][i]);
    if let Some(sw) = sw {
        for i in 0..6 {
            if !(sw[i] > T::zero()) {
                a[i][i] = big;
            }
        }
    }
    let n = requests.len().min(MAX_REQUESTS);
    let (sigma, lambda) = conditioned_solve(&a, &mut ys[..n], config, v)?;
    for (q, y) in rates.iter_mut().zip(&ys[..n]) {
        *q = jw.map(|c| dot(&c, y));
    }
    Ok((sigma, lambda))
}

/// The Moore-Penrose pseudoinverse J+ = (J^T J)^-1 J^T of a full-column-rank Jacobian
/// (for callers who want the matrix itself); `None` where J^T J cannot be factored.
pub fn pseudoinverse<T: Real>(j: &Jacobian<T>) -> Option<SMatrix<T, JOINTS, 6>> {
    let chol = Cholesky::new(j.transpose() * j)?;
    Some(chol.solve(&j.transpose()))
}
