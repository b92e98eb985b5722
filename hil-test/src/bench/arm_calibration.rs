//! The calibration of one real arm, as its owner writes it in a TOML file: for each joint
//! the pulse at zero angle, the degrees per microsecond and the direction, and the pulse
//! limits; for the gripper its zero and millimetres per microsecond. A key left out keeps
//! the shipped Legend arm's value (ARCHITECTURE.md, calibration), so a file may name only
//! what was measured. `hil-test/calibration/legend.toml` is the commented example.
//!
//! The AL5D's wiring is fixed here: joints 1..5 on SSC-32U channels 0..4, the gripper on
//! channel 5, because the digital twin drives its servo `i` from channel `i`.
//!
//! The same numbers go to the firmware (its belief, through `SetCalibration`) and to the
//! twin's plant (its truth): before the real arm moves, the twin is the arm as calibrated.

use std::path::Path;

use anyhow::{Context, Result};
use lynx_firmware::servo::{Calibration, Holding, Servos};
use lynx_plant::PhysicalCalibration;
use serde::Deserialize;

/// One joint's section (`[joint1]` .. `[joint5]`); every key optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointKeys {
    zero_us: Option<f64>,
    deg_per_us: Option<f64>,
    direction: Option<i8>,
    min_us: Option<u16>,
    max_us: Option<u16>,
    /// How the servo holds a load (all three or none): rad per N m beyond the dead band.
    compliance: Option<f32>,
    /// The dead band (us).
    deadband_us: Option<f32>,
    /// The stall torque (N m).
    stall_torque: Option<f32>,
    /// The position loop's time constant (s), with the holding figures; left out: 0, the
    /// dead band's side is then the load's alone.
    lag_s: Option<f32>,
}

impl JointKeys {
    /// The holding figures, if the section gives them; one or two of the three is an error
    /// naming the missing keys, and so is a lag without them.
    fn holding(&self, joint: usize) -> Result<Option<Holding>> {
        match (self.compliance, self.deadband_us, self.stall_torque) {
            (Some(compliance), Some(deadband_us), Some(stall_torque)) => Ok(Some(Holding {
                compliance,
                deadband_us,
                stall_torque,
                lag_s: self.lag_s.unwrap_or(0.0),
            })),
            (None, None, None) if self.lag_s.is_some() => anyhow::bail!(
                "[joint{}]: `lag_s` goes with the holding figures: `compliance`, `deadband_us`, \
                 `stall_torque` missing",
                joint + 1
            ),
            (None, None, None) => Ok(None),
            (c, d, t) => {
                let missing: Vec<&str> =
                    [("compliance", c), ("deadband_us", d), ("stall_torque", t)]
                        .into_iter()
                        .filter(|(_, v)| v.is_none())
                        .map(|(k, _)| k)
                        .collect();
                anyhow::bail!(
                    "[joint{}]: the holding figures go together: `{}` missing",
                    joint + 1,
                    missing.join("`, `")
                )
            }
        }
    }
}

/// The `[gripper]` section; every key optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct GripperKeys {
    zero_us: Option<f64>,
    mm_per_us: Option<f64>,
    min_us: Option<u16>,
    max_us: Option<u16>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    joint1: JointKeys,
    #[serde(default)]
    joint2: JointKeys,
    #[serde(default)]
    joint3: JointKeys,
    #[serde(default)]
    joint4: JointKeys,
    #[serde(default)]
    joint5: JointKeys,
    #[serde(default)]
    gripper: GripperKeys,
}

/// A validated calibration of one arm on channels 0..5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmCalibration {
    /// What the firmware is told.
    pub firmware: Calibration,
    /// The same numbers as the plant's physical calibration (channel `i` drives servo `i`).
    pub physical: PhysicalCalibration,
}

impl Default for ArmCalibration {
    /// The shipped Legend arm.
    fn default() -> Self {
        ArmCalibration {
            firmware: Calibration::LEGEND,
            physical: PhysicalCalibration::default(),
        }
    }
}

impl ArmCalibration {
    /// Reads and validates a calibration file; errors name the file, key, value and limit.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the calibration file {}", path.display()))?;
        Self::parse(&text).with_context(|| format!("calibration file {}", path.display()))
    }

    /// Parses and validates calibration TOML text.
    pub fn parse(text: &str) -> Result<Self> {
        let file: File = toml::from_str(text)?;
        let mut cal = Calibration::LEGEND;
        // The plant keeps the file's numbers in f64; the firmware gets them in its f32.
        let mut physical = PhysicalCalibration::default();
        let sections = [
            &file.joint1,
            &file.joint2,
            &file.joint3,
            &file.joint4,
            &file.joint5,
        ];
        for (i, (j, keys)) in cal.joints.iter_mut().zip(sections).enumerate() {
            if let Some(z) = keys.zero_us {
                j.zero_us = z as f32;
                physical.zero_us[i] = z;
            }
            if let Some(r) = keys.deg_per_us {
                j.deg_per_us = r as f32;
                physical.deg_per_us[i] = r;
            }
            if let Some(d) = keys.direction {
                j.direction = d;
                physical.direction[i] = f64::from(d);
            }
            j.min_us = keys.min_us.unwrap_or(j.min_us);
            j.max_us = keys.max_us.unwrap_or(j.max_us);
            j.holding = keys.holding(i)?.or(j.holding);
        }
        let (g, keys) = (&mut cal.gripper, &file.gripper);
        if let Some(z) = keys.zero_us {
            g.zero_us = z as f32;
            physical.zero_us[5] = z;
        }
        if let Some(r) = keys.mm_per_us {
            g.mm_per_us = r as f32;
            physical.gripper_mm_per_us = r;
        }
        g.min_us = keys.min_us.unwrap_or(g.min_us);
        g.max_us = keys.max_us.unwrap_or(g.max_us);
        // The firmware's own checks name the servo, the field, the value and the limit.
        Servos::new(&cal)?;
        Ok(ArmCalibration {
            firmware: cal,
            physical,
        })
    }

    /// The pulse limits (us) of servo `i`.
    pub fn pulse_range(&self, i: usize) -> Option<(u16, u16)> {
        match i {
            0..=4 => self.firmware.joints.get(i).map(|j| (j.min_us, j.max_us)),
            5 => Some((self.firmware.gripper.min_us, self.firmware.gripper.max_us)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> String {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/legend.toml");
        std::fs::read_to_string(path).expect("the shipped example calibration")
    }

    #[test]
    fn the_shipped_example_is_the_legend_arm() {
        let c = ArmCalibration::parse(&shipped()).expect("parses");
        assert_eq!(c, ArmCalibration::default());
        assert_eq!(c.physical, PhysicalCalibration::default());
    }

    #[test]
    fn an_empty_file_is_the_legend_arm() {
        assert_eq!(
            ArmCalibration::parse("").expect("parses"),
            ArmCalibration::default()
        );
    }

    #[test]
    fn a_key_overrides_only_its_own_value() {
        let c = ArmCalibration::parse("[joint3]\nzero_us = 1530\n").expect("parses");
        assert_eq!(c.firmware.joints[2].zero_us, 1530.0);
        assert_eq!(c.physical.zero_us[2], 1530.0);
        assert_eq!(c.firmware.joints[1], Calibration::LEGEND.joints[1]);
    }

    #[test]
    fn errors_name_the_servo_key_value_and_limit() {
        let msg = |text: &str| format!("{:#}", ArmCalibration::parse(text).unwrap_err());
        let m = msg("[joint2]\nmax_us = 2600\n");
        assert!(
            m.contains("joint 2") && m.contains("max_us") && m.contains("2600"),
            "{m}"
        );
        assert!(m.contains("2500"), "{m}");
        let m = msg("[joint4]\ndirection = 2\n");
        assert!(m.contains("direction") && m.contains('2'), "{m}");
        let m = msg("[joint1]\nzero = 1400\n");
        assert!(m.contains("zero"), "unknown key named: {m}");
        let m = msg("[gripper]\nmm_per_us = 0.0\n");
        assert!(m.contains("mm_per_us"), "{m}");
        let m = msg("[joint3]\ncompliance = 0.0002\n");
        assert!(
            m.contains("[joint3]") && m.contains("`deadband_us`, `stall_torque` missing"),
            "{m}"
        );
        let m = msg("[joint3]\ncompliance = 0.5\ndeadband_us = 1\nstall_torque = 1.3\n");
        assert!(
            m.contains("holding.compliance") && m.contains("0.5") && m.contains("0.1"),
            "{m}"
        );
    }

    #[test]
    fn holding_figures_given_together_reach_the_firmware() {
        let c = ArmCalibration::parse(
            "[joint3]\ncompliance = 0.0002\ndeadband_us = 8\nstall_torque = 1.3\n",
        )
        .expect("parses");
        let h = c.firmware.joints[2].holding.expect("joint 3 holds");
        assert_eq!(
            (h.compliance, h.deadband_us, h.stall_torque, h.lag_s),
            (0.0002, 8.0, 1.3, 0.0)
        );
        assert_eq!(c.firmware.joints[1].holding, None);
    }

    #[test]
    fn a_loop_lag_goes_with_the_holding_figures_and_is_checked() {
        let with = "[joint3]\ncompliance = 0.0002\ndeadband_us = 8\nstall_torque = 1.3\n";
        let c = ArmCalibration::parse(&format!("{with}lag_s = 0.002\n")).expect("parses");
        assert_eq!(c.firmware.joints[2].holding.map(|h| h.lag_s), Some(0.002));
        let alone = ArmCalibration::parse("[joint3]\nlag_s = 0.002\n").unwrap_err();
        let m = format!("{alone:#}");
        assert!(m.contains("[joint3]") && m.contains("`lag_s`"), "{m}");
        let long = ArmCalibration::parse(&format!("{with}lag_s = 0.5\n")).unwrap_err();
        let m = format!("{long:#}");
        assert!(
            m.contains("holding.lag_s") && m.contains("0.5") && m.contains("0.1"),
            "{m}"
        );
    }
}
