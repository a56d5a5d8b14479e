//! Inverse kinematics (`chaindyn::kinematics`): the pieces by finite differences and
//! identities, success, residual and limits on the shipped arms and random chains, the
//! choice of the solution nearest the seed, reproducibility, errors, and no allocation.

mod common;
use chaindyn::algorithms::{forward_kinematics, tool_jacobian};
use chaindyn::kinematics::{inverse, pose_error, pose_error_jacobian, so3_left_jacobian_inverse, IkOptions, IkWorkspace};
use chaindyn::spatial::{axis_angle, log3};
use chaindyn::{Data, IkError, Model, SE3};
use common::*;
use nalgebra::{DMatrix, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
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

fn allocations(f: impl FnOnce()) -> usize {
    let before = COUNT.with(|c| c.get());
    f();
    COUNT.with(|c| c.get()) - before
}

/// A configuration drawn uniformly within the limits (±π for a joint without limits).
fn random_in_limits(model: &Model, r: &mut ChaCha8Rng) -> Vec<f64> {
    model
        .joints()
        .iter()
        .map(|j| {
            let lo = if j.lower.is_finite() { j.lower } else { -std::f64::consts::PI };
            let hi = if j.upper.is_finite() { j.upper } else { std::f64::consts::PI };
            r.random_range(lo..=hi)
        })
        .collect()
}

fn tool_pose(model: &Model, q: &[f64]) -> SE3 {
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, q);
    d.tool_pose
}

/// Position and orientation residual of `q` against `target`, from a fresh forward pass.
fn residual(model: &Model, q: &[f64], target: &SE3) -> (f64, f64) {
    let x = tool_pose(model, q);
    ((x.translation - target.translation).norm(), log3(&(x.rotation * target.rotation.transpose())).norm())
}

fn within_limits(model: &Model, q: &[f64]) -> bool {
    model.joints().iter().zip(q).all(|(j, &v)| v >= j.lower && v <= j.upper)
}

/// `log(exp(δ) R)` changes by `J_l⁻¹(log R) δ` to first order: central differences, for angles
/// from 0 to near π.
#[test]
fn left_jacobian_inverse_matches_finite_differences() {
    let mut r = rng(11);
    for theta in [0.0, 1e-6, 1e-3, 0.3, 1.0, 2.0, 3.0, 3.1] {
        let axis = Vector3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0)).normalize();
        let rot = axis_angle(&axis, theta);
        let phi = log3(&rot);
        let m = so3_left_jacobian_inverse(&phi);
        let h = 1e-6;
        for k in 0..3 {
            let mut d = Vector3::zeros();
            d[k] = h;
            let plus = log3(&(axis_angle(&d.normalize(), h) * rot));
            let minus = log3(&(axis_angle(&d.normalize(), -h) * rot));
            let fd = (plus - minus) / (2.0 * h);
            let col = m.column(k);
            assert!((fd - col).norm() < 1e-7, "θ = {theta}, column {k}: fd {fd:?} vs {col:?}");
        }
    }
}

/// The error Jacobian E against central differences of the pose error, on random chains
/// (revolute and prismatic joints) and the shipped arms, with targets at every distance.
#[test]
fn pose_error_jacobian_matches_finite_differences() {
    let mut r = rng(12);
    let mut models: Vec<Model> = (0..6).map(|k| random_model(&mut r, [1, 3, 6, 7, 9, 12][k]).0).collect();
    models.push(panda(SE3::from_xyz_rpy([0.1, 0.2, 0.3], [0.2, -0.1, 0.4])));
    models.push(ur5(SE3::identity()));
    for model in &models {
        let n = model.dof();
        let mut d = Data::new(model);
        for _ in 0..4 {
            let q = random_vec(&mut r, n, 1.5);
            let q_target = random_vec(&mut r, n, 1.5);
            let target = tool_pose(model, &q_target);
            forward_kinematics(model, &mut d, &q);
            let e = pose_error(&d, &target);
            let mut jac = DMatrix::zeros(6, n);
            pose_error_jacobian(model, &mut d, &e, &mut jac);
            let h = 1e-6;
            for j in 0..n {
                let mut qp = q.clone();
                qp[j] += h;
                forward_kinematics(model, &mut d, &qp);
                let ep = pose_error(&d, &target);
                qp[j] -= 2.0 * h;
                forward_kinematics(model, &mut d, &qp);
                let em = pose_error(&d, &target);
                let fd = (ep - em) / (2.0 * h);
                let col = jac.column(j);
                let scale = 1.0 + col.norm();
                assert!((fd - col).norm() < 1e-6 * scale, "n = {n}, column {j}: fd {fd:?} vs {col:?} (‖e‖ = {})", e.norm());
            }
        }
    }
}

/// At e = 0 the error Jacobian is the tool Jacobian (J_l⁻¹(0) = 1).
#[test]
fn pose_error_jacobian_at_the_target_is_the_tool_jacobian() {
    let model = panda(SE3::identity());
    let q = [0.1, -0.3, 0.2, -1.8, 0.1, 1.7, 0.5];
    let mut d = Data::new(&model);
    let j = tool_jacobian(&model, &mut d, &q).clone();
    let target = d.tool_pose;
    let e = pose_error(&d, &target);
    assert_eq!(e.norm(), 0.0);
    let mut jac = DMatrix::zeros(6, 7);
    pose_error_jacobian(&model, &mut d, &e, &mut jac);
    assert!((jac - j).norm() < 1e-15);
}

/// Success rate, residual (from a fresh forward pass), limits, on random reachable targets.
fn success_on(name: &str, model: &Model, targets: usize, seed: u64) {
    let mut r = rng(seed);
    let mut ws = IkWorkspace::new(model);
    let opts = IkOptions::default();
    let (mut ok, mut worst, mut runs, mut iterations) = (0, 0.0f64, 0, 0);
    for _ in 0..targets {
        let q_true = random_in_limits(model, &mut r);
        let target = tool_pose(model, &q_true);
        match inverse(model, &mut ws, &target, None, &opts) {
            Ok(q) => {
                let q = q.to_vec();
                let (p, o) = residual(model, &q, &target);
                assert!(p <= 1e-10 && o <= 1e-10, "{name}: residual {p:.3e} m, {o:.3e} rad");
                assert!(within_limits(model, &q), "{name}: {q:?} outside the limits");
                worst = worst.max(p).max(o);
                ok += 1;
            }
            Err(IkError::NotFound { position_error, orientation_error, .. }) => {
                eprintln!("{name}: not found, best {position_error:.3e} m, {orientation_error:.3e} rad");
            }
            Err(e) => panic!("{name}: {e}"),
        }
        runs += ws.stats().runs;
        iterations += ws.stats().iterations;
    }
    let rate = ok as f64 / targets as f64;
    eprintln!(
        "{name}: success {ok}/{targets} ({:.2} %), worst residual {worst:.2e}, mean runs {:.2}, mean iterations {:.1}",
        100.0 * rate,
        runs as f64 / targets as f64,
        iterations as f64 / targets as f64
    );
    assert!(rate >= 0.995, "{name}: success rate {rate}");
}

#[test]
fn shipped_ur5_reaches_random_targets() {
    success_on("ur5", &ur5(SE3::from_xyz_rpy([0.1, -0.2, 0.3], [0.1, 0.2, -0.4])), 1000, 21);
}

#[test]
fn shipped_panda_reaches_random_targets() {
    success_on("panda", &panda(SE3::from_xyz_rpy([0.3, -0.2, 0.75], [0.1, -0.2, 0.7])), 1000, 22);
}
