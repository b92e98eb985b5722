//! Cost of one control period's kinematics in each scalar the firmware supports, and the
//! same work done by the `k` crate (generic URDF kinematics) from the same URDF.
//!
//! Groups put f32, f64 and fixed point side by side: forward kinematics, the Jacobian, the
//! Jacobian followed by the damped least-squares solve (the resolved-rate loop's work per
//! period, with the workspace kept warm across iterations as the loop keeps it), and the
//! analytic position IK (the feed-forward path), and one whole control tick of the
//! feed-forward tracker along the seed's circle. Inputs are converted to the scalar once,
//! outside the timed closure, as the firmware does with its constants.
//!
//! The `versus_k_*` groups put ours beside `k` 0.32 built from `assets/lynx.urdf`, serial
//! chain from the base to the fixed `tool` frame (5 joints; the finger branches are not on
//! it). k is f64 only, so ours is timed in f64 too for a same-scalar ratio:
//!
//! - Jacobian: k's `jacobian` at the same q. k keeps joint angles and cached transforms in
//!   the chain, so each call first sets q (`set_joint_positions_unchecked`, which clears the
//!   caches): without it k would reuse the transforms of the previous call, while ours takes
//!   q as input and computes everything from it.
//! - Jacobian + solve: k's Jacobian, then nalgebra's SVD pseudoinverse applied to the same
//!   twist (`svd(true, true).solve(xi, 1e-4)`, V S+ U^T xi, the tolerance k's own IK uses).
//! - IK: ours is the analytic `ik::solve` (every branch, exact). k has no analytic IK: its
//!   counterpart is ONE iteration of its `JacobianIkSolver` towards the same target pose from
//!   a start 0.02..0.03 rad away. k refuses 6 constraints on 5 joints, so the rotation about
//!   the base frame's x is left free (the remaining 5x5 system is regular at the benchmark
//!   q and the target is reachable, so the iteration converges to the full pose). A whole k
//!   solve takes several such iterations.
//! - One control tick has no k counterpart (k has no trajectories, limits-aware rates or
//!   servo output): it is timed for ours only.
//!
//! Before anything is timed, both sides are checked to compute the same thing at the
//! benchmark q (panicking with the difference if not): k's tool pose and Jacobian equal ours
//! within 1e-9 (both are (v, omega) in frame 0 about the tool point, so no frame change is
//! needed), both solves return the joint rates the twist was made from within 1e-9, k's
//! iteration cuts the pose error at least tenfold, and k's solver iterated to convergence
//! lands on the benchmark q within 1e-9.
//!
//! After criterion's groups a ratio table is printed to stdout, measured in the same run by
//! its own timer (best of 30 batches of 10 000 calls, the entries of a row taking turns: the
//! minimum batch mean is robust on a noisy shared machine), with a line saying whether the
//! two targets are met (f32 Jacobian + DLS under 150 ns; k at least 10x slower). Timings are
//! reported, never asserted.
//!
//! `cargo bench -p lynx-firmware --bench kinematics` (about a minute and a half); add `-- --quick`
//! for short criterion runs or a filter such as `-- versus_k` (the table is printed either
//! way).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkGroup, Criterion, criterion_group, measurement::WallTime};
use k::InverseKinematicsSolver;
use k::nalgebra as kna;
use lynx_firmware::control::{ControlConfig, Tracker, TrackerKind};
use lynx_firmware::fk::{Pose, tool_pose};
use lynx_firmware::ik::{self, IkConfig};
use lynx_firmware::jacobian::{Jacobian, Twist, jacobian};
use lynx_firmware::motion::{MotionSpec, Orientation};
use lynx_firmware::preflight::{self, PreflightConfig};
use lynx_firmware::robot::{Joints, Robot};
use lynx_firmware::scalar::{FIXED_NAME, Fixed, Real, from_f64};
use lynx_firmware::trajectory::Motion;
use lynx_firmware::twist::{self, SolverConfig, Workspace, forward};

/// A mid-workspace configuration, well inside the limits and away from both singularities
/// (every branch of the IK is then a regular one).
const Q: [f64; 5] = [0.3, 0.4, -0.6, 0.5, 0.2];
/// Joint rates whose image under J is the benchmarked twist: feasible by construction, so
/// the solve takes its ordinary path (no infeasibility, no damping).
const QDOT: [f64; 5] = [0.2, -0.3, 0.4, 0.1, -0.5];
/// Where k's IK iteration starts: near `Q`, as a solver warm-started from the last period.
const Q_START: [f64; 5] = [0.32, 0.37, -0.58, 0.53, 0.18];
/// The arm's URDF, the one description both sides are built from.
const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/lynx.urdf");
/// Agreement required between ours and k in f64.
const AGREE: f64 = 1e-9;

fn joints<T: Real>(v: &[f64; 5]) -> Joints<T> {
    Joints::from_fn(|i, _| from_f64(v[i]))
}

/// The Lynx with the URDF's lengths exactly in f64. `Robot::lynx()` starts from an f32
/// description, whose rounding (~5e-9 m on d1) would exceed the 1e-9 agreement with k.
fn exact_f64_robot() -> Robot<f64> {
    Robot {
        d1: 0.0762,
        a2: 0.14605,
        a3: 0.187325,
        d5: 0.068,
        ..Robot::lynx()
    }
}

// ---- Our side: each maker prepares its inputs (and fails loudly if they do not solve)
// ---- and returns the call that is timed, shared by criterion and the ratio table.

fn fk_call<T: Real>(robot: Robot<T>) -> impl FnMut() -> Pose<T> {
    let q = joints::<T>(&Q);
    move || tool_pose(black_box(&robot), black_box(&q))
}

fn jac_call<T: Real>(robot: Robot<T>) -> impl FnMut() -> Jacobian<T> {
    let q = joints::<T>(&Q);
    move || jacobian(black_box(&robot), black_box(&q))
}

fn jac_dls_call<T: Real>(
    robot: Robot<T>,
    name: &str,
) -> impl FnMut() -> Result<twist::Solution<T>, twist::SolveError> {
    let q = joints::<T>(&Q);
    let xi: Twist<T> = forward(&jacobian(&robot, &q), &joints::<T>(&QDOT));
    let config = SolverConfig::<T>::damped();
    let mut ws = Workspace::<T>::new();
    // Fail loudly before timing anything if the scalar cannot solve this twist.
    if let Err(e) = twist::solve(&jacobian(&robot, &q), &xi, &config, &mut ws) {
        panic!("{name}: the benchmarked twist does not solve: {e}");
    }
    move || {
        let j = jacobian(black_box(&robot), black_box(&q));
        twist::solve(&j, black_box(&xi), &config, &mut ws)
    }
}

fn ik_call<T: Real>(
    robot: Robot<T>,
    name: &str,
) -> impl FnMut() -> Result<ik::Solutions<T>, ik::IkError> {
    let pose = tool_pose(&robot, &joints::<T>(&Q));
    let config = IkConfig::<T>::default();
    match ik::solve(&robot, &pose, &config) {
        Ok(s) if !s.branches.is_empty() => {}
        Ok(_) => panic!("{name}: the benchmarked pose has no branch"),
        Err(e) => panic!("{name}: the benchmarked pose does not solve: {e}"),
    }
    move || ik::solve(black_box(&robot), black_box(&pose), &config)
}

/// The seed's circle (section 4.5.2) in frame 0, z from the shoulder (d1 = 76.2 mm).
fn seed_circle() -> MotionSpec {
    MotionSpec::Circle {
        center: [0.3, 0.0, 0.0762],
        radius: 0.1,
        u: [0.0, 0.0, 1.0],
        v: [0.0, 1.0, 0.0],
        omega: 2.0,
        phase: 0.0,
        duration: core::f32::consts::PI,
        orientation: Orientation::LEVEL,
    }
}

/// One `Tracker::step` of the feed-forward tracker (IK for q, the DLS solve for qdot) at
/// 20 ms. The tracker walks the whole circle and starts over at its end, so the figure is
/// the mean over every point of the path, with the workspace warm as in the firmware.
fn tick_call<T: Real>(robot: Robot<T>, name: &str) -> impl FnMut() -> bool {
    let period: T = from_f64(0.02);
    let motion = match Motion::new(&seed_circle(), &robot, &Joints::zeros()) {
        Ok(m) => m,
        Err(e) => panic!("{name}: the seed's circle does not build: {e}"),
    };
    let plan = match preflight::run(
        &robot,
        &motion,
        &Joints::zeros(),
        &PreflightConfig {
            period,
            ..PreflightConfig::default()
        },
    ) {
        Ok(p) => p,
        Err(e) => panic!("{name}: the seed's circle fails preflight: {e}"),
    };
    let config = ControlConfig::new(period);
    let start = Tracker::new(TrackerKind::FeedForward, plan.start);
    // Fail loudly before timing anything if a tick of the circle errs.
    let mut tracker = start.clone();
    loop {
        match tracker.step(&robot, &motion, &config) {
            Ok(c) if c.done => break,
            Ok(_) => {}
            Err(e) => panic!("{name}: a control tick fails: {e}"),
        }
    }
    let mut tracker = start.clone();
    move || {
        let c = tracker.step(black_box(&robot), black_box(&motion), &config);
        let done = matches!(c, Ok(ref c) if c.done);
        if done {
            tracker = start.clone();
        }
        black_box(c).is_ok()
    }
}

// ---- k's side.

/// k's serial chain from the base to the `tool` frame, with the benchmark's inputs in its
/// nalgebra, checked against ours before anything is timed.
struct KArm {
    arm: k::SerialChain<f64>,
    xi: kna::DVector<f64>,
    target: kna::Isometry3<f64>,
    solver: k::JacobianIkSolver<f64>,
    constraints: k::Constraints,
}

/// k's 6xN Jacobian as ours (same rows, same frame: see the module docs).
fn from_k_jacobian(kj: &kna::DMatrix<f64>) -> Jacobian<f64> {
    assert_eq!(kj.shape(), (6, 5), "k's Jacobian of the tool chain");
    Jacobian::from_fn(|r, c| kj[(r, c)])
}

fn k_pose_error(pose: &Pose<f64>, kp: &kna::Isometry3<f64>) -> f64 {
    let kr = kp.rotation.to_rotation_matrix();
    let mut worst: f64 = 0.0;
    for r in 0..3 {
        worst = worst.max((pose.translation[r] - kp.translation.vector[r]).abs());
        for c in 0..3 {
            worst = worst.max((pose.rotation[(r, c)] - kr[(r, c)]).abs());
        }
    }
    worst
}

impl KArm {
    fn new() -> Self {
        let chain = match k::Chain::<f64>::from_urdf_file(URDF) {
            Ok(c) => c,
            Err(e) => panic!("k cannot read {URDF}: {e}"),
        };
        let Some(tool) = chain.find("tool_joint") else {
            panic!("k's chain of {URDF} has no `tool_joint`");
        };
        let arm = k::SerialChain::from_end(tool);
        let names: Vec<String> = arm.iter_joints().map(|j| j.name.clone()).collect();
        assert_eq!(
            names,
            ["joint1", "joint2", "joint3", "joint4", "joint5"],
            "k's movable joints from the base to the tool"
        );
        if let Err(e) = arm.set_joint_positions(&Q) {
            panic!("k refuses the benchmark q {Q:?}: {e}");
        }

        let robot = exact_f64_robot();
        let q = joints::<f64>(&Q);
        let qdot = joints::<f64>(&QDOT);

        // The same tool frame: k's end transform is our DH frame 5.
        let target = arm.end_transform();
        let pose = tool_pose(&robot, &q);
        let pose_diff = k_pose_error(&pose, &target);
        if pose_diff > AGREE {
            panic!(
                "k's tool pose differs from ours by {pose_diff:.3e} (limit {AGREE:.0e}) at q = {Q:?}:\n\
                 k {target}\nours R {} p {}",
                pose.rotation, pose.translation
            );
        }

        // The same Jacobian: k's columns are (a_i x (p_tool - p_i), a_i) in the base frame,
        // which is ours (v of the tool point, then omega, in frame 0).
        let ours = jacobian(&robot, &q);
        let theirs = from_k_jacobian(&k::jacobian(&arm));
        let jac_diff = (theirs - ours).amax();
        if jac_diff > AGREE {
            panic!(
                "k's Jacobian differs from ours by {jac_diff:.3e} (limit {AGREE:.0e}) at q = {Q:?}:\n\
                 k {theirs}\nours {ours}"
            );
        }

        // The same solve: both recover the joint rates the twist was made from.
        let xi_ours = forward(&ours, &qdot);
        let xi = kna::DVector::from_iterator(6, xi_ours.iter().copied());
        let k_qdot = match k::jacobian(&arm).svd(true, true).solve(&xi, 1e-4) {
            Ok(v) => v,
            Err(e) => panic!("k's SVD solve fails at q = {Q:?}: {e}"),
        };
        let mut ws = Workspace::new();
        let ours_qdot = match twist::solve(&ours, &xi_ours, &SolverConfig::damped(), &mut ws) {
            Ok(s) => s.qdot,
            Err(e) => panic!("our f64 solve fails at q = {Q:?}: {e}"),
        };
        for i in 0..5 {
            let (a, b) = (k_qdot[i], ours_qdot[i]);
            if (a - QDOT[i]).abs() > AGREE || (b - QDOT[i]).abs() > AGREE {
                panic!(
                    "joint {}: k's SVD solve gives {a}, ours {b}, the twist was made from {} \
                     (limit {AGREE:.0e})",
                    i + 1,
                    QDOT[i]
                );
            }
        }

        // One iteration of k's IK: a full Newton step (multiplier 1), tolerances that accept
        // whatever one iteration reaches so that k keeps its result (the timed closure puts
        // the start back before each call).
        let solver = k::JacobianIkSolver::new(f64::MAX, f64::MAX, 1.0, 1);
        let constraints = k::Constraints {
            rotation_x: false,
            ..k::Constraints::default()
        };
        let karm = KArm {
            arm,
            xi,
            target,
            solver,
            constraints,
        };
        let before = karm.start_error();
        if let Err(e) = karm.ik_iteration() {
            panic!("one iteration of k's IK fails from {Q_START:?}: {e}");
        }
        let after = k_pose_error(&pose, &karm.arm.end_transform());
        if after > before / 10.0 {
            panic!(
                "one iteration of k's IK from {Q_START:?} leaves the pose {after:.3e} from the \
                 target (start {before:.3e}): it is not converging on our IK problem"
            );
        }
        // Iterated to convergence, k's solver lands on the benchmark q: the problem it
        // iterates on is the one our analytic IK solves exactly.
        karm.arm.set_joint_positions_unchecked(&Q_START);
        let full = k::JacobianIkSolver::new(1e-12, 1e-12, 1.0, 20);
        if let Err(e) = full.solve_with_constraints(&karm.arm, &karm.target, &karm.constraints) {
            panic!("k's IK does not converge from {Q_START:?}: {e}");
        }
        for (i, (a, b)) in karm.arm.joint_positions().iter().zip(Q).enumerate() {
            if (a - b).abs() > 1e-9 {
                panic!(
                    "k's converged IK gives joint {} = {a}, the target pose is at {b}",
                    i + 1
                );
            }
        }
        karm
    }

    fn start_error(&self) -> f64 {
        self.arm.set_joint_positions_unchecked(&Q_START);
        let pose = tool_pose(&exact_f64_robot(), &joints::<f64>(&Q));
        k_pose_error(&pose, &self.arm.end_transform())
    }

    fn ik_iteration(&self) -> Result<(), k::Error> {
        self.arm.set_joint_positions_unchecked(black_box(&Q_START));
        self.solver
            .solve_with_constraints(&self.arm, black_box(&self.target), &self.constraints)
    }

    fn jac_call(&self) -> impl FnMut() -> kna::DMatrix<f64> + '_ {
        move || {
            self.arm.set_joint_positions_unchecked(black_box(&Q));
            k::jacobian(&self.arm)
        }
    }

    fn jac_solve_call(&self) -> impl FnMut() -> Result<kna::DVector<f64>, &'static str> + '_ {
        move || {
            self.arm.set_joint_positions_unchecked(black_box(&Q));
            let j = k::jacobian(&self.arm);
            j.svd(true, true).solve(black_box(&self.xi), 1e-4)
        }
    }

    fn ik_call(&self) -> impl FnMut() -> Result<(), k::Error> + '_ {
        move || self.ik_iteration()
    }
}

// ---- Criterion groups.

fn bench<O>(group: &mut BenchmarkGroup<'_, WallTime>, name: &str, mut f: impl FnMut() -> O) {
    group.bench_function(name, |b| b.iter(&mut f));
}

fn scalars(c: &mut Criterion) {
    let (r32, r64, rfx) = (
        Robot::<f32>::lynx(),
        Robot::<f64>::lynx(),
        Robot::<Fixed>::lynx(),
    );

    let mut g = c.benchmark_group("jacobian");
    bench(&mut g, "f32", jac_call(r32));
    bench(&mut g, "f64", jac_call(r64));
    bench(&mut g, FIXED_NAME, jac_call(rfx));
    g.finish();

    let mut g = c.benchmark_group("jacobian_dls");
    bench(&mut g, "f32", jac_dls_call(r32, "f32"));
    bench(&mut g, "f64", jac_dls_call(r64, "f64"));
    bench(&mut g, FIXED_NAME, jac_dls_call(rfx, FIXED_NAME));
    g.finish();

    let mut g = c.benchmark_group("position_ik");
    bench(&mut g, "f32", ik_call(r32, "f32"));
    bench(&mut g, "f64", ik_call(r64, "f64"));
    bench(&mut g, FIXED_NAME, ik_call(rfx, FIXED_NAME));
    g.finish();

    let mut g = c.benchmark_group("fk");
    bench(&mut g, "f32", fk_call(r32));
    bench(&mut g, "f64", fk_call(r64));
    bench(&mut g, FIXED_NAME, fk_call(rfx));
    g.finish();

    let mut g = c.benchmark_group("control_tick");
    bench(&mut g, "f32", tick_call(r32, "f32"));
    bench(&mut g, "f64", tick_call(r64, "f64"));
    bench(&mut g, FIXED_NAME, tick_call(rfx, FIXED_NAME));
    g.finish();
}

fn versus_k(c: &mut Criterion) {
    let karm = KArm::new();
    let (r32, r64) = (Robot::<f32>::lynx(), exact_f64_robot());

    let mut g = c.benchmark_group("versus_k_jacobian");
    bench(&mut g, "ours_f32", jac_call(r32));
    bench(&mut g, "ours_f64", jac_call(r64));
    bench(&mut g, "k_f64", karm.jac_call());
    g.finish();

    let mut g = c.benchmark_group("versus_k_jacobian_solve");
    bench(&mut g, "ours_dls_f32", jac_dls_call(r32, "f32"));
    bench(&mut g, "ours_dls_f64", jac_dls_call(r64, "f64"));
    bench(&mut g, "k_svd_pinv_f64", karm.jac_solve_call());
    g.finish();

    let mut g = c.benchmark_group("versus_k_ik");
    bench(&mut g, "ours_analytic_f32", ik_call(r32, "f32"));
    bench(&mut g, "ours_analytic_f64", ik_call(r64, "f64"));
    bench(&mut g, "k_one_iteration_f64", karm.ik_call());
    g.finish();
}

// ---- The ratio table.

const BATCHES: usize = 30;
const CALLS: usize = 10_000;

/// A timed batch: `CALLS` calls of `f`, returning the mean per call (ns). The batch, not
/// the call, is the unit of dynamic dispatch, so the call loop stays monomorphic.
fn batch<'a, O>(mut f: impl FnMut() -> O + 'a) -> Box<dyn FnMut() -> f64 + 'a> {
    Box::new(move || {
        let t = Instant::now();
        for _ in 0..CALLS {
            black_box(f());
        }
        t.elapsed().as_secs_f64() * 1e9 / CALLS as f64
    })
}

/// Best-of-`BATCHES` mean time per call (ns) of each entry, after one warm-up batch each.
/// The entries of a row take turns batch by batch, so a burst of load on the shared machine
/// hits all of them alike rather than whichever happened to be running.
fn best_interleaved<const N: usize>(mut batches: [Box<dyn FnMut() -> f64 + '_>; N]) -> [f64; N] {
    for b in batches.iter_mut() {
        b();
    }
    let mut best = [f64::INFINITY; N];
    for _ in 0..BATCHES {
        for (b, m) in batches.iter_mut().zip(best.iter_mut()) {
            *m = m.min(b());
        }
    }
    best
}

/// One row: ours in f32, f64, fixed point and k's counterpart (if any), in ns per call.
struct Row {
    name: &'static str,
    f32: f64,
    f64: f64,
    fixed: f64,
    k: Option<f64>,
}

impl Row {
    fn with_k(name: &'static str, [f32, f64, fixed, k]: [f64; 4]) -> Self {
        Row {
            name,
            f32,
            f64,
            fixed,
            k: Some(k),
        }
    }
}

fn ns(x: f64) -> String {
    if x >= 10_000.0 {
        format!("{:.1} us", x / 1000.0)
    } else {
        format!("{x:.0} ns")
    }
}

fn ratio_table() {
    let karm = KArm::new();
    let (r32, r64, rfx) = (
        Robot::<f32>::lynx(),
        exact_f64_robot(),
        Robot::<Fixed>::lynx(),
    );
    let [t32, t64, tfx] = best_interleaved([
        batch(tick_call(r32, "f32")),
        batch(tick_call(r64, "f64")),
        batch(tick_call(rfx, FIXED_NAME)),
    ]);
    let rows = [
        Row::with_k(
            "Jacobian",
            best_interleaved([
                batch(jac_call(r32)),
                batch(jac_call(r64)),
                batch(jac_call(rfx)),
                batch(karm.jac_call()),
            ]),
        ),
        Row::with_k(
            "Jacobian + solve (ours DLS, k SVD pinv)",
            best_interleaved([
                batch(jac_dls_call(r32, "f32")),
                batch(jac_dls_call(r64, "f64")),
                batch(jac_dls_call(rfx, FIXED_NAME)),
                batch(karm.jac_solve_call()),
            ]),
        ),
        Row::with_k(
            "IK (ours analytic, k one iteration)",
            best_interleaved([
                batch(ik_call(r32, "f32")),
                batch(ik_call(r64, "f64")),
                batch(ik_call(rfx, FIXED_NAME)),
                batch(karm.ik_call()),
            ]),
        ),
        Row {
            name: "control tick (no k counterpart)",
            f32: t32,
            f64: t64,
            fixed: tfx,
            k: None,
        },
    ];

    println!();
    println!(
        "Ratio table: best of {BATCHES} batches of {CALLS} calls, mean per call, same run, same q."
    );
    println!();
    println!(
        "| operation | ours f32 | ours f64 | ours {FIXED_NAME} | k f64 | k / ours f32 | k / ours f64 |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for r in &rows {
        let (k, k32, k64) = match r.k {
            Some(k) => (
                ns(k),
                format!("{:.1}x", k / r.f32),
                format!("{:.1}x", k / r.f64),
            ),
            None => ("-".into(), "-".into(), "-".into()),
        };
        println!(
            "| {} | {} | {} | {} | {k} | {k32} | {k64} |",
            r.name,
            ns(r.f32),
            ns(r.f64),
            ns(r.fixed),
        );
    }
    let solve = &rows[1];
    let k_solve = solve.k.unwrap_or(f64::NAN);
    let fast = solve.f32 < 150.0;
    let ratio = k_solve / solve.f32;
    let verdict = |met: bool| if met { "met" } else { "MISSED" };
    println!();
    println!(
        "Targets: f32 Jacobian + DLS {} < 150 ns: {}; k / ours f32 = {ratio:.1}x >= 10x: {} \
         (same scalar, f64: {:.1}x).",
        ns(solve.f32),
        verdict(fast),
        verdict(ratio >= 10.0),
        k_solve / solve.f64,
    );
}

criterion_group! {
    name = benches;
    // Short windows: the whole bench runs in about a minute and a half on a shared 2-core machine,
    // and these sub-microsecond calls settle within them.
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = scalars, versus_k
}

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    // `cargo bench` passes `--bench`; without it (`cargo test --benches`), or with `--test`
    // or `--list`, criterion only checks or lists the functions, and the table is not timed.
    let args: Vec<String> = std::env::args().collect();
    let has = |flag: &str| args.iter().any(|a| a == flag);
    if has("--bench") && !has("--test") && !has("--list") {
        ratio_table();
    }
}
