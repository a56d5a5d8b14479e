//! Forward dynamics and the operational-space inverse inertia, by Cholesky of `D` (faer,
//! in place, allocation-free).

use super::crba::crba_from_kinematics;
use super::jacobian::{classical_bias_from_kinematics, jacobian_from_kinematics, spatial_bias_from_kinematics};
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

/// Cholesky-factor `data.mass` into `data.llt` (lower triangle). A non-positive or vanishing
/// pivot is [`DynamicsError::SingularMassMatrix`] naming its joint. Allocates nothing.
pub fn factor_mass_matrix(model: &Model, data: &mut Data) -> Result<(), DynamicsError> {
    let n = model.dof();
    data.llt.copy_from(&data.mass);
    let l = MatMut::from_column_major_slice_mut(data.llt.as_mut_slice(), n, n);
    let stack = MemStack::new(&mut data.mem);
    let singular = |index: usize| DynamicsError::SingularMassMatrix { joint: model.joint_names()[index].clone(), index };
    if let Err(llt::factor::LltError::NonPositivePivot { index }) =
        llt::factor::cholesky_in_place(l, Default::default(), Par::Seq, stack, Default::default())
    {
        return Err(singular(index));
    }
    for k in 0..n {
        let lkk = data.llt[(k, k)];
        if !(lkk * lkk > PIVOT_TOL * data.mass[(k, k)].abs()) || !lkk.is_finite() {
            return Err(singular(k));
        }
    }
    Ok(())
}

/// Solve `D x = rhs` in place with the factor from [`factor_mass_matrix`].
pub(crate) fn solve_in_place(data: &mut Data, rhs: &mut DVector<f64>) {
    let n = rhs.len();
    let l = MatRef::from_column_major_slice(data.llt.as_slice(), n, n);
    let x = MatMut::from_column_major_slice_mut(rhs.as_mut_slice(), n, 1);
    llt::solve::solve_in_place(l, x, Par::Seq, MemStack::new(&mut data.mem));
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
    let bias = spatial_bias_from_kinematics(model, data, qd);
    for i in 0..n {
        for k in 0..6 {
            data.w[(i, k)] = data.jacobian[(k, i)];
        }
    }
    data.y.copy_from(&data.nle);
    let l = MatRef::from_column_major_slice(data.llt.as_slice(), n, n);
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        l,
        MatMut::from_column_major_slice_mut(data.w.as_mut_slice(), n, 6),
        Par::Seq,
    );
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        l,
        MatMut::from_column_major_slice_mut(data.y.as_mut_slice(), n, 1),
        Par::Seq,
    );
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
    body_inertias(model, data);
    crba_from_kinematics(model, data);
    nonlinear_effects_from_kinematics(model, data, qd);
    jacobian_from_kinematics(model, data);
    data.tool_bias = classical_bias_from_kinematics(model, data, qd);
}
