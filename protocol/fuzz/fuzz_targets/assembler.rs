//! Arbitrary sequences of plan and proposal payloads into the plan
//! assembler and the proposal shape check. Payloads skip the frame layer
//! (no CRC to guess), so the fuzzer reaches the reassembly logic directly.
//! Run: `cargo +nightly fuzz run assembler`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::messages::{AckStatus, MessageId, Refusal};
use protocol::uplink::PlanAssembler;
use protocol::Message;

fuzz_target!(|data: &[u8]| {
    let mut plans = PlanAssembler::new(7);
    let mut rest = data;
    // Records: [message selector, payload length, payload...].
    while let [sel, len, tail @ ..] = rest {
        let len = usize::from(*len).min(tail.len());
        let (payload, next) = tail.split_at(len);
        rest = next;
        let id = MessageId::ALL[usize::from(*sel) % MessageId::ALL.len()];
        let Ok(msg) = Message::decode_payload(id, payload) else { continue };
        match &msg {
            Message::Proposal(p) => {
                // A part that passes fits inside the vector it announces.
                let n = usize::from(p.n_intervals);
                if p.check_shape(n).is_ok() {
                    assert!(usize::from(p.offset) + p.intervals.len() <= n);
                }
            }
            other => {
                let _ = plans.handle(other);
            }
        }
        if let Some(plan) = plans.plan() {
            assert!(plan.validate().is_ok(), "invalid plan handed out");
        }
        if let Some(ack) = plans.ack() {
            assert_eq!(ack.plan_id, plans.plan_id());
            // A capacity refusal (v4) names this build's capacity and
            // hands nothing out.
            if let AckStatus::Refused(r @ Refusal::Capacity { .. }) = ack.status {
                assert_eq!(r, Refusal::BUILD_CAPACITY);
                assert!(plans.plan().is_none());
            }
        }
    }
});
