//! Forward dynamics and the operational-space inverse inertia, by Cholesky of `D` (in place,
//! allocation-free): the hand-written per-size kernels below up to 12 (`linalg::SMALL`) degrees of
//! freedom (every arm shipped), faer's in-place routines above.

use super::crba::crba_from_kinematics;
use super::jacobian::{classical_bias_from_motion, jacobian_from_kinematics, spatial_bias_from_motion, tool_motion_after_nle};
use super::kinematics::{body_inertias, forward_kinematics};
use super::rnea::nonlinear_effects_from_kinematics;
use crate::data::Data;
use crate::algorithms::DynamicsError;
use crate::model::Model;
use crate::spatial::Vec6;
use crate::linalg::llt::{factor_spd, llt_solve_in_place, lower_solve_in_place};
use nalgebra::{DVector, Matrix6};

/// Cholesky-factor `data.mass` into `data.llt` (lower triangle). A non-positive or vanishing
/// pivot is [`DynamicsError::SingularMassMatrix`] naming its joint. Allocates nothing.
pub fn factor_mass_matrix(model: &Model, data: &mut Data) -> Result<(), DynamicsError> {
    let n = model.dof();
    let singular = |index: usize| DynamicsError::SingularMassMatrix { joint: model.joint_names()[index].clone(), index };
    factor_spd(data.mass.as_slice(), data.llt.as_mut_slice(), n, &mut data.mem).map_err(singular)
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

/// Operational-space inverse inertia and bias at the tool origin P (docs/theory.md §6, spatial,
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
