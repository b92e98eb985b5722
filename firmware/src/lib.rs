//! Velocity-kinematics firmware for the 5-DOF Lynx (AL5D-class) arm.
//!
//! `no_std`, no heap, no `unsafe`, generic over the scalar (`f32`, `f64`, fixed point).
//! Layers, from the bottom: the robot description ([`robot`]), kinematics ([`fk`],
//! [`jacobian`], [`twist`], [`ik`], [`singularity`]), statics ([`gravity`], [`sag`]), motion ([`orientation`], [`motion`],
//! [`trajectory`], [`preflight`], [`control`]), and the wires ([`servo`], [`link`], and the
//! bench's [`lockstep`] over one serial line, with the [`stopwatch`] that measures a period by
//! phase).
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable,
        clippy::todo
    )
)]

#[cfg(test)]
extern crate std;

/// The linear-algebra crate the firmware's types come from (use this one on the host, so the
/// versions match).
pub use nalgebra;

pub mod control;
pub mod firmware;
pub mod fk;
pub mod gravity;
pub mod ik;
pub mod jacobian;
pub mod link;
pub mod lockstep;
pub mod motion;
pub mod orientation;
pub mod preflight;
pub mod robot;
pub mod sag;
pub mod scalar;
pub mod servo;
pub mod singularity;
pub mod stopwatch;
pub mod trajectory;
pub mod twist;

#[cfg(test)]
mod test_rng;
