//! The tracking budget (`[robust] tracking_m`, issue 29) through `ground
//! plan`: kept at every waypoint, refused where it cannot fit (naming the
//! narrowest point and the largest budget that fits), traded on request.
//! The margins are re-measured here from plan.json's positions and the
//! scenario's own numbers, not with the planner's code.

mod common;

use std::path::Path;

use common::*;
use serde_json::Value;

/// The straight gap: two walls 3 m apart (no inflation, radius 0.16 m), a
/// formation of four whose nominal closest pair is 2 m.
fn straight_gap(robust: &str) -> String {
    bundled("straight-gap", robust)
}

/// scenarios/`name`.toml with a `[robust]` table of `robust` appended.
fn bundled(name: &str, robust: &str) -> String {
    let text = std::fs::read_to_string(workspace_root().join(format!("scenarios/{name}.toml")))
        .unwrap_or_else(|e| panic!("scenario {name}: {e}"));
    format!("{text}\n[robust]\n{robust}\n")
}

/// The walls of the straight gap as the drones' centres must see them:
/// (centre, half size grown by inflation + radius).
fn inflated_walls(text: &str) -> Vec<([f64; 2], [f64; 2])> {
    let v: toml::Value = toml::from_str(text).unwrap();
    let radius = v["drones"]["radius"].as_float().unwrap();
    let num = |x: &toml::Value| x.as_float().unwrap();
    v["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            let c = o["center"].as_array().unwrap();
            let h = o["half_size"].as_array().unwrap();
            let grow = o.get("inflation").map_or(0.0, num) + radius;
            (
                [num(&c[0]), num(&c[1])],
                [num(&h[0]) + grow, num(&h[1]) + grow],
            )
        })
        .collect()
}

fn positions(plan: &Value) -> Vec<Vec<[f64; 3]>> {
    serde_json::from_value(plan["formation"]["positions"].clone()).unwrap()
}

/// Per waypoint: the least distance from a drone to an inflated wall, and
/// the closest pair.
fn margins(plan: &Value, walls: &[([f64; 2], [f64; 2])]) -> Vec<(f64, f64)> {
    positions(plan)
        .iter()
        .map(|row| {
            let wall = row
                .iter()
                .flat_map(|p| {
                    walls
                        .iter()
                        .map(move |(c, h)| box_distance([p[0], p[1]], *c, *h))
                })
                .fold(f64::INFINITY, f64::min);
            let mut pair = f64::INFINITY;
            for a in 0..row.len() {
                for b in a + 1..row.len() {
                    let d: Vec<f64> = (0..3).map(|i| row[a][i] - row[b][i]).collect();
                    pair = pair.min(norm(&d));
                }
            }
            (wall, pair)
        })
        .collect()
}

#[test]
fn a_budget_that_fits_is_kept_at_every_waypoint_and_by_the_qp() {
    let text = straight_gap("tracking_m = 0.3");
    let (code, err, kept) = plan("budget_fits", &text, &[]);
    assert_eq!(code, 0, "{err}");
    let kept = kept.expect("plan.json");
    let robust = &kept["robust"];
    assert_eq!(robust["asked_m"], 0.3);
    assert_eq!(robust["kept_m"], 0.3);
    assert_eq!(robust["traded"], false);
    assert_eq!(robust["source"], "scenario");
    let separation = robust["separation_m"].as_f64().unwrap();
    // The gap (±1.34 m for centres, less the budget and the lateral
    // margin) holds two columns 1.6 m apart: c_d + 2·b is kept.
    assert!((separation - 1.6).abs() < 1e-9, "{separation}");

    let walls = inflated_walls(&text);
    let measured = margins(&kept, &walls);
    let reported = robust["per_waypoint"].as_array().unwrap();
    assert_eq!(reported.len(), measured.len());
    for (i, ((wall, pair), kept)) in measured.iter().zip(reported).enumerate() {
        assert!(*wall >= 0.3 - 1e-9, "waypoint {i}: {wall} m from a wall");
        assert!(*pair >= separation - 1e-9, "waypoint {i}: pair {pair} m");
        let kept_wall = kept["wall_m"].as_f64().unwrap();
        let kept_pair = kept["pair_m"].as_f64().unwrap();
        assert!(
            (kept_wall - wall).abs() < 1e-9,
            "waypoint {i}: {kept_wall} vs {wall}"
        );
        assert!(
            (kept_pair - 0.5 * (pair - 1.0)).abs() < 1e-9,
            "waypoint {i}"
        );
    }

    // Without a budget the same map is planned closer to the walls, so the
    // check above is one the budget passes, not one every plan passes.
    let (code, err, bare) = plan("budget_none", &straight_gap(""), &[]);
    assert_eq!(code, 0, "{err}");
    let bare = bare.unwrap();
    assert_eq!(bare["robust"]["kept_m"], 0.0);
    let closest = margins(&bare, &walls)
        .iter()
        .map(|m| m.0)
        .fold(f64::INFINITY, f64::min);
    assert!(
        closest < 0.3,
        "unbudgeted plan already {closest} m from the walls"
    );

    // The drones' QP keeps the same separation in its half-planes.
    let scenario = ground::scenario::Scenario::from_toml(&text, Path::new("gap.toml")).unwrap();
    let planned =
        ground::pipeline::plan(scenario, &ground::milp::MilpOptions::default()).expect("plans");
    for p in planned.drone_plans().expect("uplink") {
        assert!((f64::from(p.params.min_separation) - separation).abs() < 1e-6);
        // The monitor's trip threshold is the unbudgeted c_d − 2·r_u.
        let threshold = onboard::monitor::trip_threshold(
            f64::from(p.params.min_separation),
            f64::from(p.params.radius),
            0.05,
        );
        assert!((threshold - (1.0 - 2.0 * 0.16)).abs() < 1e-6, "{threshold}");
    }
}

/// The number after `needle` in `text`.
fn number_after(text: &str, needle: &str) -> f64 {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("{needle:?} not in {text}"))
        + needle.len();
    let digits: String = text[at..]
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.')
        .collect();
    digits
        .parse()
        .unwrap_or_else(|_| panic!("no number after {needle:?} in {text}"))
}

#[test]
fn a_budget_that_cannot_fit_is_refused_naming_the_narrowest_point_and_what_fits() {
    // 1.2 m leaves a 0.28 m slot between the grown walls: no formation of
    // four fits through it.
    let (code, err, plan_json) = plan("budget_refused", &straight_gap("tracking_m = 1.2"), &[]);
    assert_eq!(code, 3, "{err}");
    assert!(plan_json.is_none(), "plan.json written on refusal");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("robust.tracking_m = 1.2 m does not fit"),
        "{err}"
    );
    // The narrowest point is at the gap (y = 20..24 m) where the corridor,
    // before any budget, is the 1.34 m half-width of the gap for centres.
    let y = {
        let at = err
            .find("narrowest point is waypoint")
            .expect("narrowest point");
        let open = err[at..].find('(').unwrap() + at + 1;
        let fields: Vec<f64> = err[open..]
            .split(')')
            .next()
            .unwrap()
            .split(", ")
            .map(|s| s.parse().unwrap())
            .collect();
        fields[1]
    };
    assert!((19.0..=25.0).contains(&y), "narrowest at y = {y}: {err}");
    let radius = number_after(&err, "the corridor radius is ");
    assert!((radius - 1.34).abs() < 0.02, "{radius}: {err}");
    let fits = number_after(&err, "the largest budget that fits is ");
    assert!(fits > 0.0 && fits < 1.2, "{fits}: {err}");

    // The budget it names does fit.
    let (code, err, plan_json) = plan(
        "budget_named",
        &straight_gap(&format!("tracking_m = {fits}")),
        &[],
    );
    assert_eq!(code, 0, "the named budget {fits} m: {err}");
    assert_eq!(plan_json.unwrap()["robust"]["traded"], false);

    // Traded on request: planned with a smaller budget, and it says so.
    let text = straight_gap("tracking_m = 1.2\ntrade = true");
    let (code, err, plan_json) = plan("budget_traded", &text, &[]);
    assert_eq!(code, 0, "{err}");
    let plan_json = plan_json.unwrap();
    let robust = &plan_json["robust"];
    assert_eq!(robust["traded"], true);
    assert_eq!(robust["asked_m"], 1.2);
    let kept = robust["kept_m"].as_f64().unwrap();
    assert!(kept > 0.0 && kept < 1.2, "{kept}");
    let walls = inflated_walls(&text);
    for (i, (wall, _)) in margins(&plan_json, &walls).iter().enumerate() {
        assert!(
            *wall >= kept - 1e-9,
            "waypoint {i}: {wall} m < kept {kept} m"
        );
    }
}

#[test]
fn absurd_budgets_exit_2_naming_the_field() {
    for (name, value) in [
        ("neg", "-0.1"),
        ("nan", "nan"),
        ("huge", "6.0"),
        ("inf", "inf"),
    ] {
        let (code, err, plan_json) = plan(
            &format!("budget_{name}"),
            &straight_gap(&format!("tracking_m = {value}")),
            &[],
        );
        assert_eq!(code, 2, "{value}: {err}");
        assert!(err.contains("robust.tracking_m"), "{value}: {err}");
        assert!(!err.contains("panicked"), "{value}: {err}");
        assert!(plan_json.is_none(), "{value}: plan.json written");
    }
    let (code, err, _) = plan("budget_typo", &straight_gap("tracking = 0.1"), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("tracking"), "{err}");
}

/// The paper corridor flown by eight (scenarios/eight-grid.toml) with
/// `robust` appended.
fn eight_grid(robust: &str) -> String {
    bundled("eight-grid", robust)
}

#[test]
fn a_budget_the_walls_take_but_the_pairs_cannot_is_not_called_kept() {
    // Eight drones fold into two columns at the narrow section; the walls
    // grown by 0.15 m still leave room for them at c_d = 1 m, but not for
    // c_d + 2·0.15 = 1.3 m between pairs.
    let (code, err, plan_json) = plan("budget_pairs", &eight_grid("tracking_m = 0.15"), &[]);
    assert_eq!(code, 3, "{err}");
    assert!(plan_json.is_none());
    assert!(
        err.contains("robust.tracking_m = 0.15 m does not fit"),
        "{err}"
    );
    // The MILP is asked for the margin eight drones 1.3 m apart need,
    // and says no path keeps it.
    assert!(
        err.contains("1.300 m apart"),
        "the pair separation is named: {err}"
    );
    let fits = number_after(&err, "the largest budget that fits is ");
    assert!(fits < 0.15, "{fits}: {err}");

    // Traded: walls and pairs lower together, and the positions keep both.
    let text = eight_grid("tracking_m = 0.15\ntrade = true");
    let (code, err, plan_json) = plan("budget_pairs_traded", &text, &[]);
    assert_eq!(code, 0, "{err}");
    let plan_json = plan_json.unwrap();
    let robust = &plan_json["robust"];
    assert_eq!(robust["traded"], true);
    let kept = robust["kept_m"].as_f64().unwrap();
    assert!(
        (kept - fits).abs() <= 5e-4, // the message rounds to 1 mm
        "traded to {kept}, refusal named {fits}"
    );
    let separation = robust["separation_m"].as_f64().unwrap();
    assert!(
        (separation - (1.0 + 2.0 * kept)).abs() < 1e-9,
        "{separation}"
    );
    let walls = inflated_walls(&text);
    for (i, (wall, pair)) in margins(&plan_json, &walls).iter().enumerate() {
        assert!(*wall >= kept - 1e-9, "waypoint {i}: {wall} m from a wall");
        assert!(*pair >= separation - 1e-9, "waypoint {i}: pair {pair} m");
    }
}

#[test]
fn ground_fly_takes_the_kept_separation_from_plan_json_and_refuses_an_absurd_one() {
    let text = straight_gap("tracking_m = 0.3");
    let (code, err, kept) = plan("budget_fly", &text, &[]);
    assert_eq!(code, 0, "{err}");
    let mut kept = kept.unwrap();
    let scenario = ground::scenario::Scenario::from_toml(&text, Path::new("gap.toml")).unwrap();
    let dir = scratch("budget_fly_plans");
    let file = dir.join("plan.json");
    std::fs::write(&file, kept.to_string()).unwrap();
    let plans = ground::fly::plans_from_file(&scenario, &file).expect("plans");
    assert_eq!(plans.len(), 4);
    for p in &plans {
        assert!((f64::from(p.params.min_separation) - 1.6).abs() < 1e-6);
    }
    for bad in [-1.0, 0.5, 1e9] {
        kept["robust"]["separation_m"] = bad.into();
        std::fs::write(&file, kept.to_string()).unwrap();
        let err = ground::fly::plans_from_file(&scenario, &file).expect_err("refused");
        assert!(err.contains("robust.separation_m"), "{bad}: {err}");
    }
}
