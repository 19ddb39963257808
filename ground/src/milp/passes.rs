//! Obstacle avoidance by passing sides, for trajectories that provably move
//! forward along one axis.
//!
//! When every waypoint's velocity box keeps one component strictly
//! positive (after a sign), every trajectory of the model advances along
//! that axis at every step. Then each waypoint is, for each obstacle,
//! *before* it (short of its near edge by d_safe), *after* it (past its far
//! edge by d_safe), or beside it, and the waypoints beside it form one run
//! (the progress coordinate only grows) that keeps to one lateral side: two
//! consecutive waypoints on opposite sides would be at least the obstacle's
//! width plus 2·d_safe apart, more than a segment's length v_max·t_s ≤
//! 2·d_safe under the step-margin guard; with shared sides, the waypoint
//! between two segments that keep opposite sides would have to be on both.
//!
//! So one binary per obstacle chooses the lateral side (the homotopy of the
//! pass), and per waypoint a *before* and an *after* binary, monotone along
//! the horizon, say whether the lateral row applies. The model admits
//! exactly the trajectories of the per-waypoint four-side disjunction that
//! advance along the axis, which are all the model's trajectories; its
//! relaxation cannot put a waypoint half to the left and half to the right
//! of a pillar independently of its neighbours. See docs/method.md
//! ("Passing sides").

use highs::{Col, RowProblem};

use super::model::{sides, Columns, Guide, Side};
use super::reach::StateBox;
use crate::geometry::Rect;

/// Whether every velocity box of waypoints `span` keeps its `axis`
/// component strictly on the side of `sign`, so that every trajectory
/// advances along the axis over the span.
fn advances(
    boxes: &[StateBox],
    span: std::ops::RangeInclusive<usize>,
    (axis, sign): (usize, f64),
) -> bool {
    boxes[span].iter().all(|b| {
        let u = b.u[axis];
        if sign > 0.0 {
            u.lo > 0.0
        } else {
            u.hi < 0.0
        }
    })
}

/// The axes tried, y first (the scenarios' cruise direction).
const AXES: [(usize, f64); 4] = [(1, 1.0), (1, -1.0), (0, 1.0), (0, -1.0)];

/// A term of a row that is a binary column or a constant 0/1.
#[derive(Clone, Copy)]
enum Z {
    Const(f64),
    Var(Col),
}

/// Adds obstacle `o`'s rows in the passing form along the first axis of
/// [`AXES`] that every trajectory advances along over the waypoints `o`
/// concerns, or with `guide`, the same rows with every binary fixed where
/// the guide's points stand. Returns the number of binaries, or `None` when
/// no axis is proven (the caller then uses the sides form).
///
/// With `force`, the first axis is used unproven: the model is then a
/// restriction of the sides form (every solution keeps clear; trajectories
/// that turn back are lost), good for finding a first trajectory.
///
/// With the binaries, the pass itself: the axis and the lateral side, for
/// [`add_pair_rows`]; `None` when no waypoint is ever beside the obstacle.
#[allow(clippy::too_many_arguments)]
pub(super) fn add_pass(
    pb: &mut RowProblem,
    c: &Columns,
    o: &Rect,
    boxes: &[StateBox],
    (d_lo, d_hi): (f64, f64),
    shared: bool,
    force: bool,
    guide: Option<&Guide>,
) -> Option<(usize, Option<Pass>)> {
    let n = boxes.len();
    let mut binaries = 0;
    let all = sides(o);
    // Over a waypoint's box and d_safe's range: whether a side can be
    // kept, and whether it always is.
    let possible = |k: usize, w: usize| all[k].range(&boxes[w]).1 - d_lo >= all[k].bound;
    let certain = |k: usize, w: usize| all[k].range(&boxes[w]).0 - d_hi >= all[k].bound;
    let find = |a: usize, s: f64| {
        (0..4)
            .find(|&k| all[k].axis == a && all[k].sign == s)
            .expect("four sides")
    };
    // The first axis along which every trajectory advances over the
    // waypoints that this obstacle concerns.
    let ((axis, sign), units) = AXES.iter().find_map(|&(axis, sign)| {
        let (before, after) = (find(axis, -sign), find(axis, sign));
        let units: Vec<(usize, usize)> = (0..n)
            .map(|i| {
                if shared {
                    (i, (i + 1).min(n - 1))
                } else {
                    (i, i)
                }
            })
            .take(if shared { n - 1 } else { n })
            .filter(|&(first, last)| {
                let always = (0..4).any(|k| certain(k, first) && certain(k, last));
                !(always || certain(before, last) || certain(after, first))
            })
            .collect();
        let Some(span) = units.first().zip(units.last()).map(|(a, b)| a.0..=b.1) else {
            return Some(((axis, sign), units));
        };
        (force || advances(boxes, span, (axis, sign))).then_some(((axis, sign), units))
    })?;
    if units.is_empty() {
        return Some((0, None));
    }
    let before = find(axis, -sign);
    let after = find(axis, sign);
    let lateral = [find(1 - axis, -1.0), find(1 - axis, 1.0)];
    // Where the guide stands, at its margin (a little slack for the
    // solver's tolerance): which of before / after holds per waypoint,
    // and the lateral side its points beside the obstacle keep.
    let tol = 1e-7;
    let guide_beyond = |k: usize, w: usize| {
        guide.map(|g| all[k].sign * g.path[w][all[k].axis] - all[k].bound >= g.margin - tol)
    };
    let mut waypoints: Vec<usize> = units.iter().flat_map(|&(a, b)| [a, b]).collect();
    waypoints.dedup();
    let mut var = |pb: &mut RowProblem, fixed: Option<bool>| match fixed {
        Some(v) => {
            let v = f64::from(u8::from(v));
            Z::Var(pb.add_column(0.0, v..=v))
        }
        None => {
            binaries += 1;
            Z::Var(pb.add_integer_column(0.0, 0..=1))
        }
    };
    // Before and after indicators per waypoint (index into `waypoints`).
    let mut ind: Vec<[Z; 2]> = Vec::with_capacity(waypoints.len());
    for &w in &waypoints {
        let pair = [before, after].map(|k| {
            if certain(k, w) {
                Z::Const(1.0)
            } else if !possible(k, w) {
                Z::Const(0.0)
            } else {
                var(pb, guide_beyond(k, w))
            }
        });
        ind.push(pair);
    }
    // The lateral side: h = 1 keeps lateral[0], h = 0 lateral[1].
    let reach = |k: usize| units.iter().any(|&(a, b)| possible(k, a) && possible(k, b));
    let h = match (reach(lateral[0]), reach(lateral[1])) {
        (true, false) => Z::Const(1.0),
        (false, true) | (false, false) => Z::Const(0.0),
        (true, true) => {
            let chosen = guide.map(|g| {
                // The side that the guide's points beside the obstacle
                // (neither before nor after) keep; with none beside
                // it, the side its relevant points clear best.
                let beside: Vec<usize> = waypoints
                    .iter()
                    .copied()
                    .filter(|&w| {
                        guide_beyond(before, w) != Some(true)
                            && guide_beyond(after, w) != Some(true)
                    })
                    .collect();
                let pool = if beside.is_empty() {
                    &waypoints
                } else {
                    &beside
                };
                let clear = |k: usize| {
                    pool.iter()
                        .map(|&w| all[k].sign * g.path[w][all[k].axis] - all[k].bound)
                        .fold(f64::INFINITY, f64::min)
                };
                clear(lateral[0]) >= clear(lateral[1])
            });
            var(pb, chosen)
        }
    };
    let pass = Pass {
        axis: (axis, sign),
        low_side: h,
    };
    let at = |w: usize| waypoints.binary_search(&w).expect("listed");
    // Rows of before / after themselves, at most one of the two, and
    // monotone along the horizon.
    for (slot, &w) in waypoints.iter().enumerate() {
        for (j, k) in [before, after].into_iter().enumerate() {
            if let Z::Var(z) = ind[slot][j] {
                side_row(pb, c, &all[k], &boxes[w], w, d_hi, z);
            }
        }
        let (terms, constant) = linear(&[(ind[slot][0], 1.0), (ind[slot][1], 1.0)]);
        if !terms.is_empty() {
            pb.add_row(..=1.0 - constant, terms);
        }
        if slot > 0 {
            // before[w] ≤ before[w_prev]; after[w] ≥ after[w_prev].
            for (j, s) in [(0, 1.0), (1, -1.0)] {
                let (terms, constant) = linear(&[(ind[slot][j], s), (ind[slot - 1][j], -s)]);
                if !terms.is_empty() {
                    pb.add_row(..=-constant, terms);
                }
            }
        }
    }
    // Lateral rows: a unit (a waypoint, or a segment's two ends) that is
    // neither wholly before nor wholly after keeps side h.
    for &(first, last) in &units {
        for (li, &k) in lateral.iter().enumerate() {
            // Relaxed by before[last] + after[first] + (h ≠ this side):
            // 1 − h for lateral[0], h for lateral[1].
            let (h_coef, h_free) = if li == 0 { (-1.0, 1.0) } else { (1.0, 0.0) };
            let (terms, constant) = linear(&[
                (ind[at(last)][0], 1.0),
                (ind[at(first)][1], 1.0),
                (h, h_coef),
            ]);
            let constant = constant + h_free;
            // Relaxed whatever the binaries: the sum is at least 1.
            let least: f64 = terms.iter().map(|&(_, k): &(Col, f64)| k.min(0.0)).sum();
            if constant + least >= 1.0 {
                continue;
            }
            let pair = [first, last];
            let ends = if first == last { &pair[..1] } else { &pair[..] };
            for &w in ends {
                if certain(k, w) {
                    continue;
                }
                side_row_relaxed(pb, c, &all[k], &boxes[w], w, d_hi, &terms, constant);
            }
        }
    }
    Some((binaries, Some(pass)))
}

/// How a trajectory passes one obstacle in the passing form.
#[derive(Clone, Copy)]
pub(super) struct Pass {
    /// The progress axis and its sign.
    axis: (usize, f64),
    /// 1 when the trajectory passes on the low side of the lateral axis.
    low_side: Z,
}

/// Rows that tie d_safe to the sides on which two obstacles are passed,
/// under the shared-sides guard.
///
/// Every trajectory's path stays out of each inflated obstacle grown by
/// d_safe, since whole segments keep d_safe beyond a side (see
/// [`walls`](super::walls)). Two obstacles at a (Chebyshev) gap g grown by
/// more than g/2 overlap into one connected blob; where the path crosses
/// the blob's whole progress range advancing along the axis, it splits that
/// strip into two sides, and the blob lies on one of them. The lateral row
/// of a waypoint beside an obstacle keeps the side the path passes it on (a
/// segment cannot switch sides beside it: both ends keep one side), so
/// passing the two on opposite sides needs d ≤ t = g/2:
/// d + (d_hi − t)(h_a − h_b) ≤ d_hi and the same with a and b swapped.
/// The relaxation barely sees them, but once branching has fixed one side
/// they bound d_safe at once, which the per-waypoint rows cannot.
pub(super) fn add_pair_rows(
    pb: &mut RowProblem,
    c: &Columns,
    obstacles: &[Rect],
    passes: &[Option<Pass>],
    boxes: &[StateBox],
    d_hi: f64,
) {
    for a in 0..obstacles.len() {
        for b in a + 1..obstacles.len() {
            let (Some(pa), Some(pb_)) = (passes[a], passes[b]) else {
                continue;
            };
            if pa.axis != pb_.axis {
                continue;
            }
            let (axis, sign) = pa.axis;
            let t = 0.5
                * obstacles[a]
                    .gaps(&obstacles[b])
                    .into_iter()
                    .fold(0.0, f64::max);
            if t >= d_hi {
                continue;
            }
            // The blob's progress range at the largest margin, and a run of
            // waypoints that advances from wholly before it to wholly
            // beyond it.
            let prog = |o: &Rect| {
                let (lo, hi) = if axis == 0 {
                    (o.x_min, o.x_max)
                } else {
                    (o.y_min, o.y_max)
                };
                if sign > 0.0 {
                    (lo, hi)
                } else {
                    (-hi, -lo)
                }
            };
            let (pa_r, pb_r) = (prog(&obstacles[a]), prog(&obstacles[b]));
            let (y0, y1) = (pa_r.0.min(pb_r.0) - d_hi, pa_r.1.max(pb_r.1) + d_hi);
            let q = |w: usize| {
                let iv = boxes[w].p[axis];
                if sign > 0.0 {
                    (iv.lo, iv.hi)
                } else {
                    (-iv.hi, -iv.lo)
                }
            };
            let Some(last) = (0..boxes.len()).find(|&w| q(w).0 > y1) else {
                continue;
            };
            let Some(first) = (0..last).rev().find(|&w| q(w).1 < y0) else {
                continue;
            };
            if !advances(boxes, first..=last, (axis, sign)) {
                continue;
            }
            let k = d_hi - t;
            for (x, y) in [(pa.low_side, pb_.low_side), (pb_.low_side, pa.low_side)] {
                let (mut terms, constant) = linear(&[(x, k), (y, -k)]);
                terms.push((c.d_safe, 1.0));
                pb.add_row(..=d_hi - constant, terms);
            }
        }
    }
}

/// The binaries' terms of Σ coef·z, and the constants' part of the sum.
fn linear(zs: &[(Z, f64)]) -> (Vec<(Col, f64)>, f64) {
    let mut terms = Vec::with_capacity(zs.len());
    let mut constant = 0.0;
    for &(z, coef) in zs {
        match z {
            Z::Var(z) => terms.push((z, coef)),
            Z::Const(v) => constant += coef * v,
        }
    }
    (terms, constant)
}

/// sign·p − d ≥ bound when the indicator z is 1: sign·p − d + M(1 − z) ≥
/// bound, M the worst case over the box and d_safe's range.
fn side_row(pb: &mut RowProblem, c: &Columns, s: &Side, b: &StateBox, w: usize, d_hi: f64, z: Col) {
    let m = s.bound + d_hi - s.range(b).0;
    pb.add_row(
        s.bound - m..,
        [(c.p[w][s.axis], s.sign), (c.d_safe, -1.0), (z, -m)],
    );
}

/// sign·p − d + M·(constant + Σ coef·z) ≥ bound: the side holds when the
/// relaxing sum is 0, and any sum ≥ 1 frees it over the whole box.
#[allow(clippy::too_many_arguments)]
fn side_row_relaxed(
    pb: &mut RowProblem,
    c: &Columns,
    s: &Side,
    b: &StateBox,
    w: usize,
    d_hi: f64,
    relax: &[(Col, f64)],
    constant: f64,
) {
    let lo = s.range(b).0;
    let m = (s.bound + d_hi - lo).max(0.0);
    let mut terms = vec![(c.p[w][s.axis], s.sign), (c.d_safe, -1.0)];
    terms.extend(relax.iter().map(|&(z, k)| (z, m * k)));
    pb.add_row(s.bound - m * constant.., terms);
}
