//! The compliant-wrist robot in the contact simulator (the Panda's
//! flange carries an end effector on a 6-axis spring-damper; the end effector is the contacting
//! body), the face tipping over, position projection of custom contacts, and the semi-implicit
//! Euler integrator.

use crate::common;
use chaindyn::contact::*;
use chaindyn::control::hybrid::*;
use chaindyn::sim::contact::*;
use chaindyn::sim::Integrator;
use chaindyn::spatial::Vec6;
use chaindyn::{ContactError, SE3};
use common::*;
use nalgebra::Vector3;


/// Tangential error rms and max, normal-force error max, transmission error max of a run.
struct TaskErrors {
    t_rms: f64,
    t_max: f64,
    f_max: f64,
    transmission: f64,
}

fn report(label: &str, rec: &ContactRecord, drift_bound: f64) -> TaskErrors {
    let tan: Vec<f64> = rec.motion_error.iter().map(|e| e[0].hypot(e[1])).collect();
    let yaw: Vec<f64> = rec.motion_error.iter().map(|e| e[2]).collect();
    let force: Vec<f64> = rec.force_error.iter().map(|e| e[0]).collect();
    let (_, t_rms, t_std, t_max) = stats(&tan);
    let (_, y_rms, _, y_max) = stats(&yaw);
    let (f_mean, f_rms, f_std, f_max) = stats(&force);
    // What the wrist fails to transmit of the commanded fʳ (the flange loop's lag).
    let tr: Vec<f64> = rec.f_r.iter().zip(&rec.applied).map(|(c, a)| (a - c).norm()).collect();
    let (_, tr_rms, _, tr_max) = stats(&tr);
    let drift = rec.drift.iter().cloned().fold(0.0f64, f64::max);
    println!("{label}: tangential error rms {t_rms:.3e} m (std {t_std:.3e}, max {t_max:.3e}); yaw error rms {y_rms:.3e} rad (max {y_max:.3e})");
    println!("{label}: normal-force error mean {f_mean:.3e} N, rms {f_rms:.3e}, std {f_std:.3e}, max {f_max:.3e}");
    println!("{label}: wrist transmission error |f_w − fʳ| rms {tr_rms:.3e}, max {tr_max:.3e}; largest drift per step before projection {drift:.3e}");
    assert!(drift < drift_bound, "{label}: drift {drift:.3e}");
    assert!(!rec.separated.iter().any(|&s| s), "{label}: separated");
    TaskErrors { t_rms, t_max, f_max, transmission: tr_max }
}

fn run_wrist_task(on_plate: bool, label: &str, mass: f64, stiff: f64, moving: bool) -> TaskErrors {
    let dt = 1e-3;
    let steps = (task::PERIOD / dt).round() as usize;
    let (frame, label) = if on_plate {
        (MotionFrame::Surface, format!("{label} (circle on the plate, constraint-motion feedforward)"))
    } else {
        (MotionFrame::World, format!("{label} (circle fixed in the world)"))
    };
    let label = &label;
    let mut sim = task::wrist_simulation_in(frame, on_plate, mass, stiff, ContactKind::Face, dt, moving);
    sim.run(steps as f64 * sim.options().dt).unwrap();
    let rec = sim.record();
    assert_eq!(rec.len(), steps + 1);
    assert_eq!(rec.ee_q.len(), 7 * (steps + 1));
    assert_eq!(rec.ee_v.len(), 6 * (steps + 1));
    report(label, rec, 1e-8)
}

/// In the simulator the wrist transmits `f_w`, not exactly the commanded `fʳ`: the closed loop
/// is eqs. (14)–(15) plus the transmission error, `a₁ʳ = u_m + T₁ᵀ Φʳ (f_w − fʳ)` and
/// `f₂ᶜ + Φ₂₂ʳ⁻¹ a₂ʳ = u_f + S₂ᵀ (f_w − fʳ)` (from `T₁ᵀ Φʳ T₂ = 0`), at every step of a run on
/// the spring plate (any environment), and the transmission error is small.
#[test]
fn wrist_closed_loop_in_the_simulator_is_eqs_14_15_plus_the_transmission_error() {
    let mut sim = task::wrist_simulation(1.0, 1.0, ContactKind::Face, 1e-3, false);
    let wr = sim.wrist().unwrap().clone();
    let n = sim.robot().dof();
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..400 {
        let info = sim.step().unwrap();
        let x = sim.state().as_slice();
        let ee = chaindyn::contact::RigidBody::pose_of_state(&x[2 * n..2 * n + 7]);
        let terms = wr.wrist.terms(&ee, &Vec6::from_column_slice(&x[2 * n + 7..2 * n + 13]));
        let cb = ChangeOfBasis::from(&terms.phi, &info.geometry.sc, Some(&info.geometry.t2)).unwrap();
        let (kk, d) = (cb.freedoms(), cb.d());
        let a = cb.motion_coords(&info.solution.a_r);
        let df = info.applied - info.control.f_r;
        let e14 = (0..kk).map(|i| (a[i] - info.control.u_m[i] - cb.t1().column(i).dot(&(terms.phi * df))).abs()).fold(0.0, f64::max);
        let mut a2 = Vec6::zeros();
        a2.rows_mut(0, d).copy_from(&a.rows(kk, d));
        let lhs = info.solution.f2c + cb.phi22_solve(&a2);
        let e15 = (0..d).map(|i| (lhs[i] - info.control.u_f[i] - cb.s2().column(i).dot(&df)).abs()).fold(0.0, f64::max);
        let scale14 = info.control.u_m.abs().max().max(1.0);
        let scale15 = info.control.u_f.abs().max().max(1.0);
        assert!(e14 < 1e-9 * scale14, "step {k}: eq. (14) residual {e14:.3e}");
        assert!(e15 < 1e-9 * scale15, "step {k}: eq. (15) residual {e15:.3e}");
        worst = (worst.0.max(e14 / scale14), worst.1.max(e15 / scale15), worst.2.max(df.norm()));
    }
    println!("wrist in the simulator: worst relative residual of eq. (14) {:.2e}, eq. (15) {:.2e}; largest |f_w − fʳ| {:.3e}", worst.0, worst.1, worst.2);
    assert!(worst.2 < 0.5, "transmission error {:.3e}", worst.2);
}

/// The reference contact task with the compliant-wrist robot, and the same comparison as for the rigid
/// arm (tests/rust/contact.rs): plate mass ×10 and stiffness ×0.1, the circle drawn on the
/// plate with the constraint-motion feedforward, and for comparison fixed in the world.
#[test]
fn wrist_robot_slides_a_circle_on_the_spring_plate_pressing_10_newtons() {
    let mut runs = Vec::new();
    for on_plate in [true, false] {
        // A fixed table, started on the trajectory: the only error is the wrist's transmission
        // error (on the rigid arm, exactly zero).
        let fixed = run_wrist_task(on_plate, "wrist, fixed table, on trajectory", 0.0, 1.0, true);
        assert!(fixed.t_rms < 1e-5 && fixed.f_max < 0.05, "fixed table: {:.3e} m, {:.3e} N", fixed.t_rms, fixed.f_max);
        for moving in [true, false] {
            let start = if moving { "on trajectory" } else { "from rest" };
            let nominal = run_wrist_task(on_plate, &format!("wrist, nominal plate, {start}"), 1.0, 1.0, moving);
            let heavy = run_wrist_task(on_plate, &format!("wrist, plate mass ×10, stiffness ×0.1, {start}"), 10.0, 0.1, moving);
            for e in [&nominal, &heavy] {
                // The rigid arm's bounds.
                assert!(e.t_max < 2e-3 && e.t_rms > 0.0, "{start}: tangential error {:.3e} m", e.t_max);
                assert!(e.f_max < 0.5, "{start}: normal-force error {:.3e} N", e.f_max);
                assert!(e.transmission < 0.5, "{start}: transmission error {:.3e} N", e.transmission);
            }
            let rms_change = (heavy.t_rms - nominal.t_rms).abs() / nominal.t_rms;
            let max_change = (heavy.t_max - nominal.t_max).abs() / nominal.t_max;
            let what = if on_plate { "on the plate" } else { "in the world" };
            println!(
                "wrist, circle {what}, {start}: with the heavier, softer plate the tangential tracking error changes by {:.2} % (rms), {:.2} % (max); rms {:.3e} → {:.3e} m",
                100.0 * rms_change,
                100.0 * max_change,
                nominal.t_rms,
                heavy.t_rms
            );
            runs.push((on_plate, moving, rms_change, max_change, heavy.t_rms));
        }
    }
    // The check (< 5 %) for the circle on the plate, from rest: rms and peak.
    let (_, _, rms, max, _) = runs[1];
    assert!(rms < 0.05 && max < 0.05, "wrist, from rest: tracking error changes by {:.2} % (rms), {:.2} % (max)", 100.0 * rms, 100.0 * max);
    // Started on the circle, the environment-made error on the heavy plate is well below the
    // world-fixed circle's (what remains is mostly the flange loop's lag: the feedforward uses
    // the transmission error of the previous sample).
    assert!(runs[0].4 < 0.3 * runs[2].4, "wrist, environment-made rms error: {:.3e} on the plate vs {:.3e} in the world", runs[0].4, runs[2].4);
}

/// A Panda holding its face on a fixed table at 10 N while a commanded moment ramps up: on a
/// fixed table `f₂ᶜ = u_f` exactly, so the centre of pressure moves as `m / N`. About `t₂`
/// (`m₂ = 2 t` N·m): `r_x = 0.2 t` m leaves the 2 cm half-width at t = 0.1 s, first seen at step
/// 34 with dt = 3 ms (t = 0.102 s). About `t₁` (`m₁ = t`): `r_y = 0.1 t` (the tool's y-axis is
/// −y) leaves the 2.5 cm half-length at t = 0.25 s, step 84 (t = 0.252 s). The normal force
/// stays at 10 N: only the extent detects it.
#[test]
fn face_tipping_over_is_detected_at_the_right_step() {
    let robot = panda(SE3::identity());
    let pose = SE3::new(task::tool_down(), Vector3::from(task::PLATE));
    let q0 = ik(&robot, &pose, &task::SEED);
    let table = Environment::Fixed { pose: SE3::from_translation(Vector3::from(task::PLATE)) };
    let half = [0.02, 0.025];
    let contact = Contact::new(ContactKind::Face, SE3::identity()).unwrap().with_face_extent(half).unwrap();
    let gains = HybridGains { kp: 400.0, kd: 40.0, kp_rot: 400.0, kd_rot: 40.0, ki_force: 0.0 };
    for (axis, rate, first, cop) in [(2usize, 2.0, 34usize, [0.0204, 0.0]), (1, 1.0, 84, [0.0, 0.0252])] {
        let mut r = Vec6::zeros();
        r[axis] = rate;
        let force = ForceProfile { start: Vec6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0), rate: r };
        for on in [OnSeparation::Stop, OnSeparation::ContinueBilateral] {
            let options = ContactSimOptions { dt: 3e-3, on_separation: on, posture: Some(Posture { q_rest: q0.clone(), kp: 20.0, kd: 5.0 }), ..Default::default() };
            let controller = HybridController::new(pose, force, gains);
            let mut sim = ContactSimulation::new(robot.clone(), table.clone(), contact.clone(), controller, options, &q0, &[0.0; 7], &[], &[]).unwrap();
            let result = sim.run(150 as f64 * sim.options().dt);
            let rec = sim.record();
            for k in 0..rec.len() {
                assert!((rec.f2c[k][0] - 10.0).abs() < 1e-9 && (rec.f2c[k][axis] - rate * rec.t[k]).abs() < 1e-9, "step {k}: f₂ᶜ = {:?}", rec.f2c[k]);
                assert_eq!(rec.tipped[k], k >= first, "moment {axis}, step {k}");
                assert_eq!(rec.separated[k], k >= first, "moment {axis}, step {k}");
            }
            match on {
                OnSeparation::Stop => {
                    let err = result.unwrap_err();
                    println!("{err}");
                    match err {
                        ContactSimError::Tipping { step, time, cop_x, cop_y, half_x, half_y } => {
                            assert_eq!(step, first);
                            assert!((time - 3e-3 * first as f64).abs() < 1e-12);
                            assert!((cop_x - cop[0]).abs() < 1e-9 && (cop_y - cop[1]).abs() < 1e-9, "cop ({cop_x}, {cop_y})");
                            assert_eq!([half_x, half_y], half);
                        }
                        other => panic!("unexpected {other}"),
                    }
                    assert_eq!(rec.len(), first + 1);
                }
                OnSeparation::ContinueBilateral => {
                    result.unwrap();
                    assert_eq!(rec.len(), 151);
                }
            }
        }
    }
    // Without an extent the same run does not separate; a negative normal force still does.
    let controller = HybridController::new(pose, ForceProfile { start: Vec6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0), rate: Vec6::new(0.0, 0.0, 2.0, 0.0, 0.0, 0.0) }, gains);
    let options = ContactSimOptions { dt: 3e-3, posture: Some(Posture { q_rest: q0.clone(), kp: 20.0, kd: 5.0 }), ..Default::default() };
    let plain = Contact::new(ContactKind::Face, SE3::identity()).unwrap();
    let mut sim = ContactSimulation::new(robot.clone(), table.clone(), plain, controller, options, &q0, &[0.0; 7], &[], &[]).unwrap();
    sim.run(150 as f64 * sim.options().dt).unwrap();
    // Bad extents and kinds are typed errors.
    assert!(matches!(Contact::new(ContactKind::Point, SE3::identity()).unwrap().with_face_extent(half), Err(ContactError::WrongContactKind { .. })));
    assert!(matches!(Contact::new(ContactKind::Face, SE3::identity()).unwrap().with_face_extent([0.0, 0.1]), Err(ContactError::BadFaceExtent { .. })));
}

/// A custom contact with the face's `Sᶜ` and `T₂` is projected on positions too: from an arm
/// state with the tool 1 mm above the table, tilted by 13 mrad and yawed by 0.2 rad, with the tool-down pose as its reference, the projection
/// puts the tool back on the plane exactly as the face contact's does; in a run (the initial
/// relative pose as the reference) it matches the face contact.
#[test]
fn custom_contacts_are_projected_on_positions() {
    let face = Contact::new(ContactKind::Face, SE3::identity()).unwrap();
    let geom = face.geometry(&SE3::identity());
    let custom = ContactKind::Custom { sc: geom.sc, t2: Some(geom.t2), unilateral: Some(0) };
    {
        let robot = panda(SE3::identity());
        let pose = SE3::new(task::tool_down(), Vector3::from(task::PLATE));
        let off = pose * SE3::from_xyz_rpy([0.01, -0.02, -0.001], [0.01, -0.008, 0.2]);
        let q_off = ik(&robot, &off, &task::SEED);
        let table = Environment::Fixed { pose: SE3::from_translation(Vector3::from(task::PLATE)) };
        let gains = HybridGains { kp: 400.0, kd: 40.0, kp_rot: 400.0, kd_rot: 40.0, ki_force: 0.0 };
        let ctrl = HybridController::new(pose, ForceProfile::constant(&[10.0, 0.0, 0.0]), gains);
        let with_ref = Contact::new(custom.clone(), SE3::identity()).unwrap().with_reference(SE3::new(task::tool_down(), Vector3::zeros())).unwrap();
        let qd = [0.05; 7];
        let mut tools = Vec::new();
        for (name, contact) in [("face", face.clone()), ("custom", with_ref)] {
            let sim = ContactSimulation::new(robot.clone(), table.clone(), contact, ctrl.clone(), ContactSimOptions::default(), &q_off, &qd, &[], &[]).unwrap();
            let x = sim.state().as_slice();
            let mut d = chaindyn::Data::new(&robot);
            chaindyn::algorithms::tool_jacobian(&robot, &mut d, &x[..7]);
            let tool = d.tool_pose;
            let v = &d.jacobian * nalgebra::DVector::from_column_slice(&x[7..14]);
            // On the plane (height and tilt) and moving within it.
            let on_table = face.geometry(&SE3::from_translation(Vector3::from(task::PLATE)));
            let err = face.position_error(&on_table, &tool).unwrap().norm();
            let tilt = (tool.rotation.column(2) + Vector3::z()).norm();
            println!("{name}: after projection, face position error {err:.3e}, tilt {tilt:.3e}, normal velocity {:.3e}, angular rates about t₁, t₂ ({:.3e}, {:.3e})", v[2], v[3], v[4]);
            assert!(err < 1e-12 && tilt < 1e-11 && v[2].abs() < 1e-12 && v[3].abs() < 1e-12 && v[4].abs() < 1e-12);
            tools.push(tool);
        }
        // Both Newton projections move the tool in the plane only by the coupling of the
        // minimum-norm joint steps.
        for t in &tools {
            assert!((t.translation - off.translation).norm() < 5e-3, "tool moved to {:?}", t.translation);
        }
    }
    let steps = 1000;
    let mut a = task::simulation(1.0, 1.0, ContactKind::Face, 1e-3, true);
    let mut b = task::simulation(1.0, 1.0, custom.clone(), 1e-3, true);
    assert!(b.contact().reference().is_some(), "the initial relative pose is the reference");
    a.run(steps as f64 * a.options().dt).unwrap();
    b.run(steps as f64 * b.options().dt).unwrap();
    let (ra, rb) = (a.record(), b.record());
    let dq = ra.q.iter().zip(&rb.q).map(|(x, y)| (x - y).abs()).fold(0.0f64, f64::max);
    let df = ra.f2c.iter().zip(&rb.f2c).map(|(x, y)| (x - y).abs().max()).fold(0.0f64, f64::max);
    let drift = rb.drift.iter().cloned().fold(0.0f64, f64::max);
    println!("custom (face's Sᶜ) vs face contact over 1 s: max |Δq| {dq:.3e} rad, max |Δf₂ᶜ| {df:.3e}; largest drift per step before projection {drift:.3e}");
    assert!(drift > 0.0 && drift < 1e-8, "custom drift {drift:.3e}");
    assert!(dq < 1e-9 && df < 1e-6, "custom vs face: {dq:.3e} rad, {df:.3e}");
    // The reference can be given explicitly; only custom contacts take one.
    assert!(Contact::new(custom, SE3::identity()).unwrap().with_reference(SE3::identity()).is_ok());
    assert!(matches!(face.clone().with_reference(SE3::identity()), Err(ContactError::WrongContactKind { .. })));
}

/// Semi-implicit Euler: the task runs within the rigid arm's bounds (rigid arm and wrist), and
/// it converges to the RK4 solution at first order in dt.
#[test]
fn semi_implicit_euler_converges_at_first_order() {
    let duration = 1.0;
    let final_q = |dt: f64, integrator: Integrator| {
        let mut sim = task::simulation(1.0, 1.0, ContactKind::Face, dt, false);
        sim.set_integrator(integrator);
        sim.run(duration).unwrap();
        let rec = sim.record();
        let k = rec.len() - 1;
        (rec.q(k).to_vec(), rec.clone())
    };
    let (reference, _) = final_q(1e-3, Integrator::Rk4);
    let mut errors = Vec::new();
    for dt in [2e-3, 1e-3, 5e-4] {
        let (q, rec) = final_q(dt, Integrator::SemiImplicitEuler);
        let e = q.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0f64, f64::max);
        // Semi-implicit Euler leaves O(h²) position errors per step (projected away).
        let r = report(&format!("semi-implicit Euler, dt = {dt:.0e}, nominal plate, from rest"), &rec, 1e-6);
        assert!(r.t_max < 2e-3 && r.f_max < 0.5);
        println!("semi-implicit Euler dt = {dt:.0e}: max |q − q_RK4| at t = 1 s {e:.3e} rad");
        errors.push(e);
    }
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((1.6..2.6).contains(&ratio), "first order: error ratio {ratio:.3} for halving dt");
    }
    let mut sim = task::wrist_simulation(1.0, 1.0, ContactKind::Face, 1e-3, false);
    sim.set_integrator(Integrator::SemiImplicitEuler);
    sim.run(4000 as f64 * sim.options().dt).unwrap();
    let r = report("wrist, semi-implicit Euler, dt = 1e-3, nominal plate, from rest", sim.record(), 1e-6);
    assert!(r.t_max < 2e-3 && r.f_max < 0.5 && r.transmission < 0.5);
}
