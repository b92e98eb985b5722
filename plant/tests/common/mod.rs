//! Helpers shared by the plant's regression tests.
#![allow(dead_code)]

use lynx_plant::kinematics::Chain;
use lynx_plant::{CHANNELS, JOINTS, Plant, PlantConfig};
use rapier3d_urdf::urdf_rs;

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

/// Gravity torque about each joint axis: sum of (c - p) x m g . axis over the links after it,
/// from the URDF's masses and the f64 chain: a second method for the servo torque readout.
pub fn gravity_torques(q: &[f64; JOINTS], gravity: [f64; 3]) -> [f64; JOINTS] {
    let robot = urdf_rs::read_file(PlantConfig::default_urdf()).expect("urdf");
    let chain = Chain::new(&robot).expect("chain");
    let config = lynx_plant::kinematics::Configuration {
        q: *q,
        opening: 0.0,
    };
    let joint_links = ["link1", "link2", "link3", "link4", "link5"];
    let axes = [
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
    ];
    // Whether `link` rides on `joint_link` (is it, or a descendant of it).
    let rides_on = |link: &str, joint_link: &str| {
        let mut at = Some(link);
        while let Some(name) = at {
            if name == joint_link {
                return true;
            }
            at = chain.parent_of(name);
        }
        false
    };
    let mut out = [0.0; 5];
    for (j, slot) in out.iter_mut().enumerate() {
        let frame = chain.pose_in_base(joint_links[j], &config).expect("link");
        let axis = frame.transform_vector(axes[j]);
        let p = frame.translation;
        for l in robot
            .links
            .iter()
            .filter(|l| rides_on(&l.name, joint_links[j]))
        {
            let c = chain
                .pose_in_base(&l.name, &config)
                .expect("link")
                .transform_point(l.inertial.origin.xyz.0);
            let r = [c[0] - p[0], c[1] - p[1], c[2] - p[2]];
            let m = l.inertial.mass.value;
            let f = gravity.map(|g| g * m);
            let t = [
                r[1] * f[2] - r[2] * f[1],
                r[2] * f[0] - r[0] * f[2],
                r[0] * f[1] - r[1] * f[0],
            ];
            *slot += t[0] * axis[0] + t[1] * axis[1] + t[2] * axis[2];
        }
    }
    out
}
