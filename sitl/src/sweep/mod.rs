//! `sitl sweep`: one plan flown N times in seeded simulated worlds.
//!
//! The ground plans once (only the world varies); run i flies the same
//! plan through the real ground station and onboard nodes
//! ([`crate::runner::run`]) with the world's seed `seed + i`, on the
//! simulated clock. Runs go to `--jobs` worker threads (default: the
//! cores); each run's figures come from [`crate::metrics`], the code that
//! measures a single `sitl run`, and [`stats`] aggregates them. Writes
//! `sweep.json` and `sweep.html` ([`html`]).

pub mod html;
mod setup;
pub mod stats;

pub use setup::Sweep;

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use clap::Args;

use ground::scenario::Scenario;

use crate::net::NetworkConfig;
use crate::options::RunOptions;
use crate::plans;
use crate::runner;
use crate::sim::args::{finish, parse_model};
use crate::sim::{Fault, SimConfig};
use stats::{DrawnCrash, RunSummary, SweepReport};

/// `sitl sweep`'s command line.
#[derive(Args, Clone, Debug)]
pub struct SweepArgs {
    /// Scenario file (TOML; optional [network] and [sim] tables).
    pub scenario: PathBuf,
    /// Number of runs.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Output directory.
    #[arg(long, default_value = "out-sweep")]
    pub out: PathBuf,
    /// Mean wind, m/s.
    #[arg(long)]
    pub wind: Option<f64>,
    /// Peak of the random 1-cosine gusts on top of the mean, m/s.
    #[arg(long)]
    pub gust: Option<f64>,
    /// Position estimate noise, 1 σ, m.
    #[arg(long)]
    pub noise: Option<f64>,
    /// Seed of run 0's world (run i uses SEED + i).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Vehicle model (default px4; ideal makes every run the same).
    #[arg(long, default_value = "px4")]
    pub model: String,
    /// DRONE:T:DURATION — stall that drone's autopilot in every run (repeatable).
    #[arg(long, value_name = "DRONE:T:DURATION")]
    pub stall: Vec<String>,
    /// DRONE:T — silence that drone's radio in every run (repeatable).
    #[arg(long, value_name = "DRONE:T")]
    pub radio_loss: Vec<String>,
    /// DRONE:T — that drone's companion computer dies in every run
    /// (repeatable): radio and setpoints stop, its autopilot holds, then
    /// lands. `random`: in each run one drone's, at a time drawn with the
    /// drone from the run's seed (sweep.json's `per_run[i].crash`).
    #[arg(long, value_name = "DRONE:T|random")]
    pub crash: Vec<String>,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Print only the summary.
    #[arg(long)]
    pub quiet: bool,
}

impl SweepArgs {
    /// The world of every run: the scenario's `[sim]`, then the flags.
    pub fn world(&self, scenario: &Scenario) -> Result<SimConfig, String> {
        let mut c = SimConfig::from_table(scenario.sim.as_ref())?;
        c.model = parse_model(&self.model)?;
        if let Some(v) = self.wind {
            c.wind_m_s = v;
        }
        if let Some(v) = self.gust {
            c.gust_m_s = v;
        }
        if let Some(v) = self.noise {
            c.noise_m = v;
        }
        for s in &self.stall {
            c.faults.0.push(Fault::parse_stall(s)?);
        }
        for s in &self.radio_loss {
            c.faults.0.push(Fault::parse_radio_loss(s)?);
        }
        for s in self.crash.iter().filter(|s| *s != RANDOM) {
            c.faults.0.push(Fault::parse_crash(s)?);
        }
        finish(c, scenario.drones.slots.len())
    }

    /// Loads, checks and plans (exit 2 for bad input, 3 for a failed plan).
    pub fn prepare(&self) -> Result<Sweep, (i32, String)> {
        let scenario = Scenario::load(&self.scenario).map_err(|e| (2, e.to_string()))?;
        let network = NetworkConfig::from_table(scenario.network.as_ref())
            .and_then(|c| c.validate(scenario.drones.slots.len()).map(|()| c))
            .map_err(|e| (2, e))?;
        let sim = self.world(&scenario).map_err(|e| (2, e))?;
        if !(1..=100_000).contains(&self.runs) {
            return Err((2, format!("--runs {}: must be in [1, 100000]", self.runs)));
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let jobs = self.jobs.unwrap_or(cores);
        if !(1..=256).contains(&jobs) {
            return Err((2, format!("--jobs {jobs}: must be in [1, 256]")));
        }
        let ground = plans::plan_for(scenario, sim.model).map_err(|e| (3, e))?;
        sim.faults
            .validate_times(ground.flight_s())
            .map_err(|e| (2, e))?;
        let opts = RunOptions {
            network,
            sim,
            verbose: false,
            ..RunOptions::default()
        };
        Ok(Sweep {
            ground,
            opts,
            runs: self.runs,
            seed: self.seed,
            jobs,
            random_crash: self.crash.iter().any(|s| s == RANDOM),
        })
    }
}

impl Sweep {
    /// Flies every run; the summaries in run order.
    pub fn fly(&self, mut progress: impl FnMut(usize, &RunSummary) + Send) -> Vec<RunSummary> {
        let next = AtomicUsize::new(0);
        let done: Mutex<Vec<Option<RunSummary>>> = Mutex::new(vec![None; self.runs]);
        let progress = Mutex::new(&mut progress);
        std::thread::scope(|s| {
            for _ in 0..self.jobs.min(self.runs) {
                s.spawn(|| loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= self.runs {
                        return;
                    }
                    let summary = self.fly_one(i);
                    if let Ok(mut p) = progress.lock() {
                        (*p)(i, &summary);
                    }
                    if let Ok(mut d) = done.lock() {
                        d[i] = Some(summary);
                    }
                });
            }
        });
        done.into_inner()
            .unwrap_or_default()
            .into_iter()
            .enumerate()
            .map(|(i, s)| {
                s.unwrap_or_else(|| RunSummary::failed(i, self.seed + i as u64, "run lost"))
            })
            .collect()
    }

    /// Run `i`: the plan in world `seed + i`.
    pub fn fly_one(&self, i: usize) -> RunSummary {
        let seed = self.seed.wrapping_add(i as u64);
        let mut opts = self.opts.clone();
        opts.sim.seed = seed;
        let crash = self
            .random_crash
            .then(|| random_crash(seed, self.ground.drone_plans.len(), self.ground.flight_s()));
        if let Some(c) = crash {
            opts.sim.faults.0.push(Fault::Crash {
                drone: c.drone,
                t: c.t,
            });
        }
        let mut summary = match runner::run(self.ground.clone(), &opts) {
            Ok(result) => RunSummary::of(i, seed, &result),
            Err(e) => RunSummary::failed(i, seed, &e),
        };
        summary.crash = crash;
        summary
    }
}

/// The `--crash` value that draws a crash per run.
const RANDOM: &str = "random";

/// The crash of a run of `--crash random`: a drone of `drones` and a time
/// in the middle 90 % of the `flight_s` s trajectory, both from the run's
/// seed (its own stream, so the world's draws do not move).
pub fn random_crash(seed: u64, drones: usize, flight_s: f64) -> DrawnCrash {
    let mut rng = ground::rng::SplitMix64::new(seed ^ 0xC4A5_11ED_D20E_0001);
    let drone = rng.below(drones.max(1) as u64) as usize;
    let t = rng.range(0.05 * flight_s, 0.95 * flight_s);
    DrawnCrash { drone, t }
}

/// `sitl sweep`: exit 0 when it ran (the rates are the result), 2 for bad
/// input, 3 when the plan fails, 5 when the outputs cannot be written.
pub fn run(args: &SweepArgs) -> Result<i32, (i32, String)> {
    let wall0 = Instant::now();
    let sweep = args.prepare()?;
    let plan_s = wall0.elapsed().as_secs_f64();
    let quiet = args.quiet;
    let fly0 = Instant::now();
    let runs = sweep.fly(|i, s| {
        if !quiet {
            eprintln!(
                "run {i:>4} seed {:>6}: {} tracking max {:.3} m, min separation {:.3} m, min clearance {:.3} m",
                s.seed,
                if s.kept_contract { "ok  " } else { "FAIL" },
                s.tracking_error_max_m,
                s.min_separation_m,
                s.min_clearance_m
            )
        }
    });
    let fly_s = fly0.elapsed().as_secs_f64();
    let report = SweepReport::new(&sweep, runs, plan_s, fly_s);
    let json = serde_json::to_string_pretty(&report).map_err(|e| (5, e.to_string()))?;
    let files = vec![("sweep.json", json), ("sweep.html", html::render(&report))];
    let written =
        ground::pipeline::write_outputs(&args.out, &files).map_err(|e| (5, e.to_string()))?;
    println!("{}", report.summary());
    for w in written {
        println!("wrote {}", w.display());
    }
    Ok(0)
}
