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
    /// Solver figures: the report itself (its serialised form is the
    /// `milp` object of docs/plan-format.md).
    pub milp: MilpReport,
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
    /// The tracking budget asked for and kept, per waypoint, when the
    /// formation was planned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust: Option<crate::budget::Budget>,
    /// The least d_safe the formation asked the MILP for, and how often it
    /// rose (`ground plan`'s improved formulation only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub formation_margin: Option<crate::margin::FormationMargin>,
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
            milp: report.clone(),
            verification: VerificationOut {
                max_speed: verified.max_speed,
                max_accel: verified.max_accel,
                min_waypoint_clearance: verified.min_waypoint_clearance,
                min_segment_clearance: verified.min_segment_clearance,
            },
            formation: None,
            ga: None,
            formation_search: None,
            robust: None,
            formation_margin: None,
        }
    }
}
