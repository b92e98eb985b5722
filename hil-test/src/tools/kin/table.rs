//! The results as aligned tables for people (mm and degrees where a column says so).

use super::*;

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

fn joint_header(out: &mut String, label: &str, unit: &str) -> fmt::Result {
    write!(out, "{label:<18}")?;
    for i in 1..=JOINTS {
        write!(out, "{:>12}", format!("q{i}{unit}"))?;
    }
    writeln!(out)
}

/// `x` to `precision` decimals, without the sign of a value that rounds to zero.
fn fixed(x: f64, precision: usize) -> String {
    let s = format!("{x:.precision$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

fn row(out: &mut String, label: &str, values: &[f64], precision: usize) -> fmt::Result {
    write!(out, "{label:<18}")?;
    for &v in values {
        write!(out, "{:>12}", fixed(v, precision))?;
    }
    writeln!(out)
}

fn q_rows(out: &mut String, q: &[f64; JOINTS]) -> fmt::Result {
    joint_header(out, "", "")?;
    row(out, "q_rad", q, 6)?;
    row(out, "q_deg", &q.map(deg), 3)
}

fn twist_rows(out: &mut String, label: &str, xi: &[f64; 6]) -> fmt::Result {
    writeln!(
        out,
        "{label:<18}{:>12}{:>12}{:>12}{:>12}{:>12}{:>12}",
        "v_x_mm_s", "v_y_mm_s", "v_z_mm_s", "w_x_deg_s", "w_y_deg_s", "w_z_deg_s"
    )?;
    let shown: Vec<f64> = xi
        .iter()
        .enumerate()
        .map(|(i, &x)| if i < 3 { x * 1e3 } else { deg(x) })
        .collect();
    row(out, "", &shown, 4)
}

/// Renders an answer as an aligned table (mm and degrees where the column says so).
pub fn render_table(output: &Output) -> Result<String, fmt::Error> {
    let mut s = String::new();
    let out = &mut s;
    match output {
        Output::Fk(f) => {
            q_rows(out, &f.q)?;
            writeln!(out)?;
            writeln!(
                out,
                "{:<18}{:>12}{:>12}{:>12}",
                "point", "x_mm", "y_mm", "z_mm"
            )?;
            let o = &f.joint_origins;
            for (name, p) in [
                ("base", o.base),
                ("shoulder", o.shoulder),
                ("elbow", o.elbow),
                ("wrist", o.wrist),
                ("tool", o.tool),
            ] {
                row(out, name, &p.map(|x| x * 1e3), 3)?;
            }
            writeln!(out)?;
            writeln!(
                out,
                "{:<18}{:>12}{:>12}{:>12}{:>12}",
                "tool pose", "x_axis", "y_axis", "z_axis", "origin_mm"
            )?;
            // The rows of the homogeneous matrix without its constant last row.
            for (r, name) in f.pose.iter().zip(["x", "y", "z"]) {
                let shown = [r[0], r[1], r[2], r[3] * 1e3];
                row(out, name, &shown, 6)?;
            }
        }
        Output::Jacobian(j) => {
            q_rows(out, &j.q)?;
            writeln!(out)?;
            joint_header(out, "jacobian", "")?;
            for (r, name) in j.jacobian.iter().zip([
                "v_x (m/rad)",
                "v_y (m/rad)",
                "v_z (m/rad)",
                "w_x (rad/rad)",
                "w_y (rad/rad)",
                "w_z (rad/rad)",
            ]) {
                row(out, name, r, 6)?;
            }
            writeln!(out)?;
            row(out, "singular_values", &j.singular_values, 6)?;
            writeln!(out, "{:<18}{:>12}", "rank", j.rank)?;
            writeln!(out, "{:<18}{:>12.4e}", "manipulability", j.manipulability)?;
            writeln!(out, "{:<18}{:>12}", "singularity", j.singularity)?;
            if let (Some(qd), Some(xi)) = (&j.qdot, &j.xi) {
                writeln!(out)?;
                joint_header(out, "", "")?;
                row(out, "qdot_rad_s", qd, 6)?;
                twist_rows(out, "xi = J qdot", xi)?;
            }
        }
        Output::Ik(k) => {
            write!(out, "{:<8}{:<7}{:<7}", "branch", "base", "elbow")?;
            for i in 1..=JOINTS {
                write!(out, "{:>10}", format!("q{i}_deg"))?;
            }
            writeln!(out, "  {:<15}violation", "within_limits")?;
            for (n, b) in k.branches.iter().enumerate() {
                write!(out, "{:<8}{:<7}{:<7}", n + 1, b.base, b.elbow)?;
                for v in b.q {
                    write!(out, "{:>10}", fixed(deg(v), 3))?;
                }
                let within = if b.within_limits { "yes" } else { "no" };
                let why = b.violation.as_ref().map_or("", |v| v.message.as_str());
                writeln!(out, "  {within:<15}{why}")?;
            }
        }
        Output::Ivk(v) => {
            q_rows(out, &v.q)?;
            twist_rows(out, "xi (requested)", &v.xi)?;
            writeln!(out)?;
            joint_header(out, "", "")?;
            row(out, "qdot_rad_s", &v.qdot, 6)?;
            row(out, "qdot_deg_s", &v.qdot.map(deg), 3)?;
            twist_rows(out, "residual", &v.residual)?;
            writeln!(out)?;
            writeln!(
                out,
                "{:<18}{:>12.4e}",
                "relative_residual", v.relative_residual
            )?;
            writeln!(out, "{:<18}{:>12.6}", "sigma_min", v.sigma_min)?;
            writeln!(out, "{:<18}{:>12.6}", "damping", v.damping)?;
            writeln!(out, "{:<18}{:>12}", "quality", v.quality)?;
        }
    }
    Ok(s)
}
