//! The safe corridor: at every leader waypoint, the radius of the largest
//! circle that stays clear of every inflated obstacle.
//!
//! The seed solves a second LP for these radii. The radius of the largest
//! clear circle around a fixed point is, by definition, its Euclidean distance
//! to the nearest inflated rectangle, which we compute exactly. It equals the
//! LP's side-clearance value wherever the nearest point lies on a face and is
//! larger near a corner, where the LP's square corners are conservative; the
//! circle still touches no obstacle (see `docs/method.md`).

use crate::geometry::Rect;

/// Radius used where no obstacle bounds the circle (JSON has no infinity).
pub const CORRIDOR_RADIUS_CAP: f64 = 100.0;

/// d_i for every waypoint: distance from `p_i` (horizontal) to the nearest
/// inflated obstacle, capped at [`CORRIDOR_RADIUS_CAP`].
pub fn corridor_radii(p: &[[f64; 3]], inflated: &[Rect]) -> Vec<f64> {
    p.iter()
        .map(|q| {
            inflated
                .iter()
                .map(|o| o.distance([q[0], q[1]]))
                .fold(CORRIDOR_RADIUS_CAP, f64::min)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_of_radius_d_touches_but_does_not_enter() {
        let obstacles = [
            Rect::new([-3.0, 0.0], [1.0, 5.0]),
            Rect::new([3.0, 0.0], [1.0, 5.0]),
        ];
        let p = [[0.5, 0.0, 2.0], [0.0, 7.0, 2.0], [0.0, 50.0, 2.0]];
        let d = corridor_radii(&p, &obstacles);
        assert!((d[0] - 1.5).abs() < 1e-12);
        // Corner case: nearest point is the corner (±2, 5).
        assert!((d[1] - (4.0f64 + 4.0).sqrt()).abs() < 1e-12);
        for (q, r) in p.iter().zip(&d) {
            // No point of the circle is strictly inside an obstacle.
            for k in 0..720 {
                let a = k as f64 / 720.0 * std::f64::consts::TAU;
                let c = [
                    q[0] + 0.999_999 * r * a.cos(),
                    q[1] + 0.999_999 * r * a.sin(),
                ];
                assert!(obstacles.iter().all(|o| !o.contains(c)));
            }
        }
        assert!(d[2] <= CORRIDOR_RADIUS_CAP);
    }
}
