//! The decoupled controller's force policy (control::internal_force) on the shipped two-Panda
//! lift: one warm-started solve of the friction program, and the controller call and the
//! controlled RK4 step with and without the policy.

use chaindyn::closed_chain::grasp_contact::GraspContact;
use chaindyn::control::{ForceObjective, ForcePolicy, InternalForcePolicy, LoadDistribution};
use chaindyn::sim::{SimOptions, Simulation};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let urdf = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/panda.urdf")).unwrap();
    let (model, q) = chaindyn::scenarios::two_pandas_box(&urdf, 0.5).unwrap();
    let qd = vec![0.0; 14];
    let patch = GraspContact::patch([0.1, 0.1], 0.5).unwrap();
    let friction = |objective, load| ForcePolicy { internal: InternalForcePolicy::Friction { margin: 0.1, objective, reference_weight: 0.0 }, load, contacts: vec![patch; 2] };
    let make = |policy: ForcePolicy| {
        let mut ctrl = chaindyn::scenarios::lift_controller(&model, &q).unwrap();
        ctrl.set_force_policy(policy).unwrap();
        ctrl
    };
    let mut g = c.benchmark_group("force_policy");
    // A state along the run (t = 1 s: moving, the cone rows binding).
    let mut sim = Simulation::new(model.clone(), make(friction(ForceObjective::Squeeze, LoadDistribution::Schedule)), SimOptions::default(), &q, &qd).unwrap();
    sim.run(1.0).unwrap();
    let (qs, qds) = (sim.q().to_vec(), sim.qd().to_vec());
    let f = [chaindyn::Vec6::zeros(); 2];
    for (name, policy) in [
        ("squeeze", friction(ForceObjective::Squeeze, LoadDistribution::Schedule)),
        ("torque", friction(ForceObjective::Torque, LoadDistribution::Schedule)),
        ("squeeze_optimal_c1", friction(ForceObjective::Squeeze, LoadDistribution::Optimal)),
    ] {
        let mut ctrl = make(policy);
        ctrl.torque(1.0, &qs, &qds, Some(&f)).unwrap();
        g.bench_function(format!("solve_{name}"), |b| b.iter(|| black_box(ctrl.resolve_force_policy().unwrap().c1)));
    }
    for (name, policy) in [("fixed", ForcePolicy::default()), ("friction_squeeze", friction(ForceObjective::Squeeze, LoadDistribution::Schedule))] {
        let mut ctrl = make(policy);
        ctrl.torque(1.0, &qs, &qds, Some(&f)).unwrap();
        g.bench_function(format!("controller_torque_{name}"), |b| b.iter(|| ctrl.torque(1.0, black_box(&qs), black_box(&qds), Some(&f)).unwrap()[0]));
        let mut sim = Simulation::new(model.clone(), make(policy), SimOptions::default(), &q, &qd).unwrap();
        g.bench_function(format!("rk4_step_{name}"), |b| {
            b.iter_custom(|iters| {
                sim.reserve(iters as usize);
                let start = std::time::Instant::now();
                for _ in 0..iters {
                    sim.step().unwrap();
                }
                let el = start.elapsed();
                sim.take_record();
                el
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
