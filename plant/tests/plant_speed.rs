//! The fast speed's switch: one-substep steps in free motion, full steps near a contact.

use lynx_plant::{Obstacle, Plant, PlantConfig, PlantSpeed, Pose, Shape};

const STEPS: u64 = 200;

/// Steps a plant holding its start pose; returns how many steps ran the full substeps.
fn full_steps(speed: PlantSpeed, obstacles: Vec<Obstacle>) -> u64 {
    let config = PlantConfig {
        start: [0.0, 0.3, -0.6, -0.4, 0.0],
        obstacles,
        speed,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&config).expect("plant");
    for _ in 0..STEPS {
        plant.step();
    }
    assert!(plant.all_finite());
    plant.full_steps()
}

/// A ball of `radius` (m) around the tool at the start pose.
fn ball_at_tool(radius: f64) -> Obstacle {
    let config = PlantConfig {
        start: [0.0, 0.3, -0.6, -0.4, 0.0],
        ..PlantConfig::default()
    };
    let plant = Plant::new(&config).expect("plant");
    Obstacle {
        name: "ball".to_string(),
        shape: Shape::Sphere { radius },
        pose: Pose::from_translation(plant.tool_pose_world().translation),
    }
}

#[test]
fn free_motion_runs_one_substep_steps_after_the_first() {
    // The first step has no narrow phase to go by: it is a full one.
    assert_eq!(full_steps(PlantSpeed::Fast, Vec::new()), 1);
}

#[test]
fn the_reference_runs_every_step_full() {
    assert_eq!(full_steps(PlantSpeed::Reference, Vec::new()), STEPS);
}

#[test]
fn a_contact_near_makes_every_step_full() {
    // A 1 cm ball about the tool point, between the fingers: they touch it.
    assert_eq!(
        full_steps(PlantSpeed::Fast, vec![ball_at_tool(0.01)]),
        STEPS
    );
}

#[test]
fn the_speed_is_the_reference_unless_asked() {
    assert_eq!(PlantConfig::default().speed, PlantSpeed::Reference);
}
