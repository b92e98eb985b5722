//! Tests of the velocity-kinematics solver and its factorisations.

use super::*;

#[test]
fn workspace_start_vectors_are_unit_and_proportional_to_their_seed() {
    let w = Workspace::<f64>::new();
    let v = [0.61, 0.47, 0.37, 0.29, 0.23, 0.17];
    let n5 = v.iter().take(5).map(|x| x * x).sum::<f64>().sqrt();
    let n6 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    for (i, (x, y)) in w.joint_space.iter().zip(&v).enumerate() {
        assert!((x - y / n5).abs() < 1e-16, "{i}");
    }
    for (i, (x, y)) in w.task_space.iter().zip(&v).enumerate() {
        assert!((x - y / n6).abs() < 1e-16, "{i}");
    }
    let p = [0.75, -0.63, -0.17];
    let n3 = p.iter().map(|x| x * x).sum::<f64>().sqrt();
    for (i, (x, y)) in w.arm_plane.iter().zip(&p).enumerate() {
        assert!((x - y / n3).abs() < 1e-16, "{i}");
    }
}
use crate::jacobian::jacobian;
use crate::robot::Robot;
use crate::test_rng::uniform;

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
        let q = Joints::from_fn(|i, _| r.lower[i] + (r.upper[i] - r.lower[i]) * uniform(&mut seed));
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

/// J^T J (N = 5) or J J^T (N = 6) of a random in-limit configuration, plus a small
/// random diagonal.
fn random_spd<const N: usize>(seed: &mut u64) -> SMatrix<f64, N, N> {
    let r = Robot::<f64>::lynx();
    let mut next = || uniform(seed);
    let q = Joints::from_fn(|i, _| r.lower[i] + (r.upper[i] - r.lower[i]) * next());
    let j = jacobian(&r, &q);
    let (jtj, jjt) = (j.transpose() * j, j * j.transpose());
    let d: [f64; 6] = core::array::from_fn(|_| 0.01 * next());
    SMatrix::from_fn(|i, k| {
        let g = if N == 5 { jtj[(i, k)] } else { jjt[(i, k)] };
        if i == k { g + d[i] } else { g }
    })
}

fn rows<const N: usize>(a: &SMatrix<f64, N, N>) -> [[f64; N]; N] {
    core::array::from_fn(|i| core::array::from_fn(|k| a[(i, k)]))
}

/// `f` is one factor refactored for every trial, as the solver reuses its own.
fn factors_solve_as_nalgebra<const N: usize>(seed: &mut u64, trial: usize, f: &mut Factor<f64, N>) {
    let a = random_spd::<N>(seed);
    let shift = 1e-3 * (trial % 3) as f64;
    let b = SVector::<f64, N>::from_fn(|i, _| 0.3 - 0.1 * i as f64);
    let want = Cholesky::new(a + SMatrix::<f64, N, N>::identity() * shift)
        .unwrap()
        .solve(&b);
    let scale = want.amax();
    let check = |got: &[f64; N], what: &str| {
        for (i, g) in got.iter().enumerate() {
            assert!(
                (g - want[i]).abs() < 1e-10 * scale,
                "{what} N={N} trial {trial}: {got:?} vs {want}"
            );
        }
    };
    let m = rows(&a);
    let rhs: [f64; N] = core::array::from_fn(|i| b[i]);
    let mut x = rhs;
    assert!(f.refactor(&m, shift));
    f.solve_mut(&mut x);
    check(&x, "L L^T");
    let ldl = Ldl::new(&m, shift).unwrap();
    let mut x = rhs;
    ldl.solve_mut(&mut x);
    check(&x, "L D L^T");
    // The paired solve gives each right-hand side exactly what a single one does.
    let other: [f64; N] = core::array::from_fn(|i| 1.0 - 0.4 * i as f64);
    let (mut y, mut z) = (rhs, other);
    ldl.solve2_mut(&mut y, &mut z);
    let mut z1 = other;
    ldl.solve_mut(&mut z1);
    assert_eq!((y, z), (x, z1));
}

#[test]
fn array_factors_solve_as_nalgebra_cholesky_does() {
    let mut seed = 5u64;
    let (mut f5, mut f6) = (Factor::zeroed(), Factor::zeroed());
    for trial in 0..100 {
        factors_solve_as_nalgebra::<5>(&mut seed, trial, &mut f5);
        factors_solve_as_nalgebra::<6>(&mut seed, trial, &mut f6);
    }
    // Not positive definite: both refuse, as nalgebra does.
    let mut m = [[0.0; 5]; 5];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m[3][3] = -1e-9;
    assert!(!f5.refactor(&m, 0.0));
    assert!(Ldl::new(&m, 0.0).is_none());
    assert!(Ldl::new(&m, 1e-3).is_some());
    // The refused factor's room serves the next matrix as a fresh one would.
    factors_solve_as_nalgebra::<5>(&mut seed, 0, &mut f5);
}

#[test]
fn unshifted_and_shifted_inverse_iterations_agree_on_the_smallest_eigenvalue() {
    // The floating-point path (L D L^T of J^T J itself) against the fixed-point one
    // (shifted L L^T), both run to convergence, and against the eigenvalues.
    let mut seed = 17u64;
    for _ in 0..200 {
        let a = random_spd::<5>(&mut seed);
        let m = rows(&a);
        let want = a.symmetric_eigenvalues().min();
        let mut v1 = Workspace::<f64>::new().joint_space;
        let mut v2 = v1;
        let (unshifted, u) = Ldl::new(&m, 0.0)
            .unwrap()
            .smallest_eigenvalue_and_solve(80, &mut v1, &[1.0, 2.0, 3.0, 4.0, 5.0])
            .unwrap();
        let shifted = smallest_eigenvalue_shifted(&m, 1e-4, 80, &mut v2, &mut Factor::zeroed());
        assert!(
            (unshifted - want).abs() < 1e-9 * (1.0 + want),
            "{unshifted} vs {want}"
        );
        assert!(
            (shifted - want).abs() < 1e-9 * (1.0 + want),
            "{shifted} vs {want}"
        );
        // The solve that rode along is a^-1 rhs.
        let back = a * SVector::<f64, 5>::from_column_slice(&u);
        for (i, x) in back.iter().enumerate() {
            assert!(
                (x - (i + 1) as f64).abs() < 1e-9 * (1.0 + u[i].abs()),
                "{back}"
            );
        }
        // Both leave a unit eigenvector behind.
        let n1 = v1.iter().map(|x| x * x).sum::<f64>();
        assert!((n1 - 1.0).abs() < 1e-12);
    }
}

#[test]
fn f32_damped_solve_at_the_singular_elbow_falls_back_and_stays_bounded() {
    // In f32 the unshifted factor of the rank-4 J^T J either fails or is tiny-pivoted:
    // either way sigma comes out near zero and the full damping applies.
    let q = [0.0f32, 0.5, -core::f32::consts::FRAC_PI_2, 0.3, 0.0];
    let j = jacobian(&Robot::<f32>::lynx(), &Joints::from_row_slice(&q));
    let xi = Twist::from_row_slice(&[0.1f32, 0.0, 0.05, 0.0, 0.2, 0.0]);
    let s = solve(&j, &xi, &SolverConfig::damped(), &mut Workspace::new()).unwrap();
    assert!(s.sigma_min < 1e-3, "{}", s.sigma_min);
    assert!((s.damping - 0.02).abs() < 1e-5, "{}", s.damping);
    assert!(s.qdot.norm() <= xi.norm() / (2.0 * 0.02) * 1.001);
    assert_eq!(s.quality, Quality::Infeasible);
}

#[test]
fn every_non_finite_entry_is_reported_at_its_index_xi_first() {
    let j0 = j_at([0.3, 0.2, 0.4, -0.5, 0.7]);
    let xi0 = Twist::from_row_slice(&[0.05, -0.02, 0.03, 0.1, 0.0, 0.2]);
    let position_only = SolverConfig {
        weights: Some(SVector::from_row_slice(&[1.0, 1.0, 1.0, 0.0, 0.0, 0.0])),
        ..SolverConfig::damped()
    };
    for cfg in [
        SolverConfig::damped(),
        SolverConfig::least_squares(),
        position_only,
    ] {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for index in 0..30 {
                let mut j = j0;
                j[index] = bad;
                let mut ws = Workspace::new();
                assert_eq!(
                    solve(&j, &xi0, &cfg, &mut ws),
                    Err(SolveError::NotFinite {
                        field: "jacobian",
                        index
                    })
                );
                // Refused before the warm-start vector is touched.
                assert_eq!(ws, Workspace::new());
            }
            for index in 0..6 {
                let mut xi = xi0;
                xi[index] = bad;
                let mut j = j0;
                j[29 - index] = bad;
                assert_eq!(
                    solve(&j, &xi, &cfg, &mut Workspace::new()),
                    Err(SolveError::NotFinite { field: "xi", index })
                );
            }
        }
    }
    // A bad xi is named before a bad weight, a bad weight before the arithmetic.
    let mut xi = xi0;
    xi[2] = f64::NAN;
    let negative = SolverConfig {
        weights: Some(SVector::from_row_slice(&[1.0, -1.0, 1.0, 1.0, 1.0, 1.0])),
        ..SolverConfig::damped()
    };
    assert_eq!(
        solve(&j0, &xi, &negative, &mut Workspace::new()),
        Err(SolveError::NotFinite {
            field: "xi",
            index: 2
        })
    );
    assert_eq!(
        solve(&j0, &xi0, &negative, &mut Workspace::new()),
        Err(SolveError::NegativeWeight {
            index: 1,
            value: -1.0
        })
    );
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

/// `solve_each` on two requests against `solve` on each from the same workspace: the same
/// solutions, bit for bit, away from and near the elbow singularity (damped there), with
/// and without task weights (both normal-equation forms).
fn each_request_is_solved_as_alone<T: Real>() {
    let robot = Robot::<T>::lynx();
    let weights = SolverConfig {
        weights: Some(Twist::from_fn(
            |r, _| if r == 3 { T::zero() } else { T::one() },
        )),
        ..SolverConfig::damped()
    };
    let a = Twist::from_fn(|r, _| from_f64::<T>([0.05, -0.02, 0.03, 0.4, -0.1, 0.2][r]));
    let b = Twist::from_fn(|r, _| from_f64::<T>([-0.3, 0.01, 0.2, -0.05, 0.7, 0.0][r]));
    for config in [
        SolverConfig::damped(),
        SolverConfig::least_squares(),
        weights,
    ] {
        for q3 in [-1.0, -1.5, 1e-4 - core::f64::consts::FRAC_PI_2] {
            let q = Joints::from_fn(|i, _| from_f64::<T>([0.2, 0.3, q3, 0.2, 0.1][i]));
            let j = crate::jacobian::jacobian(&robot, &q);
            let mut ws = Workspace::new();
            let (mut ws_a, mut ws_b) = (ws, ws);
            let both = solve_each(&j, [&a, &b], &config, &mut ws);
            let alone = [
                solve(&j, &a, &config, &mut ws_a),
                solve(&j, &b, &config, &mut ws_b),
            ];
            match (both, alone) {
                (Ok(both), [Ok(sa), Ok(sb)]) => {
                    assert_eq!(both, [sa, sb], "q3 = {q3}");
                    assert_eq!(ws, ws_a, "the warm start moves as for the first alone");
                }
                (Err(e), [Err(ea), _]) => assert_eq!(e, ea),
                other => panic!("q3 = {q3}: {other:?}"),
            }
        }
    }
}

#[test]
fn several_requests_share_one_factorisation_and_get_each_its_own_solution() {
    each_request_is_solved_as_alone::<f64>();
    each_request_is_solved_as_alone::<f32>();
    each_request_is_solved_as_alone::<crate::scalar::Fixed>();
}

#[test]
fn a_combined_request_is_the_combination_of_its_parts_solutions() {
    // What the resolved-rate predictor relies on: with the task's damping, the solve is
    // linear in the request.
    let a = Twist::from_row_slice(&[0.05, -0.02, 0.03, 0.4, -0.1, 0.2]);
    let b = Twist::from_row_slice(&[-0.3, 0.01, 0.2, -0.05, 0.7, 0.0]);
    for q3 in [-1.0, -1.5, 1e-4 - core::f64::consts::FRAC_PI_2] {
        let j = j_at([0.2, 0.3, q3, 0.2, 0.1]);
        let cfg = SolverConfig::damped();
        let ws = Workspace::new();
        let [sa, sb] = solve_each(&j, [&a, &b], &cfg, &mut { ws }).unwrap();
        // Damped at the elbow singularity: the damping is the task's, not a request's.
        assert_eq!(sa.damping > 0.0, q3 < -1.2, "q3 = {q3}");
        for advance in [1.0, 0.37, 0.0] {
            let s = solve(&j, &(a * advance + b), &cfg, &mut { ws }).unwrap();
            let combined = sa.qdot * advance + sb.qdot;
            assert!(
                (s.qdot - combined).amax() < 1e-12 * (1.0 + s.qdot.amax()),
                "q3 = {q3}"
            );
            assert_eq!((s.damping, s.sigma_min), (sa.damping, sa.sigma_min));
        }
    }
}
