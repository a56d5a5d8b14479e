//! The decoupled controller's force policies (control::internal_force, docs/theory.md §10) on
//! the shipped two-Panda box task: the motion is unchanged by the policy, two parametrisations
//! of one force split move the arms alike, the friction policy keeps every grasp inside its
//! cone with the margin at a squeeze near the pointwise LP minimum (clarabel), and an arm with
//! 35 % of the Panda's effort limits completes the task with `capacity` / `optimal` where the
//! constant c₁ = 0.5 saturates it; every solved plan is checked against the wrenches the plant
//! realises (a rigid grasp beside a patch keeps the patch pressed and its margin; a plant the
//! controller does not model is reported violated), and the contact figures and margins the
//! program cannot honour are refused.

use crate::common;
use chaindyn::closed_chain::grasp_contact::GraspContact;
use chaindyn::closed_chain::*;
use chaindyn::control::*;
use chaindyn::sim::*;
use chaindyn::spatial::Vec6;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use common::*;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;

const MARGIN: f64 = 0.1;

fn patch() -> GraspContact {
    GraspContact::patch([0.1, 0.1], 0.5).unwrap()
}

fn friction(objective: ForceObjective) -> ForcePolicy {
    ForcePolicy { internal: InternalForcePolicy::Friction { margin: MARGIN, objective, reference_weight: 0.0 }, load: LoadDistribution::Schedule, contacts: vec![patch(); 2] }
}

fn lift(model: &DualArmModel, q: &[f64], policy: ForcePolicy) -> DecoupledController {
    let mut c = chaindyn::scenarios::lift_controller(model, q).unwrap();
    c.set_force_policy(policy).unwrap();
    c
}

/// A run of a perfect model: no joint damping (the controller does not model it), and the
/// semi-implicit Euler integrator, so that the controller's torque is evaluated at the state the
/// accelerations are taken at (RK4 holds it over four stages at other states, where `A*ᵀ τ₁ˢ`
/// is no longer exactly invisible to the motion).
fn run(plant: DualArmModel, ctrl: DecoupledController, q: &[f64], duration: f64) -> Record {
    let opts = SimOptions { integrator: Integrator::SemiImplicitEuler, damping: Some(vec![0.0; 14]), ..SimOptions::default() };
    let mut sim = Simulation::new(plant, ctrl, opts, q, &vec![0.0; 14]).unwrap();
    sim.run(duration).unwrap();
    sim.record().clone()
}

fn rotation(rec: &Record, k: usize) -> Matrix3<f64> {
    let m = &rec.object_pose[16 * k..16 * k + 16];
    Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10])
}

fn skew(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// The contact-frame wrench of grasp i at row k, from the recorded world wrench at the tool.
fn contact_wrench(model: &DualArmModel, rec: &Record, k: usize, i: usize) -> Vec6 {
    let f = Vec6::from_column_slice(rec.f_row(k, i));
    let rt = (rotation(rec, k) * model.object().grasp(i).rotation).transpose();
    let lin = rt * f.fixed_rows::<3>(0);
    let ang = rt * f.fixed_rows::<3>(3);
    Vec6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

/// The least squeeze `f_z,1 + f_z,2` over ε of the split `c₁Y − ε`, `c₂Y + ε` with both grasps
/// inside their cones with the margin: an LP solved by clarabel, built here from the record
/// (object pose, Y, c₁) without the library's policy code.
fn lp_min_squeeze(model: &DualArmModel, rec: &Record, k: usize, contacts: &[GraspContact; 2], margin: f64) -> f64 {
    let rot = rotation(rec, k);
    let y = Vec6::from_column_slice(Record::row6(&rec.y, k));
    let c1 = rec.c1[k];
    // w_i = M_i φ_i with M_i = diag(Rᵢᵀ, Rᵢᵀ) [[1, 0], [−S(r_i), 1]], φ₁ = c₁Y − ε, φ₂ = c₂Y + ε.
    let mut a_rows: Vec<Vec<f64>> = Vec::new();
    let mut b: Vec<f64> = Vec::new();
    let mut cost = [0.0; 6];
    for i in 0..2 {
        let g = model.object().grasp(i);
        let ri = rot * g.translation;
        let rt = (rot * g.rotation).transpose();
        let mut m = nalgebra::Matrix6::<f64>::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-rt * skew(&ri)));
        let (sign, share) = if i == 0 { (-1.0, c1) } else { (1.0, 1.0 - c1) };
        let w0 = m * (y * share);
        for v in 0..6 {
            cost[v] += sign * m[(2, v)];
        }
        let rows = contacts[i].rows();
        for r in 0..rows.len {
            let mut a = Vec6::from_column_slice(&rows.a[r]);
            a[2] += margin * rows.cap_fz[r];
            let bb = rows.b[r] - margin * rows.cap_0[r];
            let coef = m.transpose() * a;
            a_rows.push((0..6).map(|v| sign * coef[v]).collect());
            b.push(bb - a.dot(&w0));
        }
    }
    let pm = CscMatrix::from(&vec![vec![0.0; 6]; 6]);
    let am = CscMatrix::from(&a_rows);
    let settings = DefaultSettingsBuilder::default().verbose(false).tol_gap_abs(1e-10).tol_gap_rel(1e-10).tol_feas(1e-10).build().unwrap();
    let cones = [NonnegativeConeT(b.len())];
    let mut s = DefaultSolver::new(&pm, &cost, &am, &b, &cones, settings).unwrap();
    s.solve();
    assert_eq!(s.solution.status, SolverStatus::Solved, "row {k}");
    // The squeeze at the optimum: cost·ε plus the constant part.
    let eps = Vec6::from_column_slice(&s.solution.x);
    let mut total = 0.0;
    for i in 0..2 {
        let rt = (rot * model.object().grasp(i).rotation).transpose();
        let phi = if i == 0 { y * c1 - eps } else { y * (1.0 - c1) + eps };
        total += (rt * phi.fixed_rows::<3>(0)).z;
    }
    total
}

#[test]
fn the_motion_is_unchanged_by_the_friction_policy() {
    let (model, q) = two_pandas_box(0.5);
    let fixed = run(model.clone(), lift(&model, &q, ForcePolicy::default()), &q, 2.5);
    for objective in [ForceObjective::Squeeze, ForceObjective::Torque] {
        let policy = run(model.clone(), lift(&model, &q, friction(objective)), &q, 2.5);
        // Both feasible: no torque clipped; the program solved at every row.
        assert!(fixed.saturated.iter().all(|&s| s == 0));
        assert!(policy.saturated.iter().all(|&s| s == 0));
        assert!(policy.force_policy.iter().all(|&s| s == PolicyStatus::Solved.code()), "{objective:?}");
        assert!(fixed.force_policy.iter().all(|&s| s == PolicyStatus::Fixed.code()));
        // The internal wrench did change (the policy is not the fixed reference) …
        let de = fixed.eps.iter().zip(&policy.eps).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(de > 1.0, "{objective:?}: ε moved by {de} N only");
        // … and the motion did not.
        assert_close(&format!("{objective:?}: pose error"), &policy.pose_error, &fixed.pose_error, 1e-9);
        assert_close(&format!("{objective:?}: q"), &policy.q, &fixed.q, 1e-9);
    }
}

#[test]
fn two_parametrisations_of_one_force_split_give_the_same_accelerations() {
    let (model, q0) = two_pandas_box(0.5);
    let mut r = rng(5);
    let mut data = DualArmData::new(&model);
    for kind in [MotionReduction::Object, MotionReduction::Joints] {
        for _ in 0..5 {
            let (q, qd) = closed_state(&model, &mut data, &q0, &mut r);
            let (ca, cb) = (r.random_range(0.0..1.0), r.random_range(0.0..1.0));
            let eps_a = Vec6::from_column_slice(&random_vec(&mut r, 6, 20.0));
            let mut a = DecoupledController::new(model.clone(), kind, &q0).unwrap();
            a.c1 = Schedule::Constant(ca);
            a.eps_ref = WrenchReference::Constant(eps_a);
            kinematic_terms(&model, &mut data, &q, &qd);
            let rot = data.object_pose.rotation;
            let tau_a = a.torque(0.0, &q, &qd, None).unwrap().clone();
            let mut plant_a = model.clone();
            plant_a.set_c1(ca).unwrap();
            forward_dynamics(&plant_a, &mut data, &q, &qd, tau_a.as_slice()).unwrap();
            let (qdd_a, f_a, y) = (data.qdd.clone(), [data.f[0], data.f[1]], data.y);
            // The same (f₁, f₂) with c₁' = cb: ε' = ε + (c₁' − c₁) Y, given in the object frame.
            let eps_world = rot_wrench(&rot, &eps_a) + y * (cb - ca);
            let mut b = DecoupledController::new(model.clone(), kind, &q0).unwrap();
            b.c1 = Schedule::Constant(cb);
            b.eps_ref = WrenchReference::Constant(rot_wrench(&rot.transpose(), &eps_world));
            let tau_b = b.torque(0.0, &q, &qd, None).unwrap().clone();
            let mut plant_b = model.clone();
            plant_b.set_c1(cb).unwrap();
            forward_dynamics(&plant_b, &mut data, &q, &qd, tau_b.as_slice()).unwrap();
            assert_close("q̈", data.qdd.as_slice(), qdd_a.as_slice(), 1e-9);
            assert_close("f₁", data.f[0].as_slice(), f_a[0].as_slice(), 1e-9);
            assert_close("f₂", data.f[1].as_slice(), f_a[1].as_slice(), 1e-9);
            // And the policy route: capacity's c₁ realised in the schedule's parametrisation
            // gives the torque of a controller whose schedule is that c₁.
            let mut cap = DecoupledController::new(model.clone(), kind, &q0).unwrap();
            cap.c1 = Schedule::Constant(ca);
            cap.eps_ref = WrenchReference::Constant(eps_a);
            cap.set_force_policy(ForcePolicy { load: LoadDistribution::Capacity, ..ForcePolicy::default() }).unwrap();
            let tau_cap = cap.torque(0.0, &q, &qd, None).unwrap().clone();
            let c_cap = cap.last.as_ref().unwrap().force.c1;
            let mut same = DecoupledController::new(model.clone(), kind, &q0).unwrap();
            same.c1 = Schedule::Constant(c_cap);
            same.eps_ref = WrenchReference::Constant(eps_a);
            let tau_same = same.torque(0.0, &q, &qd, None).unwrap().clone();
            assert_close("capacity's c₁ by reparametrisation", tau_cap.as_slice(), tau_same.as_slice(), 1e-9);
        }
    }
}

fn rot_wrench(rot: &Matrix3<f64>, w: &Vec6) -> Vec6 {
    let l = rot * w.fixed_rows::<3>(0);
    let a = rot * w.fixed_rows::<3>(3);
    Vec6::new(l.x, l.y, l.z, a.x, a.y, a.z)
}

#[test]
fn the_friction_policy_keeps_the_margin_at_a_squeeze_near_the_lp_minimum() {
    let (model, q) = two_pandas_box(0.5);
    let contacts = [patch(); 2];
    // The fixed 20 N squeeze at c₁ = 0.5 leaves a grasp outside its cone (so the policy has
    // work to do).
    let fixed = run(model.clone(), lift(&model, &q, ForcePolicy::default()), &q, 2.5);
    let fixed_min = (0..fixed.len()).flat_map(|k| (0..2).map(move |i| (k, i))).map(|(k, i)| contacts[i].margin(&contact_wrench(&model, &fixed, k, i)).margin).fold(f64::INFINITY, f64::min);
    assert!(fixed_min < 0.0, "the fixed squeeze keeps margin {fixed_min}");
    let rec = run(model.clone(), lift(&model, &q, friction(ForceObjective::Squeeze)), &q, 2.5);
    let mut worst_ratio: f64 = 0.0;
    let mut min_margin = f64::INFINITY;
    let (mut peak, mut peak_lp) = (0.0f64, 0.0f64);
    for k in 0..rec.len() {
        let w = [contact_wrench(&model, &rec, k, 0), contact_wrench(&model, &rec, k, 1)];
        for i in 0..2 {
            min_margin = min_margin.min(contacts[i].margin(&w[i]).margin);
        }
        if k % 25 == 0 {
            let squeeze = w[0][2] + w[1][2];
            let lp = lp_min_squeeze(&model, &rec, k, &contacts, MARGIN);
            worst_ratio = worst_ratio.max(squeeze / lp);
            peak = peak.max(squeeze);
            peak_lp = peak_lp.max(lp);
            assert!(squeeze >= lp * (1.0 - 1e-9), "row {k}: squeeze {squeeze} below the LP minimum {lp}");
        }
    }
    println!("friction policy: min margin {min_margin}, worst squeeze / LP {worst_ratio}, peak squeeze {peak} N, peak LP {peak_lp} N");
    assert!(min_margin >= MARGIN - 1e-6, "min margin {min_margin}");
    assert!(worst_ratio <= 1.15, "squeeze / LP minimum {worst_ratio}");
    assert!(peak <= 1.15 * peak_lp);
    // The regularisation moves the squeeze by a hair only.
    assert!(worst_ratio <= 1.0 + 1e-3, "squeeze / LP minimum {worst_ratio}");
}

/// The lift as the shipped examples run it (RK4, the URDF's joint damping, 4 s) on 4 cm × 4 cm
/// patches with μ = 0.5 (examples/lift_patch_friction.toml): the fixed 20 N squeeze tilts the
/// grasps at once; the friction policy with a 10 % margin and the controller cancelling the
/// joints' damping keeps every recorded margin at 0.1 or more for the whole run, at a squeeze
/// within 1.15 of the pointwise LP minimum; without the compensation the damping (which the
/// law does not otherwise model) takes the margin below what was planned.
#[test]
fn on_4_cm_patches_with_rk4_and_the_damping_compensated_the_margin_holds_near_the_lp_minimum() {
    let (model, q) = two_pandas_box(0.5);
    let small = GraspContact::patch([0.04, 0.04], 0.5).unwrap();
    let contacts = [small; 2];
    let plant = model.with_object(model.object().clone().with_contacts(contacts).unwrap());
    let damping: Vec<f64> = plant.arms().iter().flat_map(|a| a.joints().iter().map(|j| j.damping)).collect();
    assert!(damping.iter().all(|&d| d > 0.0), "{damping:?}");
    let rk4 = |ctrl: DecoupledController| {
        let mut sim = Simulation::new(plant.clone(), ctrl, SimOptions::default(), &q, &[0.0; 14]).unwrap();
        sim.run(4.0).unwrap();
        sim.record().clone()
    };
    let least = |rec: &Record| rec.grasp_margin.iter().fold(f64::INFINITY, |a, &b| a.min(b));
    let fixed = rk4(lift(&plant, &q, ForcePolicy::default()));
    assert!(fixed.grasp_margin[0] < 0.0 && fixed.grasp_margin[1] < 0.0, "the fixed squeeze holds at t = 0");
    let policy = ForcePolicy { contacts: contacts.to_vec(), ..friction(ForceObjective::Squeeze) };
    let uncompensated = rk4(lift(&plant, &q, policy.clone()));
    let mut ctrl = lift(&plant, &q, policy);
    ctrl.set_damping_compensation(Some(damping)).unwrap();
    let rec = rk4(ctrl);
    assert_eq!(rec.len(), 4001);
    assert!(rec.force_policy.iter().all(|&s| s == PolicyStatus::Solved.code()));
    let (mut worst_ratio, mut peak, mut peak_lp) = (0.0f64, 0.0f64, 0.0f64);
    let mut recomputed = f64::INFINITY;
    for k in 0..rec.len() {
        let w = [contact_wrench(&plant, &rec, k, 0), contact_wrench(&plant, &rec, k, 1)];
        for i in 0..2 {
            recomputed = recomputed.min(contacts[i].margin(&w[i]).margin);
        }
        if k % 20 == 0 {
            let squeeze = w[0][2] + w[1][2];
            let lp = lp_min_squeeze(&plant, &rec, k, &contacts, MARGIN);
            assert!(squeeze >= lp * (1.0 - 1e-9), "row {k}: squeeze {squeeze} below the LP minimum {lp}");
            worst_ratio = worst_ratio.max(squeeze / lp);
            peak = peak.max(squeeze);
            peak_lp = peak_lp.max(lp);
        }
    }
    println!(
        "4 cm patches, RK4: min margin {} (recomputed {recomputed}; {} without the compensation), squeeze / LP {worst_ratio}, peak {peak} N, peak LP {peak_lp} N",
        least(&rec),
        least(&uncompensated)
    );
    assert!(least(&rec) >= MARGIN - 1e-9 && recomputed >= MARGIN - 1e-9, "min margin {} / {recomputed}", least(&rec));
    assert!(least(&uncompensated) < MARGIN - 1e-4, "without the compensation: {}", least(&uncompensated));
    assert!(worst_ratio <= 1.15 && peak <= 1.15 * peak_lp, "squeeze / LP minimum {worst_ratio}, peaks {peak} / {peak_lp}");
}

/// The shipped box task with arm 1's effort limits scaled to 35 % of the Panda's, and a 3 kg
/// box (the 2 kg one keeps the weak arm just below its limits at c₁ = 0.5: 97 %).
fn weak_arm_plant(c1: f64) -> (DualArmModel, Vec<f64>) {
    let (model, q) = two_pandas_box(c1);
    let urdf = std::fs::read_to_string(models_dir().join("panda.urdf")).unwrap();
    let scaled = urdf.replace("effort=\"87.0\"", &format!("effort=\"{}\"", 0.35 * 87.0)).replace("effort=\"12.0\"", &format!("effort=\"{}\"", 0.35 * 12.0));
    assert_ne!(scaled, urdf);
    let weak = chaindyn::scenarios::panda(&scaled, *model.arm(0).base_pose()).unwrap();
    let object = RigidObject::solid_box(3.0, [0.2, 0.3, 0.15], model.object().grasps().to_vec()).unwrap();
    let plant = DualArmModel::new(weak, model.arm(1).clone(), object, c1).unwrap();
    (plant, q)
}

#[test]
fn an_arm_with_35_percent_effort_completes_the_task_with_capacity_or_optimal() {
    let (plant, q) = weak_arm_plant(0.5);
    let limits: Vec<f64> = plant.arms().iter().flat_map(|a| a.joints().iter().map(|j| j.effort_limit)).collect();
    assert!((limits[0] - 0.35 * 87.0).abs() < 1e-12 && limits[7] == 87.0);
    let constant = run(plant.clone(), lift(&plant, &q, ForcePolicy::default()), &q, 2.5);
    let clipped: u32 = constant.saturated.iter().sum();
    println!("constant c1 = 0.5: {clipped} clipped joint-steps");
    assert!(clipped > 0, "the constant split does not saturate the weak arm");
    for load in [LoadDistribution::Capacity, LoadDistribution::Optimal] {
        let rec = run(plant.clone(), lift(&plant, &q, ForcePolicy { load, ..ForcePolicy::default() }), &q, 2.5);
        let clipped: u32 = rec.saturated.iter().sum();
        let err = Vec6::from_column_slice(Record::row6(&rec.pose_error, rec.len() - 1)).norm();
        println!("{load:?}: {clipped} clipped, final pose error {err}");
        assert_eq!(clipped, 0, "{load:?} clips");
        assert!(err < 1e-4, "{load:?}: final pose error {err}");
        if load == LoadDistribution::Optimal {
            // The program (torque rows of both arms) was feasible at every logged state.
            assert!(rec.force_policy.iter().all(|&s| s == PolicyStatus::Solved.code()));
        }
    }
}

#[test]
fn infeasible_programs_fall_back_and_the_record_says_so() {
    // A grasp that cannot hold the box: friction 0.05 with a 50 % margin.
    let (model, q) = two_pandas_box(0.5);
    let slippery = GraspContact::patch([0.02, 0.02], 0.05).unwrap();
    let policy = ForcePolicy { internal: InternalForcePolicy::Friction { margin: 0.5, objective: ForceObjective::Squeeze, reference_weight: 0.0 }, load: LoadDistribution::Schedule, contacts: vec![slippery; 2] };
    let mut ctrl = lift(&model, &q, policy);
    ctrl.torque(0.0, &q, &vec![0.0; 14], None).unwrap();
    let d = ctrl.last.clone().unwrap();
    assert_eq!(d.force.status, PolicyStatus::Fallback);
    assert!(d.force.violation > 0.0 && d.force.violation.is_finite());
    let rec = run(model.clone(), ctrl, &q, 0.05);
    assert!(rec.force_policy.iter().all(|&s| s == PolicyStatus::Fallback.code()));
    // Bad figures are refused.
    let mut c = lift(&model, &q, ForcePolicy::default());
    for margin in [-0.1, 0.0, 0.5 * internal_force::MIN_MARGIN, 1.0, f64::NAN] {
        let bad = ForcePolicy { internal: InternalForcePolicy::Friction { margin, objective: ForceObjective::Squeeze, reference_weight: 0.0 }, ..ForcePolicy::default() };
        assert!(matches!(c.set_force_policy(bad), Err(ForcePolicyError::Margin(_))));
    }
    let bad = ForcePolicy { internal: InternalForcePolicy::Friction { margin: 0.1, objective: ForceObjective::Squeeze, reference_weight: -1.0 }, ..ForcePolicy::default() };
    assert!(matches!(c.set_force_policy(bad), Err(ForcePolicyError::ReferenceWeight(_))));
}

/// A plant whose grasps have `contacts`, and the lift under the friction policy on them with the
/// plant's joint damping compensated, run with RK4 for `duration` s (as the CLI runs the
/// examples); `compensate` false leaves the damping to the feedback.
fn verified_run(contacts: [GraspContact; 2], compensate: bool, duration: f64) -> (DualArmModel, Record, DecoupledController) {
    let (model, q) = two_pandas_box(0.5);
    let plant = model.with_object(model.object().clone().with_contacts(contacts).unwrap());
    let damping: Vec<f64> = plant.arms().iter().flat_map(|a| a.joints().iter().map(|j| j.damping)).collect();
    let mut ctrl = lift(&plant, &q, ForcePolicy { contacts: contacts.to_vec(), ..friction(ForceObjective::Squeeze) });
    if compensate {
        ctrl.set_damping_compensation(Some(damping)).unwrap();
    }
    let mut sim = Simulation::new(plant.clone(), ctrl, SimOptions::default(), &q, &[0.0; 14]).unwrap();
    sim.run(duration).unwrap();
    let rec = sim.record().clone();
    (plant, rec, sim.controller)
}

#[test]
fn a_rigid_grasp_beside_a_patch_keeps_the_patch_pressed_with_its_margin() {
    // The rigid grasp can carry the whole box: without the preload row the least squeeze put
    // the patch at the apex of its cone (the zero wrench, margin undefined, recorded as
    // separation) while the program reported solved.
    let small = GraspContact::patch([0.04, 0.04], 0.5).unwrap();
    for (patch, contacts) in [(1, [GraspContact::Rigid, small]), (0, [small, GraspContact::Rigid])] {
        let (plant, rec, ctrl) = verified_run(contacts, true, 0.5);
        assert_eq!(rec.len(), 501);
        assert!(rec.force_policy.iter().all(|&s| s == PolicyStatus::Solved.code()), "{contacts:?}");
        assert_eq!(ctrl.last.as_ref().unwrap().force.status, PolicyStatus::Solved);
        let (mut least, mut least_fz) = (f64::INFINITY, f64::INFINITY);
        for k in 0..rec.len() {
            let (m0, m1) = (rec.grasp_margin_row(k)[0], rec.grasp_margin_row(k)[1]);
            let (mp, mr) = if patch == 1 { (m1, m0) } else { (m0, m1) };
            assert!(mr.is_infinite(), "the rigid grasp has no margin");
            least = least.min(mp);
            let w = contact_wrench(&plant, &rec, k, patch);
            assert!((small.margin(&w).margin - mp).abs() <= 1e-12, "row {k}: the recorded margin is the patch's");
            least_fz = least_fz.min(w[2]);
        }
        println!("rigid + 4 cm patch (grasp {}): smallest patch margin {least}, smallest normal force {least_fz} N", patch + 1);
        // The patch presses with the least preload (the squeeze objective takes the least) …
        assert!((least_fz - internal_force::MIN_PRELOAD).abs() <= 1e-6, "f_z {least_fz}");
        // … and its rows bind at the margin: the reference pulls the load onto it as far as the
        // margin allows.
        assert!(least >= MARGIN - internal_force::MARGIN_TOLERANCE && least <= MARGIN + 1e-6, "margin {least}");
    }
}

#[test]
fn a_plan_the_plant_does_not_realise_is_reported_violated_row_by_row() {
    // Without the damping compensation the plant's damping (not in the law) moves the realised
    // wrenches off the plan: the rows where a margin falls more than the tolerance below 0.1
    // are violated, the others solved, and the controller's last report agrees with the record.
    let small = GraspContact::patch([0.04, 0.04], 0.5).unwrap();
    let (_, rec, ctrl) = verified_run([small; 2], false, 0.5);
    let tol = internal_force::MARGIN_TOLERANCE;
    let (mut solved, mut violated) = (0, 0);
    for k in 0..rec.len() {
        let least = rec.grasp_margin_row(k).iter().copied().fold(f64::INFINITY, f64::min);
        match rec.force_policy[k] {
            1 => {
                solved += 1;
                assert!(least >= MARGIN - tol, "row {k}: solved with margin {least}");
            }
            3 => {
                violated += 1;
                assert!(least < MARGIN - tol, "row {k}: violated with margin {least}");
            }
            s => panic!("row {k}: status {s}"),
        }
    }
    println!("uncompensated damping: {solved} solved, {violated} violated of {}", rec.len());
    assert!(violated > 0);
    let last = ctrl.last.as_ref().unwrap().force;
    assert_eq!(last.status.code(), rec.force_policy[rec.len() - 1]);
    if last.status == PolicyStatus::Violated {
        let least = rec.grasp_margin_row(rec.len() - 1).iter().copied().fold(f64::INFINITY, f64::min);
        assert!((last.violation - (MARGIN - least)).abs() <= 1e-15, "{} vs {}", last.violation, MARGIN - least);
    }
}

#[test]
fn verify_turns_only_a_solved_friction_plan_that_the_plant_misses_into_violated() {
    let policy = friction(ForceObjective::Squeeze);
    let tol = internal_force::MARGIN_TOLERANCE;
    let solved = ForceReport { status: PolicyStatus::Solved, ..ForceReport::default() };
    let cases: [([f64; 2], PolicyStatus, f64); 6] = [
        ([MARGIN, f64::INFINITY], PolicyStatus::Solved, 0.0),
        ([MARGIN - 0.5 * tol, 0.5], PolicyStatus::Solved, 0.0),
        ([0.5, MARGIN - 2.0 * tol], PolicyStatus::Violated, 2.0 * tol),
        ([-1.0, f64::INFINITY], PolicyStatus::Violated, MARGIN + 1.0),
        ([f64::NAN, 0.5], PolicyStatus::Violated, MARGIN + 1.0),
        ([f64::INFINITY, f64::INFINITY], PolicyStatus::Solved, 0.0),
    ];
    for (realised, status, violation) in cases {
        let mut r = solved;
        assert_eq!(internal_force::verify(&mut r, &policy, &realised), status == PolicyStatus::Violated, "{realised:?}");
        assert_eq!(r.status, status, "{realised:?}");
        assert!((r.violation - violation).abs() <= 1e-15, "{realised:?}: {}", r.violation);
    }
    // A fallback, the fixed policy and `optimal` without friction are left as they are.
    for (status, policy) in [
        (PolicyStatus::Fallback, policy),
        (PolicyStatus::Fixed, ForcePolicy::default()),
        (PolicyStatus::Solved, ForcePolicy { load: LoadDistribution::Optimal, ..ForcePolicy::default() }),
    ] {
        let mut r = ForceReport { status, violation: 0.25, ..ForceReport::default() };
        assert!(!internal_force::verify(&mut r, &policy, &[-1.0, -1.0]));
        assert_eq!((r.status, r.violation), (status, 0.25));
    }
    assert_eq!(PolicyStatus::ALL.map(PolicyStatus::code), [0, 1, 2, 3]);
    assert_eq!(PolicyStatus::ALL.map(PolicyStatus::name), ["fixed", "solved", "fallback", "violated"]);
}

#[test]
fn contact_figures_outside_the_programs_numerics_are_refused_with_the_bound() {
    use chaindyn::closed_chain::grasp_contact::{MAX_FIGURE, MAX_FRICTION, MIN_CUP_MOMENT, MIN_FRICTION, MIN_PATCH_SIDE};
    use chaindyn::error::NumberRule;
    let rule = |r: Result<GraspContact, chaindyn::error::GraspContactError>| r.map(|_| ()).map_err(|e| (e.what, e.rule));
    assert_eq!(rule(GraspContact::patch([0.04, 0.04], 1e12)), Err(("friction", NumberRule::AboveMaximum { max: MAX_FRICTION })));
    assert_eq!(rule(GraspContact::patch([1e-12, 0.04], 0.5)), Err(("patch size a", NumberRule::BelowMinimum { min: MIN_PATCH_SIDE })));
    assert_eq!(rule(GraspContact::patch([0.04, 1.9e-6], 0.5)), Err(("patch size b", NumberRule::BelowMinimum { min: MIN_PATCH_SIDE })));
    assert_eq!(rule(GraspContact::point(1e-4)), Err(("friction", NumberRule::BelowMinimum { min: MIN_FRICTION })));
    assert_eq!(rule(GraspContact::point(10.5)), Err(("friction", NumberRule::AboveMaximum { max: MAX_FRICTION })));
    assert_eq!(rule(GraspContact::suction(11.0, 50.0, 1.0, 1.0)), Err(("friction", NumberRule::AboveMaximum { max: MAX_FRICTION })));
    assert_eq!(rule(GraspContact::suction(0.5, 1e13, 1.0, 1.0)), Err(("pull-off force", NumberRule::TooLarge { limit: MAX_FIGURE })));
    assert_eq!(rule(GraspContact::patch([1e13, 0.04], 0.5)), Err(("patch size a", NumberRule::TooLarge { limit: MAX_FIGURE })));
    assert_eq!(rule(GraspContact::point(f64::NAN)), Err(("friction", NumberRule::NotFinite)));
    assert_eq!(rule(GraspContact::point(0.0)), Err(("friction", NumberRule::NotPositive)));
    let e = GraspContact::patch([1e-12, 0.04], 0.5).unwrap_err();
    assert_eq!(e.to_string(), "grasp contact: patch size a 1e-12 is below 2e-6");
    assert_eq!(GraspContact::point(1e12).unwrap_err().to_string(), "grasp contact: friction 1000000000000 is above 10");
    // The bounds themselves are accepted.
    assert!(GraspContact::patch([MIN_PATCH_SIDE, MAX_FIGURE], MAX_FRICTION).is_ok());
    assert!(GraspContact::point(MIN_FRICTION).is_ok());
    assert!(GraspContact::suction(MIN_FRICTION, MAX_FIGURE, MAX_FIGURE, MAX_FIGURE).is_ok());
    assert!(GraspContact::suction(0.5, 1e-300, MIN_CUP_MOMENT, MIN_CUP_MOMENT).is_ok());
    assert_eq!(rule(GraspContact::suction(0.5, 50.0, 1e-12, 1.0)), Err(("moment limit", NumberRule::BelowMinimum { min: MIN_CUP_MOMENT })));
    assert_eq!(rule(GraspContact::suction(0.5, 50.0, 1.0, 4e-6)), Err(("torsion limit", NumberRule::BelowMinimum { min: MIN_CUP_MOMENT })));
    // A model built by hand is checked by `check`, by the object and by the policy.
    let hand = GraspContact::Patch { size: [1e-12, 1e-12], friction: 0.5 };
    assert!(hand.check().is_err());
    let (model, q) = two_pandas_box(0.5);
    assert!(model.object().clone().with_contacts([hand, GraspContact::Rigid]).is_err());
    let mut c = lift(&model, &q, ForcePolicy::default());
    let bad = ForcePolicy { contacts: vec![GraspContact::Rigid, GraspContact::Point { friction: 1e12 }], ..friction(ForceObjective::Squeeze) };
    assert!(matches!(c.set_force_policy(bad), Err(ForcePolicyError::Contact { grasp: 1, .. })));
    // The smallest margin is accepted, and margin 0 is refused with it named.
    let at = |margin| ForcePolicy { internal: InternalForcePolicy::Friction { margin, objective: ForceObjective::Squeeze, reference_weight: 0.0 }, ..ForcePolicy::default() };
    assert!(c.set_force_policy(at(internal_force::MIN_MARGIN)).is_ok());
    let e = c.set_force_policy(at(0.0)).unwrap_err();
    assert!(e.to_string().starts_with("internal-force margin must be in [1e-4, 1)"), "{e}");
}
