//! Long horizons: the MILP solved in overlapping windows and stitched into
//! one trajectory (receding horizon with a terminal state from a feasible
//! reference).
//!
//! First a *reference*: the warm start of the whole horizon (guide paths
//! and their LPs, no branch and bound) gives one feasible trajectory R and
//! the whole model's upper bound on d_safe. Then windows of `w` waypoints
//! from the last committed state: every window but the last ends pinned to
//! R's state at its last waypoint, so the previous window's tail followed
//! by R is a feasible trajectory of it (handed over as its first guide) and
//! no window can strand the next; each window is a MILP solved to the
//! default gap, of which the first part is committed and the rest solved
//! again by the next window. The last window starts once a window would
//! reach R's arrival and runs to the end of the horizon with the real goal
//! and arrival window. d_safe is global (the smallest over all waypoints),
//! so each window's d_safe is capped by the whole model's bound and by the
//! smallest margin committed before it. The stitched velocities are
//! integrated once from the start, and the result goes to the same
//! verifier as any plan. The design, the figures against the monolithic
//! model and the limits are in docs/method.md, "Long horizons".

use std::time::{Duration, Instant};

use super::model::{
    integrate, min_clearance, xy, Hints, LeaderTrajectory, MilpError, MilpOptions, MilpReport,
    MilpStatus, ObstacleForm, SegmentGuard,
};
use super::reach::{reach, ReachInput, StateBox};
use crate::geometry::Rect;
use crate::scenario::Scenario;

// The window limits are the schema's (`milp.window`'s); re-exported here
// so that `milp::window::DEFAULT_WINDOW` keeps working.
pub use crate::scenario::{DEFAULT_WINDOW, MIN_WINDOW, MONOLITHIC_MAX_STEPS};

/// The window length for `scenario`, or `None` for the monolithic model:
/// `milp.window` if set, else [`DEFAULT_WINDOW`] above
/// [`MONOLITHIC_MAX_STEPS`]. The basic MILP and `--write-model` (one model
/// to write) always solve the monolithic model.
pub(crate) fn window_for(scenario: &Scenario, options: &MilpOptions) -> Option<usize> {
    if options.basic || options.write_model.is_some() {
        return None;
    }
    let n = scenario.horizon.steps;
    let w = scenario.milp.window.unwrap_or(if n > MONOLITHIC_MAX_STEPS {
        DEFAULT_WINDOW
    } else {
        n
    });
    (w < n).then_some(w)
}

/// The monolithic solve of one model with the decomposition's hints (the
/// hub's `solve_hinted`), handed in by the hub so that the windows drive it
/// without this module naming the hub.
pub(crate) type SolveOne =
    fn(&Scenario, &MilpOptions, &Hints) -> Result<(LeaderTrajectory, MilpReport), MilpError>;

/// One solved window, as the stitching needs it.
struct Solved {
    /// First waypoint of the window on the whole horizon.
    start: usize,
    leader: LeaderTrajectory,
    report: MilpReport,
}

/// Solves `scenario` in windows of `w` waypoints (see the module doc).
pub(crate) fn solve_windowed(
    scenario: &Scenario,
    options: &MilpOptions,
    w: usize,
    solve_hinted: SolveOne,
) -> Result<(LeaderTrajectory, MilpReport), MilpError> {
    let started = Instant::now();
    let deadline = started + Duration::from_secs_f64(scenario.milp.time_limit_s);
    let (reference, reference_report, d_cap) = reference(scenario, options, solve_hinted)?;
    let reference_s = started.elapsed().as_secs_f64();
    if options.window_log {
        eprintln!(
            "reference: arrival {}, d_safe {:.4}, J {:.4}, bound {d_cap:.4}, {:.3} s",
            reference.arrival_step,
            reference.d_safe,
            objective(scenario, &reference),
            reference_s
        );
    }
    // The final LP is as large as the reference's: keep that much for it.
    let windows_deadline =
        deadline - Duration::from_secs_f64(reference_s.min(scenario.milp.time_limit_s / 4.0));
    let n = scenario.horizon.steps;
    let j_ref = reference.arrival_step - 1;
    let mut solved: Vec<Solved> = Vec::new();
    let mut d_run = d_cap;
    let mut s = 0;
    loop {
        let known = Known::from(solved.last(), s, &reference);
        let state = (known.p[0], known.v[0]);
        let last = s + w > j_ref;
        let end = if last {
            n - 1
        } else {
            pinned_end(scenario, &reference, s, w, d_run)
        };
        let windows_left = 1 + j_ref.saturating_sub(end) / (w / 2).max(1);
        let left = windows_deadline
            .saturating_duration_since(Instant::now())
            .as_secs_f64();
        let budget = (1.5 * left / windows_left as f64).clamp(0.05_f64.min(left), left.max(0.05));
        let ws = window_scenario(
            scenario,
            (s, end),
            state,
            (!last).then(|| (reference.p[end], reference.v[end])),
            budget,
            d_run,
        );
        let arrival = if last { j_ref - s } else { end - s };
        let hints = Hints {
            reference: Some((
                arrival,
                known.p[..=end - s].iter().map(|q| xy(*q)).collect(),
            )),
            d_safe_cap: d_run,
            tolerance_slack: true,
            ..Hints::default()
        };
        let (leader, report) = match solve_hinted(&ws, options, &hints) {
            Ok(found) => found,
            // Out of time before a first trajectory (or "infeasible",
            // which the known trajectory contradicts but for tolerances):
            // the known one, which runs to the end of the horizon,
            // finishes the plan.
            Err(MilpError::NoSolution { .. } | MilpError::Infeasible { .. }) => {
                let leader = known.trajectory(scenario, s, j_ref);
                let report = MilpReport {
                    status: MilpStatus::TimeLimit,
                    // No bound of its own: reported as a 100 % gap.
                    mip_gap: 1.0,
                    ..reference_report.clone()
                };
                solved.push(Solved {
                    start: s,
                    leader,
                    report,
                });
                break;
            }
            Err(e) => return Err(window_error(e, solved.len() + 1, (s, end))),
        };
        if options.window_log {
            let k = solved.len() + 1;
            log_window(k, (s, end, last), &ws, &leader, &report, (d_run, budget));
        }
        d_run = d_run.min(leader.d_safe);
        let commit = if last {
            end
        } else {
            commit_point(scenario, &leader, s, end, d_run)
        };
        solved.push(Solved {
            start: s,
            leader,
            report,
        });
        if last {
            break;
        }
        s = commit;
    }
    let (mut leader, mut report) = stitch(scenario, &solved, d_cap, reference_s);
    let polish_at = Instant::now();
    if let Some(better) = polish(scenario, options, &leader, d_cap, deadline, solve_hinted) {
        let j = objective(scenario, &better);
        if options.window_log {
            eprintln!(
                "final LP: J {j:.4} (stitched {:.4}), d_safe {:.4}, {:.3} s",
                report.objective,
                better.d_safe,
                polish_at.elapsed().as_secs_f64()
            );
        }
        if j < report.objective {
            leader = better;
            report.objective = j;
        }
    }
    report.build_s += polish_at.elapsed().as_secs_f64();
    Ok((leader, report))
}

/// The final LP over the whole horizon: every binary fixed where the
/// stitched trajectory stands (its cells or sides and its arrival), every
/// continuous variable free, d_safe included. The stitched trajectory is a
/// point of it, so its optimum is no worse; and it weighs d_safe against
/// the smoothness of the whole horizon, where each window saw only its own
/// part. `None` if the LP fails or the budget is spent.
fn polish(
    scenario: &Scenario,
    options: &MilpOptions,
    stitched: &LeaderTrajectory,
    d_cap: f64,
    deadline: Instant,
    solve_hinted: SolveOne,
) -> Option<LeaderTrajectory> {
    let left = deadline
        .saturating_duration_since(Instant::now())
        .as_secs_f64();
    if left <= 0.0 {
        return None;
    }
    let path = stitched.p.iter().map(|q| xy(*q)).collect();
    let hints = Hints {
        reference: Some((stitched.arrival_step - 1, path)),
        d_safe_cap: d_cap,
        first_only: true,
        reference_only: true,
        guide_budget_s: Some(left),
        tolerance_slack: true,
    };
    solve_hinted(scenario, options, &hints)
        .ok()
        .map(|(leader, _)| leader)
}

/// `--window-log`: one line per window on stderr.
fn log_window(
    k: usize,
    (s, end, last): (usize, usize, bool),
    ws: &Scenario,
    leader: &LeaderTrajectory,
    report: &MilpReport,
    (d_cap, budget): (f64, f64),
) {
    eprintln!(
        "window {k}: waypoints {}..={} ({}), {} {:.4} gap {:.1e}, d_safe {:.4} (cap {d_cap:.4}), \
         build {:.3} s solve {:.3} s, {} binaries, {} nodes, {} obstacles, budget {budget:.2} s",
        s + 1,
        end + 1,
        if last { "last" } else { "pinned" },
        report.status.as_str(),
        report.objective,
        report.mip_gap,
        leader.d_safe,
        report.build_s,
        report.solve_s,
        report.binaries,
        report.nodes,
        ws.obstacles.len(),
    );
}

/// A trajectory known to be feasible from waypoint `s` to the end of the
/// horizon: the last window's solution up to its pinned end, then R.
struct Known {
    p: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
}

impl Known {
    /// From waypoint `s`: R itself for the first window, else `prev`'s
    /// solution from `s` to its pinned end, then R.
    fn from(prev: Option<&Solved>, s: usize, reference: &LeaderTrajectory) -> Known {
        match prev {
            None => Known {
                p: reference.p.clone(),
                v: reference.v.clone(),
            },
            Some(prev) => {
                let k = s - prev.start;
                let end = prev.start + prev.leader.p.len();
                Known {
                    p: [&prev.leader.p[k..], &reference.p[end..]].concat(),
                    v: [&prev.leader.v[k..], &reference.v[end..]].concat(),
                }
            }
        }
    }

    /// As a window's solution from waypoint `s`, arriving with R at `j_ref`.
    fn trajectory(&self, scenario: &Scenario, s: usize, j_ref: usize) -> LeaderTrajectory {
        LeaderTrajectory {
            dt: scenario.horizon.dt,
            p: self.p.clone(),
            v: self.v.clone(),
            arrival_step: j_ref - s + 1,
            d_safe: min_clearance(&self.p, &scenario.inflated_obstacles()),
        }
    }
}

/// The reference trajectory R (the whole horizon's warm start), its report
/// and the whole model's upper bound on d_safe.
fn reference(
    scenario: &Scenario,
    options: &MilpOptions,
    solve_hinted: SolveOne,
) -> Result<(LeaderTrajectory, MilpReport, f64), MilpError> {
    let hints = Hints {
        first_only: true,
        guide_budget_s: Some(scenario.milp.time_limit_s / 2.0),
        tolerance_slack: true,
        ..Hints::default()
    };
    let (leader, report) = solve_hinted(scenario, options, &hints)?;
    let d_cap = report.d_safe_upper;
    Ok((leader, report, d_cap))
}

/// The last waypoint of a window from `s` that is pinned to R: within the
/// last quarter of the `w` waypoints, the latest at which R keeps `d_run`
/// (a pinned state bounds the window's d_safe by its clearance), else the
/// one where R keeps the most.
fn pinned_end(
    scenario: &Scenario,
    reference: &LeaderTrajectory,
    s: usize,
    w: usize,
    d_run: f64,
) -> usize {
    let obstacles = scenario.inflated_obstacles();
    let latest = s + w - 1;
    best_cut(
        &obstacles,
        &reference.p,
        (latest - w / 4..=latest).rev(),
        d_run,
    )
}

/// The waypoint where the next window starts: within the middle third of
/// the window, the latest at which the window's own trajectory keeps
/// `d_run`, else the one where it keeps the most.
fn commit_point(
    scenario: &Scenario,
    leader: &LeaderTrajectory,
    s: usize,
    end: usize,
    d_run: f64,
) -> usize {
    let obstacles = scenario.inflated_obstacles();
    let len = end - s + 1;
    let (lo, hi) = (len / 3, (2 * len / 3).min(len - 2));
    let local = best_cut(&obstacles, &leader.p, (lo.max(1)..=hi.max(1)).rev(), d_run);
    s + local
}

/// Of the candidate waypoints (latest first), the first whose clearance in
/// `p` is at least `d`, else the one with the largest clearance.
fn best_cut(
    obstacles: &[Rect],
    p: &[[f64; 3]],
    candidates: impl Iterator<Item = usize>,
    d: f64,
) -> usize {
    let clearance = |i: usize| min_clearance(&p[i..=i], obstacles);
    let mut best: Option<(usize, f64)> = None;
    for i in candidates {
        let c = clearance(i);
        if c >= d {
            return i;
        }
        if best.is_none_or(|(_, b)| c > b) {
            best = Some((i, c));
        }
    }
    best.map_or(0, |(i, _)| i)
}

/// The scenario of the window over waypoints `range` (inclusive): starting
/// from `state`, ending at `pinned` (arrival at its last waypoint) or, for
/// the last window, at the real goal within what is left of the arrival
/// window; only the obstacles some waypoint of the window can come near.
fn window_scenario(
    scenario: &Scenario,
    (s, end): (usize, usize),
    state: ([f64; 3], [f64; 3]),
    pinned: Option<([f64; 3], [f64; 3])>,
    budget_s: f64,
    d_cap: f64,
) -> Scenario {
    let mut ws = scenario.clone();
    let len = end - s + 1;
    ws.leader.start = state.0;
    ws.leader.start_velocity = state.1;
    ws.horizon.steps = len;
    ws.milp.time_limit_s = budget_s;
    ws.milp.window = None;
    match pinned {
        Some((p, v)) => {
            ws.leader.goal = p;
            ws.leader.goal_velocity = v;
            ws.horizon.arrival_window = 1;
        }
        None => ws.horizon.arrival_window = scenario.horizon.arrival_window.min(len - 1),
    }
    let window: Vec<usize> = (len - ws.horizon.arrival_window..len).collect();
    let input = ReachInput {
        start: (ws.leader.start, ws.leader.start_velocity),
        goal: (ws.leader.goal, ws.leader.goal_velocity),
        v_max: ws.limits.v_max,
        a_max: ws.limits.a_max,
        dt: ws.horizon.dt,
        steps: len,
    };
    // Every trajectory of the window lies in its boxes, and every point of
    // a segment within v_max·t_s of its ends: an obstacle farther than
    // d_cap + v_max·t_s from every box constrains nothing.
    if let Some(r) = reach(&input, &window) {
        let reach_out = d_cap + ws.limits.v_max * ws.horizon.dt;
        ws.obstacles.retain(|o| {
            let g = o.inflated(scenario.drones.radius).grown(reach_out);
            r.boxes.iter().any(|b| meets(&g, b))
        });
    }
    ws
}

fn meets(r: &Rect, b: &StateBox) -> bool {
    b.p[0].lo <= r.x_max && b.p[0].hi >= r.x_min && b.p[1].lo <= r.y_max && b.p[1].hi >= r.y_min
}

/// A window's failure, saying which window.
fn window_error(e: MilpError, k: usize, (s, end): (usize, usize)) -> MilpError {
    let at = format!("window {k} (waypoints {}..={})", s + 1, end + 1);
    match e {
        MilpError::Infeasible { likely_cause } => MilpError::Infeasible {
            likely_cause: format!("{at}: {likely_cause}"),
        },
        MilpError::NoSolution { status } => MilpError::NoSolution {
            status: format!("{at}: {status}"),
        },
        MilpError::GoalUnreachable { reason } => MilpError::GoalUnreachable {
            reason: format!("{at}: {reason}"),
        },
        other => other,
    }
}

/// One trajectory from the windows: each contributes its waypoints up to
/// where the next starts; positions integrated once from the start.
fn stitch(
    scenario: &Scenario,
    solved: &[Solved],
    d_cap: f64,
    reference_s: f64,
) -> (LeaderTrajectory, MilpReport) {
    let dt = scenario.horizon.dt;
    let mut v: Vec<[f64; 3]> = Vec::with_capacity(scenario.horizon.steps);
    for (k, win) in solved.iter().enumerate() {
        let upto = solved
            .get(k + 1)
            .map_or(win.leader.v.len(), |next| next.start - win.start);
        v.extend_from_slice(&win.leader.v[..upto]);
    }
    let p = integrate(scenario.leader.start, &v, dt);
    let last = solved.last().expect("at least one window");
    let arrival_step = last.start + last.leader.arrival_step;
    let claimed = solved
        .iter()
        .map(|w| w.leader.d_safe)
        .fold(f64::INFINITY, f64::min);
    let d_safe = claimed.min(min_clearance(&p, &scenario.inflated_obstacles()));
    let leader = LeaderTrajectory {
        dt,
        p,
        v,
        arrival_step,
        d_safe,
    };
    let reports: Vec<&MilpReport> = solved.iter().map(|w| &w.report).collect();
    let all_optimal = reports.iter().all(|r| r.status == MilpStatus::Optimal);
    let report = MilpReport {
        status: if all_optimal {
            MilpStatus::WindowsOptimal
        } else {
            MilpStatus::TimeLimit
        },
        objective: objective(scenario, &leader),
        // HiGHS reports an infinite gap when it has no bound; JSON has no
        // infinity, and 1 (100 %) says as much.
        mip_gap: reports
            .iter()
            .map(|r| {
                if r.mip_gap.is_finite() {
                    r.mip_gap
                } else {
                    1.0
                }
            })
            .fold(0.0, f64::max),
        solve_s: reports.iter().map(|r| r.solve_s).sum(),
        build_s: reference_s + reports.iter().map(|r| r.build_s).sum::<f64>(),
        binaries: reports.iter().map(|r| r.binaries).sum(),
        textbook_binaries: 4 * scenario.horizon.steps * scenario.obstacles.len()
            + scenario.horizon.arrival_window,
        guard: if reports.iter().all(|r| r.guard == SegmentGuard::StepMargin) {
            SegmentGuard::StepMargin
        } else {
            SegmentGuard::SharedSides
        },
        nodes: reports.iter().map(|r| r.nodes).sum(),
        cols: reports.iter().map(|r| r.cols).max().unwrap_or(0),
        rows: reports.iter().map(|r| r.rows).max().unwrap_or(0),
        // One form when every window used it, else the mixture's name.
        obstacle_form: match reports.first().map(|r| r.obstacle_form) {
            Some(f) if reports.iter().all(|r| r.obstacle_form == f) => f,
            _ => ObstacleForm::Mixed,
        },
        d_safe_upper: d_cap,
        arrival_steps: last.report.arrival_steps,
        windows: solved.len(),
        first_s: None,
        d_safe_slices: reports.iter().map(|r| r.d_safe_slices).sum(),
        coast_after: None,
    };
    (leader, report)
}

/// The objective J of `leader` on the whole horizon, evaluated as the model
/// states it: λ_s Σ|a| (every interval, every axis) − λ_safe d_safe + λ_f
/// times the 1-based arrival waypoint.
pub fn objective(scenario: &Scenario, leader: &LeaderTrajectory) -> f64 {
    let w = &scenario.milp;
    let smooth: f64 = leader
        .accelerations()
        .iter()
        .map(|a| a.iter().map(|c| c.abs()).sum::<f64>())
        .sum();
    w.smooth_weight * smooth - w.safety_weight * leader.d_safe
        + w.fast_weight * leader.arrival_step as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn scenario(file: &str) -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(file);
        Scenario::load(&path).expect("scenario loads")
    }

    #[test]
    fn only_long_horizons_are_windowed_by_default() {
        let opts = MilpOptions::default();
        let paper = scenario("paper-corridor.toml");
        assert_eq!(window_for(&paper, &opts), None);
        let long = scenario("long-corridor-120.toml");
        assert!(long.horizon.steps > MONOLITHIC_MAX_STEPS);
        assert_eq!(window_for(&long, &opts), Some(DEFAULT_WINDOW));
        // The field decides either way; the horizon or more is monolithic.
        let mut set = paper.clone();
        set.milp.window = Some(30);
        assert_eq!(window_for(&set, &opts), Some(30));
        let mut whole = long.clone();
        whole.milp.window = Some(long.horizon.steps);
        assert_eq!(window_for(&whole, &opts), None);
        // One model to write, and the basic MILP: never windowed.
        let write = MilpOptions {
            write_model: Some("m.mps".into()),
            ..MilpOptions::default()
        };
        assert_eq!(window_for(&long, &write), None);
        let basic = MilpOptions {
            basic: true,
            ..MilpOptions::default()
        };
        assert_eq!(window_for(&long, &basic), None);
    }

    #[test]
    fn the_objective_is_the_models_on_a_monolithic_solve() {
        let s = scenario("paper-corridor.toml");
        let (leader, report) = super::super::solve(&s, &MilpOptions::default()).expect("solves");
        let j = objective(&s, &leader);
        assert!(
            (j - report.objective).abs() <= 1e-6 * j.abs(),
            "{j} vs {}",
            report.objective
        );
    }
}
