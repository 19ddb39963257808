//! Host reference (feature `std`): the same conic program solved by
//! Clarabel, for tests and benchmarks.
//!
//! The matrices are built from the very rows the embedded solver reads
//! ([`linear_row`], [`soc_rows`], [`smooth_term`]), in the same order:
//! the nonnegative rows, then one Q⁴ cone per slack. Which constraints those
//! rows express is checked independently by [`super::check`].

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::problem::{
    linear_row, q_and_constant, slack_waypoint, smooth_term, soc_rows, QpInput, SetupError,
    MAX_VARS,
};
use super::solver::{Solution, Status};

/// The QP in Clarabel's form: min ½xᵀPx + qᵀx s.t. Ax + s = b, s ∈ K.
pub struct ReferenceProblem {
    /// P, upper triangle (n × n).
    pub p: CscMatrix<f64>,
    /// q (n).
    pub q: Vec<f64>,
    /// A (m × n).
    pub a: CscMatrix<f64>,
    /// b (m).
    pub b: Vec<f64>,
    /// Nonnegative cone, then SOC(4) blocks.
    pub cones: Vec<SupportedConeT<f64>>,
    /// Objective constant c.
    pub constant: f64,
}

impl ReferenceProblem {
    /// Builds the matrices of `inp`.
    pub fn new(inp: &QpInput) -> Result<Self, SetupError> {
        let lay = inp.validate()?;
        let n = lay.n_var;
        let mut q = vec![0.0; MAX_VARS];
        let constant = q_and_constant(inp, &lay, &mut q);
        q.truncate(n);

        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..lay.n_pos {
            pi.push(i);
            pj.push(i);
            pv.push(2.0 * inp.weights.track);
        }
        for t in 0..lay.n_accel {
            for c in 0..2 {
                let a = smooth_term(inp, &lay, t, c);
                for ka in 0..usize::from(a.len) {
                    for kb in 0..usize::from(a.len) {
                        let (i, j) = (usize::from(a.idx[ka]), usize::from(a.idx[kb]));
                        if i <= j {
                            pi.push(i);
                            pj.push(j);
                            pv.push(2.0 * inp.weights.smooth * a.val[ka] * a.val[kb]);
                        }
                    }
                }
            }
        }
        let p = CscMatrix::new_from_triplets(n, n, pi, pj, pv);

        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut push = |row: &super::problem::Row, r: usize, b: &mut Vec<f64>| {
            for k in 0..usize::from(row.len) {
                ai.push(r);
                aj.push(usize::from(row.idx[k]));
                av.push(row.val[k]);
            }
            b.push(row.b);
        };
        let mut r = 0;
        for k in 0..lay.n_lin {
            push(&linear_row(inp, &lay, k), r, &mut b);
            r += 1;
        }
        let mut cones = vec![SupportedConeT::NonnegativeConeT(lay.n_lin)];
        for j in 0..lay.n_slack {
            for row in soc_rows(inp, &lay, j).iter() {
                push(row, r, &mut b);
                r += 1;
            }
            cones.push(SupportedConeT::SecondOrderConeT(4));
        }
        let a = CscMatrix::new_from_triplets(r, n, ai, aj, av);
        Ok(Self {
            p,
            q,
            a,
            b,
            cones,
            constant,
        })
    }

    /// Clarabel's default settings, quiet.
    pub fn default_settings() -> DefaultSettings<f64> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .build()
            .expect("valid Clarabel settings")
    }

    /// Solves with Clarabel and maps the result into a [`Solution`].
    pub fn solve(&self, inp: &QpInput, settings: DefaultSettings<f64>) -> Solution {
        let lay = inp.validate().expect("validated in new");
        let mut solver =
            match DefaultSolver::new(&self.p, &self.q, &self.a, &self.b, &self.cones, settings) {
                Ok(s) => s,
                Err(_) => {
                    let mut s = Solution::new();
                    s.status = Status::NumericalError;
                    return s;
                }
            };
        solver.solve();
        let cs = &solver.solution;
        let mut sol = Solution::new();
        sol.status = map_status(cs.status);
        sol.n_waypoints = lay.n_waypoints;
        sol.iterations = cs.iterations;
        sol.primal_residual = cs.r_prim;
        sol.dual_residual = cs.r_dual;
        sol.gap_abs = (cs.obj_val - cs.obj_val_dual).abs();
        sol.gap_rel = sol.gap_abs / cs.obj_val.abs().min(cs.obj_val_dual.abs()).max(1.0);
        sol.objective = cs.obj_val + self.constant;
        sol.waypoints[0] = inp.start;
        for w in 1..lay.n_waypoints {
            for c in 0..2 {
                sol.waypoints[w][c] = f64::from(inp.target[w][c]) + cs.x[lay.pos(w, c)];
            }
        }
        for j in 0..lay.n_slack {
            let (w, speed) = slack_waypoint(&lay, j);
            let v = cs.x[lay.slack(j)];
            if speed {
                sol.speed_slack[w] = v;
            } else {
                sol.accel_slack[w] = v;
            }
        }
        sol
    }
}

/// Builds and solves `inp` with Clarabel's defaults.
pub fn solve_reference(inp: &QpInput) -> Result<Solution, SetupError> {
    let prob = ReferenceProblem::new(inp)?;
    Ok(prob.solve(inp, ReferenceProblem::default_settings()))
}

fn map_status(s: SolverStatus) -> Status {
    match s {
        SolverStatus::Solved => Status::Solved,
        SolverStatus::AlmostSolved => Status::AlmostSolved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Status::PrimalInfeasible
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => Status::DualInfeasible,
        SolverStatus::MaxIterations | SolverStatus::MaxTime => Status::MaxIterations,
        SolverStatus::Unsolved => Status::Unsolved,
        _ => Status::NumericalError,
    }
}
