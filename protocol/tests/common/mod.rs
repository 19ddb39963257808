//! Shared test fixtures: sample messages, a full-size plan, a seeded PRNG.
#![allow(dead_code)]

use heapless::Vec;
use protocol::messages::{PROPOSAL_PART_LEN, WORDS_PER_CHUNK};
use protocol::*;

/// xorshift64*: tiny, seeded, good enough to drive fuzz-style tests.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    pub fn byte(&mut self) -> u8 {
        (self.next_u64() >> 32) as u8
    }
    pub fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }
    /// A float in [-100, 100).
    pub fn f32(&mut self) -> f32 {
        ((self.next_u64() >> 40) as f32 / (1u64 << 24) as f32) * 200.0 - 100.0
    }
}

pub fn params() -> QpParams {
    QpParams {
        v_max: 4.0,
        a_max: 0.4,
        track_weight: 10.0,
        smooth_weight: 1.0,
        speed_slack_weight: 1.0,
        accel_slack_weight: 100.0,
        min_separation: 0.5,
        radius: 0.16,
        v_ref: 3.5,
        stretch_factor: 1.0001,
        max_rounds: 20,
    }
}

/// A valid plan with `n` waypoints and `m` drones whose every used value is
/// distinct (so a misplaced word changes the plan).
pub fn sample_plan(plan_id: u32, drone_index: u8, n: usize, m: usize) -> DronePlan {
    let mut p = DronePlan::zeroed();
    p.plan_id = plan_id;
    p.drone_index = drone_index;
    p.n_waypoints = n as u16;
    p.n_drones = m as u8;
    p.dt = 0.4;
    p.params = params();
    p.start = [-2.0 + drone_index as f32, 0.5, 2.0];
    let mut k = 1.0f32;
    let mut next = || {
        k += 1.0;
        k * 0.01
    };
    for i in 0..n {
        p.leader_p[i] = [next(), next(), next()];
        p.leader_v[i] = [next(), next(), next()];
        p.corridor[i] = next();
    }
    for j in 0..m {
        p.segments[j] = [next(), next(), next(), next()];
    }
    p
}

/// One sample of every message type, with fixed contents (golden bytes).
pub fn sample_messages() -> [Message; 8] {
    let mut words: Vec<f32, WORDS_PER_CHUNK> = Vec::new();
    for i in 0..WORDS_PER_CHUNK {
        words.push(i as f32 * 0.25 - 3.0).unwrap();
    }
    let mut intervals: Vec<u32, PROPOSAL_PART_LEN> = Vec::new();
    for i in 0..PROPOSAL_PART_LEN as u32 {
        intervals.push(0.4f32.to_bits() + i).unwrap();
    }
    [
        Message::Heartbeat(Heartbeat {
            state: DroneState::Error { code: 513 },
            plan_id: 7,
            drone_index: 2,
            round: 300,
            uptime_ms: 123_456,
        }),
        Message::Command(Command {
            plan_id: 7,
            // Drones 0, 1, 3 and 40: a mask wider than v3's u16.
            targets: DroneMask::from_u64(0b1011 | 1 << 40),
            seq: 9,
            action: CommandAction::Hold,
            start_at: 0,
        }),
        Message::PlanHeader(PlanHeader {
            target: 12,
            plan_id: 7,
            drone_index: 2,
            n_drones: 4,
            n_waypoints: 300,
            dt: 0.4,
            params: params(),
            start: [-2.0, 2.0, 2.0],
            content_crc: 0xDEAD_BEEF,
        }),
        Message::PlanChunk(PlanChunk {
            target: 12,
            plan_id: 7,
            index: 3,
            words,
        }),
        Message::PlanAck(PlanAck {
            plan_id: 7,
            status: AckStatus::Incomplete,
            missing: MessageMask::from_u64(0b1010_0001 | 1 << 45),
        }),
        Message::Proposal(Proposal {
            plan_id: 7,
            round: 5,
            sender: 1,
            n_intervals: 299,
            offset: 156,
            vector_crc: 0x0102_0304,
            agreed: DroneMask::from_u64(0b0011),
            stable_rounds: 2,
            intervals,
        }),
        Message::ProposalAck(ProposalAck {
            plan_id: 7,
            round: 5,
            sender: 3,
            proposer: 1,
            vector_crc: 0x0102_0304,
        }),
        Message::Commit(Commit {
            plan_id: 7,
            round: 20,
            sender: 0,
            n_intervals: 299,
            vector_crc: 0x0A0B_0C0D,
        }),
    ]
}

/// The largest encoding of every message type: maximal varints, full
/// vectors, the largest enum variants.
pub fn worst_case_messages() -> [Message; 8] {
    let mut words: Vec<f32, WORDS_PER_CHUNK> = Vec::new();
    while words.push(f32::MAX).is_ok() {}
    let mut intervals: Vec<u32, PROPOSAL_PART_LEN> = Vec::new();
    while intervals.push(u32::MAX).is_ok() {}
    let p = QpParams {
        max_rounds: u16::MAX,
        ..params()
    };
    [
        Message::Heartbeat(Heartbeat {
            state: DroneState::Error { code: u16::MAX },
            plan_id: u32::MAX,
            drone_index: u8::MAX,
            round: u16::MAX,
            uptime_ms: u32::MAX,
        }),
        Message::Command(Command {
            plan_id: u32::MAX,
            targets: DroneMask::ALL,
            seq: u16::MAX,
            action: CommandAction::Launch,
            start_at: u64::MAX,
        }),
        Message::PlanHeader(PlanHeader {
            target: u8::MAX,
            plan_id: u32::MAX,
            drone_index: u8::MAX,
            n_drones: u8::MAX,
            n_waypoints: u16::MAX,
            dt: 1.0,
            params: p,
            start: [1.0; 3],
            content_crc: u32::MAX,
        }),
        Message::PlanChunk(PlanChunk {
            target: u8::MAX,
            plan_id: u32::MAX,
            index: u16::MAX,
            words,
        }),
        Message::PlanAck(PlanAck {
            plan_id: u32::MAX,
            status: AckStatus::Refused(Refusal::Capacity {
                drones: u8::MAX,
                waypoints: u16::MAX,
            }),
            missing: MessageMask::ALL,
        }),
        Message::Proposal(Proposal {
            plan_id: u32::MAX,
            round: u16::MAX,
            sender: u8::MAX,
            n_intervals: u16::MAX,
            offset: u16::MAX,
            vector_crc: u32::MAX,
            agreed: DroneMask::ALL,
            stable_rounds: u16::MAX,
            intervals,
        }),
        Message::ProposalAck(ProposalAck {
            plan_id: u32::MAX,
            round: u16::MAX,
            sender: u8::MAX,
            proposer: u8::MAX,
            vector_crc: u32::MAX,
        }),
        Message::Commit(Commit {
            plan_id: u32::MAX,
            round: u16::MAX,
            sender: u8::MAX,
            n_intervals: u16::MAX,
            vector_crc: u32::MAX,
        }),
    ]
}

pub fn key() -> SigningKey {
    SigningKey::new(*b"test key: never use in the field")
}

/// Encodes `msg` into a fresh Vec-like array.
pub fn encode(enc: &mut Encoder, msg: &Message, now: u64) -> std::vec::Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = enc
        .encode(msg, Timestamp::from_ticks(now), &mut buf)
        .expect("encode");
    buf[..n].to_vec()
}

/// Every event of one feed call.
pub fn decode_all(dec: &mut Decoder, bytes: &[u8]) -> std::vec::Vec<Result<Frame, DecodeError>> {
    dec.feed(bytes).collect()
}
