//! The firmware: one state machine that owns the link, the motion, the tracker and the
//! servo output.
//!
//! ```text
//!  Idle --Load--> Armed --Start--> Running --end--> Done
//!                   ^                 |  \--Stop/Hold--> Stopped --Resume--> Running
//!                   +-----Load--------+-- (from Idle, Armed, Done, Stopped)
//!  any --fault / EmergencyStop--> Faulted --ClearFault--> Idle
//! ```
//!
//! One call of [`Firmware::poll`] per control period takes the host bytes received since
//! the last call and writes host bytes and servo bytes out through [`ByteSink`]s, so the
//! same code runs in a host process, under QEMU and on a board. A motion advances only on a
//! [`Request::Tick`]: a period without one counts towards the watchdog, which holds the
//! arm and faults after [`Configuration::watchdog_ticks`].
//!
//! Servo output: while a motion runs, every tick sends one SSC-32 group move to the joints
//! of the end of the period with `T` = the period, so the board interpolates each channel
//! at exactly the commanded rate (no per-channel `S`, whose rounding to whole us/s would
//! stretch a group). Position control through step waypoints sends `S` = the speed limits
//! and no `T`. Holding (stop, fault, emergency stop) sends `STOP` to every arm channel, so
//! the servos stay powered where they are: a limp shoulder would drop the arm. Until the
//! first move the outputs stay off, as on power-up, and joint feedback (if the host has
//! some) is adopted as the commanded position.

use core::fmt;

use heapless::Deque;

use crate::control::{
    Command as ControlCommand, ControlConfig, ControlError, Tracker, TrackerKind,
};
use crate::gravity::Gravity;
use crate::link::{
    Configuration, Counters, Decoder, Envelope, FIRMWARE_VERSION, Fault, Field, LoadOptions,
    MAX_FRAME_LEN, MAX_REPLY_FRAME_LEN, NackReason, NotExecutedReason, PROTOCOL_VERSION,
    PreflightFailure, QueryKind, Reply, Request, RequestKind, ScalarKind, State, Status,
    Tracker as WireTracker, encode,
};
use crate::preflight::{Plan, PreflightConfig, run as preflight};
use crate::robot::{JOINTS, Joints, Robot, RobotDescription, RobotError};
use crate::sag::Sag;
use crate::scalar::{Real, from_f32, from_f64, is_finite, scaled, to_f32};
use crate::servo::{
    Calibration, CalibrationError, Channel, ChannelMove, Command as ServoCommand, GripperTarget,
    Servos,
};
use crate::stopwatch::{Clock, Phase, PhaseCosts, Stopwatch};
use crate::trajectory::{MAX_ANGLE, Motion};

mod byte_sink;
mod requests;

pub use byte_sink::{ByteSink, SinkFull, TxBuffer};

/// Time a Stop takes to bring the motion's time scale from full to zero (s).
pub const STOP_TIME: f32 = 0.25;
/// Approach moves (to a motion's start, and Home) run at this fraction of the speed limits.
pub const APPROACH_SPEED: f32 = 0.5;
/// A motion starts without an approach when every joint is this close to its start (rad).
pub const AT_START: f32 = 1e-3;
/// Largest joint feedback error from the last target sent before a [`Fault::Tracking`] (rad):
/// about 3 periods at the speed limits, far beyond the servos' normal lag.
pub const TRACKING_LIMIT: f32 = 0.15;
/// The longest SSC-32 command the firmware sends (a limp of all 32 channels, 151 bytes).
const MAX_SERVO_COMMAND_LEN: usize = 160;
/// Replies kept to answer a retransmitted request without acting twice.
pub const REMEMBERED_REPLIES: usize = 4;

/// How a request was answered, kept to answer its retransmission the same: an
/// acknowledgement or a refusal, the only replies a request's handler gives. Kept apart
/// from [`Reply`], whose Status makes every slot 144 bytes (on a board, stack under every
/// poll).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Answered {
    Ack,
    Nack(NackReason),
}

impl Answered {
    /// The reply to request `id`.
    fn reply(self, id: u16) -> Reply {
        match self {
            Answered::Ack => Reply::Ack { id },
            Answered::Nack(reason) => Reply::Nack { id, reason },
        }
    }
}

/// Why the firmware could not be built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitError {
    /// The robot description was refused.
    Robot(RobotError),
    /// The calibration was refused.
    Calibration(CalibrationError),
}

impl fmt::Display for InitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InitError::Robot(e) => write!(f, "{e}"),
            InitError::Calibration(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for InitError {}

/// Counts kept by the firmware beyond the link's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Statistics {
    /// Ticks that ran a control step.
    pub ticks: u32,
    /// Ticks whose seq repeated the last one (ignored).
    pub duplicate_ticks: u32,
    /// Ticks missing from the seq sequence.
    pub missed_ticks: u32,
    /// Host or servo writes that did not fit their sink.
    pub dropped_writes: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Origin {
    Load,
    Home,
}

#[derive(Debug, Clone, PartialEq)]
struct Loaded<T: Real> {
    motion: Motion<T>,
    options: LoadOptions,
    plan: Plan<T>,
    id: u16,
    origin: Origin,
}

#[derive(Debug, Clone, PartialEq)]
struct Running<T: Real> {
    approach: Option<Motion<T>>,
    tracker: Tracker<T>,
    /// Time scale while decelerating for a Stop.
    decel: Option<T>,
}

/// The firmware, generic over the scalar it computes in.
#[derive(Debug, Clone)]
pub struct Firmware<T: Real> {
    robot: Robot<T>,
    servos: Servos,
    scalar: ScalarKind,
    config: Configuration,
    period: T,
    decoder: Decoder<MAX_FRAME_LEN>,
    state: State,
    q_cmd: Joints<T>,
    qdot_cmd: Joints<T>,
    /// The joints last sent to the servos (the commanded ones led by the latency).
    servo_q: Joints<T>,
    gripper: T,
    /// The gripper opening last sent to its servo.
    gripper_sent: Option<T>,
    outputs_on: bool,
    loaded: Option<Loaded<T>>,
    running: Option<Running<T>>,
    /// The servos' sag under gravity, when the host gave a gravity model.
    sag: Option<Sag<T>>,
    held: bool,
    last_fault: Option<Fault>,
    last_preflight: Option<PreflightFailure>,
    last_seq: Option<u32>,
    missed: u16,
    slowdown: T,
    sigma: T,
    /// Motion time of the last command (0 during an approach and when nothing ran yet).
    motion_t: T,
    tick_cost: u32,
    stopwatch: Stopwatch,
    recent: Deque<(u16, RequestKind, Answered), REMEMBERED_REPLIES>,
    stats: Statistics,
}

fn wire_joints<T: Real>(q: &Joints<T>) -> [f32; JOINTS] {
    core::array::from_fn(|i| q.get(i).copied().map(to_f32).unwrap_or(0.0))
}

/// A feedback angle in the scalar, bounded to the wire's angle range first: a fixed-point
/// scalar overflows converting a huge finite angle.
fn feedback_angle<T: Real>(x: f32) -> T {
    from_f32(x.clamp(-MAX_ANGLE, MAX_ANGLE))
}

impl<T: Real> Firmware<T> {
    /// A firmware for `robot` that believes the servos are calibrated as `calibration`.
    pub fn new(
        robot: &RobotDescription,
        calibration: &Calibration,
        scalar: ScalarKind,
    ) -> Result<Self, InitError> {
        let robot = Robot::new(robot).map_err(InitError::Robot)?;
        let servos = Servos::new(calibration).map_err(InitError::Calibration)?;
        let config = Configuration::default();
        Ok(Firmware {
            robot,
            servos,
            scalar,
            period: T::of_micros(config.control_period_us),
            config,
            decoder: Decoder::new(),
            state: State::Idle,
            q_cmd: Joints::zeros(),
            qdot_cmd: Joints::zeros(),
            servo_q: Joints::zeros(),
            gripper: T::zero(),
            gripper_sent: None,
            outputs_on: false,
            loaded: None,
            running: None,
            sag: None,
            held: false,
            last_fault: None,
            last_preflight: None,
            last_seq: None,
            missed: 0,
            slowdown: T::one(),
            sigma: T::zero(),
            motion_t: T::zero(),
            tick_cost: 0,
            stopwatch: Stopwatch::default(),
            recent: Deque::new(),
            stats: Statistics::default(),
        })
    }

    /// The state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The joints commanded last (rad).
    pub fn q_cmd(&self) -> &Joints<T> {
        &self.q_cmd
    }

    /// The latched fault.
    pub fn fault(&self) -> Option<Fault> {
        self.last_fault
    }

    /// The firmware's own counts.
    pub fn statistics(&self) -> Statistics {
        self.stats
    }

    /// The link's counters.
    pub fn link_counters(&self) -> Counters {
        self.decoder.counters()
    }

    /// Sets the cost of the last tick as the board measured it (reported in Status).
    pub fn set_tick_cost(&mut self, cost: u32) {
        self.tick_cost = cost;
    }

    /// Gives the firmware a clock to measure its periods by phase with (see
    /// [`Firmware::phase_costs`]); a board's cycle counter, for instance.
    pub fn set_clock(&mut self, clock: Clock) {
        self.stopwatch = Stopwatch::new(Some(clock));
    }

    /// What each phase of the last [`Firmware::poll`] cost, in the unit of the clock given
    /// to [`Firmware::set_clock`] (all zero without one).
    pub fn phase_costs(&self) -> PhaseCosts {
        self.stopwatch.costs()
    }

    /// One control period: handles every frame in `rx` (a Tick runs the control step),
    /// then the watchdog.
    // Out of line, so that a board's run loop does not take this frame into its own.
    #[inline(never)]
    pub fn poll(&mut self, rx: &[u8], host: &mut impl ByteSink, servo: &mut impl ByteSink) {
        self.stopwatch.start();
        let mut ticked = false;
        let mut rest = rx;
        loop {
            self.stopwatch.enter(Phase::WireIn);
            let next = self.decoder.next_frame::<Envelope>(&mut rest);
            self.stopwatch.enter(Phase::Other);
            // Borrowed where the decoder put it: a request is up to 236 bytes to copy.
            let Some(frame) = &next else { break };
            // Corrupt frames are counted by the decoder and cannot be answered: they carry no
            // trustworthy id. The host resends what it does not see answered.
            if let Ok(env) = frame {
                if matches!(env.request, Request::Tick { .. }) {
                    ticked = true;
                }
                self.handle(env, host, servo);
            }
        }
        self.watchdog(ticked, host, servo);
        self.stopwatch.stop();
    }

    /// Counts a period without a Tick, and faults a running motion after too many.
    fn watchdog(&mut self, ticked: bool, host: &mut impl ByteSink, servo: &mut impl ByteSink) {
        if ticked {
            self.missed = 0;
        } else {
            self.missed = self.missed.saturating_add(1);
            if self.moving() && self.missed > self.config.watchdog_ticks {
                self.enter_fault(
                    Fault::Watchdog {
                        missed_ticks: self.missed,
                    },
                    host,
                    servo,
                );
            }
        }
    }

    fn moving(&self) -> bool {
        self.state == State::Running
    }

    fn send(&mut self, reply: &Reply, host: &mut impl ByteSink) {
        let back = self.stopwatch.enter(Phase::WireOut);
        let written = host.write_in_place::<MAX_REPLY_FRAME_LEN>(|room| encode(reply, room).ok());
        if written.is_err() {
            self.stats.dropped_writes = self.stats.dropped_writes.saturating_add(1);
        }
        self.stopwatch.enter(back);
    }

    // Out of line, as `preempt`: the reply is built in this frame, not in the caller's
    // (the Load's, under which its preflight runs).
    #[inline(never)]
    fn answer(&mut self, id: u16, kind: RequestKind, answer: Answered, host: &mut impl ByteSink) {
        if self.recent.is_full() {
            let _ = self.recent.pop_front();
        }
        let _ = self.recent.push_back((id, kind, answer));
        self.send(&answer.reply(id), host);
    }

    fn nack(&mut self, id: u16, kind: RequestKind, reason: NackReason, host: &mut impl ByteSink) {
        self.answer(id, kind, Answered::Nack(reason), host);
    }

    fn wrong_state(&mut self, id: u16, kind: RequestKind, host: &mut impl ByteSink) {
        let reason = NackReason::WrongState {
            state: self.state,
            request: kind,
        };
        self.nack(id, kind, reason, host);
    }

    // Out of line: one copy of the SSC-32 writer, not one specialised for each command.
    #[inline(never)]
    fn servo_write(&mut self, cmd: &ServoCommand<'_>, servo: &mut impl ByteSink) {
        let back = self.stopwatch.enter(Phase::WireOut);
        if servo
            .write_in_place::<MAX_SERVO_COMMAND_LEN>(|room| cmd.encode(room).ok())
            .is_err()
        {
            self.stats.dropped_writes = self.stats.dropped_writes.saturating_add(1);
        }
        self.stopwatch.enter(back);
    }

    /// Holds every arm channel where it is (`STOP`), if the outputs are on.
    fn hold_servos(&mut self, servo: &mut impl ByteSink) {
        if !self.outputs_on {
            return;
        }
        let channels: [Channel; JOINTS + 1] = {
            let j = self.servos.joints();
            [
                j[0].channel(),
                j[1].channel(),
                j[2].channel(),
                j[3].channel(),
                j[4].channel(),
                self.servos.gripper().channel(),
            ]
        };
        for ch in channels {
            self.servo_write(&ServoCommand::Stop(ch), servo);
        }
    }

    fn emit(
        &mut self,
        cmd: &ControlCommand<T>,
        lead: T,
        servo: &mut impl ByteSink,
        host: &mut impl ByteSink,
    ) {
        // The gripper moves on its own line at its speed limit: in the joints' T-timed group
        // its S would stretch the whole group, and without S it would snap across.
        let gripper: Option<GripperTarget<T>> = None;
        let speeds = self.robot.max_speed;
        let (target, limits) = if cmd.step {
            (cmd.q, Some(&speeds))
        } else {
            // Lead the servos' latency: the commanded joints extrapolated `lead` ahead, inside
            // the limits; the extrapolation accelerates too, so the sent targets are kept
            // within the speed limits. (`scaled`, `times`: `*`'s bits, without the M0's
            // 64-bit multiply calls.)
            let led = self
                .robot
                .clamp_to_limits(&(cmd.q + scaled(&cmd.qdot, lead)));
            let target = if self.outputs_on {
                let period = self.period;
                let mut t = self.servo_q;
                for ((x, &l), &v) in t.iter_mut().zip(led.iter()).zip(speeds.iter()) {
                    let step = v.times(period);
                    *x += (l - *x).clamp(-step, step);
                }
                t
            } else {
                led
            };
            (target, None)
        };
        self.servo_q = target;
        // One call site: the sag model is not inlined twice into `poll`.
        let sent = self.sag_compensated(&target, &cmd.qdot);
        let back = self.stopwatch.enter(Phase::WireOut);
        let mv = self.servos.arm_move(&sent, limits, gripper);
        self.stopwatch.enter(back);
        match mv {
            Ok(mv) => {
                let time_ms = if cmd.step {
                    None
                } else {
                    // Rounded up: a T shorter than the period would run the period's
                    // rate-limited step faster than the limit.
                    Some(self.config.control_period_us.div_ceil(1000).clamp(1, 65535) as u16)
                };
                self.servo_write(
                    &ServoCommand::Move {
                        moves: mv.as_slice(),
                        time_ms,
                    },
                    servo,
                );
                self.outputs_on = true;
                if self.gripper_sent != Some(self.gripper) {
                    let g = self.servos.gripper();
                    if let (Ok(pulse), Ok(speed)) = (
                        g.opening_to_pulse(self.gripper),
                        g.speed(self.robot.gripper_speed),
                    ) {
                        let moves = [ChannelMove {
                            pulse,
                            speed: Some(speed),
                        }];
                        self.servo_write(
                            &ServoCommand::Move {
                                moves: &moves,
                                time_ms: None,
                            },
                            servo,
                        );
                        self.gripper_sent = Some(self.gripper);
                    }
                }
            }
            Err(_) => self.enter_fault(
                Fault::NonFinite {
                    field: Field::QCommand,
                },
                host,
                servo,
            ),
        }
    }

    /// Latches `fault`, holds the servos and reports the pending command as not executed.
    fn enter_fault(&mut self, fault: Fault, host: &mut impl ByteSink, servo: &mut impl ByteSink) {
        self.hold_servos(servo);
        self.last_fault = Some(fault);
        self.state = State::Faulted;
        self.running = None;
        self.qdot_cmd = Joints::zeros();
        if let Some(l) = self.loaded.take() {
            self.send(
                &Reply::NotExecuted {
                    id: l.id,
                    reason: NotExecutedReason::Faulted(fault),
                },
                host,
            );
        }
    }

    #[inline(never)]
    fn preempt(&mut self, by: RequestKind, host: &mut impl ByteSink) {
        self.running = None;
        if let Some(l) = self.loaded.take() {
            self.send(
                &Reply::NotExecuted {
                    id: l.id,
                    reason: NotExecutedReason::Preempted { by },
                },
                host,
            );
        }
    }

    fn status(&self, seq: u32) -> Status {
        Status {
            seq,
            state: self.state,
            t: to_f32(self.motion_t),
            approach: self.running.as_ref().is_some_and(|r| r.approach.is_some()),
            q_cmd: wire_joints(&self.q_cmd),
            qdot_cmd: wire_joints(&self.qdot_cmd),
            gripper: to_f32(self.gripper),
            slowdown: to_f32(self.slowdown),
            conditioning: to_f32(self.sigma),
            last_fault: self.last_fault,
            preflight: self.last_preflight,
            counters: self.decoder.counters(),
            tick_cost: self.tick_cost,
        }
    }

    /// The joints to send for the servos to rest at `q` moving at `qdot`: `q` itself without
    /// a gravity model.
    fn sag_compensated(&self, q: &Joints<T>, qdot: &Joints<T>) -> Joints<T> {
        self.sag
            .as_ref()
            .map_or(*q, |s| s.command(&self.robot, q, qdot))
    }

    /// Rebuilds the sag model after the configuration or the calibration changed.
    fn update_sag(&mut self) {
        // The configuration was validated, so its model converts.
        self.sag = self
            .config
            .gravity
            .as_ref()
            .and_then(|g| Gravity::new(g).ok())
            .map(|g| Sag::new(g, &self.servos));
    }

    fn preflight_config(&self, options: &LoadOptions) -> PreflightConfig<T> {
        let stretch = if options.may_slow_down {
            T::one() / ControlConfig::<T>::new(self.period).min_scale
        } else {
            T::one()
        };
        PreflightConfig {
            period: self.period,
            limit_margin: from_f32(options.limit_margin),
            speed_scale: from_f32(options.speed_scale),
            max_time_stretch: stretch,
            keep_out: self.config.keep_out.clone(),
            sag: self.sag,
            ..PreflightConfig::default()
        }
    }

    fn tracker_kind(options: &LoadOptions) -> TrackerKind<T> {
        match options.tracker {
            WireTracker::FeedForward => TrackerKind::FeedForward,
            WireTracker::ResolvedRate {
                k_position,
                k_orientation,
            } => TrackerKind::ResolvedRate {
                k_position: from_f32(k_position),
                k_orientation: from_f32(k_orientation),
            },
        }
    }

    /// A quintic joint move from the commanded joints to `to` at the approach speed.
    fn approach_to(&self, to: &Joints<T>) -> Option<Motion<T>> {
        Motion::blend(
            &self.robot,
            &self.q_cmd,
            to,
            from_f32(APPROACH_SPEED),
            from_f32(AT_START),
        )
    }

    fn hello(&self) -> Reply {
        Reply::Hello {
            protocol: PROTOCOL_VERSION,
            firmware: FIRMWARE_VERSION,
            scalar: self.scalar,
        }
    }

    // Out of line, as each request's handler (see `handle`).
    #[inline(never)]
    fn tick(
        &mut self,
        seq: u32,
        feedback: Option<[f32; JOINTS]>,
        host: &mut impl ByteSink,
        servo: &mut impl ByteSink,
    ) {
        if let Some(last) = self.last_seq {
            if seq == last {
                self.stats.duplicate_ticks = self.stats.duplicate_ticks.saturating_add(1);
                self.send(&Reply::Status(self.status(seq)), host);
                return;
            }
            if seq < last {
                self.last_seq = Some(seq);
                if self.state != State::Faulted {
                    self.enter_fault(
                        Fault::TickOrder {
                            expected: last.wrapping_add(1),
                            received: seq,
                        },
                        host,
                        servo,
                    );
                }
                self.send(&Reply::Status(self.status(seq)), host);
                return;
            }
            let gap = seq - last - 1;
            self.stats.missed_ticks = self.stats.missed_ticks.saturating_add(gap);
            if self.moving() && gap > u32::from(self.config.watchdog_ticks) {
                self.last_seq = Some(seq);
                self.enter_fault(
                    Fault::Watchdog {
                        missed_ticks: gap.min(u32::from(u16::MAX)) as u16,
                    },
                    host,
                    servo,
                );
                self.send(&Reply::Status(self.status(seq)), host);
                return;
            }
        }
        self.last_seq = Some(seq);
        self.stats.ticks = self.stats.ticks.saturating_add(1);
        if let Some(fb) = feedback {
            if fb.iter().any(|x| !x.is_finite()) {
                if self.state != State::Faulted {
                    self.enter_fault(
                        Fault::NonFinite {
                            field: Field::Feedback,
                        },
                        host,
                        servo,
                    );
                }
            } else if !self.outputs_on {
                // Power-up: the servos are limp; start from where the arm is.
                let q = Joints::from_fn(|i, _| feedback_angle(fb.get(i).copied().unwrap_or(0.0)));
                self.q_cmd = self.robot.clamp_to_limits(&q);
            } else if self.state == State::Running {
                // A servo that stalls, goes limp or is blocked by something the firmware
                // does not know about shows as feedback straying from what was sent.
                // Compared in the scalar (f32 arithmetic is software on a core without an FPU);
                // the fault reports the error as measured.
                let (joint, error) = fb
                    .iter()
                    .zip(self.servo_q.iter())
                    .enumerate()
                    .map(|(j, (&m, &c))| (j, (feedback_angle::<T>(m) - c).abs()))
                    .fold((0, T::zero()), |a, b| if b.1 > a.1 { b } else { a });
                if error > from_f32(TRACKING_LIMIT) {
                    let measured = fb.get(joint).copied().unwrap_or(0.0);
                    let sent = self.servo_q.get(joint).copied().map_or(0.0, to_f32);
                    self.enter_fault(
                        Fault::Tracking {
                            joint: joint as u8,
                            error: (measured - sent).abs(),
                            limit: TRACKING_LIMIT,
                        },
                        host,
                        servo,
                    );
                }
            }
        }
        if self.state == State::Running {
            self.control_step(host, servo);
        }
        self.send(&Reply::Status(self.status(seq)), host);
    }

    fn control_step(&mut self, host: &mut impl ByteSink, servo: &mut impl ByteSink) {
        let back = self.stopwatch.enter(Phase::Control);
        self.control_step_timed(host, servo);
        self.stopwatch.enter(back);
    }

    fn control_step_timed(&mut self, host: &mut impl ByteSink, servo: &mut impl ByteSink) {
        let (Some(loaded), Some(running)) = (&self.loaded, &mut self.running) else {
            self.state = State::Idle;
            return;
        };
        let mut config = ControlConfig::new(self.period);
        config.speed_scale = running
            .decel
            .unwrap_or_else(|| from_f32(loaded.options.speed_scale));
        if !loaded.options.may_slow_down && running.decel.is_none() {
            // On schedule: preflight checked the rates; no slowdown near singularities.
            config.min_scale = T::one();
        }
        let motion = running.approach.as_ref().unwrap_or(&loaded.motion);
        let result: Result<ControlCommand<T>, ControlError> =
            running.tracker.step(&self.robot, motion, &config);
        let cmd = match result {
            Ok(c) => c,
            Err(_) => {
                return self.enter_fault(
                    Fault::NonFinite {
                        field: Field::QCommand,
                    },
                    host,
                    servo,
                );
            }
        };
        if cmd.q.iter().chain(cmd.qdot.iter()).any(|&x| !is_finite(x)) {
            return self.enter_fault(
                Fault::NonFinite {
                    field: Field::QCommand,
                },
                host,
                servo,
            );
        }
        self.q_cmd = cmd.q;
        self.qdot_cmd = cmd.qdot;
        self.motion_t = if running.approach.is_some() {
            T::zero()
        } else {
            cmd.tau
        };
        self.slowdown = cmd.slowdown;
        self.sigma = cmd.sigma_min;
        let finished_approach = cmd.done && running.approach.is_some();
        let finished = cmd.done && running.approach.is_none();
        if finished_approach {
            running.approach = None;
            running.tracker = Tracker::new(Self::tracker_kind(&loaded.options), self.q_cmd);
        }
        if let Some(d) = running.decel {
            let step = self.period.ratio(from_f32(STOP_TIME));
            let next = d - step;
            if next <= from_f64(1e-3) {
                running.decel = None;
                self.state = State::Stopped;
            } else {
                running.decel = Some(next);
            }
        }
        let (id, origin) = (loaded.id, loaded.origin);
        let lead = if running.approach.is_some() {
            T::zero()
        } else {
            from_f32(loaded.options.lead)
        };
        self.emit(&cmd, lead, servo, host);
        if finished {
            self.running = None;
            self.loaded = None;
            self.qdot_cmd = Joints::zeros();
            self.state = if origin == Origin::Home {
                State::Idle
            } else {
                State::Done
            };
            self.send(&Reply::Executed { id }, host);
        }
    }
}
