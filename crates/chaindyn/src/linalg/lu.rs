//! LU factorisations with partial pivoting (`P A = L U`).
//!
//! - [`SmallLu`]: M × M on the stack (M = 6, 12), hand-written. It factors the pseudovelocity
//!   matrix's 6 × 6 / 12 × 12 free block on every reduced-model evaluation (the decoupled
//!   controller's per-step path); its results (`T⁻¹`, hence `Π`, `Σ`, ν̇) are part of the tested
//!   and logged outputs, which a library LU would keep only if it did the same operations in the
//!   same order; faer's per-call dispatch is, as for the Cholesky, several times the arithmetic
//!   at this size. (Replacing it was not measured.)
//! - [`DenseLu`]: faer's, at any size (a user-given B: whole `T`).

use super::LU_PIVOT_TOL;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::lu::partial_pivoting as plu;
use faer::{MatMut, MatRef, Par};
use nalgebra::DMatrix;

/// `Err(min_pivot)` unless the smallest LU pivot exceeds `LU_PIVOT_TOL · scale` (singular).
pub(crate) fn pivot_check(min_pivot: f64, scale: f64) -> Result<(), f64> {
    if min_pivot > LU_PIVOT_TOL * scale {
        Ok(())
    } else {
        Err(min_pivot)
    }
}

/// LU factors of an M × M matrix (partial pivoting, on the stack): `a[c]` is column c; after
/// [`SmallLu::factor`] unit L is below the diagonal, U on and above; `perm[k]` is the row
/// swapped with row k at step k.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SmallLu<const M: usize> {
    pub(crate) a: [[f64; M]; M],
    pub(crate) perm: [usize; M],
}

impl<const M: usize> Default for SmallLu<M> {
    fn default() -> Self {
        SmallLu { a: [[0.0; M]; M], perm: [0; M] }
    }
}

impl<const M: usize> SmallLu<M> {
    /// Factor `self.a` in place. Returns the smallest |pivot| (0 as soon as a column has no
    /// nonzero pivot).
    pub(crate) fn factor(&mut self) -> f64 {
        lu_factor(&mut self.a, &mut self.perm)
    }
    /// `x ← A⁻¹ x`.
    pub(crate) fn solve(&self, x: &mut [f64; M]) {
        lu_solve(&self.a, &self.perm, x);
    }
}

/// In-place LU with partial pivoting of the M × M `a` (`a[c]` is column c; `P a = L U`, unit L
/// below the diagonal, U on and above); `perm[k]` is the row swapped with row k at step k.
/// Returns the smallest |pivot| (0 as soon as a column has no nonzero pivot).
fn lu_factor<const M: usize>(a: &mut [[f64; M]; M], perm: &mut [usize; M]) -> f64 {
    let mut min_pivot = f64::INFINITY;
    for k in 0..M {
        let mut p = k;
        for r in k + 1..M {
            if a[k][r].abs() > a[k][p].abs() {
                p = r;
            }
        }
        perm[k] = p;
        let pivot = a[k][p].abs();
        min_pivot = min_pivot.min(pivot);
        if !(pivot > 0.0) {
            return 0.0;
        }
        if p != k {
            for col in a.iter_mut() {
                col.swap(k, p);
            }
        }
        let inv = 1.0 / a[k][k];
        let (done, rest) = a.split_at_mut(k + 1);
        let lk = &mut done[k];
        for r in k + 1..M {
            lk[r] *= inv;
        }
        for col in rest.iter_mut() {
            let akc = col[k];
            for r in k + 1..M {
                col[r] -= lk[r] * akc;
            }
        }
    }
    min_pivot
}

/// `x ← (P⁻¹ L U)⁻¹ x` with the factors of [`lu_factor`].
fn lu_solve<const M: usize>(lu: &[[f64; M]; M], perm: &[usize; M], x: &mut [f64; M]) {
    for k in 0..M {
        x.swap(k, perm[k]);
    }
    for k in 0..M {
        let v = x[k];
        for r in k + 1..M {
            x[r] -= lu[k][r] * v;
        }
    }
    for k in (0..M).rev() {
        let v = x[k] / lu[k][k];
        x[k] = v;
        for r in 0..k {
            x[r] -= lu[k][r] * v;
        }
    }
}

/// faer's LU with partial pivoting of an n × n matrix, with its workspace (allocated once).
pub(crate) struct DenseLu {
    lu: DMatrix<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
}

impl DenseLu {
    pub(crate) fn new(n: usize) -> Self {
        DenseLu { lu: DMatrix::zeros(n, n), perm: vec![0; n], perm_inv: vec![0; n] }
    }
    /// faer's scratch for [`DenseLu::factor`] and [`DenseLu::solve`] with up to n columns.
    pub(crate) fn scratch(n: usize) -> StackReq {
        StackReq::any_of(&[
            plu::factor::lu_in_place_scratch::<usize, f64>(n, n, Par::Seq, Default::default()),
            plu::solve::solve_in_place_scratch::<usize, f64>(n, n, Par::Seq),
        ])
    }
    /// Factor `a` (n × n); `Err(smallest |U_ii|)` unless it exceeds `LU_PIVOT_TOL · scale`.
    /// Allocates nothing.
    pub(crate) fn factor(&mut self, a: &DMatrix<f64>, scale: f64, mem: &mut MemBuffer) -> Result<(), f64> {
        let n = a.nrows();
        self.lu.copy_from(a);
        let lu = MatMut::from_column_major_slice_mut(self.lu.as_mut_slice(), n, n);
        plu::factor::lu_in_place(lu, &mut self.perm, &mut self.perm_inv, Par::Seq, MemStack::new(mem), Default::default());
        let min_pivot = (0..n).map(|i| self.lu[(i, i)].abs()).fold(f64::INFINITY, f64::min);
        pivot_check(min_pivot, scale)
    }
    /// `X ← A⁻¹ X` in place for the n × k column-major `x`. Allocates nothing.
    pub(crate) fn solve(&self, x: &mut [f64], k: usize, mem: &mut MemBuffer) {
        let n = self.lu.nrows();
        let lu = MatRef::from_column_major_slice(self.lu.as_slice(), n, n);
        let perm = faer::perm::PermRef::new_checked(&self.perm, &self.perm_inv, n);
        plu::solve::solve_in_place(lu, lu, perm, MatMut::from_column_major_slice_mut(x, n, k), Par::Seq, MemStack::new(mem));
    }
}
