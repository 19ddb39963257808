//! The per-drone trajectory QP and the embedded solver that runs it.
//!
//! Each drone turns its plan into a [`QpInput`] (horizontal waypoints to
//! choose, targets Ψ(G_k,i), a lateral strip per waypoint, half-planes that
//! keep it clear of the other drones, soft speed and acceleration limits)
//! and solves it with [`QpSolver`], a primal-dual interior-point method on
//! fixed buffers that exploits the problem's banded structure. Nothing here
//! allocates or panics on bad data: a malformed input is a [`SetupError`],
//! non-convergence is a [`Status`]. With the `std` feature, [`reference`]
//! builds the very same conic program for Clarabel.
//!
//! Layers: `problem` (the data and its conic form), `builder` (plan data →
//! input, through the Frenet map), `cones` and `banded` (the algebra),
//! `kkt` (workspace and Newton systems), `solver` (the iteration), `check`
//! (objective and constraint violations evaluated independently, for tests
//! and for the caller's own acceptance checks).
//!
//! The in-flight re-solve has its own solver on the same input and rows:
//! `admm`, a first-order method in f32 with a cached banded factor (the
//! Cortex-M4F's FPU is single precision; the interior-point method's f64
//! is emulated there), and `resolve`, which picks it or the interior-point
//! method and says what to do when it does not converge ([`ResolvePath`]).

// Index loops mirror the formulas (rows, stages, cone components) and
// often touch several arrays at the same index; iterator chains would hide
// that.
#![allow(clippy::needless_range_loop)]

pub mod admm;
mod banded;
pub mod builder;
pub mod check;
mod cones;
mod kkt;
pub mod problem;
#[cfg(feature = "std")]
pub mod reference;
mod resolve;
mod settings;
mod solver;
#[cfg(feature = "std")]
pub mod synthetic;

pub use admm::{AdmmSettings, AdmmSettingsError, AdmmSolver};
pub use banded::{BandError, BandedCholesky, Scalar};
pub use builder::{
    build_input, build_input_ranked, violated_dropped, BuildError, BuildReport, DronePlanView,
    PlanF64,
};
pub use kkt::Workspace;
pub use problem::{
    HalfPlane, Lateral, QpInput, SetupError, Weights, MAX_HALF_PLANES, MAX_NEIGHBOURS, MAX_VARS,
};
pub use resolve::{Fallback, ResolveMethod, ResolvePath, Resolved};
pub use settings::{Settings, SettingsError};
pub use solver::{QpSolver, Solution, Status};

/// Memory budget of one [`QpSolver`] (settings, workspace and solution) at
/// the maximum capacities (64 waypoints, 4 half-planes per waypoint); a
/// test pins `size_of::<QpSolver>()` (53 472 B) below it. The iterate and
/// direction (s, z, Δz of 503 rows and 125 cones: 28 KB), the six
/// n-vectors (12 KB), the per-cone scaling and corrector caches (9 KB) and
/// the banded factor (6 KB, the reciprocal diagonal kept in the band) make
/// it up; the last solution is 2 KB. Only the solution has to outlive a
/// solve: the rest may share storage with state of later phases.
///
/// Every array is linear in the waypoints (the KKT system is banded), so
/// the host profile's budget is the embedded one scaled by its waypoints,
/// plus up to six f64 per extra neighbour row (slack, dual and their steps).
pub const QP_SOLVER_BUDGET_BYTES: usize =
    53 * 1024 * WAYPOINT_SCALE + EXTRA_NEIGHBOUR_ROWS * 6 * core::mem::size_of::<f64>();
/// Memory budget of one [`QpInput`] at the maximum capacities (6 424 B;
/// the 252 half-planes are 4 KB of it). Targets, strips and half-planes
/// are stored in f32, the precision they arrive in from the plan; the rows
/// are formed in f64. The input is only read during a solve, so the caller
/// may build it in storage it reuses afterwards.
/// The host profile's budget is scaled by its waypoints, plus one f32
/// half-plane (16 B) per extra neighbour row.
pub const QP_INPUT_BUDGET_BYTES: usize =
    (6 * 1024 + 512) * WAYPOINT_SCALE + EXTRA_NEIGHBOUR_ROWS * core::mem::size_of::<HalfPlane>();

/// Memory budget of one [`AdmmSolver`] (settings, f32 cache and
/// workspace, last solution) at the maximum capacities; a test pins
/// `size_of::<AdmmSolver>()` (24 688 B on the host) below it. It is not part of the node
/// ([`crate::node::NODE_BUDGET_BYTES`] is unchanged): the in-flight
/// re-solve keeps its own static beside it (`firmware/`), since its
/// iterate and factor must outlive each re-solve to warm-start the next.
/// The f32 rows (position rows 12 B each, 378 of them: 4.5 KB), the
/// iterate (s and y of 1 003 rows: 8 KB), three n-vectors (3 KB), the
/// banded factor (3 KB) and the f64 solution (2 KB) make it up.
/// Scaled with the waypoints like the others, plus per extra neighbour
/// row its f32 row (12 B) and iterate (s and y, 8 B).
pub const ADMM_SOLVER_BUDGET_BYTES: usize =
    25 * 1024 * WAYPOINT_SCALE + EXTRA_NEIGHBOUR_ROWS * (12 + 2 * core::mem::size_of::<f32>());

/// How many times the embedded profile's waypoints this build holds.
const WAYPOINT_SCALE: usize = crate::MAX_WAYPOINTS.div_ceil(protocol::capacity::EMBEDDED.waypoints);

/// Half-plane rows this build holds beyond the embedded neighbour count.
const EXTRA_NEIGHBOUR_ROWS: usize =
    (MAX_NEIGHBOURS - protocol::capacity::EMBEDDED_NEIGHBOURS) * problem::MAX_STAGES;

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::size_of;

    #[test]
    fn solver_and_input_fit_their_memory_budgets() {
        let solver = size_of::<QpSolver>();
        let workspace = size_of::<Workspace>();
        let input = size_of::<QpInput>();
        std::eprintln!(
            "QpSolver {solver} B (workspace {workspace} B, solution {} B), QpInput {input} B",
            size_of::<Solution>()
        );
        assert!(solver <= QP_SOLVER_BUDGET_BYTES, "QpSolver is {solver} B");
        assert!(input <= QP_INPUT_BUDGET_BYTES, "QpInput is {input} B");
        let admm = size_of::<AdmmSolver>();
        std::eprintln!("AdmmSolver {admm} B");
        assert!(admm <= ADMM_SOLVER_BUDGET_BYTES, "AdmmSolver is {admm} B");
    }
}
