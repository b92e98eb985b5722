//! Running scenarios as a suite: the shipped ones or those named, with a progress bar,
//! a report per scenario, the index page and the summary table.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};

use crate::bench::choice::FirmwareChoice;

use crate::lockstep::observe;
use crate::record::{Outcome, PhaseStats, RunRecord, Summary};
use crate::report::{summary_table, summary_totals, write_index, write_run};
use crate::scenario::{Scenario, list, shipped_dir};

/// What a suite run produced.
pub struct SuiteResult {
    /// One summary per scenario, in order.
    pub summaries: Vec<Summary>,
    /// The index page.
    pub index: PathBuf,
    /// Wall time of the whole run (s).
    pub wall_time: f64,
}

impl SuiteResult {
    /// True when every scenario met its expected outcome.
    pub fn all_passed(&self) -> bool {
        self.summaries.iter().all(|s| s.passed)
    }
}

/// The scenario files to run: the named ones, or every shipped one.
pub fn resolve(names: &[PathBuf]) -> Result<Vec<PathBuf>> {
    if names.is_empty() {
        return list(&shipped_dir());
    }
    names
        .iter()
        .map(|n| {
            if n.exists() {
                return Ok(n.clone());
            }
            // A bare name refers to a shipped scenario.
            let shipped = shipped_dir().join(n).with_extension("toml");
            if shipped.exists() {
                Ok(shipped)
            } else {
                anyhow::bail!(
                    "no scenario `{}` (neither a file nor one of `lynx-hil list`)",
                    n.display()
                )
            }
        })
        .collect()
}

/// Runs `files` with the in-process firmware, writing reports under `out`; `progress` shows
/// a bar on the terminal.
pub fn run(files: &[PathBuf], out: &Path, progress: bool) -> Result<SuiteResult> {
    run_with(files, out, progress, &FirmwareChoice::InProcess)
}

/// Runs `files` with `firmware`, writing reports under `out`.
pub fn run_with(
    files: &[PathBuf],
    out: &Path,
    progress: bool,
    firmware: &FirmwareChoice,
) -> Result<SuiteResult> {
    run_recorded(files, out, progress, firmware, None)
}

/// [`run_with`], also writing each run as a recording in `record`'s format.
pub fn run_recorded(
    files: &[PathBuf],
    out: &Path,
    progress: bool,
    firmware: &FirmwareChoice,
    record_format: Option<crate::recording::RecordFormat>,
) -> Result<SuiteResult> {
    let started = Instant::now();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let scenarios: Vec<Scenario> = files
        .iter()
        .map(|f| Scenario::load(f))
        .collect::<Result<_>>()?;
    let bar = if progress {
        ProgressBar::new(scenarios.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}") {
        bar.set_style(style);
    }
    let mut summaries = Vec::new();
    for s in &scenarios {
        bar.set_message(s.name.clone());
        let record = match run_scenario_with(s, firmware) {
            Ok(r) => r,
            Err(e) => {
                // A harness error is a failed scenario with its reason, not a lost suite.
                let mut summary = error_summary(s, &format!("{e:#}"));
                summary.wall_time = 0.0;
                crate::record::RunRecord {
                    summary,
                    samples: Vec::new(),
                    paths: Default::default(),
                }
            }
        };
        write_run(out, &record).with_context(|| format!("writing the report of {}", s.name))?;
        crate::report::scenario_page::write(out, s, &record)?;
        if record_format.is_some() {
            crate::recording::write(out, s, &record)?;
        }
        summaries.push(record.summary);
        bar.inc(1);
    }
    bar.finish_and_clear();
    crate::report::scenario_page::write_assets(out)?;
    let index = write_index(out, &summaries)?;
    let result = SuiteResult {
        summaries,
        index,
        wall_time: started.elapsed().as_secs_f64(),
    };
    if let Some(t) = fault_table(&result) {
        let path = out.join("faults.md");
        std::fs::write(&path, &t).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(t) = cost_table(&result) {
        let path = out.join("firmware_cost.md");
        std::fs::write(&path, format!("# Firmware cost on the board\n\n{t}"))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(result)
}

/// One line per scenario whose board used more than `budget` bytes of RAM at its stack's
/// peak (statics + stack), naming both figures. A board without its image (a serial board
/// run without `--elf`) counts its stack alone.
pub fn ram_budget_misses(result: &SuiteResult, budget: u64) -> Vec<String> {
    result
        .summaries
        .iter()
        .filter_map(|s| {
            let r = s.resources?;
            (r.ram_peak() > budget).then(|| {
                format!(
                    "{} on {}: RAM at the stack's peak {} B (statics {} + stack {}) is over the {budget} B budget",
                    s.name,
                    s.firmware,
                    r.ram_peak(),
                    r.static_ram,
                    r.stack_peak
                )
            })
        })
        .collect()
}

/// The board's own figures, one row per scenario run on a board: instructions per control
/// tick while a motion ran (min, median, max), the stack high-water mark, and the agreement
/// with the in-process firmware.
pub fn cost_table(result: &SuiteResult) -> Option<String> {
    let rows: Vec<&Summary> = result
        .summaries
        .iter()
        .filter(|s| s.tick_cost.is_some() || s.resources.is_some() || s.agreement.is_some())
        .collect();
    if rows.is_empty() {
        return None;
    }
    let mut t = String::from(
        "| scenario | firmware | ticks | instructions/tick min | median | max | stack peak / size (bytes) | RAM peak (statics + stack) / flash | agreement with in-process | line: resends / spoilt frames |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in rows {
        let (n, min, med, max) = match &s.tick_cost {
            Some(c) => (
                c.ticks.to_string(),
                c.min.to_string(),
                c.median.to_string(),
                c.max.to_string(),
            ),
            None => ("0".into(), "-".into(), "-".into(), "-".into()),
        };
        let stack = s.resources.map_or("-".to_string(), |r| {
            format!("{} / {}", r.stack_peak, r.stack_size)
        });
        let memory = s.resources.map_or("-".to_string(), |r| {
            format!(
                "{:.1} KiB / {:.1} KiB",
                r.ram_peak() as f64 / 1024.0,
                r.flash as f64 / 1024.0
            )
        });
        let agreement = s.agreement.map_or("-".to_string(), |a| a.describe());
        let line = s.line.map_or("-".to_string(), |l| {
            format!(
                "{} / {} of {} requests",
                l.resends, l.bad_frames, l.requests
            )
        });
        t.push_str(&format!(
            "| {} | {} | {n} | {min} | {med} | {max} | {stack} | {memory} | {agreement} | {line} |\n",
            s.name, s.firmware
        ));
    }
    if let Some(p) = phase_table(result) {
        t.push_str("\nA tick by phase, median (max) instructions, measured on the board by its cycle clock (SysTick, or TIMER0 on the nRF51):\n\n");
        t.push_str(&p);
    }
    Some(t)
}

/// One row per scenario whose board measured its ticks by phase: the median and maximum of
/// each phase over the ticks that ran a motion.
fn phase_table(result: &SuiteResult) -> Option<String> {
    let rows: Vec<(&Summary, PhaseStats)> = result
        .summaries
        .iter()
        .filter_map(|s| Some((s, s.tick_cost?.phases?)))
        .collect();
    if rows.is_empty() {
        return None;
    }
    let mut t = String::from(
        "| scenario | firmware | wire in (decode) | control | wire out (encode, servo) | other | wire in + out |\n|---|---|---|---|---|---|---|\n",
    );
    for (s, p) in rows {
        let cell = |i: usize| format!("{} ({})", p.median[i], p.max[i]);
        t.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} |\n",
            s.name,
            s.firmware,
            cell(0),
            cell(1),
            cell(2),
            cell(3),
            p.median[0] + p.median[2]
        ));
    }
    Some(t)
}

/// The fault table: one row per scenario that injected faults.
pub fn fault_table(result: &SuiteResult) -> Option<String> {
    let rows: Vec<&Summary> = result
        .summaries
        .iter()
        .filter(|s| s.faults_injected.is_some())
        .collect();
    if rows.is_empty() {
        return None;
    }
    let mut t = String::from(
        "| scenario | faults | detected | outcome | worst error (mm) | contact periods | limit excursion (mrad) |\n|---|---|---|---|---|---|---|\n",
    );
    for s in rows {
        let faults = s.faults_injected.as_deref().unwrap_or("");
        let detected = match s.metrics.get("fault_detected_after_ticks") {
            Some(n) => format!("yes, after {n} ticks"),
            None if s.fault.is_some() => "yes".to_string(),
            None => "no".to_string(),
        };
        let outcome = if s.passed {
            format!("{} (as expected)", s.actual.name())
        } else {
            format!("{} (expected {})", s.actual.name(), s.expected.name())
        };
        let worst = s
            .position_max
            .map_or("-".to_string(), |m| format!("{:.1}", m * 1e3));
        t.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} |\n",
            s.name,
            faults,
            detected,
            outcome,
            worst,
            s.contact_periods,
            s.limit_excursion * 1e3
        ));
    }
    Some(t)
}

/// The text printed at the end of a run.
pub fn print_summary(result: &SuiteResult) -> String {
    let mut s = summary_table(&result.summaries);
    if let Some(t) = fault_table(result) {
        s.push_str("\nFaults (also in faults.md):\n");
        s.push_str(&t);
    }
    if let Some(t) = cost_table(result) {
        s.push_str("\nFirmware cost on the board (also in firmware_cost.md):\n");
        s.push_str(&t);
    }
    s.push('\n');
    s.push_str(&summary_totals(&result.summaries));
    s.push_str(&format!(
        "\nwall time {:.1} s; report: {}\n",
        result.wall_time,
        result.index.display()
    ));
    for sum in result.summaries.iter().filter(|s| !s.passed) {
        s.push_str(&format!(
            "\n{}: expected {}, got {}\n",
            sum.name,
            sum.expected.name(),
            if sum.actual == Outcome::Fail {
                "fail"
            } else {
                sum.actual.name()
            }
        ));
        for n in &sum.notes {
            s.push_str(&format!("  - {n}\n"));
        }
    }
    s
}

/// Runs one scenario to its record, with the firmware in this process.
pub fn run_scenario(scenario: &Scenario) -> Result<RunRecord> {
    run_scenario_with(scenario, &FirmwareChoice::InProcess)
}

/// Runs one scenario to its record with the firmware `firmware`.
pub fn run_scenario_with(scenario: &Scenario, firmware: &FirmwareChoice) -> Result<RunRecord> {
    let scalar = firmware.scalar(scenario.firmware.scalar);
    let port = firmware.start(scalar)?;
    let name = format!("{} ({})", firmware.name(), scalar.name());
    crate::judge::evaluate(scenario, observe(scenario, port, name)?)
}

/// The summary of a scenario the harness could not run at all.
pub fn error_summary(s: &Scenario, error: &str) -> Summary {
    Summary {
        name: s.name.clone(),
        title: s.title.clone(),
        seed_section: s.seed_section.clone(),
        expected: s.expected.outcome(),
        actual: Outcome::Fail,
        passed: false,
        notes: vec![format!("harness error: {error}")],
        sim_time: 0.0,
        wall_time: 0.0,
        position_rms: None,
        position_max: None,
        orientation_max: None,
        min_clearance: None,
        contact_periods: 0,
        limit_excursion: 0.0,
        speed_ratio: 0.0,
        ticks: (0, 0),
        fault: None,
        faults_injected: None,
        preflight: None,
        metrics: BTreeMap::new(),
        firmware: String::new(),
        tick_cost: None,
        agreement: None,
        line: None,
        resources: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Resources;

    fn run_with_ram(stack_peak: u32, static_ram: u64) -> SuiteResult {
        let scenario = crate::scenario::Scenario::load(
            &crate::scenario::shipped_dir().join("seed_4_2_joint1_alone.toml"),
        )
        .unwrap();
        let mut summary = error_summary(&scenario, "none");
        summary.firmware = "qemu-m0 (fixed)".into();
        summary.resources = Some(Resources {
            stack_peak,
            stack_size: 16_380,
            static_ram,
            flash: 100_000,
        });
        SuiteResult {
            summaries: vec![summary],
            index: PathBuf::new(),
            wall_time: 0.0,
        }
    }

    #[test]
    fn ram_budget_counts_statics_and_stack_and_allows_the_budget_itself() {
        assert!(ram_budget_misses(&run_with_ram(8_188, 4), 8_192).is_empty());
        let misses = ram_budget_misses(&run_with_ram(8_188, 8), 8_192);
        assert_eq!(
            misses,
            [
                "seed_4_2_joint1_alone on qemu-m0 (fixed): RAM at the stack's peak 8196 B (statics 8 + stack 8188) is over the 8192 B budget"
            ]
        );
    }
}
