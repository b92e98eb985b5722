//! Tracking control: each control period, from the motion and the joints commanded so far,
//! the joints to command next.
//!
//! Two trackers ([`TrackerKind`]):
//! - **FeedForward**, the seed's workflow (its Figure 5): inverse kinematics gives q(t) and
//!   inverse velocity kinematics qdot(t) along the reference.
//! - **ResolvedRate**, closed loop: qdot = J+_DLS (xi_ref + K e), e the pose error of the
//!   commanded joints (position, and orientation through the rotation's log), integrated
//!   over the period; `corrections` Newton steps on the pose error at the end of the period
//!   then remove the integration error (0 gives the textbook law).
//!
//! Both run the motion on their own clock tau, which advances by s dt with a time scale
//! s in (0, 1]: s falls smoothly near singularities (from the smallest singular value of the
//! 6x5 Jacobian, so a 5-joint arm is never stopped for lacking a sixth) and recovers when
//! they are left, and it scales the whole joint rate vector down when a joint would pass its
//! speed limit, so the path is kept and only the timing stretches. Commands never leave the
//! joint limits.

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use core::fmt;

use nalgebra::Vector3;

use crate::fk::{Pose, Trig, tool_pose_from_trig};
use crate::ik::{Bases, IkConfig, IkError, Solutions, solve as ik_solve, solve_bases_into};
use crate::jacobian::{PlaneJacobian, Twist};
use crate::orientation::rotation_error;
use crate::robot::{JOINTS, Joints, Robot};
use crate::scalar::{Real, from_f64, is_finite, scaled};
use crate::trajectory::{CartesianSample, Motion, Sample, Trajectory, TrajectoryError};
use crate::twist::{SolveError, SolverConfig, Workspace, rates_each_in_plane};

/// Which tracker turns the reference into joint commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrackerKind<T: Real> {
    /// IK for q(t), inverse velocity kinematics for qdot(t).
    FeedForward,
    /// qdot = J+ (xi_ref + K e).
    ResolvedRate {
        /// Position gain (1/s).
        k_position: T,
        /// Orientation gain (1/s).
        k_orientation: T,
    },
}

/// Settings of a tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlConfig<T: Real> {
    /// Control period (s).
    pub period: T,
    /// User time scale in (0, 1] (LoadOptions::speed_scale).
    pub speed_scale: T,
    /// Inverse velocity kinematics settings.
    pub solver: SolverConfig<T>,
    /// Slowdown starts when sigma_min falls below this.
    pub slow_sigma: T,
    /// ... and reaches `min_scale` at this sigma_min.
    pub stop_sigma: T,
    /// Slowest time scale near a singularity (> 0, so the arm always gets out again).
    pub min_scale: T,
    /// Newton corrections per period for the resolved-rate tracker.
    pub corrections: usize,
    /// Soft start and stop (s): motions that start or end at speed (the seed's line and
    /// circles, constant joint rates) have their time scale ramped up from 0 over this
    /// long, and down to the end with the same deceleration, so the arm is never asked
    /// for an infinite acceleration. The path is kept; the motion ends about half a ramp
    /// later than scheduled. 0 disables it.
    pub ramp: T,
    /// IK tolerances.
    pub ik: IkConfig<T>,
}

impl<T: Real> ControlConfig<T> {
    /// Defaults for a control period of `period` seconds.
    pub fn new(period: T) -> Self {
        ControlConfig {
            period,
            speed_scale: T::one(),
            solver: SolverConfig::damped(),
            slow_sigma: from_f64(0.03),
            stop_sigma: from_f64(0.005),
            min_scale: from_f64(0.1),
            corrections: 1,
            ramp: from_f64(0.15),
            ik: IkConfig::default(),
        }
    }
}

/// Why a period produced no command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlError {
    /// The motion could not be sampled.
    Trajectory(TrajectoryError),
    /// The reference has no IK solution (preflight should have caught it).
    Ik(IkError),
    /// Inverse velocity kinematics failed.
    Solve(SolveError),
    /// A computed command is NaN or infinite (joint index).
    NotFinite {
        /// The joint.
        joint: usize,
    },
}

impl fmt::Display for ControlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControlError::Trajectory(e) => write!(f, "trajectory: {e}"),
            ControlError::Ik(e) => write!(f, "inverse kinematics: {e}"),
            ControlError::Solve(e) => write!(f, "inverse velocity kinematics: {e}"),
            ControlError::NotFinite { joint } => {
                write!(f, "command for joint {} is not finite", joint + 1)
            }
        }
    }
}

impl core::error::Error for ControlError {}

/// One period's command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command<T: Real> {
    /// Joint targets for the end of the period (rad), inside the limits.
    pub q: Joints<T>,
    /// Joint rates over the period (rad/s), within the speed limits; for position control
    /// (step waypoints) the speed limits themselves.
    pub qdot: Joints<T>,
    /// The motion time reached (s).
    pub tau: T,
    /// Time scale applied this period (1 = full speed).
    pub slowdown: T,
    /// Smallest singular value of J at the command (Cartesian motions; 0 otherwise).
    pub sigma_min: T,
    /// A joint whose command was held at its limit this period.
    pub limited: Option<usize>,
    /// True once the motion's end has been reached.
    pub done: bool,
    /// True when the target jumps (position control): servos should move at full speed.
    pub step: bool,
}

/// A tracker's state: its clock, the joints commanded so far and the IK of its last target
/// (the data of a model/data split; the robot and the motion are passed in, the same ones
/// for the tracker's life).
#[derive(Debug, Clone, PartialEq)]
pub struct Tracker<T: Real> {
    kind: TrackerKind<T>,
    tau: T,
    /// Time since the motion started (s).
    elapsed: T,
    q: Joints<T>,
    ws: Workspace<T>,
    /// The IK branches of the last Cartesian target: the next period starts at that pose,
    /// and the feed-forward tracker needs its joints again (nearest to a new reference).
    ik_cache: Option<IkCache<T>>,
    /// The reference the last period's target was computed from, with its motion time:
    /// the next period starts at that time and needs it again (borrowed from here, not
    /// copied out).
    next_reference: Option<(T, Sample<T>)>,
}

/// A pose, the IK tolerances it was solved with and its solution branches.
#[derive(Debug, Clone, PartialEq)]
struct IkCache<T: Real> {
    pose: Pose<T>,
    config: IkConfig<T>,
    solutions: Solutions<T>,
}

/// The resolved-rate tracker's rate law at the start of a period, by linearity of the
/// solve: `nominal` for the reference's twist over one period of motion time, `correction`
/// for the pose error times the gains.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Predictor<T: Real> {
    nominal: Joints<T>,
    correction: Joints<T>,
}

/// The same number, down to the sign of zero (NaN is never the same).
fn same<T: Real>(a: T, b: T) -> bool {
    a == b && a.is_sign_negative() == b.is_sign_negative()
}

fn same_pose<T: Real>(a: &Pose<T>, b: &Pose<T>) -> bool {
    // Over the plain storage slices: nalgebra's chained strided iterators cost ten times more.
    let same_all = |x: &[T], y: &[T]| x.iter().zip(y).all(|(&x, &y)| same(x, y));
    same_all(a.rotation.as_slice(), b.rotation.as_slice())
        && same_all(a.translation.as_slice(), b.translation.as_slice())
}

fn twist_of<T: Real>(c: &CartesianSample<T>) -> Twist<T> {
    Twist::from_fn(|r, _| if r < 3 { c.velocity[r] } else { c.omega[r - 3] })
}

fn pose_error<T: Real>(target: &Pose<T>, at: &Pose<T>) -> (Vector3<T>, Vector3<T>) {
    (
        target.translation - at.translation,
        rotation_error(&target.rotation, &at.rotation),
    )
}

/// Time scale from the smallest singular value: a smoothstep from `min_scale` at
/// `stop_sigma` to 1 at `slow_sigma`.
pub fn singularity_scale<T: Real>(config: &ControlConfig<T>, sigma: T) -> T {
    let span = config.slow_sigma - config.stop_sigma;
    // Written so that a NaN span also disables the slowdown.
    if span.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater)
        || sigma >= config.slow_sigma
    {
        return T::one();
    }
    let x = (sigma - config.stop_sigma)
        .quotient(span)
        .clamp(T::zero(), T::one());
    // `times`: `*`'s bits, without the M0's 64-bit multiply calls (once a tick).
    let smooth = x
        .times(x)
        .times(from_f64::<T>(3.0) - from_f64::<T>(2.0).times(x));
    config.min_scale + (T::one() - config.min_scale).times(smooth)
}

impl<T: Real> Tracker<T> {
    /// A tracker at motion time 0 with the arm commanded at `q`.
    pub fn new(kind: TrackerKind<T>, q: Joints<T>) -> Self {
        Tracker {
            kind,
            tau: T::zero(),
            elapsed: T::zero(),
            q,
            ws: Workspace::new(),
            ik_cache: None,
            next_reference: None,
        }
    }

    /// The joints of a sample: a Cartesian one's IK branch nearest to the joints commanded
    /// so far, as [`crate::preflight::joints_of`] gives them. The IK of a pose solved last
    /// time is taken from the cache: the same pose, tolerances and robot (a tracker serves
    /// one robot) give the same branches. Only the branches whose base angle is within its
    /// limits are solved, and all of them when none of those fits, for the error.
    // Over the fields it touches, not `&mut self`: the step and the target call it with
    // the sample borrowed where the tracker keeps it.
    fn joints_of(
        ik_cache: &mut Option<IkCache<T>>,
        q: &Joints<T>,
        robot: &Robot<T>,
        sample: &Sample<T>,
        ik: &IkConfig<T>,
    ) -> Result<Joints<T>, IkError> {
        let c = match sample {
            Sample::Joint(j) => return Ok(j.q),
            Sample::Cartesian(c) => c,
        };
        let pose = Pose {
            rotation: c.rotation,
            translation: c.position,
        };
        // One path for both: a pose solved anew fills the cache, and the nearest branch is
        // searched where the cache keeps it.
        let cache = match ik_cache {
            Some(k) if k.config == *ik && same_pose(&k.pose, &pose) => k,
            entry => {
                // Solved where the cache keeps the branches, not copied there.
                let k = match entry {
                    Some(k) => {
                        (k.pose, k.config) = (pose, *ik);
                        k
                    }
                    None => entry.insert(IkCache {
                        pose,
                        config: *ik,
                        solutions: Solutions::default(),
                    }),
                };
                match solve_bases_into(robot, &pose, ik, Bases::WithinLimits, &mut k.solutions) {
                    Ok(()) => k,
                    Err(e) => {
                        // An entry without branches is no entry.
                        *entry = None;
                        return Err(e);
                    }
                }
            }
        };
        match cache.solutions.nearest_within_limits(q) {
            Ok(b) => Ok(b.q),
            Err(_) => Ok(ik_solve(robot, &pose, ik)?.nearest_within_limits(q)?.q),
        }
    }

    /// The joints commanded so far.
    pub fn q(&self) -> &Joints<T> {
        &self.q
    }

    /// The motion time reached (s).
    pub fn tau(&self) -> T {
        self.tau
    }

    /// The soft start and stop factor of the time scale.
    fn ramp(&self, motion: &Motion<T>, config: &ControlConfig<T>) -> T {
        // A NaN ramp disables it too.
        if !motion.is_abrupt()
            || config.ramp.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater)
        {
            return T::one();
        }
        // Stopping distance in motion time from a time scale s at deceleration 1 / ramp is
        // s^2 ramp / 2; a floor keeps the end reachable in finite time.
        let remaining = (motion.duration() - self.tau).max(T::zero());
        // Both over the ramp by one divisor (fixed point: one reciprocal, the same bits);
        // `times`: `*`'s bits, without the M0's 64-bit multiply call.
        let mut over_ramp = [
            self.elapsed + config.period,
            from_f64::<T>(2.0).times(remaining),
        ];
        T::divide_all(&mut over_ramp, config.ramp);
        let [up, down] = over_ramp;
        let down = crate::scalar::sqrt(down).max(from_f64(0.05));
        up.min(down).min(T::one())
    }

    fn reference(motion: &Motion<T>, t: T) -> Result<Sample<T>, ControlError> {
        motion.sample(t).map_err(ControlError::Trajectory)
    }

    /// The reference at the tracker's motion time, where the tracker keeps it: the one the
    /// last period's target came from when it is that time's (a period that failed after
    /// its target is not), else sampled now. Borrowed, not moved: a sample is up to 100
    /// bytes, and each copy a `memcpy` call.
    fn reference_now<'a>(
        next_reference: &'a mut Option<(T, Sample<T>)>,
        tau: T,
        motion: &Motion<T>,
    ) -> Result<&'a Sample<T>, ControlError> {
        if !matches!(next_reference, Some((kept, _)) if same(*kept, tau)) {
            *next_reference = None;
        }
        match next_reference {
            Some((_, sample)) => {
                debug_assert_eq!(Ok(*sample), Self::reference(motion, tau), "another motion");
                Ok(sample)
            }
            None => Self::keep_reference(next_reference, motion, tau),
        }
    }

    /// The reference at motion time `t`, kept in `next_reference` and borrowed there.
    // Matched, not through `?`: the error's conversion added a copy of the sample (a
    // `memcpy` call on the M0).
    #[inline(always)]
    fn keep_reference<'a>(
        next_reference: &'a mut Option<(T, Sample<T>)>,
        motion: &Motion<T>,
        t: T,
    ) -> Result<&'a Sample<T>, ControlError> {
        match motion.sample(t) {
            Ok(sample) => Ok(&next_reference.insert((t, sample)).1),
            Err(e) => Err(ControlError::Trajectory(e)),
        }
    }

    /// Computes and commits the command for the next period. `motion` is the one this
    /// tracker follows, the same every period: the tracker keeps its reference from one
    /// period to the next.
    pub fn step(
        &mut self,
        robot: &Robot<T>,
        motion: &Motion<T>,
        config: &ControlConfig<T>,
    ) -> Result<Command<T>, ControlError> {
        let dt = config.period;
        let ramp = self.ramp(motion, config);
        let now = Self::reference_now(&mut self.next_reference, self.tau, motion)?;
        let step = motion.is_step();
        // 1. The nominal joint rate at the current motion time, and the conditioning.
        // The resolved-rate tracker linearises at the joints commanded so far, and solves
        // its predictor's correction there in the same solve.
        let mut predictor = None;
        // Rates alone (`rates_each_in_plane`): the residuals and qualities of solutions
        // would go unread.
        let (qdot_nominal, sigma) = match (now, self.kind) {
            (Sample::Joint(j), _) => (j.qdot, T::zero()),
            (Sample::Cartesian(c), TrackerKind::FeedForward) => {
                let q_ref = Self::joints_of(&mut self.ik_cache, &self.q, robot, now, &config.ik)
                    .map_err(ControlError::Ik)?;
                let j = PlaneJacobian::from_trig(robot, &Trig::new(&q_ref));
                let s = rates_each_in_plane(&j, [&twist_of(c)], &config.solver, &mut self.ws)
                    .map_err(ControlError::Solve)?;
                (s.qdot[0], s.sigma_min)
            }
            (
                Sample::Cartesian(c),
                TrackerKind::ResolvedRate {
                    k_position,
                    k_orientation,
                },
            ) => {
                let gains = (k_position, k_orientation);
                let (p, sigma) = Self::predictor(&self.q, &mut self.ws, robot, c, config, gains)?;
                let qdot = p.nominal;
                predictor = Some(p);
                (qdot, sigma)
            }
        };
        let cartesian = matches!(now, Sample::Cartesian(_));
        // 2. The time scale: user, singularity, speed.
        let s_sing = if cartesian {
            singularity_scale(config, sigma)
        } else {
            T::one()
        };
        // `times` here and below: `*`'s bits, without the M0's 64-bit multiply calls.
        let mut scale = config.speed_scale.times(s_sing).times(ramp);
        for i in 0..JOINTS {
            let rate = qdot_nominal[i].abs().times(scale);
            if rate > robot.max_speed[i] {
                scale *= robot.max_speed[i].quotient(rate);
            }
        }
        let mut tau_next = (self.tau + scale.times(dt)).min(motion.duration());
        // 3. The joint target at the end of the period.
        let mut q_next = self.target(robot, motion, config, predictor.as_ref(), tau_next)?;
        // 4. Speed guard on what is actually commanded (the nominal rate is a linearisation).
        if !step {
            let mut ratio = T::one();
            for i in 0..JOINTS {
                let (moved, limit) = ((q_next[i] - self.q[i]).abs(), robot.max_speed[i].times(dt));
                // Within the limit the ratio is at most 1 (a quotient is within 0.6 of a unit
                // in the last place): no division to find that out.
                if moved <= limit {
                    continue;
                }
                let r = moved.quotient(limit);
                if r > ratio {
                    ratio = r;
                }
            }
            if ratio > T::one() {
                tau_next = self.tau + (tau_next - self.tau).quotient(ratio);
                scale = scale.quotient(ratio);
                let retry = self.target(robot, motion, config, predictor.as_ref(), tau_next)?;
                // Whatever is left over is cut off: the limit is never exceeded.
                q_next = Joints::from_fn(|i, _| {
                    let lim = robot.max_speed[i].times(dt);
                    self.q[i] + (retry[i] - self.q[i]).clamp(-lim, lim)
                });
            }
        }
        // 5. Joint limits.
        let mut limited = None;
        for i in 0..JOINTS {
            if !is_finite(q_next[i]) {
                return Err(ControlError::NotFinite { joint: i });
            }
            let c = q_next[i].clamp(robot.lower[i], robot.upper[i]);
            if c != q_next[i] {
                limited = limited.or(Some(i));
                q_next[i] = c;
            }
        }
        let qdot = if step {
            robot.max_speed
        } else {
            let mut rate = q_next - self.q;
            T::divide_all(rate.as_mut_slice(), dt);
            rate
        };
        self.q = q_next;
        self.tau = tau_next;
        self.elapsed += dt;
        let sigma_at = if cartesian { sigma } else { T::zero() };
        Ok(Command {
            q: q_next,
            qdot,
            tau: tau_next,
            slowdown: scale.quotient(config.speed_scale.max(from_f64(1e-6))),
            sigma_min: sigma_at,
            limited,
            done: tau_next >= motion.duration(),
            step,
        })
    }

    /// The resolved-rate predictor at the joints commanded so far, for the reference `c`
    /// at the tracker's time, with the smallest singular value there. One solve for both
    /// requests: the reference's own twist, and the pose error times the gains.
    // Out of line: inlined into the step, its Jacobian and solve would add to the frame
    // under which the target's IK and the corrector's solve run (the M0's stack went from
    // 7.9 to 8.6 KB).
    #[inline(never)]
    fn predictor(
        q: &Joints<T>,
        ws: &mut Workspace<T>,
        robot: &Robot<T>,
        c: &CartesianSample<T>,
        config: &ControlConfig<T>,
        (k_position, k_orientation): (T, T),
    ) -> Result<(Predictor<T>, T), ControlError> {
        let trig = Trig::new(q);
        let j = PlaneJacobian::from_trig(robot, &trig);
        let at = tool_pose_from_trig(robot, &trig);
        let target = Pose {
            rotation: c.rotation,
            translation: c.position,
        };
        let (ep, eo) = pose_error(&target, &at);
        let correction = Twist::from_fn(|r, _| {
            if r < 3 {
                ep[r].times(k_position)
            } else {
                eo[r - 3].times(k_orientation)
            }
        });
        let s = rates_each_in_plane(&j, [&twist_of(c), &correction], &config.solver, ws)
            .map_err(ControlError::Solve)?;
        let [nominal, correction] = s.qdot;
        Ok((
            Predictor {
                nominal,
                correction,
            },
            s.sigma_min,
        ))
    }

    /// The joints at motion time `tau`, with the resolved-rate predictor at the tracker's
    /// time (the step solves it when the period starts at a Cartesian reference).
    fn target(
        &mut self,
        robot: &Robot<T>,
        motion: &Motion<T>,
        config: &ControlConfig<T>,
        predictor: Option<&Predictor<T>>,
        tau: T,
    ) -> Result<Joints<T>, ControlError> {
        // Kept where the next period's step finds it: the period ends at this reference
        // if the target is committed.
        let next = Self::keep_reference(&mut self.next_reference, motion, tau)?;
        match (next, self.kind) {
            (Sample::Joint(j), _) => Ok(j.q),
            (Sample::Cartesian(_), TrackerKind::FeedForward) => {
                Self::joints_of(&mut self.ik_cache, &self.q, robot, next, &config.ik)
                    .map_err(ControlError::Ik)
            }
            (Sample::Cartesian(c), TrackerKind::ResolvedRate { .. }) => {
                // Predictor: the rate law at the start of the period, which the step solved
                // when that period started at a Cartesian reference.
                let Some(p) = predictor else {
                    return Ok(self.q);
                };
                // The feed-forward twist over the motion time actually advanced (shorter than
                // scale * dt at the motion's end): the solve is linear in the request.
                let advance = (tau - self.tau).quotient(config.period);
                // `scaled`: `*`'s bits, without the M0's 64-bit multiply calls.
                let rate = scaled(&p.nominal, advance) + p.correction;
                let mut q = self.q + scaled(&rate, config.period);
                // Corrector: Newton steps on the pose error at the end of the period.
                let target = Pose {
                    rotation: c.rotation,
                    translation: c.position,
                };
                for _ in 0..config.corrections {
                    let t = Trig::new(&q);
                    let (ep, eo) = pose_error(&target, &tool_pose_from_trig(robot, &t));
                    let delta = Twist::from_fn(|r, _| if r < 3 { ep[r] } else { eo[r - 3] });
                    let j = PlaneJacobian::from_trig(robot, &t);
                    let s = rates_each_in_plane(&j, [&delta], &config.solver, &mut self.ws)
                        .map_err(ControlError::Solve)?;
                    q += s.qdot[0];
                }
                Ok(q)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::tool_pose;
    use crate::preflight::{PreflightConfig, run};
    use crate::scalar::{Fixed, from_f32, to_f64};
    use crate::trajectory::tests_support::{seed_circle, seed_line};

    /// A pure kinematic loop: the command is fed straight back. Returns the worst tool
    /// position error against the reference at the commanded motion time (m).
    fn track<T: Real>(spec: &crate::motion::MotionSpec, kind: TrackerKind<T>) -> f64 {
        let r = Robot::<T>::lynx();
        let m = Motion::new(spec, &r, &Joints::zeros()).unwrap();
        let plan = run(
            &r,
            &m,
            &Joints::zeros(),
            &PreflightConfig {
                period: from_f64(0.02),
                ..PreflightConfig::default()
            },
        )
        .unwrap();
        let cfg = ControlConfig::new(from_f64(0.02));
        let mut tr = Tracker::new(kind, plan.start);
        let mut worst = 0.0f64;
        for _ in 0..1000 {
            let c = tr.step(&r, &m, &cfg).unwrap();
            for i in 0..JOINTS {
                assert!(to_f64((c.q[i] - plan.start[i]).abs()) < 10.0);
                assert!(to_f64(c.qdot[i].abs()) <= to_f64(r.max_speed[i]) * (1.0 + 1e-6));
            }
            if let Sample::Cartesian(s) = m.sample(c.tau).unwrap() {
                let p = tool_pose(&r, &c.q).translation;
                let e = to_f64((p - s.position).amax());
                if std::env::var("TRACE").is_ok() {
                    std::println!(
                        "tau {} err {e:.3e} slow {} sig {}",
                        to_f64(c.tau),
                        to_f64(c.slowdown),
                        to_f64(c.sigma_min)
                    );
                }
                worst = worst.max(e);
            }
            if c.done {
                break;
            }
        }
        assert!(to_f64(tr.tau()) >= to_f64(m.duration()) - 1e-3);
        worst
    }

    fn resolved<T: Real>() -> TrackerKind<T> {
        TrackerKind::ResolvedRate {
            k_position: from_f32(10.0),
            k_orientation: from_f32(10.0),
        }
    }

    /// Steps a tracker through `spec` twice, once with its IK cache emptied before every
    /// step: every command must be the same, bit for bit. Returns the cache hits.
    fn cache_changes_nothing<T: Real>(spec: &crate::motion::MotionSpec) -> usize {
        let r = Robot::<T>::lynx();
        let m = Motion::new(spec, &r, &Joints::zeros()).unwrap();
        let cfg = ControlConfig::new(from_f64(0.02));
        let start = joints_of_now(&r, &m);
        let mut cached = Tracker::new(TrackerKind::FeedForward, start);
        let mut fresh = Tracker::new(TrackerKind::FeedForward, start);
        let mut hits = 0;
        for _ in 0..1000 {
            let before = cached.ik_cache.clone();
            let a = cached.step(&r, &m, &cfg).unwrap();
            if let (Some(b), Sample::Cartesian(c)) = (&before, m.sample(fresh.tau).unwrap()) {
                let pose = Pose {
                    rotation: c.rotation,
                    translation: c.position,
                };
                hits += usize::from(same_pose(&b.pose, &pose));
            }
            fresh.ik_cache = None;
            let b = fresh.step(&r, &m, &cfg).unwrap();
            assert_eq!(std::format!("{a:?}"), std::format!("{b:?}"));
            if a.done {
                break;
            }
        }
        hits
    }

    fn joints_of_now<T: Real>(r: &Robot<T>, m: &Motion<T>) -> Joints<T> {
        crate::preflight::joints_of(r, &m.sample(T::zero()).unwrap(), &Joints::zeros(), &{
            ControlConfig::<T>::new(from_f64(0.02)).ik
        })
        .unwrap()
    }

    /// Steps a tracker through `spec` twice, once with its kept reference dropped before
    /// every step: every command must be the same, bit for bit.
    fn kept_reference_changes_nothing<T: Real>(
        spec: &crate::motion::MotionSpec,
        kind: TrackerKind<T>,
    ) -> usize {
        let r = Robot::<T>::lynx();
        let m = Motion::new(spec, &r, &Joints::zeros()).unwrap();
        let cfg = ControlConfig::new(from_f64(0.02));
        let start = joints_of_now(&r, &m);
        let mut kept = Tracker::new(kind, start);
        let mut fresh = Tracker::new(kind, start);
        let mut steps = 0;
        for _ in 0..1000 {
            let a = kept.step(&r, &m, &cfg).unwrap();
            fresh.next_reference = None;
            let b = fresh.step(&r, &m, &cfg).unwrap();
            assert_eq!(std::format!("{a:?}"), std::format!("{b:?}"));
            steps += 1;
            if a.done {
                break;
            }
        }
        steps
    }

    #[test]
    fn the_kept_reference_changes_no_command() {
        fn both_kinds<T: Real>(spec: &crate::motion::MotionSpec) {
            for kind in [TrackerKind::FeedForward, resolved::<T>()] {
                assert!(kept_reference_changes_nothing::<T>(spec, kind) > 40);
            }
        }
        for spec in [seed_line(0.0762), seed_circle(0.0762)] {
            both_kinds::<f64>(&spec);
            both_kinds::<f32>(&spec);
            both_kinds::<Fixed>(&spec);
        }
    }

    #[test]
    fn a_reference_kept_for_another_time_is_sampled_again() {
        let r = Robot::<f64>::lynx();
        let m = Motion::new(&seed_line(0.0762), &r, &Joints::zeros()).unwrap();
        let at = |t: f64| m.sample(t).unwrap();
        // Kept for 0.5 s (a period that failed after its target), asked for 0.7 s.
        let mut kept = Some((0.5, at(0.5)));
        let now = *Tracker::reference_now(&mut kept, 0.7, &m).unwrap();
        assert_eq!(now, at(0.7));
        assert_ne!(now, at(0.5));
        assert_eq!(kept, Some((0.7, at(0.7))), "the new one is kept");
        // The same time, down to the sign of zero, takes the kept one.
        let mut kept = Some((0.0, at(0.0)));
        assert_eq!(
            *Tracker::reference_now(&mut kept, 0.0, &m).unwrap(),
            at(0.0)
        );
        let mut kept = Some((-0.0, at(0.5)));
        assert_eq!(
            *Tracker::reference_now(&mut kept, 0.0, &m).unwrap(),
            at(0.0)
        );
    }

    /// A Cartesian sample at rest at `pose`.
    fn still_at(pose: &Pose<f64>) -> Sample<f64> {
        Sample::Cartesian(CartesianSample {
            position: pose.translation,
            velocity: Vector3::zeros(),
            euler: crate::orientation::Euler {
                theta: 0.0,
                phi: 0.0,
                psi: 0.0,
            },
            euler_rates: Vector3::zeros(),
            rotation: pose.rotation,
            omega: Vector3::zeros(),
        })
    }

    #[test]
    fn the_ik_cache_holds_every_branch_the_ik_gives_in_order() {
        // A reachable pose with both elbows on each base; the tracker solves the base
        // within joint 1's limits (the front one).
        let r = Robot::<f64>::lynx();
        let q = Joints::from_fn(|i, _| [0.3, 0.4, -0.9, 0.2, 0.1][i]);
        let pose = crate::fk::tool_pose(&r, &q);
        let ik = IkConfig::default();
        let want = crate::ik::solve_bases(&r, &pose, &ik, Bases::WithinLimits).unwrap();
        assert_eq!(want.branches.len(), 2);
        let sample = still_at(&pose);
        let mut tr = Tracker::new(TrackerKind::FeedForward, q);
        let first = Tracker::joints_of(&mut tr.ik_cache, &tr.q, &r, &sample, &ik).unwrap();
        let cached = tr.ik_cache.as_ref().map(|k| &k.solutions);
        assert_eq!(cached, Some(&want));
        // From the cache, the same joints: the branch nearest to those commanded.
        assert_eq!(
            Tracker::joints_of(&mut tr.ik_cache, &tr.q, &r, &sample, &ik).unwrap(),
            first
        );
        assert_eq!(first, want.nearest_within_limits(&q).unwrap().q);
    }

    #[test]
    fn a_pose_only_reachable_outside_the_limits_is_refused_as_the_full_ik_refuses_it() {
        // The base 0.05 rad past its upper limit, the back base's 1.7 rad past the lower:
        // no branch fits, none is even solved within the base's limits, and the error
        // names the closest violation among all four branches.
        let r = Robot::<f64>::lynx();
        let q = Joints::from_fn(|i, _| [1.45, 0.3, -0.2, 0.1, 0.0][i]);
        let pose = crate::fk::tool_pose(&r, &q);
        let sample = still_at(&pose);
        let ik = IkConfig::default();
        let mut tr = Tracker::new(TrackerKind::FeedForward, q);
        let want = ik_solve(&r, &pose, &ik)
            .unwrap()
            .nearest_within_limits(&q)
            .map(|b| b.q);
        assert!(matches!(want, Err(IkError::OutsideLimits(_))), "{want:?}");
        assert_eq!(
            Tracker::joints_of(&mut tr.ik_cache, &tr.q, &r, &sample, &ik),
            want
        );
        // Again, from the cache.
        assert_eq!(
            Tracker::joints_of(&mut tr.ik_cache, &tr.q, &r, &sample, &ik),
            want
        );
    }

    #[test]
    fn an_ik_error_leaves_no_cache_entry() {
        // A pose cached, then one out of reach: its solve fails, and the cache neither
        // keeps the first pose's branches nor claims the second pose.
        let r = Robot::<f64>::lynx();
        let q = Joints::from_fn(|i, _| [0.3, 0.4, -0.9, 0.2, 0.1][i]);
        let ik = IkConfig::default();
        let mut tr = Tracker::new(TrackerKind::FeedForward, q);
        let pose = crate::fk::tool_pose(&r, &q);
        Tracker::joints_of(&mut tr.ik_cache, &tr.q, &r, &still_at(&pose), &ik).unwrap();
        assert!(tr.ik_cache.is_some());
        let far = Pose {
            rotation: pose.rotation,
            translation: pose.translation * 10.0,
        };
        let e = Tracker::joints_of(&mut tr.ik_cache, &tr.q, &r, &still_at(&far), &ik);
        assert!(matches!(e, Err(IkError::Unreachable { .. })), "{e:?}");
        assert_eq!(tr.ik_cache, None);
    }

    #[test]
    fn the_ik_cache_changes_no_feed_forward_command() {
        for spec in [seed_line(0.0762), seed_circle(0.0762)] {
            // Most periods start at the pose the last one ended at.
            assert!(cache_changes_nothing::<f64>(&spec) > 40);
            assert!(cache_changes_nothing::<f32>(&spec) > 40);
            assert!(cache_changes_nothing::<Fixed>(&spec) > 40);
        }
    }

    #[test]
    fn both_trackers_follow_the_seed_line_and_circle_in_f64_within_1e6() {
        for spec in [seed_line(0.0762), seed_circle(0.0762)] {
            let ff = track::<f64>(&spec, TrackerKind::FeedForward);
            let rr = track::<f64>(&spec, resolved());
            assert!(ff < 1e-6, "feed-forward {ff}");
            assert!(rr < 1e-6, "resolved rate {rr}");
        }
    }

    #[test]
    fn f32_and_fixed_point_follow_within_their_stated_bounds() {
        for spec in [seed_line(0.0762), seed_circle(0.0762)] {
            let ff = track::<f32>(&spec, TrackerKind::FeedForward);
            let rr = track::<f32>(&spec, resolved());
            assert!(ff < 1e-5 && rr < 1e-5, "f32: {ff} {rr}");
            let ff = track::<Fixed>(&spec, TrackerKind::FeedForward);
            let rr = track::<Fixed>(&spec, resolved());
            assert!(ff < 1e-3 && rr < 1e-3, "I16F16: {ff} {rr}");
        }
    }

    #[test]
    fn slowdown_is_smooth_and_recovers() {
        let cfg = ControlConfig::<f64>::new(0.02);
        assert_eq!(singularity_scale(&cfg, 0.05), 1.0);
        assert_eq!(singularity_scale(&cfg, 0.0), 0.1);
        let mut prev = singularity_scale(&cfg, 0.0);
        for k in 0..=100 {
            let s = singularity_scale(&cfg, 0.04 * k as f64 / 100.0);
            assert!(s >= prev && s - prev < 0.05);
            prev = s;
        }
    }

    #[test]
    fn joint_velocity_motion_stops_at_the_limit_without_passing_it() {
        let r = Robot::<f64>::lynx();
        let spec = crate::motion::MotionSpec::JointVelocity {
            qdot: [0.5; 5],
            max_duration: 30.0,
        };
        let m = Motion::new(&spec, &r, &Joints::zeros()).unwrap();
        let mut tr = Tracker::new(TrackerKind::FeedForward, Joints::zeros());
        let cfg = ControlConfig::new(0.02);
        let mut last = None;
        for _ in 0..400 {
            let c = tr.step(&r, &m, &cfg).unwrap();
            assert!(r.within_limits(&c.q));
            last = Some(c);
            if c.done {
                break;
            }
        }
        let c = last.unwrap();
        assert!(c.done);
        assert!((c.q[0] - 1.4).abs() < 1e-6, "{:?}", c.q);
        assert!((c.tau - 2.8).abs() < 1e-6);
    }

    /// FNV-1a over the bits of every command of a resolved-rate run of the seed line and
    /// circle (f32, the board's scalar).
    fn resolved_rate_bits() -> u64 {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        for spec in [seed_line(0.0762), seed_circle(0.0762)] {
            let r = Robot::<f32>::lynx();
            let m = Motion::new(&spec, &r, &Joints::zeros()).unwrap();
            let cfg = ControlConfig::new(0.02f32);
            let mut tr = Tracker::new(
                resolved(),
                Joints::from_fn(|i, _| [0.1, 0.2, -0.3, 0.1, 0.05][i]),
            );
            for _ in 0..1000 {
                let c = tr.step(&r, &m, &cfg).unwrap();
                for x in
                    c.q.iter()
                        .chain(c.qdot.iter())
                        .chain([c.tau, c.slowdown, c.sigma_min].iter())
                {
                    for b in x.to_bits().to_le_bytes() {
                        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
                    }
                }
                if c.done {
                    break;
                }
            }
        }
        h
    }

    #[test]
    fn resolved_rate_commands_keep_their_bits() {
        // Recorded when the predictor's rate became the sum of its two requests' solutions
        // (the reference's twist scaled by the motion time advanced, and the gains' pose
        // error) from the step's one solve, instead of the solution of their sum: the same
        // rate up to rounding (a_combined_request_is_the_combination_of_its_parts_solutions).
        // Before that, 0x0aa8_7e86_ad37_103a, kept through the sharing of the step's
        // trigonometry and Jacobian, which reordered no arithmetic.
        assert_eq!(resolved_rate_bits(), 0x3a3c_508f_726c_c1da);
    }
}
