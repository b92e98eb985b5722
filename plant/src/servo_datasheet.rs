//! The arm's servos as their datasheets give them, and the servo model built from them.
//!
//! Hitec's datasheets at 6 V give each servo's stall torque, its no-load speed (s per 60 deg)
//! and, for the analog servos this arm uses, a dead band width of 8 us. Holding stiffness is
//! on no datasheet: the model's figure (motor damping times loop gain) is the project's
//! estimate, and so are the loop gain and the gear friction it keeps from the default model.

use serde::{Deserialize, Serialize};

use crate::config::{CHANNELS, JOINTS, ServoModel};

/// Where a figure comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// The manufacturer's datasheet (Hitec, at 6 V).
    Datasheet,
    /// The project's own estimate: no datasheet gives it.
    Estimate,
}

/// One figure and its source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Figure {
    /// The value, in SI units (N m, rad/s, us, N m/rad).
    pub value: f64,
    /// Where it comes from.
    pub source: Source,
}

const fn datasheet(value: f64) -> Figure {
    Figure {
        value,
        source: Source::Datasheet,
    }
}

/// One arm servo's figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoDatasheet {
    /// The servo's part number.
    pub part: &'static str,
    /// Stall torque (N m).
    pub stall_torque: Figure,
    /// Time to turn 60 deg without load (s), as the datasheet writes the speed.
    pub seconds_per_60_deg: Figure,
    /// Dead band width (us of pulse).
    pub deadband_us: Figure,
}

impl ServoDatasheet {
    /// The no-load speed (rad/s).
    pub fn no_load_speed(&self) -> f64 {
        60f64.to_radians() / self.seconds_per_60_deg.value
    }
}

/// Hitec's dead band width for its analog servos (us).
const HITEC_ANALOG_DEADBAND_US: Figure = datasheet(8.0);

/// Joints 1..5 (channels 0..4), at 6 V. The gripper's HS-422 drives the fingers through a
/// linkage whose force is an estimate (10 N per finger), so it keeps [`ServoModel::gripper`].
pub const ARM_SERVOS: [ServoDatasheet; JOINTS] = [
    ServoDatasheet {
        part: "HS-485HB",
        stall_torque: datasheet(0.59),
        seconds_per_60_deg: datasheet(0.18),
        deadband_us: HITEC_ANALOG_DEADBAND_US,
    },
    ServoDatasheet {
        part: "HS-805BB",
        stall_torque: datasheet(2.4),
        seconds_per_60_deg: datasheet(0.14),
        deadband_us: HITEC_ANALOG_DEADBAND_US,
    },
    ServoDatasheet {
        part: "HS-755HB",
        stall_torque: datasheet(1.3),
        seconds_per_60_deg: datasheet(0.23),
        deadband_us: HITEC_ANALOG_DEADBAND_US,
    },
    ServoDatasheet {
        part: "HS-645MG",
        stall_torque: datasheet(0.94),
        seconds_per_60_deg: datasheet(0.20),
        deadband_us: HITEC_ANALOG_DEADBAND_US,
    },
    ServoDatasheet {
        part: "HS-225MG",
        stall_torque: datasheet(0.47),
        seconds_per_60_deg: datasheet(0.11),
        deadband_us: HITEC_ANALOG_DEADBAND_US,
    },
];

/// Holding stiffness beyond the dead band (N m/rad), every arm servo: not on the datasheets.
/// It is the model's `motor_damping * gain` (10 N m s/rad * 500 1/s), kept from the default;
/// rapier's soft velocity constraint gives a little, so the elbow holds with about 4500.
pub const HOLDING_STIFFNESS: Figure = Figure {
    value: 5000.0,
    source: Source::Estimate,
};

/// Which servo model the plant's servos follow.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ServoModels {
    /// [`ARM_SERVOS`]: the datasheets' no-load speeds, stall torques and 8 us dead band. The
    /// shipped scenarios' figures come from it: where a datasheet and a flattering figure
    /// disagree, the datasheet wins.
    #[default]
    Datasheet,
    /// [`ServoModel::default`]: speeds capped at the URDF's limits (the toolbox's 2 and
    /// 5 rad/s) and a 1 us dead band, servos better than the datasheets': the model of the
    /// project's first figures, kept to compare with.
    Urdf,
}

impl ServoModels {
    /// The model of each channel (5 = gripper).
    pub fn models(self) -> [ServoModel; CHANNELS] {
        let mut out = [ServoModel::default(); CHANNELS];
        out[JOINTS] = ServoModel::gripper();
        if self == ServoModels::Datasheet {
            for (model, sheet) in out.iter_mut().zip(ARM_SERVOS.iter()) {
                model.deadband_us = sheet.deadband_us.value;
                model.speed_limit = Some(sheet.no_load_speed());
                model.stall_torque = Some(sheet.stall_torque.value);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holding_stiffness_is_the_default_models_damping_times_gain() {
        let m = ServoModel::default();
        assert_eq!(HOLDING_STIFFNESS.value, m.motor_damping * m.gain);
    }

    #[test]
    fn no_load_speed_is_60_deg_over_the_datasheets_time() {
        // HS-805BB: 0.14 s/60 deg is 7.48 rad/s.
        assert!((ARM_SERVOS[1].no_load_speed() - 7.4799).abs() < 1e-3);
    }
}
