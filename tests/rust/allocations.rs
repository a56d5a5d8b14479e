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
            ("tool_jacobian", Box::new(|d| drop(tool_jacobian(&model, d, &q)))),
            ("jdot_qdot", Box::new(|d| drop(jdot_qdot(&model, d, &q, &qd)))),
            ("jdot_qdot_spatial", Box::new(|d| drop(jdot_qdot_spatial(&model, d, &q, &qd)))),
            ("rnea", Box::new(|d| drop(rnea(&model, d, &q, &qd, &qdd)))),
            ("nonlinear_effects", Box::new(|d| drop(nonlinear_effects(&model, d, &q, &qd)))),
            ("gravity_torques", Box::new(|d| drop(gravity_torques(&model, d, &q)))),
            ("crba", Box::new(|d| drop(crba(&model, d, &q)))),
            ("forward_dynamics", Box::new(|d| drop(forward_dynamics(&model, d, &q, &qd, &qdd).unwrap()))),
            ("op_space", Box::new(|d| drop(op_space(&model, d, &q, &qd).unwrap()))),
            ("kinetic_energy", Box::new(|d| drop(kinetic_energy(&model, d, &q, &qd)))),
            ("potential_energy", Box::new(|d| drop(potential_energy(&model, d, &q)))),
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
