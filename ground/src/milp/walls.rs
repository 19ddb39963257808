//! An upper bound on d_safe from obstacles that join into a wall across
//! everything the leader can reach.
//!
//! Every trajectory's path (its waypoints and the segments between them)
//! stays out of each inflated obstacle grown by a margin r(d): r = d under
//! the shared-sides guard, which keeps whole segments d beyond a side, and
//! r = max(d − L/2, 0) under the step margin, whose waypoints keep d and
//! whose segments are at most L = v_max·t_s long (a segment's points lie
//! within L/2 of an end, and the side clearance is 1-Lipschitz). The path also
//! stays inside the tube the reach boxes allow: at a progress coordinate y
//! its lateral coordinate lies within the hull of the boxes of some pair of
//! consecutive waypoints whose progress ranges contain y.
//!
//! Two grown obstacles whose open boxes overlap form one connected blob; a
//! blob that overlaps the tube's left edge and its right edge, lying wholly
//! between the start's and the goal's progress, cuts the tube from side to
//! side, and a path from the start to the goal would have to cross it. So
//! every margin d at which such a blob exists is infeasible (at r = 0 only
//! obstacles that overlap join: a wall drawn from several rectangles); joins and
//! contacts only grow with r, and the least such d, found by bisection, is
//! an upper bound on d_safe. It is exact geometry, so it changes no optimum;
//! it tightens d_safe's range where the dynamics, not the map, forbid going
//! round a cluster of pillars, which the relaxation cannot see.

use super::reach::StateBox;
use crate::geometry::Rect;

/// Bisection steps (the range shrinks by 2⁻⁴⁰).
const BISECTIONS: usize = 40;

/// What the bound needs besides the obstacles.
pub(super) struct Tube<'a> {
    /// Start and goal positions (horizontal).
    pub start: [f64; 2],
    /// Goal position (horizontal).
    pub goal: [f64; 2],
    /// The reach boxes, one per waypoint.
    pub boxes: &'a [StateBox],
    /// How much less than d the segments are sure to keep: 0 under shared
    /// sides, L/2 under the step margin.
    pub segment_slack: f64,
}

/// A rectangle in (lateral, progress) coordinates.
#[derive(Debug, Clone, Copy)]
struct Frame {
    lat: (f64, f64),
    prog: (f64, f64),
}

/// The result of [`bound`]: d_safe's new upper end, or the obstacles that
/// wall the way off at the range's lower end.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Separation {
    /// d_safe ≤ this.
    Bound(f64),
    /// Already at d_lo these obstacles (indices) form a wall.
    Walled(Vec<usize>),
}

/// The least margin in `(d_lo, d_hi]` at which the grown obstacles wall
/// the tube off, as an upper bound on d_safe (`d_hi` when none does).
pub(super) fn bound(obstacles: &[Rect], tube: &Tube, (d_lo, d_hi): (f64, f64)) -> Separation {
    let along_y = (tube.goal[1] - tube.start[1]).abs() >= (tube.goal[0] - tube.start[0]).abs();
    let (prog_axis, lat_axis) = if along_y { (1, 0) } else { (0, 1) };
    let sign = if tube.goal[prog_axis] >= tube.start[prog_axis] {
        1.0
    } else {
        -1.0
    };
    // Progress is measured so that it grows from the start to the goal.
    let prog = |lo: f64, hi: f64| {
        if sign > 0.0 {
            (lo, hi)
        } else {
            (-hi, -lo)
        }
    };
    let frames: Vec<Frame> = obstacles
        .iter()
        .map(|o| {
            let r = [(o.x_min, o.x_max), (o.y_min, o.y_max)];
            Frame {
                lat: r[lat_axis],
                prog: prog(r[prog_axis].0, r[prog_axis].1),
            }
        })
        .collect();
    let pairs: Vec<Frame> = tube
        .boxes
        .windows(2)
        .map(|w| {
            let hull = |a: usize| {
                (
                    w[0].p[a].lo.min(w[1].p[a].lo),
                    w[0].p[a].hi.max(w[1].p[a].hi),
                )
            };
            let p = hull(prog_axis);
            Frame {
                lat: hull(lat_axis),
                prog: prog(p.0, p.1),
            }
        })
        .collect();
    let (p_start, p_goal) = (sign * tube.start[prog_axis], sign * tube.goal[prog_axis]);
    // Under the step margin a segment keeps at least the inflated
    // obstacle itself clear (d_safe ≥ L/2), so r never drops below 0.
    let r = |d: f64| (d - tube.segment_slack).max(0.0);
    // Only obstacles wholly between the start and the goal (grown by r) can
    // be part of a cut. At the range's lower end that decides feasibility
    // itself (every margin above it keeps that one too); for the bisection,
    // the obstacles eligible at every margin of the range keep `walled`
    // monotone.
    let eligible_at = |r: f64| -> Vec<usize> {
        (0..frames.len())
            .filter(|&k| frames[k].prog.0 - r > p_start && frames[k].prog.1 + r < p_goal)
            .collect()
    };
    let at_lo = eligible_at(r(d_lo));
    if let Some(wall) = walled_at(obstacles, &frames, &at_lo, &pairs, r(d_lo)) {
        return Separation::Walled(wall);
    }
    let eligible = eligible_at(r(d_hi));
    if eligible.is_empty() {
        return Separation::Bound(d_hi);
    }
    let walled = |d: f64| walled_at(obstacles, &frames, &eligible, &pairs, r(d));
    if walled(d_hi).is_none() {
        return Separation::Bound(d_hi);
    }
    let (mut lo, mut hi) = (d_lo, d_hi);
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if walled(mid).is_some() {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Separation::Bound(hi)
}

/// The members of a blob of `eligible` obstacles grown by `r` that overlaps
/// both edges of the tube, if there is one.
fn walled_at(
    obstacles: &[Rect],
    frames: &[Frame],
    eligible: &[usize],
    pairs: &[Frame],
    r: f64,
) -> Option<Vec<usize>> {
    let m = eligible.len();
    let mut parent: Vec<usize> = (0..m).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for i in 0..m {
        for j in i + 1..m {
            if joins(&obstacles[eligible[i]], &obstacles[eligible[j]], r) {
                let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                parent[ri] = rj;
            }
        }
    }
    let mut left = vec![false; m];
    let mut right = vec![false; m];
    for (i, &k) in eligible.iter().enumerate() {
        let f = &frames[k];
        let (lo, hi) = tube_edges(pairs, (f.prog.0 - r, f.prog.1 + r));
        let c = root(&mut parent, i);
        left[c] |= f.lat.0 - r < lo;
        right[c] |= f.lat.1 + r > hi;
    }
    let c = (0..m).find(|&c| left[c] && right[c])?;
    Some(
        (0..m)
            .filter(|&i| root(&mut parent, i) == c)
            .map(|i| eligible[i])
            .collect(),
    )
}

/// A gap of a wall that the inflated drone cannot pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct NarrowGap {
    /// The two obstacles (indices), lower first.
    pub between: (usize, usize),
    /// Their raw gap, m.
    pub width: f64,
    /// What the leader's centre needs: the gap between the two grown
    /// obstacles' raw boxes would have to exceed this, m.
    pub need: f64,
    /// The middle of the gap (horizontal).
    pub at: [f64; 2],
}

impl NarrowGap {
    /// "the gap between obstacles[a] and obstacles[b] at (x, y) is …",
    /// with `r` the margin the need includes beyond the inflated drone.
    pub fn describe(&self, r: f64) -> String {
        format!(
            "the gap between obstacles[{}] and obstacles[{}] at ({:.2}, {:.2}) is {:.3} m, \
             narrower than the {:.3} m the leader needs there (both inflations + 2 × \
             drones.radius{})",
            self.between.0,
            self.between.1,
            self.at[0],
            self.at[1],
            self.width,
            self.need,
            if r > 0.0 {
                format!(" + 2 × the least margin {r:.3} m")
            } else {
                String::new()
            },
        )
    }
}

/// The narrowest gap between two members of `wall` whose raw boxes stay
/// apart, with nothing drawn in its middle, but whose grown boxes
/// (`grown[k]`, grown further by `r`) join: the place where a wider passage
/// would open the wall. `None` when every
/// member overlaps its neighbours already in the raw map (one drawn wall).
pub(super) fn narrowest_gap(
    raw: &[Rect],
    grown: &[Rect],
    wall: &[usize],
    r: f64,
) -> Option<NarrowGap> {
    let mut best: Option<NarrowGap> = None;
    for (n, &a) in wall.iter().enumerate() {
        for &b in &wall[n + 1..] {
            let [gx, gy] = raw[a].gaps(&raw[b]);
            let width = gx.max(0.0).hypot(gy.max(0.0));
            if width <= 0.0
                || !joins(&grown[a], &grown[b], r)
                || best.is_some_and(|g| g.width <= width)
            {
                continue;
            }
            // Per axis the middle of the gap, or of the overlap where the
            // two boxes share a span.
            let mid = |lo_a: f64, hi_a: f64, lo_b: f64, hi_b: f64| {
                if hi_a < lo_b {
                    0.5 * (hi_a + lo_b)
                } else if hi_b < lo_a {
                    0.5 * (hi_b + lo_a)
                } else {
                    0.5 * (lo_a.max(lo_b) + hi_a.min(hi_b))
                }
            };
            let (ra, rb) = (&raw[a], &raw[b]);
            let at = [
                mid(ra.x_min, ra.x_max, rb.x_min, rb.x_max),
                mid(ra.y_min, ra.y_max, rb.y_min, rb.y_max),
            ];
            // A gap that a third obstacle fills as drawn is no passage.
            if raw.iter().any(|o| o.distance(at) == 0.0) {
                continue;
            }
            let grow = |k: usize| grown[k].x_max - raw[k].x_max;
            best = Some(NarrowGap {
                between: (a.min(b), a.max(b)),
                width,
                need: grow(a) + grow(b) + 2.0 * r,
                at,
            });
        }
    }
    best
}

/// Whether `a` and `b`, each grown by `r`, form one blob. Signed gaps,
/// negative where the two overlap, so that overlapping obstacles join even
/// at r = 0 (touching ones do not: a path may pass through the point they
/// share).
fn joins(a: &Rect, b: &Rect, r: f64) -> bool {
    a.gaps(b).iter().all(|&g| g < 2.0 * r)
}

/// Over the open progress range `span`: the largest left edge and the
/// least right edge of the tube (each at the progress where it is most
/// extreme). The edges are piecewise constant between the pairs' ends, and
/// at an end more pairs count (closed ranges), so the open pieces between
/// consecutive ends hold the extremes.
fn tube_edges(pairs: &[Frame], span: (f64, f64)) -> (f64, f64) {
    let mut cuts: Vec<f64> = pairs
        .iter()
        .flat_map(|p| [p.prog.0, p.prog.1])
        .filter(|&y| y > span.0 && y < span.1)
        .collect();
    cuts.push(span.0);
    cuts.push(span.1);
    cuts.sort_by(f64::total_cmp);
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for w in cuts.windows(2) {
        let y = 0.5 * (w[0] + w[1]);
        // The tube's edges at y: the widest reach of any pair containing
        // it; where none does, nothing is reachable.
        let (mut l, mut h) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in pairs.iter().filter(|p| p.prog.0 <= y && y <= p.prog.1) {
            l = l.min(p.lat.0);
            h = h.max(p.lat.1);
        }
        lo = lo.max(l);
        hi = hi.min(h);
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::reach::Interval;

    /// Waypoint boxes that make the tube the strip x ∈ [−5, 5] from y = 0
    /// to y = 40.
    fn strip() -> Vec<StateBox> {
        let iv = |lo, hi| Interval { lo, hi };
        (0..=40)
            .map(|i| StateBox {
                p: [
                    iv(-5.0, 5.0),
                    iv(i as f64 - 0.5, i as f64 + 0.5),
                    iv(2.0, 2.0),
                ],
                u: [iv(-1.0, 1.0), iv(3.0, 4.0), iv(0.0, 0.0)],
            })
            .collect()
    }

    /// Independent check: whether the start reaches the goal on a grid of
    /// spacing `h` over the strip, through points outside every obstacle's
    /// open box grown by `r` (a flood fill, no blobs, no tube edges).
    fn grid_connected(obstacles: &[Rect], r: f64, h: f64) -> bool {
        let (nx, ny) = ((10.0 / h) as usize + 1, (40.0 / h) as usize + 1);
        let at = |i: usize, j: usize| [-5.0 + i as f64 * h, j as f64 * h];
        let free = |i: usize, j: usize| {
            let p = at(i, j);
            !obstacles.iter().any(|o| o.grown(r).contains(p))
        };
        let mut seen = vec![false; nx * ny];
        let start = (nx / 2, 0);
        let mut stack = vec![start];
        seen[start.1 * nx + start.0] = true;
        while let Some((i, j)) = stack.pop() {
            if j == ny - 1 {
                return true;
            }
            let next = [
                (i.wrapping_sub(1), j),
                (i + 1, j),
                (i, j.wrapping_sub(1)),
                (i, j + 1),
            ];
            for (a, b) in next {
                if a < nx && b < ny && !seen[b * nx + a] && free(a, b) {
                    seen[b * nx + a] = true;
                    stack.push((a, b));
                }
            }
        }
        false
    }

    /// Fields from the shared deterministic generator, the same on every
    /// run.
    fn fields(seed: u64, count: usize) -> Vec<Rect> {
        let mut rng = crate::rng::SplitMix64(seed);
        let mut next = move || rng.unit();
        (0..count)
            .map(|_| Rect::new([-5.0 + 10.0 * next(), 15.0 + 10.0 * next()], [0.7, 0.7]))
            .collect()
    }

    fn tube(boxes: &[StateBox], segment_slack: f64) -> Tube<'_> {
        Tube {
            start: [0.0, 0.0],
            goal: [0.0, 40.0],
            boxes,
            segment_slack,
        }
    }

    #[test]
    fn the_bound_is_where_a_flood_fill_stops_reaching_the_goal() {
        let boxes = strip();
        let h = 0.02;
        let mut bounded = 0;
        for seed in 1..=12 {
            let obstacles = fields(seed, 8);
            let Separation::Bound(d) = bound(&obstacles, &tube(&boxes, 0.0), (0.05, 3.0)) else {
                // Walled already at 0.05 m: the grid agrees.
                assert!(!grid_connected(&obstacles, 0.05 + h, h), "seed {seed}");
                continue;
            };
            // Below the bound the grid finds a way; above it, none (the
            // grid resolves the geometry to about its spacing).
            assert!(
                grid_connected(&obstacles, d - 3.0 * h, h),
                "seed {seed}: bound {d}"
            );
            if d < 3.0 {
                bounded += 1;
                assert!(
                    !grid_connected(&obstacles, d + 3.0 * h, h),
                    "seed {seed}: bound {d}"
                );
            }
        }
        // The fields are dense enough that most wall the strip off inside
        // the range: the check is not vacuous.
        assert!(bounded >= 6, "only {bounded} of 12 fields bounded d_safe");
    }

    #[test]
    fn the_step_margin_shifts_the_bound_by_half_a_step() {
        let boxes = strip();
        let obstacles = fields(3, 8);
        let got = |slack| match bound(&obstacles, &tube(&boxes, slack), (0.0, 10.0)) {
            Separation::Bound(d) => d,
            Separation::Walled(w) => panic!("walled at 0 by {w:?}"),
        };
        let (shared, step) = (got(0.0), got(0.8));
        assert!(shared < 10.0, "the field walls the strip off");
        assert!((step - shared - 0.8).abs() < 1e-9, "{shared} → {step}");
    }

    #[test]
    fn a_row_of_pillars_walls_the_way_and_is_named() {
        let boxes = strip();
        // Five pillars across the strip, 0.4 m apart and 0.7 m from its
        // edges; a sixth, 10 m beyond the row, plays no part.
        let mut obstacles: Vec<Rect> = (0..5)
            .map(|k| Rect::new([-3.6 + 1.8 * k as f64, 20.0], [0.7, 0.7]))
            .collect();
        obstacles.push(Rect::new([0.0, 30.0], [0.7, 0.7]));
        match bound(&obstacles, &tube(&boxes, 0.0), (0.75, 1.0)) {
            Separation::Walled(w) => assert_eq!(w, vec![0, 1, 2, 3, 4]),
            other => panic!("expected a wall, got {other:?}"),
        }
        // The pillars join at 0.2 m, the row meets the edges at 0.7 m.
        match bound(&obstacles, &tube(&boxes, 0.0), (0.0, 1.0)) {
            Separation::Bound(d) => assert!((d - 0.7).abs() < 1e-9, "bound {d}"),
            other => panic!("expected a bound, got {other:?}"),
        }
        // An obstacle reaching back to the start's progress cannot be part
        // of a cut: the same row there bounds nothing.
        let near: Vec<Rect> = (0..5)
            .map(|k| Rect::new([-3.6 + 1.8 * k as f64, 0.5], [0.7, 0.7]))
            .collect();
        assert_eq!(
            bound(&near, &tube(&boxes, 0.0), (0.0, 1.0)),
            Separation::Bound(1.0)
        );
    }

    #[test]
    fn overlapping_rectangles_across_the_strip_wall_it_off_at_any_margin() {
        let boxes = strip();
        // A wall drawn as three overlapping rectangles from edge to edge.
        let wall = [
            Rect::new([-3.5, 20.0], [2.0, 0.5]),
            Rect::new([0.0, 20.2], [2.0, 0.5]),
            Rect::new([3.5, 20.0], [2.0, 0.5]),
        ];
        for slack in [0.0, 0.8] {
            assert_eq!(
                bound(&wall, &tube(&boxes, slack), (0.0, 1.0)),
                Separation::Walled(vec![0, 1, 2])
            );
        }
        assert!(!grid_connected(&wall, 0.0, 0.02));
        // The same rectangles only touching leave a point to pass through
        // at d = 0, and wall the way off at any positive margin.
        let touching = [
            Rect::new([-3.0, 20.0], [2.0, 0.5]),
            Rect::new([1.0, 20.0], [2.0, 0.5]),
            Rect::new([4.0, 20.0], [1.0, 0.5]),
        ];
        match bound(&touching, &tube(&boxes, 0.0), (0.0, 1.0)) {
            Separation::Bound(d) => assert!(d < 1e-9, "bound {d}"),
            other => panic!("expected a bound, got {other:?}"),
        }
    }
}
