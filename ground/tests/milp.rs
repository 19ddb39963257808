//! The improved and basic MILP on the reference scenario, checked with code
//! independent of the planner (tests/common).

mod common;

use common::*;
use ground::milp::{solve, MilpOptions, MilpStatus, ObstacleForm, SegmentGuard};
use ground::scenario::Scenario;

/// These tests are about the formulations and their optimum, not the default
/// 5 s budget: on a loaded machine the slower variants would end at the time
/// limit, so every scenario here gets 60 s.
const TEST_BUDGET_S: f64 = 60.0;

fn reference() -> Scenario {
    let mut s = Scenario::load(&reference_scenario()).expect("reference scenario loads");
    s.milp.time_limit_s = TEST_BUDGET_S;
    s
}

/// Both objectives are within the relative gap of the same optimum (twice
/// the gap of `reference`, the one the tolerance is taken from).
fn assert_within_gap(s: &Scenario, reference: f64, other: f64, name: &str) {
    let tol = 2.0 * s.milp.mip_rel_gap * reference.abs() + 1e-7;
    assert!(
        (other - reference).abs() <= tol,
        "{name}: {reference} against {other}"
    );
}

/// Checks the leader trajectory from first principles and returns the smallest
/// waypoint and segment distances to the inflated obstacles.
fn check_leader(s: &Scenario, p: &[[f64; 3]], v: &[[f64; 3]], arrival: usize) -> (f64, f64) {
    let dt = s.horizon.dt;
    assert_eq!(p.len(), s.horizon.steps);
    assert!(
        norm(&[p[0][0] - 0.0, p[0][1] - 0.0, p[0][2] - 2.0]) < 1e-9,
        "start {:?}",
        p[0]
    );
    assert!(
        norm(&[v[0][0], v[0][1] - 3.5, v[0][2]]) < 1e-9,
        "start velocity {:?}",
        v[0]
    );
    let g = p[arrival - 1];
    let gv = v[arrival - 1];
    assert!(
        norm(&[g[0] - 3.0, g[1] - 40.0, g[2] - 5.0]) < 1e-4,
        "goal {g:?}"
    );
    assert!(
        norm(&[gv[0], gv[1] - 3.5, gv[2]]) < 1e-4,
        "goal velocity {gv:?}"
    );
    for i in 0..p.len() {
        assert!(
            norm(&v[i]) <= s.limits.v_max,
            "speed {} at {i}",
            norm(&v[i])
        );
        if i + 1 < p.len() {
            let a: Vec<f64> = (0..3).map(|k| (v[i + 1][k] - v[i][k]) / dt).collect();
            assert!(norm(&a) <= s.limits.a_max, "accel {} at {i}", norm(&a));
            for k in 0..3 {
                let expect = p[i][k] + (v[i][k] + v[i + 1][k]) * dt / 2.0;
                assert!((p[i + 1][k] - expect).abs() < 1e-9, "kinematics at {i}");
            }
        }
    }
    let mut min_wp = f64::INFINITY;
    let mut min_seg = f64::INFINITY;
    for o in &s.obstacles {
        let grow = o.inflation + s.drones.radius;
        let half = [o.half_size[0] + grow, o.half_size[1] + grow];
        for i in 0..p.len() {
            min_wp = min_wp.min(box_distance([p[i][0], p[i][1]], o.center, half));
            if i + 1 < p.len() {
                min_seg = min_seg.min(segment_box_distance(
                    [p[i][0], p[i][1]],
                    [p[i + 1][0], p[i + 1][1]],
                    o.center,
                    half,
                ));
            }
        }
    }
    (min_wp, min_seg)
}

#[test]
fn improved_milp_on_paper_corridor() {
    let s = reference();
    let (leader, report) = solve(&s, &MilpOptions::default()).expect("solves");
    assert_eq!(report.status, MilpStatus::Optimal);
    assert!(report.mip_gap <= 1e-4, "gap {}", report.mip_gap);
    assert!(
        leader.arrival_step == 31 || leader.arrival_step == 32,
        "arrival at {}",
        leader.arrival_step
    );
    assert!((leader.arrival_time_s() - 12.0).abs() <= 0.4 + 1e-9);
    assert!(
        (0.95..=1.15).contains(&leader.d_safe),
        "d_safe {}",
        leader.d_safe
    );
    let (min_wp, min_seg) = check_leader(&s, &leader.p, &leader.v, leader.arrival_step);
    assert!(
        min_wp >= leader.d_safe - 1e-6,
        "waypoint clearance {min_wp}"
    );
    assert!(
        min_seg > 0.0,
        "a segment touches an inflated obstacle: {min_seg}"
    );
    assert_eq!(report.guard, SegmentGuard::StepMargin);
    // Nothing stands beyond the goal: after the last arrival step the
    // incumbent leaves, the velocities are fixed at the goal's.
    let last = report
        .coast_after
        .expect("the goal's continuation is clear");
    assert!(leader.arrival_step - 1 <= last && last < s.horizon.steps - 1);
    assert!(leader.v[last + 1..]
        .iter()
        .all(|v| *v == s.leader.goal_velocity));
}

/// The smoothness term is costed on the acceleration polytope's vertex
/// weights (λ_s·a_max·‖v_k‖₁ each); the objective HiGHS reports must be the
/// paper's J recomputed here from the returned velocities, λ_s Σ‖a_i‖₁ −
/// λ_safe d_safe + λ_f·(arrival step), on a corridor and a pillar field
/// (shared sides, where the model's d_safe is 0.29 m).
#[test]
fn the_objective_is_the_l1_smoothness_of_the_returned_velocities() {
    let (_, pillars) = ground::pillars::pillar_field(8, 5, false).expect("a field");
    for (name, s) in [("paper-corridor", reference()), ("pillars 8/5", pillars)] {
        let (leader, report) = solve(&s, &MilpOptions::default()).expect("solves");
        let dt = s.horizon.dt;
        let l1: f64 = leader
            .v
            .windows(2)
            .map(|w| {
                (0..3)
                    .map(|a| ((w[1][a] - w[0][a]) / dt).abs())
                    .sum::<f64>()
            })
            .sum();
        let j = s.milp.smooth_weight * l1 - s.milp.safety_weight * leader.d_safe
            + s.milp.fast_weight * leader.arrival_step as f64;
        assert!(
            (j - report.objective).abs() <= 1e-5 * report.objective.abs().max(1.0),
            "{name}: J recomputed {j} against the solver's {}",
            report.objective
        );
    }
}

/// A pillar 20 m beyond the goal, on its straight continuation: the leader
/// must swerve after arriving, so its velocities there must stay variables (a model
/// that fixed them at the goal's would be infeasible). The plan verifies,
/// and it does leave the straight line, so the case is exercised.
#[test]
fn a_pillar_beyond_the_goal_keeps_the_leader_flying_after_arrival() {
    let mut s = paper_limits_with(
        "[[obstacles]]\ncenter = [3.0, 60.0]\nhalf_size = [0.5, 0.5]\ninflation = 0.2\n",
    );
    // Early arrival pays more than the swerve after it costs (at the default
    // weight the leader would rather arrive at the last waypoint).
    s.milp.fast_weight *= 10.0;
    let (leader, report) = solve(&s, &MilpOptions::default()).expect("plans");
    // The incumbent's budget leaves 9 early arrival steps, so without the
    // pillar the velocities after the last of them would be fixed.
    assert!(report.arrival_steps < s.horizon.arrival_window);
    assert_eq!(
        report.coast_after, None,
        "the pillar stands on the continuation"
    );
    let verified = ground::verify::verify(&s, &leader).expect("verifies");
    assert!(verified.min_waypoint_clearance >= leader.d_safe - 1e-6);
    let j = leader.arrival_step - 1;
    let off_line = leader.p[j..]
        .iter()
        .map(|p| (p[0] - s.leader.goal[0]).abs())
        .fold(0.0, f64::max);
    assert!(
        off_line > 0.5,
        "after arrival the leader stays within {off_line} m of the goal's line ({:?})",
        report.status
    );
}

#[test]
fn basic_milp_arrives_last_and_keeps_less_margin() {
    // The basic model has no warm start and takes ~3.5 s alone.
    let s = reference();
    let (improved, _) = solve(&s, &MilpOptions::default()).expect("improved solves");
    let basic_opts = MilpOptions {
        basic: true,
        ..MilpOptions::default()
    };
    let (basic, report) = solve(&s, &basic_opts).expect("basic solves");
    assert_eq!(report.status, MilpStatus::Optimal);
    assert_eq!(basic.arrival_step, s.horizon.steps);
    let (min_wp, min_seg) = check_leader(&s, &basic.p, &basic.v, basic.arrival_step);
    assert!(min_seg >= -1e-9, "basic segment inside an obstacle");
    assert!(
        min_wp < improved.d_safe,
        "basic keeps {min_wp} m, improved {}",
        improved.d_safe
    );
}

#[test]
fn shared_sides_guard_keeps_whole_segments_at_d_safe() {
    let s = reference();
    let opts = MilpOptions {
        guard: SegmentGuard::SharedSides,
        ..MilpOptions::default()
    };
    let (leader, report) = solve(&s, &opts).expect("solves");
    assert_eq!(report.status, MilpStatus::Optimal);
    let (_, min_seg) = check_leader(&s, &leader.p, &leader.v, leader.arrival_step);
    assert!(
        min_seg >= leader.d_safe - 1e-3,
        "segment clearance {min_seg} < d_safe {}",
        leader.d_safe
    );
}

/// The free-space cells and the bounds drawn from the incumbent's objective
/// are exact reformulations: the per-obstacle sides with feasibility bounds
/// only (the formulation before them) reach the same optimum.
#[test]
fn cells_and_tightened_bounds_keep_the_optimum() {
    let s = reference();
    let (fast, rf) = solve(&s, &MilpOptions::default()).expect("default solves");
    assert_eq!(rf.status, MilpStatus::Optimal);
    assert_eq!(rf.obstacle_form, ObstacleForm::Cells);
    assert!(
        rf.arrival_steps < s.horizon.arrival_window,
        "the incumbent drops late arrival steps"
    );
    for (sides, no_cutoff) in [(true, true), (true, false), (false, true)] {
        let opts = MilpOptions {
            sides,
            cutoff: !no_cutoff,
            ..MilpOptions::default()
        };
        let (slow, rs) = solve(&s, &opts).expect("variant solves");
        assert_eq!(rs.status, MilpStatus::Optimal);
        assert_eq!(
            rs.obstacle_form,
            if sides {
                ObstacleForm::Sides
            } else {
                ObstacleForm::Cells
            }
        );
        let name = format!("sides {sides}, no cutoff {no_cutoff}");
        assert_within_gap(&s, rs.objective, rf.objective, &name);
        assert_eq!(fast.arrival_step, slow.arrival_step);
        assert!((fast.d_safe - slow.d_safe).abs() < 1e-3);
    }
}

/// Every box, the arrival steps and the d_safe bound drawn from an objective
/// U contain an optimum found without them.
#[test]
fn tightened_bounds_contain_an_independent_optimum() {
    let s = reference();
    let opts = MilpOptions {
        sides: true,
        cutoff: false,
        ..MilpOptions::default()
    };
    let (leader, report) = solve(&s, &opts).expect("solves");
    let d_lower = s.limits.v_max * s.horizon.dt / 2.0;
    let b = ground::milp::bounds::bounds(
        &s,
        &s.inflated_obstacles(),
        false,
        d_lower,
        Some(report.objective),
    )
    .expect("bounds");
    assert!(b.arrival_steps.contains(&(leader.arrival_step - 1)));
    assert!(b.arrival_steps.len() < s.horizon.arrival_window);
    assert!(
        leader.d_safe <= b.d_range.1 + 1e-9,
        "d_safe {} above the bound {}",
        leader.d_safe,
        b.d_range.1
    );
    for (i, bx) in b.boxes.iter().enumerate() {
        for a in 0..3 {
            let tol = 1e-6;
            assert!(
                bx.p[a].lo - tol <= leader.p[i][a] && leader.p[i][a] <= bx.p[a].hi + tol,
                "waypoint {i} axis {a}: {} not in {:?}",
                leader.p[i][a],
                bx.p[a]
            );
            assert!(
                bx.u[a].lo - tol <= leader.v[i][a] && leader.v[i][a] <= bx.u[a].hi + tol,
                "velocity {i} axis {a}: {} not in {:?}",
                leader.v[i][a],
                bx.u[a]
            );
        }
    }
}

/// The reference scenario with its walls replaced: the part before the
/// first `[[obstacles]]`, then `walls` as (centre, half size), inflated 0.2 m.
fn with_walls(walls: &[([f64; 2], [f64; 2])]) -> Scenario {
    let path = reference_scenario();
    let text = std::fs::read_to_string(&path).expect("reads");
    let mut text = text
        .split("[[obstacles]]")
        .next()
        .expect("head")
        .to_string();
    for (c, h) in walls {
        text.push_str(&format!(
            "[[obstacles]]\ncenter = [{}, {}]\nhalf_size = [{}, {}]\ninflation = 0.2\n\n",
            c[0], c[1], h[0], h[1]
        ));
    }
    let mut s = Scenario::from_toml(&text, &path).expect("valid scenario");
    s.milp.time_limit_s = TEST_BUDGET_S;
    s
}

/// Two more corridors, each solved by the default and by the formulation
/// before cells and incumbent bounds: the same optimum. The first bounds
/// d_safe by a band every path crosses, and the optimum sits on that bound;
/// in the second, two walls one above the other (3 m apart) reorder their
/// edges within d_safe's range, so the cells do not apply and the default
/// passes each wall on a side (every trajectory provably advances north).
#[test]
fn other_corridors_reach_the_same_optimum_either_way() {
    let narrow = with_walls(&[
        ([-7.5, 12.5], [5.0, 3.5]),
        ([7.0, 12.5], [5.0, 3.5]),
        ([-5.5, 20.0], [5.0, 4.0]),
        ([8.0, 20.0], [5.0, 4.0]),
    ]);
    let stacked = with_walls(&[
        ([-5.0, 12.0], [4.0, 2.0]),
        ([-5.0, 18.0], [4.0, 1.5]),
        ([7.0, 15.0], [4.0, 5.0]),
    ]);
    for (name, s, form) in [
        ("narrow", narrow, ObstacleForm::Cells),
        ("stacked", stacked, ObstacleForm::Passes),
    ] {
        let (a, ra, _) = same_optimum_as_sides(&s, name, SegmentGuard::StepMargin);
        assert_eq!(ra.obstacle_form, form, "{name}");
        assert!(a.d_safe <= ra.d_safe_upper + 1e-9, "{name}");
        if name == "narrow" {
            assert!(
                (ra.d_safe_upper - a.d_safe).abs() < 1e-6,
                "the crossing bound {} is the optimum's d_safe {}",
                ra.d_safe_upper,
                a.d_safe
            );
        }
    }
}

/// Solves `s` with `guard` by default and by the paper's sides without the
/// incumbent's bounds and without the bounds from grown obstacles that
/// wall the way off (nor the pair rows that come with them), and with the
/// acceleration limit as facet rows and |a| rows instead of the default's
/// vertex combinations costed by their L1 norms, and with every velocity
/// after the last arrival step a variable (the default fixes them at the
/// goal's where the goal's continuation is clear): both proven
/// optimal, the same objective (within the relative gap) and arrival step,
/// and the default's plan clear by the test's own distances. Returns the
/// default's trajectory and report, and the sides' report.
fn same_optimum_as_sides(
    s: &Scenario,
    name: &str,
    guard: SegmentGuard,
) -> (
    ground::milp::LeaderTrajectory,
    ground::milp::MilpReport,
    ground::milp::MilpReport,
) {
    let default = MilpOptions {
        guard,
        ..MilpOptions::default()
    };
    let (a, ra) = solve(s, &default).expect("default solves");
    let old = MilpOptions {
        guard,
        sides: true,
        cutoff: false,
        walls: false,
        accel_facets: true,
        coast: false,
        ceiling: false,
        ..MilpOptions::default()
    };
    let (b, rb) = solve(s, &old).expect("old formulation solves");
    assert_eq!(ra.status, MilpStatus::Optimal, "{name}");
    assert_eq!(rb.status, MilpStatus::Optimal, "{name}");
    assert_within_gap(s, rb.objective, ra.objective, name);
    assert_eq!(a.arrival_step, b.arrival_step, "{name}");
    assert_eq!(rb.obstacle_form, ObstacleForm::Sides, "{name}");
    let (min_wp, min_seg) = check_leader(s, &a.p, &a.v, a.arrival_step);
    assert!(min_wp >= a.d_safe - 1e-6 && min_seg > 0.0, "{name}");
    (a, ra, rb)
}

/// The paper's start, goal and limits with `obstacles` (TOML) instead of the
/// corridor.
fn paper_limits_with(obstacles: &str) -> Scenario {
    let base = reference_text();
    let head = base
        .split("[[obstacles]]")
        .next()
        .expect("the reference text");
    let mut s = Scenario::from_toml(
        &format!("{head}{obstacles}"),
        std::path::Path::new("t.toml"),
    )
    .expect("valid scenario");
    s.milp.time_limit_s = TEST_BUDGET_S;
    s
}

/// A straight corridor whose optimum accelerates at exactly a_max: it used to
/// come back 3e-16 m/s² over the limit and be refused by the verifier.
#[test]
fn a_straight_corridor_at_the_acceleration_limit_plans_and_verifies() {
    let mut s = paper_limits_with(
        "[[obstacles]]\ncenter = [-8.0, 20.0]\nhalf_size = [5.0, 15.0]\ninflation = 0.2\n\
         [[obstacles]]\ncenter = [8.0, 20.0]\nhalf_size = [5.0, 15.0]\ninflation = 0.2\n",
    );
    s.leader.goal = [0.0, 40.0, 2.0];
    let (leader, report) = solve(&s, &MilpOptions::default()).expect("plans");
    assert_eq!(report.status, MilpStatus::Optimal);
    let verified = ground::verify::verify(&s, &leader).expect("verifies");
    assert!(verified.max_accel <= s.limits.a_max, "{verified:?}");
    // The optimum does use the limit: the margin is 1e-5 of it, no more.
    assert!(
        verified.max_accel > s.limits.a_max * (1.0 - 1e-4),
        "{verified:?}"
    );
}

/// A start at the speed limit is no reason to refuse: no facet applies to the
/// fixed start waypoint.
#[test]
fn a_start_at_the_speed_limit_plans() {
    let mut s = paper_limits_with("");
    s.leader.start_velocity = [0.0, 4.0, 0.0];
    s.leader.goal_velocity = [0.0, 4.0, 0.0];
    let (leader, _) = solve(&s, &MilpOptions::default()).expect("plans");
    ground::verify::verify(&s, &leader).expect("verifies");
}

/// A pillar just before the goal leaves no trajectory at the paper's limits;
/// the reach boxes prove it before HiGHS runs, and the message names it.
#[test]
fn a_pillar_before_the_goal_is_proven_infeasible_and_named() {
    let s = paper_limits_with(
        "[[obstacles]]\ncenter = [-2.0, 15.0]\nhalf_size = [0.5, 0.5]\ninflation = 0.2\n\
         [[obstacles]]\ncenter = [3.0, 37.0]\nhalf_size = [0.5, 0.5]\ninflation = 0.2\n",
    );
    match solve(&s, &MilpOptions::default()) {
        Err(ground::milp::MilpError::Infeasible { likely_cause }) => {
            assert!(likely_cause.contains("obstacles[1]"), "{likely_cause}");
        }
        other => panic!("expected infeasible, got {other:?}"),
    }
    // Without that pillar the same map plans.
    let s = paper_limits_with(
        "[[obstacles]]\ncenter = [-2.0, 15.0]\nhalf_size = [0.5, 0.5]\ninflation = 0.2\n",
    );
    solve(&s, &MilpOptions::default()).expect("plans without the blocking pillar");
}

/// Pillar fields (`ground::pillars`) where the default uses the passing form
/// for every pillar: the same optimum as the paper's four sides per pillar
/// without the incumbent's bounds, and the plan keeps clear by the test's
/// own distances. Seed 1 keeps the step margin; on seed 5 it finds nothing
/// and the shared sides solve.
#[test]
fn pillar_fields_reach_the_sides_optimum_with_passes() {
    for (count, seed, guard) in [
        (8, 1, SegmentGuard::StepMargin),
        (8, 5, SegmentGuard::SharedSides),
    ] {
        let (_, mut s) = ground::pillars::pillar_field(count, seed, false).expect("a field");
        s.milp.time_limit_s = TEST_BUDGET_S;
        let name = format!("{count} pillars, seed {seed}");
        let (_, ra, rb) = same_optimum_as_sides(&s, &name, SegmentGuard::StepMargin);
        assert_eq!((ra.guard, rb.guard), (guard, guard), "{name}");
        assert_eq!(ra.obstacle_form, ObstacleForm::Passes, "{name}");
        assert!(
            ra.binaries < rb.binaries,
            "{name}: {} against {}",
            ra.binaries,
            rb.binaries
        );
    }
}

/// Pillar fields where slices of d_safe's range above the optimum's margin
/// are proven empty before the search (docs/method.md, item 5f): two under
/// the step margin, one under shared sides. The bound on d_safe falls by
/// more than 0.2 m (measured: 2.16 → 1.41, 2.16 → 1.38 and 1.33 → 0.75 m),
/// the optimum is the one the solve without the slices proves, and the
/// plan keeps clear by the test's own distances.
#[test]
fn slices_proven_empty_lower_d_safe_and_keep_the_optimum() {
    for (count, seed) in [(8, 2), (12, 2), (12, 3)] {
        let (_, mut s) = ground::pillars::pillar_field(count, seed, false).expect("a field");
        s.milp.time_limit_s = TEST_BUDGET_S;
        let name = format!("{count} pillars, seed {seed}");
        let (a, ra) = solve(&s, &MilpOptions::default()).expect("solves with the slices");
        let without = MilpOptions {
            ceiling: false,
            ..MilpOptions::default()
        };
        let (_, rb) = solve(&s, &without).expect("solves without the slices");
        assert_eq!(ra.status, MilpStatus::Optimal, "{name}");
        assert_eq!(rb.status, MilpStatus::Optimal, "{name}");
        assert_within_gap(&s, rb.objective, ra.objective, &name);
        assert!(ra.d_safe_slices > 0 && rb.d_safe_slices == 0, "{name}");
        assert!(
            ra.d_safe_upper < rb.d_safe_upper - 0.2,
            "{name}: {} against {}",
            ra.d_safe_upper,
            rb.d_safe_upper
        );
        assert!(a.d_safe <= ra.d_safe_upper + 1e-9, "{name}");
        let (wp, seg) = check_leader(&s, &a.p, &a.v, a.arrival_step);
        assert!(
            wp >= a.d_safe - 1e-6 && seg >= -1e-9,
            "{name}: {wp} {seg} {}",
            a.d_safe
        );
    }
}

/// Two 20-pillar fields where no shortest-path guide fits the limits and
/// the feasibility models find nothing within the default budget
/// (measured: seed 3 none in 5 s, the first after 48 s with 60 s allowed;
/// seed 4 none in 120 s, the first after 482 s): the lattice's guide gives
/// a first trajectory, and what the solve returns within the default 5 s
/// keeps clear and within the limits by the test's own check. Seed 4 gets
/// through only on a slow weave (arrival after 22 s for the 40 m that the
/// start's pace covers in 11.4 s).
#[test]
fn dense_pillar_fields_plan_within_the_default_budget() {
    for seed in [3, 4] {
        let (_, s) = ground::pillars::pillar_field(20, seed, false).expect("a field");
        assert_eq!(s.milp.time_limit_s, 5.0);
        let (t, r) = solve(&s, &MilpOptions::default()).expect("a trajectory");
        assert!(
            matches!(r.status, MilpStatus::Optimal | MilpStatus::TimeLimit),
            "seed {seed}: {:?}",
            r.status
        );
        assert_eq!(r.guard, SegmentGuard::SharedSides, "seed {seed}");
        assert!(r.first_s.is_some(), "seed {seed}");
        let (wp, seg) = check_leader(&s, &t.p, &t.v, t.arrival_step);
        assert!(
            wp >= t.d_safe - 1e-6 && seg >= -1e-9,
            "seed {seed}: {wp} {seg} {}",
            t.d_safe
        );
    }
}

/// Two pairs of pillars across the path under the shared-sides guard,
/// where the default ties d_safe to the sides each pair is passed on and
/// bounds it by where grown pillars wall the way off: the same optimum as
/// the paper's sides without either, by the test's own distances.
#[test]
fn pillar_pairs_under_shared_sides_keep_the_sides_optimum() {
    let pillar = |x: f64, y: f64| {
        format!("[[obstacles]]\ncenter = [{x}, {y}]\nhalf_size = [0.5, 0.5]\ninflation = 0.2\n")
    };
    let s = paper_limits_with(
        &[(-1.5, 12.0), (1.2, 12.3), (1.0, 26.0), (3.8, 26.0)]
            .map(|(x, y)| pillar(x, y))
            .concat(),
    );
    let (a, ra, _) = same_optimum_as_sides(&s, "pillar pairs", SegmentGuard::SharedSides);
    assert_eq!(ra.obstacle_form, ObstacleForm::Passes);
    let (min_wp, min_seg) = check_leader(&s, &a.p, &a.v, a.arrival_step);
    assert!(
        min_wp >= a.d_safe - 1e-6 && min_seg >= a.d_safe - 1e-6,
        "{min_wp} {min_seg}"
    );
}

/// A wall drawn as overlapping rectangles across everything the leader can
/// reach: infeasible at once, and the message names the rectangles.
#[test]
fn a_wall_of_overlapping_rectangles_is_proven_infeasible_and_named() {
    let wall: String = [-24.0, -12.0, 0.0, 12.0, 24.0]
        .map(|x| {
            format!(
                "[[obstacles]]\ncenter = [{x}, 20.0]\nhalf_size = [6.5, 0.5]\ninflation = 0.2\n"
            )
        })
        .concat();
    let s = paper_limits_with(&wall);
    match solve(&s, &MilpOptions::default()) {
        Err(ground::milp::MilpError::Infeasible { likely_cause }) => {
            for k in 0..5 {
                assert!(
                    likely_cause.contains(&format!("obstacles[{k}]")),
                    "{likely_cause}"
                );
            }
            assert!(
                likely_cause.contains("across the whole way"),
                "{likely_cause}"
            );
        }
        other => panic!("expected infeasible, got {other:?}"),
    }
}
