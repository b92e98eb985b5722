//! One control period as a pipeline: power events, the host's bytes, the firmware, the
//! host's reading of the replies, the servo bytes through the board to the arm's steps, the
//! sample.

use std::collections::BTreeMap;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use lynx_firmware::link::{NotExecutedReason, Reply, State};
use lynx_plant::{Clearance, Contact, DT};

use super::Run;
use crate::record::{FirmwareState, Sample};
use crate::scenario::contact_pair::ContactPair;
use crate::scenario::parts::{self, PartContact};

impl Run<'_> {
    /// One control period; returns the replies the host read.
    pub(super) fn period(&mut self) -> Result<Vec<Reply>> {
        self.power_events()?;
        let to_firmware = self.host_sends()?;
        let out = self.port.period(&to_firmware).with_context(|| {
            format!(
                "firmware period {} ({})",
                self.periods,
                self.port.describe()
            )
        })?;
        let replies = self.host.replies(&out.host);
        if let Some(cost) = out.cost {
            // The motion's own ticks: an approach to its start is a joint interpolation.
            let running = replies
                .iter()
                .any(|r| matches!(r, Reply::Status(s) if s.state == State::Running && !s.approach));
            self.log.costs.push((cost, running));
            if let Some(p) = out.phases {
                self.log.phase_costs.push((p, running));
            }
        }
        self.take_status(&replies);
        self.watch_faults(&replies);
        // The board answers queries on the servo port's receive line; this firmware sends
        // none, so its replies are dropped here.
        let _ = self.board.feed(&out.servo);
        let contacts = self.drive_arm()?;
        self.t += self.period_length();
        self.periods += 1;
        self.record(contacts);
        Ok(replies)
    }

    /// A power cycle of the firmware when the scenario says so.
    fn power_events(&mut self) -> Result<()> {
        if self.schedule.resets_now(self.t, self.period_length()) && !self.reset_done {
            // A fresh firmware that knows nothing of the motion.
            self.port
                .power_cycle()
                .context("power-cycling the firmware")?;
            self.reset_done = true;
            self.log
                .notes
                .push(format!("firmware reset at t = {:.2} s", self.t));
        }
        Ok(())
    }

    /// The period's tick (unless the host stopped ticking) after any queued request.
    fn host_sends(&mut self) -> Result<Vec<u8>> {
        let feedback = self
            .scenario
            .firmware
            .feedback
            .then(|| self.arm.joint_angles().map(|x| x as f32));
        if self.schedule.ticking(self.t) {
            self.host.tick(feedback)?;
        }
        Ok(self.host.take())
    }

    fn take_status(&mut self, replies: &[Reply]) {
        self.fresh_status = false;
        for r in replies {
            if let Reply::Status(s) = r {
                self.status = Some(*s);
                self.fresh_status = true;
            }
        }
    }

    /// When the first timed fault strikes, and when the host sees it detected.
    fn watch_faults(&mut self, replies: &[Reply]) {
        let faults = &self.scenario.faults;
        let first_contact = faults.from_first_contact && !self.log.contacts.is_empty();
        if self.log.fault_period.is_none()
            && (first_contact || faults.strikes_at().is_some_and(|at| self.t >= at))
        {
            self.log.fault_period = Some(self.periods);
        }
        if self.log.fault_period.is_none() || self.log.detected_period.is_some() {
            return;
        }
        let faulted = replies.iter().any(|r| {
            matches!(
                r,
                Reply::NotExecuted {
                    reason: NotExecutedReason::Faulted(_),
                    ..
                }
            ) || matches!(r, Reply::Status(s) if s.last_fault.is_some())
        });
        // After a reset the host sees a firmware that is Idle when it should be running.
        let reset_seen = self.reset_done
            && replies
                .iter()
                .any(|r| matches!(r, Reply::Status(s) if s.state == State::Idle));
        if faulted || reset_seen {
            self.log.detected_period = Some(self.periods);
        }
    }

    /// The board's pulses for this step: the start pulse until the board drives a channel,
    /// none for a servo that browned out.
    fn pulses(&mut self) -> [f64; 6] {
        let board = self.board.pulses6();
        let mut pulses = [0.0; 6];
        for ch in 0..6 {
            if board[ch] > 0.0 {
                self.driven[ch] = true;
            }
            pulses[ch] = if self.driven[ch] {
                board[ch]
            } else {
                self.start_pulses[ch]
            };
        }
        if let Some(ch) = self.schedule.limp(self.t) {
            pulses[ch] = 0.0;
        }
        pulses
    }

    /// Steps the board and the arm through the period; returns the contact points of the
    /// step with the most contacts (world frame), leaving out a part's contacts with the fingers
    /// and the bench.
    fn drive_arm(&mut self) -> Result<Vec<[f64; 3]>> {
        let mut most = Vec::new();
        for _ in 0..self.steps_per_period {
            self.board
                .advance(Duration::from_micros((DT * 1e6).round() as u64));
            let pulses = self.pulses();
            self.arm
                .set_pulses(&pulses)
                .map_err(|e| anyhow::anyhow!("plant pulses: {e}"))?;
            self.arm.step();
            if !self.arm.all_finite() {
                bail!(
                    "the plant produced a non-finite state at t = {:.3} s",
                    self.arm.time()
                );
            }
            let contacts = self.arm.contacts();
            let env = &self.scenario.environment;
            let (of_parts, collisions): (Vec<_>, Vec<_>) = contacts.into_iter().partition(|k| {
                parts::classify(env, &k.body_a, &k.body_b) != PartContact::Collision
            });
            if collisions.len() > most.len() {
                most = collisions.iter().map(|k| k.point).collect();
            }
            count_pairs(&mut self.log.part_contacts, &of_parts);
            count_pairs(&mut self.log.contacts, &collisions);
        }
        Ok(most)
    }

    /// The period's sample: what the firmware reported and what the arm measured. The
    /// reference and the errors are the judge's.
    fn record(&mut self, contact_points: Vec<[f64; 3]>) {
        let Some(s) = self.status else { return };
        let q_measured = self.arm.joint_angles();
        let period = self.period_length();
        let qdot_measured = match self.last_q {
            Some(prev) => std::array::from_fn(|i| (q_measured[i] - prev[i]) / period),
            None => [0.0; 5],
        };
        self.last_q = Some(q_measured);
        let tool = self.arm.tool_pose();
        let torque = self.arm.servo_torques();
        let clearances = self.arm.clearances();
        let clearance = clearances.environment.as_ref().map(|c| c.distance);
        let clearance_points = clearances.environment.as_ref().and_then(|c| c.points);
        keep_closest(&mut self.log.closest, clearances.environment);
        keep_closest(&mut self.log.closest_self, clearances.self_links);
        let state = FirmwareState {
            state: s.state,
            approach: s.approach,
        };
        let in_motion = matches!(s.state, State::Running | State::Done | State::Stopped)
            && !s.approach
            // Against a stale Status (the last one lost on the link) the motion time is old.
            && self.fresh_status;
        self.log.samples.push(Sample {
            t: self.t,
            motion_t: f64::from(s.t),
            state,
            motion: if in_motion { self.motion } else { None },
            tool_ref: None,
            tool_measured: tool.translation,
            tool_rotation: tool.rotation,
            position_error: None,
            orientation_error: None,
            q_ref: None,
            q_cmd: s.q_cmd.map(f64::from),
            q_measured,
            qdot_cmd: s.qdot_cmd.map(f64::from),
            qdot_measured,
            torque: [torque[0], torque[1], torque[2], torque[3], torque[4]],
            slowdown: f64::from(s.slowdown),
            sigma_min: f64::from(s.conditioning),
            clearance,
            contacts: contact_points.len(),
            gripper_opening: self.arm.gripper_opening(),
            contact_points,
            clearance_points,
            parts: self.arm.parts(),
        });
    }
}

/// One more step for each pair touching.
fn count_pairs(counts: &mut BTreeMap<ContactPair, usize>, contacts: &[Contact]) {
    for k in contacts {
        *counts
            .entry(ContactPair::new(&k.body_a, &k.body_b))
            .or_insert(0) += 1;
    }
}

fn keep_closest(best: &mut Option<Clearance>, now: Option<Clearance>) {
    if let Some(c) = now
        && best.as_ref().is_none_or(|b| c.distance < b.distance)
    {
        *best = Some(c);
    }
}
