//! Analytic derivatives of the inverse and forward dynamics of one arm (docs/derivatives.md):
//! `∂τ/∂q`, `∂τ/∂q̇` of RNEA (`∂τ/∂q̈ = D`), and `∂q̈/∂q`, `∂q̈/∂q̇`, `∂q̈/∂τ = D⁻¹` of the
//! forward dynamics. World Plücker coordinates, as the rest of the algorithms; after the RNEA
//! passes and the composite inertias, one backward sweep of 6-vectors per body and one dot
//! product pair per entry (O(n²)), no finite differences. Allocates nothing.

use super::crba::crba_from_kinematics;
use super::dynamics::forward_dynamics;
use super::kinematics::body_inertias;
use super::kinematics::forward_kinematics;
use super::rnea::rnea_from_kinematics;
use crate::algorithms::DynamicsError;
use crate::data::Data;
use crate::linalg::llt::llt_solve_in_place;
use crate::linalg::{by_size, SMALL};
use crate::model::Model;
use crate::spatial::{ang, cross_force, cross_motion, lin, skew, vec6, SpatialInertia, Vec6};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// Inverse-dynamics derivatives at `(q, q̇, q̈)`: `∂τ/∂q` into `data.dtau_dq`, `∂τ/∂q̇` into
/// `data.dtau_dqd` (Pinocchio's `computeRNEADerivatives` layout: row i is τᵢ, column j the
/// input's j-th entry), and `∂τ/∂q̈ = D` into `data.mass` (full). Also writes `data.tau`
/// (`RNEA(q, q̇, q̈)`, the same bits as [`super::rnea()`]), the kinematics, velocities,
/// accelerations and composite inertias. Returns `(∂τ/∂q, ∂τ/∂q̇)`. Allocates nothing.
#[track_caller]
pub fn rnea_derivatives<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> (&'d DMatrix<f64>, &'d DMatrix<f64>) {
    forward_kinematics(model, data, q);
    body_inertias(model, data);
    rnea_from_kinematics(model, data, qd, qdd);
    crba_from_kinematics(model, data);
    derivatives_after_passes(model, data);
    (&data.dtau_dq, &data.dtau_dqd)
}

/// [`rnea_derivatives`] when the kinematics, body inertias and composite inertias are current
/// (e.g. after [`super::compute_all_terms`]): RNEA's passes at `(q̇, q̈)`, then the sweep.
pub(crate) fn rnea_derivatives_after_terms(model: &Model, data: &mut Data, qd: &[f64], qdd: &[f64]) {
    rnea_from_kinematics(model, data, qd, qdd);
    derivatives_after_passes(model, data);
}

/// Forward-dynamics derivatives at `(q, q̇, τ)`: `q̈` into `data.qdd` (as
/// [`forward_dynamics`]), `∂q̈/∂q = −D⁻¹ ∂τ/∂q|q̈` into `data.dqdd_dq`,
/// `∂q̈/∂q̇ = −D⁻¹ ∂τ/∂q̇` into `data.dqdd_dqd` and `∂q̈/∂τ = D⁻¹` into `data.minv` (full,
/// symmetric to rounding), all through the Cholesky factor of `D` (Pinocchio's
/// `computeABADerivatives` layout). Also leaves the inverse-dynamics derivatives at the
/// computed q̈ in `data.dtau_dq`, `data.dtau_dqd`, and `data.tau = RNEA(q, q̇, q̈)`. A mass
/// matrix that is not positive definite is [`DynamicsError::SingularMassMatrix`], as in
/// [`forward_dynamics`]. Returns `(∂q̈/∂q, ∂q̈/∂q̇, D⁻¹)`. Allocates nothing.
#[track_caller]
pub fn forward_dynamics_derivatives<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<(&'d DMatrix<f64>, &'d DMatrix<f64>, &'d DMatrix<f64>), DynamicsError> {
    let n = model.dof();
    // Kinematics, body and composite inertias, D, C, the factor of D and q̈.
    forward_dynamics(model, data, q, qd, tau)?;
    let qdd = std::mem::take(&mut data.qdd);
    rnea_from_kinematics(model, data, qd, qdd.as_slice());
    data.qdd = qdd;
    derivatives_after_passes(model, data);
    let l = data.llt.as_slice();
    if (1..=SMALL).contains(&n) {
        // D⁻¹ = L⁻ᵀ L⁻¹ from the factor, then two products (no divisions per column).
        by_size!(
            n,
            small_inverse_products(
                l,
                data.minv.as_mut_slice(),
                data.dqdd_dq.as_mut_slice(),
                data.dqdd_dqd.as_mut_slice(),
                data.dtau_dq.as_slice(),
                data.dtau_dqd.as_slice()
            )
        );
    } else {
        // D⁻¹ = D⁻¹ I, and −D⁻¹ times each derivative, by the factor's triangular solves.
        data.minv.fill(0.0);
        data.minv.fill_diagonal(1.0);
        for (out, d) in [(&mut data.dqdd_dq, &data.dtau_dq), (&mut data.dqdd_dqd, &data.dtau_dqd)] {
            for (o, x) in out.as_mut_slice().iter_mut().zip(d.as_slice()) {
                *o = -x;
            }
        }
        for m in [&mut data.minv, &mut data.dqdd_dq, &mut data.dqdd_dqd] {
            // At most six columns per solve: the scratch of `Data` is sized for six.
            for cols in m.as_mut_slice().chunks_mut(6 * n.max(1)) {
                llt_solve_in_place(l, n, cols, &mut data.mem);
            }
        }
    }
    Ok((&data.dqdd_dq, &data.dqdd_dqd, &data.minv))
}

/// For the N × N lower factor `l` of `D` (column-major): `minv ← D⁻¹ = L⁻ᵀ L⁻¹` (exactly
/// symmetric), `dq ← −D⁻¹ dtau_dq`, `dqd ← −D⁻¹ dtau_dqd` (all column-major N × N). `L⁻¹`
/// lives on the stack; N reciprocals of the pivots replace the divisions of N-column solves.
fn small_inverse_products<const N: usize>(
    l: &[f64],
    minv: &mut [f64],
    dq: &mut [f64],
    dqd: &mut [f64],
    dtau_dq: &[f64],
    dtau_dqd: &[f64],
) {
    let l = &l[..N * N];
    let mut rd = [0.0; N];
    for (j, r) in rd.iter_mut().enumerate() {
        *r = 1.0 / l[j * N + j];
    }
    // u[c] = column c of L⁻¹ (zero above the diagonal), by forward substitution of e_c.
    let mut u = [[0.0; N]; N];
    for (c, col) in u.iter_mut().enumerate() {
        col[c] = 1.0;
        for j in c..N {
            let v = col[j] * rd[j];
            col[j] = v;
            for i in j + 1..N {
                col[i] -= l[j * N + i] * v;
            }
        }
    }
    // (D⁻¹)ᵢⱼ = Σ_{k ≥ max(i, j)} (L⁻¹)ₖᵢ (L⁻¹)ₖⱼ.
    let minv = &mut minv[..N * N];
    for j in 0..N {
        for i in 0..=j {
            let mut s = 0.0;
            for k in j..N {
                s += u[i][k] * u[j][k];
            }
            minv[j * N + i] = s;
            minv[i * N + j] = s;
        }
    }
    for (out, d) in [(dq, dtau_dq), (dqd, dtau_dqd)] {
        let (out, d) = (&mut out[..N * N], &d[..N * N]);
        for j in 0..N {
            let mut col = [0.0; N];
            for k in 0..N {
                let t = d[j * N + k];
                for i in 0..N {
                    col[i] -= minv[k * N + i] * t;
                }
            }
            out[j * N..(j + 1) * N].copy_from_slice(&col);
        }
    }
}

/// `İ` of a body's world inertia moving with the twist `v = [v_O; ω]` (at the world origin):
/// a compact inertia of mass 0 with `ḣ = m v_O + ω × h` and
/// `dĪ/dt = S(ω) Ī − Ī S(ω) + 2 (h·v_O) 1 − v_O hᵀ − h v_Oᵀ` (docs/derivatives.md §2).
#[inline]
fn inertia_rate(i: &SpatialInertia, v: &Vec6) -> SpatialInertia {
    let (vo, w) = (lin(v), ang(v));
    let sw = skew(&w);
    let hv = i.h.dot(&vo);
    let ibar = sw * i.ibar - i.ibar * sw + Matrix3::from_diagonal_element(2.0 * hv) - vo * i.h.transpose() - i.h * vo.transpose();
    SpatialInertia { mass: 0.0, h: vo * i.mass + w.cross(&i.h), ibar }
}

/// The derivative sweep after the RNEA passes at the state (`data.v`, `data.a`, `data.f`
/// holding the subtree forces `Fᵢ`) and the composite inertias (`data.composite`):
/// writes `data.dtau_dq`, `data.dtau_dqd` (docs/derivatives.md §3).
fn derivatives_after_passes(model: &Model, data: &mut Data) {
    let n = model.dof();
    let a_base = vec6(&-*model.gravity(), &Vector3::zeros());
    // Backward: İᶜ (composite inertia rate) and P (subtree momentum) accumulate with the bodies.
    let mut idot = SpatialInertia::zero();
    let mut p = Vec6::zeros();
    for i in (0..n).rev() {
        let (v, s) = (data.v[i], data.s[i]);
        let inertia = &data.inertia[i];
        let rate = inertia_rate(inertia, &v);
        idot.add_assign(&rate);
        p += inertia.mul_motion(&v);
        let ic = &data.composite[i];
        let (v_prev, a_prev) = if i > 0 { (data.v[i - 1], data.a[i - 1]) } else { (Vec6::zeros(), a_base) };
        let psi = cross_motion(&v_prev, &s);
        let c = cross_motion(&a_prev, &s) + cross_motion(&v_prev, &psi);
        // The subtree's `G x = İᶜ x + x ×_f P` (the velocity-dependent part of δF).
        let g = |x: &Vec6| idot.mul_motion(x) + cross_force(x, &p);
        let alpha = ic.mul_motion(&s);
        let d = &mut data.deriv[i];
        d.alpha = alpha;
        d.beta = idot.mul_motion(&s) - cross_force(&s, &p);
        d.psi = psi;
        d.c = c;
        d.gamma = cross_force(&s, &data.f[i]) + ic.mul_motion(&c) + g(&psi);
        d.eta = ic.mul_motion(&psi) * 2.0 + g(&s);
    }
    // Column j: rows i ≥ j from the bodies' α, β; rows i < j from joint j's γ, η.
    let (dq, dqd) = (data.dtau_dq.as_mut_slice(), data.dtau_dqd.as_mut_slice());
    for j in 0..n {
        let dj = data.deriv[j];
        for i in 0..j {
            let s = &data.s[i];
            dq[j * n + i] = s.dot(&dj.gamma);
            dqd[j * n + i] = s.dot(&dj.eta);
        }
        for i in j..n {
            let di = &data.deriv[i];
            dq[j * n + i] = di.alpha.dot(&dj.c) + di.beta.dot(&dj.psi);
            dqd[j * n + i] = 2.0 * di.alpha.dot(&dj.psi) + di.beta.dot(&data.s[j]);
        }
    }
}
