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
//! The Launch goes out as in thread mode too ([`crate::ground::LAUNCH_COPIES`]
//! copies, the start [`crate::ground::LAUNCH_LEAD_S`] after the first).

use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Proc, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use protocol::{CommandAction, Decoder, Encoder, Message, Timestamp, MAX_FRAME_LEN};

use crate::autopilot::Autopilot;
use crate::drone::{NegotiationReport, NodeReport, NodeState, QpReport};
use crate::ground::{check_launch_margin, GroundStation, Heard};
use crate::plans::GroundPlan;
use crate::relay::{Relay, MAX_DATAGRAM};
use crate::runner::{progress, sitl_key, DroneRun, Outcome, RunOptions, RunResult};
use crate::trajectory::Trajectory;

/// The ground's system id (as in thread mode).
const GROUND_SYSID: u8 = crate::runner::GROUND_SYSID;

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

fn read_report(path: &Path) -> Option<serde_json::Value> {
    let s = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&s).ok()
}

/// The harness's report of drone k from its `--report` file; `swarm0` is
/// the swarm clock at the harness's t = 0.
fn node_report(v: &serde_json::Value, swarm0: u64) -> NodeReport {
    let mut r = NodeReport::waiting();
    let f = |x: &serde_json::Value| x.as_f64().unwrap_or(f64::NAN);
    if let Some(ms) = v.get("qp_ms").and_then(|x| x.as_f64()) {
        r.qp = Some(QpReport {
            ms,
            status: "solved".into(),
            iterations: v["qp_iterations"].as_u64().unwrap_or(0) as u32,
            objective: f(&v["qp_objective"]),
            dropped_neighbour_constraints: v["qp_dropped_neighbour_constraints"]
                .as_u64()
                .unwrap_or(0) as u32,
            dropped_neighbour_constraints_violated: v["qp_dropped_violated"].as_u64().unwrap_or(0)
                as u32,
        });
    }
    let state = v["state"].as_str().unwrap_or("");
    let mut n = NegotiationReport {
        rounds: v["rounds"].as_u64().unwrap_or(0) as u16,
        messages: v["radio_frames_out"].as_u64().unwrap_or(0),
        bytes: v["radio_bytes_out"].as_u64().unwrap_or(0),
        ..NegotiationReport::default()
    };
    if let (Some(w), Some(dt)) = (v["waypoints"].as_array(), v["intervals"].as_array()) {
        let p: Vec<[f64; 3]> = w.iter().map(|q| [f(&q[0]), f(&q[1]), f(&q[2])]).collect();
        n.intervals = dt.iter().map(|x| f(x) as f32).collect();
        n.vector_crc = v["vector_crc"].as_u64().unwrap_or(0) as u32;
        n.all_committed = true;
        n.committed_at = Some(0.0);
        r.qp_waypoints = p.clone();
        r.trajectory = Some(Trajectory::new(
            p,
            n.intervals.iter().map(|&x| f64::from(x)).collect(),
        ));
    }
    r.negotiation = n;
    if let Some(s) = v["start_swarm_us"].as_u64() {
        r.launch_at = Some((s as f64 - swarm0 as f64) * 1e-6);
    }
    r.state = match state {
        "Ready" => NodeState::Ready,
        "Flying" | "Holding" if r.launch_at.is_some() => NodeState::Flying,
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
    check_launch_margin(&opts.network)?;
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
            "300".into(),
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
    let mut autopilots: Vec<Autopilot> = (0..k_count)
        .map(|k| Autopilot::with_sim((k + 1) as u8, ap_params, &opts.sim, k))
        .collect();
    let mut runs: Vec<DroneRun> = (0..k_count)
        .map(|k| DroneRun::waiting(&ground, k))
        .collect();
    let mut gs = GroundStation::new(&ground.drone_plans)?;
    let mut enc = Encoder::with_signing(GROUND_SYSID, 190, key.clone(), 0);
    let mut dec = Decoder::with_key(key.clone());
    let mut neg_reported = false;
    let mut reports: Vec<Option<serde_json::Value>> = vec![None; k_count];
    let mut next_report_read = 0.0;
    let t0 = Instant::now();
    let swarm0 = swarm_now();
    let mut sim = 0.0f64; // autopilot time, s since t0
    let record_s = 1.0 / opts.record_hz;
    let mut buf = [0u8; MAX_DATAGRAM];
    loop {
        let now = t0.elapsed().as_secs_f64();
        let now_us = (now * 1e6) as u64;
        if now > 300.0 {
            return Err("the run exceeded 300 s".into());
        }
        // Ground: uplink, resend, launch.
        let mut out: Vec<(usize, Message)> = Vec::new();
        let swarm_us = |t: f64| swarm0 + (t * 1e6).round() as u64;
        let timeouts = (opts.uplink_timeout_s, opts.negotiation_timeout_s);
        if gs.poll(now, timeouts, &swarm_us, &mut out) {
            progress(
                opts.verbose,
                &mut phases,
                wall0,
                "launch",
                now,
                "launch command sent to every drone",
            );
        }
        for (k, m) in out {
            let mut frame = [0u8; MAX_FRAME_LEN];
            if let Ok(n) = enc.encode(&m, Timestamp::now(), &mut frame) {
                gs.uplink.count(&m, n);
                relay.send_from_ground(now_us, k, &frame[..n]);
            }
        }
        // The network; the ground: what the drones sent.
        dec.set_time(Timestamp::now());
        for d in relay.poll(now_us) {
            for ev in dec.feed(&d.bytes) {
                let Ok(frame) = ev else { continue };
                let k = usize::from(frame.sysid).wrapping_sub(1);
                match gs.on_message(k, &frame.message, now) {
                    Heard::UplinkComplete => {
                        let line = gs.uplink.summary();
                        progress(opts.verbose, &mut phases, wall0, "uplink", now, &line);
                    }
                    // An unconfirmed uplink is the root cause if there is
                    // one; the node's error is what the process shows.
                    Heard::Error(code)
                        if gs.launch.is_none() && gs.uplink.stats.complete_s.is_some() =>
                    {
                        let why = format!("onboard error 0x{code:04x}; holding at the start");
                        gs.fail(
                            Outcome::NegotiationFailed(vec![(k, why)]),
                            CommandAction::Hold,
                            now,
                        );
                    }
                    _ => {}
                }
            }
        }
        if !neg_reported && gs.all_ready() {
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
            while let Ok((n, _)) = d.autopilot.recv_from(&mut buf) {
                autopilots[k].receive(now, &buf[..n]);
            }
        }
        if now >= next_report_read {
            next_report_read = now + 0.05;
            for k in 0..k_count {
                if let Some(v) = read_report(&drones[k].report) {
                    reports[k] = Some(v);
                }
            }
        }
        while sim + opts.tick_s <= now {
            let next = sim + opts.tick_s;
            for k in 0..k_count {
                if let (Some((_, start)), false) = (gs.launch, autopilots[k].is_flying()) {
                    if next + 1e-9 >= start {
                        // The agreed trajectory's first state (as in
                        // thread mode: the node holds its first point until
                        // the start), else the plan's start at rest.
                        let (p, v) = reports[k]
                            .as_ref()
                            .and_then(|r| node_report(r, swarm0).trajectory)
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
                runs[k].record(&autopilots[k], record_s);
            }
            sim = next;
        }
        if let (Some((_, start)), None) = (gs.launch, gs.end_at) {
            let durations: Vec<f64> = reports
                .iter()
                .filter_map(|r| {
                    let r = r.as_ref()?;
                    r.get("start_swarm_us")?;
                    let dt = r["intervals"].as_array()?;
                    Some(dt.iter().filter_map(|x| x.as_f64()).sum::<f64>())
                })
                .collect();
            if durations.len() == k_count {
                gs.end_at = Some(start + durations.iter().copied().fold(0.0, f64::max));
            } else if now > start + 5.0 {
                let late = (0..k_count)
                    .filter(|&k| {
                        reports[k]
                            .as_ref()
                            .and_then(|r| r.get("start_swarm_us"))
                            .is_none()
                    })
                    .collect();
                gs.fail(Outcome::LaunchFailed(late), CommandAction::Hold, now);
            }
        }
        if let Some(e) = gs.end_at {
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
            runs[k].report = node_report(v, swarm0);
        }
        runs[k].autopilot = autopilots[k].stats;
    }
    let outcome = gs.outcome.take();
    let launch_s = gs.launch.map(|(_, s)| s).filter(|_| outcome.is_none());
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
    let uplink = gs.uplink.into_stats();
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
