//! The force policies for k ≥ 3 arms (control::internal_force, docs/theory.md §10.6): three
//! Pandas around a cylinder, held by friction patches. The friction program's plan keeps every
//! grasp's realised margin (the plant's wrenches at every evaluated state) and its squeeze is the
//! pointwise LP minimum (clarabel, built here from the plant's wrenches); `capacity` keeps a weak
//! arm's torques within its limits where equal shares clip them; `optimal` gives shares on the
//! simplex whose objective is no worse than the fixed shares'; the policy's calls allocate
//! nothing; and the squeezes stated per grasp or per pair map to star-basis ε blocks that give
//! back those wrenches and balance on the object.

use crate::alloc::allocations;
use crate::common::*;
use chaindyn::closed_chain::grasp_contact::GraspContact;
use chaindyn::closed_chain::*;
use chaindyn::control::internal_force::{MARGIN_TOLERANCE, SQUEEZE_REGULARISATION, TORQUE_REGULARISATION};
use chaindyn::control::*;
use chaindyn::sim::*;
use chaindyn::spatial::{ang, lin, vec6, Vec6};
use chaindyn::SE3;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use nalgebra::{Matrix3, Matrix6, Vector3};
use rand::Rng;
use std::f64::consts::PI;

const MARGIN: f64 = 0.1;
/// The two-Panda box's symmetric grasp (chaindyn::scenarios::two_pandas_box): the tool 0.6 m in
/// front of the base, horizontal, 0.7 m up.
const Q_SYM: [f64; 7] = [0.000403, -0.245792, -0.000250, -2.149647, 0.000492, 3.474652, 0.784872];

fn patch() -> GraspContact {
    GraspContact::patch([0.1, 0.1], 0.5).unwrap()
}

/// Three Pandas 120° apart at 0.75 m from a vertical cylinder (radius 0.15 m, height 0.15 m,
/// `mass`), facing it, each tool's z axis horizontal into it (the grasp of the two-Panda box at
/// every arm); arm 1's effort limits scaled by `weak` (1: the Panda's); the object's contacts
/// `contacts` (one per grasp). Closed at the returned configuration (all arms at [`Q_SYM`]).
fn three_pandas(mass: f64, weak: f64, contacts: GraspContact) -> (DualArmModel, Vec<f64>) {
    let urdf = std::fs::read_to_string(models_dir().join("panda.urdf")).unwrap();
    let scaled = urdf.replace("effort=\"87.0\"", &format!("effort=\"{}\"", weak * 87.0)).replace("effort=\"12.0\"", &format!("effort=\"{}\"", weak * 12.0));
    let mut arms = Vec::new();
    let mut tools = Vec::new();
    for i in 0..3 {
        let th = 2.0 * PI / 3.0 * i as f64;
        let base = SE3::from_xyz_rpy([0.75 * th.sin(), -0.75 * th.cos(), 0.0], [0.0, 0.0, th + PI / 2.0]);
        let arm = chaindyn::scenarios::panda(if i == 0 { &scaled } else { &urdf }, base).unwrap();
        let mut d = chaindyn::Data::new(&arm);
        chaindyn::algorithms::forward_kinematics(&arm, &mut d, &Q_SYM);
        tools.push(d.tool_pose);
        arms.push(arm);
    }
    let centre = tools.iter().fold(Vector3::zeros(), |s, t| s + t.translation) / 3.0;
    let xc = SE3::new(Matrix3::identity(), centre);
    let grasps: Vec<SE3> = tools.iter().map(|t| xc.inverse() * *t).collect();
    let (r, h) = (0.15f64, 0.15f64);
    let inertia = Matrix3::from_diagonal(&Vector3::new(mass * (3.0 * r * r + h * h) / 12.0, mass * (3.0 * r * r + h * h) / 12.0, mass * r * r / 2.0));
    let object = RigidObject::new(mass, inertia, grasps).unwrap().with_contacts(vec![contacts; 3]).unwrap();
    let model = DualArmModel::from_arms(arms, object, vec![1.0 / 3.0, 1.0 / 3.0, 1.0 - 2.0 / 3.0]).unwrap();
    let mut q = Q_SYM.repeat(3);
    project_configuration(&model, &mut DualArmData::new(&model), &mut q, 1e-13, 50).unwrap();
    (model, q)
}

/// A controller lifting the cylinder by 0.15 m while turning it 20° about the vertical in 1 s,
/// squeezing it with `squeeze` N per grasp towards its centre (the reference), with `policy`.
fn lift(model: &DualArmModel, q: &[f64], squeeze: f64, policy: ForcePolicy) -> DecoupledController {
    let mut c = DecoupledController::new(model.clone(), MotionReduction::Object, q).unwrap();
    let x0 = c.data().object_pose;
    let to = SE3::new(chaindyn::spatial::axis_angle(&Vector3::z(), 20f64.to_radians()) * x0.rotation, x0.translation + Vector3::new(0.0, 0.0, 0.15));
    c.pose = PoseReference::MinimumJerk { from: x0, to, start: 0.0, duration: 1.0 };
    let mut eps = vec![0.0; 12];
    squeeze_towards_centre(model, c.data(), &[squeeze; 3], &mut eps).unwrap();
    let rt = x0.rotation.transpose();
    for j in 2..=3 {
        let b = Vec6::from_column_slice(&eps[6 * (j - 2)..6 * (j - 1)]);
        c.set_eps_ref(j, WrenchReference::Constant(vec6(&(rt * lin(&b)), &(rt * ang(&b))))).unwrap();
    }
    c.set_force_policy(policy).unwrap();
    c
}

/// A perfect model's run (no joint damping, semi-implicit Euler: the controller's torque is
/// evaluated at the state the plant's accelerations are taken at), calling `at` with the
/// simulation at every evaluated state of `steps` steps.
fn run(plant: &DualArmModel, ctrl: DecoupledController, q: &[f64], steps: usize, mut at: impl FnMut(&Simulation<DecoupledController>)) -> Record {
    let opts = SimOptions { integrator: Integrator::SemiImplicitEuler, damping: Some(vec![0.0; plant.dof()]), ..SimOptions::default() };
    let mut sim = Simulation::new(plant.clone(), ctrl, opts, q, &vec![0.0; plant.dof()]).unwrap();
    for _ in 0..steps {
        sim.record_state().unwrap();
        at(&sim);
        sim.step().unwrap();
    }
    sim.record_state().unwrap();
    at(&sim);
    sim.record().clone()
}

fn skew(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// `M_i = diag(Rᵀ, Rᵀ) L_i⁻¹` (world wrench about the centre of mass → grasp i's contact-frame
/// wrench at its tool), `R` = object orientation · grasp i's, built from the object pose alone.
fn contact_map(model: &DualArmModel, pose: &SE3, i: usize) -> Matrix6<f64> {
    let g = model.object().grasp(i);
    let ri = pose.rotation * g.translation;
    let rt = (pose.rotation * g.rotation).transpose();
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-rt * skew(&ri)));
    m
}

/// `L_i`: a wrench at tool i's origin (world) → about the centre of mass.
fn l_map(model: &DualArmModel, pose: &SE3, i: usize) -> Matrix6<f64> {
    let ri = pose.rotation * model.object().grasp(i).translation;
    let mut l = Matrix6::identity();
    l.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&ri));
    l
}

/// The contact-frame wrench of grasp i for its world wrench at the tool, `f`.
fn contact_wrench(model: &DualArmModel, pose: &SE3, i: usize, f: &Vec6) -> Vec6 {
    let rt = (pose.rotation * model.object().grasp(i).rotation).transpose();
    vec6(&(rt * lin(f)), &(rt * ang(f)))
}

/// The least squeeze `Σ_i f_z,i` over the star-basis ε (6(k − 1)) of the grasp wrenches
/// `φ_i = c_i Y + E_i ε` about the centre of mass, every grasp inside its cone with the margin:
/// an LP solved by clarabel, from the object pose, `Y` and the shares alone.
fn lp_min_squeeze(model: &DualArmModel, pose: &SE3, y: &Vec6, c: &[f64], margin: f64) -> f64 {
    let k = model.arm_count();
    let m = 6 * (k - 1);
    // E_iᵀ coef over the variables: −coef in every block for grasp 1, coef in block i − 1.
    let spread = |i: usize, coef: &Vec6| -> Vec<f64> {
        let mut row = vec![0.0; m];
        for b in 0..k - 1 {
            if i == 0 || b == i - 1 {
                for v in 0..6 {
                    row[6 * b + v] = if i == 0 { -coef[v] } else { coef[v] };
                }
            }
        }
        row
    };
    let mut a_rows: Vec<Vec<f64>> = Vec::new();
    let mut b: Vec<f64> = Vec::new();
    let mut cost = vec![0.0; m];
    let mut constant = 0.0;
    for i in 0..k {
        let mi = contact_map(model, pose, i);
        let w0 = mi * (y * c[i]);
        let mz: Vec6 = mi.row(2).transpose();
        for (x, v) in cost.iter_mut().zip(spread(i, &mz)) {
            *x += v;
        }
        constant += w0[2];
        let rows = model.object().contact(i).rows();
        for r in 0..rows.len {
            let mut a = Vec6::from_column_slice(&rows.a[r]);
            a[2] += margin * rows.cap_fz[r];
            let bb = rows.b[r] - margin * rows.cap_0[r];
            a_rows.push(spread(i, &(mi.transpose() * a)));
            b.push(bb - a.dot(&w0));
        }
    }
    let pm = CscMatrix::from(&vec![vec![0.0; m]; m]);
    let am = CscMatrix::from(&a_rows);
    let settings = DefaultSettingsBuilder::default().verbose(false).tol_gap_abs(1e-10).tol_gap_rel(1e-10).tol_feas(1e-10).build().unwrap();
    let cones = [NonnegativeConeT(b.len())];
    let mut s = DefaultSolver::new(&pm, &cost, &am, &b, &cones, settings).unwrap();
    s.solve();
    assert_eq!(s.solution.status, SolverStatus::Solved);
    constant + cost.iter().zip(&s.solution.x).map(|(a, x)| a * x).sum::<f64>()
}

#[test]
fn three_arms_friction_plan_keeps_every_grasp_margin_at_the_lp_minimum_squeeze() {
    let (model, q) = three_pandas(2.0, 1.0, patch());
    for objective in [ForceObjective::Squeeze, ForceObjective::Torque] {
        let policy = ForcePolicy::for_model(&model, InternalForcePolicy::Friction { margin: MARGIN, objective, reference_weight: 0.0 }, LoadDistribution::Schedule);
        let ctrl = lift(&model, &q, 20.0, policy);
        let (mut least, mut worst_excess, mut worst_below, mut states) = (f64::INFINITY, 0.0f64, 0.0f64, 0);
        let rec = run(&model, ctrl, &q, 1200, |sim| {
            let data = sim.plant_data();
            let pose = data.object_pose;
            let (mut y, mut squeeze) = (Vec6::zeros(), 0.0);
            for (i, f) in data.f.iter().enumerate() {
                let w = contact_wrench(&model, &pose, i, f);
                least = least.min(model.object().contact(i).margin(&w).margin);
                squeeze += w[2];
                y += l_map(&model, &pose, i) * f;
            }
            states += 1;
            if objective == ForceObjective::Squeeze && states % 50 == 1 {
                let lp = lp_min_squeeze(&model, &pose, &y, model.c(), MARGIN);
                worst_excess = worst_excess.max(squeeze - lp);
                worst_below = worst_below.max(lp - squeeze);
            }
        });
        println!("{objective:?}: {states} states, least realised margin {least:.12}, squeeze above the LP minimum by at most {worst_excess:.3e} N (below by {worst_below:.3e} N)");
        assert!(rec.force_policy.iter().all(|&s| s == PolicyStatus::Solved.code()), "{objective:?}: every state solved and verified");
        assert!(rec.saturated.iter().all(|&s| s == 0));
        assert!(least >= MARGIN - 1e-8, "{objective:?}: least realised margin {least}");
        if objective == ForceObjective::Squeeze {
            // The plan is feasible for the LP, so never below its minimum (to the solvers'
            // tolerances), and the regularisation δ‖ε − ε_ref‖² keeps it within mN of it.
            assert!(worst_below < 1e-6, "below the LP minimum by {worst_below}");
            assert!(worst_excess < 0.05, "above the LP minimum by {worst_excess} N");
        }
        // The lift happened.
        let last = rec.len() - 1;
        let err = Vec6::from_column_slice(Record::row6(&rec.pose_error, last)).norm();
        assert!(err < 1e-4, "{objective:?}: final pose error {err}");
    }
    // With a margin the friction cannot honour the program falls back, and says so.
    let policy = ForcePolicy::for_model(&model, InternalForcePolicy::Friction { margin: 0.95, objective: ForceObjective::Squeeze, reference_weight: 0.0 }, LoadDistribution::Schedule);
    let mut ctrl = lift(&model, &q, 20.0, policy);
    ctrl.torque_measured(0.0, &q, &vec![0.0; model.dof()], None).unwrap();
    let report = ctrl.last.as_ref().unwrap().force;
    assert_eq!(report.status, PolicyStatus::Fallback);
    assert!(report.violation > 0.0);
}

#[test]
fn a_plant_the_controller_does_not_model_is_reported_violated_at_three_arms() {
    // The controller believes the cylinder weighs 2 kg; the plant's weighs 3 kg: the realised
    // wrenches miss the plan, and the steps whose margins fall short are reported violated.
    let (model, q) = three_pandas(2.0, 1.0, patch());
    let (plant, _) = three_pandas(3.0, 1.0, patch());
    let policy = ForcePolicy::for_model(&model, InternalForcePolicy::Friction { margin: MARGIN, objective: ForceObjective::Squeeze, reference_weight: 0.0 }, LoadDistribution::Schedule);
    let ctrl = lift(&model, &q, 20.0, policy);
    let mut least_solved = f64::INFINITY;
    let rec = run(&plant, ctrl, &q, 300, |sim| {
        let data = sim.plant_data();
        let least = (0..3).map(|i| plant.object().contact(i).margin(&contact_wrench(&plant, &data.object_pose, i, &data.f[i])).margin).fold(f64::INFINITY, f64::min);
        if sim.controller.last.as_ref().unwrap().force.status == PolicyStatus::Solved {
            least_solved = least_solved.min(least);
        }
    });
    let violated = rec.force_policy.iter().filter(|&&s| s == PolicyStatus::Violated.code()).count();
    println!("{violated} of {} rows violated; least margin of a solved row {least_solved}", rec.len());
    assert!(violated > 0);
    assert!(least_solved >= MARGIN - MARGIN_TOLERANCE, "a solved row at margin {least_solved}");
}

#[test]
fn capacity_keeps_a_weak_arm_within_its_limits_at_three_arms() {
    let (plant, q) = three_pandas(6.0, 0.3, GraspContact::Rigid);
    let limits: Vec<f64> = plant.arms().iter().flat_map(|a| a.joints().iter().map(|j| j.effort_limit)).collect();
    assert!((limits[0] - 0.3 * 87.0).abs() < 1e-12 && limits[7] == 87.0);
    let clipped = |rec: &Record| rec.saturated.iter().map(|&s| s as u64).sum::<u64>();
    let fixed = run(&plant, lift(&plant, &q, 20.0, ForcePolicy::default()), &q, 1500, |_| {});
    println!("equal shares: {} clipped joint-steps", clipped(&fixed));
    assert!(clipped(&fixed) > 0, "equal shares do not saturate the weak arm");
    for load in [LoadDistribution::Capacity, LoadDistribution::Optimal] {
        let mut worst = 0.0f64;
        let mut share_range = (f64::INFINITY, f64::NEG_INFINITY);
        let rec = run(&plant, lift(&plant, &q, 20.0, ForcePolicy { load, ..ForcePolicy::default() }), &q, 1500, |sim| {
            let (c, _) = sim.controller.force_plan().unwrap();
            assert!(c.iter().all(|&x| x >= -1e-12) && (c.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{load:?}: shares {c:?}");
            share_range = (share_range.0.min(c[0]), share_range.1.max(c[0]));
        });
        // The applied torques (the command: nothing clipped, no joint damping) within the limits.
        for row in 0..rec.len() {
            for (j, lim) in limits.iter().enumerate() {
                worst = worst.max(rec.tau[row * limits.len() + j].abs() / lim);
            }
        }
        let err = Vec6::from_column_slice(Record::row6(&rec.pose_error, rec.len() - 1)).norm();
        println!("{load:?}: {} clipped, largest |τ|/τ_max {worst:.6}, weak arm's share in [{:.4}, {:.4}], final pose error {err:.2e}", clipped(&rec), share_range.0, share_range.1);
        assert_eq!(clipped(&rec), 0, "{load:?} clips");
        assert!(worst <= 1.0 + 1e-9, "{load:?}: |τ|/τ_max {worst}");
        assert!(share_range.1 < 1.0 / 3.0, "{load:?}: the weak arm takes less than a third");
        assert!(err < 1e-4, "{load:?}: final pose error {err}");
        if load == LoadDistribution::Optimal {
            assert!(rec.force_policy.iter().all(|&s| s == PolicyStatus::Solved.code()));
        }
    }
}

/// The program's objective at the controller's last plan (k ≥ 3, the integral zero):
/// `Σ_i f_z,i` or `½ Σ_j (τ_j / τ_max,j)²`, plus `½ (w + δ) ‖ε_d − ε_ref‖²` and, with shares
/// other than the model's, `½ δ (1 + ‖Y‖²) Σ_j (c_j − c^s_j)²`; recomputed from the plan, the
/// commanded torque and the grasp maps.
fn objective_value(ctrl: &mut DecoupledController, objective: ForceObjective, eps_ref: &[f64], tau: &[f64]) -> f64 {
    let model = ctrl.model().clone();
    let report = ctrl.last.as_ref().unwrap().force;
    let (c, eps) = ctrl.force_plan().map(|(c, e)| (c.to_vec(), e.to_vec())).unwrap_or((model.c().to_vec(), eps_ref.to_vec()));
    let pose = ctrl.data().object_pose;
    let y = report.y;
    let (value, delta) = match objective {
        ForceObjective::Squeeze => {
            let mut s = 0.0;
            for i in 0..model.arm_count() {
                let mut e = Vec6::zeros();
                if i == 0 {
                    for b in eps.chunks_exact(6) {
                        e -= Vec6::from_column_slice(b);
                    }
                } else {
                    e = Vec6::from_column_slice(&eps[6 * (i - 1)..6 * i]);
                }
                s += (contact_map(&model, &pose, i) * (y * c[i] + e))[2];
            }
            (s, SQUEEZE_REGULARISATION)
        }
        ForceObjective::Torque => {
            let lims = model.arms().iter().flat_map(|a| a.joints().iter().map(|j| j.effort_limit));
            (0.5 * tau.iter().zip(lims).map(|(t, l)| (t / l).powi(2)).sum::<f64>(), TORQUE_REGULARISATION)
        }
    };
    let de: f64 = eps.iter().zip(eps_ref).map(|(a, b)| (a - b).powi(2)).sum();
    let dc: f64 = c[1..].iter().zip(&model.c()[1..]).map(|(a, b)| (a - b).powi(2)).sum();
    value + 0.5 * delta * de + 0.5 * delta * (1.0 + y.norm_squared()) * dc
}

#[test]
fn optimal_shares_lie_on_the_simplex_and_do_no_worse_than_the_fixed_shares() {
    let mut r = rng(71);
    for (weak, contacts, internal_of, objective) in [
        (1.0, patch(), Some(()), ForceObjective::Squeeze),
        (0.5, GraspContact::Rigid, None, ForceObjective::Torque),
    ] {
        let (model, q0) = three_pandas(4.0, weak, contacts);
        let internal = match internal_of {
            Some(()) => InternalForcePolicy::Friction { margin: MARGIN, objective, reference_weight: 0.0 },
            None => InternalForcePolicy::Fixed,
        };
        let mut data = DualArmData::new(&model);
        let (mut gain, mut moved, mut solved) = (f64::INFINITY, 0.0f64, 0);
        for s in 0..8 {
            // A state near the grasp, with a velocity, in the middle of the lift.
            let mut q = q0.clone();
            q.iter_mut().for_each(|x| *x += r.random_range(-0.03..0.03));
            project_configuration(&model, &mut data, &mut q, 1e-13, 100).unwrap();
            let mut qd = random_vec(&mut r, model.dof(), 0.1);
            project_velocity(&model, &mut data, &q, &mut qd).unwrap();
            let t = 0.1 * s as f64;
            let value = |load| {
                let mut c = lift(&model, &q0, 20.0, ForcePolicy::for_model(&model, internal, load));
                let tau = c.torque_measured(t, &q, &qd, None).unwrap().as_slice().to_vec();
                let report = c.last.as_ref().unwrap().force;
                let eps_ref = c.eps_desired().to_vec();
                (objective_value(&mut c, objective, &eps_ref, &tau), report, c.force_plan().map(|(c, _)| c.to_vec()))
            };
            let (fixed, fixed_report, _) = value(LoadDistribution::Schedule);
            let (best, report, shares) = value(LoadDistribution::Optimal);
            let c = shares.unwrap();
            assert!(c.iter().all(|&x| x >= -1e-10) && (c.iter().sum::<f64>() - 1.0).abs() < 1e-12, "shares {c:?}");
            // A state where even the best shares cannot keep the weak arm's torque rows (the
            // program falls back) says nothing of the objective; the others are compared.
            if report.status != PolicyStatus::Solved || fixed_report.status == PolicyStatus::Fallback {
                continue;
            }
            solved += 1;
            assert!(c.iter().all(|&x| x >= -1e-10), "shares {c:?}");
            assert!((c.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert_eq!(report.c1, c[0]);
            assert!(best <= fixed + 1e-9 * (1.0 + fixed.abs()), "{objective:?} state {s}: optimal {best} > fixed {fixed}");
            gain = gain.min(fixed - best);
            moved = moved.max(c.iter().zip(model.c()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
        }
        println!("{objective:?}: {solved} of 8 states solved; optimal below the fixed shares' objective by at least {gain:.3e}; shares moved by up to {moved:.4}");
        assert!(solved >= 4, "{objective:?}: only {solved} of 8 states solved");
        assert!(moved > 1e-3, "{objective:?}: the shares moved");
    }
}

#[test]
fn the_three_arm_policies_allocate_nothing_and_resolve_to_the_same_plan() {
    let (model, q) = three_pandas(2.0, 1.0, patch());
    let qd = vec![0.0; model.dof()];
    let f = vec![Vec6::zeros(); 3];
    for (internal, load) in [
        (InternalForcePolicy::Friction { margin: MARGIN, objective: ForceObjective::Squeeze, reference_weight: 0.0 }, LoadDistribution::Schedule),
        (InternalForcePolicy::Friction { margin: MARGIN, objective: ForceObjective::Torque, reference_weight: 1e-3 }, LoadDistribution::Optimal),
        (InternalForcePolicy::Fixed, LoadDistribution::Capacity),
        (InternalForcePolicy::Fixed, LoadDistribution::Optimal),
    ] {
        let mut ctrl = lift(&model, &q, 20.0, ForcePolicy::for_model(&model, internal, load));
        assert!(ctrl.resolve_force_policy().is_none());
        ctrl.torque_measured(0.0, &q, &qd, Some(&f)).unwrap();
        let count = allocations(|| {
            for s in 1..5 {
                ctrl.torque_measured(0.001 * s as f64, &q, &qd, Some(&f)).unwrap();
            }
        });
        assert_eq!(count, 0, "{internal:?} {load:?}");
        let first = ctrl.last.as_ref().unwrap().force;
        let plan = ctrl.force_plan().map(|(c, e)| (c.to_vec(), e.to_vec())).unwrap();
        let again = ctrl.resolve_force_policy().unwrap();
        assert_eq!((again.status, again.c1), (first.status, first.c1));
        assert_close("ε_d", again.eps.as_slice(), first.eps.as_slice(), 1e-9);
        let (c, e) = ctrl.force_plan().unwrap();
        assert_close("shares", c, &plan.0, 1e-12);
        assert_close("ε", e, &plan.1, 1e-9);
        // The commanded ε_d in the model's shares: ε_e,j = ε_d,j + (c_j − c^s_j) Y.
        let y = first.y;
        let commanded = ctrl.force_plan_eps_commanded().unwrap();
        for j in 1..3 {
            for v in 0..6 {
                let want = plan.1[6 * (j - 1) + v] + (plan.0[j] - model.c()[j]) * y[v];
                assert!((commanded[6 * (j - 1) + v] - want).abs() <= 1e-9 * (1.0 + want.abs()));
            }
        }
    }
}

#[test]
fn squeezes_towards_the_centre_and_along_pairs_are_internal_wrenches() {
    // Three grasps at 120°: equal squeezes balance.
    let (model, q) = three_pandas(2.0, 1.0, patch());
    let mut data = DualArmData::new(&model);
    kinematic_terms(&model, &mut data, &q, &vec![0.0; model.dof()]);
    let mut eps = vec![0.0; 12];
    squeeze_towards_centre(&model, &data, &[15.0; 3], &mut eps).unwrap();
    let mut w = vec![Vec6::zeros(); 3];
    internal_grasp_wrenches(&model, &data, &eps, &mut w);
    let mut net = Vec6::zeros();
    for i in 0..3 {
        let inward = -data.r[i].normalize() * 15.0;
        assert_close("squeeze", w[i].as_slice(), vec6(&inward, &Vector3::zeros()).as_slice(), 1e-12);
        net += data.l[i] * w[i];
    }
    assert!(net.norm() < 1e-12, "net wrench {net:?}");
    // Unequal ones do not, and say by how much.
    let e = squeeze_towards_centre(&model, &data, &[15.0, 15.0, 10.0], &mut eps).unwrap_err();
    let SqueezeError::Unbalanced { residual, total } = e else { panic!("{e:?}") };
    assert!((residual - 5.0).abs() < 1e-9 && (total - 40.0).abs() < 1e-12);
    assert!(e.to_string().starts_with("the squeezes towards the centre do not balance"));

    // Random chains of three and four arms: pair tensions come back through `pair_tensions`,
    // and the grasp wrenches they give balance on the object.
    let mut r = rng(72);
    for k in [3usize, 4] {
        let (model, q) = random_chain(k, 80 + k as u64);
        let mut data = DualArmData::new(&model);
        kinematic_terms(&model, &mut data, &q, &vec![0.0; model.dof()]);
        let pairs: Vec<PairTension> = (0..k).flat_map(|i| (i + 1..k).map(move |j| (i, j))).map(|(i, j)| PairTension { i, j, tension: r.random_range(-30.0..30.0) }).collect();
        let mut eps = vec![0.0; 6 * (k - 1)];
        eps_from_pair_tensions(&model, &data, &pairs, &mut eps).unwrap();
        let mut w = vec![Vec6::zeros(); k];
        internal_grasp_wrenches(&model, &data, &eps, &mut w);
        let mut net = Vec6::zeros();
        for i in 0..k {
            net += data.l[i] * w[i];
            // Each grasp's force is the sum of its pairs' pulls; no moment at the tool.
            let mut want = Vector3::zeros();
            for p in &pairs {
                let u = (data.r[p.j] - data.r[p.i]).normalize();
                if p.i == i {
                    want -= u * p.tension;
                } else if p.j == i {
                    want += u * p.tension;
                }
            }
            assert_close("pair force", lin(&w[i]).as_slice(), want.as_slice(), 1e-11);
            assert!(ang(&w[i]).norm() < 1e-11);
        }
        assert!(net.norm() < 1e-10, "k = {k}: net wrench {:.3e}", net.norm());
        let (back, residual) = pair_tensions(&model, &data, &w);
        assert!(residual < 1e-10, "k = {k}: residual {residual}");
        for (a, b) in back.iter().zip(&pairs) {
            assert_eq!((a.i, a.j), (b.i, b.j));
            assert!((a.tension - b.tension).abs() < 1e-9, "k = {k}: tension {} back as {}", b.tension, a.tension);
        }
    }
    // Bad pairs are typed errors.
    assert_eq!(eps_from_pair_tensions(&model, &data, &[PairTension { i: 0, j: 3, tension: 1.0 }], &mut eps).unwrap_err(), SqueezeError::Pair { i: 0, j: 3, grasps: 3 });
    assert_eq!(eps_from_pair_tensions(&model, &data, &[PairTension { i: 1, j: 1, tension: 1.0 }], &mut eps).unwrap_err(), SqueezeError::Pair { i: 1, j: 1, grasps: 3 });
}

/// k Pandas on random bases at random configurations, the object frame at the tools' centroid
/// and each grasp where its tool is: closed at the returned `q` by construction.
fn random_chain(k: usize, seed: u64) -> (DualArmModel, Vec<f64>) {
    let mut r = rng(seed);
    let mut arms = Vec::new();
    let mut q = Vec::new();
    let mut tools = Vec::new();
    for _ in 0..k {
        let base = SE3::from_xyz_rpy([r.random_range(-0.6..0.6), r.random_range(-0.6..0.6), r.random_range(-0.3..0.3)], [0.0, 0.0, r.random_range(-3.0..3.0)]);
        let arm = panda(base);
        let qi: Vec<f64> = arm.joints().iter().map(|j| r.random_range(j.lower.max(-2.0)..j.upper.min(2.0))).collect();
        let mut d = chaindyn::Data::new(&arm);
        chaindyn::algorithms::forward_kinematics(&arm, &mut d, &qi);
        tools.push(d.tool_pose);
        q.extend_from_slice(&qi);
        arms.push(arm);
    }
    let centre = tools.iter().fold(Vector3::zeros(), |s, t| s + t.translation) / k as f64;
    let xc = SE3::new(Matrix3::identity(), centre + Vector3::new(0.01, -0.02, 0.03));
    let grasps: Vec<SE3> = tools.iter().map(|t| xc.inverse() * *t).collect();
    let object = RigidObject::new(1.0, Matrix3::from_diagonal(&Vector3::new(0.02, 0.03, 0.04)), grasps).unwrap();
    (DualArmModel::from_arms(arms, object, vec![1.0 / k as f64; k]).unwrap(), q)
}
