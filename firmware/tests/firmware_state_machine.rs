//! The firmware state machine through its byte interfaces only: frames in, frames and
//! SSC-32 bytes out.

use lynx_firmware::firmware::{Firmware, STOP_TIME, TRACKING_LIMIT};
use lynx_firmware::link::{
    Check, Decoder, Envelope, Fault, LoadOptions, MAX_FRAME_LEN, NackReason, NotExecutedReason,
    PROTOCOL_VERSION, QueryKind, Reply, Request, RequestKind, ScalarKind, State, Tracker, encode,
};
use lynx_firmware::motion::{MotionSpec, Orientation, Pitch, Roll};
use lynx_firmware::robot::RobotDescription;
use lynx_firmware::servo::Calibration;

const D1: f32 = 0.0762;

fn seed_line() -> MotionSpec {
    MotionSpec::Line {
        start: [0.3, -0.15, -0.1 + D1],
        end: [0.3, 0.0, 0.1 + D1],
        duration: 1.0,
        orientation: Orientation::LEVEL,
    }
}

fn seed_orientation_circle() -> MotionSpec {
    MotionSpec::Circle {
        center: [0.3, 0.0, D1],
        radius: 0.1,
        u: [0.0, 0.0, 1.0],
        v: [0.0, 1.0, 0.0],
        omega: 2.0,
        phase: 0.0,
        duration: std::f32::consts::PI,
        orientation: Orientation {
            pitch: Pitch::Sine {
                offset: 0.0,
                amplitude: std::f32::consts::PI / 8.0,
                omega: 2.0,
            },
            roll: Roll::Linear {
                start: 0.0,
                rate: 5.0,
            },
        },
    }
}

struct Bench {
    fw: Firmware<f64>,
    decoder: Decoder<MAX_FRAME_LEN>,
    seq: u32,
    next_id: u16,
    servo: Vec<u8>,
}

impl Bench {
    fn new() -> Self {
        Bench {
            fw: Firmware::new(
                &RobotDescription::LYNX,
                &Calibration::LEGEND,
                ScalarKind::F64,
            )
            .unwrap(),
            decoder: Decoder::new(),
            seq: 0,
            next_id: 1,
            servo: Vec::new(),
        }
    }

    fn frame(env: &Envelope) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(env, &mut buf).unwrap();
        buf[..n].to_vec()
    }

    fn poll(&mut self, rx: &[u8]) -> Vec<Reply> {
        let mut host: heapless::Vec<u8, 4096> = heapless::Vec::new();
        let mut servo: heapless::Vec<u8, 4096> = heapless::Vec::new();
        self.fw.poll(rx, &mut host, &mut servo);
        self.servo.extend_from_slice(&servo);
        let mut out = Vec::new();
        self.decoder.push::<Reply>(&host, |r| out.push(r.unwrap()));
        out
    }

    /// Sends a request (no tick this period), returns its id and the replies.
    fn request(&mut self, request: Request) -> (u16, Vec<Reply>) {
        let id = self.next_id;
        self.next_id += 1;
        let r = self.poll(&Self::frame(&Envelope { id, request }));
        (id, r)
    }

    fn tick(&mut self) -> Vec<Reply> {
        self.seq += 1;
        let env = Envelope {
            id: 0,
            request: Request::Tick {
                seq: self.seq,
                feedback: None,
            },
        };
        self.poll(&Self::frame(&env))
    }

    fn load(&mut self, motion: MotionSpec) -> (u16, Vec<Reply>) {
        self.request(Request::Load {
            motion,
            options: LoadOptions::default(),
        })
    }

    /// Ticks until `Executed` or `limit` ticks; returns the ticks taken.
    fn run_until_executed(&mut self, id: u16, limit: usize) -> Option<usize> {
        (1..=limit).find(|_| self.tick().contains(&Reply::Executed { id }))
    }
}

#[test]
fn hello_answers_version_and_scalar_and_refuses_other_protocols() {
    let mut b = Bench::new();
    let (id, r) = b.request(Request::Hello {
        protocol: PROTOCOL_VERSION,
    });
    assert_eq!(r[0], Reply::Ack { id });
    assert!(matches!(
        r[1],
        Reply::Hello {
            scalar: ScalarKind::F64,
            ..
        }
    ));
    let (id, r) = b.request(Request::Hello { protocol: 99 });
    assert_eq!(
        r,
        vec![Reply::Nack {
            id,
            reason: NackReason::ProtocolMismatch {
                supported: PROTOCOL_VERSION,
                requested: 99
            }
        }]
    );
}

#[test]
fn load_start_runs_the_seed_line_to_its_end_through_an_approach() {
    let mut b = Bench::new();
    let (id, r) = b.load(seed_line());
    assert_eq!(r, vec![Reply::Ack { id }]);
    assert_eq!(b.fw.state(), State::Armed);
    let (sid, r) = b.request(Request::Start);
    assert_eq!(r, vec![Reply::Ack { id: sid }]);
    assert_eq!(b.fw.state(), State::Running);
    // The approach from q = 0 to the line's start, then 1 s of line at 20 ms.
    let ticks = b.run_until_executed(id, 500).expect("motion ends");
    assert!(ticks > 50 && ticks < 300, "{ticks}");
    assert_eq!(b.fw.state(), State::Done);
    // Every tick sent a group move timed to the period.
    let text = String::from_utf8(b.servo.clone()).unwrap();
    assert_eq!(text.matches("T20\r").count(), ticks);
    assert!(text.starts_with("#0P"));
    // The last command puts the tool at the line's end.
    let q = *b.fw.q_cmd();
    let r = lynx_firmware::robot::Robot::<f64>::lynx();
    let p = lynx_firmware::fk::tool_pose(&r, &q).translation;
    assert!(
        (p - nalgebra::Vector3::new(0.3, 0.0, 0.1 + f64::from(D1))).norm() < 1e-6,
        "{p:?}"
    );
}

#[test]
fn load_while_running_is_refused_with_the_state() {
    let mut b = Bench::new();
    b.load(seed_line());
    b.request(Request::Start);
    b.tick();
    let (id, r) = b.load(seed_line());
    assert_eq!(
        r,
        vec![Reply::Nack {
            id,
            reason: NackReason::WrongState {
                state: State::Running,
                request: RequestKind::Load
            }
        }]
    );
    let (id, r) = b.request(Request::Configure(Default::default()));
    assert!(
        matches!(r[0], Reply::Nack { id: i, reason: NackReason::WrongState { .. } } if i == id)
    );
}

#[test]
fn stop_decelerates_then_holds_and_resume_finishes() {
    let mut b = Bench::new();
    let (id, _) = b.load(seed_line());
    b.request(Request::Start);
    for _ in 0..60 {
        b.tick();
    }
    b.request(Request::Stop);
    let mut n = 0;
    while b.fw.state() == State::Running {
        b.tick();
        n += 1;
        assert!(n < 100);
    }
    assert_eq!(b.fw.state(), State::Stopped);
    assert!(n as f32 <= STOP_TIME / 0.02 + 1.0, "{n} ticks to stop");
    let held = *b.fw.q_cmd();
    b.tick();
    assert_eq!(*b.fw.q_cmd(), held, "stopped means held");
    b.request(Request::Resume);
    assert!(b.run_until_executed(id, 500).is_some());
}

#[test]
fn hold_freezes_at_once_and_sends_stop_to_every_channel() {
    let mut b = Bench::new();
    b.load(seed_line());
    b.request(Request::Start);
    b.tick();
    b.servo.clear();
    b.request(Request::Hold);
    assert_eq!(b.fw.state(), State::Stopped);
    let text = String::from_utf8(b.servo.clone()).unwrap();
    for ch in 0..6 {
        assert!(text.contains(&format!("STOP {ch}\r")), "{text}");
    }
}

#[test]
fn watchdog_holds_and_faults_after_missed_ticks_and_reports_the_motion_not_executed() {
    let mut b = Bench::new();
    let (id, _) = b.load(seed_line());
    b.request(Request::Start);
    b.tick();
    let mut replies = Vec::new();
    // Default watchdog: 5 ticks.
    for _ in 0..6 {
        replies.extend(b.poll(&[]));
    }
    assert_eq!(b.fw.state(), State::Faulted);
    assert_eq!(b.fw.fault(), Some(Fault::Watchdog { missed_ticks: 6 }));
    assert!(replies.contains(&Reply::NotExecuted {
        id,
        reason: NotExecutedReason::Faulted(Fault::Watchdog { missed_ticks: 6 })
    }));
    // Ticks still get a status, but nothing moves until ClearFault.
    let q = *b.fw.q_cmd();
    b.tick();
    assert_eq!(*b.fw.q_cmd(), q);
    let (cid, r) = b.request(Request::ClearFault);
    assert_eq!(r, vec![Reply::Ack { id: cid }]);
    assert_eq!(b.fw.state(), State::Idle);
}

#[test]
fn emergency_stop_latches_until_cleared() {
    let mut b = Bench::new();
    b.load(seed_line());
    b.request(Request::Start);
    b.tick();
    let (id, r) = b.request(Request::EmergencyStop);
    assert_eq!(r[0], Reply::Ack { id });
    assert_eq!(b.fw.fault(), Some(Fault::EmergencyStop));
    let (sid, r) = b.request(Request::Start);
    assert!(matches!(r[0], Reply::Nack { id: i, .. } if i == sid));
    b.request(Request::ClearFault);
    assert_eq!(b.fw.state(), State::Idle);
}

#[test]
fn preflight_rejects_the_seed_orientation_circle_for_q5_at_0_30_s() {
    let mut b = Bench::new();
    let (id, r) = b.load(seed_orientation_circle());
    let Reply::Nack {
        id: nid,
        reason: NackReason::PreflightFailed(f),
    } = r[0]
    else {
        panic!("{r:?}")
    };
    assert_eq!(nid, id);
    assert_eq!(f.check, Check::JointLimit);
    assert_eq!(f.joint, Some(4));
    assert!((f.t - 0.30).abs() <= 0.0201, "{f}");
    assert_eq!(b.fw.state(), State::Idle);
    // The status carries it too.
    let (_, r) = b.request(Request::Query(QueryKind::Status));
    let Reply::Status(s) = r[1] else { panic!() };
    assert_eq!(s.preflight, Some(f));
}

#[test]
fn a_retransmitted_request_gets_the_same_answer_and_no_second_effect() {
    let mut b = Bench::new();
    let env = Envelope {
        id: 42,
        request: Request::Load {
            motion: seed_line(),
            options: LoadOptions::default(),
        },
    };
    let frame = Bench::frame(&env);
    let first = b.poll(&frame);
    let second = b.poll(&frame);
    assert_eq!(first, second);
    assert_eq!(first, vec![Reply::Ack { id: 42 }]);
    // No NotExecuted for a replaced load: the second frame did nothing.
    assert_eq!(b.fw.state(), State::Armed);
}

#[test]
fn a_retransmitted_refusal_is_refused_again_though_the_state_now_allows_it() {
    let mut b = Bench::new();
    let start = Bench::frame(&Envelope {
        id: 7,
        request: Request::Start,
    });
    let refused = vec![Reply::Nack {
        id: 7,
        reason: NackReason::WrongState {
            state: State::Idle,
            request: RequestKind::Start,
        },
    }];
    assert_eq!(b.poll(&start), refused);
    b.load(seed_line());
    assert_eq!(b.fw.state(), State::Armed);
    // The same Start again (same id): the answer it was given, not a start.
    assert_eq!(b.poll(&start), refused);
    assert_eq!(b.fw.state(), State::Armed);
}

#[test]
fn replacing_a_loaded_motion_reports_the_old_one_not_executed() {
    let mut b = Bench::new();
    let (first, _) = b.load(seed_line());
    let (second, r) = b.load(seed_line());
    assert!(r.contains(&Reply::NotExecuted {
        id: first,
        reason: NotExecutedReason::Preempted {
            by: RequestKind::Load
        }
    }));
    assert!(r.contains(&Reply::Ack { id: second }));
}

#[test]
fn non_finite_feedback_is_a_typed_fault_with_the_servos_held() {
    let mut b = Bench::new();
    b.load(seed_line());
    b.request(Request::Start);
    b.tick();
    b.servo.clear();
    b.seq += 1;
    let env = Envelope {
        id: 0,
        request: Request::Tick {
            seq: b.seq,
            feedback: Some([0.0, f32::NAN, 0.0, 0.0, 0.0]),
        },
    };
    b.poll(&Bench::frame(&env));
    assert!(matches!(b.fw.fault(), Some(Fault::NonFinite { .. })));
    assert!(
        String::from_utf8(b.servo.clone())
            .unwrap()
            .contains("STOP 0\r")
    );
}

#[test]
fn home_returns_to_zero_and_reports_executed() {
    let mut b = Bench::new();
    let (id, _) = b.load(seed_line());
    b.request(Request::Start);
    b.run_until_executed(id, 500).unwrap();
    let (hid, r) = b.request(Request::Home);
    assert_eq!(r, vec![Reply::Ack { id: hid }]);
    assert!(b.run_until_executed(hid, 500).is_some());
    assert!(b.fw.q_cmd().amax() < 1e-9);
    assert_eq!(b.fw.state(), State::Idle);
}

#[test]
fn resolved_rate_tracker_runs_the_line_too() {
    let mut b = Bench::new();
    let options = LoadOptions {
        tracker: Tracker::ResolvedRate {
            k_position: 10.0,
            k_orientation: 10.0,
        },
        ..LoadOptions::default()
    };
    let (id, r) = b.request(Request::Load {
        motion: seed_line(),
        options,
    });
    assert_eq!(r, vec![Reply::Ack { id }]);
    b.request(Request::Start);
    assert!(b.run_until_executed(id, 500).is_some());
}

#[test]
fn garbage_between_frames_is_counted_and_the_frames_still_work() {
    let mut b = Bench::new();
    let mut rx = vec![0x13, 0x37, 0xff, 0x00];
    rx.extend(Bench::frame(&Envelope {
        id: 7,
        request: Request::Hello {
            protocol: PROTOCOL_VERSION,
        },
    }));
    let r = b.poll(&rx);
    assert_eq!(r[0], Reply::Ack { id: 7 });
    assert!(b.fw.link_counters().errors() >= 1);
}

#[test]
fn feedback_before_the_first_move_is_adopted_as_the_starting_position() {
    let mut b = Bench::new();
    b.seq += 1;
    let env = Envelope {
        id: 0,
        request: Request::Tick {
            seq: b.seq,
            feedback: Some([0.1, 0.2, -0.3, 0.4, 0.5]),
        },
    };
    let r = b.poll(&Bench::frame(&env));
    let Reply::Status(s) = r[0] else { panic!() };
    assert!((s.q_cmd[2] + 0.3).abs() < 1e-6);
    assert!(b.servo.is_empty(), "outputs stay off until a move");
}

#[test]
fn tracking_faults_past_its_limit_naming_the_joint_and_not_within_it() {
    let mut b = Bench::new();
    b.load(seed_line());
    b.request(Request::Start);
    let mut last = b.tick();
    for _ in 0..79 {
        last = b.tick();
    }
    let Some(Reply::Status(s)) = last.last().copied() else {
        panic!("{last:?}")
    };
    let mut feedback_off_by = |offset: f32| {
        let mut q = s.q_cmd;
        q[1] += offset;
        b.seq += 1;
        let env = Envelope {
            id: 0,
            request: Request::Tick {
                seq: b.seq,
                feedback: Some(q),
            },
        };
        b.poll(&Bench::frame(&env));
        b.fw.fault()
    };
    // The servos were sent q_cmd led by a few milliseconds: within 0.02 rad of it here.
    assert_eq!(feedback_off_by(TRACKING_LIMIT - 0.03), None);
    let Some(Fault::Tracking {
        joint,
        error,
        limit,
    }) = feedback_off_by(TRACKING_LIMIT + 0.03)
    else {
        panic!("{:?}", b.fw.fault())
    };
    assert_eq!((joint, limit), (1, TRACKING_LIMIT));
    assert!((error - (TRACKING_LIMIT + 0.03)).abs() < 0.02, "{error}");
}

#[test]
fn feedback_far_from_the_command_is_a_tracking_fault() {
    let mut b = Bench::new();
    let (id, _) = b.load(seed_line());
    b.request(Request::Start);
    for _ in 0..80 {
        b.tick();
    }
    // The arm reports it is still at q = 0 (a servo stalled or went limp).
    b.seq += 1;
    let env = Envelope {
        id: 0,
        request: Request::Tick {
            seq: b.seq,
            feedback: Some([0.0; 5]),
        },
    };
    let r = b.poll(&Bench::frame(&env));
    assert!(
        matches!(b.fw.fault(), Some(Fault::Tracking { .. })),
        "{:?}",
        b.fw.fault()
    );
    assert!(
        r.iter()
            .any(|x| matches!(x, Reply::NotExecuted { id: i, .. } if *i == id))
    );
}
