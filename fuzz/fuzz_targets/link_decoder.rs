//! Arbitrary bytes, in arbitrary chunks, into the host link's frame decoder, for both
//! directions' messages: it never panics, and it accounts for every frame it reports.
#![no_main]

use libfuzzer_sys::arbitrary::Unstructured;
use libfuzzer_sys::fuzz_target;
use lynx_firmware::link::{Decoder, Envelope, MAX_FRAME_LEN, Reply};

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let mut requests = Decoder::<MAX_FRAME_LEN>::new();
    let mut replies = Decoder::<MAX_FRAME_LEN>::new();
    let (mut seen_requests, mut seen_replies) = (0u32, 0u32);
    while !u.is_empty() {
        let n = u.int_in_range(0..=512usize).unwrap_or(0);
        let chunk = u.bytes(n.min(u.len())).unwrap_or(&[]);
        requests.push::<Envelope>(chunk, |_| seen_requests += 1);
        replies.push::<Reply>(chunk, |_| seen_replies += 1);
    }
    // Every call of the callback is one frame counted, as a message or as an error.
    for (d, seen) in [
        (requests.counters(), seen_requests),
        (replies.counters(), seen_replies),
    ] {
        assert_eq!(d.frames_ok + d.errors(), seen, "{d:?}");
    }
});
