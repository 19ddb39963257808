//! `--processes`: every drone runs the real `onboard` binary (what a
//! companion computer runs) as its own OS process, talking UDP on
//! 127.0.0.1, in real time.
//!
//! Per drone k the harness picks a protocol port (`--listen`) and gives the
//! drone one address of the [`Relay`] per topology neighbour (`--peer`),
//! the relay's ground socket of drone k (`--ground`), a sitl-owned UDP port
//! for the MAVLink stream (`--autopilot udpout:127.0.0.1:PORT`), the run's
//! key file (`--key`) and a report file (`--report`). The harness is the ground station over UDP
//! (uplink with resends from the acknowledgements, heartbeats, the Launch
//! with its shared `start_at` on the system clock) and the simulated
//! autopilots (it parses the MAVLink bytes arriving on each drone's port and
//! steps the point masses on the wall clock). What the drones agreed (QP
//! waypoints, intervals, start time) comes from their report files.
//!
//! The network is thread mode's: every datagram, drone to drone and
//! between the ground and a drone, goes through the relay, which passes it
//! through the seeded link model of [`crate::net`] (topology, cut-off
//! drones, loss, delay and jitter, duplication, reordering) and delivers it
//! on the wall clock; the counters end in `network_stats` as in thread mode.
//! The Launch goes out as in thread mode too ([`ground::station::LAUNCH_COPIES`]
//! copies, the start [`ground::station::LAUNCH_LEAD_S`] after the first).
//!
//! The ground station's step and the autopilots' are thread mode's code
//! ([`crate::ground_station::Ground`], [`crate::fleet::Fleet`]); what is this
//! driver's own is here: the processes, their sockets and report files, and
//! the wall clock.

use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Proc, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use onboard::host::NodeReportFile;
use onboard::timeline::Limits;
use protocol::{SigningKey, Timestamp};

use crate::drone::{NegotiationReport, NodeReport, NodeState, QpReport};
use crate::fleet::{pause_slack_s, Fleet};
use crate::ground_station::{station, Ground};
use crate::options::{sitl_key, RunOptions, MAX_RUN_S};
use crate::phases::{progress, Phase};
use crate::plans::GroundPlan;
use crate::relay::{Relay, MAX_DATAGRAM};
use crate::result::{Outcome, RunResult};
use crate::trajectory::Trajectory;
/// The `onboard` executable: `ONBOARD_BIN`, or `onboard` next to this
/// program or one directory up (test binaries live in `target/*/deps`).
pub fn onboard_exe() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("ONBOARD_BIN") {
        return Ok(p.into());
    }
    let me = std::env::current_exe().map_err(|e| format!("cannot find this program: {e}"))?;
    let name = format!("onboard{}", std::env::consts::EXE_SUFFIX);
    for dir in me.ancestors().skip(1).take(2) {
        let c = dir.join(&name);
        if c.is_file() {
            return Ok(c);
        }
    }
    Err("--processes: the `onboard` executable was not found (cargo build --release -p onboard --features std, or set ONBOARD_BIN)".into())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn free_port() -> Result<u16, String> {
    let s = UdpSocket::bind("127.0.0.1:0").map_err(|e| format!("UDP: {e}"))?;
    Ok(s.local_addr().map_err(|e| e.to_string())?.port())
}

/// The swarm clock now (µs since the MAVLink signing epoch), as the drones read it.
fn swarm_now() -> u64 {
    onboard::host::swarm_clock_now()
}

struct Drone {
    child: Child,
    autopilot: UdpSocket,
    report: PathBuf,
    /// Killed by `--crash` (its companion computer died).
    crashed: bool,
}

impl Drop for Drone {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Drone k's `--report` file, `None` while it is missing or does not parse
/// (not yet written; the node renames a finished file into place).
fn read_report(path: &Path) -> Option<NodeReportFile> {
    let s = std::fs::read_to_string(path).ok()?;
    NodeReportFile::from_json(&s).ok()
}

/// The harness's report of drone k from its `--report` file; `swarm0` is
/// the swarm clock at the harness's t = 0, `a_max` the node's limit (it
/// brakes with it after the trajectory's end).
fn node_report(v: &NodeReportFile, swarm0: u64, a_max: f64) -> NodeReport {
    let mut r = NodeReport::waiting();
    if let (Some(ms), Some(iterations), Some(objective), Some(dropped), Some(violated)) = (
        v.qp_ms,
        v.qp_iterations,
        v.qp_objective,
        v.qp_dropped_neighbour_constraints,
        v.qp_dropped_violated,
    ) {
        r.qp = Some(QpReport {
            ms,
            status: "solved".into(),
            iterations,
            objective,
            dropped_neighbour_constraints: dropped,
            dropped_neighbour_constraints_violated: violated,
        });
    }
    let mut n = NegotiationReport {
        rounds: v.rounds,
        messages: u64::from(v.radio_frames_out),
        bytes: v.radio_bytes_out,
        ..NegotiationReport::default()
    };
    if let (Some(p), Some(dt), Some(crc)) = (&v.waypoints, &v.intervals, v.vector_crc) {
        n.intervals = dt.iter().map(|&x| x as f32).collect();
        n.vector_crc = crc;
        n.all_committed = true;
        n.committed_at = Some(0.0);
        r.qp_waypoints = p.clone();
        r.trajectory = Some(Trajectory::new(
            p.clone(),
            n.intervals.iter().map(|&x| f64::from(x)).collect(),
            a_max,
        ));
    }
    r.negotiation = n;
    if let Some(s) = v.start_swarm_us {
        r.launch_at = Some((s as f64 - swarm0 as f64) * 1e-6);
    }
    r.state = match v.state.as_str() {
        "Ready" => NodeState::Ready,
        "Flying" | "Finished" | "Holding" if r.launch_at.is_some() => NodeState::Flying,
        "Negotiating" | "Planning" => NodeState::Negotiating,
        s if s.starts_with("Error") => {
            NodeState::Holding(format!("onboard {s}; holding at the start"))
        }
        "Holding" => NodeState::Holding("holding (ordered by the ground)".into()),
        _ => NodeState::WaitingPlan,
    };
    r
}

/// Flies `ground`'s plan with one `onboard` process per drone.
pub fn run(ground: GroundPlan, opts: &RunOptions) -> Result<RunResult, String> {
    let wall0 = Instant::now();
    let k_count = ground.drone_plans.len();
    opts.network.validate(k_count)?;
    // Refused before any process starts.
    station(&ground.drone_plans, opts, 0)?;
    let exe = onboard_exe()?;
    let key = sitl_key(opts.network.seed);
    // One directory per run: runs of one process (tests) may overlap.
    static RUNS: AtomicU64 = AtomicU64::new(0);
    let dir = std::env::temp_dir().join(format!(
        "sitl-processes-{}-{}",
        std::process::id(),
        RUNS.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let key_path = dir.join("key.hex");
    std::fs::write(&key_path, hex(key.as_bytes())).map_err(|e| e.to_string())?;
    let mut phases = Vec::new();
    let summary = ground.summary();
    progress(opts.verbose, &mut phases, wall0, "plan", 0.0, &summary);
    let (relay, drones) = start_drones(k_count, opts, &dir, &key_path, &exe)?;
    // Let the processes bind their sockets.
    std::thread::sleep(Duration::from_millis(300));
    let mut h = Processes::new(&ground, opts, (wall0, phases), (relay, drones), &key)?;
    loop {
        let now = h.t0.elapsed().as_secs_f64();
        if now > MAX_RUN_S {
            return Err(format!("the run exceeded {MAX_RUN_S} s"));
        }
        if h.tick(now) {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let result = h.finish(ground);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(result)
}

/// The relay between the drones, and the drones' processes: drone k
/// listens on its own port, reaches its topology neighbours and the ground
/// through the relay, and sends its MAVLink stream to a sitl-owned socket.
fn start_drones(
    k_count: usize,
    opts: &RunOptions,
    dir: &Path,
    key_path: &Path,
    exe: &Path,
) -> Result<(Relay, Vec<Drone>), String> {
    let ports: Vec<u16> = (0..k_count)
        .map(|_| free_port())
        .collect::<Result<_, _>>()?;
    let listen: Vec<SocketAddr> = ports
        .iter()
        .map(|&p| SocketAddr::from(([127, 0, 0, 1], p)))
        .collect();
    let relay =
        Relay::new(opts.network.clone(), listen.clone()).map_err(|e| format!("UDP relay: {e}"))?;
    let mut drones: Vec<Drone> = Vec::new();
    for (k, addr) in listen.iter().enumerate() {
        let apsock = UdpSocket::bind("127.0.0.1:0").map_err(|e| format!("UDP: {e}"))?;
        apsock.set_nonblocking(true).map_err(|e| e.to_string())?;
        let report = dir.join(format!("drone{k}.json"));
        let _ = std::fs::remove_file(&report);
        let mut args: Vec<String> = vec![
            "--index".into(),
            k.to_string(),
            "--listen".into(),
            addr.to_string(),
            "--ground".into(),
            relay.ground_of(k).map_err(|e| e.to_string())?.to_string(),
            "--autopilot".into(),
            format!("udpout:{}", apsock.local_addr().map_err(|e| e.to_string())?),
            "--key".into(),
            key_path.display().to_string(),
            "--report".into(),
            report.display().to_string(),
            "--setpoint-rate".into(),
            format!("{}", opts.setpoint_hz.round() as u16),
            "--max-runtime-s".into(),
            MAX_RUN_S.to_string(),
        ];
        for peer in relay.peers_of(k).map_err(|e| e.to_string())? {
            args.push("--peer".into());
            args.push(peer.to_string());
        }
        let child = Proc::new(exe)
            .args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(if std::env::var_os("SITL_DEBUG").is_some() {
                Stdio::inherit()
            } else {
                Stdio::null()
            })
            .spawn()
            .map_err(|e| format!("drone {k}: cannot start {}: {e}", exe.display()))?;
        drones.push(Drone {
            child,
            autopilot: apsock,
            report,
            crashed: false,
        });
    }
    Ok((relay, drones))
}

/// A `--processes` run in progress, on the wall clock from `t0`.
struct Processes<'a> {
    opts: &'a RunOptions,
    wall0: Instant,
    phases: Vec<Phase>,
    relay: Relay,
    drones: Vec<Drone>,
    fleet: Fleet,
    /// Where each onboard process sends its MAVLink from (learnt from its
    /// first frame): the simulated autopilot answers there.
    node_ap: Vec<Option<SocketAddr>>,
    reports: Vec<Option<NodeReportFile>>,
    /// Each drone's pause as its reports gave it (`NodeReport::paused_log`).
    paused_logs: Vec<Vec<(f64, f64)>>,
    next_report_read: f64,
    flight_end: Option<f64>,
    neg_reported: bool,
    t0: Instant,
    /// The swarm clock at `t0`, µs.
    swarm0: u64,
    g: Ground,
    /// Every node's acceleration limit (it brakes with it after its trajectory).
    a_max: Vec<f64>,
    /// The autopilots' time, s since `t0`.
    sim: f64,
    buf: Vec<u8>,
}

impl<'a> Processes<'a> {
    fn new(
        ground: &GroundPlan,
        opts: &'a RunOptions,
        (wall0, phases): (Instant, Vec<Phase>),
        (relay, drones): (Relay, Vec<Drone>),
        key: &SigningKey,
    ) -> Result<Processes<'a>, String> {
        let k_count = drones.len();
        let fleet = Fleet::new(ground, opts);
        let t0 = Instant::now();
        let swarm0 = swarm_now();
        let g = Ground::new(&ground.drone_plans, opts, swarm0, key)?;
        let a_max = ground
            .drone_plans
            .iter()
            .map(|p| Limits::from_plan(p.params.v_max, p.params.a_max).a_max)
            .collect();
        Ok(Processes {
            opts,
            wall0,
            phases,
            relay,
            drones,
            fleet,
            node_ap: vec![None; k_count],
            reports: vec![None; k_count],
            paused_logs: vec![Vec::new(); k_count],
            next_report_read: 0.0,
            flight_end: None,
            neg_reported: false,
            t0,
            swarm0,
            g,
            a_max,
            sim: 0.0,
            buf: vec![0u8; MAX_DATAGRAM],
        })
    }

    /// One pass at wall-clock `now` (s since `t0`); whether the run is over.
    fn tick(&mut self, now: f64) -> bool {
        // Ground: what it heard; uplink, resend, launch; then the relay
        // delivers.
        let at = (now, (now * 1e6) as u64);
        let (verbose, wall0) = (self.opts.verbose, self.wall0);
        let phases = &mut self.phases;
        self.g.step(
            &mut self.relay,
            at,
            Timestamp::now(),
            verbose,
            phases,
            wall0,
        );
        if !self.neg_reported && self.g.gs.all_ready() {
            self.neg_reported = true;
            let line = "every drone reports Ready (committed the same intervals)";
            progress(verbose, phases, wall0, "negotiation", now, line);
        }
        self.crash_companions(now);
        // Autopilots: MAVLink bytes in, physics on the wall clock.
        for (k, d) in self.drones.iter().enumerate() {
            while let Ok((n, from)) = d.autopilot.recv_from(&mut self.buf) {
                self.fleet.receive(k, now, &self.buf[..n]);
                self.node_ap[k] = Some(from);
            }
        }
        if now >= self.next_report_read {
            self.next_report_read = now + 0.05;
            self.read_reports(Some(now));
        }
        while self.sim + self.opts.tick_s <= now {
            let next = self.sim + self.opts.tick_s;
            self.step_autopilots(next);
            self.sim = next;
        }
        self.schedule_end();
        let wait = if crate::options::waits_for_verdict(&self.opts.sim.faults, &self.g.gs) {
            crate::options::CRASH_WAIT_S
        } else {
            0.0
        };
        self.flight_end.is_some_and(|e| now > e + wait)
            || self.g.gs.end_time().is_some_and(|e| now > e)
    }

    /// `--crash`: the drone's `onboard` process dies (SIGKILL) at its time
    /// after the shared start; its last report stands.
    fn crash_companions(&mut self, now: f64) {
        let Some(l) = self.g.gs.launch() else {
            return;
        };
        for (k, d) in self.drones.iter_mut().enumerate() {
            let due = self
                .opts
                .sim
                .faults
                .crash(k)
                .is_some_and(|t| now >= l.start_s + t);
            if due && !d.crashed {
                d.crashed = true;
                let _ = d.child.kill();
                let _ = d.child.wait();
            }
        }
    }

    /// The processes' latest reports; `now`: log each drone's pause at it.
    fn read_reports(&mut self, now: Option<f64>) {
        for (k, d) in self.drones.iter().enumerate() {
            if let Some(v) = read_report(&d.report) {
                if let (Some(now), Some(paused)) = (now, v.paused_s) {
                    self.paused_logs[k].push((now, paused));
                }
                self.reports[k] = Some(v);
            }
        }
    }

    /// The autopilots to `next`: at the ground's launch time each is
    /// spawned in its agreed trajectory's first state (as in thread mode:
    /// the node holds its first point until the start), else at the plan's
    /// start at rest.
    fn step_autopilots(&mut self, next: f64) {
        let start_s = self.g.gs.launch().map(|l| l.start_s);
        for k in 0..self.drones.len() {
            let (report, swarm0, a_max) = (&self.reports[k], self.swarm0, self.a_max[k]);
            let start = self.fleet.start(k);
            let launch = start_s.map(|l| {
                (l, move || {
                    report
                        .as_ref()
                        .and_then(|r| node_report(r, swarm0, a_max).trajectory)
                        .map_or((start, [0.0; 3]), |tr| {
                            let (p, v, _) = tr.sample(0.0);
                            (p, v)
                        })
                })
            });
            let back = self.fleet.advance(k, next, launch);
            // Its position reports and heartbeats go back to the node,
            // which feeds its in-flight monitor with them.
            if let (Some(to), false) = (self.node_ap[k], back.is_empty()) {
                let _ = self.drones[k].autopilot.send_to(&back, to);
            }
        }
    }

    /// The flight ends when the longest agreed trajectory does, later by
    /// the longest pause (holds, the monitor's rule) a drone reports.
    fn schedule_end(&mut self) {
        let Some(l) = self.g.gs.launch() else {
            return;
        };
        if self.g.gs.outcome().is_some() {
            return;
        }
        let ends: Vec<f64> = self
            .reports
            .iter()
            .filter_map(|r| {
                let r = r.as_ref()?;
                r.start_swarm_us?;
                let late = pause_slack_s(r.paused_s.unwrap_or(0.0));
                Some(r.intervals.as_ref()?.iter().sum::<f64>() + late)
            })
            .collect();
        if ends.len() == self.drones.len() {
            self.flight_end = Some(l.start_s + ends.iter().copied().fold(0.0, f64::max));
        }
    }

    /// Stops the processes and gathers the result from their last reports.
    fn finish(mut self, ground: GroundPlan) -> RunResult {
        self.read_reports(None);
        let finals = self
            .reports
            .iter()
            .zip(&self.a_max)
            .zip(&mut self.paused_logs)
            .map(|((v, &a_max), log)| {
                let mut r = node_report(v.as_ref()?, self.swarm0, a_max);
                r.paused_log = std::mem::take(log);
                Some(r)
            })
            .collect();
        let runs = self.fleet.finish(finals);
        let outcome = self.g.failure();
        let launch_s = self
            .g
            .gs
            .launch()
            .map(|l| l.start_s)
            .filter(|_| outcome.is_none());
        if let Some(l) = launch_s {
            let skew = runs
                .iter()
                .filter_map(|r| r.report.launch_at)
                .fold(0.0f64, |m, x| m.max((x - l).abs()));
            let line = format!(
                "flown by {} onboard processes (launch at t = {l:.3} s, start skew {:.3} ms)",
                runs.len(),
                skew * 1e3
            );
            let t = self.t0.elapsed().as_secs_f64();
            progress(
                self.opts.verbose,
                &mut self.phases,
                self.wall0,
                "flight",
                t,
                &line,
            );
        }
        drop(self.drones);
        RunResult {
            ground,
            drones: runs,
            outcome: outcome.unwrap_or(Outcome::Flown),
            phases: self.phases,
            uplink: self.g.gs.uplink().stats,
            net: self.relay.stats(),
            ground_network: self.opts.network.clone(),
            launch_s,
            wall_s: self.wall0.elapsed().as_secs_f64(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agreed_report() -> NodeReportFile {
        NodeReportFile {
            sysid: 2,
            index: Some(1),
            state: "Flying".into(),
            plan_id: 4,
            rounds: 3,
            radio_frames_out: 40,
            radio_bytes_out: 2_000,
            radio_frames_in: 55,
            radio_rejected_in: 3,
            qp_ms: Some(1.25),
            qp_iterations: Some(17),
            qp_objective: Some(3.5),
            qp_dropped_neighbour_constraints: Some(2),
            qp_dropped_violated: Some(0),
            waypoints: Some(vec![[0.0, 0.0, 10.0], [5.0, 0.0, 10.0], [10.0, 1.0, 10.0]]),
            intervals: Some(vec![f64::from(1.5f32), f64::from(2.25f32)]),
            interval_codes: Some(vec![1.5f32.to_bits(), 2.25f32.to_bits()]),
            vector_crc: Some(0xDEAD_BEEF),
            start_swarm_us: Some(7_500_000),
            paused_s: Some(0.0),
        }
    }

    #[test]
    fn node_report_maps_the_typed_file() {
        let f = agreed_report();
        let swarm0 = 5_000_000;
        let r = node_report(&f, swarm0, 0.4);
        let qp = r.qp.as_ref().unwrap();
        assert_eq!(
            (qp.ms, qp.iterations, qp.objective),
            (
                f.qp_ms.unwrap(),
                f.qp_iterations.unwrap(),
                f.qp_objective.unwrap()
            )
        );
        assert_eq!(qp.dropped_neighbour_constraints, 2);
        let n = &r.negotiation;
        assert_eq!((n.rounds, n.messages, n.bytes), (3, 40, 2_000));
        assert_eq!(n.vector_crc, 0xDEAD_BEEF);
        assert_eq!(n.intervals, vec![1.5f32, 2.25]);
        assert_eq!(r.qp_waypoints, f.waypoints.clone().unwrap());
        let launch = r.launch_at.unwrap();
        assert!((launch - 2.5).abs() < 1e-12, "{launch}");
        assert_eq!(r.state, NodeState::Flying);
    }

    #[test]
    fn a_report_with_a_renamed_key_reads_as_not_yet_written() {
        let dir = std::env::temp_dir().join(format!("sitl-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("drone.json");
        let text = agreed_report().to_json();
        std::fs::write(&path, &text).unwrap();
        assert_eq!(read_report(&path), Some(agreed_report()));
        std::fs::write(&path, text.replace("\"rounds\"", "\"negotiation_rounds\"")).unwrap();
        assert_eq!(read_report(&path), None);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
