//! Prints the cost of one 1 kHz plant step, the real-time factor and the tracking error.
//!
//! `cargo run -p lynx-plant --release --example step_time [steps] [filter]`
//!
//! Every configuration (bare arm, and arm on its pedestal over the table with two obstacles;
//! 1, 2 and 4 substeps of one Gauss-Seidel sweep, and the default) follows the servo test's
//! 0.25 Hz, 1 rad sine on every joint, so the time is that of a scenario's motion and the
//! error is comparable with the 5 mrad the tests allow. `filter` keeps the configurations
//! whose label contains it.

use std::f64::consts::PI;
use std::time::Instant;

use anyhow::Context;
use lynx_plant::{DT, Obstacle, Plant, PlantConfig, Pose, Shape};

/// The scenario-like surroundings: two obstacles on the table, clear of the sine's sweep.
fn obstacles() -> Vec<Obstacle> {
    vec![
        Obstacle {
            name: "cup".to_string(),
            shape: Shape::Cylinder {
                radius: 0.04,
                half_height: 0.05,
            },
            pose: Pose::from_translation([0.25, 0.0, 0.05]),
        },
        Obstacle {
            name: "block".to_string(),
            shape: Shape::Box {
                half_extents: [0.03, 0.03, 0.03],
            },
            pose: Pose::from_translation([-0.2, 0.15, 0.03]),
        },
    ]
}

/// The 1-minute load average, so each figure can be read against the machine's busyness.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".to_string())
}

fn measure(label: &str, config: &PlantConfig, steps: usize) -> anyhow::Result<()> {
    let load = load_average();
    let mut plant = Plant::new(config).with_context(|| format!("building `{label}`"))?;
    let cal = config.calibration;
    let w = 2.0 * PI * 0.25;
    let mut worst = 0.0f64;
    let mut elapsed = 0.0;
    for k in 0..steps {
        let s = (w * (k as f64 + 1.0) * DT).sin();
        let q = [s, 0.8 * s, -0.8 * s, s, s];
        let mut pulses = plant.pulses();
        for (i, (p, a)) in pulses.iter_mut().zip(q.iter()).enumerate() {
            *p = cal.pulse_of_angle(i, *a).context("joint index")?;
        }
        plant.set_pulses(&pulses)?;
        // Only the step is timed: the readouts below are the tracking check, not the plant.
        let t0 = Instant::now();
        plant.step();
        elapsed += t0.elapsed().as_secs_f64();
        // The first 300 ms are the servos catching up with the sine's start slope.
        if k > 300 {
            for (a, b) in plant.joint_angles().iter().zip(q.iter()) {
                worst = worst.max((a - b).abs());
            }
        }
    }
    let us = elapsed / steps as f64 * 1e6;
    let n = 2000;
    let t0 = Instant::now();
    for _ in 0..n {
        std::hint::black_box(plant.clearances());
    }
    let clear_us = t0.elapsed().as_secs_f64() / f64::from(n) * 1e6;
    println!(
        "{label:<40} {us:6.1} us/step  real-time {:5.1}x  sine error {:4.2} mrad  \
         clearances {clear_us:4.1} us  load {load}",
        DT * 1e6 / us,
        worst * 1e3,
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let steps = match args.next() {
        Some(s) => s
            .parse()
            .with_context(|| format!("steps must be a count, got `{s}`"))?,
        None => 10_000,
    };
    let filter = args.next().unwrap_or_default();
    let bare = PlantConfig {
        table: None,
        pedestal_height: 0.0,
        ..PlantConfig::default()
    };
    let surroundings = PlantConfig {
        obstacles: obstacles(),
        ..PlantConfig::default()
    };
    for (name, base) in [
        ("bare arm", &bare),
        ("table+pedestal+2 obstacles", &surroundings),
    ] {
        let default = (base.solver_iterations, base.pgs_iterations);
        for (substeps, sweeps) in [(1, 1), (2, 1), (4, 1), default] {
            let mut label = format!("{name}, {substeps}x{sweeps}");
            if (substeps, sweeps) == default {
                label.push_str(" (default)");
            }
            if !label.contains(filter.as_str()) {
                continue;
            }
            let config = PlantConfig {
                solver_iterations: substeps,
                pgs_iterations: sweeps,
                ..base.clone()
            };
            measure(&label, &config, steps)?;
        }
    }
    Ok(())
}
