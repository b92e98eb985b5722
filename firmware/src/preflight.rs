//! Preflight: before the arm moves, the whole motion is sampled at the control period and
//! checked: reachability (IK), orientation feasibility, joint limits with a margin, speed
//! limits, distance from singularities, and keep-out zones (a floor and boxes, in frame 0).
//! The first violation is reported precisely as a [`PreflightFailure`]: which check, at what
//! time, which joint or point, the value and the limit.
//!
//! The joint path found here (IK branch chosen for continuity from the arm's current
//! configuration) is the one the trackers then follow.

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra vectors indexed by constants or by loops over their own dimensions: cannot panic"
)]

use nalgebra::Vector3;

use crate::fk::{Pose, joint_origins};
use crate::ik::{IkConfig, IkError, solve as ik_solve};
use crate::jacobian::jacobian;
use crate::link::{Aabb, Check, KeepOut, PreflightFailure};
use crate::robot::{JOINTS, Joints, Robot};
use crate::sag::Sag;
use crate::scalar::{Real, from_f32, from_f64, to_f32};
use crate::trajectory::{Motion, Sample, Trajectory, TrajectoryError};
use crate::twist::{SolverConfig, Workspace, solve as twist_solve};

/// What preflight enforces.
#[derive(Debug, Clone, PartialEq)]
pub struct PreflightConfig<T: Real> {
    /// Sampling period (s): the control period.
    pub period: T,
    /// Joints must stay this far inside their limits (rad).
    pub limit_margin: T,
    /// Time scale the motion will run at, in (0, 1]: joint rates are checked at this scale.
    pub speed_scale: T,
    /// How much the tracker may stretch time to keep the speed limits (1 = not at all:
    /// the motion must keep its schedule; 1 / the tracker's slowest time scale when the
    /// motion may slow down).
    pub max_time_stretch: T,
    /// Smallest singular value of J allowed along Cartesian motions (0 disables the check).
    pub min_sigma: T,
    /// Keep-out zones, frame 0 (m).
    pub keep_out: KeepOut,
    /// Points on the links must keep at least this clearance to the keep-out zones (m): the
    /// links are checked as their centre lines, so this stands for their half width.
    pub clearance: T,
    /// IK tolerances.
    pub ik: IkConfig<T>,
    /// The servos' load model: with it, every sample's gravity torques must stay within the
    /// servos' stall torques.
    pub sag: Option<Sag<T>>,
}

impl<T: Real> Default for PreflightConfig<T> {
    fn default() -> Self {
        PreflightConfig {
            period: from_f64(0.02),
            limit_margin: T::zero(),
            speed_scale: T::one(),
            max_time_stretch: T::one(),
            min_sigma: T::zero(),
            keep_out: KeepOut::default(),
            clearance: from_f64(0.02),
            ik: IkConfig::default(),
            sag: None,
        }
    }
}

/// What a passed preflight found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan<T: Real> {
    /// Joint angles at t = 0 (the arm must be brought there first).
    pub start: Joints<T>,
    /// Joint angles at the end.
    pub end: Joints<T>,
    /// Samples checked.
    pub samples: u32,
    /// Largest joint rate over its limit at the planned schedule, as a fraction (> 1 only
    /// when the motion may slow down: the tracker then stretches time by this much).
    pub peak_speed_ratio: T,
    /// Smallest singular value met (Cartesian motions; `None` for joint-space motions).
    pub min_sigma: Option<T>,
    /// Smallest clearance of the checked points to the keep-out zones (m); `None` without zones.
    pub min_clearance: Option<T>,
}

fn failure(check: Check, t: f32) -> PreflightFailure {
    PreflightFailure {
        check,
        t,
        joint: None,
        point: None,
        value: 0.0,
        limit: 0.0,
    }
}

/// The preflight failure for a motion whose parameters or samples are invalid.
pub fn parameters_failure(e: &TrajectoryError, t: f32) -> PreflightFailure {
    let mut f = failure(Check::Parameters, t);
    match *e {
        TrajectoryError::OutOfRange { value, limit, .. } => {
            f.value = value;
            f.limit = limit;
        }
        TrajectoryError::OnBaseAxis { t, distance } => {
            f.t = t;
            f.value = distance;
            f.limit = crate::trajectory::MIN_AXIS_DISTANCE as f32;
        }
        TrajectoryError::Orientation(crate::orientation::OrientationError::PitchSingular {
            phi,
            limit,
        }) => {
            f.check = Check::OrientationInfeasible;
            f.value = phi;
            f.limit = limit;
        }
        TrajectoryError::NotOrthonormal { deviation } => {
            f.value = deviation;
            f.limit = 1e-3;
        }
        TrajectoryError::TooFewWaypoints { count } => {
            f.value = count as f32;
            f.limit = 2.0;
        }
        TrajectoryError::NotFinite { .. } => {
            f.value = f32::NAN;
        }
    }
    f
}

fn ik_failure(e: &IkError, t: f32, point: [f32; 3]) -> PreflightFailure {
    let mut f = failure(Check::Reachability, t);
    f.point = Some(point);
    match *e {
        IkError::Unreachable { distance } => {
            f.value = distance;
        }
        IkError::OrientationInfeasible { angle, limit } => {
            f.check = Check::OrientationInfeasible;
            f.value = angle;
            f.limit = limit;
        }
        IkError::OutsideLimits(v) => {
            f.check = Check::JointLimit;
            f.joint = Some(v.joint as u8);
            f.value = v.value;
            f.limit = v.limit;
        }
        IkError::NotFinite { .. } | IkError::NotARotation { .. } => {
            f.check = Check::Parameters;
            f.value = f32::NAN;
        }
    }
    f
}

/// Signed distance from `p` to a box (negative inside).
fn box_clearance<T: Real>(p: &Vector3<T>, b: &Aabb) -> T {
    let mut outside = T::zero();
    let mut inside = from_f64::<T>(-1e3);
    for i in 0..3 {
        let lo: T = from_f32(b.min.get(i).copied().unwrap_or(0.0));
        let hi: T = from_f32(b.max.get(i).copied().unwrap_or(0.0));
        let d = (lo - p[i]).max(p[i] - hi);
        if d > T::zero() {
            outside += d * d;
        }
        inside = inside.max(d);
    }
    if outside > T::zero() {
        crate::scalar::sqrt(outside)
    } else {
        inside
    }
}

/// Smallest clearance of the arm's centre lines at `q` to the keep-out zones, with the
/// point where it occurs.
pub fn keep_out_clearance<T: Real>(
    robot: &Robot<T>,
    q: &Joints<T>,
    keep_out: &KeepOut,
) -> Option<(T, Vector3<T>)> {
    if keep_out.floor_z.is_none() && keep_out.boxes.is_empty() {
        return None;
    }
    let o = joint_origins(robot, q);
    let chain = [o.shoulder, o.elbow, o.wrist, o.tool];
    let mut best: Option<(T, Vector3<T>)> = None;
    let quarter: T = from_f64(0.25);
    for pair in chain.windows(2) {
        let (Some(a), Some(b)) = (pair.first(), pair.get(1)) else {
            continue;
        };
        for k in 1..=4 {
            let p = a + (b - a) * (quarter * from_f32::<T>(k as f32));
            let mut c = from_f64::<T>(1e3);
            if let Some(z) = keep_out.floor_z {
                c = c.min(p[2] - from_f32::<T>(z));
            }
            for bx in keep_out.boxes.iter() {
                c = c.min(box_clearance(&p, bx));
            }
            if best.is_none_or(|(bc, _)| c < bc) {
                best = Some((c, p));
            }
        }
    }
    best
}

fn point_f32<T: Real>(p: &Vector3<T>) -> [f32; 3] {
    [to_f32(p[0]), to_f32(p[1]), to_f32(p[2])]
}

/// The joint angles of a sample: IK for Cartesian samples (the branch nearest `previous`).
pub fn joints_of<T: Real>(
    robot: &Robot<T>,
    sample: &Sample<T>,
    previous: &Joints<T>,
    ik: &IkConfig<T>,
) -> Result<Joints<T>, IkError> {
    match sample {
        Sample::Joint(j) => Ok(j.q),
        Sample::Cartesian(c) => {
            let pose = Pose {
                rotation: c.rotation,
                translation: c.position,
            };
            let sol = ik_solve(robot, &pose, ik)?;
            Ok(sol.nearest_within_limits(previous)?.q)
        }
    }
}

/// Runs every check over `motion`, starting from the arm at `current`.
// Once per motion: inlined into `Firmware::poll`, its copies of the kinematics took 12.7 KB
// of the M0 image, and the tick paid for the larger function too.
#[inline(never)]
pub fn run<T: Real>(
    robot: &Robot<T>,
    motion: &Motion<T>,
    current: &Joints<T>,
    config: &PreflightConfig<T>,
) -> Result<Plan<T>, PreflightFailure> {
    let duration = motion.duration();
    let period = config.period;
    // A bounded count: the motion's duration is validated (<= 600 s) and the period >= 5 ms.
    let steps_f = duration.ratio(period).ceil();
    let steps = to_f32(steps_f).clamp(0.0, 1.0e6) as u32;
    let mut previous = *current;
    let mut start = *current;
    let mut peak = T::zero();
    let mut min_sigma: Option<T> = None;
    let mut min_clearance: Option<T> = None;
    let mut ws = Workspace::new();
    let solver = SolverConfig {
        iterations: 4,
        ..SolverConfig::damped()
    };
    let step_joint_limit = motion.is_step();
    let mut prev_t = T::zero();
    for k in 0..=steps {
        let t = (period * from_f32::<T>(k as f32)).min(duration);
        let tf = to_f32(t);
        let sample = motion.sample(t).map_err(|e| parameters_failure(&e, tf))?;
        let point = match &sample {
            Sample::Cartesian(c) => point_f32(&c.position),
            Sample::Joint(_) => [0.0; 3],
        };
        let q = joints_of(robot, &sample, &previous, &config.ik)
            .map_err(|e| ik_failure(&e, tf, point))?;
        // Joint limits with the margin.
        for i in 0..JOINTS {
            let lo = robot.lower[i] + config.limit_margin;
            let hi = robot.upper[i] - config.limit_margin;
            let bad = if q[i] < lo {
                Some(lo)
            } else if q[i] > hi {
                Some(hi)
            } else {
                None
            };
            if let Some(limit) = bad {
                return Err(PreflightFailure {
                    check: Check::JointLimit,
                    t: tf,
                    joint: Some(i as u8),
                    point: None,
                    value: to_f32(q[i]),
                    limit: to_f32(limit),
                });
            }
        }
        if let Some(o) = config.sag.as_ref().and_then(|s| s.overload(robot, &q)) {
            return Err(PreflightFailure {
                check: Check::Load,
                t: tf,
                joint: Some(o.joint as u8),
                point: None,
                value: to_f32(o.torque),
                limit: to_f32(o.limit),
            });
        }
        if k == 0 {
            start = q;
        } else if !step_joint_limit {
            // Joint rates at the scale the motion will run at.
            let dt = t - prev_t;
            if dt > T::zero() {
                for i in 0..JOINTS {
                    let rate = (q[i] - previous[i]).abs().quotient(dt) * config.speed_scale;
                    let ratio = rate.quotient(robot.max_speed[i]);
                    if ratio > peak {
                        peak = ratio;
                    }
                    // A rate exactly at the limit passes (the seed's roll of 5 rad/s on a
                    // 5 rad/s joint): 0.1 % is left for rounding.
                    if ratio > config.max_time_stretch * from_f64::<T>(1.001) {
                        return Err(PreflightFailure {
                            check: Check::SpeedLimit,
                            t: tf,
                            joint: Some(i as u8),
                            point: None,
                            value: to_f32(rate),
                            limit: to_f32(robot.max_speed[i] * config.max_time_stretch),
                        });
                    }
                }
            }
        }
        if let Sample::Cartesian(c) = &sample {
            let j = jacobian(robot, &q);
            let xi =
                crate::jacobian::Twist::from_fn(
                    |r, _| if r < 3 { c.velocity[r] } else { c.omega[r - 3] },
                );
            if let Ok(s) = twist_solve(&j, &xi, &solver, &mut ws) {
                min_sigma = Some(min_sigma.map_or(s.sigma_min, |m: T| m.min(s.sigma_min)));
                if config.min_sigma > T::zero() && s.sigma_min < config.min_sigma {
                    return Err(PreflightFailure {
                        check: Check::Singularity,
                        t: tf,
                        joint: None,
                        point: Some(point),
                        value: to_f32(s.sigma_min),
                        limit: to_f32(config.min_sigma),
                    });
                }
            }
        }
        if let Some((c, p)) = keep_out_clearance(robot, &q, &config.keep_out) {
            min_clearance = Some(min_clearance.map_or(c, |m: T| m.min(c)));
            if c < config.clearance {
                return Err(PreflightFailure {
                    check: Check::KeepOut,
                    t: tf,
                    joint: None,
                    point: Some(point_f32(&p)),
                    value: to_f32(c),
                    limit: to_f32(config.clearance),
                });
            }
        }
        previous = q;
        prev_t = t;
    }
    Ok(Plan {
        start,
        end: previous,
        samples: steps + 1,
        peak_speed_ratio: peak,
        min_sigma,
        min_clearance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{MotionSpec, Orientation};
    use crate::trajectory::tests_support::{seed_circle, seed_line, seed_orientation_circle};

    fn plan(
        spec: &MotionSpec,
        config: &PreflightConfig<f64>,
    ) -> Result<Plan<f64>, PreflightFailure> {
        let r = Robot::<f64>::lynx();
        let m = Motion::new(spec, &r, &Joints::zeros()).unwrap();
        run(&r, &m, &Joints::zeros(), config)
    }

    #[test]
    fn seed_line_and_circle_from_the_shoulder_pass() {
        let p = plan(&seed_line(0.0762), &PreflightConfig::default()).unwrap();
        assert_eq!(p.samples, 51);
        assert!(p.peak_speed_ratio < 1.0);
        plan(&seed_circle(0.0762), &PreflightConfig::default()).unwrap();
    }

    #[test]
    fn seed_orientation_circle_is_rejected_for_q5_at_0_30_s() {
        let f = plan(&seed_orientation_circle(), &PreflightConfig::default()).unwrap_err();
        assert_eq!(f.check, Check::JointLimit, "{f}");
        assert_eq!(f.joint, Some(4));
        assert!((f.t - 0.30).abs() <= 0.02 + 1e-6, "t = {}", f.t);
        assert!((f.limit - 1.5).abs() < 1e-6);
        assert!(f.value > 1.5);
    }

    #[test]
    fn seed_line_with_z_from_the_base_is_rejected_for_q2() {
        // z as written (from the base): the start is 100 mm below the base plane.
        let f = plan(&seed_line(0.0), &PreflightConfig::default()).unwrap_err();
        assert_eq!(f.check, Check::JointLimit, "{f}");
        assert_eq!(f.joint, Some(1), "{f}");
        assert!(f.value > 1.4);
    }

    #[test]
    fn a_path_through_the_floor_is_rejected_with_the_point() {
        let mut config = PreflightConfig::default();
        config.keep_out.floor_z = Some(-0.03);
        // The seed's line dips 23.8 mm below the base plane: a floor at -30 mm with 20 mm
        // clearance for the links catches it.
        let f = plan(&seed_line(0.0762), &config).unwrap_err();
        assert_eq!(f.check, Check::KeepOut, "{f}");
        assert!(f.value < 0.02);
        assert!(f.point.is_some());
        // Low enough and it passes.
        config.keep_out.floor_z = Some(-0.06);
        let p = plan(&seed_line(0.0762), &config).unwrap();
        assert!(p.min_clearance.unwrap() >= 0.02);
    }

    #[test]
    fn too_fast_a_motion_fails_the_speed_check() {
        let spec = MotionSpec::Line {
            start: [0.3, -0.15, -0.0238],
            end: [0.3, 0.0, 0.1762],
            duration: 0.1,
            orientation: Orientation::LEVEL,
        };
        let f = plan(&spec, &PreflightConfig::default()).unwrap_err();
        assert_eq!(f.check, Check::SpeedLimit, "{f}");
        assert!(f.value > f.limit);
    }
}
