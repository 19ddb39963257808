//! Jordan algebra of the two cones the QP uses: the nonnegative orthant
//! (one row at a time) and the second-order cone of dimension 4,
//! Q⁴ = {(t, u) ∈ ℝ × ℝ³ : ‖u‖ ≤ t}.
//!
//! Each block carries its primal slack s and dual z as a `[f64; 4]` of which
//! a nonnegative row uses component 0 only. The Nesterov–Todd scaling W
//! (λ = W·z = W⁻¹·s) is computed from (s, z) whenever it is needed rather
//! than stored, which keeps the workspace small: it is a handful of flops per
//! block.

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

/// Solves λ ∘ u = v for u (λ in the interior of the cone).
#[inline]
pub fn inv_circ(dim: usize, l: &V4, v: &V4) -> V4 {
    if dim == 1 {
        return [v[0] / l[0], 0.0, 0.0, 0.0];
    }
    let det = soc_det(l);
    let l1v1 = dot3(l, v);
    let u0 = (l[0] * v[0] - l1v1) / det;
    let c = (l1v1 / l[0] - v[0]) / det;
    let il0 = 1.0 / l[0];
    [
        u0,
        v[1] * il0 + c * l[1],
        v[2] * il0 + c * l[2],
        v[3] * il0 + c * l[3],
    ]
}

/// Inner product over the block's `dim` components.
#[inline]
pub fn dot(dim: usize, a: &V4, b: &V4) -> f64 {
    if dim == 1 {
        a[0] * b[0]
    } else {
        a[0] * b[0] + dot3(a, b)
    }
}

/// Largest α ≤ `amax` with v + α·d in the (closed) cone, for v inside it.
pub fn step_length(dim: usize, v: &V4, d: &V4, amax: f64) -> f64 {
    if dim == 1 {
        return if d[0] < 0.0 {
            (-v[0] / d[0]).min(amax)
        } else {
            amax
        };
    }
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

/// Nesterov–Todd scaling of one block.
///
/// Nonnegative row: W = √(s/z). Second-order cone: W = η·W̄ with
/// W̄ = [w₀ w₁ᵀ; w₁ I + w₁w₁ᵀ/(1 + w₀)], w₀² − ‖w₁‖² = 1 (4 × 4, symmetric).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    dim: usize,
    /// Nonnegative: w = √(s/z) in `w[0]`. SOC: the unit vector w̄.
    w: V4,
    /// SOC: η = (det s / det z)^(1/4); nonnegative: unused (1).
    eta: f64,
}

impl Scaling {
    /// The five numbers (w̄, η) of a Q⁴ scaling, for compact caching.
    #[inline]
    pub fn to_raw(self) -> [f64; 5] {
        [self.w[0], self.w[1], self.w[2], self.w[3], self.eta]
    }

    /// A Q⁴ scaling from [`to_raw`](Self::to_raw)'s numbers.
    #[inline]
    pub fn from_raw(r: &[f64; 5]) -> Self {
        Self {
            dim: 4,
            w: [r[0], r[1], r[2], r[3]],
            eta: r[4],
        }
    }

    /// The scaling of (s, z), or `None` when either is not strictly inside
    /// its cone (a numerical failure of the iteration).
    pub fn new(dim: usize, s: &V4, z: &V4) -> Option<Self> {
        if dim == 1 {
            if !(s[0] > 0.0 && z[0] > 0.0) {
                return None;
            }
            // w[1] keeps z/s itself so that W⁻² is bit-identical wherever
            // it is applied (the assembly uses z/s too).
            return Some(Self {
                dim,
                w: [libm::sqrt(s[0] / z[0]), z[0] / s[0], 0.0, 0.0],
                eta: 1.0,
            });
        }
        let ds = soc_det(s);
        let dz = soc_det(z);
        if !(ds > 0.0 && dz > 0.0 && s[0] > 0.0 && z[0] > 0.0) {
            return None;
        }
        let ss = libm::sqrt(ds);
        let zs = libm::sqrt(dz);
        let sb = [s[0] / ss, s[1] / ss, s[2] / ss, s[3] / ss];
        let zb = [z[0] / zs, z[1] / zs, z[2] / zs, z[3] / zs];
        let gamma = libm::sqrt((1.0 + dot(4, &sb, &zb)) * 0.5);
        let k = 0.5 / gamma;
        let mut w = [
            (sb[0] + zb[0]) * k,
            (sb[1] - zb[1]) * k,
            (sb[2] - zb[2]) * k,
            (sb[3] - zb[3]) * k,
        ];
        // Re-normalise so that det(w̄) = 1 holds to rounding.
        let wn = libm::sqrt(soc_det(&w));
        if !(wn > 0.0 && wn.is_finite()) {
            return None;
        }
        for c in &mut w {
            *c /= wn;
        }
        Some(Self {
            dim,
            w,
            eta: libm::sqrt(ss / zs),
        })
    }

    /// W̄·v (sign = +1) or W̄⁻¹·v = J·W̄·J·v (sign = −1).
    #[inline]
    fn wbar(&self, v: &V4, sign: f64) -> V4 {
        let w = &self.w;
        let w1v1 = dot3(w, v);
        let c = sign * v[0] + w1v1 / (1.0 + w[0]);
        [
            w[0] * v[0] + sign * w1v1,
            v[1] + c * w[1],
            v[2] + c * w[2],
            v[3] + c * w[3],
        ]
    }

    /// W·v.
    #[inline]
    pub fn mul_w(&self, v: &V4) -> V4 {
        if self.dim == 1 {
            return [self.w[0] * v[0], 0.0, 0.0, 0.0];
        }
        let r = self.wbar(v, 1.0);
        [
            r[0] * self.eta,
            r[1] * self.eta,
            r[2] * self.eta,
            r[3] * self.eta,
        ]
    }

    /// W⁻¹·v.
    #[inline]
    pub fn mul_winv(&self, v: &V4) -> V4 {
        if self.dim == 1 {
            return [v[0] / self.w[0], 0.0, 0.0, 0.0];
        }
        let r = self.wbar(v, -1.0);
        let k = 1.0 / self.eta;
        [r[0] * k, r[1] * k, r[2] * k, r[3] * k]
    }

    /// W⁻²·v = (WᵀW)⁻¹·v.
    #[inline]
    pub fn mul_w2inv(&self, v: &V4) -> V4 {
        if self.dim == 1 {
            return [self.w[1] * v[0], 0.0, 0.0, 0.0];
        }
        self.mul_winv(&self.mul_winv(v))
    }

    /// W²·v (tests only: the solver never forms W²).
    #[cfg(test)]
    pub fn mul_w2(&self, v: &V4) -> V4 {
        if self.dim == 1 {
            return [v[0] / self.w[1], 0.0, 0.0, 0.0];
        }
        self.mul_w(&self.mul_w(v))
    }

    /// f(W) as a dense 4 × 4 matrix, for a scalar function `f` applied to
    /// W's eigenvalues: √(s/z) for a nonnegative row; η(w₀ + ‖w₁‖) on
    /// (1, u)/√2, η/(w₀ + ‖w₁‖) on (1, −u)/√2 and η across them for the SOC
    /// (u = w₁/‖w₁‖). Building functions of W this way keeps each one as
    /// accurate as its own condition number allows: (W² + εI)⁻¹ ≤ 1/ε and
    /// W(W² + εI)⁻¹ ≤ 1/(2√ε) never pass through W² itself. (Tests compare
    /// [`apply`](Self::apply) with it.)
    #[cfg(test)]
    pub fn spectral(&self, f: impl Fn(f64) -> f64) -> [[f64; 4]; 4] {
        let mut h = [[0.0; 4]; 4];
        if self.dim == 1 {
            h[0][0] = f(self.w[0]);
            return h;
        }
        let n1 = norm3(&self.w);
        let c_perp = f(self.eta);
        for (a, row) in h.iter_mut().enumerate() {
            row[a] = c_perp;
        }
        if n1 <= 0.0 {
            return h;
        }
        let big = self.w[0] + n1; // w₀ − ‖w₁‖ = 1 / (w₀ + ‖w₁‖)
        let c_plus = f(self.eta * big);
        let c_minus = f(self.eta / big);
        let u = [0.0, self.w[1] / n1, self.w[2] / n1, self.w[3] / n1];
        // Σ c± v±v±ᵀ − c_perp (v₊v₊ᵀ + v₋v₋ᵀ), v± = (e₀ ± u)/√2
        let (sp, sm) = (0.5 * (c_plus + c_minus), 0.5 * (c_plus - c_minus));
        let e0 = [1.0, 0.0, 0.0, 0.0];
        for a in 0..4 {
            for b in 0..4 {
                let pp = e0[a] * e0[b] + u[a] * u[b];
                let cross = e0[a] * u[b] + u[a] * e0[b];
                h[a][b] += (sp - c_perp) * pp + sm * cross;
            }
        }
        h
    }

    /// f(W)·v without forming the matrix (same eigen-decomposition as
    /// [`spectral`](Self::spectral)).
    #[inline]
    pub fn apply(&self, f: impl Fn(f64) -> f64, v: &V4) -> V4 {
        if self.dim == 1 {
            return [f(self.w[0]) * v[0], 0.0, 0.0, 0.0];
        }
        let c_perp = f(self.eta);
        let n1 = norm3(&self.w);
        if n1 <= 0.0 {
            return [c_perp * v[0], c_perp * v[1], c_perp * v[2], c_perp * v[3]];
        }
        let big = self.w[0] + n1;
        let c_plus = f(self.eta * big);
        let c_minus = f(self.eta / big);
        let inv = 1.0 / n1;
        let u = [self.w[1] * inv, self.w[2] * inv, self.w[3] * inv];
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

    /// (W² + εI)⁻¹·v.
    #[inline]
    pub fn h_apply(&self, eps: f64, v: &V4) -> V4 {
        if self.dim == 1 {
            return [self.w[1] / (1.0 + eps * self.w[1]) * v[0], 0.0, 0.0, 0.0];
        }
        self.apply(|sg| 1.0 / (sg * sg + eps), v)
    }

    /// W(W² + εI)⁻¹·v.
    #[inline]
    pub fn wh_apply(&self, eps: f64, v: &V4) -> V4 {
        if self.dim == 1 {
            return [
                self.w[0] * self.w[1] / (1.0 + eps * self.w[1]) * v[0],
                0.0,
                0.0,
                0.0,
            ];
        }
        self.apply(|sg| sg / (sg * sg + eps), v)
    }

    /// ε(W² + εI)⁻¹·v.
    #[inline]
    pub fn eh_apply(&self, eps: f64, v: &V4) -> V4 {
        if self.dim == 1 {
            return [
                eps * self.w[1] / (1.0 + eps * self.w[1]) * v[0],
                0.0,
                0.0,
                0.0,
            ];
        }
        self.apply(|sg| eps / (sg * sg + eps), v)
    }

    /// (W² + ε·I)⁻¹ as a dense matrix (tests).
    #[cfg(test)]
    pub fn reg_inv_matrix(&self, eps: f64) -> [[f64; 4]; 4] {
        if self.dim == 1 {
            // (s/z + ε)⁻¹ = z / (s + ε z), with w[1] = z/s: bit-equal to
            // what the assembly uses.
            let mut h = [[0.0; 4]; 4];
            h[0][0] = self.w[1] / (1.0 + eps * self.w[1]);
            return h;
        }
        self.spectral(|sg| 1.0 / (sg * sg + eps))
    }

    /// λ = W·z, the scaled point.
    #[inline]
    pub fn lambda(&self, z: &V4) -> V4 {
        self.mul_w(z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &V4, b: &V4, tol: f64) -> bool {
        (0..4).all(|i| (a[i] - b[i]).abs() <= tol * (1.0 + b[i].abs()))
    }

    #[test]
    fn nt_scaling_maps_z_and_s_to_the_same_point() {
        let s = [3.0, 1.0, -0.5, 0.7];
        let z = [2.0, -0.3, 0.9, 0.2];
        let w = Scaling::new(4, &s, &z).unwrap();
        let l1 = w.mul_w(&z);
        let l2 = w.mul_winv(&s);
        assert!(close(&l1, &l2, 1e-12), "{l1:?} {l2:?}");
        // W⁻¹ inverts W, and the dense W⁻² agrees with the operator.
        let v = [0.4, -1.2, 0.3, 2.0];
        assert!(close(&w.mul_winv(&w.mul_w(&v)), &v, 1e-12));
        let h = w.reg_inv_matrix(0.0);
        let hv: V4 = core::array::from_fn(|a| (0..4).map(|b| h[a][b] * v[b]).sum());
        assert!(close(&hv, &w.mul_w2inv(&v), 1e-12));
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
            let w = Scaling::new(4, &s, &z).unwrap();
            for e in 0..4 {
                let mut v = [0.0; 4];
                v[e] = 1.0;
                // ε = 0 is W⁻² itself (compare with the operator; the near-
                // boundary case is too ill-conditioned to multiply back).
                let h0 = w.reg_inv_matrix(0.0);
                let y0: V4 = core::array::from_fn(|a| (0..4).map(|b| h0[a][b] * v[b]).sum());
                assert!(close(&y0, &w.mul_w2inv(&v), 1e-9), "case {i}: {y0:?}");
                if i == 0 {
                    for eps in [1e-8, 1e-2] {
                        let h = w.reg_inv_matrix(eps);
                        let y: V4 = core::array::from_fn(|a| (0..4).map(|b| h[a][b] * v[b]).sum());
                        let w2y = w.mul_w2(&y);
                        let back: V4 = core::array::from_fn(|i| w2y[i] + eps * y[i]);
                        assert!(close(&back, &v, 1e-9), "eps {eps}: {back:?}");
                    }
                }
                // regularised weights never exceed 1/ε
                let h = w.reg_inv_matrix(1e-8);
                assert!(h[e][e] <= 1e8 * (1.0 + 1e-12));
            }
        }
    }

    #[test]
    fn apply_matches_the_dense_spectral_matrix() {
        let s = [3.0, 1.0, -0.5, 0.7];
        let z = [2.0, -0.3, 0.9, 0.2];
        let w = Scaling::new(4, &s, &z).unwrap();
        let v = [0.4, -1.2, 0.3, 2.0];
        for f in [|x: f64| 1.0 / (x * x + 1e-3), |x: f64| x, |x: f64| 1.0 / x] {
            let m = w.spectral(f);
            let dense: V4 = core::array::from_fn(|a| (0..4).map(|b| m[a][b] * v[b]).sum());
            assert!(close(&w.apply(f, &v), &dense, 1e-12));
        }
        assert!(close(&w.apply(|x| x, &v), &w.mul_w(&v), 1e-12));
        assert!(close(&w.apply(|x| 1.0 / x, &v), &w.mul_winv(&v), 1e-12));
    }

    #[test]
    fn inv_circ_inverts_circ() {
        let l = [2.0, 0.5, -0.4, 1.0];
        let u = [0.3, -1.0, 2.0, 0.1];
        let v = circ(4, &l, &u);
        assert!(close(&inv_circ(4, &l, &v), &u, 1e-12));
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
