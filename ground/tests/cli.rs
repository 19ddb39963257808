//! The `ground` command line: outputs, exit codes and messages for bad input.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::*;

fn ground(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ground"))
        .args(args)
        .output()
        .expect("ground runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn plan_writes_json_svg_and_model() {
    let dir = scratch("plan");
    let out = dir.join("out");
    let mps = dir.join("model.mps");
    let o = ground(&[
        "plan",
        reference_scenario().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--write-model",
        mps.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    for key in [
        "status",
        "d_safe",
        "arrival",
        "objective",
        "mip gap",
        "binaries",
        "solve time",
    ] {
        assert!(stdout.contains(key), "summary lacks {key}: {stdout}");
    }
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    let n = plan["leader"]["p"].as_array().unwrap().len();
    assert_eq!(n, 60);
    assert_eq!(plan["leader"]["t"].as_array().unwrap().len(), n);
    assert_eq!(plan["leader"]["v"].as_array().unwrap().len(), n);
    assert_eq!(plan["corridor_radius"].as_array().unwrap().len(), n);
    assert_eq!(plan["milp"]["status"], "optimal");
    assert_eq!(plan["dt"], 0.4);
    let arrival = plan["leader"]["arrival_step"].as_u64().unwrap();
    assert!(arrival == 31 || arrival == 32);
    // Every corridor circle is clear of every inflated obstacle.
    let s = ground::scenario::Scenario::load(&reference_scenario()).unwrap();
    for (p, r) in plan["leader"]["p"]
        .as_array()
        .unwrap()
        .iter()
        .zip(plan["corridor_radius"].as_array().unwrap())
    {
        let q = [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()];
        let r = r.as_f64().unwrap();
        let nearest = s
            .obstacles
            .iter()
            .map(|o| {
                let g = o.inflation + s.drones.radius;
                box_distance(q, o.center, [o.half_size[0] + g, o.half_size[1] + g])
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            r <= nearest + 1e-9 && r >= nearest.min(100.0) - 1e-9,
            "{r} vs {nearest}"
        );
    }
    let svg = std::fs::read_to_string(out.join("plan.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(svg.matches("<circle").count() >= 2 * n);
    let model = std::fs::read_to_string(&mps).unwrap();
    assert!(model.contains("ROWS") && model.contains("COLUMNS") && model.contains("MARKER"));
    let binaries = plan["milp"]["binaries"].as_u64().unwrap();
    assert!(binaries > 0);

    // The formation at the narrowest point: |h| = d_safe less the lateral
    // margin (0.1 m by default), l unchanged.
    let d_safe = plan["d_safe"].as_f64().unwrap() - 0.1;
    assert!((plan["formation"]["lateral_limit"].as_f64().unwrap() - d_safe).abs() < 1e-9);
    let slots = plan["formation"]["slots"].as_array().unwrap();
    let narrowest = plan["formation"]["narrowest"].as_array().unwrap();
    assert_eq!(narrowest.len(), 4);
    for (s, g) in slots.iter().zip(narrowest) {
        let (sh, sl) = (s[0].as_f64().unwrap(), s[1].as_f64().unwrap());
        let (gh, gl) = (g[0].as_f64().unwrap(), g[1].as_f64().unwrap());
        assert!(
            (gh.abs() - d_safe).abs() < 0.02,
            "h {gh} vs d_safe {d_safe}"
        );
        assert_eq!(gh.signum(), sh.signum());
        assert!((gl - sl).abs() < 1e-9, "l moved: {sl} → {gl}");
    }
    let ws = plan["formation"]["waypoint_slots"].as_array().unwrap();
    assert_eq!(ws.len(), n);
    // Wide at the start, squeezed somewhere, wide again at the end.
    let width = |i: usize| {
        ws[i]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| g[0].as_f64().unwrap().abs())
            .fold(0.0, f64::max)
    };
    assert!((width(0) - 2.0).abs() < 1e-9 && (width(n - 1) - 2.0).abs() < 1e-9);
    assert!((0..n).any(|i| width(i) <= d_safe + 1e-9));
    assert!(plan["formation_search"]["solve_s"].as_f64().unwrap() >= 0.0);
    assert_eq!(plan["formation"]["objective"], "sum_squared_distance");
    let hl = std::fs::read_to_string(out.join("formation.svg")).unwrap();
    assert!(hl.starts_with("<svg") && hl.contains("G_k,min"));
}

/// Every bundled scenario is read by `ground` as it is, the `[network]` and
/// `[sim]` tables that only `sitl` uses included; the windy corridor, which
/// carries a `[sim]` table, also plans.
#[test]
fn every_bundled_scenario_is_read_and_the_windy_one_plans() {
    let dir = reference_scenario()
        .parent()
        .expect("the scenarios folder")
        .to_path_buf();
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("scenarios folder")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    for f in &files {
        ground::scenario::Scenario::load(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
    let out = scratch("windy").join("out");
    let o = ground(&[
        "plan",
        dir.join("paper-corridor-wind.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("plan.json").exists());
}

/// Runs `ground plan` on `text` and returns (exit code, stderr, out dir).
fn plan_text(name: &str, text: &str) -> (i32, String, std::path::PathBuf) {
    let dir = scratch(name);
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let o = ground(&[
        "plan",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    (o.status.code().unwrap_or(-1), stderr(&o), out)
}

fn assert_rejected(name: &str, text: &str, needles: &[&str]) {
    let (code, err, out) = plan_text(name, text);
    assert_eq!(code, 2, "{name}: exit {code}, stderr {err}");
    assert!(
        err.contains(&format!("{name}.toml")),
        "{name}: no file name in {err}"
    );
    for n in needles {
        assert!(err.contains(n), "{name}: '{n}' missing from: {err}");
    }
    assert!(!err.contains("panicked"), "{name}: {err}");
    assert!(!Path::new(&out).exists(), "{name}: output written");
}

#[test]
fn bad_scenarios_are_rejected_with_field_and_value() {
    let r = reference_text();
    assert_rejected("missing_field", &r.replace("a_max = 0.4\n", ""), &["a_max"]);
    assert_rejected(
        "mistyped",
        &r.replace("v_max = 4.0", "v_max = \"fast\""),
        &["v_max"],
    );
    assert_rejected(
        "unknown",
        &r.replace("v_max = 4.0", "v_max = 4.0\nv_mx = 3"),
        &["v_mx"],
    );
    assert_rejected(
        "negative",
        &r.replace("v_max = 4.0", "v_max = -4.0"),
        &["limits.v_max", "-4"],
    );
    assert_rejected(
        "nan",
        &r.replace("dt = 0.4", "dt = nan"),
        &["horizon.dt", "NaN"],
    );
    assert_rejected(
        "inf",
        &r.replace("a_max = 0.4", "a_max = inf"),
        &["limits.a_max", "inf"],
    );
    assert_rejected(
        "window",
        &r.replace("arrival_window = 30", "arrival_window = 61"),
        &["horizon.arrival_window", "61"],
    );
    assert_rejected(
        "degenerate",
        &r.replacen("half_size = [5.0, 3.5]", "half_size = [0.0, 3.5]", 1),
        &["obstacles[0].half_size", "degenerate"],
    );
    assert_rejected(
        "start_inside",
        &r.replace("start = [0.0, 0.0, 2.0]", "start = [-7.5, 12.5, 2.0]"),
        &["leader.start", "obstacles[0]"],
    );
    assert_rejected(
        "goal_inside",
        &r.replace("goal = [3.0, 40.0, 5.0]", "goal = [7.5, 12.5, 5.0]"),
        &["leader.goal", "obstacles[1]"],
    );
    assert_rejected(
        "no_slots",
        &r.replace(
            "slots = [[-2.0, 2.0], [-2.0, 0.0], [2.0, 0.0], [2.0, 2.0]]",
            "slots = []",
        ),
        &["drones.slots"],
    );
    assert_rejected(
        "steps",
        &r.replace("steps = 60", "steps = 1"),
        &["horizon.steps"],
    );
    assert_rejected(
        "window",
        &r.replace("[limits]", "[milp]\nwindow = 5\n\n[limits]"),
        &["milp.window = 5", "at least 20"],
    );
    assert_rejected("syntax", "name = \"x\"\n[leader\n", &["line 2"]);
}

#[test]
fn integers_are_accepted_for_floats() {
    let r = reference_text()
        .replace("v_max = 4.0", "v_max = 4")
        .replace("a_max = 0.4", "a_max = 1")
        .replace("min_separation = 1.0", "min_separation = 1");
    let s = ground::scenario::Scenario::from_toml(&r, Path::new("ints.toml")).expect("loads");
    assert_eq!(s.limits.v_max, 4.0);
    assert_eq!(s.drones.min_separation, 1.0);
    assert_eq!(s.limits.a_max, 1.0);
    // The reverse is a type error: a count must be an integer.
    let bad = reference_text().replace("steps = 60", "steps = 60.5");
    assert!(ground::scenario::Scenario::from_toml(&bad, Path::new("f.toml")).is_err());
}

#[test]
fn a_gap_narrower_than_drone_plus_inflation_is_infeasible() {
    // Close the first gap to 0.5 m: less than 2 × (0.2 + 0.16) = 0.72 m.
    let r = reference_text()
        .replacen("center = [-7.5, 12.5]", "center = [-5.25, 12.5]", 1)
        .replacen("center = [7.5, 12.5]", "center = [5.25, 12.5]", 1);
    let (code, err, out) = plan_text("narrow", &r);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("infeasible"), "{err}");
    assert!(
        err.contains("obstacles[0]") && err.contains("obstacles[1]"),
        "{err}"
    );
    assert!(err.contains("0.500"), "{err}");
    assert!(!out.exists());
}

#[test]
fn unreachable_goal_is_reported() {
    let r = reference_text().replace("goal = [3.0, 40.0, 5.0]", "goal = [3.0, 400.0, 5.0]");
    let (code, err, _) = plan_text("far", &r);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("goal unreachable"), "{err}");
}

#[test]
fn time_limit_gives_incumbent_with_warning_or_clear_error() {
    let r = reference_text().replace("[limits]", "[milp]\ntime_limit_s = 0.05\n\n[limits]");
    let (code, err, out) = plan_text("timelimit", &r);
    assert!(!err.contains("panicked"), "{err}");
    match code {
        0 => {
            assert!(err.contains("warning") && err.contains("gap"), "{err}");
            assert!(out.join("plan.json").exists());
        }
        3 => assert!(
            err.contains("time_limit_s") || err.contains("TimeLimit"),
            "{err}"
        ),
        other => panic!("exit {other}: {err}"),
    }
}

#[test]
fn plan_with_sides_writes_the_papers_encoding_with_the_same_optimum() {
    let dir = scratch("plan-sides");
    let run = |name: &str, extra: &[&str]| -> serde_json::Value {
        let out = dir.join(name);
        let scenario = reference_scenario();
        let mut args = vec![
            "plan",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = ground(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap()
    };
    let cells = run("cells", &[]);
    let sides = run("sides", &["--sides"]);
    assert_eq!(cells["milp"]["obstacle_form"], "cells");
    assert_eq!(sides["milp"]["obstacle_form"], "sides");
    let (a, b) = (
        cells["milp"]["objective"].as_f64().unwrap(),
        sides["milp"]["objective"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-3, "{a} against {b}");
    assert_eq!(
        cells["leader"]["arrival_step"],
        sides["leader"]["arrival_step"]
    );
}

/// A plan too big for `--target embedded` is refused before anything is
/// solved or uplinked, exit 2, naming the plan's and the target's numbers;
/// the host target (the default) is the scenario check's limit.
#[test]
fn plans_too_big_for_the_target_exit_2_naming_both_numbers() {
    let embedded = protocol::capacity::EMBEDDED;
    let steps = embedded.waypoints + 6;
    let text = reference_text().replace("steps = 60", &format!("steps = {steps}"));
    let dir = scratch("target");
    let file = dir.join("long.toml");
    std::fs::write(&file, &text).unwrap();
    let out = dir.join("out");
    let file = file.to_str().unwrap();
    let plan = ground(&[
        "plan",
        file,
        "--out",
        out.to_str().unwrap(),
        "--target",
        "embedded",
    ]);
    let fly = ground(&[
        "fly",
        file,
        "--link",
        "udp:127.0.0.1:9",
        "--unsigned",
        "--target",
        "embedded",
    ]);
    for (what, o) in [("plan", &plan), ("fly", &fly)] {
        let err = stderr(o);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        for needle in [
            format!("{steps} waypoints"),
            "4 drones".to_string(),
            format!(
                "{} drones × {} waypoints",
                embedded.drones, embedded.waypoints
            ),
            "embedded".to_string(),
        ] {
            assert!(
                err.contains(&needle),
                "{what}: {needle:?} missing from {err}"
            );
        }
    }
    assert!(!out.exists(), "nothing written");
    let host = protocol::capacity::HOST;
    assert_rejected(
        "over_host",
        &reference_text().replace("steps = 60", &format!("steps = {}", host.waypoints + 1)),
        &["horizon.steps", &host.waypoints.to_string()],
    );
}

/// HiGHS options come on the command line, not from the environment: a
/// bad one is named and nothing is written; a malformed one is refused
/// before anything runs (exit 2); a good one is passed on.
#[test]
fn highs_options_are_flags_and_bad_ones_are_named() {
    let dir = scratch("highs_option");
    let out = dir.join("out");
    let reference = reference_scenario();
    let run = |extra: &str| {
        ground(&[
            "plan",
            reference.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--highs-option",
            extra,
        ])
    };
    let o = run("no_such_option=1");
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--highs-option no_such_option=1"),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("plan.json").exists());
    let o = run("mip_rel_gap");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is not NAME=VALUE"), "{}", stderr(&o));
    // A looser gap still plans (the optimum is proven long before 1e-3).
    let o = run("mip_rel_gap=1e-3");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("plan.json").exists());
}
