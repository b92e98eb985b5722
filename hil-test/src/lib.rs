//! `lynx-hil`: the firmware and the plant in lockstep, joined only through bytes.
//!
//! The folders follow one control period's data: [`scenario`] says what to run, [`mod@bench`]
//! holds what surrounds the firmware (host end, firmware ports, the virtual SSC-32, fault
//! injection), [`lockstep`] runs the periods, [`judge`] turns what was seen into a verdict,
//! [`record`] and [`report`] keep it, [`suite`] runs many, [`sweep`] runs one scenario over many parameter values. [`tools`] are the command line's
//! other jobs (kinematics, image sizes, real-time factor), not parts of the harness.

pub mod bench;
pub mod judge;
pub mod lockstep;
pub mod record;
pub mod recording;
pub mod report;
pub mod scenario;
pub mod suite;
pub mod sweep;
pub mod tools;
