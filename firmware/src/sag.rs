//! Gravity sag: where each servo will rest under the arm's weight, and the command that
//! makes it rest where it was asked to.
//!
//! A loaded hobby servo rests short of its pulse by half its dead band plus the load over
//! its holding stiffness ([`crate::servo::Holding`]). The load is the [`Gravity`] model's
//! torque at the configuration. In motion the band's side is the side of the torque the
//! motor gives: against the load, and against its own damping for the speed it is asked
//! (the loop's lag over its compliance, N m per rad/s), so a servo moving with its load
//! runs behind its pulse, not ahead. The firmware sends `q - sag(q, qdot)`: the servo then
//! sags onto `q`. The same torques let preflight refuse a load a servo cannot hold at all.

use crate::gravity::Gravity;
use crate::robot::{JOINTS, Joints, Robot};
use crate::scalar::{Real, from_f32};
use crate::servo::Servos;

/// Below this torque (N m) a servo's side of its dead band is taken as uncertain: the band's
/// share of the sag grows linearly from none at no load to all of it here, so the command
/// does not jump a whole band where a joint's load changes sign.
pub const BAND_TORQUE: f32 = 0.02;
/// Largest motor damping (N m s/rad) a servo's lag and compliance give the model.
pub const DAMPING_MAX: f32 = 50.0;
/// Speeds (rad/s) are clamped to this for the band's side: no hobby servo turns faster
/// (the HS-225MG's 9.5 rad/s is the arm's fastest), and [`DAMPING_MAX`] times it, less
/// the heaviest accepted model's torques, stays inside I11F21's 1024 (asserted in debug by
/// `the_heaviest_accepted_model_stays_inside_fixed_points_range`).
const SPEED_SPAN: f32 = 10.0;

/// The motor's damping (N m s/rad) of a servo whose loop lags `lag_s` at `compliance`
/// rad/N m: its stiffness times its lag, capped at [`DAMPING_MAX`] (a servo of no
/// compliance is as stiff as the cap).
fn motor_damping(lag_s: f32, compliance: f32) -> f32 {
    if lag_s <= 0.0 {
        0.0
    } else if lag_s >= DAMPING_MAX * compliance {
        DAMPING_MAX
    } else {
        lag_s / compliance
    }
}

/// A joint whose load exceeds what its servo holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overload<T: Real> {
    /// The joint, 0-based.
    pub joint: usize,
    /// The load gravity puts on it (N m, signed).
    pub torque: T,
    /// Its servo's stall torque (N m).
    pub limit: T,
}

/// The sag model: the gravity model with each servo's holding figures, in the scalar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sag<T: Real> {
    gravity: Gravity<T>,
    /// rad per N m beyond the band (0 for a servo whose holding is not known).
    compliance: Joints<T>,
    /// Half the dead band (rad; 0 when not known).
    half_band: Joints<T>,
    /// The motor's torque per rad/s of speed asked (N m s/rad): lag over compliance, at most
    /// [`DAMPING_MAX`]; 0 when not known, the band's side then the load's alone.
    damping: Joints<T>,
    /// Stall torque (N m); `None` when not known, and not checked.
    stall: [Option<T>; JOINTS],
    /// 1 / [`BAND_TORQUE`], converted once: a product per joint and tick, not a quotient
    /// (fixed point's is long) nor a conversion (through soft double on an M0).
    per_band_torque: T,
    /// [`BAND_TORQUE`] in the scalar.
    band_torque: T,
    /// [`SPEED_SPAN`] in the scalar.
    speed_span: T,
}

impl<T: Real> Sag<T> {
    /// The sag of the servos of `servos` under `gravity`. A servo without
    /// [`crate::servo::Holding`] is not compensated.
    pub fn new(gravity: Gravity<T>, servos: &Servos) -> Self {
        let mut compliance = Joints::zeros();
        let mut half_band = Joints::zeros();
        let mut damping = Joints::zeros();
        let mut stall = [None; JOINTS];
        let joints = servos.joints().iter();
        let slots = compliance
            .iter_mut()
            .zip(half_band.iter_mut())
            .zip(damping.iter_mut())
            .zip(stall.iter_mut());
        for (servo, (((c, b), d), s)) in joints.zip(slots) {
            let cal = servo.calibration();
            if let Some(h) = &cal.holding {
                *c = from_f32(h.compliance);
                *b = from_f32(0.5 * servo.span_of(h.deadband_us));
                *d = from_f32(motor_damping(h.lag_s, h.compliance));
                *s = Some(from_f32(h.stall_torque));
            }
        }
        Sag {
            gravity,
            compliance,
            half_band,
            damping,
            stall,
            per_band_torque: from_f32(1.0 / BAND_TORQUE),
            band_torque: from_f32(BAND_TORQUE),
            speed_span: from_f32(SPEED_SPAN),
        }
    }

    /// How far each servo will rest from its command at `q` while asked to move at `qdot`
    /// (rad), in the direction its load turns it: the load over the stiffness, and half the
    /// band on the side of the net torque, the load's less the motor's damping of `qdot`.
    #[allow(
        clippy::indexing_slicing,
        reason = "the joint vectors indexed by `from_fn`'s own rows: cannot panic"
    )]
    pub fn sag(&self, robot: &Robot<T>, q: &Joints<T>, qdot: &Joints<T>) -> Joints<T> {
        let tau = self.gravity.torques(robot, q);
        // `times`: `*`'s bits, without the M0's 64-bit multiply calls (20 a tick). By index:
        // inside the loop over five zipped iterators the products cost more than the calls.
        Joints::from_fn(|i, _| {
            let (t, v) = (tau[i], qdot[i]);
            // Clamped before the products: 50 times a heavy payload's 20 N m, or times a
            // speed past any servo's, would overflow I11F21's 1024.
            let moving = self.damping[i].times(v.clamp(-self.speed_span, self.speed_span));
            let net = t - moving;
            let side = net
                .clamp(-self.band_torque, self.band_torque)
                .times(self.per_band_torque);
            t.times(self.compliance[i]) + side.times(self.half_band[i])
        })
    }

    /// The command that makes the servos rest at `q` moving at `qdot`: `q` less the sag.
    pub fn command(&self, robot: &Robot<T>, q: &Joints<T>, qdot: &Joints<T>) -> Joints<T> {
        q - self.sag(robot, q, qdot)
    }

    /// The first joint whose load at `q` exceeds its servo's stall torque.
    pub fn overload(&self, robot: &Robot<T>, q: &Joints<T>) -> Option<Overload<T>> {
        let tau = self.gravity.torques(robot, q);
        let mut joints = tau.iter().zip(self.stall.iter()).enumerate();
        joints.find_map(|(joint, (&torque, stall))| {
            let limit = (*stall)?;
            (torque.abs() > limit).then_some(Overload {
                joint,
                torque,
                limit,
            })
        })
    }
}
