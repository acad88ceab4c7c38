//! Symmetric banded normal equations H·x = b and their Cholesky solve.
//!
//! A uniform cubic B-spline couples only control points less than [`super::bspline::ORDER`]
//! apart, so JᵀJ of any spline least-squares problem with d unknowns per control point is banded
//! with half-bandwidth 4·d − 1. The lower band is stored row by row (entry (i, j), j ≤ i, at
//! `i·(w + 1) + (i − j)`), and the banded Cholesky factorisation H = L·Lᵀ keeps L inside the same
//! band (Golub & Van Loan, "Matrix Computations", Alg. 4.3.5): O(n·w²) time, O(n·w) memory, so
//! ~600 control points × 6 dof (10 s at 1/60 s knots) take a few million flops.

use super::{Result, TrajectoryError};

/// Symmetric banded H (lower band stored) and right-hand side b.
#[derive(Debug, Clone, PartialEq)]
pub struct BandedNormalEquations {
    size: usize,
    half_bandwidth: usize,
    band: Vec<f64>,
    rhs: Vec<f64>,
}

impl BandedNormalEquations {
    /// Zero equations of `size` unknowns; entries farther than `half_bandwidth` off the diagonal
    /// are structurally zero.
    pub fn new(size: usize, half_bandwidth: usize) -> Self {
        Self { size, half_bandwidth, band: vec![0.0; size * (half_bandwidth + 1)], rhs: vec![0.0; size] }
    }

    /// Number of unknowns.
    pub fn size(&self) -> usize {
        self.size
    }

    fn index(&self, row: usize, column: usize) -> usize {
        row * (self.half_bandwidth + 1) + (row - column)
    }

    /// H_ii.
    pub fn diagonal(&self, i: usize) -> f64 {
        self.band[self.index(i, i)]
    }

    /// H_ii += value.
    pub fn add_to_diagonal(&mut self, i: usize, value: f64) {
        let k = self.index(i, i);
        self.band[k] += value;
    }

    /// The right-hand side b.
    pub fn rhs(&self) -> &[f64] {
        &self.rhs
    }

    /// Adds one block of residual rows r with Jacobian J (row-major, `rows × columns.len()`, the
    /// columns naming unknowns): H += JᵀJ, b −= Jᵀr (the Gauss–Newton step solves H·x = b).
    pub fn accumulate(&mut self, columns: &[usize], jacobian: &[f64], residual: &[f64]) -> Result<()> {
        let width = columns.len();
        if jacobian.len() != width * residual.len() {
            return Err(TrajectoryError::Fit(format!("Jacobian has {} entries for {} × {width}", jacobian.len(), residual.len())));
        }
        if columns.iter().any(|&c| c >= self.size) {
            return Err(TrajectoryError::Fit(format!("an unknown index is beyond {}", self.size)));
        }
        let (lowest, highest) = (columns.iter().min().copied().unwrap_or(0), columns.iter().max().copied().unwrap_or(0));
        if highest - lowest > self.half_bandwidth {
            return Err(TrajectoryError::Fit(format!("unknowns {lowest} and {highest} lie outside the band {}", self.half_bandwidth)));
        }
        for (a, &ca) in columns.iter().enumerate() {
            let column_a = jacobian.iter().skip(a).step_by(width);
            self.rhs[ca] -= column_a.clone().zip(residual).map(|(j, r)| j * r).sum::<f64>();
            for (b, &cb) in columns.iter().enumerate() {
                if cb > ca {
                    continue;
                }
                let dot: f64 = column_a.clone().zip(jacobian.iter().skip(b).step_by(width)).map(|(x, y)| x * y).sum();
                let k = self.index(ca, cb);
                self.band[k] += dot;
            }
        }
        Ok(())
    }

    /// Solves H·x = b by banded Cholesky; an error when H is not positive definite.
    pub fn solve(&self) -> Result<Vec<f64>> {
        let (n, w) = (self.size, self.half_bandwidth);
        let mut l = self.band.clone();
        for j in 0..n {
            let row_start = j.saturating_sub(w);
            let mut diagonal = l[self.index(j, j)];
            for k in row_start..j {
                diagonal -= l[self.index(j, k)].powi(2);
            }
            if !(diagonal > 0.0) {
                return Err(TrajectoryError::Fit(format!("normal equations not positive definite at unknown {j} (pivot {diagonal:e})")));
            }
            let pivot = diagonal.sqrt();
            let jj = self.index(j, j);
            l[jj] = pivot;
            for i in j + 1..(j + w + 1).min(n) {
                let mut value = l[self.index(i, j)];
                for k in i.saturating_sub(w)..j {
                    value -= l[self.index(i, k)] * l[self.index(j, k)];
                }
                let ij = self.index(i, j);
                l[ij] = value / pivot;
            }
        }
        let mut x = self.rhs.clone();
        for i in 0..n {
            let mut value = x[i];
            for k in i.saturating_sub(w)..i {
                value -= l[self.index(i, k)] * x[k];
            }
            x[i] = value / l[self.index(i, i)];
        }
        for i in (0..n).rev() {
            let mut value = x[i];
            for k in i + 1..(i + w + 1).min(n) {
                value -= l[self.index(k, i)] * x[k];
            }
            x[i] = value / l[self.index(i, i)];
        }
        Ok(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn banded_solve_matches_a_dense_solve() {
        let (n, w) = (40, 5);
        let mut equations = BandedNormalEquations::new(n, w);
        let mut dense = DMatrix::<f64>::zeros(n, n);
        let mut dense_rhs = DVector::<f64>::zeros(n);
        for start in 0..n - w {
            let columns: Vec<usize> = (start..start + w + 1).collect();
            let jacobian: Vec<f64> =
                (0..2 * columns.len()).map(|k| ((k * 7 + start * 13) % 11) as f64 - 5.0 + 0.1 * start as f64).collect();
            let residual = [0.5 - start as f64 * 0.01, 1.5];
            equations.accumulate(&columns, &jacobian, &residual).unwrap();
            for r in 0..2 {
                for (a, &ca) in columns.iter().enumerate() {
                    dense_rhs[ca] -= jacobian[r * columns.len() + a] * residual[r];
                    for (b, &cb) in columns.iter().enumerate() {
                        dense[(ca, cb)] += jacobian[r * columns.len() + a] * jacobian[r * columns.len() + b];
                    }
                }
            }
        }
        for i in 0..n {
            equations.add_to_diagonal(i, 1.0);
            dense[(i, i)] += 1.0;
        }
        let x = equations.solve().unwrap();
        let expected = dense.clone().cholesky().unwrap().solve(&dense_rhs);
        let error = (DVector::from_vec(x) - &expected).norm();
        assert!(error < 1e-10 * expected.norm(), "{error}");
        assert!(equations.accumulate(&[0, w + 1], &[1.0, 1.0], &[1.0]).is_err());
        assert!(BandedNormalEquations::new(3, 1).solve().is_err());
    }
}
