//! Velocity kinematics: the tool twist from joint rates (xi = J qdot), and joint rates from a
//! requested twist by weighted least squares, optionally damped near singularities.
//!
//! A 6x5 Jacobian has rank 5 at best, so a 5-DOF arm cannot follow an arbitrary 6-D twist
//! (DESIGN errata 7). The solver therefore reports, with every solution, the part of the
//! request it could not do (the least-squares residual) and how well conditioned the arm
//! is (the smallest singular value), and sums that up as a [`Quality`]:
//! [`Quality::Exact`] (feasible, undamped), [`Quality::Degraded`] (damped near a
//! singularity) or [`Quality::Infeasible`] (the twist is not one this arm can make).
//!
//! Everything runs through a Cholesky factorisation (no SVD), so it works in fixed point.
//! The smallest singular value comes from inverse iteration on the shifted normal matrix,
//! warm-started from the previous call's eigenvector kept in a [`Workspace`] (the per-call
//! data of a model/data split: nothing here allocates).

#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(x > 0)` is true for NaN as well: the negation is the point"
)]
#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use core::fmt;

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use crate::jacobian::{Jacobian, Twist};
use crate::robot::{JOINTS, Joints};
use crate::scalar::{Real, from_f64, is_finite, sqrt};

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
        value: f64,
    },
    /// Undamped least squares at a singular configuration: J^T J is not invertible.
    Singular {
        /// Smallest singular value found.
        sigma_min: f64,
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

/// Per-call working data kept between calls: the last eigenvector of the smallest
/// eigenvalue, which warm-starts the next inverse iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace<T: Real> {
    joint_space: Joints<T>,
    task_space: SVector<T, 6>,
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
        let v = [0.61, 0.47, 0.37, 0.29, 0.23, 0.17];
        let n5 = libm::sqrt(v.iter().take(5).map(|x| x * x).sum::<f64>());
        let n6 = libm::sqrt(v.iter().map(|x| x * x).sum::<f64>());
        Workspace {
            joint_space: Joints::from_fn(|i, _| from_f64(v.get(i).copied().unwrap_or(0.0) / n5)),
            task_space: SVector::from_fn(|i, _| from_f64(v.get(i).copied().unwrap_or(0.0) / n6)),
        }
    }
}

fn normalize<T: Real, const N: usize>(v: &SVector<T, N>) -> Option<SVector<T, N>> {
    // Scale by the largest entry first: keeps the squares in range in fixed point.
    let m = v.amax();
    if !(m > T::zero()) {
        return None;
    }
    let s = v / m;
    let n = sqrt(s.norm_squared());
    if !(n > T::zero()) {
        return None;
    }
    Some(s / n)
}

/// Smallest eigenvalue of the symmetric positive semi-definite `a`, by inverse iteration
/// on `a + shift I` (the shift keeps the solves bounded; eigenvectors do not change).
/// Updates the warm-start vector. Returns the Rayleigh quotient v^T a v.
fn smallest_eigenvalue<T: Real, const N: usize>(
    a: &SMatrix<T, N, N>,
    shift: T,
    iterations: usize,
    v: &mut SVector<T, N>,
) -> T {
    let shifted: SMatrix<T, N, N> = a + SMatrix::<T, N, N>::identity() * shift;
    let Some(chol) = Cholesky::<T, Const<N>>::new(shifted) else {
        return T::zero();
    };
    let mut x: SVector<T, N> =
        normalize(v).unwrap_or_else(|| SVector::repeat(T::one()) / sqrt(from_f64::<T>(N as f64)));
    for _ in 0..iterations.max(1) {
        let mut y = x;
        chol.solve_mut(&mut y);
        match normalize(&y) {
            Some(n) => x = n,
            None => break,
        }
    }
    *v = x;
    let rq = (x.transpose() * a * x)[(0, 0)];
    if rq > T::zero() { rq } else { T::zero() }
}

fn damping_for<T: Real>(damping: &Damping<T>, sigma: T) -> T {
    match *damping {
        Damping::None => T::zero(),
        Damping::Adaptive { threshold, max } => {
            if sigma >= threshold || !(threshold > T::zero()) {
                T::zero()
            } else {
                let r = sigma / threshold;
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

fn refuse_singular<T: Real>(config: &SolverConfig<T>, sigma2: T) -> Result<(), SolveError> {
    let sigma = sqrt(sigma2);
    if matches!(config.damping, Damping::None) && sigma < config.singular_tolerance {
        return Err(SolveError::Singular {
            sigma_min: crate::scalar::to_f64(sigma),
        });
    }
    Ok(())
}

/// Solves J qdot ~= xi in the weighted least-squares sense (damped per `config`).
pub fn solve<T: Real>(
    j: &Jacobian<T>,
    xi: &Twist<T>,
    config: &SolverConfig<T>,
    ws: &mut Workspace<T>,
) -> Result<Solution<T>, SolveError> {
    for (index, &x) in xi.iter().enumerate() {
        if !is_finite(x) {
            return Err(SolveError::NotFinite { field: "xi", index });
        }
    }
    for (index, &x) in j.iter().enumerate() {
        if !is_finite(x) {
            return Err(SolveError::NotFinite {
                field: "jacobian",
                index,
            });
        }
    }
    let w = match config.weights {
        Some(w) => {
            for (index, &x) in w.iter().enumerate() {
                if !is_finite(x) {
                    return Err(SolveError::NotFinite {
                        field: "weights",
                        index,
                    });
                }
                if x < T::zero() {
                    return Err(SolveError::NegativeWeight {
                        index,
                        value: crate::scalar::to_f64(x),
                    });
                }
            }
            w
        }
        None => SVector::repeat(T::one()),
    };
    let active = w.iter().filter(|&&x| x > T::zero()).count();
    let sw = w.map(sqrt);
    // W^1/2 J and W^1/2 xi.
    let jw = Jacobian::from_fn(|r, c| sw[r] * j[(r, c)]);
    let xw = xi.component_mul(&sw);
    let shift = shift_for(&config.damping);

    let (qdot, sigma2, lambda) = if active >= JOINTS {
        // Joint-space normal equations: (Jw^T Jw + lambda^2 I) qdot = Jw^T xw.
        let a = jw.transpose() * jw;
        let sigma2 = smallest_eigenvalue(&a, shift, config.iterations, &mut ws.joint_space);
        let lambda = damping_for(&config.damping, sqrt(sigma2));
        let m = a + SMatrix::<T, 5, 5>::identity() * (lambda * lambda);
        let b = jw.transpose() * xw;
        refuse_singular(config, sigma2)?;
        let chol = Cholesky::new(m).ok_or(SolveError::Singular {
            sigma_min: crate::scalar::to_f64(sqrt(sigma2)),
        })?;
        (chol.solve(&b), sigma2, lambda)
    } else {
        // Under-determined task: minimum-norm form qdot = Jw^T (Jw Jw^T + lambda^2 I)^-1 xw,
        // with the unweighted rows decoupled by a diagonal entry larger than any eigenvalue.
        let mut a = jw * jw.transpose();
        let big = a.trace() + T::one();
        for i in 0..6 {
            if !(w[i] > T::zero()) {
                a[(i, i)] = big;
            }
        }
        let sigma2 = smallest_eigenvalue(&a, shift, config.iterations, &mut ws.task_space);
        let lambda = damping_for(&config.damping, sqrt(sigma2));
        let m = a + SMatrix::<T, 6, 6>::identity() * (lambda * lambda);
        refuse_singular(config, sigma2)?;
        let chol = Cholesky::new(m).ok_or(SolveError::Singular {
            sigma_min: crate::scalar::to_f64(sqrt(sigma2)),
        })?;
        let y = chol.solve(&xw);
        (jw.transpose() * y, sigma2, lambda)
    };

    let residual = xi - j * qdot;
    let rw = residual.component_mul(&sw);
    let denom = xw.amax();
    let relative_residual = if denom > T::zero() {
        // Ratio of norms computed on scaled vectors (fixed-point range).
        sqrt((rw / denom).norm_squared()) / sqrt((xw / denom).norm_squared())
    } else {
        T::zero()
    };
    let quality = if relative_residual > config.feasibility_tolerance {
        Quality::Infeasible
    } else if lambda > T::zero() {
        Quality::Degraded
    } else {
        Quality::Exact
    };
    Ok(Solution {
        qdot,
        residual,
        relative_residual,
        sigma_min: sqrt(sigma2),
        damping: lambda,
        quality,
    })
}

/// The Moore-Penrose pseudoinverse J+ = (J^T J)^-1 J^T of a full-column-rank Jacobian
/// (for callers who want the matrix itself); `None` where J^T J cannot be factored.
pub fn pseudoinverse<T: Real>(j: &Jacobian<T>) -> Option<SMatrix<T, JOINTS, 6>> {
    let chol = Cholesky::new(j.transpose() * j)?;
    Some(chol.solve(&j.transpose()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::jacobian::jacobian;
    use crate::robot::Robot;

    fn j_at(q: [f64; 5]) -> Jacobian<f64> {
        jacobian(&Robot::<f64>::lynx(), &Joints::from_row_slice(&q))
    }

    #[test]
    fn table1_round_trips_recover_the_joint_rates() {
        // The seed's Table 1 (its sixth entries are the gripper, not a joint).
        let trials = [
            ([1.0, 0.0, 0.0, 0.0, 1.0], [0.5, 1.0, 1.5, 2.5, 3.0]),
            ([1.0, 1.1, 1.2, 1.3, 1.4], [0.5, 1.0, 1.5, 2.5, 3.0]),
            ([1.0, 1.1, 1.2, 1.3, 1.4], [0.3, 1.2, 1.1, 0.0, 6.7]),
        ];
        for (q, qd) in trials {
            let j = j_at(q);
            let qd = Joints::from_row_slice(&qd);
            let xi = forward(&j, &qd);
            let mut ws = Workspace::new();
            let s = solve(&j, &xi, &SolverConfig::least_squares(), &mut ws).unwrap();
            assert!((s.qdot - qd).amax() < 1e-9, "{q:?}: {:?}", s.qdot);
            assert_eq!(s.quality, Quality::Exact);
            assert!(s.residual.amax() < 1e-12);
            // The explicit pseudoinverse agrees.
            let p = pseudoinverse(&j).unwrap();
            assert!((p * xi - qd).amax() < 1e-9);
        }
    }

    #[test]
    fn infeasible_twist_reports_the_component_a_5dof_arm_cannot_make() {
        // At q = 0 the tool cannot turn about the tool's y axis... it can (joints 2-4);
        // it cannot translate sideways while keeping its orientation: v_y alone.
        let j = j_at([0.0; 5]);
        let xi = Twist::from_row_slice(&[0.0, 0.1, 0.0, 0.0, 0.0, 0.0]);
        let s = solve(
            &j,
            &xi,
            &SolverConfig::least_squares(),
            &mut Workspace::new(),
        )
        .unwrap();
        assert_eq!(s.quality, Quality::Infeasible);
        // The residual is orthogonal to every column of J (least squares).
        assert!((j.transpose() * s.residual).amax() < 1e-12);
        assert!(s.relative_residual > 0.1);
    }

    #[test]
    fn least_squares_refuses_the_singular_elbow_and_dls_stays_bounded() {
        let q = [0.0, 0.5, -core::f64::consts::FRAC_PI_2, 0.3, 0.0];
        let j = j_at(q);
        let xi = Twist::from_row_slice(&[0.1, 0.0, 0.05, 0.0, 0.2, 0.0]);
        assert!(matches!(
            solve(
                &j,
                &xi,
                &SolverConfig::least_squares(),
                &mut Workspace::new()
            ),
            Err(SolveError::Singular { .. })
        ));
        let s = solve(&j, &xi, &SolverConfig::damped(), &mut Workspace::new()).unwrap();
        assert!(s.sigma_min < 1e-4, "{}", s.sigma_min);
        assert!((s.damping - 0.02).abs() < 1e-6);
        // |qdot| <= |J^T xi| / lambda^2 <= |xi| / (2 lambda) for DLS.
        assert!(s.qdot.norm() <= xi.norm() / (2.0 * 0.02) + 1e-9);
        assert_ne!(s.quality, Quality::Exact);
    }

    #[test]
    fn damping_is_zero_far_from_singularities_and_rises_smoothly() {
        let cfg = SolverConfig::damped();
        let xi = Twist::from_row_slice(&[0.0, 0.1, 0.05, 0.0, 0.0, 0.3]);
        let mut prev = 0.0;
        let mut ws = Workspace::new();
        // Walk the elbow towards -pi/2.
        for k in 0..=50 {
            let q3 = -1.0 - (core::f64::consts::FRAC_PI_2 - 1.0) * k as f64 / 50.0;
            let s = solve(&j_at([0.2, 0.3, q3, 0.2, 0.1]), &xi, &cfg, &mut ws).unwrap();
            if k == 0 {
                assert_eq!(s.damping, 0.0);
            }
            assert!(
                s.damping >= prev - 1e-9,
                "damping must not fall as sigma falls"
            );
            assert!(s.damping - prev < 0.02, "no jumps: {prev} -> {}", s.damping);
            prev = s.damping;
        }
        assert!(prev > 0.0199);
    }

    #[test]
    fn sigma_min_matches_the_eigenvalues_of_jtj() {
        let r = Robot::<f64>::lynx();
        let mut seed = 99u64;
        let cfg = SolverConfig {
            iterations: 60,
            ..SolverConfig::damped()
        };
        for _ in 0..300 {
            let q = Joints::from_fn(|i, _| {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                r.lower[i] + (r.upper[i] - r.lower[i]) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
            });
            let j = jacobian(&r, &q);
            let want = (j.transpose() * j)
                .symmetric_eigenvalues()
                .min()
                .max(0.0)
                .sqrt();
            let s = solve(&j, &Twist::zeros(), &cfg, &mut Workspace::new()).unwrap();
            assert!(
                (s.sigma_min - want).abs() < 1e-6 * (1.0 + want),
                "{q:?}: {} vs {want}",
                s.sigma_min
            );
        }
    }

    #[test]
    fn warm_started_two_step_estimate_tracks_sigma_min_along_a_path() {
        // The control loop's use: two inverse-iteration steps per period, warm.
        let mut ws = Workspace::new();
        let cfg = SolverConfig::damped();
        let mut worst = 0.0f64;
        for k in 0..400 {
            let t = k as f64 * 0.02;
            let q = [
                0.3 * t.sin(),
                0.4 + 0.3 * (0.7 * t).cos(),
                -0.2 - 1.2 * (0.5 * t).sin().abs(),
                0.3,
                0.1,
            ];
            let j = j_at(q);
            let want = (j.transpose() * j)
                .symmetric_eigenvalues()
                .min()
                .max(0.0)
                .sqrt();
            let s = solve(&j, &Twist::zeros(), &cfg, &mut ws).unwrap();
            if k > 5 {
                worst = worst.max((s.sigma_min - want).abs());
            }
        }
        assert!(worst < 2e-3, "worst warm estimate error {worst}");
    }

    #[test]
    fn position_only_weights_give_the_exact_minimum_norm_solution() {
        let q = [0.3, 0.2, 0.4, -0.5, 0.7];
        let j = j_at(q);
        let cfg = SolverConfig {
            weights: Some(SVector::<f64, 6>::from_row_slice(&[
                1.0, 1.0, 1.0, 0.0, 0.0, 0.0,
            ])),
            ..SolverConfig::least_squares()
        };
        let xi = Twist::from_row_slice(&[0.05, -0.02, 0.03, 9.0, 9.0, 9.0]);
        let s = solve(&j, &xi, &cfg, &mut Workspace::new()).unwrap();
        let v = j * s.qdot;
        assert!((v.fixed_rows::<3>(0) - xi.fixed_rows::<3>(0)).amax() < 1e-12);
        // Minimum norm: qdot lies in the row space of Jv.
        let jv = j.fixed_rows::<3>(0).into_owned();
        let min_norm =
            jv.transpose() * (jv * jv.transpose()).try_inverse().unwrap() * xi.fixed_rows::<3>(0);
        assert!((s.qdot - min_norm).amax() < 1e-10);
        assert_eq!(s.quality, Quality::Exact);
    }

    #[test]
    fn non_finite_input_is_a_typed_error() {
        let j = j_at([0.0; 5]);
        let mut xi = Twist::zeros();
        xi[3] = f64::NAN;
        assert_eq!(
            solve(&j, &xi, &SolverConfig::damped(), &mut Workspace::new()),
            Err(SolveError::NotFinite {
                field: "xi",
                index: 3
            })
        );
    }
}
