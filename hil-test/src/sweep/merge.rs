//! `lynx-hil sweep merge OUT DIR...`: the shards of one study joined into the results an
//! unsharded run writes (the same rows in the same order, the same page), after checking
//! that they are shards of the same study and that together they hold every sample once.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::manifest::Manifest;
use super::outputs::Outputs;
use super::results::{self, Row};

/// Joins the results folders `dirs` into `out`; the merged manifest says `shard = "0/1"`.
pub fn merge(out: &Path, dirs: &[PathBuf]) -> Result<Outputs> {
    let Some(first) = dirs.first() else {
        bail!("nothing to merge: name the shards' results folders");
    };
    if dirs.iter().any(|d| d == out) {
        bail!(
            "OUT {} is also a shard's folder: merge into a new folder",
            out.display()
        );
    }
    super::run::clear_previous(out)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut manifest = Manifest::read(first)?;
    let mut rows = Vec::new();
    for dir in dirs {
        let m = Manifest::read(dir)?;
        let same = |a: &Manifest| {
            (&a.name, &a.scenario, a.seed, a.total, &a.keys)
                == (&m.name, &m.scenario, m.seed, m.total, &m.keys)
        };
        if !same(&manifest) {
            bail!(
                "{} holds shard {} of sweep {:?} over {} (seed {}, {} samples, keys {:?}), but {} \
                 holds sweep {:?} over {} (seed {}, {} samples, keys {:?}): not the same study",
                dir.display(),
                m.shard,
                m.name,
                m.scenario,
                m.seed,
                m.total,
                m.keys,
                first.display(),
                manifest.name,
                manifest.scenario,
                manifest.seed,
                manifest.total,
                manifest.keys
            );
        }
        let (_, part) = results::read_csv(&dir.join("results.csv"))?;
        for r in part {
            let from = dir.join(&r.scenario_file);
            let to = out.join(&r.scenario_file);
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("creating {}", parent.display()))?;
            }
            std::fs::copy(&from, &to)
                .with_context(|| format!("copying {} to {}", from.display(), to.display()))?;
            rows.push((r, dir.clone()));
        }
    }
    rows.sort_by_key(|(r, _)| r.index);
    for pair in rows.windows(2) {
        if pair[0].0.index == pair[1].0.index {
            bail!(
                "sample {} is in both {} and {}: each shard once",
                pair[0].0.index,
                pair[0].1.display(),
                pair[1].1.display()
            );
        }
    }
    let rows: Vec<Row> = rows.into_iter().map(|(r, _)| r).collect();
    if let Some(missing) = (0..manifest.total).find(|&k| rows.get(k).is_none_or(|r| r.index != k)) {
        bail!(
            "sample {missing} of {} is in none of the folders: {} of {} samples merged (missing \
             a shard?)",
            manifest.total,
            rows.len(),
            manifest.total
        );
    }
    manifest.shard = "0/1".to_string();
    Outputs::write(out, manifest, rows)
}
