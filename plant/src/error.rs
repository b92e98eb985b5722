//! Errors of building and driving the plant.

use std::path::PathBuf;

use thiserror::Error;

/// Errors of [`crate::Plant::new`] and of reading the URDF.
#[derive(Debug, Error)]
pub enum PlantError {
    /// The URDF could not be read or parsed.
    #[error("cannot load URDF {path}: {source}")]
    Urdf {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: anyhow::Error,
    },
    /// A link the plant needs is not in the URDF.
    #[error("URDF has no link `{link}` reachable from base_link")]
    MissingLink {
        /// The link's name.
        link: String,
    },
    /// A joint the plant needs is not in the URDF (or was merged away).
    #[error("URDF has no movable joint `{joint}`")]
    MissingJoint {
        /// The joint's name.
        joint: String,
    },
    /// A joint of a type the plant does not model.
    #[error(
        "joint `{joint}` has a type the plant does not model (fixed, revolute, prismatic only)"
    )]
    UnsupportedJoint {
        /// The joint's name.
        joint: String,
    },
    /// A collision element of a kind the drawing does not know (meshes, capsules).
    #[error("link `{link}` has a collision geometry other than a box, cylinder or sphere")]
    UnsupportedGeometry {
        /// The link's name.
        link: String,
    },
    /// A joint axis of zero length or not finite.
    #[error("joint `{joint}` has a zero or non-finite axis")]
    BadJointAxis {
        /// The joint's name.
        joint: String,
    },
    /// A configuration value out of its range.
    #[error("config `{field}` = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// The field.
        field: String,
        /// Its value.
        value: f64,
        /// Lowest allowed.
        min: f64,
        /// Highest allowed.
        max: f64,
    },
    /// Two bodies of the environment share a name, so contacts could not tell them apart.
    #[error("name `{name}` is used twice: parts, obstacles and links need names of their own")]
    DuplicateName {
        /// The name.
        name: String,
    },
    /// A part starts inside something else.
    #[error(
        "part `{part}` starts {:.1} mm inside `{other}`: at most {:.1} mm allowed",
        depth * 1e3,
        limit * 1e3
    )]
    PartOverlaps {
        /// The part.
        part: String,
        /// What it overlaps.
        other: String,
        /// How deep (m).
        depth: f64,
        /// The most allowed (m).
        limit: f64,
    },
    /// Loose parts given to an arm without physics, which could not move them.
    #[error(
        "the ideal arm has no physics: its {count} loose part(s) need the plant (`[plant] physics = true`)"
    )]
    PartsNeedPhysics {
        /// How many parts were given.
        count: usize,
    },
    /// A payload given to an arm without physics, which has no gravity or torques to feel it.
    #[error(
        "the ideal arm has no physics: its {mass} kg payload needs the plant (`[plant] physics = true`)"
    )]
    PayloadNeedsPhysics {
        /// The payload given (kg).
        mass: f64,
    },
}

/// Error of [`crate::Plant::set_pulses`].
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum PulseError {
    /// A pulse width that is negative or not finite (0 means "no pulse").
    #[error("pulse of channel {channel} = {value} us is not a finite width >= 0")]
    Invalid {
        /// The channel.
        channel: usize,
        /// The value given.
        value: f64,
    },
}
