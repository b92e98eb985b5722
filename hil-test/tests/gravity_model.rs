//! The firmware's static gravity model (`lynx_firmware::gravity`) judged by the plant's physics.
//!
//! `GravityModel::LYNX` was typed by hand from `assets/lynx.urdf`; the plant builds its rapier
//! multibody from the URDF itself and shares no code with the firmware. Held at rest, each servo
//! balances the weight beyond its joint, so its torque is minus the gravity torque the firmware
//! predicts at the angles the arm actually rests at. A dozen poses drawn from a fixed seed over
//! the joint ranges, on a 0.3 m pedestal with the table below and nothing touching, bare and with
//! a 100 g payload at the tool point.

use lynx_firmware::gravity::{Gravity, GravityModel, STANDARD_GRAVITY};
use lynx_firmware::robot::{Joints, Robot};
use lynx_plant::{CHANNELS, JOINTS, Plant, PlantConfig};

/// Poses compared.
const POSES: usize = 12;
/// The pose generator's seed.
const SEED: u64 = 0x5eed_1234_abcd_0001;
/// Poses are drawn this far (rad) inside each joint's limits: the stops push on nothing.
const LIMIT_MARGIN: f64 = 0.15;
/// Smallest clearance (m) of a drawn pose from the table, the pedestal and the arm itself.
const CLEARANCE: f64 = 0.01;
/// Height of the arm's base above the table (m): the arm reaches 0.4 m, so it could hit the
/// table below, but most poses clear it.
const PEDESTAL_HEIGHT: f64 = 0.3;
/// Steps the joint angles must stay unchanged for the arm to count as at rest.
const STILL_STEPS: u64 = 20;
/// Steps (1 ms) allowed to come to rest; the slowest pose takes about 150.
const MAX_STEPS: u64 = 1000;
/// Tolerance on each joint: this fraction of the largest torque its servo holds over the poses,
/// plus [`ABSOLUTE`]. At rest the two agree to 5e-5 N m (under 2e-4 of the wrist's largest
/// load, 4e-5 of the shoulder's; rapier's f32 and the solver's residual): 1 % leaves room for
/// the plant's numerics to move by fifty times that, and still fails any mass or lever that is
/// wrong by a few per cent of what its joint carries. Scaled per joint, not by the shoulder's
/// load: the wrist carries a tenth of it, and an error in the hand or the payload shows there
/// first.
const RELATIVE: f64 = 0.01;
/// The absolute part (N m), which is all joints 1 and 5 get (no load): twenty times the worst
/// disagreement seen, and a twentieth of `lynx_firmware::sag::BAND_TORQUE` (0.02 N m), the load
/// under which the firmware treats the side of a servo's dead band as uncertain anyway.
const ABSOLUTE: f64 = 1e-3;
/// The payload of the loaded test (kg).
const PAYLOAD: f64 = 0.1;

/// A small deterministic generator (xorshift64*), as the plant's tests use.
struct Rng(u64);

impl Rng {
    /// Uniform in [0, 1).
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The bench: the shipped arm, servos and solver, raised on the pedestal, but for three things a
/// static reading needs.
fn bench(q: [f64; JOINTS], payload: f64) -> PlantConfig {
    let mut config = PlantConfig {
        pedestal_height: PEDESTAL_HEIGHT,
        start: q,
        payload,
        // The firmware's g, not the plant's 9.81: the 0.035 % between them is a setting of the
        // bench, not an error of the model.
        gravity: [0.0, 0.0, -f64::from(STANDARD_GRAVITY)],
        // The servo torque is recomputed from the motor's law, which the solver only meets
        // when converged: with the default two Gauss-Seidel sweeps the reading is 4 to 27 %
        // off the balance (measured); twenty sweeps meet it to about 1e-4 (as in
        // plant/tests/payload.rs).
        pgs_iterations: 20,
        ..PlantConfig::default()
    };
    // Inside its dead band a servo lets the joint creep at load / motor damping (6 mrad/s on
    // the wrist) and kicks as it leaves it, so the arm never rests. Without the band each servo
    // is a plain spring (gain x motor damping) and the arm comes to a fixed point; the torque
    // it holds there is the same weight.
    for servo in config.servos.iter_mut().take(JOINTS) {
        servo.deadband_us = 0.0;
    }
    config
}

/// Pulses (us) that put the joints at `q`, the gripper closed, through the plant's own
/// physical calibration.
fn pulses_for(config: &PlantConfig, q: &[f64; JOINTS]) -> [f64; CHANNELS] {
    let cal = &config.calibration;
    let mut pulses = [0.0; CHANNELS];
    for (joint, (slot, angle)) in pulses.iter_mut().zip(q).enumerate() {
        *slot = cal.pulse_of_angle(joint, *angle).expect("joint index");
    }
    pulses[JOINTS] = cal.pulse_of_opening(0.0);
    pulses
}

/// The first [`POSES`] poses from [`SEED`], uniform within the joint limits less
/// [`LIMIT_MARGIN`], that clear everything by [`CLEARANCE`] (the plant's own distances).
fn poses() -> Vec<[f64; JOINTS]> {
    let limits = *Plant::new(&bench([0.0; JOINTS], 0.0))
        .expect("plant")
        .limits();
    let mut rng = Rng(SEED);
    let mut poses = Vec::new();
    for _ in 0..1000 {
        if poses.len() == POSES {
            break;
        }
        let mut q = [0.0; JOINTS];
        for (j, angle) in q.iter_mut().enumerate() {
            let (lo, hi) = (
                limits.lower[j] + LIMIT_MARGIN,
                limits.upper[j] - LIMIT_MARGIN,
            );
            *angle = lo + (hi - lo) * rng.next_f64();
        }
        let clearances = Plant::new(&bench(q, 0.0)).expect("plant").clearances();
        let clear = [clearances.environment, clearances.self_links]
            .iter()
            .all(|c| c.as_ref().is_some_and(|c| c.distance > CLEARANCE));
        if clear {
            poses.push(q);
        }
    }
    assert_eq!(poses.len(), POSES, "too few poses clear of everything");
    poses
}

/// An arm held still: where it rests, what its servos hold, and after how long.
struct Held {
    angles: [f64; JOINTS],
    servo: [f64; JOINTS],
    steps: u64,
}

/// Commands `q` from rest at `q` and steps until the joint angles stop changing.
fn hold(config: &PlantConfig, q: &[f64; JOINTS]) -> Held {
    let mut plant = Plant::new(config).expect("plant");
    plant.set_pulses(&pulses_for(config, q)).expect("pulses");
    let mut still = 0;
    while still < STILL_STEPS {
        assert!(
            plant.steps() < MAX_STEPS,
            "{q:?} with {} kg not at rest after {MAX_STEPS} ms",
            config.payload
        );
        let before = plant.joint_angles();
        plant.step();
        still = if plant.joint_angles() == before {
            still + 1
        } else {
            0
        };
    }
    assert!(plant.all_finite(), "{q:?}: the physics blew up");
    let contacts = plant.contacts();
    assert!(contacts.is_empty(), "{q:?}: touching {contacts:?}");
    let mut servo = [0.0; JOINTS];
    servo.copy_from_slice(&plant.servo_torques()[..JOINTS]);
    Held {
        angles: plant.joint_angles(),
        servo,
        steps: plant.steps(),
    }
}

/// Holds every pose with `payload` kg at the tool and checks that each servo's torque is minus
/// the firmware's gravity torque at the angles reached, joint by joint within [`RELATIVE`] of
/// the joint's largest holding torque plus [`ABSOLUTE`].
fn servos_balance_the_firmware_gravity_model(payload: f64) {
    let robot = Robot::<f64>::lynx();
    // The payload as the firmware is given it: `f32`, like every field of the model.
    let model = GravityModel::LYNX.with_payload(payload as f32);
    let gravity = Gravity::<f64>::new(&model).expect("valid model");
    let poses = poses();
    // (pose, servo torques, firmware's gravity torques, steps to rest)
    let rows: Vec<_> = poses
        .iter()
        .map(|q| {
            let held = hold(&bench(*q, payload), q);
            let tau = gravity.torques(&robot, &Joints::from(held.angles));
            (q, held.servo, tau, held.steps)
        })
        .collect();
    // Each joint's scale, from the judge: the largest torque its servo holds.
    let mut scale = [0.0f64; JOINTS];
    for (_, servo, _, _) in &rows {
        for (s, t) in scale.iter_mut().zip(servo) {
            *s = s.max(t.abs());
        }
    }
    let mut worst = [0.0f64; JOINTS];
    let mut worst_relative = [0.0f64; JOINTS];
    let mut failures = Vec::new();
    for (q, servo, tau, steps) in &rows {
        println!(
            "{payload} kg, q {q:+.3?}: rest in {steps} ms, servo {servo:+.4?} N m, \
             firmware gravity [{:+.4}, {:+.4}, {:+.4}, {:+.4}, {:+.4}] N m",
            tau[0], tau[1], tau[2], tau[3], tau[4]
        );
        for j in 0..JOINTS {
            // The servo pushes against gravity.
            let diff = (servo[j] + tau[j]).abs();
            worst[j] = worst[j].max(diff);
            // Relative to the torque held, where that is a real load (a tenth of the scale).
            if servo[j].abs() > 0.1 * scale[j] && scale[j] > ABSOLUTE {
                worst_relative[j] = worst_relative[j].max(diff / servo[j].abs());
            }
            let tolerance = RELATIVE * scale[j] + ABSOLUTE;
            if diff > tolerance {
                failures.push(format!(
                    "joint {} at {q:+.3?}: servo {:+.5} N m, firmware gravity {:+.5} N m \
                     (|sum| {diff:.5} > {tolerance:.5})",
                    j + 1,
                    servo[j],
                    tau[j]
                ));
            }
        }
    }
    for j in 0..JOINTS {
        if scale[j] > 10.0 * ABSOLUTE {
            println!(
                "{payload} kg, joint {}: largest servo torque {:.4} N m, worst \
                 |servo + gravity| {:.2e} N m ({:.1e} of the largest, {:.1e} of the torque held)",
                j + 1,
                scale[j],
                worst[j],
                worst[j] / scale[j],
                worst_relative[j]
            );
        } else {
            println!(
                "{payload} kg, joint {}: no load, worst |servo + gravity| {:.2e} N m",
                j + 1,
                worst[j]
            );
        }
    }
    assert!(
        failures.is_empty(),
        "the firmware's gravity model disagrees with the plant ({payload} kg payload):\n{}",
        failures.join("\n")
    );
    // The poses load each pitch joint both ways, and each well beyond the tolerance.
    for j in 1..4 {
        let (low, high) = rows
            .iter()
            .fold((0.0f64, 0.0f64), |(lo, hi), (_, s, _, _)| {
                (lo.min(s[j]), hi.max(s[j]))
            });
        assert!(
            low < -0.2 * scale[j] && high > 0.2 * scale[j] && scale[j] > 10.0 * ABSOLUTE,
            "joint {} is loaded only {low}..{high} N m over the poses",
            j + 1
        );
    }
}

#[test]
fn firmware_gravity_torques_are_what_the_servos_hold_the_bare_arm_against() {
    servos_balance_the_firmware_gravity_model(0.0);
}

#[test]
fn firmware_gravity_torques_with_a_payload_are_what_the_servos_hold_it_at_the_tool_against() {
    servos_balance_the_firmware_gravity_model(PAYLOAD);
}
