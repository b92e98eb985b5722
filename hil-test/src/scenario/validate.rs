//! Every value of a scenario checked before anything runs: errors name the key, the value
//! and the allowed range.

use anyhow::{Context, Result, bail};
use lynx_firmware::link::MAX_KEEP_OUT_BOXES;
use lynx_firmware::robot::{Joints, Robot, RobotDescription};
use lynx_firmware::trajectory::Motion;

use super::{Analysis, Expected, Scenario};

pub(super) fn range(key: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if !(value.is_finite() && value >= lo && value <= hi) {
        bail!("`{key}` = {value} is out of range: allowed {lo} ..= {hi}");
    }
    Ok(())
}

impl Scenario {
    /// Checks every value; the first error names its key.
    pub(super) fn validate(&self) -> Result<()> {
        range(
            "mount.pedestal_height",
            self.mount.pedestal_height,
            0.0,
            0.5,
        )?;
        let f = &self.firmware;
        range("firmware.control_period", f.control_period, 0.005, 0.1)?;
        range("firmware.speed_scale", f64::from(f.speed_scale), 1e-3, 1.0)?;
        range("firmware.lead", f64::from(f.lead), 0.0, 0.2)?;
        range(
            "firmware.limit_margin",
            f64::from(f.limit_margin),
            0.0,
            0.35,
        )?;
        range("firmware.k_position", f64::from(f.k_position), 0.0, 1000.0)?;
        range(
            "firmware.k_orientation",
            f64::from(f.k_orientation),
            0.0,
            1000.0,
        )?;
        range(
            "firmware.watchdog_ticks",
            f64::from(f.watchdog_ticks),
            1.0,
            1000.0,
        )?;
        self.validate_plant()?;
        self.validate_parts()?;
        self.validate_tolerances()?;
        self.validate_motions()?;
        self.validate_expectations()
    }

    fn validate_plant(&self) -> Result<()> {
        let robot = Robot::<f64>::lynx();
        for (i, (&q, (&lo, &hi))) in self
            .plant
            .start
            .iter()
            .zip(robot.lower.iter().zip(robot.upper.iter()))
            .enumerate()
        {
            range(&format!("plant.start[{i}]"), q, lo, hi)?;
        }
        for (i, &e) in self.plant.calibration_error_deg.iter().enumerate() {
            range(&format!("plant.calibration_error_deg[{i}]"), e, -20.0, 20.0)?;
        }
        if let Some(n) = self.plant.solver_iterations {
            range("plant.solver_iterations", n as f64, 1.0, 16.0)?;
        }
        if let Some(g) = self.plant.servo_gain {
            range("plant.servo_gain", g, 1.0, 5000.0)?;
        }
        range(
            "plant.payload",
            self.plant.payload,
            0.0,
            lynx_plant::MAX_PAYLOAD,
        )?;
        if let Some(p) = self.firmware.payload {
            range("firmware.payload", p, 0.0, lynx_plant::MAX_PAYLOAD)?;
        }
        Ok(())
    }

    fn validate_tolerances(&self) -> Result<()> {
        let t = &self.tolerances;
        range("tolerances.position_rms", t.position_rms, 0.0, 1.0)?;
        range("tolerances.position_max", t.position_max, 0.0, 1.0)?;
        range("tolerances.orientation_max", t.orientation_max, 0.0, 4.0)?;
        range("tolerances.min_clearance", t.min_clearance, -1.0, 1.0)?;
        range("tolerances.place_position", t.place_position, 0.0, 1.0)?;
        range(
            "tolerances.place_orientation",
            t.place_orientation,
            0.0,
            3.2,
        )?;
        Ok(())
    }

    fn validate_motions(&self) -> Result<()> {
        let robot = Robot::<f64>::lynx();
        if self.motions.is_empty() {
            bail!("`motions` is empty: at least one [[motions]] is needed");
        }
        if self.environment.obstacles.len() > MAX_KEEP_OUT_BOXES {
            bail!(
                "`environment.obstacles` has {} entries: allowed 0 ..= {MAX_KEEP_OUT_BOXES}",
                self.environment.obstacles.len()
            );
        }
        for (i, o) in self.environment.obstacles.iter().enumerate() {
            for (k, &c) in o.position.iter().enumerate() {
                range(
                    &format!("environment.obstacles[{i}].position[{k}]"),
                    c,
                    -5.0,
                    5.0,
                )?;
            }
        }
        // Each motion must be one the firmware can build (its own parameter ranges).
        let desc = RobotDescription::LYNX;
        for (i, m) in self.motions.iter().enumerate() {
            range(
                &format!("motions[{i}].gripper"),
                f64::from(m.gripper),
                f64::from(desc.gripper[0]),
                f64::from(desc.gripper[1]),
            )?;
            let spec = m.spec(&desc).with_context(|| format!("motions[{i}]"))?;
            Motion::<f64>::new(&spec, &robot, &Joints::zeros())
                .map_err(|e| anyhow::anyhow!("motions[{i}]: {e}"))?;
        }
        Ok(())
    }

    /// The faults, the expected outcome and the analysis, which depend on each other.
    fn validate_expectations(&self) -> Result<()> {
        self.faults.validate()?;
        // A collision, or a fault that is a contact, names the pair that must touch.
        let contact_expected = self.expected == Expected::Collision
            || (self.expected == Expected::FaultDetected && self.faults.from_first_contact);
        match (&self.expected_contact, contact_expected) {
            (None, true) => bail!(
                "`expected = \"{}\"` needs `expected_contact`, the pair that must touch (\"finger_left / table\")",
                self.expected.outcome().name()
            ),
            (Some(_), false) => bail!(
                "`expected_contact` applies only to a collision or a contact fault (this scenario expects \"{}\")",
                self.expected.outcome().name()
            ),
            _ => {}
        }
        if self.expected == Expected::FaultDetected
            && ((self.faults.strikes_at().is_none() && !self.faults.from_first_contact)
                || self.faults.detect_within_ticks.is_none())
        {
            bail!(
                "`expected = \"fault_detected\"` needs a fault (`faults.ticks_stop_at`, `limp_at`, `reset_at` or `from_first_contact`) and `faults.detect_within_ticks`"
            );
        }
        if let Some(Analysis::SingleJointTwist { joint, .. }) = &self.analysis {
            range("analysis.joint", *joint as f64, 1.0, 5.0)?;
        }
        Ok(())
    }
}
