//! Analytic derivatives of the closed chain's constrained forward dynamics
//! (`closed_chain::forward_dynamics_derivatives`, docs/derivatives.md §7) and of a point carried
//! by an arm's tool (`algorithms::point_derivatives`, §6): against central finite differences
//! of the functions themselves, in full joint coordinates (on random pairs of random chains,
//! at random states off the constraint manifold, and on the Panda and UR5 pairs at closed
//! states) and along the manifold's tangent directions, and against exact identities.

use crate::common;
use chaindyn::algorithms::{forward_kinematics, jdot_qdot, point_derivatives, tool_jacobian, PointDerivatives};
use chaindyn::closed_chain::*;
use chaindyn::{Data, SE3};
use common::*;
use nalgebra::{DMatrix, Vector3};

/// The finite-difference step of an input value `x`: `h = 1e-6 · max(1, |x|)`. The central
/// difference's truncation error is O(h²) (about 1e-12 of the entries here) and its rounding
/// error about ε |f| / h (about 1e-10 of the function's size): both far below the tolerance.
pub(crate) fn step(x: f64) -> f64 {
    1e-6 * x.abs().max(1.0)
}

/// `max |a − fd| ≤ 1e-5 · max |fd| + 1e-8 · max(1, f_size)`: relative to the largest entry of
/// the difference, with a floor for the difference's own rounding (ε · F / h for F the size of
/// the function's intermediate sums, a few times `f_size`) when a derivative is nearly zero.
#[track_caller]
pub(crate) fn assert_fd(what: &str, a: &DMatrix<f64>, fd: &DMatrix<f64>, f_size: f64) {
    assert_eq!(a.shape(), fd.shape(), "{what}: shapes differ");
    let scale = fd.amax();
    let err = (a - fd).amax();
    assert!(err <= 1e-5 * scale + 1e-8 * f_size.max(1.0), "{what}: error {err:.3e} exceeds 1e-5 × {scale:.3e} (+ rounding floor, function size {f_size:.3e})");
}

/// `max |a − b| ≤ tol · max(1, max |b|)`.
#[track_caller]
pub(crate) fn assert_near(what: &str, a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) {
    let scale = b.amax().max(1.0);
    let err = (a - b).amax();
    assert!(err <= tol * scale, "{what}: error {err:.3e} exceeds {tol:.1e} × {scale:.3e}");
}

/// Central differences of `f` (m outputs) along the columns of `dirs` (x + h d, x − h d, with
/// h from the largest entry of x the direction moves).
pub(crate) fn central(x: &[f64], dirs: &DMatrix<f64>, mut f: impl FnMut(&[f64]) -> Vec<f64>) -> DMatrix<f64> {
    let m = f(x).len();
    let mut out = DMatrix::zeros(m, dirs.ncols());
    for j in 0..dirs.ncols() {
        let d = dirs.column(j);
        let h = step(x.iter().zip(d.iter()).filter(|(_, d)| **d != 0.0).fold(0.0f64, |a, (x, _)| a.max(x.abs())));
        let xp: Vec<f64> = x.iter().zip(d.iter()).map(|(x, d)| x + h * d).collect();
        let xm: Vec<f64> = x.iter().zip(d.iter()).map(|(x, d)| x - h * d).collect();
        let (fp, fm) = (f(&xp), f(&xm));
        for i in 0..m {
            out[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    out
}

/// Everything the forward dynamics returns, stacked: q̈, ε, Y, f₁, f₂.
fn outputs(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &[f64], tau: &[f64]) -> Vec<f64> {
    forward_dynamics(model, data, q, qd, tau).expect("forward dynamics");
    let mut v = data.qdd.as_slice().to_vec();
    for w in [data.eps.as_slice(), data.y.as_slice(), data.f[0].as_slice(), data.f[1].as_slice()] {
        v.extend_from_slice(w);
    }
    v
}

/// The same stacking of the derivatives with respect to one input (`k` = 0: q, 1: q̇, 2: τ).
fn stacked(d: &ChainDerivatives, k: usize) -> Vec<DMatrix<f64>> {
    let pick = |m: [&DMatrix<f64>; 3]| m[k].clone();
    vec![
        pick([&d.dqdd_dq, &d.dqdd_dqd, &d.dqdd_dtau]),
        pick([&d.deps_dq, &d.deps_dqd, &d.deps_dtau]),
        pick([&d.dy_dq, &d.dy_dqd, &d.dy_dtau]),
        pick([&d.df_dq[0], &d.df_dqd[0], &d.df_dtau[0]]),
        pick([&d.df_dq[1], &d.df_dqd[1], &d.df_dtau[1]]),
    ]
}

const NAMES: [&str; 5] = ["q̈", "ε", "Y", "f₁", "f₂"];
const INPUTS: [&str; 3] = ["q", "q̇", "τ"];

/// Checks every derivative against central differences along the columns of `dirs` (the same
/// directions for q and q̇; unit columns for τ).
fn check_fd(label: &str, model: &DualArmModel, q: &[f64], qd: &[f64], tau: &[f64], dirs: &DMatrix<f64>) {
    let n = model.dof();
    let mut data = DualArmData::new(model);
    let mut fd = DualArmData::new(model);
    let d = forward_dynamics_derivatives(model, &mut data, q, qd, tau).expect("derivatives").clone();
    let base = outputs(model, &mut fd, q, qd, tau);
    let eye = DMatrix::identity(n, n);
    for (k, input) in INPUTS.iter().enumerate() {
        let dirs = if k == 2 { &eye } else { dirs };
        let diff = central(match k { 0 => q, 1 => qd, _ => tau }, dirs, |x| match k {
            0 => outputs(model, &mut fd, x, qd, tau),
            1 => outputs(model, &mut fd, q, x, tau),
            _ => outputs(model, &mut fd, q, qd, x),
        });
        let mut row = 0;
        for (name, m) in NAMES.iter().zip(stacked(&d, k)) {
            let rows = m.nrows();
            let fd_part = diff.rows(row, rows).into_owned();
            let size = base[row..row + rows].iter().fold(0.0f64, |a, x| a.max(x.abs()));
            assert_fd(&format!("{label}: ∂{name}/∂{input}"), &(m * dirs), &fd_part, size);
            row += rows;
        }
    }
}

/// Two random chains of 3 to 7 joints holding a random box (off-centre grasps).
pub(crate) fn random_pairs() -> Vec<(DualArmModel, Vec<f64>, Vec<f64>, Vec<f64>)> {
    let mut r = rng(77);
    (0..12)
        .map(|t| {
            let (a1, _) = random_model(&mut r, 3 + t % 5);
            let (a2, _) = random_model(&mut r, 7 - t % 4);
            let g1 = SE3::from_xyz_rpy([0.05, -0.15, 0.02], [0.3 * t as f64, 0.2, -0.4]);
            let g2 = SE3::from_xyz_rpy([-0.03, 0.12, 0.04], [1.0, -0.5 * t as f64, 0.7]);
            let obj = RigidObject::solid_box(1.0 + 0.3 * t as f64, [0.2, 0.3, 0.1], [g1, g2]).unwrap();
            let model = DualArmModel::new(a1, a2, obj, [0.0, 0.3, 0.5, 1.0][t % 4]).unwrap();
            let n = model.dof();
            let (q, qd, tau) = (random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 1.5), random_vec(&mut r, n, 5.0));
            (model, q, qd, tau)
        })
        .collect()
}

#[test]
fn chain_derivatives_match_central_differences_off_the_manifold() {
    for (t, (model, q, qd, tau)) in random_pairs().into_iter().enumerate() {
        let n = model.dof();
        check_fd(&format!("random pair {t}"), &model, &q, &qd, &tau, &DMatrix::identity(n, n));
    }
}

#[test]
fn chain_derivatives_match_central_differences_on_closed_states() {
    for kind in ["panda", "ur5"] {
        for c1 in [0.0, 0.4, 1.0] {
            let (model, q0) = dual(kind, c1);
            let n = model.dof();
            let mut r = rng(5);
            let mut data = DualArmData::new(&model);
            for s in 0..3 {
                let (q, qd) = closed_state(&model, &mut data, &q0, &mut r);
                let tau = random_vec(&mut r, n, 20.0);
                let label = format!("{kind} c1={c1} state {s}");
                check_fd(&label, &model, &q, &qd, &tau, &DMatrix::identity(n, n));
                // Along the manifold's tangent directions (the columns of the reduction's Σ,
                // A* Σ = 0): q + h Σ e_k leaves the manifold only at second order in h.
                let mut red = Reduction::new(&model);
                reduce(&model, &mut data, &q, &qd, &BChoice::Joints(None), &mut red).unwrap();
                let sigma = red.sigma().into_owned();
                assert_near("A* Σ", &(&data.a_star * &sigma), &DMatrix::zeros(6, n - 6), 1e-12);
                check_fd(&format!("{label} tangent"), &model, &q, &qd, &tau, &sigma);
            }
        }
    }
}

#[test]
fn chain_derivative_identities() {
    let mut cases: Vec<_> = random_pairs().into_iter().take(6).collect();
    for kind in ["panda", "ur5"] {
        let (model, q0) = dual(kind, 0.4);
        let mut data = DualArmData::new(&model);
        let (q, qd) = closed_state(&model, &mut data, &q0, &mut rng(9));
        let tau = random_vec(&mut rng(10), model.dof(), 20.0);
        cases.push((model, q, qd, tau));
    }
    for (model, q, qd, tau) in cases {
        let n = model.dof();
        let mut data = DualArmData::new(&model);
        let mut plain = DualArmData::new(&model);
        forward_dynamics_derivatives(&model, &mut data, &q, &qd, &tau).unwrap();
        // q̈, ε, Y and f are forward_dynamics' own, bit for bit.
        forward_dynamics(&model, &mut plain, &q, &qd, &tau).unwrap();
        assert_eq!(data.qdd, plain.qdd);
        assert_eq!((&data.eps, &data.y, &data.f), (&plain.eps, &plain.y, &plain.f));
        let d = &data.derivatives;
        terms(&model, &mut plain, &q, &qd);
        let (ds, a) = (plain.d_star.clone(), plain.a_star.clone());
        // K K⁻¹ = 1 in its first block column: D* Ψ + A*ᵀ Ξ = 1 and A* Ψ = 0 (the constraint
        // holds for every τ), Ψ symmetric.
        let psi = &d.dqdd_dtau;
        assert_near("D* Ψ + A*ᵀ Ξ", &(&ds * psi + a.transpose() * &d.deps_dtau), &DMatrix::identity(n, n), 1e-9);
        assert_near("A* Ψ", &(&a * psi), &DMatrix::zeros(6, n), 1e-10 * psi.amax().max(1.0));
        assert_near("Ψ − Ψᵀ", psi, &psi.transpose(), 1e-12 * psi.amax().max(1.0));
        assert_near("Ψ D* Ψ", &(psi * &ds * psi), psi, 1e-10);
        // Y = L₁ f₁ + L₂ f₂ with L_i independent of τ; f_i = L_i⁻¹ (c_i Y ∓ ε).
        let (l1, l2) = (DMatrix::from_column_slice(6, 6, plain.l[0].as_slice()), DMatrix::from_column_slice(6, 6, plain.l[1].as_slice()));
        assert_near("L₁ ∂f₁/∂τ + L₂ ∂f₂/∂τ", &(&l1 * &d.df_dtau[0] + &l2 * &d.df_dtau[1]), &d.dy_dtau, 1e-10);
        let c = model.c();
        assert_near("L₂ ∂f₂/∂τ − c₂ ∂Y/∂τ", &(&l2 * &d.df_dtau[1] - &d.dy_dtau * c[1]), &d.deps_dtau, 1e-10);
        // A torque A*ᵀ δε only squeezes: ε moves by δε (Ξ A*ᵀ = S⁻¹ S = 1) and q̈ not at all.
        assert_near("Ψ A*ᵀ", &(psi * a.transpose()), &DMatrix::zeros(n, 6), 1e-10 * psi.amax().max(1.0));
        let ident = &d.deps_dtau * a.transpose();
        assert_near("Ξ A*ᵀ = 1", &ident, &DMatrix::identity(6, 6), 1e-9);
    }
}

#[test]
fn chain_derivatives_report_the_errors_of_forward_dynamics() {
    let (model, q0) = dual("panda", 0.5);
    let n = model.dof();
    let mut data = DualArmData::new(&model);
    let (qd, tau) = (vec![0.1; n], vec![1.0; n]);
    // A non-finite joint: the arm's mass matrix fails its factorisation, the same typed error.
    let mut q = q0.clone();
    q[2] = f64::NAN;
    let expected = forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap_err();
    assert_eq!(forward_dynamics_derivatives(&model, &mut data, &q, &qd, &tau).unwrap_err(), expected);
    // Wrong lengths panic with forward_dynamics' message.
    for (which, len) in [("q", n - 1), ("qd", n + 1), ("tau", n - 2)] {
        let mut args = [q0.clone(), qd.clone(), tau.clone()];
        let k = ["q", "qd", "tau"].iter().position(|w| *w == which).unwrap();
        args[k] = vec![0.0; len];
        let message = |f: &dyn Fn(&mut DualArmData)| {
            let mut d = DualArmData::new(&model);
            let err = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(&mut d))).unwrap_err();
            err.downcast_ref::<String>().cloned().unwrap()
        };
        let a = message(&|d| {
            let _ = forward_dynamics(&model, d, &args[0], &args[1], &args[2]);
        });
        let b = message(&|d| {
            let _ = forward_dynamics_derivatives(&model, d, &args[0], &args[1], &args[2]);
        });
        assert_eq!(a, b);
        assert!(a.contains(which), "{a}");
    }
}

#[test]
fn point_derivatives_match_central_differences() {
    let mut r = rng(31);
    for t in 0..20 {
        let (model, _) = random_model(&mut r, 1 + t % 9);
        let n = model.dof();
        let (q, qd, qdd) = (random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 1.5), random_vec(&mut r, n, 3.0));
        let offset = if t % 4 == 0 { Vector3::zeros() } else { Vector3::from_column_slice(&random_vec(&mut r, 3, 0.3)) };
        let mut data = Data::new(&model);
        let mut out = PointDerivatives::new(&model);
        point_derivatives(&model, &mut data, &q, &qd, &qdd, &offset, &mut out);
        let pd = out.clone();
        let mut fd = Data::new(&model);
        let mut tmp = PointDerivatives::new(&model);
        let mut eval = |q: &[f64], qd: &[f64], qdd: &[f64]| {
            point_derivatives(&model, &mut fd, q, qd, qdd, &offset, &mut tmp);
            let mut v = tmp.position.as_slice().to_vec();
            v.extend_from_slice(tmp.velocity.as_slice());
            v.extend_from_slice(tmp.acceleration.as_slice());
            v
        };
        let eye = DMatrix::identity(n, n);
        let by_q = central(&q, &eye, |x| eval(x, &qd, &qdd));
        let by_qd = central(&qd, &eye, |x| eval(&q, x, &qdd));
        let by_qdd = central(&qdd, &eye, |x| eval(&q, &qd, x));
        let size = pd.acceleration.amax() + pd.velocity.amax();
        let label = format!("chain {t}");
        assert_fd(&format!("{label}: ∂p/∂q = J_lin"), &pd.jacobian.rows(0, 3).into_owned(), &by_q.rows(0, 3).into_owned(), 1.0);
        assert_fd(&format!("{label}: ∂[ṗ; ω]/∂q"), &pd.dvel_dq, &by_q.rows(3, 6).into_owned(), size);
        assert_fd(&format!("{label}: ∂[p̈; ω̇]/∂q"), &pd.dacc_dq, &by_q.rows(9, 6).into_owned(), size);
        assert_fd(&format!("{label}: ∂[ṗ; ω]/∂q̇ = J"), &pd.jacobian, &by_qd.rows(3, 6).into_owned(), size);
        assert_fd(&format!("{label}: ∂[p̈; ω̇]/∂q̇"), &pd.dacc_dqd, &by_qd.rows(9, 6).into_owned(), size);
        assert_fd(&format!("{label}: ∂[p̈; ω̇]/∂q̈ = J"), &pd.jacobian, &by_qdd.rows(9, 6).into_owned(), size);
        // The orientation turns by J_ang: R(q + h eⱼ) Rᵀ ≈ 1 + h S(J_ang,j).
        forward_kinematics(&model, &mut fd, &q);
        let r0 = fd.tool_pose.rotation;
        for j in 0..n {
            let h = step(q[j]);
            let mut qp = q.clone();
            qp[j] += h;
            forward_kinematics(&model, &mut fd, &qp);
            let turn = chaindyn::spatial::log3(&(fd.tool_pose.rotation * r0.transpose())) / h;
            let w = pd.jacobian.fixed_view::<3, 1>(3, j).into_owned();
            assert!((turn - w).amax() <= 1e-5 * w.amax().max(1.0), "{label}: ∂R/∂q{j}");
        }
        // At the tool origin the outputs are the tool Jacobian's and J q̈ + J̇ q̇.
        if offset == Vector3::zeros() {
            let j = tool_jacobian(&model, &mut fd, &q).clone();
            assert_near("J", &pd.jacobian, &j, 1e-13);
            let acc = &j * nalgebra::DVector::from_column_slice(&qdd) + jdot_qdot(&model, &mut fd, &q, &qd);
            assert_near("J q̈ + J̇ q̇", &DMatrix::from_column_slice(6, 1, pd.acceleration.as_slice()), &DMatrix::from_column_slice(6, 1, acc.as_slice()), 1e-12);
        }
    }
}
