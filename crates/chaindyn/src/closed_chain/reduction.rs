//! Pseudovelocities and the reduced-order model (MODEL.md §4, Unseren Part 2 eqs. (14)–(21)).
//!
//! `ν = B q̇` with `T = [A*; B]` nonsingular and `T⁻¹ = [Π, Σ]`, so that `q̇ = Σ ν` (18) and
//! `q̈ = Σ ν̇ − Π Ȧ* q̇ − Σ Ḃ q̇` (19). Then
//! (20) `Σᵀ D* Σ ν̇ = Σᵀ {τ − C − H_A* − H_B* q̇ + D* (Π Ȧ* q̇ + Σ Ḃ q̇)}` and
//! (21) `A* D*⁻¹ A*ᵀ ε = A* D*⁻¹ {τ − C − H_A* − H_B* q̇} + Ȧ* q̇`.

use super::dynamics::spd6;
use super::model::{DualArmData, DualArmModel};
use super::terms::terms;
use crate::algorithms::check_len;
use crate::error::ClosedChainError;
use crate::spatial::Vec6;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::lu::partial_pivoting as plu;
use faer::{MatMut, MatRef, Par};
use nalgebra::{DMatrix, DMatrixView, DVector, Matrix6};

/// How B is chosen.
#[derive(Clone, Debug, PartialEq)]
pub enum BChoice {
    /// Coordinate partitioning: `ν` are the velocities of `N12 − 6` independent joints, `Ḃ = 0`.
    /// `None` picks them at the current configuration: the 6 pivot columns of a column-pivoted
    /// QR of `A*` are the dependent joints, the others are independent.
    Joints(Option<Vec<usize>>),
    /// `B = [G; R]`, `ν = [v_c; R q̇]` with R selecting `N12 − 12` joints that parametrise the
    /// arms' self-motion; `Ḃ q̇ = [c₁β₁ + c₂β₂; 0]`. `None` picks R's joints as the non-pivot
    /// columns of a column-pivoted QR of `[A*; G]`.
    Object(Option<Vec<usize>>),
    /// A user's B ((N12 − 6) × N12) and its `Ḃ q̇` at the state.
    Given { b: DMatrix<f64>, b_dot_qd: DVector<f64> },
}

/// Which kind of B a [`Reduction`] holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReductionKind {
    Joints,
    Object,
    Given,
}

/// A choice of pseudovelocities evaluated at a state, and the reduced model's workspace.
pub struct Reduction {
    pub kind: ReductionKind,
    /// Joint indices B selects: the independent joints (`Joints`) or R's joints (`Object`).
    pub selection: Vec<usize>,
    /// B ((N12 − 6) × N12), `Ḃ q̇`, `T = [A*; B]`, `T⁻¹ = [Π, Σ]`, `ν = B q̇`.
    pub b: DMatrix<f64>,
    pub b_dot_qd: DVector<f64>,
    pub t: DMatrix<f64>,
    pub t_inv: DMatrix<f64>,
    pub nu: DVector<f64>,
    /// Results of [`reduced_forward_dynamics`]: `ν̇` and `ε`.
    pub nu_dot: DVector<f64>,
    pub eps: Vec6,
    lu: DMatrix<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    qr: DMatrix<f64>,
    pivots: Vec<usize>,
    m_red: DMatrix<f64>,
    d_sigma: DMatrix<f64>,
    vec_n: DVector<f64>,
    vec_n2: DVector<f64>,
    mem: MemBuffer,
}

impl Reduction {
    pub fn new(model: &DualArmModel) -> Self {
        let n = model.dof();
        let k = n - 6;
        let req = StackReq::any_of(&[
            plu::factor::lu_in_place_scratch::<usize, f64>(n, n, Par::Seq, Default::default()),
            plu::solve::solve_in_place_scratch::<usize, f64>(n, n, Par::Seq),
            llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(n, 6, Par::Seq),
        ]);
        Self {
            kind: ReductionKind::Joints,
            selection: Vec::with_capacity(n),
            b: DMatrix::zeros(k, n),
            b_dot_qd: DVector::zeros(k),
            t: DMatrix::zeros(n, n),
            t_inv: DMatrix::zeros(n, n),
            nu: DVector::zeros(k),
            nu_dot: DVector::zeros(k),
            eps: Vec6::zeros(),
            lu: DMatrix::zeros(n, n),
            perm: vec![0; n],
            perm_inv: vec![0; n],
            qr: DMatrix::zeros(12, n),
            pivots: Vec::with_capacity(n),
            m_red: DMatrix::zeros(k, k),
            d_sigma: DMatrix::zeros(n, k),
            vec_n: DVector::zeros(n),
            vec_n2: DVector::zeros(n),
            mem: MemBuffer::new(req),
        }
    }
    /// The choice this reduction was evaluated with, with its selection fixed (for evaluating
    /// the same pseudovelocities at another state).
    pub fn choice(&self) -> BChoice {
        match self.kind {
            ReductionKind::Joints => BChoice::Joints(Some(self.selection.clone())),
            ReductionKind::Object => BChoice::Object(Some(self.selection.clone())),
            ReductionKind::Given => BChoice::Given { b: self.b.clone(), b_dot_qd: self.b_dot_qd.clone() },
        }
    }
    /// `Π Ȧ* q̇ + Σ Ḃ q̇` from the last [`pseudo_bias`] call.
    pub(crate) fn pseudo_bias_vector(&self) -> &DVector<f64> {
        &self.vec_n2
    }
    /// `Π` (N12 × 6).
    pub fn pi(&self) -> DMatrixView<'_, f64> {
        self.t_inv.columns(0, 6)
    }
    /// `Σ` (N12 × (N12 − 6)).
    pub fn sigma(&self) -> DMatrixView<'_, f64> {
        let n = self.t_inv.ncols();
        self.t_inv.columns(6, n - 6)
    }
}

impl std::fmt::Debug for Reduction {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reduction").field("kind", &self.kind).field("selection", &self.selection).field("nu", &self.nu).finish_non_exhaustive()
    }
}

fn err(message: impl Into<String>) -> ClosedChainError {
    ClosedChainError::Reduction { message: message.into() }
}

/// Column-pivoted Householder QR of the `rows × n` matrix in `a` (overwritten): the first
/// `rows` pivot columns go to `pivots`. Fails with the numerical rank if a pivot column is
/// (relatively) zero.
fn pivot_columns(a: &mut DMatrix<f64>, rows: usize, pivots: &mut Vec<usize>) -> Result<(), usize> {
    let n = a.ncols();
    pivots.clear();
    pivots.extend(0..n);
    let scale = (0..n).map(|j| a.view((0, j), (rows, 1)).norm()).fold(0.0, f64::max);
    for k in 0..rows {
        // Pick the remaining column with the largest norm below row k.
        let (best, norm) = (k..n).map(|j| (j, a.view((k, j), (rows - k, 1)).norm())).fold((k, -1.0), |m, x| if x.1 > m.1 { x } else { m });
        if !(norm > 1e-9 * scale) {
            return Err(k);
        }
        a.swap_columns(k, best);
        pivots.swap(k, best);
        // Householder reflector on column k, rows k..rows.
        let alpha = if a[(k, k)] > 0.0 { -norm } else { norm };
        a[(k, k)] -= alpha;
        let vnorm2: f64 = (k..rows).map(|r| a[(r, k)] * a[(r, k)]).sum();
        if vnorm2 > 0.0 {
            for j in k + 1..n {
                let dot: f64 = (k..rows).map(|r| a[(r, k)] * a[(r, j)]).sum();
                let s = 2.0 * dot / vnorm2;
                for r in k..rows {
                    let v = a[(r, k)];
                    a[(r, j)] -= s * v;
                }
            }
        }
        a[(k, k)] = alpha;
        for r in k + 1..rows {
            a[(r, k)] = 0.0;
        }
    }
    pivots.truncate(rows);
    Ok(())
}

/// The joints not among `pivots`, ascending, into `out`.
fn complement(n: usize, pivots: &[usize], out: &mut Vec<usize>) {
    out.clear();
    out.extend((0..n).filter(|j| !pivots.contains(j)));
}

fn check_selection(sel: &[usize], n: usize, expected: usize, what: &str) -> Result<(), ClosedChainError> {
    if sel.len() != expected {
        return Err(err(format!("{what}: expected {expected} joint indices, got {}", sel.len())));
    }
    for (k, &j) in sel.iter().enumerate() {
        if j >= n {
            return Err(err(format!("{what}: joint index {j} out of range 0..{n}")));
        }
        if sel[..k].contains(&j) {
            return Err(err(format!("{what}: joint index {j} repeated")));
        }
    }
    Ok(())
}

/// Evaluate a choice of B at `(q, q̇)`: all closed-chain terms ([`terms`]), then B, `Ḃ q̇`,
/// `T`, `T⁻¹ = [Π, Σ]` and `ν = B q̇` into `red`. For the joint-selection and object-twist
/// choices T⁻¹ comes from one 6 × 6 or 12 × 12 LU ([`structured_inverse`]), for a given B from
/// a faer LU of T. Automatic selections are picked here; pass them back (`red.selection`) to
/// keep them fixed. Allocation-free when the choice holds its selection or B.
pub fn reduce(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64], choice: &BChoice, red: &mut Reduction) -> Result<(), ClosedChainError> {
    let n = model.dof();
    terms(model, data, q, qd);
    let k = n - 6;
    red.b.as_mut_slice().fill(0.0);
    red.b_dot_qd.as_mut_slice().fill(0.0);
    match choice {
        BChoice::Joints(sel) => {
            red.kind = crate::closed_chain::reduction::ReductionKind::Joints;
            match sel {
                Some(s) => {
                    check_selection(s, n, k, "independent joints")?;
                    red.selection.clear();
                    red.selection.extend_from_slice(s);
                }
                None => {
                    red.qr.view_mut((0, 0), (6, n)).copy_from(&data.a_star);
                    pivot_columns(&mut red.qr, 6, &mut red.pivots).map_err(|rank| ClosedChainError::RankDeficient { rank })?;
                    complement(n, &red.pivots, &mut red.selection);
                }
            }
            for (row, &j) in red.selection.iter().enumerate() {
                red.b[(row, j)] = 1.0;
            }
        }
        BChoice::Object(sel) => {
            red.kind = ReductionKind::Object;
            if n < 12 {
                return Err(err(format!("object-twist pseudovelocities need N12 ≥ 12 joints, the arms have {n}")));
            }
            match sel {
                Some(s) => {
                    check_selection(s, n, n - 12, "redundancy joints")?;
                    red.selection.clear();
                    red.selection.extend_from_slice(s);
                }
                None => {
                    red.qr.view_mut((0, 0), (6, n)).copy_from(&data.a_star);
                    red.qr.view_mut((6, 0), (6, n)).copy_from(&data.g);
                    pivot_columns(&mut red.qr, 12, &mut red.pivots).map_err(|rank| {
                        let a_rank = super::dynamics::rank_of_a_star(data);
                        if a_rank < 6 {
                            ClosedChainError::RankDeficient { rank: a_rank }
                        } else {
                            err(format!("[A*; G] has rank {rank} < 12: the object twist cannot serve as pseudovelocity here (an arm with fewer than 6 joints, or singular)"))
                        }
                    })?;
                    complement(n, &red.pivots, &mut red.selection);
                }
            }
            red.b.view_mut((0, 0), (6, n)).copy_from(&data.g);
            for (row, &j) in red.selection.iter().enumerate() {
                red.b[(6 + row, j)] = 1.0;
            }
            let c = model.c();
            let gdot_qd = data.beta[0] * c[0] + data.beta[1] * c[1];
            red.b_dot_qd.rows_mut(0, 6).copy_from(&gdot_qd);
        }
        BChoice::Given { b, b_dot_qd } => {
            red.kind = ReductionKind::Given;
            red.selection.clear();
            if b.shape() != (k, n) {
                return Err(err(format!("B must be {k} × {n}, got {} × {}", b.nrows(), b.ncols())));
            }
            if b_dot_qd.len() != k {
                return Err(err(format!("Ḃq̇ must have length {k}, got {}", b_dot_qd.len())));
            }
            if b.iter().chain(b_dot_qd.iter()).any(|x| !x.is_finite()) {
                return Err(err("B or Ḃq̇ has a non-finite entry"));
            }
            red.b.copy_from(b);
            red.b_dot_qd.copy_from(b_dot_qd);
        }
    }
    // T = [A*; B] and its inverse.
    {
        let (t, a, b) = (red.t.as_mut_slice(), data.a_star.as_slice(), red.b.as_slice());
        for j in 0..n {
            t[j * n..j * n + 6].copy_from_slice(&a[j * 6..j * 6 + 6]);
            t[j * n + 6..(j + 1) * n].copy_from_slice(&b[j * k..(j + 1) * k]);
        }
    }
    let scale = red.t.as_slice().iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let inverted = match red.kind {
        ReductionKind::Joints => structured_inverse::<6>(red, scale),
        ReductionKind::Object => structured_inverse::<12>(red, scale),
        ReductionKind::Given => general_inverse(red, scale),
    };
    if let Err(min_pivot) = inverted {
        let rank = super::dynamics::rank_of_a_star(data);
        if rank < 6 {
            return Err(ClosedChainError::RankDeficient { rank });
        }
        return Err(err(format!("T = [A*; B] is singular (smallest LU pivot {min_pivot:.3e}): B does not complement A*")));
    }
    let nu = red.nu.as_mut_slice();
    nu.fill(0.0);
    for (col, &v) in red.b.as_slice().chunks_exact(k).zip(qd) {
        for (x, &b) in nu.iter_mut().zip(col) {
            *x += b * v;
        }
    }
    Ok(())
}

/// `T⁻¹` by faer's LU of the whole N12 × N12 `T`; `Err(smallest pivot)` if T is singular.
fn general_inverse(red: &mut Reduction, scale: f64) -> Result<(), f64> {
    let n = red.t.nrows();
    red.lu.copy_from(&red.t);
    let lu = MatMut::from_column_major_slice_mut(red.lu.as_mut_slice(), n, n);
    let (_, perm) = plu::factor::lu_in_place(lu, &mut red.perm, &mut red.perm_inv, Par::Seq, MemStack::new(&mut red.mem), Default::default());
    let lu = MatRef::from_column_major_slice(red.lu.as_slice(), n, n);
    let min_pivot = (0..n).map(|i| red.lu[(i, i)].abs()).fold(f64::INFINITY, f64::min);
    if !(min_pivot > 1e-10 * scale) {
        return Err(min_pivot);
    }
    red.t_inv.fill_with_identity();
    plu::solve::solve_in_place(lu, lu, perm, MatMut::from_column_major_slice_mut(red.t_inv.as_mut_slice(), n, n), Par::Seq, MemStack::new(&mut red.mem));
    Ok(())
}

/// `T⁻¹` when `T = [M; E]` with `M` its first `M` rows (`A*` for joint selection, `[A*; G]`
/// for object twist) and `E` the unit rows that select the joints `S = red.selection`.
/// With `F` the other `m` joints and `M_F`, `M_S` the columns of `M` at F and S, `T x = [a; r]`
/// reads `x_S = r`, `M_F x_F = a − M_S r`, so
/// `T⁻¹ = [[M_F⁻¹, −M_F⁻¹ M_S], [0, 1]]` (rows F, then S): one m × m LU (partial pivoting,
/// on the stack) instead of the N12 × N12 one. `Err(smallest pivot)` if `M_F` (hence T) is
/// singular.
fn structured_inverse<const M: usize>(red: &mut Reduction, scale: f64) -> Result<(), f64> {
    let n = red.t.nrows();
    assert_eq!(red.selection.len(), n - M, "structured_inverse: selection size");
    complement(n, &red.selection, &mut red.pivots);
    let free = &red.pivots;
    let t = red.t.as_slice();
    let mut lu = [[0.0; M]; M];
    for (f, &j) in free.iter().enumerate() {
        lu[f].copy_from_slice(&t[j * n..j * n + M]);
    }
    let mut perm = [0usize; M];
    let min_pivot = lu_factor(&mut lu, &mut perm);
    if !(min_pivot > 1e-10 * scale) {
        return Err(min_pivot);
    }
    red.t_inv.fill(0.0);
    let t_inv = red.t_inv.as_mut_slice();
    for c in 0..n {
        // Column c of T⁻¹: T x = e_c.
        let mut x = [0.0; M];
        if c < M {
            x[c] = 1.0;
        } else {
            let s = red.selection[c - M];
            for (xr, tr) in x.iter_mut().zip(&t[s * n..s * n + M]) {
                *xr = -tr;
            }
            t_inv[c * n + s] = 1.0;
        }
        lu_solve(&lu, &perm, &mut x);
        for (&xf, &j) in x.iter().zip(free.iter()) {
            t_inv[c * n + j] = xf;
        }
    }
    Ok(())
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

/// `Π Ȧ* q̇ + Σ Ḃ q̇` (the acceleration offset of eq. (19)) into `red.vec_n2`.
pub(crate) fn pseudo_bias(data: &DualArmData, red: &mut Reduction) {
    let n = red.t_inv.nrows();
    let out = red.vec_n2.as_mut_slice();
    out.fill(0.0);
    let rhs = data.a_star_dot_qd.iter().chain(red.b_dot_qd.iter());
    for (col, &v) in red.t_inv.as_slice().chunks_exact(n).zip(rhs) {
        for (x, &t) in out.iter_mut().zip(col) {
            *x += t * v;
        }
    }
}

/// The reduced-order forward dynamics at the state of the last [`reduce`] call: `ν̇` from
/// eq. (20) (Cholesky of `Σᵀ D* Σ`) and `ε` from eq. (21) (Cholesky of `D*` and of the 6 × 6
/// `A* D*⁻¹ A*ᵀ`), into `red.nu_dot`, `red.eps`. Allocates nothing.
#[track_caller]
pub fn reduced_forward_dynamics(model: &DualArmModel, data: &mut DualArmData, tau: &[f64], red: &mut Reduction) -> Result<(), ClosedChainError> {
    let n = model.dof();
    let k = n - 6;
    check_len("tau", n, tau.len());
    pseudo_bias(data, red);
    // r = τ − C − H_A* − H_B* q̇.
    let r = &mut red.vec_n;
    for i in 0..n {
        r[i] = tau[i] - data.c[i] - data.h_a[i] - data.h_b_qd[i];
    }
    // (20): rhs = Σᵀ {r + D* (Π Ȧ* q̇ + Σ Ḃ q̇)}.
    let sigma = red.t_inv.columns(6, k);
    // (Explicit loops: nalgebra's dynamic products go through matrixmultiply, which allocates
    // packing buffers.)
    let v = &red.vec_n2;
    for i in 0..n {
        data.rhs[i] = r[i] + data.d_star.row(i).tr_dot(v);
    }
    for j in 0..k {
        for i in 0..n {
            red.d_sigma[(i, j)] = data.d_star.row(i).tr_dot(&sigma.column(j));
        }
    }
    for j in 0..k {
        for i in 0..k {
            red.m_red[(i, j)] = sigma.column(i).dot(&red.d_sigma.column(j));
        }
        red.nu_dot[j] = sigma.column(j).dot(&data.rhs);
    }
    {
        let m = MatMut::from_column_major_slice_mut(red.m_red.as_mut_slice(), k, k);
        llt::factor::cholesky_in_place(m, Default::default(), Par::Seq, MemStack::new(&mut red.mem), Default::default())
            .map_err(|_| err("Σᵀ D* Σ is not positive definite"))?;
        let l = MatRef::from_column_major_slice(red.m_red.as_slice(), k, k);
        llt::solve::solve_in_place(l, MatMut::from_column_major_slice_mut(red.nu_dot.as_mut_slice(), k, 1), Par::Seq, MemStack::new(&mut red.mem));
    }
    // (21): S ε = A* D*⁻¹ r + Ȧ* q̇, S = A* D*⁻¹ A*ᵀ.
    data.d_llt.copy_from(&data.d_star);
    {
        let l = MatMut::from_column_major_slice_mut(data.d_llt.as_mut_slice(), n, n);
        llt::factor::cholesky_in_place(l, Default::default(), Par::Seq, MemStack::new(&mut data.mem), Default::default())
            .map_err(|_| err("D* is not positive definite"))?;
    }
    data.a_star.transpose_to(&mut data.w);
    data.rhs.copy_from(&red.vec_n);
    {
        let l = MatRef::from_column_major_slice(data.d_llt.as_slice(), n, n);
        llt::solve::solve_in_place(l, MatMut::from_column_major_slice_mut(data.w.as_mut_slice(), n, 6), Par::Seq, MemStack::new(&mut data.mem));
        llt::solve::solve_in_place(l, MatMut::from_column_major_slice_mut(data.rhs.as_mut_slice(), n, 1), Par::Seq, MemStack::new(&mut data.mem));
    }
    let mut s = Matrix6::zeros();
    let mut rhs6 = data.a_star_dot_qd;
    for a in 0..6 {
        for b in 0..6 {
            s[(a, b)] = data.a_star.row(a).tr_dot(&data.w.column(b));
        }
        rhs6[a] += data.a_star.row(a).tr_dot(&data.rhs);
    }
    let s_ch = spd6((s + s.transpose()) * 0.5, data)?;
    red.eps = s_ch.solve(&rhs6);
    Ok(())
}
