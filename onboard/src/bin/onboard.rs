//! `onboard`: what a drone's companion computer runs. Receives its plan
//! over UDP, solves its QP, negotiates the timeline with its peers and
//! streams MAVLink setpoints to its autopilot. State changes go to stderr.
//!
//! ```text
//! onboard --index 0 --listen 0.0.0.0:14600 --peer 10.0.0.2:14600 --peer 10.0.0.3:14600 \
//!         --autopilot serial:/dev/ttyAMA0:921600 --key /etc/swarm/key.hex
//! ```

use std::net::{SocketAddr, ToSocketAddrs};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;

use onboard::host::{load_key, AutopilotSpec, HostConfig, HostError, HostNode};
use onboard::NodeConfig;

/// Onboard planner of one drone of the swarm.
#[derive(Debug, Parser)]
#[command(name = "onboard", version)]
struct Args {
    /// Formation index of this drone (0-based); plans for another index are rejected.
    #[arg(long)]
    index: u8,
    /// MAVLink system id of this drone (default: index + 1).
    #[arg(long)]
    sysid: Option<u8>,
    /// Address to listen on for protocol frames, HOST:PORT.
    #[arg(long)]
    listen: String,
    /// Another drone's address, HOST:PORT (repeat for each peer).
    #[arg(long = "peer")]
    peers: Vec<String>,
    /// The ground station's address (default: learnt from the plan uplink).
    #[arg(long)]
    ground: Option<String>,
    /// MAVLink output: udpout:HOST:PORT, serial:DEVICE:BAUD, file:PATH or none.
    #[arg(long, default_value = "none")]
    autopilot: AutopilotSpec,
    /// Signing key file: 32 raw bytes or 64 hex digits.
    #[arg(long, required_unless_present = "unsigned")]
    key: Option<PathBuf>,
    /// Run without signing (test benches only).
    #[arg(long, conflicts_with = "key")]
    unsigned: bool,
    /// Setpoint rate, Hz.
    #[arg(long, default_value_t = onboard::setpoint::DEFAULT_RATE_HZ)]
    setpoint_rate: u16,
    /// The autopilot's local origin in plan ENU coordinates: E,N,U in m.
    #[arg(long, value_parser = parse_origin, default_value = "0,0,0")]
    origin: [f64; 3],
    /// Rewrite this JSON file at every state change with what the node holds
    /// (agreed waypoints and intervals, launch time; see `onboard::host::NodeReportFile`).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Keep the replay guard's floor in this file across restarts, so that a
    /// restarted drone takes no frame recorded before it died (created if
    /// absent; see `onboard::host::StateFile`).
    #[arg(long, conflicts_with = "unsigned")]
    state_file: Option<PathBuf>,
    /// Stop after this many seconds (for tests).
    #[arg(long)]
    max_runtime_s: Option<f64>,
}

fn parse_origin(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [e, n, u] if v.iter().all(|x| x.is_finite()) => Ok([e, n, u]),
        _ => Err("expected three finite numbers E,N,U".into()),
    }
}

fn resolve(what: &str, s: &str) -> Result<SocketAddr, String> {
    s.to_socket_addrs()
        .map_err(|e| format!("{what} {s:?}: {e}"))?
        .next()
        .ok_or_else(|| format!("{what} {s:?}: no address"))
}

fn config(args: &Args) -> Result<HostConfig, String> {
    let sysid = match args.sysid {
        Some(s) => s,
        None => args
            .index
            .checked_add(1)
            .ok_or("--index 255 needs an explicit --sysid")?,
    };
    if usize::from(args.index) >= onboard::MAX_DRONES {
        return Err(format!("--index must be below {}", onboard::MAX_DRONES));
    }
    let mut node = NodeConfig::new(sysid);
    node.expected_index = Some(args.index);
    node.setpoint_rate_hz = args.setpoint_rate;
    node.autopilot_origin_enu = args.origin;
    node.validate().map_err(|e| e.to_string())?;
    let key = match &args.key {
        Some(path) => Some(load_key(path).map_err(|e| format!("{}: {e}", path.display()))?),
        None => None,
    };
    Ok(HostConfig {
        node,
        listen: resolve("--listen", &args.listen)?,
        peers: args
            .peers
            .iter()
            .map(|p| resolve("--peer", p))
            .collect::<Result<_, _>>()?,
        ground: args
            .ground
            .as_deref()
            .map(|g| resolve("--ground", g))
            .transpose()?,
        autopilot: args.autopilot.clone(),
        key,
        report: args.report.clone(),
        state_file: args.state_file.clone(),
    })
}

fn main() -> ExitCode {
    let args = Args::parse();
    let cfg = match config(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("onboard: {e}");
            return ExitCode::from(2);
        }
    };
    if cfg.key.is_none() {
        eprintln!("onboard: warning: running unsigned");
    } else if cfg.state_file.is_none() {
        eprintln!(
            "onboard: warning: no --state-file: after a restart, signed frames recorded in the last 60 s are accepted again"
        );
    }
    let index = args.index;
    let mut host = match HostNode::new(cfg) {
        Ok(h) => h,
        Err(e @ HostError::State(_)) => {
            eprintln!("onboard: {e}");
            return ExitCode::from(2);
        }
        Err(e) => {
            eprintln!("onboard: {e}");
            return ExitCode::from(1);
        }
    };
    match host.local_addr() {
        Ok(a) => eprintln!("onboard[{index}]: listening on {a}"),
        Err(e) => eprintln!("onboard[{index}]: {e}"),
    }
    let start = Instant::now();
    let limit = args.max_runtime_s;
    let stop = || limit.is_some_and(|s| start.elapsed().as_secs_f64() >= s);
    match host.run(stop, |line| eprintln!("onboard[{index}]: {line}")) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("onboard[{index}]: {e}");
            ExitCode::from(1)
        }
    }
}
