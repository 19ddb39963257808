//! The formation at the narrowest point and the formation schedule.
//!
//! Given the MILP's leader trajectory, its safe corridor and the formation's
//! slots S_k = [h, l] (Frenet frame: h lateral, positive to the left of
//! travel; l behind the leader), this module
//! 1. searches the configuration G_k,min that fits the narrowest lateral
//!    room ±d_safe within l_max while changing the shape least
//!    ([`ga::search`], a seeded genetic search), and checks it independently
//!    ([`check::check_configuration`]);
//! 2. schedules every drone's slot G_k,i at every waypoint along the
//!    transformation segments E_k = S_k→G_k,min ([`schedule::schedule`]);
//! 3. maps the schedule to Cartesian targets Ψ(G_k,i) with the shared no_std
//!    Frenet map of `onboard` ([`onboard::frenet`]).
//!
//! [`plan`] runs all three. [`svg::hl_plane_svg`] draws the (h, l) picture
//! and [`bench::ga_table`] measures the search against exact references.

pub mod bench;
pub mod check;
pub mod exhaustive;
mod fitness;
pub mod ga;
pub mod params;
pub mod problem;
mod rng;
pub mod schedule;
pub mod svg;
#[cfg(test)]
mod tests;

use std::fmt;

use onboard::frenet::{FrenetError, FrenetMap, Leader, LeaderError};
use serde::Serialize;

pub use ga::{GaOutcome, SearchError, StopReason};
pub use params::{GaParams, InvalidParam};
pub use problem::{Problem, ProblemError};
pub use schedule::ScheduleError;

/// Everything the formation stage needs from the scenario and the MILP.
#[derive(Debug, Clone, Copy)]
pub struct FormationInput<'a> {
    /// Leader waypoint positions p_i (m), at t_i = i·dt.
    pub leader_p: &'a [[f64; 3]],
    /// Leader waypoint velocities v_i (m/s).
    pub leader_v: &'a [[f64; 3]],
    /// Time step (s).
    pub dt: f64,
    /// Arrival waypoint, 1-based as in plan.json (`leader.arrival_step`).
    pub arrival_step: usize,
    /// The MILP's d_safe (m).
    pub d_safe: f64,
    /// Corridor radius d_i per waypoint (m).
    pub corridor_radius: &'a [f64],
    /// S_k = [h, l] (m).
    pub slots: &'a [[f64; 2]],
    /// c_d (m), centre to centre.
    pub min_separation: f64,
    /// r_u (m).
    pub radius: f64,
    /// l_max (m).
    pub max_longitudinal: f64,
    /// Reference speed of the Frenet map (m/s); `None` = the leader's mean
    /// speed up to arrival ([`Leader::mean_speed`]).
    pub v_ref: Option<f64>,
    /// Extra whole steps on each side of a waypoint's corridor window;
    /// [`schedule::DEFAULT_MARGIN_STEPS`] unless there is a reason.
    pub margin_steps: usize,
}

/// The search's summary for plan.json's `ga` object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GaSummary {
    /// Wall-clock time of search and check (s). Not reproducible; the rest is.
    pub solve_s: f64,
    /// Generations run.
    pub generations: usize,
    /// Final fitness F.
    pub fitness: f64,
    /// Σ_k ‖G_k,min − S_k‖ (m).
    pub shape_cost: f64,
    /// Fitness evaluations.
    pub evaluations: u64,
    /// Why the search stopped.
    pub stop: StopReason,
}

/// The formation stage's result (serialises as plan.json's `formation`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FormationPlan {
    /// S_k = [h, l] (m).
    pub slots: Vec<[f64; 2]>,
    /// G_k,min = [h, l] (m).
    pub narrowest: Vec<[f64; 2]>,
    /// G_k,i: `[waypoint][drone]` → [h, l] (m).
    pub waypoint_slots: Vec<Vec<[f64; 2]>>,
    /// λ(E_k, E_k') (m): K × K, symmetric, 0 on the diagonal.
    pub segment_min_distance: Vec<Vec<f64>>,
    /// d_i,safe per waypoint (m).
    pub d_i_safe: Vec<f64>,
    /// Ψ(G_k,i) at t_i: `[waypoint][drone]` → [x, y, z] (m).
    pub positions: Vec<Vec<[f64; 3]>>,
    /// The Frenet map's reference speed (m/s).
    pub v_ref: f64,
    /// The lateral limit the search used: min(d_safe, smallest corridor radius) (m).
    pub lateral_limit: f64,
    /// The segment separation threshold max(c_d, 2·r_u) (m).
    pub separation_threshold: f64,
    /// l_max (m).
    pub max_longitudinal: f64,
    /// The search's figures (plan.json's `ga`).
    #[serde(skip)]
    pub ga: GaSummary,
}

/// Why the formation stage failed.
#[derive(Debug, Clone, PartialEq)]
pub enum FormationError {
    /// A `[ga]` setting is out of range.
    Params(InvalidParam),
    /// The leader waypoints are unusable.
    Leader(LeaderError),
    /// `arrival_step` is not a waypoint after the first.
    ArrivalStep {
        /// The value given (1-based).
        step: usize,
        /// Number of waypoints.
        waypoints: usize,
    },
    /// The reference speed is unusable (the leader does not move before
    /// arrival, or an explicit v_ref is not > 0).
    ReferenceSpeed(FrenetError),
    /// No corridor radius, or a non-positive lateral limit.
    LateralLimit {
        /// min(d_safe, smallest corridor radius) (m).
        value: f64,
    },
    /// The search problem is ill-posed (including: too many drones).
    Problem(ProblemError),
    /// The search found no safe configuration.
    Search(SearchError),
    /// The schedule failed.
    Schedule(ScheduleError),
}

impl fmt::Display for FormationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Params(e) => e.fmt(f),
            Self::Leader(e) => e.fmt(f),
            Self::ArrivalStep { step, waypoints } => write!(
                f,
                "arrival step {step} is not within 2..={waypoints} (1-based waypoints)"
            ),
            Self::ReferenceSpeed(e) => write!(
                f,
                "{e} (the leader must move before arrival, or set v_ref explicitly)"
            ),
            Self::LateralLimit { value } => write!(
                f,
                "the lateral room at the narrowest point, min(d_safe, corridor radius) = \
                 {value} m, must be > 0"
            ),
            Self::Problem(e) => e.fmt(f),
            Self::Search(e) => e.fmt(f),
            Self::Schedule(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for FormationError {}

impl From<ProblemError> for FormationError {
    fn from(e: ProblemError) -> Self {
        Self::Problem(e)
    }
}

impl From<SearchError> for FormationError {
    fn from(e: SearchError) -> Self {
        match e {
            SearchError::Params(p) => Self::Params(p),
            other => Self::Search(other),
        }
    }
}

impl From<ScheduleError> for FormationError {
    fn from(e: ScheduleError) -> Self {
        Self::Schedule(e)
    }
}

/// Runs search, check, schedule and Cartesian mapping.
pub fn plan(
    input: &FormationInput<'_>,
    params: &GaParams,
) -> Result<FormationPlan, FormationError> {
    params.validate().map_err(FormationError::Params)?;
    let leader =
        Leader::new(input.leader_p, input.leader_v, input.dt).map_err(FormationError::Leader)?;
    let waypoints = leader.waypoint_count();
    if input.arrival_step < 2 || input.arrival_step > waypoints {
        return Err(FormationError::ArrivalStep {
            step: input.arrival_step,
            waypoints,
        });
    }
    let v_ref = match input.v_ref {
        Some(v) => v,
        None => leader.mean_speed(input.arrival_step - 1).unwrap_or(0.0),
    };
    let map = FrenetMap::new(leader, v_ref).map_err(FormationError::ReferenceSpeed)?;
    let lateral_limit = input
        .corridor_radius
        .iter()
        .copied()
        .fold(input.d_safe, f64::min);
    if input.corridor_radius.is_empty() || lateral_limit.is_nan() || lateral_limit <= 0.0 {
        return Err(FormationError::LateralLimit {
            value: lateral_limit,
        });
    }
    let problem = Problem::new(
        input.slots.to_vec(),
        lateral_limit,
        input.max_longitudinal,
        input.min_separation,
        input.radius,
    )?;
    let outcome = ga::search(&problem, params)?;
    let sched = schedule::schedule(
        &map,
        input.corridor_radius,
        problem.slots(),
        &outcome.narrowest,
        input.margin_steps,
    )?;
    let positions = schedule::cartesian_slots(&map, &sched.waypoint_slots);
    Ok(FormationPlan {
        slots: problem.slots().to_vec(),
        narrowest: outcome.narrowest,
        waypoint_slots: sched.waypoint_slots,
        segment_min_distance: outcome.report.segment_distance,
        d_i_safe: sched.d_i_safe,
        positions,
        v_ref,
        lateral_limit,
        separation_threshold: problem.threshold(),
        max_longitudinal: problem.l_max(),
        ga: GaSummary {
            solve_s: outcome.solve_s,
            generations: outcome.generations,
            fitness: outcome.fitness,
            shape_cost: outcome.shape_cost,
            evaluations: outcome.evaluations,
            stop: outcome.stop,
        },
    })
}

impl FormationPlan {
    /// A few lines for the terminal: the G_k,min table and the search's
    /// time and fitness.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "formation: {} drones, lateral limit ±{:.3} m, l_max {:.3} m, separation {:.3} m, v_ref {:.3} m/s\n",
            self.slots.len(),
            self.lateral_limit,
            self.max_longitudinal,
            self.separation_threshold,
            self.v_ref
        );
        s.push_str("  drone   S_k h    S_k l  G_k,min h  G_k,min l   moved\n");
        for (k, (a, g)) in self.slots.iter().zip(&self.narrowest).enumerate() {
            let moved = onboard::geometry::distance_2d(*a, *g);
            s.push_str(&format!(
                "  {k:>5} {:>8.3} {:>8.3} {:>10.3} {:>10.3} {:>7.3}\n",
                a[0], a[1], g[0], g[1], moved
            ));
        }
        s.push_str(&format!(
            "  GA: {} generations, {} evaluations, {:.2} ms ({}), fitness {:.4}, shape change {:.4} m\n",
            self.ga.generations,
            self.ga.evaluations,
            self.ga.solve_s * 1e3,
            self.ga.stop,
            self.ga.fitness,
            self.ga.shape_cost
        ));
        s
    }
}
