fn main() -> anyhow::Result<()> {
    let path = std::env::args().nth(1).expect("scenario path");
    let mut s = lynx_hil::scenario::Scenario::load(std::path::Path::new(&path))?;
    if let Ok(g) = std::env::var("GAIN") {
        s.plant.servo_gain = Some(g.parse()?);
    }
    if let Ok(l) = std::env::var("LEAD") {
        s.firmware.lead = l.parse()?;
    }
    let r = lynx_hil::harness::run_scenario(&s)?;
    println!(
        "rms {:.3} mm max {:.3} mm notes {:?}",
        r.summary.position_rms.unwrap_or(0.0) * 1e3,
        r.summary.position_max.unwrap_or(0.0) * 1e3,
        r.summary.notes
    );
    if std::env::var("QUIET").is_ok() {
        return Ok(());
    }
    for x in r
        .samples
        .iter()
        .filter(|x| x.position_error.is_some())
        .take(60)
    {
        println!(
            "{:.2} {} mt {:.3} err {:?} qc {:?} qm {:?}",
            x.t,
            x.state,
            x.motion_t,
            x.position_error.map(|e| (e * 1e3 * 100.0).round() / 100.0),
            x.q_cmd.map(|v| (v * 1000.0).round() / 1000.0),
            x.q_measured.map(|v| (v * 1000.0).round() / 1000.0)
        );
        if let Some(q) = x.q_ref {
            let d: Vec<f64> = (0..5)
                .map(|i| ((x.q_measured[i] - q[i]) * 1e4).round() / 10.0)
                .collect();
            println!("    dq_mrad {:?}", d);
        }
    }
    Ok(())
}
