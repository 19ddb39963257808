//! `sitl compare`: four methods on one scenario, flown by the same
//! simulated autopilots over the same network and scored by the same code.
//!
//! - `ours`: the full pipeline, [`crate::runner::run`] exactly as `sitl run`.
//! - `basic-milp`: the seed's basic MILP (`MilpOptions::basic`: arrival at
//!   the last waypoint, no d_safe) and then the rest of our pipeline.
//! - `vector-field`: the online potential-field controller of
//!   [`vector_field`], per drone at the setpoint rate ([`online`]).
//! - `dmpc`: the distributed MPC of [`dmpc`], a Clarabel QP per drone every
//!   0.2 s, predictions exchanged over the simulated network.
//!
//! The baselines follow the virtual leader of [`guide`]. Every method's
//! `flight.json` is written as `sitl run` writes it; the comparison row of
//! each ([`score::Scores`]) is computed from that file's flown samples
//! only, so it can be recomputed from the files. See docs/compare.md.

pub mod dmpc;
pub mod guide;
pub mod html;
pub mod online;
pub mod score;
pub mod vector_field;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ground::milp::MilpOptions;
use ground::scenario::Scenario;
use serde::Serialize;

use crate::flight::{self, FlightFile};
use crate::metrics::{self, Metrics, SeedFigures};
use crate::net::NetworkConfig;
use crate::plans;
use crate::runner::{self, Outcome, RunOptions};
use dmpc::{Dmpc, DmpcGains};
use guide::Guide;
use online::{Controller, FlySettings, OnlineRun};
use score::Scores;
use vector_field::{VectorField, VfGains};

/// The methods, in the table's order.
pub const METHODS: [&str; 4] = ["ours", "basic-milp", "vector-field", "dmpc"];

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

/// Compute time of one method.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ComputeTime {
    /// Planning before the flight (the ground's MILP and formation search), s;
    /// 0 for an online method.
    pub offline_s: f64,
    /// The onboard QP every drone solves once before the flight, largest
    /// over the drones, ms (null for an online method).
    pub onboard_once_ms: Option<f64>,
    /// Per control step per drone: mean over every drone's computing steps, ms
    /// (null for ours: the node samples its agreed trajectory).
    pub step_ms_mean: Option<f64>,
    /// The same, largest, ms.
    pub step_ms_max: Option<f64>,
    /// Computing steps timed, all drones.
    pub steps: usize,
}

/// One method's row.
#[derive(Debug, Clone, Serialize)]
pub struct MethodRow {
    /// `ours`, `basic-milp`, `vector-field` or `dmpc`.
    pub method: String,
    /// `flown`, or why it did not fly (`planning_failed`, the run's outcome).
    pub outcome: String,
    /// One line.
    pub message: String,
    /// The figures (null if nobody flew).
    pub scores: Option<Scores>,
    /// Compute time.
    pub compute: ComputeTime,
    /// Wall time of the method's run, s.
    pub wall_s: f64,
}

/// compare.json.
#[derive(Debug, Clone, Serialize)]
pub struct CompareFile {
    /// Format version.
    pub format: u32,
    /// Scenario name.
    pub scenario: String,
    /// The network every method flew over.
    pub network: flight::NetworkInfo,
    /// Setpoint rate, Hz.
    pub setpoint_hz: f64,
    /// The rows, in [`METHODS`] order.
    pub methods: Vec<MethodRow>,
    /// The paper's figures (its own corridor, not this scenario).
    pub paper: PaperRow,
    /// The baselines' gains.
    pub gains: GainsInfo,
}

/// The paper's table.
#[derive(Debug, Clone, Serialize)]
pub struct PaperRow {
    /// Vector field, m² and s.
    pub vector_field: (f64, f64),
    /// Distributed MPC, m² and s.
    pub dmpc: (f64, f64),
    /// Its method, m² and s.
    pub ours: (f64, f64),
}

/// The gains the baselines flew with.
#[derive(Debug, Clone, Serialize)]
pub struct GainsInfo {
    /// Vector field: k_f, k_o, r_s, k_n, r_n, k_v.
    pub vector_field: [f64; 6],
    /// DMPC: horizon, step, w_track, w_terminal, w_vel, w_accel, w_jerk, obstacle margin, slack weight.
    pub dmpc: [f64; 9],
    /// The leader guide's cruise speed, m/s.
    pub guide_speed: f64,
}

/// Everything a comparison produced.
pub struct Comparison {
    /// compare.json.
    pub file: CompareFile,
    /// Every method's flight.json content, in [`METHODS`] order (none for a
    /// method whose planning failed).
    pub flights: Vec<Option<FlightFile>>,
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
            if method == "dmpc" {
                Box::new(Dmpc::new(
                    k,
                    k_count,
                    slot,
                    guide.clone(),
                    opts.dmpc,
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
    let done = |runs: &[runner::DroneRun]| {
        let paths: Vec<(&[f64], &[[f64; 3]])> = runs
            .iter()
            .map(|r| (r.flown_t.as_slice(), r.flown_p.as_slice()))
            .collect();
        score::arrival(sc, &paths).is_some()
    };
    let run = online::fly(&settings, &starts, v0, controllers, done)?;
    let f = online_flight(sc, method, &run, &guide, &opts.network);
    let scores = score_flight(sc, &f);
    let all: Vec<f64> = run.step_ms.iter().flatten().copied().collect();
    let row = MethodRow {
        method: method.into(),
        outcome: "flown".into(),
        message: f.message.clone(),
        scores: Some(scores),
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

fn rect(r: &ground::geometry::Rect) -> [f64; 4] {
    [r.x_min, r.y_min, r.x_max, r.y_max]
}

/// The flight.json of an online baseline: what applies to a method without
/// a plan, a negotiation or an uplink is empty or null.
fn online_flight(
    sc: &Scenario,
    method: &str,
    run: &OnlineRun,
    guide: &Guide,
    net: &NetworkConfig,
) -> FlightFile {
    let (lt, lp) = guide.samples(sc.horizon.dt, run.flown_s);
    let flown: Vec<flight::Flown> = run
        .drones
        .iter()
        .map(|d| flight::Flown {
            t: d.flown_t.clone(),
            p: d.flown_p.clone(),
            v: d.flown_v.clone(),
            a: d.flown_a.clone(),
        })
        .collect();
    let s = score::score(sc, (&lt, &lp), &flown);
    let nan = f64::NAN;
    let metrics = Metrics {
        formation_error_m2: s.formation_error_m2,
        formation_error_agreed_m2: nan,
        formation_error_samples: s.formation_error_samples,
        arrival_time_s: s.arrival_s.unwrap_or(nan),
        arrival_time_nominal_s: nan,
        min_obstacle_clearance_m: s.min_clearance_inflated_m,
        min_raw_obstacle_clearance_m: s.min_clearance_raw_m,
        min_obstacle_clearance_per_drone_m: metrics::flown_figures(
            sc,
            &flown
                .iter()
                .map(|f| metrics::FlownPath {
                    t: &f.t,
                    p: &f.p,
                    v: &f.v,
                    a: &f.a,
                })
                .collect::<Vec<_>>(),
            0.0,
            sc.horizon.dt,
            0.0,
        )
        .min_obstacle_clearance_per_drone_m,
        min_inter_drone_m: s.min_inter_drone_m,
        contact_distance_m: 2.0 * sc.drones.radius,
        collisions: s.collisions,
        max_speed: s.max_speed,
        max_accel: s.max_accel,
        agreed_max_speed: nan,
        agreed_max_accel: nan,
        v_max: sc.limits.v_max,
        a_max: sc.limits.a_max,
        tracking_error_max_m: nan,
        tracking_error_rms_m: nan,
        tracking_error_max_per_drone_m: Vec::new(),
        seed: SeedFigures {
            formation_error_m2: metrics::SEED_FORMATION_ERROR_M2,
            vector_field_m2: metrics::SEED_VECTOR_FIELD_M2,
            distributed_mpc_m2: metrics::SEED_DMPC_M2,
            arrival_time_s: metrics::SEED_ARRIVAL_S,
        },
    };
    FlightFile {
        format: 1,
        scenario: sc.name.clone(),
        mode: format!("online:{method}"),
        outcome: "flown".into(),
        message: format!(
            "{method}: {:.2} s flown by {} drones, online controller at the setpoint rate (no plan, no negotiation)",
            run.flown_s,
            run.drones.len()
        ),
        network: network_info(net),
        dt: sc.horizon.dt,
        launch_s: Some(0.0),
        intervals: Vec::new(),
        times: Vec::new(),
        leader: flight::LeaderInfo {
            t: lt.clone(),
            p: lp.clone(),
            arrival_step: 0,
            d_safe: nan,
            corridor_radius: Vec::new(),
        },
        obstacles: sc
            .obstacles
            .iter()
            .map(|o| flight::ObstacleInfo {
                raw: rect(&o.raw()),
                inflated: rect(&o.inflated(sc.drones.radius)),
            })
            .collect(),
        formation: flight::FormationInfo {
            slots: sc.drones.slots.clone(),
            narrowest: Vec::new(),
            d_i_safe: Vec::new(),
            radius: sc.drones.radius,
            min_separation: sc.drones.min_separation,
            v_max: sc.limits.v_max,
            a_max: sc.limits.a_max,
        },
        drones: run
            .drones
            .iter()
            .zip(flown)
            .enumerate()
            .map(|(k, (d, fl))| flight::DroneInfo {
                id: k,
                sysid: (k + 1) as u8,
                state: "Online".into(),
                start: d.start,
                launch_s: Some(0.0),
                t: Vec::new(),
                p: Vec::new(),
                intervals: Vec::new(),
                flown: fl,
                qp: None,
                negotiation: None,
                autopilot: flight::AutopilotInfo {
                    setpoints: d.autopilot.setpoints,
                    heartbeats: d.autopilot.heartbeats,
                    ignored: d.autopilot.ignored,
                    failsafes: d.autopilot.failsafes,
                },
            })
            .collect(),
        metrics: Some(metrics),
        negotiation: None,
        uplink: None,
        network_stats: flight::NetStatsInfo {
            sent: run.net.sent,
            lost: run.net.lost,
            duplicated: run.net.duplicated,
            reordered: run.net.reordered,
            delivered: run.net.delivered,
        },
        timing: flight::TimingInfo {
            milp_s: nan,
            ga_s: nan,
            qp_ms: Vec::new(),
            negotiation_ms: nan,
            wall_s: run.wall_s,
        },
        phases: vec![flight::PhaseInfo {
            name: "flight".into(),
            sim_s: run.flown_s,
            wall_s: run.wall_s,
        }],
    }
}

fn network_info(net: &NetworkConfig) -> flight::NetworkInfo {
    flight::NetworkInfo {
        seed: net.seed,
        loss: net.loss,
        delay_ms: net.delay_ms,
        jitter_ms: net.jitter_ms,
        duplicate: net.duplicate,
        reorder: net.reorder,
        topology: net.topology.to_string(),
        cut_off: net.cut_off.clone(),
    }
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
                sc,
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
    let file = CompareFile {
        format: 1,
        scenario: sc.name.clone(),
        network: network_info(&opts.network),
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
            ],
            guide_speed: guide::cruise_speed(sc),
        },
    };
    Ok(Comparison { file, flights })
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "—".into(),
    }
}

/// The table on stdout.
pub fn summary(c: &CompareFile) -> String {
    let mut s = format!(
        "{:<13} {:>9} {:>8} {:>7} {:>9} {:>9} {:>4} {:>9} {:>4} {:>7} {:>7} {:>9} {:>9}\n",
        "method",
        "form.err",
        "arrival",
        "leader",
        "clear.inf",
        "clear.raw",
        "pen",
        "min.pair",
        "col",
        "v.max",
        "a.max",
        "offline",
        "step ms"
    );
    s.push_str(&format!(
        "{:<13} {:>9} {:>8} {:>7} {:>9} {:>9} {:>4} {:>9} {:>4} {:>7} {:>7} {:>9} {:>9}\n",
        "", "m²", "s", "s", "m", "m", "", "m", "", "m/s", "m/s²", "s", "mean/max"
    ));
    for r in &c.methods {
        let Some(sc) = &r.scores else {
            s.push_str(&format!("{:<13} did not fly: {}\n", r.method, r.outcome));
            continue;
        };
        let step = match (r.compute.step_ms_mean, r.compute.step_ms_max) {
            (Some(a), Some(b)) => format!("{a:.2}/{b:.2}"),
            _ => "—".into(),
        };
        s.push_str(&format!(
            "{:<13} {:>9.3} {:>8} {:>7} {:>9.3} {:>9.3} {:>4} {:>9.3} {:>4} {:>7.3} {:>7.3} {:>9.3} {:>9}\n",
            r.method,
            sc.formation_error_m2,
            fmt(sc.arrival_s, 2),
            fmt(sc.leader_arrival_s, 2),
            sc.min_clearance_inflated_m,
            sc.min_clearance_raw_m,
            sc.penetrations,
            sc.min_inter_drone_m,
            sc.collisions,
            sc.max_speed,
            sc.max_accel,
            r.compute.offline_s,
            step,
        ));
    }
    let p = &c.paper;
    s.push_str(&format!(
        "paper (its corridor): vector field {:.3} m² ~{:.0} s · distributed MPC {:.3} m² {:.1} s · its method {:.3} m² {:.1} s\n",
        p.vector_field.0, p.vector_field.1, p.dmpc.0, p.dmpc.1, p.ours.0, p.ours.1
    ));
    s
}

/// Writes compare.json, compare.html and `<method>/flight.json` into `out`:
/// staged in a sibling temporary directory and renamed into place, so a
/// failure leaves nothing half-written.
pub fn write(out: &Path, c: &Comparison) -> Result<Vec<PathBuf>, String> {
    let mut files: Vec<(String, String)> = Vec::new();
    files.push((
        "compare.json".into(),
        serde_json::to_string_pretty(&c.file).map_err(|e| e.to_string())?,
    ));
    for (m, f) in METHODS.iter().zip(&c.flights) {
        if let Some(f) = f {
            files.push((
                format!("{m}/flight.json"),
                serde_json::to_string(f).map_err(|e| e.to_string())?,
            ));
        }
    }
    files.push(("compare.html".into(), html::render(&c.file, &c.flights)));
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "out".into());
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let io = |e: std::io::Error, p: &Path| format!("{}: {e}", p.display());
    std::fs::create_dir_all(&parent).map_err(|e| io(e, &parent))?;
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    let stage = || -> Result<(), String> {
        for (rel, content) in &files {
            let p = tmp.join(rel);
            if let Some(d) = p.parent() {
                std::fs::create_dir_all(d).map_err(|e| io(e, d))?;
            }
            std::fs::write(&p, content).map_err(|e| io(e, &p))?;
        }
        Ok(())
    };
    if let Err(e) = stage() {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let result = if out.exists() {
        // Replace what a previous comparison wrote, entry by entry.
        (|| -> Result<(), String> {
            for entry in std::fs::read_dir(&tmp).map_err(|e| io(e, &tmp))? {
                let entry = entry.map_err(|e| io(e, &tmp))?;
                let dest = out.join(entry.file_name());
                if dest.is_dir() {
                    std::fs::remove_dir_all(&dest).map_err(|e| io(e, &dest))?;
                }
                std::fs::rename(entry.path(), &dest).map_err(|e| io(e, &dest))?;
            }
            Ok(())
        })()
    } else {
        std::fs::rename(&tmp, out).map_err(|e| io(e, out))
    };
    let _ = std::fs::remove_dir_all(&tmp);
    result?;
    Ok(files.iter().map(|(rel, _)| out.join(rel)).collect())
}
