//! Cost of one control period's kinematics in each scalar the firmware supports.
//!
//! Groups put f32, f64 and I16F16 side by side: forward kinematics, the Jacobian, the
//! Jacobian followed by the damped least-squares solve (the resolved-rate loop's work per
//! period, with the workspace kept warm across iterations as the loop keeps it), and the
//! analytic position IK (the feed-forward path), and one whole control tick of the
//! feed-forward tracker along the seed's circle. Inputs are converted to the scalar once,
//! outside the timed closure, as the firmware does with its constants.
//!
//! `cargo bench -p lynx-firmware --bench kinematics` (about a minute).

use std::hint::black_box;
use std::time::Duration;

use criterion::{
    BenchmarkGroup, Criterion, criterion_group, criterion_main, measurement::WallTime,
};
use lynx_firmware::control::{ControlConfig, Tracker, TrackerKind};
use lynx_firmware::fk::tool_pose;
use lynx_firmware::ik::{self, IkConfig};
use lynx_firmware::jacobian::{Twist, jacobian};
use lynx_firmware::motion::{MotionSpec, Orientation};
use lynx_firmware::preflight::{self, PreflightConfig};
use lynx_firmware::robot::{Joints, Robot};
use lynx_firmware::scalar::{Fixed, Real, from_f64};
use lynx_firmware::trajectory::Motion;
use lynx_firmware::twist::{self, SolverConfig, Workspace, forward};

/// A mid-workspace configuration, well inside the limits and away from both singularities
/// (every branch of the IK is then a regular one).
const Q: [f64; 5] = [0.3, 0.4, -0.6, 0.5, 0.2];
/// Joint rates whose image under J is the benchmarked twist: feasible by construction, so
/// the solve takes its ordinary path (no infeasibility, no damping).
const QDOT: [f64; 5] = [0.2, -0.3, 0.4, 0.1, -0.5];

fn joints<T: Real>(v: &[f64; 5]) -> Joints<T> {
    Joints::from_fn(|i, _| from_f64(v[i]))
}

fn fk<T: Real>(group: &mut BenchmarkGroup<'_, WallTime>, name: &str) {
    let robot = Robot::<T>::lynx();
    let q = joints::<T>(&Q);
    group.bench_function(name, |b| {
        b.iter(|| tool_pose(black_box(&robot), black_box(&q)))
    });
}

fn jac<T: Real>(group: &mut BenchmarkGroup<'_, WallTime>, name: &str) {
    let robot = Robot::<T>::lynx();
    let q = joints::<T>(&Q);
    group.bench_function(name, |b| {
        b.iter(|| jacobian(black_box(&robot), black_box(&q)))
    });
}

fn jac_dls<T: Real>(group: &mut BenchmarkGroup<'_, WallTime>, name: &str) {
    let robot = Robot::<T>::lynx();
    let q = joints::<T>(&Q);
    let xi: Twist<T> = forward(&jacobian(&robot, &q), &joints::<T>(&QDOT));
    let config = SolverConfig::<T>::damped();
    let mut ws = Workspace::<T>::new();
    // Fail loudly before timing anything if the scalar cannot solve this twist.
    if let Err(e) = twist::solve(&jacobian(&robot, &q), &xi, &config, &mut ws) {
        panic!("{name}: the benchmarked twist does not solve: {e}");
    }
    group.bench_function(name, |b| {
        b.iter(|| {
            let j = jacobian(black_box(&robot), black_box(&q));
            twist::solve(&j, black_box(&xi), &config, &mut ws)
        })
    });
}

fn position_ik<T: Real>(group: &mut BenchmarkGroup<'_, WallTime>, name: &str) {
    let robot = Robot::<T>::lynx();
    let pose = tool_pose(&robot, &joints::<T>(&Q));
    let config = IkConfig::<T>::default();
    match ik::solve(&robot, &pose, &config) {
        Ok(s) if !s.branches.is_empty() => {}
        Ok(_) => panic!("{name}: the benchmarked pose has no branch"),
        Err(e) => panic!("{name}: the benchmarked pose does not solve: {e}"),
    }
    group.bench_function(name, |b| {
        b.iter(|| ik::solve(black_box(&robot), black_box(&pose), &config))
    });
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
fn control_tick<T: Real>(group: &mut BenchmarkGroup<'_, WallTime>, name: &str) {
    let robot = Robot::<T>::lynx();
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
    let mut tracker = start;
    loop {
        match tracker.step(&robot, &motion, &config) {
            Ok(c) if c.done => break,
            Ok(_) => {}
            Err(e) => panic!("{name}: a control tick fails: {e}"),
        }
    }
    let mut tracker = start;
    group.bench_function(name, |b| {
        b.iter(|| {
            let c = tracker.step(black_box(&robot), black_box(&motion), &config);
            if matches!(c, Ok(ref c) if c.done) {
                tracker = start;
            }
            c
        })
    });
}

type Entry = fn(&mut BenchmarkGroup<'_, WallTime>, &str);

fn kinematics(c: &mut Criterion) {
    let groups: [(&str, [Entry; 3]); 5] = [
        ("jacobian", [jac::<f32>, jac::<f64>, jac::<Fixed>]),
        (
            "jacobian_dls",
            [jac_dls::<f32>, jac_dls::<f64>, jac_dls::<Fixed>],
        ),
        (
            "position_ik",
            [position_ik::<f32>, position_ik::<f64>, position_ik::<Fixed>],
        ),
        ("fk", [fk::<f32>, fk::<f64>, fk::<Fixed>]),
        (
            "control_tick",
            [
                control_tick::<f32>,
                control_tick::<f64>,
                control_tick::<Fixed>,
            ],
        ),
    ];
    for (group_name, entries) in groups {
        let mut group = c.benchmark_group(group_name);
        for (entry, scalar) in entries.iter().zip(["f32", "f64", "i16f16"]) {
            entry(&mut group, scalar);
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    // Short windows: the whole bench runs in about a minute on a shared 2-core machine,
    // and these sub-microsecond calls settle within them.
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = kinematics
}
criterion_main!(benches);
