//! The in-flight re-solve: a first-order method (ADMM, in the OSQP /
//! COSMO form for conic constraints) on the same [`QpInput`] and the same
//! conic rows as the interior-point method, in f32 on fixed buffers.
//!
//! minimise ½xᵀPx + qᵀx  subject to  A·x + s = b,  s ∈ ℝ₊^m × (Q⁴)^k.
//!
//! Each iteration solves (P + σI + AᵀRA)·x̃ = σx − q + Aᵀ(R(b − s) + y)
//! with a factor kept in the [`Cache`] (R: one penalty per constraint
//! family, ρ over its largest squared row norm), over-relaxes
//! (ŝ = α(b − Ax̃) + (1 − α)s), projects s = Π_K(ŝ + R⁻¹y) block by block
//! and updates y += R(ŝ − s). The factor is reused by every iteration and
//! every warm re-solve until ρ or the constraint matrix changes; ρ is
//! rescaled (and refactored) at most `max_rho_updates` times per solve.
//! y lives in the polar cone: Clarabel's dual is z = −y.
//!
//! What a `Solved` status guarantees (`AdmmSettings` has the numbers):
//! the primal and dual residuals are within `eps_abs + eps_rel·scale`;
//! every lateral strip and inter-drone half-plane holds (the problem is
//! solved with them tightened by `hard_margin`, and the stop waits until
//! they hold untightened); the speed and acceleration cones hold exactly,
//! because the slacks are set from the waypoints at the end (the cheapest
//! slack that satisfies each cone, the optimum of that slack given the
//! waypoints). At the iteration cap the status is `MaxIterations` and the
//! caller must not fly the result (see [`ResolvePath`](super::ResolvePath)).
//!
//! f32 is enough here where it is not for the interior-point method: no
//! weight tends to 0 or ∞, every quantity stays of the order of the data,
//! and the tolerances are ~1e-4 relative, 1000 × f32's rounding.

mod cache;
mod iteration;
mod settings;
mod workspace;

pub use cache::{Cache, MAX_POSITION_ROWS};
pub use settings::{AdmmSettings, AdmmSettingsError};
pub use workspace::AdmmWorkspace;

use iteration::{iteration, pos, project_soc, residuals};
use workspace::Residuals;

use super::check::{self, Candidate};
use super::problem::{slack_waypoint, QpInput, SetupError};
use super::solver::{Solution, Status};

/// The first-order trajectory-QP solver: settings, cache, workspace and
/// last solution in one fixed-size value. It shares nothing with the
/// interior-point [`QpSolver`](super::QpSolver) and lives outside the node
/// (see `ADMM_SOLVER_BUDGET_BYTES`).
#[derive(Clone)]
pub struct AdmmSolver {
    settings: AdmmSettings,
    cache: Cache,
    ws: AdmmWorkspace,
    /// The current penalty ρ (kept across warm re-solves).
    rho: f32,
    /// The solve in progress, between [`start`](Self::start) and the
    /// [`advance`](Self::advance) that ends it.
    run: Run,
    solution: Solution,
}

/// How far the current solve is.
#[derive(Debug, Clone, Copy)]
struct Run {
    iter: u32,
    rho_updates: u32,
    res: Residuals,
    active: bool,
}

impl Run {
    const IDLE: Self = Self {
        iter: 0,
        rho_updates: 0,
        res: Residuals::ZERO,
        active: false,
    };
}

/// Where a solve started with [`AdmmSolver::start`] stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Not finished: call [`AdmmSolver::advance`] again.
    Running {
        /// Iterations so far.
        iterations: u32,
    },
    /// Finished; the solution is in [`AdmmSolver::solution`].
    Done(Status),
}

/// The starting point of a solve.
#[derive(Debug, Clone, Copy)]
pub enum Start<'a> {
    /// x = 0 (the targets), s = 0, y = 0, the settings' initial ρ.
    Cold,
    /// This solver's own last iterate and ρ, when the last solve ended
    /// `Solved` on the same layout (N, half-planes); cold otherwise.
    Own,
    /// A solution's waypoints and slacks (for example the pre-flight
    /// interior-point one), s = Π_K(b − Ax), y = 0; cold when it is of
    /// another N or not a solution.
    From(&'a Solution),
}

impl AdmmSolver {
    /// A solver with validated settings.
    pub fn new(settings: AdmmSettings) -> Result<Self, AdmmSettingsError> {
        settings.validate()?;
        let mut s = Self::with_default_settings();
        s.settings = settings;
        s.rho = settings.rho;
        Ok(s)
    }

    /// A solver with [`AdmmSettings::DEFAULT`], `const` (a static on a
    /// microcontroller).
    pub const fn with_default_settings() -> Self {
        Self {
            settings: AdmmSettings::DEFAULT,
            cache: Cache::new(),
            ws: AdmmWorkspace::new(),
            rho: AdmmSettings::DEFAULT.rho,
            run: Run::IDLE,
            solution: Solution::new(),
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &AdmmSettings {
        &self.settings
    }

    /// The last solution (`gap_abs`, `gap_rel` are NaN: the method has no
    /// duality gap of its own; the residuals are its f32 ones).
    pub fn solution(&self) -> &Solution {
        &self.solution
    }

    /// Banded factorisations since the solver was made: a warm re-solve
    /// with the same constraint matrix and ρ adds none.
    pub fn factorisations(&self) -> u32 {
        self.cache.factorisations
    }

    /// The penalty ρ the next solve starts from.
    pub fn rho(&self) -> f32 {
        self.rho
    }

    /// Whether [`resolve`](Self::resolve) would start from this solver's
    /// own iterate: the last solve ended `Solved` on the same layout.
    pub fn has_iterate_for(&self, input: &QpInput) -> bool {
        self.ws.has_iterate && input.validate().is_ok_and(|lay| lay == self.cache.lay)
    }

    /// Solves `input` from x = 0 (the targets), s = 0, y = 0, with the
    /// settings' initial ρ.
    pub fn solve(&mut self, input: &QpInput) -> Result<Status, SetupError> {
        self.start(input, Start::Cold)?;
        Ok(self.run_to_end(input))
    }

    /// Re-solves `input` from this solver's own last iterate (x, s, y) and
    /// ρ when the layout (N, half-planes) is the same, cold otherwise. The
    /// factor is reused when the constraint matrix is unchanged.
    pub fn resolve(&mut self, input: &QpInput) -> Result<Status, SetupError> {
        self.start(input, Start::Own)?;
        Ok(self.run_to_end(input))
    }

    /// Solves `input` from `warm`'s waypoints and slacks (for example the
    /// pre-flight interior-point solution): s = Π_K(b − Ax), y = 0. Cold
    /// when `warm` is of another N or not a solution.
    pub fn solve_warm(&mut self, input: &QpInput, warm: &Solution) -> Result<Status, SetupError> {
        self.start(input, Start::From(warm))?;
        Ok(self.run_to_end(input))
    }

    /// Sets up a solve of `input` from `start` without iterating: a solve
    /// in slices, [`advance`](Self::advance) by a few iterations per poll,
    /// so that a long (cold) solve never blocks the setpoint stream. One
    /// iteration is ~86 k instructions on the Cortex-M4F image.
    pub fn start(&mut self, input: &QpInput, start: Start<'_>) -> Result<(), SetupError> {
        let prev = self.cache.lay;
        self.setup(input)?;
        match start {
            Start::Own if self.ws.has_iterate && prev == self.cache.lay => {}
            Start::From(w) if w.n_waypoints == input.n_waypoints && w.status.is_ok() => {
                self.primal_start(input, w);
            }
            _ => {
                self.rho = self.settings.rho;
                self.cold_start();
            }
        }
        self.ws.has_iterate = false;
        self.run = Run {
            active: true,
            ..Run::IDLE
        };
        let set = self.settings;
        if !self.cache.is_factored(self.rho, set.sigma) && !self.cache.factor(self.rho, set.sigma) {
            self.end(input, Status::NumericalError);
        }
        Ok(())
    }

    /// Runs up to `budget` more iterations of the solve [`start`](Self::start)
    /// set up on `input` (the same input: only its targets, start and
    /// altitudes are read here, to form the solution). Once it reports
    /// `Done`, it keeps reporting the same status.
    pub fn advance(&mut self, input: &QpInput, budget: u32) -> Progress {
        if !self.run.active {
            return Progress::Done(self.solution.status);
        }
        let set = self.settings;
        let mut spent = 0;
        while self.run.iter < set.max_iter && spent < budget {
            iteration(&self.cache, &mut self.ws, set.alpha, set.sigma);
            self.run.iter += 1;
            spent += 1;
            let iter = self.run.iter;
            if !iter.is_multiple_of(set.check_interval) && iter < set.max_iter {
                continue;
            }
            if let Some(status) = self.check(iter) {
                return self.end(input, status);
            }
        }
        if self.run.iter >= set.max_iter {
            return self.end(input, Status::MaxIterations);
        }
        Progress::Running {
            iterations: self.run.iter,
        }
    }

    /// `advance` without a budget.
    fn run_to_end(&mut self, input: &QpInput) -> Status {
        loop {
            if let Progress::Done(status) = self.advance(input, u32::MAX) {
                return status;
            }
        }
    }

    /// The residual check of iteration `iter`: a final status, or None
    /// after rescaling ρ if the residuals are out of balance.
    fn check(&mut self, iter: u32) -> Option<Status> {
        let set = self.settings;
        let res = residuals(&self.cache, &mut self.ws, set.hard_margin);
        self.run.res = res;
        if !(res.primal.is_finite() && res.dual.is_finite()) {
            return Some(Status::NumericalError);
        }
        let tol_p = set.eps_abs + set.eps_rel * res.primal_scale;
        let tol_d = set.eps_abs + set.eps_rel * res.dual_scale;
        if res.primal <= tol_p && res.dual <= tol_d && res.hard <= 0.0 {
            return Some(Status::Solved);
        }
        if self.run.rho_updates < set.max_rho_updates && iter < set.max_iter {
            let p = res.primal / res.primal_scale.max(1e-6);
            let d = res.dual / res.dual_scale.max(1e-6);
            let ratio = libm::sqrtf(p / d.max(1e-12));
            let r = set.rho_update_ratio;
            if ratio.is_finite() && (ratio > r || ratio * r < 1.0) {
                let rho = (self.rho * ratio).clamp(1e-6, 1e6);
                self.run.rho_updates += 1;
                self.rho = rho;
                if !self.cache.factor(rho, set.sigma) {
                    return Some(Status::NumericalError);
                }
            }
        }
        None
    }

    fn end(&mut self, input: &QpInput, status: Status) -> Progress {
        self.run.active = false;
        self.ws.has_iterate = status == Status::Solved;
        let (iter, res) = (self.run.iter, self.run.res);
        self.finish(input, status, iter, &res);
        Progress::Done(status)
    }

    fn setup(&mut self, input: &QpInput) -> Result<(), SetupError> {
        self.settings.validate().map_err(SetupError::AdmmSettings)?;
        let lay = input.validate()?;
        self.cache.load(input, &lay, self.settings.hard_margin);
        self.solution = Solution::new();
        Ok(())
    }

    fn cold_start(&mut self) {
        let lay = self.cache.lay;
        let ws = &mut self.ws;
        ws.x[..lay.n_var].fill(0.0);
        ws.s_bound[..lay.n_slack].fill(0.0);
        ws.y_bound[..lay.n_slack].fill(0.0);
        let m = self.cache.n_prow();
        ws.s_prow[..m].fill(0.0);
        ws.y_prow[..m].fill(0.0);
        ws.s_soc[..lay.n_slack].fill([0.0; 4]);
        ws.y_soc[..lay.n_slack].fill([0.0; 4]);
    }

    fn primal_start(&mut self, inp: &QpInput, warm: &Solution) {
        self.cold_start();
        let c = &self.cache;
        let lay = c.lay;
        let ws = &mut self.ws;
        for w in 1..lay.n_waypoints {
            for k in 0..2 {
                let d = warm.waypoints[w][k] - f64::from(inp.target[w][k]);
                ws.x[lay.pos(w, k)] = d as f32;
            }
        }
        for j in 0..lay.n_slack {
            let (w, speed) = slack_waypoint(&lay, j);
            let v = if speed {
                warm.speed_slack[w]
            } else {
                warm.accel_slack[w]
            };
            ws.x[lay.slack(j)] = v as f32;
        }
        for j in 0..lay.n_slack {
            ws.s_bound[j] = pos(ws.x[lay.slack(j)] - 1.0);
            let st = c.stencil(j);
            let ax = st.a_mul(&ws.x);
            let b = c.soc_b[j];
            ws.s_soc[j] = project_soc(core::array::from_fn(|i| b[i] - ax[i]));
        }
        for r in 0..c.n_prow() {
            let col = usize::from(c.prow_col[r]);
            let [a0, a1] = c.prow_a[r];
            ws.s_prow[r] = pos(c.prow_b[r] - (a0 * ws.x[col] + a1 * ws.x[col + 1]));
        }
    }

    /// Waypoints from x; each slack the least that meets its bound and its
    /// cone at those waypoints (computed in f64, so the cones hold as the
    /// checker evaluates them); the objective from them.
    fn finish(&mut self, inp: &QpInput, status: Status, iter: u32, res: &Residuals) -> Status {
        let lay = self.cache.lay;
        let x = &self.ws.x;
        let sol = &mut self.solution;
        sol.status = status;
        sol.n_waypoints = lay.n_waypoints;
        sol.iterations = iter;
        sol.primal_residual = f64::from(res.primal);
        sol.dual_residual = f64::from(res.dual);
        sol.gap_abs = f64::NAN;
        sol.gap_rel = f64::NAN;
        sol.waypoints[0] = inp.start;
        for w in 1..lay.n_waypoints {
            for c in 0..2 {
                sol.waypoints[w][c] = f64::from(inp.target[w][c]) + f64::from(x[lay.pos(w, c)]);
            }
        }
        polish_slacks(inp, sol);
        sol.objective = if status.is_ok() {
            let cand = Candidate {
                waypoints: &sol.waypoints,
                speed_slack: &sol.speed_slack,
                accel_slack: &sol.accel_slack,
            };
            check::objective(inp, cand)
        } else {
            f64::NAN
        };
        status
    }
}

/// δ_w = max(1, ‖(ΔP_w, Δz_w)‖/(t_s·v_max)) and ε_w likewise: with
/// positive slack weights the optimal slacks for given waypoints.
fn polish_slacks(inp: &QpInput, sol: &mut Solution) {
    let n = inp.n_waypoints;
    let p = &sol.waypoints;
    let z = &inp.altitude;
    let norm3 = |a: f64, b: f64, c: f64| libm::sqrt(a * a + b * b + c * c);
    for w in 1..n {
        let v = norm3(
            p[w][0] - p[w - 1][0],
            p[w][1] - p[w - 1][1],
            z[w] - z[w - 1],
        ) / inp.dt;
        sol.speed_slack[w] = (v / inp.v_max).max(1.0);
    }
    for w in 1..n - 1 {
        let a = norm3(
            p[w + 1][0] - 2.0 * p[w][0] + p[w - 1][0],
            p[w + 1][1] - 2.0 * p[w][1] + p[w - 1][1],
            z[w + 1] - 2.0 * z[w] + z[w - 1],
        ) / (inp.dt * inp.dt);
        sol.accel_slack[w] = (a / inp.a_max).max(1.0);
    }
}
