//! `lynx-hil`: the firmware and the plant in lockstep, joined only through bytes.

pub mod bench;
pub mod board;
pub mod faults;
pub mod harness;
pub mod kin;
pub mod port;
pub mod qemu;
pub mod record;
pub mod report;
pub mod scenario;
pub mod size;
pub mod suite;
