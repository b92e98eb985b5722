//! Loose parts on the table: boxes and cylinders with mass and friction that the fingers
//! grasp by contact, and what the plant reports of each after a step.

use serde::{Deserialize, Serialize};

use crate::config::Shape;
use crate::error::PlantError;
use crate::plant::{check_pose, check_range};
use crate::pose::Pose;

/// Lightest part (kg): below a gram the solver's contact impulses throw it about.
pub const MIN_MASS: f64 = 1e-3;
/// Heaviest part (kg): five times what the AL5D's shoulder lifts at full reach.
pub const MAX_MASS: f64 = 2.0;
/// Friction coefficient range of a part against the fingers and the table.
pub const FRICTION_RANGE: [f64; 2] = [0.01, 1.5];
/// Range of a part's half extents, radius and half height (m): from what the fingers still
/// hold to what the table still carries.
pub const HALF_SIZE_RANGE: [f64; 2] = [2e-3, 0.15];
/// Overlap (m) at which a part counts as starting inside something: resting on the table
/// within rounding is allowed.
pub const START_OVERLAP: f64 = 5e-4;

/// The shape of a part, centred on its pose; a cylinder's axis is its local z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum PartShape {
    /// A box with the given half extents (m).
    Box {
        /// Half extents along x, y, z (m).
        half_extents: [f64; 3],
    },
    /// A cylinder along its local z.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Half of the length along z (m).
        half_height: f64,
    },
}

impl PartShape {
    /// The same shape as an obstacle's.
    pub fn shape(&self) -> Shape {
        match *self {
            PartShape::Box { half_extents } => Shape::Box { half_extents },
            PartShape::Cylinder {
                radius,
                half_height,
            } => Shape::Cylinder {
                radius,
                half_height,
            },
        }
    }

    /// Its sizes with their names, for checking.
    fn sizes(&self) -> Vec<(&'static str, f64)> {
        match *self {
            PartShape::Box { half_extents: e } => vec![
                ("half_extents[0]", e[0]),
                ("half_extents[1]", e[1]),
                ("half_extents[2]", e[2]),
            ],
            PartShape::Cylinder {
                radius,
                half_height,
            } => vec![("radius", radius), ("half_height", half_height)],
        }
    }
}

/// A part free on the table (or wherever its pose puts it: it falls from there).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// Name used in contacts and readouts.
    pub name: String,
    /// Its shape.
    pub shape: PartShape,
    /// Mass (kg), spread evenly over the shape.
    pub mass: f64,
    /// Friction coefficient against the fingers and the table (the part's decides: rapier
    /// combines the two with the smaller).
    pub friction: f64,
    /// Pose of the shape's centre in the world frame at the start.
    pub pose: Pose,
}

impl Part {
    /// Checks mass, friction, sizes and pose; `index` names the part in the errors.
    pub fn check(&self, index: usize) -> Result<(), PlantError> {
        let field = |what: &str| format!("parts[{index}] `{}` {what}", self.name);
        let range = |what: &str, value: f64, [min, max]: [f64; 2]| {
            check_range(&field(what), value, min, max)
        };
        range("mass", self.mass, [MIN_MASS, MAX_MASS])?;
        range("friction", self.friction, FRICTION_RANGE)?;
        for (what, v) in self.shape.sizes() {
            range(what, v, HALF_SIZE_RANGE)?;
        }
        check_pose(&field("pose"), &self.pose)
    }
}

/// A part after a step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartState {
    /// The part's name.
    pub name: String,
    /// Pose of its centre in the world frame.
    pub pose: Pose,
    /// Whether both fingers touch it.
    pub held: bool,
}
