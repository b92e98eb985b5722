//! The gravity model and the sag compensation built on it.
//!
//! The torques are checked against the potential energy of the same masses, differentiated
//! numerically: heights instead of lever arms, so a wrong lever, sign or segment shows. In
//! f64, f32 and fixed point (the bounds are stated at each assertion).

use lynx_firmware::gravity::{Gravity, GravityModel, STANDARD_GRAVITY, Segment};
use lynx_firmware::link::{Configuration, Field, Rule};
use lynx_firmware::robot::{Joints, Robot};
use lynx_firmware::sag::{BAND_TORQUE, Sag};
use lynx_firmware::scalar::{Fixed, Real, from_f64, to_f64};
use lynx_firmware::servo::{Calibration, CalibrationField, Holding, Servos};

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

fn random_q(seed: &mut u64) -> Joints<f64> {
    let r = Robot::<f64>::lynx();
    Joints::from_fn(|i, _| r.lower[i] + (r.upper[i] - r.lower[i]) * lcg(seed))
}

/// A model with every kind of term: offsets on each segment and a payload.
const OFFSET_MODEL: GravityModel = GravityModel {
    upper_arm: Segment {
        mass: 0.2,
        along: 0.11,
        offset: 0.012,
    },
    forearm: Segment {
        mass: 0.115,
        along: 0.14,
        offset: -0.008,
    },
    hand: Segment {
        mass: 0.15,
        along: 0.04,
        offset: 0.005,
    },
    payload: 0.1,
};

/// Potential energy (J) of the model's masses at `q`, from their heights above the shoulder.
fn potential(m: &GravityModel, q: &Joints<f64>) -> f64 {
    let r = Robot::<f64>::lynx();
    let (a2, a3, d5) = (r.a2, r.a3, r.d5);
    let (u, f, h) = (&m.upper_arm, &m.forearm, &m.hand);
    let t2 = q[1];
    let t23 = q[1] + q[2];
    let t234 = t23 + q[3];
    // The upper arm stands up at q2 = 0 and leans forward; the forearm and hand point
    // forward level at zero and turn downwards. Offsets are square to each, upwards.
    let z_u = f64::from(u.along) * t2.cos() + f64::from(u.offset) * t2.sin();
    let z_elbow = a2 * t2.cos();
    let z_f = z_elbow - f64::from(f.along) * t23.sin() + f64::from(f.offset) * t23.cos();
    let z_wrist = z_elbow - a3 * t23.sin();
    let z_h = z_wrist - f64::from(h.along) * t234.sin() + f64::from(h.offset) * t234.cos();
    let z_tool = z_wrist - d5 * t234.sin();
    let g = f64::from(STANDARD_GRAVITY);
    g * (f64::from(u.mass) * z_u
        + f64::from(f.mass) * z_f
        + f64::from(h.mass) * z_h
        + f64::from(m.payload) * z_tool)
}

/// The torques as minus the gradient of the potential (central differences).
fn reference_torques(m: &GravityModel, q: &Joints<f64>) -> Joints<f64> {
    let step = 1e-6;
    Joints::from_fn(|i, _| {
        let mut up = *q;
        let mut down = *q;
        up[i] += step;
        down[i] -= step;
        -(potential(m, &up) - potential(m, &down)) / (2.0 * step)
    })
}

fn torques<T: Real>(m: &GravityModel, q: &Joints<f64>) -> Joints<f64> {
    let g = Gravity::<T>::new(m).unwrap();
    let qt = Joints::from_fn(|i, _| from_f64::<T>(q[i]));
    g.torques(&Robot::<T>::lynx(), &qt).map(to_f64)
}

fn worst_error<T: Real>(m: &GravityModel, n: usize) -> f64 {
    let mut seed = 7u64;
    (0..n)
        .map(|_| {
            let q = random_q(&mut seed);
            (torques::<T>(m, &q) - reference_torques(m, &q)).amax()
        })
        .fold(0.0, f64::max)
}

#[test]
fn torques_are_minus_the_gradient_of_the_potential_energy() {
    for m in [GravityModel::LYNX, OFFSET_MODEL] {
        // Central differences of a smooth potential at 1e-6 rad: about 1e-9 N m.
        let e = worst_error::<f64>(&m, 2000);
        println!("f64: worst {e:e} N m");
        assert!(
            e < 1e-7,
            "f64 torques differ from the potential's by {e} N m"
        );
    }
}

#[test]
fn f32_and_fixed_point_torques_are_within_their_bounds() {
    // Measured: f32 1.8e-7 N m, I11F21 8.1e-6 N m (its 2^-21 = 4.8e-7 per rounding over
    // about twenty roundings of the sines, levers and sums). 2e-5 N m is 4e-9 rad of sag at
    // the servos' 5000 N m/rad: nothing of a 1 us (1.8 mrad) pulse step.
    let f32_error = worst_error::<f32>(&OFFSET_MODEL, 2000);
    assert!(f32_error < 5e-7, "f32: {f32_error} N m");
    let fixed_error = worst_error::<Fixed>(&OFFSET_MODEL, 2000);
    println!("f32: worst {f32_error:e} N m, fixed: worst {fixed_error:e} N m");
    assert!(fixed_error < 2e-5, "fixed: {fixed_error} N m");
}

#[test]
fn the_lynx_arm_stretched_level_loads_the_shoulder_with_its_moment() {
    // At q = 0 the upper arm stands up and the forearm and hand point forward level: the
    // shoulder and the elbow carry the same moment, the forearm's and the hand's, worked out
    // by hand from the URDF's masses.
    let q = Joints::<f64>::zeros();
    let tau = torques::<f64>(&GravityModel::LYNX, &q);
    let g = f64::from(STANDARD_GRAVITY);
    let hand_centre = 0.187_325 + (0.05 * 0.0181 + 0.0805 * 0.049_48 + 0.02 * 0.072) / 0.1505;
    let moment = g * (0.115 * 0.138_46 + 0.1505 * hand_centre);
    assert!((tau[1] - moment).abs() < 1e-4, "{} vs {moment}", tau[1]);
    assert!((tau[2] - moment).abs() < 1e-4, "{} vs {moment}", tau[2]);
    assert_eq!((tau[0], tau[4]), (0.0, 0.0));
}

fn holding(compliance: f32, deadband_us: f32, stall_torque: f32) -> Calibration {
    lagging(compliance, deadband_us, stall_torque, 0.0)
}

fn lagging(compliance: f32, deadband_us: f32, stall_torque: f32, lag_s: f32) -> Calibration {
    let mut cal = Calibration::LEGEND;
    for j in cal.joints.iter_mut() {
        j.holding = Some(Holding {
            compliance,
            deadband_us,
            stall_torque,
            lag_s,
        });
    }
    cal
}

/// No joint asked to move.
fn at_rest() -> Joints<f64> {
    Joints::zeros()
}

fn sag_of(cal: &Calibration, model: &GravityModel) -> Sag<f64> {
    Sag::new(Gravity::new(model).unwrap(), &Servos::new(cal).unwrap())
}

#[test]
fn a_loaded_servo_is_sent_its_target_less_half_its_band_and_its_load_over_its_stiffness() {
    let cal = holding(2e-4, 1.0, 2.4);
    let sag = sag_of(&cal, &GravityModel::LYNX);
    let robot = Robot::<f64>::lynx();
    let q = Joints::<f64>::zeros();
    let tau = torques::<f64>(&GravityModel::LYNX, &q);
    let sent = sag.command(&robot, &q, &at_rest());
    for i in 1..3 {
        let band = 0.5 * f64::from(cal.joints[i].deg_per_us).to_radians();
        let expected = -(tau[i] * 2e-4 + band);
        assert!(tau[i] > f64::from(BAND_TORQUE));
        assert!(
            (sent[i] - expected).abs() < 1e-7,
            "joint {}: {} vs {expected}",
            i + 1,
            sent[i]
        );
    }
    // No load on the base and the roll: sent as asked.
    assert_eq!((sent[0], sent[4]), (0.0, 0.0));
}

#[test]
fn a_servo_without_holding_figures_is_not_compensated() {
    let sag = sag_of(&Calibration::LEGEND, &GravityModel::LYNX);
    let q = Joints::from_fn(|i, _| 0.1 * i as f64);
    assert_eq!(sag.command(&Robot::lynx(), &q, &q), q);
}

#[test]
fn the_band_share_grows_with_the_load_up_to_the_band_torque() {
    // Near a joint's unloaded pose the band's side is uncertain: under BAND_TORQUE only
    // that share of the band is taken, so the command does not jump a band at the crossing.
    let cal = holding(0.0, 1.0, 2.4);
    let sag = sag_of(&cal, &GravityModel::LYNX);
    let robot = Robot::<f64>::lynx();
    let band = 0.5 * f64::from(cal.joints[3].deg_per_us).to_radians();
    let mut seed = 3u64;
    for _ in 0..500 {
        let q = random_q(&mut seed);
        let tau = torques::<f64>(&GravityModel::LYNX, &q)[3];
        let share = (tau / f64::from(BAND_TORQUE)).clamp(-1.0, 1.0);
        let s = sag.sag(&robot, &q, &at_rest())[3];
        assert!(
            (s - share * band).abs() < 1e-9,
            "tau {tau}: sag {s}, band {band}"
        );
    }
}

#[test]
fn a_moving_servo_rests_on_the_side_of_its_net_torque_the_load_less_its_damping() {
    // Lag 2 ms at 2e-4 rad/N m: the motor gives 10 N m per rad/s it is asked. A joint asked
    // to move with its load faster than the load over that damping runs behind its pulse,
    // the band on the motion's side; slower, or against the load, on the load's side.
    let cal = lagging(2e-4, 8.0, 2.4, 0.002);
    let sag = sag_of(&cal, &GravityModel::LYNX);
    let robot = Robot::<f64>::lynx();
    let damping = 0.002 / 2e-4;
    let mut seed = 5u64;
    for _ in 0..500 {
        let q = random_q(&mut seed);
        let qdot = Joints::from_fn(|_, _| 2.0 * lcg(&mut seed) - 1.0);
        let tau = torques::<f64>(&GravityModel::LYNX, &q);
        let s = sag.sag(&robot, &q, &qdot);
        for i in 0..5 {
            let band = 0.5 * 8.0 * f64::from(cal.joints[i].deg_per_us).to_radians();
            let net = tau[i] - damping * qdot[i];
            let share = (net / f64::from(BAND_TORQUE)).clamp(-1.0, 1.0);
            let expected = tau[i] * 2e-4 + share * band;
            // 1e-6 rad: the damping is the lag over the compliance in f32.
            assert!(
                (s[i] - expected).abs() < 1e-6,
                "joint {}: tau {}, qdot {}: sag {} vs {expected}",
                i + 1,
                tau[i],
                qdot[i],
                s[i]
            );
        }
    }
    // Without a lag the motion does not count: the load's side alone, as at rest.
    let still = sag_of(&holding(2e-4, 8.0, 2.4), &GravityModel::LYNX);
    let q = random_q(&mut seed);
    let fast = Joints::from_fn(|_, _| 3.0);
    assert_eq!(
        still.sag(&robot, &q, &fast),
        still.sag(&robot, &q, &at_rest())
    );
}

#[test]
fn a_payload_beyond_a_servos_stall_torque_is_named_with_its_joint_and_torque() {
    let cal = Calibration::LEGEND;
    let mut cal = cal;
    for (j, stall) in cal.joints.iter_mut().zip([0.59, 2.4, 1.3, 0.94, 0.47]) {
        j.holding = Some(Holding {
            compliance: 2e-4,
            deadband_us: 1.0,
            stall_torque: stall,
            lag_s: 0.002,
        });
    }
    let robot = Robot::<f64>::lynx();
    // Stretched level forward: the shoulder carries about 1.1 N m of arm.
    let q = Joints::from_column_slice(&[0.0, 1.2, -1.2, 0.0, 0.0]);
    assert_eq!(sag_of(&cal, &GravityModel::LYNX).overload(&robot, &q), None);
    let heavy = sag_of(&cal, &GravityModel::LYNX.with_payload(0.5));
    let o = heavy
        .overload(&robot, &q)
        .expect("0.5 kg at 0.35 m is over the shoulder's 2.4 N m");
    assert_eq!(o.joint, 1);
    assert!(o.torque > 2.4 && (o.limit - 2.4).abs() < 1e-6, "{o:?}");
}

#[test]
fn bad_gravity_models_are_refused_naming_the_field_the_value_and_the_limit() {
    let mut m = GravityModel::LYNX;
    m.hand.mass = 6.0;
    let e = Configuration {
        gravity: Some(m),
        ..Configuration::default()
    }
    .validate()
    .unwrap_err();
    assert_eq!(
        (e.field, e.index, e.value, e.rule, e.limit),
        (Field::Mass, Some(2), 6.0, Rule::AtMost, 5.0)
    );
    let e = Gravity::<f32>::new(&GravityModel::LYNX.with_payload(-0.1)).unwrap_err();
    assert_eq!(e.to_string(), "gravity.payload = -0.1 is outside [0, 5]");
    let mut m = GravityModel::LYNX;
    m.forearm.along = f32::NAN;
    let e = Gravity::<f32>::new(&m).unwrap_err();
    assert!(
        e.to_string().starts_with("gravity.forearm.along = NaN"),
        "{e}"
    );
}

#[test]
fn bad_holding_figures_are_refused_naming_the_servo_the_field_and_the_limits() {
    let e = Servos::new(&holding(0.5, 1.0, 2.4)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "calibration of joint 1 (channel 0): field `holding.compliance` = 0.5 is outside 0..=0.1"
    );
    let e = Servos::new(&holding(2e-4, -1.0, 2.4)).unwrap_err();
    assert!(e.to_string().contains("`holding.deadband_us` = -1"), "{e}");
    let e = Servos::new(&lagging(2e-4, 1.0, 2.4, 0.2)).unwrap_err();
    assert!(
        e.to_string()
            .contains("`holding.lag_s` = 0.2 is outside 0..=0.1"),
        "{e}"
    );
    let e = Servos::new(&holding(2e-4, 1.0, 0.0)).unwrap_err();
    assert!(
        e.to_string()
            .contains("`holding.stall_torque` = 0 is outside 0.01..=50"),
        "{e}"
    );
    let wire = lynx_firmware::link::InvalidField::from(e);
    assert_eq!((wire.field, wire.index), (Field::StallTorque, Some(0)));
    let _ = CalibrationField::StallTorque;
}

#[test]
fn the_heaviest_accepted_model_stays_inside_fixed_points_range() {
    // Every mass at 5 kg, every centre 1 m out: the largest torques the checks accept. In
    // debug the fixed type panics on overflow, so this passing says none happened.
    let far = Segment {
        mass: 5.0,
        along: 1.0,
        offset: 1.0,
    };
    let model = GravityModel {
        upper_arm: far,
        forearm: far,
        hand: far,
        payload: 5.0,
    };
    // The softest servo, and the stiffest, whose damping is the cap, both at the longest lag.
    for cal in [lagging(0.1, 50.0, 50.0, 0.1), lagging(0.0, 50.0, 50.0, 0.1)] {
        let sag = Sag::<Fixed>::new(Gravity::new(&model).unwrap(), &Servos::new(&cal).unwrap());
        let robot = Robot::<Fixed>::lynx();
        let mut seed = 11u64;
        for _ in 0..500 {
            let q = random_q(&mut seed);
            let qf = Joints::from_fn(|i, _| from_f64::<Fixed>(q[i]));
            // Every joint at 20 rad/s, twice the fastest servo's speed, either way.
            let qdot =
                Joints::from_fn(|i, _| from_f64::<Fixed>(if i % 2 == 0 { 20.0 } else { -20.0 }));
            let _ = sag.command(&robot, &qf, &qdot);
            let _ = sag.command(&robot, &qf, &(-qdot));
            let _ = sag.overload(&robot, &qf);
        }
    }
}
