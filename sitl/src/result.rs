//! What a run produced ([`RunResult`]), the same shape from both drivers.

pub use ground::station::{Outcome, UplinkStats};

use crate::fleet::DroneRun;
use crate::net::{NetStats, NetworkConfig};
use crate::phases::Phase;
use crate::plans::GroundPlan;

/// Everything a run produced.
pub struct RunResult {
    /// The ground's plan.
    pub ground: GroundPlan,
    /// Per drone.
    pub drones: Vec<DroneRun>,
    /// How it ended.
    pub outcome: Outcome,
    /// The phases, in order.
    pub phases: Vec<Phase>,
    /// Uplink figures.
    pub uplink: UplinkStats,
    /// Network counters.
    pub net: NetStats,
    /// The network configuration used.
    pub ground_network: NetworkConfig,
    /// Launch time on the shared clock, s (if launched).
    pub launch_s: Option<f64>,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
}

impl RunResult {
    /// Wall time from the run's start until every drone had committed the
    /// same intervals (the end of the "negotiation" phase), s; NaN when
    /// they never did.
    pub fn wall_to_commit_s(&self) -> f64 {
        self.phases
            .iter()
            .find(|p| p.name == "negotiation")
            .map_or(f64::NAN, |p| p.wall_s)
    }
}
