//! Maximal field values from the radio, through the real decoder (a
//! [`Link`]) into a [`Negotiator`] and a whole [`Node`]: rounds, sequence
//! numbers, plan ids, indices and counts at their type's maximum are refused
//! or ignored and counted, never wrapped, and nothing panics. These run in
//! `cargo test -p onboard --lib`, a debug build, where an overflow panics.

use std::vec::Vec;

use protocol::negotiation::{split_proposal, ProposalMeta};
use protocol::{
    Command, CommandAction, Commit, DroneMask, DroneState, Heartbeat, Message, PlanChunk,
    PlanHeader, Proposal, QpParams, Timestamp, MAX_FRAME_LEN,
};

use crate::negotiation::{Negotiator, Phase, Setup};
use crate::node::{Link, Node, NodeConfig, QpPlanner};
use crate::qp::Settings;
use crate::timeline::{Limits, Waypoints};
use crate::Instant;

/// `msg` as sysid `from` sends it, as a drone's link decodes it.
fn over_the_radio(from: u8, msg: &Message) -> Message {
    let mut tx = Link::new(from, None);
    let mut rx = Link::new(200, None);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = tx.encode(msg, Timestamp::from_ticks(0), &mut buf).unwrap();
    let mut got = Vec::new();
    rx.receive(&buf[..n], |f| got.push(f.message));
    assert_eq!(got.len(), 1, "one frame decoded");
    assert_eq!(rx.stats().rejected_in, 0);
    got.pop().unwrap()
}

const N_WAYPOINTS: usize = 30;

fn negotiator(own_index: u8) -> Negotiator {
    let pts: Vec<[f64; 3]> = (0..N_WAYPOINTS)
        .map(|i| [2.0 * f64::from(own_index), 1.4 * i as f64, 2.0])
        .collect();
    let w = Waypoints::from_points(&pts).unwrap();
    let setup = Setup {
        plan_id: 7,
        n_drones: 2,
        own_index,
        dt: 0.4,
        limits: Limits {
            v_max: 4.0,
            a_max: 0.4,
        },
        stretch_factor: 1.0001,
        max_rounds: 50,
    };
    let mut n = Negotiator::default();
    n.start(Instant::ZERO, setup, &w).unwrap();
    n
}

/// What a negotiator sends when polled at `t` µs.
fn sent(n: &mut Negotiator, t: u64) -> Vec<Message> {
    let mut out = Vec::new();
    n.poll(Instant::from_micros(t), &mut |m: &Message| {
        out.push(m.clone())
    });
    out
}

fn maximal_proposal() -> Proposal {
    let meta = ProposalMeta {
        plan_id: 7,
        round: u16::MAX,
        sender: u8::MAX,
        agreed: DroneMask::ALL,
        stable_rounds: u16::MAX,
    };
    // A full part of u32::MAX codes.
    let codes = [u32::MAX; protocol::messages::MAX_INTERVALS];
    let full = split_proposal(meta, &codes).unwrap().next().unwrap();
    Proposal {
        n_intervals: u16::MAX,
        offset: u16::MAX,
        vector_crc: u32::MAX,
        ..full
    }
}

#[test]
fn negotiation_refuses_maximal_fields_and_ignores_round_u16_max() {
    let mut d = negotiator(0);
    let mut control = negotiator(0);
    // Malformed at every count and index: counted, nothing else.
    let bad = [
        Message::Proposal(maximal_proposal()),
        Message::Proposal(Proposal {
            sender: 1,
            n_intervals: (N_WAYPOINTS - 1) as u16,
            ..maximal_proposal()
        }),
        Message::Commit(Commit {
            plan_id: 7,
            round: u16::MAX,
            sender: u8::MAX,
            n_intervals: u16::MAX,
            vector_crc: u32::MAX,
        }),
    ];
    for m in &bad {
        d.handle(Instant::ZERO, &over_the_radio(2, m));
    }
    let s = d.stats();
    assert_eq!(
        (s.received, s.rejected, s.rejected_malformed),
        (3, 3, 3),
        "{s:?}"
    );

    // Well formed, but of round u16::MAX (and lagging: stable_rounds 0). It
    // is neither this round (0) nor the one before: u16::MAX + 1 must
    // neither overflow (this test panicked in a debug build before the
    // check) nor wrap to 0.
    let codes = [0.5f32.to_bits(); N_WAYPOINTS - 1];
    let meta = ProposalMeta {
        plan_id: 7,
        round: u16::MAX,
        sender: 1,
        agreed: DroneMask::EMPTY.with(1),
        stable_rounds: 0,
    };
    for part in split_proposal(meta, &codes).unwrap() {
        d.handle(Instant::ZERO, &over_the_radio(2, &Message::Proposal(part)));
    }
    let s = d.stats();
    assert_eq!(s.received, 3 + 1, "{s:?}");
    assert_eq!(s.rejected, 3, "a well-formed part is not refused");
    assert_eq!(d.round(), 0);
    assert_eq!(d.phase(), Phase::Running);
    // It changed nothing: the drone sends what one that never heard it sends,
    // now and after the help delay, and never helps.
    for t in [0, 300_000, 600_000] {
        assert_eq!(sent(&mut d, t), sent(&mut control, t), "t = {t} µs");
    }
    assert_eq!(d.stats().helps_sent, 0);
}

fn node() -> std::boxed::Box<Node<QpPlanner>> {
    let mut cfg = NodeConfig::new(1);
    cfg.expected_index = Some(0);
    let planner = QpPlanner::new(Settings::default()).unwrap();
    std::boxed::Box::new(Node::new(cfg, planner).unwrap())
}

/// Feeds `msgs` (decoded from the radio) in one poll at `t` µs; the states it
/// went through.
fn feed(n: &mut Node<QpPlanner>, t: u64, msgs: &[Message]) -> Vec<DroneState> {
    let inbox: Vec<Message> = msgs.iter().map(|m| over_the_radio(250, m)).collect();
    let mut states = Vec::new();
    n.poll(Instant::from_micros(t), inbox.iter(), &mut |o| {
        if let crate::Output::StateChanged { to, .. } = o {
            states.push(to);
        }
    });
    states
}

fn header(plan_id: u32, n_waypoints: u16, n_drones: u8, drone_index: u8) -> PlanHeader {
    PlanHeader {
        target: 1,
        plan_id,
        drone_index,
        n_drones,
        n_waypoints,
        dt: 0.4,
        params: QpParams {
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
        },
        start: [0.0; 3],
        content_crc: u32::MAX,
    }
}

#[test]
fn node_refuses_maximal_plan_fields_and_commands() {
    let mut n = node();
    // Plan id u32::MAX with N = 65535, M = index = 255: refused, never adopted.
    let h = Message::PlanHeader(header(u32::MAX, u16::MAX, u8::MAX, u8::MAX));
    feed(&mut n, 0, &[h]);
    assert_eq!(n.plan_id(), 0, "not adopted");
    assert!(n.timeline().is_none());
    assert!(!matches!(
        n.state(),
        DroneState::Planning | DroneState::Negotiating | DroneState::Ready
    ));

    // A plausible header, then chunk 65535: refused, counted, nothing stored.
    let mut n = node();
    feed(&mut n, 0, &[Message::PlanHeader(header(5, 4, 1, 0))]);
    let before = (n.state(), n.reception().status(), n.reception().stats());
    let mut c = PlanChunk {
        target: 1,
        plan_id: 5,
        index: u16::MAX,
        words: Default::default(),
    };
    c.words.push(1.0).unwrap();
    let chunk = Message::PlanChunk(c);
    assert!(feed(&mut n, 1_000, &[chunk]).is_empty());
    let after = n.reception().stats();
    assert_eq!(after.refused, before.2.refused + 1);
    assert_eq!((n.state(), n.reception().status()), (before.0, before.1));

    // Commands and heartbeats at every maximum: a Launch for plan u32::MAX
    // at u64::MAX µs, sequence u16::MAX, then one for any plan; a peer
    // heartbeat of index 255. None may start a trajectory or change state.
    let launch = |plan_id, seq| {
        Message::Command(Command {
            plan_id,
            targets: DroneMask::ALL,
            seq,
            action: CommandAction::Launch,
            start_at: u64::MAX,
        })
    };
    let beat = Message::Heartbeat(Heartbeat {
        state: DroneState::Idle,
        plan_id: u32::MAX,
        drone_index: u8::MAX,
        round: u16::MAX,
        uptime_ms: u32::MAX,
    });
    let state = n.state();
    let msgs_in = n.stats().messages_in;
    let changes = feed(
        &mut n,
        2_000,
        &[
            launch(u32::MAX, u16::MAX),
            launch(Command::ANY_PLAN, u16::MAX),
            launch(Command::ANY_PLAN, 0),
            beat,
        ],
    );
    assert!(changes.is_empty(), "{changes:?}");
    assert_eq!(n.state(), state);
    assert_eq!(n.trajectory_start(), None);
    assert_eq!(n.stats().messages_in, msgs_in + 4);
}

/// A plan the wire carries but this build cannot hold is answered with a
/// PLAN_ACK that refuses it and names the build's capacity, and is never
/// adopted.
#[test]
fn node_answers_a_plan_over_its_capacity_with_its_capacity() {
    let capacity = protocol::messages::Refusal::Capacity {
        drones: crate::MAX_DRONES as u8,
        waypoints: crate::MAX_WAYPOINTS as u16,
    };
    for (n_waypoints, n_drones) in [
        (crate::MAX_WAYPOINTS as u16 + 1, 4),
        (10, crate::MAX_DRONES as u8 + 1),
    ] {
        let mut n = node();
        let h = over_the_radio(
            250,
            &Message::PlanHeader(header(7, n_waypoints, n_drones, 0)),
        );
        let mut acks = Vec::new();
        for t in [0u64, 1_000_000] {
            let inbox = if t == 0 {
                std::vec![h.clone()]
            } else {
                Vec::new()
            };
            n.poll(Instant::from_micros(t), inbox.iter(), &mut |o| {
                if let crate::Output::Radio {
                    message: Message::PlanAck(a),
                    ..
                } = o
                {
                    acks.push(*a);
                }
            });
        }
        let ack = acks.first().expect("a PLAN_ACK is sent");
        assert_eq!(ack.plan_id, 7);
        assert_eq!(ack.status, protocol::messages::AckStatus::Refused(capacity));
        assert_eq!(n.plan_id(), 0, "not adopted");
        assert!(n.timeline().is_none());
    }
}
