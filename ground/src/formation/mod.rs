//! The formation at the narrowest point and the formation schedule.
//!
//! Given the MILP's leader trajectory, its safe corridor and the formation's
//! slots S_k = [h, l] (Frenet frame: h lateral, positive to the left of
//! travel; l behind the leader), this module
//! 1. chooses the configuration G_k,min that fits the narrowest lateral
//!    room ±d_safe within l_max: by default targets on a lattice and an
//!    optimal assignment of drones to them ([`capt::search`], the drones
//!    then move in step), or the paper's seeded genetic search
//!    ([`ga::search`], checked by [`check::check_configuration`]), which is
//!    also the fallback when the assignment's conditions fail;
//! 2. schedules every drone's slot G_k,i at every waypoint along the
//!    transformation segments E_k = S_k→G_k,min with one progress per
//!    waypoint shared by all drones ([`schedule::schedule`]);
//! 3. maps the schedule to Cartesian targets Ψ(G_k,i) with the shared no_std
//!    Frenet map of `onboard` ([`onboard::frenet`]) and checks every pair of
//!    them, at and between waypoints, independently ([`separation::check`]).
//!
//! [`plan`] runs all three. [`svg::hl_plane_svg`] draws the (h, l) picture,
//! [`bench::ga_table`] measures the GA against exact references and
//! [`bench_formation::table`] times the whole stage for 8 to 64 drones.

pub mod assignment;
pub mod bench;
pub mod bench_formation;
pub mod capt;
pub mod check;
pub mod exhaustive;
mod fitness;
pub mod ga;
pub mod params;
pub mod problem;
pub mod schedule;
pub mod separation;
pub mod svg;
#[cfg(test)]
mod tests;

use std::fmt;

use onboard::frenet::{FrenetError, FrenetMap, Leader, LeaderError};
use onboard::geometry::segment_segment_distance_2d;
use serde::{Deserialize, Serialize};

pub use capt::{ConditionError, Conditions, Layout, Transition};
pub use separation::{Closest, SeparationError};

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
    /// v_max (m/s): bounds how fast the schedule changes the formation
    /// (`onboard::geometry::progress_step_limit`); infinite for no bound.
    pub v_max: f64,
    /// Reference speed of the Frenet map (m/s); `None` = the leader's mean
    /// speed up to arrival ([`Leader::mean_speed`]).
    pub v_ref: Option<f64>,
    /// Extra whole steps on each side of a waypoint's corridor window;
    /// [`schedule::DEFAULT_MARGIN_STEPS`] unless there is a reason.
    pub margin_steps: usize,
    /// How G_k,min is chosen.
    pub method: Method,
}

/// How the formation at the narrowest point is chosen (`[formation] method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Lattice targets and an optimal assignment; the GA when the
    /// guarantee's conditions fail ([`capt`]).
    #[default]
    Assignment,
    /// The paper's genetic search alone ([`ga`]).
    Ga,
}

impl Method {
    /// The name used in scenario files and plan.json.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Assignment => "assignment",
            Self::Ga => "ga",
        }
    }
}

/// `[formation]` in a scenario file.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FormationSettings {
    /// `"assignment"` (default) or `"ga"`.
    pub method: Method,
}

/// The assignment search's summary for plan.json's `formation.assignment`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AssignmentSummary {
    /// The targets' layout.
    pub layout: Layout,
    /// The guarantee's conditions.
    pub conditions: Conditions,
    /// q, the least ratio of Cartesian to Frenet distance along the track
    /// (the leader's slowest speed over v_ref); the search works in (h, q·l).
    pub along_scale: f64,
    /// Exact least distance of any pair moving in step in (h, l) (m).
    pub min_transition_distance: Option<f64>,
    /// Target sets whose assignment was solved.
    pub candidates: usize,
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
    /// How G_k,min was chosen in the end ("assignment" or "ga").
    pub method: Method,
    /// The objective that chose G_k,min: "sum_squared_distance"
    /// (Σ‖G_k,min − S_k‖², the assignment) or "ga_fitness" (the paper's
    /// fitness, −λ_d Σ‖G_k,min − S_k‖ less the safety penalty).
    pub objective: &'static str,
    /// Σ_k ‖G_k,min − S_k‖² (m²).
    pub sum_squared_change: f64,
    /// Σ_k ‖G_k,min − S_k‖ (m).
    pub total_change: f64,
    /// σ_i per waypoint: the progress along E_k shared by every drone.
    pub progress: Vec<f64>,
    /// The closest approach of two scheduled targets (`positions`) at or
    /// between waypoints, from the independent check; `None` for one drone.
    pub min_target_distance: Option<Closest>,
    /// The assignment's figures, when it chose G_k,min.
    pub assignment: Option<AssignmentSummary>,
    /// Why the assignment was not used, when the GA ran in its place.
    pub fallback: Option<String>,
    /// Wall-clock time of search, schedule and checks (s); not serialised
    /// here, so that the rest is reproducible to the byte.
    #[serde(skip)]
    pub solve_s: f64,
    /// The GA's figures (plan.json's `ga`), when it ran.
    #[serde(skip)]
    pub ga: Option<GaSummary>,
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
    /// The scheduled targets come closer than c_d (the method's result, and
    /// no fallback left).
    Separation(SeparationError),
    /// The assignment's conditions failed and the GA found nothing either.
    NoFormation {
        /// Why the assignment could not be used.
        assignment: String,
        /// Why the GA failed.
        ga: String,
    },
}

impl FormationError {
    /// True when the corridor and the formation simply do not fit together
    /// (no formation exists or none was found), rather than a bad input.
    pub fn is_infeasible(&self) -> bool {
        matches!(
            self,
            Self::Problem(ProblemError::TooManyDrones { .. })
                | Self::Search(_)
                | Self::Separation(SeparationError::TooClose { .. })
                | Self::NoFormation { .. }
        )
    }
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
                "the lateral room at the narrowest point, min(d_safe, corridor radius) \
                 less drones.lateral_margin, is {value:.3} m and must be > 0: the leader's \
                 path passes too close to an obstacle for any formation (widen the gaps, \
                 or lower drones.lateral_margin)"
            ),
            Self::Problem(e) => e.fmt(f),
            Self::Search(e) => e.fmt(f),
            Self::Schedule(e) => e.fmt(f),
            Self::Separation(e) => e.fmt(f),
            Self::NoFormation { assignment, ga } => write!(
                f,
                "no safe formation: the assignment's guarantee does not apply ({assignment}), \
                 and the GA failed: {ga}"
            ),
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
    let stage = Stage {
        map: &map,
        input,
        problem: &problem,
        lateral_limit,
    };
    let mut fallback = None;
    if input.method == Method::Assignment {
        // The least ratio of Cartesian to Frenet distance along the track
        // shapes the design; the plain (h, l) design is the second try.
        let h_max = problem
            .slots()
            .iter()
            .map(|s| s[0].abs())
            .fold(0.0, f64::max);
        let along_scale = capt::along_scale(input.leader_v, input.dt, map.v_ref(), h_max);
        for q in [along_scale, 1.0] {
            let tried = capt::search(&problem, q)
                .map_err(|e| e.to_string())
                .and_then(|t| {
                    stage
                        .finish(Found::Assignment(t))
                        .map_err(|e| e.to_string())
                });
            match tried {
                Ok(plan) => return Ok(plan),
                Err(why) => {
                    let why = format!("with along-track scale {q:.3}: {why}");
                    fallback = Some(match fallback {
                        Some(before) => format!("{before}; {why}"),
                        None => why,
                    });
                }
            }
            if along_scale >= 1.0 {
                break;
            }
        }
    }
    let failed = |e: FormationError| match &fallback {
        Some(why) => FormationError::NoFormation {
            assignment: why.clone(),
            ga: e.to_string(),
        },
        None => e,
    };
    let outcome = ga::search(&problem, params).map_err(|e| failed(e.into()))?;
    let mut plan = stage.finish(Found::Ga(outcome)).map_err(failed)?;
    plan.fallback = fallback;
    Ok(plan)
}

/// The configuration a method found.
enum Found {
    Assignment(Transition),
    Ga(GaOutcome),
}

/// What schedule and checks need besides the configuration.
struct Stage<'m, 'a> {
    map: &'m FrenetMap<'a>,
    input: &'m FormationInput<'a>,
    problem: &'m Problem,
    lateral_limit: f64,
}

impl Stage<'_, '_> {
    /// Schedule, Cartesian targets and the independent separation check.
    fn finish(&self, found: Found) -> Result<FormationPlan, FormationError> {
        let started = std::time::Instant::now();
        let slots = self.problem.slots();
        let (narrowest, search_s) = match &found {
            Found::Assignment(t) => (t.narrowest.clone(), t.solve_s),
            Found::Ga(o) => (o.narrowest.clone(), o.solve_s),
        };
        let sched = schedule::schedule(
            self.map,
            self.input.corridor_radius,
            slots,
            &narrowest,
            self.input.margin_steps,
            self.input.v_max,
        )?;
        let positions = schedule::cartesian_slots(self.map, &sched.waypoint_slots);
        let closest = separation::check(&positions, self.input.min_separation)
            .map_err(FormationError::Separation)?;
        let (method, objective, assignment, ga) = match found {
            Found::Assignment(t) => (
                Method::Assignment,
                "sum_squared_distance",
                Some(AssignmentSummary {
                    layout: t.layout,
                    conditions: t.conditions,
                    along_scale: t.along_scale,
                    min_transition_distance: t.min_transition_distance,
                    candidates: t.candidates,
                }),
                None,
            ),
            Found::Ga(o) => (
                Method::Ga,
                "ga_fitness",
                None,
                Some(GaSummary {
                    solve_s: o.solve_s,
                    generations: o.generations,
                    fitness: o.fitness,
                    shape_cost: o.shape_cost,
                    evaluations: o.evaluations,
                    stop: o.stop,
                }),
            ),
        };
        let k = slots.len();
        let mut segment_min_distance = vec![vec![0.0; k]; k];
        for a in 0..k {
            for b in a + 1..k {
                let d = segment_segment_distance_2d(slots[a], narrowest[a], slots[b], narrowest[b]);
                segment_min_distance[a][b] = d;
                segment_min_distance[b][a] = d;
            }
        }
        let change = |g: &[f64; 2], s: &[f64; 2]| onboard::geometry::distance_2d(*s, *g);
        Ok(FormationPlan {
            slots: slots.to_vec(),
            sum_squared_change: narrowest
                .iter()
                .zip(slots)
                .map(|(g, s)| change(g, s).powi(2))
                .sum(),
            total_change: narrowest.iter().zip(slots).map(|(g, s)| change(g, s)).sum(),
            narrowest,
            waypoint_slots: sched.waypoint_slots,
            segment_min_distance,
            d_i_safe: sched.d_i_safe,
            positions,
            v_ref: self.map.v_ref(),
            lateral_limit: self.lateral_limit,
            separation_threshold: self.problem.threshold(),
            max_longitudinal: self.problem.l_max(),
            method,
            objective,
            progress: sched.progress,
            min_target_distance: closest,
            assignment,
            fallback: None,
            solve_s: search_s + started.elapsed().as_secs_f64(),
            ga,
        })
    }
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
        if let Some(ga) = &self.ga {
            s.push_str(&format!(
                "  GA: {} generations, {} evaluations, {:.2} ms ({}), fitness {:.4}, shape change {:.4} m\n",
                ga.generations,
                ga.evaluations,
                ga.solve_s * 1e3,
                ga.stop,
                ga.fitness,
                ga.shape_cost
            ));
        }
        if let Some(why) = &self.fallback {
            s.push_str(&format!("  (GA instead of the assignment: {why})\n"));
        }
        if let Some(a) = &self.assignment {
            s.push_str(&format!(
                "  assignment: {:?}, Σ‖G−S‖² {:.4} m², change {:.4} m, {} target sets, {:.2} ms\n",
                a.layout,
                self.sum_squared_change,
                self.total_change,
                a.candidates,
                self.solve_s * 1e3
            ));
        }
        if let Some(c) = &self.min_target_distance {
            s.push_str(&format!(
                "  closest scheduled pair: drones {} and {}, {:.3} m (interval {})\n",
                c.a, c.b, c.distance, c.interval
            ));
        }
        s
    }
}
