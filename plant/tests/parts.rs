//! Loose parts: they stand on the table, the fingers grasp them by friction and carry them,
//! a part too heavy or too slippery for the grip slips out, and bad parts are refused.

mod common;

use common::{pulses_for, run};
use lynx_plant::{Part, PartShape, Plant, PlantConfig, PlantError, Pose};

/// The gripper pointing straight down with its centre 27.5 mm over the table (the
/// fingertips 9 mm over it), 199 mm in front of the base (frame 0 on the 80 mm pedestal).
const PICK: [f64; 5] = [0.0, 0.8, 0.25, 0.5, 0.0];
/// The same wrist pitch about 60 mm higher.
const LIFTED: [f64; 5] = [0.0, 0.5, 0.25, 0.8, 0.0];
/// Gripper wide open (m).
const OPEN: f64 = 0.03;

fn cube(mass: f64, friction: f64, at: [f64; 2]) -> Part {
    Part {
        name: "part".into(),
        shape: PartShape::Box {
            half_extents: [0.01, 0.01, 0.01],
        },
        mass,
        friction,
        pose: Pose::from_translation([at[0], at[1], 0.01]),
    }
}

/// The plant at the pick pose, gripper open, with `part` standing under the fingers.
fn at_pick(mass: f64, friction: f64) -> (Plant, PlantConfig) {
    let bare = Plant::new(&PlantConfig {
        start: PICK,
        gripper_start: OPEN,
        ..PlantConfig::default()
    })
    .expect("plant");
    let tool = bare.tool_pose_world().translation;
    assert!((tool[2] - 0.0275).abs() < 3e-3, "tool point at {tool:?}");
    let config = PlantConfig {
        start: PICK,
        gripper_start: OPEN,
        parts: vec![cube(mass, friction, [tool[0], tool[1]])],
        ..PlantConfig::default()
    };
    (Plant::new(&config).expect("plant with a part"), config)
}

/// Closes the gripper for 0.6 s, then lifts for 1.5 s; the part's height before and after
/// the lift, and whether it is held at the end.
fn grasp_and_lift(plant: &mut Plant, config: &PlantConfig) -> (f64, f64, bool) {
    run(plant, &pulses_for(config, &PICK, OPEN), 300);
    run(plant, &pulses_for(config, &PICK, 0.0), 600);
    let before = plant.parts()[0].pose.translation[2];
    assert!(
        plant.parts()[0].held,
        "both fingers on the part once closed"
    );
    run(plant, &pulses_for(config, &LIFTED, 0.0), 1500);
    let s = &plant.parts()[0];
    (before, s.pose.translation[2], s.held)
}

#[test]
fn a_part_stands_on_the_table_until_touched() {
    let (mut plant, config) = at_pick(0.05, 0.6);
    let start = plant.parts()[0].pose;
    run(&mut plant, &pulses_for(&config, &PICK, OPEN), 1000);
    let (dp, dr) = plant.parts()[0].pose.max_abs_diff(&start);
    assert!(dp < 5e-4 && dr < 5e-3, "moved {dp} m, {dr} rad");
    assert!(!plant.parts()[0].held);
}

#[test]
fn the_fingers_lift_a_light_part_by_friction() {
    let (mut plant, config) = at_pick(0.05, 0.6);
    let (before, after, held) = grasp_and_lift(&mut plant, &config);
    assert!(after - before > 0.05, "lifted {} m", after - before);
    assert!(held, "still held after the lift");
    // Only the fingers touch it now.
    for c in plant.contacts() {
        if c.body_a == "part" || c.body_b == "part" {
            assert!(
                c.body_a.starts_with("finger") || c.body_b.starts_with("finger"),
                "{c:?}"
            );
        }
    }
}

#[test]
fn a_part_too_heavy_for_the_grip_slips_out() {
    // Grip: two fingers at 10 N each, friction 0.3: 6 N against 0.8 kg * 9.81 = 7.8 N.
    let (mut plant, config) = at_pick(0.8, 0.3);
    let (before, after, _) = grasp_and_lift(&mut plant, &config);
    assert!(
        after - before < 0.01,
        "a heavy part rose {} m",
        after - before
    );
    assert!(!plant.parts()[0].held, "the fingers left it behind");
}

#[test]
fn a_slippery_part_slips_out() {
    // Friction 0.02: 0.4 N of grip against 0.05 kg * 9.81 = 0.49 N.
    let (mut plant, config) = at_pick(0.05, 0.02);
    let (before, after, _) = grasp_and_lift(&mut plant, &config);
    assert!(
        after - before < 0.01,
        "a slippery part rose {} m",
        after - before
    );
}

fn refused(part: Part) -> String {
    let config = PlantConfig {
        start: PICK,
        gripper_start: OPEN,
        parts: vec![part],
        ..PlantConfig::default()
    };
    match Plant::new(&config) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn bad_parts_are_refused_naming_the_field_the_value_and_the_limit() {
    let e = refused(cube(-0.1, 0.5, [0.3, 0.2]));
    assert!(
        e.contains("parts[0] `part` mass") && e.contains("-0.1") && e.contains("[0.001, 2]"),
        "{e}"
    );
    let e = refused(cube(0.1, 7.0, [0.3, 0.2]));
    assert!(
        e.contains("friction") && e.contains("7") && e.contains("1.5"),
        "{e}"
    );
    let mut thin = cube(0.1, 0.5, [0.3, 0.2]);
    thin.shape = PartShape::Cylinder {
        radius: 0.0,
        half_height: 0.02,
    };
    let e = refused(thin);
    assert!(e.contains("radius") && e.contains("0.002"), "{e}");
    let mut named = cube(0.1, 0.5, [0.3, 0.2]);
    named.name = "link3".into();
    let e = refused(named);
    assert!(e.contains("name `link3` is used twice"), "{e}");
}

#[test]
fn a_part_that_starts_inside_something_is_refused_naming_both() {
    let mut sunk = cube(0.1, 0.5, [0.3, 0.2]);
    sunk.pose = Pose::from_translation([0.3, 0.2, 0.005]);
    let e = refused(sunk);
    assert!(e.contains("`part` starts 5.0 mm inside `table`"), "{e}");
    // Under the closed fingers' pads: the gripper would start inside it.
    let (plant, _) = at_pick(0.05, 0.6);
    let tool = plant.tool_pose_world().translation;
    let mut wide = cube(0.05, 0.6, [tool[0], tool[1]]);
    wide.shape = PartShape::Box {
        half_extents: [0.03, 0.03, 0.015],
    };
    let e = refused(wide);
    assert!(
        e.contains("`part` starts") && e.contains("inside `finger"),
        "{e}"
    );
    let mut other = cube(0.1, 0.5, [0.31, 0.2]);
    other.name = "other".into();
    let config = PlantConfig {
        parts: vec![cube(0.1, 0.5, [0.3, 0.2]), other],
        ..PlantConfig::default()
    };
    let e = Plant::new(&config).err().map(|e: PlantError| e.to_string());
    assert!(
        e.as_deref()
            .is_some_and(|e| e.contains("`part` starts 10.0 mm inside `other`")),
        "{e:?}"
    );
}
