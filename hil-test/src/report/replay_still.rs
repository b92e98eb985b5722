//! A still of a run's replay for the index, drawn with plotters (no browser needed): the
//! page's scene from a 3/4 view, in perspective, faces filled back to front with flat
//! shading, at the run's most telling moment (the first contact, else the smallest
//! clearance, else the end).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;

use crate::report::replay::{Placed, Replay};
use lynx_plant::{Pose, Shape};

/// File name of the still inside the scenario's folder.
pub const STILL_FILE: &str = "replay.png";
/// Size of the still (px).
pub const STILL_SIZE: (u32, u32) = (320, 240);

const EYE: [f64; 3] = [0.62, -0.62, 0.5];
const TARGET: [f64; 3] = [0.12, 0.0, 0.12];
const FOV_DEG: f64 = 40.0;
const CYLINDER_SIDES: usize = 20;

const BACKGROUND: RGBColor = RGBColor(0xf4, 0xf6, 0xf8);
const ARM: RGBColor = RGBColor(0xe0, 0x7b, 0x00);
const BASE: RGBColor = RGBColor(0x8a, 0x8a, 0x8a);
const TABLE: RGBColor = RGBColor(0xc9, 0xbf, 0xae);
const PEDESTAL: RGBColor = RGBColor(0x6f, 0x6f, 0x6f);
const OBSTACLE: RGBColor = RGBColor(0x4f, 0x7c, 0xc4);
const PART: RGBColor = RGBColor(0x3a, 0xa6, 0x55);
const CONTACT: RGBColor = RGBColor(0xff, 0x00, 0xff);
const MEASURED: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
const REFERENCE: RGBColor = RGBColor(0x33, 0x33, 0x33);

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn unit(a: V3) -> V3 {
    let n = dot(a, a).sqrt().max(1e-12);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// A perspective look-at camera with z up.
struct Camera {
    eye: V3,
    right: V3,
    up: V3,
    forward: V3,
    scale: f64,
    centre: (f64, f64),
}

impl Camera {
    fn new((w, h): (u32, u32)) -> Self {
        let forward = unit(sub(TARGET, EYE));
        let right = unit(cross(forward, [0.0, 0.0, 1.0]));
        let up = cross(right, forward);
        let half_h = f64::from(h) / 2.0;
        Self {
            eye: EYE,
            right,
            up,
            forward,
            scale: half_h / (FOV_DEG.to_radians() / 2.0).tan(),
            centre: (f64::from(w) / 2.0, half_h),
        }
    }

    /// Pixel and depth of a world point.
    fn project(&self, p: V3) -> (i32, i32, f64) {
        let d = sub(p, self.eye);
        let z = dot(d, self.forward).max(1e-6);
        let x = self.centre.0 + self.scale * dot(d, self.right) / z;
        let y = self.centre.1 - self.scale * dot(d, self.up) / z;
        (x.round() as i32, y.round() as i32, z)
    }
}

/// A flat face in the world and its colour.
struct Face {
    points: Vec<V3>,
    colour: RGBColor,
}

/// The faces of a primitive placed at `pose` (world).
fn faces(shape: &Shape, pose: &Pose, colour: RGBColor, out: &mut Vec<Face>) {
    let ring = |r: f64, z: f64| -> Vec<V3> {
        (0..CYLINDER_SIDES)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / CYLINDER_SIDES as f64;
                pose.transform_point([r * a.cos(), r * a.sin(), z])
            })
            .collect()
    };
    match *shape {
        Shape::Box {
            half_extents: [x, y, z],
        } => {
            let c = |sx: f64, sy: f64, sz: f64| pose.transform_point([sx * x, sy * y, sz * z]);
            let quads = [
                [
                    c(-1., -1., -1.),
                    c(1., -1., -1.),
                    c(1., 1., -1.),
                    c(-1., 1., -1.),
                ],
                [
                    c(-1., -1., 1.),
                    c(1., -1., 1.),
                    c(1., 1., 1.),
                    c(-1., 1., 1.),
                ],
                [
                    c(-1., -1., -1.),
                    c(1., -1., -1.),
                    c(1., -1., 1.),
                    c(-1., -1., 1.),
                ],
                [
                    c(-1., 1., -1.),
                    c(1., 1., -1.),
                    c(1., 1., 1.),
                    c(-1., 1., 1.),
                ],
                [
                    c(-1., -1., -1.),
                    c(-1., 1., -1.),
                    c(-1., 1., 1.),
                    c(-1., -1., 1.),
                ],
                [
                    c(1., -1., -1.),
                    c(1., 1., -1.),
                    c(1., 1., 1.),
                    c(1., -1., 1.),
                ],
            ];
            out.extend(quads.into_iter().map(|q| Face {
                points: q.to_vec(),
                colour,
            }));
        }
        Shape::Cylinder {
            radius,
            half_height,
        } => {
            let (lo, hi) = (ring(radius, -half_height), ring(radius, half_height));
            for k in 0..CYLINDER_SIDES {
                let n = (k + 1) % CYLINDER_SIDES;
                out.push(Face {
                    points: vec![lo[k], lo[n], hi[n], hi[k]],
                    colour,
                });
            }
            out.push(Face { points: lo, colour });
            out.push(Face { points: hi, colour });
        }
        Shape::Sphere { radius } => {
            // Drawn as a cylinder of its size: enough for a thumbnail.
            let (lo, hi) = (ring(radius, -radius), ring(radius, radius));
            for k in 0..CYLINDER_SIDES {
                let n = (k + 1) % CYLINDER_SIDES;
                out.push(Face {
                    points: vec![lo[k], lo[n], hi[n], hi[k]],
                    colour,
                });
            }
            out.push(Face { points: hi, colour });
        }
    }
}

fn pose_of(p: &Placed) -> Pose {
    pose_from(p.position, p.quaternion)
}

/// A pose from a position and a unit quaternion (x, y, z, w).
fn pose_from(t: V3, [x, y, z, w]: [f64; 4]) -> Pose {
    Pose {
        rotation: [
            [
                1. - 2. * (y * y + z * z),
                2. * (x * y - z * w),
                2. * (x * z + y * w),
            ],
            [
                2. * (x * y + z * w),
                1. - 2. * (x * x + z * z),
                2. * (y * z - x * w),
            ],
            [
                2. * (x * z - y * w),
                2. * (y * z + x * w),
                1. - 2. * (x * x + y * y),
            ],
        ],
        translation: t,
    }
}

/// The frame the still shows: the first contact, else the smallest clearance, else the end.
pub fn telling_frame(replay: &Replay) -> Option<usize> {
    let f = &replay.frames;
    let last = f.t.len().checked_sub(1)?;
    if let Some(i) = f.contacts.iter().position(|c| !c.is_empty()) {
        return Some(i);
    }
    if let Some(m) = &replay.min_clearance
        && let Some(i) = f.t.iter().position(|t| (t - m.t).abs() < 1e-6)
    {
        return Some(i);
    }
    Some(last)
}

/// The table's faces, and those of everything else.
fn scene_faces(replay: &Replay, frame: Option<usize>) -> (Vec<Face>, Vec<Face>) {
    let env = &replay.environment;
    let mut table = Vec::new();
    if let Some(t) = env.table {
        let top = Pose::from_translation([t.centre[0], t.centre[1], -t.thickness / 2.0]);
        let half_extents = [t.half_extents[0], t.half_extents[1], t.thickness / 2.0];
        faces(&Shape::Box { half_extents }, &top, TABLE, &mut table);
        // Top face last: seen from above, it covers the sides.
        let z = |f: &Face| f.points.iter().map(|p| p[2]).sum::<f64>();
        table.sort_by(|a, b| z(a).total_cmp(&z(b)));
    }
    let mut out = Vec::new();
    if env.pedestal_height > 0.0 {
        let shape = Shape::Cylinder {
            radius: env.pedestal_radius,
            half_height: env.pedestal_height / 2.0,
        };
        let at = Pose::from_translation([0.0, 0.0, env.pedestal_height / 2.0]);
        faces(&shape, &at, PEDESTAL, &mut out);
    }
    for o in &env.obstacles {
        faces(&o.shape, &pose_of(o), OBSTACLE, &mut out);
    }
    if let Some(poses) = frame.and_then(|i| replay.frames.poses.get(i)) {
        for (link, p) in replay.links.iter().zip(poses) {
            let world = pose_from([p[0], p[1], p[2]], [p[3], p[4], p[5], p[6]]);
            let colour = match link.name.as_str() {
                "base_link" => BASE,
                // The loose parts ride along as links named part/NAME.
                name if name.starts_with("part/") => PART,
                _ => ARM,
            };
            for s in &link.shapes {
                faces(&s.shape, &world.compose(&pose_of(s)), colour, &mut out);
            }
        }
    }
    (table, out)
}

/// Flat shading: a light from the camera's upper left, never darker than 45 %.
fn shade(face: &Face, camera: &Camera) -> RGBColor {
    let p = &face.points;
    let n = if p.len() >= 3 {
        unit(cross(sub(p[1], p[0]), sub(p[2], p[0])))
    } else {
        [0.0, 0.0, 1.0]
    };
    let light = unit([0.4, -0.6, 1.0]);
    let facing = if dot(n, camera.forward) > 0.0 {
        -1.0
    } else {
        1.0
    };
    let k = 0.45 + 0.55 * (facing * dot(n, light)).max(0.0);
    let c = |v: u8| (f64::from(v) * k).round().clamp(0.0, 255.0) as u8;
    RGBColor(c(face.colour.0), c(face.colour.1), c(face.colour.2))
}

/// Writes `dir/replay.png`. Returns its path.
pub fn write(dir: &Path, replay: &Replay) -> Result<PathBuf> {
    let path = dir.join(STILL_FILE);
    draw(&path, replay).with_context(|| format!("drawing {}", path.display()))?;
    Ok(path)
}

fn draw(path: &Path, replay: &Replay) -> Result<()> {
    let root = BitMapBackend::new(path, STILL_SIZE).into_drawing_area();
    root.fill(&BACKGROUND)?;
    let camera = Camera::new(STILL_SIZE);
    let frame = telling_frame(replay);
    let (table, mut faces) = scene_faces(replay, frame);
    // Painter's order: farthest first, by the face's mean depth; the table first of all,
    // since everything stands on it and its large faces' mean depth says nothing.
    let depth = |f: &Face| {
        f.points.iter().map(|p| camera.project(*p).2).sum::<f64>() / f.points.len() as f64
    };
    faces.sort_by(|a, b| depth(b).total_cmp(&depth(a)));
    for f in table.iter().chain(&faces) {
        let pts: Vec<(i32, i32)> = f
            .points
            .iter()
            .map(|p| {
                let (x, y, _) = camera.project(*p);
                (x, y)
            })
            .collect();
        root.draw(&Polygon::new(pts, shade(f, &camera).filled()))?;
    }
    let line = |points: &[V3]| -> Vec<(i32, i32)> {
        points
            .iter()
            .map(|p| {
                let (x, y, _) = camera.project(*p);
                (x, y)
            })
            .collect()
    };
    root.draw(&PathElement::new(
        line(&replay.paths.reference),
        REFERENCE.stroke_width(1),
    ))?;
    root.draw(&PathElement::new(
        line(&replay.paths.measured),
        MEASURED.stroke_width(2),
    ))?;
    if let Some(contacts) = frame.and_then(|i| replay.frames.contacts.get(i)) {
        for p in contacts {
            let (x, y, _) = camera.project(*p);
            root.draw(&Circle::new((x, y), 5, CONTACT.filled()))?;
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_back_to_the_rotation() {
        let pose = Pose::from_xyz_rpy([0.1, 0.2, 0.3], [0.3, -0.7, 1.1]);
        let q = crate::report::replay::quaternion(&pose);
        let (dt, dr) = pose_from(pose.translation, q).max_abs_diff(&pose);
        assert!(dt < 1e-15 && dr < 1e-12, "{dt} {dr}");
    }

    #[test]
    fn the_camera_looks_at_its_target() {
        let c = Camera::new(STILL_SIZE);
        let (x, y, _) = c.project(TARGET);
        assert_eq!((x, y), (160, 120));
        // Higher in the world is higher in the picture.
        let (_, y_up, _) = c.project([TARGET[0], TARGET[1], TARGET[2] + 0.1]);
        assert!(y_up < y);
    }
}
