//! Shared test helpers: seeded random URDF chains and states.
#![allow(dead_code)]

use chaindyn::{ArmOptions, Data, Model, SE3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write;

/// `(mean, rms, std, max |x|)` of a series.
pub fn stats(x: &[f64]) -> (f64, f64, f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
    let std = (x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
    let max = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    (mean, rms, std, max)
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn v3(r: &mut ChaCha8Rng, s: f64) -> [f64; 3] {
    [r.random_range(-s..s), r.random_range(-s..s), r.random_range(-s..s)]
}

fn fmt3(a: [f64; 3]) -> String {
    format!("{:.17e} {:.17e} {:.17e}", a[0], a[1], a[2])
}

/// A physically valid random inertial block (principal moments satisfying the triangle
/// inequality, rotated by a random rpy, centre of mass off the origin).
fn inertial(r: &mut ChaCha8Rng) -> String {
    let m: f64 = r.random_range(0.2..3.0);
    let a: f64 = r.random_range(0.005..0.05);
    let b: f64 = r.random_range(0.005..0.05);
    let c: f64 = r.random_range((a - b).abs() + 1e-3..a + b);
    let rot = SE3::from_xyz_rpy([0.0; 3], v3(r, 3.0)).rotation;
    let i = rot * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(a, b, c)) * rot.transpose();
    format!(
        "<inertial><origin xyz=\"{}\" rpy=\"0 0 0\"/><mass value=\"{m:.17e}\"/><inertia ixx=\"{:.17e}\" ixy=\"{:.17e}\" ixz=\"{:.17e}\" iyy=\"{:.17e}\" iyz=\"{:.17e}\" izz=\"{:.17e}\"/></inertial>",
        fmt3(v3(r, 0.1)),
        i[(0, 0)], i[(0, 1)], i[(0, 2)], i[(1, 1)], i[(1, 2)], i[(2, 2)]
    )
}

/// What a random chain holds besides its movable joints.
pub struct RandomChain {
    pub urdf: String,
    /// Names of the movable joints in chain order (excluding the locked side branch).
    pub joints: Vec<String>,
    /// A joint on a side branch hanging from a moving body, that must be locked.
    pub branch_joint: String,
    pub tip: String,
}

/// A random serial chain of `n` movable joints (revolute, continuous, prismatic, random axes and
/// origins), fixed joints between some of them, some massless links, a fixed tool link at the
/// end and a side branch with one movable joint hanging from a middle body.
pub fn random_chain(r: &mut ChaCha8Rng, n: usize) -> RandomChain {
    let mut s = String::from("<robot name=\"random\">\n<link name=\"base\"/>\n");
    let mut parent = "base".to_string();
    let mut joints = Vec::new();
    let mut branch_joint = String::new();
    let mut k = 0;
    for i in 0..n {
        // Sometimes a fixed joint and an intermediate (possibly massless) link first.
        if r.random_bool(0.3) {
            let l = format!("fixed_link{i}");
            let inert = if r.random_bool(0.5) { inertial(r) } else { String::new() };
            writeln!(s, "<link name=\"{l}\">{inert}</link>").unwrap();
            writeln!(s, "<joint name=\"fixed{i}\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"{l}\"/><origin xyz=\"{}\" rpy=\"{}\"/></joint>", fmt3(v3(r, 0.2)), fmt3(v3(r, 1.5))).unwrap();
            parent = l;
        }
        let kind = match r.random_range(0..10) {
            0..=5 => "revolute",
            6..=7 => "continuous",
            _ => "prismatic",
        };
        let l = format!("link{i}");
        writeln!(s, "<link name=\"{l}\">{}</link>", inertial(r)).unwrap();
        let name = format!("joint{i}");
        let limit = if kind == "continuous" { String::new() } else { "<limit lower=\"-3\" upper=\"3\" effort=\"100\" velocity=\"5\"/>".into() };
        writeln!(
            s,
            "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{l}\"/><origin xyz=\"{}\" rpy=\"{}\"/><axis xyz=\"{}\"/>{limit}</joint>",
            fmt3(v3(r, 0.3)),
            fmt3(v3(r, 1.5)),
            fmt3(v3(r, 1.0))
        )
        .unwrap();
        joints.push(name);
        if i == n / 2 {
            let b = format!("branch{k}");
            k += 1;
            writeln!(s, "<link name=\"{b}\">{}</link>", inertial(r)).unwrap();
            branch_joint = format!("{b}_joint");
            writeln!(s, "<joint name=\"{branch_joint}\" type=\"revolute\"><parent link=\"{l}\"/><child link=\"{b}\"/><origin xyz=\"{}\" rpy=\"{}\"/><axis xyz=\"0 1 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>", fmt3(v3(r, 0.2)), fmt3(v3(r, 1.0))).unwrap();
        }
        parent = l;
    }
    writeln!(s, "<link name=\"tool_link\">{}</link>", inertial(r)).unwrap();
    writeln!(s, "<joint name=\"tool_joint\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"tool_link\"/><origin xyz=\"{}\" rpy=\"{}\"/></joint>", fmt3(v3(r, 0.1)), fmt3(v3(r, 1.0))).unwrap();
    s.push_str("</robot>\n");
    RandomChain { urdf: s, joints, branch_joint, tip: "tool_link".into() }
}

/// A random chain loaded as a model with a random base pose, tool offset and gravity.
pub fn random_model(r: &mut ChaCha8Rng, n: usize) -> (Model, RandomChain) {
    let chain = random_chain(r, n);
    let opts = ArmOptions::new(chain.tip.clone())
        .base_pose(SE3::from_xyz_rpy(v3(r, 0.5), v3(r, 3.0)))
        .tool_pose(SE3::from_xyz_rpy(v3(r, 0.1), v3(r, 3.0)))
        .lock(chain.branch_joint.clone(), r.random_range(-1.0..1.0))
        .gravity(nalgebra::Vector3::new(0.3, -0.2, -9.81));
    (Model::from_urdf_str(&chain.urdf, &opts).expect("random chain loads"), chain)
}

pub fn random_vec(r: &mut ChaCha8Rng, n: usize, s: f64) -> Vec<f64> {
    (0..n).map(|_| r.random_range(-s..s)).collect()
}

/// Relative-or-absolute closeness for matrices and vectors: ‖a − b‖∞ ≤ tol · max(1, ‖b‖∞).
#[track_caller]
pub fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(err <= tol * scale, "{what}: error {err:.3e} exceeds {tol:.1e} × {scale:.3e}");
}

pub fn data(model: &Model) -> Data {
    Data::new(model)
}

pub fn models_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

/// The shipped Panda with fingers locked, at a base pose, with a 10 cm tool offset.
pub fn panda(base: SE3) -> Model {
    let opts = ArmOptions::new("panda_hand")
        .lock("panda_finger_joint1", 0.02)
        .lock("panda_finger_joint2", 0.02)
        .base_pose(base)
        .tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0, 0.0, 0.0]));
    Model::from_urdf_file(models_dir().join("panda.urdf"), &opts).unwrap()
}

/// The shipped UR5 (tip `tool0`) at a base pose.
pub fn ur5(base: SE3) -> Model {
    let opts = ArmOptions::new("tool0").base_pose(base).tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.05], [0.0, 0.0, 0.3]));
    Model::from_urdf_file(models_dir().join("ur5.urdf"), &opts).unwrap()
}

use chaindyn::closed_chain::{DualArmData, DualArmModel, RigidObject};

/// Two arms facing each other across a 0.3 m box of 2 kg held between their tools, an
/// off-centre centre of mass and a tilted grasp on arm 2.
pub fn dual(kind: &str, c1: f64) -> (DualArmModel, Vec<f64>) {
    let base1 = SE3::from_xyz_rpy([0.0, -0.55, 0.0], [0.0, 0.0, std::f64::consts::FRAC_PI_2]);
    let base2 = SE3::from_xyz_rpy([0.02, 0.55, 0.0], [0.0, 0.0, -std::f64::consts::FRAC_PI_2]);
    let q_panda = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785];
    let (arm2, q2): (Model, Vec<f64>) = match kind {
        "panda" => (panda(base2), q_panda.to_vec()),
        "ur5" => (ur5(base2), vec![std::f64::consts::FRAC_PI_2, -1.9, 2.0, -1.6, -1.57, 0.0]),
        _ => panic!("unknown kind"),
    };
    let g1 = SE3::from_xyz_rpy([0.01, -0.15, 0.02], [-std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
    let g2 = SE3::from_xyz_rpy([0.0, 0.15, -0.01], [std::f64::consts::FRAC_PI_2, 0.1, 0.2]);
    let obj = RigidObject::solid_box(2.0, [0.2, 0.3, 0.15], [g1, g2]).unwrap();
    let model = DualArmModel::new(panda(base1), arm2, obj, c1).unwrap();
    let mut q = q_panda.to_vec();
    q.extend(q2);
    (model, q)
}

/// A consistent random state near `q0`: configuration projected onto the closed chain,
/// velocity projected onto `A* q̇ = 0`.
pub fn closed_state(model: &DualArmModel, data: &mut DualArmData, q0: &[f64], r: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>) {
    let n = model.dof();
    let mut q: Vec<f64> = q0.iter().map(|x| x + r.random_range(-0.15..0.15)).collect();
    chaindyn::closed_chain::project_configuration(model, data, &mut q, 1e-13, 100).expect("closes");
    let mut qd = random_vec(r, n, 1.0);
    chaindyn::closed_chain::project_velocity(model, data, &q, &mut qd).unwrap();
    (q, qd)
}

/// The shipped scenario of two Pandas holding a box (see `chaindyn::scenarios`).
pub fn two_pandas_box(c1: f64) -> (DualArmModel, Vec<f64>) {
    let urdf = std::fs::read_to_string(models_dir().join("panda.urdf")).unwrap();
    chaindyn::scenarios::two_pandas_box(&urdf, c1).unwrap()
}

/// The shipped spring-mounted plate (models/spring_plate.urdf), its base at `base`, with the
/// plate link's mass and rotational inertia scaled by `mass_scale`. Its tool frame is the
/// plate's top surface (z up).
pub fn spring_plate(base: SE3, mass_scale: f64) -> Model {
    let xml = std::fs::read_to_string(models_dir().join("spring_plate.urdf")).unwrap();
    let old = "<mass value=\"1.0\"/><inertia ixx=\"0.007533\" ixy=\"0\" ixz=\"0\" iyy=\"0.007533\" iyz=\"0\" izz=\"0.015\"/>";
    assert!(xml.contains(old), "plate inertial block not found");
    let new = format!(
        "<mass value=\"{:.17e}\"/><inertia ixx=\"{:.17e}\" ixy=\"0\" ixz=\"0\" iyy=\"{:.17e}\" iyz=\"0\" izz=\"{:.17e}\"/>",
        mass_scale, 0.007533 * mass_scale, 0.007533 * mass_scale, 0.015 * mass_scale
    );
    let xml = xml.replace(old, &new);
    Model::from_urdf_str(&xml, &ArmOptions::new("plate_surface").base_pose(base)).unwrap()
}

/// Damped-least-squares inverse kinematics of the tool pose, from `seed`, with a null-space
/// pull towards the seed. Panics if it does not converge to 1e-12.
pub fn ik(model: &Model, target: &SE3, seed: &[f64]) -> Vec<f64> {
    use chaindyn::spatial::{log3, vec6};
    let n = model.dof();
    let mut d = Data::new(model);
    let mut q = seed.to_vec();
    for _ in 0..500 {
        let j = chaindyn::algorithms::tool_jacobian(model, &mut d, &q).clone();
        let x = d.tool_pose;
        let e = vec6(&(target.translation - x.translation), &log3(&(target.rotation * x.rotation.transpose())));
        if e.norm() < 1e-12 {
            return q;
        }
        let jjt = &j * j.transpose();
        let y = jjt.clone().lu().solve(&nalgebra::DVector::from_column_slice(e.as_slice())).unwrap();
        let dq = j.transpose() * y;
        let jp = j.transpose() * jjt.lu().try_inverse().unwrap();
        let null = nalgebra::DMatrix::identity(n, n) - &jp * &j;
        let pull = null * nalgebra::DVector::from_iterator(n, (0..n).map(|i| 0.1 * (seed[i] - q[i])));
        for i in 0..n {
            q[i] += dq[i] + pull[i];
        }
    }
    panic!("IK did not converge");
}

/// Minimum-norm joint rates for a tool twist `[ṗ; ω]`.
pub fn joint_rates(model: &Model, q: &[f64], twist: &chaindyn::Vec6) -> Vec<f64> {
    let mut d = Data::new(model);
    let j = chaindyn::algorithms::tool_jacobian(model, &mut d, q).clone();
    let y = (&j * j.transpose()).lu().solve(&nalgebra::DVector::from_column_slice(twist.as_slice())).unwrap();
    (j.transpose() * y).as_slice().to_vec()
}

pub mod task {
    //! The reference contact task: a Panda slides its flat tool along a 5 cm circle on the
    //! spring-mounted plate while pressing with 10 N.
    use super::*;
    use chaindyn::contact::*;
    use chaindyn::control::hybrid::*;
    use chaindyn::control::wrist::*;
    use chaindyn::sim::contact::*;
    use nalgebra::{Matrix3, Vector3};

    pub const PLATE: [f64; 3] = [0.5, 0.0, 0.25];
    pub const STIFFNESS: [f64; 3] = [2000.0, 50.0, 50.0];
    pub const FORCE: f64 = 10.0;
    pub const PERIOD: f64 = 4.0;
    pub const SEED: [f64; 7] = [0.0, 0.2, 0.0, -2.2, 0.0, 2.4, 0.785];

    pub fn tool_down() -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
    }

    pub fn circle() -> Circle {
        Circle { center: Vector3::from(PLATE), axis: Vector3::z(), u: Vector3::x(), radius: 0.05, period: PERIOD, rotation: tool_down() }
    }

    /// The same circle drawn on the plate: in the contact frame C (the plate's surface, whose
    /// origin is the gimbal pivot at `PLATE`, level at rest), for [`MotionFrame::Surface`].
    pub fn circle_on_plate() -> Circle {
        Circle { center: Vector3::zeros(), ..circle() }
    }

    /// The circle for a controller whose trajectory is expressed in `frame`.
    pub fn circle_in(frame: MotionFrame) -> Circle {
        match frame {
            MotionFrame::World => circle(),
            MotionFrame::Surface => circle_on_plate(),
        }
    }

    /// The plate with its mass ×`mass_scale` and springs ×`stiffness_scale`, the springs'
    /// rest positions chosen so that `q = 0` is an equilibrium under gravity and the nominal
    /// pressing force at `p` (the plate stands level where the tool first presses).
    pub fn plate_env(mass_scale: f64, stiffness_scale: f64, p: &Vector3<f64>) -> Environment {
        let model = spring_plate(SE3::from_translation(Vector3::from(PLATE)), mass_scale);
        let n = model.dof();
        let mut d = Data::new(&model);
        let q0 = vec![0.0; n];
        let g = chaindyn::algorithms::gravity_torques(&model, &mut d, &q0).clone();
        let j = chaindyn::algorithms::tool_jacobian(&model, &mut d, &q0).clone();
        // Wrench on the plate at p: −F z; at the plate's tool origin E: [f; (p − E) × f].
        let f = Vector3::new(0.0, 0.0, -FORCE);
        let fe = chaindyn::spatial::vec6(&f, &(p - d.tool_pose.translation).cross(&f));
        let jtf = j.transpose() * nalgebra::DVector::from_column_slice(fe.as_slice());
        let k: Vec<f64> = STIFFNESS.iter().map(|k| k * stiffness_scale).collect();
        let rest: Vec<f64> = (0..n).map(|i| (g[i] - jtf[i]) / k[i]).collect();
        Environment::Passive(PassiveMechanism::new(model, k, rest, None).unwrap())
    }

    /// The environment (the plate with its mass ×`mass_scale` and springs ×`stiffness_scale`, or
    /// for `mass_scale = 0` a fixed table in its place: the reference without environment
    /// motion), the contact of `kind` on its surface and the task's controller (10 N, the
    /// circle in `frame`), for the robot body starting at `p`.
    pub fn task_plant(frame: MotionFrame, feedforward: bool, mass_scale: f64, stiffness_scale: f64, kind: ContactKind, p: &Vector3<f64>) -> (Environment, Contact, HybridController<Circle>) {
        let env = if mass_scale == 0.0 { Environment::Fixed { pose: SE3::from_translation(Vector3::from(PLATE)) } } else { plate_env(mass_scale, stiffness_scale, p) };
        let contact = Contact::new(kind, SE3::identity()).unwrap();
        let mut f2 = vec![0.0; contact.d()];
        f2[0] = FORCE;
        let gains = HybridGains { kp: 400.0, kd: 40.0, kp_rot: 400.0, kd_rot: 40.0, ki_force: 0.5 };
        let controller = HybridController::new(circle_in(frame), ForceProfile::constant(&f2), gains).in_frame(frame).with_constraint_feedforward(feedforward).unwrap();
        (env, contact, controller)
    }

    /// The simulation, the arm starting at the circle's first point, with the circle's velocity
    /// (`moving`) or at rest.
    pub fn simulation(mass_scale: f64, stiffness_scale: f64, kind: ContactKind, dt: f64, moving: bool) -> ContactSimulation<Circle> {
        simulation_in(MotionFrame::World, false, mass_scale, stiffness_scale, kind, dt, moving)
    }

    /// [`simulation`] with the circle expressed in `frame`, with or without the constraint-motion
    /// feedforward (the same start: the plate is level
    /// and at rest at t = 0, so C is the world-aligned frame at `PLATE`).
    pub fn simulation_in(frame: MotionFrame, feedforward: bool, mass_scale: f64, stiffness_scale: f64, kind: ContactKind, dt: f64, moving: bool) -> ContactSimulation<Circle> {
        let robot = panda(SE3::identity());
        let traj = circle();
        let start = traj.sample(0.0);
        let q0 = ik(&robot, &start.pose, &SEED);
        let qd0 = if moving { joint_rates(&robot, &q0, &start.twist) } else { vec![0.0; 7] };
        let (env, contact, controller) = task_plant(frame, feedforward, mass_scale, stiffness_scale, kind, &start.pose.translation);
        let (nqe, nve) = env.state_len();
        let options = ContactSimOptions { dt, posture: Some(Posture { q_rest: q0.clone(), kp: 20.0, kd: 5.0 }), ..Default::default() };
        ContactSimulation::new(robot, env, contact, controller, options, &q0, &qd0, &vec![0.0; nqe], &vec![0.0; nve]).unwrap()
    }

    /// The compliant-wrist robot: the Panda with its tool frame at a
    /// flange 5 cm beyond the hand, carrying a 0.8 kg end effector on a 6-axis spring-damper
    /// whose rest frame is 5 cm further along the flange's z-axis (so that, undeflected, the end
    /// effector's face is where the rigid arm's tool is). Each axis of the wrist is damped at
    /// ζ ≈ 0.7 for the end effector's own mass.
    pub fn panda_flange() -> Model {
        let opts = ArmOptions::new("panda_hand")
            .lock("panda_finger_joint1", 0.02)
            .lock("panda_finger_joint2", 0.02)
            .tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.05], [0.0, 0.0, 0.0]));
        Model::from_urdf_file(models_dir().join("panda.urdf"), &opts).unwrap()
    }

    pub const FLANGE_BANDWIDTH: f64 = 100.0;

    pub fn wrist() -> WristRobot {
        use chaindyn::spatial::Vec6;
        // A 6 × 6 × 4 cm box whose centre is 2 cm behind the face (towards the flange).
        let (m, a, c) = (0.8, 0.06, 0.04);
        let i = Matrix3::from_diagonal(&Vector3::new(m / 12.0 * (a * a + c * c), m / 12.0 * (a * a + c * c), m / 12.0 * (2.0 * a * a)));
        let body = RigidBody::new(m, Vector3::new(0.0, 0.0, -0.02), i).unwrap();
        let k = nalgebra::Matrix6::from_diagonal(&Vec6::new(2e4, 2e4, 3e4, 100.0, 100.0, 80.0));
        let b = nalgebra::Matrix6::from_diagonal(&Vec6::new(180.0, 180.0, 220.0, 0.36, 0.36, 0.3));
        let wrist = CompliantWrist { body, stiffness: k, damping: b, rest: SE3::from_xyz_rpy([0.0, 0.0, 0.05], [0.0; 3]), gravity: Vector3::new(0.0, 0.0, -9.81) };
        WristRobot { wrist, gains: FlangeGains::critical(FLANGE_BANDWIDTH) }
    }

    /// The task with the compliant-wrist robot: the end effector starts at the circle's first
    /// point (with the circle's velocity if `moving`), the arm at the flange target of the
    /// initial commanded wrench, moving rigidly with the end effector. Same controller, gains
    /// and plate as [`simulation`].
    pub fn wrist_simulation(mass_scale: f64, stiffness_scale: f64, kind: ContactKind, dt: f64, moving: bool) -> ContactSimulation<Circle> {
        wrist_simulation_in(MotionFrame::World, false, mass_scale, stiffness_scale, kind, dt, moving)
    }

    /// [`wrist_simulation`] with the circle expressed in `frame`.
    pub fn wrist_simulation_in(frame: MotionFrame, feedforward: bool, mass_scale: f64, stiffness_scale: f64, kind: ContactKind, dt: f64, moving: bool) -> ContactSimulation<Circle> {
        let robot = panda_flange();
        let wr = wrist();
        let traj = circle();
        let start = traj.sample(0.0);
        let ee_twist = if moving { start.twist } else { chaindyn::spatial::Vec6::zeros() };
        let (env, contact, controller) = task_plant(frame, feedforward, mass_scale, stiffness_scale, kind, &start.pose.translation);
        let (nqe, nve) = env.state_len();
        // A first guess of the arm at the undeflected flange, then the flange target.
        let q_guess = ik(&robot, &(start.pose * wr.wrist.rest.inverse()), &SEED);
        let options = ContactSimOptions { dt, posture: Some(Posture { q_rest: q_guess.clone(), kp: 20.0, kd: 5.0 }), ..Default::default() };
        let mut sim = ContactSimulation::with_wrist(robot.clone(), wr, env, contact, controller, options, &q_guess, &[0.0; 7], &start.pose, &ee_twist, &vec![0.0; nqe], &vec![0.0; nve]).unwrap();
        let flange = sim.flange_reference().unwrap().unwrap();
        let q0 = ik(&robot, &flange.pose, &q_guess);
        let qd0 = joint_rates(&robot, &q0, &flange.twist);
        sim.set_arm_state(&q0, &qd0).unwrap();
        sim
    }
}
