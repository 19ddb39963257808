//! What `sitl sweep` flies, checked and planned once ([`Sweep`]): the
//! type the runs ([`super`]) and their statistics ([`super::stats`]) share.

use crate::options::RunOptions;
use crate::plans::GroundPlan;

/// Everything a sweep needs, checked.
pub struct Sweep {
    /// The plan, made once.
    pub ground: GroundPlan,
    /// Run options of run 0 (the world's seed is set per run).
    pub opts: RunOptions,
    /// Number of runs.
    pub runs: usize,
    /// Seed of run 0.
    pub seed: u64,
    /// Worker threads.
    pub jobs: usize,
    /// `--crash random`: every run crashes one companion computer, drone
    /// and time drawn from the run's seed ([`crate::sweep::random_crash`]).
    pub random_crash: bool,
}
