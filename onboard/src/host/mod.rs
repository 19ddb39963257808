//! Host build (`std`): what a companion computer runs around the no_std
//! core. [`UdpTransport`] carries the protocol frames, [`AutopilotEndpoint`]
//! takes the MAVLink bytes (UDP, serial port, file), [`load_key`] reads the
//! signing key, and [`HostNode`] is the loop of the `onboard` binary: read
//! datagrams until the node's next deadline, poll the node, send what it
//! emits, log state changes to stderr and rewrite the [`NodeReportFile`].

mod autopilot;
mod keys;
mod report;
mod state;
mod udp;

pub use autopilot::{
    AutopilotEndpoint, AutopilotListener, AutopilotReport, AutopilotSpec, EndpointError,
};
pub use keys::{load_key, parse_key, KeyError};
pub use report::NodeReportFile;
pub use state::{StateFile, StateFileError, RESERVE_AHEAD};
pub use udp::UdpTransport;

use std::fmt;
use std::net::SocketAddr;
use std::time::{Duration as StdDuration, Instant as StdInstant};

use protocol::{DroneState, Message, SigningKey, Timestamp, MAX_FRAME_LEN};

use crate::mavlink_out::{MavlinkEncoder, MAVLINK_MAX_FRAME};
use crate::node::{AutopilotOutput, ConfigError, Link, NodeConfig, OnboardNode, Output, QpPlanner};
use crate::qp::{Settings, SettingsError};
use crate::time::Instant;

/// Everything the binary is configured with.
#[derive(Debug, Clone)]
pub struct HostConfig {
    /// The core's configuration.
    pub node: NodeConfig,
    /// Address the protocol socket binds.
    pub listen: SocketAddr,
    /// Other drones.
    pub peers: Vec<SocketAddr>,
    /// The ground (else learnt from the first plan frames).
    pub ground: Option<SocketAddr>,
    /// MAVLink output.
    pub autopilot: AutopilotSpec,
    /// Signing key; `None` runs unsigned.
    pub key: Option<SigningKey>,
    /// Rewrite this JSON file ([`NodeReportFile`]) at every state
    /// change (`--report`).
    pub report: Option<std::path::PathBuf>,
    /// Keep the replay guard's reservation in this file across restarts
    /// ([`StateFile`], `--state-file`); needs a key.
    pub state_file: Option<std::path::PathBuf>,
}

/// Why the host node could not start or stopped.
#[derive(Debug)]
pub enum HostError {
    /// Bad core configuration.
    Config(ConfigError),
    /// Bad QP solver settings.
    Solver(SettingsError),
    /// Socket trouble.
    Io(std::io::Error),
    /// Autopilot endpoint trouble.
    Endpoint(EndpointError),
    /// The `--state-file` cannot be read or written.
    State(StateFileError),
}

impl fmt::Display for HostError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HostError::Config(e) => write!(f, "configuration: {e}"),
            HostError::Solver(e) => write!(f, "QP settings: {e}"),
            HostError::Io(e) => write!(f, "network: {e}"),
            HostError::Endpoint(e) => write!(f, "{e}"),
            HostError::State(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for HostError {}

/// The swarm clock now: µs since the MAVLink signing epoch, from the system
/// clock (0 before the epoch).
pub fn swarm_clock_now() -> u64 {
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    u64::try_from(since.as_micros())
        .unwrap_or(u64::MAX)
        .saturating_sub(protocol::sign::SIGNING_EPOCH_UNIX_SECS * 1_000_000)
}

/// The node with its transports.
pub struct HostNode {
    /// The core (boxed: ~60 KB).
    pub node: Box<OnboardNode>,
    link: Link,
    udp: UdpTransport,
    autopilot: AutopilotEndpoint,
    listener: AutopilotListener,
    mavlink: MavlinkEncoder,
    origin: StdInstant,
    report: Option<std::path::PathBuf>,
    swarm_clock_at_zero: u64,
    qp_ms: Option<f64>,
    /// The paused time the report file last said.
    reported_pause: f64,
    /// The replay reservation kept across restarts (`--state-file`).
    state: Option<StateFile>,
}

impl HostNode {
    /// Binds the socket and opens the autopilot endpoint.
    pub fn new(mut cfg: HostConfig) -> Result<Self, HostError> {
        // The node's Instant::ZERO is `origin`; the swarm clock (for a
        // Launch's shared start) is the system clock, which GPS or NTP keep
        // common across the swarm.
        let origin = StdInstant::now();
        cfg.node.swarm_clock_at_zero = swarm_clock_now();
        let planner = QpPlanner::new(Settings::default()).map_err(HostError::Solver)?;
        let node = Box::new(OnboardNode::new(cfg.node, planner).map_err(HostError::Config)?);
        let udp = UdpTransport::bind(cfg.listen, cfg.peers, cfg.ground).map_err(HostError::Io)?;
        let autopilot = AutopilotEndpoint::open(&cfg.autopilot).map_err(HostError::Endpoint)?;
        let mut link = Link::new(cfg.node.sysid, cfg.key);
        let state = match &cfg.state_file {
            Some(path) => {
                let mut state = StateFile::open(path).map_err(HostError::State)?;
                // Nothing of the life before this one passes, and the new
                // reservation is on disk before the first frame is read.
                link.set_replay_floor(state.reserved());
                link.set_time(Timestamp::now());
                if let Some(clock) = link.replay_clock() {
                    state.advance(clock).map_err(HostError::State)?;
                }
                Some(state)
            }
            None => None,
        };
        Ok(HostNode {
            node,
            link,
            udp,
            autopilot,
            listener: AutopilotListener::default(),
            mavlink: MavlinkEncoder::new(cfg.node.sysid),
            origin,
            report: cfg.report,
            swarm_clock_at_zero: cfg.node.swarm_clock_at_zero,
            qp_ms: None,
            reported_pause: 0.0,
            state,
        })
    }

    /// The protocol socket's address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.udp.local_addr()
    }

    /// What the node holds, as the `--report` file has it.
    pub fn report(&self) -> NodeReportFile {
        NodeReportFile::new(
            &*self.node,
            self.link.stats(),
            self.swarm_clock_at_zero,
            self.qp_ms,
            self.now(),
        )
    }

    /// [`HostNode::report`] as the file's JSON text.
    pub fn report_json(&self) -> String {
        self.report().to_json()
    }

    fn write_report(&self) -> std::io::Result<()> {
        let Some(path) = &self.report else {
            return Ok(());
        };
        // Write then rename, so a reader never sees half a file.
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, self.report_json())?;
        std::fs::rename(&tmp, path)
    }

    fn now(&self) -> Instant {
        Instant::from_micros(self.origin.elapsed().as_micros() as u64)
    }

    /// Runs until `stop()` is true; `log` gets one line per state change.
    pub fn run(
        &mut self,
        mut stop: impl FnMut() -> bool,
        mut log: impl FnMut(&str),
    ) -> Result<(), HostError> {
        let mut buf = [0u8; 2 * MAX_FRAME_LEN];
        let mut inbox: Vec<Message> = Vec::new();
        let mut deadline = self.now();
        while !stop() {
            let now = self.now();
            // The autopilot's reports are read between radio frames: wait
            // at most 20 ms for the radio so that they feed the in-flight
            // monitor promptly.
            let wait = StdDuration::from_micros(deadline.saturating_since(now).micros())
                .min(StdDuration::from_millis(20));
            if let Some((n, from)) = self.udp.recv(wait, &mut buf).map_err(HostError::Io)? {
                self.link.set_time(Timestamp::now());
                let udp = &mut self.udp;
                self.link.receive(&buf[..n], |frame| {
                    if matches!(
                        frame.message,
                        Message::PlanHeader(_) | Message::PlanChunk(_) | Message::Command(_)
                    ) {
                        udp.learn_ground(from);
                    }
                    inbox.push(frame.message);
                });
                self.reserve(&mut log);
            }
            let now = self.now();
            let mut abuf = [0u8; 512];
            loop {
                match self.autopilot.recv(&mut abuf) {
                    Ok(0) => break,
                    Ok(n) => {
                        let node = &mut self.node;
                        self.listener.feed(&abuf[..n], |r| match r {
                            AutopilotReport::Position { ned, v_ned } => {
                                node.on_autopilot_position(now, ned, v_ned)
                            }
                            AutopilotReport::Heartbeat => node.on_autopilot_heartbeat(now),
                        });
                    }
                    Err(e) => {
                        log(&format!("autopilot read failed: {e}"));
                        break;
                    }
                }
            }
            if inbox.is_empty() && now < deadline {
                continue;
            }
            let (link, udp, autopilot, mav) = (
                &mut self.link,
                &mut self.udp,
                &mut self.autopilot,
                &mut self.mavlink,
            );
            let mut frame = [0u8; MAX_FRAME_LEN];
            let mut mframe = [0u8; MAVLINK_MAX_FRAME];
            let mut changed = false;
            let solving = self.qp_ms.is_none() && self.node.state() == DroneState::Planning;
            let poll_start = StdInstant::now();
            let next = self.node.poll(now, inbox.iter(), &mut |out| match out {
                Output::Radio { to, message } => {
                    if let Ok(n) = link.encode(message, Timestamp::now(), &mut frame) {
                        udp.send(to, &frame[..n]);
                    }
                }
                Output::Autopilot(a) => {
                    let n = match a {
                        AutopilotOutput::Setpoint { ned, .. } => mav.setpoint(&ned, &mut mframe),
                        AutopilotOutput::Heartbeat(s) => mav.heartbeat(s, &mut mframe),
                        AutopilotOutput::Land => mav.land(0, &mut mframe),
                    };
                    if let Err(e) = autopilot.send(&mframe[..n]) {
                        log(&format!("autopilot write failed: {e}"));
                    }
                }
                Output::StateChanged { from, to } => {
                    changed = true;
                    log(&format!("t={now} state {from:?} -> {to:?}"));
                }
            });
            if solving && self.node.state() != DroneState::Planning {
                self.qp_ms = Some(poll_start.elapsed().as_secs_f64() * 1e3);
            }
            // A pause grows without a state change (a ramp back to speed):
            // the file follows it to 0.1 s.
            let paused = self.node.paused_for(now);
            if changed || (paused - self.reported_pause).abs() >= 0.1 {
                self.reported_pause = paused;
                if let Err(e) = self.write_report() {
                    log(&format!("report write failed: {e}"));
                }
            }
            inbox.clear();
            deadline = next.unwrap_or(now + crate::time::Duration::from_millis(100));
        }
        // The last word: counters that moved without a state change.
        if let Err(e) = self.write_report() {
            log(&format!("report write failed: {e}"));
        }
        Ok(())
    }

    /// Keeps the `--state-file` reservation ahead of the replay guard's
    /// clock. A failed write is logged and tried again at the next frame:
    /// stopping the companion in flight would be worse than a restart
    /// that falls back to the 60 s window.
    fn reserve(&mut self, log: &mut impl FnMut(&str)) {
        let (Some(state), Some(clock)) = (&mut self.state, self.link.replay_clock()) else {
            return;
        };
        if let Err(e) = state.advance(clock) {
            log(&format!("{e}"));
        }
    }
}
