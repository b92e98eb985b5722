//! Rigid transforms in plain `f64` arrays, so that callers need not depend on rapier's math.

use serde::{Deserialize, Serialize};

/// A rigid transform: `p_parent = rotation * p_child + translation`.
///
/// `rotation` is row-major (`rotation[row][col]`). When read from a scenario file the
/// rotation may be left out (identity).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation matrix, row-major.
    #[serde(default = "identity3")]
    pub rotation: [[f64; 3]; 3],
    /// Translation in metres.
    pub translation: [f64; 3],
}

fn identity3() -> [[f64; 3]; 3] {
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0, 0.0, 0.0],
    };

    /// A pure translation.
    pub fn from_translation(translation: [f64; 3]) -> Self {
        Self {
            rotation: identity3(),
            translation,
        }
    }

    /// A pose from a translation and URDF-style fixed-axis roll, pitch, yaw (radians):
    /// `R = Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn from_xyz_rpy(translation: [f64; 3], rpy: [f64; 3]) -> Self {
        let [r, p, y] = rpy;
        let (sr, cr) = r.sin_cos();
        let (sp, cp) = p.sin_cos();
        let (sy, cy) = y.sin_cos();
        Self {
            rotation: [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ],
            translation,
        }
    }

    /// A rotation of `angle` radians about a unit `axis` (Rodrigues), no translation.
    pub fn from_axis_angle(axis: [f64; 3], angle: f64) -> Self {
        let [x, y, z] = axis;
        let (s, c) = angle.sin_cos();
        let t = 1.0 - c;
        Self {
            rotation: [
                [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
                [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
                [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
            ],
            translation: [0.0; 3],
        }
    }

    /// The composition `self * other` (apply `other` first).
    pub fn compose(&self, other: &Pose) -> Pose {
        let mut rotation = [[0.0; 3]; 3];
        for (row, out) in self.rotation.iter().zip(rotation.iter_mut()) {
            for (col, cell) in out.iter_mut().enumerate() {
                *cell = row
                    .iter()
                    .zip(other.rotation.iter())
                    .map(|(a, o)| a * o[col])
                    .sum();
            }
        }
        Pose {
            rotation,
            translation: self.transform_point(other.translation),
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let r = &self.rotation;
        let rotation = [
            [r[0][0], r[1][0], r[2][0]],
            [r[0][1], r[1][1], r[2][1]],
            [r[0][2], r[1][2], r[2][2]],
        ];
        let t = self.translation;
        let translation = [
            -(rotation[0][0] * t[0] + rotation[0][1] * t[1] + rotation[0][2] * t[2]),
            -(rotation[1][0] * t[0] + rotation[1][1] * t[1] + rotation[1][2] * t[2]),
            -(rotation[2][0] * t[0] + rotation[2][1] * t[1] + rotation[2][2] * t[2]),
        ];
        Pose {
            rotation,
            translation,
        }
    }

    /// Applies the transform to a point.
    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        let t = self.translation;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + t[2],
        ]
    }

    /// Rotates a vector (no translation).
    pub fn transform_vector(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }

    /// Are all entries finite?
    pub fn is_finite(&self) -> bool {
        self.translation.iter().all(|v| v.is_finite())
            && self.rotation.iter().flatten().all(|v| v.is_finite())
    }

    /// The largest absolute difference between the entries of two poses (translation in
    /// metres, rotation entries dimensionless).
    pub fn max_abs_diff(&self, other: &Pose) -> (f64, f64) {
        let dt = self
            .translation
            .iter()
            .zip(other.translation.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let dr = self
            .rotation
            .iter()
            .flatten()
            .zip(other.rotation.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        (dt, dr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_matches_product_of_axis_rotations() {
        let rpy = [0.3, -0.7, 1.1];
        let composed = Pose::from_axis_angle([0.0, 0.0, 1.0], rpy[2])
            .compose(&Pose::from_axis_angle([0.0, 1.0, 0.0], rpy[1]))
            .compose(&Pose::from_axis_angle([1.0, 0.0, 0.0], rpy[0]));
        let (_, dr) = Pose::from_xyz_rpy([0.0; 3], rpy).max_abs_diff(&composed);
        assert!(dr < 1e-15, "{dr}");
    }

    #[test]
    fn inverse_undoes_compose() {
        let a = Pose::from_xyz_rpy([0.1, -0.2, 0.3], [0.4, 0.5, -0.6]);
        let (dt, dr) = a.compose(&a.inverse()).max_abs_diff(&Pose::IDENTITY);
        assert!(dt < 1e-15 && dr < 1e-15, "{dt} {dr}");
    }

    #[test]
    fn tool_rpy_of_the_urdf_gives_r0() {
        // rpy = (0, -pi/2, pi) is how the URDF spells R0 = [[0,0,1],[0,-1,0],[1,0,0]].
        let p = Pose::from_xyz_rpy(
            [0.0; 3],
            [0.0, -std::f64::consts::FRAC_PI_2, std::f64::consts::PI],
        );
        let r0 = Pose {
            rotation: [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]],
            translation: [0.0; 3],
        };
        let (_, dr) = p.max_abs_diff(&r0);
        assert!(dr < 1e-15, "{dr}");
    }
}
