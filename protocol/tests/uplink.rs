//! Plan uplink and reassembly: full-size plans, loss, duplication,
//! reordering, foreign plan ids, resending only what is missing, and
//! validation failures that must never hand a plan out.

mod common;

use common::*;
use protocol::messages::*;
use protocol::plan::{PlanField, MAX_PLAN_WORDS};
use protocol::uplink::*;
use protocol::*;

const ME: u8 = 21;

/// Carries every message through real frames and the decoder.
fn over_the_air(msg: &Message) -> Message {
    let mut enc = Encoder::with_signing(1, 190, key(), 0);
    let mut dec = Decoder::with_key(key());
    let bytes = encode(&mut enc, msg, 1);
    let events = decode_all(&mut dec, &bytes);
    events.into_iter().next().unwrap().unwrap().message
}

#[test]
fn full_size_plan_round_trips_through_frames() {
    let plan = sample_plan(42, 15, MAX_WAYPOINTS, MAX_DRONES);
    let up = PlanUplink::new(&plan, ME).unwrap();
    assert_eq!(up.message_count(), MAX_UPLINK_MESSAGES);
    // 10 for the embedded 64 × 16, 65 for the host 512 × 64.
    assert_eq!(
        MAX_UPLINK_MESSAGES,
        1 + (7 * MAX_WAYPOINTS + 4 * MAX_DRONES).div_ceil(60)
    );
    let mut rx = PlanAssembler::new(ME);
    for i in 0..up.message_count() {
        let msg = over_the_air(&up.message(i).unwrap());
        let progress = rx.handle(&msg).unwrap();
        let expected = match i {
            0 => Progress::NewPlan,
            i if i + 1 == up.message_count() => Progress::Complete,
            _ => Progress::Stored,
        };
        assert_eq!(progress, expected, "message {i}");
    }
    assert_eq!(rx.plan(), Some(&plan));
    let ack = rx.ack().unwrap();
    assert_eq!(
        ack,
        PlanAck {
            plan_id: 42,
            status: AckStatus::Complete,
            missing: MessageMask::EMPTY
        }
    );
    assert!(up.is_acknowledged(&ack));
    assert!(up.to_send(Some(&ack)).is_empty());
}

#[test]
fn smallest_plan_is_one_chunk() {
    let plan = sample_plan(1, 0, 2, 1);
    let up = PlanUplink::new(&plan, ME).unwrap();
    assert_eq!(up.message_count(), 2);
    let mut rx = PlanAssembler::new(ME);
    rx.handle(&up.message(0).unwrap()).unwrap();
    assert_eq!(rx.handle(&up.message(1).unwrap()), Ok(Progress::Complete));
    assert_eq!(rx.plan(), Some(&plan));
}

/// Deliveries with loss, duplicates and reordering; the sender resends only
/// what each acknowledgement reports missing, until complete.
#[test]
fn lossy_link_converges_resending_only_missing() {
    for seed in 1..=200u64 {
        let mut rng = Rng::new(seed);
        let n = 2 + rng.below(MAX_WAYPOINTS - 1);
        let m = 1 + rng.below(MAX_DRONES);
        let plan = sample_plan(seed as u32, rng.below(m) as u8, n, m);
        let up = PlanUplink::new(&plan, ME).unwrap();
        let mut rx = PlanAssembler::new(ME);
        let mut ack: Option<PlanAck> = None;
        let mut sent_total = 0;
        for _round in 0..60 {
            let mut burst: Vec<usize> = up.to_send(ack.as_ref()).collect();
            if burst.is_empty() {
                break;
            }
            if let Some(a) = ack.filter(|a| a.plan_id == plan.plan_id) {
                // Only missing messages are resent.
                assert!(burst.iter().all(|&i| a.missing.contains(i as u8)));
            }
            sent_total += burst.len();
            // Shuffle, duplicate some, drop 30 %.
            for i in (1..burst.len()).rev() {
                burst.swap(i, rng.below(i + 1));
            }
            let dups: Vec<usize> = burst.iter().copied().filter(|_| rng.chance(4)).collect();
            burst.extend(dups);
            for i in burst {
                if rng.below(10) < 3 {
                    continue;
                }
                let r = rx.handle(&up.message(i).unwrap());
                assert!(r.is_ok(), "seed {seed}: {r:?}");
            }
            ack = rx.ack();
        }
        assert_eq!(rx.plan(), Some(&plan), "seed {seed}");
        assert!(sent_total < 40 * up.message_count());
    }
}

#[test]
fn ack_reports_exactly_the_missing_chunks() {
    let plan = sample_plan(9, 1, MAX_WAYPOINTS, MAX_DRONES);
    let up = PlanUplink::new(&plan, ME).unwrap();
    let mut rx = PlanAssembler::new(ME);
    assert_eq!(rx.ack(), None);
    let received = [0, 1, 2, 5, up.message_count() - 1];
    for i in received {
        rx.handle(&up.message(i).unwrap()).unwrap();
    }
    let ack = rx.ack().unwrap();
    assert_eq!(ack.status, AckStatus::Incomplete);
    let missing: Vec<usize> = up.to_send(Some(&ack)).collect();
    let expected: Vec<usize> = (0..up.message_count())
        .filter(|i| !received.contains(i))
        .collect();
    assert_eq!(missing, expected);
    assert_eq!(rx.plan(), None);
}

#[test]
fn chunks_before_their_header_are_ignored_then_resent() {
    let plan = sample_plan(9, 1, 10, 3);
    let up = PlanUplink::new(&plan, ME).unwrap();
    let mut rx = PlanAssembler::new(ME);
    assert_eq!(
        rx.handle(&up.message(2).unwrap()),
        Ok(Progress::Ignored(Ignored::NoHeader))
    );
    // No ack of this plan yet, so the sender sends everything.
    assert_eq!(up.to_send(rx.ack().as_ref()).count(), up.message_count());
    for i in (0..up.message_count()).rev() {
        rx.handle(&up.message(i).unwrap()).unwrap();
    }
    // Header arrived last: chunks 1.. were received before it only once.
    assert_eq!(rx.state(), uplink::AssemblyState::Assembling);
    for i in up.to_send(rx.ack().as_ref()) {
        rx.handle(&up.message(i).unwrap()).unwrap();
    }
    assert_eq!(rx.plan(), Some(&plan));
}

#[test]
fn other_plans_and_targets_never_mix_in() {
    let old = sample_plan(5, 0, 20, 4);
    let cur = sample_plan(6, 0, 20, 4);
    let mut newer = sample_plan(7, 0, 20, 4);
    newer.leader_p[0][0] = 99.0;
    let up_old = PlanUplink::new(&old, ME).unwrap();
    let up_cur = PlanUplink::new(&cur, ME).unwrap();
    let up_newer = PlanUplink::new(&newer, ME).unwrap();
    let up_other_drone = PlanUplink::new(&cur, ME + 1).unwrap();

    let mut rx = PlanAssembler::new(ME);
    rx.handle(&up_cur.message(0).unwrap()).unwrap();
    for i in 1..up_cur.message_count() {
        assert_eq!(
            rx.handle(&up_old.message(i).unwrap()),
            Ok(Progress::Ignored(Ignored::OldPlan))
        );
        assert_eq!(
            rx.handle(&up_newer.message(i).unwrap()),
            Ok(Progress::Ignored(Ignored::NoHeader))
        );
        assert_eq!(
            rx.handle(&up_other_drone.message(i).unwrap()),
            Ok(Progress::Ignored(Ignored::OtherTarget))
        );
        rx.handle(&up_cur.message(i).unwrap()).unwrap();
    }
    assert_eq!(rx.plan(), Some(&cur));
    // A stale header does not disturb the plan held.
    assert_eq!(
        rx.handle(&up_old.message(0).unwrap()),
        Ok(Progress::Ignored(Ignored::OldPlan))
    );
    assert_eq!(rx.plan(), Some(&cur));
    // A newer header replaces it.
    assert_eq!(
        rx.handle(&up_newer.message(0).unwrap()),
        Ok(Progress::NewPlan)
    );
    assert_eq!(rx.plan(), None);
    for i in 1..up_newer.message_count() {
        rx.handle(&up_newer.message(i).unwrap()).unwrap();
    }
    assert_eq!(rx.plan(), Some(&newer));
    // Unrelated messages are ignored.
    assert_eq!(
        rx.handle(&sample_messages()[0]),
        Ok(Progress::Ignored(Ignored::NotUplink))
    );
    // There is no broadcast target: a plan is for one drone.
    let mut rx = PlanAssembler::new(ME);
    let up_bcast = PlanUplink::new(&cur, 0).unwrap();
    assert_eq!(
        rx.handle(&up_bcast.message(0).unwrap()),
        Ok(Progress::Ignored(Ignored::OtherTarget))
    );
}

#[test]
fn conflicting_copies_are_refused_first_kept() {
    let plan = sample_plan(6, 0, 20, 4);
    let up = PlanUplink::new(&plan, ME).unwrap();
    let mut rx = PlanAssembler::new(ME);
    rx.handle(&up.message(0).unwrap()).unwrap();
    rx.handle(&up.message(1).unwrap()).unwrap();
    assert_eq!(rx.handle(&up.message(1).unwrap()), Ok(Progress::Duplicate));
    assert_eq!(rx.handle(&up.message(0).unwrap()), Ok(Progress::Duplicate));
    let Some(Message::PlanChunk(mut c)) = up.message(1) else {
        panic!()
    };
    c.words[3] = -1.0;
    assert_eq!(rx.handle_chunk(&c), Err(UplinkError::Conflict));
    let mut h = up.header();
    h.dt = 0.5;
    assert_eq!(rx.handle_header(&h), Err(UplinkError::Conflict));
    for i in 2..up.message_count() {
        rx.handle(&up.message(i).unwrap()).unwrap();
    }
    assert_eq!(rx.plan(), Some(&plan));
}

#[test]
fn malformed_chunks_are_refused() {
    let plan = sample_plan(6, 0, 20, 4);
    let up = PlanUplink::new(&plan, ME).unwrap();
    let mut rx = PlanAssembler::new(ME);
    rx.handle(&up.message(0).unwrap()).unwrap();
    let Some(Message::PlanChunk(mut c)) = up.message(1) else {
        panic!()
    };
    c.index = up.message_count() as u16; // past the end
    assert_eq!(rx.handle_chunk(&c), Err(UplinkError::BadChunk));
    let Some(Message::PlanChunk(mut c)) = up.message(1) else {
        panic!()
    };
    c.words.pop();
    assert_eq!(rx.handle_chunk(&c), Err(UplinkError::BadChunk));
    assert_eq!(
        rx.missing(),
        MessageMask::first(up.message_count()).without(0)
    );
}

/// Sends `plan` without the sender's validation, as a faulty or hostile
/// ground could, and returns what the receiver says.
fn push_unchecked(plan: &DronePlan) -> (Result<Progress, UplinkError>, PlanAssembler) {
    let n = plan.waypoints().min(MAX_WAYPOINTS);
    let m = plan.drones().min(MAX_DRONES);
    let header = PlanHeader {
        target: ME,
        plan_id: plan.plan_id,
        drone_index: plan.drone_index,
        n_drones: plan.n_drones,
        n_waypoints: plan.n_waypoints,
        dt: plan.dt,
        params: plan.params,
        start: plan.start,
        content_crc: plan.content_crc(),
    };
    let mut rx = PlanAssembler::new(ME);
    let mut last = rx.handle_header(&header);
    if last.is_err() {
        return (last, rx);
    }
    let total = plan::word_count(n, m);
    for (index, first) in (0..total).step_by(WORDS_PER_CHUNK).enumerate() {
        let mut words = heapless::Vec::new();
        for w in first..(first + WORDS_PER_CHUNK).min(total) {
            words.push(plan.word(w).unwrap()).unwrap();
        }
        last = rx.handle_chunk(&PlanChunk {
            target: ME,
            plan_id: plan.plan_id,
            index: index as u16,
            words,
        });
    }
    (last, rx)
}

#[test]
fn invalid_plans_are_reported_and_never_handed_out() {
    let good = sample_plan(3, 1, 30, 5);
    assert_eq!(push_unchecked(&good).0, Ok(Progress::Complete));

    type Spoil = fn(&mut DronePlan);
    let cases: Vec<(Spoil, PlanError)> = vec![
        (
            |p| p.leader_p[29][2] = f32::NAN,
            PlanError::NonFinite(PlanField::LeaderP),
        ),
        (
            |p| p.leader_v[0][0] = f32::INFINITY,
            PlanError::NonFinite(PlanField::LeaderV),
        ),
        (
            |p| p.segments[4][0] = f32::NEG_INFINITY,
            PlanError::NonFinite(PlanField::Segments),
        ),
        (
            |p| p.corridor[5] = -0.1,
            PlanError::OutOfRange(PlanField::Corridor),
        ),
        (|p| p.dt = 0.0, PlanError::OutOfRange(PlanField::Dt)),
        (|p| p.dt = f32::NAN, PlanError::NonFinite(PlanField::Dt)),
        (
            |p| p.params.v_max = -1.0,
            PlanError::OutOfRange(PlanField::VMax),
        ),
        (
            |p| p.params.stretch_factor = 0.9,
            PlanError::OutOfRange(PlanField::StretchFactor),
        ),
        (
            |p| p.start[1] = f32::NAN,
            PlanError::NonFinite(PlanField::Start),
        ),
        (|p| p.drone_index = 5, PlanError::DroneIndex),
        (|p| p.n_waypoints = 1, PlanError::WaypointCount),
        // More than the wire describes (a larger plan that the wire can
        // carry is refused with the capacity instead: see below).
        (
            |p| p.n_waypoints = capacity::WIRE.waypoints as u16 + 1,
            PlanError::WaypointCount,
        ),
        (|p| p.n_drones = 0, PlanError::DroneCount),
    ];
    for (i, (spoil, expected)) in cases.iter().enumerate() {
        let mut bad = good.clone();
        spoil(&mut bad);
        assert_eq!(bad.validate(), Err(*expected), "case {i}");
        assert!(
            PlanUplink::new(&bad, ME).is_err(),
            "case {i}: the sender refuses it too"
        );
        let (result, rx) = push_unchecked(&bad);
        assert_eq!(result, Err(UplinkError::Rejected(*expected)), "case {i}");
        assert_eq!(rx.plan(), None, "case {i}");
        assert_eq!(
            rx.ack().unwrap().status,
            AckStatus::Rejected(*expected),
            "case {i}"
        );
    }
}

#[test]
fn chunks_not_matching_the_header_digest_are_rejected() {
    let plan = sample_plan(3, 1, 30, 5);
    let up = PlanUplink::new(&plan, ME).unwrap();
    let mut other = plan.clone();
    other.corridor[0] += 1.0;
    let up_other = PlanUplink::new(&other, ME).unwrap(); // same plan id, other content
    let mut rx = PlanAssembler::new(ME);
    rx.handle(&up.message(0).unwrap()).unwrap();
    let mut last = Ok(Progress::Stored);
    for i in 1..up.message_count() {
        last = rx.handle(&up_other.message(i).unwrap());
    }
    assert_eq!(last, Err(UplinkError::Rejected(PlanError::ContentMismatch)));
    assert_eq!(rx.plan(), None);
    // A later plan id starts over.
    let mut next = plan.clone();
    next.plan_id = 4;
    let up_next = PlanUplink::new(&next, ME).unwrap();
    for i in 0..up_next.message_count() {
        rx.handle(&up_next.message(i).unwrap()).unwrap();
    }
    assert_eq!(rx.plan(), Some(&next));
}

#[test]
fn zero_plan_id_and_reset() {
    let mut plan = sample_plan(3, 1, 30, 5);
    plan.plan_id = 0;
    assert_eq!(
        PlanUplink::new(&plan, ME).unwrap_err(),
        PlanError::ZeroPlanId
    );
    let (r, _) = push_unchecked(&plan);
    assert_eq!(r, Err(UplinkError::Rejected(PlanError::ZeroPlanId)));

    // After reset, a lower plan id (ground restarted its counter) is accepted.
    let high = sample_plan(1000, 1, 10, 2);
    let low = sample_plan(1, 1, 10, 2);
    let mut rx = PlanAssembler::new(ME);
    let up = PlanUplink::new(&high, ME).unwrap();
    rx.handle(&up.message(0).unwrap()).unwrap();
    let up_low = PlanUplink::new(&low, ME).unwrap();
    assert_eq!(
        rx.handle(&up_low.message(0).unwrap()),
        Ok(Progress::Ignored(Ignored::OldPlan))
    );
    rx.reset();
    for i in 0..up_low.message_count() {
        rx.handle(&up_low.message(i).unwrap()).unwrap();
    }
    assert_eq!(rx.plan(), Some(&low));
}

/// A header the wire can carry but this build cannot hold is refused at
/// once, and the acknowledgement names the build's capacity; the plan's
/// chunks are then ignored.
#[test]
fn plans_over_the_build_capacity_are_refused_with_the_capacity() {
    let capacity = Refusal::Capacity {
        drones: MAX_DRONES as u8,
        waypoints: MAX_WAYPOINTS as u16,
    };
    let fits = sample_plan(3, 1, 30, 5);
    let base = PlanUplink::new(&fits, ME).unwrap().header();
    let over = [
        PlanHeader {
            n_waypoints: MAX_WAYPOINTS as u16 + 1,
            ..base
        },
        PlanHeader {
            n_drones: MAX_DRONES as u8 + 1,
            ..base
        },
        PlanHeader {
            n_waypoints: capacity::WIRE.waypoints as u16,
            n_drones: capacity::WIRE.drones as u8,
            ..base
        },
    ];
    for (i, h) in over.iter().enumerate() {
        let mut rx = PlanAssembler::new(ME);
        let h = match over_the_air(&Message::PlanHeader(*h)) {
            Message::PlanHeader(h) => h,
            m => panic!("{m:?}"),
        };
        assert_eq!(
            rx.handle_header(&h),
            Err(UplinkError::OverCapacity(capacity)),
            "case {i}"
        );
        let ack = rx.ack().unwrap();
        assert_eq!(ack.status, AckStatus::Refused(capacity), "case {i}");
        assert_eq!(ack.plan_id, h.plan_id);
        assert!(ack.missing.is_empty());
        assert_eq!(Refusal::BUILD_CAPACITY, capacity);
        // Its chunks change nothing; the plan is never handed out.
        let Some(Message::PlanChunk(c)) = PlanUplink::new(&fits, ME).unwrap().message(1) else {
            panic!()
        };
        assert_eq!(
            rx.handle_chunk(&c),
            Ok(Progress::Ignored(Ignored::RejectedPlan))
        );
        assert_eq!(rx.plan(), None);
        // The sender stops on the refusal.
        assert!(PlanUplink::new(&fits, ME)
            .unwrap()
            .to_send(Some(&ack))
            .is_empty());
    }
    let text = capacity.to_string();
    assert!(
        text.contains(&MAX_DRONES.to_string()) && text.contains(&MAX_WAYPOINTS.to_string()),
        "{text}"
    );
}

#[test]
fn capacities() {
    assert_eq!(
        MAX_PLAN_WORDS,
        7 * capacity::BUILD.waypoints + 4 * capacity::BUILD.drones
    );
    assert_eq!(MAX_CHUNKS, chunk_count(MAX_WAYPOINTS, MAX_DRONES));
    assert_eq!(chunk_count(64, 16), 9);
    assert_eq!(chunk_count(512, 64), 64);
    assert_eq!(chunk_count(2, 1), 1);
    // Uplink bytes grow linearly with the waypoints: 7 words each.
    assert_eq!(plan::word_count(2 * 100, 4) - plan::word_count(100, 4), 700);
    // The assembler lives in fixed storage: the plan and ~100 B more.
    let extra = std::mem::size_of::<PlanAssembler>() - std::mem::size_of::<DronePlan>();
    assert!(extra < 256, "assembler is {extra} B besides the plan");
}

/// Uplink bytes per drone, signed frames as flown, for growing N: linear
/// in the waypoints (7 words = 28 payload bytes per waypoint plus one frame
/// overhead per 60 words). `--nocapture` prints the table of
/// docs/protocol.md §9.
#[test]
fn uplink_bytes_grow_linearly_with_the_waypoints() {
    let m = 16.min(MAX_DRONES);
    let sizes: Vec<usize> = [16, 32, 64, 128, 256, 512]
        .into_iter()
        .filter(|&n| n <= MAX_WAYPOINTS)
        .collect();
    let bytes = |n: usize| {
        let plan = sample_plan(5, 0, n, m);
        let up = PlanUplink::new(&plan, ME).unwrap();
        let mut enc = Encoder::with_signing(255, 190, key(), 0);
        let total: usize = (0..up.message_count())
            .map(|i| encode(&mut enc, &up.message(i).unwrap(), 1 + i as u64).len())
            .sum();
        (up.message_count(), total)
    };
    let mut last: Option<(usize, usize)> = None;
    for n in sizes {
        let (frames, total) = bytes(n);
        println!("uplink N = {n:3}, M = {m}: {frames:2} frames, {total:6} B signed");
        if let Some((n0, b0)) = last {
            let per_waypoint = (total - b0) as f64 / (n - n0) as f64;
            // 28 payload bytes, plus a 276-byte frame per 240 payload bytes.
            assert!(
                (28.0..=28.0 * 276.0 / 240.0 + 1.0).contains(&per_waypoint),
                "{per_waypoint} B per waypoint between N = {n0} and {n}"
            );
        }
        last = Some((n, total));
    }
}
