//! Independent check of the schedule's Cartesian targets: every pair of
//! drones at least c_d apart at every waypoint and between waypoints.
//!
//! It reads only `positions` (Ψ(G_k,i) at t_i, what `plan.json` calls
//! `formation.positions`) and c_d; nothing of the search, the assignment or
//! the schedule. Between waypoints i and i+1 each target moves linearly, so
//! the difference of two targets moves linearly too, and its smallest norm
//! over the interval is the distance from the origin to a segment: exact,
//! not sampled. Distances are horizontal (x, y): the onboard inter-drone
//! constraints are horizontal, and ignoring altitude can only make a pair
//! look closer.

use std::fmt;

use serde::Serialize;

/// The closest approach of any pair over the schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Closest {
    /// Horizontal distance (m).
    pub distance: f64,
    /// Interval i (from waypoint i to i+1, 0-based; the last waypoint's own
    /// index when there is a single waypoint).
    pub interval: usize,
    /// Fraction of the interval at which it happens, in [0, 1].
    pub at: f64,
    /// First drone.
    pub a: usize,
    /// Second drone.
    pub b: usize,
}

/// Why the schedule's targets are unsafe or unusable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SeparationError {
    /// Rows of different lengths, or a non-finite coordinate.
    Malformed {
        /// The waypoint.
        waypoint: usize,
    },
    /// Two targets come closer than c_d.
    TooClose {
        /// Where.
        closest: Closest,
        /// c_d (m).
        min_separation: f64,
    },
}

impl fmt::Display for SeparationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Malformed { waypoint } => {
                write!(f, "formation.positions is malformed at waypoint {waypoint}")
            }
            Self::TooClose {
                closest: c,
                min_separation,
            } => write!(
                f,
                "the scheduled targets of drones {} and {} come {:.4} m close between \
                 waypoints {} and {} (at {:.0} % of the interval), less than c_d = \
                 {min_separation:.4} m",
                c.a,
                c.b,
                c.distance,
                c.interval,
                c.interval + 1,
                100.0 * c.at
            ),
        }
    }
}

impl std::error::Error for SeparationError {}

/// The closest approach over the schedule; `None` with fewer than two
/// drones. `positions[i][k]` = [x, y, z] of drone k at waypoint i.
pub fn closest_approach(positions: &[Vec<[f64; 3]>]) -> Result<Option<Closest>, SeparationError> {
    let drones = positions.first().map_or(0, Vec::len);
    for (waypoint, row) in positions.iter().enumerate() {
        if row.len() != drones || row.iter().flatten().any(|x| !x.is_finite()) {
            return Err(SeparationError::Malformed { waypoint });
        }
    }
    let mut best: Option<Closest> = None;
    let mut consider = |c: Closest| {
        if best.is_none_or(|b| c.distance < b.distance) {
            best = Some(c);
        }
    };
    let relative =
        |row: &[[f64; 3]], a: usize, b: usize| [row[a][0] - row[b][0], row[a][1] - row[b][1]];
    if positions.len() == 1 {
        for a in 0..drones {
            for b in a + 1..drones {
                let r = relative(&positions[0], a, b);
                consider(Closest {
                    distance: r[0].hypot(r[1]),
                    interval: 0,
                    at: 0.0,
                    a,
                    b,
                });
            }
        }
    }
    for (interval, pair) in positions.windows(2).enumerate() {
        for a in 0..drones {
            for b in a + 1..drones {
                let r0 = relative(&pair[0], a, b);
                let r1 = relative(&pair[1], a, b);
                let (distance, at) = least_norm(r0, r1);
                consider(Closest {
                    distance,
                    interval,
                    at,
                    a,
                    b,
                });
            }
        }
    }
    Ok(best)
}

/// Checks that no pair comes closer than `min_separation` (c_d, m; 1e-9 m
/// of rounding allowed) and returns the closest approach.
pub fn check(
    positions: &[Vec<[f64; 3]>],
    min_separation: f64,
) -> Result<Option<Closest>, SeparationError> {
    let closest = closest_approach(positions)?;
    match closest {
        Some(c) if c.distance < min_separation - super::problem::TOLERANCE => {
            Err(SeparationError::TooClose {
                closest: c,
                min_separation,
            })
        }
        other => Ok(other),
    }
}

/// min over τ ∈ [0, 1] of ‖r0 + τ(r1 − r0)‖, and the τ where it is reached.
fn least_norm(r0: [f64; 2], r1: [f64; 2]) -> (f64, f64) {
    let d = [r1[0] - r0[0], r1[1] - r0[1]];
    let dd = d[0] * d[0] + d[1] * d[1];
    let tau = if dd > 0.0 {
        (-(r0[0] * d[0] + r0[1] * d[1]) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let p = [r0[0] + tau * d[0], r0[1] + tau * d[1]];
    (p[0].hypot(p[1]), tau)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_crossing_between_waypoints_that_samples_miss() {
        // Two drones swap sides between waypoints: 2 m apart at both ends,
        // 0 m in the middle.
        let p = vec![
            vec![[-1.0, 0.0, 2.0], [1.0, 0.0, 2.0]],
            vec![[1.0, 1.0, 2.0], [-1.0, 1.0, 2.0]],
        ];
        let e = check(&p, 1.0).unwrap_err();
        match e {
            SeparationError::TooClose { closest, .. } => {
                assert_eq!((closest.a, closest.b, closest.interval), (0, 1, 0));
                assert!(closest.distance.abs() < 1e-12);
                assert!((closest.at - 0.5).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        assert!(e.to_string().contains("between waypoints 0 and 1"), "{e}");
    }

    #[test]
    fn parallel_motion_keeps_its_distance_and_altitude_is_ignored() {
        let p = vec![
            vec![[0.0, 0.0, 0.0], [1.5, 0.0, 9.0]],
            vec![[0.0, 3.0, 0.0], [1.5, 3.0, 9.0]],
            vec![[0.0, 6.0, 0.0], [1.2, 6.0, 9.0]],
        ];
        let c = check(&p, 1.0).unwrap().unwrap();
        assert!((c.distance - 1.2).abs() < 1e-12);
        assert_eq!((c.interval, c.at), (1, 1.0));
        assert!(check(&p, 1.3).is_err());
        assert_eq!(check(&p[..1], 1.0).unwrap().unwrap().distance, 1.5);
        assert_eq!(check(&[vec![[0.0; 3]]], 1.0).unwrap(), None);
        let bad = vec![vec![[0.0; 3], [1.0; 3]], vec![[0.0; 3]]];
        assert_eq!(
            check(&bad, 1.0).unwrap_err(),
            SeparationError::Malformed { waypoint: 1 }
        );
    }
}
