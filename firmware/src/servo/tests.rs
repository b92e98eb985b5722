//! Tests of the servo wire: calibration checks, conversions, encoder.

use super::*;
use crate::robot::RobotDescription;
use crate::scalar::{Fixed, from_f64, to_f64};
use proptest::prelude::*;
use std::string::ToString;

fn encode(cmd: Command<'_>) -> heapless::String<512> {
    let mut buf = [0u8; 512];
    let n = cmd.encode(&mut buf).unwrap();
    let mut s = heapless::String::new();
    s.push_str(core::str::from_utf8(&buf[..n]).unwrap())
        .unwrap();
    s
}

fn ch(n: u8) -> Channel {
    Channel::new(n).unwrap()
}

#[test]
fn calibration_survives_postcard_round_trip() {
    let mut buf = [0u8; 128];
    let bytes = postcard::to_slice(&Calibration::LEGEND, &mut buf).unwrap();
    let back: Calibration = postcard::from_bytes(bytes).unwrap();
    assert_eq!(back, Calibration::LEGEND);
}

#[test]
fn legend_calibration_validates() {
    let s = Servos::new(&Calibration::LEGEND).unwrap();
    assert_eq!(s, Servos::legend());
    let chans: [u8; 5] = core::array::from_fn(|i| s.joints()[i].channel().number());
    assert_eq!(chans, [0, 1, 2, 3, 4]);
    assert_eq!(s.gripper().channel().number(), 5);
}

#[test]
fn zero_pose_encodes_the_legend_offsets() {
    let s = Servos::legend();
    let m = s
        .arm_move(
            &Joints::<f64>::zeros(),
            None,
            Some(GripperTarget {
                opening: 0.0,
                speed: None,
            }),
        )
        .unwrap();
    let cmd = Command::Move {
        moves: m.as_slice(),
        time_ms: Some(20),
    };
    assert_eq!(
        encode(cmd).as_str(),
        "#0P1380#1P1480#2P1500#3P1450#4P1420#5P1900T20\r"
    );
    assert_eq!(cmd.encoded_len().unwrap(), 46);
}

#[test]
fn nonzero_pose_with_speeds_encodes_hand_worked_pulses() {
    // pulse = zero + degrees(q) / ratio, rounded:
    //   q1 =  0.5 rad:  28.648 deg / 0.102 = +280.86 -> 1660.86 -> 1661
    //   q2 = -0.3 rad: -17.189 deg / 0.105 = -163.70 -> 1316.30 -> 1316
    //   q3 =  1.0 rad:  57.296 deg / 0.109 = +525.65 -> 2025.65 -> 2026
    //   q4 = -1.0 rad: -57.296 deg / 0.095 = -603.11 ->  846.89 ->  847
    //   q5 =  1.5 rad:  85.944 deg / 0.102 = +842.58 -> 2262.58 -> 2263 (= max_us)
    //   gripper 10 mm / -0.028 = -357.14 -> 1542.86 -> 1543
    // S = degrees(qdot) / ratio: 1 rad/s -> 561.7 -> 562; 0.2 -> 109.1 -> 109;
    //   2 -> 1051.3 -> 1051; 5 -> 3015.6 -> 3016; 0.001 -> 0.56 -> 1 (the least S).
    //   gripper 0.1 m/s = 100 mm/s / 0.028 = 3571.4 -> 3571
    let s = Servos::legend();
    let q = Joints::<f64>::new(0.5, -0.3, 1.0, -1.0, 1.5);
    let qd = Joints::<f64>::new(1.0, -0.2, 2.0, 5.0, 0.001);
    let g = GripperTarget {
        opening: 0.010,
        speed: Some(0.1),
    };
    let m = s.arm_move(&q, Some(&qd), Some(g)).unwrap();
    assert_eq!(
        encode(Command::Move {
            moves: m.as_slice(),
            time_ms: None
        })
        .as_str(),
        "#0P1661S562#1P1316S109#2P2026S1051#3P847S3016#4P2263S1#5P1543S3571\r"
    );
    // Without the gripper the group has the five joints only.
    let m = s.arm_move(&q, None, None).unwrap();
    assert_eq!(
        encode(Command::Move {
            moves: m.as_slice(),
            time_ms: Some(65535)
        })
        .as_str(),
        "#0P1661#1P1316#2P2026#3P847#4P2263T65535\r"
    );
}

#[test]
fn fixed_point_angles_give_the_f64_pulses() {
    let s = Servos::legend();
    for (j, servo) in s.joints().iter().enumerate() {
        for a in [-1.2, -0.3, 0.0, 0.7, 1.3] {
            let fx: Fixed = from_f64(a);
            assert_eq!(
                servo.angle_to_pulse(fx).unwrap(),
                servo.angle_to_pulse(a).unwrap(),
                "joint {} angle {a}",
                j + 1
            );
        }
    }
}

#[test]
fn fixed_point_pulses_are_the_nearest_microsecond_in_integer_arithmetic() {
    // The reference in f64 from the calibration itself, not from the conversion under test.
    let s = Servos::legend();
    for (servo, cal) in s.joints().iter().zip(Calibration::LEGEND.joints.iter()) {
        let (mut ties, mut clamped) = (0, 0);
        for k in -20_000..=20_000 {
            let a = f64::from(k) * 2e-4;
            let fx: Fixed = from_f64(a);
            let exact_angle = to_f64(fx);
            let us = f64::from(cal.zero_us)
                + f64::from(cal.direction) * exact_angle.to_degrees() / f64::from(cal.deg_per_us);
            let c = us.clamp(f64::from(cal.min_us), f64::from(cal.max_us));
            if c != us {
                clamped += 1;
            }
            if (c.fract() - 0.5).abs() < 1e-3 {
                ties += 1;
                continue;
            }
            let got = servo.angle_to_pulse(fx).unwrap().us();
            assert_eq!(
                f64::from(got),
                c.round(),
                "channel {} angle {a}",
                cal.channel
            );
        }
        assert!(ties < 200, "{ties} near-ties");
        assert!(clamped > 0, "the sweep reaches the pulse limits");
    }
}

#[test]
fn legend_pulse_limits_cover_the_reachable_joint_limits() {
    let s = Servos::legend();
    let d = RobotDescription::LYNX;
    for (j, servo) in s.joints().iter().enumerate() {
        let c = servo.calibration();
        for limit in [d.lower[j], d.upper[j]] {
            let raw = c.zero_us + limit.to_degrees() / c.deg_per_us;
            let p = servo.angle_to_pulse(limit).unwrap().us();
            if (500.0..=2500.0).contains(&raw) {
                assert_eq!(p, libm::roundf(raw) as u16, "joint {} limit {limit}", j + 1);
            } else {
                assert_eq!(p, 500, "joint {} limit {limit}", j + 1);
            }
        }
    }
    // The two lower limits 500 us cannot reach: -90.25 deg and -93.84 deg.
    let (lo4, _) = s.joints()[3].reach::<f64>();
    let (lo5, hi5) = s.joints()[4].reach::<f64>();
    assert!((lo4 - (-90.25f64).to_radians()).abs() < 1e-5, "{lo4}");
    assert!((lo5 - (-93.84f64).to_radians()).abs() < 1e-5, "{lo5}");
    assert!(hi5 >= 1.5 && hi5 < 1.5 + 0.102f64.to_radians(), "{hi5}");
    let g = s.gripper();
    assert_eq!(g.opening_to_pulse(-0.015).unwrap().us(), 2436);
    assert_eq!(g.opening_to_pulse(0.030).unwrap().us(), 829);
}

#[test]
fn angle_pulse_angle_round_trips_within_half_a_microsecond() {
    let s = Servos::legend();
    for servo in s.joints() {
        let half_us = 0.5 * f64::from(servo.calibration().deg_per_us).to_radians();
        let (lo, hi) = servo.reach::<f64>();
        for k in 0..=1000 {
            let a = lo + (hi - lo) * f64::from(k) / 1000.0;
            let p = servo.angle_to_pulse(a).unwrap();
            let back: f64 = servo.pulse_to_angle(p.us());
            assert!(
                (back - a).abs() <= half_us + 1e-6,
                "{a} -> {} -> {back}",
                p.us()
            );
        }
    }
    let g = s.gripper();
    for k in 0..=100 {
        let o = -0.015 + 0.045 * f64::from(k) / 100.0;
        let back: f64 = g.pulse_to_opening(g.opening_to_pulse(o).unwrap().us());
        assert!((back - o).abs() <= 0.5 * 0.028e-3 + 1e-8, "{o} -> {back}");
    }
}

#[test]
fn non_finite_inputs_clamp_or_are_refused() {
    let s = Servos::legend();
    let j = &s.joints()[1];
    assert_eq!(j.angle_to_pulse(f64::INFINITY).unwrap().us(), 2244);
    assert_eq!(j.angle_to_pulse(f32::NEG_INFINITY).unwrap().us(), 825);
    assert_eq!(j.angle_to_pulse(1e300f64).unwrap().us(), 2244);
    assert_eq!(
        j.angle_to_pulse(f64::NAN),
        Err(ConvertError::NotANumber {
            channel: 1,
            quantity: "angle"
        })
    );
    assert!(j.speed(f32::NAN).is_err());
    assert_eq!(j.speed(f64::INFINITY).unwrap().us_per_s(), 65535);
    assert_eq!(j.speed(0.0f64).unwrap().us_per_s(), 1);
    assert!(s.gripper().opening_to_pulse(f64::NAN).is_err());
    let mut q = Joints::<f64>::zeros();
    q[4] = f64::NAN;
    assert_eq!(
        s.arm_move(&q, None, None),
        Err(ConvertError::NotANumber {
            channel: 4,
            quantity: "angle"
        })
    );
    let e = j.angle_to_pulse(f64::NAN).unwrap_err();
    assert!(e.to_string().contains("channel 1"), "{e}");
}

#[test]
fn reversed_direction_mirrors_the_pulse_about_zero() {
    let mut c = Calibration::LEGEND.joints[2];
    c.direction = -1;
    let rev = JointServo::new("joint 3", &c).unwrap();
    let fwd = JointServo::new("joint 3", &Calibration::LEGEND.joints[2]).unwrap();
    for a in [-1.0f64, -0.2, 0.4, 1.1] {
        let pf = i32::from(fwd.angle_to_pulse(a).unwrap().us());
        let pr = i32::from(rev.angle_to_pulse(-a).unwrap().us());
        assert_eq!(pf, pr);
        let back: f64 = rev.pulse_to_angle(rev.angle_to_pulse(a).unwrap().us());
        assert!((back - a).abs() < 1e-3);
    }
}

#[test]
fn clamp_us_and_query_replies_stay_in_range() {
    let s = Servos::legend();
    let j = &s.joints()[0];
    assert_eq!(j.clamp_us(0).us(), 593);
    assert_eq!(j.clamp_us(u16::MAX).us(), 2167);
    assert_eq!(j.clamp_us(1500).us(), 1500);
    assert_eq!(query_reply_us(150), 1500);
    assert_eq!(query_reply_us(255), 2550);
    assert_eq!(j.home().us(), 1380);
}

fn bad(cal: Calibration) -> CalibrationError {
    Servos::new(&cal).unwrap_err()
}

#[test]
fn invalid_calibrations_name_servo_field_value_and_limit() {
    let mut c = Calibration::LEGEND;
    c.joints[2].channel = 40;
    let e = bad(c);
    assert_eq!(
        e,
        CalibrationError::ChannelOutOfRange {
            servo: "joint 3",
            value: 40,
            limit: 31
        }
    );
    assert!(e.to_string().contains("joint 3") && e.to_string().contains("40"));

    let mut c = Calibration::LEGEND;
    c.gripper.channel = 1;
    assert_eq!(
        bad(c),
        CalibrationError::DuplicateChannel {
            servo: "gripper",
            other: "joint 2",
            channel: 1
        }
    );

    let mut c = Calibration::LEGEND;
    c.joints[0].deg_per_us = 1.8; // a slip: us per degree would be ~10
    let e = bad(c);
    assert!(matches!(
        e,
        CalibrationError::OutOfRange {
            field: CalibrationField::DegPerUs,
            channel: 0,
            measured: Measured::Value,
            ..
        }
    ));
    let msg = e.to_string();
    assert!(msg.contains("deg_per_us") && msg.contains("1.8") && msg.contains("0.01..=1"));

    let mut c = Calibration::LEGEND;
    c.joints[0].deg_per_us = -0.102;
    let e = bad(c);
    assert!(matches!(e, CalibrationError::OutOfRange { .. }));
    assert!(e.to_string().contains("-0.102 is outside 0.01..=1"));

    let mut c = Calibration::LEGEND;
    c.joints[3].direction = 0;
    assert_eq!(
        bad(c),
        CalibrationError::BadDirection {
            servo: "joint 4",
            channel: 3,
            value: 0
        }
    );

    let mut c = Calibration::LEGEND;
    c.joints[4].max_us = 2600;
    let e = bad(c);
    assert_eq!(
        e,
        CalibrationError::PulseLimitOutOfRange {
            servo: "joint 5",
            channel: 4,
            field: CalibrationField::MaxUs,
            value: 2600,
            min: 500,
            max: 2500
        }
    );
    assert!(e.to_string().contains("2600 us") && e.to_string().contains("500..=2500"));

    let mut c = Calibration::LEGEND;
    c.joints[1].min_us = 2244;
    assert!(matches!(
        bad(c),
        CalibrationError::EmptyPulseRange {
            min: 2244,
            max: 2244,
            ..
        }
    ));

    let mut c = Calibration::LEGEND;
    c.gripper.zero_us = 2450.0;
    assert!(matches!(
        bad(c),
        CalibrationError::ZeroOutsideRange {
            servo: "gripper",
            min: 828,
            max: 2436,
            ..
        }
    ));

    let mut c = Calibration::LEGEND;
    c.gripper.mm_per_us = f32::NAN;
    assert_eq!(
        bad(c),
        CalibrationError::NotFinite {
            servo: "gripper",
            channel: 5,
            field: CalibrationField::MmPerUs
        }
    );

    let mut c = Calibration::LEGEND;
    c.gripper.mm_per_us = 0.0;
    assert!(matches!(
        bad(c),
        CalibrationError::OutOfRange {
            measured: Measured::Magnitude,
            ..
        }
    ));
    // The gripper's sign says which way the fingers open: a negative ratio in range is fine.
    let mut c = Calibration::LEGEND;
    c.gripper.mm_per_us = -c.gripper.mm_per_us;
    assert!(Servos::new(&c).is_ok());
    c.gripper.mm_per_us = -1.5;
    assert!(
        bad(c)
            .to_string()
            .contains("-1.5 has a magnitude outside 0.001..=1")
    );
}

#[test]
fn stop_limp_and_queries_encode_as_the_manual_writes_them() {
    assert_eq!(encode(Command::Stop(ch(7))).as_str(), "STOP 7\r");
    assert_eq!(encode(Command::QueryMoving).as_str(), "Q\r");
    assert_eq!(encode(Command::QueryPulse(ch(31))).as_str(), "QP31\r");
    assert_eq!(
        encode(Command::Limp(Limp::Channel(ch(3)))).as_str(),
        "#3P0\r"
    );
    assert_eq!(
        encode(Command::Limp(Limp::Channels(&[ch(0), ch(5), ch(12)]))).as_str(),
        "#0P0#5P0#12P0\r"
    );
    let all = encode(Command::Limp(Limp::All));
    assert_eq!(all.len(), 151);
    assert!(all.starts_with("#0P0#1P0#2P0"));
    assert!(all.ends_with("#30P0#31P0\r"));
    assert_eq!(all.matches("P0").count(), 32);
    assert!(Channel::new(32).is_err());
    assert_eq!(
        Channel::new(32).unwrap_err().to_string(),
        "servo channel 32 is beyond the SSC-32's highest channel 31"
    );
}

#[test]
fn full_buffer_leaves_it_untouched() {
    let s = Servos::legend();
    let m = s.arm_move(&Joints::<f32>::zeros(), None, None).unwrap();
    let cmd = Command::Move {
        moves: m.as_slice(),
        time_ms: Some(20),
    };
    let need = cmd.encoded_len().unwrap();
    assert_eq!(need, "#0P1380#1P1480#2P1500#3P1450#4P1420T20\r".len());
    let mut buf = [b'x'; 64];
    assert_eq!(
        cmd.encode(&mut buf[..need - 1]),
        Err(EncodeError::BufferFull {
            needed: need,
            capacity: need - 1
        })
    );
    assert!(buf.iter().all(|&b| b == b'x'));
    assert_eq!(cmd.encode(&mut buf[..need]), Ok(need));

    let mut v: heapless::Vec<u8, 40> = heapless::Vec::new();
    v.extend_from_slice(b"Q\r").unwrap();
    assert_eq!(
        cmd.append_to(&mut v),
        Err(EncodeError::BufferFull {
            needed: need,
            capacity: 38
        })
    );
    assert_eq!(v.as_slice(), b"Q\r");
    let mut v: heapless::Vec<u8, 64> = heapless::Vec::new();
    v.extend_from_slice(b"Q\r").unwrap();
    assert_eq!(cmd.append_to(&mut v), Ok(need));
    assert_eq!(&v[..], b"Q\r#0P1380#1P1480#2P1500#3P1450#4P1420T20\r");
}

#[test]
fn empty_or_repeated_groups_are_refused() {
    assert_eq!(
        Command::Move {
            moves: &[],
            time_ms: Some(20)
        }
        .encoded_len(),
        Err(EncodeError::EmptyGroup)
    );
    assert_eq!(
        Command::Limp(Limp::Channels(&[])).encoded_len(),
        Err(EncodeError::EmptyGroup)
    );
    let j = Servos::legend().joints()[0];
    let mv = ChannelMove {
        pulse: j.home(),
        speed: None,
    };
    let mut buf = [0u8; 32];
    assert_eq!(
        Command::Move {
            moves: &[mv, mv],
            time_ms: None
        }
        .encode(&mut buf),
        Err(EncodeError::DuplicateChannel { channel: 0 })
    );
    assert_eq!(
        Command::Limp(Limp::Channels(&[ch(2), ch(9), ch(2)])).encoded_len(),
        Err(EncodeError::DuplicateChannel { channel: 2 })
    );
}

#[test]
fn longest_group_fits_its_reported_length() {
    // 32 channels at 4-5 digit values: "#31P2500S65535" and a T65535.
    let j = JointServo::new(
        "joint 1",
        &JointChannel {
            channel: 31,
            zero_us: 1500.0,
            deg_per_us: 0.01,
            direction: 1,
            min_us: 500,
            max_us: 2500,
            holding: None,
        },
    )
    .unwrap();
    let mv = ChannelMove {
        pulse: j.angle_to_pulse(10.0f64).unwrap(),
        speed: Some(j.speed(f64::MAX).unwrap()),
    };
    let s = encode(Command::Move {
        moves: &[mv],
        time_ms: Some(65535),
    });
    assert_eq!(s.as_str(), "#31P2500S65535T65535\r");
    let widest = Command::Move {
        moves: &[mv],
        time_ms: Some(65535),
    };
    assert_eq!(widest.max_len(), s.len());
    let ch = Channel::new(31).unwrap();
    for cmd in [
        Command::Stop(ch),
        Command::Limp(Limp::Channel(ch)),
        Command::Limp(Limp::Channels(&[ch, Channel::new(30).unwrap()])),
        Command::Limp(Limp::All),
        Command::QueryMoving,
        Command::QueryPulse(ch),
    ] {
        assert!(cmd.max_len() >= cmd.encoded_len().unwrap(), "{cmd:?}");
        // At exactly the bound, the one-pass path writes what the counted path does.
        let mut at_bound = [0u8; 200];
        let n = cmd.encode(&mut at_bound[..cmd.max_len()]).unwrap();
        assert_eq!(n, cmd.encoded_len().unwrap());
        assert_eq!(&at_bound[..n], encode(cmd).as_bytes());
    }
}

#[test]
fn numbers_of_every_width_are_written_in_plain_decimal() {
    let pulse = Servos::legend().joints()[0].clamp_us(1500);
    for t in [0u16, 1, 9, 10, 99, 100, 999, 1000, 9999, 10000, 65535] {
        let moves = [ChannelMove { pulse, speed: None }];
        let cmd = Command::Move {
            moves: &moves,
            time_ms: Some(t),
        };
        let expected = std::format!("#0P1500T{t}\r");
        assert_eq!(encode(cmd).as_str(), expected);
        assert_eq!(cmd.encoded_len().unwrap(), expected.len());
        let mut out: heapless::Vec<u8, 32> = heapless::Vec::new();
        out.push(b'!').unwrap();
        assert_eq!(cmd.append_to(&mut out).unwrap(), expected.len());
        assert_eq!(&out[1..], expected.as_bytes());
    }
}

/// Pulse limits inside 500..=2500 and a zero pulse between them: mostly valid, with a
/// share of bad channels, ratios and directions that validation must refuse.
fn pulse_range() -> impl Strategy<Value = (u16, u16, f32)> {
    (500u16..2500)
        .prop_flat_map(|min| (Just(min), (min + 1)..=2500))
        .prop_flat_map(|(min, max)| (Just(min), Just(max), f32::from(min)..=f32::from(max)))
}

fn joint_channel() -> impl Strategy<Value = JointChannel> {
    (
        0u8..36,
        pulse_range(),
        0.008f32..1.1,
        prop_oneof![4 => Just(1i8), 4 => Just(-1i8), 1 => Just(0i8)],
    )
        .prop_map(
            |(channel, (min_us, max_us, zero_us), deg_per_us, direction)| JointChannel {
                channel,
                zero_us,
                deg_per_us,
                direction,
                min_us,
                max_us,
                holding: None,
            },
        )
}

/// The pulse `roundf` gives after clamping with `max` / `min`: the reference for the
/// comparisons and truncation the encoder uses instead.
fn clamp_round_by_libm(us: f32, min: u16, max: u16) -> u16 {
    libm::roundf(us.max(f32::from(min)).min(f32::from(max))) as u16
}

#[test]
fn clamped_pulses_round_halves_up_as_roundf_does() {
    // Just under a half (0.49999997 + 0.5 rounds to 1.0 in f32), halves, the ends of the
    // u16 range, and what is not a number.
    let below_half = f32::from_bits(0.5f32.to_bits() - 1);
    for us in [
        below_half,
        0.5,
        1.5,
        2.5,
        1499.5,
        1499.4999,
        f32::from_bits(1500.5f32.to_bits() - 1),
        65534.5,
        65535.0,
        -0.4,
        -0.0,
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ] {
        for (min, max) in [(0, u16::MAX), (500, 2500), (1500, 1500)] {
            assert_eq!(
                conversion::clamp_round(us, min, max),
                clamp_round_by_libm(us, min, max),
                "{us} in {min}..={max}"
            );
        }
    }
}

proptest! {
    #[test]
    fn clamped_pulses_are_those_of_roundf(
        us in proptest::num::f32::ANY,
        a in any::<u16>(),
        b in any::<u16>(),
        near in (0u16..=u16::MAX, -1.0f32..1.0),
    ) {
        let (min, max) = (a.min(b), a.max(b));
        let near = f32::from(near.0) + near.1;
        for x in [us, near] {
            prop_assert_eq!(conversion::clamp_round(x, min, max), clamp_round_by_libm(x, min, max));
        }
    }
}

proptest! {
    #[test]
    fn no_input_leaves_a_validated_channels_range(
        cal in joint_channel(),
        a64 in proptest::num::f64::ANY,
        a32 in proptest::num::f32::ANY,
    ) {
        let servo = JointServo::new("joint 1", &cal);
        prop_assume!(servo.is_ok());
        let servo = servo.unwrap();
        for r in [servo.angle_to_pulse(a64), servo.angle_to_pulse(a32)] {
            match r {
                Ok(p) => {
                    prop_assert!(p.us() >= cal.min_us && p.us() <= cal.max_us, "{}", p.us());
                    prop_assert_eq!(p.channel().number(), cal.channel);
                }
                Err(_) => prop_assert!(a64.is_nan() || a32.is_nan()),
            }
        }
        // Any angle the fixed type holds (+-1024).
        let fx: Fixed = from_f64(if a64.is_finite() { a64.clamp(-1023.0, 1023.0) } else { 0.0 });
        let p = servo.angle_to_pulse(fx).unwrap();
        prop_assert!(p.us() >= cal.min_us && p.us() <= cal.max_us);
        if let Ok(s) = servo.speed(a64) {
            prop_assert!(s.us_per_s() >= 1);
        }
    }

    #[test]
    fn no_opening_leaves_the_gripper_range(
        (min_us, max_us, zero_us) in pulse_range(),
        mm_per_us in prop_oneof![-1.1f32..-0.0008, 0.0008f32..1.1],
        o in proptest::num::f64::ANY,
    ) {
        let cal = GripperChannel { channel: 5, zero_us, mm_per_us, min_us, max_us };
        let g = GripperServo::new(&cal);
        prop_assume!(g.is_ok());
        match g.unwrap().opening_to_pulse(o) {
            Ok(p) => prop_assert!(p.us() >= cal.min_us && p.us() <= cal.max_us),
            Err(_) => prop_assert!(o.is_nan()),
        }
    }
}
