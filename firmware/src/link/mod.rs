//! The host link: the messages between host and firmware, as plain data, and their framing
//! on a byte stream ([`frame`]).
//!
//! A frame is `COBS(postcard(message) ++ CRC-32C(le)) ++ 0x00`. The host sends
//! [`Envelope`]s (a [`Request`] with an id, [`request`]) and decodes [`Reply`]s
//! ([`reply`]); the firmware the other way round; both with the same [`encode`] and
//! [`Decoder`]. A refused field is reported in the words of [`field`].
//!
//! Everything is SI (m, rad, s) and `f32` on the wire whatever scalar the firmware computes
//! in; frames are those of [`crate::motion`] (frame 0, the base). Every container is a
//! `heapless` one, so every message has a known largest size ([`MAX_REQUEST_LEN`],
//! [`MAX_REPLY_LEN`], checked by tests against worst-case values).
//!
//! # The acknowledgement contract ("nothing acknowledged is lost")
//!
//! - Every [`Envelope`] except a [`Request::Tick`] is answered by exactly one [`Reply::Ack`]
//!   or [`Reply::Nack`] naming its `id`. A `Tick` is answered by a [`Reply::Status`] whose
//!   `seq` echoes the tick's. A [`Request::Query`] is answered by its [`Reply::Ack`] and then
//!   the reply of the kind asked.
//! - An acknowledged request whose effect comes later (a [`Request::Load`], whose motion runs
//!   after a [`Request::Start`]; a [`Request::Home`]) is later answered by exactly one
//!   [`Reply::Executed`] or [`Reply::NotExecuted`] (with the reason: preempted by a `Stop`,
//!   replaced by another `Load`, a fault...). An acknowledged command is never silently dropped.
//! - The host retransmits an unanswered request with the *same* id; the firmware answers a
//!   repeat of the request it answered last with the same reply and does not act twice.
//! - A [`Request::EmergencyStop`] is always acknowledged, in every state. It freezes the
//!   servos where they are (the firmware commands the last measured or commanded position
//!   with no speed limit, then stops updating), rather than cutting pulses (`P0`): a limp
//!   shoulder under gravity drops the arm. [`Fault::EmergencyStop`] is latched until a
//!   [`Request::ClearFault`].

pub mod field;
pub mod frame;
pub mod reply;
pub mod request;
mod size_bounds;
mod version;

pub use field::*;
pub use frame::{Counters, Decoder, EncodeError, FrameError, encode, max_frame_len};
pub use reply::*;
pub use request::*;
pub use size_bounds::{MAX_REPLY_LEN, MAX_REQUEST_LEN};
pub use version::{FIRMWARE_VERSION, PROTOCOL_VERSION};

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
