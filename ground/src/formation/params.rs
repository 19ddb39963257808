//! The scenario's `[ga]` section: settings of the formation search, their
//! defaults and their validation.

use std::fmt;

use serde::{Deserialize, Serialize};

/// The scenario's `[ga]` section: the search's settings, with defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaParams {
    /// Individuals per generation (≥ 2). Default 30.
    pub population: usize,
    /// Generation limit. Default 500.
    pub generations: usize,
    /// Probability that each gene (one coordinate of one drone) mutates,
    /// in [0, 1]. Default 0.1.
    pub mutation_rate: f64,
    /// Probability that a child mixes two parents rather than copying one,
    /// in [0, 1]. Default 0.9.
    pub crossover_rate: f64,
    /// Best individuals copied unchanged into the next generation
    /// (< population). Default 2.
    pub elitism: usize,
    /// Individuals compared per tournament selection (1..=population).
    /// Default 3.
    pub tournament_size: usize,
    /// λ_d, weight of the shape change (≥ 0). Default 1.
    pub shape_weight: f64,
    /// λ_sa, weight of the segment-separation penalty (> 0). Default 1.
    pub safety_weight: f64,
    /// Seed of the random generator. Default 1.
    pub seed: u64,
    /// Largest spacing of the search grid (m, > 0). Default 0.01.
    pub grid_step: f64,
    /// Stop after this many generations without improvement of the best
    /// fitness; 0 never stops early. Default 100.
    pub convergence_generations: usize,
    /// Redraw the population when its best is still unsafe after this many
    /// generations without improvement; 0 never restarts. Default 25.
    pub restart_generations: usize,
    /// Wall-clock limit of the search (s, > 0; `inf` allowed). A search
    /// stopped by it is no longer reproducible. Default 10.
    pub time_limit_s: f64,
    /// Put the projection (slots clamped into the box) and mutations of it
    /// into the first population, and return the projection at once when it
    /// is safe. Default true.
    pub seed_projection: bool,
    /// Finish the best individual with a deterministic grid local search.
    /// Default true.
    pub local_search: bool,
}

impl Default for GaParams {
    fn default() -> Self {
        Self {
            population: 30,
            generations: 500,
            mutation_rate: 0.1,
            crossover_rate: 0.9,
            elitism: 2,
            tournament_size: 3,
            shape_weight: 1.0,
            safety_weight: 1.0,
            seed: 1,
            grid_step: 0.01,
            convergence_generations: 100,
            restart_generations: 25,
            time_limit_s: 10.0,
            seed_projection: true,
            local_search: true,
        }
    }
}

/// A `[ga]` setting outside its range.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InvalidParam {
    /// The field, as written in the scenario (`ga.population`).
    pub field: &'static str,
    /// Its value, formatted.
    pub value: String,
    /// The rule it breaks.
    pub rule: &'static str,
}

impl fmt::Display for InvalidParam {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.field, self.value, self.rule)
    }
}

impl std::error::Error for InvalidParam {}

impl GaParams {
    /// Checks every setting; the error names the first bad field.
    pub fn validate(&self) -> Result<(), InvalidParam> {
        fn bad(field: &'static str, value: impl fmt::Display, rule: &'static str) -> InvalidParam {
            InvalidParam {
                field,
                value: value.to_string(),
                rule,
            }
        }
        let unit = |field, x: f64| {
            if (0.0..=1.0).contains(&x) {
                Ok(())
            } else {
                Err(bad(field, x, "must be within [0, 1]"))
            }
        };
        if self.population < 2 {
            return Err(bad("ga.population", self.population, "must be at least 2"));
        }
        unit("ga.mutation_rate", self.mutation_rate)?;
        unit("ga.crossover_rate", self.crossover_rate)?;
        if self.elitism >= self.population {
            return Err(bad(
                "ga.elitism",
                self.elitism,
                "must be less than ga.population",
            ));
        }
        if self.tournament_size == 0 || self.tournament_size > self.population {
            return Err(bad(
                "ga.tournament_size",
                self.tournament_size,
                "must be within 1..=ga.population",
            ));
        }
        if !(self.shape_weight.is_finite() && self.shape_weight >= 0.0) {
            return Err(bad(
                "ga.shape_weight",
                self.shape_weight,
                "must be finite and ≥ 0",
            ));
        }
        if !(self.safety_weight.is_finite() && self.safety_weight > 0.0) {
            return Err(bad(
                "ga.safety_weight",
                self.safety_weight,
                "must be finite and > 0",
            ));
        }
        if !(self.grid_step.is_finite() && self.grid_step > 0.0) {
            return Err(bad(
                "ga.grid_step",
                self.grid_step,
                "must be finite and > 0",
            ));
        }
        if self.time_limit_s.is_nan() || self.time_limit_s <= 0.0 {
            return Err(bad("ga.time_limit_s", self.time_limit_s, "must be > 0"));
        }
        Ok(())
    }
}
