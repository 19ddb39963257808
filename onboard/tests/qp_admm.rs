//! The first-order re-solve (`qp::AdmmSolver`) against Clarabel on the
//! random set the interior-point method is checked on (`qp_reference.rs`:
//! seeds 1..=25, every drone), cold and warm after a shifted start state.
//!
//! Its acceptance is looser than the interior-point method's (it is a
//! first-order method stopped at ~1e-4 relative residuals, in f32) but the
//! hard constraints are not: the lateral strips and half-planes must hold
//! to 1e-5 m (f32 rounding of the rows), and the speed and acceleration
//! cones to 1e-9 (the slacks are set from the waypoints).
#![allow(clippy::needless_range_loop)]
#![cfg(feature = "std")]

use onboard::qp::check::{self, Candidate};
use onboard::qp::reference::solve_reference;
use onboard::qp::synthetic::Scenario;
use onboard::qp::{build_input, AdmmSolver, QpInput, Solution, Status};

/// Objective relative gap to Clarabel's.
const OBJECTIVE_REL: f64 = 2e-3;
/// Largest waypoint distance to Clarabel's (m).
const WAYPOINT_GAP: f64 = 0.02;
/// Lateral strips and half-planes (m).
const HARD_VIOLATION: f64 = 1e-5;
/// Speed and acceleration cones and slack bounds (m/s, m/s²).
const CONE_VIOLATION: f64 = 1e-9;

fn cand(s: &Solution) -> Candidate<'_> {
    Candidate {
        waypoints: &s.waypoints,
        speed_slack: &s.speed_slack,
        accel_slack: &s.accel_slack,
    }
}

#[derive(Debug, Default, Clone, Copy)]
struct Gaps {
    objective_rel: f64,
    waypoint: f64,
    hard: f64,
    cones: f64,
}

impl Gaps {
    fn max(self, o: Gaps) -> Gaps {
        Gaps {
            objective_rel: self.objective_rel.max(o.objective_rel),
            waypoint: self.waypoint.max(o.waypoint),
            hard: self.hard.max(o.hard),
            cones: self.cones.max(o.cones),
        }
    }
}

/// Status first, then the tolerances above: the gaps, or the first check
/// that failed.
fn agree(inp: &QpInput, ours: &Solution, reference: &Solution, what: &str) -> Result<Gaps, String> {
    let check = |ok: bool, why: String| if ok { Ok(()) } else { Err(why) };
    check(
        ours.status == Status::Solved,
        format!("{what}: ADMM {ours:?}"),
    )?;
    check(
        reference.status == Status::Solved,
        format!("{what}: Clarabel {:?}", reference.status),
    )?;
    let scale = reference.objective.abs().max(1.0);
    let objective_rel = (ours.objective - reference.objective).abs() / scale;
    let mut waypoint: f64 = 0.0;
    for w in 0..inp.n_waypoints {
        let (a, b) = (ours.waypoints[w], reference.waypoints[w]);
        waypoint = waypoint.max(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
    }
    let v = check::violations(inp, cand(ours));
    let g = Gaps {
        objective_rel,
        waypoint,
        hard: v.lateral.max(v.half_plane).max(v.start),
        cones: v.speed.max(v.accel).max(v.slack_bound),
    };
    check(
        g.objective_rel <= OBJECTIVE_REL,
        format!(
            "{what}: objective {} vs {} ({g:?})",
            ours.objective, reference.objective
        ),
    )?;
    check(g.waypoint <= WAYPOINT_GAP, format!("{what}: {g:?}"))?;
    check(g.hard <= HARD_VIOLATION, format!("{what}: {g:?} {v:?}"))?;
    check(g.cones <= CONE_VIOLATION, format!("{what}: {g:?} {v:?}"))?;
    // The reported objective is the paper's objective at the waypoints.
    let direct = check::objective(inp, cand(ours));
    check(
        direct == ours.objective,
        format!(
            "{what}: objective {direct} at the waypoints, {} reported",
            ours.objective
        ),
    )?;
    Ok(g)
}

/// [`agree`], or the test fails with its reason.
fn assert_agree(inp: &QpInput, ours: &Solution, reference: &Solution, what: &str) -> Gaps {
    agree(inp, ours, reference, what).unwrap_or_else(|why| panic!("{why}"))
}

/// The start state moved by `d` (m) in x and y: what a re-solve in flight
/// sees when the drone is off its trajectory.
fn shifted(inp: &QpInput, d: f64) -> QpInput {
    let mut moved = inp.clone();
    moved.start[0] += d;
    moved.start[1] -= 0.5 * d;
    moved
}

#[test]
fn random_instances_match_clarabel_cold_and_warm() {
    let (mut cold, mut warm) = (Gaps::default(), Gaps::default());
    let (mut it_cold, mut it_warm, mut it_max, mut problems) = (0u32, 0u32, 0u32, 0u32);
    let mut solver = AdmmSolver::with_default_settings();
    for seed in 1..=25u64 {
        let sc = Scenario::random(seed);
        for k in 0..sc.n_drones() {
            let what = format!("seed {seed} drone {k}");
            let mut inp = QpInput::empty();
            build_input(&sc.view(k), &mut inp).unwrap();
            solver.solve(&inp).unwrap();
            let ours = solver.solution().clone();
            let reference = solve_reference(&inp).unwrap();
            cold = cold.max(assert_agree(&inp, &ours, &reference, &what));
            it_cold += ours.iterations;

            let moved = shifted(&inp, 0.2);
            let factored = solver.factorisations();
            solver.resolve(&moved).unwrap();
            let again = solver.solution().clone();
            let reference = solve_reference(&moved).unwrap();
            warm = warm.max(assert_agree(
                &moved,
                &again,
                &reference,
                &format!("{what} warm"),
            ));
            // Same matrix: only a ρ rescale may refactor.
            let refactored = solver.factorisations() - factored;
            assert!(
                refactored <= solver.settings().max_rho_updates,
                "{what}: {refactored}"
            );
            it_warm += again.iterations;
            it_max = it_max.max(ours.iterations).max(again.iterations);
            problems += 1;
        }
    }
    eprintln!(
        "ADMM over {problems} problems: cold {cold:?}, {it_cold} iterations; \
         warm (start +0.2/-0.1 m) {warm:?}, {it_warm} iterations; most {it_max}"
    );
}

/// A warm re-solve of an unchanged problem reuses the factor and ends at
/// its first check.
#[test]
fn warm_resolve_of_the_same_problem_reuses_the_factor() {
    let sc = Scenario::reference();
    let mut inp = QpInput::empty();
    build_input(&sc.view(1), &mut inp).unwrap();
    let mut solver = AdmmSolver::with_default_settings();
    assert_eq!(solver.solve(&inp).unwrap(), Status::Solved);
    let cold = solver.solution().clone();
    let factored = solver.factorisations();
    assert_eq!(solver.resolve(&inp).unwrap(), Status::Solved);
    assert_eq!(solver.factorisations(), factored);
    assert_eq!(
        solver.solution().iterations,
        solver.settings().check_interval
    );
    eprintln!(
        "reference drone 1: cold {} iterations, {} factorisations",
        cold.iterations, factored
    );
}

/// An infeasible problem (two half-planes that exclude each other) ends
/// at the iteration cap, not as a solution.
#[test]
fn infeasible_problem_is_not_solved() {
    let sc = Scenario::reference();
    let mut inp = QpInput::empty();
    build_input(&sc.view(0), &mut inp).unwrap();
    inp.n_half_planes = 0;
    for (normal, offset) in [([0.0, 1.0], 50.0), ([0.0, -1.0], 50.0)] {
        inp.push_half_plane(onboard::qp::HalfPlane {
            waypoint: 10,
            normal,
            offset,
        })
        .unwrap();
    }
    let mut solver = AdmmSolver::with_default_settings();
    let st = solver.solve(&inp).unwrap();
    assert_eq!(st, Status::MaxIterations);
    assert!(solver.solution().objective.is_nan());
}

/// Iterations and worst gaps over the random set for other settings; it
/// fails, listing the cases, when the settings miss the acceptance above:
/// `RHO=0.1 ALPHA=1.6 EPS_REL=1e-4 MAX_RHO_UPDATES=4 cargo test --release
/// --features std --test qp_admm settings_sweep -- --ignored --nocapture`
#[test]
#[ignore]
fn settings_sweep() {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f32>().ok());
    let mut set = onboard::qp::AdmmSettings::default();
    set.rho = env("RHO").unwrap_or(set.rho);
    set.alpha = env("ALPHA").unwrap_or(set.alpha);
    set.eps_rel = env("EPS_REL").unwrap_or(set.eps_rel);
    set.eps_abs = env("EPS_ABS").unwrap_or(set.eps_abs);
    set.hard_margin = env("HARD_MARGIN").unwrap_or(set.hard_margin);
    set.check_interval = env("CHECK_INTERVAL").map_or(set.check_interval, |v| v as u32);
    set.max_rho_updates = env("MAX_RHO_UPDATES").map_or(set.max_rho_updates, |v| v as u32);
    let mut solver = AdmmSolver::new(set).unwrap();
    let (mut cold, mut warm) = (Gaps::default(), Gaps::default());
    let (mut it_cold, mut it_warm) = (0u32, 0u32);
    let mut failures: Vec<String> = Vec::new();
    for seed in 1..=25u64 {
        let sc = Scenario::random(seed);
        for k in 0..sc.n_drones() {
            let mut inp = QpInput::empty();
            build_input(&sc.view(k), &mut inp).unwrap();
            solver.solve(&inp).unwrap();
            let ours = solver.solution().clone();
            let r = solve_reference(&inp).unwrap();
            match agree(&inp, &ours, &r, &format!("seed {seed} drone {k} cold")) {
                Ok(g) => cold = cold.max(g),
                Err(why) => failures.push(why),
            }
            it_cold += ours.iterations;
            let moved = shifted(&inp, 0.2);
            solver.resolve(&moved).unwrap();
            let again = solver.solution().clone();
            let r = solve_reference(&moved).unwrap();
            match agree(&moved, &again, &r, &format!("seed {seed} drone {k} warm")) {
                Ok(g) => warm = warm.max(g),
                Err(why) => failures.push(why),
            }
            it_warm += again.iterations;
        }
    }
    eprintln!(
        "{set:?}\n  fails {}, cold {it_cold} it {cold:?}\n  warm {it_warm} it {warm:?}",
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "these settings miss the acceptance: {failures:#?}"
    );
}

/// A solve in slices (`start`, then `advance` a few iterations at a time,
/// as a node would per poll) is the same solve as in one call, bit for
/// bit, cold and warm.
#[test]
fn sliced_solve_is_the_one_shot_solve() {
    use onboard::qp::admm::{Progress, Start};
    let sc = Scenario::random(3);
    let mut inp = QpInput::empty();
    build_input(&sc.view(1), &mut inp).unwrap();
    let moved = shifted(&inp, 0.2);
    let mut whole = AdmmSolver::with_default_settings();
    let mut sliced = AdmmSolver::with_default_settings();
    for (input, start) in [(&inp, Start::Cold), (&moved, Start::Own)] {
        match start {
            Start::Cold => whole.solve(input).unwrap(),
            _ => whole.resolve(input).unwrap(),
        };
        sliced.start(input, start).unwrap();
        let mut polls = 0;
        let status = loop {
            polls += 1;
            match sliced.advance(input, 7) {
                Progress::Running { iterations } => assert_eq!(iterations, 7 * polls),
                Progress::Done(st) => break st,
            }
        };
        let (a, b) = (whole.solution(), sliced.solution());
        assert_eq!(status, Status::Solved);
        assert_eq!(a.status, b.status);
        assert_eq!(a.iterations, b.iterations);
        assert_eq!(a.waypoints, b.waypoints);
        assert_eq!(a.objective.to_bits(), b.objective.to_bits());
        let iterations = b.iterations;
        assert_eq!(polls, iterations.div_ceil(7));
        assert_eq!(sliced.advance(input, 7), Progress::Done(Status::Solved));
        eprintln!("{start:?}: {iterations} iterations in {polls} slices");
    }
}
