//! Time-reallocation messages between drones: splitting an interval vector
//! Δt into [`Proposal`] parts, and reassembling every peer's latest vector
//! in fixed storage.
//!
//! The interval codes are opaque `u32`s carried bit for bit, so whatever the
//! onboard algorithm adopts (raw `f32::to_bits` of Δt_i, or an integer
//! stretch exponent) every drone sees exactly the same bits. A vector is only
//! handed out once all its parts are in and its CRC-32 matches, so parts of
//! different vectors are never mixed.

use heapless::Vec;

use crate::crc::Crc32;
use crate::messages::{DroneMask, Proposal, MAX_INTERVALS, PROPOSAL_PART_LEN};
use crate::MAX_DRONES;

/// Most parts one proposal needs (2 for 63 intervals).
pub const MAX_PROPOSAL_PARTS: usize = MAX_INTERVALS.div_ceil(PROPOSAL_PART_LEN);
const _: () = assert!(
    MAX_PROPOSAL_PARTS <= 8,
    "received parts are tracked in a u8"
);
const _: () = assert!(MAX_INTERVALS <= u8::MAX as usize);

/// CRC-32 of an interval vector: its codes as little-endian `u32`s, in order.
pub fn vector_crc(intervals: &[u32]) -> u32 {
    intervals
        .iter()
        .fold(Crc32::new(), |c, &v| c.update_u32(v))
        .value()
}

/// Number of parts a vector of `n` intervals is sent in.
pub const fn part_count(n: usize) -> usize {
    n.div_ceil(PROPOSAL_PART_LEN)
}

/// Problems with a proposal or one of its parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NegotiationError {
    /// Vector empty or longer than [`MAX_INTERVALS`].
    BadLength,
    /// Part of another plan than the one negotiated.
    WrongPlan,
    /// Sender index ≥ [`MAX_DRONES`].
    BadSender,
    /// Offset not at a part boundary, or the part's length does not match it.
    BadPart,
    /// Same sender and round, but another vector than the one being assembled
    /// (first kept).
    Conflict,
    /// All parts in, but their CRC-32 does not match `vector_crc`; discarded.
    DigestMismatch,
}

impl core::fmt::Display for NegotiationError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            NegotiationError::BadLength => "interval vector empty or too long",
            NegotiationError::WrongPlan => "proposal for another plan",
            NegotiationError::BadSender => "sender index out of range",
            NegotiationError::BadPart => "part offset or length inconsistent",
            NegotiationError::Conflict => "two different vectors for one sender and round",
            NegotiationError::DigestMismatch => "reassembled vector does not match its digest",
        })
    }
}

impl core::error::Error for NegotiationError {}

/// The fields every part of one proposal shares (besides the vector).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProposalMeta {
    /// Plan negotiated about.
    pub plan_id: u32,
    /// Sender's round.
    pub round: u16,
    /// Sender's drone index.
    pub sender: u8,
    /// Drones whose latest vector the sender knows to equal its own.
    pub agreed: DroneMask,
    /// Consecutive rounds the sender's vector has not changed.
    pub stable_rounds: u16,
}

/// The parts of one proposal; iterate, or pick one with [`part`](Self::part) to resend.
#[derive(Debug, Clone)]
pub struct ProposalParts<'a> {
    meta: ProposalMeta,
    intervals: &'a [u32],
    crc: u32,
    next: usize,
}

/// Splits `intervals` (1..=`MAX_INTERVALS` codes) into proposal parts.
pub fn split_proposal(
    meta: ProposalMeta,
    intervals: &[u32],
) -> Result<ProposalParts<'_>, NegotiationError> {
    if intervals.is_empty() || intervals.len() > MAX_INTERVALS {
        return Err(NegotiationError::BadLength);
    }
    Ok(ProposalParts {
        meta,
        intervals,
        crc: vector_crc(intervals),
        next: 0,
    })
}

impl ProposalParts<'_> {
    /// Number of parts.
    pub fn num_parts(&self) -> usize {
        part_count(self.intervals.len())
    }

    /// Digest carried in every part.
    pub fn vector_crc(&self) -> u32 {
        self.crc
    }

    /// Part `j`.
    pub fn part(&self, j: usize) -> Option<Proposal> {
        let offset = j.checked_mul(PROPOSAL_PART_LEN)?;
        if offset >= self.intervals.len() {
            return None;
        }
        let end = (offset + PROPOSAL_PART_LEN).min(self.intervals.len());
        let mut values = Vec::new();
        // Fits: end - offset <= PROPOSAL_PART_LEN.
        let _ = values.extend_from_slice(&self.intervals[offset..end]);
        Some(Proposal {
            plan_id: self.meta.plan_id,
            round: self.meta.round,
            sender: self.meta.sender,
            n_intervals: self.intervals.len() as u8,
            offset: offset as u8,
            vector_crc: self.crc,
            agreed: self.meta.agreed,
            stable_rounds: self.meta.stable_rounds,
            intervals: values,
        })
    }
}

impl Iterator for ProposalParts<'_> {
    type Item = Proposal;
    fn next(&mut self) -> Option<Proposal> {
        let p = self.part(self.next)?;
        self.next += 1;
        Some(p)
    }
}

/// A peer's complete proposal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeerProposal<'a> {
    /// Sender's round.
    pub round: u16,
    /// The interval codes, bit for bit as sent.
    pub intervals: &'a [u32],
    /// Their CRC-32.
    pub vector_crc: u32,
    /// Sender's agreement set.
    pub agreed: DroneMask,
    /// Sender's stable-round count.
    pub stable_rounds: u16,
}

/// What one part did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartOutcome {
    /// Stored; the vector still misses parts.
    Stored,
    /// The vector is now complete: [`ProposalAssembler::latest`] returns it.
    Complete,
    /// Already held.
    Duplicate,
    /// Of an older round than the one held for that sender; ignored.
    Stale,
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    used: bool,
    complete: bool,
    round: u16,
    crc: u32,
    n: u8,
    have: u8,
    agreed: DroneMask,
    stable_rounds: u16,
    values: [u32; MAX_INTERVALS],
}

const EMPTY_SLOT: Slot = Slot {
    used: false,
    complete: false,
    round: 0,
    crc: 0,
    n: 0,
    have: 0,
    agreed: DroneMask::EMPTY,
    stable_rounds: 0,
    values: [0; MAX_INTERVALS],
};

/// Latest proposal of every peer of one plan (one vector per sender; the
/// first part of a newer round replaces the older vector).
#[derive(Debug, Clone)]
pub struct ProposalAssembler {
    plan_id: u32,
    slots: [Slot; MAX_DRONES],
}

impl ProposalAssembler {
    /// An assembler for the negotiation of plan `plan_id`.
    pub const fn new(plan_id: u32) -> Self {
        ProposalAssembler {
            plan_id,
            slots: [EMPTY_SLOT; MAX_DRONES],
        }
    }

    /// Forgets everything and follows plan `plan_id`.
    pub fn reset(&mut self, plan_id: u32) {
        *self = Self::new(plan_id);
    }

    /// The plan negotiated about.
    pub fn plan_id(&self) -> u32 {
        self.plan_id
    }

    /// Feeds one part.
    pub fn insert(&mut self, p: &Proposal) -> Result<PartOutcome, NegotiationError> {
        if p.plan_id != self.plan_id {
            return Err(NegotiationError::WrongPlan);
        }
        let slot = self
            .slots
            .get_mut(usize::from(p.sender))
            .ok_or(NegotiationError::BadSender)?;
        let n = usize::from(p.n_intervals);
        let offset = usize::from(p.offset);
        if n == 0 || n > MAX_INTERVALS {
            return Err(NegotiationError::BadLength);
        }
        if offset % PROPOSAL_PART_LEN != 0
            || offset >= n
            || p.intervals.len() != (n - offset).min(PROPOSAL_PART_LEN)
        {
            return Err(NegotiationError::BadPart);
        }
        if slot.used && p.round < slot.round {
            return Ok(PartOutcome::Stale);
        }
        if !slot.used || p.round > slot.round {
            *slot = Slot {
                used: true,
                complete: false,
                round: p.round,
                crc: p.vector_crc,
                n: p.n_intervals,
                have: 0,
                agreed: p.agreed,
                stable_rounds: p.stable_rounds,
                values: [0; MAX_INTERVALS],
            };
        } else if slot.crc != p.vector_crc || slot.n != p.n_intervals {
            return Err(NegotiationError::Conflict);
        }
        let bit = 1u8 << (offset / PROPOSAL_PART_LEN);
        if slot.have & bit != 0 {
            return if slot.values[offset..offset + p.intervals.len()] == p.intervals[..] {
                Ok(PartOutcome::Duplicate)
            } else {
                Err(NegotiationError::Conflict)
            };
        }
        slot.values[offset..offset + p.intervals.len()].copy_from_slice(&p.intervals);
        slot.have |= bit;
        if slot.have.count_ones() as usize != part_count(n) {
            return Ok(PartOutcome::Stored);
        }
        if vector_crc(&slot.values[..n]) != slot.crc {
            *slot = EMPTY_SLOT;
            return Err(NegotiationError::DigestMismatch);
        }
        slot.complete = true;
        Ok(PartOutcome::Complete)
    }

    /// The latest complete proposal of drone `sender`.
    pub fn latest(&self, sender: u8) -> Option<PeerProposal<'_>> {
        let s = self.slots.get(usize::from(sender))?;
        s.complete.then(|| PeerProposal {
            round: s.round,
            intervals: &s.values[..usize::from(s.n)],
            vector_crc: s.crc,
            agreed: s.agreed,
            stable_rounds: s.stable_rounds,
        })
    }
}
