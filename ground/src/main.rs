//! `ground`: the ground station's command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Prints a line to stdout; a closed pipe (`ground plan … | head`) is not an
/// error worth a panic.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

use ground::milp::MilpOptions;
use ground::pipeline::{plan_file, write_outputs, PlanError};
use ground::uplink::Target;

#[derive(Parser)]
#[command(
    name = "ground",
    version,
    about = "Ground station of the swarm corridor planner"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan the virtual leader, the corridor and the formation; write plan.json and plan.svg.
    Plan {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// The seed's basic MILP: no d_safe term, arrival at the last waypoint.
        #[arg(long)]
        basic: bool,
        /// Also write the MILP exactly as solved (MPS, or LP by extension).
        #[arg(long, value_name = "FILE.mps")]
        write_model: Option<PathBuf>,
        /// Print HiGHS's own log.
        #[arg(long)]
        solver_log: bool,
        /// Pass an extra option to HiGHS (repeatable), for experiments.
        #[arg(long, value_name = "NAME=VALUE", value_parser = parse_highs_option)]
        highs_option: Vec<(String, String)>,
        /// Print one line per window of a long horizon on stderr.
        #[arg(long)]
        window_log: bool,
        /// Keep waypoints clear with the paper's encoding, binaries per
        /// obstacle side, instead of free-space cells (same optimum, slower).
        #[arg(long)]
        sides: bool,
        /// How to choose the formation at the narrowest point (overrides
        /// the scenario's `[formation] method`).
        #[arg(long, value_enum)]
        formation: Option<FormationArg>,
        /// Which drones the plan is for: their capacity (embedded 16 drones
        /// × 64 waypoints, host 64 × 512) must hold it, or exit 2.
        #[arg(long, value_enum, default_value_t = Target::Host)]
        target: Target,
    },
    /// Fly real drones: plan (or take --plan), uplink, wait for every
    /// confirmation and the negotiation, launch, watch, and abort on Ctrl-C.
    Fly {
        /// Scenario file (TOML); `[network]` and `[sim]` are ignored.
        scenario: PathBuf,
        /// Fly this plan.json (from `ground plan` on the same scenario)
        /// instead of planning.
        #[arg(long, value_name = "plan.json")]
        plan: Option<PathBuf>,
        /// udp:HOST:PORT once per drone in formation order (or once for
        /// all), or serial:PATH:BAUD for a telemetry radio.
        #[arg(long = "link", required = true, value_name = "LINK")]
        links: Vec<ground::fly::LinkSpec>,
        /// Local address of the UDP socket.
        #[arg(long, default_value = "0.0.0.0:0")]
        bind: String,
        /// Signing key file: 32 raw bytes or 64 hex digits (the drones').
        #[arg(long, required_unless_present = "unsigned")]
        key: Option<PathBuf>,
        /// Run without signing (test benches only).
        #[arg(long, conflicts_with = "key")]
        unsigned: bool,
        /// Launch as soon as every drone is Ready, without asking.
        #[arg(long)]
        launch: bool,
        /// Abort and exit 11 if the flight has not finished by then.
        #[arg(long, value_name = "S")]
        max_runtime_s: Option<f64>,
        /// Rewrite this JSON file at every event: each drone's state,
        /// commit and last heard time.
        #[arg(long, value_name = "FILE")]
        report: Option<PathBuf>,
        /// Keep the last plan id here, so a restarted ground's plans still
        /// supersede (default: the clock alone orders them).
        #[arg(long, value_name = "FILE")]
        plan_ids: Option<PathBuf>,
        /// Seconds the drones have to confirm their plans.
        #[arg(long, default_value_t = 10.0)]
        uplink_timeout_s: f64,
        /// A drone not heard for this long in flight is declared lost: the
        /// others fly on, and once they have finished `ground fly` exits 13
        /// naming it.
        #[arg(long, value_name = "S", default_value_t = ground::station::SILENCE_S)]
        lost_after_s: f64,
        /// Which drones fly: their capacity (embedded 16 drones × 64
        /// waypoints, host 64 × 512) must hold the plan, or exit 2 before
        /// anything is uplinked.
        #[arg(long, value_enum, default_value_t = Target::Host)]
        target: Target,
    },
    /// Time the formation stage (assignment, schedule, separation check)
    /// for 8 to 64 drones in four layouts; a Markdown table.
    BenchFormation {
        /// Timed runs per row (the median is reported).
        #[arg(long, default_value_t = 5)]
        runs: usize,
    },
    /// Reproduce the seed's GA table (time and configuration error per row) and 32 drones.
    BenchGa,
    /// Time the MILP on generated pillar fields (the reference scenario's
    /// limits, its walls replaced by 1 m pillars): one JSON line per field.
    BenchPillars {
        /// Pillar counts, comma-separated.
        #[arg(long, value_delimiter = ',', default_values_t = [8, 12, 20])]
        pillars: Vec<usize>,
        /// Seeds per count (1..=N).
        #[arg(long, default_value_t = 5)]
        seeds: u64,
        /// Add a pillar 3 m before the goal, which leaves no trajectory.
        #[arg(long)]
        blocker: bool,
        /// Also write each field's scenario file into this folder.
        #[arg(long, value_name = "DIR")]
        write: Option<PathBuf>,
        /// Skip the slices of d_safe's range proven empty before the search
        /// (docs/method.md, item 5f), to measure what they bring.
        #[arg(long)]
        no_ceiling: bool,
    },
    /// Time the MILP on generated long corridors (the reference scenario's
    /// limits, narrow sections every 25 m): one JSON line per corridor and
    /// a median per length.
    BenchLong {
        /// Horizon lengths (waypoints), comma-separated.
        #[arg(long, value_delimiter = ',', default_values_t = [120, 250])]
        steps: Vec<usize>,
        /// Seeds per length (0 is the layout of scenarios/long-corridor-*.toml).
        #[arg(long, value_delimiter = ',', default_values_t = [0, 1, 2, 3, 4])]
        seeds: Vec<u64>,
        /// Waypoints per window (sets `milp.window`; the horizon or more
        /// solves the monolithic model).
        #[arg(long)]
        window: Option<usize>,
        /// Wall-clock budget of each solve (sets `milp.time_limit_s`).
        #[arg(long)]
        time_limit_s: Option<f64>,
        /// Also write each corridor's scenario file into this folder.
        #[arg(long, value_name = "DIR")]
        write: Option<PathBuf>,
    },
    /// Time the MILP on a scenario: repeated solves, one JSON line per run and a summary.
    Bench {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Number of solves.
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Formulation to time (all give the same optimum).
        #[arg(long, value_enum, default_value_t = Variant::Default)]
        variant: Variant,
    },
}

/// `--highs-option NAME=VALUE`.
fn parse_highs_option(text: &str) -> Result<(String, String), String> {
    match text.split_once('=') {
        Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
        _ => Err(format!("{text:?} is not NAME=VALUE")),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Plan {
            scenario,
            out,
            basic,
            write_model,
            solver_log,
            highs_option,
            window_log,
            sides,
            formation,
            target,
        } => run_plan(
            &scenario,
            &out,
            target,
            MilpOptions {
                basic,
                write_model,
                solver_log,
                sides,
                highs_options: highs_option,
                window_log,
                ..MilpOptions::default()
            },
            formation.map(FormationArg::method),
        ),
        Command::Fly {
            scenario,
            plan,
            links,
            bind,
            key,
            unsigned: _,
            launch,
            max_runtime_s,
            report,
            plan_ids,
            uplink_timeout_s,
            lost_after_s,
            target,
        } => {
            return run_fly(FlyArgs {
                target,
                scenario,
                plan,
                links,
                bind,
                key,
                launch,
                max_runtime_s,
                report,
                plan_ids,
                uplink_timeout_s,
                lost_after_s,
            })
        }
        Command::BenchFormation { runs } => {
            let rows = ground::formation::bench_formation::table(runs);
            say!(
                "{}",
                ground::formation::bench_formation::render(&rows).trim_end()
            );
            Ok(())
        }
        Command::Bench {
            scenario,
            runs,
            variant,
        } => run_bench(&scenario, runs, variant),
        Command::BenchPillars {
            pillars,
            seeds,
            blocker,
            write,
            no_ceiling,
        } => run_bench_pillars(
            &pillars,
            seeds,
            blocker,
            write.as_deref(),
            &MilpOptions {
                ceiling: !no_ceiling,
                ..MilpOptions::default()
            },
        ),
        Command::BenchLong {
            steps,
            seeds,
            window,
            time_limit_s,
            write,
        } => run_bench_long(&steps, &seeds, window, time_limit_s, write.as_deref()),
        Command::BenchGa => {
            let rows = ground::formation::bench::ga_table();
            say!("{}", ground::formation::bench::render(&rows).trim_end());
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// `--formation` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FormationArg {
    /// Lattice targets and an optimal assignment (the default).
    Assignment,
    /// The paper's genetic search.
    Ga,
}

impl FormationArg {
    fn method(self) -> ground::formation::Method {
        match self {
            Self::Assignment => ground::formation::Method::Assignment,
            Self::Ga => ground::formation::Method::Ga,
        }
    }
}

fn run_plan(
    scenario: &std::path::Path,
    out: &std::path::Path,
    target: Target,
    options: MilpOptions,
    formation: Option<ground::formation::Method>,
) -> Result<(), PlanError> {
    let mut loaded = ground::scenario::Scenario::load(scenario).map_err(PlanError::Scenario)?;
    if let Some(method) = formation {
        loaded.formation.method = method;
    }
    ground::pipeline::check_target(&loaded, target)?;
    let planned = ground::pipeline::plan(loaded, &options)?;
    say!("{}", planned.summary());
    if planned.report.status == ground::milp::MilpStatus::TimeLimit {
        eprintln!(
            "warning: HiGHS reached milp.time_limit_s; continuing with the best trajectory found, \
             relative gap {:.3e} (not proven optimal)",
            planned.report.mip_gap
        );
    }
    if planned.report.status == ground::milp::MilpStatus::WindowsOptimal {
        eprintln!(
            "note: solved in {} overlapping windows, each optimal within milp.mip_rel_gap; the \
             stitched trajectory is verified, not proven optimal over the whole horizon",
            planned.report.windows
        );
    }
    let written = write_outputs(out, &planned.output_files()?)?;
    for w in written {
        say!("wrote         {}", w.display());
    }
    Ok(())
}

/// MILP variants `ground bench` can time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Variant {
    /// Free-space cells, bounds tightened from the incumbent (what `plan` runs).
    Default,
    /// Per-obstacle side binaries, bounds tightened from the incumbent.
    Sides,
    /// Free-space cells, feasibility bounds only.
    NoCutoff,
    /// Per-obstacle sides, feasibility bounds only.
    SidesNoCutoff,
    /// The default without the slices of d_safe's range proven empty
    /// before the search (docs/method.md, item 5f).
    NoCeiling,
}

fn run_bench_pillars(
    counts: &[usize],
    seeds: u64,
    blocker: bool,
    write: Option<&std::path::Path>,
    options: &MilpOptions,
) -> Result<(), PlanError> {
    for &count in counts {
        let mut summary = BenchSummary::default();
        for seed in 1..=seeds {
            let (text, scenario) =
                ground::pillars::pillar_field(count, seed, blocker).map_err(PlanError::Scenario)?;
            let line = serde_json::json!({ "pillars": count, "seed": seed, "blocker": blocker });
            summary.add(bench_generated(
                line, "outcome", &text, &scenario, write, options,
            )?);
        }
        summary.say(&format!("{count} pillars"), "fields");
    }
    Ok(())
}

fn run_bench_long(
    lengths: &[usize],
    seeds: &[u64],
    window: Option<usize>,
    time_limit_s: Option<f64>,
    write: Option<&std::path::Path>,
) -> Result<(), PlanError> {
    for &steps in lengths {
        let mut summary = BenchSummary::default();
        for &seed in seeds {
            let (text, mut scenario) =
                ground::long_corridor::long_corridor(steps, seed).map_err(PlanError::Scenario)?;
            if window.is_some() {
                scenario.milp.window = window;
            }
            if let Some(t) = time_limit_s {
                scenario.milp.time_limit_s = t;
            }
            let line = serde_json::json!({ "steps": steps, "seed": seed });
            summary.add(bench_generated(
                line,
                "status",
                &text,
                &scenario,
                write,
                &MilpOptions::default(),
            )?);
        }
        summary.say(&format!("{steps} waypoints"), "corridors");
    }
    Ok(())
}

/// One generated scenario's wall time, outcome, and time to its first
/// trajectory ([`ground::milp::MilpReport::first_s`]).
struct BenchOutcome {
    total: f64,
    outcome: String,
    first_s: Option<f64>,
}

/// Times and outcomes of one group of generated scenarios.
#[derive(Default)]
struct BenchSummary {
    times: Vec<f64>,
    firsts: Vec<f64>,
    outcomes: std::collections::BTreeMap<String, usize>,
}

impl BenchSummary {
    fn add(&mut self, o: BenchOutcome) {
        self.times.push(o.total);
        self.firsts.extend(o.first_s);
        *self.outcomes.entry(o.outcome).or_default() += 1;
    }

    fn say(&mut self, what: &str, items: &str) {
        self.times.sort_by(f64::total_cmp);
        let first = match self.firsts.iter().copied().reduce(f64::max) {
            Some(t) => format!(
                "; first trajectory before HiGHS on {} within {t:.3} s",
                self.firsts.len()
            ),
            None => String::new(),
        };
        let n = self.times.len();
        // Proven: optimal, or no trajectory at all (a blocker).
        let proven: usize = ["optimal", "infeasible"]
            .iter()
            .filter_map(|k| self.outcomes.get(*k))
            .sum();
        say!(
            "{what}: median {:.3} s, p90 {:.3} s, max {:.3} s over {n} {items}; proven {:.0} %; \
             {:?}{first}",
            self.times[n / 2],
            self.times[(n * 9).div_ceil(10).max(1) - 1],
            self.times[n - 1],
            100.0 * proven as f64 / n as f64,
            self.outcomes
        );
    }
}

/// Solves one generated scenario (written to `write` first if given) and
/// prints `line` with the solve's figures, the verified outcome under
/// `outcome_key`: (wall time, outcome).
fn bench_generated(
    mut line: serde_json::Value,
    outcome_key: &str,
    text: &str,
    scenario: &ground::scenario::Scenario,
    write: Option<&std::path::Path>,
    options: &MilpOptions,
) -> Result<BenchOutcome, PlanError> {
    if let Some(dir) = write {
        let path = dir.join(format!("{}.toml", scenario.name));
        std::fs::create_dir_all(dir)
            .and_then(|()| std::fs::write(&path, text))
            .map_err(|e| PlanError::Output(format!("{}: {e}", path.display())))?;
    }
    let started = std::time::Instant::now();
    let solved = ground::milp::solve(scenario, options);
    let total = started.elapsed().as_secs_f64();
    line["total_s"] = ((total * 1e4).round() / 1e4).into();
    let outcome = match &solved {
        Ok((leader, r)) => {
            line["build_s"] = ((r.build_s * 1e4).round() / 1e4).into();
            line["solve_s"] = ((r.solve_s * 1e4).round() / 1e4).into();
            line["objective"] = r.objective.into();
            line["mip_gap"] = r.mip_gap.into();
            line["windows"] = r.windows.into();
            if let Some(t) = r.first_s {
                line["first_s"] = ((t * 1e4).round() / 1e4).into();
            }
            line["d_safe"] = leader.d_safe.into();
            line["arrival_step"] = leader.arrival_step.into();
            line["nodes"] = r.nodes.into();
            line["d_safe_upper"] = r.d_safe_upper.into();
            line["d_safe_slices"] = r.d_safe_slices.into();
            line["binaries"] = r.binaries.into();
            line["obstacle_form"] = r.obstacle_form.as_str().into();
            line["guard"] = r.guard.as_str().into();
            match ground::verify::verify(scenario, leader) {
                Ok(_) => r.status.as_str().to_string(),
                Err(e) => {
                    line["error"] = e.to_string().into();
                    "refused".to_string()
                }
            }
        }
        Err(ground::milp::MilpError::Infeasible { likely_cause }) => {
            line["cause"] = likely_cause.clone().into();
            "infeasible".into()
        }
        Err(ground::milp::MilpError::NoSolution { .. }) => "no_solution".into(),
        Err(e) => {
            line["error"] = e.to_string().into();
            "error".into()
        }
    };
    line[outcome_key] = outcome.clone().into();
    say!("{line}");
    let first_s = solved.as_ref().ok().and_then(|(_, r)| r.first_s);
    Ok(BenchOutcome {
        total,
        outcome,
        first_s,
    })
}

fn run_bench(scenario: &std::path::Path, runs: usize, variant: Variant) -> Result<(), PlanError> {
    let options = MilpOptions {
        sides: matches!(variant, Variant::Sides | Variant::SidesNoCutoff),
        cutoff: !matches!(variant, Variant::NoCutoff | Variant::SidesNoCutoff),
        ceiling: variant != Variant::NoCeiling,
        ..MilpOptions::default()
    };
    let mut times = Vec::new();
    for run in 0..runs.max(1) {
        let planned = plan_file(scenario, &options)?;
        let r = &planned.report;
        say!(
            "{{\"run\":{run},\"variant\":\"{variant:?}\",\"status\":\"{}\",\"objective\":{:.6},\"solve_s\":{:.4},\"build_s\":{:.4},\"nodes\":{},\"binaries\":{},\"mip_gap\":{:.3e},\"d_safe\":{:.4},\"d_safe_upper\":{:.4},\"arrival_steps\":{},\"arrival_step\":{}}}",
            r.status.as_str(),
            r.objective,
            r.solve_s,
            r.build_s,
            r.nodes,
            r.binaries,
            r.mip_gap,
            planned.leader.d_safe,
            r.d_safe_upper,
            r.arrival_steps,
            planned.leader.arrival_step
        );
        times.push(r.solve_s + r.build_s);
    }
    times.sort_by(f64::total_cmp);
    say!(
        "milp median {:.4} s, min {:.4} s, max {:.4} s over {} runs (build + solve, threads from the scenario)",
        times[times.len() / 2],
        times[0],
        times[times.len() - 1],
        times.len()
    );
    Ok(())
}

struct FlyArgs {
    scenario: PathBuf,
    plan: Option<PathBuf>,
    links: Vec<ground::fly::LinkSpec>,
    bind: String,
    key: Option<PathBuf>,
    launch: bool,
    max_runtime_s: Option<f64>,
    report: Option<PathBuf>,
    plan_ids: Option<PathBuf>,
    uplink_timeout_s: f64,
    lost_after_s: f64,
    target: Target,
}

/// `ground fly`: exit 0 once every drone reported its flight finished.
fn run_fly(a: FlyArgs) -> ExitCode {
    let fail = |code: i32, e: String| {
        eprintln!("error: {e}");
        ExitCode::from(code as u8)
    };
    if a.max_runtime_s.is_some_and(|s| !(s.is_finite() && s > 0.0)) {
        return fail(
            2,
            "--max-runtime-s must be a positive number of seconds".into(),
        );
    }
    if !(a.uplink_timeout_s.is_finite() && a.uplink_timeout_s > 0.0) {
        return fail(
            2,
            "--uplink-timeout-s must be a positive number of seconds".into(),
        );
    }
    if !(a.lost_after_s.is_finite() && a.lost_after_s > 0.0) {
        return fail(
            2,
            "--lost-after-s must be a positive number of seconds".into(),
        );
    }
    let scenario = match ground::scenario::Scenario::load(&a.scenario) {
        Ok(s) => s,
        Err(e) => return fail(2, e.to_string()),
    };
    if let Err(e) = ground::pipeline::check_target(&scenario, a.target) {
        return fail(e.exit_code(), e.to_string());
    }
    let key = match &a.key {
        Some(p) => match onboard::host::load_key(p) {
            Ok(k) => Some(k),
            Err(e) => return fail(2, format!("--key {}: {e}", p.display())),
        },
        None => {
            eprintln!("warning: running unsigned");
            None
        }
    };
    let plans = match &a.plan {
        Some(path) => match ground::fly::plans_from_file(&scenario, path) {
            Ok(p) => p,
            Err(e) => return fail(2, e),
        },
        None => {
            let planned = match ground::pipeline::plan(scenario, &MilpOptions::default()) {
                Ok(p) => p,
                Err(e) => return fail(e.exit_code(), e.to_string()),
            };
            eprintln!("plan: {}", planned.summary());
            match planned.drone_plans() {
                Ok(p) => p,
                Err(e) => return fail(2, e.to_string()),
            }
        }
    };
    let mut link = match ground::fly::open_link(&a.links, &a.bind, plans.len()) {
        Ok(l) => l,
        Err(e) => return fail(2, e),
    };
    let stop = match ground::fly::ctrl_c_flag() {
        Ok(f) => f,
        Err(e) => return fail(ground::fly::EXIT_LINK, e),
    };
    let opts = ground::fly::FlyOptions {
        launch: a.launch,
        key,
        max_runtime_s: a.max_runtime_s,
        report: a.report,
        plan_ids: a.plan_ids,
        station: ground::station::StationConfig {
            uplink_timeout_s: a.uplink_timeout_s,
            lost_after_s: a.lost_after_s,
            ..ground::station::StationConfig::default()
        },
    };
    match ground::fly::fly(plans, link.as_mut(), &opts, &stop) {
        Ok((0, why)) => {
            say!("{why}");
            ExitCode::SUCCESS
        }
        Ok((code, why)) => fail(code, why),
        Err(e) => fail(ground::fly::EXIT_LINK, e),
    }
}
