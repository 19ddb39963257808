//! The formation search problem at the narrowest point, validated once.
//!
//! Drones k = 0..K have slots S_k = [h, l] (Frenet frame, m). A configuration
//! G_k,min is acceptable when every G_k,min lies in the box
//! [−d_safe, d_safe] × [0, l_max] and every pair of transformation segments
//! E_k = S_k→G_k,min stays at least the separation threshold apart. The
//! threshold is max(c_d, 2·r_u): c_d is a centre-to-centre distance, and two
//! drones can never be closer than their diameter.

use std::fmt;

use onboard::geometry::distance_2d;

/// Distances within this much (m) of a limit count as meeting it, so that a
/// configuration placed exactly on a limit is not rejected for rounding.
pub const TOLERANCE: f64 = 1e-9;

/// A validated formation search problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    slots: Vec<[f64; 2]>,
    d_safe: f64,
    l_max: f64,
    min_separation: f64,
    radius: f64,
}

/// Why a formation search problem is not well posed.
#[derive(Debug, Clone, PartialEq)]
pub enum ProblemError {
    /// No slots: nothing to search.
    NoSlots,
    /// A number is NaN or infinite.
    NonFinite {
        /// Which input.
        field: &'static str,
    },
    /// A number is outside its range.
    OutOfRange {
        /// Which input.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// Two slots of the initial formation are already closer than the
    /// separation threshold; every segment starts at its slot, so no
    /// configuration can separate them.
    SlotsTooClose {
        /// First drone (0-based).
        a: usize,
        /// Second drone.
        b: usize,
        /// Their distance (m).
        distance: f64,
        /// The separation threshold (m).
        threshold: f64,
    },
    /// More drones than can possibly fit in the box with the separation.
    TooManyDrones {
        /// Number of drones.
        drones: usize,
        /// Upper bound on how many fit.
        capacity: usize,
        /// Box width 2·d_safe (m).
        width: f64,
        /// Box length l_max (m).
        length: f64,
        /// Separation threshold (m).
        threshold: f64,
    },
}

impl fmt::Display for ProblemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoSlots => write!(f, "the formation has no slots"),
            Self::NonFinite { field } => write!(f, "{field} is not a finite number"),
            Self::OutOfRange { field, value, rule } => {
                write!(f, "{field} = {value}: {rule}")
            }
            Self::SlotsTooClose {
                a,
                b,
                distance,
                threshold,
            } => write!(
                f,
                "slots {a} and {b} are {distance:.3} m apart, less than the separation \
                 threshold {threshold:.3} m: the initial formation itself is unsafe"
            ),
            Self::TooManyDrones {
                drones,
                capacity,
                width,
                length,
                threshold,
            } => write!(
                f,
                "{drones} drones cannot fit at the narrowest point: the box is {width:.3} m wide \
                 (2·d_safe) and {length:.3} m long (l_max), and with {threshold:.3} m between \
                 drones at most {capacity} fit; widen the corridor, lengthen \
                 max_longitudinal or use fewer drones"
            ),
        }
    }
}

impl std::error::Error for ProblemError {}

impl Problem {
    /// Validates the inputs: `slots` S_k = [h, l] (m), the lateral limit
    /// `d_safe` (m, > 0), the longitudinal room `l_max` (m, ≥ 0), the
    /// minimum centre distance `min_separation` c_d (m, > 0) and the drone
    /// radius r_u (m, ≥ 0).
    pub fn new(
        slots: Vec<[f64; 2]>,
        d_safe: f64,
        l_max: f64,
        min_separation: f64,
        radius: f64,
    ) -> Result<Self, ProblemError> {
        if slots.is_empty() {
            return Err(ProblemError::NoSlots);
        }
        if slots.iter().flatten().any(|x| !x.is_finite()) {
            return Err(ProblemError::NonFinite { field: "slots" });
        }
        let positive = |field, value: f64, allow_zero: bool| {
            if !value.is_finite() {
                Err(ProblemError::NonFinite { field })
            } else if value < 0.0 || (!allow_zero && value == 0.0) {
                let rule = if allow_zero {
                    "must be at least 0"
                } else {
                    "must be greater than 0"
                };
                Err(ProblemError::OutOfRange { field, value, rule })
            } else {
                Ok(())
            }
        };
        positive("d_safe", d_safe, false)?;
        positive("max_longitudinal", l_max, true)?;
        positive("min_separation", min_separation, false)?;
        positive("radius", radius, true)?;
        let problem = Self {
            slots,
            d_safe,
            l_max,
            min_separation,
            radius,
        };
        let threshold = problem.threshold();
        for a in 0..problem.slots.len() {
            for b in a + 1..problem.slots.len() {
                let distance = distance_2d(problem.slots[a], problem.slots[b]);
                if distance < threshold - TOLERANCE {
                    return Err(ProblemError::SlotsTooClose {
                        a,
                        b,
                        distance,
                        threshold,
                    });
                }
            }
        }
        let capacity = problem.capacity();
        if problem.slots.len() > capacity {
            return Err(ProblemError::TooManyDrones {
                drones: problem.slots.len(),
                capacity,
                width: 2.0 * d_safe,
                length: l_max,
                threshold,
            });
        }
        Ok(problem)
    }

    /// The slots S_k.
    pub fn slots(&self) -> &[[f64; 2]] {
        &self.slots
    }

    /// Number of drones K.
    pub fn drones(&self) -> usize {
        self.slots.len()
    }

    /// The lateral limit d_safe (m).
    pub fn d_safe(&self) -> f64 {
        self.d_safe
    }

    /// The longitudinal room l_max (m).
    pub fn l_max(&self) -> f64 {
        self.l_max
    }

    /// c_d (m).
    pub fn min_separation(&self) -> f64 {
        self.min_separation
    }

    /// r_u (m).
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The distance every pair of segments must keep: max(c_d, 2·r_u) (m).
    pub fn threshold(&self) -> f64 {
        self.min_separation.max(2.0 * self.radius)
    }

    /// The nearest point of the box to each slot (h and l clamped). The sum
    /// of the slots' distances to it is a lower bound on the shape change of
    /// every configuration, so when it is safe it is the optimum.
    pub fn projection(&self) -> Vec<[f64; 2]> {
        self.slots
            .iter()
            .map(|s| {
                [
                    s[0].clamp(-self.d_safe, self.d_safe),
                    s[1].clamp(0.0, self.l_max),
                ]
            })
            .collect()
    }

    /// Σ_k ‖projection_k − S_k‖: no configuration changes the shape less.
    pub fn shape_lower_bound(&self) -> f64 {
        self.slots
            .iter()
            .zip(self.projection())
            .map(|(s, p)| distance_2d(*s, p))
            .sum()
    }

    /// An upper bound on how many points with pairwise distance ≥ the
    /// threshold fit in the box: the smaller of the area bound (disks of
    /// diameter c around the points are disjoint and lie in the box grown by
    /// c/2) and, for a box narrower than c in one direction, the strip bound
    /// (consecutive points then advance at least √(c² − width²) along it).
    pub fn capacity(&self) -> usize {
        capacity_of(self.d_safe, self.l_max, self.threshold())
    }
}

/// [`Problem::capacity`] of the box [−half_width, half_width] × [0, l_max]
/// for points `threshold` apart (0 for a box of no width).
pub fn capacity_of(half_width: f64, l_max: f64, threshold: f64) -> usize {
    if half_width < 0.0 {
        return 0;
    }
    let c = threshold;
    let (w, h) = (2.0 * half_width, l_max);
    let disk = std::f64::consts::PI * c * c / 4.0;
    let mut bound = ((w * h + (w + h) * c + disk) / disk + TOLERANCE).floor();
    for (across, along) in [(w, h), (h, w)] {
        if across < c {
            let step = (c * c - across * across).sqrt();
            bound = bound.min((along / step + TOLERANCE).floor() + 1.0);
        }
    }
    bound as usize
}

/// A half-width below which `drones` points `threshold` apart cannot fit in
/// a box `l_max` long, by [`Problem::capacity`]'s bound: every lateral
/// limit at or under it is refused, so a path must keep more than this
/// (plus the lateral margin) for any formation to fit. 0 when one file fits.
pub fn least_half_width(drones: usize, l_max: f64, threshold: f64) -> f64 {
    if capacity_of(0.0, l_max, threshold) >= drones {
        return 0.0;
    }
    // The capacity grows with the width; at K·c a row of K fits anyway.
    let (mut lo, mut hi) = (0.0, drones as f64 * threshold);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if capacity_of(mid, l_max, threshold) >= drones {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Vec<[f64; 2]> {
        vec![[-2.0, 2.0], [-2.0, 0.0], [2.0, 0.0], [2.0, 2.0]]
    }

    #[test]
    fn validates_numbers_and_names_the_field() {
        assert_eq!(
            Problem::new(vec![], 1.0, 2.0, 1.0, 0.16).unwrap_err(),
            ProblemError::NoSlots
        );
        let e = Problem::new(paper(), -1.0, 2.0, 1.0, 0.16).unwrap_err();
        assert!(e.to_string().contains("d_safe = -1"), "{e}");
        let e = Problem::new(paper(), 1.0, f64::NAN, 1.0, 0.16).unwrap_err();
        assert_eq!(
            e,
            ProblemError::NonFinite {
                field: "max_longitudinal"
            }
        );
        let e = Problem::new(paper(), 1.0, 2.0, 0.0, 0.16).unwrap_err();
        assert!(e.to_string().contains("min_separation"), "{e}");
    }

    #[test]
    fn rejects_an_initial_formation_closer_than_the_threshold() {
        let e = Problem::new(vec![[0.0, 0.0], [0.5, 0.0]], 1.0, 2.0, 1.0, 0.16).unwrap_err();
        assert!(matches!(e, ProblemError::SlotsTooClose { a: 0, b: 1, .. }));
        // The threshold is at least the drones' diameter.
        let p = Problem::new(vec![[0.0, 0.0], [2.0, 0.0]], 1.0, 2.0, 0.5, 0.4).unwrap();
        assert_eq!(p.threshold(), 0.8);
    }

    #[test]
    fn capacity_bound_is_valid_and_tight_for_strips() {
        // A strip 0.6 m wide, 2 m long, c = 1: consecutive drones advance at
        // least 0.8 m, so 3 fit (l = 0, 0.8, 1.6) and 4 cannot.
        let p = Problem::new(vec![[0.0, 0.0]], 0.3, 2.0, 1.0, 0.0).unwrap();
        assert_eq!(p.capacity(), 3);
        // No room lengthwise: a line abreast of width 2 holds 3 at spacing 1.
        let p = Problem::new(vec![[0.0, 0.0]], 1.0, 0.0, 1.0, 0.0).unwrap();
        assert_eq!(p.capacity(), 3);
        // The reference box holds the reference formation.
        let p = Problem::new(paper(), 0.88, 2.0, 1.0, 0.16).unwrap();
        assert!(p.capacity() >= 4);
        assert_eq!(
            p.projection(),
            vec![[-0.88, 2.0], [-0.88, 0.0], [0.88, 0.0], [0.88, 2.0]]
        );
        assert!((p.shape_lower_bound() - 4.0 * 1.12).abs() < 1e-12);
    }

    #[test]
    fn too_many_drones_is_explained_with_numbers() {
        let slots: Vec<[f64; 2]> = (0..5).map(|i| [2.0 * i as f64 - 4.0, 0.0]).collect();
        let e = Problem::new(slots, 0.3, 2.0, 1.0, 0.16).unwrap_err();
        assert_eq!(
            e,
            ProblemError::TooManyDrones {
                drones: 5,
                capacity: 3,
                width: 0.6,
                length: 2.0,
                threshold: 1.0
            }
        );
        let text = e.to_string();
        assert!(
            text.contains("5 drones") && text.contains("0.600 m wide"),
            "{text}"
        );
        assert!(text.contains("at most 3 fit"), "{text}");
    }
}
