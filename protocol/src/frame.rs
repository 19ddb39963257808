//! MAVLink 2 framing: byte layout, checksum and signature trailer, and the
//! encoder that wraps a serialised payload into frame bytes in a caller's
//! buffer. Framing knows message ids, CRC_EXTRA bytes and payload bytes, not
//! the message catalogue: `messages` serialises a message and hands its
//! bytes to [`Encoder::encode_bytes`] (that is [`Encoder::encode`]).
//!
//! ```text
//! 0     STX 0xFD
//! 1     payload length L (1..=255)
//! 2     incompat flags (bit 0: signed)
//! 3     compat flags (0)
//! 4     sequence number
//! 5     system id of the sender
//! 6     component id of the sender
//! 7..10 message id, 24 bit little endian
//! 10..  payload: protocol version byte, then the postcard body
//! +2    CRC-16/MCRF4XX over bytes 1..10+L, then the CRC_EXTRA byte (LE)
//! +13   signature, if signed: link id, 48-bit timestamp (LE), 6-byte signature
//! ```

use crate::crc::Crc16;
use crate::sign::{signature, SigningKey, Timestamp};

/// Longest frame on the wire: 10 header + 255 payload + 2 CRC + 13 signature.
pub const MAX_FRAME_LEN: usize = 280;
/// Longest payload of a MAVLink 2 frame.
pub const MAX_PAYLOAD_LEN: usize = 255;

/// MAVLink 2 start byte.
pub const STX: u8 = 0xFD;
/// Bytes from the start byte to the end of the message id.
pub const HEADER_LEN: usize = 10;
/// Checksum bytes.
pub const CRC_LEN: usize = 2;
/// Signature trailer: link id (1), timestamp (6), signature (6).
pub const SIGNATURE_LEN: usize = 13;
/// Incompat flag of a signed frame.
pub const INCOMPAT_SIGNED: u8 = 0x01;

const _: () = assert!(HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN + SIGNATURE_LEN == MAX_FRAME_LEN);

/// Length of a frame with a payload of `payload_len` bytes.
pub const fn frame_len(payload_len: usize, signed: bool) -> usize {
    HEADER_LEN + payload_len + CRC_LEN + if signed { SIGNATURE_LEN } else { 0 }
}

/// Why a frame could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The output buffer is too short; [`MAX_FRAME_LEN`] bytes always suffice.
    BufferTooSmall,
    /// A raw payload longer than 255 bytes.
    PayloadTooLong,
    /// The signing timestamp reached 2^48 − 1 ticks.
    TimestampExhausted,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            EncodeError::BufferTooSmall => "output buffer too small",
            EncodeError::PayloadTooLong => "payload longer than 255 bytes",
            EncodeError::TimestampExhausted => "signing timestamp exhausted",
        })
    }
}

impl core::error::Error for EncodeError {}

/// Addressing fields of a frame header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawHeader {
    /// Sequence number.
    pub seq: u8,
    /// Sender's system id.
    pub sysid: u8,
    /// Sender's component id.
    pub compid: u8,
    /// 24-bit message id.
    pub msg_id: u32,
}

/// Signing inputs of one frame.
#[derive(Debug, Clone, Copy)]
pub struct SignWith<'k> {
    /// Shared secret.
    pub key: &'k SigningKey,
    /// Link id of the sending interface.
    pub link_id: u8,
    /// Timestamp to put in the frame.
    pub timestamp: Timestamp,
}

/// Low-level: writes a frame around an arbitrary payload. Most callers use
/// [`Encoder`]; this exists for routers, tests and tools.
pub fn encode_raw(
    header: RawHeader,
    crc_extra: u8,
    payload: &[u8],
    sign: Option<SignWith<'_>>,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    if payload.len() > MAX_PAYLOAD_LEN {
        return Err(EncodeError::PayloadTooLong);
    }
    let total = frame_len(payload.len(), sign.is_some());
    let out = out.get_mut(..total).ok_or(EncodeError::BufferTooSmall)?;
    let id = header.msg_id.to_le_bytes();
    out[..HEADER_LEN].copy_from_slice(&[
        STX,
        payload.len() as u8,
        if sign.is_some() { INCOMPAT_SIGNED } else { 0 },
        0,
        header.seq,
        header.sysid,
        header.compid,
        id[0],
        id[1],
        id[2],
    ]);
    let crc_at = HEADER_LEN + payload.len();
    out[HEADER_LEN..crc_at].copy_from_slice(payload);
    let crc = Crc16::new().update(&out[1..crc_at]).push(crc_extra).value();
    out[crc_at..crc_at + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    if let Some(s) = sign {
        let at = crc_at + CRC_LEN;
        out[at] = s.link_id;
        out[at + 1..at + 7].copy_from_slice(&s.timestamp.ticks().to_le_bytes()[..6]);
        let sig = signature(s.key, &out[..at + 7]);
        out[at + 7..at + 13].copy_from_slice(&sig);
    }
    Ok(total)
}

#[derive(Debug, Clone)]
struct Signing {
    key: SigningKey,
    link_id: u8,
    last: Option<u64>,
}

/// Writes messages as frames of one sender (system id, component id),
/// numbering them and, if configured, signing them.
#[derive(Debug, Clone)]
pub struct Encoder {
    sysid: u8,
    compid: u8,
    seq: u8,
    signing: Option<Signing>,
}

impl Encoder {
    /// An encoder of unsigned frames.
    pub const fn new(sysid: u8, compid: u8) -> Self {
        Encoder {
            sysid,
            compid,
            seq: 0,
            signing: None,
        }
    }

    /// An encoder that signs every frame with `key` on link `link_id`.
    pub const fn with_signing(sysid: u8, compid: u8, key: SigningKey, link_id: u8) -> Self {
        Encoder {
            sysid,
            compid,
            seq: 0,
            signing: Some(Signing {
                key,
                link_id,
                last: None,
            }),
        }
    }

    /// Sequence number the next frame will carry.
    pub const fn next_seq(&self) -> u8 {
        self.seq
    }

    /// Sets the next sequence number.
    pub fn set_seq(&mut self, seq: u8) {
        self.seq = seq;
    }

    /// Whether frames are signed.
    pub const fn is_signing(&self) -> bool {
        self.signing.is_some()
    }

    /// Writes one frame of message id `msg_id` around `payload` (already
    /// serialised; `crc_extra` is its message's CRC_EXTRA) into `out` and
    /// returns its length (at most [`MAX_FRAME_LEN`]). When signing, the
    /// frame's timestamp is `now`, or one tick after the previous frame's if
    /// `now` is not later (timestamps of a link must strictly increase);
    /// unsigned encoders ignore `now`. Typed messages go through
    /// [`Encoder::encode`], which serialises them and calls this.
    pub fn encode_bytes(
        &mut self,
        msg_id: u32,
        crc_extra: u8,
        payload: &[u8],
        now: Timestamp,
        out: &mut [u8],
    ) -> Result<usize, EncodeError> {
        let header = RawHeader {
            seq: self.seq,
            sysid: self.sysid,
            compid: self.compid,
            msg_id,
        };
        let extra = crc_extra;
        let written = match &mut self.signing {
            None => encode_raw(header, extra, payload, None, out)?,
            Some(s) => {
                let ts = match s.last {
                    Some(last) if now.ticks() <= last => {
                        if last >= Timestamp::MAX_TICKS {
                            return Err(EncodeError::TimestampExhausted);
                        }
                        last + 1
                    }
                    _ => now.ticks(),
                };
                let sign = SignWith {
                    key: &s.key,
                    link_id: s.link_id,
                    timestamp: Timestamp::from_ticks(ts),
                };
                let n = encode_raw(header, extra, payload, Some(sign), out)?;
                s.last = Some(ts);
                n
            }
        };
        self.seq = self.seq.wrapping_add(1);
        Ok(written)
    }
}
