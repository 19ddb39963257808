//! Banded Cholesky factorisation M = L·Lᵀ in fixed storage.
//!
//! The trajectory QP's reduced normal matrix couples only waypoints at most
//! two steps apart, so with the (x, y) of each waypoint stored next to each
//! other its half-bandwidth is 5. Factoring costs O(n·b²) and solving
//! O(n·b), with no allocation: the caller owns a `BandedCholesky` whose
//! capacity is in its type.

use core::fmt;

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
pub struct BandedCholesky<const N: usize, const W: usize> {
    n: usize,
    /// `band[i][d]` = M(i, i − d) before, L(i, i − d) after factoring,
    /// except the diagonal `band[i][0]`, which holds 1 / L(i, i) after
    /// factoring: the solves only ever divide by it, and a separate
    /// reciprocal array would cost 8·N bytes (N × W, lower band; entries
    /// with i − d < 0 unused).
    band: [[f64; W]; N],
}

impl<const N: usize, const W: usize> Default for BandedCholesky<N, W> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const W: usize> BandedCholesky<N, W> {
    /// An empty (dimension 0) matrix.
    pub const fn new() -> Self {
        const { assert!(W >= 1, "the band must hold the diagonal") };
        Self {
            n: 0,
            band: [[0.0; W]; N],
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
            *row = [0.0; W];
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
    pub fn add_lower(&mut self, i: usize, j: usize, v: f64) {
        assert!(j <= i && i < self.n && i - j < W, "entry outside the band");
        self.band[i][i - j] += v;
    }

    /// Factors in place. On error the contents are unusable until `reset`.
    pub fn factor(&mut self) -> Result<(), BandError> {
        let kd = W - 1;
        for i in 0..self.n {
            let lo = i.saturating_sub(kd);
            for j in lo..=i {
                // M(i,j) − Σ_k L(i,k)·L(j,k) over k in [max(lo, j−kd), j).
                let mut sum = self.band[i][i - j];
                for k in lo..j {
                    sum -= self.band[i][i - k] * self.band[j][j - k];
                }
                if j == i {
                    if !(sum > 0.0 && sum.is_finite()) {
                        return Err(BandError::NotPositiveDefinite(i));
                    }
                    // k < j keeps every product off the diagonal, so the
                    // reciprocal stored there is never read as L(i, i).
                    self.band[i][0] = 1.0 / libm::sqrt(sum);
                } else {
                    self.band[i][i - j] = sum * self.band[j][0];
                }
            }
        }
        Ok(())
    }

    /// Solves M·x = b in place (`b` becomes x) with the factor.
    ///
    /// # Panics
    /// If `b.len() < dim()`.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let n = self.n;
        let kd = W - 1;
        let b = &mut b[..n];
        // L·y = b
        for i in 0..n {
            let mut sum = b[i];
            for k in i.saturating_sub(kd)..i {
                sum -= self.band[i][i - k] * b[k];
            }
            b[i] = sum * self.band[i][0];
        }
        // Lᵀ·x = y
        for i in (0..n).rev() {
            let mut sum = b[i];
            for k in (i + 1)..n.min(i + W) {
                sum -= self.band[k][k - i] * b[k];
            }
            b[i] = sum * self.band[i][0];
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
