//! Formation (temporary stub while developing)
pub mod check;
pub mod ga;
pub mod problem;
mod rng;
