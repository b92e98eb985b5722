//! Arbitrary text into the scenario parser, and what a valid scenario hands the firmware
//! (motion specs, load options, keep-out zones): never panics; errors are fine.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lynx_firmware::robot::RobotDescription;
use lynx_hil::scenario::Scenario;

fuzz_target!(|text: &str| {
    let Ok(s) = Scenario::parse("fuzz", text) else {
        return;
    };
    for (i, m) in s.motions.iter().enumerate() {
        let _ = m.spec(&RobotDescription::LYNX);
        let _ = s.load_options(i);
    }
    let _ = s.keep_out();
});
