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
//! business ([`row_residual`], [`natural_residual`]).
//!
//! [`Lemke::polish`] refines a solution on its own active set: Newton steps on the equations
//! `w_i = 0` of the rows whose `z_i` is basic, with minimum-norm corrections (the contact LCPs
//! are degenerate, their basic submatrices singular but consistent), each followed by clearing
//! negative `z_i`. It removes the rounding that Lemke's pivots leave on a badly conditioned
//! tableau, and lets a solution found on a regularised problem be made exact for the
//! original one; its result is checked like any other.

use super::error::LcpError;
use crate::linalg::llt::{dense_factor, dense_scratch, dense_solve};
use faer::dyn_stack::{MemBuffer, StackReq};

/// faer's scratch for the factorisations of this module and of the stepper, sized once; a
/// clone gets a fresh buffer of the same size.
pub(crate) struct Scratch {
    req: StackReq,
    pub(crate) mem: MemBuffer,
}

impl Scratch {
    pub(crate) fn new(req: StackReq) -> Self {
        Scratch { req, mem: MemBuffer::new(req) }
    }
}

impl Clone for Scratch {
    fn clone(&self) -> Self {
        Scratch::new(self.req)
    }
}

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Scratch({:?})", self.req)
    }
}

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
    // The polish's workspace: the active rows, their submatrix, its damped normal matrix, the
    // right-hand side, faer's scratch.
    active: Vec<usize>,
    sub: Vec<f64>,
    normal: Vec<f64>,
    rhs: Vec<f64>,
    scratch: Scratch,
}

/// Newton steps of [`Lemke::polish`].
pub const POLISH_STEPS: usize = 4;

/// The damping of the polish's normal equations `(A Aᵀ + τ 1) y = r`, relative to their largest
/// diagonal entry: it keeps the factorisation of a singular `A Aᵀ` defined while leaving every
/// direction with a singular value above `1e-5 σ_max` practically undamped (the next step
/// takes up what it leaves).
pub const POLISH_DAMPING: f64 = 1e-10;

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
            active: Vec::with_capacity(capacity),
            sub: vec![0.0; capacity * capacity],
            normal: vec![0.0; capacity * capacity],
            rhs: vec![0.0; capacity],
            scratch: Scratch::new(dense_scratch(capacity, 1)),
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

    /// Refine the last solution of the LCP `(m, q)` (the same `n` as the last solve, or a
    /// problem of the same size, e.g. without the regularisation it was solved with):
    /// [`POLISH_STEPS`] Newton steps on `w_S = 0` for the rows `S` where `z_i > w_i`, each the
    /// minimum-norm correction `δ = Aᵀ (A Aᵀ + τ 1)⁻¹ (−w_S)` with `A = M_SS`, then `z ← max(z +
    /// δ, 0)` and `w` recomputed. Stops early when no row is active or the normal matrix fails
    /// to factor. Allocates nothing.
    pub fn polish(&mut self, m: &[f64], q: &[f64]) {
        let n = self.n;
        if q.len() != n || m.len() != n * n {
            return;
        }
        for _ in 0..POLISH_STEPS {
            self.active.clear();
            for i in 0..n {
                if self.z[i] > self.w[i] {
                    self.active.push(i);
                }
            }
            let k = self.active.len();
            if k == 0 {
                return;
            }
            let (sub, normal) = (&mut self.sub[..k * k], &mut self.normal[..k * k]);
            for (a, &i) in self.active.iter().enumerate() {
                for (b, &j) in self.active.iter().enumerate() {
                    sub[a * k + b] = m[i * n + j];
                }
                self.rhs[a] = -self.w[i];
            }
            let mut largest = 0.0_f64;
            for a in 0..k {
                for b in 0..=a {
                    let x: f64 = (0..k).map(|c| sub[a * k + c] * sub[b * k + c]).sum();
                    normal[a * k + b] = x;
                    normal[b * k + a] = x;
                }
                largest = largest.max(normal[a * k + a]);
            }
            if !(largest > 0.0) || !largest.is_finite() {
                return;
            }
            for a in 0..k {
                normal[a * k + a] += POLISH_DAMPING * largest;
            }
            if dense_factor(normal, k, &mut self.scratch.mem).is_err() {
                return;
            }
            dense_solve(normal, k, &mut self.rhs[..k], 1, &mut self.scratch.mem);
            for (b, &j) in self.active.iter().enumerate() {
                let d: f64 = (0..k).map(|a| sub[a * k + b] * self.rhs[a]).sum();
                self.z[j] = (self.z[j] + d).max(0.0);
            }
            for i in 0..n {
                self.w[i] = q[i] + (0..n).map(|j| m[i * n + j] * self.z[j]).sum::<f64>();
            }
        }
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
    // One group of rows: the whole problem's scale.
    row_residual(m, q, z, q.len())
}

/// The natural residual `max_i |min(z_i, w_i)|` of a candidate solution, with `w = M z + q`
/// recomputed, each row relative to the scale of its **group**: the rows `0..split` are one
/// physical quantity and the rows `split..n` another (the contact LCP's velocity rows and its
/// impulse rows), and a group's scale is the largest `|q_i| + Σ_j |M_ij z_j| + |z_i|` of its
/// rows (1 if 0). Rows of different units are not measured against each other, and within one
/// quantity a row's rounding is judged against the size of that quantity in the problem (a
/// row whose every term is rounding noise would fail a purely per-row test). Negative `z_i` or
/// `w_i` count in full; 0 for an exact solution.
pub fn row_residual(m: &[f64], q: &[f64], z: &[f64], split: usize) -> f64 {
    let n = q.len();
    let mut worst = [0.0_f64; 2];
    let mut largest = [0.0_f64; 2];
    for i in 0..n {
        let g = usize::from(i >= split);
        let mut w = q[i];
        let mut scale = q[i].abs() + z[i].abs();
        for j in 0..n {
            let t = m[i * n + j] * z[j];
            w += t;
            scale += t.abs();
        }
        worst[g] = worst[g].max(z[i].min(w).abs());
        largest[g] = largest[g].max(scale);
        if !worst[g].is_finite() || !largest[g].is_finite() {
            return f64::INFINITY;
        }
    }
    let rel = |g: usize| worst[g] / if largest[g] > 0.0 { largest[g] } else { 1.0 };
    rel(0).max(rel(1))
}
