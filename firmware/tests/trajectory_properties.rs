//! Trajectory parameters from outside (NaN, infinities, huge and tiny values, zero
//! durations) never panic: a motion is either refused with a typed error or samples finite.

use lynx_firmware::motion::{MotionSpec, Orientation, Pitch, Roll};
use lynx_firmware::robot::{Joints, Robot};
use lynx_firmware::scalar::{Fixed, Real, from_f64, is_finite};
use lynx_firmware::trajectory::{Motion, Sample, Trajectory};
use proptest::prelude::*;

fn wild() -> BoxedStrategy<f32> {
    prop_oneof![
        -2.0f32..2.0,
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(0.0),
        Just(1e-30),
        Just(1e30),
        any::<f32>(),
    ]
    .boxed()
}

fn orientation() -> BoxedStrategy<Orientation> {
    (wild(), wild(), wild(), wild(), wild(), 0..3u8)
        .prop_map(|(a, b, c, d, e, k)| Orientation {
            pitch: match k {
                0 => Pitch::Constant(a),
                1 => Pitch::Sine {
                    offset: a,
                    amplitude: b,
                    omega: c,
                },
                _ => Pitch::MaxWorkspace,
            },
            roll: if k == 1 {
                Roll::Sine {
                    offset: d,
                    amplitude: e,
                    omega: c,
                }
            } else {
                Roll::Linear { start: d, rate: e }
            },
        })
        .boxed()
}

fn point() -> BoxedStrategy<[f32; 3]> {
    [wild(), wild(), wild()].boxed()
}

fn spec() -> BoxedStrategy<MotionSpec> {
    prop_oneof![
        (point(), point(), wild(), orientation()).prop_map(
            |(start, end, duration, orientation)| MotionSpec::Line {
                start,
                end,
                duration,
                orientation
            }
        ),
        (
            point(),
            wild(),
            point(),
            point(),
            (wild(), wild(), wild()),
            orientation()
        )
            .prop_map(
                |(center, radius, u, v, (omega, phase, duration), orientation)| {
                    MotionSpec::Circle {
                        center,
                        radius,
                        u,
                        v,
                        omega,
                        phase,
                        duration,
                        orientation,
                    }
                }
            ),
        ([wild(), wild(), wild(), wild(), wild()], wild())
            .prop_map(|(qdot, max_duration)| MotionSpec::JointVelocity { qdot, max_duration }),
    ]
    .boxed()
}

fn check<T: Real>(spec: &MotionSpec, times: &[f32]) -> Result<(), TestCaseError> {
    let robot = Robot::<T>::lynx();
    let Ok(m) = Motion::<T>::new(spec, &robot, &Joints::zeros()) else {
        return Ok(());
    };
    prop_assert!(is_finite(m.duration()));
    for &t in times {
        let t: T = from_f64(f64::from(t).clamp(-1e3, 1e3));
        match m.sample(t) {
            Ok(Sample::Cartesian(c)) => {
                prop_assert!(
                    c.position
                        .iter()
                        .chain(c.velocity.iter())
                        .chain(c.omega.iter())
                        .all(|&x| is_finite(x))
                );
            }
            Ok(Sample::Joint(j)) => {
                prop_assert!(j.q.iter().chain(j.qdot.iter()).all(|&x| is_finite(x)))
            }
            Err(_) => {}
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn any_parameters_are_refused_or_sample_finite(spec in spec(), times in proptest::collection::vec(-10.0f32..700.0, 8)) {
        check::<f64>(&spec, &times)?;
        check::<f32>(&spec, &times)?;
    }

    #[test]
    fn any_parameters_are_refused_or_sample_in_range_in_fixed_point(spec in spec(), times in proptest::collection::vec(-10.0f32..700.0, 4)) {
        check::<Fixed>(&spec, &times)?;
    }
}
