//! The virtual leader's MILP on HiGHS.
//!
//! Variables per waypoint i (0-based here, 1-based in the paper and in
//! output): position p_i and velocity u_i in 3D; per interval the absolute
//! acceleration components s_i ≥ |u_{i+1} − u_i| / t_s; the margin d_safe;
//! arrival binaries b_j over the late window; obstacle binaries per
//! (obstacle, segment, side). See `docs/method.md` for every place where this
//! differs from the seed's text and why.

pub mod bounds;
mod ceiling;
pub mod cells;
mod excursion;
pub mod guide;
pub mod lattice;
mod model;
mod passes;
pub mod polytope;
pub mod reach;
mod walls;
pub mod window;

mod highs_ffi;

use std::path::Path;
use std::time::Instant;

use highs::{HighsModelStatus, HighsSolutionStatus, RowProblem, Sense};
use onboard::vec3;

use crate::geometry::Rect;
use crate::scenario::Scenario;
use bounds::Bounds;
use model::{
    integrate, min_clearance, set, sides, without_weights, xy, Built, Columns, FeasiblePath, Guide,
    Hints, Side, FEASIBILITY_TOL,
};
pub use model::{
    likely_infeasibility_cause, LeaderTrajectory, MilpError, MilpOptions, MilpReport, MilpStatus,
    ObstacleForm, SegmentGuard, D_SAFE_CAP,
};
use polytope::{inscribed_facets, Facet};
use reach::StateBox;

/// How far below the guard's margin a guided LP's waypoint may sit and
/// still count as clear in [`keeps_clear`] (its rows hold to
/// [`FEASIBILITY_TOL`]).
const KEEP_CLEAR_TOL: f64 = 1e-5;

/// Smallest relative margin kept between the speed and acceleration facets
/// and the Euclidean limit. The limit rows are written in units of the limit
/// (‖u‖/v_max, ‖Δu‖/(t_s·a_max)), so HiGHS's absolute tolerance is a
/// relative one there; see [`limit_margin`].
const LIMIT_MARGIN_MIN: f64 = 1e-5;

/// The relative margin m of the limit rows: facet offsets are multiplied by
/// (1 − m). A point that violates every facet of the shrunk polytope by at
/// most τ = [`FEASIBILITY_TOL`] lies in the polytope scaled by
/// (1 − m + τ/o_min), o_min the smallest facet offset; the polytope lies in
/// the unit ball, so m ≥ 4τ/o_min keeps every solution at least 3τ/o_min
/// inside the Euclidean limit, and the verifier needs no tolerance beyond
/// the rounding of its own arithmetic.
pub fn limit_margin(facets: &[Facet]) -> f64 {
    let o_min = facets.iter().map(|f| f.offset).fold(1.0, f64::min);
    LIMIT_MARGIN_MIN.max(4.0 * FEASIBILITY_TOL / o_min)
}

/// The relative margin m of a polytope in vertex form, x = Σ_k μ_k v_k with
/// μ ≥ 0 and Σ_k μ_k ≤ 1 − m. A solution may break each of the n bounds
/// μ_k ≥ 0, the sum row and the three equality rows by τ: the positive
/// parts of μ then sum to at most 1 − m + (n + 1)τ, and the negative parts
/// and the rows' errors add a vector of norm at most (n + √3)τ, which lies
/// in the polytope scaled by (n + √3)τ/o_min. So m ≥ (n + 1)τ + (n + 4)τ/o_min
/// keeps every solution more than 2τ/o_min inside the Euclidean limit. For
/// the 26 vertices of [8, 4] and τ = 1e-7 that is 6.2e-6, below
/// [`LIMIT_MARGIN_MIN`].
pub fn vertex_margin(vertices: usize, facets: &[Facet]) -> f64 {
    let o_min = facets.iter().map(|f| f.offset).fold(1.0, f64::min);
    let n = vertices as f64;
    LIMIT_MARGIN_MIN.max(((n + 1.0) + (n + 4.0) / o_min) * FEASIBILITY_TOL)
}

/// A feasible trajectory found before the search, given to HiGHS as its
/// first incumbent.
struct Incumbent {
    /// Every column of the model it was solved in.
    x: Vec<f64>,
    /// The velocity of every waypoint, m/s.
    v: Vec<[f64; 3]>,
    objective: f64,
    guide: Guide,
}

/// How a model keeps its waypoints clear of the obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Form {
    /// The paper's encoding: per obstacle and waypoint (or segment) four
    /// sides, at most three relaxed.
    Sides,
    /// The tightest exact form: free-space cells where they are valid (step
    /// margin), else per obstacle its passing form where the boxes prove
    /// that every trajectory advances past it ([`passes`]), else its sides.
    Exact,
    /// The passing form for every obstacle, proven or not: a restriction of
    /// the sides form, for finding a first trajectory.
    Restricted,
}

/// Fixes every binary from a guide path and solves the remaining LP: the
/// straight line from start to goal, and the shortest paths around the
/// obstacles grown by the segment guard's margin and by a wider berth
/// ([`guide::shortest_path`]), each at a constant pace arriving at the
/// earliest reachable steps and then on along the goal velocity. The
/// first arrival step with a feasible LP gives the incumbent, the best of
/// its guides (with `first_fit`, the first guide that fits). With shared
/// sides, when none fits at the earliest step, the lattice's guides
/// ([`lattice`]) are tried before the later steps.
fn warm_start(
    scenario: &Scenario,
    obstacles: &[Rect],
    arrival_steps: &[usize],
    d_lower: f64,
    flight: &lattice::Flight,
    guided: &Guided,
    first_fit: bool,
) -> Option<Incumbent> {
    let n = scenario.horizon.steps;
    let dt = scenario.horizon.dt;
    let (s, g) = (xy(scenario.leader.start), xy(scenario.leader.goal));
    let mut paths: Vec<Vec<[f64; 2]>> = vec![vec![s, g]];
    for margin in [d_lower, 2.0 * d_lower + 0.3] {
        if let Some(p) = guide::shortest_path(obstacles, margin, s, g) {
            if !paths.contains(&p) {
                paths.push(p);
            }
        }
    }
    for (round, &j) in arrival_steps.iter().take(4).enumerate() {
        // When no shortest path fits at the earliest arrival step, the
        // lattice's guides, which keep to the limits, come before the later
        // steps (they choose their own arrival step). With shared sides
        // only: under the step margin's d_safe ≥ v_max·t_s/2 they found a
        // trajectory on one pillar field of 15 (8/3), and the plan at the
        // budget was worse than the shared sides' (objective 397.87 against
        // 314.61).
        if round == 1 && guided.shared {
            if let Some(found) = lattice_guides(
                scenario,
                obstacles,
                arrival_steps,
                (flight, d_lower),
                guided,
            ) {
                return Some(found);
            }
        }
        let mut fits = paths.iter().filter_map(|path| {
            let guide = Guide {
                arrival: j,
                path: guide::sample(path, n, j, dt, scenario.leader.goal_velocity),
                margin: d_lower,
                elastic: false,
            };
            guided.solve(guide)
        });
        let best = if first_fit {
            fits.next()
        } else {
            fits.min_by(|a, b| a.objective.total_cmp(&b.objective))
        };
        if best.is_some() {
            return best;
        }
    }
    // No guide fits as it stands: repair the last one (the widest berth)
    // at the earliest arrival steps.
    let path = paths.last()?;
    arrival_steps.iter().take(2).find_map(|&j| {
        let guide = Guide {
            arrival: j,
            path: guide::sample(path, n, j, dt, scenario.leader.goal_velocity),
            margin: d_lower,
            elastic: true,
        };
        repair_guide(guided, guide)
    })
}

/// Arrival steps the lattice searches at: this many, [`LATTICE_STRIDE`]
/// apart from the earliest (a later arrival is slower, which leaves more
/// acceleration for the lateral manoeuvres).
const LATTICE_ARRIVALS: usize = 10;
const LATTICE_STRIDE: usize = 3;
/// LPs the lattice's guides may take in all.
const LATTICE_LPS: usize = 2;

/// The first lattice guide ([`lattice::lattice_path`]) whose LP fits, the
/// earliest arrival step first.
fn lattice_guides(
    scenario: &Scenario,
    obstacles: &[Rect],
    arrival_steps: &[usize],
    (flight, margin): (&lattice::Flight, f64),
    guided: &Guided,
) -> Option<Incumbent> {
    let n = scenario.horizon.steps;
    let steps: Vec<usize> = arrival_steps
        .iter()
        .step_by(LATTICE_STRIDE)
        .take(LATTICE_ARRIVALS)
        .copied()
        .collect();
    let mut tried = 0;
    // Consecutive arrival steps are searched side by side, one per thread
    // HiGHS may use; the results are taken in order, so the guide is the
    // same with one thread or more.
    for batch in steps.chunks(scenario.milp.threads.max(1) as usize) {
        if Instant::now() >= guided.deadline {
            return None;
        }
        let found = lattice::lattice_paths(obstacles, flight, batch, margin, guided.shared);
        for (&j, found) in batch.iter().zip(found) {
            let Some(mut path) = found else { continue };
            // After the arrival, on along the goal velocity (as `guide::sample`).
            let (g, gv) = (scenario.leader.goal, scenario.leader.goal_velocity);
            path.extend((j + 1..n).map(|i| {
                let t = (i - j) as f64 * scenario.horizon.dt;
                [g[0] + gv[0] * t, g[1] + gv[1] * t]
            }));
            tried += 1;
            let r = guided.solve(Guide {
                arrival: j,
                path,
                margin,
                elastic: false,
            });
            if r.is_some() || tried == LATTICE_LPS {
                return r;
            }
        }
    }
    None
}

/// Rounds of [`repair_guide`].
const REPAIR_ROUNDS: usize = 8;
/// Cost of a metre of slack on an elastic guide's side, against the
/// objective's weights of order 10–100.
const ELASTIC_WEIGHT: f64 = 1e4;

/// Sequential repair of a guide that does not fit: solve the elastic LP
/// (every binary fixed, each waypoint held beyond one side with a penalised
/// slack), take its trajectory as the new guide (sides re-read from where
/// its points stand), and repeat until the plain guided LP of that
/// trajectory is feasible.
fn repair_guide(guided: &Guided, mut guide: Guide) -> Option<Incumbent> {
    for _ in 0..REPAIR_ROUNDS {
        let moved = guided.solve(guide)?;
        let exact = Guide {
            elastic: false,
            ..moved.follow()
        };
        if let Some(found) = guided.solve(exact) {
            return Some(found);
        }
        guide = Guide {
            elastic: true,
            ..moved.follow()
        };
    }
    None
}

/// Time held back from HiGHS's limit for its overrun past it, s.
const HIGHS_OVERRUN_S: f64 = 0.15;

/// The slices of [`ceiling`] may use this share of what is left of the
/// budget, and at most [`CEILING_BUDGET_S`]: a guard only, their own
/// budget is a count of LP iterations.
const CEILING_SHARE: f64 = 0.25;
const CEILING_BUDGET_S: f64 = 1.5;

/// Longest the plain feasibility model may run, s (at most half of what is
/// left of the budget): proving infeasibility or finding a first trajectory
/// is fast when it is possible at all.
const FEASIBILITY_BUDGET_S: f64 = 2.0;

/// With the step-margin guard, the most guide LPs solved before the shared
/// sides get their turn: the three guides at the earliest arrival step.
/// Where the step margin had a trajectory, the guides found it within the
/// first 2 LPs on the 12 bundled ground scenarios and on the 5 of 15
/// pillar fields of `ground bench-pillars` that keep it; where it has none
/// (wide-jog and 8 fields), each further LP only delayed the shared sides
/// (8/3's first trajectory: 0.39 s against 0.58–0.65 s with six). A count
/// rather than a time, so that a loaded machine gets the same plan.
const STEP_MARGIN_GUIDE_LPS: usize = 3;

/// The plain feasibility model: the same constraints with every weight zero
/// and d_safe fixed at its lower bound. Returns the arrival step (0-based)
/// and horizontal waypoints of its first feasible trajectory, `None` when it
/// ran out of time, and the infeasibility when HiGHS proves it.
fn feasible_trajectory(
    scenario: &Scenario,
    b0: &Bounds,
    d_lower: f64,
    build: &dyn Fn(&Scenario, &Bounds) -> Result<Built, MilpError>,
    params: &crate::scenario::MilpParams,
    budget_s: f64,
) -> Result<Option<FeasiblePath>, MilpError> {
    let plain = without_weights(scenario);
    let b = Bounds {
        d_range: (d_lower, d_lower),
        ..b0.clone()
    };
    let (pb, cols, ..) = build(&plain, &b)?;
    let mut model = pb
        .try_optimise(Sense::Minimise)
        .map_err(|s| MilpError::Solver(format!("model rejected ({s:?})")))?;
    model.make_quiet();
    set(&mut model, "time_limit", budget_s)?;
    set(&mut model, "threads", params.threads as i32)?;
    set(&mut model, "mip_feasibility_tolerance", FEASIBILITY_TOL)?;
    let solved = model
        .try_solve()
        .map_err(|s| MilpError::Solver(format!("run failed ({s:?})")))?;
    match solved.status() {
        HighsModelStatus::Infeasible => Err(MilpError::Infeasible {
            likely_cause: likely_infeasibility_cause(scenario),
        }),
        _ if solved.primal_solution_status() == HighsSolutionStatus::Feasible => {
            let x = solved.get_solution().columns().to_vec();
            let arrival = cols.arrival_step(&x).unwrap_or(scenario.horizon.steps - 1);
            Ok(Some((arrival, cols.path(&x))))
        }
        _ => Ok(None),
    }
}

/// Solves the LPs left when a guide fixes every binary, in one layout of
/// the model.
struct Guided<'a> {
    build: &'a dyn Fn(Option<&Guide>) -> Result<Built, MilpError>,
    threads: u32,
    /// The inflated obstacles and whether segments share sides: an
    /// incumbent must be checked against them before its objective bounds
    /// anything (a guide point outside its waypoint's box can pick a side
    /// the box cannot reach, which leaves that obstacle unconstrained).
    obstacles: &'a [Rect],
    shared: bool,
    /// Past this instant no more LPs are started (the warm start's share of
    /// the budget).
    deadline: Instant,
    /// At most this many LPs are solved, if set; `solved` counts them.
    lp_limit: Option<usize>,
    solved: std::cell::Cell<usize>,
}

impl Guided<'_> {
    /// The LP's solution, if it is feasible and (unless `guide` is elastic)
    /// its waypoints really keep its d_safe from every obstacle.
    fn solve(&self, guide: Guide) -> Option<Incumbent> {
        let elastic = guide.elastic;
        let left = self.deadline.checked_duration_since(Instant::now())?;
        if self.lp_limit.is_some_and(|k| self.solved.get() >= k) {
            return None;
        }
        self.solved.set(self.solved.get() + 1);
        let (pb, cols, ..) = (self.build)(Some(&guide)).ok()?;
        let mut model = pb.try_optimise(Sense::Minimise).ok()?;
        model.make_quiet();
        let _ = model.try_set_option("threads", self.threads as i32);
        let _ = model.try_set_option("time_limit", left.as_secs_f64().max(0.01));
        let solved = model.try_solve().ok()?;
        if solved.status() != HighsModelStatus::Optimal {
            return None;
        }
        let x = solved.get_solution().columns().to_vec();
        let v = cols.u.iter().map(|c| c.map(|k| x[k.index()])).collect();
        let guide = Guide {
            arrival: guide.arrival,
            path: cols.path(&x),
            margin: x[cols.d_safe.index()],
            elastic: false,
        };
        if !elastic && !keeps_clear(self.obstacles, self.shared, &guide.path, guide.margin) {
            return None;
        }
        Some(Incumbent {
            objective: solved.objective_value(),
            x,
            v,
            guide,
        })
    }
}

/// Whether every waypoint of `path` is at least `d` (less the solver's
/// tolerance) beyond some side of every obstacle; with `shared`, both ends
/// of every segment beyond one common side.
fn keeps_clear(obstacles: &[Rect], shared: bool, path: &[[f64; 2]], d: f64) -> bool {
    let tol = KEEP_CLEAR_TOL;
    obstacles.iter().all(|o| {
        if shared {
            path.windows(2)
                .all(|w| o.shared_side_clearance(w[0], w[1]) >= d - tol)
        } else {
            path.iter().all(|&q| o.side_clearance(q) >= d - tol)
        }
    })
}

impl Incumbent {
    /// A guide that follows this trajectory (its binaries chosen where it
    /// stands, at its own margin).
    fn follow(&self) -> Guide {
        Guide {
            arrival: self.guide.arrival,
            path: self.guide.path.clone(),
            margin: self.guide.margin,
            elastic: false,
        }
    }
}

/// Solves the leader MILP for `scenario`.
///
/// With [`SegmentGuard::StepMargin`] (the default) a corridor too tight for
/// d_safe ≥ v_max·t_s/2 is solved again with [`SegmentGuard::SharedSides`],
/// which needs no such margin; the report says which guard the result used.
///
/// A horizon longer than `milp.window` (by default: longer than
/// [`window::MONOLITHIC_MAX_STEPS`]) is solved in overlapping windows and
/// stitched ([`window`]); the report's `windows` says how many.
pub fn solve(
    scenario: &Scenario,
    options: &MilpOptions,
) -> Result<(LeaderTrajectory, MilpReport), MilpError> {
    match window::window_for(scenario, options) {
        Some(w) => window::solve_windowed(scenario, options, w, solve_hinted),
        None => solve_hinted(scenario, options, &Hints::default()),
    }
}

/// [`solve`] as one model, with the decomposition's hints.
pub(crate) fn solve_hinted(
    scenario: &Scenario,
    options: &MilpOptions,
    hints: &Hints,
) -> Result<(LeaderTrajectory, MilpReport), MilpError> {
    let guard = if options.basic {
        SegmentGuard::SharedSides
    } else {
        options.guard
    };
    // One budget for the whole solve, the fallback guard included.
    let deadline = Instant::now() + std::time::Duration::from_secs_f64(scenario.milp.time_limit_s);
    // The step margin's extra d_safe ≥ v_max·t_s/2 can close gaps that the
    // shared sides leave open: when it is proven infeasible, or finds no
    // first trajectory at all, the rest of the budget goes to shared sides.
    match solve_with_guard(scenario, options, guard, deadline, hints) {
        Err(MilpError::Infeasible { .. } | MilpError::NoSolution { .. })
            if guard == SegmentGuard::StepMargin =>
        {
            solve_with_guard(
                scenario,
                options,
                SegmentGuard::SharedSides,
                deadline,
                hints,
            )
        }
        other => other,
    }
}

fn solve_with_guard(
    scenario: &Scenario,
    options: &MilpOptions,
    guard: SegmentGuard,
    deadline: Instant,
    hints: &Hints,
) -> Result<(LeaderTrajectory, MilpReport), MilpError> {
    let left = || {
        deadline
            .saturating_duration_since(Instant::now())
            .as_secs_f64()
            .max(0.05)
    };
    let built_at = Instant::now();
    // The solve began a whole budget before its deadline (the fallback guard
    // shares it).
    let begun = deadline
        .checked_sub(std::time::Duration::from_secs_f64(
            scenario.milp.time_limit_s,
        ))
        .unwrap_or(built_at);
    let speed = inscribed_facets(scenario.milp.speed_facets[0], scenario.milp.speed_facets[1]);
    let accel = inscribed_facets(scenario.milp.accel_facets[0], scenario.milp.accel_facets[1]);
    // The start waypoint is fixed and no speed facet applies to it (the
    // first acceleration row leads from it into the polytope), so a start at
    // the limit is fine. The goal must lie in the polytope, inside its
    // margin: the model (reach boxes, arrival rows) uses the goal velocity
    // that `arrival_velocity` returns.
    let accel_vertices =
        polytope::clean_vertices(scenario.milp.accel_facets[0], scenario.milp.accel_facets[1]);
    let accel_l1 = !options.accel_facets
        && polytope::orthant_aligned(scenario.milp.accel_facets[0], scenario.milp.accel_facets[1]);
    let margin = (
        limit_margin(&speed),
        vertex_margin(accel_vertices.len(), &accel),
    );
    let goal_velocity = arrival_velocity(
        &speed,
        scenario.limits.v_max,
        margin.0,
        "leader.goal_velocity",
        scenario.leader.goal_velocity,
    )?;
    let adjusted = (goal_velocity != scenario.leader.goal_velocity).then(|| {
        let mut s = scenario.clone();
        s.leader.goal_velocity = goal_velocity;
        s
    });
    let scenario = adjusted.as_ref().unwrap_or(scenario);
    let n = scenario.horizon.steps;
    let dt = scenario.horizon.dt;
    let lim = &scenario.limits;
    let params = &scenario.milp;
    let obstacles = scenario.inflated_obstacles();

    let d_lower = match guard {
        SegmentGuard::StepMargin => lim.v_max * dt / 2.0,
        SegmentGuard::SharedSides => 0.0,
    };
    let d_lower = if options.basic {
        d_lower
    } else {
        d_lower.max(options.d_safe_min)
    };
    let shared = guard == SegmentGuard::SharedSides;
    let final_form = if options.sides {
        Form::Sides
    } else {
        Form::Exact
    };
    let walls_slack = options
        .walls
        .then(|| bounds::segment_slack(scenario, guard));
    let b0 = bounds::bounds_capped(
        scenario,
        &obstacles,
        options.basic,
        (d_lower, hints.d_safe_cap),
        None,
        (hints.tolerance_slack, walls_slack),
    )?;
    // `costs` is the scenario whose weights the objective takes: the
    // scenario itself, or the plain feasibility model's, all weights zero.
    let build = |costs: &Scenario,
                 b: &Bounds,
                 guide: Option<&Guide>,
                 form: Form|
     -> Result<Built, MilpError> {
        let mut pb = RowProblem::default();
        let coast = coast_after(scenario, &obstacles, b, options.basic || !options.coast);
        let mut cols = add_columns(&mut pb, costs, b, coast, options.basic, guide);
        add_kinematics(&mut pb, &cols, dt);
        let accel_form = if options.accel_facets {
            AccelForm::Facets(&accel)
        } else {
            AccelForm::Vertices {
                vertices: &accel_vertices,
                l1_cost: accel_l1.then_some(costs.milp.smooth_weight),
            }
        };
        cols.smooth = add_limits(
            &mut pb,
            &cols,
            (&speed, accel_form),
            margin,
            (lim.v_max, lim.a_max),
            dt,
        );
        if !accel_l1 {
            cols.smooth = add_smoothness(&mut pb, &cols, dt, costs.milp.smooth_weight);
        }
        add_arrival(&mut pb, scenario, &cols, &b.boxes);
        let (obstacle_binaries, form_used) = add_clearance(
            &mut pb,
            &cols,
            scenario,
            &obstacles,
            b,
            (shared, options.walls),
            form,
            guide,
        )?;
        Ok((pb, cols, obstacle_binaries, form_used))
    };
    // A feasible incumbent from a cheap guide path lets HiGHS prune from the
    // first node, and its objective bounds what is worth searching; neither
    // changes what is proven optimal.
    // Sides leave a waypoint more room than one cell (a guide point between
    // two bands keeps both), which gives a better first incumbent: 248.29
    // against 250.77 on paper-corridor.
    let build_sides0 = |g: Option<&Guide>| build(scenario, &b0, g, Form::Sides);
    let guided0 = Guided {
        build: &build_sides0,
        threads: params.threads,
        obstacles: &obstacles,
        shared,
        // The guides may use a quarter of what is left (the paper corridor's
        // take 0.1 s).
        deadline: Instant::now()
            + std::time::Duration::from_secs_f64(
                hints.guide_budget_s.unwrap_or((left() / 4.0).max(0.2)),
            ),
        lp_limit: (!shared && hints.guide_budget_s.is_none()).then_some(STEP_MARGIN_GUIDE_LPS),
        solved: std::cell::Cell::new(0),
    };
    let warm0 = if options.basic || !options.warm_start {
        None
    } else {
        let known = hints.reference.as_ref().and_then(|(arrival, path)| {
            guided0.solve(Guide {
                arrival: *arrival,
                path: path.clone(),
                margin: d_lower,
                elastic: false,
            })
        });
        if hints.reference_only {
            return first_trajectory(scenario, &obstacles, guard, &b0, known);
        }
        let flight = lattice::Flight {
            start: (scenario.leader.start, scenario.leader.start_velocity),
            goal: (scenario.leader.goal, scenario.leader.goal_velocity),
            speed: (&speed, margin.0, lim.v_max),
            accel: (&accel, margin.1, lim.a_max),
            dt,
        };
        known.or_else(|| {
            warm_start(
                scenario,
                &obstacles,
                &b0.arrival_steps,
                d_lower,
                &flight,
                &guided0,
                hints.first_only,
            )
        })
    };
    // No guide fits (shared sides): the plain feasibility model (no
    // objective, d_safe at its lower bound) hands over its first feasible
    // trajectory, whose binaries then fix the guided LP. It runs first in
    // the passing form forced on every obstacle, a restriction to
    // trajectories that advance past each one, which finds a trajectory
    // where the sides stall; its infeasibility proves nothing, so the sides
    // form follows, and only it can prove that no trajectory exists. With
    // the step margin it is not run: a proof would only hand the rest of
    // the budget to shared sides, as finding nothing does, and in 0.1 s it
    // found nothing on any of the 9 bundled scenarios and pillar fields
    // where the guides failed.
    let warm0 = match warm0 {
        None if !options.basic && options.warm_start && shared => {
            let budget = FEASIBILITY_BUDGET_S.min(left() / 2.0);
            let feasible = |form: Form, budget_s: f64| {
                feasible_trajectory(
                    scenario,
                    &b0,
                    d_lower,
                    &|sc, b| build(sc, b, None, form),
                    params,
                    budget_s,
                )
            };
            let found = match feasible(Form::Restricted, budget / 2.0) {
                Ok(Some(path)) => Some(path),
                Ok(None) | Err(MilpError::Infeasible { .. }) => {
                    feasible(Form::Sides, budget.min(left() / 2.0))?
                }
                Err(e) => return Err(e),
            };
            found.and_then(|path| {
                guided0.solve(Guide {
                    arrival: path.0,
                    path: path.1,
                    margin: d_lower,
                    elastic: false,
                })
            })
        }
        w => w,
    };
    let first_s = warm0.as_ref().map(|_| begun.elapsed().as_secs_f64());
    if warm0.is_none() && guard == SegmentGuard::StepMargin && options.warm_start {
        return Err(MilpError::NoSolution {
            status: "no first trajectory with the step-margin guard".into(),
        });
    }
    // The incumbent's objective U tightens the bounds (only trajectories with
    // J ≤ U matter); the incumbent is then solved again in the layout of the
    // model HiGHS gets, which it fits by construction.
    let cutoff_bounds = |u: f64| {
        bounds::bounds_capped(
            scenario,
            &obstacles,
            false,
            (d_lower, hints.d_safe_cap),
            Some(u),
            (hints.tolerance_slack, walls_slack),
        )
    };
    if hints.first_only {
        // The bound on d_safe from the incumbent's objective (no LP).
        let b1 = warm0.as_ref().and_then(|w| cutoff_bounds(w.objective).ok());
        return first_trajectory(
            scenario,
            &obstacles,
            guard,
            b1.as_ref().unwrap_or(&b0),
            warm0,
        );
    }
    let mut slices = 0;
    let (b, warm) = match warm0 {
        None => (b0, None),
        Some(w) => {
            let follow = |b: &Bounds| {
                let build_final = |g: Option<&Guide>| build(scenario, b, g, final_form);
                Guided {
                    build: &build_final,
                    // One LP, which the incumbent fits: its own short budget.
                    deadline: Instant::now() + std::time::Duration::from_secs_f64(left().min(1.0)),
                    lp_limit: None,
                    solved: std::cell::Cell::new(0),
                    ..guided0
                }
                .solve(w.follow())
            };
            let tightened = options
                .cutoff
                .then(|| cutoff_bounds(w.objective))
                .and_then(Result::ok)
                .and_then(|b1| Some((follow(&b1)?, b1)));
            match tightened {
                Some((w1, b1)) if !options.ceiling => (b1, Some(w1)),
                // Slices of d_safe's range above the incumbent's margin that
                // are proven empty lower d_max (item 5f of docs/method.md).
                Some((w1, b1)) => {
                    let u = w1.objective;
                    // A slice [r, hi] of d_safe's range: its bounds, or
                    // `None` when they prove it empty.
                    let slice = |r: f64, hi: f64| match bounds::bounds_capped(
                        scenario,
                        &obstacles,
                        false,
                        (r, hints.d_safe_cap.min(hi)),
                        Some(u),
                        (hints.tolerance_slack, walls_slack),
                    ) {
                        Ok(b) => Ok(Some(b)),
                        Err(MilpError::Infeasible { .. } | MilpError::GoalUnreachable { .. }) => {
                            Ok(None)
                        }
                        Err(e) => Err(e),
                    };
                    let top = ceiling::ceiling(
                        scenario,
                        (w1.guide.margin.max(b1.d_range.0), b1.d_range.1, u),
                        &slice,
                        &|sc: &Scenario, b: &Bounds| build(sc, b, None, final_form),
                        params.threads,
                        Instant::now()
                            + std::time::Duration::from_secs_f64(
                                (left() * CEILING_SHARE).min(CEILING_BUDGET_S),
                            ),
                    )?;
                    slices = top.slices;
                    // The bounds again under the new cap, over the whole
                    // range below it, and the incumbent in their layout.
                    let lowered = (top.d_max < b1.d_range.1)
                        .then(|| slice(d_lower, top.d_max).ok().flatten())
                        .flatten()
                        .and_then(|b2| Some((follow(&b2)?, b2)));
                    match lowered {
                        Some((w2, b2)) => (b2, Some(w2)),
                        None => (b1, Some(w1)),
                    }
                }
                None => {
                    let w0 = follow(&b0);
                    (b0, w0)
                }
            }
        }
    };
    let (pb, cols, obstacle_binaries, obstacle_form) = build(scenario, &b, None, final_form)?;
    let binaries = obstacle_binaries + cols.arrival.len();
    let textbook_binaries = 4 * n * obstacles.len() + scenario.horizon.arrival_window;
    let total_cols = pb.num_cols();
    let warm = warm.map(|w| w.x);

    let rows = pb.num_rows();
    let mut model = pb
        .try_optimise(Sense::Minimise)
        .map_err(|s| MilpError::Solver(format!("model rejected ({s:?})")))?;
    model.make_quiet();
    for (k, v) in &options.highs_options {
        let ok = if let Ok(i) = v.parse::<i32>() {
            model.try_set_option(k.as_str(), i).is_ok()
        } else if let Ok(f) = v.parse::<f64>() {
            model.try_set_option(k.as_str(), f).is_ok()
        } else if let Ok(b) = v.parse::<bool>() {
            model.try_set_option(k.as_str(), b).is_ok()
        } else {
            model.try_set_option(k.as_str(), v.as_str()).is_ok()
        };
        if !ok {
            return Err(MilpError::Solver(format!(
                "--highs-option {k}={v}: HiGHS has no such option, or not of that type"
            )));
        }
    }
    if options.solver_log {
        set(&mut model, "output_flag", true)?;
        set(&mut model, "log_to_console", true)?;
    }
    // HiGHS checks its clock between LPs and may overrun by a root LP (0.08
    // s on a 20-pillar field); what follows it is milliseconds. It stops
    // this much early so that the whole solve ends within its budget.
    let left_s = left();
    set(
        &mut model,
        "time_limit",
        (left_s - HIGHS_OVERRUN_S).max(left_s / 2.0),
    )?;
    set(&mut model, "primal_feasibility_tolerance", FEASIBILITY_TOL)?;
    set(&mut model, "mip_feasibility_tolerance", FEASIBILITY_TOL)?;
    set(&mut model, "mip_rel_gap", params.mip_rel_gap)?;
    set(&mut model, "threads", params.threads as i32)?;
    if let Some(limit) = options.search_lp_iterations {
        highs_ffi::limit_lp_iterations(&mut model, limit).map_err(MilpError::Solver)?;
    }
    // With the guide-path incumbent in hand, the sub-MIP heuristics (RINS,
    // RENS, and the root reduced-cost one) only cost time: measured 9.0 s →
    // 3.5 s on paper-corridor for the first two, then 0.56–0.63 s → 0.38–0.50 s
    // for the third (interleaved runs, docs/method.md).
    if warm.is_some() {
        set(&mut model, "mip_heuristic_run_rins", false)?;
        set(&mut model, "mip_heuristic_run_rens", false)?;
        set(&mut model, "mip_heuristic_run_root_reduced_cost", false)?;
    }
    if let Some(path) = &options.write_model {
        highs_ffi::write_model(&mut model, path).map_err(MilpError::WriteModel)?;
    }
    if let Some(x) = &warm {
        if x.len() == total_cols {
            model
                .try_set_solution(Some(x), None, None, None)
                .map_err(|e| MilpError::Solver(format!("warm start rejected ({e:?})")))?;
        }
    }
    let build_s = built_at.elapsed().as_secs_f64();

    let started = Instant::now();
    let solved = model
        .try_solve()
        .map_err(|s| MilpError::Solver(format!("run failed ({s:?})")))?;
    let solve_s = started.elapsed().as_secs_f64();
    let status = match solved.status() {
        HighsModelStatus::Optimal => MilpStatus::Optimal,
        HighsModelStatus::Infeasible => {
            return Err(MilpError::Infeasible {
                likely_cause: likely_infeasibility_cause(scenario),
            })
        }
        HighsModelStatus::ReachedTimeLimit
            if solved.primal_solution_status() == HighsSolutionStatus::Feasible =>
        {
            MilpStatus::TimeLimit
        }
        HighsModelStatus::ReachedInterrupt
            if solved.primal_solution_status() == HighsSolutionStatus::Feasible =>
        {
            MilpStatus::WorkLimit
        }
        other => {
            return Err(MilpError::NoSolution {
                status: format!("{other:?}"),
            })
        }
    };
    let solution = solved.get_solution();
    let x = solution.columns();
    debug_assert_eq!(x.len(), total_cols);
    // J without the tie-break's share (see [`TIE_BREAK`]).
    let objective = solved.objective_value()
        - cols
            .smooth
            .iter()
            .map(|&(c, w, i)| w * (tie_weight(i, cols.p.len()) - 1.0) * x[c.index()])
            .sum::<f64>();
    let v: Vec<[f64; 3]> = cols.u.iter().map(|c| c.map(|k| x[k.index()])).collect();
    // Re-integrate positions from the velocities so that the trapezoidal
    // kinematics hold to rounding, not to the solver's tolerance.
    let p = integrate(scenario.leader.start, &v, dt);
    let arrival_step = cols.arrival_step(x).map_or(n, |j| j + 1);
    // The margin the re-integrated waypoints really keep: the solver's
    // tolerance and the re-integration may leave one a few µm short of the
    // model's d_safe, and d_safe is a claim the verifier checks.
    let d_safe = if options.basic {
        min_clearance(&p, &obstacles)
    } else {
        x[cols.d_safe.index()].min(min_clearance(&p, &obstacles))
    };
    let report = MilpReport {
        status,
        objective,
        mip_gap: if status == MilpStatus::Optimal && binaries == 0 {
            0.0
        } else {
            solved.mip_gap()
        },
        solve_s,
        build_s,
        binaries,
        textbook_binaries,
        guard,
        nodes: highs_ffi::node_count(&solved),
        cols: total_cols,
        rows,
        obstacle_form,
        d_safe_upper: b.d_range.1,
        arrival_steps: b.arrival_steps.len(),
        windows: 1,
        first_s,
        d_safe_slices: slices,
        coast_after: cols.coast,
    };
    Ok((
        LeaderTrajectory {
            dt,
            p,
            v,
            arrival_step,
            d_safe,
        },
        report,
    ))
}

/// The warm start's trajectory as the result of a `first_only` solve.
fn first_trajectory(
    scenario: &Scenario,
    obstacles: &[Rect],
    guard: SegmentGuard,
    b: &Bounds,
    warm: Option<Incumbent>,
) -> Result<(LeaderTrajectory, MilpReport), MilpError> {
    let w = warm.ok_or_else(|| MilpError::NoSolution {
        status: "no first trajectory for the decomposition's reference".into(),
    })?;
    let dt = scenario.horizon.dt;
    let p = integrate(scenario.leader.start, &w.v, dt);
    let d_safe = w.guide.margin.min(min_clearance(&p, obstacles));
    let report = MilpReport {
        status: MilpStatus::TimeLimit,
        objective: w.objective,
        mip_gap: 1.0,
        solve_s: 0.0,
        build_s: 0.0,
        binaries: 0,
        textbook_binaries: 0,
        guard,
        nodes: 0,
        cols: w.x.len(),
        rows: 0,
        obstacle_form: ObstacleForm::Sides,
        d_safe_upper: b.d_range.1,
        arrival_steps: b.arrival_steps.len(),
        windows: 1,
        first_s: None,
        d_safe_slices: 0,
        coast_after: None,
    };
    let leader = LeaderTrajectory {
        dt,
        p,
        v: w.v,
        arrival_step: w.guide.arrival + 1,
        d_safe,
    };
    Ok((leader, report))
}

/// The velocity the arrival rows ask for at the goal: the scenario's own,
/// or, when it lies within the facets' margin of the polytope's boundary
/// (a goal speed at the limit), the same direction shortened by at most
/// twice the margin, which the verifier's goal-velocity tolerance covers.
fn arrival_velocity(
    facets: &[Facet],
    v_max: f64,
    margin: f64,
    field: &'static str,
    u: [f64; 3],
) -> Result<[f64; 3], MilpError> {
    let speed = vec3::norm(u);
    if speed == 0.0 {
        return Ok(u);
    }
    let dir = u.map(|c| c / speed);
    let reach = polytope::extent(facets, dir) * v_max;
    if speed > reach * (1.0 + 1e-12) {
        return Err(MilpError::VelocityOutsidePolytope {
            field,
            speed,
            usable: reach,
        });
    }
    let usable = reach * (1.0 - 2.0 * margin);
    Ok(if speed > usable {
        u.map(|c| c * usable / speed)
    } else {
        u
    })
}

/// The waypoint after which every velocity may be fixed at the goal's,
/// when that loses no optimum: the latest arrival step still possible,
/// provided the goal's straight continuation at its velocity, from the
/// goal to where the earliest arrival would coast by the horizon's end,
/// keeps every obstacle beyond one common side by the largest d_safe of
/// the model. Then any trajectory may coast on from its arrival instead of
/// flying on: no acceleration after arrival (no smoothness cost), the goal
/// velocity inside the speed polytope, its waypoints and segments clear by
/// d_max ≥ d_safe, the arrival step unchanged. So the coasting trajectories
/// hold an optimum, and they are inside the restricted model. It drops a
/// third of the pillar fields' intervals (arrival steps 31–41 of 60). Not
/// for the basic MILP, which arrives at the last waypoint.
fn coast_after(scenario: &Scenario, obstacles: &[Rect], b: &Bounds, off: bool) -> Option<usize> {
    let (&first, &last) = (b.arrival_steps.iter().min()?, b.arrival_steps.iter().max()?);
    let n = b.boxes.len();
    if off || last + 1 >= n {
        return None;
    }
    let (g, u) = (scenario.leader.goal, scenario.leader.goal_velocity);
    let t = (n - 1 - first) as f64 * scenario.horizon.dt;
    let end = [g[0] + u[0] * t, g[1] + u[1] * t];
    let clear = obstacles
        .iter()
        .all(|o| o.shared_side_clearance(xy(g), end) >= b.d_range.1);
    clear.then_some(last)
}

fn add_columns(
    pb: &mut RowProblem,
    scenario: &Scenario,
    b: &Bounds,
    coast: Option<usize>,
    basic: bool,
    guide: Option<&Guide>,
) -> Columns {
    let (boxes, arrival_steps, (d_lower, d_upper)) = (&b.boxes, &b.arrival_steps, b.d_range);
    let n = boxes.len();
    let col = |pb: &mut RowProblem, cost: f64, lo: f64, hi: f64| pb.add_column(cost, lo..=hi);
    let mut p = Vec::with_capacity(n);
    let mut u = Vec::with_capacity(n);
    for (i, bx) in boxes.iter().enumerate() {
        let fixed = (i == 0).then_some((scenario.leader.start, scenario.leader.start_velocity));
        let fixed = fixed
            .or((basic && i == n - 1)
                .then_some((scenario.leader.goal, scenario.leader.goal_velocity)));
        p.push([0, 1, 2].map(|a| match fixed {
            Some((q, _)) => col(pb, 0.0, q[a], q[a]),
            None => col(pb, 0.0, bx.p[a].lo, bx.p[a].hi),
        }));
        let fixed = fixed.or(coast
            .is_some_and(|j| i > j)
            .then_some((scenario.leader.goal, scenario.leader.goal_velocity)));
        u.push([0, 1, 2].map(|a| match fixed {
            Some((_, w)) => col(pb, 0.0, w[a], w[a]),
            None => col(pb, 0.0, bx.u[a].lo, bx.u[a].hi),
        }));
    }
    let d_safe = col(pb, -scenario.milp.safety_weight, d_lower, d_upper);
    let mut arrival = Vec::new();
    if !basic {
        for &j in arrival_steps {
            let cost = scenario.milp.fast_weight * (j + 1) as f64;
            let c = match guide {
                Some(g) => {
                    let v = if g.arrival == j { 1.0 } else { 0.0 };
                    pb.add_column(cost, v..=v)
                }
                None => pb.add_integer_column(cost, 0..=1),
            };
            arrival.push((j, c));
        }
    }
    Columns {
        p,
        u,
        d_safe,
        arrival,
        coast,
        smooth: Vec::new(),
    }
}

/// p_i = p_{i−1} + (u_{i−1} + u_i)·t_s/2 for every i ≥ 1.
fn add_kinematics(pb: &mut RowProblem, c: &Columns, dt: f64) {
    for i in 1..c.p.len() {
        for a in 0..3 {
            pb.add_row(
                0.0..=0.0,
                [
                    (c.p[i][a], 1.0),
                    (c.p[i - 1][a], -1.0),
                    (c.u[i - 1][a], -dt / 2.0),
                    (c.u[i][a], -dt / 2.0),
                ],
            );
        }
    }
}

/// The relative share of the smoothness cost that breaks its ties: interval
/// i of N − 1 costs (1 + TIE_BREAK·i/(N − 2)) times its L1 norm. The L1
/// smoothness does not care when the leader turns or changes speed, so its
/// optimum is rarely one trajectory, and which one HiGHS returns depends
/// on its path through the tree, which any change of the model moves: an
/// exact reduction (coasting, [`coast_after`]) made it return a leader of
/// the same J that turned one step earlier and slowed down later, and a
/// 6 m/s gust then put a drone of paper-corridor against a wall. The share
/// leans every LP of the search towards the optimum whose changes come
/// earliest, which gives back the flights without the reduction's change
/// (1e-6 flew the same). It is a lean, not a rule: a tenth of the
/// default relative gap (1e-6), which the branch and bound does not
/// resolve, so two layouts of one model can still return different
/// optima (paper-corridor with and without the coasting: the same J, up
/// to 0.10 m/s apart between waypoints 4 and 28). The reported objective
/// is J without the share.
const TIE_BREAK: f64 = 1e-7;

/// The tie-break's factor on the smoothness cost of interval `i` of a
/// horizon of `n` waypoints ([`TIE_BREAK`]).
fn tie_weight(i: usize, n: usize) -> f64 {
    1.0 + TIE_BREAK * i as f64 / (n.max(3) - 2) as f64
}

/// How the acceleration polytope enters the model.
#[derive(Clone, Copy)]
enum AccelForm<'a> {
    /// n·Δu/(t_s a_max) ≤ o(1 − m) per facet: 32 rows per interval for
    /// [8, 4], none of them redundant (each interval's ±a_max·t_s box cuts
    /// every facet).
    Facets(&'a [Facet]),
    /// Δu/(t_s a_max) = Σ_k μ_k v_k, μ ≥ 0, Σ_k μ_k ≤ 1 − m: three equality
    /// rows and one sum row per interval, and a column per vertex. The same
    /// polytope, so the same LP relaxation in a third of the rows. With
    /// `l1_cost` (the mesh is orthant-aligned, [`polytope::orthant_aligned`])
    /// μ_k costs λ_s·a_max·‖v_k‖₁, which is exactly λ_s·‖a‖₁ at the optimum,
    /// and the |a| rows of [`add_smoothness`] are not needed.
    Vertices {
        vertices: &'a [[f64; 3]],
        l1_cost: Option<f64>,
    },
}

/// Speed facets at every waypoint after the first (fixed), the acceleration
/// polytope on every interval including the first. Each row is in units of
/// its limit (n·u/v_max ≤ o(1 − m), Δu/(t_s a_max)), so that the solver's
/// absolute tolerance is relative to the limit; see [`limit_margin`] and
/// [`vertex_margin`]. Returns the vertex weights that carry the smoothness
/// cost (with `l1_cost`), as (column, cost, interval).
fn add_limits(
    pb: &mut RowProblem,
    c: &Columns,
    (speed, accel): (&[Facet], AccelForm),
    (speed_margin, accel_margin): (f64, f64),
    (v_max, a_max): (f64, f64),
    dt: f64,
) -> Vec<(highs::Col, f64, usize)> {
    let mut smooth = Vec::new();
    let n = c.p.len();
    for i in 1..c.free_end() {
        for f in speed {
            let terms: Vec<_> = (0..3)
                .filter(|&a| f.normal[a] != 0.0)
                .map(|a| (c.u[i][a], f.normal[a] / v_max))
                .collect();
            pb.add_row(..=f.offset * (1.0 - speed_margin), terms);
        }
    }
    let scale = dt * a_max;
    for i in 0..c.free_end().min(n - 1) {
        match accel {
            AccelForm::Facets(facets) => {
                for f in facets {
                    let mut terms = Vec::with_capacity(6);
                    for a in 0..3 {
                        if f.normal[a] != 0.0 {
                            terms.push((c.u[i + 1][a], f.normal[a] / scale));
                            terms.push((c.u[i][a], -f.normal[a] / scale));
                        }
                    }
                    pb.add_row(..=f.offset * (1.0 - accel_margin), terms);
                }
            }
            AccelForm::Vertices { vertices, l1_cost } => {
                let mu: Vec<_> = vertices
                    .iter()
                    .map(|v| {
                        let l1 = v[0].abs() + v[1].abs() + v[2].abs();
                        let cost = l1_cost.map_or(0.0, |w| w * a_max * l1);
                        let m = pb.add_column(cost * tie_weight(i, n), 0.0..);
                        if l1_cost.is_some() {
                            smooth.push((m, cost, i));
                        }
                        m
                    })
                    .collect();
                for a in 0..3 {
                    let mut terms = vec![(c.u[i + 1][a], 1.0 / scale), (c.u[i][a], -1.0 / scale)];
                    terms.extend(
                        vertices
                            .iter()
                            .zip(&mu)
                            .filter(|(v, _)| v[a] != 0.0)
                            .map(|(v, &m)| (m, -v[a])),
                    );
                    pb.add_row(0.0..=0.0, terms);
                }
                pb.add_row(..=1.0 - accel_margin, mu.iter().map(|&m| (m, 1.0)));
            }
        }
    }
    smooth
}

/// s_{i,a} ≥ ±(u_{i+1,a} − u_{i,a})/t_s with cost λ_s on every interval.
fn add_smoothness(
    pb: &mut RowProblem,
    c: &Columns,
    dt: f64,
    weight: f64,
) -> Vec<(highs::Col, f64, usize)> {
    let mut smooth = Vec::new();
    let n = c.p.len();
    for i in 0..c.free_end().min(n - 1) {
        for a in 0..3 {
            let s = pb.add_column(weight * tie_weight(i, n), 0.0..);
            smooth.push((s, weight, i));
            pb.add_row(
                0.0..,
                [(s, 1.0), (c.u[i + 1][a], -1.0 / dt), (c.u[i][a], 1.0 / dt)],
            );
            pb.add_row(
                0.0..,
                [(s, 1.0), (c.u[i + 1][a], 1.0 / dt), (c.u[i][a], -1.0 / dt)],
            );
        }
    }
    smooth
}

/// Σ b_j = 1 and b_j = 1 ⇒ (p_j, u_j) = goal, with M from the reach boxes.
fn add_arrival(pb: &mut RowProblem, scenario: &Scenario, c: &Columns, boxes: &[StateBox]) {
    if c.arrival.is_empty() {
        return;
    }
    let one: Vec<_> = c.arrival.iter().map(|&(_, b)| (b, 1.0)).collect();
    pb.add_row(1.0..=1.0, one);
    let goal = (scenario.leader.goal, scenario.leader.goal_velocity);
    for &(j, b) in &c.arrival {
        let bx = &boxes[j];
        for a in 0..3 {
            for (col, target, iv) in [
                (c.p[j][a], goal.0[a], bx.p[a]),
                (c.u[j][a], goal.1[a], bx.u[a]),
            ] {
                // x − g ≤ M_up (1 − b)  ⇔  x + M_up b ≤ g + M_up
                let m_up = (iv.hi - target).max(0.0);
                let m_down = (target - iv.lo).max(0.0);
                pb.add_row(..=target + m_up, [(col, 1.0), (b, m_up)]);
                pb.add_row(target - m_down.., [(col, 1.0), (b, -m_down)]);
            }
        }
    }
}

/// Of the sides `usable` (0 left, 1 right, 2 below, 3 above) of `o`, the one
/// that the guide points `ends` keep the most clearance beyond. Only usable
/// sides can be chosen: a guide point outside its waypoint's box may clear
/// best beyond a side the box cannot reach, and fixing every usable side's
/// binary to "relaxed" would break the row that keeps one of them.
fn guide_side(o: &Rect, path: &[[f64; 2]], ends: &[usize], usable: &[usize]) -> usize {
    let all = sides(o);
    let clear = |r: usize| {
        ends.iter()
            .map(|&w| all[r].sign * path[w][all[r].axis] - all[r].bound)
            .fold(f64::INFINITY, f64::min)
    };
    usable
        .iter()
        .copied()
        .max_by(|&a, &b| clear(a).total_cmp(&clear(b)))
        .unwrap_or(0)
}

/// Keeps every waypoint (with `shared`, every segment) of the model clear of
/// the inflated `obstacles` in the given form. Returns the number of
/// obstacle binaries and the form used: `cells`, `passes`, `sides`, or
/// `passes+sides` when some obstacles could not use the passing form.
#[allow(clippy::too_many_arguments)]
fn add_clearance(
    pb: &mut RowProblem,
    cols: &Columns,
    scenario: &Scenario,
    obstacles: &[Rect],
    b: &Bounds,
    (shared, pair_rows): (bool, bool),
    form: Form,
    guide: Option<&Guide>,
) -> Result<(usize, ObstacleForm), MilpError> {
    let blocked = |o: usize, i: usize| MilpError::Infeasible {
        likely_cause: format!(
            "between waypoints {} and {} no side of inflated obstacles[{o}] is reachable \
             within the speed and acceleration limits ({})",
            i + 1,
            i + 2,
            likely_infeasibility_cause(scenario)
        ),
    };
    let sides_only = |pb: &mut RowProblem| {
        add_obstacles(pb, cols, obstacles, &b.boxes, b.d_range.1, shared, guide)
            .map(|z| (z, ObstacleForm::Sides))
            .map_err(|(o, i)| blocked(o, i))
    };
    // An elastic guide softens sides; the other forms have none to soften.
    if form == Form::Sides || guide.is_some_and(|g| g.elastic) {
        return sides_only(pb);
    }
    // With the step-margin guard a waypoint only has to stand in the free
    // space: one binary per reachable cell instead of one per side.
    if let Some(free_cells) = b.cells.as_ref().filter(|_| !shared && form == Form::Exact) {
        let z = cells::add_cell_rows(
            pb,
            free_cells,
            &cols.p,
            cols.d_safe,
            &b.boxes,
            b.d_range,
            guide.map(|g| (g.path.as_slice(), g.margin)),
        )
        .map_err(|i| MilpError::Infeasible {
            likely_cause: format!(
                "waypoint {} cannot reach any free space within the speed and \
                 acceleration limits ({})",
                i + 1,
                likely_infeasibility_cause(scenario)
            ),
        })?;
        return Ok((z, ObstacleForm::Cells));
    }
    let force = form == Form::Restricted;
    let (mut binaries, mut passed, mut sided) = (0, 0, 0);
    let mut passing = Vec::with_capacity(obstacles.len());
    for (k, o) in obstacles.iter().enumerate() {
        match passes::add_pass(pb, cols, o, &b.boxes, b.d_range, shared, force, guide) {
            Some((z, pass)) => {
                binaries += z;
                passed += 1;
                passing.push(pass);
            }
            None => {
                passing.push(None);
                let one = std::slice::from_ref(o);
                binaries += add_obstacles(pb, cols, one, &b.boxes, b.d_range.1, shared, guide)
                    .map_err(|(_, i)| blocked(k, i))?;
                sided += 1;
            }
        }
    }
    // Under the step margin the rows' bound is half a step looser and they
    // slowed the one field measured (8/2: 6.0 → 7.1 s); under shared sides
    // they sped up four of five (docs/method.md, "Cluttered maps").
    if shared && pair_rows {
        passes::add_pair_rows(pb, cols, obstacles, &passing, &b.boxes, b.d_range.1);
    }
    let used = match (passed, sided) {
        (_, 0) => ObstacleForm::Passes,
        (0, _) => ObstacleForm::Sides,
        _ => ObstacleForm::PassesAndSides,
    };
    Ok((binaries, used))
}

/// Obstacle avoidance with shared sides: for every segment (i, i+1) and
/// obstacle, both endpoints keep d_safe beyond one common side, so the whole
/// segment does (the half-plane is convex). Returns the number of columns
/// it added (the binaries, and an elastic guide's slacks), or the
/// (obstacle, segment) that no side can keep clear.
fn add_obstacles(
    pb: &mut RowProblem,
    c: &Columns,
    obstacles: &[Rect],
    boxes: &[StateBox],
    d_upper: f64,
    shared: bool,
    guide: Option<&Guide>,
) -> Result<usize, (usize, usize)> {
    let mut binaries = 0;
    let groups = if shared { boxes.len() - 1 } else { boxes.len() };
    for (n, o) in obstacles.iter().enumerate() {
        for i in 0..groups {
            let pair = [i, i + 1];
            let ends: &[usize] = if shared { &pair } else { &pair[..1] };
            let all = sides(o);
            // A side that both endpoints satisfy for any point of their boxes
            // and any d_safe makes the obstacle irrelevant for this segment.
            let always = all.iter().any(|s| {
                ends.iter()
                    .all(|&w| s.range(&boxes[w]).0 - d_upper >= s.bound)
            });
            if always {
                continue;
            }
            // Sides that an endpoint cannot reach even with d_safe = 0 are
            // dropped; if one side is left it needs no binary.
            let usable: Vec<(usize, Side)> = all
                .iter()
                .copied()
                .enumerate()
                .filter(|(_, s)| ends.iter().all(|&w| s.range(&boxes[w]).1 >= s.bound))
                .collect();
            if usable.is_empty() {
                return Err((n, i));
            }
            let usable_sides: Vec<usize> = usable.iter().map(|(r, _)| *r).collect();
            let chosen = guide.map(|g| guide_side(o, &g.path, ends, &usable_sides));
            let zs: Vec<Option<highs::Col>> = if usable.len() == 1 {
                vec![None]
            } else {
                binaries += usable.len();
                let zs: Vec<_> = usable
                    .iter()
                    .map(|(r, _)| match chosen {
                        Some(c) => {
                            let v = if c == *r { 0.0 } else { 1.0 };
                            Some(pb.add_column(0.0, v..=v))
                        }
                        None => Some(pb.add_integer_column(0.0, 0..=1)),
                    })
                    .collect();
                let terms: Vec<_> = zs.iter().map(|z| (z.expect("binary"), 1.0)).collect();
                pb.add_row(..=(usable.len() - 1) as f64, terms);
                zs
            };
            // An elastic guide softens the side it keeps (the only one whose
            // binary is 0) with a penalised slack.
            let elastic_side = chosen.filter(|_| guide.is_some_and(|g| g.elastic));
            for ((r, s), z) in usable.iter().zip(&zs) {
                for &w in ends {
                    let (lo, _) = s.range(&boxes[w]);
                    if lo - d_upper >= s.bound {
                        continue; // this endpoint satisfies the side anywhere in its box
                    }
                    let col = c.p[w][s.axis];
                    let mut terms = vec![(col, s.sign), (c.d_safe, -1.0)];
                    if elastic_side == Some(*r) {
                        terms.push((pb.add_column(ELASTIC_WEIGHT, 0.0..), 1.0));
                        binaries += 1;
                    }
                    // sign·p − d + M z ≥ bound, with M so that z = 1 relaxes
                    // it for every point of the box.
                    if let Some(z) = z {
                        terms.push((*z, s.bound + d_upper - lo));
                    }
                    pb.add_row(s.bound.., terms);
                }
            }
        }
    }
    Ok(binaries)
}

/// Convenience used by tests and the bench: load and solve.
pub fn solve_file(
    path: &Path,
    options: &MilpOptions,
) -> Result<(LeaderTrajectory, MilpReport), String> {
    let scenario = Scenario::load(path).map_err(|e| e.to_string())?;
    solve(&scenario, options).map_err(|e| e.to_string())
}
