//! More neighbours within reach than `MAX_NEIGHBOURS` (issue #13): the
//! builder's left-out half-planes are counted, the solution is checked
//! against them, and a re-solve ranked at the solution brings in the ones
//! it violated.

use onboard::qp::synthetic::{Scenario, Shape};
use onboard::qp::{
    build_input, build_input_ranked, violated_dropped, QpInput, QpSolver, Settings, MAX_NEIGHBOURS,
};
use onboard::MAX_WAYPOINTS;

/// A 3 × 3 grid, 1.5 m apart, squeezed to h = ±0.9 at the tight spot of
/// the reference corridor: the centre drone has eight neighbours. A weak
/// tracking weight widens the radius within which lines cannot be proven
/// inactive, so more than MAX_NEIGHBOURS stay candidates.
fn grid() -> Scenario {
    let shape = Shape::REFERENCE;
    let mut slots = Vec::new();
    for l in [3.0, 1.5, 0.0] {
        for h in [-1.5, 0.0, 1.5] {
            slots.push([h, l]);
        }
    }
    let mut sc = Scenario::with_shape(shape, &slots, 0.9);
    sc.weights.track *= 1e-6;
    sc
}

fn wide_targets(inp: &QpInput) -> [[f64; 2]; MAX_WAYPOINTS] {
    inp.target.map(|t| [f64::from(t[0]), f64::from(t[1])])
}

#[test]
fn left_out_half_planes_are_counted_and_checked() {
    let sc = grid();
    let centre = 4;
    let mut inp = QpInput::empty();
    let rep = build_input(&sc.view(centre), &mut inp).unwrap();
    assert!(rep.truncated > 0, "{rep:?}");
    assert!(inp.n_half_planes <= MAX_NEIGHBOURS * (inp.n_waypoints - 1));
    // The targets satisfy every line, the left-out ones included.
    let t = wide_targets(&inp);
    assert_eq!(
        violated_dropped(&sc.view(centre), &inp, &t, None, 1e-6),
        Ok(0)
    );
    // Ranking at the targets is the default ranking.
    let mut ranked = QpInput::empty();
    let rep2 = build_input_ranked(&sc.view(centre), &mut ranked, Some(&t)).unwrap();
    assert_eq!(rep, rep2);
    let n = inp.n_half_planes;
    assert_eq!(ranked.n_half_planes, n);
    assert_eq!(ranked.half_planes[..n], inp.half_planes[..n]);
    // Far on the wrong side of everything: every left-out line is violated.
    let mut far = t;
    for p in far.iter_mut() {
        *p = [p[0] + 100.0, p[1] + 100.0];
    }
    let mut away = t;
    for p in away.iter_mut() {
        *p = [p[0] - 100.0, p[1] - 100.0];
    }
    let v = violated_dropped(&sc.view(centre), &inp, &far, None, 1e-6).unwrap()
        + violated_dropped(&sc.view(centre), &inp, &away, None, 1e-6).unwrap();
    assert!(v >= rep.truncated, "{v} of {}", rep.truncated);
}

/// The node's outer passes (`QpPlanner`), run by hand. Here the first
/// solve already meets every left-out line; the passes themselves are
/// exercised end to end by sixteen-grid (tests/tests/sitl_e2e.rs), where
/// two drones' first solutions violate 5 and 4.
#[test]
fn every_drone_ends_with_no_violated_left_out_constraint() {
    let sc = grid();
    for k in 0..sc.n_drones() {
        let view = sc.view(k);
        let mut inp = QpInput::empty();
        build_input(&view, &mut inp).unwrap();
        let mut solver = QpSolver::new(Settings::default()).unwrap();
        assert!(solver.solve(&inp).unwrap().is_ok(), "drone {k}");
        let mut rank = None;
        let mut violated = usize::MAX;
        for _ in 0..=onboard::node::MAX_NEIGHBOUR_PASSES {
            if let Some(r) = rank.as_ref() {
                build_input_ranked(&view, &mut inp, Some(r)).unwrap();
                assert!(solver.resolve(&inp).unwrap().is_ok(), "drone {k}");
            }
            let p = solver.solution().waypoints;
            violated = violated_dropped(&view, &inp, &p, rank.as_ref(), 1e-4).unwrap();
            if violated == 0 {
                break;
            }
            rank = Some(p);
        }
        assert_eq!(violated, 0, "drone {k}");
    }
}
