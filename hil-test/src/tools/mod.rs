//! Tools of the command line beside the harness: the firmware's kinematics on demand
//! ([`kin`]), firmware image sizes against budgets ([`size`]) and where their flash goes
//! ([`flash_breakdown`]), where a board's instructions go ([`profile`]), the loop's real-time factor
//! ([`realtime`]) and the agreement of the plant's two speeds ([`plant_speed`]), a real arm driven over a serial port ([`drive`]), one of its channels
//! jogged to find its zero ([`calibrate`]) and the virtual board on a pseudo-terminal to
//! try them against ([`virtual_ssc32`]).

pub mod calibrate;
pub mod drive;
pub mod flash_breakdown;
pub mod kin;
pub mod plant_speed;
pub mod profile;
pub mod realtime;
pub mod size;
// Pseudo-terminals are a Unix device.
#[cfg(unix)]
pub mod virtual_ssc32;
