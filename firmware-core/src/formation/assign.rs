//! Optimal assignment of robots to places (the Hungarian method of Kuhn and Munkres, in the
//! shortest-augmenting-path form of Jonker and Volgenant): O(k³) for k = max(rows, cols), in a
//! workspace of fixed size that lives wherever its owner does (a `static`, inside
//! [`crate::formation::Protocol`]), no allocation, no recursion.
//!
//! Costs are asked for on demand (`cost(row, col)`), so no k×k matrix is stored: for 64 robots
//! that saves 16 KiB of RAM at the price of recomputing costs (cheap: a subtraction and a square
//! root each). Rectangular problems are padded with zero-cost dummies: with more rows than
//! columns, some rows stay unassigned.
//!
//! **Deterministic**: the same costs, bit for bit, give the same assignment on every robot (the
//! firmware is the same, f32 arithmetic is IEEE and Rust does not contract to FMA), ties included.

use core::fmt;

use crate::config::MAX_ROBOTS;

const K: usize = MAX_ROBOTS + 1;

/// Why an assignment could not be computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssignError {
    /// More rows or columns than [`MAX_ROBOTS`].
    TooLarge,
    /// A cost was NaN or infinite.
    NonFiniteCost,
    /// The output slice is shorter than the number of rows.
    OutputTooShort,
}

impl fmt::Display for AssignError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooLarge => write!(f, "assignment larger than MAX_ROBOTS = {MAX_ROBOTS}"),
            Self::NonFiniteCost => write!(f, "an assignment cost is NaN or infinite"),
            Self::OutputTooShort => write!(f, "output shorter than the number of rows"),
        }
    }
}

impl core::error::Error for AssignError {}

/// The workspace of the Hungarian method for up to [`MAX_ROBOTS`] rows and columns
/// (about 1.6 KiB).
#[derive(Debug, Clone)]
pub struct Hungarian {
    u: [f32; K],
    v: [f32; K],
    minv: [f32; K],
    p: [u8; K],
    way: [u8; K],
    used: [bool; K],
}

impl Default for Hungarian {
    fn default() -> Self {
        Self::new()
    }
}

impl Hungarian {
    /// A workspace (all zero).
    pub const fn new() -> Self {
        Self {
            u: [0.0; K],
            v: [0.0; K],
            minv: [0.0; K],
            p: [0; K],
            way: [0; K],
            used: [false; K],
        }
    }

    /// Assigns each of `rows` rows to a distinct one of `cols` columns so that the sum of
    /// `cost(row, col)` is least; writes `out[row] = Some(col)` (or `None` for rows left over when
    /// rows > cols) and returns the least total cost.
    ///
    /// # Errors
    /// [`AssignError::TooLarge`], [`AssignError::OutputTooShort`], or
    /// [`AssignError::NonFiniteCost`] (then `out` is left all `None`).
    pub fn solve(
        &mut self,
        rows: usize,
        cols: usize,
        mut cost: impl FnMut(usize, usize) -> f32,
        out: &mut [Option<usize>],
    ) -> Result<f32, AssignError> {
        if rows > MAX_ROBOTS || cols > MAX_ROBOTS {
            return Err(AssignError::TooLarge);
        }
        if out.len() < rows {
            return Err(AssignError::OutputTooShort);
        }
        for o in out.iter_mut() {
            *o = None;
        }
        let k = rows.max(cols);
        if k == 0 {
            return Ok(0.0);
        }
        // Padded square problem, 1-based as in the classic formulation; index 0 is the root.
        let mut padded = |i: usize, j: usize| -> Result<f32, AssignError> {
            if i > rows || j > cols {
                return Ok(0.0);
            }
            let c = cost(i - 1, j - 1);
            if c.is_finite() {
                Ok(c)
            } else {
                Err(AssignError::NonFiniteCost)
            }
        };
        self.u[..=k].fill(0.0);
        self.v[..=k].fill(0.0);
        self.p[..=k].fill(0);
        self.way[..=k].fill(0);
        for i in 1..=k {
            self.p[0] = i as u8;
            let mut j0 = 0usize;
            self.minv[..=k].fill(f32::INFINITY);
            self.used[..=k].fill(false);
            // Each pass marks one more column used, so at most k + 1 passes find a free one.
            for _ in 0..=k {
                self.used[j0] = true;
                let i0 = self.p[j0] as usize;
                let mut delta = f32::INFINITY;
                let mut j1 = 0usize;
                for j in 1..=k {
                    if self.used[j] {
                        continue;
                    }
                    let cur = padded(i0, j)? - self.u[i0] - self.v[j];
                    if cur < self.minv[j] {
                        self.minv[j] = cur;
                        self.way[j] = j0 as u8;
                    }
                    if self.minv[j] < delta {
                        delta = self.minv[j];
                        j1 = j;
                    }
                }
                if j1 == 0 {
                    break; // unreachable with finite costs; guards the loop all the same
                }
                for j in 0..=k {
                    if self.used[j] {
                        let row = self.p[j] as usize;
                        self.u[row] += delta;
                        self.v[j] -= delta;
                    } else {
                        self.minv[j] -= delta;
                    }
                }
                j0 = j1;
                if self.p[j0] == 0 {
                    break;
                }
            }
            // Augment along the alternating path back to the root.
            for _ in 0..=k {
                let j1 = self.way[j0] as usize;
                self.p[j0] = self.p[j1];
                j0 = j1;
                if j0 == 0 {
                    break;
                }
            }
        }
        let mut total = 0.0;
        for j in 1..=k {
            let i = self.p[j] as usize;
            if (1..=rows).contains(&i) && j <= cols {
                out[i - 1] = Some(j - 1);
                total += padded(i, j)?;
            }
        }
        Ok(total)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Least total over assignments of exactly min(rows, cols) rows to distinct columns.
    fn brute(rows: usize, cols: usize, c: &[Vec<f32>]) -> f32 {
        fn go(i: usize, left: usize, rows: usize, used: &mut [bool], c: &[Vec<f32>]) -> f32 {
            if left == 0 {
                return 0.0;
            }
            if i == rows || rows - i < left {
                return f32::INFINITY;
            }
            let mut best = go(i + 1, left, rows, used, c); // row i stays out
            for j in 0..used.len() {
                if !used[j] {
                    used[j] = true;
                    best = best.min(c[i][j] + go(i + 1, left - 1, rows, used, c));
                    used[j] = false;
                }
            }
            best
        }
        go(0, rows.min(cols), rows, &mut vec![false; cols], c)
    }

    proptest! {
        #[test]
        fn optimal_against_brute_force(
            rows in 0usize..6, cols in 0usize..6,
            seed in proptest::collection::vec(0.0f32..10.0, 36),
        ) {
            let c: Vec<Vec<f32>> = (0..rows).map(|i| (0..cols).map(|j| seed[i * 6 + j]).collect()).collect();
            let mut h = Hungarian::new();
            let mut out = [None; 6];
            let total = h.solve(rows, cols, |i, j| c[i][j], &mut out).unwrap();
            let best = brute(rows, cols, &c);
            prop_assert!((total - best).abs() < 1e-3, "{total} vs {best}");
            // A valid injective assignment that covers min(rows, cols) rows.
            let mut seen = [false; 6];
            let mut count = 0;
            let mut sum = 0.0;
            for (i, o) in out.iter().take(rows).enumerate() {
                if let Some(j) = *o {
                    prop_assert!(j < cols && !seen[j]);
                    seen[j] = true;
                    count += 1;
                    sum += c[i][j];
                }
            }
            prop_assert_eq!(count, rows.min(cols));
            prop_assert!((sum - total).abs() < 1e-3);
        }
    }

    #[test]
    fn errors() {
        let mut h = Hungarian::new();
        let mut out = [None; 2];
        assert_eq!(
            h.solve(2, 2, |_, _| f32::NAN, &mut out),
            Err(AssignError::NonFiniteCost)
        );
        assert_eq!(
            h.solve(3, 2, |_, _| 1.0, &mut out),
            Err(AssignError::OutputTooShort)
        );
        let mut big = [None; MAX_ROBOTS + 1];
        assert_eq!(
            h.solve(MAX_ROBOTS + 1, 1, |_, _| 1.0, &mut big),
            Err(AssignError::TooLarge)
        );
    }

    #[test]
    fn full_size_is_a_permutation() {
        let mut h = Hungarian::new();
        let mut out = [None; MAX_ROBOTS];
        // Cost |i - j| shifted: identity is optimal with total 0.
        let total = h
            .solve(
                MAX_ROBOTS,
                MAX_ROBOTS,
                |i, j| (i as f32 - j as f32).abs(),
                &mut out,
            )
            .unwrap();
        assert_eq!(total, 0.0);
        for (i, o) in out.iter().enumerate() {
            assert_eq!(*o, Some(i));
        }
    }
}
