//! The plant: rapier multibody, servos, environment, readouts.

use std::collections::{HashMap, HashSet};

use rapier3d::parry::bounding_volume::Aabb;
use rapier3d::parry::query;
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot, urdf_rs};
use serde::{Deserialize, Serialize};

use crate::config::{CHANNELS, JOINTS, MAX_PAYLOAD, PlantConfig, PlantSpeed, Shape};
use crate::error::{PlantError, PulseError};
use crate::kinematics::{ARM_JOINTS, BASE_LINK, Chain, FINGER_JOINTS, TOOL_LINK};
use crate::pose::Pose;
use crate::servo::{Drive, ServoParams};

mod loose_parts;

/// The simulation step (s): the plant runs at 1 kHz.
pub const DT: f64 = 1e-3;
/// Degrees of freedom driven by servos: five joints, then the two fingers.
const DOFS: usize = JOINTS + 2;
/// Pulse range of a hobby servo input (us); the SSC-32 clamps to the same.
const PULSE_RANGE: [f64; 2] = [500.0, 2500.0];

/// Substeps, Gauss-Seidel sweeps and stabilization sweeps of a [`PlantSpeed::Fast`] step
/// with no contact near. Nearly all of a step's time is the multibody's mass matrix and its
/// factorisation, rebuilt every substep: one substep halves that. Four sweeps come closest
/// to the reference's two substeps of two (two sweeps: up to 6.4 mm apart in a scenario's
/// max, eight: slower for no gain over four in most scenarios).
const FREE_STEP: (usize, usize, usize) = (1, 4, 1);
/// A contact point closer than this (m) after a step makes the next one a full step: with
/// every joint at its URDF speed limit no point of the arm moves faster than about 2.5 m/s,
/// 2.5 mm a step, so 1 cm is four steps of approach and a contact is met by a full step.
const NEAR_CONTACT: f32 = 0.01;

/// Joint limits read from the URDF.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Lower joint limits q1..q5 (rad).
    pub lower: [f64; JOINTS],
    /// Upper joint limits q1..q5 (rad).
    pub upper: [f64; JOINTS],
    /// Speed limits (rad/s).
    pub velocity: [f64; JOINTS],
    /// Stall torques (N m).
    pub effort: [f64; JOINTS],
    /// Widest gripper opening (m).
    pub gripper_max_opening: f64,
    /// Gripper opening speed limit (m/s, both fingers together).
    pub gripper_velocity: f64,
    /// Force of each finger (N).
    pub gripper_effort: f64,
}

/// A body's pose in the world frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkPose {
    /// URDF link name.
    pub name: String,
    /// Pose of the link frame in the world.
    pub pose: Pose,
}

/// A touching or penetrating pair (separation <= 0), deepest point of the pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// First body (URDF link or obstacle name).
    pub body_a: String,
    /// Second body.
    pub body_b: String,
    /// Penetration depth (m, >= 0).
    pub depth: f64,
    /// Contact point in the world frame (m).
    pub point: [f64; 3],
}

/// The smallest distance between two bodies.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clearance {
    /// Distance (m); 0 when they touch or overlap.
    pub distance: f64,
    /// The two bodies.
    pub between: (String, String),
    /// The closest point on each body, world frame (m); `None` when they overlap, where
    /// closest points are not defined.
    #[serde(default)]
    pub points: Option<[[f64; 3]; 2]>,
}

/// Minimum distances from the robot to its surroundings and to itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clearances {
    /// Closest robot link to an obstacle, the table or the pedestal (the base standing on its
    /// mount is not counted). `None` if there is nothing around the robot.
    pub environment: Option<Clearance>,
    /// Closest pair of links not joined by a joint (the two fingers, which slide on one
    /// guide, are not counted).
    pub self_links: Option<Clearance>,
    /// Closest robot link to a loose part: zero while the fingers hold one, so it is kept
    /// apart from [`Clearances::environment`]. `None` without parts.
    #[serde(default)]
    pub parts: Option<Clearance>,
}

#[derive(Clone, Copy, Debug)]
struct Dof {
    link: usize,
    axis: JointAxis,
    coord: usize,
}

/// A collider's world pose and bounding box at the current step.
type Bounds = (rapier3d::math::Pose, Aabb);

#[derive(Clone, Debug)]
struct Part {
    name: String,
    handle: ColliderHandle,
    body: Option<RigidBodyHandle>,
}

/// The robot's links, one collision group each (in this order), so that pairs can be excluded.
const ROBOT_LINKS: [&str; 8] = [
    BASE_LINK,
    "link1",
    "link2",
    "link3",
    "link4",
    "link5",
    "finger_left",
    "finger_right",
];
/// Group of any link the list above does not name: it collides with everything.
const G_OTHER_LINK: Group = Group::GROUP_9;
/// The pedestal and the table, on which the base rests.
const G_MOUNT: Group = Group::GROUP_10;
const G_OBSTACLE: Group = Group::GROUP_11;

/// The two finger links, as contacts and clearances name them.
pub const FINGER_LINKS: [&str; 2] = ["finger_left", "finger_right"];
/// The fingers slide on one guide: their touching is the gripper closed, not a collision.
const FINGERS: (&str, &str) = (FINGER_LINKS[0], FINGER_LINKS[1]);
/// The table's name in contacts and clearances.
pub const TABLE: &str = "table";

/// Link pairs that no joint motion within the URDF's limits brings together, left out of the
/// narrow phase: within rapier's 2 cm prediction distance they would otherwise feed the solver
/// speculative contacts every substep, each an LU solve with the multibody's mass matrix.
/// (Clearances still measure them.)
///
/// - base_link, link2: the upper arm turns about the shoulder axis 76.2 mm up; its lowest
///   corner over q2 in [-1.2, 1.4] stays above 61 mm, over a hub 50 mm high (>= 11 mm).
/// - link3, hand: joint 5 turns about x4 and the fingers slide along y4, so the hand's x4
///   extent never changes: the palm starts 36 mm and the fingers 58 mm past joint 4, while the
///   wrist servo box lies within 31.8 mm of joint 4's axis (>= 4.2 mm; >= 26 mm to a finger).
/// - link4, fingers: the wrist bracket ends 37 mm past joint 4 (>= 21 mm).
///
/// `excluded_pairs_never_touch_over_the_joint_ranges` sweeps the ranges to guard this list.
const APART: [(&str, &str); 6] = [
    (BASE_LINK, "link2"),
    ("link3", "link5"),
    ("link3", "finger_left"),
    ("link3", "finger_right"),
    ("link4", "finger_left"),
    ("link4", "finger_right"),
];

fn link_group(name: &str) -> Group {
    ROBOT_LINKS
        .iter()
        .position(|l| *l == name)
        .and_then(|i| Group::from_bits(1 << i))
        .unwrap_or(G_OTHER_LINK)
}

/// Collision groups of a robot link: everything but the links it is kept apart from, its
/// finger twin, and (for the base) the mount it stands on.
fn link_groups(name: &str) -> InteractionGroups {
    let mut filter = Group::ALL;
    for (a, b) in APART.iter().chain(std::iter::once(&FINGERS)) {
        if *a == name {
            filter = filter.difference(link_group(b));
        } else if *b == name {
            filter = filter.difference(link_group(a));
        }
    }
    if name == BASE_LINK {
        filter = filter.difference(G_MOUNT);
    }
    groups(link_group(name), filter)
}

fn groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

/// The Lynx arm in physics.
pub struct Plant {
    world: PhysicsWorld,
    multibody: MultibodyJointHandle,
    dofs: [Dof; DOFS],
    servos: [ServoParams; DOFS],
    motor_damping: [f64; DOFS],
    calibration: crate::config::PhysicalCalibration,
    pulses: [f64; CHANNELS],
    drives: [Drive; DOFS],
    coords: [f64; DOFS],
    velocities: [f64; DOFS],
    torques: [f64; DOFS],
    steps: u64,
    finite: bool,
    speed: PlantSpeed,
    /// Substeps, sweeps and stabilization sweeps of a full step (the configuration's).
    full_step: (usize, usize, usize),
    /// Whether the last step left a contact point within [`NEAR_CONTACT`].
    contact_near: bool,
    /// Steps run as full steps.
    full_steps: u64,
    chain: Chain,
    limits: Limits,
    base_in_world: Pose,
    tool_parent: (RigidBodyHandle, Pose),
    bodies: Vec<(String, RigidBodyHandle)>,
    robot_parts: Vec<Part>,
    env_parts: Vec<(Part, bool)>,
    names: HashMap<ColliderHandle, String>,
    /// (robot part, environment part) index pairs whose clearance counts.
    env_pairs: Vec<(usize, usize)>,
    /// (robot part, robot part) index pairs of links not joined by a joint.
    self_pairs: Vec<(usize, usize)>,
    /// The loose parts, in the configuration's order.
    loose: Vec<loose_parts::Loose>,
}

fn to_f64_pose(p: &rapier3d::math::Pose) -> Pose {
    let m = rapier3d::glamx::Mat3::from_quat(p.rotation);
    let c = [m.x_axis, m.y_axis, m.z_axis];
    let mut rotation = [[0.0; 3]; 3];
    for (row, out) in rotation.iter_mut().enumerate() {
        for (col, cell) in out.iter_mut().enumerate() {
            *cell = f64::from(c[col][row]);
        }
    }
    Pose {
        rotation,
        translation: [
            f64::from(p.translation.x),
            f64::from(p.translation.y),
            f64::from(p.translation.z),
        ],
    }
}

fn to_rapier_pose(p: &Pose) -> rapier3d::math::Pose {
    let r = &p.rotation;
    let col = |j: usize| Vector::new(r[0][j] as f32, r[1][j] as f32, r[2][j] as f32);
    let m = rapier3d::glamx::Mat3::from_cols(col(0), col(1), col(2));
    let t = p.translation;
    rapier3d::math::Pose::from_parts(
        Vector::new(t[0] as f32, t[1] as f32, t[2] as f32),
        Rotation::from_mat3(&m).normalize(),
    )
}

/// The collider of a shape, at the origin.
fn collider_of(shape: &Shape) -> ColliderBuilder {
    match *shape {
        Shape::Box { half_extents: e } => {
            ColliderBuilder::cuboid(e[0] as f32, e[1] as f32, e[2] as f32)
        }
        // rapier's cylinders stand on y; obstacles and parts stand on their z.
        Shape::Cylinder {
            radius,
            half_height,
        } => ColliderBuilder::cylinder(half_height as f32, radius as f32),
        Shape::Sphere { radius } => ColliderBuilder::ball(radius as f32),
    }
}

/// The pose of a shape's collider for a shape at `pose`: a cylinder turned from rapier's y
/// onto the shape's z.
fn upright(shape: &Shape, pose: &Pose) -> Pose {
    match shape {
        Shape::Cylinder { .. } => pose.compose(&Pose {
            rotation: [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
            translation: [0.0; 3],
        }),
        _ => *pose,
    }
}

/// `value` within `min..=max` and finite, or the error naming `field`, the value and the range.
pub(crate) fn check_range(field: &str, value: f64, min: f64, max: f64) -> Result<(), PlantError> {
    if value.is_finite() && value >= min && value <= max {
        Ok(())
    } else {
        Err(PlantError::OutOfRange {
            field: field.to_string(),
            value,
            min,
            max,
        })
    }
}

/// A pose with only finite entries, or the error naming `field`.
pub(crate) fn check_pose(field: &str, pose: &Pose) -> Result<(), PlantError> {
    if pose.is_finite() {
        Ok(())
    } else {
        Err(PlantError::OutOfRange {
            field: field.to_string(),
            value: f64::NAN,
            min: f64::MIN,
            max: f64::MAX,
        })
    }
}

/// Radius (m) of the sphere a payload's inertia is taken as: a 2 cm ball, about what a
/// gripper this size holds. (Its inertia about the hand is nearly all `m r^2` of the lever.)
const PAYLOAD_RADIUS: f64 = 0.01;

/// Adds `mass` (kg), a small sphere centred on `tool_in_world` (the world tool point at the
/// bodies' current pose), to the mass properties of `body`, the tool's parent link.
///
/// The point goes into the body's frame through the body's actual pose rather than the URDF's
/// joint offset: rapier's body frame is the link frame only while the loader has not merged
/// links into it. The URDF's inertial is kept: the loader gave it to the body as additional
/// mass properties (its colliders have no density), which setting new ones would replace.
fn add_payload(
    world: &mut PhysicsWorld,
    body: RigidBodyHandle,
    tool_in_world: [f64; 3],
    mass: f64,
) {
    let Some(rb) = world.bodies.get_mut(body) else {
        return;
    };
    let [x, y, z] = tool_in_world.map(|v| v as f32);
    let point = rb.position().inverse_transform_point(Vector::new(x, y, z));
    let inertia = (0.4 * mass * PAYLOAD_RADIUS * PAYLOAD_RADIUS) as f32;
    let payload = MassProperties::new(point, mass as f32, Vector::splat(inertia));
    let link = match rb.mass_properties().additional_local_mprops.as_deref() {
        Some(RigidBodyAdditionalMassProps::MassProps(m)) => *m,
        // The loader gives a link without an inertial none, and never a bare mass.
        _ => MassProperties::default(),
    };
    rb.set_additional_mass_properties(link + payload, true);
}

fn pair(a: &str, b: &str) -> (String, String) {
    if a <= b {
        (a.to_string(), b.to_string())
    } else {
        (b.to_string(), a.to_string())
    }
}

impl Plant {
    /// Builds the plant: loads the URDF, mounts the arm on its pedestal, adds the table and
    /// obstacles, and puts the joints at `config.start` with the servos holding there.
    pub fn new(config: &PlantConfig) -> Result<Self, PlantError> {
        check_range("pedestal_height", config.pedestal_height, 0.0, 10.0)?;
        check_range("pedestal_radius", config.pedestal_radius, 1e-3, 10.0)?;
        check_range(
            "solver_iterations",
            config.solver_iterations as f64,
            1.0,
            100.0,
        )?;
        check_range("pgs_iterations", config.pgs_iterations as f64, 1.0, 100.0)?;
        check_range("payload", config.payload, 0.0, MAX_PAYLOAD)?;
        let base_in_world = Pose::from_translation([0.0, 0.0, config.pedestal_height]);
        let options = UrdfLoaderOptions {
            make_roots_fixed: true,
            shift: to_rapier_pose(&base_in_world),
            // A sleeping arm would ignore its servos.
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
            ..Default::default()
        };
        let (urdf, robot) =
            UrdfRobot::from_file(&config.urdf, options, None).map_err(|source| {
                PlantError::Urdf {
                    path: config.urdf.clone(),
                    source,
                }
            })?;
        let chain = Chain::new(&robot)?;
        let limits = read_limits(&robot)?;
        for (i, q) in config.start.iter().enumerate() {
            let (lo, hi) = (limits.lower[i], limits.upper[i]);
            check_range(&format!("start[{i}]"), *q, lo, hi)?;
        }
        check_range(
            "gripper_start",
            config.gripper_start,
            0.0,
            limits.gripper_max_opening,
        )?;

        let link_names: Vec<String> = urdf
            .links
            .iter()
            .map(|l| {
                robot
                    .links
                    .get(l.urdf_link_index)
                    .map(|r| r.name.clone())
                    .unwrap_or_default()
            })
            .collect();
        let joint_names: Vec<String> = urdf
            .joints
            .iter()
            .map(|j| {
                robot
                    .joints
                    .get(j.urdf_joint_index)
                    .map(|r| r.name.clone())
                    .unwrap_or_default()
            })
            .collect();
        let adjacent: HashSet<(String, String)> = robot
            .joints
            .iter()
            .map(|j| pair(&j.parent.link, &j.child.link))
            .chain(std::iter::once(pair(FINGERS.0, FINGERS.1)))
            .collect();

        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(
            config.gravity[0] as f32,
            config.gravity[1] as f32,
            config.gravity[2] as f32,
        );
        let ip = &mut world.integration_parameters;
        ip.dt = DT as f32;
        ip.num_solver_iterations = config.solver_iterations;
        ip.num_internal_pgs_iterations = config.pgs_iterations;
        // A recycled pair keeps the distances of an older pose: contacts must be current.
        ip.contact_recycling = false;

        let handles = urdf.insert_using_multibody_joints(
            &mut world.bodies,
            &mut world.colliders,
            &mut world.multibody_joints,
            UrdfMultibodyOptions::empty(),
        );

        let mut bodies = Vec::new();
        let mut robot_parts = Vec::new();
        let mut names = HashMap::new();
        for (link, name) in handles.links.iter().zip(link_names.iter()) {
            bodies.push((name.clone(), link.body));
            let g = link_groups(name);
            for c in &link.colliders {
                if let Some(co) = world.colliders.get_mut(c.handle) {
                    co.set_collision_groups(g);
                }
                names.insert(c.handle, name.clone());
                robot_parts.push(Part {
                    name: name.clone(),
                    handle: c.handle,
                    body: Some(link.body),
                });
            }
        }

        let mut dofs = [Dof {
            link: 0,
            axis: JointAxis::AngX,
            coord: 3,
        }; DOFS];
        let mut root = None;
        let wanted = ARM_JOINTS.iter().chain(FINGER_JOINTS.iter());
        for (dof, wanted) in dofs.iter_mut().zip(wanted) {
            let handle = joint_names
                .iter()
                .zip(handles.joints.iter())
                .find(|(n, _)| n.as_str() == *wanted)
                .and_then(|(_, h)| h.joint)
                .ok_or_else(|| PlantError::MissingJoint {
                    joint: wanted.to_string(),
                })?;
            let (_, link) =
                world
                    .multibody_joints
                    .get(handle)
                    .ok_or_else(|| PlantError::MissingJoint {
                        joint: wanted.to_string(),
                    })?;
            let prismatic = FINGER_JOINTS.contains(wanted);
            *dof = Dof {
                link,
                axis: if prismatic {
                    JointAxis::LinX
                } else {
                    JointAxis::AngX
                },
                coord: if prismatic { 0 } else { 3 },
            };
            root.get_or_insert(handle);
        }
        let multibody = root.ok_or_else(|| PlantError::MissingJoint {
            joint: ARM_JOINTS[0].to_string(),
        })?;

        let cal = config.calibration;
        let mut servos = Vec::with_capacity(DOFS);
        for i in 0..JOINTS {
            let rad_per_us = cal.rad_per_us(i).unwrap_or(0.0);
            servos.push(ServoParams::new(
                &config.servos[i],
                rad_per_us,
                limits.velocity[i],
                limits.effort[i],
                [limits.lower[i], limits.upper[i]],
            ));
        }
        for _ in 0..2 {
            // Each finger moves half the opening.
            servos.push(ServoParams::new(
                &config.servos[5],
                0.5e-3 * cal.gripper_mm_per_us,
                0.5 * limits.gripper_velocity,
                limits.gripper_effort,
                [0.0, 0.5 * limits.gripper_max_opening],
            ));
        }
        let servos: [ServoParams; DOFS] =
            servos.try_into().map_err(|_| PlantError::MissingJoint {
                joint: "servo".to_string(),
            })?;
        let mut motor_damping = [0.0; DOFS];
        let mut start = [0.0; DOFS];
        for i in 0..DOFS {
            let ch = i.min(5);
            motor_damping[i] = config.servos[ch].motor_damping;
            if i >= JOINTS && !config.parts.is_empty() {
                motor_damping[i] = motor_damping[i].max(loose_parts::GRIP_DAMPING);
            }
            start[i] = if i < JOINTS {
                config.start[i]
            } else {
                0.5 * config.gripper_start
            };
        }

        {
            let (mb, _) = world.multibody_joints.get_mut(multibody).ok_or_else(|| {
                PlantError::MissingJoint {
                    joint: ARM_JOINTS[0].to_string(),
                }
            })?;
            for (i, dof) in dofs.iter().enumerate() {
                let gear = config.servos[i.min(5)].gear_damping as f32;
                if let Some(a) = mb.link(dof.link).map(|l| l.assembly_id()) {
                    // Replaces rapier's default 0.1 N m s/rad, which would swamp the wrist.
                    if let Some(slot) = mb.damping_mut().get_mut(a) {
                        *slot = gear;
                    }
                }
                if let Some(link) = mb.link_mut(dof.link) {
                    link.joint.apply_displacement(&[start[i] as f32]);
                    link.joint
                        .data
                        .set_motor_model(dof.axis, MotorModel::ForceBased);
                }
            }
            // `true`: the root joint takes the (shifted) pose of the fixed base body.
            mb.forward_kinematics(&world.bodies, true);
            mb.update_rigid_bodies(&mut world.bodies, true);
        }
        for (name, body) in &bodies {
            // Attached colliders follow their bodies from the first step on; set them now so
            // that queries before it see the start pose too.
            let Some(rb) = world.bodies.get(*body) else {
                continue;
            };
            let pose = *rb.position();
            for part in robot_parts.iter().filter(|p| &p.name == name) {
                if let Some(co) = world.colliders.get_mut(part.handle)
                    && let Some(rel) = co.position_wrt_parent().copied()
                {
                    co.set_position(pose * rel);
                }
            }
        }

        let mut env_parts = Vec::new();
        let mut add_env =
            |world: &mut PhysicsWorld, name: &str, builder: ColliderBuilder, mount: bool| {
                let g = if mount {
                    groups(G_MOUNT, Group::ALL.difference(link_group(BASE_LINK)))
                } else {
                    groups(G_OBSTACLE, Group::ALL)
                };
                let handle = world.colliders.insert(builder.collision_groups(g).build());
                names.insert(handle, name.to_string());
                env_parts.push((
                    Part {
                        name: name.to_string(),
                        handle,
                        body: None,
                    },
                    mount,
                ));
            };
        if config.pedestal_height > 0.0 {
            let h = config.pedestal_height;
            add_env(
                &mut world,
                "pedestal",
                ColliderBuilder::cylinder((0.5 * h) as f32, config.pedestal_radius as f32)
                    .position(to_rapier_pose(&Pose {
                        rotation: [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
                        translation: [0.0, 0.0, 0.5 * h],
                    })),
                true,
            );
        }
        if let Some(table) = &config.table {
            check_range("table.thickness", table.thickness, 1e-3, 10.0)?;
            add_env(
                &mut world,
                TABLE,
                ColliderBuilder::cuboid(
                    table.half_extents[0] as f32,
                    table.half_extents[1] as f32,
                    (0.5 * table.thickness) as f32,
                )
                .translation(Vector::new(
                    table.centre[0] as f32,
                    table.centre[1] as f32,
                    (-0.5 * table.thickness) as f32,
                )),
                true,
            );
        }
        for ob in &config.obstacles {
            let pose = upright(&ob.shape, &ob.pose);
            check_pose(&format!("obstacle `{}` pose", ob.name), &pose)?;
            add_env(
                &mut world,
                &ob.name,
                collider_of(&ob.shape).position(to_rapier_pose(&pose)),
                false,
            );
        }
        let loose = loose_parts::insert(&mut world, &config.parts, &mut names, &mut env_parts)?;

        let (tool_parent_name, tool_offset) =
            chain
                .fixed_offset(TOOL_LINK)
                .ok_or_else(|| PlantError::MissingLink {
                    link: TOOL_LINK.to_string(),
                })?;
        let tool_body = bodies
            .iter()
            .find(|(n, _)| *n == tool_parent_name)
            .map(|(_, b)| *b)
            .ok_or(PlantError::MissingLink {
                link: tool_parent_name,
            })?;
        if config.payload > 0.0 {
            let tool_in_world = base_in_world.compose(&chain.tool_pose(&config.start)?);
            add_payload(
                &mut world,
                tool_body,
                tool_in_world.translation,
                config.payload,
            );
        }

        let mut pulses = [0.0; CHANNELS];
        for (i, p) in pulses.iter_mut().enumerate().take(JOINTS) {
            *p = cal.pulse_of_angle(i, config.start[i]).unwrap_or(0.0);
        }
        pulses[5] = cal.pulse_of_opening(config.gripper_start);

        // The pairs clearances look at, worked out once: a query then hashes no names.
        let env_pairs = robot_parts
            .iter()
            .enumerate()
            .flat_map(|(i, rp)| {
                env_parts
                    .iter()
                    .enumerate()
                    .filter(move |(_, (_, mount))| !(*mount && rp.name == BASE_LINK))
                    .map(move |(j, _)| (i, j))
            })
            .collect();
        let adjacent = &adjacent;
        let self_pairs = robot_parts
            .iter()
            .enumerate()
            .flat_map(|(i, a)| {
                robot_parts
                    .iter()
                    .enumerate()
                    .skip(i + 1)
                    .filter(move |(_, b)| {
                        a.name != b.name && !adjacent.contains(&pair(&a.name, &b.name))
                    })
                    .map(move |(j, _)| (i, j))
            })
            .collect();

        let mut plant = Self {
            world,
            multibody,
            dofs,
            servos,
            motor_damping,
            calibration: cal,
            pulses,
            drives: [Drive::Limp; DOFS],
            coords: start,
            velocities: [0.0; DOFS],
            torques: [0.0; DOFS],
            steps: 0,
            finite: true,
            speed: config.speed,
            // One stabilization sweep per substep: rapier's default, which the reference kept.
            full_step: (config.solver_iterations, config.pgs_iterations, 1),
            // No narrow phase has run yet: the first step cannot know, so it is a full one.
            contact_near: true,
            full_steps: 0,
            chain,
            limits,
            base_in_world,
            tool_parent: (tool_body, tool_offset),
            bodies,
            robot_parts,
            env_parts,
            names,
            env_pairs,
            self_pairs,
            loose,
        };
        plant.coords = plant.read_coords();
        Ok(plant)
    }

    /// Sets the pulse width (us) of every channel, as the SSC-32 outputs them; 0 = no pulse
    /// (that servo goes limp). Non-zero widths are clamped to 500..2500 us.
    pub fn set_pulses(&mut self, pulses: &[f64; CHANNELS]) -> Result<(), PulseError> {
        if let Some((channel, value)) = pulses
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_finite() || **p < 0.0)
        {
            return Err(PulseError::Invalid {
                channel,
                value: *value,
            });
        }
        self.pulses = *pulses;
        Ok(())
    }

    /// The pulses last set (us).
    pub fn pulses(&self) -> [f64; CHANNELS] {
        self.pulses
    }

    /// The target each servo is heading for (rad; gripper opening in m), from the pulses and
    /// the physical calibration, clamped to the joint range; `None` for a limp channel.
    pub fn servo_targets(&self) -> [Option<f64>; CHANNELS] {
        let mut out = [None; CHANNELS];
        for (ch, slot) in out.iter_mut().enumerate() {
            *slot = self.target(ch);
        }
        out
    }

    fn target(&self, channel: usize) -> Option<f64> {
        let p = *self.pulses.get(channel)?;
        if p == 0.0 {
            return None;
        }
        let p = p.clamp(PULSE_RANGE[0], PULSE_RANGE[1]);
        if channel < JOINTS {
            let s = self.servos.get(channel)?;
            let a = self.calibration.angle_of_pulse(channel, p)?;
            Some(a.clamp(s.range[0], s.range[1]))
        } else {
            let o = self.calibration.opening_of_pulse(p);
            Some(o.clamp(0.0, self.limits.gripper_max_opening))
        }
    }

    /// Advances the simulation by one 1 ms step.
    pub fn step(&mut self) {
        let before = self.coords;
        let mut drives = [Drive::Limp; DOFS];
        for (i, drive) in drives.iter_mut().enumerate() {
            let ch = i.min(5);
            let target = self.target(ch).map(|t| if ch == 5 { 0.5 * t } else { t });
            if let (Some(t), Some(s), Some(q)) = (target, self.servos.get(i), before.get(i)) {
                *drive = s.drive(t, *q);
            }
        }
        if let Some((mb, _)) = self.world.multibody_joints.get_mut(self.multibody) {
            for ((dof, drive), damping) in self
                .dofs
                .iter()
                .zip(drives.iter())
                .zip(self.motor_damping.iter())
            {
                let Some(link) = mb.link_mut(dof.link) else {
                    continue;
                };
                let data = &mut link.joint.data;
                match drive {
                    Drive::Limp => {
                        data.set_motor_velocity(dof.axis, 0.0, 0.0);
                        data.set_motor_max_force(dof.axis, 0.0);
                    }
                    Drive::Move {
                        velocity,
                        max_effort,
                        ..
                    } => {
                        data.set_motor_velocity(dof.axis, *velocity as f32, *damping as f32);
                        data.set_motor_max_force(dof.axis, *max_effort as f32);
                    }
                }
            }
        }
        let full = self.speed == PlantSpeed::Reference || self.contact_near;
        let (substeps, sweeps, stabilization) = if full {
            self.full_steps += 1;
            self.full_step
        } else {
            FREE_STEP
        };
        let ip = &mut self.world.integration_parameters;
        ip.num_solver_iterations = substeps;
        ip.num_internal_pgs_iterations = sweeps;
        ip.num_internal_stabilization_iterations = stabilization;
        self.world.step();
        self.steps += 1;
        self.contact_near = self.contact_within(NEAR_CONTACT);
        let after = self.read_coords();
        let gen_vel = self.read_generalized_velocities();
        for i in 0..DOFS {
            self.velocities[i] = (after[i] - before[i]) / DT;
            // The velocity motor is a soft constraint whose impulse is D (v* - v) dt, capped:
            // rapier does not report it, so it is recomputed from the same law.
            self.torques[i] = match drives[i] {
                Drive::Limp => 0.0,
                Drive::Move {
                    velocity,
                    max_effort,
                    ..
                } => {
                    (self.motor_damping[i] * (velocity - gen_vel[i])).clamp(-max_effort, max_effort)
                }
            };
        }
        self.coords = after;
        self.drives = drives;
        self.finite = self.finite && self.check_finite();
    }

    /// Whether the narrow phase holds a contact point (speculative or touching) between two
    /// colliders closer than `margin` (m). It only makes points for pairs within rapier's
    /// prediction distance (2 cm), so a wider margin counts as that.
    fn contact_within(&self, margin: f32) -> bool {
        self.world.narrow_phase.contact_pairs().any(|cp| {
            cp.manifolds()
                .iter()
                .any(|m| m.points.iter().any(|p| p.dist < margin))
        })
    }

    /// How many steps so far ran the configuration's full substeps.
    pub fn full_steps(&self) -> u64 {
        self.full_steps
    }

    fn read_coords(&self) -> [f64; DOFS] {
        let mut out = [f64::NAN; DOFS];
        if let Some((mb, _)) = self.world.multibody_joints.get(self.multibody) {
            for (o, dof) in out.iter_mut().zip(self.dofs.iter()) {
                if let Some(link) = mb.link(dof.link) {
                    *o = f64::from(link.joint().coords()[dof.coord]);
                }
            }
        }
        out
    }

    fn read_generalized_velocities(&self) -> [f64; DOFS] {
        let mut out = [f64::NAN; DOFS];
        if let Some((mb, _)) = self.world.multibody_joints.get(self.multibody) {
            for (o, dof) in out.iter_mut().zip(self.dofs.iter()) {
                if let Some(link) = mb.link(dof.link) {
                    *o = mb
                        .joint_velocity(link)
                        .get(0)
                        .map_or(f64::NAN, |v| f64::from(*v));
                }
            }
        }
        out
    }

    fn check_finite(&self) -> bool {
        let bodies_ok = self.bodies.iter().all(|(_, h)| {
            self.world.bodies.get(*h).is_some_and(|rb| {
                rb.position().is_finite()
                    && rb.linvel().is_finite()
                    && rb.angvel().is_finite()
                    && rb.is_enabled()
            })
        });
        bodies_ok
            && self.world.physics_pipeline.quarantine().is_empty()
            && self.coords.iter().all(|c| c.is_finite())
            && self.velocities.iter().all(|v| v.is_finite())
            && self.torques.iter().all(|t| t.is_finite())
    }

    /// Has every body, joint coordinate, velocity and torque stayed finite (and nothing been
    /// quarantined by rapier) at every step so far?
    pub fn all_finite(&self) -> bool {
        self.finite
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.steps as f64 * DT
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Joint angles q1..q5 (rad), the standard-DH q's.
    pub fn joint_angles(&self) -> [f64; JOINTS] {
        let mut q = [0.0; JOINTS];
        q.copy_from_slice(&self.coords[..JOINTS]);
        q
    }

    /// Joint speeds (rad/s) over the last step, by finite differences.
    pub fn joint_velocities(&self) -> [f64; JOINTS] {
        let mut v = [0.0; JOINTS];
        v.copy_from_slice(&self.velocities[..JOINTS]);
        v
    }

    /// Gripper opening (m): the sum of both fingers' travel.
    pub fn gripper_opening(&self) -> f64 {
        self.coords[JOINTS] + self.coords[JOINTS + 1]
    }

    /// Torque each servo delivered in the last step (N m; channel 5: force per finger, N).
    pub fn servo_torques(&self) -> [f64; CHANNELS] {
        let mut t = [0.0; CHANNELS];
        t[..JOINTS].copy_from_slice(&self.torques[..JOINTS]);
        t[5] = 0.5 * (self.torques[JOINTS] + self.torques[JOINTS + 1]);
        t
    }

    /// Limits from the URDF.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Pose of frame 0 (the arm's base) in the world.
    pub fn base_in_world(&self) -> Pose {
        self.base_in_world
    }

    /// The tool frame (DH frame 5) in frame 0: the URDF's kinematics in `f64`, evaluated at
    /// the measured joint angles.
    pub fn tool_pose(&self) -> Pose {
        self.chain
            .tool_pose(&self.joint_angles())
            .unwrap_or(Pose::IDENTITY)
    }

    /// The tool frame in the world.
    pub fn tool_pose_world(&self) -> Pose {
        self.base_in_world.compose(&self.tool_pose())
    }

    /// The tool frame in the world as the physics bodies have it (`f32`): the tool's parent
    /// link body composed with the URDF's fixed tool offset.
    pub fn tool_pose_world_from_bodies(&self) -> Pose {
        let (body, offset) = &self.tool_parent;
        self.world
            .bodies
            .get(*body)
            .map(|rb| to_f64_pose(rb.position()).compose(offset))
            .unwrap_or(Pose::IDENTITY)
    }

    /// World poses of every link body.
    pub fn link_poses(&self) -> Vec<LinkPose> {
        self.bodies
            .iter()
            .filter_map(|(name, h)| {
                self.world.bodies.get(*h).map(|rb| LinkPose {
                    name: name.clone(),
                    pose: to_f64_pose(rb.position()),
                })
            })
            .collect()
    }

    /// Pairs in contact (separation <= 0) found by the last step's narrow phase, deepest
    /// point per pair, sorted by name. Joined links never collide, so never appear.
    pub fn contacts(&self) -> Vec<Contact> {
        let mut out = Vec::new();
        for cp in self.world.narrow_phase.contact_pairs() {
            let (Some(co1), Some(co2)) = (
                self.world.colliders.get(cp.collider1),
                self.world.colliders.get(cp.collider2),
            ) else {
                continue;
            };
            let mut deepest: Option<(f32, Vector)> = None;
            for m in cp.manifolds() {
                for pt in &m.points {
                    if pt.dist <= 0.0 && deepest.is_none_or(|(d, _)| pt.dist < d) {
                        let p1 = co1.position().transform_point(pt.local_p1);
                        let p2 = co2.position().transform_point(pt.local_p2);
                        deepest = Some((pt.dist, (p1 + p2) * 0.5));
                    }
                }
            }
            if let Some((dist, p)) = deepest {
                let a = self.names.get(&cp.collider1).cloned().unwrap_or_default();
                let b = self.names.get(&cp.collider2).cloned().unwrap_or_default();
                let (body_a, body_b) = if a <= b { (a, b) } else { (b, a) };
                out.push(Contact {
                    body_a,
                    body_b,
                    depth: -f64::from(dist),
                    point: [f64::from(p.x), f64::from(p.y), f64::from(p.z)],
                });
            }
        }
        out.sort_by(|x, y| {
            (&x.body_a, &x.body_b)
                .cmp(&(&y.body_a, &y.body_b))
                .then(y.depth.total_cmp(&x.depth))
        });
        out.dedup_by(|x, y| x.body_a == y.body_a && x.body_b == y.body_b);
        out
    }

    fn part_pose(&self, part: &Part) -> Option<rapier3d::math::Pose> {
        let co = self.world.colliders.get(part.handle)?;
        match part.body {
            Some(b) => {
                let rb = self.world.bodies.get(b)?;
                Some(*rb.position() * *co.position_wrt_parent()?)
            }
            None => Some(*co.position()),
        }
    }

    /// Minimum distances robot-environment and between links not joined by a joint, at the
    /// current pose (parry3d, computed on request).
    ///
    /// Cost: one AABB per collider, then an exact distance only for pairs whose AABBs are
    /// closer than the best distance found so far; a few us for the bare arm.
    pub fn clearances(&self) -> Clearances {
        let bounds = |p: &Part| {
            let pose = self.part_pose(p)?;
            let co = self.world.colliders.get(p.handle)?;
            Some((pose, co.shape().compute_aabb(&pose)))
        };
        let robot: Vec<_> = self.robot_parts.iter().map(bounds).collect();
        let env: Vec<_> = self.env_parts.iter().map(|(p, _)| bounds(p)).collect();
        let loose =
            |&(_, j): &(usize, usize)| self.env_parts.get(j).is_some_and(|(p, _)| p.body.is_some());
        let (part_pairs, fixed_pairs): (Vec<_>, Vec<_>) =
            self.env_pairs.iter().copied().partition(loose);
        let env_part = |j: usize| self.env_parts.get(j).map(|(p, _)| p);
        Clearances {
            environment: self.closest(&fixed_pairs, &robot, &env, env_part),
            parts: self.closest(&part_pairs, &robot, &env, env_part),
            self_links: self.closest(&self.self_pairs, &robot, &robot, |j| {
                self.robot_parts.get(j)
            }),
        }
    }

    /// The closest of `pairs` (robot part index, other part index), from the parts' bounds.
    fn closest<'a>(
        &'a self,
        pairs: &[(usize, usize)],
        robot: &[Option<Bounds>],
        others: &[Option<Bounds>],
        other: impl Fn(usize) -> Option<&'a Part>,
    ) -> Option<Clearance> {
        let mut best = None;
        for &(i, j) in pairs {
            if let (Some(a), Some(Some(ab)), Some(b), Some(Some(bb))) = (
                self.robot_parts.get(i),
                robot.get(i),
                other(j),
                others.get(j),
            ) {
                self.closer(&mut best, a, ab, b, bb);
            }
        }
        best
    }

    fn closer(
        &self,
        best: &mut Option<Clearance>,
        a: &Part,
        (apose, aaabb): &Bounds,
        b: &Part,
        (bpose, baabb): &Bounds,
    ) {
        let gap = aabb_distance(aaabb, baabb);
        if best.as_ref().is_some_and(|c| gap >= c.distance) {
            return;
        }
        let (Some(ca), Some(cb)) = (
            self.world.colliders.get(a.handle),
            self.world.colliders.get(b.handle),
        ) else {
            return;
        };
        if let Ok(d) = query::distance(apose, ca.shape(), bpose, cb.shape()) {
            let d = f64::from(d.distance);
            if best.as_ref().is_none_or(|c| d < c.distance) {
                let points =
                    match query::closest_points(apose, ca.shape(), bpose, cb.shape(), f32::MAX) {
                        Ok(query::ClosestPoints::WithinMargin(p, q)) => {
                            Some([p, q].map(|v| [f64::from(v.x), f64::from(v.y), f64::from(v.z)]))
                        }
                        _ => None,
                    };
                *best = Some(Clearance {
                    distance: d,
                    between: (a.name.clone(), b.name.clone()),
                    points,
                });
            }
        }
    }
}

fn aabb_distance(a: &Aabb, b: &Aabb) -> f64 {
    let gap =
        |lo1: f32, hi1: f32, lo2: f32, hi2: f32| f64::from((lo2 - hi1).max(lo1 - hi2).max(0.0));
    let dx = gap(a.mins.x, a.maxs.x, b.mins.x, b.maxs.x);
    let dy = gap(a.mins.y, a.maxs.y, b.mins.y, b.maxs.y);
    let dz = gap(a.mins.z, a.maxs.z, b.mins.z, b.maxs.z);
    (dx * dx + dy * dy + dz * dz).sqrt()
}

pub(crate) fn read_limits(robot: &urdf_rs::Robot) -> Result<Limits, PlantError> {
    let find = |name: &str| {
        robot
            .joints
            .iter()
            .find(|j| j.name == name)
            .ok_or_else(|| PlantError::MissingJoint {
                joint: name.to_string(),
            })
    };
    let mut l = Limits {
        lower: [0.0; JOINTS],
        upper: [0.0; JOINTS],
        velocity: [0.0; JOINTS],
        effort: [0.0; JOINTS],
        gripper_max_opening: 0.0,
        gripper_velocity: 0.0,
        gripper_effort: 0.0,
    };
    for (i, name) in ARM_JOINTS.iter().enumerate() {
        let j = find(name)?;
        l.lower[i] = j.limit.lower;
        l.upper[i] = j.limit.upper;
        l.velocity[i] = j.limit.velocity;
        l.effort[i] = j.limit.effort;
    }
    let f = find(FINGER_JOINTS[0])?;
    l.gripper_max_opening = 2.0 * f.limit.upper;
    l.gripper_velocity = 2.0 * f.limit.velocity;
    l.gripper_effort = f.limit.effort;
    Ok(l)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Puts the joints at `q` (five angles, then each finger's travel) without stepping.
    fn pose_joints(plant: &mut Plant, q: &[f64; DOFS]) {
        let Some((mb, _)) = plant.world.multibody_joints.get_mut(plant.multibody) else {
            panic!("multibody");
        };
        for (dof, target) in plant.dofs.iter().zip(q.iter()) {
            let link = mb.link_mut(dof.link).expect("link");
            let now = link.joint.coords()[dof.coord];
            link.joint.apply_displacement(&[*target as f32 - now]);
        }
        mb.forward_kinematics(&plant.world.bodies, true);
        mb.update_rigid_bodies(&mut plant.world.bodies, false);
    }

    fn steps(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..n).map(move |i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
    }

    #[test]
    fn excluded_pairs_never_touch_over_the_joint_ranges() {
        let config = PlantConfig {
            table: None,
            pedestal_height: 0.0,
            ..PlantConfig::default()
        };
        let mut plant = Plant::new(&config).expect("plant");
        let l = *plant.limits();
        // base_link-link2 depends on q2 alone (the hub is round about joint 1); the hand
        // pairs on q4, q5 and the fingers alone: this grid covers every pair's motion (a pair
        // moved by q1 or q3 added to the list needs them in the grid too).
        let mut closest = vec![f64::INFINITY; APART.len()];
        for q2 in steps(l.lower[1], l.upper[1], 27) {
            for q4 in steps(l.lower[3], l.upper[3], 37) {
                for q5 in steps(l.lower[4], l.upper[4], 15) {
                    for f in [0.0, 0.5 * l.gripper_max_opening] {
                        pose_joints(&mut plant, &[0.0, q2, 0.0, q4, q5, f, f]);
                        for (c, (a, b)) in closest.iter_mut().zip(APART.iter()) {
                            for pa in plant.robot_parts.iter().filter(|p| p.name == *a) {
                                for pb in plant.robot_parts.iter().filter(|p| p.name == *b) {
                                    let (ca, cb) = (
                                        &plant.world.colliders[pa.handle],
                                        &plant.world.colliders[pb.handle],
                                    );
                                    let d = query::distance(
                                        &plant.part_pose(pa).expect("pose"),
                                        ca.shape(),
                                        &plant.part_pose(pb).expect("pose"),
                                        cb.shape(),
                                    )
                                    .expect("distance");
                                    *c = c.min(f64::from(d.distance));
                                }
                            }
                        }
                    }
                }
            }
        }
        for ((a, b), c) in APART.iter().zip(closest.iter()) {
            // The doc's bounds: 11 mm, 4.2 mm, 26 mm, 21 mm; the grid only overestimates them.
            assert!(*c > 4e-3, "{a} and {b} come within {c} m");
        }
        let wrist = APART
            .iter()
            .position(|p| *p == ("link3", "link5"))
            .and_then(|i| closest.get(i))
            .expect("link3-link5 listed");
        assert!((wrist - 4.2e-3).abs() < 1e-3, "link3-link5 bound {wrist}");
    }

    #[test]
    fn excluded_pairs_are_filtered_and_others_are_not() {
        let pair_tested = |a: &str, b: &str| link_groups(a).test(link_groups(b));
        assert!(!pair_tested("link3", "link5"));
        assert!(!pair_tested("link5", "link3"));
        assert!(!pair_tested(BASE_LINK, "link2"));
        assert!(!pair_tested("finger_left", "finger_right"));
        assert!(!pair_tested("finger_right", "link4"));
        // The gripper can reach the base and the forearm can reach the base.
        assert!(pair_tested("link5", BASE_LINK));
        assert!(pair_tested("finger_left", "link1"));
        assert!(pair_tested("link3", BASE_LINK));
        assert!(pair_tested("link2", "link5"));
        let mount = groups(G_MOUNT, Group::ALL.difference(link_group(BASE_LINK)));
        assert!(!link_groups(BASE_LINK).test(mount));
        assert!(link_groups("link1").test(mount));
        assert!(link_groups("unknown").test(link_groups("link3")));
    }
}
