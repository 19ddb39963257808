//! The ground's radio, without I/O: the station's messages encoded into
//! signed frames for the driver to carry, and the bytes the driver heard
//! decoded and authenticated into (drone index, message) for the station.
//! The radio knows frames, not the station: the glue that polls the station
//! with what was heard ([`GroundRadio::poll`]) lives beside the station.

use protocol::{Decoder, EncodeError, Encoder, Message, SigningKey, Timestamp};

/// The ground's MAVLink system id.
pub const GROUND_SYSID: u8 = 255;
/// The ground's MAVLink component id (MAV_COMP_ID_MISSIONPLANNER).
pub const GROUND_COMPID: u8 = 190;

/// The ground's radio: signed frames out, authenticated frames in.
pub struct GroundRadio {
    enc: Encoder,
    dec: Decoder,
    heard: Vec<(usize, Message)>,
}

impl GroundRadio {
    /// A radio signing with `key` and accepting only frames signed with
    /// it; `None` sends and accepts unsigned frames (test benches only).
    pub fn new(key: Option<&SigningKey>) -> GroundRadio {
        let (enc, dec) = match key {
            Some(k) => (
                Encoder::with_signing(GROUND_SYSID, GROUND_COMPID, k.clone(), 0),
                Decoder::with_key(k.clone()),
            ),
            None => (Encoder::new(GROUND_SYSID, GROUND_COMPID), Decoder::new()),
        };
        GroundRadio {
            enc,
            dec,
            heard: Vec::new(),
        }
    }

    /// Decodes bytes heard at `stamp` and keeps each frame from drone k
    /// (system id k + 1 of `drones`) for the next [`GroundRadio::poll`].
    pub fn receive(&mut self, stamp: Timestamp, bytes: &[u8], drones: usize) {
        self.dec.set_time(stamp);
        for ev in self.dec.feed(bytes) {
            let Ok(frame) = ev else { continue };
            let k = usize::from(frame.sysid).wrapping_sub(1);
            if k < drones {
                self.heard.push((k, frame.message));
            }
        }
    }

    /// Takes what was heard since the last call, for the station
    /// ([`GroundRadio::poll`], beside the station in `station/mod.rs`).
    pub(super) fn take_heard(&mut self) -> Vec<(usize, Message)> {
        std::mem::take(&mut self.heard)
    }

    /// Writes `m` as one frame signed at `stamp` into `frame`.
    pub(super) fn encode(
        &mut self,
        m: &Message,
        stamp: Timestamp,
        frame: &mut [u8],
    ) -> Result<usize, EncodeError> {
        self.enc.encode(m, stamp, frame)
    }
}
