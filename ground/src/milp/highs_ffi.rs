//! The two HiGHS calls the safe `highs` crate does not wrap.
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
