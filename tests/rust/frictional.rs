//! The frictional grasp plant against analytic answers: the inclined pad, the squeezed box, the
//! patch's yaw limit, separation, a suction cup, a weld; energy on random runs; the Lemke
//! solver on random LCPs with known solutions and its typed errors; no allocation in a step.

use crate::alloc::allocations;
use crate::common::rng;
use chaindyn::closed_chain::GraspContact;
use chaindyn::frictional::lcp::natural_residual;
use chaindyn::frictional::stepper::LCP_TOLERANCE;
use chaindyn::frictional::{ContactState, FrictionalError, FrictionalPlant, Grasp, LcpError, Lemke, ObjectState, Tool};
use chaindyn::spatial::{axis_angle, SE3};
use nalgebra::{Matrix3, Vector3};
use rand::Rng;

const G: f64 = 9.81;
const H: f64 = 1e-3;

fn rot_y(a: f64) -> Matrix3<f64> {
    axis_angle(&Vector3::y(), a)
}

/// A solid box's inertia about its centre (half-sides `e`).
fn box_inertia(m: f64, e: [f64; 3]) -> Matrix3<f64> {
    let (a, b, c) = (2.0 * e[0], 2.0 * e[1], 2.0 * e[2]);
    Matrix3::from_diagonal(&Vector3::new(m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0, m * (a * a + b * b) / 12.0))
}

fn gravity() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, -G)
}

fn at_rest(pose: SE3) -> ObjectState {
    ObjectState { pose, velocity: Vector3::zeros(), omega: Vector3::zeros() }
}

/// A box of half-sides `e` resting with its bottom face (a patch of the full face) on a fixed
/// pad tilted by `theta` about y: the pad's x axis points down the slope.
fn box_on_pad(m: f64, e: [f64; 3], mu: f64, theta: f64) -> FrictionalPlant {
    let pad = SE3::new(rot_y(theta), Vector3::new(0.1, -0.2, 0.3));
    let face = SE3::new(Matrix3::identity(), Vector3::new(0.0, 0.0, -e[2]));
    let object = SE3::new(pad.rotation, pad.translation + pad.rotation * Vector3::new(0.0, 0.0, e[2]));
    let patch = GraspContact::patch([2.0 * e[0], 2.0 * e[1]], mu).unwrap();
    let grasps = vec![Grasp { tool: 0, frame: face, contact: patch, press: None }];
    FrictionalPlant::new(m, box_inertia(m, e), gravity(), at_rest(object), vec![Tool::fixed(pad)], grasps).unwrap()
}

fn step(p: &mut FrictionalPlant, steps: usize) {
    for _ in 0..steps {
        p.step(H, &Vector3::zeros(), &Vector3::zeros()).unwrap();
    }
}

#[test]
fn inclined_pad_sticks_below_atan_mu_without_creep() {
    let (m, e, mu) = (1.3, [0.1, 0.08, 0.05], 0.5_f64);
    let theta = mu.atan() * 0.98;
    let mut p = box_on_pad(m, e, mu, theta);
    let start = p.state().pose;
    for _ in 0..3000 {
        p.step(H, &Vector3::zeros(), &Vector3::zeros()).unwrap();
        assert!(p.impulses().iter().all(|c| c.state != ContactState::Slip && c.velocity.iter().all(|u| u.abs() < 1e-12)), "{:?}", p.impulses());
    }
    let s = p.state();
    assert!((s.pose.translation - start.translation).norm() < 1e-12, "creep {:e}", (s.pose.translation - start.translation).norm());
    assert!((s.pose.rotation - start.rotation).norm() < 1e-12);
    assert!(s.velocity.norm() < 1e-12 && s.omega.norm() < 1e-12);
    // The contacts carry the weight: normal m g cos θ h and friction m g sin θ h, in total.
    let n: f64 = p.impulses().iter().map(|c| c.normal).sum();
    let f: f64 = p.impulses().iter().map(|c| c.friction[0]).sum();
    assert!((n - m * G * theta.cos() * H).abs() < 1e-12 * m * G * H);
    assert!((f + m * G * theta.sin() * H).abs() < 1e-12 * m * G * H);
}

#[test]
fn inclined_pad_slides_above_atan_mu_with_the_coulomb_acceleration() {
    let (m, e, mu) = (0.7, [0.1, 0.08, 0.03], 0.4_f64);
    for theta in [mu.atan() * 1.02, 0.6, 1.0] {
        let mut p = box_on_pad(m, e, mu, theta);
        let down = rot_y(theta) * Vector3::x();
        let normal = rot_y(theta) * Vector3::z();
        let a = G * (theta.sin() - mu * theta.cos());
        let steps = 1000;
        let start = p.state().pose.translation;
        for k in 1..=steps {
            p.step(H, &Vector3::zeros(), &Vector3::zeros()).unwrap();
            let v = p.state().velocity;
            let exact = a * H * k as f64;
            assert!((v.dot(&down) - exact).abs() <= 1e-9 * exact, "θ {theta}: step {k}: {} vs {exact}", v.dot(&down));
            assert!(v.dot(&normal).abs() < 1e-9 && p.state().omega.norm() < 1e-6, "{:e} {:e}", v.dot(&normal), p.state().omega.norm());
            // Slip: friction on the pyramid's boundary, opposite the sliding velocity.
            let (n, f): (f64, f64) = p.impulses().iter().fold((0.0, 0.0), |s, c| (s.0 + c.normal, s.1 + c.friction[0]));
            assert!((f + mu * n).abs() <= 1e-9 * n, "θ {theta}: friction {f} vs −μ p_n {}", -mu * n);
            assert!(p.impulses().iter().all(|c| c.state == if c.normal > 0.0 { ContactState::Slip } else { ContactState::Open }), "{:?}", p.impulses());
        }
        // Positions from the new velocities: Σ h v_k.
        let travelled = (p.state().pose.translation - start).dot(&down);
        let exact = a * H * H * (steps * (steps + 1)) as f64 / 2.0;
        assert!((travelled - exact).abs() <= 1e-9 * exact);
    }
}

/// A box of half-sides `e` between two vertical fixed pads on its ±x faces; the +x pad presses
/// with the prescribed normal force `press` (a force-controlled finger), the −x pad is held in
/// place and reacts.
fn squeezed_box(m: f64, e: [f64; 3], mu: f64, press: f64) -> FrictionalPlant {
    let left = SE3::new(rot_y(std::f64::consts::FRAC_PI_2), Vector3::new(-e[0], 0.0, 0.0));
    let right = SE3::new(rot_y(-std::f64::consts::FRAC_PI_2), Vector3::new(e[0], 0.0, 0.0));
    let patch = GraspContact::patch([2.0 * e[2], 2.0 * e[1]], mu).unwrap();
    let grasps = vec![Grasp { tool: 0, frame: left, contact: patch, press: None }, Grasp { tool: 1, frame: right, contact: patch, press: Some(press) }];
    FrictionalPlant::new(m, box_inertia(m, e), gravity(), at_rest(SE3::identity()), vec![Tool::fixed(left), Tool::fixed(right)], grasps).unwrap()
}

#[test]
fn squeezed_box_holds_when_two_mu_n_exceeds_its_weight() {
    let (m, e, mu) = (1.0, [0.04, 0.05, 0.06], 0.6);
    for press in [m * G / (2.0 * mu) * 1.001, m * G / mu] {
        let mut p = squeezed_box(m, e, mu, press);
        step(&mut p, 2000);
        let s = p.state();
        assert!(s.pose.translation.norm() < 1e-12, "N {press}: moved {:e}", s.pose.translation.norm());
        assert!(s.velocity.norm() < 1e-12 && s.omega.norm() < 1e-12);
        assert!((s.pose.rotation - Matrix3::identity()).norm() < 1e-12);
    }
}

#[test]
fn squeezed_box_falls_with_mg_minus_two_mu_n_over_m() {
    let (m, e, mu) = (1.0, [0.04, 0.05, 0.06], 0.6);
    for press in [m * G / (2.0 * mu) * 0.999, 2.0, 0.5] {
        let mut p = squeezed_box(m, e, mu, press);
        let a = (m * G - 2.0 * mu * press) / m;
        for k in 1..=500 {
            p.step(H, &Vector3::zeros(), &Vector3::zeros()).unwrap();
            let v = p.state().velocity;
            let exact = -a * H * k as f64;
            assert!((v.z - exact).abs() <= 1e-9 * exact.abs(), "N {press}: step {k}: {} vs {exact}", v.z);
            assert!(v.x.abs() < 1e-9 && v.y.abs() < 1e-9 && p.state().omega.norm() < 1e-6, "{:e} {:e} {:e}", v.x, v.y, p.state().omega.norm());
        }
    }
}

#[test]
fn a_torque_about_the_patch_normal_turns_it_above_the_yaw_limit_only() {
    let (m, e, mu) = (2.0, [0.1, 0.05, 0.025], 0.3);
    // GraspContact's yaw row at a pure push f_z = m g: |τ_z| ≤ μ (X + Y) f_z.
    let limit = mu * (e[0] + e[1]) * m * G;
    let inertia = box_inertia(m, e);
    for (factor, turns) in [(1.0 - 1e-6, false), (0.5, false), (1.0 + 1e-6, true), (1.01, true), (1.5, true)] {
        let mut p = box_on_pad(m, e, mu, 0.0);
        let torque = Vector3::new(0.0, 0.0, factor * limit);
        p.step(H, &Vector3::zeros(), &torque).unwrap();
        let wz = p.state().omega.z;
        if turns {
            // In rotational slip every corner's friction sits on a vertex of its square, whose
            // moment is μ (X + Y) p_n: the excess torque accelerates the box.
            let exact = (factor - 1.0) * limit / inertia[(2, 2)] * H;
            assert!((wz - exact).abs() <= 1e-9 * exact.abs().max(1e-3 * limit / inertia[(2, 2)] * H), "factor {factor}: ω {wz} vs {exact}");
            for _ in 0..10 {
                p.step(H, &Vector3::zeros(), &torque).unwrap();
            }
            assert!(p.state().omega.z > 0.0 && p.impulses().iter().all(|c| c.normal < 1e-9 * m * G * H || c.state == ContactState::Slip), "{:?}", p.impulses());
        } else {
            for _ in 0..1000 {
                p.step(H, &Vector3::zeros(), &torque).unwrap();
            }
            assert!(p.state().omega.norm() < 1e-12, "factor {factor}: ω {:e}", p.state().omega.norm());
            assert!((p.state().pose.rotation - rot_y(0.0)).norm() < 1e-12);
        }
    }
}

#[test]
fn a_pad_moving_away_lets_go_and_the_box_falls_freely() {
    let (m, e, mu) = (0.5, [0.05, 0.05, 0.05], 0.8);
    let mut p = box_on_pad(m, e, mu, 0.0);
    let pad = p.tools()[0];
    p.set_tool(0, Tool { linear: Vector3::new(0.3, 0.0, -2.0), ..pad }).unwrap();
    let z0 = p.state().pose.translation.z;
    for k in 1..=150 {
        p.step(H, &Vector3::zeros(), &Vector3::zeros()).unwrap();
        assert!(p.impulses().iter().all(|c| c.normal == 0.0 && c.friction == [0.0, 0.0] && c.state == ContactState::Open), "{:?}", p.impulses());
        let t = H * k as f64;
        let s = p.state();
        assert!((s.velocity.z + G * t).abs() < 1e-12 && s.velocity.x == 0.0);
        let fallen = G * H * H * (k * (k + 1)) as f64 / 2.0;
        assert!((s.pose.translation.z - (z0 - fallen)).abs() < 1e-12);
    }
}

#[test]
fn a_suction_cup_holds_up_to_its_pull_off_force() {
    // A box hanging under a cup on a ceiling tool (the tool's z axis points down, into it).
    let (m, e) = (1.0, [0.05, 0.05, 0.05]);
    let tool = SE3::new(rot_y(std::f64::consts::PI), Vector3::zeros());
    let face = SE3::new(rot_y(std::f64::consts::PI), Vector3::new(0.0, 0.0, e[2]));
    let object = SE3::from_translation(Vector3::new(0.0, 0.0, -e[2]));
    for (pull_off, holds) in [(m * G * 1.001, true), (m * G * 0.999, false)] {
        let cup = GraspContact::suction(0.5, pull_off, 0.1, 0.1).unwrap();
        let grasps = vec![Grasp { tool: 0, frame: face, contact: cup, press: None }];
        let mut p = FrictionalPlant::new(m, box_inertia(m, e), gravity(), at_rest(object), vec![Tool::fixed(tool)], grasps).unwrap();
        p.step(H, &Vector3::zeros(), &Vector3::zeros()).unwrap();
        if holds {
            step(&mut p, 500);
            assert!((p.state().pose.translation - object.translation).norm() < 1e-12);
            assert!((p.impulses()[0].normal + m * G * H).abs() < 1e-12);
        } else {
            // The cup pulls with its full pull-off force as it lets go.
            assert!((p.state().velocity.z + (m * G - pull_off) / m * H).abs() < 1e-12);
            assert!((p.impulses()[0].normal + pull_off * H).abs() < 1e-12);
            step(&mut p, 10);
            assert!(p.impulses()[0].normal == 0.0 && p.state().velocity.z < -G * 9.0 * H);
        }
    }
}

#[test]
fn a_rigid_grasp_is_a_weld_to_its_moving_tool() {
    let (m, e) = (1.5, [0.1, 0.05, 0.05]);
    let face = SE3::new(rot_y(0.3), Vector3::new(0.02, 0.0, -e[2]));
    let tool0 = SE3::new(rot_y(0.3), Vector3::new(0.0, 0.0, 0.5));
    let object = tool0.compose(&face.inverse());
    let grasps = vec![Grasp { tool: 0, frame: face, contact: GraspContact::Rigid, press: None }];
    let twist = Tool { pose: tool0, linear: Vector3::new(0.2, -0.1, 0.3), angular: Vector3::new(0.0, 0.0, 0.5) };
    let mut p = FrictionalPlant::new(m, box_inertia(m, e), gravity(), at_rest(object), vec![twist], grasps).unwrap();
    step(&mut p, 400);
    let tool = p.tools()[0].pose;
    let held = p.state().pose.compose(&face);
    // The weld's position error is corrected at every step; what is left is the step's
    // second-order term, about h² |ω|² r.
    assert!((held.translation - tool.translation).norm() < 1e-8 && (held.rotation - tool.rotation).norm() < 1e-12, "{:e} {:e}", (held.translation - tool.translation).norm(), (held.rotation - tool.rotation).norm());
    assert!((p.state().velocity - Vector3::new(0.2, -0.1, 0.3) - Vector3::new(0.0, 0.0, 0.5).cross(&(p.state().pose.translation - tool.translation))).norm() < 1e-5);
}

#[test]
fn random_runs_never_create_energy_and_keep_penetration_bounded() {
    let mut r = rng(71);
    let mut deepest = 0.0_f64;
    let (mut steps, mut polished, mut regularized, mut worst) = (0, 0, 0, 0.0_f64);
    for case in 0..100 {
        let m = r.random_range(0.2..3.0);
        let e = [r.random_range(0.02..0.15), r.random_range(0.02..0.15), r.random_range(0.02..0.15)];
        let axis = Vector3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0)).normalize();
        let pad = SE3::new(axis_angle(&axis, r.random_range(0.0..1.2)), Vector3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), 0.0));
        let face = SE3::new(Matrix3::identity(), Vector3::new(0.0, 0.0, -e[2]));
        let mut grasps = vec![Grasp { tool: 0, frame: face, contact: GraspContact::patch([2.0 * e[0], 2.0 * e[1]], r.random_range(0.05..1.5)).unwrap(), press: None }];
        let mut tools = vec![Tool::fixed(pad)];
        let lift = r.random_range(0.0..2e-3);
        let object = SE3::new(pad.rotation, pad.translation + pad.rotation * Vector3::new(0.0, 0.0, e[2] + lift));
        if case % 3 == 0 {
            // A second fixed pad on a side face, a point contact.
            let side = SE3::new(rot_y(std::f64::consts::FRAC_PI_2), Vector3::new(-e[0], 0.0, 0.0));
            tools.push(Tool::fixed(object.compose(&side)));
            grasps.push(Grasp { tool: 1, frame: side, contact: GraspContact::point(r.random_range(0.05..1.5)).unwrap(), press: None });
        }
        let state = ObjectState {
            pose: object,
            velocity: Vector3::new(r.random_range(-0.5..0.5), r.random_range(-0.5..0.5), r.random_range(-0.5..0.5)),
            omega: Vector3::new(r.random_range(-3.0..3.0), r.random_range(-3.0..3.0), r.random_range(-3.0..3.0)),
        };
        let mut p = FrictionalPlant::new(m, box_inertia(m, e), gravity(), state, tools, grasps).unwrap();
        let mut energy = p.kinetic_energy() + p.potential_energy();
        let scale = energy.abs() + m * G * 1.0;
        for k in 0..200 {
            // Every step's solution passes its check.
            let s = p.step(H, &Vector3::zeros(), &Vector3::zeros()).unwrap_or_else(|err| panic!("case {case} step {k}: {err}"));
            assert!(s.solve.residual <= LCP_TOLERANCE, "case {case} step {k}: {s:?}");
            steps += 1;
            polished += s.solve.polished as usize;
            regularized += (s.solve.regularization > 0.0) as usize;
            worst = worst.max(s.solve.residual);
            let next = p.kinetic_energy() + p.potential_energy();
            // The step dissipates; the projection may raise the object by what it corrects,
            // the potential energy of at most m g times the penetration it removes.
            assert!(s.projection_energy <= m * G * s.penetration * (1.0 + 1e-9) + 1e-15, "case {case} step {k}: {s:?}");
            assert!(next - energy <= 1e-12 * scale + s.projection_energy.max(0.0), "case {case} step {k}: energy {energy} → {next} ({s:?})");
            assert!(s.residual_penetration <= 1e-12, "case {case} step {k}: {s:?}");
            deepest = deepest.max(s.penetration);
            energy = next;
        }
    }
    // The penetration the position update leaves (the rotation's curvature over one step,
    // about ½ h² |ω|² r) before the projection removes it.
    assert!(deepest < 1e-5, "deepest penetration {deepest:e}");
    println!("deepest penetration before projection: {deepest:e} m; {steps} steps, {polished} polished, {regularized} of them regularised; worst residual {worst:e}");
    assert_eq!(steps, 100 * 200);
}

/// A random LCP with the solution `(z*, w*)`: `M` positive definite (a P-matrix) or only
/// positive semidefinite, and some rows degenerate (`z*_i = w*_i = 0`).
fn random_lcp(r: &mut impl Rng, n: usize, rank: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let a: Vec<f64> = (0..rank * n).map(|_| r.random_range(-1.0..1.0)).collect();
    let s: Vec<f64> = (0..n * n).map(|_| r.random_range(-1.0..1.0)).collect();
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            m[i * n + j] = (0..rank).map(|k| a[k * n + i] * a[k * n + j]).sum::<f64>() + if rank == n { s[i * n + j] - s[j * n + i] + if i == j { 0.1 } else { 0.0 } } else { 0.0 };
        }
    }
    let mut z = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        match r.random_range(0..5) {
            0 => {}
            1 | 2 => z[i] = r.random_range(0.1..2.0),
            _ => w[i] = r.random_range(0.1..2.0),
        }
    }
    let q: Vec<f64> = (0..n).map(|i| w[i] - (0..n).map(|j| m[i * n + j] * z[j]).sum::<f64>()).collect();
    (m, q, z)
}

#[test]
fn lemke_solves_random_lcps_with_known_solutions() {
    let mut r = rng(5);
    let mut lemke = Lemke::new(40);
    let mut worst = 0.0_f64;
    for case in 0..300 {
        let n = r.random_range(1..=40);
        let psd = case % 3 == 2;
        let rank = if psd { r.random_range(1..=n) } else { n };
        let (m, q, zs) = random_lcp(&mut r, n, rank);
        lemke.solve(&m, &q).unwrap_or_else(|err| panic!("case {case} (n {n}, rank {rank}): {err}"));
        let res = natural_residual(&m, &q, lemke.z());
        assert!(res <= 1e-12, "case {case}: residual {res:e}");
        worst = worst.max(res);
        if !psd {
            // A P-matrix: the solution is unique.
            let err = lemke.z().iter().zip(&zs).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(err <= 1e-9, "case {case} (n {n}): |z − z*| {err:e}");
        }
        assert!(lemke.pivots() <= lemke.pivot_limit(n));
    }
    println!("worst natural residual {worst:e}");
}

#[test]
fn lemke_gives_typed_errors_for_bad_input_limits_and_rays() {
    let mut lemke = Lemke::new(4);
    let m = [2.0, 1.0, 1.0, 2.0];
    assert!(matches!(lemke.solve(&m, &[f64::NAN, 1.0]), Err(LcpError::NotFinite { what: "vector", index: 0, .. })));
    assert!(matches!(lemke.solve(&[2.0, f64::INFINITY, 1.0, 2.0], &[-1.0, 1.0]), Err(LcpError::NotFinite { what: "matrix", index: 1, .. })));
    assert!(matches!(lemke.solve(&[0.0; 25], &[0.0; 5]), Err(LcpError::TooLarge { size: 5, capacity: 4 })));
    // w = −z − 1 ≥ 0 has no solution: Lemke's path ends on a ray.
    assert!(matches!(lemke.solve(&[-1.0], &[-1.0]), Err(LcpError::Ray { .. })));
    // A problem needing several pivots, against a limit of one.
    lemke.set_pivot_limit(Some(1));
    let err = lemke.solve(&[2.0, 1.0, 0.0, 1.0, 2.0, 1.0, 0.0, 1.0, 2.0], &[-1.0, -1.0, -1.0]).unwrap_err();
    assert_eq!(err, LcpError::PivotLimit { pivots: 1 });
    assert!(err.to_string().contains("1 pivots"));
    lemke.set_pivot_limit(None);
    lemke.solve(&[2.0, 1.0, 0.0, 1.0, 2.0, 1.0, 0.0, 1.0, 2.0], &[-1.0, -1.0, -1.0]).unwrap();
    assert!(natural_residual(&[2.0, 1.0, 0.0, 1.0, 2.0, 1.0, 0.0, 1.0, 2.0], &[-1.0, -1.0, -1.0], lemke.z()) < 1e-15);
}

#[test]
fn plant_inputs_are_checked() {
    let pad = Tool::fixed(SE3::identity());
    let grasp = Grasp { tool: 1, frame: SE3::identity(), contact: GraspContact::point(0.5).unwrap(), press: None };
    let state = at_rest(SE3::identity());
    let err = FrictionalPlant::new(1.0, Matrix3::identity(), gravity(), state, vec![pad], vec![grasp]).unwrap_err();
    assert_eq!(err, FrictionalError::NoSuchTool { index: 0, tool: 1, tools: 1 });
    let bad_mu = Grasp { tool: 0, contact: GraspContact::Point { friction: 0.0 }, ..grasp };
    assert!(matches!(FrictionalPlant::new(1.0, Matrix3::identity(), gravity(), state, vec![pad], vec![bad_mu]), Err(FrictionalError::Contact { index: 0, .. })));
    assert!(matches!(FrictionalPlant::new(-1.0, Matrix3::identity(), gravity(), state, vec![pad], vec![]), Err(FrictionalError::BadNumber { .. })));
    assert!(matches!(FrictionalPlant::new(1.0, -Matrix3::identity(), gravity(), state, vec![pad], vec![]), Err(FrictionalError::MassNotSpd { index: 3, .. })));
    let mut p = FrictionalPlant::new(1.0, Matrix3::identity(), gravity(), state, vec![pad], vec![Grasp { tool: 0, ..grasp }]).unwrap();
    let before = *p.state();
    assert!(matches!(p.step(0.0, &Vector3::zeros(), &Vector3::zeros()), Err(FrictionalError::BadNumber { .. })));
    assert!(matches!(p.step(H, &Vector3::new(f64::NAN, 0.0, 0.0), &Vector3::zeros()), Err(FrictionalError::BadNumber { .. })));
    // A pivot limit reached inside a step is a typed error and leaves the plant as it was.
    p.stepper_mut().lemke_mut().set_pivot_limit(Some(0));
    assert!(matches!(p.step(H, &Vector3::zeros(), &Vector3::zeros()), Err(FrictionalError::Lcp(LcpError::PivotLimit { .. }))));
    assert_eq!(*p.state(), before);
    p.stepper_mut().lemke_mut().set_pivot_limit(None);
    p.step(H, &Vector3::zeros(), &Vector3::zeros()).unwrap();
}

#[test]
fn a_step_allocates_nothing() {
    let mut p = squeezed_box(1.0, [0.04, 0.05, 0.06], 0.6, 5.0);
    step(&mut p, 2);
    let count = allocations(|| step(&mut p, 20));
    assert_eq!(count, 0, "a step allocated {count} times");
    let mut q = box_on_pad(1.0, [0.1, 0.1, 0.05], 0.3, 0.7);
    step(&mut q, 2);
    assert_eq!(allocations(|| step(&mut q, 20)), 0);
}

/// The default lift (examples/lift.toml's task: 0.2 m up and 30° about the vertical in 2 s,
/// then hold) on 4 cm × 4 cm patches with μ = 0.5 under the decoupled controller with the
/// friction policy at a 10 % margin, without joint damping, on the welded plant (a `Simulation`
/// with options `opts`) and on the frictional arms' plant driven step by step (the controller's
/// torque at the state, held over the step of length `h`, its wrist sensors the wrenches the
/// tools exerted over the step before). Returns, per step of the frictional run, the larger
/// grasp's slip distance and angle since t = 0, the largest |Δq| against the welded run so far,
/// and the frictional plant at the end.
fn frictional_lift(h: f64, duration: f64) -> (chaindyn::frictional::ArmsPlant, Vec<(f64, f64)>, f64) {
    use chaindyn::control::{ForceObjective, ForcePolicy, InternalForcePolicy, LoadDistribution};
    use chaindyn::sim::{Integrator, SimOptions, Simulation};
    let (model, q) = crate::common::two_pandas_box(0.5);
    let patch = GraspContact::patch([0.04, 0.04], 0.5).unwrap();
    let plant = model.with_object(model.object().clone().with_contacts([patch; 2]).unwrap());
    let controller = || {
        let mut ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
        let internal = InternalForcePolicy::Friction { margin: 0.1, objective: ForceObjective::Squeeze, reference_weight: 0.0 };
        ctrl.set_force_policy(ForcePolicy { internal, load: LoadDistribution::Schedule, contacts: vec![patch; 2] }).unwrap();
        ctrl
    };
    // The welded plant under the closest integrator: semi-implicit Euler (velocities first,
    // then positions from them), the same step, no damping.
    let opts = SimOptions { integrator: Integrator::SemiImplicitEuler, dt: h, damping: Some(vec![0.0; 14]), ..SimOptions::default() };
    let mut sim = Simulation::new(plant.clone(), controller(), opts, &q, &[0.0; 14]).unwrap();
    sim.run(duration).unwrap();
    let welded = sim.record();
    let mut ctrl = controller();
    let object = chaindyn::frictional::ArmsPlant::object_at_grasp(&plant, &q);
    let mut arms = chaindyn::frictional::ArmsPlant::new(plant, &q, &[0.0; 14], object).unwrap();
    let steps = (duration / h).round() as usize;
    let mut slips = Vec::new();
    let mut dq = 0.0_f64;
    let mut sensors = None;
    for k in 0..steps {
        let tau = ctrl.torque(k as f64 * h, arms.q(), arms.qd(), sensors.as_ref()).unwrap().as_slice().to_vec();
        let s = arms.step(h, &tau).unwrap_or_else(|e| panic!("step {k}: {e}"));
        assert!(s.anchor_error <= 1e-12 && s.residual_penetration <= 1e-12, "step {k}: {s:?}");
        sensors = Some(*arms.tool_wrenches());
        let (d0, a0) = arms.slip(0);
        let (d1, a1) = arms.slip(1);
        slips.push((d0.max(d1), a0.max(a1)));
        let w = &welded.q[14 * (k + 1)..14 * (k + 2)];
        dq = dq.max(arms.q().iter().zip(w).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
    }
    (arms, slips, dq)
}

/// No creep: over the 4 s of the lift both grasps stay held, each within 1e-9 m and 1e-9 rad of
/// its pose in the tool at t = 0 at every step (the anchors are held to 1e-12). The joint
/// angles follow the welded plant's to 1.2e-4 rad at h = 1 ms, and to half of that at half the
/// step: the two are different first-order schemes (velocity-level against acceleration-level
/// constraints, the projections in the metric of M against the minimum-norm ones), whose
/// difference is O(h).
#[test]
fn the_default_lift_on_4_cm_patches_holds_without_creep_and_follows_the_welded_plant() {
    let (arms, slips, dq) = frictional_lift(H, 4.0);
    let worst = slips.iter().fold((0.0_f64, 0.0_f64), |a, s| (a.0.max(s.0), a.1.max(s.1)));
    for (k, &(d, a)) in slips.iter().enumerate() {
        assert!(d <= 1e-9 && a <= 1e-9, "step {}: slip {d:e} m, {a:e} rad", k + 1);
    }
    assert!(arms.held(0) && arms.held(1));
    let (_, _, dq_half) = frictional_lift(H / 2.0, 4.0);
    println!("frictional lift, 4 s: max slip {:e} m, {:e} rad; max |Δq| against the welded plant {dq:e} rad (h = 1 ms), {dq_half:e} (h = 0.5 ms)", worst.0, worst.1);
    assert!(dq <= 1.2e-4, "max |Δq| {dq:e}");
    assert!((1.8..2.2).contains(&(dq / dq_half)), "{dq:e} / {dq_half:e}");
}

/// The lift of [`frictional_lift`] as a simulation option: `Simulation` with the frictional
/// plant steps the same plant with the same torques and sensors (to rounding), records the
/// frictional object and the tools' wrenches, and the welded default is untouched.
#[test]
fn the_simulator_steps_the_frictional_plant_when_asked() {
    use chaindyn::control::{ForceObjective, ForcePolicy, InternalForcePolicy, LoadDistribution};
    use chaindyn::sim::{GraspPlant, SimOptions, Simulation};
    let (model, q) = crate::common::two_pandas_box(0.5);
    let patch = GraspContact::patch([0.04, 0.04], 0.5).unwrap();
    let plant = model.with_object(model.object().clone().with_contacts([patch; 2]).unwrap());
    let controller = || {
        let mut ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
        let internal = InternalForcePolicy::Friction { margin: 0.1, objective: ForceObjective::Squeeze, reference_weight: 0.0 };
        ctrl.set_force_policy(ForcePolicy { internal, load: LoadDistribution::Schedule, contacts: vec![patch; 2] }).unwrap();
        ctrl
    };
    assert_eq!(SimOptions::default().plant, GraspPlant::Welded);
    let opts = SimOptions { plant: GraspPlant::Frictional, damping: Some(vec![0.0; 14]), ..SimOptions::default() };
    let mut sim = Simulation::new(plant.clone(), controller(), opts, &q, &[0.0; 14]).unwrap();
    let steps = 300;
    sim.run(steps as f64 * H).unwrap();
    let mut ctrl = controller();
    let object = chaindyn::frictional::ArmsPlant::object_at_grasp(&plant, &q);
    let mut arms = chaindyn::frictional::ArmsPlant::new(plant, &q, &[0.0; 14], object).unwrap();
    let mut sensors = None;
    let rec = sim.record();
    assert_eq!(rec.len(), steps + 1);
    let mut worst = [0.0_f64; 3];
    for k in 0..steps {
        let tau = ctrl.torque(k as f64 * H, arms.q(), arms.qd(), sensors.as_ref()).unwrap().as_slice().to_vec();
        // The simulation's controller call takes the arms' terms it has at hand: the same
        // torque to rounding.
        let diff = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs() / (1.0 + y.abs())).fold(0.0, f64::max);
        worst = [worst[0].max(diff(&rec.tau[14 * k..14 * k + 14], &tau)), worst[1], worst[2]];
        arms.step(H, &tau).unwrap();
        sensors = Some(*arms.tool_wrenches());
        worst = [worst[0], worst[1].max(diff(&rec.q[14 * (k + 1)..14 * (k + 2)], arms.q())), worst[2].max(diff(rec.f_row(k + 1, 0), arms.tool_wrenches()[0].as_slice()))];
    }
    println!("simulation against the plant stepped by hand: relative differences τ {:e}, q {:e}, f₁ {:e}", worst[0], worst[1], worst[2]);
    // (The wrenches are impulses over h: their rounding is the velocities' over 1 ms.)
    assert!(worst[0] <= 1e-8 && worst[1] <= 1e-11 && worst[2] <= 1e-6, "{worst:?}");
    let fr = sim.frictional().unwrap();
    assert!((fr.object().pose.translation - arms.object().pose.translation).norm() < 1e-12);
    assert!(fr.held(0) && fr.held(1));
    // The recorded margins are those of the tools' wrenches over each step: the policy's
    // 10 % holds to 1.2e-3 (the plan is made on the welded plant's model; measured 0.0988).
    let least = rec.grasp_margin[2..].iter().fold(f64::INFINITY, |a, &b| a.min(b));
    assert!(least >= 0.1 - 2e-3, "least margin {least}");
}

/// A grasp too weak for the box (μ = 0.1 under the fixed 20 N squeeze: 2 μ N = 4 N against
/// 19.6 N): on the frictional plant the box slides out of the hands; the run ends with
/// `Dropped` once a grasp has slid 0.1 m, at once with `on_drop = stop`, after 0.5 s of fall
/// with `continue`.
#[test]
fn an_object_that_slides_out_of_the_hands_ends_the_run_as_dropped() {
    use chaindyn::sim::{DropPolicy, GraspPlant, SimError, SimOptions, Simulation, DROP_FALL_TIME};
    let (model, q) = crate::common::two_pandas_box(0.5);
    let weak = GraspContact::patch([0.04, 0.04], 0.1).unwrap();
    let plant = model.with_object(model.object().clone().with_contacts([weak; 2]).unwrap());
    let mut ends = Vec::new();
    for on_drop in [DropPolicy::Stop, DropPolicy::Continue] {
        let opts = SimOptions { plant: GraspPlant::Frictional, on_drop, ..SimOptions::default() };
        let ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
        let mut sim = Simulation::new(plant.clone(), ctrl, opts, &q, &[0.0; 14]).unwrap();
        let err = sim.run(4.0).unwrap_err();
        let SimError::Dropped { dropped, time, step } = err else { panic!("{err}") };
        println!("{on_drop:?}: dropped at {dropped} s, ended at {time} s (step {step}): {err}");
        assert_eq!(sim.record().t.last(), Some(&time));
        let fr = sim.frictional().unwrap();
        assert!(fr.slip(0).0.max(fr.slip(1).0) > chaindyn::sim::DROP_DISTANCE);
        // The box slides down: its centre is below where it started.
        assert!(sim.record().object_pose[16 * (sim.record().len() - 1) + 11] < sim.record().object_pose[11]);
        ends.push((dropped, time));
    }
    assert_eq!(ends[0].0, ends[1].0);
    assert!((ends[0].1 - ends[0].0).abs() < 1.5 * H, "{ends:?}");
    assert!((ends[1].1 - ends[1].0 - DROP_FALL_TIME).abs() < 1.5 * H, "{ends:?}");
}

/// Onset: the lift on 4 cm patches with μ = 0.5 under the fixed 20 N squeeze
/// (examples/lift_patch.toml), whose welded plant reports both grasps' margins negative from
/// the first row (the 1.47 N·m of the box's weight on a 0.15 m lever is more than a 4 cm patch
/// pressed with 20 N bears): on the frictional plant neither grasp is held after the first
/// step, and each grasp's slip grows from there.
#[test]
fn under_the_fixed_squeeze_the_grasps_let_go_within_one_step_of_the_first_negative_margin() {
    use chaindyn::sim::{GraspPlant, SimOptions, Simulation};
    let (model, q) = crate::common::two_pandas_box(0.5);
    let patch = GraspContact::patch([0.04, 0.04], 0.5).unwrap();
    let plant = model.with_object(model.object().clone().with_contacts([patch; 2]).unwrap());
    let run = |opts: SimOptions, steps: usize| {
        let ctrl = chaindyn::scenarios::lift_controller(&plant, &q).unwrap();
        let mut sim = Simulation::new(plant.clone(), ctrl, opts, &q, &[0.0; 14]).unwrap();
        let mut slips = Vec::new();
        let mut held = Vec::new();
        for _ in 0..steps {
            sim.step().unwrap();
            if let Some(fr) = sim.frictional() {
                slips.push([fr.slip(0), fr.slip(1)]);
                held.push([fr.held(0), fr.held(1)]);
            }
        }
        sim.record_state().unwrap();
        (sim.record().clone(), slips, held)
    };
    let (welded, _, _) = run(SimOptions::default(), 5);
    let first = (0..welded.len()).find(|&k| welded.grasp_margin_row(k).iter().any(|&m| m < 0.0)).unwrap();
    assert_eq!(first, 0, "the welded plant's first negative margin");
    let (_, slips, held) = run(SimOptions { plant: GraspPlant::Frictional, ..SimOptions::default() }, 20);
    println!("frictional: held after step 1 {:?}; slip after 1, 10, 20 steps {:?} {:?} {:?}", held[0], slips[0], slips[9], slips[19]);
    assert_eq!(held[0], [false, false]);
    for i in 0..2 {
        let moved = |k: usize| slips[k][i].0 + slips[k][i].1 * 0.02;
        assert!(moved(0) > 0.0 && moved(9) > moved(0) && moved(19) > moved(9), "grasp {i}: {slips:?}");
    }
}
