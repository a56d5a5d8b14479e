//! The exact derivatives of the decoupled law's torque (`DecoupledController::torque_derivatives`)
//! and of one closed-loop step with it attached (`Simulation::controlled_step_derivatives`,
//! docs/derivatives.md §11): the torque bit for bit the controller's; `∂τ/∂(q, q̇, r, I)` and
//! `∂x_{k+1}/∂(x_k, r, I)` against central differences of the controller itself (a clone per
//! evaluation, so its run state is the one the call starts from) and of the simulator's step
//! under its torque, on the two-Panda lift mid-run (measured wrenches, a nonzero integral, its
//! increment at the call) and at random closed states of the Panda and UR5 pairs, both
//! pseudovelocity choices, with damping compensation; the linear prediction of a perturbed
//! closed-loop step second-order accurate; the refusals; no allocation per call.

use crate::alloc::allocations;
use crate::common::*;
use chaindyn::closed_chain::{ClosedChainError, DualArmData, DualArmModel};
use chaindyn::control::{ControllerDerivatives, DecoupledController, ForceObjective, ForcePolicy, InternalForcePolicy, MotionReduction, PoseReference, PoseSample, WrenchReference, POSE_INPUTS};
use chaindyn::sim::{ControlledStepDerivatives, Integrator, SimError, SimOptions, Simulation, StepDerivatives};
use chaindyn::spatial::{axis_angle, SE3};
use chaindyn::Vec6;
use nalgebra::{DMatrix, DVector, Vector3};
use rand::Rng;

/// The central-difference step of an input value `x`: `h = 1e-6 · max(1, |x|)` (truncation
/// O(h²) relative, rounding about 1e-10 of the torque's size over h; the perturbed steps'
/// projections end within 1e-12, at most 1e-6 of an identity-like entry).
fn step(x: f64) -> f64 {
    1e-6 * x.abs().max(1.0)
}

/// `max |a − fd| ≤ 1e-5 · max |fd| + 1e-9`.
#[track_caller]
fn assert_fd(what: &str, a: &DMatrix<f64>, fd: &DMatrix<f64>) {
    assert_eq!(a.shape(), fd.shape(), "{what}: shapes differ");
    let scale = fd.amax();
    let err = (a - fd).amax();
    assert!(err <= 1e-5 * scale + 1e-9, "{what}: error {err:.3e} exceeds 1e-5 × {scale:.3e}");
    eprintln!("{what}: max error {err:.2e}, largest entry {scale:.2e} ({:.1e} relative)", err / scale.max(1e-300));
}

/// A call of the controller: time, state, wrist wrenches.
struct Call {
    t: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    sensors: Option<Vec<Vec6>>,
}

/// The torque of `ctrl` (a clone: its run state untouched) at the call, with `(q, q̇)` given.
fn torque(ctrl: &DecoupledController, call: &Call, q: &[f64], qd: &[f64]) -> Vec<f64> {
    let mut c = ctrl.clone();
    c.torque_measured(call.t, q, qd, call.sensors.as_deref()).unwrap().as_slice().to_vec()
}

/// Central differences of `f` over every entry of `z` (columns), `rows` outputs.
fn central(z: &[f64], rows: usize, mut f: impl FnMut(&[f64]) -> Vec<f64>) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(rows, z.len());
    for j in 0..z.len() {
        let h = step(z[j]);
        let mut zz = z.to_vec();
        zz[j] = z[j] + h;
        let fp = f(&zz);
        zz[j] = z[j] - h;
        let fm = f(&zz);
        for i in 0..rows {
            out[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    out
}

/// `exp([v]×)`.
fn exp3(v: &Vector3<f64>) -> nalgebra::Matrix3<f64> {
    let angle = v.norm();
    if angle == 0.0 { nalgebra::Matrix3::identity() } else { axis_angle(&(v / angle), angle) }
}

/// The pose sample perturbed by the reference inputs' first 18 entries `d`
/// (`p_d + d₀..₃`, `exp([d₃..₆]×) R_d`, `v_d + d₆..₁₂`, `a_d + d₁₂..₁₈`).
fn perturbed(s: &PoseSample, d: &[f64]) -> PoseSample {
    let mut out = s.clone();
    out.pose = SE3::new(exp3(&Vector3::new(d[3], d[4], d[5])) * s.pose.rotation, s.pose.translation + Vector3::new(d[0], d[1], d[2]));
    for a in 0..6 {
        out.twist[a] += d[6 + a];
        out.accel[a] += d[12 + a];
    }
    out
}

/// `∂τ/∂(q, q̇, r, I)` of the law at `call` against central differences of the controller.
fn check_torque(label: &str, ctrl: &DecoupledController, call: &Call) {
    let n = call.q.len();
    let mut ws = ControllerDerivatives::new(ctrl);
    ctrl.torque_derivatives(call.t, &call.q, &call.qd, call.sensors.as_deref(), &mut ws).unwrap();
    assert_eq!(ws.tau.as_slice(), &torque(ctrl, call, &call.q, &call.qd)[..], "{label}: the torque is the controller's, bit for bit");
    let x: Vec<f64> = call.q.iter().chain(&call.qd).copied().collect();
    let fx = central(&x, n, |x| torque(ctrl, call, &x[..n], &x[n..]));
    assert_fd(&format!("{label}: ∂τ/∂q"), &ws.dtau_dq, &fx.columns(0, n).into_owned());
    assert_fd(&format!("{label}: ∂τ/∂q̇"), &ws.dtau_dqd, &fx.columns(n, n).into_owned());
    // The pose sample's entries, through the law with the sample given (the same call, bit for
    // bit, at the unperturbed sample), and ε_d's through the controller's reference.
    let sample = ctrl.pose.sample(call.t);
    let eps = ctrl.eps_ref.sample(call.t);
    let mut other = ControllerDerivatives::new(ctrl);
    ctrl.torque_derivatives_with(call.t, &call.q, &call.qd, call.sensors.as_deref(), &sample, &eps, &mut other).unwrap();
    assert_eq!(other.tau, ws.tau, "{label}: the sampled references give the same call");
    let fr = central(&[0.0; 18], n, |d| {
        ctrl.torque_derivatives_with(call.t, &call.q, &call.qd, call.sensors.as_deref(), &perturbed(&sample, d), &eps, &mut other).unwrap();
        other.tau.as_slice().to_vec()
    });
    assert_fd(&format!("{label}: ∂τ/∂(p_d, θ_d, v_d, a_d)"), &ws.dtau_dref.columns(0, 18).into_owned(), &fr);
    let fe = central(eps.as_slice(), n, |e| {
        let mut c = ctrl.clone();
        c.eps_ref = WrenchReference::Constant(Vec6::from_column_slice(e));
        torque(&c, call, &call.q, &call.qd)
    });
    assert_fd(&format!("{label}: ∂τ/∂ε_d"), &ws.dtau_dref.columns(18, 6).into_owned(), &fe);
    let (integral, last) = ctrl.integral_state();
    let fi = central(integral.as_slice(), n, |i| {
        let mut c = ctrl.clone();
        c.set_integral_state(Vec6::from_column_slice(i), last);
        torque(&c, call, &call.q, &call.qd)
    });
    assert_fd(&format!("{label}: ∂τ/∂I"), &ws.dtau_dintegral, &fi);
}

/// The closed-loop step `x_{k+1}(x_k)` at `call`: the controller's torque, then the simulator's
/// step under it.
fn closed_loop(sim: &Simulation<DecoupledController>, ctrl: &DecoupledController, call: &Call, x: &[f64], ws: &mut StepDerivatives) -> Vec<f64> {
    let n = call.q.len();
    let tau = torque(ctrl, call, &x[..n], &x[n..]);
    sim.step_derivatives_at(&x[..n], &x[n..], &tau, ws).unwrap();
    ws.q.iter().chain(&ws.qd).copied().collect()
}

/// `∂x_{k+1}/∂(x_k, ε_d, I)` against central differences of the closed-loop step.
fn check_step(label: &str, sim: &Simulation<DecoupledController>, call: &Call) {
    let n = call.q.len();
    let ctrl = &sim.controller;
    let mut ws = ControlledStepDerivatives::new(sim.plant(), ctrl);
    sim.controlled_step_derivatives_at(ctrl, &call.q, &call.qd, call.sensors.as_deref(), &mut ws).unwrap();
    let mut step_ws = StepDerivatives::new(sim.plant());
    let x: Vec<f64> = call.q.iter().chain(&call.qd).copied().collect();
    let fx = central(&x, 2 * n, |x| closed_loop(sim, ctrl, call, x, &mut step_ws));
    assert_fd(&format!("{label}: closed-loop ∂x₊/∂x"), &ws.dx_dx, &fx);
    let eps = ctrl.eps_ref.sample(call.t);
    let fe = central(eps.as_slice(), 2 * n, |e| {
        let mut c = ctrl.clone();
        c.eps_ref = WrenchReference::Constant(Vec6::from_column_slice(e));
        closed_loop(sim, &c, call, &x, &mut step_ws)
    });
    assert_fd(&format!("{label}: ∂x₊/∂ε_d"), &ws.dx_dref.columns(18, 6).into_owned(), &fe);
    let (integral, last) = ctrl.integral_state();
    let fi = central(integral.as_slice(), 2 * n, |i| {
        let mut c = ctrl.clone();
        c.set_integral_state(Vec6::from_column_slice(i), last);
        closed_loop(sim, &c, call, &x, &mut step_ws)
    });
    assert_fd(&format!("{label}: ∂x₊/∂I"), &ws.dx_dintegral, &fi);
    // The pose sample's entries, through the law with the sample given.
    let sample = ctrl.pose.sample(call.t);
    let mut law = ControllerDerivatives::new(ctrl);
    let fr = central(&[0.0; 18], 2 * n, |d| {
        ctrl.torque_derivatives_with(call.t, &call.q, &call.qd, call.sensors.as_deref(), &perturbed(&sample, d), &eps, &mut law).unwrap();
        sim.step_derivatives_at(&call.q, &call.qd, law.tau.as_slice(), &mut step_ws).unwrap();
        step_ws.q.iter().chain(&step_ws.qd).copied().collect()
    });
    assert_fd(&format!("{label}: ∂x₊/∂(p_d, θ_d, v_d, a_d)"), &ws.dx_dref.columns(0, 18).into_owned(), &fr);
}

fn options(integrator: Integrator, n: usize) -> SimOptions {
    SimOptions { integrator, damping: Some(vec![0.3; n]), ..SimOptions::default() }
}

/// The two-Panda lift after `steps` steps of the simulator: the state the next step starts
/// from, with the wrist wrenches it is given.
fn lift(integrator: Integrator, steps: usize, kind: MotionReduction) -> (Simulation<DecoupledController>, Call) {
    let (model, q0) = two_pandas_box(0.5);
    let n = model.dof();
    let mut ctrl = chaindyn::scenarios::lift_controller(&model, &q0).unwrap();
    if kind == MotionReduction::Joints {
        let mut other = DecoupledController::new(model.clone(), kind, &q0).unwrap();
        other.eps_ref = ctrl.eps_ref.clone();
        ctrl = other;
    }
    ctrl.gains.ki = Vec6::repeat(40.0);
    ctrl.set_damping_compensation(Some(vec![0.3; n])).unwrap();
    let mut sim = Simulation::new(model, ctrl, options(integrator, n), &q0, &vec![0.0; n]).unwrap();
    for _ in 0..steps {
        sim.step().unwrap();
    }
    let state = sim.state();
    let call = Call { t: sim.time(), q: sim.q().to_vec(), qd: sim.qd().to_vec(), sensors: state.sensors.map(|s| s.to_vec()) };
    (sim, call)
}

#[test]
fn the_laws_torque_derivatives_match_central_differences_on_the_lift() {
    for kind in [MotionReduction::Object, MotionReduction::Joints] {
        let (sim, call) = lift(Integrator::Rk4, 150, kind);
        assert!(call.sensors.is_some() && sim.controller.integral_state().0.norm() > 0.0, "mid-run: measured wrenches and an integral");
        check_torque(&format!("lift {kind:?} at t = {}", call.t), &sim.controller, &call);
    }
}

#[test]
fn the_laws_torque_derivatives_match_central_differences_at_random_states() {
    let mut r = rng(71);
    for kind in ["panda", "ur5"] {
        let (model, q0) = dual(kind, 0.4);
        let n = model.dof();
        let mut data = DualArmData::new(&model);
        for (s, reduction) in [MotionReduction::Object, MotionReduction::Joints].into_iter().enumerate() {
            let (q, qd) = closed_state(&model, &mut data, &q0, &mut r);
            let mut ctrl = DecoupledController::new(model.clone(), reduction, &q0).unwrap();
            let centre = SE3::new(exp3(&Vector3::new(0.1, -0.2, 0.05)), Vector3::new(0.05, 0.02, 0.55));
            ctrl.pose = PoseReference::Sinusoid { center: centre, amplitude: Vec6::new(0.05, 0.02, 0.04, 0.2, 0.1, -0.15), frequency: 0.7, phase: 0.3 };
            ctrl.eps_ref = WrenchReference::Constant(Vec6::from_column_slice(&random_vec(&mut r, 6, 10.0)));
            ctrl.gains.ki = Vec6::repeat(30.0);
            ctrl.set_damping_compensation(Some(vec![0.2; n])).unwrap();
            // A first measured call starts the integral; the checked call adds its increment.
            let f = [Vec6::from_column_slice(&random_vec(&mut r, 6, 15.0)), Vec6::from_column_slice(&random_vec(&mut r, 6, 15.0))];
            ctrl.torque_measured(0.2, &q, &qd, Some(&f)).unwrap();
            ctrl.set_integral_state(Vec6::from_column_slice(&random_vec(&mut r, 6, 0.5)), Some(0.2));
            let call = Call { t: 0.25, q, qd, sensors: Some(f.to_vec()) };
            check_torque(&format!("{kind} random {s} {reduction:?}"), &ctrl, &call);
            // And without measured wrenches (no increment).
            let call = Call { sensors: None, ..call };
            check_torque(&format!("{kind} random {s} {reduction:?}, not measured"), &ctrl, &call);
        }
    }
}

#[test]
fn closed_loop_step_jacobians_match_central_differences_on_the_lift() {
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let (sim, call) = lift(integrator, 150, MotionReduction::Object);
        check_step(&format!("lift {integrator:?}"), &sim, &call);
    }
    let (sim, call) = lift(Integrator::Rk4, 40, MotionReduction::Joints);
    check_step("lift Joints", &sim, &call);
}

#[test]
fn the_current_state_form_is_the_explicit_one_and_changes_nothing() {
    let (mut sim, call) = lift(Integrator::Rk4, 60, MotionReduction::Object);
    let mut a = ControlledStepDerivatives::new(sim.plant(), &sim.controller);
    let mut b = ControlledStepDerivatives::new(sim.plant(), &sim.controller);
    let before = (sim.time(), sim.q().to_vec(), sim.qd().to_vec(), sim.controller.integral_state());
    sim.controlled_step_derivatives(&mut a).unwrap();
    sim.controlled_step_derivatives_at(&sim.controller, &call.q, &call.qd, call.sensors.as_deref(), &mut b).unwrap();
    assert_eq!(a.dx_dx, b.dx_dx);
    assert_eq!(a.dx_dref, b.dx_dref);
    assert_eq!((sim.time(), sim.q().to_vec(), sim.qd().to_vec(), sim.controller.integral_state()), before);
    // The state it reaches is the simulator's step, bit for bit.
    sim.step().unwrap();
    assert_eq!(sim.q(), &a.step.q[..]);
    assert_eq!(sim.qd(), &a.step.qd[..]);
    // An evaluated state (its integral increment taken) is refused; after a step it is not.
    sim.record_state().unwrap();
    let err = sim.controlled_step_derivatives(&mut a).unwrap_err();
    assert!(matches!(err, SimError::ClosedChain { source: ClosedChainError::NoDerivatives { .. }, .. }), "{err}");
    sim.step().unwrap();
    sim.controlled_step_derivatives(&mut a).unwrap();
}

#[test]
fn refusals_are_typed() {
    let (model, q0) = two_pandas_box(0.5);
    let n = model.dof();
    let mut ctrl = chaindyn::scenarios::lift_controller(&model, &q0).unwrap();
    ctrl.set_force_policy(ForcePolicy { internal: InternalForcePolicy::Friction { margin: 0.1, objective: ForceObjective::Squeeze, reference_weight: 0.0 }, ..ForcePolicy::default() }).unwrap();
    let mut ws = ControllerDerivatives::new(&ctrl);
    let err = ctrl.torque_derivatives(0.0, &q0, &vec![0.0; n], None, &mut ws).unwrap_err();
    assert!(matches!(err, ClosedChainError::NoDerivatives { .. }), "{err}");
    let zero = chaindyn::sim::ZeroTorque::new(n);
    let sim = Simulation::new(model.clone(), zero, SimOptions::default(), &q0, &vec![0.0; n]).unwrap();
    let plain = DecoupledController::new(model.clone(), MotionReduction::Object, &q0).unwrap();
    let mut ws = ControlledStepDerivatives::new(&model, &plain);
    let err = sim.controlled_step_derivatives(&mut ws).unwrap_err();
    assert!(matches!(err, SimError::ClosedChain { source: ClosedChainError::NoDerivatives { .. }, .. }), "{err}");
}

/// `‖x₊(x + δ) − x₊(x) − J δ‖` of the closed-loop step.
fn residual(sim: &Simulation<DecoupledController>, call: &Call, x: &[f64], base: &[f64], jac: &DMatrix<f64>, delta: &DVector<f64>, ws: &mut StepDerivatives) -> f64 {
    let xx: Vec<f64> = x.iter().zip(delta.iter()).map(|(a, b)| a + b).collect();
    let moved = DVector::from_vec(closed_loop(sim, &sim.controller, call, &xx, ws));
    (moved - (DVector::from_column_slice(base) + jac * delta)).norm()
}

#[test]
fn closed_loop_step_jacobian_predicts_a_perturbed_step_to_second_order() {
    // Projection tolerance 1e-14 (as the open-loop check): its offset does not shrink with δ.
    let (model, q0) = two_pandas_box(0.5);
    let n = model.dof();
    let mut ctrl = chaindyn::scenarios::lift_controller(&model, &q0).unwrap();
    ctrl.gains.ki = Vec6::repeat(40.0);
    let opts = SimOptions { projection_tol: 1e-14, ..options(Integrator::Rk4, n) };
    let mut sim = Simulation::new(model, ctrl, opts, &q0, &vec![0.0; n]).unwrap();
    for _ in 0..120 {
        sim.step().unwrap();
    }
    let call = Call { t: sim.time(), q: sim.q().to_vec(), qd: sim.qd().to_vec(), sensors: sim.state().sensors.map(|s| s.to_vec()) };
    let mut ws = ControlledStepDerivatives::new(sim.plant(), &sim.controller);
    sim.controlled_step_derivatives(&mut ws).unwrap();
    let base: Vec<f64> = ws.step.q.iter().chain(&ws.step.qd).copied().collect();
    let x: Vec<f64> = call.q.iter().chain(&call.qd).copied().collect();
    let mut step_ws = StepDerivatives::new(sim.plant());
    let mut r = rng(72);
    for _ in 0..3 {
        let dir = DVector::from_fn(2 * n, |_, _| r.random_range(-1.0..1.0)).normalize();
        let r1 = residual(&sim, &call, &x, &base, &ws.dx_dx, &(&dir * 1e-4), &mut step_ws);
        let r2 = residual(&sim, &call, &x, &base, &ws.dx_dx, &(&dir * 5e-5), &mut step_ws);
        let ratio = r1 / r2;
        eprintln!("closed-loop residual {r1:.3e} → {r2:.3e} (ratio {ratio:.2})");
        assert!((3.0..5.0).contains(&ratio), "residual ratio {ratio} (residuals {r1:.3e}, {r2:.3e}): not second order");
    }
}

#[test]
fn controlled_step_derivatives_allocate_nothing() {
    let (sim, _) = lift(Integrator::Rk4, 20, MotionReduction::Object);
    let mut ws = ControlledStepDerivatives::new(sim.plant(), &sim.controller);
    sim.controlled_step_derivatives(&mut ws).unwrap();
    let count = allocations(|| sim.controlled_step_derivatives(&mut ws).unwrap());
    assert_eq!(count, 0, "controlled_step_derivatives allocated {count} times");
}

/// Three Pandas holding one box (their tools where they are at `q`).
fn three_arm_model() -> (DualArmModel, Vec<f64>) {
    let bases = [SE3::from_xyz_rpy([0.0, -0.6, 0.0], [0.0, 0.0, 1.57]), SE3::from_xyz_rpy([0.0, 0.6, 0.0], [0.0, 0.0, -1.57]), SE3::from_xyz_rpy([0.7, 0.0, 0.0], [0.0, 0.0, 3.14])];
    let q_arm = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785];
    let arms: Vec<_> = bases.iter().map(|b| panda(*b)).collect();
    let poses: Vec<SE3> = arms.iter().map(|arm| {
        let mut d = chaindyn::Data::new(arm);
        chaindyn::algorithms::forward_kinematics(arm, &mut d, &q_arm);
        d.tool_pose
    }).collect();
    let xc = poses[0] * SE3::from_xyz_rpy([0.0, 0.1, 0.0], [0.1, 0.0, 0.0]);
    let grasps: Vec<SE3> = poses.iter().map(|p| xc.inverse() * *p).collect();
    let inertia = nalgebra::Matrix3::from_diagonal(&Vector3::new(0.05, 0.07, 0.09));
    let object = chaindyn::RigidObject::new(2.0, inertia, grasps).unwrap();
    let model = DualArmModel::from_arms(arms, object, vec![0.3, 0.3, 0.4]).unwrap();
    (model, q_arm.repeat(3))
}

#[test]
fn three_arms_are_refused_by_arm_count() {
    let (model, q0) = three_arm_model();
    let n = model.dof();
    let ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q0).unwrap();
    let mut ws = ControllerDerivatives::new(&ctrl);
    let err = ctrl.torque_derivatives(0.0, &q0, &vec![0.0; n], None, &mut ws).unwrap_err();
    assert!(matches!(err, ClosedChainError::NeedsTwoArms { got: 3, .. }), "{err}");
    assert_eq!(ws.dtau_dref.ncols(), POSE_INPUTS + 12);
}
