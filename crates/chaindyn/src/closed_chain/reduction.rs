//! Pseudovelocities and the reduced-order model (docs/theory.md §4, Unseren Part 2 eqs. (14)–(21)).
//!
//! `ν = B q̇` with `T = [A*; B]` nonsingular and `T⁻¹ = [Π, Σ]`, so that `q̇ = Σ ν` (18) and
//! `q̈ = Σ ν̇ − Π Ȧ* q̇ − Σ Ḃ q̇` (19). Then
//! (20) `Σᵀ D* Σ ν̇ = Σᵀ {τ − C − H_A* − H_B* q̇ + D* (Π Ȧ* q̇ + Σ Ḃ q̇)}` and
//! (21) `A* D*⁻¹ A*ᵀ ε = A* D*⁻¹ {τ − C − H_A* − H_B* q̇} + Ȧ* q̇`.

use super::dynamics::spd6;
use super::model::{DualArmData, DualArmModel};
use super::terms::terms;
use crate::algorithms::check_len;
use crate::closed_chain::ClosedChainError;
use crate::spatial::Vec6;
use crate::linalg::llt::{dense_factor, dense_scratch, dense_solve};
use crate::linalg::lu::{pivot_check, DenseLu, SmallLu};
use crate::linalg::qr::pivot_columns;
use faer::dyn_stack::{MemBuffer, StackReq};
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
    Given {
        /// B, (N12 − 6) × N12.
        b: DMatrix<f64>,
        /// `Ḃ q̇` at the state (N12 − 6).
        b_dot_qd: DVector<f64>,
    },
}

/// Which kind of B a [`Reduction`] holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ReductionKind {
    /// [`BChoice::Joints`]: `ν` are the velocities of `N12 − 6` independent joints.
    Joints,
    /// [`BChoice::Object`]: `ν = [v_c; R q̇]`.
    Object,
    /// [`BChoice::Given`]: the caller's B.
    Given,
}

crate::names::named!(ReductionKind { Joints => "joints", Object => "object", Given => "given" });

/// A choice of pseudovelocities evaluated at a state, and the reduced model's workspace.
///
/// After [`reduce`] every field is current, `T⁻¹` included. (Crate-internal callers that only
/// need products with `T⁻¹`, such as the decoupled controller, may stop at T's factorisation
/// and form `T⁻¹` only when it is asked for.)
pub struct Reduction {
    /// Which kind of choice produced B.
    pub kind: ReductionKind,
    /// Joint indices B selects: the independent joints (`Joints`) or R's joints (`Object`).
    pub selection: Vec<usize>,
    /// B ((N12 − 6) × N12), `Ḃ q̇`, `T = [A*; B]`, `T⁻¹ = [Π, Σ]`, `ν = B q̇`.
    pub b: DMatrix<f64>,
    /// `Ḃ q̇` (N12 − 6).
    pub b_dot_qd: DVector<f64>,
    /// `T = [A*; B]` (N12 × N12).
    pub t: DMatrix<f64>,
    /// `T⁻¹ = [Π, Σ]` (N12 × N12).
    pub t_inv: DMatrix<f64>,
    /// `ν = B q̇` (N12 − 6).
    pub nu: DVector<f64>,
    /// Results of [`reduced_forward_dynamics`]: `ν̇` and `ε`.
    pub nu_dot: DVector<f64>,
    /// ε (6(k − 1), world, at the object's centre of mass; the star basis of
    /// [`DualArmData::eps`]).
    pub eps: DVector<f64>,
    /// `t_inv` holds `T⁻¹` at the state of the factorisation below.
    inverse: bool,
    /// T is factored by faer's LU in `dense_lu` (a given B, or a chain of more than two
    /// arms, whose `M_F` is larger than the small LUs).
    dense: bool,
    /// T's factorisation: the `M_F` LU of [`structured_factor`] (joints: 6 × 6, object: the two
    /// 6 × 6 blocks of [`ArmBlocks`] when six joints of each arm are free, else 12 × 12;
    /// the free joints in `pivots`), or faer's LU of the whole T in `dense_lu`.
    lu6: SmallLu<6>,
    lu12: SmallLu<12>,
    arm_blocks: ArmBlocks,
    /// The object choice is factored by `arm_blocks` (not `lu12`).
    split: bool,
    dense_lu: DenseLu,
    qr: DMatrix<f64>,
    pivots: Vec<usize>,
    m_red: DMatrix<f64>,
    /// The Schur complement of more than two arms (6(k − 1) square; empty for two).
    m_schur: DMatrix<f64>,
    d_sigma: DMatrix<f64>,
    vec_n: DVector<f64>,
    vec_n2: DVector<f64>,
    mem: MemBuffer,
}

impl Reduction {
    /// A workspace sized for `model` (its fields are current only after [`reduce`]).
    pub fn new(model: &DualArmModel) -> Self {
        let n = model.dof();
        let m = model.constraint_dim();
        let k = n - m;
        let req = StackReq::any_of(&[
            DenseLu::scratch(n),
            dense_scratch(n, m),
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
            eps: DVector::zeros(m),
            inverse: false,
            dense: false,
            lu6: SmallLu::default(),
            lu12: SmallLu::default(),
            arm_blocks: ArmBlocks::default(),
            split: false,
            dense_lu: DenseLu::new(n),
            qr: DMatrix::zeros(6 * model.arm_count(), n),
            pivots: Vec::with_capacity(n),
            m_red: DMatrix::zeros(k, k),
            m_schur: DMatrix::zeros(if m > 6 { m } else { 0 }, if m > 6 { m } else { 0 }),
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
    /// `Π` (N × 6(k − 1); N12 × 6 for two arms), as of the last [`reduce`].
    pub fn pi(&self) -> DMatrixView<'_, f64> {
        self.t_inv.columns(0, self.eps.len())
    }
    /// `Σ` (N × (N − 6(k − 1)); N12 × (N12 − 6) for two arms), as of the last [`reduce`].
    pub fn sigma(&self) -> DMatrixView<'_, f64> {
        let n = self.t_inv.ncols();
        let m = self.eps.len();
        self.t_inv.columns(m, n - m)
    }
}

impl std::fmt::Debug for Reduction {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reduction").field("kind", &self.kind).field("selection", &self.selection).field("nu", &self.nu).finish_non_exhaustive()
    }
}

/// The joints not among `pivots`, ascending, into `out`.
fn complement(n: usize, pivots: &[usize], out: &mut Vec<usize>) {
    out.clear();
    out.extend((0..n).filter(|j| !pivots.contains(j)));
}

fn check_selection(sel: &[usize], n: usize, expected: usize, what: &'static str) -> Result<(), ClosedChainError> {
    if sel.len() != expected {
        return Err(ClosedChainError::SelectionLength { what, expected, got: sel.len() });
    }
    for (k, &j) in sel.iter().enumerate() {
        if j >= n {
            return Err(ClosedChainError::SelectionOutOfRange { what, joint: j, dof: n });
        }
        if sel[..k].contains(&j) {
            return Err(ClosedChainError::SelectionRepeated { what, joint: j });
        }
    }
    Ok(())
}

/// Evaluate a choice of B at `(q, q̇)`: all closed-chain terms ([`terms`]), then B, `Ḃ q̇`,
/// `T`, `T⁻¹ = [Π, Σ]` and `ν = B q̇` into `red`. T⁻¹ comes from a 6 × 6 LU for the
/// joint-selection choice and from two 6 × 6 LUs of the arms' `J'ᵢ` at the free joints for the
/// object-twist choice (`structured_factor`, `ArmBlocks`), from a faer LU of T for a given B. Automatic selections are picked here; pass them back (`red.selection`) to
/// keep them fixed. Allocation-free when the choice holds its selection or B.
pub fn reduce(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64], choice: &BChoice, red: &mut Reduction) -> Result<(), ClosedChainError> {
    terms(model, data, q, qd);
    reduce_after_terms(model, data, qd, choice, red)?;
    red.form_inverse();
    Ok(())
}

/// `T = [A*; B]` (n × n, column-major) from A*'s `m` rows and B's `n − m`, column by column;
/// the body of [`fill_t`].
#[inline(always)]
fn fill_t_n(m: usize, t: &mut [f64], a: &[f64], b: &[f64], n: usize) {
    let k = n - m;
    for j in 0..n {
        t[j * n..j * n + m].copy_from_slice(&a[j * m..j * m + m]);
        t[j * n + m..(j + 1) * n].copy_from_slice(&b[j * k..(j + 1) * k]);
    }
}

/// [`fill_t_n`] with A*'s rows a constant (not inlined, so that its short copies stay
/// inline moves rather than merging with the run-time size's call to memcpy).
#[inline(never)]
fn fill_t_fixed<const M: usize>(t: &mut [f64], a: &[f64], b: &[f64], n: usize) {
    fill_t_n(M, t, a, b, n)
}

/// `T = [A*; B]`: the 6 rows of two arms' A* as a constant, any other count at run time.
fn fill_t(m: usize, t: &mut [f64], a: &[f64], b: &[f64], n: usize) {
    if m == 6 {
        fill_t_fixed::<6>(t, a, b, n)
    } else {
        fill_t_n(m, t, a, b, n)
    }
}

/// [`reduce`] after [`terms`] at the state, without forming `T⁻¹`: B, `Ḃ q̇`, T, T's
/// factorisation and ν. Products with `T⁻¹` then come from [`Reduction::solve`];
/// [`Reduction::form_inverse`] completes the reduction.
pub(crate) fn reduce_after_terms(model: &DualArmModel, data: &DualArmData, qd: &[f64], choice: &BChoice, red: &mut Reduction) -> Result<(), ClosedChainError> {
    let n = model.dof();
    let m = model.constraint_dim();
    let arms = model.arm_count();
    let k = n - m;
    red.inverse = false;
    red.dense = false;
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
                    red.qr.view_mut((0, 0), (m, n)).copy_from(&data.a_star);
                    pivot_columns(&mut red.qr, m, &mut red.pivots).map_err(|rank| if m == 6 { ClosedChainError::RankDeficient { rank } } else { ClosedChainError::RankDeficientRows { rank, rows: m } })?;
                    complement(n, &red.pivots, &mut red.selection);
                }
            }
            for (row, &j) in red.selection.iter().enumerate() {
                red.b[(row, j)] = 1.0;
            }
        }
        BChoice::Object(sel) => {
            red.kind = ReductionKind::Object;
            if n < 6 * arms {
                return Err(ClosedChainError::ObjectTwistTooFewJoints { dof: n });
            }
            match sel {
                Some(s) => {
                    check_selection(s, n, n - 6 * arms, "redundancy joints")?;
                    red.selection.clear();
                    red.selection.extend_from_slice(s);
                }
                None => {
                    red.qr.view_mut((0, 0), (m, n)).copy_from(&data.a_star);
                    red.qr.view_mut((m, 0), (6, n)).copy_from(&data.object_jacobian);
                    pivot_columns(&mut red.qr, m + 6, &mut red.pivots).map_err(|rank| {
                        let a_rank = super::dynamics::rank_of_a_star(data);
                        if a_rank < m {
                            if m == 6 { ClosedChainError::RankDeficient { rank: a_rank } } else { ClosedChainError::RankDeficientRows { rank: a_rank, rows: m } }
                        } else {
                            ClosedChainError::ObjectTwistRank { rank }
                        }
                    })?;
                    complement(n, &red.pivots, &mut red.selection);
                }
            }
            red.b.view_mut((0, 0), (6, n)).copy_from(&data.object_jacobian);
            for (row, &j) in red.selection.iter().enumerate() {
                red.b[(6 + row, j)] = 1.0;
            }
            let gdot_qd = super::terms::shared_sum(model.c(), &data.beta);
            red.b_dot_qd.rows_mut(0, 6).copy_from(&gdot_qd);
        }
        BChoice::Given { b, b_dot_qd } => {
            red.kind = ReductionKind::Given;
            red.selection.clear();
            if b.shape() != (k, n) {
                return Err(ClosedChainError::BShape { expected: (k, n), got: b.shape() });
            }
            if b_dot_qd.len() != k {
                return Err(ClosedChainError::BDotQdLength { expected: k, got: b_dot_qd.len() });
            }
            if b.iter().chain(b_dot_qd.iter()).any(|x| !x.is_finite()) {
                return Err(ClosedChainError::BNotFinite);
            }
            red.b.copy_from(b);
            red.b_dot_qd.copy_from(b_dot_qd);
        }
    }
    // T = [A*; B] and its factorisation.
    fill_t(m, red.t.as_mut_slice(), data.a_star.as_slice(), red.b.as_slice(), n);
    // max |T_ij| (NaN entries are skipped, as by f64::max; this form vectorises).
    let scale = red.t.as_slice().iter().fold(0.0f64, |m, x| if x.abs() > m { x.abs() } else { m });
    red.dense = red.kind == ReductionKind::Given || arms != 2;
    let factored = match red.kind {
        _ if red.dense => general_factor(red, scale),
        ReductionKind::Joints => structured_factor(&red.t, &red.selection, &mut red.pivots, &mut red.lu6, scale),
        ReductionKind::Object => {
            complement(n, &red.selection, &mut red.pivots);
            let n1 = model.arm(0).dof();
            red.split = red.pivots.len() == 12 && red.pivots[5] < n1 && red.pivots[6] >= n1;
            if red.split {
                red.arm_blocks.factor(&red.t, n1, &red.pivots, [model.c()[0], model.c()[1]], scale)
            } else {
                structured_factor(&red.t, &red.selection, &mut red.pivots, &mut red.lu12, scale)
            }
        }
        ReductionKind::Given => general_factor(red, scale),
    };
    if let Err(min_pivot) = factored {
        let rank = super::dynamics::rank_of_a_star(data);
        if rank < m {
            return Err(if m == 6 { ClosedChainError::RankDeficient { rank } } else { ClosedChainError::RankDeficientRows { rank, rows: m } });
        }
        return Err(ClosedChainError::TSingular { min_pivot });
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

impl Reduction {
    /// `x = T⁻¹ rhs` (both N12) from T's factorisation (no `T⁻¹` needed): for the joint and
    /// object choices the small solves of [`structured_solve`], for a given B faer's LU solve.
    /// Allocates nothing.
    pub(crate) fn solve(&mut self, rhs: &[f64], x: &mut [f64]) {
        match self.kind {
            _ if self.dense => {
                x.copy_from_slice(rhs);
                self.dense_lu.solve(x, 1, &mut self.mem);
            }
            ReductionKind::Joints => structured_solve(&self.t, &self.selection, &self.pivots, &self.lu6, rhs, x),
            ReductionKind::Object if self.split => structured_solve(&self.t, &self.selection, &self.pivots, &self.arm_blocks, rhs, x),
            ReductionKind::Object | ReductionKind::Given => structured_solve(&self.t, &self.selection, &self.pivots, &self.lu12, rhs, x),
        }
    }

    /// `T⁻¹ = [Π, Σ]` into `t_inv` from T's factorisation (column c solves `T x = e_c`),
    /// unless it is already there. Allocates nothing.
    pub(crate) fn form_inverse(&mut self) {
        if self.inverse {
            return;
        }
        let n = self.t.nrows();
        match self.kind {
            _ if self.dense => {
                self.t_inv.fill_with_identity();
                self.dense_lu.solve(self.t_inv.as_mut_slice(), n, &mut self.mem);
            }
            ReductionKind::Joints => structured_inverse(&self.t, &self.selection, &self.pivots, &self.lu6, &mut self.t_inv),
            ReductionKind::Object if self.split => structured_inverse(&self.t, &self.selection, &self.pivots, &self.arm_blocks, &mut self.t_inv),
            ReductionKind::Object | ReductionKind::Given => structured_inverse(&self.t, &self.selection, &self.pivots, &self.lu12, &mut self.t_inv),
        }
        self.inverse = true;
    }
}

/// faer's LU of the whole N12 × N12 `T` into `red.dense_lu`; `Err(smallest pivot)` if T is singular.
fn general_factor(red: &mut Reduction, scale: f64) -> Result<(), f64> {
    red.dense_lu.factor(&red.t, scale, &mut red.mem)
}

/// `y ← M_F⁻¹ y` from a factorisation of the m × m `M_F` of [`structured_factor`].
trait SolveFree<const M: usize> {
    fn solve_free(&self, y: &mut [f64; M]);
}

impl<const M: usize> SolveFree<M> for SmallLu<M> {
    fn solve_free(&self, y: &mut [f64; M]) {
        self.solve(y);
    }
}

/// The object choice's `M_F = [A*; G]` at the free joints when six joints of each arm are free
/// (`F₁`, `F₂`): `M_F = [[−J'₁F, J'₂F], [c₁J'₁F, c₂J'₂F]]`. With `uᵢ = J'ᵢF xᵢ`,
/// `M_F x = [a; g]` reads `u₂ − u₁ = a`, `c₁u₁ + c₂u₂ = g`, so (c₁ + c₂ = 1)
/// `u₁ = g − c₂ a`, `u₂ = g + c₁ a`: two 6 × 6 LUs of the arms' own `J'ᵢF` instead of one
/// 12 × 12. (Both `uᵢ` are arbitrary, so T is nonsingular only if each arm has six free joints:
/// the 12 × 12 LU is left for reporting a singular T.)
#[derive(Clone, Copy, Debug, Default)]
struct ArmBlocks {
    lu: [SmallLu<6>; 2],
    c: [f64; 2],
}

impl ArmBlocks {
    /// Factor `J'₁F = −A*` and `J'₂F = A*` at the free joints `free` (ascending, six below `n1`,
    /// six from `n1`), read from T's first six rows. `Err(smallest pivot)` if one is singular.
    fn factor(&mut self, t: &DMatrix<f64>, n1: usize, free: &[usize], c: [f64; 2], scale: f64) -> Result<(), f64> {
        let n = t.nrows();
        let t = t.as_slice();
        self.c = c;
        let mut min_pivot = f64::INFINITY;
        for (arm, cols) in free.chunks_exact(6).enumerate() {
            let lu = &mut self.lu[arm];
            for (col, &j) in lu.a.iter_mut().zip(cols) {
                let sign = if j < n1 { -1.0 } else { 1.0 };
                for (x, &tj) in col.iter_mut().zip(&t[j * n..j * n + 6]) {
                    *x = sign * tj;
                }
            }
            min_pivot = min_pivot.min(lu.factor());
        }
        pivot_check(min_pivot, scale)
    }
}

impl SolveFree<12> for ArmBlocks {
    fn solve_free(&self, y: &mut [f64; 12]) {
        let [c1, c2] = self.c;
        let mut u = [[0.0; 6]; 2];
        for k in 0..6 {
            let (a, g) = (y[k], y[6 + k]);
            u[0][k] = g - c2 * a;
            u[1][k] = g + c1 * a;
        }
        for (arm, u) in u.iter_mut().enumerate() {
            self.lu[arm].solve(u);
            y[6 * arm..6 * arm + 6].copy_from_slice(u);
        }
    }
}

/// `T = [M; E]` with `M` its first `M` rows (`A*` for joint selection, `[A*; G]` for object
/// twist) and `E` the unit rows that select the joints `S = selection`. With `F` the other `m`
/// joints (into `free`, ascending) and `M_F`, `M_S` the columns of `M` at F and S, `T x = [a; r]`
/// reads `x_S = r`, `M_F x_F = a − M_S r`, so only the m × m `M_F` is factored (into `lu`),
/// not the N12 × N12 T. `Err(smallest pivot)` if `M_F` (hence T) is singular.
fn structured_factor<const M: usize>(t: &DMatrix<f64>, selection: &[usize], free: &mut Vec<usize>, lu: &mut SmallLu<M>, scale: f64) -> Result<(), f64> {
    let n = t.nrows();
    assert_eq!(selection.len(), n - M, "structured_factor: selection size");
    complement(n, selection, free);
    let t = t.as_slice();
    for (f, &j) in free.iter().enumerate() {
        lu.a[f].copy_from_slice(&t[j * n..j * n + M]);
    }
    let min_pivot = lu.factor();
    pivot_check(min_pivot, scale)
}

/// `x = T⁻¹ rhs` with the factors of [`structured_factor`]: `x_S = rhs_S`,
/// `x_F = M_F⁻¹ (rhs_M − M_S rhs_S)`.
fn structured_solve<const M: usize>(t: &DMatrix<f64>, selection: &[usize], free: &[usize], lu: &impl SolveFree<M>, rhs: &[f64], x: &mut [f64]) {
    let n = t.nrows();
    let t = t.as_slice();
    let mut y = [0.0; M];
    y.copy_from_slice(&rhs[..M]);
    for (&s, &r) in selection.iter().zip(&rhs[M..]) {
        x[s] = r;
        for (yk, tk) in y.iter_mut().zip(&t[s * n..s * n + M]) {
            *yk -= tk * r;
        }
    }
    lu.solve_free(&mut y);
    for (&yf, &j) in y.iter().zip(free) {
        x[j] = yf;
    }
}

/// `T⁻¹ = [[M_F⁻¹, −M_F⁻¹ M_S], [0, 1]]` (rows F, then S) into `t_inv`, with the factors of
/// [`structured_factor`]: one m × m solve per column.
fn structured_inverse<const M: usize>(t: &DMatrix<f64>, selection: &[usize], free: &[usize], lu: &impl SolveFree<M>, t_inv: &mut DMatrix<f64>) {
    let n = t.nrows();
    let t = t.as_slice();
    let t_inv = t_inv.as_mut_slice();
    t_inv.fill(0.0);
    for c in 0..n {
        // Column c of T⁻¹: T x = e_c.
        let mut x = [0.0; M];
        if c < M {
            x[c] = 1.0;
        } else {
            let s = selection[c - M];
            for (xr, tr) in x.iter_mut().zip(&t[s * n..s * n + M]) {
                *xr = -tr;
            }
            t_inv[c * n + s] = 1.0;
        }
        lu.solve_free(&mut x);
        for (&xf, &j) in x.iter().zip(free) {
            t_inv[c * n + j] = xf;
        }
    }
}

/// `Π Ȧ* q̇ + Σ Ḃ q̇` (the acceleration offset of eq. (19)) into `red.vec_n2`.
fn pseudo_bias(data: &DualArmData, red: &mut Reduction) {
    debug_assert!(red.inverse, "pseudo_bias needs T⁻¹");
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
    let m = model.constraint_dim();
    let k = n - m;
    check_len("tau", n, tau.len());
    pseudo_bias(data, red);
    // r = τ − C − H_A* − H_B* q̇.
    let r = &mut red.vec_n;
    for i in 0..n {
        r[i] = tau[i] - data.c[i] - data.h_a[i] - data.h_b_qd[i];
    }
    // (20): rhs = Σᵀ {r + D* (Π Ȧ* q̇ + Σ Ḃ q̇)}.
    let sigma = red.t_inv.columns(m, k);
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
    dense_factor(red.m_red.as_mut_slice(), k, &mut red.mem).map_err(|()| ClosedChainError::NotSpd { what: "Σᵀ D* Σ" })?;
    dense_solve(red.m_red.as_slice(), k, red.nu_dot.as_mut_slice(), 1, &mut red.mem);
    // (21): S ε = A* D*⁻¹ r + Ȧ* q̇, S = A* D*⁻¹ A*ᵀ.
    data.d_llt.copy_from(&data.d_star);
    dense_factor(data.d_llt.as_mut_slice(), n, &mut data.mem).map_err(|()| ClosedChainError::NotSpd { what: "D*" })?;
    data.a_star.transpose_to(&mut data.w);
    data.rhs.copy_from(&red.vec_n);
    dense_solve(data.d_llt.as_slice(), n, data.w.as_mut_slice(), m, &mut data.mem);
    dense_solve(data.d_llt.as_slice(), n, data.rhs.as_mut_slice(), 1, &mut data.mem);
    if m == 6 {
        let mut s = Matrix6::zeros();
        let mut rhs6 = Vec6::from_column_slice(data.a_star_dot_qd.as_slice());
        for a in 0..6 {
            for b in 0..6 {
                s[(a, b)] = data.a_star.row(a).tr_dot(&data.w.column(b));
            }
            rhs6[a] += data.a_star.row(a).tr_dot(&data.rhs);
        }
        let s_ch = spd6((s + s.transpose()) * 0.5, data)?;
        red.eps.copy_from_slice(s_ch.solve(&rhs6).as_slice());
    } else {
        // More than two arms: the 6(k − 1) square S in `red.m_schur`, faer's Cholesky.
        let s = &mut red.m_schur;
        red.eps.copy_from(&data.a_star_dot_qd);
        for a in 0..m {
            for b in 0..m {
                s[(a, b)] = data.a_star.row(a).tr_dot(&data.w.column(b));
            }
            red.eps[a] += data.a_star.row(a).tr_dot(&data.rhs);
        }
        for a in 0..m {
            for b in 0..a {
                let v = (s[(a, b)] + s[(b, a)]) * 0.5;
                s[(a, b)] = v;
                s[(b, a)] = v;
            }
        }
        dense_factor(s.as_mut_slice(), m, &mut red.mem).map_err(|()| ClosedChainError::RankDeficientRows { rank: super::dynamics::rank_of_a_star(data).min(m - 1), rows: m })?;
        dense_solve(s.as_slice(), m, red.eps.as_mut_slice(), 1, &mut red.mem);
    }
    Ok(())
}
