//! `sweep.json`: what a results folder holds (which study, which shard), so that shards
//! of different studies are not merged.

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

/// The file's name in a results folder.
pub const FILE: &str = "sweep.json";

/// A results folder's study and slice.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// The sweep's name (its file stem).
    pub name: String,
    /// The base scenario's name.
    pub scenario: String,
    /// The master seed.
    pub seed: u64,
    /// Samples in the whole study.
    pub total: usize,
    /// The varied keys, in order.
    pub keys: Vec<String>,
    /// The slice this folder holds (`I/N`; `0/1` for the whole study).
    pub shard: String,
}

impl Manifest {
    /// Writes `dir/sweep.json`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(FILE);
        let json = serde_json::to_string_pretty(self).context("serialising the manifest")?;
        std::fs::write(&path, json + "\n").with_context(|| format!("writing {}", path.display()))
    }

    /// Reads `dir/sweep.json`.
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = dir.join(FILE);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {} (is it a sweep's folder?)", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
    }

    /// The file name of sample `index`: zero-padded to the width of the largest index.
    pub fn sample_file(&self, index: usize) -> String {
        let width = self.total.saturating_sub(1).to_string().len().max(4);
        format!("samples/{index:0width$}.toml")
    }
}
