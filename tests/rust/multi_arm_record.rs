//! The closed-chain simulator's record, summary and saved state for k = 3 and 4 arms: at every
//! row the tool wrenches `f_i`, the internal wrench ε and `Y` satisfy `Y = Σ L_i f_i` and
//! `ε_j = L_j f_j − c_j Y` with the grasp points recomputed from the row's joint angles, and
//! are the values `forward_dynamics` gives at the row's state; the grasp channels are
//! `grasp_load` of the row's wrenches; a restored k-arm simulation (from its state, and from
//! its saved bytes) continues bit for bit.

use crate::common::*;
use chaindyn::closed_chain::*;
use chaindyn::control::{DecoupledController, MotionReduction, PoseReference, WrenchReference};
use chaindyn::sim::{Record, RunSummary, SimOptions, Simulation, ZeroTorque};
use chaindyn::spatial::{vec6, Vec6};
use chaindyn::state::Saved;
use chaindyn::SE3;
use nalgebra::{Matrix3, Vector3};

/// k Pandas around a regular k-gon plate (1.5 kg), each tool on the middle of one edge at the
/// same joint angles (closed by the symmetry), arm `patch`'s grasp a friction patch (the others
/// rigid), the shares uneven.
fn pandas_plate(k: usize, patch: Option<usize>) -> (DualArmModel, Vec<f64>) {
    use std::f64::consts::PI;
    let q_panda = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785];
    let radius = if k == 3 { 0.55 } else { 0.6 };
    let (mut arms, mut tools) = (Vec::new(), Vec::new());
    for i in 0..k {
        let a = -PI / 2.0 + 2.0 * PI / k as f64 * i as f64;
        let arm = panda(SE3::from_xyz_rpy([radius * a.cos(), radius * a.sin(), 0.0], [0.0, 0.0, a + PI]));
        let mut d = chaindyn::Data::new(&arm);
        chaindyn::algorithms::forward_kinematics(&arm, &mut d, &q_panda);
        tools.push(d.tool_pose);
        arms.push(arm);
    }
    let centre = tools.iter().fold(Vector3::zeros(), |s, t| s + t.translation) / k as f64;
    let xc = SE3::new(Matrix3::identity(), centre);
    let grasps: Vec<SE3> = tools.iter().map(|t| xc.inverse() * *t).collect();
    let inertia = Matrix3::from_diagonal(&Vector3::new(0.02, 0.02, 0.04));
    let mut object = RigidObject::new(1.5, inertia, grasps).unwrap();
    if let Some(p) = patch {
        let mut contacts = vec![GraspContact::Rigid; k];
        contacts[p] = GraspContact::patch([0.04, 0.04], 0.6).unwrap();
        object = object.with_contacts(&contacts).unwrap();
    }
    let mut c: Vec<f64> = (0..k).map(|i| 1.0 + 0.25 * i as f64).collect();
    let sum: f64 = c.iter().sum();
    c.iter_mut().for_each(|x| *x /= sum);
    let first: f64 = c[1..].iter().sum();
    c[0] = 1.0 - first;
    (DualArmModel::from_arms(arms, object, c).unwrap(), [q_panda].repeat(k).concat())
}

/// A decoupled controller lifting the plate by 5 cm and squeezing with arms 2…k.
fn lifting(model: &DualArmModel, q0: &[f64]) -> DecoupledController {
    let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, q0).unwrap();
    let x0 = ctrl.data().object_pose;
    let lift = SE3::new(Matrix3::identity(), Vector3::new(0.0, 0.0, 0.05)) * x0;
    ctrl.pose = PoseReference::MinimumJerk { from: x0, to: lift, start: 0.0, duration: 0.3 };
    for j in 2..=model.arm_count() {
        let inward = -model.object().grasp(j - 1).translation.normalize() * (2.0 + j as f64);
        ctrl.set_eps_ref(j, WrenchReference::Constant(vec6(&inward, &Vector3::new(0.0, 0.0, 0.1 * j as f64)))).unwrap();
    }
    ctrl
}

/// `|a − b| ≤ tol · max(1, |b|)` entry by entry, `|b|` the largest entry of `b`.
fn close(what: &str, a: &[f64], b: &[f64], tol: f64) -> f64 {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / scale;
    assert!(err <= tol, "{what}: relative error {err:.3e} (a = {a:?}, b = {b:?})");
    err
}

/// `L [f; n] = [f; n + r × f]`: a wrench at a point `r` from the centre, moved to the centre.
fn to_centre(r: &Vector3<f64>, f: &[f64]) -> Vec6 {
    let (force, moment) = (Vector3::new(f[0], f[1], f[2]), Vector3::new(f[3], f[4], f[5]));
    vec6(&force, &(moment + r.cross(&force)))
}

/// Every row's wrenches against the identities and against `forward_dynamics` at its state;
/// the grasp channels against `grasp_load`. The largest relative errors (identities, dynamics).
fn check_rows(model: &DualArmModel, r: &Record) -> (f64, f64) {
    let (k, n, e) = (model.arm_count(), model.dof(), model.constraint_dim());
    assert_eq!((r.arms, r.internal, r.dof), (k, e, n));
    let mut data = DualArmData::new(model);
    let (mut worst_id, mut worst_fd) = (0.0f64, 0.0f64);
    for row in 0..r.len() {
        let q = &r.q[n * row..n * (row + 1)];
        let pose = &r.object_pose[16 * row..16 * (row + 1)];
        let centre = Vector3::new(pose[3], pose[7], pose[11]);
        let rotation = Matrix3::new(pose[0], pose[1], pose[2], pose[4], pose[5], pose[6], pose[8], pose[9], pose[10]);
        // The grasp points from the row's joint angles, arm by arm (independent of the chain's
        // workspace).
        let mut y = Vec6::zeros();
        let mut lever = Vec::new();
        for i in 0..k {
            let arm = model.arm(i);
            let mut d = chaindyn::Data::new(arm);
            chaindyn::algorithms::forward_kinematics(arm, &mut d, &q[model.range(i)]);
            let ri = d.tool_pose.translation - centre;
            y += to_centre(&ri, r.f_row(row, i));
            lever.push(ri);
        }
        let yr = Record::row6(&r.y, row);
        worst_id = worst_id.max(close(&format!("row {row}: Y = Σ L_i f_i"), y.as_slice(), yr, 1e-12));
        let c = r.c_row(row);
        assert_eq!(c, model.c(), "row {row}: the shares");
        assert_eq!(r.c1[row], c[0]);
        let eps = r.eps_row(row);
        for j in 1..k {
            let l = to_centre(&lever[j], r.f_row(row, j)) - c[j] * Vec6::from_column_slice(yr);
            worst_id = worst_id.max(close(&format!("row {row}: ε_{} = L f − c Y", j + 1), l.as_slice(), &eps[6 * (j - 1)..6 * j], 1e-12));
        }
        // Arm 1 balances the others: f₁ = L₁⁻¹ (c₁ Y − Σ_j ε_j).
        let sum: Vec6 = eps.chunks_exact(6).map(Vec6::from_column_slice).sum();
        let l1 = to_centre(&lever[0], r.f_row(row, 0)) - c[0] * Vec6::from_column_slice(yr);
        worst_id = worst_id.max(close(&format!("row {row}: L₁ f₁ − c₁ Y = −Σ ε_j"), l1.as_slice(), (-sum).as_slice(), 1e-12));
        // The plant's dynamics at the row's state under the row's applied torque.
        let qd = &r.qd[n * row..n * (row + 1)];
        let tau = &r.tau[n * row..n * (row + 1)];
        forward_dynamics(model, &mut data, q, qd, tau).unwrap();
        worst_fd = worst_fd.max(close(&format!("row {row}: ε"), eps, data.eps.as_slice(), 1e-12));
        worst_fd = worst_fd.max(close(&format!("row {row}: Y"), yr, data.y.as_slice(), 1e-12));
        for i in 0..k {
            worst_fd = worst_fd.max(close(&format!("row {row}: f_{}", i + 1), r.f_row(row, i), data.f[i].as_slice(), 1e-12));
            // The grasp channels: the contact model's load of the recorded wrench.
            let load = grasp_load(model.object().contact(i), &(rotation * model.object().grasp(i).rotation), &Vec6::from_column_slice(r.f_row(row, i)));
            let at = row * k + i;
            assert_eq!(r.grasp_margin[at].to_bits(), load.margin.margin.to_bits(), "row {row}: grasp {} margin", i + 1);
            assert_eq!(r.grasp_binding[at], load.margin.binding.index());
            assert_eq!(r.grasp_normal[at].to_bits(), load.normal.to_bits());
            assert_eq!(&r.grasp_cop[2 * at..2 * at + 2], &load.cop);
        }
    }
    (worst_id, worst_fd)
}

#[test]
fn a_k_arm_record_holds_every_arms_wrench_and_the_whole_internal_wrench_at_every_row() {
    for (k, patch) in [(3, Some(1)), (4, Some(3))] {
        let (model, q0) = pandas_plate(k, patch);
        let ctrl = lifting(&model, &q0);
        let mut sim = Simulation::new(model.clone(), ctrl, SimOptions::default(), &q0, &vec![0.0; model.dof()]).unwrap();
        sim.run(0.25).unwrap();
        let r = sim.record();
        let e = 6 * (k - 1);
        assert_eq!(r.len(), 251);
        for (c, len) in [("eps", r.eps.len()), ("eps_ref", r.eps_ref.len()), ("closure_error", r.closure_error.len())] {
            assert_eq!(len, 251 * e, "{c}");
        }
        assert_eq!(r.f.len(), 251 * 6 * k);
        assert_eq!((r.grasp_margin.len(), r.grasp_cop.len(), r.c.len()), (251 * k, 251 * 2 * k, 251 * k));
        let (id, fd) = check_rows(&model, r);
        eprintln!("k = {k}: identities to {id:.2e}, forward_dynamics to {fd:.2e} (relative)");
        // The last row's ε_d is the controller's whole reference, every block.
        assert_eq!(r.eps_ref_row(r.len() - 1), sim.controller.eps_desired());
        assert!(r.eps_ref_row(r.len() - 1)[6 * (k - 2)..].iter().any(|&x| x != 0.0), "arm k's block recorded");
        // The closure error of every block is recorded (and small).
        let worst = r.closure_error.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(worst > 0.0 && worst < 1e-8, "closure error {worst:.2e}");
        // The summary: a grasp and an arm per arm, the patch's margin finite, the others' +∞.
        let s = RunSummary::of(r, &model).unwrap();
        assert_eq!((s.grasps.len(), s.headroom.len()), (k, k));
        for (i, g) in s.grasps.iter().enumerate() {
            let least = (0..r.len()).map(|row| r.grasp_margin_row(row)[i]).fold(f64::INFINITY, f64::min);
            assert_eq!(g.min_margin, least, "grasp {}", i + 1);
            assert_eq!(g.min_margin.is_finite(), Some(i) == patch);
        }
        // Its force part of |ε − ε_ref| is over every block.
        let peak = (0..r.len())
            .map(|row| {
                let (a, b) = (r.eps_row(row), r.eps_ref_row(row));
                a.chunks_exact(6).zip(b.chunks_exact(6)).map(|(x, y)| (0..3).map(|i| (x[i] - y[i]).powi(2)).sum::<f64>()).sum::<f64>().sqrt()
            })
            .fold(0.0f64, f64::max);
        assert!((s.max_eps_force_error_n - peak).abs() <= 1e-12 * peak.max(1.0), "{} vs {peak}", s.max_eps_force_error_n);
        let fields = s.fields();
        let values = s.values();
        assert_eq!(fields.len(), values.len());
        // (Per extra arm: the grasp group's 8 fields and the arm group's 7.)
        assert_eq!(fields.len(), RunSummary::fields_for(2).len() + (k - 2) * 15);
        let at = |name: &str| fields.iter().position(|f| f.name == name).unwrap_or_else(|| panic!("{name}"));
        let last = format!("grasp{k}_min_margin");
        assert_eq!(values[at(&last)], chaindyn::sim::schema::FieldValue::Float(s.grasps[k - 1].min_margin));
        assert_eq!(fields[at(&format!("arm{k}_peak_torque_pct"))].doc, format!("arm {k}'s peak |τ| as a percentage of its effort limit"));
        // The arm-k fields follow the pattern of arms 1 and 2, in order: grasps, then arms.
        assert!(at(&format!("grasp{k}_first_slip_binding")) < at("arm1_peak_torque_pct"));
        assert!(at(&format!("arm{k}_min_position_margin_unit")) < at("force_policy_solved_steps"));
    }
}

#[test]
fn a_restored_k_arm_simulation_continues_bit_for_bit() {
    for k in [3, 4] {
        let (model, q0) = pandas_plate(k, Some(0));
        let mut sim = Simulation::new(model.clone(), lifting(&model, &q0), SimOptions::default(), &q0, &vec![0.0; model.dof()]).unwrap();
        sim.run(0.05).unwrap();
        let state = sim.state();
        assert_eq!(state.closure.len(), 6 * (k - 1));
        assert_eq!(state.sensors.as_ref().map(Vec::len), Some(k));
        let mut again = Simulation::restore(model.clone(), sim.controller.clone(), SimOptions::default(), state.clone()).unwrap();
        sim.run(0.05).unwrap();
        again.run(0.05).unwrap();
        assert_eq!(sim.q(), again.q());
        assert!(sim.record() == again.record(), "k = {k}: the records differ");
        // A misfit state is a typed error: another plant's arm count.
        let (other, _) = pandas_plate(if k == 3 { 4 } else { 3 }, None);
        let e = Simulation::restore(other.clone(), ZeroTorque::new(other.dof()), SimOptions::default(), state.clone()).err().unwrap();
        assert!(matches!(e, chaindyn::sim::closed_chain::RestoreError::Length { .. }), "{e}");
        let mut bad = state.clone();
        bad.closure.pop();
        let e = Simulation::restore(model.clone(), ZeroTorque::new(model.dof()), SimOptions::default(), bad).err().unwrap();
        assert_eq!(e, chaindyn::sim::closed_chain::RestoreError::Length { what: "closure", expected: 6 * (k - 1), got: 6 * (k - 1) - 1 });
        let mut bad = state.clone();
        bad.sensors.as_mut().unwrap().pop();
        let e = Simulation::restore(model.clone(), ZeroTorque::new(model.dof()), SimOptions::default(), bad).err().unwrap();
        assert_eq!(e.to_string(), format!("simulation state: sensors has {} entries, expected {k}", k - 1));
    }
    // Through the saved bytes (a zero-torque run: the state holds the plant of k arms).
    let (model, q0) = pandas_plate(3, Some(2));
    let mut sim = Simulation::new(model.clone(), ZeroTorque::new(model.dof()), SimOptions::default(), &q0, &vec![0.0; model.dof()]).unwrap();
    sim.run(0.05).unwrap();
    let bytes = sim.to_bytes();
    let mut again = Simulation::<ZeroTorque>::from_bytes(&bytes).unwrap();
    assert_eq!(again.plant().arm_count(), 3);
    sim.run(0.05).unwrap();
    again.run(0.05).unwrap();
    assert!(sim.record() == again.record(), "the records differ after the saved bytes");
    // The record alone, too.
    let r = Record::from_bytes(&sim.record().to_bytes()).unwrap();
    assert!(&r == sim.record());
    let mut bad = r.clone();
    bad.internal = 6;
    assert!(Record::from_bytes(&bad.to_bytes()).is_err());
}
