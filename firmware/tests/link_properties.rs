//! Property tests of the host-link framing: whatever bytes arrive, the decoder never
//! panics, accounts for every frame it drops, and finds the valid frames among garbage.

use lynx_firmware::link::{
    Counters, Decoder, Envelope, Fault, FrameError, KeepOut, MAX_FRAME_LEN, MAX_REPLY_FRAME_LEN,
    MAX_REQUEST_FRAME_LEN, QueryKind, Reply, Request, State, Status, encode,
};
use proptest::prelude::*;

fn sample(i: usize, id: u16) -> Envelope {
    let request = match i % 5 {
        0 => Request::Start,
        1 => Request::Tick {
            seq: u32::from(id) * 3,
            feedback: Some([0.1, -0.2, 0.3, 0.0, 1.5]),
        },
        2 => Request::Configure(lynx_firmware::link::Configuration {
            control_period_us: 20_000,
            watchdog_ticks: 5,
            keep_out: KeepOut {
                floor_z: Some(0.0),
                boxes: heapless::Vec::new(),
            },
            gravity: Some(lynx_firmware::gravity::GravityModel::LYNX),
        }),
        3 => Request::Query(QueryKind::Counters),
        _ => Request::Hello { protocol: id },
    };
    Envelope { id, request }
}

fn frame(e: &Envelope) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(e, &mut buf).unwrap_or(0);
    buf[..n].to_vec()
}

/// Pushes `bytes` in the given chunk sizes; returns every result.
fn push_chunked<const N: usize>(
    decoder: &mut Decoder<N>,
    bytes: &[u8],
    chunks: &[usize],
) -> Vec<Result<Envelope, FrameError>> {
    let mut out = Vec::new();
    let mut rest = bytes;
    let mut sizes = chunks.iter().cycle();
    while !rest.is_empty() {
        let n = (*sizes.next().unwrap_or(&1)).clamp(1, rest.len());
        let (head, tail) = rest.split_at(n);
        decoder.push(head, |r| out.push(r));
        rest = tail;
    }
    out
}

fn total(c: &Counters) -> u32 {
    c.frames_ok + c.errors()
}

fn errors_counted(results: &[Result<Envelope, FrameError>], c: &Counters) -> bool {
    let errors = results.iter().filter(|r| r.is_err()).count() as u32;
    let oks = results.iter().filter(|r| r.is_ok()).count() as u32;
    errors == c.errors() && oks == c.frames_ok && total(c) as usize == results.len()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_and_every_frame_is_counted(
        garbage in proptest::collection::vec(any::<u8>(), 0..2000),
        chunks in proptest::collection::vec(1usize..64, 1..8),
    ) {
        let delimiters = garbage.iter().filter(|b| **b == 0).count() + 1;
        let mut large = Decoder::<MAX_FRAME_LEN>::new();
        let mut results = push_chunked(&mut large, &garbage, &chunks);
        large.push(&[0], |r| results.push(r));
        prop_assert!(errors_counted(&results, &large.counters()));
        // The random bytes (with one delimiter more) give at most one frame per delimiter
        // plus one oversize report per capacity's worth of bytes.
        prop_assert!(results.len() <= delimiters + garbage.len() / MAX_FRAME_LEN);
        // A small decoder sees mostly oversize frames.
        let mut small = Decoder::<8>::new();
        let mut results = push_chunked(&mut small, &garbage, &chunks);
        small.push(&[0], |r| results.push(r));
        prop_assert!(errors_counted(&results, &small.counters()));
        prop_assert!(results.len() <= delimiters + garbage.len() / 8);
    }

    #[test]
    fn valid_frames_between_garbage_still_decode(
        pieces in proptest::collection::vec(
            (proptest::collection::vec(any::<u8>(), 0..300), 0usize..5), 1..6),
        chunks in proptest::collection::vec(1usize..40, 1..6),
    ) {
        let mut stream = Vec::new();
        let mut sent = Vec::new();
        for (id, (garbage, kind)) in (0u16..).zip(&pieces) {
            let e = sample(*kind, id);
            stream.extend(garbage);
            // The delimiter a sender puts before a frame ends whatever came before it.
            stream.push(0);
            stream.extend(frame(&e));
            sent.push(e);
        }
        let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
        let results = push_chunked(&mut decoder, &stream, &chunks);
        let got: Vec<Envelope> = results.iter().filter_map(|r| r.clone().ok()).collect();
        // Garbage may by chance hold a valid frame only with a matching CRC-32C: every
        // message received is one that was sent, in order.
        prop_assert_eq!(&got, &sent);
        prop_assert!(errors_counted(&results, &decoder.counters()));
    }

    #[test]
    fn a_flipped_bit_is_rejected_and_the_next_frame_decodes(
        kind in 0usize..5,
        bit in any::<proptest::sample::Index>(),
    ) {
        let original = sample(kind, 77);
        let mut corrupted = frame(&original);
        let i = bit.index(corrupted.len() * 8);
        corrupted[i / 8] ^= 1 << (i % 8);
        let next = sample(kind + 1, 78);
        let mut stream = corrupted;
        stream.push(0);
        stream.extend(frame(&next));
        let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
        let results = push_chunked(&mut decoder, &stream, &[usize::MAX]);
        prop_assert!(errors_counted(&results, &decoder.counters()));
        prop_assert!(decoder.counters().errors() >= 1);
        let last = results.last().cloned();
        prop_assert_eq!(last, Some(Ok(next)));
        prop_assert_eq!(decoder.counters().frames_ok, 1);
    }

    #[test]
    fn a_truncated_frame_is_rejected_and_the_next_frame_decodes(
        kind in 0usize..5,
        cut in any::<proptest::sample::Index>(),
    ) {
        let whole = frame(&sample(kind, 5));
        // Keep at least one byte and drop at least one before the delimiter.
        let keep = 1 + cut.index(whole.len() - 2);
        let next = sample(kind + 2, 6);
        let mut stream = whole[..keep].to_vec();
        stream.push(0);
        stream.extend(frame(&next));
        let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
        let results = push_chunked(&mut decoder, &stream, &[3]);
        prop_assert_eq!(results.len(), 2);
        prop_assert!(results[0].is_err());
        prop_assert_eq!(results[1].clone(), Ok(next));
        prop_assert!(errors_counted(&results, &decoder.counters()));
    }

    #[test]
    fn an_oversize_frame_is_reported_once_and_skipped(
        extra in 1usize..600,
        filler in 1u8..=255,
        chunks in proptest::collection::vec(1usize..100, 1..4),
    ) {
        const N: usize = 64;
        let mut stream = vec![filler; N + extra];
        stream.push(0);
        let next = sample(0, 9);
        stream.extend(frame(&next));
        let mut decoder = Decoder::<N>::new();
        let results = push_chunked(&mut decoder, &stream, &chunks);
        prop_assert_eq!(
            results,
            vec![Err(FrameError::Oversize { limit: N }), Ok(next)]
        );
        prop_assert_eq!(decoder.counters().oversize, 1);
    }

    #[test]
    fn encode_is_all_or_nothing(kind in 0usize..5, id in any::<u16>(), spare in 0usize..8) {
        let e = sample(kind, id);
        let whole = frame(&e);
        for capacity in 0..whole.len() {
            let mut buf = vec![0u8; capacity];
            prop_assert!(encode(&e, &mut buf).is_err());
        }
        let mut buf = vec![0xAA; whole.len() + spare];
        prop_assert_eq!(encode(&e, &mut buf), Ok(whole.len()));
        prop_assert_eq!(&buf[..whole.len()], &whole[..]);
    }

    #[test]
    fn arbitrary_ticks_round_trip_bit_for_bit(
        id in any::<u16>(),
        seq in any::<u32>(),
        feedback in proptest::option::of(proptest::array::uniform5(any::<f32>())),
    ) {
        let e = Envelope { id, request: Request::Tick { seq, feedback } };
        let sent = frame(&e);
        prop_assert!(!sent.is_empty() && sent.len() <= MAX_REQUEST_FRAME_LEN);
        let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
        let results = push_chunked(&mut decoder, &sent, &[usize::MAX]);
        prop_assert_eq!(results.len(), 1);
        // Re-encoding compares NaN payloads bit for bit, where == would not.
        let back = results[0].clone().map(|m| frame(&m));
        prop_assert_eq!(back, Ok(sent));
    }

    #[test]
    fn arbitrary_status_round_trips_within_the_reply_bound(
        seq in any::<u32>(),
        floats in proptest::array::uniform16(any::<f32>()),
        counts in proptest::array::uniform7(any::<u32>()),
        fault in proptest::option::of((any::<u8>(), any::<f32>(), any::<f32>())),
    ) {
        let [t, gripper, slowdown, conditioning, q @ ..] = floats;
        let q_cmd = [q[0], q[1], q[2], q[3], q[4]];
        let qdot_cmd = [q[5], q[6], q[7], q[8], q[9]];
        let reply = Reply::Status(Status {
            seq,
            state: State::Running,
            t,
            approach: seq % 2 == 0,
            q_cmd,
            qdot_cmd,
            gripper,
            slowdown,
            conditioning,
            last_fault: fault.map(|(joint, error, limit)| Fault::Tracking { joint, error, limit }),
            preflight: None,
            counters: Counters {
                frames_ok: counts[0],
                oversize: counts[1],
                cobs: counts[2],
                too_short: counts[3],
                crc: counts[4],
                decode: counts[5],
            },
            tick_cost: counts[6],
        });
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(&reply, &mut buf).unwrap_or(0);
        prop_assert!(n > 0 && n <= MAX_REPLY_FRAME_LEN);
        let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
        let mut back = Vec::new();
        decoder.push(&buf[..n], |r: Result<Reply, FrameError>| back.push(r));
        prop_assert_eq!(back.len(), 1);
        let mut again = [0u8; MAX_FRAME_LEN];
        let m = back[0].clone().map(|r| encode(&r, &mut again).unwrap_or(0));
        prop_assert_eq!(m, Ok(n));
        prop_assert_eq!(&again[..n], &buf[..n]);
    }

    #[test]
    fn replies_decode_with_the_same_decoder_code(id in any::<u16>()) {
        let replies = [Reply::Ack { id }, Reply::Executed { id: id.wrapping_add(1) }];
        let mut stream = Vec::new();
        for r in &replies {
            let mut buf = [0u8; MAX_FRAME_LEN];
            let n = encode(r, &mut buf).unwrap_or(0);
            stream.extend_from_slice(&buf[..n]);
        }
        let mut decoder = Decoder::<MAX_FRAME_LEN>::new();
        let mut got = Vec::new();
        decoder.push(&stream, |r: Result<Reply, FrameError>| got.push(r));
        prop_assert_eq!(got, replies.iter().copied().map(Ok).collect::<Vec<_>>());
    }
}
