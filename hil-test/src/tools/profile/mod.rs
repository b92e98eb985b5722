//! `lynx-hil profile`: where a board's instructions go, by function, from QEMU's log of
//! every instruction it executed.
//!
//! The board's own cost figures (SysTick, `firmware_cost.md`) say how many instructions a
//! tick takes and in which phase; this says in which functions. Either run a scenario with
//! the log on and read it at once, the board's figures printed beside the log's:
//!
//! ```text
//! lynx-hil profile --firmware qemu-m0 --scenario seed_4_5_1_line_feed_forward \
//!     --through law::cartesian --without preflight::run
//! ```
//!
//! or read a log recorded before (QEMU's options in [`trace::recording_options`], passed
//! through `LYNX_QEMU_ARGS`) against the image that wrote it: `lynx-hil profile trace.log
//! --elf IMAGE`.
//!
//! The log is cut into windows ([`windows`]), one per call of `--within` (by default the
//! firmware's `poll`, which a tick is); `--through` and `--without` pick the windows (the
//! motion's Cartesian ticks, say, and not the approach's or the Load's).

pub mod trace;
pub mod windows;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};

use anyhow::{Context, Result, bail};
use clap::Args;

use crate::bench::choice::FirmwareArg;
use crate::bench::qemu::Board;
use crate::record::{CostStats, Summary};
use crate::report::SUMMARY_FILE;
use windows::{Functions, Profile, Profiler};

/// Arguments of `lynx-hil profile`.
#[derive(Debug, Args)]
pub struct ProfileArgs {
    /// QEMU's log of a run with one line per executed instruction, recorded before.
    #[arg(
        value_name = "TRACE",
        required_unless_present = "scenario",
        conflicts_with = "scenario"
    )]
    pub trace: Option<PathBuf>,
    /// Run this scenario (a shipped name or a TOML file) on the board with the log on, and
    /// print the board's own cost figures beside the log's.
    #[arg(long, value_name = "SCENARIO", requires = "firmware")]
    pub scenario: Option<String>,
    /// The board in QEMU that ran, or runs, the image: qemu-m4f, qemu-m0 or qemu-microbit.
    #[arg(long, value_name = "FIRMWARE")]
    pub firmware: Option<FirmwareArg>,
    /// The image (default: where the board's build command puts it).
    #[arg(long, value_name = "ELF")]
    pub elf: Option<PathBuf>,
    /// One window per call of the function named so (the end of its path, or a part of its
    /// name that only it has).
    #[arg(long, value_name = "NAME", default_value = "Firmware<T>::poll")]
    pub within: String,
    /// Keep only the windows in which the function named so (as `--within`) ran; repeated,
    /// in which each ran.
    #[arg(long, value_name = "NAME")]
    pub through: Vec<String>,
    /// Leave out the windows in which the function named so ran (the Load's preflight, say);
    /// repeated, in which any ran.
    #[arg(long, value_name = "NAME")]
    pub without: Vec<String>,
    /// Rows of the tables.
    #[arg(long, default_value_t = 25)]
    pub top: usize,
    /// Fail unless the windows' median and largest count are each within this many
    /// instructions of the board's own count of the motion's ticks (two measurements of
    /// the same ticks: the board's clock, and QEMU's log).
    #[arg(long, value_name = "INSTRUCTIONS", requires = "scenario")]
    pub agree_within: Option<u32>,
}

/// Runs `lynx-hil profile`: the figures, as Markdown, and whether the log and the board
/// agree as `--agree-within` asks.
pub fn run(args: &ProfileArgs) -> Result<(String, ExitCode)> {
    let board = args.firmware.as_ref().map(board_of).transpose()?;
    let elf = match (&args.elf, board) {
        (Some(e), _) => e.clone(),
        (None, Some(b)) => b.default_elf(),
        (None, None) => bail!("--elf: the image that wrote the trace (or --firmware, its board)"),
    };
    if let Some(b) = board {
        b.check_binary(&elf)?;
    }
    let functions = Functions::of_elf(&elf)?;
    let pick = |names: &[String], option: &str| -> Result<Vec<usize>> {
        names
            .iter()
            .map(|n| functions.named(n).with_context(|| format!("{option} {n}")))
            .collect()
    };
    let within = functions.named(&args.within).context("--within")?;
    let through = pick(&args.through, "--through")?;
    let without = pick(&args.without, "--without")?;
    let mut profiler = Profiler::new(&functions, within, through.clone(), without);
    let (instructions, board_costs, source) = match (&args.trace, &args.scenario, board) {
        (Some(path), _, _) => (
            trace::read(path, &mut profiler)?,
            None,
            path.display().to_string(),
        ),
        (None, Some(scenario), Some(b)) => {
            let run = Recording::run(b, &elf, scenario)?;
            let n = trace::read(&run.trace, &mut profiler)?;
            (n, run.costs()?, format!("{scenario} on {}", b.name()))
        }
        _ => bail!("give a TRACE, or --scenario with --firmware"),
    };
    let profile = profiler.finish();
    let Some(spread) = profile.spread() else {
        bail!(
            "no window of `{}`{} in {source}",
            functions.name(within),
            through_names(&functions, &through)
        );
    };
    let mut out = format!("{instructions} instructions in the log of {source}\n");
    out.push_str(&report(
        &functions,
        within,
        &through,
        &profile,
        (&spread, board_costs.as_ref()),
        args.top,
    ));
    let mut code = ExitCode::SUCCESS;
    if let Some(limit) = args.agree_within {
        let board = board_costs.context("--agree-within: the run reported no tick costs")?;
        if let Err(e) = agree(&spread, &board, limit) {
            let _ = writeln!(out, "\nFAILED: {e:#}");
            code = ExitCode::FAILURE;
        }
    }
    Ok((out, code))
}

/// Fails unless the log's median and largest window are each within `limit` instructions
/// of the board's.
fn agree(log: &CostStats, board: &CostStats, limit: u32) -> Result<()> {
    for (what, log, own) in [
        ("median", log.median, board.median),
        ("max", log.max, board.max),
    ] {
        let gap = log.abs_diff(own);
        if gap > limit {
            bail!(
                "the log's windows and the board's count disagree: {what} {log} against \
                 {own}, {gap} instructions apart (limit {limit})"
            );
        }
    }
    Ok(())
}

/// The QEMU board of a `--firmware` value.
fn board_of(f: &FirmwareArg) -> Result<Board> {
    match f {
        FirmwareArg::QemuM4f => Ok(Board::M4f),
        FirmwareArg::QemuM0 => Ok(Board::M0),
        FirmwareArg::QemuMicrobit => Ok(Board::Microbit),
        other => bail!(
            "--firmware {other}: a profile reads QEMU's log, so the board must be one in QEMU \
             (qemu-m4f, qemu-m0 or qemu-microbit)"
        ),
    }
}

/// A scenario run on a board by `lynx-hil run` with the log on, in a folder of its own that
/// goes when this does.
struct Recording {
    dir: PathBuf,
    trace: PathBuf,
}

impl Recording {
    fn run(board: Board, elf: &Path, scenario: &str) -> Result<Recording> {
        let dir = std::env::temp_dir().join(format!("lynx-profile-{}", std::process::id()));
        // LYNX_QEMU_ARGS is split at white space.
        if dir.display().to_string().contains(char::is_whitespace) {
            bail!(
                "the temporary folder {} has white space in its path, which QEMU's options \
                 cannot carry (set TMPDIR)",
                dir.display()
            );
        }
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("creating the folder {}", dir.display()))?;
        let recording = Recording {
            trace: dir.join("trace.log"),
            dir,
        };
        let options = trace::recording_options(trace::qemu_version()?, &recording.trace);
        let exe = std::env::current_exe().context("finding lynx-hil's own executable")?;
        let status = Command::new(&exe)
            .arg("run")
            .args(["--firmware", board.name()])
            .arg("--elf")
            .arg(elf)
            .arg("--out")
            .arg(recording.dir.join("report"))
            .arg(scenario)
            .env("LYNX_QEMU_ARGS", options.join(" "))
            .stdout(Stdio::null())
            .status()
            .with_context(|| format!("running {} run {scenario}", exe.display()))?;
        // A scenario that misses its expected outcome still ran: its log is a profile.
        if !recording.trace.exists() {
            bail!("`lynx-hil run {scenario}` ({status}) left no log of QEMU's");
        }
        Ok(recording)
    }

    /// The board's own figures for the motion's ticks, from the run's summary.
    fn costs(&self) -> Result<Option<CostStats>> {
        let report = self.dir.join("report");
        let mut summaries = Vec::new();
        for entry in std::fs::read_dir(&report)
            .with_context(|| format!("reading the run's report {}", report.display()))?
        {
            let path = entry?.path().join(SUMMARY_FILE);
            if path.exists() {
                summaries.push(path);
            }
        }
        let [path] = summaries.as_slice() else {
            bail!(
                "{} summaries in {}, expected one",
                summaries.len(),
                report.display()
            );
        };
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let summary: Summary =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        Ok(summary.tick_cost)
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        // The log is a gigabyte for a few seconds of motion.
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// ` through `a` and `b``, or nothing.
fn through_names(functions: &Functions, through: &[usize]) -> String {
    if through.is_empty() {
        return String::new();
    }
    let names: Vec<String> = through
        .iter()
        .map(|&t| format!("`{}`", functions.name(t)))
        .collect();
    format!(" through {}", names.join(" and "))
}

/// The profile as Markdown: the windows' spread `log` (beside the board's own figures,
/// when known), then the functions and the helpers by their payers, per window.
pub fn report(
    functions: &Functions,
    within: usize,
    through: &[usize],
    profile: &Profile,
    (log, board): (&CostStats, Option<&CostStats>),
    top: usize,
) -> String {
    let n = profile.windows.len();
    let sum: u64 = profile.windows.iter().sum();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{n} windows of `{}`{}{}{}\n",
        functions.name(within),
        through_names(functions, through),
        if profile.skipped > 0 {
            format!(" ({} others left out)", profile.skipped)
        } else {
            String::new()
        },
        if profile.unfinished {
            " (the last, unfinished, left out)"
        } else {
            ""
        },
    );
    out.push_str(
        "| instructions per tick | ticks | min | median | max |\n|---|---:|---:|---:|---:|\n",
    );
    let _ = writeln!(
        out,
        "| the log's windows | {} | {} | {} | {} |",
        log.ticks, log.min, log.median, log.max
    );
    if let Some(b) = board {
        let _ = writeln!(
            out,
            "| the board's own count (its clock), the motion's ticks | {} | {} | {} | {} |",
            b.ticks, b.min, b.median, b.max
        );
    }
    out.push('\n');
    out.push_str(&functions_table(functions, profile, sum, n, top));
    out.push_str(&helpers_table(functions, profile, n, top));
    out
}

/// Each function's own instructions and calls per window, the largest first.
fn functions_table(
    functions: &Functions,
    profile: &Profile,
    sum: u64,
    n: usize,
    top: usize,
) -> String {
    let per = |x: u64| x as f64 / n as f64;
    let share = |x: u64| 100.0 * x as f64 / sum as f64;
    let mut rows: Vec<usize> = (0..functions.len())
        .filter(|&i| profile.own[i] > 0)
        .collect();
    rows.sort_by(|&a, &b| profile.own[b].cmp(&profile.own[a]).then(a.cmp(&b)));
    let mut out = String::from(
        "| function | instructions per window | share | calls per window | per call |\n",
    );
    out.push_str("|---|---:|---:|---:|---:|\n");
    let mut shown = 0;
    for &i in rows.iter().take(top) {
        shown += profile.own[i];
        let calls = profile.calls[i];
        let per_call = if calls > 0 {
            format!("{:.0}", profile.own[i] as f64 / calls as f64)
        } else {
            "-".into()
        };
        let _ = writeln!(
            out,
            "| `{}` | {:.0} | {:.1} % | {:.1} | {per_call} |",
            functions.name(i),
            per(profile.own[i]),
            share(profile.own[i]),
            per(calls),
        );
    }
    let rest = sum - shown;
    let _ = writeln!(
        out,
        "| (the other {} functions, and code no symbol names) | {:.0} | {:.1} % | | |",
        rows.len().saturating_sub(top),
        per(rest),
        share(rest)
    );
    let _ = writeln!(out, "| all | {:.0} | 100.0 % | | |", per(sum));
    out
}

/// The compiler's helpers by the function that called them, per window, the largest first.
fn helpers_table(functions: &Functions, profile: &Profile, n: usize, top: usize) -> String {
    let mut helpers: Vec<(&(Option<usize>, usize), &u64)> = profile.helpers.iter().collect();
    if helpers.is_empty() {
        return String::new();
    }
    helpers.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    let mut out =
        String::from("\n| compiler helper | paid by | instructions per window |\n|---|---|---:|\n");
    for ((payer, helper), count) in helpers.into_iter().take(top) {
        let payer = payer.map_or("(code no symbol names)", |p| functions.name(p));
        let _ = writeln!(
            out,
            "| `{}` | `{payer}` | {:.0} |",
            functions.name(*helper),
            *count as f64 / n as f64
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn board(median: u32, max: u32) -> CostStats {
        CostStats {
            ticks: 3,
            min: 1,
            median,
            max,
            phases: None,
        }
    }

    #[test]
    fn the_log_and_the_board_agree_within_the_limit_on_median_and_max() {
        let log = CostStats::of(vec![100, 300, 200]).unwrap();
        assert!(agree(&log, &board(203, 303), 3).is_ok());
        let e = agree(&log, &board(204, 303), 3).unwrap_err().to_string();
        assert!(e.contains("median 200 against 204"), "{e}");
        let e = agree(&log, &board(200, 296), 3).unwrap_err().to_string();
        assert!(
            e.contains("max 300 against 296, 4 instructions apart (limit 3)"),
            "{e}"
        );
        // Below the board's as well as above it.
        assert!(agree(&log, &board(197, 297), 3).is_ok());
        assert!(agree(&log, &board(196, 297), 3).is_err());
    }
}
