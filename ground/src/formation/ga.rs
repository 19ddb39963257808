//! Genetic search for the formation at the narrowest point, G_k,min.
//!
//! Encoding: a chromosome holds, for every drone, two indices into that
//! drone's own sorted tables of allowed h and l values: a uniform grid of
//! step ≤ `grid_step` over [−d_safe, d_safe] and [0, l_max], plus the
//! drone's projection (its slot clamped into the box) so that "move
//! sideways only, keep l" and "stay put" are exactly representable.
//!
//! Fitness (larger is better):
//! F = −λ_d Σ_k ‖G_k − S_k‖ − λ_sa Σ_k Σ_k'≠k κ(λ(E_k, E_k')),
//! with λ the exact segment distance and κ(λ) = 0 for λ ≥ c (the separation
//! threshold), else B·(1 + (c − λ)/c), where B bounds the shape term of any
//! configuration (each slot's distance to its farthest box corner). The
//! jump B makes every safe configuration fitter than every unsafe one
//! whenever λ_sa ≥ λ_d/2; the slope ranks unsafe ones by how unsafe.
//!
//! Operators: tournament selection, uniform crossover by drone, per-gene
//! mutation (a small step of 1–32 grid cells, a uniform redraw, or a snap to
//! the projection), elitism. When the projection itself is safe it is the
//! proven optimum (no configuration changes the shape less) and is returned
//! without a search. The best individual found is finished by a
//! deterministic local search on the grid. Everything is seeded: the same
//! problem and parameters give the same configuration, bit for bit, unless
//! the time limit cuts the search short.

use std::fmt;
use std::time::Instant;

use onboard::geometry::{distance_2d, segment_segment_distance_2d};
use serde::{Deserialize, Serialize};

use super::check::{check_configuration, CheckError, CheckReport};
use super::problem::{Problem, TOLERANCE};
use super::rng::Pcg32;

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
            return Err(bad("ga.elitism", self.elitism, "must be less than ga.population"));
        }
        if self.tournament_size == 0 || self.tournament_size > self.population {
            return Err(bad(
                "ga.tournament_size",
                self.tournament_size,
                "must be within 1..=ga.population",
            ));
        }
        if !(self.shape_weight.is_finite() && self.shape_weight >= 0.0) {
            return Err(bad("ga.shape_weight", self.shape_weight, "must be finite and ≥ 0"));
        }
        if !(self.safety_weight.is_finite() && self.safety_weight > 0.0) {
            return Err(bad("ga.safety_weight", self.safety_weight, "must be finite and > 0"));
        }
        if !(self.grid_step.is_finite() && self.grid_step > 0.0) {
            return Err(bad("ga.grid_step", self.grid_step, "must be finite and > 0"));
        }
        if self.time_limit_s.is_nan() || self.time_limit_s <= 0.0 {
            return Err(bad("ga.time_limit_s", self.time_limit_s, "must be > 0"));
        }
        Ok(())
    }
}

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

/// The per-drone value tables that genes index.
pub(crate) struct Space {
    /// h values per drone, ascending.
    h: Vec<Vec<f64>>,
    /// l values per drone, ascending.
    l: Vec<Vec<f64>>,
    /// Index of each drone's projection in its tables.
    projection: Vec<[u32; 2]>,
}

fn axis(lo: f64, hi: f64, step: f64, extra: f64) -> (Vec<f64>, u32) {
    let cells = ((hi - lo) / step).ceil().max(0.0) as usize;
    let mut values: Vec<f64> = if cells == 0 {
        vec![lo]
    } else {
        (0..=cells)
            .map(|j| {
                if j == cells {
                    hi
                } else {
                    lo + (hi - lo) * (j as f64 / cells as f64)
                }
            })
            .collect()
    };
    let at = values.partition_point(|&v| v < extra);
    if values.get(at) != Some(&extra) {
        values.insert(at, extra);
    }
    (values, at as u32)
}

impl Space {
    pub(crate) fn new(problem: &Problem, step: f64) -> Self {
        let d = problem.d_safe();
        let mut space = Self {
            h: vec![],
            l: vec![],
            projection: vec![],
        };
        for p in problem.projection() {
            let (h, ih) = axis(-d, d, step, p[0]);
            let (l, il) = axis(0.0, problem.l_max(), step, p[1]);
            space.h.push(h);
            space.l.push(l);
            space.projection.push([ih, il]);
        }
        space
    }

    /// Drone k's tables of h and l values.
    pub(crate) fn values(&self, k: usize) -> (&[f64], &[f64]) {
        (&self.h[k], &self.l[k])
    }

    fn len(&self, gene: usize) -> u32 {
        let (k, axis) = (gene / 2, gene % 2);
        (if axis == 0 { &self.h[k] } else { &self.l[k] }).len() as u32
    }

    pub(crate) fn decode(&self, genes: &[u32]) -> Vec<[f64; 2]> {
        let mut out = vec![[0.0; 2]; self.h.len()];
        self.decode_into(genes, &mut out);
        out
    }

    fn decode_into(&self, genes: &[u32], out: &mut [[f64; 2]]) {
        for (k, g) in out.iter_mut().enumerate() {
            *g = self.point(k, genes[2 * k], genes[2 * k + 1]);
        }
    }

    fn point(&self, k: usize, ih: u32, il: u32) -> [f64; 2] {
        [self.h[k][ih as usize], self.l[k][il as usize]]
    }
}

/// The fitness function and its pieces.
pub(crate) struct Fitness {
    slots: Vec<[f64; 2]>,
    threshold: f64,
    /// B: the penalty jump, an upper bound on any configuration's shape term.
    jump: f64,
    shape_weight: f64,
    safety_weight: f64,
}

/// One evaluation: F and its two terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Eval {
    pub(crate) fitness: f64,
    pub(crate) shape: f64,
    /// Σ over unordered pairs of κ.
    pub(crate) penalty: f64,
}

/// Axis-aligned bounds of a segment: a cheap lower bound on segment distance.
#[derive(Clone, Copy)]
struct Bounds {
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Bounds {
    fn of(a: [f64; 2], b: [f64; 2]) -> Self {
        Self {
            lo: [a[0].min(b[0]), a[1].min(b[1])],
            hi: [a[0].max(b[0]), a[1].max(b[1])],
        }
    }

    fn gap2(&self, o: &Self) -> f64 {
        let dx = (o.lo[0] - self.hi[0]).max(self.lo[0] - o.hi[0]).max(0.0);
        let dy = (o.lo[1] - self.hi[1]).max(self.lo[1] - o.hi[1]).max(0.0);
        dx * dx + dy * dy
    }
}

impl Fitness {
    pub(crate) fn new(problem: &Problem, params: &GaParams) -> Self {
        let (d, l) = (problem.d_safe(), problem.l_max());
        let jump = problem
            .slots()
            .iter()
            .map(|s| {
                [[-d, 0.0], [d, 0.0], [-d, l], [d, l]]
                    .iter()
                    .map(|c| distance_2d(*s, *c))
                    .fold(0.0, f64::max)
            })
            .sum::<f64>()
            .max(1.0);
        Self {
            slots: problem.slots().to_vec(),
            threshold: problem.threshold(),
            jump,
            shape_weight: params.shape_weight,
            safety_weight: params.safety_weight,
        }
    }

    /// κ of one pair of segments, given their bounds (skips the exact
    /// distance when the bounds are already far enough apart).
    fn kappa(&self, a: usize, ga: [f64; 2], ba: &Bounds, b: usize, gb: [f64; 2], bb: &Bounds) -> f64 {
        let c = self.threshold;
        if ba.gap2(bb) >= c * c {
            return 0.0;
        }
        let lambda = segment_segment_distance_2d(self.slots[a], ga, self.slots[b], gb);
        if lambda >= c - TOLERANCE {
            0.0
        } else {
            self.jump * (1.0 + (c - lambda) / c)
        }
    }

    fn combine(&self, shape: f64, penalty: f64) -> Eval {
        Eval {
            fitness: -self.shape_weight * shape - self.safety_weight * 2.0 * penalty,
            shape,
            penalty,
        }
    }

    pub(crate) fn evaluate(&self, pos: &[[f64; 2]]) -> Eval {
        let bounds: Vec<Bounds> = pos
            .iter()
            .zip(&self.slots)
            .map(|(g, s)| Bounds::of(*s, *g))
            .collect();
        self.evaluate_with(pos, &bounds)
    }

    fn evaluate_with(&self, pos: &[[f64; 2]], bounds: &[Bounds]) -> Eval {
        let shape: f64 = pos
            .iter()
            .zip(&self.slots)
            .map(|(g, s)| distance_2d(*g, *s))
            .sum();
        let mut penalty = 0.0;
        for a in 0..pos.len() {
            for b in a + 1..pos.len() {
                penalty += self.kappa(a, pos[a], &bounds[a], b, pos[b], &bounds[b]);
            }
        }
        self.combine(shape, penalty)
    }

    /// Drone k's share of the terms: its shape change and the penalty of
    /// every pair it belongs to, with drone k at `gk`.
    fn drone_terms(&self, k: usize, gk: [f64; 2], pos: &[[f64; 2]], bounds: &[Bounds]) -> (f64, f64) {
        let bk = Bounds::of(self.slots[k], gk);
        let mut penalty = 0.0;
        for (j, (gj, bj)) in pos.iter().zip(bounds).enumerate() {
            if j != k {
                penalty += self.kappa(k, gk, &bk, j, *gj, bj);
            }
        }
        (distance_2d(gk, self.slots[k]), penalty)
    }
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
        genes[gene] = match self.rng.below(10) {
            0..=3 => {
                let step = 1u32 << self.rng.below(6);
                if self.rng.below(2) == 0 {
                    current.saturating_sub(step)
                } else {
                    current.saturating_add(step).min(n - 1)
                }
            }
            4..=6 => self.rng.below(n),
            _ => self.space.projection[gene / 2][gene % 2],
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

    /// The genetic loop. Returns the best genes ever seen, the generations
    /// run and why it stopped.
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

        // Initial population: the projection and mutations of it (half), the
        // rest uniform over the box.
        let mut genes = vec![0u32; p.population * width];
        for i in 0..p.population {
            let ind = &mut genes[i * width..(i + 1) * width];
            if p.seed_projection && i < p.population / 2 {
                ind.copy_from_slice(&projection);
                if i > 0 {
                    let mut tmp = ind.to_vec();
                    self.mutate(&mut tmp, 0.5);
                    ind.copy_from_slice(&tmp);
                }
            } else {
                for (gene, g) in ind.iter_mut().enumerate() {
                    *g = self.rng.below(self.space.len(gene));
                }
            }
        }
        let mut fitness = vec![0.0; p.population];
        for i in 0..p.population {
            let ind = genes[i * width..(i + 1) * width].to_vec();
            fitness[i] = self.evaluate(&ind, &mut pos);
        }

        let (mut best_i, _) = argmax(&fitness);
        let mut best_genes = genes[best_i * width..(best_i + 1) * width].to_vec();
        let mut best_fitness = fitness[best_i];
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
            best_i = i;
            if f > best_fitness + 1e-12 * best_fitness.abs().max(1.0) {
                best_fitness = f;
                best_genes.copy_from_slice(&genes[best_i * width..(best_i + 1) * width]);
                last_improvement = generation;
            }
            if p.convergence_generations > 0
                && generation - last_improvement >= p.convergence_generations
            {
                break StopReason::Converged;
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
                let mut candidates: Vec<[u32; 2]> = Vec::with_capacity(8 * 7 + 3);
                let [ph, pl] = self.space.projection[k];
                loop {
                    let (ih, il) = (genes[2 * k], genes[2 * k + 1]);
                    candidates.clear();
                    candidates.extend([[ph, pl], [ph, il], [ih, pl]]);
                    for m in (0..7).rev() {
                        let s = 1i64 << m;
                        for (dh, dl) in [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)] {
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
