//! Analytic derivatives of the reduced-order model
//! (`closed_chain::reduced_forward_dynamics_derivatives`, docs/derivatives.md §9): `ν̇` and ε
//! with respect to `(q, ν, τ)` against central differences of the reduced model's own
//! functions (`reduce` and `reduced_forward_dynamics`), for every kind of B (joint selection,
//! object twist, a given B), on the Panda and UR5 pairs at closed states and on random pairs
//! of random chains off the closed chain; the values bit for bit the reduced model's; and
//! against the full model's derivatives along the tangent directions (`q̇ = Σ ν`).

use crate::chain_derivatives::{assert_fd, assert_near, central, random_pairs};
use crate::common::*;
use chaindyn::closed_chain::*;
use nalgebra::{DMatrix, DVector};
use rand::Rng;

/// The reduced model as a function of `(q, ν, τ)` with `A* q̇ = a` held: `q̇ = T(q)⁻¹ [a; ν]`
/// (`Σ ν` for `a = 0`), then `reduce` and `reduced_forward_dynamics` at `(q, q̇, τ)` with the
/// fixed `choice`: `[ν̇; ε]`.
#[allow(clippy::too_many_arguments)]
fn reduced(model: &DualArmModel, data: &mut DualArmData, red: &mut Reduction, choice: &BChoice, q: &[f64], a: &[f64], nu: &[f64], tau: &[f64]) -> Vec<f64> {
    let n = model.dof();
    reduce(model, data, q, &vec![0.0; n], choice, red).expect("reduce");
    let rhs = DVector::from_iterator(n, a.iter().chain(nu).copied());
    let qd = &red.t_inv * rhs;
    reduce(model, data, q, qd.as_slice(), choice, red).expect("reduce");
    reduced_forward_dynamics(model, data, tau, red).expect("reduced forward dynamics");
    red.nu_dot.iter().chain(red.eps.iter()).copied().collect()
}

/// Every derivative of the reduced model at `(q, q̇, τ)` against central differences of
/// [`reduced`] (step `h = 1e-6 · max(1, |x|)` per entry, within 1e-5 of the largest entry:
/// `assert_fd`), for `choice` (fixed at the state before differencing). Returns the analytic
/// derivatives.
fn check_fd(label: &str, model: &DualArmModel, q: &[f64], qd: &[f64], tau: &[f64], choice: &BChoice) -> ReducedDerivatives {
    let n = model.dof();
    let k = n - 6;
    let (mut data, mut red, mut out) = (DualArmData::new(model), Reduction::new(model), ReducedDerivatives::new(model));
    reduced_forward_dynamics_derivatives(model, &mut data, q, qd, tau, choice, &mut red, &mut out).expect("derivatives");
    let fixed = red.choice();
    let a: Vec<f64> = (&data.a_star * DVector::from_column_slice(qd)).iter().copied().collect();
    let nu = red.nu.as_slice().to_vec();
    let (mut fd, mut fr) = (DualArmData::new(model), Reduction::new(model));
    let base = reduced(model, &mut fd, &mut fr, &fixed, q, &a, &nu, tau);
    let size = |rows: std::ops::Range<usize>| base[rows].iter().fold(0.0f64, |s, x| s.max(x.abs()));
    let mut f = |which: usize, x: &[f64]| match which {
        0 => reduced(model, &mut fd, &mut fr, &fixed, x, &a, &nu, tau),
        1 => reduced(model, &mut fd, &mut fr, &fixed, q, &a, x, tau),
        _ => reduced(model, &mut fd, &mut fr, &fixed, q, &a, &nu, x),
    };
    let inputs: [(&str, &[f64], &DMatrix<f64>, &DMatrix<f64>); 3] = [("q", q, &out.dnu_dot_dq, &out.deps_dq), ("ν", &nu, &out.dnu_dot_dnu, &out.deps_dnu), ("τ", tau, &out.dnu_dot_dtau, &out.deps_dtau)];
    for (which, (input, x, dnu, deps)) in inputs.into_iter().enumerate() {
        let diff = central(x, &DMatrix::identity(x.len(), x.len()), |x| f(which, x));
        assert_fd(&format!("{label}: ∂ν̇/∂{input}"), dnu, &diff.rows(0, k).into_owned(), size(0..k));
        assert_fd(&format!("{label}: ∂ε/∂{input}"), deps, &diff.rows(k, 6).into_owned(), size(k..k + 6));
    }
    out
}

/// A B of the `Given` kind: the joint choice's unit rows plus random entries (T stays well
/// conditioned), and a random `Ḃ q̇`.
fn given_b(model: &DualArmModel, q: &[f64], qd: &[f64], seed: u64) -> BChoice {
    let n = model.dof();
    let (mut data, mut red) = (DualArmData::new(model), Reduction::new(model));
    reduce(model, &mut data, q, qd, &BChoice::Joints(None), &mut red).unwrap();
    let mut r = rng(seed);
    let b = red.b.map(|x| x + r.random_range(-0.2..0.2));
    BChoice::Given { b, b_dot_qd: DVector::from_vec(random_vec(&mut r, n - 6, 0.5)) }
}

#[test]
fn reduced_derivatives_match_central_differences_on_closed_states() {
    for kind in ["panda", "ur5"] {
        for c1 in [0.0, 0.4, 1.0] {
            let (model, q0) = dual(kind, c1);
            let n = model.dof();
            let mut r = rng(15);
            let mut data = DualArmData::new(&model);
            for s in 0..2 {
                let (q, qd) = closed_state(&model, &mut data, &q0, &mut r);
                let tau = random_vec(&mut r, n, 20.0);
                for (name, choice) in [("joints", BChoice::Joints(None)), ("object", BChoice::Object(None)), ("given", given_b(&model, &q, &qd, 3 + s))] {
                    check_fd(&format!("{kind} c1={c1} state {s} {name}"), &model, &q, &qd, &tau, &choice);
                }
            }
        }
    }
}

#[test]
fn reduced_derivatives_match_central_differences_off_the_manifold() {
    for (t, (model, q, qd, tau)) in random_pairs().into_iter().enumerate() {
        let label = format!("random pair {t}");
        check_fd(&format!("{label} joints"), &model, &q, &qd, &tau, &BChoice::Joints(None));
        check_fd(&format!("{label} given"), &model, &q, &qd, &tau, &given_b(&model, &q, &qd, 40 + t as u64));
        // The object choice needs six joints on each arm ([A*; G] of rank 12).
        if model.arm(0).dof() >= 6 && model.arm(1).dof() >= 6 {
            check_fd(&format!("{label} object"), &model, &q, &qd, &tau, &BChoice::Object(None));
        }
    }
}

#[test]
fn reduced_derivatives_keep_the_reduced_models_values_and_errors() {
    let mut cases: Vec<_> = random_pairs().into_iter().take(4).collect();
    for kind in ["panda", "ur5"] {
        let (model, q0) = dual(kind, 0.4);
        let mut data = DualArmData::new(&model);
        let (q, qd) = closed_state(&model, &mut data, &q0, &mut rng(21));
        let tau = random_vec(&mut rng(22), model.dof(), 20.0);
        cases.push((model, q, qd, tau));
    }
    for (model, q, qd, tau) in &cases {
        let choices = [BChoice::Joints(None), BChoice::Object(None), given_b(model, q, qd, 7)];
        for choice in choices.iter().filter(|c| !matches!(c, BChoice::Object(_)) || model.arm(0).dof() >= 6 && model.arm(1).dof() >= 6) {
            let (mut data, mut red, mut out) = (DualArmData::new(model), Reduction::new(model), ReducedDerivatives::new(model));
            reduced_forward_dynamics_derivatives(model, &mut data, q, qd, tau, choice, &mut red, &mut out).unwrap();
            let (mut plain, mut pred) = (DualArmData::new(model), Reduction::new(model));
            reduce(model, &mut plain, q, qd, choice, &mut pred).unwrap();
            reduced_forward_dynamics(model, &mut plain, tau, &mut pred).unwrap();
            assert_eq!((&red.nu_dot, &red.eps, &red.nu), (&pred.nu_dot, &pred.eps, &pred.nu));
            assert_eq!((&red.b, &red.t_inv, &red.selection), (&pred.b, &pred.t_inv, &pred.selection));
            // data.derivatives: the full model's, bit for bit.
            let mut full = DualArmData::new(model);
            let d = forward_dynamics_derivatives(model, &mut full, q, qd, tau).unwrap();
            assert_eq!((&data.derivatives.dqdd_dq, &data.derivatives.deps_dtau), (&d.dqdd_dq, &d.deps_dtau));
        }
    }
    // The reduced model's errors: a selection of the wrong size, a singular T.
    let (model, q0) = dual("panda", 0.5);
    let n = model.dof();
    let (mut data, mut red, mut out) = (DualArmData::new(&model), Reduction::new(&model), ReducedDerivatives::new(&model));
    let (qd, tau) = (vec![0.0; n], vec![0.0; n]);
    let short = BChoice::Joints(Some(vec![0, 1, 2]));
    let expected = reduce(&model, &mut data, &q0, &qd, &short, &mut red).unwrap_err();
    assert_eq!(reduced_forward_dynamics_derivatives(&model, &mut data, &q0, &qd, &tau, &short, &mut red, &mut out).unwrap_err(), expected);
    let singular = BChoice::Given { b: DMatrix::zeros(n - 6, n), b_dot_qd: DVector::zeros(n - 6) };
    let expected = reduce(&model, &mut data, &q0, &qd, &singular, &mut red).unwrap_err();
    assert!(matches!(expected, ClosedChainError::TSingular { .. }), "{expected:?}");
    assert_eq!(reduced_forward_dynamics_derivatives(&model, &mut data, &q0, &qd, &tau, &singular, &mut red, &mut out).unwrap_err(), expected);
    // Written for two arms: a chain of three is refused with a typed error.
    let mut r = rng(8);
    let arms: Vec<_> = (0..3).map(|_| random_model(&mut r, 6).0).collect();
    let grasps = vec![chaindyn::SE3::from_xyz_rpy([0.1, 0.0, 0.0], [0.0; 3]), chaindyn::SE3::from_xyz_rpy([-0.1, 0.0, 0.0], [0.0; 3]), chaindyn::SE3::from_xyz_rpy([0.0, 0.1, 0.0], [0.0; 3])];
    let object = RigidObject::new(1.0, nalgebra::Matrix3::identity() * 0.01, grasps).unwrap();
    let three = DualArmModel::from_arms(arms, object, vec![0.3, 0.3, 0.4]).unwrap();
    let n3 = three.dof();
    let (mut data, mut red, mut out) = (DualArmData::new(&three), Reduction::new(&three), ReducedDerivatives::new(&three));
    let z = vec![0.0; n3];
    let e = reduced_forward_dynamics_derivatives(&three, &mut data, &z, &z, &z, &BChoice::Joints(None), &mut red, &mut out).unwrap_err();
    assert_eq!(e, ClosedChainError::NeedsTwoArms { what: "reduced_forward_dynamics_derivatives", got: 3 });
}

#[test]
fn reduced_derivatives_agree_with_the_full_model_along_the_closed_chain() {
    for kind in ["panda", "ur5"] {
        let (model, q0) = dual(kind, 0.3);
        let n = model.dof();
        let k = n - 6;
        let mut r = rng(31);
        let mut data = DualArmData::new(&model);
        for _ in 0..2 {
            let (q, qd) = closed_state(&model, &mut data, &q0, &mut r);
            let tau = random_vec(&mut r, n, 20.0);
            for choice in [BChoice::Joints(None), BChoice::Object(None)] {
                let (mut data, mut red, mut out) = (DualArmData::new(&model), Reduction::new(&model), ReducedDerivatives::new(&model));
                reduced_forward_dynamics_derivatives(&model, &mut data, &q, &qd, &tau, &choice, &mut red, &mut out).unwrap();
                let fixed = red.choice();
                let d = data.derivatives.clone();
                let (b, sigma) = (red.b.clone(), red.sigma().into_owned());
                // τ: ∂ν̇/∂τ = B Ψ, and q̈ = Σ ν̇ + (terms free of τ) gives Σ ∂ν̇/∂τ = Ψ (A* Ψ = 0);
                // ε's are the full model's.
                assert_near("∂ν̇/∂τ − B Ψ", &out.dnu_dot_dtau, &(&b * &d.dqdd_dtau), 1e-12);
                assert_near("Σ ∂ν̇/∂τ − Ψ", &(&sigma * &out.dnu_dot_dtau), &d.dqdd_dtau, 1e-10);
                assert_eq!(out.deps_dtau, d.deps_dtau);
                assert_near("∂ε/∂ν − ∂ε/∂q̇ Σ", &out.deps_dnu, &(&d.deps_dqd * &sigma), 1e-12);
                // q̇ = Σ ν: ∂q̇/∂q = −T⁻¹ ∂T q̇ and the tangent directions δq = Σ e_j with
                // δq̇ = ∂q̇/∂q δq keep the state consistent (A* q̇ = 0) and ν fixed (B q̇ = ν),
                // to first order: central differences of A*(q) q̇ and B(q) q̇ along them vanish.
                let dqd = &out.dqd_dq * &sigma;
                let tangent = DMatrix::from_fn(2 * n, k, |i, j| if i < n { sigma[(i, j)] } else { dqd[(i - n, j)] });
                let x: Vec<f64> = q.iter().chain(&qd).copied().collect();
                let (mut fd, mut fr) = (DualArmData::new(&model), Reduction::new(&model));
                let both = central(&x, &tangent, |x| {
                    reduce(&model, &mut fd, &x[..n], &x[n..], &fixed, &mut fr).unwrap();
                    (&fd.a_star * DVector::from_column_slice(&x[n..])).iter().chain(fr.nu.iter()).copied().collect()
                });
                assert_near("δ(A* q̇) along the tangent", &both.rows(0, 6).into_owned(), &DMatrix::zeros(6, k), 1e-8);
                assert_near("δν along the tangent", &both.rows(6, k).into_owned(), &DMatrix::zeros(k, k), 1e-8);
                // On the closed chain Π A* q̇ = 0, so ∂q̇/∂q = −T⁻¹ ∂T Σ ν = ∂Σ/∂q ν: the same
                // as ∂(Σ ν)/∂q by differences of Σ(q) at fixed ν.
                let nu = red.nu.clone();
                let x = q.clone();
                let dsig = central(&x, &DMatrix::identity(n, n), |x| {
                    reduce(&model, &mut fd, x, &qd, &fixed, &mut fr).unwrap();
                    (fr.sigma() * &nu).iter().copied().collect()
                });
                assert_fd("∂(Σ ν)/∂q", &out.dqd_dq, &dsig, qd.iter().fold(0.0f64, |a, v| a.max(v.abs())));
                // The full model's derivatives along the tangent directions: at fixed q̇,
                // ∂ν̇/∂q̇ = B ∂q̈/∂q̇ + ∂(Ḃ q̇)/∂q̇ and ∂ν̇/∂q = ∂(B q̈)/∂q + ∂(Ḃ q̇)/∂q. B's unit rows
                // (all of the joint choice's, R's of the object choice) are constant with
                // Ḃ = 0 there, so on those rows ∂ν̇/∂ν = B ∂q̈/∂q̇ Σ and
                // ∂ν̇/∂q Σ = B (∂q̈/∂q + ∂q̈/∂q̇ ∂q̇/∂q) Σ.
                let unit = if red.kind == chaindyn::closed_chain::reduction::ReductionKind::Joints { 0 } else { 6 };
                let rows = |m: &DMatrix<f64>| m.rows(unit, k - unit).into_owned();
                assert_near("∂ν̇/∂ν − B ∂q̈/∂q̇ Σ (unit rows)", &rows(&out.dnu_dot_dnu), &rows(&(&b * &d.dqdd_dqd * &sigma)), 1e-10);
                let full = &b * (&d.dqdd_dq + &d.dqdd_dqd * &out.dqd_dq) * &sigma;
                assert_near("∂ν̇/∂q Σ − B (∂q̈/∂q + ∂q̈/∂q̇ ∂q̇/∂q) Σ (unit rows)", &rows(&(&out.dnu_dot_dq * &sigma)), &rows(&full), 1e-10);
            }
        }
    }
}
