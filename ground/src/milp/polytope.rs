//! Polytopes inscribed in a ball, for Euclidean speed and acceleration limits
//! as linear constraints.
//!
//! The seed's facets `sinφ·u_x + cosφ·u_y + sinψ·u_z ≤ v_max` bound a polytope
//! that *contains* the ball, so a plan could exceed the limit by several
//! percent. Here the polytope is the convex hull of points *on* the sphere
//! (a latitude/longitude mesh, "UV sphere"), so it lies inside the ball and
//! every point that satisfies the facets satisfies the Euclidean limit.
//! `[azimuth segments, elevation bands] = [8, 4]` gives 32 facets, the
//! seed's count.

use onboard::vec3::{cross, dot, norm, sub};

/// A facet `normal · x ≤ offset` of a polytope inscribed in the unit ball.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Facet {
    /// Outward unit normal.
    pub normal: [f64; 3],
    /// Distance of the facet plane from the origin (≤ 1).
    pub offset: f64,
}

fn sphere_point(azimuth: f64, elevation: f64) -> [f64; 3] {
    // Azimuth from +y (north) toward +x (east), as in the seed's facets.
    [
        elevation.cos() * azimuth.sin(),
        elevation.cos() * azimuth.cos(),
        elevation.sin(),
    ]
}

/// How many vertices [`vertices`] returns: the two poles and
/// `elevation_bands - 1` rings of `azimuth_segments`.
pub fn vertex_count(azimuth_segments: usize, elevation_bands: usize) -> usize {
    2 + elevation_bands.saturating_sub(1) * azimuth_segments
}

/// The mesh vertices: poles plus `elevation_bands - 1` rings of
/// `azimuth_segments` points. All lie on the unit sphere.
pub fn vertices(azimuth_segments: usize, elevation_bands: usize) -> Vec<[f64; 3]> {
    use std::f64::consts::PI;
    let mut out = Vec::with_capacity(vertex_count(azimuth_segments, elevation_bands));
    out.extend([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]);
    for q in 1..elevation_bands {
        let elevation = -PI / 2.0 + PI * q as f64 / elevation_bands as f64;
        for p in 0..azimuth_segments {
            let azimuth = 2.0 * PI * p as f64 / azimuth_segments as f64;
            out.push(sphere_point(azimuth, elevation));
        }
    }
    out
}

/// Facets of the UV-sphere polytope inscribed in the unit ball.
///
/// # Panics
/// If `azimuth_segments < 3` or `elevation_bands < 2` (validated in the
/// scenario before this is called).
pub fn inscribed_facets(azimuth_segments: usize, elevation_bands: usize) -> Vec<Facet> {
    use std::f64::consts::PI;
    assert!(azimuth_segments >= 3 && elevation_bands >= 2);
    let mut facets = Vec::with_capacity(azimuth_segments * elevation_bands);
    for q in 0..elevation_bands {
        let e0 = -PI / 2.0 + PI * q as f64 / elevation_bands as f64;
        let e1 = -PI / 2.0 + PI * (q + 1) as f64 / elevation_bands as f64;
        for p in 0..azimuth_segments {
            let a0 = 2.0 * PI * p as f64 / azimuth_segments as f64;
            let a1 = 2.0 * PI * (p + 1) as f64 / azimuth_segments as f64;
            // Quad a0e0, a1e0, a1e1, a0e1; at a pole two corners coincide,
            // so pick three distinct corners.
            let corners = [
                sphere_point(a0, e0),
                sphere_point(a1, e0),
                sphere_point(a1, e1),
                sphere_point(a0, e1),
            ];
            let (x, y, z) = if q == 0 {
                (corners[0], corners[2], corners[3])
            } else {
                (corners[0], corners[1], corners[2])
            };
            let mut n = cross(sub(y, x), sub(z, x));
            let len = norm(n);
            n = [n[0] / len, n[1] / len, n[2] / len];
            let centroid = [
                corners.iter().map(|c| c[0]).sum::<f64>() / 4.0,
                corners.iter().map(|c| c[1]).sum::<f64>() / 4.0,
                corners.iter().map(|c| c[2]).sum::<f64>() / 4.0,
            ];
            if dot(n, centroid) < 0.0 {
                n = [-n[0], -n[1], -n[2]];
            }
            facets.push(Facet {
                normal: n,
                offset: dot(n, x),
            });
        }
    }
    facets
}

/// True if every facet of the mesh lies in one closed orthant: the
/// coordinate planes x = 0 and y = 0 run along vertex meridians (azimuth
/// segments a multiple of 4, the first vertex north) and z = 0 along a
/// vertex ring (an even number of bands). Then ‖·‖₁ is linear on each
/// facet's cone, so a point of the polytope written on the vertices of the
/// facet its ray crosses costs exactly its L1 norm, and no other
/// combination of vertices costs less (the triangle inequality).
pub fn orthant_aligned(azimuth_segments: usize, elevation_bands: usize) -> bool {
    azimuth_segments.is_multiple_of(4) && elevation_bands.is_multiple_of(2)
}

/// [`vertices`] with the rounding of sines and cosines at the coordinate
/// planes (6e-17 for cos(π/2)) set to an exact zero, for sparse rows.
pub fn clean_vertices(azimuth_segments: usize, elevation_bands: usize) -> Vec<[f64; 3]> {
    vertices(azimuth_segments, elevation_bands)
        .into_iter()
        .map(|v| v.map(|c| if c.abs() < 1e-12 { 0.0 } else { c }))
        .collect()
}

/// How far the polytope extends along the unit direction `d` (its support
/// function): the largest `t` with `t·d` inside.
pub fn extent(facets: &[Facet], d: [f64; 3]) -> f64 {
    facets
        .iter()
        .filter_map(|f| {
            let c = dot(f.normal, d);
            (c > 1e-12).then(|| f.offset / c)
        })
        .fold(f64::INFINITY, f64::min)
}

/// True if `x` satisfies every facet scaled by `radius`.
pub fn contains(facets: &[Facet], radius: f64, x: [f64; 3]) -> bool {
    facets
        .iter()
        .all(|f| dot(f.normal, x) <= f.offset * radius + 1e-12 * radius.max(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    // The tests keep their own arithmetic, independent of `onboard::vec3`.
    fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }

    fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    }

    #[test]
    fn mesh_is_convex_and_inside_the_ball() {
        for (nh, nv) in [(8, 4), (3, 2), (12, 5), (16, 8)] {
            let facets = inscribed_facets(nh, nv);
            assert_eq!(facets.len(), nh * nv);
            for v in vertices(nh, nv) {
                assert!((dot(v, v).sqrt() - 1.0).abs() < 1e-12);
                // Every vertex satisfies every facet: the mesh is the convex hull.
                for f in &facets {
                    assert!(
                        dot(f.normal, v) <= f.offset + 1e-12,
                        "{nh}x{nv}: {f:?} cuts {v:?}"
                    );
                }
            }
            for f in &facets {
                assert!(f.offset > 0.0 && f.offset <= 1.0);
            }
        }
    }

    #[test]
    fn no_point_of_the_polytope_leaves_the_ball() {
        // Sample directions densely: the support function never exceeds 1.
        let facets = inscribed_facets(8, 4);
        let mut worst: f64 = 0.0;
        for i in 0..200 {
            for j in 0..100 {
                let az = i as f64 / 200.0 * std::f64::consts::TAU;
                let el = -1.5 + 3.0 * j as f64 / 100.0;
                worst = worst.max(extent(&facets, sphere_point(az, el)));
            }
        }
        assert!(worst <= 1.0 + 1e-12, "polytope reaches {worst}");
        // North, the seed's cruise direction, is a vertex: full speed there.
        assert!((extent(&facets, [0.0, 1.0, 0.0]) - 1.0).abs() < 1e-12);
        // Between two vertices on the equator: cos(π/8).
        let mid = sphere_point(std::f64::consts::PI / 8.0, 0.0);
        assert!((extent(&facets, mid) - (std::f64::consts::PI / 8.0).cos()).abs() < 1e-9);
    }

    #[test]
    fn aligned_meshes_keep_every_facet_in_one_orthant() {
        for (nh, nv) in [(8, 4), (4, 2), (12, 6), (16, 8), (8, 3), (6, 4), (3, 2)] {
            let facets = inscribed_facets(nh, nv);
            let verts = clean_vertices(nh, nv);
            let mut all_in_one = true;
            for f in &facets {
                let on: Vec<_> = verts
                    .iter()
                    .filter(|v| (dot(f.normal, **v) - f.offset).abs() < 1e-9)
                    .collect();
                assert!(
                    on.len() >= 3,
                    "{nh}x{nv}: a facet with {} vertices",
                    on.len()
                );
                for a in 0..3 {
                    let pos = on.iter().any(|v| v[a] > 0.0);
                    let neg = on.iter().any(|v| v[a] < 0.0);
                    all_in_one &= !(pos && neg);
                }
            }
            assert_eq!(all_in_one, orthant_aligned(nh, nv), "{nh}x{nv}");
        }
    }

    /// The largest excess, over `cases` points of the (nh, nv) polytope, of
    /// the cheapest vertex combination's L1 cost over ‖a‖₁. Brute force over
    /// the vertex triples (Cramer's rule, no LP): a point inside the
    /// polytope lies in the cone of some facet's triangle, so a triple with
    /// weights summing to at most 1 exists.
    fn worst_l1_excess(nh: usize, nv: usize, cases: usize) -> f64 {
        let verts = clean_vertices(nh, nv);
        let facets = inscribed_facets(nh, nv);
        let l1 = |v: [f64; 3]| v[0].abs() + v[1].abs() + v[2].abs();
        let det = |a: [f64; 3], b: [f64; 3], c: [f64; 3]| dot(a, cross(b, c));
        let mut rng = crate::rng::SplitMix64(12345);
        let mut next = || rng.unit();
        let mut worst: f64 = 0.0;
        for _ in 0..cases {
            let d = [next() - 0.5, next() - 0.5, next() - 0.5];
            let n = dot(d, d).sqrt();
            let d = d.map(|c| c / n);
            let t = (0.1 + 0.8 * next()) * extent(&facets, d);
            let a = d.map(|c| c * t);
            let mut best = f64::INFINITY;
            for i in 0..verts.len() {
                for j in i + 1..verts.len() {
                    for k in j + 1..verts.len() {
                        let (u, v, w) = (verts[i], verts[j], verts[k]);
                        let dd = det(u, v, w);
                        if dd.abs() < 1e-9 {
                            continue;
                        }
                        let m = [det(a, v, w) / dd, det(u, a, w) / dd, det(u, v, a) / dd];
                        if m.iter().all(|&x| x >= -1e-12) && m.iter().sum::<f64>() <= 1.0 + 1e-12 {
                            best = best.min(m[0] * l1(u) + m[1] * l1(v) + m[2] * l1(w));
                        }
                    }
                }
            }
            // The triangle inequality: no combination costs less than ‖a‖₁.
            assert!(best >= l1(a) - 1e-9, "{nh}x{nv} {a:?}: {best} < {}", l1(a));
            worst = worst.max(best - l1(a));
        }
        worst
    }

    #[test]
    fn vertex_combinations_cost_the_l1_norm_on_aligned_meshes() {
        for (nh, nv) in [(8, 4), (4, 2), (12, 6)] {
            let worst = worst_l1_excess(nh, nv, 200);
            assert!(
                worst < 1e-9,
                "{nh}x{nv}: a point costs {worst} more than its L1 norm"
            );
        }
        // A mesh whose facets straddle a coordinate plane overcharges some
        // points, which is why the model keeps |a| rows there.
        assert!(worst_l1_excess(6, 3, 200) > 1e-3);
    }

    #[test]
    fn seed_facets_would_leave_the_ball() {
        // The seed's form, for contrast: a circumscribed octagon lets the
        // speed reach v_max / cos(π/8) ≈ 1.082 v_max between facet normals.
        let seed: Vec<Facet> = (0..8)
            .map(|p| {
                let a = std::f64::consts::TAU * p as f64 / 8.0;
                Facet {
                    normal: [a.sin(), a.cos(), 0.0],
                    offset: 1.0,
                }
            })
            .collect();
        let mid = sphere_point(std::f64::consts::PI / 8.0, 0.0);
        assert!(extent(&seed, mid) > 1.08);
    }
}
