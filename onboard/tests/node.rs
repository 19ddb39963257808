//! Whole drones: a ground uplinks each drone's plan as signed frames over a
//! lossy simulated network, the drones solve their QPs, negotiate over a
//! ring, report Ready, launch and stream setpoints; plus commands, a bad
//! plan and a silent drone.
#![cfg(feature = "std")]

mod common;

use common::{plan_for, LinkModel, SimNet, Topology};
use onboard::host::NodeReportFile;
use onboard::node::{
    error_code, AutopilotOutput, Destination, Link, Node, NodeConfig, Output, QpPlanner,
};
use onboard::qp::synthetic::Scenario;
use onboard::qp::Settings;
use onboard::setpoint::Setpoint;
use onboard::{Duration, Instant};
use protocol::{
    Command, CommandAction, DroneMask, DronePlan, DroneState, Encoder, Message, PlanAck,
    PlanUplink, SigningKey, Timestamp, MAX_FRAME_LEN,
};

const KEY: [u8; 32] = [0x5A; 32];

/// What a drone's stand-in autopilot reports to its node (LOCAL_POSITION_NED).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Autopilot {
    /// Nothing: the monitor is never armed.
    Off,
    /// Exactly on the committed trajectory (a perfect vehicle).
    Follow,
    /// Stuck here, whatever the setpoints say.
    Stuck([f64; 3]),
    /// The link went silent.
    Silent,
}

/// A drone with its radio.
struct Drone {
    node: Box<Node<QpPlanner>>,
    link: Link,
    states: Vec<DroneState>,
    setpoints: Vec<Setpoint>,
    deadline: u64,
    autopilot: Autopilot,
}

struct World {
    drones: Vec<Drone>,
    radio: SimNet<Vec<u8>>,  // between drones
    uplink: SimNet<Vec<u8>>, // index n is the ground, linked to every drone
    ground: Encoder,
    ground_rx: Link,
    plans: Vec<DronePlan>,
    acks: Vec<Option<PlanAck>>,
    states: Vec<Option<DroneState>>,
    cmd_seq: u16,
    now: u64,
}

fn ts(now: u64) -> Timestamp {
    Timestamp::from_ticks(1_000_000 + now / 10)
}

impl World {
    fn new(plans: Vec<DronePlan>, topology: Topology, model: LinkModel, seed: u64) -> World {
        let n = plans.len();
        let drones = (0..n)
            .map(|k| {
                let mut cfg = NodeConfig::new(k as u8 + 1);
                cfg.expected_index = Some(k as u8);
                Drone {
                    node: Box::new(
                        Node::new(cfg, QpPlanner::new(Settings::default()).unwrap()).unwrap(),
                    ),
                    link: Link::new(k as u8 + 1, Some(SigningKey::new(KEY))),
                    states: vec![DroneState::Idle],
                    setpoints: Vec::new(),
                    deadline: 0,
                    autopilot: Autopilot::Off,
                }
            })
            .collect();
        World {
            drones,
            radio: SimNet::new(n, topology, model, seed),
            // The ground's radio link keeps frames in order (a serial telemetry
            // radio does): with signing, a frame overtaken by a later one of the
            // same sender is dropped as a replay, see docs/method.md.
            uplink: SimNet::new(
                n + 1,
                Topology::Complete,
                LinkModel {
                    jitter_us: 0,
                    ..model
                },
                seed + 1,
            ),
            ground: Encoder::with_signing(255, 190, SigningKey::new(KEY), 0),
            ground_rx: Link::new(255, Some(SigningKey::new(KEY))),
            acks: vec![None; n],
            states: vec![None; n],
            plans,
            cmd_seq: 0,
            now: 0,
        }
    }

    fn ground_send(&mut self, to: Option<usize>, msg: &Message) {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let len = self.ground.encode(msg, ts(self.now), &mut buf).unwrap();
        let n = self.drones.len();
        match to {
            Some(k) => self.uplink.unicast(self.now, n, k, &buf[..len].to_vec()),
            None => self.uplink.broadcast(self.now, n, &buf[..len].to_vec()),
        }
    }

    fn uplink_plans(&mut self) {
        for k in 0..self.plans.len() {
            let plan = self.plans[k].clone();
            let up = PlanUplink::new(&plan, k as u8 + 1).unwrap();
            for i in up.to_send(self.acks[k].as_ref()) {
                let m = up.message(i).unwrap();
                self.ground_send(Some(k), &m);
            }
        }
    }

    fn command(&mut self, action: CommandAction) {
        self.command_at(action, Command::AT_ONCE);
    }

    fn command_at(&mut self, action: CommandAction, start_at: u64) {
        self.cmd_seq += 1;
        let c = Message::Command(Command {
            plan_id: 0,
            targets: DroneMask::ALL,
            seq: self.cmd_seq,
            action,
            start_at,
        });
        for _ in 0..3 {
            self.ground_send(None, &c);
        }
    }

    /// Advances simulated time to `until` µs, driving every drone.
    fn run_until(&mut self, until: u64, mut ground_tick: impl FnMut(&mut World)) {
        let n = self.drones.len();
        let mut next_ground = self.now;
        while self.now < until {
            let now = self.now;
            if now >= next_ground {
                ground_tick(self);
                next_ground = now + 300_000;
            }
            let mut inboxes: Vec<Vec<Message>> = vec![Vec::new(); n];
            for (to, _from, bytes) in self.radio.due(now).into_iter().chain(self.uplink.due(now)) {
                if to == n {
                    let (acks, states) = (&mut self.acks, &mut self.states);
                    self.ground_rx.receive(&bytes, |f| match f.message {
                        Message::PlanAck(a) => acks[usize::from(f.sysid) - 1] = Some(a),
                        Message::Heartbeat(h) if h.drone_index != 0xFF => {
                            states[usize::from(h.drone_index)] = Some(h.state)
                        }
                        _ => {}
                    });
                    continue;
                }
                let d = &mut self.drones[to];
                d.link.receive(&bytes, |f| inboxes[to].push(f.message));
            }
            for (k, inbox) in inboxes.into_iter().enumerate() {
                let d = &mut self.drones[k];
                if inbox.is_empty() && d.deadline > now {
                    continue;
                }
                let ned = |p: [f64; 3]| [p[1] as f32, p[0] as f32, -p[2] as f32];
                let at = Instant::from_micros(now);
                match (d.autopilot, d.node.setpoint_at(at)) {
                    (Autopilot::Follow, Some(s)) => {
                        d.node
                            .on_autopilot_position(at, ned(s.position), ned(s.velocity))
                    }
                    (Autopilot::Stuck(p), _) => d.node.on_autopilot_position(at, ned(p), [0.0; 3]),
                    _ => {}
                }
                let mut radio_out: Vec<(Destination, Vec<u8>)> = Vec::new();
                let (link, states, setpoints) = (&mut d.link, &mut d.states, &mut d.setpoints);
                let next = d
                    .node
                    .poll(Instant::from_micros(now), inbox.iter(), &mut |o| match o {
                        Output::Radio { to, message } => {
                            let mut buf = [0u8; MAX_FRAME_LEN];
                            let len = link.encode(message, ts(now), &mut buf).unwrap();
                            radio_out.push((to, buf[..len].to_vec()));
                        }
                        Output::StateChanged { to, .. } => states.push(to),
                        Output::Autopilot(AutopilotOutput::Setpoint { enu, .. }) => {
                            setpoints.push(enu)
                        }
                        Output::Autopilot(_) => {}
                    });
                d.deadline = next.map_or(now + 100_000, |t| t.micros().max(now + 1));
                for (to, bytes) in radio_out {
                    if matches!(to, Destination::Peers | Destination::Everyone) {
                        self.radio.broadcast(now, k, &bytes);
                    }
                    if matches!(to, Destination::Ground | Destination::Everyone) {
                        self.uplink.unicast(now, k, n, &bytes);
                    }
                }
            }
            let mut next = (now + 100_000).min(next_ground).min(until);
            for d in &self.drones {
                next = next.min(d.deadline);
            }
            for t in [self.radio.next_at(), self.uplink.next_at()]
                .into_iter()
                .flatten()
            {
                next = next.min(t);
            }
            self.now = next.max(now + 1);
        }
    }
}

fn corridor_plans(plan_id: u32) -> Vec<DronePlan> {
    let sc = Scenario::reference();
    (0..sc.n_drones())
        .map(|k| plan_for(&sc, k, plan_id))
        .collect()
}

fn uplink_until_acknowledged(w: &mut World) {
    let done = w.acks.iter().zip(&w.plans).all(|(a, p)| {
        a.is_some_and(|a| a.plan_id == p.plan_id && a.status == protocol::AckStatus::Complete)
    });
    if !done {
        w.uplink_plans();
    }
}

#[test]
fn swarm_plans_negotiates_launches_and_flies_within_limits() {
    for (seed, topology) in [
        (42, Topology::Ring),
        (43, Topology::Line),
        (44, Topology::Complete),
    ] {
        fly_swarm(seed, topology);
    }
}

fn fly_swarm(seed: u64, topology: Topology) {
    let mut w = World::new(corridor_plans(3), topology, LinkModel::lossy(0.2), seed);
    w.run_until(15_000_000, |w| {
        uplink_until_acknowledged(w);
    });
    for (k, d) in w.drones.iter().enumerate() {
        assert_eq!(
            d.node.state(),
            DroneState::Ready,
            "drone {k}: {:?}",
            d.states
        );
        assert_eq!(
            d.states[..5],
            [
                DroneState::Idle,
                DroneState::PlanIncomplete,
                DroneState::Planning,
                DroneState::Negotiating,
                DroneState::Ready,
            ],
            "drone {k}"
        );
    }
    assert!(
        w.states.iter().all(|s| *s == Some(DroneState::Ready)),
        "ground sees {:?}",
        w.states
    );
    let first = *w.drones[0].node.timeline().unwrap();
    for d in &w.drones {
        let tl = d.node.timeline().unwrap();
        assert_eq!(
            tl.intervals.codes(),
            first.intervals.codes(),
            "identical timelines"
        );
        assert!(tl
            .check(onboard::timeline::Limits {
                v_max: 4.0,
                a_max: 0.4
            })
            .ok());
    }
    let t_launch = w.now;
    w.command(CommandAction::Launch);
    let duration = first.duration() + 12.0;
    w.run_until(t_launch + (duration * 1e6) as u64, |_| {});
    for (k, d) in w.drones.iter().enumerate() {
        assert_eq!(
            d.node.state(),
            DroneState::Finished,
            "drone {k} after the flight"
        );
        let flying: Vec<&Setpoint> = d.setpoints.iter().filter(|s| s.t > 0.0).collect();
        let rate = flying.len() as f64 / flying.last().unwrap().t;
        assert!(rate >= 19.0, "setpoint rate {rate} Hz");
        for s in &d.setpoints {
            let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            assert!(
                n(s.velocity) <= 4.0 + 1e-9,
                "drone {k} speed {} at t={}",
                n(s.velocity),
                s.t
            );
            assert!(
                n(s.acceleration) <= 0.4 + 1e-9,
                "drone {k} accel {} at t={}",
                n(s.acceleration),
                s.t
            );
        }
    }
    let s = w.drones[0].node.stats();
    println!(
        "flight: QP {} iterations, {} negotiation rounds, {} proposals, {} commits, {} setpoints, radio {} frames",
        s.solve.unwrap().iterations,
        s.negotiation.rounds,
        s.negotiation.proposals_sent,
        s.negotiation.commits_sent,
        s.setpoints,
        w.drones[0].link.stats().frames_out
    );
}

#[test]
fn hold_pauses_the_flight_clock_and_resume_continues() {
    let mut w = World::new(corridor_plans(4), Topology::Complete, LinkModel::PERFECT, 7);
    w.run_until(5_000_000, uplink_until_acknowledged);
    assert!(w.drones.iter().all(|d| d.node.state() == DroneState::Ready));
    w.command(CommandAction::Launch);
    w.run_until(w.now + 3_000_000, |_| {});
    w.command(CommandAction::Hold);
    w.run_until(w.now + 2_000_000, |_| {});
    let d = &w.drones[0];
    assert_eq!(d.node.state(), DroneState::Holding);
    let held = *d.setpoints.last().unwrap();
    assert_eq!(held.velocity, [0.0; 3]);
    let t_held = d.node.flight_time(Instant::from_micros(w.now));
    assert!(t_held.is_none(), "clock paused while holding");
    w.command(CommandAction::Resume);
    w.run_until(w.now + 1_000_000, |_| {});
    let d = &w.drones[0];
    assert_eq!(d.node.state(), DroneState::Flying);
    let t = d.node.flight_time(Instant::from_micros(w.now)).unwrap();
    assert!(
        (3.5..4.5).contains(&t),
        "flight time {t} s after 3 s + 1 s of flight"
    );
    w.command(CommandAction::Abort);
    w.run_until(w.now + 500_000, |_| {});
    for d in &w.drones {
        assert_eq!(
            d.node.state(),
            DroneState::Error {
                code: error_code::ABORTED
            }
        );
        assert_eq!(
            d.setpoints.last().unwrap().velocity,
            [0.0; 3],
            "holds after abort"
        );
    }
}

#[test]
fn plan_for_another_index_is_rejected_and_reported() {
    let mut plans = corridor_plans(5);
    plans.truncate(2);
    plans[1].drone_index = 0; // drone 2 (sysid 2) expects index 1
    let mut w = World::new(plans, Topology::Complete, LinkModel::PERFECT, 3);
    w.run_until(2_000_000, uplink_until_acknowledged);
    let d = &w.drones[1];
    assert_eq!(
        d.node.state(),
        DroneState::Error {
            code: error_code::PLAN_REJECTED | 4
        }
    );
    assert!(matches!(
        w.acks[1],
        Some(PlanAck {
            status: protocol::AckStatus::Rejected(protocol::PlanError::DroneIndex),
            ..
        })
    ));
    // Its peer never hears a contribution from it: stalls, and names it.
    w.run_until(w.now + 5_000_000, |_| {});
    let code = match w.drones[0].node.state() {
        DroneState::Error { code } => code,
        s => panic!("drone 0 is {s:?}"),
    };
    assert!(
        code == error_code::PEER_FAILED | 1 || code == error_code::STALLED | 1,
        "drone 0 error {code:#06x}"
    );
}

#[test]
fn silent_drone_leaves_everyone_in_error_naming_it() {
    let mut w = World::new(corridor_plans(6), Topology::Ring, LinkModel::lossy(0.1), 9);
    w.radio.cut[2] = Some(0);
    w.run_until(8_000_000, uplink_until_acknowledged);
    for (k, d) in w.drones.iter().enumerate() {
        let DroneState::Error { code } = d.node.state() else {
            panic!("drone {k} is {:?}", d.node.state());
        };
        assert_eq!(code & 0xFF00, error_code::STALLED, "drone {k}: {code:#06x}");
        if k != 2 {
            assert_eq!(code & 0xFF, 2, "drone {k} names drone 2");
        }
        assert!(d.setpoints.is_empty(), "nobody streams a trajectory");
    }
    let _ = Duration::ZERO;
}

/// Launch with a shared `start_at` over links with 10–40 ms of delay and
/// loss: the copies arrive at different times, but every drone's t = 0 is
/// the same instant, and until then it streams P_0 at rest.
#[test]
fn launch_starts_every_drone_at_the_shared_instant() {
    let mut w = World::new(corridor_plans(8), Topology::Ring, LinkModel::lossy(0.2), 5);
    w.run_until(8_000_000, uplink_until_acknowledged);
    assert!(w.drones.iter().all(|d| d.node.state() == DroneState::Ready));
    // NodeConfig::swarm_clock_at_zero is 0 here: Instants are swarm µs.
    let start = w.now + 1_000_000;
    for d in &mut w.drones {
        d.setpoints.clear();
    }
    for _ in 0..2 {
        w.command_at(CommandAction::Launch, start);
        w.run_until(w.now + 100_000, |_| {});
    }
    w.run_until(start - 1, |_| {});
    for (k, d) in w.drones.iter().enumerate() {
        assert_eq!(d.node.state(), DroneState::Flying, "drone {k}");
        assert_eq!(
            d.node.trajectory_start(),
            Some(Instant::from_micros(start)),
            "drone {k}: shared start"
        );
        let p0 = d.node.timeline().unwrap().waypoints.points()[0];
        assert!(
            !d.setpoints.is_empty(),
            "drone {k} streams before the start"
        );
        for s in &d.setpoints {
            assert_eq!(s.velocity, [0.0; 3], "drone {k}: at rest before the start");
            let off = s.position.iter().zip(&p0).map(|(a, b)| (a - b).abs());
            assert!(off.fold(0.0, f64::max) < 1e-9, "drone {k}: on P_0");
        }
    }
    w.run_until(start + 1_000_000, |_| {});
    for d in &w.drones {
        let t = d.node.flight_time(Instant::from_micros(w.now)).unwrap();
        assert!(
            (t - 1.0).abs() < 1e-6,
            "flight time {t} s, 1 s after the start"
        );
    }
}

/// The in-flight monitor's rule (docs/protocol.md): a drone stuck off its
/// trajectory reports `Deviating`, every peer holds on a paused clock, and
/// once it is back everyone resumes together on the same timeline.
#[test]
fn a_stuck_drone_holds_the_swarm_until_it_is_back() {
    let mut w = World::new(corridor_plans(8), Topology::Complete, LinkModel::PERFECT, 9);
    w.run_until(5_000_000, uplink_until_acknowledged);
    for d in &mut w.drones {
        d.autopilot = Autopilot::Follow;
    }
    w.command(CommandAction::Launch);
    w.run_until(w.now + 4_000_000, |_| {});
    assert!(w
        .drones
        .iter()
        .all(|d| d.node.state() == DroneState::Flying));
    let threshold = w.drones[0].node.monitor_threshold_m();
    // c_d − 2 r_u of the synthetic corridor's plan.
    let p = &w.plans[0].params;
    assert!((threshold - f64::from(p.min_separation - 2.0 * p.radius)).abs() < 1e-6);
    let here = w.drones[0].setpoints.last().unwrap().position;
    w.drones[0].autopilot = Autopilot::Stuck(here);
    w.run_until(w.now + 2_000_000, |_| {});
    assert!(
        matches!(w.drones[0].node.state(), DroneState::Deviating { by_cm } if f64::from(by_cm) + 1.0 >= 100.0 * threshold),
        "{:?}",
        w.drones[0].states
    );
    for (k, d) in w.drones.iter().enumerate().skip(1) {
        assert_eq!(d.node.state(), DroneState::Holding, "drone {k}");
        assert!(d.node.flight_time(Instant::from_micros(w.now)).is_none());
        assert_eq!(d.node.peers_deviating(), DroneMask::EMPTY.with(0));
    }
    assert!(
        matches!(w.states[0], Some(DroneState::Deviating { .. })),
        "the ground sees it: {:?}",
        w.states
    );
    // Stopped dead, it is caught by its velocity error at once; stopped
    // on its held point it resumes, and trips again once the ramping
    // clock has taken the point c_d − 2 r_u away. Then it stays tripped.
    assert!(
        w.drones[0]
            .states
            .iter()
            .filter(|s| matches!(s, DroneState::Deviating { .. }))
            .count()
            <= 2
    );
    // Back on its (held) committed point: the swarm flies on together.
    w.drones[0].autopilot = Autopilot::Follow;
    w.run_until(w.now + 1_000_000, |_| {});
    let now = Instant::from_micros(w.now);
    let t0 = w.drones[0].node.flight_time(now).unwrap();
    for (k, d) in w.drones.iter().enumerate() {
        assert_eq!(d.node.state(), DroneState::Flying, "drone {k}");
        let t = d.node.flight_time(now).unwrap();
        assert!((t - t0).abs() < 0.01, "drone {k}: flight time {t} vs {t0}");
        assert_eq!(d.node.peers_deviating(), DroneMask::EMPTY);
    }
    // 7 s since the launch, 4 s of them flown before the stall: the clock
    // stood (bar the creep of one ramp) and ramps slowly after the resume.
    assert!(t0 > 4.0 && t0 < 4.5, "flight time {t0}");
}

/// An autopilot link that goes silent mid-flight trips the monitor with an
/// unknown deviation: the swarm holds (the autopilot's own fail-safe holds
/// the vehicle, PX4's offboard loss).
#[test]
fn a_lost_autopilot_link_holds_the_swarm() {
    let mut w = World::new(
        corridor_plans(9),
        Topology::Complete,
        LinkModel::PERFECT,
        10,
    );
    w.run_until(5_000_000, uplink_until_acknowledged);
    for d in &mut w.drones {
        d.autopilot = Autopilot::Follow;
    }
    w.command(CommandAction::Launch);
    w.run_until(w.now + 3_000_000, |_| {});
    w.drones[1].autopilot = Autopilot::Silent;
    w.run_until(w.now + 2_000_000, |_| {});
    assert_eq!(
        w.drones[1].node.state(),
        DroneState::Deviating { by_cm: u16::MAX }
    );
    for k in [0, 2] {
        assert_eq!(w.drones[k].node.state(), DroneState::Holding, "drone {k}");
    }
    // The ground takes over: Resume sends everyone on, the silent one too.
    w.command(CommandAction::Resume);
    w.run_until(w.now + 200_000, |_| {});
    assert_eq!(w.drones[0].node.state(), DroneState::Flying);
}

/// A drone never switches trajectories in flight: plan B, uplinked while
/// it flies plan A, is refused (acknowledged `Refused(Airborne)`) and A is
/// flown to its end. After the flight a plan that starts where the drone
/// hovers is taken; one that starts elsewhere is refused (`StartAway`).
#[test]
fn a_new_plan_in_flight_is_refused_and_after_it_only_one_starting_here() {
    use protocol::{AckStatus, Refusal};
    let mut w = World::new(corridor_plans(4), Topology::Complete, LinkModel::PERFECT, 9);
    w.run_until(5_000_000, uplink_until_acknowledged);
    assert!(w.drones.iter().all(|d| d.node.state() == DroneState::Ready));
    let first: Vec<_> = w
        .drones
        .iter()
        .map(|d| d.node.timeline().unwrap().intervals.digest())
        .collect();
    let duration = w.drones[0].node.timeline().unwrap().duration();
    w.command(CommandAction::Launch);
    w.run_until(w.now + 3_000_000, |_| {});
    assert!(w
        .drones
        .iter()
        .all(|d| d.node.state() == DroneState::Flying));
    // Plan B: a greater id, other content.
    w.plans = corridor_plans(5);
    for p in &mut w.plans {
        p.dt *= 1.1;
    }
    w.run_until(w.now + 2_000_000, uplink_until_acknowledged);
    for (k, d) in w.drones.iter().enumerate() {
        assert_eq!(d.node.state(), DroneState::Flying, "drone {k} flies on");
        assert_eq!(d.node.plan_id(), 4, "drone {k} keeps plan A");
        assert_eq!(d.node.timeline().unwrap().intervals.digest(), first[k]);
        assert_eq!(
            w.acks[k].map(|a| (a.plan_id, a.status)),
            Some((5, AckStatus::Refused(Refusal::Airborne))),
            "drone {k}"
        );
    }
    w.run_until(w.now + ((duration + 12.0) * 1e6) as u64, |_| {});
    let ends: Vec<[f64; 3]> = w
        .drones
        .iter()
        .map(|d| d.setpoints.last().unwrap().position)
        .collect();
    for (k, d) in w.drones.iter().enumerate() {
        assert_eq!(d.node.state(), DroneState::Finished, "drone {k}");
        let planned = d
            .states
            .iter()
            .filter(|s| **s == DroneState::Planning)
            .count();
        assert_eq!(planned, 1, "drone {k} planned only A: {:?}", d.states);
    }
    // Plan C starts where each drone hovers: taken. Plan D (drone 0's
    // start 5 m away): refused by drone 0.
    w.plans = corridor_plans(6);
    for (k, p) in w.plans.iter_mut().enumerate() {
        p.start = ends[k].map(|x| x as f32);
    }
    w.plans[0].start[0] += 5.0;
    w.run_until(w.now + 2_000_000, uplink_until_acknowledged);
    assert_eq!(
        w.acks[0].map(|a| (a.plan_id, a.status)),
        Some((6, AckStatus::Refused(Refusal::StartAway)))
    );
    assert_eq!(w.drones[0].node.state(), DroneState::Finished);
    for k in 1..w.drones.len() {
        assert_eq!(
            w.acks[k].map(|a| (a.plan_id, a.status)),
            Some((6, AckStatus::Complete)),
            "drone {k} takes a plan that starts where it hovers"
        );
        assert_eq!(w.drones[k].node.plan_id(), 6);
    }
}

/// Before the launch a re-plan supersedes: plan A is uplinked and agreed,
/// then plan B (a greater id, other content) — every drone drops A and
/// agrees on B.
#[test]
fn a_replan_before_launch_supersedes_plan_a() {
    let mut w = World::new(
        corridor_plans(4),
        Topology::Complete,
        LinkModel::lossy(0.1),
        21,
    );
    w.run_until(6_000_000, uplink_until_acknowledged);
    assert!(w.drones.iter().all(|d| d.node.state() == DroneState::Ready));
    let a_total = w.drones[0].node.timeline().unwrap().intervals.total();
    w.plans = corridor_plans(7);
    for p in &mut w.plans {
        p.dt *= 1.25;
    }
    w.run_until(w.now + 8_000_000, uplink_until_acknowledged);
    for (k, d) in w.drones.iter().enumerate() {
        assert_eq!(d.node.state(), DroneState::Ready, "drone {k}");
        assert_eq!(d.node.plan_id(), 7, "drone {k} holds plan B");
        let total = d.node.timeline().unwrap().intervals.total();
        assert!(
            total > a_total * 1.2,
            "drone {k}: B's timeline ({total:.2} s) is not A's ({a_total:.2} s)"
        );
    }
}

/// The `--report` file of launched nodes, from their real state: it reads
/// back equal, and each key holds what the node's own accessors say.
#[test]
fn report_file_round_trips_a_launched_node() {
    let mut w = World::new(corridor_plans(8), Topology::Ring, LinkModel::lossy(0.2), 6);
    w.run_until(8_000_000, uplink_until_acknowledged);
    assert!(w.drones.iter().all(|d| d.node.state() == DroneState::Ready));
    let start = w.now + 500_000;
    for _ in 0..2 {
        w.command_at(CommandAction::Launch, start);
        w.run_until(w.now + 100_000, |_| {});
    }
    w.run_until(start + 200_000, |_| {});
    let swarm0 = 1_700_000_000_000_000u64;
    for (k, d) in w.drones.iter().enumerate() {
        let node = &*d.node;
        let link = d.link.stats();
        let r = NodeReportFile::new(node, link, swarm0, Some(2.5), Instant::from_micros(w.now));
        let text = r.to_json();
        assert_eq!(NodeReportFile::from_json(&text).unwrap(), r, "drone {k}");

        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["sysid"], u64::from(node.config().sysid));
        assert_eq!(v["index"], k as u64);
        assert_eq!(v["state"], format!("{:?}", node.state()));
        assert_eq!(v["state"], "Flying");
        assert_eq!(v["plan_id"], 8);
        let stats = node.stats();
        assert!(stats.negotiation.rounds > 0);
        assert_eq!(v["rounds"], u64::from(stats.negotiation.rounds));
        assert_eq!(v["radio_frames_out"], u64::from(link.frames_out));
        assert_eq!(v["radio_bytes_out"], link.bytes_out);
        assert_eq!(v["radio_frames_in"], u64::from(link.frames_in));
        assert_eq!(v["radio_rejected_in"], u64::from(link.rejected_in));
        let qp = stats.solve.unwrap();
        assert_eq!(v["qp_ms"], 2.5);
        assert_eq!(v["qp_iterations"], u64::from(qp.iterations));
        assert_eq!(v["qp_objective"].as_f64(), Some(qp.objective));
        assert_eq!(v["qp_dropped_violated"], u64::from(qp.dropped_violated));
        let tl = node.timeline().unwrap();
        let points = v["waypoints"].as_array().unwrap();
        assert_eq!(points.len(), tl.waypoints.points().len());
        for (p, q) in points.iter().zip(tl.waypoints.points()) {
            for i in 0..3 {
                assert_eq!(p[i].as_f64(), Some(q[i]));
            }
        }
        let codes = tl.intervals.codes();
        for (i, &c) in codes.iter().enumerate() {
            assert_eq!(v["interval_codes"][i], u64::from(c));
            assert_eq!(
                v["intervals"][i].as_f64(),
                Some(f64::from(f32::from_bits(c)))
            );
        }
        assert_eq!(v["vector_crc"], u64::from(tl.intervals.digest()));
        assert_eq!(v["start_swarm_us"], swarm0 + start);
    }
}
