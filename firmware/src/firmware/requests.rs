//! The host's requests, one method each: what a request may do in which state, and the
//! answer it gets. `handle` only routes; the tick is in the parent module.

use super::*;
use crate::motion::MotionSpec;

/// Every state a motion may be loaded, or the arm sent home, from.
const LOADABLE: [State; 4] = [State::Idle, State::Armed, State::Done, State::Stopped];

impl<T: Real> Firmware<T> {
    /// Routes one decoded request. A retransmission (same id and kind as a recent one)
    /// gets the same answer and no second effect.
    // Each handler, and `tick`, is out of line (`#[inline(never)]`). Inlined, their
    // temporaries (replies, configurations, calibrations) were one 1.6 KB frame of `poll`'s
    // on the M0, under which the Load's preflight and the tick's solve then ran.
    pub(super) fn handle(
        &mut self,
        env: &Envelope,
        host: &mut impl ByteSink,
        servo: &mut impl ByteSink,
    ) {
        let Envelope { id, ref request } = *env;
        let kind = request.kind();
        if let Request::Tick { seq, feedback, .. } = *request {
            self.tick(seq, feedback, host, servo);
            return;
        }
        if let Some(reply) = self
            .recent
            .iter()
            .find(|(i, k, _)| *i == id && *k == kind)
            .map(|(_, _, a)| a.reply(id))
        {
            self.send(&reply, host);
            return;
        }
        match request {
            Request::Tick { .. } => {}
            &Request::Hello { protocol } => self.on_hello(id, protocol, host),
            Request::Query(q) => self.on_query(id, *q, host),
            Request::Configure(c) => self.on_configure(id, c, host),
            Request::SetCalibration(cal) => self.on_set_calibration(id, cal, host),
            Request::Load { motion, options } => self.on_load(id, motion, options, host),
            Request::Start => self.on_start(id, host),
            Request::Home => self.on_home(id, host),
            Request::Stop => self.on_stop(id, host),
            Request::Hold => self.on_hold(id, host, servo),
            Request::Resume => self.on_resume(id, host),
            Request::EmergencyStop => {
                self.answer(id, kind, Answered::Ack, host);
                self.enter_fault(Fault::EmergencyStop, host, servo);
            }
            Request::ClearFault => self.on_clear_fault(id, host),
        }
    }

    /// Acknowledges `id` when the firmware is in one of `states`, else refuses it as
    /// asked in the wrong state; true when acknowledged-to-be (the caller goes on).
    fn in_state(
        &mut self,
        id: u16,
        kind: RequestKind,
        states: &[State],
        host: &mut impl ByteSink,
    ) -> bool {
        if states.contains(&self.state) {
            true
        } else {
            self.wrong_state(id, kind, host);
            false
        }
    }

    #[inline(never)]
    fn on_hello(&mut self, id: u16, protocol: u16, host: &mut impl ByteSink) {
        let kind = RequestKind::Hello;
        if protocol != PROTOCOL_VERSION {
            let reason = NackReason::ProtocolMismatch {
                supported: PROTOCOL_VERSION,
                requested: protocol,
            };
            self.nack(id, kind, reason, host);
        } else {
            self.answer(id, kind, Answered::Ack, host);
            self.send(&self.hello(), host);
        }
    }

    #[inline(never)]
    fn on_query(&mut self, id: u16, q: QueryKind, host: &mut impl ByteSink) {
        self.answer(id, RequestKind::Query, Answered::Ack, host);
        let reply = match q {
            QueryKind::Status => Reply::Status(self.status(self.last_seq.unwrap_or(0))),
            QueryKind::Version => self.hello(),
            QueryKind::Counters => Reply::Counters(self.decoder.counters()),
        };
        self.send(&reply, host);
    }

    #[inline(never)]
    fn on_configure(&mut self, id: u16, c: &Configuration, host: &mut impl ByteSink) {
        let kind = RequestKind::Configure;
        if !self.in_state(id, kind, &[State::Idle, State::Done], host) {
            return;
        }
        if let Err(e) = c.validate() {
            return self.nack(id, kind, NackReason::InvalidConfiguration(e), host);
        }
        self.period = T::of_micros(c.control_period_us);
        self.config = c.clone();
        self.update_sag();
        self.answer(id, kind, Answered::Ack, host);
    }

    #[inline(never)]
    fn on_set_calibration(&mut self, id: u16, cal: &Calibration, host: &mut impl ByteSink) {
        let kind = RequestKind::SetCalibration;
        // Only before the first move: with the servos driven, the board holds pulses of the
        // old calibration and the next move would jump to the new one.
        if self.state != State::Idle || self.outputs_on {
            return self.wrong_state(id, kind, host);
        }
        match Servos::new(cal) {
            Ok(s) => {
                self.servos = s;
                self.update_sag();
                self.answer(id, kind, Answered::Ack, host);
            }
            Err(e) => self.nack(id, kind, NackReason::InvalidConfiguration(e.into()), host),
        }
    }

    #[inline(never)]
    fn on_load(
        &mut self,
        id: u16,
        motion: &MotionSpec,
        options: &LoadOptions,
        host: &mut impl ByteSink,
    ) {
        let kind = RequestKind::Load;
        if !self.in_state(id, kind, &LOADABLE, host) {
            return;
        }
        if let Err(e) = options.validate(&self.robot.description) {
            return self.nack(id, kind, NackReason::InvalidMotion(e), host);
        }
        let m = match Motion::new(motion, &self.robot, &self.q_cmd) {
            Ok(m) => m,
            Err(e) => {
                let reason = NackReason::InvalidMotion(e.into());
                return self.nack(id, kind, reason, host);
            }
        };
        let config = self.preflight_config(options);
        match preflight(&self.robot, &m, &self.q_cmd, &config) {
            Err(f) => {
                self.last_preflight = Some(f);
                self.nack(id, kind, NackReason::PreflightFailed(f), host);
            }
            Ok(plan) => {
                self.preempt(RequestKind::Load, host);
                self.last_preflight = None;
                self.gripper = from_f32(options.gripper);
                self.motion_t = T::zero();
                self.loaded = Some(Loaded {
                    motion: m,
                    options: *options,
                    plan,
                    id,
                    origin: Origin::Load,
                });
                self.state = State::Armed;
                self.answer(id, kind, Answered::Ack, host);
            }
        }
    }

    #[inline(never)]
    fn on_start(&mut self, id: u16, host: &mut impl ByteSink) {
        let kind = RequestKind::Start;
        if self.state != State::Armed {
            return self.wrong_state(id, kind, host);
        }
        let Some(l) = &self.loaded else {
            return self.wrong_state(id, kind, host);
        };
        let approach = self.approach_to(&l.plan.start);
        let tracker = if approach.is_some() {
            TrackerKind::FeedForward
        } else {
            Self::tracker_kind(&l.options)
        };
        self.running = Some(Running {
            approach,
            tracker: Tracker::new(tracker, self.q_cmd),
            decel: None,
        });
        self.state = State::Running;
        self.answer(id, kind, Answered::Ack, host);
    }

    #[inline(never)]
    fn on_home(&mut self, id: u16, host: &mut impl ByteSink) {
        let kind = RequestKind::Home;
        if !self.in_state(id, kind, &LOADABLE, host) {
            return;
        }
        self.preempt(RequestKind::Home, host);
        let home = Joints::zeros();
        let options = LoadOptions {
            gripper: to_f32(self.gripper),
            ..LoadOptions::default()
        };
        let motion = self.approach_to(&home);
        self.answer(id, kind, Answered::Ack, host);
        let Some(m) = motion else {
            return self.send(&Reply::Executed { id }, host);
        };
        let plan = Plan {
            start: self.q_cmd,
            end: home,
            samples: 0,
            peak_speed_ratio: from_f32(APPROACH_SPEED),
            min_sigma: None,
            min_clearance: None,
        };
        self.motion_t = T::zero();
        self.loaded = Some(Loaded {
            motion: m,
            options,
            plan,
            id,
            origin: Origin::Home,
        });
        self.running = Some(Running {
            approach: None,
            tracker: Tracker::new(TrackerKind::FeedForward, self.q_cmd),
            decel: None,
        });
        self.state = State::Running;
    }

    #[inline(never)]
    fn on_stop(&mut self, id: u16, host: &mut impl ByteSink) {
        if !self.in_state(id, RequestKind::Stop, &[State::Running], host) {
            return;
        }
        let scale = self
            .loaded
            .as_ref()
            .map_or(T::one(), |l| from_f32(l.options.speed_scale));
        if let Some(r) = &mut self.running {
            r.decel = Some(scale);
        }
        self.answer(id, RequestKind::Stop, Answered::Ack, host);
    }

    #[inline(never)]
    fn on_hold(&mut self, id: u16, host: &mut impl ByteSink, servo: &mut impl ByteSink) {
        if !self.in_state(id, RequestKind::Hold, &[State::Running], host) {
            return;
        }
        self.hold_servos(servo);
        self.qdot_cmd = Joints::zeros();
        self.held = true;
        self.state = State::Stopped;
        self.answer(id, RequestKind::Hold, Answered::Ack, host);
    }

    #[inline(never)]
    fn on_resume(&mut self, id: u16, host: &mut impl ByteSink) {
        if !self.in_state(id, RequestKind::Resume, &[State::Stopped], host) {
            return;
        }
        if let Some(r) = &mut self.running {
            r.decel = None;
        }
        self.held = false;
        self.state = State::Running;
        self.answer(id, RequestKind::Resume, Answered::Ack, host);
    }

    #[inline(never)]
    fn on_clear_fault(&mut self, id: u16, host: &mut impl ByteSink) {
        if !self.in_state(id, RequestKind::ClearFault, &[State::Faulted], host) {
            return;
        }
        self.last_fault = None;
        self.state = State::Idle;
        self.answer(id, RequestKind::ClearFault, Answered::Ack, host);
    }
}
