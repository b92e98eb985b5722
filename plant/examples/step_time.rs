//! Prints the cost of one 1 kHz plant step and the real-time factor.
//!
//! `cargo run -p lynx-plant --release --example step_time`

use std::time::Instant;

use lynx_plant::{DT, Plant, PlantConfig};

fn measure(label: &str, config: &PlantConfig, steps: usize) -> anyhow::Result<()> {
    let mut plant = Plant::new(config)?;
    let cal = config.calibration;
    let mut pulses = plant.pulses();
    let t0 = Instant::now();
    for k in 0..steps {
        // A slow swing keeps the solver busy the way a scenario does.
        let s = (2.0 * std::f64::consts::PI * 0.25 * k as f64 * DT).sin();
        for (i, p) in pulses.iter_mut().enumerate().take(5) {
            *p = cal.pulse_of_angle(i, 0.5 * s).unwrap_or(1500.0);
        }
        plant.set_pulses(&pulses)?;
        plant.step();
    }
    let us = t0.elapsed().as_secs_f64() / steps as f64 * 1e6;
    let t0 = Instant::now();
    let n = 2000;
    for _ in 0..n {
        std::hint::black_box(plant.clearances());
    }
    let clear_us = t0.elapsed().as_secs_f64() / f64::from(n) * 1e6;
    println!(
        "{label:<28} {us:7.1} us/step  real-time factor {:6.1}x  clearances {clear_us:5.1} us",
        DT * 1e6 / us
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let steps = 10_000;
    let bare = PlantConfig {
        table: None,
        pedestal_height: 0.0,
        ..PlantConfig::default()
    };
    measure("bare arm", &bare, steps)?;
    measure("arm + pedestal + table", &PlantConfig::default(), steps)?;
    for it in [1, 2] {
        let c = PlantConfig {
            solver_iterations: it,
            ..bare.clone()
        };
        measure(&format!("bare arm, {it} solver iteration(s)"), &c, steps)?;
    }
    Ok(())
}
