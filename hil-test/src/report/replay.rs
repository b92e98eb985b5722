//! The data of a run's 3D replay: the arm's URDF collision primitives and the loose parts,
//! the environment, and per frame the links' and parts' world poses (the plant's URDF chain at the measured joints), the
//! firmware's state, the tracking error, contacts and the closest points, all in the world
//! frame (table top at z = 0, arm base on the pedestal). [`crate::report::scenario_page`]
//! embeds it in the scenario's page.

use anyhow::{Context, Result};
use lynx_firmware::nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use lynx_plant::kinematics::Configuration;
use lynx_plant::{ArmGeometry, PlantConfig, Pose, Shape, Table};
use serde::Serialize;

use crate::record::{RunRecord, Sample};

/// Most frames a page carries: a 20 ms period is kept up to 12 s of run, longer runs are
/// thinned evenly in time (frames with contacts and the smallest clearance always stay).
pub const MAX_FRAMES: usize = 600;
/// Most points of each tool path.
pub const MAX_PATH_POINTS: usize = 1500;
/// Decimal places of positions (0.1 mm) and quaternion components in the page.
const DECIMALS: i32 = 4;

/// A primitive placed in its parent's frame: position (m) and quaternion (x, y, z, w).
#[derive(Debug, Clone, Serialize)]
pub struct Placed {
    /// The primitive.
    pub shape: Shape,
    /// Centre (m).
    pub position: [f64; 3],
    /// Orientation, (x, y, z, w).
    pub quaternion: [f64; 4],
}

/// A link as drawn.
#[derive(Debug, Clone, Serialize)]
pub struct Link {
    /// URDF link name.
    pub name: String,
    /// Its collision primitives in the link frame.
    pub shapes: Vec<Placed>,
}

/// Table, pedestal and obstacles in the world frame.
#[derive(Debug, Clone, Serialize)]
pub struct Environment {
    /// The table, if the scenario has one.
    pub table: Option<Table>,
    /// Pedestal height (m); no pedestal when 0.
    pub pedestal_height: f64,
    /// Pedestal radius (m).
    pub pedestal_radius: f64,
    /// Obstacles.
    pub obstacles: Vec<Placed>,
}

/// The frames, one entry per kept sample in each column.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Frames {
    /// Harness time (s).
    pub t: Vec<f64>,
    /// Per frame, per link of [`Replay::links`]: world position (m) then quaternion
    /// (x, y, z, w).
    pub poses: Vec<Vec<[f64; 7]>>,
    /// Index into [`Replay::states`].
    pub state: Vec<usize>,
    /// Tool position error (mm), when a reference was running.
    pub error_mm: Vec<Option<f64>>,
    /// Smallest robot-environment clearance (mm), when measured.
    pub clearance_mm: Vec<Option<f64>>,
    /// Contact points (world, m).
    pub contacts: Vec<Vec<[f64; 3]>>,
    /// Closest points robot / environment (world, m).
    pub clearance_points: Vec<Option<[[f64; 3]; 2]>>,
}

/// The tool paths in the world frame (m).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Paths {
    /// The reference tool point where a reference ran (drawn dashed).
    pub reference: Vec<[f64; 3]>,
    /// The measured tool point over the whole run.
    pub measured: Vec<[f64; 3]>,
}

/// Where and when the run's smallest clearance happened.
#[derive(Debug, Clone, Serialize)]
pub struct MinClearance {
    /// Harness time (s).
    pub t: f64,
    /// Distance (m).
    pub distance: f64,
    /// Closest points robot / environment (world, m).
    pub points: [[f64; 3]; 2],
}

/// Everything the replay page draws.
#[derive(Debug, Clone, Serialize)]
pub struct Replay {
    /// Links with their primitives, in the order of [`Frames::poses`].
    pub links: Vec<Link>,
    /// The environment.
    pub environment: Environment,
    /// Firmware state names the frames index.
    pub states: Vec<String>,
    /// The frames.
    pub frames: Frames,
    /// The tool paths.
    pub paths: Paths,
    /// The smallest clearance with its points, when the plant gave them.
    pub min_clearance: Option<MinClearance>,
    /// Samples in the run (the page keeps [`Frames::t`]'s length of them).
    pub samples: usize,
}

fn round(v: f64) -> f64 {
    let k = 10f64.powi(DECIMALS);
    (v * k).round() / k
}

fn round3(p: [f64; 3]) -> [f64; 3] {
    p.map(round)
}

/// The unit quaternion (x, y, z, w) of a pose's rotation.
pub fn quaternion(pose: &Pose) -> [f64; 4] {
    let r = &pose.rotation;
    let m = Matrix3::new(
        r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
    );
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    [q.i, q.j, q.k, q.w]
}

fn placed(shape: Shape, pose: &Pose) -> Placed {
    Placed {
        shape,
        position: round3(pose.translation),
        quaternion: quaternion(pose).map(round),
    }
}

/// Frame 0 (the arm's base) in the world: on top of the pedestal.
pub fn base_in_world(config: &PlantConfig) -> Pose {
    Pose::from_translation([0.0, 0.0, config.pedestal_height])
}

/// The samples a page keeps: every `stride`-th one so that at most about `max` remain, the
/// last one, every one with a contact, and the one with the smallest clearance.
pub fn kept_frames(samples: &[Sample], max: usize) -> Vec<usize> {
    let n = samples.len();
    if n == 0 {
        return Vec::new();
    }
    let stride = n.div_ceil(max.max(1));
    let min_clearance = samples
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.clearance.map(|c| (i, c)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i);
    (0..n)
        .filter(|&i| {
            i % stride == 0 || i == n - 1 || samples[i].contacts > 0 || Some(i) == min_clearance
        })
        .collect()
}

/// Builds the replay of `record` run in `config`'s environment, with the arm of `arm`.
pub fn build(config: &PlantConfig, arm: &ArmGeometry, record: &RunRecord) -> Result<Replay> {
    let base = base_in_world(config);
    let links = arm
        .links()
        .iter()
        .map(|l| Link {
            name: l.name.clone(),
            shapes: l
                .shapes
                .iter()
                .map(|s| placed(s.shape, &s.origin))
                .collect(),
        })
        // The loose parts move like links, in the world frame.
        .chain(config.parts.iter().map(|p| Link {
            name: format!("part/{}", p.name),
            shapes: vec![placed(p.shape.shape(), &Pose::IDENTITY)],
        }))
        .collect();
    let environment = Environment {
        table: config.table,
        pedestal_height: config.pedestal_height,
        pedestal_radius: config.pedestal_radius,
        obstacles: config
            .obstacles
            .iter()
            .map(|o| placed(o.shape, &o.pose))
            .collect(),
    };
    let samples = &record.samples;
    let config_parts = &config.parts;
    let mut states: Vec<String> = Vec::new();
    let mut frames = Frames::default();
    for i in kept_frames(samples, MAX_FRAMES) {
        let s = &samples[i];
        let config = Configuration {
            q: s.q_measured,
            opening: s.gripper_opening,
        };
        let poses = arm
            .link_poses(&config)
            .with_context(|| format!("placing the links at t = {:.3} s", s.t))?;
        let parts = config_parts
            .iter()
            .enumerate()
            .map(|(k, p)| s.parts.get(k).map_or(p.pose, |state| state.pose));
        frames.poses.push(
            poses
                .iter()
                .map(|p| base.compose(p))
                .chain(parts)
                .map(|w| {
                    let [x, y, z] = round3(w.translation);
                    let [qx, qy, qz, qw] = quaternion(&w).map(round);
                    [x, y, z, qx, qy, qz, qw]
                })
                .collect(),
        );
        let name = s.state.to_string();
        let state = states.iter().position(|x| *x == name).unwrap_or_else(|| {
            states.push(name);
            states.len() - 1
        });
        frames.t.push(round(s.t));
        frames.state.push(state);
        frames
            .error_mm
            .push(s.position_error.map(|e| round(e * 1e3)));
        frames
            .clearance_mm
            .push(s.clearance.map(|c| round(c * 1e3)));
        frames
            .contacts
            .push(s.contact_points.iter().copied().map(round3).collect());
        frames
            .clearance_points
            .push(s.clearance_points.map(|p| p.map(round3)));
    }
    let world = |p: [f64; 3]| round3(base.transform_point(p));
    let stride = samples.len().div_ceil(MAX_PATH_POINTS).max(1);
    let thin = |points: Vec<[f64; 3]>| -> Vec<[f64; 3]> {
        let last = points.len().saturating_sub(1);
        points
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % stride == 0 || *i == last)
            .map(|(_, p)| p)
            .collect()
    };
    let paths = Paths {
        reference: thin(
            samples
                .iter()
                .filter_map(|s| s.tool_ref.map(world))
                .collect(),
        ),
        measured: thin(samples.iter().map(|s| world(s.tool_measured)).collect()),
    };
    let min_clearance = samples
        .iter()
        .filter_map(|s| Some((s, s.clearance?, s.clearance_points?)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(s, distance, points)| MinClearance {
            t: round(s.t),
            distance,
            points: points.map(round3),
        });
    Ok(Replay {
        links,
        environment,
        states,
        frames,
        paths,
        min_clearance,
        samples: samples.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(i: usize, contacts: usize, clearance: Option<f64>) -> Sample {
        Sample {
            t: 0.02 * i as f64,
            motion_t: 0.0,
            state: crate::record::FirmwareState {
                state: lynx_firmware::link::State::Running,
                approach: false,
            },
            motion: Some(0),
            tool_ref: None,
            tool_measured: [0.3, 0.0, 0.2],
            tool_rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            position_error: None,
            orientation_error: None,
            q_ref: None,
            q_cmd: [0.0; 5],
            q_measured: [0.0; 5],
            qdot_cmd: [0.0; 5],
            qdot_measured: [0.0; 5],
            torque: [0.0; 5],
            slowdown: 1.0,
            sigma_min: 0.1,
            clearance,
            contacts,
            gripper_opening: 0.0,
            contact_points: Vec::new(),
            clearance_points: None,
            parts: Vec::new(),
        }
    }

    #[test]
    fn thinning_keeps_contacts_the_closest_frame_and_the_end() {
        let samples: Vec<Sample> = (0..1000)
            .map(|i| {
                let c = if i == 333 { Some(0.001) } else { Some(0.05) };
                sample(i, usize::from((501..504).contains(&i)), c)
            })
            .collect();
        let kept = kept_frames(&samples, 100);
        assert!(kept.len() <= 100 + 5, "{}", kept.len());
        for i in [0, 333, 501, 502, 503, 999] {
            assert!(kept.contains(&i), "frame {i} dropped");
        }
        assert!(!kept.contains(&1));
        // Short runs keep every frame.
        assert_eq!(kept_frames(&samples[..50], 100).len(), 50);
    }

    #[test]
    fn quaternion_of_a_quarter_turn_about_z() {
        let q = quaternion(&Pose::from_axis_angle(
            [0.0, 0.0, 1.0],
            std::f64::consts::FRAC_PI_2,
        ));
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for (a, b) in q.iter().zip([0.0, 0.0, h, h]) {
            assert!((a - b).abs() < 1e-12, "{q:?}");
        }
    }
}
