//! Long horizons (docs/method.md, "Long horizons"): the 120- and 250-waypoint
//! corridors plan and verify, and the windowed decomposition against the
//! monolithic model where that one finishes. Trajectories are checked with
//! the test's own arithmetic (tests/common), not only the planner's
//! verifier.
//!
//! The timing targets (120 waypoints proven optimal in < 3 s, 250 in
//! < 10 s, 2 cores) are checked by the ignored `timing_targets` and by
//! `ground bench-long`, not by the timed suite: the machine is shared.

mod common;

use common::*;
use ground::milp::window::objective;
use ground::milp::{solve, LeaderTrajectory, MilpOptions, MilpReport, MilpStatus};
use ground::scenario::Scenario;

/// The scenario file, with a budget the solve finishes in even when the
/// tests share the cores with each other and other builds (these tests are
/// about the method's outcome; its time is `timing_targets`'s).
fn long_corridor(steps: usize) -> Scenario {
    let path = workspace_root().join(format!("scenarios/long-corridor-{steps}.toml"));
    let mut s = Scenario::load(&path).expect("long corridor loads");
    s.milp.time_limit_s = TEST_BUDGET_S;
    s
}

const TEST_BUDGET_S: f64 = 120.0;

/// Checks `leader` against the scenario from first principles: the fixed
/// start, the goal state at the arrival waypoint inside the arrival window,
/// the limits and the trapezoidal kinematics at every waypoint, and every
/// waypoint at least d_safe and every segment clear of the inflated
/// obstacles.
fn check(s: &Scenario, leader: &LeaderTrajectory) {
    let (p, v) = (&leader.p, &leader.v);
    let n = s.horizon.steps;
    let dt = s.horizon.dt;
    assert_eq!(p.len(), n);
    assert_eq!(v.len(), n);
    let diff = |a: [f64; 3], b: [f64; 3]| norm(&[a[0] - b[0], a[1] - b[1], a[2] - b[2]]);
    assert!(diff(p[0], s.leader.start) < 1e-9, "start {:?}", p[0]);
    assert!(diff(v[0], s.leader.start_velocity) < 1e-9);
    let j = leader.arrival_step;
    assert!(
        (n - s.horizon.arrival_window + 1..=n).contains(&j),
        "arrival {j}"
    );
    assert!(diff(p[j - 1], s.leader.goal) < 1e-4, "goal {:?}", p[j - 1]);
    assert!(diff(v[j - 1], s.leader.goal_velocity) < 1e-3);
    for i in 0..n {
        assert!(norm(&v[i]) <= s.limits.v_max * (1.0 + 1e-9), "speed at {i}");
        if i + 1 < n {
            let a: Vec<f64> = (0..3).map(|k| (v[i + 1][k] - v[i][k]) / dt).collect();
            assert!(norm(&a) <= s.limits.a_max * (1.0 + 1e-9), "accel at {i}");
            for k in 0..3 {
                let expect = p[i][k] + (v[i][k] + v[i + 1][k]) * dt / 2.0;
                assert!((p[i + 1][k] - expect).abs() < 1e-9, "kinematics at {i}");
            }
        }
    }
    for o in &s.obstacles {
        let grow = o.inflation + s.drones.radius;
        let half = [o.half_size[0] + grow, o.half_size[1] + grow];
        for i in 0..n {
            let q = [p[i][0], p[i][1]];
            assert!(
                box_distance(q, o.center, half) >= leader.d_safe - 1e-6,
                "waypoint {i} within d_safe"
            );
            if i + 1 < n {
                let d = segment_box_distance(q, [p[i + 1][0], p[i + 1][1]], o.center, half);
                assert!(d > 0.0, "segment {i} touches an obstacle");
            }
        }
    }
}

fn solve_ok(s: &Scenario) -> (LeaderTrajectory, MilpReport) {
    let (leader, report) = solve(s, &MilpOptions::default()).expect("solves");
    ground::verify::verify(s, &leader).expect("the verifier accepts it");
    check(s, &leader);
    (leader, report)
}

#[test]
fn the_120_waypoint_corridor_plans_and_verifies() {
    let s = long_corridor(120);
    let planned = ground::pipeline::plan(s.clone(), &MilpOptions::default()).expect("plans");
    check(&s, &planned.leader);
    let r = &planned.report;
    // A debug build may still reach the budget, and the plan must verify.
    if cfg!(not(debug_assertions)) {
        assert!(
            matches!(r.status, MilpStatus::Optimal | MilpStatus::WindowsOptimal),
            "status {:?}, gap {}",
            r.status,
            r.mip_gap
        );
        assert!(r.mip_gap <= s.milp.mip_rel_gap, "gap {}", r.mip_gap);
    }
    // The objective the report claims is J of the trajectory it returns.
    let j = objective(&s, &planned.leader);
    assert!(
        (j - r.objective).abs() <= 1e-6 * j.abs().max(1.0),
        "{j} vs {}",
        r.objective
    );
    let file = serde_json::to_value(planned.plan_file()).expect("plan.json");
    assert_eq!(file["milp"]["windows"].as_u64(), Some(r.windows as u64));
    assert_eq!(file["milp"]["status"], r.status.as_str());
}

/// The monolithic model and the windows on the same scenario, both with a
/// budget that lets them finish: the monolithic one proves its optimum, so
/// the stitched trajectory can be no better (less the gap), and it must be
/// within what docs/method.md states for the decomposition (0.1 %, same
/// arrival, d_safe within 2 cm).
fn compare(mut s: Scenario, window: usize) -> (f64, f64) {
    s.milp.time_limit_s = TEST_BUDGET_S;
    let mut mono = s.clone();
    mono.milp.window = Some(s.horizon.steps);
    let mut win = s;
    win.milp.window = Some(window);
    let (lm, rm) = solve_ok(&mono);
    let (lw, rw) = solve_ok(&win);
    assert_eq!(rm.status, MilpStatus::Optimal, "monolithic {rm:?}");
    assert_eq!(rm.windows, 1);
    assert_eq!(rw.status, MilpStatus::WindowsOptimal, "windowed {rw:?}");
    assert!(rw.windows > 1, "{} windows", rw.windows);
    let (jm, jw) = (objective(&mono, &lm), objective(&win, &lw));
    assert!(
        (jm - rm.objective).abs() <= 1e-6 * jm.abs(),
        "{jm} vs {rm:?}"
    );
    assert!(
        (jw - rw.objective).abs() <= 1e-6 * jw.abs(),
        "{jw} vs {rw:?}"
    );
    let slack = rm.mip_gap.max(mono.milp.mip_rel_gap) * jm.abs() + 1e-6;
    assert!(
        jw >= jm - slack,
        "windows {jw} beat the proven optimum {jm}"
    );
    assert!(jw <= jm * (1.0 + 1e-3), "windows {jw}, monolithic {jm}");
    assert_eq!(lw.arrival_step, lm.arrival_step);
    assert!(
        (lw.d_safe - lm.d_safe).abs() <= 0.02,
        "d_safe {} vs {}",
        lw.d_safe,
        lm.d_safe
    );
    (jm, jw)
}

#[test]
fn windows_match_the_monolithic_optimum_on_120_waypoints() {
    let (jm, jw) = compare(long_corridor(120), ground::milp::window::DEFAULT_WINDOW);
    eprintln!("120 waypoints: monolithic {jm:.4}, windows {jw:.4}");
}

#[test]
fn windows_match_the_monolithic_optimum_on_the_paper_corridor() {
    let s = Scenario::load(&reference_scenario()).expect("reference scenario loads");
    let (jm, jw) = compare(s, 30);
    eprintln!("paper corridor: monolithic {jm:.4}, windows {jw:.4}");
}

/// The timing targets of issue 12 on the generated corridors (seeds 0–4):
/// median build + solve under 3 s at 120 waypoints, 10 s at 250, every plan
/// verified and every window optimal. Wall-clock on a shared machine: run
/// it on purpose (`cargo test -p ground --release --test milp_long --
/// --ignored`), with `uptime` beside it.
#[test]
#[ignore]
fn timing_targets() {
    for (steps, target_s) in [(120, 3.0), (250, 10.0)] {
        let mut times = Vec::new();
        for seed in 0..5 {
            let (_, s) = ground::long_corridor::long_corridor(steps, seed).expect("valid");
            let started = std::time::Instant::now();
            let (leader, report) = solve(&s, &MilpOptions::default()).expect("solves");
            times.push(started.elapsed().as_secs_f64());
            ground::verify::verify(&s, &leader).expect("verified");
            assert!(
                matches!(
                    report.status,
                    MilpStatus::Optimal | MilpStatus::WindowsOptimal
                ),
                "{steps} waypoints, seed {seed}: {report:?}"
            );
        }
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        eprintln!("{steps} waypoints: median {median:.3} s, all {times:?}");
        assert!(median < target_s, "{steps} waypoints: median {median:.3} s");
    }
}

#[test]
fn the_250_waypoint_corridor_is_windowed_and_verifies() {
    let s = long_corridor(250);
    let (leader, report) = solve_ok(&s);
    assert!(report.windows > 1, "{} windows", report.windows);
    if cfg!(not(debug_assertions)) {
        assert_eq!(report.status, MilpStatus::WindowsOptimal, "{report:?}");
    }
    let j = objective(&s, &leader);
    assert!((j - report.objective).abs() <= 1e-6 * j.abs());
}

/// A budget too short for the windows: whatever comes back is verified.
/// At 1.5 s on this machine the reference is found and some windows run
/// out of time, so the known trajectory (previous window, then the
/// reference) finishes the plan (`time_limit`); on a slower or busier
/// machine the reference itself may not be found, which must be reported
/// as no solution, not as a refused or unchecked plan.
#[test]
fn a_windowed_solve_at_its_budget_returns_a_verified_plan() {
    let mut s = long_corridor(250);
    s.milp.time_limit_s = 1.5;
    match solve(&s, &MilpOptions::default()) {
        Ok((leader, report)) => {
            ground::verify::verify(&s, &leader).expect("the verifier accepts it");
            check(&s, &leader);
            assert!(
                matches!(
                    report.status,
                    MilpStatus::TimeLimit | MilpStatus::WindowsOptimal
                ),
                "{report:?}"
            );
            assert!(report.mip_gap.is_finite() && report.mip_gap <= 1.0);
            let j = objective(&s, &leader);
            assert!((j - report.objective).abs() <= 1e-6 * j.abs());
            eprintln!(
                "at 1.5 s: {} in {} windows, J {j:.4}",
                report.status.as_str(),
                report.windows
            );
        }
        Err(e) => assert!(
            matches!(e, ground::milp::MilpError::NoSolution { .. }),
            "{e}"
        ),
    }
}
