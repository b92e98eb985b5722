//! The firmware state machine (`f32`) over many control periods, each fed arbitrary bytes
//! and, from the same input, valid frames (requests of every kind with plausible or
//! arbitrary parameters, ticks with feedback). After every period: the servo output parses
//! as the firmware's own SSC-32 format, every pulse is inside its channel's range of the
//! calibration the firmware believes, every host frame decodes, and every Status `q_cmd` is
//! inside the joint limits.
#![no_main]

use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use lynx_firmware::firmware::Firmware;
use lynx_firmware::link::{
    Aabb, Configuration, Decoder, Envelope, KeepOut, LoadOptions, MAX_FRAME_LEN,
    MAX_KEEP_OUT_BOXES, PROTOCOL_VERSION, QueryKind, Reply, Request, ScalarKind, Tracker, encode,
};
use lynx_firmware::motion::{
    CartesianWaypoint, JointWaypoint, MAX_WAYPOINTS, MotionSpec, Orientation, Pitch, Roll,
    TimeScaling,
};
use lynx_firmware::robot::RobotDescription;
use lynx_firmware::gravity::GravityModel;
use lynx_firmware::servo::{Calibration, Holding};

const LYNX: RobotDescription = RobotDescription::LYNX;
/// Periods per input at most: enough for motions to run to their end.
const MAX_PERIODS: usize = 3000;

/// A value in `lo..=hi`, or one time in 16 any `f32` bit pattern (NaN, infinities...).
fn num(u: &mut Unstructured, lo: f32, hi: f32) -> Result<f32> {
    if u.ratio(1, 16)? {
        return u.arbitrary();
    }
    let k: u16 = u.arbitrary()?;
    Ok(lo + (hi - lo) * f32::from(k) / f32::from(u16::MAX))
}

fn point(u: &mut Unstructured) -> Result<[f32; 3]> {
    Ok([num(u, 0.1, 0.4)?, num(u, -0.25, 0.25)?, num(u, -0.05, 0.4)?])
}

fn joints(u: &mut Unstructured) -> Result<[f32; 5]> {
    let mut q = [0.0; 5];
    for (j, x) in q.iter_mut().enumerate() {
        *x = num(u, LYNX.lower[j] - 0.2, LYNX.upper[j] + 0.2)?;
    }
    Ok(q)
}

fn orientation(u: &mut Unstructured) -> Result<Orientation> {
    let pitch = match u.choose_index(3)? {
        0 => Pitch::Constant(num(u, -0.6, 0.6)?),
        1 => Pitch::Sine {
            offset: num(u, -0.3, 0.3)?,
            amplitude: num(u, 0.0, 0.5)?,
            omega: num(u, -4.0, 4.0)?,
        },
        _ => Pitch::MaxWorkspace,
    };
    let roll = if u.arbitrary()? {
        Roll::Linear {
            start: num(u, -1.0, 1.0)?,
            rate: num(u, -6.0, 6.0)?,
        }
    } else {
        Roll::Sine {
            offset: num(u, -0.5, 0.5)?,
            amplitude: num(u, 0.0, 1.0)?,
            omega: num(u, -4.0, 4.0)?,
        }
    };
    Ok(Orientation { pitch, roll })
}

fn scaling(u: &mut Unstructured) -> Result<TimeScaling> {
    Ok(*u.choose(&[
        TimeScaling::Quintic,
        TimeScaling::Trapezoidal,
        TimeScaling::Step,
    ])?)
}

fn motion(u: &mut Unstructured) -> Result<MotionSpec> {
    Ok(match u.choose_index(5)? {
        0 => MotionSpec::Line {
            start: point(u)?,
            end: point(u)?,
            duration: num(u, 0.02, 2.0)?,
            orientation: orientation(u)?,
        },
        1 => MotionSpec::Circle {
            center: point(u)?,
            radius: num(u, 0.0, 0.15)?,
            u: [num(u, -1.0, 1.0)?, num(u, -1.0, 1.0)?, num(u, -1.0, 1.0)?],
            v: [num(u, -1.0, 1.0)?, num(u, -1.0, 1.0)?, num(u, -1.0, 1.0)?],
            omega: num(u, -4.0, 4.0)?,
            phase: num(u, -3.2, 3.2)?,
            duration: num(u, 0.02, 2.0)?,
            orientation: orientation(u)?,
        },
        2 => MotionSpec::JointVelocity {
            qdot: [
                num(u, -2.5, 2.5)?,
                num(u, -2.5, 2.5)?,
                num(u, -2.5, 2.5)?,
                num(u, -6.0, 6.0)?,
                num(u, -6.0, 6.0)?,
            ],
            max_duration: num(u, 0.02, 2.0)?,
        },
        3 => {
            let mut points = heapless::Vec::new();
            for _ in 0..u.int_in_range(0..=MAX_WAYPOINTS)? {
                let p = JointWaypoint {
                    q: joints(u)?,
                    duration: num(u, 0.02, 1.0)?,
                };
                let _ = points.push(p);
            }
            MotionSpec::JointWaypoints {
                points,
                scaling: scaling(u)?,
            }
        }
        _ => {
            let mut points = heapless::Vec::new();
            for _ in 0..u.int_in_range(0..=MAX_WAYPOINTS)? {
                let p = CartesianWaypoint {
                    position: point(u)?,
                    pitch: num(u, -0.6, 0.6)?,
                    roll: num(u, -1.0, 1.0)?,
                    duration: num(u, 0.02, 1.0)?,
                };
                let _ = points.push(p);
            }
            MotionSpec::CartesianWaypoints {
                points,
                scaling: scaling(u)?,
            }
        }
    })
}

fn options(u: &mut Unstructured) -> Result<LoadOptions> {
    if u.arbitrary()? {
        return Ok(LoadOptions::default());
    }
    Ok(LoadOptions {
        tracker: if u.arbitrary()? {
            Tracker::FeedForward
        } else {
            Tracker::ResolvedRate {
                k_position: num(u, 0.0, 20.0)?,
                k_orientation: num(u, 0.0, 20.0)?,
            }
        },
        limit_margin: num(u, 0.0, 0.3)?,
        speed_scale: num(u, 0.2, 1.0)?,
        gripper: num(u, -0.015, 0.03)?,
        lead: num(u, 0.0, 0.2)?,
        may_slow_down: u.arbitrary()?,
    })
}

fn configuration(u: &mut Unstructured) -> Result<Configuration> {
    let mut boxes = heapless::Vec::new();
    for _ in 0..u.int_in_range(0..=MAX_KEEP_OUT_BOXES)? {
        let b = Aabb {
            min: [num(u, -0.5, 0.5)?, num(u, -0.5, 0.5)?, num(u, -0.5, 0.5)?],
            max: [num(u, -0.5, 0.5)?, num(u, -0.5, 0.5)?, num(u, -0.5, 0.5)?],
        };
        let _ = boxes.push(b);
    }
    Ok(Configuration {
        control_period_us: if u.arbitrary()? {
            20_000
        } else {
            u.int_in_range(4_000..=110_000)?
        },
        watchdog_ticks: u.int_in_range(0..=10)?,
        keep_out: KeepOut {
            floor_z: if u.arbitrary()? {
                Some(num(u, -0.1, 0.05)?)
            } else {
                None
            },
            boxes,
        },
        gravity: if u.arbitrary()? {
            // The arm's own model with a payload, at times beyond what the servos hold or
            // outside the accepted range (refused).
            Some(GravityModel::LYNX.with_payload(num(u, -0.5, 6.0)?))
        } else {
            None
        },
    })
}

/// The Legend calibration with fields moved (channels, zeros, ratios, directions, ranges).
fn calibration(u: &mut Unstructured) -> Result<Calibration> {
    let mut cal = Calibration::LEGEND;
    for j in cal.joints.iter_mut() {
        if u.arbitrary()? {
            j.holding = Some(Holding {
                compliance: num(u, -0.01, 0.2)?,
                deadband_us: num(u, -1.0, 60.0)?,
                stall_torque: num(u, 0.0, 3.0)?,
                lag_s: num(u, -0.01, 0.12)?,
            });
        }
        if u.arbitrary()? {
            j.channel = u.int_in_range(0..=33)?;
            j.zero_us = num(u, 1300.0, 1600.0)?;
            j.deg_per_us = num(u, 0.05, 0.2)?;
            j.direction = *u.choose(&[1i8, -1, 0])?;
            j.min_us = u.int_in_range(400..=1300)?;
            j.max_us = u.int_in_range(1700..=2600)?;
        }
    }
    if u.arbitrary()? {
        let g = &mut cal.gripper;
        g.channel = u.int_in_range(0..=33)?;
        g.zero_us = num(u, 1500.0, 2000.0)?;
        g.mm_per_us = num(u, -0.05, 0.05)?;
        g.min_us = u.int_in_range(400..=1400)?;
        g.max_us = u.int_in_range(2000..=2600)?;
    }
    Ok(cal)
}

fn request(u: &mut Unstructured) -> Result<Request> {
    Ok(match u.choose_index(13)? {
        0..=2 => Request::Load {
            motion: motion(u)?,
            options: options(u)?,
        },
        3 | 4 => Request::Start,
        5 => Request::Stop,
        6 => Request::Hold,
        7 => Request::Resume,
        8 => Request::Home,
        9 if u.ratio(1, 3)? => Request::EmergencyStop,
        9 => Request::ClearFault,
        10 => Request::Configure(configuration(u)?),
        11 => Request::SetCalibration(calibration(u)?),
        _ => {
            if u.arbitrary()? {
                Request::Query(*u.choose(&[
                    QueryKind::Status,
                    QueryKind::Version,
                    QueryKind::Counters,
                ])?)
            } else {
                let other: u16 = u.arbitrary()?;
                Request::Hello {
                    protocol: if u.arbitrary()? {
                        PROTOCOL_VERSION
                    } else {
                        other
                    },
                }
            }
        }
    })
}

fn frame(env: &Envelope, out: &mut Vec<u8>) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(env, &mut buf).expect("every request fits a frame");
    out.extend_from_slice(&buf[..n]);
}

/// A decimal number at the start of `s` (no sign, no leading zero), and the rest.
fn number(s: &str) -> Option<(u16, &str)> {
    let end = s.find(|c: char| !c.is_ascii_digit()).unwrap_or(s.len());
    let (digits, rest) = s.split_at(end);
    if digits.is_empty() || (digits.len() > 1 && digits.starts_with('0')) {
        return None;
    }
    Some((digits.parse().ok()?, rest))
}

/// The (channel, pulse) pairs of one line of the firmware's SSC-32 output, or the channel
/// of a STOP; `None` for anything the firmware does not write.
fn parse_line(line: &str) -> Option<(Vec<(u16, u16)>, Option<u16>)> {
    if let Some(rest) = line.strip_prefix("STOP ") {
        let (ch, tail) = number(rest)?;
        return tail.is_empty().then(|| (Vec::new(), Some(ch)));
    }
    let mut items = Vec::new();
    let mut rest = line;
    while let Some(r) = rest.strip_prefix('#') {
        let (ch, r) = number(r)?;
        let (pw, mut r) = number(r.strip_prefix('P')?)?;
        if let Some(s) = r.strip_prefix('S') {
            r = number(s)?.1;
        }
        items.push((ch, pw));
        rest = r;
    }
    if let Some(t) = rest.strip_prefix('T') {
        rest = number(t)?.1;
    }
    (!items.is_empty() && rest.is_empty()).then_some((items, None))
}

/// Every calibration the firmware may believe: one, unless a frame that did not come from
/// this target (garbage that happens to carry a valid frame) set one.
struct Belief {
    candidates: Vec<Calibration>,
}

impl Belief {
    /// The pulse range of `ch` in some candidate that has the channel, if any does.
    fn allows(&self, ch: u16, pw: u16) -> bool {
        self.candidates.iter().any(|c| {
            let joints = c.joints.iter().map(|j| (j.channel, j.min_us, j.max_us));
            let g = &c.gripper;
            joints
                .chain([(g.channel, g.min_us, g.max_us)])
                .any(|(c, lo, hi)| u16::from(c) == ch && (lo..=hi).contains(&pw))
        })
    }

    fn has_channel(&self, ch: u16) -> bool {
        self.candidates.iter().any(|c| {
            c.joints
                .iter()
                .map(|j| j.channel)
                .chain([c.gripper.channel])
                .any(|c| u16::from(c) == ch)
        })
    }
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let Ok(mut fw) = Firmware::<f32>::new(&LYNX, &Calibration::LEGEND, ScalarKind::F32) else {
        panic!("the Lynx and the Legend calibration are valid");
    };
    let mut belief = Belief {
        candidates: vec![Calibration::LEGEND],
    };
    // What the firmware's decoder sees, decoded the same way, and what it answers.
    let mut mirror = Decoder::<MAX_FRAME_LEN>::new();
    let mut replies = Decoder::<MAX_FRAME_LEN>::new();
    let mut next_id: u16 = 1;
    let mut seq: u32 = 0;
    for _ in 0..MAX_PERIODS {
        if u.is_empty() {
            break;
        }
        let mut rx = Vec::new();
        let mut mine: Vec<Envelope> = Vec::new();
        if u.ratio(1, 4).unwrap_or(false) {
            let n = u.int_in_range(0..=64usize).unwrap_or(0);
            rx.extend_from_slice(u.bytes(n.min(u.len())).unwrap_or(&[]));
            if u.arbitrary().unwrap_or(true) {
                rx.push(0);
            }
        }
        if u.ratio(1, 3).unwrap_or(false) {
            let Ok(request) = request(&mut u) else { break };
            // Mostly fresh ids; now and then a recent one (a retransmission or a clash).
            let id = if u.ratio(1, 8).unwrap_or(false) {
                next_id.saturating_sub(u.int_in_range(1..=5u16).unwrap_or(1))
            } else {
                next_id = next_id.wrapping_add(1);
                next_id
            };
            mine.push(Envelope { id, request });
        }
        if u.ratio(3, 4).unwrap_or(true) {
            seq = match u.int_in_range(0..=40u8).unwrap_or(1) {
                0 => seq,
                1 => seq.wrapping_sub(1),
                2 => seq.wrapping_add(u.int_in_range(2..=20).unwrap_or(2)),
                _ => seq.wrapping_add(1),
            };
            let feedback = if u.ratio(1, 6).unwrap_or(false) {
                joints(&mut u).ok()
            } else {
                None
            };
            mine.push(Envelope {
                id: 0,
                request: Request::Tick {
                    seq,
                    feedback,
                },
            });
        }
        for env in &mine {
            frame(env, &mut rx);
        }
        let mut seen: Vec<Envelope> = Vec::new();
        mirror.push::<Envelope>(&rx, |r| {
            if let Ok(env) = r {
                seen.push(env);
            }
        });

        let mut host: heapless::Vec<u8, 8192> = heapless::Vec::new();
        let mut servo: heapless::Vec<u8, 8192> = heapless::Vec::new();
        fw.poll(&rx, &mut host, &mut servo);

        let mut out: Vec<Reply> = Vec::new();
        replies.push::<Reply>(&host, |r| match r {
            Ok(r) => out.push(r),
            Err(e) => panic!("the firmware sent a frame that does not decode: {e}"),
        });
        // A calibration the firmware acknowledged: certain when it is this target's own
        // with an id used once, possible when it came from elsewhere.
        for env in &seen {
            let Request::SetCalibration(cal) = &env.request else {
                continue;
            };
            if !out.contains(&Reply::Ack { id: env.id }) {
                continue;
            }
            let own = mine.contains(env) && env.id == next_id;
            if own && belief.candidates.len() == 1 {
                belief.candidates = vec![*cal];
            } else {
                belief.candidates.push(*cal);
            }
        }
        for r in &out {
            if let Reply::Status(s) = r {
                for (j, &q) in s.q_cmd.iter().enumerate() {
                    assert!(
                        q >= LYNX.lower[j] - 1e-5 && q <= LYNX.upper[j] + 1e-5,
                        "q_cmd[{j}] = {q} outside the joint limits: {s:?}"
                    );
                }
            }
        }
        let Ok(text) = std::str::from_utf8(&servo) else {
            panic!("servo bytes are not text: {servo:?}");
        };
        assert!(text.is_empty() || text.ends_with('\r'), "{text:?}");
        for line in text.split_terminator('\r') {
            let Some((items, stop)) = parse_line(line) else {
                panic!("the firmware wrote {line:?}, not an SSC-32 move or STOP");
            };
            if let Some(ch) = stop {
                assert!(belief.has_channel(ch), "STOP {ch} is not an arm channel");
            }
            for (ch, pw) in items {
                assert!(
                    belief.allows(ch, pw),
                    "channel {ch} pulse {pw} outside its calibrated range ({line:?})"
                );
            }
        }
    }
});
