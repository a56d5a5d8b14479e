//! Inverse kinematics (`chaindyn::kinematics`): the pieces by finite differences and
//! identities, success, residual and limits on the shipped arms and random chains, the
//! choice of the solution nearest the seed, reproducibility, errors, and no allocation.

use crate::common;
use chaindyn::algorithms::{forward_kinematics, tool_jacobian};
use chaindyn::kinematics::{inverse, inverse_cancellable, pose_error, pose_error_jacobian, so3_left_jacobian_inverse, IkOptions, IkWorkspace, MAX_IK_ITERATIONS, MAX_IK_RESTARTS};
use chaindyn::spatial::{axis_angle, log3};
use chaindyn::{Data, IkError, Model, SE3};
use common::*;
use nalgebra::{DMatrix, Vector3};
use rand::Rng;

use crate::alloc;
use alloc::allocations;

use crate::random;
use random::random_in_limits;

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

/// Random chains of 6 and 7 joints with their random limits: every solution is within the
/// limits and at the target.
#[test]
fn random_chains_reach_random_targets_within_their_limits() {
    let mut r = rng(23);
    for n in [6, 7, 8] {
        for _ in 0..3 {
            let (model, _) = random_model(&mut r, n);
            let mut ws = IkWorkspace::new(&model);
            let mut solved = 0;
            for _ in 0..40 {
                let target = tool_pose(&model, &random_in_limits(&model, &mut r));
                if let Ok(q) = inverse(&model, &mut ws, &target, None, &IkOptions::default()) {
                    let q = q.to_vec();
                    let (p, o) = residual(&model, &q, &target);
                    assert!(p <= 1e-10 && o <= 1e-10 && within_limits(&model, &q), "n = {n}: {p:.3e} {o:.3e} {q:?}");
                    solved += 1;
                }
            }
            assert!(solved >= 36, "n = {n}: {solved}/40 solved");
        }
    }
}

/// From a seed near a solution, a non-redundant arm returns that solution.
#[test]
fn the_solution_nearest_a_nearby_seed_is_returned() {
    let model = ur5(SE3::identity());
    let mut r = rng(24);
    let mut ws = IkWorkspace::new(&model);
    for _ in 0..50 {
        let q_true: Vec<f64> = random_in_limits(&model, &mut r).iter().map(|v| v.clamp(-5.0, 5.0)).collect();
        let seed: Vec<f64> = q_true.iter().map(|v| v + r.random_range(-0.05..0.05)).collect();
        let q = inverse(&model, &mut ws, &tool_pose(&model, &q_true), Some(&seed), &IkOptions::default()).unwrap().to_vec();
        assert!(q.iter().zip(&q_true).all(|(a, b)| (a - b).abs() < 1e-7), "{q:?} vs {q_true:?}");
        assert_eq!(ws.stats().runs, 1);
    }
}

#[test]
fn the_same_call_gives_bit_identical_results() {
    let model = panda(SE3::identity());
    let mut r = rng(25);
    let targets: Vec<SE3> = (0..40).map(|_| tool_pose(&model, &random_in_limits(&model, &mut r))).collect();
    let mut ws = IkWorkspace::new(&model);
    let first: Vec<Vec<f64>> = targets.iter().map(|t| inverse(&model, &mut ws, t, None, &IkOptions::default()).unwrap().to_vec()).collect();
    let mut other = IkWorkspace::new(&model);
    for (t, q) in targets.iter().zip(&first).rev() {
        assert_eq!(inverse(&model, &mut other, t, None, &IkOptions::default()).unwrap(), &q[..]);
    }
    // Another generator seed may take other restarts, but still lands on the target.
    let opts = IkOptions { seed: 7, ..IkOptions::default() };
    for t in &targets {
        let q = inverse(&model, &mut ws, t, None, &opts).unwrap().to_vec();
        let (p, o) = residual(&model, &q, t);
        assert!(p <= 1e-10 && o <= 1e-10);
    }
}

#[test]
fn errors_name_the_arm_and_the_best_residual() {
    let model = ur5(SE3::identity());
    let mut ws = IkWorkspace::new(&model);
    let far = SE3::from_xyz_rpy([2.5, 0.0, 0.3], [0.0, 0.0, 0.0]);
    let opts = IkOptions { restarts: 4, ..IkOptions::default() };
    match inverse(&model, &mut ws, &far, None, &opts) {
        Err(IkError::NotFound { arm, position_error, orientation_error, runs, best }) => {
            assert_eq!(arm, "world → tool0");
            assert!(position_error > 1.0 && orientation_error.is_finite(), "{position_error} {orientation_error}");
            assert_eq!(runs, 5);
            assert!(within_limits(&model, &best));
            let (p, _) = residual(&model, &best, &far);
            assert!((p - position_error).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    ws.set_arm_name("left");
    let e = inverse(&model, &mut ws, &far, None, &opts).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("arm 'left'") && text.contains(" m, ") && text.contains(" rad"), "{text}");
    assert!(!text.contains('\n'));
    assert_eq!(e.with_arm("right").to_string().replace("'right'", "'left'"), text);

    let good = tool_pose(&model, &[0.0; 6]);
    let mut bad = good;
    bad.rotation[(0, 0)] = 2.0;
    assert!(matches!(inverse(&model, &mut ws, &bad, None, &IkOptions::default()), Err(IkError::BadTarget { .. })));
    bad.translation.x = f64::NAN;
    assert!(matches!(inverse(&model, &mut ws, &bad, None, &IkOptions::default()), Err(IkError::BadTarget { .. })));
    assert!(matches!(inverse(&model, &mut ws, &good, Some(&[0.0; 5]), &IkOptions::default()), Err(IkError::SeedLength { expected: 6, got: 5, .. })));
    let e = inverse(&model, &mut ws, &good, Some(&[0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0]), &IkOptions::default()).unwrap_err();
    assert!(matches!(&e, IkError::SeedNotFinite { joint, .. } if joint == "shoulder_lift_joint"), "{e}");
    for opts in [IkOptions { tol: 0.0, ..IkOptions::default() }, IkOptions { tol: f64::NAN, ..IkOptions::default() }, IkOptions { max_iterations: 0, ..IkOptions::default() }, IkOptions { candidates: 0, ..IkOptions::default() }] {
        assert!(matches!(inverse(&model, &mut ws, &good, None, &opts), Err(IkError::BadOption { .. })), "{opts:?}");
    }
    // Counts above their bounds, which keep a call within seconds, are typed errors naming
    // the option and the bound; the bounds themselves pass.
    for (what, opts) in [
        ("max_iterations", IkOptions { max_iterations: MAX_IK_ITERATIONS + 1, ..IkOptions::default() }),
        ("restarts", IkOptions { restarts: 1_000_000_000_000, ..IkOptions::default() }),
    ] {
        let e = inverse(&model, &mut ws, &good, None, &opts).unwrap_err();
        assert!(matches!(&e, IkError::OptionTooLarge { what: w, .. } if *w == what), "{e}");
        assert!(e.to_string().contains(&format!("{what}: expected at most")), "{e}");
    }
    assert_eq!((MAX_IK_ITERATIONS, MAX_IK_RESTARTS), (10_000, 100_000));
    let at_max = IkOptions { max_iterations: MAX_IK_ITERATIONS, restarts: MAX_IK_RESTARTS, ..IkOptions::default() };
    assert!(inverse(&model, &mut ws, &good, None, &at_max).is_ok());
}

/// The cancellation hook is asked before every run: a hook that never stops gives the same
/// answer as `inverse`, one that stops after k runs ends the search there with `Cancelled`.
#[test]
fn the_cancellation_hook_stops_between_runs() {
    let model = ur5(SE3::identity());
    let mut ws = IkWorkspace::new(&model);
    let far = SE3::from_translation(Vector3::new(5.0, 0.0, 0.5));
    let opts = IkOptions { restarts: 30, ..IkOptions::default() };
    let plain = inverse(&model, &mut ws, &far, None, &opts).unwrap_err();
    let mut asked = 0;
    let never = inverse_cancellable(&model, &mut ws, &far, None, &opts, &mut || {
        asked += 1;
        false
    })
    .unwrap_err();
    assert_eq!(never, plain);
    assert_eq!(asked, 31);
    let mut calls = 0;
    let e = inverse_cancellable(&model, &mut ws, &far, None, &opts, &mut || {
        calls += 1;
        calls > 5
    })
    .unwrap_err();
    assert!(matches!(e, IkError::Cancelled { runs: 5, .. }), "{e}");
    let reachable = tool_pose(&model, &[0.3, -1.2, 1.5, -0.4, 1.1, 0.2]);
    let q = inverse(&model, &mut ws, &reachable, None, &IkOptions::default()).unwrap().to_vec();
    let q2 = inverse_cancellable(&model, &mut ws, &reachable, None, &IkOptions::default(), &mut || false).unwrap().to_vec();
    assert_eq!(q, q2);
}

/// A seed outside the limits (a UR5 shoulder at −7.85 rad, limit ±2π) is clamped into them.
#[test]
fn a_seed_outside_the_limits_is_clamped() {
    let model = ur5(SE3::identity());
    let mut ws = IkWorkspace::new(&model);
    let q_true = [0.3, -1.2, 1.5, -0.4, 1.1, 0.2];
    let target = tool_pose(&model, &q_true);
    let mut seed = q_true;
    seed[0] = -7.85;
    let q = inverse(&model, &mut ws, &target, Some(&seed), &IkOptions::default()).unwrap().to_vec();
    assert!(within_limits(&model, &q));
    let (p, o) = residual(&model, &q, &target);
    assert!(p <= 1e-10 && o <= 1e-10);
}

#[test]
fn inverse_allocates_nothing_on_success() {
    for model in [panda(SE3::identity()), ur5(SE3::identity()), random_model(&mut rng(26), 4).0] {
        let mut r = rng(27);
        let mut ws = IkWorkspace::new(&model);
        let targets: Vec<SE3> = (0..20).map(|_| tool_pose(&model, &random_in_limits(&model, &mut r))).collect();
        let seed = model.neutral();
        let opts = IkOptions::default();
        let n = allocations(|| {
            for t in &targets {
                let _ = inverse(&model, &mut ws, t, Some(&seed), &opts).is_ok();
            }
        });
        assert_eq!(n, 0, "{} joints", model.dof());
    }
}

/// `grasp` on Panda + Panda and Panda + UR5 at object poses near closed configurations:
/// closure error ≤ 1e-10, every joint within its limits; an unreachable pose names arm 1.
#[test]
fn grasp_closes_the_chain_within_the_limits() {
    use chaindyn::closed_chain::{closure_error, GraspWorkspace};
    use chaindyn::GraspError;
    for kind in ["panda", "ur5"] {
        let (model, q0) = dual(kind, 0.5);
        let mut data = chaindyn::DualArmData::new(&model);
        let mut ws = GraspWorkspace::new(&model);
        let mut r = rng(28);
        let (mut tried, mut ok) = (0, 0);
        let mut states = 0;
        while states < 10 {
            let (q, _) = closed_state(&model, &mut data, &q0, &mut r);
            // Reachable by construction: a closed configuration within the limits.
            if !(0..2).all(|i| within_limits(model.arm(i), &q[model.range(i)])) {
                continue;
            }
            states += 1;
            let x1 = tool_pose(model.arm(0), &q[model.range(0)]);
            let object = x1 * model.object().grasp(0).inverse();
            for k in 0..4 {
                let shift = SE3::from_xyz_rpy(random_vec(&mut r, 3, 0.03 * k as f64 + 1e-9).try_into().unwrap(), random_vec(&mut r, 3, 0.1 * k as f64 + 1e-9).try_into().unwrap());
                let pose = object * shift;
                tried += 1;
                let seed = if k % 2 == 0 { Some(&q[..]) } else { None };
                match model.grasp(&mut ws, &pose, seed, &IkOptions::default()) {
                    Ok(qg) => {
                        let qg = qg.to_vec();
                        let e = closure_error(&model, &mut data, &qg);
                        assert!(e.norm() <= 1e-10, "{kind}: closure {e:?}");
                        for i in 0..2 {
                            assert!(within_limits(model.arm(i), &qg[model.range(i)]), "{kind}: arm {i} outside its limits");
                            let x = tool_pose(model.arm(i), &qg[model.range(i)]);
                            let g = pose * *model.object().grasp(i);
                            assert!((x.translation - g.translation).norm() < 1e-10);
                        }
                        ok += 1;
                    }
                    Err(GraspError::Unreachable { arm, source }) => {
                        // Only a perturbed pose may be out of reach.
                        assert!(k > 0 && (arm == 1 || arm == 2), "{kind}, k = {k}: {source}");
                        eprintln!("{kind}: perturbed pose {k}: {source}");
                    }
                    Err(e) => panic!("{kind}: {e}"),
                }
            }
        }
        eprintln!("{kind}: {ok}/{tried} object poses closed");
        assert!(ok as f64 >= 0.75 * tried as f64, "{kind}: {ok}/{tried}");
        let far = SE3::from_xyz_rpy([0.0, -4.0, 0.0], [0.0, 0.0, 0.0]);
        let e = model.grasp(&mut ws, &far, None, &IkOptions { restarts: 2, ..IkOptions::default() }).unwrap_err();
        assert!(matches!(&e, GraspError::Unreachable { arm: 1, .. }), "{e}");
        assert!(e.to_string().starts_with("arm 1 cannot reach its grasp frame: inverse kinematics of arm '1 ("), "{e}");
        assert!(matches!(model.grasp(&mut ws, &far, Some(&[0.0; 3]), &IkOptions::default()), Err(GraspError::SeedLength { .. })));
    }
}
