//! Studies' figures as one Markdown table (`lynx-hil sweep table`): one parameter's values
//! down, another's across, each results folder's columns side by side; a cell is the run's
//! position RMS / max in mm, bold where it passed. The README's tables of the shipped
//! studies are this output, so CI can check them against a fresh run.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::results::{Row, read_csv};

/// One results folder's rows and the positions of the two parameters in them.
struct Study {
    name: String,
    rows: Vec<Row>,
    down: usize,
    across: usize,
}

fn study(dir: &Path, down: &str, across: &str) -> Result<Study> {
    let (keys, rows) = read_csv(&dir.join("results.csv"))?;
    let find = |key: &str| {
        keys.iter().position(|k| k == key).with_context(|| {
            format!(
                "{}: no parameter `{key}` (its parameters: {})",
                dir.display(),
                keys.join(", ")
            )
        })
    };
    let name = dir
        .file_name()
        .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into());
    Ok(Study {
        name,
        down: find(down)?,
        across: find(across)?,
        rows,
    })
}

/// A parameter value as a reader wants it: numbers rounded to 9 significant digits (a grid's
/// `0.011999999999999999` is `0.012`), anything else as written.
fn shown(value: &str) -> String {
    match value.parse::<f64>() {
        Ok(v) if v.is_finite() && value.parse::<i64>().is_err() => {
            let s = format!("{:.*e}", 8, v);
            let rounded: f64 = s.parse().unwrap_or(v);
            format!("{rounded}")
        }
        _ => value.trim_matches('"').to_string(),
    }
}

fn mm(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{:.2}", v * 1e3))
}

/// Values in order of first appearance.
fn distinct<'a>(values: impl Iterator<Item = &'a str>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for v in values {
        if !out.iter().any(|o| o == v) {
            out.push(v.to_string());
        }
    }
    out
}

fn cell(s: &Study, down: &str, across: &str, keys: [&str; 2]) -> Result<String> {
    let mut hits = s
        .rows
        .iter()
        .filter(|r| r.values[s.down] == down && r.values[s.across] == across);
    let Some(r) = hits.next() else {
        return Ok("-".to_string());
    };
    if let Some(other) = hits.next() {
        bail!(
            "{}: samples {} and {} both have {} = {down} and {} = {across}: a table takes \
             one sample a cell",
            s.name,
            r.index,
            other.index,
            keys[0],
            keys[1]
        );
    }
    let figures = format!("{} / {}", mm(r.position_rms), mm(r.position_max));
    Ok(if r.passed {
        format!("**{figures}**")
    } else {
        figures
    })
}

/// The table of `dirs` (results folders), `down` giving the rows and `across` the columns.
pub fn table(dirs: &[PathBuf], down: &str, across: &str) -> Result<String> {
    let studies = dirs
        .iter()
        .map(|d| study(d, down, across))
        .collect::<Result<Vec<_>>>()?;
    let rows = distinct(
        studies
            .iter()
            .flat_map(|s| s.rows.iter().map(|r| r.values[s.down].as_str())),
    );
    let mut head = format!("| {down} |");
    let mut rule = "|---|".to_string();
    let mut columns = Vec::new();
    for s in &studies {
        for v in distinct(s.rows.iter().map(|r| r.values[s.across].as_str())) {
            head += &format!(" {}, {across} = {} |", s.name, shown(&v));
            rule += "---|";
            columns.push((s, v));
        }
    }
    let mut out = format!("{head}\n{rule}\n");
    for d in &rows {
        out += &format!("| {} |", shown(d));
        for (s, a) in &columns {
            out += &format!(" {} |", cell(s, d, a, [down, across])?);
        }
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::results::write_csv;

    fn row(index: usize, lead: &str, on: &str, rms: f64, passed: bool) -> Row {
        Row {
            index,
            seed: 1,
            values: vec![lead.into(), on.into()],
            expected: "pass".into(),
            actual: if passed { "pass" } else { "fail" }.into(),
            passed,
            position_rms: Some(rms),
            position_max: Some(2.0 * rms),
            orientation_max: None,
            contact_periods: 0,
            limit_excursion: 0.0,
            fault: String::new(),
            fault_detected_after_ticks: None,
            link_frames_dropped: None,
            ticks_sent: 1,
            ticks_answered: 1,
            sim_time: 1.0,
            notes: String::new(),
            scenario_file: String::new(),
            wall_time: 0.1,
        }
    }

    fn folder(name: &str, rows: &[Row]) -> PathBuf {
        let dir = std::env::temp_dir()
            .join(format!("lynx-sweep-table-{}", std::process::id()))
            .join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let keys = ["firmware.lead".to_string(), "firmware.on".to_string()];
        write_csv(&dir.join("results.csv"), &keys, rows).unwrap();
        dir
    }

    #[test]
    fn rows_are_one_parameter_columns_the_other_and_passing_cells_bold() {
        let line = folder(
            "line",
            &[
                row(0, "0.011999999999999999", "true", 0.9e-3, true),
                row(1, "0.011999999999999999", "false", 1.2e-3, false),
                row(2, "0.013", "true", 1.1e-3, false),
            ],
        );
        let circle = folder("circle", &[row(0, "0.013", "true", 0.5e-3, true)]);
        let t = table(&[line, circle], "firmware.lead", "firmware.on").unwrap();
        assert_eq!(
            t,
            "| firmware.lead | line, firmware.on = true | line, firmware.on = false | \
             circle, firmware.on = true |\n\
             |---|---|---|---|\n\
             | 0.012 | **0.90 / 1.80** | 1.20 / 2.40 | - |\n\
             | 0.013 | 1.10 / 2.20 | - | **0.50 / 1.00** |\n"
        );
    }

    #[test]
    fn two_samples_in_one_cell_or_an_unknown_key_are_refused_by_name() {
        let twice = folder(
            "twice",
            &[
                row(0, "0.01", "true", 1e-3, true),
                row(1, "0.01", "true", 1e-3, true),
            ],
        );
        let e = table(std::slice::from_ref(&twice), "firmware.lead", "firmware.on").unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("samples 0 and 1") && msg.contains("0.01"),
            "{msg}"
        );
        let e = table(&[twice], "firmware.gain", "firmware.on").unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("`firmware.gain`") && msg.contains("firmware.lead, firmware.on"),
            "{msg}"
        );
    }
}
