//! Where the firmware writes bytes ([`ByteSink`]), and a transmit buffer it encodes into in
//! place ([`TxBuffer`]).

use core::fmt;

/// Where the firmware writes bytes: the host port or the servo port.
pub trait ByteSink {
    /// Writes all of `bytes` or nothing.
    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), SinkFull>;

    /// Lets `fill` write up to `MAX` bytes at the sink's end and keeps the first `n` when it
    /// returns `Some(n)`. `None` means they did not fit (in the room `fill` was given, or
    /// in the sink): then nothing is written. `fill` must write every byte it keeps: what
    /// its slice holds before is unspecified.
    ///
    /// This default fills a zeroed buffer of `MAX` bytes and writes it with
    /// [`ByteSink::write_bytes`]; a sink whose room is memory hands that to `fill` instead,
    /// and the bytes are made where they go ([`TxBuffer`]).
    fn write_in_place<const MAX: usize>(
        &mut self,
        fill: impl FnOnce(&mut [u8]) -> Option<usize>,
    ) -> Result<(), SinkFull> {
        let mut buf = [0u8; MAX];
        let n = fill(&mut buf).ok_or(SinkFull)?;
        self.write_bytes(buf.get(..n).ok_or(SinkFull)?)
    }
}

/// A [`ByteSink`] had no room for the whole write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SinkFull;

impl fmt::Display for SinkFull {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("byte sink full: the write did not fit")
    }
}

impl core::error::Error for SinkFull {}

impl<const N: usize> ByteSink for heapless::Vec<u8, N> {
    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), SinkFull> {
        self.extend_from_slice(bytes).map_err(|_| SinkFull)
    }
}

/// A transmit buffer of `N` bytes that the firmware encodes its frames into where they go:
/// [`ByteSink::write_in_place`] hands `fill` the free room itself, so no frame is made on
/// the stack, zeroed first, and copied in (on a Cortex-M4F about 0.4k instructions a tick
/// for a Status and a group move). Its bytes are zeroed once, when it is made.
#[derive(Debug, Clone)]
pub struct TxBuffer<const N: usize> {
    bytes: [u8; N],
    len: usize,
}

impl<const N: usize> TxBuffer<N> {
    /// An empty buffer.
    pub const fn new() -> Self {
        TxBuffer {
            bytes: [0; N],
            len: 0,
        }
    }

    /// The bytes written since the last [`TxBuffer::clear`].
    pub fn as_slice(&self) -> &[u8] {
        self.bytes.get(..self.len).unwrap_or(&[])
    }

    /// The number of bytes written.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is written.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Forgets the bytes written (the room is not zeroed: writes need not have it so).
    pub fn clear(&mut self) {
        self.len = 0;
    }
}

impl<const N: usize> Default for TxBuffer<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> ByteSink for TxBuffer<N> {
    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), SinkFull> {
        let end = self.len + bytes.len();
        let room = self.bytes.get_mut(self.len..end).ok_or(SinkFull)?;
        room.copy_from_slice(bytes);
        self.len = end;
        Ok(())
    }

    fn write_in_place<const MAX: usize>(
        &mut self,
        fill: impl FnOnce(&mut [u8]) -> Option<usize>,
    ) -> Result<(), SinkFull> {
        let end = N.min(self.len + MAX);
        let room = self.bytes.get_mut(self.len..end).ok_or(SinkFull)?;
        let free = room.len();
        let n = fill(room).filter(|&n| n <= free).ok_or(SinkFull)?;
        self.len += n;
        Ok(())
    }
}
