//! Analytic derivatives of the closed chain's constrained forward dynamics (docs/derivatives.md
//! §7): `∂q̈/∂(q, q̇, τ)`, and the same for the internal wrench ε, the object wrench Y and the
//! grasp wrenches `f_i`, in full joint coordinates `q ∈ ℝ^N12` (the object eliminated, its pose
//! taken from arm 1).
//!
//! The KKT system `K [q̈; ε] = [τ − C − H_A* − H_B* q̇; −Ȧ* q̇]` holds as an identity in
//! `x = (q, q̇, τ)`, so `[∂q̈; ∂ε] = −K⁻¹ [∂R₁/∂x; ∂R₂/∂x]` with the residuals' partial
//! derivatives at the solution: per arm, RNEA's derivatives at `q̈_i` plus the derivative of
//! `J'_iᵀ φ_i` at a fixed wrench (φ_i the tool's wrench about the centre of mass), plus the
//! object's through `Y`; and for the constraint, the object's acceleration as each arm carries
//! it. `K⁻¹ = [[Ψ, Ξᵀ], [Ξ, −S⁻¹]]` (`Ψ = ∂q̈/∂τ`, `Ξ = ∂ε/∂τ`, `S = A* D*⁻¹ A*ᵀ`) comes from
//! the factors the forward dynamics made (each arm's Cholesky, `W_i`, 6 × 6 blocks), one
//! column of τ at a time; the rest is products. Allocates nothing.

use super::derivative_data::ChainDerivatives;
use super::dynamics::{forward_dynamics, spd6};
use super::model::{DualArmData, DualArmModel};
use crate::algorithms::derivatives::rnea_derivatives_after_terms;
use crate::algorithms::frame_derivatives::point_derivatives_after_motion;
use crate::closed_chain::ClosedChainError;
use crate::linalg::llt::{upper_col, Llt6};
use crate::linalg::{by_size, SMALL};
use crate::spatial::{ang, cross_force, lin, vec6, Vec6};
use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3};

/// The 6 × 6 factors of the forward dynamics' Woodbury/Schur solve.
struct Factors {
    p: [Matrix6<f64>; 2],
    q: Matrix6<f64>,
    m: Llt6,
    s: Llt6,
}

/// Derivatives of [`forward_dynamics`] at `(q, q̇, τ)` into `data.derivatives`
/// ([`ChainDerivatives`]: `∂q̈`, `∂ε`, `∂Y`, `∂f_i` with respect to `q`, `q̇`, `τ`; row = output
/// entry, column = input entry). First runs [`forward_dynamics`] (so `data.qdd`, `data.eps`,
/// `data.y`, `data.f` are its results, the same bits), with the same errors and the same
/// length checks. The derivatives are those of the function `forward_dynamics` computes, in
/// full joint coordinates; along directions tangent to the constraint manifold
/// (`A* δq = 0`) they do not depend on how the object is eliminated (docs/derivatives.md §7).
/// Leaves each arm's RNEA derivatives at its `q̈_i` in `data.arms[i]`. Allocates nothing.
/// Two arms for now: a chain of k ≠ 2 arms is [`ClosedChainError::NeedsTwoArms`].
#[track_caller]
pub fn forward_dynamics_derivatives<'d>(
    model: &DualArmModel,
    data: &'d mut DualArmData,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<&'d ChainDerivatives, ClosedChainError> {
    model.require_two_arms("forward_dynamics_derivatives")?;
    forward_dynamics(model, data, q, qd, tau)?;
    let f = factors(model, data)?;
    let mut d = std::mem::take(&mut data.derivatives);
    partials(model, data, qd, &mut d);
    tau_columns(model, data, &f, &mut d);
    combine(model, data, &f, &mut d);
    data.derivatives = d;
    Ok(&data.derivatives)
}

/// Only the partial derivatives of the KKT residuals at the solution (fixed `(q̈, ε)`; `r1_*`,
/// `r2_*`, `y_*` and the arms' object points in `data.derivatives`, each arm's RNEA derivatives
/// at its `q̈_i` in `data.arms[i]`), after [`forward_dynamics`] at `(q, q̇, τ)`: what
/// [`forward_dynamics_derivatives`] computes before it solves with K. The decoupled
/// controller's torque derivatives use them as those of the closed chain's inverse dynamics
/// (docs/derivatives.md §11). Two arms. Allocates nothing.
pub(crate) fn kkt_partials(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64], tau: &[f64]) -> Result<(), ClosedChainError> {
    model.require_two_arms("the closed chain's inverse-dynamics derivatives")?;
    forward_dynamics(model, data, q, qd, tau)?;
    let mut d = std::mem::take(&mut data.derivatives);
    partials(model, data, qd, &mut d);
    data.derivatives = d;
    Ok(())
}

/// `P_i = W_iᵀ W_i`, `Q = −c₁P₁ + c₂P₂`, `M = Λ⁻¹ + Σ c_i² P_i` and `S = Σ P_i − Q M⁻¹ Q`
/// from the rows of `W_i` that [`forward_dynamics`] left.
fn factors(model: &DualArmModel, data: &DualArmData) -> Result<Factors, ClosedChainError> {
    let c = model.c();
    let sign = [-1.0, 1.0];
    let mut p = [Matrix6::zeros(); 2];
    for (i, pi) in p.iter_mut().enumerate() {
        for w in &data.w_arm[i][..model.arm(i).dof()] {
            *pi += w * w.transpose();
        }
    }
    let mut mm = Matrix6::zeros();
    let mut q = Matrix6::zeros();
    for i in 0..2 {
        mm += p[i] * (c[i] * c[i]);
        q += p[i] * (sign[i] * c[i]);
    }
    let kc = data.lambda.fixed_view::<3, 3>(3, 3).into_owned();
    let kc_inv: Matrix3<f64> = kc.try_inverse().ok_or(ClosedChainError::NotSpd { what: "the object's rotational inertia in the world frame" })?;
    for k in 0..3 {
        mm[(k, k)] += 1.0 / model.object().mass();
    }
    let mut rot = mm.fixed_view_mut::<3, 3>(3, 3);
    rot += kc_inv;
    let m = Llt6::new(mm, 0.0).ok_or(ClosedChainError::NotSpd { what: "Λ⁻¹ + c₁² P₁ + c₂² P₂" })?;
    let x = m.half_solve_matrix(&q);
    let s = spd6(p[0] + p[1] - x.transpose() * x, data)?;
    Ok(Factors { p, q, m, s })
}

/// The wrench `φ_i = L_i f_i` (about the centre of mass) from `f_i` at the tool.
fn about_com(f: &Vec6, r: &Vector3<f64>) -> Vec6 {
    vec6(&lin(f), &(ang(f) + r.cross(&lin(f))))
}

/// `δK x` for `δK = S(σ) K − K S(σ)` (K turned by σ).
fn turned(k: &Matrix3<f64>, sigma: &Vector3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
    sigma.cross(&(k * x)) - k * sigma.cross(x)
}

/// The partial derivatives at fixed `(q̈, ε)`: of Y (`y_dq`, `y_dqd`), of the first KKT row
/// `R₁ = D* q̈ + C + H_A* + H_B* q̇ + A*ᵀ ε − τ` (`r1_dq`, `r1_dqd`) and of the constraint row
/// `R₂ = A* q̈ + Ȧ* q̇` (`r2_dq`, `r2_dqd`).
fn partials(model: &DualArmModel, data: &mut DualArmData, qd: &[f64], d: &mut ChainDerivatives) {
    let c = model.c();
    let sign = [-1.0, 1.0];
    let a_base = vec6(&-*model.gravity(), &Vector3::zeros());
    // Each arm: RNEA derivatives at q̈_i, and the derivatives of the object's centre of mass
    // as arm i carries it (p_c = p_Ei − r_i, fixed on the tool).
    for i in 0..2 {
        let range = model.range(i);
        let (arm, ad) = (model.arm(i), &mut data.arms[i]);
        rnea_derivatives_after_terms(arm, ad, &qd[range.clone()], &data.qdd.as_slice()[range]);
        let p = ad.tool_pose.translation - data.r[i];
        point_derivatives_after_motion(arm, ad, &p, &a_base, &mut d.points[i]);
    }
    let lambda = data.lambda;
    let kc = lambda.fixed_view::<3, 3>(3, 3).into_owned();
    let mut omega = Vector3::zeros();
    let mut acc = Vec6::zeros();
    for i in 0..2 {
        omega += ang(&d.points[i].velocity) * c[i];
        acc += d.points[i].acceleration * c[i];
    }
    let k_omega = kc * omega;
    // Y = Λ (Σ c_i a_i) + h_c, h_c = [−m g; ω_c × K_c ω_c]; K_c turns with arm 1's tool.
    let gyro = |dw: &Vector3<f64>| dw.cross(&k_omega) + omega.cross(&(kc * dw));
    for i in 0..2 {
        let range = model.range(i);
        let pt = &d.points[i];
        for j in 0..range.len() {
            let g = range.start + j;
            let dw = ang(&pt.dvel_dq.fixed_view::<6, 1>(0, j).into_owned()) * c[i];
            let mut dy = lambda * pt.dacc_dq.fixed_view::<6, 1>(0, j) * c[i] + vec6(&Vector3::zeros(), &gyro(&dw));
            if i == 0 {
                let sigma = ang(&pt.jacobian.fixed_view::<6, 1>(0, j).into_owned());
                let turn = turned(&kc, &sigma, &ang(&acc)) + omega.cross(&turned(&kc, &sigma, &omega));
                dy += vec6(&Vector3::zeros(), &turn);
            }
            d.y_dq.set_column(g, &dy);
            let dw = ang(&pt.jacobian.fixed_view::<6, 1>(0, j).into_owned()) * c[i];
            let dy = lambda * pt.dacc_dqd.fixed_view::<6, 1>(0, j) * c[i] + vec6(&Vector3::zeros(), &gyro(&dw));
            d.y_dqd.set_column(g, &dy);
            d.r2_dq.set_column(g, &(pt.dacc_dq.fixed_view::<6, 1>(0, j) * sign[i]));
            d.r2_dqd.set_column(g, &(pt.dacc_dqd.fixed_view::<6, 1>(0, j) * sign[i]));
        }
    }
    // R₁'s rows of arm i: c_i J'_iᵀ ∂Y, then in arm i's own columns RNEA's derivatives and
    // ∂(J'_iᵀ φ)/∂q_i at fixed φ = φ_i.
    for i in 0..2 {
        let range = model.range(i);
        let ni = range.len();
        let jp = &d.points[i].jacobian;
        for (rows, dy) in [(&mut d.r1_dq, &d.y_dq), (&mut d.r1_dqd, &d.y_dqd)] {
            let n = rows.nrows();
            for (oc, yc) in rows.as_mut_slice().chunks_exact_mut(n).zip(dy.as_slice().chunks_exact(6)) {
                for (o, jc) in oc[range.clone()].iter_mut().zip(jp.as_slice().chunks_exact(6)) {
                    *o = c[i] * jc.iter().zip(yc).fold(0.0, |s, (x, y)| s + x * y);
                }
            }
        }
        let ad = &data.arms[i];
        let phi = about_com(&data.f[i], &data.r[i]);
        let pc = d.points[i].position;
        let phi_o = vec6(&lin(&phi), &(ang(&phi) + pc.cross(&lin(&phi))));
        for j in 0..ni {
            let sj = ad.s[j];
            let chi = cross_force(&sj, &phi_o);
            let mu = Vector3::new(jp[(0, j)], jp[(1, j)], jp[(2, j)]).cross(&lin(&phi));
            let g = range.start + j;
            for k in 0..ni {
                let sk = &ad.s[k];
                let mut v = ang(sk).dot(&mu);
                if k > j {
                    v -= sk.dot(&chi);
                }
                d.r1_dq[(range.start + k, g)] += ad.dtau_dq[(k, j)] + v;
                d.r1_dqd[(range.start + k, g)] += ad.dtau_dqd[(k, j)];
            }
        }
    }
}

/// `Ψ = ∂q̈/∂τ` and `Ξ = ∂ε/∂τ`: the KKT solution for each unit τ, by the factors.
fn tau_columns(model: &DualArmModel, data: &DualArmData, f: &Factors, d: &mut ChainDerivatives) {
    let c = model.c();
    let sign = [-1.0, 1.0];
    for g in 0..model.dof() {
        // y_i = L_i⁻¹ r_i and a_i = W_iᵀ y_i for r = e_g.
        let mut a = [Vec6::zeros(); 2];
        for i in 0..2 {
            let range = model.range(i);
            let n = range.len();
            let (l, w, y) = arm_solve_parts(data, d, i, n);
            if range.contains(&g) {
                a[i] = unit_forward(l, w, y, g - range.start);
            } else {
                y.fill(0.0);
            }
        }
        let g_r = a[0] * c[0] + a[1] * c[1];
        let a_r = a[1] - a[0] - f.q * f.m.solve(&g_r);
        let eps = f.s.solve(&a_r);
        let gy = (0..2).fold(Vec6::zeros(), |acc, i| acc + (a[i] - f.p[i] * eps * sign[i]) * c[i]);
        let z = f.m.solve(&gy);
        d.deps_dtau.set_column(g, &eps);
        for i in 0..2 {
            let range = model.range(i);
            let n = range.len();
            let phi = eps * sign[i] + z * c[i];
            let (l, w, y) = arm_solve_parts(data, d, i, n);
            backward(l, w, y, &phi);
            let n_all = d.dqdd_dtau.nrows();
            d.dqdd_dtau.as_mut_slice()[g * n_all..][range].copy_from_slice(d.arm_vec[i].as_slice());
        }
    }
}

/// Arm i's Cholesky factor (column-major, `n × n`), its rows of `W_i` and the work vector,
/// as slices of exactly the sizes the solves use (so that their loops need no bounds checks).
#[inline(always)]
fn arm_solve_parts<'a>(data: &'a DualArmData, d: &'a mut ChainDerivatives, i: usize, n: usize) -> (&'a [f64], &'a [Vec6], &'a mut [f64]) {
    (&data.arms[i].llt.as_slice()[..n * n], &data.w_arm[i][..n], &mut d.arm_vec[i].as_mut_slice()[..n])
}

/// `y ← L⁻¹ e_j0` and `W y` for one arm's factor `l` (n × n, column-major) and rows `w` of
/// `W`: by the fixed-size kernel for the usual arm sizes (unrolled, no bounds checks), else
/// column by column. Both start at row `j0` (above it `y` is zero) and subtract the same
/// terms in the same order as a row-by-row substitution.
#[inline(always)]
fn unit_forward(l: &[f64], w: &[Vec6], y: &mut [f64], j0: usize) -> Vec6 {
    let n = y.len();
    if (1..=SMALL).contains(&n) {
        return by_size!(n, unit_forward_n(l, w, y, j0));
    }
    y.fill(0.0);
    y[j0] = 1.0;
    for (k, lc) in l.chunks_exact(n).enumerate().skip(j0) {
        let (head, tail) = y.split_at_mut(k + 1);
        let yk = head[k] / lc[k];
        head[k] = yk;
        for (t, &x) in tail.iter_mut().zip(&lc[k + 1..]) {
            *t -= x * yk;
        }
    }
    w[j0..].iter().zip(&y[j0..]).fold(Vec6::zeros(), |a, (wj, &yj)| a + wj * yj)
}

/// [`unit_forward`] for `N` joints.
#[inline(always)]
fn unit_forward_n<const N: usize>(l: &[f64], w: &[Vec6], y: &mut [f64], j0: usize) -> Vec6 {
    let mut col = [0.0; N];
    col[j0] = 1.0;
    for (j, lc) in l[..N * N].chunks_exact(N).enumerate().skip(j0) {
        let lc: &[f64; N] = lc.try_into().expect("chunks of N"); // invariant: chunks_exact(N)
        let v = col[j] / lc[j];
        col[j] = v;
        for i in j + 1..N {
            col[i] -= lc[i] * v;
        }
    }
    y[..N].copy_from_slice(&col);
    w[j0..N].iter().zip(&col[j0..]).fold(Vec6::zeros(), |a, (wj, &yj)| a + wj * yj)
}

/// `y ← L⁻ᵀ (y − W φ)` for one arm (fixed-size kernel as in [`unit_forward`]).
#[inline(always)]
fn backward(l: &[f64], w: &[Vec6], y: &mut [f64], phi: &Vec6) {
    let n = y.len();
    if (1..=SMALL).contains(&n) {
        return by_size!(n, backward_n(l, w, y, phi));
    }
    // Column j of L (contiguous) against the rows below j.
    for ((j, lc), wj) in l.chunks_exact(n).enumerate().zip(w).rev() {
        let (head, tail) = y.split_at_mut(j + 1);
        let v = tail.iter().zip(&lc[j + 1..]).fold(head[j] - wj.dot(phi), |v, (&yk, &x)| v - x * yk);
        head[j] = v / lc[j];
    }
}

/// [`backward`] for `N` joints.
#[inline(always)]
fn backward_n<const N: usize>(l: &[f64], w: &[Vec6], y: &mut [f64], phi: &Vec6) {
    let mut col = [0.0; N];
    for ((c, &yj), wj) in col.iter_mut().zip(&y[..N]).zip(&w[..N]) {
        *c = yj - wj.dot(phi);
    }
    upper_col::<N>(l, &mut col);
    y[..N].copy_from_slice(&col);
}

/// `∂q̈ = −Ψ ∂R₁ − Ξᵀ ∂R₂`, `∂ε = −Ξ ∂R₁ + S⁻¹ ∂R₂`, `∂Y = ∂Y|_(q̈,ε) + Λ G ∂q̈`,
/// `∂f_i = L_i⁻¹ (c_i ∂Y ± ∂ε) + ∂(L_i⁻¹) φ_i`.
fn combine(model: &DualArmModel, data: &DualArmData, f: &Factors, d: &mut ChainDerivatives) {
    let c = model.c();
    let sign = [-1.0, 1.0];
    let n = model.dof();
    let ChainDerivatives { dqdd_dq, dqdd_dqd, dqdd_dtau, deps_dq, deps_dqd, deps_dtau, dy_dq, dy_dqd, dy_dtau, df_dq, df_dqd, df_dtau, points, r1_dq, r1_dqd, r2_dq, r2_dqd, y_dq, y_dqd, .. } = d;
    for (qdd, eps, y, r1, r2, yp) in [(&mut *dqdd_dq, &mut *deps_dq, &mut *dy_dq, &*r1_dq, &*r2_dq, &*y_dq), (&mut *dqdd_dqd, &mut *deps_dqd, &mut *dy_dqd, &*r1_dqd, &*r2_dqd, &*y_dqd)] {
        mul_into(qdd, -1.0, dqdd_dtau, false, r1, 0.0);
        mul_into(qdd, -1.0, deps_dtau, true, r2, 1.0);
        mul_into(eps, -1.0, deps_dtau, false, r1, 0.0);
        for g in 0..n {
            let col = f.s.solve(&r2.fixed_view::<6, 1>(0, g).into_owned());
            let mut e = eps.fixed_view_mut::<6, 1>(0, g);
            e += col;
        }
        mul_into(y, 1.0, &data.object_jacobian, false, qdd, 0.0);
        for g in 0..n {
            let v = data.lambda * y.fixed_view::<6, 1>(0, g) + yp.fixed_view::<6, 1>(0, g);
            y.set_column(g, &v);
        }
    }
    mul_into(dy_dtau, 1.0, &data.object_jacobian, false, dqdd_dtau, 0.0);
    for g in 0..n {
        let v = data.lambda * dy_dtau.fixed_view::<6, 1>(0, g);
        dy_dtau.set_column(g, &v);
    }
    for i in 0..2 {
        let r = data.r[i];
        let phi_f = lin(&about_com(&data.f[i], &r));
        let range = model.range(i);
        for (df, dy, de, own) in [(&mut df_dq[i], &*dy_dq, &*deps_dq, true), (&mut df_dqd[i], &*dy_dqd, &*deps_dqd, false), (&mut df_dtau[i], &*dy_dtau, &*deps_dtau, false)] {
            for g in 0..n {
                let w = dy.fixed_view::<6, 1>(0, g) * c[i] + de.fixed_view::<6, 1>(0, g) * sign[i];
                let (wl, wa) = (Vector3::new(w[0], w[1], w[2]), Vector3::new(w[3], w[4], w[5]));
                let mut col = vec6(&wl, &(wa - r.cross(&wl)));
                if own && range.contains(&g) {
                    let sigma = ang(&points[i].jacobian.fixed_view::<6, 1>(0, g - range.start).into_owned());
                    let dr = sigma.cross(&r);
                    col += vec6(&Vector3::zeros(), &phi_f.cross(&dr));
                }
                df.set_column(g, &col);
            }
        }
    }
}

/// `out ← α op(a) b + β out` with `op(a) = a` or `aᵀ` (column-major loops: nalgebra's `gemm`
/// may allocate packing buffers). The sizes are a few dozen, so loop overhead and bounds
/// checks, not arithmetic, are what cost: for the row counts of the usual chains (6 for the
/// wrenches, 12 and 14 for two 6- or 7-joint arms) one output column is accumulated in
/// registers by a kernel of that fixed height, and `aᵀ` with 6 rows of `a` (`Ξᵀ`) by fixed dot
/// products; other sizes take the general loops.
pub(crate) fn mul_into(out: &mut DMatrix<f64>, alpha: f64, a: &DMatrix<f64>, transpose: bool, b: &DMatrix<f64>, beta: f64) {
    let (rows, inner) = if transpose { (a.ncols(), a.nrows()) } else { (a.nrows(), a.ncols()) };
    let (a, b, out) = (a.as_slice(), b.as_slice(), out.as_mut_slice());
    match (transpose, rows, inner) {
        (false, 6, _) => columns::<6>(out, alpha, a, b, inner, beta),
        (false, 12, _) => columns::<12>(out, alpha, a, b, inner, beta),
        (false, 14, _) => columns::<14>(out, alpha, a, b, inner, beta),
        (true, _, 6) => dots::<6>(out, alpha, a, b, rows, beta),
        _ => general(out, alpha, a, transpose, b, rows, inner, beta),
    }
}

/// `o ← α v + β o` (β = 0 ignores `o`).
#[inline(always)]
fn store(o: &mut f64, alpha: f64, v: f64, beta: f64) {
    *o = alpha * v + if beta == 0.0 { 0.0 } else { beta * *o };
}

/// `out ← α a b + β out` for `a` of `M` rows (`inner` columns), column by column.
#[inline(always)]
fn columns<const M: usize>(out: &mut [f64], alpha: f64, a: &[f64], b: &[f64], inner: usize, beta: f64) {
    for (bc, oc) in b.chunks_exact(inner).zip(out.chunks_exact_mut(M)) {
        let mut acc = [0.0; M];
        for (ak, &bk) in a.chunks_exact(M).zip(bc) {
            for (s, &x) in acc.iter_mut().zip(ak) {
                *s += x * bk;
            }
        }
        for (o, &v) in oc.iter_mut().zip(&acc) {
            store(o, alpha, v, beta);
        }
    }
}

/// `out ← α aᵀ b + β out` for `a` of `K` rows (`rows` columns): one dot product per entry.
#[inline(always)]
fn dots<const K: usize>(out: &mut [f64], alpha: f64, a: &[f64], b: &[f64], rows: usize, beta: f64) {
    for (bc, oc) in b.chunks_exact(K).zip(out.chunks_exact_mut(rows)) {
        for (o, ac) in oc.iter_mut().zip(a.chunks_exact(K)) {
            let dot = ac.iter().zip(bc).fold(0.0, |s, (x, y)| s + x * y);
            store(o, alpha, dot, beta);
        }
    }
}

/// [`mul_into`] for any sizes.
#[allow(clippy::too_many_arguments)]
fn general(out: &mut [f64], alpha: f64, a: &[f64], transpose: bool, b: &[f64], rows: usize, inner: usize, beta: f64) {
    let ar = if transpose { inner } else { rows };
    for (bc, oc) in b.chunks_exact(inner).zip(out.chunks_exact_mut(rows)) {
        if transpose {
            for (r, o) in oc.iter_mut().enumerate() {
                let ac = &a[r * ar..(r + 1) * ar];
                let dot: f64 = ac.iter().zip(bc).map(|(x, y)| x * y).sum();
                store(o, alpha, dot, beta);
            }
        } else {
            if beta == 0.0 {
                oc.fill(0.0);
            } else if beta != 1.0 {
                oc.iter_mut().for_each(|o| *o *= beta);
            }
            for (k, &bk) in bc.iter().enumerate() {
                let t = alpha * bk;
                for (o, &x) in oc.iter_mut().zip(&a[k * ar..(k + 1) * ar]) {
                    *o += x * t;
                }
            }
        }
    }
}
