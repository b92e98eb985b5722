//! Loose parts in a scenario's environment: what stands on the table for the gripper, where
//! each must end, and what a contact touching a part is: handling it (a finger on a part, a
//! part on the table), a part astray (on an obstacle or another part), or the arm's
//! collision.

use anyhow::{Context, Result, bail};
use lynx_plant::{FINGER_LINKS, Part, PartShape, Pose, TABLE};
use serde::{Deserialize, Serialize};

use super::{Environment, Scenario};

/// A part on the bench (`[[environment.parts]]`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PartEntry {
    /// Name, as contacts and reports give it.
    pub name: String,
    /// Its shape (`{ type = "box", half_extents = [..] }` or `{ type = "cylinder", radius,
    /// half_height }`, axis vertical).
    pub shape: PartShape,
    /// Mass (kg).
    pub mass: f64,
    /// Friction coefficient against the fingers and the table.
    pub friction: f64,
    /// Centre in the world frame (m): standing on the table, z is its half height.
    pub position: [f64; 3],
    /// Turn about the vertical (rad).
    #[serde(default)]
    pub yaw: f64,
    /// Where the part must end, when the scenario moves it.
    #[serde(default)]
    pub place: Option<PlaceTarget>,
}

/// Where a part must end: its centre and its turn about the vertical, standing upright.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlaceTarget {
    /// Centre in the world frame (m).
    pub position: [f64; 3],
    /// Turn about the vertical (rad).
    #[serde(default)]
    pub yaw: f64,
}

impl PlaceTarget {
    /// The target as a pose.
    pub fn pose(&self) -> Pose {
        upright_pose(self.position, self.yaw)
    }
}

/// A pose turned by `yaw` about the world's vertical.
fn upright_pose(position: [f64; 3], yaw: f64) -> Pose {
    let (s, c) = yaw.sin_cos();
    Pose {
        rotation: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
        translation: position,
    }
}

impl PartEntry {
    /// The plant's part.
    pub fn part(&self) -> Part {
        Part {
            name: self.name.clone(),
            shape: self.shape,
            mass: self.mass,
            friction: self.friction,
            pose: upright_pose(self.position, self.yaw),
        }
    }

    /// The narrowest width the fingers can close on (m): closed further, they hold nothing.
    pub fn grip_width(&self) -> f64 {
        match self.shape {
            PartShape::Box { half_extents: e } => 2.0 * e[0].min(e[1]),
            PartShape::Cylinder { radius, .. } => 2.0 * radius,
        }
    }
}

/// What a contact touching a part is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartContact {
    /// No part in it, or a part touched by an arm's link other than the fingers: the arm's
    /// collision.
    Collision,
    /// A finger on a part, or a part on the table: handling it.
    Handling,
    /// A part on an obstacle or on another part: not the arm's collision, but a part that
    /// should not be there.
    Astray,
}

/// What a contact between `a` and `b` is, among `env`'s parts and obstacles.
pub fn classify(env: &Environment, a: &str, b: &str) -> PartContact {
    let is_part = |n: &str| env.parts.iter().any(|p| p.name == n);
    let of = |part: &str, other: &str| {
        if !is_part(part) {
            None
        } else if FINGER_LINKS.contains(&other) || other == TABLE {
            Some(PartContact::Handling)
        } else if is_part(other) || env.obstacles.iter().any(|o| o.name == other) {
            Some(PartContact::Astray)
        } else {
            Some(PartContact::Collision)
        }
    };
    of(a, b)
        .or_else(|| of(b, a))
        .unwrap_or(PartContact::Collision)
}

impl Scenario {
    /// The parts' values, by the plant's own ranges, and what depends on them.
    pub(super) fn validate_parts(&self) -> Result<()> {
        let parts = &self.environment.parts;
        for (i, p) in parts.iter().enumerate() {
            p.part()
                .check(i)
                .map_err(anyhow::Error::from)
                .context("in `environment`")?;
            let key = |what: &str| format!("environment.parts[{i}].{what}");
            for (k, &c) in p.position.iter().enumerate() {
                super::validate::range(&key(&format!("position[{k}]")), c, -5.0, 5.0)?;
            }
            if let Some(t) = &p.place {
                for (k, &c) in t.position.iter().enumerate() {
                    super::validate::range(&key(&format!("place.position[{k}]")), c, -5.0, 5.0)?;
                }
                super::validate::range(&key("place.yaw"), t.yaw, -10.0, 10.0)?;
            }
            super::validate::range(&key("yaw"), p.yaw, -10.0, 10.0)?;
        }
        if !parts.is_empty() && !self.plant.physics {
            bail!(
                "`environment.parts` has {} part(s) but `plant.physics` = false: the ideal arm cannot move them",
                parts.len()
            );
        }
        if self.expected.is_about_parts() && !parts.iter().any(|p| p.place.is_some()) {
            bail!(
                "`expected = \"{}\"` needs a part with a `place` target in `environment.parts`",
                self.expected.outcome().name()
            );
        }
        Ok(())
    }
}
