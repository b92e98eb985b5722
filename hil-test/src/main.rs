//! The `lynx-hil` command line.

use clap::Parser;

/// Lynx arm firmware, tested in the loop against a physics plant.
#[derive(Parser)]
#[command(name = "lynx-hil", version, about)]
struct Cli {}

fn main() {
    let _cli = Cli::parse();
}
