//! What the genetic search searches over and how it scores a candidate.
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
//! whenever λ_sa ≥ λ_d/2; the slope ranks unsafe ones by how unsafe. Pairs
//! whose segments' bounding boxes are already a threshold apart skip the
//! exact distance.

use onboard::geometry::{distance_2d, segment_segment_distance_2d};

use super::params::GaParams;
use super::problem::{Problem, TOLERANCE};

/// The per-drone value tables that genes index.
pub(crate) struct Space {
    /// h values per drone, ascending.
    h: Vec<Vec<f64>>,
    /// l values per drone, ascending.
    l: Vec<Vec<f64>>,
    /// Index of each drone's projection in its tables.
    pub(crate) projection: Vec<[u32; 2]>,
    /// Each slot's l.
    slot_l: Vec<f64>,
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
            slot_l: problem.slots().iter().map(|s| s[1]).collect(),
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

    /// The index of drone k's l value nearest to the mirror image of value
    /// `il` about the slot's own l (clamped to the axis).
    pub(crate) fn reflect_l(&self, k: usize, il: u32) -> u32 {
        let values = &self.l[k];
        let target = 2.0 * self.slot_l[k] - values[il as usize];
        let at = values.partition_point(|&v| v < target);
        if at == 0 {
            0
        } else if at == values.len() {
            (values.len() - 1) as u32
        } else if target - values[at - 1] <= values[at] - target {
            (at - 1) as u32
        } else {
            at as u32
        }
    }

    pub(crate) fn len(&self, gene: usize) -> u32 {
        let (k, axis) = (gene / 2, gene % 2);
        (if axis == 0 { &self.h[k] } else { &self.l[k] }).len() as u32
    }

    pub(crate) fn decode(&self, genes: &[u32]) -> Vec<[f64; 2]> {
        let mut out = vec![[0.0; 2]; self.h.len()];
        self.decode_into(genes, &mut out);
        out
    }

    pub(crate) fn decode_into(&self, genes: &[u32], out: &mut [[f64; 2]]) {
        for (k, g) in out.iter_mut().enumerate() {
            *g = self.point(k, genes[2 * k], genes[2 * k + 1]);
        }
    }

    pub(crate) fn point(&self, k: usize, ih: u32, il: u32) -> [f64; 2] {
        [self.h[k][ih as usize], self.l[k][il as usize]]
    }
}

/// The fitness function and its pieces.
pub(crate) struct Fitness {
    pub(crate) slots: Vec<[f64; 2]>,
    threshold: f64,
    /// B: the penalty jump, an upper bound on any configuration's shape term.
    jump: f64,
    pub(crate) shape_weight: f64,
    pub(crate) safety_weight: f64,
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
pub(crate) struct Bounds {
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Bounds {
    pub(crate) fn of(a: [f64; 2], b: [f64; 2]) -> Self {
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
    fn kappa(
        &self,
        a: usize,
        ga: [f64; 2],
        ba: &Bounds,
        b: usize,
        gb: [f64; 2],
        bb: &Bounds,
    ) -> f64 {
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
    pub(crate) fn drone_terms(
        &self,
        k: usize,
        gk: [f64; 2],
        pos: &[[f64; 2]],
        bounds: &[Bounds],
    ) -> (f64, f64) {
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
