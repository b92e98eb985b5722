//! Framing: message -> postcard -> CRC-32C (little-endian) -> COBS -> `0x00`.
//!
//! The CRC is CRC-32C (Castagnoli, `CRC_32_ISCSI`) rather than a CRC-16: frames reach a few
//! hundred bytes, where CRC-16 leaves 1 in 65 536 random corruptions undetected, and a
//! wrong motion command moves hardware. CRC-32C keeps Hamming distance 6 over every frame
//! this protocol sends (up to 5 243 bits, against 268 for the IEEE CRC-32), for two more
//! bytes per frame.
//!
//! The [`Decoder`] checks the CRC before decoding, so a corrupted frame is counted as a
//! CRC error, and a well-framed message of another schema as a decode error.

use core::fmt;

use crc::{CRC_32_ISCSI, Crc};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The frame check: CRC-32C.
pub const CRC: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);

/// Bytes of CRC after the postcard payload.
pub const CRC_LEN: usize = 4;

/// The largest frame (delimiter included) that carries a payload of `payload_len` bytes.
pub const fn max_frame_len(payload_len: usize) -> usize {
    cobs::max_encoding_length(payload_len + CRC_LEN) + 1
}

/// Why [`encode`] wrote nothing usable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EncodeError {
    /// The buffer cannot hold the frame.
    BufferFull {
        /// The buffer's length.
        capacity: usize,
        /// The postcard payload's length (the frame needs up to
        /// [`max_frame_len`] of it).
        payload: usize,
    },
    /// postcard refused the value (cannot happen for this protocol's messages, whose
    /// containers all have known lengths).
    Serialize(postcard::Error),
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::BufferFull { capacity, payload } => write!(
                f,
                "frame buffer of {capacity} bytes too small for a {payload}-byte payload \
                 (frame up to {} bytes)",
                max_frame_len(*payload)
            ),
            EncodeError::Serialize(e) => write!(f, "serialization failed: {e}"),
        }
    }
}

impl core::error::Error for EncodeError {}

/// Encodes `message` as one frame at the start of `buf` and returns the frame's length
/// (delimiter included). On error the buffer holds no frame to send.
///
/// One pass over the bytes: postcard serializes straight into `buf`, behind room for
/// COBS's code bytes; the CRC is appended there, and COBS then encodes forward in place
/// (its writes never overtake its reads). A frame of one COBS block, as most are, needs
/// one byte of room, and then COBS moves no byte. The bytes are those of postcard's
/// `Cobs` and `CrcModifier` flavors, whose per-byte chain of flavors cost several times
/// more.
pub fn encode<M: Serialize + ?Sized>(message: &M, buf: &mut [u8]) -> Result<usize, EncodeError> {
    let capacity = buf.len();
    // Most frames are one COBS block: serialized one byte in, behind the room for the
    // block's code byte, their non-zero bytes are already where COBS puts them.
    if let Ok(payload) = serialize_at(message, buf, 1)
        && payload + CRC_LEN <= SINGLE_BLOCK
    {
        return seal(buf, 1, payload);
    }
    // Room for the code bytes of the largest frame the buffer could hold; a payload that
    // misses by that reservation alone is placed again with its exact need.
    let reserve = cobs_overhead(capacity);
    let (start, payload) = match serialize_at(message, buf, reserve) {
        Ok(n) => (reserve, n),
        Err(postcard::Error::SerializeBufferFull) => {
            let payload =
                postcard::serialize_with_flavor(message, postcard::ser_flavors::Size::default())
                    .map_err(EncodeError::Serialize)?;
            let full = EncodeError::BufferFull { capacity, payload };
            // At the end of the buffer, the payload leaves in front of it all the room there
            // is: COBS fits in place exactly when the frame fits the buffer.
            let start = capacity
                .checked_sub(payload + CRC_LEN + 1)
                .filter(|&s| s > 0)
                .ok_or(full.clone())?;
            let n = serialize_at(message, buf, start).map_err(|e| match e {
                postcard::Error::SerializeBufferFull => full,
                other => EncodeError::Serialize(other),
            })?;
            (start, n)
        }
        Err(other) => return Err(EncodeError::Serialize(other)),
    };
    seal(buf, start, payload)
}

/// Appends the CRC of the payload `buf[start..start + payload]`, COBS-encodes both into
/// `buf[..]` and ends the frame with its delimiter; returns the frame's length.
fn seal(buf: &mut [u8], start: usize, payload: usize) -> Result<usize, EncodeError> {
    let capacity = buf.len();
    let end = start + payload;
    let crc = CRC.checksum(buf.get(start..end).unwrap_or(&[]));
    let full = EncodeError::BufferFull { capacity, payload };
    buf.get_mut(end..end + CRC_LEN)
        .ok_or(full.clone())?
        .copy_from_slice(&crc.to_le_bytes());
    let len = cobs_encode_in_place(buf, start, payload + CRC_LEN).ok_or(full.clone())?;
    *buf.get_mut(len).ok_or(full)? = 0;
    Ok(len + 1)
}

/// Serializes `message` into `buf[start..]`, leaving room for the CRC and the delimiter
/// after it; returns the payload's length.
fn serialize_at<M: Serialize + ?Sized>(
    message: &M,
    buf: &mut [u8],
    start: usize,
) -> Result<usize, postcard::Error> {
    let end = buf.len().saturating_sub(CRC_LEN + 1);
    let region = buf
        .get_mut(start..end)
        .ok_or(postcard::Error::SerializeBufferFull)?;
    postcard::serialize_with_flavor(
        message,
        Region {
            buf: region,
            len: 0,
        },
    )
}

/// postcard's `Slice` flavor, but a varint's one to five bytes and a float's four are stored
/// one by one: a `memcpy` call for each would cost more than the bytes (a Status has eight
/// varints and fourteen floats).
struct Region<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl postcard::ser_flavors::Flavor for Region<'_> {
    type Output = usize;

    fn try_push(&mut self, byte: u8) -> postcard::Result<()> {
        let slot = self
            .buf
            .get_mut(self.len)
            .ok_or(postcard::Error::SerializeBufferFull)?;
        *slot = byte;
        self.len += 1;
        Ok(())
    }

    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        let end = self.len + data.len();
        let out = self
            .buf
            .get_mut(self.len..end)
            .ok_or(postcard::Error::SerializeBufferFull)?;
        match (out, data) {
            ([o], [a]) => *o = *a,
            ([o0, o1], [a, b]) => (*o0, *o1) = (*a, *b),
            ([o0, o1, o2], [a, b, c]) => (*o0, *o1, *o2) = (*a, *b, *c),
            (out, data) => match (
                <&mut [u8; 4]>::try_from(&mut *out),
                <&[u8; 4]>::try_from(data),
            ) {
                (Ok(o), Ok(d)) => *o = *d,
                _ => out.copy_from_slice(data),
            },
        }
        self.len = end;
        Ok(())
    }

    fn finalize(self) -> postcard::Result<usize> {
        Ok(self.len)
    }
}

/// COBS code bytes for `len` bytes of data, as postcard's `Cobs` flavor writes them: one
/// per block of up to 254 non-zero bytes, a block being open at the end.
const fn cobs_overhead(len: usize) -> usize {
    1 + len / 254
}

/// COBS-encodes `buf[start..start + len]` into `buf[..]` and returns the encoded length,
/// or `None` if the data lies outside `buf` or the code bytes need more room than `start`
/// leaves (`start >= cobs_overhead(len)` always suffices; then the write position stays
/// at or behind the read position).
///
/// The same bytes as cobs's `EncoderState` driven by postcard's `Cobs` flavor: a full
/// 254-byte block is closed with `0xFF` and a new block opened, even at the very end.
fn cobs_encode_in_place(buf: &mut [u8], start: usize, len: usize) -> Option<usize> {
    if start == 0 || start.checked_add(len)? > buf.len() {
        return None;
    }
    if start == 1 && len <= SINGLE_BLOCK {
        return cobs_encode_single_block(buf, len);
    }
    let mut code_at = 0;
    let mut code = 1u8;
    let mut write = 1;
    for read in start..start + len {
        let byte = *buf.get(read)?;
        if write > read {
            // The code bytes so far need more room than there was in front of the data.
            return None;
        }
        if byte != 0 {
            *buf.get_mut(write)? = byte;
            write += 1;
            code += 1;
            if code != 0xFF {
                continue;
            }
        }
        // A zero, or 254 non-zero bytes, closes the block and opens the next.
        *buf.get_mut(code_at)? = code;
        code_at = write;
        write += 1;
        code = 1;
    }
    *buf.get_mut(code_at)? = code;
    Some(write)
}

/// The most data bytes that COBS encodes without a full block (254 non-zero bytes in a
/// row), whatever the bytes: then each block ends at a zero or at the end of the data.
const SINGLE_BLOCK: usize = 253;

/// [`cobs_encode_in_place`] for data `buf[1..=len]` of at most [`SINGLE_BLOCK`] bytes.
/// COBS moves the non-zero bytes one place forward, which is where they already are: it
/// only remains to turn each zero into the code of the block after it, the code of the
/// first going in front, at `buf[0]`. No byte moves.
fn cobs_encode_single_block(buf: &mut [u8], len: usize) -> Option<usize> {
    let (first, data) = buf.get_mut(..=len)?.split_first_mut()?;
    // The slot of the open block's code, and that code so far (one more than its block's
    // data bytes): under a full block every code fits a byte.
    let mut code_slot = first;
    let mut code = 1u8;
    for byte in data.iter_mut() {
        if *byte == 0 {
            *code_slot = code;
            code_slot = byte;
            code = 1;
        } else {
            code = code.wrapping_add(1);
        }
    }
    *code_slot = code;
    Some(len + 1)
}

/// The data of the COBS-encoded `frame` (no zero in it), decoded in place; `None` if it is
/// not valid COBS. What cobs's `decode_in_place` accepts and gives, wherever it leaves it.
pub(crate) fn cobs_decode_in_place(frame: &mut [u8]) -> Option<&[u8]> {
    if frame.len() > SHORT_FRAME {
        let len = cobs::decode_in_place(frame).ok()?;
        return frame.get(..len);
    }
    // A short frame has no full block (its code 0xFF would overrun the frame): each code
    // but the first stands where its zero goes, and the data is already one byte in.
    let end = frame.len();
    let mut code_at = 0;
    while let Some(code) = frame.get_mut(code_at) {
        // A code counts itself and its block's data; 0 (never in a frame) acts as 1, as
        // cobs reads it.
        let block = usize::from(*code).max(1);
        if code_at > 0 {
            *code = 0;
        }
        if block > 1 && code_at + block > end {
            return None;
        }
        code_at += block;
    }
    frame.get(1..)
}

/// The longest encoded frame [`cobs_decode_in_place`] decodes without moving its bytes.
const SHORT_FRAME: usize = 254;

/// Why a received frame was dropped. Each kind has its counter in [`Counters`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FrameError {
    /// More than the decoder's capacity arrived without a delimiter; the rest up to the
    /// next `0x00` is discarded.
    Oversize {
        /// The decoder's capacity (bytes).
        limit: usize,
    },
    /// The bytes are not valid COBS.
    Cobs {
        /// The encoded frame's length (bytes).
        len: usize,
    },
    /// Too few bytes to hold a CRC.
    TooShort {
        /// The decoded length (bytes).
        len: usize,
        /// The least a frame holds.
        min: usize,
    },
    /// The CRC does not match.
    Crc {
        /// The CRC computed over the payload.
        computed: u32,
        /// The CRC the frame carries.
        received: u32,
    },
    /// The CRC matches but the payload is not a message of the expected type.
    Decode(postcard::Error),
    /// A message decoded but bytes were left over.
    TrailingBytes {
        /// How many.
        extra: usize,
    },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::Oversize { limit } => {
                write!(f, "frame longer than the limit of {limit} bytes")
            }
            FrameError::Cobs { len } => write!(f, "invalid COBS in a {len}-byte frame"),
            FrameError::TooShort { len, min } => {
                write!(f, "frame of {len} bytes, shorter than the minimum {min}")
            }
            FrameError::Crc { computed, received } => write!(
                f,
                "CRC mismatch: frame carries {received:#010x}, payload gives {computed:#010x}"
            ),
            FrameError::Decode(e) => write!(f, "payload does not decode: {e}"),
            FrameError::TrailingBytes { extra } => {
                write!(f, "{extra} bytes left after the message (limit 0)")
            }
        }
    }
}

impl core::error::Error for FrameError {}

/// Frames received and dropped, by kind. Counters saturate rather than wrap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Counters {
    /// Frames that decoded into a message.
    pub frames_ok: u32,
    /// [`FrameError::Oversize`].
    pub oversize: u32,
    /// [`FrameError::Cobs`].
    pub cobs: u32,
    /// [`FrameError::TooShort`].
    pub too_short: u32,
    /// [`FrameError::Crc`].
    pub crc: u32,
    /// [`FrameError::Decode`] and [`FrameError::TrailingBytes`].
    pub decode: u32,
}

impl Counters {
    /// Number of counters (for the wire-size bound).
    pub(crate) const FIELDS: usize = 6;

    /// All errors, of every kind.
    pub fn errors(&self) -> u32 {
        self.oversize
            .saturating_add(self.cobs)
            .saturating_add(self.too_short)
            .saturating_add(self.crc)
            .saturating_add(self.decode)
    }

    fn count<M>(&mut self, result: &Result<M, FrameError>) {
        let counter = match result {
            Ok(_) => &mut self.frames_ok,
            Err(FrameError::Oversize { .. }) => &mut self.oversize,
            Err(FrameError::Cobs { .. }) => &mut self.cobs,
            Err(FrameError::TooShort { .. }) => &mut self.too_short,
            Err(FrameError::Crc { .. }) => &mut self.crc,
            Err(FrameError::Decode(_) | FrameError::TrailingBytes { .. }) => &mut self.decode,
        };
        *counter = counter.saturating_add(1);
    }
}

/// A streaming frame decoder holding at most `N` encoded bytes (the delimiter excluded):
/// use `N` = [`crate::link::MAX_FRAME_LEN`]. No allocation; never panics.
///
/// Empty frames (two delimiters in a row) are ignored without counting: a sender may
/// start with a `0x00` to end whatever garbage the line carried before.
#[derive(Debug, Clone)]
pub struct Decoder<const N: usize> {
    buf: [u8; N],
    len: usize,
    discarding: bool,
    counters: Counters,
}

impl<const N: usize> Default for Decoder<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Decoder<N> {
    /// An empty decoder.
    pub const fn new() -> Self {
        Decoder {
            buf: [0; N],
            len: 0,
            discarding: false,
            counters: Counters {
                frames_ok: 0,
                oversize: 0,
                cobs: 0,
                too_short: 0,
                crc: 0,
                decode: 0,
            },
        }
    }

    /// Feeds received bytes, in chunks of any size; calls `on_frame` once per complete
    /// frame (a message or why it was dropped) and once per oversize frame, in order.
    pub fn push<M: DeserializeOwned>(
        &mut self,
        bytes: &[u8],
        mut on_frame: impl FnMut(Result<M, FrameError>),
    ) {
        let mut rest = bytes;
        while let Some(result) = self.next_frame(&mut rest) {
            on_frame(result);
        }
    }

    /// Feeds bytes from the front of `bytes` up to the next outcome (a complete frame, or an
    /// oversize one), advances `bytes` past them and returns that outcome; `None` once all
    /// of `bytes` is taken without one. The same outcomes, counted the same way, as
    /// [`Decoder::push`], for a caller that handles each one with its own borrows.
    pub fn next_frame<M: DeserializeOwned>(
        &mut self,
        bytes: &mut &[u8],
    ) -> Option<Result<M, FrameError>> {
        loop {
            let input = *bytes;
            if input.is_empty() {
                return None;
            }
            let (chunk, delimited) = match input.iter().position(|&b| b == 0) {
                Some(at) => (input.get(..at).unwrap_or(&[]), true),
                None => (input, false),
            };
            *bytes = input
                .get(chunk.len() + usize::from(delimited)..)
                .unwrap_or(&[]);
            if self.append(chunk) {
                if delimited {
                    // The delimiter ends the frame being discarded.
                    self.discarding = false;
                }
                let result = Err(FrameError::Oversize { limit: N });
                self.counters.count::<M>(&result);
                return Some(result);
            }
            if !delimited {
                return None;
            }
            let was_discarding = core::mem::replace(&mut self.discarding, false);
            let len = core::mem::replace(&mut self.len, 0);
            if was_discarding || len == 0 {
                continue;
            }
            let outcome = self.decode_frame(len);
            if let Some(result) = &outcome {
                self.counters.count(result);
            }
            return outcome;
        }
    }

    /// Appends `chunk` (no delimiter in it) to the frame being received; true if that made
    /// the frame oversize (it is then discarded up to the next delimiter).
    fn append(&mut self, chunk: &[u8]) -> bool {
        if self.discarding || chunk.is_empty() {
            return false;
        }
        let end = self.len + chunk.len();
        match self.buf.get_mut(self.len..end) {
            Some(dst) => {
                dst.copy_from_slice(chunk);
                self.len = end;
                false
            }
            None => {
                self.discarding = true;
                self.len = 0;
                true
            }
        }
    }

    // Out of line: postcard's temporaries for the largest requests then live only while a
    // frame decodes, not under the handler the frame goes to.
    // In the Option that `next_frame` returns: the message is then written once, in the
    // caller's slot, not built in a Result and copied into an Option (a request is up to
    // 236 bytes).
    #[inline(never)]
    fn decode_frame<M: DeserializeOwned>(&mut self, len: usize) -> Option<Result<M, FrameError>> {
        Some(self.decode_message(len))
    }

    #[inline(always)]
    fn decode_message<M: DeserializeOwned>(&mut self, len: usize) -> Result<M, FrameError> {
        let encoded = self
            .buf
            .get_mut(..len)
            .ok_or(FrameError::Oversize { limit: N })?;
        let decoded = cobs_decode_in_place(encoded).ok_or(FrameError::Cobs { len })?;
        let (payload, crc_bytes) =
            decoded
                .split_last_chunk::<CRC_LEN>()
                .ok_or(FrameError::TooShort {
                    len: decoded.len(),
                    min: CRC_LEN,
                })?;
        let received = u32::from_le_bytes(*crc_bytes);
        let computed = CRC.checksum(payload);
        if computed != received {
            return Err(FrameError::Crc { computed, received });
        }
        let (message, rest) = postcard::take_from_bytes(payload).map_err(FrameError::Decode)?;
        if rest.is_empty() {
            Ok(message)
        } else {
            Err(FrameError::TrailingBytes { extra: rest.len() })
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Whether a frame is partly received (or being discarded).
    pub fn is_mid_frame(&self) -> bool {
        self.len > 0 || self.discarding
    }

    /// Drops any partial frame (the counters stay).
    pub fn reset(&mut self) {
        self.len = 0;
        self.discarding = false;
    }
}
