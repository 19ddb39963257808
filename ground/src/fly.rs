//! `ground fly`: the ground station flying real drones. It plans (or reads
//! a `plan.json`), then drives [`GroundStation`] over a real link: the plan
//! uplink, the wait for every confirmation and the negotiation, the launch
//! (on `--launch`, or when the operator confirms), heartbeats, and Abort on
//! Ctrl-C. Progress lines go to stderr as `sitl run` prints them; `--report`
//! is rewritten at every event with each drone's state, commit and last
//! heard time.
//!
//! Links ([`LinkSpec`]): `udp:HOST:PORT` once per drone in formation order
//! (drone k's frames go to the k-th address; one address for all drones is
//! a broadcast or a router), or `serial:PATH:BAUD` for a telemetry radio
//! that carries every drone's frames. Either way a drone is known by the
//! MAVLink system id of its frames (k + 1), not by the address they came
//! from.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use protocol::{Commit, DronePlan, DroneState, SigningKey, Timestamp};
use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;
use crate::station::{
    refusal_reason, Event, GroundRadio, GroundStation, Outcome, PlanIds, StationConfig,
};
use crate::uplink::{plans_from, UplinkSource};

/// Exit code when `--max-runtime-s` ran out before the flight finished.
pub const EXIT_RUNTIME: i32 = 11;
/// Exit code for a link that cannot be opened or fails.
pub const EXIT_LINK: i32 = 12;

/// One `--link`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkSpec {
    /// UDP to this host and port.
    Udp(String),
    /// A serial device at a baud rate.
    Serial(String, u32),
}

impl std::str::FromStr for LinkSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<LinkSpec, String> {
        if let Some(addr) = s.strip_prefix("udp:") {
            if addr
                .rsplit_once(':')
                .is_none_or(|(h, p)| h.is_empty() || p.parse::<u16>().is_err())
            {
                return Err(format!("{s:?}: expected udp:HOST:PORT"));
            }
            return Ok(LinkSpec::Udp(addr.into()));
        }
        if let Some(rest) = s.strip_prefix("serial:") {
            let (path, baud) = rest
                .rsplit_once(':')
                .ok_or_else(|| format!("{s:?}: expected serial:PATH:BAUD"))?;
            let baud: u32 = baud
                .parse()
                .ok()
                .filter(|&b| b > 0)
                .ok_or_else(|| format!("{s:?}: the baud rate must be a positive integer"))?;
            if path.is_empty() {
                return Err(format!("{s:?}: expected serial:PATH:BAUD"));
            }
            return Ok(LinkSpec::Serial(path.into(), baud));
        }
        Err(format!("{s:?}: expected udp:HOST:PORT or serial:PATH:BAUD"))
    }
}

/// Carries the ground's frames to the drones and back.
pub trait Link {
    /// Sends one frame to drone `k`.
    fn send(&mut self, k: usize, frame: &[u8]) -> io::Result<()>;
    /// Waits up to `timeout` for bytes; returns how many were read into `buf`.
    fn recv(&mut self, timeout: Duration, buf: &mut [u8]) -> io::Result<usize>;
}

/// UDP: one socket, one address per drone (or one for all).
pub struct UdpLink {
    socket: UdpSocket,
    to: Vec<SocketAddr>,
}

impl UdpLink {
    /// Binds `bind` and resolves every destination.
    pub fn open(bind: &str, to: &[String]) -> Result<UdpLink, String> {
        let socket = UdpSocket::bind(bind).map_err(|e| format!("--bind {bind}: {e}"))?;
        let _ = socket.set_broadcast(true);
        let to = to
            .iter()
            .map(|a| {
                a.to_socket_addrs()
                    .map_err(|e| format!("--link udp:{a}: {e}"))?
                    .next()
                    .ok_or_else(|| format!("--link udp:{a}: no address"))
            })
            .collect::<Result<_, _>>()?;
        Ok(UdpLink { socket, to })
    }
}

impl Link for UdpLink {
    fn send(&mut self, k: usize, frame: &[u8]) -> io::Result<()> {
        let to = if self.to.len() == 1 {
            self.to[0]
        } else {
            *self.to.get(k).ok_or(io::ErrorKind::InvalidInput)?
        };
        self.socket.send_to(frame, to).map(|_| ())
    }

    fn recv(&mut self, timeout: Duration, buf: &mut [u8]) -> io::Result<usize> {
        self.socket
            .set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        match self.socket.recv_from(buf) {
            Ok((n, _)) => Ok(n),
            // A timeout, or Ctrl-C interrupting the wait (the loop sees the flag).
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            // A drone's port that is not open yet (ICMP unreachable).
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(0),
            Err(e) => Err(e),
        }
    }
}

/// A telemetry radio on a serial port: every drone's frames on one stream.
pub struct SerialLink {
    port: Box<dyn serialport::SerialPort>,
}

impl SerialLink {
    /// Opens `path` at `baud`.
    pub fn open(path: &str, baud: u32) -> Result<SerialLink, String> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|e| format!("--link serial:{path}:{baud}: {e}"))?;
        Ok(SerialLink { port })
    }
}

impl Link for SerialLink {
    fn send(&mut self, _k: usize, frame: &[u8]) -> io::Result<()> {
        self.port.write_all(frame)
    }

    fn recv(&mut self, timeout: Duration, buf: &mut [u8]) -> io::Result<usize> {
        self.port
            .set_timeout(timeout.max(Duration::from_millis(1)))?;
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }
}

/// Opens the links given on the command line for `drones` drones.
pub fn open_link(specs: &[LinkSpec], bind: &str, drones: usize) -> Result<Box<dyn Link>, String> {
    match specs {
        [] => Err("no --link given".into()),
        [LinkSpec::Serial(path, baud)] => Ok(Box::new(SerialLink::open(path, *baud)?)),
        specs if specs.iter().all(|s| matches!(s, LinkSpec::Udp(_))) => {
            let addrs: Vec<String> = specs
                .iter()
                .filter_map(|s| match s {
                    LinkSpec::Udp(a) => Some(a.clone()),
                    LinkSpec::Serial(..) => None,
                })
                .collect();
            if addrs.len() != 1 && addrs.len() != drones {
                return Err(format!(
                    "{} --link udp addresses for {drones} drones: give one per drone, in formation order, or one for all",
                    addrs.len()
                ));
            }
            Ok(Box::new(UdpLink::open(bind, &addrs)?))
        }
        _ => Err("--link: one serial link, or UDP links only".into()),
    }
}

/// The parts of `plan.json` the uplink needs (see docs/plan-format.md).
#[derive(Debug, Deserialize)]
struct PlanJson {
    scenario: String,
    dt: f64,
    leader: LeaderJson,
    formation: Option<FormationJson>,
    /// Absent in plans written before the tracking budget.
    #[serde(default)]
    robust: Option<RobustJson>,
}

#[derive(Debug, Deserialize)]
struct RobustJson {
    separation_m: f64,
}

#[derive(Debug, Deserialize)]
struct LeaderJson {
    p: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
}

#[derive(Debug, Deserialize)]
struct FormationJson {
    d_i_safe: Vec<f64>,
    slots: Vec<[f64; 2]>,
    narrowest: Vec<[f64; 2]>,
    positions: Vec<Vec<[f64; 3]>>,
    v_ref: f64,
}

/// The drone plans of a `plan.json` written by `ground plan` for `scenario`.
pub fn plans_from_file(scenario: &Scenario, path: &Path) -> Result<Vec<DronePlan>, String> {
    let text =
        std::fs::read_to_string(path).map_err(|e| format!("--plan {}: {e}", path.display()))?;
    let p: PlanJson =
        serde_json::from_str(&text).map_err(|e| format!("--plan {}: {e}", path.display()))?;
    if p.scenario != scenario.name {
        return Err(format!(
            "--plan {}: planned for scenario {:?}, not {:?}",
            path.display(),
            p.scenario,
            scenario.name
        ));
    }
    let f = p.formation.ok_or_else(|| {
        format!(
            "--plan {}: no formation (plan it with `ground plan`)",
            path.display()
        )
    })?;
    if f.slots.len() != scenario.drones.slots.len() {
        return Err(format!(
            "--plan {}: {} drones, the scenario has {}",
            path.display(),
            f.slots.len(),
            scenario.drones.slots.len()
        ));
    }
    let c_d = scenario.drones.min_separation;
    let min_separation = match p.robust {
        None => c_d,
        // A plan keeps c_d + 2·b with b ≤ MAX_TRACKING_M (ground::budget).
        Some(r)
            if r.separation_m.is_finite()
                && r.separation_m >= c_d
                && r.separation_m <= c_d + 2.0 * crate::scenario::MAX_TRACKING_M =>
        {
            r.separation_m
        }
        Some(r) => {
            return Err(format!(
                "--plan {}: robust.separation_m = {} m must be finite and in [c_d, c_d + {} m] \
                 = [{c_d}, {}] m",
                path.display(),
                r.separation_m,
                2.0 * crate::scenario::MAX_TRACKING_M,
                c_d + 2.0 * crate::scenario::MAX_TRACKING_M,
            ))
        }
    };
    let starts = f.positions.first().cloned().unwrap_or_default();
    let src = UplinkSource {
        dt: p.dt,
        leader_p: &p.leader.p,
        leader_v: &p.leader.v,
        corridor: &f.d_i_safe,
        slots: &f.slots,
        narrowest: &f.narrowest,
        starts: &starts,
        v_ref: f.v_ref,
        min_separation,
    };
    plans_from(scenario, &src).map_err(|e| format!("--plan {}: {e}", path.display()))
}

/// What `ground fly` is given besides the plans.
#[derive(Debug, Clone)]
pub struct FlyOptions {
    /// Launch once every drone is Ready, without asking.
    pub launch: bool,
    /// Signing key (`None`: unsigned).
    pub key: Option<SigningKey>,
    /// Give up (abort) after this long, s.
    pub max_runtime_s: Option<f64>,
    /// Rewrite this JSON report at every event.
    pub report: Option<PathBuf>,
    /// Where the last plan id is kept (`None`: the clock alone orders them).
    pub plan_ids: Option<PathBuf>,
    /// The station's timeouts.
    pub station: StationConfig,
}

/// `--report`: the station's view of the swarm.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FlyReport {
    /// The plan id uplinked.
    pub plan_id: u32,
    /// Seconds since the station started.
    pub t_s: f64,
    /// How the mission ended (`None` while it goes on).
    pub outcome: Option<String>,
    /// Why, in words.
    pub message: Option<String>,
    /// Every drone confirmed its plan.
    pub uplink_complete: bool,
    /// The shared start, station s, once the Launch went out.
    pub launch_s: Option<f64>,
    /// Per drone, in formation order.
    pub drones: Vec<DroneReport>,
}

/// One drone in [`FlyReport`].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct DroneReport {
    /// Formation index.
    pub index: usize,
    /// Last heartbeat state for this plan (`None`: none heard).
    pub state: Option<String>,
    /// Confirmed its plan.
    pub confirmed: bool,
    /// The interval vector it committed to, if its Commit was heard.
    pub committed: Option<CommitReport>,
    /// When it was last heard, station s.
    pub last_heard_s: Option<f64>,
    /// Declared lost in flight (not heard for `--lost-after-s`), and not
    /// heard again since.
    #[serde(default)]
    pub lost: bool,
}

/// A drone's commit: which interval vector it adopted.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub struct CommitReport {
    /// Negotiation round of the decision.
    pub round: u16,
    /// Number of intervals.
    pub n_intervals: u16,
    /// CRC-32 of the vector's codes (the same on every drone that agrees).
    pub vector_crc: u32,
}

impl From<Commit> for CommitReport {
    fn from(c: Commit) -> Self {
        CommitReport {
            round: c.round,
            n_intervals: c.n_intervals,
            vector_crc: c.vector_crc,
        }
    }
}

fn state_name(s: DroneState) -> String {
    match s {
        DroneState::Error { code } => format!("Error(0x{code:04x})"),
        s => format!("{s:?}"),
    }
}

/// The report of `gs` at `now`.
pub fn report(gs: &GroundStation, now: f64) -> FlyReport {
    let missing = gs.uplink().missing();
    FlyReport {
        plan_id: gs.plan_id(),
        t_s: now,
        outcome: gs.outcome().map(|o| o.as_str().to_string()),
        message: gs.outcome().map(Outcome::message),
        uplink_complete: gs.uplink().all_confirmed(),
        launch_s: gs.launch().map(|l| l.start_s),
        drones: (0..gs.drones())
            .map(|k| DroneReport {
                index: k,
                state: gs.state(k).map(state_name),
                confirmed: !missing.contains(&k),
                committed: gs.commit(k).map(CommitReport::from),
                last_heard_s: gs.last_heard(k),
                lost: gs.lost(k),
            })
            .collect(),
    }
}

fn write_report(path: &Path, r: &FlyReport) -> Result<(), String> {
    let json = serde_json::to_string_pretty(r).map_err(|e| e.to_string())?;
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, json + "\n")
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| format!("--report {}: {e}", path.display()))
}

/// One progress line.
fn say(t0: Instant, now: f64, name: &str, detail: &str) {
    let wall = t0.elapsed().as_secs_f64();
    eprintln!("[{wall:>7.3} s wall | t = {now:>7.3} s] {name:<13} {detail}");
}

/// The line for an event, if it has one.
fn event_line(gs: &GroundStation, ev: &Event) -> Option<(&'static str, String)> {
    Some(match ev {
        Event::UplinkComplete => ("uplink", gs.uplink().summary()),
        Event::Refused { drone, status } => (
            "refused",
            format!("drone {drone} {}", refusal_reason(*status)),
        ),
        Event::DroneError { drone, code } => {
            let what = onboard::node::error_code::describe(*code);
            (
                "error",
                format!("drone {drone} reports error 0x{code:04x}: {what}"),
            )
        }
        Event::AllReady => (
            "negotiation",
            "every drone reports Ready (committed the same intervals)".into(),
        ),
        Event::LaunchSent { start_s } => (
            "launch",
            format!("launch command sent to every drone (shared start at t = {start_s:.3} s)"),
        ),
        Event::Lost { drone } => (
            "lost",
            format!(
                "drone {drone} not heard for {:.1} s in flight: declared lost (the others fly on)",
                gs.config().lost_after_s
            ),
        ),
        Event::Found { drone } => ("link", format!("drone {drone} heard again: no longer lost")),
        Event::Finished => ("flight", "every drone reports its trajectory flown".into()),
        Event::Ended(o) => ("outcome", o.message()),
    })
}

/// Flies `plans` over `link` until every drone has finished, the mission
/// ends in a safe outcome, or time runs out; `stop` is raised by Ctrl-C.
/// Returns the exit code and its reason.
pub fn fly(
    plans: Vec<DronePlan>,
    link: &mut dyn Link,
    opts: &FlyOptions,
    stop: &AtomicBool,
) -> Result<(i32, String), String> {
    let ids = match &opts.plan_ids {
        Some(p) => PlanIds::load(p)?,
        None => PlanIds::from_system_clock(None),
    };
    let t0 = Instant::now();
    let mut cfg = opts.station;
    cfg.auto_launch = opts.launch;
    cfg.swarm_clock_at_zero_us = onboard::host::swarm_clock_now();
    let mut gs = GroundStation::new(plans, ids, cfg)?;
    if let Some(p) = &opts.plan_ids {
        gs.ids().store(p)?;
    }
    let mut radio = GroundRadio::new(opts.key.as_ref());
    let n = gs.drones();
    say(
        t0,
        0.0,
        "uplink",
        &format!("plan {} to {n} drones", gs.plan_id()),
    );
    // The operator's confirmation, read on its own thread.
    let (confirm_tx, confirm) = mpsc::channel::<()>();
    let mut asked = false;
    let mut buf = [0u8; 2048];
    let mut link_error: Option<String> = None;
    let mut aborted_by_user = false;
    let mut out_of_time = false;
    loop {
        let now = t0.elapsed().as_secs_f64();
        if stop.load(Ordering::Relaxed) && !aborted_by_user {
            aborted_by_user = true;
            gs.abort("Ctrl-C", now);
        }
        if opts.max_runtime_s.is_some_and(|m| now >= m) && !out_of_time {
            out_of_time = true;
            gs.abort("--max-runtime-s reached", now);
        }
        if confirm.try_recv().is_ok() {
            if let Err(e) = gs.request_launch() {
                say(t0, now, "launch", &format!("not launched: {e}"));
            }
        }
        let mut send_error = None;
        radio.poll(&mut gs, now, Timestamp::now(), |k, frame| {
            if let Err(e) = link.send(k, frame) {
                send_error.get_or_insert(format!("sending to drone {k}: {e}"));
            }
        });
        if let Some(e) = send_error {
            // UDP to a drone that is not up yet fails now and then; say it once.
            if link_error.as_ref() != Some(&e) {
                say(t0, now, "link", &e);
                link_error = Some(e);
            }
        }
        let events = gs.take_events();
        for ev in &events {
            if let Some((name, line)) = event_line(&gs, ev) {
                say(t0, now, name, &line);
            }
            if *ev == Event::AllReady && !opts.launch && !asked {
                asked = true;
                eprintln!("every drone is Ready: press Enter to launch, Ctrl-C to abort");
                let tx = confirm_tx.clone();
                std::thread::spawn(move || {
                    let mut line = String::new();
                    if io::stdin().read_line(&mut line).is_ok_and(|n| n > 0) {
                        let _ = tx.send(());
                    }
                });
            }
        }
        if let (Some(path), false) = (&opts.report, events.is_empty()) {
            write_report(path, &report(&gs, now))?;
        }
        if gs.finished() {
            break;
        }
        if gs.end_time().is_some_and(|e| now >= e) {
            break;
        }
        let wait = Duration::from_millis(20);
        let got = link
            .recv(wait, &mut buf)
            .map_err(|e| format!("link: {e}"))?;
        if got > 0 {
            radio.receive(Timestamp::now(), &buf[..got], n);
        }
    }
    let now = t0.elapsed().as_secs_f64();
    if let Some(path) = &opts.report {
        write_report(path, &report(&gs, now))?;
    }
    Ok(match gs.outcome() {
        Some(Outcome::Flown) => (0, Outcome::Flown.message()),
        Some(Outcome::Aborted(_)) if out_of_time => (
            EXIT_RUNTIME,
            "--max-runtime-s reached before every drone finished: abort sent".into(),
        ),
        Some(o) => (o.exit_code(), o.message()),
        None => (EXIT_RUNTIME, "stopped before the flight finished".into()),
    })
}

/// Ctrl-C raises the returned flag (the first press; a second one exits).
pub fn ctrl_c_flag() -> Result<Arc<AtomicBool>, String> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
    })
    .map_err(|e| format!("cannot catch Ctrl-C: {e}"))?;
    Ok(flag)
}
