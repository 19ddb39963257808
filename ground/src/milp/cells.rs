//! The free space around the obstacles as a union of convex cells.
//!
//! For a margin d the leader may stand anywhere outside every inflated
//! obstacle grown by d on each side (square corners: the region the MILP's
//! four half-planes per obstacle describe). That free space is cut into
//! horizontal bands at the obstacles' grown y edges, and each band into the
//! x intervals between the grown obstacles that span it. Every bound of a
//! cell is affine in d (an edge moves out by d as the margin grows), so one
//! list of cells serves every d in the model's range.
//!
//! The decomposition is exact, not an approximation: for every d in
//! [d_lo, d_hi], a point lies in some cell at margin d exactly when it keeps
//! d from every obstacle side as the per-obstacle disjunction demands.
//! Growing d only merges x intervals (a gap closes and its cell becomes
//! empty by its own bounds), but it can reorder the y edges (a band between
//! two obstacles one above the other closes and they start to share a
//! band); the bands are only valid while the y order stays the same, which
//! [`decompose`] checks, returning `None` if it does not hold.

use highs::{Col, RowProblem};

use super::reach::StateBox;
use crate::geometry::Rect;

/// `at0 + slope·d`: an obstacle edge grown by the margin d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Position at d = 0, m.
    pub at0: f64,
    /// −1 for a lower (left, bottom) edge, +1 for an upper (right, top) one.
    pub slope: f64,
}

impl Edge {
    /// Position at margin `d`.
    pub fn at(&self, d: f64) -> f64 {
        self.at0 + self.slope * d
    }
}

/// One convex cell: `lo[a](d) ≤ p_a ≤ hi[a](d)` for the axes a = x, y;
/// `None` is unbounded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Lower bounds on x and y.
    pub lo: [Option<Edge>; 2],
    /// Upper bounds on x and y.
    pub hi: [Option<Edge>; 2],
}

impl Cell {
    /// True if `p` lies in the cell at margin `d` (within `tol`).
    pub fn contains(&self, p: [f64; 2], d: f64, tol: f64) -> bool {
        (0..2).all(|a| {
            self.lo[a].is_none_or(|e| p[a] >= e.at(d) - tol)
                && self.hi[a].is_none_or(|e| p[a] <= e.at(d) + tol)
        })
    }

    /// The smallest clearance of `p` to the cell's bounds at margin `d`
    /// (negative outside).
    pub fn slack(&self, p: [f64; 2], d: f64) -> f64 {
        let mut s = f64::INFINITY;
        for (a, &pa) in p.iter().enumerate() {
            if let Some(e) = self.lo[a] {
                s = s.min(pa - e.at(d));
            }
            if let Some(e) = self.hi[a] {
                s = s.min(e.at(d) - pa);
            }
        }
        s
    }

    /// The largest margin in `[d_lo, d_hi]` at which the cell is not empty,
    /// or −∞ if it is empty over the whole range.
    pub fn closes_at(&self, d_lo: f64, d_hi: f64) -> f64 {
        let (mut lo, mut hi) = (d_lo, d_hi);
        for a in 0..2 {
            let (Some(l), Some(h)) = (self.lo[a], self.hi[a]) else {
                continue;
            };
            // l(d) ≤ h(d)  ⇔  k·d ≤ c
            let (k, c) = (l.slope - h.slope, h.at0 - l.at0);
            if k > 0.0 {
                hi = hi.min(c / k);
            } else if k < 0.0 {
                lo = lo.max(c / k);
            } else if c < 0.0 {
                return f64::NEG_INFINITY;
            }
        }
        if lo <= hi {
            hi
        } else {
            f64::NEG_INFINITY
        }
    }

    /// The widest extent of the cell over the margins in `[d_lo, d_hi]`,
    /// per axis (`lo`, `hi`), for testing it against a reachable box.
    pub fn extent(&self, d_lo: f64, d_hi: f64) -> [(f64, f64); 2] {
        [0, 1].map(|a| {
            let lo = self.lo[a].map_or(f64::NEG_INFINITY, |e| e.at(d_lo).min(e.at(d_hi)));
            let hi = self.hi[a].map_or(f64::INFINITY, |e| e.at(d_lo).max(e.at(d_hi)));
            (lo, hi)
        })
    }
}

/// Sorts edges by position at `d_lo`, upper edges before lower ones where
/// they meet (so that a gap of exactly 2·d_lo still gets its cell).
fn sort_at(edges: &mut [Edge], d_lo: f64) {
    edges.sort_by(|a, b| {
        a.at(d_lo)
            .total_cmp(&b.at(d_lo))
            .then(b.slope.total_cmp(&a.slope))
    });
}

/// The cells of the free space for margins in `[d_lo, d_hi]`, or `None` if
/// two y edges change order within that range (the bands would not be
/// valid for every margin; the caller falls back to per-obstacle sides).
///
/// # Panics
/// If `d_lo > d_hi` (a programmer error).
pub fn decompose(obstacles: &[Rect], d_lo: f64, d_hi: f64) -> Option<Vec<Cell>> {
    assert!(d_lo <= d_hi, "margin range {d_lo}..{d_hi} is empty");
    let ys = y_edges(obstacles, d_lo);
    if ys.windows(2).any(|w| w[0].at(d_hi) > w[1].at(d_hi)) {
        return None;
    }
    Some(cells_in_bands(obstacles, &ys, d_lo))
}

/// The cells for the single margin `d` (always possible).
pub fn decompose_at(obstacles: &[Rect], d: f64) -> Vec<Cell> {
    cells_in_bands(obstacles, &y_edges(obstacles, d), d)
}

/// Every obstacle's grown bottom and top edge, in order at `d_lo`, without
/// repeats.
fn y_edges(obstacles: &[Rect], d_lo: f64) -> Vec<Edge> {
    let mut ys: Vec<Edge> = obstacles
        .iter()
        .flat_map(|o| {
            [
                Edge {
                    at0: o.y_min,
                    slope: -1.0,
                },
                Edge {
                    at0: o.y_max,
                    slope: 1.0,
                },
            ]
        })
        .collect();
    sort_at(&mut ys, d_lo);
    ys.dedup();
    ys
}

/// The bands between consecutive `ys`, each cut into the x intervals that no
/// grown obstacle spanning it covers, in the order at `d_lo`.
fn cells_in_bands(obstacles: &[Rect], ys: &[Edge], d_lo: f64) -> Vec<Cell> {
    let index = |e: Edge| ys.iter().position(|&y| y == e).expect("edge listed");
    // Band k lies between ys[k − 1] and ys[k] (unbounded at the ends). An
    // obstacle spans it if its bottom edge is at or below the band's lower
    // edge and its top at or above the band's upper edge in that order.
    let spans: Vec<(usize, usize)> = obstacles
        .iter()
        .map(|o| {
            (
                index(Edge {
                    at0: o.y_min,
                    slope: -1.0,
                }),
                index(Edge {
                    at0: o.y_max,
                    slope: 1.0,
                }),
            )
        })
        .collect();
    let mut cells = Vec::new();
    for k in 0..=ys.len() {
        let y_lo = k.checked_sub(1).map(|j| ys[j]);
        let y_hi = ys.get(k).copied();
        let mut xs: Vec<Edge> = Vec::new();
        for (o, &(bottom, top)) in obstacles.iter().zip(&spans) {
            if k >= 1 && bottom < k && top >= k {
                xs.push(Edge {
                    at0: o.x_min,
                    slope: -1.0,
                });
                xs.push(Edge {
                    at0: o.x_max,
                    slope: 1.0,
                });
            }
        }
        sort_at(&mut xs, d_lo);
        // Sweep: free x intervals are where no grown obstacle is open.
        let mut depth = 0usize;
        let mut free_from: Option<Edge> = None;
        for e in xs {
            if e.slope < 0.0 {
                if depth == 0 {
                    cells.push(Cell {
                        lo: [free_from, y_lo],
                        hi: [Some(e), y_hi],
                    });
                }
                depth += 1;
            } else {
                depth -= 1;
                if depth == 0 {
                    free_from = Some(e);
                }
            }
        }
        cells.push(Cell {
            lo: [free_from, y_lo],
            hi: [None, y_hi],
        });
    }
    cells
}

/// True if some point of the horizontal box `[x, y]` keeps margin `d` from
/// every obstacle side.
pub fn box_has_margin(obstacles: &[Rect], b: [(f64, f64); 2], d: f64) -> bool {
    decompose_at(obstacles, d).iter().any(|c| {
        (0..2).all(|a| {
            let lo = c.lo[a].map_or(f64::NEG_INFINITY, |e| e.at(d)).max(b[a].0);
            let hi = c.hi[a].map_or(f64::INFINITY, |e| e.at(d)).min(b[a].1);
            lo <= hi
        })
    })
}

/// The largest margin any point of the box `b` can keep, bracketed from
/// above within `tol` (so the result is a valid upper bound), searched in
/// `[d_lo, d_hi]`: `None` if no point keeps even `d_lo`, `d_hi` if every
/// margin up to it is possible.
pub fn max_margin(
    obstacles: &[Rect],
    b: [(f64, f64); 2],
    (d_lo, d_hi): (f64, f64),
    tol: f64,
) -> Option<f64> {
    if !box_has_margin(obstacles, b, d_lo) {
        return None;
    }
    if box_has_margin(obstacles, b, d_hi) {
        return Some(d_hi);
    }
    // The free space shrinks as the margin grows: bisect.
    let (mut ok, mut bad) = (d_lo, d_hi);
    while bad - ok > tol {
        let mid = 0.5 * (ok + bad);
        if box_has_margin(obstacles, b, mid) {
            ok = mid;
        } else {
            bad = mid;
        }
    }
    Some(bad)
}

/// Rows that keep every waypoint in one cell of the free space, with
/// big-M constants from the reachable boxes. A waypoint whose box meets one
/// cell only gets that cell's bounds as plain rows; otherwise one binary
/// per reachable cell, exactly one of them set. With `guide` (a path of
/// horizontal positions), each binary is fixed to the cell the guide point
/// is deepest in.
///
/// Returns the number of binaries, or the waypoint whose box meets no cell.
pub fn add_cell_rows(
    pb: &mut RowProblem,
    cells: &[Cell],
    p: &[[Col; 3]],
    d_safe: Col,
    boxes: &[StateBox],
    (d_lo, d_hi): (f64, f64),
    guide: Option<(&[[f64; 2]], f64)>,
) -> Result<usize, usize> {
    let mut binaries = 0;
    for (i, b) in boxes.iter().enumerate() {
        let reachable: Vec<&Cell> = cells
            .iter()
            .filter(|c| {
                let e = c.extent(d_lo, d_hi);
                (0..2).all(|a| e[a].0 <= b.p[a].hi && e[a].1 >= b.p[a].lo)
            })
            .collect();
        if reachable.is_empty() {
            return Err(i);
        }
        let chosen = guide.map(|(path, d)| {
            (0..reachable.len())
                .max_by(|&x, &y| {
                    reachable[x]
                        .slack(path[i], d)
                        .total_cmp(&reachable[y].slack(path[i], d))
                })
                .unwrap_or(0)
        });
        let zs: Vec<Option<Col>> = if reachable.len() == 1 {
            vec![None]
        } else {
            binaries += reachable.len();
            let zs: Vec<Col> = (0..reachable.len())
                .map(|k| match chosen {
                    Some(c) => {
                        let v = if c == k { 1.0 } else { 0.0 };
                        pb.add_column(0.0, v..=v)
                    }
                    None => pb.add_integer_column(0.0, 0..=1),
                })
                .collect();
            pb.add_row(1.0..=1.0, zs.iter().map(|&z| (z, 1.0)));
            zs.into_iter().map(Some).collect()
        };
        for (cell, z) in reachable.iter().zip(zs) {
            for (a, &col) in p[i][..2].iter().enumerate() {
                // σ·p − κ·d ≥ β: lower bound p ≥ at0 + slope·d (σ = 1,
                // κ = slope, β = at0); upper bound p ≤ at0 + slope·d
                // (σ = −1, κ = −slope, β = −at0).
                let rows = [(cell.lo[a], 1.0), (cell.hi[a], -1.0)];
                for (edge, sigma) in rows {
                    let Some(e) = edge else { continue };
                    let (kappa, beta) = (sigma * e.slope, sigma * e.at0);
                    let worst_kd = (kappa * d_lo).max(kappa * d_hi);
                    let least = if sigma > 0.0 { b.p[a].lo } else { -b.p[a].hi };
                    // The whole box keeps the bound at every margin: no row.
                    let m = beta + worst_kd - least;
                    if m <= 0.0 {
                        continue;
                    }
                    let mut terms = vec![(col, sigma)];
                    if kappa != 0.0 {
                        terms.push((d_safe, -kappa));
                    }
                    match z {
                        // σ·p − κ·d − M z ≥ β − M: z = 0 relaxes the row
                        // for every point of the box and every margin.
                        Some(z) => {
                            terms.push((z, -m));
                            pb.add_row(beta - m.., terms);
                        }
                        None => {
                            pb.add_row(beta.., terms);
                        }
                    }
                }
            }
        }
    }
    Ok(binaries)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The per-obstacle rule the MILP states directly: beyond one side of
    /// every obstacle grown by d.
    fn free(obstacles: &[Rect], p: [f64; 2], d: f64) -> bool {
        obstacles.iter().all(|o| o.side_clearance(p) >= d)
    }

    /// Points on a grown obstacle's boundary are decided by rounding either
    /// way; the comparisons skip them.
    fn on_boundary(obstacles: &[Rect], p: [f64; 2], d: f64) -> bool {
        obstacles
            .iter()
            .any(|o| (o.side_clearance(p) - d).abs() < 1e-9)
    }

    fn corridor() -> Vec<Rect> {
        [
            ([-7.5, 12.5], [5.0, 3.5]),
            ([7.5, 12.5], [5.0, 3.5]),
            ([-5.5, 20.0], [5.0, 4.0]),
            ([8.5, 20.0], [5.0, 4.0]),
            ([-4.5, 27.5], [5.0, 3.5]),
            ([10.5, 27.5], [5.0, 3.5]),
        ]
        .iter()
        .map(|&(c, h)| Rect::new(c, h).grown(0.2))
        .collect()
    }

    #[test]
    fn corridor_cells_match_the_disjunction_on_a_grid() {
        let obstacles = corridor();
        let cells = decompose(&obstacles, 0.8, 2.14).expect("stable y order");
        let mut inside = 0;
        for d in [0.8, 1.0, 1.07, 1.3, 1.8, 1.9, 2.14] {
            for i in 0..=200 {
                for j in 0..=200 {
                    let p = [-20.0 + 0.2 * i as f64, -5.0 + 0.25 * j as f64];
                    if on_boundary(&obstacles, p, d) {
                        continue;
                    }
                    let want = free(&obstacles, p, d);
                    let got = cells.iter().any(|c| c.contains(p, d, 0.0));
                    assert_eq!(got, want, "p = {p:?}, d = {d}");
                    inside += usize::from(!want);
                }
            }
        }
        assert!(inside > 10_000, "the grid must hit the obstacles: {inside}");
        // Between the walls at y = 20 the gap of 3.6 m closes at d = 1.8.
        let gap = |d: f64| {
            cells
                .iter()
                .filter(|c| c.contains([1.5, 20.0], d, 0.0))
                .count()
        };
        assert_eq!(gap(1.79), 1);
        assert_eq!(gap(1.81), 0);
    }

    #[test]
    fn reordered_y_edges_are_refused() {
        // Two obstacles 1 m apart vertically: the band between them closes
        // at d = 0.5, inside the range.
        let obstacles = [
            Rect::new([0.0, 0.0], [1.0, 1.0]),
            Rect::new([3.0, 3.0], [1.0, 1.0]),
        ];
        assert!(decompose(&obstacles, 0.1, 0.4).is_some());
        assert!(decompose(&obstacles, 0.1, 0.6).is_none());
    }

    fn rect() -> impl Strategy<Value = Rect> {
        (-10.0..10.0f64, -10.0..10.0f64, 0.1..4.0f64, 0.1..4.0f64)
            .prop_map(|(x, y, hx, hy)| Rect::new([x, y], [hx, hy]))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]
        /// Random obstacle sets (overlapping ones included) and margins:
        /// a point is in some cell exactly when it is free.
        #[test]
        fn cells_are_exactly_the_free_space(
            obstacles in prop::collection::vec(rect(), 1..6),
            d_lo in 0.0..1.0f64,
            width in 0.0..1.5f64,
            points in prop::collection::vec((-16.0..16.0f64, -16.0..16.0f64, 0.0..1.0f64), 200),
        ) {
            let d_hi = d_lo + width;
            // Too many refusals fail the test (proptest's reject limit), so
            // it cannot pass by refusing everything.
            let cells = decompose(&obstacles, d_lo, d_hi);
            prop_assume!(cells.is_some());
            if let Some(cells) = cells {
                for (x, y, f) in points {
                    let d = d_lo + f * width;
                    let p = [x, y];
                    if on_boundary(&obstacles, p, d) {
                        continue;
                    }
                    let got = cells.iter().any(|c| c.contains(p, d, 0.0));
                    prop_assert_eq!(got, free(&obstacles, p, d), "p = {:?}, d = {}", p, d);
                }
            }
        }
    }
}
