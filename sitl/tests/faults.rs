//! Issue #17: every injected fault is survived (no collision, no contact
//! with a raw wall, no pair below 2 r_u, measured by `sitl::metrics` from
//! the flown states) or fails safe, and the world's bad input exits 2.
//! The paper corridor is planned once for the whole file.

use std::path::Path;
use std::process::Command;
use std::sync::OnceLock;

use ground::scenario::Scenario;
use sitl::metrics::{self, Metrics};
use sitl::plans::{self, GroundPlan};
use sitl::runner::{self, Outcome, RunOptions, RunResult};
use sitl::sim::{Fault, Faults, Model, SimConfig};

const SCENARIO: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../scenarios/paper-corridor.toml"
);

/// The plan `sitl run --model px4` flies: with the px4 model's tracking
/// budget (its pairs 1.3 m apart, its walls grown by 0.15 m).
fn plan() -> GroundPlan {
    static PLAN: OnceLock<GroundPlan> = OnceLock::new();
    PLAN.get_or_init(|| {
        let scenario = Scenario::load(Path::new(SCENARIO)).expect("scenario loads");
        let plan = plans::plan_for(scenario, Model::Px4).expect("plans");
        assert_eq!(plan.planned.budget.reserved.kept_m, 0.15);
        plan
    })
    .clone()
}

fn fly(sim: SimConfig) -> RunResult {
    let opts = RunOptions {
        sim,
        verbose: false,
        ..RunOptions::default()
    };
    runner::run(plan(), &opts).expect("the harness runs")
}

fn px4(faults: Vec<Fault>) -> SimConfig {
    SimConfig {
        model: Model::Px4,
        faults: Faults(faults),
        ..SimConfig::default()
    }
}

/// Flown, and the metric code finds no contact of any kind.
fn survived(r: &RunResult) -> Metrics {
    assert_eq!(r.outcome, Outcome::Flown, "{}", r.outcome.message());
    let m = metrics::compute(r);
    assert_eq!(m.collisions, 0, "{m:?}");
    assert!(
        m.min_raw_obstacle_clearance_m >= 0.0,
        "raw wall contact: {m:?}"
    );
    assert!(m.min_inter_drone_m >= m.contact_distance_m, "{m:?}");
    m
}

#[test]
fn the_px4_model_tracks_to_centimetres_in_calm_air() {
    let m = survived(&fly(px4(Vec::new())));
    // Latency, lag and estimate noise: worse than the ideal 3 mm, within
    // what real offboard flight shows (5–30 cm).
    assert!(
        m.tracking_error_max_m > 0.02 && m.tracking_error_max_m < 0.3,
        "tracking error {}",
        m.tracking_error_max_m
    );
}

#[test]
fn a_silent_radio_mid_flight_is_survived_on_the_committed_trajectory() {
    let r = fly(px4(vec![Fault::RadioLoss { drone: 1, t: 4.0 }]));
    let m = survived(&r);
    assert!(m.tracking_error_max_m < 0.3, "{}", m.tracking_error_max_m);
    // The drone kept flying: its autopilot never lost its setpoints.
    assert_eq!(r.drones[1].autopilot.failsafes, 0);
    assert!(r.net.lost > 0, "the radio really went silent");
}

#[test]
fn a_six_metre_per_second_gust_across_the_corridor_is_survived() {
    let r = fly(px4(vec![Fault::Gust {
        speed: 6.0,
        t: 5.0,
        duration: 2.0,
    }]));
    let m = survived(&r);
    assert!(
        m.tracking_error_max_m > 0.2,
        "the gust pushed: {}",
        m.tracking_error_max_m
    );
}

/// 8 m/s put a body against a raw wall before the monitor; now the gust
/// trips it and the swarm holds until the drone is back.
#[test]
fn an_eight_metre_per_second_gust_trips_the_monitor_and_is_survived() {
    let r = fly(px4(vec![Fault::Gust {
        speed: 8.0,
        t: 5.0,
        duration: 2.0,
    }]));
    survived(&r);
    let trips: u32 = r.drones.iter().map(|d| d.report.deviations).sum();
    assert!(trips >= 1, "the monitor tripped");
}

/// Three times the 5 cm: the estimate wanders past the monitor's
/// threshold now and then, the swarm holds and ramps back each time, and
/// arrives late without a contact.
#[test]
fn heavy_estimate_noise_in_wind_is_survived() {
    let r = fly(SimConfig {
        noise_m: 0.15,
        wind_m_s: 3.0,
        ..px4(Vec::new())
    });
    survived(&r);
    let trips: u32 = r.drones.iter().map(|d| d.report.deviations).sum();
    assert!(trips >= 1, "the noise tripped the monitor");
}

/// A drone stalled for 2 s mid-corridor trips its monitor; the swarm holds
/// with it and flies on once it is back, without a contact.
#[test]
fn a_stall_mid_corridor_holds_the_swarm_and_nobody_collides() {
    // Drone 1 flies right behind drone 0 through the narrow part.
    for k in [0, 1] {
        let r = fly(px4(vec![Fault::Stall {
            drone: k,
            t: 6.0,
            duration: 2.0,
        }]));
        let m = survived(&r);
        assert!(
            r.drones[k].report.deviations >= 1,
            "drone {k}'s monitor tripped"
        );
        let held = r.drones.iter().filter(|d| d.report.holds >= 1).count();
        assert_eq!(held, r.drones.len() - 1, "every other drone held");
        // The swarm kept its formation: pairs never closer than c_d.
        assert!(
            m.min_inter_drone_m >= 1.0,
            "stall of {k}: {}",
            m.min_inter_drone_m
        );
        assert!(r.drones.iter().all(|d| d.report.paused_s > 2.0));
    }
}

/// Issue #29: a companion computer that dies mid-corridor. Its radio and
/// setpoints stop, its autopilot holds then lands; the ground declares it
/// lost, the others fly their trajectories to the end, and the run ends
/// `lost` (exit 13) with its flight measured. The survivors do not keep
/// clear of it yet (docs/robustness.md), so no collision claim is made here.
#[test]
fn a_crashed_companion_is_declared_lost_and_the_others_fly_on() {
    let r = fly(SimConfig {
        faults: Faults(vec![Fault::Crash { drone: 2, t: 4.0 }]),
        ..SimConfig::default()
    });
    assert_eq!(r.outcome, Outcome::Lost(vec![2]), "{}", r.outcome.message());
    assert_eq!(r.outcome.exit_code(), 13);
    let m = metrics::compute(&r);
    // The crashed drone stopped where it was: it never comes near its
    // trajectory's last waypoint, which the others fly through (and brake
    // beyond).
    let closest = |k: usize| {
        let tr = r.drones[k].report.trajectory.as_ref().expect("agreed");
        let goal = *tr.p.last().expect("waypoints");
        r.drones[k]
            .flown_p
            .iter()
            .map(|&p| onboard::vec3::dist(p, goal))
            .fold(f64::INFINITY, f64::min)
    };
    assert!(closest(2) > 10.0, "drone 2 flew on: {:.2} m", closest(2));
    for k in [0, 1, 3] {
        assert!(
            closest(k) < 0.5,
            "drone {k} passes {:.2} m from its goal",
            closest(k)
        );
    }
    assert!(m.arrival_time_s.is_finite(), "{m:?}");
}

fn sitl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sitl"))
}

#[test]
fn bad_world_input_exits_2_naming_the_field() {
    let dir = std::env::temp_dir().join(format!("sitl-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(SCENARIO).unwrap();
    let mut cases: Vec<(Vec<String>, &str)> = Vec::new();
    for (table, field) in [
        ("mass_kg = -1.0", "sim.mass_kg"),
        ("drag_n_per_m_s = -0.2", "sim.drag_n_per_m_s"),
        ("gust_m_s = 31", "sim.gust_m_s"),
        ("noise_m = -0.05", "sim.noise_m"),
    ] {
        let path = dir.join(format!("{}.toml", field.replace('.', "-")));
        std::fs::write(&path, format!("{text}\n[sim]\nmodel = \"px4\"\n{table}\n")).unwrap();
        cases.push((vec!["run".into(), path.display().to_string()], field));
    }
    let s = SCENARIO.to_string();
    let run = |extra: &[&str]| -> Vec<String> {
        let mut v = vec!["run".to_string(), s.clone(), "--model".into(), "px4".into()];
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    cases.push((run(&["--stall", "4:6:2"]), "drone 4 does not exist"));
    cases.push((run(&["--radio-loss", "9:3"]), "drone 9 does not exist"));
    cases.push((run(&["--gust", "31:5:2"]), "--gust"));
    cases.push((run(&["--crash", "4:3"]), "--crash: drone 4 does not exist"));
    cases.push((run(&["--crash", "1:30"]), "past the flight"));
    cases.push((run(&["--crash", "1"]), "--crash 1"));
    cases.push((run(&["--noise=-0.1"]), "sim.noise_m"));
    cases.push((
        vec!["sweep".into(), s.clone(), "--gust".into(), "40".into()],
        "sim.gust_m_s",
    ));
    cases.push((
        vec!["sweep".into(), s.clone(), "--stall".into(), "5:1:1".into()],
        "drone 5 does not exist",
    ));
    let out = dir.join("out");
    for (args, needle) in cases {
        let o = sitl()
            .args(&args)
            .args(["--out", out.to_str().unwrap(), "--quiet"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote output");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `flight.json` says which world a run flew in (and only when it is not
/// the ideal one, whose file is unchanged).
#[test]
fn flight_json_names_a_non_ideal_world() {
    let dir = std::env::temp_dir().join(format!("sitl-world-{}", std::process::id()));
    let o = sitl()
        .args([
            "run", SCENARIO, "--quiet", "--model", "px4", "--wind", "2", "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("flight.json")).unwrap()).unwrap();
    assert_eq!(f["world"]["model"], "px4");
    assert_eq!(f["world"]["wind_m_s"], 2.0);
    let _ = std::fs::remove_dir_all(&dir);
}
