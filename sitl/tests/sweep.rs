//! `sitl sweep`: a small sweep in the normal suite (its files, its rates
//! recomputed from the per-run figures, its page drawn by a real browser),
//! and the issue-17 and issue-29 targets as `#[ignore]` tests (50–100 runs
//! each; see docs/robustness.md for the figures and the command).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const SCENARIO: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../scenarios/paper-corridor.toml"
);

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sitl-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn sweep(out: &Path, extra: &[&str]) -> serde_json::Value {
    sweep_of(Path::new(SCENARIO), out, extra)
}

fn sweep_of(scenario: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .arg("sweep")
        .arg(scenario)
        .args(["--quiet", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "sweep failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&o.stdout));
    let text = std::fs::read_to_string(out.join("sweep.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The rates of runs whose own figures say they were safe, recomputed here
/// from the per-run minima (not from the flags): (kept the contract: every
/// pair ≥ c_d and no body on a raw wall; no collision: nothing below 2 r_u
/// and no body on a raw wall).
fn recomputed_rates(s: &serde_json::Value) -> (f64, f64) {
    let contact = s["contact_distance_m"].as_f64().unwrap();
    let c_d = s["min_separation_m"].as_f64().unwrap();
    let runs = s["per_run"].as_array().unwrap();
    let rate = |ok: &dyn Fn(&serde_json::Value) -> bool| {
        runs.iter()
            .filter(|r| {
                r["outcome"] == "flown"
                    && r["min_raw_clearance_m"].as_f64().is_some_and(|x| x >= 0.0)
                    && ok(r)
            })
            .count() as f64
            / runs.len() as f64
    };
    (
        rate(&|r| r["min_separation_m"].as_f64().is_some_and(|x| x >= c_d)),
        rate(&|r| {
            r["collisions"] == 0 && r["min_separation_m"].as_f64().is_some_and(|x| x >= contact)
        }),
    )
}

fn chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser"].into_iter().find(|c| {
        Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

#[test]
fn a_small_windy_sweep_writes_its_rates_and_a_page_a_browser_draws() {
    let out = out_dir("small");
    let s = sweep(
        &out,
        &[
            "--runs", "3", "--wind", "3", "--gust", "5", "--noise", "0.05", "--seed", "11",
        ],
    );
    assert_eq!(s["runs"], 3);
    let per_run = s["per_run"].as_array().unwrap();
    assert_eq!(per_run.len(), 3);
    let seeds: Vec<u64> = per_run
        .iter()
        .map(|r| r["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, vec![11, 12, 13]);
    // The scenario sets no budget, so the px4 model's own is reserved (the
    // paper corridor has room for it and for c_d + 2·b between pairs).
    let budget = &s["budget"];
    assert_eq!(budget["source"], "vehicle model px4");
    assert_eq!(budget["asked_m"], 0.15);
    assert_eq!(budget["kept_m"], 0.15);
    assert_eq!(budget["traded"], false);
    assert!((budget["separation_m"].as_f64().unwrap() - 1.3).abs() < 1e-9);
    assert_eq!(
        (s["contract_rate"].as_f64(), s["no_collision_rate"].as_f64()),
        {
            let (c, n) = recomputed_rates(&s);
            (Some(c), Some(n))
        }
    );
    // The worlds differ: three seeds, three different tracking errors.
    let mut e: Vec<f64> = per_run
        .iter()
        .map(|r| r["tracking_error_max_m"].as_f64().unwrap())
        .collect();
    e.dedup();
    assert_eq!(e.len(), 3, "{e:?}");
    let d = &s["distributions"]["tracking_error_max_m"];
    assert!(d["p50"].as_f64().unwrap() <= d["max"].as_f64().unwrap());

    let html = std::fs::read_to_string(out.join("sweep.html")).unwrap();
    assert!(!html.contains("src=\"http"), "self-contained");
    // The world is a table with units, not debug output.
    assert!(
        html.contains("<tr><td>wind</td><td>3</td><td>m/s</td></tr>"),
        "{html}"
    );
    assert!(
        !html.contains("&quot;: Number(") && !html.contains("&quot;: String("),
        "{html}"
    );
    let Some(chromium) = chromium() else {
        tests::skip(
            "a_small_windy_sweep_writes_its_rates_and_a_page_a_browser_draws",
            "the browser check: chromium not installed (apt-get install -y chromium)",
        );
        return;
    };
    let profile = out.join("chromium-profile");
    let dom = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1400,1000",
            "--dump-dom",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("file://{}", out.join("sweep.html").display()))
        .output()
        .expect("run chromium");
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("data-sweep-ready=\"yes\""),
        "the page's script did not run"
    );
    let bars: usize = dom
        .split("data-bars=\"")
        .nth(1)
        .and_then(|x| x.split('"').next())
        .and_then(|x| x.parse().ok())
        .expect("bar count");
    // Five histograms of three runs: at least one bar each.
    assert!(bars >= 5, "{bars} bars drawn");
    assert!(dom.matches("class=\"bar\"").count() == bars);
    let _ = std::fs::remove_dir_all(&out);
}

/// Issue 17's target: 3 m/s wind, 5 m/s gusts, 5 cm noise, 100 runs: no
/// collision in any, in under 60 s on two cores (a benchmark: ignored).
/// `--crash random`: every run loses one companion computer, the drone and
/// the time drawn from the run's seed, recorded per run, the same in a
/// second sweep of the same seeds; a misspelt value is refused.
#[test]
fn a_random_crash_per_run_is_drawn_from_its_seed_and_recorded() {
    let sc = ground::scenario::Scenario::load(Path::new(SCENARIO)).unwrap();
    let horizon_s = sc.horizon.steps as f64 * sc.horizon.dt;
    let args = [
        "--runs", "4", "--model", "ideal", "--seed", "5", "--crash", "random",
    ];
    let first = sweep(&out_dir("random-crash"), &args);
    let again = sweep(&out_dir("random-crash-again"), &args);
    let runs = first["per_run"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    let mut times = Vec::new();
    for (r, a) in runs.iter().zip(again["per_run"].as_array().unwrap()) {
        let c = &r["crash"];
        let k = c["drone"].as_u64().unwrap() as usize;
        let t = c["t"].as_f64().unwrap();
        assert!(k < sc.drones.slots.len(), "{c}");
        assert!(t > 0.0 && t < horizon_s, "{c}");
        assert_eq!(c, &a["crash"], "the same seed draws the same crash");
        // The crashed drone is declared lost: the run ends so.
        assert_eq!(r["outcome"], "lost", "{r}");
        times.push(t);
    }
    times.dedup();
    assert!(times.len() > 1, "every run drew the same time: {times:?}");
    assert!(
        first["world"]["random_crash"].is_string(),
        "{}",
        first["world"]
    );

    let bad = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .args([
            "sweep", SCENARIO, "--runs", "1", "--crash", "randomly", "--out",
        ])
        .arg(out_dir("random-crash-bad"))
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--crash"));
}

#[test]
#[ignore = "100 runs, about a minute: cargo test --release -p sitl --test sweep -- --ignored"]
fn hundred_windy_runs_all_succeed_within_a_minute() {
    let out = out_dir("windy100");
    let t0 = Instant::now();
    let s = sweep(
        &out,
        &[
            "--runs", "100", "--wind", "3", "--gust", "5", "--noise", "0.05",
        ],
    );
    let wall = t0.elapsed().as_secs_f64();
    assert_eq!(s["runs"], 100);
    assert_eq!(recomputed_rates(&s).1, 1.0);
    assert_eq!(s["no_collision_rate"], 1.0);
    eprintln!(
        "contract kept in {} of runs; fly {:.1} s, whole command {wall:.1} s",
        s["contract_rate"], s["fly_wall_s"]
    );
    assert!(s["fly_wall_s"].as_f64().unwrap() < 60.0);
}

/// Issue 17's target: one drone (the one right behind drone 0 in the
/// narrow part) stalled for 2 s mid-corridor, 100 runs: no collision.
#[test]
#[ignore = "100 runs, about a minute: cargo test --release -p sitl --test sweep -- --ignored"]
fn hundred_runs_with_a_stalled_drone_have_no_collision() {
    let out = out_dir("stall100");
    let s = sweep(&out, &["--runs", "100", "--stall", "1:6:2"]);
    assert_eq!(recomputed_rates(&s).1, 1.0);
    let runs = s["per_run"].as_array().unwrap();
    assert!(runs.iter().all(|r| r["collisions"] == 0));
    // Every run held the swarm for the stall.
    assert_eq!(s["failsafes"]["runs_with_monitor_trip"], 100);
}

/// Issue 29's budget target on the two maps drawn for it (a V through a
/// gap, a window in a wall): with the windy world's tracking error asked
/// for as the budget (0.5 m, traded to what fits), 50 windy runs keep the
/// contract and the closest body at least 5 cm from a raw wall; without a
/// budget the same runs do not (docs/robustness.md has the table).
#[test]
#[ignore = "4 sweeps of 50 runs, 1–3 minutes: cargo test --release -p sitl --test sweep -- --ignored"]
fn a_budget_chosen_from_the_windy_tracking_error_keeps_the_contract_on_drawn_maps() {
    let windy = [
        "--runs", "50", "--wind", "3", "--gust", "5", "--noise", "0.05",
    ];
    for map in ["v-gap", "window-wall"] {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{map}.toml")),
        )
        .unwrap();
        let dir = out_dir(&format!("budget-{map}"));
        std::fs::create_dir_all(&dir).unwrap();
        let with = |robust: &str, name: &str| {
            let file = dir.join(format!("{name}.toml"));
            std::fs::write(&file, format!("{text}\n[robust]\n{robust}\n")).unwrap();
            sweep_of(&file, &dir.join(name), &windy)
        };
        let bare = with("tracking_m = 0.0", "none");
        assert!(
            recomputed_rates(&bare).0 < 1.0,
            "{map}: the target is met without a budget"
        );
        let s = with("tracking_m = 0.5\ntrade = true", "budgeted");
        let kept = s["budget"]["kept_m"].as_f64().unwrap();
        assert!(kept > 0.0 && kept < 0.5, "{map}: kept {kept}");
        assert_eq!(s["budget"]["traded"], true);
        assert_eq!(recomputed_rates(&s).0, 1.0, "{map}: contract");
        let closest = s["per_run"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["min_raw_clearance_m"].as_f64().unwrap())
            .fold(f64::INFINITY, f64::min);
        assert!(
            closest >= 0.05,
            "{map}: a body came {closest} m from a raw wall"
        );
    }
}
