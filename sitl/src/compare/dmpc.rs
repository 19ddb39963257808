//! The distributed-MPC baseline, after Luis & Schoellig, "Trajectory
//! generation for multiagent point-to-point transitions via distributed
//! model predictive control" (RA-L 2019).
//!
//! Every drone, every `step_s` (0.2 s), solves one QP over a horizon of
//! `horizon` (15) steps of a double integrator with piecewise-constant
//! acceleration a_j:
//!
//! min Σ_k w_k ‖p_k − s_k‖² + w_v ‖v_k − ṡ_k‖² + w_a Σ ‖a_j‖² + w_Δ Σ ‖a_j − a_{j−1}‖² + slack terms
//!
//! with s_k its slot on the virtual leader ([`super::guide`]) at t + k·h
//! (w_k = w_track, the last one w_terminal), subject to
//! - ‖a_j‖ ≤ a_max and ‖v_k‖ ≤ v_max as exact second-order cones
//!   (Clarabel takes them as they are: no facets needed);
//! - collision avoidance linearised against every neighbour's prediction
//!   received over the radio: n_k·(p_k − q_k) ≥ c_d − ε_c, n_k the unit
//!   vector from the neighbour's predicted position q_k to this drone's
//!   previous prediction at the same time;
//! - obstacles: per step the nearest inflated rectangle to the previous
//!   prediction, as the half-plane of one of its sides, n_k·p_k ≥ c_k +
//!   m_o − ε_o: the side both the previous prediction and the slot
//!   reference clear best ([`facing_side`]).
//!
//! The two slacks ε_c, ε_o ≥ 0 are penalised heavily (linear + quadratic),
//! so the QP is always feasible and a violation shows in the flown path,
//! where the metric code counts it. The plan's first step is flown: the
//! setpoints between solves sample it. Each solve starts from the previous
//! plan's state at that time (the plan respects the limits, so the cones
//! stay feasible), unless the measured state has drifted more than
//! `reset_m` from it. The prediction (H + 1 positions) is broadcast after
//! each solve, so the neighbours use it one step later, or later still
//! when the network delays or drops it.

use std::sync::Arc;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use ground::geometry::Rect;

use super::guide::Guide;
use super::online::{decode_f64s, encode_f64s, Command, Controller, State};
use super::vector_field::away_from;
use onboard::vec3::{dist, norm, sub};

/// A neighbour's prediction older than this at the solve is ignored, s.
const MAX_PREDICTION_AGE_S: f64 = 2.0;

/// The weights and horizon (tuned once on `scenarios/tuning-chicane.toml`;
/// see docs/method.md, "Baselines of `sitl compare`").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DmpcGains {
    /// Steps in the horizon, H.
    pub horizon: usize,
    /// MPC step h, s.
    pub step_s: f64,
    /// Slot tracking weight per step, 1/m².
    pub w_track: f64,
    /// Slot tracking weight of the last step, 1/m².
    pub w_terminal: f64,
    /// Velocity tracking weight, s²/m².
    pub w_vel: f64,
    /// Acceleration weight, s⁴/m².
    pub w_accel: f64,
    /// Weight of the acceleration's change, s⁴/m².
    pub w_jerk: f64,
    /// Safety distance between centres in the collision constraints, m
    /// (none: the scenario's c_d).
    pub r_min: Option<f64>,
    /// Margin kept from the inflated obstacles by the soft rows, m.
    pub obstacle_margin: f64,
    /// Margin kept from the inflated obstacles by the hard rows, m: 0.05
    /// plus 0.10 for the simulated autopilot's tracking error. With 0.10 in
    /// all, the flown path touched the inflated boundary of the paper
    /// corridor (−0.000 m); with 0.15 it keeps 0.047 m.
    pub hard_margin: f64,
    /// Penalty of the slacks (linear and quadratic).
    pub slack_weight: f64,
    /// Re-start from the measured state when it is this far from the plan, m.
    pub reset_m: f64,
    /// Obstacles as hard constraints (the `dmpc` row): every inflated
    /// rectangle, not only the nearest, keeps a side's half-plane
    /// ([`segment_side`]) for both ends of every step, with no slack, and
    /// the margin grows by a_max·h²/8 (how far a step's parabola can bulge
    /// beyond the chord between the two constrained points). `false` is
    /// the soft variant (`dmpc-soft`): the nearest rectangle only, its
    /// [`facing_side`] softened by ε_o.
    pub hard_obstacles: bool,
}

impl Default for DmpcGains {
    fn default() -> Self {
        // w_terminal, w_vel and w_jerk chosen by `cargo run --release -p
        // sitl --example tune_baselines`.
        DmpcGains {
            horizon: 15,
            step_s: 0.2,
            w_track: 1.0,
            w_terminal: 3.0,
            w_vel: 0.5,
            w_accel: 1.0,
            w_jerk: 0.5,
            r_min: None,
            obstacle_margin: 0.05,
            hard_margin: 0.15,
            slack_weight: 1e4,
            reset_m: 0.5,
            hard_obstacles: true,
        }
    }
}

/// A side of a rectangle as the half-plane n·p ≥ c outside it.
type Side = ([f64; 2], f64);

/// The four sides of `o`.
fn sides(o: &Rect) -> [Side; 4] {
    [
        ([-1.0, 0.0], -o.x_min),
        ([1.0, 0.0], o.x_max),
        ([0.0, -1.0], -o.y_min),
        ([0.0, 1.0], o.y_max),
    ]
}

/// How far `p` is beyond side `s` (negative: on the obstacle's side).
fn beyond(s: &Side, p: [f64; 2]) -> f64 {
    s.0[0] * p[0] + s.0[1] * p[1] - s.1
}

/// Of `candidates`, the side both `at` and `slot` clear best (the larger
/// of their smaller clearances).
fn best_side(candidates: impl Iterator<Item = Side>, at: [f64; 2], slot: [f64; 2]) -> Option<Side> {
    let m = |s: &Side| beyond(s, at).min(beyond(s, slot));
    candidates.max_by(|a, b| m(a).total_cmp(&m(b)))
}

/// The side of rectangle `o` whose half-plane n·p ≥ c the drone keeps:
/// of the four, the one both the linearisation point `at` and the slot
/// reference `slot` clear best (the larger of their smaller clearances), so
/// that an obstacle ahead is passed beside, where the slot goes, rather
/// than stopped at (the nearest point of a face ahead would ask the drone
/// to stop before it, which a_max does not allow at cruise speed).
pub fn facing_side(o: &Rect, at: [f64; 2], slot: [f64; 2]) -> Side {
    let all = sides(o);
    best_side(all.into_iter(), at, slot).unwrap_or(all[0])
}

/// The side of rectangle `o` that the hard rows of step k keep, for both
/// ends of the step's segment (p_{k−1} and p_k): [`facing_side`] of the
/// step's linearisation point `at` and slot reference, among the sides
/// that the previous plan's segment `(before, at)` clears. Both ends beyond
/// one side keep the whole segment out (shared sides, as our MILP's
/// guard), so a step cannot tunnel through a thin wall between two
/// constrained points; choosing among sides the previous plan already
/// clears never asks a drone to jump through an obstacle. When the
/// previous segment clears no side (a plan that coasted through), every
/// side competes.
pub fn segment_side(o: &Rect, before: [f64; 2], at: [f64; 2], slot: [f64; 2]) -> Side {
    let clear = sides(o)
        .into_iter()
        .filter(|s| beyond(s, before) >= 0.0 && beyond(s, at) >= 0.0);
    best_side(clear, at, slot).unwrap_or_else(|| facing_side(o, at, slot))
}

/// A plan: from (p0, v0) at t0, accelerations a_j over steps of h.
#[derive(Debug, Clone)]
struct Plan {
    t0: f64,
    p0: [f64; 3],
    v0: [f64; 3],
    a: Vec<[f64; 3]>,
    h: f64,
}

impl Plan {
    /// State and acceleration at `t` (after the last step: coasting).
    fn sample(&self, t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let (mut p, mut v) = (self.p0, self.v0);
        let mut tau = (t - self.t0).max(0.0);
        for a in &self.a {
            let s = tau.min(self.h);
            for c in 0..3 {
                p[c] += v[c] * s + 0.5 * a[c] * s * s;
                v[c] += a[c] * s;
            }
            tau -= s;
            if tau <= 0.0 {
                return (p, v, *a);
            }
        }
        for c in 0..3 {
            p[c] += v[c] * tau;
        }
        (p, v, [0.0; 3])
    }
}

/// A neighbour's broadcast prediction: positions at t0 + i·h.
#[derive(Debug, Clone)]
struct Prediction {
    t0: f64,
    h: f64,
    p: Vec<[f64; 3]>,
}

impl Prediction {
    fn at(&self, t: f64) -> [f64; 3] {
        let n = self.p.len();
        let x = ((t - self.t0) / self.h).max(0.0);
        let i = (x.floor() as usize).min(n - 2);
        let u = x - i as f64;
        [0, 1, 2].map(|c| self.p[i][c] + u * (self.p[i + 1][c] - self.p[i][c]))
    }
}

/// Solve counters of one drone.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DmpcStats {
    /// QPs solved.
    pub solves: u64,
    /// Of which Clarabel did not report Solved or AlmostSolved (the
    /// previous plan was flown on).
    pub failed: u64,
    /// Restarts from the measured state.
    pub resets: u64,
}

/// One drone's DMPC.
pub struct Dmpc {
    k: usize,
    slot: [f64; 2],
    guide: Arc<Guide>,
    gains: DmpcGains,
    obstacles: Arc<Vec<Rect>>,
    v_max: f64,
    a_max: f64,
    r_min: f64,
    plan: Plan,
    neighbours: Vec<Option<Prediction>>,
    next_solve: f64,
    /// Counters.
    pub stats: DmpcStats,
}

impl Dmpc {
    /// Drone `k` of `drones`, in `slot`, starting at `start` with `v0`.
    #[allow(clippy::too_many_arguments)] // the controller's whole world
    pub fn new(
        k: usize,
        drones: usize,
        slot: [f64; 2],
        guide: Arc<Guide>,
        gains: DmpcGains,
        obstacles: Arc<Vec<Rect>>,
        limits: (f64, f64, f64),
        start: ([f64; 3], [f64; 3]),
    ) -> Dmpc {
        Dmpc {
            k,
            slot,
            guide,
            gains,
            obstacles,
            v_max: limits.0,
            a_max: limits.1,
            r_min: gains.r_min.unwrap_or(limits.2),
            plan: Plan {
                t0: 0.0,
                p0: start.0,
                v0: start.1,
                a: Vec::new(),
                h: gains.step_s,
            },
            neighbours: vec![None; drones],
            next_solve: 0.0,
            stats: DmpcStats::default(),
        }
    }

    fn hear(&mut self, inbox: &[Vec<u8>]) {
        let n = self.gains.horizon + 1;
        for bytes in inbox {
            let Some(m) = decode_f64s(bytes) else {
                continue;
            };
            if m.len() != 3 + 3 * n {
                continue;
            }
            let j = m[0] as usize;
            if j >= self.neighbours.len() || j == self.k {
                continue;
            }
            if self.neighbours[j].as_ref().is_none_or(|p| p.t0 < m[1]) {
                let p = (0..n)
                    .map(|i| [m[3 + 3 * i], m[4 + 3 * i], m[5 + 3 * i]])
                    .collect();
                self.neighbours[j] = Some(Prediction {
                    t0: m[1],
                    h: m[2],
                    p,
                });
            }
        }
    }

    /// Solves the QP at `t` from (p0, v0): the accelerations, or `None` when
    /// Clarabel does not report Solved or AlmostSolved.
    fn solve(&self, t: f64, p0: [f64; 3], v0: [f64; 3], a_prev: [f64; 3]) -> Option<Vec<[f64; 3]>> {
        let hn = self.gains.horizon;
        let (p, q) = self.cost(t, p0, v0, a_prev);
        let (a, b, cones) = self.constraints(t, p0, v0);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(100)
            .build()
            .ok()?;
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
        solver.solve();
        let sol = &solver.solution;
        if !matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) {
            return None;
        }
        Some(
            (0..hn)
                .map(|j| [sol.x[3 * j], sol.x[3 * j + 1], sol.x[3 * j + 2]])
                .collect(),
        )
    }

    /// The cost ½xᵀPx + qᵀx over x = [a_0 … a_{H−1} (3 each), ε_c, ε_o]:
    /// P (3H + 2 square, upper triangle) is the same H × H block on each
    /// axis plus the slacks' diagonal.
    // Matrix rows and columns read as the indices of the formulas.
    #[allow(clippy::needless_range_loop)]
    fn cost(
        &self,
        t: f64,
        p0: [f64; 3],
        v0: [f64; 3],
        a_prev: [f64; 3],
    ) -> (CscMatrix<f64>, Vec<f64>) {
        let g = &self.gains;
        let (hn, h) = (g.horizon, g.step_s);
        let n = 3 * hn + 2;
        let mut m = vec![vec![0.0; hn]; hn]; // H × H, per axis
        let mut q = vec![0.0; n];
        for k in 1..=hn {
            let (s, sv) = self.guide.slot(t + k as f64 * h, self.slot);
            let w = if k == hn { g.w_terminal } else { g.w_track };
            let fk = free_position(p0, v0, h, k);
            for i in 0..k {
                for j in 0..k {
                    m[i][j] += 2.0
                        * (w * pos_gain(h, k, i) * pos_gain(h, k, j)
                            + g.w_vel * vel_gain(h, k, i) * vel_gain(h, k, j));
                }
                for c in 0..3 {
                    q[3 * i + c] += 2.0
                        * (w * (fk[c] - s[c]) * pos_gain(h, k, i)
                            + g.w_vel * (v0[c] - sv[c]) * vel_gain(h, k, i));
                }
            }
        }
        // Σ‖a_j − a_{j−1}‖² with a_{−1} the acceleration flown.
        for j in 0..hn {
            m[j][j] += 2.0 * g.w_accel + 2.0 * g.w_jerk * if j + 1 < hn { 2.0 } else { 1.0 };
            if j > 0 {
                m[j][j - 1] -= 2.0 * g.w_jerk;
                m[j - 1][j] -= 2.0 * g.w_jerk;
            }
        }
        for c in 0..3 {
            q[c] -= 2.0 * g.w_jerk * a_prev[c];
        }
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..hn {
            for j in i..hn {
                if m[i][j] != 0.0 {
                    for c in 0..3 {
                        pi.push(3 * i + c);
                        pj.push(3 * j + c);
                        pv.push(m[i][j]);
                    }
                }
            }
        }
        for e in [3 * hn, 3 * hn + 1] {
            pi.push(e);
            pj.push(e);
            pv.push(2.0 * g.slack_weight);
            q[e] = g.slack_weight;
        }
        (CscMatrix::new_from_triplets(n, n, pi, pj, pv), q)
    }

    /// A x + s = b, s in: the nonnegative cone (slacks ≥ 0, the neighbours'
    /// and the obstacles' half-planes), then one 4-dimensional second-order
    /// cone per acceleration and per predicted velocity.
    fn constraints(
        &self,
        t: f64,
        p0: [f64; 3],
        v0: [f64; 3],
    ) -> (CscMatrix<f64>, Vec<f64>, Vec<SupportedConeT<f64>>) {
        let g = &self.gains;
        let (hn, h) = (g.horizon, g.step_s);
        let (ec, eo) = (3 * hn, 3 * hn + 1);
        let mut rows = Rows::default();
        for e in [ec, eo] {
            rows.entry(e, -1.0);
            rows.end(0.0);
        }
        // n·p_k + ε ≥ n·(point) + r, written −n·G_k a − ε ≤ n·f_k − rhs
        // (no ε for a hard row).
        let half_plane =
            |rows: &mut Rows, nrm: [f64; 3], k: usize, slack: Option<usize>, rhs: f64| {
                for j in 0..k {
                    for (c, &nc) in nrm.iter().enumerate() {
                        if nc != 0.0 {
                            rows.entry(3 * j + c, -nc * pos_gain(h, k, j));
                        }
                    }
                }
                if let Some(e) = slack {
                    rows.entry(e, -1.0);
                }
                rows.end(rhs);
            };
        let bulge = self.a_max * h * h / 8.0;
        let xy = |p: [f64; 3]| [p[0], p[1]];
        // Each obstacle's side at the step before (hard rows).
        let mut previous_sides: Vec<Option<Side>> = vec![None; self.obstacles.len()];
        for k in 1..=hn {
            let tk = t + k as f64 * h;
            let (pbar, _, _) = self.plan.sample(tk);
            let fk = free_position(p0, v0, h, k);
            for pred in self.neighbours.iter().flatten() {
                if t - pred.t0 > MAX_PREDICTION_AGE_S {
                    continue;
                }
                let qk = pred.at(tk);
                let r = sub(pbar, qk);
                let d = norm(r);
                if d <= 1e-6 {
                    continue;
                }
                let nrm = r.map(|c| c / d);
                let rhs = (0..3).map(|c| nrm[c] * (fk[c] - qk[c])).sum::<f64>() - self.r_min;
                half_plane(&mut rows, nrm, k, Some(ec), rhs);
            }
            let (s, _) = self.guide.slot(tk, self.slot);
            if g.hard_obstacles {
                let (before, _, _) = self.plan.sample(tk - h);
                let fk_1 = free_position(p0, v0, h, k - 1);
                for (o, last) in self.obstacles.iter().zip(previous_sides.iter_mut()) {
                    let (nrm, c) = segment_side(o, xy(before), xy(pbar), xy(s));
                    let room = c + g.hard_margin + bulge;
                    let rhs = nrm[0] * fk[0] + nrm[1] * fk[1] - room;
                    half_plane(&mut rows, [nrm[0], nrm[1], 0.0], k, None, rhs);
                    // The step's first end, beyond the same side: p_0 is
                    // the fixed start, and a side the previous step kept
                    // has its row for p_{k−1} already.
                    if k > 1 && *last != Some((nrm, c)) {
                        let rhs = nrm[0] * fk_1[0] + nrm[1] * fk_1[1] - room;
                        half_plane(&mut rows, [nrm[0], nrm[1], 0.0], k - 1, None, rhs);
                    }
                    *last = Some((nrm, c));
                }
            } else {
                let side = |o: &Rect| facing_side(o, [pbar[0], pbar[1]], [s[0], s[1]]);
                let nearest = self.obstacles.iter().min_by(|a, b| {
                    let d = |o: &Rect| away_from(o, [pbar[0], pbar[1]]).0;
                    d(a).total_cmp(&d(b))
                });
                if let Some(o) = nearest {
                    let (nrm, c) = side(o);
                    let rhs = nrm[0] * fk[0] + nrm[1] * fk[1] - c - g.obstacle_margin;
                    half_plane(&mut rows, [nrm[0], nrm[1], 0.0], k, Some(eo), rhs);
                }
            }
        }
        let mut cones = vec![SupportedConeT::NonnegativeConeT(rows.b.len())];
        // (a_max, a_j) and (v_max, v_k) with v_k = v0 + Σ_{j<k} h·a_j.
        for j in 0..hn {
            rows.end(self.a_max);
            for c in 0..3 {
                rows.entry(3 * j + c, -1.0);
                rows.end(0.0);
            }
            cones.push(SupportedConeT::SecondOrderConeT(4));
        }
        for k in 1..=hn {
            rows.end(self.v_max);
            for (c, &v0_c) in v0.iter().enumerate() {
                for j in 0..k {
                    rows.entry(3 * j + c, -vel_gain(h, k, j));
                }
                rows.end(v0_c);
            }
            cones.push(SupportedConeT::SecondOrderConeT(4));
        }
        let m = rows.b.len();
        let a = CscMatrix::new_from_triplets(m, 3 * hn + 2, rows.ai, rows.aj, rows.av);
        (a, rows.b, cones)
    }
}

/// Constraint rows as triplets, one row at a time.
#[derive(Default)]
struct Rows {
    ai: Vec<usize>,
    aj: Vec<usize>,
    av: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    fn entry(&mut self, col: usize, val: f64) {
        self.ai.push(self.b.len());
        self.aj.push(col);
        self.av.push(val);
    }

    fn end(&mut self, b: f64) {
        self.b.push(b);
    }
}

/// ∂p_k/∂a_j per axis: h²(k − j − ½) for j < k (constant acceleration over
/// each step), else 0.
fn pos_gain(h: f64, k: usize, j: usize) -> f64 {
    if j < k {
        h * h * ((k - j) as f64 - 0.5)
    } else {
        0.0
    }
}

/// ∂v_k/∂a_j per axis: h for j < k, else 0.
fn vel_gain(h: f64, k: usize, j: usize) -> f64 {
    if j < k {
        h
    } else {
        0.0
    }
}

/// p_k without any acceleration: p0 + k·h·v0.
fn free_position(p0: [f64; 3], v0: [f64; 3], h: f64, k: usize) -> [f64; 3] {
    [0, 1, 2].map(|c| p0[c] + k as f64 * h * v0[c])
}

impl Controller for Dmpc {
    fn step(&mut self, t: f64, own: State, inbox: &[Vec<u8>]) -> Command {
        self.hear(inbox);
        let mut computed = false;
        let mut broadcast = None;
        if t >= self.next_solve - 1e-9 {
            computed = true;
            self.next_solve += self.gains.step_s;
            let (pp, pv, pa) = self.plan.sample(t);
            let drift = dist(pp, own.p);
            let (p0, mut v0) = if drift > self.gains.reset_m {
                self.stats.resets += 1;
                (own.p, own.v)
            } else {
                (pp, pv)
            };
            let s = norm(v0);
            if s > self.v_max {
                v0 = v0.map(|c| c * self.v_max / s);
            }
            let a_prev = if self.plan.a.is_empty() { [0.0; 3] } else { pa };
            self.stats.solves += 1;
            match self.solve(t, p0, v0, a_prev) {
                Some(a) => {
                    self.plan = Plan {
                        t0: t,
                        p0,
                        v0,
                        a,
                        h: self.gains.step_s,
                    };
                }
                None => self.stats.failed += 1,
            }
            let h = self.gains.step_s;
            let mut msg = vec![self.k as f64, t, h];
            for i in 0..=self.gains.horizon {
                let (p, _, _) = self.plan.sample(t + i as f64 * h);
                msg.extend_from_slice(&p);
            }
            broadcast = Some(encode_f64s(&msg));
        }
        let (p, v, a) = self.plan.sample(t);
        Command {
            p,
            v,
            a,
            broadcast,
            computed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corridor() -> ground::scenario::Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/paper-corridor.toml");
        ground::scenario::Scenario::load(&path).unwrap()
    }

    fn drone(sc: &ground::scenario::Scenario, obstacles: Vec<Rect>) -> Dmpc {
        let guide = Arc::new(Guide::new(sc, 30.0));
        let slot = sc.drones.slots[1];
        let start = (guide.slot(0.0, slot).0, sc.leader.start_velocity);
        Dmpc::new(
            1,
            2,
            slot,
            guide,
            DmpcGains::default(),
            Arc::new(obstacles),
            (sc.limits.v_max, sc.limits.a_max, sc.drones.min_separation),
            start,
        )
    }

    /// The plan keeps the cones and the neighbour's half-plane: a neighbour
    /// predicted to close in from 1.5 m beside the slot path to 0.5 m over
    /// the horizon, where c_d = 1 m (reachable: 0.5 m sideways in 3 s at
    /// a_max = 0.4 m/s²).
    #[test]
    fn the_qp_keeps_its_limits_and_a_neighbour_at_c_d() {
        let sc = corridor();
        let mut d = drone(&sc, Vec::new());
        let (h, n) = (d.gains.step_s, d.gains.horizon);
        let q: Vec<[f64; 3]> = (0..=n)
            .map(|i| {
                let (p, _) = d.guide.slot(i as f64 * h, d.slot);
                [p[0] + 1.5 - i as f64 / n as f64, p[1], p[2]]
            })
            .collect();
        d.neighbours[0] = Some(Prediction {
            t0: 0.0,
            h,
            p: q.clone(),
        });
        let (p0, v0) = (d.plan.p0, d.plan.v0);
        let a = d.solve(0.0, p0, v0, [0.0; 3]).expect("Clarabel solves it");
        let plan = Plan {
            t0: 0.0,
            p0,
            v0,
            a: a.clone(),
            h,
        };
        for (k, qk) in q.iter().enumerate().skip(1) {
            let (p, v, _) = plan.sample(k as f64 * h);
            assert!(norm(v) <= sc.limits.v_max + 1e-6, "speed {}", norm(v));
            // The half-plane is linearised about the straight extrapolation
            // from the start; the distance itself can only be larger.
            let gap = norm([p[0] - qk[0], p[1] - qk[1], p[2] - qk[2]]);
            assert!(gap >= sc.drones.min_separation - 1e-3, "step {k}: {gap}");
        }
        for a in &a {
            assert!(norm(*a) <= sc.limits.a_max + 1e-6, "accel {}", norm(*a));
        }
    }

    /// An obstacle ahead of the slot is passed on the side the slot goes,
    /// not stopped at: every predicted position stays out of it.
    #[test]
    fn an_obstacle_beside_the_slot_path_is_kept_out() {
        let sc = corridor();
        let d0 = drone(&sc, Vec::new());
        let (p0, v0) = (d0.plan.p0, d0.plan.v0);
        // A wall whose face lies 0.3 m beside the start, parallel to travel.
        let wall = Rect::new([p0[0] + 0.3 + 2.0, p0[1] + 10.0], [2.0, 10.0]);
        let d = drone(&sc, vec![wall]);
        let (h, n) = (d.gains.step_s, d.gains.horizon);
        let a = d.solve(0.0, p0, v0, [0.0; 3]).expect("Clarabel solves it");
        let plan = Plan {
            t0: 0.0,
            p0,
            v0,
            a,
            h,
        };
        for k in 1..=n {
            let (p, _, _) = plan.sample(k as f64 * h);
            assert!(
                p[0] <= wall.x_min - d.gains.obstacle_margin + 1e-6,
                "step {k}: x {}",
                p[0]
            );
        }
        let (n_side, _) = facing_side(&wall, [p0[0], p0[1] + 5.0], [p0[0], p0[1] + 5.0]);
        assert_eq!(
            n_side,
            [-1.0, 0.0],
            "the side facing the drone, not the face ahead"
        );
    }

    /// Between two walls 0.8 m apart, with a neighbour closing in from the
    /// left to half of c_d: the hard variant gives up the neighbour's
    /// (softened) separation and keeps both walls out by its margin at every
    /// step; the soft variant, with the nearest wall only and a slack on
    /// it, enters a wall.
    #[test]
    fn the_hard_variant_keeps_every_wall_out_where_the_soft_one_enters_one() {
        let sc = corridor();
        let d0 = drone(&sc, Vec::new());
        let (p0, v0) = (d0.plan.p0, d0.plan.v0);
        let left = Rect::new([p0[0] - 0.4 - 2.0, p0[1] + 10.0], [2.0, 12.0]);
        let right = Rect::new([p0[0] + 0.4 + 2.0, p0[1] + 10.0], [2.0, 12.0]);
        let flown = |hard: bool| {
            let mut d = drone(&sc, vec![left, right]);
            d.gains.hard_obstacles = hard;
            let (h, n) = (d.gains.step_s, d.gains.horizon);
            let q: Vec<[f64; 3]> = (0..=n)
                .map(|i| {
                    let (p, _) = d.guide.slot(i as f64 * h, d.slot);
                    [p[0] - 1.0 + 0.5 * i as f64 / n as f64, p[1], p[2]]
                })
                .collect();
            d.neighbours[0] = Some(Prediction { t0: 0.0, h, p: q });
            let a = d.solve(0.0, p0, v0, [0.0; 3]).expect("Clarabel solves it");
            let plan = Plan {
                t0: 0.0,
                p0,
                v0,
                a,
                h,
            };
            let xs: Vec<f64> = (1..=n).map(|k| plan.sample(k as f64 * h).0[0]).collect();
            (xs, d.gains)
        };
        let (hard, g) = flown(true);
        for (k, x) in hard.iter().enumerate() {
            assert!(
                *x >= left.x_max + g.hard_margin - 1e-6 && *x <= right.x_min - g.hard_margin + 1e-6,
                "hard, step {}: x {x} outside [{}, {}]",
                k + 1,
                left.x_max + g.hard_margin,
                right.x_min - g.hard_margin
            );
        }
        let (soft, _) = flown(false);
        let worst = soft
            .iter()
            .map(|x| x - right.x_min)
            .fold(f64::MIN, f64::max);
        assert!(
            worst > 0.0,
            "the soft variant stays out too ({worst} m): the test shows nothing"
        );
    }

    #[test]
    fn a_plan_integrates_its_accelerations() {
        let plan = Plan {
            t0: 1.0,
            p0: [0.0; 3],
            v0: [1.0, 0.0, 0.0],
            a: vec![[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]],
            h: 0.2,
        };
        let (p, v, a) = plan.sample(1.3);
        assert!((p[0] - 0.3).abs() < 1e-12);
        // 0.2 s at +1 then 0.1 s at −1: v = 0.1, y = 0.02 + 0.02 − 0.005.
        assert!(
            (v[1] - 0.1).abs() < 1e-12 && (p[1] - 0.035).abs() < 1e-12,
            "{p:?} {v:?}"
        );
        assert_eq!(a, [0.0, -1.0, 0.0]);
    }
}
