//! Tests of the solve on the arm plane's blocks, against the general form.

use super::*;
use crate::fk::Trig;
use crate::robot::{Joints, Robot};
use crate::scalar::{Fixed, from_f64, to_f64};
use crate::test_rng::uniform;
use crate::twist::{Damping, solve_each};
use nalgebra::{SMatrix, SVector};

fn random_q(r: &Robot<f64>, seed: &mut u64) -> Joints<f64> {
    Joints::from_fn(|i, _| r.lower[i] + (r.upper[i] - r.lower[i]) * uniform(seed))
}

fn plane_at<T: Real>(q: &Joints<f64>) -> PlaneJacobian<T> {
    let q = q.map(from_f64::<T>);
    PlaneJacobian::from_trig(&Robot::<T>::lynx(), &Trig::new(&q))
}

/// The smallest singular value of W^1/2 J, from nalgebra's SVD: a reference apart from the
/// solver's factors and iterations.
fn sigma_min_svd(j: &SMatrix<f64, 6, JOINTS>, w: &[f64; 6]) -> f64 {
    let jw = SMatrix::<f64, 6, JOINTS>::from_fn(|r, c| w[r].sqrt() * j[(r, c)]);
    jw.singular_values().min()
}

#[test]
fn the_plane_columns_turned_by_q1_are_the_frame_0_jacobian() {
    let r = Robot::<f64>::lynx();
    let mut seed = 5u64;
    for _ in 0..500 {
        let p = plane_at::<f64>(&random_q(&r, &mut seed));
        let j = p.in_frame_0();
        for (c, col) in p.columns().iter().enumerate() {
            let turned = p.to_frame_0(col);
            for (row, &x) in turned.iter().enumerate() {
                assert!((x - j[(row, c)]).abs() < 1e-15, "column {c} row {row}");
            }
            let back = p.to_plane(&turned);
            for (a, b) in back.iter().zip(col) {
                assert!((a - b).abs() < 1e-15, "column {c}");
            }
        }
    }
}

/// sigma, lambda and the joint rates of weighted damped least squares from nalgebra's SVD
/// and Cholesky, and the damping law written out again: a reference apart from the
/// solver's factors and iterations.
fn reference(
    j: &SMatrix<f64, 6, JOINTS>,
    xi: &Twist<f64>,
    config: &SolverConfig<f64>,
) -> (Joints<f64>, f64, f64) {
    let w: [f64; 6] = config.weights.map_or([1.0; 6], |w| w.data.0[0]);
    let sigma = sigma_min_svd(j, &w);
    let lambda = match config.damping {
        Damping::Adaptive { threshold, max } if sigma < threshold => {
            max * (1.0 - (sigma / threshold).powi(2)).sqrt()
        }
        _ => 0.0,
    };
    let wm = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::from_row_slice(&w));
    let n = j.transpose() * wm * j + SMatrix::<f64, JOINTS, JOINTS>::identity() * lambda.powi(2);
    let qdot = n.cholesky().unwrap().solve(&(j.transpose() * wm * xi));
    (qdot, sigma, lambda)
}

/// Whether the two smallest eigenvalues of J^T W J are apart by 10 % or more: inverse
/// iteration converges by their ratio per step, so that [`blocks_match_the_reference`]'s
/// 300 steps reach the eigenvalue to rounding (0.9^600).
fn well_separated(j: &SMatrix<f64, 6, JOINTS>, config: &SolverConfig<f64>) -> bool {
    let w: [f64; 6] = config.weights.map_or([1.0; 6], |w| w.data.0[0]);
    let wm = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::from_row_slice(&w));
    let mut ev: [f64; JOINTS] = (j.transpose() * wm * j).symmetric_eigenvalues().data.0[0];
    ev.sort_by(f64::total_cmp);
    ev[0] < 0.9 * ev[1]
}

/// Both requests of a pair through the blocks against [`reference`], converged (300
/// iterations): the same rates, residuals, sigma and damping. Returns how many
/// configurations were compared (undamped least squares refuses the near-singular ones).
fn blocks_match_the_reference(config: &SolverConfig<f64>, seed: &mut u64) -> usize {
    let r = Robot::<f64>::lynx();
    let mut compared = 0;
    for _ in 0..500 {
        let p = plane_at::<f64>(&random_q(&r, seed));
        let j = p.in_frame_0();
        // One feasible request (a joint rate's twist), one that is not.
        let qd = Joints::from_fn(|_, _| 2.0 * uniform(seed) - 1.0);
        let feasible = j * qd;
        let other = Twist::from_fn(|_, _| 0.4 * uniform(seed) - 0.2);
        if !well_separated(&j, config) {
            continue;
        }
        let Ok(blocks) = solve_each_in::<_, 2, Solutions>(
            &p,
            [&feasible, &other],
            config,
            &mut Workspace::new(),
            true,
        ) else {
            assert!(matches!(config.damping, Damping::None));
            assert!(sigma_min_svd(&j, &[1.0; 6]) < 1e-3);
            continue;
        };
        for (xi, b) in [feasible, other].iter().zip(&blocks) {
            let (qdot, sigma, lambda) = reference(&j, xi, config);
            // Rounding, amplified by the conditioning: 1 / (sigma^2 + lambda^2).
            let tol = (1e-13 / (sigma * sigma + lambda * lambda)).max(1e-10);
            let scale = 1.0 + qdot.amax();
            assert!((b.qdot - qdot).amax() < tol * scale, "{b:?}\n{qdot:?}");
            assert!((b.residual - (xi - j * qdot)).amax() < tol * scale, "{b:?}");
            assert!((b.sigma_min - sigma).abs() < 1e-9 * sigma, "{b:?} {sigma}");
            assert!((b.damping - lambda).abs() < 1e-8, "{b:?} {lambda}");
        }
        compared += 1;
    }
    compared
}

#[test]
fn the_blocks_solve_weighted_damped_least_squares_as_nalgebra_does() {
    let mut seed = 17u64;
    let weighted = Some(SVector::<f64, 6>::from_row_slice(&[
        2.0, 2.0, 1.0, 0.5, 0.5, 3.0,
    ]));
    for weights in [None, weighted] {
        let mut damped = SolverConfig::damped();
        // Damping over a wide range of sigma, so that many of the random configurations
        // are damped.
        damped.damping = Damping::Adaptive {
            threshold: 0.06,
            max: 0.03,
        };
        for mut config in [SolverConfig::least_squares(), damped] {
            config.weights = weights;
            config.iterations = 300;
            assert!(blocks_match_the_reference(&config, &mut seed) > 350);
        }
    }
}

#[test]
fn weights_a_turn_about_z_changes_are_solved_in_frame_0() {
    // Fixed point, which solves on the blocks where the weights allow it: these couple
    // them, and the general form's bits come back.
    let mut config = SolverConfig::<Fixed>::damped();
    let w = [1.0, 2.0, 1.0, 1.0, 1.0, 1.0];
    config.weights = Some(SVector::from_fn(|i, _| from_f64(w[i])));
    assert!(!turn_invariant(&config));
    let r = Robot::<f64>::lynx();
    let mut seed = 3u64;
    for _ in 0..100 {
        let p = plane_at::<Fixed>(&random_q(&r, &mut seed));
        let xi = Twist::from_fn(|_, _| from_f64(0.4 * uniform(&mut seed) - 0.2));
        let want = solve_each(&p.in_frame_0(), [&xi], &config, &mut Workspace::new());
        let got = solve_each_in_plane(&p, [&xi], &config, &mut Workspace::new());
        assert_eq!(got, want);
    }
}

#[test]
fn each_block_keeps_its_own_iteration_when_the_smaller_one_changes() {
    // From the tool over the base axis with the approach vertical (the turn block, q1 and
    // q5, singular) to the elbow stretched (the pitch block singular) and back, in fixed
    // point on one workspace as the tracker runs it: at each step sigma is the smaller
    // block's, within 5 % of the SVD's (the two-step shifted iteration, warm).
    let turn_singular = Joints::from_row_slice(&[0.3, -0.6, -0.515, -0.456, 0.2]);
    let elbow_singular = Joints::from_row_slice(&[0.3, 0.2, -1.52, 0.1, 0.2]);
    let config = SolverConfig::<Fixed>::damped();
    let mut ws = Workspace::<Fixed>::new();
    let qd = Joints::from_row_slice(&[0.2, -0.1, 0.15, 0.1, -0.2]);
    let (mut turn_smaller, mut pitch_smaller) = (0, 0);
    let steps = 200;
    for k in 0..=2 * steps {
        let t = 1.0 - ((k as f64 - steps as f64) / steps as f64).abs();
        let q = turn_singular + (elbow_singular - turn_singular) * t;
        let p64 = plane_at::<f64>(&q);
        let cols = p64.columns();
        let j = SMatrix::<f64, 6, JOINTS>::from_fn(|row, c| cols[c][row]);
        let pitch = SMatrix::<f64, 6, 3>::from_fn(|row, c| j[(row, c + 1)]);
        let turn = SMatrix::<f64, 6, 2>::from_fn(|row, c| j[(row, 4 * c)]);
        let (sp, st) = (pitch.singular_values().min(), turn.singular_values().min());
        let want = sigma_min_svd(&p64.in_frame_0(), &[1.0; 6]);
        assert!((want - sp.min(st)).abs() < 1e-12);
        if st < sp {
            turn_smaller += 1;
        } else {
            pitch_smaller += 1;
        }
        let xi = (p64.in_frame_0() * qd).map(from_f64::<Fixed>);
        let s = solve_in_plane(&plane_at::<Fixed>(&q), &xi, &config, &mut ws).unwrap();
        let got = to_f64(s.sigma_min);
        // Two warm steps; the first few from the cold start vector converge less.
        if k > 5 && want > 0.01 {
            assert!(
                (got - want).abs() < 0.05 * want,
                "step {k}: {got} vs {want}"
            );
        }
    }
    assert!(
        turn_smaller > 50 && pitch_smaller > 50,
        "{turn_smaller} {pitch_smaller}"
    );
}

/// [`rates_each_in_plane`] against the solve it shortens, on two workspaces that see the
/// same sequence (so the warm starts agree too): the same rates, bit for bit, and the same
/// conditioning, for two requests on one Jacobian and for one.
fn shortened_solves_agree<T: Real>(config: &SolverConfig<T>, seed: &mut u64) {
    let r = Robot::<f64>::lynx();
    let (mut ws_full, mut ws_short) = (Workspace::new(), Workspace::new());
    for _ in 0..300 {
        let p = plane_at::<T>(&random_q(&r, seed));
        // Requests from 1e-4 to 1 in size: in fixed point each is solved at its own scale,
        // and its rates scaled back by its exponent.
        let size = 10f64.powf(-4.0 * uniform(seed));
        let nominal = Twist::from_fn(|_, _| from_f64::<T>(size * (2.0 * uniform(seed) - 1.0)));
        let correction = Twist::from_fn(|_, _| from_f64::<T>(0.01 * (2.0 * uniform(seed) - 1.0)));
        let full = solve_each_in_plane(&p, [&nominal, &correction], config, &mut ws_full);
        let short = rates_each_in_plane(&p, [&nominal, &correction], config, &mut ws_short);
        assert_eq!(short, full.map(rates_of));
        let full = solve_each_in_plane(&p, [&correction], config, &mut ws_full);
        let short = rates_each_in_plane(&p, [&correction], config, &mut ws_short);
        assert_eq!(short, full.map(rates_of));
    }
}

/// The rates and conditioning of solutions, as [`Rates`] holds them.
fn rates_of<T: Real, const K: usize>(s: [Solution<T>; K]) -> Rates<T, K> {
    Rates {
        qdot: s.map(|s| s.qdot),
        sigma_min: s[0].sigma_min,
        damping: s[0].damping,
    }
}

#[test]
fn the_rates_alone_are_the_solutions_rates_bit_for_bit() {
    let mut seed = 29u64;
    let uneven = [1.0, 2.0, 1.0, 1.0, 1.0, 1.0];
    for weights in [None, Some(uneven)] {
        // Fixed point on the blocks, and in frame 0 for weights that couple them; damped,
        // as the tracker solves (undamped least squares overflows the format near a
        // singularity, which debug builds trap).
        let mut config = SolverConfig::<Fixed>::damped();
        config.weights = weights.map(|w| SVector::from_fn(|i, _| from_f64(w[i])));
        shortened_solves_agree(&config, &mut seed);
        let mut config = SolverConfig::<f32>::damped();
        config.weights = weights.map(|w| SVector::from_fn(|i, _| w[i] as f32));
        shortened_solves_agree(&config, &mut seed);
        let mut config = SolverConfig::<f64>::damped();
        config.weights = weights.map(SVector::from);
        shortened_solves_agree(&config, &mut seed);
    }
}
