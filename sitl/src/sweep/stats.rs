//! One run's figures ([`RunSummary`], from [`crate::metrics::compute`]) and
//! the sweep's aggregate ([`SweepReport`]): rates, distributions, counts.

use std::collections::BTreeMap;

use serde::Serialize;

use super::Sweep;
use crate::drone::NodeState;
use crate::metrics;
use crate::runner::{Outcome, RunResult};

/// A drone has arrived when its flown position is this close to its agreed
/// arrival point, m.
pub const ARRIVAL_RADIUS_M: f64 = 0.5;

/// One run.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Run index.
    pub run: usize,
    /// The world's seed.
    pub seed: u64,
    /// `flown`, or why nobody flew (`uplink_failed`, …, `error`).
    pub outcome: String,
    /// The user's contract: flown, every pair stayed ≥ c_d apart and no
    /// body touched a raw wall (closest body ≥ 0 m from it).
    pub kept_contract: bool,
    /// Flown with no contact: no pair closer than 2 r_u, no body on a raw
    /// wall (weaker than [`kept_contract`](Self::kept_contract)).
    pub no_collision: bool,
    /// Every pair stayed ≥ c_d apart.
    pub keeps_min_separation: bool,
    /// No body touched a raw wall.
    pub keeps_raw_clearance: bool,
    /// No centre entered an inflated obstacle.
    pub keeps_inflated_clearance: bool,
    /// Largest tracking error, m.
    pub tracking_error_max_m: f64,
    /// RMS tracking error, m.
    pub tracking_error_rms_m: f64,
    /// Smallest centre distance between two drones, m.
    pub min_separation_m: f64,
    /// Smallest clearance of a centre from an inflated obstacle, m.
    pub min_clearance_m: f64,
    /// Smallest gap between a body and a raw obstacle, m.
    pub min_raw_clearance_m: f64,
    /// When the last drone came within `ARRIVAL_RADIUS_M` of its agreed
    /// arrival point, s after the launch (NaN → null: never).
    pub arrival_s: Option<f64>,
    /// Contact episodes.
    pub collisions: usize,
    /// Autopilot fail-safe holds (setpoint stream lost), all drones.
    pub autopilot_failsafes: u64,
    /// Drones whose onboard node ended holding for a reason (not the end of the trajectory).
    pub nodes_holding: usize,
    /// In-flight monitor trips (a node entered `Deviating`), all drones.
    pub monitor_trips: u32,
    /// Holds entered (for a deviating peer, or ordered), all drones.
    pub holds: u32,
    /// Longest flight-clock pause of a drone (holds and their ramps), s.
    pub paused_s: f64,
    /// The harness's error, if the run could not be flown.
    pub error: Option<String>,
    /// With `--crash random`: whose companion computer died, and when.
    pub crash: Option<DrawnCrash>,
}

/// A crash drawn for one run (`--crash random`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DrawnCrash {
    /// The drone's index.
    pub drone: usize,
    /// When, s after the launch.
    pub t: f64,
}

fn outcome_name(o: &Outcome) -> &'static str {
    o.as_str()
}

impl RunSummary {
    /// A run that produced no flight.
    pub fn failed(run: usize, seed: u64, why: &str) -> RunSummary {
        RunSummary {
            run,
            seed,
            outcome: "error".into(),
            kept_contract: false,
            no_collision: false,
            keeps_min_separation: false,
            keeps_raw_clearance: false,
            keeps_inflated_clearance: false,
            tracking_error_max_m: f64::NAN,
            tracking_error_rms_m: f64::NAN,
            min_separation_m: f64::NAN,
            min_clearance_m: f64::NAN,
            min_raw_clearance_m: f64::NAN,
            arrival_s: None,
            collisions: 0,
            autopilot_failsafes: 0,
            nodes_holding: 0,
            monitor_trips: 0,
            holds: 0,
            paused_s: 0.0,
            error: Some(why.to_string()),
            crash: None,
        }
    }

    /// Measures `result` with the code of `sitl run`.
    pub fn of(run: usize, seed: u64, result: &RunResult) -> RunSummary {
        let sc = &result.ground.planned.scenario;
        let failsafes = result.drones.iter().map(|d| d.autopilot.failsafes).sum();
        let holding = result
            .drones
            .iter()
            .filter(|d| matches!(d.report.state, NodeState::Holding(_)))
            .count();
        let trips = result.drones.iter().map(|d| d.report.deviations).sum();
        let holds = result.drones.iter().map(|d| d.report.holds).sum();
        let paused_s = result
            .drones
            .iter()
            .map(|d| d.report.paused_s)
            .fold(0.0, f64::max);
        // A lost drone's run is measured too (what the survivors did near
        // the drone that stopped), and named "lost".
        let flew = matches!(result.outcome, Outcome::Flown | Outcome::Lost(_));
        if !flew {
            let mut s = RunSummary::failed(run, seed, &result.outcome.message());
            s.outcome = outcome_name(&result.outcome).into();
            s.autopilot_failsafes = failsafes;
            s.nodes_holding = holding;
            return s;
        }
        let m = metrics::compute(result);
        let keeps_min_separation = m.min_inter_drone_m >= sc.drones.min_separation;
        let keeps_raw_clearance = m.min_raw_obstacle_clearance_m >= 0.0;
        RunSummary {
            run,
            seed,
            outcome: outcome_name(&result.outcome).into(),
            kept_contract: keeps_min_separation && keeps_raw_clearance,
            no_collision: m.collisions == 0
                && keeps_raw_clearance
                && m.min_inter_drone_m >= m.contact_distance_m,
            keeps_min_separation,
            keeps_raw_clearance,
            keeps_inflated_clearance: m.min_obstacle_clearance_m >= 0.0,
            tracking_error_max_m: m.tracking_error_max_m,
            tracking_error_rms_m: m.tracking_error_rms_m,
            min_separation_m: m.min_inter_drone_m,
            min_clearance_m: m.min_obstacle_clearance_m,
            min_raw_clearance_m: m.min_raw_obstacle_clearance_m,
            arrival_s: arrival(result, m.arrival_time_s),
            collisions: m.collisions,
            autopilot_failsafes: failsafes,
            nodes_holding: holding,
            monitor_trips: trips,
            holds,
            paused_s,
            error: None,
            crash: None,
        }
    }
}

/// The flown arrival: per drone the first recorded instant within
/// [`ARRIVAL_RADIUS_M`] of its agreed position at the agreed arrival time;
/// the latest drone's.
fn arrival(result: &RunResult, agreed_s: f64) -> Option<f64> {
    let launch = result.launch_s?;
    let mut last: f64 = 0.0;
    for d in &result.drones {
        let goal = d.report.trajectory.as_ref()?.sample(agreed_s).0;
        let t = d.flown_t.iter().zip(&d.flown_p).find_map(|(&t, &p)| {
            let e = [p[0] - goal[0], p[1] - goal[1], p[2] - goal[2]];
            (crate::trajectory::norm(e) < ARRIVAL_RADIUS_M).then_some(t - launch)
        })?;
        last = last.max(t);
    }
    Some(last)
}

/// p50 / p95 / min / max of a figure over the runs that flew.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Distribution {
    /// Runs with a value.
    pub n: usize,
    /// Smallest.
    pub min: Option<f64>,
    /// 5th percentile (nearest rank).
    pub p5: Option<f64>,
    /// Median (nearest rank).
    pub p50: Option<f64>,
    /// 95th percentile (nearest rank).
    pub p95: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
    /// Every value, in run order (for the histograms).
    pub values: Vec<f64>,
}

impl Distribution {
    /// Of the finite values in `v`.
    pub fn of(v: impl IntoIterator<Item = f64>) -> Distribution {
        let values: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
        let mut s = values.clone();
        s.sort_by(f64::total_cmp);
        let rank = |q: f64| -> Option<f64> {
            if s.is_empty() {
                return None;
            }
            let i = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
            Some(s[i])
        };
        Distribution {
            n: s.len(),
            min: s.first().copied(),
            p5: rank(0.05),
            p50: rank(0.5),
            p95: rank(0.95),
            max: s.last().copied(),
            values,
        }
    }
}

/// The distributions of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Distributions {
    /// Largest tracking error per run, m.
    pub tracking_error_max_m: Distribution,
    /// Smallest centre distance per run, m.
    pub min_separation_m: Distribution,
    /// Smallest inflated clearance per run, m.
    pub min_clearance_m: Distribution,
    /// Smallest raw clearance (body) per run, m.
    pub min_raw_clearance_m: Distribution,
    /// Flown arrival per run, s after the launch.
    pub arrival_time_s: Distribution,
}

/// Fail-safes over the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Failsafes {
    /// Autopilot holds (setpoint stream lost), all runs.
    pub autopilot_holds: u64,
    /// Runs with at least one autopilot hold.
    pub runs_with_autopilot_hold: usize,
    /// Drones that ended holding for a reason, all runs.
    pub nodes_holding: usize,
    /// In-flight monitor trips, all runs.
    pub monitor_trips: u32,
    /// Runs in which the monitor tripped.
    pub runs_with_monitor_trip: usize,
    /// Holds entered by nodes, all runs.
    pub holds: u32,
    /// Runs by outcome.
    pub outcomes: BTreeMap<String, usize>,
}

/// `sweep.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    /// Format version.
    pub format: u32,
    /// Scenario name.
    pub scenario: String,
    /// Number of runs.
    pub runs: usize,
    /// Seed of run 0.
    pub seed: u64,
    /// The world of every run (its seed is `seed + run`).
    pub world: BTreeMap<String, serde_json::Value>,
    /// The tracking budget the plan reserved (plan.json's `robust` without
    /// its per-waypoint list).
    pub budget: ground::budget::Reserved,
    /// c_d, m.
    pub min_separation_m: f64,
    /// 2 r_u, m.
    pub contact_distance_m: f64,
    /// The headline: runs that kept the contract (flown, every pair ≥ c_d,
    /// no body touching a raw wall).
    pub contract_rate: f64,
    /// Runs flown with no contact (no pair below 2 r_u, no body on a raw
    /// wall).
    pub no_collision_rate: f64,
    /// Runs that kept c_d.
    pub min_separation_rate: f64,
    /// Runs whose bodies stayed off the raw walls.
    pub raw_clearance_rate: f64,
    /// Runs whose centres stayed out of the inflated obstacles.
    pub inflated_clearance_rate: f64,
    /// Distributions.
    pub distributions: Distributions,
    /// Fail-safes.
    pub failsafes: Failsafes,
    /// Planning wall time, s.
    pub plan_wall_s: f64,
    /// Flying wall time of every run, s.
    pub fly_wall_s: f64,
    /// Worker threads.
    pub jobs: usize,
    /// Per run.
    pub per_run: Vec<RunSummary>,
}

fn rate(runs: &[RunSummary], f: impl Fn(&RunSummary) -> bool) -> f64 {
    if runs.is_empty() {
        return 0.0;
    }
    runs.iter().filter(|r| f(r)).count() as f64 / runs.len() as f64
}

impl SweepReport {
    /// Aggregates `runs` of `sweep`.
    pub fn new(
        sweep: &Sweep,
        runs: Vec<RunSummary>,
        plan_wall_s: f64,
        fly_wall_s: f64,
    ) -> SweepReport {
        let sc = &sweep.ground.planned.scenario;
        let mut outcomes = BTreeMap::new();
        for r in &runs {
            *outcomes.entry(r.outcome.clone()).or_insert(0) += 1;
        }
        let d = |f: fn(&RunSummary) -> f64| Distribution::of(runs.iter().map(f));
        SweepReport {
            format: 2,
            scenario: sc.name.clone(),
            runs: runs.len(),
            seed: sweep.seed,
            world: {
                let mut w = sweep.opts.sim.summary();
                if sweep.random_crash {
                    w.insert(
                        "random_crash".into(),
                        "one per run, drone and time from its seed (per_run[i].crash)".into(),
                    );
                }
                w
            },
            budget: sweep.ground.planned.budget.reserved.clone(),
            min_separation_m: sc.drones.min_separation,
            contact_distance_m: 2.0 * sc.drones.radius,
            contract_rate: rate(&runs, |r| r.kept_contract),
            no_collision_rate: rate(&runs, |r| r.no_collision),
            min_separation_rate: rate(&runs, |r| r.keeps_min_separation),
            raw_clearance_rate: rate(&runs, |r| r.keeps_raw_clearance),
            inflated_clearance_rate: rate(&runs, |r| r.keeps_inflated_clearance),
            distributions: Distributions {
                tracking_error_max_m: d(|r| r.tracking_error_max_m),
                min_separation_m: d(|r| r.min_separation_m),
                min_clearance_m: d(|r| r.min_clearance_m),
                min_raw_clearance_m: d(|r| r.min_raw_clearance_m),
                arrival_time_s: d(|r| r.arrival_s.unwrap_or(f64::NAN)),
            },
            failsafes: Failsafes {
                autopilot_holds: runs.iter().map(|r| r.autopilot_failsafes).sum(),
                runs_with_autopilot_hold: runs.iter().filter(|r| r.autopilot_failsafes > 0).count(),
                nodes_holding: runs.iter().map(|r| r.nodes_holding).sum(),
                monitor_trips: runs.iter().map(|r| r.monitor_trips).sum(),
                runs_with_monitor_trip: runs.iter().filter(|r| r.monitor_trips > 0).count(),
                holds: runs.iter().map(|r| r.holds).sum(),
                outcomes,
            },
            plan_wall_s,
            fly_wall_s,
            jobs: sweep.jobs,
            per_run: runs,
        }
    }

    /// The terminal summary.
    pub fn summary(&self) -> String {
        let f = |x: Option<f64>| x.map_or("-".into(), |v| format!("{v:.3}"));
        let row = |name: &str, d: &Distribution| {
            format!(
                "{name:<30} {:>8} {:>8} {:>8} {:>8}\n",
                f(d.min),
                f(d.p50),
                f(d.p95),
                f(d.max)
            )
        };
        let mut s = format!(
            "{} runs of {} in {:.1} s ({} jobs; plan {:.1} s)\n\
             kept the contract: {:.1} %  (every pair ≥ c_d = {} m: {:.1} %; bodies off the raw walls: {:.1} %)\n\
             no collision: {:.1} %  (no pair below 2 r_u = {:.2} m, no body on a raw wall)\n\
             centres out of the inflated walls: {:.1} %\n\
             planned with a tracking budget of {:.3} m{} ({}), pairs planned ≥ {:.3} m\n",
            self.runs,
            self.scenario,
            self.fly_wall_s,
            self.jobs,
            self.plan_wall_s,
            100.0 * self.contract_rate,
            self.min_separation_m,
            100.0 * self.min_separation_rate,
            100.0 * self.raw_clearance_rate,
            100.0 * self.no_collision_rate,
            self.contact_distance_m,
            100.0 * self.inflated_clearance_rate,
            self.budget.kept_m,
            if self.budget.traded {
                format!(", traded down from {:.3} m", self.budget.asked_m)
            } else {
                String::new()
            },
            self.budget.source,
            self.budget.separation_m,
        );
        s.push_str(&format!(
            "{:<30} {:>8} {:>8} {:>8} {:>8}\n",
            "", "min", "p50", "p95", "max"
        ));
        let d = &self.distributions;
        s.push_str(&row("tracking error max (m)", &d.tracking_error_max_m));
        s.push_str(&row("min separation (m)", &d.min_separation_m));
        s.push_str(&row("min clearance, inflated (m)", &d.min_clearance_m));
        s.push_str(&row("min clearance, raw body (m)", &d.min_raw_clearance_m));
        s.push_str(&row("arrival (s)", &d.arrival_time_s));
        s.push_str(&format!(
            "monitor trips {} (in {} runs), holds {}; autopilot fail-safe holds {} (in {} runs), nodes ending held {}, outcomes {:?}",
            self.failsafes.monitor_trips,
            self.failsafes.runs_with_monitor_trip,
            self.failsafes.holds,
            self.failsafes.autopilot_holds,
            self.failsafes.runs_with_autopilot_hold,
            self.failsafes.nodes_holding,
            self.failsafes.outcomes
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles_skip_missing_values() {
        let d = Distribution::of((1..=100).map(f64::from).chain([f64::NAN]));
        assert_eq!(d.n, 100);
        assert_eq!((d.p50, d.p95, d.max), (Some(50.0), Some(95.0), Some(100.0)));
        assert_eq!(d.p5, Some(5.0));
        let e = Distribution::of([]);
        assert_eq!((e.n, e.p50), (0, None));
    }
}
