//! Forward kinematics: the tool pose and every joint origin, in frame 0.
//!
//! Frame 0 is on the mounting surface under joint 1, z up, x forward at q1 = 0, so the
//! tool height includes d1 (the seed omits it: ARCHITECTURE.md, erratum 1). The tool frame is
//! DH frame 5 at the gripper centre: z is the approach axis, and joint 5 turns about it.
//! The closed form used here (checked against the DH chain in the tests):
//!
//! ```text
//! K  = s2 a2 + c23 a3 + c234 d5             (distance of the tool from the base axis)
//! o  = (c1 K, s1 K, d1 + c2 a2 - s23 a3 - s234 d5)
//! R  = R0 Rx(q1) Ry(-(q2 + q3 + q4)) Rz(q5),  R0 = [[0,0,1],[0,-1,0],[1,0,0]]
//! ```

#![allow(
    clippy::indexing_slicing,
    reason = "static nalgebra matrices indexed by constants or by loops over their own dimensions: cannot panic"
)]

use nalgebra::{Matrix3, Vector3};

use crate::robot::{Joints, Robot};
use crate::scalar::Real;

/// A rigid pose: rotation and position, both in frame 0 (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose<T: Real> {
    /// Rotation matrix (columns: the frame's x, y, z axes in frame 0).
    pub rotation: Matrix3<T>,
    /// Origin (m).
    pub translation: Vector3<T>,
}

impl<T: Real> Pose<T> {
    /// The 4x4 homogeneous matrix, row-major.
    pub fn to_homogeneous(&self) -> [[T; 4]; 4] {
        let r = &self.rotation;
        let p = &self.translation;
        let (z, o) = (T::zero(), T::one());
        [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)], p[0]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)], p[1]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)], p[2]],
            [z, z, z, o],
        ]
    }

    /// The approach axis (the tool's z) in frame 0.
    pub fn approach(&self) -> Vector3<T> {
        self.rotation.column(2).into_owned()
    }
}

/// Sines and cosines of the joint-angle sums every kinematic formula of this arm uses.
/// Computed once per configuration and shared by FK and the Jacobian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trig<T: Real> {
    /// sin, cos of q1.
    pub s1: T,
    /// cos q1.
    pub c1: T,
    /// sin q2.
    pub s2: T,
    /// cos q2.
    pub c2: T,
    /// sin q3.
    pub s3: T,
    /// cos q3.
    pub c3: T,
    /// sin(q2 + q3).
    pub s23: T,
    /// cos(q2 + q3).
    pub c23: T,
    /// sin(q2 + q3 + q4).
    pub s234: T,
    /// cos(q2 + q3 + q4).
    pub c234: T,
    /// sin q5.
    pub s5: T,
    /// cos q5.
    pub c5: T,
}

impl<T: Real> Trig<T> {
    /// Evaluates the sines and cosines at `q`.
    pub fn new(q: &Joints<T>) -> Self {
        let (s1, c1) = q[0].sincos();
        let (s2, c2) = q[1].sincos();
        let (s3, c3) = q[2].sincos();
        let (s23, c23) = (q[1] + q[2]).sincos();
        let (s234, c234) = (q[1] + q[2] + q[3]).sincos();
        let (s5, c5) = q[4].sincos();
        Trig {
            s1,
            c1,
            s2,
            c2,
            s3,
            c3,
            s23,
            c23,
            s234,
            c234,
            s5,
            c5,
        }
    }
}

/// The tool frame's rotation at q = 0: approach along +x0, x along +z0, y along -y0.
pub fn r0<T: Real>() -> Matrix3<T> {
    let (z, o) = (T::zero(), T::one());
    Matrix3::new(z, z, o, z, -o, z, o, z, z)
}

/// R0 Rx(theta) Ry(phi) Rz(psi) from the sines and cosines of the three angles: the seed's
/// Euler parametrisation of the tool orientation (its equation 3, checked in the tests).
pub fn euler_rotation<T: Real>(st: T, ct: T, sp: T, cp: T, ss: T, cs: T) -> Matrix3<T> {
    // `times` is `*` (the same bits) without the M0's 64-bit multiply calls: a few of these
    // rotations a tick. The negations stay on the factor, where `*` had them.
    Matrix3::new(
        (-ct).times(sp).times(cs) + st.times(ss),
        ct.times(sp).times(ss) + st.times(cs),
        ct.times(cp),
        (-ct).times(ss) - st.times(sp).times(cs),
        st.times(sp).times(ss) - ct.times(cs),
        cp.times(st),
        cp.times(cs),
        (-cp).times(ss),
        sp,
    )
}

/// Distance of the tool point from the base axis, K = s2 a2 + c23 a3 + c234 d5.
#[inline]
pub fn reach<T: Real>(robot: &Robot<T>, t: &Trig<T>) -> T {
    t.s2 * robot.a2 + t.c23 * robot.a3 + t.c234 * robot.d5
}

/// Height of the tool point above the shoulder axis, c2 a2 - s23 a3 - s234 d5.
#[inline]
pub fn height_above_shoulder<T: Real>(robot: &Robot<T>, t: &Trig<T>) -> T {
    t.c2 * robot.a2 - t.s23 * robot.a3 - t.s234 * robot.d5
}

/// The tool pose from precomputed sines and cosines.
pub fn tool_pose_from_trig<T: Real>(robot: &Robot<T>, t: &Trig<T>) -> Pose<T> {
    let k = reach(robot, t);
    let z = robot.d1 + height_above_shoulder(robot, t);
    // theta = q1, phi = -(q2 + q3 + q4), psi = q5 (ARCHITECTURE.md, erratum 3).
    let rotation = euler_rotation(t.s1, t.c1, -t.s234, t.c234, t.s5, t.c5);
    Pose {
        rotation,
        translation: Vector3::new(t.c1 * k, t.s1 * k, z),
    }
}

/// The tool pose (the gripper centre, DH frame 5) at `q`.
pub fn tool_pose<T: Real>(robot: &Robot<T>, q: &Joints<T>) -> Pose<T> {
    tool_pose_from_trig(robot, &Trig::new(q))
}

/// The origins of the kinematic chain, in frame 0, for plots and collision sketches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointOrigins<T: Real> {
    /// Frame 0: the base, on the mounting surface.
    pub base: Vector3<T>,
    /// The shoulder axis (joint 2), d1 above the base.
    pub shoulder: Vector3<T>,
    /// The elbow axis (joint 3).
    pub elbow: Vector3<T>,
    /// The wrist axis (joint 4), where joint 5's axis meets it: the wrist centre.
    pub wrist: Vector3<T>,
    /// The tool point (gripper centre).
    pub tool: Vector3<T>,
}

impl<T: Real> JointOrigins<T> {
    /// The points in chain order: base, shoulder, elbow, wrist, tool.
    pub fn points(&self) -> [Vector3<T>; 5] {
        [self.base, self.shoulder, self.elbow, self.wrist, self.tool]
    }
}

/// Every joint origin at `q`.
pub fn joint_origins<T: Real>(robot: &Robot<T>, q: &Joints<T>) -> JointOrigins<T> {
    let t = Trig::new(q);
    // Radial and vertical coordinates in the arm's plane, then rotated by q1.
    let place =
        |radial: T, height: T| Vector3::new(t.c1 * radial, t.s1 * radial, robot.d1 + height);
    let r_elbow = t.s2 * robot.a2;
    let h_elbow = t.c2 * robot.a2;
    let r_wrist = r_elbow + t.c23 * robot.a3;
    let h_wrist = h_elbow - t.s23 * robot.a3;
    let r_tool = r_wrist + t.c234 * robot.d5;
    let h_tool = h_wrist - t.s234 * robot.d5;
    JointOrigins {
        base: Vector3::zeros(),
        shoulder: place(T::zero(), T::zero()),
        elbow: place(r_elbow, h_elbow),
        wrist: place(r_wrist, h_wrist),
        tool: place(r_tool, h_tool),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::uniform;
    use nalgebra::Matrix4;

    fn dh(a: f64, alpha: f64, d: f64, theta: f64) -> Matrix4<f64> {
        let (st, ct) = theta.sincos();
        let (sa, ca) = alpha.sincos();
        Matrix4::new(
            ct,
            -st * ca,
            st * sa,
            a * ct,
            st,
            ct * ca,
            -ct * sa,
            a * st,
            0.0,
            sa,
            ca,
            d,
            0.0,
            0.0,
            0.0,
            1.0,
        )
    }

    /// The standard DH chain (ARCHITECTURE.md, DH table), multiplied out.
    fn dh_chain(r: &Robot<f64>, q: &Joints<f64>) -> Matrix4<f64> {
        use core::f64::consts::FRAC_PI_2 as H;
        dh(0.0, -H, r.d1, q[0])
            * dh(r.a2, 0.0, 0.0, q[1] - H)
            * dh(r.a3, 0.0, 0.0, q[2] + H)
            * dh(0.0, -H, 0.0, q[3] - H)
            * dh(0.0, 0.0, r.d5, q[4])
    }

    #[test]
    fn closed_form_equals_the_dh_chain() {
        let r = Robot::<f64>::lynx();
        let mut seed = 12345u64;
        let mut next = || uniform(&mut seed) * 6.0 - 3.0;
        for _ in 0..500 {
            let q = Joints::from_fn(|_, _| next());
            let m = dh_chain(&r, &q);
            let p = tool_pose(&r, &q);
            for i in 0..3 {
                assert!((m[(i, 3)] - p.translation[i]).abs() < 1e-12);
                for j in 0..3 {
                    assert!((m[(i, j)] - p.rotation[(i, j)]).abs() < 1e-12, "{q:?}");
                }
            }
            let o = joint_origins(&r, &q);
            assert!((o.tool - p.translation).norm() < 1e-12);
            assert!(((o.elbow - o.shoulder).norm() - r.a2).abs() < 1e-12);
            assert!(((o.wrist - o.elbow).norm() - r.a3).abs() < 1e-12);
        }
    }

    #[test]
    fn zero_configuration_matches_design() {
        let r = Robot::<f64>::lynx();
        let p = tool_pose(&r, &Joints::zeros());
        assert!(
            (p.translation - Vector3::new(0.187325 + 0.068, 0.0, 0.0762 + 0.14605)).norm() < 1e-7
        );
        assert_eq!(p.rotation, r0());
    }

    #[test]
    fn euler_rotation_is_r0_rx_ry_rz() {
        let (t, f, s) = (0.3f64, -0.7f64, 1.1f64);
        let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, t.cos(), -t.sin(), 0.0, t.sin(), t.cos());
        let ry = Matrix3::new(f.cos(), 0.0, f.sin(), 0.0, 1.0, 0.0, -f.sin(), 0.0, f.cos());
        let rz = Matrix3::new(s.cos(), -s.sin(), 0.0, s.sin(), s.cos(), 0.0, 0.0, 0.0, 1.0);
        let want = r0::<f64>() * rx * ry * rz;
        let got = euler_rotation(t.sin(), t.cos(), f.sin(), f.cos(), s.sin(), s.cos());
        assert!((want - got).norm() < 1e-14);
    }
}
