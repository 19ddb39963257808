//! The embedded QP solver against Clarabel on the same problems.
#![allow(clippy::needless_range_loop)]
#![cfg(feature = "std")]

use onboard::qp::check::{self, Candidate};
use onboard::qp::reference::solve_reference;
use onboard::qp::synthetic::Scenario;
use onboard::qp::{build_input, QpInput, QpSolver, Settings, Solution, Status};

fn cand(s: &Solution) -> Candidate<'_> {
    Candidate {
        waypoints: &s.waypoints,
        speed_slack: &s.speed_slack,
        accel_slack: &s.accel_slack,
    }
}

/// Status first, then the agreed tolerances; the waypoint distance, or
/// the first check that failed.
fn agree(inp: &QpInput, ours: &Solution, reference: &Solution, what: &str) -> Result<f64, String> {
    let check = |ok: bool, why: String| if ok { Ok(()) } else { Err(why) };
    check(
        ours.status == Status::Solved,
        format!("{what}: ours {ours:?}"),
    )?;
    check(
        reference.status == Status::Solved,
        format!("{what}: Clarabel {:?}", reference.status),
    )?;
    let scale = reference.objective.abs().max(1.0);
    let rel = (ours.objective - reference.objective).abs() / scale;
    check(
        rel <= 1e-4,
        format!(
            "{what}: objective {} vs {} (rel {rel:e})",
            ours.objective, reference.objective
        ),
    )?;
    // The reported objective is the paper's objective at the waypoints.
    let direct = check::objective(inp, cand(ours));
    check(
        (direct - ours.objective).abs() <= 1e-6 * scale,
        format!("{what}: {direct} vs {}", ours.objective),
    )?;
    let mut dmax: f64 = 0.0;
    for w in 0..inp.n_waypoints {
        let (a, b) = (ours.waypoints[w], reference.waypoints[w]);
        dmax = dmax.max(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
    }
    check(
        dmax <= 0.01,
        format!("{what}: waypoints differ by {dmax} m"),
    )?;
    let vo = check::violations(inp, cand(ours));
    let vr = check::violations(inp, cand(reference));
    check(vo.max() <= 1e-4, format!("{what}: ours violates {vo:?}"))?;
    check(
        vr.max() <= 1e-4,
        format!("{what}: Clarabel violates {vr:?}"),
    )?;
    Ok(dmax)
}

/// [`agree`], or the test fails with its reason.
fn assert_agree(inp: &QpInput, ours: &Solution, reference: &Solution, what: &str) -> f64 {
    agree(inp, ours, reference, what).unwrap_or_else(|why| panic!("{why}"))
}

fn solve_both(inp: &QpInput, what: &str) -> (Solution, Solution) {
    let mut solver = QpSolver::new(Settings::default()).unwrap();
    solver.solve(inp).unwrap();
    let ours = solver.solution().clone();
    let reference = solve_reference(inp).unwrap();
    assert_agree(inp, &ours, &reference, what);
    (ours, reference)
}

/// A straight leader along +x at 3 m/s with a constant 1.5 m strip, one
/// drone offset 1 m left: the targets are feasible and smooth.
fn straight_corridor() -> QpInput {
    let mut inp = QpInput::empty();
    inp.n_waypoints = 40;
    inp.dt = 0.4;
    inp.v_max = 4.0;
    inp.a_max = 0.4;
    inp.start = [0.3, 0.8];
    for w in 0..40 {
        let x = 1.2 * w as f64;
        inp.target[w] = [x as f32, 1.0];
        inp.altitude[w] = 2.0 + 0.05 * w as f64;
        inp.lateral[w].point = [x as f32, 0.0];
        inp.lateral[w].normal = [0.0, 1.0];
        inp.lateral[w].half_width = 1.5;
    }
    inp
}

#[test]
fn straight_corridor_matches_clarabel() {
    let inp = straight_corridor();
    let (ours, _) = solve_both(&inp, "straight");
    eprintln!(
        "straight: {} iterations, objective {}",
        ours.iterations, ours.objective
    );
}

#[test]
fn narrowing_corridor_four_drones_match_clarabel() {
    let sc = Scenario::reference();
    for k in 0..sc.n_drones() {
        let mut inp = QpInput::empty();
        let rep = build_input(&sc.view(k), &mut inp).unwrap();
        assert_eq!(rep.truncated, 0);
        let (ours, reference) = solve_both(&inp, &format!("drone {k}"));
        eprintln!(
            "drone {k}: {rep:?}; ours {} it, Clarabel {} it, objective {}",
            ours.iterations, reference.iterations, ours.objective
        );
    }
}

#[test]
fn random_instances_match_clarabel() {
    let mut worst: f64 = 0.0;
    let mut its = (0u32, 0u32);
    for seed in 1..=25u64 {
        let sc = Scenario::random(seed);
        for k in 0..sc.n_drones() {
            let mut inp = QpInput::empty();
            build_input(&sc.view(k), &mut inp).unwrap();
            let (ours, reference) = solve_both(&inp, &format!("seed {seed} drone {k}"));
            its.0 += ours.iterations;
            its.1 += reference.iterations;
            let d = assert_agree(&inp, &ours, &reference, "again");
            worst = worst.max(d);
        }
    }
    eprintln!(
        "random: worst waypoint gap {worst:e} m; iterations ours {} Clarabel {}",
        its.0, its.1
    );
}

/// One case of [`sweep`] with its figures printed, for a failing seed:
/// `SEED=7 DRONE=1 cargo test --release --features std --test qp_reference
/// one_case -- --ignored --nocapture`.
#[test]
#[ignore]
fn one_case() {
    let env = |k: &str, d: u64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let (seed, k) = (env("SEED", 1), env("DRONE", 0) as usize);
    let sc = Scenario::random(seed);
    let mut inp = QpInput::empty();
    let rep = build_input(&sc.view(k), &mut inp).unwrap();
    eprintln!("{rep:?}");
    let mut solver = QpSolver::new(Settings::default()).unwrap();
    solver.solve(&inp).unwrap();
    let r = solve_reference(&inp).unwrap();
    eprintln!(
        "ours {:?} {} it; ref {:?} {}",
        solver.solution().status,
        solver.solution().iterations,
        r.status,
        r.iterations
    );
    assert_agree(
        &inp,
        solver.solution(),
        &r,
        &format!("seed {seed} drone {k}"),
    );
}

/// Seeds 1000.. (default 100 of them), cold and a warm re-solve of a
/// perturbed copy: every case must agree; the failures are listed.
/// `SEEDS=500 cargo test --release --features std --test qp_reference sweep -- --ignored`
#[test]
#[ignore]
fn sweep() {
    let n: u64 = std::env::var("SEEDS")
        .map(|s| s.parse().unwrap())
        .unwrap_or(100);
    let (mut ok, mut bad, mut its, mut its_ref, mut warm_its) = (0, 0, 0u32, 0u32, 0u32);
    let mut failures: Vec<String> = Vec::new();
    for seed in 1000..1000 + n {
        let sc = Scenario::random(seed);
        for k in 0..sc.n_drones() {
            let mut inp = QpInput::empty();
            build_input(&sc.view(k), &mut inp).unwrap();
            let mut solver = QpSolver::new(Settings::default()).unwrap();
            solver.solve(&inp).unwrap();
            let ours = solver.solution().clone();
            let r = solve_reference(&inp).unwrap();
            let what = format!("seed {seed} drone {k}");
            let cold = agree(&inp, &ours, &r, &what);
            // and a warm re-solve of a perturbed copy
            let mut moved = inp.clone();
            for w in 1..moved.n_waypoints {
                moved.target[w][1] += 0.03 * (w as f32 * 0.7).cos();
                moved.lateral[w].half_width *= 0.99;
            }
            let rm = solve_reference(&moved).unwrap();
            solver.solve_warm(&moved, &ours).unwrap();
            let wsol = solver.solution().clone();
            warm_its += wsol.iterations;
            let warm = agree(&moved, &wsol, &rm, &format!("{what} warm"));
            match (cold, warm) {
                (Ok(_), Ok(_)) => {
                    ok += 1;
                    its += ours.iterations;
                    its_ref += r.iterations;
                }
                (cold, warm) => {
                    bad += 1;
                    eprintln!(
                        "{what}: ours {:?} ({} it, rd {:e}) ref {:?}; warm {:?} {} it",
                        ours.status,
                        ours.iterations,
                        ours.dual_residual,
                        r.status,
                        wsol.status,
                        wsol.iterations
                    );
                    failures.extend(cold.err());
                    failures.extend(warm.err());
                }
            }
        }
    }
    eprintln!(
        "sweep: {ok} agree, {bad} not; iterations ours {its} (warm re-solves {warm_its}) Clarabel {its_ref}"
    );
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn warm_start_resolve_matches_clarabel() {
    let sc = Scenario::reference();
    let mut solver = QpSolver::new(Settings::default()).unwrap();
    let mut inp = QpInput::empty();
    build_input(&sc.view(1), &mut inp).unwrap();
    solver.solve(&inp).unwrap();
    let cold = solver.solution().clone();
    // Same problem again from its own solution.
    solver.resolve(&inp).unwrap();
    let again = solver.solution().clone();
    eprintln!(
        "cold {} it; warm same {:?} {} it",
        cold.iterations, again.status, again.iterations
    );
    let reference = solve_reference(&inp).unwrap();
    assert_agree(&inp, &again, &reference, "warm, same problem");
    // A perturbed problem (targets moved 5 cm, corridor 2 % narrower),
    // warm-started from the previous solution.
    let mut moved = inp.clone();
    for w in 1..moved.n_waypoints {
        moved.target[w][0] += 0.05 * (w as f32 * 0.3).sin();
        moved.lateral[w].half_width *= 0.98;
    }
    solver.solve_warm(&moved, &cold).unwrap();
    let warm = solver.solution().clone();
    solver.solve(&moved).unwrap();
    let cold2 = solver.solution().clone();
    eprintln!(
        "perturbed: warm {:?} {} it, cold {} it",
        warm.status, warm.iterations, cold2.iterations
    );
    let reference = solve_reference(&moved).unwrap();
    assert_agree(&moved, &warm, &reference, "warm, perturbed");
    assert_agree(&moved, &cold2, &reference, "cold, perturbed");
}

#[test]
fn infeasible_and_degenerate_inputs_give_a_status() {
    let mut solver = QpSolver::new(Settings::default()).unwrap();
    let base = straight_corridor();

    // Two half-planes on one waypoint that exclude each other: u·P ≥ 2 and
    // −u·P ≥ 2 with u = (0, 1).
    let mut inp = base.clone();
    for (normal, offset) in [([0.0, 1.0], 2.0), ([0.0, -1.0], 2.0)] {
        inp.push_half_plane(onboard::qp::HalfPlane {
            waypoint: 10,
            normal,
            offset,
        })
        .unwrap();
    }
    let st = solver.solve(&inp).unwrap();
    assert_eq!(st, Status::PrimalInfeasible, "{:?}", solver.solution());
    assert_eq!(
        solve_reference(&inp).unwrap().status,
        Status::PrimalInfeasible
    );

    // A lateral strip of negative width.
    let mut inp = base.clone();
    inp.lateral[5].half_width = -0.5;
    let st = solver.solve(&inp).unwrap();
    assert_eq!(st, Status::PrimalInfeasible);

    // Zero-width strips everywhere: feasible (P on the centre line), degenerate.
    let mut inp = base.clone();
    for l in inp.lateral.iter_mut() {
        l.half_width = 0.0;
    }
    let st = solver.solve(&inp).unwrap();
    assert!(st.is_ok(), "{st:?}");
    let reference = solve_reference(&inp).unwrap();
    assert!(
        (solver.solution().objective - reference.objective).abs()
            <= 1e-4 * reference.objective.abs()
    );

    // Every weight zero: a feasibility problem with a non-unique solution.
    let mut inp = base.clone();
    inp.weights = onboard::qp::Weights {
        track: 0.0,
        smooth: 0.0,
        speed_slack: 0.0,
        accel_slack: 0.0,
    };
    let st = solver.solve(&inp).unwrap();
    assert!(
        matches!(
            st,
            Status::Solved | Status::AlmostSolved | Status::NumericalError | Status::MaxIterations
        ),
        "{st:?}"
    );

    // The iteration limit is a status.
    let s = Settings {
        max_iter: 2,
        ..Settings::default()
    };
    let mut short = QpSolver::new(s).unwrap();
    assert_eq!(short.solve(&base).unwrap(), Status::MaxIterations);
    assert!(short.solution().objective.is_nan());

    // Bad data is refused at setup, not solved.
    use onboard::qp::SetupError;
    let mut inp = base.clone();
    inp.n_waypoints = 2;
    assert_eq!(solver.solve(&inp), Err(SetupError::WaypointCount(2)));
    let mut inp = base.clone();
    inp.target[3][0] = f32::NAN;
    assert_eq!(solver.solve(&inp), Err(SetupError::NotFinite("target")));
    let mut inp = base.clone();
    inp.lateral[3].normal = [1.0, 1.0];
    assert_eq!(
        solver.solve(&inp),
        Err(SetupError::NotUnitNormal("lateral"))
    );
    let mut inp = base.clone();
    inp.weights.track = -1.0;
    assert_eq!(
        solver.solve(&inp),
        Err(SetupError::Negative("weights.track"))
    );
    let mut inp = base.clone();
    inp.push_half_plane(onboard::qp::HalfPlane {
        waypoint: 0,
        normal: [1.0, 0.0],
        offset: 0.0,
    })
    .unwrap();
    assert_eq!(solver.solve(&inp), Err(SetupError::HalfPlaneWaypoint(0)));
    let mut inp = base.clone();
    inp.dt = 0.0;
    assert_eq!(solver.solve(&inp), Err(SetupError::NotPositive("dt")));
}

/// From the protocol's f32 plan (as a drone receives it) to a solved QP.
#[test]
fn protocol_plan_builds_and_solves() {
    use onboard::qp::PlanF64;
    use protocol::plan::DronePlan;
    let sc = Scenario::reference();
    let mut plan = DronePlan {
        n_waypoints: sc.leader_p.len() as u16,
        n_drones: sc.n_drones() as u8,
        drone_index: 2,
        dt: sc.dt as f32,
        ..DronePlan::default()
    };
    plan.params.v_max = sc.v_max as f32;
    plan.params.a_max = sc.a_max as f32;
    plan.params.track_weight = 10.0;
    plan.params.smooth_weight = 1.0;
    plan.params.speed_slack_weight = 1.0;
    plan.params.accel_slack_weight = 100.0;
    plan.params.min_separation = sc.min_separation as f32;
    plan.params.v_ref = sc.v_ref as f32;
    let s = sc.starts[2];
    plan.start = [s[0] as f32, s[1] as f32, s[2] as f32];
    for i in 0..sc.leader_p.len() {
        plan.leader_p[i] = sc.leader_p[i].map(|v| v as f32);
        plan.leader_v[i] = sc.leader_v[i].map(|v| v as f32);
        plan.corridor[i] = sc.corridor[i] as f32;
    }
    for (d, e) in sc.segments.iter().enumerate() {
        plan.segments[d] = e.map(|v| v as f32);
    }
    let wide = PlanF64::from_plan(&plan).unwrap();
    let mut inp = QpInput::empty();
    let rep = build_input(&wide.view(), &mut inp).unwrap();
    assert_eq!(rep.half_planes, 3 * (inp.n_waypoints - 1));
    solve_both(&inp, "from DronePlan");
}
