//! What the firmware is told of the load on its servos: the arm's gravity model with the
//! scenario's payload (`Configuration::gravity`), and each joint servo's holding figures in
//! its calibration (`SetCalibration`), as a user would measure them on the bench.

use lynx_firmware::gravity::GravityModel;
use lynx_firmware::servo::{Calibration, Holding};
use lynx_plant::ARM_SERVOS;

use super::Scenario;

impl Scenario {
    /// The gravity model the firmware is told, if it compensates the servos' sag: the arm's
    /// own, holding the payload the firmware believes (`firmware.payload`, else the plant's).
    pub fn gravity_model(&self) -> Option<GravityModel> {
        let f = &self.firmware;
        let payload = f.payload.unwrap_or(self.plant.payload);
        f.sag_compensation
            .then(|| GravityModel::LYNX.with_payload(payload as f32))
    }

    /// `base` with the holding figures of the plant's servo models where `base` has none:
    /// the compliance is one over the model's holding stiffness (motor damping x gain), the
    /// lag one over its loop gain (0 without `firmware.band_follows_motion`), the dead band
    /// and stall torque are the model's (the datasheet's stall torque where the model takes
    /// the URDF's, which equals it).
    pub fn believed_calibration(&self, base: &Calibration) -> Calibration {
        let models = self.plant_config().servos;
        let follows = self.firmware.band_follows_motion;
        let mut cal = *base;
        for ((joint, model), sheet) in cal
            .joints
            .iter_mut()
            .zip(models.iter())
            .zip(ARM_SERVOS.iter())
        {
            if joint.holding.is_none() {
                joint.holding = Some(Holding {
                    compliance: (1.0 / (model.motor_damping * model.gain)) as f32,
                    deadband_us: model.deadband_us as f32,
                    stall_torque: model.stall_torque.unwrap_or(sheet.stall_torque.value) as f32,
                    lag_s: if follows {
                        (1.0 / model.gain) as f32
                    } else {
                        0.0
                    },
                });
            }
        }
        cal
    }
}
