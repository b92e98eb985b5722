//! The host link: the messages between host and firmware ([`message`]) and their framing
//! on a byte stream ([`frame`]).
//!
//! A frame is `COBS(postcard(message) ++ CRC-32C(le)) ++ 0x00`. The host sends
//! [`Envelope`]s (a [`Request`] with an id) and decodes [`Reply`]s; the firmware the other
//! way round; both with the same [`encode`] and [`Decoder`]. See [`message`] for the
//! acknowledgement contract.

pub mod frame;
pub mod message;

pub use frame::{Counters, Decoder, EncodeError, FrameError, encode, max_frame_len};
pub use message::*;

/// Largest frame the host sends (bytes, delimiter included).
pub const MAX_REQUEST_FRAME_LEN: usize = max_frame_len(MAX_REQUEST_LEN);
/// Largest frame the firmware sends (bytes, delimiter included).
pub const MAX_REPLY_FRAME_LEN: usize = max_frame_len(MAX_REPLY_LEN);
/// Largest frame in either direction (bytes, delimiter included): size encode buffers and
/// [`Decoder`]s with it.
pub const MAX_FRAME_LEN: usize = if MAX_REQUEST_FRAME_LEN > MAX_REPLY_FRAME_LEN {
    MAX_REQUEST_FRAME_LEN
} else {
    MAX_REPLY_FRAME_LEN
};

#[cfg(test)]
mod tests;
