use std::format;
use std::string::ToString;
use std::vec;
use std::vec::Vec;

use heapless::Vec as HVec;

use super::*;
use crate::gravity::GravityModel;
use crate::motion::{
    CartesianWaypoint, JointWaypoint, MAX_WAYPOINTS, MotionSpec, Orientation, Pitch, Roll,
    TimeScaling,
};
use crate::robot::RobotDescription;
use crate::servo::{Calibration, Servos};

fn motions() -> Vec<MotionSpec> {
    let orientation = Orientation {
        pitch: Pitch::Sine {
            offset: 0.1,
            amplitude: core::f32::consts::FRAC_PI_8,
            omega: 2.0,
        },
        roll: Roll::Linear {
            start: 0.0,
            rate: 5.0,
        },
    };
    vec![
        MotionSpec::Line {
            start: [0.25, 0.1, 0.2],
            end: [0.25, 0.0, 0.1],
            duration: 1.0,
            orientation: Orientation::LEVEL,
        },
        MotionSpec::Circle {
            center: [0.2, 0.0, 0.2],
            radius: 0.05,
            u: [0.0, 0.0, 1.0],
            v: [0.0, 1.0, 0.0],
            omega: 2.0,
            phase: 0.0,
            duration: core::f32::consts::PI,
            orientation,
        },
        MotionSpec::Circle {
            center: [0.2, 0.0, 0.2],
            radius: 0.05,
            u: [0.0, 0.0, 1.0],
            v: [0.0, 1.0, 0.0],
            omega: 2.0,
            phase: 0.5,
            duration: 1.0,
            orientation: Orientation {
                pitch: Pitch::MaxWorkspace,
                roll: Roll::Sine {
                    offset: 0.0,
                    amplitude: 0.2,
                    omega: 1.0,
                },
            },
        },
        MotionSpec::JointVelocity {
            qdot: [0.1, -0.2, 0.3, -0.4, 0.5],
            max_duration: 2.0,
        },
        MotionSpec::JointWaypoints {
            points: HVec::from_slice(&[
                JointWaypoint {
                    q: [0.0; 5],
                    duration: 0.0,
                },
                JointWaypoint {
                    q: [0.5, 0.2, -0.3, 0.1, 1.0],
                    duration: 1.5,
                },
            ])
            .unwrap(),
            scaling: TimeScaling::Quintic,
        },
        MotionSpec::CartesianWaypoints {
            points: HVec::from_slice(&[CartesianWaypoint {
                position: [0.2, 0.0, 0.2],
                pitch: 0.0,
                roll: 0.0,
                duration: 0.0,
            }])
            .unwrap(),
            scaling: TimeScaling::Trapezoidal,
        },
        MotionSpec::CartesianWaypoints {
            points: HVec::new(),
            scaling: TimeScaling::Step,
        },
    ]
}

fn preflight_failure() -> PreflightFailure {
    PreflightFailure {
        check: Check::JointLimit,
        t: 0.3,
        joint: Some(4),
        point: Some([0.1, 0.2, 0.3]),
        value: 1.52,
        limit: 1.5,
    }
}

fn faults() -> Vec<Fault> {
    vec![
        Fault::Watchdog { missed_ticks: 6 },
        Fault::NonFinite {
            field: Field::Feedback,
        },
        Fault::EmergencyStop,
        Fault::Tracking {
            joint: 1,
            error: 0.2,
            limit: 0.1,
        },
        Fault::JointLimit {
            joint: 4,
            value: 1.6,
            limit: 1.5,
        },
        Fault::SpeedLimit {
            joint: 0,
            value: 2.5,
            limit: 2.0,
        },
        Fault::Singularity {
            conditioning: 0.001,
            limit: 0.01,
        },
        Fault::KeepOut {
            point: [0.2, 0.0, -0.01],
            clearance: -0.01,
        },
        Fault::TickOrder {
            expected: 11,
            received: 9,
        },
    ]
}

fn requests() -> Vec<Request> {
    let mut all = vec![Request::Hello {
        protocol: PROTOCOL_VERSION,
    }];
    for motion in motions() {
        all.push(Request::Load {
            motion,
            options: LoadOptions::default(),
        });
    }
    all.push(Request::Load {
        motion: motions().remove(0),
        options: LoadOptions {
            tracker: Tracker::ResolvedRate {
                k_position: 5.0,
                k_orientation: 2.0,
            },
            limit_margin: 0.05,
            speed_scale: 0.5,
            gripper: 0.01,
            lead: 0.03,
            may_slow_down: true,
        },
    });
    all.extend([
        Request::Start,
        Request::Stop,
        Request::Hold,
        Request::Resume,
        Request::Home,
        Request::EmergencyStop,
        Request::ClearFault,
        Request::Tick {
            seq: 7,
            feedback: None,
        },
        Request::Tick {
            seq: u32::MAX,
            feedback: Some([0.1, 0.2, 0.3, 0.4, 0.5]),
        },
        Request::Configure(Configuration::default()),
        Request::Configure(Configuration {
            control_period_us: 10_000,
            watchdog_ticks: 3,
            keep_out: KeepOut {
                floor_z: Some(-0.05),
                boxes: HVec::from_slice(&[Aabb {
                    min: [0.1, -0.1, 0.0],
                    max: [0.2, 0.1, 0.1],
                }])
                .unwrap(),
            },
            gravity: None,
        }),
        Request::Query(QueryKind::Status),
        Request::Query(QueryKind::Version),
        Request::Query(QueryKind::Counters),
        Request::SetCalibration(Calibration::LEGEND),
    ]);
    all
}

fn status() -> Status {
    Status {
        seq: 42,
        state: State::Running,
        t: 0.5,
        approach: false,
        q_cmd: [0.1, 0.2, 0.3, 0.4, 0.5],
        qdot_cmd: [-0.1, -0.2, -0.3, -0.4, -0.5],
        gripper: 0.02,
        slowdown: 0.8,
        conditioning: 0.3,
        last_fault: None,
        preflight: None,
        counters: Counters {
            frames_ok: 100,
            oversize: 1,
            cobs: 2,
            too_short: 3,
            crc: 4,
            decode: 5,
        },
        tick_cost: 12_345,
    }
}

fn replies() -> Vec<Reply> {
    let mut all = vec![
        Reply::Hello {
            protocol: PROTOCOL_VERSION,
            firmware: FIRMWARE_VERSION,
            scalar: ScalarKind::F32,
        },
        Reply::Hello {
            protocol: 9,
            firmware: [1, 2, 3],
            scalar: ScalarKind::F64,
        },
        Reply::Hello {
            protocol: 9,
            firmware: [1, 2, 3],
            scalar: ScalarKind::Fixed,
        },
        Reply::Ack { id: 3 },
        Reply::Executed { id: 4 },
        Reply::Counters(status().counters),
        Reply::Status(status()),
    ];
    for state in [
        State::Idle,
        State::Armed,
        State::Done,
        State::Stopped,
        State::Faulted,
    ] {
        all.push(Reply::Status(Status {
            state,
            preflight: Some(preflight_failure()),
            ..status()
        }));
    }
    let invalid = InvalidField {
        field: Field::SpeedScale,
        index: None,
        value: 1.5,
        rule: Rule::AtMost,
        limit: 1.0,
    };
    for reason in [
        NackReason::WrongState {
            state: State::Running,
            request: RequestKind::Load,
        },
        NackReason::Busy,
        NackReason::InvalidMotion(invalid),
        NackReason::InvalidConfiguration(InvalidField {
            field: Field::BoxMax,
            index: Some(2),
            rule: Rule::AtLeast,
            ..invalid
        }),
        NackReason::PreflightFailed(preflight_failure()),
        NackReason::Unsupported {
            request: RequestKind::Home,
        },
        NackReason::ProtocolMismatch {
            supported: 1,
            requested: 2,
        },
    ] {
        all.push(Reply::Nack { id: 9, reason });
    }
    for fault in faults() {
        all.push(Reply::Status(Status {
            last_fault: Some(fault),
            ..status()
        }));
        all.push(Reply::NotExecuted {
            id: 10,
            reason: NotExecutedReason::Faulted(fault),
        });
    }
    all.push(Reply::NotExecuted {
        id: 11,
        reason: NotExecutedReason::Preempted {
            by: RequestKind::Stop,
        },
    });
    all
}

fn decode_all<M: serde::de::DeserializeOwned, const N: usize>(
    decoder: &mut Decoder<N>,
    bytes: &[u8],
) -> Vec<Result<M, FrameError>> {
    let mut out = Vec::new();
    decoder.push(bytes, |r| out.push(r));
    out
}

#[test]
fn every_request_round_trips_through_a_frame() {
    let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
    let all = requests();
    for (id, request) in (0u16..).zip(all.iter().cloned()) {
        let envelope = Envelope { id, request };
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(&envelope, &mut buf).unwrap();
        assert_eq!(buf[n - 1], 0, "frame ends with its delimiter");
        assert!(!buf[..n - 1].contains(&0), "COBS leaves no zero inside");
        let got = decode_all::<Envelope, MAX_FRAME_LEN>(&mut decoder, &buf[..n]);
        assert_eq!(got, vec![Ok(envelope)]);
    }
    assert_eq!(decoder.counters().frames_ok as usize, all.len());
    assert_eq!(decoder.counters().errors(), 0);
}

#[test]
fn every_reply_round_trips_through_a_frame() {
    let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
    for reply in replies() {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(&reply, &mut buf).unwrap();
        let got = decode_all::<Reply, MAX_FRAME_LEN>(&mut decoder, &buf[..n]);
        assert_eq!(got, vec![Ok(reply)]);
    }
}

#[test]
fn request_kind_names_every_variant() {
    let kinds: Vec<RequestKind> = requests().iter().map(Request::kind).collect();
    for kind in [
        RequestKind::Hello,
        RequestKind::Load,
        RequestKind::Start,
        RequestKind::Stop,
        RequestKind::Hold,
        RequestKind::Resume,
        RequestKind::Home,
        RequestKind::EmergencyStop,
        RequestKind::ClearFault,
        RequestKind::Tick,
        RequestKind::Configure,
        RequestKind::Query,
        RequestKind::SetCalibration,
    ] {
        assert!(kinds.contains(&kind), "{kind} has a sample");
    }
    assert_eq!(Request::Query(QueryKind::Status).kind(), RequestKind::Query);
    assert_eq!(
        Request::Configure(Configuration::default()).kind(),
        RequestKind::Configure
    );
}

/// CRC-32C bit by bit (reflected polynomial 0x82F63B78): a second method for the table
/// the `crc` crate builds.
fn crc32c_bitwise(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &byte in data {
        crc ^= u32::from(byte);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0x82F6_3B78
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn crc_is_crc32c_by_its_check_value_and_a_bitwise_model() {
    // The catalogue's check value of CRC-32/ISCSI.
    assert_eq!(frame::CRC.checksum(b"123456789"), 0xE306_9283);
    assert_eq!(crc32c_bitwise(b"123456789"), 0xE306_9283);
    let sample: Vec<u8> = (0..=255u8).collect();
    assert_eq!(frame::CRC.checksum(&sample), crc32c_bitwise(&sample));
}

#[test]
fn golden_bytes_of_a_start_request() {
    let mut buf = [0u8; 16];
    let n = encode(
        &Envelope {
            id: 1,
            request: Request::Start,
        },
        &mut buf,
    )
    .unwrap();
    // postcard: id 1 (varint), Start = variant 2; then CRC-32C little-endian; COBS; 0x00.
    let crc = crc32c_bitwise(&[0x01, 0x02]).to_le_bytes();
    assert!(!crc.contains(&0));
    let by_hand = [0x07, 0x01, 0x02, crc[0], crc[1], crc[2], crc[3], 0x00];
    assert_eq!(&buf[..n], &by_hand);
    // The wire format itself, so that a change of it is noticed.
    assert_eq!(&buf[..n], &[0x07, 0x01, 0x02, 0x52, 0x9F, 0xF8, 0x03, 0x00]);
}

fn worst_request() -> Envelope {
    let point = CartesianWaypoint {
        position: [0.2, 0.1, 0.3],
        pitch: 0.1,
        roll: 0.2,
        duration: 0.5,
    };
    Envelope {
        id: u16::MAX,
        request: Request::Load {
            motion: MotionSpec::CartesianWaypoints {
                points: HVec::from_slice(&[point; MAX_WAYPOINTS]).unwrap(),
                scaling: TimeScaling::Quintic,
            },
            options: LoadOptions {
                tracker: Tracker::ResolvedRate {
                    k_position: 1.0,
                    k_orientation: 1.0,
                },
                ..LoadOptions::default()
            },
        },
    }
}

fn worst_reply() -> Reply {
    Reply::Status(Status {
        seq: u32::MAX,
        last_fault: Some(Fault::KeepOut {
            point: [1.0; 3],
            clearance: -1.0,
        }),
        preflight: Some(preflight_failure()),
        counters: Counters {
            frames_ok: u32::MAX,
            oversize: u32::MAX,
            cobs: u32::MAX,
            too_short: u32::MAX,
            crc: u32::MAX,
            decode: u32::MAX,
        },
        tick_cost: u32::MAX,
        ..status()
    })
}

fn payload_len<M: serde::Serialize>(m: &M) -> usize {
    postcard::serialize_with_flavor(m, postcard::ser_flavors::Size::default()).unwrap()
}

#[test]
fn largest_messages_reach_exactly_the_stated_sizes() {
    assert_eq!(payload_len(&worst_request()), MAX_REQUEST_LEN);
    assert_eq!(payload_len(&worst_reply()), MAX_REPLY_LEN);
    assert_eq!(MAX_REQUEST_LEN, 225);
    assert_eq!(MAX_REPLY_LEN, 146);
    assert_eq!(MAX_REQUEST_FRAME_LEN, 231);
    assert_eq!(MAX_FRAME_LEN, MAX_REQUEST_FRAME_LEN);
}

#[test]
fn every_sample_fits_its_stated_bound() {
    let mut worst_requests = requests();
    let joint_max = JointWaypoint {
        q: [1.0; 5],
        duration: 1.0,
    };
    worst_requests.push(Request::Load {
        motion: MotionSpec::JointWaypoints {
            points: HVec::from_slice(&[joint_max; MAX_WAYPOINTS]).unwrap(),
            scaling: TimeScaling::Step,
        },
        options: LoadOptions::default(),
    });
    worst_requests.push(Request::Configure(Configuration {
        control_period_us: u32::MAX,
        watchdog_ticks: u16::MAX,
        keep_out: KeepOut {
            floor_z: Some(0.0),
            boxes: HVec::from_slice(
                &[Aabb {
                    min: [0.0; 3],
                    max: [1.0; 3],
                }; MAX_KEEP_OUT_BOXES],
            )
            .unwrap(),
        },
        gravity: Some(GravityModel::LYNX),
    }));
    let mut widest = Calibration::LEGEND;
    for j in widest.joints.iter_mut() {
        j.min_us = u16::MAX;
        j.max_us = u16::MAX;
        j.holding = Some(crate::servo::Holding {
            compliance: 0.0,
            deadband_us: 0.0,
            stall_torque: 0.0,
            lag_s: 0.0,
        });
    }
    widest.gripper.min_us = u16::MAX;
    widest.gripper.max_us = u16::MAX;
    let calibration = Request::SetCalibration(widest);
    assert_eq!(payload_len(&calibration), 1 + size_bounds::CALIBRATION);
    worst_requests.push(calibration);
    for request in worst_requests {
        let envelope = Envelope {
            id: u16::MAX,
            request,
        };
        assert!(payload_len(&envelope) <= MAX_REQUEST_LEN, "{envelope:?}");
    }
    for reply in replies() {
        assert!(payload_len(&reply) <= MAX_REPLY_LEN, "{reply:?}");
    }
}

#[test]
fn largest_frame_fits_the_stated_frame_length() {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(&worst_request(), &mut buf).unwrap();
    assert!(n <= MAX_REQUEST_FRAME_LEN);
    // Header byte plus delimiter on a payload shorter than one COBS block.
    assert_eq!(n, MAX_REQUEST_LEN + frame::CRC_LEN + 2);
    let mut decoder = Decoder::<{ MAX_FRAME_LEN }>::new();
    assert_eq!(
        decode_all::<Envelope, MAX_FRAME_LEN>(&mut decoder, &buf[..n]),
        vec![Ok(worst_request())]
    );
    let n = encode(&worst_reply(), &mut buf).unwrap();
    assert!(n <= MAX_REPLY_FRAME_LEN);
}

#[test]
fn encode_into_a_short_buffer_reports_capacity_and_payload() {
    let envelope = Envelope {
        id: 1,
        request: Request::Start,
    };
    for capacity in 0..8 {
        let mut buf = vec![0u8; capacity];
        let err = encode(&envelope, &mut buf).unwrap_err();
        assert_eq!(
            err,
            EncodeError::BufferFull {
                capacity,
                payload: 2
            }
        );
    }
    let err = encode(&envelope, &mut [0u8; 5]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "frame buffer of 5 bytes too small for a 2-byte payload (frame up to 8 bytes)"
    );
    assert_eq!(encode(&envelope, &mut [0u8; 8]), Ok(8));
}

fn frame_of<M: serde::Serialize>(m: &M) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(m, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// COBS-frames raw payload bytes with a correct CRC (to build frames the encoder would not).
fn raw_frame(payload: &[u8]) -> Vec<u8> {
    let mut data = payload.to_vec();
    data.extend_from_slice(&crc32c_bitwise(payload).to_le_bytes());
    let mut out = vec![0u8; cobs::max_encoding_length(data.len())];
    let n = cobs::encode(&data, &mut out);
    out.truncate(n);
    out.push(0);
    out
}

#[test]
fn decoder_takes_frames_byte_by_byte() {
    let mut stream = Vec::new();
    let sent: Vec<Envelope> = (0u16..)
        .zip(requests())
        .map(|(id, request)| Envelope { id, request })
        .collect();
    for e in &sent {
        stream.extend(frame_of(e));
    }
    let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
    let mut got = Vec::new();
    for byte in &stream {
        decoder.push(core::slice::from_ref(byte), |r: Result<Envelope, _>| {
            got.push(r.unwrap())
        });
    }
    assert_eq!(got, sent);
    assert!(!decoder.is_mid_frame());
}

#[test]
fn decoder_counts_each_error_kind() {
    let mut decoder = Decoder::<64>::new();
    let good = frame_of(&Envelope {
        id: 5,
        request: Request::Stop,
    });
    let mut bad_crc = good.clone();
    bad_crc[2] ^= 0x01;
    let mut stream = Vec::new();
    stream.extend([0x55; 70]); // oversize, no delimiter for 70 bytes
    stream.push(0);
    stream.extend([0x05, 0x01, 0x00]); // COBS block claims 4 bytes, has 1
    stream.extend([0x02, 0x07, 0x00]); // decodes to 1 byte: no room for a CRC
    stream.extend(&bad_crc);
    stream.extend(raw_frame(&[0x01, 0x7F])); // variant 127 of Request does not exist
    stream.extend(raw_frame(&[0x01, 0x02, 0x09])); // Start, then a stray byte
    stream.extend([0x00, 0x00]); // empty frames: ignored
    stream.extend(&good);
    let got = decode_all::<Envelope, 64>(&mut decoder, &stream);
    assert_eq!(got.len(), 7);
    assert_eq!(got[0], Err(FrameError::Oversize { limit: 64 }));
    assert_eq!(got[1], Err(FrameError::Cobs { len: 2 }));
    assert_eq!(got[2], Err(FrameError::TooShort { len: 1, min: 4 }));
    assert!(matches!(got[3], Err(FrameError::Crc { .. })));
    assert!(matches!(got[4], Err(FrameError::Decode(_))));
    assert_eq!(got[5], Err(FrameError::TrailingBytes { extra: 1 }));
    assert_eq!(
        got[6],
        Ok(Envelope {
            id: 5,
            request: Request::Stop
        })
    );
    assert_eq!(
        decoder.counters(),
        Counters {
            frames_ok: 1,
            oversize: 1,
            cobs: 1,
            too_short: 1,
            crc: 1,
            decode: 2,
        }
    );
    assert_eq!(decoder.counters().errors(), 6);
}

#[test]
fn decoder_accepts_a_frame_of_exactly_its_capacity() {
    let good = frame_of(&Envelope {
        id: 5,
        request: Request::Stop,
    });
    let body = good.len() - 1;
    let mut exact = Decoder::<8>::new();
    assert_eq!(body, 7);
    let mut fits = Decoder::<7>::new();
    assert!(decode_all::<Envelope, 7>(&mut fits, &good)[0].is_ok());
    assert!(decode_all::<Envelope, 8>(&mut exact, &good)[0].is_ok());
    let mut short = Decoder::<6>::new();
    let got = decode_all::<Envelope, 6>(&mut short, &good);
    assert_eq!(got, vec![Err(FrameError::Oversize { limit: 6 })]);
}

#[test]
fn reset_drops_a_partial_frame() {
    let good = frame_of(&Envelope {
        id: 5,
        request: Request::Stop,
    });
    let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
    assert!(decode_all::<Envelope, MAX_FRAME_LEN>(&mut decoder, &good[..3]).is_empty());
    assert!(decoder.is_mid_frame());
    decoder.reset();
    let got = decode_all::<Envelope, MAX_FRAME_LEN>(&mut decoder, &good);
    assert_eq!(got.len(), 1);
    assert!(got[0].is_ok());
}

#[test]
fn frame_errors_name_their_values() {
    assert_eq!(
        FrameError::Oversize { limit: 226 }.to_string(),
        "frame longer than the limit of 226 bytes"
    );
    assert_eq!(
        FrameError::Crc {
            computed: 0x1234,
            received: 0xABCD
        }
        .to_string(),
        "CRC mismatch: frame carries 0x0000abcd, payload gives 0x00001234"
    );
    assert_eq!(
        FrameError::TooShort { len: 2, min: 4 }.to_string(),
        "frame of 2 bytes, shorter than the minimum 4"
    );
}

#[test]
fn load_options_validation_names_field_value_and_limit() {
    let robot = RobotDescription::LYNX;
    assert_eq!(LoadOptions::default().validate(&robot), Ok(()));
    let too_fast = LoadOptions {
        speed_scale: 1.5,
        ..LoadOptions::default()
    };
    let err = too_fast.validate(&robot).unwrap_err();
    assert_eq!(err.to_string(), "speed_scale = 1.5, must be at most 1");
    let zero = LoadOptions {
        speed_scale: 0.0,
        ..LoadOptions::default()
    };
    assert_eq!(
        zero.validate(&robot).unwrap_err().to_string(),
        "speed_scale = 0, must be at least 0.001"
    );
    let wide = LoadOptions {
        gripper: 0.031,
        ..LoadOptions::default()
    };
    assert_eq!(
        wide.validate(&robot).unwrap_err(),
        InvalidField {
            field: Field::Gripper,
            index: None,
            value: 0.031,
            rule: Rule::AtMost,
            limit: 0.030,
        }
    );
    let nan_gain = LoadOptions {
        tracker: Tracker::ResolvedRate {
            k_position: f32::NAN,
            k_orientation: 1.0,
        },
        ..LoadOptions::default()
    };
    assert_eq!(
        nan_gain.validate(&robot).unwrap_err().field,
        Field::KPosition
    );
    let margin = LoadOptions {
        limit_margin: 0.5,
        ..LoadOptions::default()
    };
    assert_eq!(margin.validate(&robot).unwrap_err().limit, MAX_LIMIT_MARGIN);
}

#[test]
fn configuration_validation_checks_period_watchdog_and_boxes() {
    assert_eq!(Configuration::default().validate(), Ok(()));
    let fast = Configuration {
        control_period_us: 1_000,
        ..Configuration::default()
    };
    assert_eq!(
        fast.validate().unwrap_err().to_string(),
        "control_period_us = 1000, must be at least 5000"
    );
    let no_watchdog = Configuration {
        watchdog_ticks: 0,
        ..Configuration::default()
    };
    assert_eq!(
        no_watchdog.validate().unwrap_err().field,
        Field::WatchdogTicks
    );
    let good_box = Aabb {
        min: [0.0; 3],
        max: [0.1; 3],
    };
    let inverted = Aabb {
        min: [0.0, 0.2, 0.0],
        max: [0.1, 0.1, 0.1],
    };
    let keep_out = KeepOut {
        floor_z: Some(0.0),
        boxes: HVec::from_slice(&[good_box, inverted]).unwrap(),
    };
    assert_eq!(
        keep_out.validate().unwrap_err().to_string(),
        "box.max[1] = 0.1, must be at least 0.2"
    );
    let nan_floor = KeepOut {
        floor_z: Some(f32::NAN),
        boxes: HVec::new(),
    };
    assert_eq!(
        nan_floor.validate().unwrap_err().to_string(),
        "floor_z = NaN, must be finite"
    );
}

#[test]
fn displays_name_field_value_and_limit() {
    assert_eq!(
        Fault::JointLimit {
            joint: 4,
            value: 1.6,
            limit: 1.5
        }
        .to_string(),
        "joint 5 command 1.6 rad passes its limit 1.5 rad"
    );
    assert_eq!(
        preflight_failure().to_string(),
        "preflight joint limit failed at t = 0.3 s, joint 5, point (0.1, 0.2, 0.3) m: \
         value 1.52, limit 1.5"
    );
    assert_eq!(
        NackReason::WrongState {
            state: State::Running,
            request: RequestKind::Load
        }
        .to_string(),
        "Load not accepted in state Running"
    );
    assert_eq!(
        NotExecutedReason::Preempted {
            by: RequestKind::Stop
        }
        .to_string(),
        "preempted by Stop"
    );
    for fault in faults() {
        assert!(!format!("{fault}").is_empty());
    }
}

#[test]
fn firmware_version_is_the_package_version() {
    let text = format!(
        "{}.{}.{}",
        FIRMWARE_VERSION[0], FIRMWARE_VERSION[1], FIRMWARE_VERSION[2]
    );
    assert_eq!(text, env!("CARGO_PKG_VERSION"));
}

fn refused(cal: &Calibration) -> InvalidField {
    InvalidField::from(Servos::new(cal).unwrap_err())
}

#[test]
fn calibration_errors_map_to_wire_fields() {
    let mut cal = Calibration::LEGEND;
    cal.joints[2].deg_per_us = 2.0;
    let e = refused(&cal);
    assert_eq!(
        (e.field, e.index, e.value, e.rule),
        (Field::DegPerUs, Some(2), 2.0, Rule::AtMost)
    );
    assert_eq!(e.limit, crate::servo::DEG_PER_US_MAX);

    let mut cal = Calibration::LEGEND;
    cal.joints[1].direction = 0;
    assert_eq!(
        refused(&cal).to_string(),
        "direction[1] = 0, must be +1 or -1"
    );

    let mut cal = Calibration::LEGEND;
    cal.joints[3].min_us = 400;
    assert_eq!(
        refused(&cal).to_string(),
        "min_us[3] = 400, must be at least 500"
    );

    let mut cal = Calibration::LEGEND;
    cal.joints[0].zero_us = 3000.0;
    assert_eq!(
        refused(&cal).to_string(),
        "zero_us[0] = 3000, must be at most 2167"
    );

    let mut cal = Calibration::LEGEND;
    cal.gripper.channel = 0;
    let e = refused(&cal);
    assert_eq!((e.field, e.rule), (Field::Channel, Rule::Unique));
    assert_eq!(e.index, Some(0));

    let mut cal = Calibration::LEGEND;
    cal.gripper.min_us = 2436;
    let e = refused(&cal);
    assert_eq!(
        (e.field, e.index, e.value, e.rule, e.limit),
        (Field::MaxUs, Some(5), 2436.0, Rule::Above, 2436.0)
    );

    let mut cal = Calibration::LEGEND;
    cal.joints[4].zero_us = f32::INFINITY;
    let e = refused(&cal);
    assert_eq!(
        (e.field, e.index, e.rule),
        (Field::ZeroUs, Some(4), Rule::Finite)
    );
}

/// The frame as postcard's own `Cobs` and `CrcModifier` flavors build it, byte by byte: a
/// second method for [`encode`]'s single pass.
fn frame_by_flavors<M: serde::Serialize + ?Sized>(m: &M, capacity: usize) -> Option<Vec<u8>> {
    use postcard::ser_flavors::{Cobs, Slice, crc::CrcModifier};
    let mut buf = vec![0u8; capacity];
    let frame = Cobs::try_new(Slice::new(&mut buf))
        .and_then(|cobs| {
            postcard::serialize_with_flavor(m, CrcModifier::new(cobs, frame::CRC.digest()))
        })
        .ok()?;
    Some(frame.to_vec())
}

/// Payloads with long runs of non-zero bytes (COBS blocks of 254 and more) and zeros.
fn payload_bytes() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..600),
        proptest::collection::vec(1u8..=255, 0..800),
        (0usize..800, 0usize..800).prop_map(|(len, zero_at)| {
            (0..len)
                .map(|i| if i == zero_at { 0 } else { 0x5A })
                .collect()
        }),
    ]
}

use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(600))]

    #[test]
    fn encode_writes_the_bytes_of_postcards_cobs_and_crc_flavors(
        payload in payload_bytes(),
        slack in 0usize..12,
        short in any::<bool>(),
    ) {
        let needed = payload_len(&payload.as_slice()) + frame::CRC_LEN + 2
            + (payload_len(&payload.as_slice()) + frame::CRC_LEN) / 254;
        let capacity = if short { needed.saturating_sub(slack) } else { needed + slack };
        let mut buf = vec![0xEEu8; capacity];
        let ours = encode(payload.as_slice(), &mut buf);
        let theirs = frame_by_flavors(payload.as_slice(), capacity);
        match (ours, theirs) {
            (Ok(n), Some(frame)) => prop_assert_eq!(&buf[..n], frame.as_slice()),
            (Err(EncodeError::BufferFull { capacity: c, payload: p }), None) => {
                prop_assert_eq!(c, capacity);
                prop_assert_eq!(p, payload_len(&payload.as_slice()));
            }
            (ours, theirs) => prop_assert!(false, "ours {:?}, flavors {:?}", ours, theirs),
        }
    }

    #[test]
    fn frames_decode_in_place_as_the_cobs_crate_decodes_them(
        noise in proptest::collection::vec(1u8..=255, 1..300),
        small_codes in proptest::collection::vec(1u8..=4, 1..12),
        codes in proptest::collection::vec(prop_oneof![Just(0xFFu8), Just(1), Just(2), 1u8..=0xFF], 1..4),
        payload in payload_bytes(),
        cut in any::<proptest::sample::Index>(),
    ) {
        // Well-formed blocks of any code, full ones (0xFF) among them, cut anywhere.
        let blocks: Vec<u8> = codes
            .iter()
            .flat_map(|&c| core::iter::once(c).chain(core::iter::repeat_n(0x5A, usize::from(c) - 1)))
            .collect();
        let blocks_cut = blocks[..cut.index(blocks.len()) + 1].to_vec();
        // Arbitrary bytes without a zero (mostly invalid COBS, some of it valid; with small
        // codes, chains that end on the last byte or one past it), the encodings of
        // arbitrary payloads, short and long, and those encodings cut short.
        let mut encoded = vec![0u8; cobs::max_encoding_length(payload.len())];
        let n = cobs::encode(&payload, &mut encoded);
        encoded.truncate(n);
        let keep = if n == 0 { 0 } else { cut.index(n) + 1 };
        let truncated = encoded[..keep].to_vec();
        for frame in [noise, small_codes, blocks, blocks_cut, encoded, truncated] {
            let mut ours = frame.clone();
            let mut theirs = frame.clone();
            let expected = cobs::decode_in_place(&mut theirs).ok().map(|len| theirs[..len].to_vec());
            prop_assert_eq!(frame::cobs_decode_in_place(&mut ours).map(<[u8]>::to_vec), expected);
        }
    }

    #[test]
    fn next_frame_yields_what_push_calls_back(
        picks in proptest::collection::vec((0usize..13, any::<bool>()), 1..12),
        cut in 1usize..40,
    ) {
        let all = requests();
        let mut stream = Vec::new();
        for (id, (pick, corrupt)) in (0u16..).zip(picks) {
            let mut f = frame_of(&Envelope { id, request: all[pick % all.len()].clone() });
            if corrupt {
                f[1] ^= 0x40;
            }
            stream.extend(f);
        }
        let mut pushed = Decoder::<64>::new();
        let mut pulled = Decoder::<64>::new();
        let mut by_push: Vec<Result<Envelope, FrameError>> = Vec::new();
        let mut by_pull = Vec::new();
        for chunk in stream.chunks(cut) {
            pushed.push(chunk, |r| by_push.push(r));
            let mut rest = chunk;
            while let Some(r) = pulled.next_frame::<Envelope>(&mut rest) {
                by_pull.push(r);
            }
            prop_assert!(rest.is_empty());
        }
        prop_assert_eq!(by_pull, by_push);
        prop_assert_eq!(pulled.counters(), pushed.counters());
    }
}

#[test]
fn encode_closes_a_full_cobs_block_at_the_end_as_postcard_does() {
    // 248 bytes + a 2-byte length + 4 CRC bytes: the COBS data is 254 bytes, when none of
    // them is zero one full block (0xFF), then the open empty block's code (0x01).
    let mut payload = vec![0x11u8; 248];
    for tweak in 0..=255u8 {
        payload[0] = tweak.max(1);
        let mut scratch = [0u8; 300];
        let bytes = postcard::to_slice(payload.as_slice(), &mut scratch).unwrap();
        let crc = frame::CRC.checksum(bytes);
        if !crc.to_le_bytes().contains(&0) {
            break;
        }
    }
    let mut buf = [0u8; 300];
    let n = encode(payload.as_slice(), &mut buf).unwrap();
    assert_eq!(n, 254 + 2 + 1);
    assert_eq!(buf[0], 0xFF);
    assert_eq!(&buf[n - 2..n], &[0x01, 0x00]);
    assert_eq!(
        Some(buf[..n].to_vec()),
        frame_by_flavors(payload.as_slice(), 300)
    );
}

#[test]
fn encode_fits_full_cobs_blocks_into_the_tightest_buffer() {
    // Non-zero payloads whose COBS data spans one or two full blocks, in buffers from
    // too short to roomy: the single pass agrees with postcard's flavors on every size.
    for len in [248usize, 249, 250, 300, 500, 502, 503, 504] {
        let payload = vec![0x11u8; len];
        let frame_len = frame_by_flavors(payload.as_slice(), 2048).unwrap().len();
        for capacity in frame_len - 3..frame_len + 3 {
            let mut buf = vec![0u8; capacity];
            let ours = encode(payload.as_slice(), &mut buf)
                .ok()
                .map(|n| buf[..n].to_vec());
            assert_eq!(
                ours,
                frame_by_flavors(payload.as_slice(), capacity),
                "{len} bytes in {capacity}"
            );
        }
    }
}

fn refused_motion(spec: &MotionSpec) -> InvalidField {
    let robot = crate::robot::Robot::<f64>::lynx();
    let start = crate::robot::Joints::zeros();
    InvalidField::from(crate::trajectory::Motion::new(spec, &robot, &start).unwrap_err())
}

#[test]
fn motion_errors_map_to_wire_fields() {
    let line = |start: [f32; 3], end: [f32; 3], duration: f32, orientation: Orientation| {
        MotionSpec::Line {
            start,
            end,
            duration,
            orientation,
        }
    };
    let level = Orientation {
        pitch: Pitch::Constant(0.0),
        roll: Roll::Linear {
            start: 0.0,
            rate: 0.0,
        },
    };
    let (a, b) = ([0.25, 0.0, 0.2], [0.25, 0.1, 0.2]);

    let e = refused_motion(&line(a, b, f32::NAN, level));
    assert_eq!((e.field, e.rule), (Field::Duration, Rule::Finite));

    let e = refused_motion(&line(a, [11.0, 0.0, 0.2], 2.0, level));
    assert_eq!(
        (e.field, e.value, e.rule, e.limit),
        (Field::End, 11.0, Rule::AtMost, 10.0)
    );

    // A derived quantity is reported as the parameter that sets it: the speed of a line
    // by its duration, the total phase of a pitch oscillation by the pitch.
    let e = refused_motion(&line(a, [-9.0, 0.0, 0.2], 0.5, level));
    assert_eq!((e.field, e.rule), (Field::Duration, Rule::AtMost));
    let mut sine = level;
    sine.pitch = Pitch::Sine {
        offset: 0.0,
        amplitude: 0.1,
        omega: 50.0,
    };
    let e = refused_motion(&line(a, b, 20.0, sine));
    assert_eq!(
        (e.field, e.value, e.rule, e.limit),
        (
            Field::Pitch,
            1000.0,
            Rule::AtMost,
            crate::trajectory::MAX_PHASE
        )
    );
    let mut roll = level;
    roll.roll = Roll::Linear {
        start: 0.0,
        rate: f32::INFINITY,
    };
    let e = refused_motion(&line(a, b, 2.0, roll));
    assert_eq!((e.field, e.rule), (Field::Roll, Rule::Finite));

    let e = refused_motion(&MotionSpec::JointWaypoints {
        points: HVec::new(),
        scaling: TimeScaling::Quintic,
    });
    assert_eq!(
        (e.field, e.value, e.rule, e.limit),
        (Field::Waypoints, 0.0, Rule::AtLeast, 2.0)
    );
}
