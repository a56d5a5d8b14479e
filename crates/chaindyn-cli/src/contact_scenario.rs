//! Contact scenarios (Featherstone's hybrid control): one arm's tool touches an environment
//! body whose dynamics the controller does not know. A scenario file with a `[robot]` table
//! is a contact scenario; see `examples/plate_circle.toml`.

use crate::scenario::{check_bound, check_force_bound, BoundValue, bounded, box_size, check_text, gain_warning, inertia_matrix, load_model, non_negative, physical, pose, run_length, ArmSpec, PoseSpec, ScenarioError};
use chaindyn::names::UnknownName;
use chaindyn::ContactError;
use chaindyn::IkError;
use chaindyn::kinematics::{inverse, IkOptions, IkWorkspace};
use chaindyn::contact::{Contact, ContactKind, Environment, PassiveMechanism, RigidBody};
use chaindyn::control::{Circle, ForceProfile, HybridController, HybridGains, MotionFrame, Posture};
use chaindyn::sim::{ContactChecks, ContactSimOptions, ContactSimulation, LimitPolicy, OnSeparation};
use chaindyn::{ArmOptions, Data, SE3};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::path::Path;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactScenario {
    pub simulation: ContactSimulationSpec,
    /// The arm in contact (an [`ArmSpec`] with optional posture gains, no name).
    pub robot: ArmSpec,
    pub environment: EnvironmentSpec,
    pub contact: ContactSpec,
    #[serde(default)]
    pub controller: HybridGainsSpec,
    pub reference: ContactReferenceSpec,
    /// Bounds the run must keep (`chaindyn simulate --strict` exits 3 when one fails).
    #[serde(default)]
    pub checks: Option<ContactChecksSpec>,
}

/// A contact scenario's `[checks]` table: the bounds and flags of the run's checks
/// ([`chaindyn::sim::checks::ContactChecks`]); an absent key keeps its default.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactChecksSpec {
    /// Peak motion error within the contact's freedoms (m, rad), or `false`.
    pub max_motion_error: Option<BoundValue>,
    /// Peak force error f₂ᶜ − f₂_d (N, N·m), or `false`.
    pub max_force_error: Option<BoundValue>,
    /// Peak constraint drift before projection (m, rad), or `false`.
    pub max_drift: Option<BoundValue>,
    /// No robot joint beyond a position or velocity limit (default true).
    pub limits: Option<bool>,
    /// The contact may separate or tip (default false).
    pub separation: Option<bool>,
    /// The scenario's load warnings allowed (default false).
    pub scenario_warnings: Option<bool>,
}

impl ContactChecksSpec {
    /// The checks: each bound a non-negative number or off, each absent key its default.
    pub fn build(spec: Option<&ContactChecksSpec>) -> Result<ContactChecks, String> {
        let d = ContactChecks::default();
        let Some(c) = spec else { return Ok(d) };
        Ok(ContactChecks {
            max_motion_error: check_bound(c.max_motion_error, "max_motion_error", d.max_motion_error)?,
            max_force_error: check_force_bound(c.max_force_error, "max_force_error")?,
            max_drift: check_bound(c.max_drift, "max_drift", d.max_drift)?,
            limits: c.limits.unwrap_or(d.limits),
            separation: c.separation.unwrap_or(d.separation),
            scenario_warnings: c.scenario_warnings.unwrap_or(d.scenario_warnings),
        })
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSimulationSpec {
    pub duration: f64,
    #[serde(default = "dt")]
    pub dt: f64,
    #[serde(default = "crate::scenario::default_log_rate")]
    pub log_rate: f64,
    /// `"stop"` (default): stop with an error when the robot would have to pull; `"bilateral"`:
    /// report it and continue as a bilateral contact.
    #[serde(default = "stop")]
    pub on_separation: String,
    /// As in two-arm scenarios: `"report"` (default) or `"stop"` at the first row with a joint
    /// beyond a limit.
    #[serde(default = "limits")]
    pub limits: String,
    /// As in two-arm scenarios: the largest number of steps and of logged messages per channel.
    #[serde(default)]
    pub max_steps: Option<u64>,
    #[serde(default)]
    pub max_log_messages: Option<u64>,
}

// The simulation keys' defaults are the core's (`ContactSimOptions::DEFAULT`).
fn dt() -> f64 {
    ContactSimOptions::DEFAULT.dt
}
fn stop() -> String {
    ContactSimOptions::DEFAULT.on_separation.name().into()
}
fn limits() -> String {
    ContactSimOptions::DEFAULT.limits.name().into()
}

/// `kind = "fixed" | "free_body" | "passive"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSpec {
    pub kind: String,
    /// fixed: the contact body's pose; free_body: its initial pose; passive: the mechanism's base.
    #[serde(default)]
    pub pose: PoseSpec,
    // free body
    pub mass: Option<f64>,
    pub size: Option<[f64; 3]>,
    pub inertia: Option<[[f64; 3]; 3]>,
    // passive mechanism
    pub model: Option<String>,
    pub urdf: Option<String>,
    pub tip: Option<String>,
    pub stiffness: Option<Vec<f64>>,
    /// Spring rest positions; default: the springs hold the mechanism at q = 0 under gravity
    /// and the nominal pressing force at the robot's initial tool position.
    pub rest: Option<Vec<f64>>,
    pub damping: Option<Vec<f64>>,
}

/// `kind = "point" | "face"`; `surface`: the contact frame on the environment body (z: the
/// surface normal, out of the body).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    pub kind: String,
    #[serde(default)]
    pub surface: PoseSpec,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HybridGainsSpec {
    pub kp: Option<f64>,
    pub kd: Option<f64>,
    pub kp_rot: Option<f64>,
    pub kd_rot: Option<f64>,
    /// Integral gain of the slower outer loop on f₂ᶜ (0: off).
    pub ki_force: Option<f64>,
    /// The constraint-motion feedforward (needs `reference.motion.frame = "surface"`).
    #[serde(default)]
    pub constraint_feedforward: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactReferenceSpec {
    pub motion: CircleSpec,
    pub force: ForceSpec,
}

/// The tool slides around a circle: `center`, `radius`, `period`, in the plane normal to `axis`
/// starting along `u`, keeping the orientation `rpy`, all in the world (`frame = "world"`, the
/// default) or in the contact frame (`frame = "surface"`: a circle drawn on the surface).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircleSpec {
    pub kind: String,
    #[serde(default = "world")]
    pub frame: String,
    pub center: [f64; 3],
    pub radius: f64,
    pub period: f64,
    #[serde(default = "z")]
    pub axis: [f64; 3],
    #[serde(default = "x")]
    pub u: [f64; 3],
    #[serde(default)]
    pub rpy: [f64; 3],
}

fn world() -> String {
    "world".into()
}
fn z() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn x() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}

/// The pressing force (N): `newtons` for the first constraint coordinate (the normal force).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSpec {
    pub newtons: f64,
}

/// A contact scenario ready to run.
pub struct BuiltContact {
    pub sim: ContactSimulation<Circle>,
    pub duration: f64,
    pub dt: f64,
    pub log_every: usize,
    /// The commanded constraint force coordinates f₂ (d entries) and the contact frame on the
    /// environment body.
    pub f2_ref: Vec<f64>,
    pub surface: SE3,
    pub text: String,
    /// The number of steps of the run (`duration / dt`, within `simulation.max_steps`).
    pub steps: usize,
    /// Doubts about the scenario that do not stop it (e.g. a step too large for the gains).
    pub warnings: Vec<String>,
    /// The `[checks]` table (the defaults without one).
    pub checks: ContactChecks,
    /// The robot's start configuration.
    pub q0: Vec<f64>,
    /// Whether `q0` was solved from `robot.start_pose` (by inverse kinematics) rather than given.
    pub q0_solved: bool,
}

/// Parse and build a contact scenario.
pub fn load(text: &str, file: &str, dir: &Path) -> Result<BuiltContact, ScenarioError> {
    let err = |message: String| ScenarioError::new(file, message);
    check_text(text).map_err(err)?;
    let s: ContactScenario = toml::from_str(text).map_err(|e| err(crate::scenario::toml_message(text, &e)))?;
    build(s, text, dir).map_err(err)
}

fn build(s: ContactScenario, text: &str, dir: &Path) -> Result<BuiltContact, String> {
    let sim = &s.simulation;
    let (steps, log_every) = run_length(sim.duration, sim.dt, sim.log_rate, sim.max_steps, sim.max_log_messages)?;
    let (duration, dt) = (sim.duration, sim.dt);
    let mut warnings = Vec::new();
    let on_separation = OnSeparation::parse(&s.simulation.on_separation).map_err(|e| format!("simulation.on_separation: {e}"))?;
    let checks = ContactChecksSpec::build(s.checks.as_ref())?;
    let limits = LimitPolicy::parse(&s.simulation.limits).map_err(|e| format!("simulation.limits: {e}"))?;
    let r = &s.robot;
    if r.name.is_some() {
        return Err("robot.name: not a key of a contact scenario's robot (it is logged as \"robot\")".into());
    }
    let robot = r.load("robot", dir)?;
    let q0: Vec<f64> = match (&r.start_pose, &r.q0) {
        (Some(p), seed) => {
            let target = pose(p, "robot.start_pose")?;
            let mut ws = IkWorkspace::new(&robot);
            ws.set_arm_name("robot");
            match inverse(&robot, &mut ws, &target, seed.as_deref(), &IkOptions::default()) {
                Ok(q) => q.to_vec(),
                Err(IkError::NotFound { position_error, orientation_error, runs, .. }) => {
                    return Err(format!(
                        "robot.start_pose: no configuration of the robot within its joint limits puts its tool there (best residual {position_error:.3e} m, {orientation_error:.3e} rad after {runs} runs); move the start pose or the robot's base"
                    ))
                }
                Err(e) => return Err(format!("robot.start_pose: {e}")),
            }
        }
        (None, Some(q0)) => q0.clone(),
        (None, None) => {
            return Err(format!(
                "robot.q0: missing: give the initial configuration ({} values: {}), or give robot.start_pose (the tool frame's world pose at t = 0) to have it solved",
                robot.dof(),
                robot.joint_names().join(", ")
            ))
        }
    };
    let e = &s.environment;
    let env_pose = pose(&e.pose, "environment.pose")?;
    let env = match e.kind.as_str() {
        "fixed" => Environment::Fixed { pose: env_pose },
        "free_body" => {
            let mass = physical(e.mass.ok_or("environment.mass: missing, expected a number")?, "environment.mass")?;
            let inertia = match (e.size, e.inertia) {
                (Some(size), None) => {
                    box_size(&size, "environment.size")?;
                    let [a, b, c] = size;
                    Matrix3::from_diagonal(&Vector3::new(b * b + c * c, a * a + c * c, a * a + b * b)) * (mass / 12.0)
                }
                (None, Some(i)) => inertia_matrix(&i, "environment.inertia")?,
                _ => return Err("environment: a free body needs `size` (a solid box) or `inertia`".into()),
            };
            let body = RigidBody::new(mass, Vector3::zeros(), inertia).map_err(|e| format!("environment: {e}"))?;
            Environment::FreeBody { body, gravity: *robot.gravity() }
        }
        "passive" => {
            let tip = e.tip.clone().ok_or("environment.tip: missing, expected the contact link's name")?;
            let m = load_model(&e.model, &e.urdf, &ArmOptions::new(tip).base_pose(env_pose), dir, "environment", chaindyn::models::ENVIRONMENTS)?;
            let n = m.dof();
            let joints = m.joint_names().join(", ");
            let k = e.stiffness.clone().ok_or("environment.stiffness: missing, expected one spring stiffness per joint")?;
            if k.len() != n {
                return Err(format!("environment.stiffness: expected {n} values ({joints}), got {}", k.len()));
            }
            for (i, x) in k.iter().enumerate() {
                bounded(*x, &format!("environment.stiffness[{i}] ({})", m.joint_names()[i]))?;
            }
            if let Some(d) = &e.damping {
                if d.len() != n {
                    return Err(format!("environment.damping: expected {n} values ({joints}), got {}", d.len()));
                }
                for (i, x) in d.iter().enumerate() {
                    bounded(*x, &format!("environment.damping[{i}] ({})", m.joint_names()[i]))?;
                }
            }
            let rest = match &e.rest {
                Some(r) => {
                    if r.len() != n {
                        return Err(format!("environment.rest: expected {n} values ({joints}), got {}", r.len()));
                    }
                    for (i, x) in r.iter().enumerate() {
                        bounded(*x, &format!("environment.rest[{i}] ({})", m.joint_names()[i]))?;
                    }
                    r.clone()
                }
                None => {
                    // Springs that hold the mechanism at q = 0 under gravity and the nominal
                    // pressing force, applied along the surface normal at the robot's initial
                    // tool position: the run starts in equilibrium.
                    let mut md = Data::new(&m);
                    let zero = vec![0.0; n];
                    let g = chaindyn::algorithms::gravity_torques(&m, &mut md, &zero).clone();
                    let j = chaindyn::algorithms::tool_jacobian(&m, &mut md, &zero).clone();
                    let surface = md.tool_pose * s.contact.surface.se3();
                    let mut rd = Data::new(&robot);
                    chaindyn::algorithms::forward_kinematics(&robot, &mut rd, &q0);
                    let p = rd.tool_pose.translation;
                    let f = surface.rotation.column(2) * (-s.reference.force.newtons);
                    let wrench = chaindyn::spatial::vec6(&f, &(p - md.tool_pose.translation).cross(&f));
                    let jtf = j.transpose() * nalgebra::DVector::from_column_slice(wrench.as_slice());
                    let rest: Vec<f64> = (0..n).map(|i| if k[i] > 0.0 { (g[i] - jtf[i]) / k[i] } else { 0.0 }).collect();
                    for (i, x) in rest.iter().enumerate() {
                        bounded(*x, &format!("environment.rest[{i}] ({}, the default from the stiffness and the pressing force)", m.joint_names()[i]))?;
                    }
                    rest
                }
            };
            let joint_names = m.joint_names().to_vec();
            let mech = PassiveMechanism::new(m, k, rest, e.damping.clone()).map_err(|e| match e {
                ContactError::Negative { what, index, value } => format!("environment.{what}[{index}] ({}): expected a non-negative number, got {value}", joint_names[index]),
                e => format!("environment: {e}"),
            })?;
            Environment::Passive(mech)
        }
        k => return Err(format!("environment.kind: {}", UnknownName::new(Environment::NAMES, k))),
    };
    let kind = ContactKind::parse(&s.contact.kind).map_err(|e| format!("contact.kind: {e}"))?;
    let surface = pose(&s.contact.surface, "contact.surface")?;
    let contact = Contact::new(kind, surface).map_err(|e| format!("contact: {e}"))?;
    let m = &s.reference.motion;
    if m.kind != "circle" {
        return Err(format!("reference.motion.kind: expected \"circle\", got \"{}\"", m.kind));
    }
    for k in 0..3 {
        bounded(m.center[k], &format!("reference.motion.center[{k}]"))?;
        bounded(m.axis[k], &format!("reference.motion.axis[{k}]"))?;
        bounded(m.u[k], &format!("reference.motion.u[{k}]"))?;
        bounded(m.rpy[k], &format!("reference.motion.rpy[{k}]"))?;
    }
    let axis = Vector3::from(m.axis);
    let u = Vector3::from(m.u);
    if axis.norm() < 1e-9 || u.norm() < 1e-9 || axis.normalize().cross(&u.normalize()).norm() < 1e-6 {
        return Err("reference.motion: `axis` and `u` must be non-zero and not parallel".into());
    }
    // `u` made perpendicular to the axis; Circle::new normalises both.
    let u = u - axis.normalize() * axis.normalize().dot(&u);
    let radius = bounded(m.radius, "reference.motion.radius")?;
    let period = bounded(m.period, "reference.motion.period")?;
    let circle = Circle::new(Vector3::from(m.center), axis, u, radius, period, SE3::from_xyz_rpy([0.0; 3], m.rpy).rotation).map_err(|e| match e {
        ContactError::NotPositive { what, value } => format!("reference.motion.{what}: expected a positive number, got {value}"),
        e => format!("reference.motion: {e}"),
    })?;
    let d = contact.d();
    let mut f2 = vec![0.0; d];
    f2[0] = bounded(s.reference.force.newtons, "reference.force.newtons")?;
    let g = &s.controller;
    let d = HybridGains::DEFAULT;
    let gains = HybridGains { kp: g.kp.unwrap_or(d.kp), kd: g.kd.unwrap_or(d.kd), kp_rot: g.kp_rot.unwrap_or(d.kp_rot), kd_rot: g.kd_rot.unwrap_or(d.kd_rot), ki_force: g.ki_force.unwrap_or(d.ki_force) };
    gains.check().map_err(|e| match e {
        ContactError::NotNonNegative { what, value } => non_negative(value, &format!("controller.{what}")).map_or_else(|m| m, |_| format!("controller: {e}")),
        e => format!("controller: {e}"),
    })?;
    warnings.extend(gain_warning(dt, gains.kp, gains.kd, "controller.kp/kd"));
    warnings.extend(gain_warning(dt, gains.kp_rot, gains.kd_rot, "controller.kp_rot/kd_rot"));
    let frame = MotionFrame::parse(&m.frame).map_err(|e| format!("reference.motion.frame: {e}"))?;
    let controller = HybridController::new(circle, ForceProfile::constant(&f2), gains).in_frame(frame).with_constraint_feedforward(g.constraint_feedforward).map_err(|e| match e {
        ContactError::FeedforwardNeedsSurfaceFrame => "controller.constraint_feedforward: needs reference.motion.frame = \"surface\" (the circle relative to the contact frame)".to_string(),
        e => format!("controller: {e}"),
    })?;
    let f2_ref = f2.clone();
    let posture_kp = non_negative(r.posture_kp.unwrap_or(Posture::DEFAULT_KP), "robot.posture_kp")?;
    let posture_kd = non_negative(r.posture_kd.unwrap_or(Posture::DEFAULT_KD), "robot.posture_kd")?;
    warnings.extend(gain_warning(dt, posture_kp, posture_kd, "robot.posture_kp/posture_kd"));
    let posture = Some(Posture { q_rest: q0.clone(), kp: posture_kp, kd: posture_kd });
    let options = ContactSimOptions { dt, on_separation, posture, limits, ..ContactSimOptions::default() };
    let (nqe, nve) = env.state_len();
    let qe = match &env {
        Environment::FreeBody { .. } => Environment::free_body_state(&env_pose),
        _ => vec![0.0; nqe],
    };
    let nq = robot.dof();
    let sim = ContactSimulation::new(robot, env, contact, controller, options, &q0, &vec![0.0; nq], &qe, &vec![0.0; nve])
        .map_err(|e| format!("robot.q0: the tool cannot be placed in contact with the environment from this configuration ({e}); give q0 with the tool on the contact frame, or robot.start_pose (the tool frame's world pose at t = 0) to have it solved"))?;
    let q0_solved = r.start_pose.is_some();
    Ok(BuiltContact { sim, duration, dt, log_every, f2_ref, surface, text: text.to_string(), steps, warnings, checks, q0, q0_solved })
}
