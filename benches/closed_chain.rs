//! The two-Panda closed chain: terms, constrained forward dynamics and its derivatives, reduced
//! model and its derivatives; the batch API (`two_pandas_batch/…`: B = 256 states, and 8 controlled runs of 0.5 s,
//! by a loop against `chaindyn::batch` on every core); `k_pandas/forward_dynamics_k{2,3,4}`:
//! the constrained forward dynamics of k Pandas around one box (the time per arm against k).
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
    g.bench_function("forward_dynamics_derivatives", |b| {
        b.iter(|| forward_dynamics_derivatives(&model, &mut data, black_box(&q), black_box(&qd), black_box(&tau)).unwrap().dqdd_dq[(0, 0)])
    });
    let mut reduced = ReducedDerivatives::new(&model);
    g.bench_function("reduced_forward_dynamics_derivatives", |b| {
        b.iter(|| {
            let d = reduced_forward_dynamics_derivatives(&model, &mut data, black_box(&q), black_box(&qd), black_box(&tau), &object, &mut red, &mut reduced).unwrap();
            d.dnu_dot_dq[(0, 0)]
        })
    });
    g.bench_function("reduce_object", |b| b.iter(|| reduce(&model, &mut data, black_box(&q), black_box(&qd), &object, &mut red).unwrap()));
    g.bench_function("reduced_forward_dynamics", |b| {
        b.iter(|| {
            reduce(&model, &mut data, black_box(&q), black_box(&qd), &object, &mut red).unwrap();
            reduced_forward_dynamics(&model, &mut data, black_box(&tau), &mut red).unwrap()
        })
    });
    g.finish();
    batches(c, &model, &q, &qd, &tau);
    controlled(c);
    k_pandas(c);
}

/// k Pandas on a circle of radius 0.55 m facing its centre, each at the two-Panda rows'
/// configuration turned a little per arm; the object frame is arm 1's tool pose and grasp i is
/// where tool i is in it (closed by construction), a 2 kg box, equal shares.
fn k_pandas_chain(k: usize) -> (DualArmModel, Vec<f64>) {
    let arms: Vec<Model> = (0..k)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * i as f64 / k as f64;
            panda(SE3::from_xyz_rpy([0.55 * a.cos(), 0.55 * a.sin(), 0.0], [0.0, 0.0, a + std::f64::consts::PI]))
        })
        .collect();
    let mut q = Vec::new();
    let mut poses = Vec::new();
    for (i, arm) in arms.iter().enumerate() {
        let qi: Vec<f64> = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785].iter().enumerate().map(|(j, x)| x + 0.05 * ((i * 7 + j) as f64).sin()).collect();
        let mut d = chaindyn::Data::new(arm);
        chaindyn::algorithms::forward_kinematics(arm, &mut d, &qi);
        poses.push(d.tool_pose);
        q.extend_from_slice(&qi);
    }
    let grasps: Vec<SE3> = poses.iter().map(|p| poses[0].inverse() * *p).collect();
    let obj = RigidObject::solid_box(2.0, [0.2, 0.3, 0.15], grasps).unwrap();
    (DualArmModel::from_arms(arms, obj, vec![1.0 / k as f64; k]).unwrap(), q)
}

fn k_pandas(c: &mut Criterion) {
    let mut g = c.benchmark_group("k_pandas");
    for k in [2, 3, 4] {
        let (model, q) = k_pandas_chain(k);
        let n = model.dof();
        let mut data = DualArmData::new(&model);
        let mut qd: Vec<f64> = (0..n).map(|i| 0.3 * ((i as f64) * 0.7).sin()).collect();
        project_velocity(&model, &mut data, &q, &mut qd).unwrap();
        let tau: Vec<f64> = (0..n).map(|i| 5.0 * ((i as f64) * 1.3).cos()).collect();
        g.bench_function(format!("forward_dynamics_k{k}"), |b| {
            b.iter(|| forward_dynamics(&model, &mut data, black_box(&q), black_box(&qd), black_box(&tau)).unwrap())
        });
    }
    g.finish();
}

/// B = 256 states near `(q, q̇)` (projected onto the chain): constrained forward dynamics by a
/// loop of single calls against `chaindyn::batch::dual_arm_forward_dynamics` on every core.
fn batches(c: &mut Criterion, model: &DualArmModel, q: &[f64], qd: &[f64], tau: &[f64]) {
    use chaindyn::batch;
    const B: usize = 256;
    let n = model.dof();
    let mut data = DualArmData::new(model);
    let (mut qs, mut qds, mut taus) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..B {
        let mut qk: Vec<f64> = q.iter().enumerate().map(|(i, x)| x + 0.05 * ((k * 7 + i) as f64).sin()).collect();
        project_configuration(model, &mut data, &mut qk, 1e-12, 50).unwrap();
        let mut qdk = qd.to_vec();
        project_velocity(model, &mut data, &qk, &mut qdk).unwrap();
        qs.extend(qk);
        qds.extend(qdk);
        taus.extend_from_slice(tau);
    }
    let mut out = vec![0.0; B * n];
    let mut g = c.benchmark_group(format!("two_pandas_batch_{B}"));
    g.bench_function("forward_dynamics_loop", |b| {
        b.iter(|| {
            for i in 0..B {
                let r = i * n..(i + 1) * n;
                forward_dynamics(model, &mut data, &qs[r.clone()], &qds[r.clone()], &taus[r.clone()]).unwrap();
                out[r].copy_from_slice(data.qdd.as_slice());
            }
            black_box(out[0])
        })
    });
    g.bench_function(format!("forward_dynamics_batch_{}_threads", batch::current_threads()), |b| {
        b.iter(|| {
            batch::dual_arm_forward_dynamics(model, black_box(&qs), &qds, &taus, batch::DualArmOut { qdd: &mut out, ..Default::default() }).unwrap();
            black_box(out[0])
        })
    });
    g.finish();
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
    // The Jacobians of one RK4 step from the simulation's state, open loop (the torque held:
    // here the controller's at the start), against `rk4_step` above.
    let tau = ctrl.torque(0.5, &q, &qd, Some(&f)).unwrap().as_slice().to_vec();
    let mut ws = StepDerivatives::new(&model);
    g.bench_function("rk4_step_derivatives", |b| b.iter(|| sim.step_derivatives(black_box(&tau), &mut ws).unwrap()));
    // The closed-loop Jacobians of one RK4 step with the decoupled controller attached (its
    // torque and ∂τ/∂(x, r, I), then the open-loop step's, then the products), against
    // `rk4_step`: the state after the steps above, not yet evaluated, as after any step.
    let mut cws = ControlledStepDerivatives::new(&model, &sim.controller);
    g.bench_function("rk4_controlled_step_derivatives", |b| b.iter(|| sim.controlled_step_derivatives(&mut cws).unwrap()));
    g.sample_size(10);
    g.bench_function("run_10s_at_1kHz", |b| {
        b.iter(|| {
            let mut sim = Simulation::new(model.clone(), make(), SimOptions::default(), &q, &qd).unwrap();
            sim.run(10.0).unwrap();
            sim.record().len()
        })
    });
    // Eight runs of 0.5 s: one after the other, and `batch::run_simulations` on every core.
    let sims = || (0..8).map(|_| Simulation::new(model.clone(), make(), SimOptions::default(), &q, &qd).unwrap()).collect::<Vec<_>>();
    g.bench_function("eight_runs_of_0.5s_loop", |b| {
        b.iter_batched(sims, |mut s| s.iter_mut().map(|s| s.run(0.5).unwrap()).count(), criterion::BatchSize::PerIteration)
    });
    g.bench_function(format!("eight_runs_of_0.5s_batch_{}_threads", chaindyn::batch::current_threads()), |b| {
        b.iter_batched(sims, |mut s| chaindyn::batch::run_simulations(&mut s, 0.5).into_iter().map(Result::unwrap).count(), criterion::BatchSize::PerIteration)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
