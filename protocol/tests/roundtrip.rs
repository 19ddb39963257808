//! Round-trip property tests: every message type with random contents goes
//! through payload encoding, framing (signed and unsigned) and the streaming
//! decoder, and comes back bit for bit.

mod common;

use heapless::Vec as HVec;
use proptest::collection::vec;
use proptest::prelude::*;
use protocol::messages::*;
use protocol::plan::{PlanError, PlanField};
use protocol::*;

/// Any bit pattern, NaNs and infinities included: floats travel as bits.
fn any_f32() -> impl Strategy<Value = f32> {
    any::<u32>().prop_map(f32::from_bits)
}

fn drone_state() -> impl Strategy<Value = DroneState> {
    prop_oneof![
        Just(DroneState::Idle),
        Just(DroneState::PlanIncomplete),
        Just(DroneState::Planning),
        Just(DroneState::Negotiating),
        Just(DroneState::Ready),
        Just(DroneState::Flying),
        Just(DroneState::Holding),
        any::<u16>().prop_map(|code| DroneState::Error { code }),
        Just(DroneState::Finished),
        any::<u16>().prop_map(|by_cm| DroneState::Deviating { by_cm }),
    ]
}

fn action() -> impl Strategy<Value = CommandAction> {
    prop_oneof![
        Just(CommandAction::Hold),
        Just(CommandAction::Resume),
        Just(CommandAction::Abort),
        Just(CommandAction::Launch)
    ]
}

fn plan_field() -> impl Strategy<Value = PlanField> {
    (0usize..16).prop_map(|i| {
        use PlanField::*;
        [
            Dt,
            VMax,
            AMax,
            TrackWeight,
            SmoothWeight,
            SpeedSlackWeight,
            AccelSlackWeight,
            MinSeparation,
            Radius,
            VRef,
            StretchFactor,
            Start,
            LeaderP,
            LeaderV,
            Corridor,
            Segments,
        ][i]
    })
}

fn ack_status() -> impl Strategy<Value = AckStatus> {
    let err = prop_oneof![
        Just(PlanError::ZeroPlanId),
        Just(PlanError::WaypointCount),
        Just(PlanError::DroneCount),
        Just(PlanError::DroneIndex),
        Just(PlanError::ContentMismatch),
        plan_field().prop_map(PlanError::NonFinite),
        plan_field().prop_map(PlanError::OutOfRange),
    ];
    prop_oneof![
        Just(AckStatus::Incomplete),
        Just(AckStatus::Complete),
        err.prop_map(AckStatus::Rejected),
        Just(AckStatus::Refused(Refusal::Airborne)),
        Just(AckStatus::Refused(Refusal::StartAway)),
        (any::<u8>(), any::<u16>()).prop_map(|(drones, waypoints)| AckStatus::Refused(
            Refusal::Capacity { drones, waypoints }
        ))
    ]
}

fn params() -> impl Strategy<Value = QpParams> {
    (vec(any_f32(), 10), any::<u16>()).prop_map(|(f, max_rounds)| QpParams {
        v_max: f[0],
        a_max: f[1],
        track_weight: f[2],
        smooth_weight: f[3],
        speed_slack_weight: f[4],
        accel_slack_weight: f[5],
        min_separation: f[6],
        radius: f[7],
        v_ref: f[8],
        stretch_factor: f[9],
        max_rounds,
    })
}

/// Any set of drone indices, from empty to all 256 bits.
fn drone_mask() -> impl Strategy<Value = DroneMask> {
    vec(any::<u8>(), 0..=12).prop_map(|ks| ks.into_iter().fold(DroneMask::EMPTY, |m, k| m.with(k)))
}

/// Any set of uplink message indices the mask holds.
fn message_mask() -> impl Strategy<Value = MessageMask> {
    vec(0..MessageMask::CAPACITY as u8, 0..=12)
        .prop_map(|ks| ks.into_iter().fold(MessageMask::EMPTY, |m, k| m.with(k)))
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (
            drone_state(),
            any::<u32>(),
            any::<u8>(),
            any::<u16>(),
            any::<u32>()
        )
            .prop_map(
                |(state, plan_id, drone_index, round, uptime_ms)| Message::Heartbeat(Heartbeat {
                    state,
                    plan_id,
                    drone_index,
                    round,
                    uptime_ms
                })
            ),
        (
            any::<u32>(),
            drone_mask(),
            any::<u16>(),
            action(),
            any::<u64>()
        )
            .prop_map(|(plan_id, targets, seq, action, start_at)| {
                Message::Command(Command {
                    plan_id,
                    targets,
                    seq,
                    action,
                    start_at,
                })
            }),
        (
            any::<[u8; 3]>(),
            any::<u16>(),
            any::<u32>(),
            params(),
            vec(any_f32(), 5),
            any::<u32>()
        )
            .prop_map(|(b, n_waypoints, plan_id, params, f, content_crc)| {
                Message::PlanHeader(PlanHeader {
                    target: b[0],
                    plan_id,
                    drone_index: b[1],
                    n_drones: b[2],
                    n_waypoints,
                    dt: f[0],
                    params,
                    start: [f[1], f[2], f[3]],
                    content_crc,
                })
            }),
        (
            any::<u8>(),
            any::<u32>(),
            any::<u16>(),
            vec(any_f32(), 0..=WORDS_PER_CHUNK)
        )
            .prop_map(|(target, plan_id, index, w)| Message::PlanChunk(PlanChunk {
                target,
                plan_id,
                index,
                words: HVec::from_slice(&w).unwrap()
            })),
        (any::<u32>(), ack_status(), message_mask()).prop_map(|(plan_id, status, missing)| {
            Message::PlanAck(PlanAck {
                plan_id,
                status,
                missing,
            })
        }),
        (
            any::<u32>(),
            any::<u16>(),
            (any::<u8>(), any::<u16>(), any::<u16>()),
            any::<u32>(),
            drone_mask(),
            any::<u16>(),
            vec(any::<u32>(), 0..=PROPOSAL_PART_LEN)
        )
            .prop_map(
                |(plan_id, round, b, vector_crc, agreed, stable_rounds, v)| {
                    Message::Proposal(Proposal {
                        plan_id,
                        round,
                        sender: b.0,
                        n_intervals: b.1,
                        offset: b.2,
                        vector_crc,
                        agreed,
                        stable_rounds,
                        intervals: HVec::from_slice(&v).unwrap(),
                    })
                }
            ),
        (
            any::<u32>(),
            any::<u16>(),
            any::<u8>(),
            any::<u8>(),
            any::<u32>()
        )
            .prop_map(|(plan_id, round, sender, proposer, vector_crc)| {
                Message::ProposalAck(ProposalAck {
                    plan_id,
                    round,
                    sender,
                    proposer,
                    vector_crc,
                })
            }),
        (
            any::<u32>(),
            any::<u16>(),
            any::<u8>(),
            any::<u16>(),
            any::<u32>()
        )
            .prop_map(
                |(plan_id, round, sender, n_intervals, vector_crc)| Message::Commit(Commit {
                    plan_id,
                    round,
                    sender,
                    n_intervals,
                    vector_crc
                })
            ),
    ]
}

fn payload(msg: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_PAYLOAD_LEN];
    let n = msg.encode_payload(&mut buf).unwrap();
    buf[..n].to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn payload_round_trip(msg in message()) {
        let bytes = payload(&msg);
        prop_assert!(bytes.len() <= msg.id().max_payload_len());
        let back = Message::decode_payload(msg.id(), &bytes).unwrap();
        // Compare bit for bit (NaN != NaN under PartialEq).
        prop_assert_eq!(payload(&back), bytes);
        prop_assert_eq!(back.id(), msg.id());
    }

    #[test]
    fn frame_round_trip(msg in message(), seq: u8, sysid: u8, compid: u8, signed: bool, link: u8, ts in 1u64..(1 << 48)) {
        let mut enc = if signed {
            Encoder::with_signing(sysid, compid, common::key(), link)
        } else {
            Encoder::new(sysid, compid)
        };
        enc.set_seq(seq);
        let bytes = common::encode(&mut enc, &msg, ts);
        let mut dec = if signed { Decoder::with_key(common::key()) } else { Decoder::new() };
        let events = common::decode_all(&mut dec, &bytes);
        prop_assert_eq!(events.len(), 1);
        let frame = events[0].clone().unwrap();
        prop_assert_eq!((frame.seq, frame.sysid, frame.compid), (seq, sysid, compid));
        prop_assert_eq!(payload(&frame.message), payload(&msg));
        match frame.signature {
            Some(s) => {
                prop_assert!(signed && s.verified);
                prop_assert_eq!((s.link_id, s.timestamp.ticks()), (link, ts));
            }
            None => prop_assert!(!signed),
        }
    }

    /// Finite contents also compare equal under `PartialEq`.
    #[test]
    fn finite_messages_compare_equal(msg in message()) {
        let bytes = payload(&msg);
        let back = Message::decode_payload(msg.id(), &bytes).unwrap();
        let has_nan = format!("{msg:?}").contains("NaN");
        if !has_nan {
            prop_assert_eq!(back, msg);
        }
    }
}
