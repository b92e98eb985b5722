//! The versions a [`Request::Hello`] and its [`Reply::Hello`] exchange.

#[cfg(doc)]
use super::{NackReason, Reply, Request};

/// Version of this protocol. The firmware refuses a [`Request::Hello`] of another version
/// ([`NackReason::ProtocolMismatch`]); bump it with any change of the wire format.
pub const PROTOCOL_VERSION: u16 = 4;

/// Version of the firmware (major, minor, patch), from the package version.
pub const FIRMWARE_VERSION: [u8; 3] = [
    parse_u8(env!("CARGO_PKG_VERSION_MAJOR")),
    parse_u8(env!("CARGO_PKG_VERSION_MINOR")),
    parse_u8(env!("CARGO_PKG_VERSION_PATCH")),
];

/// Decimal digits to `u8`, at compile time (saturating, so a bad version cannot panic).
const fn parse_u8(s: &str) -> u8 {
    let mut rest = s.as_bytes();
    let mut value: u8 = 0;
    while let [digit, tail @ ..] = rest {
        value = value
            .saturating_mul(10)
            .saturating_add(digit.saturating_sub(b'0'));
        rest = tail;
    }
    value
}
