//! The firmware's typed refusals said the way a person reads them: the comparison in the
//! quantity's units ("clearance 19.99 mm to a keep-out zone is under the 20.00 mm margin"),
//! not raw wire numbers.

use lynx_firmware::link::{Check, PreflightFailure};

/// `value` and `limit` scaled to a unit, with as many decimals (from `min`) as it takes
/// for them to read differently: 19.9999 mm against a 20 mm margin is not "20.00 under 20.00".
fn pair(value: f32, limit: f32, scale: f64, min: usize) -> (String, String) {
    let (v, l) = (f64::from(value) * scale, f64::from(limit) * scale);
    let mut d = min;
    while d < 6 && format!("{v:.d$}") == format!("{l:.d$}") {
        d += 1;
    }
    (format!("{v:.d$}"), format!("{l:.d$}"))
}

fn mm(value: f32, limit: f32) -> (String, String) {
    let (v, l) = pair(value, limit, 1e3, 2);
    (format!("{v} mm"), format!("{l} mm"))
}

fn angle(value: f32, limit: f32) -> (String, String) {
    let (v, l) = pair(value, limit, 180.0 / std::f64::consts::PI, 1);
    (format!("{v} deg"), format!("{l} deg"))
}

/// A preflight refusal in words: what, where, when, against which limit.
pub fn preflight(f: &PreflightFailure) -> String {
    let joint = f
        .joint
        .map_or(String::new(), |j| format!("joint {}", u16::from(j) + 1));
    let what = match f.check {
        Check::JointLimit => {
            let (v, l) = angle(f.value, f.limit);
            format!("{joint} would reach {v}, past its limit {l}")
        }
        Check::SpeedLimit => format!(
            "{joint} would turn at {:.2} rad/s, over its {:.2} rad/s limit",
            f.value, f.limit
        ),
        Check::Singularity => format!(
            "the smallest singular value of J would fall to {:.4}, under the {:.4} allowed",
            f.value, f.limit
        ),
        Check::KeepOut => {
            let (v, l) = mm(f.value, f.limit);
            format!("clearance {v} to a keep-out zone is under the {l} margin")
        }
        Check::Reachability => format!("the tool point is {} out of reach", mm(f.value, 0.0).0),
        Check::OrientationInfeasible => {
            let (v, l) = angle(f.value, f.limit);
            format!("the orientation is {v} from one the arm can take, over the {l} allowed")
        }
        Check::Load => format!(
            "{joint} would hold {:.2} N m against gravity (the arm and its payload), over its servo's {:.2} N m stall torque",
            f.value.abs(),
            f.limit
        ),
        Check::Parameters => format!(
            "a motion parameter is {}, beyond its limit {}",
            f.value, f.limit
        ),
    };
    let at = match f.point {
        Some([x, y, z]) => format!(
            " at t = {:.2} s, point ({:.1}, {:.1}, {:.1}) mm",
            f.t,
            f64::from(x) * 1e3,
            f64::from(y) * 1e3,
            f64::from(z) * 1e3
        ),
        None => format!(" at t = {:.2} s", f.t),
    };
    format!("preflight refused: {what}{at}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keep_out_is_said_in_millimetres() {
        let f = PreflightFailure {
            check: Check::KeepOut,
            t: 0.9,
            joint: None,
            point: Some([0.22, 0.02, -0.06]),
            value: 0.019_999_998,
            limit: 0.02,
        };
        assert_eq!(
            preflight(&f),
            "preflight refused: clearance 19.999998 mm to a keep-out zone is under the 20.000000 mm margin at t = 0.90 s, point (220.0, 20.0, -60.0) mm"
        );
    }

    #[test]
    fn joint_limits_are_said_in_degrees_with_the_joint() {
        let f = PreflightFailure {
            check: Check::JointLimit,
            t: 0.32,
            joint: Some(4),
            point: None,
            value: 1.6,
            limit: 1.5,
        };
        let text = preflight(&f);
        assert!(text.contains("joint 5 would reach 91.7 deg"), "{text}");
        assert!(text.contains("past its limit 85.9 deg"), "{text}");
    }
}
