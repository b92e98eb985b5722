//! SSC-32U commands encoded into a caller's buffer, all or nothing.

use core::fmt;

use super::*;

/// Which channels a limp (`P0`) command turns off.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limp<'a> {
    /// One channel.
    Channel(Channel),
    /// These channels (not empty, no repeats).
    Channels(&'a [Channel]),
    /// All 32 channels: `#0P0#1P0...#31P0\r`, 151 bytes.
    All,
}

/// An SSC-32U command, encoded by [`Command::encode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command<'a> {
    /// A group move `#<ch>P<pw>[S<spd>]...[T<ms>]\r`: the channels start and end together.
    Move {
        /// The channels (not empty, no repeats).
        moves: &'a [ChannelMove],
        /// Group move time (ms), if any.
        time_ms: Option<u16>,
    },
    /// `STOP <ch>\r`: the channel halts where it is.
    Stop(Channel),
    /// `#<ch>P0...\r`: pulses off, the servos go limp.
    Limp(Limp<'a>),
    /// `Q\r`: the board answers `.` when no move runs, `+` while one does.
    QueryMoving,
    /// `QP<ch>\r`: the board answers one byte, the channel's pulse / 10.
    QueryPulse(Channel),
}

/// Why a command was not encoded (nothing was written).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The buffer is too small for the whole command.
    BufferFull {
        /// Bytes the command needs.
        needed: usize,
        /// Bytes the buffer had free.
        capacity: usize,
    },
    /// A group move or limp with no channel.
    EmptyGroup,
    /// A channel appears twice in one group.
    DuplicateChannel {
        /// The repeated channel.
        channel: u8,
    },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EncodeError::BufferFull { needed, capacity } => write!(
                f,
                "SSC-32 command needs {needed} bytes, the buffer has {capacity} free"
            ),
            EncodeError::EmptyGroup => {
                write!(f, "SSC-32 group command has no channel (needs 1..=32)")
            }
            EncodeError::DuplicateChannel { channel } => write!(
                f,
                "SSC-32 group command names channel {channel} twice (at most once)"
            ),
        }
    }
}

impl core::error::Error for EncodeError {}

/// Where encoded bytes go: a counter (first pass) or a buffer (second pass).
trait Sink {
    /// A few literal bytes.
    fn put(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.byte(b);
        }
    }

    /// One byte.
    fn byte(&mut self, b: u8);

    /// `n` in decimal, without leading zeros.
    fn num(&mut self, n: u16);
}

/// Decimal digits of `n` (at least one).
const fn digits(n: u16) -> usize {
    match n {
        0..=9 => 1,
        10..=99 => 2,
        100..=999 => 3,
        1000..=9999 => 4,
        _ => 5,
    }
}

/// Writes `n` in decimal into all of `out`, which holds exactly [`digits`]`(n)` bytes.
fn write_digits(out: &mut [u8], n: u16) {
    let mut n = n;
    for d in out.iter_mut().rev() {
        *d = b'0' + (n % 10) as u8;
        n /= 10;
    }
}

struct Counter(usize);

impl Sink for Counter {
    fn put(&mut self, bytes: &[u8]) {
        self.0 += bytes.len();
    }

    fn byte(&mut self, _: u8) {
        self.0 += 1;
    }

    fn num(&mut self, n: u16) {
        self.0 += digits(n);
    }
}

struct SliceSink<'b> {
    buf: &'b mut [u8],
    at: usize,
    overflow: bool,
}

impl Sink for SliceSink<'_> {
    fn byte(&mut self, b: u8) {
        match self.buf.get_mut(self.at) {
            Some(slot) => {
                *slot = b;
                self.at += 1;
            }
            None => self.overflow = true,
        }
    }

    fn num(&mut self, n: u16) {
        let end = self.at + digits(n);
        match self.buf.get_mut(self.at..end) {
            Some(out) => {
                write_digits(out, n);
                self.at = end;
            }
            None => self.overflow = true,
        }
    }
}

struct VecSink<'v, const N: usize> {
    vec: &'v mut heapless::Vec<u8, N>,
    overflow: bool,
}

impl<const N: usize> Sink for VecSink<'_, N> {
    fn byte(&mut self, b: u8) {
        if self.vec.push(b).is_err() {
            self.overflow = true;
        }
    }

    fn num(&mut self, n: u16) {
        let mut text = [0u8; 5];
        let len = digits(n);
        let (_, out) = text.split_at_mut(5 - len);
        write_digits(out, n);
        self.put(out);
    }
}

fn no_repeats<I: Iterator<Item = Channel> + Clone>(channels: I) -> Result<(), EncodeError> {
    // One bit per channel: channel numbers are below 32 by construction.
    let mut seen = 0u32;
    for c in channels {
        let bit = 1u32 << (c.0 % CHANNELS);
        if seen & bit != 0 {
            return Err(EncodeError::DuplicateChannel { channel: c.0 });
        }
        seen |= bit;
    }
    Ok(())
}

impl Command<'_> {
    fn check(&self) -> Result<(), EncodeError> {
        match *self {
            Command::Move { moves, .. } => {
                if moves.is_empty() {
                    return Err(EncodeError::EmptyGroup);
                }
                no_repeats(moves.iter().map(|m| m.pulse.channel))
            }
            Command::Limp(Limp::Channels(chs)) => {
                if chs.is_empty() {
                    return Err(EncodeError::EmptyGroup);
                }
                no_repeats(chs.iter().copied())
            }
            _ => Ok(()),
        }
    }

    fn write<S: Sink>(&self, s: &mut S) {
        match *self {
            Command::Move { moves, time_ms } => {
                for m in moves {
                    s.byte(b'#');
                    s.num(u16::from(m.pulse.channel.0));
                    s.byte(b'P');
                    s.num(m.pulse.us);
                    if let Some(spd) = m.speed {
                        s.byte(b'S');
                        s.num(spd.us_per_s());
                    }
                }
                if let Some(t) = time_ms {
                    s.byte(b'T');
                    s.num(t);
                }
            }
            Command::Stop(ch) => {
                s.put(b"STOP ");
                s.num(u16::from(ch.0));
            }
            Command::Limp(Limp::Channel(ch)) => limp(s, core::iter::once(ch)),
            Command::Limp(Limp::Channels(chs)) => limp(s, chs.iter().copied()),
            Command::Limp(Limp::All) => limp(s, (0..CHANNELS).map(Channel)),
            Command::QueryMoving => s.byte(b'Q'),
            Command::QueryPulse(ch) => {
                s.put(b"QP");
                s.num(u16::from(ch.0));
            }
        }
        s.byte(b'\r');
    }

    /// A bound on [`Command::encoded_len`] from the command's shape alone: every number at
    /// its widest.
    pub(super) fn max_len(&self) -> usize {
        // "#31P2500S65535" per channel, "T65535", "\r"; "#31P0" per limp channel.
        match *self {
            Command::Move { moves, .. } => moves.len() * 14 + 7,
            Command::Stop(_) => 8,
            Command::Limp(Limp::Channel(_)) => 6,
            Command::Limp(Limp::Channels(chs)) => chs.len() * 5 + 1,
            Command::Limp(Limp::All) => usize::from(CHANNELS) * 5 + 1,
            Command::QueryMoving => 2,
            Command::QueryPulse(_) => 5,
        }
    }

    /// The number of bytes the command takes on the wire (its `\r` included).
    pub fn encoded_len(&self) -> Result<usize, EncodeError> {
        self.check()?;
        Ok(self.counted())
    }

    /// [`Command::encoded_len`] of a checked command.
    fn counted(&self) -> usize {
        let mut c = Counter(0);
        self.write(&mut c);
        c.0
    }

    /// Writes the command at the start of `out` and returns its length; on error nothing
    /// of `out` is changed.
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        self.check()?;
        // Counted first only when the longest form of the command might not fit: one
        // writing pass either way, so the writer is compiled once, into this function.
        if out.len() < self.max_len() {
            let needed = self.counted();
            if needed > out.len() {
                return Err(EncodeError::BufferFull {
                    needed,
                    capacity: out.len(),
                });
            }
        }
        let mut s = SliceSink {
            buf: out,
            at: 0,
            overflow: false,
        };
        self.write(&mut s);
        if s.overflow {
            // Unreachable after the length check; reported rather than assumed.
            return Err(EncodeError::BufferFull {
                needed: self.counted(),
                capacity: s.buf.len(),
            });
        }
        Ok(s.at)
    }

    /// Appends the command to `out` and returns its length; on error `out` is unchanged.
    pub fn append_to<const N: usize>(
        &self,
        out: &mut heapless::Vec<u8, N>,
    ) -> Result<usize, EncodeError> {
        let needed = self.encoded_len()?;
        let free = N - out.len();
        if needed > free {
            return Err(EncodeError::BufferFull {
                needed,
                capacity: free,
            });
        }
        let start = out.len();
        let mut s = VecSink {
            vec: out,
            overflow: false,
        };
        self.write(&mut s);
        if s.overflow {
            // Unreachable after the capacity check; undone rather than assumed.
            s.vec.truncate(start);
            return Err(EncodeError::BufferFull {
                needed,
                capacity: free,
            });
        }
        Ok(needed)
    }
}

fn limp<S: Sink, I: Iterator<Item = Channel>>(s: &mut S, channels: I) {
    for ch in channels {
        s.byte(b'#');
        s.num(u16::from(ch.0));
        s.put(b"P0");
    }
}
