//! The run's progress log: each phase's end on the shared and the wall
//! clock, printed as it happens when verbose and kept for `flight.json`.

use std::time::Instant;

/// A phase and when it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    /// Name.
    pub name: String,
    /// Shared-clock time at its end, s.
    pub sim_s: f64,
    /// Wall-clock time since the start of the run, s.
    pub wall_s: f64,
}

/// Ends phase `name` at shared-clock `sim` s, with a one-line `detail`.
pub fn progress(
    verbose: bool,
    phases: &mut Vec<Phase>,
    wall0: Instant,
    name: &str,
    sim: f64,
    detail: &str,
) {
    let wall = wall0.elapsed().as_secs_f64();
    if verbose {
        eprintln!("[{wall:>7.3} s wall | t = {sim:>7.3} s] {name:<13} {detail}");
    }
    phases.push(Phase {
        name: name.to_string(),
        sim_s: sim,
        wall_s: wall,
    });
}
