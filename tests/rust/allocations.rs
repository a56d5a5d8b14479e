//! Every algorithm is allocation-free once its `Data` exists: counted with a global allocator.

use crate::common;
use chaindyn::algorithms::*;
use chaindyn::Data;
use common::*;

use crate::alloc;
use alloc::allocations;

#[test]
fn arm_algorithms_allocate_nothing() {
    let mut r = rng(3);
    for n in [1, 6, 7, 12] {
        let (model, _) = random_model(&mut r, n);
        let n = model.dof();
        let mut d = Data::new(&model);
        let (q, qd, qdd) = (random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 2.0));
        let point = std::cell::RefCell::new(PointDerivatives::new(&model));
        let cases: Vec<(&str, Box<dyn Fn(&mut Data)>)> = vec![
            ("forward_kinematics", Box::new(|d| forward_kinematics(&model, d, &q))),
            ("frame_placements", Box::new(|d| frame_placements(&model, d))),
            ("tool_jacobian", Box::new(|d| { let _ = tool_jacobian(&model, d, &q); })),
            ("jdot_qdot", Box::new(|d| { let _ = jdot_qdot(&model, d, &q, &qd); })),
            ("jdot_qdot_spatial", Box::new(|d| { let _ = jdot_qdot_spatial(&model, d, &q, &qd); })),
            ("rnea", Box::new(|d| { let _ = rnea(&model, d, &q, &qd, &qdd); })),
            ("nonlinear_effects", Box::new(|d| { let _ = nonlinear_effects(&model, d, &q, &qd); })),
            ("gravity_torques", Box::new(|d| { let _ = gravity_torques(&model, d, &q); })),
            ("crba", Box::new(|d| { let _ = crba(&model, d, &q); })),
            ("forward_dynamics", Box::new(|d| { let _ = forward_dynamics(&model, d, &q, &qd, &qdd).unwrap(); })),
            ("rnea_derivatives", Box::new(|d| { let _ = rnea_derivatives(&model, d, &q, &qd, &qdd); })),
            ("forward_dynamics_derivatives", Box::new(|d| { let _ = forward_dynamics_derivatives(&model, d, &q, &qd, &qdd).unwrap(); })),
            ("op_space", Box::new(|d| { let _ = op_space(&model, d, &q, &qd).unwrap(); })),
            ("point_derivatives", Box::new(|d| {
                let mut out = point.borrow_mut();
                point_derivatives(&model, d, &q, &qd, &qdd, &nalgebra::Vector3::new(0.1, 0.0, -0.2), &mut out);
            })),
            ("kinetic_energy", Box::new(|d| { let _ = kinetic_energy(&model, d, &q, &qd); })),
            ("potential_energy", Box::new(|d| { let _ = potential_energy(&model, d, &q); })),
        ];
        for (name, f) in &cases {
            f(&mut d); // warm-up
            let count = allocations(|| f(&mut d));
            assert_eq!(count, 0, "{name} allocated {count} times (n = {n})");
        }
    }
    // The counter itself works (black_box: the optimiser may drop an unused allocation).
    assert!(allocations(|| drop(std::hint::black_box(vec![1.0f64; 4]))) > 0);
}

#[test]
fn closed_chain_algorithms_allocate_nothing() {
    use chaindyn::closed_chain::*;
    let (model, q0) = dual("panda", 0.4);
    let mut data = DualArmData::new(&model);
    let mut r = rng(4);
    let (q, qd) = closed_state(&model, &mut data, &q0, &mut r);
    let tau = random_vec(&mut r, model.dof(), 10.0);
    let mut red = Reduction::new(&model);
    let object = BChoice::Object(None);
    reduce(&model, &mut data, &q, &qd, &object, &mut red).unwrap();
    let fixed_object = red.choice();
    reduce(&model, &mut data, &q, &qd, &BChoice::Joints(None), &mut red).unwrap();
    let fixed_joints = red.choice();
    let mut qp = q.clone();
    let mut qdp = qd.clone();
    let reduced = std::cell::RefCell::new(ReducedDerivatives::new(&model));
    let given = BChoice::Given { b: red.b.map(|x| x + 0.1), b_dot_qd: red.b_dot_qd.map(|x| x + 0.2) };
    let cases: Vec<(&str, Box<dyn Fn(&mut DualArmData, &mut Reduction, &mut [f64], &mut [f64])>)> = vec![
        ("kinematic_terms", Box::new(|d, _, _, _| kinematic_terms(&model, d, &q, &qd))),
        ("terms", Box::new(|d, _, _, _| terms(&model, d, &q, &qd))),
        ("forward_dynamics", Box::new(|d, _, _, _| forward_dynamics(&model, d, &q, &qd, &tau).unwrap())),
        ("forward_dynamics_derivatives", Box::new(|d, _, _, _| { forward_dynamics_derivatives(&model, d, &q, &qd, &tau).unwrap(); })),
        ("reduce(object, fixed)", Box::new(|d, red, _, _| reduce(&model, d, &q, &qd, &fixed_object, red).unwrap())),
        ("reduce(joints, fixed)", Box::new(|d, red, _, _| reduce(&model, d, &q, &qd, &fixed_joints, red).unwrap())),
        ("reduce(joints, picked)", Box::new(|d, red, _, _| reduce(&model, d, &q, &qd, &BChoice::Joints(None), red).unwrap())),
        ("reduced_forward_dynamics", Box::new(|d, red, _, _| {
            reduce(&model, d, &q, &qd, &fixed_object, red).unwrap();
            reduced_forward_dynamics(&model, d, &tau, red).unwrap()
        })),
        ("reduced_forward_dynamics_derivatives(object, fixed)", Box::new(|d, red, _, _| {
            reduced_forward_dynamics_derivatives(&model, d, &q, &qd, &tau, &fixed_object, red, &mut reduced.borrow_mut()).unwrap();
        })),
        ("reduced_forward_dynamics_derivatives(joints, fixed)", Box::new(|d, red, _, _| {
            reduced_forward_dynamics_derivatives(&model, d, &q, &qd, &tau, &fixed_joints, red, &mut reduced.borrow_mut()).unwrap();
        })),
        ("reduced_forward_dynamics_derivatives(given)", Box::new(|d, red, _, _| {
            reduced_forward_dynamics_derivatives(&model, d, &q, &qd, &tau, &given, red, &mut reduced.borrow_mut()).unwrap();
        })),
        ("closure_error", Box::new(|d, _, _, _| { let _ = closure_error(&model, d, &q); })),
        ("project_configuration", Box::new(|d, _, qp, _| { project_configuration(&model, d, qp, 1e-12, 20).unwrap(); })),
        ("project_velocity", Box::new(|d, _, _, qdp| project_velocity(&model, d, &q, qdp).unwrap())),
    ];
    for (name, f) in &cases {
        f(&mut data, &mut red, &mut qp, &mut qdp);
        let count = allocations(|| f(&mut data, &mut red, &mut qp, &mut qdp));
        assert_eq!(count, 0, "{name} allocated {count} times");
    }
}

#[test]
fn controller_and_simulation_step_allocate_nothing() {
    use chaindyn::control::*;
    use chaindyn::sim::*;
    let (model, q) = two_pandas_box(0.5);
    let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap();
    ctrl.eps_ref = WrenchReference::Constant(chaindyn::Vec6::new(0.0, -20.0, 0.0, 0.0, 0.0, 0.0));
    let qd = vec![0.0; 14];
    let f = [chaindyn::Vec6::zeros(); 2];
    ctrl.torque(0.0, &q, &qd, Some(&f)).unwrap();
    assert_eq!(allocations(|| { ctrl.torque(0.001, &q, &qd, Some(&f)).unwrap(); }), 0, "controller torque");
    // Every force policy: the program's workspace is the controller's.
    let patch = chaindyn::closed_chain::grasp_contact::GraspContact::patch([0.1, 0.1], 0.5).unwrap();
    for internal in [InternalForcePolicy::Fixed, InternalForcePolicy::Friction { margin: 0.1, objective: ForceObjective::Squeeze, reference_weight: 0.0 }, InternalForcePolicy::Friction { margin: 0.1, objective: ForceObjective::Torque, reference_weight: 1e-3 }] {
        for load in [LoadDistribution::Schedule, LoadDistribution::Capacity, LoadDistribution::Optimal] {
            ctrl.set_force_policy(ForcePolicy { internal, load, contacts: vec![patch; 2] }).unwrap();
            ctrl.torque(0.002, &q, &qd, Some(&f)).unwrap();
            assert_eq!(allocations(|| { ctrl.torque(0.003, &q, &qd, Some(&f)).unwrap(); }), 0, "controller torque with {internal:?}, {load:?}");
        }
    }
    ctrl.set_force_policy(ForcePolicy::default()).unwrap();
    // Same arms: `same_dynamics` (checked every step) allocates nothing.
    assert_eq!(allocations(|| assert!(model.arm(0).same_dynamics(model.arm(0)))), 0, "same_dynamics");
    // Without a controller model (no arm terms to reuse), every stage evaluates its own.
    let mut free = Simulation::new(model.clone(), ZeroTorque::new(14), SimOptions::default(), &q, &qd).unwrap();
    free.run(0.005).unwrap();
    free.reserve(10);
    assert_eq!(allocations(|| free.step().unwrap()), 0, "ZeroTorque step");
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let opts = SimOptions { integrator, ..SimOptions::default() };
        let mut sim = Simulation::new(model.clone(), DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap(), opts, &q, &qd).unwrap();
        sim.run(0.01).unwrap();
        sim.reserve(10);
        let count = allocations(|| {
            for _ in 0..5 {
                sim.step().unwrap();
            }
        });
        assert_eq!(count, 0, "{integrator:?} step");
    }
    // Grasps held by friction: each row's margins are computed on the stack, and the stop
    // policy checks them without allocating.
    let contact = chaindyn::closed_chain::GraspContact::patch([0.04, 0.04], 0.5).unwrap();
    let held = model.with_object(model.object().clone().with_contacts([contact, contact]).unwrap());
    for on_slip in [SlipPolicy::Report, SlipPolicy::Stop] {
        let opts = SimOptions { on_slip, ..SimOptions::default() };
        let mut sim = Simulation::new(held.clone(), ZeroTorque::new(14), opts, &q, &qd).unwrap();
        // Without a squeeze the grasps let go at once: Stop refuses every step from the first.
        assert_eq!(sim.step().is_err(), on_slip == SlipPolicy::Stop);
        sim.reserve(10);
        let count = allocations(|| {
            let r = sim.step();
            assert_eq!(r.is_err(), on_slip == SlipPolicy::Stop);
        });
        assert_eq!(count, 0, "{on_slip:?} step with patch grasps");
    }
    // The summary's tally, fed each streamed row (the CLI's log path): limit flags, headroom
    // figures, policy counts and grasp margins in buffers made at its creation.
    let mut sim = Simulation::new(model.clone(), DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap(), SimOptions::default(), &q, &qd).unwrap();
    let mut tally = chaindyn::sim::summary::RunTally::new(&model);
    sim.reserve(1);
    sim.step().unwrap();
    tally.add(sim.record()).unwrap();
    sim.clear_record();
    sim.step().unwrap();
    assert_eq!(allocations(|| tally.add(sim.record()).unwrap()), 0, "RunTally::add of a row");
}

#[test]
fn contact_algorithms_allocate_nothing() {
    use chaindyn::contact::*;
    use chaindyn::control::hybrid::*;
    use nalgebra::{Matrix3, Vector3};
    // A whole simulation step: Panda on the spring plate, face contact (every stage evaluates
    // op_space for both mechanisms, the special basis, eq. (13), eq. (12), the rates, the
    // projection).
    for kind in [ContactKind::Face, ContactKind::Point] {
        // World-fixed trajectory, and the trajectory on the surface with the feedforward.
        for (frame, ff) in [(MotionFrame::World, false), (MotionFrame::Surface, true)] {
            let mut sim = task::simulation_in(frame, ff, 1.0, 1.0, kind.clone(), 1e-3, true);
            sim.step().unwrap();
            let count = allocations(|| {
                sim.step().unwrap();
            });
            assert_eq!(count, 0, "Simulation::step ({frame:?}) allocated {count} times");
        }
    }
    // The building blocks, for each environment.
    let robot = panda(chaindyn::SE3::identity());
    let mut rd = Data::new(&robot);
    let q = [0.1, -0.3, 0.2, -2.0, 0.1, 1.8, 0.7];
    let qd = [0.3, -0.2, 0.1, 0.4, -0.5, 0.2, 0.1];
    let body = RigidBody::new(2.0, Vector3::new(0.0, 0.0, 0.01), Matrix3::from_diagonal(&Vector3::new(0.02, 0.03, 0.04))).unwrap();
    let envs = [
        (Environment::Fixed { pose: chaindyn::SE3::identity() }, vec![], vec![]),
        (Environment::FreeBody { body, gravity: Vector3::new(0.0, 0.0, -9.81) }, Environment::free_body_state(&chaindyn::SE3::identity()), vec![0.1; 6]),
        (task::plate_env(1.0, 1.0, &Vector3::new(0.55, 0.0, 0.25)), vec![0.001, 0.01, -0.02], vec![0.01, 0.1, 0.2]),
    ];
    let contact = Contact::new(ContactKind::Face, chaindyn::SE3::identity()).unwrap();
    let gains = HybridGains { kp: 1.0, kd: 1.0, kp_rot: 1.0, kd_rot: 1.0, ki_force: 0.1 };
    let controller = HybridController::new(task::circle(), ForceProfile::constant(&[10.0, 0.0, 0.0]), gains);
    let mut cb = ChangeOfBasis::new();
    let mut tau = vec![0.0; 7];
    let mut qdd = vec![0.0; 7];
    let tau0 = vec![0.5; 7];
    let w = CompliantWrist { body, stiffness: nalgebra::Matrix6::identity() * 1e3, damping: nalgebra::Matrix6::identity(), rest: chaindyn::SE3::identity(), gravity: Vector3::new(0.0, 0.0, -9.81) };
    for (env, qe, ve) in &envs {
        let mut ed = env.new_data();
        let (mut qdot, mut vdot) = (vec![0.0; qe.len()], vec![0.0; ve.len()]);
        let mut run = || {
            let terms = arm_terms(&robot, &mut rd, &q, &qd).unwrap();
            env.terms(&mut ed, qe, ve, &terms.pose.translation).unwrap();
            let geom = contact.geometry(&ed.body_pose);
            let sa = contact.sdot_alpha(&geom, &terms.v, &ed.v);
            cb.compute(&terms.phi, &geom.sc, Some(&geom.t2)).unwrap();
            cb.compute(&terms.phi, &geom.sc, None).unwrap();
            let _ = reciprocal_complement(&geom.sc).unwrap();
            let out = controller.control(0.3, &terms, &geom, &cb);
            let sol = contact_dynamics(&cb, &terms.phi, &terms.b, &out.f_r, &ed.phi, &ed.b, &sa).unwrap();
            arm_torque(&robot, &mut rd, &out.f_r, Some(&tau0), &mut tau);
            arm_acceleration(&robot, &mut rd, &tau, &sol.fc, &mut qdd);
            env.derivative(&mut ed, qe, ve, &sol.fc, &mut qdot, &mut vdot);
            let _ = contact.position_error(&geom, &terms.pose);
            let wt = w.terms(&terms.pose, &terms.v);
            let _ = w.wrench(&terms.pose, &terms.v, &wt.pose, &wt.v);
            let _ = w.flange_target(&out.f_r, &wt.pose);
        };
        run();
        let count = allocations(&mut run);
        assert_eq!(count, 0, "contact building blocks allocated {count} times ({:?})", env.state_len());
    }
}

#[test]
fn wrist_contact_simulation_and_semi_implicit_euler_steps_allocate_nothing() {
    use chaindyn::contact::*;
    use chaindyn::control::hybrid::*;
    use chaindyn::sim::Integrator;
    // The compliant-wrist robot (arm op space at the flange, end effector, wrist, flange
    // controller, end-effector projection), for RK4 and semi-implicit Euler, and the rigid arm
    // with semi-implicit Euler and a tipping-aware face.
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let mut sim = task::wrist_simulation_in(MotionFrame::Surface, true, 1.0, 1.0, ContactKind::Face, 1e-3, true);
        sim.set_integrator(integrator);
        sim.step().unwrap();
        let count = allocations(|| {
            sim.step().unwrap();
        });
        assert_eq!(count, 0, "wrist Simulation::step ({integrator:?}) allocated {count} times");
        let count = allocations(|| {
            sim.flange_reference().unwrap();
        });
        assert_eq!(count, 0, "flange_reference allocated {count} times");
        let mut sim = task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
        sim.set_integrator(integrator);
        sim.step().unwrap();
        let count = allocations(|| {
            sim.step().unwrap();
        });
        assert_eq!(count, 0, "Simulation::step ({integrator:?}) allocated {count} times");
    }
    // A custom contact (position projection with its reference).
    let face = Contact::new(ContactKind::Face, chaindyn::SE3::identity()).unwrap();
    let g = face.geometry(&chaindyn::SE3::identity());
    let mut sim = task::simulation(1.0, 1.0, ContactKind::Custom { sc: g.sc, t2: None, unilateral: Some(0) }, 1e-3, true);
    sim.step().unwrap();
    let count = allocations(|| {
        sim.step().unwrap();
    });
    assert_eq!(count, 0, "custom-contact Simulation::step allocated {count} times");
    let contact = face.with_face_extent([0.02, 0.03]).unwrap();
    let count = allocations(|| {
        let _ = contact.unilateral_state(&g, &chaindyn::spatial::Vec6::new(10.0, 0.1, 0.2, 0.0, 0.0, 0.0), &nalgebra::Matrix3::identity());
    });
    assert_eq!(count, 0);
}

/// The batch functions build one workspace per block and then allocate nothing per row: in a
/// one-thread pool (one block, run on the thread that counts), a batch of 200 rows allocates
/// exactly as often as a batch of one row.
#[test]
fn batch_rows_allocate_nothing_after_the_workspace() {
    use chaindyn::batch;
    use chaindyn::closed_chain::DualArmData;
    let model = panda(chaindyn::SE3::identity());
    let n = model.dof();
    let (dual, q0) = dual("panda", 0.4);
    let n12 = dual.dof();
    let mut r = rng(5);
    let mut d = DualArmData::new(&dual);
    let (q12, qd12) = closed_state(&dual, &mut d, &q0, &mut r);
    let tau12 = random_vec(&mut r, n12, 10.0);
    // The object choice with its selection fixed (a picked selection is evaluated per row).
    let mut red = chaindyn::closed_chain::Reduction::new(&dual);
    chaindyn::closed_chain::reduce(&dual, &mut d, &q12, &qd12, &chaindyn::closed_chain::BChoice::Object(None), &mut red).unwrap();
    let choice = red.choice();
    let mut counts = |b: usize| {
        let (q, qd, u) = (random_vec(&mut r, b * n, 2.0), random_vec(&mut r, b * n, 2.0), random_vec(&mut r, b * n, 5.0));
        let (q12, qd12, tau12) = (q12.repeat(b), qd12.repeat(b), tau12.repeat(b));
        let (mut out, mut mass, mut qdd12, mut f1) = (vec![0.0; b * n], vec![0.0; b * n * n], vec![0.0; b * n12], vec![0.0; b * 6]);
        let mut dqdd12: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; b * n12 * n12]);
        let mut df: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; b * 6 * n12]);
        let mut red_out: [Vec<f64>; 2] = std::array::from_fn(|_| vec![0.0; b * n12]);
        let mut red_d: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; b * n12 * n12]);
        batch::with_threads(std::num::NonZeroUsize::new(1), || {
            [
                allocations(|| batch::forward_dynamics(&model, &q, &qd, &u, &mut out).unwrap()),
                allocations(|| batch::rnea(&model, &q, &qd, &u, &mut out)),
                allocations(|| batch::crba(&model, &q, &mut mass)),
                allocations(|| {
                    let out = batch::DualArmOut { qdd: &mut qdd12, f1: Some(&mut f1), ..Default::default() };
                    batch::dual_arm_forward_dynamics(&dual, &q12, &qd12, &tau12, out).unwrap()
                }),
                allocations(|| {
                    let ([a, b, c], [d, e, f]) = (&mut dqdd12, &mut df);
                    let out = batch::DualArmDerivativesOut { qdd: [a, b, c], f2: Some([d, e, f]), ..Default::default() };
                    batch::dual_arm_forward_dynamics_derivatives(&dual, &q12, &qd12, &tau12, out).unwrap()
                }),
                allocations(|| {
                    let k = n12 - 6;
                    let [nu_dot, eps] = &mut red_out;
                    let (nu_dot, eps) = (&mut nu_dot[..b * k], &mut eps[..b * 6]);
                    let [a, c, e] = &mut red_d;
                    let out = batch::ReducedDerivativesOut { nu_dot, eps, dnu_dot: [&mut a[..b * k * n12], &mut c[..b * k * k], &mut e[..b * k * n12]], ..Default::default() };
                    batch::dual_arm_reduced_forward_dynamics_derivatives(&dual, &q12, &qd12, &tau12, &choice, out).unwrap()
                }),
            ]
        })
        .unwrap()
    };
    let (one, many) = (counts(1), counts(200));
    for (name, (a, b)) in ["forward_dynamics", "rnea", "crba", "dual_arm_forward_dynamics", "dual_arm_forward_dynamics_derivatives", "dual_arm_reduced_forward_dynamics_derivatives"].iter().zip(one.iter().zip(&many)) {
        assert!(*a > 0, "{name}: the workspace is built inside the batch");
        assert_eq!(a, b, "{name}: a batch of 200 rows allocated {b} times, one row {a} times");
    }
}
