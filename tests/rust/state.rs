//! `chaindyn::state`: a simulation saved mid-run as bytes and restored continues bit for bit
//! (RK4 and semi-implicit Euler, under the friction force policy with its warm start), every
//! state kind makes the same bytes again after a round trip, and bytes that are not a state of
//! the kind asked for, or a state that does not fit, give a typed `StateError` and never a
//! panic or an allocation larger than the input justifies.

use crate::alloc;
use crate::common::*;

use chaindyn::closed_chain::*;
use chaindyn::control::*;
use chaindyn::sim::*;
use chaindyn::state::*;
use chaindyn::{Model, Vec6, SE3};

fn patch() -> GraspContact {
    GraspContact::patch([0.1, 0.1], 0.5).unwrap()
}

/// The lift under the friction policy on patch grasps, damping compensated, with `integrator`.
fn lift(integrator: Integrator, record_every: usize) -> Simulation<DecoupledController> {
    let (model, q) = two_pandas_box(0.5);
    let plant = model.with_object(model.object().clone().with_contacts([patch(); 2]).unwrap());
    let damping: Vec<f64> = plant.arms().iter().flat_map(|a| a.joints().iter().map(|j| j.damping)).collect();
    let mut ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
    let policy = ForcePolicy { internal: InternalForcePolicy::Friction { margin: 0.1, objective: ForceObjective::Squeeze, reference_weight: 0.0 }, load: LoadDistribution::Schedule, contacts: vec![patch(); 2] };
    ctrl.set_force_policy(policy).unwrap();
    ctrl.set_damping_compensation(Some(damping)).unwrap();
    let g = plant.object().grasps();
    ctrl.eps_ref = WrenchReference::Step { before: Vec6::zeros(), after: WrenchReference::squeeze(&g[0].translation, &g[1].translation, 15.0), at: 0.01 };
    let opts = SimOptions { integrator, record_every, ..SimOptions::default() };
    Simulation::new(plant, ctrl, opts, &q, &[0.0; 14]).unwrap()
}

fn round<T: Saved>(x: &T) -> T {
    T::from_bytes(&x.to_bytes()).unwrap()
}

#[test]
fn a_simulation_saved_mid_run_continues_bit_for_bit() {
    for (integrator, record_every) in [(Integrator::Rk4, 1), (Integrator::SemiImplicitEuler, 1), (Integrator::Rk4, 3)] {
        let mut sim = lift(integrator, record_every);
        sim.run(0.03).unwrap();
        let (eps, warm) = sim.controller.policy_state();
        assert!(eps.is_some() && !warm.is_empty(), "the policy has a warm start to save");
        let bytes = sim.to_bytes();
        let mut copy = Simulation::<DecoupledController>::from_bytes(&bytes).unwrap();
        assert_eq!(copy.to_bytes(), bytes, "{integrator:?}: the copy saves to the same bytes");
        assert_eq!(copy.controller.policy_state(), sim.controller.policy_state());
        // The same run through the core's controller enum.
        let mut sim2 = Simulation::restore(sim.plant().clone(), ChainController::from(sim.controller.clone()), sim.options().clone(), sim.state()).unwrap();
        let mut copy2 = round(&sim2);
        sim.run(0.04).unwrap();
        copy.run(0.04).unwrap();
        sim2.run(0.04).unwrap();
        copy2.run(0.04).unwrap();
        assert!(sim.record().len() > 20);
        assert_eq!(copy.to_bytes(), sim.to_bytes(), "{integrator:?}, record_every {record_every}: the copy continues bit for bit");
        assert_eq!(copy2.to_bytes(), sim2.to_bytes());
        assert_eq!(sim2.record(), sim.record());
        assert!(sim.record().force_policy.iter().any(|&s| s == PolicyStatus::Solved.code()));
        // A state that is not evaluated (stepped by hand) continues as well.
        sim.step().unwrap();
        let mut copy = round(&sim);
        sim.run(0.01).unwrap();
        copy.run(0.01).unwrap();
        assert_eq!(copy.to_bytes(), sim.to_bytes());
    }
}

fn models() -> Vec<Model> {
    vec![chaindyn::models::panda(), chaindyn::models::ur5(), panda(SE3::from_xyz_rpy([0.1, -0.7, 0.2], [0.0, 0.3, 1.2])).with_tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.1, 0.2, 0.3])).unwrap()]
}

#[test]
fn a_restored_model_gives_the_same_numbers() {
    let mut r = rng(41);
    for m in models() {
        let copy = round(&m);
        assert_eq!(copy, m);
        assert!(copy.same_dynamics(&m));
        let (mut a, mut b) = (data(&m), data(&copy));
        for _ in 0..3 {
            let (q, qd, qdd) = (random_vec(&mut r, m.dof(), 1.0), random_vec(&mut r, m.dof(), 1.0), random_vec(&mut r, m.dof(), 1.0));
            let x = chaindyn::algorithms::rnea(&m, &mut a, &q, &qd, &qdd).clone();
            let y = chaindyn::algorithms::rnea(&copy, &mut b, &q, &qd, &qdd).clone();
            assert_eq!(x.as_slice().iter().map(|v| v.to_bits()).collect::<Vec<_>>(), y.as_slice().iter().map(|v| v.to_bits()).collect::<Vec<_>>());
            let x = chaindyn::algorithms::crba(&m, &mut a, &q).clone();
            let y = chaindyn::algorithms::crba(&copy, &mut b, &q).clone();
            assert_eq!(x, y);
        }
    }
}

#[test]
fn every_state_kind_round_trips_to_the_same_bytes() {
    fn same<T: Saved>(x: &T) -> usize {
        let bytes = x.to_bytes();
        assert_eq!(peek_kind(&bytes).unwrap(), Ok(T::KIND));
        assert_eq!(T::from_bytes(&bytes).unwrap().to_bytes(), bytes, "{}", T::KIND);
        bytes.len()
    }
    for m in models() {
        same(&m);
    }
    let mut sim = lift(Integrator::Rk4, 1);
    sim.run(0.01).unwrap();
    let plant = sim.plant().clone();
    same(plant.object());
    same(&plant);
    let x = SE3::from_xyz_rpy([0.1, 0.2, 0.3], [0.3, -0.2, 0.1]);
    let w = Vec6::new(1.0, -2.0, 3.0, 0.1, -0.2, 0.3);
    for r in [PoseReference::Hold(x), PoseReference::MinimumJerk { from: x, to: SE3::identity(), start: 0.1, duration: 0.7 }, PoseReference::Sinusoid { center: x, amplitude: w, frequency: 1.3, phase: 0.4 }] {
        same(&r);
    }
    same(&WrenchReference::Constant(w));
    same(&WrenchReference::Step { before: w, after: -w, at: 0.3 });
    for s in [Schedule::Constant(0.3), Schedule::Step { before: 0.2, after: 0.8, at: 0.5 }, Schedule::Ramp { from: 0.1, to: 0.9, start: 0.2, duration: 0.6 }] {
        same(&s);
    }
    same(sim.controller.force_policy());
    same(sim.controller.last.as_ref().unwrap());
    same(&sim.controller);
    same(&ZeroTorque::new(14));
    same(&ChainController::from(sim.controller.clone()));
    same(&ChainController::Zero(ZeroTorque::new(14)));
    same(sim.options());
    same(sim.record());
    same(&sim);
    let free = Simulation::new(plant.clone(), ZeroTorque::new(14), SimOptions::default(), &two_pandas_box(0.5).1, &[0.0; 14]).unwrap();
    same(&free);
    // Compact: the 11-row record of 14 joints is its numbers and little more.
    let rec = sim.record();
    let numbers = 8 * (rec.t.len() + rec.q.len() + rec.qd.len() + rec.tau.len() + rec.object_pose.len());
    assert!(same(rec) < numbers * 3, "{} bytes", same(rec));
}

/// `f` refuses `bytes` with an error that `ok` accepts.
fn refused<T: Saved>(bytes: &[u8], ok: impl Fn(&StateError) -> bool) {
    match T::from_bytes(bytes) {
        Ok(_) => panic!("{} accepted bad bytes", T::KIND),
        Err(e) => assert!(ok(&e), "{}: unexpected error {e:?}", T::KIND),
    }
}

#[test]
fn bytes_of_another_kind_version_or_format_are_refused() {
    let bytes = Schedule::Ramp { from: 0.1, to: 0.9, start: 0.2, duration: 0.6 }.to_bytes();
    refused::<Schedule>(&bytes[..5], |e| matches!(e, StateError::TooShort { len: 5 }));
    let mut b = bytes.clone();
    b[0] = b'X';
    refused::<Schedule>(&b, |e| matches!(e, StateError::Magic { .. }));
    let mut b = bytes.clone();
    b[4] = 1;
    refused::<Schedule>(&b, |e| matches!(e, StateError::Version { found: 1, expected: FORMAT_VERSION }));
    refused::<WrenchReference>(&bytes, |e| matches!(e, StateError::Kind { expected: StateKind::WrenchReference, found } if found == "Schedule"));
    let mut b = bytes.clone();
    b[6] = 200;
    refused::<Schedule>(&b, |e| matches!(e, StateError::Kind { found, .. } if found == "kind code 200"));
    let mut b = bytes.clone();
    b.push(0);
    refused::<Schedule>(&b, |e| matches!(e, StateError::Trailing { count: 1, .. }));
    let err = Schedule::from_bytes(&b).unwrap_err().to_string();
    assert_eq!(err, "Schedule state: 1 bytes after the end of the state");
    // A simulation of one controller type is not read as one of another.
    let free = Simulation::new(two_pandas_box(0.5).0, ZeroTorque::new(14), SimOptions::default(), &two_pandas_box(0.5).1, &[0.0; 14]).unwrap();
    refused::<Simulation<DecoupledController>>(&free.to_bytes(), |e| matches!(e, StateError::Kind { expected: StateKind::DecoupledController, .. }));
}

#[test]
fn truncated_or_flipped_bytes_give_errors_not_panics() {
    let mut sim = lift(Integrator::Rk4, 1);
    sim.run(0.002).unwrap();
    let small: Vec<Vec<u8>> = vec![sim.controller.force_policy().to_bytes(), Schedule::Step { before: 0.2, after: 0.8, at: 0.5 }.to_bytes(), sim.record().to_bytes()];
    for bytes in &small {
        for len in 0..bytes.len() {
            assert!(ForcePolicy::from_bytes(&bytes[..len]).is_err());
            assert!(Schedule::from_bytes(&bytes[..len]).is_err());
            assert!(Record::from_bytes(&bytes[..len]).is_err());
        }
        for i in 0..bytes.len() {
            for bit in [0x01u8, 0x80] {
                let mut b = bytes.clone();
                b[i] ^= bit;
                // Either refused or a state of its kind that passes its checks: never a panic.
                let _ = ForcePolicy::from_bytes(&b);
                let _ = Schedule::from_bytes(&b);
                let _ = Record::from_bytes(&b);
            }
        }
    }
    // The whole simulation: every 97th prefix, a byte flipped every 61 bytes.
    let bytes = sim.to_bytes();
    for len in (0..bytes.len()).step_by(97) {
        assert!(Simulation::<DecoupledController>::from_bytes(&bytes[..len]).is_err());
    }
    for i in (HEADER_LEN..bytes.len()).step_by(61) {
        let mut b = bytes.clone();
        b[i] ^= 0x5a;
        let _ = Simulation::<DecoupledController>::from_bytes(&b);
    }
}

/// A varint as postcard writes it.
fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

#[test]
fn huge_claimed_lengths_allocate_nothing_they_claim() {
    // A record of 14 joints of two arms whose first channel claims 2^60 entries, a model whose
    // joint list claims 2^40 joints and a string of 2^50 bytes: each refused, within a small
    // budget.
    let mut header = MAGIC.to_vec();
    header.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    let mut rec = header.clone();
    rec.extend_from_slice(&StateKind::Record.code().to_le_bytes());
    for size in [14, 2, 6] {
        varint(size, &mut rec);
    }
    varint(1 << 60, &mut rec);
    rec.extend_from_slice(&[0u8; 64]);
    let mut model = header.clone();
    model.extend_from_slice(&StateKind::Model.code().to_le_bytes());
    varint(1 << 40, &mut model);
    varint(1 << 50, &mut model);
    model.extend_from_slice(b"abc");
    let mut zero = header;
    zero.extend_from_slice(&StateKind::ZeroTorque.code().to_le_bytes());
    varint(1 << 62, &mut zero);
    std::thread::spawn(move || {
        alloc::begin_case(16 << 20);
        alloc::set_capped(true);
        let r = Record::from_bytes(&rec);
        let m = Model::from_bytes(&model);
        let z = ZeroTorque::from_bytes(&zero);
        alloc::set_capped(false);
        assert!(!alloc::over_cap(), "peak {} bytes", alloc::peak());
        assert!(matches!(r, Err(StateError::Payload { kind: StateKind::Record, .. })), "{r:?}");
        assert!(matches!(m, Err(StateError::Payload { kind: StateKind::Model, .. })), "{m:?}");
        assert!(matches!(z, Err(StateError::TooLarge { .. })), "{:?}", z.map(|_| ()));
    })
    .join()
    .unwrap();
}

#[test]
fn states_that_do_not_fit_are_refused_with_typed_errors() {
    let mut sim = lift(Integrator::Rk4, 1);
    sim.run(0.005).unwrap();
    let k = StateKind::Simulation;
    let again = |s: &SimulationState<DecoupledControllerState>| Simulation::<DecoupledController>::from_bytes(&encode(k, s));
    let base = sim.to_state();
    // A controller for a plant with another number of joints.
    let free = Simulation::new(sim.plant().clone(), ZeroTorque::new(14), SimOptions::default(), &two_pandas_box(0.5).1, &[0.0; 14]).unwrap();
    let mut s = free.to_state();
    s.controller = 12;
    assert!(matches!(Simulation::<ZeroTorque>::from_bytes(&encode(k, &s)), Err(StateError::Length { what, expected: 14, got: 12, .. }) if what == "controller joints"));
    // The run state's vectors and the record's channels against the plant's joints.
    let mut s = base.clone();
    s.run.q.pop();
    assert!(matches!(again(&s), Err(StateError::Restore { source: chaindyn::sim::closed_chain::RestoreError::Length { what: "q", expected: 14, got: 13 }, .. })));
    let mut s = base.clone();
    s.run.record.qd.push(0.0);
    assert!(matches!(again(&s), Err(StateError::Restore { source: chaindyn::sim::closed_chain::RestoreError::Record { channel: 2, .. }, .. })));
    let mut r = sim.record().clone();
    r.tau.pop();
    assert!(matches!(Record::from_bytes(&encode(StateKind::Record, &r)), Err(StateError::Length { .. })));
    // Not finite where finite is required.
    let mut s = base.clone();
    s.run.t = f64::NAN;
    assert!(matches!(again(&s), Err(StateError::Restore { source: chaindyn::sim::closed_chain::RestoreError::NotFinite { what: "t" }, .. })));
    let mut s = base.clone();
    s.controller.integral[3] = f64::INFINITY;
    assert!(matches!(again(&s), Err(StateError::NotFinite { what, .. }) if what == "integral"));
    // Values out of range, caught by the types' own checks and constructors.
    let mut s = base.clone();
    s.controller.q0.pop();
    assert!(matches!(again(&s), Err(StateError::Length { what, expected: 14, got: 13, .. }) if what == "q0"));
    let mut s = base.clone();
    s.controller.gains.kp[0] = -1.0;
    assert!(matches!(again(&s), Err(StateError::Gain { .. })));
    let mut s = base.clone();
    s.controller.c1 = Schedule::Constant(1.5);
    assert!(matches!(again(&s), Err(StateError::ClosedChain { source: chaindyn::ClosedChainError::LoadDistribution { .. }, .. })));
    let mut s = base.clone();
    s.controller.selection = vec![0; s.controller.selection.len()];
    assert!(matches!(again(&s), Err(StateError::ClosedChain { .. })));
    let mut s = base.clone();
    s.controller.warm_start = vec![99];
    assert!(matches!(again(&s), Err(StateError::WarmStart { .. })));
    let mut s = base.clone();
    s.options.dt = -1.0;
    assert!(matches!(again(&s), Err(StateError::Restore { .. })));
    let mut s = base.clone();
    two_arms(&mut s.plant).c1 = 2.0;
    assert!(matches!(again(&s), Err(StateError::ClosedChain { kind: StateKind::Simulation, source: chaindyn::ClosedChainError::LoadDistribution { .. } })));
    let mut s = base.clone();
    two_arms(&mut s.plant).object.mass = -1.0;
    assert!(matches!(again(&s), Err(StateError::ClosedChain { source: chaindyn::ClosedChainError::ObjectMass { .. }, .. })));
    let mut s = base.clone();
    two_arms(&mut s.plant).object.contacts[1] = GraspContact::Point { friction: -1.0 };
    assert!(matches!(again(&s), Err(StateError::ClosedChain { source: chaindyn::ClosedChainError::GraspContact { index: 2, .. }, .. })));
    // A model's parts: as the URDF path refuses them.
    let m = chaindyn::models::panda();
    let model = |f: &dyn Fn(&mut ModelState)| {
        let mut s = m.to_state();
        f(&mut s);
        Model::from_bytes(&encode(StateKind::Model, &s)).map(|_| ())
    };
    assert!(matches!(model(&|s| s.inertias.pop().map(|_| ()).unwrap()), Err(StateError::Length { .. })));
    assert!(matches!(model(&|s| s.joints[2].axis *= 2.0), Err(StateError::OutOfRange { .. })));
    assert!(matches!(model(&|s| s.joints[2].placement.rotation[(0, 0)] = 3.0), Err(StateError::Pose { .. })));
    assert!(matches!(model(&|s| s.joints[1].lower = 5.0), Err(StateError::Model { source: chaindyn::ModelError::LimitsReversed { .. }, .. })));
    assert!(matches!(model(&|s| s.inertias[3].mass = f64::NAN), Err(StateError::Model { source: chaindyn::ModelError::BadNumber { .. }, .. })));
    assert!(matches!(model(&|s| s.gravity[2] = f64::INFINITY), Err(StateError::Model { source: chaindyn::ModelError::NonFiniteGravity, .. })));
    assert!(matches!(model(&|s| s.joints.clear()), Err(StateError::Model { source: chaindyn::ModelError::NoJoints { .. }, .. })));
    assert!(matches!(
        model(&|s| for b in s.inertias.iter_mut().skip(4) {
            *b = chaindyn::Inertia::zero();
        }),
        Err(StateError::Model { source: chaindyn::ModelError::SingularMassMatrix { .. }, .. })
    ));
}

#[test]
fn contact_records_and_options_round_trip_and_misfits_are_refused() {
    use chaindyn::contact::ContactKind;
    for wrist in [false, true] {
        let make = if wrist { crate::common::task::wrist_simulation } else { crate::common::task::simulation };
        let mut sim = make(1.0, 1.0, ContactKind::Point, 1e-3, true);
        sim.run(0.005).unwrap();
        let rec = sim.record().clone();
        let bytes = rec.to_bytes();
        let copy = ContactRecord::from_bytes(&bytes).unwrap();
        // Debug prints every f64 so that it parses back to the same bits.
        assert_eq!(format!("{copy:?}"), format!("{rec:?}"));
        assert_eq!(copy.to_bytes(), bytes);
        assert_eq!(round(sim.options()), *sim.options());
        let again = |r: &ContactRecord| ContactRecord::from_bytes(&encode(StateKind::ContactRecord, r));
        let mut r = rec.clone();
        r.q.pop();
        assert!(matches!(again(&r), Err(StateError::Length { what, .. }) if what == "record q"));
        let mut r = rec.clone();
        r.tipped.push(true);
        assert!(matches!(again(&r), Err(StateError::Length { what, .. }) if what == "record tipped"));
        let mut r = rec.clone();
        r.d = 7;
        assert!(matches!(again(&r), Err(StateError::TooLarge { limit: 6, got: 7, .. })));
    }
    let o = ContactSimOptions { projection_iterations: 0, ..ContactSimOptions::default() };
    assert!(matches!(ContactSimOptions::from_bytes(&encode(StateKind::ContactSimOptions, &o)), Err(StateError::ContactOptions { .. })));
}

#[test]
fn closed_chain_results_round_trip_and_misfits_are_refused() {
    let dense = |rows: usize, cols: usize, seed: f64| Dense::new(rows, cols, (0..rows * cols).map(|i| (i as f64 * 0.37 + seed).sin()).collect());
    let six = |seed: f64| Vec6::from_fn(|i, _| (i as f64 + seed).cos());
    let m6 = |seed: f64| nalgebra::Matrix6::from_fn(|i, j| (i as f64 * 6.0 + j as f64 + seed).sin());
    let (n1, n2) = (7, 6);
    let n = n1 + n2;
    let terms = ChainTerms {
        d_star: dense(n, n, 0.1),
        a_star: dense(6, n, 0.2),
        c: vec![0.5; n],
        h_a: vec![-0.5; n],
        h_b_qd: vec![0.25; n],
        a_star_dot_qd: six(0.3),
        g: dense(6, n, 0.4),
        lambda: m6(0.5),
        object_pose: SE3::from_xyz_rpy([0.1, 0.2, 0.3], [0.3, -0.2, 0.1]).to_homogeneous(),
        object_twist: six(0.6),
        l: [m6(0.7), m6(0.8)],
        j_prime: [dense(6, n1, 0.9), dense(6, n2, 1.0)],
        beta: [six(1.1), six(1.2)],
        r: [nalgebra::Vector3::new(0.1, 0.0, -0.1), nalgebra::Vector3::new(-0.1, 0.0, 0.1)],
        h_c: six(1.3),
    };
    let dynamics = ChainDynamics { batch: Some(2), dof: n, qdd: vec![1.5; 2 * n], eps: vec![0.1; 12], y: vec![0.2; 12], f1: vec![0.3; 12], f2: vec![0.4; 12] };
    let reduction = ChainReduction {
        kind: chaindyn::closed_chain::reduction::ReductionKind::Given,
        selection: vec![],
        pi: dense(n, 6, 1.4),
        sigma: dense(n, n - 6, 1.5),
        b: dense(n - 6, n, 1.6),
        b_dot_qd: vec![0.0; n - 6],
        nu: vec![0.7; n - 6],
        t: dense(n, n, 1.7),
        given: Some((dense(n - 6, n, 1.6), vec![0.0; n - 6])),
    };
    fn back<T: Saved + PartialEq + std::fmt::Debug>(x: &T) {
        let bytes = x.to_bytes();
        assert_eq!(T::from_bytes(&bytes).unwrap(), *x);
        for len in 0..bytes.len() {
            assert!(T::from_bytes(&bytes[..len]).is_err());
        }
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x81;
            let _ = T::from_bytes(&b);
        }
    }
    back(&terms);
    back(&dynamics);
    back(&reduction);
    back(&ChainDynamics { batch: None, qdd: vec![1.5; n], eps: vec![0.1; 6], y: vec![0.2; 6], f1: vec![0.3; 6], f2: vec![0.4; 6], ..dynamics.clone() });
    let mut t = terms.clone();
    t.d_star = dense(n, n - 1, 0.1);
    assert!(matches!(ChainTerms::from_bytes(&t.to_bytes()), Err(StateError::Length { what, expected: 13, got: 12, .. }) if what == "terms D_star columns"));
    let mut t = terms.clone();
    t.c[3] = f64::NAN;
    assert!(matches!(ChainTerms::from_bytes(&t.to_bytes()), Err(StateError::NotFinite { what, .. }) if what == "terms C"));
    let mut t = terms;
    t.j_prime[0] = dense(6, chaindyn::model::MAX_DOF + 1, 0.0);
    assert!(matches!(ChainTerms::from_bytes(&t.to_bytes()), Err(StateError::TooLarge { limit: 1000, got: 1001, .. })));
    let mut d = dynamics.clone();
    d.batch = Some(usize::MAX);
    assert!(matches!(ChainDynamics::from_bytes(&d.to_bytes()), Err(StateError::Length { what, .. }) if what == "dynamics eps"));
    let mut r = reduction.clone();
    r.given = None;
    assert!(matches!(ChainReduction::from_bytes(&r.to_bytes()), Err(StateError::Length { .. })));
    let mut r = reduction;
    r.selection = vec![13];
    assert!(matches!(ChainReduction::from_bytes(&r.to_bytes()), Err(StateError::TooLarge { limit: 12, got: 13, .. })));
    assert!(matches!(ChainTerms::from_bytes(&dynamics.to_bytes()), Err(StateError::Kind { expected: StateKind::ChainTerms, .. })));
}

/// The two-arm plant of a saved simulation's state.
fn two_arms(p: &mut chaindyn::state::ChainPlantState) -> &mut chaindyn::state::DualArmModelState {
    match p {
        chaindyn::state::ChainPlantState::Two(p) => p,
        chaindyn::state::ChainPlantState::Many(_) => panic!("a two-arm plant"),
    }
}
