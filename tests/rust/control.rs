//! Decoupled position / internal-force control of two arms holding a box (docs/theory.md §5) and
//! its simulation (§7).

use crate::common;
use chaindyn::closed_chain::*;
use chaindyn::control::*;
use chaindyn::sim::*;
use chaindyn::spatial::{axis_angle, Vec6, SE3};
use common::*;
use nalgebra::Vector3;

/// Two Pandas holding the box at a consistent configuration, and the box's pose there.
fn setup(c1: f64) -> (DualArmModel, Vec<f64>, SE3) {
    let (model, q0) = two_pandas_box(c1);
    let mut data = DualArmData::new(&model);
    let mut q = q0;
    project_configuration(&model, &mut data, &mut q, 1e-13, 100).unwrap();
    kinematic_terms(&model, &mut data, &q, &vec![0.0; 14]);
    (model, q, data.object_pose)
}

fn squeeze(model: &DualArmModel, newtons: f64) -> Vec6 {
    let g = model.object().grasps();
    WrenchReference::squeeze(&g[0].translation, &g[1].translation, newtons)
}

#[test]
fn the_shipped_scenario_holds_the_box_level_between_the_bases() {
    let (model, q, x) = setup(0.5);
    assert!((x.translation - Vector3::new(0.0, 0.0, 0.7)).norm() < 1e-5, "{:?}", x.translation);
    assert!((x.rotation - nalgebra::Matrix3::identity()).norm() < 1e-5);
    // Both arms at the same joint angles (the setup is symmetric), inside their limits.
    for i in 0..7 {
        assert!((q[i] - q[7 + i]).abs() < 1e-5);
    }
    for (j, v) in model.arm(0).joints().iter().zip(&q) {
        assert!(*v > j.lower && *v < j.upper);
    }
}

#[test]
fn perfect_model_decouples_the_channels() {
    // ν̇ = τ₂ˢ (24) and ε = τ₁ˢ (25) for arbitrary τ₁ˢ, τ₂ˢ at random consistent states.
    let (model, q0, _) = setup(0.4);
    let mut r = rng(31);
    let mut data = DualArmData::new(&model);
    for kind in [MotionReduction::Object, MotionReduction::Joints] {
        let mut ctrl = DecoupledController::new(model.clone(), kind, &q0).unwrap();
        let mut red = Reduction::new(&model);
        for _ in 0..10 {
            let (q, qd) = closed_state(&model, &mut data, &q0, &mut r);
            let tau1s = Vec6::from_column_slice(&random_vec(&mut r, 6, 20.0));
            let tau2s = random_vec(&mut r, 8, 3.0);
            let tp = ctrl.tau_p(&q, &qd).unwrap().clone();
            let ts = ctrl.tau_s(&q, &qd, &tau1s, &tau2s).unwrap().clone();
            let tau = tp + ts;
            reduce(&model, &mut data, &q, &qd, &ctrl.reduction().choice(), &mut red).unwrap();
            reduced_forward_dynamics(&model, &mut data, tau.as_slice(), &mut red).unwrap();
            assert_close(&format!("{kind:?}: ν̇ = τ₂ˢ"), red.nu_dot.as_slice(), &tau2s, 1e-9);
            assert_close(&format!("{kind:?}: ε = τ₁ˢ"), red.eps.as_slice(), tau1s.as_slice(), 1e-9);
            // And the independent KKT solve agrees.
            forward_dynamics(&model, &mut data, &q, &qd, tau.as_slice()).unwrap();
            assert_close("ε from the KKT solve", data.eps.as_slice(), tau1s.as_slice(), 1e-9);
        }
    }
}

/// Lift by 0.2 m while turning 30° about the vertical in 2 s, then hold, squeezing 20 N.
fn lift(start: &SE3) -> PoseReference {
    let turn = axis_angle(&Vector3::z(), 30f64.to_radians());
    let to = SE3::new(turn * start.rotation, start.translation + Vector3::new(0.0, 0.0, 0.2));
    PoseReference::MinimumJerk { from: *start, to, start: 0.0, duration: 2.0 }
}

fn run(plant: DualArmModel, ctrl: DecoupledController, q: &[f64], duration: f64) -> Simulation<DecoupledController> {
    let mut sim = Simulation::new(plant, ctrl, SimOptions::default(), q, &vec![0.0; 14]).unwrap();
    sim.run(duration).unwrap();
    sim
}

/// Largest norm of the position and angle parts of the pose error over recorded steps `from..`.
fn max_pose_error(rec: &Record, from: usize) -> (f64, f64) {
    (from..rec.len()).fold((0.0f64, 0.0f64), |(p, a), k| {
        let e = Record::row6(&rec.pose_error, k);
        (p.max(Vector3::new(e[0], e[1], e[2]).norm()), a.max(Vector3::new(e[3], e[4], e[5]).norm()))
    })
}

#[test]
fn two_pandas_lift_and_turn_a_box_while_squeezing() {
    let (model, q, start) = setup(0.5);
    let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap();
    ctrl.pose = lift(&start);
    let eps_d = squeeze(&model, 20.0);
    ctrl.eps_ref = WrenchReference::Constant(eps_d);
    let sim = run(model, ctrl, &q, 3.5);
    let rec = sim.record();
    let at = |t: f64| rec.t.iter().position(|&s| s >= t - 1e-9).unwrap();
    let (ep, ea) = max_pose_error(rec, at(3.0));
    println!("lift: pose error from 1 s of hold on: {:.3e} m, {:.3e} deg", ep, ea.to_degrees());
    assert!(ep < 1e-3 && ea.to_degrees() < 0.1);
    let (mp, ma) = max_pose_error(rec, 0);
    println!("lift: largest pose error during the move {:.3e} m, {:.3e} deg", mp, ma.to_degrees());
    // The squeeze, in world coordinates, held within 1 % over the whole hold.
    let mut worst = 0.0f64;
    for k in at(2.0)..rec.len() {
        let e = Vec6::from_column_slice(Record::row6(&rec.eps, k));
        let d = Vec6::from_column_slice(Record::row6(&rec.eps_ref, k));
        worst = worst.max((e - d).norm() / 20.0);
    }
    println!("lift: worst relative squeeze error over the hold {worst:.3e}; saturated steps {}", rec.saturated.iter().filter(|&&s| s > 0).count());
    assert!(worst < 0.01);
    let closure = (0..rec.len()).map(|k| Vec6::from_column_slice(Record::row6(&rec.closure_error, k)).norm()).fold(0.0, f64::max);
    println!("lift: max closure error removed by projection {closure:.3e}");
    assert!(closure < 1e-6);
    // Every joint stayed inside its limits.
    let joints: Vec<_> = sim.plant().arms().iter().flat_map(|a| a.joints().to_vec()).collect();
    for k in 0..rec.len() {
        for (i, j) in joints.iter().enumerate() {
            let v = rec.q[14 * k + i];
            assert!(v >= j.lower && v <= j.upper, "{} = {v} outside [{}, {}] at t = {}", j.name, j.lower, j.upper, rec.t[k]);
        }
    }
    // The object really rose by 0.2 m.
    let k = rec.len() - 1;
    let z0 = rec.object_pose[11];
    let z1 = rec.object_pose[16 * k + 11];
    assert!((z1 - z0 - 0.2).abs() < 1e-3, "rose by {}", z1 - z0);
}

/// Hold still from the start configuration for `duration`, squeezing per `eps`.
fn hold(plant: DualArmModel, ctrl_model: DualArmModel, q: &[f64], eps: WrenchReference, pose: Option<PoseReference>, c1: Option<Schedule>, duration: f64) -> Record {
    let mut ctrl = DecoupledController::new(ctrl_model, MotionReduction::Object, q).unwrap();
    ctrl.eps_ref = eps;
    if let Some(p) = pose {
        ctrl.pose = p;
    }
    if let Some(c) = c1 {
        ctrl.c1 = c;
    }
    let mut sim = Simulation::new(plant, ctrl, SimOptions::default(), q, &vec![0.0; 14]).unwrap();
    sim.run(duration).unwrap();
    sim.take_record()
}

fn position(rec: &Record, k: usize) -> Vector3<f64> {
    let m = &rec.object_pose[16 * k..16 * k + 16];
    Vector3::new(m[3], m[7], m[11])
}

fn eps_at(rec: &Record, k: usize) -> Vec6 {
    Vec6::from_column_slice(Record::row6(&rec.eps, k))
}

#[test]
fn cross_talk_between_the_channels() {
    let (model, q, start) = setup(0.5);
    // A 30 N step in the squeeze barely moves the object.
    let s20 = squeeze(&model, 20.0);
    let s50 = squeeze(&model, 50.0);
    let rec = hold(model.clone(), model.clone(), &q, WrenchReference::Step { before: s20, after: s50, at: 0.5 }, None, None, 1.5);
    let p0 = position(&rec, 0);
    let moved = (0..rec.len()).map(|k| (position(&rec, k) - p0).norm()).fold(0.0, f64::max);
    let k = rec.len() - 1;
    println!("cross-talk: a 30 N squeeze step moves the object by at most {moved:.3e} m; ε after it {:.4} N", eps_at(&rec, k).norm());
    assert!(moved < 1e-4);
    assert!((eps_at(&rec, k).norm() - 50.0).abs() < 0.5);
    // A 0.1 m step of the object reference barely changes ε.
    let mut moved_ref = start;
    moved_ref.translation.z += 0.1;
    let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap();
    ctrl.eps_ref = WrenchReference::Constant(s20);
    ctrl.gains.kp = Vec6::repeat(25.0);
    ctrl.gains.kd = Vec6::repeat(10.0);
    let mut sim = Simulation::new(model.clone(), ctrl, SimOptions::default(), &q, &vec![0.0; 14]).unwrap();
    sim.run(0.5).unwrap();
    sim.controller.pose = PoseReference::Hold(moved_ref);
    sim.run(1.5).unwrap();
    let rec = sim.record();
    let dev = (0..rec.len()).map(|k| (eps_at(rec, k) - Vec6::from_column_slice(Record::row6(&rec.eps_ref, k))).norm()).fold(0.0, f64::max);
    let rose = position(rec, rec.len() - 1).z - position(rec, 0).z;
    println!("cross-talk: a 0.1 m reference step changes ε by at most {dev:.3e} N (object rose {rose:.4} m, {} saturated steps)", rec.saturated.iter().filter(|&&s| s > 0).count());
    assert!(dev < 0.1);
    assert!((rose - 0.1).abs() < 1e-3);
}

#[test]
fn integral_action_recovers_the_squeeze_with_a_wrong_object_mass() {
    let (plant, q, _) = setup(0.5);
    let wrong = RigidObject::new(plant.object().mass() * 1.2, *plant.object().inertia(), plant.object().grasps().to_vec()).unwrap();
    let s20 = squeeze(&plant, 20.0);
    let rec = hold(plant.clone(), plant.with_object(wrong), &q, WrenchReference::Constant(s20), None, None, 3.0);
    let err = |k: usize| (eps_at(&rec, k) - Vec6::from_column_slice(Record::row6(&rec.eps_ref, k))).norm() / 20.0;
    let worst = (0..rec.len()).map(err).fold(0.0, f64::max);
    let settle = (0..rec.len()).rev().find(|&k| err(k) > 0.01).map(|k| rec.t[k + 1]).unwrap_or(0.0);
    let p0 = position(&rec, 0);
    let sag = (0..rec.len()).map(|k| (position(&rec, k) - p0).norm()).fold(0.0, f64::max);
    println!("robustness (mass +20 %): ε error peaks at {:.1} % and stays within 1 % from t = {settle:.3} s; object moves at most {sag:.2e} m; final error {:.2e}", worst * 100.0, err(rec.len() - 1));
    assert!(err(rec.len() - 1) < 0.01);
    assert!(settle < 2.0);
}

#[test]
fn changing_the_load_distribution_shifts_the_load_while_the_object_stays_put() {
    let (model, q, _) = setup(0.5);
    let s20 = squeeze(&model, 20.0);
    let rec = hold(model.clone(), model.clone(), &q, WrenchReference::Constant(s20), None, Some(Schedule::Step { before: 0.5, after: 0.8, at: 0.5 }), 1.0);
    let p0 = position(&rec, 0);
    let moved = (0..rec.len()).map(|k| (position(&rec, k) - p0).norm()).fold(0.0, f64::max);
    println!("load distribution 0.5 → 0.8: object moves at most {moved:.3e} m");
    assert!(moved < 1e-6);
    for (t, c1) in [(0.4, 0.5), (0.9, 0.8)] {
        let k = rec.t.iter().position(|&s| s >= t).unwrap();
        let y = Vec6::from_column_slice(Record::row6(&rec.y, k));
        let eps = eps_at(&rec, k);
        // Arm i's share of the load, L_i f_i, is c_i Y −/+ ε.
        let f1 = Vec6::from_column_slice(rec.f_row(k, 0));
        let f2 = Vec6::from_column_slice(rec.f_row(k, 1));
        let l = |r: Vector3<f64>| {
            let mut l = nalgebra::Matrix6::identity();
            l.fixed_view_mut::<3, 3>(3, 0).copy_from(&chaindyn::spatial::skew(&r));
            l
        };
        // The tool origins are the grasp points.
        let m = &rec.object_pose[16 * k..16 * k + 16];
        let rc = nalgebra::Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
        let r1 = rc * model.object().grasp(0).translation;
        let r2 = rc * model.object().grasp(1).translation;
        let share1 = l(r1) * f1;
        let share2 = l(r2) * f2;
        assert_close(&format!("arm 1's share at c1 = {c1}"), (share1 + eps).as_slice(), (y * c1).as_slice(), 1e-3);
        assert_close(&format!("arm 2's share at c1 = {c1}"), (share2 - eps).as_slice(), (y * (1.0 - c1)).as_slice(), 1e-3);
        assert!((rec.c1[k] - c1).abs() < 1e-15);
        println!("c1 = {c1}: vertical load arm 1 {:.3} N, arm 2 {:.3} N (Y_z = {:.3} N)", share1[2], share2[2], y[2]);
    }
}

#[test]
fn free_closed_chain_conserves_energy() {
    let (model, q, _) = setup(0.5);
    let zero_g = |m: &chaindyn::Model| m.with_gravity(Vector3::zeros()).unwrap();
    let plant = DualArmModel::new(zero_g(model.arm(0)), zero_g(model.arm(1)), model.object().clone(), 0.5).unwrap();
    let mut r = rng(41);
    let mut data = DualArmData::new(&plant);
    let mut qd = random_vec(&mut r, 14, 0.5);
    project_velocity(&plant, &mut data, &q, &mut qd).unwrap();
    for (integrator, limit) in [(Integrator::Rk4, 1e-6), (Integrator::SemiImplicitEuler, 1e-1)] {
        let opts = SimOptions { integrator, damping: Some(vec![0.0; 14]), record_every: 10, ..SimOptions::default() };
        let mut sim = Simulation::new(plant.clone(), ZeroTorque::new(14), opts, &q, &qd).unwrap();
        sim.run(10.0).unwrap();
        let e = &sim.record().energy;
        let drift = e.iter().map(|x| (x - e[0]).abs()).fold(0.0, f64::max) / e[0].abs();
        println!("energy drift over 10 s at 1 kHz, {integrator:?}: {drift:.3e} relative (E₀ = {:.4} J)", e[0]);
        assert!(drift < limit);
    }
}

#[test]
fn a_diverging_run_stops_with_an_error_and_keeps_its_record() {
    let (model, q, _) = setup(0.5);
    let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap();
    // Absurd gains at a large step make the state blow up within a few steps.
    ctrl.gains.kp = Vec6::repeat(1e9);
    ctrl.gains.kd = Vec6::repeat(0.0);
    let mut target = ctrl.data().object_pose;
    target.translation.z += 1.0;
    ctrl.pose = PoseReference::Hold(target);
    let opts = SimOptions { dt: 1e-2, torque_limits: false, ..SimOptions::default() };
    let mut sim = Simulation::new(model, ctrl, opts, &q, &vec![0.0; 14]).unwrap();
    let err = sim.run(5.0).unwrap_err();
    println!("divergence: {err}");
    assert!(matches!(err, SimError::Diverged { .. } | SimError::ClosedChain { .. }));
    let rec = sim.record();
    assert!(rec.len() > 0 && rec.len() < 500);
    assert_eq!(rec.q.len(), 14 * rec.len());
    assert_eq!(rec.closure_error.len(), 6 * rec.len());
    assert!(rec.q.iter().all(|x| x.is_finite()));
}

/// The controller without [`Controller::torque_given_arm_terms`]: it computes the arms' terms
/// itself.
struct NoReuse(DecoupledController);

impl Controller for NoReuse {
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6; 2]>) -> Result<&nalgebra::DVector<f64>, chaindyn::ClosedChainError> {
        self.0.torque(t, q, qd, sensors)
    }
    fn c1(&self, t: f64) -> Option<f64> {
        Controller::c1(&self.0, t)
    }
    fn report(&self) -> (Vec6, Vec6) {
        Controller::report(&self.0)
    }
}

#[test]
fn reusing_the_plants_arm_terms_in_the_controller_changes_nothing() {
    // The controller takes the arms' terms from the plant's evaluation at the same state (same
    // arms, here with a wrong object mass in the controller's model): the record must be bit
    // for bit that of a run whose controller evaluates them itself.
    let (model, q, start) = setup(0.5);
    let o = model.object();
    let wrong = model.with_object(RigidObject::new(o.mass() * 1.25, *o.inertia(), o.grasps().to_vec()).unwrap());
    let make = || {
        let mut ctrl = DecoupledController::new(wrong.clone(), MotionReduction::Object, &q).unwrap();
        ctrl.pose = lift(&start);
        ctrl.eps_ref = WrenchReference::Constant(squeeze(&model, 20.0));
        ctrl
    };
    let mut reuse = Simulation::new(model.clone(), make(), SimOptions::default(), &q, &vec![0.0; 14]).unwrap();
    let mut own = Simulation::new(model.clone(), NoReuse(make()), SimOptions::default(), &q, &vec![0.0; 14]).unwrap();
    reuse.run(0.2).unwrap();
    own.run(0.2).unwrap();
    assert_eq!(reuse.record(), own.record());
    // A controller of other arms is not reused.
    assert!(!model.arm(0).same_dynamics(&model.arm(0).with_gravity(nalgebra::Vector3::new(0.0, 0.0, -9.7)).unwrap()));
    assert!(!model.arm(0).same_dynamics(model.arm(1)), "the arms stand at different bases");
    assert!(model.arm(0).same_dynamics(&model.arm(0).clone()));
}

/// The options are fixed at `Simulation::new`, which checks them: damping, torque limits and
/// the recording period cannot be changed afterwards (they were silently ignored, and a
/// recording period of 0 set later divided by zero), the projection iteration counts are
/// options with their former fixed values as defaults, and switching the integrator takes
/// effect exactly as building with it.
#[test]
fn simulation_options_are_checked_at_construction_and_fixed_after() {
    let (model, q, _) = setup(0.5);
    let ctrl = || DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap();
    let defaults = SimOptions::default();
    assert_eq!((defaults.initial_projection_iterations, defaults.projection_iterations), (50, 20));
    for (what, opts) in [
        ("record_every", SimOptions { record_every: 0, ..SimOptions::default() }),
        ("projection_iterations", SimOptions { projection_iterations: 0, ..SimOptions::default() }),
        ("initial_projection_iterations", SimOptions { initial_projection_iterations: 0, ..SimOptions::default() }),
    ] {
        let err = Simulation::new(model.clone(), ctrl(), opts, &q, &vec![0.0; 14]).err().expect("a zero count is refused");
        assert!(matches!(&err, SimError::Options(m) if m.to_string().contains(what)), "{what}: {err}");
    }
    // The counts are bounded above too, so that a projection that cannot converge ends
    // within a fraction of a second; the bound itself is accepted.
    let max = chaindyn::sim::MAX_PROJECTION_ITERATIONS;
    for (what, opts) in [
        ("projection_iterations", SimOptions { projection_iterations: max + 1, ..SimOptions::default() }),
        ("initial_projection_iterations", SimOptions { initial_projection_iterations: usize::MAX, ..SimOptions::default() }),
    ] {
        let err = Simulation::new(model.clone(), ctrl(), opts, &q, &vec![0.0; 14]).err().expect("a huge count is refused");
        assert!(matches!(&err, SimError::Options(chaindyn::error::SimOptionsError::TooManyIterations { what: w, max: m, .. }) if *w == what && *m == max), "{what}: {err}");
        assert!(err.to_string().contains(&format!("{what}: expected at most {max}")), "{err}");
    }
    let at_max = SimOptions { projection_iterations: max, initial_projection_iterations: max, ..SimOptions::default() };
    assert!(Simulation::new(model.clone(), ctrl(), at_max, &q, &vec![0.0; 14]).is_ok());
    let opts = SimOptions { damping: Some(vec![0.5; 14]), torque_limits: false, record_every: 3, ..SimOptions::default() };
    let sim = Simulation::new(model.clone(), ctrl(), opts.clone(), &q, &vec![0.0; 14]).unwrap();
    assert_eq!(sim.options(), &opts);
    // Switching the integrator before stepping: the same run as one built with it.
    let euler = SimOptions { integrator: Integrator::SemiImplicitEuler, ..SimOptions::default() };
    let mut built = Simulation::new(model.clone(), ctrl(), euler, &q, &vec![0.0; 14]).unwrap();
    let mut switched = Simulation::new(model.clone(), ctrl(), SimOptions::default(), &q, &vec![0.0; 14]).unwrap();
    switched.set_integrator(Integrator::SemiImplicitEuler);
    built.run(0.05).unwrap();
    switched.run(0.05).unwrap();
    assert_eq!(switched.options().integrator, Integrator::SemiImplicitEuler);
    assert_eq!(built.record(), switched.record());
    // A projection allowed one iteration per step still closes the chain of the lift task.
    let one = SimOptions { projection_iterations: 1, ..SimOptions::default() };
    let mut sim = Simulation::new(model.clone(), ctrl(), one, &q, &vec![0.0; 14]).unwrap();
    assert!(sim.run(0.05).is_ok());
}

/// One rule for a run's length in both simulators: `run(duration)` takes round(duration / dt)
/// steps, so `run(dt)` is one step and a whole number of steps survives the rounding of
/// `k · dt / dt`.
#[test]
fn run_takes_round_duration_over_dt_steps() {
    let (model, q, _) = setup(0.5);
    let ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap();
    let dt = 3e-3;
    let mut sim = Simulation::new(model, ctrl, SimOptions { dt, ..SimOptions::default() }, &q, &vec![0.0; 14]).unwrap();
    // K steps in all give K + 1 rows: the start of each step, then the final state (which a
    // following run does not record again).
    sim.run(dt).unwrap();
    assert_eq!(sim.record().len(), 2);
    sim.run(7.0 * dt).unwrap();
    assert_eq!(sim.record().len(), 9);
    // 1.4 steps round to 1, 1.6 to 2.
    sim.run(1.4 * dt).unwrap();
    sim.run(1.6 * dt).unwrap();
    assert_eq!(sim.record().len(), 12);
    assert!(matches!(sim.run(-dt), Err(SimError::RunLength(_))));
}
