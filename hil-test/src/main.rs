//! The `lynx-hil` command line: one subcommand per job, each a thin call into the library.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use lynx_hil::bench::choice::FirmwareArgs;
#[cfg(unix)]
use lynx_hil::tools::virtual_ssc32;
use lynx_hil::tools::{calibrate, drive, kin, profile, realtime, size};
use lynx_hil::{scenario, suite, sweep};

/// Lynx arm firmware, tested in the loop against a physics plant.
///
/// Without a command, runs the whole shipped suite (the seed's experiments) and writes the
/// report to `report/`.
#[derive(Parser)]
#[command(name = "lynx-hil", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run scenarios in the loop (firmware + virtual SSC-32 + plant) and write a report.
    ///
    /// Without SCENARIO, runs every shipped scenario. A SCENARIO is a TOML file or the name
    /// of a shipped one (see `lynx-hil list`). Exits non-zero when any scenario misses its
    /// expected outcome.
    Run(RunArgs),
    /// List the shipped scenarios with their seed section and expected outcome.
    List,
    /// Inspect the firmware's kinematics: fk, jacobian, ik, ivk (tables or JSON lines).
    Kin(kin::KinArgs),
    /// Real-time factor of the whole loop per scenario, beside the plant's own rate.
    Bench(realtime::BenchArgs),
    /// Section sizes of firmware ELF images against flash/RAM budgets and a size snapshot.
    Size(size::SizeArgs),
    /// Where a board's instructions go, by function, from QEMU's log of a run.
    ///
    /// Record the run with one log line per instruction, e.g.
    /// `LYNX_QEMU_ARGS="-singlestep -d exec,nochain -D trace.log" lynx-hil run --firmware
    /// qemu-m0 SCENARIO`, then give the log and the image: each call of `--within` (the
    /// firmware's poll, one per tick) is a window, and the table gives each function's
    /// instructions and calls per window, the compiler's helpers charged to their callers.
    Profile(profile::ProfileArgs),
    /// Drive a real arm on an SSC-32U over a serial port, after the twin passes the scenario.
    ///
    /// The scenario runs first in the digital twin (plant and virtual SSC-32, the same
    /// bytes); a predicted contact, limit or tolerance miss refuses the run. On the arm the
    /// board is read back (QP, Q) as it goes; a mismatch, a silent board or Ctrl-C holds
    /// every servo where it is.
    Drive(drive::DriveArgs),
    /// Jog one channel of the SSC-32U from the keyboard to find its zero pulse.
    Calibrate(calibrate::CalibrateArgs),
    /// Monte Carlo and parameter studies over one scenario, on every core.
    ///
    /// `lynx-hil sweep SWEEP.toml` runs the study (or `--shard I/N` of it) and writes
    /// results.csv, results.arrow (with the `arrow` feature), every sample's scenario under
    /// samples/ and index.html; `lynx-hil sweep merge OUT DIR...` joins shards. Samples that
    /// miss their expected outcome are results, not errors: the exit code is non-zero only
    /// when the sweep itself could not run. See docs/sweeps.md.
    Sweep(SweepArgs),
    /// The virtual SSC-32U on a pseudo-terminal; prints its device path.
    #[cfg(unix)]
    VirtualSsc32(virtual_ssc32::VirtualSsc32Args),
}

#[derive(Args, Default)]
struct RunArgs {
    /// Scenario files or shipped scenario names.
    scenarios: Vec<PathBuf>,
    /// Folder for the report (one folder per scenario, index.html, index.md).
    #[arg(long, default_value = "report")]
    out: PathBuf,
    #[command(flatten)]
    firmware: FirmwareArgs,
    /// Also write each run as a recording (`<out>/<scenario>/run.mcap` for `mcap`).
    #[arg(long, value_enum)]
    record: Option<lynx_hil::recording::RecordFormat>,
    /// Fail the run when a board's RAM at its stack's peak (statics + stack) is over this
    /// many bytes in any scenario (CI: 8192, a small Cortex-M's RAM).
    #[arg(long, value_name = "BYTES")]
    ram_budget: Option<u64>,
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// The sweep file.
    file: Option<PathBuf>,
    /// Folder for the results (default: report/sweeps/<sweep file stem>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: every available core).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    jobs: Option<u16>,
    /// Run only samples k with k % N == I, e.g. `--shard 0/4`.
    #[arg(long, default_value = "0/1")]
    shard: sweep::sample::Shard,
    /// Run the study with one worker, then with `--jobs` (default every core), and print
    /// samples per second side by side (the rows must agree); the page is written once.
    #[arg(long, conflicts_with = "shard")]
    scaling: bool,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Join the results folders of a study's shards into OUT, as one unsharded run.
    Merge {
        /// The merged results folder.
        out: PathBuf,
        /// The shards' results folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
    /// Print studies' figures as a Markdown table: position RMS / max (mm) of each run, one
    /// parameter's values down and another's across, bold where the run passed.
    Table {
        /// Results folders (each with its results.csv), their columns side by side.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The parameter whose values make the rows.
        #[arg(long)]
        rows: String,
        /// The parameter whose values make the columns of each folder.
        #[arg(long)]
        columns: String,
    },
}

fn sweep(args: &SweepArgs) -> Result<ExitCode> {
    match &args.command {
        Some(SweepCommand::Table {
            dirs,
            rows,
            columns,
        }) => out(&sweep::table::table(dirs, rows, columns)?)?,
        Some(SweepCommand::Merge { out: dir, dirs }) => {
            let merged = sweep::merge::merge(dir, dirs)?;
            out(&format!(
                "{} samples merged from {} folders\npage: {}\n",
                merged.rows.len(),
                dirs.len(),
                merged.page.display()
            ))?;
        }
        None => return sweep_study(args),
    }
    Ok(ExitCode::SUCCESS)
}

/// `lynx-hil sweep SWEEP.toml`: runs a study (or measures its scaling).
fn sweep_study(args: &SweepArgs) -> Result<ExitCode> {
    let Some(file) = &args.file else {
        anyhow::bail!("name a sweep file (`lynx-hil sweep SWEEP.toml`), `merge` or `table`");
    };
    let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("sweep");
    let options = sweep::run::Options {
        out: args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("report/sweeps").join(stem)),
        jobs: args.jobs.map(usize::from),
        shard: args.shard,
        progress: std::io::stderr().is_terminal(),
    };
    if args.scaling {
        let most = sweep::run::threads(options.jobs);
        let figures = sweep::scaling::measure(file, &options.out, &[1, most])?;
        out(&sweep::scaling::table(&figures))?;
        return Ok(ExitCode::SUCCESS);
    }
    let swept = sweep::run::run(file, &options)?;
    out(&swept.describe())?;
    Ok(ExitCode::SUCCESS)
}

fn run(args: &RunArgs) -> Result<ExitCode> {
    let files = suite::resolve(&args.scenarios)?;
    let firmware = args.firmware.choice()?;
    let result = suite::run_recorded(
        &files,
        &args.out,
        std::io::stderr().is_terminal(),
        &firmware,
        args.record,
    )?;
    out(&suite::print_summary(&result))?;
    let misses = args
        .ram_budget
        .map_or_else(Vec::new, |b| suite::ram_budget_misses(&result, b));
    for m in &misses {
        out(&format!("FAIL {m}\n"))?;
    }
    Ok(if result.all_passed() && misses.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Writes to stdout; a reader that went away (`| head`) ends the output quietly.
fn out(text: &str) -> Result<()> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

fn list() -> Result<ExitCode> {
    let mut text = String::new();
    for f in scenario::list(&scenario::shipped_dir())? {
        let s = scenario::Scenario::load(&f)?;
        text.push_str(&format!(
            "{:<48} {:<7} {:<17} {}\n",
            s.name,
            s.seed_section,
            s.expected.outcome().name(),
            s.title
        ));
    }
    out(&text)?;
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        None => run(&RunArgs {
            out: PathBuf::from("report"),
            ..RunArgs::default()
        }),
        Some(Command::Run(args)) => run(args),
        Some(Command::List) => list(),
        Some(Command::Sweep(args)) => sweep(args),
        Some(Command::Kin(args)) => kin::run(args),
        Some(Command::Bench(args)) => {
            realtime::run(args).and_then(|(text, code)| out(&text).map(|()| code))
        }
        Some(Command::Drive(args)) => {
            drive::run(args).and_then(|(text, code)| out(&text).map(|()| code))
        }
        Some(Command::Calibrate(args)) => {
            calibrate::run(args).and_then(|text| out(&text).map(|()| ExitCode::SUCCESS))
        }
        #[cfg(unix)]
        Some(Command::VirtualSsc32(args)) => virtual_ssc32::run(args).map(|()| ExitCode::SUCCESS),
        Some(Command::Size(args)) => {
            size::run(args).and_then(|(text, code)| out(&text).map(|()| code))
        }
        Some(Command::Profile(args)) => {
            profile::run(args).and_then(|(text, code)| out(&text).map(|()| code))
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
