//! The two-Panda closed chain: terms, constrained forward dynamics, reduced model.
//! Run with `cargo bench -p chaindyn --bench closed_chain`.

use chaindyn::closed_chain::*;
use chaindyn::{ArmOptions, Model, SE3};
use criterion::{criterion_group, criterion_main, Criterion};
use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;

fn panda(base: SE3) -> Model {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let opts = ArmOptions::new("panda_hand")
        .lock("panda_finger_joint1", 0.02)
        .lock("panda_finger_joint2", 0.02)
        .base_pose(base)
        .tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0; 3]));
    Model::from_urdf_file(dir.join("panda.urdf"), &opts).expect("panda loads")
}

fn bench(c: &mut Criterion) {
    let g1 = SE3::from_xyz_rpy([0.0, -0.15, 0.0], [-FRAC_PI_2, 0.0, 0.0]);
    let g2 = SE3::from_xyz_rpy([0.0, 0.15, 0.0], [FRAC_PI_2, 0.0, 0.0]);
    let obj = RigidObject::solid_box(2.0, [0.2, 0.3, 0.15], [g1, g2]).unwrap();
    let model = DualArmModel::new(
        panda(SE3::from_xyz_rpy([0.0, -0.55, 0.0], [0.0, 0.0, FRAC_PI_2])),
        panda(SE3::from_xyz_rpy([0.0, 0.55, 0.0], [0.0, 0.0, -FRAC_PI_2])),
        obj,
        0.5,
    )
    .unwrap();
    let mut data = DualArmData::new(&model);
    let mut q: Vec<f64> = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785].repeat(2);
    project_configuration(&model, &mut data, &mut q, 1e-12, 50).unwrap();
    let mut qd: Vec<f64> = (0..14).map(|i| 0.3 * ((i as f64) * 0.7).sin()).collect();
    project_velocity(&model, &mut data, &q, &mut qd).unwrap();
    let tau: Vec<f64> = (0..14).map(|i| 5.0 * ((i as f64) * 1.3).cos()).collect();
    let mut red = Reduction::new(&model);
    reduce(&model, &mut data, &q, &qd, &BChoice::Object(None), &mut red).unwrap();
    let object = red.choice();
    let mut g = c.benchmark_group("two_pandas");
    g.bench_function("terms", |b| b.iter(|| terms(&model, &mut data, black_box(&q), black_box(&qd))));
    g.bench_function("forward_dynamics", |b| {
        b.iter(|| forward_dynamics(&model, &mut data, black_box(&q), black_box(&qd), black_box(&tau)).unwrap())
    });
    g.bench_function("reduce_object", |b| b.iter(|| reduce(&model, &mut data, black_box(&q), black_box(&qd), &object, &mut red).unwrap()));
    g.bench_function("reduced_forward_dynamics", |b| {
        b.iter(|| {
            reduce(&model, &mut data, black_box(&q), black_box(&qd), &object, &mut red).unwrap();
            reduced_forward_dynamics(&model, &mut data, black_box(&tau), &mut red).unwrap()
        })
    });
    g.finish();
    controlled(c);
}

/// The default lift scenario (`chaindyn::scenarios`).
fn controlled(c: &mut Criterion) {
    use chaindyn::sim::*;
    let urdf = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/panda.urdf")).unwrap();
    let (model, q) = chaindyn::scenarios::two_pandas_box(&urdf, 0.5).unwrap();
    let qd = vec![0.0; 14];
    let make = || chaindyn::scenarios::lift_controller(&model, &q).unwrap();
    let mut g = c.benchmark_group("two_pandas_controlled");
    let mut ctrl = make();
    let f = [chaindyn::Vec6::zeros(); 2];
    g.bench_function("controller_torque", |b| b.iter(|| ctrl.torque(0.5, black_box(&q), black_box(&qd), Some(&f)).unwrap()[0]));
    let mut sim = Simulation::new(model.clone(), make(), SimOptions::default(), &q, &qd).unwrap();
    g.bench_function("rk4_step", |b| {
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
    g.sample_size(10);
    g.bench_function("run_10s_at_1kHz", |b| {
        b.iter(|| {
            let mut sim = Simulation::new(model.clone(), make(), SimOptions::default(), &q, &qd).unwrap();
            sim.run(10.0).unwrap();
            sim.record().len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
