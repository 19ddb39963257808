//! The in-flight re-solve as a choice: which solver runs it
//! ([`ResolveMethod`]) and what happens when that one does not converge
//! ([`Fallback`]). The pre-flight solve is always the interior-point
//! method; nothing here changes it.
//!
//! With the defaults a re-solve runs the f32 ADMM ([`AdmmSolver`]), warm
//! from its own last iterate, or from the interior-point method's last
//! solution when it has none yet; if it stops without `Solved`, the
//! interior-point method re-solves (warm, f64, ~50 × the time on the
//! Cortex-M4F), and if that fails too the caller holds its current
//! trajectory.

use super::admm::AdmmSolver;
use super::problem::{QpInput, SetupError};
use super::solver::{QpSolver, Solution, Status};

/// The solver an in-flight re-solve runs first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResolveMethod {
    /// The f64 interior-point method (as pre-flight).
    InteriorPoint,
    /// The f32 ADMM with its cached factor.
    Admm,
}

/// What a re-solve does when its method does not reach `Solved`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fallback {
    /// Re-solve with the interior-point method (warm).
    InteriorPoint,
    /// Give up: the caller keeps (holds) its current trajectory.
    Hold,
}

/// The in-flight re-solve's configuration (`ResolvePath::DEFAULT`: ADMM,
/// falling back to the interior-point method).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ResolvePath {
    /// Tried first.
    pub method: ResolveMethod,
    /// Tried when the first does not converge.
    pub fallback: Fallback,
}

/// Which solver's [`Solution`] a re-solve left to fly, or none.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resolved {
    /// The ADMM's solution (`AdmmSolver::solution`).
    Admm,
    /// The interior-point method's (`QpSolver::solution`); `fell_back`
    /// says the ADMM had been tried first and stopped with that status.
    InteriorPoint {
        /// The ADMM's status when it was tried first.
        fell_back: Option<Status>,
    },
    /// Nothing to fly: hold. The status of the last solver tried.
    Hold(Status),
}

impl ResolvePath {
    /// ADMM, then the interior-point method.
    pub const DEFAULT: Self = Self {
        method: ResolveMethod::Admm,
        fallback: Fallback::InteriorPoint,
    };

    /// Re-solves `input`. `ipm` holds the last interior-point solution
    /// (the pre-flight one) and is the fallback; `admm` keeps its iterate
    /// and factor between calls.
    pub fn resolve(
        &self,
        input: &QpInput,
        ipm: &mut QpSolver,
        admm: &mut AdmmSolver,
    ) -> Result<Resolved, SetupError> {
        let tried = match self.method {
            ResolveMethod::Admm => {
                let st = admm_resolve(input, ipm, admm)?;
                if st == Status::Solved {
                    return Ok(Resolved::Admm);
                }
                Some(st)
            }
            ResolveMethod::InteriorPoint => None,
        };
        let last = match (tried, self.fallback) {
            (Some(st), Fallback::Hold) => return Ok(Resolved::Hold(st)),
            _ => ipm.resolve(input)?,
        };
        Ok(if last.is_ok() {
            Resolved::InteriorPoint { fell_back: tried }
        } else {
            Resolved::Hold(last)
        })
    }

    /// The solution a [`Resolved`] points at.
    pub fn solution<'s>(
        resolved: Resolved,
        ipm: &'s QpSolver,
        admm: &'s AdmmSolver,
    ) -> Option<&'s Solution> {
        match resolved {
            Resolved::Admm => Some(admm.solution()),
            Resolved::InteriorPoint { .. } => Some(ipm.solution()),
            Resolved::Hold(_) => None,
        }
    }
}

impl Default for ResolvePath {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The ADMM warm from its own iterate; the first time (it has none for
/// this layout) warm from the interior-point method's solution.
fn admm_resolve(
    input: &QpInput,
    ipm: &QpSolver,
    admm: &mut AdmmSolver,
) -> Result<Status, SetupError> {
    if admm.has_iterate_for(input) {
        admm.resolve(input)
    } else if ipm.solution().status.is_ok() && ipm.solution().n_waypoints == input.n_waypoints {
        admm.solve_warm(input, ipm.solution())
    } else {
        admm.solve(input)
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;
    use crate::qp::synthetic::Scenario;
    use crate::qp::{build_input, AdmmSettings, Settings};

    fn input() -> QpInput {
        let sc = Scenario::reference();
        let mut inp = QpInput::empty();
        build_input(&sc.view(2), &mut inp).unwrap();
        inp
    }

    #[test]
    fn admm_first_then_warm_from_itself() {
        let inp = input();
        let mut ipm = QpSolver::new(Settings::default()).unwrap();
        ipm.solve(&inp).unwrap();
        let mut admm = AdmmSolver::with_default_settings();
        let path = ResolvePath::DEFAULT;
        let mut moved = inp.clone();
        moved.start[0] += 0.1;
        assert_eq!(
            path.resolve(&moved, &mut ipm, &mut admm),
            Ok(Resolved::Admm)
        );
        assert!(admm.has_iterate_for(&moved));
        let sol = ResolvePath::solution(Resolved::Admm, &ipm, &admm).unwrap();
        assert_eq!(sol.status, Status::Solved);
    }

    #[test]
    fn a_capped_admm_falls_back_or_holds() {
        let inp = input();
        let mut ipm = QpSolver::new(Settings::default()).unwrap();
        ipm.solve(&inp).unwrap();
        let capped = AdmmSettings {
            max_iter: 5,
            ..AdmmSettings::DEFAULT
        };
        let mut admm = AdmmSolver::new(capped).unwrap();
        let r = ResolvePath::DEFAULT
            .resolve(&inp, &mut ipm, &mut admm)
            .unwrap();
        assert_eq!(
            r,
            Resolved::InteriorPoint {
                fell_back: Some(Status::MaxIterations)
            }
        );
        assert_eq!(ipm.solution().status, Status::Solved);
        let hold = ResolvePath {
            method: ResolveMethod::Admm,
            fallback: Fallback::Hold,
        };
        let r = hold.resolve(&inp, &mut ipm, &mut admm).unwrap();
        assert_eq!(r, Resolved::Hold(Status::MaxIterations));
        assert!(ResolvePath::solution(r, &ipm, &admm).is_none());
    }
}
