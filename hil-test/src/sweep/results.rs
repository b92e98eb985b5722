//! A sweep's results, one row per sample sorted by index: `results.csv` and (with the
//! `arrow` feature) `results.arrow`, an Arrow IPC file with the same columns.
//!
//! Every column but the last is a pure function of the sample (its scenario, run in the
//! deterministic loop); the last, `wall_time_s`, is how long the run took and is the one
//! column that differs between two runs of the same sweep. Comparisons leave it out.

use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::record::Summary;

/// The columns after the parameters, in order; `wall_time_s` is last.
pub const COLUMNS: [&str; 17] = [
    "expected",
    "actual",
    "passed",
    "position_rms_m",
    "position_max_m",
    "orientation_max_rad",
    "contact_periods",
    "limit_excursion_rad",
    "fault",
    "fault_detected_after_ticks",
    "link_frames_dropped",
    "ticks_sent",
    "ticks_answered",
    "sim_time_s",
    "notes",
    "scenario_file",
    "wall_time_s",
];

/// One sample's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Sample index.
    pub index: usize,
    /// Its seed.
    pub seed: u64,
    /// Its parameter values, as TOML (`2.5`, `7`, `"text"`).
    pub values: Vec<String>,
    /// Expected outcome.
    pub expected: String,
    /// Actual outcome.
    pub actual: String,
    /// Whether the expected outcome was met with every check.
    pub passed: bool,
    /// Tool position error RMS (m).
    pub position_rms: Option<f64>,
    /// Tool position error max (m).
    pub position_max: Option<f64>,
    /// Orientation error max (rad).
    pub orientation_max: Option<f64>,
    /// Periods with a contact.
    pub contact_periods: u64,
    /// Largest joint-limit excursion (rad).
    pub limit_excursion: f64,
    /// The firmware's latched fault, or empty.
    pub fault: String,
    /// Ticks until an injected fault was detected.
    pub fault_detected_after_ticks: Option<f64>,
    /// Frames from the firmware the host dropped as damaged (a noisy link's count).
    pub link_frames_dropped: Option<f64>,
    /// Ticks sent.
    pub ticks_sent: u64,
    /// Status replies received.
    pub ticks_answered: u64,
    /// Simulated time (s).
    pub sim_time: f64,
    /// Why it did not pass, joined with "; ".
    pub notes: String,
    /// The sample's scenario, relative to the results folder (`samples/0007.toml`).
    pub scenario_file: String,
    /// Wall time of the run (s); not compared.
    pub wall_time: f64,
}

impl Row {
    /// The row of a sample's run.
    pub fn new(
        index: usize,
        seed: u64,
        values: Vec<String>,
        scenario_file: String,
        s: &Summary,
    ) -> Row {
        Row {
            index,
            seed,
            values,
            expected: s.expected.name().to_string(),
            actual: s.actual.name().to_string(),
            passed: s.passed,
            position_rms: s.position_rms,
            position_max: s.position_max,
            orientation_max: s.orientation_max,
            contact_periods: s.contact_periods as u64,
            limit_excursion: s.limit_excursion,
            fault: s.fault.clone().unwrap_or_default(),
            fault_detected_after_ticks: s.metrics.get("fault_detected_after_ticks").copied(),
            link_frames_dropped: s.metrics.get("link_frames_dropped_at_host").copied(),
            ticks_sent: s.ticks.0,
            ticks_answered: s.ticks.1,
            sim_time: s.sim_time,
            notes: s.notes.join("; "),
            scenario_file,
            wall_time: s.wall_time,
        }
    }

    fn record(&self) -> Vec<String> {
        // `{}` of an f64 is its shortest exact form: a row read back is the same row.
        let opt = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
        let mut r = vec![self.index.to_string(), self.seed.to_string()];
        r.extend(self.values.iter().cloned());
        r.extend([
            self.expected.clone(),
            self.actual.clone(),
            self.passed.to_string(),
            opt(self.position_rms),
            opt(self.position_max),
            opt(self.orientation_max),
            self.contact_periods.to_string(),
            self.limit_excursion.to_string(),
            self.fault.clone(),
            opt(self.fault_detected_after_ticks),
            opt(self.link_frames_dropped),
            self.ticks_sent.to_string(),
            self.ticks_answered.to_string(),
            self.sim_time.to_string(),
            self.notes.clone(),
            self.scenario_file.clone(),
            self.wall_time.to_string(),
        ]);
        r
    }

    fn from_record(r: &csv::StringRecord, parameters: usize) -> Result<Row> {
        let field = |i: usize| r.get(i).context("a short row");
        let num = |i: usize| -> Result<f64> {
            let s = field(i)?;
            s.parse().with_context(|| format!("{s:?} is not a number"))
        };
        let int = |i: usize| -> Result<u64> {
            let s = field(i)?;
            s.parse().with_context(|| format!("{s:?} is not a count"))
        };
        let opt = |i: usize| -> Result<Option<f64>> {
            Ok(if field(i)?.is_empty() {
                None
            } else {
                Some(num(i)?)
            })
        };
        let c = 2 + parameters;
        Ok(Row {
            index: int(0)? as usize,
            seed: int(1)?,
            values: (2..c)
                .map(|i| field(i).map(str::to_string))
                .collect::<Result<_>>()?,
            expected: field(c)?.to_string(),
            actual: field(c + 1)?.to_string(),
            passed: field(c + 2)? == "true",
            position_rms: opt(c + 3)?,
            position_max: opt(c + 4)?,
            orientation_max: opt(c + 5)?,
            contact_periods: int(c + 6)?,
            limit_excursion: num(c + 7)?,
            fault: field(c + 8)?.to_string(),
            fault_detected_after_ticks: opt(c + 9)?,
            link_frames_dropped: opt(c + 10)?,
            ticks_sent: int(c + 11)?,
            ticks_answered: int(c + 12)?,
            sim_time: num(c + 13)?,
            notes: field(c + 14)?.to_string(),
            scenario_file: field(c + 15)?.to_string(),
            wall_time: num(c + 16)?,
        })
    }
}

/// The header: `index`, `seed`, the parameter keys, then [`COLUMNS`].
pub fn header(keys: &[String]) -> Vec<String> {
    let mut h = vec!["index".to_string(), "seed".to_string()];
    h.extend(keys.iter().cloned());
    h.extend(COLUMNS.iter().map(|c| c.to_string()));
    h
}

/// Writes `rows` (sorted by index) to `path` as CSV.
pub fn write_csv(path: &Path, keys: &[String], rows: &[Row]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    w.write_record(header(keys))?;
    for r in rows {
        w.write_record(r.record())?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Reads a `results.csv` back: its parameter keys and rows.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Row>)> {
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("opening {}", path.display()))?;
    let h: Vec<String> = r.headers()?.iter().map(str::to_string).collect();
    let fixed = 2 + COLUMNS.len();
    if h.len() < fixed || h[0] != "index" || h[h.len() - COLUMNS.len()..] != COLUMNS {
        bail!("{}: not a sweep's results (header {h:?})", path.display());
    }
    let keys = h[2..h.len() - COLUMNS.len()].to_vec();
    let rows = r
        .records()
        .enumerate()
        .map(|(i, rec)| {
            Row::from_record(&rec?, keys.len())
                .with_context(|| format!("{} row {}", path.display(), i + 1))
        })
        .collect::<Result<_>>()?;
    Ok((keys, rows))
}

/// A parameter's values as numbers, when every one is a number.
pub fn numeric(rows: &[Row], parameter: usize) -> Option<Vec<f64>> {
    rows.iter()
        .map(|r| r.values[parameter].parse::<f64>().ok())
        .collect()
}

/// Writes `rows` to `path` as an Arrow IPC file: parameters as Float64 when every value is
/// a number, else Utf8; optional figures as nullable Float64.
#[cfg(feature = "arrow")]
pub fn write_arrow(path: &Path, keys: &[String], rows: &[Row]) -> Result<()> {
    use std::sync::Arc;

    use arrow_array::{
        ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array,
    };
    use arrow_schema::{DataType, Field, Schema};

    let mut fields = Vec::new();
    let mut columns: Vec<ArrayRef> = Vec::new();
    let mut push = |name: &str, array: ArrayRef| {
        fields.push(Field::new(
            name,
            array.data_type().clone(),
            array.null_count() > 0 || matches!(array.data_type(), DataType::Float64),
        ));
        columns.push(array);
    };
    let u64s = |f: &dyn Fn(&Row) -> u64| -> ArrayRef {
        Arc::new(UInt64Array::from_iter_values(rows.iter().map(f)))
    };
    let f64s = |f: &dyn Fn(&Row) -> Option<f64>| -> ArrayRef {
        Arc::new(rows.iter().map(f).collect::<Float64Array>())
    };
    let strs = |f: &dyn Fn(&Row) -> String| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(rows.iter().map(f)))
    };
    push("index", u64s(&|r| r.index as u64));
    push("seed", u64s(&|r| r.seed));
    for (i, k) in keys.iter().enumerate() {
        let array = match numeric(rows, i) {
            Some(v) => Arc::new(Float64Array::from(v)) as ArrayRef,
            None => strs(&|r| r.values[i].clone()),
        };
        push(k, array);
    }
    push("expected", strs(&|r| r.expected.clone()));
    push("actual", strs(&|r| r.actual.clone()));
    push(
        "passed",
        Arc::new(
            rows.iter()
                .map(|r| Some(r.passed))
                .collect::<BooleanArray>(),
        ),
    );
    push("position_rms_m", f64s(&|r| r.position_rms));
    push("position_max_m", f64s(&|r| r.position_max));
    push("orientation_max_rad", f64s(&|r| r.orientation_max));
    push("contact_periods", u64s(&|r| r.contact_periods));
    push("limit_excursion_rad", f64s(&|r| Some(r.limit_excursion)));
    push("fault", strs(&|r| r.fault.clone()));
    push(
        "fault_detected_after_ticks",
        f64s(&|r| r.fault_detected_after_ticks),
    );
    push("link_frames_dropped", f64s(&|r| r.link_frames_dropped));
    push("ticks_sent", u64s(&|r| r.ticks_sent));
    push("ticks_answered", u64s(&|r| r.ticks_answered));
    push("sim_time_s", f64s(&|r| Some(r.sim_time)));
    push("notes", strs(&|r| r.notes.clone()));
    push("scenario_file", strs(&|r| r.scenario_file.clone()));
    push("wall_time_s", f64s(&|r| Some(r.wall_time)));
    let schema = Arc::new(Schema::new(fields));
    let batch =
        RecordBatch::try_new(schema.clone(), columns).context("building the Arrow batch")?;
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = arrow_ipc::writer::FileWriter::try_new(file, &schema)?;
    w.write(&batch)?;
    w.finish()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Writes `results.csv` and, with the `arrow` feature, `results.arrow` into `dir`.
pub fn write_all(dir: &Path, keys: &[String], rows: &[Row]) -> Result<()> {
    write_csv(&dir.join("results.csv"), keys, rows)?;
    #[cfg(feature = "arrow")]
    write_arrow(&dir.join("results.arrow"), keys, rows)?;
    Ok(())
}
