//! The terms of the closed-chain joint-space model (MODEL.md §2–§3, Unseren Part 2 eqs. (3),
//! (7)–(11)).

use super::model::{DualArmData, DualArmModel};
use crate::algorithms::{check_len, compute_all_terms};
use crate::spatial::{ang, lin, skew, vec6, Vec6};
use nalgebra::{DMatrix, Matrix6};

/// Per-arm terms and the object's kinematics and inertia:
///
/// - each arm: tool pose, `J_i`, `J̇_i q̇_i`, `D_i`, `C_i` (one kinematics pass per arm);
/// - `r_i = R_Ei R_Giᵀ p_Gi` (tool origin relative to the centre of mass, object carried by
///   arm i), `L_i`, `J'_i = L_i⁻ᵀ J_i`, `β_i = L_i⁻ᵀ J̇_i q̇_i − [ω_i × (ω_i × r_i); 0]`;
/// - object pose `X_c = X_E1 G₁⁻¹` and twist `J'₁ q̇₁`; `Λ`, `h_c`, `G`, `A*`, `Ȧ* q̇`.
///
/// Allocates nothing.
#[track_caller]
pub fn kinematic_terms(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64]) {
    let n = model.dof();
    check_len("q", n, q.len());
    check_len("qd", n, qd.len());
    let c = model.c();
    let mut omega = nalgebra::Vector3::zeros();
    for i in 0..2 {
        let range = model.range(i);
        let arm = model.arm(i);
        let ad = &mut data.arms[i];
        compute_all_terms(arm, ad, &q[range.clone()], &qd[range.clone()]);
        let grasp = model.object().grasp(i);
        let r = ad.tool_pose.rotation * grasp.rotation.transpose() * grasp.translation;
        data.r[i] = r;
        let mut l = Matrix6::identity();
        l.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&r));
        data.l[i] = l;
        // J'_i = L_i⁻ᵀ J_i: linear rows gain r × (angular rows).
        let jp = &mut data.j_prime[i];
        for k in 0..arm.dof() {
            let col = ad.jacobian.fixed_view::<6, 1>(0, k).into_owned();
            let (v, w) = (lin(&col), ang(&col));
            jp.fixed_view_mut::<6, 1>(0, k).copy_from(&vec6(&(v + r.cross(&w)), &w));
            data.a_star.fixed_view_mut::<6, 1>(0, range.start + k).copy_from(&(jp.fixed_view::<6, 1>(0, k) * if i == 0 { -1.0 } else { 1.0 }));
            data.g.fixed_view_mut::<6, 1>(0, range.start + k).copy_from(&(jp.fixed_view::<6, 1>(0, k) * c[i]));
        }
        // Arm i's tool twist and β_i.
        let qdi = &qd[range];
        let mut w_i = nalgebra::Vector3::zeros();
        for (k, &qk) in qdi.iter().enumerate() {
            w_i += ad.jacobian.fixed_view::<3, 1>(3, k) * qk;
        }
        let bias = ad.tool_bias;
        let (bl, ba) = (lin(&bias), ang(&bias));
        data.beta[i] = vec6(&(bl + r.cross(&ba) - w_i.cross(&w_i.cross(&r))), &ba);
        omega += w_i * c[i];
    }
    // The object as carried by arm 1.
    let x1 = data.arms[0].tool_pose;
    let xc = x1 * model.object().grasp(0).inverse();
    data.object_pose = xc;
    let mut twist = Vec6::zeros();
    for (k, &qk) in qd[model.range(0)].iter().enumerate() {
        twist += data.j_prime[0].fixed_view::<6, 1>(0, k) * qk;
    }
    data.object_twist = twist;
    let m = model.object().mass();
    let kc = xc.rotation * model.object().inertia() * xc.rotation.transpose();
    let mut lambda = Matrix6::zeros();
    lambda.fixed_view_mut::<3, 3>(0, 0).copy_from(&(nalgebra::Matrix3::identity() * m));
    lambda.fixed_view_mut::<3, 3>(3, 3).copy_from(&kc);
    data.lambda = lambda;
    data.h_c = vec6(&(-model.gravity() * m), &omega.cross(&(kc * omega)));
    data.a_star_dot_qd = data.beta[1] - data.beta[0];
}

/// All terms of eq. (7): [`kinematic_terms`], then `D* = diag(D₁, D₂) + Gᵀ Λ G` (eq. (8),
/// `d = c`), `C = [C₁; C₂]`, `H_A* = Gᵀ h_c` (10), `H_B* q̇ = Gᵀ Λ (c₁β₁ + c₂β₂)` (11).
/// Allocates nothing.
#[track_caller]
pub fn terms(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64]) {
    kinematic_terms(model, data, q, qd);
    inertia_matrix_general_into(model, data, model.c());
    let c = model.c();
    let wb = data.lambda * (data.beta[0] * c[0] + data.beta[1] * c[1]);
    for i in 0..2 {
        let range = model.range(i);
        data.c.rows_mut(range.start, range.len()).copy_from(&data.arms[i].nle);
    }
    let n = model.dof();
    for k in 0..n {
        let gk = data.g.fixed_view::<6, 1>(0, k);
        data.h_a[k] = gk.dot(&data.h_c);
        data.h_b_qd[k] = gk.dot(&wb);
    }
}

/// `D*` into `data.d_star` for weights `d`.
fn inertia_matrix_general_into(model: &DualArmModel, data: &mut DualArmData, d: [f64; 2]) {
    let c = model.c();
    data.d_star.fill(0.0);
    for i in 0..2 {
        let ri = model.range(i);
        data.d_star.view_mut((ri.start, ri.start), (ri.len(), ri.len())).copy_from(&data.arms[i].mass);
    }
    // Block (i, j) += c_i d_j J'_iᵀ Λ J'_j, column by column to stay allocation-free.
    for j in 0..2 {
        let rj = model.range(j);
        for kj in 0..rj.len() {
            let lj = data.lambda * data.j_prime[j].fixed_view::<6, 1>(0, kj);
            for i in 0..2 {
                let ri = model.range(i);
                let w = c[i] * d[j];
                for ki in 0..ri.len() {
                    data.d_star[(ri.start + ki, rj.start + kj)] += w * data.j_prime[i].fixed_view::<6, 1>(0, ki).dot(&lj);
                }
            }
        }
    }
}

/// The system inertia matrix of eq. (8) for general weights `d` (`d₁ + d₂ = 1`), after
/// [`kinematic_terms`]: block (i, j) = `D_i δ_ij + c_i d_j J'_iᵀ Λ J'_j`. Symmetric only for
/// `d = c`; `d = (1, 0)` is the asymmetric matrix `D'` of eq. (4). Returns a new matrix.
pub fn inertia_matrix_general(model: &DualArmModel, data: &mut DualArmData, d: [f64; 2]) -> DMatrix<f64> {
    let keep = data.d_star.clone();
    inertia_matrix_general_into(model, data, d);
    std::mem::replace(&mut data.d_star, keep)
}
