//! Maximal field values through the real encoder and decoder and into the
//! receivers' checks: a round, sequence number, plan id, index or count at
//! its type's maximum is carried bit for bit and then refused, never wrapped,
//! and nothing panics. Run these in a debug build too (`cargo test -p
//! protocol`), where an arithmetic overflow panics.

use heapless::Vec;
use protocol::negotiation::NegotiationError;
use protocol::uplink::{PlanAssembler, UplinkError};
use protocol::{
    AckStatus, Command, CommandAction, Commit, Decoder, DroneMask, DroneState, EncodeError,
    Encoder, Heartbeat, Message, MessageMask, PlanAck, PlanChunk, PlanHeader, Proposal, QpParams,
    SigningKey, Timestamp, MAX_FRAME_LEN,
};

/// Encodes `msg` and decodes it again; the one frame's message.
fn through_the_wire(msg: &Message) -> Message {
    let mut enc = Encoder::new(9, 1);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = enc.encode(msg, Timestamp::from_ticks(0), &mut buf).unwrap();
    let mut dec = Decoder::new();
    let mut got: std::vec::Vec<Message> = std::vec::Vec::new();
    for ev in dec.feed(&buf[..n]) {
        got.push(ev.unwrap().message);
    }
    assert_eq!(got.len(), 1);
    got.pop().unwrap()
}

fn maximal_proposal() -> Proposal {
    let mut intervals = Vec::new();
    while intervals.push(u32::MAX).is_ok() {}
    Proposal {
        plan_id: u32::MAX,
        round: u16::MAX,
        sender: u8::MAX,
        n_intervals: u16::MAX,
        offset: u16::MAX,
        vector_crc: u32::MAX,
        agreed: DroneMask::ALL,
        stable_rounds: u16::MAX,
        intervals,
    }
}

fn params() -> QpParams {
    QpParams {
        v_max: 4.0,
        a_max: 0.4,
        track_weight: 1.0,
        smooth_weight: 1.0,
        speed_slack_weight: 10.0,
        accel_slack_weight: 10.0,
        min_separation: 1.0,
        radius: 0.16,
        v_ref: 3.0,
        stretch_factor: 1.0001,
        max_rounds: u16::MAX,
    }
}

fn header(plan_id: u32, n_waypoints: u16, n_drones: u8, drone_index: u8) -> PlanHeader {
    PlanHeader {
        target: 1,
        plan_id,
        drone_index,
        n_drones,
        n_waypoints,
        dt: 0.4,
        params: params(),
        start: [0.0; 3],
        content_crc: u32::MAX,
    }
}

#[test]
fn maximal_fields_cross_the_wire_bit_for_bit() {
    let mut words = Vec::new();
    while words.push(f32::MAX).is_ok() {}
    let messages = [
        Message::Proposal(maximal_proposal()),
        Message::Commit(Commit {
            plan_id: u32::MAX,
            round: u16::MAX,
            sender: u8::MAX,
            n_intervals: u16::MAX,
            vector_crc: u32::MAX,
        }),
        Message::Command(Command {
            plan_id: u32::MAX,
            targets: DroneMask::ALL,
            seq: u16::MAX,
            action: CommandAction::Launch,
            start_at: u64::MAX,
        }),
        Message::Heartbeat(Heartbeat {
            state: DroneState::Idle,
            plan_id: u32::MAX,
            drone_index: u8::MAX,
            round: u16::MAX,
            uptime_ms: u32::MAX,
        }),
        Message::PlanChunk(PlanChunk {
            target: u8::MAX,
            plan_id: u32::MAX,
            index: u16::MAX,
            words,
        }),
        Message::PlanHeader(header(u32::MAX, u16::MAX, u8::MAX, u8::MAX)),
        Message::PlanAck(PlanAck {
            plan_id: u32::MAX,
            status: AckStatus::Incomplete,
            missing: MessageMask::ALL,
        }),
    ];
    for m in &messages {
        assert_eq!(&through_the_wire(m), m);
    }
}

#[test]
fn maximal_proposal_parts_are_refused() {
    // Every field at its maximum: sender 255, n_intervals and offset 65535.
    let p = maximal_proposal();
    assert_eq!(p.check_shape(255), Err(NegotiationError::BadLength));
    assert_eq!(
        p.check_shape(usize::from(u16::MAX)),
        Err(NegotiationError::BadLength),
        "longer than this build negotiates"
    );
    assert_eq!(
        p.check_shape(protocol::messages::MAX_INTERVALS),
        Err(NegotiationError::BadLength)
    );
    let p = Proposal {
        n_intervals: 29,
        ..p
    };
    assert_eq!(p.check_shape(29), Err(NegotiationError::BadSender));
    // A plausible length and sender, an offset past it.
    let p = Proposal { sender: 1, ..p };
    assert_eq!(p.check_shape(29), Err(NegotiationError::BadPart));
    // Offset 0 of a 29-long vector needs 29 values, not PROPOSAL_PART_LEN.
    let p = Proposal { offset: 0, ..p };
    assert_eq!(p.check_shape(29), Err(NegotiationError::BadPart));
}

#[test]
fn maximal_plan_dimensions_and_chunk_index_are_refused() {
    let mut a = PlanAssembler::new(1);
    // N = 65535, M = index = 255 and plan id u32::MAX: past what the wire
    // describes, refused by the dimension check.
    let r = a.handle(&Message::PlanHeader(header(
        u32::MAX,
        u16::MAX,
        u8::MAX,
        u8::MAX,
    )));
    assert!(matches!(r, Err(UplinkError::Rejected(_))), "{r:?}");
    // A plausible plan, then a chunk index of 65535 (word 65535 × WORDS_PER_CHUNK).
    let mut a = PlanAssembler::new(1);
    a.handle(&Message::PlanHeader(header(5, 4, 1, 0))).unwrap();
    let missing = a.missing();
    let mut words = Vec::new();
    let _ = words.push(1.0);
    let chunk = PlanChunk {
        target: 1,
        plan_id: 5,
        index: u16::MAX,
        words,
    };
    assert_eq!(
        a.handle(&through_the_wire(&Message::PlanChunk(chunk))),
        Err(UplinkError::BadChunk)
    );
    assert_eq!(a.missing(), missing, "nothing stored");
}

#[test]
fn signing_timestamps_at_the_end_of_the_clock_saturate() {
    let key = SigningKey::new([7; 32]);
    let mut enc = Encoder::with_signing(3, 1, key.clone(), 0);
    let msg = Message::Commit(Commit {
        plan_id: 1,
        round: 0,
        sender: 0,
        n_intervals: 2,
        vector_crc: 0,
    });
    let mut first = [0u8; MAX_FRAME_LEN];
    // u64::MAX µs-ticks clamp to the 48-bit wire field's maximum.
    let now = Timestamp::from_ticks(u64::MAX);
    assert_eq!(now.ticks(), Timestamp::MAX_TICKS);
    let n = enc.encode(&msg, now, &mut first).unwrap();
    let mut second = [0u8; MAX_FRAME_LEN];
    assert_eq!(
        enc.encode(&msg, now, &mut second),
        Err(EncodeError::TimestampExhausted)
    );
    let mut dec = Decoder::with_key(key);
    dec.set_time(Timestamp::from_ticks(u64::MAX));
    let f = dec.feed(&first[..n]).next().unwrap().unwrap();
    assert_eq!(f.signature.unwrap().timestamp.ticks(), Timestamp::MAX_TICKS);
    // The same frame again is a replay, at the top of the clock too.
    assert!(dec.feed(&first[..n]).next().unwrap().is_err());
}
