//! A dense Lemke solver of the linear complementarity problem
//! `w = M z + q`, `z ≥ 0`, `w ≥ 0`, `zᵀ w = 0` (docs/frictional_plant.md).
//!
//! Lemke's complementary pivoting with the covering vector `e = 1`: the artificial variable
//! `z₀` enters first, at the row of the most negative `q_i`; then the complement of the
//! variable that left enters, until `z₀` leaves (a solution) or the entering column has no
//! positive entry (a secondary ray: [`LcpError::Ray`]). The leaving row is chosen by the
//! minimum-ratio test with the **lexicographic** rule on ties: among the rows whose ratio is
//! within a relative 1e-12 of the smallest, `z₀`'s row if it is one of them, otherwise the row
//! whose `(B⁻¹)_r / d_r` is lexicographically smallest (`B⁻¹` is kept as the tableau's slack
//! columns). With exact arithmetic this rule cannot cycle; the pivot count is bounded anyway
//! ([`Lemke::pivot_limit`], [`LcpError::PivotLimit`]). A column entry counts as positive when it
//! exceeds 1e-12 times the column's largest magnitude.
//!
//! The tableau is dense, `n × (2n + 2)`, in a workspace sized once for the largest problem
//! ([`Lemke::new`]); solving allocates nothing. For a copositive-plus `M` (the contact LCPs of
//! [`super::stepper`], positive definite and P-matrices) Lemke's method finds a solution
//! whenever one exists. The solution is returned with negative rounding of its basic
//! variables cleared to zero and `w` recomputed from `M` and `q`; checking it is the caller's
//! business ([`natural_residual`]).

use super::error::LcpError;

/// Ties in the ratio test: ratios within this relative distance of the smallest.
const TIE: f64 = 1e-12;
/// A pivot entry must exceed this fraction of its column's largest magnitude.
const PIVOT_EPS: f64 = 1e-9;

/// The solver and its workspace.
#[derive(Clone, Debug)]
pub struct Lemke {
    capacity: usize,
    stride: usize,
    tab: Vec<f64>,
    basis: Vec<usize>,
    ties: Vec<usize>,
    z: Vec<f64>,
    w: Vec<f64>,
    n: usize,
    pivots: usize,
    limit: Option<usize>,
}

impl Lemke {
    /// A solver for problems of up to `capacity` rows.
    pub fn new(capacity: usize) -> Self {
        let stride = 2 * capacity + 2;
        Lemke {
            capacity,
            stride,
            tab: vec![0.0; capacity * stride],
            basis: vec![0; capacity],
            ties: Vec::with_capacity(capacity),
            z: vec![0.0; capacity],
            w: vec![0.0; capacity],
            n: 0,
            pivots: 0,
            limit: None,
        }
    }

    /// The largest problem the workspace holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The pivot limit for a problem of `n` rows: `max(100, 50 n)` unless set by
    /// [`Self::set_pivot_limit`].
    pub fn pivot_limit(&self, n: usize) -> usize {
        self.limit.unwrap_or((50 * n).max(100))
    }

    /// Set (or with `None` restore) the pivot limit.
    pub fn set_pivot_limit(&mut self, limit: Option<usize>) {
        self.limit = limit;
    }

    /// The pivots of the last solve.
    pub fn pivots(&self) -> usize {
        self.pivots
    }

    /// The last solution's `z`.
    pub fn z(&self) -> &[f64] {
        &self.z[..self.n]
    }

    /// The last solution's `w = M z + q`.
    pub fn w(&self) -> &[f64] {
        &self.w[..self.n]
    }

    /// Solve the LCP of the `n × n` row-major matrix `m` (`m[i * n + j]`) and the vector `q`
    /// (`n` = `q.len()`). On success [`Self::z`] and [`Self::w`] hold the solution.
    pub fn solve(&mut self, m: &[f64], q: &[f64]) -> Result<(), LcpError> {
        let n = q.len();
        if n > self.capacity {
            return Err(LcpError::TooLarge { size: n, capacity: self.capacity });
        }
        if m.len() != n * n {
            return Err(LcpError::TooLarge { size: m.len(), capacity: n * n });
        }
        if let Some((index, &value)) = m.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(LcpError::NotFinite { what: "matrix", index, value });
        }
        if let Some((index, &value)) = q.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(LcpError::NotFinite { what: "vector", index, value });
        }
        self.n = n;
        self.pivots = 0;
        self.z[..n].fill(0.0);
        if q.iter().all(|&x| x >= 0.0) {
            self.w[..n].copy_from_slice(q);
            return Ok(());
        }
        let s = self.stride;
        let (z0, rhs) = (2 * n, 2 * n + 1);

        // Rows of [I, −M, −e, q]; the columns in use are 0..=2n+1.
        for r in 0..n {
            let row = &mut self.tab[r * s..r * s + 2 * n + 2];
            row.fill(0.0);
            row[r] = 1.0;
            for j in 0..n {
                row[n + j] = -m[r * n + j];
            }
            row[z0] = -1.0;
            row[rhs] = q[r];
            self.basis[r] = r;
        }
        // z₀ enters at the most negative q; on a tie the last such row, which keeps every row
        // of the tableau lexicographically positive after the pivot.
        let mut r = 0;
        for i in 1..n {
            if q[i] <= q[r] {
                r = i;
            }
        }
        let limit = self.pivot_limit(n);
        let mut entering = self.pivot(r, z0);
        loop {
            // `entering` holds the variable that left; its complement enters.
            let leaving = entering;
            if leaving == z0 {
                break;
            }
            let col = if leaving < n { leaving + n } else { leaving - n };
            if self.pivots >= limit {
                return Err(LcpError::PivotLimit { pivots: self.pivots });
            }
            let r = self.ratio_test(col).ok_or(LcpError::Ray { pivots: self.pivots })?;
            entering = self.pivot(r, col);
        }
        for r in 0..n {
            let b = self.basis[r];
            if (n..2 * n).contains(&b) {
                self.z[b - n] = self.tab[r * s + rhs].max(0.0);
            }
        }
        for i in 0..n {
            self.w[i] = q[i] + (0..n).map(|j| m[i * n + j] * self.z[j]).sum::<f64>();
        }
        Ok(())
    }

    /// The leaving row for the entering column `col`, or `None` on a ray.
    fn ratio_test(&mut self, col: usize) -> Option<usize> {
        let (n, s) = (self.n, self.stride);
        let rhs = 2 * n + 1;
        let scale = (0..n).map(|r| self.tab[r * s + col].abs()).fold(0.0, f64::max);
        let eps = PIVOT_EPS * scale;
        let mut best = f64::INFINITY;
        for r in 0..n {
            let d = self.tab[r * s + col];
            if d > eps {
                best = best.min(self.tab[r * s + rhs].max(0.0) / d);
            }
        }
        if !best.is_finite() {
            return None;
        }
        self.ties.clear();
        let cut = best + TIE * best;
        for r in 0..n {
            let d = self.tab[r * s + col];
            if d > eps && self.tab[r * s + rhs].max(0.0) / d <= cut {
                self.ties.push(r);
            }
        }
        if let Some(&r) = self.ties.iter().find(|&&r| self.basis[r] == 2 * n) {
            return Some(r);
        }
        let mut pick = self.ties[0];
        for &r in &self.ties[1..] {
            // Lexicographic comparison of (B⁻¹)_r / d_r with (B⁻¹)_pick / d_pick.
            let (dr, dp) = (self.tab[r * s + col], self.tab[pick * s + col]);
            for k in 0..n {
                let a = self.tab[r * s + k] / dr;
                let b = self.tab[pick * s + k] / dp;
                if a < b {
                    pick = r;
                    break;
                }
                if a > b {
                    break;
                }
            }
        }
        Some(pick)
    }

    /// Pivot on row `r`, column `col`; returns the variable that left the basis.
    fn pivot(&mut self, r: usize, col: usize) -> usize {
        let (n, s) = (self.n, self.stride);
        let width = 2 * n + 2;
        let p = self.tab[r * s + col];
        let inv = 1.0 / p;
        for k in 0..width {
            self.tab[r * s + k] *= inv;
        }
        self.tab[r * s + col] = 1.0;
        for i in 0..n {
            if i == r {
                continue;
            }
            let f = self.tab[i * s + col];
            if f != 0.0 {
                for k in 0..width {
                    self.tab[i * s + k] -= f * self.tab[r * s + k];
                }
                self.tab[i * s + col] = 0.0;
            }
        }
        self.pivots += 1;
        std::mem::replace(&mut self.basis[r], col)
    }
}

/// The natural residual `max_i |min(z_i, w_i)|` of a candidate solution, with `w = M z + q`
/// recomputed, relative to the problem's scale `max_i (|q_i| + Σ_j |M_ij z_j| + |z_i|)` (1 if
/// that is 0). Negative `z_i` or `w_i` count in full; 0 for an exact solution.
pub fn natural_residual(m: &[f64], q: &[f64], z: &[f64]) -> f64 {
    let n = q.len();
    let mut worst = 0.0_f64;
    let mut largest = 0.0_f64;
    for i in 0..n {
        let mut w = q[i];
        let mut scale = q[i].abs() + z[i].abs();
        for j in 0..n {
            let t = m[i * n + j] * z[j];
            w += t;
            scale += t.abs();
        }
        worst = worst.max(z[i].min(w).abs());
        largest = largest.max(scale);
        if !worst.is_finite() || !largest.is_finite() {
            return f64::INFINITY;
        }
    }
    worst / if largest > 0.0 { largest } else { 1.0 }
}
