//! The time-reallocation negotiation over a seeded simulated network: loss
//! 0–30 %, duplication, delay and jitter (reordering), complete / ring /
//! line topologies; all drones must end with bit-identical intervals that
//! meet the limits, and a cut-off drone must lead to the documented safe
//! outcome (every affected drone fails with the missing peer; nobody holds a
//! different agreed vector), without hanging.
#![cfg(feature = "std")]

mod common;

use common::{plan_for, LinkModel, Rng, SimNet, Topology};
use onboard::negotiation::{Failure, NegotiationConfig, Negotiator, Phase, Setup};
use onboard::node::{QpPlanner, TrajectorySolver};
use onboard::qp::synthetic::Scenario;
use onboard::qp::Settings;
use onboard::timeline::{Limits, Timeline, Waypoints};
use onboard::{Duration, Instant};
use protocol::{DroneState, Heartbeat, Message};

const LIMITS: Limits = Limits {
    v_max: 4.0,
    a_max: 0.4,
};

/// Waypoints along y at ~3.5 m/s with random step lengths (some too fast)
/// and lateral wiggles (some accelerations too high).
fn random_waypoints(rng: &mut Rng, n: usize, k: usize) -> Waypoints {
    let mut pts = vec![[0.0; 3]; n];
    let mut y = 0.0;
    for (i, p) in pts.iter_mut().enumerate() {
        let x = 2.0 * k as f64 + if i > 0 { rng.range(-0.08, 0.08) } else { 0.0 };
        *p = [x, y, 2.0 + 0.01 * i as f64];
        y += 1.4 * rng.range(0.8, 1.2);
    }
    Waypoints::from_points(&pts).unwrap()
}

struct Outcome {
    phases: Vec<Phase>,
    finals: Vec<Option<Vec<u32>>>,
    agreed: Vec<Option<Timeline>>,
    rounds: u16,
    messages: u64,
    bytes: u64,
    end_us: u64,
}

fn setup(n: usize, k: usize, dt: f32, limits: Limits, stretch_factor: f64) -> Setup {
    Setup {
        plan_id: 7,
        n_drones: n as u8,
        own_index: k as u8,
        dt,
        limits,
        stretch_factor,
        max_rounds: 50,
    }
}

fn payload_len(m: &Message) -> u64 {
    let mut buf = [0u8; 255];
    m.encode_payload(&mut buf).unwrap() as u64 + 12
}

/// Runs the negotiation of `waypoints` (one per drone) to the end.
fn run(
    waypoints: &[Waypoints],
    topology: Topology,
    model: LinkModel,
    seed: u64,
    cut: &[(usize, u64)],
) -> Outcome {
    run_with(LIMITS, 1.0001, waypoints, topology, model, seed, cut)
}

/// [`run`] with the limits and k_e of a real plan.
fn run_with(
    limits: Limits,
    stretch_factor: f64,
    waypoints: &[Waypoints],
    topology: Topology,
    model: LinkModel,
    seed: u64,
    cut: &[(usize, u64)],
) -> Outcome {
    let n = waypoints.len();
    let mut cfg = NegotiationConfig::default();
    if let Ok(ms) = std::env::var("NEG_STALL_MS") {
        cfg.stall_timeout = Duration::from_millis(ms.parse().unwrap());
    }
    let mut drones: Vec<Negotiator> = (0..n).map(|_| Negotiator::new(cfg)).collect();
    let mut net: SimNet<Message> = SimNet::new(n, topology, model, seed);
    for &(k, at) in cut {
        net.cut[k] = Some(at);
    }
    let mut bytes = 0u64;
    // Drones start at slightly different times, as their QPs finish.
    let mut rng = Rng::new(seed ^ 0xABCD);
    let starts: Vec<u64> = (0..n).map(|_| (rng.unit() * 50_000.0) as u64).collect();
    let mut started = vec![false; n];
    let mut deadline = vec![Some(0u64); n];
    let mut next_hb = vec![0u64; n];
    let mut now = 0u64;
    let limit = 120_000_000; // 120 s of simulated time: a hang fails the test
    loop {
        for k in 0..n {
            if !started[k] && now >= starts[k] {
                started[k] = true;
                let _ = drones[k].start(
                    Instant::from_micros(now),
                    setup(n, k, 0.4, limits, stretch_factor),
                    &waypoints[k],
                );
            }
        }
        for (to, _from, msg) in net.due(now) {
            if !started[to] {
                continue;
            }
            match &msg {
                Message::Heartbeat(h) => {
                    let ready = matches!(h.state, DroneState::Ready);
                    drones[to].peer_ready(h.drone_index, h.plan_id, ready)
                }
                m => drones[to].handle(Instant::from_micros(now), m),
            }
            deadline[to] = Some(now);
        }
        for k in 0..n {
            if !started[k] || deadline[k].is_none_or(|d| d > now) {
                continue;
            }
            let mut outbox = Vec::new();
            deadline[k] = drones[k]
                .poll(Instant::from_micros(now), &mut |m: &Message| {
                    outbox.push(m.clone())
                })
                .map(|t| t.micros().max(now + 1));
            if now >= next_hb[k] {
                let state = match drones[k].phase() {
                    Phase::Agreed => DroneState::Ready,
                    Phase::Failed(_) => DroneState::Error { code: 1 },
                    _ => DroneState::Negotiating,
                };
                outbox.push(Message::Heartbeat(Heartbeat {
                    state,
                    plan_id: 7,
                    drone_index: k as u8,
                    round: drones[k].round(),
                    uptime_ms: (now / 1000) as u32,
                }));
                next_hb[k] = now + 1_000_000;
            }
            for m in &outbox {
                bytes += payload_len(m);
                net.broadcast(now, k, m);
            }
        }
        let done = (0..n)
            .all(|k| started[k] && matches!(drones[k].phase(), Phase::Agreed | Phase::Failed(_)));
        if done || now > limit {
            break;
        }
        let mut next = now + 1_000_000;
        if let Some(t) = net.next_at() {
            next = next.min(t);
        }
        for k in 0..n {
            if !started[k] {
                next = next.min(starts[k]);
            }
            if let Some(d) = deadline[k] {
                next = next.min(d);
            }
            next = next.min(next_hb[k]);
        }
        now = next.max(now + 1);
    }
    assert!(now <= limit, "negotiation did not end within {limit} µs");
    Outcome {
        phases: drones.iter().map(|d| d.phase()).collect(),
        finals: drones
            .iter()
            .map(|d| d.final_intervals().map(|v| v.codes().to_vec()))
            .collect(),
        agreed: drones.iter().map(|d| d.timeline().copied()).collect(),
        rounds: {
            if std::env::var("NEG_DEBUG").is_ok() {
                for d in &drones {
                    println!("round {} stats {:?}", d.round(), d.stats());
                }
            }
            drones.iter().map(|d| d.stats().rounds).max().unwrap_or(0)
        },
        messages: net.sent,
        bytes,
        end_us: now,
    }
}

fn assert_agreed(o: &Outcome, what: &str) {
    for (k, p) in o.phases.iter().enumerate() {
        assert_eq!(*p, Phase::Agreed, "{what}: drone {k} ended {p:?}");
    }
    let first = o.finals[0].as_ref().unwrap();
    for (k, f) in o.finals.iter().enumerate() {
        assert_eq!(
            f.as_ref().unwrap(),
            first,
            "{what}: drone {k} holds other intervals"
        );
    }
    for (k, tl) in o.agreed.iter().enumerate() {
        let c = tl.as_ref().unwrap().check(LIMITS);
        assert!(c.ok(), "{what}: drone {k} violates the limits: {c:?}");
        assert!(c.max_speed <= LIMITS.v_max && c.max_accel <= LIMITS.a_max);
        assert!(c.max_second_difference <= LIMITS.a_max);
    }
}

/// No two drones may hold different final vectors, whatever happened.
fn assert_never_split(o: &Outcome, what: &str) {
    let finals: Vec<&Vec<u32>> = o.finals.iter().flatten().collect();
    for f in &finals {
        assert_eq!(*f, finals[0], "{what}: two different final vectors");
    }
}

fn random_swarm(n: usize, n_wp: usize, seed: u64) -> Vec<Waypoints> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|k| random_waypoints(&mut rng, n_wp, k))
        .collect()
}

#[test]
fn perfect_network_agrees_in_few_rounds() {
    for (n, topo) in [
        (4, Topology::Complete),
        (4, Topology::Ring),
        (4, Topology::Line),
    ] {
        let w = random_swarm(n, 60, 1);
        let o = run(&w, topo, LinkModel::PERFECT, 1, &[]);
        assert_agreed(&o, &format!("{topo:?}"));
        println!(
            "{n} drones {topo:?}: {} rounds, {} messages, {} bytes, {:.3} s",
            o.rounds,
            o.messages,
            o.bytes,
            o.end_us as f64 * 1e-6
        );
        // Rounds 0–5 per interval, the uniform fallback in round 6 and its
        // confirmation: never more than 8.
        assert!(o.rounds <= 8, "{} rounds", o.rounds);
    }
}

#[test]
fn lossy_networks_agree_bit_for_bit() {
    let mut worst_rounds = 0;
    for topo in [Topology::Complete, Topology::Ring, Topology::Line] {
        for loss in [0.0, 0.1, 0.2, 0.3] {
            for seed in 1..=4u64 {
                let n = 3 + (seed as usize % 4) * 2; // 5, 7, 9, 3 drones
                let w = random_swarm(n, 20 + 11 * seed as usize, seed);
                let o = run(&w, topo, LinkModel::lossy(loss), seed * 31 + 7, &[]);
                let what = format!("{n} drones, {topo:?}, loss {loss}, seed {seed}");
                assert_agreed(&o, &what);
                worst_rounds = worst_rounds.max(o.rounds);
                if seed == 1 {
                    println!(
                        "{what}: {} rounds, {} messages, {} bytes, {:.2} s",
                        o.rounds,
                        o.messages,
                        o.bytes,
                        o.end_us as f64 * 1e-6
                    );
                }
            }
        }
    }
    assert!(worst_rounds <= 8, "worst {worst_rounds} rounds");
}

#[test]
fn sixteen_drones_on_a_line_agree() {
    // Diameter 15: the flooding needs relays through every drone.
    let w = random_swarm(16, 64, 9);
    let loss = std::env::var("NEG_LOSS").map_or(0.2, |l| l.parse().unwrap());
    let o = run(&w, Topology::Line, LinkModel::lossy(loss), 9, &[]);
    for (k, p) in o.phases.iter().enumerate() {
        println!("drone {k}: {p:?} final {}", o.finals[k].is_some());
    }
    assert_agreed(&o, "16 drones, line, 20 % loss");
    println!(
        "16 drones line 20 % loss: {} rounds, {} messages, {} bytes, {:.2} s",
        o.rounds,
        o.messages,
        o.bytes,
        o.end_us as f64 * 1e-6
    );
}

#[test]
fn qp_trajectories_of_the_corridor_agree() {
    let sc = Scenario::reference();
    let mut planner = QpPlanner::new(Settings::default()).unwrap();
    let mut w = Vec::new();
    let mut input = Box::new(QpPlanner::scratch());
    for k in 0..sc.n_drones() {
        let plan = plan_for(&sc, k, 7);
        let mut wp = Waypoints::EMPTY;
        planner
            .solve(&plan, &mut input, &mut wp)
            .expect("QP solves");
        w.push(wp);
    }
    let before: Vec<_> = w
        .iter()
        .map(|wp| {
            let base = onboard::timeline::Intervals::uniform(wp.len() - 1, 0.4).unwrap();
            Timeline::new(*wp, base).unwrap().check(LIMITS)
        })
        .collect();
    let o = run(&w, Topology::Ring, LinkModel::lossy(0.2), 3, &[]);
    assert_agreed(&o, "corridor ring 20 %");
    let tl = o.agreed[0].unwrap();
    println!(
        "corridor: violations before {:?}; after {} rounds duration {:.3} s (nominal {:.3} s), {} messages",
        before
            .iter()
            .map(|c| (c.speed_violations, c.accel_violations))
            .collect::<Vec<_>>(),
        o.rounds,
        tl.duration(),
        0.4 * (tl.waypoints.len() - 1) as f64,
        o.messages
    );
}

#[test]
fn cut_off_drone_stalls_everyone_safely() {
    for topo in [Topology::Complete, Topology::Ring, Topology::Line] {
        let w = random_swarm(4, 40, 5);
        let o = run(&w, topo, LinkModel::lossy(0.1), 5, &[(3, 0)]);
        for (k, p) in o.phases.iter().enumerate() {
            match p {
                Phase::Failed(Failure::Stalled { missing }) => {
                    if k != 3 {
                        assert!(
                            missing.contains(3),
                            "{topo:?}: drone {k} missing {missing:?}"
                        );
                    }
                }
                // On a line the far side fails for the same reason.
                other => panic!("{topo:?}: drone {k} ended {other:?}"),
            }
        }
        let stall = NegotiationConfig::default().stall_timeout;
        assert!(
            o.end_us < stall.micros() + 1_000_000,
            "took {} µs",
            o.end_us
        );
    }
}

#[test]
fn drone_cut_off_at_any_moment_never_splits_the_swarm() {
    // Cut drone 2 at many moments during and after the negotiation: every
    // drone ends Agreed (all with the same vector) or Failed, never two
    // different vectors, and those that agreed checked the limits.
    let w = random_swarm(4, 30, 11);
    let mut outcomes = [0usize; 2];
    for (i, at) in (0..40u64).map(|i| (i, i * 15_000)) {
        let o = run(
            &w,
            Topology::Ring,
            LinkModel::lossy(0.15),
            100 + i,
            &[(2, at)],
        );
        assert_never_split(&o, &format!("cut at {at} µs"));
        for (k, p) in o.phases.iter().enumerate() {
            match p {
                Phase::Agreed => {
                    outcomes[0] += 1;
                    assert!(o.agreed[k].unwrap().check(LIMITS).ok());
                }
                Phase::Failed(_) => outcomes[1] += 1,
                other => panic!("drone {k} ended {other:?}"),
            }
        }
    }
    println!(
        "cut-off sweep: {} drone outcomes agreed, {} failed",
        outcomes[0], outcomes[1]
    );
    assert!(outcomes[1] > 0, "the sweep should include failures");
}

#[test]
fn single_drone_agrees_alone() {
    let w = random_swarm(1, 20, 2);
    let mut d = Negotiator::new(NegotiationConfig::default());
    d.start(Instant::ZERO, setup(1, 0, 0.4, LIMITS, 1.0001), &w[0])
        .unwrap();
    assert_eq!(d.phase(), Phase::Agreed);
    assert!(d.timeline().unwrap().check(LIMITS).ok());
    let _ = Duration::ZERO;
}

#[path = "data/corridor_waypoints.rs"]
mod corridor_waypoints;

/// Regression (sitl `--node onboard` escalated to 1.6–26 s intervals): the
/// QP trajectories of paper-corridor as the node computes them from the
/// ground's plan sit on a_max at many waypoints, and the node checks against
/// the plan's f32 limits less 1 ppm (`Limits::from_plan`), so almost every
/// waypoint violates by a few ppm. Stretching one pair of intervals of a
/// 3.5 m/s trajectory by ε creates a speed step of 3.5 ε m/s next to it,
/// ~9 ε m/s² at Δt = 0.4 s against the 0.8 ε m/s² it removes: the
/// per-interval rule amplified its own violations ~11× per pass. The
/// agreed timeline must stretch only by about k_e (the seed: 1.0001^20).
#[test]
fn corridor_qp_trajectories_with_plan_limits_stretch_only_slightly() {
    let limits = Limits::from_plan(4.0, 0.4);
    let k_e = f64::from(1.0001f32);
    let w: Vec<Waypoints> = corridor_waypoints::CORRIDOR_WAYPOINTS
        .iter()
        .map(|p| Waypoints::from_points(p).unwrap())
        .collect();
    let nominal = 0.4 * (w[0].len() - 1) as f64;
    for (topo, model, what) in [
        (Topology::Complete, LinkModel::PERFECT, "complete"),
        (Topology::Ring, LinkModel::lossy(0.2), "ring 20 %"),
    ] {
        let o = run_with(limits, k_e, &w, topo, model, 11, &[]);
        assert_agreed(&o, what);
        for (k, tl) in o.agreed.iter().enumerate() {
            let c = tl.as_ref().unwrap().check(limits);
            assert!(c.ok(), "{what}: drone {k} violates the plan limits: {c:?}");
        }
        let tl = o.agreed[0].unwrap();
        let stretch = tl.duration() / nominal;
        println!(
            "corridor (plan limits, {what}): {} rounds, duration {:.4} s (nominal {nominal:.3} s, stretch {stretch:.6}), {} messages",
            o.rounds,
            tl.duration(),
            o.messages
        );
        assert!(
            stretch <= 1.0001f64.powi(20),
            "{what}: stretched {stretch} (intervals {:?})",
            tl.intervals
        );
        for j in 0..tl.intervals.len() {
            let dt = tl.intervals.seconds(j);
            assert!(dt < 0.4 * 1.003, "{what}: interval {j} is {dt} s");
        }
    }
}

#[path = "data/stretch_scenarios.rs"]
mod stretch_scenarios;

#[path = "optimum/mod.rs"]
mod optimum;

/// Issue #14: on four corridors (the QP trajectories the onboard node
/// computes in `sitl run`), the negotiated vector arrives within 3 % of the
/// shortest common vector with every Δt_i ≥ t_s, solved independently
/// (`optimum`: log-barrier Newton on speed and second difference), in at
/// most 8 rounds, and a ring with 20 % loss agrees on the same bits.
#[test]
fn per_interval_stretch_arrives_near_the_independent_optimum() {
    for sc in &stretch_scenarios::SCENARIOS {
        let limits = Limits::from_plan(sc.v_max, sc.a_max);
        let k_e = f64::from(1.0001f32);
        let dt = f64::from(sc.dt);
        let w: Vec<Waypoints> = sc
            .waypoints
            .iter()
            .map(|p| Waypoints::from_points(p).unwrap())
            .collect();
        let steps: Vec<optimum::Steps> =
            sc.waypoints.iter().map(|p| optimum::Steps::of(p)).collect();
        let problem = optimum::Problem {
            drones: &steps,
            v_max: limits.v_max,
            a_max: limits.a_max,
            dt,
        };
        let opt = problem.solve();
        assert!(
            opt.max_violation <= 1e-9,
            "{}: optimum violates by {}",
            sc.name,
            opt.max_violation
        );
        let arrival = sc.arrival_step - 1;
        let opt_arrival: f64 = opt.t[..arrival].iter().sum();
        let opt_total: f64 = opt.t.iter().sum();
        println!(
            "{}: optimum after {} barrier steps, {} Newton steps",
            sc.name, opt.outer, opt.newton
        );
        let mut first: Option<Vec<u32>> = None;
        for (topo, model, what) in [
            (Topology::Complete, LinkModel::PERFECT, "complete"),
            (Topology::Ring, LinkModel::lossy(0.2), "ring 20 %"),
        ] {
            let o = run_with(limits, k_e, &w, topo, model, 11, &[]);
            for (k, p) in o.phases.iter().enumerate() {
                assert_eq!(
                    *p,
                    Phase::Agreed,
                    "{} {what}: drone {k} ended {p:?}",
                    sc.name
                );
            }
            let codes = o.finals[0].clone().unwrap();
            for f in &o.finals {
                assert_eq!(
                    f.as_ref().unwrap(),
                    &codes,
                    "{} {what}: drones differ",
                    sc.name
                );
            }
            for (k, tl) in o.agreed.iter().enumerate() {
                let c = tl.as_ref().unwrap().check(limits);
                assert!(c.ok(), "{} {what}: drone {k} violates: {c:?}", sc.name);
            }
            let tl = o.agreed[0].unwrap();
            let got = tl.time_of(arrival);
            let longest = (0..tl.intervals.len())
                .map(|j| tl.intervals.seconds(j))
                .fold(0.0, f64::max);
            println!(
                "{} ({} drones, {what}): {} rounds, arrival {got:.3} s vs optimum {opt_arrival:.3} s ({:+.2} %), total {:.3} s vs {opt_total:.3} s, longest interval {longest:.3} s, {} messages",
                sc.name,
                w.len(),
                o.rounds,
                100.0 * (got / opt_arrival - 1.0),
                tl.duration(),
                o.messages
            );
            assert!(o.rounds <= 8, "{} {what}: {} rounds", sc.name, o.rounds);
            assert!(
                got <= 1.03 * opt_arrival,
                "{} {what}: arrival {got} vs {opt_arrival}",
                sc.name
            );
            assert!((0..tl.intervals.len()).all(|j| tl.intervals.seconds(j) >= dt));
            match &first {
                None => first = Some(codes),
                Some(f) => assert_eq!(f, &codes, "{}: {what} agreed another vector", sc.name),
            }
        }
    }
}

/// Bad input: parts whose intervals are NaN, infinite, zero, negative or
/// longer than `MAX_INTERVAL_STRETCH` × t_s are refused with a counted
/// reason and never enter the maximum: the swarm then agrees on the vector
/// it agrees on without them.
#[test]
fn bad_intervals_from_a_peer_are_refused_and_counted() {
    use onboard::negotiation::MAX_INTERVAL_STRETCH;
    use onboard::timeline::encode_interval;
    use protocol::negotiation::{split_proposal, ProposalMeta};
    use protocol::DroneMask;

    let w = random_swarm(2, 30, 3);
    let reference = run(&w, Topology::Complete, LinkModel::PERFECT, 1, &[]);
    assert_agreed(&reference, "reference");
    let mut d: Vec<Negotiator> = (0..2).map(|_| Negotiator::default()).collect();
    for (k, dk) in d.iter_mut().enumerate() {
        dk.start(Instant::ZERO, setup(2, k, 0.4, LIMITS, 1.0001), &w[k])
            .unwrap();
    }
    let absurd = encode_interval(0.4 * MAX_INTERVAL_STRETCH * 1.001);
    let bad = [
        f32::NAN.to_bits(),
        (-0.4f32).to_bits(),
        0,
        f32::INFINITY.to_bits(),
        absurd,
    ];
    for (j, &code) in bad.iter().enumerate() {
        let mut codes = [0.5f32.to_bits(); 29];
        codes[3 + j] = code;
        let meta = ProposalMeta {
            plan_id: 7,
            round: 0,
            sender: 1,
            agreed: DroneMask::EMPTY.with(1),
            stable_rounds: 0,
        };
        let forged = split_proposal(meta, &codes).unwrap().next().unwrap();
        d[0].handle(Instant::ZERO, &Message::Proposal(forged));
    }
    let s = d[0].stats();
    assert_eq!(
        (
            s.rejected,
            s.rejected_invalid,
            s.rejected_absurd,
            s.rejected_malformed
        ),
        (5, 4, 1, 0),
        "{s:?}"
    );
    // Now the real exchange, directly between the two.
    let mut now = 0u64;
    while !d
        .iter()
        .all(|x| matches!(x.phase(), Phase::Agreed | Phase::Failed(_)))
    {
        assert!(now < 10_000_000, "no agreement");
        for k in 0..2 {
            let mut out = Vec::new();
            d[k].poll(Instant::from_micros(now), &mut |m: &Message| {
                out.push(m.clone())
            });
            for m in &out {
                d[1 - k].handle(Instant::from_micros(now), m);
            }
        }
        now += 10_000;
    }
    for (k, dk) in d.iter().enumerate() {
        assert_eq!(dk.phase(), Phase::Agreed, "drone {k}");
        assert_eq!(
            dk.final_intervals().unwrap().codes(),
            &reference.finals[0].as_ref().unwrap()[..],
            "drone {k} adopted a forged interval"
        );
    }
}

/// The per-interval stretch is a monotone function of the base on the QP
/// trajectories of every corridor: x ≤ y ⇒ raise(x) ≤ raise(y), the property
/// the convergence argument of docs/method.md rests on.
#[test]
fn stretch_is_monotone_on_the_corridors() {
    use onboard::timeline::{encode_interval, Intervals};
    let mut rng = Rng::new(5);
    for sc in &stretch_scenarios::SCENARIOS {
        let limits = Limits::from_plan(sc.v_max, sc.a_max);
        for p in sc.waypoints {
            let w = Waypoints::from_points(p).unwrap();
            let n = w.len() - 1;
            for _ in 0..100 {
                let mut a = Intervals::uniform(n, sc.dt).unwrap();
                let mut b = a;
                // Bases around the agreed profiles: up to 60 % longer, and
                // b up to 2 % above a.
                let (mut ca, mut cb) = (vec![0u32; n], vec![0u32; n]);
                for j in 0..n {
                    let t = f64::from(sc.dt) * (1.0 + 0.6 * rng.unit() * rng.unit());
                    ca[j] = encode_interval(t);
                    cb[j] = encode_interval(t * (1.0 + 0.02 * rng.unit()));
                }
                a.merge_max(0, &ca);
                b.merge_max(0, &cb);
                let (mut ra, mut rb) = (a, b);
                onboard::stretch::raise(&w, &mut ra, limits);
                onboard::stretch::raise(&w, &mut rb, limits);
                for j in 0..n {
                    assert!(
                        ra.codes()[j] <= rb.codes()[j],
                        "{}: interval {j}: {} > {}",
                        sc.name,
                        ra.seconds(j),
                        rb.seconds(j)
                    );
                }
            }
        }
    }
}
