//! The servos behave like hobby servos on an AL5D: hold, follow, respect limits, go limp.
//! On the URDF-capped model (`ServoModels::Urdf`), whose figures these bounds are stated
//! from; the datasheet model, the default, is checked in `servo_datasheet.rs`.

mod common;

use common::{gravity_torques, pulses_for, run};
use lynx_plant::{DT, Plant, PlantConfig, ServoModels};
use std::f64::consts::PI;

/// Sag allowed when holding against gravity: half the 1 us deadband (0.92 mrad on the
/// shoulder) plus the velocity loop's load error, torque / (motor_damping * gain).
const HOLD_SAG: f64 = 2.5e-3;
/// Tracking error allowed on a 0.25 Hz, 1 rad sine.
const SINE_ERROR: f64 = 5e-3;
/// Speed allowed, as a multiple of the URDF limit: the loop aims 5% under it, and a load
/// that drives the joint (gravity, a neighbour accelerating) adds torque / motor_damping.
const SPEED_TOLERANCE: f64 = 1.02;

/// The plant's default configuration with the URDF-capped servos.
fn urdf_servos() -> PlantConfig {
    PlantConfig {
        servos: ServoModels::Urdf.models(),
        ..PlantConfig::default()
    }
}

#[test]
fn holds_a_pose_against_gravity_within_stated_sag() {
    let start = [0.3, 0.6, -0.2, 0.4, 0.5];
    let config = PlantConfig {
        start,
        ..urdf_servos()
    };
    let mut plant = Plant::new(&config).expect("plant");
    run(&mut plant, &pulses_for(&config, &start, 0.0), 2000);
    let q = plant.joint_angles();
    for (i, (a, b)) in q.iter().zip(start.iter()).enumerate() {
        assert!(
            (a - b).abs() < HOLD_SAG,
            "joint {} sagged {} rad",
            i + 1,
            a - b
        );
    }
    assert!(plant.joint_velocities().iter().all(|v| v.abs() < 1e-3));
    assert!(plant.contacts().is_empty(), "{:?}", plant.contacts());
}

#[test]
fn servo_torques_balance_gravity_when_holding() {
    let start = [0.0, 0.5, 0.3, -0.4, 0.0];
    let config = PlantConfig {
        start,
        ..urdf_servos()
    };
    let mut plant = Plant::new(&config).expect("plant");
    run(&mut plant, &pulses_for(&config, &start, 0.0), 1000);
    let expected = gravity_torques(&plant.joint_angles(), config.gravity);
    let got = plant.servo_torques();
    for j in 0..5 {
        // The servo cancels gravity: its torque is minus the gravity torque.
        let err = (got[j] + expected[j]).abs();
        assert!(
            err < 0.08 * expected[j].abs() + 2e-3,
            "joint {}: servo {} N m, gravity {} N m",
            j + 1,
            got[j],
            expected[j]
        );
    }
    assert!(
        expected[1].abs() > 0.3,
        "the test pose must load the shoulder"
    );
}

#[test]
fn follows_slow_sine_on_every_joint_within_stated_error() {
    // q3 = -q2 keeps the forearm level, so every joint swings 1 rad at 0.25 Hz without
    // touching the table or the arm itself.
    let config = urdf_servos();
    let mut plant = Plant::new(&config).expect("plant");
    let w = 2.0 * PI * 0.25;
    let mut worst = [0.0f64; 5];
    for k in 0..8000 {
        let s = (w * (k as f64 + 1.0) * DT).sin();
        let q = [s, 0.8 * s, -0.8 * s, s, s];
        plant
            .set_pulses(&pulses_for(&config, &q, 0.01))
            .expect("pulses");
        plant.step();
        // The first few hundred ms are the servos catching up with the sine's start slope.
        if k > 300 {
            for (w, (a, b)) in worst
                .iter_mut()
                .zip(plant.joint_angles().iter().zip(q.iter()))
            {
                *w = w.max((a - b).abs());
            }
        }
        assert!(plant.contacts().is_empty(), "{:?}", plant.contacts());
    }
    for (i, e) in worst.iter().enumerate() {
        assert!(*e < SINE_ERROR, "joint {} tracked within {e} rad", i + 1);
    }
}

/// (joint, pulse in us, a companion joint's angle keeping the arm clear of the table).
type Case = (usize, f64, Option<(usize, f64)>);

#[test]
fn never_passes_joint_or_speed_limits_when_commanded_beyond() {
    let base = [0.0, -0.5, 0.5, 0.0, 0.0];
    // (joint, far target, companion joint moves keeping the arm clear of the table).
    // Pulses at the ends of the servo range (500, 2500 us) ask for more than every limit
    // but joint 5's lower one (-1.64 rad against -2.0).
    let cases: [Case; 10] = [
        (0, 2500.0, None),
        (0, 500.0, None),
        (1, 2500.0, Some((2, -1.4))),
        (1, 500.0, None),
        (2, 2500.0, Some((1, -1.0))),
        (2, 500.0, None),
        (3, 2500.0, None),
        (3, 500.0, None),
        (4, 2500.0, None),
        (4, 500.0, None),
    ];
    for (joint, target, companion) in cases {
        let config = PlantConfig {
            start: base,
            ..urdf_servos()
        };
        let mut plant = Plant::new(&config).expect("plant");
        let limits = *plant.limits();
        let mut q = base;
        if let Some((j, v)) = companion {
            q[j] = v;
        }
        let mut pulses = pulses_for(&config, &q, 0.0);
        pulses[joint] = target;
        plant.set_pulses(&pulses).expect("pulses");
        let commanded = config
            .calibration
            .angle_of_pulse(joint, target)
            .expect("joint");
        let mut touched = false;
        for _ in 0..2500 {
            plant.step();
            touched |= !plant.contacts().is_empty();
            let a = plant.joint_angles();
            let v = plant.joint_velocities();
            for i in 0..5 {
                assert!(
                    a[i] <= limits.upper[i] + 1e-3 && a[i] >= limits.lower[i] - 1e-3,
                    "joint {} at {} past [{}, {}]",
                    i + 1,
                    a[i],
                    limits.lower[i],
                    limits.upper[i]
                );
                // A servo at its stall torque cannot brake a joint that its neighbours or
                // gravity drive: the speed limit is the servo's, kept while it has torque.
                let saturated = plant.servo_torques()[i].abs() >= limits.effort[i] * 0.999;
                assert!(
                    saturated || v[i].abs() <= limits.velocity[i] * SPEED_TOLERANCE,
                    "joint {} at {} rad/s, limit {}, t = {}, torques {:?}",
                    i + 1,
                    v[i],
                    limits.velocity[i],
                    plant.time(),
                    plant.servo_torques()
                );
            }
        }
        let end = plant.joint_angles()[joint];
        let bound = commanded.clamp(limits.lower[joint], limits.upper[joint]);
        // Some limits lie inside the arm's own envelope (q3 = 1.7 folds the forearm into the
        // base): there the arm stops on contact, short of the limit.
        assert!(
            touched || (end - bound).abs() < 0.02,
            "joint {} stopped at {end}, limit {bound}",
            joint + 1
        );
    }
}

#[test]
fn limp_servo_lets_its_joint_fall_under_gravity() {
    let config = urdf_servos();
    let mut plant = Plant::new(&config).expect("plant");
    let mut pulses = pulses_for(&config, &[0.0; 5], 0.0);
    pulses[2] = 0.0;
    run(&mut plant, &pulses, 300);
    let q = plant.joint_angles();
    // The forearm, level at q3 = 0, swings down (q3 grows) when its servo has no pulse.
    assert!(q[2] > 0.2, "elbow fell only to {}", q[2]);
    assert_eq!(plant.servo_torques()[2], 0.0);
    assert!(plant.servo_targets()[2].is_none());
    // The shoulder keeps holding.
    assert!(q[1].abs() < 0.05, "shoulder moved to {}", q[1]);
}

#[test]
fn gripper_opens_to_commanded_width_at_its_speed_limit() {
    let config = urdf_servos();
    let mut plant = Plant::new(&config).expect("plant");
    let limits = *plant.limits();
    let pulses = pulses_for(&config, &[0.0; 5], 0.02);
    plant.set_pulses(&pulses).expect("pulses");
    let mut last = plant.gripper_opening();
    for _ in 0..600 {
        plant.step();
        let o = plant.gripper_opening();
        assert!(
            (o - last) / DT <= limits.gripper_velocity * 1.01,
            "{}",
            (o - last) / DT
        );
        last = o;
    }
    assert!((last - 0.02).abs() < 5e-4, "opening {last}");
    // Past the last 30 mm the fingers stop at their travel.
    let pulses = pulses_for(&config, &[0.0; 5], 0.05);
    run(&mut plant, &pulses, 800);
    assert!(plant.gripper_opening() <= limits.gripper_max_opening + 1e-3);
}

#[test]
fn physical_calibration_mismatch_moves_the_arm_elsewhere() {
    let mut config = urdf_servos();
    let believed = config.calibration;
    config.calibration.zero_us[1] += 20.0;
    let mut plant = Plant::new(&config).expect("plant");
    // The firmware's pulse for q2 = 0.4 with the calibration it believes.
    let mut pulses = pulses_for(&config, &[0.0; 5], 0.0);
    pulses[1] = believed.pulse_of_angle(1, 0.4).expect("joint");
    run(&mut plant, &pulses, 1500);
    let expected = 0.4 - 20.0 * 0.105f64.to_radians();
    let q2 = plant.joint_angles()[1];
    assert!((q2 - expected).abs() < 3e-3, "q2 {q2}, expected {expected}");
}

#[test]
fn invalid_pulse_is_refused_with_its_channel() {
    let mut plant = Plant::new(&urdf_servos()).expect("plant");
    let err = plant
        .set_pulses(&[1500.0, 1500.0, f64::NAN, 1500.0, 1500.0, 1500.0])
        .expect_err("NaN refused");
    assert!(err.to_string().contains("channel 2"), "{err}");
}
