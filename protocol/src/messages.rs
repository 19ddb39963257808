//! The message catalogue: every payload that crosses a radio, its stable
//! MAVLink message id, its CRC_EXTRA byte and its compile-time maximum size.
//!
//! A payload is one protocol-version byte ([`PROTOCOL_VERSION`]) followed by
//! the postcard encoding of the message struct. Floats are IEEE-754 `f32`
//! little endian (postcard writes their bits unchanged, so encoding is
//! lossless); integers are postcard varints; `heapless::Vec`s carry a varint
//! length prefix.

use heapless::Vec;
use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::capacity::MAX_WAYPOINTS;
use crate::crc::Crc16;
use crate::frame::{EncodeError, Encoder, MAX_PAYLOAD_LEN};
use crate::plan::{PlanError, QpParams};

/// Version of this protocol. First byte of every payload, and folded into
/// every CRC_EXTRA. Bump it whenever any message layout changes (the golden
/// byte tests fail when a layout changes, as a reminder).
pub const PROTOCOL_VERSION: u8 = 4;

/// First message id of the private range this protocol occupies
/// (`0x535700..=0x5357FF`; 0x53 0x57 is ASCII "SW"). Every range allocated in
/// MAVLink's `all.xml` lies below 65 536, far from it.
pub const MSG_ID_BASE: u32 = 0x53_5700;
/// Last message id of the private range.
pub const MSG_ID_LAST: u32 = MSG_ID_BASE + 0xFF;

pub use crate::capacity::WORDS_PER_CHUNK;
/// Interval codes per proposal part (the most that fit a frame with the
/// largest [`DroneMask`]; a const assert below checks it).
pub const PROPOSAL_PART_LEN: usize = 39;
/// Longest interval vector Δt in this build (one interval between
/// consecutive waypoints).
pub const MAX_INTERVALS: usize = MAX_WAYPOINTS - 1;
/// Longest interval vector Δt the wire carries.
pub const WIRE_MAX_INTERVALS: usize = WIRE.waypoints - 1;

pub use crate::bits::DroneMask;
use crate::bits::MessageMask;
use crate::capacity::{WIRE, WIRE_MAX_UPLINK_MESSAGES};
use crate::sign::Timestamp;

// Drone indices travel as u8, with 255 reserved for "none".
const _: () = assert!(WIRE.drones <= Heartbeat::NO_INDEX as usize);
const _: () = assert!(DroneMask::CAPACITY >= WIRE.drones);
// Waypoint counts, interval counts and offsets travel as u16, chunk indices too.
const _: () = assert!(WIRE.waypoints <= u16::MAX as usize);
const _: () = assert!(WIRE_MAX_UPLINK_MESSAGES <= u16::MAX as usize);
const _: () = assert!(MessageMask::CAPACITY >= WIRE_MAX_UPLINK_MESSAGES);

// ---------------------------------------------------------------------------
// Status and safety
// ---------------------------------------------------------------------------

/// What a drone is doing, as reported in its [`Heartbeat`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum DroneState {
    /// No plan, nothing to do.
    Idle,
    /// A plan is being received; some chunks are still missing.
    PlanIncomplete,
    /// Plan received; solving the local trajectory problem.
    Planning,
    /// Negotiating the time reallocation with the other drones.
    Negotiating,
    /// Trajectory agreed; waiting for launch.
    Ready,
    /// Flying the agreed trajectory.
    Flying,
    /// Holding position after a hold command.
    Holding,
    /// Something failed; `code` is defined by the onboard software.
    Error {
        /// Onboard-defined error code.
        code: u16,
    },
    /// The agreed trajectory was flown to its end; hovering at its last point.
    Finished,
    /// Airborne, off its committed trajectory by more than the plan's
    /// margins allow (in-flight monitor): holding on a paused flight clock
    /// until back; every airborne peer holds meanwhile. `by_cm` is the
    /// deviation in cm, saturating at 65 534; 65 535 = unknown (the
    /// autopilot link is lost). Appended last, so the tags of the other
    /// states are unchanged.
    Deviating {
        /// Deviation, cm.
        by_cm: u16,
    },
}

/// Periodic status, every drone → ground and → every other drone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Heartbeat {
    /// Current state.
    pub state: DroneState,
    /// Plan the drone holds or is assembling (0 = none).
    pub plan_id: u32,
    /// The drone's index in that plan ([`Heartbeat::NO_INDEX`] if none).
    pub drone_index: u8,
    /// Current negotiation round (0 before negotiating).
    pub round: u16,
    /// Sender's monotonic clock in ms (wraps); lets peers notice a reboot.
    pub uptime_ms: u32,
}

impl Heartbeat {
    /// `drone_index` of a drone without a plan.
    pub const NO_INDEX: u8 = 0xFF;
}

/// What the ground orders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum CommandAction {
    /// Stop where you are and hover until `Resume` or `Abort`.
    Hold,
    /// Continue the agreed trajectory after a `Hold`.
    Resume,
    /// Give up the mission (the onboard software decides how to land safely).
    Abort,
    /// Start flying the agreed trajectory.
    Launch,
}

/// Safety command, ground → drones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Command {
    /// Plan the command refers to; [`Command::ANY_PLAN`] applies whatever plan a drone has.
    pub plan_id: u32,
    /// Drone indices addressed; `DroneMask::ALL` for everyone (a drone
    /// without a plan, hence without an index, obeys only `ALL`).
    pub targets: DroneMask,
    /// Ground's command counter, so that a repeated command is recognised.
    pub seq: u16,
    /// The order.
    pub action: CommandAction,
    /// When a `Launch` starts the trajectory, on the swarm clock: µs since
    /// [`crate::sign::SIGNING_EPOCH_UNIX_SECS`] (2015-01-01 00:00:00 UTC, the
    /// MAVLink signing epoch: one clock stamps signatures in 10 µs ticks and
    /// launches in µs). Every drone
    /// starts its timeline at this instant, whatever the link delay; 0 =
    /// on receipt. Ignored by the other actions (send 0).
    pub start_at: u64,
}

impl Command {
    /// `plan_id` of a command that applies whatever plan a drone holds.
    pub const ANY_PLAN: u32 = 0;
    /// `start_at` of a command to carry out on receipt.
    pub const AT_ONCE: u64 = 0;
}

// ---------------------------------------------------------------------------
// Plan uplink
// ---------------------------------------------------------------------------

/// First message of a plan uplink, ground → one drone: everything except the
/// per-waypoint and per-drone arrays, which follow in [`PlanChunk`]s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct PlanHeader {
    /// MAVLink system id of the drone this plan is for.
    pub target: u8,
    /// Plan identifier; a receiver starts over when it sees a larger one.
    pub plan_id: u32,
    /// The drone's index k in the formation.
    pub drone_index: u8,
    /// Number of drones M.
    pub n_drones: u8,
    /// Number of waypoints N.
    pub n_waypoints: u16,
    /// Nominal time step t_s, s.
    pub dt: f32,
    /// QP and negotiation parameters.
    pub params: QpParams,
    /// The drone's start position, ENU m.
    pub start: [f32; 3],
    /// CRC-32 of all chunk words ([`crate::plan::DronePlan::content_crc`]).
    pub content_crc: u32,
}

/// One numbered slice of a plan's word layout, ground → one drone.
///
/// Chunk `index` carries words `index * WORDS_PER_CHUNK ..` of the layout
/// defined in [`crate::plan`]; every chunk but the last is full.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, MaxSize)]
pub struct PlanChunk {
    /// MAVLink system id of the drone this plan is for.
    pub target: u8,
    /// Plan this chunk belongs to.
    pub plan_id: u32,
    /// Chunk number, from 0.
    pub index: u16,
    /// The words.
    pub words: Vec<f32, WORDS_PER_CHUNK>,
}

/// How far a drone has got with a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum AckStatus {
    /// Still missing the messages flagged in `missing`.
    Incomplete,
    /// Every message received and the plan validated.
    Complete,
    /// The plan was received but is not acceptable.
    Rejected(PlanError),
    /// The plan is valid but the drone will not take it now.
    Refused(Refusal),
}

/// Why a drone refuses a valid plan ([`AckStatus::Refused`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub enum Refusal {
    /// The drone is flying (or holding on) another plan's trajectory; it
    /// never switches trajectories in flight.
    Airborne,
    /// The drone has finished its flight and hovers away from the new
    /// plan's start (more than `docs/protocol.md`'s tolerance).
    StartAway,
    /// The plan has more drones or waypoints than the drone's build holds;
    /// the fields are that capacity (`protocol::capacity::BUILD`).
    Capacity {
        /// Most drones the drone's build holds.
        drones: u8,
        /// Most waypoints the drone's build holds.
        waypoints: u16,
    },
}

impl Refusal {
    /// The refusal that names this build's capacity.
    pub const BUILD_CAPACITY: Refusal = Refusal::Capacity {
        drones: crate::capacity::MAX_DRONES as u8,
        waypoints: MAX_WAYPOINTS as u16,
    };
}

impl core::fmt::Display for Refusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Refusal::Airborne => {
                f.write_str("flying another plan (no trajectory switch in flight)")
            }
            Refusal::StartAway => f.write_str("hovering away from the new plan's start"),
            Refusal::Capacity { drones, waypoints } => write!(
                f,
                "plan exceeds the drone's capacity of {drones} drones × {waypoints} waypoints"
            ),
        }
    }
}

/// Receiver's acknowledgement of a plan, drone → ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct PlanAck {
    /// Plan acknowledged.
    pub plan_id: u32,
    /// Progress.
    pub status: AckStatus,
    /// Bit k set = uplink message k missing (bit 0 the header, bit 1 + i
    /// chunk i); empty unless `status` is `Incomplete`. A drone that has not
    /// seen a plan's header acknowledges the plan it holds instead, and the
    /// sender then resends everything.
    pub missing: MessageMask,
}

// ---------------------------------------------------------------------------
// Time reallocation
// ---------------------------------------------------------------------------

/// One part of a drone's proposed interval vector Δt, drone → drones.
///
/// A vector of `n_intervals` codes is sent as `ceil(n / PROPOSAL_PART_LEN)`
/// parts with the same `(plan_id, round, sender, vector_crc)`; part `j` has
/// `offset = j * PROPOSAL_PART_LEN`. The codes are opaque to this crate and
/// carried bit for bit (see `docs/protocol.md`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Proposal {
    /// Plan negotiated about.
    pub plan_id: u32,
    /// Sender's negotiation round.
    pub round: u16,
    /// Sender's drone index.
    pub sender: u8,
    /// Length of the whole vector (≤ [`WIRE_MAX_INTERVALS`]).
    pub n_intervals: u16,
    /// Index of the first interval in this part.
    pub offset: u16,
    /// CRC-32 of the whole vector ([`crate::negotiation::vector_crc`]).
    pub vector_crc: u32,
    /// Drones whose latest vector the sender knows to equal its own.
    pub agreed: DroneMask,
    /// Consecutive rounds the sender's vector has not changed.
    pub stable_rounds: u16,
    /// `intervals[j]` is interval `offset + j`.
    pub intervals: Vec<u32, PROPOSAL_PART_LEN>,
}

/// "I hold your vector of this round", drone → drone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct ProposalAck {
    /// Plan negotiated about.
    pub plan_id: u32,
    /// Round of the acknowledged proposal.
    pub round: u16,
    /// Index of the acknowledging drone.
    pub sender: u8,
    /// Index of the drone whose proposal is acknowledged.
    pub proposer: u8,
    /// Digest of the vector received, so the proposer can tell it arrived intact.
    pub vector_crc: u32,
}

/// "I adopt this vector as final", drone → drones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, MaxSize)]
pub struct Commit {
    /// Plan negotiated about.
    pub plan_id: u32,
    /// Round at which the sender decided.
    pub round: u16,
    /// Index of the committing drone.
    pub sender: u8,
    /// Length of the adopted vector.
    pub n_intervals: u16,
    /// Digest of the adopted vector.
    pub vector_crc: u32,
}

// ---------------------------------------------------------------------------
// Catalogue
// ---------------------------------------------------------------------------

/// Every message of the protocol.
#[derive(Debug, Clone, PartialEq)]
// No heap in no_std: the big variants stay inline (the largest is ~250 bytes).
#[allow(clippy::large_enum_variant)]
#[allow(missing_docs)] // each variant is documented on its struct
pub enum Message {
    Heartbeat(Heartbeat),
    Command(Command),
    PlanHeader(PlanHeader),
    PlanChunk(PlanChunk),
    PlanAck(PlanAck),
    Proposal(Proposal),
    ProposalAck(ProposalAck),
    Commit(Commit),
}

/// Stable MAVLink message ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
#[allow(missing_docs)]
pub enum MessageId {
    Heartbeat = MSG_ID_BASE,
    Command = MSG_ID_BASE + 0x01,
    PlanHeader = MSG_ID_BASE + 0x10,
    PlanChunk = MSG_ID_BASE + 0x11,
    PlanAck = MSG_ID_BASE + 0x12,
    Proposal = MSG_ID_BASE + 0x20,
    ProposalAck = MSG_ID_BASE + 0x21,
    Commit = MSG_ID_BASE + 0x22,
}

impl MessageId {
    /// Every message id, in catalogue order.
    pub const ALL: [MessageId; 8] = [
        MessageId::Heartbeat,
        MessageId::Command,
        MessageId::PlanHeader,
        MessageId::PlanChunk,
        MessageId::PlanAck,
        MessageId::Proposal,
        MessageId::ProposalAck,
        MessageId::Commit,
    ];

    /// The 24-bit id on the wire.
    pub const fn id(self) -> u32 {
        self as u32
    }

    /// The message with this wire id, if it is one of ours.
    pub const fn from_id(id: u32) -> Option<MessageId> {
        let mut i = 0;
        while i < Self::ALL.len() {
            if Self::ALL[i] as u32 == id {
                return Some(Self::ALL[i]);
            }
            i += 1;
        }
        None
    }

    /// Name used in docs and in the CRC_EXTRA seed.
    pub const fn name(self) -> &'static str {
        match self {
            MessageId::Heartbeat => "HEARTBEAT",
            MessageId::Command => "COMMAND",
            MessageId::PlanHeader => "PLAN_HEADER",
            MessageId::PlanChunk => "PLAN_CHUNK",
            MessageId::PlanAck => "PLAN_ACK",
            MessageId::Proposal => "PROPOSAL",
            MessageId::ProposalAck => "PROPOSAL_ACK",
            MessageId::Commit => "COMMIT",
        }
    }

    /// Maximum postcard size of the message struct (without the version byte).
    pub const fn max_body_len(self) -> usize {
        match self {
            MessageId::Heartbeat => Heartbeat::POSTCARD_MAX_SIZE,
            MessageId::Command => Command::POSTCARD_MAX_SIZE,
            MessageId::PlanHeader => PlanHeader::POSTCARD_MAX_SIZE,
            MessageId::PlanChunk => PlanChunk::POSTCARD_MAX_SIZE,
            MessageId::PlanAck => PlanAck::POSTCARD_MAX_SIZE,
            MessageId::Proposal => Proposal::POSTCARD_MAX_SIZE,
            MessageId::ProposalAck => ProposalAck::POSTCARD_MAX_SIZE,
            MessageId::Commit => Commit::POSTCARD_MAX_SIZE,
        }
    }

    /// Maximum payload length on the wire: version byte + body.
    pub const fn max_payload_len(self) -> usize {
        1 + self.max_body_len()
    }

    /// CRC_EXTRA of this message for this crate's [`PROTOCOL_VERSION`].
    pub const fn crc_extra(self) -> u8 {
        crc_extra(self.id(), PROTOCOL_VERSION)
    }
}

/// CRC_EXTRA for message id `msg_id` (any id of the private range) under
/// protocol `version`: CRC-16/MCRF4XX of `"swarm-formation"`, the id's three
/// little-endian bytes and the version, folded to 8 bits as MAVLink folds its
/// own (`low ^ high`). Because the seed depends only on the id and the
/// version, a receiver can recompute a peer's CRC_EXTRA for any version and
/// report [`crate::DecodeError::VersionMismatch`] instead of a bare CRC failure.
pub const fn crc_extra(msg_id: u32, version: u8) -> u8 {
    let id = msg_id.to_le_bytes();
    let crc = Crc16::new()
        .update(b"swarm-formation")
        .update(&[id[0], id[1], id[2], version])
        .value();
    (crc as u8) ^ ((crc >> 8) as u8)
}

// Every payload fits a MAVLink 2 frame.
const _: () = {
    let mut i = 0;
    while i < MessageId::ALL.len() {
        assert!(MessageId::ALL[i].max_payload_len() <= MAX_PAYLOAD_LEN);
        assert!(MessageId::ALL[i].id() >= MSG_ID_BASE && MessageId::ALL[i].id() <= MSG_ID_LAST);
        i += 1;
    }
};

// PROPOSAL_PART_LEN is the most codes that fit: one more (a varint u32 is
// at most 5 bytes) would overflow the frame.
const _: () = assert!(MessageId::Proposal.max_payload_len() + 5 > MAX_PAYLOAD_LEN);

/// Why a payload could not be turned into a [`Message`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PayloadError {
    /// Empty payload: not even a version byte.
    Empty,
    /// First byte is another protocol version.
    Version(u8),
    /// Longer than the message's maximum.
    TooLong,
    /// postcard rejected the body, or left bytes unread.
    Malformed,
}

impl Message {
    /// Id of this message.
    pub const fn id(&self) -> MessageId {
        match self {
            Message::Heartbeat(_) => MessageId::Heartbeat,
            Message::Command(_) => MessageId::Command,
            Message::PlanHeader(_) => MessageId::PlanHeader,
            Message::PlanChunk(_) => MessageId::PlanChunk,
            Message::PlanAck(_) => MessageId::PlanAck,
            Message::Proposal(_) => MessageId::Proposal,
            Message::ProposalAck(_) => MessageId::ProposalAck,
            Message::Commit(_) => MessageId::Commit,
        }
    }

    /// Writes the payload (version byte + postcard body) into `out`; returns
    /// its length. Fails only if `out` is too short; a buffer of
    /// [`MAX_PAYLOAD_LEN`] bytes always suffices.
    pub fn encode_payload(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        let (first, body) = out.split_first_mut().ok_or(EncodeError::BufferTooSmall)?;
        *first = PROTOCOL_VERSION;
        let written = match self {
            Message::Heartbeat(m) => postcard::to_slice(m, body).map(|s| s.len()),
            Message::Command(m) => postcard::to_slice(m, body).map(|s| s.len()),
            Message::PlanHeader(m) => postcard::to_slice(m, body).map(|s| s.len()),
            Message::PlanChunk(m) => postcard::to_slice(m, body).map(|s| s.len()),
            Message::PlanAck(m) => postcard::to_slice(m, body).map(|s| s.len()),
            Message::Proposal(m) => postcard::to_slice(m, body).map(|s| s.len()),
            Message::ProposalAck(m) => postcard::to_slice(m, body).map(|s| s.len()),
            Message::Commit(m) => postcard::to_slice(m, body).map(|s| s.len()),
        };
        written
            .map(|n| n + 1)
            .map_err(|_| EncodeError::BufferTooSmall)
    }

    /// Parses a payload (version byte + postcard body) of message `id`.
    /// Every byte must be consumed.
    pub fn decode_payload(id: MessageId, payload: &[u8]) -> Result<Message, PayloadError> {
        let (&version, body) = payload.split_first().ok_or(PayloadError::Empty)?;
        if version != PROTOCOL_VERSION {
            return Err(PayloadError::Version(version));
        }
        if payload.len() > id.max_payload_len() {
            return Err(PayloadError::TooLong);
        }
        fn strict<'a, T: Deserialize<'a>>(body: &'a [u8]) -> Result<T, PayloadError> {
            match postcard::take_from_bytes::<T>(body) {
                Ok((value, [])) => Ok(value),
                _ => Err(PayloadError::Malformed),
            }
        }
        Ok(match id {
            MessageId::Heartbeat => Message::Heartbeat(strict(body)?),
            MessageId::Command => Message::Command(strict(body)?),
            MessageId::PlanHeader => Message::PlanHeader(strict(body)?),
            MessageId::PlanChunk => Message::PlanChunk(strict(body)?),
            MessageId::PlanAck => Message::PlanAck(strict(body)?),
            MessageId::Proposal => Message::Proposal(strict(body)?),
            MessageId::ProposalAck => Message::ProposalAck(strict(body)?),
            MessageId::Commit => Message::Commit(strict(body)?),
        })
    }
}

// Serialising a message is this module's job; framing it is `frame`'s, which
// takes the id, CRC_EXTRA and payload bytes and never sees a `Message`.
impl Encoder {
    /// Writes `msg` as one frame into `out` and returns its length (at most
    /// [`MAX_FRAME_LEN`](crate::frame::MAX_FRAME_LEN)). When signing, the frame's
    /// timestamp is `now`, or one tick after the previous frame's if `now` is
    /// not later (timestamps of a link must strictly increase); unsigned
    /// encoders ignore `now`.
    pub fn encode(
        &mut self,
        msg: &Message,
        now: Timestamp,
        out: &mut [u8],
    ) -> Result<usize, EncodeError> {
        let mut payload = [0u8; MAX_PAYLOAD_LEN];
        let len = msg.encode_payload(&mut payload)?;
        let id = msg.id();
        self.encode_bytes(id.id(), id.crc_extra(), &payload[..len], now, out)
    }
}

macro_rules! impl_from {
    ($($t:ident),*) => {$(
        impl From<$t> for Message {
            fn from(m: $t) -> Message {
                Message::$t(m)
            }
        }
    )*};
}
impl_from!(
    Heartbeat,
    Command,
    PlanHeader,
    PlanChunk,
    PlanAck,
    Proposal,
    ProposalAck,
    Commit
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_unique_and_round_trip() {
        for (i, a) in MessageId::ALL.iter().enumerate() {
            assert_eq!(MessageId::from_id(a.id()), Some(*a));
            for b in &MessageId::ALL[i + 1..] {
                assert_ne!(a.id(), b.id());
            }
        }
        assert_eq!(MessageId::from_id(0), None);
        assert_eq!(MessageId::from_id(MSG_ID_BASE + 0xFF), None);
    }

    #[test]
    fn crc_extra_depends_on_version() {
        for id in MessageId::ALL {
            assert_ne!(
                crc_extra(id.id(), PROTOCOL_VERSION),
                crc_extra(id.id(), PROTOCOL_VERSION + 1)
            );
        }
    }
}
