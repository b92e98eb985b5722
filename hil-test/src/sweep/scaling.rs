//! Throughput of a sweep against its worker count: the same study run with one worker and
//! then with more, samples per second side by side, and a check that every run gave the
//! same rows (only the wall time may differ).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Result, bail};

use super::outputs::Outputs;
use super::results::Row;
use super::run::{self, Options};
use super::sample::Shard;

/// One run of the study at a worker count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Throughput {
    /// Worker threads.
    pub jobs: usize,
    /// Samples run.
    pub samples: usize,
    /// Wall time of running them (s).
    pub seconds: f64,
}

impl Throughput {
    /// Samples per second.
    pub fn rate(&self) -> f64 {
        self.samples as f64 / self.seconds.max(1e-9)
    }
}

/// Runs the study in `sweep_file` once per entry of `jobs` and returns the throughputs;
/// fails if two runs disagree on any row. The results folder `out` is written once, from
/// the last run, so the worst samples' pages are not rerun per worker count.
pub fn measure(sweep_file: &Path, out: &Path, jobs: &[usize]) -> Result<Vec<Throughput>> {
    let mut first: Option<(usize, Vec<Row>)> = None;
    let mut figures = Vec::new();
    let mut last = None;
    for &n in jobs {
        let options = Options {
            out: out.to_path_buf(),
            jobs: Some(n),
            shard: Shard::ALL,
            progress: false,
        };
        let swept = run::run_samples(sweep_file, &options)?;
        let rows: Vec<Row> = swept.rows.iter().map(without_wall_time).collect();
        match &first {
            None => first = Some((n, rows)),
            Some((m, reference)) if *reference != rows => {
                bail!("the study's rows with {n} workers differ from those with {m}")
            }
            Some(_) => {}
        }
        figures.push(Throughput {
            jobs: swept.jobs,
            samples: swept.rows.len(),
            seconds: swept.run_time,
        });
        last = Some(swept);
    }
    if let Some(ran) = last {
        Outputs::write(out, ran.manifest, ran.rows)?;
    }
    Ok(figures)
}

fn without_wall_time(row: &Row) -> Row {
    Row {
        wall_time: 0.0,
        ..row.clone()
    }
}

/// The figures as a markdown table, each rate against the first run's.
pub fn table(figures: &[Throughput]) -> String {
    let base = figures.first().map_or(1.0, Throughput::rate);
    let mut out = String::from(
        "| workers | samples | wall (s) | samples/s | vs first |\n|---|---|---|---|---|\n",
    );
    for f in figures {
        let _ = writeln!(
            out,
            "| {} | {} | {:.2} | {:.2} | {:.2}x |",
            f.jobs,
            f.samples,
            f.seconds,
            f.rate(),
            f.rate() / base
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_gives_each_rate_against_the_first_run() {
        let figures = [
            Throughput {
                jobs: 1,
                samples: 10,
                seconds: 4.0,
            },
            Throughput {
                jobs: 2,
                samples: 10,
                seconds: 2.5,
            },
        ];
        let t = table(&figures);
        assert!(t.contains("| 1 | 10 | 4.00 | 2.50 | 1.00x |"), "{t}");
        assert!(t.contains("| 2 | 10 | 2.50 | 4.00 | 1.60x |"), "{t}");
    }
}
