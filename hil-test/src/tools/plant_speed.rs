//! The agreement of the plant's two speeds: every shipped physics scenario run in the loop
//! with [`PlantSpeed::Reference`] and with [`PlantSpeed::Fast`], its judged tool position
//! RMS and max and the pairs that touched, side by side.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use lynx_plant::PlantSpeed;

use crate::bench::choice::FirmwareChoice;
use crate::lockstep::observe;
use crate::scenario::Scenario;

/// The judged figures of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Figures {
    /// Tool position error RMS over the motion (m), if the run had a motion.
    pub rms: Option<f64>,
    /// Tool position error max (m).
    pub max: Option<f64>,
    /// The pairs that touched ("a / b"), sorted.
    pub contacts: Vec<String>,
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
    let contacts = log.contacts.keys().cloned().collect();
    let record = crate::judge::evaluate(&s, log)?;
    Ok(Figures {
        rms: record.summary.position_rms,
        max: record.summary.position_max,
        contacts,
    })
}

/// Each of `files` under both speeds.
pub fn compare(files: &[PathBuf]) -> Result<Vec<Agreement>> {
    let mut rows = Vec::new();
    for f in files {
        let s = Scenario::load(f)?;
        let run = |speed| figures(&s, speed).with_context(|| format!("running {}", s.name));
        rows.push(Agreement {
            scenario: s.name.clone(),
            reference: run(PlantSpeed::Reference)?,
            fast: run(PlantSpeed::Fast)?,
        });
    }
    Ok(rows)
}

/// The rows as a table (mm), with the largest differences.
pub fn table(rows: &[Agreement]) -> String {
    let width = super::realtime::scenario_width(rows.iter().map(|r| r.scenario.as_str()));
    let mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.4}", v * 1e3));
    let mut s = format!(
        "{:<width$} {:>9} {:>9} {:>8} {:>9} {:>9} {:>8}  contacts\n",
        "scenario", "rms_ref", "rms_fast", "d_rms", "max_ref", "max_fast", "d_max"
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
        let _ = writeln!(
            s,
            "{:<width$} {:>9} {:>9} {:>8.4} {:>9} {:>9} {:>8.4}  {}",
            r.scenario,
            mm(r.reference.rms),
            mm(r.fast.rms),
            r.rms_delta() * 1e3,
            mm(r.reference.max),
            mm(r.fast.max),
            r.max_delta() * 1e3,
            contacts
        );
    }
    let worst = |f: fn(&Agreement) -> f64| rows.iter().map(f).fold(0.0, f64::max) * 1e3;
    let _ = writeln!(
        s,
        "(mm; ref: the reference plant speed, the default; fast: the fast one)\n\
         largest |d_rms| {:.4} mm, largest |d_max| {:.4} mm, contacts differ in {} of {} scenarios",
        worst(Agreement::rms_delta),
        worst(Agreement::max_delta),
        rows.iter().filter(|r| !r.same_contacts()).count(),
        rows.len()
    );
    s
}
