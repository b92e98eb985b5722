//! Analytic position inverse kinematics for a tool pose (the seed's 'Lab 2' method).
//!
//! 1. The wrist centre is the tool point moved back along the approach axis by d5.
//! 2. q1 = atan2(w_y, w_x), or that plus pi (the base flipped, reaching over backwards).
//! 3. In the arm's plane the shoulder, elbow and wrist form a two-link chain:
//!    |w - shoulder|^2 = a2^2 + a3^2 - 2 a2 a3 s3 gives s3, and c3 = +-sqrt(1 - s3^2) the
//!    elbow up (c3 >= 0, as at q = 0) and elbow down branches; then q2 from the angle of the
//!    wrist centre.
//! 4. q4 from the pitch of the approach axis in the plane (q2 + q3 + q4 = -phi).
//! 5. q5 from the roll about the approach axis.
//!
//! A 5-DOF arm cannot reach every orientation: the approach axis must lie in the vertical
//! plane through the base axis and the wrist centre (theta = atan2(y, x), the seed's
//! equation 2). A pose whose approach axis leaves that plane is refused with the angle by
//! which it misses ([`IkError::OrientationInfeasible`]), never silently projected.

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use core::fmt;

use heapless::Vec;
use nalgebra::{Matrix3, Vector3};

use crate::fk::{Pose, euler_rotation};
use crate::robot::{JOINTS, Joints, Robot};
use crate::scalar::{Real, atan2, from_f64, hypot, is_finite, scaled, sqrt, to_f32, wrap_angle};

/// Which way the elbow bends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Elbow {
    /// cos q3 >= 0: the elbow above the line from shoulder to wrist, as at q = 0.
    Up,
    /// cos q3 < 0.
    Down,
}

/// Which way the base faces the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Base {
    /// q1 = atan2(w_y, w_x): the arm faces the wrist centre.
    Front,
    /// q1 = atan2(w_y, w_x) + pi: the arm reaches over backwards.
    Back,
}

/// A joint outside its limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitViolation {
    /// Joint index, 0-based (joint 1 is 0).
    pub joint: usize,
    /// The joint's value (rad).
    pub value: f32,
    /// The limit it passes (rad).
    pub limit: f32,
}

impl fmt::Display for LimitViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "q{} = {:.4} rad is beyond its limit {:.4} rad",
            self.joint + 1,
            self.value,
            self.limit
        )
    }
}

/// One inverse-kinematics solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Branch<T: Real> {
    /// Joint angles, each wrapped into (-pi, pi].
    pub q: Joints<T>,
    /// Elbow branch.
    pub elbow: Elbow,
    /// Base branch.
    pub base: Base,
    /// The first joint outside its limits, if any.
    pub violation: Option<LimitViolation>,
}

impl<T: Real> Branch<T> {
    /// True when every joint is within its limits.
    pub fn within_limits(&self) -> bool {
        self.violation.is_none()
    }
}

/// Why a pose has no solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkError {
    /// An entry of the pose is NaN or infinite.
    NotFinite {
        /// `rotation` or `translation`.
        field: &'static str,
        /// Entry index (column-major for the rotation).
        index: usize,
    },
    /// The rotation part is not orthonormal.
    NotARotation {
        /// Largest entry of |R^T R - I|.
        deviation: f32,
        /// The tolerance.
        limit: f32,
    },
    /// The wrist centre is out of the two-link chain's reach.
    Unreachable {
        /// Distance (m) by which the wrist centre is beyond the outer (positive) or inside
        /// the inner (negative) boundary of the reachable annulus.
        distance: f32,
    },
    /// The approach axis is not in the plane through the base axis and the wrist centre.
    OrientationInfeasible {
        /// How far from feasible (rad): the larger of the approach axis' angle out of the
        /// best plane through the base axis and the wrist centre's distance from it over a3.
        angle: f32,
        /// The tolerance.
        limit: f32,
    },
    /// Every branch leaves some joint's limits (the branch closest to the limits is named).
    OutsideLimits(LimitViolation),
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IkError::NotFinite { field, index } => {
                write!(f, "pose {field}[{index}] is not a finite number")
            }
            IkError::NotARotation { deviation, limit } => {
                write!(
                    f,
                    "pose rotation is not orthonormal: |R^T R - I| = {deviation:.2e} > {limit:.2e}"
                )
            }
            IkError::Unreachable { distance } if *distance >= 0.0 => {
                write!(
                    f,
                    "unreachable: the wrist centre is {:.1} mm beyond the arm's reach",
                    distance * 1e3
                )
            }
            IkError::Unreachable { distance } => write!(
                f,
                "unreachable: the wrist centre is {:.1} mm too close to the shoulder",
                -distance * 1e3
            ),
            IkError::OrientationInfeasible { angle, limit } => write!(
                f,
                "orientation infeasible for a 5-DOF arm: the approach axis is {angle:.4} rad out of the \
                 plane through the base axis and the wrist centre (limit {limit:.1e} rad; theta must equal atan2(y, x))"
            ),
            IkError::OutsideLimits(v) => write!(f, "no branch within the joint limits: {v}"),
        }
    }
}

impl core::error::Error for IkError {}

/// Tolerances of the solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkConfig<T: Real> {
    /// Largest angle (rad) by which the approach axis may leave the arm's plane.
    pub orientation_tolerance: T,
    /// Largest |R^T R - I| entry accepted as a rotation.
    pub rotation_tolerance: T,
    /// Distance (m) by which the wrist centre may pass the boundary of the reachable
    /// annulus and still be solved (on the boundary: the elbow singularity), for rounding.
    pub reach_tolerance: T,
}

impl<T: Real> Default for IkConfig<T> {
    fn default() -> Self {
        IkConfig {
            orientation_tolerance: from_f64(1e-3),
            rotation_tolerance: from_f64(1e-3),
            reach_tolerance: from_f64(5e-5),
        }
    }
}

/// Every solution branch of a pose (up to four: elbow up/down, base front/back).
#[derive(Debug, Clone, PartialEq)]
pub struct Solutions<T: Real> {
    /// The branches, front before back, elbow up before down.
    pub branches: Vec<Branch<T>, 4>,
}

/// No branches yet: room for [`solve_bases_into`].
impl<T: Real> Default for Solutions<T> {
    fn default() -> Self {
        Solutions {
            branches: Vec::new(),
        }
    }
}

impl<T: Real> Solutions<T> {
    /// The branch within the limits nearest (max-norm) to `reference`, or the typed error
    /// naming the first violation of the branch that comes closest.
    pub fn nearest_within_limits(&self, reference: &Joints<T>) -> Result<&Branch<T>, IkError> {
        let mut best: Option<(&Branch<T>, T)> = None;
        for b in self.branches.iter().filter(|b| b.within_limits()) {
            let d = (b.q - reference).amax();
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((b, d));
            }
        }
        if let Some((b, _)) = best {
            return Ok(b);
        }
        let worst = self
            .branches
            .iter()
            .filter_map(|b| b.violation)
            .min_by(|x, y| {
                (x.value - x.limit)
                    .abs()
                    .partial_cmp(&(y.value - y.limit).abs())
                    .unwrap_or(core::cmp::Ordering::Equal)
            });
        Err(IkError::OutsideLimits(worst.unwrap_or(LimitViolation {
            joint: 0,
            value: f32::NAN,
            limit: f32::NAN,
        })))
    }
}

fn violation<T: Real>(robot: &Robot<T>, q: &Joints<T>) -> Option<LimitViolation> {
    robot
        .first_limit_violation(q, T::zero())
        .map(|(joint, value, limit)| LimitViolation {
            joint,
            value: to_f32(value),
            limit: to_f32(limit),
        })
}

/// Solves the position IK of `pose` (tool frame in frame 0).
pub fn solve<T: Real>(
    robot: &Robot<T>,
    pose: &Pose<T>,
    config: &IkConfig<T>,
) -> Result<Solutions<T>, IkError> {
    solve_bases(robot, pose, config, Bases::Both)
}

/// Which bases' branches [`solve_bases`] solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bases {
    /// Front and back: every branch.
    Both,
    /// Those whose q1 is within joint 1's limits (for the Lynx, whose q1 spans 2.8 rad,
    /// the front one as a rule). The others' branches are never within the limits, so
    /// [`Solutions::nearest_within_limits`] picks the same branch from these when one is
    /// within them; the error naming the closest violation needs them all.
    WithinLimits,
}

/// [`solve`] for the branches of `bases`.
pub fn solve_bases<T: Real>(
    robot: &Robot<T>,
    pose: &Pose<T>,
    config: &IkConfig<T>,
    bases: Bases,
) -> Result<Solutions<T>, IkError> {
    let mut solutions = Solutions::default();
    solve_bases_into(robot, pose, config, bases, &mut solutions)?;
    Ok(solutions)
}

/// [`solve_bases`] into `out`, which it clears first; on error `out` holds no branch. For a
/// caller that keeps the branches (the tracker's cache): moved out of a `Result`, they were
/// copied once more (a 170-instruction `memcpy` a tick on the M0).
// The hint lets `solve_bases` keep its branches local on the host (its IK took 20 % longer
// through the pointer); on the boards the tracker's call alone is hot, and the images keep
// their size.
#[inline]
pub fn solve_bases_into<T: Real>(
    robot: &Robot<T>,
    pose: &Pose<T>,
    config: &IkConfig<T>,
    bases: Bases,
    out: &mut Solutions<T>,
) -> Result<(), IkError> {
    out.branches.clear();
    for (index, &x) in pose.rotation.iter().enumerate() {
        if !is_finite(x) {
            return Err(IkError::NotFinite {
                field: "rotation",
                index,
            });
        }
    }
    for (index, &x) in pose.translation.iter().enumerate() {
        if !is_finite(x) {
            return Err(IkError::NotFinite {
                field: "translation",
                index,
            });
        }
    }
    let r = &pose.rotation;
    let deviation = orthonormality_deviation(r);
    if deviation > config.rotation_tolerance {
        return Err(IkError::NotARotation {
            deviation: to_f32(deviation),
            limit: to_f32(config.rotation_tolerance),
        });
    }
    let (a2, a3) = (robot.a2, robot.a3);
    let outer = a2 + a3;
    let inner = (a3 - a2).abs();
    // Far targets are refused before any square is formed (fixed-point range).
    let far = outer + robot.d5 + robot.d1 + from_f64(1.0);
    let o = pose.translation;
    if o.amax() > far {
        return Err(IkError::Unreachable {
            distance: to_f32(o.amax() - outer),
        });
    }
    let a = pose.approach();
    // `scaled`: `*`'s bits, without the M0's 64-bit multiply calls.
    let w = o - scaled(&a, robot.d5);
    let h = w[2] - robot.d1;
    // The arm's plane contains the base axis, the wrist centre and the approach axis. Its
    // direction comes from both horizontal parts, added with a common sign (the approach
    // may point back towards the base) and the approach scaled by a3, so that q1 stays well
    // conditioned when the wrist centre nears the base axis. With both vertical (wrist over
    // the base) any q1 works: 0 is chosen. (`times` below: `*`'s bits, without the M0's
    // 64-bit multiply calls; the tracker solves this once a tick.)
    let (ah_x, ah_y) = (a[0].times(robot.a3), a[1].times(robot.a3));
    let sgn = if w[0].times(ah_x) + w[1].times(ah_y) < T::zero() {
        -T::one()
    } else {
        T::one()
    };
    let (vx, vy) = (w[0] + sgn.times(ah_x), w[1] + sgn.times(ah_y));
    let on_axis: T = from_f64(1e-6);
    // The hypotenuse is at least the larger part: most ticks need no root.
    let q1_front = if vx.abs() > on_axis || vy.abs() > on_axis || hypot(vx, vy) > on_axis {
        atan2(vy, vx)
    } else {
        T::zero()
    };
    let (s1, c1) = q1_front.sincos();
    let n = Vector3::new(-s1, c1, T::zero());
    // How far from feasible: the approach axis' angle out of the plane, or the wrist
    // centre's distance from it over a3, whichever is larger.
    let sin_a = a.dot(&n).abs().clamp(T::zero(), T::one());
    // From 1e-4 rad the arcsine's error (half a unit in the last place and 1.5e-7 in fixed
    // point with 15 or more fractional bits, a few units in f32) is below the margin
    // (1 - pi/4) tolerance that the bound below leaves: it decides as the arcsine would.
    let tolerance_beyond_rounding = config.orientation_tolerance >= from_f64(1e-4);
    let angle_a = if sin_a + sin_a <= config.orientation_tolerance && tolerance_beyond_rounding {
        // asin x <= pi x / 2 < 2 x: within tolerance, no arcsine needed.
        T::zero()
    } else {
        sin_a.arcsin()
    };
    let angle_w = w.dot(&n).abs().quotient(robot.a3);
    let angle = if angle_a > angle_w { angle_a } else { angle_w };
    if angle > config.orientation_tolerance {
        return Err(IkError::OrientationInfeasible {
            angle: to_f32(angle),
            limit: to_f32(config.orientation_tolerance),
        });
    }
    let radial = w[0].times(c1) + w[1].times(s1);
    let d2 = radial.times(radial) + h.times(h);
    let dist = sqrt(d2);
    if dist > outer + config.reach_tolerance {
        return Err(IkError::Unreachable {
            distance: to_f32(dist - outer),
        });
    }
    if dist + config.reach_tolerance < inner {
        return Err(IkError::Unreachable {
            distance: to_f32(dist - inner),
        });
    }
    let s3 = (a2.times(a2) + a3.times(a3) - d2)
        .quotient(from_f64::<T>(2.0).times(a2).times(a3))
        .clamp(-T::one(), T::one());
    let c3_abs = sqrt(T::one() - s3.times(s3));
    // What depends on the elbow alone, computed once for both bases: q3, and the angle
    // the forearm makes with the shoulder-to-wrist line. Elbow straight: up and down
    // coincide, and one is kept.
    // The two elbows mirror c3: one arctangent serves both q3.
    let (q3_up, q3_down) = s3.arctan2_mirrored(c3_abs);
    let elbows = [(Elbow::Up, c3_abs, q3_up), (Elbow::Down, -c3_abs, q3_down)]
        .map(|(elbow, c3, q3)| (elbow, q3, atan2(a3.times(c3), a2 - a3.times(s3))));
    let elbows = if c3_abs.is_zero() {
        &elbows[..1]
    } else {
        &elbows[..]
    };
    for base in [Base::Front, Base::Back] {
        let (q1, sign) = match base {
            Base::Front => (q1_front, T::one()),
            Base::Back => (wrap_angle(q1_front + T::pi()), -T::one()),
        };
        if bases == Bases::WithinLimits && (q1 < robot.lower[0] || q1 > robot.upper[0]) {
            continue;
        }
        // In the flipped base the arm's radial axis points the other way.
        let rad = radial.times(sign);
        let ar = (a[0].times(c1) + a[1].times(s1)).times(sign);
        let q234 = atan2(-a[2], ar);
        let (s234, c234) = q234.sincos();
        // The front base's q1 is q1_front: its sine and cosine are known.
        let (sq1, cq1) = match base {
            Base::Front => (s1, c1),
            Base::Back => q1.sincos(),
        };
        let basis = euler_rotation(sq1, cq1, -s234, c234, T::zero(), T::one());
        // The roll is that of the target's first axis in the basis' first two: two entries
        // of basis^T r, not all nine.
        let roll_x = column_dot(&basis, 0, r, 0);
        let roll_y = column_dot(&basis, 1, r, 0);
        let q5 = atan2(roll_y, roll_x);
        let to_wrist = atan2(rad, h);
        for &(elbow, q3, forearm) in elbows {
            let q2 = to_wrist - forearm;
            let q4 = q234 - q2 - q3;
            let q = Joints::from_fn(|i, _| match i {
                0 => q1,
                1 => wrap_angle(q2),
                2 => q3,
                3 => wrap_angle(q4),
                _ => wrap_angle(q5),
            });
            let violation = violation(robot, &q);
            // Capacity 4 is exactly the number of branches.
            let _ = out.branches.push(Branch {
                q,
                elbow,
                base,
                violation,
            });
        }
    }
    debug_assert!(out.branches.len() <= 4 && JOINTS == 5);
    Ok(())
}

/// Column `i` of `a` dotted with column `j` of `b`: entry (i, j) of a^T b.
fn column_dot<T: Real>(a: &Matrix3<T>, i: usize, b: &Matrix3<T>, j: usize) -> T {
    T::sum_of_products(a.column(i).iter().copied().zip(b.column(j).iter().copied()))
}

/// The largest entry of r^T r - I in magnitude, from its six distinct entries (r^T r is
/// symmetric). Finite entries whose products overflow give an infinite diagonal entry
/// (a sum of squares, each at least as large as any product in its column's dots), so a
/// NaN off the diagonal, which no comparison picks, never hides one.
fn orthonormality_deviation<T: Real>(r: &Matrix3<T>) -> T {
    let mut worst = T::zero();
    for i in 0..3 {
        for j in i..3 {
            let e = (column_dot(r, i, r, j) - if i == j { T::one() } else { T::zero() }).abs();
            if e > worst {
                worst = e;
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::tool_pose;
    use crate::test_rng::uniform;

    #[test]
    fn ik_of_fk_recovers_q_on_one_branch_and_every_branch_reproduces_the_pose() {
        let r = Robot::<f64>::lynx();
        let mut seed = 11u64;
        let cfg = IkConfig::default();
        for _ in 0..2000 {
            let q =
                Joints::from_fn(|i, _| r.lower[i] + (r.upper[i] - r.lower[i]) * uniform(&mut seed));
            let pose = tool_pose(&r, &q);
            let sol = solve(&r, &pose, &cfg).unwrap();
            let found = sol.branches.iter().any(|b| (b.q - q).amax() < 1e-9);
            assert!(found, "q = {q:?} not among {:?}", sol.branches);
            for b in sol.branches.iter() {
                let p = tool_pose(&r, &b.q);
                assert!((p.translation - pose.translation).amax() < 1e-9);
                assert!(
                    (p.rotation - pose.rotation).amax() < 1e-9,
                    "{:?} {:?}",
                    b.base,
                    b.elbow
                );
                assert_eq!(b.within_limits(), r.within_limits(&b.q));
            }
            let best = sol.nearest_within_limits(&q).unwrap();
            assert!((best.q - q).amax() < 1e-9);
        }
    }

    #[test]
    fn solving_the_bases_within_limits_picks_the_branch_the_full_solve_picks() {
        // Joint 1 widened past pi - 1.4 in the second robot, so that a back base can be
        // within its limits and a front one outside them.
        let lynx = Robot::<f64>::lynx();
        let mut wide = lynx;
        (wide.lower[0], wide.upper[0]) = (-2.6, 2.6);
        let cfg = IkConfig::default();
        let mut seed = 7u64;
        let (mut pruned_any, mut back_kept) = (false, false);
        for r in [&lynx, &wide] {
            for _ in 0..1000 {
                let q = Joints::from_fn(|i, _| {
                    r.lower[i] + (r.upper[i] - r.lower[i]) * uniform(&mut seed)
                });
                let reference = Joints::from_fn(|i, _| q[i] + 0.3 * (uniform(&mut seed) - 0.5));
                let pose = tool_pose(r, &q);
                let full = solve(r, &pose, &cfg).unwrap();
                let some = solve_bases(r, &pose, &cfg, Bases::WithinLimits).unwrap();
                for b in some.branches.iter() {
                    assert!(b.q[0] >= r.lower[0] && b.q[0] <= r.upper[0], "{:?}", b.q);
                    back_kept |= b.base == Base::Back;
                }
                pruned_any |= some.branches.len() < full.branches.len();
                assert_eq!(
                    some.nearest_within_limits(&reference).map(|b| b.q).ok(),
                    full.nearest_within_limits(&reference).map(|b| b.q).ok(),
                    "q = {q:?}"
                );
            }
        }
        assert!(pruned_any && back_kept);
    }

    #[test]
    fn unreachable_pose_reports_how_far() {
        let r = Robot::<f64>::lynx();
        let mut pose = tool_pose(&r, &Joints::zeros());
        // Straight up at q = 0 the wrist centre is at (a3, 0, d1 + a2): push it out by 50 mm.
        let dir = Vector3::new(r.a3, 0.0, r.a2).normalize();
        let extra = (r.a2 + r.a3) - (r.a3.hypot(r.a2)) + 0.05;
        pose.translation += dir * extra;
        match solve(&r, &pose, &IkConfig::default()) {
            Err(IkError::Unreachable { distance }) => {
                assert!((distance - 0.05).abs() < 1e-9, "{distance}")
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn orientation_out_of_the_arms_plane_is_infeasible_with_its_angle() {
        let r = Robot::<f64>::lynx();
        let q = Joints::from_row_slice(&[0.4, 0.3, 0.2, 0.1, 0.0]);
        let mut pose = tool_pose(&r, &q);
        // Yaw the tool by 0.1 rad about the vertical through the tool point.
        let yaw = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.1);
        pose.rotation = yaw.matrix() * pose.rotation;
        match solve(&r, &pose, &IkConfig::default()) {
            Err(IkError::OrientationInfeasible { angle, .. }) => {
                assert!(angle > 0.05 && angle < 0.11, "{angle}")
            }
            other => panic!("{other:?}"),
        }
    }

    /// A pose whose approach leaves the arm's plane by `angle`: the wrist centre on the x
    /// axis, the approach in the y-z plane. Then the plane's normal n (the IK's, through the
    /// wrist centre and the approach's horizontal part scaled by a3) gives
    /// a . n = a_y w_x / hypot(w_x, a3 a_y), solved here for a_y.
    fn tilted_out_of_the_plane<T: Real>(angle: f64) -> (Robot<T>, Pose<T>) {
        let robot = Robot::<T>::lynx();
        let (wx, wz, a3) = (0.2, 0.15, to_f32(robot.a3) as f64);
        let s = angle.sin();
        let ay = s * wx / (wx * wx - s * s * a3 * a3).sqrt();
        let az = -(1.0 - ay * ay).sqrt();
        let d5 = to_f32(robot.d5) as f64;
        let rotation = [[1.0, 0.0, 0.0], [0.0, az, ay], [0.0, -ay, az]];
        let pose = Pose {
            rotation: Matrix3::from_fn(|i, j| from_f64(rotation[i][j])),
            translation: Vector3::new(wx, d5 * ay, wz + d5 * az).map(from_f64),
        };
        (robot, pose)
    }

    fn out_of_plane_angles_are_judged_by_their_arcsine<T: Real>() {
        // A tolerance wide enough that the sine and the angle fall on either side of it.
        let config = IkConfig {
            orientation_tolerance: from_f64::<T>(0.5),
            ..IkConfig::default()
        };
        // sin 0.51 = 0.488 is within 0.5, the angle is not.
        let (robot, pose) = tilted_out_of_the_plane::<T>(0.51);
        match solve(&robot, &pose, &config) {
            Err(IkError::OrientationInfeasible { angle, .. }) => {
                assert!((angle - 0.51).abs() < 1e-3, "{angle}")
            }
            other => panic!("{other:?}"),
        }
        let (robot, pose) = tilted_out_of_the_plane::<T>(0.45);
        let within = solve(&robot, &pose, &config);
        assert!(
            !matches!(within, Err(IkError::OrientationInfeasible { .. })),
            "{within:?}"
        );
    }

    #[test]
    fn an_angle_out_of_the_plane_beyond_tolerance_is_refused_though_its_sine_is_within() {
        out_of_plane_angles_are_judged_by_their_arcsine::<f64>();
        out_of_plane_angles_are_judged_by_their_arcsine::<f32>();
        out_of_plane_angles_are_judged_by_their_arcsine::<crate::scalar::Fixed>();
    }

    #[test]
    fn a_wrist_centre_on_the_base_axis_with_a_vertical_approach_gives_q1_zero() {
        let r = Robot::<f64>::lynx();
        // Within 1e-6 of the axis in both parts, the approach straight down.
        let w = Vector3::new(3e-7, -2e-7, r.d1 + 0.2);
        let pose = Pose {
            rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0),
            translation: w - Vector3::new(0.0, 0.0, r.d5),
        };
        let solutions = solve(&r, &pose, &IkConfig::default()).unwrap();
        let fronts = solutions.branches.iter().filter(|b| b.base == Base::Front);
        assert!(fronts.clone().count() > 0);
        for b in fronts {
            assert_eq!(b.q[0], 0.0, "{b:?}");
        }
    }

    #[test]
    fn limits_are_reported_per_branch_and_when_none_fits() {
        let r = Robot::<f64>::lynx();
        // q2 beyond its upper limit 1.4 but reachable geometrically.
        let q = Joints::from_row_slice(&[0.0, 1.5, 0.3, 0.0, 0.0]);
        let sol = solve(&r, &tool_pose(&r, &q), &IkConfig::default()).unwrap();
        let b = sol
            .branches
            .iter()
            .find(|b| (b.q - q).amax() < 1e-9)
            .unwrap();
        let v = b.violation.unwrap();
        assert_eq!(v.joint, 1);
        assert!((v.limit - 1.4).abs() < 1e-6 && (v.value - 1.5).abs() < 1e-9);
        if let Err(e) = sol.nearest_within_limits(&q) {
            assert!(matches!(e, IkError::OutsideLimits(_)));
            assert!(std::format!("{e}").contains("limit"));
        }
    }

    #[test]
    fn non_finite_and_non_rotation_poses_are_refused() {
        let r = Robot::<f64>::lynx();
        let mut pose = tool_pose(&r, &Joints::zeros());
        pose.translation[1] = f64::NAN;
        assert_eq!(
            solve(&r, &pose, &IkConfig::default()),
            Err(IkError::NotFinite {
                field: "translation",
                index: 1
            })
        );
        let mut pose = tool_pose(&r, &Joints::zeros());
        pose.rotation *= 1.1;
        assert!(matches!(
            solve(&r, &pose, &IkConfig::default()),
            Err(IkError::NotARotation { .. })
        ));
        // Unit columns that are not orthogonal: only the off-diagonal entries tell.
        let mut pose = tool_pose(&r, &Joints::zeros());
        let sheared = (pose.rotation.column(2) + pose.rotation.column(0) * 0.1).normalize();
        pose.rotation.set_column(2, &sheared);
        assert!(matches!(
            solve(&r, &pose, &IkConfig::default()),
            Err(IkError::NotARotation { deviation, .. }) if (deviation - 0.0995).abs() < 1e-3
        ));
        // Finite entries whose products overflow (to infinity, and inf - inf off the
        // diagonal) are refused too.
        let mut pose = tool_pose(&r, &Joints::zeros());
        pose.rotation
            .set_column(0, &Vector3::new(1e200, -1e200, 0.0));
        pose.rotation
            .set_column(1, &Vector3::new(1e200, 1e200, 0.0));
        assert!(matches!(
            solve(&r, &pose, &IkConfig::default()),
            Err(IkError::NotARotation { deviation, .. }) if deviation.is_infinite()
        ));
        let mut pose = tool_pose(&r, &Joints::zeros());
        pose.translation[0] = 1e30;
        assert!(matches!(
            solve(&r, &pose, &IkConfig::default()),
            Err(IkError::Unreachable { .. })
        ));
    }
}
