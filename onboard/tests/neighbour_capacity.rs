//! More neighbours within reach than `MAX_NEIGHBOURS` (issue #13): the
//! builder's left-out half-planes are counted, the solution is checked
//! against them, and a re-solve ranked at the solution brings in the ones
//! it violated.

use onboard::qp::synthetic::{Scenario, Shape};
use onboard::qp::{
    build_input, build_input_ranked, violated_dropped, QpInput, QpSolver, Settings, MAX_NEIGHBOURS,
};
use onboard::MAX_WAYPOINTS;

/// A 4 × 4 grid, 1.5 m apart, in a corridor that holds it (no squeeze, so
/// every QP is feasible: the targets keep every line). An inner drone has
/// fifteen others in the formation; a weak tracking weight widens the
/// radius within which lines cannot be proven inactive, so more than
/// MAX_NEIGHBOURS (4 embedded, 8 host) stay candidates in either profile.
fn grid() -> Scenario {
    // The reference corridor without its tight section: d_i,safe = 3 m.
    let shape = Shape {
        narrow: Shape::REFERENCE.open,
        ..Shape::REFERENCE
    };
    let mut slots = Vec::new();
    for l in [4.5, 3.0, 1.5, 0.0] {
        for h in [-2.25, -0.75, 0.75, 2.25] {
            slots.push([h, l]);
        }
    }
    let mut sc = Scenario::with_shape(shape, &slots, 2.25);
    sc.weights.track *= 1e-6;
    sc
}

fn wide_targets(inp: &QpInput) -> [[f64; 2]; MAX_WAYPOINTS] {
    inp.target.map(|t| [f64::from(t[0]), f64::from(t[1])])
}

#[test]
fn left_out_half_planes_are_counted_and_checked() {
    let sc = grid();
    let centre = 5;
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
    // Far out in four diagonal directions: every line's normal has a
    // component against at least one of them, so each left-out line is
    // violated at least once.
    let shifted = |dx: f64, dy: f64| {
        let mut p = t;
        for q in p.iter_mut() {
            *q = [q[0] + dx, q[1] + dy];
        }
        violated_dropped(&sc.view(centre), &inp, &p, None, 1e-6).unwrap()
    };
    let v = shifted(100.0, 100.0)
        + shifted(-100.0, -100.0)
        + shifted(100.0, -100.0)
        + shifted(-100.0, 100.0);
    assert!(v >= rep.truncated, "{v} of {}", rep.truncated);
}

/// The node's outer passes (`QpPlanner`), run by hand: every drone ends
/// with no left-out line violated. The passes are also exercised end to
/// end by sixteen-grid (tests/tests/sitl_e2e.rs).
#[test]
fn every_drone_ends_with_no_violated_left_out_constraint() {
    let sc = grid();
    for k in 0..sc.n_drones() {
        let view = sc.view(k);
        let mut inp = QpInput::empty();
        build_input(&view, &mut inp).unwrap();
        let mut solver = QpSolver::new(Settings::default()).unwrap();
        let st = solver.solve(&inp).unwrap();
        assert!(st.is_ok(), "drone {k}: {st:?}");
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
