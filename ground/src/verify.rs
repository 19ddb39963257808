//! Independent check of a leader trajectory against the scenario.
//!
//! Nothing here uses the MILP's formulation (facets, reach boxes, big-M): the
//! limits are checked in Euclidean norm, the kinematics by re-evaluating the
//! trapezoidal rule, and the clearance with exact point- and
//! segment-to-rectangle distances.

use std::fmt;

use crate::milp::LeaderTrajectory;
use crate::scenario::Scenario;

/// Tolerance on positions and velocities that must match exactly (start,
/// goal, kinematics): numerical noise of the solve, far below a millimetre.
const STATE_TOL: f64 = 1e-6;
/// Tolerance on clearance: the solver's feasibility tolerance.
const CLEARANCE_TOL: f64 = 1e-6;
/// Relative tolerance on the speed and acceleration limits: the rounding of
/// this check's own arithmetic, nothing more. The model keeps its limit rows
/// a margin of at least 1e-5 of the limit inside the ball
/// (`milp::limit_margin`), so an optimal solve passes with room to spare.
pub const LIMIT_TOL_REL: f64 = 1e-9;
/// Tolerance on the goal state at the arrival waypoint, m and m/s: the
/// solver's tolerance, plus (for velocity) the margin by which a goal
/// velocity at the limit is pulled inside the polytope (2·m·v_max).
pub const GOAL_TOL: f64 = 1e-4;

/// What a check measured, for the summary and plan.json.
#[derive(Debug, Clone, PartialEq)]
pub struct Verified {
    /// Largest speed of any waypoint, m/s.
    pub max_speed: f64,
    /// Largest acceleration of any interval, m/s².
    pub max_accel: f64,
    /// Smallest distance of any waypoint to an inflated obstacle, m.
    pub min_waypoint_clearance: f64,
    /// Smallest distance of any segment to an inflated obstacle, m.
    pub min_segment_clearance: f64,
}

/// The first check that failed.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyError(pub String);

impl fmt::Display for VerifyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "trajectory rejected: {}", self.0)
    }
}

impl std::error::Error for VerifyError {}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]])
}

/// Checks `leader` against `scenario`; `d_safe` is the margin it claims.
pub fn verify(scenario: &Scenario, leader: &LeaderTrajectory) -> Result<Verified, VerifyError> {
    let n = scenario.horizon.steps;
    let dt = scenario.horizon.dt;
    let fail = |m: String| Err(VerifyError(m));
    if leader.p.len() != n || leader.v.len() != n {
        return fail(format!(
            "{} positions and {} velocities for {n} waypoints",
            leader.p.len(),
            leader.v.len()
        ));
    }
    if let Some(i) = leader
        .p
        .iter()
        .chain(&leader.v)
        .position(|x| !x.iter().all(|c| c.is_finite()))
    {
        return fail(format!("non-finite state at entry {i}"));
    }
    if dist(leader.p[0], scenario.leader.start) > STATE_TOL
        || dist(leader.v[0], scenario.leader.start_velocity) > STATE_TOL
    {
        return fail(format!(
            "waypoint 1 is {:?} / {:?}, not the start state",
            leader.p[0], leader.v[0]
        ));
    }
    let j = leader.arrival_step;
    let window_start = n + 1 - scenario.horizon.arrival_window;
    if j < 1 || j > n {
        return fail(format!("arrival step {j} outside 1..={n}"));
    }
    if j < window_start && j != n {
        return fail(format!(
            "arrival step {j} before the arrival window {window_start}..={n}"
        ));
    }
    let (pg, vg) = (leader.p[j - 1], leader.v[j - 1]);
    let v_goal_tol = GOAL_TOL.max(1e-4 * scenario.limits.v_max);
    if dist(pg, scenario.leader.goal) > GOAL_TOL
        || dist(vg, scenario.leader.goal_velocity) > v_goal_tol
    {
        return fail(format!(
            "at the arrival waypoint {j} the state is {pg:?} / {vg:?}, not the goal (tolerance \
             {GOAL_TOL} m, {v_goal_tol} m/s)"
        ));
    }
    for i in 1..n {
        for a in 0..3 {
            let expect = leader.p[i - 1][a] + (leader.v[i - 1][a] + leader.v[i][a]) * dt / 2.0;
            if (leader.p[i][a] - expect).abs() > STATE_TOL {
                return fail(format!(
                    "kinematics broken between waypoints {i} and {}: axis {a} is {} not {expect}",
                    i + 1,
                    leader.p[i][a]
                ));
            }
        }
    }
    let v_max = scenario.limits.v_max;
    let a_max = scenario.limits.a_max;
    let mut max_speed: f64 = 0.0;
    for (i, v) in leader.v.iter().enumerate() {
        let s = norm(*v);
        max_speed = max_speed.max(s);
        if s > v_max * (1.0 + LIMIT_TOL_REL) {
            return fail(format!(
                "speed {s:.9} m/s at waypoint {} exceeds v_max = {v_max} (tolerance \
                 {LIMIT_TOL_REL:e} relative)",
                i + 1
            ));
        }
    }
    let mut max_accel: f64 = 0.0;
    for i in 0..n - 1 {
        let a = norm([0, 1, 2].map(|k| (leader.v[i + 1][k] - leader.v[i][k]) / dt));
        max_accel = max_accel.max(a);
        if a > a_max * (1.0 + LIMIT_TOL_REL) {
            return fail(format!(
                "acceleration {a:.9} m/s² between waypoints {} and {} exceeds a_max = {a_max} \
                 (tolerance {LIMIT_TOL_REL:e} relative)",
                i + 1,
                i + 2
            ));
        }
    }
    let obstacles = scenario.inflated_obstacles();
    let mut min_wp = f64::INFINITY;
    let mut min_seg = f64::INFINITY;
    for (k, o) in obstacles.iter().enumerate() {
        for i in 0..n {
            let q = [leader.p[i][0], leader.p[i][1]];
            let d = o.distance(q);
            min_wp = min_wp.min(d);
            if d < leader.d_safe - CLEARANCE_TOL {
                return fail(format!(
                    "waypoint {} is {d:.4} m from inflated obstacles[{k}], less than d_safe = {:.4}",
                    i + 1,
                    leader.d_safe
                ));
            }
            if i + 1 < n {
                let b = [leader.p[i + 1][0], leader.p[i + 1][1]];
                let ds = o.segment_distance(q, b);
                min_seg = min_seg.min(ds);
                if o.grown(-CLEARANCE_TOL).segment_intersects(q, b) {
                    return fail(format!(
                        "segment from waypoint {} to {} crosses inflated obstacles[{k}]",
                        i + 1,
                        i + 2
                    ));
                }
            }
        }
    }
    Ok(Verified {
        max_speed,
        max_accel,
        min_waypoint_clearance: min_wp,
        min_segment_clearance: min_seg,
    })
}
