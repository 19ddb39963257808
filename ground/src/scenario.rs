//! Scenario files: the TOML contract documented in `docs/scenario.md`.
//!
//! Loading is two steps. `serde` turns the text into [`Scenario`] (a missing
//! or mistyped field is reported with its TOML path), then [`Scenario::validate`]
//! checks every value against the rules the planner relies on, so that code
//! further down never meets a NaN, an empty formation or an obstacle that
//! swallows the start.

use std::fmt;
use std::path::{Path, PathBuf};

use onboard::vec3;
use serde::Deserialize;

use crate::formation::{FormationSettings, GaParams};
use crate::geometry::Rect;

/// Largest number of waypoints a plan may have: the host capacity profile
/// ([`protocol::capacity::HOST`]), the largest target. `--target embedded`
/// checks the smaller one ([`crate::uplink::Target::check`]).
pub const MAX_WAYPOINTS: usize = protocol::capacity::HOST.waypoints;
/// Largest formation a plan may have (the host profile's).
pub const MAX_DRONES: usize = protocol::capacity::HOST.drones;

/// A scenario as read from its file, validated.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Free-form name, used in output.
    pub name: String,
    /// The virtual leader's boundary conditions.
    pub leader: LeaderSpec,
    /// Kinematic limits shared by the leader and every drone.
    pub limits: Limits,
    /// Discretisation of the plan.
    pub horizon: Horizon,
    /// The formation.
    pub drones: Drones,
    /// Axis-aligned rectangular obstacles in the horizontal plane.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// MILP settings.
    #[serde(default)]
    pub milp: MilpParams,
    /// How the formation at the narrowest point is chosen (`[formation]`).
    #[serde(default)]
    pub formation: FormationSettings,
    /// Genetic search settings.
    #[serde(default)]
    pub ga: GaParams,
    /// Onboard QP weights.
    #[serde(default)]
    pub qp: QpWeights,
    /// Cooperative time reallocation settings.
    #[serde(default)]
    pub time_reallocation: TimeReallocation,
    /// The tracking budget every stage reserves (`[robust]`).
    #[serde(default)]
    pub robust: Robust,
    /// The simulated network of `sitl` (`[network]`); the ground station
    /// does not use it, and `sitl` validates it.
    #[serde(default, deserialize_with = "network_table")]
    pub network: Option<toml::Table>,
    /// The simulated world of `sitl` (`[sim]`); the ground station does not
    /// use it either, and `sitl` validates it. Without it, `ground plan`
    /// refused a bundled scenario that carries its world
    /// (`scenarios/paper-corridor-wind.toml`) as an unknown field.
    #[serde(default, deserialize_with = "sim_table")]
    pub sim: Option<toml::Table>,
}

/// `[network]` as a table; anything else is refused naming the table.
fn network_table<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<toml::Table>, D::Error> {
    sitl_table(d, "network")
}

/// `[sim]` as a table; anything else is refused naming the table.
fn sim_table<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<toml::Table>, D::Error> {
    sitl_table(d, "sim")
}

fn sitl_table<'de, D: serde::Deserializer<'de>>(
    d: D,
    name: &str,
) -> Result<Option<toml::Table>, D::Error> {
    match toml::Value::deserialize(d)? {
        toml::Value::Table(t) => Ok(Some(t)),
        other => Err(serde::de::Error::custom(format!(
            "{name} = {other}: expected a [{name}] table"
        ))),
    }
}

/// Start and goal of the virtual leader (ENU, metres and m/s).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderSpec {
    /// Start position.
    pub start: [f64; 3],
    /// Start velocity.
    pub start_velocity: [f64; 3],
    /// Goal position.
    pub goal: [f64; 3],
    /// Velocity at the goal.
    pub goal_velocity: [f64; 3],
}

/// Euclidean speed and acceleration limits.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Maximum speed, m/s.
    pub v_max: f64,
    /// Maximum acceleration, m/s².
    pub a_max: f64,
}

/// Time discretisation.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Horizon {
    /// Number of waypoints N.
    pub steps: usize,
    /// Time step t_s, s.
    pub dt: f64,
    /// M: the goal is reached at one of the last M waypoints.
    pub arrival_window: usize,
}

/// The formation's drones.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drones {
    /// Drone radius r_u, m.
    pub radius: f64,
    /// Minimum separation c_d between drones, m.
    pub min_separation: f64,
    /// Nominal slots S_k = [h, l] in the leader's Frenet frame, m.
    pub slots: Vec<[f64; 2]>,
    /// l_max for the formation search; defaults to the largest l among the slots.
    #[serde(default)]
    pub max_longitudinal: Option<f64>,
    /// Lateral room kept back from the corridor when the formation is
    /// squeezed, m: the slots use d − margin instead of the corridor's d, so
    /// that the straight pieces between a drone's waypoints and its tracking
    /// error stay clear of the inflated obstacles.
    #[serde(default = "default_lateral_margin")]
    pub lateral_margin: f64,
}

fn default_lateral_margin() -> f64 {
    0.1
}

impl Drones {
    /// l_max: the configured value or the largest slot l.
    pub fn l_max(&self) -> f64 {
        self.max_longitudinal
            .unwrap_or_else(|| self.slots.iter().map(|s| s[1]).fold(0.0, f64::max))
    }
}

/// One rectangular obstacle.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Centre (o_x, o_y), m.
    pub center: [f64; 2],
    /// Half-length along x and half-width along y, m.
    pub half_size: [f64; 2],
    /// Safety inflation, m (the drone radius is added on top).
    #[serde(default)]
    pub inflation: f64,
}

impl Obstacle {
    /// The obstacle as drawn, without inflation.
    pub fn raw(&self) -> Rect {
        Rect::new(self.center, self.half_size)
    }

    /// The region the leader's centre must not enter: the obstacle grown by
    /// its inflation and the drone radius.
    pub fn inflated(&self, radius: f64) -> Rect {
        self.raw().grown(self.inflation + radius)
    }
}

/// MILP weights and solver settings (`[milp]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MilpParams {
    /// λ_s, weight of Σ|a|.
    pub smooth_weight: f64,
    /// λ_safe, weight of −d_safe.
    pub safety_weight: f64,
    /// λ_f, weight of Σ i·b_i.
    pub fast_weight: f64,
    /// [azimuth segments, elevation bands] of the inscribed speed polytope.
    pub speed_facets: [usize; 2],
    /// [azimuth segments, elevation bands] of the inscribed acceleration polytope.
    pub accel_facets: [usize; 2],
    /// Wall-clock limit for HiGHS, s.
    pub time_limit_s: f64,
    /// Relative MIP gap at which HiGHS stops.
    pub mip_rel_gap: f64,
    /// Threads HiGHS may use, and the lattice guides' searches side by side.
    pub threads: u32,
    /// Waypoints per window of the long-horizon decomposition
    /// (`milp::window`); `None` decides by the horizon: the monolithic model
    /// up to [`MONOLITHIC_MAX_STEPS`] waypoints, windows of
    /// [`DEFAULT_WINDOW`] above. A window of `horizon.steps` or more is the
    /// monolithic model; it has at least [`MIN_WINDOW`] waypoints.
    pub window: Option<usize>,
}

// The limits of `milp.window` belong to the schema that documents and
// validates the field; the solver (`milp::window`) reads them from here.

/// Largest horizon solved as one model when `milp.window` is not set.
pub const MONOLITHIC_MAX_STEPS: usize = 100;
/// Waypoints per window when the horizon is longer.
pub const DEFAULT_WINDOW: usize = 30;
/// Fewest waypoints a window may have.
pub const MIN_WINDOW: usize = 20;

impl Default for MilpParams {
    fn default() -> Self {
        MilpParams {
            smooth_weight: 10.0,
            safety_weight: 100.0,
            fast_weight: 10.0,
            speed_facets: [8, 4],
            accel_facets: [8, 4],
            time_limit_s: 5.0,
            mip_rel_gap: 1e-6,
            threads: 2,
            window: None,
        }
    }
}

/// Weights of the onboard QP (`[qp]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QpWeights {
    /// λ_o, slot tracking.
    pub track_weight: f64,
    /// λ_as, second differences.
    pub smooth_weight: f64,
    /// λ_vr, speed slack.
    pub speed_slack_weight: f64,
    /// λ_ar, acceleration slack.
    pub accel_slack_weight: f64,
}

impl Default for QpWeights {
    fn default() -> Self {
        QpWeights {
            track_weight: 10.0,
            smooth_weight: 1.0,
            speed_slack_weight: 1.0,
            accel_slack_weight: 100.0,
        }
    }
}

/// Cooperative time reallocation (`[time_reallocation]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimeReallocation {
    /// k_e, the fallback per-round stretch factor.
    pub stretch_factor: f64,
    /// Round limit of the negotiation.
    pub max_rounds: u32,
}

impl Default for TimeReallocation {
    fn default() -> Self {
        TimeReallocation {
            stretch_factor: 1.0001,
            max_rounds: 50,
        }
    }
}

/// Largest tracking budget a scenario may ask for, m: a multicopter that
/// strays further than this from its trajectory is not tracking it.
pub const MAX_TRACKING_M: f64 = 5.0;

/// The tracking budget (`[robust]`, docs/scenario.md): what every stage
/// keeps back for the distance a real vehicle strays from its trajectory.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Robust {
    /// b, m. The walls grow by it, and pairs keep c_d + 2·b (at most the
    /// nominal slots' closest pair); it fits only where both hold. Unset: 0
    /// for `ground`, the vehicle model's for `sitl` (which may then trade
    /// it, as with `trade`).
    pub tracking_m: Option<f64>,
    /// Where `tracking_m` does not fit, plan with the largest budget that
    /// does instead of refusing; plan.json's `robust.traded` then says so.
    pub trade: bool,
}

impl Robust {
    /// Where the budget comes from when the scenario is planned as it is:
    /// "scenario" when it sets `tracking_m`, else "none" (plan.json's
    /// `robust.source`).
    pub fn source(&self) -> &'static str {
        if self.tracking_m.is_some() {
            "scenario"
        } else {
            "none"
        }
    }
}

/// Why a scenario could not be used. Names the file, the field and the value.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read.
    Io {
        /// The file.
        file: PathBuf,
        /// The OS error text.
        message: String,
    },
    /// The TOML is malformed, or a field is missing, unknown or mistyped.
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's message, which names the field and position.
        message: String,
    },
    /// A value is out of range or inconsistent with another.
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted TOML path of the field.
        field: String,
        /// The offending value as written.
        value: String,
        /// What is wrong with it.
        problem: String,
    },
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Io { file, message } => {
                write!(f, "{}: cannot read scenario: {message}", file.display())
            }
            ScenarioError::Parse { file, message } => {
                write!(f, "{}: {}", file.display(), message.trim_end())
            }
            ScenarioError::Invalid {
                file,
                field,
                value,
                problem,
            } => write!(f, "{}: {field} = {value}: {problem}", file.display()),
        }
    }
}

impl std::error::Error for ScenarioError {}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            file: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Scenario::from_toml(&text, path)
    }

    /// Parses and validates scenario text; `file` is used in error messages.
    pub fn from_toml(text: &str, file: &Path) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.to_path_buf(),
            message: e.to_string(),
        })?;
        scenario.validate(file)?;
        Ok(scenario)
    }

    /// Checks every value; the first problem found is returned.
    pub fn validate(&self, file: &Path) -> Result<(), ScenarioError> {
        let v = Validator { file };
        if self.name.trim().is_empty() {
            return Err(v.err("name", "\"\"", "must not be empty"));
        }
        v.finite3("leader.start", self.leader.start)?;
        v.finite3("leader.start_velocity", self.leader.start_velocity)?;
        v.finite3("leader.goal", self.leader.goal)?;
        v.finite3("leader.goal_velocity", self.leader.goal_velocity)?;
        v.positive("limits.v_max", self.limits.v_max)?;
        v.positive("limits.a_max", self.limits.a_max)?;
        for (field, vel) in [
            ("leader.start_velocity", self.leader.start_velocity),
            ("leader.goal_velocity", self.leader.goal_velocity),
        ] {
            let speed = vec3::norm(vel);
            if speed > self.limits.v_max {
                return Err(v.err(
                    field,
                    &fmt_vec(&vel),
                    &format!(
                        "speed {speed:.3} m/s exceeds limits.v_max = {}",
                        self.limits.v_max
                    ),
                ));
            }
        }
        let h = &self.horizon;
        if h.steps < 2 || h.steps > MAX_WAYPOINTS {
            return Err(v.err(
                "horizon.steps",
                &h.steps.to_string(),
                &format!("must be between 2 and {MAX_WAYPOINTS} (the host plan capacity)"),
            ));
        }
        v.positive("horizon.dt", h.dt)?;
        if h.arrival_window < 1 || h.arrival_window > h.steps {
            return Err(v.err(
                "horizon.arrival_window",
                &h.arrival_window.to_string(),
                &format!("must be between 1 and horizon.steps = {}", h.steps),
            ));
        }
        let d = &self.drones;
        v.positive("drones.radius", d.radius)?;
        v.positive("drones.min_separation", d.min_separation)?;
        if d.slots.is_empty() || d.slots.len() > MAX_DRONES {
            return Err(v.err(
                "drones.slots",
                &format!("[{} slots]", d.slots.len()),
                &format!("needs between 1 and {MAX_DRONES} slots (the host plan capacity)"),
            ));
        }
        for (k, s) in d.slots.iter().enumerate() {
            let field = format!("drones.slots[{k}]");
            if !s.iter().all(|x| x.is_finite()) {
                return Err(v.err(&field, &fmt_vec(s), "must be finite"));
            }
            if s[1] < 0.0 {
                return Err(v.err(
                    &field,
                    &fmt_vec(s),
                    "l (longitudinal, behind the leader) must be ≥ 0",
                ));
            }
        }
        // Every formation change starts at the slots, so nothing can
        // separate two that are already too close.
        for a in 0..d.slots.len() {
            for b in a + 1..d.slots.len() {
                let (p, q) = (d.slots[a], d.slots[b]);
                let distance = (p[0] - q[0]).hypot(p[1] - q[1]);
                if distance < d.min_separation {
                    return Err(v.err(
                        "drones.slots",
                        &format!("[.., {}, .., {}, ..]", fmt_vec(&p), fmt_vec(&q)),
                        &format!(
                            "slots {a} and {b} are {distance:.3} m apart{}, less than \
                             drones.min_separation = {}",
                            if distance == 0.0 { " (identical)" } else { "" },
                            d.min_separation
                        ),
                    ));
                }
            }
        }
        if !(d.lateral_margin.is_finite() && d.lateral_margin >= 0.0) {
            return Err(v.err(
                "drones.lateral_margin",
                &d.lateral_margin.to_string(),
                "must be finite and ≥ 0",
            ));
        }
        if let Some(b) = self.robust.tracking_m {
            if !(b.is_finite() && (0.0..=MAX_TRACKING_M).contains(&b)) {
                return Err(v.err(
                    "robust.tracking_m",
                    &b.to_string(),
                    &format!("must be finite and in [0, {MAX_TRACKING_M}] m"),
                ));
            }
        }
        if let Some(l_max) = d.max_longitudinal {
            let largest = d.slots.iter().map(|s| s[1]).fold(0.0, f64::max);
            if !l_max.is_finite() || l_max < largest {
                return Err(v.err(
                    "drones.max_longitudinal",
                    &l_max.to_string(),
                    &format!("must be finite and at least the largest slot l ({largest})"),
                ));
            }
        }
        for (n, o) in self.obstacles.iter().enumerate() {
            let prefix = format!("obstacles[{n}]");
            if !o.center.iter().all(|x| x.is_finite()) {
                return Err(v.err(
                    &format!("{prefix}.center"),
                    &fmt_vec(&o.center),
                    "must be finite",
                ));
            }
            if !o.half_size.iter().all(|x| x.is_finite() && *x > 0.0) {
                return Err(v.err(
                    &format!("{prefix}.half_size"),
                    &fmt_vec(&o.half_size),
                    "both half sizes must be finite and > 0 (degenerate obstacle)",
                ));
            }
            if !(o.inflation.is_finite() && o.inflation >= 0.0) {
                return Err(v.err(
                    &format!("{prefix}.inflation"),
                    &o.inflation.to_string(),
                    "must be finite and ≥ 0",
                ));
            }
            let grown = o.inflated(d.radius);
            for (what, p) in [
                ("leader.start", self.leader.start),
                ("leader.goal", self.leader.goal),
            ] {
                if grown.contains([p[0], p[1]]) {
                    return Err(v.err(
                        what,
                        &fmt_vec(&p),
                        &format!(
                            "lies inside {prefix} inflated by inflation + drones.radius = {:.2} m",
                            o.inflation + d.radius
                        ),
                    ));
                }
            }
        }
        let m = &self.milp;
        v.nonneg("milp.smooth_weight", m.smooth_weight)?;
        v.nonneg("milp.safety_weight", m.safety_weight)?;
        v.nonneg("milp.fast_weight", m.fast_weight)?;
        for (field, facets) in [
            ("milp.speed_facets", m.speed_facets),
            ("milp.accel_facets", m.accel_facets),
        ] {
            if facets[0] < 3 || facets[0] > 64 || facets[1] < 2 || facets[1] > 32 {
                return Err(v.err(
                    field,
                    &format!("[{}, {}]", facets[0], facets[1]),
                    "needs 3..=64 azimuth segments and 2..=32 elevation bands",
                ));
            }
        }
        v.positive("milp.time_limit_s", m.time_limit_s)?;
        if !(m.mip_rel_gap.is_finite() && (0.0..1.0).contains(&m.mip_rel_gap)) {
            return Err(v.err(
                "milp.mip_rel_gap",
                &m.mip_rel_gap.to_string(),
                "must be in [0, 1)",
            ));
        }
        if m.threads == 0 {
            return Err(v.err("milp.threads", "0", "must be at least 1"));
        }
        if let Some(w) = m.window {
            let least = MIN_WINDOW;
            if w < least {
                return Err(v.err(
                    "milp.window",
                    &w.to_string(),
                    &format!(
                        "needs at least {least} waypoints per window (or horizon.steps = {} or \
                         more for the monolithic model)",
                        h.steps
                    ),
                ));
            }
        }
        self.ga
            .validate()
            .map_err(|e| v.err(e.field, &e.value, e.rule))?;
        let q = &self.qp;
        v.nonneg("qp.track_weight", q.track_weight)?;
        v.nonneg("qp.smooth_weight", q.smooth_weight)?;
        v.nonneg("qp.speed_slack_weight", q.speed_slack_weight)?;
        v.nonneg("qp.accel_slack_weight", q.accel_slack_weight)?;
        let t = &self.time_reallocation;
        if !(t.stretch_factor.is_finite() && t.stretch_factor > 1.0) {
            return Err(v.err(
                "time_reallocation.stretch_factor",
                &t.stretch_factor.to_string(),
                "must be finite and > 1",
            ));
        }
        if t.max_rounds == 0 {
            return Err(v.err("time_reallocation.max_rounds", "0", "must be at least 1"));
        }
        Ok(())
    }

    /// Every obstacle as drawn, one per obstacle.
    pub fn raw_obstacles(&self) -> Vec<Rect> {
        self.obstacles.iter().map(|o| o.raw()).collect()
    }

    /// Every obstacle grown by its inflation and the drone radius.
    pub fn inflated_obstacles(&self) -> Vec<Rect> {
        self.obstacles
            .iter()
            .map(|o| o.inflated(self.drones.radius))
            .collect()
    }

    /// The same scenario with every obstacle's inflation raised by
    /// `budget` (m): the walls the planner keeps clear of when it reserves
    /// a tracking budget.
    pub fn with_walls_grown(&self, budget: f64) -> Scenario {
        let mut grown = self.clone();
        for o in &mut grown.obstacles {
            o.inflation += budget;
        }
        grown
    }
}

struct Validator<'a> {
    file: &'a Path,
}

impl Validator<'_> {
    fn err(&self, field: &str, value: &str, problem: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_path_buf(),
            field: field.to_string(),
            value: value.to_string(),
            problem: problem.to_string(),
        }
    }

    fn finite3(&self, field: &str, x: [f64; 3]) -> Result<(), ScenarioError> {
        if x.iter().all(|c| c.is_finite()) {
            Ok(())
        } else {
            Err(self.err(field, &fmt_vec(&x), "every component must be finite"))
        }
    }

    fn positive(&self, field: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() && x > 0.0 {
            Ok(())
        } else {
            Err(self.err(field, &x.to_string(), "must be finite and > 0"))
        }
    }

    fn nonneg(&self, field: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() && x >= 0.0 {
            Ok(())
        } else {
            Err(self.err(field, &x.to_string(), "must be finite and ≥ 0"))
        }
    }
}

fn fmt_vec(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| x.to_string()).collect();
    format!("[{}]", parts.join(", "))
}
