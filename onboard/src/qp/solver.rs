//! Primal-dual interior-point method (Mehrotra predictor-corrector) with
//! Nesterov–Todd scaling, specialised to the trajectory QP's structure.
//!
//! It is an infeasible-start method on the problem itself, not on
//! Clarabel's homogeneous embedding: the embedding's extra direction
//! (Δτ times a solve with right side [−q; b]) cancels large terms in every
//! Δz = W⁻²(·), and with z/s ~ 1e14 near the end that rounding stalled the
//! dual residual at ~1e-8. This problem is bounded by construction
//! (weights ≥ 0, slacks ≥ 1), so the embedding's main benefit is not
//! needed; infeasibility is still reported, from normalised certificates
//! on the iterates. Each iteration factors one banded matrix and solves
//! with it twice (predictor and corrector), plus refinement.

use core::fmt;

use super::cones::{self, Scaling, Spectral, V4};
use super::kkt::{
    band_lin, band_soc, inf_norm, lin_rhs, soc_block, soc_rhs, LinRecip, SocBlock, StepKind,
    Workspace,
};
use super::problem::{
    linear_row, p_mul, q_and_constant, slack_waypoint, soc_stencil, QpInput, SetupError,
};
use super::settings::{Settings, SettingsError};
use crate::MAX_WAYPOINTS;

/// Outcome of a solve, as in Clarabel. Only `Solved` and `AlmostSolved`
/// leave a trajectory worth flying.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Nothing solved yet.
    Unsolved,
    /// Converged to the full tolerances.
    Solved,
    /// Stopped (iteration limit or stall) within the reduced tolerances.
    AlmostSolved,
    /// Iteration limit reached without the reduced tolerances.
    MaxIterations,
    /// A certificate shows the constraints cannot all hold.
    PrimalInfeasible,
    /// A certificate shows the objective is unbounded below.
    DualInfeasible,
    /// A factorisation failed or the iteration stalled far from a solution.
    NumericalError,
}

impl Status {
    /// `Solved` or `AlmostSolved`.
    pub fn is_ok(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            Self::Unsolved => "unsolved",
            Self::Solved => "solved",
            Self::AlmostSolved => "almost solved",
            Self::MaxIterations => "iteration limit",
            Self::PrimalInfeasible => "primal infeasible",
            Self::DualInfeasible => "dual infeasible",
            Self::NumericalError => "numerical error",
        };
        f.write_str(s)
    }
}

/// The result of the last solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Outcome.
    pub status: Status,
    /// N of the problem solved.
    pub n_waypoints: usize,
    /// P_w, w = 0..N−1 (P_0 is the start) (m).
    pub waypoints: [[f64; 2]; MAX_WAYPOINTS],
    /// δ_w of the interval ending at waypoint w = 1..N−1 (entry 0 unused).
    pub speed_slack: [f64; MAX_WAYPOINTS],
    /// ε_w of interior waypoint w = 1..N−2 (entries 0 and N−1 unused).
    pub accel_slack: [f64; MAX_WAYPOINTS],
    /// The full objective λ_o Σ‖P−T‖² + λ_as Σ‖Δ²P‖² + λ_vr Σδ + λ_ar Σε.
    pub objective: f64,
    /// Interior-point iterations taken.
    pub iterations: u32,
    /// Relative primal residual (Clarabel's r_prim).
    pub primal_residual: f64,
    /// Relative dual residual (Clarabel's r_dual).
    pub dual_residual: f64,
    /// Absolute duality gap.
    pub gap_abs: f64,
    /// Relative duality gap.
    pub gap_rel: f64,
}

impl Solution {
    /// An unsolved, empty solution.
    pub const fn new() -> Self {
        Self {
            status: Status::Unsolved,
            n_waypoints: 0,
            waypoints: [[0.0; 2]; MAX_WAYPOINTS],
            speed_slack: [1.0; MAX_WAYPOINTS],
            accel_slack: [1.0; MAX_WAYPOINTS],
            objective: f64::NAN,
            iterations: 0,
            primal_residual: f64::NAN,
            dual_residual: f64::NAN,
            gap_abs: f64::NAN,
            gap_rel: f64::NAN,
        }
    }
}

impl Default for Solution {
    fn default() -> Self {
        Self::new()
    }
}

/// Convergence measures of one iterate.
#[derive(Debug, Clone, Copy, Default)]
struct Measures {
    cost_primal: f64,
    /// max(‖r_x‖∞, ‖r_z‖∞, μ), unscaled: what a Newton step must beat.
    level: f64,
    res_primal: f64,
    res_dual: f64,
    norm_atz: f64,
    norm_z: f64,
    res_dual_inf: f64,
    gap_abs: f64,
    gap_rel: f64,
    dot_bz: f64,
    dot_qx: f64,
    dot_sz: f64,
}

/// The embedded trajectory-QP solver: settings, workspace and last solution
/// in one fixed-size value (see `core::mem::size_of::<QpSolver>()`).
#[derive(Clone)]
pub struct QpSolver {
    settings: Settings,
    ws: Workspace,
    solution: Solution,
}

impl QpSolver {
    /// A solver with validated settings.
    pub fn new(settings: Settings) -> Result<Self, SettingsError> {
        settings.validate()?;
        Ok(Self {
            settings,
            ws: Workspace::new(),
            solution: Solution::new(),
        })
    }

    /// A solver with [`Settings::DEFAULT`], built at compile time if need
    /// be: a static solver on a microcontroller, whose stack could not hold
    /// the temporaries of [`QpSolver::new`].
    pub const fn with_default_settings() -> Self {
        Self {
            settings: Settings::DEFAULT,
            ws: Workspace::new(),
            solution: Solution::new(),
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Replaces the settings (validated first).
    pub fn set_settings(&mut self, settings: Settings) -> Result<(), SettingsError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// The last solution.
    pub fn solution(&self) -> &Solution {
        &self.solution
    }

    /// Solves `input` from the default (cold) starting point.
    pub fn solve(&mut self, input: &QpInput) -> Result<Status, SetupError> {
        self.setup(input)?;
        self.cold_start(input);
        Ok(self.iterate(input))
    }

    /// Solves `input` starting from `warm`'s waypoints and slacks (for
    /// example the solution of a slightly different problem). The duals
    /// are reset to a well-centred point around that primal guess.
    pub fn solve_warm(&mut self, input: &QpInput, warm: &Solution) -> Result<Status, SetupError> {
        self.setup(input)?;
        if warm.n_waypoints != input.n_waypoints || !warm.status.is_ok() {
            self.cold_start(input);
        } else {
            self.warm_start(input, &warm.waypoints, &warm.speed_slack, &warm.accel_slack);
        }
        Ok(self.iterate(input))
    }

    /// Re-solves `input` warm-started from this solver's own last solution.
    pub fn resolve(&mut self, input: &QpInput) -> Result<Status, SetupError> {
        let prev = (
            self.solution.n_waypoints,
            self.solution.status.is_ok(),
            self.solution.waypoints,
            self.solution.speed_slack,
            self.solution.accel_slack,
        );
        self.setup(input)?;
        if prev.0 != input.n_waypoints || !prev.1 {
            self.cold_start(input);
        } else {
            self.warm_start(input, &prev.2, &prev.3, &prev.4);
        }
        Ok(self.iterate(input))
    }

    fn setup(&mut self, input: &QpInput) -> Result<(), SetupError> {
        self.settings.validate().map_err(SetupError::Settings)?;
        let lay = input.validate()?;
        self.ws.lay = lay;
        self.ws.last_err = f64::INFINITY;
        self.solution = Solution::new();
        Ok(())
    }

    /// Clarabel's QP start: solve with W = I, then shift s and z inside.
    fn cold_start(&mut self, inp: &QpInput) {
        let ws = &mut self.ws;
        let lay = ws.lay;
        for k in 0..ws.n_blocks() {
            ws.set_block(k, &[1.0, 0.0, 0.0, 0.0], &[1.0, 0.0, 0.0, 0.0]);
        }
        let ok = ws.assemble(inp, self.settings.static_regularization, false);
        // rhs = −q + Aᵀb, held in dx_aff
        q_and_constant(inp, &lay, &mut ws.dx_aff);
        for v in &mut ws.dx_aff[..lay.n_var] {
            *v = -*v;
        }
        for k in 0..ws.n_blocks() {
            let blk = ws.block(inp, k);
            blk.add_at(&blk.b(), &mut ws.dx_aff);
        }
        if ok {
            ws.solve_normal(inp);
            ws.x[..lay.n_var].copy_from_slice(&ws.dx[..lay.n_var]);
        } else {
            ws.x[..lay.n_var].fill(0.0);
        }
        // s = b − Ax, z = −s, each shifted into its cone.
        for k in 0..ws.n_blocks() {
            let blk = ws.block(inp, k);
            let ax = blk.a_mul(&ws.x);
            let b = blk.b();
            let mut s = [0.0; 4];
            for i in 0..blk.dim {
                s[i] = b[i] - ax[i];
            }
            let z = [-s[0], -s[1], -s[2], -s[3]];
            ws.set_block(k, &s, &z);
        }
        shift_into_cones(ws, true);
        shift_into_cones(ws, false);
    }

    /// Primal guess from absolute waypoints and slacks; s = b − Ax moved
    /// inside its cone by a margin, z centred on s (s ∘ z = μ·e, z = μ·s⁻¹).
    fn warm_start(
        &mut self,
        inp: &QpInput,
        p: &[[f64; 2]; MAX_WAYPOINTS],
        delta: &[f64; MAX_WAYPOINTS],
        eps: &[f64; MAX_WAYPOINTS],
    ) {
        let ws = &mut self.ws;
        let lay = ws.lay;
        for w in 1..lay.n_waypoints {
            for c in 0..2 {
                ws.x[lay.pos(w, c)] = p[w][c] - f64::from(inp.target[w][c]);
            }
        }
        for j in 0..lay.n_slack {
            let (w, speed) = slack_waypoint(&lay, j);
            ws.x[lay.slack(j)] = if speed { delta[w] } else { eps[w] };
        }
        // Measured on the reference and random corridors (docs/method.md):
        // a small margin keeps the guess's active set, μ = 1 gives the
        // active rows duals z = μ/s ≈ 100, the order of the weights.
        let margin = WARM_MARGIN;
        let mu_w = WARM_MU;
        for k in 0..ws.n_blocks() {
            let blk = ws.block(inp, k);
            let ax = blk.a_mul(&ws.x);
            let b = blk.b();
            let mut s = [0.0; 4];
            for i in 0..blk.dim {
                s[i] = b[i] - ax[i];
            }
            let m = cones::margin(blk.dim, &s);
            if m < margin {
                cones::shift(&mut s, margin - m);
            }
            // z = μ·s⁻¹ (s⁻¹ = J·s / det s for the SOC).
            let z = if blk.dim == 1 {
                [mu_w / s[0], 0.0, 0.0, 0.0]
            } else {
                let det = s[0] * s[0] - (s[1] * s[1] + s[2] * s[2] + s[3] * s[3]);
                let k = mu_w / det;
                [k * s[0], -k * s[1], -k * s[2], -k * s[3]]
            };
            ws.set_block(k, &s, &z);
        }
    }

    /// The interior-point loop; fills `self.solution`.
    fn iterate(&mut self, inp: &QpInput) -> Status {
        let set = self.settings;
        let ws = &mut self.ws;
        let lay = ws.lay;
        let constant = q_and_constant(inp, &lay, &mut ws.work);
        let nu = lay.degree() as f64;
        let norm_q = inf_norm(&ws.work[..lay.n_var]);
        let mut norm_b: f64 = 0.0;
        for k in 0..ws.n_blocks() {
            let b = ws.block(inp, k).b();
            norm_b = norm_b.max(inf_norm(&b));
        }

        let mut status = Status::Unsolved;
        let mut iter = 0;
        let mut m = measures(ws, inp, norm_b, norm_q);
        // Whether `update` has assembled the current iterate's system (and
        // whether every block was inside its cone for it).
        let (mut assembled, mut inside) = (false, true);
        loop {
            status = check(&set, &m, false).unwrap_or(status);
            if status != Status::Unsolved {
                break;
            }
            if iter >= set.max_iter {
                status = check(&set, &m, true).unwrap_or(Status::MaxIterations);
                break;
            }
            iter += 1;

            let ready = if assembled {
                inside && ws.factor()
            } else {
                ws.assemble(inp, set.static_regularization, true)
            };
            if !ready {
                status = check(&set, &m, true).unwrap_or(Status::NumericalError);
                break;
            }
            // Predictor.
            let alpha_a = solve_direction(ws, inp, StepKind::Affine, &set, m.level);
            ws.dx_aff[..lay.n_var].copy_from_slice(&ws.dx[..lay.n_var]);
            let mu = m.dot_sz / nu;
            let sigma = {
                let t = 1.0 - alpha_a;
                (t * t * t).clamp(0.0, 1.0)
            };
            // Corrector.
            let kind = StepKind::Combined {
                sigma_mu: sigma * mu,
            };
            ws.combined_rhs(sigma * mu);
            let alpha = set.max_step_fraction * solve_direction(ws, inp, kind, &set, m.level);
            if !(alpha.is_finite()) || alpha < set.min_step {
                status = check(&set, &m, true).unwrap_or(Status::NumericalError);
                break;
            }
            (m, inside) = update(ws, inp, kind, alpha, norm_b, norm_q);
            assembled = true;
        }
        self.finish(inp, status, iter, &m, constant)
    }

    fn finish(&mut self, inp: &QpInput, status: Status, iter: u32, m: &Measures, c: f64) -> Status {
        let ws = &self.ws;
        let lay = ws.lay;
        let sol = &mut self.solution;
        sol.status = status;
        sol.n_waypoints = lay.n_waypoints;
        sol.iterations = iter;
        sol.primal_residual = m.res_primal;
        sol.dual_residual = m.res_dual;
        sol.gap_abs = m.gap_abs;
        sol.gap_rel = m.gap_rel;
        sol.waypoints[0] = inp.start;
        for w in 1..lay.n_waypoints {
            for c in 0..2 {
                sol.waypoints[w][c] = f64::from(inp.target[w][c]) + ws.x[lay.pos(w, c)];
            }
        }
        for j in 0..lay.n_slack {
            let (w, speed) = slack_waypoint(&lay, j);
            let v = ws.x[lay.slack(j)];
            if speed {
                sol.speed_slack[w] = v;
            } else {
                sol.accel_slack[w] = v;
            }
        }
        sol.objective = if status.is_ok() {
            m.cost_primal + c
        } else {
            f64::NAN
        };
        status
    }
}

/// Smallest cone margin of s at a warm start.
const WARM_MARGIN: f64 = 1e-2;
/// Complementarity s ∘ z = μ·e of the warm start's duals.
const WARM_MU: f64 = 1.0;

/// Moves s (primal) or z (dual) into the interior as Clarabel does.
fn shift_into_cones(ws: &mut Workspace, primal: bool) {
    let nb = ws.n_blocks();
    let lay = ws.lay;
    let get = |ws: &Workspace, k: usize| -> (usize, V4) {
        if k < lay.n_lin {
            let v = if primal { ws.s_lin[k] } else { ws.z_lin[k] };
            (1, [v, 0.0, 0.0, 0.0])
        } else {
            let j = k - lay.n_lin;
            (4, if primal { ws.s_soc[j] } else { ws.z_soc[j] })
        }
    };
    let mut min_margin = f64::INFINITY;
    let mut pos_margin = 0.0;
    for k in 0..nb {
        let (dim, v) = get(ws, k);
        let mg = cones::margin(dim, &v);
        min_margin = min_margin.min(mg);
        pos_margin += mg.max(0.0);
    }
    let target = (0.1 * pos_margin / lay.degree() as f64).max(1.0);
    let shift = if min_margin <= 0.0 {
        -min_margin + target
    } else if min_margin < target {
        target - min_margin
    } else {
        0.0
    };
    for k in 0..nb {
        if k < lay.n_lin {
            if primal {
                ws.s_lin[k] += shift;
            } else {
                ws.z_lin[k] += shift;
            }
        } else {
            let j = k - lay.n_lin;
            if primal {
                ws.s_soc[j][0] += shift;
            } else {
                ws.z_soc[j][0] += shift;
            }
        }
    }
}

/// Residuals, costs and gaps of the current iterate (Clarabel's measures,
/// without equilibration).
fn measures(ws: &mut Workspace, inp: &QpInput, norm_b: f64, norm_q: f64) -> Measures {
    let lay = ws.lay;
    let inv_dt = 1.0 / inp.dt;
    let mut sums = BlockSums::default();
    ws.work[..lay.n_var].fill(0.0);
    for r in 0..lay.n_lin {
        let row = linear_row(inp, &lay, r);
        let (sr, zr) = (ws.s_lin[r], ws.z_lin[r]);
        row.add_scaled_to(zr, &mut ws.work);
        sums.add(row.dot(&ws.x), sr, zr, row.b);
    }
    for j in 0..lay.n_slack {
        let blk = soc_block(inp, &lay, inv_dt, &ws.s_soc, &ws.z_soc, j);
        blk.add_at(&blk.z, &mut ws.work);
        let ax = blk.a_mul(&ws.x);
        let b = blk.b();
        for i in 0..4 {
            sums.add(ax[i], blk.s[i], blk.z[i], b[i]);
        }
    }
    finish_measures(ws, inp, &sums, norm_b, norm_q)
}

/// Per-row sums of the measures, accumulated by [`measures`] or, fused
/// into the step, by [`update`].
#[derive(Debug, Clone, Copy, Default)]
struct BlockSums {
    norm_rz: f64,
    norm_axs: f64,
    bz: f64,
    sz: f64,
    norm_s: f64,
    norm_z: f64,
}

impl BlockSums {
    /// One row with a·x = `ax`, slack `s`, dual `z`, right side `b`.
    #[inline]
    fn add(&mut self, ax: f64, s: f64, z: f64, b: f64) {
        self.norm_rz = self.norm_rz.max((ax + s - b).abs());
        self.norm_axs = self.norm_axs.max((ax + s).abs());
        self.bz += b * z;
        self.sz += s * z;
        self.norm_s = self.norm_s.max(s.abs());
        self.norm_z = self.norm_z.max(z.abs());
    }
}

/// The measures from the row sums and Aᵀz (in `work`); uses `dx` for q.
fn finish_measures(
    ws: &mut Workspace,
    inp: &QpInput,
    t: &BlockSums,
    norm_b: f64,
    norm_q: f64,
) -> Measures {
    let lay = ws.lay;
    let n = lay.n_var;
    q_and_constant(inp, &lay, &mut ws.dx);
    p_mul(inp, &lay, &ws.x, &mut ws.rx);
    let xpx: f64 = (0..n).map(|i| ws.x[i] * ws.rx[i]).sum();
    let qx: f64 = (0..n).map(|i| ws.dx[i] * ws.x[i]).sum();
    let norm_px = inf_norm(&ws.rx[..n]);
    let norm_atz = inf_norm(&ws.work[..n]);
    for i in 0..n {
        ws.rx[i] += ws.work[i] + ws.dx[i];
    }
    let norm_x = inf_norm(&ws.x[..n]);
    let norm_rx = inf_norm(&ws.rx[..n]);
    let cost_primal = qx + 0.5 * xpx;
    let cost_dual = -t.bz - 0.5 * xpx;
    let gap_abs = (cost_primal - cost_dual).abs();
    Measures {
        cost_primal,
        level: norm_rx.max(t.norm_rz).max(t.sz / lay.degree() as f64),
        res_primal: t.norm_rz / (norm_b + norm_x + t.norm_s).max(1.0),
        res_dual: norm_rx / (norm_q + norm_x + t.norm_z).max(1.0),
        norm_atz,
        norm_z: t.norm_z,
        res_dual_inf: (norm_px / norm_x.max(1.0)).max(t.norm_axs / (norm_x + t.norm_s).max(1.0)),
        gap_abs,
        gap_rel: gap_abs / cost_primal.abs().min(cost_dual.abs()).max(1.0),
        dot_bz: t.bz,
        dot_qx: qx,
        dot_sz: t.sz,
    }
}

/// Termination test; `reduced` (checked on a stall or at the iteration
/// limit) uses the AlmostSolved and reduced certificate tolerances.
///
/// Infeasibility uses the normalised certificates: ẑ = z/‖z‖ with
/// bᵀẑ < 0 and ‖Aᵀẑ‖ ≪ |bᵀẑ| (no x can satisfy the constraints), or
/// qᵀx < 0 with ‖Px‖ and ‖Ax + s‖ ≪ |qᵀx| (an unbounded ray). A feasible
/// problem keeps ‖Aᵀz‖ = ‖Px + q‖ of the order of the weights, so these
/// only fire once the iterates run away.
fn check(set: &Settings, m: &Measures, reduced: bool) -> Option<Status> {
    let (gap, feas, ok) = if reduced {
        (
            set.reduced_tol_gap,
            set.reduced_tol_feas,
            Status::AlmostSolved,
        )
    } else {
        (set.tol_gap_abs, set.tol_feas, Status::Solved)
    };
    let gap_rel = if reduced {
        set.reduced_tol_gap
    } else {
        set.tol_gap_rel
    };
    let finite = m.gap_abs.is_finite() && m.res_primal.is_finite() && m.res_dual.is_finite();
    if !finite {
        return Some(Status::NumericalError);
    }
    if (m.gap_abs < gap || m.gap_rel < gap_rel) && m.res_primal < feas && m.res_dual < feas {
        return Some(ok);
    }
    let zn = m.norm_z.max(1.0);
    let rel = if reduced {
        set.reduced_tol_infeas
    } else {
        set.tol_infeas_rel
    };
    if m.dot_bz / zn < -set.tol_infeas_abs && m.norm_atz < -rel * m.dot_bz {
        return Some(Status::PrimalInfeasible);
    }
    if m.dot_qx < -set.tol_infeas_abs && m.res_dual_inf < -rel * m.dot_qx {
        return Some(Status::DualInfeasible);
    }
    None
}

/// Newton direction for `kind` into `ws.dx` and the stored Δz; returns
/// the longest step ≤ 1 inside the cones. The
/// residuals are targeted in full (only the centring term carries σ): an
/// infeasible-start step removes them as far as it can go.
fn solve_direction(
    ws: &mut Workspace,
    inp: &QpInput,
    kind: StepKind,
    set: &Settings,
    level: f64,
) -> f64 {
    let tol = (set.refinement_reltol * level).max(set.refinement_abstol);
    ws.solve_step(
        inp,
        kind,
        set.static_regularization,
        set.refinement_max_iter,
        tol,
    )
}

/// (Δz, Δs) of Q⁴ block `j` from the stored Δz̃: Δz = W⁻¹Δz̃ (row 1 of
/// the KKT system holds to its refined residual), and Δs from row 2
/// itself, Δs = r₂ − AΔx − W(λ\d_s) (= −r_z − AΔx), so that primal
/// feasibility is exact; the refinement's left-over scaled residual only
/// perturbs the complementarity, in the metric where it was made small.
/// Nonnegative rows do the same in scalar form.
#[inline]
fn soc_dir(ws: &Workspace, blk: &SocBlock, sc: &Spectral, w: &V4, r2: &V4, j: usize) -> (V4, V4) {
    let dz = sc.mul_winv(&ws.dz_soc(j));
    let adx = blk.a_mul(&ws.dx);
    let ds: V4 = core::array::from_fn(|i| r2[i] - adx[i] - w[i]);
    (dz, ds)
}

/// Takes the step (rows first, as their terms read the old x, then x) and
/// returns the new iterate's measures, their row sums gathered on the way.
///
/// The same pass assembles the next iteration's reduced normal matrix and
/// the predictor's right side −r_x + AᵀH̃g (into `dx`) for the new
/// iterate, as [`Workspace::assemble`] would: every row and scaling is at
/// hand here, and the new g of a row is its old one minus α·aΔx. The
/// matrix is left unfactored (the next iteration factors it, unless the
/// measures show convergence). The flag is false when a block left its
/// cone.
fn update(
    ws: &mut Workspace,
    inp: &QpInput,
    kind: StepKind,
    alpha: f64,
    norm_b: f64,
    norm_q: f64,
) -> (Measures, bool) {
    let lay = ws.lay;
    let inv_dt = 1.0 / inp.dt;
    let reg = ws.reg;
    let mut sums = BlockSums::default();
    ws.work[..lay.n_var].fill(0.0);
    // the next predictor's AᵀH̃g
    ws.work2[..lay.n_var].fill(0.0);
    let mut ok = ws.band_constant(inp);
    for r in 0..lay.n_lin {
        let row = linear_row(inp, &lay, r);
        let (s, z) = (ws.s_lin[r], ws.z_lin[r]);
        // only 1/s and 1/z are read (the weight is the new iterate's)
        let rc = LinRecip::new(s, z, 0.0);
        let (w, r2, g) = lin_rhs(&row, s, &rc, &ws.x, &ws.dx_aff, kind);
        let adx = row.dot(&ws.dx);
        let ds = r2 - adx - w;
        let (s1, z1) = (s + alpha * ds, z + alpha * ws.dz_lin(r));
        ws.s_lin[r] = s1;
        ws.z_lin[r] = z1;
        // the new iterate's row: a·x₁ = (b − g) + α·aΔx
        row.add_scaled_to(z1, &mut ws.work);
        sums.add(row.b - g + alpha * adx, s1, z1, row.b);
        ok &= s1 > 0.0 && z1 > 0.0;
        let h = z1 / (s1 + reg * z1);
        if r >= lay.n_slack {
            band_lin(&mut ws.band, &row, h);
        }
        row.add_scaled_to(h * (g - alpha * adx), &mut ws.work2);
    }
    for j in 0..lay.n_slack {
        let blk = soc_block(inp, &lay, inv_dt, &ws.s_soc, &ws.z_soc, j);
        let sc = Scaling::from_raw(&ws.sc_soc[j]).spectral(reg);
        let (w, r2, g) = soc_rhs(&ws.x, &blk, &ws.corr_soc[j]);
        let (dz, ds) = soc_dir(ws, &blk, &sc, &w, &r2, j);
        let adx = blk.a_mul(&ws.dx);
        let s1: V4 = core::array::from_fn(|i| blk.s[i] + alpha * ds[i]);
        let z1: V4 = core::array::from_fn(|i| blk.z[i] + alpha * dz[i]);
        ws.s_soc[j] = s1;
        ws.z_soc[j] = z1;
        blk.add_at(&z1, &mut ws.work);
        let b = blk.b;
        for i in 0..4 {
            sums.add(b[i] - g[i] + alpha * adx[i], s1[i], z1[i], b[i]);
        }
        // corr_soc is free until the next predictor: it keeps the new g.
        ws.corr_soc[j] = core::array::from_fn(|i| g[i] - alpha * adx[i]);
    }
    // The scalings in a loop of their own: each is a chain of square roots
    // and divisions, and short loop bodies let consecutive blocks overlap.
    for j in 0..lay.n_slack {
        match Scaling::new(&ws.s_soc[j], &ws.z_soc[j]) {
            Some(sc) => ws.sc_soc[j] = sc.to_raw(),
            None => ok = false,
        }
    }
    for j in 0..lay.n_slack {
        let sc = Scaling::from_raw(&ws.sc_soc[j]);
        let sp = sc.spectral(reg);
        let st = soc_stencil(inp, &lay, inv_dt, j);
        st.add_at(&sp.h_apply(&ws.corr_soc[j]), &mut ws.work2);
        let (sb, zb) = (ws.s_lin[j], ws.z_lin[j]);
        ws.dz_soc[j] = band_soc(&mut ws.band, &st, &sp, reg, sb, zb);
    }
    for i in 0..lay.n_var {
        ws.x[i] += alpha * ws.dx[i];
    }
    let m = finish_measures(ws, inp, &sums, norm_b, norm_q);
    for i in 0..lay.n_var {
        ws.dx[i] = -ws.rx[i] + ws.work2[i];
    }
    (m, ok)
}
