//! Exact reference for small formations: branch and bound over the search grid.
//!
//! Every drone's candidates (the same per-drone grid the GA uses) are sorted
//! by their shape change; a depth-first search places drones one by one,
//! keeping only candidates whose segment stays at least the threshold from
//! the segments already placed, and cuts a branch as soon as its cost plus
//! each remaining drone's smallest possible cost cannot beat the incumbent.
//! The result is the safe configuration of least shape change on the grid,
//! which the benchmark uses to measure the GA's configuration error.

use onboard::geometry::{distance_2d, point_segment_distance_2d, segment_segment_distance_2d};

use super::fitness::Space;
use super::problem::{Problem, TOLERANCE};

/// The optimum found by [`branch_and_bound`].
#[derive(Debug, Clone, PartialEq)]
pub struct Exact {
    /// The configuration G_k,min.
    pub narrowest: Vec<[f64; 2]>,
    /// Its shape change Σ‖G_k − S_k‖ (m).
    pub shape_cost: f64,
    /// Search nodes visited.
    pub nodes: u64,
}

/// The least-shape-change safe configuration on the grid of step
/// `grid_step`, or `None` when there is none or `max_nodes` nodes were not
/// enough to prove it. `upper_bound` (a known feasible shape cost, e.g. the
/// GA's) speeds up the search; the optimum is only returned if it is at
/// least as good.
pub fn branch_and_bound(
    problem: &Problem,
    grid_step: f64,
    upper_bound: Option<f64>,
    max_nodes: u64,
) -> Option<Exact> {
    let space = Space::new(problem, grid_step);
    let slots = problem.slots();
    let k = slots.len();
    let threshold = problem.threshold();
    // Candidates of every drone, cheapest first. Every segment E_j contains
    // its slot S_j whatever G_j is, so a candidate whose segment passes too
    // close to another drone's slot can never be part of a solution.
    let clear_of_slots = |d: usize, g: [f64; 2]| {
        (0..k).all(|j| {
            j == d || point_segment_distance_2d(slots[j], slots[d], g) >= threshold - TOLERANCE
        })
    };
    let candidates: Vec<Vec<([f64; 2], f64)>> = (0..k)
        .map(|d| {
            let mut c: Vec<([f64; 2], f64)> = space
                .values(d)
                .0
                .iter()
                .flat_map(|&h| space.values(d).1.iter().map(move |&l| [h, l]))
                .filter(|&g| clear_of_slots(d, g))
                .map(|g| (g, distance_2d(g, slots[d])))
                .collect();
            c.sort_by(|a, b| {
                a.1.total_cmp(&b.1)
                    .then(a.0[0].total_cmp(&b.0[0]))
                    .then(a.0[1].total_cmp(&b.0[1]))
            });
            c
        })
        .collect();
    if candidates.iter().any(Vec::is_empty) {
        return None;
    }
    // rest[d] = Σ_{j ≥ d} cheapest candidate of j.
    let mut rest = vec![0.0; k + 1];
    for d in (0..k).rev() {
        rest[d] = rest[d + 1] + candidates[d][0].1;
    }
    let mut state = Bnb {
        slots,
        threshold,
        candidates: &candidates,
        rest: &rest,
        best: upper_bound.map_or(f64::INFINITY, |u| u + 1e-9),
        best_config: None,
        current: Vec::with_capacity(k),
        nodes: 0,
        max_nodes,
    };
    state.descend(0.0);
    if state.nodes > max_nodes {
        return None;
    }
    let narrowest = state.best_config?;
    Some(Exact {
        shape_cost: state.best,
        narrowest,
        nodes: state.nodes,
    })
}

struct Bnb<'a> {
    slots: &'a [[f64; 2]],
    threshold: f64,
    candidates: &'a [Vec<([f64; 2], f64)>],
    rest: &'a [f64],
    best: f64,
    best_config: Option<Vec<[f64; 2]>>,
    current: Vec<[f64; 2]>,
    nodes: u64,
    max_nodes: u64,
}

impl Bnb<'_> {
    fn compatible(&self, d: usize, g: [f64; 2]) -> bool {
        self.current.iter().enumerate().all(|(j, gj)| {
            segment_segment_distance_2d(self.slots[d], g, self.slots[j], *gj)
                >= self.threshold - TOLERANCE
        })
    }

    /// Forward check after placing drones 0..current.len(): each remaining
    /// drone's cheapest candidate compatible with them, summed; `None` when
    /// some drone has none left or the sum already reaches `limit`.
    fn remaining_bound(&mut self, limit: f64) -> Option<f64> {
        let mut total = 0.0;
        for j in self.current.len()..self.slots.len() {
            let mut cheapest = None;
            for &(g, c) in &self.candidates[j] {
                if total + c + self.rest[j + 1] >= limit {
                    return None;
                }
                self.nodes += 1;
                if self.compatible(j, g) {
                    cheapest = Some(c);
                    break;
                }
            }
            total += cheapest?;
        }
        Some(total)
    }

    fn descend(&mut self, cost: f64) {
        let d = self.current.len();
        if d == self.slots.len() {
            if cost < self.best {
                self.best = cost;
                self.best_config = Some(self.current.clone());
            }
            return;
        }
        for &(g, c) in &self.candidates[d] {
            if cost + c + self.rest[d + 1] >= self.best {
                break; // sorted: every later candidate is dearer
            }
            self.nodes += 1;
            if self.nodes > self.max_nodes {
                return;
            }
            if !self.compatible(d, g) {
                continue;
            }
            self.current.push(g);
            if self.remaining_bound(self.best - cost - c).is_some() {
                self.descend(cost + c);
            }
            self.current.pop();
        }
    }
}
