//! The `lynx-hil` command line: one subcommand per job, each a thin call into the library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use lynx_hil::kin;

/// Lynx arm firmware, tested in the loop against a physics plant.
#[derive(Parser)]
#[command(name = "lynx-hil", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect the firmware's kinematics: fk, jacobian, ik, ivk (tables or JSON lines).
    Kin(kin::KinArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Kin(args) => kin::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
