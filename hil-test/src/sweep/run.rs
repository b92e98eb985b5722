//! Running a study (or one shard of it): every sample's scenario written to
//! `<out>/samples/`, run on a local rayon pool through the library path (no per-sample
//! report pages), then the results folder's files ([`Outputs`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use super::apply;
use super::file::Study;
use super::manifest::Manifest;
use super::outputs::Outputs;
use super::page;
use super::results::Row;
use super::sample::{self, Shard};
use crate::scenario::Scenario;
use crate::suite;

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct Options {
    /// The results folder.
    pub out: PathBuf,
    /// Worker threads; `None` for every available core.
    pub jobs: Option<usize>,
    /// The slice of the study to run.
    pub shard: Shard,
    /// Whether to show a progress bar.
    pub progress: bool,
}

/// The samples of a study (or shard) run, before the results folder is written.
#[derive(Debug, Clone)]
pub struct Ran {
    /// The folder's manifest.
    pub manifest: Manifest,
    /// One row per sample run, by index.
    pub rows: Vec<Row>,
    /// Threads used.
    pub jobs: usize,
    /// Wall time of running the samples (s), without writing the page.
    pub run_time: f64,
}

/// What a sweep run produced: its written folder and how long the samples took.
#[derive(Debug, Clone)]
pub struct Swept {
    /// The written results folder.
    pub outputs: Outputs,
    /// Threads used.
    pub jobs: usize,
    /// Wall time of running the samples (s), without writing the page.
    pub run_time: f64,
}

impl Swept {
    /// The lines printed at the end of a sweep.
    pub fn describe(&self) -> String {
        let Outputs {
            manifest,
            rows,
            page,
        } = &self.outputs;
        let passed = rows.iter().filter(|r| r.passed).count();
        let dir = page.parent().unwrap_or(Path::new("."));
        let worst: String = page::worst(rows)
            .iter()
            .map(|r| {
                format!(
                    "  sample {}: cargo run --release -- run {}\n",
                    r.index,
                    dir.join(&r.scenario_file).display()
                )
            })
            .collect();
        format!(
            "{} samples of {} (shard {}) in {:.1} s on {} threads ({:.2} samples/s); {passed} \
             met their expected outcome\npage: {}\nthe worst samples, each run again alone:\n{worst}",
            rows.len(),
            manifest.total,
            manifest.shard,
            self.run_time,
            self.jobs,
            rows.len() as f64 / self.run_time.max(1e-9),
            page.display()
        )
    }
}

/// A sample ready to run: its scenario text, already checked.
struct Job {
    sample: sample::Sample,
    file: String,
    text: String,
}

/// Runs the sweep in `sweep_file` as `options` say and writes its results folder.
pub fn run(sweep_file: &Path, options: &Options) -> Result<Swept> {
    let ran = run_samples(sweep_file, options)?;
    Ok(Swept {
        outputs: Outputs::write(&options.out, ran.manifest, ran.rows)?,
        jobs: ran.jobs,
        run_time: ran.run_time,
    })
}

/// Worker threads for `jobs`: as asked, or one per available core.
pub fn threads(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Writes every sample's scenario into `<out>/samples/` and runs them, without writing the
/// results files or the page.
pub fn run_samples(sweep_file: &Path, options: &Options) -> Result<Ran> {
    let study = Study::load(sweep_file)?;
    let base = Scenario::load(&study.scenario)?;
    let base_value = apply::base_value(&base)?;
    let manifest = Manifest {
        name: study.name.clone(),
        scenario: base.name.clone(),
        seed: study.seed,
        total: sample::total(&study),
        keys: study.parameters.iter().map(|p| p.key.clone()).collect(),
        shard: options.shard.to_string(),
    };
    let out = &options.out;
    clear_previous(out)?;
    std::fs::create_dir_all(out.join("samples"))
        .with_context(|| format!("creating {}", out.join("samples").display()))?;
    let jobs = sample::samples(&study, options.shard)?
        .into_iter()
        .map(|s| prepare(&manifest, &base_value, s, out))
        .collect::<Result<Vec<Job>>>()?;
    let threads = threads(options.jobs);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("starting the sweep's worker threads")?;
    let bar = progress_bar(jobs.len(), options.progress);
    let started = Instant::now();
    let rows: Vec<Row> = pool.install(|| {
        jobs.par_iter()
            .map(|j| {
                let row = run_job(j);
                bar.inc(1);
                row
            })
            .collect::<Result<_>>()
    })?;
    let run_time = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    Ok(Ran {
        manifest,
        rows,
        jobs: threads,
        run_time,
    })
}

/// Removes what an earlier sweep left in `out` (its samples and worst runs), so that the
/// folder holds this run's files only; a folder without a sweep's manifest is left alone.
pub fn clear_previous(out: &Path) -> Result<()> {
    if !out.join(super::manifest::FILE).is_file() {
        return Ok(());
    }
    for sub in ["samples", "worst"] {
        let d = out.join(sub);
        if d.is_dir() {
            std::fs::remove_dir_all(&d).with_context(|| format!("removing {}", d.display()))?;
        }
    }
    Ok(())
}

fn prepare(
    manifest: &Manifest,
    base: &toml::Value,
    sample: sample::Sample,
    out: &Path,
) -> Result<Job> {
    let file = manifest.sample_file(sample.index);
    let name = Path::new(&file)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("sample")
        .to_string();
    let pairs: Vec<(&str, &toml::Value)> = manifest
        .keys
        .iter()
        .map(String::as_str)
        .zip(&sample.values)
        .collect();
    let text = apply::sample_text(base, &name, &pairs)
        .with_context(|| format!("sample {} (seed {})", sample.index, sample.seed))?;
    let path = out.join(&file);
    std::fs::write(&path, &text).with_context(|| format!("writing {}", path.display()))?;
    Ok(Job { sample, file, text })
}

fn run_job(job: &Job) -> Result<Row> {
    let name = Path::new(&job.file)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("sample");
    // The same loader as `lynx-hil run samples/NNNN.toml`: the rerun is this run.
    let scenario =
        Scenario::parse(name, &job.text).with_context(|| format!("sample {}", job.sample.index))?;
    let summary = match suite::run_scenario(&scenario) {
        Ok(record) => record.summary,
        // A harness error is a failed sample with its reason, not a lost sweep.
        Err(e) => suite::error_summary(&scenario, &format!("{e:#}")),
    };
    let values = job.sample.values.iter().map(|v| v.to_string()).collect();
    Ok(Row::new(
        job.sample.index,
        job.sample.seed,
        values,
        job.file.clone(),
        &summary,
    ))
}

fn progress_bar(len: usize, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len as u64);
    if let Ok(style) =
        ProgressStyle::with_template("{bar:30} {pos}/{len} samples, {elapsed} elapsed, ETA {eta}")
    {
        bar.set_style(style);
    }
    bar
}
