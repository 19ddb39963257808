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

//!
//! The per-tick work that `--processes` ([`crate::process`]) shares is
//! written once: the ground station's step ([`crate::ground_station::Ground`]) and
//! the autopilots' ([`crate::fleet::Fleet`]). What is thread mode's own is
//! here: the drones' threads and channels, the lockstep clock, and how
//! their reports end the phases.

use std::net::UdpSocket;
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

use protocol::{CommandAction, Timestamp};

use crate::drone::{Input, NodeConfig, NodeReport, NodeState, Output};
use crate::fleet::{pause_slack_s, Fleet};
use crate::ground_station::{Ground, SimLink};
use crate::net::{drone_node, Network, GROUND};
use crate::onboard_node::OnboardAdapter;
use crate::phases::progress;
use crate::plans::GroundPlan;
use crate::sim::Faults;

pub use crate::fleet::DroneRun;
pub use crate::options::{sitl_key, RunOptions, CLOCK_BASE_TICKS, MAX_RUN_S, RADIO_HEARTBEAT_S};
pub use crate::phases::Phase;
pub use crate::result::{Outcome, RunResult, UplinkStats};
pub use ground::station::GROUND_SYSID;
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

/// Flies `ground`'s plan (in thread mode, or with `opts.processes` one
/// `onboard` process per drone).
pub fn run(ground: GroundPlan, opts: &RunOptions) -> Result<RunResult, String> {
    if opts.processes {
        return crate::process::run(ground, opts);
    }
    let mut h = Threads::new(&ground, opts)?;
    let mut pace0: Option<Instant> = None;
    let mut tick: u64 = 0;
    loop {
        let now = tick as f64 * opts.tick_s;
        if now > MAX_RUN_S {
            return Err(h.too_long());
        }
        if h.tick(now, tick)? {
            break;
        }
        h.pace(now + opts.tick_s, &mut pace0);
        tick += 1;
    }
    Ok(h.finish(ground, tick as f64 * opts.tick_s))
}

/// A thread-mode run in progress: the ground, the drones' threads and
/// what they last reported, the autopilots.
struct Threads<'a> {
    opts: &'a RunOptions,
    wall0: Instant,
    phases: Vec<Phase>,
    link: SimLink,
    drones: Vec<DroneHandle>,
    fleet: Fleet,
    /// The autopilots' bytes for their nodes' next tick.
    ap_to_node: Vec<Vec<u8>>,
    reports: Vec<Option<NodeReport>>,
    udp: Option<UdpSocket>,
    g: Ground,
    launch_s: Option<f64>,
    qp_reported: bool,
    neg_reported: bool,
}

impl<'a> Threads<'a> {
    fn new(ground: &GroundPlan, opts: &'a RunOptions) -> Result<Threads<'a>, String> {
        let wall0 = Instant::now();
        let k_count = ground.drone_plans.len();
        opts.network.validate(k_count)?;
        let key = sitl_key(opts.network.seed);
        let mut phases = Vec::new();
        let summary = ground.summary();
        progress(opts.verbose, &mut phases, wall0, "plan", 0.0, &summary);
        let link = SimLink {
            net: Network::new(opts.network.clone(), k_count),
            for_drones: Vec::new(),
        };
        let drones = (0..k_count)
            .map(|k| {
                spawn_thread(NodeConfig {
                    sysid: (k + 1) as u8,
                    setpoint_hz: opts.setpoint_hz,
                    heartbeat_s: RADIO_HEARTBEAT_S,
                    key: key.clone(),
                    clock_base_ticks: CLOCK_BASE_TICKS,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let fleet = Fleet::new(ground, opts);
        let udp = match &opts.mavlink_out {
            Some(_) => Some(
                UdpSocket::bind("0.0.0.0:0")
                    .map_err(|e| format!("--mavlink: cannot open a UDP socket: {e}"))?,
            ),
            None => None,
        };
        // Every drone starts LAUNCH_LEAD_S after the first copy on the
        // shared clock, whatever its link delay.
        let g = Ground::new(&ground.drone_plans, opts, CLOCK_BASE_TICKS * 10, &key)?;
        Ok(Threads {
            opts,
            wall0,
            phases,
            link,
            drones,
            fleet,
            ap_to_node: vec![Vec::new(); k_count],
            reports: vec![None; k_count],
            udp,
            g,
            launch_s: None,
            qp_reported: false,
            neg_reported: false,
        })
    }

    /// One lockstep tick at `now` (tick number `tick`); whether the run is over.
    fn tick(&mut self, now: f64, tick: u64) -> Result<bool, String> {
        silence_radios(
            &self.opts.sim.faults,
            self.launch_s,
            now,
            &mut self.link.net,
        );
        let inboxes = self.ground_step(now);
        self.poll_drones(now, inboxes)?;
        self.report_phases(now);
        self.fail_on_holding_drones(now);
        if std::env::var_os("SITL_DEBUG").is_some() && tick.is_multiple_of(200) {
            self.debug(now);
        }
        let next = now + self.opts.tick_s;
        self.step_autopilots(next);
        self.schedule_end();
        Ok(self.ended(next))
    }

    /// The ground station: what it heard last tick; uplink, resend,
    /// launch; then the network delivers. Returns every drone's inbox.
    fn ground_step(&mut self, now: f64) -> Vec<Vec<Input>> {
        let now_us = (now * 1e6).round() as u64;
        let stamp = Timestamp::from_ticks(CLOCK_BASE_TICKS + (now * 1e5) as u64);
        let (verbose, wall0) = (self.opts.verbose, self.wall0);
        let at = (now, now_us);
        if let Some(start) =
            self.g
                .step(&mut self.link, at, stamp, verbose, &mut self.phases, wall0)
        {
            self.launch_s = Some(start);
        }
        let mut inboxes: Vec<Vec<Input>> = vec![Vec::new(); self.drones.len()];
        for d in self.link.for_drones.drain(..) {
            inboxes[d.to - 1].push(Input::Radio(d.bytes));
        }
        for (inbox, bytes) in inboxes.iter_mut().zip(&mut self.ap_to_node) {
            if !bytes.is_empty() {
                inbox.push(Input::Autopilot(std::mem::take(bytes)));
            }
        }
        inboxes
    }

    /// Every drone's node: one tick each, in lockstep; what they send goes
    /// on the network or to their autopilot.
    fn poll_drones(&mut self, now: f64, inboxes: Vec<Vec<Input>>) -> Result<(), String> {
        let now_us = (now * 1e6).round() as u64;
        // A crashed companion computer (`--crash`) is polled no more: its
        // radio and setpoints stop, its last report stands.
        let alive: Vec<bool> = (0..self.drones.len())
            .map(|k| {
                let crash = self.opts.sim.faults.crash(k);
                !crash.is_some_and(|t| self.launch_s.is_some_and(|l| now - l >= t))
            })
            .collect();
        for (k, inbox) in inboxes.into_iter().enumerate() {
            if !alive[k] {
                continue;
            }
            self.drones[k]
                .0
                .send(ToDrone::Tick(now, inbox))
                .map_err(|_| format!("drone {k}'s thread stopped"))?;
        }
        for k in (0..self.drones.len()).filter(|&k| alive[k]) {
            let reply = self.drones[k]
                .1
                .recv()
                .map_err(|_| format!("drone {k}'s thread stopped"))?;
            if let Some(r) = reply.report {
                self.reports[k] = Some(r);
            }
            for o in reply.outputs {
                match o {
                    Output::Radio(bytes) => {
                        let net = &mut self.link.net;
                        net.send(now_us, drone_node(k), GROUND, &bytes);
                        for n in net.drone_neighbours(drone_node(k)) {
                            net.send(now_us, drone_node(k), n, &bytes);
                        }
                    }
                    Output::Autopilot(bytes) => {
                        self.fleet.receive(k, now, &bytes);
                        if let (Some(sock), Some((host, port))) =
                            (&self.udp, &self.opts.mavlink_out)
                        {
                            let _ = sock.send_to(&bytes, (host.as_str(), port + k as u16));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Phase lines from the drones' reports: every QP solved, every drone committed.
    fn report_phases(&mut self, now: f64) {
        let (verbose, wall0) = (self.opts.verbose, self.wall0);
        let reports = &self.reports;
        if !self.qp_reported
            && reports
                .iter()
                .all(|r| r.as_ref().is_some_and(|r| r.qp.is_some()))
        {
            self.qp_reported = true;
            let ms: Vec<String> = reports
                .iter()
                .filter_map(|r| r.as_ref()?.qp.as_ref())
                .map(|qp| format!("{:.2}", qp.ms))
                .collect();
            let line = format!(
                "every drone solved its QP (ms per drone: {})",
                ms.join(", ")
            );
            progress(verbose, &mut self.phases, wall0, "qp", now, &line);
        }
        if !self.neg_reported
            && reports.iter().all(|r| {
                r.as_ref()
                    .is_some_and(|r| r.negotiation.committed_at.is_some())
            })
        {
            self.neg_reported = true;
            let rounds = reports
                .iter()
                .filter_map(|r| Some(r.as_ref()?.negotiation.rounds))
                .max()
                .unwrap_or(0);
            let line = format!("every drone committed the same intervals ({rounds} rounds)");
            progress(verbose, &mut self.phases, wall0, "negotiation", now, &line);
        }
    }

    /// Ends the mission when a drone holds before the launch.
    fn fail_on_holding_drones(&mut self, now: f64) {
        if self.g.gs.outcome().is_some() {
            return;
        }
        let failed: Vec<(usize, String)> = self
            .reports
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
        let gs = &mut self.g.gs;
        let uplink_done = gs.uplink().stats.complete_s.is_some();
        if !failed.is_empty() && gs.launch().is_none() && uplink_done {
            gs.fail(Outcome::NegotiationFailed(failed), CommandAction::Hold, now);
        }
    }

    fn debug(&self, now: f64) {
        let st: Vec<String> = self
            .reports
            .iter()
            .map(|r| {
                r.as_ref().map_or("-".into(), |r| {
                    format!("{:?} launch {:?}", r.state, r.launch_at)
                })
            })
            .collect();
        let seen: Vec<_> = (0..self.drones.len()).map(|k| self.g.gs.state(k)).collect();
        eprintln!("t = {now:.2}: ground sees {seen:?}; drones {st:?}");
    }

    /// The autopilots to `next`: a drone whose node has its trajectory and
    /// launch time is spawned in the trajectory's first state.
    fn step_autopilots(&mut self, next: f64) {
        for k in 0..self.drones.len() {
            let launch = self.reports[k]
                .as_ref()
                .and_then(|r| Some((r.launch_at?, r.trajectory.as_ref()?)))
                .map(|(l, tr)| {
                    (l, move || {
                        let (p, v, _) = tr.sample(0.0);
                        (p, v)
                    })
                });
            let back = self.fleet.advance(k, next, launch);
            self.ap_to_node[k].extend(back);
        }
    }

    /// Once every drone has its trajectory and launch time, the flight's
    /// end: the last drone's launch plus its trajectory.
    fn schedule_end(&mut self) {
        if self.launch_s.is_none() || self.g.gs.end_time().is_some() {
            return;
        }
        let ends: Option<Vec<f64>> = self
            .reports
            .iter()
            .map(|r| {
                let r = r.as_ref()?;
                Some(r.launch_at? + r.trajectory.as_ref()?.duration())
            })
            .collect();
        let Some(ends) = ends else {
            return;
        };
        let end = ends.into_iter().fold(0.0, f64::max);
        if std::env::var_os("SITL_DEBUG").is_some() {
            if let Some(r) = &self.reports[0] {
                eprintln!("end at {end}: intervals {:?}", r.negotiation.intervals);
                eprintln!(
                    "drone 0 waypoints {:?}",
                    &r.qp_waypoints[..r.qp_waypoints.len().min(30)]
                );
            }
        }
        self.g.gs.end_at(end);
    }

    /// Whether the run is over at `next`: past the end, later by the
    /// longest pause a drone reports.
    fn ended(&self, next: f64) -> bool {
        let Some(e) = self.g.gs.end_time() else {
            return false;
        };
        let paused = self
            .reports
            .iter()
            .filter_map(|r| r.as_ref().map(|r| r.paused_s))
            .fold(0.0, f64::max);
        let wait = if crate::options::waits_for_verdict(&self.opts.sim.faults, &self.g.gs) {
            crate::options::CRASH_WAIT_S
        } else {
            0.0
        };
        next > e + pause_slack_s(paused) + wait + 1e-9
    }

    /// With `--mavlink`, the flight in real time from the launch.
    fn pace(&self, next: f64, pace0: &mut Option<Instant>) {
        if let (Some(_), Some(l)) = (&self.opts.mavlink_out, self.g.gs.launch()) {
            let target = Duration::from_secs_f64((next - l.first_s).max(0.0));
            let pace0 = *pace0.get_or_insert_with(Instant::now);
            let elapsed = pace0.elapsed();
            if target > elapsed {
                thread::sleep(target - elapsed);
            }
        }
    }

    fn too_long(&self) -> String {
        let longest = self
            .reports
            .iter()
            .filter_map(|r| r.as_ref()?.trajectory.as_ref().map(|t| t.duration()))
            .fold(0.0, f64::max);
        format!(
            "the run exceeded {MAX_RUN_S} s of simulated time (longest agreed trajectory: {longest:.1} s)"
        )
    }

    /// Stops the drones and gathers the result; `end_t` is the last tick's time, s.
    fn finish(mut self, ground: GroundPlan, end_t: f64) -> RunResult {
        let k_count = self.drones.len();
        let launches: Vec<f64> = self
            .reports
            .iter()
            .filter_map(|r| r.as_ref().and_then(|r| r.launch_at))
            .collect();
        let launch_s = self.launch_s.and(launches.iter().copied().reduce(f64::min));
        let outcome = self.g.failure();
        if let (None, Some(l)) = (&outcome, launch_s) {
            let skew = launches.iter().fold(0.0f64, |m, &x| m.max(x - l));
            let line = format!(
                "{:.2} s flown by {k_count} drones (launch at t = {l:.3} s, skew {:.0} ms)",
                end_t - l,
                skew * 1e3
            );
            progress(
                self.opts.verbose,
                &mut self.phases,
                self.wall0,
                "flight",
                end_t,
                &line,
            );
        }
        let finals: Vec<Option<NodeReport>> = self
            .drones
            .into_iter()
            .map(|(tx, rx, handle)| {
                let _ = tx.send(ToDrone::Finish);
                let report = match rx.recv() {
                    Ok(FromDrone {
                        report: Some(r), ..
                    }) => Some(r),
                    _ => None,
                };
                let _ = handle.join();
                report
            })
            .collect();
        RunResult {
            ground,
            drones: self.fleet.finish(finals),
            outcome: outcome.unwrap_or(Outcome::Flown),
            phases: self.phases,
            uplink: self.g.gs.uplink().stats,
            net: self.link.net.stats,
            ground_network: self.opts.network.clone(),
            launch_s,
            wall_s: self.wall0.elapsed().as_secs_f64(),
        }
    }
}

/// Silences on `net` every radio that `faults` lose by `now`, once the
/// swarm has a launch time (`launch_s`, shared clock).
fn silence_radios(faults: &Faults, launch_s: Option<f64>, now: f64, net: &mut Network) {
    if let Some(l) = launch_s {
        for k in faults.radio_silent(now - l) {
            net.silence(k);
        }
    }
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
