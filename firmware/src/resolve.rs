//! The in-flight re-solve on the recorded session: once the node flies,
//! its QP is rebuilt from the plan it holds and solved by the f32 ADMM
//! (`onboard::qp::AdmmSolver`), cold, and then warm through
//! `qp::ResolvePath::DEFAULT` after a shifted start state, as a re-solve
//! in flight would see it. The report lines are compared with the host's
//! like every other; the image adds the cycles and instructions each took
//! on `# ` lines.

use core::fmt::{self, Write};

use onboard::node::build_qp;
use onboard::qp::{AdmmSolver, QpInput, ResolvePath, Solution};

use crate::session::{Cycles, Fnv, Session};

/// The start state's shift of the warm re-solve (m, east and north).
pub const START_SHIFT: [f64; 2] = [0.2, -0.1];

/// The re-solve's storage, beside the node (not inside it: the node's
/// 64 KiB budget is unchanged).
pub struct Resolve {
    /// The QP, rebuilt from the node's plan.
    pub input: QpInput,
    /// The first-order solver, its factor and iterate.
    pub admm: AdmmSolver,
    /// (instructions, SysTick cycles) of the image's calibration loop, to
    /// turn cycles into instructions; `None` on the host.
    pub calibration: Option<(u64, u64)>,
}

impl Resolve {
    /// Empty storage, `const` (a static on the image).
    pub const fn new() -> Self {
        Self {
            input: QpInput::empty(),
            admm: AdmmSolver::with_default_settings(),
            calibration: None,
        }
    }
}

impl Default for Resolve {
    fn default() -> Self {
        Self::new()
    }
}

fn waypoint_hash(sol: &Solution) -> Fnv {
    let mut h = Fnv::default();
    for p in &sol.waypoints[..sol.n_waypoints] {
        h.f64(p[0]);
        h.f64(p[1]);
    }
    h
}

/// Largest distance between the two solutions' waypoints (m).
fn waypoint_gap(a: &Solution, b: &Solution) -> f64 {
    let mut d: f64 = 0.0;
    for (p, q) in a.waypoints[..a.n_waypoints].iter().zip(&b.waypoints) {
        let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
        d = d.max(libm::sqrt(dx * dx + dy * dy));
    }
    d
}

fn solution_line(out: &mut dyn Write, what: &str, sol: &Solution) -> fmt::Result {
    writeln!(
        out,
        "{what}: status {}, iterations {}, objective {} ({:016x}), waypoints fnv {}",
        sol.status,
        sol.iterations,
        sol.objective,
        sol.objective.to_bits(),
        waypoint_hash(sol)
    )
}

fn cycles_line(out: &mut dyn Write, r: &Resolve, what: &str, c: u64) -> fmt::Result {
    match r.calibration {
        Some((instr, cyc)) if cyc > 0 => {
            let i = u128::from(c) * u128::from(instr) / u128::from(cyc);
            writeln!(out, "# {what}: {c} cycles = {i} instructions")
        }
        _ => writeln!(out, "# {what}: {c} cycles"),
    }
}

fn now(cycles: &mut Cycles<'_>) -> u64 {
    cycles.as_mut().map_or(0, |c| c())
}

/// Runs the two re-solves and writes their report.
pub fn report(
    s: &mut Session,
    r: &mut Resolve,
    out: &mut dyn Write,
    cycles: &mut Cycles<'_>,
) -> fmt::Result {
    let t0 = now(cycles);
    let built = match s.node.reception().plan() {
        Some(plan) => build_qp(plan, &mut r.input),
        None => return writeln!(out, "re-solve: no plan"),
    };
    let t_build = now(cycles).wrapping_sub(t0);
    if let Err(e) = built {
        return writeln!(out, "re-solve: build failed: {e:?}");
    }

    let t0 = now(cycles);
    let cold = r.admm.solve(&r.input);
    let t_cold = now(cycles).wrapping_sub(t0);
    if let Err(e) = cold {
        return writeln!(out, "re-solve: setup failed: {e:?}");
    }
    let sol = r.admm.solution();
    solution_line(out, "re-solve cold (ADMM, the pre-flight QP)", sol)?;
    let ipm = s.node.solver().solver().solution();
    let scale = ipm.objective.abs().max(1.0);
    writeln!(
        out,
        "re-solve cold against the pre-flight IPM: waypoints within {:e} m, objective {:e} relative, factorisations {}",
        waypoint_gap(sol, ipm),
        (sol.objective - ipm.objective).abs() / scale,
        r.admm.factorisations()
    )?;

    r.input.start[0] += START_SHIFT[0];
    r.input.start[1] += START_SHIFT[1];
    let before = r.admm.factorisations();
    let t0 = now(cycles);
    let warm =
        ResolvePath::DEFAULT.resolve(&r.input, s.node.solver_mut().solver_mut(), &mut r.admm);
    let t_warm = now(cycles).wrapping_sub(t0);
    let resolved = match warm {
        Ok(v) => v,
        Err(e) => return writeln!(out, "re-solve warm: setup failed: {e:?}"),
    };
    let what = "re-solve warm (start shifted +0.2 m E, -0.1 m N)";
    match ResolvePath::solution(resolved, s.node.solver().solver(), &r.admm) {
        Some(sol) => solution_line(out, what, sol)?,
        None => writeln!(out, "{what}: hold")?,
    }
    writeln!(
        out,
        "re-solve warm: path {resolved:?}, factorisations +{}",
        r.admm.factorisations() - before
    )?;
    if cycles.is_some() {
        cycles_line(out, r, "re-solve build input", t_build)?;
        cycles_line(out, r, "re-solve cold", t_cold)?;
        cycles_line(out, r, "re-solve warm", t_warm)?;
    }
    Ok(())
}
