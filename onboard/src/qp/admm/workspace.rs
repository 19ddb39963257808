//! The ADMM iterate and its scratch ([`AdmmWorkspace`]), and the residuals
//! of one iterate: what changes every iteration, apart from the cache.

use super::cache::MAX_POSITION_ROWS;
use crate::qp::problem::{MAX_SLACKS, MAX_SOC, MAX_VARS};

/// The iterate (x, s, y) and the scratch of one iteration, in f32.
#[derive(Clone)]
pub struct AdmmWorkspace {
    /// x (n).
    pub(super) x: [f32; MAX_VARS],
    /// The x-system's right side, then x̃ (n).
    pub(super) xt: [f32; MAX_VARS],
    /// Residual scratch: P·x, then the dual residual (n).
    pub(super) work: [f32; MAX_VARS],
    /// s and y of the slack bound rows δ, ε ≥ 1 (one per slack).
    pub(super) s_bound: [f32; MAX_SLACKS],
    pub(super) y_bound: [f32; MAX_SLACKS],
    /// s and y of the position rows (lateral strips, half-planes).
    pub(super) s_prow: [f32; MAX_POSITION_ROWS],
    pub(super) y_prow: [f32; MAX_POSITION_ROWS],
    /// s and y of the Q⁴ blocks (k × 4).
    pub(super) s_soc: [[f32; 4]; MAX_SOC],
    pub(super) y_soc: [[f32; 4]; MAX_SOC],
    /// Whether (x, s, y) is the end of a solve of the loaded layout.
    pub(super) has_iterate: bool,
}

impl Default for AdmmWorkspace {
    fn default() -> Self {
        Self::new()
    }
}

impl AdmmWorkspace {
    /// A zeroed workspace.
    pub const fn new() -> Self {
        Self {
            x: [0.0; MAX_VARS],
            xt: [0.0; MAX_VARS],
            work: [0.0; MAX_VARS],
            s_bound: [0.0; MAX_SLACKS],
            y_bound: [0.0; MAX_SLACKS],
            s_prow: [0.0; MAX_POSITION_ROWS],
            y_prow: [0.0; MAX_POSITION_ROWS],
            s_soc: [[0.0; 4]; MAX_SOC],
            y_soc: [[0.0; 4]; MAX_SOC],
            has_iterate: false,
        }
    }
}

/// Residuals of one iterate.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Residuals {
    pub(super) primal: f32,
    pub(super) primal_scale: f32,
    pub(super) dual: f32,
    pub(super) dual_scale: f32,
    /// Largest a·x − b over the position rows, untightened (m; ≤ 0: all
    /// hold).
    pub(super) hard: f32,
}

impl Residuals {
    pub(super) const ZERO: Self = Self {
        primal: 0.0,
        primal_scale: 0.0,
        dual: 0.0,
        dual_scale: 0.0,
        hard: 0.0,
    };
}
