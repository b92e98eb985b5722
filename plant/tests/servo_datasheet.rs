//! The servo models checked against the Hitec datasheets they claim (6 V): stall torque,
//! no-load speed, dead band, and the holding stiffness the project estimates.

mod common;

use common::{gravity_torques, pulses_for, run};
use lynx_plant::servo_datasheet::HOLDING_STIFFNESS;
use lynx_plant::{ARM_SERVOS, DT, JOINTS, Plant, PlantConfig, ServoModels};
use std::f64::consts::FRAC_PI_2;

/// A bench with nothing to hit: the stall and speed tests swing joints far and fast.
fn bare(models: ServoModels, start: [f64; JOINTS], gravity: [f64; 3]) -> PlantConfig {
    PlantConfig {
        start,
        gravity,
        table: None,
        pedestal_height: 0.0,
        servos: models.models(),
        ..PlantConfig::default()
    }
}

/// A load on one joint: a pose and a direction of gravity that load it far more, for its
/// stall torque, than the joints it rides on (joint 5's gravity torque is too small to load).
/// (joint, pose, unit gravity direction).
const LOADS: [(usize, [f64; JOINTS], [f64; 3]); 4] = [
    // Gravity sideways turns the outstretched arm about the vertical base axis alone.
    (0, [0.0; JOINTS], [0.0, 1.0, 0.0]),
    // Gravity along the forearm: only the upright upper arm has a lever about its axis.
    (1, [0.0; JOINTS], [-1.0, 0.0, 0.0]),
    // The outstretched forearm: the shoulder carries the same torque with 1.85x the cap.
    (2, [0.0; JOINTS], [0.0, 0.0, -1.0]),
    // An upright arm with the hand held out: the same torque on joints 2..4, and the wrist
    // has the smallest cap.
    (3, [0.0, 0.0, -FRAC_PI_2, FRAC_PI_2, 0.0], [0.0, 0.0, -1.0]),
];

/// The gravity that puts `ratio` times the stall torque on the loaded joint, and the signed
/// torque it puts there; panics when it would load another joint past 0.9 of its cap.
fn gravity_for(joint: usize, q: &[f64; JOINTS], direction: [f64; 3], ratio: f64) -> [f64; 3] {
    let unit = gravity_torques(q, direction);
    let g = ratio * ARM_SERVOS[joint].stall_torque.value / unit[joint].abs();
    for (i, t) in unit.iter().enumerate().filter(|(i, _)| *i != joint) {
        let share = (g * t).abs() / ARM_SERVOS[i].stall_torque.value;
        assert!(
            share < 0.9,
            "joint {}'s load puts {share} of its cap on joint {}",
            joint + 1,
            i + 1
        );
    }
    direction.map(|d| d * g)
}

/// Commands the loaded joint 0.1 rad against its load; returns how far (rad) it got in the
/// commanded direction (negative: pushed back) and its servo's torque in that direction
/// (N m), after `steps` ms or as soon as it has been pushed back by `give`.
fn lift(models: ServoModels, joint: usize, ratio: f64, steps: usize, give: f64) -> (f64, f64) {
    let (_, start, direction) = LOADS[joint];
    let gravity = gravity_for(joint, &start, direction, ratio);
    let config = bare(models, start, gravity);
    let up = -gravity_torques(&start, gravity)[joint].signum();
    let mut target = start;
    target[joint] += 0.1 * up;
    let mut plant = Plant::new(&config).expect("plant");
    plant
        .set_pulses(&pulses_for(&config, &target, 0.0))
        .expect("pulses");
    let mut moved = 0.0;
    for _ in 0..steps {
        plant.step();
        moved = (plant.joint_angles()[joint] - start[joint]) * up;
        if moved < -give {
            break;
        }
    }
    assert!(plant.all_finite());
    (moved, plant.servo_torques()[joint] * up)
}

#[test]
fn a_joint_loaded_past_its_stall_torque_is_pushed_back_against_its_command() {
    for models in [ServoModels::Urdf, ServoModels::Datasheet] {
        for (joint, _, _) in LOADS {
            let cap = ARM_SERVOS[joint].stall_torque.value;
            let (moved, torque) = lift(models, joint, 1.2, 300, 0.05);
            assert!(
                moved <= -0.05,
                "{models:?} joint {} at 1.2x its {cap} N m stall torque moved {moved} rad",
                joint + 1
            );
            // Pushed back while giving all it has, in the direction it was told to go.
            assert!(
                (torque - cap).abs() < 1e-9,
                "{models:?} joint {} gave {torque} N m, cap {cap}",
                joint + 1
            );
        }
    }
}

#[test]
fn a_joint_loaded_under_its_stall_torque_lifts_its_load_to_the_target() {
    for models in [ServoModels::Urdf, ServoModels::Datasheet] {
        for (joint, _, _) in LOADS {
            let (moved, _) = lift(models, joint, 0.8, 600, f64::INFINITY);
            // Short of the target by the dead band's half (4 us, 7.6 mrad at most) and the
            // load over the holding stiffness (under 0.5 mrad).
            assert!(
                (moved - 0.1).abs() < 8.5e-3,
                "{models:?} joint {} at 0.8x its stall torque moved {moved} rad of 0.1",
                joint + 1
            );
        }
    }
}

#[test]
fn urdf_efforts_are_the_datasheets_stall_torques() {
    let plant = Plant::new(&PlantConfig::default()).expect("plant");
    for (i, (effort, sheet)) in plant
        .limits()
        .effort
        .iter()
        .zip(ARM_SERVOS.iter())
        .enumerate()
    {
        assert_eq!(
            *effort,
            sheet.stall_torque.value,
            "joint {} ({}): URDF effort {effort} N m, datasheet {} N m",
            i + 1,
            sheet.part,
            sheet.stall_torque.value
        );
    }
}

/// A step for each joint through a range clear of the arm itself: (joint, from, to).
const STEPS: [(usize, f64, f64); 5] = [
    (0, -1.3, 1.3),
    (1, -1.1, 1.3),
    (2, -1.5, 1.0),
    (3, -1.5, 1.5),
    (4, -1.5, 1.4),
];

#[test]
fn a_large_step_without_load_turns_60_degrees_in_the_datasheets_time_never_faster() {
    for (joint, from, to) in STEPS {
        let sheet = ARM_SERVOS[joint];
        let mut start = [0.0; JOINTS];
        start[joint] = from;
        // No gravity: the datasheet's speed is the no-load speed.
        let config = bare(ServoModels::Datasheet, start, [0.0; 3]);
        let mut plant = Plant::new(&config).expect("plant");
        let mut target = start;
        target[joint] = to;
        plant
            .set_pulses(&pulses_for(&config, &target, 0.0))
            .expect("pulses");
        // The 60 deg about the step's middle, crossing times interpolated within a step.
        let mid = 0.5 * (from + to);
        let half = 30f64.to_radians();
        let (enter, leave) = (mid - half, mid + half);
        let (mut t_enter, mut t_leave) = (None, None);
        let mut last = from;
        let mut fastest = 0.0f64;
        for _ in 0..1500 {
            plant.step();
            let q = plant.joint_angles()[joint];
            let crossing = |level: f64| plant.time() - DT * (q - level) / (q - last);
            if t_enter.is_none() && q >= enter {
                t_enter = Some(crossing(enter));
            }
            if t_leave.is_none() && q >= leave {
                t_leave = Some(crossing(leave));
            }
            fastest = fastest.max(plant.joint_velocities()[joint].abs());
            last = q;
        }
        let taken = t_leave.expect("left") - t_enter.expect("entered");
        let datasheet = sheet.seconds_per_60_deg.value;
        // The loop aims 5 % under the speed limit (the speed margin), so 60 deg take
        // 1 / 0.95 = 1.053 times the datasheet's time (measured on every joint); 0.7 % more covers the coupled joints'
        // reactions and the 1 ms steps.
        assert!(
            taken >= datasheet && taken <= datasheet * 1.06,
            "joint {} ({}) turned 60 deg in {taken} s, datasheet {datasheet} s",
            joint + 1,
            sheet.part
        );
        assert!(
            fastest <= sheet.no_load_speed(),
            "joint {} ({}) reached {fastest} rad/s, no-load speed {}",
            joint + 1,
            sheet.part,
            sheet.no_load_speed()
        );
        let end = plant.joint_angles()[joint];
        assert!(
            (end - to).abs() < 0.01,
            "joint {} ended at {end}, target {to}",
            joint + 1
        );
    }
}

/// Joint 1 turns about the vertical: no load. Returns how far (rad) it moves after its pulse
/// steps by `offset_us` from the one it rests at.
fn response_to_pulse_step(models: ServoModels, deg_per_us: f64, offset_us: f64) -> f64 {
    let mut config = PlantConfig {
        servos: models.models(),
        ..PlantConfig::default()
    };
    config.calibration.deg_per_us[0] = deg_per_us;
    let mut plant = Plant::new(&config).expect("plant");
    let mut pulses = pulses_for(&config, &[0.0; JOINTS], 0.0);
    run(&mut plant, &pulses, 100);
    let before = plant.joint_angles()[0];
    pulses[0] += offset_us;
    run(&mut plant, &pulses, 300);
    plant.joint_angles()[0] - before
}

#[test]
fn a_pulse_step_within_half_the_dead_band_does_not_move_the_joint_and_one_beyond_does() {
    // (model, dead band in us): the datasheet's 8 us, the default's 1 us.
    for (models, band) in [(ServoModels::Datasheet, 8.0), (ServoModels::Urdf, 1.0)] {
        assert_eq!(models.models()[0].deadband_us, band);
        // The same dead band in us, whatever the calibration's slope: rad = us * slope.
        for deg_per_us in [0.102f64, 0.204] {
            let slope = deg_per_us.to_radians();
            let inside = response_to_pulse_step(models, deg_per_us, 0.45 * band);
            assert!(
                inside.abs() < 1e-5,
                "{models:?}: {} us moved joint 1 by {inside} rad",
                0.45 * band
            );
            // Past the band's edge the servo moves, at least to the edge, and settles within
            // half the band of its target (torque-limited, it may coast into the band).
            for offset in [0.55 * band, 0.5 * band + 2.0] {
                let moved = response_to_pulse_step(models, deg_per_us, offset) / slope;
                assert!(
                    moved >= 0.95 * (offset - 0.5 * band) && moved <= offset + 0.5 * band,
                    "{models:?}, {deg_per_us} deg/us: {offset} us moved joint 1 by {moved} us"
                );
            }
        }
    }
}

/// The elbow's sag (rad) holding the outstretched forearm under a load of `ratio` times its
/// stall torque, and the gravity torque (N m) it holds.
fn elbow_sag(models: ServoModels, ratio: f64) -> (f64, f64) {
    let gravity = gravity_for(2, &[0.0; JOINTS], [0.0, 0.0, -1.0], ratio);
    let config = bare(models, [0.0; JOINTS], gravity);
    let mut plant = Plant::new(&config).expect("plant");
    run(&mut plant, &pulses_for(&config, &[0.0; JOINTS], 0.0), 500);
    let q = plant.joint_angles();
    (q[2], gravity_torques(&q, gravity)[2])
}

#[test]
fn holding_deflection_is_half_the_dead_band_plus_torque_over_the_estimated_stiffness() {
    for models in [ServoModels::Urdf, ServoModels::Datasheet] {
        let band = models.models()[2].deadband_us;
        let half_band = 0.5 * band * PlantConfig::default().calibration.deg_per_us[2].to_radians();
        let (light, t_light) = elbow_sag(models, 0.3);
        let (heavy, t_heavy) = elbow_sag(models, 0.9);
        // The nominal stiffness is motor_damping * gain; rapier's soft velocity constraint
        // gives a little (about 10 % on the elbow), so the plant is at most 15 % softer.
        let (stiff, soft) = (HOLDING_STIFFNESS.value, 0.85 * HOLDING_STIFFNESS.value);
        for (sag, torque) in [(light, t_light), (heavy, t_heavy)] {
            // Gravity turns the forearm down (q3 grows): the servo gives way until its torque
            // balances the load.
            let (least, most) = (
                half_band + torque.abs() / stiff,
                half_band + torque.abs() / soft,
            );
            assert!(
                sag >= least && sag <= most,
                "{models:?}: {torque} N m sagged the elbow {sag} rad, expected {least}..{most}"
            );
        }
        let stiffness = (t_heavy - t_light).abs() / (heavy - light);
        assert!(
            stiffness >= soft && stiffness <= stiff,
            "{models:?}: stiffness {stiffness} N m/rad, estimate {}",
            HOLDING_STIFFNESS.value
        );
    }
}
