//! The closed chain of k ≥ 2 arms (docs/theory.md §3): random chains of three and four unlike
//! arms (the shipped Panda and UR5 and random chains), random bases, grasps and states; the
//! two-arm chain through the general constructor against `DualArmModel::new`; bad input.

use crate::alloc::allocations;
use crate::common::*;
use chaindyn::closed_chain::*;
use chaindyn::control::{DecoupledController, ForcePolicy, ForcePolicyError, InternalForcePolicy, LoadDistribution, MotionReduction, PoseReference, WrenchReference};
use chaindyn::spatial::{ang, lin, vec6, Vec6};
use chaindyn::{ClosedChainError, Model, SE3};
use nalgebra::{DMatrix, DVector, Matrix3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

const STATES: usize = 6;

fn v3(r: &mut ChaCha8Rng, s: f64) -> [f64; 3] {
    [r.random_range(-s..s), r.random_range(-s..s), r.random_range(-s..s)]
}

/// k unlike arms on random bases, at random configurations; the object frame is arm 1's tool
/// pose moved by a random offset, and grasp i is where tool i is in it, so the chain is closed
/// at the returned `q` by construction.
fn chain(k: usize, seed: u64) -> (DualArmModel, Vec<f64>) {
    let mut r = rng(seed);
    let mut arms: Vec<Model> = Vec::new();
    let mut q = Vec::new();
    for i in 0..k {
        let base = SE3::from_xyz_rpy(v3(&mut r, 0.6), v3(&mut r, 3.0));
        let arm = match i {
            0 => panda(base),
            1 => ur5(base),
            _ => {
                let (m, _) = random_model(&mut r, 7);
                m.with_base_pose(base).unwrap().with_gravity(nalgebra::Vector3::new(0.0, 0.0, -9.81)).unwrap()
            }
        };
        let qi: Vec<f64> = arm.joints().iter().map(|j| {
            let (lo, hi) = (j.lower.max(-2.5), j.upper.min(2.5));
            r.random_range(lo..hi)
        }).collect();
        q.extend_from_slice(&qi);
        arms.push(arm);
    }
    // Tool poses at q.
    let mut poses = Vec::new();
    let mut start = 0;
    for arm in &arms {
        let mut d = chaindyn::Data::new(arm);
        chaindyn::algorithms::forward_kinematics(arm, &mut d, &q[start..start + arm.dof()]);
        poses.push(d.tool_pose);
        start += arm.dof();
    }
    let xc = poses[0] * SE3::from_xyz_rpy(v3(&mut r, 0.1), v3(&mut r, 1.0));
    let grasps: Vec<SE3> = poses.iter().map(|p| xc.inverse() * *p).collect();
    let inertia = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.05, 0.07, 0.09));
    let object = RigidObject::new(1.5 + r.random_range(0.0..2.0), inertia, grasps).unwrap();
    let mut c: Vec<f64> = (0..k).map(|_| r.random_range(0.1..1.0)).collect();
    let sum: f64 = c.iter().sum();
    c.iter_mut().for_each(|x| *x /= sum);
    let last: f64 = c[..k - 1].iter().sum();
    c[k - 1] = 1.0 - last;
    (DualArmModel::from_arms(arms, object, c).unwrap(), q)
}

fn states(model: &DualArmModel, q: &[f64], seed: u64) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let mut r = rng(seed);
    let mut data = DualArmData::new(model);
    (0..STATES)
        .map(|s| {
            let mut qs = q.to_vec();
            if s > 0 {
                qs.iter_mut().for_each(|x| *x += r.random_range(-0.05..0.05));
                project_configuration(model, &mut data, &mut qs, 1e-13, 100).expect("closes");
            }
            let mut qd = random_vec(&mut r, model.dof(), 1.0);
            project_velocity(model, &mut data, &qs, &mut qd).unwrap();
            let tau = random_vec(&mut r, model.dof(), 20.0);
            (qs, qd, tau)
        })
        .collect()
}

fn dv(x: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(x)
}

fn cases() -> Vec<(usize, DualArmModel, Vec<f64>)> {
    [(3, 11), (3, 12), (4, 13), (4, 14)].iter().map(|&(k, seed)| {
        let (m, q) = chain(k, seed);
        (k, m, q)
    }).collect()
}

#[test]
fn the_model_has_k_arms_and_6_k_minus_1_constraints() {
    for (k, model, q) in cases() {
        assert_eq!(model.arm_count(), k);
        assert_eq!(model.constraint_dim(), 6 * (k - 1));
        assert_eq!(model.chain_dof(), model.dof() - 6 * (k - 1));
        let mut data = DualArmData::new(&model);
        let mut e = vec![0.0; 6 * (k - 1)];
        closure_errors(&model, &mut data, &q, &mut e);
        assert!(dv(&e).norm() < 1e-12, "k = {k}: closure error {e:?} at the constructed state");
        assert_eq!(closure_error(&model, &mut data, &q).as_slice(), &e[..6]);
    }
}

#[test]
fn projection_closes_every_arm_and_the_velocity_satisfies_the_constraint() {
    for (k, model, q0) in cases() {
        let mut data = DualArmData::new(&model);
        for (q, qd, _) in states(&model, &q0, 1) {
            let mut e = vec![0.0; 6 * (k - 1)];
            closure_errors(&model, &mut data, &q, &mut e);
            assert!(dv(&e).norm() < 1e-12, "k = {k}: closure error {e:?}");
            terms(&model, &mut data, &q, &qd);
            let aq = &data.a_star * dv(&qd);
            assert!(aq.norm() < 1e-12, "k = {k}: A* q̇ = {aq}");
            // Every arm sees the same object twist.
            let v1 = &data.j_prime[0] * dv(&qd[model.range(0)]);
            for i in 1..k {
                let vi = &data.j_prime[i] * dv(&qd[model.range(i)]);
                assert_close("object twist", vi.as_slice(), v1.as_slice(), 1e-12);
            }
        }
    }
}

#[test]
fn the_projections_close_every_arm_from_far_off_and_allocate_nothing() {
    for (k, model, q0) in cases() {
        let mut data = DualArmData::new(&model);
        let mut r = rng(40 + k as u64);
        for &(spread, tol) in &[(0.02, 1e-12), (0.2, 1e-10)] {
            let mut q: Vec<f64> = q0.iter().map(|x| x + r.random_range(-spread..spread)).collect();
            let mut e = vec![0.0; 6 * (k - 1)];
            closure_errors(&model, &mut data, &q, &mut e);
            assert!(dv(&e).norm() > 10.0 * tol, "k = {k}: the perturbed state is not off the manifold");
            let iterations = project_configuration(&model, &mut data, &mut q, tol, 100).unwrap();
            assert!(iterations >= 1, "k = {k}");
            closure_errors(&model, &mut data, &q, &mut e);
            assert!(dv(&e).norm() <= tol, "k = {k}: ‖e‖ = {} after {iterations} iterations", dv(&e).norm());
            for j in 2..=k {
                // Arm j's tool at its grasp on the object that arm 1 carries (A* as written).
                let mut d = chaindyn::Data::new(model.arm(0));
                chaindyn::algorithms::forward_kinematics(model.arm(0), &mut d, &q[model.range(0)]);
                let want = d.tool_pose * model.object().grasp(0).inverse() * *model.object().grasp(j - 1);
                let mut dj = chaindyn::Data::new(model.arm(j - 1));
                chaindyn::algorithms::forward_kinematics(model.arm(j - 1), &mut dj, &q[model.range(j - 1)]);
                assert!((dj.tool_pose.translation - want.translation).norm() <= tol, "k = {k}, arm {j}");
                assert!((dj.tool_pose.rotation - want.rotation).norm() <= 2.0 * tol, "k = {k}, arm {j}");
            }
            // A second projection of a closed configuration takes no step.
            let before = q.clone();
            assert_eq!(project_configuration(&model, &mut data, &mut q, tol, 100).unwrap(), 0);
            assert_eq!(q, before);
            let mut qd = random_vec(&mut r, model.dof(), 1.0);
            project_velocity(&model, &mut data, &q, &mut qd).unwrap();
            terms(&model, &mut data, &q, &qd);
            let aq = &data.a_star * dv(&qd);
            assert!(aq.norm() <= 1e-12 * dv(&qd).norm().max(1.0), "k = {k}: A* q̇ = {aq}");
            // The minimum-norm projection leaves a constrained velocity as it is.
            let mut again = qd.clone();
            project_velocity(&model, &mut data, &q, &mut again).unwrap();
            assert_close("projected twice", &again, &qd, 1e-13);
        }
        let mut q: Vec<f64> = q0.iter().map(|x| x + 0.01).collect();
        project_configuration(&model, &mut data, &mut q, 1e-12, 100).unwrap();
        let mut q: Vec<f64> = q0.iter().map(|x| x + 0.01).collect();
        let count = allocations(|| {
            project_configuration(&model, &mut data, &mut q, 1e-12, 100).unwrap();
        });
        assert_eq!(count, 0, "k = {k}: the configuration projection allocated");
    }
}

#[test]
fn d_star_is_symmetric_positive_definite() {
    for (k, model, q0) in cases() {
        let mut data = DualArmData::new(&model);
        for (q, qd, _) in states(&model, &q0, 2) {
            terms(&model, &mut data, &q, &qd);
            let d = data.d_star.clone();
            assert_eq!(d, d.transpose(), "k = {k}: D* exactly symmetric");
            let eig = nalgebra::SymmetricEigen::new(d.clone()).eigenvalues;
            assert!(eig.min() > 1e-12 * eig.max(), "k = {k}: D* not positive definite, eigenvalues {eig}");
            assert_close("eq. (8) with d = c", inertia_matrix_general(&model, &mut data, model.c()).as_slice(), d.as_slice(), 1e-14);
            // A* block structure: block j − 1 = [−J'₁, …, J'_j, …].
            for j in 1..k {
                let rows = data.a_star.rows(6 * (j - 1), 6);
                for i in 0..k {
                    let r = model.range(i);
                    let block = rows.columns(r.start, r.len()).into_owned();
                    let expect = if i == 0 { -&data.j_prime[0] } else if i == j { data.j_prime[j].clone() } else { DMatrix::zeros(6, r.len()) };
                    assert_eq!(block, expect, "k = {k}: A* block ({j}, {i})");
                }
            }
        }
    }
}

#[test]
fn forward_dynamics_solves_the_dense_kkt_system_and_each_body_obeys_its_equations() {
    for (k, model, q0) in cases() {
        let n = model.dof();
        let m = 6 * (k - 1);
        let mut data = DualArmData::new(&model);
        for (q, qd, tau) in states(&model, &q0, 3) {
            terms(&model, &mut data, &q, &qd);
            let mut kkt = DMatrix::zeros(n + m, n + m);
            kkt.view_mut((0, 0), (n, n)).copy_from(&data.d_star);
            kkt.view_mut((0, n), (n, m)).copy_from(&data.a_star.transpose());
            kkt.view_mut((n, 0), (m, n)).copy_from(&data.a_star);
            let mut rhs = DVector::zeros(n + m);
            rhs.rows_mut(0, n).copy_from(&(dv(&tau) - &data.c - &data.h_a - &data.h_b_qd));
            rhs.rows_mut(n, m).copy_from(&(-&data.a_star_dot_qd));
            let x = kkt.lu().solve(&rhs).unwrap();
            forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap();
            assert_close(&format!("k = {k}: q̈"), data.qdd.as_slice(), x.rows(0, n).as_slice(), 1e-9);
            assert_close(&format!("k = {k}: ε"), data.eps.as_slice(), x.rows(n, m).as_slice(), 1e-9);
            let acc = &data.a_star * &data.qdd + &data.a_star_dot_qd;
            assert!(acc.norm() < 1e-12 * data.qdd.norm().max(1.0), "k = {k}: A* q̈ + Ȧ* q̇ = {acc}");
            // Each arm: τ_i = D_i q̈_i + C_i + J_iᵀ f_i.
            for i in 0..k {
                let r = model.range(i);
                let ad = &data.arms[i];
                let lhs = &ad.mass * data.qdd.rows(r.start, r.len()) + &ad.nle + ad.jacobian.transpose() * data.f[i];
                assert_close(&format!("k = {k}: arm {i}"), lhs.as_slice(), &tau[r], 1e-10);
            }
            // The object: Σ L_i f_i = Y = Λ v̇_c + h_c, v̇_c the same through every arm.
            let sum = (0..k).fold(Vec6::zeros(), |s, i| s + data.l[i] * data.f[i]);
            assert_close("Σ L_i f_i = Y", sum.as_slice(), data.y.as_slice(), 1e-10);
            for i in 0..k {
                let r = model.range(i);
                let a = &data.j_prime[i] * data.qdd.rows(r.start, r.len()) + data.beta[i];
                assert_close(&format!("Y through arm {i}"), (data.lambda * a + data.h_c).as_slice(), data.y.as_slice(), 1e-10);
            }
            // The star basis: ε_j = L_j f_j − c_j Y.
            for j in 2..=k {
                let expect = data.l[j - 1] * data.f[j - 1] - data.y * model.c()[j - 1];
                assert_close("ε_j = L_j f_j − c_j Y", data.eps_block(j).as_slice(), expect.as_slice(), 1e-10);
            }
        }
    }
}

#[test]
fn the_reduced_model_agrees_with_the_full_one() {
    for (k, model, q0) in cases() {
        let n = model.dof();
        let m = 6 * (k - 1);
        let mut data = DualArmData::new(&model);
        let mut red = Reduction::new(&model);
        for (q, qd, tau) in states(&model, &q0, 4) {
            forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap();
            let (qdd, eps) = (data.qdd.clone(), data.eps.clone());
            for choice in [BChoice::Joints(None), BChoice::Object(None)] {
                reduce(&model, &mut data, &q, &qd, &choice, &mut red).unwrap();
                assert_eq!(red.b.shape(), (n - m, n));
                let a_sigma = &data.a_star * red.sigma();
                assert!(a_sigma.amax() < 1e-12 * red.sigma().amax().max(1.0), "k = {k}: A* Σ = {:.3e}", a_sigma.amax());
                let t_tinv = &red.t * &red.t_inv;
                assert!((t_tinv - DMatrix::<f64>::identity(n, n)).amax() < 1e-10, "k = {k}: T T⁻¹ ≠ 1");
                assert_close("ν = B q̇", red.nu.as_slice(), (&red.b * dv(&qd)).as_slice(), 1e-12);
                reduced_forward_dynamics(&model, &mut data, &tau, &mut red).unwrap();
                let qdd_red = red.sigma() * &red.nu_dot - red.pi() * &data.a_star_dot_qd - red.sigma() * &red.b_dot_qd;
                assert_close(&format!("k = {k}: reduced q̈"), qdd_red.as_slice(), qdd.as_slice(), 1e-8);
                assert_close(&format!("k = {k}: reduced ε"), red.eps.as_slice(), eps.as_slice(), 1e-8);
            }
        }
    }
}

#[test]
fn the_internal_wrench_reads_as_grasp_wrenches_and_tensions_and_back() {
    for (k, model, q0) in cases() {
        let m = 6 * (k - 1);
        let mut data = DualArmData::new(&model);
        for (q, qd, tau) in states(&model, &q0, 5) {
            forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap();
            // Grasp wrenches: f_i = L_i⁻¹ c_i Y + w_i, Σ L_i w_i = 0, and back to ε.
            let mut w = vec![Vec6::zeros(); k];
            internal_grasp_wrenches(&model, &data, data.eps.as_slice(), &mut w);
            let mut net = Vec6::zeros();
            for i in 0..k {
                let share = data.y * model.c()[i];
                let share_at_tool = vec6(&lin(&share), &(ang(&share) - data.r[i].cross(&lin(&share))));
                assert_close("f_i = L_i⁻¹ c_i Y + w_i", (share_at_tool + w[i]).as_slice(), data.f[i].as_slice(), 1e-10);
                net += data.l[i] * w[i];
            }
            assert!(net.norm() < 1e-10 * data.eps.norm().max(1.0), "k = {k}: Σ L_i w_i = {net}");
            let mut back = vec![0.0; m];
            eps_from_internal_grasp_wrenches(&model, &data, &w, &mut back);
            assert_close("ε round trip", &back, data.eps.as_slice(), 1e-12);
        }
        // A pure squeeze or stretch between the grasp points: the tensions come back exactly.
        terms(&model, &mut data, &q0, &vec![0.0; model.dof()]);
        let mut r = rng(6);
        let pairs: Vec<(usize, usize)> = (0..k).flat_map(|i| (i + 1..k).map(move |j| (i, j))).collect();
        let t: Vec<f64> = pairs.iter().map(|_| r.random_range(-30.0..30.0)).collect();
        let mut w = vec![Vec6::zeros(); k];
        for (&(i, j), &tij) in pairs.iter().zip(&t) {
            let u = (data.r[j] - data.r[i]).normalize();
            w[i] -= vec6(&(u * tij), &nalgebra::Vector3::zeros());
            w[j] += vec6(&(u * tij), &nalgebra::Vector3::zeros());
        }
        let mut eps = vec![0.0; m];
        eps_from_internal_grasp_wrenches(&model, &data, &w, &mut eps);
        let mut w2 = vec![Vec6::zeros(); k];
        internal_grasp_wrenches(&model, &data, &eps, &mut w2);
        for i in 0..k {
            assert_close("line forces balance", w2[i].as_slice(), w[i].as_slice(), 1e-12);
        }
        let (found, residual) = pair_tensions(&model, &data, &w2);
        assert!(residual < 1e-9, "k = {k}: residual {residual}");
        let got: Vec<f64> = found.iter().map(|p| p.tension).collect();
        assert_eq!(found.iter().map(|p| (p.i, p.j)).collect::<Vec<_>>(), pairs);
        assert_close(&format!("k = {k}: tensions"), &got, &t, 1e-10);
    }
}

#[test]
fn two_arms_through_the_general_constructor_are_the_two_arm_model_bit_for_bit() {
    for kind in ["panda", "ur5"] {
        let (model, q0) = dual(kind, 0.4);
        let general = DualArmModel::from_arms(model.arms().to_vec(), model.object().clone(), vec![0.4, 1.0 - 0.4]).unwrap();
        assert_eq!(general, model);
        let (mut d1, mut d2) = (DualArmData::new(&model), DualArmData::new(&general));
        let mut r = rng(7);
        for _ in 0..5 {
            let (q, qd) = closed_state(&model, &mut d1, &q0, &mut r);
            let tau = random_vec(&mut r, model.dof(), 20.0);
            forward_dynamics(&model, &mut d1, &q, &qd, &tau).unwrap();
            forward_dynamics(&general, &mut d2, &q, &qd, &tau).unwrap();
            assert_eq!(d1.qdd, d2.qdd);
            assert_eq!(d1.eps, d2.eps);
            assert_eq!(d1.f, d2.f);
            assert_eq!(d1.y, d2.y);
        }
    }
}

#[test]
fn forward_dynamics_of_three_and_four_arms_allocates_nothing() {
    for (_, model, q0) in cases() {
        let mut data = DualArmData::new(&model);
        let (q, qd, tau) = states(&model, &q0, 8).remove(1);
        forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap();
        let count = allocations(|| forward_dynamics(&model, &mut data, &q, &qd, &tau).unwrap());
        assert_eq!(count, 0, "k = {}: forward dynamics allocated", model.arm_count());
        let mut qd2 = qd.clone();
        let count = allocations(|| project_velocity(&model, &mut data, &q, &mut qd2).unwrap());
        assert_eq!(count, 0, "k = {}: velocity projection allocated", model.arm_count());
    }
}

#[test]
fn bad_arm_counts_shares_and_grasps_are_typed_errors() {
    let (model, _) = chain(3, 21);
    let arms = model.arms().to_vec();
    let object = model.object().clone();
    let e = DualArmModel::from_arms(arms[..1].to_vec(), object.clone(), vec![1.0]).unwrap_err();
    assert_eq!(e, ClosedChainError::TooFewArms { got: 1 });
    let e = DualArmModel::from_arms(arms.clone(), object.clone(), vec![0.5, 0.5]).unwrap_err();
    assert_eq!(e, ClosedChainError::SharesLength { expected: 3, got: 2 });
    let e = DualArmModel::from_arms(arms.clone(), object.clone(), vec![0.5, 0.4, 0.2]).unwrap_err();
    assert!(matches!(e, ClosedChainError::ShareSum { sum, .. } if (sum - 1.1).abs() < 1e-12), "{e:?}");
    assert_eq!(e.to_string(), "load shares must sum to 1 (within 1e-12), they sum to 1.1");
    let e = DualArmModel::from_arms(arms.clone(), object.clone(), vec![1.2, -0.1, -0.1]).unwrap_err();
    assert_eq!(e, ClosedChainError::Share { index: 1, value: 1.2 });
    let two = RigidObject::new(object.mass(), *object.inertia(), object.grasps()[..2].to_vec()).unwrap();
    let e = DualArmModel::from_arms(arms.clone(), two.clone(), vec![0.3, 0.3, 0.4]).unwrap_err();
    assert_eq!(e, ClosedChainError::GraspCount { grasps: 2, arms: 3 });
    let e = DualArmModel::new(arms[0].clone(), arms[1].clone(), object.clone(), 0.5).unwrap_err();
    assert_eq!(e, ClosedChainError::GraspCount { grasps: 3, arms: 2 });
    let e = RigidObject::new(1.0, *object.inertia(), object.grasps()[..1].to_vec()).unwrap_err();
    assert_eq!(e, ClosedChainError::TooFewGrasps { got: 1 });
    let e = object.clone().with_contacts([GraspContact::Rigid; 2]).unwrap_err();
    assert_eq!(e, ClosedChainError::ContactCount { expected: 3, got: 2 });
    // Within tolerance the shares are taken as given.
    let c = vec![0.3, 0.3, 0.4 + 5e-13];
    assert_eq!(DualArmModel::from_arms(arms.clone(), object.clone(), c.clone()).unwrap().c(), &c[..]);
    // What exists for two arms only refuses the others with a typed error.
    let mut m = model.clone();
    assert_eq!(m.set_c1(0.5).unwrap_err(), ClosedChainError::NeedsTwoArms { what: "set_c1", got: 3 });
    m.set_shares(&[0.2, 0.3, 0.5]).unwrap();
    assert_eq!(m.c(), &[0.2, 0.3, 0.5]);
    let q = chain(3, 21).1;
    // The decoupled controller takes any k, and so do its force policies, up to
    // MAX_POLICY_ARMS grasps, with one contact model per grasp.
    let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q).unwrap();
    let friction = ForcePolicy::for_model(&model, InternalForcePolicy::Friction { margin: 0.1, objective: chaindyn::control::ForceObjective::Squeeze, reference_weight: 0.0 }, LoadDistribution::Schedule);
    assert_eq!(friction.contacts.len(), 3);
    ctrl.set_force_policy(friction.clone()).unwrap();
    let two = ForcePolicy { contacts: friction.contacts[..2].to_vec(), ..friction.clone() };
    let e = ctrl.set_force_policy(two).unwrap_err();
    assert_eq!(e, ForcePolicyError::ContactCount { expected: 3, got: 2 });
    assert_eq!(e.to_string(), "the force policy has 2 grasp contacts, the chain 3 grasps");
    assert_eq!(ctrl.force_policy(), &friction, "the error leaves the policy");
    let (six, q6) = chain(6, 22);
    let mut ctrl6 = DecoupledController::new(six.clone(), MotionReduction::Object, &q6).unwrap();
    let e = ctrl6.set_force_policy(ForcePolicy { internal: friction.internal, ..ForcePolicy::default() }).unwrap_err();
    assert_eq!(e, ForcePolicyError::TooManyArms { got: 6, max: chaindyn::control::internal_force::MAX_POLICY_ARMS });
    assert_eq!(e.to_string(), "the internal-force policies other than the fixed reference plan at most 5 grasps, got 6 arms");
    ctrl6.set_force_policy(ForcePolicy::default()).unwrap();
    assert_eq!(ctrl6.force_policy().contacts, vec![GraspContact::Rigid; 6]);
    let e = ctrl.set_eps_ref(4, WrenchReference::Constant(Vec6::zeros())).unwrap_err();
    assert_eq!(e, ClosedChainError::ArmIndex { index: 4, arms: 3 });
    assert_eq!(e.to_string(), "arm 4: the internal wrench has a block for arms 2 to 3");
    assert_eq!(ctrl.set_eps_ref(1, WrenchReference::Constant(Vec6::zeros())).unwrap_err(), ClosedChainError::ArmIndex { index: 1, arms: 3 });
    assert!(ctrl.eps_ref_of(1).is_none() && ctrl.eps_ref_of(4).is_none() && ctrl.eps_ref_of(3).is_some());
    ctrl.c1 = chaindyn::control::Schedule::Constant(0.5);
    let e = ctrl.torque_measured(0.0, &q, &vec![0.0; model.dof()], None).unwrap_err();
    assert_eq!(e, ClosedChainError::NeedsTwoArms { what: "a load-distribution schedule", got: 3 });
    // The simulator takes any k, and so does a saved simulation state (tests/rust/multi_arm_record.rs).
    // The frictional plant in the simulator likewise.
    let options = chaindyn::sim::SimOptions { plant: chaindyn::sim::GraspPlant::Frictional, ..Default::default() };
    let e = chaindyn::sim::Simulation::new(model.clone(), chaindyn::sim::ZeroTorque::new(model.dof()), options, &q, &vec![0.0; model.dof()]).err().unwrap();
    assert_eq!(e, chaindyn::sim::SimError::ClosedChain { time: 0.0, source: ClosedChainError::NeedsTwoArms { what: "the frictional plant", got: 3 } });
    assert_eq!(e.to_string(), "at t = 0.0000 s: the frictional plant needs exactly 2 arms, got 3");
    let n = model.dof();
    let z = vec![0.0; n];
    let mut qdd = vec![0.0; n];
    let out = chaindyn::batch::DualArmOut { qdd: &mut qdd, eps: None, y: None, f1: None, f2: None };
    let e = chaindyn::batch::dual_arm_forward_dynamics(&model, &q, &z, &z, out).unwrap_err();
    assert_eq!(e.source, ClosedChainError::NeedsTwoArms { what: "the batch forward dynamics", got: 3 });
    let mut data = DualArmData::new(&model);
    let e = forward_dynamics_derivatives(&model, &mut data, &q, &z, &z).unwrap_err();
    assert_eq!(e, ClosedChainError::NeedsTwoArms { what: "forward_dynamics_derivatives", got: 3 });
    // The frictional arms' plant is written for two arms.
    let object = chaindyn::frictional::ObjectState { pose: SE3::identity(), velocity: nalgebra::Vector3::zeros(), omega: nalgebra::Vector3::zeros() };
    let e = chaindyn::frictional::ArmsPlant::new(model.clone(), &q, &z, object).unwrap_err();
    assert_eq!(e, chaindyn::frictional::FrictionalError::ClosedChain(ClosedChainError::NeedsTwoArms { what: "the frictional arms' plant", got: 3 }));
}

#[test]
fn a_k_arm_model_and_its_object_round_trip_through_their_saved_bytes() {
    use chaindyn::state::{Saved, StateKind};
    for (k, model, q0) in cases() {
        let bytes = model.to_bytes();
        assert_eq!(chaindyn::state::peek_kind(&bytes).unwrap(), Ok(StateKind::MultiArmModel));
        let back = DualArmModel::from_bytes(&bytes).unwrap();
        assert_eq!(back, model, "k = {k}");
        let (mut d1, mut d2) = (DualArmData::new(&model), DualArmData::new(&back));
        let (q, qd, tau) = states(&model, &q0, 9).remove(0);
        forward_dynamics(&model, &mut d1, &q, &qd, &tau).unwrap();
        forward_dynamics(&back, &mut d2, &q, &qd, &tau).unwrap();
        assert_eq!(d1.qdd, d2.qdd);
        assert_eq!(d1.eps, d2.eps);
        let obj = model.object().clone().with_contacts(vec![GraspContact::Rigid; k]).unwrap();
        let ob = obj.to_bytes();
        assert_eq!(chaindyn::state::peek_kind(&ob).unwrap(), Ok(StateKind::MultiGraspObject));
        assert_eq!(RigidObject::from_bytes(&ob).unwrap(), obj);
        // A truncated byte string is refused with a typed error.
        assert!(DualArmModel::from_bytes(&bytes[..bytes.len() - 3]).is_err());
        // A saved controller holds its k-arm model and every block of its internal-wrench state:
        // restored mid-run, it commands the same torques bit for bit; a cut-off state is refused.
        let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q0).unwrap();
        ctrl.set_eps_ref(model.arm_count(), WrenchReference::Constant(vec6(&nalgebra::Vector3::new(1.0, -2.0, 0.5), &nalgebra::Vector3::zeros()))).unwrap();
        let f: Vec<Vec6> = (0..model.arm_count()).map(|i| Vec6::from_element(0.1 * i as f64)).collect();
        let qd = vec![0.01; model.dof()];
        ctrl.torque_measured(0.0, &q0, &qd, Some(&f)).unwrap();
        ctrl.torque_measured(0.001, &q0, &qd, Some(&f)).unwrap();
        let mut back = DecoupledController::from_bytes(&ctrl.to_bytes()).unwrap();
        assert_eq!(back.to_bytes(), ctrl.to_bytes());
        assert_eq!(back.integral(), ctrl.integral());
        assert_eq!(back.eps_desired(), ctrl.eps_desired());
        let a = ctrl.torque_measured(0.002, &q0, &qd, Some(&f)).unwrap().clone();
        let b = back.torque_measured(0.002, &q0, &qd, Some(&f)).unwrap().clone();
        assert_eq!(a, b);
        let bytes = ctrl.to_bytes();
        assert!(DecoupledController::from_bytes(&bytes[..bytes.len() - 3]).is_err());
    }
    // Two arms keep the two-arm kind and bytes.
    let (model, _) = dual("ur5", 0.4);
    let bytes = model.to_bytes();
    assert_eq!(chaindyn::state::peek_kind(&bytes).unwrap(), Ok(StateKind::DualArmModel));
    assert_eq!(bytes, chaindyn::state::encode(StateKind::DualArmModel, &model.to_state()));
    assert_eq!(DualArmModel::from_bytes(&bytes).unwrap(), model);
}

/// The object's acceleration `v̇_c = J'₁ q̈₁ + β₁` after a forward dynamics.
fn object_accel(model: &DualArmModel, data: &DualArmData) -> DVector<f64> {
    &data.j_prime[0] * data.qdd.rows(model.range(0).start, model.arm(0).dof()) + DVector::from_column_slice(data.beta[0].as_slice())
}

fn rel(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).norm() / b.norm().max(1.0)
}

#[test]
fn the_internal_wrench_of_k_arms_ignores_the_motion_command_and_tracks_its_reference() {
    for (k, model, q0) in cases() {
        let m = 6 * (k - 1);
        for kind in [MotionReduction::Object, MotionReduction::Joints] {
            let mut ctrl = DecoupledController::new(model.clone(), kind, &q0).unwrap();
            let mut data = DualArmData::new(&model);
            let mut r = rng(60 + k as u64);
            let refs: Vec<Vec6> = (2..=k).map(|_| Vec6::from_column_slice(&random_vec(&mut r, 6, 20.0))).collect();
            let x0 = ctrl.data().object_pose;
            let moves = [
                PoseReference::Hold(x0),
                PoseReference::Hold(SE3::from_xyz_rpy([0.05, -0.03, 0.02], [0.1, -0.05, 0.2]) * x0),
                PoseReference::Sinusoid { center: x0, amplitude: vec6(&nalgebra::Vector3::new(0.03, 0.02, -0.04), &nalgebra::Vector3::new(0.1, 0.2, -0.1)), frequency: 1.3, phase: 0.4 },
                PoseReference::MinimumJerk { from: x0, to: SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0, 0.3, 0.0]) * x0, start: 0.0, duration: 1.0 },
            ];
            for (s, (q, qd, _)) in states(&model, &q0, 61).into_iter().enumerate() {
                let t = 0.1 + 0.13 * s as f64;
                // ε under every motion command, with the internal-wrench references set.
                for (j, w) in refs.iter().enumerate() {
                    ctrl.set_eps_ref(j + 2, WrenchReference::Constant(*w)).unwrap();
                }
                let mut first: Option<DVector<f64>> = None;
                for (i, pose) in moves.iter().enumerate() {
                    ctrl.pose = pose.clone();
                    ctrl.gains.kp = Vec6::repeat(100.0 + 30.0 * i as f64);
                    let tau = ctrl.torque_measured(t, &q, &qd, None).unwrap().clone();
                    let want = dv(ctrl.eps_desired());
                    assert_eq!(want.len(), m);
                    // ε_d is each arm's reference turned into world coordinates.
                    let rot = ctrl.last.as_ref().unwrap().object_pose.rotation;
                    for (j, w) in refs.iter().enumerate() {
                        let world = vec6(&(rot * lin(w)), &(rot * ang(w)));
                        assert_close("ε_d", &want.as_slice()[6 * j..6 * j + 6], world.as_slice(), 1e-14);
                    }
                    forward_dynamics(&model, &mut data, &q, &qd, tau.as_slice()).unwrap();
                    let eps = data.eps.clone();
                    assert!(rel(&eps, &want) <= 1e-10, "k = {k}, {kind:?}, move {i}: ε misses ε_d by {:.2e}", rel(&eps, &want));
                    match &first {
                        None => first = Some(eps),
                        Some(e0) => assert!(rel(&eps, e0) <= 1e-10, "k = {k}, {kind:?}: ε responds to move {i} ({:.2e})", rel(&eps, e0)),
                    }
                    if kind == MotionReduction::Object {
                        // ν̇ = τ₂ˢ: the object follows the pose servo's acceleration.
                        let d = ctrl.last.as_ref().unwrap();
                        let rs = &d.reference;
                        let twist = DVector::from_column_slice((&data.j_prime[0] * dv(&qd[model.range(0)])).as_slice());
                        let g = &ctrl.gains;
                        let servo = DVector::from_fn(6, |a, _| rs.accel[a] + g.kd[a] * (rs.twist[a] - twist[a]) + g.kp[a] * d.pose_error[a]);
                        let got = object_accel(&model, &data);
                        assert!(rel(&got, &servo) <= 1e-9, "k = {k}, move {i}: v̇_c misses the servo by {:.2e}", rel(&got, &servo));
                    }
                }
                // The motion does not respond to ε_d: q̈ (and so v̇_c) with and without it.
                ctrl.pose = moves[2].clone();
                let tau = ctrl.torque_measured(t, &q, &qd, None).unwrap().clone();
                forward_dynamics(&model, &mut data, &q, &qd, tau.as_slice()).unwrap();
                let (qdd, acc) = (data.qdd.clone(), object_accel(&model, &data));
                for j in 2..=k {
                    ctrl.set_eps_ref(j, WrenchReference::Constant(Vec6::zeros())).unwrap();
                }
                let tau0 = ctrl.torque_measured(t, &q, &qd, None).unwrap().clone();
                assert!(dv(ctrl.eps_desired()).norm() == 0.0);
                forward_dynamics(&model, &mut data, &q, &qd, tau0.as_slice()).unwrap();
                assert!(rel(&object_accel(&model, &data), &acc) <= 1e-10, "k = {k}, {kind:?}: v̇_c responds to ε_d");
                assert!(rel(&data.qdd, &qdd) <= 1e-10, "k = {k}, {kind:?}: q̈ responds to ε_d");
                assert!(data.eps.norm() <= 1e-10 * refs.iter().map(|w| w.norm()).sum::<f64>(), "k = {k}: ε without a reference");
            }
        }
    }
}

#[test]
fn the_k_arm_integral_drives_each_measured_block_and_the_controller_allocates_nothing() {
    for (k, model, q0) in cases() {
        let m = 6 * (k - 1);
        let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q0).unwrap();
        let mut data = DualArmData::new(&model);
        let (q, qd, _) = states(&model, &q0, 62).remove(1);
        let w = Vec6::new(3.0, -2.0, 1.0, 0.2, -0.1, 0.3);
        ctrl.set_eps_ref(k, WrenchReference::Constant(w)).unwrap();
        // Measured wrenches: those the plant exerts under the controller's own torque.
        let tau = ctrl.torque_measured(0.0, &q, &qd, None).unwrap().clone();
        forward_dynamics(&model, &mut data, &q, &qd, tau.as_slice()).unwrap();
        let f = data.f.clone();
        assert!(ctrl.eps_measured().is_none());
        ctrl.torque_measured(0.0, &q, &qd, Some(&f)).unwrap();
        // ε_m read from the wrenches is the plant's ε (the star basis, the model's shares).
        assert_close("ε_m", ctrl.eps_measured().unwrap(), data.eps.as_slice(), 1e-10);
        // Offset one arm's measured wrench: only the integral's blocks it enters grow.
        let mut off = f.clone();
        off[k - 1] += Vec6::new(0.0, 0.0, 5.0, 0.0, 0.0, 0.0);
        ctrl.torque_measured(0.01, &q, &qd, Some(&off)).unwrap();
        let integral = ctrl.integral().to_vec();
        assert_eq!(integral.len(), m);
        let em = ctrl.eps_measured().unwrap().to_vec();
        for a in 0..m {
            let want = 0.01 * (ctrl.eps_desired()[a] - em[a]);
            assert!((integral[a] - want).abs() <= 1e-12 * want.abs().max(1.0), "k = {k}: integral {a}");
        }
        assert_eq!(ctrl.integral_state().0.as_slice(), &integral[..6]);
        let count = allocations(|| {
            ctrl.torque_measured(0.02, &q, &qd, Some(&off)).unwrap();
        });
        assert_eq!(count, 0, "k = {k}: the controller allocated");
        // A clone continues as the original.
        let mut copy = ctrl.clone();
        let a = ctrl.torque_measured(0.03, &q, &qd, Some(&f)).unwrap().clone();
        let b = copy.torque_measured(0.03, &q, &qd, Some(&f)).unwrap().clone();
        assert_eq!(a, b);
        ctrl.reset();
        assert!(ctrl.integral().iter().all(|&x| x == 0.0) && ctrl.eps_measured().is_none());
    }
}

/// Three Pandas around a triangular plate (1.5 kg, 0.52 m sides), each tool on the middle of
/// one edge, at the same joint angles (the chain closed by the 120° symmetry).
fn three_pandas_plate() -> (DualArmModel, Vec<f64>) {
    use std::f64::consts::PI;
    let q_panda = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785];
    let mut arms = Vec::new();
    let mut tools = Vec::new();
    for i in 0..3 {
        let a = -PI / 2.0 + 2.0 * PI / 3.0 * i as f64;
        let arm = panda(SE3::from_xyz_rpy([0.55 * a.cos(), 0.55 * a.sin(), 0.0], [0.0, 0.0, a + PI]));
        let mut d = chaindyn::Data::new(&arm);
        chaindyn::algorithms::forward_kinematics(&arm, &mut d, &q_panda);
        tools.push(d.tool_pose);
        arms.push(arm);
    }
    let centre = tools.iter().fold(nalgebra::Vector3::zeros(), |s, t| s + t.translation) / 3.0;
    let xc = SE3::new(Matrix3::identity(), centre);
    let grasps: Vec<SE3> = tools.iter().map(|t| xc.inverse() * *t).collect();
    // Each tool sits on an edge's middle: at the inradius from the centre, in the plate's plane.
    let inradius = grasps[0].translation.norm();
    let side = 2.0 * 3f64.sqrt() * inradius;
    let (mass, a2) = (1.5, side * side);
    let inertia = Matrix3::from_diagonal(&nalgebra::Vector3::new(mass * a2 / 24.0, mass * a2 / 24.0, mass * a2 / 12.0));
    let object = RigidObject::new(mass, inertia, grasps).unwrap();
    let model = DualArmModel::from_arms(arms, object, vec![1.0 / 3.0, 1.0 / 3.0, 1.0 - 2.0 / 3.0]).unwrap();
    (model, [q_panda; 3].concat())
}

#[test]
fn three_pandas_lift_a_triangular_plate_and_hold_its_internal_wrench() {
    use chaindyn::sim::{SimOptions, Simulation};
    let (model, q0) = three_pandas_plate();
    let mut data = DualArmData::new(&model);
    let mut e = vec![0.0; 12];
    closure_errors(&model, &mut data, &q0, &mut e);
    assert!(dv(&e).norm() < 1e-12, "closed by construction: {e:?}");
    for g in model.object().grasps() {
        assert!((g.translation.z).abs() < 1e-9 && (g.translation.norm() - model.object().grasp(0).translation.norm()).abs() < 1e-9);
    }
    let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, &q0).unwrap();
    let x0 = ctrl.data().object_pose;
    let lift = SE3::new(Matrix3::identity(), nalgebra::Vector3::new(0.0, 0.0, 0.2)) * x0;
    ctrl.pose = PoseReference::MinimumJerk { from: x0, to: lift, start: 0.1, duration: 1.0 };
    // Arms 2 and 3 squeeze by 5 N towards the centre (object frame), beyond their shares.
    let squeeze: Vec<Vec6> = (1..3).map(|j| {
        let inward = -model.object().grasp(j).translation.normalize() * 5.0;
        vec6(&inward, &nalgebra::Vector3::zeros())
    }).collect();
    for (j, w) in squeeze.iter().enumerate() {
        ctrl.set_eps_ref(j + 2, WrenchReference::Constant(*w)).unwrap();
    }
    let mut sim = Simulation::new(model.clone(), ctrl, SimOptions::default(), &q0, &vec![0.0; model.dof()]).unwrap();
    sim.run(1.5).unwrap();
    let r = sim.record();
    assert_eq!(r.len(), 1501);
    // The plate is lifted by 0.2 m and stays level.
    let pose = sim.plant_data().object_pose;
    assert!((pose.translation - lift.translation).norm() < 5e-5, "object at {:?}, want {:?}", pose.translation, lift.translation);
    assert!(chaindyn::spatial::log3(&(pose.rotation * x0.rotation.transpose())).norm() < 1e-6);
    // Every arm's tool is at its grasp: the projection keeps the chain closed.
    let q = sim.q().to_vec();
    closure_errors(&model, &mut data, &q, &mut e);
    assert!(dv(&e).norm() <= 1e-12, "closure error {:.2e} at the end", dv(&e).norm());
    let worst = r.closure_error.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(worst < 1e-10, "closure error removed by a step: {worst:.2e}");
    // ε tracks its reference: every block at the end, arm 2's block all along.
    let want = sim.controller.eps_desired().to_vec();
    let got = sim.plant_data().eps.as_slice().to_vec();
    assert_eq!(got.len(), 12);
    for (j, w) in squeeze.iter().enumerate() {
        let world = vec6(&(pose.rotation * lin(w)), &(pose.rotation * ang(w)));
        assert_close("ε_d", &want[6 * j..6 * j + 6], world.as_slice(), 1e-12);
    }
    let miss = dv(&got) - dv(&want);
    assert!(miss.norm() < 1e-2, "ε misses ε_d by {:.3e} N at the end", miss.norm());
    let worst = (0..r.len()).map(|row| {
        let a = &r.eps_row(row)[..6];
        let b = &r.eps_ref_row(row)[..6];
        a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
    }).fold(0.0f64, f64::max);
    assert!(worst < 3e-2, "arm 2's ε misses its reference by {worst:.3e} N during the lift");
    // Each grasp carries about a third of the weight on top of the squeeze.
    let weight = model.object().mass() * 9.81;
    for (i, f) in sim.plant_data().f.iter().enumerate() {
        assert!((f[2] - weight / 3.0).abs() < 0.01 * weight, "arm {}: lifts {:.3} N of {weight:.3}", i + 1, f[2]);
    }
}
