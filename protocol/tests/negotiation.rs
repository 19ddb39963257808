//! Time-reallocation proposals: split into parts, carried through frames
//! bit for bit, and every part's shape checked as a receiver checks it.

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
        agreed: DroneMask::from_u64(0b101),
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
    /// codes are raw f32 bits — come back identical through frames, part
    /// by part, and every part passes the receiver's shape check.
    #[test]
    fn vectors_round_trip_bit_exact(codes in proptest::collection::vec(any::<u32>(), 1..=MAX_INTERVALS)) {
        let parts: Vec<Proposal> = split_proposal(meta(4, 3), &codes).unwrap().map(through_frames).collect();
        prop_assert_eq!(parts.len(), part_count(codes.len()));
        let mut back = Vec::new();
        for p in &parts {
            prop_assert_eq!(p.check_shape(codes.len()), Ok(()));
            prop_assert_eq!(usize::from(p.offset), back.len());
            prop_assert_eq!((p.round, p.agreed, p.stable_rounds), (4, DroneMask::from_u64(0b101), 3));
            prop_assert_eq!(p.vector_crc, vector_crc(&codes));
            back.extend_from_slice(&p.intervals);
        }
        prop_assert_eq!(back, codes);
    }
}

#[test]
fn full_vector_takes_the_most_parts_that_fit_a_frame() {
    let codes: Vec<u32> = (0..MAX_INTERVALS as u32)
        .map(|i| (0.4f32 + i as f32).to_bits())
        .collect();
    // The widest mask and sender: every part must still fit a frame.
    let mut full = meta(1, 0);
    full.sender = u8::MAX;
    full.agreed = DroneMask::ALL;
    let parts = split_proposal(full, &codes).unwrap();
    assert_eq!(parts.num_parts(), MAX_INTERVALS.div_ceil(PROPOSAL_PART_LEN));
    assert_eq!(parts.num_parts(), MAX_PROPOSAL_PARTS);
    for p in parts {
        let mut buf = [0u8; MAX_PAYLOAD_LEN];
        assert!(Message::Proposal(p).encode_payload(&mut buf).unwrap() <= MAX_PAYLOAD_LEN);
    }
}

#[test]
fn misshapen_parts_are_refused() {
    let codes: Vec<u32> = (0..50).collect();
    let parts: Vec<Proposal> = split_proposal(meta(1, 0), &codes).unwrap().collect();
    assert!(parts.iter().all(|p| p.check_shape(50).is_ok()));
    // A vector of another length than the receiver negotiates.
    assert_eq!(parts[1].check_shape(49), Err(NegotiationError::BadLength));
    assert_eq!(parts[1].check_shape(0), Err(NegotiationError::BadLength));
    let mut p = parts[1].clone();
    p.sender = MAX_DRONES as u8;
    assert_eq!(p.check_shape(50), Err(NegotiationError::BadSender));
    let mut p = parts[1].clone();
    p.offset = 3;
    assert_eq!(p.check_shape(50), Err(NegotiationError::BadPart));
    let mut p = parts[1].clone();
    p.offset = 2 * PROPOSAL_PART_LEN as u16;
    assert_eq!(p.check_shape(50), Err(NegotiationError::BadPart));
    let mut p = parts[1].clone();
    p.intervals.pop();
    assert_eq!(p.check_shape(50), Err(NegotiationError::BadPart));
    let mut p = parts[0].clone();
    p.n_intervals = 0;
    assert_eq!(p.check_shape(50), Err(NegotiationError::BadLength));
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
