//! Cholesky factorisations `A = L Lᵀ` and their solves.
//!
//! - [`factor_spd`], [`llt_solve_in_place`], [`lower_solve_in_place`]: the arm mass matrix
//!   (column-major n × n), hand-written per size up to [`SMALL`] (measured: faer's per-call
//!   dispatch is 5–10× the arithmetic at n = 7), faer above.
//! - [`Llt6`]: 6 × 6 systems of the closed chain (hot: two per constrained forward dynamics),
//!   by the same N = 6 kernel.
//! - [`gram6`]: the closure projections' `A* A*ᵀ`, by nalgebra's Cholesky.
//! - [`dense_factor`], [`dense_solve`]: faer's, at any size (the reduced model).
//! - [`block_cholesky`], [`block_solve_vec`], [`block_solve_cols`]: the leading `n × n` block
//!   of a 6 × 6 (contact subspaces).

use super::{by_size, CONTACT_PIVOT_TOL, GRAM_PIVOT_TOL, MASS_PIVOT_TOL, SMALL};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::{MatMut, MatRef, Par};
use nalgebra::{Matrix6, Vector6};

/// In-place lower Cholesky of the column-major N × N `a` (the lower triangle is overwritten
/// by L, the strict upper triangle is left alone). Returns the index of the first
/// non-positive (or NaN) pivot, as faer's `NonPositivePivot` (the lower triangle is then
/// partly updated).
///
/// Right-looking: column j is scaled by `1 / L_jj`, then its outer product is subtracted
/// from the trailing lower triangle, column by column (contiguous inner loops). Every entry
/// receives the same subtractions in the same order (k = 0, 1, …) as in the left-looking
/// dot-product form, so the factor is bit for bit the same, at about a third of the
/// instructions for N = 7 (the triangular loops unroll into straight-line code).
pub(crate) fn small_cholesky<const N: usize>(a: &mut [f64]) -> Result<(), usize> {
    let a = &mut a[..N * N];
    for j in 0..N {
        let d = a[j * N + j];
        if !(d > 0.0) {
            return Err(j);
        }
        let ljj = d.sqrt();
        a[j * N + j] = ljj;
        let inv = 1.0 / ljj;
        for i in j + 1..N {
            a[j * N + i] *= inv;
        }
        for c in j + 1..N {
            let lcj = a[j * N + c];
            for i in c..N {
                a[c * N + i] -= a[j * N + i] * lcj;
            }
        }
    }
    Ok(())
}

/// `L y = x` in place for one column (forward substitution).
#[inline(always)]
fn lower_col<const N: usize>(l: &[f64], col: &mut [f64; N]) {
    let l = &l[..N * N];
    for j in 0..N {
        let v = col[j] / l[j * N + j];
        col[j] = v;
        for i in j + 1..N {
            col[i] -= l[j * N + i] * v;
        }
    }
}

/// `Lᵀ y = x` in place for one column (backward substitution).
#[inline(always)]
pub(crate) fn upper_col<const N: usize>(l: &[f64], col: &mut [f64; N]) {
    let l = &l[..N * N];
    for j in (0..N).rev() {
        let mut v = col[j];
        for i in j + 1..N {
            v -= l[j * N + i] * col[i];
        }
        col[j] = v / l[j * N + j];
    }
}

/// `L Y = X` in place (forward substitution) for the N × N lower factor `l` (column-major)
/// and every column of the column-major `x` (N × k).
pub(crate) fn small_lower<const N: usize>(l: &[f64], x: &mut [f64]) {
    for col in x.chunks_exact_mut(N) {
        // invariant: chunks_exact_mut(N) yields slices of exactly N entries.
        lower_col::<N>(l, col.try_into().expect("chunk of N"));
    }
}

/// `L Lᵀ X = B` in place for every column of the column-major `x` (N × k), one column at a
/// time (forward then backward substitution).
pub(crate) fn small_llt_solve<const N: usize>(l: &[f64], x: &mut [f64]) {
    for col in x.chunks_exact_mut(N) {
        // invariant: chunks_exact_mut(N) yields slices of exactly N entries.
        let col: &mut [f64; N] = col.try_into().expect("chunk of N");
        lower_col::<N>(l, col);
        upper_col::<N>(l, col);
    }
}

/// `L Lᵀ x = b` in place for one column of exactly N entries (as [`small_llt_solve`]).
#[inline]
pub(crate) fn small_llt_solve_col<const N: usize>(l: &[f64], col: &mut [f64; N]) {
    lower_col::<N>(l, col);
    upper_col::<N>(l, col);
}

/// `l ← chol(a)` for the column-major n × n symmetric `a` (lower triangle read): the
/// hand-written kernel up to [`SMALL`], faer above. `Err(k)` names the first pivot that is
/// not positive or for which `L_kk² ≤ MASS_PIVOT_TOL · |a_kk|` (or not finite). Allocates
/// nothing (`mem` holds faer's scratch for n > [`SMALL`]).
#[inline]
pub(crate) fn factor_spd(a: &[f64], l: &mut [f64], n: usize, mem: &mut MemBuffer) -> Result<(), usize> {
    l.copy_from_slice(a);
    if (1..=SMALL).contains(&n) {
        by_size!(n, small_cholesky(l))?;
    } else {
        let lm = MatMut::from_column_major_slice_mut(l, n, n);
        if let Err(llt::factor::LltError::NonPositivePivot { index }) =
            llt::factor::cholesky_in_place(lm, Default::default(), Par::Seq, MemStack::new(mem), Default::default())
        {
            return Err(index);
        }
    }
    for k in 0..n {
        let lkk = l[k * n + k];
        if !(lkk * lkk > MASS_PIVOT_TOL * a[k * n + k].abs()) || !lkk.is_finite() {
            return Err(k);
        }
    }
    Ok(())
}

/// Solve `L Lᵀ X = B` in place for the n × k column-major `x` (`l` from [`factor_spd`]);
/// faer above [`SMALL`]. Allocates nothing.
pub(crate) fn llt_solve_in_place(l: &[f64], n: usize, x: &mut [f64], mem: &mut MemBuffer) {
    if (1..=SMALL).contains(&n) {
        by_size!(n, small_llt_solve(l, x));
    } else {
        let k = x.len() / n.max(1);
        llt::solve::solve_in_place(
            MatRef::from_column_major_slice(l, n, n),
            MatMut::from_column_major_slice_mut(x, n, k),
            Par::Seq,
            MemStack::new(mem),
        );
    }
}

/// Solve `L y = B` in place (forward substitution only) for the n × k column-major `x`;
/// faer above [`SMALL`].
pub(crate) fn lower_solve_in_place(l: &[f64], n: usize, x: &mut [f64]) {
    if (1..=SMALL).contains(&n) {
        by_size!(n, small_lower(l, x));
    } else {
        let k = x.len() / n.max(1);
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            MatRef::from_column_major_slice(l, n, n),
            MatMut::from_column_major_slice_mut(x, n, k),
            Par::Seq,
        );
    }
}

/// faer's in-place lower Cholesky of the column-major n × n `a`, at any size (the reduced
/// model's `Σᵀ D* Σ` and `D*`, whose factors are part of its results, so they stay faer's).
/// `Err(())` if a pivot is not positive. Allocates nothing (`mem`: faer's scratch for n).
pub(crate) fn dense_factor(a: &mut [f64], n: usize, mem: &mut MemBuffer) -> Result<(), ()> {
    let m = MatMut::from_column_major_slice_mut(a, n, n);
    llt::factor::cholesky_in_place(m, Default::default(), Par::Seq, MemStack::new(mem), Default::default()).map(|_| ()).map_err(|_| ())
}

/// faer's scratch for [`dense_factor`] at size n and [`dense_solve`] with up to k columns.
pub(crate) fn dense_scratch(n: usize, k: usize) -> StackReq {
    StackReq::any_of(&[
        llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default()),
        llt::solve::solve_in_place_scratch::<f64>(n, k, Par::Seq),
    ])
}

/// faer's `L Lᵀ X = B` in place for the n × k column-major `x` and the factor of
/// [`dense_factor`].
pub(crate) fn dense_solve(l: &[f64], n: usize, x: &mut [f64], k: usize, mem: &mut MemBuffer) {
    let l = MatRef::from_column_major_slice(l, n, n);
    llt::solve::solve_in_place(l, MatMut::from_column_major_slice_mut(x, n, k), Par::Seq, MemStack::new(mem));
}

/// Lower Cholesky factor of a symmetric positive definite 6 × 6 matrix (only its lower
/// triangle is read; the strict upper triangle keeps the matrix's), by the N = 6 kernel of
/// the arm mass matrices ([`small_cholesky`]). `None` if a pivot is not positive or
/// `L_kk² ≤ tol · max diag`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Llt6(Matrix6<f64>);

impl Llt6 {
    pub(crate) fn new(mut m: Matrix6<f64>, tol: f64) -> Option<Self> {
        let scale = m.diagonal().max();
        small_cholesky::<6>(m.as_mut_slice()).ok()?;
        (0..6).all(|k| m[(k, k)] * m[(k, k)] > tol * scale).then_some(Llt6(m))
    }
    /// `x ← M⁻¹ x`.
    #[inline]
    pub(crate) fn solve_mut(&self, x: &mut Vector6<f64>) {
        small_llt_solve_col::<6>(self.0.as_slice(), &mut x.data.0[0]);
    }
    #[inline]
    pub(crate) fn solve(&self, x: &Vector6<f64>) -> Vector6<f64> {
        let mut y = *x;
        self.solve_mut(&mut y);
        y
    }
    /// `L⁻¹ X` (forward substitution only) for six right-hand sides, so that
    /// `Xᵀ M⁻¹ X = (L⁻¹X)ᵀ (L⁻¹X)`.
    #[inline]
    pub(crate) fn half_solve_matrix(&self, x: &Matrix6<f64>) -> Matrix6<f64> {
        let mut y = *x;
        self.half_solve_matrix_mut(&mut y);
        y
    }
    /// `X ← L⁻¹ X` in place ([`Self::half_solve_matrix`] without the copies).
    #[inline]
    pub(crate) fn half_solve_matrix_mut(&self, x: &mut Matrix6<f64>) {
        small_lower::<6>(self.0.as_slice(), x.as_mut_slice());
    }
}

/// nalgebra's Cholesky of the symmetric 6 × 6 `m` (the closure projections' `A* A*ᵀ`), or
/// `None` unless every `L_kk² > GRAM_PIVOT_TOL · max diag`. nalgebra's, not [`Llt6`]: its
/// factor differs from [`small_cholesky`]'s in the last bits (it divides by `L_kk` where that
/// multiplies by `1 / L_kk`), which can move the projected configurations; the projections
/// run a few times per step, so speed does not decide.
pub(crate) fn gram6(m: Matrix6<f64>) -> Option<nalgebra::Cholesky<f64, nalgebra::U6>> {
    let scale = m.diagonal().max();
    match nalgebra::Cholesky::new(m) {
        Some(ch) if (0..6).all(|k| ch.l_dirty()[(k, k)].powi(2) > GRAM_PIVOT_TOL * scale) => Some(ch),
        _ => None,
    }
}

/// Lower Cholesky factor `L` (`A = L Lᵀ`) of the leading `n × n` block of `a` (`n ≤ 6`, a
/// run-time size); entries outside the block are zero. `Err(j)` when pivot `j` is not
/// positive relative to `a_jj` ([`CONTACT_PIVOT_TOL`]).
///
/// Hand-written (left-looking, dividing by `L_jj`), not a library call: the block size is a
/// run-time `n`, and nalgebra's and faer's factorisations of a run-time size need a heap
/// matrix (an allocation per call on the contact hot path). nalgebra's fixed-size Cholesky
/// (0.35's `new_unchecked`) does the same operations in the same order, but it only rejects
/// non-positive pivots, not a reduced pivot below `CONTACT_PIVOT_TOL · a_jj`, which needs
/// `d_j` before its square root; moving to it (a per-size dispatch, a copy in and out of the
/// padded 6 × 6) has not been measured. It is not [`small_cholesky`] either: that multiplies by
/// `1 / L_jj`, which changes the last bits.
pub(crate) fn block_cholesky(a: &Matrix6<f64>, n: usize) -> Result<Matrix6<f64>, usize> {
    let mut l = Matrix6::zeros();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d > CONTACT_PIVOT_TOL * a[(j, j)].abs()) || !d.is_finite() {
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

/// Solve `L Lᵀ x = b` in place on the first `n` entries of `b` (`l` from [`block_cholesky`]).
pub(crate) fn block_solve_vec(l: &Matrix6<f64>, n: usize, b: &mut Vector6<f64>) {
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
pub(crate) fn block_solve_cols(l: &Matrix6<f64>, n: usize, b: &mut Matrix6<f64>, m: usize) {
    for c in 0..m {
        let mut x: Vector6<f64> = b.column(c).into_owned();
        block_solve_vec(l, n, &mut x);
        for i in 0..n {
            b[(i, c)] = x[i];
        }
    }
}

/// Solve `H x = b` in place for the inverse kinematics' Levenberg–Marquardt normal matrix
/// `H = JᵀJ + λ I` (n × n, `H` overwritten by its lower factor). Hand-written: n is a few
/// joints, the matrix lives in the IK's workspace as a `DMatrix`, and no tolerance is needed
/// beyond a positive pivot, since the damping λ > 0 keeps `H` away from singular (the
/// caller refuses the step when a pivot is not positive). False if a pivot is not positive.
pub(crate) fn damped_normal_solve(h: &mut nalgebra::DMatrix<f64>, b: &mut [f64]) -> bool {
    let n = b.len();
    for j in 0..n {
        let mut d = h[(j, j)];
        for k in 0..j {
            d -= h[(j, k)] * h[(j, k)];
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        h[(j, j)] = d;
        for i in j + 1..n {
            let mut s = h[(i, j)];
            for k in 0..j {
                s -= h[(i, k)] * h[(j, k)];
            }
            h[(i, j)] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= h[(i, k)] * b[k];
        }
        b[i] = s / h[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= h[(k, i)] * b[k];
        }
        b[i] = s / h[(i, i)];
    }
    true
}
