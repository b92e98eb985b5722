//! Singularity analysis: singular values, rank with a stated tolerance, manipulability, and
//! which singularity the arm is at.
//!
//! For this arm (ARCHITECTURE.md, erratum 6) det(J^T J) = a2^2 a3^2 cos^2(q3) (K^2 + c234^2) with
//! K = s2 a2 + c23 a3 + c234 d5. J loses rank at
//! - the **elbow** singularity, q3 = +-pi/2 (upper arm and forearm in line), rank 4;
//! - the **wrist over the base**: c234 = 0 and s2 a2 + c23 a3 = 0, the approach axis
//!   vertical on the base axis so joints 1 and 5 turn about one line, rank 4;
//! - **both** at once, rank 3 (the seed's section 4.3 cases).
//!
//! The tool point alone on the base axis is not a singularity of the 6x5 J (it is one of
//! the 3x5 position part).
//!
//! Singular values come from one-sided (Hestenes) Jacobi rotations on J itself, so they keep
//! the precision of J (no squaring) and need only `sqrt` and division: safe in fixed point.

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use core::cmp::Ordering;

use crate::fk::Trig;
use crate::jacobian::{Jacobian, jacobian_from_trig};
use crate::robot::{JOINTS, Joints, Robot};
use crate::scalar::{Real, from_f64, hypot, sqrt};

/// Which singular configuration the arm is at (or near, within the tolerances).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SingularityKind {
    /// Full rank.
    None,
    /// q3 = +-pi/2: upper arm and forearm in line.
    Elbow,
    /// Approach axis vertical and on the base axis: joints 1 and 5 aligned.
    WristOverBase,
    /// Both at once.
    Both,
}

impl SingularityKind {
    /// The name used in reports and JSON: `none`, `elbow`, `wrist_over_base`, `both`.
    pub fn name(&self) -> &'static str {
        match self {
            SingularityKind::None => "none",
            SingularityKind::Elbow => "elbow",
            SingularityKind::WristOverBase => "wrist_over_base",
            SingularityKind::Both => "both",
        }
    }
}

/// Tolerances of the analysis, stated once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances<T: Real> {
    /// Singular values at or below this count as zero for the rank (mixed units of J).
    pub rank: T,
    /// |cos q3| and |cos(q2 + q3 + q4)| below this count as zero (about the angle from
    /// the singular configuration, rad).
    pub angle: T,
    /// |s2 a2 + c23 a3| below this counts as the wrist centre on the base axis (m).
    pub length: T,
}

impl<T: Real> Default for Tolerances<T> {
    fn default() -> Self {
        // 1e-3 separates the singular directions from rounding in every supported scalar
        // (f32 and I16F16 leave ~1e-5 on a zero singular value) while a configuration
        // 1 mrad from the elbow singularity still counts as full rank (sigma ~1e-3 there).
        Tolerances {
            rank: from_f64(1e-3),
            angle: from_f64(1e-3),
            length: from_f64(1e-3),
        }
    }
}

/// The result of an analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Analysis<T: Real> {
    /// Singular values of J, largest first.
    pub singular_values: [T; JOINTS],
    /// Number of singular values above the rank tolerance.
    pub rank: usize,
    /// Yoshikawa's manipulability sqrt(det(J^T J)) = product of the singular values.
    pub manipulability: T,
    /// The smallest singular value.
    pub sigma_min: T,
    /// The singular configuration the arm is at, from the geometric conditions.
    pub kind: SingularityKind,
}

/// Singular values of a 6x5 matrix, largest first (one-sided Jacobi, fixed sweep count).
pub fn singular_values<T: Real>(j: &Jacobian<T>) -> [T; JOINTS] {
    let mut a = *j;
    let tiny: T = from_f64(1e-12);
    let limit: T = from_f64(100.0);
    for _sweep in 0..10 {
        for p in 0..JOINTS {
            for q in (p + 1)..JOINTS {
                let alpha = a.column(p).norm_squared();
                let beta = a.column(q).norm_squared();
                let gamma = a.column(p).dot(&a.column(q));
                if gamma.abs() <= tiny + (alpha * beta).sqrt() * from_f64::<T>(1e-15) {
                    continue;
                }
                let d = beta - alpha;
                // t = tan of the rotation angle; for a steep ratio use its first-order form
                // so no quotient leaves the fixed-point range.
                let t = if d.abs() > limit * gamma.abs() {
                    gamma / d
                } else {
                    let zeta = d / (gamma + gamma);
                    let sign = if zeta < T::zero() {
                        -T::one()
                    } else {
                        T::one()
                    };
                    sign / (zeta.abs() + hypot(zeta, T::one()))
                };
                let c = T::one() / hypot(t, T::one());
                let s = c * t;
                for r in 0..6 {
                    let (x, y) = (a[(r, p)], a[(r, q)]);
                    a[(r, p)] = c * x - s * y;
                    a[(r, q)] = s * x + c * y;
                }
            }
        }
    }
    let mut sv: [T; JOINTS] = core::array::from_fn(|i| sqrt(a.column(i).norm_squared()));
    sv.sort_unstable_by(|x, y| y.partial_cmp(x).unwrap_or(Ordering::Equal));
    sv
}

/// The geometric singularity conditions at precomputed sines and cosines.
pub fn kind_from_trig<T: Real>(
    robot: &Robot<T>,
    t: &Trig<T>,
    tol: &Tolerances<T>,
) -> SingularityKind {
    let elbow = t.c3.abs() < tol.angle;
    let wrist = t.c234.abs() < tol.angle && (t.s2 * robot.a2 + t.c23 * robot.a3).abs() < tol.length;
    match (elbow, wrist) {
        (false, false) => SingularityKind::None,
        (true, false) => SingularityKind::Elbow,
        (false, true) => SingularityKind::WristOverBase,
        (true, true) => SingularityKind::Both,
    }
}

/// The closed form sqrt(det(J^T J)) = a2 a3 |c3| sqrt(K^2 + c234^2) (ARCHITECTURE.md, erratum 6).
pub fn manipulability_closed_form<T: Real>(robot: &Robot<T>, t: &Trig<T>) -> T {
    let k = crate::fk::reach(robot, t);
    robot.a2 * robot.a3 * t.c3.abs() * hypot(k, t.c234)
}

/// Analyses the Jacobian at `q`.
pub fn analyse<T: Real>(robot: &Robot<T>, q: &Joints<T>, tol: &Tolerances<T>) -> Analysis<T> {
    let t = Trig::new(q);
    let j = jacobian_from_trig(robot, &t);
    let singular_values = singular_values(&j);
    let rank = singular_values.iter().filter(|&&s| s > tol.rank).count();
    let manipulability = singular_values.iter().fold(T::one(), |acc, &s| acc * s);
    let sigma_min = singular_values.last().copied().unwrap_or_else(T::zero);
    Analysis {
        singular_values,
        rank,
        manipulability,
        sigma_min,
        kind: kind_from_trig(robot, &t, tol),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::uniform;
    use core::f64::consts::FRAC_PI_2;

    fn at(q: [f64; 5]) -> Analysis<f64> {
        analyse(
            &Robot::lynx(),
            &Joints::from_row_slice(&q),
            &Tolerances::default(),
        )
    }

    #[test]
    fn the_seeds_singular_configurations_have_rank_three() {
        // Section 4.3: q3 = +-pi/2 with the arm straight up: elbow and wrist over base.
        for q3 in [FRAC_PI_2, -FRAC_PI_2] {
            let a = at([0.0, 0.0, q3, 0.0, 0.0]);
            assert_eq!(a.rank, 3, "{:?}", a.singular_values);
            assert_eq!(a.kind, SingularityKind::Both);
        }
    }

    #[test]
    fn elbow_alone_has_rank_four() {
        let a = at([0.0, 0.5, -FRAC_PI_2, 0.0, 0.0]);
        assert_eq!(a.rank, 4, "{:?}", a.singular_values);
        assert_eq!(a.kind, SingularityKind::Elbow);
    }

    #[test]
    fn wrist_over_base_alone_has_rank_four() {
        // s2 a2 + c23 a3 = 0 and c234 = 0 with q3 away from +-pi/2: q2 = -0.4, choose q3 so
        // the wrist centre lies on the base axis, then q4 makes the approach axis vertical.
        let r = Robot::<f64>::lynx();
        let q2 = -0.4f64;
        // c23 = -s2 a2 / a3.
        let q23 = (-(q2.sin()) * r.a2 / r.a3).acos();
        let q3 = q23 - q2;
        let q4 = -FRAC_PI_2 - q23;
        let a = at([0.0, q2, q3, q4, 0.0]);
        assert_eq!(a.kind, SingularityKind::WristOverBase);
        assert_eq!(a.rank, 4, "{:?}", a.singular_values);
    }

    #[test]
    fn tool_on_the_base_axis_is_not_a_singularity_of_the_full_jacobian() {
        // Tool point over the base axis with the approach axis tilted: K = 0, c234 != 0.
        let r = Robot::<f64>::lynx();
        let (q2, q3) = (-0.3f64, 0.9f64);
        // Solve q4 so that s2 a2 + c23 a3 + c234 d5 = 0.
        let rest = q2.sin() * r.a2 + (q2 + q3).cos() * r.a3;
        let q234 = (-rest / r.d5).clamp(-1.0, 1.0).acos();
        let a = at([0.0, q2, q3, q234 - q2 - q3, 0.0]);
        assert_eq!(a.rank, 5, "{:?}", a.singular_values);
        assert_eq!(a.kind, SingularityKind::None);
    }

    #[test]
    fn singular_values_and_manipulability_match_eigenvalues_and_the_closed_form() {
        let r = Robot::<f64>::lynx();
        let mut seed = 3u64;
        for _ in 0..300 {
            let q =
                Joints::from_fn(|i, _| r.lower[i] + (r.upper[i] - r.lower[i]) * uniform(&mut seed));
            let t = Trig::new(&q);
            let j = jacobian_from_trig(&r, &t);
            let mut eig: std::vec::Vec<f64> = (j.transpose() * j)
                .symmetric_eigenvalues()
                .iter()
                .map(|&e| e.max(0.0).sqrt())
                .collect();
            eig.sort_by(|a, b| b.partial_cmp(a).unwrap());
            let a = analyse(&r, &q, &Tolerances::default());
            for (s, e) in a.singular_values.iter().zip(eig.iter()) {
                assert!((s - e).abs() < 1e-7, "{:?} vs {eig:?}", a.singular_values);
            }
            let closed = manipulability_closed_form(&r, &t);
            assert!(
                (a.manipulability - closed).abs() < 1e-12,
                "{} vs {closed}",
                a.manipulability
            );
        }
    }
}
