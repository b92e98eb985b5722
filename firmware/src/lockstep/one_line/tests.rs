use std::format;
use std::vec;
use std::vec::Vec;

use proptest::prelude::*;

use super::*;
use crate::link::ScalarKind;
use crate::stopwatch::PhaseCosts;

const N: usize = answer_frame_len(512, 256);

fn period_end(host: usize, servo: usize) -> ToBench {
    ToBench::PeriodEnd {
        host_len: host as u16,
        servo_len: servo as u16,
        cost: 123_456,
        phases: PhaseCosts {
            wire_in: 1,
            control: 2,
            wire_out: 3,
            other: 4,
        },
    }
}

/// A frame as decoded, owned: sequence number, CRC, body.
type Owned = (u16, u32, Vec<u8>);

/// Feeds `bytes` to `decoder` and returns what each frame decoded to, owned.
fn feed(decoder: &mut LineDecoder<N>, bytes: &[u8]) -> Vec<Result<Owned, LineError>> {
    let mut got = Vec::new();
    for &b in bytes {
        if let Some(r) = decoder.push(b) {
            got.push(r.map(|f| (f.seq, f.check, f.body.to_vec())));
        }
    }
    got
}

fn request_frame(seq: u16, message: ToBoard, host: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; request_frame_len(host.len())];
    let n = encode_request(seq, message, host, &mut out).unwrap();
    out.truncate(n);
    out
}

#[test]
fn requests_and_answers_round_trip_with_their_bytes() {
    let mut decoder = LineDecoder::<N>::new();
    let host = b"\x05host bytes\x00with a zero";
    let host_len = host.len() as u16;
    let frame = request_frame(7, ToBoard::Period { host_len }, host);
    let got = feed(&mut decoder, &frame);
    let [Ok((7, _, body))] = got.as_slice() else {
        panic!("{got:?}")
    };
    assert_eq!(
        Request::parse(body),
        Ok(Request {
            message: ToBoard::Period { host_len },
            host
        })
    );

    let mut out = [0u8; N];
    let n = encode_answer(9, period_end(3, 2), b"abc", b"#0", &mut out).unwrap();
    let got = feed(&mut decoder, &out[..n]);
    let [Ok((9, _, body))] = got.as_slice() else {
        panic!("{got:?}")
    };
    assert_eq!(
        Answer::parse(body),
        Ok(Answer::Message {
            message: period_end(3, 2),
            host: b"abc",
            servo: b"#0"
        })
    );

    let n = encode_panic(1, b"panic: at line 3", &mut out).unwrap();
    let got = feed(&mut decoder, &out[..n]);
    let [Ok((1, _, body))] = got.as_slice() else {
        panic!("{got:?}")
    };
    assert_eq!(Answer::parse(body), Ok(Answer::Panic(b"panic: at line 3")));
}

#[test]
fn a_frame_has_the_documented_layout() {
    let frame = request_frame(0x0102, ToBoard::Hello, &[]);
    assert_eq!(frame.first(), Some(&0));
    assert_eq!(frame.last(), Some(&0));
    assert!(!frame[1..frame.len() - 1].contains(&0));
    let mut inner = frame[1..frame.len() - 1].to_vec();
    let n = cobs::decode_in_place(&mut inner).unwrap();
    let crc = CRC.checksum(b"\x02\x01B").to_le_bytes();
    assert_eq!(
        &inner[..n],
        &[0x02, 0x01, b'B', crc[0], crc[1], crc[2], crc[3]]
    );
}

#[test]
fn declared_lengths_must_match_the_bytes_carried() {
    let mut head = [0u8; MAX_MESSAGE_LEN];
    let n = ToBoard::Period { host_len: 4 }.encode(&mut head);
    let mut body = head[..n].to_vec();
    body.extend_from_slice(b"abc");
    assert_eq!(
        Request::parse(&body),
        Err(LineError::Length {
            declared: 4,
            got: 3
        })
    );
    let n = period_end(1, 1).encode(&mut head);
    assert_eq!(
        Answer::parse(&head[..n]),
        Err(LineError::Length {
            declared: 2,
            got: 0
        })
    );
    assert_eq!(
        Request::parse(b"Q"),
        Err(LineError::Message(ClockError::UnknownTag(b'Q')))
    );
    assert_eq!(
        Request::parse(b"BX"),
        Err(LineError::Length {
            declared: 0,
            got: 1
        })
    );
}

#[test]
fn a_corrupted_frame_is_dropped_and_the_next_one_received() {
    let mut decoder = LineDecoder::<N>::new();
    let mut spoilt = request_frame(3, ToBoard::Resources, &[]);
    spoilt[2] ^= 0x10;
    let clean = request_frame(4, ToBoard::Resources, &[]);
    let got = feed(&mut decoder, &[spoilt, clean].concat());
    assert!(
        matches!(
            got.as_slice(),
            [
                Err(LineError::Crc { .. } | LineError::Cobs { .. }),
                Ok((4, _, _))
            ]
        ),
        "{got:?}"
    );
}

#[test]
fn an_overlong_frame_is_dropped_once_up_to_the_next_delimiter() {
    let mut decoder = LineDecoder::<16>::new();
    let long = [0x55u8; 40];
    let mut got = Vec::new();
    for &b in &long {
        if let Some(r) = decoder.push(b) {
            got.push(r.map(|_| ()));
        }
    }
    assert_eq!(got, [Err(LineError::Oversize { limit: 16 })]);
    assert!(decoder.push(0).is_none());
    let clean = request_frame(5, ToBoard::Hello, &[]);
    let mut got = Vec::new();
    for &b in &clean {
        if let Some(r) = decoder.push(b) {
            got.push(r.map(|f| f.seq));
        }
    }
    assert_eq!(got, [Ok(5)]);
}

#[test]
fn a_too_small_buffer_is_refused_with_the_size_needed() {
    let mut out = [0u8; 8];
    assert_eq!(
        encode_answer(1, period_end(3, 0), b"abc", b"", &mut out),
        Err(LineFull {
            capacity: 8,
            needed: frame_len(SEQ_LEN + 25 + 3)
        })
    );
    assert!(encode_frame(1, &[], &mut []).is_err());
}

#[test]
fn a_periods_host_bytes_come_out_of_the_decoder_word_aligned() {
    for len in [0usize, 1, 30, 231, 512] {
        let host: Vec<u8> = (0..len).map(|i| i as u8).collect();
        let bytes = request_frame(
            3,
            ToBoard::Period {
                host_len: len as u16,
            },
            &host,
        );
        let mut decoder = LineDecoder::<N>::new();
        let mut seen = false;
        for &b in &bytes {
            if let Some(Ok(frame)) = decoder.push(b) {
                let request = Request::parse(frame.body).unwrap();
                assert_eq!(request.host, &host[..]);
                assert_eq!(request.host.as_ptr() as usize % 4, 0, "{len} bytes");
                seen = true;
            }
        }
        assert!(seen, "{len} bytes");
    }
}

#[test]
fn only_the_same_request_again_gets_the_cached_answer() {
    let mut decoder = LineDecoder::<N>::new();
    let mut cache = AnswerCache::new();
    let first = request_frame(10, ToBoard::Period { host_len: 1 }, b"a");
    let other = request_frame(10, ToBoard::Period { host_len: 1 }, b"b");
    let next = request_frame(11, ToBoard::Period { host_len: 1 }, b"a");
    let ready = ToBench::Ready {
        scalar: ScalarKind::Fixed,
        rx_capacity: 512,
        stack_size: 4096,
    };
    let mut answered = Vec::new();
    for (bytes, expect_replay) in [
        (&first, false),
        (&first, true),
        (&other, false),
        (&next, false),
    ] {
        for &b in bytes.iter() {
            if let Some(Ok(frame)) = decoder.push(b) {
                assert_eq!(cache.replay(&frame).is_some(), expect_replay);
                let mut sent = Vec::new();
                if let Some(old) = cache.replay(&frame) {
                    write_answer(frame.seq, old, &[], &[], |b| sent.extend_from_slice(b));
                    assert_eq!(Some(&sent), answered.last());
                } else {
                    cache.remember(&frame, ready);
                    write_answer(frame.seq, ready, &[], &[], |b| sent.extend_from_slice(b));
                    answered.push(sent);
                }
            }
        }
    }
    assert_eq!(answered.len(), 3);
}

/// The frame of `seq` and `parts` built from the cobs crate's one-shot encoder and the
/// CRC of the whole payload: a reference apart from the streaming encoder.
fn reference_frame(seq: u16, parts: &[&[u8]]) -> Vec<u8> {
    let mut payload = seq.to_le_bytes().to_vec();
    for p in parts {
        payload.extend_from_slice(p);
    }
    payload.extend_from_slice(&CRC.checksum(&payload).to_le_bytes());
    let mut encoded = vec![0u8; cobs::max_encoding_length(payload.len())];
    let n = cobs::encode(&payload, &mut encoded);
    let mut out = vec![0u8];
    out.extend_from_slice(&encoded[..n]);
    out.push(0);
    out
}

#[test]
fn a_streamed_frame_is_the_one_shot_encoding_at_the_block_boundaries() {
    // Runs of non-zero bytes around COBS's 254-byte block, and zeros at its edges.
    for run in [0usize, 1, 253, 254, 255, 508, 509, 600] {
        for zero_at in [None, Some(0), Some(run / 2), Some(run)] {
            let mut data: Vec<u8> = (0..run).map(|i| (i % 255) as u8 + 1).collect();
            if let Some(z) = zero_at {
                data.insert(z.min(data.len()), 0);
            }
            let mut pieces = Vec::new();
            write_panic(7, &data, |b| pieces.push(b.to_vec()));
            assert!(pieces.iter().all(|p| p.len() <= 255), "run {run}");
            assert_eq!(
                pieces.concat(),
                reference_frame(7, &[&[PANIC_TAG], &data]),
                "run {run}, zero at {zero_at:?}"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn every_answer_streams_as_its_one_shot_encoding(
        seq in any::<u16>(),
        host in proptest::collection::vec(any::<u8>(), 0..600),
        servo in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        let message = period_end(host.len(), servo.len());
        let mut streamed = Vec::new();
        write_answer(seq, message, &host, &servo, |b| streamed.extend_from_slice(b));
        let mut head = [0u8; MAX_MESSAGE_LEN];
        let n = message.encode(&mut head);
        prop_assert_eq!(&streamed, &reference_frame(seq, &[&head[..n], &host, &servo]));
        let mut out = vec![0u8; answer_frame_len(600, 300)];
        let len = encode_answer(seq, message, &host, &servo, &mut out).unwrap();
        prop_assert_eq!(&out[..len], &streamed[..]);
    }

    /// Whatever noise came first, a clean frame after it is received intact, and nothing
    /// but it decodes to that frame.
    #[test]
    fn noise_never_panics_and_a_clean_frame_after_it_is_received(
        noise in proptest::collection::vec(any::<u8>(), 0..1200),
        seq in any::<u16>(),
        host in proptest::collection::vec(any::<u8>(), 0..300),
    ) {
        let mut decoder = LineDecoder::<N>::new();
        let host_len = host.len() as u16;
        let frame = request_frame(seq, ToBoard::Period { host_len }, &host);
        let got = feed(&mut decoder, &[noise, frame].concat());
        let Some(Ok((s, _, body))) = got.last() else {
            return Err(TestCaseError::fail(format!("no clean frame at the end: {got:?}")));
        };
        prop_assert_eq!(*s, seq);
        prop_assert_eq!(Request::parse(body), Ok(Request { message: ToBoard::Period { host_len }, host: &host }));
    }

    /// Bit flips anywhere in a frame (delimiters included) are caught: the spoilt frame
    /// decodes to nothing, and the decoder never panics.
    #[test]
    fn bit_flips_are_caught(
        host in proptest::collection::vec(any::<u8>(), 0..300),
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..8), 1..4),
    ) {
        let mut decoder = LineDecoder::<N>::new();
        let mut frame = request_frame(1, ToBoard::Period { host_len: host.len() as u16 }, &host);
        let clean = frame.clone();
        for (at, bit) in &flips {
            let i = at.index(frame.len());
            frame[i] ^= 1 << bit;
        }
        let got = feed(&mut decoder, &frame);
        prop_assert!(frame == clean || got.iter().all(|r| r.is_err()), "a spoilt frame decoded: {:?}", got);
    }
}

#[test]
fn every_answer_of_the_largest_period_fits_its_frame_length() {
    let mut out = vec![0u8; answer_frame_len(512, 256)];
    // All 0xFF: no zero to shorten the COBS blocks.
    assert!(
        encode_answer(
            1,
            period_end(512, 256),
            &[0xFF; 512],
            &[0xFF; 256],
            &mut out
        )
        .is_ok()
    );
    let mut out = vec![0u8; request_frame_len(512)];
    assert!(encode_request(1, ToBoard::Period { host_len: 512 }, &[0xFF; 512], &mut out).is_ok());
}
