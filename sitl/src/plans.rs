//! Ground side: scenario → MILP → formation → one [`DronePlan`] per drone.
//!
//! Scenario files with a `[network]` section are read here: the section is
//! taken out before the text reaches `ground::scenario::Scenario` (whose
//! fields are `deny_unknown_fields`).

use std::path::Path;
use std::time::Instant;

use ground::formation::FormationPlan;
use ground::milp::MilpOptions;
use ground::pipeline::{self, Planned};
use ground::scenario::Scenario;
use protocol::DronePlan;

/// A scenario file split into the ground's scenario and sitl's `[network]`.
pub struct ScenarioFile {
    /// The validated scenario.
    pub scenario: Scenario,
    /// The `[network]` table, if any.
    pub network: Option<toml::Table>,
    /// The `[sim]` table (the simulated world, `crate::sim`), if any.
    pub sim: Option<toml::Table>,
}

/// Reads `path`, takes out `[network]`, validates the rest with `ground`.
pub fn load_scenario(path: &Path) -> Result<ScenarioFile, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read scenario: {e}", path.display()))?;
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        format!("{}: {}", path.display(), e.to_string().trim_end())
    })?;
    let mut section = |name: &str| match table.remove(name) {
        None => Ok(None),
        Some(toml::Value::Table(t)) => Ok(Some(t)),
        Some(other) => Err(format!(
            "{}: {name} = {other}: expected a [{name}] table",
            path.display()
        )),
    };
    let network = section("network")?;
    let sim = section("sim")?;
    let rest = if network.is_some() || sim.is_some() {
        toml::to_string(&table).map_err(|e| e.to_string())?
    } else {
        text
    };
    let scenario = Scenario::from_toml(&rest, path).map_err(|e| e.to_string())?;
    Ok(ScenarioFile {
        scenario,
        network,
        sim,
    })
}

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
/// corridor, formation search and schedule) and `ground::uplink::drone_plans`
/// (one validated plan per drone, with the plan id naming its content).
pub fn plan(scenario: Scenario) -> Result<GroundPlan, String> {
    plan_with(scenario, &MilpOptions::default())
}

/// [`plan`] with the MILP's options (`sitl compare` plans the basic MILP
/// with `basic` set).
pub fn plan_with(scenario: Scenario, options: &MilpOptions) -> Result<GroundPlan, String> {
    let t0 = Instant::now();
    let planned = pipeline::plan(scenario, options).map_err(|e| format!("planning failed: {e}"))?;
    let total_s = t0.elapsed().as_secs_f64();
    let formation = planned.formation.clone();
    let ga_s = formation.solve_s;
    let drone_plans = ground::uplink::drone_plans(&planned.scenario, &planned.leader, &formation)
        .map_err(|e| format!("uplink: {e}"))?;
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
