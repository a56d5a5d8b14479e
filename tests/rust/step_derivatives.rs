//! The Jacobians of one closed-chain simulation step (`Simulation::step_derivatives`,
//! docs/derivatives.md §8): the state it reaches bit for bit the simulator's step under the same
//! torque; `∂x_{k+1}/∂x_k` and `∂x_{k+1}/∂u` against central differences of that same step
//! (both integrators, the Panda and UR5 pairs and the shipped two-Panda box, closed states and
//! random closed states, damping and a clipped torque); the linear prediction of a perturbed
//! step second-order accurate; no allocation per call.

use crate::alloc::allocations;
use crate::common::*;
use chaindyn::closed_chain::{ClosedChainError, DualArmModel};
use chaindyn::sim::{Controller, Integrator, SimOptions, Simulation, StepDerivatives};
use chaindyn::Vec6;
use nalgebra::{DMatrix, DVector};
use rand::Rng;

/// A controller that holds one torque: the open-loop step of the Jacobians.
struct Held(DVector<f64>);

impl Controller for Held {
    fn torque(&mut self, _: f64, _: &[f64], _: &[f64], _: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        Ok(&self.0)
    }
}

fn held(tau: &[f64]) -> Held {
    Held(DVector::from_column_slice(tau))
}

/// The finite-difference step of an input value `x`: `h = 1e-6 · max(1, |x|)`. The central
/// difference's truncation error is O(h²) relative; its rounding error about ε |x_{k+1}| / h
/// (1e-10); the projection ends each perturbed step within its tolerance (1e-12), which adds
/// at most 1e-12 / h = 1e-6 of an entry of size 1 (the identity-like blocks of ∂x/∂x).
fn step(x: f64) -> f64 {
    1e-6 * x.abs().max(1.0)
}

/// `max |a − fd| ≤ 1e-5 · max |fd| + 1e-9`: within 1e-5 of the largest entry, with a floor for
/// the difference's own rounding where a whole matrix is nearly zero.
#[track_caller]
fn assert_fd(what: &str, a: &DMatrix<f64>, fd: &DMatrix<f64>) {
    assert_eq!(a.shape(), fd.shape(), "{what}: shapes differ");
    let scale = fd.amax();
    let err = (a - fd).amax();
    assert!(err <= 1e-5 * scale + 1e-9, "{what}: error {err:.3e} exceeds 1e-5 × {scale:.3e}");
}

/// `x_{k+1}` stacked: `(q, q̇)`.
fn next(ws: &StepDerivatives) -> Vec<f64> {
    ws.q.iter().chain(&ws.qd).copied().collect()
}

/// Central differences of the step with respect to every entry of `x = (q, q̇)` and of `u`.
fn central(sim: &Simulation<Held>, q: &[f64], qd: &[f64], u: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = q.len();
    let mut ws = StepDerivatives::new(sim.plant());
    let z: Vec<f64> = q.iter().chain(qd).chain(u).copied().collect();
    let mut out = DMatrix::zeros(2 * n, 3 * n);
    for j in 0..3 * n {
        let h = step(z[j]);
        let mut f = |sign: f64| {
            let mut zz = z.clone();
            zz[j] += sign * h;
            sim.step_derivatives_at(&zz[..n], &zz[n..2 * n], &zz[2 * n..], &mut ws).expect("perturbed step");
            next(&ws)
        };
        let (fp, fm) = (f(1.0), f(-1.0));
        for i in 0..2 * n {
            out[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    (out.columns(0, 2 * n).into_owned(), out.columns(2 * n, n).into_owned())
}

/// The plants and the closed states of the checks: the Panda and UR5 pairs at their nominal
/// closed configuration (at rest) and at two random closed states each, and the shipped
/// two-Panda box at rest and at a random closed state.
fn cases() -> Vec<(String, DualArmModel, Vec<f64>, Vec<f64>)> {
    let mut out = Vec::new();
    let mut r = rng(21);
    for kind in ["panda", "ur5", "box"] {
        let (model, q0) = if kind == "box" { two_pandas_box(0.5) } else { dual(kind, 0.4) };
        let mut data = chaindyn::closed_chain::DualArmData::new(&model);
        let mut q = q0.clone();
        chaindyn::closed_chain::project_configuration(&model, &mut data, &mut q, 1e-13, 100).expect("closes");
        out.push((format!("{kind} at rest"), model.clone(), q, vec![0.0; model.dof()]));
        for s in 0..if kind == "box" { 1 } else { 2 } {
            let (q, qd) = closed_state(&model, &mut data, &q0, &mut r);
            out.push((format!("{kind} random {s}"), model.clone(), q, qd));
        }
    }
    out
}

fn options(integrator: Integrator, damped: bool, n: usize) -> SimOptions {
    SimOptions { integrator, damping: if damped { Some(vec![0.4; n]) } else { None }, ..SimOptions::default() }
}

#[test]
fn step_jacobians_match_central_differences() {
    let mut r = rng(22);
    for (label, model, q, qd) in cases() {
        let n = model.dof();
        for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
            for damped in [false, true] {
                let u = random_vec(&mut r, n, 5.0);
                let sim = Simulation::new(model.clone(), held(&u), options(integrator, damped, n), &q, &qd).unwrap();
                let mut ws = StepDerivatives::new(&model);
                sim.step_derivatives_at(&q, &qd, &u, &mut ws).unwrap();
                let (fx, fu) = central(&sim, &q, &qd, &u);
                let what = format!("{label}, {integrator:?}, damped {damped}");
                assert_fd(&format!("{what}: ∂x/∂x"), &ws.dx_dx, &fx);
                assert_fd(&format!("{what}: ∂x/∂u"), &ws.dx_du, &fu);
            }
        }
    }
}

#[test]
fn step_jacobians_zero_a_clipped_torque() {
    let (model, q0) = dual("panda", 0.4);
    let n = model.dof();
    let mut data = chaindyn::closed_chain::DualArmData::new(&model);
    let (q, qd) = closed_state(&model, &mut data, &q0, &mut rng(23));
    let mut u = random_vec(&mut rng(24), n, 5.0);
    // Beyond the effort limits of joint 2 (87 N·m) and joint 12 (12 N·m).
    u[1] = 200.0;
    u[11] = -50.0;
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let sim = Simulation::new(model.clone(), held(&u), options(integrator, false, n), &q, &qd).unwrap();
        let mut ws = StepDerivatives::new(&model);
        sim.step_derivatives_at(&q, &qd, &u, &mut ws).unwrap();
        for j in [1, 11] {
            assert!(ws.dx_du.column(j).iter().all(|&v| v == 0.0), "{integrator:?}: column {j} of ∂x/∂u not zero");
        }
        assert!(ws.dx_du.column(0).amax() > 0.0);
        let (fx, fu) = central(&sim, &q, &qd, &u);
        assert_fd(&format!("{integrator:?} clipped: ∂x/∂x"), &ws.dx_dx, &fx);
        assert_fd(&format!("{integrator:?} clipped: ∂x/∂u"), &ws.dx_du, &fu);
    }
}

#[test]
fn step_derivatives_reach_the_simulators_state_bit_for_bit() {
    let mut r = rng(25);
    for (label, model, q, qd) in cases() {
        let n = model.dof();
        for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
            for damped in [false, true] {
                let mut u = random_vec(&mut r, n, 5.0);
                u[3] = 500.0; // clipped
                let mut sim = Simulation::new(model.clone(), held(&u), options(integrator, damped, n), &q, &qd).unwrap();
                let mut ws = StepDerivatives::new(&model);
                for k in 0..4 {
                    let (t, q, qd) = (sim.time(), sim.q().to_vec(), sim.qd().to_vec());
                    sim.step_derivatives(&u, &mut ws).unwrap();
                    // The call changes nothing of the simulation.
                    assert_eq!((sim.time(), sim.q(), sim.qd()), (t, &q[..], &qd[..]));
                    sim.step().unwrap();
                    let what = format!("{label}, {integrator:?}, damped {damped}, step {k}");
                    assert_eq!(sim.q(), &ws.q[..], "{what}: q");
                    assert_eq!(sim.qd(), &ws.qd[..], "{what}: q̇");
                }
            }
        }
    }
}

/// `‖Φ(x + δ) − Φ(x) − J δ‖` for a direction δ of (q, q̇, u).
fn residual(sim: &Simulation<Held>, z: &[f64], ws: &mut StepDerivatives, base: &[f64], jac: &DMatrix<f64>, delta: &DVector<f64>) -> f64 {
    let n = sim.plant().dof();
    let zz: Vec<f64> = z.iter().zip(delta.iter()).map(|(a, b)| a + b).collect();
    sim.step_derivatives_at(&zz[..n], &zz[n..2 * n], &zz[2 * n..], ws).unwrap();
    let moved = DVector::from_vec(next(ws));
    let pred = DVector::from_column_slice(base) + jac * delta;
    (moved - pred).norm()
}

#[test]
fn step_jacobian_predicts_a_perturbed_step_to_second_order() {
    // The projection's tolerance is tightened to 1e-14 here: each projected step sits within it
    // of the manifold, an offset that does not shrink with δ (with the default 1e-12 it can be
    // as large as the second-order term at ‖δ‖ = 1e-6, which is about 1e-12).
    let mut r = rng(26);
    for (label, model, q, qd) in cases().into_iter().filter(|c| c.0.contains("random")) {
        let n = model.dof();
        for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
            let u = random_vec(&mut r, n, 5.0);
            let opts = SimOptions { projection_tol: 1e-14, ..options(integrator, true, n) };
            let sim = Simulation::new(model.clone(), held(&u), opts, &q, &qd).unwrap();
            let mut ws = StepDerivatives::new(&model);
            sim.step_derivatives_at(&q, &qd, &u, &mut ws).unwrap();
            let base = next(&ws);
            let mut jac = DMatrix::zeros(2 * n, 3 * n);
            jac.columns_mut(0, 2 * n).copy_from(&ws.dx_dx);
            jac.columns_mut(2 * n, n).copy_from(&ws.dx_du);
            let z: Vec<f64> = q.iter().chain(&qd).chain(&u).copied().collect();
            for d in 0..3 {
                let dir = DVector::from_fn(3 * n, |_, _| r.random_range(-1.0..1.0)).normalize();
                let r1 = residual(&sim, &z, &mut ws, &base, &jac, &(&dir * 1e-6));
                let r2 = residual(&sim, &z, &mut ws, &base, &jac, &(&dir * 5e-7));
                let ratio = r1 / r2;
                assert!((3.0..=5.0).contains(&ratio), "{label}, {integrator:?}, direction {d}: residuals {r1:.3e}, {r2:.3e}, ratio {ratio:.3}");
            }
        }
    }
}

#[test]
fn step_derivatives_allocate_nothing() {
    let (model, q) = two_pandas_box(0.5);
    let n = model.dof();
    let u = random_vec(&mut rng(27), n, 5.0);
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let sim = Simulation::new(model.clone(), held(&u), options(integrator, true, n), &q, &vec![0.0; n]).unwrap();
        let mut ws = StepDerivatives::new(&model);
        sim.step_derivatives(&u, &mut ws).unwrap();
        let count = allocations(|| sim.step_derivatives(&u, &mut ws).unwrap());
        assert_eq!(count, 0, "{integrator:?}: step_derivatives allocated {count} times");
    }
}

#[test]
fn batched_step_derivatives_are_the_single_calls_bit_for_bit() {
    use chaindyn::batch::{self, StepDerivativesOut};
    let (model, q0) = dual("ur5", 0.4);
    let n = model.dof();
    let mut data = chaindyn::closed_chain::DualArmData::new(&model);
    let mut r = rng(28);
    let b = 5;
    let (mut q, mut qd, mut u) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..b {
        let (qi, qdi) = closed_state(&model, &mut data, &q0, &mut r);
        q.extend(qi);
        qd.extend(qdi);
        u.extend(random_vec(&mut r, n, 5.0));
    }
    // Row 3 cannot be stepped: the error names it.
    let mut bad = u.clone();
    bad[3 * n + 2] = f64::NAN;
    let sim = Simulation::new(model.clone(), held(&u[..n]), options(Integrator::Rk4, true, n), &q[..n], &qd[..n]).unwrap();
    let mut ws = StepDerivatives::new(&model);
    for threads in [1, 3] {
        let (mut oq, mut oqd, mut ox, mut ou) = (vec![0.0; b * n], vec![0.0; b * n], vec![0.0; b * 4 * n * n], vec![0.0; b * 2 * n * n]);
        let k = std::num::NonZeroUsize::new(threads);
        batch::with_threads(k, || batch::step_derivatives(&sim, &q, &qd, &u, StepDerivativesOut { q: &mut oq, qd: &mut oqd, dx_dx: &mut ox, dx_du: &mut ou })).unwrap().unwrap();
        for i in 0..b {
            let rg = i * n..(i + 1) * n;
            sim.step_derivatives_at(&q[rg.clone()], &qd[rg.clone()], &u[rg.clone()], &mut ws).unwrap();
            assert_eq!(&oq[rg.clone()], &ws.q[..]);
            assert_eq!(&oqd[rg], &ws.qd[..]);
            let fx = DMatrix::from_row_slice(2 * n, 2 * n, &ox[i * 4 * n * n..(i + 1) * 4 * n * n]);
            let fu = DMatrix::from_row_slice(2 * n, n, &ou[i * 2 * n * n..(i + 1) * 2 * n * n]);
            assert_eq!((fx, fu), (ws.dx_dx.clone(), ws.dx_du.clone()), "row {i}, {threads} threads");
        }
        let err = batch::with_threads(k, || batch::step_derivatives(&sim, &q, &qd, &bad, StepDerivativesOut { q: &mut oq, qd: &mut oqd, dx_dx: &mut ox, dx_du: &mut ou })).unwrap().unwrap_err();
        assert_eq!(err.row, 3);
    }
}

#[test]
fn step_derivatives_follow_a_controlled_run_bit_for_bit() {
    // The default lift under the decoupled controller: at each state, the open-loop step with
    // the torque the controller commands there (the evaluation's, before clipping) reaches the
    // simulator's next state, and the plant's c1 is the one the controller set.
    let (model, q) = two_pandas_box(0.5);
    let n = model.dof();
    let ctrl = chaindyn::scenarios::lift_controller(&model, &q).unwrap();
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let mut sim = Simulation::new(model.clone(), ctrl.clone(), options(integrator, false, n), &q, &vec![0.0; n]).unwrap();
        let mut ws = StepDerivatives::new(&model);
        for k in 0..30 {
            sim.record_state().unwrap();
            let tau = sim.state().evaluation.expect("evaluated").tau_commanded;
            sim.step_derivatives(&tau, &mut ws).unwrap();
            sim.step().unwrap();
            assert_eq!((sim.q(), sim.qd()), (&ws.q[..], &ws.qd[..]), "{integrator:?}, step {k}");
        }
    }
}
