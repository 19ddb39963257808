//! The ground station as both sitl drivers run it: `ground::station`'s
//! [`GroundStation`] with sitl's timeouts, behind its [`GroundRadio`], over
//! a [`GroundTransport`] (the simulated network in thread mode, the UDP
//! relay with `--processes`), its events turned into the run's progress
//! lines ([`Ground::step`]). The drivers supply the time.

use std::time::Instant;

pub use ground::station::GroundRadio;
use ground::station::{check_launch_margin, Event, GroundStation, Outcome, PlanIds, StationConfig};
use protocol::{DronePlan, SigningKey, Timestamp};

use crate::net::{drone_node, Datagram, Network, GROUND};
use crate::options::RunOptions;
use crate::phases::{progress, Phase};
use crate::relay::Relay;

/// The ground of one run: plan ids from 1 (runs repeat), `opts`'
/// timeouts, the Launch's start on the swarm clock `swarm0_us` + t.
pub fn station(
    plans: &[DronePlan],
    opts: &RunOptions,
    swarm0_us: u64,
) -> Result<GroundStation, String> {
    check_launch_margin(opts.network.delay_ms, opts.network.jitter_ms)?;
    let cfg = StationConfig {
        uplink_timeout_s: opts.uplink_timeout_s,
        negotiation_timeout_s: opts.negotiation_timeout_s,
        swarm_clock_at_zero_us: swarm0_us,
        ..StationConfig::default()
    };
    GroundStation::new(plans.to_vec(), PlanIds::after(0), cfg)
}

/// The station's events as the run's progress lines; returns the shared
/// start when the Launch went out.
pub fn report_events(
    gs: &mut GroundStation,
    verbose: bool,
    phases: &mut Vec<Phase>,
    wall0: Instant,
    now: f64,
) -> Option<f64> {
    let mut launched = None;
    for ev in gs.take_events() {
        match ev {
            Event::UplinkComplete => {
                let line = gs.uplink().summary();
                progress(verbose, phases, wall0, "uplink", now, &line);
            }
            Event::LaunchSent { start_s } => {
                let line = "launch command sent to every drone";
                progress(verbose, phases, wall0, "launch", now, line);
                launched = Some(start_s);
            }
            _ => {}
        }
    }
    launched
}

/// How a sitl driver carries the ground's frames.
pub trait GroundTransport {
    /// Sends one of the ground's frames to drone `k` at `now_us`.
    fn to_drone(&mut self, now_us: u64, k: usize, frame: &[u8]);
    /// Hands every datagram that has reached the ground by `now_us` to
    /// `heard`.
    fn to_ground(&mut self, now_us: u64, heard: &mut dyn FnMut(&[u8]));
}

/// Thread mode's simulated network as the ground's transport: what it
/// delivers to the drones waits in `for_drones` for the driver.
pub struct SimLink {
    /// The network (the drones send on it directly).
    pub net: Network,
    /// Datagrams delivered to drones by the last [`GroundTransport::to_ground`].
    pub for_drones: Vec<Datagram>,
}

impl GroundTransport for SimLink {
    fn to_drone(&mut self, now_us: u64, k: usize, frame: &[u8]) {
        self.net.send(now_us, GROUND, drone_node(k), frame);
    }

    fn to_ground(&mut self, now_us: u64, heard: &mut dyn FnMut(&[u8])) {
        for d in self.net.deliver(now_us) {
            if d.to == GROUND {
                heard(&d.bytes);
            } else {
                self.for_drones.push(d);
            }
        }
    }
}

impl GroundTransport for Relay {
    fn to_drone(&mut self, now_us: u64, k: usize, frame: &[u8]) {
        self.send_from_ground(now_us, k, frame);
    }

    fn to_ground(&mut self, now_us: u64, heard: &mut dyn FnMut(&[u8])) {
        for d in self.poll(now_us) {
            heard(&d.bytes);
        }
    }
}

/// The ground of a sitl run: the station and its radio.
pub struct Ground {
    /// The station.
    pub gs: GroundStation,
    radio: GroundRadio,
}

impl Ground {
    /// The ground for `plans` (see [`station`]), signing with `key`.
    pub fn new(
        plans: &[DronePlan],
        opts: &RunOptions,
        swarm0_us: u64,
        key: &SigningKey,
    ) -> Result<Ground, String> {
        Ok(Ground {
            gs: station(plans, opts, swarm0_us)?,
            radio: GroundRadio::new(Some(key)),
        })
    }

    /// How the mission failed, if it did (`None` while it runs or once flown).
    pub fn failure(&self) -> Option<Outcome> {
        self.gs.outcome().filter(|o| **o != Outcome::Flown).cloned()
    }

    /// One step at `now` (s; `now_us` on the transport's clock, frames
    /// stamped `stamp`): the station takes what it heard since the last
    /// step and sends over `link`, its events become progress lines, then
    /// what reached the ground is heard. Returns the shared start when the
    /// Launch went out.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        link: &mut impl GroundTransport,
        (now, now_us): (f64, u64),
        stamp: Timestamp,
        verbose: bool,
        phases: &mut Vec<Phase>,
        wall0: Instant,
    ) -> Option<f64> {
        self.radio.poll(&mut self.gs, now, stamp, |k, bytes| {
            link.to_drone(now_us, k, bytes)
        });
        let launched = report_events(&mut self.gs, verbose, phases, wall0, now);
        let n = self.gs.drones();
        let radio = &mut self.radio;
        link.to_ground(now_us, &mut |bytes| radio.receive(stamp, bytes, n));
        launched
    }
}
