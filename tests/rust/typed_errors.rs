//! Failing cases constructed on purpose, matched by their error variants and fields (not by
//! their messages): the closed chain's reduction and model checks, the simulation's options
//! and divergences, file reading, URDF numbers and vectors, thread pools.

use crate::common;
use chaindyn::batch::{with_threads, PoolFailure};
use chaindyn::closed_chain::reduction::{reduce, reduced_forward_dynamics, BChoice, Reduction};
use chaindyn::closed_chain::{DualArmData, DualArmModel, RigidObject};
use chaindyn::error::{Divergence, ReadFailure, SimOptionsError, VectorProblem};
use chaindyn::sim::{Controller, Integrator, SimError, SimOptions, Simulation};
use chaindyn::spatial::{Vec6, SE3};
use chaindyn::{ArmOptions, ClosedChainError, Model, ModelError};
use common::*;
use nalgebra::{DMatrix, DVector, Vector3};
use std::num::NonZeroUsize;

fn box_object() -> RigidObject {
    let g1 = SE3::from_xyz_rpy([0.0, -0.15, 0.0], [-std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
    let g2 = SE3::from_xyz_rpy([0.0, 0.15, 0.0], [std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
    RigidObject::solid_box(2.0, [0.2, 0.3, 0.15], [g1, g2]).unwrap()
}

/// The shipped UR5 with the given joints locked at 0.
fn ur5_locked(locked: &[&str]) -> Model {
    let base = SE3::from_xyz_rpy([0.0, 0.55, 0.0], [0.0, 0.0, -std::f64::consts::FRAC_PI_2]);
    let mut opts = ArmOptions::new("tool0").base_pose(base);
    for j in locked {
        opts = opts.lock(*j, 0.0);
    }
    Model::from_urdf_file(models_dir().join("ur5.urdf"), &opts).unwrap()
}

fn panda1() -> Model {
    panda(SE3::from_xyz_rpy([0.0, -0.55, 0.0], [0.0, 0.0, std::f64::consts::FRAC_PI_2]))
}

/// A configuration away from singularities (not closed: the reduction does not need it).
fn regular_q(n: usize) -> Vec<f64> {
    (0..n).map(|i| 0.3 + 0.17 * i as f64).collect()
}

fn reduce_err(model: &DualArmModel, choice: &BChoice) -> ClosedChainError {
    let (mut data, mut red) = (DualArmData::new(model), Reduction::new(model));
    let q = regular_q(model.dof());
    reduce(model, &mut data, &q, &vec![0.0; model.dof()], choice, &mut red).unwrap_err()
}

#[test]
fn arms_under_different_gravity_name_both_vectors() {
    let moon = panda1();
    let opts = ArmOptions::new("tool0").gravity(Vector3::new(0.0, 0.0, -1.62));
    let arm2 = Model::from_urdf_file(models_dir().join("ur5.urdf"), &opts).unwrap();
    let e = DualArmModel::new(moon, arm2, box_object(), 0.5).unwrap_err();
    assert_eq!(e, ClosedChainError::GravityMismatch { arm1: [0.0, 0.0, -9.81], arm2: [0.0, 0.0, -1.62] });
    assert!(e.to_string().contains("different gravity vectors"), "{e}");
}

#[test]
fn joint_selections_are_checked_by_length_range_and_repetition() {
    let (model, _) = dual("panda", 0.5);
    let n = model.dof();
    let e = reduce_err(&model, &BChoice::Joints(Some(vec![0, 1, 2])));
    assert_eq!(e, ClosedChainError::SelectionLength { what: "independent joints", expected: n - 6, got: 3 });
    assert!(e.to_string().contains("expected 8 joint indices, got 3"), "{e}");
    let e = reduce_err(&model, &BChoice::Joints(Some(vec![0, 1, 2, 3, 4, 5, 6, 14])));
    assert_eq!(e, ClosedChainError::SelectionOutOfRange { what: "independent joints", joint: 14, dof: n });
    let e = reduce_err(&model, &BChoice::Joints(Some(vec![0, 1, 2, 3, 4, 5, 6, 6])));
    assert_eq!(e, ClosedChainError::SelectionRepeated { what: "independent joints", joint: 6 });
    let e = reduce_err(&model, &BChoice::Object(Some(vec![0])));
    assert_eq!(e, ClosedChainError::SelectionLength { what: "redundancy joints", expected: n - 12, got: 1 });
    let e = reduce_err(&model, &BChoice::Object(Some(vec![3, 3])));
    assert_eq!(e, ClosedChainError::SelectionRepeated { what: "redundancy joints", joint: 3 });
}

#[test]
fn object_twist_pseudovelocities_need_twelve_joints_of_full_rank() {
    // 7 + 4 joints: too few for ν = [v_c; R q̇].
    let few = DualArmModel::new(panda1(), ur5_locked(&["wrist_2_joint", "wrist_3_joint"]), box_object(), 0.5).unwrap();
    assert_eq!(reduce_err(&few, &BChoice::Object(None)), ClosedChainError::ObjectTwistTooFewJoints { dof: 11 });
    // 7 + 5 joints: A* has rank 6 (the Panda alone spans it), but [A*; G] has rank 6 + 5 = 11.
    let five = DualArmModel::new(panda1(), ur5_locked(&["wrist_3_joint"]), box_object(), 0.5).unwrap();
    assert_eq!(reduce_err(&five, &BChoice::Object(None)), ClosedChainError::ObjectTwistRank { rank: 11 });
}

#[test]
fn a_given_b_is_checked_for_shape_length_finiteness_and_complementing_a_star() {
    let (model, _) = dual("panda", 0.5);
    let (n, k) = (model.dof(), model.dof() - 6);
    let given = |b: DMatrix<f64>, b_dot_qd: DVector<f64>| BChoice::Given { b, b_dot_qd };
    let e = reduce_err(&model, &given(DMatrix::zeros(k + 1, n), DVector::zeros(k)));
    assert_eq!(e, ClosedChainError::BShape { expected: (k, n), got: (k + 1, n) });
    assert!(e.to_string().contains(&format!("B must be {k} × {n}, got {} × {n}", k + 1)), "{e}");
    let e = reduce_err(&model, &given(DMatrix::identity(k, n), DVector::zeros(k + 2)));
    assert_eq!(e, ClosedChainError::BDotQdLength { expected: k, got: k + 2 });
    let mut b = DMatrix::identity(k, n);
    b[(2, 3)] = f64::NAN;
    assert_eq!(reduce_err(&model, &given(b, DVector::zeros(k))), ClosedChainError::BNotFinite);
    // B = 0: T = [A*; 0] is singular, its smallest pivot is (near) zero.
    match reduce_err(&model, &given(DMatrix::zeros(k, n), DVector::zeros(k))) {
        ClosedChainError::TSingular { min_pivot } => assert!(min_pivot.abs() < 1e-9, "{min_pivot}"),
        other => panic!("expected TSingular, got {other:?}"),
    }
}

#[test]
fn a_matrix_that_is_not_positive_definite_at_the_state_is_named() {
    let (model, q0) = dual("panda", 0.5);
    let n = model.dof();
    let (mut data, mut red) = (DualArmData::new(&model), Reduction::new(&model));
    let (q, qd) = closed_state(&model, &mut data, &q0, &mut rng(3));
    let tau = vec![0.0; n];
    reduce(&model, &mut data, &q, &qd, &BChoice::Joints(None), &mut red).unwrap();
    reduced_forward_dynamics(&model, &mut data, &tau, &mut red).unwrap();
    // −D*: Σᵀ D* Σ is negative definite.
    let d_star = data.d_star.clone();
    data.d_star = -&d_star;
    assert_eq!(reduced_forward_dynamics(&model, &mut data, &tau, &mut red), Err(ClosedChainError::NotSpd { what: "Σᵀ D* Σ" }));
    // D* − λ A*ᵀ A*: the same Σᵀ D* Σ (A* Σ = 0), but D* itself is indefinite.
    let lambda = 1e8 * d_star.diagonal().max();
    data.d_star = &d_star - (data.a_star.transpose() * &data.a_star) * lambda;
    let e = reduced_forward_dynamics(&model, &mut data, &tau, &mut red).unwrap_err();
    assert_eq!(e, ClosedChainError::NotSpd { what: "D*" });
    assert!(e.to_string().contains("D* is not positive definite at this state"), "{e}");
}

fn sim_err(options: SimOptions, q_len: usize, qd_len: usize) -> SimError {
    let (model, q0) = two_pandas_box(0.5);
    let n = model.dof();
    let q: Vec<f64> = q0.iter().copied().cycle().take(q_len).collect();
    match Simulation::new(model, chaindyn::sim::ZeroTorque::new(n), options, &q, &vec![0.0; qd_len]) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

#[test]
fn bad_simulation_options_name_the_option_and_the_value() {
    let ok = SimOptions::default;
    let e = sim_err(ok(), 13, 14);
    assert_eq!(e, SimError::Options(SimOptionsError::StateLength { expected: 14, q: 13, qd: 14 }));
    assert_eq!(e.to_string(), "invalid simulation option: initial state: expected 14 joints, got q 13 and qd 14");
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        match sim_err(SimOptions { dt, ..ok() }, 14, 14) {
            SimError::Options(SimOptionsError::Dt { dt: got }) => assert!(got.to_bits() == dt.to_bits()),
            other => panic!("{dt}: {other:?}"),
        }
    }
    assert_eq!(sim_err(SimOptions { record_every: 0, ..ok() }, 14, 14), SimError::Options(SimOptionsError::RecordEvery));
    assert_eq!(sim_err(SimOptions { damping: Some(vec![0.0; 3]), ..ok() }, 14, 14), SimError::Options(SimOptionsError::DampingLength { expected: 14, got: 3 }));
    let mut d = vec![0.1; 14];
    d[5] = -2.0;
    let e = sim_err(SimOptions { damping: Some(d), ..ok() }, 14, 14);
    assert_eq!(e, SimError::Options(SimOptionsError::Damping { joint: 5, value: -2.0 }));
    assert!(e.to_string().contains("damping must be finite and non-negative"), "{e}");
}

#[test]
fn the_damping_rule_sits_below_the_controller_and_the_simulator_with_one_text() {
    use chaindyn::control::{check_damping, DampingError};
    assert_eq!(check_damping(&[0.0, 1.5], 2), Ok(()));
    let short = check_damping(&[0.1; 3], 14).unwrap_err();
    assert_eq!(short, DampingError::Length { expected: 14, got: 3 });
    let bad = check_damping(&[0.1, f64::NAN, -1.0], 3).unwrap_err();
    assert!(matches!(bad, DampingError::Value { joint: 1, value } if value.is_nan()), "{bad:?}");
    // The simulator's option error carries the same rule with the same texts.
    for (d, n) in [(vec![0.1; 3], 14), (vec![0.1, -2.0], 2)] {
        let core = check_damping(&d, n).unwrap_err();
        let sim = SimOptionsError::check_damping(&d, n).unwrap_err();
        assert_eq!(sim, SimOptionsError::from(core.clone()));
        assert_eq!(sim.to_string(), core.to_string());
    }
    assert_eq!(DampingError::Value { joint: 1, value: -2.0 }.to_string(), "damping must be finite and non-negative, got -2 for joint 1");
    assert_eq!(short.to_string(), "damping: expected 14 values, got 3");
    // The decoupled controller refuses a bad compensation with it and keeps the one it had.
    let (model, q) = two_pandas_box(0.5);
    let mut ctrl = chaindyn::control::DecoupledController::new(model, chaindyn::control::MotionReduction::Object, &q).unwrap();
    ctrl.set_damping_compensation(Some(vec![0.5; 14])).unwrap();
    assert_eq!(ctrl.set_damping_compensation(Some(vec![0.5; 2])), Err(DampingError::Length { expected: 14, got: 2 }));
    assert_eq!(ctrl.damping_compensation(), Some(&[0.5; 14][..]));
}

#[test]
fn a_rigid_objects_and_a_grasp_contacts_rules_are_the_cores() {
    use chaindyn::closed_chain::grasp_contact::check_figure;
    use chaindyn::closed_chain::GraspContact;
    use chaindyn::error::NumberRule;
    assert_eq!(check_figure(0.5), Ok(0.5));
    assert_eq!(check_figure(2e12), Ok(2e12)); // the range is the model's
    assert_eq!(check_figure(0.0), Err(NumberRule::NotPositive));
    assert_eq!(check_figure(-1.0), Err(NumberRule::NotPositive));
    assert_eq!(check_figure(f64::INFINITY), Err(NumberRule::NotFinite));
    assert_eq!(check_figure(f64::NAN), Err(NumberRule::NotFinite));
    let e = GraspContact::point(-1.0).unwrap_err();
    assert_eq!((e.what, e.rule), ("friction", NumberRule::NotPositive));
    assert_eq!(RigidObject::check_mass(2.0), Ok(2.0));
    for m in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(RigidObject::check_mass(m), Err(ClosedChainError::ObjectMass { .. })), "{m}");
    }
    assert_eq!(RigidObject::check_box(1.0, [0.1, 0.2, 0.3]), Ok(()));
    assert_eq!(RigidObject::check_box(1.0, [0.1, -0.2, 0.0]), Err(ClosedChainError::BoxSide { index: 1, value: -0.2 }));
    assert!(matches!(RigidObject::check_box(1.0, [0.1, f64::NAN, 0.1]), Err(ClosedChainError::BoxSide { index: 1, .. })));
    let e = RigidObject::check_box(1e300, [1e10, 1.0, 1.0]).unwrap_err();
    assert_eq!(e, ClosedChainError::BoxInertia { mass: 1e300, side: 1e10 });
    assert_eq!(e.to_string(), "a box of 1000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000 kg with a side of 10000000000 m has an inertia beyond the floating-point range");
    let grasps = [SE3::identity(), SE3::identity()];
    // The box constructor applies both rules (a negative side is not the box of its absolute value).
    assert!(matches!(RigidObject::solid_box(1.0, [0.1, -0.1, 0.1], grasps), Err(ClosedChainError::BoxSide { index: 1, .. })));
    assert!(matches!(RigidObject::solid_box(f64::NAN, [0.1; 3], grasps), Err(ClosedChainError::ObjectMass { .. })));
    assert!(RigidObject::solid_box(1.0, [0.1, 0.2, 0.3], grasps).is_ok());
}

#[test]
fn a_runs_duration_rule_is_the_one_its_step_count_applies() {
    use chaindyn::error::RunLengthError;
    assert_eq!(RunLengthError::check_duration(0.0), Ok(0.0));
    assert_eq!(RunLengthError::check_duration(2.5), Ok(2.5));
    for d in [-1e-9, f64::NAN, f64::INFINITY] {
        let e = RunLengthError::check_duration(d).unwrap_err();
        assert!(matches!(e, RunLengthError::Duration { duration } if duration.to_bits() == d.to_bits()), "{d}: {e:?}");
        let by_steps = RunLengthError::steps(d, 1e-3).unwrap_err();
        assert!(matches!(by_steps, RunLengthError::Duration { duration } if duration.to_bits() == d.to_bits()), "{d}: {by_steps:?}");
        assert_eq!(by_steps.to_string(), e.to_string());
    }
}

/// A controller that returns a fixed torque vector.
struct Fixed(DVector<f64>);

impl Controller for Fixed {
    fn torque(&mut self, _: f64, _: &[f64], _: &[f64], _: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        Ok(&self.0)
    }
}

fn run_fixed(tau: DVector<f64>, options: SimOptions) -> SimError {
    let (model, q0) = two_pandas_box(0.5);
    let n = model.dof();
    let mut sim = Simulation::new(model, Fixed(tau), options, &q0, &vec![0.0; n]).unwrap();
    sim.run(1.0).unwrap_err()
}

#[test]
fn a_divergence_names_its_cause_and_numbers() {
    let free = || SimOptions { torque_limits: false, ..SimOptions::default() };
    // A non-finite controller torque: the joint and the value, at the first step.
    let mut tau = DVector::zeros(14);
    tau[3] = f64::INFINITY;
    let e = run_fixed(tau, free());
    assert_eq!(e, SimError::Diverged { time: 0.0, cause: Divergence::TorqueNotFinite { joint: 3, value: f64::INFINITY } });
    assert!(e.to_string().contains("controller torque 3 is not finite"), "{e}");
    // A finite torque that overflows the state within one step.
    let e = run_fixed(DVector::repeat(14, f64::MAX), SimOptions { integrator: Integrator::SemiImplicitEuler, ..free() });
    match e {
        SimError::Diverged { time, cause: Divergence::StateNotFinite { quantity, index, value } } => {
            assert_eq!(time, 1e-3);
            assert!(quantity == "q" || quantity == "qd", "{quantity}");
            assert!(index < 14 && !value.is_finite(), "{index} {value}");
        }
        other => panic!("expected a non-finite state, got {other:?}: {other}"),
    }
    // A large but finite torque: the chain opens by more than max_closure_error in one step.
    let e = run_fixed(DVector::repeat(14, 1e5), SimOptions { dt: 1e-2, integrator: Integrator::SemiImplicitEuler, ..free() });
    match e {
        SimError::Diverged { cause: Divergence::ClosureError { error, max }, .. } => {
            assert_eq!(max, 1e-3);
            assert!(error > max, "{error}");
        }
        other => panic!("expected a closure-error divergence, got {other:?}: {other}"),
    }
}

#[test]
fn files_urdf_numbers_vectors_and_pools_fail_with_typed_reasons() {
    let e = Model::from_urdf_file("/nonexistent/arm.urdf", &ArmOptions::new("tool0")).unwrap_err();
    assert!(matches!(&e, ModelError::Io { reason: ReadFailure::Io { kind: std::io::ErrorKind::NotFound, .. }, .. }), "{e:?}");
    let urdf = std::fs::read_to_string(models_dir().join("ur5.urdf")).unwrap();
    let at = urdf.find("xyz=\"").unwrap() + 5;
    let end = at + urdf[at..].find('"').unwrap();
    let bad = format!("{}0 0{}", &urdf[..at], &urdf[end..]);
    let e = Model::from_urdf_str(&bad, &ArmOptions::new("tool0")).unwrap_err();
    assert!(matches!(&e, ModelError::BadVector { reason: VectorProblem::Count { count: 3 }, value, .. } if value == "0 0"), "{e:?}");
    assert!(e.to_string().contains("expected 3 numbers separated by spaces"), "{e}");
    let huge = NonZeroUsize::new(chaindyn::batch::max_threads() + 1).unwrap();
    let e = with_threads(Some(huge), || ()).unwrap_err();
    assert_eq!(e.threads, huge.get());
    assert_eq!(e.reason, PoolFailure::TooMany { max: chaindyn::batch::max_threads() });
}

/// Each layer's errors, beside their modules, are named by `chaindyn::error` too; a contact
/// run error carries the contact model's error or an option's with its own text.
#[test]
fn errors_beside_their_modules_keep_their_paths_and_texts() {
    use chaindyn::error::{ContactError, ContactSimError, ContactSimOptionsError};
    let _: fn(chaindyn::model::ModelError) -> chaindyn::error::ModelError = |e| e;
    let _: fn(chaindyn::closed_chain::ClosedChainError) -> chaindyn::ClosedChainError = |e| e;
    let _: fn(chaindyn::sim::SimOptionsError) -> chaindyn::error::SimOptionsError = |e| e;
    let _: fn(chaindyn::sim::RunLengthError) -> chaindyn::RunLengthError = |e| e;
    let _: fn(chaindyn::kinematics::IkError) -> chaindyn::IkError = |e| e;
    let _: fn(chaindyn::algorithms::DynamicsError) -> chaindyn::DynamicsError = |e| e;
    let model = ContactError::NotSpd { index: 2 };
    assert_eq!(ContactSimError::from(model.clone()).to_string(), model.to_string());
    let option = ContactSimOptionsError::TooLarge { what: "projection_iterations", value: 5, max: 3 };
    assert_eq!(ContactSimError::from(option).to_string(), "projection_iterations: expected at most 3, got 5");
    let e = chaindyn::sim::ContactSimOptions { dt: -1.0, ..Default::default() }.check().unwrap_err();
    assert_eq!(e, ContactSimOptionsError::NotPositive { what: "dt", value: -1.0 });
    assert_eq!(e.to_string(), "dt: expected a finite value > 0, got -1");
    assert_eq!(chaindyn::error::MAX_RECORD_BYTES, chaindyn::sim::MAX_RECORD_BYTES);
}
