//! Small dense Cholesky on the leading `n × n` block of a 6 × 6 matrix (n ≤ 6), on the stack.
//!
//! The contact algorithms work with blocks of size `d` and `6 − d`; storing them in
//! `Matrix6` with zero padding keeps every call allocation-free.

use nalgebra::{Matrix6, Vector6};

/// Relative size below which a pivot `l_jj² / a_jj` counts as zero.
pub(crate) const PIVOT_TOL: f64 = 1e-12;

/// Lower Cholesky factor `L` (`A = L Lᵀ`) of the leading `n × n` block of `a`; entries outside
/// the block are zero. `Err(j)` when pivot `j` is not positive (relative to `a_jj`).
pub(crate) fn cholesky(a: &Matrix6<f64>, n: usize) -> Result<Matrix6<f64>, usize> {
    let mut l = Matrix6::zeros();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d > PIVOT_TOL * a[(j, j)].abs()) || !d.is_finite() {
            return Err(j);
        }
        let ljj = d.sqrt();
        l[(j, j)] = ljj;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / ljj;
        }
    }
    Ok(l)
}

/// Solve `L Lᵀ x = b` in place on the first `n` entries of `b`.
pub(crate) fn solve_vec(l: &Matrix6<f64>, n: usize, b: &mut Vector6<f64>) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// Solve `L Lᵀ X = B` in place on the first `n` rows of the first `m` columns of `b`.
pub(crate) fn solve_cols(l: &Matrix6<f64>, n: usize, b: &mut Matrix6<f64>, m: usize) {
    for c in 0..m {
        let mut x: Vector6<f64> = b.column(c).into_owned();
        solve_vec(l, n, &mut x);
        for i in 0..n {
            b[(i, c)] = x[i];
        }
    }
}
