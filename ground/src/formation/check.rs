//! Independent acceptance test of a configuration G_k,min.
//!
//! The search's answer is never handed on untested: this module recomputes,
//! from the configuration alone, everything that makes it safe (lateral and
//! longitudinal bounds, pairwise distances of the G_k,min, pairwise distances
//! of the segments E_k) and says which rule fails, with the numbers.

use std::fmt;

use onboard::geometry::{distance_2d, segment_segment_distance_2d};

use super::problem::{Problem, TOLERANCE};

/// What a configuration that passed the check looks like.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckReport {
    /// max_k |G_k,min,h| (m).
    pub max_lateral: f64,
    /// Smallest distance between two G_k,min (m); `None` for one drone.
    pub min_pair_distance: Option<f64>,
    /// Smallest distance between two segments E_k (m); `None` for one drone.
    pub min_segment_distance: Option<f64>,
    /// λ(E_k, E_k') for every pair: K × K, symmetric, 0 on the diagonal.
    pub segment_distance: Vec<Vec<f64>>,
}

/// The first rule a configuration breaks.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckError {
    /// Not one G per slot.
    WrongCount {
        /// Number of slots.
        expected: usize,
        /// Number of G_k,min given.
        got: usize,
    },
    /// A coordinate is NaN or infinite.
    NonFinite {
        /// The drone (0-based).
        drone: usize,
    },
    /// |h| > d_safe.
    Lateral {
        /// The drone.
        drone: usize,
        /// Its lateral offset (m).
        h: f64,
        /// The limit (m).
        d_safe: f64,
    },
    /// l outside [0, l_max].
    Longitudinal {
        /// The drone.
        drone: usize,
        /// Its longitudinal offset (m).
        l: f64,
        /// The limit (m).
        l_max: f64,
    },
    /// Two G_k,min closer than c_d.
    TooClose {
        /// First drone.
        a: usize,
        /// Second drone.
        b: usize,
        /// Their distance (m).
        distance: f64,
        /// c_d (m).
        min_separation: f64,
    },
    /// Two segments closer than the threshold (crossing segments are 0 apart).
    SegmentsTooClose {
        /// First drone.
        a: usize,
        /// Second drone.
        b: usize,
        /// λ(E_a, E_b) (m).
        distance: f64,
        /// The separation threshold (m).
        threshold: f64,
    },
}

impl fmt::Display for CheckError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::WrongCount { expected, got } => {
                write!(f, "{got} narrowest-point slots for {expected} drones")
            }
            Self::NonFinite { drone } => write!(f, "drone {drone}: non-finite slot"),
            Self::Lateral { drone, h, d_safe } => write!(
                f,
                "drone {drone}: lateral offset |h| = {:.4} m exceeds d_safe = {d_safe:.4} m",
                h.abs()
            ),
            Self::Longitudinal { drone, l, l_max } => write!(
                f,
                "drone {drone}: longitudinal offset l = {l:.4} m is outside [0, {l_max:.4}] m"
            ),
            Self::TooClose {
                a,
                b,
                distance,
                min_separation,
            } => write!(
                f,
                "drones {a} and {b} are {distance:.4} m apart at the narrowest point, \
                 less than min_separation = {min_separation:.4} m"
            ),
            Self::SegmentsTooClose {
                a,
                b,
                distance,
                threshold,
            } => write!(
                f,
                "the transformation segments of drones {a} and {b} come {distance:.4} m close{}, \
                 less than the separation threshold {threshold:.4} m",
                if distance == 0.0 { " (they cross)" } else { "" }
            ),
        }
    }
}

impl std::error::Error for CheckError {}

/// Checks `narrowest` (G_k,min, one per slot) against `problem`.
pub fn check_configuration(
    problem: &Problem,
    narrowest: &[[f64; 2]],
) -> Result<CheckReport, CheckError> {
    let slots = problem.slots();
    if narrowest.len() != slots.len() {
        return Err(CheckError::WrongCount {
            expected: slots.len(),
            got: narrowest.len(),
        });
    }
    let mut max_lateral: f64 = 0.0;
    for (drone, g) in narrowest.iter().enumerate() {
        if !(g[0].is_finite() && g[1].is_finite()) {
            return Err(CheckError::NonFinite { drone });
        }
        if g[0].abs() > problem.d_safe() + TOLERANCE {
            return Err(CheckError::Lateral {
                drone,
                h: g[0],
                d_safe: problem.d_safe(),
            });
        }
        if g[1] < -TOLERANCE || g[1] > problem.l_max() + TOLERANCE {
            return Err(CheckError::Longitudinal {
                drone,
                l: g[1],
                l_max: problem.l_max(),
            });
        }
        max_lateral = max_lateral.max(g[0].abs());
    }
    let k = slots.len();
    let mut min_pair: Option<f64> = None;
    for a in 0..k {
        for b in a + 1..k {
            let distance = distance_2d(narrowest[a], narrowest[b]);
            if distance < problem.min_separation() - TOLERANCE {
                return Err(CheckError::TooClose {
                    a,
                    b,
                    distance,
                    min_separation: problem.min_separation(),
                });
            }
            min_pair = Some(min_pair.map_or(distance, |m| m.min(distance)));
        }
    }
    let threshold = problem.threshold();
    let mut matrix = vec![vec![0.0; k]; k];
    let mut min_segment: Option<f64> = None;
    for a in 0..k {
        for b in a + 1..k {
            let distance =
                segment_segment_distance_2d(slots[a], narrowest[a], slots[b], narrowest[b]);
            if distance < threshold - TOLERANCE {
                return Err(CheckError::SegmentsTooClose {
                    a,
                    b,
                    distance,
                    threshold,
                });
            }
            matrix[a][b] = distance;
            matrix[b][a] = distance;
            min_segment = Some(min_segment.map_or(distance, |m| m.min(distance)));
        }
    }
    Ok(CheckReport {
        max_lateral,
        min_pair_distance: min_pair,
        min_segment_distance: min_segment,
        segment_distance: matrix,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(d_safe: f64) -> Problem {
        Problem::new(
            vec![[-2.0, 2.0], [-2.0, 0.0], [2.0, 0.0], [2.0, 2.0]],
            d_safe,
            2.0,
            1.0,
            0.16,
        )
        .unwrap()
    }

    #[test]
    fn accepts_the_seed_configuration() {
        let p = paper(0.88);
        let g = [[-0.88, 2.0], [-0.88, 0.0], [0.84, 0.0], [0.84, 2.0]];
        let report = check_configuration(&p, &g).unwrap();
        assert_eq!(report.max_lateral, 0.88);
        assert!((report.min_pair_distance.unwrap() - 1.72).abs() < 1e-12);
        assert!((report.min_segment_distance.unwrap() - 1.72).abs() < 1e-12);
        assert_eq!(report.segment_distance[1][0], 2.0);
        assert_eq!(report.segment_distance[0][1], 2.0);
        assert_eq!(report.segment_distance[2][2], 0.0);
    }

    #[test]
    fn rejects_a_drone_outside_the_lateral_limit() {
        let p = paper(0.88);
        let g = [[-0.88, 2.0], [-0.95, 0.0], [0.84, 0.0], [0.84, 2.0]];
        let e = check_configuration(&p, &g).unwrap_err();
        assert_eq!(
            e,
            CheckError::Lateral {
                drone: 1,
                h: -0.95,
                d_safe: 0.88
            }
        );
        assert!(
            e.to_string().contains("0.9500 m exceeds d_safe = 0.8800"),
            "{e}"
        );
    }

    #[test]
    fn rejects_a_drone_outside_the_longitudinal_room() {
        let p = paper(0.88);
        let g = [[-0.88, 2.3], [-0.88, 0.0], [0.84, 0.0], [0.84, 2.0]];
        assert!(matches!(
            check_configuration(&p, &g).unwrap_err(),
            CheckError::Longitudinal { drone: 0, .. }
        ));
    }

    #[test]
    fn rejects_a_too_close_pair() {
        let p = paper(0.88);
        let g = [[-0.88, 2.0], [-0.3, 0.0], [0.3, 0.0], [0.84, 2.0]];
        let e = check_configuration(&p, &g).unwrap_err();
        match e {
            CheckError::TooClose { a, b, distance, .. } => {
                assert_eq!((a, b), (1, 2));
                assert!((distance - 0.6).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn rejects_crossing_segments_even_when_the_endpoints_are_apart() {
        // Drones swap sides: endpoints far apart, but the segments cross.
        let p = Problem::new(vec![[-1.0, 0.0], [1.0, 0.0]], 0.88, 2.0, 1.0, 0.16).unwrap();
        let g = [[0.8, 1.5], [-0.8, 1.5]];
        let e = check_configuration(&p, &g).unwrap_err();
        assert_eq!(
            e,
            CheckError::SegmentsTooClose {
                a: 0,
                b: 1,
                distance: 0.0,
                threshold: 1.0
            }
        );
        assert!(e.to_string().contains("(they cross)"));
    }

    #[test]
    fn rejects_segments_that_pass_too_close() {
        // Endpoints fine, but drone 0's path passes 0.5 m from drone 1's slot.
        let p = Problem::new(vec![[-3.0, 0.5], [0.0, 0.0]], 3.0, 2.0, 1.0, 0.16).unwrap();
        let g = [[2.0, 0.5], [0.0, 0.0]];
        assert!(matches!(
            check_configuration(&p, &g).unwrap_err(),
            CheckError::SegmentsTooClose { a: 0, b: 1, distance, .. } if (distance - 0.5).abs() < 1e-12
        ));
    }

    #[test]
    fn rejects_wrong_counts_and_non_finite_values() {
        let p = paper(0.88);
        assert_eq!(
            check_configuration(&p, &[[0.0, 0.0]]).unwrap_err(),
            CheckError::WrongCount {
                expected: 4,
                got: 1
            }
        );
        let g = [[-0.88, 2.0], [-0.88, f64::NAN], [0.84, 0.0], [0.84, 2.0]];
        assert_eq!(
            check_configuration(&p, &g).unwrap_err(),
            CheckError::NonFinite { drone: 1 }
        );
    }
}
