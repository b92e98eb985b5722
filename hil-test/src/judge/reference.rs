//! The reference a run is judged against, sampled by the harness from the scenario's own
//! parameters: the line, circle and waypoint laws, the pitch and roll laws, the time
//! scalings, the constant joint rates up to the first limit. Nothing here calls the
//! firmware: its trajectory, IK and FK are what is being judged. The arm's geometry (the
//! shoulder height, the tool frame at q = 0, the joint limits, the forward kinematics of
//! joint-space motions) comes from the URDF through [`ArmModel`].
//!
//! Conventions (ARCHITECTURE.md, frames and units): positions in frame 0; the tool's
//! rotation is R0 Rx(theta) Ry(phi) Rz(psi) with theta = atan2(y, x) of the tool point,
//! phi the pitch and psi the roll.

use lynx_firmware::motion::TimeScaling;
use lynx_plant::ArmModel;

use crate::scenario::{Frame, KindName, MotionEntry, NamedPitch, PitchEntry, RollEntry};

type Mat3 = [[f64; 3]; 3];

/// The reference pose of the tool at one motion time, and the joints for joint motions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePose {
    /// Tool point in frame 0 (m).
    pub position: [f64; 3],
    /// Tool rotation in frame 0 (rows).
    pub rotation: Mat3,
    /// The joints, for joint-space motions (rad).
    pub q: Option<[f64; 5]>,
}

enum Path {
    Line {
        start: [f64; 3],
        end: [f64; 3],
    },
    Circle {
        center: [f64; 3],
        radius: f64,
        u: [f64; 3],
        v: [f64; 3],
        omega: f64,
        phase: f64,
    },
    CartesianWaypoints {
        points: Vec<([f64; 3], f64, f64, f64)>,
        scaling: TimeScaling,
    },
    JointVelocity {
        start: [f64; 5],
        qdot: [f64; 5],
    },
    JointWaypoints {
        points: Vec<([f64; 5], f64)>,
        scaling: TimeScaling,
    },
}

enum PitchLaw {
    Constant(f64),
    MaxWorkspace,
    Sine {
        offset: f64,
        amplitude: f64,
        omega: f64,
    },
}

enum RollLaw {
    Linear {
        start: f64,
        rate: f64,
    },
    Sine {
        offset: f64,
        amplitude: f64,
        omega: f64,
    },
}

/// One motion's reference.
pub struct Reference {
    path: Path,
    pitch: PitchLaw,
    roll: RollLaw,
    duration: f64,
    shoulder: f64,
    r0: Mat3,
    model: ArmModel,
}

fn f3(p: [f32; 3]) -> [f64; 3] {
    p.map(f64::from)
}

fn f5(p: [f32; 5]) -> [f64; 5] {
    p.map(f64::from)
}

impl Reference {
    /// The reference of `entry`, with the firmware commanding `q_start` when it was loaded
    /// (the start of a joint-velocity motion). `None` for an entry missing a key validation
    /// requires.
    pub fn new(entry: &MotionEntry, q_start: [f64; 5], model: &ArmModel) -> Option<Self> {
        let shoulder = model.shoulder_height();
        let dz = match entry.frame {
            Frame::Base => 0.0,
            Frame::Shoulder => shoulder,
        };
        let lift = |p: [f32; 3]| {
            let p = f3(p);
            [p[0], p[1], p[2] + dz]
        };
        let (path, duration) = match entry.kind {
            KindName::Line => (
                Path::Line {
                    start: lift(entry.start?),
                    end: lift(entry.end?),
                },
                f64::from(entry.duration?),
            ),
            KindName::Circle => (
                Path::Circle {
                    center: lift(entry.center?),
                    radius: f64::from(entry.radius?),
                    u: f3(entry.u?),
                    v: f3(entry.v?),
                    omega: f64::from(entry.omega?),
                    phase: f64::from(entry.phase.unwrap_or(0.0)),
                },
                f64::from(entry.duration?),
            ),
            KindName::CartesianWaypoints => {
                let points: Vec<_> = entry
                    .points
                    .as_ref()?
                    .iter()
                    .map(|p| {
                        let d = f64::from(p.duration);
                        (lift(p.position), f64::from(p.pitch), f64::from(p.roll), d)
                    })
                    .collect();
                let d = points.iter().skip(1).map(|p| p.3).sum();
                (
                    Path::CartesianWaypoints {
                        points,
                        scaling: entry.scaling?,
                    },
                    d,
                )
            }
            KindName::JointVelocity => {
                let qdot = f5(entry.qdot?);
                let d = first_limit(&q_start, &qdot, model, f64::from(entry.max_duration?));
                (
                    Path::JointVelocity {
                        start: q_start,
                        qdot,
                    },
                    d,
                )
            }
            KindName::JointWaypoints => {
                let points: Vec<_> = entry
                    .joint_points
                    .as_ref()?
                    .iter()
                    .map(|p| (f5(p.q), f64::from(p.duration)))
                    .collect();
                let d = points.iter().skip(1).map(|p| p.1).sum();
                (
                    Path::JointWaypoints {
                        points,
                        scaling: entry.scaling?,
                    },
                    d,
                )
            }
        };
        Some(Reference {
            path,
            pitch: pitch_law(entry.pitch.as_ref()),
            roll: roll_law(entry.roll.as_ref()),
            duration,
            shoulder,
            r0: model.tool_pose(&[0.0; 5]).rotation,
            model: model.clone(),
        })
    }

    /// The motion's duration (s): up to the first joint limit for constant joint rates.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The reference at motion time `t` (s), held at the start before 0 and at the end
    /// after the duration.
    pub fn sample(&self, t: f64) -> ReferencePose {
        let t = t.clamp(0.0, self.duration);
        match &self.path {
            Path::Line { start, end } => {
                let x = if self.duration > 0.0 {
                    t / self.duration
                } else {
                    1.0
                };
                let p = lerp3(start, end, x);
                self.cartesian(p, self.pitch_at(&p, t), self.roll_at(t))
            }
            Path::Circle {
                center,
                radius,
                u,
                v,
                omega,
                phase,
            } => {
                let (s, c) = (omega * t + phase).sin_cos();
                let p: [f64; 3] =
                    std::array::from_fn(|i| center[i] + radius * (c * u[i] + s * v[i]));
                self.cartesian(p, self.pitch_at(&p, t), self.roll_at(t))
            }
            Path::CartesianWaypoints { points, scaling } => {
                let (a, b, s) = waypoint(points, |p| p.3, *scaling, t);
                let p = lerp3(&a.0, &b.0, s);
                self.cartesian(p, a.1 + (b.1 - a.1) * s, a.2 + (b.2 - a.2) * s)
            }
            Path::JointVelocity { start, qdot } => {
                self.joint(std::array::from_fn(|i| start[i] + qdot[i] * t))
            }
            Path::JointWaypoints { points, scaling } => {
                let (a, b, s) = waypoint(points, |p| p.1, *scaling, t);
                self.joint(std::array::from_fn(|i| a.0[i] + (b.0[i] - a.0[i]) * s))
            }
        }
    }

    fn pitch_at(&self, p: &[f64; 3], t: f64) -> f64 {
        match self.pitch {
            PitchLaw::Constant(x) => x,
            // The approach axis through the shoulder (ARCHITECTURE.md, erratum 9).
            PitchLaw::MaxWorkspace => (p[2] - self.shoulder).atan2(p[0].hypot(p[1])),
            PitchLaw::Sine {
                offset,
                amplitude,
                omega,
            } => offset + amplitude * (omega * t).sin(),
        }
    }

    fn roll_at(&self, t: f64) -> f64 {
        match self.roll {
            RollLaw::Linear { start, rate } => start + rate * t,
            RollLaw::Sine {
                offset,
                amplitude,
                omega,
            } => offset + amplitude * (omega * t).sin(),
        }
    }

    fn cartesian(&self, p: [f64; 3], pitch: f64, roll: f64) -> ReferencePose {
        let theta = p[1].atan2(p[0]);
        let r = mul(
            &mul(&mul(&self.r0, &rot_x(theta)), &rot_y(pitch)),
            &rot_z(roll),
        );
        ReferencePose {
            position: p,
            rotation: r,
            q: None,
        }
    }

    fn joint(&self, q: [f64; 5]) -> ReferencePose {
        let pose = self.model.tool_pose(&q);
        ReferencePose {
            position: pose.translation,
            rotation: pose.rotation,
            q: Some(q),
        }
    }
}

fn pitch_law(p: Option<&PitchEntry>) -> PitchLaw {
    match p {
        None => PitchLaw::Constant(0.0),
        Some(PitchEntry::Constant(x)) => PitchLaw::Constant(f64::from(*x)),
        Some(PitchEntry::Named(NamedPitch::MaxWorkspace)) => PitchLaw::MaxWorkspace,
        Some(PitchEntry::Sine { sine }) => PitchLaw::Sine {
            offset: f64::from(sine.offset),
            amplitude: f64::from(sine.amplitude),
            omega: f64::from(sine.omega),
        },
    }
}

fn roll_law(r: Option<&RollEntry>) -> RollLaw {
    match r {
        None => RollLaw::Linear {
            start: 0.0,
            rate: 0.0,
        },
        Some(RollEntry::Constant(x)) => RollLaw::Linear {
            start: f64::from(*x),
            rate: 0.0,
        },
        Some(RollEntry::Linear { linear }) => RollLaw::Linear {
            start: f64::from(linear.start),
            rate: f64::from(linear.rate),
        },
        Some(RollEntry::Sine { sine }) => RollLaw::Sine {
            offset: f64::from(sine.offset),
            amplitude: f64::from(sine.amplitude),
            omega: f64::from(sine.omega),
        },
    }
}

/// The time the first joint reaches its URDF limit at constant rates, at most `max`.
fn first_limit(q0: &[f64; 5], qdot: &[f64; 5], model: &ArmModel, max: f64) -> f64 {
    let limits = model.limits();
    (0..5)
        .filter(|&i| qdot[i] != 0.0)
        .map(|i| {
            let limit = if qdot[i] > 0.0 {
                limits.upper[i]
            } else {
                limits.lower[i]
            };
            (limit - q0[i]).abs() / qdot[i].abs()
        })
        .fold(max, f64::min)
}

/// The segment of waypoints holding time `t`: its two ends and the scaled progress s.
fn waypoint<P>(
    points: &[P],
    duration: impl Fn(&P) -> f64,
    scaling: TimeScaling,
    t: f64,
) -> (&P, &P, f64) {
    let mut start = 0.0;
    for i in 1..points.len() {
        let d = duration(&points[i]);
        if t <= start + d || i + 1 == points.len() {
            return (&points[i - 1], &points[i], scaled(scaling, t - start, d));
        }
        start += d;
    }
    (&points[0], &points[0], 0.0)
}

/// Progress s in [0, 1] along a segment of length `d` at local time `tau`.
fn scaled(scaling: TimeScaling, tau: f64, d: f64) -> f64 {
    let x = if d > 0.0 {
        (tau / d).clamp(0.0, 1.0)
    } else {
        1.0
    };
    match scaling {
        TimeScaling::Quintic => x * x * x * (10.0 - 15.0 * x + 6.0 * x * x),
        // A quarter accelerating, a half cruising at 4/3, a quarter decelerating.
        TimeScaling::Trapezoidal => {
            let v = 4.0 / 3.0;
            if x < 0.25 {
                v * x * x / 0.5
            } else if x > 0.75 {
                1.0 - v * (1.0 - x) * (1.0 - x) / 0.5
            } else {
                v * (x - 0.125)
            }
        }
        // Position control: the target jumps at the segment's start.
        TimeScaling::Step => {
            if tau > 0.0 {
                1.0
            } else {
                0.0
            }
        }
    }
}

fn lerp3(a: &[f64; 3], b: &[f64; 3], x: f64) -> [f64; 3] {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * x)
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|r| std::array::from_fn(|c| (0..3).map(|k| a[r][k] * b[k][c]).sum()))
}

fn rot_x(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

fn rot_y(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

fn rot_z(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// |v|.
pub fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// |a - b|.
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    norm(&std::array::from_fn(|i| a[i] - b[i]))
}

/// The rotation a b^T as its skew part's vector (2 sin(angle) times the axis) and its angle:
/// trace(a b^T) = 1 + 2 cos(angle), and the skew part keeps it accurate near 0.
fn relative_rotation(a: &Mat3, b: &Mat3) -> ([f64; 3], f64) {
    let m: Mat3 =
        std::array::from_fn(|r| std::array::from_fn(|c| (0..3).map(|k| a[r][k] * b[c][k]).sum()));
    let tr = m[0][0] + m[1][1] + m[2][2];
    let vee = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]];
    (vee, norm(&vee).atan2(tr - 1.0))
}

/// The angle of the rotation between `a` and `b` (rad).
pub fn angle_between(a: &Mat3, b: &Mat3) -> f64 {
    relative_rotation(a, b).1
}

/// The rotation from `b` to `a` as a vector in frame 0: axis times angle (rad) of a b^T.
pub fn rotation_vector(a: &Mat3, b: &Mat3) -> [f64; 3] {
    let (vee, angle) = relative_rotation(a, b);
    let s = norm(&vee);
    if s < 1e-15 {
        return [0.0; 3];
    }
    vee.map(|x| x / s * angle)
}
