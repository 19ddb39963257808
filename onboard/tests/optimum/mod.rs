//! An independent solve of the shortest common interval vector, to measure
//! the negotiated one against: a log-barrier interior-point method with
//! exact gradients and Hessians (dense Newton steps, Levenberg damping for
//! the non-convex parts), none of `onboard::stretch`'s machinery.
//!
//!   minimise Σ_j Δt_j over Δt ∈ R^n
//!   subject to Δt_j ≥ t_s and Δt_j ≥ ‖d_kj‖/v_max   (every drone k, interval j)
//!              ‖d_ki/Δt_i − d_k,i−1/Δt_{i−1}‖ ≤ a_max (Δt_{i−1} + Δt_i)/2
//!                                                  (every drone k, waypoint i)
//!
//! with d_kj = P_k,j+1 − P_k,j: speed per interval and the non-uniform
//! second difference per waypoint, in Euclidean norm. The acceleration rows
//! are squared, c = (a_max m)² − ‖w‖² ≥ 0, so they are smooth.

/// One drone's steps d_j = P_{j+1} − P_j.
pub struct Steps(pub Vec<[f64; 3]>);

impl Steps {
    /// From waypoints.
    pub fn of(points: &[[f64; 3]]) -> Steps {
        Steps(
            points
                .windows(2)
                .map(|w| [w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]])
                .collect(),
        )
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The problem: every drone's steps, the limits, t_s.
pub struct Problem<'a> {
    /// Steps of each drone.
    pub drones: &'a [Steps],
    /// v_max.
    pub v_max: f64,
    /// a_max.
    pub a_max: f64,
    /// t_s, the lower bound of every interval.
    pub dt: f64,
}

/// Result of the solve.
pub struct Optimum {
    /// The intervals.
    pub t: Vec<f64>,
    /// Outer (barrier) iterations.
    pub outer: usize,
    /// Newton steps in all.
    pub newton: usize,
    /// Largest violation of any constraint at `t` (≤ 0 when feasible).
    pub max_violation: f64,
}

impl Problem<'_> {
    fn n(&self) -> usize {
        self.drones[0].0.len()
    }

    /// Per-interval lower bounds: t_s and every drone's speed.
    fn lower(&self) -> Vec<f64> {
        (0..self.n())
            .map(|j| {
                self.drones
                    .iter()
                    .map(|s| dot(s.0[j], s.0[j]).sqrt() / self.v_max)
                    .fold(self.dt, f64::max)
            })
            .collect()
    }

    /// c = (a m)² − ‖w‖² at corner i of drone `s`, with its gradient and
    /// Hessian in (t_{i−1}, t_i).
    fn corner(&self, s: &Steps, i: usize, t: &[f64]) -> (f64, [f64; 2], [[f64; 2]; 2]) {
        let (d0, d1) = (s.0[i - 1], s.0[i]);
        let (t0, t1) = (t[i - 1], t[i]);
        let w = [
            d1[0] / t1 - d0[0] / t0,
            d1[1] / t1 - d0[1] / t0,
            d1[2] / t1 - d0[2] / t0,
        ];
        let a2 = self.a_max * self.a_max;
        let m = 0.5 * (t0 + t1);
        let c = a2 * m * m - dot(w, w);
        let g = [
            a2 * m - 2.0 * dot(w, d0) / (t0 * t0),
            a2 * m + 2.0 * dot(w, d1) / (t1 * t1),
        ];
        let h00 = 2.0 * dot(d0, d0) / t0.powi(4) - 4.0 * dot(w, d0) / t0.powi(3);
        let h11 = 2.0 * dot(d1, d1) / t1.powi(4) + 4.0 * dot(w, d1) / t1.powi(3);
        let h01 = -2.0 * dot(d0, d1) / (t0 * t0 * t1 * t1);
        let h = [
            [0.5 * a2 - h00, 0.5 * a2 - h01],
            [0.5 * a2 - h01, 0.5 * a2 - h11],
        ];
        (c, g, h)
    }

    /// Smallest slack over all rows (> 0: strictly feasible).
    fn min_slack(&self, t: &[f64], lower: &[f64]) -> f64 {
        let mut m = f64::INFINITY;
        for j in 0..t.len() {
            m = m.min(t[j] - lower[j]);
        }
        for s in self.drones {
            for i in 1..t.len() {
                m = m.min(self.corner(s, i, t).0);
            }
        }
        m
    }

    /// Barrier function Σ t − μ Σ log(slack), +∞ outside.
    fn barrier(&self, t: &[f64], lower: &[f64], mu: f64) -> f64 {
        let mut f: f64 = t.iter().sum();
        for j in 0..t.len() {
            let s = t[j] - lower[j];
            if s <= 0.0 {
                return f64::INFINITY;
            }
            f -= mu * s.ln();
        }
        for s in self.drones {
            for i in 1..t.len() {
                let c = self.corner(s, i, t).0;
                if c <= 0.0 {
                    return f64::INFINITY;
                }
                f -= mu * c.ln();
            }
        }
        f
    }

    /// Solves from a uniform vector long enough to be strictly feasible.
    pub fn solve(&self) -> Optimum {
        let n = self.n();
        let lower = self.lower();
        let top = lower.iter().cloned().fold(0.0, f64::max);
        let mut t = vec![2.0 * top; n];
        while self.min_slack(&t, &lower) <= 0.0 {
            t.iter_mut().for_each(|x| *x *= 2.0);
        }
        let (mut mu, mut outer, mut newton) = (1e-2, 0, 0);
        while mu > 1e-12 {
            outer += 1;
            for _ in 0..200 {
                newton += 1;
                let (g, h) = self.derivatives(&t, &lower, mu);
                let step = damped_newton(&h, &g);
                let decrement: f64 = -g.iter().zip(&step).map(|(a, b)| a * b).sum::<f64>();
                if decrement < 1e-14 {
                    break;
                }
                let f0 = self.barrier(&t, &lower, mu);
                let mut alpha = 1.0;
                let mut moved = false;
                while alpha > 1e-12 {
                    let trial: Vec<f64> = t.iter().zip(&step).map(|(x, d)| x + alpha * d).collect();
                    if self.barrier(&trial, &lower, mu) <= f0 - 1e-4 * alpha * decrement {
                        t = trial;
                        moved = true;
                        break;
                    }
                    alpha *= 0.5;
                }
                if !moved {
                    break;
                }
            }
            mu *= 0.2;
        }
        let max_violation = -self.min_slack(&t, &lower);
        Optimum {
            t,
            outer,
            newton,
            max_violation,
        }
    }

    /// Gradient and Hessian (dense n × n, tridiagonal in fact) of the barrier.
    fn derivatives(&self, t: &[f64], lower: &[f64], mu: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
        let n = t.len();
        let mut g = vec![1.0; n];
        let mut h = vec![vec![0.0; n]; n];
        for j in 0..n {
            let s = t[j] - lower[j];
            g[j] -= mu / s;
            h[j][j] += mu / (s * s);
        }
        for s in self.drones {
            for i in 1..n {
                let (c, gc, hc) = self.corner(s, i, t);
                let idx = [i - 1, i];
                for a in 0..2 {
                    g[idx[a]] -= mu * gc[a] / c;
                    for b in 0..2 {
                        h[idx[a]][idx[b]] += mu * (gc[a] * gc[b] / (c * c) - hc[a][b] / c);
                    }
                }
            }
        }
        (g, h)
    }
}

/// −(H + λI)⁻¹ g with the smallest λ ≥ 0 (from a ladder) that makes the
/// matrix positive definite (Cholesky succeeds).
fn damped_newton(h: &[Vec<f64>], g: &[f64]) -> Vec<f64> {
    let n = g.len();
    let scale = (0..n).map(|i| h[i][i].abs()).fold(1e-12, f64::max);
    let mut lambda = 0.0;
    loop {
        if let Some(l) = cholesky(h, lambda) {
            // L y = −g, Lᵀ x = y.
            let mut y = vec![0.0; n];
            for i in 0..n {
                let s: f64 = (0..i).map(|k| l[i][k] * y[k]).sum();
                y[i] = (-g[i] - s) / l[i][i];
            }
            let mut x = vec![0.0; n];
            for i in (0..n).rev() {
                let s: f64 = (i + 1..n).map(|k| l[k][i] * x[k]).sum();
                x[i] = (y[i] - s) / l[i][i];
            }
            return x;
        }
        lambda = if lambda == 0.0 {
            1e-10 * scale
        } else {
            lambda * 10.0
        };
    }
}

fn cholesky(h: &[Vec<f64>], lambda: f64) -> Option<Vec<Vec<f64>>> {
    let n = h.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = h[i][j] + if i == j { lambda } else { 0.0 };
            s -= (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}
