//! The lockstep between a board and a test bench: the messages that say where a control
//! period begins and ends.
//!
//! The bench says where a period begins and how many host bytes belong to it; the board
//! answers when the period's work is done, with how many bytes it wrote on the host link and
//! the servo port and what the period cost. The host bytes and the servo bytes are exactly
//! what those wires carry on the arm (link frames, SSC-32 commands); the messages stand in
//! for the wall clock, so a slow emulator or a slow line cannot shift a byte into the wrong
//! period. A board has one serial line to the bench: each message travels in a frame of
//! [`one_line`] with the period's bytes behind it.
//!
//! Every message is one tag byte and fixed little-endian fields:
//!
//! | tag | direction | fields |
//! |---|---|---|
//! | `B` | bench -> board | (asks for a fresh firmware, answered by [`ToBench::Ready`]) |
//! | `P` | bench -> board | host bytes of this period (u16) |
//! | `H` | bench -> board | (asks for [`ToBench::Resources`]) |
//! | `R` | board -> bench | scalar (u8, [`ScalarKind`] as on the link), receive capacity (u16), stack size (u32) |
//! | `E` | board -> bench | host bytes written (u16), servo bytes written (u16), cost of the period (u32), then its phases (u32 each): wire in, control, wire out, other |
//! | `S` | board -> bench | stack high-water mark (u32), stack size (u32) |
//! | `X` | board -> bench | a panic message (the rest of the frame); the board stops |

pub mod last_words;
pub mod one_line;

use core::fmt;

use crate::link::ScalarKind;
use crate::stopwatch::PhaseCosts;

/// What the bench sends to the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ToBoard {
    /// Start a fresh firmware (power-up state) and answer [`ToBench::Ready`]: a real board
    /// may have booted long before the bench opened its line.
    Hello,
    /// A period begins; `host_len` bytes of the host link belong to it.
    Period {
        /// Bytes of the host link that belong to this period.
        host_len: u16,
    },
    /// Asks for the resources used so far.
    Resources,
}

/// What the board sends to the bench (the panic message is sent apart: its length varies).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ToBench {
    /// Answers [`ToBoard::Hello`]: a fresh firmware waits for its first period.
    Ready {
        /// The scalar the firmware computes in.
        scalar: ScalarKind,
        /// Most host bytes one period may carry.
        rx_capacity: u16,
        /// Bytes reserved for the stack.
        stack_size: u32,
    },
    /// The period's work is done.
    PeriodEnd {
        /// Bytes written on the host link in this period.
        host_len: u16,
        /// Bytes written on the servo port in this period.
        servo_len: u16,
        /// Instructions the firmware's poll took (0 = not measured).
        cost: u32,
        /// The same by phase ([`crate::stopwatch`]), in instructions; their sum is `cost`
        /// but for rounding and the clock's own readings.
        phases: PhaseCosts,
    },
    /// Answers [`ToBoard::Resources`].
    Resources {
        /// Most stack bytes ever in use since boot.
        stack_peak: u32,
        /// Bytes reserved for the stack.
        stack_size: u32,
    },
}

/// Tag of the panic message (`X`, then the message).
pub const PANIC_TAG: u8 = b'X';

/// Longest encoding of a [`ToBench`] or [`ToBoard`] message.
pub const MAX_MESSAGE_LEN: usize = 25;

/// A lockstep message that does not decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockError {
    /// The first byte is no known tag.
    UnknownTag(u8),
    /// The message needs more bytes than were given.
    Truncated {
        /// Bytes the message needs.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// The scalar byte of `Ready` names no scalar.
    UnknownScalar(u8),
}

impl fmt::Display for ClockError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ClockError::UnknownTag(t) => write!(f, "lockstep: unknown tag 0x{t:02x}"),
            ClockError::Truncated { needed, got } => {
                write!(f, "lockstep: message needs {needed} bytes, got {got}")
            }
            ClockError::UnknownScalar(s) => {
                write!(
                    f,
                    "lockstep: scalar byte {s} is none of 0 (f32), 1 (f64), 2 (fixed)"
                )
            }
        }
    }
}

impl core::error::Error for ClockError {}

fn scalar_byte(s: ScalarKind) -> u8 {
    match s {
        ScalarKind::F32 => 0,
        ScalarKind::F64 => 1,
        ScalarKind::Fixed => 2,
    }
}

fn field<const N: usize>(bytes: &[u8], at: usize, needed: usize) -> Result<[u8; N], ClockError> {
    bytes
        .get(at..at + N)
        .and_then(|s| s.try_into().ok())
        .ok_or(ClockError::Truncated {
            needed,
            got: bytes.len(),
        })
}

/// The tag of the message at the start of `bytes` and the length that tag declares.
fn head(
    bytes: &[u8],
    wire_len: fn(u8) -> Result<usize, ClockError>,
) -> Result<(u8, usize), ClockError> {
    let tag = *bytes
        .first()
        .ok_or(ClockError::Truncated { needed: 1, got: 0 })?;
    Ok((tag, wire_len(tag)?))
}

impl ToBoard {
    /// Bytes this message takes on the wire, tag included.
    pub fn wire_len(tag: u8) -> Result<usize, ClockError> {
        match tag {
            b'P' => Ok(3),
            b'H' | b'B' => Ok(1),
            t => Err(ClockError::UnknownTag(t)),
        }
    }

    /// Writes the message; returns the bytes used of `out`.
    pub fn encode(&self, out: &mut [u8; MAX_MESSAGE_LEN]) -> usize {
        match *self {
            ToBoard::Period { host_len } => {
                out[0] = b'P';
                out[1..3].copy_from_slice(&host_len.to_le_bytes());
                3
            }
            ToBoard::Resources => {
                out[0] = b'H';
                1
            }
            ToBoard::Hello => {
                out[0] = b'B';
                1
            }
        }
    }

    /// Reads one message from the start of `bytes`.
    pub fn decode(bytes: &[u8]) -> Result<Self, ClockError> {
        let (tag, needed) = head(bytes, Self::wire_len)?;
        match tag {
            b'P' => Ok(ToBoard::Period {
                host_len: u16::from_le_bytes(field(bytes, 1, needed)?),
            }),
            b'B' => Ok(ToBoard::Hello),
            _ => Ok(ToBoard::Resources),
        }
    }
}

impl ToBench {
    /// Bytes this message takes on the wire, tag included.
    pub fn wire_len(tag: u8) -> Result<usize, ClockError> {
        match tag {
            b'R' => Ok(8),
            b'E' => Ok(25),
            b'S' => Ok(9),
            t => Err(ClockError::UnknownTag(t)),
        }
    }

    /// Writes the message; returns the bytes used of `out`.
    pub fn encode(&self, out: &mut [u8; MAX_MESSAGE_LEN]) -> usize {
        match *self {
            ToBench::Ready {
                scalar,
                rx_capacity,
                stack_size,
            } => {
                out[0] = b'R';
                out[1] = scalar_byte(scalar);
                out[2..4].copy_from_slice(&rx_capacity.to_le_bytes());
                out[4..8].copy_from_slice(&stack_size.to_le_bytes());
                8
            }
            ToBench::PeriodEnd {
                host_len,
                servo_len,
                cost,
                phases,
            } => {
                out[0] = b'E';
                out[1..3].copy_from_slice(&host_len.to_le_bytes());
                out[3..5].copy_from_slice(&servo_len.to_le_bytes());
                out[5..9].copy_from_slice(&cost.to_le_bytes());
                let p = [
                    phases.wire_in,
                    phases.control,
                    phases.wire_out,
                    phases.other,
                ];
                for (chunk, x) in out[9..25].chunks_exact_mut(4).zip(p) {
                    chunk.copy_from_slice(&x.to_le_bytes());
                }
                25
            }
            ToBench::Resources {
                stack_peak,
                stack_size,
            } => {
                out[0] = b'S';
                out[1..5].copy_from_slice(&stack_peak.to_le_bytes());
                out[5..9].copy_from_slice(&stack_size.to_le_bytes());
                9
            }
        }
    }

    /// Reads one message from the start of `bytes`.
    pub fn decode(bytes: &[u8]) -> Result<Self, ClockError> {
        let (tag, needed) = head(bytes, Self::wire_len)?;
        match tag {
            b'R' => {
                let [s] = field::<1>(bytes, 1, needed)?;
                let scalar = match s {
                    0 => ScalarKind::F32,
                    1 => ScalarKind::F64,
                    2 => ScalarKind::Fixed,
                    other => return Err(ClockError::UnknownScalar(other)),
                };
                Ok(ToBench::Ready {
                    scalar,
                    rx_capacity: u16::from_le_bytes(field(bytes, 2, needed)?),
                    stack_size: u32::from_le_bytes(field(bytes, 4, needed)?),
                })
            }
            b'E' => {
                let at = |i: usize| field(bytes, i, needed).map(u32::from_le_bytes);
                Ok(ToBench::PeriodEnd {
                    host_len: u16::from_le_bytes(field(bytes, 1, needed)?),
                    servo_len: u16::from_le_bytes(field(bytes, 3, needed)?),
                    cost: at(5)?,
                    phases: PhaseCosts {
                        wire_in: at(9)?,
                        control: at(13)?,
                        wire_out: at(17)?,
                        other: at(21)?,
                    },
                })
            }
            _ => Ok(ToBench::Resources {
                stack_peak: u32::from_le_bytes(field(bytes, 1, needed)?),
                stack_size: u32::from_le_bytes(field(bytes, 5, needed)?),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_round_trips_with_its_declared_length() {
        let to_bench = [
            ToBench::Ready {
                scalar: ScalarKind::Fixed,
                rx_capacity: 1024,
                stack_size: 4096,
            },
            ToBench::PeriodEnd {
                host_len: 0xBEEF,
                servo_len: 7,
                cost: 0xDEAD_BEEF,
                phases: PhaseCosts {
                    wire_in: 1,
                    control: 0x0102_0304,
                    wire_out: 3,
                    other: u32::MAX,
                },
            },
            ToBench::Resources {
                stack_peak: 1234,
                stack_size: 4096,
            },
        ];
        for m in to_bench {
            let mut buf = [0u8; MAX_MESSAGE_LEN];
            let n = m.encode(&mut buf);
            assert_eq!(ToBench::wire_len(buf[0]), Ok(n));
            assert_eq!(ToBench::decode(&buf[..n]), Ok(m));
            assert_eq!(
                ToBench::decode(&buf[..n - 1]),
                Err(ClockError::Truncated {
                    needed: n,
                    got: n - 1
                })
            );
        }
        for m in [
            ToBoard::Period { host_len: 513 },
            ToBoard::Resources,
            ToBoard::Hello,
        ] {
            let mut buf = [0u8; MAX_MESSAGE_LEN];
            let n = m.encode(&mut buf);
            assert_eq!(ToBoard::wire_len(buf[0]), Ok(n));
            assert_eq!(ToBoard::decode(&buf[..n]), Ok(m));
        }
    }

    #[test]
    fn period_end_has_the_documented_layout() {
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        let n = ToBench::PeriodEnd {
            host_len: 0x0102,
            servo_len: 0x0304,
            cost: 0x0506_0708,
            phases: PhaseCosts {
                wire_in: 0x090a_0b0c,
                control: 0x1112_1314,
                wire_out: 0x2122_2324,
                other: 0x3132_3334,
            },
        }
        .encode(&mut buf);
        assert_eq!(
            &buf[..n],
            b"E\x02\x01\x04\x03\x08\x07\x06\x05\x0c\x0b\x0a\x09\x14\x13\x12\x11\x24\x23\x22\x21\x34\x33\x32\x31"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]

        /// Any bytes decode to a message or an error, never a panic; what decodes re-encodes
        /// to the bytes it came from.
        #[test]
        fn arbitrary_bytes_decode_or_fail_cleanly(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..28)) {
            let mut buf = [0u8; MAX_MESSAGE_LEN];
            if let Ok(m) = ToBench::decode(&bytes) {
                let n = m.encode(&mut buf);
                proptest::prop_assert_eq!(&buf[..n], &bytes[..n]);
            }
            if let Ok(m) = ToBoard::decode(&bytes) {
                let n = m.encode(&mut buf);
                proptest::prop_assert_eq!(&buf[..n], &bytes[..n]);
            }
        }
    }

    #[test]
    fn unknown_tags_and_scalars_are_refused_by_name() {
        assert_eq!(ToBench::decode(b"Q"), Err(ClockError::UnknownTag(b'Q')));
        assert_eq!(ToBoard::decode(b"E"), Err(ClockError::UnknownTag(b'E')));
        assert_eq!(
            ToBench::decode(b"R\x07\x00\x04\x00\x10\x00\x00"),
            Err(ClockError::UnknownScalar(7))
        );
        assert_eq!(
            ToBoard::decode(&[]),
            Err(ClockError::Truncated { needed: 1, got: 0 })
        );
    }
}
