//! Scenario files (TOML): what to simulate, read strictly — unknown keys, wrong types and
//! values that cannot be honoured are errors naming the file, the key and what was expected.

use chaindyn::closed_chain::{project_configuration, DualArmData, DualArmModel, RigidObject};
use chaindyn::control::{DecoupledController, Gains, MotionReduction, PoseReference, Schedule, WrenchReference};
use chaindyn::sim::{Integrator, SimOptions};
use chaindyn::spatial::{axis_angle, Vec6, SE3};
use chaindyn::{ArmOptions, Model};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The robot descriptions shipped with chaindyn, by name.
pub const SHIPPED_MODELS: &[(&str, &str)] = &[("panda", include_str!("../../../models/panda.urdf")), ("ur5", include_str!("../../../models/ur5.urdf"))];

/// The embedded default scenario (also `examples/lift.toml`).
pub const DEFAULT_SCENARIO: &str = include_str!("../../../examples/lift.toml");

/// A scenario error: one line naming the file, the key and what was expected.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct ScenarioError {
    pub file: String,
    pub message: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub simulation: SimulationSpec,
    pub arm: Vec<ArmSpec>,
    pub object: ObjectSpec,
    #[serde(default)]
    pub load_distribution: Option<ScheduleSpec>,
    #[serde(default)]
    pub controller: ControllerSpec,
    #[serde(default)]
    pub reference: ReferenceSpec,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    pub duration: f64,
    #[serde(default = "default_dt")]
    pub dt: f64,
    #[serde(default = "default_integrator")]
    pub integrator: String,
    #[serde(default = "default_log_rate")]
    pub log_rate: f64,
    #[serde(default = "yes")]
    pub torque_limits: bool,
    #[serde(default)]
    pub damping: Option<Vec<f64>>,
}

fn default_dt() -> f64 {
    1e-3
}
fn default_integrator() -> String {
    "rk4".into()
}
fn default_log_rate() -> f64 {
    100.0
}
fn yes() -> bool {
    true
}

/// A pose as `xyz` (m) and `rpy` (rad, URDF convention).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    #[serde(default)]
    pub xyz: [f64; 3],
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl PoseSpec {
    pub fn se3(&self) -> SE3 {
        SE3::from_xyz_rpy(self.xyz, self.rpy)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    #[serde(default)]
    pub name: Option<String>,
    /// A shipped model name (`panda`, `ur5`) …
    #[serde(default)]
    pub model: Option<String>,
    /// … or a URDF file, relative to the scenario file.
    #[serde(default)]
    pub urdf: Option<String>,
    pub tip: String,
    #[serde(default)]
    pub base: Option<String>,
    #[serde(default)]
    pub base_pose: PoseSpec,
    #[serde(default)]
    pub tool_pose: PoseSpec,
    #[serde(default)]
    pub locked: BTreeMap<String, f64>,
    pub q0: Vec<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    pub mass: f64,
    /// A solid box of these side lengths (m) …
    #[serde(default)]
    pub size: Option<[f64; 3]>,
    /// … or the rotational inertia about the centre of mass, object frame (kg m²).
    #[serde(default)]
    pub inertia: Option<[[f64; 3]; 3]>,
    /// Pose of each grasp frame in the object frame.
    pub grasps: [PoseSpec; 2],
}

/// A scalar over time: `kind = "constant" | "step" | "ramp"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleSpec {
    #[serde(default = "constant")]
    pub kind: String,
    pub c1: Option<f64>,
    pub before: Option<f64>,
    pub after: Option<f64>,
    pub at: Option<f64>,
    pub from: Option<f64>,
    pub to: Option<f64>,
    pub start: Option<f64>,
    pub duration: Option<f64>,
}

fn constant() -> String {
    "constant".into()
}

/// A number for all six axes or six numbers `[linear; angular]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum Gain6 {
    All(f64),
    Each([f64; 6]),
}

impl Gain6 {
    fn vec(&self) -> Vec6 {
        match self {
            Gain6::All(g) => Vec6::repeat(*g),
            Gain6::Each(g) => Vec6::from_column_slice(g),
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    #[serde(default)]
    pub reduction: Option<String>,
    pub kp: Option<Gain6>,
    pub kd: Option<Gain6>,
    pub ki: Option<Gain6>,
    pub posture_kp: Option<f64>,
    pub posture_kd: Option<f64>,
    /// The controller's own model of the object (defaults to the true object).
    #[serde(default)]
    pub object: Option<ObjectOverride>,
}

/// Differences of the controller's object model from the true one.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectOverride {
    pub mass: Option<f64>,
    pub size: Option<[f64; 3]>,
    pub inertia: Option<[[f64; 3]; 3]>,
    pub grasps: Option<[PoseSpec; 2]>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    #[serde(default)]
    pub pose: Option<PoseRefSpec>,
    #[serde(default)]
    pub squeeze: Option<SqueezeSpec>,
}

/// `kind = "hold" | "minimum_jerk" | "sinusoid"`; displacements are relative to the object's
/// initial pose: `translation` (m, world) and `rotation` (a rotation vector in degrees, world).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseRefSpec {
    pub kind: String,
    #[serde(default)]
    pub translation: [f64; 3],
    #[serde(default)]
    pub rotation: [f64; 3],
    pub start: Option<f64>,
    pub duration: Option<f64>,
    pub frequency: Option<f64>,
    #[serde(default)]
    pub phase: f64,
}

/// The internal-wrench reference: `kind = "constant" | "step"`, a squeeze in newtons along the
/// line between the grasps, or a full `wrench` (object frame, [force; torque]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SqueezeSpec {
    #[serde(default = "constant")]
    pub kind: String,
    pub newtons: Option<f64>,
    pub wrench: Option<[f64; 6]>,
    pub before: Option<f64>,
    pub after: Option<f64>,
    pub at: Option<f64>,
}

/// The largest joint change (rad or m) accepted when closing the chain from the given `q0`.
pub const MAX_CLOSING_MOVE: f64 = 0.05;

/// Everything needed to run.
pub struct Built {
    pub names: [String; 2],
    pub plant: DualArmModel,
    pub controller: DecoupledController,
    pub options: SimOptions,
    pub q0: Vec<f64>,
    pub duration: f64,
    pub log_rate: f64,
    pub box_size: Option<[f64; 3]>,
    pub text: String,
}

/// Parse and build a scenario. `file` names it in errors; `dir` resolves relative URDF paths.
pub fn load(text: &str, file: &str, dir: &Path) -> Result<Built, ScenarioError> {
    let err = |message: String| ScenarioError { file: file.to_string(), message };
    let scenario: Scenario = toml::from_str(text).map_err(|e| err(toml_message(text, &e)))?;
    build(scenario, text, dir).map_err(err)
}

/// Read a scenario file.
pub fn load_file(path: &Path) -> Result<Built, ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError { file: file.clone(), message: format!("cannot read: {e}") })?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    load(&text, &file, &dir)
}

/// `line L, column C: key `table.key`: message` from a TOML error.
pub(crate) fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else { return msg };
    let start = span.start.min(text.len());
    let before = &text[..start];
    let line_no = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
    let col = start - line_start + 1;
    let line = text[line_start..].lines().next().unwrap_or("");
    // The key on this line (if the error is at or after its `=`), inside the table it is in.
    let key = line.split_once('=').map(|(k, _)| k.trim().trim_matches('"').to_string()).filter(|k| !k.is_empty() && !k.starts_with('['));
    let mut table = String::new();
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    for l in text[..line_start].lines() {
        let l = l.trim();
        if let Some(name) = l.strip_prefix("[[").and_then(|r| r.split_once("]]")).map(|(n, _)| n.trim().to_string()) {
            let c = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{c}]");
            *c += 1;
        } else if let Some(name) = l.strip_prefix('[').and_then(|r| r.split_once(']')).map(|(n, _)| n.trim().to_string()) {
            table = name;
        }
    }
    match key {
        Some(k) if table.is_empty() => format!("line {line_no}, column {col}: key `{k}`: {msg}"),
        Some(k) => format!("line {line_no}, column {col}: key `{table}.{k}`: {msg}"),
        None => format!("line {line_no}, column {col}: {msg}"),
    }
}

fn need(v: Option<f64>, what: &str) -> Result<f64, String> {
    v.ok_or_else(|| format!("{what}: missing, expected a number"))
}

fn finite(v: f64, what: &str) -> Result<f64, String> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{what}: expected a finite number, got {v}"))
    }
}

pub(crate) fn positive(v: f64, what: &str) -> Result<f64, String> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{what}: expected a positive number, got {v}"))
    }
}

fn schedule(s: &ScheduleSpec, what: &str) -> Result<Schedule, String> {
    let sch = match s.kind.as_str() {
        "constant" => Schedule::Constant(need(s.c1, &format!("{what}.c1"))?),
        "step" => Schedule::Step { before: need(s.before, &format!("{what}.before"))?, after: need(s.after, &format!("{what}.after"))?, at: need(s.at, &format!("{what}.at"))? },
        "ramp" => Schedule::Ramp {
            from: need(s.from, &format!("{what}.from"))?,
            to: need(s.to, &format!("{what}.to"))?,
            start: need(s.start, &format!("{what}.start"))?,
            duration: positive(need(s.duration, &format!("{what}.duration"))?, &format!("{what}.duration"))?,
        },
        k => return Err(format!("{what}.kind: expected \"constant\", \"step\" or \"ramp\", got \"{k}\"")),
    };
    if !sch.within(0.0, 1.0) {
        return Err(format!("{what}: the load distribution c1 must stay within [0, 1]"));
    }
    Ok(sch)
}

fn object(o: &ObjectSpec, what: &str) -> Result<RigidObject, String> {
    let grasps = [o.grasps[0].se3(), o.grasps[1].se3()];
    positive(o.mass, &format!("{what}.mass"))?;
    let r = match (o.size, o.inertia) {
        (Some(size), None) => {
            for (k, s) in size.iter().enumerate() {
                positive(*s, &format!("{what}.size[{k}]"))?;
            }
            RigidObject::solid_box(o.mass, size, grasps)
        }
        (None, Some(i)) => RigidObject::new(o.mass, Matrix3::from_fn(|r, c| i[r][c]), grasps),
        (None, None) => return Err(format!("{what}: expected `size` (a solid box) or `inertia`")),
        (Some(_), Some(_)) => return Err(format!("{what}: give `size` or `inertia`, not both")),
    };
    r.map_err(|e| format!("{what}: {e}"))
}

/// A model from a shipped description (`model = "name"`) or a URDF file relative to the
/// scenario (`urdf = "path"`), exactly one of the two; `what` names the table in errors.
pub(crate) fn load_model(model: &Option<String>, urdf: &Option<String>, opts: &ArmOptions, dir: &Path, what: &str, shipped: &[(&str, &str)]) -> Result<Model, String> {
    match (model, urdf) {
        (Some(m), None) => {
            let text = shipped.iter().find(|(n, _)| n == m).map(|(_, u)| *u).ok_or_else(|| {
                format!("{what}.model: unknown shipped model \"{m}\", expected one of {}", shipped.iter().map(|(n, _)| format!("\"{n}\"")).collect::<Vec<_>>().join(", "))
            })?;
            Model::from_urdf_str(text, opts).map_err(|e| format!("{what}.model \"{m}\": {e}"))
        }
        (None, Some(p)) => Model::from_urdf_file(dir.join(p), opts).map_err(|e| format!("{what}.urdf: {e}")),
        _ => Err(format!("{what}: expected exactly one of `model` (a shipped model name) or `urdf` (a file)")),
    }
}

fn arm(spec: &ArmSpec, index: usize, dir: &Path) -> Result<(String, Model), String> {
    let what = format!("arm[{index}]");
    let name = spec.name.clone().unwrap_or_else(|| format!("arm{}", index + 1));
    let mut opts = ArmOptions::new(spec.tip.clone()).base_pose(spec.base_pose.se3()).tool_pose(spec.tool_pose.se3());
    opts.base_link = spec.base.clone();
    opts.locked = spec.locked.iter().map(|(k, v)| (k.clone(), *v)).collect();
    let model = load_model(&spec.model, &spec.urdf, &opts, dir, &what, SHIPPED_MODELS)?;
    if spec.q0.len() != model.dof() {
        return Err(format!("{what}.q0: expected {} joint values ({}), got {}", model.dof(), model.joint_names().join(", "), spec.q0.len()));
    }
    for (k, v) in spec.q0.iter().enumerate() {
        finite(*v, &format!("{what}.q0[{k}]"))?;
    }
    Ok((name, model))
}

fn build(s: Scenario, text: &str, dir: &Path) -> Result<Built, String> {
    let sim = &s.simulation;
    let duration = positive(sim.duration, "simulation.duration")?;
    let dt = positive(sim.dt, "simulation.dt")?;
    let log_rate = positive(sim.log_rate, "simulation.log_rate")?;
    let integrator = match sim.integrator.as_str() {
        "rk4" => Integrator::Rk4,
        "euler" => Integrator::SemiImplicitEuler,
        k => return Err(format!("simulation.integrator: expected \"rk4\" or \"euler\", got \"{k}\"")),
    };
    if s.arm.len() != 2 {
        return Err(format!("arm: expected two [[arm]] tables, got {}", s.arm.len()));
    }
    let (n1, a1) = arm(&s.arm[0], 0, dir)?;
    let (n2, a2) = arm(&s.arm[1], 1, dir)?;
    if n1 == n2 {
        return Err(format!("arm[1].name: \"{n2}\" is the name of arm[0] too"));
    }
    let obj = object(&s.object, "object")?;
    let c1 = match &s.load_distribution {
        Some(spec) => schedule(spec, "load_distribution")?,
        None => Schedule::Constant(0.5),
    };
    let plant = DualArmModel::new(a1, a2, obj.clone(), c1.sample(0.0)).map_err(|e| format!("arm: {e}"))?;
    let n = plant.dof();
    let mut q0: Vec<f64> = s.arm[0].q0.iter().chain(&s.arm[1].q0).copied().collect();
    let given = q0.clone();
    project_configuration(&plant, &mut DualArmData::new(&plant), &mut q0, 1e-12, 100)
        .map_err(|e| format!("arm.q0: the initial configuration cannot be closed onto the chain holding the object ({e})"))?;
    // Closing may move the joints a little (rounded figures); a large move means q0 was not a
    // grasp of the object at all.
    let moved = q0.iter().zip(&given).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    if moved > MAX_CLOSING_MOVE {
        return Err(format!(
            "arm.q0: the initial configuration cannot be closed onto the chain holding the object near where it is given (closing it moves a joint by {moved:.3} rad > {MAX_CLOSING_MOVE}); give q0 with the tools at the grasp frames"
        ));
    }
    let damping = match &sim.damping {
        Some(d) if d.len() != n => return Err(format!("simulation.damping: expected {n} values, got {}", d.len())),
        Some(d) if d.iter().any(|x| !(x.is_finite() && *x >= 0.0)) => return Err("simulation.damping: expected finite non-negative values".into()),
        d => d.clone(),
    };
    let record_every = ((1.0 / log_rate) / dt).round().max(1.0) as usize;
    let options = SimOptions { dt, integrator, damping, torque_limits: sim.torque_limits, record_every, ..SimOptions::default() };

    // The controller, with its own model of the object.
    let c = &s.controller;
    let ctrl_object = match &c.object {
        None => obj.clone(),
        Some(o) => {
            let spec = ObjectSpec {
                mass: o.mass.unwrap_or(s.object.mass),
                size: if o.inertia.is_some() { None } else { o.size.or(s.object.size) },
                inertia: if o.size.is_some() { None } else { o.inertia.or(s.object.inertia) },
                grasps: o.grasps.clone().unwrap_or_else(|| s.object.grasps.clone()),
            };
            object(&spec, "controller.object")?
        }
    };
    let kind = match c.reduction.as_deref().unwrap_or("object") {
        "object" => MotionReduction::Object,
        "joints" => MotionReduction::Joints,
        k => return Err(format!("controller.reduction: expected \"object\" or \"joints\", got \"{k}\"")),
    };
    let mut ctrl = DecoupledController::new(plant.with_object(ctrl_object), kind, &q0).map_err(|e| format!("controller: {e}"))?;
    let d = Gains::default();
    ctrl.gains = Gains {
        kp: c.kp.as_ref().map(Gain6::vec).unwrap_or(d.kp),
        kd: c.kd.as_ref().map(Gain6::vec).unwrap_or(d.kd),
        ki: c.ki.as_ref().map(Gain6::vec).unwrap_or(d.ki),
        posture_kp: c.posture_kp.unwrap_or(d.posture_kp),
        posture_kd: c.posture_kd.unwrap_or(d.posture_kd),
    };
    for (name, g) in [("kp", ctrl.gains.kp), ("kd", ctrl.gains.kd), ("ki", ctrl.gains.ki)] {
        if g.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(format!("controller.{name}: expected non-negative gains"));
        }
    }
    ctrl.c1 = c1;
    let start = ctrl.data().object_pose;
    if let Some(p) = &s.reference.pose {
        let tr = Vector3::from(p.translation);
        let rv = Vector3::from(p.rotation) * std::f64::consts::PI / 180.0;
        let rot = if rv.norm() > 0.0 { axis_angle(&rv.normalize(), rv.norm()) } else { Matrix3::identity() };
        ctrl.pose = match p.kind.as_str() {
            "hold" => PoseReference::Hold(SE3::new(rot * start.rotation, start.translation + tr)),
            "minimum_jerk" => PoseReference::MinimumJerk {
                from: start,
                to: SE3::new(rot * start.rotation, start.translation + tr),
                start: finite(p.start.unwrap_or(0.0), "reference.pose.start")?,
                duration: positive(need(p.duration, "reference.pose.duration")?, "reference.pose.duration")?,
            },
            "sinusoid" => {
                let mut amp = Vec6::zeros();
                amp.fixed_rows_mut::<3>(0).copy_from(&tr);
                amp.fixed_rows_mut::<3>(3).copy_from(&rv);
                PoseReference::Sinusoid { center: start, amplitude: amp, frequency: positive(need(p.frequency, "reference.pose.frequency")?, "reference.pose.frequency")?, phase: p.phase }
            }
            k => return Err(format!("reference.pose.kind: expected \"hold\", \"minimum_jerk\" or \"sinusoid\", got \"{k}\"")),
        };
    }
    if let Some(sq) = &s.reference.squeeze {
        let g = plant.object().grasps();
        let along = |newtons: f64| WrenchReference::squeeze(&g[0].translation, &g[1].translation, newtons);
        let level = |v: Option<f64>, key: &str| -> Result<Vec6, String> { Ok(along(finite(need(v, key)?, key)?)) };
        ctrl.eps = match sq.kind.as_str() {
            "constant" => match (sq.newtons, sq.wrench) {
                (Some(n), None) => WrenchReference::Constant(along(finite(n, "reference.squeeze.newtons")?)),
                (None, Some(w)) => WrenchReference::Constant(Vec6::from_column_slice(&w)),
                _ => return Err("reference.squeeze: expected `newtons` (along the grasp line) or `wrench` (6 numbers, object frame)".into()),
            },
            "step" => WrenchReference::Step {
                before: level(sq.before, "reference.squeeze.before")?,
                after: level(sq.after, "reference.squeeze.after")?,
                at: finite(need(sq.at, "reference.squeeze.at")?, "reference.squeeze.at")?,
            },
            k => return Err(format!("reference.squeeze.kind: expected \"constant\" or \"step\", got \"{k}\"")),
        };
    }
    Ok(Built {
        names: [n1, n2],
        plant,
        controller: ctrl,
        options,
        q0,
        duration,
        log_rate,
        box_size: s.object.size,
        text: text.to_string(),
    })
}
