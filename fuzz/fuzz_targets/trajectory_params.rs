//! Arbitrary `f32` parameters into `Motion::<f32>::new` for every kind of motion, from an
//! arbitrary start inside the joint limits; a motion that builds is sampled at arbitrary
//! times and at every control period: never panics, and every sample is finite.
#![no_main]

use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use lynx_firmware::motion::{
    CartesianWaypoint, JointWaypoint, MAX_WAYPOINTS, MotionSpec, Orientation, Pitch, Roll,
    TimeScaling,
};
use lynx_firmware::robot::{Joints, Robot};
use lynx_firmware::trajectory::{Motion, Sample, Trajectory};

/// Samples at the control period at most (20 ms over up to 600 s would be 30 000).
const MAX_PERIOD_SAMPLES: usize = 400;

/// Any `f32` one time in four, else a value in the range of a plausible motion.
fn num(u: &mut Unstructured, lo: f32, hi: f32) -> Result<f32> {
    if u.ratio(1, 4)? {
        return u.arbitrary();
    }
    let k: u16 = u.arbitrary()?;
    Ok(lo + (hi - lo) * f32::from(k) / f32::from(u16::MAX))
}

fn vec3(u: &mut Unstructured, lo: f32, hi: f32) -> Result<[f32; 3]> {
    Ok([num(u, lo, hi)?, num(u, lo, hi)?, num(u, lo, hi)?])
}

fn orientation(u: &mut Unstructured) -> Result<Orientation> {
    let pitch = match u.choose_index(3)? {
        0 => Pitch::Constant(num(u, -1.5, 1.5)?),
        1 => Pitch::Sine {
            offset: num(u, -1.0, 1.0)?,
            amplitude: num(u, 0.0, 1.0)?,
            omega: num(u, -10.0, 10.0)?,
        },
        _ => Pitch::MaxWorkspace,
    };
    let roll = if u.arbitrary()? {
        Roll::Linear {
            start: num(u, -3.0, 3.0)?,
            rate: num(u, -10.0, 10.0)?,
        }
    } else {
        Roll::Sine {
            offset: num(u, -3.0, 3.0)?,
            amplitude: num(u, 0.0, 2.0)?,
            omega: num(u, -10.0, 10.0)?,
        }
    };
    Ok(Orientation { pitch, roll })
}

fn scaling(u: &mut Unstructured) -> Result<TimeScaling> {
    Ok(*u.choose(&[
        TimeScaling::Quintic,
        TimeScaling::Trapezoidal,
        TimeScaling::Step,
    ])?)
}

fn spec(u: &mut Unstructured) -> Result<MotionSpec> {
    Ok(match u.choose_index(5)? {
        0 => MotionSpec::Line {
            start: vec3(u, -0.5, 0.5)?,
            end: vec3(u, -0.5, 0.5)?,
            duration: num(u, 0.0, 5.0)?,
            orientation: orientation(u)?,
        },
        1 => MotionSpec::Circle {
            center: vec3(u, -0.5, 0.5)?,
            radius: num(u, 0.0, 0.3)?,
            u: vec3(u, -1.0, 1.0)?,
            v: vec3(u, -1.0, 1.0)?,
            omega: num(u, -10.0, 10.0)?,
            phase: num(u, -7.0, 7.0)?,
            duration: num(u, 0.0, 5.0)?,
            orientation: orientation(u)?,
        },
        2 => MotionSpec::JointVelocity {
            qdot: [
                num(u, -6.0, 6.0)?,
                num(u, -6.0, 6.0)?,
                num(u, -6.0, 6.0)?,
                num(u, -6.0, 6.0)?,
                num(u, -6.0, 6.0)?,
            ],
            max_duration: num(u, 0.0, 5.0)?,
        },
        3 => {
            let mut points = heapless::Vec::new();
            for _ in 0..u.int_in_range(0..=MAX_WAYPOINTS)? {
                let p = JointWaypoint {
                    q: [
                        num(u, -2.0, 2.0)?,
                        num(u, -2.0, 2.0)?,
                        num(u, -2.0, 2.0)?,
                        num(u, -2.0, 2.0)?,
                        num(u, -2.0, 2.0)?,
                    ],
                    duration: num(u, 0.0, 3.0)?,
                };
                let _ = points.push(p);
            }
            MotionSpec::JointWaypoints {
                points,
                scaling: scaling(u)?,
            }
        }
        _ => {
            let mut points = heapless::Vec::new();
            for _ in 0..u.int_in_range(0..=MAX_WAYPOINTS)? {
                let p = CartesianWaypoint {
                    position: vec3(u, -0.5, 0.5)?,
                    pitch: num(u, -1.5, 1.5)?,
                    roll: num(u, -3.0, 3.0)?,
                    duration: num(u, 0.0, 3.0)?,
                };
                let _ = points.push(p);
            }
            MotionSpec::CartesianWaypoints {
                points,
                scaling: scaling(u)?,
            }
        }
    })
}

fn check(motion: &Motion<f32>, t: f32) {
    let finite = |xs: &[f32]| xs.iter().all(|x| x.is_finite());
    match motion.sample(t) {
        Ok(Sample::Cartesian(c)) => assert!(
            finite(c.position.as_slice())
                && finite(c.velocity.as_slice())
                && finite(&[c.euler.theta, c.euler.phi, c.euler.psi])
                && finite(c.euler_rates.as_slice())
                && finite(c.rotation.as_slice())
                && finite(c.omega.as_slice()),
            "sample at t = {t}: {c:?}"
        ),
        Ok(Sample::Joint(j)) => assert!(
            finite(j.q.as_slice()) && finite(j.qdot.as_slice()),
            "sample at t = {t}: {j:?}"
        ),
        // A refusal is typed: a non-finite t, or a pose the motion cannot give.
        Err(_) => {}
    }
}

fn run(u: &mut Unstructured) -> Result<()> {
    let robot = Robot::<f32>::lynx();
    let d = robot.description;
    let mut start = Joints::<f32>::zeros();
    for (j, q) in start.iter_mut().enumerate() {
        *q = num(u, d.lower[j], d.upper[j])?.clamp(d.lower[j], d.upper[j]);
        if !q.is_finite() {
            *q = 0.0;
        }
    }
    let spec = spec(u)?;
    let Ok(motion) = Motion::<f32>::new(&spec, &robot, &start) else {
        return Ok(());
    };
    let duration = motion.duration();
    assert!(
        duration.is_finite() && duration >= 0.0,
        "{duration} for {spec:?}"
    );
    for _ in 0..u.int_in_range(0..=16)? {
        check(&motion, u.arbitrary()?);
    }
    let period = 0.02f32;
    let n = (duration / period) as usize + 1;
    for k in (0..=n).take(MAX_PERIOD_SAMPLES) {
        check(&motion, k as f32 * period);
    }
    // The end, where the last periods land.
    for k in n.saturating_sub(3)..=n + 1 {
        check(&motion, k as f32 * period);
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    let _ = run(&mut Unstructured::new(data));
});
