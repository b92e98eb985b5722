//! The harness pieces: host framing against the firmware, scenario errors, timing.

use lynx_firmware::link::{PROTOCOL_VERSION, Reply, Request};
use lynx_hil::bench::host::Host;
use lynx_hil::bench::in_process::in_process;
use lynx_hil::scenario::{ScalarChoice, Scenario};

#[test]
fn host_frames_reach_the_in_process_firmware_and_replies_come_back() {
    let mut host = Host::default();
    let mut port = in_process(ScalarChoice::F32).unwrap();
    let id = host
        .request(Request::Hello {
            protocol: PROTOCOL_VERSION,
        })
        .unwrap();
    host.tick(None).unwrap();
    let out = port.period(&host.take()).unwrap();
    let replies = host.replies(&out.host);
    assert_eq!(replies[0], Reply::Ack { id });
    assert!(matches!(replies[1], Reply::Hello { .. }));
    assert!(matches!(replies[2], Reply::Status(s) if s.seq == 1));
    assert_eq!((host.ticks_sent, host.statuses), (1, 1));
    // Nothing was commanded: the servo port stays silent (outputs off at power-up).
    assert!(out.servo.is_empty());
}

#[test]
fn a_scenario_with_a_bad_value_names_it() {
    let text = r#"
title = "x"
expected = "pass"
[firmware]
control_period = 0.5
[[motions]]
kind = "joint_velocity"
qdot = [0.1, 0, 0, 0, 0]
max_duration = 1.0
"#;
    let e = Scenario::parse("x", text).unwrap_err();
    assert_eq!(
        format!("{e:#}"),
        "`firmware.control_period` = 0.5 is out of range: allowed 0.005 ..= 0.1"
    );
}

#[test]
fn a_motion_whose_one_executed_reply_is_lost_ends_on_the_status_that_says_done() {
    // Under this noise seed the firmware's single Executed reply of the circle is damaged on
    // the host link; every Status after it says Done. The run must end there, not wait out
    // the motion's time budget (18 s) and fail.
    let files = lynx_hil::suite::resolve(&["fault_host_link_noise".into()]).unwrap();
    let mut s = Scenario::load(&files[0]).unwrap();
    s.faults.seed = 13;
    let record = lynx_hil::suite::run_scenario(&s).unwrap();
    let summary = &record.summary;
    assert!(summary.passed, "{:?}", summary.notes);
    assert!(summary.sim_time < 6.0, "ran {} s", summary.sim_time);
}
