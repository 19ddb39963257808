//! What `sitl compare` produces: `compare.json`'s schema ([`CompareFile`],
//! one [`MethodRow`] per method of [`METHODS`]) and every method's flight
//! ([`Comparison`]). The runs ([`super`]) fill it; the writers
//! ([`super::output`], [`super::html`]) read it.

use serde::Serialize;

use super::score::Scores;
use crate::flight::{self, FlightFile};
use crate::result::Outcome;

/// The methods, in the table's order.
pub const METHODS: [&str; 4] = ["ours", "basic-milp", "vector-field", "dmpc"];

/// Compute time of one method.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ComputeTime {
    /// Planning before the flight (the ground's MILP and formation search), s;
    /// 0 for an online method.
    pub offline_s: f64,
    /// The onboard QP every drone solves once before the flight, largest
    /// over the drones, ms (null for an online method).
    pub onboard_once_ms: Option<f64>,
    /// Per control step per drone: mean over every drone's computing steps, ms
    /// (null for ours: the node samples its agreed trajectory).
    pub step_ms_mean: Option<f64>,
    /// The same, largest, ms.
    pub step_ms_max: Option<f64>,
    /// Computing steps timed, all drones.
    pub steps: usize,
}

/// One method's row.
#[derive(Debug, Clone, Serialize)]
pub struct MethodRow {
    /// `ours`, `basic-milp`, `vector-field` or `dmpc`.
    pub method: String,
    /// `flown`, or why it did not fly (`planning_failed`, the run's outcome).
    pub outcome: String,
    /// One line.
    pub message: String,
    /// The figures (null if nobody flew).
    pub scores: Option<Scores>,
    /// The run's typed outcome, where the real ground station ran it
    /// (`ours`, `basic-milp`); `None` for the online baselines and for a
    /// plan that failed. Not in compare.json (`outcome` says it there).
    #[serde(skip)]
    pub run: Option<Outcome>,
    /// Compute time.
    pub compute: ComputeTime,
    /// Wall time of the method's run, s.
    pub wall_s: f64,
}

/// compare.json.
#[derive(Debug, Clone, Serialize)]
pub struct CompareFile {
    /// Format version.
    pub format: u32,
    /// Scenario name.
    pub scenario: String,
    /// The network every method flew over.
    pub network: flight::NetworkInfo,
    /// Setpoint rate, Hz.
    pub setpoint_hz: f64,
    /// The rows, in [`METHODS`] order.
    pub methods: Vec<MethodRow>,
    /// The paper's figures (its own corridor, not this scenario).
    pub paper: PaperRow,
    /// The baselines' gains.
    pub gains: GainsInfo,
}

/// The paper's table.
#[derive(Debug, Clone, Serialize)]
pub struct PaperRow {
    /// Vector field, m² and s.
    pub vector_field: (f64, f64),
    /// Distributed MPC, m² and s.
    pub dmpc: (f64, f64),
    /// Its method, m² and s.
    pub ours: (f64, f64),
}

/// The gains the baselines flew with.
#[derive(Debug, Clone, Serialize)]
pub struct GainsInfo {
    /// Vector field: k_f, k_o, r_s, k_n, r_n, k_v.
    pub vector_field: [f64; 6],
    /// DMPC: horizon, step, w_track, w_terminal, w_vel, w_accel, w_jerk, obstacle margin, slack weight.
    pub dmpc: [f64; 9],
    /// The leader guide's cruise speed, m/s.
    pub guide_speed: f64,
}

/// Everything a comparison produced.
pub struct Comparison {
    /// compare.json.
    pub file: CompareFile,
    /// Every method's flight.json content, in [`METHODS`] order (none for a
    /// method whose planning failed).
    pub flights: Vec<Option<FlightFile>>,
}

impl Comparison {
    /// The process exit code of `sitl compare`: our pipeline's outcome as
    /// `sitl run` maps it ([`Outcome::exit_code`]); 0 when it flew. The
    /// baselines' rows do not change it.
    pub fn exit_code(&self) -> i32 {
        exit_code(&self.file.methods)
    }
}

/// [`Comparison::exit_code`] of these rows (`ours` first).
pub(super) fn exit_code(rows: &[MethodRow]) -> i32 {
    rows.first()
        .and_then(|ours| ours.run.as_ref())
        .map_or(0, Outcome::exit_code)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, run: Option<Outcome>) -> MethodRow {
        MethodRow {
            method: method.into(),
            outcome: run.as_ref().map_or("flown", Outcome::as_str).into(),
            message: String::new(),
            scores: None,
            run,
            compute: ComputeTime {
                offline_s: 0.0,
                onboard_once_ms: None,
                step_ms_mean: None,
                step_ms_max: None,
                steps: 0,
            },
            wall_s: 0.0,
        }
    }

    #[test]
    fn the_exit_code_is_ours_as_sitl_run_maps_it() {
        let why = || vec![(1, "flying another plan".to_string())];
        for (ours, code) in [
            (Outcome::Flown, 0),
            (Outcome::UplinkFailed(vec![0]), 6),
            (Outcome::NegotiationFailed(why()), 7),
            (Outcome::LaunchFailed(vec![2]), 8),
            (Outcome::Refused(why()), 9),
            (Outcome::Aborted("operator".into()), 10),
            (Outcome::Lost(vec![2]), 13),
        ] {
            assert_eq!(ours.exit_code(), code, "{ours:?}");
            let rows = [
                row("ours", Some(ours.clone())),
                row("basic-milp", Some(Outcome::Refused(why()))),
                row("vector-field", None),
            ];
            assert_eq!(exit_code(&rows), code, "{ours:?}");
        }
    }
}
