//! The ground station as both sitl drivers run it: `ground::station`'s
//! [`GroundStation`] with sitl's timeouts, behind its [`GroundRadio`], and
//! its events turned into the run's progress lines. The drivers supply the
//! time and carry the bytes.

use std::time::Instant;

pub use ground::station::GroundRadio;
use ground::station::{check_launch_margin, Event, GroundStation, PlanIds, StationConfig};
use protocol::DronePlan;

use crate::runner::{progress, Phase, RunOptions};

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
