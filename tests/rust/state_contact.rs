//! `chaindyn::state` on the contact side: a contact simulation saved mid-run continues bit for
//! bit (a rigid arm and a compliant wrist, RK4 and semi-implicit Euler, a custom contact that
//! takes its reference from the simulation), every contact-side kind makes the same bytes again
//! after a round trip, truncated or flipped bytes give a `StateError` and never a panic, and a
//! state that does not fit its parts (another kind, another trajectory type, a contact of
//! another size, another arm) is refused with the typed error.

use crate::common::task;
use crate::common::*;

use chaindyn::contact::*;
use chaindyn::control::*;
use chaindyn::sim::*;
use chaindyn::state::*;
use chaindyn::{Vec6, SE3};
use nalgebra::{Matrix3, Matrix6, Vector3};

fn round<T: Saved>(x: &T) -> T {
    T::from_bytes(&x.to_bytes()).unwrap()
}

/// Every channel of two contact records, bit for bit (Debug prints each f64 so that it parses
/// back to the same bits).
fn same_records(a: &ContactRecord, b: &ContactRecord, what: &str) {
    assert_eq!(a.t.len(), b.t.len(), "{what}: rows");
    for (name, x, y) in [
        ("t", &a.t, &b.t),
        ("q", &a.q, &b.q),
        ("qd", &a.qd, &b.qd),
        ("env_q", &a.env_q, &b.env_q),
        ("env_v", &a.env_v, &b.env_v),
        ("ee_q", &a.ee_q, &b.ee_q),
        ("ee_v", &a.ee_v, &b.ee_v),
        ("drift", &a.drift, &b.drift),
    ] {
        let bits = |v: &Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(x), bits(y), "{what}: channel {name}");
    }
    for (name, x, y) in [("fc", &a.fc, &b.fc), ("f2c", &a.f2c, &b.f2c), ("f_r", &a.f_r, &b.f_r), ("applied", &a.applied, &b.applied), ("motion_error", &a.motion_error, &b.motion_error), ("force_error", &a.force_error, &b.force_error)] {
        let bits = |v: &Vec<Vec6>| v.iter().flat_map(|x| x.iter().map(|x| x.to_bits())).collect::<Vec<_>>();
        assert_eq!(bits(x), bits(y), "{what}: channel {name}");
    }
    assert_eq!(a.separated, b.separated, "{what}: separated");
    assert_eq!(a.tipped, b.tipped, "{what}: tipped");
    assert_eq!(a.limits, b.limits, "{what}: limits");
    assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}: the whole record");
}

/// `sim` and its copy made from its bytes now, run on for `duration`: the same record, state
/// and bytes.
fn continues<T: Trajectory + Saved>(sim: &mut ContactSimulation<T>, duration: f64, what: &str) {
    let bytes = sim.to_bytes();
    let mut copy = ContactSimulation::<T>::from_bytes(&bytes).unwrap();
    assert_eq!(copy.to_bytes(), bytes, "{what}: the copy saves to the same bytes");
    sim.run(duration).unwrap();
    copy.run(duration).unwrap();
    same_records(sim.record(), copy.record(), what);
    let bits = |s: &nalgebra::DVector<f64>| s.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(sim.state()), bits(copy.state()), "{what}: the final state");
    assert_eq!(sim.time().to_bits(), copy.time().to_bits(), "{what}: time");
    assert_eq!(sim.steps(), copy.steps());
    assert_eq!(copy.to_bytes(), sim.to_bytes(), "{what}: the copy continues bit for bit");
}

#[test]
fn a_contact_simulation_saved_mid_run_continues_bit_for_bit() {
    for wrist in [false, true] {
        for (kind, integrator) in [(ContactKind::Point, Integrator::Rk4), (ContactKind::Face, Integrator::SemiImplicitEuler)] {
            let what = format!("wrist {wrist}, {kind:?}, {integrator:?}");
            let mut sim = if wrist {
                task::wrist_simulation_in(MotionFrame::Surface, true, 1.0, 1.0, kind.clone(), 1e-3, true)
            } else {
                task::simulation_in(MotionFrame::Surface, true, 1.0, 1.0, kind.clone(), 1e-3, true)
            };
            sim.set_integrator(integrator);
            // Fresh (the initial state not yet recorded), then mid-run.
            continues(&mut sim, 0.004, &format!("{what}, fresh"));
            assert!(sim.controller().measured_f2c.is_some() && sim.controller().integral != Vec6::zeros(), "{what}: a run state to save");
            continues(&mut sim, 0.01, &what);
            assert_eq!(sim.record().t.len(), 15);
        }
    }
}

#[test]
fn a_custom_contact_continues_on_the_reference_the_simulation_took() {
    let robot = panda(SE3::identity());
    let traj = task::circle();
    let start = traj.sample(0.0);
    let q0 = ik(&robot, &start.pose, &task::SEED);
    let mut sc = [Vec6::zeros(); 3];
    sc[0][2] = 1.0;
    sc[1][3] = 1.0;
    sc[2][4] = 1.0;
    let contact = Contact::new(ContactKind::Custom { sc: Subspace::from_columns(&sc), t2: None, unilateral: Some(0) }, SE3::identity()).unwrap();
    assert!(contact.reference().is_none());
    let gains = HybridGains { kp: 400.0, kd: 40.0, kp_rot: 400.0, kd_rot: 40.0, ki_force: 0.5 };
    let ctrl = HybridController::new(AnyTrajectory::Circle(traj), ForceProfile::constant(&[task::FORCE, 0.0, 0.0]), gains);
    let env = Environment::Fixed { pose: SE3::from_translation(Vector3::from(task::PLATE)) };
    let options = ContactSimOptions { posture: Some(Posture { q_rest: q0.clone(), kp: 20.0, kd: 5.0 }), ..Default::default() };
    let mut sim = ContactSimulation::new(robot, env, contact, ctrl, options, &q0, &[0.0; 7], &[], &[]).unwrap();
    sim.run(0.005).unwrap();
    assert!(sim.contact().reference().is_some());
    continues(&mut sim, 0.01, "custom contact");
}

fn change_of_basis() -> ChangeOfBasis {
    let a = Matrix6::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4);
    let phi = a * a.transpose() + Matrix6::identity() * 0.5;
    let sc = Subspace::from_column_major(&(0..24).map(|i| ((i * 5) % 13) as f64 / 13.0 - 0.5).collect::<Vec<_>>());
    ChangeOfBasis::from(&phi, &sc, None).unwrap()
}

fn contacts() -> Vec<Contact> {
    let surface = SE3::from_xyz_rpy([0.1, -0.2, 0.3], [0.3, -0.1, 0.7]);
    let sc = Subspace::from_column_major(&(0..30).map(|i| ((i * 5) % 13) as f64 / 13.0 - 0.5).collect::<Vec<_>>());
    let t2 = reciprocal_complement(&sc).unwrap();
    let t2 = Subspace::from_column_major(&t2.padded().as_slice()[..6].iter().map(|x| x * 3.0).collect::<Vec<_>>());
    vec![
        Contact::new(ContactKind::Point, SE3::identity()).unwrap(),
        Contact::new(ContactKind::Face, surface).unwrap().with_face_extent([0.02, 0.03]).unwrap(),
        Contact::new(ContactKind::Custom { sc, t2: Some(t2), unilateral: Some(0) }, surface).unwrap().with_reference(SE3::from_xyz_rpy([0.0, 0.0, 0.01], [0.1, 0.0, 0.0])).unwrap(),
    ]
}

fn environments() -> Vec<Environment> {
    let body = RigidBody::new(2.5, Vector3::new(0.02, -0.01, 0.03), Matrix3::from_diagonal(&Vector3::new(0.05, 0.04, 0.03))).unwrap();
    vec![
        Environment::Fixed { pose: SE3::from_xyz_rpy([0.5, 0.0, 0.3], [0.0, 0.1, 0.0]) },
        Environment::FreeBody { body, gravity: Vector3::new(0.1, 0.0, -9.7) },
        task::plate_env(1.0, 1.0, &Vector3::new(0.55, 0.0, 0.25)),
    ]
}

fn hybrid(traj: AnyTrajectory, d: usize) -> SizedHybridController<AnyTrajectory> {
    let mut force = ForceProfile::constant(&[5.0, 0.1, -0.2][..d]);
    force.rate[0] = 1.0;
    let gains = HybridGains { kp: 300.0, kd: 30.0, kp_rot: 100.0, kd_rot: 10.0, ki_force: 2.0 };
    let mut controller = HybridController::new(traj, force, gains).in_frame(MotionFrame::Surface).with_constraint_feedforward(true).unwrap();
    controller.update_integral(0.01, 0.01, &Vec6::new(4.0, 0.2, -0.1, 0.0, 0.0, 0.0), d);
    controller.measured_transmission = Vec6::new(0.1, -0.2, 0.3, 0.0, 0.01, -0.02);
    SizedHybridController { controller, d }
}

fn solution() -> ContactSolution {
    let cb = change_of_basis();
    let phi = Matrix6::identity() * 2.0;
    let w = Vec6::new(0.1, -0.2, 0.3, 0.4, -0.5, 0.6);
    contact_dynamics(&cb, &phi, &w, &(w * 2.0), &Matrix6::zeros(), &Vec6::zeros(), &(w * 0.5)).unwrap()
}

#[test]
fn every_contact_state_kind_round_trips_to_the_same_bytes() {
    fn same<T: Saved>(x: &T) -> Vec<u8> {
        let bytes = x.to_bytes();
        assert_eq!(peek_kind(&bytes).unwrap(), Ok(T::KIND));
        assert_eq!(T::from_bytes(&bytes).unwrap().to_bytes(), bytes, "{}", T::KIND);
        bytes
    }
    same(&change_of_basis());
    for c in contacts() {
        same(&c);
        assert_eq!(round(&c), c);
    }
    for e in environments() {
        same(&e);
        assert_eq!(round(&e), e);
    }
    let wr = task::wrist();
    same(&wr.wrist);
    same(&wr);
    assert_eq!(round(&wr), wr);
    let circle = task::circle();
    same(&circle);
    let tilted = Circle::new(Vector3::new(0.5, 0.1, 0.3), Vector3::new(0.0, 0.3, 1.0), Vector3::x(), 0.07, 3.0, Matrix3::identity()).unwrap();
    assert_eq!(round(&tilted), tilted, "a normalised axis is kept as it is");
    let pose = PoseReference::MinimumJerk { from: SE3::identity(), to: SE3::from_xyz_rpy([0.1, 0.0, 0.2], [0.0, 0.1, 0.0]), start: 0.1, duration: 0.7 };
    for t in [AnyTrajectory::Circle(tilted), AnyTrajectory::Pose(pose)] {
        same(&t);
        let c = hybrid(t, 3);
        same(&c);
        let back = round(&c);
        assert_eq!((back.d, back.controller.integral, back.controller.measured_f2c), (3, c.controller.integral, c.controller.measured_f2c));
    }
    same(&SizedHybridController { controller: HybridController::new(circle, ForceProfile::constant(&[10.0]), HybridGains::DEFAULT), d: 1 });
    let sol = solution();
    same(&sol);
    assert_eq!(round(&sol), sol);
    let mut sim = task::wrist_simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
    sim.run(0.003).unwrap();
    same(&sim);
}

/// Every prefix of `bytes` and every byte flipped (two ways): refused, or a state of its kind
/// that passes its checks; never a panic.
fn hostile<T: Saved>(bytes: &[u8], step: usize) {
    for len in (0..bytes.len()).step_by(step) {
        assert!(T::from_bytes(&bytes[..len]).is_err(), "{}: a prefix of {len} bytes was accepted", T::KIND);
    }
    for i in (0..bytes.len()).step_by(step) {
        for bit in [0x01u8, 0x80] {
            let mut b = bytes.to_vec();
            b[i] ^= bit;
            let _ = T::from_bytes(&b);
        }
    }
}

#[test]
fn truncated_or_flipped_contact_states_give_errors_not_panics() {
    hostile::<ChangeOfBasis>(&change_of_basis().to_bytes(), 1);
    for c in contacts() {
        hostile::<Contact>(&c.to_bytes(), 1);
    }
    for e in environments().iter().take(2) {
        hostile::<Environment>(&e.to_bytes(), 1);
    }
    hostile::<Environment>(&environments()[2].to_bytes(), 7);
    hostile::<WristRobot>(&task::wrist().to_bytes(), 1);
    hostile::<Circle>(&task::circle().to_bytes(), 1);
    hostile::<SizedHybridController<AnyTrajectory>>(&hybrid(AnyTrajectory::Circle(task::circle()), 3).to_bytes(), 1);
    hostile::<ContactSolution>(&solution().to_bytes(), 1);
    let mut sim = task::simulation(1.0, 1.0, ContactKind::Point, 1e-3, true);
    sim.run(0.002).unwrap();
    hostile::<ContactSimulation<Circle>>(&sim.to_bytes(), 41);
}

#[test]
fn contact_states_that_do_not_fit_are_refused_with_typed_errors() {
    // Another kind, another trajectory type.
    let point = contacts().remove(0).to_bytes();
    assert!(matches!(Environment::from_bytes(&point), Err(StateError::Kind { expected: StateKind::Environment, found }) if found == "Contact"));
    let mut sim = task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
    sim.run(0.003).unwrap();
    let err = ContactSimulation::<AnyTrajectory>::from_bytes(&sim.to_bytes()).err().unwrap();
    assert!(matches!(&err, StateError::Kind { expected: StateKind::Trajectory, found } if found == "ContactSimulation of a Circle"), "{err:?}");
    let err = SizedHybridController::<Circle>::from_bytes(&hybrid(AnyTrajectory::Circle(task::circle()), 3).to_bytes()).err().unwrap();
    assert!(matches!(&err, StateError::Kind { expected: StateKind::Circle, .. }), "{err:?}");
    // A contact of another size than the record's and the controller's (d = 3).
    let again = |s: &ContactSimulationState<Circle>| ContactSimulation::<Circle>::from_bytes(&encode(StateKind::ContactSimulation, s));
    let state = sim.to_state();
    let mut s = state.clone();
    s.contact = ContactState { kind: ContactKind::Point, surface: SE3::identity(), face_extent: None, reference: None };
    let err = again(&s).err().unwrap();
    assert!(matches!(&err, StateError::OutOfRange { what, .. } if what == "controller integral beyond its first 1 entries"), "{err:?}");
    // With the controller's entries beyond d = 1 cleared, the record's d is refused.
    let head = |v: &Vec6| Vec6::new(v[0], 0.0, 0.0, 0.0, 0.0, 0.0);
    s.controller.integral = head(&s.controller.integral);
    s.controller.measured_f2c = s.controller.measured_f2c.as_ref().map(head);
    let err = again(&s).err().unwrap();
    assert!(matches!(&err, StateError::ContactRestore { source: ContactRestoreError::Length { what: "record d", expected: 1, got: 3 }, .. }), "{err:?}");
    assert_eq!(err.to_string(), "ContactSimulation state: contact simulation state: record d has 3 entries, expected 1");
    // A controller with force beyond the contact's d.
    let mut s = state.clone();
    s.contact = ContactState { kind: ContactKind::Point, surface: SE3::identity(), face_extent: None, reference: None };
    s.controller.force.start[2] = 1.0;
    assert!(matches!(again(&s), Err(StateError::OutOfRange { what, .. }) if what == "controller force start beyond its first 1 entries"));
    // Another arm: the state vector and the posture do not fit it.
    let mut s = state.clone();
    s.robot = spring_plate(SE3::identity(), 1.0).to_state();
    assert!(matches!(again(&s), Err(StateError::Length { what, expected: 3, got: 7, .. }) if what == "posture q_rest"), "{:?}", again(&s).err());
    let mut s = state.clone();
    s.options.posture = None;
    s.robot = spring_plate(SE3::identity(), 1.0).to_state();
    assert!(matches!(again(&s), Err(StateError::ContactRestore { source: ContactRestoreError::Length { what: "x", .. }, .. })));
    // Values the constructors refuse, and numbers that are not finite.
    let mut s = state.clone();
    s.run.t = f64::NAN;
    assert!(matches!(again(&s), Err(StateError::ContactRestore { source: ContactRestoreError::NotFinite { what: "t" }, .. })));
    let mut s = state.clone();
    s.controller.gains.kp = -1.0;
    assert!(matches!(again(&s), Err(StateError::Contact { source: ContactError::NotNonNegative { what: "kp", .. }, .. })));
    let mut s = state.clone();
    s.controller.integral[0] = f64::INFINITY;
    assert!(matches!(again(&s), Err(StateError::NotFinite { .. })));
    let mut s = state;
    s.options.dt = -1.0;
    assert!(matches!(again(&s), Err(StateError::ContactOptions { kind: StateKind::ContactSimulation, .. })));
    let wr = task::wrist();
    let mut w = wr.to_state();
    w.wrist.stiffness[(0, 0)] = -1.0;
    assert!(matches!(WristRobot::from_bytes(&encode(StateKind::WristRobot, &w)), Err(StateError::Contact { source: ContactError::WristMatrix { what: "stiffness", .. }, .. })));
    let mut w = wr.to_state();
    w.gains.kd = f64::NAN;
    assert!(matches!(WristRobot::from_bytes(&encode(StateKind::WristRobot, &w)), Err(StateError::OutOfRange { .. })));
    let mut c = task::circle();
    c.axis *= 2.0;
    assert!(matches!(Circle::from_bytes(&encode(StateKind::Circle, &c)), Err(StateError::OutOfRange { what, .. }) if what == "circle axis norm"));
    let mut sol = solution();
    sol.d = 7;
    assert!(matches!(ContactSolution::from_bytes(&encode(StateKind::ContactSolution, &sol)), Err(StateError::TooLarge { limit: 6, got: 7, .. })));
    let bad = ContactState { kind: ContactKind::Point, surface: SE3::identity(), face_extent: Some([0.1, 0.1]), reference: None };
    assert!(matches!(Contact::from_bytes(&encode(StateKind::Contact, &bad)), Err(StateError::Contact { source: ContactError::WrongContactKind { .. }, .. })));
    let plate = environments().remove(2);
    let Environment::Passive(m) = &plate else { unreachable!() };
    let bad = EnvironmentState::Passive { model: m.model().to_state(), stiffness: vec![1.0; 2], rest: m.rest().to_vec(), damping: m.damping().to_vec() };
    assert!(matches!(Environment::from_bytes(&encode(StateKind::Environment, &bad)), Err(StateError::Contact { source: ContactError::OptionLength { what: "stiffness", .. }, .. })));
}
