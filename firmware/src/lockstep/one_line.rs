//! The lockstep over one serial line: the bench's requests and the board's answers, each
//! with the period's host and servo bytes, in frames that survive a noisy line.
//!
//! A real development board offers one serial port (USB CDC, or a UART to a USB adapter),
//! and the lockstep carries three streams: the host link, the servo port and the
//! [`super`] messages. So every frame holds one message and the bytes of the wires behind it:
//!
//! ```text
//! frame   = 0x00 ++ COBS(payload ++ CRC-32C(payload), little-endian) ++ 0x00
//! payload = sequence number (u16, little-endian) ++ message ++ bytes
//! ```
//!
//! | sender | message | bytes after it |
//! |---|---|---|
//! | bench | [`ToBoard::Period`] | the period's host bytes (`host_len` of them) |
//! | bench | [`ToBoard::Hello`], [`ToBoard::Resources`] | none |
//! | board | [`ToBench::PeriodEnd`] | the host bytes written (`host_len`), then the servo bytes (`servo_len`) |
//! | board | [`ToBench::Ready`], [`ToBench::Resources`] | none |
//! | board | [`PANIC_TAG`] | the panic message |
//!
//! An answer carries the sequence number of its request. A frame that fails COBS or the
//! CRC is dropped; the bench sends its request again when the answer is missing or spoilt,
//! and the board, seeing the same request again (same sequence number, same CRC), writes its
//! [`AnswerCache`]d answer once more instead of polling the firmware a second time. A board
//! writes its frames as they are encoded ([`write_answer`]), a COBS block at a time, so no
//! frame-sized buffer sits on its stack. The CRC
//! is the link's CRC-32C ([`crate::link::frame::CRC`]), for the same reason: frames of
//! several hundred bytes.

use core::fmt;

use super::{ClockError, MAX_MESSAGE_LEN, PANIC_TAG, ToBench, ToBoard};
use crate::link::frame::{CRC, CRC_LEN, max_frame_len};

/// Bytes of the sequence number at the start of every payload.
pub const SEQ_LEN: usize = 2;

/// The longest frame (both delimiters included) with a payload of `payload` bytes.
pub const fn frame_len(payload: usize) -> usize {
    max_frame_len(payload) + 1
}

/// The longest frame of a request carrying `host` host bytes.
pub const fn request_frame_len(host: usize) -> usize {
    frame_len(SEQ_LEN + MAX_MESSAGE_LEN + host)
}

/// The longest frame of an answer carrying `host` host bytes and `servo` servo bytes; room
/// for a panic message of the same length.
pub const fn answer_frame_len(host: usize, servo: usize) -> usize {
    frame_len(SEQ_LEN + MAX_MESSAGE_LEN + host + servo)
}

/// Why a frame received on the line was dropped.
///
/// The first four are the host link's [`FrameError`](crate::link::FrameError)s again, but kept apart: sharing that
/// type (and its code) with the link's decoder changed how the compiler laid out
/// `Firmware::poll`, and so the instructions a tick costs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineError {
    /// A frame decodes to more bytes than the decoder holds.
    Oversize {
        /// The decoder's capacity in bytes.
        limit: usize,
    },
    /// The bytes between two delimiters are no valid COBS.
    Cobs {
        /// Encoded length of the frame.
        len: usize,
    },
    /// The decoded frame is shorter than a sequence number and a CRC.
    TooShort {
        /// Decoded length.
        len: usize,
        /// The least a frame has.
        min: usize,
    },
    /// The CRC does not match the payload (noise on the line).
    Crc {
        /// The CRC of the payload received.
        computed: u32,
        /// The CRC the frame carries.
        received: u32,
    },
    /// The message in an intact frame does not decode.
    Message(ClockError),
    /// The bytes after the message are not as many as the message declares.
    Length {
        /// Bytes the message declares.
        declared: usize,
        /// Bytes the frame carries after it.
        got: usize,
    },
}

impl fmt::Display for LineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LineError::Oversize { limit } => {
                write!(f, "one line: frame longer than the limit of {limit} bytes")
            }
            LineError::Cobs { len } => write!(f, "one line: invalid COBS in a {len}-byte frame"),
            LineError::TooShort { len, min } => {
                write!(
                    f,
                    "one line: frame of {len} bytes, shorter than the minimum {min}"
                )
            }
            LineError::Crc { computed, received } => write!(
                f,
                "one line: CRC mismatch: frame carries {received:#010x}, payload gives {computed:#010x}"
            ),
            LineError::Message(e) => write!(f, "one line: {e}"),
            LineError::Length { declared, got } => write!(
                f,
                "one line: the message declares {declared} bytes after it, the frame carries {got}"
            ),
        }
    }
}

impl core::error::Error for LineError {}

/// A frame does not fit the buffer it was to be written into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineFull {
    /// The buffer's length.
    pub capacity: usize,
    /// The most the frame may need.
    pub needed: usize,
}

impl fmt::Display for LineFull {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "one line: frame buffer of {} bytes too small for a frame of up to {} bytes",
            self.capacity, self.needed
        )
    }
}

impl core::error::Error for LineFull {}

/// An intact frame: its CRC matched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<'a> {
    /// The sequence number (a request's, or the request's an answer is for).
    pub seq: u16,
    /// The frame's CRC: with `seq`, what tells a repeated request from a new one.
    pub check: u32,
    /// The message and the bytes behind it.
    pub body: &'a [u8],
}

/// Writes one frame of `seq` and `parts` (concatenated) into `out`; returns its length,
/// delimiters included.
///
/// The frame begins with a delimiter as well as ending with one: whatever noise came
/// before it, the receiver starts the frame afresh.
pub fn encode_frame(seq: u16, parts: &[&[u8]], out: &mut [u8]) -> Result<usize, LineFull> {
    let payload = SEQ_LEN + parts.iter().map(|p| p.len()).sum::<usize>();
    let full = LineFull {
        capacity: out.len(),
        needed: frame_len(payload),
    };
    let mut len = 0;
    stream_frame(seq, parts, &mut |bytes| {
        let room = out.get_mut(len..len + bytes.len()).ok_or(full)?;
        room.copy_from_slice(bytes);
        len += bytes.len();
        Ok(())
    })?;
    Ok(len)
}

/// Bytes of one COBS block: its code byte and up to 254 bytes of data.
const COBS_BLOCK: usize = 255;

/// Hands the frame of `seq` and `parts` to `sink` in pieces of at most 255 bytes, as it is
/// encoded: the leading delimiter, each COBS block once its code is known, the closing
/// delimiter. Stops at the first error of `sink`. One copy in an image, out of
/// line, whatever writes the pieces: inlined at each of its callers it cost 6 KiB of flash.
#[inline(never)]
pub fn stream_frame(
    seq: u16,
    parts: &[&[u8]],
    sink: &mut dyn FnMut(&[u8]) -> Result<(), LineFull>,
) -> Result<(), LineFull> {
    let seq = seq.to_le_bytes();
    // One loop over the parts for each of CRC and COBS: one copy of each in the image.
    let mut digest = CRC.digest();
    for part in core::iter::once(&seq[..]).chain(parts.iter().copied()) {
        digest.update(part);
    }
    let crc = digest.finalize().to_le_bytes();
    sink(&[0])?;
    // The block being encoded: its code byte (a placeholder until the block ends), then
    // its data. The state machine's indices count from the frame's start; a block always
    // starts at its own code byte, so the index is not needed.
    let mut block = [0u8; COBS_BLOCK];
    let mut fill = 1;
    let mut state = cobs::EncoderState::default();
    // A payload that ends with a full block needs no block after it (as the cobs crate's
    // own encoder writes it, so the frames are the same bytes).
    let mut after_full = false;
    for part in core::iter::once(&seq[..])
        .chain(parts.iter().copied())
        .chain(core::iter::once(&crc[..]))
    {
        for &byte in part {
            after_full = false;
            let code = match state.push(byte) {
                cobs::PushResult::AddSingle(b) => {
                    put(&mut block, &mut fill, b);
                    continue;
                }
                cobs::PushResult::ModifyFromStartAndSkip((_, code)) => code,
                cobs::PushResult::ModifyFromStartAndPushAndSkip((_, code, b)) => {
                    put(&mut block, &mut fill, b);
                    after_full = true;
                    code
                }
            };
            block[0] = code;
            sink(block.get(..fill).unwrap_or(&[]))?;
            fill = 1;
        }
    }
    if !after_full {
        let (_, code) = state.finalize();
        block[0] = code;
        sink(block.get(..fill).unwrap_or(&[]))?;
    }
    sink(&[0])
}

/// Appends `byte` to a COBS block (the state machine ends a block before it overflows).
fn put(block: &mut [u8; COBS_BLOCK], fill: &mut usize, byte: u8) {
    if let Some(slot) = block.get_mut(*fill) {
        *slot = byte;
        *fill += 1;
    }
}

/// Writes a request frame: `message`, then `host` (the host bytes of a period; empty for
/// the other messages).
pub fn encode_request(
    seq: u16,
    message: ToBoard,
    host: &[u8],
    out: &mut [u8],
) -> Result<usize, LineFull> {
    let mut head = [0u8; MAX_MESSAGE_LEN];
    let n = message.encode(&mut head);
    encode_frame(seq, &[head.get(..n).unwrap_or(&[]), host], out)
}

/// Writes an answer frame: `message`, then the host and servo bytes of a period (empty for
/// the other messages).
pub fn encode_answer(
    seq: u16,
    message: ToBench,
    host: &[u8],
    servo: &[u8],
    out: &mut [u8],
) -> Result<usize, LineFull> {
    let mut head = [0u8; MAX_MESSAGE_LEN];
    let n = message.encode(&mut head);
    encode_frame(seq, &[head.get(..n).unwrap_or(&[]), host, servo], out)
}

/// Writes a panic frame: the board's last words.
pub fn encode_panic(seq: u16, text: &[u8], out: &mut [u8]) -> Result<usize, LineFull> {
    encode_frame(seq, &[&[PANIC_TAG], text], out)
}

/// Hands an answer frame (as [`encode_answer`] writes it) to `write` as it is encoded.
pub fn write_answer(
    seq: u16,
    message: ToBench,
    host: &[u8],
    servo: &[u8],
    mut write: impl FnMut(&[u8]),
) {
    let mut head = [0u8; MAX_MESSAGE_LEN];
    let n = message.encode(&mut head);
    stream_to(
        seq,
        &[head.get(..n).unwrap_or(&[]), host, servo],
        &mut write,
    );
}

/// Hands a panic frame (as [`encode_panic`] writes it) to `write` as it is encoded.
pub fn write_panic(seq: u16, text: &[u8], mut write: impl FnMut(&[u8])) {
    stream_to(seq, &[&[PANIC_TAG], text], &mut write);
}

/// [`stream_frame`] to a writer that takes every piece: it cannot fail.
fn stream_to(seq: u16, parts: &[&[u8]], write: &mut impl FnMut(&[u8])) {
    let _ = stream_frame(seq, parts, &mut |bytes| {
        write(bytes);
        Ok(())
    });
}

/// A request as the board reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request<'a> {
    /// What the bench asks.
    pub message: ToBoard,
    /// The period's host bytes (empty for the other messages).
    pub host: &'a [u8],
}

impl<'a> Request<'a> {
    /// Reads the request in a frame's body.
    pub fn parse(body: &'a [u8]) -> Result<Self, LineError> {
        let (message, rest) = split(body, ToBoard::wire_len, ToBoard::decode)?;
        let declared = match message {
            ToBoard::Period { host_len } => usize::from(host_len),
            ToBoard::Hello | ToBoard::Resources => 0,
        };
        expect_len(declared, rest)?;
        Ok(Request {
            message,
            host: rest,
        })
    }
}

/// An answer as the bench reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answer<'a> {
    /// A lockstep message; a [`ToBench::PeriodEnd`] with the period's bytes.
    Message {
        /// The message.
        message: ToBench,
        /// Host bytes the firmware wrote (empty for the other messages).
        host: &'a [u8],
        /// Servo bytes the firmware wrote (empty for the other messages).
        servo: &'a [u8],
    },
    /// The board stopped with this message.
    Panic(&'a [u8]),
}

impl<'a> Answer<'a> {
    /// Reads the answer in a frame's body.
    pub fn parse(body: &'a [u8]) -> Result<Self, LineError> {
        if let Some((&PANIC_TAG, text)) = body.split_first() {
            return Ok(Answer::Panic(text));
        }
        let (message, rest) = split(body, ToBench::wire_len, ToBench::decode)?;
        let (host_len, servo_len) = match message {
            ToBench::PeriodEnd {
                host_len,
                servo_len,
                ..
            } => (usize::from(host_len), usize::from(servo_len)),
            ToBench::Ready { .. } | ToBench::Resources { .. } => (0, 0),
        };
        expect_len(host_len + servo_len, rest)?;
        let (host, servo) = rest.split_at(host_len);
        Ok(Answer::Message {
            message,
            host,
            servo,
        })
    }
}

/// The message at the start of `body` and the bytes after it.
fn split<M>(
    body: &[u8],
    wire_len: fn(u8) -> Result<usize, ClockError>,
    decode: fn(&[u8]) -> Result<M, ClockError>,
) -> Result<(M, &[u8]), LineError> {
    let tag = *body
        .first()
        .ok_or(LineError::Message(ClockError::Truncated {
            needed: 1,
            got: 0,
        }))?;
    let n = wire_len(tag).map_err(LineError::Message)?;
    let message = decode(body).map_err(LineError::Message)?;
    Ok((message, body.get(n..).unwrap_or(&[])))
}

fn expect_len(declared: usize, rest: &[u8]) -> Result<(), LineError> {
    if rest.len() == declared {
        Ok(())
    } else {
        Err(LineError::Length {
            declared,
            got: rest.len(),
        })
    }
}

/// Collects the bytes of the line into frames: decodes COBS as the bytes come (up to `N`
/// decoded bytes a frame) and checks the CRC at the delimiter.
///
/// Noise cannot make it panic or lose its place for long: a frame that is too long is
/// dropped up to the next delimiter, and every delimiter starts a new frame. COBS is
/// decoded byte by byte with the `cobs` crate's state machine rather than in place at the
/// end as the host link's decoder does: the board reads one byte at a time anyway, and the
/// link's hot path keeps its code to itself (sharing `cobs::decode_in_place` changed how
/// the compiler laid out `Firmware::poll`, and so the instructions a tick costs).
#[derive(Debug)]
pub struct LineDecoder<const N: usize> {
    buf: Decoded<N>,
    len: usize,
    /// Encoded bytes since the last delimiter.
    encoded: usize,
    cobs: cobs::DecoderState,
    discarding: bool,
}

/// A decoder's buffer, laid out so that a period's host bytes land word-aligned: they
/// follow the sequence number and the 3-byte [`ToBoard::Period`], 5 bytes into the frame,
/// so the frame starts 3 bytes into the aligned buffer. A board hands them to the firmware
/// where they are, and the link's decoder copies them with word moves (it does only when
/// they are aligned; a tick's cost is to be the firmware's, not the line's).
#[derive(Debug)]
#[repr(C, align(4))]
struct Decoded<const N: usize> {
    lead: [u8; 3],
    data: [u8; N],
}

impl<const N: usize> Default for LineDecoder<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> LineDecoder<N> {
    /// An empty decoder.
    pub const fn new() -> Self {
        LineDecoder {
            buf: Decoded {
                lead: [0; 3],
                data: [0; N],
            },
            len: 0,
            encoded: 0,
            cobs: cobs::DecoderState::Idle,
            discarding: false,
        }
    }

    /// Takes the next byte of the line; at a delimiter, the frame it ends (intact or why
    /// not), and once when a frame outgrows the buffer.
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame<'_>, LineError>> {
        if byte != 0 {
            if self.discarding {
                return None;
            }
            self.encoded += 1;
            // A non-zero byte never ends a frame nor breaks COBS: only a delimiter can.
            let Ok(cobs::DecodeResult::DataContinue(b)) = self.cobs.feed(byte) else {
                return None;
            };
            return match self.buf.data.get_mut(self.len) {
                Some(slot) => {
                    *slot = b;
                    self.len += 1;
                    None
                }
                None => {
                    self.discarding = true;
                    Some(Err(LineError::Oversize { limit: N }))
                }
            };
        }
        let was_discarding = core::mem::replace(&mut self.discarding, false);
        let len = core::mem::replace(&mut self.len, 0);
        let encoded = core::mem::replace(&mut self.encoded, 0);
        let complete = matches!(self.cobs.feed(0), Ok(cobs::DecodeResult::DataComplete));
        self.cobs = cobs::DecoderState::Idle;
        if was_discarding || encoded == 0 {
            return None;
        }
        if !complete {
            return Some(Err(LineError::Cobs { len: encoded }));
        }
        Some(check(self.buf.data.get(..len).unwrap_or(&[])))
    }
}

/// Checks the CRC of a decoded frame and splits off its sequence number.
fn check(decoded: &[u8]) -> Result<Frame<'_>, LineError> {
    let short = LineError::TooShort {
        len: decoded.len(),
        min: SEQ_LEN + CRC_LEN,
    };
    let (payload, crc) = decoded.split_last_chunk::<CRC_LEN>().ok_or(short)?;
    let (seq, body) = payload.split_first_chunk::<SEQ_LEN>().ok_or(short)?;
    let received = u32::from_le_bytes(*crc);
    let computed = CRC.checksum(payload);
    if computed != received {
        return Err(LineError::Crc { computed, received });
    }
    Ok(Frame {
        seq: u16::from_le_bytes(*seq),
        check: received,
        body,
    })
}

/// The board's last answer, kept so that a repeated request gets it again without a second
/// poll of the firmware: the request it answered and its message. The host and servo bytes
/// behind it are the board's output buffers, which stay as they were until the next new
/// request, so the frame is encoded again from them ([`write_answer`]) rather than kept.
#[derive(Debug, Clone, Copy, Default)]
pub struct AnswerCache {
    last: Option<((u16, u32), ToBench)>,
}

impl AnswerCache {
    /// An empty cache: no request is a repeat.
    pub const fn new() -> Self {
        AnswerCache { last: None }
    }

    /// The answer to send again when `request` repeats the last one answered.
    pub fn replay(&self, request: &Frame<'_>) -> Option<ToBench> {
        let (key, message) = self.last?;
        (key == (request.seq, request.check)).then_some(message)
    }

    /// Keeps `message` as the answer to `request`.
    pub fn remember(&mut self, request: &Frame<'_>, message: ToBench) {
        self.last = Some(((request.seq, request.check), message));
    }
}

#[cfg(test)]
mod tests;
