//! Planar geometry of the obstacles: axis-aligned rectangles and exact
//! point-to-rectangle distances; and the closest pair of planar points.

use onboard::geometry::point_segment_distance_2d as point_segment_distance;

/// An axis-aligned rectangle in the horizontal plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Smallest x, m.
    pub x_min: f64,
    /// Largest x, m.
    pub x_max: f64,
    /// Smallest y, m.
    pub y_min: f64,
    /// Largest y, m.
    pub y_max: f64,
}

impl Rect {
    /// From a centre and half sizes.
    pub fn new(center: [f64; 2], half_size: [f64; 2]) -> Rect {
        Rect {
            x_min: center[0] - half_size[0],
            x_max: center[0] + half_size[0],
            y_min: center[1] - half_size[1],
            y_max: center[1] + half_size[1],
        }
    }

    /// The rectangle grown by `margin` on every side (corners stay square:
    /// this is the box the MILP's four half-planes describe).
    pub fn grown(&self, margin: f64) -> Rect {
        Rect {
            x_min: self.x_min - margin,
            x_max: self.x_max + margin,
            y_min: self.y_min - margin,
            y_max: self.y_max + margin,
        }
    }

    /// True if `p` lies strictly inside.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        p[0] > self.x_min && p[0] < self.x_max && p[1] > self.y_min && p[1] < self.y_max
    }

    /// Euclidean distance from `p` to the rectangle; 0 inside or on it.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let dx = (self.x_min - p[0]).max(p[0] - self.x_max).max(0.0);
        let dy = (self.y_min - p[1]).max(p[1] - self.y_max).max(0.0);
        dx.hypot(dy)
    }

    /// Signed clearance in the MILP's sense: the largest margin by which `p`
    /// is beyond one of the four sides (negative inside).
    pub fn side_clearance(&self, p: [f64; 2]) -> f64 {
        (self.x_min - p[0])
            .max(p[0] - self.x_max)
            .max(self.y_min - p[1])
            .max(p[1] - self.y_max)
    }

    /// The gaps to `other` along x and along y, negative where the two
    /// overlap on that axis.
    pub fn gaps(&self, other: &Rect) -> [f64; 2] {
        [
            (other.x_min - self.x_max).max(self.x_min - other.x_max),
            (other.y_min - self.y_max).max(self.y_min - other.y_max),
        ]
    }

    /// The largest margin by which both `a` and `b` are beyond one common
    /// side (the shared-sides guard: then the whole segment is).
    pub fn shared_side_clearance(&self, a: [f64; 2], b: [f64; 2]) -> f64 {
        let by = |p: [f64; 2]| {
            [
                self.x_min - p[0],
                p[0] - self.x_max,
                self.y_min - p[1],
                p[1] - self.y_max,
            ]
        };
        let (ca, cb) = (by(a), by(b));
        (0..4)
            .map(|k| ca[k].min(cb[k]))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Euclidean distance from the segment `a`–`b` to the rectangle; 0 if the
    /// segment touches or crosses it.
    pub fn segment_distance(&self, a: [f64; 2], b: [f64; 2]) -> f64 {
        if self.segment_intersects(a, b) {
            return 0.0;
        }
        // Disjoint convex sets: the minimum is attained at an endpoint of the
        // segment or at a corner of the rectangle.
        let corners = [
            [self.x_min, self.y_min],
            [self.x_max, self.y_min],
            [self.x_max, self.y_max],
            [self.x_min, self.y_max],
        ];
        let mut best = self.distance(a).min(self.distance(b));
        for c in corners {
            best = best.min(point_segment_distance(c, a, b));
        }
        best
    }

    /// True if the closed segment `a`–`b` meets the closed rectangle
    /// (Liang–Barsky clipping).
    pub fn segment_intersects(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let d = [b[0] - a[0], b[1] - a[1]];
        let mut t0: f64 = 0.0;
        let mut t1: f64 = 1.0;
        let checks = [
            (-d[0], a[0] - self.x_min),
            (d[0], self.x_max - a[0]),
            (-d[1], a[1] - self.y_min),
            (d[1], self.y_max - a[1]),
        ];
        for (p, q) in checks {
            if p == 0.0 {
                if q < 0.0 {
                    return false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }
}

/// The closest pair of `points` (a, b, distance, m), the first found on
/// ties; `None` for fewer than two points.
pub fn closest_pair(points: &[[f64; 2]]) -> Option<(usize, usize, f64)> {
    let mut best: Option<(usize, usize, f64)> = None;
    for a in 0..points.len() {
        for b in a + 1..points.len() {
            let d = onboard::geometry::distance_2d(points[a], points[b]);
            if best.is_none_or(|p| d < p.2) {
                best = Some((a, b, d));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_outside_inside_and_corner() {
        let r = Rect::new([0.0, 0.0], [1.0, 2.0]);
        assert_eq!(r.distance([0.0, 0.0]), 0.0);
        assert!((r.distance([3.0, 0.0]) - 2.0).abs() < 1e-12);
        assert!((r.distance([4.0, 6.0]) - 5.0).abs() < 1e-12);
        assert!((r.side_clearance([0.0, 0.0]) + 1.0).abs() < 1e-12);
        assert!((r.side_clearance([4.0, 6.0]) - 4.0).abs() < 1e-12);
        // Right of it by 3 and above it by 4: the common side is the right.
        assert!((r.shared_side_clearance([4.0, 6.0], [4.0, -6.0]) - 3.0).abs() < 1e-12);
        // Left and right of it: no common side keeps either end clear.
        assert!(r.shared_side_clearance([-2.0, 0.0], [2.0, 0.0]) < 0.0);
        // 2 m to the right of it, overlapping it by 2 m in y.
        let other = Rect::new([4.0, 1.0], [1.0, 1.0]);
        assert_eq!(r.gaps(&other), [2.0, -2.0]);
        assert_eq!(other.gaps(&r), [2.0, -2.0]);
    }

    #[test]
    fn segment_distance_matches_dense_sampling() {
        let r = Rect::new([0.5, -0.25], [1.0, 0.75]);
        let mut rng = crate::rng::SplitMix64::new(0x9e3779b97f4a7c15);
        let mut next = || rng.unit() * 8.0 - 4.0;
        for _ in 0..500 {
            let a = [next(), next()];
            let b = [next(), next()];
            let exact = r.segment_distance(a, b);
            let mut sampled = f64::INFINITY;
            for k in 0..=2000 {
                let t = k as f64 / 2000.0;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                sampled = sampled.min(r.distance(p));
            }
            // Sampling can only overestimate the minimum.
            assert!(exact <= sampled + 1e-12, "{a:?} {b:?}: {exact} > {sampled}");
            assert!(sampled - exact < 5e-3, "{a:?} {b:?}: {exact} vs {sampled}");
        }
    }
}
