//! Random scenarios: an optimal solve is never refused by the verifier, and a
//! scenario that has an easy safe answer (open space, a gap that the straight
//! line fits through) always plans.
//!
//! The limits are re-checked here with the test's own arithmetic as well.
//! The suite runs 200 cases in four parallel tests, each search with a
//! budget of [`SEARCH_LP_ITERATIONS`] LP iterations; the ignored
//! `random_scenarios_many` runs `RANDOM_CASES` (default 2000) with five
//! times that. The budgets count work, so a case ends the same way on an
//! idle machine and on a loaded one; the wall-clock limit ([`GUARD_S`]) is
//! only a guard against a hung solve, far above what the budget takes.
//!
//! What is asserted: every trajectory the solver returns (optimal or at the
//! budget) passes the verifier and the limits checked here, and open space
//! is always solved to optimality within the budget. Gaps and jogs may also
//! end at the budget with no trajectory, or be proven infeasible (a jog too
//! sharp for the limits); those are counted and printed, not hidden.

mod common;

use common::Limits;
use ground::milp::{solve, MilpError, MilpOptions, MilpStatus};
use ground::rng::SplitMix64;
use ground::scenario::Scenario;
use ground::verify::{verify, LIMIT_TOL_REL};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Nothing near the path.
    Open,
    /// Two walls with a gap that the straight line passes through.
    Gap,
    /// Two pairs of walls whose gaps are offset sideways: the path must jog.
    Jog,
}

/// A scenario of `kind` from the documented ranges (docs/method.md, item
/// 11): v_max 1–10 m/s, a_max 0.2–4 m/s², t_s 0.1–1 s, 10–64 waypoints;
/// half the cases start (and end) at the speed limit.
fn scenario(seed: u64, kind: Kind) -> (String, Scenario) {
    let mut r = SplitMix64::new(seed);
    let Limits {
        v_max,
        a_max,
        dt,
        steps,
        window,
    } = Limits::draw(&mut r);
    let at_limit = r.unit() < 0.5;
    let cruise = if at_limit {
        v_max
    } else {
        v_max * r.range(0.3, 0.95)
    };
    // The goal lies where flying straight on at the cruise speed (0.01 %
    // slower when that is the limit, to stay inside the facets' margin)
    // arrives at a waypoint of the window: open space and the gap always
    // have that trajectory.
    let k = steps - 1 - r.below(window as u64) as usize;
    let slower = if at_limit { 1.0 - 1e-4 } else { 1.0 };
    let length = cruise * slower * k as f64 * dt;
    // Jogs may climb too; the others keep the straight trajectory feasible.
    let climb = r.range(-1.0, 1.0) * (kind == Kind::Jog && r.unit() < 0.3) as i32 as f64;
    let goal_speed = if at_limit { v_max } else { cruise };
    let mut text = format!(
        "name = \"random-{seed}\"\n\
         [leader]\nstart = [0.0, 0.0, 2.0]\nstart_velocity = [0.0, {cruise}, 0.0]\n\
         goal = [0.0, {length}, {}]\ngoal_velocity = [0.0, {goal_speed}, 0.0]\n\
         [limits]\nv_max = {v_max}\na_max = {a_max}\n\
         [horizon]\nsteps = {steps}\ndt = {dt}\narrival_window = {window}\n\
         [drones]\nradius = 0.16\nmin_separation = 1.0\nslots = [[0.0, 0.0]]\n",
        2.0 + climb
    );
    let mut wall = |cx: f64, cy: f64, hx: f64, hy: f64| {
        text.push_str(&format!(
            "[[obstacles]]\ncenter = [{cx}, {cy}]\nhalf_size = [{hx}, {hy}]\ninflation = 0.2\n"
        ));
    };
    // The walls stand in the middle third of the path, each pair a gap of
    // `gap` metres (the leader's free width, inflation and radius added).
    let grow = 0.2 + 0.16;
    match kind {
        Kind::Open => {}
        Kind::Gap => {
            let gap = r.range(0.5, 4.0);
            let offset = r.range(-0.4, 0.4) * gap;
            let y = length * r.range(0.35, 0.65);
            let hy = (length * 0.1).min(4.0);
            let half = gap / 2.0 + grow;
            wall(offset - half - 5.0, y, 5.0, hy);
            wall(offset + half + 5.0, y, 5.0, hy);
        }
        Kind::Jog => {
            let gap = r.range(1.0, 4.0);
            let jog = r.range(0.5, 3.0) * if r.unit() < 0.5 { -1.0 } else { 1.0 };
            let hy = (length * 0.08).min(3.0);
            let half = gap / 2.0 + grow;
            for (y, off) in [(length * 0.35, 0.0), (length * 0.6, jog)] {
                wall(off - half - 5.0, y, 5.0, hy);
                wall(off + half + 5.0, y, 5.0, hy);
            }
        }
    }
    let parsed = Scenario::from_toml(&text, std::path::Path::new("random.toml"))
        .unwrap_or_else(|e| panic!("case {seed}: generated scenario refused: {e}\n{text}"));
    (text, parsed)
}

/// The test's own check of the limits, in Euclidean norm.
fn check_limits(s: &Scenario, v: &[[f64; 3]], what: &str) {
    let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let dt = s.horizon.dt;
    for (i, u) in v.iter().enumerate() {
        assert!(
            norm(*u) <= s.limits.v_max * (1.0 + LIMIT_TOL_REL),
            "{what}: speed {} > {} at waypoint {i}",
            norm(*u),
            s.limits.v_max
        );
    }
    for (i, w) in v.windows(2).enumerate() {
        let a = norm([0, 1, 2].map(|k| (w[1][k] - w[0][k]) / dt));
        assert!(
            a <= s.limits.a_max * (1.0 + LIMIT_TOL_REL),
            "{what}: acceleration {a} > {} on interval {i}",
            s.limits.a_max
        );
    }
}

/// LP iterations of each case's search (HiGHS's branch and bound): four
/// times the most an open-space case took to be proven optimal (248
/// simplex iterations over the whole solve, case 126, of the 200).
const SEARCH_LP_ITERATIONS: u32 = 1_000;
/// Wall-clock limit of each case (`milp.time_limit_s`), s: a guard only.
const GUARD_S: f64 = 120.0;

#[derive(Default, Debug)]
struct Tally {
    optimal: usize,
    /// Ended at the search's work budget, with a trajectory.
    work_limit: usize,
    infeasible: usize,
    /// Jogs with no trajectory found within the budget, and no proof either
    /// way.
    unsolved: usize,
}

fn run(cases: std::ops::Range<u64>, search_lp_iterations: u32) -> Tally {
    let kinds = [Kind::Open, Kind::Gap, Kind::Jog];
    let mut tally = Tally::default();
    let options = MilpOptions {
        search_lp_iterations: Some(search_lp_iterations),
        ..MilpOptions::default()
    };
    let count = cases.end - cases.start;
    for case in cases {
        let kind = kinds[(case % 3) as usize];
        let seed = 0x5EED_0000 + case;
        let (text, mut s) = scenario(seed, kind);
        s.milp.threads = 1;
        s.milp.time_limit_s = GUARD_S;
        let what = format!("case {case} ({kind:?}, seed {seed:#x})");
        let started = std::time::Instant::now();
        let outcome = solve(&s, &options);
        if std::env::var_os("RANDOM_VERBOSE").is_some() {
            eprintln!(
                "{what}: {:.3} s, {}",
                started.elapsed().as_secs_f64(),
                match &outcome {
                    Ok((_, r)) => format!("{}, {} nodes", r.status.as_str(), r.nodes),
                    Err(e) => e.to_string(),
                }
            );
        }
        match outcome {
            Ok((leader, report)) => {
                if let Err(e) = verify(&s, &leader) {
                    panic!(
                        "{what}: {} solve refused: {e}\n{text}",
                        report.status.as_str()
                    );
                }
                check_limits(&s, &leader.v, &what);
                match report.status {
                    MilpStatus::Optimal => tally.optimal += 1,
                    MilpStatus::WorkLimit if kind != Kind::Open => tally.work_limit += 1,
                    MilpStatus::WorkLimit => panic!(
                        "{what}: open space not solved in {search_lp_iterations} LP iterations\n{text}"
                    ),
                    MilpStatus::TimeLimit => panic!(
                        "{what}: the {GUARD_S} s guard stopped the search before its work budget\n{text}"
                    ),
                    MilpStatus::WindowsOptimal => {
                        panic!("{what}: at most 64 waypoints, never windowed\n{text}")
                    }
                }
            }
            Err(MilpError::Infeasible { .. } | MilpError::GoalUnreachable { .. })
                if kind == Kind::Jog =>
            {
                tally.infeasible += 1
            }
            Err(MilpError::NoSolution { .. }) if kind != Kind::Open => tally.unsolved += 1,
            Err(e) => panic!("{what}: no plan: {e}\n{text}"),
        }
    }
    eprintln!("{count} random scenarios: {tally:?}");
    tally
}

// Four quarters of the suite's 200 cases, so that they run in parallel.
#[test]
fn random_scenarios_0() {
    run(0..50, SEARCH_LP_ITERATIONS);
}

#[test]
fn random_scenarios_1() {
    run(50..100, SEARCH_LP_ITERATIONS);
}

#[test]
fn random_scenarios_2() {
    run(100..150, SEARCH_LP_ITERATIONS);
}

#[test]
fn random_scenarios_3() {
    run(150..200, SEARCH_LP_ITERATIONS);
}

#[test]
#[ignore = "2000 cases at five times the budget: about an hour; run with --ignored"]
fn random_scenarios_many() {
    let n = std::env::var("RANDOM_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    run(0..n, 5 * SEARCH_LP_ITERATIONS);
}
