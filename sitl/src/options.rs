//! How a run is flown: [`RunOptions`] and the constants both drivers
//! (thread mode, [`crate::runner`]; `--processes`, [`crate::process`]) share.

use protocol::SigningKey;

use crate::autopilot::AutopilotParams;
use crate::net::NetworkConfig;
use crate::sim::SimConfig;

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
    pub sim: SimConfig,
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
            sim: SimConfig::default(),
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

impl RunOptions {
    /// The autopilot settings at the run's physics rate (one step per tick).
    pub fn autopilot_params(&self) -> AutopilotParams {
        AutopilotParams {
            rate_hz: 1.0 / self.tick_s,
            ..self.autopilot
        }
    }
}

/// The run's signing key (a SITL key; a real swarm reads its key from configuration).
pub fn sitl_key(seed: u64) -> SigningKey {
    let mut k = [0u8; 32];
    for (i, b) in k.iter_mut().enumerate() {
        *b = (seed.rotate_left(i as u32 * 7) as u8) ^ (0x5A + i as u8);
    }
    SigningKey::new(k)
}

/// How much longer, at most, a run with a crashed companion computer
/// (`--crash`) goes on after the trajectories' end while the ground has
/// not decided: the survivors brake to a stop and report Finished, then
/// the ground declares the crashed drone lost `lost_after_s` later.
pub const CRASH_WAIT_S: f64 = 30.0;

/// Whether a run at its end still waits for the ground's verdict on a
/// crashed drone.
pub fn waits_for_verdict(faults: &crate::sim::Faults, gs: &ground::station::GroundStation) -> bool {
    faults.has_crash() && gs.outcome().is_none()
}
