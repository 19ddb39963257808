//! MAVLink 2 message signing: keys, timestamps, the 48-bit truncated
//! SHA-256 signature, and the replay guard of a receiver.
//!
//! The signature of a frame is the first 6 bytes of
//! `SHA-256(key ‖ header ‖ payload ‖ CRC ‖ link id ‖ timestamp)`, exactly as
//! in MAVLink 2, where "header" is the 10 bytes from the start byte on.
//! Keys and time are always handed in by the caller: nothing here reads a
//! clock or holds a compiled-in secret.

use sha2::{Digest, Sha256};

/// A 32-byte shared secret. Its `Debug` output never shows the bytes.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl SigningKey {
    /// Wraps secret bytes read from configuration.
    pub const fn new(bytes: [u8; 32]) -> Self {
        SigningKey(bytes)
    }

    /// The secret bytes (to store them back into configuration).
    pub const fn as_bytes(&self) -> &[u8; 32] {
        &self.0
    }
}

impl core::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("SigningKey(<redacted>)")
    }
}

/// A MAVLink signing timestamp: 48 bits of 10 µs ticks since
/// 2015-01-01T00:00:00Z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Timestamp(u64);

/// Unix time (s) of the MAVLink signing epoch, 2015-01-01T00:00:00Z.
pub const SIGNING_EPOCH_UNIX_SECS: u64 = 1_420_070_400;

impl Timestamp {
    /// Largest representable tick count (2^48 − 1, about 89 years).
    pub const MAX_TICKS: u64 = (1 << 48) - 1;

    /// From 10 µs ticks since the epoch (saturating at [`Self::MAX_TICKS`]).
    pub const fn from_ticks(ticks: u64) -> Self {
        if ticks > Self::MAX_TICKS {
            Timestamp(Self::MAX_TICKS)
        } else {
            Timestamp(ticks)
        }
    }

    /// From microseconds since the Unix epoch (saturating).
    pub const fn from_unix_micros(micros: u64) -> Self {
        Self::from_ticks(micros.saturating_sub(SIGNING_EPOCH_UNIX_SECS * 1_000_000) / 10)
    }

    /// 10 µs ticks since the epoch.
    pub const fn ticks(self) -> u64 {
        self.0
    }

    /// The system clock (host builds only).
    #[cfg(feature = "std")]
    pub fn now() -> Self {
        let since = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Self::from_unix_micros(u64::try_from(since.as_micros()).unwrap_or(u64::MAX))
    }
}

/// Why the replay guard refused a correctly signed frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplayError {
    /// Timestamp not newer than the last accepted of its stream, or too old
    /// for a new stream.
    Replay {
        /// Message id in the header.
        msg_id: u32,
    },
    /// From a new stream while every stream slot is taken.
    StreamTableFull,
}

impl core::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ReplayError::Replay { msg_id } => {
                write!(f, "replayed or stale timestamp (msg {msg_id:#08x})")
            }
            ReplayError::StreamTableFull => f.write_str("signed-stream table full"),
        }
    }
}

impl core::error::Error for ReplayError {}

/// Frames from a stream not seen before are accepted only if their timestamp
/// is at most this far (60 s, MAVLink's rule) behind the receiver's clock.
pub const NEW_STREAM_WINDOW_TICKS: u64 = 6_000_000;

/// Number of `(sysid, compid, link id)` streams whose last timestamp a
/// receiver remembers: two links per drone.
pub const MAX_SIGNED_STREAMS: usize = 2 * crate::capacity::MAX_DRONES;

/// The 6-byte signature over `signed` (frame bytes from the start byte up to
/// and including the timestamp).
pub(crate) fn signature(key: &SigningKey, signed: &[u8]) -> [u8; 6] {
    let digest = Sha256::new()
        .chain_update(key.0)
        .chain_update(signed)
        .finalize();
    let mut out = [0u8; 6];
    out.copy_from_slice(&digest[..6]);
    out
}

/// Comparison whose time does not depend on where the inputs differ.
pub(crate) fn ct_eq(a: &[u8; 6], b: &[u8]) -> bool {
    if b.len() != 6 {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[derive(Debug, Clone, Copy)]
struct Stream {
    sysid: u8,
    compid: u8,
    link_id: u8,
    last: u64,
}

/// Last accepted timestamp per stream, in fixed storage.
///
/// A stream occupies a slot only once one of its frames has been accepted,
/// which requires the key, so only key holders can fill the table. When it is
/// full, frames of further streams are rejected with
/// [`ReplayError::StreamTableFull`], which the decoder reports as
/// `DecodeError::StreamTableFull` (never by evicting a stream, which would
/// reopen it to replay); [`ReplayGuard::forget_all`] empties it.
#[derive(Debug, Clone)]
pub struct ReplayGuard {
    streams: [Option<Stream>; MAX_SIGNED_STREAMS],
    clock: u64,
    /// No frame at or below this is accepted ([`ReplayGuard::set_floor`]).
    floor: u64,
}

/// Where an accepted timestamp will be recorded.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Admit {
    slot: usize,
    new: bool,
}

impl ReplayGuard {
    /// An empty table with the clock at the epoch.
    pub const fn new() -> Self {
        ReplayGuard {
            streams: [None; MAX_SIGNED_STREAMS],
            clock: 0,
            floor: 0,
        }
    }

    /// Advances the receiver's notion of now (never moves it back). Without
    /// it, the clock is the newest timestamp accepted so far, so after a
    /// restart a receiver accepts old frames of any stream; give it a real
    /// clock (GPS or ground time) where one exists.
    pub fn set_time(&mut self, now: Timestamp) {
        self.clock = self.clock.max(now.0);
    }

    /// Refuses every frame stamped at or before `floor`, of any stream,
    /// whatever the clock says (never moves back). A receiver that restarts
    /// sets it to a timestamp it saved, before the restart, to be ahead of
    /// everything it had accepted: the 60 s window of
    /// [`NEW_STREAM_WINDOW_TICKS`] does not reopen to a recorded session.
    pub fn set_floor(&mut self, floor: Timestamp) {
        self.floor = self.floor.max(floor.0);
    }

    /// The floor of [`ReplayGuard::set_floor`] (0: none).
    pub fn floor(&self) -> Timestamp {
        Timestamp(self.floor)
    }

    /// The receiver's clock: the newest of `set_time` and accepted timestamps.
    pub fn clock(&self) -> Timestamp {
        Timestamp(self.clock)
    }

    /// Forgets every stream (the clock is kept).
    pub fn forget_all(&mut self) {
        self.streams = [None; MAX_SIGNED_STREAMS];
    }

    /// Last accepted timestamp of a stream.
    pub fn last_timestamp(&self, sysid: u8, compid: u8, link_id: u8) -> Option<Timestamp> {
        self.find(sysid, compid, link_id)
            .map(|i| Timestamp(self.streams[i].map_or(0, |s| s.last)))
    }

    fn find(&self, sysid: u8, compid: u8, link_id: u8) -> Option<usize> {
        self.streams.iter().position(|s| {
            matches!(s, Some(s) if s.sysid == sysid && s.compid == compid && s.link_id == link_id)
        })
    }

    /// Whether a frame with this timestamp may be accepted; does not record it.
    pub(crate) fn check(
        &self,
        sysid: u8,
        compid: u8,
        link_id: u8,
        ts: u64,
        msg_id: u32,
    ) -> Result<Admit, ReplayError> {
        if ts <= self.floor {
            return Err(ReplayError::Replay { msg_id });
        }
        match self.find(sysid, compid, link_id) {
            Some(slot) => {
                let last = self.streams[slot].map_or(0, |s| s.last);
                if ts > last {
                    Ok(Admit { slot, new: false })
                } else {
                    Err(ReplayError::Replay { msg_id })
                }
            }
            None => {
                if ts.saturating_add(NEW_STREAM_WINDOW_TICKS) < self.clock {
                    return Err(ReplayError::Replay { msg_id });
                }
                match self.streams.iter().position(Option::is_none) {
                    Some(slot) => Ok(Admit { slot, new: true }),
                    None => Err(ReplayError::StreamTableFull),
                }
            }
        }
    }

    /// Records an accepted timestamp at the slot `check` chose.
    pub(crate) fn commit(&mut self, admit: Admit, sysid: u8, compid: u8, link_id: u8, ts: u64) {
        let entry = &mut self.streams[admit.slot];
        if admit.new || entry.is_none() {
            *entry = Some(Stream {
                sysid,
                compid,
                link_id,
                last: ts,
            });
        } else if let Some(s) = entry {
            s.last = ts;
        }
        self.clock = self.clock.max(ts);
    }
}

impl Default for ReplayGuard {
    fn default() -> Self {
        Self::new()
    }
}
