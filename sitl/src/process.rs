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

use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Proc, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use onboard::host::NodeReportFile;
use protocol::Timestamp;

use crate::autopilot::Autopilot;
use crate::drone::{NegotiationReport, NodeReport, NodeState, QpReport};
use crate::ground::{station, Ground};
use crate::plans::GroundPlan;
use crate::relay::{Relay, MAX_DATAGRAM};
use crate::runner::{progress, sitl_key, DroneRun, Outcome, RunOptions, RunResult, MAX_RUN_S};
use crate::trajectory::Trajectory;
use onboard::timeline::Limits;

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
    progress(
        opts.verbose,
        &mut phases,
        wall0,
        "plan",
        0.0,
        &ground.summary(),
    );

    // Endpoints, then processes.
    let ports: Vec<u16> = (0..k_count)
        .map(|_| free_port())
        .collect::<Result<_, _>>()?;
    let listen: Vec<SocketAddr> = ports
        .iter()
        .map(|&p| SocketAddr::from(([127, 0, 0, 1], p)))
        .collect();
    let mut relay =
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
        let child = Proc::new(&exe)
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
        });
    }
    // Let the processes bind their sockets.
    std::thread::sleep(Duration::from_millis(300));

    let mut ap_params = opts.autopilot;
    ap_params.rate_hz = 1.0 / opts.tick_s;
    // Where each onboard process sends its MAVLink from (learnt from its
    // first frame): the simulated autopilot answers there.
    let mut node_ap: Vec<Option<SocketAddr>> = vec![None; k_count];
    let mut flight_end: Option<f64> = None;
    let mut autopilots: Vec<Autopilot> = (0..k_count)
        .map(|k| Autopilot::with_sim((k + 1) as u8, ap_params, &opts.sim, k))
        .collect();
    let mut runs: Vec<DroneRun> = (0..k_count)
        .map(|k| DroneRun::waiting(&ground, k))
        .collect();
    let mut neg_reported = false;
    let mut reports: Vec<Option<NodeReportFile>> = vec![None; k_count];
    // Each drone's pause as its reports gave it (NodeReport::paused_log).
    let mut paused_logs: Vec<Vec<(f64, f64)>> = vec![Vec::new(); k_count];
    let mut next_report_read = 0.0;
    let t0 = Instant::now();
    let swarm0 = swarm_now();
    let mut g = Ground::new(&ground.drone_plans, opts, swarm0, &key)?;
    let a_max: Vec<f64> = ground
        .drone_plans
        .iter()
        .map(|p| Limits::from_plan(p.params.v_max, p.params.a_max).a_max)
        .collect();
    let mut sim = 0.0f64; // autopilot time, s since t0
    let record_s = 1.0 / opts.record_hz;
    let mut buf = [0u8; MAX_DATAGRAM];
    loop {
        let now = t0.elapsed().as_secs_f64();
        let now_us = (now * 1e6) as u64;
        if now > MAX_RUN_S {
            return Err(format!("the run exceeded {MAX_RUN_S} s"));
        }
        // Ground: what it heard; uplink, resend, launch; then the relay
        // delivers.
        let at = (now, now_us);
        g.step(
            &mut relay,
            at,
            Timestamp::now(),
            opts.verbose,
            &mut phases,
            wall0,
        );
        if !neg_reported && g.gs.all_ready() {
            neg_reported = true;
            progress(
                opts.verbose,
                &mut phases,
                wall0,
                "negotiation",
                now,
                "every drone reports Ready (committed the same intervals)",
            );
        }
        // Autopilots: MAVLink bytes in, physics on the wall clock.
        for (k, d) in drones.iter().enumerate() {
            while let Ok((n, from)) = d.autopilot.recv_from(&mut buf) {
                autopilots[k].receive(now, &buf[..n]);
                node_ap[k] = Some(from);
            }
        }
        if now >= next_report_read {
            next_report_read = now + 0.05;
            for k in 0..k_count {
                if let Some(v) = read_report(&drones[k].report) {
                    if let Some(paused) = v.paused_s {
                        paused_logs[k].push((now, paused));
                    }
                    reports[k] = Some(v);
                }
            }
        }
        while sim + opts.tick_s <= now {
            let next = sim + opts.tick_s;
            for k in 0..k_count {
                if let (Some(start), false) =
                    (g.gs.launch().map(|l| l.start_s), autopilots[k].is_flying())
                {
                    if next + 1e-9 >= start {
                        // The agreed trajectory's first state (as in
                        // thread mode: the node holds its first point until
                        // the start), else the plan's start at rest.
                        let (p, v) = reports[k]
                            .as_ref()
                            .and_then(|r| node_report(r, swarm0, a_max[k]).trajectory)
                            .map_or((runs[k].start, [0.0; 3]), |tr| {
                                let (p, v, _) = tr.sample(0.0);
                                (p, v)
                            });
                        autopilots[k].spawn(start, p, v);
                        runs[k].record(&autopilots[k], record_s);
                    }
                }
                let mut back = Vec::new();
                autopilots[k].advance(next, &mut back);
                // Its position reports and heartbeats go back to the node,
                // which feeds its in-flight monitor with them.
                if let (Some(to), false) = (node_ap[k], back.is_empty()) {
                    let _ = drones[k].autopilot.send_to(&back, to);
                }
                runs[k].record(&autopilots[k], record_s);
            }
            sim = next;
        }
        // The flight ends when the longest agreed trajectory does, later by
        // the longest pause (holds, the monitor's rule) a drone reports.
        if let (Some(l), None) = (g.gs.launch(), g.gs.outcome()) {
            let ends: Vec<f64> = reports
                .iter()
                .filter_map(|r| {
                    let r = r.as_ref()?;
                    r.start_swarm_us?;
                    let paused = r.paused_s.unwrap_or(0.0);
                    let late = if paused > 0.0 { paused + 0.1 } else { 0.0 };
                    Some(r.intervals.as_ref()?.iter().sum::<f64>() + late)
                })
                .collect();
            if ends.len() == k_count {
                flight_end = Some(l.start_s + ends.iter().copied().fold(0.0, f64::max));
            }
        }
        if flight_end.is_some_and(|e| now > e) {
            break;
        }
        if let Some(e) = g.gs.end_time() {
            if now > e {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    for k in 0..k_count {
        if let Some(v) = read_report(&drones[k].report) {
            reports[k] = Some(v);
        }
        if let Some(v) = &reports[k] {
            runs[k].report = node_report(v, swarm0, a_max[k]);
            runs[k].report.paused_log = std::mem::take(&mut paused_logs[k]);
        }
        runs[k].autopilot = autopilots[k].stats;
    }
    let outcome = g.gs.outcome().filter(|o| **o != Outcome::Flown).cloned();
    let launch_s =
        g.gs.launch()
            .map(|l| l.start_s)
            .filter(|_| outcome.is_none());
    if let Some(l) = launch_s {
        let skew = runs
            .iter()
            .filter_map(|r| r.report.launch_at)
            .fold(0.0f64, |m, x| m.max((x - l).abs()));
        progress(
            opts.verbose,
            &mut phases,
            wall0,
            "flight",
            t0.elapsed().as_secs_f64(),
            &format!(
                "flown by {k_count} onboard processes (launch at t = {l:.3} s, start skew {:.3} ms)",
                skew * 1e3
            ),
        );
    }
    drop(drones);
    let _ = std::fs::remove_dir_all(&dir);
    let uplink = g.gs.uplink().stats;
    Ok(RunResult {
        ground,
        drones: runs,
        outcome: outcome.unwrap_or(Outcome::Flown),
        phases,
        uplink,
        net: relay.stats(),
        ground_network: opts.network.clone(),
        launch_s,
        wall_s: wall0.elapsed().as_secs_f64(),
    })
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
