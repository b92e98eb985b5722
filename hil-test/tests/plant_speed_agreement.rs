//! The plant's fast speed against its reference over every shipped physics scenario: the
//! same pairs touch, the judged position RMS and max of the runs in free motion (no contact)
//! stay within the bounds the plant's documentation of `PlantSpeed::Fast` gives, every run
//! ends in the same outcome, a run with parts on the table is the reference exactly (a part
//! in contact keeps every step full), and a fast run repeats itself exactly. After a collision the two speeds' contact dynamics part ways
//! (a servo gone limp, by 0.3 mm): there the pair that touches is the check.

use lynx_hil::scenario::Scenario;
use lynx_hil::tools::plant_speed::{compare, figures, physics_scenarios, table};
use lynx_plant::PlantSpeed;

/// The scenario whose injected latency jitter makes it the most sensitive to the plant.
const JITTERY: &str = "fault_latency_jitter";
/// The scenario whose targets jump: its torque-limited base overshoots by up to 0.15 rad on
/// the datasheet servos, and the overshoot's size follows the integration closely.
const JUMPING: &str = "seed_5_circle_position_control";
/// |delta RMS|, |delta max| (m) allowed elsewhere, in [`JITTERY`] and in [`JUMPING`].
const BOUNDS: [(f64, f64); 3] = [(0.4e-3, 1.6e-3), (1.3e-3, 4.7e-3), (5e-3, 25e-3)];

#[test]
fn fast_plant_agrees_with_the_reference_in_every_shipped_scenario() {
    let files = physics_scenarios().expect("shipped scenarios");
    assert!(files.len() > 20, "only {} physics scenarios", files.len());
    let rows = compare(&files).expect("runs");
    let with_parts: Vec<String> = files
        .iter()
        .map(|f| Scenario::load(f).expect("load"))
        .filter(|s| !s.environment.parts.is_empty())
        .map(|s| s.name)
        .collect();
    assert!(with_parts.len() >= 3, "only {with_parts:?} have parts");
    println!("{}", table(&rows));
    for r in &rows {
        assert_eq!(
            r.reference.outcome, r.fast.outcome,
            "{}: the fast plant changes the outcome",
            r.scenario
        );
        if with_parts.contains(&r.scenario) {
            // A part resting on the table is a contact within reach from the first step,
            // so every step is a full one: the fast plant is the reference exactly.
            assert_eq!(r.reference, r.fast, "{}: parts in a fast step", r.scenario);
        }
        assert!(
            r.same_contacts(),
            "{}: contacts {:?} (reference) vs {:?} (fast)",
            r.scenario,
            r.reference.contacts,
            r.fast.contacts
        );
        if !r.reference.contacts.is_empty() {
            continue;
        }
        let class = match r.scenario.as_str() {
            JITTERY => 1,
            JUMPING => 2,
            _ => 0,
        };
        let (rms, max) = BOUNDS[class];
        assert!(
            r.rms_delta() <= rms && r.max_delta() <= max,
            "{}: |delta RMS| {:.4} mm (bound {:.2}), |delta max| {:.4} mm (bound {:.2})",
            r.scenario,
            r.rms_delta() * 1e3,
            rms * 1e3,
            r.max_delta() * 1e3,
            max * 1e3
        );
    }
    let touching = rows.iter().filter(|r| !r.fast.contacts.is_empty()).count();
    assert!(touching >= 4, "only {touching} scenarios touch anything");
}

#[test]
fn fast_plant_repeats_itself() {
    for name in [
        "beyond_table_cut_unknown_table",
        "seed_4_5_2_circle_resolved_rate",
    ] {
        let files = lynx_hil::suite::resolve(&[name.into()]).expect("scenario");
        let s = Scenario::load(&files[0]).expect("load");
        let a = figures(&s, PlantSpeed::Fast).expect("first run");
        let b = figures(&s, PlantSpeed::Fast).expect("second run");
        assert_eq!(a, b, "{name}");
    }
}
