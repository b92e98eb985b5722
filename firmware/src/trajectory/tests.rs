//! Tests of the trajectories: derivatives, endpoints, limits and refused parameters.

use super::scaling::scaling;
use super::*;
use crate::motion::CartesianWaypoint;

/// The seed's line (section 4.5.1, z from the shoulder), in frame 0.
pub(crate) fn seed_line() -> MotionSpec {
    let d1 = 0.0762;
    MotionSpec::Line {
        start: [0.3, -0.15, -0.1 + d1],
        end: [0.3, 0.0, 0.1 + d1],
        duration: 1.0,
        orientation: Orientation::LEVEL,
    }
}

/// The seed's orientation circle (section 4.5.3), z from the shoulder.
pub(crate) fn seed_orientation_circle() -> MotionSpec {
    MotionSpec::Circle {
        center: [0.3, 0.0, 0.0762],
        radius: 0.1,
        u: [0.0, 0.0, 1.0],
        v: [0.0, 1.0, 0.0],
        omega: 2.0,
        phase: 0.0,
        duration: core::f32::consts::PI,
        orientation: Orientation {
            pitch: Pitch::Sine {
                offset: 0.0,
                amplitude: core::f32::consts::PI / 8.0,
                omega: 2.0,
            },
            roll: Roll::Linear {
                start: 0.0,
                rate: 5.0,
            },
        },
    }
}

fn build(spec: &MotionSpec) -> Motion<f64> {
    Motion::new(spec, &Robot::lynx(), &Joints::zeros()).unwrap()
}

fn cart(m: &Motion<f64>, t: f64) -> CartesianSample<f64> {
    match m.sample(t).unwrap() {
        Sample::Cartesian(c) => c,
        Sample::Joint(_) => panic!("joint sample"),
    }
}

/// Checks velocity and omega against central differences of position and R(t).
fn check_derivatives(m: &Motion<f64>) {
    let h = 1e-6;
    let n = 50;
    for k in 1..n {
        let t = m.duration() * k as f64 / n as f64;
        let (a, b, c) = (cart(m, t - h), cart(m, t), cart(m, t + h));
        let v = (c.position - a.position) / (2.0 * h);
        assert!(
            (v - b.velocity).amax() < 1e-6,
            "t = {t}: v {v:?} vs {:?}",
            b.velocity
        );
        let mm = c.rotation * a.rotation.transpose();
        let sk = (mm - mm.transpose()) * 0.5;
        let w = Vector3::new(sk[(2, 1)], sk[(0, 2)], sk[(1, 0)]) / (2.0 * h);
        assert!(
            (w - b.omega).amax() < 1e-6,
            "t = {t}: omega {w:?} vs {:?}",
            b.omega
        );
        // theta follows atan2(y, x).
        assert!((b.euler.theta - b.position[1].atan2(b.position[0])).abs() < 1e-12);
    }
}

#[test]
fn seed_line_and_circles_match_their_analytic_derivatives() {
    check_derivatives(&build(&seed_line()));
    check_derivatives(&build(&seed_orientation_circle()));
    let mut level = seed_orientation_circle();
    if let MotionSpec::Circle { orientation, .. } = &mut level {
        *orientation = Orientation {
            pitch: Pitch::MaxWorkspace,
            roll: Roll::Linear {
                start: 0.0,
                rate: 0.0,
            },
        };
    }
    check_derivatives(&build(&level));
}

#[test]
fn seed_line_endpoints_are_the_seeds_in_frame_0() {
    let m = build(&seed_line());
    let end = cart(&m, 1.0);
    assert!((end.position - Vector3::new(0.3, 0.0, 0.1 + 0.0762)).norm() < 1e-7);
    // Held after the end, at rest.
    let after = cart(&m, 2.0);
    assert_eq!(after.velocity, Vector3::zeros());
    assert!((after.position - end.position).norm() < 1e-12);
}

#[test]
fn max_workspace_pitch_points_the_approach_axis_through_the_shoulder() {
    let mut spec = seed_line();
    if let MotionSpec::Line { orientation, .. } = &mut spec {
        orientation.pitch = Pitch::MaxWorkspace;
    }
    let m = build(&spec);
    for k in 0..=10 {
        let s = cart(&m, k as f64 / 10.0);
        let a = s.rotation.column(2).into_owned();
        let from_shoulder = (s.position - Vector3::new(0.0, 0.0, 0.0762)).normalize();
        assert!(
            (a - from_shoulder).norm() < 1e-6,
            "{a:?} vs {from_shoulder:?}"
        );
    }
    check_derivatives(&m);
}

#[test]
fn joint_velocity_stops_at_the_first_joint_limit() {
    let r = Robot::<f64>::lynx();
    let spec = MotionSpec::JointVelocity {
        qdot: [0.5; 5],
        max_duration: 60.0,
    };
    let m = Motion::new(&spec, &r, &Joints::zeros()).unwrap();
    // Upper limits 1.4, 1.4, 1.7, 1.7, 1.5 at 0.5 rad/s: joints 1 and 2 at 2.8 s.
    assert_eq!(m.stopping_joint(), Some(0));
    assert!((m.duration() - 2.8).abs() < 1e-6);
    let spec = MotionSpec::JointVelocity {
        qdot: [-0.5; 5],
        max_duration: 60.0,
    };
    let m = Motion::new(&spec, &r, &Joints::zeros()).unwrap();
    // Lower limits -1.4, -1.2, ...: joint 2 at 2.4 s.
    assert_eq!(m.stopping_joint(), Some(1));
    assert!((m.duration() - 2.4).abs() < 1e-6);
}

#[test]
fn point_to_point_scalings_start_and_end_at_rest_and_integrate_to_one() {
    for sc in [TimeScaling::Quintic, TimeScaling::Trapezoidal] {
        let d = 2.0;
        let (s0, v0) = scaling(sc, 0.0f64, d);
        let (s1, v1) = scaling(sc, d, d);
        assert!(
            s0.abs() < 1e-12 && (s1 - 1.0).abs() < 1e-12 && v0.abs() < 1e-12 && v1.abs() < 1e-12
        );
        // ds/dt is the derivative of s.
        for k in 1..100 {
            let t = d * k as f64 / 100.0;
            let h = 1e-6;
            let fd = (scaling(sc, t + h, d).0 - scaling(sc, t - h, d).0) / (2.0 * h);
            assert!((fd - scaling(sc, t, d).1).abs() < 1e-6, "{sc:?} t = {t}");
        }
    }
}

#[test]
fn cartesian_waypoints_pass_through_every_point_at_its_time() {
    let mut points = Vec::new();
    for (k, (x, y, z)) in [(0.25, -0.05, 0.15), (0.25, 0.05, 0.2), (0.2, 0.1, 0.1)]
        .iter()
        .enumerate()
    {
        points
            .push(CartesianWaypoint {
                position: [*x, *y, *z],
                pitch: 0.1 * k as f32,
                roll: 0.0,
                duration: 1.0,
            })
            .unwrap();
    }
    let m = build(&MotionSpec::CartesianWaypoints {
        points,
        scaling: TimeScaling::Quintic,
    });
    assert!((m.duration() - 2.0).abs() < 1e-12);
    let p1 = cart(&m, 1.0);
    assert!((p1.position - Vector3::new(0.25, 0.05, 0.2)).norm() < 1e-6);
    assert!(p1.velocity.norm() < 1e-9);
    assert!((p1.euler.phi - 0.1).abs() < 1e-6);
    check_derivatives(&m);
}

#[test]
fn bad_parameters_are_refused_with_the_field() {
    let r = Robot::<f64>::lynx();
    let z = Joints::zeros();
    let line = |d: f32, x: f32| MotionSpec::Line {
        start: [x, 0.0, 0.1],
        end: [0.2, 0.0, 0.1],
        duration: d,
        orientation: Orientation::LEVEL,
    };
    assert_eq!(
        Motion::new(&line(f32::NAN, 0.2), &r, &z),
        Err(TrajectoryError::NotFinite {
            field: Parameter::Duration
        })
    );
    assert!(matches!(
        Motion::new(&line(0.0, 0.2), &r, &z),
        Err(TrajectoryError::OutOfRange {
            field: Parameter::Duration,
            ..
        })
    ));
    assert!(matches!(
        Motion::new(&line(1.0, 1e30), &r, &z),
        Err(TrajectoryError::OutOfRange {
            field: Parameter::Start,
            ..
        })
    ));
    assert!(matches!(
        Motion::new(&line(1.0, f32::INFINITY), &r, &z),
        Err(TrajectoryError::NotFinite {
            field: Parameter::Start
        })
    ));
    let mut c = seed_orientation_circle();
    if let MotionSpec::Circle { u, .. } = &mut c {
        *u = [0.0, 0.5, 0.5];
    }
    assert!(matches!(
        Motion::new(&c, &r, &z),
        Err(TrajectoryError::NotOrthonormal { .. })
    ));
    // Through the base axis: refused at sampling.
    let m = Motion::new(
        &MotionSpec::Line {
            start: [-0.1, 0.0, 0.3],
            end: [0.1, 0.0, 0.3],
            duration: 1.0,
            orientation: Orientation::LEVEL,
        },
        &r,
        &z,
    )
    .unwrap();
    assert!(matches!(
        m.sample(0.5),
        Err(TrajectoryError::OnBaseAxis { .. })
    ));
    assert!(matches!(
        m.sample(f64::NAN),
        Err(TrajectoryError::NotFinite {
            field: Parameter::Time
        })
    ));
}

#[test]
fn circle_axes_are_held_to_a_thousandth_of_orthonormal() {
    let (r, z) = (Robot::<f64>::lynx(), Joints::<f64>::zeros());
    let tilted = |by: f32| {
        let mut c = seed_orientation_circle();
        if let MotionSpec::Circle { u, .. } = &mut c {
            // Leaning `u` towards `v` by `by`: their dot product is about `by`.
            *u = [0.0, by, libm::sqrtf(1.0 - by * by)];
        }
        c
    };
    assert!(Motion::new(&tilted(5e-4), &r, &z).is_ok());
    assert!(matches!(
        Motion::new(&tilted(2e-3), &r, &z),
        Err(TrajectoryError::NotOrthonormal { deviation }) if (deviation - 2e-3).abs() < 1e-5
    ));
}

#[test]
fn waypoint_motions_need_two_points_and_at_most_the_longest_duration_in_all() {
    let (r, z) = (Robot::<f64>::lynx(), Joints::<f64>::zeros());
    let joint = |durations: &[f32]| {
        let points = durations
            .iter()
            .map(|&duration| JointWaypoint {
                q: [0.0; 5],
                duration,
            })
            .collect();
        MotionSpec::JointWaypoints {
            points,
            scaling: TimeScaling::Quintic,
        }
    };
    assert_eq!(
        Motion::new(&joint(&[0.0]), &r, &z).err(),
        Some(TrajectoryError::TooFewWaypoints { count: 1 })
    );
    // Each segment within MAX_DURATION, their sum not.
    assert!(Motion::new(&joint(&[0.0, 300.0, 300.0]), &r, &z).is_ok());
    assert_eq!(
        Motion::new(&joint(&[0.0, 400.0, 400.0]), &r, &z).err(),
        Some(TrajectoryError::OutOfRange {
            field: Parameter::TotalDuration,
            value: 800.0,
            limit: MAX_DURATION,
        })
    );
    let cartesian = |x: f32, duration: f32| {
        let points = [0.0, x]
            .iter()
            .map(|&x| CartesianWaypoint {
                position: [0.2 + x, 0.0, 0.2],
                pitch: 0.0,
                roll: 0.0,
                duration,
            })
            .collect();
        MotionSpec::CartesianWaypoints {
            points,
            scaling: TimeScaling::Quintic,
        }
    };
    // 1 m in 0.2 s is 5 m/s, within MAX_SPEED; in 0.05 s it is 20 m/s.
    assert!(Motion::new(&cartesian(1.0, 0.2), &r, &z).is_ok());
    assert!(matches!(
        Motion::new(&cartesian(1.0, 0.05), &r, &z),
        Err(TrajectoryError::OutOfRange {
            field: Parameter::SegmentSpeed,
            ..
        })
    ));
}
