//! `plan.json`: the ground plan as written to disk (documented field by field
//! in `docs/plan-format.md`).

use serde::Serialize;

use crate::milp::{LeaderTrajectory, MilpReport};
use crate::verify::Verified;

/// The whole file.
#[derive(Debug, Clone, Serialize)]
pub struct PlanFile {
    /// Format version of this file.
    pub format_version: u32,
    /// Scenario name.
    pub scenario: String,
    /// "improved" or "basic".
    pub formulation: &'static str,
    /// Time step t_s, s.
    pub dt: f64,
    /// The virtual leader.
    pub leader: LeaderOut,
    /// Margin from every inflated obstacle, m.
    pub d_safe: f64,
    /// d_i per waypoint, m.
    pub corridor_radius: Vec<f64>,
    /// Solver figures.
    pub milp: MilpOut,
    /// Independent verification figures.
    pub verification: VerificationOut,
    /// Formation search and schedule, when run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub formation: Option<serde_json::Value>,
    /// Genetic search figures, when run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ga: Option<serde_json::Value>,
    /// The formation stage's method and wall-clock time, when run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub formation_search: Option<serde_json::Value>,
}

/// `leader`.
#[derive(Debug, Clone, Serialize)]
pub struct LeaderOut {
    /// Waypoint times, s.
    pub t: Vec<f64>,
    /// Positions, [x, y, z] ENU m.
    pub p: Vec<[f64; 3]>,
    /// Velocities, m/s.
    pub v: Vec<[f64; 3]>,
    /// Accelerations per interval, m/s² (one fewer than waypoints).
    pub a: Vec<[f64; 3]>,
    /// 1-based arrival waypoint.
    pub arrival_step: usize,
    /// Arrival time, s.
    pub arrival_time_s: f64,
}

/// `milp`.
#[derive(Debug, Clone, Serialize)]
pub struct MilpOut {
    /// "optimal", "time_limit", "work_limit" or "windows_optimal".
    pub status: &'static str,
    /// Objective value.
    pub objective: f64,
    /// Relative MIP gap.
    pub mip_gap: f64,
    /// HiGHS run time, s.
    pub solve_s: f64,
    /// Model build time, s.
    pub build_s: f64,
    /// Binary variables in the model.
    pub binaries: usize,
    /// Binaries of the textbook formulation, for comparison.
    pub textbook_binaries: usize,
    /// Branch-and-bound nodes.
    pub nodes: i64,
    /// Columns.
    pub cols: usize,
    /// Rows.
    pub rows: usize,
    /// How segments were kept clear: "step_margin" or "shared_sides".
    pub segment_guard: &'static str,
    /// "cells", "passes", "sides" or "passes+sides" (docs/plan-format.md).
    pub obstacle_form: &'static str,
    /// Upper bound on d_safe in the model, m.
    pub d_safe_upper: f64,
    /// Slices of d_safe's range probed before the search for that bound
    /// (docs/method.md, item 5f).
    pub d_safe_slices: usize,
    /// Arrival steps left in the model.
    pub arrival_steps: usize,
    /// Windows of the long-horizon decomposition; 1 for the monolithic model.
    pub windows: usize,
}

/// `verification`.
#[derive(Debug, Clone, Serialize)]
pub struct VerificationOut {
    /// Largest waypoint speed, m/s.
    pub max_speed: f64,
    /// Largest interval acceleration, m/s².
    pub max_accel: f64,
    /// Smallest waypoint distance to an inflated obstacle, m.
    pub min_waypoint_clearance: f64,
    /// Smallest segment distance to an inflated obstacle, m.
    pub min_segment_clearance: f64,
}

impl PlanFile {
    /// Assembles the file from the solve's results.
    pub fn new(
        scenario: &str,
        basic: bool,
        leader: &LeaderTrajectory,
        report: &MilpReport,
        verified: &Verified,
        corridor_radius: Vec<f64>,
    ) -> PlanFile {
        PlanFile {
            format_version: 1,
            scenario: scenario.to_string(),
            formulation: if basic { "basic" } else { "improved" },
            dt: leader.dt,
            leader: LeaderOut {
                t: leader.times(),
                p: leader.p.clone(),
                v: leader.v.clone(),
                a: leader.accelerations(),
                arrival_step: leader.arrival_step,
                arrival_time_s: leader.arrival_time_s(),
            },
            d_safe: leader.d_safe,
            corridor_radius,
            milp: MilpOut {
                status: report.status.as_str(),
                objective: report.objective,
                mip_gap: report.mip_gap,
                solve_s: report.solve_s,
                build_s: report.build_s,
                binaries: report.binaries,
                textbook_binaries: report.textbook_binaries,
                nodes: report.nodes,
                cols: report.cols,
                rows: report.rows,
                segment_guard: report.guard.as_str(),
                obstacle_form: report.obstacle_form,
                d_safe_upper: report.d_safe_upper,
                d_safe_slices: report.d_safe_slices,
                arrival_steps: report.arrival_steps,
                windows: report.windows,
            },
            verification: VerificationOut {
                max_speed: verified.max_speed,
                max_accel: verified.max_accel,
                min_waypoint_clearance: verified.min_waypoint_clearance,
                min_segment_clearance: verified.min_segment_clearance,
            },
            formation: None,
            ga: None,
            formation_search: None,
        }
    }
}
