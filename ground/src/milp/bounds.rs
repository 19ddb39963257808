//! What every trajectory the MILP has to consider satisfies, worked out
//! before HiGHS runs: the reachable boxes, the arrival steps left, and an
//! upper bound on d_safe. They become variable bounds and big-M constants,
//! decide which binaries exist, and fix the range of d_safe that the free
//! space's cells must be valid for.
//!
//! Two kinds of reasoning, both exact:
//! - *Feasibility.* Limits and fixed states bound every state (`reach`);
//!   every waypoint keeps d_safe, so d_safe is at most what some point of a
//!   waypoint's box can keep; and where a band of the free space is taller
//!   than one step and lies between the start and the goal, some waypoint
//!   stands in it, so d_safe is at most what that band's cells allow.
//! - *An incumbent's objective U.* A trajectory worth keeping has J ≤ U.
//!   With J = λ_s Σ|a| − λ_safe d_safe + λ_f j, that caps the total velocity
//!   change for each arrival step j at (U + λ_safe d_max − λ_f j)·t_s/λ_s,
//!   which tightens the boxes and drops late arrival steps. Every optimal
//!   trajectory keeps J ≤ U, so the optimum and the proof of optimality are
//!   those of the full model; the incumbent itself satisfies the bounds.

#[cfg(test)]
use super::cells::decompose;
use super::cells::{self, Cell};
use super::model::{
    likely_infeasibility_cause, xy, MilpError, SegmentGuard, D_SAFE_CAP, FEASIBILITY_TOL,
};
use super::reach::{reach_within, ReachInput, StateBox};
use super::walls::{self, Separation, Tube};
use crate::geometry::Rect;
use crate::scenario::Scenario;

/// The bounds one model is built from.
#[derive(Debug, Clone)]
pub struct Bounds {
    /// One box per waypoint.
    pub boxes: Vec<StateBox>,
    /// 0-based arrival steps still possible.
    pub arrival_steps: Vec<usize>,
    /// The range of d_safe, m.
    pub d_range: (f64, f64),
    /// The free space as cells valid over `d_range`, when its bands keep
    /// their order over that range.
    pub cells: Option<Vec<Cell>>,
}

/// How far the cutoff is widened so that the incumbent stays inside the
/// bounds derived from its own objective despite rounding.
const CUTOFF_TOL: f64 = 1e-6;
/// Rounds of (budget → boxes → d_safe bound → budget).
const CUTOFF_ROUNDS: usize = 4;

/// The bounds for `scenario` in the given mode; with `cutoff = Some(U)`,
/// only trajectories with objective ≤ U are kept.
pub fn bounds(
    scenario: &Scenario,
    obstacles: &[Rect],
    basic: bool,
    d_lower: f64,
    cutoff: Option<f64>,
) -> Result<Bounds, MilpError> {
    // A positive least margin is the step margin's; its segment slack is
    // also valid (only looser) under shared sides.
    let slack = Some(if d_lower > 0.0 {
        segment_slack(scenario, SegmentGuard::StepMargin)
    } else {
        0.0
    });
    bounds_capped(
        scenario,
        obstacles,
        basic,
        (d_lower, D_SAFE_CAP),
        cutoff,
        (false, slack),
    )
}

/// How much less than d_safe the segments between waypoints are sure to
/// keep from an inflated obstacle: nothing under shared sides (whole
/// segments keep d_safe beyond a side), half the longest step under the
/// step margin (only the waypoints keep d_safe).
pub fn segment_slack(scenario: &Scenario, guard: SegmentGuard) -> f64 {
    match guard {
        SegmentGuard::SharedSides => 0.0,
        SegmentGuard::StepMargin => 0.5 * longest_step(scenario),
    }
}

/// The longest a step between two waypoints can be, v_max·t_s, widened to
/// cover the facets' shrink and the solver's tolerance.
fn longest_step(scenario: &Scenario) -> f64 {
    scenario.limits.v_max * scenario.horizon.dt * (1.0 + 1e-6) + 1e-6
}

/// [`bounds`] with d_safe at most `d_cap` on top of what the model implies
/// (the long-horizon decomposition's bound from the whole horizon), and,
/// with `tolerance_slack`, the cutoff widened by the solver's tolerance on
/// every smoothness row as well. `walls` ([`segment_slack`]) is what the
/// guard's segments may lose of d_safe, for the bound from grown obstacles
/// that wall the way off ([`walls`](super::walls)); `None` skips that bound.
///
/// The solver may leave each of the 3(N − 1) rows s ≥ ±Δu/t_s short by its
/// feasibility tolerance, so an incumbent's Σ|Δu| can exceed what its
/// objective says by up to 3(N − 1)·τ. The relative widening alone covers
/// that when |U| is large; a window's objective can be near zero (the last
/// window of a 250-waypoint horizon: −0.74), and there its own incumbent
/// fell outside the bounds derived from it (docs/method.md, "Long
/// horizons"). The decomposition sets it; the monolithic model keeps the
/// relative widening alone, so that its solutions stay the same to the
/// last digit.
pub fn bounds_capped(
    scenario: &Scenario,
    obstacles: &[Rect],
    basic: bool,
    (d_lower, d_cap): (f64, f64),
    cutoff: Option<f64>,
    (tolerance_slack, walls_slack): (bool, Option<f64>),
) -> Result<Bounds, MilpError> {
    let n = scenario.horizon.steps;
    let dt = scenario.horizon.dt;
    let lim = &scenario.limits;
    let window: Vec<usize> = if basic {
        vec![n - 1]
    } else {
        (n - scenario.horizon.arrival_window..n).collect()
    };
    let input = ReachInput {
        start: (scenario.leader.start, scenario.leader.start_velocity),
        goal: (scenario.leader.goal, scenario.leader.goal_velocity),
        v_max: lim.v_max,
        a_max: lim.a_max,
        dt,
        steps: n,
    };
    let unreachable = || MilpError::GoalUnreachable {
        reason: format!(
            "with v_max = {} m/s and a_max = {} m/s² the goal state cannot be reached at any \
             waypoint {}..={} (t = {:.1}..{:.1} s)",
            lim.v_max,
            lim.a_max,
            window[0] + 1,
            n,
            window[0] as f64 * dt,
            (n - 1) as f64 * dt
        ),
    };
    // d_safe is bounded by the clearance of the fixed start and goal: both are
    // waypoints of every trajectory.
    let mut d_upper = if basic {
        0.0
    } else {
        obstacles
            .iter()
            .flat_map(|o| {
                [
                    o.side_clearance(xy(scenario.leader.start)),
                    o.side_clearance(xy(scenario.leader.goal)),
                ]
            })
            .fold(D_SAFE_CAP.min(d_cap), f64::min)
            .max(0.0)
    };
    if d_lower > d_upper {
        let likely_cause = if d_lower > d_cap {
            format!(
                "the margin kept earlier on the horizon, {d_cap:.3} m, is below v_max·t_s/2 = \
                 {d_lower:.3} m"
            )
        } else {
            format!(
                "the start or goal is closer than v_max·t_s/2 = {d_lower:.3} m to an inflated \
                 obstacle"
            )
        };
        return Err(MilpError::Infeasible { likely_cause });
    }
    let w = &scenario.milp;
    let mut last: Option<Bounds> = None;
    let rounds = if cutoff.is_some() && w.smooth_weight > 0.0 {
        CUTOFF_ROUNDS
    } else {
        1
    };
    let smooth_slack = if tolerance_slack {
        // Per interval and axis, the solver's |a| may fall short of the
        // velocities' by its tolerance: τ on an |a| row, and on the vertex
        // form a_max·τ for the equality row plus a_max·|v_k|·τ for each
        // vertex weight's bound (see `super::vertex_margin`).
        let [az, bands] = w.accel_facets;
        let vertices = super::polytope::vertex_count(az, bands) as f64;
        let per_row = FEASIBILITY_TOL * (scenario.limits.a_max * (1.0 + vertices)).max(1.0);
        3.0 * n as f64 * per_row * w.smooth_weight
    } else {
        0.0
    };
    for _ in 0..rounds {
        let d_max = d_upper;
        let budget = |j: usize| match cutoff {
            Some(u) if w.smooth_weight > 0.0 => {
                let u = u + CUTOFF_TOL * u.abs().max(1.0) + smooth_slack;
                (u + w.safety_weight * d_max - w.fast_weight * (j + 1) as f64) * dt
                    / w.smooth_weight
            }
            _ => f64::INFINITY,
        };
        // A waypoint whose whole box lies inside an obstacle grown by the
        // least margin rules its arrival step out; remember the first such
        // obstacle to name it if no step is left.
        let culprit = std::cell::Cell::new(None);
        let blocked = |i: usize, b: &StateBox| {
            let hit = obstacles.iter().position(|o| {
                let g = o.grown(d_lower);
                b.p[0].lo > g.x_min
                    && b.p[0].hi < g.x_max
                    && b.p[1].lo > g.y_min
                    && b.p[1].hi < g.y_max
            });
            if let (Some(k), None) = (hit, culprit.get()) {
                culprit.set(Some((k, i)));
            }
            hit.is_some()
        };
        let r = match reach_within(&input, &window, &budget, &blocked) {
            Some(r) => r,
            None => match culprit.get() {
                Some((k, i)) if reach_within(&input, &window, &budget, &|_, _| false).is_some() => {
                    return Err(MilpError::Infeasible {
                        likely_cause: format!(
                            "inflated obstacles[{k}] blocks the way: for every arrival step \
                             some waypoint (waypoint {} for the first) can only stand inside \
                             it at v_max = {} m/s and a_max = {} m/s², so the leader cannot \
                             swerve round it; move it away from the start or goal, or raise \
                             the limits",
                            i + 1,
                            lim.v_max,
                            lim.a_max
                        ),
                    })
                }
                _ => return Err(unreachable()),
            },
        };
        if r.boxes
            .iter()
            .any(|b| b.p.iter().chain(&b.u).any(|i| i.is_empty()))
        {
            return Err(MilpError::GoalUnreachable {
                reason: "no trajectory within the limits joins the start and goal states".into(),
            });
        }
        if !basic {
            d_upper = d_upper.min(box_margin_bound(
                scenario,
                obstacles,
                &r.boxes,
                (d_lower, d_upper),
            )?);
        }
        if let (false, Some(segment_slack)) = (basic, walls_slack) {
            let tube = Tube {
                start: xy(scenario.leader.start),
                goal: xy(scenario.leader.goal),
                boxes: &r.boxes,
                segment_slack,
            };
            match walls::bound(obstacles, &tube, (d_lower, d_upper)) {
                Separation::Bound(d) => d_upper = d_upper.min(d),
                Separation::Walled(wall) => {
                    let r = (d_lower - segment_slack).max(0.0);
                    return Err(walled(scenario, obstacles, &wall, (d_lower, r)));
                }
            }
        }
        let cells = cells::decompose(obstacles, d_lower, d_upper);
        if let (false, Some(c)) = (basic, &cells) {
            let crossing = crossing_bound(scenario, c, &r.boxes, (d_lower, d_upper));
            d_upper = d_upper.min(crossing.max(d_lower));
            if crossing < d_lower {
                return Err(MilpError::Infeasible {
                    likely_cause: format!(
                        "every path has to cross a band of the corridor where no point keeps \
                         {d_lower:.3} m from the inflated obstacles ({})",
                        likely_infeasibility_cause(scenario)
                    ),
                });
            }
        }
        let done = last.as_ref().is_some_and(|l| l.d_range.1 - d_upper <= 1e-9);
        // Cells valid over a range stay valid over any part of it.
        last = Some(Bounds {
            boxes: r.boxes,
            arrival_steps: r.arrival_steps,
            d_range: (d_lower, d_upper),
            cells,
        });
        if done {
            break;
        }
    }
    Ok(last.expect("at least one round"))
}

/// Why `wall` (obstacle indices) blocks every path at the least margin
/// `d_lower` (under which the segments keep `r` from the grown obstacles):
/// the narrowest gap between two of them that the inflated drone cannot
/// pass, or, when they overlap already as drawn, that they lie across the
/// way.
fn walled(
    scenario: &Scenario,
    obstacles: &[Rect],
    wall: &[usize],
    (d_lower, r): (f64, f64),
) -> MilpError {
    let lim = &scenario.limits;
    let reach = format!(
        "from side to side of everything the leader can reach within v_max = {} m/s and a_max \
         = {} m/s² (and come back from in time for the goal)",
        lim.v_max, lim.a_max
    );
    let raw = scenario.raw_obstacles();
    let gap = (raw.len() == obstacles.len())
        .then(|| walls::narrowest_gap(&raw, obstacles, wall, r))
        .flatten();
    let names: Vec<String> = wall.iter().map(|k| format!("obstacles[{k}]")).collect();
    let likely_cause = match gap {
        Some(g) => format!(
            "{}; with it, inflated {} wall the way off {reach}; widen the gap or raise the \
             limits",
            g.describe(r),
            names.join(", "),
        ),
        None => format!(
            "inflated {} {} across the whole way, {reach}, grown by the least margin \
             {d_lower:.3} m; open a gap or raise the limits",
            names.join(", "),
            if names.len() == 1 { "lies" } else { "lie" }
        ),
    };
    MilpError::Infeasible { likely_cause }
}

/// min over waypoints of the largest margin a point of its box can keep.
fn box_margin_bound(
    scenario: &Scenario,
    obstacles: &[Rect],
    boxes: &[StateBox],
    d_range: (f64, f64),
) -> Result<f64, MilpError> {
    let mut d_upper = d_range.1;
    for (i, b) in boxes.iter().enumerate() {
        let xy_box = [0, 1].map(|a| (b.p[a].lo, b.p[a].hi));
        match cells::max_margin(obstacles, xy_box, (d_range.0, d_upper), 1e-6) {
            Some(d) => d_upper = d_upper.min(d),
            None => {
                // The obstacles that share the box: between them they cover it.
                let names: Vec<String> = obstacles
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| {
                        let g = o.grown(d_range.0);
                        g.x_min < xy_box[0].1
                            && xy_box[0].0 < g.x_max
                            && g.y_min < xy_box[1].1
                            && xy_box[1].0 < g.y_max
                    })
                    .map(|(k, _)| format!("obstacles[{k}]"))
                    .collect();
                return Err(MilpError::Infeasible {
                    likely_cause: format!(
                        "waypoint {} can only stand inside inflated {} (grown by {:.3} m) \
                         anywhere it can reach within the speed and acceleration limits ({})",
                        i + 1,
                        names.join(", "),
                        d_range.0,
                        likely_infeasibility_cause(scenario)
                    ),
                });
            }
        }
    }
    Ok(d_upper)
}

/// The bound from bands every path must cross: a band (cells sharing their
/// y bounds) that is at least one step tall at every margin of the range,
/// with the start below and the goal above it (or the reverse), holds some
/// waypoint, because a step moves at most v_max·t_s. That waypoint is in one
/// of the band's cells that a box reaches, so d_safe is at most the margin
/// at which the last of those cells closes. Returns `d_range.1` if no band
/// bounds it, and less than `d_range.0` if a band has no usable cell.
fn crossing_bound(
    scenario: &Scenario,
    cells: &[Cell],
    boxes: &[StateBox],
    (d_lo, d_hi): (f64, f64),
) -> f64 {
    let step = longest_step(scenario);
    let (y_start, y_goal) = (scenario.leader.start[1], scenario.leader.goal[1]);
    let mut bound = d_hi;
    let mut bands: Vec<(cells::Edge, cells::Edge)> = cells
        .iter()
        .filter_map(|c| Some((c.lo[1]?, c.hi[1]?)))
        .collect();
    bands.dedup();
    for (lo, hi) in bands {
        let crossed = [d_lo, d_hi].iter().all(|&d| {
            let (a, b) = (lo.at(d), hi.at(d));
            b - a >= step && ((y_start < a && y_goal > b) || (y_goal < a && y_start > b))
        });
        if !crossed {
            continue;
        }
        let reached = cells.iter().filter(|c| {
            c.lo[1] == Some(lo) && c.hi[1] == Some(hi) && {
                let e = c.extent(d_lo, d_hi);
                boxes
                    .iter()
                    .any(|b| (0..2).all(|a| e[a].0 <= b.p[a].hi && e[a].1 >= b.p[a].lo))
            }
        });
        let band_bound = reached
            .map(|c| c.closes_at(d_lo, d_hi))
            .fold(f64::NEG_INFINITY, f64::max);
        bound = bound.min(band_bound);
    }
    bound
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn corridor() -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-corridor.toml");
        Scenario::load(&path).expect("reference scenario loads")
    }

    /// The corridor's boxes with x narrowed to the corridor's reach: the
    /// far cells beyond the walls are then out of reach.
    fn narrow(b: &Bounds, x: (f64, f64)) -> Vec<StateBox> {
        let mut boxes = b.boxes.clone();
        for bx in &mut boxes {
            bx.p[0].lo = bx.p[0].lo.max(x.0);
            bx.p[0].hi = bx.p[0].hi.min(x.1);
        }
        boxes
    }

    #[test]
    fn a_band_every_path_crosses_bounds_d_safe() {
        let s = corridor();
        let obstacles = s.inflated_obstacles();
        let b = bounds(&s, &obstacles, false, 0.8, None).expect("bounds");
        let cells = b
            .cells
            .clone()
            .expect("the corridor's bands keep their order");
        // With the lateral reach of the loose boxes (±25 m) a path could go
        // round the walls: no bound.
        assert_eq!(crossing_bound(&s, &cells, &b.boxes, b.d_range), b.d_range.1);
        // Within x ∈ [−5, 8] both bands where two wall pairs overlap (0.4 m
        // plus 2·d_safe tall, taller than a 1.6 m step) have one cell each:
        // the gap between the second pair's left wall and the first pair's
        // right wall, and between the third pair's left and the second
        // pair's right. The narrower one closes at half its width.
        let boxes = narrow(&b, (-5.0, 8.0));
        let got = crossing_bound(&s, &cells, &boxes, b.d_range);
        let half = |l: &Rect, r: &Rect| (r.x_min - l.x_max) / 2.0;
        let want = half(&obstacles[2], &obstacles[1]).min(half(&obstacles[4], &obstacles[3]));
        assert!((got - want).abs() < 1e-9, "bound {got}, want {want}");
        assert!(
            (want - 1.14).abs() < 1e-9,
            "inflated by 0.2 m and r_u = 0.16 m"
        );
        // A margin range whose bands are shorter than a step gives no bound.
        let low = bounds(&s, &obstacles, false, 0.1, None).expect("bounds");
        let boxes = narrow(&low, (-5.0, 8.0));
        let cells = decompose(&obstacles, 0.1, 0.5);
        let cells = cells.expect("stable");
        assert_eq!(crossing_bound(&s, &cells, &boxes, (0.1, 0.5)), 0.5);
    }
}
