//! Settings of the first-order re-solve, with documented defaults and a
//! `validate()` check (the interior-point method's [`Settings`] have the
//! same shape).
//!
//! [`Settings`]: crate::qp::Settings

use core::fmt;

/// Settings of [`AdmmSolver`](super::AdmmSolver). `AdmmSettings::DEFAULT`
/// is what an in-flight re-solve uses; every field says its default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdmmSettings {
    /// Iteration cap (default 2000). A solve that reaches it ends with
    /// `Status::MaxIterations` and the caller falls back (see
    /// [`ResolvePath`](crate::qp::ResolvePath)).
    pub max_iter: u32,
    /// Initial penalty ρ of the augmented Lagrangian, per unit-norm row
    /// (default 1; over the random set of `tests/qp_admm.rs` 0.1, 1, 3, 10
    /// and 100 took 11 870, 9 520, 11 450, 10 400 and 12 020 cold
    /// iterations: the adaptive rescale below makes it matter little, and
    /// without it 56 of the 210 solves failed the acceptance). Each row's penalty is ρ divided by the squared norm
    /// of its block's largest row, so that every constraint family sees the
    /// same ρ; one value per cone keeps the projection Euclidean.
    pub rho: f32,
    /// Proximal weight σ on x, which keeps the x-system positive definite
    /// whatever the weights (default 1e-6).
    pub sigma: f32,
    /// Over-relaxation α in (0, 2) (default 1.6, OSQP's).
    pub alpha: f32,
    /// Absolute tolerance on the primal and dual residuals (default 1e-3).
    pub eps_abs: f32,
    /// Relative tolerance on the primal and dual residuals (default 1e-4).
    pub eps_rel: f32,
    /// The lateral strips and inter-drone half-planes are solved tightened
    /// by this margin (m, default 1e-3); the solve only stops once every
    /// one of them holds untightened, so they hold exactly in the solution
    /// (up to f32 rounding of the rows, ~1e-6 m), at the price of a
    /// trajectory up to this margin more conservative than the optimum.
    pub hard_margin: f32,
    /// Residuals are checked every this many iterations (default 10): a
    /// check costs about one iteration.
    pub check_interval: u32,
    /// ρ is rescaled at a check when the primal and dual residuals are out
    /// of balance by more than this factor (default 5); every rescale costs
    /// one banded refactorisation.
    pub rho_update_ratio: f32,
    /// Most ρ rescales in one solve (default 4; 0 keeps ρ fixed).
    pub max_rho_updates: u32,
}

impl AdmmSettings {
    /// The documented defaults, usable in a `const`.
    pub const DEFAULT: Self = Self {
        max_iter: 2000,
        rho: 1.0,
        sigma: 1e-6,
        alpha: 1.6,
        eps_abs: 1e-3,
        eps_rel: 1e-4,
        hard_margin: 1e-3,
        check_interval: 10,
        rho_update_ratio: 5.0,
        max_rho_updates: 4,
    };

    /// Checks every field; the solver refuses settings that fail this.
    pub fn validate(&self) -> Result<(), AdmmSettingsError> {
        if self.max_iter == 0 {
            return Err(AdmmSettingsError::MaxIter);
        }
        if self.check_interval == 0 {
            return Err(AdmmSettingsError::CheckInterval);
        }
        let positive = [
            ("rho", self.rho),
            ("sigma", self.sigma),
            ("eps_abs", self.eps_abs),
            ("eps_rel", self.eps_rel),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(AdmmSettingsError::NotPositive(name));
            }
        }
        if !(self.hard_margin.is_finite() && self.hard_margin >= 0.0) {
            return Err(AdmmSettingsError::NotPositive("hard_margin"));
        }
        if !(self.alpha > 0.0 && self.alpha < 2.0) {
            return Err(AdmmSettingsError::Relaxation);
        }
        if !(self.rho_update_ratio.is_finite() && self.rho_update_ratio > 1.0) {
            return Err(AdmmSettingsError::RhoUpdateRatio);
        }
        Ok(())
    }
}

impl Default for AdmmSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The first setting found out of its range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdmmSettingsError {
    /// `max_iter` is 0.
    MaxIter,
    /// `check_interval` is 0.
    CheckInterval,
    /// The named field is not finite and positive.
    NotPositive(&'static str),
    /// `alpha` is not in (0, 2).
    Relaxation,
    /// `rho_update_ratio` is not finite and above 1.
    RhoUpdateRatio,
}

impl fmt::Display for AdmmSettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MaxIter => write!(f, "max_iter must be at least 1"),
            Self::CheckInterval => write!(f, "check_interval must be at least 1"),
            Self::NotPositive(name) => write!(f, "`{name}` must be finite and positive"),
            Self::Relaxation => write!(f, "alpha must lie in (0, 2)"),
            Self::RhoUpdateRatio => write!(f, "rho_update_ratio must be finite and above 1"),
        }
    }
}

impl core::error::Error for AdmmSettingsError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_fields_are_named() {
        assert_eq!(AdmmSettings::default().validate(), Ok(()));
        let s = AdmmSettings {
            alpha: 2.0,
            ..AdmmSettings::DEFAULT
        };
        assert_eq!(s.validate(), Err(AdmmSettingsError::Relaxation));
        let s = AdmmSettings {
            rho: f32::NAN,
            ..AdmmSettings::DEFAULT
        };
        assert_eq!(s.validate(), Err(AdmmSettingsError::NotPositive("rho")));
        let s = AdmmSettings {
            check_interval: 0,
            ..AdmmSettings::DEFAULT
        };
        assert_eq!(s.validate(), Err(AdmmSettingsError::CheckInterval));
    }
}
