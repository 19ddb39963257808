//! The linear assignment problem, solved exactly (Hungarian method).
//!
//! Given a cost matrix with `rows` ≤ `cols` (drones × target points), find
//! the injective map row → column of least total cost. This is the shortest
//! augmenting path form with dual potentials u (rows) and v (columns):
//! rows are added one at a time, each by a Dijkstra-like search over
//! reduced costs c(i, j) − u_i − v_j ≥ 0, so the whole solve is
//! O(rows² · cols). No allocation beyond a few vectors of length `cols`.

/// An optimal assignment.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// `column[i]`: the column given to row i (all different).
    pub column: Vec<usize>,
    /// Σ_i cost(i, column[i]).
    pub cost: f64,
}

/// Solves the assignment of `rows` rows to `cols` ≥ `rows` columns with
/// `cost(i, j)` (finite). Returns `None` when `rows > cols` or a cost is
/// not finite.
pub fn solve(rows: usize, cols: usize, cost: impl Fn(usize, usize) -> f64) -> Option<Assignment> {
    if rows > cols {
        return None;
    }
    // 1-based internally: index 0 is the virtual column that starts each
    // augmenting path.
    let mut u = vec![0.0f64; rows + 1];
    let mut v = vec![0.0f64; cols + 1];
    let mut owner = vec![0usize; cols + 1]; // row assigned to column j, 0 = free
    let mut way = vec![0usize; cols + 1];
    let mut min_to = vec![0.0f64; cols + 1];
    let mut used = vec![false; cols + 1];
    for i in 1..=rows {
        owner[0] = i;
        let mut j0 = 0usize;
        min_to.iter_mut().for_each(|m| *m = f64::INFINITY);
        used.iter_mut().for_each(|x| *x = false);
        loop {
            used[j0] = true;
            let i0 = owner[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=cols {
                if used[j] {
                    continue;
                }
                let c = cost(i0 - 1, j - 1);
                if !c.is_finite() {
                    return None;
                }
                let reduced = c - u[i0] - v[j];
                if reduced < min_to[j] {
                    min_to[j] = reduced;
                    way[j] = j0;
                }
                if min_to[j] < delta {
                    delta = min_to[j];
                    j1 = j;
                }
            }
            for j in 0..=cols {
                if used[j] {
                    u[owner[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_to[j] -= delta;
                }
            }
            j0 = j1;
            if owner[j0] == 0 {
                break;
            }
        }
        // Flip the augmenting path back to the virtual column.
        loop {
            let j1 = way[j0];
            owner[j0] = owner[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut column = vec![0usize; rows];
    for j in 1..=cols {
        if owner[j] != 0 {
            column[owner[j] - 1] = j - 1;
        }
    }
    let cost = column.iter().enumerate().map(|(i, &j)| cost(i, j)).sum();
    Some(Assignment { column, cost })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Least cost over every injective map, by enumeration.
    fn brute(rows: usize, cols: usize, c: &[Vec<f64>]) -> f64 {
        fn go(i: usize, rows: usize, used: &mut Vec<bool>, c: &[Vec<f64>]) -> f64 {
            if i == rows {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for j in 0..used.len() {
                if !used[j] {
                    used[j] = true;
                    best = best.min(c[i][j] + go(i + 1, rows, used, c));
                    used[j] = false;
                }
            }
            best
        }
        go(0, rows, &mut vec![false; cols], c)
    }

    #[test]
    fn small_known_case() {
        let c = [[4.0, 1.0, 3.0], [2.0, 0.0, 5.0], [3.0, 2.0, 2.0]];
        let a = solve(3, 3, |i, j| c[i][j]).unwrap();
        assert_eq!(a.column, vec![1, 0, 2]);
        assert_eq!(a.cost, 5.0);
        assert!(solve(3, 2, |_, _| 0.0).is_none());
        assert!(solve(1, 2, |_, j| if j == 0 { f64::NAN } else { 1.0 }).is_none());
        assert_eq!(solve(0, 3, |_, _| 1.0).unwrap().column, Vec::<usize>::new());
    }

    proptest! {
        #[test]
        fn matches_enumeration(
            rows in 1usize..6,
            extra in 0usize..3,
            seed in proptest::collection::vec(0.0f64..10.0, 48),
        ) {
            let cols = rows + extra;
            let c: Vec<Vec<f64>> = (0..rows)
                .map(|i| (0..cols).map(|j| seed[i * 8 + j]).collect())
                .collect();
            let a = solve(rows, cols, |i, j| c[i][j]).unwrap();
            let mut seen = a.column.clone();
            seen.sort_unstable();
            seen.dedup();
            prop_assert_eq!(seen.len(), rows);
            prop_assert!((a.cost - brute(rows, cols, &c)).abs() < 1e-9);
        }
    }
}
