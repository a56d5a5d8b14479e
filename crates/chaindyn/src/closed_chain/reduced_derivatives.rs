//! Analytic derivatives of the reduced-order model (docs/derivatives.md §9): `ν̇` and `ε` of
//! [`reduced_forward_dynamics`] with respect to the reduced state `(q, ν)` and to `τ`.
//!
//! The reduced model computes the same `ν̇ = B q̈ + Ḃ q̇` and ε as the full forward dynamics
//! (eq. (20) is eq. (7) premultiplied by `Σᵀ` with eq. (19) put in, eq. (21) its Schur
//! complement), so its derivatives at fixed `q̇` are those of §7 multiplied by B, plus the
//! derivatives of `B` and `Ḃ q̇` for the object choice (from the object's velocity and
//! acceleration as each arm carries it, §6). The reduced state holds `ν` instead of `q̇`:
//! `q̇ = T⁻¹ [a; ν]` with `a = A* q̇` (zero on the closed chain, where `q̇ = Σ ν`), so a change
//! of q at fixed `(a, ν)` moves q̇ by `∂q̇/∂q = −T⁻¹ [∂(A* q̇)/∂q; ∂(B q̇)/∂q]` (from
//! `∂T⁻¹ = −T⁻¹ ∂T T⁻¹`). Allocates nothing after [`ReducedDerivatives::new`].

use super::derivatives::{forward_dynamics_derivatives, mul_into};
use super::model::{DualArmData, DualArmModel};
use super::reduction::{reduce, reduced_forward_dynamics, BChoice, Reduction, ReductionKind};
use crate::closed_chain::ClosedChainError;
use nalgebra::DMatrix;

/// Derivatives of the reduced-order model at a state (after
/// [`reduced_forward_dynamics_derivatives`]): `ν̇` ((N12 − 6) entries) and the internal
/// wrench ε (6) with respect to the configuration `q` (N12 columns, at fixed pseudovelocities
/// ν and fixed `A* q̇`), to ν (N12 − 6 columns) and to τ (N12 columns). Row = output entry,
/// column = input entry, as [`super::ChainDerivatives`]. Full joint coordinates for q: the
/// directions tangent to the closed chain are the columns of `Σ` ([`Reduction::sigma`],
/// `A* Σ = 0`), and along them the derivatives are intrinsic (docs/derivatives.md §9.3).
#[derive(Clone, Debug)]
pub struct ReducedDerivatives {
    /// `∂ν̇/∂q` at fixed ν ((N12 − 6) × N12).
    pub dnu_dot_dq: DMatrix<f64>,
    /// `∂ν̇/∂ν` ((N12 − 6) × (N12 − 6)).
    pub dnu_dot_dnu: DMatrix<f64>,
    /// `∂ν̇/∂τ = B ∂q̈/∂τ` ((N12 − 6) × N12).
    pub dnu_dot_dtau: DMatrix<f64>,
    /// `∂ε/∂q` at fixed ν (6 × N12).
    pub deps_dq: DMatrix<f64>,
    /// `∂ε/∂ν` (6 × (N12 − 6)).
    pub deps_dnu: DMatrix<f64>,
    /// `∂ε/∂τ` (6 × N12).
    pub deps_dtau: DMatrix<f64>,
    /// `∂q̇/∂q` at fixed ν and `A* q̇` (N12 × N12): how the joint velocity `q̇ = T⁻¹ [A* q̇; ν]`
    /// moves with q (on the closed chain, the compensating velocity of a tangent `δq`).
    pub dqd_dq: DMatrix<f64>,
    /// `∂ν̇/∂q` at fixed q̇, `∂ν̇/∂q̇`, `[∂(A* q̇)/∂q; ∂(B q̇)/∂q]` and Σ (scratch).
    nu_dot_dq: DMatrix<f64>,
    nu_dot_dqd: DMatrix<f64>,
    dt_qd: DMatrix<f64>,
    sigma: DMatrix<f64>,
}

impl ReducedDerivatives {
    /// Buffers sized for `model`.
    pub fn new(model: &DualArmModel) -> Self {
        let n = model.dof();
        let m = model.constraint_dim();
        let k = n - m;
        Self {
            dnu_dot_dq: DMatrix::zeros(k, n),
            dnu_dot_dnu: DMatrix::zeros(k, k),
            dnu_dot_dtau: DMatrix::zeros(k, n),
            deps_dq: DMatrix::zeros(m, n),
            deps_dnu: DMatrix::zeros(m, k),
            deps_dtau: DMatrix::zeros(m, n),
            dqd_dq: DMatrix::zeros(n, n),
            nu_dot_dq: DMatrix::zeros(k, n),
            nu_dot_dqd: DMatrix::zeros(k, n),
            dt_qd: DMatrix::zeros(n, n),
            sigma: DMatrix::zeros(n, k),
        }
    }
}

/// Derivatives of the reduced-order model at `(q, q̇, τ)` with the pseudovelocities of
/// `choice` (docs/derivatives.md §9) into `out`. First evaluates the model as
/// [`reduce`] and [`reduced_forward_dynamics`] do (so `red.nu_dot`, `red.eps` and every field
/// of `red` are theirs, the same bits, with the same errors), then the closed chain's
/// forward-dynamics derivatives ([`forward_dynamics_derivatives`], left in
/// `data.derivatives`), then the chain rule through B, `Ḃ q̇` and `T⁻¹`. The state is
/// `(q, ν = B q̇)`, with q̇ recovered as `T⁻¹ [A* q̇; ν]` (`Σ ν` on the closed chain).
///
/// For [`BChoice::Joints`] B is constant (`Ḃ = 0`); for [`BChoice::Object`] `B = [G(q); R]`
/// and `Ḃ q̇ = [c₁β₁ + c₂β₂; 0]` are differentiated; a [`BChoice::Given`] B and its `Ḃ q̇`
/// are constants (the caller's numbers, the same at every state, as the reduced model takes
/// them). An automatic selection (`None`) is picked at this state and held fixed in the
/// derivatives (`red.choice()` returns it). Two arms (another count is
/// [`ClosedChainError::NeedsTwoArms`]). Allocates nothing when the choice holds its selection
/// or B.
#[allow(clippy::too_many_arguments)]
#[track_caller]
pub fn reduced_forward_dynamics_derivatives<'o>(
    model: &DualArmModel,
    data: &mut DualArmData,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    choice: &BChoice,
    red: &mut Reduction,
    out: &'o mut ReducedDerivatives,
) -> Result<&'o ReducedDerivatives, ClosedChainError> {
    model.require_two_arms("reduced_forward_dynamics_derivatives")?;
    reduce(model, data, q, qd, choice, red)?;
    reduced_forward_dynamics(model, data, tau, red)?;
    forward_dynamics_derivatives(model, data, q, qd, tau)?;
    let m = model.constraint_dim();
    let c = model.c();
    let sign = [-1.0, 1.0];
    let d = &data.derivatives;
    let ReducedDerivatives { dnu_dot_dq, dnu_dot_dnu, dnu_dot_dtau, deps_dq, deps_dnu, deps_dtau, dqd_dq, nu_dot_dq, nu_dot_dqd, dt_qd, sigma } = out;
    // At fixed q̇: ν̇ = B q̈ + Ḃ q̇, so ∂ν̇/∂x = B ∂q̈/∂x (+ the object rows' own terms below).
    mul_into(nu_dot_dq, 1.0, &red.b, false, &d.dqdd_dq, 0.0);
    mul_into(nu_dot_dqd, 1.0, &red.b, false, &d.dqdd_dqd, 0.0);
    mul_into(dnu_dot_dtau, 1.0, &red.b, false, &d.dqdd_dtau, 0.0);
    // [∂(A* q̇)/∂q; ∂(B q̇)/∂q]: A* q̇ = v₂ − v₁ with v_i = J'_i q̇_i the object's twist as arm
    // i carries it (§6's ∂[ṗ; ω]/∂q of the centre of mass on tool i).
    dt_qd.fill(0.0);
    for i in 0..2 {
        let start = model.range(i).start;
        let pt = &d.points[i];
        for j in 0..model.arm(i).dof() {
            for r in 0..6 {
                dt_qd[(r, start + j)] = sign[i] * pt.dvel_dq[(r, j)];
            }
        }
    }
    if red.kind == ReductionKind::Object {
        // ν's first six entries are v_c = G q̇ = Σ c_i v_i, with rate Σ c_i a_i, a_i = J'_i q̈_i
        // + β_i the object's classical acceleration as arm i carries it: at fixed q̈ its
        // derivatives are §6's, which hold both ∂G/∂q q̈ and those of Ḃ q̇ = Σ c_i β_i.
        for i in 0..2 {
            let start = model.range(i).start;
            let pt = &d.points[i];
            for j in 0..model.arm(i).dof() {
                for r in 0..6 {
                    nu_dot_dq[(r, start + j)] += c[i] * pt.dacc_dq[(r, j)];
                    nu_dot_dqd[(r, start + j)] += c[i] * pt.dacc_dqd[(r, j)];
                    dt_qd[(m + r, start + j)] = c[i] * pt.dvel_dq[(r, j)];
                }
            }
        }
    }
    // ∂q̇/∂q = −T⁻¹ [∂(A* q̇)/∂q; ∂(B q̇)/∂q] at fixed (A* q̇, ν).
    mul_into(dqd_dq, -1.0, &red.t_inv, false, dt_qd, 0.0);
    sigma.copy_from(&red.sigma());
    // (q, ν): ∂/∂q|_ν = ∂/∂q|_q̇ + ∂/∂q̇ ∂q̇/∂q, ∂/∂ν = ∂/∂q̇ Σ.
    dnu_dot_dq.copy_from(nu_dot_dq);
    mul_into(dnu_dot_dq, 1.0, nu_dot_dqd, false, dqd_dq, 1.0);
    mul_into(dnu_dot_dnu, 1.0, nu_dot_dqd, false, sigma, 0.0);
    deps_dq.copy_from(&d.deps_dq);
    mul_into(deps_dq, 1.0, &d.deps_dqd, false, dqd_dq, 1.0);
    mul_into(deps_dnu, 1.0, &d.deps_dqd, false, sigma, 0.0);
    deps_dtau.copy_from(&d.deps_dtau);
    Ok(out)
}
