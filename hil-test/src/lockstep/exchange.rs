//! Requests and their answers over the lossy link: a request goes with the period's tick
//! and is sent again, with the same id, until the firmware acknowledges it; a motion is
//! loaded, started and watched until the firmware says it was executed.

use anyhow::Result;
use lynx_firmware::link::{NackReason, Reply, Request, State};
use lynx_firmware::motion::MotionSpec;
use lynx_firmware::robot::{Joints, Robot};
use lynx_firmware::trajectory::{Motion, Trajectory};

use super::Run;

/// Periods a request is sent again while no Ack or Nack comes back.
const ATTEMPTS: usize = 8;
/// Time allowed beyond a motion's nominal duration: its approach, and the servos settling.
const SLACK_S: f64 = 15.0;

/// What happened to one motion.
pub(super) enum MotionResult {
    Executed,
    Rejected(String),
    Failed(String),
}

impl Run<'_> {
    /// Sends a request with this period's tick and resends it (same id) while no Ack or
    /// Nack comes back; returns the id and every reply seen.
    pub(super) fn exchange(&mut self, request: Request) -> Result<(u16, Vec<Reply>)> {
        let id = self.host.request(request.clone())?;
        let mut all = Vec::new();
        for attempt in 0..ATTEMPTS {
            if attempt > 0 {
                self.host.resend(id, request.clone())?;
            }
            let replies = self.period()?;
            let answered = replies
                .iter()
                .any(|r| matches!(r, Reply::Ack { id: i } | Reply::Nack { id: i, .. } if *i == id));
            all.extend(replies);
            if answered {
                break;
            }
        }
        Ok((id, all))
    }

    /// Loads motion `index`, starts it and runs periods until the firmware reports it done.
    pub(super) fn run_motion(&mut self, index: usize, spec: &MotionSpec) -> Result<MotionResult> {
        let options = self.scenario.load_options(index);
        let (id, replies) = self.exchange(Request::Load {
            motion: spec.clone(),
            options,
        })?;
        if let Some(refused) = load_refusal(index, id, &replies) {
            return Ok(refused);
        }
        let q_now = self
            .status
            .map(|s| s.q_cmd.map(f64::from))
            .unwrap_or([0.0; 5]);
        self.log.motion_starts.push(q_now);
        self.motion = Some(index);
        // Only the time allowed comes from the firmware's own motion; the judge samples a
        // reference of its own.
        let nominal = Motion::<f64>::new(spec, &Robot::lynx(), &Joints::from_row_slice(&q_now))
            .map_err(|e| anyhow::anyhow!("motion {index}: {e}"))?
            .duration();
        let budget = nominal / f64::from(options.speed_scale)
            * if options.may_slow_down { 10.0 } else { 1.0 }
            + SLACK_S;
        let (_, replies) = self.exchange(Request::Start)?;
        if replies.iter().any(|r| matches!(r, Reply::Nack { .. })) {
            return Ok(MotionResult::Failed(format!(
                "motion {index}: Start refused"
            )));
        }
        let limit = (budget / self.period_length()).ceil() as usize;
        for _ in 0..limit {
            let replies = self.period()?;
            if self.log.detected_period.is_some() && self.reset_done {
                return Ok(MotionResult::Failed(format!(
                    "motion {index} lost: the firmware was reset"
                )));
            }
            if let Some(result) = execution(index, id, &replies) {
                return Ok(result);
            }
            // The firmware says Executed once; lost on a noisy link, a fresh Status that
            // reports the motion done says the same.
            if self.fresh_status && self.status.is_some_and(|s| s.state == State::Done) {
                return Ok(MotionResult::Executed);
            }
        }
        Ok(MotionResult::Failed(format!(
            "motion {index} did not finish within {budget:.1} s"
        )))
    }
}

/// The firmware's refusal of Load `id`, or a missing answer; `None` when it was acknowledged.
fn load_refusal(index: usize, id: u16, replies: &[Reply]) -> Option<MotionResult> {
    for r in replies {
        match r {
            Reply::Ack { id: i } if *i == id => return None,
            Reply::Nack { id: i, reason } if *i == id => {
                return Some(match reason {
                    NackReason::PreflightFailed(f) => MotionResult::Rejected(format!(
                        "motion {index}: {}",
                        super::wording::preflight(f)
                    )),
                    other => MotionResult::Failed(format!("motion {index}: load refused: {other}")),
                });
            }
            _ => {}
        }
    }
    Some(MotionResult::Failed(format!(
        "motion {index}: no answer to Load"
    )))
}

/// Whether motion `id` ended in these replies, and how.
fn execution(index: usize, id: u16, replies: &[Reply]) -> Option<MotionResult> {
    replies.iter().find_map(|r| match r {
        Reply::Executed { id: i } if *i == id => Some(MotionResult::Executed),
        Reply::NotExecuted { id: i, reason } if *i == id => Some(MotionResult::Failed(format!(
            "motion {index} not executed: {reason}"
        ))),
        _ => None,
    })
}
