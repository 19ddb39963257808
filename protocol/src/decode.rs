//! Streaming frame decoder: bytes in any chunking in, checked frames and
//! typed rejections out, in a fixed [`MAX_FRAME_LEN`] buffer.
//!
//! Contract: decoding never panics and never allocates; no input byte is
//! lost. Every rejected candidate is dropped by its start byte only, and the
//! search resumes at the byte after it, so a valid frame that begins inside a
//! rejected candidate (a corrupt length byte, a truncated frame) is still
//! found. A frame is accepted only after its CRC (with the message's
//! CRC_EXTRA), its signature and replay check (if a key is configured), its
//! protocol version, length and postcard body have all passed.

use crate::crc::Crc16;
use crate::frame::{frame_len, CRC_LEN, HEADER_LEN, INCOMPAT_SIGNED, MAX_FRAME_LEN, STX};
use crate::messages::{crc_extra, Message, MessageId, MSG_ID_BASE, MSG_ID_LAST, PROTOCOL_VERSION};
use crate::sign::{ct_eq, signature, ReplayError, ReplayGuard, SigningKey, Timestamp};

/// Why a candidate frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// Checksum wrong (corruption, or a foreign message with our id).
    BadCrc {
        /// Message id in the header.
        msg_id: u32,
    },
    /// Message id outside this protocol, or in its range but not known.
    UnknownMessage {
        /// Message id in the header.
        msg_id: u32,
    },
    /// Payload empty or longer than the message's maximum.
    LengthOutOfRange {
        /// Message id in the header.
        msg_id: u32,
        /// Payload length in the header.
        len: u8,
    },
    /// Incompat flags other than "signed" (MAVLink requires dropping those).
    UnsupportedFlags {
        /// The flags.
        incompat: u8,
    },
    /// CRC passed but the postcard body does not decode (or has trailing bytes).
    BadPayload {
        /// Message id in the header.
        msg_id: u32,
    },
    /// A well-formed frame of another protocol version.
    VersionMismatch {
        /// Message id in the header.
        msg_id: u32,
        /// The peer's protocol version.
        version: u8,
    },
    /// A key is configured and the frame is not signed.
    Unsigned {
        /// Message id in the header.
        msg_id: u32,
    },
    /// Signature does not match (tampered, or signed with another key).
    BadSignature {
        /// Message id in the header.
        msg_id: u32,
    },
    /// Timestamp not newer than the last accepted of its stream, or too old
    /// for a new stream.
    Replay {
        /// Message id in the header.
        msg_id: u32,
    },
    /// Correctly signed, but from a new stream while every stream slot is taken.
    StreamTableFull,
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            DecodeError::BadCrc { msg_id } => write!(f, "bad CRC (msg {msg_id:#08x})"),
            DecodeError::UnknownMessage { msg_id } => write!(f, "unknown message {msg_id:#08x}"),
            DecodeError::LengthOutOfRange { msg_id, len } => {
                write!(f, "payload length {len} out of range for msg {msg_id:#08x}")
            }
            DecodeError::UnsupportedFlags { incompat } => {
                write!(f, "unsupported incompat flags {incompat:#04x}")
            }
            DecodeError::BadPayload { msg_id } => {
                write!(f, "payload of msg {msg_id:#08x} does not decode")
            }
            DecodeError::VersionMismatch { msg_id, version } => {
                write!(f, "peer speaks protocol version {version} (we speak {PROTOCOL_VERSION}), msg {msg_id:#08x}")
            }
            DecodeError::Unsigned { msg_id } => {
                write!(f, "unsigned frame (msg {msg_id:#08x}) on a signed link")
            }
            DecodeError::BadSignature { msg_id } => write!(f, "bad signature (msg {msg_id:#08x})"),
            DecodeError::Replay { msg_id } => {
                write!(f, "replayed or stale timestamp (msg {msg_id:#08x})")
            }
            DecodeError::StreamTableFull => f.write_str("signed-stream table full"),
        }
    }
}

impl core::error::Error for DecodeError {}

impl From<ReplayError> for DecodeError {
    fn from(e: ReplayError) -> Self {
        match e {
            ReplayError::Replay { msg_id } => DecodeError::Replay { msg_id },
            ReplayError::StreamTableFull => DecodeError::StreamTableFull,
        }
    }
}

/// Signature trailer of a received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignatureInfo {
    /// Link id.
    pub link_id: u8,
    /// Timestamp.
    pub timestamp: Timestamp,
    /// True if the decoder holds a key and checked it; false if the decoder
    /// has no key (the signature was carried but not checked).
    pub verified: bool,
}

/// An accepted frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Sequence number.
    pub seq: u8,
    /// Sender's system id.
    pub sysid: u8,
    /// Sender's component id.
    pub compid: u8,
    /// Present if the frame was signed.
    pub signature: Option<SignatureInfo>,
    /// The message.
    pub message: Message,
}

#[derive(Debug, Clone)]
struct Auth {
    key: SigningKey,
    guard: ReplayGuard,
}

/// The streaming decoder. See the module documentation for its contract.
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; MAX_FRAME_LEN],
    /// `buf[..len]` holds bytes not yet decided on; between calls it is
    /// either empty or an incomplete candidate starting with STX, or (after
    /// an event) at most `MAX_FRAME_LEN - 1` bytes.
    len: usize,
    auth: Option<Auth>,
}

// Internal and short-lived; boxing is not available without a heap.
#[allow(clippy::large_enum_variant)]
enum Step {
    /// At least this many more bytes are needed (≥ 1, never past the buffer).
    Need(usize),
    Event(Result<Frame, DecodeError>),
}

impl Decoder {
    /// A decoder without a key: it accepts unsigned frames, and signed ones
    /// with their signature unchecked.
    pub const fn new() -> Self {
        Decoder {
            buf: [0; MAX_FRAME_LEN],
            len: 0,
            auth: None,
        }
    }

    /// A decoder that accepts only frames signed with `key`, each newer than
    /// the last accepted of its `(sysid, compid, link id)` stream.
    pub const fn with_key(key: SigningKey) -> Self {
        Decoder {
            buf: [0; MAX_FRAME_LEN],
            len: 0,
            auth: Some(Auth {
                key,
                guard: ReplayGuard::new(),
            }),
        }
    }

    /// Advances the replay guard's clock (see [`ReplayGuard::set_time`]); no
    /// effect without a key.
    pub fn set_time(&mut self, now: Timestamp) {
        if let Some(a) = &mut self.auth {
            a.guard.set_time(now);
        }
    }

    /// The replay guard, if a key is configured.
    pub fn replay_guard(&self) -> Option<&ReplayGuard> {
        self.auth.as_ref().map(|a| &a.guard)
    }

    /// Mutable access to the replay guard, if a key is configured.
    pub fn replay_guard_mut(&mut self) -> Option<&mut ReplayGuard> {
        self.auth.as_mut().map(|a| &mut a.guard)
    }

    /// Drops buffered bytes (the replay state is kept).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Number of bytes buffered, waiting for the rest of a candidate.
    pub fn buffered(&self) -> usize {
        self.len
    }

    /// Takes one byte. Returns the first event it completes. When that
    /// event is a rejection, more frames may already be complete in the
    /// buffer: call [`poll`](Self::poll) until it returns `None` (or they come
    /// out of later `push` calls; no byte is lost either way).
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, DecodeError>> {
        if self.len == 0 && byte != STX {
            return None;
        }
        if self.len >= MAX_FRAME_LEN {
            // Unreachable by the buffer invariant; keeps indexing in bounds.
            self.discard(1);
        }
        self.buf[self.len] = byte;
        self.len += 1;
        self.poll()
    }

    /// Next event from bytes already buffered, without new input.
    pub fn poll(&mut self) -> Option<Result<Frame, DecodeError>> {
        match self.step() {
            Step::Event(e) => Some(e),
            Step::Need(_) => None,
        }
    }

    /// Feeds a slice; the returned iterator yields every event it completes.
    /// Input not consumed when the iterator is dropped early is lost unless
    /// taken back with [`Frames::remaining`].
    pub fn feed<'d, 'i>(&'d mut self, input: &'i [u8]) -> Frames<'d, 'i> {
        Frames {
            decoder: self,
            input,
        }
    }

    fn discard(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    fn step(&mut self) -> Step {
        loop {
            if self.len == 0 {
                return Step::Need(1);
            }
            if self.buf[0] != STX {
                match self.buf[1..self.len].iter().position(|&b| b == STX) {
                    Some(p) => self.discard(p + 1),
                    None => self.len = 0,
                }
                continue;
            }
            if self.len < HEADER_LEN {
                return Step::Need(HEADER_LEN - self.len);
            }
            let total = match check_header(&self.buf) {
                Ok(total) => total,
                Err(e) => {
                    self.discard(1);
                    return Step::Event(Err(e));
                }
            };
            if self.len < total {
                return Step::Need(total - self.len);
            }
            let result = self.evaluate(total);
            self.discard(if result.is_ok() { total } else { 1 });
            return Step::Event(result);
        }
    }

    /// Checks a complete candidate in `buf[..total]`.
    fn evaluate(&mut self, total: usize) -> Result<Frame, DecodeError> {
        let f = &self.buf[..total];
        let plen = usize::from(f[1]);
        let signed = f[2] & INCOMPAT_SIGNED != 0;
        let msg_id = u32::from_le_bytes([f[7], f[8], f[9], 0]);
        let crc_at = HEADER_LEN + plen;
        let payload = &f[HEADER_LEN..crc_at];
        let version = payload[0];
        let received = u16::from_le_bytes([f[crc_at], f[crc_at + 1]]);

        let body_crc = Crc16::new().update(&f[1..crc_at]);
        if body_crc.push(crc_extra(msg_id, PROTOCOL_VERSION)).value() != received {
            if version != PROTOCOL_VERSION
                && body_crc.push(crc_extra(msg_id, version)).value() == received
            {
                return Err(DecodeError::VersionMismatch { msg_id, version });
            }
            return Err(DecodeError::BadCrc { msg_id });
        }

        let sig_at = crc_at + CRC_LEN;
        let sig = signed.then(|| {
            let mut ts = [0u8; 8];
            ts[..6].copy_from_slice(&f[sig_at + 1..sig_at + 7]);
            (f[sig_at], u64::from_le_bytes(ts))
        });
        let (seq, sysid, compid) = (f[4], f[5], f[6]);
        let admit = match (&self.auth, sig) {
            (None, _) => None,
            (Some(_), None) => return Err(DecodeError::Unsigned { msg_id }),
            (Some(auth), Some((link_id, ts))) => {
                let expected = signature(&auth.key, &f[..sig_at + 7]);
                if !ct_eq(&expected, &f[sig_at + 7..sig_at + 13]) {
                    return Err(DecodeError::BadSignature { msg_id });
                }
                Some(auth.guard.check(sysid, compid, link_id, ts, msg_id)?)
            }
        };

        if version != PROTOCOL_VERSION {
            return Err(DecodeError::VersionMismatch { msg_id, version });
        }
        let id = MessageId::from_id(msg_id).ok_or(DecodeError::UnknownMessage { msg_id })?;
        if plen > id.max_payload_len() {
            return Err(DecodeError::LengthOutOfRange { msg_id, len: f[1] });
        }
        let message =
            Message::decode_payload(id, payload).map_err(|_| DecodeError::BadPayload { msg_id })?;

        if let (Some(auth), Some(admit), Some((link_id, ts))) = (&mut self.auth, admit, sig) {
            auth.guard.commit(admit, sysid, compid, link_id, ts);
        }
        Ok(Frame {
            seq,
            sysid,
            compid,
            signature: sig.map(|(link_id, ts)| SignatureInfo {
                link_id,
                timestamp: Timestamp::from_ticks(ts),
                verified: self.auth.is_some(),
            }),
            message,
        })
    }
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

/// Checks what the first `HEADER_LEN` bytes alone can tell, and returns the
/// candidate's total length.
fn check_header(h: &[u8; MAX_FRAME_LEN]) -> Result<usize, DecodeError> {
    let incompat = h[2];
    if incompat & !INCOMPAT_SIGNED != 0 {
        return Err(DecodeError::UnsupportedFlags { incompat });
    }
    let msg_id = u32::from_le_bytes([h[7], h[8], h[9], 0]);
    if !(MSG_ID_BASE..=MSG_ID_LAST).contains(&msg_id) {
        return Err(DecodeError::UnknownMessage { msg_id });
    }
    if h[1] == 0 {
        return Err(DecodeError::LengthOutOfRange { msg_id, len: 0 });
    }
    Ok(frame_len(
        usize::from(h[1]),
        incompat & INCOMPAT_SIGNED != 0,
    ))
}

/// Iterator over the events of one [`Decoder::feed`] call.
#[derive(Debug)]
pub struct Frames<'d, 'i> {
    decoder: &'d mut Decoder,
    input: &'i [u8],
}

impl<'i> Frames<'_, 'i> {
    /// Input not consumed yet.
    pub fn remaining(&self) -> &'i [u8] {
        self.input
    }
}

impl Iterator for Frames<'_, '_> {
    type Item = Result<Frame, DecodeError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let need = match self.decoder.step() {
                Step::Event(e) => return Some(e),
                Step::Need(n) => n,
            };
            if self.decoder.len == 0 {
                // Hunting for a start byte: skip garbage without copying it.
                match self.input.iter().position(|&b| b == STX) {
                    Some(p) => self.input = &self.input[p..],
                    None => self.input = &[],
                }
            }
            if self.input.is_empty() {
                return None;
            }
            let d = &mut *self.decoder;
            let take = need.min(self.input.len()).min(MAX_FRAME_LEN - d.len);
            let (head, rest) = self.input.split_at(take);
            d.buf[d.len..d.len + take].copy_from_slice(head);
            d.len += take;
            self.input = rest;
        }
    }
}
