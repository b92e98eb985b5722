//! From a scenario to what the firmware and the plant are given: motion specs in frame 0,
//! load options, keep-out zones, the plant's configuration.

use anyhow::{Result, bail};
use lynx_firmware::link::{Aabb, KeepOut, LoadOptions, Tracker};
use lynx_firmware::motion::{MAX_WAYPOINTS, MotionSpec, Orientation, Pitch, Roll};
use lynx_firmware::robot::RobotDescription;
use lynx_plant::{Obstacle, PlantConfig, Shape};

use super::{
    Frame, KindName, MotionEntry, NamedPitch, PitchEntry, RollEntry, Scenario, TrackerChoice,
};

fn pitch_of(p: &PitchEntry) -> Pitch {
    match *p {
        PitchEntry::Constant(x) => Pitch::Constant(x),
        PitchEntry::Named(NamedPitch::MaxWorkspace) => Pitch::MaxWorkspace,
        PitchEntry::Sine { sine } => Pitch::Sine {
            offset: sine.offset,
            amplitude: sine.amplitude,
            omega: sine.omega,
        },
    }
}

fn roll_of(r: &RollEntry) -> Roll {
    match *r {
        RollEntry::Constant(x) => Roll::Linear {
            start: x,
            rate: 0.0,
        },
        RollEntry::Linear { linear } => Roll::Linear {
            start: linear.start,
            rate: linear.rate,
        },
        RollEntry::Sine { sine } => Roll::Sine {
            offset: sine.offset,
            amplitude: sine.amplitude,
            omega: sine.omega,
        },
    }
}

fn need<T: Copy>(kind: KindName, key: &str, v: Option<T>) -> Result<T> {
    v.ok_or_else(|| anyhow::anyhow!("kind \"{}\" needs `{key}`", kind.name()))
}

impl MotionEntry {
    fn present(&self) -> [(&'static str, bool); 16] {
        [
            ("start", self.start.is_some()),
            ("end", self.end.is_some()),
            ("duration", self.duration.is_some()),
            ("center", self.center.is_some()),
            ("radius", self.radius.is_some()),
            ("u", self.u.is_some()),
            ("v", self.v.is_some()),
            ("omega", self.omega.is_some()),
            ("phase", self.phase.is_some()),
            ("pitch", self.pitch.is_some()),
            ("roll", self.roll.is_some()),
            ("qdot", self.qdot.is_some()),
            ("max_duration", self.max_duration.is_some()),
            ("joint_points", self.joint_points.is_some()),
            ("points", self.points.is_some()),
            ("scaling", self.scaling.is_some()),
        ]
    }

    /// The motion as the firmware receives it: frame 0, `MotionSpec`.
    pub fn spec(&self, robot: &RobotDescription) -> Result<MotionSpec> {
        let kind = self.kind;
        for (key, set) in self.present() {
            if set && !kind.keys().contains(&key) {
                bail!(
                    "`{key}` does not apply to kind \"{}\" (its keys: {})",
                    kind.name(),
                    kind.keys().join(", ")
                );
            }
        }
        let dz = match self.frame {
            Frame::Base => 0.0,
            Frame::Shoulder => robot.d1,
        };
        let lift = |p: [f32; 3]| [p[0], p[1], p[2] + dz];
        let orientation = Orientation {
            pitch: pitch_of(&self.pitch.unwrap_or(PitchEntry::Constant(0.0))),
            roll: roll_of(&self.roll.unwrap_or(RollEntry::Constant(0.0))),
        };
        let too_many = |n: usize| anyhow::anyhow!("{n} waypoints: allowed 2 ..= {MAX_WAYPOINTS}");
        Ok(match kind {
            KindName::Line => MotionSpec::Line {
                start: lift(need(kind, "start", self.start)?),
                end: lift(need(kind, "end", self.end)?),
                duration: need(kind, "duration", self.duration)?,
                orientation,
            },
            KindName::Circle => MotionSpec::Circle {
                center: lift(need(kind, "center", self.center)?),
                radius: need(kind, "radius", self.radius)?,
                u: need(kind, "u", self.u)?,
                v: need(kind, "v", self.v)?,
                omega: need(kind, "omega", self.omega)?,
                phase: self.phase.unwrap_or(0.0),
                duration: need(kind, "duration", self.duration)?,
                orientation,
            },
            KindName::JointVelocity => MotionSpec::JointVelocity {
                qdot: need(kind, "qdot", self.qdot)?,
                max_duration: need(kind, "max_duration", self.max_duration)?,
            },
            KindName::JointWaypoints => {
                let points = self.joint_points.as_ref().ok_or_else(|| {
                    anyhow::anyhow!("kind \"joint_waypoints\" needs `joint_points`")
                })?;
                let mut v = heapless::Vec::new();
                for p in points {
                    v.push(*p).map_err(|_| too_many(points.len()))?;
                }
                MotionSpec::JointWaypoints {
                    points: v,
                    scaling: need(kind, "scaling", self.scaling)?,
                }
            }
            KindName::CartesianWaypoints => {
                let points = self.points.as_ref().ok_or_else(|| {
                    anyhow::anyhow!("kind \"cartesian_waypoints\" needs `points`")
                })?;
                let mut v = heapless::Vec::new();
                for p in points {
                    let mut p = *p;
                    p.position = lift(p.position);
                    v.push(p).map_err(|_| too_many(points.len()))?;
                }
                MotionSpec::CartesianWaypoints {
                    points: v,
                    scaling: need(kind, "scaling", self.scaling)?,
                }
            }
        })
    }
}

impl Scenario {
    /// The load options of motion `i`.
    pub fn load_options(&self, i: usize) -> LoadOptions {
        let f = &self.firmware;
        LoadOptions {
            tracker: match f.tracker {
                TrackerChoice::FeedForward => Tracker::FeedForward,
                TrackerChoice::ResolvedRate => Tracker::ResolvedRate {
                    k_position: f.k_position,
                    k_orientation: f.k_orientation,
                },
            },
            limit_margin: f.limit_margin,
            speed_scale: f.speed_scale,
            gripper: self.motions.get(i).map_or(0.0, |m| m.gripper),
            lead: f.lead,
            may_slow_down: f.may_slow_down,
        }
    }

    /// The keep-out zones the firmware is told about, frame 0.
    pub fn keep_out(&self) -> KeepOut {
        let h = self.mount.pedestal_height;
        let mut k = KeepOut {
            floor_z: (self.environment.table && self.environment.floor_keep_out)
                .then_some(-h as f32),
            boxes: heapless::Vec::new(),
        };
        for o in self
            .environment
            .obstacles
            .iter()
            .filter(|o| o.known_to_firmware)
        {
            let half = match o.shape {
                Shape::Box { half_extents } => half_extents,
                Shape::Cylinder {
                    radius,
                    half_height,
                } => [radius, radius, half_height],
                Shape::Sphere { radius } => [radius; 3],
            };
            let c = [o.position[0], o.position[1], o.position[2] - h];
            let b = Aabb {
                min: [0, 1, 2].map(|i| (c[i] - half[i]) as f32),
                max: [0, 1, 2].map(|i| (c[i] + half[i]) as f32),
            };
            // Validation bounds the count to the capacity.
            let _ = k.boxes.push(b);
        }
        k
    }

    /// The plant configuration of this scenario.
    pub fn plant_config(&self) -> PlantConfig {
        let mut c = PlantConfig {
            pedestal_height: self.mount.pedestal_height,
            ..PlantConfig::default()
        };
        if !self.environment.table {
            c.table = None;
        }
        c.obstacles = self
            .environment
            .obstacles
            .iter()
            .map(|o| Obstacle {
                name: o.name.clone(),
                shape: o.shape,
                pose: lynx_plant::Pose::from_translation(o.position),
            })
            .collect();
        c.parts = self.environment.parts.iter().map(|p| p.part()).collect();
        c.start = self.plant.start;
        c.payload = self.plant.payload;
        if let Some(models) = self.plant.servo_model {
            c.servos = models.models();
        }
        if let Some(g) = self.plant.servo_gain {
            for servo in c.servos.iter_mut().take(5) {
                servo.gain = g;
            }
        }
        if let Some(n) = self.plant.solver_iterations {
            c.solver_iterations = n;
        }
        if let Some(speed) = self.plant.speed {
            c.speed = speed;
        }
        for (i, e) in self.plant.calibration_error_deg.iter().enumerate() {
            // The servo's physical zero moves by e degrees: its pulse at zero angle shifts.
            if let (Some(z), Some(r)) = (
                c.calibration.zero_us.get_mut(i),
                c.calibration.deg_per_us.get(i),
            ) {
                *z += e / r;
            }
        }
        c
    }
}
