//! A million random and mutated inputs through the decoder and the
//! assemblers, from a seeded xorshift generator so that any failure
//! reproduces. Runs in CI; sized for an unoptimised build.
//!
//! What is asserted:
//! - nothing panics (decoder, plan assembler, proposal assembler);
//! - with a key configured, every accepted frame is bit for bit one of the
//!   frames actually sent (a forgery would have to guess a 48-bit signature);
//! - without a key, a random corruption can pass the 16-bit CRC, so the
//!   property is weaker: every accepted frame is well formed (its message
//!   re-encodes to a payload that decodes to the same bits), and whatever the
//!   assemblers hand out is complete and valid.

mod common;

use std::time::Instant;

use common::*;
use protocol::frame::STX;
use protocol::negotiation::{split_proposal, ProposalMeta};
use protocol::uplink::{AssemblyState, PlanAssembler, PlanUplink, Progress};
use protocol::*;

const ME: u8 = 9;
const PLAN_ID: u32 = 77;
/// Length of the corpus's interval vectors.
const CORPUS_INTERVALS: usize = 59;

fn payload_bytes(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_PAYLOAD_LEN];
    let n = m.encode_payload(&mut buf).unwrap();
    buf[..n].to_vec()
}

/// Messages worth sending: the full uplink of two plans, proposals, and one
/// of every other type.
fn corpus() -> (Vec<Message>, DronePlan, DronePlan) {
    let plan_a = sample_plan(PLAN_ID, 3, 40, 6);
    // The embedded profile's largest plan, whatever the build's profile,
    // so that the mix of frame types (and the acceptance rate below) is
    // the same in both.
    let small = protocol::capacity::EMBEDDED;
    let plan_b = sample_plan(PLAN_ID + 1, 2, small.waypoints, small.drones);
    let mut msgs: Vec<Message> = sample_messages().to_vec();
    for plan in [&plan_a, &plan_b] {
        let up = PlanUplink::new(plan, ME).unwrap();
        msgs.extend((0..up.message_count()).map(|i| up.message(i).unwrap()));
    }
    let codes: Vec<u32> = (0..CORPUS_INTERVALS as u32)
        .map(|i| (0.4f32 * (1.0 + i as f32 * 1e-4)).to_bits())
        .collect();
    for sender in 0..3u8 {
        let meta = ProposalMeta {
            plan_id: PLAN_ID,
            round: 1,
            sender,
            agreed: DroneMask::from_u64(1),
            stable_rounds: 0,
        };
        msgs.extend(split_proposal(meta, &codes).unwrap().map(Message::Proposal));
    }
    (msgs, plan_a, plan_b)
}

/// Applies one to four random mutations.
fn mutate(rng: &mut Rng, bytes: &mut Vec<u8>) {
    for _ in 0..1 + rng.below(4) {
        let len = bytes.len();
        match rng.below(7) {
            0 if len > 0 => {
                let i = rng.below(len);
                bytes[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                bytes[i] = rng.byte();
            }
            2 => {
                let b = if rng.chance(3) { STX } else { rng.byte() };
                bytes.insert(rng.below(len + 1), b);
            }
            3 if len > 0 => {
                bytes.remove(rng.below(len));
            }
            4 if len > 0 => bytes.truncate(rng.below(len)),
            5 if len > 1 => {
                let a = rng.below(len);
                let b = a + rng.below(len - a).min(64);
                let slice = bytes[a..b].to_vec();
                let at = rng.below(bytes.len() + 1);
                bytes.splice(at..at, slice);
            }
            _ => {
                // A burst of noise.
                let at = rng.below(len + 1);
                let noise: Vec<u8> = (0..rng.below(16)).map(|_| rng.byte()).collect();
                bytes.splice(at..at, noise);
            }
        }
    }
}

fn random_bytes(rng: &mut Rng, out: &mut Vec<u8>) {
    out.clear();
    for _ in 0..rng.below(48) {
        out.push(if rng.chance(8) { STX } else { rng.byte() });
    }
}

/// Feeds `input` in random chunk sizes and hands every event to `sink`.
fn feed(
    rng: &mut Rng,
    dec: &mut Decoder,
    input: &[u8],
    mut sink: impl FnMut(Result<Frame, DecodeError>),
) {
    let mut rest = input;
    while !rest.is_empty() {
        let n = if rng.chance(2) {
            rest.len()
        } else {
            1 + rng.below(rest.len().min(40))
        };
        let (head, tail) = rest.split_at(n);
        for e in dec.feed(head) {
            sink(e);
        }
        rest = tail;
    }
}

/// Hands a decoded message to the assemblers and checks whatever they
/// complete (only then, to keep the loop cheap).
fn assemble(msg: &Message, plans: &mut PlanAssembler, parts_ok: &mut usize) -> Option<DronePlan> {
    match msg {
        // A receiver negotiating the corpus's 59 intervals checks each part's
        // shape before merging it; a part that passes fits its slice.
        Message::Proposal(p) => {
            if p.check_shape(CORPUS_INTERVALS).is_ok() {
                *parts_ok += 1;
                let end = usize::from(p.offset) + p.intervals.len();
                assert!(end <= CORPUS_INTERVALS);
            }
            None
        }
        _ => match plans.handle(msg) {
            Ok(Progress::Complete) => {
                let plan = plans.plan().expect("complete plan").clone();
                assert!(
                    plan.validate().is_ok(),
                    "assembler handed out an invalid plan"
                );
                Some(plan)
            }
            _ => {
                assert!(plans.plan().is_none() || plans.state() == AssemblyState::Complete);
                None
            }
        },
    }
}

#[test]
fn half_a_million_signed_inputs_accept_only_sent_frames() {
    const INPUTS: usize = 500_000;
    let start = Instant::now();
    let mut rng = Rng::new(0x5157_0001);
    let (msgs, plan_a, plan_b) = corpus();
    // Sign every message once; the timestamp identifies the original.
    let mut originals: Vec<(Vec<u8>, Message)> = Vec::new();
    let mut encs = [
        Encoder::with_signing(1, 1, key(), 0),
        Encoder::with_signing(2, 1, key(), 1),
    ];
    for (i, m) in msgs.iter().enumerate() {
        let bytes = encode(&mut encs[i % 2], m, 1_000 + i as u64);
        originals.push((bytes, m.clone()));
    }
    let mut plans = PlanAssembler::new(ME);
    let mut parts_ok = 0usize;
    let mut input = Vec::new();
    let (mut accepted, mut rejected, mut completed) = (0usize, 0usize, 0usize);
    for k in 0..INPUTS {
        if k % 5 == 0 {
            random_bytes(&mut rng, &mut input);
        } else {
            input.clear();
            for _ in 0..1 + rng.below(2) {
                input.extend_from_slice(&originals[rng.below(originals.len())].0);
            }
            mutate(&mut rng, &mut input);
        }
        // A fresh decoder, so that unmodified originals stay acceptable.
        let mut dec = Decoder::with_key(key());
        feed(&mut rng, &mut dec, &input, |e| match e {
            Ok(frame) => {
                accepted += 1;
                let ts = frame.signature.expect("signed").timestamp.ticks();
                let (bytes, msg) = &originals[(ts - 1_000) as usize];
                assert!(frame.signature.unwrap().verified);
                assert_eq!(
                    payload_bytes(&frame.message),
                    payload_bytes(msg),
                    "accepted a frame never sent"
                );
                assert_eq!((frame.sysid, frame.seq), (bytes[5], bytes[4]));
                if let Some(p) = assemble(&frame.message, &mut plans, &mut parts_ok) {
                    assert!(p == plan_a || p == plan_b, "assembled a plan never sent");
                    completed += 1;
                }
            }
            Err(_) => rejected += 1,
        });
    }
    assert!(
        accepted > INPUTS / 10 && rejected > INPUTS / 10,
        "accepted {accepted}, rejected {rejected}"
    );
    assert!(completed >= 1);
    assert!(parts_ok > 0, "no proposal part got through");
    assert_eq!(plans.plan(), Some(&plan_b), "the newest plan got through");
    assert_eq!(plans.plan(), Some(&plan_b), "the newest plan got through");
    eprintln!(
        "signed: {INPUTS} inputs, {accepted} frames accepted, {rejected} rejected, {:?}",
        start.elapsed()
    );
}

#[test]
fn half_a_million_unsigned_inputs_yield_only_well_formed_frames() {
    const INPUTS: usize = 500_000;
    let start = Instant::now();
    let mut rng = Rng::new(0x5157_0002);
    let (msgs, _, _) = corpus();
    let mut enc = Encoder::new(1, 1);
    let originals: Vec<Vec<u8>> = msgs.iter().map(|m| encode(&mut enc, m, 0)).collect();
    let sent: std::collections::HashSet<Vec<u8>> = msgs.iter().map(payload_bytes).collect();
    let mut corrupt_but_crc_valid = 0usize;
    let mut dec = Decoder::new();
    let mut plans = PlanAssembler::new(ME);
    let mut parts_ok = 0usize;
    let mut input = Vec::new();
    let (mut accepted, mut rejected) = (0usize, 0usize);
    for k in 0..INPUTS {
        if k % 2 == 0 {
            random_bytes(&mut rng, &mut input);
        } else {
            input.clear();
            for _ in 0..1 + rng.below(2) {
                input.extend_from_slice(&originals[rng.below(originals.len())]);
            }
            mutate(&mut rng, &mut input);
        }
        feed(&mut rng, &mut dec, &input, |e| match e {
            Ok(frame) => {
                accepted += 1;
                let bytes = payload_bytes(&frame.message);
                assert!(bytes.len() <= frame.message.id().max_payload_len());
                let again =
                    Message::decode_payload(frame.message.id(), &bytes).expect("re-decodes");
                assert_eq!(payload_bytes(&again), bytes);
                corrupt_but_crc_valid += usize::from(!sent.contains(&bytes));
                assemble(&frame.message, &mut plans, &mut parts_ok);
            }
            Err(_) => rejected += 1,
        });
        // The buffer never holds more than one frame's worth.
        assert!(dec.buffered() < MAX_FRAME_LEN);
    }
    assert!(
        accepted > INPUTS / 8 && rejected > INPUTS / 8,
        "accepted {accepted}, rejected {rejected}"
    );
    eprintln!(
        "unsigned: {INPUTS} inputs, {accepted} frames accepted ({corrupt_but_crc_valid} of them corrupted \
         yet CRC-valid), {rejected} rejected, {:?}",
        start.elapsed()
    );
}
