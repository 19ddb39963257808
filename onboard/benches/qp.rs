//! Per-drone trajectory QP: our embedded solver against Clarabel on the
//! reference corridor scenario (4 drones, N = 60, t_s = 0.4 s), in one run.
//!
//! `cargo bench -p onboard --features std --bench qp` (a plain `harness =
//! false` benchmark: medians of many timed solves with `std::time`). Set
//! `QP_BENCH_RUNS` to change the number of timed runs (default 200 for ours,
//! a quarter of that for Clarabel).
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use onboard::qp::check::{self, Candidate};
use onboard::qp::reference::ReferenceProblem;
use onboard::qp::synthetic::Scenario;
use onboard::qp::{build_input, AdmmSolver, QpInput, QpSolver, Settings, Solution, Status};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn max_waypoint_gap(inp: &QpInput, a: &Solution, b: &Solution) -> f64 {
    (0..inp.n_waypoints)
        .map(|w| {
            let (p, q) = (a.waypoints[w], b.waypoints[w]);
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

fn main() {
    let runs: usize = std::env::var("QP_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let sc = Scenario::reference();
    println!(
        "per-drone QP, reference corridor: {} drones, N = {}, dt = {} s; {runs} runs (ours), {} (Clarabel)",
        sc.n_drones(),
        sc.leader_p.len(),
        sc.dt,
        (runs / 4).max(5)
    );
    println!(
        "{:>5} {:>4} {:>5} {:>11} {:>11} {:>11} {:>11} {:>7} {:>9} {:>9} {:>9}",
        "drone",
        "vars",
        "rows",
        "ours[us]",
        "warm[us]",
        "clar[us]",
        "clar+b[us]",
        "speedup",
        "dobj_rel",
        "dwp[m]",
        "viol"
    );
    let mut solver = QpSolver::new(Settings::default()).unwrap();
    let (mut all_ours, mut all_clar) = (Vec::new(), Vec::new());
    // Fastest run of each: less sensitive to other load on the machine.
    let (mut all_ours_min, mut all_clar_min) = (Vec::new(), Vec::new());
    for k in 0..sc.n_drones() {
        let mut inp = QpInput::empty();
        build_input(&sc.view(k), &mut inp).unwrap();
        let lay = inp.validate().unwrap();

        // ours, cold
        let mut t_ours = Vec::with_capacity(runs);
        for _ in 0..runs {
            let t = Instant::now();
            let st = solver.solve(&inp).unwrap();
            t_ours.push(t.elapsed().as_secs_f64() * 1e6);
            assert_eq!(st, Status::Solved);
        }
        let ours = solver.solution().clone();
        // ours, warm-started from its own solution of the same problem
        let mut t_warm = Vec::with_capacity(runs);
        for _ in 0..runs {
            let t = Instant::now();
            let st = solver.solve_warm(&inp, &ours).unwrap();
            t_warm.push(t.elapsed().as_secs_f64() * 1e6);
            assert!(st.is_ok());
        }

        // Clarabel: matrices built once; timed = DefaultSolver::new + solve
        let prob = ReferenceProblem::new(&inp).unwrap();
        let cruns = (runs / 4).max(5);
        let (mut t_clar, mut t_clar_b) = (Vec::new(), Vec::new());
        let mut reference = Solution::new();
        for _ in 0..cruns {
            let t = Instant::now();
            reference = prob.solve(&inp, ReferenceProblem::default_settings());
            t_clar.push(t.elapsed().as_secs_f64() * 1e6);
            let t = Instant::now();
            let p2 = ReferenceProblem::new(&inp).unwrap();
            let _ = p2.solve(&inp, ReferenceProblem::default_settings());
            t_clar_b.push(t.elapsed().as_secs_f64() * 1e6);
        }
        assert_eq!(reference.status, Status::Solved);
        let fmin = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        all_ours_min.push(fmin(&t_ours));
        all_clar_min.push(fmin(&t_clar));
        let (mo, mw, mc, mcb) = (
            median(&mut t_ours),
            median(&mut t_warm),
            median(&mut t_clar),
            median(&mut t_clar_b),
        );
        all_ours.push(mo);
        all_clar.push(mc);
        let cand = Candidate {
            waypoints: &ours.waypoints,
            speed_slack: &ours.speed_slack,
            accel_slack: &ours.accel_slack,
        };
        println!(
            "{:>5} {:>4} {:>5} {:>11.1} {:>11.1} {:>11.1} {:>11.1} {:>6.1}x {:>9.1e} {:>9.1e} {:>9.1e}",
            k,
            lay.n_var,
            lay.n_lin + 4 * lay.n_slack,
            mo,
            mw,
            mc,
            mcb,
            mc / mo,
            (ours.objective - reference.objective).abs() / reference.objective.abs().max(1.0),
            max_waypoint_gap(&inp, &ours, &reference),
            check::violations(&inp, cand).max()
        );
        println!(
            "      iterations: ours {} (warm {}), Clarabel {}",
            ours.iterations,
            solver.solution().iterations,
            reference.iterations
        );
    }
    admm(&sc, runs);
    let mo = median(&mut all_ours);
    let mc = median(&mut all_clar);
    println!(
        "median over drones: ours {mo:.1} us, Clarabel {mc:.1} us, ratio {:.1}x",
        mc / mo
    );
    let (mo, mc) = (median(&mut all_ours_min), median(&mut all_clar_min));
    println!(
        "fastest run, median over drones: ours {mo:.1} us, Clarabel {mc:.1} us, ratio {:.1}x",
        mc / mo
    );
}

/// The in-flight re-solve (f32 ADMM): cold, and warm after the start state
/// moved 0.2 m east and 0.1 m south (its own iterate and cached factor),
/// against Clarabel's solution of each problem.
fn admm(sc: &Scenario, runs: usize) {
    println!(
        "{:>5} {:>11} {:>6} {:>11} {:>6} {:>9} {:>9} {:>9} {:>9}",
        "drone", "admm[us]", "it", "warm[us]", "it", "dobj_rel", "dwp[m]", "wdobj", "wdwp[m]"
    );
    let mut solver = AdmmSolver::with_default_settings();
    for k in 0..sc.n_drones() {
        let mut inp = QpInput::empty();
        build_input(&sc.view(k), &mut inp).unwrap();
        let mut moved = inp.clone();
        moved.start[0] += 0.2;
        moved.start[1] -= 0.1;
        let (mut t_cold, mut t_warm) = (Vec::new(), Vec::new());
        let (mut cold, mut warm) = (Solution::new(), Solution::new());
        for _ in 0..runs {
            let t = Instant::now();
            assert_eq!(solver.solve(&inp).unwrap(), Status::Solved);
            t_cold.push(t.elapsed().as_secs_f64() * 1e6);
            cold = solver.solution().clone();
            let t = Instant::now();
            assert_eq!(solver.resolve(&moved).unwrap(), Status::Solved);
            t_warm.push(t.elapsed().as_secs_f64() * 1e6);
            warm = solver.solution().clone();
        }
        let r = onboard::qp::reference::solve_reference(&inp).unwrap();
        let rm = onboard::qp::reference::solve_reference(&moved).unwrap();
        let rel = |a: &Solution, b: &Solution| {
            (a.objective - b.objective).abs() / b.objective.abs().max(1.0)
        };
        println!(
            "{:>5} {:>11.1} {:>6} {:>11.1} {:>6} {:>9.1e} {:>9.1e} {:>9.1e} {:>9.1e}",
            k,
            median(&mut t_cold),
            cold.iterations,
            median(&mut t_warm),
            warm.iterations,
            rel(&cold, &r),
            max_waypoint_gap(&inp, &cold, &r),
            rel(&warm, &rm),
            max_waypoint_gap(&moved, &warm, &rm)
        );
    }
}
