//! `sitl compare`: five methods on one scenario, flown by the same
//! simulated autopilots over the same network and scored by the same code.
//!
//! - `ours`: the full pipeline, [`crate::runner::run`] exactly as `sitl run`.
//! - `basic-milp`: the seed's basic MILP (`MilpOptions::basic`: arrival at
//!   the last waypoint, no d_safe) and then the rest of our pipeline.
//! - `vector-field`: the online potential-field controller of
//!   [`vector_field`], per drone at the setpoint rate ([`online`]).
//! - `dmpc`: the distributed MPC of [`dmpc`], a Clarabel QP per drone every
//!   0.2 s, predictions exchanged over the simulated network, every
//!   inflated obstacle a hard constraint.
//! - `dmpc-soft`: the same DMPC with the nearest obstacle only, softened by
//!   a penalised slack (the variant compared before issue 30, which can
//!   enter the inflation).
//!
//! The baselines follow the virtual leader of [`guide`]. Every method's
//! `flight.json` is written as `sitl run` writes it; the comparison row of
//! each ([`score::Scores`]) is computed from that file's flown samples
//! only, so it can be recomputed from the files. See docs/compare.md.

mod baseline_flight;
pub mod dmpc;
mod file;
pub mod guide;
pub mod html;
pub mod online;
mod output;
pub mod score;
pub mod vector_field;

use std::sync::Arc;

use ground::milp::MilpOptions;
use ground::scenario::Scenario;

use crate::flight::{self, FlightFile};
use crate::metrics;
use crate::net::NetworkConfig;
use crate::options::RunOptions;
use crate::plans;
use crate::result::Outcome;
use crate::runner;
pub use file::{
    CompareFile, Comparison, ComputeTime, GainsInfo, MethodRow, PaperRow, Winners, METHODS,
};
pub use output::{summary, write};

use dmpc::{Dmpc, DmpcGains};
use guide::Guide;
use online::{Controller, FlySettings};
use score::Scores;
use vector_field::{VectorField, VfGains};

/// How to compare.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    /// The network every method flies over.
    pub network: NetworkConfig,
    /// Setpoint rate, Hz (also the vector field's control rate).
    pub setpoint_hz: f64,
    /// The vector field's gains.
    pub vf: VfGains,
    /// The DMPC's weights.
    pub dmpc: DmpcGains,
    /// Print progress on stderr.
    pub verbose: bool,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions {
            network: NetworkConfig::default(),
            setpoint_hz: 20.0,
            vf: VfGains::default(),
            dmpc: DmpcGains::default(),
            verbose: false,
        }
    }
}

fn log(verbose: bool, s: &str) {
    if verbose {
        eprintln!("{s}");
    }
}

fn run_pipeline(
    method: &str,
    sc: &Scenario,
    milp: &MilpOptions,
    opts: &CompareOptions,
) -> Result<(MethodRow, Option<FlightFile>), (i32, String)> {
    let wall0 = std::time::Instant::now();
    let ground = match plans::plan_with(sc.clone(), milp) {
        Ok(g) => g,
        Err(e) if method != "ours" => {
            return Ok((
                MethodRow {
                    method: method.into(),
                    outcome: "planning_failed".into(),
                    message: e,
                    scores: None,
                    run: None,
                    compute: ComputeTime {
                        offline_s: wall0.elapsed().as_secs_f64(),
                        onboard_once_ms: None,
                        step_ms_mean: None,
                        step_ms_max: None,
                        steps: 0,
                    },
                    wall_s: wall0.elapsed().as_secs_f64(),
                },
                None,
            ))
        }
        Err(e) => return Err((3, e)),
    };
    let offline_s = ground.milp_s + ground.ga_s;
    let run_opts = RunOptions {
        network: opts.network.clone(),
        setpoint_hz: opts.setpoint_hz,
        verbose: false,
        ..RunOptions::default()
    };
    let result = runner::run(ground, &run_opts).map_err(|e| (5, e))?;
    let m = (result.outcome == Outcome::Flown).then(|| metrics::compute(&result));
    let f = flight::build(&result, "threads", m);
    let scores = (result.outcome == Outcome::Flown).then(|| score_flight(sc, &f));
    let qp = f.timing.qp_ms.iter().copied().fold(f64::NAN, f64::max);
    let row = MethodRow {
        method: method.into(),
        outcome: f.outcome.clone(),
        message: f.message.clone(),
        scores,
        run: Some(result.outcome.clone()),
        compute: ComputeTime {
            offline_s,
            onboard_once_ms: Some(qp),
            step_ms_mean: None,
            step_ms_max: None,
            steps: 0,
        },
        wall_s: wall0.elapsed().as_secs_f64(),
    };
    Ok((row, Some(f)))
}

/// The scores of a flight file, from its leader and flown samples only.
pub fn score_flight(sc: &Scenario, f: &FlightFile) -> Scores {
    score::score(sc, (&f.leader.t, &f.leader.p), &flown_of(f))
}

/// The flown samples of a flight file, as its readers see them.
pub fn flown_of(f: &FlightFile) -> Vec<flight::Flown> {
    f.drones.iter().map(|d| d.flown.clone()).collect()
}

/// Flies one online baseline (`vector-field` or `dmpc`) on `sc`: its row and
/// its flight.json content.
pub fn run_online(
    method: &str,
    sc: &Scenario,
    opts: &CompareOptions,
) -> Result<(MethodRow, Option<FlightFile>), String> {
    let wall0 = std::time::Instant::now();
    let k_count = sc.drones.slots.len();
    let min_s = sc.horizon.steps as f64 * sc.horizon.dt;
    let max_s = 2.0 * min_s + 10.0;
    let guide = Arc::new(Guide::new(sc, max_s + 5.0));
    let obstacles = Arc::new(sc.inflated_obstacles());
    let v0 = sc.leader.start_velocity;
    let starts: Vec<[f64; 3]> = sc
        .drones
        .slots
        .iter()
        .map(|&s| guide.slot(0.0, s).0)
        .collect();
    let (v_max, a_max) = (sc.limits.v_max, sc.limits.a_max);
    let controllers: Vec<Box<dyn Controller>> = (0..k_count)
        .map(|k| -> Box<dyn Controller> {
            let slot = sc.drones.slots[k];
            let start = (starts[k], v0);
            if method.starts_with("dmpc") {
                let gains = DmpcGains {
                    hard_obstacles: method == "dmpc",
                    ..opts.dmpc
                };
                Box::new(Dmpc::new(
                    k,
                    k_count,
                    slot,
                    guide.clone(),
                    gains,
                    obstacles.clone(),
                    (v_max, a_max, sc.drones.min_separation),
                    start,
                ))
            } else {
                Box::new(VectorField::new(
                    k,
                    k_count,
                    slot,
                    guide.clone(),
                    opts.vf,
                    obstacles.clone(),
                    (v_max, a_max),
                    start,
                ))
            }
        })
        .collect();
    let settings = FlySettings {
        network: &opts.network,
        setpoint_hz: opts.setpoint_hz,
        min_s,
        max_s,
    };
    let done = |runs: &[crate::fleet::DroneRun]| {
        let paths: Vec<(&[f64], &[[f64; 3]])> = runs
            .iter()
            .map(|r| (r.flown_t.as_slice(), r.flown_p.as_slice()))
            .collect();
        score::arrival(sc, &paths).is_some()
    };
    let run = online::fly(&settings, &starts, v0, controllers, done)?;
    let f = baseline_flight::online_flight(sc, method, &run, &guide, &opts.network);
    let scores = score_flight(sc, &f);
    let all: Vec<f64> = run.step_ms.iter().flatten().copied().collect();
    let row = MethodRow {
        method: method.into(),
        outcome: "flown".into(),
        message: f.message.clone(),
        scores: Some(scores),
        run: None,
        compute: ComputeTime {
            offline_s: 0.0,
            onboard_once_ms: None,
            step_ms_mean: (!all.is_empty()).then(|| all.iter().sum::<f64>() / all.len() as f64),
            step_ms_max: all.iter().copied().reduce(f64::max),
            steps: all.len(),
        },
        wall_s: wall0.elapsed().as_secs_f64(),
    };
    Ok((row, Some(f)))
}

/// Time budget of the basic MILP, s. It has no warm start and no d_safe
/// bound to prune with, and takes 3–5 s of CPU to prove its optimum on the
/// paper corridor: with the scenario's default budget (5 s of wall time) a
/// loaded machine stops it at whatever incumbent it has, and the row would
/// depend on the load. Its optimum is the baseline, so it gets the time.
pub const BASIC_MILP_TIME_LIMIT_S: f64 = 60.0;

/// `sc` with the basic MILP's budget ([`BASIC_MILP_TIME_LIMIT_S`], or the
/// scenario's own if longer).
fn basic_scenario(sc: &Scenario) -> Scenario {
    let mut b = sc.clone();
    b.milp.time_limit_s = b.milp.time_limit_s.max(BASIC_MILP_TIME_LIMIT_S);
    b
}

/// Flies every method on `sc`. Fails (with `sitl run`'s exit code) only
/// when our own pipeline cannot plan or run; a baseline that cannot plan
/// has its row say so.
pub fn compare(sc: &Scenario, opts: &CompareOptions) -> Result<Comparison, (i32, String)> {
    let mut rows = Vec::new();
    let mut flights = Vec::new();
    for method in METHODS {
        log(opts.verbose, &format!("compare: flying {method}"));
        let (row, f) = match method {
            "ours" => run_pipeline(method, sc, &MilpOptions::default(), opts)?,
            "basic-milp" => run_pipeline(
                method,
                &basic_scenario(sc),
                &MilpOptions {
                    basic: true,
                    ..MilpOptions::default()
                },
                opts,
            )?,
            _ => run_online(method, sc, opts).map_err(|e| (5, e))?,
        };
        log(
            opts.verbose,
            &format!("compare: {method} done in {:.2} s wall", row.wall_s),
        );
        rows.push(row);
        flights.push(f);
    }
    let (vf, d) = (opts.vf, opts.dmpc);
    let winners = Winners::of(&rows);
    let file = CompareFile {
        format: 1,
        scenario: sc.name.clone(),
        network: baseline_flight::network_info(&opts.network),
        setpoint_hz: opts.setpoint_hz,
        methods: rows,
        paper: PaperRow {
            vector_field: (metrics::SEED_VECTOR_FIELD_M2, 15.0),
            dmpc: (metrics::SEED_DMPC_M2, 24.0),
            ours: (metrics::SEED_FORMATION_ERROR_M2, metrics::SEED_ARRIVAL_S),
        },
        gains: GainsInfo {
            vector_field: [vf.k_f, vf.k_o, vf.r_s, vf.k_n, vf.r_n, vf.k_v],
            dmpc: [
                d.horizon as f64,
                d.step_s,
                d.w_track,
                d.w_terminal,
                d.w_vel,
                d.w_accel,
                d.w_jerk,
                d.obstacle_margin,
                d.slack_weight,
                d.hard_margin,
            ],
            guide_speed: guide::cruise_speed(sc),
        },
        winners,
    };
    Ok(Comparison { file, flights })
}
