//! The HiGHS calls the safe `highs` crate does not wrap.
//!
//! `unsafe` is confined here: each call passes a pointer the `highs` crate
//! owns and keeps alive for the duration of the call, and a NUL-terminated
//! string we own.

use std::ffi::CString;
use std::path::Path;

/// Writes the model (as passed to HiGHS) to `path`; the format follows the
/// extension (`.mps`, `.lp`).
pub fn write_model(model: &mut highs::Model, path: &Path) -> Result<(), String> {
    let name = path
        .to_str()
        .ok_or_else(|| format!("{}: path is not UTF-8", path.display()))?;
    let c_name = CString::new(name).map_err(|_| format!("{name}: path contains NUL"))?;
    // SAFETY: `model` owns a live Highs instance; `c_name` outlives the call.
    let status = unsafe { highs_sys::Highs_writeModel(model.as_mut_ptr(), c_name.as_ptr()) };
    if status == highs_sys::STATUS_ERROR {
        return Err(format!("{name}: HiGHS could not write the model"));
    }
    Ok(())
}

/// Branch-and-bound nodes of a finished MIP solve (0 for an LP).
pub fn node_count(model: &highs::SolvedModel) -> i64 {
    let mut nodes: i64 = 0;
    // SAFETY: `model` owns a live Highs instance; the name is a static C
    // string; `nodes` is a valid out-pointer for an int64 info value.
    let status = unsafe {
        highs_sys::Highs_getInt64InfoValue(model.as_ptr(), c"mip_node_count".as_ptr(), &mut nodes)
    };
    if status == highs_sys::STATUS_ERROR {
        0
    } else {
        nodes
    }
}

/// Stops `model`'s MIP solve once its LP iterations reach `limit`, at
/// HiGHS's next check of its limits: a work limit that, unlike a time
/// limit, ends every run of one model at the same point. The solve then
/// reports `ReachedInterrupt`.
pub fn limit_lp_iterations(model: &mut highs::Model, limit: u32) -> Result<(), String> {
    // SAFETY: `model` owns a live Highs instance. The callback is a plain
    // function; its user data is the limit itself carried in the pointer's
    // value, never dereferenced, so nothing has to outlive the call.
    let status = unsafe {
        let h = model.as_mut_ptr();
        let set = highs_sys::Highs_setCallback(
            h,
            Some(interrupt_at_lp_iterations),
            limit as usize as *mut std::ffi::c_void,
        );
        if set == highs_sys::STATUS_ERROR {
            set
        } else {
            highs_sys::Highs_startCallback(h, highs_sys::kHighsCallbackMipInterrupt)
        }
    };
    if status == highs_sys::STATUS_ERROR {
        return Err("HiGHS refused the interrupt callback".into());
    }
    Ok(())
}

/// The callback of [`limit_lp_iterations`].
unsafe extern "C" fn interrupt_at_lp_iterations(
    callback_type: std::ffi::c_int,
    _message: *const std::ffi::c_char,
    out: *const highs_sys::HighsCallbackDataOut,
    input: *mut highs_sys::HighsCallbackDataIn,
    limit: *mut std::ffi::c_void,
) {
    if callback_type != highs_sys::kHighsCallbackMipInterrupt as std::ffi::c_int
        || out.is_null()
        || input.is_null()
    {
        return;
    }
    // SAFETY: HiGHS passes valid data pointers for the duration of the call
    // (checked non-null above).
    unsafe {
        if (*out).mip_total_lp_iterations >= limit as usize as i64 {
            (*input).user_interrupt = 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use highs::{HighsModelStatus, RowProblem, Sense};

    /// A multi-dimensional knapsack: 40 binaries, 15 random rows.
    fn knapsack() -> highs::Model {
        let mut rng = SplitMix64(7);
        let mut pb = RowProblem::default();
        let x: Vec<_> = (0..40)
            .map(|_| pb.add_integer_column(-(1.0 + 9.0 * rng.unit()), 0..=1))
            .collect();
        for _ in 0..15 {
            let row: Vec<_> = x.iter().map(|&c| (c, 1.0 + 9.0 * rng.unit())).collect();
            pb.add_row(..=60.0, row);
        }
        let mut model = pb.optimise(Sense::Minimise);
        model.make_quiet();
        model.set_option("threads", 1);
        model
    }

    /// Without a limit the knapsack takes more than 50 LP iterations; with
    /// the limit at 10 it stops early, reports the interrupt, and stops at
    /// the same count on every run: the work limit is deterministic.
    #[test]
    fn a_solve_stops_at_its_lp_iterations_and_at_the_same_point_every_time() {
        let full = knapsack().solve();
        assert_eq!(full.status(), HighsModelStatus::Optimal);
        assert!(
            full.simplex_iteration_count() > 50,
            "{}",
            full.simplex_iteration_count()
        );
        let limited: Vec<(HighsModelStatus, i64)> = (0..2)
            .map(|_| {
                let mut m = knapsack();
                limit_lp_iterations(&mut m, 10).expect("the callback is accepted");
                let s = m.solve();
                (s.status(), s.simplex_iteration_count())
            })
            .collect();
        assert_eq!(limited[0].0, HighsModelStatus::ReachedInterrupt);
        assert!(
            limited[0].1 >= 10 && limited[0].1 < full.simplex_iteration_count(),
            "{limited:?}"
        );
        assert_eq!(limited[0], limited[1]);
    }
}
