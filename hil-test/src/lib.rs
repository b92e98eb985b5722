//! `lynx-hil`: the firmware and the plant in lockstep, joined only through bytes.

pub mod board;
pub mod kin;
pub mod record;
pub mod harness;
pub mod port;
pub mod scenario;
