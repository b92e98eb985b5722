//! Pick and place judged on the part itself: the shipped run moves the cube to its target,
//! a target the run misses fails it, and bad parts in a scenario are refused by key.

use lynx_hil::record::Outcome;
use lynx_hil::scenario::{Scenario, shipped_dir};
use lynx_hil::suite::run_scenario;

fn shipped_text(name: &str) -> String {
    std::fs::read_to_string(shipped_dir().join(format!("{name}.toml"))).expect("shipped scenario")
}

/// Runs the scenario `text` and asserts its outcome and a note containing `needle`.
fn judged(text: &str, outcome: Outcome, needle: &str) -> lynx_hil::record::RunRecord {
    let r = run_scenario(&Scenario::parse("x", text).unwrap()).unwrap();
    let sum = &r.summary;
    assert_eq!(sum.actual, outcome, "{:?}", sum.notes);
    assert!(
        sum.notes.iter().any(|n| n.contains(needle)),
        "{:?}",
        sum.notes
    );
    r
}

const PLACE: &str = "place = { position = [0.2, 0.1, 0.01], yaw = 0.4636 }";

#[test]
fn the_shipped_pick_and_place_carries_the_cube_to_its_target() {
    let s = Scenario::parse("pick", &shipped_text("beyond_pick_and_place")).unwrap();
    let r = run_scenario(&s).unwrap();
    assert!(r.summary.passed, "{:?}", r.summary.notes);
    // Held on the way, over the block: higher than the block's 60 mm top.
    let carried = r
        .samples
        .iter()
        .filter(|x| x.parts[0].held)
        .map(|x| x.parts[0].pose.translation[2])
        .fold(f64::MIN, f64::max);
    assert!(carried > 0.07, "carried at most {carried} m high");
    let end = r.samples.last().unwrap().parts[0].pose.translation;
    let miss = ((end[0] - 0.2).powi(2) + (end[1] - 0.1).powi(2) + (end[2] - 0.01).powi(2)).sqrt();
    assert!(miss < 0.005, "the cube ends at {end:?}");
    assert!(
        !r.samples.last().unwrap().parts[0].held,
        "let go at the end"
    );
}

#[test]
fn a_place_target_the_cube_misses_by_10_mm_fails_the_judge() {
    let text = shipped_text("beyond_pick_and_place");
    assert!(text.contains(PLACE));
    let moved = text.replace(
        PLACE,
        "place = { position = [0.2, 0.11, 0.01], yaw = 0.4636 }",
    );
    judged(
        &moved,
        Outcome::Fail,
        "from its place target, over the 5.0 mm tolerance",
    );
}

#[test]
fn a_cube_turned_a_quarter_radian_off_its_target_fails_the_judge() {
    let text = shipped_text("beyond_pick_and_place");
    let turned = text.replace(
        PLACE,
        "place = { position = [0.2, 0.1, 0.01], yaw = 0.7136 }",
    );
    judged(&turned, Outcome::Fail, "rad from its place target");
}

fn refusal(text: &str) -> String {
    format!("{:#}", Scenario::parse("x", text).unwrap_err())
}

#[test]
fn bad_parts_in_a_scenario_are_refused_naming_the_key_the_value_and_the_limit() {
    let text = shipped_text("beyond_pick_and_place");
    let e = refusal(&text.replace("mass = 0.05", "mass = -0.2"));
    assert!(
        e.contains("parts[0] `cube` mass") && e.contains("-0.2") && e.contains("[0.001, 2]"),
        "{e}"
    );
    let e = refusal(&text.replace("friction = 0.6", "friction = 40"));
    assert!(e.contains("friction") && e.contains("40"), "{e}");
    let e = refusal(&text.replace(PLACE, "place = { position = [0.2, 9.0, 0.01] }"));
    assert!(
        e.contains("environment.parts[0].place.position[1]` = 9"),
        "{e}"
    );
    let e = refusal(&format!("{text}\n[plant]\nphysics = false\n"));
    assert!(e.contains("`plant.physics` = false"), "{e}");
    let e = refusal(
        &text
            .replace(PLACE, "")
            .replace("expected = \"pass\"", "expected = \"part_dropped\""),
    );
    assert!(e.contains("needs a part with a `place` target"), "{e}");
}

#[test]
fn a_part_starting_inside_the_block_is_refused_when_the_run_starts() {
    let text = shipped_text("beyond_pick_and_place").replace(
        "position = [0.2, -0.1, 0.01]",
        "position = [0.22, -0.035, 0.01]",
    );
    let s = Scenario::parse("x", &text).unwrap();
    let e = format!("{:#}", run_scenario(&s).unwrap_err());
    assert!(
        e.contains("part `cube` starts") && e.contains("inside `block`"),
        "{e}"
    );
}

#[test]
fn a_cube_set_down_on_the_block_touches_what_it_should_not() {
    // The edge twin's path, but to the middle of the block's top: the cube stands there,
    // upright on its target, yet only the table is a place for it.
    let text = shipped_text("beyond_place_on_block_edge")
        .replace("0.038", "0.0")
        .replace("yaw = 0.1710", "yaw = 0.0")
        .replace("expected = \"part_fell\"", "expected = \"pass\"");
    let r = judged(
        &text,
        Outcome::Fail,
        "a part touched what it should not: block / cube",
    );
    let error = r.summary.metrics["part_cube_place_error_m"];
    assert!(error < 0.005, "{error} m from the target");
}
