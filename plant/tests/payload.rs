//! A payload held at the tool point: its weight loads the servos through the lever the URDF's
//! lengths give, by hand, and a bad or physics-less payload is refused.

mod common;

use common::{gravity_torques, pulses_for};
use lynx_plant::{ARM_SERVOS, IdealArm, JOINTS, MAX_PAYLOAD, Plant, PlantConfig, PlantError};

/// Standard gravity (m/s^2), as the default configuration has it.
const G: f64 = 9.81;
/// The elbow (joint 3, 0-based 2).
const ELBOW: usize = 2;
/// URDF lengths (m): elbow to wrist (a3), wrist to wrist-rotate (joint5's x offset), and
/// wrist-rotate to the tool point (tool_joint's x offset).
const A3: f64 = 0.187325;
const WRIST_TO_LINK5: f64 = 0.034;
const LINK5_TO_TOOL: f64 = 0.034;
/// At q = 0 the forearm and the hand lie along +x: the horizontal lever of a weight at the tool
/// point about the elbow axis is the sum of the lengths.
const TOOL_LEVER: f64 = A3 + WRIST_TO_LINK5 + LINK5_TO_TOOL;

/// A bench with nothing to hit, the arm stretched out horizontally from an upright upper arm.
fn stretched(payload: f64) -> PlantConfig {
    PlantConfig {
        table: None,
        pedestal_height: 0.0,
        payload,
        ..PlantConfig::default()
    }
}

/// The elbow's angle (rad) and its servo's torque (N m) after holding q = 0 for 800 ms: its
/// sag, as gravity turns the forearm down (q3 grows), and the load it holds.
fn held_elbow(config: &PlantConfig) -> (f64, f64) {
    let mut plant = Plant::new(config).expect("plant");
    plant
        .set_pulses(&pulses_for(config, &[0.0; JOINTS], 0.0))
        .expect("pulses");
    for _ in 0..800 {
        plant.step();
    }
    assert!(plant.all_finite());
    (plant.joint_angles()[ELBOW], plant.servo_torques()[ELBOW])
}

#[test]
fn a_payload_at_the_tool_point_sags_the_elbow_by_its_weight_times_the_lever_over_the_stiffness() {
    let m = 0.1;
    // The default two Gauss-Seidel sweeps leave the coupled shoulder and elbow motors ~10 %
    // soft, by an amount that moves with the hand's inertia (a payload makes it ~16 %): with
    // the solver converged the servo holds with its model's stiffness, and the lever shows.
    let converged = |payload| PlantConfig {
        pgs_iterations: 20,
        ..stretched(payload)
    };
    let (bare, bare_torque) = held_elbow(&converged(0.0));
    let (loaded, loaded_torque) = held_elbow(&converged(m));
    let servo = PlantConfig::default().servos[ELBOW];
    let stiffness = servo.motor_damping * servo.gain;
    let weight_torque = m * G * TOOL_LEVER;
    // The half dead band cancels in the difference.
    let (added, expected) = (loaded - bare, weight_torque / stiffness);
    println!(
        "{m} kg: elbow sag {bare:.6e} -> {loaded:.6e} rad, +{added:.4e} (expected {expected:.4e}); \
         servo torque {bare_torque:.5} -> {loaded_torque:.5} N m (weight x lever {weight_torque:.5})"
    );
    // At link5's origin the lever is 13 % shorter: 1 % tells the tool point from it.
    assert!(
        (added / expected - 1.0).abs() < 0.01,
        "{m} kg at the tool sagged the elbow {added} rad more, expected {expected} \
         ({weight_torque} N m over {stiffness} N m/rad)"
    );
    let added_torque = (loaded_torque - bare_torque).abs();
    assert!(
        (added_torque / weight_torque - 1.0).abs() < 0.01,
        "{m} kg at the tool added {added_torque} N m on the elbow, expected {weight_torque}"
    );
}

/// The payload (kg) whose weight at the tool, with the arm's own (URDF masses), puts the elbow
/// servo's stall torque on it with the arm stretched out horizontally.
fn elbow_stall_payload() -> f64 {
    let own = gravity_torques(&[0.0; JOINTS], [0.0, 0.0, -G])[ELBOW].abs();
    (ARM_SERVOS[ELBOW].stall_torque.value - own) / (G * TOOL_LEVER)
}

/// How far (rad) the elbow falls from its command (q = 0) within `steps` ms, stopping once past
/// `give`, and its servo's torque then (N m, magnitude).
fn elbow_fall(payload: f64, steps: usize, give: f64) -> (f64, f64) {
    let config = stretched(payload);
    let mut plant = Plant::new(&config).expect("plant");
    plant
        .set_pulses(&pulses_for(&config, &[0.0; JOINTS], 0.0))
        .expect("pulses");
    let mut fallen = 0.0;
    for _ in 0..steps {
        plant.step();
        fallen = plant.joint_angles()[ELBOW];
        if fallen > give {
            break;
        }
    }
    assert!(plant.all_finite());
    (fallen, plant.servo_torques()[ELBOW].abs())
}

#[test]
fn a_payload_past_the_elbow_stall_torque_at_full_reach_drops_the_forearm() {
    let stall = elbow_stall_payload();
    let cap = ARM_SERVOS[ELBOW].stall_torque.value;
    // About 0.32 kg: under it the elbow holds, over it the forearm falls away.
    let (held, _) = elbow_fall(0.85 * stall, 800, f64::INFINITY);
    let (fallen, torque) = elbow_fall(1.15 * stall, 800, 0.1);
    println!(
        "elbow stall payload {stall:.4} kg: at 0.85x the elbow sags {held:.4e} rad, \
         at 1.15x it falls {fallen:.4} rad giving {torque} N m"
    );
    assert!(
        held < 0.01,
        "{} kg at full reach moved the elbow {held} rad off its command",
        0.85 * stall
    );
    assert!(
        fallen > 0.1,
        "{} kg at full reach, past the elbow's {cap} N m, moved it only {fallen} rad",
        1.15 * stall
    );
    // Falling while giving all it has.
    assert!(
        (torque - cap).abs() < 1e-9,
        "the falling elbow gave {torque} N m, cap {cap}"
    );
}

#[test]
fn bad_payloads_are_refused_naming_the_key_the_value_and_the_limits() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.1, -1e-9, 2.5] {
        let err = Plant::new(&stretched(bad)).err().expect("refused");
        let message = err.to_string();
        match err {
            PlantError::OutOfRange {
                field,
                value,
                min,
                max,
            } => {
                assert_eq!(field, "payload");
                assert!(value.to_bits() == bad.to_bits(), "value {value} for {bad}");
                assert_eq!((min, max), (0.0, MAX_PAYLOAD));
            }
            other => panic!("payload {bad}: {other:?}"),
        }
        assert_eq!(
            message,
            format!("config `payload` = {bad} is outside [0, 2]"),
            "payload {bad}"
        );
    }
    // The limits themselves are allowed.
    for good in [0.0, MAX_PAYLOAD] {
        Plant::new(&stretched(good)).expect("a payload within the limits");
    }
}

#[test]
fn the_ideal_arm_refuses_a_payload_it_has_no_physics_to_carry() {
    let err = IdealArm::new(&stretched(0.1)).expect_err("refused");
    assert!(
        matches!(err, PlantError::PayloadNeedsPhysics { mass } if mass == 0.1),
        "{err:?}"
    );
    assert!(err.to_string().contains("0.1 kg payload"), "{err}");
    // A bad value is named as the plant names it; none at all is fine.
    assert!(matches!(
        IdealArm::new(&stretched(f64::NAN)),
        Err(PlantError::OutOfRange { field, .. }) if field == "payload"
    ));
    IdealArm::new(&stretched(0.0)).expect("no payload");
}
