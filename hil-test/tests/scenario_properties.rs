//! The scenario loader on text from anywhere: random edits of a real scenario and random
//! text are either refused with an error or loaded, never a panic.

use lynx_hil::scenario::{Scenario, shipped_dir};
use proptest::prelude::*;

fn shipped(name: &str) -> String {
    std::fs::read_to_string(shipped_dir().join(name)).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn edited_scenarios_load_or_fail_with_an_error(
        at in any::<prop::sample::Index>(),
        cut in 0usize..8,
        insert in "[ -~\n]{0,6}",
    ) {
        let text = shipped("beyond_pick_and_place.toml");
        let mut chars: Vec<char> = text.chars().collect();
        let i = at.index(chars.len());
        let end = (i + cut).min(chars.len());
        chars.splice(i..end, insert.chars());
        let edited: String = chars.into_iter().collect();
        let _ = Scenario::parse("edited", &edited);
    }

    #[test]
    fn random_text_is_refused_without_a_panic(text in "\\PC{0,200}") {
        let _ = Scenario::parse("random", &text);
    }
}
