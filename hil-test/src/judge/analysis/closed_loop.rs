//! Seed 4.4, Figures 3 and 4: every joint at one constant rate. The run stops at the first
//! joint limit (Figure 3); with the limits ignored the tool would trace a closed loop in
//! 2 pi / rate (Figure 4). Judged on the run's own samples: every measured tool point must
//! lie on that loop, sampled from the URDF's kinematics, within the scenario's position
//! tolerance, and the run must stop where the first joint meets its limit.

use lynx_plant::ArmModel;

use super::{Metrics, Paths};
use crate::judge::Verdict;
use crate::judge::reference::{Reference, distance};
use crate::lockstep::RunLog;
use crate::scenario::Scenario;

/// Points of the drawn loop.
const LOOP_POINTS: usize = 2000;

/// The loop's figures and the checks.
#[allow(
    clippy::too_many_arguments,
    reason = "the judge's state, passed down once"
)]
pub fn analyse(
    s: &Scenario,
    log: &RunLog,
    refs: &[Option<Reference>],
    model: &ArmModel,
    rate: f64,
    metrics: &mut Metrics,
    paths: &mut Paths,
    v: &mut Verdict,
) {
    let q0 = log.motion_starts.first().copied().unwrap_or(s.plant.start);
    let period = std::f64::consts::TAU / rate.abs().max(1e-6);
    let curve: Vec<[f64; 3]> = (0..=LOOP_POINTS)
        .map(|k| {
            let t = period * k as f64 / LOOP_POINTS as f64;
            model.tool_pose(&q0.map(|q| q + rate * t)).translation
        })
        .collect();
    let off_loop = log
        .samples
        .iter()
        .filter(|x| x.state.in_motion())
        .map(|x| {
            curve
                .iter()
                .map(|c| distance(c, &x.tool_measured))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    metrics.insert("closed_loop_period_s".into(), period);
    metrics.insert("closed_loop_max_distance_m".into(), off_loop);
    paths.insert(
        format!("limits ignored, {rate} rad/s on every joint (URDF kinematics)"),
        curve,
    );
    let tol = s.tolerances.position_max;
    v.check(off_loop <= tol, || {
        format!(
            "the measured tool path leaves the constant-rate loop by {:.2} mm, over the {:.2} mm tolerance",
            off_loop * 1e3,
            tol * 1e3
        )
    });
    // Where the run stopped: the first joint at its limit, against the reference's end.
    let (Some(Some(reference)), Some(last)) = (
        refs.first(),
        log.samples.iter().rev().find(|x| x.state.done()),
    ) else {
        v.check(false, || "the constant-rate motion never ended".to_string());
        return;
    };
    let limits = model.limits();
    let (j, d) = (0..5)
        .map(|i| {
            let q = last.q_cmd[i];
            (
                i,
                (q - limits.upper[i]).abs().min((q - limits.lower[i]).abs()),
            )
        })
        .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b });
    metrics.insert("stop_joint".into(), (j + 1) as f64);
    metrics.insert("stop_joint_distance_to_limit_rad".into(), d);
    metrics.insert("stop_time_s".into(), last.motion_t);
    let expected_stop = reference.duration();
    v.check((last.motion_t - expected_stop).abs() <= log.period, || {
        format!(
            "the motion stopped at {:.3} s, not at {:.3} s where the first joint meets its limit",
            last.motion_t, expected_stop
        )
    });
}
