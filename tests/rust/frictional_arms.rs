//! The two arms coupled to the frictional object: rigid grasps against the closed chain's
//! constrained forward dynamics, a squeezed patch grasp that holds without creep, and one
//! squeezed too little that slips in Coulomb's direction.

use crate::alloc::allocations;
use crate::common::{panda, random_vec, rng};
use chaindyn::algorithms::jacobian::tool_jacobian;
use chaindyn::algorithms::rnea::nonlinear_effects;
use chaindyn::closed_chain::{forward_dynamics, project_configuration, DualArmData, DualArmModel, GraspContact, GraspWorkspace, RigidObject};
use chaindyn::kinematics::IkOptions;
use chaindyn::data::Data;
use chaindyn::frictional::{ArmsPlant, ContactState};
use chaindyn::spatial::SE3;
use nalgebra::Vector3;

const H: f64 = 1e-3;

/// Two Pandas facing each other across a 2 kg box (0.2 × 0.3 × 0.15 m) held on its ±y faces,
/// the grasp frames' z axes into the box; the configuration closed.
fn two_arms(contact: GraspContact) -> (DualArmModel, Vec<f64>) {
    let base1 = SE3::from_xyz_rpy([0.0, -0.55, 0.0], [0.0, 0.0, std::f64::consts::FRAC_PI_2]);
    let base2 = SE3::from_xyz_rpy([0.0, 0.55, 0.0], [0.0, 0.0, -std::f64::consts::FRAC_PI_2]);
    let g1 = SE3::from_xyz_rpy([0.0, -0.15, 0.0], [-std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
    let g2 = SE3::from_xyz_rpy([0.0, 0.15, 0.0], [std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
    let object = RigidObject::solid_box(2.0, [0.2, 0.3, 0.15], [g1, g2]).unwrap().with_contacts([contact, contact]).unwrap();
    let model = DualArmModel::new(panda(base1), panda(base2), object, 0.5).unwrap();
    let mut q = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785].repeat(2);
    let mut data = DualArmData::new(&model);
    project_configuration(&model, &mut data, &mut q, 1e-15, 100).unwrap();
    // The box upright (its faces vertical), where the chain closed.
    let upright = SE3::from_translation(ArmsPlant::object_at_grasp(&model, &q).pose.translation);
    let mut ws = GraspWorkspace::new(&model);
    let mut q = model.grasp(&mut ws, &upright, Some(&q), &IkOptions::default()).unwrap().to_vec();
    project_configuration(&model, &mut data, &mut q, 1e-15, 100).unwrap();
    (model, q)
}

/// Torques that hold the arms at rest at `q` when each tool pushes on the object with `lift`
/// (N) upwards plus `squeeze` (N) along the line between the tools: `τ_i = C_i(q, 0) + J_iᵀ
/// f_i`.
fn holding_torques(model: &DualArmModel, q: &[f64], squeeze: f64, lift: f64) -> Vec<f64> {
    let mut tools = [Vector3::zeros(); 2];
    let mut data: Vec<Data> = (0..2).map(|i| Data::new(model.arm(i))).collect();
    for i in 0..2 {
        tool_jacobian(model.arm(i), &mut data[i], &q[model.range(i)]);
        tools[i] = data[i].tool_pose.translation;
    }
    let line = (tools[1] - tools[0]).normalize();
    let up = -model.gravity().normalize();
    let mut tau = Vec::new();
    for i in 0..2 {
        let range = model.range(i);
        let force = lift * up + if i == 0 { squeeze } else { -squeeze } * line;
        tool_jacobian(model.arm(i), &mut data[i], &q[range.clone()]);
        let jac = data[i].jacobian.clone();
        let c = nonlinear_effects(model.arm(i), &mut data[i], &q[range.clone()], &vec![0.0; range.len()]).clone();
        for k in 0..range.len() {
            tau.push(c[k] + (0..3).map(|a| jac[(a, k)] * force[a]).sum::<f64>());
        }
    }
    tau
}

#[test]
fn rigid_grasps_reproduce_the_closed_chains_constrained_motion() {
    let (model, q) = two_arms(GraspContact::Rigid);
    let n = model.dof();
    let mut r = rng(17);
    let mut dd = DualArmData::new(&model);
    let base = holding_torques(&model, &q, 30.0, 0.5 * model.object().mass() * model.gravity().norm());
    for trial in 0..5 {
        let tau: Vec<f64> = base.iter().zip(random_vec(&mut r, n, 2.0)).map(|(a, b)| a + if trial == 0 { 0.0 } else { b }).collect();
        forward_dynamics(&model, &mut dd, &q, &vec![0.0; n], &tau).unwrap();
        let object = ArmsPlant::object_at_grasp(&model, &q);
        let mut plant = ArmsPlant::new(model.clone(), &q, &vec![0.0; n], object).unwrap();
        plant.step(H, &tau).unwrap();
        // From rest the velocity-level step solves the same equations as the constrained
        // forward dynamics: M Δv = h (τ − C) + Gᵀν with G Δv = 0 (what is left is rounding and
        // the closure error's velocity correction, |e|/h).
        let expected: Vec<f64> = dd.qdd.iter().map(|a| a * H).collect();
        let scale = expected.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
        let err = plant.qd().iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        println!("trial {trial}: max |Δq̇| {err:e} rad/s, relative to max |h q̈| {:e}", err / scale);
        if trial == 0 {
            // The holding torques: both stay at rest (to rounding).
            assert!(scale <= 1e-12 && err <= 1e-12, "trial {trial}: {scale:e} {err:e}");
        } else {
            assert!(err <= 1e-9 * scale, "trial {trial}: {:e}", err / scale);
        }
    }
}

/// The patch grasps (μ, 4 cm) under torques for which each tool pushes up with `lift` (N) and
/// squeezes with `squeeze` (N).
fn squeezed(squeeze: f64, lift: f64, mu: f64) -> (ArmsPlant, Vec<f64>) {
    let (model, q) = two_arms(GraspContact::patch([0.04, 0.04], mu).unwrap());
    let tau = holding_torques(&model, &q, squeeze, lift);
    let object = ArmsPlant::object_at_grasp(&model, &q);
    let n = model.dof();
    (ArmsPlant::new(model, &q, &vec![0.0; n], object).unwrap(), tau)
}

/// The object's displacement and rotation relative to arm 1's tool since the start.
fn slip(plant: &ArmsPlant, start: &SE3) -> (f64, f64) {
    let mut data = Data::new(plant.model().arm(0));
    tool_jacobian(plant.model().arm(0), &mut data, &plant.q()[plant.model().range(0)]);
    let rel = data.tool_pose.inverse().compose(&plant.object().pose);
    let d = start.inverse().compose(&rel);
    (d.translation.norm(), chaindyn::spatial::log3(&d.rotation).norm())
}

#[test]
fn a_squeezed_patch_grasp_holds_without_creep() {
    // 2 μ N = 40 N against a weight of 19.6 N, each tool lifting half of it.
    let (mut plant, tau) = squeezed(40.0, 9.81, 0.5);
    let mut data = Data::new(plant.model().arm(0));
    tool_jacobian(plant.model().arm(0), &mut data, &plant.q()[plant.model().range(0)]);
    let start = data.tool_pose.inverse().compose(&plant.object().pose);
    let mut worst = (0.0_f64, 0.0_f64, 0.0_f64);
    for k in 0..1000 {
        plant.step(H, &tau).unwrap();
        let u = plant.impulses().iter().map(|c| c.velocity.iter().fold(0.0_f64, |a, x| a.max(x.abs()))).fold(0.0, f64::max);
        // Every corner sticks or carries nothing (the corners' share of the load is not unique:
        // the solver takes a vertex of the set of solutions, which may leave a corner unloaded).
        assert!(plant.impulses().iter().all(|c| c.state != ContactState::Slip), "step {k}: {:?}", plant.impulses());
        assert!(plant.impulses().iter().filter(|c| c.state == ContactState::Stick).count() >= 4, "step {k}: {:?}", plant.impulses());
        let (d, a) = slip(&plant, &start);
        worst = (worst.0.max(u), worst.1.max(d), worst.2.max(a));
        assert!(u <= 1e-9 && d <= 1e-9 && a <= 1e-9, "step {k}: relative velocity {u:e}, slip {d:e} m, {a:e} rad");
    }
    println!("worst relative velocity {:e} m/s, slip {:e} m, {:e} rad", worst.0, worst.1, worst.2);
    assert_eq!(allocations(|| plant.step(H, &tau).map(|_| ()).unwrap()), 0, "a step allocated");
}

#[test]
fn a_patch_grasp_squeezed_too_little_slips_down_with_coulombs_law() {
    // 2 μ N = 8 N against a weight of 19.6 N; each tool lifts what its friction can carry, μ N,
    // so that the arms stay at rest while the object slides down between the pads with
    // a = g − 2 μ N / m.
    let (squeeze, mu) = (8.0, 0.5);
    let (mut plant, tau) = squeezed(squeeze, mu * squeeze, mu);
    let g = plant.model().gravity().norm();
    let m = plant.model().object().mass();
    let a = g - 2.0 * mu * squeeze / m;
    let mut data = Data::new(plant.model().arm(0));
    tool_jacobian(plant.model().arm(0), &mut data, &plant.q()[plant.model().range(0)]);
    let start = data.tool_pose.inverse().compose(&plant.object().pose);
    let z0 = plant.object().pose.translation.z;
    let down = plant.model().gravity().normalize();
    let model = plant.model().clone();
    // Until the pad's centre of pressure, which the tools' torques hold at the tool origin (they
    // apply no moment), would leave the patch: after a fall of half the patch (2 cm, at about
    // 84 ms) the pads must tilt and the arms move.
    let steps = 80;
    assert!(a * H * H * (steps * (steps + 1)) as f64 / 2.0 < 0.02);
    let (mut worst, mut worst_arms) = (0.0_f64, 0.0_f64);
    for k in 1..=steps {
        plant.step(H, &tau).unwrap();
        // Coulomb's law: the object's speed grows by a h per step, its fall by Σ h v.
        let v = plant.object().velocity;
        let exact = -a * H * k as f64;
        worst = worst.max((v.z - exact).abs() / exact.abs());
        let fallen = z0 - plant.object().pose.translation.z;
        let exact_fall = a * H * H * (k * (k + 1)) as f64 / 2.0;
        let arms = plant.qd().iter().fold(0.0_f64, |a, x| a.max(x.abs()));
        worst_arms = worst_arms.max(arms);
        assert!((v.z - exact).abs() <= 1e-9 * exact.abs(), "step {k}: {} vs {exact}", v.z);
        assert!((fallen - exact_fall).abs() <= 1e-9 * exact_fall, "step {k}: fell {fallen} vs {exact_fall}");
        assert!(arms <= 1e-9, "step {k}: the arms move, {arms:e} rad/s");
        // Each loaded corner slides down relative to its pad and its friction along the slip is
        // −μ p_n (the square's edge; across the slip a corner's share is not unique, the
        // pad's total is opposite the slip).
        for gi in 0..2 {
            let mut data = Data::new(model.arm(gi));
            tool_jacobian(model.arm(gi), &mut data, &plant.q()[model.range(gi)]);
            let rt = data.tool_pose.rotation;
            let mut total = Vector3::zeros();
            let loaded = plant.impulses()[4 * gi..4 * gi + 4].iter().filter(|c| c.normal > 1e-9 * squeeze * H);
            for c in loaded {
                assert_eq!(c.state, ContactState::Slip, "grasp {gi}: {c:?}");
                let u = rt * Vector3::new(c.velocity[0], c.velocity[1], 0.0);
                let f = rt * Vector3::new(c.friction[0], c.friction[1], 0.0);
                assert!(u.dot(&down) > (1.0 - 1e-9) * u.norm() && u.norm() > 0.0, "grasp {gi}: slip {u:?}");
                assert!((f.dot(&u.normalize()) + mu * c.normal).abs() <= 1e-9 * mu * c.normal, "grasp {gi}: {c:?}");
                total += f;
            }
            assert!(total.dot(&down) < -(1.0 - 1e-9) * total.norm(), "grasp {gi}: friction {total:?}");
            assert!((total.norm() - mu * squeeze * H).abs() <= 1e-9 * mu * squeeze * H, "grasp {gi}: friction {total:?}");
        }
    }
    let (d, _) = slip(&plant, &start);
    println!("slip after {steps} steps: {d:e} m (Coulomb: {:e}); worst relative speed error {worst:e}, arms' speed {worst_arms:e} rad/s", a * H * H * (steps * (steps + 1)) as f64 / 2.0);
}

