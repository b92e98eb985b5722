//! The analytic 6x5 geometric Jacobian: rows (v, omega), both in frame 0, reference point
//! the tool point; and the same in the arm's plane ([`PlaneJacobian`]), where half its
//! entries are zero.
//!
//! Columns, with K the tool's distance from the base axis and Z its height above the
//! shoulder (the seed's pre-lab result, with Table 2's joint 4 and 5 entries corrected:
//! ARCHITECTURE.md, erratum 5):
//!
//! ```text
//! J1 = (-s1 K, c1 K, 0 | 0, 0, 1)
//! J2 = (c1 Z, s1 Z, -K | -s1, c1, 0)
//! J3 = (c1 Z3, s1 Z3, -K3 | -s1, c1, 0)     Z3 = -s23 a3 - s234 d5, K3 = c23 a3 + c234 d5
//! J4 = (-c1 s234 d5, -s1 s234 d5, -c234 d5 | -s1, c1, 0)
//! J5 = (0, 0, 0 | c1 c234, s1 c234, -s234)  (joint 5 turns about the approach axis)
//! ```

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use nalgebra::{SMatrix, SVector};

use crate::fk::{Trig, height_above_shoulder, reach};
use crate::robot::{JOINTS, Joints, Robot};
use crate::scalar::Real;

/// The 6x5 Jacobian.
pub type Jacobian<T> = SMatrix<T, 6, JOINTS>;

/// A twist (v, omega) of the tool point in frame 0 (m/s, rad/s).
pub type Twist<T> = SVector<T, 6>;

/// The Jacobian in the arm's plane: frame 0 turned by q1 about its z axis, x along the
/// arm's reach, y across it. There its columns are
///
/// ```text
/// J1 = (0, K, 0 | 0, 0, 1)
/// J2 = (Z, 0, -K | 0, 1, 0)
/// J3 = (Z3, 0, -K3 | 0, 1, 0)
/// J4 = (Z4, 0, -K4 | 0, 1, 0)      Z4 = -s234 d5, K4 = c234 d5
/// J5 = (0, 0, 0 | c234, 0, -s234)
/// ```
///
/// so joints 2 to 4 act only on rows (vx, vz, wy) and joints 1 and 5 only on the other
/// three: J^T J splits into a 3x3 and a 2x2 block, which the solver in the plane
/// ([`crate::twist::solve_each_in_plane`]) uses. Exact zeros, for any link lengths: the
/// pitch axes are parallel, across the plane that holds the base axis and the approach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneJacobian<T: Real> {
    /// sin q1 and cos q1: the turn from the plane back to frame 0.
    pub s1: T,
    /// cos q1.
    pub c1: T,
    /// The tool point's distance from the base axis, and from joints 3 and 4 along the
    /// plane's x: K, K3, K4.
    pub k: [T; 3],
    /// The tool point's height above joints 2, 3 and 4: Z, Z3, Z4.
    pub z: [T; 3],
    /// sin and cos of q2 + q3 + q4: the approach axis (c234, 0, -s234) in the plane.
    pub s234: T,
    /// cos(q2 + q3 + q4).
    pub c234: T,
}

impl<T: Real> PlaneJacobian<T> {
    /// From precomputed sines and cosines.
    pub fn from_trig(robot: &Robot<T>, t: &Trig<T>) -> Self {
        PlaneJacobian {
            s1: t.s1,
            c1: t.c1,
            k: [
                reach(robot, t),
                t.c23 * robot.a3 + t.c234 * robot.d5,
                t.c234 * robot.d5,
            ],
            z: [
                height_above_shoulder(robot, t),
                -(t.s23 * robot.a3 + t.s234 * robot.d5),
                -(t.s234 * robot.d5),
            ],
            s234: t.s234,
            c234: t.c234,
        }
    }

    /// The columns in the plane (column c is joint c + 1's twist, rows v then omega).
    pub fn columns(&self) -> [[T; 6]; JOINTS] {
        let (o, z) = (T::one(), T::zero());
        let (k, h) = (&self.k, &self.z);
        [
            [z, k[0], z, z, z, o],
            [h[0], z, -k[0], z, o, z],
            [h[1], z, -k[1], z, o, z],
            [h[2], z, -k[2], z, o, z],
            [z, z, z, self.c234, z, -self.s234],
        ]
    }

    /// The Jacobian in frame 0: each column's x and y turned by q1.
    pub fn in_frame_0(&self) -> Jacobian<T> {
        let (s1, c1) = (self.s1, self.c1);
        let (k, h) = (&self.k, &self.z);
        let zero = T::zero();
        Jacobian::from_row_slice(&[
            -s1 * k[0],
            c1 * h[0],
            c1 * h[1],
            c1 * h[2],
            zero, //
            c1 * k[0],
            s1 * h[0],
            s1 * h[1],
            s1 * h[2],
            zero, //
            zero,
            -k[0],
            -k[1],
            -k[2],
            zero, //
            zero,
            -s1,
            -s1,
            -s1,
            c1 * self.c234, //
            zero,
            c1,
            c1,
            c1,
            s1 * self.c234, //
            T::one(),
            zero,
            zero,
            zero,
            -self.s234,
        ])
    }

    /// A frame-0 twist in the plane: its v and omega turned by -q1 about z.
    pub fn to_plane(&self, xi: &[T; 6]) -> [T; 6] {
        turned(xi, self.c1, -self.s1)
    }

    /// A twist in the plane, in frame 0: turned back by q1.
    pub fn to_frame_0(&self, xi: &[T; 6]) -> [T; 6] {
        turned(xi, self.c1, self.s1)
    }
}

/// `xi`'s v and omega turned about z by the angle whose cosine and sine are `c` and `s`.
fn turned<T: Real>(xi: &[T; 6], c: T, s: T) -> [T; 6] {
    let turn = |x: T, y: T| {
        (
            T::sum_of_products([(c, x), (-s, y)]),
            T::sum_of_products([(s, x), (c, y)]),
        )
    };
    let (vx, vy) = turn(xi[0], xi[1]);
    let (wx, wy) = turn(xi[3], xi[4]);
    [vx, vy, xi[2], wx, wy, xi[5]]
}

/// The Jacobian from precomputed sines and cosines.
pub fn jacobian_from_trig<T: Real>(robot: &Robot<T>, t: &Trig<T>) -> Jacobian<T> {
    PlaneJacobian::from_trig(robot, t).in_frame_0()
}

/// The Jacobian at `q`.
pub fn jacobian<T: Real>(robot: &Robot<T>, q: &Joints<T>) -> Jacobian<T> {
    jacobian_from_trig(robot, &Trig::new(q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::tool_pose;
    use crate::test_rng::uniform;
    use nalgebra::{Matrix3, Vector3};

    /// omega from R(q + h e_i) R(q - h e_i)^T = exp(2h [omega]x): the rotation's log, taken
    /// from the skew part (accurate to O(angle^3) for the tiny angles here; an acos-based
    /// log loses half the digits).
    fn log_so3(m: &Matrix3<f64>) -> Vector3<f64> {
        let a = (m - m.transpose()) * 0.5;
        let w = Vector3::new(a[(2, 1)], a[(0, 2)], a[(1, 0)]);
        // sin(angle) * axis -> angle * axis.
        let s = w.norm();
        if s > 0.0 { w * (s.asin() / s) } else { w }
    }

    #[test]
    fn jacobian_matches_central_differences_of_fk_at_1000_configurations() {
        let r = Robot::<f64>::lynx();
        let mut seed = 7u64;
        let h = 1e-6;
        let mut worst = 0.0f64;
        for _ in 0..1000 {
            let q =
                Joints::from_fn(|i, _| r.lower[i] + (r.upper[i] - r.lower[i]) * uniform(&mut seed));
            let j = jacobian(&r, &q);
            for i in 0..5 {
                let mut qp = q;
                let mut qm = q;
                qp[i] += h;
                qm[i] -= h;
                let (pp, pm) = (tool_pose(&r, &qp), tool_pose(&r, &qm));
                let v = (pp.translation - pm.translation) / (2.0 * h);
                let w = log_so3(&(pp.rotation * pm.rotation.transpose())) / (2.0 * h);
                for row in 0..3 {
                    worst = worst.max((j[(row, i)] - v[row]).abs());
                    worst = worst.max((j[(row + 3, i)] - w[row]).abs());
                }
            }
        }
        assert!(worst < 1e-8, "worst column error {worst}");
    }

    #[test]
    fn table2_single_joint_twists_at_zero() {
        // Table 2, erratum 5 (ARCHITECTURE.md): joint 4 moves the tool point down by d5 per rad,
        // joint 5 turns about x0 and moves nothing.
        let r = Robot::<f64>::lynx();
        let j = jacobian(&r, &Joints::zeros());
        let (a2, a3, d5) = (r.a2, r.a3, r.d5);
        let want = [
            [0.0, a3 + d5, 0.0, 0.0, 0.0, 1.0],
            [a2, 0.0, -(a3 + d5), 0.0, 1.0, 0.0],
            [0.0, 0.0, -(a3 + d5), 0.0, 1.0, 0.0],
            [0.0, 0.0, -d5, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        ];
        for (col, w) in want.iter().enumerate() {
            for (row, &x) in w.iter().enumerate() {
                assert!(
                    (j[(row, col)] - x).abs() < 1e-12,
                    "J[{row},{col}] = {} want {x}",
                    j[(row, col)]
                );
            }
        }
    }
}
