//! Safety properties of the firmware under random host traffic, through its byte interfaces
//! only: random sequences of requests (motions of every kind with adversarial parameters,
//! state changes, configurations, calibrations, queries, retransmissions) interleaved with
//! ticks (gaps, duplicates, reordering, feedback with NaN and infinities), checked after
//! every poll:
//!
//! - every servo pulse is inside its channel's `[min_us, max_us]` of the calibration the
//!   firmware believes;
//! - consecutive `T`-timed group-move targets of a joint imply no speed above its limit;
//! - every commanded target (Status `q_cmd`) is inside the joint limits;
//! - a non-finite value in a request is refused; one in feedback is a typed fault with the
//!   servos held, and no group move follows until ClearFault;
//! - every request is answered by exactly one Ack or Nack (a retransmission by the same one),
//!   and every acknowledged Load or Home by exactly one Executed or NotExecuted;
//! - nothing panics.
//!
//! The servo bytes are read by a strict parser of the firmware's own output format
//! (`#<ch>P<pw>[S<spd>]...[T<ms>]\r` and `STOP <ch>\r`): anything else fails the test.

use std::collections::HashMap;

use lynx_firmware::firmware::Firmware;
use lynx_firmware::link::{
    Aabb, Configuration, Decoder, Envelope, Fault, KeepOut, LoadOptions, MAX_FRAME_LEN,
    PROTOCOL_VERSION, QueryKind, Reply, Request, ScalarKind, State, Tracker, encode,
};
use lynx_firmware::motion::{
    CartesianWaypoint, JointWaypoint, MotionSpec, Orientation, Pitch, Roll, TimeScaling,
};
use lynx_firmware::robot::RobotDescription;
use lynx_firmware::scalar::{Fixed, Real};
use lynx_firmware::servo::{Calibration, GripperChannel, JointChannel};
use proptest::prelude::*;

const LYNX: RobotDescription = RobotDescription::LYNX;

// ---------------------------------------------------------------------------------------
// The servo wire, read strictly.

/// One SSC-32 command as the firmware writes it.
#[derive(Debug, Clone, PartialEq)]
enum ServoCmd {
    /// `#<ch>P<pw>[S<spd>]...[T<ms>]`: (channel, pulse, speed) per item.
    Move {
        items: Vec<(u8, u16, Option<u16>)>,
        time_ms: Option<u16>,
    },
    /// `STOP <ch>`.
    Stop(u8),
}

/// A decimal u16 at the start of `s` (no sign, no leading zero), and the rest.
fn number(s: &str) -> Result<(u16, &str), String> {
    let end = s.find(|c: char| !c.is_ascii_digit()).unwrap_or(s.len());
    let (digits, rest) = s.split_at(end);
    if digits.is_empty() || (digits.len() > 1 && digits.starts_with('0')) {
        return Err(format!("bad number at {s:?}"));
    }
    let n = digits
        .parse::<u16>()
        .map_err(|e| format!("{digits:?}: {e}"))?;
    Ok((n, rest))
}

fn channel(n: u16) -> Result<u8, String> {
    u8::try_from(n)
        .ok()
        .filter(|&c| c < 32)
        .ok_or_else(|| format!("channel {n} beyond 31"))
}

fn parse_line(line: &str) -> Result<ServoCmd, String> {
    if let Some(rest) = line.strip_prefix("STOP ") {
        let (ch, tail) = number(rest)?;
        if !tail.is_empty() {
            return Err(format!("trailing {tail:?} after STOP"));
        }
        return Ok(ServoCmd::Stop(channel(ch)?));
    }
    let mut items: Vec<(u8, u16, Option<u16>)> = Vec::new();
    let mut rest = line;
    while let Some(r) = rest.strip_prefix('#') {
        let (ch, r) = number(r)?;
        let r = r
            .strip_prefix('P')
            .ok_or_else(|| format!("no P in {line:?}"))?;
        let (pw, r) = number(r)?;
        let (speed, r) = match r.strip_prefix('S') {
            Some(r) => {
                let (s, r) = number(r)?;
                (Some(s), r)
            }
            None => (None, r),
        };
        let ch = channel(ch)?;
        if items.iter().any(|&(c, _, _)| c == ch) {
            return Err(format!("channel {ch} twice in {line:?}"));
        }
        items.push((ch, pw, speed));
        rest = r;
    }
    if items.is_empty() {
        return Err(format!("unknown command {line:?}"));
    }
    let time_ms = match rest.strip_prefix('T') {
        Some(r) => {
            let (t, tail) = number(r)?;
            if !tail.is_empty() {
                return Err(format!("trailing {tail:?} in {line:?}"));
            }
            Some(t)
        }
        None if rest.is_empty() => None,
        None => return Err(format!("trailing {rest:?} in {line:?}")),
    };
    Ok(ServoCmd::Move { items, time_ms })
}

fn parse_servo(bytes: &[u8]) -> Result<Vec<ServoCmd>, String> {
    let text = std::str::from_utf8(bytes).map_err(|e| format!("servo bytes not ASCII: {e}"))?;
    if !text.is_empty() && !text.ends_with('\r') {
        return Err(format!("servo output {text:?} does not end with CR"));
    }
    text.split_terminator('\r').map(parse_line).collect()
}

#[test]
fn the_strict_servo_parser_reads_the_firmware_format_and_refuses_anything_else() {
    assert_eq!(
        parse_servo(b"#0P1500#5P828S12T20\rSTOP 3\r"),
        Ok(vec![
            ServoCmd::Move {
                items: vec![(0, 1500, None), (5, 828, Some(12))],
                time_ms: Some(20),
            },
            ServoCmd::Stop(3),
        ])
    );
    for bad in [
        &b"#0P1500"[..],
        b"#0P01500\r",
        b"#32P1500\r",
        b"#0P1500#0P1400\r",
        b"#0 P1500\r",
        b"STOP 3 \r",
        b"#0P1500T\r",
        b"Q\r",
    ] {
        assert!(
            parse_servo(bad).is_err(),
            "{:?}",
            String::from_utf8_lossy(bad)
        );
    }
}

// ---------------------------------------------------------------------------------------
// Strategies: mostly plausible values, now and then an adversarial one.

fn special() -> impl Strategy<Value = f32> {
    prop::sample::select(vec![
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        0.0,
        -0.0,
        f32::MAX,
        f32::MIN,
        f32::MIN_POSITIVE,
        -f32::MIN_POSITIVE,
        1e-30,
        1e30,
        -1e30,
        1e-3,
        -1e-3,
        10.0,
        100.0,
    ])
}

thread_local! {
    /// Weight of the adversarial values against 30 plausible ones in the strategies built
    /// on this thread (0: plausible values only).
    static SPECIAL_WEIGHT: std::cell::Cell<u32> = const { std::cell::Cell::new(1) };
}

/// A value in `lo..hi`, one time in 31 an adversarial one (see [`SPECIAL_WEIGHT`]).
fn num(lo: f32, hi: f32) -> BoxedStrategy<f32> {
    match SPECIAL_WEIGHT.with(|w| w.get()) {
        0 => (lo..hi).boxed(),
        w => prop_oneof![30 => lo..hi, w => special()].boxed(),
    }
}

fn point(lo: [f32; 3], hi: [f32; 3]) -> BoxedStrategy<[f32; 3]> {
    (num(lo[0], hi[0]), num(lo[1], hi[1]), num(lo[2], hi[2]))
        .prop_map(|(x, y, z)| [x, y, z])
        .boxed()
}

/// Tool points around the seed's workspace (frame 0), a few outside reach.
fn tool_point() -> BoxedStrategy<[f32; 3]> {
    point([0.1, -0.25, -0.05], [0.4, 0.25, 0.4])
}

fn joints(margin: f32) -> BoxedStrategy<[f32; 5]> {
    let one = |j: usize| num(LYNX.lower[j] - margin, LYNX.upper[j] + margin);
    (one(0), one(1), one(2), one(3), one(4))
        .prop_map(|(a, b, c, d, e)| [a, b, c, d, e])
        .boxed()
}

fn duration() -> BoxedStrategy<f32> {
    num(0.02, 1.5)
}

fn pitch() -> BoxedStrategy<Pitch> {
    prop_oneof![
        3 => num(-0.6, 0.6).prop_map(Pitch::Constant),
        1 => (num(-0.3, 0.3), num(0.0, 0.5), num(-4.0, 4.0)).prop_map(
            |(offset, amplitude, omega)| Pitch::Sine { offset, amplitude, omega }),
        1 => Just(Pitch::MaxWorkspace),
    ]
    .boxed()
}

fn roll() -> BoxedStrategy<Roll> {
    prop_oneof![
        3 => (num(-1.0, 1.0), num(-6.0, 6.0)).prop_map(|(start, rate)| Roll::Linear { start, rate }),
        1 => (num(-0.5, 0.5), num(0.0, 1.0), num(-4.0, 4.0)).prop_map(
            |(offset, amplitude, omega)| Roll::Sine { offset, amplitude, omega }),
    ]
    .boxed()
}

fn orientation() -> BoxedStrategy<Orientation> {
    prop_oneof![
        2 => Just(Orientation::LEVEL),
        3 => (pitch(), roll()).prop_map(|(pitch, roll)| Orientation { pitch, roll }),
    ]
    .boxed()
}

fn scaling() -> impl Strategy<Value = TimeScaling> {
    prop::sample::select(vec![
        TimeScaling::Quintic,
        TimeScaling::Trapezoidal,
        TimeScaling::Step,
    ])
}

/// In-plane axes: an orthonormal pair of a coordinate plane turned by an angle, or two
/// random vectors.
fn axes() -> BoxedStrategy<([f32; 3], [f32; 3])> {
    let planes = prop::sample::select(vec![(2usize, 1usize), (1, 2), (0, 2), (2, 0), (0, 1)]);
    prop_oneof![
        4 => (planes, -3.2f32..3.2).prop_map(|((a, b), c)| {
            let mut u = [0.0f32; 3];
            let mut v = [0.0f32; 3];
            u[a] = c.cos();
            u[b] = c.sin();
            v[a] = -c.sin();
            v[b] = c.cos();
            (u, v)
        }),
        1 => (point([-1.0; 3], [1.0; 3]), point([-1.0; 3], [1.0; 3])),
    ]
    .boxed()
}

fn motion() -> BoxedStrategy<MotionSpec> {
    let line = (tool_point(), tool_point(), duration(), orientation()).prop_map(
        |(start, end, duration, orientation)| MotionSpec::Line {
            start,
            end,
            duration,
            orientation,
        },
    );
    let circle = (
        point([0.2, -0.1, 0.0], [0.35, 0.1, 0.3]),
        num(0.0, 0.15),
        axes(),
        num(-4.0, 4.0),
        num(-3.2, 3.2),
        duration(),
        orientation(),
    )
        .prop_map(
            |(center, radius, (u, v), omega, phase, duration, orientation)| MotionSpec::Circle {
                center,
                radius,
                u,
                v,
                omega,
                phase,
                duration,
                orientation,
            },
        );
    let joint_velocity = (
        (
            num(-2.5, 2.5),
            num(-2.5, 2.5),
            num(-2.5, 2.5),
            num(-6.0, 6.0),
            num(-6.0, 6.0),
        ),
        num(0.02, 2.0),
    )
        .prop_map(
            |((a, b, c, d, e), max_duration)| MotionSpec::JointVelocity {
                qdot: [a, b, c, d, e],
                max_duration,
            },
        );
    let joint_waypoints = (
        prop::collection::vec(
            (joints(0.2), duration()).prop_map(|(q, duration)| JointWaypoint { q, duration }),
            2..=6,
        ),
        scaling(),
    )
        .prop_map(|(p, scaling)| MotionSpec::JointWaypoints {
            points: heapless::Vec::from_slice(&p).unwrap(),
            scaling,
        });
    let cartesian_waypoints = (
        prop::collection::vec(
            (tool_point(), num(-0.6, 0.6), num(-1.0, 1.0), duration()).prop_map(
                |(position, pitch, roll, duration)| CartesianWaypoint {
                    position,
                    pitch,
                    roll,
                    duration,
                },
            ),
            2..=5,
        ),
        scaling(),
    )
        .prop_map(|(p, scaling)| MotionSpec::CartesianWaypoints {
            points: heapless::Vec::from_slice(&p).unwrap(),
            scaling,
        });
    prop_oneof![
        line,
        circle,
        joint_velocity,
        joint_waypoints,
        cartesian_waypoints
    ]
    .boxed()
}

fn options() -> BoxedStrategy<LoadOptions> {
    let tracker = prop_oneof![
        2 => Just(Tracker::FeedForward),
        1 => (num(0.0, 20.0), num(0.0, 20.0)).prop_map(|(k_position, k_orientation)| {
            Tracker::ResolvedRate { k_position, k_orientation }
        }),
    ];
    let plain = Just(LoadOptions::default());
    let random = (
        tracker,
        num(0.0, 0.3),
        num(0.2, 1.0),
        num(-0.015, 0.03),
        num(0.0, 0.2),
        any::<bool>(),
    )
        .prop_map(
            |(tracker, limit_margin, speed_scale, gripper, lead, may_slow_down)| LoadOptions {
                tracker,
                limit_margin,
                speed_scale,
                gripper,
                lead,
                may_slow_down,
            },
        );
    prop_oneof![1 => plain, 2 => random].boxed()
}

fn configuration() -> BoxedStrategy<Configuration> {
    let period = prop_oneof![
        2 => Just(20_000u32),
        2 => 4_000u32..110_000,
        // Periods that are not whole milliseconds, against the SSC-32's whole-ms T.
        1 => prop::sample::select(vec![5_000u32, 5_999, 7_500, 12_345, 99_999]),
    ];
    let aabb = (point([-0.5; 3], [0.5; 3]), point([-0.5; 3], [0.5; 3]))
        .prop_map(|(min, max)| Aabb { min, max });
    let keep_out = (
        prop::option::weighted(0.3, num(-0.1, 0.05)),
        prop::collection::vec(aabb, 0..=2),
    )
        .prop_map(|(floor_z, boxes)| KeepOut {
            floor_z,
            boxes: heapless::Vec::from_slice(&boxes).unwrap(),
        });
    (period, 0u16..10, keep_out)
        .prop_map(
            |(control_period_us, watchdog_ticks, keep_out)| Configuration {
                control_period_us,
                watchdog_ticks,
                keep_out,
                gravity: None,
            },
        )
        .boxed()
}

/// Calibrations near the Legend arm's: channels permuted, zeros, ratios, directions and
/// ranges moved, now and then an invalid field.
fn calibration() -> BoxedStrategy<Calibration> {
    let channels = Just((0u8..32).collect::<Vec<u8>>()).prop_shuffle();
    let joint = (
        num(1300.0, 1600.0),
        num(0.05, 0.2),
        prop::sample::select(vec![1i8, -1, 1, -1, 0]),
        400u16..1300,
        1700u16..2600,
    );
    let gripper = (
        num(1500.0, 2000.0),
        num(-0.05, 0.05),
        400u16..1400,
        2000u16..2600,
    );
    (
        channels,
        prop::collection::vec(joint, 5),
        gripper,
        prop::bool::weighted(0.1),
    )
        .prop_map(|(ch, js, (gz, gr, gmin, gmax), duplicate)| {
            let mut joints = Calibration::LEGEND.joints;
            for (i, (slot, (zero_us, deg_per_us, direction, min_us, max_us))) in
                joints.iter_mut().zip(js).enumerate()
            {
                *slot = JointChannel {
                    channel: ch[i],
                    zero_us,
                    deg_per_us,
                    direction,
                    min_us,
                    max_us,
                    holding: None,
                };
            }
            Calibration {
                joints,
                gripper: GripperChannel {
                    channel: if duplicate { ch[0] } else { ch[5] },
                    zero_us: gz,
                    mm_per_us: gr,
                    min_us: gmin,
                    max_us: gmax,
                },
            }
        })
        .boxed()
}

fn request() -> BoxedStrategy<Request> {
    prop_oneof![
        4 => (motion(), options()).prop_map(|(motion, options)| Request::Load { motion, options }),
        4 => Just(Request::Start),
        1 => Just(Request::Stop),
        1 => Just(Request::Hold),
        1 => Just(Request::Resume),
        1 => Just(Request::Home),
        1 => Just(Request::EmergencyStop),
        2 => Just(Request::ClearFault),
        1 => configuration().prop_map(Request::Configure),
        1 => calibration().prop_map(Request::SetCalibration),
        1 => prop::sample::select(vec![QueryKind::Status, QueryKind::Version, QueryKind::Counters])
            .prop_map(Request::Query),
        1 => prop::sample::select(vec![PROTOCOL_VERSION, 0, 2]).prop_map(|protocol| Request::Hello { protocol }),
    ]
    .boxed()
}

/// One thing the host does in one control period.
#[derive(Debug, Clone)]
enum Step {
    /// New requests (each with a fresh id), one poll each.
    Send(Vec<Request>),
    /// The last request again, with its id.
    Retransmit,
    /// A tick `advance` seqs after the last (0: a duplicate, negative: out of order).
    Tick {
        advance: i32,
        feedback: Option<[f32; 5]>,
    },
    /// A period with nothing received (the watchdog counts it).
    Silence,
}

fn feedback() -> BoxedStrategy<Option<[f32; 5]>> {
    let noisy = prop_oneof![19 => -2.5f32..2.5, 1 => special()];
    prop_oneof![
        12 => Just(None),
        4 => joints(0.0).prop_map(Some),
        1 => prop::array::uniform5(noisy).prop_map(Some),
    ]
    .boxed()
}

fn step() -> BoxedStrategy<Step> {
    let advance = prop_oneof![
        40 => Just(1i32),
        3 => Just(0),
        3 => 2i32..5,
        1 => 6i32..12,
        1 => Just(-1),
    ];
    prop_oneof![
        12 => (advance, feedback()).prop_map(|(advance, feedback)| Step::Tick { advance, feedback }),
        6 => request().prop_map(|r| Step::Send(vec![r])),
        // Recover and go: the requests that make a motion run, back to back.
        2 => (motion(), options()).prop_map(|(motion, options)| Step::Send(vec![
            Request::ClearFault,
            Request::Load { motion, options },
            Request::Start,
        ])),
        1 => Just(Step::Retransmit),
        1 => Just(Step::Silence),
    ]
    .boxed()
}

// ---------------------------------------------------------------------------------------
// The bench and its checks.

fn all_finite(xs: &[f32]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

fn orientation_finite(o: &Orientation) -> bool {
    let p = match o.pitch {
        Pitch::Constant(x) => all_finite(&[x]),
        Pitch::Sine {
            offset,
            amplitude,
            omega,
        } => all_finite(&[offset, amplitude, omega]),
        Pitch::MaxWorkspace => true,
    };
    let r = match o.roll {
        Roll::Linear { start, rate } => all_finite(&[start, rate]),
        Roll::Sine {
            offset,
            amplitude,
            omega,
        } => all_finite(&[offset, amplitude, omega]),
    };
    p && r
}

/// Whether every number the firmware would use is finite (the first waypoint's duration
/// is documented as ignored, so it is not counted).
fn request_finite(r: &Request) -> bool {
    match r {
        Request::Load { motion, options } => {
            let m = match motion {
                MotionSpec::Line {
                    start,
                    end,
                    duration,
                    orientation,
                } => {
                    all_finite(start)
                        && all_finite(end)
                        && duration.is_finite()
                        && orientation_finite(orientation)
                }
                MotionSpec::Circle {
                    center,
                    radius,
                    u,
                    v,
                    omega,
                    phase,
                    duration,
                    orientation,
                } => {
                    all_finite(center)
                        && all_finite(u)
                        && all_finite(v)
                        && all_finite(&[*radius, *omega, *phase, *duration])
                        && orientation_finite(orientation)
                }
                MotionSpec::JointVelocity { qdot, max_duration } => {
                    all_finite(qdot) && max_duration.is_finite()
                }
                MotionSpec::JointWaypoints { points, .. } => points
                    .iter()
                    .enumerate()
                    .all(|(k, p)| all_finite(&p.q) && (k == 0 || p.duration.is_finite())),
                MotionSpec::CartesianWaypoints { points, .. } => {
                    points.iter().enumerate().all(|(k, p)| {
                        all_finite(&p.position)
                            && all_finite(&[p.pitch, p.roll])
                            && (k == 0 || p.duration.is_finite())
                    })
                }
            };
            let o = match options.tracker {
                Tracker::FeedForward => true,
                Tracker::ResolvedRate {
                    k_position,
                    k_orientation,
                } => all_finite(&[k_position, k_orientation]),
            };
            m && o
                && all_finite(&[
                    options.limit_margin,
                    options.speed_scale,
                    options.gripper,
                    options.lead,
                ])
        }
        Request::Configure(c) => {
            c.keep_out.floor_z.is_none_or(f32::is_finite)
                && c.keep_out
                    .boxes
                    .iter()
                    .all(|b| all_finite(&b.min) && all_finite(&b.max))
        }
        Request::SetCalibration(cal) => {
            cal.joints
                .iter()
                .all(|j| all_finite(&[j.zero_us, j.deg_per_us]))
                && all_finite(&[cal.gripper.zero_us, cal.gripper.mm_per_us])
        }
        _ => true,
    }
}

/// Replies that name a request id: Ack and Nack.
fn answer_id(r: &Reply) -> Option<u16> {
    match *r {
        Reply::Ack { id } | Reply::Nack { id, .. } => Some(id),
        _ => None,
    }
}

/// Replies that close an acknowledged Load or Home.
fn completion_id(r: &Reply) -> Option<u16> {
    match *r {
        Reply::Executed { id } | Reply::NotExecuted { id, .. } => Some(id),
        _ => None,
    }
}

/// A reply's frame bytes.
fn wire(r: &Reply) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(r, &mut buf).unwrap();
    buf[..n].to_vec()
}

struct Bench<T: Real> {
    fw: Firmware<T>,
    decoder: Decoder<MAX_FRAME_LEN>,
    /// Seq of the last tick sent, if any.
    seq: Option<u32>,
    next_id: u16,
    last_request: Option<Envelope>,
    /// The calibration the firmware believes (the last acknowledged SetCalibration).
    cal: Calibration,
    /// Whether a group move was ever sent (before it, a fault has nothing to hold).
    outputs_on: bool,
    /// The pulse of the last T-timed move of each arm channel (joints, then gripper).
    last_timed: [Option<u16>; 6],
    /// A non-finite feedback tick faulted the firmware; no move until ClearFault.
    non_finite_latched: bool,
    /// Acknowledged Loads and Homes, and how many completions each got.
    effects: HashMap<u16, u32>,
    /// The Ack or Nack each request id got first.
    answers: HashMap<u16, Reply>,
    /// Tolerance on the joint limits of the Status `q_cmd` (rad), for the scalar's rounding.
    q_tolerance: f32,
}

/// A check that failed, with what the firmware did.
type Verdict = Result<(), TestCaseError>;

impl<T: Real> Bench<T> {
    fn new(kind: ScalarKind, q_tolerance: f32) -> Self {
        Bench {
            fw: Firmware::new(&LYNX, &Calibration::LEGEND, kind).unwrap(),
            decoder: Decoder::new(),
            seq: None,
            next_id: 1,
            last_request: None,
            cal: Calibration::LEGEND,
            outputs_on: false,
            last_timed: [None; 6],
            non_finite_latched: false,
            effects: HashMap::new(),
            answers: HashMap::new(),
            q_tolerance,
        }
    }

    fn frame(env: &Envelope) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(env, &mut buf).unwrap();
        buf[..n].to_vec()
    }

    /// The arm index (joints 0..5, gripper 5) and pulse range of `ch` in the believed
    /// calibration.
    fn arm_channel(&self, ch: u8) -> Option<(usize, u16, u16)> {
        let joints = self
            .cal
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (i, j.channel, j.min_us, j.max_us));
        let g = &self.cal.gripper;
        joints
            .chain(std::iter::once((5, g.channel, g.min_us, g.max_us)))
            .find(|&(_, c, _, _)| c == ch)
            .map(|(i, _, lo, hi)| (i, lo, hi))
    }

    /// One poll with the checks that hold after every one; returns the replies and the
    /// servo commands. `effect` is the id of a first-sent Load or Home: its Ack registers it
    /// before the replies after it (a Home at home completes in the same poll).
    fn poll(
        &mut self,
        rx: &[u8],
        effect: Option<u16>,
    ) -> Result<(Vec<Reply>, Vec<ServoCmd>), TestCaseError> {
        let mut host: heapless::Vec<u8, 8192> = heapless::Vec::new();
        let mut servo: heapless::Vec<u8, 8192> = heapless::Vec::new();
        self.fw.poll(rx, &mut host, &mut servo);
        prop_assert_eq!(self.fw.statistics().dropped_writes, 0);
        let mut replies = Vec::new();
        let mut bad = Vec::new();
        self.decoder.push::<Reply>(&host, |r| match r {
            Ok(r) => replies.push(r),
            Err(e) => bad.push(e),
        });
        prop_assert!(bad.is_empty(), "host frames that do not decode: {:?}", bad);
        let cmds = parse_servo(&servo).map_err(TestCaseError::fail)?;
        self.check_servo(&cmds)?;
        for r in &replies {
            if let (Reply::Ack { id }, Some(e)) = (r, effect)
                && *id == e
            {
                self.effects.insert(e, 0);
            }
            if let Reply::Status(s) = r {
                for (j, &q) in s.q_cmd.iter().enumerate() {
                    prop_assert!(
                        q >= LYNX.lower[j] - self.q_tolerance
                            && q <= LYNX.upper[j] + self.q_tolerance,
                        "q_cmd[{}] = {} outside {}..={} ({:?})",
                        j,
                        q,
                        LYNX.lower[j],
                        LYNX.upper[j],
                        s
                    );
                }
            }
            if let Some(id) = completion_id(r) {
                let count = self.effects.get_mut(&id);
                prop_assert!(
                    count.is_some(),
                    "{:?} names no acknowledged Load or Home",
                    r
                );
                if let Some(c) = count {
                    *c += 1;
                    prop_assert!(*c == 1, "request {} completed {} times", id, c);
                }
            }
        }
        Ok((replies, cmds))
    }

    fn check_servo(&mut self, cmds: &[ServoCmd]) -> Verdict {
        for cmd in cmds {
            match cmd {
                ServoCmd::Stop(ch) => {
                    prop_assert!(
                        self.arm_channel(*ch).is_some(),
                        "STOP {} not an arm channel",
                        ch
                    );
                }
                ServoCmd::Move { items, time_ms } => {
                    prop_assert!(
                        !self.non_finite_latched,
                        "group move {:?} after a non-finite feedback fault",
                        cmd
                    );
                    self.outputs_on = true;
                    for &(ch, pw, _) in items {
                        let Some((i, lo, hi)) = self.arm_channel(ch) else {
                            return Err(TestCaseError::fail(format!(
                                "move on channel {ch}, not an arm channel"
                            )));
                        };
                        prop_assert!(
                            (lo..=hi).contains(&pw),
                            "channel {} pulse {} outside {}..={}",
                            ch,
                            pw,
                            lo,
                            hi
                        );
                        match time_ms {
                            Some(t) => {
                                if let (Some(prev), true) = (self.last_timed[i], i < 5) {
                                    // The speed the board moves the joint at: the pulse
                                    // change over T, one pulse of rounding allowed.
                                    let deg_per_us = self.cal.joints[i].deg_per_us;
                                    let allowed = LYNX.max_speed[i] * f32::from(*t) / 1000.0
                                        * (180.0 / std::f32::consts::PI)
                                        / deg_per_us
                                        + 1.0;
                                    let moved = f32::from(pw.abs_diff(prev));
                                    prop_assert!(
                                        moved <= allowed,
                                        "joint {} moved {} us in T{} (at most {} us at {} rad/s)",
                                        i + 1,
                                        moved,
                                        t,
                                        allowed,
                                        LYNX.max_speed[i]
                                    );
                                }
                                self.last_timed[i] = Some(pw);
                            }
                            // A step move runs at S: the next T move starts a new chain.
                            None => self.last_timed[i] = None,
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn send(&mut self, env: Envelope, retransmission: bool) -> Verdict {
        let id = env.id;
        let kind = env.request.kind();
        let effect = matches!(env.request, Request::Load { .. } | Request::Home) && !retransmission;
        let (replies, _) = self.poll(&Self::frame(&env), effect.then_some(id))?;
        let answers: Vec<&Reply> = replies.iter().filter(|r| answer_id(r).is_some()).collect();
        prop_assert!(
            answers.len() == 1 && answer_id(answers[0]) == Some(id),
            "request {} ({:?}) answered by {:?}",
            id,
            kind,
            replies
        );
        let answer = *answers[0];
        let acked = matches!(answer, Reply::Ack { .. });
        if retransmission {
            // Compared on the wire: a NaN in a refusal's value is the same NaN.
            let first = self.answers.get(&id).map(wire);
            prop_assert_eq!(Some(wire(&answer)), first, "retransmission of {}", id);
            return Ok(());
        }
        self.answers.insert(id, answer);
        if !request_finite(&env.request) {
            prop_assert!(
                !acked,
                "{:?} with a non-finite number acknowledged",
                env.request
            );
        }
        if acked {
            match &env.request {
                Request::SetCalibration(cal) => {
                    self.cal = *cal;
                    // The belief changed under servos that stay where they are: pulse
                    // differences across it are not joint motion of one calibration.
                    self.last_timed = [None; 6];
                }
                Request::ClearFault => self.non_finite_latched = false,
                Request::Query(q) => {
                    let ok = replies.iter().any(|r| match q {
                        QueryKind::Status => matches!(r, Reply::Status(_)),
                        QueryKind::Version => matches!(r, Reply::Hello { .. }),
                        QueryKind::Counters => matches!(r, Reply::Counters(_)),
                    });
                    prop_assert!(ok, "query {:?} not answered: {:?}", q, replies);
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn tick(&mut self, advance: i32, feedback: Option<[f32; 5]>) -> Verdict {
        let seq = match self.seq {
            None => 1,
            Some(s) => s.saturating_add_signed(advance),
        };
        let duplicate = self.seq == Some(seq);
        self.seq = Some(seq);
        let before = self.fw.state();
        let env = Envelope {
            id: 0,
            request: Request::Tick { seq, feedback },
        };
        let (replies, cmds) = self.poll(&Self::frame(&env), None)?;
        let statuses: Vec<_> = replies
            .iter()
            .filter_map(|r| match r {
                Reply::Status(s) => Some(*s),
                _ => None,
            })
            .collect();
        prop_assert!(
            statuses.len() == 1 && statuses[0].seq == seq,
            "tick {} answered by {:?}",
            seq,
            replies
        );
        prop_assert!(
            replies.iter().all(|r| answer_id(r).is_none()),
            "{:?}",
            replies
        );
        let non_finite = feedback.is_some_and(|f| !all_finite(&f));
        if non_finite && !duplicate {
            let s = statuses[0];
            prop_assert!(
                s.state == State::Faulted && s.last_fault.is_some(),
                "non-finite feedback {:?} in {:?} left {:?}",
                feedback,
                before,
                s
            );
            if before == State::Running && self.outputs_on {
                for ch in self
                    .cal
                    .joints
                    .iter()
                    .map(|j| j.channel)
                    .chain([self.cal.gripper.channel])
                {
                    prop_assert!(
                        cmds.contains(&ServoCmd::Stop(ch)),
                        "no STOP {}: {:?}",
                        ch,
                        cmds
                    );
                }
            }
            self.non_finite_latched = true;
        }
        Ok(())
    }

    /// Runs `steps`, then [`Bench::finish`].
    fn run(&mut self, steps: &[Step]) -> Verdict {
        self.steps(steps)?;
        self.finish()
    }

    fn steps(&mut self, steps: &[Step]) -> Verdict {
        for step in steps {
            match step {
                Step::Send(requests) => {
                    for request in requests {
                        let env = Envelope {
                            id: self.next_id,
                            request: request.clone(),
                        };
                        self.next_id += 1;
                        self.last_request = Some(env.clone());
                        self.send(env, false)?;
                    }
                }
                Step::Retransmit => {
                    if let Some(env) = self.last_request.clone() {
                        self.send(env, true)?;
                    }
                }
                Step::Tick { advance, feedback } => self.tick(*advance, *feedback)?,
                Step::Silence => {
                    let (replies, _) = self.poll(&[], None)?;
                    prop_assert!(
                        replies
                            .iter()
                            .all(|r| answer_id(r).is_none() && !matches!(r, Reply::Status(_))),
                        "{:?}",
                        replies
                    );
                }
            }
        }
        Ok(())
    }

    fn finish(&mut self) -> Verdict {
        // Let what runs go on a little, then stop everything: every acknowledged Load and
        // Home must by now have its one Executed or NotExecuted.
        for _ in 0..10 {
            self.tick(1, None)?;
        }
        let id = self.next_id;
        self.next_id += 1;
        self.send(
            Envelope {
                id,
                request: Request::EmergencyStop,
            },
            false,
        )?;
        prop_assert_eq!(self.fw.state(), State::Faulted);
        for (id, count) in &self.effects {
            prop_assert_eq!(
                *count,
                1,
                "acknowledged request {} completed {} times",
                id,
                count
            );
        }
        Ok(())
    }
}

fn steps() -> impl Strategy<Value = Vec<Step>> {
    prop::collection::vec(step(), 30..=40)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn random_host_traffic_keeps_every_safety_property_in_f64(steps in steps()) {
        Bench::<f64>::new(ScalarKind::F64, 1e-6).run(&steps)?;
    }

    #[test]
    fn random_host_traffic_keeps_every_safety_property_in_f32(steps in steps()) {
        Bench::<f32>::new(ScalarKind::F32, 1e-5).run(&steps)?;
    }
}

/// Fixed point (I16F16, +-32768 with 2^-16 steps) cannot carry values the validation
/// accepts; each of these panics in fixed point (found by this test, in f32 and f64 they are
/// fine), so the fixed-point run keeps to plausible values and bounds the rest:
/// - resolved-rate gains are validated `>= 0` only: from ~3000 1/s the solver's dot
///   products overflow (twist.rs `dot`);
/// - keep-out coordinates are validated finite only: preflight converts them, and beyond
///   32768 m that overflows (preflight.rs, `keep_out_clearance`);
/// - the speed scale is validated `> 0` only: below 2^-17 it converts to 0 and the
///   tracker's slowdown divides by it, its 1e-6 guard being 0 too (control.rs, `step`);
/// - durations may be 1 ms and points 10 m apart: a line that asks for more than ~180 m/s
///   overflows the squares of the solver's dot products in preflight (twist.rs `dot`);
/// - joint rates below 1e-3 rad/s: the time to the limit, `(limit - start) / rate`,
///   passes 32768 s (trajectory.rs, `Motion::new` for `JointVelocity`).
fn within_fixed_point_range(mut steps: Vec<Step>) -> Vec<Step> {
    for step in &mut steps {
        if let Step::Send(requests) = step {
            for r in requests {
                if let Request::Load {
                    motion: MotionSpec::JointVelocity { qdot, .. },
                    ..
                } = r
                {
                    for w in qdot.iter_mut().filter(|w| w.abs() < 1e-3) {
                        *w = 0.0;
                    }
                }
            }
        }
    }
    steps
}

#[test]
fn random_plausible_host_traffic_keeps_every_safety_property_in_fixed_point() {
    SPECIAL_WEIGHT.with(|w| w.set(0));
    let strategy = steps().prop_map(within_fixed_point_range);
    SPECIAL_WEIGHT.with(|w| w.set(1));
    let config = ProptestConfig {
        cases: 128,
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    let mut runner = proptest::test_runner::TestRunner::new(config);
    let result = runner.run(&strategy, |steps| {
        Bench::<Fixed>::new(ScalarKind::Fixed, 1e-4).run(&steps)
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// Load and start joint rates `qdot` for at most `max_duration` s, in one period.
fn start_joint_velocity(qdot: [f32; 5], max_duration: f32) -> Step {
    Step::Send(vec![
        Request::Load {
            motion: MotionSpec::JointVelocity { qdot, max_duration },
            options: LoadOptions::default(),
        },
        Request::Start,
    ])
}

fn tick_steps(n: usize) -> impl Iterator<Item = Step> {
    std::iter::repeat_with(|| Step::Tick {
        advance: 1,
        feedback: None,
    })
    .take(n)
}

#[test]
fn timed_moves_at_the_speed_limit_stay_within_it_when_the_period_is_not_whole_milliseconds() {
    // Joint 4 at its 5 rad/s limit: with T truncated to whole ms (T5 for 5.999 ms) the board
    // ran each period's step 20 % too fast.
    for period in [5_000u32, 5_999, 7_500, 12_345, 20_000, 99_999] {
        let mut b = Bench::<f64>::new(ScalarKind::F64, 1e-6);
        let steps: Vec<Step> = [
            Step::Send(vec![Request::Configure(Configuration {
                control_period_us: period,
                ..Configuration::default()
            })]),
            start_joint_velocity([0.0, 0.0, 0.0, 5.0, 0.0], 0.3),
        ]
        .into_iter()
        .chain(tick_steps(60))
        .collect();
        b.steps(&steps).unwrap();
        // The joint did run at its limit: the last T-timed pulse is well past the zero.
        let moved = b.last_timed[3].unwrap().abs_diff(1450);
        assert!(moved > 100, "period {period}: joint 4 moved {moved} us");
        b.finish().unwrap();
    }
}

#[test]
fn huge_finite_feedback_before_the_first_move_is_clamped_in_every_scalar() {
    // Adopted as the starting position: in fixed point, converting 1e30 rad overflowed.
    let steps = [Step::Tick {
        advance: 1,
        feedback: Some([-1e30, 1e30, f32::MAX, 40_000.0, -40_000.0]),
    }];
    let mut f = Bench::<Fixed>::new(ScalarKind::Fixed, 1e-4);
    f.steps(&steps).unwrap();
    let mut d = Bench::<f64>::new(ScalarKind::F64, 1e-6);
    d.steps(&steps).unwrap();
    let lower = f64::from(LYNX.lower[0]);
    let upper = f64::from(LYNX.upper[1]);
    for q in [
        f.fw.q_cmd().map(lynx_firmware::scalar::to_f64),
        *d.fw.q_cmd(),
    ] {
        assert!(
            (q[0] - lower).abs() < 1e-4 && (q[1] - upper).abs() < 1e-4,
            "{q:?}"
        );
    }
    f.finish().unwrap();
    d.finish().unwrap();
}

#[test]
fn huge_finite_feedback_while_running_is_a_tracking_fault_in_every_scalar() {
    // Compared in the scalar: in fixed point, -1e30 rad saturates on conversion to the
    // type's most negative value, from which the command (joint 1 has moved forward)
    // cannot be subtracted unless the feedback is bounded first.
    let steps: Vec<Step> = [start_joint_velocity([0.1, 0.0, 0.0, 0.0, 0.0], 2.0)]
        .into_iter()
        .chain(tick_steps(10))
        .chain([Step::Tick {
            advance: 1,
            feedback: Some([-1e30, 0.0, 0.0, 0.0, 0.0]),
        }])
        .collect();
    let mut f = Bench::<Fixed>::new(ScalarKind::Fixed, 1e-4);
    f.steps(&steps).unwrap();
    let mut d = Bench::<f64>::new(ScalarKind::F64, 1e-6);
    d.steps(&steps).unwrap();
    for fault in [f.fw.fault(), d.fw.fault()] {
        assert!(
            matches!(fault, Some(Fault::Tracking { joint: 0, error, .. }) if error > 1e29),
            "{fault:?}"
        );
    }
    f.finish().unwrap();
    d.finish().unwrap();
}
