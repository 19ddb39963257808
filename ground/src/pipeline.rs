//! The `ground plan` pipeline: scenario → MILP → verification → corridor →
//! output files, with every failure mapped to an exit code.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::corridor::corridor_radii;
use crate::formation::{self, FormationError, FormationInput, FormationPlan};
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

/// Runs the planning steps for a loaded scenario.
pub fn plan(scenario: Scenario, options: &MilpOptions) -> Result<Planned, PlanError> {
    let (leader, report) = milp::solve(&scenario, options).map_err(PlanError::Milp)?;
    let verified = verify(&scenario, &leader).map_err(PlanError::Verify)?;
    let corridor_radius = corridor_radii(&leader.p, &scenario.inflated_obstacles());
    // The formation is squeezed into the corridor less a margin (see
    // `drones.lateral_margin`); plan.json keeps the true radii.
    let margin = scenario.drones.lateral_margin;
    let usable_radius: Vec<f64> = corridor_radius.iter().map(|r| r - margin).collect();
    let formation = formation::plan(
        &FormationInput {
            leader_p: &leader.p,
            leader_v: &leader.v,
            dt: leader.dt,
            arrival_step: leader.arrival_step,
            d_safe: leader.d_safe - margin,
            corridor_radius: &usable_radius,
            slots: &scenario.drones.slots,
            min_separation: scenario.drones.min_separation,
            radius: scenario.drones.radius,
            max_longitudinal: scenario.drones.l_max(),
            v_max: scenario.limits.v_max,
            v_ref: None,
            margin_steps: formation::schedule::DEFAULT_MARGIN_STEPS,
            method: scenario.formation.method,
        },
        &scenario.ga,
    )
    .map_err(PlanError::Formation)?;
    Ok(Planned {
        scenario,
        basic: options.basic,
        leader,
        report,
        verified,
        corridor_radius,
        formation,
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
        crate::uplink::drone_plans(&self.scenario, &self.leader, &self.formation)
    }

    /// The plan.svg content.
    pub fn svg(&self) -> String {
        let raw: Vec<_> = self.scenario.obstacles.iter().map(|o| o.raw()).collect();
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
             nodes         {}\n\
             model         {} columns, {} rows, built in {:.3} s\n\
             solve time    {:.3} s\n\
             verified      max speed {:.4} m/s, max accel {:.4} m/s², min clearance {:.4} m \
             (segments {:.4} m)\n{}",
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
            r.nodes,
            r.cols,
            r.rows,
            r.build_s,
            r.solve_s,
            self.verified.max_speed,
            self.verified.max_accel,
            self.verified.min_waypoint_clearance,
            self.verified.min_segment_clearance,
            self.formation.summary(),
        )
    }
}

/// Writes files into `dir` all or nothing: each is written to a temporary
/// name first and renamed only when every one was written.
pub fn write_outputs(dir: &Path, files: &[(&str, String)]) -> Result<Vec<PathBuf>, PlanError> {
    let out = |e: std::io::Error, p: &Path| PlanError::Output(format!("{}: {e}", p.display()));
    std::fs::create_dir_all(dir).map_err(|e| out(e, dir))?;
    let mut staged = Vec::new();
    for (name, content) in files {
        let tmp = dir.join(format!(".{name}.partial"));
        if let Err(e) = std::fs::write(&tmp, content) {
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
