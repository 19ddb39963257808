//! Bytes ↔ messages for one radio endpoint: the protocol's streaming
//! [`Decoder`] and [`Encoder`] (signed when a key is configured) with
//! counters. Transport-agnostic: the caller moves the bytes (UDP in the host
//! build, a simulated network in SITL, a UART on a microcontroller).

use protocol::{
    DecodeError, Decoder, EncodeError, Encoder, Frame, Message, SigningKey, Timestamp,
    MAX_FRAME_LEN,
};

use crate::mavlink_out::MAV_COMP_ID_ONBOARD_COMPUTER;

/// Byte and frame counters of a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStats {
    /// Bytes fed in.
    pub bytes_in: u64,
    /// Frames accepted.
    pub frames_in: u32,
    /// Candidates rejected (bad CRC, signature, replay, ...).
    pub rejected_in: u32,
    /// Bytes written.
    pub bytes_out: u64,
    /// Frames written.
    pub frames_out: u32,
}

impl LinkStats {
    /// All counters 0, usable in a `const`.
    pub const ZERO: LinkStats = LinkStats {
        bytes_in: 0,
        frames_in: 0,
        rejected_in: 0,
        bytes_out: 0,
        frames_out: 0,
    };
}

/// One endpoint's framing state.
#[derive(Debug, Clone)]
pub struct Link {
    encoder: Encoder,
    decoder: Decoder,
    stats: LinkStats,
    last_error: Option<DecodeError>,
}

impl Link {
    /// A link for system id `sysid`; with a key every frame sent is signed
    /// and only frames signed with it are accepted.
    pub fn new(sysid: u8, key: Option<SigningKey>) -> Self {
        let (encoder, decoder) = match key {
            Some(k) => (
                Encoder::with_signing(sysid, MAV_COMP_ID_ONBOARD_COMPUTER, k.clone(), 0),
                Decoder::with_key(k),
            ),
            None => (
                Encoder::new(sysid, MAV_COMP_ID_ONBOARD_COMPUTER),
                Decoder::new(),
            ),
        };
        Link {
            encoder,
            decoder,
            stats: LinkStats::ZERO,
            last_error: None,
        }
    }

    /// [`Link::new`] with a key, in a `const` (a static link).
    pub const fn signed(sysid: u8, key: SigningKey) -> Self {
        Link {
            encoder: Encoder::with_signing(
                sysid,
                MAV_COMP_ID_ONBOARD_COMPUTER,
                SigningKey::new(*key.as_bytes()),
                0,
            ),
            decoder: Decoder::with_key(key),
            stats: LinkStats::ZERO,
            last_error: None,
        }
    }

    /// Counters.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The last rejection seen.
    pub fn last_error(&self) -> Option<DecodeError> {
        self.last_error
    }

    /// Advances the replay guard's clock.
    pub fn set_time(&mut self, now: Timestamp) {
        self.decoder.set_time(now);
    }

    /// Refuses every signed frame stamped at or before `floor`
    /// (`protocol::sign::ReplayGuard::set_floor`); no-op on an unsigned link.
    pub fn set_replay_floor(&mut self, floor: Timestamp) {
        if let Some(g) = self.decoder.replay_guard_mut() {
            g.set_floor(floor);
        }
    }

    /// The replay guard's clock: the newest of `set_time` and every
    /// accepted timestamp (`None` on an unsigned link).
    pub fn replay_clock(&self) -> Option<Timestamp> {
        self.decoder.replay_guard().map(|g| g.clock())
    }

    /// Feeds received bytes; calls `on_frame` for every accepted frame.
    pub fn receive(&mut self, bytes: &[u8], mut on_frame: impl FnMut(Frame)) {
        // Radio-driven counters saturate.
        let len = u64::try_from(bytes.len()).unwrap_or(u64::MAX);
        self.stats.bytes_in = self.stats.bytes_in.saturating_add(len);
        for event in self.decoder.feed(bytes) {
            match event {
                Ok(frame) => {
                    self.stats.frames_in = self.stats.frames_in.saturating_add(1);
                    on_frame(frame);
                }
                Err(e) => {
                    self.stats.rejected_in = self.stats.rejected_in.saturating_add(1);
                    self.last_error = Some(e);
                }
            }
        }
    }

    /// Writes `msg` as one frame into `out`; `now` stamps signed frames.
    pub fn encode(
        &mut self,
        msg: &Message,
        now: Timestamp,
        out: &mut [u8; MAX_FRAME_LEN],
    ) -> Result<usize, EncodeError> {
        let n = self.encoder.encode(msg, now, out)?;
        self.stats.frames_out += 1;
        self.stats.bytes_out += n as u64;
        Ok(n)
    }
}
