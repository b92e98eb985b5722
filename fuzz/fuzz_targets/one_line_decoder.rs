//! Noise and intact frames, interleaved, into the one-line lockstep's frame decoder: it
//! never panics, the bodies it reports parse (or fail) without panicking, and every intact
//! frame that fits its buffer comes out whole, whatever noise came before it.
#![no_main]

use libfuzzer_sys::arbitrary::Unstructured;
use libfuzzer_sys::fuzz_target;
use lynx_firmware::link::frame::CRC_LEN;
use lynx_firmware::lockstep::one_line::{
    Answer, LineDecoder, Request, SEQ_LEN, encode_frame, frame_len,
};

/// Decoded bytes the decoder holds: small, so that oversize frames are common.
const CAPACITY: usize = 64;
/// Longest body of an injected frame: longer than fits, for the oversize path.
const MAX_BODY: usize = 80;

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let mut decoder = LineDecoder::<CAPACITY>::new();
    let mut expected: Vec<(u16, Vec<u8>)> = Vec::new();
    let mut found = 0usize;
    let mut frame = [0u8; frame_len(SEQ_LEN + MAX_BODY)];
    while !u.is_empty() {
        let bytes: Vec<u8> = if u.arbitrary::<bool>().unwrap_or(false) {
            let seq = u.arbitrary::<u16>().unwrap_or(0);
            let n = u.int_in_range(0..=MAX_BODY).unwrap_or(0);
            let body = u.bytes(n.min(u.len())).unwrap_or(&[]).to_vec();
            let len = encode_frame(seq, &[&body], &mut frame).expect("room for the longest body");
            if SEQ_LEN + body.len() + CRC_LEN <= CAPACITY {
                expected.push((seq, body));
            }
            frame[..len].to_vec()
        } else {
            let n = u.int_in_range(0..=200usize).unwrap_or(0);
            u.bytes(n.min(u.len())).unwrap_or(&[]).to_vec()
        };
        for b in bytes {
            if let Some(Ok(f)) = decoder.push(b) {
                let _ = Request::parse(f.body);
                let _ = Answer::parse(f.body);
                // Noise may form an intact frame too (a CRC match); only the injected
                // frames must all appear, in order.
                if expected
                    .get(found)
                    .is_some_and(|(seq, body)| *seq == f.seq && body[..] == *f.body)
                {
                    found += 1;
                }
            }
        }
    }
    assert_eq!(found, expected.len(), "intact frames lost: {expected:?}");
});
