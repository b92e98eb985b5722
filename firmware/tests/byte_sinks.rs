//! Where the firmware's bytes go: a transmit buffer it encodes into in place
//! ([`TxBuffer`]) gives the same bytes as a sink it copies into, whatever the buffer's
//! room held before.

use lynx_firmware::firmware::{ByteSink, Firmware, SinkFull, TxBuffer};
use lynx_firmware::link::{Envelope, LoadOptions, MAX_FRAME_LEN, Request, ScalarKind, encode};
use lynx_firmware::motion::{MotionSpec, Orientation};
use lynx_firmware::robot::RobotDescription;
use lynx_firmware::servo::Calibration;

/// A fill that checks the room it is given is `room` bytes and writes `bytes` there.
fn writes(bytes: &'static [u8], room: usize) -> impl FnOnce(&mut [u8]) -> Option<usize> {
    move |given| {
        assert_eq!(given.len(), room, "the room handed to fill");
        given[..bytes.len()].copy_from_slice(bytes);
        Some(bytes.len())
    }
}

#[test]
fn a_tx_buffer_keeps_what_fill_wrote_and_nothing_when_it_does_not_fit() {
    let mut b: TxBuffer<8> = TxBuffer::new();
    b.write_bytes(b"ab").unwrap();
    // The room handed to `fill` is the free room, capped at MAX.
    b.write_in_place::<4>(writes(b"cde", 4)).unwrap();
    assert_eq!(b.as_slice(), b"abcde");
    assert_eq!(
        b.write_in_place::<16>(|room| {
            assert_eq!(room.len(), 3, "capped at the buffer's end");
            None
        }),
        Err(SinkFull)
    );
    assert_eq!(b.as_slice(), b"abcde", "a failed fill writes nothing");
    // A fill that claims more than its room is refused, not believed.
    assert_eq!(b.write_in_place::<2>(|_| Some(3)), Err(SinkFull));
    assert_eq!(b.write_bytes(b"fghi"), Err(SinkFull));
    b.write_bytes(b"fgh").unwrap();
    assert_eq!((b.as_slice(), b.len()), (&b"abcdefgh"[..], 8));
    b.clear();
    assert!(b.is_empty());
}

#[test]
fn the_default_write_in_place_copies_what_fill_wrote() {
    let mut v: heapless::Vec<u8, 4> = heapless::Vec::new();
    v.write_in_place::<8>(writes(b"xy", 8)).unwrap();
    assert_eq!(v.as_slice(), b"xy");
    assert_eq!(v.write_in_place::<8>(|_| Some(3)), Err(SinkFull), "no room");
    assert_eq!(v.write_in_place::<8>(|_| None), Err(SinkFull));
    assert_eq!(v.as_slice(), b"xy");
}

fn frame(id: u16, request: Request) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(&Envelope { id, request }, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// The seed's line: Load, Start, then ticks until well past its end.
fn session() -> Vec<Vec<u8>> {
    let line = MotionSpec::Line {
        start: [0.3, -0.15, -0.1 + 0.0762],
        end: [0.3, 0.0, 0.1 + 0.0762],
        duration: 1.0,
        orientation: Orientation::LEVEL,
    };
    let mut frames = vec![
        frame(
            1,
            Request::Load {
                motion: line,
                options: LoadOptions::default(),
            },
        ),
        frame(2, Request::Start),
    ];
    frames.extend((1..=200).map(|seq| {
        frame(
            0,
            Request::Tick {
                seq,
                feedback: None,
            },
        )
    }));
    frames
}

#[test]
fn the_firmware_writes_the_same_bytes_into_a_used_tx_buffer_as_through_a_copy() {
    let new = || {
        Firmware::<f32>::new(
            &RobotDescription::LYNX,
            &Calibration::LEGEND,
            ScalarKind::F32,
        )
        .unwrap()
    };
    let (mut copied, mut in_place) = (new(), new());
    let mut host: TxBuffer<512> = TxBuffer::new();
    let mut servo: TxBuffer<256> = TxBuffer::new();
    // The room holds the last period's bytes, as on a board: nothing zeroes it.
    host.write_bytes(&[0xA5; 512]).unwrap();
    servo.write_bytes(&[0x5A; 256]).unwrap();
    let mut moves = 0;
    for rx in session() {
        let mut host_copy: heapless::Vec<u8, 512> = heapless::Vec::new();
        let mut servo_copy: heapless::Vec<u8, 256> = heapless::Vec::new();
        copied.poll(&rx, &mut host_copy, &mut servo_copy);
        host.clear();
        servo.clear();
        in_place.poll(&rx, &mut host, &mut servo);
        assert_eq!(host.as_slice(), host_copy.as_slice());
        assert_eq!(servo.as_slice(), servo_copy.as_slice());
        moves += usize::from(servo.as_slice().first() == Some(&b'#'));
    }
    assert!(moves > 100, "the line ran: {moves} group moves");
}
