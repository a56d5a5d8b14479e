//! Single-arm algorithms on the shipped Panda (fingers locked) and UR5, and the batch API
//! (`batch/…`: B = 1024 states, a loop of single calls against `chaindyn::batch` on every core).
//! Run with `cargo bench -p chaindyn --bench arm`.

use chaindyn::algorithms::*;
use chaindyn::{ArmOptions, Data, Model, SE3};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn models_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn arms() -> Vec<(&'static str, Model)> {
    let tool = SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0, 0.0, 0.0]);
    let panda = Model::from_urdf_file(
        models_dir().join("panda.urdf"),
        &ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.02).lock("panda_finger_joint2", 0.02).tool_pose(tool),
    )
    .expect("panda loads");
    let ur5 = Model::from_urdf_file(models_dir().join("ur5.urdf"), &ArmOptions::new("tool0").tool_pose(tool)).expect("ur5 loads");
    vec![("panda", panda), ("ur5", ur5)]
}

fn bench(c: &mut Criterion) {
    for (name, model) in arms() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.5 - 0.1 * i as f64).collect();
        let qdd: Vec<f64> = (0..n).map(|i| -0.4 + 0.2 * i as f64).collect();
        let mut g = c.benchmark_group(name);
        g.bench_function("fk", |b| b.iter(|| forward_kinematics(&model, &mut d, black_box(&q))));
        g.bench_function("jacobian", |b| b.iter(|| black_box(tool_jacobian(&model, &mut d, black_box(&q))[(0, 0)])));
        g.bench_function("jdot_qdot", |b| b.iter(|| jdot_qdot(&model, &mut d, black_box(&q), black_box(&qd))));
        g.bench_function("rnea", |b| b.iter(|| black_box(rnea(&model, &mut d, black_box(&q), black_box(&qd), black_box(&qdd))[0])));
        g.bench_function("crba", |b| b.iter(|| black_box(crba(&model, &mut d, black_box(&q))[(0, 0)])));
        g.bench_function("forward_dynamics", |b| {
            b.iter(|| black_box(forward_dynamics(&model, &mut d, black_box(&q), black_box(&qd), black_box(&qdd)).unwrap()[0]))
        });
        g.bench_function("op_space", |b| b.iter(|| black_box(op_space(&model, &mut d, black_box(&q), black_box(&qd)).unwrap().1[0])));
        g.bench_function("rnea_derivatives", |b| {
            b.iter(|| black_box(rnea_derivatives(&model, &mut d, black_box(&q), black_box(&qd), black_box(&qdd)).0[(0, 0)]))
        });
        g.bench_function("forward_dynamics_derivatives", |b| {
            b.iter(|| black_box(forward_dynamics_derivatives(&model, &mut d, black_box(&q), black_box(&qd), black_box(&qdd)).unwrap().0[(0, 0)]))
        });
        g.finish();
    }
    batches(c);
}

/// B = 1024 Panda states: forward dynamics and RNEA by a loop of single calls on one `Data`,
/// and by `chaindyn::batch` over the global pool (every core). The ratio of the two medians
/// is the parallel speed-up.
fn batches(c: &mut Criterion) {
    use chaindyn::batch;
    const B: usize = 1024;
    let (_, model) = arms().swap_remove(0);
    let n = model.dof();
    let state = |k: usize, s: f64| -> Vec<f64> { (0..B * n).map(|i| s * ((i * k) as f64 * 0.37).sin()).collect() };
    let (q, qd, tau) = (state(1, 2.0), state(2, 1.0), state(3, 5.0));
    let mut out = vec![0.0; B * n];
    let mut d = Data::new(&model);
    let mut g = c.benchmark_group(format!("batch/panda_{B}"));
    g.bench_function("forward_dynamics_loop", |b| {
        b.iter(|| {
            for i in 0..B {
                let r = i * n..(i + 1) * n;
                out[r.clone()].copy_from_slice(forward_dynamics(&model, &mut d, &q[r.clone()], &qd[r.clone()], &tau[r]).unwrap().as_slice());
            }
            black_box(out[0])
        })
    });
    g.bench_function(format!("forward_dynamics_batch_{}_threads", batch::current_threads()), |b| {
        b.iter(|| {
            batch::forward_dynamics(&model, black_box(&q), &qd, &tau, &mut out).unwrap();
            black_box(out[0])
        })
    });
    g.bench_function("rnea_loop", |b| {
        b.iter(|| {
            for i in 0..B {
                let r = i * n..(i + 1) * n;
                out[r.clone()].copy_from_slice(rnea(&model, &mut d, &q[r.clone()], &qd[r.clone()], &tau[r]).as_slice());
            }
            black_box(out[0])
        })
    });
    g.bench_function(format!("rnea_batch_{}_threads", batch::current_threads()), |b| {
        b.iter(|| {
            batch::rnea(&model, black_box(&q), &qd, &tau, &mut out);
            black_box(out[0])
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
