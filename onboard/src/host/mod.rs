//! Host build (`std`): what a companion computer runs around the no_std
//! core. [`UdpTransport`] carries the protocol frames, [`AutopilotEndpoint`]
//! takes the MAVLink bytes (UDP, serial port, file), [`load_key`] reads the
//! signing key, and [`HostNode`] is the loop of the `onboard` binary: read
//! datagrams until the node's next deadline, poll the node, send what it
//! emits, log state changes to stderr.

mod autopilot;
mod keys;
mod udp;

pub use autopilot::{AutopilotEndpoint, AutopilotSpec, EndpointError};
pub use keys::{load_key, parse_key, KeyError};
pub use udp::UdpTransport;

use std::fmt;
use std::net::SocketAddr;
use std::time::{Duration as StdDuration, Instant as StdInstant};

use protocol::{Message, SigningKey, Timestamp, MAX_FRAME_LEN};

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
}

impl fmt::Display for HostError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HostError::Config(e) => write!(f, "configuration: {e}"),
            HostError::Solver(e) => write!(f, "QP settings: {e}"),
            HostError::Io(e) => write!(f, "network: {e}"),
            HostError::Endpoint(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for HostError {}

/// The node with its transports.
pub struct HostNode {
    /// The core (boxed: ~60 KB).
    pub node: Box<OnboardNode>,
    link: Link,
    udp: UdpTransport,
    autopilot: AutopilotEndpoint,
    mavlink: MavlinkEncoder,
    origin: StdInstant,
}

impl HostNode {
    /// Binds the socket and opens the autopilot endpoint.
    pub fn new(cfg: HostConfig) -> Result<Self, HostError> {
        let planner = QpPlanner::new(Settings::default()).map_err(HostError::Solver)?;
        let node = Box::new(OnboardNode::new(cfg.node, planner).map_err(HostError::Config)?);
        let udp = UdpTransport::bind(cfg.listen, cfg.peers, cfg.ground).map_err(HostError::Io)?;
        let autopilot = AutopilotEndpoint::open(&cfg.autopilot).map_err(HostError::Endpoint)?;
        Ok(HostNode {
            node,
            link: Link::new(cfg.node.sysid, cfg.key),
            udp,
            autopilot,
            mavlink: MavlinkEncoder::new(cfg.node.sysid),
            origin: StdInstant::now(),
        })
    }

    /// The protocol socket's address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.udp.local_addr()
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
            let wait = StdDuration::from_micros(deadline.saturating_since(now).micros())
                .min(StdDuration::from_millis(100));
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
            }
            let now = self.now();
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
                    log(&format!("t={now} state {from:?} -> {to:?}"));
                }
            });
            inbox.clear();
            deadline = next.unwrap_or(now + crate::time::Duration::from_millis(100));
        }
        Ok(())
    }
}
