//! The seam between the node and the trajectory QP: [`TrajectorySolver`]
//! turns a plan into this drone's waypoints. [`QpPlanner`] is the real one
//! (the plan's f32 data widened to f64, `qp::build_input`, `QpSolver`);
//! tests can plug in stand-ins.

use core::fmt;

use protocol::DronePlan;

use crate::qp::{
    build_input, build_input_ranked, violated_dropped, BuildError, BuildReport, DronePlanView,
    QpInput, QpSolver, Settings, SettingsError, SetupError, Status, Weights,
};
use crate::timeline::{TimelineError, Waypoints};
use crate::{MAX_DRONES, MAX_WAYPOINTS};

/// Why no waypoints came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveError {
    /// The plan could not be turned into a QP.
    Build(BuildError),
    /// The solver refused the QP.
    Setup(SetupError),
    /// The solver ran but did not converge.
    NotConverged(Status),
    /// The solution is not a usable trajectory.
    Trajectory(TimelineError),
}

impl SolveError {
    /// Low byte of the node's error code.
    pub fn detail(&self) -> u8 {
        match self {
            SolveError::Build(_) => 1,
            SolveError::Setup(_) => 2,
            SolveError::NotConverged(s) => 0x10 + *s as u8,
            SolveError::Trajectory(_) => 3,
        }
    }
}

impl fmt::Display for SolveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SolveError::Build(e) => write!(f, "QP build: {e}"),
            SolveError::Setup(e) => write!(f, "QP setup: {e:?}"),
            SolveError::NotConverged(s) => write!(f, "QP: {s}"),
            SolveError::Trajectory(e) => write!(f, "QP solution: {e}"),
        }
    }
}

impl core::error::Error for SolveError {}

/// Figures of one solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveReport {
    /// Solver iterations.
    pub iterations: u32,
    /// Objective value.
    pub objective: f64,
    /// Inter-drone half-planes the QP could not hold (a waypoint had more
    /// neighbours within reach than `qp::MAX_NEIGHBOURS`; the farthest
    /// went). 0 means every neighbour's c_d constraint was in the QP.
    pub dropped_neighbour_constraints: u32,
    /// How many of those the solution violates. 0 means the waypoints are
    /// the optimum of the QP with every neighbour constraint (a relaxation's
    /// optimum that is feasible for the full QP is optimal for it).
    pub dropped_violated: u32,
}

/// Plans one drone's waypoints P_0..P_{N−1} (ENU, m) from its plan.
pub trait TrajectorySolver {
    /// Working storage the node lends for one solve; the node reuses the
    /// same memory for the negotiation afterwards.
    type Scratch;

    /// Fresh scratch storage.
    fn scratch() -> Self::Scratch;

    /// Writes the waypoints for `plan.drone_index` into `out`.
    fn solve(
        &mut self,
        plan: &DronePlan,
        scratch: &mut Self::Scratch,
        out: &mut Waypoints,
    ) -> Result<SolveReport, SolveError>;
}

/// The onboard QP: `qp::QpSolver`, building its `qp::QpInput` in the node's
/// scratch storage. The plan is widened to f64 in stack buffers that live
/// only while the input is built, not during the solve.
#[derive(Clone)]
pub struct QpPlanner {
    solver: QpSolver,
}

impl QpPlanner {
    /// A planner with the given solver settings.
    pub fn new(settings: Settings) -> Result<Self, SettingsError> {
        Ok(QpPlanner {
            solver: QpSolver::new(settings)?,
        })
    }

    /// A planner with the default settings, `const` (see
    /// [`QpSolver::with_default_settings`]).
    pub const fn with_default_settings() -> Self {
        QpPlanner {
            solver: QpSolver::with_default_settings(),
        }
    }

    /// The solver (and its last solution).
    pub fn solver(&self) -> &QpSolver {
        &self.solver
    }

    /// The solver, mutable (the fallback of an in-flight re-solve,
    /// `qp::ResolvePath`, warm from the pre-flight solution it holds).
    pub fn solver_mut(&mut self) -> &mut QpSolver {
        &mut self.solver
    }
}

/// Builds drone `plan.drone_index`'s QP into `input` (f64 copies on the
/// stack), and says what the builder had to leave out.
pub fn build_qp(plan: &DronePlan, input: &mut QpInput) -> Result<BuildReport, BuildError> {
    with_view(plan, |view| build_input(view, input))
}

/// [`build_qp`] through [`build_input_ranked`]: the neighbours kept at
/// each waypoint are the nearest to `rank` (a previous solution).
pub fn build_qp_ranked(
    plan: &DronePlan,
    input: &mut QpInput,
    rank: Option<&[[f64; 2]; MAX_WAYPOINTS]>,
) -> Result<BuildReport, BuildError> {
    with_view(plan, |view| build_input_ranked(view, input, rank))
}

/// How many neighbour constraints that [`build_qp_ranked`] (with the same
/// `rank`) left out the waypoints `p` of the solution of `input` violate
/// (by more than [`DROPPED_VIOLATION_TOLERANCE`]).
pub fn violated_dropped_qp(
    plan: &DronePlan,
    input: &QpInput,
    p: &[[f64; 2]; MAX_WAYPOINTS],
    rank: Option<&[[f64; 2]; MAX_WAYPOINTS]>,
) -> Result<usize, BuildError> {
    with_view(plan, |view| {
        violated_dropped(view, input, p, rank, DROPPED_VIOLATION_TOLERANCE)
    })
}

/// Outer passes after the first solve when the solution violates left-out
/// neighbour constraints: each rebuilds the QP keeping the neighbours
/// nearest to the last solution, and re-solves warm.
pub const MAX_NEIGHBOUR_PASSES: usize = 3;

/// A left-out half-plane counts as violated when a waypoint is more than
/// this (m) on its wrong side: the half-planes are stored in f32 (a few µm
/// at corridor scale), and the solver meets its own to its tolerance.
pub const DROPPED_VIOLATION_TOLERANCE: f64 = 1e-4;

/// Calls `f` with `plan` widened to f64 in stack buffers that live only
/// for the call.
fn with_view<R>(plan: &DronePlan, f: impl FnOnce(&DronePlanView<'_>) -> R) -> R {
    let n = plan.waypoints().min(MAX_WAYPOINTS);
    let m = plan.drones().min(MAX_DRONES);
    let mut leader_p = [[0.0; 3]; MAX_WAYPOINTS];
    let mut leader_v = [[0.0; 3]; MAX_WAYPOINTS];
    let mut corridor = [0.0; MAX_WAYPOINTS];
    let mut segments = [[0.0; 4]; MAX_DRONES];
    for i in 0..n {
        leader_p[i] = widen(plan.leader_p[i]);
        leader_v[i] = widen(plan.leader_v[i]);
        corridor[i] = f64::from(plan.corridor[i]);
    }
    for (dst, src) in segments.iter_mut().zip(&plan.segments[..m]) {
        *dst = widen(*src);
    }
    let q = &plan.params;
    let view = DronePlanView {
        drone_index: usize::from(plan.drone_index),
        dt: f64::from(plan.dt),
        v_max: f64::from(q.v_max),
        a_max: f64::from(q.a_max),
        weights: Weights {
            track: f64::from(q.track_weight),
            smooth: f64::from(q.smooth_weight),
            speed_slack: f64::from(q.speed_slack_weight),
            accel_slack: f64::from(q.accel_slack_weight),
        },
        min_separation: f64::from(q.min_separation),
        v_ref: f64::from(q.v_ref),
        start: widen(plan.start),
        leader_p: &leader_p[..n],
        leader_v: &leader_v[..n],
        corridor: &corridor[..n],
        segments: &segments[..m],
    };
    f(&view)
}

fn widen<const K: usize>(v: [f32; K]) -> [f64; K] {
    v.map(f64::from)
}

impl QpPlanner {
    /// Solves `input`, warm-started from the previous solution when N
    /// matches.
    fn resolve(&mut self, input: &QpInput) -> Result<(), SolveError> {
        let status = self.solver.resolve(input).map_err(SolveError::Setup)?;
        if status.is_ok() {
            Ok(())
        } else {
            Err(SolveError::NotConverged(status))
        }
    }
}

impl TrajectorySolver for QpPlanner {
    type Scratch = QpInput;

    fn scratch() -> QpInput {
        QpInput::empty()
    }

    fn solve(
        &mut self,
        plan: &DronePlan,
        input: &mut QpInput,
        out: &mut Waypoints,
    ) -> Result<SolveReport, SolveError> {
        let mut built = build_qp(plan, input).map_err(SolveError::Build)?;
        self.resolve(input)?;
        // Only when something was left out: the check rebuilds the
        // half-planes, about one more build.
        let mut violated = 0;
        if built.truncated > 0 {
            let mut rank = None;
            for pass in 0..=MAX_NEIGHBOUR_PASSES {
                if pass > 0 {
                    built =
                        build_qp_ranked(plan, input, rank.as_ref()).map_err(SolveError::Build)?;
                    self.resolve(input)?;
                }
                let p = &self.solver.solution().waypoints;
                violated = violated_dropped_qp(plan, input, p, rank.as_ref())
                    .map_err(SolveError::Build)?;
                if violated == 0 {
                    break;
                }
                rank = Some(*p);
            }
        }
        let sol = self.solver.solution();
        let n = plan.waypoints().min(MAX_WAYPOINTS);
        *out = Waypoints::from_fn(n, |w| {
            let xy = if w == 0 {
                input.start
            } else {
                sol.waypoints[w]
            };
            [xy[0], xy[1], input.altitude[w]]
        })
        .map_err(SolveError::Trajectory)?;
        Ok(SolveReport {
            iterations: sol.iterations,
            objective: sol.objective,
            dropped_neighbour_constraints: u32::try_from(built.truncated).unwrap_or(u32::MAX),
            dropped_violated: u32::try_from(violated).unwrap_or(u32::MAX),
        })
    }
}
