//! The tracking budget (`[robust] tracking_m`, issue 29): how far a real
//! vehicle may stray from its trajectory, reserved by every stage.
//!
//! - The walls grow by the budget b for the MILP, the corridor and the
//!   formation, so every planned position keeps b from the inflated walls.
//! - Pairs keep c_d + 2·b, or the nominal slots' closest pair where that is
//!   less ([`separation`]): the formation stage and the schedule plan with
//!   it, and the QP's neighbour half-planes keep it.
//! - A budget fits when both hold. Where b does not fit, the planner
//!   bisects for the largest budget that does ([`largest_fitting`]) and
//!   refuses naming it, or plans with it when the scenario says
//!   `trade = true`. Walls and pairs share one b: walls grown by b with
//!   pairs left at c_d kept c_d in only a quarter of windy runs
//!   (docs/robustness.md), so a budget kept for the walls alone is not
//!   called kept.
//!
//! What was kept is measured again from the scheduled positions, per
//! waypoint ([`kept_per_waypoint`]), independently of how it was reserved.

use std::fmt;

use serde::Serialize;

use crate::geometry::Rect;

/// Budgets closer than this are not told apart by the bisection, m.
pub const BISECTION_RESOLUTION_M: f64 = 0.01;
/// Most plans the bisection runs (each a MILP and a formation search).
pub const MAX_BISECTION_PROBES: usize = 8;

/// The separation pairs keep with budget b: c_d + 2·b, never above the
/// nominal slots' closest pair (the shape every schedule starts from; a
/// shape drawn at 1.5 m is not asked for 1.9 m) nor below c_d.
pub fn separation(c_d: f64, budget: f64, nominal_closest: f64) -> f64 {
    (c_d + 2.0 * budget).min(nominal_closest).max(c_d)
}

/// The largest budget in [0, `asked`] for which `fits` holds, given that
/// it holds at 0 and not at `asked`: bisection to
/// [`BISECTION_RESOLUTION_M`], at most [`MAX_BISECTION_PROBES`] calls.
/// Returns the budget and what `fits` produced for it (`at_zero` when no
/// probe fitted).
pub fn largest_fitting<T>(
    asked: f64,
    at_zero: T,
    mut fits: impl FnMut(f64) -> Option<T>,
) -> (f64, T) {
    let (mut lo, mut hi) = (0.0, asked);
    let mut best = at_zero;
    for _ in 0..MAX_BISECTION_PROBES {
        if hi - lo <= BISECTION_RESOLUTION_M {
            break;
        }
        let mid = 0.5 * (lo + hi);
        match fits(mid) {
            Some(found) => {
                lo = mid;
                best = found;
            }
            None => hi = mid,
        }
    }
    (lo, best)
}

/// The budget asked for and the one a plan keeps (plan.json's `robust`
/// without its per-waypoint list; sweep.json's `budget`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reserved {
    /// `robust.tracking_m` as asked (0 when unset), m.
    pub asked_m: f64,
    /// The budget the walls were grown by, m: `asked_m`, or less when
    /// `traded`.
    pub kept_m: f64,
    /// True when `asked_m` did not fit and the plan keeps the largest
    /// budget that did (`robust.trade = true`).
    pub traded: bool,
    /// Where the budget came from: "scenario", "vehicle model <name>" or
    /// "none".
    pub source: String,
    /// The separation the formation and the QP's neighbour half-planes
    /// keep, m: c_d + 2·kept_m, or the nominal slots' closest pair if less.
    pub separation_m: f64,
}

/// plan.json's `robust`: the budget asked for, the one kept, and what the
/// scheduled positions keep at each waypoint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Budget {
    /// Asked for and kept.
    #[serde(flatten)]
    pub reserved: Reserved,
    /// Per waypoint, measured from the scheduled positions.
    pub per_waypoint: Vec<Kept>,
}

/// What one waypoint's scheduled positions keep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Kept {
    /// The least distance from a drone's position to an inflated obstacle
    /// (the scenario's inflation and radius, without the budget), m: the
    /// tracking error the walls can absorb there.
    pub wall_m: f64,
    /// Half of what the closest pair has beyond c_d, m: the tracking error
    /// per drone the separation can absorb there (infinite for one drone,
    /// written as null).
    pub pair_m: f64,
}

/// What each waypoint of `positions` (`[waypoint][drone]`, ENU m) keeps
/// from `inflated` (the scenario's inflated obstacles) and from c_d.
pub fn kept_per_waypoint(positions: &[Vec<[f64; 3]>], inflated: &[Rect], c_d: f64) -> Vec<Kept> {
    positions
        .iter()
        .map(|row| {
            let wall_m = row
                .iter()
                .flat_map(|p| inflated.iter().map(move |o| o.distance([p[0], p[1]])))
                .fold(f64::INFINITY, f64::min);
            let mut closest = f64::INFINITY;
            for a in 0..row.len() {
                for b in a + 1..row.len() {
                    let d = onboard::vec3::norm(onboard::vec3::sub(row[a], row[b]));
                    closest = closest.min(d);
                }
            }
            Kept {
                wall_m,
                pair_m: 0.5 * (closest - c_d),
            }
        })
        .collect()
}

/// Why a budget was refused (exit 3).
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetError {
    /// `robust.tracking_m`, m.
    pub asked_m: f64,
    /// The largest budget that fits, m (to [`BISECTION_RESOLUTION_M`]).
    pub fits_m: f64,
    /// The narrowest waypoint of the plan that fits (1-based).
    pub waypoint: usize,
    /// The leader there, ENU m.
    pub at: [f64; 3],
    /// The corridor radius there without any budget, m.
    pub radius_m: f64,
    /// Why the asked budget failed.
    pub cause: String,
}

impl fmt::Display for BudgetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "robust.tracking_m = {} m does not fit ({}); the narrowest point is waypoint {} at \
             ({:.2}, {:.2}, {:.2}), where the corridor radius is {:.3} m before any budget; the \
             largest budget that fits is {:.3} m (to {} m): lower robust.tracking_m, or set \
             robust.trade = true to plan with it",
            self.asked_m,
            self.cause,
            self.waypoint,
            self.at[0],
            self.at[1],
            self.at[2],
            self.radius_m,
            self.fits_m,
            BISECTION_RESOLUTION_M
        )
    }
}

impl std::error::Error for BudgetError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separation_is_c_d_plus_twice_the_budget_within_the_nominal_shape() {
        assert_eq!(separation(1.0, 0.0, 3.0), 1.0);
        assert_eq!(separation(1.0, 0.25, 3.0), 1.5);
        // Slots packed at 1.3 m: nothing above 1.3 can be kept at the start.
        assert_eq!(separation(1.0, 0.25, 1.3), 1.3);
        assert_eq!(separation(1.0, 0.25, 1.0), 1.0);
    }

    #[test]
    fn bisection_finds_the_edge_within_its_resolution_and_probe_count() {
        let mut probes = 0;
        let (b, found) = largest_fitting(1.0, -1.0, |b| {
            probes += 1;
            (b <= 0.37).then_some(b)
        });
        assert!(b <= 0.37 && 0.37 - b <= BISECTION_RESOLUTION_M, "{b}");
        assert_eq!(found, b);
        assert!(probes <= MAX_BISECTION_PROBES, "{probes}");
        // Nothing above zero fits: the zero result comes back.
        let (b, found) = largest_fitting(1.0, -1.0, |_| None::<f64>);
        assert_eq!((b, found), (0.0, -1.0));
    }

    #[test]
    fn kept_margins_are_measured_from_the_positions() {
        let wall = [Rect::new([0.0, 5.0], [10.0, 1.0])]; // y from 4 to 6
        let positions = vec![
            vec![[0.0, 0.0, 1.0], [1.5, 0.0, 1.0]],
            vec![[0.0, 3.0, 1.0], [1.2, 2.0, 1.0]],
        ];
        let kept = kept_per_waypoint(&positions, &wall, 1.0);
        assert!((kept[0].wall_m - 4.0).abs() < 1e-12);
        assert!((kept[0].pair_m - 0.25).abs() < 1e-12);
        assert!((kept[1].wall_m - 1.0).abs() < 1e-12);
        let d = 1.2f64.hypot(1.0);
        assert!((kept[1].pair_m - 0.5 * (d - 1.0)).abs() < 1e-12);
    }
}
