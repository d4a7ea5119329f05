//! Small dense real linear algebra (n <= 6) for the lock-in, the fits and the regressions;
//! too small to justify a matrix crate.

use crate::error::AnalysisError;

/// Row-major square matrix of size `n`.
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix {
    n: usize,
    a: Vec<f64>,
}

impl Matrix {
    /// The `n x n` zero matrix.
    pub fn zeros(n: usize) -> Self {
        Self { n, a: vec![0.0; n * n] }
    }

    /// Element `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.a[i * self.n + j]
    }

    /// Sets element `(i, j)`.
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        self.a[i * self.n + j] = v;
    }

    /// Adds `v` to element `(i, j)`.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        self.a[i * self.n + j] += v;
    }

    /// `A^T A` of a column-major list of columns (each of the same length).
    pub fn gram(cols: &[Vec<f64>]) -> Self {
        let n = cols.len();
        let mut m = Self::zeros(n);
        for i in 0..n {
            for j in 0..=i {
                let s: f64 = cols[i].iter().zip(&cols[j]).map(|(a, b)| a * b).sum();
                m.set(i, j, s);
                m.set(j, i, s);
            }
        }
        m
    }

    /// Solves `A x = b` by Gaussian elimination with partial pivoting. A pivot below
    /// `1e-14` times the largest |element| counts as singular.
    pub fn solve(&self, b: &[f64], what: &'static str) -> Result<Vec<f64>, AnalysisError> {
        let n = self.n;
        let mut a = self.a.clone();
        let mut x = b.to_vec();
        let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        if !(scale > 0.0) || !scale.is_finite() {
            return Err(AnalysisError::Singular { what });
        }
        for k in 0..n {
            let p = (k..n).max_by(|&i, &j| a[i * n + k].abs().total_cmp(&a[j * n + k].abs())).unwrap_or(k);
            if a[p * n + k].abs() <= 1e-14 * scale {
                return Err(AnalysisError::Singular { what });
            }
            if p != k {
                for j in 0..n {
                    a.swap(k * n + j, p * n + j);
                }
                x.swap(k, p);
            }
            for i in k + 1..n {
                let m = a[i * n + k] / a[k * n + k];
                if m != 0.0 {
                    for j in k..n {
                        a[i * n + j] -= m * a[k * n + j];
                    }
                    x[i] -= m * x[k];
                }
            }
        }
        for k in (0..n).rev() {
            let mut s = x[k];
            for j in k + 1..n {
                s -= a[k * n + j] * x[j];
            }
            x[k] = s / a[k * n + k];
        }
        Ok(x)
    }

    /// The inverse, column by column.
    pub fn inverse(&self, what: &'static str) -> Result<Self, AnalysisError> {
        let n = self.n;
        let mut inv = Self::zeros(n);
        let mut e = vec![0.0; n];
        for j in 0..n {
            e.iter_mut().for_each(|v| *v = 0.0);
            e[j] = 1.0;
            let col = self.solve(&e, what)?;
            for i in 0..n {
                inv.set(i, j, col[i]);
            }
        }
        Ok(inv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_and_inverts_a_small_system() {
        let mut m = Matrix::zeros(3);
        let vals = [[4.0, 1.0, 2.0], [1.0, 3.0, 0.5], [2.0, 0.5, 5.0]];
        for i in 0..3 {
            for j in 0..3 {
                m.set(i, j, vals[i][j]);
            }
        }
        let x = m.solve(&[1.0, 2.0, 3.0], "test").unwrap();
        for i in 0..3 {
            let r: f64 = (0..3).map(|j| vals[i][j] * x[j]).sum();
            assert!((r - [1.0, 2.0, 3.0][i]).abs() < 1e-14);
        }
        let inv = m.inverse("test").unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|k| vals[i][k] * inv.get(k, j)).sum();
                assert!((p - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn singular_is_an_error() {
        let mut m = Matrix::zeros(2);
        m.set(0, 0, 1.0);
        m.set(0, 1, 2.0);
        m.set(1, 0, 2.0);
        m.set(1, 1, 4.0);
        assert!(matches!(m.solve(&[1.0, 1.0], "t"), Err(AnalysisError::Singular { .. })));
    }
}
