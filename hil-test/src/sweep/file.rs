//! The sweep file (TOML): a base scenario, a sample count, a master seed and the parameters
//! to vary, checked into a [`Study`] whose errors name the key, the value and the limit.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Deserialize;

use crate::scenario::shipped_dir;

/// A sweep file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    /// A shipped scenario's name, or a path relative to the sweep file.
    scenario: String,
    /// Random draws per grid point (1 when every parameter is a grid).
    #[serde(default)]
    samples: Option<usize>,
    /// Master seed of every draw.
    #[serde(default)]
    seed: u64,
    /// The parameters varied.
    parameters: Vec<ParameterFile>,
}

/// One `[[parameters]]` entry as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParameterFile {
    key: String,
    grid: Option<GridFile>,
    distribution: Option<String>,
    low: Option<toml::Value>,
    high: Option<toml::Value>,
    mean: Option<f64>,
    sd: Option<f64>,
}

/// `grid = [..]` or `grid = { from, to, steps }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum GridFile {
    Values(Vec<toml::Value>),
    Range { from: f64, to: f64, steps: usize },
}

/// Where a parameter's values come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// Every value in turn (a grid axis of the Cartesian product).
    Grid(Vec<toml::Value>),
    /// Uniform on `[low, high)`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound (excluded).
        high: f64,
    },
    /// Normal, truncated to `[low, high]` by drawing again (see [`super::sample`]).
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation, > 0.
        sd: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Uniform integers on `[low, high]` (both included), e.g. for seeds.
    Integers {
        /// Smallest.
        low: i64,
        /// Largest.
        high: i64,
    },
}

impl Source {
    /// True for a random source (not a grid).
    pub fn is_random(&self) -> bool {
        !matches!(self, Source::Grid(_))
    }
}

/// A checked parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// Dotted key path into the scenario (`plant.calibration_error_deg[1]`).
    pub key: String,
    /// Its values.
    pub source: Source,
}

/// A checked sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// The sweep's name (its file stem).
    pub name: String,
    /// The base scenario file.
    pub scenario: PathBuf,
    /// Draws per grid point.
    pub draws: usize,
    /// Master seed.
    pub seed: u64,
    /// Parameters, in file order.
    pub parameters: Vec<Parameter>,
}

impl Study {
    /// Reads and checks a sweep file; the base scenario is resolved relative to it.
    pub fn load(path: &Path) -> Result<Study> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("sweep")
            .to_string();
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::parse(&name, &text, dir).with_context(|| format!("sweep file {}", path.display()))
    }

    /// Parses and checks sweep text; `dir` is where relative scenario paths start.
    pub fn parse(name: &str, text: &str, dir: &Path) -> Result<Study> {
        let file: SweepFile = toml::from_str(text)?;
        if file.parameters.is_empty() {
            bail!("`parameters` is empty: a sweep needs at least one [[parameters]] entry");
        }
        let parameters = file
            .parameters
            .iter()
            .enumerate()
            .map(|(i, p)| {
                check_parameter(p).with_context(|| format!("parameters[{i}] (`{}`)", p.key))
            })
            .collect::<Result<Vec<_>>>()?;
        for (i, p) in parameters.iter().enumerate() {
            if parameters[..i].iter().any(|q| q.key == p.key) {
                bail!("parameters[{i}]: key `{}` is varied twice", p.key);
            }
        }
        let random = parameters.iter().any(|p| p.source.is_random());
        let draws = match (file.samples, random) {
            (Some(0), _) => bail!("`samples` = 0 is out of range: allowed 1 or more"),
            (Some(n), true) => n,
            (None, true) => bail!("`samples` is missing: a random parameter needs a draw count"),
            (Some(1) | None, false) => 1,
            (Some(n), false) => bail!(
                "`samples` = {n} would repeat identical runs: every parameter is a grid, so \
                 `samples` must be 1 or left out"
            ),
        };
        Ok(Study {
            name: name.to_string(),
            scenario: resolve_scenario(&file.scenario, dir)?,
            draws,
            seed: file.seed,
            parameters,
        })
    }
}

/// The folder of the shipped sweeps.
pub fn shipped_sweeps() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sweeps")
}

/// A shipped name, else a path relative to the sweep file.
fn resolve_scenario(scenario: &str, dir: &Path) -> Result<PathBuf> {
    let relative = dir.join(scenario);
    if relative.is_file() {
        return Ok(relative);
    }
    let shipped = shipped_dir().join(scenario).with_extension("toml");
    if shipped.is_file() {
        return Ok(shipped);
    }
    bail!(
        "`scenario` = {scenario:?} is neither a file beside the sweep ({}) nor a shipped \
         scenario (see `lynx-hil list`)",
        relative.display()
    )
}

fn check_parameter(p: &ParameterFile) -> Result<Parameter> {
    let source = match (&p.grid, p.distribution.as_deref()) {
        (Some(_), Some(_)) => bail!("has both `grid` and `distribution`: give one"),
        (None, None) => bail!("needs `grid` or `distribution`"),
        (Some(g), None) => {
            for k in ["low", "high", "mean", "sd"] {
                let given = match k {
                    "low" => p.low.is_some(),
                    "high" => p.high.is_some(),
                    "mean" => p.mean.is_some(),
                    _ => p.sd.is_some(),
                };
                if given {
                    bail!("`{k}` does not apply to a grid");
                }
            }
            Source::Grid(grid_values(g)?)
        }
        (None, Some(d)) => distribution(p, d)?,
    };
    Ok(Parameter {
        key: p.key.clone(),
        source,
    })
}

fn grid_values(g: &GridFile) -> Result<Vec<toml::Value>> {
    match g {
        GridFile::Values(v) if v.is_empty() => bail!("`grid` is empty: give at least one value"),
        GridFile::Values(v) => Ok(v.clone()),
        GridFile::Range { steps: 0, .. } => {
            bail!("`grid.steps` = 0 is out of range: allowed 1 or more")
        }
        GridFile::Range { from, steps: 1, .. } => Ok(vec![toml::Value::Float(*from)]),
        // Weighted ends over one division: -2 ..= 2 in 41 steps gives -0.9, not
        // -0.8999999999999999 as from + i * step would.
        GridFile::Range { from, to, steps } => Ok((0..*steps)
            .map(|i| {
                let (i, n) = (i as f64, (*steps - 1) as f64);
                toml::Value::Float((from * (n - i) + to * i) / n)
            })
            .collect()),
    }
}

fn distribution(p: &ParameterFile, d: &str) -> Result<Source> {
    let allowed: &[&str] = match d {
        "uniform" | "integers" => &["low", "high"],
        "normal" => &["mean", "sd", "low", "high"],
        other => bail!(
            "`distribution` = {other:?} is unknown: allowed \"uniform\", \"normal\", \"integers\""
        ),
    };
    for (k, given) in [("mean", p.mean.is_some()), ("sd", p.sd.is_some())] {
        if given && !allowed.contains(&k) {
            bail!("`{k}` does not apply to distribution {d:?}");
        }
    }
    let number = |k: &str, v: &Option<toml::Value>| -> Result<f64> {
        match v {
            None => bail!("distribution {d:?} needs `{k}`"),
            Some(toml::Value::Float(x)) if x.is_finite() => Ok(*x),
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            Some(other) => bail!("`{k}` = {other} is not a finite number"),
        }
    };
    if d == "integers" {
        let int = |k: &str, v: &Option<toml::Value>| -> Result<i64> {
            match v {
                Some(toml::Value::Integer(i)) => Ok(*i),
                None => bail!("distribution \"integers\" needs `{k}`"),
                Some(other) => bail!("`{k}` = {other} is not an integer"),
            }
        };
        let (low, high) = (int("low", &p.low)?, int("high", &p.high)?);
        if low > high {
            bail!("`low` = {low} is above `high` = {high}: allowed low <= high");
        }
        return Ok(Source::Integers { low, high });
    }
    let (low, high) = (number("low", &p.low)?, number("high", &p.high)?);
    if low >= high {
        bail!("`low` = {low} is not below `high` = {high}: allowed low < high");
    }
    if d == "uniform" {
        return Ok(Source::Uniform { low, high });
    }
    let mean = p.mean.context("distribution \"normal\" needs `mean`")?;
    let sd = p.sd.context("distribution \"normal\" needs `sd`")?;
    if !(sd > 0.0 && sd.is_finite()) {
        bail!("`sd` = {sd} is out of range: allowed > 0");
    }
    if !(low..=high).contains(&mean) {
        bail!("`mean` = {mean} is out of range: allowed `low` ..= `high` ({low} ..= {high})");
    }
    Ok(Source::Normal {
        mean,
        sd,
        low,
        high,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(params: &str, samples: &str) -> Result<Study> {
        let text =
            format!("scenario = \"seed_4_5_1_line_feed_forward\"\nseed = 1\n{samples}\n{params}");
        Study::parse("t", &text, Path::new("."))
    }

    fn error(params: &str, samples: &str) -> String {
        format!("{:#}", parse(params, samples).unwrap_err())
    }

    #[test]
    fn grids_ranges_and_distributions_parse() {
        let s = parse(
            "[[parameters]]\nkey = \"a\"\ngrid = { from = 0.0, to = 1.0, steps = 3 }\n\
             [[parameters]]\nkey = \"b\"\ndistribution = \"normal\"\nmean = 0.0\nsd = 1.0\nlow = -2\nhigh = 2",
            "samples = 4",
        )
        .unwrap();
        assert_eq!(s.draws, 4);
        assert_eq!(
            s.parameters[0].source,
            Source::Grid(vec![0.0.into(), 0.5.into(), 1.0.into()])
        );
        assert!(s.parameters[1].source.is_random());
    }

    #[test]
    fn every_shipped_sweep_loads_and_every_sample_is_a_valid_scenario() {
        use crate::scenario::{Scenario, list};
        use crate::sweep::{apply, sample};
        let files = list(&shipped_sweeps()).unwrap();
        assert!(files.len() >= 6, "{files:?}");
        for f in files {
            let study = Study::load(&f).unwrap();
            let base = apply::base_value(&Scenario::load(&study.scenario).unwrap()).unwrap();
            for s in sample::samples(&study, sample::Shard::ALL).unwrap() {
                let pairs: Vec<(&str, &toml::Value)> = study
                    .parameters
                    .iter()
                    .map(|p| p.key.as_str())
                    .zip(&s.values)
                    .collect();
                apply::sample_text(&base, "s", &pairs)
                    .unwrap_or_else(|e| panic!("{}: {e:#}", f.display()));
            }
        }
    }

    #[test]
    fn bad_sweeps_name_the_key_the_value_and_the_limit() {
        let cases = [
            (
                "[[parameters]]\nkey = \"a\"\ndistribution = \"uniform\"\nlow = 2.0\nhigh = 1.0",
                "samples = 2",
                "parameters[0] (`a`): `low` = 2 is not below `high` = 1",
            ),
            (
                "[[parameters]]\nkey = \"a\"\ndistribution = \"normal\"\nmean = 0.0\nsd = 0.0\nlow = -1\nhigh = 1",
                "samples = 2",
                "`sd` = 0 is out of range: allowed > 0",
            ),
            (
                "[[parameters]]\nkey = \"a\"\ngrid = []",
                "",
                "parameters[0] (`a`): `grid` is empty",
            ),
            (
                "[[parameters]]\nkey = \"a\"\ndistribution = \"integers\"\nlow = 0\nhigh = 9",
                "samples = 0",
                "`samples` = 0 is out of range",
            ),
            (
                "[[parameters]]\nkey = \"a\"\ngrid = [1, 2]",
                "samples = 3",
                "`samples` = 3 would repeat identical runs",
            ),
            (
                "[[parameters]]\nkey = \"a\"\ndistribution = \"gamma\"\nlow = 0\nhigh = 1",
                "samples = 3",
                "`distribution` = \"gamma\" is unknown",
            ),
        ];
        for (params, samples, want) in cases {
            let msg = error(params, samples);
            assert!(msg.contains(want), "{msg}\nwanted: {want}");
        }
    }
}
