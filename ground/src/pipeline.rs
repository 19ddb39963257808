//! The `ground plan` pipeline: scenario → MILP → verification → corridor →
//! output files, with every failure mapped to an exit code.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::budget::{self, Budget, BudgetError, Reserved};
use crate::corridor::corridor_radii;
use crate::formation::{self, FormationError, FormationInput, FormationPlan};
use crate::margin::{self, FormationMargin, MarginError};
use crate::milp::{self, LeaderTrajectory, MilpError, MilpOptions, MilpReport};
use crate::plan::PlanFile;
use crate::scenario::{Scenario, ScenarioError};
use crate::svg::{render, TopView, Track};

/// Colours of the drones' tracks.
const TRACK_COLORS: [&str; 8] = [
    "#8e24aa", "#00897b", "#f4511e", "#3949ab", "#c0ca33", "#6d4c41", "#d81b60", "#00acc1",
];
use crate::verify::{verify, Verified, VerifyError};

/// Everything `ground plan` computes.
#[derive(Debug, Clone)]
pub struct Planned {
    /// The scenario it was computed for.
    pub scenario: Scenario,
    /// Basic or improved formulation.
    pub basic: bool,
    /// The leader trajectory.
    pub leader: LeaderTrajectory,
    /// Solve figures.
    pub report: MilpReport,
    /// Independent verification figures.
    pub verified: Verified,
    /// d_i per waypoint.
    pub corridor_radius: Vec<f64>,
    /// The formation at the narrowest point and the schedule.
    pub formation: FormationPlan,
    /// The tracking budget asked for and kept (plan.json's `robust`).
    pub budget: Budget,
    /// The d_safe bound the formation asked the MILP for.
    pub margin: FormationMargin,
}

/// Why `ground plan` failed; each maps to an exit code.
#[derive(Debug)]
pub enum PlanError {
    /// The scenario file is bad (exit 2).
    Scenario(ScenarioError),
    /// The MILP has no solution or HiGHS failed (exit 3).
    Milp(MilpError),
    /// The solver's answer failed the independent check (exit 4).
    Verify(VerifyError),
    /// Output could not be written (exit 5).
    Output(String),
    /// No safe formation fits the corridor (exit 3), or the formation
    /// stage failed otherwise (exit 6).
    Formation(FormationError),
    /// The scenario is larger than the `--target` drones hold (exit 2).
    Capacity(crate::uplink::UplinkError),
    /// `robust.tracking_m` does not fit, and the scenario does not trade
    /// it (exit 3).
    Budget(BudgetError),
    /// No path keeps the margin the formation needs (exit 3).
    Margin(MarginError),
}

impl PlanError {
    /// Process exit code for this failure.
    pub fn exit_code(&self) -> i32 {
        match self {
            PlanError::Scenario(_) | PlanError::Capacity(_) => 2,
            PlanError::Milp(_) => 3,
            PlanError::Verify(_) => 4,
            PlanError::Output(_) => 5,
            PlanError::Formation(e) if e.is_infeasible() => 3,
            PlanError::Formation(_) => 6,
            PlanError::Budget(_) | PlanError::Margin(_) => 3,
        }
    }
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlanError::Scenario(e) => write!(f, "{e}"),
            PlanError::Milp(e) => write!(f, "{e}"),
            PlanError::Verify(e) => write!(f, "{e}"),
            PlanError::Output(e) => write!(f, "{e}"),
            PlanError::Formation(e) => write!(f, "formation: {e}"),
            PlanError::Capacity(e) => write!(f, "{e}"),
            PlanError::Budget(e) => write!(f, "{e}"),
            PlanError::Margin(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for PlanError {}

/// Checks that the scenario's plan fits `target`'s drones: what `ground
/// plan` and `ground fly` do before solving anything.
pub fn check_target(scenario: &Scenario, target: crate::uplink::Target) -> Result<(), PlanError> {
    target
        .check(scenario.drones.slots.len(), scenario.horizon.steps)
        .map_err(PlanError::Capacity)
}

/// Runs the planning steps for a loaded scenario, reserving its tracking
/// budget (`[robust]`, see [`crate::budget`]).
pub fn plan(scenario: Scenario, options: &MilpOptions) -> Result<Planned, PlanError> {
    let source = scenario.robust.source();
    plan_budgeted(scenario, options, source)
}

/// [`plan`] naming where the budget came from (`sitl` fills an unset one
/// from its vehicle model).
pub fn plan_budgeted(
    scenario: Scenario,
    options: &MilpOptions,
    source: &str,
) -> Result<Planned, PlanError> {
    let asked = scenario.robust.tracking_m.unwrap_or(0.0);
    // Only a refusal that reaches the user pays for the solve that says
    // what the best path without the formation's bound keeps.
    let refused = match attempt(&scenario, asked, options, asked == 0.0) {
        Ok(stages) => return Ok(stages.finish(scenario, options, asked, asked, false, source)),
        Err(e) if asked > 0.0 && e.exit_code() == 3 => e,
        Err(e) => return Err(e),
    };
    // Not a budget problem if nothing fits without one either.
    let at_zero = attempt(&scenario, 0.0, options, true)?;
    let (fits, stages) = budget::largest_fitting(asked, at_zero, |b| {
        attempt(&scenario, b, options, false).ok()
    });
    if scenario.robust.trade {
        return Ok(stages.finish(scenario, options, asked, fits, true, source));
    }
    let (i, radius) = stages
        .corridor_radius
        .iter()
        .copied()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, f64::INFINITY));
    Err(PlanError::Budget(BudgetError {
        asked_m: asked,
        fits_m: fits,
        waypoint: i + 1,
        at: stages.leader.p[i],
        // The radius there before the kept budget grew the walls.
        radius_m: radius + fits,
        cause: refused.to_string(),
    }))
}

/// What one planning attempt with a given budget produced.
struct Stages {
    leader: LeaderTrajectory,
    report: MilpReport,
    verified: Verified,
    corridor_radius: Vec<f64>,
    formation: FormationPlan,
    separation: f64,
    margin: FormationMargin,
}

impl Stages {
    fn finish(
        self,
        scenario: Scenario,
        options: &MilpOptions,
        asked: f64,
        kept: f64,
        traded: bool,
        source: &str,
    ) -> Planned {
        let budget = Budget {
            reserved: Reserved {
                asked_m: asked,
                kept_m: kept,
                traded,
                source: source.to_string(),
                separation_m: self.separation,
            },
            per_waypoint: budget::kept_per_waypoint(
                &self.formation.positions,
                &scenario.inflated_obstacles(),
                scenario.drones.min_separation,
            ),
        };
        Planned {
            basic: options.basic,
            scenario,
            leader: self.leader,
            report: self.report,
            verified: self.verified,
            corridor_radius: self.corridor_radius,
            formation: self.formation,
            budget,
            margin: self.margin,
        }
    }
}

/// The MILP, its check, the corridor and the formation with the walls
/// grown by `budget` (m) and pairs kept [`budget::separation`] apart. The
/// MILP keeps the d_safe the formation needs ([`margin`]); a path the
/// formation still refuses raises that bound, up to [`margin::MAX_RAISES`]
/// times. With `explain`, a refusal for the bound also solves without it,
/// to say what the best path keeps.
fn attempt(
    scenario: &Scenario,
    budget: f64,
    options: &MilpOptions,
    explain: bool,
) -> Result<Stages, PlanError> {
    let grown = scenario.with_walls_grown(budget);
    let separation = budget::separation(
        scenario.drones.min_separation,
        budget,
        crate::geometry::closest_pair(&scenario.drones.slots).map_or(f64::INFINITY, |p| p.2),
    );
    let needed = if options.basic {
        0.0
    } else {
        margin::needed(scenario, separation)
    };
    let mut used = needed;
    let mut raises = 0;
    loop {
        let bounded = MilpOptions {
            d_safe_min: used,
            ..options.clone()
        };
        let (leader, report) = match milp::solve(&grown, &bounded) {
            Ok(solved) => solved,
            Err(e @ (MilpError::Infeasible { .. } | MilpError::NoSolution { .. }))
                if used > 0.0 =>
            {
                let why = (scenario, &grown, options);
                let bound = FormationMargin {
                    needed_m: needed,
                    used_m: used,
                    raises,
                };
                return Err(margin_refusal(why, bound, separation, e, explain));
            }
            Err(e) => return Err(PlanError::Milp(e)),
        };
        let verified = verify(&grown, &leader).map_err(PlanError::Verify)?;
        let corridor_radius = corridor_radii(&leader.p, &grown.inflated_obstacles());
        match fit_formation(scenario, &leader, &corridor_radius, separation) {
            Ok(formation) => {
                return Ok(Stages {
                    leader,
                    report,
                    verified,
                    corridor_radius,
                    formation,
                    separation,
                    margin: FormationMargin {
                        needed_m: needed,
                        used_m: used,
                        raises,
                    },
                })
            }
            Err(e) if e.is_infeasible() && !options.basic && raises < margin::MAX_RAISES => {
                used = margin::raised(used, leader.d_safe, scenario, separation);
                raises += 1;
            }
            Err(e) => return Err(PlanError::Formation(e)),
        }
    }
}

/// The formation stage on the leader's path: squeezed into the corridor
/// less a margin (see `drones.lateral_margin`); plan.json keeps the radii.
fn fit_formation(
    scenario: &Scenario,
    leader: &LeaderTrajectory,
    corridor_radius: &[f64],
    separation: f64,
) -> Result<FormationPlan, FormationError> {
    let margin = scenario.drones.lateral_margin;
    let usable_radius: Vec<f64> = corridor_radius.iter().map(|r| r - margin).collect();
    let input = FormationInput {
        leader_p: &leader.p,
        leader_v: &leader.v,
        dt: leader.dt,
        arrival_step: leader.arrival_step,
        d_safe: leader.d_safe - margin,
        corridor_radius: &usable_radius,
        slots: &scenario.drones.slots,
        min_separation: separation,
        radius: scenario.drones.radius,
        max_longitudinal: scenario.drones.l_max(),
        v_max: scenario.limits.v_max,
        v_ref: None,
        margin_steps: formation::schedule::DEFAULT_MARGIN_STEPS,
        method: scenario.formation.method,
    };
    formation::plan(&input, &scenario.ga)
}

/// No path was found that keeps `bound.used_m`: a map that has no path at
/// all says so as the MILP does; otherwise the refusal names the
/// formation's need (and the raises behind the bound) and the margin the
/// best path without it keeps.
fn margin_refusal(
    (scenario, grown, options): (&Scenario, &Scenario, &MilpOptions),
    bound: FormationMargin,
    separation: f64,
    cause: MilpError,
    explain: bool,
) -> PlanError {
    let d = &scenario.drones;
    let threshold = margin::threshold(scenario, separation);
    let unbounded = if explain {
        let free = MilpOptions {
            d_safe_min: 0.0,
            ..options.clone()
        };
        match milp::solve(grown, &free) {
            Err(e) => return PlanError::Milp(e),
            Ok((leader, _)) => Some((
                leader.d_safe,
                formation::problem::capacity_of(
                    leader.d_safe - d.lateral_margin,
                    d.l_max(),
                    threshold,
                ),
            )),
        }
    } else {
        None
    };
    PlanError::Margin(MarginError {
        needed_m: bound.used_m,
        capacity: (bound.needed_m, bound.raises),
        drones: d.slots.len(),
        threshold,
        l_max: d.l_max(),
        lateral_margin: d.lateral_margin,
        cause: cause.to_string(),
        unbounded,
    })
}

/// Loads `path` and plans.
pub fn plan_file(path: &Path, options: &MilpOptions) -> Result<Planned, PlanError> {
    let scenario = Scenario::load(path).map_err(PlanError::Scenario)?;
    plan(scenario, options)
}

impl Planned {
    /// The plan.json content.
    pub fn plan_file(&self) -> PlanFile {
        let mut file = PlanFile::new(
            &self.scenario.name,
            self.basic,
            &self.leader,
            &self.report,
            &self.verified,
            self.corridor_radius.clone(),
        );
        file.formation = serde_json::to_value(&self.formation).ok();
        file.ga = self
            .formation
            .ga
            .as_ref()
            .and_then(|ga| serde_json::to_value(ga).ok());
        file.formation_search = Some(serde_json::json!({
            "method": self.formation.method.as_str(),
            "solve_s": self.formation.solve_s,
        }));
        file.robust = Some(self.budget.clone());
        file.formation_margin = (!self.basic).then_some(self.margin);
        file
    }

    /// The (h, l)-plane picture of S_k, G_k,min and the segments.
    pub fn formation_svg(&self) -> String {
        let f = &self.formation;
        formation::svg::hl_plane_svg(
            &f.slots,
            &f.narrowest,
            f.lateral_limit,
            f.max_longitudinal,
            f.separation_threshold,
        )
    }

    /// What `ground plan` writes, by file name: plan.json, plan.svg and
    /// formation.svg (`sitl run` writes the same beside its flight).
    pub fn output_files(&self) -> Result<Vec<(&'static str, String)>, PlanError> {
        let json = serde_json::to_string_pretty(&self.plan_file())
            .map_err(|e| PlanError::Output(format!("plan.json: {e}")))?;
        Ok(vec![
            ("plan.json", json),
            ("plan.svg", self.svg()),
            ("formation.svg", self.formation_svg()),
        ])
    }

    /// One plan per drone for the uplink.
    pub fn drone_plans(&self) -> Result<Vec<protocol::DronePlan>, crate::uplink::UplinkError> {
        crate::uplink::drone_plans(
            &self.scenario,
            &self.leader,
            &self.formation,
            self.budget.reserved.separation_m,
        )
    }

    /// The plan.svg content.
    pub fn svg(&self) -> String {
        let raw = self.scenario.raw_obstacles();
        let inflated = self.scenario.inflated_obstacles();
        render(&TopView {
            title: format!(
                "{} ({}): d_safe = {:.3} m, arrival at waypoint {} ({:.1} s)",
                self.scenario.name,
                if self.basic {
                    "basic MILP"
                } else {
                    "improved MILP"
                },
                self.leader.d_safe,
                self.leader.arrival_step,
                self.leader.arrival_time_s()
            ),
            raw: &raw,
            inflated: &inflated,
            leader: self.leader.p.iter().map(|p| [p[0], p[1]]).collect(),
            corridor_radius: &self.corridor_radius,
            tracks: (0..self.formation.slots.len())
                .map(|k| Track {
                    label: format!("drone {k} slot Ψ(G_k,i)"),
                    color: TRACK_COLORS[k % TRACK_COLORS.len()].to_string(),
                    points: self
                        .formation
                        .positions
                        .iter()
                        .map(|row| [row[k][0], row[k][1]])
                        .collect(),
                })
                .collect(),
            arrival: Some(self.leader.arrival_step - 1),
        })
    }

    /// One-paragraph summary for the terminal.
    pub fn summary(&self) -> String {
        let r = &self.report;
        format!(
            "status        {}\n\
             d_safe        {:.4} m\n\
             arrival       waypoint {} at {:.2} s\n\
             objective     {:.4}\n\
             mip gap       {:.2e}\n\
             binaries      {} ({}; textbook formulation: {})\n\
             bounds        d_safe ≤ {:.4} m ({} slices probed), {} arrival steps searched\n\
             {}\
             nodes         {}\n\
             model         {} columns, {} rows, built in {:.3} s\n\
             solve time    {:.3} s\n\
             verified      max speed {:.4} m/s, max accel {:.4} m/s², min clearance {:.4} m \
             (segments {:.4} m)\n{}{}",
            r.status.as_str(),
            self.leader.d_safe,
            self.leader.arrival_step,
            self.leader.arrival_time_s(),
            r.objective,
            r.mip_gap,
            r.binaries,
            r.obstacle_form,
            r.textbook_binaries,
            r.d_safe_upper,
            r.d_safe_slices,
            r.arrival_steps,
            self.margin_line(),
            r.nodes,
            r.cols,
            r.rows,
            r.build_s,
            r.solve_s,
            self.verified.max_speed,
            self.verified.max_accel,
            self.verified.min_waypoint_clearance,
            self.verified.min_segment_clearance,
            self.budget_line(),
            self.formation.summary(),
        )
    }

    /// The summary's line on the d_safe the formation asked for.
    fn margin_line(&self) -> String {
        let m = &self.margin;
        if self.basic {
            return String::new();
        }
        let raised = if m.raises > 0 {
            format!(
                "; the formation refused {} path(s) and it rose to {:.4} m",
                m.raises, m.used_m
            )
        } else {
            String::new()
        };
        format!(
            "margin        d_safe ≥ {:.4} m for the formation to fit{raised}\n",
            m.needed_m
        )
    }

    /// The summary's budget line; empty when none was asked for.
    fn budget_line(&self) -> String {
        let b = &self.budget.reserved;
        if b.asked_m == 0.0 {
            return String::new();
        }
        let least = |f: fn(&budget::Kept) -> f64| {
            let kept = &self.budget.per_waypoint;
            kept.iter().map(f).fold(f64::INFINITY, f64::min)
        };
        format!(
            "budget        tracking {:.3} m{} ({}): walls grown by it, pairs keep {:.3} m; \
             kept at the tightest waypoint {:.3} m from the walls, {:.3} m per drone on \
             separation\n",
            b.kept_m,
            if b.traded {
                format!(" (traded down from {:.3} m)", b.asked_m)
            } else {
                String::new()
            },
            b.source,
            b.separation_m,
            least(|k| k.wall_m),
            least(|k| k.pair_m),
        )
    }
}

/// Writes files into `dir` all or nothing: each is written to a temporary
/// name first and renamed only when every one was written.
pub fn write_outputs<C: AsRef<[u8]>>(
    dir: &Path,
    files: &[(&str, C)],
) -> Result<Vec<PathBuf>, PlanError> {
    let out = |e: std::io::Error, p: &Path| PlanError::Output(format!("{}: {e}", p.display()));
    std::fs::create_dir_all(dir).map_err(|e| out(e, dir))?;
    let mut staged = Vec::new();
    for (name, content) in files {
        let tmp = dir.join(format!(".{name}.partial"));
        if let Err(e) = std::fs::write(&tmp, content.as_ref()) {
            for (t, _) in &staged {
                let _ = std::fs::remove_file(t);
            }
            let _ = std::fs::remove_file(&tmp);
            return Err(out(e, &tmp));
        }
        staged.push((tmp, dir.join(name)));
    }
    let mut written = Vec::new();
    for (tmp, dest) in staged {
        std::fs::rename(&tmp, &dest).map_err(|e| out(e, &dest))?;
        written.push(dest);
    }
    Ok(written)
}
