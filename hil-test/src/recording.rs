//! A run as a Foxglove MCAP recording (`lynx-hil run --record mcap`), for Foxglove's 3D panel
//! and any MCAP tool: JSON messages with Foxglove's own JSON schemas.
//!
//! Topics, stamped with the harness time of each control period:
//! - `/tf` (`foxglove.FrameTransforms`), every period: `world` -> `base_link` (the pedestal),
//!   then each link from its URDF parent, from the plant's URDF chain at the measured joints,
//!   and `world` -> `part/NAME` for each loose part, at its pose in the plant;
//! - `/scene` (`foxglove.SceneUpdate`), once at the start: the links' collision primitives and
//!   the loose parts in their own frames, the table, pedestal and obstacles in `world`, the
//!   tool paths;
//! - `/contacts` (`foxglove.SceneUpdate`), each period with contacts: a sphere per contact
//!   point, living one period;
//! - `/state` (JSON), every period: state, tracking error, clearance, contacts.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use lynx_plant::kinematics::Configuration;
use lynx_plant::{ArmGeometry, PlantConfig, Pose, Shape};
use serde_json::{Value, json};

use crate::record::{RunRecord, Sample};
use crate::report::replay::{base_in_world, quaternion};
use crate::scenario::Scenario;

/// File name of the recording inside the scenario's folder.
pub const MCAP_FILE: &str = "run.mcap";
/// The world frame's name: table top at z = 0.
pub const WORLD_FRAME: &str = "world";

const FRAME_TRANSFORMS_SCHEMA: &str = include_str!("../assets/foxglove/FrameTransforms.json");
const SCENE_UPDATE_SCHEMA: &str = include_str!("../assets/foxglove/SceneUpdate.json");

/// Recording formats of `lynx-hil run --record`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RecordFormat {
    /// Foxglove MCAP (open in Foxglove, or read with the `mcap` tools and libraries).
    Mcap,
}

fn stamp(t: f64) -> Value {
    let ns = (t.max(0.0) * 1e9).round() as u64;
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn pose_json(p: &Pose) -> Value {
    let [x, y, z, w] = quaternion(p);
    json!({
        "position": { "x": p.translation[0], "y": p.translation[1], "z": p.translation[2] },
        "orientation": { "x": x, "y": y, "z": z, "w": w },
    })
}

fn colour(r: f64, g: f64, b: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": 1.0 })
}

/// An entity holding one primitive, in `frame`.
fn entity(id: &str, frame: &str, t: f64, shape: &Shape, pose: &Pose, rgb: [f64; 3]) -> Value {
    let c = colour(rgb[0], rgb[1], rgb[2]);
    let (mut cubes, mut cylinders, mut spheres) = (vec![], vec![], vec![]);
    match *shape {
        Shape::Box {
            half_extents: [x, y, z],
        } => cubes.push(json!({
            "pose": pose_json(pose),
            "size": { "x": 2.0 * x, "y": 2.0 * y, "z": 2.0 * z },
            "color": c,
        })),
        Shape::Cylinder {
            radius,
            half_height,
        } => cylinders.push(json!({
            "pose": pose_json(pose),
            "size": { "x": 2.0 * radius, "y": 2.0 * radius, "z": 2.0 * half_height },
            "bottom_scale": 1.0,
            "top_scale": 1.0,
            "color": c,
        })),
        Shape::Sphere { radius } => spheres.push(json!({
            "pose": pose_json(pose),
            "size": { "x": 2.0 * radius, "y": 2.0 * radius, "z": 2.0 * radius },
            "color": c,
        })),
    }
    json!({
        "timestamp": stamp(t),
        "frame_id": frame,
        "id": id,
        "lifetime": { "sec": 0, "nsec": 0 },
        "frame_locked": true,
        "metadata": [],
        "arrows": [], "cubes": cubes, "spheres": spheres, "cylinders": cylinders,
        "lines": [], "triangles": [], "texts": [], "models": [],
    })
}

fn path_entity(id: &str, t: f64, points: &[[f64; 3]], rgb: [f64; 3]) -> Value {
    let pts: Vec<Value> = points
        .iter()
        .map(|p| json!({ "x": p[0], "y": p[1], "z": p[2] }))
        .collect();
    json!({
        "timestamp": stamp(t),
        "frame_id": WORLD_FRAME,
        "id": id,
        "lifetime": { "sec": 0, "nsec": 0 },
        "frame_locked": false,
        "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
        "lines": [{
            "type": 0,
            "pose": pose_json(&Pose::IDENTITY),
            "thickness": 2.0,
            "scale_invariant": true,
            "points": pts,
            "color": colour(rgb[0], rgb[1], rgb[2]),
            "colors": [],
            "indices": [],
        }],
        "triangles": [], "texts": [], "models": [],
    })
}

/// The scene at the start: links, environment, tool paths.
fn scene(config: &PlantConfig, arm: &ArmGeometry, record: &RunRecord, t0: f64) -> Value {
    const ARM: [f64; 3] = [0.88, 0.48, 0.0];
    const ENV: [f64; 3] = [0.79, 0.75, 0.68];
    const OBSTACLE: [f64; 3] = [0.31, 0.49, 0.77];
    const PART: [f64; 3] = [0.36, 0.72, 0.36];
    let mut entities = Vec::new();
    for link in arm.links() {
        for (k, s) in link.shapes.iter().enumerate() {
            let id = format!("{}/{k}", link.name);
            entities.push(entity(&id, &link.name, t0, &s.shape, &s.origin, ARM));
        }
    }
    if let Some(t) = config.table {
        let shape = Shape::Box {
            half_extents: [t.half_extents[0], t.half_extents[1], t.thickness / 2.0],
        };
        let at = Pose::from_translation([t.centre[0], t.centre[1], -t.thickness / 2.0]);
        entities.push(entity("table", WORLD_FRAME, t0, &shape, &at, ENV));
    }
    if config.pedestal_height > 0.0 {
        let shape = Shape::Cylinder {
            radius: config.pedestal_radius,
            half_height: config.pedestal_height / 2.0,
        };
        let at = Pose::from_translation([0.0, 0.0, config.pedestal_height / 2.0]);
        entities.push(entity("pedestal", WORLD_FRAME, t0, &shape, &at, ENV));
    }
    for o in &config.obstacles {
        let id = format!("obstacle/{}", o.name);
        entities.push(entity(&id, WORLD_FRAME, t0, &o.shape, &o.pose, OBSTACLE));
    }
    for part in &config.parts {
        // Drawn in its own frame, which `/tf` moves every period.
        let frame = part_frame(&part.name);
        let shape = part.shape.shape();
        entities.push(entity(&frame, &frame, t0, &shape, &Pose::IDENTITY, PART));
    }
    let base = base_in_world(config);
    let world = |p: [f64; 3]| base.transform_point(p);
    let reference: Vec<[f64; 3]> = record
        .samples
        .iter()
        .filter_map(|s| s.tool_ref.map(world))
        .collect();
    let measured: Vec<[f64; 3]> = record
        .samples
        .iter()
        .map(|s| world(s.tool_measured))
        .collect();
    entities.push(path_entity(
        "path/reference",
        t0,
        &reference,
        [0.2, 0.2, 0.2],
    ));
    entities.push(path_entity(
        "path/measured",
        t0,
        &measured,
        [0.12, 0.47, 0.71],
    ));
    json!({ "deletions": [], "entities": entities })
}

/// The transforms of one period: world -> base, then each link from its parent.
fn transforms(config: &PlantConfig, arm: &ArmGeometry, s: &Sample) -> Result<Value> {
    let poses = arm.link_poses(&Configuration {
        q: s.q_measured,
        opening: s.gripper_opening,
    })?;
    let by_name: BTreeMap<&str, &Pose> = arm
        .links()
        .iter()
        .map(|l| l.name.as_str())
        .zip(&poses)
        .collect();
    let mut out = vec![transform(
        s.t,
        WORLD_FRAME,
        "base_link",
        &base_in_world(config),
    )];
    for link in arm.links() {
        let Some(parent) = arm.parent(&link.name) else {
            continue;
        };
        let (Some(p), Some(c)) = (by_name.get(parent), by_name.get(link.name.as_str())) else {
            anyhow::bail!("link {} hangs from {parent}, which has no pose", link.name);
        };
        out.push(transform(s.t, parent, &link.name, &p.inverse().compose(c)));
    }
    for part in &s.parts {
        out.push(transform(
            s.t,
            WORLD_FRAME,
            &part_frame(&part.name),
            &part.pose,
        ));
    }
    Ok(json!({ "transforms": out }))
}

/// The frame a loose part is drawn in.
fn part_frame(name: &str) -> String {
    format!("part/{name}")
}

fn transform(t: f64, parent: &str, child: &str, p: &Pose) -> Value {
    let [x, y, z, w] = quaternion(p);
    json!({
        "timestamp": stamp(t),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": { "x": p.translation[0], "y": p.translation[1], "z": p.translation[2] },
        "rotation": { "x": x, "y": y, "z": z, "w": w },
    })
}

fn contacts(s: &Sample, period: f64) -> Value {
    let spheres: Vec<Value> = s
        .contact_points
        .iter()
        .map(|p| {
            json!({
                "pose": pose_json(&Pose::from_translation(*p)),
                "size": { "x": 0.016, "y": 0.016, "z": 0.016 },
                "color": colour(1.0, 0.0, 1.0),
            })
        })
        .collect();
    let ns = nanos(period);
    json!({ "deletions": [], "entities": [{
        "timestamp": stamp(s.t),
        "frame_id": WORLD_FRAME,
        "id": "contacts",
        "lifetime": { "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 },
        "frame_locked": false,
        "metadata": [],
        "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [],
        "lines": [], "triangles": [], "texts": [], "models": [],
    }]})
}

fn state(s: &Sample) -> Value {
    json!({
        "t": s.t,
        "motion_t": s.motion_t,
        "state": s.state,
        "position_error_m": s.position_error,
        "clearance_m": s.clearance,
        "contacts": s.contacts,
        "q_measured_rad": s.q_measured,
    })
}

/// Writes `dir/<name>/run.mcap` for a run of `scenario`. Returns its path.
pub fn write(dir: &Path, scenario: &Scenario, record: &RunRecord) -> Result<PathBuf> {
    let path = dir.join(&record.summary.name).join(MCAP_FILE);
    write_file(&path, scenario, record).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

fn write_file(path: &Path, scenario: &Scenario, record: &RunRecord) -> Result<()> {
    let config = scenario.plant_config();
    let arm = ArmGeometry::load(&config.urdf)?;
    let file = File::create(path)?;
    let mut w = mcap::WriteOptions::new()
        .profile("")
        .library(concat!("lynx-hil ", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))?;
    let no_meta = BTreeMap::new();
    let tf_schema = w.add_schema(
        "foxglove.FrameTransforms",
        "jsonschema",
        FRAME_TRANSFORMS_SCHEMA.as_bytes(),
    )?;
    let scene_schema = w.add_schema(
        "foxglove.SceneUpdate",
        "jsonschema",
        SCENE_UPDATE_SCHEMA.as_bytes(),
    )?;
    let tf = w.add_channel(tf_schema, "/tf", "json", &no_meta)?;
    let scene_ch = w.add_channel(scene_schema, "/scene", "json", &no_meta)?;
    let contacts_ch = w.add_channel(scene_schema, "/contacts", "json", &no_meta)?;
    let state_ch = w.add_channel(0, "/state", "json", &no_meta)?;
    let period = scenario.firmware.control_period;
    let mut sequence = 0u32;
    let mut put = |w: &mut mcap::Writer<_>, channel_id: u16, t: f64, v: &Value| -> Result<()> {
        sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: nanos(t),
            publish_time: nanos(t),
        };
        w.write_to_known_channel(&header, serde_json::to_string(v)?.as_bytes())?;
        Ok(())
    };
    let t0 = record.samples.first().map_or(0.0, |s| s.t);
    put(&mut w, scene_ch, t0, &scene(&config, &arm, record, t0))?;
    for s in &record.samples {
        let tfs = transforms(&config, &arm, s)
            .with_context(|| format!("placing the links at t = {:.3} s", s.t))?;
        put(&mut w, tf, s.t, &tfs)?;
        put(&mut w, state_ch, s.t, &state(s))?;
        if !s.contact_points.is_empty() {
            put(&mut w, contacts_ch, s.t, &contacts(s, period))?;
        }
    }
    w.finish()?;
    Ok(())
}
