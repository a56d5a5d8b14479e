//! Every algorithm is allocation-free once its `Data` exists: counted with a global allocator.

mod common;
use chaindyn::algorithms::*;
use chaindyn::Data;
use common::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        COUNT.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        COUNT.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made on this thread while running `f`.
fn allocations(f: impl FnOnce()) -> usize {
    let before = COUNT.with(|c| c.get());
    f();
    COUNT.with(|c| c.get()) - before
}

#[test]
fn arm_algorithms_allocate_nothing() {
    let mut r = rng(3);
    for n in [1, 6, 7, 12] {
        let (model, _) = random_model(&mut r, n);
        let n = model.dof();
        let mut d = Data::new(&model);
        let (q, qd, qdd) = (random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 2.0));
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
            ("op_space", Box::new(|d| { let _ = op_space(&model, d, &q, &qd).unwrap(); })),
            ("kinetic_energy", Box::new(|d| { let _ = kinetic_energy(&model, d, &q, &qd); })),
            ("potential_energy", Box::new(|d| { let _ = potential_energy(&model, d, &q); })),
        ];
        for (name, f) in &cases {
            f(&mut d); // warm-up
            let count = allocations(|| f(&mut d));
            assert_eq!(count, 0, "{name} allocated {count} times (n = {n})");
        }
    }
    // The counter itself works.
    assert!(allocations(|| drop(vec![1.0f64; 4])) > 0);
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
    let cases: Vec<(&str, Box<dyn Fn(&mut DualArmData, &mut Reduction, &mut [f64], &mut [f64])>)> = vec![
        ("kinematic_terms", Box::new(|d, _, _, _| kinematic_terms(&model, d, &q, &qd))),
        ("terms", Box::new(|d, _, _, _| terms(&model, d, &q, &qd))),
        ("forward_dynamics", Box::new(|d, _, _, _| forward_dynamics(&model, d, &q, &qd, &tau).unwrap())),
        ("reduce(object, fixed)", Box::new(|d, red, _, _| reduce(&model, d, &q, &qd, &fixed_object, red).unwrap())),
        ("reduce(joints, fixed)", Box::new(|d, red, _, _| reduce(&model, d, &q, &qd, &fixed_joints, red).unwrap())),
        ("reduce(joints, picked)", Box::new(|d, red, _, _| reduce(&model, d, &q, &qd, &BChoice::Joints(None), red).unwrap())),
        ("reduced_forward_dynamics", Box::new(|d, red, _, _| {
            reduce(&model, d, &q, &qd, &fixed_object, red).unwrap();
            reduced_forward_dynamics(&model, d, &tau, red).unwrap()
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
    ctrl.eps = WrenchReference::Constant(chaindyn::Vec6::new(0.0, -20.0, 0.0, 0.0, 0.0, 0.0));
    let qd = vec![0.0; 14];
    let f = [chaindyn::Vec6::zeros(); 2];
    ctrl.torque(0.0, &q, &qd, Some(&f)).unwrap();
    assert_eq!(allocations(|| { ctrl.torque(0.001, &q, &qd, Some(&f)).unwrap(); }), 0, "controller torque");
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
}
