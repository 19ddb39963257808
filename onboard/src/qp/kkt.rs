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
//! iterate s, z and the direction Δz: rows of A (a [`SocStencil`] per Q⁴
//! block) and the step's per-row terms are recomputed from the input when
//! needed, and each Q⁴ block keeps only its scaling's eigen-decomposition
//! (five numbers) and its corrector term.

use super::banded::{BandedCholesky, Scalar};
use super::cones::{self, Scaling, Spectral, V4};
use super::problem::{
    linear_row, p_mul_add, soc_b, soc_rows, soc_stencil, Layout, QpInput, Row, SocStencil,
    HALF_BANDWIDTH, MAX_LINEAR_ROWS, MAX_POSITIONS, MAX_SOC, MAX_VARS,
};

/// One cone block's rows (A, b), in generic form.
#[derive(Clone, Copy)]
pub(crate) struct Block {
    /// 1 (nonnegative row) or 4 (second-order cone).
    pub dim: usize,
    pub rows: [Row; 4],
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

/// One Q⁴ block in the solver's passes: its stencil, b, s and z.
#[derive(Clone, Copy)]
pub(crate) struct SocBlock {
    pub st: SocStencil,
    pub b: V4,
    pub s: V4,
    pub z: V4,
}

impl SocBlock {
    /// A·v over the block's rows.
    #[inline]
    pub fn a_mul(&self, v: &[f64]) -> V4 {
        self.st.a_mul(v)
    }

    /// b over the block's rows.
    #[inline]
    pub fn b(&self) -> V4 {
        self.b
    }

    /// out += Aᵀ·y.
    #[inline]
    pub fn add_at(&self, y: &V4, out: &mut [f64]) {
        self.st.add_at(y, out);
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
    /// Current direction Δz of the nonnegative rows and Δz̃ = W·Δz of the
    /// Q⁴ blocks, kept as an unknown of its own (m). From the assembly to
    /// the corrector's first pass `dz_soc` holds each block's slack
    /// elimination (1/d, γ₁/d, γ₂/d) instead, for the two reduced solves
    /// in between (the predictor does not store its Δz̃).
    pub(crate) dz_lin: [f64; MAX_LINEAR_ROWS],
    pub(crate) dz_soc: [V4; MAX_SOC],
    /// Dual residual P·x + Aᵀz + q (n).
    pub(crate) rx: [f64; MAX_VARS],
    /// Affine (predictor) direction Δx (n); the right-hand side of the
    /// cold start's solve before the first iteration.
    pub(crate) dx_aff: [f64; MAX_VARS],
    /// Current direction Δx (n).
    pub(crate) dx: [f64; MAX_VARS],
    /// Refinement residual and scratch: q, Aᵀz, and between the predictor
    /// and the corrector the σ-free part of the corrector's right side (n).
    pub(crate) work: [f64; MAX_VARS],
    /// Second refinement accumulator, the part of the corrector's right
    /// side that σμ multiplies, the next predictor's AᵀH̃g while `update`
    /// assembles (n), and the reduced solve's scratch (2 × slacks).
    pub(crate) work2: [f64; MAX_VARS],
    /// KKT residual of the last checked first solve, to predict whether a
    /// check can pay.
    pub(crate) last_err: f64,
    /// NT scaling (u, η, β) of every Q⁴ block for the current (s, z),
    /// refreshed once per iteration (k × 5).
    pub(crate) sc_soc: [[f64; 5]; MAX_SOC],
    /// ε of the current factorisation.
    pub(crate) reg: f64,
    /// Mehrotra corrector W(λ \ u) of every Q⁴ block for the corrector
    /// step: its σ-free part from the predictor's pass, completed by
    /// [`combined_rhs`](Self::combined_rhs). From `update` to the next
    /// predictor it holds each block's g = b − Ax instead (k × 4).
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
            lay: Layout::EMPTY,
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
            sc_soc: [[0.0, 0.0, 0.0, 1.0, 1.0]; MAX_SOC],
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

    /// The rows of block `k` (the cold and warm starts' generic view).
    #[inline]
    pub(crate) fn block(&self, inp: &QpInput, k: usize) -> Block {
        make_block(inp, &self.lay, k)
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
            match Scaling::new(&self.s_soc[j], &self.z_soc[j]) {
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
    /// here), which [`solve_step`](Self::solve_step) takes as it is. Each
    /// Q⁴ block's slack elimination goes to `dz_soc` for the reduced solves.
    /// Only the first iteration (and the cold start) assembles here: later
    /// ones are assembled by the solver's `update`, in the pass that takes
    /// the step, with the same helpers ([`band_constant`](Self::band_constant),
    /// [`band_lin`], [`band_soc`]).
    pub(crate) fn assemble(&mut self, inp: &QpInput, reg: f64, affine_rhs: bool) -> bool {
        let lay = self.lay;
        let inv_dt = 1.0 / inp.dt;
        self.reg = reg;
        if !self.refresh_scalings() || !self.band_constant(inp) {
            return false;
        }
        if affine_rhs {
            for i in 0..lay.n_var {
                self.dx[i] = -self.rx[i];
            }
        }
        for r in 0..lay.n_lin {
            let a = linear_row(inp, &lay, r);
            let (s, z) = (self.s_lin[r], self.z_lin[r]);
            let h = z / (s + reg * z);
            if r >= lay.n_slack {
                band_lin(&mut self.band, &a, h);
            }
            if affine_rhs {
                let g = a.b - a.dot(&self.x);
                a.add_scaled_to(h * g, &mut self.dx);
            }
        }
        for j in 0..lay.n_slack {
            let sc = Scaling::from_raw(&self.sc_soc[j]);
            let sp = sc.spectral(reg);
            let st = soc_stencil(inp, &lay, inv_dt, j);
            if affine_rhs {
                let b = soc_b(inp, &lay, inv_dt, j);
                let ax = st.a_mul(&self.x);
                let g: V4 = core::array::from_fn(|i| b[i] - ax[i]);
                st.add_at(&sp.h_apply(&g), &mut self.dx);
            }
            self.dz_soc[j] = band_soc(&mut self.band, &st, &sp, reg, self.s_lin[j], self.z_lin[j]);
        }
        self.factor()
    }

    /// Resets the reduced normal matrix to its constant part, P + εI over
    /// the positions (ε = `self.reg`); false if the dimension does not fit.
    pub(crate) fn band_constant(&mut self, inp: &QpInput) -> bool {
        let lay = self.lay;
        if self.band.reset(lay.n_pos).is_err() {
            return false;
        }
        let two_track = 2.0 * inp.weights.track;
        for i in 0..lay.n_pos {
            self.band.add_lower(i, i, two_track + self.reg);
        }
        add_second_differences(&mut self.band, &lay, 2.0 * inp.weights.smooth);
        true
    }

    /// Factors the assembled reduced normal matrix; false if a pivot failed.
    pub(crate) fn factor(&mut self) -> bool {
        self.band.factor().is_ok()
    }

    /// Solves the regularised normal equations for the right side held in
    /// `dx_aff` into `dx` (the cold start's W = I solve). No refinement: the
    /// result only places the starting point, which is shifted into the
    /// cones afterwards, and the ~1e-8 relative error of the regularised
    /// factor changes nothing there (the iteration counts of the sweep in
    /// docs/method.md are the same with and without it).
    pub(crate) fn solve_normal(&mut self, inp: &QpInput) {
        let Workspace {
            lay,
            s_lin,
            z_lin,
            dz_soc,
            sc_soc,
            reg,
            band,
            dx_aff: rhs,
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
        let n = lay.n_var;
        dx[..n].copy_from_slice(&rhs[..n]);
        kkt.reduced_solve(inp, &mut dx[..n], work2, Some(&dz_soc[..]));
    }

    /// Newton direction for `kind` into `dx` and `dz_*`: solves
    /// K·[Δx; Δz] = [−r_x; r₂], K = [P Aᵀ; A −W²], by the regularised
    /// factorisation and iterative refinement on K itself, and returns the
    /// longest step ≤ 1 that keeps s and z in their cones. The right side
    /// is already in `dx`: [`assemble`](Self::assemble) forms the
    /// predictor's, [`combined_rhs`](Self::combined_rhs) the corrector's.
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
    /// that needs no correction reads every row once. The predictor's pass
    /// also prepares the corrector: Mehrotra's term splits into a part
    /// known from the affine step and −σμ·z⁻¹ (W(λ\e) = z⁻¹ for the NT
    /// scaling), so both parts of the corrector's right side are summed
    /// here, into `work` and `work2`, and the corrector needs no pass of
    /// its own before its solve.
    pub(crate) fn solve_step(
        &mut self,
        inp: &QpInput,
        kind: StepKind,
        reg: f64,
        max_ref: u32,
        tol: f64,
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
        let inv_dt = 1.0 / inp.dt;
        let affine = matches!(kind, StepKind::Affine);
        // dz_soc still holds the elimination the assembly left there.
        kkt.reduced_solve(inp, &mut dx[..n], &mut work2[..], Some(&dz_soc[..]));
        // The predictor only feeds the step length, σ and the corrector
        // term: it is not refined. The corrector skips the residual when
        // the last measured first-solve error was far below this tolerance
        // (tolerances shrink every iteration, so the end is always checked).
        let check = !affine && *last_err > 0.01 * tol;
        if affine {
            work[..n].fill(0.0);
            work2[..n].fill(0.0);
        }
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
                let rc = LinRecip::new(sr, zr, reg);
                let hw = zr * rc.q;
                let (ws, r2, g) = lin_rhs(&row, sr, &rc, &x[..], &dx_aff[..], kind);
                let adx = row.dot(&dx[..]);
                if first {
                    dz_lin[r] = hw * (adx - r2);
                }
                if affine {
                    // the corrector's r₂ = g + Δs_a·t/s − σμ/z (`lin_rhs`)
                    let t = adx - g;
                    let ds_a = -t - sr;
                    row.add_scaled_to(hw * (g + ds_a * t * rc.is), &mut work[..]);
                    row.add_scaled_to(rc.q, &mut work2[..]);
                }
                let dz = dz_lin[r];
                if check {
                    row.add_scaled_to(dz, &mut work[..]);
                    let ez = r2 - adx + sr * rc.iz * dz;
                    en = en.max(ez.abs());
                    row.add_scaled_to(hw * ez, &mut work2[..]);
                }
                let ds = r2 - adx - ws;
                alpha = lin_step(sr, ds, alpha);
                alpha = lin_step(zr, dz, alpha);
            }
            for j in 0..lay.n_slack {
                let blk = soc_block(inp, lay, inv_dt, s_soc, z_soc, j);
                let sc = Scaling::from_raw(&sc_soc[j]).spectral(reg);
                let corr = if affine { [0.0; 4] } else { corr_soc[j] };
                let (ws, r2, g) = soc_rhs(&x[..], &blk, &corr);
                let adx = blk.a_mul(&dx[..]);
                let t: V4 = core::array::from_fn(|i| r2[i] - adx[i]);
                if affine {
                    // the corrector's r₂ = g + W(λ\(Δs̃_a∘Δz̃_a)) − σμ·z⁻¹
                    let (c1, lam_inv) = soc_corrector(&blk, &sc, &g, &adx);
                    corr_soc[j] = c1;
                    let r2c: V4 = core::array::from_fn(|i| g[i] + c1[i]);
                    blk.add_at(&sc.h_apply(&r2c), &mut work[..]);
                    // H̃z⁻¹ = H̃Wλ⁻¹
                    blk.add_at(&sc.wh_apply(&lam_inv), &mut work2[..]);
                }
                // (the predictor's Δz̃ is only read here: dz_soc keeps the
                // elimination for the corrector's solve)
                let dzs = if first {
                    let d = sc.wh_apply(&core::array::from_fn(|i| -t[i]));
                    if !affine {
                        dz_soc[j] = d;
                    }
                    d
                } else {
                    dz_soc[j]
                };
                let dz = sc.mul_winv(&dzs);
                if check {
                    blk.add_at(&dz, &mut work[..]);
                    let wt = sc.mul_winv(&t);
                    let ez: V4 = core::array::from_fn(|i| wt[i] + dzs[i]);
                    en = en.max(inf_norm(&ez));
                    blk.add_at(&sc.wh_apply(&ez), &mut work2[..]);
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
            kkt.reduced_solve(inp, &mut work[..n], &mut work2[..], None);
            for r in 0..lay.n_lin {
                let row = linear_row(inp, lay, r);
                let (sr, zr) = (s_lin[r], z_lin[r]);
                let rc = LinRecip::new(sr, zr, reg);
                let (_, r2, _) = lin_rhs(&row, sr, &rc, &x[..], &dx_aff[..], kind);
                let ez = r2 - row.dot(&dx[..]) + sr * rc.iz * dz_lin[r];
                dz_lin[r] += zr * rc.q * (row.dot(&work[..]) - ez);
            }
            for j in 0..lay.n_slack {
                let blk = soc_block(inp, lay, inv_dt, s_soc, z_soc, j);
                let sc = Scaling::from_raw(&sc_soc[j]).spectral(reg);
                let dz = dz_soc[j];
                let ez = scaled_res(&blk, &sc, &x[..], &corr_soc[j], &dx[..], &dz);
                let p1 = sc.wh_apply(&blk.a_mul(&work[..]));
                let p2 = sc.eh_apply(&ez);
                dz_soc[j] = core::array::from_fn(|i| dz[i] + p1[i] - ez[i] + p2[i]);
            }
            for i in 0..n {
                dx[i] += work[i];
            }
        }
    }

    /// The corrector's right side −r_x + AᵀH̃r₂ into `dx`, from the two
    /// parts the predictor's [`solve_step`](Self::solve_step) summed into
    /// `work` and `work2`, and its Q⁴ terms W(λ\u) completed in
    /// `corr_soc`, for the centring target σμ.
    pub(crate) fn combined_rhs(&mut self, sigma_mu: f64) {
        let n = self.lay.n_var;
        for i in 0..n {
            self.dx[i] = -self.rx[i] + self.work[i] - sigma_mu * self.work2[i];
        }
        for j in 0..self.lay.n_slack {
            let zi = cones::inverse(&self.z_soc[j]);
            for i in 0..4 {
                self.corr_soc[j][i] -= sigma_mu * zi[i];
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
/// matrix: its diagonal (cone row 0 and bound row, whose s and z are `sb`,
/// `zb`) and its couplings to the cone's x and y rows. `a0` is A's entry
/// of the slack in cone row 0, `col` the first column of (W² + εI)⁻¹.
#[inline]
fn elimination(col: &V4, reg: f64, a0: f64, sb: f64, zb: f64) -> [f64; 3] {
    let d = a0 * a0 * col[0] + zb / (sb + reg * zb) + reg;
    [d, a0 * col[1], a0 * col[2]]
}

/// Adds k·aaᵀ of every second difference a = (1, −2, 1) on waypoints
/// (w + 1, w, w − 1) to `band`, the same for x and y: 2 × 2 diagonal blocks
/// (the start, w − 1 = 0, is data and drops out). With k = 2λ_as this is
/// the smoothness term's Hessian; the interior-point method (f64) and the
/// ADMM re-solve (f32) share it. 2k and 4k are formed by doubling, exact
/// in either type.
pub(crate) fn add_second_differences<const N: usize, const W: usize, F: Scalar>(
    band: &mut BandedCholesky<N, W, F>,
    lay: &Layout,
    k: F,
) {
    let two = k + k;
    let (minus_two, four) = (F::ZERO - two, two + two);
    let diag = |v: F| [[v, F::ZERO], [F::ZERO, v]];
    for t in 0..lay.n_accel {
        let w = t + 1;
        let (pa, pb) = (lay.pos(w + 1, 0), lay.pos(w, 0));
        band.add_lower_2x2(pa, pa, &diag(k));
        band.add_lower_2x2(pa, pb, &diag(minus_two));
        band.add_lower_2x2(pb, pb, &diag(four));
        if w >= 2 {
            let pc = lay.pos(w - 1, 0);
            band.add_lower_2x2(pa, pc, &diag(k));
            band.add_lower_2x2(pb, pc, &diag(minus_two));
            band.add_lower_2x2(pc, pc, &diag(k));
        }
    }
}

/// band += h·aaᵀ for a nonnegative position row `a` (two entries: the x
/// and y of one waypoint).
#[inline]
pub(crate) fn band_lin<const N: usize, const W: usize>(
    band: &mut BandedCholesky<N, W>,
    a: &Row,
    h: f64,
) {
    let (v0, v1) = (a.val[0], a.val[1]);
    let (hv0, hv1) = (h * v0, h * v1);
    band.add_lower_2x2(
        usize::from(a.idx[0]),
        usize::from(a.idx[0]),
        &[[hv0 * v0, hv0 * v1], [hv1 * v0, hv1 * v1]],
    );
}

/// band += the x/y couplings of Q⁴ block `st` once its slack is eliminated:
/// C = H̃₁₂ − γγᵀ/d on the x and y rows (H̃ = (W² + εI)⁻¹, whose rows 1, 2
/// are taken), spread over the stencil's taps as 2 × 2 blocks. Returns the
/// elimination (1/d, γ₁/d, γ₂/d, 0) for the reduced solves to reuse.
#[inline]
pub(crate) fn band_soc<const N: usize, const W: usize>(
    band: &mut BandedCholesky<N, W>,
    st: &SocStencil,
    sp: &Spectral,
    reg: f64,
    sb: f64,
    zb: f64,
) -> V4 {
    let h = sp.h_block3();
    let [d, g1, g2] = elimination(&[h[0][0], h[0][1], h[0][2], 0.0], reg, -st.bound, sb, zb);
    let id = 1.0 / d;
    let c = [
        [h[1][1] - g1 * g1 * id, h[1][2] - g1 * g2 * id],
        [h[2][1] - g2 * g1 * id, h[2][2] - g2 * g2 * id],
    ];
    for t1 in 0..st.taps {
        for t2 in t1..st.taps {
            let k = st.coef[t1] * st.coef[t2];
            let m = [[k * c[0][0], k * c[0][1]], [k * c[1][0], k * c[1][1]]];
            band.add_lower_2x2(st.pos[t1], st.pos[t2], &m);
        }
    }
    [id, g1 * id, g2 * id, 0.0]
}

/// e_z̃ = W⁻¹(r₂ − AΔx) + Δz̃ of one Q⁴ block.
#[inline]
fn scaled_res(blk: &SocBlock, sc: &Spectral, x: &[f64], corr: &V4, dx: &[f64], dz: &V4) -> V4 {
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
    /// function of W) is evaluated once per slack, not twice; with `elim`
    /// (each block's (1/d, γ₁/d, γ₂/d) as the assembly left it) it is not
    /// evaluated at all.
    fn reduced_solve(
        &self,
        inp: &QpInput,
        v: &mut [f64],
        scratch: &mut [f64],
        elim: Option<&[V4]>,
    ) {
        let lay = self.lay;
        let inv_dt = 1.0 / inp.dt;
        for j in 0..lay.n_slack {
            let st = soc_stencil(inp, lay, inv_dt, j);
            let [id, e1, e2, _] = match elim {
                Some(e) => e[j],
                None => {
                    let [d, g1, g2] = elimination(
                        &Scaling::from_raw(&self.sc_soc[j]).h_first_column(self.reg),
                        self.reg,
                        -st.bound,
                        self.s_lin[j],
                        self.z_lin[j],
                    );
                    let id = 1.0 / d;
                    [id, g1 * id, g2 * id, 0.0]
                }
            };
            let k = lay.slack(j);
            let vk = v[k];
            v[k] = vk * id;
            scratch[2 * j] = e1;
            scratch[2 * j + 1] = e2;
            st.xy_add([-e1 * vk, -e2 * vk], v);
        }
        self.band.solve_in_place(&mut v[..lay.n_pos]);
        for j in 0..lay.n_slack {
            let st = soc_stencil(inp, lay, inv_dt, j);
            let [x, y] = st.xy_dot(v);
            let c = scratch[2 * j] * x + scratch[2 * j + 1] * y;
            v[lay.slack(j)] -= c;
        }
    }
}

/// The reciprocals a nonnegative row's terms need: 1/s, 1/z (from the
/// one division 1/(s·z)) and q = 1/(s + εz), so that its regularised
/// weight is z·q and its W² is s·(1/z). Two independent divisions per row
/// and pass.
#[derive(Clone, Copy)]
pub(crate) struct LinRecip {
    pub is: f64,
    pub iz: f64,
    pub q: f64,
}

impl LinRecip {
    #[inline]
    pub fn new(s: f64, z: f64, reg: f64) -> Self {
        let r = 1.0 / (s * z);
        Self {
            is: z * r,
            iz: s * r,
            q: 1.0 / (s + reg * z),
        }
    }
}

/// (W(λ\d_s), r₂, g) of nonnegative row `row` with slack `s` (and the
/// reciprocals `rc` of s and its dual z): the scalar case of [`soc_rhs`],
/// with no square roots (for a scalar, (W⁻¹Δs)(WΔz) = ΔsΔz and
/// W(λ\u) = u/z). The corrector's term (Δs_a·Δz_a − σμ)/z with
/// Δz_a = (z/s)·t is Δs_a·t/s − σμ/z.
#[inline]
pub(crate) fn lin_rhs(
    row: &Row,
    s: f64,
    rc: &LinRecip,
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
            let c = ds_a * t * rc.is - sigma_mu * rc.iz;
            (s + c, g + c, g)
        }
    }
}

/// Step length of a nonnegative row: the largest α' ≤ α with
/// v + α'·d ≥ 0, for v > 0. The division is only taken when the row limits
/// the step, which few do.
#[inline]
pub(crate) fn lin_step(v: f64, d: f64, alpha: f64) -> f64 {
    if v + alpha * d < 0.0 {
        -v / d
    } else {
        alpha
    }
}

/// Q⁴ block `j` with its current s, z.
#[inline(always)]
pub(crate) fn soc_block(
    inp: &QpInput,
    lay: &Layout,
    inv_dt: f64,
    s_soc: &[V4],
    z_soc: &[V4],
    j: usize,
) -> SocBlock {
    SocBlock {
        st: soc_stencil(inp, lay, inv_dt, j),
        b: soc_b(inp, lay, inv_dt, j),
        s: s_soc[j],
        z: z_soc[j],
    }
}

/// The σ-free part W(λ \ (Δs̃_a∘Δz̃_a)) of Mehrotra's corrector term of
/// Q⁴ block `blk`, from its g = b − Ax and AΔx_a of the affine step, and
/// λ⁻¹. With t = AΔx_a − g the affine step of the block is Δs_a = −t − s,
/// Δz_a = W⁻²t, so Δz̃_a = WΔz_a = W⁻¹t =: y and Δs̃_a = W⁻¹Δs_a = −y − λ.
/// The full term is this minus σμ·W(λ\e) = σμ·Wλ⁻¹ = σμ·z⁻¹.
#[inline]
pub(crate) fn soc_corrector(blk: &SocBlock, sc: &Spectral, g: &V4, adx: &V4) -> (V4, V4) {
    let t: V4 = core::array::from_fn(|i| adx[i] - g[i]);
    let y = sc.mul_winv(&t);
    let lam = sc.lambda(&blk.z);
    let m: V4 = core::array::from_fn(|i| -y[i] - lam[i]);
    let u = cones::circ(4, &m, &y);
    let (v, lam_inv) = cones::inv_circ_and_inverse(&lam, &u);
    (sc.mul_w(&v), lam_inv)
}

/// (W(λ \ d_s), r₂, g) of Q⁴ block `blk` given its corrector `corr`:
/// the term that makes Δs = −W(λ\d_s) − W²Δz (d_s = λ∘λ + u gives
/// W(λ\d_s) = s + corr), the second block of the KKT right side
/// r₂ = −r_z + W(λ\d_s) = g + corr, and g = b − Ax (= s − r_z). Every
/// Newton quantity is written in terms of this one per-row g, so that
/// rounding in it acts like a tiny change of b rather than an
/// inconsistency between the solves.
#[inline]
pub(crate) fn soc_rhs(x: &[f64], blk: &SocBlock, corr: &V4) -> (V4, V4, V4) {
    let ax = blk.a_mul(x);
    let b = blk.b;
    let g: V4 = core::array::from_fn(|i| b[i] - ax[i]);
    let ws: V4 = core::array::from_fn(|i| blk.s[i] + corr[i]);
    let r2: V4 = core::array::from_fn(|i| g[i] + corr[i]);
    (ws, r2, g)
}

/// Block `k`'s rows.
#[inline]
fn make_block(inp: &QpInput, lay: &Layout, k: usize) -> Block {
    if k < lay.n_lin {
        let mut rows = [Row::default(); 4];
        rows[0] = linear_row(inp, lay, k);
        Block { dim: 1, rows }
    } else {
        Block {
            dim: 4,
            rows: soc_rows(inp, lay, k - lay.n_lin),
        }
    }
}

#[inline]
pub(crate) fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}
