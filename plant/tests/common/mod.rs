//! Helpers shared by the plant's regression tests.
#![allow(dead_code)]

use lynx_plant::{CHANNELS, JOINTS, Plant, PlantConfig};

/// Pulses (us) that put the joints at `q` and the gripper at `opening`, through the plant's
/// own physical calibration.
pub fn pulses_for(config: &PlantConfig, q: &[f64; JOINTS], opening: f64) -> [f64; CHANNELS] {
    let cal = &config.calibration;
    let mut p = [0.0; CHANNELS];
    for (i, (slot, angle)) in p.iter_mut().zip(q.iter()).enumerate() {
        *slot = cal.pulse_of_angle(i, *angle).expect("joint index");
    }
    p[5] = cal.pulse_of_opening(opening);
    p
}

/// Runs `steps` 1 ms steps holding the given pulses.
pub fn run(plant: &mut Plant, pulses: &[f64; CHANNELS], steps: usize) {
    plant.set_pulses(pulses).expect("valid pulses");
    for _ in 0..steps {
        plant.step();
    }
}

/// A small deterministic generator (xorshift64*), so tests need no seeding crate.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// URDF parent-child link pairs (sorted names), which must never be reported in contact.
pub fn adjacent_pairs() -> Vec<(String, String)> {
    let pairs = [
        ("base_link", "link1"),
        ("link1", "link2"),
        ("link2", "link3"),
        ("link3", "link4"),
        ("link4", "link5"),
        ("finger_left", "link5"),
        ("finger_right", "link5"),
        ("finger_left", "finger_right"),
    ];
    pairs
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}
