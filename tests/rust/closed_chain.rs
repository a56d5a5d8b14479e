//! The two-arm closed chain (docs/theory.md §2–§4): identities on consistent random states, a dense
//! KKT reference, each arm's and the object's own equations of motion, finite differences.

use crate::common;
use chaindyn::algorithms::tool_jacobian;
use chaindyn::closed_chain::*;
use chaindyn::spatial::{ang, lin, vec6};
use chaindyn::ClosedChainError;
use common::*;
use nalgebra::{DMatrix, DVector};

const STATES: usize = 10;

fn pairs() -> Vec<(&'static str, DualArmModel, Vec<f64>)> {
    ["panda", "ur5"].iter().map(|k| {
        let (m, q) = dual(k, 0.4);
        (*k, m, q)
    }).collect()
}

fn states(model: &DualArmModel, q0: &[f64], seed: u64) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let mut r = rng(seed);
    let mut data = DualArmData::new(model);
    (0..STATES)
        .map(|_| {
            let (q, qd) = closed_state(model, &mut data, q0, &mut r);
            let tau = random_vec(&mut r, model.dof(), 20.0);
            (q, qd, tau)
        })
        .collect()
}

fn dv(x: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(x)
}

#[test]
fn projection_closes_the_chain_and_the_velocity_satisfies_the_constraint() {
    for (kind, model, q0) in pairs() {
        let mut data = DualArmData::new(&model);
        for (q, qd, _) in states(&model, &q0, 1) {
            let e = closure_error(&model, &mut data, &q);
            assert!(e.norm() < 1e-12, "{kind}: closure error {e}");
            terms(&model, &mut data, &q, &qd);
            let aq = &data.a_star * dv(&qd);
            assert!(aq.norm() < 1e-12, "{kind}: A* q̇ = {aq}");
            // Both arms see the same object twist.
            let v1 = &data.j_prime[0] * dv(&qd[model.range(0)]);
            let v2 = &data.j_prime[1] * dv(&qd[model.range(1)]);
            assert_close("object twist", v1.as_slice(), v2.as_slice(), 1e-12);
        }
    }
}

#[test]
fn d_star_is_symmetric_positive_definite_and_eq4_is_not_symmetric() {
    for (kind, model, q0) in pairs() {
        let mut data = DualArmData::new(&model);
        for (q, qd, _) in states(&model, &q0, 2) {
            terms(&model, &mut data, &q, &qd);
            let d = data.d_star.clone();
            assert_close("D* symmetric", d.as_slice(), d.transpose().as_slice(), 1e-14);
            assert!(d.clone().cholesky().is_some(), "{kind}: D* not positive definite");
            assert_close("eq. (8) with d = c", inertia_matrix_general(&model, &mut data, model.c()).as_slice(), d.as_slice(), 1e-15);
            let dp = inertia_matrix_general(&model, &mut data, [1.0, 0.0]);
            let asym = (&dp - dp.transpose()).abs().max();
            assert!(asym > 1e-3 * dp.abs().max(), "{kind}: eq. (4) should be asymmetric, got {asym}");
        }
    }
}

#[test]
fn forward_dynamics_solves_the_dense_kkt_system() {
    for (kind, model, q0) in pairs() {
        let n = model.dof();
        let mut data = DualArmData::new(&model);
        for (q, qd, tau) in states(&model, &q0, 3) {
            terms(&model, &mut data, &q, &qd);
            let mut k = DMatrix::zeros(n + 6, n + 6);
            k.view_mut((0, 0), (n, n)).copy_from(&data.d_star);
            k.view_mut((0, n), (n, 6)).copy_from(&data.a_star.transpose());
            k.view_mut((n, 0), (6, n)).copy_from(&data.a_star);
            let mut rhs = DVector::zeros(n + 6);
            rhs.rows_mut(0, n).copy_from(&(dv(&tau) - &data.c - &data.h_a - &data.h_b_qd));
            rhs.rows_mut(n, 6).copy_from(&(-&data.a_star_dot_qd));
            let x = k.lu().solve(&rhs).unwrap();
            forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap();
            assert_close(&format!("{kind} q̈"), data.qdd.as_slice(), x.rows(0, n).as_slice(), 1e-9);
            assert_close(&format!("{kind} ε"), data.eps.as_slice(), x.rows(n, 6).as_slice(), 1e-9);
            let acc = &data.a_star * &data.qdd + &data.a_star_dot_qd;
            assert!(acc.norm() < 1e-9 * data.qdd.norm().max(1.0), "{kind}: A* q̈ + Ȧ* q̇ = {acc}");
        }
    }
}

#[test]
fn each_arm_and_the_object_obey_their_own_equations_of_motion() {
    // τ_i = D_i q̈_i + C_i + J_iᵀ f_i for each arm, and L₁f₁ + L₂f₂ = Y = Λ v̇_c + h_c.
    for (kind, model, q0) in pairs() {
        let mut data = DualArmData::new(&model);
        for (q, qd, tau) in states(&model, &q0, 4) {
            forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap();
            for i in 0..2 {
                let r = model.range(i);
                let ad = &data.arms[i];
                let lhs = &ad.mass * data.qdd.rows(r.start, r.len()) + &ad.nle + ad.jacobian.transpose() * data.f[i];
                assert_close(&format!("{kind} arm {i}"), lhs.as_slice(), &tau[r], 1e-9);
            }
            let sum = data.l[0] * data.f[0] + data.l[1] * data.f[1];
            assert_close("L₁f₁ + L₂f₂ = Y", sum.as_slice(), data.y.as_slice(), 1e-9);
            let r2 = model.range(1);
            let a2 = &data.j_prime[1] * data.qdd.rows(r2.start, r2.len()) + data.beta[1];
            let y2 = data.lambda * a2 + data.h_c;
            assert_close("Y through arm 2", y2.as_slice(), data.y.as_slice(), 1e-9);
        }
    }
}

#[test]
fn the_load_distribution_changes_epsilon_only() {
    for (kind, mut model, q0) in pairs() {
        let mut data = DualArmData::new(&model);
        for (q, qd, tau) in states(&model, &q0, 5) {
            let mut reference: Option<(DVector<f64>, [chaindyn::Vec6; 2])> = None;
            let mut eps_seen = Vec::new();
            for c1 in [0.0, 0.3, 0.5, 1.0] {
                model.set_c1(c1).unwrap();
                forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap();
                let c2 = 1.0 - c1;
                let expect = data.l[1] * data.f[1] - data.y * c2;
                assert_close("ε = L₂f₂ − c₂Y", data.eps.as_slice(), expect.as_slice(), 1e-9);
                eps_seen.push(data.eps.clone());
                match &reference {
                    None => reference = Some((data.qdd.clone(), [data.f[0], data.f[1]])),
                    Some((qdd, f)) => {
                        assert_close(&format!("{kind} q̈ at c1 = {c1}"), data.qdd.as_slice(), qdd.as_slice(), 1e-9);
                        for i in 0..2 {
                            assert_close(&format!("{kind} f{} at c1 = {c1}", i + 1), data.f[i].as_slice(), f[i].as_slice(), 1e-9);
                        }
                    }
                }
            }
            assert!((&eps_seen[0] - &eps_seen[3]).norm() > 1e-3, "ε must depend on c1");
        }
    }
}

#[test]
fn beta_and_a_star_dot_match_finite_differences() {
    let h = 1e-6;
    for (kind, model, q0) in pairs() {
        let mut data = DualArmData::new(&model);
        for (q, qd, _) in states(&model, &q0, 6) {
            kinematic_terms(&model, &mut data, &q, &qd);
            let (beta, adot) = ([data.beta[0], data.beta[1]], data.a_star_dot_qd.fixed_rows::<6>(0).into_owned());
            let at = |data: &mut DualArmData, s: f64| {
                let qs: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + s * b).collect();
                kinematic_terms(&model, data, &qs, &qd);
                (data.j_prime.clone(), data.a_star.clone())
            };
            let ((jp_p, a_p), (jp_m, a_m)) = (at(&mut data, h), at(&mut data, -h));
            for i in 0..2 {
                let r = model.range(i);
                let fd = (&jp_p[i] - &jp_m[i]) / (2.0 * h) * dv(&qd[r]);
                assert_close(&format!("{kind} β{}", i + 1), beta[i].as_slice(), fd.as_slice(), 1e-7);
            }
            let fd = (a_p - a_m) / (2.0 * h) * dv(&qd);
            assert_close(&format!("{kind} Ȧ*q̇"), adot.as_slice(), fd.as_slice(), 1e-7);
        }
    }
}

#[test]
fn object_pose_and_twist_follow_arm_1() {
    let h = 1e-6;
    for (_, model, q0) in pairs() {
        let mut data = DualArmData::new(&model);
        for (q, qd, _) in states(&model, &q0, 7) {
            kinematic_terms(&model, &mut data, &q, &qd);
            let (x, v) = (data.object_pose, data.object_twist);
            // r_i is the tool origin relative to the centre of mass (the same for both arms on
            // the closed chain).
            for i in 0..2 {
                let p = data.arms[i].tool_pose.translation - x.translation;
                assert_close("r_i", data.r[i].as_slice(), p.as_slice(), 1e-12);
            }
            let pose = |data: &mut DualArmData, s: f64| {
                let qs: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + s * b).collect();
                kinematic_terms(&model, data, &qs, &qd);
                data.object_pose
            };
            let (xp, xm) = (pose(&mut data, h), pose(&mut data, -h));
            let pdot = (xp.translation - xm.translation) / (2.0 * h);
            let w = (chaindyn::spatial::log3(&(xp.rotation * x.rotation.transpose())) - chaindyn::spatial::log3(&(xm.rotation * x.rotation.transpose()))) / (2.0 * h);
            assert_close("object twist", v.as_slice(), vec6(&pdot, &w).as_slice(), 1e-7);
        }
    }
}

#[test]
fn reduced_model_reproduces_the_kkt_solution() {
    for (kind, model, q0) in pairs() {
        let n = model.dof();
        let mut data = DualArmData::new(&model);
        let mut red = Reduction::new(&model);
        let mut rr = rng(8);
        for (q, qd, tau) in states(&model, &q0, 8) {
            forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap();
            let (qdd, eps) = (data.qdd.clone(), data.eps.fixed_rows::<6>(0).into_owned());
            // A user's B: random orthonormal rows spanning the null space of A* (so T is as well
            // conditioned as A*), with an arbitrary Ḃq̇: (15), (19)–(21) hold for any pair used
            // consistently.
            let raw = DMatrix::from_fn(n - 6, n, |_, _| rand::Rng::random_range(&mut rr, -1.0..1.0));
            let a = data.a_star.clone();
            let proj = DMatrix::<f64>::identity(n, n) - a.transpose() * (&a * a.transpose()).try_inverse().unwrap() * &a;
            let b_user = (raw * proj).transpose().qr().q().transpose();
            let b_dot_qd = DVector::from_fn(n - 6, |_, _| rand::Rng::random_range(&mut rr, -1.0..1.0));
            let choices = [
                BChoice::Joints(None),
                BChoice::Object(None),
                BChoice::Given { b: b_user, b_dot_qd },
            ];
            for choice in &choices {
                reduce(&model, &mut data, &q, &qd, choice, &mut red).unwrap();
                let t_inv = &red.t_inv;
                let prod = &red.t * t_inv;
                assert_close("T T⁻¹ = I", prod.as_slice(), DMatrix::<f64>::identity(n, n).as_slice(), 1e-9);
                let a_sigma = &data.a_star * red.sigma();
                assert!(a_sigma.abs().max() < 1e-9, "{kind} {:?}: A*Σ = {}", red.kind, a_sigma.abs().max());
                let b_sigma = &red.b * red.sigma();
                assert_close("BΣ = I", b_sigma.as_slice(), DMatrix::<f64>::identity(n - 6, n - 6).as_slice(), 1e-9);
                let qd_back = red.sigma() * &red.nu;
                assert_close("q̇ = Σν", qd_back.as_slice(), &qd, 1e-9);
                reduced_forward_dynamics(&model, &mut data, &tau, &mut red).unwrap();
                // (19): q̈ = Σ ν̇ − Π Ȧ*q̇ − Σ Ḃq̇.
                let qdd_red = red.sigma() * &red.nu_dot - red.pi() * &data.a_star_dot_qd - red.sigma() * &red.b_dot_qd;
                assert_close(&format!("{kind} {:?} q̈ from (19)–(20)", red.kind), qdd_red.as_slice(), qdd.as_slice(), 1e-9);
                assert_close(&format!("{kind} {:?} ε from (21)", red.kind), red.eps.as_slice(), eps.as_slice(), 1e-9);
                // ν̇ = B q̈ + Ḃ q̇ (15).
                let nu_dot = &red.b * &qdd + &red.b_dot_qd;
                assert_close("ν̇ = Bq̈ + Ḃq̇", red.nu_dot.as_slice(), nu_dot.as_slice(), 1e-9);
            }
            // The object kind's first six pseudovelocities are the object twist.
            reduce(&model, &mut data, &q, &qd, &BChoice::Object(None), &mut red).unwrap();
            assert_close("ν = [v_c; …]", red.nu.rows(0, 6).as_slice(), data.object_twist.as_slice(), 1e-12);
            assert_eq!(red.selection.len(), n - 12);
            // A fixed selection reproduces the automatic one.
            let sel = red.selection.clone();
            let nu = red.nu.clone();
            reduce(&model, &mut data, &q, &qd, &BChoice::Object(Some(sel)), &mut red).unwrap();
            assert_eq!(red.nu, nu);
        }
    }
}

#[test]
fn rank_deficient_a_star_is_a_typed_error_not_nan() {
    // Two Pandas stretched straight up at q = 0 with bases at yaw ±π/2: neither arm can turn its
    // tool about the world y axis, so A* has rank 5.
    let (pair, _) = two_pandas_box(0.5);
    let mut data = DualArmData::new(&pair);
    let q0 = vec![0.0; 14];
    let zero = vec![0.0; 14];
    kinematic_terms(&pair, &mut data, &q0, &zero);
    let sv = data.a_star.clone().svd(false, false).singular_values;
    assert!(sv.min() < 1e-9 * sv.max(), "A* should be singular here: {sv}");
    let expect = ClosedChainError::RankDeficient { rank: 5 };
    assert_eq!(forward_dynamics(&pair, &mut data, &q0, &zero, &zero).unwrap_err(), expect);
    assert!(expect.to_string().contains("rank 5"));
    let mut qd = vec![0.1; 14];
    assert_eq!(project_velocity(&pair, &mut data, &q0, &mut qd).unwrap_err(), expect);
    let mut red = Reduction::new(&pair);
    for choice in [BChoice::Joints(None), BChoice::Object(None)] {
        assert_eq!(reduce(&pair, &mut data, &q0, &zero, &choice, &mut red).unwrap_err(), expect, "{choice:?}");
    }
    assert!(data.a_star.iter().all(|x| x.is_finite()));
    // Arms with fewer than six joints between them cannot hold an object.
    let mut r = rng(9);
    let (a, _) = random_model(&mut r, 2);
    let (b, _) = random_model(&mut r, 3);
    let b = b.with_gravity(*a.gravity()).unwrap();
    let obj = RigidObject::solid_box(1.0, [0.1, 0.1, 0.1], [chaindyn::SE3::identity(); 2]).unwrap();
    assert_eq!(DualArmModel::new(a, b, obj, 0.5).unwrap_err(), ClosedChainError::TooFewJoints { dof: 5 });
}

#[test]
fn bad_objects_and_load_distributions() {
    let g = [chaindyn::SE3::identity(); 2];
    let i = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(0.1, 0.1, 0.1));
    assert_eq!(RigidObject::new(0.0, i, g).unwrap_err(), ClosedChainError::ObjectMass { mass: 0.0 });
    assert_eq!(RigidObject::new(-1.0, i, g).unwrap_err(), ClosedChainError::ObjectMass { mass: -1.0 });
    let bad = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(0.1, -0.1, 0.1));
    assert!(matches!(RigidObject::new(1.0, bad, g), Err(ClosedChainError::ObjectInertiaNotSpd { .. })));
    let mut asym = i;
    asym[(0, 1)] = 0.01;
    assert!(matches!(RigidObject::new(1.0, asym, g), Err(ClosedChainError::ObjectInertiaAsymmetric { .. })));
    let tri = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(0.1, 0.1, 0.3));
    assert!(matches!(RigidObject::new(1.0, tri, g), Err(ClosedChainError::ObjectTriangleInequality { .. })));
    let mut m = nalgebra::Matrix4::identity();
    m[(0, 0)] = 2.0;
    let e = RigidObject::from_homogeneous(1.0, i, [nalgebra::Matrix4::identity(), m]).unwrap_err();
    assert!(matches!(e, ClosedChainError::GraspPose { index: 2, .. }), "{e}");
    let (mut model, _) = dual("panda", 0.5);
    assert_eq!(model.set_c1(1.5).unwrap_err(), ClosedChainError::LoadDistribution { c1: 1.5 });
    assert_eq!(model.set_c1(f64::NAN).unwrap_err().to_string().contains("NaN"), true);
    assert_eq!(model.c1(), 0.5);
}

#[test]
fn closure_error_measures_arm_2_against_its_grasp() {
    let (model, q0) = dual("panda", 0.5);
    let mut data = DualArmData::new(&model);
    let mut r = rng(10);
    let (q, _) = closed_state(&model, &mut data, &q0, &mut r);
    // Move arm 2's last joint by δ: the closure error's angular part is δ about that joint's axis.
    let mut q2 = q.clone();
    let delta = 1e-3;
    q2[13] += delta;
    let e = closure_error(&model, &mut data, &q2);
    let j = tool_jacobian(model.arm(1), &mut data.arms[1], &q[7..]).clone();
    let w = j.fixed_view::<3, 1>(3, 6) * delta;
    assert_close("angular closure error", ang(&e).as_slice(), w.as_slice(), 1e-6);
    let v = j.fixed_view::<3, 1>(0, 6) * delta;
    assert_close("linear closure error", lin(&e).as_slice(), v.as_slice(), 1e-5);
    // Far from closure the projection reports failure instead of looping.
    let far: Vec<f64> = q.iter().enumerate().map(|(i, x)| if i >= 7 { x + 2.5 } else { *x }).collect();
    let mut qf = far.clone();
    match project_configuration(&model, &mut data, &mut qf, 1e-13, 3) {
        Err(ClosedChainError::ProjectionFailed { iterations: 3, .. }) => {}
        other => panic!("expected ProjectionFailed after 3 iterations, got {other:?}"),
    }
}
