//! Plan uplink: the ground's [`PlanUplink`] cuts a [`DronePlan`] into a
//! header and numbered chunks and decides what to resend from an
//! acknowledgement; the drone's [`PlanAssembler`] puts them back together in
//! fixed storage and validates the result before anyone can read it.
//!
//! Message index k of an uplink is the header for k = 0 and chunk k − 1
//! otherwise; bit k of [`PlanAck::missing`] refers to message index k.
//! Chunk i carries words `i * WORDS_PER_CHUNK ..` of the plan's word layout
//! ([`crate::plan`]), so where a chunk's words go depends only on its index
//! and the header's N and M: a chunk can never be misplaced.

use heapless::Vec;
use serde::Serialize;

use crate::bits::{MessageMask, WIRE_MAX_UPLINK_MESSAGES};
use crate::capacity::{BUILD, WIRE};
use crate::frame::MAX_PAYLOAD_LEN;
use crate::messages::{
    AckStatus, Message, PlanAck, PlanChunk, PlanHeader, Refusal, WORDS_PER_CHUNK,
};
use crate::plan::{check_dimensions, word_count, DronePlan, PlanError, MAX_PLAN_WORDS};

/// Most chunks a plan of this build needs (9 for 64 waypoints and 16
/// drones, 60 for 512 and 64).
pub const MAX_CHUNKS: usize = MAX_PLAN_WORDS.div_ceil(WORDS_PER_CHUNK);
/// Most messages of one uplink in this build: the header and every chunk.
pub const MAX_UPLINK_MESSAGES: usize = 1 + MAX_CHUNKS;
const _: () = assert!(
    MAX_UPLINK_MESSAGES <= WIRE_MAX_UPLINK_MESSAGES,
    "the acknowledgement bitmap holds every message"
);
const _: () = assert!(
    WIRE_MAX_UPLINK_MESSAGES <= u16::MAX as usize,
    "chunk indices are u16"
);

/// Number of chunks of a plan with `n_waypoints` waypoints and `n_drones` drones.
pub const fn chunk_count(n_waypoints: usize, n_drones: usize) -> usize {
    word_count(n_waypoints, n_drones).div_ceil(WORDS_PER_CHUNK)
}

const fn all_bits(messages: usize) -> MessageMask {
    MessageMask::first(messages)
}

// ---------------------------------------------------------------------------
// Sender
// ---------------------------------------------------------------------------

/// Sender side of one plan uplink to one drone. Borrows the plan; builds each
/// message on demand.
#[derive(Debug, Clone, Copy)]
pub struct PlanUplink<'a> {
    plan: &'a DronePlan,
    target: u8,
    chunks: usize,
    content_crc: u32,
}

impl<'a> PlanUplink<'a> {
    /// Prepares the uplink of `plan` to the drone with MAVLink system id
    /// `target`. The plan is validated first: an invalid plan is never sent.
    pub fn new(plan: &'a DronePlan, target: u8) -> Result<Self, PlanError> {
        plan.validate()?;
        Ok(PlanUplink {
            plan,
            target,
            chunks: chunk_count(plan.waypoints(), plan.drones()),
            content_crc: plan.content_crc(),
        })
    }

    /// The plan's id.
    pub fn plan_id(&self) -> u32 {
        self.plan.plan_id
    }

    /// Number of messages: header plus chunks.
    pub fn message_count(&self) -> usize {
        1 + self.chunks
    }

    /// The header (message 0).
    pub fn header(&self) -> PlanHeader {
        let p = self.plan;
        PlanHeader {
            target: self.target,
            plan_id: p.plan_id,
            drone_index: p.drone_index,
            n_drones: p.n_drones,
            n_waypoints: p.n_waypoints,
            dt: p.dt,
            params: p.params,
            start: p.start,
            content_crc: self.content_crc,
        }
    }

    /// Chunk `index` (message `index + 1`).
    pub fn chunk(&self, index: usize) -> Option<PlanChunk> {
        if index >= self.chunks {
            return None;
        }
        let first = index * WORDS_PER_CHUNK;
        let end =
            (first + WORDS_PER_CHUNK).min(word_count(self.plan.waypoints(), self.plan.drones()));
        let mut words = Vec::new();
        for w in first..end {
            // Capacity holds: end - first <= WORDS_PER_CHUNK.
            let _ = words.push(self.plan.word(w).unwrap_or(0.0));
        }
        Some(PlanChunk {
            target: self.target,
            plan_id: self.plan.plan_id,
            index: index as u16,
            words,
        })
    }

    /// Message `index`: the header for 0, chunk `index - 1` otherwise.
    pub fn message(&self, index: usize) -> Option<Message> {
        match index {
            0 => Some(Message::PlanHeader(self.header())),
            i => self.chunk(i - 1).map(Message::PlanChunk),
        }
    }

    /// Message indices to (re)send given the latest acknowledgement: all of
    /// them without one or for an acknowledgement of another plan, only the
    /// missing ones for an incomplete plan, none once the plan is complete or
    /// rejected (then see [`PlanAck::status`]).
    pub fn to_send(&self, ack: Option<&PlanAck>) -> MessageSet {
        let all = all_bits(self.message_count());
        let bits = match ack {
            Some(a) if a.plan_id == self.plan_id() => match a.status {
                AckStatus::Incomplete => a.missing.and(all),
                AckStatus::Complete | AckStatus::Rejected(_) | AckStatus::Refused(_) => {
                    MessageMask::EMPTY
                }
            },
            _ => all,
        };
        MessageSet(bits)
    }

    /// Whether `ack` confirms this plan complete.
    pub fn is_acknowledged(&self, ack: &PlanAck) -> bool {
        ack.plan_id == self.plan_id() && ack.status == AckStatus::Complete
    }
}

/// A set of uplink message indices; iterates in increasing order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageSet(pub MessageMask);

impl MessageSet {
    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Whether message `index` is in the set.
    pub fn contains(&self, index: usize) -> bool {
        u8::try_from(index).is_ok_and(|i| self.0.contains(i))
    }
}

impl Iterator for MessageSet {
    type Item = usize;
    fn next(&mut self) -> Option<usize> {
        let i = self.0.lowest()?;
        self.0 = self.0.without(i);
        Some(usize::from(i))
    }
}

// ---------------------------------------------------------------------------
// Receiver
// ---------------------------------------------------------------------------

/// Where the assembler stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssemblyState {
    /// No plan seen yet.
    Empty,
    /// Header received, some chunks missing.
    Assembling,
    /// Every chunk received and the plan validated: [`PlanAssembler::plan`] is `Some`.
    Complete,
    /// The plan was refused; it stays refused until a header with a larger id.
    Rejected(PlanError),
    /// The plan is larger than this build holds ([`Refusal::Capacity`]); it
    /// stays refused until a header with a larger id.
    OverCapacity,
}

/// What one message did to the assembler.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// A header with a larger plan id started a new assembly (the previous plan is gone).
    NewPlan,
    /// A chunk was stored; more are missing.
    Stored,
    /// The last missing piece arrived and the plan validated.
    Complete,
    /// An identical copy of something already held.
    Duplicate,
    /// Not for this assembler; nothing changed.
    Ignored(Ignored),
}

/// Why a message was ignored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ignored {
    /// Not a plan header or chunk.
    NotUplink,
    /// Addressed to another system id.
    OtherTarget,
    /// Of a plan older than the current one.
    OldPlan,
    /// A chunk of a newer plan whose header has not arrived: it will be
    /// resent, since the acknowledgement names the plan held.
    NoHeader,
    /// A chunk of a plan that was rejected.
    RejectedPlan,
}

/// A message that the assembler refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UplinkError {
    /// Same plan id and index as a stored message, different content; the
    /// first one is kept.
    Conflict,
    /// A chunk index past the plan's chunk count, or a chunk of the wrong length.
    BadChunk,
    /// The plan is refused (at its header for impossible dimensions, or on
    /// completion for invalid values). It is never handed out.
    Rejected(PlanError),
    /// The header announces a plan that the wire can carry but this build
    /// cannot hold; the acknowledgement names the capacity.
    OverCapacity(Refusal),
}

impl core::fmt::Display for UplinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            UplinkError::Conflict => f.write_str("conflicting copy of a plan message"),
            UplinkError::BadChunk => f.write_str("chunk index or length does not fit the plan"),
            UplinkError::Rejected(e) => write!(f, "plan rejected: {e}"),
            UplinkError::OverCapacity(r) => write!(f, "plan refused: {r}"),
        }
    }
}

impl core::error::Error for UplinkError {}

/// Receiver side: reassembles the plan addressed to one system id.
#[derive(Debug, Clone)]
pub struct PlanAssembler {
    own_sysid: u8,
    state: AssemblyState,
    header: Option<PlanHeader>,
    /// Bit k: uplink message k received.
    have: MessageMask,
    plan: DronePlan,
}

impl PlanAssembler {
    /// An empty assembler for the drone with MAVLink system id `own_sysid`.
    pub const fn new(own_sysid: u8) -> Self {
        PlanAssembler {
            own_sysid,
            state: AssemblyState::Empty,
            header: None,
            have: MessageMask::EMPTY,
            plan: DronePlan::zeroed(),
        }
    }

    /// Forgets everything, including the plan id, so that a plan with any id
    /// is accepted next (for instance after the ground restarted its counter).
    pub fn reset(&mut self) {
        *self = Self::new(self.own_sysid);
    }

    /// Current state.
    pub fn state(&self) -> AssemblyState {
        self.state
    }

    /// Id of the plan held or assembled (0 = none).
    pub fn plan_id(&self) -> u32 {
        self.header.map_or(0, |h| h.plan_id)
    }

    /// The plan, only once complete and valid. A header with a larger plan
    /// id discards it (returning [`Progress::NewPlan`]), so software that
    /// flies a plan keeps its own copy (`DronePlan` is `Clone`) or stops
    /// feeding uplink messages while flying.
    pub fn plan(&self) -> Option<&DronePlan> {
        match self.state {
            AssemblyState::Complete => Some(&self.plan),
            _ => None,
        }
    }

    /// Bitmap of missing uplink messages (see [`PlanAck::missing`]).
    pub fn missing(&self) -> MessageMask {
        match (self.state, self.header) {
            (AssemblyState::Assembling, Some(h)) => {
                all_bits(1 + chunk_count(usize::from(h.n_waypoints), usize::from(h.n_drones)))
                    .minus(self.have)
            }
            _ => MessageMask::EMPTY,
        }
    }

    /// The acknowledgement to send to the ground (`None` before any header).
    pub fn ack(&self) -> Option<PlanAck> {
        let plan_id = self.header?.plan_id;
        let status = match self.state {
            AssemblyState::Empty => return None,
            AssemblyState::Assembling => AckStatus::Incomplete,
            AssemblyState::Complete => AckStatus::Complete,
            AssemblyState::Rejected(e) => AckStatus::Rejected(e),
            AssemblyState::OverCapacity => AckStatus::Refused(Refusal::BUILD_CAPACITY),
        };
        Some(PlanAck {
            plan_id,
            status,
            missing: self.missing(),
        })
    }

    /// Feeds any decoded message; non-uplink messages are ignored.
    pub fn handle(&mut self, msg: &Message) -> Result<Progress, UplinkError> {
        match msg {
            Message::PlanHeader(h) => self.handle_header(h),
            Message::PlanChunk(c) => self.handle_chunk(c),
            _ => Ok(Progress::Ignored(Ignored::NotUplink)),
        }
    }

    /// Plans are per drone (own start, slots and index), so there is no
    /// broadcast target.
    fn for_me(&self, target: u8) -> bool {
        target == self.own_sysid
    }

    /// Feeds a plan header.
    pub fn handle_header(&mut self, h: &PlanHeader) -> Result<Progress, UplinkError> {
        if !self.for_me(h.target) {
            return Ok(Progress::Ignored(Ignored::OtherTarget));
        }
        if h.plan_id == 0 {
            return Err(UplinkError::Rejected(PlanError::ZeroPlanId));
        }
        let current = self.plan_id();
        if h.plan_id < current {
            return Ok(Progress::Ignored(Ignored::OldPlan));
        }
        if h.plan_id == current {
            return match &self.header {
                Some(stored) if same_bits(stored, h) => Ok(Progress::Duplicate),
                _ => Err(UplinkError::Conflict),
            };
        }
        // A newer plan: start over.
        self.plan = DronePlan::zeroed();
        self.header = Some(*h);
        self.have = MessageMask::EMPTY.with(0);
        if let Err(e) = check_dimensions(h.plan_id, h.n_waypoints, h.n_drones, h.drone_index, WIRE)
        {
            self.state = AssemblyState::Rejected(e);
            return Err(UplinkError::Rejected(e));
        }
        if !BUILD.fits(usize::from(h.n_drones), usize::from(h.n_waypoints)) {
            self.state = AssemblyState::OverCapacity;
            return Err(UplinkError::OverCapacity(Refusal::BUILD_CAPACITY));
        }
        let p = &mut self.plan;
        p.plan_id = h.plan_id;
        p.drone_index = h.drone_index;
        p.n_drones = h.n_drones;
        p.n_waypoints = h.n_waypoints;
        p.dt = h.dt;
        p.params = h.params;
        p.start = h.start;
        if let Err(e) = p.check_dimensions() {
            self.state = AssemblyState::Rejected(e);
            return Err(UplinkError::Rejected(e));
        }
        self.state = AssemblyState::Assembling;
        Ok(Progress::NewPlan)
    }

    /// Feeds a plan chunk.
    pub fn handle_chunk(&mut self, c: &PlanChunk) -> Result<Progress, UplinkError> {
        if !self.for_me(c.target) {
            return Ok(Progress::Ignored(Ignored::OtherTarget));
        }
        let Some(header) = self.header else {
            return Ok(Progress::Ignored(Ignored::NoHeader));
        };
        if c.plan_id < header.plan_id {
            return Ok(Progress::Ignored(Ignored::OldPlan));
        }
        if c.plan_id > header.plan_id {
            return Ok(Progress::Ignored(Ignored::NoHeader));
        }
        if let AssemblyState::Rejected(_) | AssemblyState::OverCapacity = self.state {
            return Ok(Progress::Ignored(Ignored::RejectedPlan));
        }
        let total = word_count(self.plan.waypoints(), self.plan.drones());
        let index = usize::from(c.index);
        let first = index * WORDS_PER_CHUNK;
        if first >= total || c.words.len() != (total - first).min(WORDS_PER_CHUNK) {
            return Err(UplinkError::BadChunk);
        }
        // Fits: index < chunk count < WIRE_MAX_UPLINK_MESSAGES ≤ 256.
        let message = (index + 1) as u8;
        if self.have.contains(message) {
            let same = c
                .words
                .iter()
                .enumerate()
                .all(|(j, v)| self.plan.word(first + j).map(f32::to_bits) == Some(v.to_bits()));
            return if same {
                Ok(Progress::Duplicate)
            } else {
                Err(UplinkError::Conflict)
            };
        }
        for (j, v) in c.words.iter().enumerate() {
            if let Some(slot) = self.plan.word_mut(first + j) {
                *slot = *v;
            }
        }
        self.have = self.have.with(message);
        if !self.missing().is_empty() {
            return Ok(Progress::Stored);
        }
        match self.finish(&header) {
            Ok(()) => {
                self.state = AssemblyState::Complete;
                Ok(Progress::Complete)
            }
            Err(e) => {
                self.state = AssemblyState::Rejected(e);
                Err(UplinkError::Rejected(e))
            }
        }
    }

    fn finish(&self, header: &PlanHeader) -> Result<(), PlanError> {
        self.plan.validate()?;
        if self.plan.content_crc() != header.content_crc {
            return Err(PlanError::ContentMismatch);
        }
        Ok(())
    }
}

/// Bitwise equality through the wire encoding (so NaNs compare by bits).
fn same_bits<T: Serialize>(a: &T, b: &T) -> bool {
    let mut x = [0u8; MAX_PAYLOAD_LEN];
    let mut y = [0u8; MAX_PAYLOAD_LEN];
    match (postcard::to_slice(a, &mut x), postcard::to_slice(b, &mut y)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}
