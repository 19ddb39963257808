//! Time-reallocation messages between drones: splitting an interval vector
//! Δt into [`Proposal`] parts, and the shape check a receiver applies to
//! every part ([`Proposal::check_shape`]). The receiver merges each part on
//! its own (max-consensus needs no reassembly: `onboard::negotiation`).
//!
//! The interval codes are opaque `u32`s carried bit for bit, so whatever the
//! onboard algorithm adopts (raw `f32::to_bits` of Δt_i, or an integer
//! stretch exponent) every drone sees exactly the same bits.

use heapless::Vec;

use crate::capacity::MAX_DRONES;
use crate::crc::Crc32;
use crate::messages::{DroneMask, Proposal, MAX_INTERVALS, PROPOSAL_PART_LEN, WIRE_MAX_INTERVALS};

/// Most parts one proposal needs in this build (2 for 63 intervals, 14
/// for 511).
pub const MAX_PROPOSAL_PARTS: usize = MAX_INTERVALS.div_ceil(PROPOSAL_PART_LEN);
/// Most parts of the longest vector the wire carries.
pub const WIRE_MAX_PROPOSAL_PARTS: usize = WIRE_MAX_INTERVALS.div_ceil(PROPOSAL_PART_LEN);
// Lengths and offsets travel as u16.
const _: () = assert!(WIRE_MAX_INTERVALS <= u16::MAX as usize);
const _: () = assert!(MAX_INTERVALS <= WIRE_MAX_INTERVALS);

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
    /// Vector empty, longer than [`MAX_INTERVALS`], or not the length the
    /// receiver negotiates.
    BadLength,
    /// Sender index ≥ [`MAX_DRONES`].
    BadSender,
    /// Offset not at a part boundary, or the part's length does not match it.
    BadPart,
}

impl core::fmt::Display for NegotiationError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            NegotiationError::BadLength => "interval vector empty, too long or of another length",
            NegotiationError::BadSender => "sender index out of range",
            NegotiationError::BadPart => "part offset or length inconsistent",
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
            n_intervals: self.intervals.len() as u16,
            offset: offset as u16,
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

impl Proposal {
    /// Checks this part against a vector of `n` intervals (what the
    /// receiver negotiates: its own plan's N − 1): the announced length is
    /// `n`, the offset is a part boundary inside the vector, and the part
    /// holds exactly what the offset leaves, up to [`PROPOSAL_PART_LEN`];
    /// the sender is a drone index. Values are the receiver's to judge.
    pub fn check_shape(&self, n: usize) -> Result<(), NegotiationError> {
        if n == 0 || n > MAX_INTERVALS || usize::from(self.n_intervals) != n {
            return Err(NegotiationError::BadLength);
        }
        if usize::from(self.sender) >= MAX_DRONES {
            return Err(NegotiationError::BadSender);
        }
        let offset = usize::from(self.offset);
        if offset % PROPOSAL_PART_LEN != 0
            || offset >= n
            || self.intervals.len() != (n - offset).min(PROPOSAL_PART_LEN)
        {
            return Err(NegotiationError::BadPart);
        }
        Ok(())
    }
}
