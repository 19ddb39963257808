//! The SITL run in thread mode: a lockstep loop on a shared simulated clock.
//!
//! Every tick (`tick_s`, 5 ms by default, also the autopilots' physics
//! step) the harness delivers what the network has due, hands each drone's
//! thread its inbox and the time, collects what every drone sends, steps
//! the ground station and the autopilots, and records the flown states.
//! Each onboard instance lives on its own thread with its own endpoint
//! (node number k + 1 on the network), and only talks through its inbox
//! and outbox, so the run is deterministic for a given seed however the
//! threads are scheduled.

use std::net::UdpSocket;
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

use protocol::{CommandAction, SigningKey, Timestamp};

use crate::autopilot::{Autopilot, AutopilotParams, AutopilotStats};
use crate::drone::{Input, NodeConfig, NodeReport, NodeState, Output};
use crate::ground::{Ground, SimLink};
use crate::net::{drone_node, Network, NetworkConfig, GROUND};
use crate::onboard_node::OnboardAdapter;
use crate::plans::GroundPlan;

pub use ground::station::GROUND_SYSID;
/// Longest a run may take, s (simulated in thread mode, wall clock with
/// `--processes`, where every `onboard` process also stops then).
pub const MAX_RUN_S: f64 = 600.0;
/// Every drone's radio heartbeat period, s: the `onboard` binary's default,
/// in both modes.
pub const RADIO_HEARTBEAT_S: f64 =
    onboard::NodeConfig::new(1).heartbeat_period.micros() as f64 * 1e-6;
/// Signing timestamp of shared-clock 0 in thread mode (2026-01-01, fixed so runs repeat).
pub const CLOCK_BASE_TICKS: u64 = 34_712_640_000_000;
/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The network.
    pub network: NetworkConfig,
    /// Lockstep tick and autopilot physics step, s.
    pub tick_s: f64,
    /// Autopilot settings (its `rate_hz` must be 1 / `tick_s`).
    pub autopilot: AutopilotParams,
    /// The simulated world: vehicle model, wind, estimate noise, faults.
    pub sim: crate::sim::SimConfig,
    /// Setpoint rate, Hz.
    pub setpoint_hz: f64,
    /// Recording rate of the flown states, Hz.
    pub record_hz: f64,
    /// The ground names drones that have not confirmed their plan by then, s.
    pub uplink_timeout_s: f64,
    /// Drones give up negotiating this long after their QP, s.
    pub negotiation_timeout_s: f64,
    /// Mirror every drone's MAVLink stream to UDP `host:port + k` (and pace the run in real time).
    pub mavlink_out: Option<(String, u16)>,
    /// Print progress.
    pub verbose: bool,
    /// Run every drone as the real `onboard` binary in its own OS process,
    /// talking UDP on 127.0.0.1 in real time ([`crate::process`]).
    pub processes: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            network: NetworkConfig::default(),
            tick_s: 0.005,
            autopilot: AutopilotParams::default(),
            sim: crate::sim::SimConfig::default(),
            setpoint_hz: 20.0,
            record_hz: 50.0,
            uplink_timeout_s: 10.0,
            negotiation_timeout_s: 15.0,
            mavlink_out: None,
            verbose: true,
            processes: false,
        }
    }
}

pub use ground::station::Outcome;

/// What one drone did.
#[derive(Debug, Clone)]
pub struct DroneRun {
    /// The onboard instance's final report.
    pub report: NodeReport,
    /// Shared-clock times of the flown samples, s.
    pub flown_t: Vec<f64>,
    /// Flown positions, ENU m.
    pub flown_p: Vec<[f64; 3]>,
    /// Flown velocities, m/s.
    pub flown_v: Vec<[f64; 3]>,
    /// Flown accelerations (commanded, after saturation), m/s².
    pub flown_a: Vec<[f64; 3]>,
    /// The autopilot's counters.
    pub autopilot: AutopilotStats,
    /// The drone's start, ENU m.
    pub start: [f64; 3],
    /// When [`record`](Self::record) takes the next sample (autopilot
    /// clock, s); `None` until the autopilot is spawned.
    next_sample_s: Option<f64>,
}

impl DroneRun {
    /// Drone `k` of `ground`'s formation before anything happened.
    pub fn waiting(ground: &GroundPlan, k: usize) -> DroneRun {
        DroneRun::at(crate::plans::start_position(&ground.formation, k))
    }

    /// A drone at `start` before anything happened (`sitl compare`'s
    /// online baselines, which have no ground plan).
    pub fn at(start: [f64; 3]) -> DroneRun {
        DroneRun {
            report: NodeReport::waiting(),
            flown_t: Vec::new(),
            flown_p: Vec::new(),
            flown_v: Vec::new(),
            flown_a: Vec::new(),
            autopilot: AutopilotStats::default(),
            start,
            next_sample_s: None,
        }
    }

    /// Records `ap`'s state every `period_s` of its clock, the first sample
    /// being the state it was spawned in. Both harnesses call it after the
    /// spawn and after every advance: a call finds a sample due or not, so
    /// no instant is recorded twice, whoever calls it how often (the spawn
    /// state used to be pushed by the spawn and again by the tick-counting
    /// recorder, since the spawn tick runs no physics step).
    ///
    /// # Panics
    /// If `period_s` is not > 0.
    pub fn record(&mut self, ap: &Autopilot, period_s: f64) {
        assert!(period_s > 0.0, "the recording period must be > 0");
        if !ap.is_flying() {
            return;
        }
        let due = *self.next_sample_s.get_or_insert(ap.t);
        // The autopilot's clock is a sum of physics steps: half a step of
        // slack takes the step nearest to each sampling instant.
        let slack = 0.5 * ap.step_s();
        if ap.t + slack < due {
            return;
        }
        self.flown_t.push(ap.t);
        self.flown_p.push(ap.p);
        self.flown_v.push(ap.v);
        self.flown_a.push(ap.a);
        let mut next = due + period_s;
        while next <= ap.t + slack {
            next += period_s;
        }
        self.next_sample_s = Some(next);
    }
}

/// A phase and when it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    /// Name.
    pub name: String,
    /// Shared-clock time at its end, s.
    pub sim_s: f64,
    /// Wall-clock time since the start of the run, s.
    pub wall_s: f64,
}

pub use ground::station::UplinkStats;

/// Everything a run produced.
pub struct RunResult {
    /// The ground's plan.
    pub ground: GroundPlan,
    /// Per drone.
    pub drones: Vec<DroneRun>,
    /// How it ended.
    pub outcome: Outcome,
    /// The phases, in order.
    pub phases: Vec<Phase>,
    /// Uplink figures.
    pub uplink: UplinkStats,
    /// Network counters.
    pub net: crate::net::NetStats,
    /// The network configuration used.
    pub ground_network: NetworkConfig,
    /// Launch time on the shared clock, s (if launched).
    pub launch_s: Option<f64>,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
}

impl RunResult {
    /// Wall time from the run's start until every drone had committed the
    /// same intervals (the end of the "negotiation" phase), s; NaN when
    /// they never did.
    pub fn wall_to_commit_s(&self) -> f64 {
        self.phases
            .iter()
            .find(|p| p.name == "negotiation")
            .map_or(f64::NAN, |p| p.wall_s)
    }
}

/// Harness → drone, once per tick (over a channel, or as JSON in a UDP
/// datagram to a drone process).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub enum ToDrone {
    /// Poll at this shared-clock time with these inputs.
    Tick(f64, Vec<Input>),
    /// Send the final report and stop.
    Finish,
}

/// Drone → harness, the answer to every [`ToDrone`].
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct FromDrone {
    /// What the drone sent.
    pub outputs: Vec<Output>,
    /// Its report, when it changed (always on `Finish`).
    pub report: Option<NodeReport>,
}

fn key_of(r: &NodeReport) -> ReportKey {
    (
        format!("{:?}", r.state),
        r.negotiation.rounds,
        r.launch_at.map(f64::to_bits),
        r.negotiation.committed_at.is_some(),
        r.negotiation.all_committed,
        // Tenths of a second of pause: the run's end moves with it.
        (r.paused_s * 10.0) as u64,
    )
}

/// A drone as the harness sees it: its inbox, its answers, its thread.
pub type DroneHandle = (
    mpsc::Sender<ToDrone>,
    mpsc::Receiver<FromDrone>,
    thread::JoinHandle<()>,
);

/// Key of the report fields whose change is worth sending.
pub type ReportKey = (String, u16, Option<u64>, bool, bool, u64);

/// Stack of the thread that builds a drone's node (see [`DroneInstance::new`]).
const BUILD_STACK_BYTES: usize = 16 << 20;

/// One drone's real onboard node.
pub struct DroneInstance(Box<OnboardAdapter>);

impl DroneInstance {
    /// A drone in its initial state.
    pub fn new(cfg: NodeConfig) -> Result<DroneInstance, String> {
        // In the host capacity profile the node and its QP solver are
        // ~0.5 MB each while being built by value: build them on a thread
        // with room for that, whatever the caller's stack (a test thread
        // has 2 MiB).
        thread::scope(|s| {
            thread::Builder::new()
                .name("drone-build".into())
                .stack_size(BUILD_STACK_BYTES)
                .spawn_scoped(s, move || OnboardAdapter::new(cfg).map(Box::new))
                .map_err(|e| format!("cannot start a thread to build a drone: {e}"))?
                .join()
                .map_err(|_| "building a drone panicked".to_string())?
        })
        .map(DroneInstance)
    }

    /// Answers one harness message; `last` remembers the last report sent.
    pub fn answer(&mut self, msg: ToDrone, last: &mut Option<ReportKey>) -> FromDrone {
        match msg {
            ToDrone::Tick(now, inbox) => {
                let mut outputs = Vec::new();
                self.0.poll(now, inbox, &mut outputs);
                let k = key_of(self.0.report());
                let report = (last.as_ref() != Some(&k)).then(|| self.0.report().clone());
                *last = Some(k);
                FromDrone { outputs, report }
            }
            ToDrone::Finish => FromDrone {
                outputs: Vec::new(),
                report: Some(self.0.report().clone()),
            },
        }
    }
}

fn spawn_thread(cfg: NodeConfig) -> Result<DroneHandle, String> {
    let (tx, rx) = mpsc::channel::<ToDrone>();
    let (btx, brx) = mpsc::channel::<FromDrone>();
    let name = format!("drone-{}", cfg.sysid - 1);
    let mut node = DroneInstance::new(cfg)?;
    let handle = thread::Builder::new()
        .name(name)
        .spawn(move || {
            let mut last = None;
            while let Ok(msg) = rx.recv() {
                let finish = matches!(msg, ToDrone::Finish);
                if btx.send(node.answer(msg, &mut last)).is_err() || finish {
                    return;
                }
            }
        })
        .map_err(|e| format!("cannot start a drone thread: {e}"))?;
    Ok((tx, brx, handle))
}

/// The run's signing key (a SITL key; a real swarm reads its key from configuration).
pub fn sitl_key(seed: u64) -> SigningKey {
    let mut k = [0u8; 32];
    for (i, b) in k.iter_mut().enumerate() {
        *b = (seed.rotate_left(i as u32 * 7) as u8) ^ (0x5A + i as u8);
    }
    SigningKey::new(k)
}

pub(crate) fn progress(
    verbose: bool,
    phases: &mut Vec<Phase>,
    wall0: Instant,
    name: &str,
    sim: f64,
    detail: &str,
) {
    let wall = wall0.elapsed().as_secs_f64();
    if verbose {
        eprintln!("[{wall:>7.3} s wall | t = {sim:>7.3} s] {name:<13} {detail}");
    }
    phases.push(Phase {
        name: name.to_string(),
        sim_s: sim,
        wall_s: wall,
    });
}

/// Flies `ground`'s plan.
pub fn run(ground: GroundPlan, opts: &RunOptions) -> Result<RunResult, String> {
    if opts.processes {
        return crate::process::run(ground, opts);
    }
    let wall0 = Instant::now();
    let k_count = ground.drone_plans.len();
    opts.network.validate(k_count)?;
    let mut ap_params = opts.autopilot;
    ap_params.rate_hz = 1.0 / opts.tick_s;
    let key = sitl_key(opts.network.seed);
    let mut phases = Vec::new();
    progress(
        opts.verbose,
        &mut phases,
        wall0,
        "plan",
        0.0,
        &ground.summary(),
    );

    let mut link = SimLink {
        net: Network::new(opts.network.clone(), k_count),
        for_drones: Vec::new(),
    };
    let mut drones = Vec::new();
    for k in 0..k_count {
        drones.push(spawn_thread(NodeConfig {
            sysid: (k + 1) as u8,
            setpoint_hz: opts.setpoint_hz,
            heartbeat_s: RADIO_HEARTBEAT_S,
            key: key.clone(),
            clock_base_ticks: CLOCK_BASE_TICKS,
        })?);
    }
    let mut autopilots: Vec<Autopilot> = (0..k_count)
        .map(|k| Autopilot::with_sim((k + 1) as u8, ap_params, &opts.sim, k))
        .collect();
    let mut ap_to_node: Vec<Vec<u8>> = vec![Vec::new(); k_count];
    let mut reports: Vec<Option<NodeReport>> = vec![None; k_count];
    let mut runs: Vec<DroneRun> = (0..k_count)
        .map(|k| DroneRun::waiting(&ground, k))
        .collect();
    let udp = match &opts.mavlink_out {
        Some(_) => Some(
            UdpSocket::bind("0.0.0.0:0")
                .map_err(|e| format!("--mavlink: cannot open a UDP socket: {e}"))?,
        ),
        None => None,
    };

    // Ground station state.
    // Every drone starts LAUNCH_LEAD_S after the first copy on the shared
    // clock, whatever its link delay.
    let mut g = Ground::new(&ground.drone_plans, opts, CLOCK_BASE_TICKS * 10, &key)?;
    let mut launch_s: Option<f64> = None;
    let mut qp_reported = false;
    let mut neg_reported = false;
    let stamp = |now: f64| Timestamp::from_ticks(CLOCK_BASE_TICKS + (now * 1e5) as u64);
    let record_s = 1.0 / opts.record_hz;

    let mut pace0: Option<Instant> = None;
    let mut tick: u64 = 0;
    loop {
        let now = tick as f64 * opts.tick_s;
        let now_us = (now * 1e6).round() as u64;
        if now > MAX_RUN_S {
            let longest = reports
                .iter()
                .filter_map(|r| r.as_ref()?.trajectory.as_ref().map(|t| t.duration()))
                .fold(0.0, f64::max);
            return Err(format!(
                "the run exceeded {MAX_RUN_S} s of simulated time (longest agreed trajectory: {longest:.1} s)"
            ));
        }
        crate::sim::faults::silence_radios(&opts.sim.faults, launch_s, now, &mut link.net);
        // 1. Ground station: what it heard last tick; uplink, resend,
        // launch; then the network delivers.
        let at = (now, now_us);
        if let Some(start) = g.step(&mut link, at, stamp(now), opts.verbose, &mut phases, wall0) {
            launch_s = Some(start);
        }
        let mut inboxes: Vec<Vec<Input>> = vec![Vec::new(); k_count];
        for d in link.for_drones.drain(..) {
            inboxes[d.to - 1].push(Input::Radio(d.bytes));
        }
        for k in 0..k_count {
            if !ap_to_node[k].is_empty() {
                inboxes[k].push(Input::Autopilot(std::mem::take(&mut ap_to_node[k])));
            }
        }

        // 3. Drones: one tick each, in lockstep.
        for (k, inbox) in inboxes.into_iter().enumerate() {
            drones[k]
                .0
                .send(ToDrone::Tick(now, inbox))
                .map_err(|_| format!("drone {k}'s thread stopped"))?;
        }
        for k in 0..k_count {
            let reply = drones[k]
                .1
                .recv()
                .map_err(|_| format!("drone {k}'s thread stopped"))?;
            if let Some(r) = reply.report {
                reports[k] = Some(r);
            }
            for o in reply.outputs {
                match o {
                    Output::Radio(bytes) => {
                        link.net.send(now_us, drone_node(k), GROUND, &bytes);
                        for n in link.net.drone_neighbours(drone_node(k)) {
                            link.net.send(now_us, drone_node(k), n, &bytes);
                        }
                    }
                    Output::Autopilot(bytes) => {
                        autopilots[k].receive(now, &bytes);
                        if let (Some(sock), Some((host, port))) = (&udp, &opts.mavlink_out) {
                            let _ = sock.send_to(&bytes, (host.as_str(), port + k as u16));
                        }
                    }
                }
            }
        }

        // Phase reports from the drones' state.
        if !qp_reported
            && reports
                .iter()
                .all(|r| r.as_ref().is_some_and(|r| r.qp.is_some()))
        {
            qp_reported = true;
            let ms: Vec<String> = reports
                .iter()
                .map(|r| format!("{:.2}", r.as_ref().unwrap().qp.as_ref().unwrap().ms))
                .collect();
            progress(
                opts.verbose,
                &mut phases,
                wall0,
                "qp",
                now,
                &format!(
                    "every drone solved its QP (ms per drone: {})",
                    ms.join(", ")
                ),
            );
        }
        if !neg_reported
            && reports.iter().all(|r| {
                r.as_ref()
                    .is_some_and(|r| r.negotiation.committed_at.is_some())
            })
        {
            neg_reported = true;
            let rounds = reports
                .iter()
                .map(|r| r.as_ref().unwrap().negotiation.rounds)
                .max()
                .unwrap_or(0);
            progress(
                opts.verbose,
                &mut phases,
                wall0,
                "negotiation",
                now,
                &format!("every drone committed the same intervals ({rounds} rounds)"),
            );
        }
        if g.gs.outcome().is_none() {
            let failed: Vec<(usize, String)> = reports
                .iter()
                .enumerate()
                .filter_map(|(k, r)| match r.as_ref().map(|r| &r.state) {
                    Some(NodeState::Holding(why)) => Some((k, why.clone())),
                    _ => None,
                })
                .collect();
            // A drone without its plan is the root cause when there is one:
            // the others stall negotiating without it (3 s), but the run
            // reports the uplink failure (at `uplink_timeout_s`).
            let uplink_done = g.gs.uplink().stats.complete_s.is_some();
            if !failed.is_empty() && g.gs.launch().is_none() && uplink_done {
                g.gs.fail(Outcome::NegotiationFailed(failed), CommandAction::Hold, now);
            }
        }

        if std::env::var_os("SITL_DEBUG").is_some() && tick.is_multiple_of(200) {
            let st: Vec<String> = reports
                .iter()
                .map(|r| {
                    r.as_ref().map_or("-".into(), |r| {
                        format!("{:?} launch {:?}", r.state, r.launch_at)
                    })
                })
                .collect();
            let seen: Vec<_> = (0..k_count).map(|k| g.gs.state(k)).collect();
            eprintln!("t = {now:.2}: ground sees {seen:?}; drones {st:?}");
        }
        // 4. Autopilots.
        let next = now + opts.tick_s;
        for k in 0..k_count {
            if let Some(r) = &reports[k] {
                if let (Some(l), Some(tr), false) =
                    (r.launch_at, &r.trajectory, autopilots[k].is_flying())
                {
                    if next + 1e-9 >= l {
                        let (p, v, _) = tr.sample(0.0);
                        autopilots[k].spawn(l, p, v);
                        runs[k].record(&autopilots[k], record_s);
                    }
                }
            }
            let mut back = Vec::new();
            autopilots[k].advance(next, &mut back);
            ap_to_node[k].extend(back);
            runs[k].record(&autopilots[k], record_s);
        }
        if let (Some(_), None) = (launch_s, g.gs.end_time()) {
            let launched = reports.iter().all(|r| {
                r.as_ref()
                    .is_some_and(|r| r.trajectory.is_some() && r.launch_at.is_some())
            });
            if launched {
                let end = reports
                    .iter()
                    .map(|r| {
                        let r = r.as_ref().unwrap();
                        r.launch_at.unwrap() + r.trajectory.as_ref().unwrap().duration()
                    })
                    .fold(0.0, f64::max);
                if std::env::var_os("SITL_DEBUG").is_some() {
                    let r = reports[0].as_ref().unwrap();
                    eprintln!("end at {end}: intervals {:?}", r.negotiation.intervals);
                    eprintln!(
                        "drone 0 waypoints {:?}",
                        &r.qp_waypoints[..r.qp_waypoints.len().min(30)]
                    );
                }
                g.gs.end_at(end);
            }
        }
        if let Some(e) = g.gs.end_time() {
            // Paused flight clocks (holds, the monitor's rule) arrive later.
            let paused = reports
                .iter()
                .filter_map(|r| r.as_ref().map(|r| r.paused_s))
                .fold(0.0, f64::max);
            // (The reports say it to 0.1 s: that much more.)
            let late = if paused > 0.0 { paused + 0.1 } else { 0.0 };
            if next > e + late + 1e-9 {
                break;
            }
        }
        if let (Some(_), Some(l)) = (&opts.mavlink_out, g.gs.launch()) {
            let target = Duration::from_secs_f64((next - l.first_s).max(0.0));
            let pace0 = *pace0.get_or_insert_with(Instant::now);
            let elapsed = pace0.elapsed();
            if target > elapsed {
                thread::sleep(target - elapsed);
            }
        }
        tick += 1;
    }
    let launches: Vec<f64> = reports
        .iter()
        .filter_map(|r| r.as_ref().and_then(|r| r.launch_at))
        .collect();
    let launch_s = launch_s.and(launches.iter().copied().reduce(f64::min));
    let outcome = g.gs.outcome().filter(|o| **o != Outcome::Flown).cloned();
    if let (None, Some(l)) = (&outcome, launch_s) {
        let skew = launches.iter().fold(0.0f64, |m, &x| m.max(x - l));
        progress(
            opts.verbose,
            &mut phases,
            wall0,
            "flight",
            tick as f64 * opts.tick_s,
            &format!(
                "{:.2} s flown by {k_count} drones (launch at t = {l:.3} s, skew {:.0} ms)",
                tick as f64 * opts.tick_s - l,
                skew * 1e3
            ),
        );
    }
    for (k, d) in drones.into_iter().enumerate() {
        let _ = d.0.send(ToDrone::Finish);
        if let Ok(FromDrone {
            report: Some(r), ..
        }) = d.1.recv()
        {
            runs[k].report = r;
        }
        let _ = d.2.join();
        runs[k].autopilot = autopilots[k].stats;
    }
    let uplink = g.gs.uplink().stats;
    Ok(RunResult {
        ground,
        drones: runs,
        outcome: outcome.unwrap_or(Outcome::Flown),
        phases,
        uplink,
        net: link.net.stats,
        ground_network: opts.network.clone(),
        launch_s,
        wall_s: wall0.elapsed().as_secs_f64(),
    })
}

/// Times every drone's QP with our solver and with Clarabel on the same
/// input, in the same process: (ours ms, Clarabel ms) per drone.
pub fn bench_qp(plans: &[protocol::DronePlan]) -> Result<(Vec<f64>, Vec<f64>), String> {
    use onboard::qp::{QpInput, QpSolver, Settings};
    let mut ours = Vec::new();
    let mut theirs = Vec::new();
    for (k, p) in plans.iter().enumerate() {
        let mut input = QpInput::empty();
        onboard::node::build_qp(p, &mut input).map_err(|e| format!("drone {k}: {e}"))?;
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            let mut solver = QpSolver::new(Settings::default()).map_err(|e| format!("{e:?}"))?;
            let _ = solver.solve(&input).map_err(|e| format!("{e:?}"))?;
            best = best.min(t.elapsed().as_secs_f64() * 1e3);
        }
        ours.push(best);
        #[cfg(feature = "reference")]
        {
            let mut best = f64::INFINITY;
            for _ in 0..5 {
                let t = Instant::now();
                let _ = onboard::qp::reference::solve_reference(&input)
                    .map_err(|e| format!("{e:?}"))?;
                best = best.min(t.elapsed().as_secs_f64() * 1e3);
            }
            theirs.push(best);
        }
        #[cfg(not(feature = "reference"))]
        theirs.push(f64::NAN);
    }
    Ok((ours, theirs))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nothing_flown() -> DroneRun {
        DroneRun {
            report: NodeReport::waiting(),
            flown_t: Vec::new(),
            flown_p: Vec::new(),
            flown_v: Vec::new(),
            flown_a: Vec::new(),
            autopilot: AutopilotStats::default(),
            start: [0.0; 3],
            next_sample_s: None,
        }
    }

    #[test]
    fn the_spawn_state_is_recorded_once_then_every_period() {
        let (tick, period) = (0.005, 0.02);
        let mut ap = Autopilot::new(1, AutopilotParams::default());
        let mut run = nothing_flown();
        let mut out = Vec::new();
        run.record(&ap, period);
        assert!(
            run.flown_t.is_empty(),
            "nothing is recorded before the spawn"
        );
        ap.spawn(1.0, [0.5, 0.0, 2.0], [0.0, 3.5, 0.0]);
        run.record(&ap, period);
        // The spawn tick runs no physics step; the harness records again.
        ap.advance(1.0, &mut out);
        run.record(&ap, period);
        for i in 1..=398 {
            ap.advance(1.0 + i as f64 * tick, &mut out);
            run.record(&ap, period);
            run.record(&ap, period);
        }
        assert_eq!(run.flown_t[0], 1.0);
        assert_eq!(run.flown_p[0], [0.5, 0.0, 2.0]);
        assert_eq!(run.flown_v[0], [0.0, 3.5, 0.0]);
        assert_eq!(run.flown_t.len(), 100, "1.00, 1.02, …, 2.98 s");
        for w in run.flown_t.windows(2) {
            assert!((w[1] - w[0] - period).abs() < 1e-9, "{w:?}");
        }
        let n = run.flown_t.len();
        assert!(run.flown_p.len() == n && run.flown_v.len() == n && run.flown_a.len() == n);
    }
}
