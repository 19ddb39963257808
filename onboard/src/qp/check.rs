//! Objective and constraint violations of a candidate trajectory, computed
//! straight from the [`QpInput`] in Cartesian terms — independently of the
//! conic rows the solvers use — so tests can judge any solver's answer.

use super::problem::{wide, QpInput};
use crate::MAX_WAYPOINTS;

/// A candidate: waypoints P_0..P_{N−1} and slacks indexed as in
/// [`Solution`](super::Solution).
#[derive(Debug, Clone, Copy)]
pub struct Candidate<'a> {
    /// P_w (m).
    pub waypoints: &'a [[f64; 2]; MAX_WAYPOINTS],
    /// δ_w, w = 1..N−1.
    pub speed_slack: &'a [f64; MAX_WAYPOINTS],
    /// ε_w, w = 1..N−2.
    pub accel_slack: &'a [f64; MAX_WAYPOINTS],
}

/// Largest violation of each constraint family, in the constraint's units
/// (0 when satisfied).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Violations {
    /// ‖P_0 − start‖ (m).
    pub start: f64,
    /// |n·(P − L)| − d (m).
    pub lateral: f64,
    /// c − u·P (m).
    pub half_plane: f64,
    /// ‖(ΔP, Δz)‖/t_s − δ·v_max (m/s).
    pub speed: f64,
    /// ‖(Δ²P, Δ²z)‖/t_s² − ε·a_max (m/s²).
    pub accel: f64,
    /// 1 − δ, 1 − ε.
    pub slack_bound: f64,
}

impl Violations {
    /// The largest of all.
    pub fn max(&self) -> f64 {
        self.start
            .max(self.lateral)
            .max(self.half_plane)
            .max(self.speed)
            .max(self.accel)
            .max(self.slack_bound)
    }
}

/// The paper's objective at a candidate.
pub fn objective(inp: &QpInput, c: Candidate<'_>) -> f64 {
    let n = inp.n_waypoints;
    let w = &inp.weights;
    let p = c.waypoints;
    let mut j = 0.0;
    for i in 0..n {
        let t = wide(inp.target[i]);
        let (dx, dy) = (p[i][0] - t[0], p[i][1] - t[1]);
        j += w.track * (dx * dx + dy * dy);
    }
    for i in 1..n - 1 {
        let ax = p[i + 1][0] - 2.0 * p[i][0] + p[i - 1][0];
        let ay = p[i + 1][1] - 2.0 * p[i][1] + p[i - 1][1];
        j += w.smooth * (ax * ax + ay * ay);
        j += w.accel_slack * c.accel_slack[i];
    }
    for i in 1..n {
        j += w.speed_slack * c.speed_slack[i];
    }
    j
}

fn norm3(a: f64, b: f64, c: f64) -> f64 {
    libm::sqrt(a * a + b * b + c * c)
}

/// Violations of every constraint at a candidate.
pub fn violations(inp: &QpInput, c: Candidate<'_>) -> Violations {
    let n = inp.n_waypoints;
    let p = c.waypoints;
    let z = &inp.altitude;
    let mut v = Violations {
        start: libm::sqrt(
            (p[0][0] - inp.start[0]) * (p[0][0] - inp.start[0])
                + (p[0][1] - inp.start[1]) * (p[0][1] - inp.start[1]),
        ),
        ..Violations::default()
    };
    for i in 1..n {
        let l = &inp.lateral[i];
        let (normal, point) = (wide(l.normal), wide(l.point));
        let off = normal[0] * (p[i][0] - point[0]) + normal[1] * (p[i][1] - point[1]);
        v.lateral = v.lateral.max(off.abs() - f64::from(l.half_width));
        let speed = norm3(
            p[i][0] - p[i - 1][0],
            p[i][1] - p[i - 1][1],
            z[i] - z[i - 1],
        ) / inp.dt;
        v.speed = v.speed.max(speed - c.speed_slack[i] * inp.v_max);
        v.slack_bound = v.slack_bound.max(1.0 - c.speed_slack[i]);
    }
    for i in 1..n - 1 {
        let acc = norm3(
            p[i + 1][0] - 2.0 * p[i][0] + p[i - 1][0],
            p[i + 1][1] - 2.0 * p[i][1] + p[i - 1][1],
            z[i + 1] - 2.0 * z[i] + z[i - 1],
        ) / (inp.dt * inp.dt);
        v.accel = v.accel.max(acc - c.accel_slack[i] * inp.a_max);
        v.slack_bound = v.slack_bound.max(1.0 - c.accel_slack[i]);
    }
    for h in &inp.half_planes[..inp.n_half_planes] {
        let i = usize::from(h.waypoint);
        let u = wide(h.normal);
        let gap = f64::from(h.offset) - (u[0] * p[i][0] + u[1] * p[i][1]);
        v.half_plane = v.half_plane.max(gap);
    }
    v.lateral = v.lateral.max(0.0);
    v.half_plane = v.half_plane.max(0.0);
    v.speed = v.speed.max(0.0);
    v.accel = v.accel.max(0.0);
    v.slack_bound = v.slack_bound.max(0.0);
    v
}
