//! The torque replay (`sim::TorqueReplay`, a `ChainController`): the torques the decoupled
//! controller commanded, replayed state by state, reproduce its run bit for bit (with and
//! without a feedback whose reference states are that run's); the internal wrenches it is
//! given are its reported ε_d; its errors (bad lengths, values and steps; a run past the
//! schedule's end) and its saved state.

use crate::common::*;
use chaindyn::closed_chain::{ClosedChainError, DualArmModel};
use chaindyn::sim::{ChainController, Integrator, Record, ReplayError, SimError, SimOptions, Simulation, TorqueReplay};
use chaindyn::state::Saved;

const STEPS: usize = 250;

/// The default lift under the decoupled controller for `STEPS` steps: its record and the
/// torque it commanded at each of the `STEPS + 1` states it evaluated (before clipping).
fn decoupled_run(model: &DualArmModel, q: &[f64], options: &SimOptions) -> (Record, Vec<f64>) {
    let n = model.dof();
    let ctrl = chaindyn::scenarios::lift_controller(model, q).unwrap();
    let mut sim = Simulation::new(model.clone(), ctrl, options.clone(), q, &vec![0.0; n]).unwrap();
    let mut tau = Vec::new();
    for k in 0..=STEPS {
        sim.record_state().unwrap();
        tau.extend_from_slice(&sim.state().evaluation.expect("evaluated").tau_commanded);
        if k < STEPS {
            sim.step().unwrap();
        }
    }
    (sim.take_record(), tau)
}

/// The channels a replay reproduces: all but the controller's own report (its ε_d, pose error
/// and force-policy code, which a replay does not have).
fn assert_same_run(a: &Record, b: &Record, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: rows");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for (name, x, y) in [
        ("t", &a.t, &b.t),
        ("q", &a.q, &b.q),
        ("qd", &a.qd, &b.qd),
        ("tau", &a.tau, &b.tau),
        ("object_pose", &a.object_pose, &b.object_pose),
        ("object_twist", &a.object_twist, &b.object_twist),
        ("eps", &a.eps, &b.eps),
        ("f", &a.f, &b.f),
        ("y", &a.y, &b.y),
        ("c1", &a.c1, &b.c1),
        ("energy", &a.energy, &b.energy),
        ("closure_error", &a.closure_error, &b.closure_error),
        ("grasp_margin", &a.grasp_margin, &b.grasp_margin),
        ("grasp_normal", &a.grasp_normal, &b.grasp_normal),
    ] {
        assert_eq!(bits(x), bits(y), "{what}: channel {name}");
    }
    assert_eq!(a.saturated, b.saturated, "{what}: saturated");
    assert_eq!(a.limits, b.limits, "{what}: limits");
}

fn replay_run(model: &DualArmModel, q: &[f64], options: &SimOptions, replay: TorqueReplay) -> Record {
    let n = model.dof();
    let mut sim = Simulation::new(model.clone(), ChainController::Replay(replay), options.clone(), q, &vec![0.0; n]).unwrap();
    sim.run(STEPS as f64 * options.dt).unwrap();
    sim.take_record()
}

#[test]
fn replaying_the_decoupled_controllers_torques_reproduces_its_run_bit_for_bit() {
    let (model, q) = two_pandas_box(0.5);
    let n = model.dof();
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let options = SimOptions { integrator, ..SimOptions::default() };
        let (reference, tau) = decoupled_run(&model, &q, &options);
        assert_eq!(reference.len(), STEPS + 1);
        let replay = TorqueReplay::new(options.dt, n, tau.clone()).unwrap();
        assert_eq!((replay.rows(), replay.dof()), (STEPS + 1, n));
        assert_same_run(&reference, &replay_run(&model, &q, &options, replay), &format!("{integrator:?}, open loop"));
        // A feedback whose reference states are the run's own adds exactly nothing there.
        let states: Vec<f64> = (0..=STEPS).flat_map(|k| reference.q[k * n..(k + 1) * n].iter().chain(&reference.qd[k * n..(k + 1) * n]).copied().collect::<Vec<_>>()).collect();
        let gains: Vec<f64> = (0..(STEPS + 1) * 2 * n * n).map(|i| ((i % 97) as f64 - 48.0) * 0.37).collect();
        let replay = TorqueReplay::new(options.dt, n, tau.clone()).unwrap().with_feedback(gains.clone(), states.clone()).unwrap();
        assert_same_run(&reference, &replay_run(&model, &q, &options, replay), &format!("{integrator:?}, with feedback"));
        // And it is applied elsewhere: the reference states shifted change the torque by K δx.
        let shifted: Vec<f64> = states.iter().map(|x| x + 1e-3).collect();
        let mut replay = TorqueReplay::new(options.dt, n, tau.clone()).unwrap().with_feedback(gains.clone(), shifted).unwrap();
        let x0 = &states[..2 * n];
        let got = chaindyn::sim::Controller::torque(&mut replay, 0.0, &x0[..n], &x0[n..], None).unwrap().clone();
        for i in 0..n {
            let k: f64 = gains[i * 2 * n..(i + 1) * 2 * n].iter().map(|g| g * -1e-3).sum();
            assert!((got[i] - (tau[i] + k)).abs() <= 1e-12 * (1.0 + k.abs()), "joint {i}: {} against {}", got[i], tau[i] + k);
        }
    }
}

#[test]
fn the_internal_wrenches_given_are_the_recorded_reference() {
    let (model, q) = two_pandas_box(0.5);
    let n = model.dof();
    let options = SimOptions::default();
    let (reference, tau) = decoupled_run(&model, &q, &options);
    let open = replay_run(&model, &q, &options, TorqueReplay::new(options.dt, n, tau.clone()).unwrap());
    assert!(open.eps_ref.iter().all(|&e| e == 0.0) && open.pose_error.iter().all(|&e| e == 0.0));
    let replay = TorqueReplay::new(options.dt, n, tau).unwrap().with_internal_wrench(reference.eps.clone()).unwrap();
    assert_eq!(replay.internal_wrench(), Some(&reference.eps[..]));
    let rec = replay_run(&model, &q, &options, replay);
    assert_same_run(&reference, &rec, "with the internal wrenches");
    // Row k's reference is row k's given wrench: here the run's own, so eps − eps_ref is zero.
    assert_eq!(rec.eps_ref, reference.eps);
    let e = TorqueReplay::new(options.dt, n, vec![0.0; 3 * n]).unwrap().with_internal_wrench(vec![0.0; 12]).unwrap_err();
    assert_eq!(e, ReplayError::Length { what: "eps_ref", got: 12, per_row: 6, rows: Some(3) });
    let mut r = TorqueReplay::new(options.dt, n, vec![0.0; 3 * n]).unwrap();
    assert_eq!(r.set_last_row(3).unwrap_err(), ReplayError::Row { row: 3, rows: 3 });
    r.set_last_row(2).unwrap();
    assert_eq!(r.last_row(), 2);
}

#[test]
fn a_run_past_the_schedule_stops_with_a_typed_error() {
    let (model, q) = two_pandas_box(0.5);
    let n = model.dof();
    let options = SimOptions::default();
    let (_, tau) = decoupled_run(&model, &q, &options);
    let replay = TorqueReplay::new(options.dt, n, tau).unwrap();
    let mut sim = Simulation::new(model.clone(), ChainController::Replay(replay), options.clone(), &q, &vec![0.0; n]).unwrap();
    // STEPS steps use every row (the last for the final state); one more step has none.
    sim.run(STEPS as f64 * options.dt).unwrap();
    let err = sim.run(options.dt).unwrap_err();
    match &err {
        SimError::ClosedChain { source: ClosedChainError::ScheduleEnded { row, rows, .. }, .. } => assert_eq!((*row, *rows), (STEPS as u64 + 1, STEPS + 1)),
        other => panic!("expected ScheduleEnded, got {other:?}"),
    }
    assert_eq!(err.to_string(), "at t = 0.2510 s: the torque schedule has 251 rows (one per evaluated state, t = 0 to 0.25 s): none for the state at row 251");
    assert_eq!(sim.record().len(), STEPS + 1, "the record keeps every row up to the failing step");
}

#[test]
fn bad_schedules_are_refused_with_typed_errors() {
    let n = 14;
    let tau = vec![0.5; 3 * n];
    assert_eq!(TorqueReplay::new(1e-3, 0, tau.clone()).unwrap_err(), ReplayError::Dof { dof: 0, max: 2 * chaindyn::model::MAX_DOF });
    assert_eq!(TorqueReplay::new(0.0, n, tau.clone()).unwrap_err(), ReplayError::Dt { dt: 0.0 });
    assert!(matches!(TorqueReplay::new(f64::NAN, n, tau.clone()).unwrap_err(), ReplayError::Dt { .. }));
    assert_eq!(TorqueReplay::new(1e-3, n, vec![0.0; 3 * n + 1]).unwrap_err(), ReplayError::Length { what: "tau", got: 3 * n + 1, per_row: n, rows: None });
    assert_eq!(TorqueReplay::new(1e-3, n, Vec::new()).unwrap_err(), ReplayError::Length { what: "tau", got: 0, per_row: n, rows: None });
    let mut bad = tau.clone();
    bad[n + 4] = f64::INFINITY;
    assert_eq!(TorqueReplay::new(1e-3, n, bad).unwrap_err(), ReplayError::NotFinite { what: "tau", row: 1, index: 4, value: f64::INFINITY });
    let ok = TorqueReplay::new(1e-3, n, tau.clone()).unwrap();
    let e = ok.clone().with_feedback(vec![0.0; 2 * 2 * n * n], vec![0.0; 3 * 2 * n]).unwrap_err();
    assert_eq!(e, ReplayError::Length { what: "gains", got: 2 * 2 * n * n, per_row: 2 * n * n, rows: Some(3) });
    assert_eq!(e.to_string(), "torque schedule: gains has 784 values, expected a positive multiple of 392 (one row per state) for 3 rows");
    let e = ok.clone().with_feedback(vec![0.0; 3 * 2 * n * n], vec![0.0; 4 * 2 * n]).unwrap_err();
    assert!(matches!(e, ReplayError::Length { what: "states", rows: Some(3), .. }), "{e:?}");
    let mut states = vec![0.0; 3 * 2 * n];
    states[2 * 2 * n + 27] = f64::NAN;
    let e = ok.with_feedback(vec![0.0; 3 * 2 * n * n], states).unwrap_err();
    assert!(matches!(e, ReplayError::NotFinite { what: "states", row: 2, index: 27, .. }), "{e:?}");
}

#[test]
fn a_replay_and_its_simulation_are_restored_bit_for_bit() {
    let (model, q) = two_pandas_box(0.5);
    let n = model.dof();
    let options = SimOptions::default();
    let (reference, tau) = decoupled_run(&model, &q, &options);
    let states: Vec<f64> = (0..=STEPS).flat_map(|k| reference.q[k * n..(k + 1) * n].iter().chain(&reference.qd[k * n..(k + 1) * n]).copied().collect::<Vec<_>>()).collect();
    let gains = vec![0.25; (STEPS + 1) * 2 * n * n];
    let mut replay = TorqueReplay::new(options.dt, n, tau).unwrap().with_feedback(gains, states).unwrap().with_internal_wrench(reference.eps.clone()).unwrap();
    replay.set_last_row(7).unwrap();
    let back = TorqueReplay::from_bytes(&replay.to_bytes()).unwrap();
    assert_eq!((back.dt(), back.tau(), back.feedback()), (replay.dt(), replay.tau(), replay.feedback()));
    assert_eq!((back.internal_wrench(), back.last_row()), (replay.internal_wrench(), 7));
    replay.set_last_row(0).unwrap();
    let mut sim = Simulation::new(model.clone(), ChainController::Replay(replay), options.clone(), &q, &vec![0.0; n]).unwrap();
    sim.run(0.1).unwrap();
    let mut copy = Simulation::<ChainController>::from_bytes(&sim.to_bytes()).unwrap();
    sim.run(STEPS as f64 * options.dt - 0.1).unwrap();
    copy.run(STEPS as f64 * options.dt - 0.1).unwrap();
    assert_same_run(sim.record(), copy.record(), "restored");
    assert_eq!(sim.record().eps_ref, copy.record().eps_ref, "restored: the reported ε_d");
    assert_eq!(sim.record().eps_ref, reference.eps);
    assert_same_run(sim.record(), &reference, "against the decoupled run");
    // A saved schedule whose parts do not fit is refused through the constructor's check.
    let mut state = TorqueReplay::new(1e-3, n, vec![0.0; 2 * n]).unwrap().to_state();
    state.tau.pop();
    assert!(matches!(TorqueReplay::from_state(state), Err(chaindyn::state::StateError::Replay { source: ReplayError::Length { .. }, .. })));
    let mut state = TorqueReplay::new(1e-3, n, vec![0.0; 2 * n]).unwrap().to_state();
    state.last_row = 2;
    assert!(matches!(TorqueReplay::from_state(state), Err(chaindyn::state::StateError::Replay { source: ReplayError::Row { row: 2, rows: 2 }, .. })));
}
