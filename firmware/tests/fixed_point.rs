//! The generic kinematics in f32 and fixed point against f64, over the whole joint range.
//!
//! The bounds asserted here are the ones documented in the README ("Scalars") and at
//! [`lynx_firmware::scalar::Fixed`]. Run in debug (the `fixed` crate checks every operation
//! for overflow there) and in release.

use lynx_firmware::fk::{Trig, joint_origins, tool_pose};
use lynx_firmware::ik::{IkConfig, solve as ik_solve};
use lynx_firmware::jacobian::{PlaneJacobian, Twist, jacobian};
use lynx_firmware::robot::{Joints, Robot};
use lynx_firmware::scalar::fixed::FracBits;
use lynx_firmware::scalar::{Fixed, Real, from_f64, to_f64};
use lynx_firmware::singularity::{Tolerances, analyse};
use lynx_firmware::twist::{Quality, SolverConfig, Workspace, forward, solve, solve_in_plane};

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

fn cast<T: Real>(q: &Joints<f64>) -> Joints<T> {
    Joints::from_fn(|i, _| from_f64(q[i]))
}

/// Max errors against f64 over `n` random in-limit configurations.
#[derive(Default, Debug)]
struct Errors {
    fk_position: f64,
    fk_rotation: f64,
    jacobian: f64,
    ik_joint: f64,
    ik_position: f64,
    ivk_relative: f64,
    /// IVK where the arm is well conditioned (sigma_min >= 0.05, the median of in-limit
    /// configurations): the bound the control loop's accuracy rests on.
    ivk_relative_conditioned: f64,
    /// How many configurations `ivk_relative_conditioned` covers.
    conditioned: usize,
    /// The smallest singular value the solver reports (the conditioning on the wire, and
    /// what the singularity slowdown and the damping follow), relative, where it is at
    /// least 0.05; from the same start vector as the f64 solve.
    sigma_min: f64,
    /// The same three for the solve the tracker runs, at the Jacobian in the arm's plane
    /// (fixed point solves there on the normal matrix's two blocks); its sigma_min against
    /// the SVD's.
    plane_ivk_relative: f64,
    plane_ivk_relative_conditioned: f64,
    plane_sigma_min: f64,
}

fn measure<T: Real>(n: usize) -> Errors {
    let r64 = Robot::<f64>::lynx();
    let rt = Robot::<T>::lynx();
    let mut e = Errors::default();
    let mut seed = 2024u64;
    let ik_cfg = IkConfig::<T> {
        orientation_tolerance: from_f64(5e-3),
        rotation_tolerance: from_f64(5e-3),
        // On the folded elbow (q3 = pi/2, wrist 41 mm from the shoulder) the square of the
        // distance keeps only ~1% in I16F16: allow 0.5 mm at the annulus boundaries.
        reach_tolerance: from_f64(5e-4),
    };
    let mut ws = Workspace::<T>::new();
    let mut ws_plane = Workspace::<T>::new();
    for _ in 0..n {
        // Keep 0.05 rad from the joint limits so that both scalars agree on the branch.
        let q = Joints::from_fn(|i, _| {
            r64.lower[i] + 0.05 + (r64.upper[i] - r64.lower[i] - 0.1) * lcg(&mut seed)
        });
        let qt = cast::<T>(&q);
        let p = tool_pose(&r64, &q);
        let pt = tool_pose(&rt, &qt);
        for i in 0..3 {
            e.fk_position = e
                .fk_position
                .max((p.translation[i] - to_f64(pt.translation[i])).abs());
            for j in 0..3 {
                e.fk_rotation = e
                    .fk_rotation
                    .max((p.rotation[(i, j)] - to_f64(pt.rotation[(i, j)])).abs());
            }
        }
        let o = joint_origins(&rt, &qt);
        assert!((to_f64(o.tool[2]) - p.translation[2]).abs() < 1e-3);
        let j = jacobian(&r64, &q);
        let jt = jacobian(&rt, &qt);
        for (a, b) in j.iter().zip(jt.iter()) {
            e.jacobian = e.jacobian.max((a - to_f64(*b)).abs());
        }
        // IK of the f64 pose, solved in T.
        let pose_t = lynx_firmware::fk::Pose {
            rotation: p.rotation.map(from_f64::<T>),
            translation: p.translation.map(from_f64::<T>),
        };
        let sol = ik_solve(&rt, &pose_t, &ik_cfg).expect("in-limit pose must solve");
        let best = sol
            .branches
            .iter()
            .map(|b| (b.q.map(to_f64) - q).amax())
            .fold(f64::INFINITY, f64::min);
        e.ik_joint = e.ik_joint.max(best);
        let b = sol.branches.iter().min_by(|x, y| {
            (x.q.map(to_f64) - q)
                .amax()
                .partial_cmp(&(y.q.map(to_f64) - q).amax())
                .unwrap()
        });
        let qb = b.unwrap().q.map(to_f64);
        e.ik_position = e
            .ik_position
            .max((tool_pose(&r64, &qb).translation - p.translation).amax());
        // Inverse velocity kinematics of a feasible twist of seed magnitude (0.25 m/s).
        let qd = Joints::from_fn(|_, _| (lcg(&mut seed) - 0.5) * 2.0);
        let xi = forward(&j, &qd);
        let xi = xi * (0.25 / xi.fixed_rows::<3>(0).norm().max(1e-9));
        let s64 = solve(&j, &xi, &SolverConfig::damped(), &mut Workspace::new()).unwrap();
        let xit: Twist<T> = xi.map(from_f64);
        let st = solve(&jt, &xit, &SolverConfig::damped(), &mut ws).unwrap();
        // From the same start vector as the f64 solve (a fresh workspace): the iteration's
        // own convergence is the same for both, and what differs is the arithmetic.
        let fresh = solve(&jt, &xit, &SolverConfig::damped(), &mut Workspace::new()).unwrap();
        if s64.sigma_min >= 0.05 {
            let err = (to_f64(fresh.sigma_min) - s64.sigma_min).abs() / s64.sigma_min;
            e.sigma_min = e.sigma_min.max(err);
        }
        let plane = PlaneJacobian::from_trig(&rt, &Trig::new(&qt));
        let pt = solve_in_plane(&plane, &xit, &SolverConfig::damped(), &mut ws_plane).unwrap();
        let fresh_plane =
            solve_in_plane(&plane, &xit, &SolverConfig::damped(), &mut Workspace::new()).unwrap();
        // Against the SVD: the blocks start from their own vector (and solve the 2x2 block
        // exactly), so the f64 solve's two steps from its start are no reference here.
        let svd = j.singular_values().min();
        if svd >= 0.05 {
            let err = (to_f64(fresh_plane.sigma_min) - svd).abs() / svd;
            e.plane_sigma_min = e.plane_sigma_min.max(err);
        }
        if s64.quality == Quality::Exact && s64.sigma_min > 0.03 {
            let relative =
                |s: &Joints<T>| (s.map(to_f64) - s64.qdot).amax() / s64.qdot.amax().max(1e-9);
            let (err, plane_err) = (relative(&st.qdot), relative(&pt.qdot));
            e.ivk_relative = e.ivk_relative.max(err);
            e.plane_ivk_relative = e.plane_ivk_relative.max(plane_err);
            if s64.sigma_min >= 0.05 {
                e.ivk_relative_conditioned = e.ivk_relative_conditioned.max(err);
                e.plane_ivk_relative_conditioned = e.plane_ivk_relative_conditioned.max(plane_err);
                e.conditioned += 1;
            }
        }
        // Singularity analysis runs without overflow and agrees on the rank here.
        let a = analyse(&rt, &qt, &Tolerances::default());
        assert!(a.rank >= 4);
    }
    e
}

#[test]
fn f32_agrees_with_f64_within_the_documented_bounds() {
    let e = measure::<f32>(3000);
    println!("f32: {e:?}");
    assert!(e.conditioned > 1000, "{e:?}");
    assert!(e.fk_position < 1e-6, "{e:?}");
    assert!(e.fk_rotation < 1e-6, "{e:?}");
    assert!(e.jacobian < 1e-6, "{e:?}");
    assert!(e.ik_position < 1e-5, "{e:?}");
    assert!(e.ivk_relative < 1e-3, "{e:?}");
    assert!(e.ivk_relative_conditioned < 1e-3, "{e:?}");
    assert!(e.sigma_min < 1e-4, "{e:?}");
    // f32 solves at the plane's Jacobian by the general form, in frame 0: the same rates.
    assert_eq!(e.plane_ivk_relative, e.ivk_relative, "{e:?}");
}

#[test]
fn fixed_point_agrees_with_f64_within_the_documented_bounds_without_overflow() {
    let e = measure::<Fixed>(3000);
    println!("{}: {e:?}", lynx_firmware::scalar::FIXED_NAME);
    assert!(e.conditioned > 1000, "{e:?}");
    // The documented bounds: FK within 20 um, the IK tool position within 50 um, the joint
    // rates within 0.5 % where sigma_min >= 0.05.
    assert!(e.fk_position < 20e-6, "{e:?}");
    assert!(e.fk_rotation < 1e-4, "{e:?}");
    assert!(e.jacobian < 1e-4, "{e:?}");
    assert!(e.ik_position < 50e-6, "{e:?}");
    assert!(e.ivk_relative_conditioned < 5e-3, "{e:?}");
    assert!(e.ivk_relative < 0.02, "{e:?}");
    // Within 5 %: fixed point iterates on the shifted matrix (its range cannot hold the
    // unshifted inverse), whose two steps from the start vector converge more slowly than
    // floating point's unshifted ones; its own rounding is far below that.
    assert!(e.sigma_min < 0.05, "{e:?}");
    // The tracker's solve, on the blocks: the same bounds for the rates; sigma_min within
    // 1 % of the SVD's from a cold start (0.46 % measured: the 2x2 block is exact, the 3x3
    // block's start vector close to its smallest eigenvector).
    assert!(e.plane_ivk_relative_conditioned < 5e-3, "{e:?}");
    assert!(e.plane_ivk_relative < 0.02, "{e:?}");
    assert!(e.plane_sigma_min < 0.01, "{e:?}");
}

/// The scalar functions the kinematics call, through the `Real` trait and the free
/// functions, for [`Fixed`] against f64: the bounds stated in `scalar::fixed` (one unit in
/// the last place is 2^-FRAC).
#[test]
fn fixed_point_scalar_functions_are_within_their_stated_bounds() {
    use lynx_firmware::scalar::{atan2, hypot, sqrt};
    const ULP: f64 = 1.0 / (1u64 << <Fixed as FracBits>::FRAC) as f64;
    let fx = |x: f64| from_f64::<Fixed>(x);
    let mut seed = 77u64;
    let (mut e_sin, mut e_atan2, mut e_asin, mut e_acos) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for _ in 0..50_000 {
        // Angles and sums of joint angles: |x| < 8 rad.
        let x = to_f64(fx((lcg(&mut seed) - 0.5) * 16.0));
        let (s, c) = fx(x).sincos();
        e_sin = e_sin
            .max((to_f64(s) - x.sin()).abs())
            .max((to_f64(c) - x.cos()).abs());
        // Coordinates from 15 um to 2 m, any quadrant.
        let y = to_f64(fx((lcg(&mut seed) - 0.5) * 4.0 * lcg(&mut seed).powi(4)));
        let xx = to_f64(fx((lcg(&mut seed) - 0.5) * 4.0));
        let want = if x == 0.0 && y == 0.0 {
            0.0
        } else {
            y.atan2(xx)
        };
        e_atan2 = e_atan2.max((to_f64(atan2(fx(y), fx(xx))) - want).abs());
        let u = to_f64(fx(lcg(&mut seed) * 2.0 - 1.0));
        e_asin = e_asin.max((to_f64(fx(u).arcsin()) - u.asin()).abs());
        e_acos = e_acos.max((to_f64(fx(u).arccos()) - u.acos()).abs());
        let a = to_f64(fx(lcg(&mut seed) * 1000.0));
        let r = to_f64(sqrt(fx(a)));
        assert!(
            (r - a.sqrt()).abs() <= 0.5 * ULP + 4e-8 * a.sqrt(),
            "sqrt {a}: {r}"
        );
        let h = to_f64(hypot(fx(y * 100.0), fx(xx * 100.0)));
        let hw = to_f64(fx(y * 100.0)).hypot(to_f64(fx(xx * 100.0)));
        assert!(
            (h - hw).abs() <= 0.5 * ULP + 1.2e-7 * hw,
            "hypot {y} {xx}: {h}"
        );
        let d = to_f64(fx((lcg(&mut seed) - 0.5) * 200.0));
        if d.abs() >= 1.0 / 256.0 {
            let inv = to_f64(fx(d).reciprocal());
            // The stated bound: half a unit plus a relative 3e-8 (one unit for I16F16
            // wherever |1/x| <= 256).
            assert!(
                (inv - 1.0 / d).abs() <= 0.5 * ULP + 3e-8 * (1.0 / d).abs(),
                "1/{d}: {inv}"
            );
        }
        // Over the whole range of the format (+-1024).
        let w = (lcg(&mut seed) - 0.5) as f32 * 2000.0;
        assert_eq!(
            Fixed::of_f32(w).as_f32(),
            to_f64(from_f64::<Fixed>(f64::from(w))) as f32
        );
    }
    assert!(e_sin < 0.5 * ULP + 6e-8, "sin/cos {e_sin:e}");
    assert!(e_atan2 < 0.5 * ULP + 1e-7, "atan2 {e_atan2:e}");
    assert!(e_asin < 0.5 * ULP + 1.5e-7, "asin {e_asin:e}");
    assert!(e_acos < 0.5 * ULP + 1.5e-7, "acos {e_acos:e}");
    assert!(Fixed::of_f32(f32::NAN).finite());
    assert_eq!(sqrt(fx(-1.0)), fx(0.0));
}
