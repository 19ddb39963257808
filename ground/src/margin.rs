//! The least d_safe the formation needs, which the leader's MILP plans with
//! (issue 32, item 3).
//!
//! The formation is squeezed at the narrowest point into the box
//! [−(d_safe − lateral margin), d_safe − lateral margin] × [0, l_max], its
//! drones kept the separation threshold apart. Below some width no
//! arrangement fits ([`least_half_width`], from the same capacity bound the
//! formation stage refuses with), so a path whose d_safe is under that width
//! plus the lateral margin can only be refused later. The MILP is asked for
//! at least that much instead, and where the formation still finds nothing
//! on the chosen path the bound is raised past that path's d_safe and the
//! MILP solved again, a few times, before giving up.

use std::fmt;

use serde::Serialize;

use crate::formation::problem::least_half_width;
use crate::scenario::Scenario;

/// How many times the bound is raised after the formation refused a path.
pub const MAX_RAISES: usize = 3;

/// Each raise lifts the bound this fraction of the separation threshold
/// beyond the refused path's d_safe.
pub const RAISE_FRACTION: f64 = 0.25;

/// Lateral room (m) the formation is left at least, beyond the lateral
/// margin, so that a single file still has a box to stand in.
const MIN_ROOM: f64 = 0.01;

/// plan.json's `formation_margin`: the bound the MILP planned with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FormationMargin {
    /// What the formation needs at least, from its capacity (m).
    pub needed_m: f64,
    /// The bound of the solve that was kept (m): `needed_m`, or higher
    /// after raises.
    pub used_m: f64,
    /// How many times the formation refused a path and the bound rose.
    pub raises: usize,
}

/// The distance the formation stage keeps between drones planned
/// `separation` apart: max(c, 2·r_u), as [`Problem::threshold`].
///
/// [`Problem::threshold`]: crate::formation::problem::Problem::threshold
pub fn threshold(scenario: &Scenario, separation: f64) -> f64 {
    separation.max(2.0 * scenario.drones.radius)
}

/// The least d_safe (m) at which a formation of the scenario's drones,
/// `separation` apart, can fit at the narrowest point.
pub fn needed(scenario: &Scenario, separation: f64) -> f64 {
    let d = &scenario.drones;
    let c = threshold(scenario, separation);
    d.lateral_margin + least_half_width(d.slots.len(), d.l_max(), c).max(MIN_ROOM)
}

/// The next bound after the formation refused a path that kept `d_safe`.
pub fn raised(used: f64, d_safe: f64, scenario: &Scenario, separation: f64) -> f64 {
    used.max(d_safe) + RAISE_FRACTION * threshold(scenario, separation)
}

/// No path keeps the margin the formation needs.
#[derive(Debug, Clone, PartialEq)]
pub struct MarginError {
    /// The bound asked for (m): what the capacity needs, or higher after
    /// raises.
    pub needed_m: f64,
    /// What the capacity alone needs (m), and how many paths the formation
    /// refused before the bound rose to `needed_m`.
    pub capacity: (f64, usize),
    /// Drones, separation threshold and l_max behind it.
    pub drones: usize,
    /// Separation threshold (m).
    pub threshold: f64,
    /// Longitudinal room (m).
    pub l_max: f64,
    /// The lateral margin (m).
    pub lateral_margin: f64,
    /// Why the MILP found no path with it.
    pub cause: String,
    /// d_safe of the plan without the bound (m), and how many drones the
    /// capacity bound admits on it; `None` where that was not solved (a
    /// probe of the tracking budget's search).
    pub unbounded: Option<(f64, usize)>,
}

impl fmt::Display for MarginError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let why = format!(
            "{} drones {:.3} m apart within {:.3} m along the path, plus drones.lateral_margin \
             {:.3} m",
            self.drones, self.threshold, self.l_max, self.lateral_margin
        );
        match self.capacity {
            (_, 0) => write!(
                f,
                "the formation needs d_safe ≥ {:.3} m ({why}), and no path keeping it was found: {}",
                self.needed_m, self.cause
            )?,
            (least, raises) => write!(
                f,
                "the formation refused {raises} path(s) that kept the d_safe ≥ {least:.3} m its \
                 capacity needs ({why}), so the MILP was asked for d_safe ≥ {:.3} m, and no path \
                 keeping it was found: {}",
                self.needed_m, self.cause
            )?,
        }
        match self.unbounded {
            Some((d_safe, fit)) => write!(
                f,
                "; without that bound the leader's best path keeps only d_safe = {d_safe:.3} m, \
                 where at most {fit} fit; widen the passage, use fewer drones, lengthen \
                 max_longitudinal or lower min_separation"
            ),
            None => Ok(()),
        }
    }
}

impl std::error::Error for MarginError {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::problem::Problem;

    /// Four drones 1 m apart within 2 m: a strip narrower than c lets
    /// consecutive drones advance √(c² − w²), so four need w ≥ √(1 − 4/9)
    /// = 0.745 m across; just under it the formation stage refuses, just
    /// over it the capacity admits them.
    #[test]
    fn the_half_width_is_where_the_capacity_admits_the_drones() {
        let w = least_half_width(4, 2.0, 1.0);
        let exact = (1.0f64 - 4.0 / 9.0).sqrt() / 2.0;
        assert!((w - exact).abs() < 1e-6, "{w} vs {exact}");
        let slots = vec![[-1.5, 0.0], [-0.5, 0.0], [0.5, 0.0], [1.5, 0.0]];
        assert!(Problem::new(slots.clone(), w - 1e-6, 2.0, 1.0, 0.16).is_err());
        assert!(Problem::new(slots, w + 1e-6, 2.0, 1.0, 0.16).is_ok());
        // Three fit in single file within 2 m.
        assert_eq!(least_half_width(3, 2.0, 1.0), 0.0);
    }

    /// A bound raised past what the capacity needs is not called the
    /// formation's need: the message says both, and why it rose.
    #[test]
    fn a_raised_bound_says_what_the_capacity_needs_and_why_it_rose() {
        let mut e = MarginError {
            needed_m: 0.473,
            capacity: (0.473, 0),
            drones: 4,
            threshold: 1.0,
            l_max: 2.0,
            lateral_margin: 0.1,
            cause: "the MILP is infeasible".into(),
            unbounded: None,
        };
        assert!(e
            .to_string()
            .starts_with("the formation needs d_safe ≥ 0.473 m (4 drones"));
        e.needed_m = 0.857;
        e.capacity.1 = 2;
        let text = e.to_string();
        assert!(
            text.starts_with("the formation refused 2 path(s) that kept the d_safe ≥ 0.473 m")
                && text.contains("so the MILP was asked for d_safe ≥ 0.857 m"),
            "{text}"
        );
    }
}
