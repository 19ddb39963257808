//! Small exact geometry shared by the ground station and every drone.
//!
//! Point–segment and segment–segment minimum distances in the plane (the
//! formation's (h, l) Frenet plane) and in 3D (Cartesian), plus the one rule of
//! the formation schedule that a drone must be able to re-evaluate on its own:
//! [`shared_progress`] and [`slot_at_progress`], the points of the
//! transformation segments E_k at a given lateral limit. The ground computes
//! the schedule with these same functions, so a drone that knows every
//! S_k', G_k',min and d_i,safe reproduces G_k',i bit for bit.
//!
//! Everything here is `no_std`, allocation-free and panic-free; square roots
//! come from `libm` so that every target gets the same correctly rounded result.

use libm::sqrt;

use crate::vec3::{dot as dot3, sub as sub3};

fn sub2(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot2(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn lerp3(a: [f64; 3], b: [f64; 3], s: f64) -> [f64; 3] {
    [
        a[0] + s * (b[0] - a[0]),
        a[1] + s * (b[1] - a[1]),
        a[2] + s * (b[2] - a[2]),
    ]
}

fn clamp01(x: f64) -> f64 {
    // Constant bounds: `clamp` cannot panic here; NaN stays NaN.
    x.clamp(0.0, 1.0)
}

/// Euclidean distance between two points of the plane.
pub fn distance_2d(a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = sub2(a, b);
    sqrt(dot2(d, d))
}

/// Euclidean distance between two points of space.
pub fn distance_3d(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub3(a, b);
    sqrt(dot3(d, d))
}

/// The point of segment `[a, b]` closest to `p` (plane). A degenerate segment
/// (`a == b`) is the point `a`.
pub fn closest_point_on_segment_2d(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let ab = sub2(b, a);
    let len2 = dot2(ab, ab);
    if len2 <= 0.0 {
        return a;
    }
    let s = clamp01(dot2(sub2(p, a), ab) / len2);
    [a[0] + s * ab[0], a[1] + s * ab[1]]
}

/// Minimum distance from point `p` to segment `[a, b]` (plane).
pub fn point_segment_distance_2d(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    distance_2d(p, closest_point_on_segment_2d(p, a, b))
}

/// Twice the signed area of triangle (a, b, c): > 0 when c is left of a→b.
fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn opposite_signs(x: f64, y: f64) -> bool {
    (x > 0.0 && y < 0.0) || (x < 0.0 && y > 0.0)
}

/// Exact minimum distance between segments `[a0, a1]` and `[b0, b1]` in the
/// plane; 0 when they cross or touch. Degenerate segments (points) are allowed.
///
/// Two planar segments that do not cross have their closest pair at an
/// endpoint of one of them, so the distance is the smallest of the four
/// endpoint-to-segment distances; a proper crossing is detected with
/// orientation signs. Touching and collinear overlap give an endpoint lying on
/// the other segment, which the endpoint distances already report as 0.
pub fn segment_segment_distance_2d(a0: [f64; 2], a1: [f64; 2], b0: [f64; 2], b1: [f64; 2]) -> f64 {
    let crosses = opposite_signs(orient(a0, a1, b0), orient(a0, a1, b1))
        && opposite_signs(orient(b0, b1, a0), orient(b0, b1, a1));
    if crosses {
        return 0.0;
    }
    let d0 = point_segment_distance_2d(a0, b0, b1);
    let d1 = point_segment_distance_2d(a1, b0, b1);
    let d2 = point_segment_distance_2d(b0, a0, a1);
    let d3 = point_segment_distance_2d(b1, a0, a1);
    d0.min(d1).min(d2).min(d3)
}

/// The point of segment `[a, b]` closest to `p` (space). A degenerate segment
/// is the point `a`.
pub fn closest_point_on_segment_3d(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let ab = sub3(b, a);
    let len2 = dot3(ab, ab);
    if len2 <= 0.0 {
        return a;
    }
    lerp3(a, b, clamp01(dot3(sub3(p, a), ab) / len2))
}

/// Minimum distance from point `p` to segment `[a, b]` (space). This is the
/// Γ(P, A, B) of the drones' internal-collision constraint.
pub fn point_segment_distance_3d(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    distance_3d(p, closest_point_on_segment_3d(p, a, b))
}

/// The closest pair of points between segments `[a0, a1]` and `[b0, b1]` in
/// space, as `(point on a, point on b)`. Degenerate segments are allowed.
///
/// Minimises |a(s) − b(u)|² over the unit square: the unconstrained
/// stationary point is clamped to the square edge by edge, which is exact for
/// this convex quadratic (each clamp re-solves the other parameter).
pub fn closest_points_segment_segment_3d(
    a0: [f64; 3],
    a1: [f64; 3],
    b0: [f64; 3],
    b1: [f64; 3],
) -> ([f64; 3], [f64; 3]) {
    let da = sub3(a1, a0);
    let db = sub3(b1, b0);
    let r = sub3(a0, b0);
    let aa = dot3(da, da);
    let bb = dot3(db, db);
    let ab = dot3(da, db);
    let ar = dot3(da, r);
    let br = dot3(db, r);
    // Only a truly zero-length segment is degenerate; short ones are exact.
    let tiny = 1e-300;
    let (s, u) = if aa <= tiny && bb <= tiny {
        (0.0, 0.0)
    } else if aa <= tiny {
        (0.0, clamp01(br / bb))
    } else if bb <= tiny {
        (clamp01(-ar / aa), 0.0)
    } else {
        let denom = aa * bb - ab * ab; // ≥ 0 by Cauchy–Schwarz
        let mut s = if denom > 1e-14 * aa * bb {
            clamp01((ab * br - ar * bb) / denom)
        } else {
            0.0 // parallel: any s works for the unconstrained problem
        };
        let mut u = (ab * s + br) / bb;
        if u < 0.0 {
            u = 0.0;
            s = clamp01(-ar / aa);
        } else if u > 1.0 {
            u = 1.0;
            s = clamp01((ab - ar) / aa);
        }
        (s, u)
    };
    (lerp3(a0, a1, s), lerp3(b0, b1, u))
}

/// Exact minimum distance between two segments in space.
pub fn segment_segment_distance_3d(a0: [f64; 3], a1: [f64; 3], b0: [f64; 3], b1: [f64; 3]) -> f64 {
    let (p, q) = closest_points_segment_segment_3d(a0, a1, b0, b1);
    distance_3d(p, q)
}

/// The formation schedule's rule: drone k's slot G_k,i at a waypoint whose
/// lateral limit is `d_i_safe`, given its slot `slot` = S_k = [h, l] and its
/// slot at the narrowest point `narrowest` = G_k,min.
///
/// The result is the first point of the segment E_k (walked from S_k towards
/// G_k,min) whose lateral offset satisfies |h| ≤ `d_i_safe`:
/// - S_k itself when |S_k,h| ≤ `d_i_safe` (the drone already fits; in
///   particular every drone keeps its slot when `d_i_safe` ≥ h_max);
/// - otherwise the point of E_k with h = ±`d_i_safe` on S_k's side (h is set
///   to exactly ±`d_i_safe`, l is interpolated along E_k);
/// - G_k,min when E_k never gets that narrow (only possible when `d_i_safe`
///   is below |G_k,min,h|, which the ground's schedule check rejects).
///
/// Since the GA keeps every pair of segments at least the separation
/// threshold apart, any choice of points on the segments keeps the drones
/// apart, whatever each drone's progress along its own segment.
pub fn scheduled_slot(slot: [f64; 2], narrowest: [f64; 2], d_i_safe: f64) -> [f64; 2] {
    let sh = slot[0];
    let abs_sh = if sh < 0.0 { -sh } else { sh };
    if abs_sh <= d_i_safe || abs_sh.is_nan() || d_i_safe.is_nan() {
        return slot;
    }
    let side = if sh < 0.0 { -1.0 } else { 1.0 };
    // Inward lateral speed along E_k per unit of the segment parameter.
    let inward = -side * (narrowest[0] - sh);
    if inward <= 0.0 {
        return narrowest;
    }
    let s = (abs_sh - d_i_safe) / inward;
    if s >= 1.0 {
        return narrowest;
    }
    [side * d_i_safe, slot[1] + s * (narrowest[1] - slot[1])]
}

/// How far along E_k (S_k → G_k,min, parameter 0 → 1) drone k must have
/// moved before it fits a lateral limit `d_i_safe`: 0 when |S_k,h| ≤
/// `d_i_safe`, else the parameter of the first point with |h| = `d_i_safe`,
/// and 1 when E_k never gets that narrow. [`scheduled_slot`] is the point
/// at this parameter (with h set exactly to the limit).
pub fn segment_progress(slot: [f64; 2], narrowest: [f64; 2], d_i_safe: f64) -> f64 {
    let sh = slot[0];
    let abs_sh = if sh < 0.0 { -sh } else { sh };
    if abs_sh <= d_i_safe || abs_sh.is_nan() || d_i_safe.is_nan() {
        return 0.0;
    }
    let side = if sh < 0.0 { -1.0 } else { 1.0 };
    let inward = -side * (narrowest[0] - sh);
    if inward <= 0.0 {
        return 1.0;
    }
    let s = (abs_sh - d_i_safe) / inward;
    if s >= 1.0 - PROGRESS_ROUNDING {
        1.0
    } else {
        s
    }
}

/// How close to 1 a [`segment_progress`] counts as the end of the segment:
/// at the narrowest waypoint the limit equals |G_k,min,h| up to the
/// rounding of the corridor's arithmetic, and the quotient then comes out
/// a few ulps below 1 (0.9999999999999982 in an earlier case, a drone
/// 1e-15 m short of its narrowest slot). A progress of 1 − 1e-12 moves a
/// drone at most 1e-12 of its segment, far below any tolerance that
/// follows.
pub const PROGRESS_ROUNDING: f64 = 1e-12;

/// The schedule's shared progress σ_i at a waypoint with lateral limit
/// `d_i_safe`: the largest [`segment_progress`] of all drones, given as
/// `[S_h, S_l, G_min,h, G_min,l]`. Every drone then sits at
/// [`slot_at_progress`]`(σ_i)`; since |h| is convex along a segment and
/// |G_k,min,h| ≤ `d_i_safe`, every drone that fits at its own progress still
/// fits at the larger σ_i. One parameter for all drones is what the
/// assignment-based formation change needs (its pairs stay apart only when
/// they move in step, see docs/method.md); the GA's segments are apart at
/// any progress, so the rule serves both.
pub fn shared_progress(segments: &[[f64; 4]], d_i_safe: f64) -> f64 {
    segments.iter().fold(0.0, |acc, e| {
        let s = segment_progress([e[0], e[1]], [e[2], e[3]], d_i_safe);
        if s > acc {
            s
        } else {
            acc
        }
    })
}

/// Share of v_max that the formation change may ask of a drone on top of
/// the leader's motion: with the progress ramped by [`ramp_progress`] at
/// [`progress_step_limit`], the drone that moves farthest relative to the
/// formation centre does so at most this fraction of v_max.
pub const CHANGE_SPEED_SHARE: f64 = 0.5;

/// Most change of the shared progress between consecutive waypoints `dt`
/// apart, so that the drone moving farthest along its segment E_k (length
/// D = ‖G_k,min − S_k‖) moves relative to the formation at no more than
/// [`CHANGE_SPEED_SHARE`]·`v_max`: CHANGE_SPEED_SHARE·v_max·dt / D.
/// Infinite when no drone moves (or the inputs are not positive).
pub fn progress_step_limit(segments: &[[f64; 4]], dt: f64, v_max: f64) -> f64 {
    let d_max = segments.iter().fold(0.0, |acc, e| {
        let (dh, dl) = (e[2] - e[0], e[3] - e[1]);
        let d = libm::sqrt(dh * dh + dl * dl);
        if d > acc {
            d
        } else {
            acc
        }
    });
    let step = CHANGE_SPEED_SHARE * v_max * dt / d_max;
    if step > 0.0 && step.is_finite() {
        step
    } else {
        f64::INFINITY
    }
}

/// Raises the per-waypoint progress `sigma` to the least sequence not below
/// it that changes by at most `max_step` from one waypoint to the next
/// (σ̃_w = max_j σ_j − max_step·|w − j|, by a backward and a forward pass):
/// the formation starts to narrow early enough before a tight stretch, and
/// widens gradually after it, instead of jumping where the corridor does.
/// Raising σ never breaks a lateral limit (|h| is convex along E_k and every
/// G_k,min fits), and one σ per waypoint for all drones keeps the
/// assignment's separation argument.
pub fn ramp_progress(sigma: &mut [f64], max_step: f64) {
    if max_step.is_nan() || max_step <= 0.0 || sigma.len() < 2 {
        return;
    }
    for w in (0..sigma.len() - 1).rev() {
        let from_next = sigma[w + 1] - max_step;
        if from_next > sigma[w] {
            sigma[w] = from_next;
        }
    }
    for w in 1..sigma.len() {
        let from_prev = sigma[w - 1] - max_step;
        if from_prev > sigma[w] {
            sigma[w] = from_prev;
        }
    }
}

/// The point of E_k at parameter `sigma` ∈ [0, 1]: exactly S_k at 0 and
/// exactly G_k,min at 1.
pub fn slot_at_progress(slot: [f64; 2], narrowest: [f64; 2], sigma: f64) -> [f64; 2] {
    if sigma <= 0.0 {
        return slot;
    }
    if sigma >= 1.0 {
        return narrowest;
    }
    [
        slot[0] + sigma * (narrowest[0] - slot[0]),
        slot[1] + sigma * (narrowest[1] - slot[1]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// xorshift64* — deterministic test inputs without a dependency.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
            (x >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    const SAMPLES: usize = 400;

    fn lerp2(a: [f64; 2], b: [f64; 2], s: f64) -> [f64; 2] {
        [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]
    }

    fn brute_point_segment_2d(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
        (0..=SAMPLES)
            .map(|i| distance_2d(p, lerp2(a, b, i as f64 / SAMPLES as f64)))
            .fold(f64::INFINITY, f64::min)
    }

    fn brute_segment_segment_2d(a0: [f64; 2], a1: [f64; 2], b0: [f64; 2], b1: [f64; 2]) -> f64 {
        // Sampling one segment densely against the exact distance to the other
        // keeps the brute force independent of the endpoint argument.
        (0..=SAMPLES * 4)
            .map(|i| {
                point_segment_distance_2d(lerp2(a0, a1, i as f64 / (SAMPLES * 4) as f64), b0, b1)
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn brute_segment_segment_3d(a0: [f64; 3], a1: [f64; 3], b0: [f64; 3], b1: [f64; 3]) -> f64 {
        let mut best = f64::INFINITY;
        for i in 0..=SAMPLES {
            let p = lerp3(a0, a1, i as f64 / SAMPLES as f64);
            for j in 0..=SAMPLES {
                best = best.min(distance_3d(p, lerp3(b0, b1, j as f64 / SAMPLES as f64)));
            }
        }
        best
    }

    fn p2(r: &mut Rng) -> [f64; 2] {
        [r.range(-3.0, 3.0), r.range(-3.0, 3.0)]
    }

    fn p3(r: &mut Rng) -> [f64; 3] {
        [r.range(-3.0, 3.0), r.range(-3.0, 3.0), r.range(-3.0, 3.0)]
    }

    #[test]
    fn point_segment_2d_matches_brute_force() {
        let mut r = Rng(0x1234_5678_9abc_def1);
        for _ in 0..200 {
            let (p, a, b) = (p2(&mut r), p2(&mut r), p2(&mut r));
            let exact = point_segment_distance_2d(p, a, b);
            let brute = brute_point_segment_2d(p, a, b);
            // Sampling can only overestimate, by at most half a sample step.
            let step = distance_2d(a, b) / SAMPLES as f64;
            assert!(exact <= brute + 1e-12, "{exact} > {brute}");
            assert!(brute - exact <= step, "{exact} vs {brute}");
        }
    }

    #[test]
    fn segment_segment_2d_matches_brute_force() {
        let mut r = Rng(0xdead_beef_cafe_f00d);
        let mut crossings = 0;
        for _ in 0..200 {
            let (a0, a1, b0, b1) = (p2(&mut r), p2(&mut r), p2(&mut r), p2(&mut r));
            let exact = segment_segment_distance_2d(a0, a1, b0, b1);
            let brute = brute_segment_segment_2d(a0, a1, b0, b1);
            let step = distance_2d(a0, a1) / (SAMPLES * 4) as f64;
            assert!(exact <= brute + 1e-12, "{exact} > {brute}");
            assert!(brute - exact <= step + 1e-12, "{exact} vs {brute}");
            assert_eq!(exact, segment_segment_distance_2d(b0, b1, a0, a1));
            if exact == 0.0 {
                crossings += 1;
            }
        }
        assert!(crossings > 10, "the random set should contain crossings");
    }

    #[test]
    fn segment_segment_2d_special_cases() {
        // Crossing, touching (T), collinear overlapping, collinear apart,
        // parallel, and degenerate points.
        assert_eq!(
            segment_segment_distance_2d([0., 0.], [2., 2.], [0., 2.], [2., 0.]),
            0.0
        );
        assert_eq!(
            segment_segment_distance_2d([0., 0.], [2., 0.], [1., 0.], [1., 3.]),
            0.0
        );
        assert_eq!(
            segment_segment_distance_2d([0., 0.], [2., 0.], [1., 0.], [3., 0.]),
            0.0
        );
        assert_eq!(
            segment_segment_distance_2d([0., 0.], [1., 0.], [3., 0.], [4., 0.]),
            2.0
        );
        assert_eq!(
            segment_segment_distance_2d([0., 0.], [4., 0.], [1., 1.5], [3., 1.5]),
            1.5
        );
        assert_eq!(
            segment_segment_distance_2d([0., 0.], [0., 0.], [3., 4.], [3., 4.]),
            5.0
        );
        assert_eq!(
            segment_segment_distance_2d([1., 1.], [1., 1.], [0., 0.], [2., 0.]),
            1.0
        );
    }

    #[test]
    fn segment_segment_3d_matches_brute_force() {
        let mut r = Rng(0x0bad_5eed_0000_0001);
        for case in 0..60 {
            let (a0, mut a1, b0, mut b1) = (p3(&mut r), p3(&mut r), p3(&mut r), p3(&mut r));
            match case % 6 {
                0 => a1 = a0, // point vs segment
                1 => {
                    b1 = [
                        b0[0] + a1[0] - a0[0],
                        b0[1] + a1[1] - a0[1],
                        b0[2] + a1[2] - a0[2],
                    ]
                } // parallel
                _ => {}
            }
            let exact = segment_segment_distance_3d(a0, a1, b0, b1);
            let brute = brute_segment_segment_3d(a0, a1, b0, b1);
            let step = (distance_3d(a0, a1) + distance_3d(b0, b1)) / SAMPLES as f64;
            assert!(exact <= brute + 1e-12, "case {case}: {exact} > {brute}");
            assert!(
                brute - exact <= step + 1e-12,
                "case {case}: {exact} vs {brute}"
            );
        }
    }

    #[test]
    fn point_segment_3d_matches_brute_force() {
        let mut r = Rng(77);
        for _ in 0..100 {
            let (p, a, b) = (p3(&mut r), p3(&mut r), p3(&mut r));
            let exact = point_segment_distance_3d(p, a, b);
            let brute = (0..=SAMPLES)
                .map(|i| distance_3d(p, lerp3(a, b, i as f64 / SAMPLES as f64)))
                .fold(f64::INFINITY, f64::min);
            assert!(exact <= brute + 1e-12);
            assert!(brute - exact <= distance_3d(a, b) / SAMPLES as f64);
        }
    }

    #[test]
    fn ramped_progress_is_the_least_slope_limited_majorant() {
        let mut rng = Rng(0x5eed_1234_9876_abcd);
        for _ in 0..200 {
            let n = 2 + (rng.next() * 40.0) as usize;
            let raw: Vec<f64> = (0..n)
                .map(|_| if rng.next() < 0.6 { 0.0 } else { rng.next() })
                .collect();
            let step = rng.range(0.01, 0.5);
            let mut s = raw.clone();
            ramp_progress(&mut s, step);
            for w in 0..n {
                // The closed form, computed independently.
                let want = (0..n)
                    .map(|j| raw[j] - step * (w as f64 - j as f64).abs())
                    .fold(f64::NEG_INFINITY, f64::max);
                assert!((s[w] - want).abs() < 1e-12, "w {w}: {} vs {want}", s[w]);
                assert!(s[w] >= raw[w]);
                if w > 0 {
                    assert!((s[w] - s[w - 1]).abs() <= step + 1e-12);
                }
            }
        }
        // Already gentle enough: unchanged.
        let mut s = [0.0, 0.1, 0.2, 0.2, 0.1];
        ramp_progress(&mut s, 0.1);
        assert_eq!(s, [0.0, 0.1, 0.2, 0.2, 0.1]);
    }

    #[test]
    fn the_step_limit_bounds_the_farthest_drones_relative_speed() {
        let segs = [[-2.0, 0.0, -1.0, 0.0], [2.0, 1.0, 1.0, 5.0]];
        let d = (1.0f64 + 16.0).sqrt();
        let step = progress_step_limit(&segs, 0.4, 4.0);
        assert!((step * d / 0.4 - CHANGE_SPEED_SHARE * 4.0).abs() < 1e-12);
        assert_eq!(
            progress_step_limit(&[[1.0, 1.0, 1.0, 1.0]], 0.4, 4.0),
            f64::INFINITY
        );
    }

    #[test]
    fn shared_progress_moves_every_drone_in_step() {
        // Two drones squeezed from ±2 to ±0.5 and one that already fits.
        let segs = [
            [-2.0, 0.0, -0.5, 1.0],
            [2.0, 0.0, 0.5, 0.0],
            [0.2, 2.0, 0.0, 3.0],
        ];
        assert_eq!(shared_progress(&segs, 3.0), 0.0);
        let s = shared_progress(&segs, 1.25);
        assert!((s - 0.5).abs() < 1e-15);
        // The drone that fits moves too, by the same parameter.
        assert_eq!(slot_at_progress([0.2, 2.0], [0.0, 3.0], s), [0.1, 2.5]);
        for e in &segs {
            let g = slot_at_progress([e[0], e[1]], [e[2], e[3]], s);
            assert!(g[0].abs() <= 1.25 + 1e-12);
        }
        // Below every segment's reach: everybody at G_k,min.
        assert_eq!(shared_progress(&segs, 0.1), 1.0);
        assert_eq!(slot_at_progress([1.0, 2.0], [3.0, 4.0], 1.0), [3.0, 4.0]);
        assert_eq!(segment_progress([2.0, 0.0], [2.5, 0.0], 1.0), 1.0);
    }

    #[test]
    fn a_limit_at_the_narrowest_slot_up_to_rounding_is_the_end() {
        // S_h = 2.0, G_h = 0.7: a limit a few ulps off 0.7 is the end, and a
        // limit a micrometre wider is not.
        let (s, g) = ([2.0, 0.0], [0.7, 1.0]);
        for d in [0.7, 0.7 + 4.0 * f64::EPSILON, 0.7 - 4.0 * f64::EPSILON] {
            assert_eq!(segment_progress(s, g, d), 1.0, "{d}");
        }
        let wider = segment_progress(s, g, 0.700001);
        assert!(wider < 1.0 && wider > 1.0 - 1e-5, "{wider}");
    }

    #[test]
    fn scheduled_slot_walks_the_segment() {
        let s = [-2.0, 2.0];
        let g = [-0.9, 1.0];
        // Wide: the slot itself.
        assert_eq!(scheduled_slot(s, g, 5.0), s);
        assert_eq!(scheduled_slot(s, g, 2.0), s);
        // Between: on E_k at h = −d, l interpolated.
        let p = scheduled_slot(s, g, 1.45);
        assert_eq!(p[0], -1.45);
        assert!((p[1] - 1.5).abs() < 1e-12, "{p:?}");
        // At the narrowest limit: G_k,min (up to rounding).
        let q = scheduled_slot(s, g, 0.9);
        assert!(
            (q[0] - g[0]).abs() < 1e-15 && (q[1] - g[1]).abs() < 1e-12,
            "{q:?}"
        );
        // Narrower than the segment reaches: G_k,min.
        assert_eq!(scheduled_slot(s, g, 0.5), g);
        // Right side, and a segment that crosses the centre line.
        assert_eq!(scheduled_slot([2.0, 0.0], [0.5, 0.0], 1.0), [1.0, 0.0]);
        let c = scheduled_slot([2.0, 0.0], [-1.0, 3.0], 1.0);
        assert_eq!(c, [1.0, 1.0]);
        // A drone inside the band never moves, even if G differs.
        assert_eq!(scheduled_slot([0.3, 1.0], [0.2, 1.4], 0.5), [0.3, 1.0]);
        // A segment that moves outward never enters the band.
        assert_eq!(scheduled_slot([2.0, 0.0], [2.5, 0.0], 1.0), [2.5, 0.0]);
    }

    #[test]
    fn scheduled_slot_is_monotone_in_the_limit() {
        // As d shrinks from h_max to |G_h|, the point moves from S to G.
        let s = [3.0, 0.0];
        let g = [1.0, 1.0];
        let mut last = scheduled_slot(s, g, 3.0);
        let mut d = 3.0;
        while d > 0.9 {
            d -= 0.05;
            let p = scheduled_slot(s, g, d);
            assert!(p[0] <= last[0] && p[1] >= last[1], "{p:?} after {last:?}");
            assert!(p[0] <= d.max(g[0]) + 1e-12);
            last = p;
        }
        assert_eq!(last, g);
    }
}
