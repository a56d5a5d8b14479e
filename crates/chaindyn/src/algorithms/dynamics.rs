//! Forward dynamics and the operational-space inverse inertia, by Cholesky of `D` (in place,
//! allocation-free): the hand-written per-size kernels below up to [`SMALL`] degrees of
//! freedom (every arm shipped), faer's in-place routines above.

use super::crba::crba_from_kinematics;
use super::jacobian::{classical_bias_from_motion, jacobian_from_kinematics, spatial_bias_from_motion, tool_motion_after_nle};
use super::kinematics::{body_inertias, forward_kinematics};
use super::rnea::nonlinear_effects_from_kinematics;
use crate::data::Data;
use crate::error::DynamicsError;
use crate::model::Model;
use crate::spatial::Vec6;
use faer::dyn_stack::MemStack;
use faer::linalg::cholesky::llt;
use faer::{MatMut, MatRef, Par};
use nalgebra::{DVector, Matrix6};

/// Relative size below which a Cholesky pivot `L_kk² / D_kk` counts as zero.
const PIVOT_TOL: f64 = 1e-12;

/// Up to this size the dense Cholesky kernels are the hand-written loops below rather than
/// faer's: for a 7 × 7 mass matrix faer's per-call dispatch costs ~2 000 instructions per
/// factorization or solve (measured with callgrind), about 5–10× the arithmetic itself.
/// Larger systems go to faer's in-place routines.
pub(crate) const SMALL: usize = 12;

/// Calls `$f::<N>($args)` for the runtime size `$n` in `1..=SMALL` (the kernels are
/// monomorphised per size so that their loops unroll and lose their bounds checks).
macro_rules! by_size {
    ($n:expr, $f:ident ( $($arg:expr),* )) => {
        match $n {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            6 => $f::<6>($($arg),*),
            7 => $f::<7>($($arg),*),
            8 => $f::<8>($($arg),*),
            9 => $f::<9>($($arg),*),
            10 => $f::<10>($($arg),*),
            11 => $f::<11>($($arg),*),
            12 => $f::<12>($($arg),*),
            _ => unreachable!("by_size: n = {} is not in 1..=SMALL", $n),
        }
    };
}
pub(crate) use by_size;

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
fn upper_col<const N: usize>(l: &[f64], col: &mut [f64; N]) {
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

/// Solve `L Lᵀ X = B` in place for the n × k column-major `x` (`l` from
/// [`factor_mass_matrix`]); faer above [`SMALL`]. Allocates nothing.
pub(crate) fn llt_solve_in_place(l: &[f64], n: usize, x: &mut [f64], mem: &mut faer::dyn_stack::MemBuffer) {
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

/// Cholesky-factor `data.mass` into `data.llt` (lower triangle). A non-positive or vanishing
/// pivot is [`DynamicsError::SingularMassMatrix`] naming its joint. Allocates nothing.
pub fn factor_mass_matrix(model: &Model, data: &mut Data) -> Result<(), DynamicsError> {
    let n = model.dof();
    data.llt.as_mut_slice().copy_from_slice(data.mass.as_slice());
    let singular = |index: usize| DynamicsError::SingularMassMatrix { joint: model.joint_names()[index].clone(), index };
    if (1..=SMALL).contains(&n) {
        by_size!(n, small_cholesky(data.llt.as_mut_slice())).map_err(singular)?;
    } else {
        let l = MatMut::from_column_major_slice_mut(data.llt.as_mut_slice(), n, n);
        let stack = MemStack::new(&mut data.mem);
        if let Err(llt::factor::LltError::NonPositivePivot { index }) =
            llt::factor::cholesky_in_place(l, Default::default(), Par::Seq, stack, Default::default())
        {
            return Err(singular(index));
        }
    }
    let (l, d) = (data.llt.as_slice(), data.mass.as_slice());
    for k in 0..n {
        let lkk = l[k * n + k];
        if !(lkk * lkk > PIVOT_TOL * d[k * n + k].abs()) || !lkk.is_finite() {
            return Err(singular(k));
        }
    }
    Ok(())
}

/// Solve `D x = rhs` in place with the factor from [`factor_mass_matrix`].
pub(crate) fn solve_in_place(data: &mut Data, rhs: &mut DVector<f64>) {
    let n = rhs.len();
    llt_solve_in_place(data.llt.as_slice(), n, rhs.as_mut_slice(), &mut data.mem);
}

/// Forward dynamics `q̈ = D⁻¹ (τ − C(q, q̇))`. Writes `data.mass`, `data.nle`, `data.llt` and
/// returns `data.qdd`. Allocates nothing.
#[track_caller]
pub fn forward_dynamics<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<&'d DVector<f64>, DynamicsError> {
    let n = model.dof();
    super::check_len("tau", n, tau.len());
    forward_kinematics(model, data, q);
    body_inertias(model, data);
    crba_from_kinematics(model, data);
    nonlinear_effects_from_kinematics(model, data, qd);
    factor_mass_matrix(model, data)?;
    let mut qdd = std::mem::take(&mut data.qdd);
    for i in 0..n {
        qdd[i] = tau[i] - data.nle[i];
    }
    solve_in_place(data, &mut qdd);
    data.qdd = qdd;
    Ok(&data.qdd)
}

/// Operational-space inverse inertia and bias at the tool origin P (MODEL.md §6, spatial,
/// world-aligned at P): `Φ = J D⁻¹ Jᵀ`, `b = (J̇q̇)_spatial − J D⁻¹ C`, so that the tool's
/// spatial acceleration under a wrench `f` at P is `a = Φ f + b` (for `τ = Jᵀ f`: C is left uncompensated, its effect is in b).
///
/// With `D = L Lᵀ` and `W = L⁻¹ Jᵀ`: `Φ = Wᵀ W` (exactly symmetric), `J D⁻¹ C = Wᵀ (L⁻¹ C)`.
/// Writes `data.jacobian`, `data.mass`, `data.nle`, `data.phi`, `data.b`. Allocates nothing.
#[track_caller]
pub fn op_space<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
) -> Result<(&'d Matrix6<f64>, &'d Vec6), DynamicsError> {
    let n = model.dof();
    forward_kinematics(model, data, q);
    body_inertias(model, data);
    crba_from_kinematics(model, data);
    nonlinear_effects_from_kinematics(model, data, qd);
    factor_mass_matrix(model, data)?;
    jacobian_from_kinematics(model, data);
    let (_, a_tip) = tool_motion_after_nle(model, data);
    let bias = spatial_bias_from_motion(data, &a_tip);
    for i in 0..n {
        for k in 0..6 {
            data.w[(i, k)] = data.jacobian[(k, i)];
        }
    }
    data.y.copy_from(&data.nle);
    lower_solve_in_place(data.llt.as_slice(), n, data.w.as_mut_slice());
    lower_solve_in_place(data.llt.as_slice(), n, data.y.as_mut_slice());
    for r in 0..6 {
        for c in r..6 {
            let v = data.w.column(r).dot(&data.w.column(c));
            data.phi[(r, c)] = v;
            data.phi[(c, r)] = v;
        }
        data.b[r] = bias[r] - data.w.column(r).dot(&data.y);
    }
    Ok((&data.phi, &data.b))
}

/// Everything a model-based controller or a closed-chain model needs from one arm at `(q, q̇)`,
/// sharing one kinematics pass (Pinocchio's `computeAllTerms`): `data.tool_pose`,
/// `data.jacobian`, `data.tool_bias` (classical `J̇q̇`), `data.mass` (D) and `data.nle` (C).
/// Allocates nothing.
#[track_caller]
pub fn compute_all_terms(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) {
    forward_kinematics(model, data, q);
    jacobian_from_kinematics(model, data);
    terms_after_jacobian(model, data, qd);
}

/// The rest of [`compute_all_terms`] when `data` already holds the kinematics and the tool
/// Jacobian at the state ([`forward_kinematics`], [`jacobian_from_kinematics`]): body inertias,
/// D, C and `J̇q̇` (the same operations, bit for bit). Allocates nothing.
pub(crate) fn terms_after_jacobian(model: &Model, data: &mut Data, qd: &[f64]) {
    body_inertias(model, data);
    crba_from_kinematics(model, data);
    nonlinear_effects_from_kinematics(model, data, qd);
    let (v_tip, a_tip) = tool_motion_after_nle(model, data);
    data.tool_bias = classical_bias_from_motion(data, &v_tip, &a_tip);
}
