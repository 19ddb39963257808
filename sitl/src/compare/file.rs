//! What `sitl compare` produces: `compare.json`'s schema ([`CompareFile`],
//! one [`MethodRow`] per method of [`METHODS`]) and every method's flight
//! ([`Comparison`]). The runs ([`super`]) fill it; the writers
//! ([`super::output`], [`super::html`]) read it.

use serde::Serialize;

use super::score::Scores;
use crate::flight::{self, FlightFile};
use crate::result::Outcome;

/// The methods, in the table's order.
pub const METHODS: [&str; 5] = ["ours", "basic-milp", "vector-field", "dmpc", "dmpc-soft"];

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
    /// Which rows win each column.
    pub winners: Winners,
}

/// Which rows win each column, among the rows that flew: every row tied
/// for the best value (empty when no row has a value). `safe_*` only
/// count rows with 0 penetrations of the inflated obstacles and 0
/// collisions, the rows whose figures a user could fly.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Winners {
    /// Lowest cumulative formation error.
    pub formation_error_m2: Vec<String>,
    /// Lowest cumulative formation error among the safe rows.
    pub safe_formation_error_m2: Vec<String>,
    /// Earliest arrival (rows that arrived).
    pub arrival_s: Vec<String>,
    /// Earliest arrival among the safe rows.
    pub safe_arrival_s: Vec<String>,
    /// Fewest penetrations of the inflated obstacles.
    pub penetrations: Vec<String>,
    /// Fewest collisions.
    pub collisions: Vec<String>,
    /// Largest clearance from the inflated obstacles.
    pub min_clearance_inflated_m: Vec<String>,
}

impl Winners {
    /// The winners of `rows`.
    pub fn of(rows: &[MethodRow]) -> Winners {
        let scored: Vec<(&str, &Scores)> = rows
            .iter()
            .filter_map(|r| r.scores.as_ref().map(|s| (r.method.as_str(), s)))
            .collect();
        let safe = |s: &Scores| s.penetrations == 0 && s.collisions == 0;
        // The rows whose `key` is least (`None`: the row does not compete).
        let best = |only_safe: bool, key: &dyn Fn(&Scores) -> Option<f64>| -> Vec<String> {
            let keyed: Vec<(&str, f64)> = scored
                .iter()
                .filter(|(_, s)| !only_safe || safe(s))
                .filter_map(|(m, s)| key(s).filter(|v| v.is_finite()).map(|v| (*m, v)))
                .collect();
            let Some(low) = keyed.iter().map(|k| k.1).reduce(f64::min) else {
                return Vec::new();
            };
            keyed
                .iter()
                .filter(|k| k.1 == low)
                .map(|k| k.0.to_string())
                .collect()
        };
        Winners {
            formation_error_m2: best(false, &|s| Some(s.formation_error_m2)),
            safe_formation_error_m2: best(true, &|s| Some(s.formation_error_m2)),
            arrival_s: best(false, &|s| s.arrival_s),
            safe_arrival_s: best(true, &|s| s.arrival_s),
            penetrations: best(false, &|s| Some(s.penetrations as f64)),
            collisions: best(false, &|s| Some(s.collisions as f64)),
            min_clearance_inflated_m: best(false, &|s| Some(-s.min_clearance_inflated_m)),
        }
    }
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
    /// DMPC: horizon, step, w_track, w_terminal, w_vel, w_accel, w_jerk,
    /// obstacle margin (soft rows), slack weight, obstacle margin (hard rows).
    pub dmpc: [f64; 10],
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

    fn scored(method: &str, error: f64, arrival: Option<f64>, pen: usize, col: usize) -> MethodRow {
        let mut r = row(method, None);
        r.scores = Some(Scores {
            formation_error_m2: error,
            formation_error_samples: 100,
            arrival_s: arrival,
            leader_arrival_s: arrival,
            min_clearance_inflated_m: if pen > 0 { -0.04 } else { 0.05 },
            min_clearance_raw_m: 0.2,
            penetrations: pen,
            min_inter_drone_m: 1.5,
            collisions: col,
            max_speed: 3.0,
            max_accel: 0.4,
            flown_s: 12.0,
        });
        r
    }

    #[test]
    fn the_safe_columns_leave_out_rows_that_enter_the_inflation_or_collide() {
        let rows = [
            scored("ours", 38.4, Some(12.0), 0, 0),
            scored("penetrating", 20.8, Some(11.5), 6, 0),
            scored("colliding", 10.0, Some(11.0), 0, 2),
            scored("hard", 25.2, Some(12.0), 0, 0),
            scored("never-arrived", 30.0, None, 0, 0),
            row("unflown", None),
        ];
        let w = Winners::of(&rows);
        assert_eq!(w.formation_error_m2, ["colliding"]);
        assert_eq!(w.safe_formation_error_m2, ["hard"]);
        assert_eq!(w.arrival_s, ["colliding"]);
        // A tie names both.
        assert_eq!(w.safe_arrival_s, ["ours", "hard"]);
        assert_eq!(
            w.penetrations,
            ["ours", "colliding", "hard", "never-arrived"]
        );
        assert_eq!(
            w.collisions,
            ["ours", "penetrating", "hard", "never-arrived"]
        );
        assert_eq!(
            w.min_clearance_inflated_m,
            ["ours", "colliding", "hard", "never-arrived"]
        );
        assert_eq!(
            Winners::of(&[row("unflown", None)]).safe_formation_error_m2,
            Vec::<String>::new()
        );
    }
}
