//! Forward dynamics of the closed chain: given τ, find `q̈` and the internal wrench `ε`.
//!
//! The KKT system of eqs. (7) and (13),
//! `[[D*, A*ᵀ], [A*, 0]] [q̈; ε] = [τ − C − H_A* − H_B* q̇; −Ȧ* q̇]`,
//! is solved by the Schur complement `A* D*⁻¹ A*ᵀ ε = A* D*⁻¹ r + Ȧ* q̇` (eq. (21)) without ever
//! forming or factoring the N12 × N12 matrix `D*`: with `D_d = diag(D₁, D₂)` (each arm
//! Cholesky-factored, `D_i = L_i L_iᵀ`) and `D* = D_d + Gᵀ Λ G`, Woodbury's identity gives
//! `D*⁻¹ = D_d⁻¹ − D_d⁻¹ Gᵀ M⁻¹ G D_d⁻¹`, `M = Λ⁻¹ + G D_d⁻¹ Gᵀ`, and every remaining
//! product is a 6 × 6 matrix built from `P_i = J'_i D_i⁻¹ J'_iᵀ = W_iᵀ W_i`, `W_i = L_i⁻¹ J'_iᵀ`.
//!
//! Per arm the work is one forward substitution of the 6 rows of `J'_i` and of `τ_i − C_i`
//! together (row k of `W_i` is a 6-vector), the rank-one sums `P_i = Σ_k w_k w_kᵀ`,
//! `b_i = Σ_k w_k y_k`, and one backward substitution for `q̈_i` at the end; the kernels are
//! monomorphised per arm size up to 12 (`linalg::SMALL`) joints (fixed trip counts, no bounds checks),
//! with the same code at run-time size above.

use super::model::{by_arm_count, DualArmData, DualArmModel};
use super::terms::{kinematic_terms, object_terms, shared_sum};
use crate::algorithms::check_len;
use crate::algorithms::dynamics::factor_mass_matrix;
use crate::closed_chain::ClosedChainError;
use crate::linalg::llt::{small_cholesky, small_llt_solve, Llt6};
use crate::linalg::{by_size, RANK_EIGEN_TOL, SCHUR_PIVOT_TOL, SMALL};
use crate::spatial::{ang, lin, vec6, Vec6};
use nalgebra::{DMatrix, Matrix3, Matrix6, SymmetricEigen};

/// Rank of `A*` (singular values above `1e-6 σ_max`), for error reports.
pub(crate) fn rank_of_a_star(data: &DualArmData) -> usize {
    let rows = data.a_star.nrows();
    let ev = if rows == 6 {
        let mut m = Matrix6::zeros();
        for r in 0..6 {
            for c in 0..6 {
                m[(r, c)] = data.a_star.row(r).dot(&data.a_star.row(c));
            }
        }
        SymmetricEigen::new(m).eigenvalues.as_slice().to_vec()
    } else {
        let mut m = DMatrix::zeros(rows, rows);
        for r in 0..rows {
            for c in 0..rows {
                m[(r, c)] = data.a_star.row(r).dot(&data.a_star.row(c));
            }
        }
        SymmetricEigen::new(m).eigenvalues.as_slice().to_vec()
    };
    let max = ev.iter().copied().fold(f64::NEG_INFINITY, f64::max).max(0.0);
    ev.iter().filter(|&&e| e > RANK_EIGEN_TOL * max).count()
}

/// Cholesky of a 6 × 6 SPD matrix, or `RankDeficient` if it is (numerically) singular.
pub(crate) fn spd6(m: Matrix6<f64>, data: &DualArmData) -> Result<Llt6, ClosedChainError> {
    Llt6::new(m, SCHUR_PIVOT_TOL).ok_or_else(|| ClosedChainError::RankDeficient { rank: rank_of_a_star(data).min(5) })
}

/// The forward substitution of one arm: with `D_i = L Lᵀ` (`l`, column-major n × n, lower),
/// `w_k` = row k of `W = L⁻¹ J'ᵀ` (`jp`: J' column-major, 6 × n) and `y = L⁻¹ rhs`; writes
/// `P = Wᵀ W = J' D⁻¹ J'ᵀ` into `p` and returns `b = Wᵀ y = J' D⁻¹ rhs`. Inlined into a
/// fixed-size copy per arm size by [`arm_factors`].
#[inline(always)]
fn arm_factors_n(n: usize, l: &[f64], jp: &[f64], rhs: &[f64], w: &mut [Vec6], y: &mut [f64], p: &mut Matrix6<f64>) -> Vec6 {
    let (l, jp, rhs, w, y) = (&l[..n * n], &jp[..6 * n], &rhs[..n], &mut w[..n], &mut y[..n]);
    // Column c of the lower triangle of Σ w wᵀ from row `c & !1` (an even row, so that each
    // column is whole pairs of rows: 12 two-lane accumulators; the extra entries above the
    // diagonal are products of the same two numbers, so equal to their mirror images).
    let mut acc = [[0.0f64; 6]; 6];
    let mut b = Vec6::zeros();
    for j in 0..n {
        let mut wj = Vec6::from_column_slice(&jp[6 * j..6 * j + 6]);
        let mut yj = rhs[j];
        for k in 0..j {
            let ljk = l[k * n + j];
            wj -= w[k] * ljk;
            yj -= y[k] * ljk;
        }
        let inv = 1.0 / l[j * n + j];
        wj *= inv;
        yj *= inv;
        w[j] = wj;
        y[j] = yj;
        for c in 0..6 {
            let wc = wj[c];
            for r in (c & !1)..6 {
                acc[c][r] += wj[r] * wc;
            }
        }
        b += wj * yj;
    }
    for c in 0..6 {
        for r in c..6 {
            p[(r, c)] = acc[c][r];
            p[(c, r)] = acc[c][r];
        }
    }
    b
}

fn arm_factors_fixed<const N: usize>(l: &[f64], jp: &[f64], rhs: &[f64], w: &mut [Vec6], y: &mut [f64], p: &mut Matrix6<f64>) -> Vec6 {
    arm_factors_n(N, l, jp, rhs, w, y, p)
}

fn arm_factors(n: usize, l: &[f64], jp: &[f64], rhs: &[f64], w: &mut [Vec6], y: &mut [f64], p: &mut Matrix6<f64>) -> Vec6 {
    if (1..=SMALL).contains(&n) {
        by_size!(n, arm_factors_fixed(l, jp, rhs, w, y, p))
    } else {
        arm_factors_n(n, l, jp, rhs, w, y, p)
    }
}

/// `q̈ = L⁻ᵀ (y − W φ)` (backward substitution) into `out`, for the factors of [`arm_factors`].
#[inline(always)]
fn arm_solve_n(n: usize, l: &[f64], w: &[Vec6], y: &[f64], phi: &Vec6, out: &mut [f64]) {
    let (l, w, y, out) = (&l[..n * n], &w[..n], &y[..n], &mut out[..n]);
    for j in (0..n).rev() {
        let mut v = y[j] - w[j].dot(phi);
        for i in j + 1..n {
            v -= l[j * n + i] * out[i];
        }
        out[j] = v / l[j * n + j];
    }
}

fn arm_solve_fixed<const N: usize>(l: &[f64], w: &[Vec6], y: &[f64], phi: &Vec6, out: &mut [f64]) {
    arm_solve_n(N, l, w, y, phi, out)
}

fn arm_solve(n: usize, l: &[f64], w: &[Vec6], y: &[f64], phi: &Vec6, out: &mut [f64]) {
    if (1..=SMALL).contains(&n) {
        by_size!(n, arm_solve_fixed(l, w, y, phi, out))
    } else {
        arm_solve_n(n, l, w, y, phi, out)
    }
}

/// Closed-chain forward dynamics (docs/theory.md §3). Writes `data.qdd`, `data.eps` (ε), `data.y`
/// (object wrench `Y = Λ v̇_c + h_c`) and `data.f` (`f_i`, the wrench arm i's tool exerts on the
/// object at E_i, world coordinates: `f₁ = L₁⁻¹(c₁Y − ε)`, `f₂ = L₂⁻¹(c₂Y + ε)`).
/// Allocates nothing.
#[track_caller]
pub fn forward_dynamics(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64], tau: &[f64]) -> Result<(), ClosedChainError> {
    check_len("tau", model.dof(), tau.len());
    kinematic_terms(model, data, q, qd);
    solve_kkt(model, data, tau)
}

/// [`forward_dynamics`] when each arm's own terms (`compute_all_terms` at its part of the
/// state) are already in `data.arms` (e.g. copied from a controller's model of the same arms).
pub(crate) fn forward_dynamics_from_arm_terms(model: &DualArmModel, data: &mut DualArmData, qd: &[f64], tau: &[f64]) -> Result<(), ClosedChainError> {
    check_len("qd", model.dof(), qd.len());
    check_len("tau", model.dof(), tau.len());
    object_terms(model, data, qd);
    solve_kkt(model, data, tau)
}

/// [`forward_dynamics`] after [`kinematic_terms`] at the state.
///
/// With k arms the same steps run per arm and per constraint block j = 2…k (star basis:
/// `E₁ = −[1 … 1]`, `E_j = e_j ⊗ 1`): `Q_j = −c₁P₁ + c_jP_j`, the Schur complement's block
/// (j, l) is `P₁ + δ_jl P_j − X_jᵀ X_l` with `X_j = L_M⁻¹ Q_j`, and arm 1's share of ε is
/// `E₁ᵀ ε = −Σ_j ε_j`. Two arms factor the 6 × 6 Schur complement on the stack (`Llt6`), more
/// arms the 6(k − 1) square one in `data.schur` by the same right-looking kernel. One body
/// for every k, compiled with k fixed for two to four arms ([`by_arm_count`]).
pub(crate) fn solve_kkt(model: &DualArmModel, data: &mut DualArmData, tau: &[f64]) -> Result<(), ClosedChainError> {
    by_arm_count!(model.arm_count(), solve_kkt_fixed, solve_kkt_n(model, data, tau))
}

fn solve_kkt_fixed<const K: usize>(model: &DualArmModel, data: &mut DualArmData, tau: &[f64]) -> Result<(), ClosedChainError> {
    solve_kkt_n(K, model, data, tau)
}

/// The 6 × 6 block `pp − X_jᵀ X_l` of the Schur complement (`pp = P₁ + δ_jl P_j`), its lower
/// triangle only when `lower` (a diagonal block), else in full.
#[inline(always)]
fn schur_block(xj: &Matrix6<f64>, xl: &Matrix6<f64>, pp: &Matrix6<f64>, lower: bool) -> Matrix6<f64> {
    let mut s = Matrix6::zeros();
    for col in 0..6 {
        let xc = xl.column(col);
        for r in if lower { col } else { 0 }..6 {
            let xr = xj.column(r);
            let mut d = 0.0;
            for kk in 0..6 {
                d += xr[kk] * xc[kk];
            }
            s[(r, col)] = pp[(r, col)] - d;
        }
    }
    s
}

#[inline(always)]
fn solve_kkt_n(k: usize, model: &DualArmModel, data: &mut DualArmData, tau: &[f64]) -> Result<(), ClosedChainError> {
    // The per-arm slices cut to k once: with k a constant, the loops below index them
    // without bounds checks.
    let c = &model.c()[..k];
    let starts = &model.starts()[..=k];
    let tau = &tau[..starts[k]];
    // w̄ = h_c + Λ Σ c_iβ_i: r = τ − C − Gᵀ w̄.
    let wbar = data.h_c + data.lambda * shared_sum(c, &data.beta[..k]);
    // Per arm: P_i = J'_i D_i⁻¹ J'_iᵀ, b_i = J'_i D_i⁻¹ (τ_i − C_i), a_i = J'_i D_i⁻¹ r_i = b_i − c_i P_i w̄.
    {
        let (arms, u, jp, w_arm, y_arm) = (&mut data.arms[..k], &mut data.u[..k], &data.j_prime[..k], &mut data.w_arm[..k], &mut data.y_arm[..k]);
        let (p, a) = (&mut data.p[..k], &mut data.a[..k]);
        for i in 0..k {
            let arm = model.arm(i);
            let ad = &mut arms[i];
            factor_mass_matrix(arm, ad).map_err(|source| ClosedChainError::Arm { arm: i + 1, source })?;
            let ni = arm.dof();
            let rhs = &mut u[i];
            for ((r, &t), &c) in rhs.as_mut_slice()[..ni].iter_mut().zip(&tau[starts[i]..starts[i + 1]]).zip(ad.nle.as_slice()) {
                *r = t - c;
            }
            let bi = arm_factors(ni, ad.llt.as_slice(), jp[i].as_slice(), rhs.as_slice(), &mut w_arm[i], y_arm[i].as_mut_slice(), &mut p[i]);
            a[i] = bi - p[i] * wbar * c[i];
        }
    }
    let (p, a) = (&data.p[..k], &data.a[..k]);
    // M = Λ⁻¹ + Σ c_i² P_i; Q_j = A*_j D_d⁻¹ Gᵀ = −c₁P₁ + c_jP_j (each symmetric: the P_i
    // are exactly, so whole-matrix sums equal their lower triangles mirrored). Only M's
    // lower triangle is read (Llt6::new).
    let m = model.object().mass();
    let kc = data.lambda.fixed_view::<3, 3>(3, 3).into_owned();
    let kc_inv: Matrix3<f64> = kc.try_inverse().ok_or(ClosedChainError::NotSpd { what: "the object's rotational inertia in the world frame" })?;
    let mut mm = p[0] * (c[0] * c[0]);
    for i in 1..k {
        mm += p[i] * (c[i] * c[i]);
    }
    for kk in 0..3 {
        mm[(kk, kk)] += 1.0 / m;
    }
    for r in 0..3 {
        for s in 0..=r {
            mm[(3 + r, 3 + s)] += kc_inv[(r, s)];
        }
    }
    // SPD for any finite state (Λ⁻¹ is, the P_i are Gram matrices); only non-finite numbers fail.
    let m_ch = Llt6::new(mm, 0.0).ok_or(ClosedChainError::NotSpd { what: if k == 2 { "Λ⁻¹ + c₁² P₁ + c₂² P₂" } else { "Λ⁻¹ + Σ c_i² P_i" } })?;
    // Schur complement S = A* D*⁻¹ A*ᵀ = A* D_d⁻¹ A*ᵀ − Q M⁻¹ Qᵀ, block (j, l) = P₁ + δ_jl P_j
    // − X_jᵀ X_l with X_j = L_M⁻¹ Q_j: exactly symmetric, as the P_i (sums of w wᵀ) are; its
    // lower triangle only. Its right-hand side A* D*⁻¹ r + Ȧ* q̇ (into `schur_rhs`, ε untouched
    // until it is solved), block j: (a_j − a₁) − Q_j M⁻¹ G D_d⁻¹ r + (Ȧ* q̇)_j, with G D_d⁻¹ r = Σ c_i a_i. Q_j is
    // formed in X_j's place and half-solved there.
    let mg = m_ch.solve(&shared_sum(c, a));
    {
        let x_blocks = &mut data.x_blocks[..k - 1];
        let a_star_dot_qd = &data.a_star_dot_qd.as_slice()[..6 * (k - 1)];
        let rhs_out = &mut data.schur_rhs.as_mut_slice()[..6 * (k - 1)];
        for j in 0..k - 1 {
            let x = &mut x_blocks[j];
            *x = p[0] * (-c[0]) + p[j + 1] * c[j + 1];
            let rhs = (a[j + 1] - a[0]) - *x * mg + Vec6::from_column_slice(&a_star_dot_qd[6 * j..6 * j + 6]);
            rhs_out[6 * j..6 * j + 6].copy_from_slice(rhs.as_slice());
            m_ch.half_solve_matrix_mut(x);
        }
    }
    let x_blocks = &data.x_blocks[..k - 1];
    if k == 2 {
        let s_ch = spd6(schur_block(&x_blocks[0], &x_blocks[0], &(p[0] + p[1]), true), data)?;
        let eps = s_ch.solve(&Vec6::from_column_slice(&data.schur_rhs.as_slice()[..6]));
        data.eps.as_mut_slice()[..6].copy_from_slice(eps.as_slice());
    } else {
        let dim = 6 * (k - 1);
        let schur = &mut data.schur;
        for lb in 0..k - 1 {
            for jb in lb..k - 1 {
                let pp = if jb == lb { p[0] + p[jb + 1] } else { p[0] };
                let s = schur_block(&x_blocks[jb], &x_blocks[lb], &pp, jb == lb);
                schur.view_mut((6 * jb, 6 * lb), (6, 6)).copy_from(&s);
            }
        }
        let scale = (0..dim).map(|kk| schur[(kk, kk)]).fold(f64::NEG_INFINITY, f64::max);
        let ok = schur_cholesky(schur.as_mut_slice(), dim).is_ok() && (0..dim).all(|kk| schur[(kk, kk)] * schur[(kk, kk)] > SCHUR_PIVOT_TOL * scale);
        if !ok {
            return Err(ClosedChainError::RankDeficientRows { rank: rank_of_a_star(data).min(dim - 1), rows: dim });
        }
        let rhs = &mut data.schur_rhs.as_mut_slice()[..dim];
        schur_solve(schur.as_slice(), dim, rhs);
        data.eps.as_mut_slice()[..dim].copy_from_slice(rhs);
    }
    // q̈ = D*⁻¹ (r − A*ᵀ ε): with z = M⁻¹ G D_d⁻¹ (r − A*ᵀ ε),
    // q̈_i = D_i⁻¹ (τ_i − C_i − J'_iᵀ φ_i), φ_i = c_i w̄ + E_iᵀ ε + c_i z, where
    // E₁ᵀ ε = −Σ_j ε_j and E_jᵀ ε = ε_j.
    let eps = &data.eps.as_slice()[..6 * (k - 1)];
    let e1 = star_sum(eps, k);
    let mut gy = Vec6::zeros();
    for i in 0..k {
        let pe = if i == 0 { p[0] * e1 * -1.0 } else { p[i] * star_block(eps, i) * 1.0 };
        gy += (a[i] - pe) * c[i];
    }
    let z = m_ch.solve(&gy);
    let (arms, w_arm, y_arm) = (&data.arms[..k], &data.w_arm[..k], &data.y_arm[..k]);
    let qdd = &mut data.qdd.as_mut_slice()[..starts[k]];
    for i in 0..k {
        let phi = wbar * c[i] + star_share(eps, e1, i) + z * c[i];
        arm_solve(starts[i + 1] - starts[i], arms[i].llt.as_slice(), &w_arm[i], y_arm[i].as_slice(), &phi, &mut qdd[starts[i]..starts[i + 1]]);
    }
    if k > 2 {
        refine(k, model, data, &m_ch, &wbar, tau);
    }
    // Object acceleration through arm 1, Y, and the contact wrenches.
    let qdd = &data.qdd.as_slice()[..starts[k]];
    let mut acc = data.beta[0];
    for (col, &qk) in data.j_prime[0].as_slice().chunks_exact(6).zip(&qdd[..starts[1]]) {
        acc += Vec6::from_column_slice(col) * qk;
    }
    let y = data.lambda * acc + data.h_c;
    data.y = y;
    let eps = &data.eps.as_slice()[..6 * (k - 1)];
    let e1 = star_sum(eps, k);
    let (f, r) = (&mut data.f[..k], &data.r[..k]);
    for i in 0..k {
        // f_i = L_i⁻¹ w_i, L⁻¹ [f; n] = [f; n − r × f].
        let w = y * c[i] + star_share(eps, e1, i);
        f[i] = vec6(&lin(&w), &(ang(&w) - r[i].cross(&lin(&w))));
    }
    Ok(())
}

/// ε's block of arm j ≥ 1 (0-based) in the star basis, `ε_j`.
#[inline(always)]
fn star_block(eps: &[f64], j: usize) -> Vec6 {
    Vec6::from_column_slice(&eps[6 * (j - 1)..6 * j])
}

/// `Σ_j ε_j` over the k − 1 blocks of ε (arm 1's share is its negative).
#[inline(always)]
fn star_sum(eps: &[f64], k: usize) -> Vec6 {
    let mut e1 = star_block(eps, 1);
    for j in 2..k {
        e1 += star_block(eps, j);
    }
    e1
}

/// Arm i's share `E_iᵀ ε` of the internal wrench: `−Σ_j ε_j` for arm 1 (`e1` = [`star_sum`]),
/// `ε_i` for the others.
#[inline(always)]
fn star_share(eps: &[f64], e1: Vec6, i: usize) -> Vec6 {
    if i == 0 {
        e1 * -1.0
    } else {
        star_block(eps, i) * 1.0
    }
}

/// One step of iterative refinement of the KKT solve for more than two arms: the residual
/// of both rows in f64 at the solution in `data` (per arm
/// `ρ_i = τ_i − C_i − D_i q̈_i − J'_iᵀ (c_i (w̄ + Λ G q̈) + E_iᵀ ε)`, per block
/// `ρ_j = −(β_j − β₁) − (J'_j q̈_j − J'₁ q̈₁)`), solved through the same factors (`L_i`,
/// `W_i`, `P_i`, M's and the Schur complement's), and the correction added to q̈ and ε.
/// The k − 1 Schur blocks couple through one shared `P₁`, so the first solve loses more
/// digits than the two-arm 6 × 6 one; the step recovers them. Allocates nothing (the
/// per-arm `u_i`, `a_i`, `data.rhs` and `schur_rhs` are the scratch).
fn refine(k: usize, model: &DualArmModel, data: &mut DualArmData, m_ch: &Llt6, wbar: &Vec6, tau: &[f64]) {
    let c = &model.c()[..k];
    let starts = &model.starts()[..=k];
    let dim = 6 * (k - 1);
    let qdd = &data.qdd.as_slice()[..starts[k]];
    let eps = &data.eps.as_slice()[..dim];
    let e1 = star_sum(eps, k);
    // G q̈ and each arm's J'_i q̈_i.
    let (jp, beta) = (&data.j_prime[..k], &data.beta[..k]);
    let jq = |i: usize| {
        let mut v = Vec6::zeros();
        for (col, &x) in jp[i].as_slice().chunks_exact(6).zip(&qdd[starts[i]..starts[i + 1]]) {
            v += Vec6::from_column_slice(col) * x;
        }
        v
    };
    let mut gq = Vec6::zeros();
    for i in 0..k {
        gq += jq(i) * c[i];
    }
    let shared = wbar + data.lambda * gq;
    // −ρ_j (in the place of Ȧ* q̇ in the Schur right-hand side) into schur_rhs.
    let jq1 = jq(0);
    {
        let out = &mut data.schur_rhs.as_mut_slice()[..dim];
        for j in 1..k {
            let v = (beta[j] - beta[0]) + (jq(j) - jq1);
            out[6 * (j - 1)..6 * j].copy_from_slice(v.as_slice());
        }
    }
    // ρ_i into u_i, then L_i⁻¹ ρ_i in place and a'_i = W_iᵀ L_i⁻¹ ρ_i.
    for i in 0..k {
        let ad = &data.arms[i];
        let ni = starts[i + 1] - starts[i];
        let (d, nle, qi, ti) = (ad.mass.as_slice(), ad.nle.as_slice(), &qdd[starts[i]..starts[i + 1]], &tau[starts[i]..starts[i + 1]]);
        let phi = shared * c[i] + star_share(eps, e1, i);
        let u = &mut data.u[i].as_mut_slice()[..ni];
        for (row, ((uk, &tk), &ck)) in u.iter_mut().zip(ti).zip(nle).enumerate() {
            // D_i is symmetric: row `row` is column `row`.
            let dq: f64 = d[row * ni..(row + 1) * ni].iter().zip(qi).map(|(x, y)| x * y).sum();
            *uk = tk - ck - dq - Vec6::from_column_slice(&jp[i].as_slice()[6 * row..6 * row + 6]).dot(&phi);
        }
        let l = ad.llt.as_slice();
        let w = &data.w_arm[i][..ni];
        let mut b = Vec6::zeros();
        for j in 0..ni {
            let mut v = u[j];
            for kk in 0..j {
                v -= u[kk] * l[kk * ni + j];
            }
            v /= l[j * ni + j];
            u[j] = v;
            b += w[j] * v;
        }
        data.a[i] = b;
    }
    // δε = S⁻¹ [(a'_j − a'₁) − Q_j M⁻¹ Σ c_i a'_i − ρ_j].
    let (p, a) = (&data.p[..k], &data.a[..k]);
    let mg = m_ch.solve(&shared_sum(c, a));
    let rhs = &mut data.schur_rhs.as_mut_slice()[..dim];
    for j in 1..k {
        let q = p[0] * (-c[0]) + p[j] * c[j];
        let v = (a[j] - a[0]) - q * mg + Vec6::from_column_slice(&rhs[6 * (j - 1)..6 * j]);
        rhs[6 * (j - 1)..6 * j].copy_from_slice(v.as_slice());
    }
    schur_solve(data.schur.as_slice(), dim, rhs);
    let de = &data.schur_rhs.as_slice()[..dim];
    let de1 = star_sum(de, k);
    let mut gy = Vec6::zeros();
    for i in 0..k {
        let pe = if i == 0 { p[0] * de1 * -1.0 } else { p[i] * star_block(de, i) };
        gy += (a[i] - pe) * c[i];
    }
    let z = m_ch.solve(&gy);
    // δq̈_i = L_i⁻ᵀ (L_i⁻¹ ρ_i − W_i φ_i), φ_i = E_iᵀ δε + c_i z, into data.rhs; then the sums.
    let dq = &mut data.rhs.as_mut_slice()[..starts[k]];
    for i in 0..k {
        let phi = star_share(de, de1, i) + z * c[i];
        let ni = starts[i + 1] - starts[i];
        arm_solve(ni, data.arms[i].llt.as_slice(), &data.w_arm[i], &data.u[i].as_slice()[..ni], &phi, &mut dq[starts[i]..starts[i + 1]]);
    }
    for (x, d) in data.qdd.as_mut_slice()[..starts[k]].iter_mut().zip(dq.iter()) {
        *x += d;
    }
    for (x, d) in data.eps.as_mut_slice()[..dim].iter_mut().zip(de) {
        *x += d;
    }
}

/// [`dyn_cholesky`] of the Schur complement, by the fixed-size kernel (the same operations in
/// the same order, with fixed trip counts) for three and four arms (12 and 18 rows).
fn schur_cholesky(a: &mut [f64], n: usize) -> Result<(), usize> {
    match n {
        12 => small_cholesky::<12>(a),
        18 => small_cholesky::<18>(a),
        _ => dyn_cholesky(a, n),
    }
}

/// [`dyn_llt_solve`] with the factor of [`schur_cholesky`], fixed-size for 12 and 18 rows.
fn schur_solve(l: &[f64], n: usize, x: &mut [f64]) {
    match n {
        12 => small_llt_solve::<12>(l, &mut x[..12]),
        18 => small_llt_solve::<18>(l, &mut x[..18]),
        _ => dyn_llt_solve(l, n, x),
    }
}

/// In-place lower Cholesky of the column-major n × n `a` (lower triangle read and
/// overwritten), right-looking as `linalg::llt::small_cholesky` (the same operations in the
/// same order at any size). `Err(j)` at the first pivot that is not positive.
pub(crate) fn dyn_cholesky(a: &mut [f64], n: usize) -> Result<(), usize> {
    let a = &mut a[..n * n];
    for j in 0..n {
        let d = a[j * n + j];
        if !(d > 0.0) {
            return Err(j);
        }
        let ljj = d.sqrt();
        a[j * n + j] = ljj;
        let inv = 1.0 / ljj;
        for i in j + 1..n {
            a[j * n + i] *= inv;
        }
        for c in j + 1..n {
            let lcj = a[j * n + c];
            for i in c..n {
                a[c * n + i] -= a[j * n + i] * lcj;
            }
        }
    }
    Ok(())
}

/// `L Lᵀ x = b` in place for the factor of [`dyn_cholesky`].
pub(crate) fn dyn_llt_solve(l: &[f64], n: usize, x: &mut [f64]) {
    let (l, x) = (&l[..n * n], &mut x[..n]);
    for j in 0..n {
        let v = x[j] / l[j * n + j];
        x[j] = v;
        for i in j + 1..n {
            x[i] -= l[j * n + i] * v;
        }
    }
    for j in (0..n).rev() {
        let mut v = x[j];
        for i in j + 1..n {
            v -= l[j * n + i] * x[i];
        }
        x[j] = v / l[j * n + j];
    }
}
