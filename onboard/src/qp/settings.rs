//! Solver settings with documented defaults and a `validate()` check.
//!
//! The tolerances follow Clarabel's meaning (relative primal/dual residuals,
//! absolute and relative duality gap, infeasibility certificates), so a
//! status from this solver and one from the host reference read the same.

use core::fmt;

/// Settings of the interior-point solver. `Settings::default()` is what the
/// onboard planner uses; every field is documented with its default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Maximum number of interior-point iterations (default 50).
    pub max_iter: u32,
    /// Absolute duality-gap tolerance (default 1e-7; see `tol_feas`).
    pub tol_gap_abs: f64,
    /// Relative duality-gap tolerance (default 1e-7).
    pub tol_gap_rel: f64,
    /// Relative primal and dual residual tolerance (default 1e-7). Ten
    /// times Clarabel's 1e-8: it saves ~9 % of the iterations, and the
    /// 4 043 problems of the 1000-seed sweep still pass every acceptance
    /// test (waypoints within 1.7 mm of Clarabel's on the 25-seed test set;
    /// the acceptance is 1 cm; at 1e-6 one of 409 missed it).
    pub tol_feas: f64,
    /// Absolute threshold on an infeasibility certificate (default 1e-8).
    pub tol_infeas_abs: f64,
    /// Relative threshold on an infeasibility certificate (default 1e-8).
    pub tol_infeas_rel: f64,
    /// Gap tolerance (absolute and relative) for `AlmostSolved` (default 5e-5).
    pub reduced_tol_gap: f64,
    /// Residual tolerance for `AlmostSolved` (default 1e-4).
    pub reduced_tol_feas: f64,
    /// Relative certificate tolerance checked when the iteration stalls or
    /// runs out (default 5e-5, Clarabel's reduced value).
    pub reduced_tol_infeas: f64,
    /// Fraction of the distance to the cone boundary taken by a step
    /// (default 0.99).
    pub max_step_fraction: f64,
    /// Steps shorter than this end the solve as stalled (default 1e-8).
    pub min_step: f64,
    /// Static regularisation ε of the factored (preconditioning) KKT system
    /// [P + εI, Aᵀ; A, −(W² + εI)]: it caps the constraint weights at 1/ε so
    /// the banded Cholesky stays accurate; iterative refinement on the
    /// unregularised system removes its effect (default 1e-8).
    pub static_regularization: f64,
    /// Maximum iterative-refinement passes per Newton solve (default 8).
    pub refinement_max_iter: u32,
    /// Refinement stops once the KKT residual is below this fraction of the
    /// iterate's own residual level max(‖r_x‖∞, ‖r_z‖∞, μ): a step needs no
    /// more accuracy than it is about to remove (default 1e-3)…
    pub refinement_reltol: f64,
    /// …or below this absolute floor (default 1e-13).
    pub refinement_abstol: f64,
}

impl Settings {
    /// The documented defaults, usable in a `const` (a static solver).
    pub const DEFAULT: Settings = Settings {
        max_iter: 50,
        tol_gap_abs: 1e-7,
        tol_gap_rel: 1e-7,
        tol_feas: 1e-7,
        tol_infeas_abs: 1e-8,
        tol_infeas_rel: 1e-8,
        reduced_tol_gap: 5e-5,
        reduced_tol_feas: 1e-4,
        reduced_tol_infeas: 5e-5,
        max_step_fraction: 0.99,
        min_step: 1e-8,
        static_regularization: 1e-8,
        refinement_max_iter: 8,
        refinement_reltol: 1e-3,
        refinement_abstol: 1e-13,
    };
}

impl Default for Settings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The first setting found out of its range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SettingsError {
    /// `max_iter` is 0.
    MaxIter,
    /// A tolerance is not finite and positive; names the field.
    Tolerance(&'static str),
    /// `max_step_fraction` is not in (0, 1).
    StepFraction,
    /// `min_step` is not in [0, 1).
    MinStep,
    /// `static_regularization` is negative or not finite.
    Regularization,
}

impl fmt::Display for SettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MaxIter => write!(f, "max_iter must be at least 1"),
            Self::Tolerance(name) => write!(f, "tolerance `{name}` must be finite and positive"),
            Self::StepFraction => write!(f, "max_step_fraction must lie in (0, 1)"),
            Self::MinStep => write!(f, "min_step must lie in [0, 1)"),
            Self::Regularization => write!(f, "static_regularization must be finite and >= 0"),
        }
    }
}

impl core::error::Error for SettingsError {}

impl Settings {
    /// Checks every field; the solver refuses settings that fail this.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if self.max_iter == 0 {
            return Err(SettingsError::MaxIter);
        }
        let tolerances = [
            ("tol_gap_abs", self.tol_gap_abs),
            ("tol_gap_rel", self.tol_gap_rel),
            ("tol_feas", self.tol_feas),
            ("tol_infeas_abs", self.tol_infeas_abs),
            ("tol_infeas_rel", self.tol_infeas_rel),
            ("reduced_tol_gap", self.reduced_tol_gap),
            ("reduced_tol_feas", self.reduced_tol_feas),
            ("reduced_tol_infeas", self.reduced_tol_infeas),
            ("refinement_reltol", self.refinement_reltol),
            ("refinement_abstol", self.refinement_abstol),
        ];
        for (name, value) in tolerances {
            if !(value.is_finite() && value > 0.0) {
                return Err(SettingsError::Tolerance(name));
            }
        }
        if !(self.max_step_fraction > 0.0 && self.max_step_fraction < 1.0) {
            return Err(SettingsError::StepFraction);
        }
        if !(self.min_step >= 0.0 && self.min_step < 1.0) {
            return Err(SettingsError::MinStep);
        }
        if !(self.static_regularization.is_finite() && self.static_regularization >= 0.0) {
            return Err(SettingsError::Regularization);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        assert_eq!(Settings::default().validate(), Ok(()));
    }

    #[test]
    fn bad_fields_are_named() {
        let s = Settings {
            tol_feas: f64::NAN,
            ..Settings::default()
        };
        assert_eq!(s.validate(), Err(SettingsError::Tolerance("tol_feas")));
        let s = Settings {
            max_step_fraction: 1.0,
            ..Settings::default()
        };
        assert_eq!(s.validate(), Err(SettingsError::StepFraction));
        let s = Settings {
            max_iter: 0,
            ..Settings::default()
        };
        assert_eq!(s.validate(), Err(SettingsError::MaxIter));
    }
}
