//! Sweeps: Monte Carlo and parameter studies over one scenario (`lynx-hil sweep`).
//!
//! A sweep file ([`mod@file`]) names a base scenario and the keys to vary; [`sample`] turns it
//! into numbered samples with their own seeds, [`apply`] writes each sample's scenario,
//! [`run`] runs them on every core, [`results`] keeps one row per sample, [`merge`] joins
//! the shards of a study split across machines, [`outputs`] writes a results folder,
//! [`page`] draws the study's page, [`scaling`] measures samples per second against the
//! worker count, and [`table`] prints studies' figures as a Markdown table. See `docs/sweeps.md`.

pub mod apply;
pub mod file;
pub mod manifest;
pub mod merge;
pub mod outputs;
pub mod page;
pub mod results;
pub mod run;
pub mod sample;
pub mod scaling;
pub mod table;
