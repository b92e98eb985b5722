//! The host end of the link, as a bench or a PC drives the arm's controller: request ids,
//! retransmissions with the same id, tick numbers, framing, and the replies decoded.

use anyhow::Result;
use lynx_firmware::link::{Decoder, Envelope, MAX_FRAME_LEN, Reply, Request, encode};

/// The host side of the link: request ids, tick numbers, framing.
pub struct Host {
    next_id: u16,
    seq: u32,
    decoder: Decoder<MAX_FRAME_LEN>,
    outgoing: Vec<u8>,
    /// Ticks sent.
    pub ticks_sent: u64,
    /// Status replies received.
    pub statuses: u64,
}

impl Default for Host {
    fn default() -> Self {
        Host {
            next_id: 1,
            seq: 0,
            decoder: Decoder::new(),
            outgoing: Vec::new(),
            ticks_sent: 0,
            statuses: 0,
        }
    }
}

impl Host {
    fn push(&mut self, env: &Envelope) -> Result<()> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(env, &mut buf)
            .map_err(|e| anyhow::anyhow!("encoding {:?}: {e}", env.request.kind()))?;
        self.outgoing.extend_from_slice(&buf[..n]);
        Ok(())
    }

    /// Queues a request for the next period; returns its id.
    pub fn request(&mut self, request: Request) -> Result<u16> {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        self.push(&Envelope { id, request })?;
        Ok(id)
    }

    /// Queues a retransmission of request `id` (same id: the firmware answers it again
    /// without acting twice).
    pub fn resend(&mut self, id: u16, request: Request) -> Result<()> {
        self.push(&Envelope { id, request })
    }

    /// Queues the tick of the next period.
    pub fn tick(&mut self, feedback: Option<[f32; 5]>) -> Result<()> {
        self.seq += 1;
        self.ticks_sent += 1;
        self.push(&Envelope {
            id: 0,
            request: Request::Tick {
                seq: self.seq,
                feedback,
            },
        })
    }

    /// The bytes queued for the firmware.
    pub fn take(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.outgoing)
    }

    /// Decodes the firmware's bytes.
    pub fn replies(&mut self, bytes: &[u8]) -> Vec<Reply> {
        let mut out = Vec::new();
        self.decoder.push::<Reply>(bytes, |r| {
            if let Ok(r) = r {
                out.push(r);
            }
        });
        self.statuses += out.iter().filter(|r| matches!(r, Reply::Status(_))).count() as u64;
        out
    }

    /// Decodes bytes that are whole frames without touching this host's decoder or counts.
    pub fn replies_of(mut self, bytes: &[u8]) -> Vec<Reply> {
        self.replies(bytes)
    }

    /// Frames from the firmware that did not decode.
    pub fn link_errors(&self) -> u32 {
        self.decoder.counters().errors()
    }
}
