//! The hobby-servo law, free of physics: pulse -> target, error -> commanded speed.

use crate::config::ServoModel;

/// What one servo is asked to do in a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// No pulse: the amplifier is off and the joint is free (but for gear friction).
    Limp,
    /// Drive towards a target at a commanded speed, with at most `max_effort`.
    Move {
        /// Target position (rad or m), inside the joint's range.
        target: f64,
        /// Commanded speed (rad/s or m/s).
        velocity: f64,
        /// Torque (force) cap: the stall torque.
        max_effort: f64,
    },
}

/// The figures of one servo after merging its model with the URDF.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoParams {
    /// Velocity-loop gain (1/s).
    pub gain: f64,
    /// Half the deadband, in joint units (rad or m).
    pub deadband_half: f64,
    /// Speed the velocity loop stays under (rad/s or m/s): the limit less its margin.
    pub speed_limit: f64,
    /// Stall torque (N m or N).
    pub stall_torque: f64,
    /// Joint range the target is clamped to.
    pub range: [f64; 2],
}

impl ServoParams {
    /// Merges a model with the URDF's limits; `units_per_us` is the calibration slope.
    pub fn new(
        model: &ServoModel,
        units_per_us: f64,
        urdf_speed: f64,
        urdf_effort: f64,
        range: [f64; 2],
    ) -> Self {
        Self {
            gain: model.gain,
            deadband_half: 0.5 * model.deadband_us * units_per_us.abs(),
            speed_limit: model.speed_limit.unwrap_or(urdf_speed) * (1.0 - model.speed_margin),
            stall_torque: model.stall_torque.unwrap_or(urdf_effort),
            range,
        }
    }

    /// The drive for a target (already in joint units) at the current position.
    ///
    /// The error is measured beyond the deadband, so the commanded speed is continuous and
    /// the servo settles anywhere within half the deadband of its target, as a real one does.
    pub fn drive(&self, target: f64, position: f64) -> Drive {
        let target = target.clamp(self.range[0], self.range[1]);
        let error = target - position;
        let beyond = (error.abs() - self.deadband_half).max(0.0).copysign(error);
        Drive::Move {
            target,
            velocity: (self.gain * beyond).clamp(-self.speed_limit, self.speed_limit),
            max_effort: self.stall_torque,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ServoParams {
        ServoParams {
            gain: 500.0,
            deadband_half: 0.001,
            speed_limit: 2.0,
            stall_torque: 1.3,
            range: [-1.8, 1.7],
        }
    }

    fn velocity(d: Drive) -> f64 {
        match d {
            Drive::Move { velocity, .. } => velocity,
            Drive::Limp => f64::NAN,
        }
    }

    #[test]
    fn no_drive_inside_deadband() {
        assert_eq!(velocity(params().drive(0.5009, 0.5)), 0.0);
        assert_eq!(velocity(params().drive(0.4991, 0.5)), 0.0);
    }

    #[test]
    fn speed_is_gain_times_error_beyond_deadband() {
        let v = velocity(params().drive(0.503, 0.5));
        assert!((v - 500.0 * 0.002).abs() < 1e-9, "{v}");
        let v = velocity(params().drive(0.497, 0.5));
        assert!((v + 500.0 * 0.002).abs() < 1e-9, "{v}");
    }

    #[test]
    fn speed_saturates_at_limit() {
        assert_eq!(velocity(params().drive(1.5, 0.0)), 2.0);
        assert_eq!(velocity(params().drive(-1.5, 0.0)), -2.0);
    }

    #[test]
    fn target_is_clamped_to_range() {
        match params().drive(3.0, 0.0) {
            Drive::Move { target, .. } => assert_eq!(target, 1.7),
            Drive::Limp => panic!("limp"),
        }
    }

    #[test]
    fn urdf_limits_fill_unset_model_fields() {
        let p = ServoParams::new(&ServoModel::default(), 0.00178, 5.0, 0.94, [-1.9, 1.7]);
        assert!(
            (p.speed_limit - 5.0 * 0.95).abs() < 1e-12,
            "{}",
            p.speed_limit
        );
        assert_eq!(p.stall_torque, 0.94);
        assert!((p.deadband_half - 0.5 * 0.00178).abs() < 1e-15);
    }
}
