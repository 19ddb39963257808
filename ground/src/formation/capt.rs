//! The assignment-based formation change (after CAPT, Turpin, Michael &
//! Kumar, IJRR 2014): target slots at the narrowest point on a lattice that
//! fits the box, drones assigned to them by least Σ‖G − S‖².
//!
//! Every drone then moves along its straight segment S_k → G_k,min with one
//! progress σ shared by all (the schedule's rule). With the assignment
//! optimal and both the slots and the targets pairwise at least √2·c apart,
//! no two drones are closer than c at any σ ∈ [0, 1] (docs/method.md,
//! "Assignment-based formation change", derives it). This module chooses
//! the targets, assigns, and reports the numbers of that condition; it
//! refuses, naming the condition, when the condition cannot be met. The
//! exact minimum over σ of every pair is computed too, from the result alone.

use std::fmt;
use std::time::Instant;

use onboard::geometry::{distance_2d, point_segment_distance_2d, segment_segment_distance_2d};
use serde::Serialize;

use super::assignment;
use super::problem::{Problem, TOLERANCE};
use crate::geometry::closest_pair;

/// The factor on the separation threshold that slots and targets must keep
/// for the guarantee: √2.
pub const GUARANTEE_FACTOR: f64 = std::f64::consts::SQRT_2;

/// How the chosen targets are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Layout {
    /// The slots themselves, clamped into the box.
    Projection,
    /// `columns` × `rows` lattice points, `spacing` = [Δh, Δl] apart, first
    /// point at `origin` = [h, l].
    Lattice {
        /// Columns (across the corridor).
        columns: usize,
        /// Rows (along it).
        rows: usize,
        /// [Δh, Δl] (m).
        spacing: [f64; 2],
        /// The point of column 0, row 0: [h, l] (m).
        origin: [f64; 2],
    },
}

/// The guarantee's conditions, as measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Conditions {
    /// √2·c (m): what slots and targets must keep.
    pub required: f64,
    /// Smallest distance between two slots S_k (m); `None` for one drone.
    pub min_slot_distance: Option<f64>,
    /// Smallest distance between two targets G_k,min (m).
    pub min_target_distance: Option<f64>,
    /// Both at least `required` (within 1e-9 m); the assignment is optimal
    /// by construction. When they fail, the exact pairwise check of the
    /// motion may still accept.
    pub held: bool,
}

/// The search's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// G_k,min = [h, l] per drone (m).
    pub narrowest: Vec<[f64; 2]>,
    /// Σ_k ‖G_k,min − S_k‖² (m²), the objective minimised.
    pub sum_squared: f64,
    /// Σ_k ‖G_k,min − S_k‖ (m).
    pub shape_cost: f64,
    /// The targets' layout.
    pub layout: Layout,
    /// The guarantee's conditions.
    pub conditions: Conditions,
    /// Exact smallest distance of any pair over σ ∈ [0, 1] in the (h, l)
    /// plane (m); `None` for one drone.
    pub min_transition_distance: Option<f64>,
    /// q: the along-track scale the search used (see [`search`]).
    pub along_scale: f64,
    /// Target sets whose assignment was solved.
    pub candidates: usize,
    /// Wall-clock time (s).
    pub solve_s: f64,
}

/// A condition of the guarantee that cannot be met.
#[derive(Debug, Clone, PartialEq)]
pub enum ConditionError {
    /// Two drones moving in step come closer than c (possible when two
    /// slots are closer than √2·c).
    TransitionTooClose {
        /// First drone.
        a: usize,
        /// Second drone.
        b: usize,
        /// Their least distance in (h, l) (m).
        distance: f64,
        /// c (m).
        threshold: f64,
    },
    /// No lattice with spacing c holds every drone in the box.
    NoLattice {
        /// Drones.
        drones: usize,
        /// The most a lattice at that spacing holds in the box.
        fit: usize,
        /// The spacing (m).
        required: f64,
        /// Box width (m).
        width: f64,
        /// Box length l_max (m).
        length: f64,
    },
}

impl ConditionError {
    /// How many drones fit, when that is the reason.
    pub fn fit(&self) -> Option<usize> {
        match *self {
            Self::NoLattice { fit, .. } => Some(fit),
            Self::TransitionTooClose { .. } => None,
        }
    }
}

impl fmt::Display for ConditionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::TransitionTooClose {
                a,
                b,
                distance,
                threshold,
            } => write!(
                f,
                "moving in step to their assigned targets, drones {a} and {b} come \
                 {distance:.3} m close, less than {threshold:.3} m (their slots are closer \
                 than √2·c apart)"
            ),
            Self::NoLattice {
                drones,
                fit,
                required,
                width,
                length,
            } => write!(
                f,
                "a lattice {required:.3} m apart holds at most {fit} drones in the \
                 {width:.3} m × {length:.3} m box (lengths scaled by the leader's slowest \
                 speed over v_ref), not {drones}"
            ),
        }
    }
}

impl std::error::Error for ConditionError {}

/// Chooses targets and assigns drones (see the module doc).
///
/// `along_scale` q ∈ (0, 1] is the least ratio of Cartesian to Frenet
/// distance along the track (the leader's slowest speed over v_ref): the
/// search works in (h, q·l), where distances are at most the Cartesian
/// ones (up to curvature), and maps the targets back.
pub fn search(problem: &Problem, along_scale: f64) -> Result<Transition, ConditionError> {
    let started = Instant::now();
    let q = if along_scale.is_finite() && along_scale > 0.0 {
        along_scale.min(1.0)
    } else {
        1.0
    };
    let c = problem.threshold();
    let scaled: Vec<[f64; 2]> = problem.slots().iter().map(|s| [s[0], q * s[1]]).collect();
    let space = Space {
        slots: &scaled,
        d: problem.d_safe(),
        l_max: q * problem.l_max(),
    };
    // Targets √2·c apart when the box has room, else as close as c: the
    // exact check below decides either way.
    let required = GUARANTEE_FACTOR * c;
    let sets = match space.candidates(required) {
        Ok(sets) => sets,
        Err(_) => space.candidates(c)?,
    };
    let (_, narrowest, layout, solved) = space.best_assignment(&sets);
    let unscale = |l: f64| (l / q).clamp(0.0, problem.l_max());
    let narrowest: Vec<[f64; 2]> = narrowest.iter().map(|g| [g[0], unscale(g[1])]).collect();
    // Accepted on the exact motion in (h, l), whatever the design's q.
    let slots = problem.slots();
    let least = min_transition_distance(slots, &narrowest);
    if let Some((a, b, distance)) = least.filter(|l| l.2 < c - TOLERANCE) {
        return Err(ConditionError::TransitionTooClose {
            a,
            b,
            distance,
            threshold: c,
        });
    }
    let min_slot = closest_pair(slots).map(|p| p.2);
    let min_target = closest_pair(&narrowest).map(|p| p.2);
    let apart = |d: Option<f64>| d.is_none_or(|d| d >= required - TOLERANCE);
    let conditions = Conditions {
        required,
        min_slot_distance: min_slot,
        min_target_distance: min_target,
        held: apart(min_slot) && apart(min_target),
    };
    let sum_squared = slots
        .iter()
        .zip(&narrowest)
        .map(|(s, g)| squared(*s, *g))
        .sum();
    let layout = match layout {
        Layout::Lattice {
            columns,
            rows,
            spacing,
            origin,
        } => Layout::Lattice {
            columns,
            rows,
            spacing: [spacing[0], spacing[1] / q],
            origin: [origin[0], origin[1] / q],
        },
        other => other,
    };
    Ok(Transition {
        shape_cost: slots
            .iter()
            .zip(&narrowest)
            .map(|(s, g)| distance_2d(*s, *g))
            .sum(),
        sum_squared,
        min_transition_distance: least.map(|l| l.2),
        narrowest,
        layout,
        conditions,
        along_scale: q,
        candidates: solved,
        solve_s: started.elapsed().as_secs_f64(),
    })
}

/// q for [`search`]: the least rate at which a point h to the side of the
/// leader's path advances along it, over v_ref. At lateral offset h the
/// point Π(t) + h·n(θ(t)) moves along the track at s − h·θ′ (s the
/// leader's speed, θ′ its turn rate, h positive on the left), so two
/// drones Δl apart at the same h are about Δl·(s − |h|·|θ′|)/v_ref apart in
/// Cartesian. Evaluated at every waypoint and interval midpoint of the
/// leader's piecewise-linear velocity, with |h| ≤ `h_max`; at least 0.05
/// so the search stays well posed. An estimate for the design: the
/// separation check of the Cartesian targets decides.
pub fn along_scale(leader_v: &[[f64; 3]], dt: f64, v_ref: f64, h_max: f64) -> f64 {
    let mut least = f64::INFINITY;
    for pair in leader_v.windows(2) {
        let a = [
            (pair[1][0] - pair[0][0]) / dt,
            (pair[1][1] - pair[0][1]) / dt,
        ];
        let mid = [
            0.5 * (pair[0][0] + pair[1][0]),
            0.5 * (pair[0][1] + pair[1][1]),
        ];
        for v in [[pair[0][0], pair[0][1]], mid, [pair[1][0], pair[1][1]]] {
            let s = v[0].hypot(v[1]);
            let turn = if s > 1e-9 {
                (v[0] * a[1] - v[1] * a[0]).abs() / (s * s)
            } else {
                0.0
            };
            least = least.min(s - h_max * turn);
        }
    }
    if least.is_finite() && v_ref > 0.0 {
        (least / v_ref).clamp(0.05, 1.0)
    } else {
        1.0
    }
}

/// Candidate target points and how they are laid out.
type TargetSet = (Vec<[f64; 2]>, Layout);

/// The search space in (h, q·l).
struct Space<'a> {
    slots: &'a [[f64; 2]],
    d: f64,
    l_max: f64,
}

impl Space<'_> {
    /// Solves the assignment for the target sets in order of their lower
    /// bound (each drone to its nearest point) and keeps the cheapest.
    fn best_assignment(&self, sets: &[TargetSet]) -> (f64, Vec<[f64; 2]>, Layout, usize) {
        let slots = self.slots;
        // (cost, set, column) of the cheapest so far.
        let mut best: Option<(f64, usize, Vec<usize>)> = None;
        let mut solved = 0;
        let mut order: Vec<(f64, usize)> = sets
            .iter()
            .enumerate()
            .map(|(n, (points, _))| (nearest_bound(slots, points), n))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (bound, n) in order {
            if best.as_ref().is_some_and(|b| bound >= b.0) {
                break;
            }
            let points = &sets[n].0;
            let cost = |i: usize, j: usize| squared(slots[i], points[j]);
            let Some(a) = assignment::solve(slots.len(), points.len(), cost) else {
                continue;
            };
            solved += 1;
            if best.as_ref().is_none_or(|b| a.cost < b.0) {
                best = Some((a.cost, n, a.column));
            }
        }
        let (cost, n, column) =
            best.expect("candidates() returns at least one set holding every drone");
        let (points, layout) = &sets[n];
        let column = untangle(slots, points, column, cost);
        let g = column.iter().map(|&j| points[j]).collect();
        (cost, g, *layout, solved)
    }
}

/// Relative tolerance within which two assignments' Σ‖G − S‖² count as
/// equal (the ties of symmetric layouts differ by rounding, ~1e-15).
const TIE_TOL: f64 = 1e-9;

/// Among the assignments as cheap as `column` (within [`TIE_TOL`]), one
/// whose segments S_k → G_k keep apart: swaps of two drones' targets that
/// leave Σ‖G − S‖² unchanged are made while they raise Σ over pairs of
/// min(segment distance, c_ref), c_ref the largest segment distance of the
/// start (a strict rise each time, so the search ends).
///
/// Symmetric formations make such ties exact: six abreast folding into two
/// columns of three pay the same Σ‖G − S‖² whichever of a column's rows each
/// of its three drones takes, and without a rule rounding decides. The order
/// matters downstream, though it does not for the guarantee (any optimal
/// assignment keeps c in step): crossing segments make the onboard QP
/// separate the two drones by the line between their targets, and on
/// six-line a crossing pair, chosen by a 2e-12 m change of the lateral
/// limit, made the flight take 19.31 s instead of 12.38 s
/// (docs/method.md, "Ties" in "Assignment-based formation change").
fn untangle(
    slots: &[[f64; 2]],
    points: &[[f64; 2]],
    mut column: Vec<usize>,
    cost: f64,
) -> Vec<usize> {
    let k = slots.len();
    let seg = |a: usize, ja: usize, b: usize, jb: usize| {
        segment_segment_distance_2d(slots[a], points[ja], slots[b], points[jb])
    };
    // The pairs' segment distances for the current column.
    let mut dist = vec![vec![0.0; k]; k];
    for a in 0..k {
        for b in a + 1..k {
            dist[a][b] = seg(a, column[a], b, column[b]);
            dist[b][a] = dist[a][b];
        }
    }
    let cap = dist.iter().flatten().copied().fold(0.0, f64::max);
    if cap <= 0.0 {
        return column;
    }
    let tol = TIE_TOL * cost.abs().max(1.0);
    // After a swap of a's and b's targets, their distances to every drone
    // (a's row, b's row).
    let (mut row_a, mut row_b) = (vec![0.0; k], vec![0.0; k]);
    for _ in 0..k * k {
        let mut swapped = false;
        for a in 0..k {
            for b in a + 1..k {
                let (ja, jb) = (column[a], column[b]);
                let delta = squared(slots[a], points[jb]) + squared(slots[b], points[ja])
                    - squared(slots[a], points[ja])
                    - squared(slots[b], points[jb]);
                if delta.abs() > tol {
                    continue;
                }
                // The change of Σ min(λ, cap) over the pairs involving a or b.
                row_a[b] = seg(a, jb, b, ja);
                row_b[a] = row_a[b];
                let mut gain = row_a[b].min(cap) - dist[a][b].min(cap);
                for o in (0..k).filter(|&o| o != a && o != b) {
                    row_a[o] = seg(a, jb, o, column[o]);
                    row_b[o] = seg(b, ja, o, column[o]);
                    gain += row_a[o].min(cap) + row_b[o].min(cap)
                        - dist[a][o].min(cap)
                        - dist[b][o].min(cap);
                }
                if gain > 1e-9 {
                    column.swap(a, b);
                    for o in (0..k).filter(|&o| o != a && o != b) {
                        (dist[a][o], dist[o][a]) = (row_a[o], row_a[o]);
                        (dist[b][o], dist[o][b]) = (row_b[o], row_b[o]);
                    }
                    (dist[a][b], dist[b][a]) = (row_a[b], row_a[b]);
                    swapped = true;
                }
            }
        }
        if !swapped {
            break;
        }
    }
    column
}

/// The exact smallest distance of two drones moving in step from their
/// slots to their targets (σ ∈ [0, 1]): the relative position runs along
/// the segment S_a − S_b → G_a − G_b, so its least norm is that segment's
/// distance from the origin.
pub fn min_transition_distance(
    slots: &[[f64; 2]],
    narrowest: &[[f64; 2]],
) -> Option<(usize, usize, f64)> {
    let mut least: Option<(usize, usize, f64)> = None;
    for a in 0..slots.len() {
        for b in a + 1..slots.len() {
            let u = [slots[a][0] - slots[b][0], slots[a][1] - slots[b][1]];
            let w = [
                narrowest[a][0] - narrowest[b][0],
                narrowest[a][1] - narrowest[b][1],
            ];
            let d = point_segment_distance_2d([0.0, 0.0], u, w);
            if least.is_none_or(|m| d < m.2) {
                least = Some((a, b, d));
            }
        }
    }
    least
}

fn squared(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (x, y) = (a[0] - b[0], a[1] - b[1]);
    x * x + y * y
}

fn nearest_bound(slots: &[[f64; 2]], points: &[[f64; 2]]) -> f64 {
    slots
        .iter()
        .map(|s| {
            points
                .iter()
                .map(|p| squared(*s, *p))
                .fold(f64::INFINITY, f64::min)
        })
        .sum()
}

/// Lattices at most this many rows or columns beyond the fewest that hold
/// every drone are tried (a spare row lets a ragged formation keep its rows).
const SPARE_LINES: usize = 1;

/// Every target set tried: the projection when it keeps √2·c, and for each
/// column count the lattices with the fewest rows (and one spare row), at
/// three spacings per direction (the slots' own extent spread over the
/// lattice, the closest allowed, the widest the box allows), placed where
/// the slots are and clamped into the box.
impl Space<'_> {
    fn candidates(&self, required: f64) -> Result<Vec<TargetSet>, ConditionError> {
        let slots = self.slots;
        let k = slots.len();
        let (d, l_max) = (self.d, self.l_max);
        let lines = |extent: f64| (extent / required + TOLERANCE).floor() as usize + 1;
        let (max_columns, max_rows) = (lines(2.0 * d), lines(l_max));
        let fit = max_columns.saturating_mul(max_rows);
        if fit < k {
            return Err(ConditionError::NoLattice {
                drones: k,
                fit,
                required,
                width: 2.0 * d,
                length: l_max,
            });
        }
        let mut out = Vec::new();
        let projection: Vec<[f64; 2]> = slots
            .iter()
            .map(|s| [s[0].clamp(-d, d), s[1].clamp(0.0, l_max)])
            .collect();
        if closest_pair(&projection).is_none_or(|p| p.2 >= required - TOLERANCE) {
            out.push((projection, Layout::Projection));
        }
        let (h_lo, h_hi, l_lo, l_hi) = slots.iter().fold(
            (
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ),
            |(a, b, c, e), s| (a.min(s[0]), b.max(s[0]), c.min(s[1]), e.max(s[1])),
        );
        for columns in 1..=max_columns.min(k) {
            let fewest = k.div_ceil(columns);
            for rows in fewest..=(fewest + SPARE_LINES).min(max_rows) {
                if rows > max_rows {
                    continue;
                }
                for dh in spacings(columns, h_hi - h_lo, 2.0 * d, required) {
                    for dl in spacings(rows, l_hi - l_lo, l_max, required) {
                        let origin = [
                            place(0.5 * (h_lo + h_hi), columns, dh, -d, d),
                            place(0.5 * (l_lo + l_hi), rows, dl, 0.0, l_max),
                        ];
                        let points: Vec<[f64; 2]> = (0..rows)
                            .flat_map(|r| {
                                (0..columns).map(move |c| {
                                    [origin[0] + c as f64 * dh, origin[1] + r as f64 * dl]
                                })
                            })
                            .collect();
                        out.push((
                            points,
                            Layout::Lattice {
                                columns,
                                rows,
                                spacing: [dh, dl],
                                origin,
                            },
                        ));
                    }
                }
            }
        }
        Ok(out)
    }
}

/// Spacings to try for `count` lines across `room` (m), given the slots'
/// own `extent` there: that extent spread evenly, the least allowed
/// (`required`) and the most the room allows; 0 for a single line.
fn spacings(count: usize, extent: f64, room: f64, required: f64) -> Vec<f64> {
    if count < 2 {
        return vec![0.0];
    }
    let gaps = (count - 1) as f64;
    let widest = (room / gaps).max(required);
    let mut out = vec![(extent / gaps).clamp(required, widest), required, widest];
    out.sort_by(f64::total_cmp);
    out.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    out
}

/// The first line's coordinate so that `count` lines `step` apart are
/// centred on `centre`, shifted to lie within [lo, hi].
fn place(centre: f64, count: usize, step: f64, lo: f64, hi: f64) -> f64 {
    let span = (count.saturating_sub(1)) as f64 * step;
    let first = centre - 0.5 * span;
    // hi − span ≥ lo by construction; the min keeps rounding inside.
    first.clamp(lo, (hi - span).max(lo))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem(slots: &[[f64; 2]], d: f64, l_max: f64) -> Problem {
        Problem::new(slots.to_vec(), d, l_max, 1.0, 0.16).unwrap()
    }

    fn grid(columns: &[f64], rows: &[f64]) -> Vec<[f64; 2]> {
        rows.iter()
            .flat_map(|&l| columns.iter().map(move |&h| [h, l]))
            .collect()
    }

    /// Six abreast 1.5 m apart fold into two columns of three, where every
    /// order within a column costs the same Σ‖G − S‖². Left to rounding,
    /// the order changes with the lateral limit by 1e-12 m, and two
    /// segments can cross; with the tie-break none cross at any of these
    /// limits.
    #[test]
    fn tied_assignments_take_segments_that_do_not_cross() {
        let slots: Vec<[f64; 2]> = (0..6).map(|k| [-3.75 + 1.5 * k as f64, 0.0]).collect();
        for step in -20..=20 {
            let d = 0.97 - 1.3333e-7 + step as f64 * 1e-12;
            let t = search(&problem(&slots, d, 8.0), 1.0).expect("two columns fit");
            for a in 0..6 {
                for b in a + 1..6 {
                    let gap = segment_segment_distance_2d(
                        slots[a],
                        t.narrowest[a],
                        slots[b],
                        t.narrowest[b],
                    );
                    assert!(
                        gap > 0.1,
                        "lateral limit {d}: drones {a} and {b} cross ({gap} m)"
                    );
                }
            }
        }
    }

    #[test]
    fn paper_formation_slides_sideways_as_before() {
        let slots = [[-2.0, 2.0], [-2.0, 0.0], [2.0, 0.0], [2.0, 2.0]];
        let t = search(&problem(&slots, 0.97, 2.0), 1.0).unwrap();
        assert_eq!(
            t.narrowest,
            vec![[-0.97, 2.0], [-0.97, 0.0], [0.97, 0.0], [0.97, 2.0]]
        );
        assert!(t.conditions.held);
        assert!((t.sum_squared - 4.0 * 1.03 * 1.03).abs() < 1e-12);
        // Moving in step, the drones stay 1.94 m apart at the narrowest.
        assert!((t.min_transition_distance.unwrap() - 1.94).abs() < 1e-12);
        // Rows 2 m apart, squeezed along the track to 0.8: still the projection.
        let t = search(&problem(&slots, 0.97, 2.0), 0.8).unwrap();
        assert_eq!(t.narrowest[0], [-0.97, 2.0]);
        assert_eq!(t.along_scale, 0.8);
    }

    #[test]
    fn two_rows_of_four_become_two_columns() {
        // The case: 8 drones, rows of four 1.5 m apart, through the
        // paper corridor's 1.94 m.
        let slots = grid(&[-2.25, -0.75, 0.75, 2.25], &[0.0, 1.5]);
        let t = search(&problem(&slots, 0.97, 6.0), 1.0).unwrap();
        assert!(t.conditions.held, "{:?}", t.conditions);
        assert!(t.narrowest.iter().all(|g| g[0].abs() <= 0.97 + 1e-12));
        assert!(t.narrowest.iter().all(|g| (0.0..=6.0).contains(&g[1])));
        assert!(matches!(
            t.layout,
            Layout::Lattice {
                columns: 2,
                rows: 4,
                ..
            }
        ));
        let least = t.min_transition_distance.unwrap();
        assert!(least >= 1.0 - 1e-9, "{least}");
        // Left stays left, right stays right.
        for (s, g) in slots.iter().zip(&t.narrowest) {
            assert_eq!(s[0].signum(), g[0].signum(), "{s:?} → {g:?}");
        }
    }

    #[test]
    fn assignment_is_optimal_against_every_permutation() {
        let slots = grid(&[-1.5, 0.0, 1.5], &[0.0, 1.5]);
        let t = search(&problem(&slots, 0.8, 6.0), 1.0).unwrap();
        // Brute force over the targets' permutations.
        let targets = t.narrowest.clone();
        let mut best = f64::INFINITY;
        let mut perm: Vec<usize> = (0..6).collect();
        permute(&mut perm, 0, &mut |p| {
            let c: f64 = p
                .iter()
                .enumerate()
                .map(|(i, &j)| squared(slots[i], targets[j]))
                .sum();
            best = best.min(c);
        });
        assert!((t.sum_squared - best).abs() < 1e-9);
    }

    fn permute(p: &mut Vec<usize>, i: usize, f: &mut impl FnMut(&[usize])) {
        if i == p.len() {
            f(p);
            return;
        }
        for j in i..p.len() {
            p.swap(i, j);
            permute(p, i + 1, f);
            p.swap(i, j);
        }
    }

    #[test]
    fn conditions_that_cannot_hold_are_named() {
        // Two abreast 1.2 m apart (less than √2·c) into a 1 m wide box:
        // one falls back, and halfway they are closer than c.
        let slots = [[-0.6, 0.0], [0.6, 0.0]];
        let e = search(&problem(&slots, 0.5, 2.0), 1.0).unwrap_err();
        assert!(
            matches!(e, ConditionError::TransitionTooClose { a: 0, b: 1, distance, .. } if distance < 1.0),
            "{e:?}"
        );
        assert!(e.to_string().contains("drones 0 and 1 come 0.9"), "{e}");
        // Far enough apart, the same squeeze is accepted: the conditions
        // (√2·c) hold for the slots and the single column's targets.
        let t = search(&problem(&[[-1.0, 0.0], [1.0, 0.0]], 0.5, 2.0), 1.0).unwrap();
        assert!(t.conditions.held);
        assert!(t.min_transition_distance.unwrap() >= 1.0);
        // Five abreast into a 1 m × 1.5 m box: √2 m apart 2 fit, 1 m
        // apart 4.
        let line = grid(&[-3.0, -1.5, 0.0, 1.5, 3.0], &[0.0]);
        let e = search(&problem(&line, 0.5, 1.5), 1.0).unwrap_err();
        assert_eq!(
            e,
            ConditionError::NoLattice {
                drones: 5,
                fit: 4,
                required: 1.0,
                width: 1.0,
                length: 1.5
            }
        );
        assert_eq!(e.fit(), Some(4));
        assert!(e.to_string().contains("at most 4 drones"), "{e}");
    }

    #[test]
    fn transition_distance_is_exact() {
        // Two drones swapping sides through each other: 0 at σ = 1/2.
        let d = min_transition_distance(&[[-1.0, 0.0], [1.0, 0.0]], &[[1.0, 0.0], [-1.0, 0.0]]);
        assert_eq!(d, Some((0, 1, 0.0)));
        // Passing 2 m apart lengthwise while swapping sides: the closest
        // moment is the middle, where they are 2 m apart.
        let d = min_transition_distance(&[[-1.0, 0.0], [1.0, 2.0]], &[[1.0, 0.0], [-1.0, 2.0]]);
        assert!((d.unwrap().2 - 2.0).abs() < 1e-12);
    }
}
