//! The GA benchmark: the seed's parameter table, timed, with the
//! configuration error measured against a best-known reference.
//!
//! Cases (c_d = 1 m, r_u = 0.16 m):
//! - `paper-4`: the seed's four slots (−2, 2), (−2, 0), (2, 0), (2, 2) with
//!   the seed's d_safe = 0.88 m, l_max = 2 m. The projection is safe, hence
//!   the proven optimum.
//! - `grid-6`: two rows of three, h ∈ {−2, 0, 2}, l ∈ {0, 2}; d_safe = 0.88,
//!   l_max = 3. The side drones must step back or forward past the centre ones.
//! - `grid-8`: two rows of four, h ∈ {−3, −1, 1, 3}, l ∈ {0, 3}; d_safe =
//!   0.88, l_max = 4.5. Only two fit side by side: the outer drones stagger.
//! - `line-4`: a line abreast h ∈ {−3, −1, 1, 3}, l = 0; d_safe = 0.88,
//!   l_max = 2: the outer drones must fall back behind the inner ones.
//! - `grid-32`: eight rows of four, h ∈ {−3, −1, 1, 3}, l = 0, 3, …, 21;
//!   d_safe = 1.5, l_max = 22.5.
//!
//! Configuration error of a run: the mean over drones of the distance from
//! G_k,min to the nearest position that drone has in a best-known
//! configuration. Best-known configurations are: the projection when it is
//! safe (optimal by the lower bound); else the exact optimum on the search
//! grid by branch and bound ([`branch_and_bound`], which proves it), together
//! with every distinct configuration of the same shape change found by long
//! runs (population 60, up to 3000 generations, 8 seeds); only if branch and
//! bound exceeds its node budget, the best of those long runs. Each set is closed under the case's mirror symmetry, since a
//! mirrored optimum is as good. With a unique optimum this is exactly "mean
//! distance from the best configuration"; with several, choosing another
//! optimum costs nothing. The shape gap (shape change minus the best known,
//! per drone) is reported too.

use std::fmt::Write;
use std::time::Instant;

use onboard::geometry::distance_2d;

use super::exhaustive::branch_and_bound;
use super::ga::search;
use super::params::GaParams;
use super::problem::Problem;

/// One benchmark case.
#[derive(Debug, Clone)]
pub struct Case {
    /// Short name.
    pub name: &'static str,
    /// The problem.
    pub problem: Problem,
}

fn case(name: &'static str, slots: Vec<[f64; 2]>, d_safe: f64, l_max: f64) -> Case {
    Case {
        name,
        problem: Problem::new(slots, d_safe, l_max, 1.0, 0.16)
            .expect("benchmark case is well posed"),
    }
}

fn grid(columns: &[f64], rows: &[f64]) -> Vec<[f64; 2]> {
    rows.iter()
        .flat_map(|&l| columns.iter().map(move |&h| [h, l]))
        .collect()
}

/// The benchmark cases (see the module doc).
pub fn cases() -> Vec<Case> {
    let rows32: Vec<f64> = (0..8).map(|r| 3.0 * r as f64).collect();
    vec![
        case(
            "paper-4",
            vec![[-2.0, 2.0], [-2.0, 0.0], [2.0, 0.0], [2.0, 2.0]],
            0.88,
            2.0,
        ),
        case("grid-6", grid(&[-2.0, 0.0, 2.0], &[0.0, 2.0]), 0.88, 3.0),
        case(
            "grid-8",
            grid(&[-3.0, -1.0, 1.0, 3.0], &[0.0, 3.0]),
            0.88,
            4.5,
        ),
        case("line-4", grid(&[-3.0, -1.0, 1.0, 3.0], &[0.0]), 0.88, 2.0),
        case("grid-32", grid(&[-3.0, -1.0, 1.0, 3.0], &rows32), 1.5, 22.5),
    ]
}

/// Best-known configurations of a case and how they were obtained.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Distinct best configurations (mirror images included).
    pub configurations: Vec<Vec<[f64; 2]>>,
    /// Their shape change (m).
    pub shape_cost: f64,
    /// "projection", "branch and bound" or "long runs".
    pub method: &'static str,
}

/// The mirror permutation of the slots (S_π(k) = (−h_k, l_k)), if any.
fn mirror_permutation(slots: &[[f64; 2]]) -> Option<Vec<usize>> {
    slots
        .iter()
        .map(|s| {
            slots
                .iter()
                .position(|o| (o[0] + s[0]).abs() < 1e-12 && (o[1] - s[1]).abs() < 1e-12)
        })
        .collect()
}

fn add_unique(set: &mut Vec<Vec<[f64; 2]>>, c: Vec<[f64; 2]>) {
    let same = |a: &Vec<[f64; 2]>| a.iter().zip(&c).all(|(x, y)| distance_2d(*x, *y) < 1e-9);
    if !set.iter().any(same) {
        set.push(c);
    }
}

/// Computes the reference of a case (see the module doc). Takes up to a
/// few seconds.
pub fn reference(case: &Case) -> Reference {
    let p = &case.problem;
    let mut configurations = vec![];
    let (shape_cost, method) = if super::ga::projection_is_safe(p) {
        configurations.push(p.projection());
        (p.shape_lower_bound(), "projection")
    } else {
        let mut found: Vec<(f64, Vec<[f64; 2]>)> = vec![];
        for seed in 1..=8 {
            let params = GaParams {
                population: 60,
                generations: 3000,
                convergence_generations: 1000,
                time_limit_s: 60.0,
                seed,
                ..GaParams::default()
            };
            if let Ok(o) = search(p, &params) {
                found.push((o.shape_cost, o.narrowest));
            }
        }
        let mut best = found.iter().map(|f| f.0).fold(f64::INFINITY, f64::min);
        let mut method = "long runs";
        let upper = best.is_finite().then_some(best);
        if let Some(exact) = branch_and_bound(p, GaParams::default().grid_step, upper, 100_000_000)
        {
            best = best.min(exact.shape_cost);
            found.push((exact.shape_cost, exact.narrowest));
            method = "branch and bound";
        }
        for (cost, c) in found {
            if cost <= best + 1e-9 {
                add_unique(&mut configurations, c);
            }
        }
        (best, method)
    };
    if let Some(perm) = mirror_permutation(p.slots()) {
        for c in configurations.clone() {
            let mut m = c.clone();
            for (k, g) in c.iter().enumerate() {
                m[perm[k]] = [-g[0], g[1]];
            }
            add_unique(&mut configurations, m);
        }
    }
    Reference {
        configurations,
        shape_cost,
        method,
    }
}

/// The configuration error of `narrowest` against `reference` (m).
pub fn configuration_error(narrowest: &[[f64; 2]], reference: &Reference) -> f64 {
    let total: f64 = narrowest
        .iter()
        .enumerate()
        .map(|(k, g)| {
            reference
                .configurations
                .iter()
                .map(|c| distance_2d(*g, c[k]))
                .fold(f64::INFINITY, f64::min)
        })
        .sum();
    total / narrowest.len() as f64
}

/// One row of the table.
#[derive(Debug, Clone)]
pub struct Row {
    /// Case name.
    pub case: &'static str,
    /// Number of drones.
    pub drones: usize,
    /// Generation limit.
    pub generations: usize,
    /// Population.
    pub population: usize,
    /// Mutation rate.
    pub mutation_rate: f64,
    /// Whether the first population held the projection.
    pub seeded: bool,
    /// Runs (seeds 1..=runs).
    pub runs: usize,
    /// Runs that returned a safe configuration.
    pub safe_runs: usize,
    /// Mean and largest wall-clock time per run (ms).
    pub mean_ms: f64,
    /// Largest time (ms).
    pub max_ms: f64,
    /// Mean generations run.
    pub mean_generations: f64,
    /// Mean configuration error (m) over safe runs.
    pub mean_error: f64,
    /// Largest configuration error (m).
    pub max_error: f64,
    /// Mean shape gap per drone (m).
    pub mean_shape_gap: f64,
    /// The seed's time (s) and error (m) for this row, if it has one.
    pub seed_paper: Option<(f64, f64)>,
    /// How the reference was obtained.
    pub reference: &'static str,
}

/// Runs `runs` seeds of one configuration of the table.
pub fn measure(
    case: &Case,
    reference: &Reference,
    base: &GaParams,
    runs: usize,
    seed_paper: Option<(f64, f64)>,
) -> Row {
    let (mut times, mut errors, mut gaps, mut gens) = (vec![], vec![], vec![], vec![]);
    for seed in 1..=runs as u64 {
        let params = GaParams {
            seed,
            ..base.clone()
        };
        let start = Instant::now();
        let result = search(&case.problem, &params);
        times.push(start.elapsed().as_secs_f64() * 1e3);
        if let Ok(o) = result {
            errors.push(configuration_error(&o.narrowest, reference));
            gaps.push((o.shape_cost - reference.shape_cost) / case.problem.drones() as f64);
            gens.push(o.generations as f64);
        }
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    Row {
        case: case.name,
        drones: case.problem.drones(),
        generations: base.generations,
        population: base.population,
        mutation_rate: base.mutation_rate,
        seeded: base.seed_projection,
        runs,
        safe_runs: errors.len(),
        mean_ms: mean(&times),
        max_ms: times.iter().copied().fold(0.0, f64::max),
        mean_generations: mean(&gens),
        mean_error: mean(&errors),
        max_error: errors.iter().copied().fold(0.0, f64::max),
        mean_shape_gap: mean(&gaps),
        seed_paper,
        reference: reference.method,
    }
}

/// The seed's table: (generations, population, mutation rate, drones) →
/// (seconds, average configuration error in m).
pub const SEED_TABLE: [(usize, usize, f64, usize, f64, f64); 7] = [
    (100, 30, 0.10, 4, 0.961, 0.062),
    (300, 30, 0.10, 4, 2.196, 0.00),
    (200, 40, 0.10, 4, 2.04, 0.01),
    (200, 30, 0.05, 4, 1.562, 0.01),
    (200, 30, 0.20, 4, 1.690, 0.042),
    (200, 30, 0.10, 6, 2.980, 0.013),
    (200, 30, 0.10, 8, 5.269, 0.01),
];

/// The whole benchmark: each seed row (4 drones on `paper-4`, 6 on
/// `grid-6`, 8 on `grid-8`), then the same parameters on `line-4`, and
/// 32 drones; each with the default projection seeding and without it
/// (pure GA from a random population), 10 seeds per row.
pub fn ga_table() -> Vec<Row> {
    let cases = cases();
    let by_name = |n: &str| cases.iter().find(|c| c.name == n).expect("case exists");
    let refs: Vec<Reference> = cases.iter().map(reference).collect();
    let ref_of = |n: &str| &refs[cases.iter().position(|c| c.name == n).expect("case exists")];
    let mut rows = vec![];
    let runs = 10;
    // (case, generations, population, mutation rate, the seed's figures)
    type Planned = (&'static str, usize, usize, f64, Option<(f64, f64)>);
    let mut plan: Vec<Planned> = vec![];
    for &(g, pop, m, drones, s, e) in &SEED_TABLE {
        let name = match drones {
            4 => "paper-4",
            6 => "grid-6",
            _ => "grid-8",
        };
        plan.push((name, g, pop, m, Some((s, e))));
    }
    for &(g, pop, m, _, _, _) in SEED_TABLE.iter().filter(|r| r.3 == 4) {
        plan.push(("line-4", g, pop, m, None));
    }
    plan.push(("grid-32", 200, 30, 0.10, None));
    plan.push(("grid-32", 500, 30, 0.10, None));
    for seeded in [true, false] {
        for &(name, generations, population, mutation_rate, paper) in &plan {
            let params = GaParams {
                generations,
                population,
                mutation_rate,
                seed_projection: seeded,
                ..GaParams::default()
            };
            rows.push(measure(by_name(name), ref_of(name), &params, runs, paper));
        }
    }
    rows
}

/// The table as text.
pub fn render(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<8} {:>3} {:>5} {:>4} {:>5} {:>6} {:>5} {:>8} {:>8} {:>6} {:>9} {:>9} {:>9} {:>15}  reference",
        "case", "K", "gens", "pop", "mut", "seeded", "safe", "mean ms", "max ms", "gens", "err m", "max err", "gap m", "seed s / err m"
    );
    for r in rows {
        let paper = r
            .seed_paper
            .map_or_else(String::new, |(t, e)| format!("{t:.3} / {e:.3}"));
        let _ = writeln!(
            s,
            "{:<8} {:>3} {:>5} {:>4} {:>4.0}% {:>6} {:>2}/{:<2} {:>8.2} {:>8.2} {:>6.0} {:>9.4} {:>9.4} {:>9.4} {:>15}  {}",
            r.case,
            r.drones,
            r.generations,
            r.population,
            r.mutation_rate * 100.0,
            if r.seeded { "yes" } else { "no" },
            r.safe_runs,
            r.runs,
            r.mean_ms,
            r.max_ms,
            r.mean_generations,
            r.mean_error,
            r.max_error,
            r.mean_shape_gap,
            paper,
            r.reference
        );
    }
    s
}
