//! What a study's results folder holds once written, the same for a run and for a merge:
//! the manifest, the results files (`results.csv`, and `results.arrow` with the feature) and
//! the study's page.

use std::path::{Path, PathBuf};

use anyhow::Result;

use super::manifest::Manifest;
use super::page;
use super::results::{self, Row};

/// A written results folder.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// The folder's manifest.
    pub manifest: Manifest,
    /// One row per sample, by index.
    pub rows: Vec<Row>,
    /// The study's page.
    pub page: PathBuf,
}

impl Outputs {
    /// Writes the manifest, the results files and the page (rerunning the worst samples)
    /// into `out`.
    pub fn write(out: &Path, manifest: Manifest, rows: Vec<Row>) -> Result<Self> {
        manifest.write(out)?;
        results::write_all(out, &manifest.keys, &rows)?;
        let page = page::write(out, &manifest, &rows)?;
        Ok(Self {
            manifest,
            rows,
            page,
        })
    }
}
