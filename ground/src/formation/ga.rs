//! Genetic search for the formation at the narrowest point, G_k,min.
//!
//! The chromosome and the fitness F are described in [`super::fitness`].
//! Operators: tournament selection, uniform crossover by drone, per-gene
//! mutation (a small step of 1–32 grid cells, a uniform redraw, a snap to
//! the projection, or for l a mirror of the displacement about the slot),
//! elitism. A population whose best is still unsafe after
//! `restart_generations` stalled generations is drawn afresh. When the
//! projection itself is safe it is the proven optimum (no configuration
//! changes the shape less) and is returned without a search. The best
//! individual found is finished by a deterministic local search on the grid,
//! and the result is checked by [`super::check`] before it is handed on.
//!
//! Everything is seeded (PCG32): the same problem and parameters give the
//! same configuration, bit for bit, unless the time limit cuts the search
//! short.

use std::fmt;
use std::time::Instant;

use serde::Serialize;

use super::check::{check_configuration, CheckError, CheckReport};
use super::fitness::{Bounds, Fitness, Space};
use super::params::{GaParams, InvalidParam};
use super::problem::Problem;
use crate::rng::Pcg32;

/// Why the search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The projection of the slots into the box is safe, hence optimal.
    ProjectionOptimal,
    /// The generation limit was reached.
    Generations,
    /// No improvement for `convergence_generations` generations.
    Converged,
    /// The time limit was reached.
    TimeLimit,
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::ProjectionOptimal => "projection is safe, hence optimal",
            Self::Generations => "generation limit",
            Self::Converged => "converged",
            Self::TimeLimit => "time limit",
        })
    }
}

/// A checked configuration and how the search got there.
#[derive(Debug, Clone, PartialEq)]
pub struct GaOutcome {
    /// G_k,min = [h, l] per drone (m).
    pub narrowest: Vec<[f64; 2]>,
    /// Fitness F of `narrowest` (the penalty is 0, so F = −λ_d·shape_cost).
    pub fitness: f64,
    /// Σ_k ‖G_k,min − S_k‖ (m).
    pub shape_cost: f64,
    /// Generations run.
    pub generations: usize,
    /// Fitness evaluations (full or incremental).
    pub evaluations: u64,
    /// Why the search stopped.
    pub stop: StopReason,
    /// Wall-clock time of the search, check included (s).
    pub solve_s: f64,
    /// The independent check's figures.
    pub report: CheckReport,
}

/// Why the search could not hand on a configuration.
#[derive(Debug, Clone, PartialEq)]
pub enum SearchError {
    /// A `[ga]` setting is out of range.
    Params(InvalidParam),
    /// The best configuration found fails the safety check.
    Unsafe {
        /// The first rule it breaks.
        reason: CheckError,
        /// The best candidate G_k,min found (unsafe: never to be flown).
        candidate: Vec<[f64; 2]>,
        /// Generations run.
        generations: usize,
        /// Why the search stopped.
        stop: StopReason,
        /// Upper bound on the drones that fit (see [`Problem::capacity`]).
        capacity: usize,
        /// Number of drones.
        drones: usize,
        /// Box width 2·d_safe (m).
        width: f64,
        /// Box length l_max (m).
        length: f64,
        /// Separation threshold (m).
        threshold: f64,
    },
}

impl fmt::Display for SearchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Params(e) => e.fmt(f),
            Self::Unsafe {
                reason,
                candidate: _,
                generations,
                stop,
                capacity,
                drones,
                width,
                length,
                threshold,
            } => write!(
                f,
                "no safe formation found for {drones} drones in the {width:.3} m × {length:.3} m \
                 box (2·d_safe × l_max) with {threshold:.3} m separation after {generations} \
                 generations ({stop}); best candidate: {reason}. The area bound allows at most \
                 {capacity} drones, so the box may simply be too small for the segments: widen \
                 the corridor, raise max_longitudinal, or search longer (ga.generations, \
                 ga.population)"
            ),
        }
    }
}

impl std::error::Error for SearchError {}

impl From<InvalidParam> for SearchError {
    fn from(e: InvalidParam) -> Self {
        Self::Params(e)
    }
}

/// Runs the search on `problem` and checks its answer.
pub fn search(problem: &Problem, params: &GaParams) -> Result<GaOutcome, SearchError> {
    params.validate()?;
    let start = Instant::now();
    let mut search = Search::new(problem, params);
    let (mut genes, generations, stop) = search.run(start);
    if params.local_search && stop != StopReason::ProjectionOptimal {
        search.local_search(&mut genes);
    }
    let narrowest = search.space.decode(&genes);
    let eval = search.fitness.evaluate(&narrowest);
    let unsafe_error = |reason| SearchError::Unsafe {
        reason,
        candidate: narrowest.clone(),
        generations,
        stop,
        capacity: problem.capacity(),
        drones: problem.drones(),
        width: 2.0 * problem.d_safe(),
        length: problem.l_max(),
        threshold: problem.threshold(),
    };
    let report = check_configuration(problem, &narrowest).map_err(unsafe_error)?;
    Ok(GaOutcome {
        narrowest,
        fitness: eval.fitness,
        shape_cost: eval.shape,
        generations,
        evaluations: search.evaluations,
        stop,
        solve_s: start.elapsed().as_secs_f64(),
        report,
    })
}

/// Whether the projection of the slots into the box is safe (and so the
/// optimum).
pub(crate) fn projection_is_safe(problem: &Problem) -> bool {
    check_configuration(problem, &problem.projection()).is_ok()
}

struct Search<'a> {
    params: &'a GaParams,
    space: Space,
    fitness: Fitness,
    rng: Pcg32,
    evaluations: u64,
    drones: usize,
}

/// The stream of the generator, so that other uses of the same seed in the
/// project draw different numbers.
const RNG_STREAM: u64 = 0x6761; // "ga"

impl<'a> Search<'a> {
    fn new(problem: &Problem, params: &'a GaParams) -> Self {
        Self {
            params,
            space: Space::new(problem, params.grid_step),
            fitness: Fitness::new(problem, params),
            rng: Pcg32::new(params.seed, RNG_STREAM),
            evaluations: 0,
            drones: problem.drones(),
        }
    }

    fn projection_genes(&self) -> Vec<u32> {
        self.space.projection.iter().flatten().copied().collect()
    }

    fn mutate_gene(&mut self, genes: &mut [u32], gene: usize) {
        let n = self.space.len(gene);
        let current = genes[gene];
        let (k, axis) = (gene / 2, gene % 2);
        genes[gene] = match self.rng.below(10) {
            // A small step of 1 to 32 cells.
            0..=2 => {
                let step = 1u32 << self.rng.below(6);
                if self.rng.below(2) == 0 {
                    current.saturating_sub(step)
                } else {
                    current.saturating_add(step).min(n - 1)
                }
            }
            // A fresh value anywhere on the axis.
            3..=5 => self.rng.below(n),
            // Back to the projection ("keep l", "only sideways").
            6 | 7 => self.space.projection[k][axis],
            // Mirror the longitudinal displacement about the slot: falling
            // back instead of moving up costs the same shape change, and
            // which of the two leaves room is what the search must find.
            _ if axis == 1 => self.space.reflect_l(k, current),
            _ => self.space.projection[k][axis],
        };
    }

    fn mutate(&mut self, genes: &mut [u32], rate: f64) {
        for gene in 0..genes.len() {
            if self.rng.chance(rate) {
                self.mutate_gene(genes, gene);
            }
        }
    }

    fn evaluate(&mut self, genes: &[u32], pos: &mut [[f64; 2]]) -> f64 {
        self.evaluations += 1;
        self.space.decode_into(genes, pos);
        self.fitness.evaluate(pos).fitness
    }

    fn tournament(&mut self, fitness: &[f64]) -> usize {
        let mut best = self.rng.below(fitness.len() as u32) as usize;
        for _ in 1..self.params.tournament_size {
            let c = self.rng.below(fitness.len() as u32) as usize;
            if fitness[c] > fitness[best] || (fitness[c] == fitness[best] && c < best) {
                best = c;
            }
        }
        best
    }

    /// Fills the population: with projection seeding, the projection and
    /// mutations of it (half); the rest uniform over the box.
    fn fill_population(&mut self, genes: &mut [u32], projection: &[u32]) {
        let width = 2 * self.drones;
        let seeded = if self.params.seed_projection {
            self.params.population / 2
        } else {
            0
        };
        for (i, ind) in genes.chunks_mut(width).enumerate() {
            if i < seeded {
                ind.copy_from_slice(projection);
                if i > 0 {
                    self.mutate(ind, 0.5);
                }
            } else {
                for (gene, g) in ind.iter_mut().enumerate() {
                    *g = self.rng.below(self.space.len(gene));
                }
            }
        }
    }

    /// The genetic loop. Returns the best genes ever seen, the generations
    /// run and why it stopped.
    ///
    /// A population whose best is still unsafe after `restart_generations`
    /// generations without improvement is drawn afresh (the best ever is
    /// kept aside): a converged population rarely leaves a trap in which
    /// two drones block each other's way.
    fn run(&mut self, start: Instant) -> (Vec<u32>, usize, StopReason) {
        let p = self.params;
        let width = 2 * self.drones;
        let mut pos = vec![[0.0; 2]; self.drones];
        let projection = self.projection_genes();
        if p.seed_projection {
            self.space.decode_into(&projection, &mut pos);
            self.evaluations += 1;
            if self.fitness.evaluate(&pos).penalty == 0.0 {
                return (projection, 0, StopReason::ProjectionOptimal);
            }
        }
        let mut genes = vec![0u32; p.population * width];
        let mut fitness = vec![0.0; p.population];
        self.fill_population(&mut genes, &projection);
        for (ind, f) in genes.chunks(width).zip(fitness.iter_mut()) {
            *f = self.evaluate(ind, &mut pos);
        }
        let (best_i, mut best_fitness) = argmax(&fitness);
        let mut best_genes = genes[best_i * width..(best_i + 1) * width].to_vec();
        self.space.decode_into(&best_genes, &mut pos);
        let mut best_safe = self.fitness.evaluate(&pos).penalty == 0.0;
        let mut last_improvement = 0;
        let mut next = genes.clone();
        let mut next_fitness = fitness.clone();
        let mut order: Vec<usize> = (0..p.population).collect();
        let mut child = vec![0u32; width];
        let mut generation = 0;
        let stop = loop {
            if generation >= p.generations {
                break StopReason::Generations;
            }
            if start.elapsed().as_secs_f64() >= p.time_limit_s {
                break StopReason::TimeLimit;
            }
            generation += 1;
            order.sort_by(|&a, &b| fitness[b].total_cmp(&fitness[a]).then(a.cmp(&b)));
            for (slot, &i) in order.iter().take(p.elitism).enumerate() {
                next[slot * width..(slot + 1) * width]
                    .copy_from_slice(&genes[i * width..(i + 1) * width]);
                next_fitness[slot] = fitness[i];
            }
            for slot in p.elitism..p.population {
                let a = self.tournament(&fitness);
                child.copy_from_slice(&genes[a * width..(a + 1) * width]);
                if self.rng.chance(p.crossover_rate) {
                    let b = self.tournament(&fitness);
                    for k in 0..self.drones {
                        if self.rng.below(2) == 1 {
                            child[2 * k] = genes[b * width + 2 * k];
                            child[2 * k + 1] = genes[b * width + 2 * k + 1];
                        }
                    }
                }
                self.mutate(&mut child, p.mutation_rate);
                next_fitness[slot] = self.evaluate(&child, &mut pos);
                next[slot * width..(slot + 1) * width].copy_from_slice(&child);
            }
            std::mem::swap(&mut genes, &mut next);
            std::mem::swap(&mut fitness, &mut next_fitness);
            let (i, f) = argmax(&fitness);
            if f > best_fitness + 1e-12 * best_fitness.abs().max(1.0) {
                best_fitness = f;
                best_genes.copy_from_slice(&genes[i * width..(i + 1) * width]);
                self.space.decode_into(&best_genes, &mut pos);
                best_safe = self.fitness.evaluate(&pos).penalty == 0.0;
                last_improvement = generation;
            }
            let stall = generation - last_improvement;
            if best_safe && p.convergence_generations > 0 && stall >= p.convergence_generations {
                break StopReason::Converged;
            }
            if !best_safe && p.restart_generations > 0 && stall >= p.restart_generations {
                self.fill_population(&mut genes, &projection);
                for (ind, f) in genes.chunks(width).zip(fitness.iter_mut()) {
                    *f = self.evaluate(ind, &mut pos);
                }
                last_improvement = generation;
            }
        };
        (best_genes, generation, stop)
    }

    /// Deterministic first-improvement hill climbing on the grid: moves one
    /// drone at a time by 2^m cells (m = 6 … 0) in the eight directions, or
    /// snaps a coordinate to the projection, while F improves.
    fn local_search(&mut self, genes: &mut [u32]) {
        let mut pos = self.space.decode(genes);
        let mut bounds: Vec<Bounds> = pos
            .iter()
            .zip(&self.fitness.slots)
            .map(|(g, s)| Bounds::of(*s, *g))
            .collect();
        let (ws, wa) = (self.fitness.shape_weight, self.fitness.safety_weight);
        let score = |(shape, penalty): (f64, f64)| -ws * shape - wa * 2.0 * penalty;
        const MAX_PASSES: usize = 200;
        for _ in 0..MAX_PASSES {
            let mut improved = false;
            for k in 0..self.drones {
                let (nh, nl) = (self.space.len(2 * k), self.space.len(2 * k + 1));
                let mut current = score(self.fitness.drone_terms(k, pos[k], &pos, &bounds));
                self.evaluations += 1;
                let mut candidates: Vec<[u32; 2]> = Vec::with_capacity(8 * 7 + 4);
                let [ph, pl] = self.space.projection[k];
                loop {
                    let (ih, il) = (genes[2 * k], genes[2 * k + 1]);
                    candidates.clear();
                    let mirrored = self.space.reflect_l(k, il);
                    candidates.extend([[ph, pl], [ph, il], [ih, pl], [ih, mirrored]]);
                    for m in (0..7).rev() {
                        let s = 1i64 << m;
                        for (dh, dl) in [
                            (-1, -1),
                            (-1, 0),
                            (-1, 1),
                            (0, -1),
                            (0, 1),
                            (1, -1),
                            (1, 0),
                            (1, 1),
                        ] {
                            let h = i64::from(ih) + dh * s;
                            let l = i64::from(il) + dl * s;
                            if (0..i64::from(nh)).contains(&h) && (0..i64::from(nl)).contains(&l) {
                                candidates.push([h as u32, l as u32]);
                            }
                        }
                    }
                    let mut moved = false;
                    for &[h, l] in &candidates {
                        if [h, l] == [ih, il] {
                            continue;
                        }
                        let g = self.space.point(k, h, l);
                        self.evaluations += 1;
                        let f = score(self.fitness.drone_terms(k, g, &pos, &bounds));
                        if f > current + 1e-12 * current.abs().max(1.0) {
                            current = f;
                            genes[2 * k] = h;
                            genes[2 * k + 1] = l;
                            pos[k] = g;
                            bounds[k] = Bounds::of(self.fitness.slots[k], g);
                            moved = true;
                            improved = true;
                            break;
                        }
                    }
                    if !moved {
                        break;
                    }
                }
            }
            if !improved {
                break;
            }
        }
    }
}

/// Index and value of the largest element; the first one on ties.
fn argmax(values: &[f64]) -> (usize, f64) {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] {
            best = i;
        }
    }
    (best, values[best])
}
