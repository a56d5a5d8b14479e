//! Scenario files (TOML): what to simulate, read strictly — unknown keys, wrong types and
//! values that cannot be honoured are errors naming the file, the key and what was expected.

use chaindyn::closed_chain::{project_configuration, DualArmData, DualArmModel, GraspContact, GraspWorkspace, RigidObject};
use chaindyn::closed_chain::grasp_contact::check_figure;
use chaindyn::kinematics::IkOptions;
use chaindyn::error::{Num, SimOptionsError};
use chaindyn::RunLengthError;
use chaindyn::{GraspError, IkError};
use chaindyn::names::UnknownName;
use chaindyn::control::internal_force::LOAD_KINDS;
use chaindyn::control::{DecoupledController, ForcePolicy, Gains, InternalForceArgError, InternalForceArgs, InternalForceKind, InternalForcePolicy, LoadDistribution, MotionReduction, PoseReference, Schedule, WrenchReference};
use chaindyn::sim::{Checks, DropPolicy, ForceBound, GraspPlant, Integrator, LimitPolicy, SimOptions, SlipPolicy};
use chaindyn::spatial::{axis_angle, Vec6, SE3};
use chaindyn::{ArmOptions, Model};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    /// How the controller chooses its internal wrench (`policy = "fixed" | "friction"`).
    #[serde(default)]
    pub internal_force: Option<InternalForceSpec>,
    #[serde(default)]
    pub controller: ControllerSpec,
    #[serde(default)]
    pub reference: ReferenceSpec,
    /// Bounds the run must keep (`chaindyn simulate --strict` exits 3 when one fails).
    #[serde(default)]
    pub checks: Option<ChecksSpec>,
}

/// A two-arm scenario's `[checks]` table: the bounds and flags of the run's checks
/// ([`chaindyn::sim::checks::Checks`]); an absent key keeps its default.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChecksSpec {
    /// Peak translational pose error (m), or `false`.
    pub max_pose_error: Option<BoundValue>,
    /// Peak orientation error (deg), or `false`.
    pub max_orientation_error: Option<BoundValue>,
    /// Peak force part of |ε − ε_ref| (N), or `false`.
    pub max_eps_error: Option<BoundValue>,
    /// Peak moment part of |ε − ε_ref| (N·m), or `false`.
    pub max_eps_moment_error: Option<BoundValue>,
    /// Peak translational closure error (m), or `false`.
    pub max_closure_error: Option<BoundValue>,
    /// Peak rotational closure error (rad), or `false`.
    pub max_closure_rotation: Option<BoundValue>,
    /// No joint beyond a position or velocity limit (default true).
    pub limits: Option<bool>,
    /// Clipped torques allowed (default false).
    pub saturation: Option<bool>,
    /// Smallest grasp margin allowed (rigid grasps pass), or `false`.
    pub min_grasp_margin: Option<BoundValue>,
    /// Rows at which the force policy's program was infeasible allowed (default false).
    pub policy_fallback: Option<bool>,
    /// Rows at which the plant missed the force policy's solved plan allowed (default false).
    pub policy_violated: Option<bool>,
    /// The scenario's load warnings allowed (default false).
    pub scenario_warnings: Option<bool>,
    /// The pre-flight reach check of the pose reference (default true).
    pub reach: Option<bool>,
}

/// The value of a numeric key of a `[checks]` table: a number, or `false` to switch the
/// check off (`true` is refused: a bound has to be stated).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BoundValue {
    /// A bound.
    Number(f64),
    /// `true` or `false`.
    Flag(bool),
}

impl<'de> Deserialize<'de> for BoundValue {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = BoundValue;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a non-negative number, or false to switch the check off")
            }
            fn visit_bool<E>(self, b: bool) -> Result<BoundValue, E> {
                Ok(BoundValue::Flag(b))
            }
            fn visit_f64<E>(self, x: f64) -> Result<BoundValue, E> {
                Ok(BoundValue::Number(x))
            }
            fn visit_i64<E>(self, x: i64) -> Result<BoundValue, E> {
                Ok(BoundValue::Number(x as f64))
            }
            fn visit_u64<E>(self, x: u64) -> Result<BoundValue, E> {
                Ok(BoundValue::Number(x as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// A bound of a `[checks]` table: absent, `default`; `false`, off; else a non-negative number.
pub(crate) fn check_bound(v: Option<BoundValue>, key: &str, default: Option<f64>) -> Result<Option<f64>, String> {
    match v {
        None => Ok(default),
        Some(BoundValue::Flag(false)) => Ok(None),
        Some(BoundValue::Flag(true)) => Err(format!("checks.{key} = true: give the bound (a non-negative number), or false to switch the check off")),
        Some(BoundValue::Number(x)) => non_negative(x, &format!("checks.{key}")).map(Some),
    }
}

/// A force bound of a `[checks]` table: absent, the default rule; `false`, off; else newtons.
pub(crate) fn check_force_bound(v: Option<BoundValue>, key: &str) -> Result<ForceBound, String> {
    Ok(match v {
        None => ForceBound::Relative,
        v => check_bound(v, key, None)?.map_or(ForceBound::Off, ForceBound::Max),
    })
}

impl ChecksSpec {
    /// The checks: each bound a non-negative number or off, each absent key its default.
    pub fn build(spec: Option<&ChecksSpec>) -> Result<Checks, String> {
        let d = Checks::default();
        let Some(c) = spec else { return Ok(d) };
        Ok(Checks {
            max_pose_error: check_bound(c.max_pose_error, "max_pose_error", d.max_pose_error)?,
            max_orientation_error: check_bound(c.max_orientation_error, "max_orientation_error", d.max_orientation_error)?,
            max_eps_error: check_force_bound(c.max_eps_error, "max_eps_error")?,
            max_eps_moment_error: check_bound(c.max_eps_moment_error, "max_eps_moment_error", d.max_eps_moment_error)?,
            max_closure_error: check_bound(c.max_closure_error, "max_closure_error", d.max_closure_error)?,
            max_closure_rotation: check_bound(c.max_closure_rotation, "max_closure_rotation", d.max_closure_rotation)?,
            limits: c.limits.unwrap_or(d.limits),
            saturation: c.saturation.unwrap_or(d.saturation),
            min_grasp_margin: check_bound(c.min_grasp_margin, "min_grasp_margin", d.min_grasp_margin)?,
            policy_fallback: c.policy_fallback.unwrap_or(d.policy_fallback),
            policy_violated: c.policy_violated.unwrap_or(d.policy_violated),
            scenario_warnings: c.scenario_warnings.unwrap_or(d.scenario_warnings),
            reach: c.reach.unwrap_or(d.reach),
        })
    }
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
    #[serde(default = "default_torque_limits")]
    pub torque_limits: bool,
    /// `"report"` (default): flag the rows with a joint beyond a limit (the `/limits` channel);
    /// `"stop"`: end the run at the first such row, with exit status 1.
    #[serde(default = "default_limits")]
    pub limits: String,
    /// `"report"` (default): record each grasp's margin (the `/grasp/<arm>` channels);
    /// `"stop"`: end the run at the first row where a grasp cannot hold its wrench, with exit
    /// status 1.
    #[serde(default = "default_on_slip")]
    pub on_slip: String,
    /// `"welded"` (default): every grasp welded; `"frictional"`: the object held through its
    /// grasps' contacts with Coulomb friction (docs/frictional_plant.md).
    #[serde(default = "default_plant")]
    pub plant: String,
    /// On the frictional plant, once the object has dropped: `"stop"` (default) ends the run
    /// there, `"continue"` lets it fall for a bounded time first (exit status 1 either way).
    #[serde(default = "default_on_drop")]
    pub on_drop: String,
    #[serde(default)]
    pub damping: Option<Vec<f64>>,
    /// The largest number of steps `duration / dt` accepted (default [`DEFAULT_MAX_STEPS`]).
    #[serde(default)]
    pub max_steps: Option<u64>,
    /// The largest number of logged messages per channel accepted (default
    /// [`DEFAULT_MAX_LOG_MESSAGES`]).
    #[serde(default)]
    pub max_log_messages: Option<u64>,
}

// The simulation keys' defaults are the core's (`SimOptions::DEFAULT`); the log rate is the
// CLI's own setting.
fn default_dt() -> f64 {
    SimOptions::DEFAULT.dt
}
fn default_integrator() -> String {
    SimOptions::DEFAULT.integrator.name().into()
}
pub(crate) fn default_log_rate() -> f64 {
    DEFAULT_LOG_RATE
}
fn default_torque_limits() -> bool {
    SimOptions::DEFAULT.torque_limits
}
pub(crate) fn default_limits() -> String {
    SimOptions::DEFAULT.limits.name().into()
}
fn default_on_slip() -> String {
    SimOptions::DEFAULT.on_slip.name().into()
}
fn default_plant() -> String {
    SimOptions::DEFAULT.plant.name().into()
}
fn default_on_drop() -> String {
    SimOptions::DEFAULT.on_drop.name().into()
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

/// One arm: an `[[arm]]` table of a two-arm scenario, or the `[robot]` table of a contact
/// scenario (which takes the posture gains and no name).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// Two-arm scenarios: the arm's name (default `arm1`, `arm2`).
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
    /// The initial configuration; optional with `object.pose` (a two-arm scenario) or
    /// `robot.start_pose` (a contact scenario), where it seeds the inverse kinematics;
    /// required without.
    #[serde(default)]
    pub q0: Option<Vec<f64>>,
    /// Contact scenarios: the tool frame's world pose at t = 0 (on the contact frame), from
    /// which `q0` is solved by inverse kinematics.
    #[serde(default)]
    pub start_pose: Option<PoseSpec>,
    /// Contact scenarios: null-space posture gains (redundant arms); the posture is `q0`.
    #[serde(default)]
    pub posture_kp: Option<f64>,
    #[serde(default)]
    pub posture_kd: Option<f64>,
}

impl ArmSpec {
    /// The arm's model (from a shipped description or a URDF file relative to `dir`), with
    /// its poses, locked joints and `q0` (if given) checked; `what` names the table in errors.
    pub(crate) fn load(&self, what: &str, dir: &Path) -> Result<Model, String> {
        self.load_with_source(what, dir).map(|(model, _)| model)
    }

    /// [`Self::load`] with what the model was cut from.
    pub(crate) fn load_with_source(&self, what: &str, dir: &Path) -> Result<(Model, ArmSource), String> {
        let mut opts = ArmOptions::new(self.tip.clone()).base_pose(pose(&self.base_pose, &format!("{what}.base_pose"))?).tool_pose(pose(&self.tool_pose, &format!("{what}.tool_pose"))?);
        opts.base_link = self.base.clone();
        for (k, v) in &self.locked {
            bounded(*v, &format!("{what}.locked.{k}"))?;
        }
        opts.locked = self.locked.iter().map(|(k, v)| (k.clone(), *v)).collect();
        let (model, urdf) = load_model_text(&self.model, &self.urdf, &opts, dir, what, chaindyn::models::ARMS)?;
        if let Some(q0) = &self.q0 {
            if q0.len() != model.dof() {
                return Err(format!("{what}.q0: expected {} joint values ({}), got {}", model.dof(), model.joint_names().join(", "), q0.len()));
            }
            for (k, v) in q0.iter().enumerate() {
                bounded(*v, &format!("{what}.q0[{k}]"))?;
            }
        }
        Ok((model, ArmSource { urdf, options: opts }))
    }
}

/// What an arm's model was cut from: the URDF text (a shipped model's, or the file's as it was
/// read) and the options (tip, base, poses, locked joints).
#[derive(Clone, Debug)]
pub struct ArmSource {
    pub urdf: std::borrow::Cow<'static, str>,
    pub options: ArmOptions,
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
    /// Pose of each grasp frame in the object frame, and how it holds the object.
    pub grasps: [GraspSpec; 2],
    /// The object frame's world pose at t = 0: the arms' `q0` is then solved by inverse
    /// kinematics (`DualArmModel::grasp`), seeded by the `q0` given.
    #[serde(default)]
    pub pose: Option<PoseSpec>,
}

/// The `[internal_force]` table: `policy = "fixed" | "friction"`; with `friction`, `margin`
/// (in [1e-4, 1), default 0.1), `objective = "squeeze" | "torque"` (default squeeze) and
/// `reference_weight` (≥ 0, default 0).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InternalForceSpec {
    pub policy: String,
    pub margin: Option<f64>,
    pub objective: Option<String>,
    pub reference_weight: Option<f64>,
}

/// The grasps' contact models the force policy keeps the wrenches admissible for: the
/// object's (`object.grasps[i].contact`, rigid without one).
fn policy_contacts(plant: &DualArmModel) -> Vec<GraspContact> {
    plant.object().contacts().to_vec()
}

fn internal_force(spec: Option<&InternalForceSpec>) -> Result<InternalForcePolicy, String> {
    let Some(f) = spec else { return Ok(InternalForcePolicy::default()) };
    let kind = InternalForceKind::parse(&f.policy).map_err(|e| format!("internal_force.policy: {e}"))?;
    // Every number of the document is finite and bounded already (`check_text`).
    let args = InternalForceArgs { margin: f.margin, objective: f.objective.as_deref(), reference_weight: f.reference_weight };
    InternalForcePolicy::new(kind, args).map_err(|e| match e {
        InternalForceArgError::OnlyWithFriction { key } => format!("internal_force.{key}: only with policy = \"{}\"", InternalForceKind::Friction.name()),
        InternalForceArgError::Margin { .. } => format!(
            "internal_force.margin: {e} (the smallest margin is the tolerance to which the plant's wrenches are checked against the plan, so that a verified step never loses a grasp)"
        ),
        InternalForceArgError::Objective(u) => format!("internal_force.objective: {u}"),
        InternalForceArgError::ReferenceWeight { value } => non_negative(value, "internal_force.reference_weight").map_or_else(|m| m, |_| format!("internal_force.reference_weight: {e}")),
    })
}

/// A scalar over time: `kind = "constant" | "step" | "ramp"`; for the load distribution also
/// `"capacity"` and `"optimal"` (chosen by the controller at each step; `c1`, default 0.5, is
/// then the parametrisation of the internal wrench).
/// A grasp: the pose of its frame in the object frame (`xyz`, `rpy`) and its contact model
/// (rigid without one).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspSpec {
    #[serde(default)]
    pub xyz: [f64; 3],
    #[serde(default)]
    pub rpy: [f64; 3],
    #[serde(default)]
    pub contact: Option<ContactSpec>,
}

impl GraspSpec {
    /// The grasp frame's pose.
    pub fn pose(&self) -> PoseSpec {
        PoseSpec { xyz: self.xyz, rpy: self.rpy }
    }
}

/// A grasp's contact model: `kind = "rigid" | "patch" | "point" | "suction"` with the figures of
/// that kind (`size = [a, b]` and `friction` for a patch, `friction` for a point, `friction`,
/// `pull_off`, `moment` and `torsion` for a suction cup), each positive.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    pub kind: String,
    pub size: Option<[f64; 2]>,
    pub friction: Option<f64>,
    pub pull_off: Option<f64>,
    pub moment: Option<f64>,
    pub torsion: Option<f64>,
}

impl ContactSpec {
    /// The contact model; `what` names the table in errors (`object.grasps[0].contact`).
    pub fn build(&self, what: &str) -> Result<GraspContact, String> {
        let kind = self.kind.as_str();
        let keys = GraspContact::figures(kind).ok_or_else(|| format!("{what}.kind: {}", UnknownName::new(&GraspContact::NAMES, kind)))?;
        let given = [("size", self.size.is_some()), ("friction", self.friction.is_some()), ("pull_off", self.pull_off.is_some()), ("moment", self.moment.is_some()), ("torsion", self.torsion.is_some())];
        for (key, is) in given {
            if is && !keys.contains(&key) {
                let expected = if keys.is_empty() { "none".to_string() } else { keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ") };
                return Err(format!("{what}.{key}: not a key of a \"{kind}\" contact (its keys: {expected})"));
            }
        }
        // Each figure as it is read: a number of the scenario, then the core's figure rule.
        let figure = |v: f64, key: &str| -> Result<f64, String> { check_figure(bounded(v, key)?).map_err(|_| not_positive(v, key)) };
        let number = |v: Option<f64>, key: &str| -> Result<f64, String> {
            let key = format!("{what}.{key}");
            figure(need(v, &key)?, &key)
        };
        Ok(match kind {
            "patch" => {
                let size = self.size.ok_or_else(|| format!("{what}.size: missing, expected the side lengths [a, b] (m)"))?;
                let size = [figure(size[0], &format!("{what}.size[0]"))?, figure(size[1], &format!("{what}.size[1]"))?];
                GraspContact::Patch { size, friction: number(self.friction, "friction")? }
            }
            "point" => GraspContact::Point { friction: number(self.friction, "friction")? },
            "suction" => GraspContact::Suction {
                friction: number(self.friction, "friction")?,
                pull_off: number(self.pull_off, "pull_off")?,
                moment: number(self.moment, "moment")?,
                torsion: number(self.torsion, "torsion")?,
            },
            _ => GraspContact::Rigid,
        })
        .and_then(|c| c.check().map(|_| c).map_err(|e| format!("{what}: {e}")))
    }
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
    /// Cancel the plant's joint damping (`simulation.damping`, by default the URDF's) in the
    /// law: τ += D q̇.
    #[serde(default)]
    pub compensate_damping: bool,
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
    /// The number of steps of the run (`duration / dt`, within `simulation.max_steps`).
    pub steps: usize,
    /// Doubts about the scenario that do not stop it (e.g. a step too large for the gains).
    pub warnings: Vec<String>,
    /// The `[checks]` table (the defaults without one).
    pub checks: Checks,
    /// Whether `q0` was solved from `object.pose` (by inverse kinematics) rather than given.
    pub q0_solved: bool,
    /// The pre-flight reach check: the first sampled instant of the pose reference at which an
    /// arm cannot reach its grasp frame within its joint limits ([`crate::reach`]), if any.
    pub reach: Option<crate::reach::ReachMiss>,
    /// What each arm was cut from.
    pub sources: [ArmSource; 2],
}

impl Built {
    /// Each arm's part of the start configuration, by name.
    pub fn arm_q0(&self) -> [(&str, &[f64]); 2] {
        [0, 1].map(|i| (self.names[i].as_str(), &self.q0[self.plant.range(i)]))
    }
}

impl ScenarioError {
    /// An error of `file`, on one line: control and invisible formatting characters that a
    /// scenario's own strings bring into the message (a name, a kind, a path) are escaped.
    pub fn new(file: &str, message: String) -> Self {
        ScenarioError { file: one_line(file), message: one_line(&message) }
    }
}

/// `s` with control and format characters escaped (`\n`, `\u{202e}`), everything else kept.
pub fn one_line(s: &str) -> String {
    if !s.chars().any(|c| c.is_control() || is_format_char(c)) {
        return s.to_string();
    }
    s.chars().map(|c| if c.is_control() || is_format_char(c) { c.escape_default().to_string() } else { c.to_string() }).collect()
}

/// Parse and build a scenario. `file` names it in errors; `dir` resolves relative URDF paths.
pub fn load(text: &str, file: &str, dir: &Path) -> Result<Built, ScenarioError> {
    let err = |message: String| ScenarioError::new(file, message);
    check_text(text).map_err(err)?;
    let scenario: Scenario = toml::from_str(text).map_err(|e| err(toml_message(text, &e)))?;
    build(scenario, text, dir).map_err(err)
}

/// Read a scenario file (a regular file of at most [`crate::limits::MAX_SCENARIO_BYTES`]).
pub fn load_file(path: &Path) -> Result<Built, ScenarioError> {
    let file = path.display().to_string();
    let text = chaindyn::model::read_text_file(path, "scenario file", crate::limits::MAX_SCENARIO_BYTES).map_err(|e| ScenarioError::new(&file, e.reason.to_string()))?;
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

/// The log rate (Hz) of a scenario without `simulation.log_rate`.
pub const DEFAULT_LOG_RATE: f64 = 100.0;
/// The largest magnitude accepted for any number of a scenario (SI units; the URDF loader's
/// rule, [`chaindyn::model::MAX_MAGNITUDE`]): anything larger, and any NaN or infinity, is
/// refused at load.
pub const MAX_MAGNITUDE: f64 = chaindyn::model::MAX_MAGNITUDE;
/// The range of masses, lengths of a box and principal inertias given in a scenario (SI).
pub const MIN_POSITIVE: f64 = 1e-12;
/// The default largest number of steps (`duration / dt`) of a run; `simulation.max_steps`
/// overrides it.
pub const DEFAULT_MAX_STEPS: u64 = 100_000_000;
/// The default largest number of logged messages per channel of a run;
/// `simulation.max_log_messages` overrides it.
pub const DEFAULT_MAX_LOG_MESSAGES: u64 = 10_000_000;
/// The longest name (in characters) of an arm.
pub const MAX_NAME_LEN: usize = 64;
/// A step is reported as too large for a gain pair when `dt · ω` exceeds this, `ω` the
/// fastest closed-loop pole `|s|` of `s² + kd s + kp` (see [`gain_warning`]).
pub const MAX_DT_OMEGA: f64 = 1.0;

/// The documented length of an array under this key, wherever it appears: positions and
/// rotations have 3 numbers, a box 3 sides, an inertia 3 rows (of 3), grasps 2 poses, a wrench
/// 6 numbers, per-axis gains 6.
fn fixed_len(key: &str) -> Option<(usize, &'static str)> {
    match key {
        "xyz" | "rpy" | "size" | "translation" | "rotation" | "center" | "axis" | "u" => Some((3, "numbers")),
        "inertia" => Some((3, "rows of 3 numbers")),
        "grasps" => Some((2, "poses")),
        "wrench" => Some((6, "numbers")),
        "kp" | "kd" | "ki" => Some((6, "numbers [x, y, z, rx, ry, rz] (or one number)")),
        _ => None,
    }
}

/// Checks of the whole document before it is read into the scenario's types: every number
/// finite and at most [`MAX_MAGNITUDE`] in magnitude, and every fixed-size array of exactly its
/// documented length. Errors name the full key, e.g. `object.grasps[1].rpy[0]`.
pub(crate) fn check_text(text: &str) -> Result<(), String> {
    // A document that does not parse is reported by the typed read, with line and column.
    match toml::from_str::<toml::Table>(text) {
        Ok(table) => check_table(&table, ""),
        Err(_) => Ok(()),
    }
}

fn check_table(t: &toml::Table, path: &str) -> Result<(), String> {
    for (k, v) in t {
        let key = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
        // A grasp contact's `size` is a patch's two side lengths.
        let len = if k == "size" && path.ends_with(".contact") { Some((2, "numbers [a, b]")) } else { fixed_len(k) };
        if let (toml::Value::Array(a), Some((n, what))) = (v, len) {
            if a.len() != n {
                return Err(format!("{key}: expected {n} {what}, got {}", a.len()));
            }
            if k == "inertia" {
                for (i, row) in a.iter().enumerate() {
                    if let toml::Value::Array(r) = row {
                        if r.len() != 3 {
                            return Err(format!("{key}[{i}]: expected 3 numbers, got {}", r.len()));
                        }
                    }
                }
            }
        }
        check_value(v, &key)?;
    }
    Ok(())
}

fn check_value(v: &toml::Value, key: &str) -> Result<(), String> {
    match v {
        toml::Value::Float(x) => bounded(*x, key).map(|_| ()),
        toml::Value::Integer(i) if i.unsigned_abs() as f64 > MAX_MAGNITUDE => Err(format!("{key}: expected a number of magnitude at most {MAX_MAGNITUDE:e}, got {i}")),
        toml::Value::Array(a) => a.iter().enumerate().try_for_each(|(i, x)| check_value(x, &format!("{key}[{i}]"))),
        toml::Value::Table(t) => check_table(t, key),
        _ => Ok(()),
    }
}

/// `v` if finite and at most [`MAX_MAGNITUDE`] in magnitude.
pub(crate) fn bounded(v: f64, what: &str) -> Result<f64, String> {
    if !v.is_finite() {
        Err(format!("{what}: expected a finite number, got {v}"))
    } else if v.abs() > MAX_MAGNITUDE {
        Err(format!("{what}: expected a number of magnitude at most {MAX_MAGNITUDE:e}, got {v:e}"))
    } else {
        Ok(v)
    }
}

/// `v` if a non-negative finite number (a gain, a damping, a stiffness).
pub(crate) fn non_negative(v: f64, what: &str) -> Result<f64, String> {
    if bounded(v, what)? >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{what}: expected a non-negative number, got {}", Num(v)))
    }
}

/// `v` if within [[`MIN_POSITIVE`], [`MAX_MAGNITUDE`]] (a mass, a length, a principal inertia).
pub(crate) fn physical(v: f64, what: &str) -> Result<f64, String> {
    if bounded(v, what)? >= MIN_POSITIVE {
        Ok(v)
    } else {
        Err(format!("{what}: expected a positive number within [{MIN_POSITIVE:e}, {MAX_MAGNITUDE:e}], got {v:e}"))
    }
}

/// `t` if a time within the run, `[0, duration]`.
pub(crate) fn within_run(t: f64, duration: f64, what: &str) -> Result<f64, String> {
    if (0.0..=duration).contains(&bounded(t, what)?) {
        Ok(t)
    } else {
        Err(format!("{what}: expected a time within the run [0, {}] s, got {}", Num(duration), Num(t)))
    }
}

/// A name that becomes a frame id and a topic prefix: non-empty, at most [`MAX_NAME_LEN`]
/// characters, no leading or trailing whitespace, no whitespace but plain spaces, no control or
/// invisible formatting characters (bidirectional overrides, zero-width characters), no `/`, and
/// neither `.` nor `..`. `what` names the key in the error.
pub fn check_name(name: &str, what: &str) -> Result<(), String> {
    let shown = name.escape_debug();
    if name.trim().is_empty() {
        return Err(format!("{what}: expected a non-empty name, got \"{shown}\""));
    }
    if name.chars().count() > MAX_NAME_LEN {
        return Err(format!("{what}: expected a name of at most {MAX_NAME_LEN} characters, got {}", name.chars().count()));
    }
    if name.trim() != name {
        return Err(format!("{what}: the name \"{shown}\" starts or ends with whitespace"));
    }
    if name == "." || name == ".." {
        return Err(format!("{what}: \"{name}\" is not a name"));
    }
    if let Some(c) = name.chars().find(|&c| c == '/' || c.is_control() || (c.is_whitespace() && c != ' ') || is_format_char(c)) {
        return Err(format!("{what}: the name \"{shown}\" contains {}, expected no '/', control, invisible or layout characters", describe_char(c)));
    }
    Ok(())
}

fn describe_char(c: char) -> String {
    if c == '/' {
        "'/'".to_string()
    } else {
        format!("U+{:04X}", c as u32)
    }
}

/// Unicode's format characters (category Cf: bidirectional controls, zero-width characters,
/// invisible operators, tags …) and the line and paragraph separators.
fn is_format_char(c: char) -> bool {
    matches!(c as u32,
        0x00AD | 0x0600..=0x0605 | 0x061C | 0x06DD | 0x070F | 0x0890..=0x0891 | 0x08E2 | 0x180E
        | 0x200B..=0x200F | 0x2028..=0x202E | 0x2060..=0x2064 | 0x2066..=0x206F | 0xFEFF | 0xFFF9..=0xFFFB
        | 0x110BD | 0x110CD | 0x13430..=0x1343F | 0x1BCA0..=0x1BCA3 | 0x1D173..=0x1D17A | 0xE0001 | 0xE0020..=0xE007F)
}

/// The length of a run: `duration` and `dt` positive with `dt ≤ duration`, at most
/// `max_steps` steps (default [`DEFAULT_MAX_STEPS`]) and at most `max_log` logged messages per
/// channel (default [`DEFAULT_MAX_LOG_MESSAGES`]). Returns the number of steps and the steps
/// between logged rows.
pub(crate) fn run_length(duration: f64, dt: f64, log_rate: f64, max_steps: Option<u64>, max_log: Option<u64>) -> Result<(usize, usize), String> {
    let duration = positive(bounded(duration, "simulation.duration")?, "simulation.duration")?;
    bounded(dt, "simulation.dt")?;
    SimOptionsError::check_dt(dt).map_err(|_| not_positive(dt, "simulation.dt"))?;
    let log_rate = positive(bounded(log_rate, "simulation.log_rate")?, "simulation.log_rate")?;
    if dt > duration {
        return Err(format!("simulation.dt: expected at most simulation.duration = {} s, got {}", Num(duration), Num(dt)));
    }
    let max_steps = max_steps.unwrap_or(DEFAULT_MAX_STEPS);
    let max_log = max_log.unwrap_or(DEFAULT_MAX_LOG_MESSAGES);
    if max_steps == 0 {
        return Err("simulation.max_steps: expected at least 1".into());
    }
    if max_log == 0 {
        return Err("simulation.max_log_messages: expected at least 1".into());
    }
    // The core's count (`round(duration / dt)`, the steps `run(duration)` takes) within the
    // scenario's maximum (at most 1e12 by the checked magnitudes, the core's own maximum).
    let steps = match RunLengthError::steps_within(duration, dt, max_steps) {
        Ok(steps) => steps.max(1),
        Err(RunLengthError::TooManySteps { steps, max, .. }) => {
            return Err(format!(
                "simulation.duration / simulation.dt: {} s in steps of {} s is {steps:.3e} steps, more than the maximum {max} (set simulation.max_steps to allow more)",
                Num(duration),
                Num(dt)
            ))
        }
        Err(e) => return Err(format!("simulation.duration: {e}")),
    };
    let record_every = ((1.0 / log_rate) / dt).round().clamp(1.0, steps as f64) as usize;
    let messages = steps / record_every + 1;
    if messages as u64 > max_log {
        return Err(format!(
            "simulation.log_rate: {} Hz over {} s logs {messages} messages per channel, more than the maximum {max_log} (lower the rate or set simulation.max_log_messages)",
            Num(log_rate),
            Num(duration)
        ));
    }
    Ok((steps, record_every))
}

/// A warning when `dt` is too large for the gain pair `(kp, kd)`: the error dynamics
/// `ë + kd ė + kp e = 0` have the poles `s = (−kd ± √(kd² − 4 kp)) / 2`, the fastest of magnitude
/// `ω = √kp` (complex pair) or `(kd + √(kd² − 4 kp)) / 2` (real). Semi-implicit Euler loses
/// stability at `dt · ω = 2` and RK4 near `dt · ω = 2.8`, and both are inaccurate well before; the
/// warning is given past `dt · ω =` [`MAX_DT_OMEGA`] (half the smaller limit).
pub fn gain_warning(dt: f64, kp: f64, kd: f64, what: &str) -> Option<String> {
    let disc = kd * kd - 4.0 * kp;
    let omega = if disc >= 0.0 { 0.5 * (kd + disc.sqrt()) } else { kp.sqrt() };
    (dt * omega > MAX_DT_OMEGA).then(|| {
        format!("{what}: dt = {} s is large for these gains (fastest closed-loop pole {omega:.3e} rad/s, dt·ω = {:.2} > {MAX_DT_OMEGA}); the run may be inaccurate or diverge — use dt ≤ {:.3e} s", Num(dt), dt * omega, MAX_DT_OMEGA / omega)
    })
}

fn need(v: Option<f64>, what: &str) -> Result<f64, String> {
    v.ok_or_else(|| format!("{what}: missing, expected a number"))
}

pub(crate) fn positive(v: f64, what: &str) -> Result<f64, String> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(not_positive(v, what))
    }
}

/// The message of a number that had to be positive: `what: expected a positive number, got v`.
pub(crate) fn not_positive(v: f64, what: &str) -> String {
    format!("{what}: expected a positive number, got {}", Num(v))
}

fn schedule(s: &ScheduleSpec, what: &str, run: f64) -> Result<Schedule, String> {
    let key = |k: &str| format!("{what}.{k}");
    let num = |v: Option<f64>, k: &str| -> Result<f64, String> { bounded(need(v, &key(k))?, &key(k)) };
    let sch = match s.kind.as_str() {
        "constant" => Schedule::Constant(num(s.c1, "c1")?),
        "step" => Schedule::Step { before: num(s.before, "before")?, after: num(s.after, "after")?, at: within_run(need(s.at, &key("at"))?, run, &key("at"))? },
        "ramp" => Schedule::Ramp {
            from: num(s.from, "from")?,
            to: num(s.to, "to")?,
            start: within_run(need(s.start, &key("start"))?, run, &key("start"))?,
            duration: positive(num(s.duration, "duration")?, &key("duration"))?,
        },
        k if what == "load_distribution" => return Err(format!("{what}.kind: {}", UnknownName::new(LOAD_KINDS, k))),
        k => return Err(format!("{what}.kind: {}", UnknownName::new(Schedule::NAMES, k))),
    };
    if sch.check_load_distribution().is_err() {
        return Err(format!("{what}: the load distribution c1 must stay within [0, 1]"));
    }
    Ok(sch)
}

/// Each number of a pose finite and bounded.
pub(crate) fn pose(p: &PoseSpec, what: &str) -> Result<SE3, String> {
    for (k, v) in p.xyz.iter().enumerate() {
        bounded(*v, &format!("{what}.xyz[{k}]"))?;
    }
    for (k, v) in p.rpy.iter().enumerate() {
        bounded(*v, &format!("{what}.rpy[{k}]"))?;
    }
    Ok(p.se3())
}

/// A rotational inertia given as rows: finite, bounded, its diagonal within the physical range.
pub(crate) fn inertia_matrix(i: &[[f64; 3]; 3], what: &str) -> Result<Matrix3<f64>, String> {
    for (r, row) in i.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            if r == c {
                physical(*v, &format!("{what}[{r}][{c}]"))?;
            } else {
                bounded(*v, &format!("{what}[{r}][{c}]"))?;
            }
        }
    }
    Ok(Matrix3::from_fn(|r, c| i[r][c]))
}

/// The sides of a box, each within the physical range.
pub(crate) fn box_size(size: &[f64; 3], what: &str) -> Result<(), String> {
    for (k, s) in size.iter().enumerate() {
        physical(*s, &format!("{what}[{k}]"))?;
    }
    Ok(())
}

fn object(o: &ObjectSpec, what: &str) -> Result<RigidObject, String> {
    let grasps = [pose(&o.grasps[0].pose(), &format!("{what}.grasps[0]"))?, pose(&o.grasps[1].pose(), &format!("{what}.grasps[1]"))?];
    let mut contacts = [GraspContact::Rigid; 2];
    for (i, g) in o.grasps.iter().enumerate() {
        if let Some(c) = &g.contact {
            contacts[i] = c.build(&format!("{what}.grasps[{i}].contact"))?;
        }
    }
    physical(o.mass, &format!("{what}.mass"))?;
    let r = match (o.size, o.inertia) {
        (Some(size), None) => {
            box_size(&size, &format!("{what}.size"))?;
            RigidObject::solid_box(o.mass, size, grasps)
        }
        (None, Some(i)) => RigidObject::new(o.mass, inertia_matrix(&i, &format!("{what}.inertia"))?, grasps),
        (None, None) => return Err(format!("{what}: expected `size` (a solid box) or `inertia`")),
        (Some(_), Some(_)) => return Err(format!("{what}: give `size` or `inertia`, not both")),
    };
    r.and_then(|r| r.with_contacts(contacts)).map_err(|e| format!("{what}: {e}"))
}

/// A model from a shipped description (`model = "name"`) or a URDF file relative to the
/// scenario (`urdf = "path"`), exactly one of the two; `what` names the table in errors.
/// `shipped`: the names of [`chaindyn::models`] that fit the table (the arms, or the
/// environments).
pub(crate) fn load_model(model: &Option<String>, urdf: &Option<String>, opts: &ArmOptions, dir: &Path, what: &str, shipped: &[&str]) -> Result<Model, String> {
    load_model_text(model, urdf, opts, dir, what, shipped).map(|(m, _)| m)
}

/// [`load_model`] with the URDF text it was cut from (a file read once, as
/// [`Model::from_urdf_file`] reads it).
pub(crate) fn load_model_text(model: &Option<String>, urdf: &Option<String>, opts: &ArmOptions, dir: &Path, what: &str, shipped: &[&str]) -> Result<(Model, std::borrow::Cow<'static, str>), String> {
    match (model, urdf) {
        (Some(m), None) => {
            let text = shipped.contains(&m.as_str()).then(|| chaindyn::models::urdf(m)).flatten().ok_or_else(|| {
                format!("{what}.model: unknown shipped model \"{m}\", expected one of {}", shipped.iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", "))
            })?;
            Model::from_urdf_str(text, opts).map(|m| (m, text.into())).map_err(|e| format!("{what}.model \"{m}\": {e}"))
        }
        (None, Some(p)) => {
            let xml = chaindyn::model::read_text_file(&dir.join(p), "URDF file", chaindyn::model::MAX_URDF_BYTES)
                .map_err(|e| chaindyn::ModelError::Io { path: e.path, reason: e.reason })
                .map_err(|e| format!("{what}.urdf: {e}"))?;
            Model::from_urdf_str(&xml, opts).map(|m| (m, xml.into())).map_err(|e| format!("{what}.urdf: {e}"))
        }
        _ => Err(format!("{what}: expected exactly one of `model` (a shipped model name) or `urdf` (a file)")),
    }
}

fn arm(spec: &ArmSpec, index: usize, dir: &Path) -> Result<(String, Model, ArmSource), String> {
    let what = format!("arm[{index}]");
    let name = spec.name.clone().unwrap_or_else(|| format!("arm{}", index + 1));
    check_name(&name, &format!("{what}.name"))?;
    for (key, given) in [("posture_kp", spec.posture_kp), ("posture_kd", spec.posture_kd)] {
        if given.is_some() {
            return Err(format!("{what}.{key}: not an arm key in a two-arm scenario (the posture gains are controller.posture_kp and controller.posture_kd)"));
        }
    }
    if spec.start_pose.is_some() {
        return Err(format!("{what}.start_pose: not an arm key in a two-arm scenario (give object.pose, the object frame's world pose at t = 0)"));
    }
    let (model, source) = spec.load_with_source(&what, dir)?;
    Ok((name, model, source))
}

/// The initial configuration from `object.pose`: each arm's inverse kinematics for its
/// grasp frame at that pose, seeded by its `q0` if given (its neutral configuration if not).
fn grasp_q0(plant: &DualArmModel, s: &Scenario, names: [&str; 2], object_pose: &SE3) -> Result<Vec<f64>, String> {
    let mut seed = Vec::with_capacity(plant.dof());
    for (i, spec) in s.arm.iter().enumerate() {
        match &spec.q0 {
            Some(q) => seed.extend_from_slice(q),
            None => seed.extend(plant.arm(i).neutral()),
        }
    }
    let mut ws = GraspWorkspace::new(plant);
    match plant.grasp(&mut ws, object_pose, Some(&seed), &IkOptions::default()) {
        Ok(q) => Ok(q.to_vec()),
        Err(GraspError::Unreachable { arm, source }) => {
            let name = names[arm - 1];
            let detail = match source {
                IkError::NotFound { position_error, orientation_error, runs, .. } => {
                    format!("no configuration within its joint limits reaches it (best residual {position_error:.3e} m, {orientation_error:.3e} rad after {runs} runs)")
                }
                other => other.with_arm(name).to_string(),
            };
            Err(format!("object.pose: arm \"{name}\" (arm[{}]) cannot put its tool on grasp frame {arm} at this object pose: {detail}; move the object or the arm's base", arm - 1))
        }
        Err(e) => Err(format!("object.pose: {e}")),
    }
}

/// The initial configuration from the arms' `q0` (required without `object.pose`), closed
/// onto the chain by a Newton projection that may move the joints only a little.
fn closed_q0(plant: &DualArmModel, s: &Scenario, names: [&str; 2]) -> Result<Vec<f64>, String> {
    const HINT: &str = "give q0 with the tools at the grasp frames, or give object.pose (the object frame's world pose at t = 0) to have q0 solved";
    let mut q0 = Vec::with_capacity(plant.dof());
    for (i, spec) in s.arm.iter().enumerate() {
        match &spec.q0 {
            Some(q) => {
                // Outside its limits: refused as given (before the closing moves it).
                if q.len() == plant.arm(i).dof() {
                    if let Some(v) = chaindyn::sim::limits::outside_limits(plant.arm(i), i + 1, q, None) {
                        return Err(format!("arm[{i}].q0: the initial state of arm \"{}\" is outside the joint limits: {v}", names[i]));
                    }
                }
                q0.extend_from_slice(q)
            }
            None => {
                return Err(format!(
                    "arm[{i}].q0: missing: give the initial configuration of arm \"{}\" ({} values: {}), or give object.pose (the object frame's world pose at t = 0) to have it solved",
                    names[i],
                    plant.arm(i).dof(),
                    plant.arm(i).joint_names().join(", ")
                ))
            }
        }
    }
    let given = q0.clone();
    project_configuration(plant, &mut DualArmData::new(plant), &mut q0, 1e-12, 100)
        .map_err(|e| format!("arm.q0: the initial configuration cannot be closed onto the chain holding the object ({e}); {HINT}"))?;
    // Closing may move the joints a little (rounded figures); a large move means q0 was not a
    // grasp of the object at all.
    let (worst, moved) = q0.iter().zip(&given).map(|(a, b)| (a - b).abs()).enumerate().fold((0, 0.0), |m, (k, d)| if d > m.1 { (k, d) } else { m });
    if moved > MAX_CLOSING_MOVE {
        let i = if plant.range(0).contains(&worst) { 0 } else { 1 };
        let joint = &plant.arm(i).joint_names()[worst - plant.range(i).start];
        return Err(format!(
            "arm.q0: the initial configuration cannot be closed onto the chain holding the object near where it is given: closing it moves joint \"{joint}\" of arm \"{}\" (arm[{i}]) by {moved:.3} rad > {MAX_CLOSING_MOVE}; {HINT}",
            names[i]
        ));
    }
    Ok(q0)
}

fn build(s: Scenario, text: &str, dir: &Path) -> Result<Built, String> {
    let sim = &s.simulation;
    let (steps, record_every) = run_length(sim.duration, sim.dt, sim.log_rate, sim.max_steps, sim.max_log_messages)?;
    let (duration, dt, log_rate) = (sim.duration, sim.dt, sim.log_rate);
    let mut warnings = Vec::new();
    let integrator = Integrator::parse(&sim.integrator).map_err(|e| format!("simulation.integrator: {e}"))?;
    let checks = ChecksSpec::build(s.checks.as_ref())?;
    if s.arm.len() != 2 {
        return Err(format!("arm: expected two [[arm]] tables, got {}", s.arm.len()));
    }
    let (n1, a1, src1) = arm(&s.arm[0], 0, dir)?;
    let (n2, a2, src2) = arm(&s.arm[1], 1, dir)?;
    if n1 == n2 {
        return Err(format!("arm[1].name: \"{n2}\" is the name of arm[0] too"));
    }
    let obj = object(&s.object, "object")?;
    // A load distribution chosen by the controller (not the schedule's), by its core name.
    let chosen = |spec: &ScheduleSpec| LoadDistribution::from_name(&spec.kind).filter(|l| *l != LoadDistribution::Schedule);
    let (c1, load) = match &s.load_distribution {
        Some(spec) if chosen(spec).is_some() => {
            for (key, given) in [("before", spec.before), ("after", spec.after), ("at", spec.at), ("from", spec.from), ("to", spec.to), ("start", spec.start), ("duration", spec.duration)] {
                if given.is_some() {
                    return Err(format!("load_distribution.{key}: not a key of kind = \"{}\"", spec.kind));
                }
            }
            let c = bounded(spec.c1.unwrap_or(DualArmModel::DEFAULT_C1), "load_distribution.c1")?;
            if DualArmModel::check_c1(c).is_err() {
                return Err("load_distribution: the load distribution c1 must stay within [0, 1]".into());
            }
            (Schedule::Constant(c), chosen(spec).unwrap_or_default())
        }
        Some(spec) => (schedule(spec, "load_distribution", duration)?, LoadDistribution::Schedule),
        None => (Schedule::Constant(DualArmModel::DEFAULT_C1), LoadDistribution::Schedule),
    };
    let internal = internal_force(s.internal_force.as_ref())?;
    let plant = DualArmModel::new(a1, a2, obj.clone(), c1.sample(0.0)).map_err(|e| format!("arm: {e}"))?;
    let n = plant.dof();
    let q0 = match &s.object.pose {
        Some(p) => grasp_q0(&plant, &s, [n1.as_str(), n2.as_str()], &pose(p, "object.pose")?)?,
        None => closed_q0(&plant, &s, [n1.as_str(), n2.as_str()])?,
    };
    if let Some(d) = &sim.damping {
        SimOptionsError::check_damping(d, n).map_err(|e| match e {
            SimOptionsError::DampingLength { expected, got } => format!("simulation.damping: expected {expected} values, got {got}"),
            SimOptionsError::Damping { joint, value } => non_negative(value, &format!("simulation.damping[{joint}]")).map_or_else(|m| m, |_| format!("simulation.damping: {e}")),
            e => format!("simulation.damping: {e}"),
        })?;
    }
    let damping = sim.damping.clone();
    let limits = LimitPolicy::parse(&sim.limits).map_err(|e| format!("simulation.limits: {e}"))?;
    let on_slip = SlipPolicy::parse(&sim.on_slip).map_err(|e| format!("simulation.on_slip: {e}"))?;
    let plant_kind = GraspPlant::parse(&sim.plant).map_err(|e| format!("simulation.plant: {e}"))?;
    let on_drop = DropPolicy::parse(&sim.on_drop).map_err(|e| format!("simulation.on_drop: {e}"))?;
    let options = SimOptions { dt, integrator, damping, torque_limits: sim.torque_limits, record_every, limits, on_slip, plant: plant_kind, on_drop, ..SimOptions::default() };

    // The controller, with its own model of the object.
    let c = &s.controller;
    let ctrl_object = match &c.object {
        None => obj.clone(),
        Some(o) => {
            let spec = ObjectSpec {
                mass: o.mass.unwrap_or(s.object.mass),
                size: if o.inertia.is_some() { None } else { o.size.or(s.object.size) },
                inertia: if o.size.is_some() { None } else { o.inertia.or(s.object.inertia) },
                // The controller's grasps hold as the true ones do (their contacts).
                grasps: match &o.grasps {
                    Some(g) => [0, 1].map(|i| GraspSpec { xyz: g[i].xyz, rpy: g[i].rpy, contact: s.object.grasps[i].contact.clone() }),
                    None => s.object.grasps.clone(),
                },
                pose: None,
            };
            object(&spec, "controller.object")?
        }
    };
    let kind = match c.reduction.as_deref() {
        Some(r) => MotionReduction::parse(r).map_err(|e| format!("controller.reduction: {e}"))?,
        None => MotionReduction::default(),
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
    // The core's rule (`Gains::check`), named by the scenario's key: `controller.kp[k]` for a
    // gain given per axis.
    ctrl.gains.check().map_err(|e| {
        let per_axis = matches!([("kp", &c.kp), ("kd", &c.kd), ("ki", &c.ki)].iter().find(|(n, _)| *n == e.what), Some((_, Some(Gain6::Each(_)))));
        let key = if per_axis { format!("controller.{}[{}]", e.what, e.index) } else { format!("controller.{}", e.what) };
        non_negative(e.value, &key).map_or_else(|m| m, |_| format!("{key}: {e}"))
    })?;
    const AXES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];
    for (k, axis) in AXES.iter().enumerate() {
        if let Some(w) = gain_warning(dt, ctrl.gains.kp[k], ctrl.gains.kd[k], &format!("controller.kp/kd ({axis})")) {
            warnings.push(w);
            break;
        }
    }
    warnings.extend(gain_warning(dt, ctrl.gains.posture_kp, ctrl.gains.posture_kd, "controller.posture_kp/posture_kd"));
    ctrl.c1 = c1;
    if c.compensate_damping {
        let d = options.damping.clone().unwrap_or_else(|| plant.arms().iter().flat_map(|a| a.joints().iter().map(|j| j.damping)).collect());
        ctrl.set_damping_compensation(Some(d)).map_err(|e| format!("controller.compensate_damping: {e}"))?;
    }
    ctrl.set_force_policy(ForcePolicy { internal, load, contacts: policy_contacts(&plant) }).map_err(|e| format!("internal_force: {e}"))?;
    let start = ctrl.data().object_pose;
    if let Some(p) = &s.reference.pose {
        for k in 0..3 {
            bounded(p.translation[k], &format!("reference.pose.translation[{k}]"))?;
            bounded(p.rotation[k], &format!("reference.pose.rotation[{k}]"))?;
        }
        bounded(p.phase, "reference.pose.phase")?;
        let tr = Vector3::from(p.translation);
        let rv = Vector3::from(p.rotation) * std::f64::consts::PI / 180.0;
        let rot = if rv.norm() > 0.0 { axis_angle(&rv.normalize(), rv.norm()) } else { Matrix3::identity() };
        ctrl.pose = match p.kind.as_str() {
            "hold" => PoseReference::Hold(SE3::new(rot * start.rotation, start.translation + tr)),
            "minimum_jerk" => PoseReference::MinimumJerk {
                from: start,
                to: SE3::new(rot * start.rotation, start.translation + tr),
                start: within_run(p.start.unwrap_or(0.0), duration, "reference.pose.start")?,
                duration: positive(bounded(need(p.duration, "reference.pose.duration")?, "reference.pose.duration")?, "reference.pose.duration")?,
            },
            "sinusoid" => {
                let mut amp = Vec6::zeros();
                amp.fixed_rows_mut::<3>(0).copy_from(&tr);
                amp.fixed_rows_mut::<3>(3).copy_from(&rv);
                PoseReference::Sinusoid { center: start, amplitude: amp, frequency: positive(bounded(need(p.frequency, "reference.pose.frequency")?, "reference.pose.frequency")?, "reference.pose.frequency")?, phase: p.phase }
            }
            k => return Err(format!("reference.pose.kind: {}", UnknownName::new(PoseReference::NAMES, k))),
        };
    }
    if let Some(sq) = &s.reference.squeeze {
        let g = plant.object().grasps();
        if sq.wrench.is_none() && (g[0].translation - g[1].translation).norm() < 1e-9 {
            return Err("reference.squeeze: the grasps are at one point, so there is no line between them to squeeze along; give `wrench` instead of `newtons`".into());
        }
        let along = |newtons: f64| WrenchReference::squeeze(&g[0].translation, &g[1].translation, newtons);
        let level = |v: Option<f64>, key: &str| -> Result<Vec6, String> { Ok(along(bounded(need(v, key)?, key)?)) };
        ctrl.eps_ref = match sq.kind.as_str() {
            "constant" => match (sq.newtons, sq.wrench) {
                (Some(n), None) => WrenchReference::Constant(along(bounded(n, "reference.squeeze.newtons")?)),
                (None, Some(w)) => {
                    for (k, v) in w.iter().enumerate() {
                        bounded(*v, &format!("reference.squeeze.wrench[{k}]"))?;
                    }
                    WrenchReference::Constant(Vec6::from_column_slice(&w))
                }
                _ => return Err("reference.squeeze: expected `newtons` (along the grasp line) or `wrench` (6 numbers, object frame)".into()),
            },
            "step" => WrenchReference::Step {
                before: level(sq.before, "reference.squeeze.before")?,
                after: level(sq.after, "reference.squeeze.after")?,
                at: within_run(need(sq.at, "reference.squeeze.at")?, duration, "reference.squeeze.at")?,
            },
            k => return Err(format!("reference.squeeze.kind: {}", UnknownName::new(WrenchReference::NAMES, k))),
        };
    }
    let names = [n1, n2];
    let reach = crate::reach::check_reach(ctrl.model(), &names, &ctrl.pose, duration, &q0);
    Ok(Built {
        names,
        plant,
        controller: ctrl,
        options,
        q0,
        duration,
        log_rate,
        box_size: s.object.size,
        text: text.to_string(),
        steps,
        warnings,
        checks,
        q0_solved: s.object.pose.is_some(),
        reach,
        sources: [src1, src2],
    })
}
