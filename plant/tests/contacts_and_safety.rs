//! Contacts, clearances, NaN freedom and determinism of the plant.

mod common;

use common::{Rng, adjacent_pairs, pulses_for, run};
use lynx_plant::{Obstacle, Plant, PlantConfig, Pose, Shape};

/// A 40 x 40 x 100 mm box at radius 0.10 m, azimuth 45 deg, centred at world height `z`.
fn post(z: f64) -> Obstacle {
    let r = 0.10 / 2f64.sqrt();
    Obstacle {
        name: "post".to_string(),
        shape: Shape::Box {
            half_extents: [0.02, 0.02, 0.05],
        },
        pose: Pose::from_translation([r, r, z]),
    }
}

/// Swings joint 1 from -0.5 to 1.2 rad with the forearm level at the shoulder-plus-a2 height.
fn sweep(obstacle: Obstacle) -> (Vec<lynx_plant::Contact>, f64, Plant) {
    let config = PlantConfig {
        start: [-0.5, 0.0, 0.0, 0.0, 0.0],
        obstacles: vec![obstacle],
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&config).expect("plant");
    plant
        .set_pulses(&pulses_for(&config, &[1.2, 0.0, 0.0, 0.0, 0.0], 0.0))
        .expect("pulses");
    let mut contacts = Vec::new();
    let mut min_clearance = f64::INFINITY;
    for _ in 0..1200 {
        plant.step();
        contacts.extend(plant.contacts());
        if let Some(c) = plant.clearances().environment {
            min_clearance = min_clearance.min(c.distance);
        }
    }
    (contacts, min_clearance, plant)
}

// Forearm tube top: pedestal 0.08 + d1 + a2 + 15 mm half height.
const FOREARM_TOP: f64 = 0.08 + 0.0762 + 0.14605 + 0.015;

#[test]
fn forearm_driven_into_box_is_reported_as_contact() {
    let (contacts, _, _) = sweep(post(FOREARM_TOP - 0.015));
    let hit = contacts
        .iter()
        .find(|c| c.body_b == "post" || c.body_a == "post")
        .expect("a contact with the post");
    assert!(hit.body_a == "link3" || hit.body_b == "link3", "{hit:?}");
    assert!(contacts.iter().all(|c| c.depth >= 0.0));
}

#[test]
fn near_miss_of_15_mm_is_clearance_not_contact() {
    let (contacts, clearance, _) = sweep(post(FOREARM_TOP + 0.015 + 0.05));
    assert!(contacts.is_empty(), "{contacts:?}");
    assert!(
        (0.010..=0.020).contains(&clearance),
        "minimum clearance {clearance} m"
    );
}

#[test]
fn gripper_driven_into_base_is_reported_and_adjacent_links_never_are() {
    // Upper arm back, gripper pointing straight down beside the shoulder: the wrist goes
    // from (0.06, 0, 0.16) down to (0.06, 0, 0.116) in frame 0 (closed-form IK), which puts
    // the palm into the turntable and the fingers onto the base hub.
    let config = PlantConfig {
        start: [0.0, -1.054, 0.992, 1.633, 0.0],
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&config).expect("plant");
    let target = [0.0, -1.006, 1.212, 1.364, 0.0];
    plant
        .set_pulses(&pulses_for(&config, &target, 0.0))
        .expect("pulses");
    let adjacent = adjacent_pairs();
    let mut seen = Vec::new();
    for _ in 0..1500 {
        plant.step();
        for c in plant.contacts() {
            assert!(
                !adjacent.contains(&(c.body_a.clone(), c.body_b.clone())),
                "adjacent pair reported: {c:?}"
            );
            seen.push(c);
        }
    }
    let gripper = ["link5", "finger_left", "finger_right", "link4"];
    let base = ["base_link", "link1"];
    assert!(
        seen.iter().any(|c| (gripper.contains(&c.body_a.as_str())
            && base.contains(&c.body_b.as_str()))
            || (gripper.contains(&c.body_b.as_str()) && base.contains(&c.body_a.as_str()))),
        "no gripper-base contact in {:?}",
        seen.last()
    );
}

#[test]
fn start_pose_colliders_are_synchronised_before_the_first_step() {
    // At q1 = 0.785 the forearm lies inside the post; at q1 = 0 it would be clear.
    let config = PlantConfig {
        start: [std::f64::consts::FRAC_PI_4, 0.0, 0.0, 0.0, 0.0],
        obstacles: vec![post(FOREARM_TOP - 0.015)],
        ..PlantConfig::default()
    };
    let plant = Plant::new(&config).expect("plant");
    let c = plant.clearances().environment.expect("clearance");
    assert_eq!(c.distance, 0.0, "{c:?}");
    let mut plant = plant;
    plant.step();
    assert!(plant.contacts().iter().any(|c| c.body_b == "post"));
}

fn random_run(seed: u64, steps: usize) -> (Vec<u64>, bool) {
    let config = PlantConfig::default();
    let mut plant = Plant::new(&config).expect("plant");
    let mut rng = Rng(seed);
    let mut trace = Vec::new();
    let mut pulses = plant.pulses();
    let mut hold = 0;
    for _ in 0..steps {
        if hold == 0 {
            for p in pulses.iter_mut() {
                *p = if rng.next_f64() < 0.05 {
                    0.0
                } else {
                    rng.range(400.0, 2600.0)
                };
            }
            hold = rng.range(20.0, 200.0) as usize;
            plant.set_pulses(&pulses).expect("pulses");
        }
        hold -= 1;
        plant.step();
        for l in plant.link_poses() {
            assert!(l.pose.is_finite(), "{} went non-finite", l.name);
        }
        let q = plant.joint_angles();
        trace.extend(q.iter().map(|v| v.to_bits()));
        trace.extend(plant.servo_torques().iter().map(|v| v.to_bits()));
        trace.push(plant.contacts().len() as u64);
    }
    (trace, plant.all_finite())
}

#[test]
fn no_nan_over_long_random_command_sequences() {
    for seed in [1, 2, 3] {
        let (_, finite) = random_run(seed, 4000);
        assert!(finite, "seed {seed}");
    }
}

#[test]
fn same_inputs_give_bit_identical_runs() {
    let (a, _) = random_run(42, 2000);
    let (b, _) = random_run(42, 2000);
    assert!(a == b, "runs diverged");
    let (c, _) = random_run(43, 2000);
    assert!(a != c, "different commands must differ");
}

#[test]
fn obstacles_read_from_toml_scenario_data() {
    let text = r#"
        name = "cup"
        shape = { type = "cylinder", radius = 0.04, half_height = 0.05 }
        pose = { translation = [0.25, 0.0, 0.05] }
    "#;
    let ob: Obstacle = toml::from_str(text).expect("toml");
    assert_eq!(
        ob.shape,
        Shape::Cylinder {
            radius: 0.04,
            half_height: 0.05
        }
    );
    assert_eq!(ob.pose.rotation, Pose::IDENTITY.rotation);
    let config = PlantConfig {
        obstacles: vec![ob],
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&config).expect("plant");
    run(&mut plant, &pulses_for(&config, &[0.0; 5], 0.0), 10);
    let c = plant.clearances().environment.expect("clearance");
    // The cup's top (0.10) is far below the forearm: the table or cup is the closest thing.
    assert!(c.distance > 0.01, "{c:?}");
}
