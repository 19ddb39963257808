//! How high d_safe can go: the margin's upper bound from proofs on slices
//! of its range.
//!
//! The bounds of [`bounds`](super::bounds) cap d_safe by geometry and by
//! the incumbent's budget, each loose in its own way, and the relaxation
//! keeps the largest margin they allow at almost no smoothness: λ_safe
//! times the excess is lost from every node's bound. But a slice [r, hi]
//! of the range is often easy to rule out on its own. Its bounds are
//! derived again with d_safe at least r and at most hi: the budget of a
//! trajectory that keeps at most hi is smaller than at the old d_max, so
//! the boxes shrink, and obstacles grown by r block or wall more. Those
//! bounds alone may prove the slice empty; otherwise its model, with no
//! objective, is solved to its root node, where HiGHS's presolve,
//! propagation and cuts often prove it infeasible. Each slice proven
//! empty lowers d_max to its floor, from the top down; a slice that is
//! not proven is tried again half as deep. See docs/method.md, item 5f.
//!
//! Exact: the bounds of a slice keep every trajectory of the slice whose
//! objective is at most the incumbent's (they cut none of them, item 5b),
//! and so does its model; an empty slice means that every trajectory with
//! J ≤ U, every optimum among them, keeps less than r.

use std::time::Instant;

use highs::{HighsModelStatus, Sense};

use super::bounds::Bounds;
use super::highs_ffi;
use super::model::{set, without_weights, Built, MilpError, FEASIBILITY_TOL};
use crate::scenario::Scenario;

/// Slices tried, at most.
pub(super) const SLICES: usize = 6;

/// The first slice is this share of the range between the floor and
/// d_max, from the top; each slice not proven empty halves the next one's
/// share.
pub(super) const DEPTH: f64 = 0.3;

/// The descent stops when a slice would be thinner than this, m: the bound
/// it could gain is λ_safe times this.
pub(super) const RESOLUTION_M: f64 = 0.02;

/// LP iterations one root-node probe may take. A work limit rather than a
/// time limit, so that every run of one scenario probes the same way (a
/// time limit would make the bound, and with it the optimum HiGHS returns
/// among ties, depend on the machine's load).
pub(super) const PROBE_LP_ITERATIONS: u32 = 500;

/// LP iterations all the probes of one descent may take: the descent's
/// budget, a work limit for the same reason. Its share of the time budget
/// (the caller's `deadline`) is only a guard for a machine far slower than
/// the one the figures were measured on.
pub(super) const TOTAL_LP_ITERATIONS: u32 = 2500;

/// How a slice [r, hi] of d_safe's range stands before its root node:
/// `Ok(None)` when its bounds alone prove it empty, else those bounds.
pub(super) type Slice<'a> = dyn Fn(f64, f64) -> Result<Option<Bounds>, MilpError> + 'a;

/// The result of the descent: the new upper bound on d_safe (the old one
/// when no slice was proven empty) and how many slices were tried.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Ceiling {
    pub d_max: f64,
    pub slices: usize,
}

/// The descent runs only where what it can add to every node's bound,
/// λ_safe·(d_max − floor), is at least this share of the incumbent's |U|.
/// On paper-corridor the range is under 0.25 m (at most 25 of U = 248.3),
/// its search takes 3 nodes, and two slices that were not proven added
/// 0.1 s to a 0.2 s solve.
pub(super) const MIN_GAIN_SHARE: f64 = 0.1;

/// Lowers `d_max` towards `floor` (a margin some trajectory keeps, the
/// incumbent's, whose objective is `u`) slice by slice: `slice` derives a
/// slice's bounds, `build` its model. No probe starts after `deadline`.
pub(super) fn ceiling(
    scenario: &Scenario,
    (floor, d_max, u): (f64, f64, f64),
    slice: &Slice,
    build: &dyn Fn(&Scenario, &Bounds) -> Result<Built, MilpError>,
    threads: u32,
    deadline: Instant,
) -> Result<Ceiling, MilpError> {
    if scenario.milp.safety_weight * (d_max - floor) < MIN_GAIN_SHARE * u.abs() {
        return Ok(Ceiling { d_max, slices: 0 });
    }
    let plain = without_weights(scenario);
    let mut hi = d_max;
    let mut share = DEPTH;
    let mut slices = 0;
    let mut work = 0;
    while slices < SLICES && work < TOTAL_LP_ITERATIONS && share * (hi - floor) > RESOLUTION_M {
        let Some(left) = deadline.checked_duration_since(Instant::now()) else {
            break;
        };
        let r = hi - share * (hi - floor);
        slices += 1;
        let empty = match slice(r, hi)? {
            None => true,
            Some(b) => {
                let limit = PROBE_LP_ITERATIONS.min(TOTAL_LP_ITERATIONS - work);
                let (infeasible, iterations) =
                    root_infeasible(&plain, &b, build, (threads, limit), left.as_secs_f64())?;
                work += iterations.max(1);
                infeasible
            }
        };
        if empty {
            hi = r;
        } else {
            share /= 2.0;
        }
    }
    Ok(Ceiling { d_max: hi, slices })
}

/// Whether HiGHS proves the model `build` makes of `b` infeasible within
/// its root node, `limit` LP iterations and `time_s`, and the LP
/// iterations it took.
fn root_infeasible(
    plain: &Scenario,
    b: &Bounds,
    build: &dyn Fn(&Scenario, &Bounds) -> Result<Built, MilpError>,
    (threads, limit): (u32, u32),
    time_s: f64,
) -> Result<(bool, u32), MilpError> {
    let (pb, ..) = build(plain, b)?;
    let mut model = pb
        .try_optimise(Sense::Minimise)
        .map_err(|s| MilpError::Solver(format!("model rejected ({s:?})")))?;
    model.make_quiet();
    set(&mut model, "time_limit", time_s)?;
    set(&mut model, "mip_max_nodes", 1)?;
    set(&mut model, "threads", threads as i32)?;
    set(&mut model, "primal_feasibility_tolerance", FEASIBILITY_TOL)?;
    set(&mut model, "mip_feasibility_tolerance", FEASIBILITY_TOL)?;
    highs_ffi::limit_lp_iterations(&mut model, limit).map_err(MilpError::Solver)?;
    let solved = model
        .try_solve()
        .map_err(|s| MilpError::Solver(format!("run failed ({s:?})")))?;
    let iterations = u32::try_from(solved.simplex_iteration_count().max(0)).unwrap_or(u32::MAX);
    Ok((solved.status() == HighsModelStatus::Infeasible, iterations))
}
