//! Featherstone's contact model (docs/theory.md §6): the change of basis, eq. (12) against a dense
//! KKT solve, the closed loop of eq. (13) for three environments and two robot bodies, `Ṡᶜα`
//! by finite differences, and simulations (a Panda on a spring-mounted plate, separation).

use crate::common;
use chaindyn::algorithms::{jdot_qdot_spatial, nonlinear_effects, tool_jacobian, crba};
use chaindyn::contact::*;
use chaindyn::control::hybrid::*;
use chaindyn::sim::contact::*;
use chaindyn::sim::Integrator;
use chaindyn::spatial::{cross_force, skew, vec6, Vec6};
use chaindyn::{ContactError, Data, Model, SE3};
use common::*;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

const STATES: usize = 8;

fn v3(r: &mut ChaCha8Rng, s: f64) -> Vector3<f64> {
    Vector3::new(r.random_range(-s..s), r.random_range(-s..s), r.random_range(-s..s))
}
fn v6(r: &mut ChaCha8Rng, s: f64) -> Vec6 {
    Vec6::from_fn(|_, _| r.random_range(-s..s))
}
fn rand_pose(r: &mut ChaCha8Rng) -> SE3 {
    SE3::from_xyz_rpy(v3(r, 0.5).into(), v3(r, 3.0).into())
}

/// `X = [[1, −S(r)], [0, 1]]`: motion vectors from E to E + r.
fn shift(r: &Vector3<f64>) -> Matrix6<f64> {
    let mut x = Matrix6::identity();
    x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(r)));
    x
}

/// Every contact type used below: point, face, and custom ones with d = 0, 2, 4, 5, 6.
fn contact_kinds(r: &mut ChaCha8Rng) -> Vec<(String, ContactKind)> {
    let mut out = vec![("point".to_string(), ContactKind::Point), ("face".to_string(), ContactKind::Face)];
    for k in [6, 4, 2, 1, 0] {
        let cols: Vec<Vec6> = (0..k).map(|_| v6(r, 1.0)).collect();
        out.push((format!("custom d={}", 6 - k), ContactKind::Custom { sc: Subspace::from_columns(&cols), t2: None, unilateral: None }));
    }
    out
}

/// A robot body at a random state: a random 6- or 7-joint chain (or the Panda), its `Φʳ`, `bʳ`.
struct Arm {
    model: Model,
    data: Data,
    q: Vec<f64>,
    qd: Vec<f64>,
}

fn arms(r: &mut ChaCha8Rng) -> Vec<Arm> {
    let mut out = Vec::new();
    // Random chains with 6 DMF at the tool (some random chains are structurally singular, e.g.
    // with four prismatic joints: that is the NotSpd case, tested separately).
    for n in [6, 7] {
        loop {
            let (model, _) = random_model(r, n);
            let (q, qd) = (random_vec(r, n, 1.5), random_vec(r, n, 1.5));
            let mut data = Data::new(&model);
            let sv = tool_jacobian(&model, &mut data, &q).clone().svd(false, false).singular_values;
            if sv.min() > 0.05 {
                out.push(Arm { data, model, q, qd });
                break;
            }
        }
    }
    let model = panda(SE3::identity());
    let q: Vec<f64> = [0.1, -0.4, 0.2, -2.0, 0.1, 1.8, 0.7].iter().map(|x| x + r.random_range(-0.2..0.2)).collect();
    let qd = random_vec(r, 7, 1.0);
    out.push(Arm { data: Data::new(&model), model, q, qd });
    out
}

// ---------------------------------------------------------------------------------------------
// Change of basis

#[test]
fn special_basis_is_reciprocal_and_block_diagonal() {
    let mut r = rng(11);
    let mut worst = (0.0f64, 0.0f64);
    for mut arm in arms(&mut r) {
        let terms = arm_terms(&arm.model, &mut arm.data, &arm.q, &arm.qd).unwrap();
        for (name, kind) in contact_kinds(&mut r) {
            let contact = Contact::new(kind, rand_pose(&mut r)).unwrap();
            let geom = contact.geometry(&rand_pose(&mut r));
            for t2 in [Some(&geom.t2), None] {
                let cb = ChangeOfBasis::from(&terms.phi, &geom.sc, t2).unwrap();
                let (k, d) = (cb.freedoms(), cb.d());
                assert_eq!(k + d, 6);
                assert_eq!((cb.s1() - geom.sc.matrix()).abs().max(), 0.0, "{name}: S₁ = Sᶜ");
                // [S₁ S₂]ᵀ [T₁ T₂] = 1.
                let recip = (cb.xm_inv().transpose() * cb.xf_inv() - Matrix6::identity()).abs().max();
                assert!(recip < 1e-12, "{name}: reciprocity error {recip:.3e}");
                assert!((cb.xm() * cb.xm_inv() - Matrix6::identity()).abs().max() < 1e-12);
                assert!((cb.xf() - cb.xm_inv().transpose()).abs().max() == 0.0);
                assert!((cb.t2().transpose() * geom.sc.matrix()).abs().max() < 1e-12, "{name}: T₂ᵀSᶜ");
                // [T₁ T₂]ᵀ Φʳ [T₁ T₂] = diag(Φ₁₁ʳ, Φ₂₂ʳ), relative to ‖Φʳ‖ ‖T‖².
                let special = cb.xf_inv().transpose() * terms.phi * cb.xf_inv();
                let mut expect = Matrix6::zeros();
                expect.view_mut((0, 0), (k, k)).copy_from(&cb.phi11());
                expect.view_mut((k, k), (d, d)).copy_from(&cb.phi22());
                let scale = special.abs().max();
                let block = (special - expect).abs().max() / scale;
                assert!(block < 1e-12, "{name}: block-diagonal error {block:.3e}");
                worst = (worst.0.max(recip), worst.1.max(block));
                // Φ₁₁ʳ = (S₁ᵀ Φʳ⁻¹ S₁)⁻¹ and T₁ = Φʳ⁻¹ S₁ Φ₁₁ʳ.
                let phi_inv = terms.phi.try_inverse().unwrap();
                let t1 = phi_inv * cb.s1() * cb.phi11();
                assert!((&t1 - cb.t1()).abs().max() < 1e-10 * t1.abs().max().max(1.0), "{name}: T₁");
                // Coordinates.
                let a = v6(&mut r, 1.0);
                let c = cb.motion_coords(&a);
                assert!((cb.s1() * c.rows(0, k) + cb.s2() * c.rows(k, d) - a).norm() < 1e-12 * a.norm().max(1.0) * scale.max(1.0));
            }
        }
    }
    println!("change of basis: worst reciprocity error {:.2e}, worst relative block-diagonal error {:.2e}", worst.0, worst.1);
}

#[test]
fn default_complement_rule_is_fixed_and_depends_only_on_the_span() {
    let mut r = rng(12);
    // The documented example.
    let (x, y, z, o) = (Vector3::x(), Vector3::y(), Vector3::z(), Vector3::zeros());
    let sc = Subspace::from_columns(&[vec6(&x, &o), vec6(&y, &o), vec6(&o, &z)]);
    let t2 = reciprocal_complement(&sc).unwrap();
    let want = Subspace::from_columns(&[vec6(&z, &o), vec6(&o, &x), vec6(&o, &y)]);
    assert!((t2.padded() - want.padded()).abs().max() < 1e-15, "{}", t2.padded());
    for k in 0..=6 {
        let cols: Vec<Vec6> = (0..k).map(|_| v6(&mut r, 1.0)).collect();
        let sc = Subspace::from_columns(&cols);
        let t2 = reciprocal_complement(&sc).unwrap();
        assert_eq!(t2.cols(), 6 - k);
        let m = t2.matrix();
        assert!((m.transpose() * sc.matrix()).abs().max() < 1e-13);
        assert!((m.transpose() * m - DMatrix::identity(6 - k, 6 - k)).abs().max() < 1e-13);
        // Another basis of the same span gives the same T₂.
        let a = DMatrix::from_fn(k, k, |i, j| if i == j { 2.0 } else { 0.0 } + r.random_range(-0.5..0.5));
        let sc2m = sc.matrix() * a;
        let sc2 = Subspace::from_column_major(sc2m.as_slice());
        let t2b = reciprocal_complement(&sc2).unwrap();
        assert!((t2b.padded() - t2.padded()).abs().max() < 1e-10, "k = {k}");
    }
    // Dependent columns are a typed error.
    let c = v6(&mut r, 1.0);
    assert!(matches!(reciprocal_complement(&Subspace::from_columns(&[c, c * 2.0])), Err(ContactError::SubspaceRankDeficient { .. })));
}

#[test]
fn non_spd_phi_and_bad_t2_are_typed_errors() {
    let mut r = rng(13);
    // A 5-joint arm has 5 DMF at its tool: Φʳ = J D⁻¹ Jᵀ is singular.
    let (model, _) = random_model(&mut r, 5);
    let mut data = Data::new(&model);
    let (q, qd) = (random_vec(&mut r, 5, 1.0), random_vec(&mut r, 5, 1.0));
    let terms = arm_terms(&model, &mut data, &q, &qd).unwrap();
    let contact = Contact::new(ContactKind::Face, SE3::identity()).unwrap();
    let geom = contact.geometry(&SE3::identity());
    let err = ChangeOfBasis::from(&terms.phi, &geom.sc, None).unwrap_err();
    assert!(matches!(err, ContactError::NotSpd { .. }), "{err}");
    println!("5-joint arm: {err}");
    let mut asym = Matrix6::identity();
    asym[(0, 1)] = 0.1;
    assert!(matches!(ChangeOfBasis::from(&asym, &geom.sc, None), Err(ContactError::NotSymmetric { .. })));
    let wrong = Subspace::from_columns(&[geom.sc.column(0)]);
    assert!(matches!(ChangeOfBasis::from(&Matrix6::identity(), &geom.sc, Some(&wrong)), Err(ContactError::WrongT2Size { expected: 3, got: 1 })));
    let bad = Subspace::from_columns(&[geom.sc.column(0), geom.t2.column(1), geom.t2.column(2)]);
    assert!(matches!(ChangeOfBasis::from(&Matrix6::identity(), &geom.sc, Some(&bad)), Err(ContactError::NotReciprocal { .. })));
    let custom = ContactKind::Custom { sc: geom.sc, t2: None, unilateral: Some(3) };
    assert!(matches!(Contact::new(custom, SE3::identity()), Err(ContactError::BadUnilateralIndex { index: 3, d: 3 })));
}

// ---------------------------------------------------------------------------------------------
// Environments and a dense KKT reference

/// One body of the KKT system in "joint space": `M ẍ + (contact) = h`, and the spatial
/// acceleration of the contacting body at P is `J ẍ + bias`.
struct JointSpace {
    m: DMatrix<f64>,
    h: DVector<f64>,
    j: DMatrix<f64>,
    bias: Vec6,
}

/// The environments of the tests at random states, with their joint-space description at P.
fn environments(r: &mut ChaCha8Rng, p: &Vector3<f64>) -> Vec<(&'static str, Environment, Vec<f64>, Vec<f64>)> {
    let g = Vector3::new(0.3, -0.2, -9.81);
    let body = RigidBody::new(2.5, Vector3::new(0.02, -0.01, 0.03), Matrix3::new(0.05, 0.004, -0.002, 0.004, 0.04, 0.001, -0.002, 0.001, 0.03)).unwrap();
    let free_pose = SE3::from_xyz_rpy((p + v3(r, 0.1)).into(), v3(r, 3.0).into());
    let (mech, _) = random_model(r, 4);
    let n = mech.dof();
    let stiffness: Vec<f64> = (0..n).map(|_| r.random_range(10.0..100.0)).collect();
    let rest = random_vec(r, n, 0.5);
    let passive = PassiveMechanism::new(mech, stiffness, rest, Some((0..n).map(|_| r.random_range(0.1..2.0)).collect())).unwrap();
    vec![
        ("fixed", Environment::Fixed { pose: rand_pose(r) }, vec![], vec![]),
        ("free body", Environment::FreeBody { body, gravity: g }, Environment::free_body_state(&free_pose), v6(r, 1.0).as_slice().to_vec()),
        ("passive", Environment::Passive(passive), random_vec(r, n, 1.0), random_vec(r, n, 1.0)),
    ]
}

fn env_joint_space(env: &Environment, q: &[f64], v: &[f64], p: &Vector3<f64>) -> JointSpace {
    match env {
        Environment::Fixed { .. } => JointSpace { m: DMatrix::zeros(0, 0), h: DVector::zeros(0), j: DMatrix::zeros(6, 0), bias: Vec6::zeros() },
        Environment::FreeBody { body, gravity } => {
            // Unknown: the spatial acceleration at P. I_P a = f_g − v ×_f I_P v + fᶜ.
            let mut d = env.new_data();
            let pose = env.body_pose(&mut d, q);
            let ip = body.inertia_at(&pose, p);
            let w = Vector3::new(v[3], v[4], v[5]);
            let vp = vec6(&(Vector3::new(v[0], v[1], v[2]) + w.cross(&(p - pose.translation))), &w);
            let world = body.inertia().transformed(&pose);
            let fg = vec6(&(gravity * world.mass), &((world.com - p) * world.mass).cross(gravity));
            let h = fg - cross_force(&vp, &(ip * vp));
            JointSpace { m: DMatrix::from_column_slice(6, 6, ip.as_slice()), h: DVector::from_column_slice(h.as_slice()), j: DMatrix::identity(6, 6), bias: Vec6::zeros() }
        }
        Environment::Passive(mech) => {
            let model = mech.model();
            let n = model.dof();
            let mut d = Data::new(model);
            let m = crba(model, &mut d, q).clone();
            let c = nonlinear_effects(model, &mut d, q, v).clone();
            let mut tau_p = vec![0.0; n];
            mech.passive_torques(q, v, &mut tau_p);
            let je = tool_jacobian(model, &mut d, q).clone();
            let x = shift(&(p - d.tool_pose.translation));
            let bias = x * jdot_qdot_spatial(model, &mut d, q, v);
            let j = DMatrix::from_column_slice(6, 6, x.as_slice()) * je;
            JointSpace { m, h: DVector::from_column_slice(&tau_p) - c, j, bias }
        }
    }
}

/// `[[M_r, 0, J_rᵀT₂], [0, M_e, −J_eᵀT₂], [T₂ᵀJ_r, −T₂ᵀJ_e, 0]] [ẍ_r; ẍ_e; λ] =
///  [h_r; h_e; T₂ᵀ(Ṡᶜα − bias_r + bias_e)]`, dense LU. Returns (ẍ_r, ẍ_e, fᶜ = T₂ λ).
fn kkt(rb: &JointSpace, eb: &JointSpace, t2: &Subspace, sdot_alpha: &Vec6) -> (DVector<f64>, DVector<f64>, Vec6) {
    let (nr, ne, d) = (rb.m.nrows(), eb.m.nrows(), t2.cols());
    let t2m = DMatrix::from_column_slice(6, d, t2.matrix().as_slice());
    let ar = t2m.transpose() * &rb.j;
    let ae = t2m.transpose() * &eb.j;
    let size = nr + ne + d;
    let mut k = DMatrix::zeros(size, size);
    k.view_mut((0, 0), (nr, nr)).copy_from(&rb.m);
    k.view_mut((nr, nr), (ne, ne)).copy_from(&eb.m);
    k.view_mut((0, nr + ne), (nr, d)).copy_from(&ar.transpose());
    k.view_mut((nr, nr + ne), (ne, d)).copy_from(&(-ae.transpose()));
    k.view_mut((nr + ne, 0), (d, nr)).copy_from(&ar);
    k.view_mut((nr + ne, nr), (d, ne)).copy_from(&(-&ae));
    let mut rhs = DVector::zeros(size);
    rhs.rows_mut(0, nr).copy_from(&rb.h);
    rhs.rows_mut(nr, ne).copy_from(&eb.h);
    let c = t2m.transpose() * DVector::from_column_slice((sdot_alpha - rb.bias + eb.bias).as_slice());
    rhs.rows_mut(nr + ne, d).copy_from(&c);
    let x = if size > 0 { k.lu().solve(&rhs).expect("KKT system is nonsingular") } else { rhs };
    let lambda = x.rows(nr + ne, d).into_owned();
    let fc = Vec6::from_column_slice((t2m * lambda).as_slice());
    (x.rows(0, nr).into_owned(), x.rows(nr, ne).into_owned(), fc)
}

/// A contact frame through P on the environment's contact body, and the robot's velocity made
/// consistent with the contact (`T₂ᵀ(vʳ − vᵉ) = 0`, minimum-norm change of q̇).
fn consistent(arm: &mut Arm, env: &Environment, qe: &[f64], ve: &[f64], kind: ContactKind, r: &mut ChaCha8Rng) -> (Contact, RobotTerms) {
    let terms = arm_terms(&arm.model, &mut arm.data, &arm.q, &arm.qd).unwrap();
    let mut ed = env.new_data();
    let body = env.body_pose(&mut ed, qe);
    let c_world = SE3::new(SE3::from_xyz_rpy([0.0; 3], v3(r, 3.0).into()).rotation, terms.pose.translation);
    let contact = Contact::new(kind, body.inverse() * c_world).unwrap();
    env.terms(&mut ed, qe, ve, &terms.pose.translation).unwrap();
    let geom = contact.geometry(&ed.body_pose);
    let d = geom.t2.cols();
    let t2 = DMatrix::from_column_slice(6, d, geom.t2.matrix().as_slice());
    let a = t2.transpose() * &arm.data.jacobian;
    let c = t2.transpose() * DVector::from_column_slice((terms.v - ed.v).as_slice());
    if d > 0 {
        let y = (&a * a.transpose()).lu().solve(&c).unwrap();
        let dq = a.transpose() * y;
        for i in 0..arm.qd.len() {
            arm.qd[i] -= dq[i];
        }
    }
    let terms = arm_terms(&arm.model, &mut arm.data, &arm.q, &arm.qd).unwrap();
    (contact, terms)
}

#[test]
fn eq12_matches_a_dense_kkt_solve() {
    let mut r = rng(21);
    let mut worst = 0.0f64;
    for mut arm in arms(&mut r) {
        let n = arm.model.dof();
        for (kname, kind) in [("point", ContactKind::Point), ("face", ContactKind::Face)].into_iter().chain(contact_kinds(&mut r).into_iter().skip(2).map(|(_, k)| ("custom", k))) {
            let p0 = arm_terms(&arm.model, &mut arm.data, &arm.q, &arm.qd).unwrap().pose.translation;
            for (ename, env, qe, ve) in environments(&mut r, &p0) {
                let (contact, terms) = consistent(&mut arm, &env, &qe, &ve, kind.clone(), &mut r);
                let p = terms.pose.translation;
                let mut ed = env.new_data();
                env.terms(&mut ed, &qe, &ve, &p).unwrap();
                let geom = contact.geometry(&ed.body_pose);
                let sa = contact.sdot_alpha(&geom, &terms.v, &ed.v);
                let cb = ChangeOfBasis::from(&terms.phi, &geom.sc, Some(&geom.t2)).unwrap();
                let f_r = v6(&mut r, 20.0);
                let sol = contact_dynamics(&cb, &terms.phi, &terms.b, &f_r, &ed.phi, &ed.b, &sa).unwrap();
                // The arm applies τ = Jᵀ fʳ + N τ₀ (N τ₀ must not matter).
                let tau0 = random_vec(&mut r, n, 5.0);
                let mut tau = vec![0.0; n];
                arm_torque(&arm.model, &mut arm.data, &f_r, Some(&tau0), &mut tau);
                let rb = JointSpace {
                    m: arm.data.mass.clone(),
                    h: DVector::from_column_slice(&tau) - &arm.data.nle,
                    j: arm.data.jacobian.clone(),
                    bias: jdot_qdot_spatial(&arm.model, &mut Data::new(&arm.model), &arm.q, &arm.qd),
                };
                let eb = env_joint_space(&env, &qe, &ve, &p);
                let (qdd_r, qdd_e, fc) = kkt(&rb, &eb, &geom.t2, &sa);
                let what = format!("{kname} on {ename} (n = {n}, d = {})", cb.d());
                let scale = fc.abs().max().max(1.0);
                let err = (sol.fc - fc).abs().max() / scale;
                worst = worst.max(err);
                assert!(err < 1e-9, "{what}: fᶜ error {err:.3e} (|fᶜ| = {scale:.3e})");
                // Both bodies' accelerations, and the joint accelerations of the arm and the mechanism.
                let a_r = Vec6::from_column_slice((&rb.j * &qdd_r).as_slice()) + rb.bias;
                assert_close(&format!("{what}: aʳ"), sol.a_r.as_slice(), a_r.as_slice(), 1e-9);
                let a_e = Vec6::from_column_slice((&eb.j * &qdd_e).as_slice()) + eb.bias;
                if eb.m.nrows() > 0 {
                    assert_close(&format!("{what}: aᵉ"), sol.a_e.as_slice(), a_e.as_slice(), 1e-9);
                }
                let mut qdd = vec![0.0; n];
                arm_terms(&arm.model, &mut arm.data, &arm.q, &arm.qd).unwrap();
                arm_acceleration(&arm.model, &mut arm.data, &tau, &sol.fc, &mut qdd);
                assert_close(&format!("{what}: q̈ʳ"), &qdd, qdd_r.as_slice(), 1e-9);
                let (nqe, nve) = env.state_len();
                let (mut qdot, mut vdot) = (vec![0.0; nqe], vec![0.0; nve]);
                env.derivative(&mut ed, &qe, &ve, &sol.fc, &mut qdot, &mut vdot);
                if let Environment::Passive(_) = env {
                    assert_close(&format!("{what}: q̈ₑ"), &vdot, qdd_e.as_slice(), 1e-9);
                }
                // Eq. (4) and (8): Sᶜᵀ fᶜ = 0, f₁ᶜ = 0.
                assert!((geom.sc.matrix().transpose() * sol.fc).abs().max() < 1e-12 * scale);
                assert!(cb.force_coords(&sol.fc).rows(0, cb.freedoms()).abs().max() < 1e-11 * scale);
            }
        }
    }
    println!("eq. (12) vs dense KKT: worst relative fᶜ error {worst:.2e}");
}

/// The free body's rates: its spatial acceleration at P converted to `[ö; ω̇]` and back.
#[test]
fn free_body_rates_match_newton_euler() {
    let mut r = rng(22);
    let g = Vector3::new(0.0, 0.0, -9.81);
    let body = RigidBody::new(1.7, Vector3::new(0.05, 0.0, -0.02), Matrix3::new(0.02, 0.001, 0.0, 0.001, 0.03, 0.002, 0.0, 0.002, 0.025)).unwrap();
    let env = Environment::FreeBody { body, gravity: g };
    for _ in 0..STATES {
        let pose = rand_pose(&mut r);
        let qe = Environment::free_body_state(&pose);
        let ve = v6(&mut r, 2.0);
        let p = v3(&mut r, 0.5);
        let mut ed = env.new_data();
        env.terms(&mut ed, &qe, ve.as_slice(), &p).unwrap();
        let fc = v6(&mut r, 10.0);
        let (mut qdot, mut vdot) = (vec![0.0; 7], vec![0.0; 6]);
        env.derivative(&mut ed, &qe, ve.as_slice(), &fc, &mut qdot, &mut vdot);
        // Newton–Euler about the centre of mass, classical: m c̈ = m g + f, K ω̇ + ω × K ω = n_c.
        let world = body.inertia().transformed(&pose);
        let (o, w) = (pose.translation, Vector3::new(ve[3], ve[4], ve[5]));
        let c = world.com;
        let f = Vector3::new(fc[0], fc[1], fc[2]);
        let n_c = Vector3::new(fc[3], fc[4], fc[5]) + (p - c).cross(&f);
        let wdot = world.inertia_com.try_inverse().unwrap() * (n_c - w.cross(&(world.inertia_com * w)));
        let cdd = g + f / world.mass;
        // ö = c̈ − ω̇ × (c − o) − ω × (ω × (c − o)).
        let odd = cdd - wdot.cross(&(c - o)) - w.cross(&w.cross(&(c - o)));
        assert_close("ω̇", &vdot[3..], wdot.as_slice(), 1e-11);
        assert_close("ö", &vdot[..3], odd.as_slice(), 1e-11);
        assert_close("ȯ", &qdot[..3], &ve.as_slice()[..3], 0.0);
    }
}

// ---------------------------------------------------------------------------------------------
// Closed loop, eqs. (14)–(15)

/// For one robot body at P: the closed loop for three environments; returns the f₂ᶜ of each.
fn closed_loop_checks(label: &str, terms: &RobotTerms, r: &mut ChaCha8Rng, worst: &mut f64) {
    let p = terms.pose.translation;
    for kind in [ContactKind::Point, ContactKind::Face] {
        let u_m = v6(r, 2.0);
        let u_f = v6(r, 10.0);
        let mut f2s: Vec<(&str, Vec6)> = Vec::new();
        let c_world = SE3::new(SE3::from_xyz_rpy([0.0; 3], v3(r, 3.0).into()).rotation, p);
        for (ename, env, qe, ve) in environments(r, &p) {
            let mut ed = env.new_data();
            env.terms(&mut ed, &qe, &ve, &p).unwrap();
            // The same world contact frame for every environment.
            let contact = Contact::new(kind.clone(), ed.body_pose.inverse() * c_world).unwrap();
            let geom = contact.geometry(&ed.body_pose);
            let sa = contact.sdot_alpha(&geom, &terms.v, &ed.v);
            let cb = ChangeOfBasis::from(&terms.phi, &geom.sc, Some(&geom.t2)).unwrap();
            let (k, d) = (cb.freedoms(), cb.d());
            let f_r = hybrid_force(&cb, &terms.b, &u_m, &u_f);
            let sol = contact_dynamics(&cb, &terms.phi, &terms.b, &f_r, &ed.phi, &ed.b, &sa).unwrap();
            let a = cb.motion_coords(&sol.a_r);
            let what = format!("{label}, {kind:?} on {ename}");
            // (14) a₁ʳ = u_m.
            let e14 = (a.rows(0, k) - u_m.rows(0, k)).abs().max() / u_m.abs().max();
            // (15) f₂ᶜ + Φ₂₂ʳ⁻¹ a₂ʳ = u_f.
            let mut a2 = Vec6::zeros();
            a2.rows_mut(0, d).copy_from(&a.rows(k, d));
            let lhs = sol.f2c + cb.phi22_solve(&a2);
            let e15 = (lhs.rows(0, d) - u_f.rows(0, d)).abs().max() / u_f.abs().max();
            *worst = worst.max(e14).max(e15);
            assert!(e14 < 1e-9, "{what}: eq. (14) error {e14:.3e}");
            assert!(e15 < 1e-9, "{what}: eq. (15) error {e15:.3e}");
            f2s.push((ename, sol.f2c));
        }
        // f₂ᶜ alone depends on the environment.
        for i in 0..f2s.len() {
            for j in i + 1..f2s.len() {
                let diff = (f2s[i].1 - f2s[j].1).abs().max();
                assert!(diff > 1e-3 * f2s[i].1.abs().max(), "{label}: f₂ᶜ equal on {} and {}", f2s[i].0, f2s[j].0);
            }
        }
        println!("{label}, {kind:?}: f₂ᶜ[0] = {}", f2s.iter().map(|(n, f)| format!("{n} {:.4}", f[0])).collect::<Vec<_>>().join(", "));
    }
}

#[test]
fn closed_loop_is_independent_of_the_environment_for_a_rigid_arm() {
    let mut r = rng(31);
    let mut worst = 0.0;
    for mut arm in arms(&mut r) {
        let terms = arm_terms(&arm.model, &mut arm.data, &arm.q, &arm.qd).unwrap();
        closed_loop_checks(&format!("arm n = {}", arm.model.dof()), &terms, &mut r, &mut worst);
    }
    println!("rigid arm: worst relative error of eqs. (14)-(15) {worst:.2e}");
}

fn wrist(r: &mut ChaCha8Rng) -> CompliantWrist {
    let body = RigidBody::new(0.8, Vector3::new(0.0, 0.01, -0.03), Matrix3::new(2e-3, 1e-4, 0.0, 1e-4, 2.5e-3, 0.0, 0.0, 0.0, 1.5e-3)).unwrap();
    let mut k = Matrix6::from_diagonal(&Vec6::new(3e4, 3e4, 5e4, 300.0, 300.0, 200.0));
    k[(0, 4)] = 50.0;
    k[(4, 0)] = 50.0;
    let _ = r;
    CompliantWrist { body, stiffness: k, damping: k * 0.01, rest: SE3::from_xyz_rpy([0.0, 0.0, 0.05], [0.0, 0.0, 0.3]), gravity: Vector3::new(0.0, 0.0, -9.81) }
}

#[test]
fn closed_loop_is_independent_of_the_environment_for_a_compliant_wrist() {
    let mut r = rng(32);
    let w = wrist(&mut r);
    let mut worst = 0.0;
    for i in 0..STATES {
        let pose = rand_pose(&mut r);
        let twist = v6(&mut r, 1.0);
        let terms = w.terms(&pose, &twist);
        // Φʳ is the end effector's inverse spatial inertia at its origin.
        let ip = w.body.inertia_at(&pose, &pose.translation);
        assert!((terms.phi * ip - Matrix6::identity()).abs().max() < 1e-11);
        closed_loop_checks(&format!("wrist state {i}"), &terms, &mut r, &mut worst);
    }
    println!("compliant wrist: worst relative error of eqs. (14)-(15) {worst:.2e}");
}

#[test]
fn compliant_wrist_spring_and_flange_target() {
    let mut r = rng(33);
    let w = wrist(&mut r);
    for _ in 0..STATES {
        let ee = rand_pose(&mut r);
        let f_cmd = v6(&mut r, 20.0);
        let flange = w.flange_target(&f_cmd, &ee);
        // At rest (equal twists) the spring transmits exactly the commanded wrench.
        let twist = v6(&mut r, 0.5);
        let wf = Vector3::new(twist[3], twist[4], twist[5]);
        // Flange twist giving the rest frame's origin the end effector's velocity (no damping force).
        let rest = flange * w.rest;
        let vf = vec6(&(Vector3::new(twist[0], twist[1], twist[2]) - wf.cross(&(rest.translation - flange.translation))), &wf);
        let f = w.wrench(&flange, &vf, &ee, &twist);
        assert_close("spring wrench", f.as_slice(), f_cmd.as_slice(), 1e-9);
    }
}

// ---------------------------------------------------------------------------------------------
// Ṡᶜα by finite differences

/// `g(t) = nᵀ(p_r(t) − p_C(t))` for the robot point on the environment's plane, along
/// `q(t) = q + q̇ t + ½ q̈ t²` for both mechanisms: `ġ = −T₂ᵀ(vʳ − vᵉ)` exactly, so
/// `g̈ = −T₂ᵀ(aʳ − aᵉ − Ṡᶜα)` with `T₂ = [−n; 0]`.
#[test]
fn sdot_alpha_matches_finite_differences_of_the_contact_distance() {
    let mut r = rng(41);
    let mut worst = 0.0f64;
    for mut arm in arms(&mut r) {
        let n = arm.model.dof();
        let p0 = arm_terms(&arm.model, &mut arm.data, &arm.q, &arm.qd).unwrap().pose.translation;
        let envs = environments(&mut r, &p0);
        let (_, env, qe, ve) = &envs[2];
        for kind in [ContactKind::Point, ContactKind::Face] {
            let (contact, terms) = consistent(&mut arm, env, qe, ve, kind.clone(), &mut r);
            let ne = qe.len();
            let (qdd, qdde) = (random_vec(&mut r, n, 2.0), random_vec(&mut r, ne, 2.0));
            let mut ed = env.new_data();
            env.terms(&mut ed, qe, ve, &terms.pose.translation).unwrap();
            let geom = contact.geometry(&ed.body_pose);
            let sa = contact.sdot_alpha(&geom, &terms.v, &ed.v);
            let rb_bias = jdot_qdot_spatial(&arm.model, &mut Data::new(&arm.model), &arm.q, &arm.qd);
            let a_r = Vec6::from_column_slice((&arm.data.jacobian * DVector::from_column_slice(&qdd)).as_slice()) + rb_bias;
            let eb = env_joint_space(env, qe, ve, &terms.pose.translation);
            let a_e = Vec6::from_column_slice((&eb.j * DVector::from_column_slice(&qdde)).as_slice()) + eb.bias;
            let predicted = -(geom.t2.column(0).dot(&(a_r - a_e - sa)));
            let gap = |t: f64| {
                let q: Vec<f64> = (0..n).map(|i| arm.q[i] + arm.qd[i] * t + 0.5 * qdd[i] * t * t).collect();
                let qe_t: Vec<f64> = (0..ne).map(|i| qe[i] + ve[i] * t + 0.5 * qdde[i] * t * t).collect();
                let mut d = Data::new(&arm.model);
                tool_jacobian(&arm.model, &mut d, &q);
                let mut edt = env.new_data();
                let body = env.body_pose(&mut edt, &qe_t);
                let c = body * *contact.surface();
                c.rotation.column(2).dot(&(d.tool_pose.translation - c.translation))
            };
            let h = 1e-4;
            let fd = (gap(h) - 2.0 * gap(0.0) + gap(-h)) / (h * h);
            let err = (fd - predicted).abs() / predicted.abs().max(1.0);
            worst = worst.max(err);
            assert!(err < 1e-5, "{kind:?}: g̈ by finite differences {fd:.9} vs {predicted:.9}");
            // Without the moving-point correction, the point contact would be off.
            let dv = terms.v - ed.v;
            let naive = chaindyn::spatial::cross_motion(&ed.v, &(geom.sc.padded() * geom.sc.padded().tr_mul(&dv)));
            let naive_pred = -(geom.t2.column(0).dot(&(a_r - a_e - naive)));
            if kind == ContactKind::Point {
                assert!((naive_pred - fd).abs() > 1e3 * (fd - predicted).abs(), "the correction term matters for a sliding, rolling point");
            } else {
                // For the face, T₂ᵀ of the correction vanishes.
                let corr = (geom.t2.padded().tr_mul(&(sa - naive))).abs().max();
                assert!(corr < 1e-12 * sa.abs().max().max(1.0), "face: T₂ᵀ(correction) = {corr:.3e}");
            }
        }
    }
    println!("Ṡᶜα vs finite differences: worst relative error {worst:.2e}");
}


// ---------------------------------------------------------------------------------------------
// Trajectories on the surface (MotionFrame::Surface) and the constraint-motion feedforward

/// `c = relative_acceleration_bias(vʳ, vᵉ)`: `R_s p̈_rel = lin(aʳ − aᵉ + c)` and
/// `R_s ω̇_rel = ang(aʳ − aᵉ + c)` for the robot's point and frame relative to a frame fixed in
/// the environment body, by finite differences along `q(t) = q + q̇ t + ½ q̈ t²` (both
/// mechanisms, any velocities: a kinematic identity), on a fixed frame and a passive mechanism.
#[test]
fn relative_acceleration_bias_matches_finite_differences() {
    let mut r = rng(43);
    let mut worst = 0.0f64;
    for arm in arms(&mut r) {
        let n = arm.model.dof();
        let mut d0 = Data::new(&arm.model);
        tool_jacobian(&arm.model, &mut d0, &arm.q);
        let p0 = d0.tool_pose.translation;
        // (The free body's configuration is a quaternion: q(t) would not be its motion.)
        for (name, env, qe, ve) in environments(&mut r, &p0).into_iter().filter(|e| e.0 != "free body") {
            let ne = qe.len();
            let frame_in_body = rand_pose(&mut r);
            let (qdd, qdde) = (random_vec(&mut r, n, 2.0), random_vec(&mut r, ne, 2.0));
            // Robot and environment at time t: pose/frame and twists at the robot's point.
            let at = |t: f64| {
                let q: Vec<f64> = (0..n).map(|i| arm.q[i] + arm.qd[i] * t + 0.5 * qdd[i] * t * t).collect();
                let qd: Vec<f64> = (0..n).map(|i| arm.qd[i] + qdd[i] * t).collect();
                let qe_t: Vec<f64> = (0..ne).map(|i| qe[i] + ve[i] * t + 0.5 * qdde[i] * t * t).collect();
                let ve_t: Vec<f64> = (0..ne).map(|i| ve[i] + qdde[i] * t).collect();
                let mut d = Data::new(&arm.model);
                tool_jacobian(&arm.model, &mut d, &q);
                let v_r = Vec6::from_column_slice((&d.jacobian * DVector::from_column_slice(&qd)).as_slice());
                let mut ed = env.new_data();
                let body = env.body_pose(&mut ed, &qe_t);
                let s = body * frame_in_body;
                let eb = env_joint_space(&env, &qe_t, &ve_t, &d.tool_pose.translation);
                let v_e = Vec6::from_column_slice((&eb.j * DVector::from_column_slice(&ve_t)).as_slice());
                (d.tool_pose, v_r, s, v_e, q, qd, qe_t, ve_t)
            };
            let (pose, v_r, s, v_e, ..) = at(0.0);
            let rs = s.rotation;
            let p_rel = |t: f64| {
                let (pose, _, s, ..) = at(t);
                s.rotation.transpose() * (pose.translation - s.translation)
            };
            let w_rel = |t: f64| {
                let (_, v_r, s, v_e, ..) = at(t);
                s.rotation.transpose() * (Vector3::new(v_r[3], v_r[4], v_r[5]) - Vector3::new(v_e[3], v_e[4], v_e[5]))
            };
            let h = 1e-4;
            let pdd = (p_rel(h) - p_rel(0.0) * 2.0 + p_rel(-h)) / (h * h);
            let wd = (w_rel(h) - w_rel(-h)) / (2.0 * h);
            let fd = vec6(&(rs * pdd), &(rs * wd));
            // Spatial accelerations at P.
            let a_r = Vec6::from_column_slice((&d0.jacobian * DVector::from_column_slice(&qdd)).as_slice()) + jdot_qdot_spatial(&arm.model, &mut Data::new(&arm.model), &arm.q, &arm.qd);
            let eb = env_joint_space(&env, &qe, &ve, &pose.translation);
            let a_e = Vec6::from_column_slice((&eb.j * DVector::from_column_slice(&qdde)).as_slice()) + eb.bias;
            let predicted = a_r - a_e + relative_acceleration_bias(&v_r, &v_e);
            let err = (fd - predicted).abs().max() / predicted.abs().max().max(1.0);
            worst = worst.max(err);
            assert!(err < 1e-6, "{name}: relative acceleration by finite differences {fd:?} vs {predicted:?}");
        }
    }
    println!("relative acceleration bias c vs finite differences: worst relative error {worst:.2e}");
}

/// The Surface-frame motion channel at consistent random states, for three environments and
/// both contact kinds: with the constraint-motion feedforward fed the true `f₂ᶜ` (which does not
/// depend on `u_m`: the same with and without it), the relative motion within the freedoms is
/// `α̇ = S₁ᵀ (aʳ − aᵉ + c) = α̇_des − S₁ᵀ aᵉ` to 1e-9, `α̇_des` the PD of the trajectory on the
/// surface; without the feedforward the residual is `T₁ᵀ aᵉ`, which is not.
#[test]
fn surface_frame_motion_with_the_feedforward_leaves_only_the_environments_own_freedom_motion() {
    let mut r = rng(47);
    let (mut worst, mut worst_no_ff_residual) = (0.0f64, 0.0f64);
    for mut arm in arms(&mut r) {
        let p0 = arm_terms(&arm.model, &mut arm.data, &arm.q, &arm.qd).unwrap().pose.translation;
        for (name, env, qe, ve) in environments(&mut r, &p0) {
            for kind in [ContactKind::Point, ContactKind::Face] {
                let (contact, terms) = consistent(&mut arm, &env, &qe, &ve, kind.clone(), &mut r);
                let mut ed = env.new_data();
                env.terms(&mut ed, &qe, &ve, &terms.pose.translation).unwrap();
                let geom = contact.geometry(&ed.body_pose);
                let sa = contact.sdot_alpha(&geom, &terms.v, &ed.v);
                let cb = ChangeOfBasis::from(&terms.phi, &geom.sc, Some(&geom.t2)).unwrap();
                let (k, d) = (cb.freedoms(), cb.d());
                // A circle on the surface through a point near P, at a random phase.
                let rel = geom.frame.inverse() * terms.pose;
                let circle = Circle { center: rel.translation + Vector3::new(0.01, -0.02, 0.0), axis: Vector3::z(), u: Vector3::x(), radius: 0.03, period: 2.0, rotation: SE3::from_xyz_rpy([0.0; 3], [0.0, 0.0, 0.2]).rotation * rel.rotation };
                let gains = HybridGains { kp: 300.0, kd: 35.0, kp_rot: 200.0, kd_rot: 28.0, ki_force: 0.0 };
                let f2 = [10.0, 0.3, -0.2];
                let t = 0.37;
                let plain = HybridController::new(circle, ForceProfile::constant(&f2[..d]), gains).in_frame(MotionFrame::Surface);
                let out0 = plain.control_moving(t, &terms, &geom, &ed.v, &cb);
                let sol0 = contact_dynamics(&cb, &terms.phi, &terms.b, &out0.f_r, &ed.phi, &ed.b, &sa).unwrap();
                let mut ff = plain.clone().with_constraint_feedforward(true).unwrap();
                ff.update_integral(t, 0.0, &sol0.f2c, d);
                let out = ff.control_moving(t, &terms, &geom, &ed.v, &cb);
                let sol = contact_dynamics(&cb, &terms.phi, &terms.b, &out.f_r, &ed.phi, &ed.b, &sa).unwrap();
                let what = format!("{name}, {kind:?}");
                let df2 = (sol.f2c - sol0.f2c).abs().max();
                assert!(df2 < 1e-9 * sol0.f2c.abs().max().max(1.0), "{what}: f₂ᶜ changed with u_m by {df2:.3e}");
                // α̇_des from the spec: the PD on the pose relative to C, in C's axes.
                let target = circle.sample(t);
                let rs = geom.frame.rotation;
                let (p_rel, r_rel) = (rel.translation, rel.rotation);
                let dv = terms.v - ed.v;
                let v_rel = vec6(&(rs.transpose() * Vector3::new(dv[0], dv[1], dv[2])), &(rs.transpose() * Vector3::new(dv[3], dv[4], dv[5])));
                let e = vec6(&(target.pose.translation - p_rel), &chaindyn::spatial::log3(&(target.pose.rotation * r_rel.transpose())));
                let ed_ = target.twist - v_rel;
                let a = target.acc + vec6(&(Vector3::new(e[0], e[1], e[2]) * gains.kp + Vector3::new(ed_[0], ed_[1], ed_[2]) * gains.kd), &(Vector3::new(e[3], e[4], e[5]) * gains.kp_rot + Vector3::new(ed_[3], ed_[4], ed_[5]) * gains.kd_rot));
                let a_w = vec6(&(rs * Vector3::new(a[0], a[1], a[2])), &(rs * Vector3::new(a[3], a[4], a[5])));
                let s1 = geom.sc.padded();
                let alpha_dot_des = s1.tr_mul(&a_w);
                let c = relative_acceleration_bias(&terms.v, &ed.v);
                let alpha_dot = s1.tr_mul(&(sol.a_r - sol.a_e + c));
                // The relative acceleration lies within the freedoms (the contact keeps it there).
                let off = geom.t2.padded().tr_mul(&(sol.a_r - sol.a_e + c)).abs().max();
                let scale = alpha_dot_des.abs().max().max(1.0);
                assert!(off < 1e-9 * scale, "{what}: T₂ᵀ(aʳ − aᵉ + c) = {off:.3e}");
                let residual = (alpha_dot + s1.tr_mul(&sol.a_e) - alpha_dot_des).rows(0, k).abs().max() / scale;
                worst = worst.max(residual);
                assert!(residual < 1e-9, "{what}: α̇ + S₁ᵀaᵉ − α̇_des = {residual:.3e}");
                // Without the feedforward: α̇ = α̇_des − T₁ᵀ aᵉ.
                let alpha_dot0 = s1.tr_mul(&(sol0.a_r - sol0.a_e + c));
                let t1ae = cb.t1().tr_mul(&sol0.a_e);
                let r0 = (0..k).map(|j| (alpha_dot0[j] + t1ae[j] - alpha_dot_des[j]).abs()).fold(0.0, f64::max) / scale;
                assert!(r0 < 1e-9, "{what}: without the feedforward α̇ + T₁ᵀaᵉ − α̇_des = {r0:.3e}");
                if name != "fixed" {
                    let diff = (0..k).map(|j| (t1ae[j] - s1.column(j).dot(&sol0.a_e)).abs()).fold(0.0, f64::max);
                    worst_no_ff_residual = worst_no_ff_residual.max(diff / scale);
                }
            }
        }
    }
    assert!(worst_no_ff_residual > 1e-3, "the feedforward changes the relative motion (T₁ᵀaᵉ ≠ S₁ᵀaᵉ): {worst_no_ff_residual:.3e}");
    println!("Surface frame: worst relative residual with the feedforward {worst:.2e}; |T₁ᵀaᵉ − S₁ᵀaᵉ| up to {worst_no_ff_residual:.2e} of α̇_des");
}

// ---------------------------------------------------------------------------------------------
// Simulation


/// Tangential error norm, yaw error, normal-force error of a run.
fn task_errors(rec: &ContactRecord) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let tan = rec.motion_error.iter().map(|e| (e[0] * e[0] + e[1] * e[1]).sqrt()).collect();
    let yaw = rec.motion_error.iter().map(|e| e[2]).collect();
    let force = rec.force_error.iter().map(|e| e[0]).collect();
    (tan, yaw, force)
}

/// Runs the task and returns (tangential rms, tangential max, normal-force error max).
fn run_task(motion: Motion, label: &str, mass: f64, stiff: f64, moving: bool) -> (f64, f64, f64) {
    let dt = 1e-3;
    let steps = (task::PERIOD / dt).round() as usize;
    let label = &format!("{label} ({})", motion.name());
    let mut sim = task::simulation_in(motion.0, motion.1, mass, stiff, ContactKind::Face, dt, moving);
    sim.run(steps as f64 * sim.options().dt).unwrap();
    let rec = sim.record();
    assert_eq!(rec.len(), steps + 1);
    let (tan, yaw, force) = task_errors(rec);
    let (_, t_rms, t_std, t_max) = stats(&tan);
    let (_, y_rms, _, y_max) = stats(&yaw);
    let (f_mean, f_rms, f_std, f_max) = stats(&force);
    let moments: Vec<f64> = rec.force_error.iter().map(|e| e[1].hypot(e[2])).collect();
    let (_, m_rms, _, m_max) = stats(&moments);
    let nqe = rec.nqe;
    let tilt = (0..rec.len()).filter(|_| nqe == 3).map(|k| rec.env_q(k)[1].hypot(rec.env_q(k)[2])).fold(0.0f64, f64::max);
    let lift = (0..rec.len()).filter(|_| nqe == 3).map(|k| rec.env_q(k)[0].abs()).fold(0.0f64, f64::max);
    let drift = rec.drift.iter().cloned().fold(0.0f64, f64::max);
    println!("{label}: tangential error rms {t_rms:.3e} m (std {t_std:.3e}, max {t_max:.3e}); yaw error rms {y_rms:.3e} rad (max {y_max:.3e})");
    println!("{label}: normal-force error mean {f_mean:.3e} N, rms {f_rms:.3e}, std {f_std:.3e}, max {f_max:.3e}; moment error rms {m_rms:.3e} N·m (max {m_max:.3e})");
    println!("{label}: plate lift up to {lift:.3e} m, tilt up to {tilt:.3e} rad; largest constraint drift per step before projection {drift:.3e}");
    assert!(drift < 1e-8, "{label}: drift {drift:.3e}");
    assert!(!rec.separated.iter().any(|&s| s));
    (t_rms, t_max, f_max)
}

/// How the task's circle is tracked: its frame, and the constraint-motion feedforward.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Motion(MotionFrame, bool);

impl Motion {
    const ON_PLATE: Motion = Motion(MotionFrame::Surface, true);
    const ON_PLATE_NO_FF: Motion = Motion(MotionFrame::Surface, false);
    const IN_WORLD: Motion = Motion(MotionFrame::World, false);
    fn name(&self) -> &'static str {
        match (self.0, self.1) {
            (MotionFrame::Surface, true) => "circle on the plate, constraint-motion feedforward",
            (MotionFrame::Surface, false) => "circle on the plate, no feedforward",
            _ => "circle fixed in the world",
        }
    }
}

/// The reference contact task: the circle drawn on the plate (the trajectory in the contact frame)
/// tracked with the constraint-motion feedforward, and for comparison without it and with the
/// circle fixed in the world. Two starts: on the circle with its velocity (the tracking error is
/// then caused only by the environment's motion: on a fixed table it is zero), and at rest (the
/// motion channel's own transient dominates).
#[test]
fn panda_slides_a_circle_on_the_spring_plate_pressing_10_newtons() {
    let all = [Motion::ON_PLATE, Motion::ON_PLATE_NO_FF, Motion::IN_WORLD];
    for motion in all {
        // A fixed table, started on the trajectory: exact tracking (a₁ʳ = u_m exactly).
        let (t_rms, _, f_max) = run_task(motion, "fixed table, on trajectory", 0.0, 1.0, true);
        assert!(t_rms < 1e-9 && f_max < 1e-6, "fixed table: {t_rms:.3e} m, {f_max:.3e} N");
    }
    let mut runs = Vec::new();
    for motion in all {
        for moving in [true, false] {
            let start = if moving { "on trajectory" } else { "from rest" };
            let nominal = run_task(motion, &format!("nominal plate, {start}"), 1.0, 1.0, moving);
            let heavy = run_task(motion, &format!("plate mass ×10, stiffness ×0.1, {start}"), 10.0, 0.1, moving);
            for (t_rms, t_max, f_max) in [nominal, heavy] {
                // Bounds: tangential error below 2 mm (the from-rest transient of the 20 rad/s
                // PD to a 7.9 cm/s start is ~1.5 mm), normal force within 0.5 N of 10 N.
                assert!(t_max < 2e-3 && t_rms > 0.0, "{start}: tangential error {t_max:.3e} m");
                assert!(f_max < 0.5, "{start}: normal-force error {f_max:.3e} N");
            }
            let rms_change = (heavy.0 - nominal.0).abs() / nominal.0;
            let max_change = (heavy.1 - nominal.1).abs() / nominal.1;
            println!(
                "{}, {start}: with the heavier, softer plate the tangential tracking error changes by {:.2} % (rms), {:.2} % (max); rms {:.3e} → {:.3e} m",
                motion.name(),
                100.0 * rms_change,
                100.0 * max_change,
                nominal.0,
                heavy.0
            );
            runs.push((motion, moving, rms_change, max_change, nominal, heavy));
        }
    }
    let find = |m: Motion, moving: bool| *runs.iter().find(|r| r.0 == m && r.1 == moving).unwrap();
    // The check (< 5 %): the circle on the plate, from rest, rms and peak.
    let (_, _, rms, max, ..) = find(Motion::ON_PLATE, false);
    assert!(rms < 0.05 && max < 0.05, "circle on the plate, from rest: tracking error changes by {:.2} % (rms), {:.2} % (max)", 100.0 * rms, 100.0 * max);
    // Started on the circle the error is all environment-made: the feedforward removes most of
    // it, and either way the circle on the plate beats the world-fixed one.
    let on = find(Motion::ON_PLATE, true);
    let no_ff = find(Motion::ON_PLATE_NO_FF, true);
    let world = find(Motion::IN_WORLD, true);
    assert!(on.5 .0 < 0.2 * no_ff.5 .0 && no_ff.5 .0 < world.5 .0, "environment-made rms error, heavy plate: {:.3e} (feedforward) / {:.3e} / {:.3e} (world)", on.5 .0, no_ff.5 .0, world.5 .0);
}

/// A Panda pressing on a fixed table while the commanded force ramps down through zero:
/// `f₂ᶜ = 10 − 20 t` exactly (fixed environment, face contact, no yaw: `a₂ʳ = b₂ᶜ = 0`), so the
/// contact separates at t = 0.5 s, first seen at step 167 with dt = 3 ms (t = 0.501 s).
#[test]
fn separation_is_detected_at_the_right_step() {
    let robot = panda(SE3::identity());
    let pose = SE3::new(task::tool_down(), Vector3::from(task::PLATE));
    let q0 = ik(&robot, &pose, &task::SEED);
    let table = Environment::Fixed { pose: SE3::from_translation(Vector3::from(task::PLATE)) };
    let contact = Contact::new(ContactKind::Face, SE3::identity()).unwrap();
    let force = ForceProfile { start: Vec6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0), rate: Vec6::new(-20.0, 0.0, 0.0, 0.0, 0.0, 0.0) };
    let gains = HybridGains { kp: 400.0, kd: 40.0, kp_rot: 400.0, kd_rot: 40.0, ki_force: 0.0 };
    for on in [OnSeparation::Stop, OnSeparation::ContinueBilateral] {
        let options = ContactSimOptions { dt: 3e-3, on_separation: on, posture: Some(Posture { q_rest: q0.clone(), kp: 20.0, kd: 5.0 }), ..Default::default() };
        let controller = HybridController::new(pose, force, gains);
        let mut sim = ContactSimulation::new(robot.clone(), table.clone(), contact.clone(), controller, options, &q0, &[0.0; 7], &[], &[]).unwrap();
        let result = sim.run(300 as f64 * sim.options().dt);
        let rec = sim.record();
        for k in 0..rec.len() {
            assert!((rec.f2c[k][0] - (10.0 - 20.0 * rec.t[k])).abs() < 1e-9, "step {k}: f₂ᶜ = {}", rec.f2c[k][0]);
            assert_eq!(rec.separated[k], k >= 167, "step {k}");
        }
        match on {
            OnSeparation::Stop => {
                let err = result.unwrap_err();
                println!("{err}");
                match err {
                    ContactSimError::Separation { step, time, force } => {
                        assert_eq!(step, 167);
                        assert!((time - 0.501).abs() < 1e-12 && force < 0.0);
                    }
                    other => panic!("unexpected {other}"),
                }
                assert_eq!(rec.len(), 168, "the record keeps every step up to the separation");
            }
            OnSeparation::ContinueBilateral => {
                result.unwrap();
                assert_eq!(rec.len(), 301);
                assert!(rec.f2c[300][0] < -7.9, "the bilateral contact pulls (f₂ᶜ = −8 N at t = 0.9 s)");
            }
        }
    }
}

/// Without projection, the contact drifts only by the integrator's error: Ṡᶜα (with the
/// moving-point correction for the point contact) is the right constraint acceleration.
#[test]
fn contact_drift_without_projection_is_at_the_integrator_error() {
    for kind in [ContactKind::Point, ContactKind::Face] {
        // The task's initial state, re-created with projection off.
        let mut sim = task::simulation(1.0, 1.0, kind.clone(), 1e-3, true);
        let robot = sim.robot().clone();
        let env = sim.environment().clone();
        let x = sim.state().clone();
        let n = robot.dof();
        let ctrl = sim.controller().clone();
        let options = ContactSimOptions { project: false, posture: Some(Posture { q_rest: x.as_slice()[..n].to_vec(), kp: 20.0, kd: 5.0 }), ..Default::default() };
        let contact = Contact::new(kind.clone(), SE3::identity()).unwrap();
        let xs = x.as_slice();
        sim = ContactSimulation::new(robot, env, contact, ctrl, options, &xs[..n], &xs[n..2 * n], &xs[2 * n..2 * n + 3], &xs[2 * n + 3..]).unwrap();
        sim.run(1000 as f64 * sim.options().dt).unwrap();
        let drift = sim.record().drift.iter().cloned().fold(0.0f64, f64::max);
        println!("{kind:?}: largest position-level contact error after 1 s without projection {drift:.3e}");
        assert!(drift < 1e-9, "{kind:?}: drift {drift:.3e}");
    }
}

/// The checks the front ends used to make themselves now live in the core constructors.
#[test]
fn constructors_refuse_bad_descriptions() {
    let (c, z, x, rot) = (Vector3::zeros(), Vector3::z(), Vector3::x(), Matrix3::identity());
    let ok = Circle::new(c, z * 2.0, x * 3.0, 0.05, 4.0, rot).unwrap();
    assert_eq!((ok.axis, ok.u), (z, x), "axis and u are normalised");
    for (radius, period, what) in [(0.0, 4.0, "radius"), (-1.0, 4.0, "radius"), (f64::NAN, 4.0, "radius"), (0.05, 0.0, "period"), (0.05, f64::INFINITY, "period")] {
        let e = Circle::new(c, z, x, radius, period, rot).unwrap_err();
        assert!(matches!(e, ContactError::NotPositive { what: w, .. } if w == what), "{e}");
        assert!(e.to_string().starts_with(&format!("{what}: expected a finite value > 0")), "{e}");
    }
    assert!(matches!(Circle::new(c, z, z, 0.05, 4.0, rot), Err(ContactError::CircleAxes { .. })));
    assert!(matches!(Circle::new(c, Vector3::zeros(), x, 0.05, 4.0, rot), Err(ContactError::CircleAxes { .. })));
    assert!(matches!(Circle::new(c, z, x + z * 1e-6, 0.05, 4.0, rot), Err(ContactError::CircleAxes { .. })));
    assert!(matches!(Circle::new(c, z, x, 0.05, 4.0, rot * 2.0), Err(ContactError::NotRotation { what: "rotation" })));
    assert!(matches!(Circle::new(c, z, x, 0.05, 4.0, -rot), Err(ContactError::NotRotation { .. })));
    assert!(matches!(Circle::new(Vector3::new(0.0, f64::NAN, 0.0), z, x, 0.05, 4.0, rot), Err(ContactError::NotFinite { what: "center", index: 1, .. })));

    // Compliant wrist: stiffness SPD, damping symmetric PSD, gravity finite.
    let body = RigidBody::new(0.8, Vector3::zeros(), Matrix3::identity() * 1e-3).unwrap();
    let (k, b, g) = (Matrix6::identity() * 1e3, Matrix6::identity(), Vector3::new(0.0, 0.0, -9.81));
    assert!(CompliantWrist::new(body.clone(), k, b, SE3::identity(), g).is_ok());
    assert!(CompliantWrist::new(body.clone(), k, Matrix6::zeros(), SE3::identity(), g).is_ok(), "zero damping is allowed");
    let mut asym = k;
    asym[(0, 1)] = 1.0;
    let mut indefinite = b;
    indefinite[(2, 2)] = -0.5;
    for (stiffness, damping, what) in [(asym, b, "stiffness"), (-k, b, "stiffness"), (Matrix6::zeros(), b, "stiffness"), (k, asym, "damping"), (k, indefinite, "damping")] {
        let e = CompliantWrist::new(body.clone(), stiffness, damping, SE3::identity(), g).unwrap_err();
        assert!(matches!(e, ContactError::WristMatrix { what: w, .. } if w == what), "{e}");
    }
    assert!(matches!(CompliantWrist::new(body, k, b, SE3::identity(), Vector3::new(0.0, f64::NAN, 0.0)), Err(ContactError::NotFinite { what: "gravity", .. })));

    // Passive mechanism: stiffness and damping finite and ≥ 0, rest finite.
    let plate = spring_plate(SE3::identity(), 1.0);
    let n = plate.dof();
    let e = PassiveMechanism::new(plate.clone(), vec![-1.0; n], vec![0.0; n], None).unwrap_err();
    assert_eq!(e, ContactError::Negative { what: "stiffness", index: 0, value: -1.0 });
    assert_eq!(e.to_string(), "stiffness[0]: expected a finite value ≥ 0, got -1");
    let mut d = vec![1.0; n];
    d[n - 1] = f64::NAN;
    assert!(matches!(PassiveMechanism::new(plate.clone(), vec![1.0; n], vec![0.0; n], Some(d)), Err(ContactError::Negative { what: "damping", .. })));
    assert!(matches!(PassiveMechanism::new(plate.clone(), vec![1.0; n], vec![f64::INFINITY; n], None), Err(ContactError::NotFinite { what: "rest", index: 0, .. })));
    assert!(PassiveMechanism::new(plate, vec![0.0; n], vec![0.0; n], Some(vec![0.0; n])).is_ok());

    // The constraint-motion feedforward needs the surface frame.
    let gains = HybridGains { kp: 1.0, kd: 1.0, kp_rot: 1.0, kd_rot: 1.0, ki_force: 0.0 };
    let ctrl = HybridController::new(ok, ForceProfile::constant(&[1.0]), gains);
    assert_eq!(ctrl.clone().with_constraint_feedforward(true).unwrap_err(), ContactError::FeedforwardNeedsSurfaceFrame);
    assert!(!ctrl.clone().with_constraint_feedforward(false).unwrap().constraint_feedforward);
    assert!(ctrl.in_frame(MotionFrame::Surface).with_constraint_feedforward(true).unwrap().constraint_feedforward);
}

/// Every named enum round-trips through its names, and unknown names list the accepted ones.
#[test]
fn enum_names_round_trip() {
    for f in [MotionFrame::World, MotionFrame::Surface] {
        assert_eq!(MotionFrame::from_name(f.name()), Some(f));
    }
    for i in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        assert_eq!(Integrator::parse(i.name()), Ok(i));
    }
    for i in [chaindyn::sim::Integrator::Rk4, chaindyn::sim::Integrator::SemiImplicitEuler] {
        assert_eq!(chaindyn::sim::Integrator::parse(i.name()), Ok(i));
    }
    for o in [OnSeparation::Stop, OnSeparation::ContinueBilateral] {
        assert_eq!(OnSeparation::parse(o.name()), Ok(o));
    }
    use chaindyn::closed_chain::reduction::ReductionKind;
    for k in [ReductionKind::Joints, ReductionKind::Object, ReductionKind::Given] {
        assert_eq!(ReductionKind::parse(k.name()), Ok(k));
    }
    use chaindyn::control::MotionReduction;
    for k in [MotionReduction::Object, MotionReduction::Joints] {
        assert_eq!(MotionReduction::parse(k.name()), Ok(k));
    }
    for k in [ContactKind::Point, ContactKind::Face] {
        assert_eq!(ContactKind::parse(k.name()).as_ref(), Ok(&k));
    }
    assert_eq!(ContactKind::from_name("custom"), None, "a custom contact needs its subspaces");
    assert_eq!(Integrator::NAMES, ["rk4", "euler"]);
    assert_eq!(ReductionKind::NAMES, ["joints", "object", "given"]);
    let e = Integrator::parse("leapfrog").unwrap_err();
    assert_eq!(e.to_string(), "expected \"rk4\" or \"euler\", got \"leapfrog\"");
    assert_eq!(ReductionKind::parse("pseudo").unwrap_err().message('\''), "expected 'joints', 'object' or 'given', got 'pseudo'");
    assert_eq!(Environment::Fixed { pose: SE3::identity() }.name(), "fixed");
    assert_eq!(Environment::NAMES, ["fixed", "free_body", "passive"]);
    assert_eq!(chaindyn::control::Schedule::Constant(0.5).name(), "constant");
    assert_eq!(chaindyn::control::Schedule::NAMES, ["constant", "step", "ramp"]);
}

/// The contact simulator's options: the projection's iteration count is checked at
/// construction (at least 1), and `run` takes a duration, round(duration / dt) steps as the
/// closed chain's (`run(dt)` is one step, after the initial state).
#[test]
fn contact_simulation_checks_its_iterations_and_runs_for_a_duration() {
    let robot = panda(SE3::identity());
    let pose = SE3::new(task::tool_down(), Vector3::from(task::PLATE));
    let q0 = ik(&robot, &pose, &task::SEED);
    let table = Environment::Fixed { pose: SE3::from_translation(Vector3::from(task::PLATE)) };
    let contact = Contact::new(ContactKind::Face, SE3::identity()).unwrap();
    let force = ForceProfile::constant(&[10.0]);
    let gains = HybridGains { kp: 400.0, kd: 40.0, kp_rot: 400.0, kd_rot: 40.0, ki_force: 0.0 };
    let build = |options: ContactSimOptions| ContactSimulation::new(robot.clone(), table.clone(), contact.clone(), HybridController::new(pose, force, gains), options, &q0, &[0.0; 7], &[], &[]);
    let err = build(ContactSimOptions { projection_iterations: 0, ..Default::default() }).err().expect("zero iterations are refused");
    assert!(matches!(err, ContactSimError::Options(ContactSimOptionsError::NotPositive { what: "projection_iterations", .. })), "{err}");
    let max = chaindyn::sim::MAX_PROJECTION_ITERATIONS;
    let err = build(ContactSimOptions { projection_iterations: 1_000_000_000_000, ..Default::default() }).err().expect("a huge count is refused");
    assert!(matches!(err, ContactSimError::Options(ContactSimOptionsError::TooLarge { what: "projection_iterations", value: 1_000_000_000_000, max: m }) if m == max), "{err}");
    // At the bound, a tolerance that cannot be met ends the initial projection quickly.
    let start = std::time::Instant::now();
    let _ = build(ContactSimOptions { projection_iterations: max, projection_tol: 1e-300, ..Default::default() });
    assert!(start.elapsed().as_secs_f64() < 10.0, "{:?}", start.elapsed());
    let dt = 2e-3;
    let mut sim = build(ContactSimOptions { dt, ..Default::default() }).unwrap();
    sim.run(dt).unwrap();
    assert_eq!((sim.steps(), sim.record().len()), (1, 2));
    sim.run(1.4 * dt).unwrap();
    sim.run(1.6 * dt).unwrap();
    sim.run(9.0 * dt).unwrap();
    assert_eq!((sim.steps(), sim.record().len()), (13, 14));
    assert!(matches!(sim.run(f64::NAN), Err(ContactSimError::RunLength(_))));
    assert!(matches!(sim.run(-1.0), Err(ContactSimError::RunLength(_))));
}
