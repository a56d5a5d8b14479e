//! Inverse kinematics (`chaindyn::kinematics::inverse`) on random reachable targets: the tool
//! poses of random configurations within the joint limits (fixed seed), solved from the
//! neutral configuration with the default options (tol 1e-12). Each iteration of a benchmark
//! solves the next target of a cycle of 256, so criterion's time per iteration is the mean
//! over them; the median over the targets, the success rate and the worst residual are printed
//! before each benchmark.
//!
//! Arms: the shipped UR5 and Panda (models/); the xArm7 and the Kinova Jaco2 (three
//! continuous joints) of example-robot-data when its `robots` folder is found, from the
//! environment variable `EXAMPLE_ROBOT_DATA_ROBOTS` or the repository's `.venv`.
//! Run with `cargo bench -p chaindyn --bench ik`.

use chaindyn::algorithms::forward_kinematics;
use chaindyn::kinematics::{inverse, IkOptions, IkWorkspace};
use chaindyn::spatial::log3;
use chaindyn::{ArmOptions, Data, Model, SE3};
use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[path = "../tests/rust/support/random.rs"]
mod random;
use random::random_in_limits;

const TARGETS: usize = 256;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// example-robot-data's `robots` folder, if installed.
fn robots_dir() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("EXAMPLE_ROBOT_DATA_ROBOTS") {
        return Some(PathBuf::from(p));
    }
    let lib = root().join(".venv/lib");
    for entry in std::fs::read_dir(lib).ok()?.flatten() {
        let p = entry.path().join("site-packages/cmeel.prefix/share/example-robot-data/robots");
        if p.is_dir() {
            return Some(p);
        }
    }
    None
}

fn arms() -> Vec<(&'static str, Model)> {
    let models = root().join("models");
    let tool = SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0, 0.0, 0.0]);
    let mut out = Vec::new();
    let ur5 = Model::from_urdf_file(models.join("ur5.urdf"), &ArmOptions::new("tool0").tool_pose(tool));
    let panda = Model::from_urdf_file(
        models.join("panda.urdf"),
        &ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.02).lock("panda_finger_joint2", 0.02).tool_pose(tool),
    );
    out.extend([("ur5", ur5), ("panda", panda)].into_iter().filter_map(|(n, m)| m.ok().map(|m| (n, m))));
    match robots_dir() {
        Some(dir) => {
            let xarm = Model::from_urdf_file(dir.join("xarm_description/urdf/xarm7.urdf"), &ArmOptions::new("link_eef"));
            let kinova = Model::from_urdf_file(dir.join("kinova_description/robots/kinova.urdf"), &ArmOptions::new("j2s6s200_end_effector"));
            for (name, m) in [("xarm7", xarm), ("kinova", kinova)] {
                match m {
                    Ok(m) => out.push((name, m)),
                    Err(e) => eprintln!("ik bench: {name} skipped: {e}"),
                }
            }
        }
        None => eprintln!("ik bench: example-robot-data not found (set EXAMPLE_ROBOT_DATA_ROBOTS): xarm7 and kinova skipped"),
    }
    out
}

fn targets(model: &Model, seed: u64) -> Vec<SE3> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut d = Data::new(model);
    (0..TARGETS)
        .map(|_| {
            let q = random_in_limits(model, &mut r);
            forward_kinematics(model, &mut d, &q);
            d.tool_pose
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let opts = IkOptions::default();
    for (k, (name, model)) in arms().into_iter().enumerate() {
        let targets = targets(&model, 100 + k as u64);
        let mut ws = IkWorkspace::new(&model);
        // One pass, each target timed on its own: median, success rate, worst residual.
        let mut times = Vec::with_capacity(TARGETS);
        let (mut ok, mut worst) = (0usize, 0.0f64);
        let mut d = Data::new(&model);
        for t in &targets {
            let start = Instant::now();
            let result = inverse(&model, &mut ws, t, None, &opts).map(<[f64]>::to_vec);
            times.push(start.elapsed().as_secs_f64());
            if let Ok(q) = result {
                forward_kinematics(&model, &mut d, &q);
                let x = d.tool_pose;
                worst = worst.max((x.translation - t.translation).norm()).max(log3(&(x.rotation * t.rotation.transpose())).norm());
                ok += 1;
            }
        }
        times.sort_by(f64::total_cmp);
        eprintln!(
            "ik/{name}: {ok}/{TARGETS} solved, worst residual {worst:.2e}, median {:.1} µs, 90th percentile {:.1} µs, max {:.1} µs per target",
            1e6 * times[TARGETS / 2],
            1e6 * times[TARGETS * 9 / 10],
            1e6 * times[TARGETS - 1]
        );
        let mut g = c.benchmark_group(format!("ik/{name}"));
        let mut i = 0;
        g.bench_function("random_target", |b| {
            b.iter(|| {
                i = (i + 1) % TARGETS;
                black_box(inverse(&model, &mut ws, black_box(&targets[i]), None, &opts).map(|q| q[0]).ok())
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
