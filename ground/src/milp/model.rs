//! The MILP's shared vocabulary: its options, the trajectory, report and
//! errors it returns, the column layout of a built model, guides, obstacle
//! sides, and the small helpers every stage uses. The hub (`milp/mod.rs`)
//! and its stages (`bounds`, `ceiling`, `passes`, `window`) all import this
//! module, and it imports none of them, so no stage reaches into the hub.

use std::path::PathBuf;

use highs::RowProblem;
use serde::Serialize;

use super::reach::StateBox;
use crate::geometry::Rect;
use crate::scenario::Scenario;

/// HiGHS's feasibility tolerances (primal and MIP), set explicitly because
/// the hub's limit margins (`limit_margin`, `vertex_margin`) are derived
/// from them: a row or bound of the final solution may be violated by up to
/// this much in its own units.
/// HiGHS's MIP default is 1e-6; at 1e-7 the acceleration polytope's vertex
/// form (`vertex_margin`) needs no more margin than the facets, 1e-5, so
/// both describe the same polytope and every optimum is that of the facet
/// form (the bundled scenarios' objectives are unchanged to the fourth
/// decimal).
pub(super) const FEASIBILITY_TOL: f64 = 1e-7;

/// Which formulation to build. The default is what `ground plan` runs:
/// every presolve pass and incumbent source on.
#[derive(Debug, Clone)]
pub struct MilpOptions {
    /// The seed's "basic MILP": no d_safe term, arrival at the last waypoint.
    pub basic: bool,
    /// Write the model as solved to this MPS file.
    pub write_model: Option<PathBuf>,
    /// Let HiGHS print its log to the console.
    pub solver_log: bool,
    /// How segments between waypoints are kept clear.
    pub guard: SegmentGuard,
    /// Look for a first trajectory before the search (guides, lattice,
    /// repair; on by default; off to measure what it brings).
    pub warm_start: bool,
    /// Tighten the bounds from the incumbent's objective (on by default;
    /// off to measure what it brings).
    pub cutoff: bool,
    /// Per-obstacle side binaries instead of free-space cells (for
    /// benchmarking, and as a cross-check of the two formulations).
    pub sides: bool,
    /// Bound d_safe by where grown obstacles wall the way off, and tie it
    /// to the sides two obstacles are passed on (on by default; off as a
    /// cross-check of both).
    pub walls: bool,
    /// The acceleration limit as facet rows with |a| rows for the
    /// smoothness (at the vertex form's margin, so both describe the same
    /// polytope): a cross-check of the vertex form.
    pub accel_facets: bool,
    /// Fix the velocities after the last arrival step where that loses no
    /// optimum (`coast_after`; on by default; off keeps every one a
    /// variable, as the paper does: a cross-check).
    pub coast: bool,
    /// Lower d_safe's upper bound by slices of its range proven empty
    /// before the search (`ceiling`; on by default; off: a cross-check).
    pub ceiling: bool,
    /// A work budget for the search: HiGHS stops once its branch and bound
    /// has spent this many LP iterations ([`MilpStatus::WorkLimit`] with
    /// its incumbent). It ends a run at the same point on an idle machine
    /// and on a loaded one; `milp.time_limit_s` still applies, as a guard.
    pub search_lp_iterations: Option<u32>,
    /// The least d_safe a trajectory must keep, m (0: none beyond the
    /// guard's own): the margin the formation needs to fit at the
    /// narrowest point ([`crate::formation::problem::least_half_width`]
    /// plus the lateral margin), which `pipeline::plan` sets. Ignored by the
    /// basic MILP, which has no d_safe.
    pub d_safe_min: f64,
    /// Extra HiGHS options, name and value as written (`ground plan
    /// --highs-option NAME=VALUE`), for experiments; the value is tried as
    /// an integer, a number, a boolean, then text.
    pub highs_options: Vec<(String, String)>,
    /// One line per window of a long horizon on stderr (`ground plan
    /// --window-log`).
    pub window_log: bool,
}

impl Default for MilpOptions {
    fn default() -> Self {
        MilpOptions {
            basic: false,
            write_model: None,
            solver_log: false,
            guard: SegmentGuard::default(),
            warm_start: true,
            cutoff: true,
            sides: false,
            walls: true,
            accel_facets: false,
            coast: true,
            ceiling: true,
            search_lp_iterations: None,
            d_safe_min: 0.0,
            highs_options: Vec::new(),
            window_log: false,
        }
    }
}

/// A fixed choice of every binary, from a guide path: the arrival step, and
/// for every waypoint the cell (or per obstacle the side) where the guide
/// point keeps the most margin. A guided build fixes them as continuous
/// columns, so HiGHS solves a plain LP (as a MIP with fixed integers it ran
/// its MIP machinery: 58 ms against 32 ms).
pub(super) struct Guide {
    pub(super) arrival: usize,
    /// The guide's horizontal positions, one per waypoint.
    pub(super) path: Vec<[f64; 2]>,
    /// The margin at which the cells are compared.
    pub(super) margin: f64,
    /// Soften the guide's sides: each waypoint keeps only the side its guide
    /// point clears best, with a penalised slack, so the LP is feasible
    /// whenever the dynamics are and its trajectory shows where the guide
    /// was wrong (see `repair_guide`).
    pub(super) elastic: bool,
}

/// A built model: the problem, its columns, the number of obstacle
/// binaries, and the obstacle form it used ([`MilpReport::obstacle_form`]).
pub(super) type Built = (RowProblem, Columns, usize, ObstacleForm);

/// A first feasible trajectory: its arrival step (0-based) and horizontal
/// waypoints.
pub(super) type FeasiblePath = (usize, Vec<[f64; 2]>);

/// `scenario` with every weight of the objective zero: the feasibility
/// models' costs (`feasible_trajectory`, `ceiling`'s probes).
pub(super) fn without_weights(scenario: &Scenario) -> Scenario {
    let mut plain = scenario.clone();
    plain.milp.smooth_weight = 0.0;
    plain.milp.safety_weight = 0.0;
    plain.milp.fast_weight = 0.0;
    plain
}

/// How the straight segment between two waypoints is kept out of the
/// inflated obstacles (waypoints alone can be safe while a segment clips a
/// corner). Serialised as [`SegmentGuard::as_str`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SegmentGuard {
    /// Per-waypoint binaries as in the seed, plus d_safe ≥ v_max·t_s/2: a
    /// segment (at most v_max·t_s long) whose endpoints both keep a distance
    /// above half its length from a convex obstacle cannot meet it.
    #[default]
    StepMargin,
    /// Both endpoints of every segment keep d_safe beyond one common side of
    /// each obstacle, so the whole segment keeps d_safe.
    SharedSides,
}

impl SegmentGuard {
    /// Name used in output.
    pub fn as_str(self) -> &'static str {
        match self {
            SegmentGuard::StepMargin => "step_margin",
            SegmentGuard::SharedSides => "shared_sides",
        }
    }
}

/// How a solve kept its waypoints out of the obstacles (plan.json's
/// `milp.obstacle_form`, serialised as [`ObstacleForm::as_str`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ObstacleForm {
    /// One binary per reachable cell of the free space.
    #[serde(rename = "cells")]
    Cells,
    /// Per obstacle, the side it is passed on.
    #[serde(rename = "passes")]
    Passes,
    /// Per obstacle side, as the paper does.
    #[serde(rename = "sides")]
    Sides,
    /// Passes where they apply, sides for the other obstacles.
    #[serde(rename = "passes+sides")]
    PassesAndSides,
    /// Windows of a long horizon that did not all use one form.
    #[serde(rename = "mixed")]
    Mixed,
}

impl ObstacleForm {
    /// Name used in output.
    pub fn as_str(self) -> &'static str {
        match self {
            ObstacleForm::Cells => "cells",
            ObstacleForm::Passes => "passes",
            ObstacleForm::Sides => "sides",
            ObstacleForm::PassesAndSides => "passes+sides",
            ObstacleForm::Mixed => "mixed",
        }
    }
}

impl std::fmt::Display for ObstacleForm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The planned leader trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderTrajectory {
    /// Time step, s.
    pub dt: f64,
    /// Positions per waypoint, ENU m.
    pub p: Vec<[f64; 3]>,
    /// Velocities per waypoint, m/s.
    pub v: Vec<[f64; 3]>,
    /// Arrival waypoint, 1-based.
    pub arrival_step: usize,
    /// The margin every waypoint and segment keeps from every inflated obstacle.
    pub d_safe: f64,
}

impl LeaderTrajectory {
    /// Time of each waypoint, s.
    pub fn times(&self) -> Vec<f64> {
        (0..self.p.len()).map(|i| i as f64 * self.dt).collect()
    }

    /// Time of arrival at the goal, s.
    pub fn arrival_time_s(&self) -> f64 {
        (self.arrival_step - 1) as f64 * self.dt
    }

    /// Acceleration per interval, (u_{i+1} − u_i)/t_s.
    pub fn accelerations(&self) -> Vec<[f64; 3]> {
        self.v
            .windows(2)
            .map(|w| [0, 1, 2].map(|a| (w[1][a] - w[0][a]) / self.dt))
            .collect()
    }
}

/// How the solve ended, when it produced a trajectory. Serialised as
/// [`MilpStatus::as_str`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MilpStatus {
    /// Proven optimal within the configured relative gap.
    Optimal,
    /// The time limit stopped HiGHS with a feasible incumbent.
    TimeLimit,
    /// [`MilpOptions::search_lp_iterations`] stopped HiGHS with a feasible
    /// incumbent.
    WorkLimit,
    /// Solved in overlapping windows ([`window`](super::window)), each proven optimal
    /// within the gap; the stitched trajectory is verified but not proven
    /// optimal over the whole horizon.
    WindowsOptimal,
}

impl MilpStatus {
    /// Lower-case name used in output.
    pub fn as_str(self) -> &'static str {
        match self {
            MilpStatus::Optimal => "optimal",
            MilpStatus::TimeLimit => "time_limit",
            MilpStatus::WorkLimit => "work_limit",
            MilpStatus::WindowsOptimal => "windows_optimal",
        }
    }
}

/// Figures about the solve. Serialised as plan.json's `milp` object
/// (docs/plan-format.md): the fields in this order, `guard` as
/// `segment_guard`, and `first_s` and `coast_after` left out.
#[derive(Debug, Clone, Serialize)]
pub struct MilpReport {
    /// How the solve ended.
    pub status: MilpStatus,
    /// Objective value of the returned trajectory.
    pub objective: f64,
    /// Relative MIP gap HiGHS reported.
    pub mip_gap: f64,
    /// Wall-clock time of the HiGHS run, s.
    pub solve_s: f64,
    /// Time to build the model (reach sets, rows), s.
    pub build_s: f64,
    /// Binary variables in the model.
    pub binaries: usize,
    /// Binaries of the textbook formulation (four per obstacle and waypoint
    /// plus the arrival window), for comparison: the reach analysis drops
    /// those a waypoint cannot need.
    pub textbook_binaries: usize,
    /// Branch-and-bound nodes.
    pub nodes: i64,
    /// Columns and rows of the model.
    pub cols: usize,
    /// Rows of the model.
    pub rows: usize,
    /// How segments were kept clear in the returned solution.
    #[serde(rename = "segment_guard")]
    pub guard: SegmentGuard,
    /// How waypoints were kept out of the obstacles.
    pub obstacle_form: ObstacleForm,
    /// The upper bound on d_safe the model was built with, m.
    pub d_safe_upper: f64,
    /// Slices of d_safe's range tried before the search (`ceiling`);
    /// `d_safe_upper` is the bound they left.
    pub d_safe_slices: usize,
    /// Arrival steps left in the model (of the window's M).
    pub arrival_steps: usize,
    /// Windows of the long-horizon decomposition ([`window`](super::window)) that made
    /// the trajectory; 1 for the monolithic model.
    pub windows: usize,
    /// Seconds from the start of the solve to the first trajectory in hand
    /// (the warm start's), when there was one before HiGHS ran; `None` when
    /// HiGHS found the first itself, and for the windowed solve.
    #[serde(skip)]
    pub first_s: Option<f64>,
    /// The 0-based waypoint after which the final model fixed the
    /// velocities at the goal's (`coast_after`), if it did (`None` for a
    /// first trajectory returned on its own and for windows).
    #[serde(skip)]
    pub coast_after: Option<usize>,
}

/// Why no trajectory came out.
#[derive(Debug, Clone, PartialEq)]
pub enum MilpError {
    /// The goal cannot be reached in the arrival window at all.
    GoalUnreachable {
        /// Explanation with numbers.
        reason: String,
    },
    /// A boundary velocity lies outside the inscribed speed polytope.
    VelocityOutsidePolytope {
        /// Which velocity.
        field: &'static str,
        /// Its speed.
        speed: f64,
        /// How far the polytope reaches in that direction.
        usable: f64,
    },
    /// HiGHS proved the model infeasible.
    Infeasible {
        /// The likely cause, with numbers.
        likely_cause: String,
    },
    /// HiGHS stopped without any feasible trajectory.
    NoSolution {
        /// HiGHS's model status.
        status: String,
    },
    /// HiGHS rejected the model or an option.
    Solver(String),
    /// The MPS file could not be written.
    WriteModel(String),
}

impl std::fmt::Display for MilpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MilpError::GoalUnreachable { reason } => write!(f, "goal unreachable: {reason}"),
            MilpError::VelocityOutsidePolytope {
                field,
                speed,
                usable,
            } => write!(
                f,
                "{field}: speed {speed:.3} m/s lies outside the inscribed speed polytope, which \
                 reaches only {usable:.3} m/s in that direction; raise limits.v_max or \
                 milp.speed_facets"
            ),
            MilpError::Infeasible { likely_cause } => {
                write!(f, "the MILP is infeasible: {likely_cause}")
            }
            MilpError::NoSolution { status } => write!(
                f,
                "HiGHS stopped ({status}) without a feasible trajectory, and without proving \
                 that none exists; raise milp.time_limit_s to search longer, or give the leader \
                 more room (wider gaps, higher limits, a longer horizon)"
            ),
            MilpError::Solver(m) => write!(f, "HiGHS error: {m}"),
            MilpError::WriteModel(m) => write!(f, "cannot write the model: {m}"),
        }
    }
}

impl std::error::Error for MilpError {}

/// Column indices of the model.
pub(super) struct Columns {
    pub(super) p: Vec<[highs::Col; 3]>,
    pub(super) u: Vec<[highs::Col; 3]>,
    pub(super) d_safe: highs::Col,
    pub(super) arrival: Vec<(usize, highs::Col)>,
    /// Velocities after this waypoint are fixed at the goal's
    /// (`coast_after`).
    pub(super) coast: Option<usize>,
    /// The smoothness term's columns: (column, its cost in J, interval).
    pub(super) smooth: Vec<(highs::Col, f64, usize)>,
}

impl Columns {
    /// One past the last waypoint whose velocity is a variable: limits and
    /// smoothness apply below it (and on the interval leaving it).
    pub(super) fn free_end(&self) -> usize {
        self.coast.map_or(self.u.len(), |j| j + 1)
    }

    /// The horizontal waypoints of solution `x`.
    pub(super) fn path(&self, x: &[f64]) -> Vec<[f64; 2]> {
        self.p
            .iter()
            .map(|c| [x[c[0].index()], x[c[1].index()]])
            .collect()
    }

    /// The arrival step (0-based) that solution `x` picks, if the model has
    /// arrival binaries.
    pub(super) fn arrival_step(&self, x: &[f64]) -> Option<usize> {
        self.arrival
            .iter()
            .max_by(|a, b| x[a.1.index()].total_cmp(&x[b.1.index()]))
            .map(|&(j, _)| j)
    }
}

/// What the long-horizon decomposition ([`window`](super::window)) tells the solve of one
/// window, beyond its scenario.
#[derive(Debug, Clone)]
pub(crate) struct Hints {
    /// A trajectory known to be feasible (its arrival step, 0-based, and
    /// horizontal waypoints): the first guide the warm start tries.
    pub reference: Option<FeasiblePath>,
    /// An upper bound on d_safe on top of the model's own.
    pub d_safe_cap: f64,
    /// Stop after the warm start and return its trajectory (status
    /// `TimeLimit`, the objective the incumbent's, `d_safe_upper` the
    /// bound from its objective).
    pub first_only: bool,
    /// With `first_only`: only the LP of `reference`'s binaries, none of
    /// the other guides (the decomposition's final LP over the whole
    /// horizon).
    pub reference_only: bool,
    /// Wall-clock share of the guide LPs, s (default: a quarter of what is
    /// left of `milp.time_limit_s`, at least 0.2 s).
    pub guide_budget_s: Option<f64>,
    /// Widen the incumbent's cutoff by the solver's tolerance too
    /// ([`bounds::bounds_capped`](super::bounds::bounds_capped)).
    pub tolerance_slack: bool,
}

impl Default for Hints {
    fn default() -> Self {
        Hints {
            reference: None,
            d_safe_cap: D_SAFE_CAP,
            first_only: false,
            reference_only: false,
            guide_budget_s: None,
            tolerance_slack: false,
        }
    }
}

/// Positions from `start` and the velocities by the trapezoidal rule, so
/// that the kinematics hold to rounding.
pub(crate) fn integrate(start: [f64; 3], v: &[[f64; 3]], dt: f64) -> Vec<[f64; 3]> {
    let mut p = vec![start; v.len()];
    for i in 1..v.len() {
        for a in 0..3 {
            p[i][a] = p[i - 1][a] + (v[i - 1][a] + v[i][a]) * dt / 2.0;
        }
    }
    p
}

/// Upper bound on d_safe when no obstacle bounds it.
pub const D_SAFE_CAP: f64 = 100.0;

pub(super) fn xy(p: [f64; 3]) -> [f64; 2] {
    [p[0], p[1]]
}

/// Smallest side clearance of any waypoint: the d_safe a basic plan achieves.
pub(crate) fn min_clearance(p: &[[f64; 3]], obstacles: &[Rect]) -> f64 {
    p.iter()
        .flat_map(|q| obstacles.iter().map(move |o| o.side_clearance(xy(*q))))
        .fold(D_SAFE_CAP, f64::min)
}

pub(super) fn set<V: highs::HighsOptionValue>(
    model: &mut highs::Model,
    name: &str,
    value: V,
) -> Result<(), MilpError> {
    model
        .try_set_option(name, value)
        .map_err(|e| MilpError::Solver(format!("option {name}: {e:?}")))
}

/// One side of an inflated rectangle as a half-plane the leader may use:
/// `sign·p_axis − d_safe ≥ bound` (e.g. left side: −p_x − d ≥ −x_min).
#[derive(Clone, Copy)]
pub(super) struct Side {
    pub(super) axis: usize,
    pub(super) sign: f64,
    pub(super) bound: f64,
}

pub(super) fn sides(o: &Rect) -> [Side; 4] {
    [
        Side {
            axis: 0,
            sign: -1.0,
            bound: -o.x_min,
        },
        Side {
            axis: 0,
            sign: 1.0,
            bound: o.x_max,
        },
        Side {
            axis: 1,
            sign: -1.0,
            bound: -o.y_min,
        },
        Side {
            axis: 1,
            sign: 1.0,
            bound: o.y_max,
        },
    ]
}

impl Side {
    /// Smallest and largest of `sign·p_axis` over a box.
    pub(super) fn range(&self, b: &StateBox) -> (f64, f64) {
        let iv = b.p[self.axis];
        if self.sign > 0.0 {
            (iv.lo, iv.hi)
        } else {
            (-iv.hi, -iv.lo)
        }
    }
}

/// A human-readable guess at why the model is infeasible.
pub fn likely_infeasibility_cause(scenario: &Scenario) -> String {
    let raw = scenario.raw_obstacles();
    let all: Vec<usize> = (0..raw.len()).collect();
    if let Some(gap) = super::walls::narrowest_gap(&raw, &scenario.inflated_obstacles(), &all, 0.0)
    {
        return gap.describe(0.0);
    }
    format!(
        "no path keeps clear of the inflated obstacles within v_max = {} m/s, a_max = {} m/s² \
         and {} waypoints of {} s; widen the passage, raise the limits or the horizon",
        scenario.limits.v_max, scenario.limits.a_max, scenario.horizon.steps, scenario.horizon.dt
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// plan.json's `status` and `segment_guard` are the names output uses.
    #[test]
    fn status_and_guard_serialise_as_their_names() {
        for s in [
            MilpStatus::Optimal,
            MilpStatus::TimeLimit,
            MilpStatus::WorkLimit,
            MilpStatus::WindowsOptimal,
        ] {
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
        }
        for g in [SegmentGuard::StepMargin, SegmentGuard::SharedSides] {
            assert_eq!(serde_json::to_value(g).unwrap(), g.as_str());
        }
        for f in [
            ObstacleForm::Cells,
            ObstacleForm::Passes,
            ObstacleForm::Sides,
            ObstacleForm::PassesAndSides,
            ObstacleForm::Mixed,
        ] {
            assert_eq!(serde_json::to_value(f).unwrap(), f.as_str());
        }
    }
}
