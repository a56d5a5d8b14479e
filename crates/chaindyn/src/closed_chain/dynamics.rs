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

use super::model::{DualArmData, DualArmModel};
use super::terms::{kinematic_terms, object_terms, shared_sum};
use crate::algorithms::check_len;
use crate::algorithms::dynamics::factor_mass_matrix;
use crate::closed_chain::ClosedChainError;
use crate::linalg::llt::Llt6;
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
/// `w_k` = row k of `W = L⁻¹ J'ᵀ` (`jp`: J' column-major, 6 × n) and `y = L⁻¹ rhs`; returns
/// `P = Wᵀ W = J' D⁻¹ J'ᵀ` and `b = Wᵀ y = J' D⁻¹ rhs`. Inlined into a fixed-size copy per
/// arm size by [`arm_factors`].
#[inline(always)]
fn arm_factors_n(n: usize, l: &[f64], jp: &[f64], rhs: &[f64], w: &mut [Vec6], y: &mut [f64]) -> (Matrix6<f64>, Vec6) {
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
    let mut p = Matrix6::zeros();
    for c in 0..6 {
        for r in c..6 {
            p[(r, c)] = acc[c][r];
            p[(c, r)] = acc[c][r];
        }
    }
    (p, b)
}

fn arm_factors_fixed<const N: usize>(l: &[f64], jp: &[f64], rhs: &[f64], w: &mut [Vec6], y: &mut [f64]) -> (Matrix6<f64>, Vec6) {
    arm_factors_n(N, l, jp, rhs, w, y)
}

fn arm_factors(n: usize, l: &[f64], jp: &[f64], rhs: &[f64], w: &mut [Vec6], y: &mut [f64]) -> (Matrix6<f64>, Vec6) {
    if (1..=SMALL).contains(&n) {
        by_size!(n, arm_factors_fixed(l, jp, rhs, w, y))
    } else {
        arm_factors_n(n, l, jp, rhs, w, y)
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
/// arms the 6(k − 1) square one in `data.schur` by the same right-looking kernel.
pub(crate) fn solve_kkt(model: &DualArmModel, data: &mut DualArmData, tau: &[f64]) -> Result<(), ClosedChainError> {
    let c = model.c();
    let k = model.arm_count();
    // w̄ = h_c + Λ Σ c_iβ_i: r = τ − C − Gᵀ w̄.
    let wbar = data.h_c + data.lambda * shared_sum(c, &data.beta);
    // Per arm: P_i = J'_i D_i⁻¹ J'_iᵀ, b_i = J'_i D_i⁻¹ (τ_i − C_i), a_i = J'_i D_i⁻¹ r_i = b_i − c_i P_i w̄.
    for i in 0..k {
        let range = model.range(i);
        let arm = model.arm(i);
        let ad = &mut data.arms[i];
        factor_mass_matrix(arm, ad).map_err(|source| ClosedChainError::Arm { arm: i + 1, source })?;
        let ni = arm.dof();
        let rhs = &mut data.u[i];
        for ((r, &t), &c) in rhs.as_mut_slice()[..ni].iter_mut().zip(&tau[range]).zip(ad.nle.as_slice()) {
            *r = t - c;
        }
        let (pi, bi) = arm_factors(ni, ad.llt.as_slice(), data.j_prime[i].as_slice(), rhs.as_slice(), &mut data.w_arm[i], data.y_arm[i].as_mut_slice());
        data.p[i] = pi;
        data.a[i] = bi - pi * wbar * c[i];
    }
    let (p, a) = (&data.p, &data.a);
    // M = Λ⁻¹ + Σ c_i² P_i; Q_j = A*_j D_d⁻¹ Gᵀ = −c₁P₁ + c_jP_j (each symmetric).
    let m = model.object().mass();
    let kc = data.lambda.fixed_view::<3, 3>(3, 3).into_owned();
    let kc_inv: Matrix3<f64> = kc.try_inverse().ok_or(ClosedChainError::NotSpd { what: "the object's rotational inertia in the world frame" })?;
    // Lower triangles only where only they are read (Llt6::new); Q_j in full (the right-hand
    // sides of the forward substitution), mirrored from their exact lower triangles.
    let mut mm = Matrix6::zeros();
    for col in 0..6 {
        for r in col..6 {
            let mut v = p[0][(r, col)] * (c[0] * c[0]);
            for i in 1..k {
                v += p[i][(r, col)] * (c[i] * c[i]);
            }
            mm[(r, col)] = v;
        }
    }
    for j in 1..k {
        let qm = &mut data.q_blocks[j - 1];
        for col in 0..6 {
            for r in col..6 {
                let q = p[0][(r, col)] * (-c[0]) + p[j][(r, col)] * c[j];
                qm[(r, col)] = q;
                qm[(col, r)] = q;
            }
        }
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
    // lower triangle only.
    for j in 0..k - 1 {
        data.x_blocks[j] = m_ch.half_solve_matrix(&data.q_blocks[j]);
    }
    // A* D*⁻¹ r + Ȧ* q̇, with block j of A* D_d⁻¹ r = a_j − a₁ and G D_d⁻¹ r = Σ c_i a_i.
    let g_dd_r = shared_sum(c, a);
    let mg = m_ch.solve(&g_dd_r);
    let schur_entry = |x: &[Matrix6<f64>], j: usize, l: usize, r: usize, col: usize| {
        let (xr, xc) = (x[j].column(r), x[l].column(col));
        let mut d = 0.0;
        for kk in 0..6 {
            d += xr[kk] * xc[kk];
        }
        let pp = if j == l { p[0][(r, col)] + p[j + 1][(r, col)] } else { p[0][(r, col)] };
        pp - d
    };
    let rhs_block = |j: usize| (a[j + 1] - a[0]) - data.q_blocks[j] * mg + Vec6::from_column_slice(&data.a_star_dot_qd.as_slice()[6 * j..6 * j + 6]);
    if k == 2 {
        let mut s = Matrix6::zeros();
        for col in 0..6 {
            for r in col..6 {
                s[(r, col)] = schur_entry(&data.x_blocks, 0, 0, r, col);
            }
        }
        let s_ch = spd6(s, data)?;
        let eps = s_ch.solve(&rhs_block(0));
        data.eps.copy_from_slice(eps.as_slice());
    } else {
        let dim = 6 * (k - 1);
        for lb in 0..k - 1 {
            for col in 0..6 {
                for jb in lb..k - 1 {
                    for r in if jb == lb { col } else { 0 }..6 {
                        data.schur[(6 * jb + r, 6 * lb + col)] = schur_entry(&data.x_blocks, jb, lb, r, col);
                    }
                }
            }
        }
        for j in 0..k - 1 {
            let v = rhs_block(j);
            data.schur_rhs.as_mut_slice()[6 * j..6 * j + 6].copy_from_slice(v.as_slice());
        }
        let scale = (0..dim).map(|kk| data.schur[(kk, kk)]).fold(f64::NEG_INFINITY, f64::max);
        let ok = dyn_cholesky(data.schur.as_mut_slice(), dim).is_ok() && (0..dim).all(|kk| data.schur[(kk, kk)] * data.schur[(kk, kk)] > SCHUR_PIVOT_TOL * scale);
        if !ok {
            return Err(ClosedChainError::RankDeficientRows { rank: rank_of_a_star(data).min(dim - 1), rows: dim });
        }
        dyn_llt_solve(data.schur.as_slice(), dim, data.schur_rhs.as_mut_slice());
        data.eps.copy_from(&data.schur_rhs);
    }
    // q̈ = D*⁻¹ (r − A*ᵀ ε): with z = M⁻¹ G D_d⁻¹ (r − A*ᵀ ε),
    // q̈_i = D_i⁻¹ (τ_i − C_i − J'_iᵀ φ_i), φ_i = c_i w̄ + E_iᵀ ε + c_i z, where
    // E₁ᵀ ε = −Σ_j ε_j and E_jᵀ ε = ε_j.
    let eps_of = |eps: &[f64], i: usize| -> Vec6 {
        if i == 0 {
            let mut sum = Vec6::from_column_slice(&eps[..6]);
            for b in eps[6..].chunks_exact(6) {
                sum += Vec6::from_column_slice(b);
            }
            sum * -1.0
        } else {
            Vec6::from_column_slice(&eps[6 * (i - 1)..6 * i]) * 1.0
        }
    };
    let eps = data.eps.as_slice();
    let e1 = {
        let mut sum = Vec6::from_column_slice(&eps[..6]);
        for b in eps[6..].chunks_exact(6) {
            sum += Vec6::from_column_slice(b);
        }
        sum
    };
    let gy = (0..k).fold(Vec6::zeros(), |acc, i| {
        let pe = if i == 0 { p[0] * e1 * -1.0 } else { p[i] * Vec6::from_column_slice(&eps[6 * (i - 1)..6 * i]) * 1.0 };
        acc + (a[i] - pe) * c[i]
    });
    let z = m_ch.solve(&gy);
    for i in 0..k {
        let range = model.range(i);
        let phi = wbar * c[i] + eps_of(eps, i) + z * c[i];
        arm_solve(range.len(), data.arms[i].llt.as_slice(), &data.w_arm[i], data.y_arm[i].as_slice(), &phi, &mut data.qdd.as_mut_slice()[range]);
    }
    // Object acceleration through arm 1, Y, and the contact wrenches.
    let mut acc = data.beta[0];
    for (kk, col) in data.j_prime[0].as_slice().chunks_exact(6).enumerate() {
        acc += Vec6::from_column_slice(col) * data.qdd[kk];
    }
    let y = data.lambda * acc + data.h_c;
    data.y = y;
    for i in 0..k {
        // f_i = L_i⁻¹ w_i, L⁻¹ [f; n] = [f; n − r × f].
        let w = y * c[i] + eps_of(data.eps.as_slice(), i);
        data.f[i] = vec6(&lin(&w), &(ang(&w) - data.r[i].cross(&lin(&w))));
    }
    Ok(())
}

/// In-place lower Cholesky of the column-major n × n `a` (lower triangle read and
/// overwritten), right-looking as `linalg::llt::small_cholesky` (the same operations in the
/// same order at any size). `Err(j)` at the first pivot that is not positive.
pub(crate) fn dyn_cholesky(a: &mut [f64], n: usize) -> Result<(), usize> {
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
