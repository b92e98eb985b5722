//! Judging a run: its samples against a reference the harness samples itself from the
//! scenario ([`mod@reference`]), the tolerances, joint and speed limits from the URDF, the
//! clearance kept, the contacts, the ticks answered, the board's agreement and memory, the
//! seed's analyses ([`analysis`]), and the outcome the scenario expects. Every message
//! states the comparison in the quantity's units.

pub mod analysis;
mod parts;
pub mod reference;
mod tracking;

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use lynx_plant::{ArmModel, PlantConfig};

use crate::lockstep::RunLog;
use crate::record::{CostStats, Outcome, RunRecord, Summary};
use crate::scenario::{Expected, Scenario};

/// Largest difference of commanded joints between a board and the in-process firmware that
/// still counts as agreement (rad).
pub const AGREEMENT_LIMIT: f64 = 1e-6;

/// The checks that failed, each said in its units.
#[derive(Debug, Default)]
pub struct Verdict {
    /// What missed.
    pub misses: Vec<String>,
}

impl Verdict {
    /// Records `what` unless `ok`.
    pub fn check(&mut self, ok: bool, what: impl FnOnce() -> String) {
        if !ok {
            self.misses.push(what());
        }
    }

    /// True when nothing missed.
    pub fn ok(&self) -> bool {
        self.misses.is_empty()
    }
}

fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

fn max_of(v: impl Iterator<Item = f64>) -> Option<f64> {
    v.fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
}

fn min_of(v: impl Iterator<Item = f64>) -> Option<f64> {
    v.fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.min(x))))
}

/// Figures measured over a run.
struct Measures {
    position_rms: Option<f64>,
    position_max: Option<f64>,
    orientation_max: Option<f64>,
    min_clearance: Option<f64>,
    contact_periods: usize,
    limit_excursion: f64,
    speed_ratio: f64,
}

fn measure(log: &RunLog, model: &ArmModel) -> Measures {
    let samples = &log.samples;
    let errors: Vec<f64> = samples.iter().filter_map(|x| x.position_error).collect();
    let limits = model.limits();
    Measures {
        position_rms: rms(&errors),
        position_max: max_of(errors.iter().copied()),
        orientation_max: max_of(samples.iter().filter_map(|x| x.orientation_error)),
        min_clearance: min_of(samples.iter().filter_map(|x| x.clearance)),
        contact_periods: samples.iter().filter(|x| x.contacts > 0).count(),
        limit_excursion: samples
            .iter()
            .flat_map(|x| {
                (0..5).map(move |i| {
                    (x.q_measured[i] - limits.upper[i])
                        .max(limits.lower[i] - x.q_measured[i])
                        .max(0.0)
                })
            })
            .fold(0.0, f64::max),
        speed_ratio: samples
            .iter()
            .skip(1)
            .flat_map(|x| (0..5).map(move |i| x.qdot_measured[i].abs() / limits.velocity[i]))
            .fold(0.0, f64::max),
    }
}

fn check_tolerances(s: &Scenario, m: &Measures, v: &mut Verdict) {
    let tol = &s.tolerances;
    if let (Some(r), Some(x)) = (m.position_rms, m.position_max) {
        v.check(r <= tol.position_rms, || {
            format!(
                "position RMS {:.2} mm is over the {:.2} mm tolerance",
                r * 1e3,
                tol.position_rms * 1e3
            )
        });
        v.check(x <= tol.position_max, || {
            format!(
                "position max {:.2} mm is over the {:.2} mm tolerance",
                x * 1e3,
                tol.position_max * 1e3
            )
        });
    }
    if let Some(o) = m.orientation_max {
        v.check(o <= tol.orientation_max, || {
            format!(
                "orientation max {:.2} deg is over the {:.2} deg tolerance",
                o.to_degrees(),
                tol.orientation_max.to_degrees()
            )
        });
    }
    v.check(m.limit_excursion <= tol.limit_excursion, || {
        format!(
            "a joint passed its limit by {:.2} mrad, over the {:.2} mrad allowed",
            m.limit_excursion * 1e3,
            tol.limit_excursion * 1e3
        )
    });
    v.check(m.speed_ratio <= tol.speed_ratio, || {
        format!(
            "measured joint speed {:.2}x its limit is over the {:.2}x allowed",
            m.speed_ratio, tol.speed_ratio
        )
    });
    if let Some(c) = m.min_clearance {
        v.check(c >= tol.min_clearance, || {
            format!(
                "clearance {:.2} mm is under the {:.2} mm margin",
                c * 1e3,
                tol.min_clearance * 1e3
            )
        });
    }
}

fn check_bench(s: &Scenario, log: &RunLog, v: &mut Verdict, notes: &mut Vec<String>) {
    let lossy = s.faults.host_link_faulty() || s.faults.reset_at.is_some();
    if !lossy {
        v.check(log.ticks_sent == log.statuses, || {
            format!("{} ticks sent, {} answered", log.ticks_sent, log.statuses)
        });
    }
    if log.link_errors > 0 {
        notes.push(format!(
            "{} frames from the firmware did not decode",
            log.link_errors
        ));
    }
    if let Some(a) = &log.agreement {
        v.check(a.agrees(AGREEMENT_LIMIT), || {
            format!(
                "the board and the in-process firmware disagree: {}",
                a.describe()
            )
        });
    }
    if let Some(r) = &log.resources {
        v.check(r.stack_peak < r.stack_size, || {
            format!(
                "the board's stack overflowed its {} bytes (painted stack all used)",
                r.stack_size
            )
        });
    }
}

/// The outcome the run reached.
fn outcome(
    s: &Scenario,
    log: &RunLog,
    (contact_periods, parts): (usize, parts::PartsOutcome),
    ok: bool,
    m: &mut BTreeMap<String, f64>,
) -> Outcome {
    let detected_after = match (log.fault_period, log.detected_period) {
        (Some(f), Some(d)) => Some(d.saturating_sub(f)),
        _ => None,
    };
    if let Some(n) = detected_after {
        m.insert("fault_detected_after_ticks".into(), n as f64);
    }
    let detected_in_time = match (detected_after, s.faults.detect_within_ticks) {
        (Some(n), Some(limit)) => n <= limit,
        _ => false,
    };
    if log.rejected.is_some() {
        Outcome::PreflightReject
    } else if s.expected == Expected::FaultDetected && detected_in_time {
        // Detected and held: a contact the fault caused before that is reported in notes.
        Outcome::FaultDetected
    } else if contact_periods > 0 {
        Outcome::Collision
    } else if parts.dropped {
        Outcome::PartDropped
    } else if parts.fell {
        Outcome::PartFell
    } else if ok {
        Outcome::Pass
    } else {
        Outcome::Fail
    }
}

/// The record of a run: samples with their reference and errors, the figures, the verdict.
pub fn evaluate(s: &Scenario, mut log: RunLog) -> Result<RunRecord> {
    let model = ArmModel::load(&PlantConfig::default_urdf()).context("reading the arm's URDF")?;
    let refs = tracking::references(s, &log, &model);
    tracking::fill_errors(&mut log, &refs);
    let m = measure(&log, &model);
    let mut verdict = Verdict::default();
    let mut notes = std::mem::take(&mut log.notes);
    for f in &log.failures {
        verdict.check(false, || f.clone());
    }
    let fault = log
        .last_status
        .and_then(|st| st.last_fault)
        .map(|f| f.to_string());
    if let Some(f) = &fault {
        verdict.check(false, || format!("fault: {f}"));
    }
    let held = s.faults.host_latency_periods + s.faults.host_jitter_periods;
    for f in tracking::clock_faults(&log, f64::from(s.firmware.speed_scale), held) {
        verdict.check(false, || f);
    }
    check_tolerances(s, &m, &mut verdict);
    check_bench(s, &log, &mut verdict, &mut notes);
    let mut metrics = BTreeMap::new();
    let parts = parts::judge(s, &log, &mut verdict, &mut notes, &mut metrics);
    let mut paths = BTreeMap::new();
    if let Some(a) = &s.analysis {
        analysis::analyse(
            a,
            s,
            &log,
            &refs,
            &model,
            &mut metrics,
            &mut paths,
            &mut verdict,
        );
    }
    if s.faults.describe() != "none" {
        notes.push(format!("faults injected: {}", s.faults.describe()));
        metrics.insert("board_line_errors".into(), log.board_line_errors as f64);
        metrics.insert(
            "link_frames_dropped_at_host".into(),
            f64::from(log.link_errors),
        );
    }
    if let Some(c) = &log.closest {
        notes.push(format!(
            "smallest clearance {:.1} mm, between {} and {}",
            c.distance * 1e3,
            c.between.0,
            c.between.1
        ));
    }
    if let Some(c) = &log.closest_self {
        metrics.insert("min_self_clearance_m".into(), c.distance);
    }
    for (pair, n) in &log.contacts {
        notes.push(format!("contact {pair} in {n} steps"));
    }
    let ok = verdict.ok();
    let actual = outcome(s, &log, (m.contact_periods, parts), ok, &mut metrics);
    let contact_as_expected = contact_matches(s, &log, &mut verdict);
    notes.extend(verdict.misses);
    if let Some(r) = &log.rejected {
        notes.push(r.clone());
    }
    let passed = actual == s.expected.outcome()
        && (s.expected != Expected::Pass || ok)
        && contact_as_expected;
    let summary = Summary {
        name: s.name.clone(),
        title: s.title.clone(),
        seed_section: s.seed_section.clone(),
        expected: s.expected.outcome(),
        actual,
        passed,
        notes,
        sim_time: log.sim_time,
        wall_time: log.wall_time,
        position_rms: m.position_rms,
        position_max: m.position_max,
        orientation_max: m.orientation_max,
        min_clearance: m.min_clearance,
        contact_periods: m.contact_periods,
        limit_excursion: m.limit_excursion,
        speed_ratio: m.speed_ratio,
        ticks: (log.ticks_sent, log.statuses),
        fault,
        faults_injected: (s.faults.describe() != "none").then(|| s.faults.describe()),
        preflight: log.rejected.clone(),
        metrics,
        firmware: log.firmware.clone(),
        tick_cost: CostStats::of_running(&log.costs).map(|c| c.with_phases(&log.phase_costs)),
        agreement: log.agreement,
        resources: log.resources,
        line: log.line,
    };
    Ok(RunRecord {
        summary,
        samples: log.samples,
        paths,
    })
}

/// For a scenario that expects a collision, whether the pair it names touched.
fn contact_matches(s: &Scenario, log: &RunLog, v: &mut Verdict) -> bool {
    let Some(pair) = &s.expected_contact else {
        return true;
    };
    let touched = log.contacts.keys().any(|k| k.same_bodies(pair));
    if !touched {
        let seen: Vec<String> = log.contacts.keys().map(ToString::to_string).collect();
        v.misses.push(format!(
            "expected contact `{pair}`, but the contacts were: {}",
            if seen.is_empty() {
                "none".to_string()
            } else {
                seen.join(", ")
            }
        ));
    }
    touched
}
