//! Time-reallocation proposals: split into parts, carried through frames,
//! reassembled bit for bit in any order; stale, conflicting and mismatched
//! parts are handled.

mod common;

use common::*;
use proptest::prelude::*;
use protocol::messages::*;
use protocol::negotiation::*;
use protocol::*;

fn meta(round: u16, sender: u8) -> ProposalMeta {
    ProposalMeta {
        plan_id: 7,
        round,
        sender,
        agreed: DroneMask(0b101),
        stable_rounds: 3,
    }
}

fn through_frames(p: Proposal) -> Proposal {
    let mut enc = Encoder::new(2, 1);
    let mut dec = Decoder::new();
    let bytes = encode(&mut enc, &Message::Proposal(p), 0);
    match decode_all(&mut dec, &bytes).remove(0).unwrap().message {
        Message::Proposal(p) => p,
        other => panic!("{other:?}"),
    }
}

proptest! {
    /// Any codes — including NaN and signalling-NaN bit patterns when the
    /// codes are raw f32 bits — come back identical, whatever the part order.
    #[test]
    fn vectors_round_trip_bit_exact(codes in proptest::collection::vec(any::<u32>(), 1..=MAX_INTERVALS), reverse: bool) {
        let parts: Vec<Proposal> = split_proposal(meta(4, 3), &codes).unwrap().map(through_frames).collect();
        prop_assert_eq!(parts.len(), part_count(codes.len()));
        let mut asm = ProposalAssembler::new(7);
        let order: Vec<usize> = if reverse { (0..parts.len()).rev().collect() } else { (0..parts.len()).collect() };
        for (k, &j) in order.iter().enumerate() {
            let expected = if k + 1 == parts.len() { PartOutcome::Complete } else { PartOutcome::Stored };
            prop_assert_eq!(asm.insert(&parts[j]).unwrap(), expected);
        }
        let got = asm.latest(3).unwrap();
        prop_assert_eq!(got.intervals, &codes[..]);
        prop_assert_eq!((got.round, got.agreed, got.stable_rounds), (4, DroneMask(0b101), 3));
        prop_assert_eq!(got.vector_crc, vector_crc(&codes));
    }
}

#[test]
fn full_vector_takes_two_parts_that_fit_a_frame() {
    let codes: Vec<u32> = (0..MAX_INTERVALS as u32)
        .map(|i| (0.4f32 + i as f32).to_bits())
        .collect();
    let parts = split_proposal(meta(1, 0), &codes).unwrap();
    assert_eq!(parts.num_parts(), 2);
    assert_eq!(MAX_PROPOSAL_PARTS, 2);
    for p in parts {
        let mut buf = [0u8; MAX_PAYLOAD_LEN];
        assert!(Message::Proposal(p).encode_payload(&mut buf).unwrap() <= MAX_PAYLOAD_LEN);
    }
}

#[test]
fn incomplete_vectors_are_not_handed_out() {
    let codes: Vec<u32> = (0..60).collect();
    let parts: Vec<Proposal> = split_proposal(meta(1, 2), &codes).unwrap().collect();
    let mut asm = ProposalAssembler::new(7);
    assert_eq!(asm.insert(&parts[1]), Ok(PartOutcome::Stored));
    assert_eq!(asm.insert(&parts[1]), Ok(PartOutcome::Duplicate));
    assert!(asm.latest(2).is_none());
    assert_eq!(asm.insert(&parts[0]), Ok(PartOutcome::Complete));
    assert_eq!(asm.latest(2).unwrap().intervals, &codes[..]);
    assert_eq!(asm.insert(&parts[0]), Ok(PartOutcome::Duplicate));
}

#[test]
fn rounds_replace_and_stale_parts_are_ignored() {
    let old: Vec<u32> = vec![1; 50];
    let new: Vec<u32> = vec![2; 50];
    let old_parts: Vec<Proposal> = split_proposal(meta(1, 0), &old).unwrap().collect();
    let new_parts: Vec<Proposal> = split_proposal(meta(2, 0), &new).unwrap().collect();
    let mut asm = ProposalAssembler::new(7);
    for p in &old_parts {
        asm.insert(p).unwrap();
    }
    assert_eq!(asm.insert(&new_parts[0]), Ok(PartOutcome::Stored));
    // A late part of round 1 can no longer mix into round 2.
    assert_eq!(asm.insert(&old_parts[1]), Ok(PartOutcome::Stale));
    assert!(asm.latest(0).is_none());
    assert_eq!(asm.insert(&new_parts[1]), Ok(PartOutcome::Complete));
    assert_eq!(asm.latest(0).unwrap().intervals, &new[..]);
    assert_eq!(asm.latest(0).unwrap().round, 2);
}

#[test]
fn inconsistent_parts_are_refused() {
    let codes: Vec<u32> = (0..50).collect();
    let parts: Vec<Proposal> = split_proposal(meta(1, 0), &codes).unwrap().collect();
    let mut asm = ProposalAssembler::new(7);
    asm.insert(&parts[0]).unwrap();

    // Another vector in the same round.
    let other: Vec<u32> = (100..150).collect();
    let other_parts: Vec<Proposal> = split_proposal(meta(1, 0), &other).unwrap().collect();
    assert_eq!(asm.insert(&other_parts[1]), Err(NegotiationError::Conflict));

    let mut p = parts[1].clone();
    p.plan_id = 8;
    assert_eq!(asm.insert(&p), Err(NegotiationError::WrongPlan));
    let mut p = parts[1].clone();
    p.sender = MAX_DRONES as u8;
    assert_eq!(asm.insert(&p), Err(NegotiationError::BadSender));
    let mut p = parts[1].clone();
    p.offset = 3;
    assert_eq!(asm.insert(&p), Err(NegotiationError::BadPart));
    let mut p = parts[1].clone();
    p.intervals.pop();
    assert_eq!(asm.insert(&p), Err(NegotiationError::BadPart));
    let mut p = parts[1].clone();
    p.n_intervals = 0;
    assert_eq!(asm.insert(&p), Err(NegotiationError::BadLength));

    // Right shape, wrong contents: caught by the digest, nothing handed out.
    let mut p = parts[1].clone();
    p.intervals[0] ^= 1;
    assert_eq!(asm.insert(&p), Err(NegotiationError::DigestMismatch));
    assert!(asm.latest(0).is_none());
    // Starting again works.
    for p in &parts {
        asm.insert(p).unwrap();
    }
    assert_eq!(asm.latest(0).unwrap().intervals, &codes[..]);
}

#[test]
fn split_rejects_bad_lengths() {
    assert_eq!(
        split_proposal(meta(0, 0), &[]).unwrap_err(),
        NegotiationError::BadLength
    );
    assert_eq!(
        split_proposal(meta(0, 0), &[0; MAX_INTERVALS + 1]).unwrap_err(),
        NegotiationError::BadLength
    );
}

#[test]
fn peers_are_kept_apart() {
    let mut asm = ProposalAssembler::new(7);
    for sender in 0..MAX_DRONES as u8 {
        let codes: Vec<u32> = (0..63).map(|i| i * 100 + sender as u32).collect();
        for p in split_proposal(meta(1, sender), &codes).unwrap() {
            asm.insert(&p).unwrap();
        }
    }
    for sender in 0..MAX_DRONES as u8 {
        let got = asm.latest(sender).unwrap().intervals;
        assert!(got
            .iter()
            .enumerate()
            .all(|(i, &v)| v == i as u32 * 100 + sender as u32));
    }
    assert!(asm.latest(MAX_DRONES as u8).is_none());
}
