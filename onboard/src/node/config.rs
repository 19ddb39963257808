//! What a node is configured with, and the checks of its ranges.

use core::fmt;

use crate::monitor::MonitorConfig;
use crate::negotiation::NegotiationConfig;
use crate::reception::ReceptionConfig;
use crate::setpoint::{DEFAULT_RATE_HZ, MIN_RATE_HZ};
use crate::time::Duration;

/// A configuration value out of range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// `setpoint_rate_hz` below [`MIN_RATE_HZ`] or above 1000.
    SetpointRate,
    /// A period or timeout is zero.
    ZeroPeriod,
    /// The monitor's clear fraction is outside (0, 1] or its floor ≤ 0.
    Monitor,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::SetpointRate => {
                write!(f, "setpoint rate must be in {MIN_RATE_HZ}..=1000 Hz")
            }
            ConfigError::ZeroPeriod => f.write_str("periods and timeouts must be > 0"),
            ConfigError::Monitor => {
                f.write_str("monitor clear fraction must be in (0, 1] and its floor > 0")
            }
        }
    }
}

impl core::error::Error for ConfigError {}

/// Everything a node is configured with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeConfig {
    /// MAVLink system id of this drone (plans are addressed to it).
    pub sysid: u8,
    /// Formation index this drone must have, if known (plans for another
    /// index are rejected).
    pub expected_index: Option<u8>,
    /// Setpoint rate, Hz (default 20).
    pub setpoint_rate_hz: u16,
    /// Radio heartbeat period (default 1 s).
    pub heartbeat_period: Duration,
    /// Companion HEARTBEAT period to the autopilot (default 1 s).
    pub autopilot_heartbeat_period: Duration,
    /// The autopilot's local origin in plan ENU coordinates, m.
    pub autopilot_origin_enu: [f64; 3],
    /// Plan acknowledgement timing.
    pub reception: ReceptionConfig,
    /// Negotiation timing.
    pub negotiation: NegotiationConfig,
    /// The swarm clock at this node's `Instant::ZERO`: µs since
    /// 2015-01-01 00:00:00 UTC (`protocol::sign::SIGNING_EPOCH_UNIX_SECS`, the MAVLink
    /// signing epoch). A Launch's `start_at` is on that clock; the host
    /// supplies the offset (system clock on a drone, simulated clock in
    /// SITL). Default 0: `Instant`s are swarm-clock µs already.
    pub swarm_clock_at_zero: u64,
    /// The in-flight monitor ([`crate::monitor`]).
    pub monitor: MonitorConfig,
}

impl NodeConfig {
    /// Defaults for drone `sysid`.
    pub const fn new(sysid: u8) -> Self {
        NodeConfig {
            sysid,
            expected_index: None,
            setpoint_rate_hz: DEFAULT_RATE_HZ,
            heartbeat_period: Duration::from_secs(1),
            autopilot_heartbeat_period: Duration::from_secs(1),
            autopilot_origin_enu: [0.0; 3],
            reception: ReceptionConfig::DEFAULT,
            negotiation: NegotiationConfig::DEFAULT,
            swarm_clock_at_zero: 0,
            monitor: MonitorConfig::DEFAULT,
        }
    }

    /// Checks the ranges.
    pub const fn validate(&self) -> Result<(), ConfigError> {
        if self.setpoint_rate_hz < MIN_RATE_HZ || self.setpoint_rate_hz > 1000 {
            return Err(ConfigError::SetpointRate);
        }
        let periods = [
            self.heartbeat_period,
            self.autopilot_heartbeat_period,
            self.reception.ack_quiet,
            self.reception.ack_max_interval,
            self.negotiation.retransmit,
            self.negotiation.stall_timeout,
            self.monitor.link_timeout,
        ];
        let mut i = 0;
        while i < periods.len() {
            if periods[i].micros() == 0 {
                return Err(ConfigError::ZeroPeriod);
            }
            i += 1;
        }
        let c = self.monitor.clear_fraction;
        if !(c > 0.0 && c <= 1.0 && self.monitor.floor_m > 0.0) {
            return Err(ConfigError::Monitor);
        }
        Ok(())
    }
}
