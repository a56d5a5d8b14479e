//! Identities of rigid-body dynamics on random chains and random states (seeded): each
//! algorithm is checked against another algorithm or a finite difference, never against itself.

use crate::common;
use chaindyn::algorithms::*;
use chaindyn::{ArmOptions, Data, Model};
use common::*;
use rand::Rng;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

const TRIALS: usize = 40;

fn models() -> Vec<(Model, RandomChain)> {
    let mut r = rng(7);
    (0..TRIALS).map(|t| random_model(&mut r, 2 + t % 8)).collect()
}

#[test]
fn mass_matrix_from_rnea_columns() {
    let mut r = rng(11);
    for (model, _) in models() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let q = random_vec(&mut r, n, 3.0);
        let zero = vec![0.0; n];
        let g = rnea(&model, &mut d, &q, &zero, &zero).clone();
        let mut cols = DMatrix::zeros(n, n);
        for k in 0..n {
            let mut e = zero.clone();
            e[k] = 1.0;
            cols.set_column(k, &(rnea(&model, &mut d, &q, &zero, &e) - &g));
        }
        let m = crba(&model, &mut d, &q).clone();
        assert_close("D vs RNEA columns", m.as_slice(), cols.as_slice(), 1e-12);
        assert_eq!(m, m.transpose(), "D is exactly symmetric");
        assert_close("gravity torques", gravity_torques(&model, &mut d, &q).as_slice(), g.as_slice(), 1e-13);
    }
}

#[test]
fn kinetic_energy_is_the_quadratic_form() {
    let mut r = rng(12);
    for (model, _) in models() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let (q, qd) = (random_vec(&mut r, n, 3.0), random_vec(&mut r, n, 2.0));
        let m = crba(&model, &mut d, &q).clone();
        let qd_v = DVector::from_column_slice(&qd);
        let quad = 0.5 * qd_v.dot(&(&m * &qd_v));
        let ke = kinetic_energy(&model, &mut d, &q, &qd);
        assert!((ke - quad).abs() <= 1e-12 * quad.abs().max(1.0), "KE {ke} vs ½q̇ᵀDq̇ {quad}");
    }
}

/// Central difference of `D` along the direction `dir`.
fn mass_derivative(model: &Model, d: &mut Data, q: &[f64], dir: &[f64], h: f64) -> DMatrix<f64> {
    let qp: Vec<f64> = q.iter().zip(dir).map(|(a, b)| a + h * b).collect();
    let qm: Vec<f64> = q.iter().zip(dir).map(|(a, b)| a - h * b).collect();
    let mp = crba(model, d, &qp).clone();
    let mm = crba(model, d, &qm).clone();
    (mp - mm) / (2.0 * h)
}

#[test]
fn coriolis_matches_christoffel_symbols_and_d_dot_minus_2c_is_skew() {
    // C_ij = Σ_k ½ (∂D_ij/∂q_k + ∂D_ik/∂q_j − ∂D_jk/∂q_i) q̇_k from finite differences of CRBA;
    // then C q̇ must equal RNEA's Coriolis/centrifugal vector C(q, q̇) − g(q), and Ḋ − 2C is skew.
    let mut r = rng(13);
    let h = 1e-5;
    for (model, _) in models().into_iter().take(15) {
        let n = model.dof();
        let mut d = Data::new(&model);
        let (q, qd) = (random_vec(&mut r, n, 3.0), random_vec(&mut r, n, 2.0));
        let dd: Vec<DMatrix<f64>> = (0..n)
            .map(|k| {
                let mut e = vec![0.0; n];
                e[k] = 1.0;
                mass_derivative(&model, &mut d, &q, &e, h)
            })
            .collect();
        let mut c = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                c[(i, j)] = (0..n).map(|k| 0.5 * (dd[k][(i, j)] + dd[j][(i, k)] - dd[i][(j, k)]) * qd[k]).sum();
            }
        }
        let nle = nonlinear_effects(&model, &mut d, &q, &qd).clone();
        let g = gravity_torques(&model, &mut d, &q).clone();
        let cqd = &c * DVector::from_column_slice(&qd);
        assert_close("C q̇ vs RNEA", cqd.as_slice(), (nle - g).as_slice(), 1e-7);
        let ddot = mass_derivative(&model, &mut d, &q, &qd, h);
        let s = &ddot - 2.0 * &c;
        assert_close("Ḋ − 2C skew", s.as_slice(), (-s.transpose()).as_slice(), 1e-7);
    }
}

#[test]
fn forward_dynamics_inverts_inverse_dynamics() {
    let mut r = rng(14);
    for (model, _) in models() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let (q, qd, qdd) = (random_vec(&mut r, n, 3.0), random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 5.0));
        let tau = rnea(&model, &mut d, &q, &qd, &qdd).clone();
        let back = forward_dynamics(&model, &mut d, &q, &qd, tau.as_slice()).unwrap().clone();
        assert_close("FD∘ID", back.as_slice(), &qdd, 1e-9);
    }
}

/// Rotation vector of a small rotation: vee((R − Rᵀ)/2), exact to O(θ³) (acos-based logs lose
/// half the digits at small angles).
fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) * 0.5
}

#[test]
fn jacobian_matches_finite_difference_of_the_tool_pose() {
    let mut r = rng(15);
    let h = 1e-6;
    for (model, _) in models() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let (q, qd) = (random_vec(&mut r, n, 3.0), random_vec(&mut r, n, 1.0));
        let j = tool_jacobian(&model, &mut d, &q).clone();
        let x0 = d.tool_pose;
        let at = |d: &mut Data, s: f64| {
            let qs: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + s * b).collect();
            forward_kinematics(&model, d, &qs);
            d.tool_pose
        };
        let (xp, xm) = (at(&mut d, h), at(&mut d, -h));
        let pdot = (xp.translation - xm.translation) / (2.0 * h);
        let w = (log_so3(&(xp.rotation * x0.rotation.transpose())) - log_so3(&(xm.rotation * x0.rotation.transpose()))) / (2.0 * h);
        let jv = &j * DVector::from_column_slice(&qd);
        let fd: Vec<f64> = pdot.iter().chain(w.iter()).copied().collect();
        assert_close("J q̇ vs d/dt pose", jv.as_slice(), &fd, 1e-7);
    }
}

#[test]
fn jdot_qdot_matches_finite_difference_of_the_jacobian() {
    let mut r = rng(16);
    let h = 1e-6;
    for (model, _) in models() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let (q, qd) = (random_vec(&mut r, n, 3.0), random_vec(&mut r, n, 2.0));
        let jac_at = |d: &mut Data, s: f64| {
            let qs: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + s * b).collect();
            tool_jacobian(&model, d, &qs).clone()
        };
        let jdot = (jac_at(&mut d, h) - jac_at(&mut d, -h)) / (2.0 * h);
        let fd = &jdot * DVector::from_column_slice(&qd);
        let classical = jdot_qdot(&model, &mut d, &q, &qd);
        assert_close("J̇q̇ classical", classical.as_slice(), fd.as_slice(), 1e-7);
        // The spatial bias differs by ω × ṗ in its linear part (docs/theory.md §6).
        let j = tool_jacobian(&model, &mut d, &q).clone();
        let v = &j * DVector::from_column_slice(&qd);
        let (pd, w) = (Vector3::new(v[0], v[1], v[2]), Vector3::new(v[3], v[4], v[5]));
        let spatial = jdot_qdot_spatial(&model, &mut d, &q, &qd);
        let mut expect = classical;
        let c = w.cross(&pd);
        for k in 0..3 {
            expect[k] -= c[k];
        }
        assert_close("J̇q̇ spatial", spatial.as_slice(), expect.as_slice(), 1e-13);
    }
}

#[test]
fn power_balance_de_dt_equals_qdot_tau() {
    // Along the motion driven by τ: d/dt (T + V) = q̇ᵀ τ.
    let mut r = rng(17);
    let h = 1e-6;
    for (model, _) in models() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let (q, qd, tau) = (random_vec(&mut r, n, 3.0), random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 5.0));
        let qdd = forward_dynamics(&model, &mut d, &q, &qd, &tau).unwrap().clone();
        let energy = |d: &mut Data, s: f64| {
            let qs: Vec<f64> = (0..n).map(|i| q[i] + s * qd[i] + 0.5 * s * s * qdd[i]).collect();
            let qds: Vec<f64> = (0..n).map(|i| qd[i] + s * qdd[i]).collect();
            kinetic_energy(&model, d, &qs, &qds) + potential_energy(&model, d, &qs)
        };
        let de = (energy(&mut d, h) - energy(&mut d, -h)) / (2.0 * h);
        let power: f64 = qd.iter().zip(&tau).map(|(a, b)| a * b).sum();
        assert!((de - power).abs() <= 1e-6 * power.abs().max(1.0), "dE/dt {de} vs q̇ᵀτ {power}");
    }
}

#[test]
fn gravity_torques_are_the_potential_gradient() {
    let mut r = rng(18);
    let h = 1e-6;
    for (model, _) in models() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let q = random_vec(&mut r, n, 3.0);
        let g = gravity_torques(&model, &mut d, &q).clone();
        let grad: Vec<f64> = (0..n)
            .map(|k| {
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[k] += h;
                qm[k] -= h;
                (potential_energy(&model, &mut d, &qp) - potential_energy(&model, &mut d, &qm)) / (2.0 * h)
            })
            .collect();
        assert_close("g = ∂V/∂q", g.as_slice(), &grad, 1e-7);
    }
}

#[test]
fn op_space_predicts_the_tool_acceleration() {
    // τ = Jᵀ f (docs/theory.md §6 eq. (1)) ⇒ the tool's spatial acceleration at P is Φ f + b, where b
    // carries −J D⁻¹ C; and Φ = J D⁻¹ Jᵀ densely.
    let mut r = rng(19);
    for (model, _) in models() {
        let n = model.dof();
        let mut d = Data::new(&model);
        let (q, qd) = (random_vec(&mut r, n, 3.0), random_vec(&mut r, n, 2.0));
        let f = nalgebra::Vector6::from_column_slice(&random_vec(&mut r, 6, 10.0));
        let (phi, b) = op_space(&model, &mut d, &q, &qd).unwrap();
        let (phi, b) = (*phi, *b);
        let j = tool_jacobian(&model, &mut d, &q).clone();
        let m = crba(&model, &mut d, &q).clone();
        let dense = &j * m.clone().try_inverse().unwrap() * j.transpose();
        assert_close("Φ vs J D⁻¹ Jᵀ", phi.as_slice(), dense.as_slice(), 1e-9);
        assert_eq!(phi, phi.transpose());
        let tau = j.transpose() * f;
        let qdd = forward_dynamics(&model, &mut d, &q, &qd, tau.as_slice()).unwrap().clone();
        let a = &j * &qdd + jdot_qdot_spatial(&model, &mut d, &q, &qd);
        assert_close("a = Φ f + b", a.as_slice(), (phi * f + b).as_slice(), 1e-9);
    }
}

#[test]
fn locking_a_joint_restricts_the_dynamics() {
    // An arm with joint k locked at v behaves as the full arm at q_k = v with q̇_k = q̈_k = 0.
    let mut r = rng(20);
    let mut rr = rng(21);
    for t in 0..20 {
        let chain = random_chain(&mut rr, 3 + t % 5);
        let branch = rr.random_range(-1.0..1.0);
        let base = ArmOptions::new(chain.tip.clone()).lock(chain.branch_joint.clone(), branch);
        let full = Model::from_urdf_str(&chain.urdf, &base).unwrap();
        let k = t % full.dof();
        let v: f64 = rr.random_range(-2.0..2.0);
        let locked = Model::from_urdf_str(&chain.urdf, &base.clone().lock(chain.joints[k].clone(), v)).unwrap();
        let n = full.dof();
        assert_eq!(locked.dof(), n - 1);
        let (mut df, mut dl) = (Data::new(&full), Data::new(&locked));
        let (ql, qdl, qddl) = (random_vec(&mut r, n - 1, 3.0), random_vec(&mut r, n - 1, 2.0), random_vec(&mut r, n - 1, 3.0));
        let widen = |x: &[f64], at: f64| -> Vec<f64> {
            let mut w = x.to_vec();
            w.insert(k, at);
            w
        };
        let (q, qd, qdd) = (widen(&ql, v), widen(&qdl, 0.0), widen(&qddl, 0.0));
        let tf = rnea(&full, &mut df, &q, &qd, &qdd).clone();
        let tl = rnea(&locked, &mut dl, &ql, &qdl, &qddl).clone();
        let tf_r: Vec<f64> = (0..n).filter(|&i| i != k).map(|i| tf[i]).collect();
        assert_close("RNEA locked vs restricted", tl.as_slice(), &tf_r, 1e-12);
        let mf = crba(&full, &mut df, &q).clone().remove_row(k).remove_column(k);
        let ml = crba(&locked, &mut dl, &ql).clone();
        assert_close("CRBA locked vs restricted", ml.as_slice(), mf.as_slice(), 1e-12);
        forward_kinematics(&full, &mut df, &q);
        forward_kinematics(&locked, &mut dl, &ql);
        assert_close("tool pose", dl.tool_pose.to_homogeneous().as_slice(), df.tool_pose.to_homogeneous().as_slice(), 1e-13);
        // Every link frame lands in the same place.
        frame_placements(&full, &mut df);
        frame_placements(&locked, &mut dl);
        for (fi, frame) in full.frames().iter().enumerate() {
            let li = locked.frame_index(&frame.name).expect("same frames");
            assert_close(&frame.name, dl.frame_poses[li].to_homogeneous().as_slice(), df.frame_poses[fi].to_homogeneous().as_slice(), 1e-13);
        }
    }
}

#[test]
fn tool_pose_is_the_tip_frame_times_the_tool_offset() {
    let mut r = rng(22);
    for (model, chain) in models() {
        let n = model.dof();
        let mut d = Data::new(&model);
        forward_kinematics(&model, &mut d, &random_vec(&mut r, n, 3.0));
        frame_placements(&model, &mut d);
        let tip = model.frame_index(&chain.tip).unwrap();
        let expect = d.frame_poses[tip] * *model.tool_pose();
        assert_close("tool pose", d.tool_pose.to_homogeneous().as_slice(), expect.to_homogeneous().as_slice(), 1e-14);
        let base = model.frame_index("base").unwrap();
        assert_eq!(d.frame_poses[base], *model.base_pose());
    }
}

#[test]
fn a_fixed_joint_and_a_joint_locked_at_zero_are_the_same_arm() {
    let mut r = rng(23);
    for _ in 0..10 {
        let chain = random_chain(&mut r, 4);
        let opts = ArmOptions::new(chain.tip.clone()).lock(chain.branch_joint.clone(), 0.0);
        let locked = Model::from_urdf_str(&chain.urdf, &opts.clone().lock("joint1", 0.0)).unwrap();
        let marker = "<joint name=\"joint1\" type=\"";
        let at = chain.urdf.find(marker).unwrap() + marker.len();
        let end = at + chain.urdf[at..].find('"').unwrap();
        let fixed_urdf = format!("{}fixed{}", &chain.urdf[..at], &chain.urdf[end..]);
        let fixed = Model::from_urdf_str(&fixed_urdf, &opts).unwrap();
        let n = fixed.dof();
        let (mut a, mut b) = (Data::new(&locked), Data::new(&fixed));
        let (q, qd, qdd) = (random_vec(&mut r, n, 3.0), random_vec(&mut r, n, 2.0), random_vec(&mut r, n, 3.0));
        assert_close("rnea", rnea(&locked, &mut a, &q, &qd, &qdd).as_slice(), rnea(&fixed, &mut b, &q, &qd, &qdd).as_slice(), 1e-13);
        assert_close("crba", crba(&locked, &mut a, &q).as_slice(), crba(&fixed, &mut b, &q).as_slice(), 1e-13);
    }
}
