//! Ground side: scenario → MILP → formation → one [`DronePlan`] per drone.
//!
//! Scenario files are read by `ground::scenario::Scenario::load`, the one
//! loader: it keeps sitl's `[network]` and `[sim]` tables as they are, and
//! sitl reads them from it ([`crate::net::NetworkConfig::from_table`],
//! [`crate::sim::SimConfig::from_table`]).

use std::time::Instant;

use ground::formation::FormationPlan;
use ground::milp::MilpOptions;
use ground::pipeline::{self, Planned};
use ground::scenario::Scenario;
use protocol::DronePlan;

use crate::sim::Model;

/// Everything the ground computes before the uplink.
#[derive(Clone)]
pub struct GroundPlan {
    /// MILP, verification, corridor.
    pub planned: Planned,
    /// Formation search and schedule.
    pub formation: FormationPlan,
    /// One plan per drone, index k.
    pub drone_plans: Vec<DronePlan>,
    /// Planning wall time without the formation search (MILP, verification, corridor), s.
    pub milp_s: f64,
    /// Formation search time, s.
    pub ga_s: f64,
}

impl GroundPlan {
    /// The nominal trajectory's length, s from the launch: (N − 1)·t_s (the
    /// agreed timeline can only be longer).
    pub fn flight_s(&self) -> f64 {
        self.drone_plans.first().map_or(0.0, |p| {
            f64::from(p.n_waypoints.saturating_sub(1)) * f64::from(p.dt)
        })
    }

    /// The plan phase's line for the progress log.
    pub fn summary(&self) -> String {
        format!(
            "MILP {:.3} s (d_safe {:.3} m, arrival waypoint {}), formation {:.1} ms",
            self.milp_s,
            self.planned.leader.d_safe,
            self.planned.leader.arrival_step,
            self.ga_s * 1e3
        )
    }
}

/// Plans `scenario`: `ground::pipeline::plan` (MILP, verification,
/// corridor, formation search and schedule) and `Planned::drone_plans`
/// (one validated plan per drone, with the plan id naming its content).
pub fn plan(scenario: Scenario) -> Result<GroundPlan, String> {
    plan_with(scenario, &MilpOptions::default())
}

/// [`plan`] for a world flown with `model`: a scenario that does not set
/// `[robust] tracking_m` reserves the model's tracking budget
/// ([`Model::tracking_budget_m`]), traded down where it does not fit (a
/// budget the user did not ask for never refuses a map).
pub fn plan_for(mut scenario: Scenario, model: Model) -> Result<GroundPlan, String> {
    let budget = model.tracking_budget_m();
    if scenario.robust.tracking_m.is_some() || budget == 0.0 {
        return plan(scenario);
    }
    scenario.robust.tracking_m = Some(budget);
    scenario.robust.trade = true;
    let source = format!("vehicle model {}", model.name());
    planned_with(scenario, &MilpOptions::default(), &source)
}

/// [`plan`] with the MILP's options (`sitl compare` plans the basic MILP
/// with `basic` set).
pub fn plan_with(scenario: Scenario, options: &MilpOptions) -> Result<GroundPlan, String> {
    let source = scenario.robust.source();
    planned_with(scenario, options, source)
}

fn planned_with(
    scenario: Scenario,
    options: &MilpOptions,
    source: &str,
) -> Result<GroundPlan, String> {
    let t0 = Instant::now();
    let planned = pipeline::plan_budgeted(scenario, options, source)
        .map_err(|e| format!("planning failed: {e}"))?;
    let total_s = t0.elapsed().as_secs_f64();
    let formation = planned.formation.clone();
    let ga_s = formation.solve_s;
    let drone_plans = planned.drone_plans().map_err(|e| format!("uplink: {e}"))?;
    Ok(GroundPlan {
        planned,
        formation,
        drone_plans,
        milp_s: (total_s - ga_s).max(0.0),
        ga_s,
    })
}

/// Drone k's start: Ψ(G_k,0) at t = 0.
pub fn start_position(formation: &FormationPlan, k: usize) -> [f64; 3] {
    formation.positions[0][k]
}
