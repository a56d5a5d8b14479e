//! Forward dynamics of the closed chain: given τ, find `q̈` and the internal wrench `ε`.
//!
//! The KKT system of eqs. (7) and (13),
//! `[[D*, A*ᵀ], [A*, 0]] [q̈; ε] = [τ − C − H_A* − H_B* q̇; −Ȧ* q̇]`,
//! is solved by the Schur complement `A* D*⁻¹ A*ᵀ ε = A* D*⁻¹ r + Ȧ* q̇` (eq. (21)) without ever
//! forming or factoring the N12 × N12 matrix `D*`: with `D_d = diag(D₁, D₂)` (each arm
//! Cholesky-factored by faer) and `D* = D_d + Gᵀ Λ G`, Woodbury's identity gives
//! `D*⁻¹ = D_d⁻¹ − D_d⁻¹ Gᵀ M⁻¹ G D_d⁻¹`, `M = Λ⁻¹ + G D_d⁻¹ Gᵀ`, and every remaining
//! product is a 6 × 6 matrix built from `P_i = J'_i D_i⁻¹ J'_iᵀ`.

use super::model::{DualArmData, DualArmModel};
use super::terms::kinematic_terms;
use crate::algorithms::check_len;
use crate::algorithms::dynamics::{factor_mass_matrix, llt_solve_in_place, solve_in_place};
use crate::error::ClosedChainError;
use crate::spatial::{ang, lin, vec6, Vec6};
use nalgebra::{Matrix6, SymmetricEigen};

/// Relative pivot size below which the 6 × 6 Schur complement counts as singular.
const SCHUR_TOL: f64 = 1e-12;

/// Rank of `A*` (singular values above `1e-6 σ_max`), for error reports.
pub(crate) fn rank_of_a_star(data: &DualArmData) -> usize {
    let aat: Matrix6<f64> = {
        let mut m = Matrix6::zeros();
        for r in 0..6 {
            for c in 0..6 {
                m[(r, c)] = data.a_star.row(r).dot(&data.a_star.row(c));
            }
        }
        m
    };
    let ev = SymmetricEigen::new(aat).eigenvalues;
    let max = ev.max().max(0.0);
    ev.iter().filter(|&&e| e > 1e-12 * max).count()
}

/// Cholesky of a 6 × 6 SPD matrix, or `RankDeficient` if it is (numerically) singular.
pub(crate) fn spd6(m: Matrix6<f64>, data: &DualArmData) -> Result<nalgebra::Cholesky<f64, nalgebra::U6>, ClosedChainError> {
    let scale = m.diagonal().max();
    match nalgebra::Cholesky::new(m) {
        Some(ch) if (0..6).all(|k| ch.l_dirty()[(k, k)].powi(2) > SCHUR_TOL * scale) => Ok(ch),
        _ => Err(ClosedChainError::RankDeficient { rank: rank_of_a_star(data).min(5) }),
    }
}

/// Closed-chain forward dynamics (MODEL.md §3). Writes `data.qdd`, `data.eps` (ε), `data.y`
/// (object wrench `Y = Λ v̇_c + h_c`) and `data.f` (`f_i`, the wrench arm i's tool exerts on the
/// object at E_i, world coordinates: `f₁ = L₁⁻¹(c₁Y − ε)`, `f₂ = L₂⁻¹(c₂Y + ε)`).
/// Allocates nothing.
#[track_caller]
pub fn forward_dynamics(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64], tau: &[f64]) -> Result<(), ClosedChainError> {
    check_len("tau", model.dof(), tau.len());
    kinematic_terms(model, data, q, qd);
    let c = model.c();
    let sign = [-1.0, 1.0];
    // w̄ = h_c + Λ (c₁β₁ + c₂β₂): r = τ − C − Gᵀ w̄.
    let wbar = data.h_c + data.lambda * (data.beta[0] * c[0] + data.beta[1] * c[1]);
    let mut p = [Matrix6::zeros(); 2];
    let mut a = [Vec6::zeros(); 2];
    for i in 0..2 {
        let range = model.range(i);
        let arm = model.arm(i);
        let ad = &mut data.arms[i];
        factor_mass_matrix(arm, ad).map_err(|source| ClosedChainError::Arm { arm: i + 1, source })?;
        let ni = arm.dof();
        // X_i = D_i⁻¹ J'_iᵀ.
        let x = &mut data.x[i];
        for k in 0..ni {
            for r in 0..6 {
                x[(k, r)] = data.j_prime[i][(r, k)];
            }
        }
        llt_solve_in_place(ad.llt.as_slice(), ni, &mut x.as_mut_slice()[..ni * 6], &mut data.mem);
        // u_i = D_i⁻¹ (τ_i − C_i) − c_i X_i w̄.
        let u = &mut data.u[i];
        for k in 0..ni {
            u[k] = tau[range.start + k] - ad.nle[k];
        }
        solve_in_place(ad, u);
        for k in 0..ni {
            u[k] -= c[i] * x.row(k).dot(&wbar.transpose());
        }
        for r in 0..6 {
            let jr = data.j_prime[i].row(r);
            a[i][r] = jr.tr_dot(u);
            for s in 0..6 {
                p[i][(r, s)] = jr.tr_dot(&x.column(s));
            }
        }
    }
    // M = Λ⁻¹ + c₁² P₁ + c₂² P₂; Q = A* D_d⁻¹ Gᵀ = −c₁P₁ + c₂P₂.
    let mut lambda_inv = Matrix6::zeros();
    let m = model.object().mass();
    for k in 0..3 {
        lambda_inv[(k, k)] = 1.0 / m;
    }
    let kc = data.lambda.fixed_view::<3, 3>(3, 3).into_owned();
    let kc_inv = kc.cholesky().expect("object inertia is SPD by construction").inverse();
    lambda_inv.fixed_view_mut::<3, 3>(3, 3).copy_from(&kc_inv);
    let mm = lambda_inv + p[0] * (c[0] * c[0]) + p[1] * (c[1] * c[1]);
    let mm = (mm + mm.transpose()) * 0.5;
    let m_ch = nalgebra::Cholesky::new(mm).expect("Λ⁻¹ + G D_d⁻¹ Gᵀ is SPD");
    let qm = p[0] * (-c[0]) + p[1] * c[1];
    // Schur complement S = A* D*⁻¹ A*ᵀ = P₁ + P₂ − Q M⁻¹ Qᵀ.
    let s = p[0] + p[1] - qm * m_ch.solve(&qm.transpose());
    let s_ch = spd6((s + s.transpose()) * 0.5, data)?;
    // A* D*⁻¹ r + Ȧ* q̇, with A* D_d⁻¹ r = a₂ − a₁ and G D_d⁻¹ r = c₁a₁ + c₂a₂.
    let a_dd_r = a[1] - a[0];
    let g_dd_r = a[0] * c[0] + a[1] * c[1];
    let rhs = a_dd_r - qm * m_ch.solve(&g_dd_r) + data.a_star_dot_qd;
    let eps = s_ch.solve(&rhs);
    // q̈ = D*⁻¹ (r − A*ᵀ ε): y_i = u_i − s_i X_i ε, then q̈_i = y_i − c_i X_i M⁻¹ (G y).
    let gy = (0..2).fold(Vec6::zeros(), |acc, i| acc + (a[i] - p[i] * eps * sign[i]) * c[i]);
    let z = m_ch.solve(&gy);
    for i in 0..2 {
        let range = model.range(i);
        let combo = eps * sign[i] + z * c[i];
        for k in 0..model.arm(i).dof() {
            data.qdd[range.start + k] = data.u[i][k] - data.x[i].row(k).dot(&combo.transpose());
        }
    }
    // Object acceleration through arm 1, Y, and the contact wrenches.
    let r1 = model.range(0);
    let mut acc = data.beta[0];
    for k in 0..r1.len() {
        acc += data.j_prime[0].fixed_view::<6, 1>(0, k) * data.qdd[k];
    }
    let y = data.lambda * acc + data.h_c;
    data.eps = eps;
    data.y = y;
    for i in 0..2 {
        // f_i = L_i⁻¹ w_i, L⁻¹ [f; n] = [f; n − r × f].
        let w = y * c[i] + eps * sign[i];
        data.f[i] = vec6(&lin(&w), &(ang(&w) - data.r[i].cross(&lin(&w))));
    }
    Ok(())
}
