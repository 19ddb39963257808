//! What the re-solve keeps between iterations and between solves: the QP's
//! rows rounded to f32 once, the penalties, and the banded factor of the
//! x-system P + σI + AᵀRA, which only changes when ρ or the constraint
//! matrix does (a shifted start state or new targets change b and q only).
//!
//! The slacks decouple from the positions in that matrix: a slack appears
//! only in its bound row and in row 0 of its own cone, and no position
//! does. So the system is the positions' banded matrix (2(N − 1) unknowns,
//! half-bandwidth 5, as the interior-point method's) plus a diagonal, of
//! which there are only two distinct values (speed and acceleration slacks).

use super::super::banded::BandedCholesky;
use super::super::problem::{
    linear_row, q_and_constant, soc_b, Layout, QpInput, HALF_BANDWIDTH, MAX_HALF_PLANES,
    MAX_POSITIONS, MAX_SOC, MAX_STAGES, MAX_VARS,
};

/// Rows on the positions: two lateral sides per free waypoint, then the
/// inter-drone half-planes.
pub const MAX_POSITION_ROWS: usize = 2 * MAX_STAGES + MAX_HALF_PLANES;

/// One Q⁴ block's A in f32: row 0 is −`bound` at `slack`, rows 1 and 2
/// are Σ_t coef_t·x_{pos_t + c} (c = 0, 1), row 3 has no unknowns.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stencil {
    pub slack: usize,
    pub bound: f32,
    pub pos: [usize; 3],
    pub coef: [f32; 3],
    pub taps: usize,
    /// The block's penalty ρ_j.
    pub rho: f32,
}

impl Stencil {
    /// A·v over the block's four rows.
    #[inline(always)]
    pub fn a_mul(&self, v: &[f32]) -> [f32; 4] {
        let (p, c) = (&self.pos, &self.coef);
        let mut xy = [0.0f32; 2];
        for (i, o) in xy.iter_mut().enumerate() {
            let mut s = 0.0;
            for t in 0..self.taps {
                s += c[t] * v[p[t] + i];
            }
            *o = s;
        }
        [-self.bound * v[self.slack], xy[0], xy[1], 0.0]
    }

    /// out += Aᵀ·y over the four rows.
    #[inline(always)]
    pub fn add_at(&self, y: &[f32; 4], out: &mut [f32]) {
        out[self.slack] -= self.bound * y[0];
        for t in 0..self.taps {
            let (p, c) = (self.pos[t], self.coef[t]);
            out[p] += c * y[1];
            out[p + 1] += c * y[2];
        }
    }
}

/// The f32 problem data and the factorisation (see the module doc).
#[derive(Clone)]
pub struct Cache {
    pub(crate) lay: Layout,
    /// a of each position row (on x and y of one waypoint) (m_pos × 2).
    pub(crate) prow_a: [[f32; 2]; MAX_POSITION_ROWS],
    /// b of each position row, tightened by the hard margin (m_pos).
    pub(crate) prow_b: [f32; MAX_POSITION_ROWS],
    /// Index of the x offset of the row's waypoint (m_pos).
    pub(crate) prow_col: [u16; MAX_POSITION_ROWS],
    /// b of each Q⁴ block (k × 4).
    pub(crate) soc_b: [[f32; 4]; MAX_SOC],
    /// q (n).
    pub(crate) q: [f32; MAX_VARS],
    /// The objective's constant c (f64, as the interior-point method's).
    pub(crate) constant: f64,
    /// 1/t_s and 1/t_s² (the stencils' coefficients), v_max, a_max.
    k: f32,
    k2: f32,
    v_max: f32,
    a_max: f32,
    /// 2λ_o and 2λ_as (P's coefficients).
    pub(crate) two_track: f32,
    pub(crate) two_smooth: f32,
    /// ρ and σ of the current factorisation.
    pub(crate) rho: f32,
    sigma: f32,
    /// Penalties of the bound rows, the position rows and the speed and
    /// acceleration cones (ρ over each family's largest squared row norm).
    pub(crate) rho_bound: f32,
    pub(crate) rho_prow: f32,
    rho_speed: f32,
    rho_accel: f32,
    /// 1 / (σ + ρ_bound + ρ_cone·bound²) of a speed and an acceleration
    /// slack: the diagonal part of the x-system.
    inv_speed: f32,
    inv_accel: f32,
    /// The positions' part of P + σI + AᵀRA, factored (2(N−1) × 6, banded).
    band: BandedCholesky<MAX_POSITIONS, { HALF_BANDWIDTH + 1 }, f32>,
    /// Whether `band` holds a valid factor of the current matrix.
    factored: bool,
    /// Factorisations since the solver was made (each one is O(N)).
    pub(crate) factorisations: u32,
}

impl Default for Cache {
    fn default() -> Self {
        Self::new()
    }
}

impl Cache {
    /// An empty cache (nothing factored).
    pub const fn new() -> Self {
        Self {
            lay: Layout::EMPTY,
            prow_a: [[0.0; 2]; MAX_POSITION_ROWS],
            prow_b: [0.0; MAX_POSITION_ROWS],
            prow_col: [0; MAX_POSITION_ROWS],
            soc_b: [[0.0; 4]; MAX_SOC],
            q: [0.0; MAX_VARS],
            constant: 0.0,
            k: 0.0,
            k2: 0.0,
            v_max: 0.0,
            a_max: 0.0,
            two_track: 0.0,
            two_smooth: 0.0,
            rho: 0.0,
            sigma: 0.0,
            rho_bound: 0.0,
            rho_prow: 0.0,
            rho_speed: 0.0,
            rho_accel: 0.0,
            inv_speed: 0.0,
            inv_accel: 0.0,
            band: BandedCholesky::new(),
            factored: false,
            factorisations: 0,
        }
    }

    /// Number of position rows of the loaded problem.
    #[inline]
    pub(crate) fn n_prow(&self) -> usize {
        self.lay.n_lin - self.lay.n_slack
    }

    /// Rounds `inp`'s rows to f32 (position rows tightened by `margin`).
    /// Whatever enters the x-system's matrix is compared with what is
    /// loaded, and a change drops the factor; b and q never do.
    pub(crate) fn load(&mut self, inp: &QpInput, lay: &Layout, margin: f32) {
        let mut same = self.factored && self.lay == *lay;
        self.lay = *lay;
        let scalars = [
            (1.0 / inp.dt) as f32,
            (1.0 / inp.dt * (1.0 / inp.dt)) as f32,
            inp.v_max as f32,
            inp.a_max as f32,
            (2.0 * inp.weights.track) as f32,
            (2.0 * inp.weights.smooth) as f32,
        ];
        let old = [
            self.k,
            self.k2,
            self.v_max,
            self.a_max,
            self.two_track,
            self.two_smooth,
        ];
        same &= scalars == old;
        [
            self.k,
            self.k2,
            self.v_max,
            self.a_max,
            self.two_track,
            self.two_smooth,
        ] = scalars;
        let margin = f64::from(margin);
        for r in 0..self.n_prow() {
            let row = linear_row(inp, lay, lay.n_slack + r);
            let a = [row.val[0] as f32, row.val[1] as f32];
            same &= self.prow_a[r] == a && self.prow_col[r] == row.idx[0];
            self.prow_a[r] = a;
            self.prow_col[r] = row.idx[0];
            self.prow_b[r] = (row.b - margin) as f32;
        }
        let inv_dt = 1.0 / inp.dt;
        for j in 0..lay.n_slack {
            self.soc_b[j] = soc_b(inp, lay, inv_dt, j).map(|v| v as f32);
        }
        let mut q = [0.0f64; MAX_VARS];
        self.constant = q_and_constant(inp, lay, &mut q);
        for (d, s) in self.q[..lay.n_var].iter_mut().zip(&q) {
            *d = *s as f32;
        }
        self.factored = same;
    }

    /// The f32 stencil of Q⁴ block `j` (as `problem::soc_stencil`).
    #[inline(always)]
    pub(crate) fn stencil(&self, j: usize) -> Stencil {
        let lay = &self.lay;
        if j < lay.n_speed {
            let p0 = 2 * j;
            let older = j >= 1;
            Stencil {
                slack: lay.n_pos + j,
                bound: self.v_max,
                pos: [p0, if older { p0 - 2 } else { p0 }, p0],
                coef: [-self.k, if older { self.k } else { 0.0 }, 0.0],
                taps: 1 + usize::from(older),
                rho: self.rho_speed,
            }
        } else {
            let i = j - lay.n_speed;
            let p0 = 2 * (i + 1);
            let oldest = i >= 1;
            let k2 = self.k2;
            Stencil {
                slack: lay.n_pos + j,
                bound: self.a_max,
                pos: [p0, p0 - 2, if oldest { p0 - 4 } else { p0 }],
                coef: [-k2, 2.0 * k2, if oldest { -k2 } else { 0.0 }],
                taps: 2 + usize::from(oldest),
                rho: self.rho_accel,
            }
        }
    }

    /// Whether a factor of the current matrix with penalty `rho` exists.
    pub(crate) fn is_factored(&self, rho: f32, sigma: f32) -> bool {
        self.factored && self.rho == rho && self.sigma == sigma
    }

    /// Sets the penalties for `rho` and factors P + σI + AᵀRA; false if a
    /// pivot failed (it cannot for valid data: the matrix is P + σI plus
    /// positive semidefinite terms, but NaNs are refused, not factored).
    pub(crate) fn factor(&mut self, rho: f32, sigma: f32) -> bool {
        let lay = self.lay;
        self.rho = rho;
        self.sigma = sigma;
        self.factorisations = self.factorisations.saturating_add(1);
        let (k, k2) = (self.k, self.k2);
        self.rho_bound = rho;
        self.rho_prow = rho;
        self.rho_speed = rho / (self.v_max * self.v_max).max(2.0 * k * k);
        self.rho_accel = rho / (self.a_max * self.a_max).max(6.0 * k2 * k2);
        self.inv_speed = 1.0 / (sigma + self.rho_bound + self.rho_speed * self.v_max * self.v_max);
        self.inv_accel = 1.0 / (sigma + self.rho_bound + self.rho_accel * self.a_max * self.a_max);
        self.factored = false;
        if self.band.reset(lay.n_pos).is_err() {
            return false;
        }
        for i in 0..lay.n_pos {
            self.band.add_lower(i, i, self.two_track + sigma);
        }
        // 2λ_as·aaᵀ of every second difference, x and y alike (as the
        // interior-point method's `band_constant`).
        super::super::kkt::add_second_differences(&mut self.band, &lay, self.two_smooth);
        let rp = self.rho_prow;
        for r in 0..self.n_prow() {
            let [a0, a1] = self.prow_a[r];
            let c = usize::from(self.prow_col[r]);
            let m = [[rp * a0 * a0, rp * a0 * a1], [rp * a1 * a0, rp * a1 * a1]];
            self.band.add_lower_2x2(c, c, &m);
        }
        for j in 0..lay.n_slack {
            let st = self.stencil(j);
            for t1 in 0..st.taps {
                for t2 in t1..st.taps {
                    let v = st.rho * st.coef[t1] * st.coef[t2];
                    let d = [[v, 0.0], [0.0, v]];
                    self.band.add_lower_2x2(st.pos[t1], st.pos[t2], &d);
                }
            }
        }
        self.factored = self.band.factor().is_ok();
        self.factored
    }

    /// Solves (P + σI + AᵀRA)·v = rhs in place.
    pub(crate) fn solve(&self, v: &mut [f32]) {
        let lay = &self.lay;
        self.band.solve_in_place(&mut v[..lay.n_pos]);
        for j in 0..lay.n_slack {
            let inv = if j < lay.n_speed {
                self.inv_speed
            } else {
                self.inv_accel
            };
            v[lay.n_pos + j] *= inv;
        }
    }
}
