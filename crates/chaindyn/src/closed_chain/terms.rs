//! The terms of the closed-chain joint-space model (docs/theory.md §2–§3, Unseren Part 2 eqs. (3),
//! (7)–(11)).

use super::model::{by_arm_count, DualArmData, DualArmModel};
use crate::algorithms::{check_len, compute_all_terms};
use crate::spatial::{ang, lin, skew, vec6, Vec6};
use nalgebra::{DMatrix, Matrix6, Vector3};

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
    by_arm_count!(model.arm_count(), kinematic_terms_fixed, kinematic_terms_n(model, data, q, qd))
}

fn kinematic_terms_fixed<const K: usize>(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64]) {
    kinematic_terms_n(K, model, data, q, qd)
}

/// The body of [`kinematic_terms`] for `k` arms (the per-arm slices cut to k once, so that
/// with k a constant ([`by_arm_count`]) the loops index them without bounds checks; the
/// same for the functions below).
#[inline(always)]
fn kinematic_terms_n(k: usize, model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64]) {
    let starts = &model.starts()[..=k];
    let (arms, data_arms) = (&model.arms()[..k], &mut data.arms[..k]);
    for i in 0..k {
        let range = starts[i]..starts[i + 1];
        compute_all_terms(&arms[i], &mut data_arms[i], &q[range.clone()], &qd[range]);
    }
    object_terms_n(k, model, data, qd);
}

/// `r_i`, `L_i`, `J'_i`, `A*` and `G` from the arms' tool poses and Jacobians (after their
/// kinematics and [`crate::algorithms::jacobian::jacobian_from_kinematics`]).
pub(crate) fn constraint_jacobians(model: &DualArmModel, data: &mut DualArmData) {
    by_arm_count!(model.arm_count(), constraint_jacobians_fixed, constraint_jacobians_n(model, data))
}

fn constraint_jacobians_fixed<const K: usize>(model: &DualArmModel, data: &mut DualArmData) {
    constraint_jacobians_n(K, model, data)
}

#[inline(always)]
fn constraint_jacobians_n(k: usize, model: &DualArmModel, data: &mut DualArmData) {
    let c = &model.c()[..k];
    let starts = &model.starts()[..=k];
    let rows = 6 * (k - 1);
    let (data_arms, rs, ls, jps) = (&data.arms[..k], &mut data.r[..k], &mut data.l[..k], &mut data.j_prime[..k]);
    for i in 0..k {
        let start = starts[i];
        let ad = &data_arms[i];
        let grasp = model.object().grasp(i);
        let r = ad.tool_pose.rotation * grasp.rotation.transpose() * grasp.translation;
        rs[i] = r;
        let mut l = Matrix6::identity();
        l.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&r));
        ls[i] = l;
        // J'_i = L_i⁻ᵀ J_i: linear rows gain r × (angular rows). A*'s column of a joint of
        // arm 1 is −J'₁'s in every block row; of arm i > 1, J'_i's in block row i − 1 (the
        // other entries stay zero).
        let jp = jps[i].as_mut_slice().chunks_exact_mut(6);
        let a_star = data.a_star.as_mut_slice()[rows * start..].chunks_exact_mut(rows);
        let g = data.object_jacobian.as_mut_slice()[6 * start..].chunks_exact_mut(6);
        for (((col, jp), a), g) in ad.jacobian.as_slice().chunks_exact(6).zip(jp).zip(a_star).zip(g) {
            let w = Vector3::new(col[3], col[4], col[5]);
            let v = Vector3::new(col[0], col[1], col[2]) + r.cross(&w);
            let jcol = [v.x, v.y, v.z, w.x, w.y, w.z];
            for kk in 0..6 {
                jp[kk] = jcol[kk];
                if i == 0 {
                    for b in 0..k - 1 {
                        a[6 * b + kk] = -1.0 * jcol[kk];
                    }
                } else {
                    a[6 * (i - 1) + kk] = jcol[kk];
                }
                g[kk] = c[i] * jcol[kk];
            }
        }
    }
}

/// Everything of [`kinematic_terms`] after the arms' own terms ([`compute_all_terms`]).
pub(crate) fn object_terms(model: &DualArmModel, data: &mut DualArmData, qd: &[f64]) {
    by_arm_count!(model.arm_count(), object_terms_fixed, object_terms_n(model, data, qd))
}

fn object_terms_fixed<const K: usize>(model: &DualArmModel, data: &mut DualArmData, qd: &[f64]) {
    object_terms_n(K, model, data, qd)
}

#[inline(always)]
fn object_terms_n(k: usize, model: &DualArmModel, data: &mut DualArmData, qd: &[f64]) {
    constraint_jacobians_n(k, model, data);
    let c = &model.c()[..k];
    let starts = &model.starts()[..=k];
    let qd = &qd[..starts[k]];
    let mut omega = Vector3::zeros();
    {
        let (data_arms, rs, beta) = (&data.arms[..k], &data.r[..k], &mut data.beta[..k]);
        for i in 0..k {
            let ad = &data_arms[i];
            let r = rs[i];
            // Arm i's tool angular velocity and β_i.
            let mut w_i = Vector3::zeros();
            for (col, &qk) in ad.jacobian.as_slice().chunks_exact(6).zip(&qd[starts[i]..starts[i + 1]]) {
                w_i += Vector3::new(col[3], col[4], col[5]) * qk;
            }
            let bias = ad.tool_bias;
            let (bl, ba) = (lin(&bias), ang(&bias));
            beta[i] = vec6(&(bl + r.cross(&ba) - w_i.cross(&w_i.cross(&r))), &ba);
            omega += w_i * c[i];
        }
    }
    // The object as carried by arm 1.
    let x1 = data.arms[0].tool_pose;
    let xc = x1 * model.object().grasp(0).inverse();
    data.object_pose = xc;
    let mut twist = Vec6::zeros();
    for (col, &qk) in data.j_prime[0].as_slice().chunks_exact(6).zip(&qd[..starts[1]]) {
        twist += Vec6::from_column_slice(col) * qk;
    }
    data.object_twist = twist;
    let m = model.object().mass();
    let kc = xc.rotation * model.object().inertia() * xc.rotation.transpose();
    let mut lambda = Matrix6::zeros();
    lambda.fixed_view_mut::<3, 3>(0, 0).copy_from(&(nalgebra::Matrix3::identity() * m));
    lambda.fixed_view_mut::<3, 3>(3, 3).copy_from(&kc);
    data.lambda = lambda;
    data.h_c = vec6(&(-model.gravity() * m), &omega.cross(&(kc * omega)));
    let (beta, out) = (&data.beta[..k], &mut data.a_star_dot_qd.as_mut_slice()[..6 * (k - 1)]);
    for j in 1..k {
        let d = beta[j] - beta[0];
        out[6 * (j - 1)..6 * j].copy_from_slice(d.as_slice());
    }
}

/// All terms of eq. (7): [`kinematic_terms`], then `D* = diag(D₁, …, D_k) + Gᵀ Λ G` (eq. (8),
/// `d = c`), `C = [C₁; …]`, `H_A* = Gᵀ h_c` (10), `H_B* q̇ = Gᵀ Λ Σ c_iβ_i` (11).
/// Allocates nothing.
#[track_caller]
pub fn terms(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64]) {
    kinematic_terms(model, data, q, qd);
    inertia_matrix_into(model, data);
    bias_terms(model, data);
}

/// `C = [C₁; C₂]`, `H_A* = Gᵀ h_c` (10) and `H_B* q̇ = Gᵀ Λ (c₁β₁ + c₂β₂)` (11) after
/// [`kinematic_terms`]: everything of [`terms`] but `D*`. Allocates nothing.
pub(crate) fn bias_terms(model: &DualArmModel, data: &mut DualArmData) {
    let k = model.arm_count();
    let wb = data.lambda * shared_sum(model.c(), &data.beta[..k]);
    for (ad, range) in data.arms[..k].iter().zip(model.starts().windows(2)) {
        data.c.as_mut_slice()[range[0]..range[1]].copy_from_slice(ad.nle.as_slice());
    }
    for (k, gk) in data.object_jacobian.as_slice().chunks_exact(6).enumerate() {
        let gk = Vec6::from_column_slice(gk);
        data.h_a[k] = gk.dot(&data.h_c);
        data.h_b_qd[k] = gk.dot(&wb);
    }
}

/// `out = D* u` (N12) from the blocks of eq. (8), `D_i u_i + Gᵀ Λ (G u)`, after
/// [`kinematic_terms`] — without forming `D*`. Allocates nothing.
pub(crate) fn d_star_mul(model: &DualArmModel, data: &DualArmData, u: &[f64], out: &mut [f64]) {
    let n = model.dof();
    let g = data.object_jacobian.as_slice();
    let mut gu = Vec6::zeros();
    for (gj, &uj) in g.chunks_exact(6).zip(u) {
        gu += Vec6::from_column_slice(gj) * uj;
    }
    let w = data.lambda * gu;
    for (ad, ends) in data.arms[..model.arm_count()].iter().zip(model.starts().windows(2)) {
        let range = ends[0]..ends[1];
        let ni = range.len();
        let (d, ui) = (ad.mass.as_slice(), &u[range.clone()]);
        // D_i is symmetric: row k is column k (contiguous).
        for (k, o) in out[range].iter_mut().enumerate() {
            let col = &d[k * ni..(k + 1) * ni];
            *o = col.iter().zip(ui).map(|(a, b)| a * b).sum::<f64>();
        }
    }
    for (o, gk) in out[..n].iter_mut().zip(g.chunks_exact(6)) {
        *o += Vec6::from_column_slice(gk).dot(&w);
    }
}

/// `D* = diag(D₁, D₂) + Gᵀ (Λ G)` (eq. (8), `d = c`) into `data.d_star`, exactly symmetric:
/// `Λ G` column by column from the block structure `Λ = diag(m_c 1, K_c)`, then one 6-vector
/// dot product per entry of the lower triangle.
pub(crate) fn inertia_matrix_into(model: &DualArmModel, data: &mut DualArmData) {
    let n = model.dof();
    let m = model.object().mass();
    let kc = data.lambda.fixed_view::<3, 3>(3, 3).into_owned();
    let g = data.object_jacobian.as_slice();
    for (u, gb) in data.lambda_g.iter_mut().zip(g.chunks_exact(6)) {
        let gb = Vec6::from_column_slice(gb);
        *u = vec6(&(lin(&gb) * m), &(kc * ang(&gb)));
    }
    let ds = data.d_star.as_mut_slice();
    for i in 0..model.arm_count() {
        let range = model.range(i);
        let d = data.arms[i].mass.as_slice();
        let ni = range.len();
        for b in range.clone() {
            let u = &data.lambda_g[b];
            for a in b..n {
                let mut v = Vec6::from_column_slice(&g[6 * a..6 * a + 6]).dot(u);
                if a < range.end {
                    v += d[(b - range.start) * ni + (a - range.start)];
                }
                ds[b * n + a] = v;
                ds[a * n + b] = v;
            }
        }
    }
}

/// `D*` into `data.d_star` for weights `d`.
fn inertia_matrix_general_into(model: &DualArmModel, data: &mut DualArmData, d: &[f64]) {
    let c = model.c();
    let k = model.arm_count();
    data.d_star.fill(0.0);
    for i in 0..k {
        let ri = model.range(i);
        data.d_star.view_mut((ri.start, ri.start), (ri.len(), ri.len())).copy_from(&data.arms[i].mass);
    }
    // Block (i, j) += c_i d_j J'_iᵀ Λ J'_j, column by column to stay allocation-free.
    for j in 0..k {
        let rj = model.range(j);
        for kj in 0..rj.len() {
            let lj = data.lambda * data.j_prime[j].fixed_view::<6, 1>(0, kj);
            for i in 0..k {
                let ri = model.range(i);
                let w = c[i] * d[j];
                for ki in 0..ri.len() {
                    data.d_star[(ri.start + ki, rj.start + kj)] += w * data.j_prime[i].fixed_view::<6, 1>(0, ki).dot(&lj);
                }
            }
        }
    }
}

/// The system inertia matrix of eq. (8) for general weights `d` (one per arm, `Σ d_i = 1`),
/// after [`kinematic_terms`]: block (i, j) = `D_i δ_ij + c_i d_j J'_iᵀ Λ J'_j`. Symmetric only
/// for `d = c`; `d = (1, 0)` is the asymmetric matrix `D'` of eq. (4). Returns a new matrix.
///
/// # Panics
/// If `d` does not have one weight per arm.
pub fn inertia_matrix_general(model: &DualArmModel, data: &mut DualArmData, d: impl AsRef<[f64]>) -> DMatrix<f64> {
    let d = d.as_ref();
    assert_eq!(d.len(), model.arm_count(), "inertia_matrix_general: one weight per arm");
    let keep = data.d_star.clone();
    inertia_matrix_general_into(model, data, d);
    std::mem::replace(&mut data.d_star, keep)
}

/// `Σ_i c_i v_i`, the first term first (two arms: `v₁ c₁ + v₂ c₂`, as written before the
/// k-arm form, so the same operations in the same order).
#[inline]
pub(crate) fn shared_sum(c: &[f64], v: &[Vec6]) -> Vec6 {
    let mut s = v[0] * c[0];
    for (vi, &ci) in v[1..].iter().zip(&c[1..]) {
        s += vi * ci;
    }
    s
}
