//! What a solve hands back for its requests: a [`Solution`] for each, or their joint rates
//! alone ([`Rates`]).
//!
//! A solution's residual, relative residual and quality cost a product of J with the rates,
//! two norms and a turn back into frame 0: on the M0 about as much as a request's
//! substitutions. The trackers read the rates and the conditioning alone, so they ask for
//! those; the rates are the same bits either way.

use super::{Form, Prepared, Solution, SolverConfig};
use crate::robot::{JOINTS, Joints};
use crate::scalar::Real;

/// A finished solve, borrowed where the solver keeps it: what any [`Outcome`] is made
/// from.
pub(super) struct Solved<'a, T: Real, F> {
    /// The requests as the forms took them.
    pub(super) prepared: &'a [Prepared<T>],
    /// Each request's joint rates, still scaled by its exponent.
    pub(super) rates: &'a [[T; JOINTS]],
    /// J's columns in the form's frame.
    pub(super) cols: &'a [[T; 6]; JOINTS],
    /// The frame the residuals go back from.
    pub(super) form: F,
    /// The square roots of the task weights, if any.
    pub(super) sw: Option<&'a [T; 6]>,
    /// The smallest singular value and the damping applied.
    pub(super) conditioning: (T, T),
    /// The solver's configuration (its feasibility tolerance).
    pub(super) config: &'a SolverConfig<T>,
}

impl<T: Real, F: Form<T>> Solved<'_, T, F> {
    /// Request `k`'s joint rates.
    #[inline(always)]
    fn rates(&self, k: usize) -> Joints<T> {
        Joints::from(self.prepared[k].unscaled(self.rates[k]))
    }

    /// Request `k`'s solution: its rates, residual and quality.
    #[inline(always)]
    fn solution(&self, k: usize) -> Solution<T> {
        self.prepared[k].solution(
            self.rates[k],
            self.cols,
            self.form,
            self.sw,
            self.conditioning,
            self.config,
        )
    }
}

/// What a solve of `K` requests returns.
pub(super) trait Outcome<T: Real, const K: usize> {
    /// The returned value.
    type Output;

    /// Makes it from the finished solve.
    fn finish<F: Form<T>>(solved: &Solved<'_, T, F>) -> Self::Output;
}

/// A [`Solution`] for every request.
pub(super) struct Solutions;

impl<T: Real, const K: usize> Outcome<T, K> for Solutions {
    type Output = [Solution<T>; K];

    #[inline(always)]
    fn finish<F: Form<T>>(solved: &Solved<'_, T, F>) -> Self::Output {
        core::array::from_fn(|k| solved.solution(k))
    }
}

/// Joint rates for each of `K` requests solved on one Jacobian, with the conditioning they
/// were solved at: each [`Solution`] but its residual and quality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates<T: Real, const K: usize> {
    /// Each request's joint rates (rad/s), in the order of the requests.
    pub qdot: [Joints<T>; K],
    /// Smallest singular value of the (weighted) task Jacobian.
    pub sigma_min: T,
    /// The damping lambda that was applied (0 when none).
    pub damping: T,
}

impl<T: Real, const K: usize> Outcome<T, K> for Rates<T, K> {
    type Output = Self;

    #[inline(always)]
    fn finish<F: Form<T>>(solved: &Solved<'_, T, F>) -> Self {
        let (sigma_min, damping) = solved.conditioning;
        Rates {
            qdot: core::array::from_fn(|k| solved.rates(k)),
            sigma_min,
            damping,
        }
    }
}
