//! The agreement of the plant's two speeds: every shipped physics scenario run in the loop
//! with [`PlantSpeed::Reference`] and with [`PlantSpeed::Fast`], its judged tool position
//! RMS and max, the pairs that touched, its outcome and where its parts were placed, side by
//! side; and beside them the reference again with its start nudged by [`NUDGE`], the
//! reference's own sensitivity, the floor under any agreement a changed plant can reach.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use lynx_plant::PlantSpeed;

use crate::bench::choice::FirmwareChoice;
use crate::lockstep::observe;
use crate::record::Outcome;
use crate::scenario::Scenario;

/// How far the nudged reference run starts the base joint from the scenario's start (rad):
/// a microradian, 0.3 um at the tool, beyond f32's rounding of any joint angle the arm
/// reaches (its ulp at 2 rad is 0.24 urad) and far inside every servo's dead band.
pub const NUDGE: f64 = 1e-6;

/// The judged figures of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Figures {
    /// Tool position error RMS over the motion (m), if the run had a motion.
    pub rms: Option<f64>,
    /// Tool position error max (m).
    pub max: Option<f64>,
    /// The pairs that touched ("a / b"), sorted.
    pub contacts: Vec<String>,
    /// What the run ended in (passed, a part dropped, a collision...).
    pub outcome: Outcome,
    /// Each placed part's distance from its place target at the end (m), by part name.
    pub place_errors: BTreeMap<String, f64>,
}

/// One scenario under both speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Agreement {
    /// Scenario name.
    pub scenario: String,
    /// At [`PlantSpeed::Reference`].
    pub reference: Figures,
    /// At [`PlantSpeed::Fast`].
    pub fast: Figures,
    /// At [`PlantSpeed::Reference`], the base joint starting [`NUDGE`] further.
    pub nudged: Figures,
}

impl Agreement {
    /// |fast - reference| of the RMS (m); 0 when neither has one, infinite when one only does.
    pub fn rms_delta(&self) -> f64 {
        delta(self.reference.rms, self.fast.rms)
    }

    /// |fast - reference| of the max (m), as [`Agreement::rms_delta`].
    pub fn max_delta(&self) -> f64 {
        delta(self.reference.max, self.fast.max)
    }

    /// The largest |fast - reference| of a part's place error (m); infinite when the two
    /// runs judged different parts.
    pub fn place_delta(&self) -> f64 {
        let (r, f) = (&self.reference.place_errors, &self.fast.place_errors);
        if r.keys().ne(f.keys()) {
            return f64::INFINITY;
        }
        r.values()
            .zip(f.values())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    /// |nudged - reference| of the RMS (m): how far the reference moves by itself.
    pub fn nudged_rms_delta(&self) -> f64 {
        delta(self.reference.rms, self.nudged.rms)
    }

    /// |nudged - reference| of the max (m).
    pub fn nudged_max_delta(&self) -> f64 {
        delta(self.reference.max, self.nudged.max)
    }

    /// Whether the same pairs touched under both speeds.
    pub fn same_contacts(&self) -> bool {
        self.reference.contacts == self.fast.contacts
    }
}

fn delta(a: Option<f64>, b: Option<f64>) -> f64 {
    match (a, b) {
        (Some(a), Some(b)) => (a - b).abs(),
        (None, None) => 0.0,
        _ => f64::INFINITY,
    }
}

/// The shipped scenarios that run the physical plant, whatever they expect.
pub fn physics_scenarios() -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for f in crate::suite::resolve(&[])? {
        if Scenario::load(&f)?.plant.physics {
            out.push(f);
        }
    }
    Ok(out)
}

/// Runs `scenario` in the loop (firmware in this process) with the plant at `speed`.
pub fn figures(scenario: &Scenario, speed: PlantSpeed) -> Result<Figures> {
    let mut s = scenario.clone();
    s.plant.speed = Some(speed);
    let firmware = FirmwareChoice::InProcess;
    let scalar = firmware.scalar(s.firmware.scalar);
    let port = firmware.start(scalar)?;
    let log = observe(&s, port, format!("{} ({})", firmware.name(), scalar.name()))?;
    let contacts = log.contacts.keys().map(ToString::to_string).collect();
    let summary = crate::judge::evaluate(&s, log)?.summary;
    let place_errors = summary
        .metrics
        .iter()
        .filter_map(|(k, v)| {
            let part = k.strip_prefix("part_")?.strip_suffix("_place_error_m")?;
            Some((part.to_string(), *v))
        })
        .collect();
    Ok(Figures {
        rms: summary.position_rms,
        max: summary.position_max,
        contacts,
        outcome: summary.actual,
        place_errors,
    })
}

/// Each of `files` under both speeds.
pub fn compare(files: &[PathBuf]) -> Result<Vec<Agreement>> {
    let mut rows = Vec::new();
    for f in files {
        let s = Scenario::load(f)?;
        let run =
            |s: &Scenario, speed| figures(s, speed).with_context(|| format!("running {}", s.name));
        let mut nudged = s.clone();
        nudged.plant.start[0] += NUDGE;
        rows.push(Agreement {
            scenario: s.name.clone(),
            reference: run(&s, PlantSpeed::Reference)?,
            fast: run(&s, PlantSpeed::Fast)?,
            nudged: run(&nudged, PlantSpeed::Reference)?,
        });
    }
    Ok(rows)
}

/// The rows as a table (mm), with the largest differences.
pub fn table(rows: &[Agreement]) -> String {
    let width = super::realtime::scenario_width(rows.iter().map(|r| r.scenario.as_str()));
    let mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.4}", v * 1e3));
    let mut s = format!(
        "{:<width$} {:>9} {:>9} {:>8} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8}  outcome; contacts\n",
        "scenario",
        "rms_ref",
        "rms_fast",
        "d_rms",
        "max_ref",
        "max_fast",
        "d_max",
        "d_place",
        "n_rms",
        "n_max"
    );
    for r in rows {
        let contacts = if r.same_contacts() {
            r.fast.contacts.join(", ")
        } else {
            format!(
                "DIFFER: reference {:?}, fast {:?}",
                r.reference.contacts, r.fast.contacts
            )
        };
        let outcome = if r.reference.outcome == r.fast.outcome {
            r.fast.outcome.name().to_string()
        } else {
            format!(
                "DIFFER: reference {}, fast {}",
                r.reference.outcome.name(),
                r.fast.outcome.name()
            )
        };
        let place = if r.fast.place_errors.is_empty() && r.reference.place_errors.is_empty() {
            "-".to_string()
        } else {
            format!("{:.4}", r.place_delta() * 1e3)
        };
        let _ = writeln!(
            s,
            "{:<width$} {:>9} {:>9} {:>8.4} {:>9} {:>9} {:>8.4} {:>8} {:>8.4} {:>8.4}  {outcome}; {contacts}",
            r.scenario,
            mm(r.reference.rms),
            mm(r.fast.rms),
            r.rms_delta() * 1e3,
            mm(r.reference.max),
            mm(r.fast.max),
            r.max_delta() * 1e3,
            place,
            r.nudged_rms_delta() * 1e3,
            r.nudged_max_delta() * 1e3,
        );
    }
    let worst = |f: fn(&Agreement) -> f64| rows.iter().map(f).fold(0.0, f64::max) * 1e3;
    let _ = writeln!(
        s,
        "(mm; ref: the reference plant speed, the default; fast: the fast one; n_: the reference \
         with the base starting {} rad further, against the reference)\n\
         largest |d_rms| {:.4} mm, largest |d_max| {:.4} mm, contacts differ in {} of {} scenarios\n\
         the reference nudged: largest |n_rms| {:.4} mm, largest |n_max| {:.4} mm",
        NUDGE,
        worst(Agreement::rms_delta),
        worst(Agreement::max_delta),
        rows.iter().filter(|r| !r.same_contacts()).count(),
        rows.len(),
        worst(Agreement::nudged_rms_delta),
        worst(Agreement::nudged_max_delta),
    );
    s
}
