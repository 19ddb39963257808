//! The ground's radio, without I/O: the station's messages encoded into
//! signed frames for the driver to carry, and the bytes the driver heard
//! decoded and authenticated into (drone index, message) for the station.

use protocol::{Decoder, Encoder, Message, SigningKey, Timestamp, MAX_FRAME_LEN};

use super::{GroundStation, GROUND_COMPID, GROUND_SYSID};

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

    /// Polls the station with what was heard and hands every frame it sends
    /// to `send` (drone index, bytes), counting the uplink's.
    pub fn poll(
        &mut self,
        gs: &mut GroundStation,
        now: f64,
        stamp: Timestamp,
        mut send: impl FnMut(usize, &[u8]),
    ) {
        let mut out = Vec::new();
        let heard = std::mem::take(&mut self.heard);
        gs.poll(now, heard.iter().map(|(k, m)| (*k, m)), &mut out);
        for (k, m) in out {
            let mut frame = [0u8; MAX_FRAME_LEN];
            if let Ok(n) = self.enc.encode(&m, stamp, &mut frame) {
                gs.count_sent(&m, n);
                send(k, &frame[..n]);
            }
        }
    }
}
