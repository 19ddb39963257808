//! Issue #13 through the command line: the assignment-based formation
//! change, its schedule checked here with independent code, and the exit
//! codes for formations that cannot work.

mod common;

use common::*;
use serde_json::Value;

fn with_slots(slots: &str, l_max: f64) -> String {
    reference_text()
        .replace(
            "slots = [[-2.0, 2.0], [-2.0, 0.0], [2.0, 0.0], [2.0, 2.0]]",
            &format!("slots = {slots}"),
        )
        .replace(
            "max_longitudinal = 2.0",
            &format!("max_longitudinal = {l_max}"),
        )
}

fn pts2(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

/// The smallest horizontal distance of two points moving linearly between
/// consecutive waypoints, over every pair and interval (exact).
fn closest_pair_over_schedule(positions: &Value) -> f64 {
    let rows: Vec<Vec<[f64; 2]>> = positions.as_array().unwrap().iter().map(pts2).collect();
    let mut least = f64::INFINITY;
    for w in rows.windows(2) {
        for a in 0..w[0].len() {
            for b in a + 1..w[0].len() {
                let r0 = [w[0][a][0] - w[0][b][0], w[0][a][1] - w[0][b][1]];
                let r1 = [w[1][a][0] - w[1][b][0], w[1][a][1] - w[1][b][1]];
                let d = [r1[0] - r0[0], r1[1] - r0[1]];
                let dd = d[0] * d[0] + d[1] * d[1];
                let t = if dd > 0.0 {
                    (-(r0[0] * d[0] + r0[1] * d[1]) / dd).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                least = least.min((r0[0] + t * d[0]).hypot(r0[1] + t * d[1]));
            }
        }
    }
    least
}

#[test]
fn eight_drones_in_two_rows_fold_into_two_columns_through_the_paper_corridor() {
    let text = with_slots(
        "[[-2.25, 0.0], [-0.75, 0.0], [0.75, 0.0], [2.25, 0.0], \
          [-2.25, 1.5], [-0.75, 1.5], [0.75, 1.5], [2.25, 1.5]]",
        8.0,
    );
    let (code, err, json) = plan("grid8", &text, &[]);
    assert_eq!(code, 0, "{err}");
    let p = json.unwrap();
    let f = &p["formation"];
    assert_eq!(f["method"], "assignment");
    assert_eq!(f["objective"], "sum_squared_distance");
    assert_eq!(f["assignment"]["layout"]["kind"], "lattice");
    assert_eq!(f["assignment"]["layout"]["columns"], 2);
    let limit = f["lateral_limit"].as_f64().unwrap();
    let slots = pts2(&f["slots"]);
    let narrowest = pts2(&f["narrowest"]);
    assert!(narrowest.iter().all(|g| g[0].abs() <= limit + 1e-9));
    // One shared progress per waypoint: G_k,i = S_k + σ_i (G_k,min − S_k).
    let sigma: Vec<f64> = f["progress"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let ws = f["waypoint_slots"].as_array().unwrap();
    assert_eq!(ws.len(), sigma.len());
    assert!(sigma.contains(&1.0) && sigma[0] < 1.0);
    for (row, s) in ws.iter().zip(&sigma) {
        for ((g, a), b) in pts2(row).iter().zip(&slots).zip(&narrowest) {
            for c in 0..2 {
                assert!((g[c] - (a[c] + s * (b[c] - a[c]))).abs() < 1e-9);
            }
        }
    }
    // Every pair of Cartesian targets ≥ c_d at and between waypoints,
    // recomputed here; and the plan reports the same closest approach.
    let least = closest_pair_over_schedule(&f["positions"]);
    assert!(least >= 1.0, "{least}");
    let reported = f["min_target_distance"]["distance"].as_f64().unwrap();
    assert!((reported - least).abs() < 1e-9, "{reported} vs {least}");
}

#[test]
fn the_paper_formation_gives_the_same_answer_by_either_method() {
    let (code, err, json) = plan("paper-assign", &reference_text(), &[]);
    assert_eq!(code, 0, "{err}");
    let a = json.unwrap();
    let (code, err, json) = plan("paper-ga", &reference_text(), &["--formation", "ga"]);
    assert_eq!(code, 0, "{err}");
    let g = json.unwrap();
    assert_eq!(g["formation"]["method"], "ga");
    assert_eq!(g["formation"]["objective"], "ga_fitness");
    assert!(g["ga"]["generations"].is_number());
    assert!(a.get("ga").is_none());
    let limit = a["formation"]["lateral_limit"].as_f64().unwrap();
    for (x, y) in pts2(&a["formation"]["narrowest"])
        .iter()
        .zip(pts2(&g["formation"]["narrowest"]))
    {
        assert!((x[0].abs() - limit).abs() < 1e-12, "{x:?}");
        assert!((x[0] - y[0]).abs() < 1e-12 && (x[1] - y[1]).abs() < 1e-12);
    }
    let text = reference_text().replace("[drones]", "[formation]\nmethod = \"ga\"\n\n[drones]");
    let (code, err, json) = plan("paper-ga-file", &text, &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json.unwrap()["formation"]["method"], "ga");
}

#[test]
fn slots_closer_than_c_d_are_bad_input() {
    // Exactly c_d apart is allowed (the threshold itself).
    let (code, err, _) = plan(
        "at_c_d",
        &with_slots("[[0.0, 0.0], [0.6, 0.8], [3.0, 0.0]]", 2.0),
        &[],
    );
    assert_ne!(code, 2, "{err}");
    let (code, err, json) = plan("close", &with_slots("[[0.0, 0.0], [0.5, 0.0]]", 2.0), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("drones.slots"), "{err}");
    assert!(err.contains("slots 0 and 1 are 0.500 m apart"), "{err}");
    assert!(json.is_none());
    let (code, err, _) = plan(
        "same",
        &with_slots("[[0.0, 0.0], [2.0, 1.0], [2.0, 1.0]]", 2.0),
        &[],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("slots 1 and 2 are 0.000 m apart (identical)"),
        "{err}"
    );
}

#[test]
fn too_many_drones_for_the_box_exit_3_naming_how_many_fit() {
    // 16 abreast: the paper corridor's best path keeps d_safe = 1.07 m, a
    // 1.94 m × 2 m box where at most 10 fit 1 m apart. Sixteen need a box
    // 3.26 m wide (the strip and area bounds: 2·1.63 m), so the MILP is
    // asked for d_safe ≥ 1.73 m, which no path through the 3 m gaps keeps.
    let slots: Vec<String> = (0..16)
        .map(|i| format!("[{}, 0.0]", i as f64 * 1.5 - 11.25))
        .collect();
    let text = with_slots(&format!("[{}]", slots.join(", ")), 2.0);
    let (code, err, json) = plan("crowd", &text, &[]);
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("the formation needs d_safe ≥ 1.730 m (16 drones 1.000 m apart")
            && err.contains("keeps only d_safe = 1.070 m, where at most 10 fit"),
        "{err}"
    );
    assert!(json.is_none());
}

/// Slots of `layout` for `k` drones, neighbours 1.5 m apart, as TOML.
fn layout_slots(layout: &str, k: usize) -> String {
    let s = 1.5;
    let grid = |cols: usize| -> Vec<[f64; 2]> {
        let rows = k.div_ceil(cols);
        (0..k)
            .map(|i| {
                let (r, c) = (i / cols, i % cols);
                [
                    (c as f64 - (cols - 1) as f64 / 2.0) * s,
                    (rows - 1 - r) as f64 * s,
                ]
            })
            .collect()
    };
    let pts: Vec<[f64; 2]> = match layout {
        "grid" => grid(4),
        "two rows" => grid(k / 2),
        "abreast" => grid(k),
        // Apex in front, the others alternately left and right, each pair
        // one step further back and out.
        "V" => (0..k)
            .map(|i| {
                let step = i.div_ceil(2) as f64;
                let side = if i % 2 == 1 { -1.0 } else { 1.0 };
                [
                    side * step * s * 0.75,
                    (k / 2) as f64 * s * 0.75 - step * s * 0.75,
                ]
            })
            .collect(),
        _ => unreachable!("{layout}"),
    };
    let body: Vec<String> = pts
        .iter()
        .map(|p| format!("[{:.3}, {:.3}]", p[0], p[1]))
        .collect();
    format!("[{}]", body.join(", "))
}

/// A bundled scenario's text with the formation replaced.
fn corridor_with(corridor: &str, slots: &str, l_max: f64) -> String {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../scenarios/{corridor}.toml")),
    )
    .expect("bundled scenario");
    text.replace(
        "slots = [[-2.0, 2.0], [-2.0, 0.0], [2.0, 0.0], [2.0, 2.0]]",
        &format!("slots = {slots}"),
    )
    .replace(
        "max_longitudinal = 2.0",
        &format!("max_longitudinal = {l_max}"),
    )
}

/// Plans every layout × size on every corridor with `ground plan`; checks
/// each plan with the independent continuous pair check, and that a refusal
/// is exit 3 with a reason and no plan written. Returns the table rows.
fn layouts_plan_or_refuse(corridors: &[&str], sizes: &[usize]) -> Vec<String> {
    let mut rows = Vec::new();
    for corridor in corridors {
        for &k in sizes {
            for layout in ["grid", "two rows", "abreast", "V"] {
                let text = corridor_with(corridor, &layout_slots(layout, k), k as f64);
                let name = format!("layout-{corridor}-{k}-{}", layout.replace(' ', "-"));
                let (code, stderr, json) = plan(&name, &text, &[]);
                let cell = match code {
                    0 => {
                        let f = &json.expect("plan.json")["formation"];
                        let closest = closest_pair_over_schedule(&f["positions"]);
                        assert!(
                            closest >= 1.0 - 1e-9,
                            "{name}: scheduled pair {closest} m apart, c_d = 1 m"
                        );
                        format!("{closest:.3} ({})", f["method"].as_str().unwrap_or("?"))
                    }
                    3 => {
                        assert!(json.is_none(), "{name}: refused but plan.json written");
                        assert!(stderr.contains("error:"), "{name}: no reason: {stderr}");
                        let why = stderr.lines().find(|l| l.contains("error:")).unwrap_or("");
                        format!("refused: {}", why.trim())
                    }
                    c => panic!("{name}: exit {c}: {stderr}"),
                };
                rows.push(format!("| {corridor} | {k} | {layout} | {cell} |"));
            }
        }
    }
    for r in &rows {
        eprintln!("{r}");
    }
    rows
}

/// Issue #13's 32-drone rows on the paper corridor and the straight 3 m
/// gap: every layout plans, and the schedule keeps c_d.
#[test]
fn thirty_two_drones_plan_in_every_layout_through_the_paper_corridor_and_a_gap() {
    let rows = layouts_plan_or_refuse(&["paper-corridor", "straight-gap"], &[32]);
    let refused: Vec<&String> = rows.iter().filter(|r| r.contains("refused")).collect();
    assert!(refused.is_empty(), "{refused:?}");
}

/// The whole table of docs/method.md (8, 16, 32 drones; the S-bend too,
/// whose MILP is proven optimal since the slices of d_safe's range, item
/// 5f: it ended at its time budget before, and its rows followed the load).
/// `cargo test --release -p ground --test formation_cli -- --ignored --nocapture layouts`
#[test]
#[ignore = "about 3 minutes: the table of docs/method.md"]
fn layouts_table() {
    layouts_plan_or_refuse(&["paper-corridor", "straight-gap", "s-bend"], &[8, 16, 32]);
}
