//! Banded Cholesky factorisation, in its square-root-free form
//! M = L·D·Lᵀ (L unit lower triangular), in fixed storage.
//!
//! The trajectory QP's reduced normal matrix couples only waypoints at most
//! two steps apart, so with the (x, y) of each waypoint stored next to each
//! other its half-bandwidth is 5. Factoring costs O(n·b²) and solving
//! O(n·b), with no allocation: the caller owns a `BandedCholesky` whose
//! capacity is in its type. Both are chains of dependent operations from
//! row to row, so they are written to keep those chains short: no square
//! root on the diagonal (that is what D is for), and in every sum the term
//! that waits for the row just computed comes last.

use core::fmt;
use core::ops::{Add, Div, Mul, Sub};

/// The number type of a factorisation: f64 for the interior-point method,
/// f32 for the first-order re-solve (the Cortex-M4F's FPU is single
/// precision). Both run the very same operations in the same order.
pub trait Scalar:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// Neither NaN nor infinite.
    fn finite(self) -> bool;
}

impl Scalar for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    #[inline]
    fn finite(self) -> bool {
        self.is_finite()
    }
}

impl Scalar for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    #[inline]
    fn finite(self) -> bool {
        self.is_finite()
    }
}

/// Failure of a factorisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BandError {
    /// The dimension exceeds the capacity `N`.
    Capacity,
    /// A pivot was not positive (or not finite) at this row: the matrix is
    /// not numerically positive definite.
    NotPositiveDefinite(usize),
}

impl fmt::Display for BandError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Capacity => write!(f, "matrix dimension exceeds the band capacity"),
            Self::NotPositiveDefinite(i) => write!(f, "non-positive pivot at row {i}"),
        }
    }
}

impl core::error::Error for BandError {}

/// A symmetric positive definite matrix of dimension ≤ `N` with
/// half-bandwidth `W − 1`, and after [`factor`](Self::factor) its Cholesky
/// factor, both in the same `N × W` lower-band array.
#[derive(Debug, Clone)]
pub struct BandedCholesky<const N: usize, const W: usize, T: Scalar = f64> {
    n: usize,
    /// `band[i][d]` = M(i, i − d) before, L(i, i − d) after factoring,
    /// except the diagonal `band[i][0]`, which holds 1 / D(i, i) after
    /// factoring (L's unit diagonal is not stored): the solves only ever
    /// divide by it, and a separate reciprocal array would cost 8·N bytes
    /// (N × W, lower band; entries with i − d < 0 unused).
    band: [[T; W]; N],
}

impl<const N: usize, const W: usize, T: Scalar> Default for BandedCholesky<N, W, T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const W: usize, T: Scalar> BandedCholesky<N, W, T> {
    /// An empty (dimension 0) matrix.
    pub const fn new() -> Self {
        const { assert!(W >= 1, "the band must hold the diagonal") };
        Self {
            n: 0,
            band: [[T::ZERO; W]; N],
        }
    }

    /// Current dimension.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Sets the dimension to `n` and every entry to zero.
    pub fn reset(&mut self, n: usize) -> Result<(), BandError> {
        if n > N {
            return Err(BandError::Capacity);
        }
        self.n = n;
        for row in self.band.iter_mut().take(n) {
            *row = [T::ZERO; W];
        }
        Ok(())
    }

    /// Adds `v` to M(i, j) for `i ≥ j` (the lower triangle; the matrix is
    /// symmetric).
    ///
    /// # Panics
    /// If `j > i`, `i ≥ dim()` or `i − j ≥ W`: the caller's sparsity
    /// pattern is wrong, a programming error.
    #[inline]
    pub fn add_lower(&mut self, i: usize, j: usize, v: T) {
        assert!(j <= i && i < self.n && i - j < W, "entry outside the band");
        self.band[i][i - j] = self.band[i][i - j] + v;
    }

    /// Adds the 2 × 2 block `m` at rows i, i + 1 and columns j, j + 1
    /// (i ≥ j); for i = j only its lower triangle is read (`m` is then
    /// symmetric).
    ///
    /// # Panics
    /// If the block reaches outside the lower band or past `dim()`: the
    /// caller's sparsity pattern is wrong, a programming error.
    #[inline]
    pub fn add_lower_2x2(&mut self, i: usize, j: usize, m: &[[T; 2]; 2]) {
        assert!(
            j <= i && i + 1 < self.n && i + 1 - j < W,
            "block outside the band"
        );
        let d = i - j;
        let b = &mut self.band;
        if d == 0 {
            b[i][0] = b[i][0] + m[0][0];
            b[i + 1][1] = b[i + 1][1] + m[1][0];
            b[i + 1][0] = b[i + 1][0] + m[1][1];
        } else {
            b[i][d] = b[i][d] + m[0][0];
            b[i][d - 1] = b[i][d - 1] + m[0][1];
            b[i + 1][d + 1] = b[i + 1][d + 1] + m[1][0];
            b[i + 1][d] = b[i + 1][d] + m[1][1];
        }
    }

    /// Factors in place. On error the contents are unusable until `reset`.
    pub fn factor(&mut self) -> Result<(), BandError> {
        let kd = W - 1;
        for i in 0..self.n {
            let lo = i.saturating_sub(kd);
            // u[d] = L(i, i − d)·D(i − d), the row's terms before scaling.
            let mut u = [T::ZERO; W];
            let mut row = self.band[i];
            for j in lo..i {
                // M(i,j) − Σ_k L(i,k)·D(k)·L(j,k), k in [lo, j), nearest k
                // (the one just computed) last.
                let lj = &self.band[j];
                let mut t = row[i - j];
                for k in lo..j {
                    t = t - u[i - k] * lj[j - k];
                }
                u[i - j] = t;
                row[i - j] = t * lj[0];
            }
            let mut d = row[0];
            for k in lo..i {
                d = d - u[i - k] * row[i - k];
            }
            if !(d > T::ZERO && d.finite()) {
                return Err(BandError::NotPositiveDefinite(i));
            }
            row[0] = T::ONE / d;
            self.band[i] = row;
        }
        Ok(())
    }

    /// Solves M·x = b in place (`b` becomes x) with the factor.
    ///
    /// # Panics
    /// If `b.len() < dim()`.
    pub fn solve_in_place(&self, b: &mut [T]) {
        let n = self.n;
        let kd = W - 1;
        let b = &mut b[..n];
        // L·y = b (unit diagonal), nearest term last
        for i in 0..n {
            let row = &self.band[i];
            let mut sum = b[i];
            for k in i.saturating_sub(kd)..i {
                sum = sum - row[i - k] * b[k];
            }
            b[i] = sum;
        }
        // D·Lᵀ·x = y, nearest term last
        for i in (0..n).rev() {
            let mut sum = b[i] * self.band[i][0];
            for k in ((i + 1)..n.min(i + W)).rev() {
                sum = sum - self.band[k][k - i] * b[k];
            }
            b[i] = sum;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_pentadiagonal_system() {
        // M = tridiag/pentadiag SPD: 6 on the diagonal, -2 and 0.5 off it.
        const N: usize = 7;
        let mut m = BandedCholesky::<N, 3>::new();
        m.reset(N).unwrap();
        for i in 0..N {
            m.add_lower(i, i, 6.0);
            if i >= 1 {
                m.add_lower(i, i - 1, -2.0);
            }
            if i >= 2 {
                m.add_lower(i, i - 2, 0.5);
            }
        }
        let x_true: [f64; N] = [1.0, -2.0, 3.0, 0.5, -1.5, 2.5, 4.0];
        let mut b = [0.0; N];
        for i in 0..N {
            for j in 0..N {
                let d = i.abs_diff(j);
                let v = match d {
                    0 => 6.0,
                    1 => -2.0,
                    2 => 0.5,
                    _ => 0.0,
                };
                b[i] += v * x_true[j];
            }
        }
        m.factor().unwrap();
        m.solve_in_place(&mut b);
        for i in 0..N {
            assert!((b[i] - x_true[i]).abs() < 1e-12, "{i}: {}", b[i]);
        }
    }

    #[test]
    fn blocks_add_like_entries() {
        let mut a = BandedCholesky::<6, 6>::new();
        let mut b = BandedCholesky::<6, 6>::new();
        a.reset(6).unwrap();
        b.reset(6).unwrap();
        let m = [[1.0, 2.0], [3.0, 4.0]];
        a.add_lower_2x2(4, 0, &m);
        a.add_lower_2x2(2, 2, &[[5.0, 6.0], [6.0, 7.0]]);
        for (r, c, v) in [(4, 0, 1.0), (4, 1, 2.0), (5, 0, 3.0), (5, 1, 4.0)] {
            b.add_lower(r, c, v);
        }
        for (r, c, v) in [(2, 2, 5.0), (3, 2, 6.0), (3, 3, 7.0)] {
            b.add_lower(r, c, v);
        }
        assert_eq!(a.band, b.band);
    }

    #[test]
    fn indefinite_is_an_error_not_a_panic() {
        let mut m = BandedCholesky::<3, 2>::new();
        m.reset(3).unwrap();
        m.add_lower(0, 0, 1.0);
        m.add_lower(1, 0, 2.0);
        m.add_lower(1, 1, 1.0);
        m.add_lower(2, 2, 1.0);
        assert_eq!(m.factor(), Err(BandError::NotPositiveDefinite(1)));
        assert_eq!(m.reset(4), Err(BandError::Capacity));
    }
}
