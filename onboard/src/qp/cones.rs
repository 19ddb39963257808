//! Jordan algebra of the two cones the QP uses: the nonnegative orthant
//! (one row at a time) and the second-order cone of dimension 4,
//! Q⁴ = {(t, u) ∈ ℝ × ℝ³ : ‖u‖ ≤ t}.
//!
//! Each block carries its primal slack s and dual z as a `[f64; 4]` of which
//! a nonnegative row uses component 0 only. The Nesterov–Todd scaling W
//! (λ = W·z = W⁻¹·s) of a Q⁴ block is computed from (s, z) once per
//! iteration and kept as its eigen-decomposition ([`Scaling`], five
//! numbers); each pass over the rows turns it into the eigenvalues of the
//! functions of W it applies ([`Spectral`], four divisions), after which
//! every product with W, W⁻¹, (W² + εI)⁻¹ or W(W² + εI)⁻¹ is a few
//! multiplications. Square roots and divisions were most of the solver's
//! time before (they form long dependency chains); see docs/method.md.

/// One block's vector (a nonnegative row uses component 0 only).
pub type V4 = [f64; 4];

#[inline]
fn norm3(v: &V4) -> f64 {
    libm::sqrt(v[1] * v[1] + v[2] * v[2] + v[3] * v[3])
}

#[inline]
fn dot3(a: &V4, b: &V4) -> f64 {
    a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
}

/// v₀² − ‖v₁‖², factored to keep accuracy near the boundary.
#[inline]
fn soc_det(v: &V4) -> f64 {
    let n = norm3(v);
    (v[0] - n) * (v[0] + n)
}

/// The smallest eigenvalue of `v` in its cone (negative: outside).
#[inline]
pub fn margin(dim: usize, v: &V4) -> f64 {
    if dim == 1 {
        v[0]
    } else {
        v[0] - norm3(v)
    }
}

/// Adds `a`·e to `v` (e is the cone's identity: 1, or (1, 0, 0, 0)).
#[inline]
pub fn shift(v: &mut V4, a: f64) {
    v[0] += a;
}

/// Jordan product u ∘ v.
#[inline]
pub fn circ(dim: usize, u: &V4, v: &V4) -> V4 {
    if dim == 1 {
        [u[0] * v[0], 0.0, 0.0, 0.0]
    } else {
        let d = u[0] * v[0] + dot3(u, v);
        [
            d,
            u[0] * v[1] + v[0] * u[1],
            u[0] * v[2] + v[0] * u[2],
            u[0] * v[3] + v[0] * u[3],
        ]
    }
}

/// The Q⁴ inverse v⁻¹ = J·v / det v (v in the interior of the cone).
#[inline]
pub fn inverse(v: &V4) -> V4 {
    let k = 1.0 / soc_det(v);
    [k * v[0], -k * v[1], -k * v[2], -k * v[3]]
}

/// Solves λ ∘ u = v for u (λ in the interior of the cone; tests: the solver
/// uses [`inv_circ_and_inverse`]).
#[cfg(test)]
#[inline]
pub fn inv_circ(dim: usize, l: &V4, v: &V4) -> V4 {
    if dim == 1 {
        return [v[0] / l[0], 0.0, 0.0, 0.0];
    }
    inv_circ_and_inverse(l, v).0
}

/// λ\v (as [`inv_circ`]) and λ⁻¹ of a Q⁴ vector λ, sharing the
/// determinant.
#[inline]
pub fn inv_circ_and_inverse(l: &V4, v: &V4) -> (V4, V4) {
    let idet = 1.0 / soc_det(l);
    let il0 = 1.0 / l[0];
    let l1v1 = dot3(l, v);
    let u0 = (l[0] * v[0] - l1v1) * idet;
    let c = (l1v1 * il0 - v[0]) * idet;
    (
        [
            u0,
            v[1] * il0 + c * l[1],
            v[2] * il0 + c * l[2],
            v[3] * il0 + c * l[3],
        ],
        [idet * l[0], -idet * l[1], -idet * l[2], -idet * l[3]],
    )
}

/// Inner product over the block's `dim` components.
#[cfg(test)]
#[inline]
pub fn dot(dim: usize, a: &V4, b: &V4) -> f64 {
    if dim == 1 {
        a[0] * b[0]
    } else {
        a[0] * b[0] + dot3(a, b)
    }
}

/// Largest α ≤ `amax` with v + α·d in the (closed) cone, for v inside it.
#[inline(always)]
pub fn step_length(dim: usize, v: &V4, d: &V4, amax: f64) -> f64 {
    if dim == 1 {
        return if d[0] < 0.0 {
            (-v[0] / d[0]).min(amax)
        } else {
            amax
        };
    }
    // v and v + amax·d both inside: the segment is (the cone is convex),
    // and the ray leaves it beyond amax. Most blocks end here, without a
    // square root or a division.
    let p0 = v[0] + amax * d[0];
    let p = [
        p0,
        v[1] + amax * d[1],
        v[2] + amax * d[2],
        v[3] + amax * d[3],
    ];
    if p0 > 0.0 && p0 * p0 > dot3(&p, &p) {
        return amax;
    }
    soc_exit(v, d, amax)
}

/// The Q⁴ case of [`step_length`] once the ray leaves the cone by `amax`.
#[inline(never)]
fn soc_exit(v: &V4, d: &V4, amax: f64) -> f64 {
    // det(v + α d) = a α² + b α + c with c = det(v) > 0; the first positive
    // root is where the ray leaves the cone.
    let a = soc_det(d);
    let b = 2.0 * (v[0] * d[0] - dot3(v, d));
    let c = soc_det(v).max(0.0);
    let disc = b * b - 4.0 * a * c;
    if (a > 0.0 && b > 0.0) || disc < 0.0 {
        return amax;
    }
    if a == 0.0 {
        return if b < 0.0 { (-c / b).min(amax) } else { amax };
    }
    if c == 0.0 {
        return if a >= 0.0 { amax } else { 0.0 };
    }
    let t = if b >= 0.0 {
        -b - libm::sqrt(disc)
    } else {
        -b + libm::sqrt(disc)
    };
    let r1 = 2.0 * c / t;
    let r2 = t / (2.0 * a);
    let r1 = if r1 < 0.0 { f64::INFINITY } else { r1 };
    let r2 = if r2 < 0.0 { f64::INFINITY } else { r2 };
    amax.min(r1).min(r2)
}

/// Nesterov–Todd scaling of one Q⁴ block, W = η·W̄ with
/// W̄ = [w₀ w₁ᵀ; w₁ I + w₁w₁ᵀ/(1 + w₀)], w₀² − ‖w₁‖² = 1 (4 × 4, symmetric),
/// kept as its eigen-decomposition: eigenvalue ηβ on (1, u)/√2, η/β on
/// (1, −u)/√2 and η on the plane orthogonal to both, with β = w₀ + ‖w₁‖
/// (so w₀ − ‖w₁‖ = 1/β) and u = w₁/‖w₁‖. These five numbers are what a
/// workspace caches per block; every function of W the solver applies is
/// then a few multiplications (see [`Spectral`]), with no square root and
/// no division of its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    /// u, the unit axis of w̄₁ (zero when w̄₁ = 0).
    u: [f64; 3],
    /// η = (det s / det z)^(1/4).
    eta: f64,
    /// β = w̄₀ + ‖w̄₁‖ ≥ 1.
    beta: f64,
}

impl Scaling {
    /// The five numbers (u, η, β), for compact caching.
    #[inline]
    pub fn to_raw(self) -> [f64; 5] {
        [self.u[0], self.u[1], self.u[2], self.eta, self.beta]
    }

    /// A scaling from [`to_raw`](Self::to_raw)'s numbers.
    #[inline]
    pub fn from_raw(r: &[f64; 5]) -> Self {
        Self {
            u: [r[0], r[1], r[2]],
            eta: r[3],
            beta: r[4],
        }
    }

    /// The scaling of (s, z), or `None` when either is not strictly inside
    /// the cone (a numerical failure of the iteration).
    pub fn new(s: &V4, z: &V4) -> Option<Self> {
        // Determinants as v₀² − ‖v₁‖², and below ‖w₁‖ and √det w side by
        // side: the chain of square roots and divisions is four long. (The
        // factored (v₀ − ‖v₁‖)(v₀ + ‖v₁‖) is no more accurate: its ‖v₁‖
        // carries the same relative rounding into the difference.)
        let ds = s[0] * s[0] - dot3(s, s);
        let dz = z[0] * z[0] - dot3(z, z);
        if !(ds > 0.0 && dz > 0.0 && s[0] > 0.0 && z[0] > 0.0) {
            return None;
        }
        let ss = libm::sqrt(ds);
        let zs = libm::sqrt(dz);
        let (is, iz) = (1.0 / ss, 1.0 / zs);
        // w̄ = (s̄ + J·z̄)/√det(s̄ + J·z̄) for the unit-determinant s̄, z̄
        // (the usual 2γ = √(2(1 + s̄ᵀz̄)) is that determinant's root in exact
        // arithmetic; taking it from the vector itself makes det w̄ = 1 hold
        // to rounding).
        let v = [
            s[0] * is + z[0] * iz,
            s[1] * is - z[1] * iz,
            s[2] * is - z[2] * iz,
            s[3] * is - z[3] * iz,
        ];
        let q1 = dot3(&v, &v);
        let n1 = libm::sqrt(q1);
        let vn = libm::sqrt(v[0] * v[0] - q1);
        if !(vn > 0.0 && vn.is_finite()) {
            return None;
        }
        let u = if n1 > 0.0 {
            let i1 = 1.0 / n1;
            [v[1] * i1, v[2] * i1, v[3] * i1]
        } else {
            [0.0; 3]
        };
        Some(Self {
            u,
            eta: libm::sqrt(ss * iz),
            beta: (v[0] + n1) / vn,
        })
    }

    /// The eigenvalues of W and of the functions of W the solver applies,
    /// for regularisation `eps` (four independent divisions: the middle
    /// eigenvalue of (W² + εI)⁻¹ is written β²/(η² + εβ²) so that it does
    /// not wait for η/β).
    #[inline]
    pub fn spectral(&self, eps: f64) -> Spectral {
        let (eta, beta) = (self.eta, self.beta);
        let (e2, b2) = (eta * eta, beta * beta);
        let r = 1.0 / (eta * beta);
        let w = [eta * beta, e2 * r, eta];
        let h = [
            1.0 / (e2 * b2 + eps),
            b2 / (e2 + eps * b2),
            1.0 / (e2 + eps),
        ];
        Spectral {
            u: self.u,
            w,
            winv: [r, b2 * r, beta * r],
            h,
            wh: [w[0] * h[0], w[1] * h[1], w[2] * h[2]],
            eps,
        }
    }

    /// (W² + εI)⁻¹·e₀, the first column (two independent divisions).
    #[inline]
    pub fn h_first_column(&self, eps: f64) -> V4 {
        let (e2, b2) = (self.eta * self.eta, self.beta * self.beta);
        let hp = 1.0 / (e2 * b2 + eps);
        let hm = b2 / (e2 + eps * b2);
        let (a, b) = (0.5 * (hp + hm), 0.5 * (hp - hm));
        [a, b * self.u[0], b * self.u[1], b * self.u[2]]
    }
}

/// One scaling's eigen-decomposition with the eigenvalues of W, W⁻¹,
/// (W² + εI)⁻¹ and W(W² + εI)⁻¹, each a triple (on (1, u)/√2, on
/// (1, −u)/√2, across). Applying a function of W this way keeps it as
/// accurate as its own condition number allows: (W² + εI)⁻¹ ≤ 1/ε and
/// W(W² + εI)⁻¹ ≤ 1/(2√ε) never pass through W² itself, whose condition
/// number near the boundary is ~1e16. Built once per block and pass by
/// [`Scaling::spectral`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spectral {
    u: [f64; 3],
    w: [f64; 3],
    winv: [f64; 3],
    h: [f64; 3],
    wh: [f64; 3],
    eps: f64,
}

impl Spectral {
    /// f(W)·v for f given by its eigenvalues `c`.
    #[inline]
    fn apply(&self, c: &[f64; 3], v: &V4) -> V4 {
        let u = &self.u;
        let (c_plus, c_minus, c_perp) = (c[0], c[1], c[2]);
        let p = v[0];
        let q = u[0] * v[1] + u[1] * v[2] + u[2] * v[3];
        let a = 0.5 * c_plus * (p + q);
        let b = 0.5 * c_minus * (p - q);
        let along = a - b - c_perp * q;
        [
            a + b,
            c_perp * v[1] + along * u[0],
            c_perp * v[2] + along * u[1],
            c_perp * v[3] + along * u[2],
        ]
    }

    /// W·v.
    #[inline]
    pub fn mul_w(&self, v: &V4) -> V4 {
        self.apply(&self.w, v)
    }

    /// W⁻¹·v.
    #[inline]
    pub fn mul_winv(&self, v: &V4) -> V4 {
        self.apply(&self.winv, v)
    }

    /// W⁻²·v = (WᵀW)⁻¹·v (tests).
    #[cfg(test)]
    pub fn mul_w2inv(&self, v: &V4) -> V4 {
        let c = self.winv;
        self.apply(&[c[0] * c[0], c[1] * c[1], c[2] * c[2]], v)
    }

    /// W²·v (tests only: the solver never forms W²).
    #[cfg(test)]
    pub fn mul_w2(&self, v: &V4) -> V4 {
        self.mul_w(&self.mul_w(v))
    }

    /// (W² + εI)⁻¹·v.
    #[inline]
    pub fn h_apply(&self, v: &V4) -> V4 {
        self.apply(&self.h, v)
    }

    /// W(W² + εI)⁻¹·v.
    #[inline]
    pub fn wh_apply(&self, v: &V4) -> V4 {
        self.apply(&self.wh, v)
    }

    /// ε(W² + εI)⁻¹·v.
    #[inline]
    pub fn eh_apply(&self, v: &V4) -> V4 {
        let e = self.eps;
        self.apply(&[e * self.h[0], e * self.h[1], e * self.h[2]], v)
    }

    /// λ = W·z, the scaled point.
    #[inline]
    pub fn lambda(&self, z: &V4) -> V4 {
        self.mul_w(z)
    }

    /// Rows and columns 0..3 of (W² + εI)⁻¹ (all the slack elimination
    /// and the x/y couplings need), from the eigen-decomposition:
    /// H₀₀ = (h₊ + h₋)/2, H₀ᵢ = (h₊ − h₋)/2·uᵢ, Hᵢⱼ = h⊥δᵢⱼ + (H₀₀ − h⊥)uᵢuⱼ.
    #[inline]
    pub fn h_block3(&self) -> [[f64; 3]; 3] {
        let [hp, hm, hq] = self.h;
        let (hs, hd) = (0.5 * (hp + hm), 0.5 * (hp - hm));
        let u = &self.u;
        let k = hs - hq;
        [
            [hs, hd * u[0], hd * u[1]],
            [hd * u[0], hq + k * u[0] * u[0], k * u[0] * u[1]],
            [hd * u[1], k * u[1] * u[0], hq + k * u[1] * u[1]],
        ]
    }

    /// f(W) as a dense 4 × 4 matrix, for f given by its eigenvalues `c`
    /// (tests compare the operators with it).
    #[cfg(test)]
    pub fn dense(&self, c: &[f64; 3]) -> [[f64; 4]; 4] {
        let mut h = [[0.0; 4]; 4];
        for b in 0..4 {
            let mut e = [0.0; 4];
            e[b] = 1.0;
            let col = self.apply(c, &e);
            for a in 0..4 {
                h[a][b] = col[a];
            }
        }
        h
    }

    /// The eigenvalues of (W² + εI)⁻¹ (tests).
    #[cfg(test)]
    pub fn h_eigenvalues(&self) -> [f64; 3] {
        self.h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &V4, b: &V4, tol: f64) -> bool {
        (0..4).all(|i| (a[i] - b[i]).abs() <= tol * (1.0 + b[i].abs()))
    }

    /// W from its textbook form η·[w₀ w₁ᵀ; w₁ I + w₁w₁ᵀ/(1 + w₀)], built
    /// independently of the eigen-decomposition.
    fn dense_w(s: &V4, z: &V4) -> [[f64; 4]; 4] {
        let (ds, dz) = (s[0] * s[0] - dot3(s, s), z[0] * z[0] - dot3(z, z));
        let (ss, zs) = (ds.sqrt(), dz.sqrt());
        let sb: V4 = core::array::from_fn(|i| s[i] / ss);
        let zb: V4 = core::array::from_fn(|i| z[i] / zs);
        let g = ((1.0 + dot(4, &sb, &zb)) / 2.0).sqrt();
        let w: V4 = core::array::from_fn(|i| {
            if i == 0 {
                (sb[0] + zb[0]) / (2.0 * g)
            } else {
                (sb[i] - zb[i]) / (2.0 * g)
            }
        });
        let eta = (ds / dz).powf(0.25);
        let mut m = [[0.0; 4]; 4];
        m[0][0] = w[0];
        for i in 1..4 {
            m[0][i] = w[i];
            m[i][0] = w[i];
            for j in 1..4 {
                m[i][j] = f64::from(u8::from(i == j)) + w[i] * w[j] / (1.0 + w[0]);
            }
        }
        m.map(|r| r.map(|x| eta * x))
    }

    fn mat_vec(m: &[[f64; 4]; 4], v: &V4) -> V4 {
        core::array::from_fn(|a| (0..4).map(|b| m[a][b] * v[b]).sum())
    }

    #[test]
    fn nt_scaling_maps_z_and_s_to_the_same_point() {
        let s = [3.0, 1.0, -0.5, 0.7];
        let z = [2.0, -0.3, 0.9, 0.2];
        let w = Scaling::new(&s, &z).unwrap().spectral(0.0);
        let l1 = w.mul_w(&z);
        let l2 = w.mul_winv(&s);
        assert!(close(&l1, &l2, 1e-12), "{l1:?} {l2:?}");
        // The eigen form is the textbook W; W⁻¹ inverts it; W⁻² agrees.
        let v = [0.4, -1.2, 0.3, 2.0];
        assert!(close(&w.mul_w(&v), &mat_vec(&dense_w(&s, &z), &v), 1e-12));
        assert!(close(&w.mul_winv(&w.mul_w(&v)), &v, 1e-12));
        assert!(close(&w.mul_w2inv(&w.mul_w2(&v)), &v, 1e-12));
    }

    #[test]
    fn regularised_inverse_inverts_w2_plus_eps() {
        let cases = [
            ([3.0, 1.0, -0.5, 0.7], [2.0, -0.3, 0.9, 0.2]),
            // both close to the boundary, nearly complementary
            ([1.0, 1.0 - 1e-9, 0.0, 0.0], [1.0, -(1.0 - 1e-7), 0.0, 1e-9]),
            ([5.0, 0.0, 0.0, 0.0], [1e-6, 0.0, 0.0, 0.0]),
        ];
        for (i, (s, z)) in cases.into_iter().enumerate() {
            let sc = Scaling::new(&s, &z).unwrap();
            for e in 0..4 {
                let mut v = [0.0; 4];
                v[e] = 1.0;
                // ε = 0 is W⁻² itself (compare with W⁻¹ twice; the near-
                // boundary case is too ill-conditioned to multiply back).
                let w0 = sc.spectral(0.0);
                let y0 = w0.h_apply(&v);
                assert!(close(&y0, &w0.mul_w2inv(&v), 1e-9), "case {i}: {y0:?}");
                let two = w0.mul_winv(&w0.mul_winv(&v));
                assert!(close(&y0, &two, 1e-6), "case {i}: {y0:?} {two:?}");
                let eps_list: &[f64] = if i == 0 { &[1e-8, 1e-2] } else { &[1e-8] };
                for &eps in eps_list {
                    let w = sc.spectral(eps);
                    let y = w.h_apply(&v);
                    if i == 0 {
                        let w2y = w.mul_w2(&y);
                        let back: V4 = core::array::from_fn(|i| w2y[i] + eps * y[i]);
                        assert!(close(&back, &v, 1e-9), "eps {eps}: {back:?}");
                        // W(W² + εI)⁻¹ is W times it (near the boundary
                        // only the spectral form is accurate).
                        assert!(close(&w.wh_apply(&v), &w.mul_w(&y), 1e-9));
                    }
                    // ε(W² + εI)⁻¹ is ε times it; the first column is the
                    // operator's.
                    let ey: V4 = core::array::from_fn(|i| eps * y[i]);
                    assert!(close(&w.eh_apply(&v), &ey, 1e-12));
                    if e == 0 {
                        assert!(close(&sc.h_first_column(eps), &y, 1e-12));
                    }
                    if e < 3 {
                        let b = w.h_block3();
                        for a in 0..3 {
                            let d = (b[a][e] - y[a]).abs();
                            assert!(d <= 1e-9 * (1.0 + y[a].abs()), "{a} {e}");
                        }
                    }
                    // regularised weights never exceed 1/ε
                    let h = w.dense(&w.h_eigenvalues());
                    assert!(h[e][e] <= (1.0 / eps) * (1.0 + 1e-12));
                }
            }
        }
    }

    #[test]
    fn inv_circ_inverts_circ() {
        let l = [2.0, 0.5, -0.4, 1.0];
        let u = [0.3, -1.0, 2.0, 0.1];
        let v = circ(4, &l, &u);
        assert!(close(&inv_circ(4, &l, &v), &u, 1e-12));
        let (u2, li) = inv_circ_and_inverse(&l, &v);
        assert_eq!(u2, inv_circ(4, &l, &v));
        assert!(close(&li, &inverse(&l), 1e-15));
        assert!(close(&circ(4, &l, &li), &[1.0, 0.0, 0.0, 0.0], 1e-12));
    }

    #[test]
    fn step_length_stops_at_the_boundary() {
        let v = [2.0, 0.0, 0.0, 0.0];
        let d = [-1.0, 1.0, 0.0, 0.0];
        // 2 − α = α  →  α = 1
        let a = step_length(4, &v, &d, 10.0);
        assert!((a - 1.0).abs() < 1e-12, "{a}");
        assert_eq!(step_length(4, &v, &[1.0, 0.0, 0.0, 0.0], 10.0), 10.0);
        assert_eq!(step_length(1, &[2.0; 4], &[-4.0; 4], 1.0), 0.5);
    }
}
