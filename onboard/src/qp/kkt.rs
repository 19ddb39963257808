//! The workspace of the interior-point solver and its linear algebra: the
//! reduced normal equations of the KKT system, assembled into a banded
//! matrix and solved with iterative refinement.
//!
//! Each Newton step solves K·[Δx; Δz] = [r₁; r₂] with K = [P Aᵀ; A −W²].
//! Eliminating Δz = W⁻²(AΔx − r₂) leaves (P + AᵀW⁻²A)·Δx = r₁ + AᵀW⁻²r₂.
//! Every slack variable touches only its own bound row and its own cone, so
//! its row of that matrix is a diagonal entry plus a few couplings to
//! positions; it is eliminated too (a rank-one update per slack), which
//! leaves a matrix over the 2(N − 1) positions with half-bandwidth 5.
//! Nothing of size m (the number of constraint rows) is stored except the
//! iterate s and z: rows of A, the scaling W and the step's per-row terms
//! are recomputed from the input when needed.

use super::banded::BandedCholesky;
use super::cones::{self, Scaling, V4};
use super::problem::{
    linear_row, p_mul, p_mul_add, smooth_term, soc_rows, Layout, QpInput, Row, HALF_BANDWIDTH,
    MAX_LINEAR_ROWS, MAX_POSITIONS, MAX_SOC, MAX_VARS,
};

/// One cone block's rows (A, b) with its current s and z.
#[derive(Clone, Copy)]
pub(crate) struct Block {
    /// 1 (nonnegative row) or 4 (second-order cone).
    pub dim: usize,
    pub rows: [Row; 4],
    pub s: V4,
    pub z: V4,
}

impl Block {
    /// A·v over the block's rows.
    #[inline]
    pub fn a_mul(&self, v: &[f64]) -> V4 {
        let mut out = [0.0; 4];
        for (o, r) in out.iter_mut().zip(&self.rows[..self.dim]) {
            *o = r.dot(v);
        }
        out
    }

    /// b over the block's rows.
    #[inline]
    pub fn b(&self) -> V4 {
        let mut out = [0.0; 4];
        for (o, r) in out.iter_mut().zip(&self.rows[..self.dim]) {
            *o = r.b;
        }
        out
    }

    /// out += Aᵀ·y.
    #[inline]
    pub fn add_at(&self, y: &V4, out: &mut [f64]) {
        for (r, &yi) in self.rows[..self.dim].iter().zip(y) {
            r.add_scaled_to(yi, out);
        }
    }
}

/// Which right-hand side of the Newton system a step uses.
#[derive(Clone, Copy, Debug)]
pub(crate) enum StepKind {
    /// Mehrotra's predictor: d_s = λ∘λ, residuals in full.
    Affine,
    /// Mehrotra's corrector around the affine step stored in `dx_aff`.
    Combined {
        /// σ·μ, the centring target.
        sigma_mu: f64,
    },
}

/// All the solver's mutable state for the largest problem, in fixed arrays.
#[derive(Clone)]
pub struct Workspace {
    pub(crate) lay: Layout,
    /// Primal unknowns x (n).
    pub(crate) x: [f64; MAX_VARS],
    /// Slacks and duals of the nonnegative rows (m_lin).
    pub(crate) s_lin: [f64; MAX_LINEAR_ROWS],
    pub(crate) z_lin: [f64; MAX_LINEAR_ROWS],
    /// Slacks and duals of the Q⁴ blocks (k × 4).
    pub(crate) s_soc: [V4; MAX_SOC],
    pub(crate) z_soc: [V4; MAX_SOC],
    /// Current scaled direction Δz̃ = W·Δz of the nonnegative rows and the
    /// Q⁴ blocks, kept as an unknown of its own (m).
    pub(crate) dz_lin: [f64; MAX_LINEAR_ROWS],
    pub(crate) dz_soc: [V4; MAX_SOC],
    /// Dual residual P·x + Aᵀz + q (n).
    pub(crate) rx: [f64; MAX_VARS],
    /// Affine (predictor) direction Δx (n); the right-hand side of the
    /// cold start's solve before the first iteration.
    pub(crate) dx_aff: [f64; MAX_VARS],
    /// Current direction Δx (n).
    pub(crate) dx: [f64; MAX_VARS],
    /// Refinement residual and scratch: q, Aᵀz (n).
    pub(crate) work: [f64; MAX_VARS],
    /// Second refinement accumulator (n), and between its uses the reduced
    /// solve's scratch (2 × slacks).
    pub(crate) work2: [f64; MAX_VARS],
    /// KKT residual of the last checked first solve, to predict whether a
    /// check can pay.
    pub(crate) last_err: f64,
    /// NT scaling (w̄, η) of every Q⁴ block for the current (s, z),
    /// refreshed once per iteration (k × 5).
    pub(crate) sc_soc: [[f64; 5]; MAX_SOC],
    /// ε of the current factorisation.
    pub(crate) reg: f64,
    /// Mehrotra corrector W(λ \ u) of every Q⁴ block for the current step
    /// (zero for the predictor), computed once per step (k × 4).
    pub(crate) corr_soc: [V4; MAX_SOC],
    /// Reduced normal matrix and its factor (2(N−1) × 6, banded).
    pub(crate) band: BandedCholesky<MAX_POSITIONS, { HALF_BANDWIDTH + 1 }>,
}

// `work2` doubles as the reduced solve's γ/d scratch.
const _: () = assert!(2 * MAX_SOC <= MAX_VARS);

impl Default for Workspace {
    fn default() -> Self {
        Self::new()
    }
}

impl Workspace {
    /// A zeroed workspace.
    pub const fn new() -> Self {
        Self {
            lay: Layout {
                n_waypoints: 0,
                n_pos: 0,
                n_speed: 0,
                n_accel: 0,
                n_slack: 0,
                n_var: 0,
                n_half: 0,
                n_lin: 0,
            },
            x: [0.0; MAX_VARS],
            s_lin: [0.0; MAX_LINEAR_ROWS],
            z_lin: [0.0; MAX_LINEAR_ROWS],
            s_soc: [[0.0; 4]; MAX_SOC],
            z_soc: [[0.0; 4]; MAX_SOC],
            dz_lin: [0.0; MAX_LINEAR_ROWS],
            dz_soc: [[0.0; 4]; MAX_SOC],
            rx: [0.0; MAX_VARS],
            dx_aff: [0.0; MAX_VARS],
            dx: [0.0; MAX_VARS],
            work: [0.0; MAX_VARS],
            work2: [0.0; MAX_VARS],
            last_err: f64::INFINITY,
            sc_soc: [[1.0, 0.0, 0.0, 0.0, 1.0]; MAX_SOC],
            reg: 0.0,
            corr_soc: [[0.0; 4]; MAX_SOC],
            band: BandedCholesky::new(),
        }
    }

    /// Number of cone blocks (nonnegative rows, then SOC blocks).
    #[inline]
    pub(crate) fn n_blocks(&self) -> usize {
        self.lay.n_lin + self.lay.n_slack
    }

    /// Block `k` with its current s, z.
    #[inline]
    pub(crate) fn block(&self, inp: &QpInput, k: usize) -> Block {
        make_block(
            inp,
            &self.lay,
            &self.s_lin,
            &self.z_lin,
            &self.s_soc,
            &self.z_soc,
            k,
        )
    }

    /// Writes s, z of block `k`.
    #[inline]
    pub(crate) fn set_block(&mut self, k: usize, s: &V4, z: &V4) {
        if k < self.lay.n_lin {
            self.s_lin[k] = s[0];
            self.z_lin[k] = z[0];
        } else {
            let j = k - self.lay.n_lin;
            self.s_soc[j] = *s;
            self.z_soc[j] = *z;
        }
    }

    /// Recomputes the cached Q⁴ scalings; false if a block left its cone.
    fn refresh_scalings(&mut self) -> bool {
        for j in 0..self.lay.n_slack {
            match Scaling::new(4, &self.s_soc[j], &self.z_soc[j]) {
                Some(sc) => self.sc_soc[j] = sc.to_raw(),
                None => return false,
            }
        }
        self.s_lin[..self.lay.n_lin]
            .iter()
            .zip(&self.z_lin[..self.lay.n_lin])
            .all(|(s, z)| *s > 0.0 && *z > 0.0)
    }

    /// Builds and factors the reduced normal matrix of the regularised KKT
    /// system [P + εI, Aᵀ; A, −(W² + εI)] for the current (s, z): the
    /// weights are (W² + εI)⁻¹ ≤ 1/ε, which keeps the banded Cholesky
    /// accurate however close to the boundary an active constraint is. It
    /// only preconditions: refinement solves the unregularised system.
    /// Returns false when a block left its cone or a pivot failed.
    ///
    /// With `affine_rhs` the same pass also forms the predictor's right side
    /// −r_x + AᵀH̃g into `dx` (g = b − Ax; the rows and scalings are at hand
    /// here, in the order [`solve_step`](Self::solve_step) would sum them,
    /// so the result is bit for bit the same) and zeroes the correctors:
    /// the predictor's [`solve_step`](Self::solve_step) then skips its own
    /// right-side pass.
    pub(crate) fn assemble(&mut self, inp: &QpInput, reg: f64, affine_rhs: bool) -> bool {
        let lay = self.lay;
        self.reg = reg;
        if !self.refresh_scalings() || self.band.reset(lay.n_pos).is_err() {
            return false;
        }
        let hw = |s: f64, z: f64| z / (s + reg * z);
        if affine_rhs {
            for i in 0..lay.n_var {
                self.dx[i] = -self.rx[i];
            }
            for r in 0..lay.n_slack {
                let a = linear_row(inp, &lay, r);
                let g = a.b - a.dot(&self.x);
                a.add_scaled_to(hw(self.s_lin[r], self.z_lin[r]) * g, &mut self.dx);
            }
        }
        let two_track = 2.0 * inp.weights.track;
        for i in 0..lay.n_pos {
            self.band.add_lower(i, i, two_track + reg);
        }
        let two_smooth = 2.0 * inp.weights.smooth;
        for t in 0..lay.n_accel {
            for c in 0..2 {
                let a = smooth_term(inp, &lay, t, c);
                add_outer(&mut self.band, two_smooth, &a, &a);
            }
        }
        for r in lay.n_slack..lay.n_lin {
            let a = linear_row(inp, &lay, r);
            let (s, z) = (self.s_lin[r], self.z_lin[r]);
            add_outer(&mut self.band, z / (s + reg * z), &a, &a);
            if affine_rhs {
                let g = a.b - a.dot(&self.x);
                a.add_scaled_to(hw(s, z) * g, &mut self.dx);
            }
        }
        for j in 0..lay.n_slack {
            let sc = Scaling::from_raw(&self.sc_soc[j]);
            let rows = soc_rows(inp, &lay, j);
            if affine_rhs {
                self.corr_soc[j] = [0.0; 4];
                let g: V4 = core::array::from_fn(|i| rows[i].b - rows[i].dot(&self.x));
                let y = sc.h_apply(reg, &g);
                for (r, &yi) in rows.iter().zip(&y) {
                    r.add_scaled_to(yi, &mut self.dx);
                }
            }
            let [d, g1, g2] =
                elimination(&lay, &self.s_lin, &self.z_lin, &sc, reg, rows[0].val[0], j);
            let g = [g1, g2];
            let e = |i: usize| -> V4 { core::array::from_fn(|a| if a == i { 1.0 } else { 0.0 }) };
            let (h1, h2) = (sc.h_apply(reg, &e(1)), sc.h_apply(reg, &e(2)));
            let h = [[h1[1], h1[2]], [h2[1], h2[2]]];
            for a in 0..2 {
                for b in 0..2 {
                    let coef = h[a][b] - g[a] * g[b] / d;
                    add_outer(&mut self.band, coef, &rows[a + 1], &rows[b + 1]);
                }
            }
        }
        self.band.factor().is_ok()
    }

    /// Solves the normal equations for the right side held in `dx_aff`
    /// into `dx`, with iterative refinement (the cold start's W = I solve).
    pub(crate) fn solve_normal(&mut self, inp: &QpInput, max_ref: u32, reltol: f64) {
        let Workspace {
            lay,
            s_lin,
            z_lin,
            s_soc,
            z_soc,
            sc_soc,
            reg,
            band,
            dx_aff: rhs,
            work,
            work2,
            dx,
            ..
        } = self;
        let kkt = Kkt {
            lay,
            s_lin,
            z_lin,
            sc_soc,
            reg: *reg,
            band,
        };
        let it = Iterate {
            s_lin,
            z_lin,
            s_soc,
            z_soc,
        };
        let out = dx;
        let n = lay.n_var;
        let (rhs, out, work) = (&rhs[..n], &mut out[..n], &mut work[..n]);
        out.copy_from_slice(rhs);
        kkt.reduced_solve(inp, out, work2);
        let bnorm = inf_norm(rhs);
        let mut last = f64::INFINITY;
        for _ in 0..max_ref {
            it.normal_mul(inp, lay, out, work);
            for (w, r) in work.iter_mut().zip(rhs) {
                *w = r - *w;
            }
            let rn = inf_norm(work);
            if rn <= reltol * (1.0 + bnorm) || rn >= 0.5 * last {
                break;
            }
            last = rn;
            kkt.reduced_solve(inp, work, work2);
            for (o, w) in out.iter_mut().zip(work.iter()) {
                *o += w;
            }
        }
    }

    /// Newton direction for `kind` into `dx` and `dz_*`: solves
    /// K·[Δx; Δz] = [−r_x; r₂], K = [P Aᵀ; A −W²], by the regularised
    /// factorisation and iterative refinement on K itself, and returns the
    /// longest step ≤ 1 that keeps s and z in their cones.
    ///
    /// A Q⁴ block works in the NT-scaled form (unknown Δz̃ = W·Δz, second
    /// row W⁻¹AΔx − Δz̃ = W⁻¹r₂, as in CVXOPT): its residual
    /// e_z̃ = W⁻¹(r₂ − AΔx) + Δz̃ never multiplies by the 4 × 4 W², whose
    /// condition number near the boundary (~1e16) would swamp it, and its
    /// correction uses only the bounded functions of W of
    /// [`Scaling::apply`]. A nonnegative row keeps Δz itself: its scalar
    /// e_z = r₂ − aΔx + (s/z)Δz is exact to rounding either way, and needs
    /// no square root. Refinement stops at `tol` (absolute, on the largest
    /// residual entry) or when it stops paying.
    ///
    /// One pass over the rows does all the per-row work of a check: the
    /// new Δz (first time), both residuals and the step length, so a solve
    /// that needs no correction reads every row twice (right side, check).
    /// With `rhs_ready` a predictor step takes its right side from `dx`,
    /// where [`assemble`](Self::assemble) put it, and reads every row once.
    pub(crate) fn solve_step(
        &mut self,
        inp: &QpInput,
        kind: StepKind,
        reg: f64,
        max_ref: u32,
        tol: f64,
        rhs_ready: bool,
    ) -> f64 {
        let Workspace {
            lay,
            x,
            s_lin,
            z_lin,
            s_soc,
            z_soc,
            dz_lin,
            dz_soc,
            rx,
            dx_aff,
            dx,
            work,
            work2,
            sc_soc,
            corr_soc,
            band,
            last_err,
            ..
        } = self;
        let kkt = Kkt {
            lay,
            s_lin,
            z_lin,
            sc_soc,
            reg,
            band,
        };
        let n = lay.n_var;
        let hw = |s: f64, z: f64| z / (s + reg * z);
        // Right side: −r_x + AᵀH̃r₂ (the predictor's was formed by
        // `assemble`), then Δx = M̃⁻¹(…).
        if !(matches!(kind, StepKind::Affine) && rhs_ready) {
            for i in 0..n {
                dx[i] = -rx[i];
            }
            for r in 0..lay.n_lin {
                let row = linear_row(inp, lay, r);
                let (_, r2, _) = lin_rhs(&row, s_lin[r], z_lin[r], &x[..], &dx_aff[..], kind);
                row.add_scaled_to(hw(s_lin[r], z_lin[r]) * r2, &mut dx[..]);
            }
            // The Q⁴ correctors are set in the same pass (zero for the
            // predictor, Mehrotra's term from `dx_aff` for the corrector): they
            // need the same block and scaling.
            for j in 0..lay.n_slack {
                let blk = soc_block(inp, lay, s_soc, z_soc, j);
                let sc = Scaling::from_raw(&sc_soc[j]);
                corr_soc[j] = match kind {
                    StepKind::Affine => [0.0; 4],
                    StepKind::Combined { sigma_mu } => {
                        soc_corrector(&x[..], &dx_aff[..], &blk, &sc, sigma_mu)
                    }
                };
                let (_, r2, _) = soc_rhs(&x[..], &blk, &corr_soc[j]);
                blk.add_at(&sc.h_apply(reg, &r2), &mut dx[..]);
            }
        }
        kkt.reduced_solve(inp, &mut dx[..n], &mut work2[..]);
        // The predictor only feeds the step length, σ and the corrector
        // term: it is not refined. The corrector skips the residual when
        // the last measured first-solve error was far below this tolerance
        // (tolerances shrink every iteration, so the end is always checked).
        let check = matches!(kind, StepKind::Combined { .. }) && *last_err > 0.01 * tol;
        let mut first = true;
        let mut last = f64::INFINITY;
        let mut corrections = 0;
        loop {
            // Check pass: (first) Δz = H̃(AΔx − r₂); work = Σ AᵀΔz,
            // work2 = Σ AᵀH̃e_z; ‖e_z‖; step length of (Δx, Δz).
            if check {
                work[..n].fill(0.0);
                work2[..n].fill(0.0);
            }
            let mut en = 0.0f64;
            let mut alpha = 1.0f64;
            for r in 0..lay.n_lin {
                let row = linear_row(inp, lay, r);
                let (sr, zr) = (s_lin[r], z_lin[r]);
                let (ws, r2, _) = lin_rhs(&row, sr, zr, &x[..], &dx_aff[..], kind);
                let adx = row.dot(&dx[..]);
                if first {
                    dz_lin[r] = hw(sr, zr) * (adx - r2);
                }
                let dz = dz_lin[r];
                if check {
                    row.add_scaled_to(dz, &mut work[..]);
                    let ez = r2 - adx + sr / zr * dz;
                    en = en.max(ez.abs());
                    row.add_scaled_to(hw(sr, zr) * ez, &mut work2[..]);
                }
                let ds = r2 - adx - ws;
                if ds < 0.0 {
                    alpha = alpha.min(-sr / ds);
                }
                if dz < 0.0 {
                    alpha = alpha.min(-zr / dz);
                }
            }
            for j in 0..lay.n_slack {
                let blk = soc_block(inp, lay, s_soc, z_soc, j);
                let sc = Scaling::from_raw(&sc_soc[j]);
                let (ws, r2, _) = soc_rhs(&x[..], &blk, &corr_soc[j]);
                let adx = blk.a_mul(&dx[..]);
                let t: V4 = core::array::from_fn(|i| r2[i] - adx[i]);
                if first {
                    dz_soc[j] = sc.wh_apply(reg, &core::array::from_fn(|i| -t[i]));
                }
                let dzs = dz_soc[j];
                let dz = sc.mul_winv(&dzs);
                if check {
                    blk.add_at(&dz, &mut work[..]);
                    let wt = sc.mul_winv(&t);
                    let ez: V4 = core::array::from_fn(|i| wt[i] + dzs[i]);
                    en = en.max(inf_norm(&ez));
                    blk.add_at(&sc.wh_apply(reg, &ez), &mut work2[..]);
                }
                let ds: V4 = core::array::from_fn(|i| t[i] - ws[i]);
                alpha = cones::step_length(4, &blk.s, &ds, alpha);
                alpha = cones::step_length(4, &blk.z, &dz, alpha);
            }
            if !check {
                return alpha;
            }
            // e_x = −r_x − PΔx − AᵀΔz; the correction's right side e_x + AᵀH̃e_z
            // goes to work.
            p_mul_add(inp, lay, &dx[..], &mut work[..]);
            for i in 0..n {
                let ex = -rx[i] - work[i];
                en = en.max(ex.abs());
                work[i] = ex + work2[i];
            }
            if first {
                *last_err = en;
            }
            first = false;
            if en <= tol || en >= 0.5 * last || corrections >= max_ref {
                return alpha;
            }
            last = en;
            corrections += 1;
            // δx = M̃⁻¹(…); δz = H̃(aδx − e_z) (rows),
            // δz̃ = WH̃·Aδx − (I − εH̃)·e_z̃ (cones); e_z at the old Δx.
            // work2 (read into work above) is free again: scratch.
            kkt.reduced_solve(inp, &mut work[..n], &mut work2[..]);
            for r in 0..lay.n_lin {
                let row = linear_row(inp, lay, r);
                let (sr, zr) = (s_lin[r], z_lin[r]);
                let (_, r2, _) = lin_rhs(&row, sr, zr, &x[..], &dx_aff[..], kind);
                let ez = r2 - row.dot(&dx[..]) + sr / zr * dz_lin[r];
                dz_lin[r] += hw(sr, zr) * (row.dot(&work[..]) - ez);
            }
            for j in 0..lay.n_slack {
                let blk = soc_block(inp, lay, s_soc, z_soc, j);
                let sc = Scaling::from_raw(&sc_soc[j]);
                let dz = dz_soc[j];
                let ez = scaled_res(&blk, &sc, &x[..], &corr_soc[j], &dx[..], &dz);
                let p1 = sc.wh_apply(reg, &blk.a_mul(&work[..]));
                let p2 = sc.eh_apply(reg, &ez);
                dz_soc[j] = core::array::from_fn(|i| dz[i] + p1[i] - ez[i] + p2[i]);
            }
            for i in 0..n {
                dx[i] += work[i];
            }
        }
    }

    /// Stored Δz of nonnegative row `r`.
    #[inline]
    pub(crate) fn dz_lin(&self, r: usize) -> f64 {
        self.dz_lin[r]
    }

    /// Stored scaled Δz̃ = W·Δz of Q⁴ block `j`.
    #[inline]
    pub(crate) fn dz_soc(&self, j: usize) -> V4 {
        self.dz_soc[j]
    }
}

/// Borrowed view of the factorisation.
struct Kkt<'a> {
    lay: &'a Layout,
    s_lin: &'a [f64],
    z_lin: &'a [f64],
    sc_soc: &'a [[f64; 5]],
    reg: f64,
    band: &'a BandedCholesky<MAX_POSITIONS, { HALF_BANDWIDTH + 1 }>,
}

/// (d_j, γ₁, γ₂) of eliminating slack `j` from the regularised normal
/// matrix: its diagonal (cone row 0 and bound row) and its couplings to the
/// cone's x and y rows. `a0` is A's entry of the slack in cone row 0.
#[inline]
fn elimination(
    lay: &Layout,
    s_lin: &[f64],
    z_lin: &[f64],
    sc: &Scaling,
    reg: f64,
    a0: f64,
    j: usize,
) -> [f64; 3] {
    let col = sc.h_apply(reg, &[1.0, 0.0, 0.0, 0.0]);
    let (sb, zb) = (s_lin[j], z_lin[j]);
    let _ = lay;
    let d = a0 * a0 * col[0] + zb / (sb + reg * zb) + reg;
    [d, a0 * col[1], a0 * col[2]]
}

/// Borrowed view of the iterate, for the W = I start's refinement.
struct Iterate<'a> {
    s_lin: &'a [f64],
    z_lin: &'a [f64],
    s_soc: &'a [V4],
    z_soc: &'a [V4],
}

impl Iterate<'_> {
    /// out = (P + AᵀW⁻²A)·v, exactly (no regularisation).
    fn normal_mul(&self, inp: &QpInput, lay: &Layout, v: &[f64], out: &mut [f64]) {
        p_mul(inp, lay, v, out);
        for r in 0..lay.n_lin {
            let a = linear_row(inp, lay, r);
            let w = self.z_lin[r] / self.s_lin[r];
            a.add_scaled_to(w * a.dot(v), out);
        }
        for j in 0..lay.n_slack {
            let Some(sc) = Scaling::new(4, &self.s_soc[j], &self.z_soc[j]) else {
                continue;
            };
            let rows = soc_rows(inp, lay, j);
            let u: V4 = core::array::from_fn(|i| rows[i].dot(v));
            let y = sc.mul_w2inv(&u);
            for (r, yi) in rows.iter().zip(y) {
                r.add_scaled_to(yi, out);
            }
        }
    }
}

/// e_z̃ = W⁻¹(r₂ − AΔx) + Δz̃ of one Q⁴ block.
#[inline]
fn scaled_res(blk: &Block, sc: &Scaling, x: &[f64], corr: &V4, dx: &[f64], dz: &V4) -> V4 {
    let (_, r2, _) = soc_rhs(x, blk, corr);
    let adx = blk.a_mul(dx);
    let t: V4 = core::array::from_fn(|i| r2[i] - adx[i]);
    let wt = sc.mul_winv(&t);
    core::array::from_fn(|i| wt[i] + dz[i])
}

impl Kkt<'_> {
    /// Solves the (regularised) reduced system in place on `v` (n).
    /// `scratch` (≥ 2·slacks) keeps each slack's γ/d between the
    /// elimination and the back-substitution, so the elimination (a
    /// function of W) is evaluated once per slack, not twice.
    fn reduced_solve(&self, inp: &QpInput, v: &mut [f64], scratch: &mut [f64]) {
        let lay = self.lay;
        for j in 0..lay.n_slack {
            let rows = soc_rows(inp, lay, j);
            let [d, g1, g2] = elimination(
                lay,
                self.s_lin,
                self.z_lin,
                &Scaling::from_raw(&self.sc_soc[j]),
                self.reg,
                rows[0].val[0],
                j,
            );
            let k = lay.slack(j);
            let f = v[k] / d;
            v[k] = f;
            scratch[2 * j] = g1 / d;
            scratch[2 * j + 1] = g2 / d;
            rows[1].add_scaled_to(-g1 * f, v);
            rows[2].add_scaled_to(-g2 * f, v);
        }
        self.band.solve_in_place(&mut v[..lay.n_pos]);
        for j in 0..lay.n_slack {
            let rows = soc_rows(inp, lay, j);
            let c = scratch[2 * j] * rows[1].dot(v) + scratch[2 * j + 1] * rows[2].dot(v);
            v[lay.slack(j)] -= c;
        }
    }
}

/// (W(λ\d_s), r₂, g) of nonnegative row `row` with slack `s` and dual
/// `z`: the scalar case of [`block_rhs`], with no square roots (for a
/// scalar, (W⁻¹Δs)(WΔz) = ΔsΔz and W(λ\u) = u/z).
#[inline]
pub(crate) fn lin_rhs(
    row: &Row,
    s: f64,
    z: f64,
    x: &[f64],
    dx_aff: &[f64],
    kind: StepKind,
) -> (f64, f64, f64) {
    let g = row.b - row.dot(x);
    match kind {
        StepKind::Affine => (s, g, g),
        StepKind::Combined { sigma_mu } => {
            let t = row.dot(dx_aff) - g;
            let ds_a = -t - s;
            let dz_a = z / s * t;
            let ws = s + (ds_a * dz_a - sigma_mu) / z;
            (ws, g - s + ws, g)
        }
    }
}

/// Q⁴ block `j` with its current s, z.
#[inline]
pub(crate) fn soc_block(
    inp: &QpInput,
    lay: &Layout,
    s_soc: &[V4],
    z_soc: &[V4],
    j: usize,
) -> Block {
    Block {
        dim: 4,
        rows: soc_rows(inp, lay, j),
        s: s_soc[j],
        z: z_soc[j],
    }
}

/// Mehrotra's corrector term W(λ \ u) of Q⁴ block `blk`, with
/// u = (W⁻¹Δs_a)∘(WΔz_a) − σμ·e from the affine step `dx_aff`. With
/// t = AΔx_a − g the affine step of the block is Δs_a = −t − s,
/// Δz_a = W⁻²t, so WΔz_a = W⁻¹t =: y and W⁻¹Δs_a = −y − λ.
#[inline]
pub(crate) fn soc_corrector(
    x: &[f64],
    dx_aff: &[f64],
    blk: &Block,
    sc: &Scaling,
    sigma_mu: f64,
) -> V4 {
    let ax = blk.a_mul(x);
    let adx = blk.a_mul(dx_aff);
    let b = blk.b();
    let t: V4 = core::array::from_fn(|i| adx[i] - (b[i] - ax[i]));
    let y = sc.mul_winv(&t);
    let lam = sc.lambda(&blk.z);
    let m: V4 = core::array::from_fn(|i| -y[i] - lam[i]);
    let mut u = cones::circ(4, &m, &y);
    u[0] -= sigma_mu;
    sc.mul_w(&cones::inv_circ(4, &lam, &u))
}

/// (W(λ \ d_s), r₂, g) of Q⁴ block `blk` given its corrector `corr`:
/// the term that makes Δs = −W(λ\d_s) − W²Δz (d_s = λ∘λ + u gives
/// W(λ\d_s) = s + corr), the second block of the KKT right side
/// r₂ = −r_z + W(λ\d_s) = g + corr, and g = b − Ax (= s − r_z). Every
/// Newton quantity is written in terms of this one per-row g, so that
/// rounding in it acts like a tiny change of b rather than an
/// inconsistency between the solves.
#[inline]
pub(crate) fn soc_rhs(x: &[f64], blk: &Block, corr: &V4) -> (V4, V4, V4) {
    let ax = blk.a_mul(x);
    let b = blk.b();
    let g: V4 = core::array::from_fn(|i| b[i] - ax[i]);
    let ws: V4 = core::array::from_fn(|i| blk.s[i] + corr[i]);
    let r2: V4 = core::array::from_fn(|i| g[i] + corr[i]);
    (ws, r2, g)
}

/// Block `k` built from borrowed iterate arrays.
#[inline]
fn make_block(
    inp: &QpInput,
    lay: &Layout,
    s_lin: &[f64],
    z_lin: &[f64],
    s_soc: &[V4],
    z_soc: &[V4],
    k: usize,
) -> Block {
    if k < lay.n_lin {
        let mut rows = [Row::default(); 4];
        rows[0] = linear_row(inp, lay, k);
        Block {
            dim: 1,
            rows,
            s: [s_lin[k], 0.0, 0.0, 0.0],
            z: [z_lin[k], 0.0, 0.0, 0.0],
        }
    } else {
        let j = k - lay.n_lin;
        Block {
            dim: 4,
            rows: soc_rows(inp, lay, j),
            s: s_soc[j],
            z: z_soc[j],
        }
    }
}

/// band += coef·(a ⊗ b), lower triangle only (positions only).
fn add_outer<const N: usize, const W: usize>(
    band: &mut BandedCholesky<N, W>,
    coef: f64,
    a: &Row,
    b: &Row,
) {
    for ka in 0..usize::from(a.len) {
        for kb in 0..usize::from(b.len) {
            let (i, j) = (usize::from(a.idx[ka]), usize::from(b.idx[kb]));
            if i >= j {
                band.add_lower(i, j, coef * a.val[ka] * b.val[kb]);
            }
        }
    }
}

#[inline]
pub(crate) fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}
