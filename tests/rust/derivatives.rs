//! Analytic derivatives of one arm's inverse and forward dynamics, on random chains (revolute,
//! continuous and prismatic joints, random axes, fixed joints folded in, a locked branch,
//! random base pose and gravity) and random states, all seeded: against central finite
//! differences of the functions themselves, and against identities between them.

use crate::common;
use chaindyn::algorithms::*;
use chaindyn::{Data, Model};
use common::*;
use nalgebra::DMatrix;

const TRIALS: usize = 30;

/// The finite-difference step of an input value `x`: `h = 1e-6 · max(1, |x|)`. The central
/// difference's truncation error is O(h²) (about 1e-12 of the entries here) and its rounding
/// error about ε |f| / h (about 1e-10): both far below the tolerance.
fn step(x: f64) -> f64 {
    1e-6 * x.abs().max(1.0)
}

/// Agreement relative to the largest entry of the reference: `max |a − b| ≤ tol · max |b|`.
#[track_caller]
fn assert_rel(what: &str, a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) {
    assert_eq!(a.shape(), b.shape(), "{what}: shapes differ");
    let scale = b.amax();
    let err = (a - b).amax();
    assert!(err <= tol * scale, "{what}: error {err:.3e} exceeds {tol:.1e} × {scale:.3e}");
}

/// [`assert_rel`] against a central difference of a function of size `f_size` (its largest
/// output): a derivative that is exactly zero (∂τ/∂q̇ of one joint) leaves only the
/// difference's rounding, about ε · F / h for F the size of the function's intermediate sums
/// (body forces, a few times f_size): with h ≥ 1e-6 that is ≈ 1e-9 · f_size, so a floor of
/// 1e-8 · max(1, f_size) is allowed on top.
#[track_caller]
fn assert_fd(what: &str, a: &DMatrix<f64>, fd: &DMatrix<f64>, f_size: f64) {
    let scale = fd.amax();
    let err = (a - fd).amax();
    assert!(err <= 1e-5 * scale + 1e-8 * f_size.max(1.0), "{what}: error {err:.3e} exceeds 1e-5 × {scale:.3e} (+ rounding floor, function size {f_size:.3e})");
}

/// Central differences of `f` (an n-vector function of the n-vector `x`), column j along xⱼ.
fn central(x: &[f64], mut f: impl FnMut(&[f64]) -> Vec<f64>) -> DMatrix<f64> {
    let n = x.len();
    let mut out = DMatrix::zeros(n, n);
    for j in 0..n {
        let h = step(x[j]);
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (f(&xp), f(&xm));
        for i in 0..n {
            out[(i, j)] = (fp[i] - fm[i]) / (xp[j] - xm[j]);
        }
    }
    out
}

fn cases() -> Vec<(Model, Vec<f64>, Vec<f64>, Vec<f64>)> {
    let mut r = rng(21);
    (0..TRIALS)
        .map(|t| {
            // Sizes 1 to 9, and 13 (above the hand-written kernels of the factorisation).
            let (model, _) = random_model(&mut r, if t % 10 == 9 { 13 } else { 1 + t % 9 });
            let n = model.dof();
            let (q, qd, x) = (random_vec(&mut r, n, 3.0), random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 5.0));
            (model, q, qd, x)
        })
        .collect()
}

#[test]
fn rnea_derivatives_match_central_differences() {
    for (model, q, qd, qdd) in cases() {
        let mut d = Data::new(&model);
        let mut fd = Data::new(&model);
        let (dq, dqd) = rnea_derivatives(&model, &mut d, &q, &qd, &qdd);
        let (dq, dqd) = (dq.clone(), dqd.clone());
        let size = d.tau.amax();
        let mut tau = |q: &[f64], qd: &[f64], qdd: &[f64]| rnea(&model, &mut fd, q, qd, qdd).as_slice().to_vec();
        assert_fd("∂τ/∂q", &dq, &central(&q, |x| tau(x, &qd, &qdd)), size);
        assert_fd("∂τ/∂q̇", &dqd, &central(&qd, |x| tau(&q, x, &qdd)), size);
        assert_fd("∂τ/∂q̈ = D", &d.mass, &central(&qdd, |x| tau(&q, &qd, x)), size);
    }
}

#[test]
fn forward_dynamics_derivatives_match_central_differences() {
    for (model, q, qd, tau) in cases() {
        let mut d = Data::new(&model);
        let mut fd = Data::new(&model);
        let (dq, dqd, minv) = forward_dynamics_derivatives(&model, &mut d, &q, &qd, &tau).unwrap();
        let (dq, dqd, minv) = (dq.clone(), dqd.clone(), minv.clone());
        let size = d.qdd.amax();
        let mut qdd = |q: &[f64], qd: &[f64], tau: &[f64]| forward_dynamics(&model, &mut fd, q, qd, tau).unwrap().as_slice().to_vec();
        assert_fd("∂q̈/∂q", &dq, &central(&q, |x| qdd(x, &qd, &tau)), size);
        assert_fd("∂q̈/∂q̇", &dqd, &central(&qd, |x| qdd(&q, x, &tau)), size);
        assert_fd("∂q̈/∂τ = D⁻¹", &minv, &central(&tau, |x| qdd(&q, &qd, x)), size);
    }
}

#[test]
fn derivative_identities() {
    for (model, q, qd, tau) in cases() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let mut e = Data::new(&model);
        forward_dynamics_derivatives(&model, &mut d, &q, &qd, &tau).unwrap();
        // q̈ is forward_dynamics' q̈, bit for bit.
        assert_eq!(d.qdd, *forward_dynamics(&model, &mut e, &q, &qd, &tau).unwrap());
        let qdd = d.qdd.as_slice().to_vec();
        // ∂τ/∂q̈ is the mass matrix, bit for bit; τ is RNEA's, bit for bit.
        rnea_derivatives(&model, &mut e, &q, &qd, &qdd);
        assert_eq!(e.mass, *crba(&model, &mut Data::new(&model), &q));
        assert_eq!(e.tau, *rnea(&model, &mut Data::new(&model), &q, &qd, &qdd));
        // D⁻¹ D = I.
        let eye = DMatrix::<f64>::identity(n, n);
        assert_rel("D⁻¹ D", &(&d.minv * &e.mass), &eye, 1e-12);
        // ∂q̈/∂q = −D⁻¹ ∂τ/∂q at q̈, likewise for q̇: D ∂q̈/∂x + ∂τ/∂x = 0.
        for (what, fwd, inv) in [("∂q̈/∂q", &d.dqdd_dq, &e.dtau_dq), ("∂q̈/∂q̇", &d.dqdd_dqd, &e.dtau_dqd)] {
            let scale = inv.amax().max(1.0);
            let err = (&e.mass * fwd + inv).amax();
            assert!(err <= 1e-12 * scale, "{what}: D ∂q̈ + ∂τ = {err:.3e} (scale {scale:.3e})");
        }
        // The forward call's inverse-dynamics derivatives are those at its q̈.
        assert_rel("∂τ/∂q at q̈", &d.dtau_dq, &e.dtau_dq, 1e-12);
        // Without velocity, the Coriolis terms vanish and so does ∂τ/∂q̇.
        let zero = vec![0.0; n];
        let (_, dqd0) = rnea_derivatives(&model, &mut e, &q, &zero, &qdd);
        assert_eq!(dqd0.amax(), 0.0);
    }
}

#[test]
fn forward_dynamics_derivatives_report_a_singular_mass_matrix() {
    // A non-finite configuration makes the mass matrix fail its factorisation, as in
    // forward_dynamics: the same typed error.
    let model = panda(chaindyn::SE3::identity());
    let n = model.dof();
    let mut q = vec![0.3; n];
    q[2] = f64::NAN;
    let (qd, tau) = (vec![0.1; n], vec![1.0; n]);
    let expected = forward_dynamics(&model, &mut Data::new(&model), &q, &qd, &tau).unwrap_err();
    assert!(matches!(expected, DynamicsError::SingularMassMatrix { .. }));
    let mut d = Data::new(&model);
    assert_eq!(forward_dynamics_derivatives(&model, &mut d, &q, &qd, &tau).unwrap_err(), expected);
}
