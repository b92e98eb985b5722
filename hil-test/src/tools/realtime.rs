//! `lynx-hil bench`: the real-time factor of the whole loop (firmware in-process, virtual
//! SSC-32, plant at 1 kHz) per scenario, beside the plant's own rate for the same simulated
//! time, so a reader sees where the time goes.
//!
//! Wall times are the best of N runs (the least disturbed by other work on the machine).
//! The loop's includes building the plant; the plant's own rate counts its steps only, and
//! the build is shown beside it. The plant alone is timed under both of its speeds
//! ([`PlantSpeed::Reference`], the default, and [`PlantSpeed::Fast`]), so the gain of the
//! fast step is read in the same run; `--agreement` instead runs every shipped physics
//! scenario under both and shows how far its figures move.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use lynx_plant::{DT, Plant, PlantSpeed};
use serde::Serialize;

use crate::bench::choice::{FirmwareArgs, FirmwareChoice};
use crate::scenario::{Expected, Scenario};
use crate::suite::run_scenario_with;

/// The whole loop must run at least this many times faster than real time (issue 6).
pub const TARGET_FACTOR: f64 = 30.0;

/// Arguments of `lynx-hil bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Scenario files or shipped scenario names [default: the shipped ones with physics
    /// that are expected to pass].
    pub scenarios: Vec<PathBuf>,
    /// Runs per scenario; the best wall time counts.
    #[arg(long, default_value_t = 3)]
    pub repeat: u32,
    /// JSON lines (one per scenario, then one for the totals) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// The plant speed of the whole loop's runs: `reference` (the plant's default: the full
    /// substeps every step) or `fast`, to compare the loop's factor.
    #[arg(long, value_parser = parse_speed)]
    pub speed: Option<PlantSpeed>,
    /// Instead of timing: runs every shipped physics scenario (or those named) under both
    /// plant speeds and prints each one's position RMS and max and contacts under both, with
    /// the differences.
    #[arg(long)]
    pub agreement: bool,
    #[command(flatten)]
    pub firmware: FirmwareArgs,
}

/// The timing of one scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchRow {
    /// Scenario name.
    pub scenario: String,
    /// Simulated time of one run (s).
    pub sim_s: f64,
    /// Best wall time of the whole loop (s).
    pub wall_s: f64,
    /// sim_s / wall_s.
    pub factor: f64,
    /// Best wall time of building the plant alone (s).
    pub plant_build_s: f64,
    /// Best wall time of the plant alone stepped for sim_s on constant pulses (s).
    pub plant_step_s: f64,
    /// sim_s / plant_step_s: the plant's own real-time factor.
    pub plant_factor: f64,
    /// Best wall time of one plant step at its default speed, [`PlantSpeed::Reference`] (us).
    pub plant_us_per_step: f64,
    /// Best wall time of one plant step at [`PlantSpeed::Fast`] (us).
    pub fast_us_per_step: f64,
    /// plant_us_per_step / fast_us_per_step.
    pub fast_speedup: f64,
    /// Whether every run met the scenario's expected outcome.
    pub passed: bool,
}

/// Totals over the rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchTotals {
    /// Scenarios timed.
    pub scenarios: usize,
    /// Total simulated time (s).
    pub sim_s: f64,
    /// Total best wall time (s).
    pub wall_s: f64,
    /// sim_s / wall_s of the whole set.
    pub factor: f64,
    /// The slowest scenario's factor.
    pub slowest_factor: f64,
    /// The slowest scenario.
    pub slowest: String,
    /// The target factor.
    pub target: f64,
    /// Whether the slowest scenario reaches the target.
    pub target_met: bool,
}

/// The shipped scenarios that drive the physical plant and are expected to pass: the ones
/// that run their whole motion, so their time is the loop's steady cost.
pub fn default_scenarios() -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for f in crate::suite::resolve(&[])? {
        let s = Scenario::load(&f)?;
        if s.plant.physics && s.expected == Expected::Pass {
            out.push(f);
        }
    }
    Ok(out)
}

fn parse_speed(s: &str) -> Result<PlantSpeed> {
    match s {
        "fast" => Ok(PlantSpeed::Fast),
        "reference" => Ok(PlantSpeed::Reference),
        other => bail!("--speed `{other}`: expected `fast` or `reference`"),
    }
}

/// Builds the plant of `scenario` at `speed` and steps it for `sim_s` holding the start
/// pulses; returns the wall times (s) of the build and of the steps.
pub fn time_plant(scenario: &Scenario, sim_s: f64, speed: PlantSpeed) -> Result<(f64, f64)> {
    let mut config = scenario.plant_config();
    config.speed = speed;
    let mut pulses = [0.0; 6];
    for (i, p) in pulses.iter_mut().enumerate().take(5) {
        *p = config
            .calibration
            .pulse_of_angle(i, config.start[i])
            .with_context(|| format!("start pulse of joint {}", i + 1))?;
    }
    pulses[5] = config.calibration.pulse_of_opening(config.gripper_start);
    let steps = (sim_s / DT).round() as u64;
    let started = Instant::now();
    let mut plant = Plant::new(&config).context("building the plant")?;
    let built = Instant::now();
    plant
        .set_pulses(&pulses)
        .map_err(|e| anyhow::anyhow!("plant pulses: {e}"))?;
    for _ in 0..steps {
        plant.step();
    }
    let build = (built - started).as_secs_f64();
    let steps = built.elapsed().as_secs_f64();
    if !plant.all_finite() {
        bail!("the plant alone went non-finite holding the start pulses");
    }
    Ok((build, steps))
}

/// Times `scenario` with `firmware`: the whole loop `repeat` times, then the plant alone
/// `repeat` times.
pub fn bench_scenario(
    scenario: &Scenario,
    repeat: u32,
    firmware: &FirmwareChoice,
) -> Result<BenchRow> {
    if repeat == 0 {
        bail!("--repeat 0: at least one run is needed");
    }
    let mut wall = f64::INFINITY;
    let mut sim = 0.0;
    let mut passed = true;
    for _ in 0..repeat {
        let started = Instant::now();
        let record = run_scenario_with(scenario, firmware)?;
        wall = wall.min(started.elapsed().as_secs_f64());
        sim = record.summary.sim_time;
        passed &= record.summary.passed;
    }
    if sim <= 0.0 || !sim.is_finite() {
        bail!("scenario {} simulated no time", scenario.name);
    }
    let (mut build, mut steps, mut fast) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for _ in 0..repeat {
        // Interleaved, so that both speeds see the same spells of load on the machine.
        let (b, s) = time_plant(scenario, sim, PlantSpeed::Reference)?;
        build = build.min(b);
        steps = steps.min(s);
        let (_, f) = time_plant(scenario, sim, PlantSpeed::Fast)?;
        fast = fast.min(f);
    }
    let per_step = |s: f64| s / (sim / DT).round() * 1e6;
    Ok(BenchRow {
        scenario: scenario.name.clone(),
        sim_s: sim,
        wall_s: wall,
        factor: sim / wall,
        plant_build_s: build,
        plant_step_s: steps,
        plant_factor: sim / steps,
        plant_us_per_step: per_step(steps),
        fast_us_per_step: per_step(fast),
        fast_speedup: steps / fast,
        passed,
    })
}

/// Totals of `rows` (at least one).
pub fn totals(rows: &[BenchRow]) -> Result<BenchTotals> {
    let slowest = rows
        .iter()
        .min_by(|a, b| a.factor.total_cmp(&b.factor))
        .context("no scenario was timed")?;
    let sim: f64 = rows.iter().map(|r| r.sim_s).sum();
    let wall: f64 = rows.iter().map(|r| r.wall_s).sum();
    Ok(BenchTotals {
        scenarios: rows.len(),
        sim_s: sim,
        wall_s: wall,
        factor: sim / wall,
        slowest_factor: slowest.factor,
        slowest: slowest.scenario.clone(),
        target: TARGET_FACTOR,
        target_met: slowest.factor >= TARGET_FACTOR,
    })
}

/// Width of a table's scenario column: the longest name, or the heading's.
pub fn scenario_width<'a>(names: impl Iterator<Item = &'a str>) -> usize {
    names.map(str::len).max().unwrap_or(0).max("scenario".len())
}

/// The table and its footer.
pub fn table(rows: &[BenchRow], t: &BenchTotals, repeat: u32) -> String {
    let width = scenario_width(rows.iter().map(|r| r.scenario.as_str()));
    let mut s = format!(
        "{:<width$} {:>7} {:>8} {:>8} {:>9} {:>9} {:>8} {:>7} {:>7} {:>7} {:>6}\n",
        "scenario",
        "sim_s",
        "wall_s",
        "factor",
        "build_s",
        "plant_s",
        "plant_x",
        "us_step",
        "fast_us",
        "speedup",
        "passed"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<width$} {:>7.2} {:>8.3} {:>8.1} {:>9.4} {:>9.3} {:>8.1} {:>7.1} {:>7.1} {:>7.2} {:>6}",
            r.scenario,
            r.sim_s,
            r.wall_s,
            r.factor,
            r.plant_build_s,
            r.plant_step_s,
            r.plant_factor,
            r.plant_us_per_step,
            r.fast_us_per_step,
            r.fast_speedup,
            if r.passed { "yes" } else { "no" }
        );
    }
    s.push_str(
        "(factor = sim_s / wall_s of the whole loop, plant build included; build_s: the plant's\n \
         build; plant_s, plant_x: the plant alone stepped for sim_s on constant pulses;\n \
         us_step, fast_us: one step of it at the reference (default) and the fast speed,\n \
         speedup their ratio)\n",
    );
    let _ = writeln!(
        s,
        "\ntotal: {} scenarios, sim {:.2} s, wall {:.3} s (best of {repeat}), whole-suite factor {:.1}x",
        t.scenarios, t.sim_s, t.wall_s, t.factor
    );
    let _ = writeln!(
        s,
        "slowest: {} at {:.1}x; target {:.0}x real time: {}",
        t.slowest,
        t.slowest_factor,
        t.target,
        if t.target_met { "met" } else { "NOT met" }
    );
    s
}

/// Runs `lynx-hil bench`: the text to print and the exit code (non-zero only when a
/// scenario could not run; timing never fails the command, the machine may be busy).
pub fn run(args: &BenchArgs) -> Result<(String, ExitCode)> {
    if args.agreement {
        let files = if args.scenarios.is_empty() {
            crate::tools::plant_speed::physics_scenarios()?
        } else {
            crate::suite::resolve(&args.scenarios)?
        };
        let rows = crate::tools::plant_speed::compare(&files)?;
        return Ok((crate::tools::plant_speed::table(&rows), ExitCode::SUCCESS));
    }
    let files = if args.scenarios.is_empty() {
        default_scenarios()?
    } else {
        crate::suite::resolve(&args.scenarios)?
    };
    let firmware = args.firmware.choice()?;
    let mut rows = Vec::new();
    for f in &files {
        let mut s = Scenario::load(f)?;
        if args.speed.is_some() {
            s.plant.speed = args.speed;
        }
        rows.push(
            bench_scenario(&s, args.repeat, &firmware)
                .with_context(|| format!("timing {} ({})", s.name, firmware.name()))?,
        );
    }
    let t = totals(&rows)?;
    let text = if args.json {
        let mut s = String::new();
        for r in &rows {
            s.push_str(&serde_json::to_string(r)?);
            s.push('\n');
        }
        #[derive(Serialize)]
        struct Footer<'a> {
            total: &'a BenchTotals,
            repeat: u32,
            firmware: &'a str,
        }
        s.push_str(&serde_json::to_string(&Footer {
            total: &t,
            repeat: args.repeat,
            firmware: &firmware.name(),
        })?);
        s.push('\n');
        s
    } else {
        format!(
            "{}firmware: {}; loop's plant speed: {}\n",
            table(&rows, &t, args.repeat),
            firmware.name(),
            match args.speed.unwrap_or_default() {
                PlantSpeed::Fast => "fast",
                PlantSpeed::Reference => "reference",
            }
        )
    };
    Ok((text, ExitCode::SUCCESS))
}
