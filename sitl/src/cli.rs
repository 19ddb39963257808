//! The command line (`sitl run`, `sitl bench`, `sitl sweep`), callable in-process so that
//! tests run exactly what a user runs.

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};

use ground::scenario::Scenario;

use crate::net::{NetworkConfig, Topology};
use crate::runner::{self, Outcome, RunOptions};
use crate::{flight, metrics, plans, report};

#[derive(Parser)]
#[command(
    name = "sitl",
    version,
    about = "Software in the loop: plan, uplink, negotiate and fly the whole swarm on one machine"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Clone, Default)]
struct NetArgs {
    /// Seed of the simulated network (default 1, or [network] seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Per-link loss probability, [0, 1).
    #[arg(long)]
    loss: Option<f64>,
    /// Mean one-way delay, ms.
    #[arg(long)]
    delay_ms: Option<f64>,
    /// Uniform jitter ± ms.
    #[arg(long)]
    jitter_ms: Option<f64>,
    /// Duplication probability.
    #[arg(long)]
    duplicate: Option<f64>,
    /// Reordering probability.
    #[arg(long)]
    reorder: Option<f64>,
    /// complete | ring | line | edges:0-1,1-2,...
    #[arg(long)]
    topology: Option<String>,
    /// Drones whose every link is dead (comma-separated indices).
    #[arg(long, value_delimiter = ',')]
    cut_off: Option<Vec<usize>>,
}

#[derive(Subcommand)]
enum Command {
    /// Plan, uplink, negotiate, fly; write plan.json, plan.svg, formation.svg, flight.json and report.html.
    Run {
        /// Scenario file (TOML; an optional [network] section).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        #[command(flatten)]
        net: NetArgs,
        #[command(flatten)]
        sim: crate::sim::args::SimArgs,
        /// Run every onboard instance as its own OS process over UDP on 127.0.0.1
        /// (the same simulated network, through a relay in the harness).
        #[arg(long)]
        processes: bool,
        /// Also stream every drone's MAVLink to udpout:HOST:PORT (drone k on PORT + k), in real time.
        #[arg(long, value_name = "udpout:HOST:PORT")]
        mavlink: Option<String>,
        /// Setpoint rate, Hz.
        #[arg(long, default_value_t = 20.0)]
        setpoint_hz: f64,
        /// Print only the summary.
        #[arg(long)]
        quiet: bool,
    },
    /// Fly ours, the basic MILP, a vector field and a distributed MPC on one scenario; write compare.json, compare.html and <method>/flight.json.
    Compare {
        /// Scenario file (TOML; an optional [network] section).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out-compare")]
        out: PathBuf,
        #[command(flatten)]
        net: NetArgs,
        /// Setpoint rate, Hz.
        #[arg(long, default_value_t = 20.0)]
        setpoint_hz: f64,
        /// Print only the table.
        #[arg(long)]
        quiet: bool,
    },
    /// Time every phase in one run; print one JSON line. With `--scale`,
    /// one JSON line per generated (drones, waypoints) row instead.
    Bench {
        /// Scenario file (not with --scale).
        #[arg(required_unless_present = "scale")]
        scenario: Option<PathBuf>,
        #[command(flatten)]
        net: NetArgs,
        /// Fly generated wide corridors for every drones × waypoints row.
        #[arg(long, conflicts_with = "scenario")]
        scale: bool,
        /// Rows' drone counts (with --scale).
        #[arg(long, value_delimiter = ',', default_values_t = crate::scale::DRONES)]
        drones: Vec<usize>,
        /// Rows' waypoint counts (with --scale).
        #[arg(long, value_delimiter = ',', default_values_t = crate::scale::WAYPOINTS)]
        waypoints: Vec<usize>,
        /// Also write each row's plan, flight.json and report.html here (with --scale).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Fly one plan N times in seeded simulated worlds; write sweep.json and sweep.html.
    Sweep(crate::sweep::SweepArgs),
}

/// The scenario's `[network]` table, then the flags, validated.
fn network(scenario: &Scenario, a: &NetArgs) -> Result<NetworkConfig, String> {
    let mut c = NetworkConfig::from_table(scenario.network.as_ref())?;
    if let Some(v) = a.seed {
        c.seed = v;
    }
    if let Some(v) = a.loss {
        c.loss = v;
    }
    if let Some(v) = a.delay_ms {
        c.delay_ms = v;
    }
    if let Some(v) = a.jitter_ms {
        c.jitter_ms = v;
    }
    if let Some(v) = a.duplicate {
        c.duplicate = v;
    }
    if let Some(v) = a.reorder {
        c.reorder = v;
    }
    if let Some(t) = &a.topology {
        c.topology = Topology::parse(t)?;
    }
    if let Some(v) = &a.cut_off {
        c.cut_off = v.clone();
    }
    c.validate(scenario.drones.slots.len())?;
    Ok(c)
}

/// Reads the scenario file at `path` (exit 2 when it cannot be read or is invalid).
fn load(path: &Path) -> Result<Scenario, (i32, String)> {
    Scenario::load(path).map_err(|e| (2, e.to_string()))
}

fn parse_mavlink(s: &str) -> Result<(String, u16), String> {
    let rest = s
        .strip_prefix("udpout:")
        .ok_or_else(|| format!("--mavlink {s}: expected udpout:HOST:PORT"))?;
    let (host, port) = rest
        .rsplit_once(':')
        .ok_or_else(|| format!("--mavlink {s}: expected udpout:HOST:PORT"))?;
    let port = port
        .parse()
        .map_err(|_| format!("--mavlink {s}: bad port"))?;
    Ok((host.to_string(), port))
}

/// Runs the command line `args` (the first item is the program name) and
/// returns the process exit code.
pub fn main_with<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    let result = match cli.command {
        Command::Run {
            scenario,
            out,
            net,
            sim,
            processes,
            mavlink,
            setpoint_hz,
            quiet,
        } => run(
            &scenario,
            &out,
            (&net, &sim),
            processes,
            mavlink.as_deref(),
            setpoint_hz,
            quiet,
        ),
        Command::Compare {
            scenario,
            out,
            net,
            setpoint_hz,
            quiet,
        } => compare(&scenario, &out, &net, setpoint_hz, quiet),
        Command::Bench {
            scenario,
            net,
            scale,
            drones,
            waypoints,
            out,
        } => match (scale, scenario) {
            (true, _) => bench_scale(&drones, &waypoints, out.as_deref()),
            (false, Some(scenario)) => bench(&scenario, &net),
            (false, None) => Err((2, "bench: a scenario file or --scale".into())),
        },
        Command::Sweep(args) => crate::sweep::run(&args),
    };
    match result {
        Ok(code) => code,
        Err((code, e)) => {
            eprintln!("error: {e}");
            code
        }
    }
}

#[allow(clippy::too_many_arguments)] // one per command-line option
fn run(
    path: &Path,
    out: &Path,
    (net, sim): (&NetArgs, &crate::sim::args::SimArgs),
    processes: bool,
    mavlink: Option<&str>,
    setpoint_hz: f64,
    quiet: bool,
) -> Result<i32, (i32, String)> {
    let scenario = load(path)?;
    let network = network(&scenario, net).map_err(|e| (2, e))?;
    let drones = scenario.drones.slots.len();
    let sim = sim
        .config(scenario.sim.as_ref(), drones)
        .map_err(|e| (2, e))?;
    if processes {
        sim.faults.processes_ok().map_err(|e| (2, e))?;
    }
    let mavlink_out = mavlink.map(parse_mavlink).transpose().map_err(|e| (2, e))?;
    check_setpoint_hz(setpoint_hz)?;
    let ground = plans::plan_for(scenario, sim.model).map_err(|e| (3, e))?;
    sim.faults
        .validate_times(ground.flight_s())
        .map_err(|e| (2, e))?;
    let opts = RunOptions {
        network,
        mavlink_out,
        setpoint_hz,
        verbose: !quiet,
        processes,
        sim,
        ..RunOptions::default()
    };
    let result = runner::run(ground, &opts).map_err(|e| (5, e))?;
    // A lost drone's flight is measured too: what the survivors did near it.
    let flew = matches!(result.outcome, Outcome::Flown | Outcome::Lost(_));
    let m = flew.then(|| metrics::compute(&result));
    let f = flight::build(
        &result,
        if processes { "processes" } else { "threads" },
        m.clone(),
    );
    let mut f = f;
    f.world = (!opts.sim.is_ideal()).then(|| opts.sim.summary());
    let json = serde_json::to_string(&f).map_err(|e| (5, e.to_string()))?;
    // The plan beside the flight, as `ground plan` writes it; every file or none.
    let mut files = result
        .ground
        .planned
        .output_files()
        .map_err(|e| (5, e.to_string()))?;
    files.push(("flight.json", json));
    files.push(("report.html", report::render(&f)));
    let mut files: Vec<(&str, Vec<u8>)> = files
        .into_iter()
        .map(|(name, text)| (name, text.into_bytes()))
        .collect();
    files.push((
        "flight.mcap",
        crate::mcap_file::render(&f).map_err(|e| (5, e))?,
    ));
    let written = ground::pipeline::write_outputs(out, &files).map_err(|e| (5, e.to_string()))?;
    if let Some(m) = &m {
        println!("{}", summary(&f, m));
    }
    for w in written {
        println!("wrote {}", w.display());
    }
    if result.outcome != Outcome::Flown {
        eprintln!("error: {}", result.outcome.message());
    }
    Ok(result.outcome.exit_code())
}

fn check_setpoint_hz(setpoint_hz: f64) -> Result<(), (i32, String)> {
    if !(setpoint_hz > 2.0 && setpoint_hz <= 200.0) {
        return Err((2, format!("--setpoint-hz {setpoint_hz}: must be in (2, 200] (PX4 and ArduPilot need more than 2 Hz)")));
    }
    Ok(())
}

fn compare(
    path: &Path,
    out: &Path,
    net: &NetArgs,
    setpoint_hz: f64,
    quiet: bool,
) -> Result<i32, (i32, String)> {
    let scenario = load(path)?;
    let network = network(&scenario, net).map_err(|e| (2, e))?;
    check_setpoint_hz(setpoint_hz)?;
    // `sitl run` refuses this network when it runs (exit 5); here before anything flies.
    ground::station::check_launch_margin(network.delay_ms, network.jitter_ms)
        .map_err(|e| (5, e))?;
    let opts = crate::compare::CompareOptions {
        network,
        setpoint_hz,
        verbose: !quiet,
        ..Default::default()
    };
    let c = crate::compare::compare(&scenario, &opts)?;
    let written = crate::compare::write(out, &c).map_err(|e| (5, e))?;
    print!("{}", crate::compare::summary(&c.file));
    if !quiet {
        for w in written {
            println!("wrote {}", w.display());
        }
    }
    let code = c.exit_code();
    if code != 0 {
        eprintln!("error: ours: {}", c.file.methods[0].message);
    }
    Ok(code)
}

fn summary(f: &flight::FlightFile, m: &metrics::Metrics) -> String {
    let mut s = String::new();
    s.push_str(&format!("{:<34} {:>12} {:>12}\n", "metric", "ours", "seed"));
    let row = |s: &mut String, name: &str, ours: String, seed: &str| {
        s.push_str(&format!("{name:<34} {ours:>12} {seed:>12}\n"))
    };
    row(
        &mut s,
        "formation error (m²)",
        format!("{:.3}", m.formation_error_m2),
        "70.943",
    );
    row(
        &mut s,
        "  vector field / DMPC (m²)",
        String::new(),
        "96.756 / 79.402",
    );
    row(
        &mut s,
        "arrival time (s)",
        format!("{:.3}", m.arrival_time_s),
        "12.0",
    );
    row(
        &mut s,
        "min clearance, inflated (m)",
        format!("{:.3}", m.min_obstacle_clearance_m),
        "",
    );
    row(
        &mut s,
        "min clearance, raw body (m)",
        format!("{:.3}", m.min_raw_obstacle_clearance_m),
        "",
    );
    row(
        &mut s,
        "min inter-drone distance (m)",
        format!("{:.3}", m.min_inter_drone_m),
        "",
    );
    row(&mut s, "collisions", m.collisions.to_string(), "");
    row(
        &mut s,
        "max speed flown / agreed (m/s)",
        format!("{:.3} / {:.3}", m.max_speed, m.agreed_max_speed),
        &format!("≤ {}", m.v_max),
    );
    row(
        &mut s,
        "max accel flown / agreed (m/s²)",
        format!("{:.3} / {:.3}", m.max_accel, m.agreed_max_accel),
        &format!("≤ {}", m.a_max),
    );
    row(
        &mut s,
        "tracking error max / rms (m)",
        format!(
            "{:.3} / {:.3}",
            m.tracking_error_max_m, m.tracking_error_rms_m
        ),
        "",
    );
    let qp: Vec<String> = f.timing.qp_ms.iter().map(|x| format!("{x:.2}")).collect();
    row(&mut s, "QP per drone (ms)", qp.join(" "), "~10");
    if let Some(n) = &f.negotiation {
        row(
            &mut s,
            "negotiation rounds / msgs / bytes",
            format!("{} / {} / {}", n.rounds, n.messages, n.bytes),
            "20 rounds",
        );
    }
    row(
        &mut s,
        "MILP / GA (s)",
        format!("{:.3} / {:.4}", f.timing.milp_s, f.timing.ga_s),
        "5.2 / 1.5",
    );
    s
}

fn bench_scale(
    drones: &[usize],
    waypoints: &[usize],
    out: Option<&Path>,
) -> Result<i32, (i32, String)> {
    let cap = protocol::capacity::HOST;
    for &d in drones {
        for &n in waypoints {
            if !(1..=cap.drones).contains(&d) || !(3..=cap.waypoints).contains(&n) {
                return Err((
                    2,
                    format!("--scale row {d} drones × {n} waypoints: the host profile holds 1..={} drones and 3..={} waypoints", cap.drones, cap.waypoints),
                ));
            }
        }
    }
    let mut failed = false;
    for &n in waypoints {
        for &d in drones {
            match crate::scale::run_row(d, n, out) {
                Ok(row) => {
                    failed |= row.outcome != "flown";
                    println!(
                        "{}",
                        serde_json::to_string(&row).map_err(|e| (5, e.to_string()))?
                    );
                }
                Err(e) => {
                    failed = true;
                    println!(
                        "{}",
                        serde_json::json!({"drones": d, "waypoints": n, "error": e})
                    );
                }
            }
        }
    }
    Ok(if failed { 5 } else { 0 })
}

fn bench(path: &Path, net: &NetArgs) -> Result<i32, (i32, String)> {
    let scenario = load(path)?;
    let network = network(&scenario, net).map_err(|e| (2, e))?;
    let t0 = std::time::Instant::now();
    let ground = plans::plan(scenario).map_err(|e| (3, e))?;
    let (qp, clarabel) = runner::bench_qp(&ground.drone_plans).map_err(|e| (5, e))?;
    let planned_s = t0.elapsed().as_secs_f64();
    let (milp_s, ga_s) = (ground.milp_s, ground.ga_s);
    let opts = RunOptions {
        network,
        verbose: false,
        ..RunOptions::default()
    };
    let result = runner::run(ground, &opts).map_err(|e| (5, e))?;
    let neg = flight::negotiation(&result);
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "{{\"milp_s\":{milp_s:.4},\"ga_s\":{ga_s:.6},\"qp_ms_median\":{:.4},\"qp_clarabel_ms_median\":{:.4},\"negotiation_ms\":{:.1},\"negotiation_rounds\":{},\"total_s\":{:.4},\"planning_s\":{planned_s:.4}}}",
        median(qp),
        median(clarabel),
        neg.duration_ms,
        neg.rounds,
        milp_s + ga_s + result.wall_to_commit_s(),
    );
    Ok(0)
}
