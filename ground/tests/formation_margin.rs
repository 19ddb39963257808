//! The MILP plans with the d_safe the formation needs (issue 32, item 3):
//! on pillar fields where the leader's best path squeezes between pillars
//! too close for four drones, the planner either finds a path the formation
//! fits, or says that none keeps its margin, instead of handing the path to
//! the formation stage to refuse.
//!
//! Every search gets a budget of LP iterations, so a field ends the same
//! way on an idle machine and on a loaded one; the time limit is a guard.

use ground::formation::problem::Problem;
use ground::milp::{solve, MilpOptions};
use ground::pipeline::{plan, PlanError};
use ground::scenario::Scenario;

/// LP iterations of each search.
const SEARCH_LP_ITERATIONS: u32 = 20_000;

fn field(pillars: usize, seed: u64) -> Scenario {
    let (_, mut s) = ground::pillars::pillar_field(pillars, seed, false).expect("a field");
    s.milp.time_limit_s = 120.0;
    s.milp.threads = 1;
    s
}

fn options() -> MilpOptions {
    MilpOptions {
        search_lp_iterations: Some(SEARCH_LP_ITERATIONS),
        ..MilpOptions::default()
    }
}

/// The least d_safe at which the test's own capacity check (the formation
/// stage's `Problem`) admits the drones: bisection on its verdict.
fn admitted_from(s: &Scenario) -> f64 {
    let d = &s.drones;
    let fits =
        |w: f64| Problem::new(d.slots.clone(), w, d.l_max(), d.min_separation, d.radius).is_ok();
    let (mut lo, mut hi) = (1e-6, 10.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if fits(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi + d.lateral_margin
}

#[test]
fn a_field_whose_best_path_is_too_tight_plans_a_wider_one() {
    let s = field(12, 7);
    // Without the bound the optimum squeezes below what four drones need,
    // so the formation stage would refuse it.
    let (free, _) = solve(&s, &options()).expect("a path without the bound");
    let need = admitted_from(&s);
    assert!(
        free.d_safe < need,
        "free d_safe {} ≥ need {need}",
        free.d_safe
    );
    let planned = plan(s.clone(), &options()).expect("a plan the formation fits");
    let m = planned.margin;
    assert!((m.needed_m - need).abs() < 1e-6, "{} vs {need}", m.needed_m);
    assert!(planned.leader.d_safe >= m.used_m - 1e-6 && m.used_m >= m.needed_m);
    // The formation at the narrowest point stays inside its box, by the
    // test's own arithmetic.
    let lateral = planned.leader.d_safe - s.drones.lateral_margin;
    for g in &planned.formation.narrowest {
        assert!(g[0].abs() <= lateral + 1e-9, "{g:?} outside ±{lateral}");
    }
}

#[test]
fn a_field_with_no_path_wide_enough_says_so_with_the_margin() {
    let s = field(8, 5);
    let need = admitted_from(&s);
    match plan(s, &options()) {
        Err(e @ PlanError::Margin(_)) => {
            assert_eq!(e.exit_code(), 3);
            let PlanError::Margin(m) = &e else {
                unreachable!()
            };
            assert!((m.needed_m - need).abs() < 1e-6, "{e}");
            assert!(
                m.unbounded.is_some_and(|(d, fit)| d < need && fit < 4),
                "{e}"
            );
            assert!(m.cause.contains("infeasible"), "{e}");
            let text = e.to_string();
            assert!(
                text.starts_with(&format!("the formation needs d_safe ≥ {need:.3} m")),
                "{text}"
            );
        }
        other => panic!(
            "expected the margin refusal, got {:?}",
            other.map(|p| p.leader.d_safe)
        ),
    }
}
