//! The station without sockets: a scripted swarm of drones answering (or
//! not) with acknowledgements and heartbeats, including loss, duplicates
//! and a drone that never answers.

use protocol::uplink::PlanAssembler;
use protocol::{AckStatus, DroneState, Heartbeat, PlanAck, PlanError, QpParams, Refusal};

use super::*;

/// A valid plan for drone k of n (values are arbitrary but in range).
fn plan(k: usize, n: usize) -> DronePlan {
    let mut p = DronePlan::zeroed();
    p.plan_id = 1;
    p.drone_index = k as u8;
    p.n_drones = n as u8;
    p.n_waypoints = 6;
    p.dt = 0.4;
    p.params = QpParams {
        v_max: 4.0,
        a_max: 0.4,
        track_weight: 10.0,
        smooth_weight: 1.0,
        speed_slack_weight: 1.0,
        accel_slack_weight: 100.0,
        min_separation: 1.0,
        radius: 0.16,
        v_ref: 3.5,
        stretch_factor: 1.0001,
        max_rounds: 20,
    };
    p.start = [k as f32, 0.0, 2.0];
    for i in 0..6 {
        p.leader_p[i] = [i as f32, 0.0, 2.0];
        p.leader_v[i] = [1.0, 0.0, 0.0];
        p.corridor[i] = 2.0;
    }
    for j in 0..n {
        p.segments[j] = [j as f32, 0.0, j as f32 * 0.5, 0.0];
    }
    p
}

fn plans(n: usize) -> Vec<DronePlan> {
    (0..n).map(|k| plan(k, n)).collect()
}

fn cfg() -> StationConfig {
    StationConfig {
        uplink_timeout_s: 5.0,
        negotiation_timeout_s: 3.0,
        auto_launch: true,
        swarm_clock_at_zero_us: 1_000_000,
        heartbeat_s: Some(HEARTBEAT_S),
        lost_after_s: SILENCE_S,
    }
}

fn heartbeat(k: usize, plan_id: u32, state: DroneState) -> Message {
    Message::Heartbeat(Heartbeat {
        state,
        plan_id,
        drone_index: k as u8,
        round: 0,
        uptime_ms: 0,
    })
}

fn commands(out: &[(usize, Message)]) -> Vec<(usize, Command)> {
    out.iter()
        .filter_map(|(k, m)| match m {
            Message::Command(c) => Some((*k, *c)),
            _ => None,
        })
        .collect()
}

/// Drones that assemble what reaches them and acknowledge after every
/// batch, through a lossy channel: `lose(k, i)` drops the i-th message to
/// drone k.
struct Swarm {
    rx: Vec<PlanAssembler>,
    sent: Vec<usize>,
}

impl Swarm {
    fn new(n: usize) -> Swarm {
        Swarm {
            rx: (0..n).map(|k| PlanAssembler::new((k + 1) as u8)).collect(),
            sent: vec![0; n],
        }
    }

    /// Delivers `out`'s uplink frames (unless lost) and returns each
    /// drone's acknowledgement, for drones that answer.
    fn deliver(
        &mut self,
        out: &[(usize, Message)],
        lose: impl Fn(usize, usize) -> bool,
        answers: impl Fn(usize) -> bool,
    ) -> Vec<(usize, Message)> {
        let mut touched = vec![false; self.rx.len()];
        for (k, m) in out {
            if !matches!(m, Message::PlanHeader(_) | Message::PlanChunk(_)) {
                continue;
            }
            let i = self.sent[*k];
            self.sent[*k] += 1;
            if !lose(*k, i) {
                let _ = self.rx[*k].handle(m);
                touched[*k] = true;
            }
        }
        (0..self.rx.len())
            .filter(|&k| touched[k] && answers(k))
            .filter_map(|k| self.rx[k].ack().map(|a| (k, Message::PlanAck(a))))
            .collect()
    }
}

/// Runs the station 10 ms a step from `from` to `to` with the swarm in the
/// loop; `extra(now)` adds messages (heartbeats). Returns everything sent.
fn run(
    gs: &mut GroundStation,
    swarm: &mut Swarm,
    (from, to): (f64, f64),
    lose: &dyn Fn(usize, usize) -> bool,
    answers: &dyn Fn(usize) -> bool,
    extra: Extra<'_>,
) -> Vec<(f64, usize, Message)> {
    let mut log = Vec::new();
    let mut inbox: Vec<(usize, Message)> = Vec::new();
    let steps = ((to - from) / 0.01).round() as usize;
    for s in 0..=steps {
        let now = from + s as f64 * 0.01;
        inbox.extend(extra(now, gs));
        let mut out = Vec::new();
        gs.poll(now, inbox.iter().map(|(k, m)| (*k, m)), &mut out);
        inbox = swarm.deliver(&out, lose, answers);
        log.extend(out.into_iter().map(|(k, m)| (now, k, m)));
    }
    log
}

/// Messages a test adds at a step (heartbeats), given the station.
type Extra<'a> = &'a dyn Fn(f64, &GroundStation) -> Vec<(usize, Message)>;

const NEVER: &dyn Fn(usize, usize) -> bool = &|_, _| false;
const ALL: &dyn Fn(usize) -> bool = &|_| true;
const QUIET: Extra<'static> = &|_, _| Vec::new();

#[test]
fn uplinks_through_loss_and_duplicate_acks_then_launches_in_copies() {
    let n = 4;
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg()).expect("valid");
    assert_eq!(gs.plan_id(), 1);
    assert!(gs.plans().iter().all(|p| p.plan_id == 1));
    let mut swarm = Swarm::new(n);
    // Every third message to drone 1 and the first two to drone 3 are lost.
    let lose = |k: usize, i: usize| (k == 1 && i % 3 == 1) || (k == 3 && i < 2);
    let log = run(&mut gs, &mut swarm, (0.0, 2.0), &lose, ALL, QUIET);
    assert!(
        gs.uplink().all_confirmed(),
        "missing {:?}",
        gs.uplink().missing()
    );
    let events = gs.take_events();
    assert_eq!(
        events
            .iter()
            .filter(|e| **e == Event::UplinkComplete)
            .count(),
        1
    );
    assert!(gs.uplink().stats.resent > 0, "the losses were resent");
    // After the confirmation nothing more is sent but heartbeats.
    let t_done = gs.uplink().stats.complete_s.expect("complete");
    assert!(log
        .iter()
        .filter(|(t, _, _)| *t > t_done + 1e-9)
        .all(|(_, _, m)| matches!(m, Message::Heartbeat(_))));
    // A duplicate Complete ack changes nothing.
    let id = gs.plan_id();
    let dup = Message::PlanAck(PlanAck {
        plan_id: id,
        status: AckStatus::Complete,
        missing: protocol::MessageMask::EMPTY,
    });
    let mut out = Vec::new();
    gs.poll(2.01, [(0, &dup), (0, &dup)], &mut out);
    assert!(gs.take_events().is_empty());
    // Ready heartbeats: Launch copies 0.1 s apart, start on the swarm clock.
    let ready = move |_: f64, gs: &GroundStation| -> Vec<(usize, Message)> {
        (0..gs.drones())
            .map(|k| (k, heartbeat(k, id, DroneState::Ready)))
            .collect()
    };
    let log = run(&mut gs, &mut swarm, (2.02, 4.0), NEVER, ALL, &ready);
    let launches: Vec<(f64, Command)> = log
        .iter()
        .filter_map(|(t, k, m)| match m {
            Message::Command(c) if *k == 0 => Some((*t, *c)),
            _ => None,
        })
        .collect();
    let l = gs.launch().expect("scheduled");
    assert_eq!(l.first_s, 3.0, "first whole second 0.2 s ahead of 2.02");
    assert_eq!(launches.len(), LAUNCH_COPIES as usize);
    for (i, (t, c)) in launches.iter().enumerate() {
        assert_eq!(c.action, CommandAction::Launch);
        assert!((t - (3.0 + LAUNCH_COPY_SPACING_S * i as f64)).abs() < 0.011);
        assert_eq!(c.start_at, 1_000_000 + 4_000_000);
        assert_eq!(c.plan_id, id);
    }
    // The copies carry increasing sequence numbers (each is new to a drone).
    assert!(launches.windows(2).all(|w| w[1].1.seq > w[0].1.seq));
    let ev = gs.take_events();
    assert!(ev.contains(&Event::AllReady));
    assert!(ev.contains(&Event::LaunchSent { start_s: 4.0 }));
    assert!(gs.outcome().is_none());
}

#[test]
fn a_drone_that_never_answers_is_named_and_everyone_aborts() {
    let n = 3;
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg()).expect("valid");
    let mut swarm = Swarm::new(n);
    let silent = |k: usize| k != 2;
    let log = run(&mut gs, &mut swarm, (0.0, 6.0), NEVER, &silent, QUIET);
    assert_eq!(gs.outcome(), Some(&Outcome::UplinkFailed(vec![2])));
    // Drone 2 got resends every RESEND_S until the timeout.
    let to2 = log
        .iter()
        .filter(|(t, k, m)| *k == 2 && *t < 5.0 && matches!(m, Message::PlanHeader(_)))
        .count();
    assert!(to2 >= (5.0 / RESEND_S) as usize - 1, "{to2} headers");
    // One Abort to every drone, at the timeout.
    let aborts: Vec<_> = log
        .iter()
        .filter_map(|(t, k, m)| match m {
            Message::Command(c) if c.action == CommandAction::Abort => Some((*t, *k)),
            _ => None,
        })
        .collect();
    assert_eq!(aborts.len(), n);
    assert!(aborts.iter().all(|(t, _)| (*t - 5.0).abs() < 0.011));
    assert_eq!(gs.end_time(), Some(aborts[0].0 + WIND_DOWN_S));
    // And no uplink after the outcome.
    assert!(log
        .iter()
        .filter(|(t, _, _)| *t > 5.0 + 0.011)
        .all(|(_, _, m)| matches!(m, Message::Heartbeat(_))));
}

#[test]
fn a_refused_or_rejected_plan_ends_the_mission_with_the_reason() {
    let n = 2;
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg()).expect("valid");
    let id = gs.plan_id();
    let refuse = Message::PlanAck(PlanAck {
        plan_id: id,
        status: AckStatus::Refused(Refusal::Airborne),
        missing: protocol::MessageMask::EMPTY,
    });
    let reject = Message::PlanAck(PlanAck {
        plan_id: id,
        status: AckStatus::Rejected(PlanError::DroneIndex),
        missing: protocol::MessageMask::EMPTY,
    });
    let mut out = Vec::new();
    gs.poll(0.0, [], &mut out);
    out.clear();
    gs.poll(0.1, [(0, &refuse), (1, &reject)], &mut out);
    let Some(Outcome::Refused(why)) = gs.outcome() else {
        panic!("outcome {:?}", gs.outcome());
    };
    assert_eq!(why.len(), 2);
    assert!(why[0].1.contains("flying another plan"), "{}", why[0].1);
    assert!(why[1].1.contains("rejected the plan"), "{}", why[1].1);
    assert_eq!(commands(&out).len(), n);
    assert!(commands(&out)
        .iter()
        .all(|(_, c)| c.action == CommandAction::Abort));
    assert_eq!(gs.outcome().map(Outcome::exit_code), Some(9));
}

#[test]
fn negotiation_failure_launch_timeout_and_finish() {
    let n = 2;
    let complete = |id| {
        Message::PlanAck(PlanAck {
            plan_id: id,
            status: AckStatus::Complete,
            missing: protocol::MessageMask::EMPTY,
        })
    };
    // A drone's onboard error after the uplink: Hold to everyone.
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg()).expect("valid");
    let id = gs.plan_id();
    let mut out = Vec::new();
    gs.poll(0.0, [], &mut out);
    let (c, e) = (
        complete(id),
        heartbeat(1, id, DroneState::Error { code: 0x0203 }),
    );
    gs.poll(0.2, [(0, &c), (1, &c)], &mut out);
    out.clear();
    gs.poll(0.3, [(1, &e)], &mut out);
    let Some(Outcome::NegotiationFailed(why)) = gs.outcome() else {
        panic!("outcome {:?}", gs.outcome());
    };
    assert_eq!(why[0].0, 1);
    assert!(why[0].1.contains("0x0203"));
    assert!(commands(&out)
        .iter()
        .all(|(_, c)| c.action == CommandAction::Hold));
    assert!(gs.take_events().contains(&Event::DroneError {
        drone: 1,
        code: 0x0203
    }));

    // Nobody Ready by the negotiation timeout plus grace: Hold.
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg()).expect("valid");
    gs.poll(0.0, [], &mut out);
    gs.poll(0.2, [(0, &c), (1, &c)], &mut out);
    gs.poll(0.2 + 3.0 + NEGOTIATION_GRACE_S - 0.01, [], &mut out);
    assert!(gs.outcome().is_none());
    gs.poll(0.2 + 3.0 + NEGOTIATION_GRACE_S + 0.01, [], &mut out);
    assert!(matches!(gs.outcome(), Some(Outcome::NegotiationFailed(d)) if d.len() == 2));

    // Launched, but drone 1 never reports Flying: LaunchFailed([1]).
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg()).expect("valid");
    gs.poll(0.0, [], &mut out);
    gs.poll(0.2, [(0, &c), (1, &c)], &mut out);
    let r: Vec<Message> = (0..n)
        .map(|k| heartbeat(k, id, DroneState::Ready))
        .collect();
    gs.poll(0.5, [(0, &r[0]), (1, &r[1])], &mut out);
    let l = gs.launch().expect("scheduled");
    let f0 = heartbeat(0, id, DroneState::Flying);
    gs.poll(l.start_s, [(0, &f0)], &mut out);
    gs.poll(l.first_s + LAUNCH_TIMEOUT_S - 0.01, [], &mut out);
    assert!(gs.outcome().is_none());
    gs.poll(l.first_s + LAUNCH_TIMEOUT_S + 0.01, [], &mut out);
    assert_eq!(gs.outcome(), Some(&Outcome::LaunchFailed(vec![1])));

    // Both fly and finish: Flown, once every drone reports Finished; a
    // drone silent in flight is reported once.
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg()).expect("valid");
    gs.poll(0.0, [], &mut out);
    gs.poll(0.2, [(0, &c), (1, &c)], &mut out);
    gs.poll(0.5, [(0, &r[0]), (1, &r[1])], &mut out);
    let l = gs.launch().expect("scheduled");
    let f1 = heartbeat(1, id, DroneState::Flying);
    gs.poll(l.start_s + 0.1, [(0, &f0), (1, &f1)], &mut out);
    for t in [1.0, 2.0, 4.0] {
        gs.poll(l.start_s + t, [(0, &f0)], &mut out);
    }
    let silent: Vec<Event> = gs
        .take_events()
        .into_iter()
        .filter(|e| matches!(e, Event::Lost { .. }))
        .collect();
    assert_eq!(silent, vec![Event::Lost { drone: 1 }]);
    let d: Vec<Message> = (0..n)
        .map(|k| heartbeat(k, id, DroneState::Finished))
        .collect();
    gs.poll(l.start_s + 5.0, [(0, &d[0])], &mut out);
    assert!(!gs.finished());
    gs.poll(l.start_s + 5.1, [(1, &d[1])], &mut out);
    assert!(gs.finished());
    assert_eq!(gs.outcome(), Some(&Outcome::Flown));
    assert!(gs.take_events().contains(&Event::Finished));
}

#[test]
fn manual_launch_waits_for_the_request_and_for_every_drone() {
    let n = 2;
    let cfg = StationConfig {
        auto_launch: false,
        ..cfg()
    };
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg).expect("valid");
    let id = gs.plan_id();
    let mut out = Vec::new();
    let r: Vec<Message> = (0..n)
        .map(|k| heartbeat(k, id, DroneState::Ready))
        .collect();
    gs.poll(0.0, [(0, &r[0])], &mut out);
    let e = gs.request_launch().expect_err("drone 1 not ready");
    assert!(e.contains("[1]"), "{e}");
    gs.poll(0.1, [(1, &r[1])], &mut out);
    assert!(gs.take_events().contains(&Event::AllReady));
    gs.poll(2.0, [], &mut out);
    assert!(gs.launch().is_none(), "not without the request");
    gs.request_launch().expect("every drone ready");
    gs.poll(2.1, [], &mut out);
    assert_eq!(gs.launch().map(|l| l.first_s), Some(3.0));
    // The operator's abort: Abort to everyone, outcome Aborted.
    out.clear();
    gs.abort("operator pressed Ctrl-C", 2.2);
    gs.poll(2.2, [], &mut out);
    assert_eq!(commands(&out).len(), n);
    assert!(matches!(gs.outcome(), Some(Outcome::Aborted(w)) if w.contains("Ctrl-C")));
}

#[test]
fn a_replan_before_launch_supersedes_whatever_its_content() {
    let n = 2;
    let mut gs = GroundStation::new(plans(n), PlanIds::after(41), cfg()).expect("valid");
    let a = gs.plan_id();
    assert_eq!(a, 42);
    let mut out = Vec::new();
    gs.poll(0.0, [], &mut out);
    // Plan B: other content (any content: ids, not hashes, decide).
    let mut b_plans = plans(n);
    for p in &mut b_plans {
        p.dt = 0.2;
    }
    let b = gs.replan(b_plans).expect("before launch");
    assert!(b > a);
    out.clear();
    gs.poll(0.5, [], &mut out);
    let headers: Vec<u32> = out
        .iter()
        .filter_map(|(_, m)| match m {
            Message::PlanHeader(h) => Some(h.plan_id),
            _ => None,
        })
        .collect();
    assert_eq!(headers, vec![b; n], "B goes out at once");
    // An ack of the old plan means nothing to the new uplink.
    let old = Message::PlanAck(PlanAck {
        plan_id: a,
        status: AckStatus::Complete,
        missing: protocol::MessageMask::EMPTY,
    });
    gs.poll(0.6, [(0, &old), (1, &old)], &mut out);
    assert!(!gs.uplink().all_confirmed());
    // In flight a re-plan is refused.
    let c = Message::PlanAck(PlanAck {
        plan_id: b,
        status: AckStatus::Complete,
        missing: protocol::MessageMask::EMPTY,
    });
    let r: Vec<Message> = (0..n).map(|k| heartbeat(k, b, DroneState::Ready)).collect();
    gs.poll(0.7, [(0, &c), (1, &c), (0, &r[0]), (1, &r[1])], &mut out);
    assert!(gs.launch().is_some());
    assert_eq!(gs.replan(plans(n)), Err(ReplanError::InFlight));
    // Plans for another swarm size are refused.
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg()).expect("valid");
    assert!(matches!(gs.replan(plans(3)), Err(ReplanError::Invalid(_))));
}

/// A drone's capacity NACK reaches the operator with both numbers.
#[test]
fn a_capacity_refusal_names_the_drones_capacity() {
    let why = refusal_reason(AckStatus::Refused(Refusal::Capacity {
        drones: 16,
        waypoints: 64,
    }));
    assert!(why.contains("16 drones × 64 waypoints"), "{why}");
    assert!(why.starts_with("refused the plan"), "{why}");
}

/// A station of `n` drones launched, every drone Flying at the start;
/// returns it with the launch.
fn launched(n: usize) -> (GroundStation, Launch, u32) {
    let mut gs = GroundStation::new(plans(n), PlanIds::after(0), cfg()).expect("valid");
    let id = gs.plan_id();
    let mut out = Vec::new();
    let complete = Message::PlanAck(PlanAck {
        plan_id: id,
        status: AckStatus::Complete,
        missing: protocol::MessageMask::EMPTY,
    });
    gs.poll(0.0, [], &mut out);
    let acks: Vec<(usize, &Message)> = (0..n).map(|k| (k, &complete)).collect();
    gs.poll(0.2, acks, &mut out);
    let ready: Vec<Message> = (0..n)
        .map(|k| heartbeat(k, id, DroneState::Ready))
        .collect();
    gs.poll(0.5, (0..n).map(|k| (k, &ready[k])), &mut out);
    let l = gs.launch().expect("scheduled");
    let flying: Vec<Message> = (0..n)
        .map(|k| heartbeat(k, id, DroneState::Flying))
        .collect();
    gs.poll(l.start_s + 0.1, (0..n).map(|k| (k, &flying[k])), &mut out);
    gs.take_events();
    (gs, l, id)
}

#[test]
fn a_drone_silent_in_flight_is_lost_and_the_others_finish_without_an_abort() {
    let n = 3;
    let (mut gs, l, id) = launched(n);
    let mut out = Vec::new();
    let flying = |k| heartbeat(k, id, DroneState::Flying);
    let done = |k| heartbeat(k, id, DroneState::Finished);
    let (f0, f1) = (flying(0), flying(1));
    // Drone 2 is never heard again; 0 and 1 keep flying.
    let mut t = l.start_s + 0.1;
    while t < l.start_s + 0.1 + SILENCE_S + 0.5 {
        t += 0.5;
        gs.poll(t, [(0, &f0), (1, &f1)], &mut out);
    }
    assert!(gs.lost(2) && !gs.lost(0) && !gs.lost(1));
    assert!(gs.take_events().contains(&Event::Lost { drone: 2 }));
    assert!(gs.outcome().is_none(), "the others still fly");
    // 0 and 1 finish; drone 2 gets lost_after_s more to be heard.
    let (d0, d1) = (done(0), done(1));
    gs.poll(t + 1.0, [(0, &d0), (1, &d1)], &mut out);
    assert!(gs.outcome().is_none());
    let wake = gs.poll(t + 1.0, [], &mut out);
    assert!(
        wake.is_some_and(|w| w <= t + 1.0 + SILENCE_S + 1e-9),
        "{wake:?}"
    );
    gs.poll(t + 1.0 + SILENCE_S - 0.01, [(0, &d0), (1, &d1)], &mut out);
    assert!(gs.outcome().is_none());
    out.clear();
    gs.poll(t + 1.0 + SILENCE_S, [(0, &d0)], &mut out);
    assert_eq!(gs.outcome(), Some(&Outcome::Lost(vec![2])));
    assert_eq!(gs.outcome().map(Outcome::exit_code), Some(13));
    assert!(gs.outcome().unwrap().message().contains("[2]"));
    assert!(
        commands(&out).is_empty(),
        "no command: {:?}",
        commands(&out)
    );
    // The operator's abort afterwards goes to the lost drone only, never to
    // one that finished.
    gs.abort("Ctrl-C", t + 5.0);
    out.clear();
    gs.poll(t + 5.0, [], &mut out);
    let aborts = commands(&out);
    assert!(!aborts.is_empty());
    for (_, c) in aborts {
        assert_eq!(c.action, CommandAction::Abort);
        assert_eq!(c.targets, DroneMask::EMPTY.with(2));
    }
}

#[test]
fn a_lost_drone_heard_again_is_found_and_a_full_finish_is_flown() {
    let (mut gs, l, id) = launched(2);
    let mut out = Vec::new();
    let f0 = heartbeat(0, id, DroneState::Flying);
    gs.poll(l.start_s + SILENCE_S + 0.5, [(0, &f0)], &mut out);
    assert!(gs.lost(1));
    let d = [
        heartbeat(0, id, DroneState::Finished),
        heartbeat(1, id, DroneState::Finished),
    ];
    gs.poll(l.start_s + SILENCE_S + 1.0, [(0, &d[0])], &mut out);
    assert!(gs.outcome().is_none());
    gs.poll(l.start_s + SILENCE_S + 1.5, [(1, &d[1])], &mut out);
    assert!(!gs.lost(1));
    assert!(gs.take_events().contains(&Event::Found { drone: 1 }));
    assert_eq!(gs.outcome(), Some(&Outcome::Flown));
}

#[test]
fn an_abort_in_flight_spares_the_drones_that_finished() {
    let (mut gs, l, id) = launched(3);
    let mut out = Vec::new();
    let d0 = heartbeat(0, id, DroneState::Finished);
    let f = [
        heartbeat(1, id, DroneState::Flying),
        heartbeat(2, id, DroneState::Holding),
    ];
    gs.poll(
        l.start_s + 1.0,
        [(0, &d0), (1, &f[0]), (2, &f[1])],
        &mut out,
    );
    gs.abort("--max-runtime-s reached", l.start_s + 1.5);
    out.clear();
    gs.poll(l.start_s + 1.5, [], &mut out);
    let aborts = commands(&out);
    assert_eq!(aborts.len(), 3, "one copy per link");
    for (_, c) in aborts {
        assert_eq!(c.targets, DroneMask::EMPTY.with(1).with(2));
    }
}
