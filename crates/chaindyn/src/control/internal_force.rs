//! Friction- and limit-aware choice of the internal wrench `ε_d` and of the load distribution
//! `c₁` of the [`super::DecoupledController`] (docs/theory.md §10).
//!
//! Only the grasp wrenches `(f₁, f₂)` are physical: for the object wrench `Y` the motion channel
//! commands, `f₁ = L₁⁻¹(c₁Y − ε)`, `f₂ = L₂⁻¹(c₂Y + ε)`, and `(c₁, ε)` and `(c₁', ε + (c₁' − c₁)Y)`
//! give the same pair. The controller keeps its `c1` schedule as the parametrisation of its
//! model (and of the recorded ε); a policy's `(c₁, ε_d)` is realised in it by commanding
//! `τ₁ˢ = ε_d + (c₁ˢᶜʰᵉᵈ − c₁) Y + K_i ∫(…)`.
//!
//! - [`InternalForcePolicy::Fixed`] (the default): `ε_d` is the user's reference.
//! - [`InternalForcePolicy::Friction`]: `ε_d` solves, at every call, a small quadratic program
//!   ([`super::qp`]): the predicted wrench of each grasp inside its cone with the margin
//!   ([`crate::closed_chain::grasp_contact::WrenchRows`]), every joint torque within its effort
//!   limit, minimising the squeeze (the sum of both contacts' normal forces) or the torque norm
//!   `Σ (τ_j / τ_max,j)²`, plus `½ w ‖ε_d − ε_ref‖²` with the reference weight `w`.
//! - [`LoadDistribution::Capacity`]: `c₁ = s₁ / (s₁ + s₂)` from each arm's remaining capacity
//!   `s_i` (docs/theory.md §10.4).
//! - [`LoadDistribution::Optimal`]: `c₁` is a seventh variable of the same program, in `[0, 1]`.
//!
//! When the program is infeasible the least-violating point is used and the report says so
//! ([`PolicyStatus::Fallback`]).
//!
//! # More than two arms
//!
//! The same policies plan k grasps, up to [`MAX_POLICY_ARMS`] (docs/theory.md §10.6): `ε_d` has
//! the 6(k − 1) components of the star basis, `optimal` adds the shares `c_2 … c_k` on the
//! simplex, `capacity` gives every arm the share `s_i / Σ s_l`, and the controller's model
//! shares `c^s` stay the parametrisation (`ε_e,j = ε_d,j + (c_j − c^s_j) Y`). Two arms keep
//! their own code and arithmetic (their plans are bit for bit those of the two-arm program);
//! more arms solve in a wider workspace ([`WIDE_VARS`]), allocated with the controller.
//!
//! # What "solved" promises
//!
//! The program plans the wrenches the law commands, from the controller's model. The
//! simulator ([`crate::sim::Simulation`]) checks every solved plan at the state it was made
//! for, against the margins of the wrenches the plant realises there (the record's
//! `grasp_margin`, from the plant object's contacts; [`verify`]): a grasp whose realised
//! margin is more than [`MARGIN_TOLERANCE`] below the policy's margin turns the step into
//! [`PolicyStatus::Violated`]. So a recorded `solved` means that every grasp held its margin
//! to within the tolerance at that row.
//!
//! Two rules keep that promise meaningful:
//!
//! - **Every grasp held by friction presses.** A patch's or a point's cone rows are
//!   homogeneous (`a·w + m c(w) ≤ 0`): the zero wrench satisfies them with any margin, although
//!   its margin, a ratio of slack to capacity, is undefined there (the record calls it
//!   separation, margin −1). When the other grasp can carry the whole load (a rigid grasp, or a
//!   cup), the squeeze objective unloads this one to exactly that apex, and the plant's rounding
//!   decides whether it "separates". The program therefore keeps each contact's preload,
//!   `f_z` plus a cup's pull-off force, at least [`MIN_PRELOAD`].
//! - **The margin is at least [`MIN_MARGIN`]** (= [`MARGIN_TOLERANCE`]): a plan verified to
//!   the tolerance then never shows a negative margin, which the summary counts as a lost
//!   grasp. At margin 0 the plan sits on the cones' boundary and rounding alone "loses" it.

use super::qp::{Qp, QpStatus, MAX_VARS};
use crate::closed_chain::grasp_contact::GraspContact;
use crate::closed_chain::{DualArmData, DualArmModel};
use crate::spatial::Vec6;
use nalgebra::Matrix6;

/// What the friction policy minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ForceObjective {
    /// The sum of both contacts' normal forces `f_z` (N); a rigid grasp's is not counted.
    #[default]
    Squeeze,
    /// `Σ_j (τ_j / τ_max,j)²` over the joints (the weight 1 where a joint has no effort limit).
    Torque,
}

crate::names::named!(ForceObjective { Squeeze => "squeeze", Torque => "torque" });

/// How the controller chooses `ε_d`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum InternalForcePolicy {
    /// `ε_d` is the reference (`DecoupledController::eps_ref`).
    #[default]
    Fixed,
    /// `ε_d` from the program of the module notes.
    Friction {
        /// The margin every grasp keeps ([`MIN_MARGIN`] ≤ margin < 1; 0.1 keeps 10 % of every
        /// row's capacity).
        margin: f64,
        /// What is minimised.
        objective: ForceObjective,
        /// The weight `w ≥ 0` of `½ w ‖ε_d − ε_ref‖²` (1/N for the squeeze, 1/N² for the torque
        /// objective; ε in N and N·m).
        reference_weight: f64,
    },
}

/// The kinds of [`InternalForcePolicy`], by the names front ends use (`policy = "fixed"` in a
/// scenario, `internal="friction"` in Python).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum InternalForceKind {
    /// [`InternalForcePolicy::Fixed`].
    #[default]
    Fixed,
    /// [`InternalForcePolicy::Friction`].
    Friction,
}

crate::names::named!(InternalForceKind { Fixed => "fixed", Friction => "friction" });

/// The friction policy's margin when none is given: 10 % of every row's capacity kept.
pub const DEFAULT_MARGIN: f64 = 0.1;

/// The friction policy's reference weight when none is given: the reference is not pulled to.
pub const DEFAULT_REFERENCE_WEIGHT: f64 = 0.0;

/// `margin` is a margin the friction policy accepts: finite, in `[MIN_MARGIN, 1)`.
fn margin_ok(margin: f64) -> bool {
    margin.is_finite() && (MIN_MARGIN..1.0).contains(&margin)
}

/// `weight` is a reference weight the friction policy accepts: finite and ≥ 0.
fn reference_weight_ok(weight: f64) -> bool {
    weight.is_finite() && weight >= 0.0
}

/// The friction policy's figures as a front end gives them, by key; an absent key takes its
/// default ([`DEFAULT_MARGIN`], [`ForceObjective::Squeeze`], [`DEFAULT_REFERENCE_WEIGHT`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InternalForceArgs<'a> {
    /// `margin`.
    pub margin: Option<f64>,
    /// `objective`, by name ([`ForceObjective::NAMES`]).
    pub objective: Option<&'a str>,
    /// `reference_weight`.
    pub reference_weight: Option<f64>,
}

/// Why the figures of an internal-force policy were refused ([`InternalForcePolicy::new`]);
/// a front end puts its key (and its file and line) before the text.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InternalForceArgError {
    /// A figure given with the fixed policy, which takes none.
    #[error("only with the friction policy")]
    OnlyWithFriction {
        /// The key: `margin`, `objective` or `reference_weight`.
        key: &'static str,
    },
    /// The margin is not in `[MIN_MARGIN, 1)`.
    #[error("expected a number in [{min:e}, 1), got {value}", min = MIN_MARGIN)]
    Margin {
        /// The margin given.
        value: f64,
    },
    /// The objective is not one of [`ForceObjective::NAMES`].
    #[error("{0}")]
    Objective(crate::names::UnknownName),
    /// The reference weight is negative or not finite.
    #[error("expected a finite value ≥ 0, got {value}")]
    ReferenceWeight {
        /// The weight given.
        value: f64,
    },
}

impl InternalForceArgError {
    /// The key the error is about.
    pub fn key(&self) -> &'static str {
        match self {
            Self::OnlyWithFriction { key } => key,
            Self::Margin { .. } => "margin",
            Self::Objective(_) => "objective",
            Self::ReferenceWeight { .. } => "reference_weight",
        }
    }
}

impl InternalForcePolicy {
    /// The policy of `kind` with the figures `args`, checked in the order margin, objective,
    /// reference weight: the fixed policy takes none, the friction policy's absent ones take
    /// their defaults.
    pub fn new(kind: InternalForceKind, args: InternalForceArgs<'_>) -> Result<Self, InternalForceArgError> {
        match kind {
            InternalForceKind::Fixed => {
                for (key, given) in [("margin", args.margin.is_some()), ("objective", args.objective.is_some()), ("reference_weight", args.reference_weight.is_some())] {
                    if given {
                        return Err(InternalForceArgError::OnlyWithFriction { key });
                    }
                }
                Ok(InternalForcePolicy::Fixed)
            }
            InternalForceKind::Friction => {
                let margin = args.margin.unwrap_or(DEFAULT_MARGIN);
                if !margin_ok(margin) {
                    return Err(InternalForceArgError::Margin { value: margin });
                }
                let objective = match args.objective {
                    Some(o) => ForceObjective::parse(o).map_err(InternalForceArgError::Objective)?,
                    None => ForceObjective::default(),
                };
                let reference_weight = args.reference_weight.unwrap_or(DEFAULT_REFERENCE_WEIGHT);
                if !reference_weight_ok(reference_weight) {
                    return Err(InternalForceArgError::ReferenceWeight { value: reference_weight });
                }
                Ok(InternalForcePolicy::Friction { margin, objective, reference_weight })
            }
        }
    }

    /// The kind of this policy.
    pub fn kind(&self) -> InternalForceKind {
        match self {
            InternalForcePolicy::Fixed => InternalForceKind::Fixed,
            InternalForcePolicy::Friction { .. } => InternalForceKind::Friction,
        }
    }
}

/// How the controller chooses `c₁`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum LoadDistribution {
    /// The controller's `c1` schedule (constant, step or ramp).
    #[default]
    Schedule,
    /// From the arms' remaining torque capacity at the state (docs/theory.md §10.4).
    Capacity,
    /// A variable of the program, with `ε_d`.
    Optimal,
}

crate::names::named!(LoadDistribution { Schedule => "schedule", Capacity => "capacity", Optimal => "optimal" });

/// The `kind` names of a load distribution given as one table (a scenario's
/// `[load_distribution]`): a schedule's kinds ([`super::Schedule::NAMES`]), then the policies
/// that choose `c₁` themselves ([`LoadDistribution::NAMES`] but `schedule`).
pub const LOAD_KINDS: &[&str] = &["constant", "step", "ramp", "capacity", "optimal"];

/// The controller's force policy: the internal-force and load-distribution choices and the
/// grasps' contact models the program keeps the wrenches admissible for.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ForcePolicy {
    /// How `ε_d` is chosen.
    pub internal: InternalForcePolicy,
    /// How `c₁` is chosen.
    pub load: LoadDistribution,
    /// The contact model of each grasp, one per arm (the program's cone rows;
    /// [`GraspContact::Rigid`] has none). Empty stands for every grasp rigid
    /// ([`DecoupledController::set_force_policy`](super::DecoupledController::set_force_policy)
    /// fills it in); another length than the chain's arm count is refused there.
    pub contacts: Vec<GraspContact>,
}

/// Why a force policy was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ForcePolicyError {
    /// The margin is not in `[MIN_MARGIN, 1)`.
    #[error("internal-force margin must be in [{min:e}, 1) (at 0 the plan sits on the cones' boundary, where rounding alone loses a grasp), got {0}", min = MIN_MARGIN)]
    Margin(f64),
    /// The reference weight is negative or not finite.
    #[error("internal-force reference weight must be finite and >= 0, got {0}")]
    ReferenceWeight(f64),
    /// A policy other than the default asked of a chain of more than [`MAX_POLICY_ARMS`] arms
    /// (the program's variables would not fit its workspace).
    #[error("the internal-force policies other than the fixed reference plan at most {max} grasps, got {got} arms")]
    TooManyArms {
        /// The chain's arm count, k.
        got: usize,
        /// [`MAX_POLICY_ARMS`].
        max: usize,
    },
    /// The policy's contact list does not have one model per arm.
    #[error("the force policy has {got} grasp contacts, the chain {expected} grasps")]
    ContactCount {
        /// The chain's arm count, k.
        expected: usize,
        /// The policy's contacts.
        got: usize,
    },
    /// A contact model's figure is bad.
    #[error("grasp {grasp} contact: {source}")]
    Contact {
        /// The grasp (0-based).
        grasp: usize,
        /// The contact model's error.
        source: crate::closed_chain::GraspContactError,
    },
}

impl ForcePolicy {
    /// A policy for the grasps of `model`'s object: its contact models
    /// ([`crate::closed_chain::RigidObject::contacts`]). The controller's policy starts as
    /// this with the fixed reference and the schedule.
    pub fn for_model(model: &DualArmModel, internal: InternalForcePolicy, load: LoadDistribution) -> Self {
        ForcePolicy { internal, load, contacts: model.object().contacts().to_vec() }
    }

    /// The default law: fixed reference and the schedule, whatever the contacts (they only
    /// enter the friction policy's rows): the controller's historical law, bit for bit.
    pub fn is_default(&self) -> bool {
        self.internal == InternalForcePolicy::Fixed && self.load == LoadDistribution::Schedule
    }

    /// Check the figures.
    pub fn check(&self) -> Result<(), ForcePolicyError> {
        if let InternalForcePolicy::Friction { margin, reference_weight, .. } = self.internal {
            if !margin_ok(margin) {
                return Err(ForcePolicyError::Margin(margin));
            }
            if !reference_weight_ok(reference_weight) {
                return Err(ForcePolicyError::ReferenceWeight(reference_weight));
            }
        }
        for (grasp, c) in self.contacts.iter().enumerate() {
            c.check().map_err(|source| ForcePolicyError::Contact { grasp, source })?;
        }
        Ok(())
    }
}

/// How the last call chose `ε_d`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum PolicyStatus {
    /// No program was solved (the fixed reference).
    #[default]
    Fixed,
    /// The program was solved.
    Solved,
    /// The program was infeasible: the least-violating point was used.
    Fallback,
    /// The program was solved, but a wrench the plant realised at that state missed the
    /// policy's margin by more than [`MARGIN_TOLERANCE`] ([`verify`], set by the simulator).
    Violated,
}

impl PolicyStatus {
    /// Every status, in the order of their codes.
    pub const ALL: [PolicyStatus; 4] = [PolicyStatus::Fixed, PolicyStatus::Solved, PolicyStatus::Fallback, PolicyStatus::Violated];

    /// The record's code: 0 fixed, 1 solved, 2 fallback, 3 violated.
    pub fn code(self) -> u8 {
        self as u8
    }
}

crate::names::named!(PolicyStatus { Fixed => "fixed", Solved => "solved", Fallback => "fallback", Violated => "violated" });

/// What the force policy chose at the last call.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ForceReport {
    /// How `ε_d` was chosen.
    pub status: PolicyStatus,
    /// With [`PolicyStatus::Fallback`], the program's largest row violation (rows scaled to
    /// unit norm: N for a cone or torque row over ε); with [`PolicyStatus::Violated`], the
    /// largest shortfall of a realised margin below the policy's (margin units, above
    /// [`MARGIN_TOLERANCE`]); 0 otherwise.
    pub violation: f64,
    /// The policy's load distribution `c₁`.
    pub c1: f64,
    /// The policy's `ε_d` (world, at the centre of mass), in the parametrisation of its `c₁`.
    pub eps: Vec6,
    /// The object wrench `Y` the motion channel commands (world, at the centre of mass).
    pub y: Vec6,
    /// Dual iterations of the solve (0 without one).
    pub iterations: usize,
}

/// Regularisation `½ δ ‖ε_d − ε_ref‖²` of the squeeze objective (1/N): it makes the program
/// strictly convex and picks, among the equally small squeezes, the one nearest the reference;
/// it moves the squeeze by about `δ ‖ε − ε_ref‖²`.
pub const SQUEEZE_REGULARISATION: f64 = 1e-5;
/// The same regularisation for the torque objective (1/N²).
pub const TORQUE_REGULARISATION: f64 = 1e-9;

/// How far (margin units) a margin the plant realises may fall below the policy's margin at a
/// step still reported [`PolicyStatus::Solved`] ([`verify`]).
///
/// With the plant the controller models (the same arms and object, the joint damping
/// compensated), the realised wrench is the planned one up to rounding and the solver's
/// feasibility tolerance ([`super::qp::FEASIBILITY_TOL`], 1e-11 N on a unit row): a margin
/// error of that over the row's capacity, at most 1e-11 N / (1e-6 m · 1 N) = 1e-5 for a point
/// contact at the least preload ([`MIN_PRELOAD`], [`crate::closed_chain::grasp_contact::POINT_LEVER`]),
/// and 4e-11 over the 4 s of the shipped 4 cm patch lift (4e-13 beside a rigid grasp; measured
/// in tests/rust/force_policy.rs). 1e-4 is ten times that worst case. A plant the controller
/// does not model realises wrenches that miss the plan by far more (the same lift with the
/// joint damping left uncompensated: 0.0048 below the margin after 4 s, more than 1e-4 at 436
/// of the first 501 steps), and those steps are violated.
pub const MARGIN_TOLERANCE: f64 = 1e-4;

/// The smallest margin of the friction policy: [`MARGIN_TOLERANCE`], so that a step verified
/// to the tolerance has every realised margin ≥ 0, a grasp that the summary never counts as
/// lost (the module notes).
pub const MIN_MARGIN: f64 = MARGIN_TOLERANCE;

/// The least preload (N) the friction program keeps at a grasp with a contact model: `f_z ≥
/// MIN_PRELOAD` at a patch or a point, `f_z + F ≥ MIN_PRELOAD` at a cup of pull-off force `F`
/// (the module notes). It keeps every capacity of a pressing row, `μ f_z`, `(b/2) f_z`,
/// `ℓ f_z`, above the rounding of the wrenches the plant realises by many orders of magnitude
/// (1 N · [`crate::closed_chain::grasp_contact::MIN_FRICTION`] = 1e-3 N against about 1e-14 N),
/// and is small beside the loads of a grasp that carries anything.
pub const MIN_PRELOAD: f64 = 1.0;

/// Most rows of a program: two contacts' rows and preloads, two per joint and two bounds of
/// `c₁`.
fn max_rows(n: usize) -> usize {
    2 * crate::closed_chain::grasp_contact::MAX_ROWS + 2 + 2 * n + 2
}

/// Check the plan of the last call against the margins the plant realised at the same state
/// (`realised[i]`: grasp i's margin, one per grasp, `Record::grasp_margin`, +∞ for a rigid
/// grasp, NaN taken as the worst). A [`PolicyStatus::Solved`] report of the friction policy whose smallest realised
/// margin is more than [`MARGIN_TOLERANCE`] below the policy's margin becomes
/// [`PolicyStatus::Violated`], with the shortfall as its `violation`. Any other report is left
/// as it is (a fallback already says that the program could not keep the margin; the fixed
/// policy and `optimal` without friction plan no margin). Returns whether the report changed.
pub fn verify(report: &mut ForceReport, policy: &ForcePolicy, realised: &[f64]) -> bool {
    let InternalForcePolicy::Friction { margin, .. } = policy.internal else { return false };
    if report.status != PolicyStatus::Solved {
        return false;
    }
    let least = realised.iter().map(|&m| if m.is_nan() { -1.0 } else { m }).fold(f64::INFINITY, f64::min);
    let shortfall = margin - least;
    if shortfall > MARGIN_TOLERANCE {
        report.status = PolicyStatus::Violated;
        report.violation = shortfall;
        return true;
    }
    false
}

/// The policy's workspace (allocated with the controller).
#[derive(Clone, Debug)]
pub(crate) struct PolicyWorkspace {
    pub(crate) qp: Qp,
    /// The effort limit of each joint (∞ without one).
    pub(crate) effort: Vec<f64>,
    /// The last call's inputs (torque with `τ₁ˢ = 0`, `Y`, `c₁` of the schedule, `ε_ref`,
    /// `K_i∫`), so that the program can be solved again at that state.
    pub(crate) tau_base: Vec<f64>,
    pub(crate) last: Option<(Vec6, f64, Vec6, Vec6)>,
    /// The k-grasp program's workspace (k ≥ 3 arms, up to [`MAX_POLICY_ARMS`]; `None` for two
    /// arms and for more than that bound, where only the default policy runs).
    pub(crate) multi: Option<Box<MultiWorkspace>>,
}

impl PolicyWorkspace {
    pub(crate) fn new(model: &DualArmModel) -> Self {
        let effort = model.arms().iter().flat_map(|a| a.joints().iter().map(|j| j.effort_limit)).collect::<Vec<_>>();
        let n = effort.len();
        let k = model.arm_count();
        let multi = (3..=MAX_POLICY_ARMS).contains(&k).then(|| Box::new(MultiWorkspace::new(k, n)));
        PolicyWorkspace { qp: Qp::new(max_rows(n)), effort, tau_base: vec![0.0; n], last: None, multi }
    }

    /// Forget the warm start (both programs).
    pub(crate) fn cold(&mut self) {
        self.qp.cold();
        if let Some(mw) = self.multi.as_mut() {
            mw.qp.cold();
        }
    }
}

/// What the controller passes at a call.
pub(crate) struct Inputs<'a> {
    pub model: &'a DualArmModel,
    pub data: &'a DualArmData,
    /// The object wrench `Y` of the commanded motion.
    pub y: Vec6,
    /// The law's torque with `τ₁ˢ = 0`.
    pub tau_base: &'a [f64],
    /// The schedule's `c₁` (the model's).
    pub c1e: f64,
    /// The reference `ε_ref` (world), in the schedule's parametrisation.
    pub eps_ref: Vec6,
    /// `K_i ∫ (ε_d − ε_m) dt`.
    pub ki_int: Vec6,
}

/// The chosen command.
pub(crate) struct Outcome {
    /// `τ₁ˢ` in the schedule's parametrisation (integral included).
    pub tau1s: Vec6,
    /// `ε_d` in the schedule's parametrisation (no integral).
    pub eps_e: Vec6,
    pub report: ForceReport,
}

/// Column `j` of `A*` (joint j's row of `A*ᵀ`).
fn a_col(data: &DualArmData, j: usize) -> Vec6 {
    Vec6::from_column_slice(&data.a_star.as_slice()[6 * j..6 * j + 6])
}

/// `M_i = diag(Rᵀ, Rᵀ) L_i⁻¹`: world wrench about the centre of mass → contact-frame wrench at
/// the tool, `R` = object pose · grasp i.
fn contact_map(model: &DualArmModel, data: &DualArmData, i: usize) -> Matrix6<f64> {
    let rot = data.object_pose.rotation * model.object().grasp(i).rotation;
    let rt = rot.transpose();
    let r = data.r[i];
    let s = nalgebra::Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0);
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-rt * s));
    m
}

/// The arms' remaining capacity along their share of `Y` and the `c₁` it gives.
///
/// With `τ^pre` the law's torque without the object's wrench (each arm's own motion terms)
/// plus the internal wrench's `A*ᵀ(ε_ref + K_i∫)`, and `g_i = J'_iᵀ Y` the torque of arm i per
/// unit share of `Y`, arm i's capacity is the largest share `s_i ≥ 0` with
/// `|τ^pre_j + s_i g_ij| ≤ τ_max,j` on all its joints, `s_i = min_j (τ_max,j − sgn(g_ij) τ^pre_j)
/// / |g_ij|` (clipped at 0). Then `c₁ = s₁ / (s₁ + s₂)`: both arms use the same fraction of
/// their capacity, and no joint exceeds its limit whenever `s₁ + s₂ ≥ 1`. An arm with no limit
/// along `g` takes it all (both: the schedule's `c₁`).
pub(crate) fn capacity_c1(inp: &Inputs<'_>, effort: &[f64]) -> f64 {
    let (model, data) = (inp.model, inp.data);
    let c = [inp.c1e, 1.0 - inp.c1e];
    let eps = inp.eps_ref + inp.ki_int;
    let mut s = [f64::INFINITY; 2];
    for i in 0..2 {
        let range = model.range(i);
        let jp = &data.j_prime[i];
        let col = |k: usize| Vec6::from_column_slice(&jp.as_slice()[6 * k..6 * k + 6]);
        let gmax = (0..range.len()).map(|k| col(k).dot(&inp.y).abs()).fold(0.0, f64::max);
        for (k, j) in range.clone().enumerate() {
            let gj = col(k).dot(&inp.y);
            let lim = effort[j];
            if !lim.is_finite() || gj.abs() <= 1e-12 * gmax || gj == 0.0 {
                continue;
            }
            // τ^pre: the law's torque minus the object's share c_i J'_iᵀ Y, plus A*ᵀ ε.
            let pre = inp.tau_base[j] - c[i] * gj + a_col(data, j).dot(&eps);
            let room = (lim - gj.signum() * pre) / gj.abs();
            s[i] = s[i].min(room.max(0.0));
        }
    }
    match (s[0].is_finite(), s[1].is_finite()) {
        (false, false) => inp.c1e,
        (false, true) => 1.0,
        (true, false) => 0.0,
        (true, true) if s[0] + s[1] > 0.0 => s[0] / (s[0] + s[1]),
        _ => 0.5,
    }
}

/// Choose `ε_d` (and `c₁`) for the controller's call. Allocates nothing.
pub(crate) fn choose(ws: &mut PolicyWorkspace, policy: &ForcePolicy, inp: &Inputs<'_>) -> Outcome {
    ws.tau_base.copy_from_slice(inp.tau_base);
    ws.last = Some((inp.y, inp.c1e, inp.eps_ref, inp.ki_int));
    choose_again(ws, policy, inp)
}

/// [`choose`] without keeping the inputs.
fn choose_again(ws: &mut PolicyWorkspace, policy: &ForcePolicy, inp: &Inputs<'_>) -> Outcome {
    let y = inp.y;
    let c1_load = match policy.load {
        LoadDistribution::Schedule | LoadDistribution::Optimal => inp.c1e,
        LoadDistribution::Capacity => capacity_c1(inp, &ws.effort),
    };
    let fixed = |c1: f64, status: PolicyStatus, violation: f64| {
        let eps_e = inp.eps_ref + y * (inp.c1e - c1);
        Outcome { tau1s: eps_e + inp.ki_int, eps_e, report: ForceReport { status, violation, c1, eps: inp.eps_ref, y, iterations: 0 } }
    };
    let (margin, objective, weight) = match policy.internal {
        InternalForcePolicy::Fixed if policy.load != LoadDistribution::Optimal => return fixed(c1_load, PolicyStatus::Fixed, 0.0),
        // `optimal` with the fixed policy: the program without cone rows, the torque objective.
        InternalForcePolicy::Fixed => (0.0, ForceObjective::Torque, 0.0),
        InternalForcePolicy::Friction { margin, objective, reference_weight } => (margin, objective, reference_weight),
    };
    let cones = !matches!(policy.internal, InternalForcePolicy::Fixed);
    let (model, data) = (inp.model, inp.data);
    let nv = if policy.load == LoadDistribution::Optimal { 7 } else { 6 };
    // ε_p = E x + e0 (the plant's internal wrench in the schedule's parametrisation).
    // nv = 6: E = 1, e0 = (c1e − c₁) Y + K_i∫; nv = 7: E = [1, −Y], e0 = c1e Y + K_i∫.
    let e0 = if nv == 7 { y * inp.c1e + inp.ki_int } else { y * (inp.c1e - c1_load) + inp.ki_int };
    // Eᵀ v for a 6-vector v.
    let et = |v: &Vec6| -> [f64; MAX_VARS] {
        let mut out = [0.0; MAX_VARS];
        out[..6].copy_from_slice(v.as_slice());
        if nv == 7 {
            out[6] = -v.dot(&y);
        }
        out
    };
    let qp = &mut ws.qp;
    // invariant: nv is 6 or 7, below MAX_VARS (8).
    qp.reset(nv).expect("6 or 7 variables");
    // φ₁ = −E x + (c1e Y − e0), φ₂ = E x + ((1 − c1e) Y + e0).
    let k = [y * inp.c1e - e0, y * (1.0 - inp.c1e) + e0];
    let sigma = [-1.0, 1.0];
    let mut squeeze_g = [0.0; MAX_VARS];
    let mut preload: [Option<([f64; MAX_VARS], f64)>; 2] = [None; 2];
    for i in 0..2 {
        let m = contact_map(model, data, i);
        // The squeeze objective: f_z,i = (M_iᵀ e_z)·φ_i.
        // A weld need not press: a rigid grasp's normal force is not counted.
        if policy.contacts[i] != GraspContact::Rigid {
            let mz: Vec6 = m.row(2).transpose();
            let c = et(&mz);
            for v in 0..nv {
                squeeze_g[v] += sigma[i] * c[v];
            }
        }
        if !cones {
            continue;
        }
        // The preload (pushed after every other row, so that the other rows keep their
        // indices, which the warm start names): −f_z ≤ F − MIN_PRELOAD, F the cup's pull-off
        // force, 0 for a patch or a point; a rigid grasp has none.
        let pull = match policy.contacts[i] {
            GraspContact::Rigid => None,
            GraspContact::Patch { .. } | GraspContact::Point { .. } => Some(0.0),
            GraspContact::Suction { pull_off, .. } => Some(pull_off),
        };
        if let Some(f) = pull {
            let coef: Vec6 = -m.row(2).transpose();
            let ex = et(&coef);
            let mut row = [0.0; MAX_VARS];
            for v in 0..nv {
                row[v] = sigma[i] * ex[v];
            }
            preload[i] = Some((row, f - MIN_PRELOAD - coef.dot(&k[i])));
        }
        let rows = policy.contacts[i].rows();
        for r in 0..rows.len {
            let mut a = Vec6::from_column_slice(&rows.a[r]);
            a[2] += margin * rows.cap_fz[r];
            let b = rows.b[r] - margin * rows.cap_0[r];
            let coef: Vec6 = m.transpose() * a;
            let ex = et(&coef);
            let mut row = [0.0; MAX_VARS];
            for v in 0..nv {
                row[v] = sigma[i] * ex[v];
            }
            // invariant: the workspace holds max_rows(n) = 2·MAX_ROWS + 2 + 2n + 2 rows, the most
            // a program pushes (two contacts' rows and preloads, two per joint, two for c₁).
            qp.push_row(&row[..nv], b - coef.dot(&k[i])).expect("rows fit");
        }
    }
    let n = model.dof();
    let finite_max = ws.effort.iter().copied().filter(|l| l.is_finite()).fold(0.0, f64::max);
    let mut h = [[0.0; MAX_VARS]; MAX_VARS];
    let mut g = [0.0; MAX_VARS];
    for j in 0..n {
        let aj = a_col(data, j);
        let v = et(&aj);
        let tj = inp.tau_base[j] + aj.dot(&e0);
        let lim = ws.effort[j];
        if lim.is_finite() {
            // invariant: within max_rows(n), as above.
            qp.push_row(&v[..nv], lim - tj).expect("rows fit");
            let mut neg = [0.0; MAX_VARS];
            for c in 0..nv {
                neg[c] = -v[c];
            }
            // invariant: within max_rows(n), as above.
            qp.push_row(&neg[..nv], lim + tj).expect("rows fit");
        }
        if objective == ForceObjective::Torque {
            let w = if lim.is_finite() && lim > 0.0 { 1.0 / (lim * lim) } else if finite_max > 0.0 { 1.0 / (finite_max * finite_max) } else { 1.0 };
            for r in 0..nv {
                g[r] += w * tj * v[r];
                for c in 0..nv {
                    h[r][c] += w * v[r] * v[c];
                }
            }
        }
    }
    if nv == 7 {
        let mut up = [0.0; 7];
        up[6] = 1.0;
        // invariant: within max_rows(n), as above (the two c₁ rows).
        qp.push_row(&up, 1.0).expect("rows fit");
        up[6] = -1.0;
        // invariant: within max_rows(n), as above.
        qp.push_row(&up, 0.0).expect("rows fit");
    }
    for (row, b) in preload.iter().flatten() {
        // invariant: within max_rows(n), as above (the two preload rows).
        qp.push_row(&row[..nv], *b).expect("rows fit");
    }
    let delta = match objective {
        ForceObjective::Squeeze => {
            g = squeeze_g;
            SQUEEZE_REGULARISATION
        }
        ForceObjective::Torque => TORQUE_REGULARISATION,
    };
    // ½ (w + δ) ‖ε_d − ε_ref‖², and ½ δ (1 + ‖Y‖²) (c₁ − c1e)² for the seventh variable.
    let wr = weight + delta;
    for v in 0..6 {
        h[v][v] += wr;
        g[v] -= wr * inp.eps_ref[v];
    }
    if nv == 7 {
        let dc = delta * (1.0 + y.norm_squared());
        h[6][6] += dc;
        g[6] -= dc * inp.c1e;
    }
    *qp.h_mut() = h;
    *qp.g_mut() = g;
    let status = qp.solve();
    let (status, violation) = match status {
        QpStatus::Optimal => (PolicyStatus::Solved, 0.0),
        QpStatus::Infeasible { violation } => (PolicyStatus::Fallback, violation),
        QpStatus::NotConvex => return fixed(c1_load, PolicyStatus::Fallback, f64::NAN),
    };
    let x = qp.x();
    let eps = Vec6::from_column_slice(&x[..6]);
    let c1 = if nv == 7 { x[6] } else { c1_load };
    let eps_p = eps + e0 - if nv == 7 { y * c1 } else { Vec6::zeros() };
    let eps_e = eps_p - inp.ki_int;
    Outcome { tau1s: eps_p, eps_e, report: ForceReport { status, violation, c1, eps, y, iterations: qp.iterations() } }
}

/// Solve the program again with the inputs [`choose`] kept (the controller's data still at that
/// state): the same answer, warm-started. `None` before any call of a non-default policy.
pub(crate) fn resolve(ws: &mut PolicyWorkspace, policy: &ForcePolicy, model: &DualArmModel, data: &DualArmData) -> Option<ForceReport> {
    let (y, c1e, eps_ref, ki_int) = ws.last?;
    let tau_base = std::mem::take(&mut ws.tau_base);
    let out = choose_again(ws, policy, &Inputs { model, data, y, tau_base: &tau_base, c1e, eps_ref, ki_int });
    ws.tau_base = tau_base;
    Some(out.report)
}

/// Most arms the policies other than the default plan for: the k-grasp program has 6(k − 1)
/// internal-wrench variables and, with [`LoadDistribution::Optimal`], k − 1 shares, and its
/// workspace holds [`WIDE_VARS`] − 1 of them (7 · 4 = 28 at k = 5).
pub const MAX_POLICY_ARMS: usize = 5;

/// The width of the k-grasp program's workspace ([`Qp`]`<WIDE_VARS>`): `7 (k − 1)` variables and
/// the least-violation slack for k up to [`MAX_POLICY_ARMS`].
pub const WIDE_VARS: usize = 32;

// invariant: the widest k-grasp program and its slack fit the wide workspace.
const _: () = assert!(7 * (MAX_POLICY_ARMS - 1) + 1 <= WIDE_VARS);

/// Most rows of a k-grasp program: k contacts' rows and preloads, two per joint and the k rows
/// of the shares' simplex.
fn max_rows_multi(k: usize, n: usize) -> usize {
    k * crate::closed_chain::grasp_contact::MAX_ROWS + k + 2 * n + k
}

/// The k-grasp program's workspace (k ≥ 3), allocated with the controller, and its last plan.
#[derive(Clone, Debug)]
pub(crate) struct MultiWorkspace {
    pub(crate) qp: Qp<WIDE_VARS>,
    k: usize,
    /// The last call's inputs for [`resolve_multi`]: `Y`, `ε_ref` and `K_i∫` (6(k − 1) each).
    y: Vec6,
    eps_ref: Vec<f64>,
    ki_int: Vec<f64>,
    has_inputs: bool,
    /// The last plan: `τ₁ˢ` and `ε_d` in the controller's shares' parametrisation (integral
    /// included and not), `ε_d` in the plan's own shares, and those shares (k).
    pub(crate) tau1s: Vec<f64>,
    pub(crate) eps_e: Vec<f64>,
    pub(crate) eps: Vec<f64>,
    pub(crate) shares: Vec<f64>,
    /// A plan was commanded since the last reset (its `eps_e` is the integral's `ε_d`).
    pub(crate) has_plan: bool,
    /// Per grasp: the contact map `M_i` and the constant part of `φ_i` (see [`choose_multi`]).
    maps: Vec<Matrix6<f64>>,
    phi0: Vec<Vec6>,
    /// `e₀` (6(k − 1)) and the capacity of each arm (k).
    e0: Vec<f64>,
    cap: Vec<f64>,
}

impl MultiWorkspace {
    fn new(k: usize, n: usize) -> Self {
        let m = 6 * (k - 1);
        MultiWorkspace {
            qp: Qp::with_rows(max_rows_multi(k, n)),
            k,
            y: Vec6::zeros(),
            eps_ref: vec![0.0; m],
            ki_int: vec![0.0; m],
            has_inputs: false,
            tau1s: vec![0.0; m],
            eps_e: vec![0.0; m],
            eps: vec![0.0; m],
            shares: vec![0.0; k],
            has_plan: false,
            maps: vec![Matrix6::zeros(); k],
            phi0: vec![Vec6::zeros(); k],
            e0: vec![0.0; m],
            cap: vec![0.0; k],
        }
    }
}

/// What the controller passes at a call with k ≥ 3 arms.
pub(crate) struct InputsMulti<'a> {
    pub model: &'a DualArmModel,
    pub data: &'a DualArmData,
    /// The object wrench `Y` of the commanded motion.
    pub y: Vec6,
    /// The law's torque with `τ₁ˢ = 0`.
    pub tau_base: &'a [f64],
    /// The reference `ε_ref` (world, star basis, 6(k − 1)), in the model's shares'
    /// parametrisation.
    pub eps_ref: &'a [f64],
    /// `K_i ∫ (ε_d − ε_m) dt` (6(k − 1)).
    pub ki_int: &'a [f64],
}

/// Column `j` of `A*` (6(k − 1) entries).
fn a_col_multi(data: &DualArmData, m: usize, j: usize) -> &[f64] {
    &data.a_star.as_slice()[m * j..m * j + m]
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The shares from the arms' remaining capacity, k arms, into `shares`: the rule of
/// [`capacity_c1`] per arm, `s_i` the largest share of `Y` arm i takes before a joint reaches
/// its effort limit (its torque `τ^pre + s_i J'_iᵀ Y`, `τ^pre` without the object's wrench, with
/// `A*ᵀ (ε_ref + K_i∫)`), and `c_i = s_i / Σ_l s_l`: every arm uses the same fraction of its
/// capacity, and no joint passes its limit whenever `Σ s_i ≥ 1`. Edge cases: the arms with
/// no limit along `Y` (`s_i = ∞`), if any, share `Y` in the proportion of the model's shares
/// (equally when those are all 0); all capacities 0: equal shares `1/k`. For two arms this is
/// [`capacity_c1`]'s rule (one arm without a limit takes it all, both: the schedule).
fn capacity_shares(inp: &InputsMulti<'_>, effort: &[f64], cap: &mut [f64], shares: &mut [f64]) {
    let (model, data) = (inp.model, inp.data);
    let k = model.arm_count();
    let m = model.constraint_dim();
    let cs = model.c();
    for i in 0..k {
        let mut s = f64::INFINITY;
        let range = model.range(i);
        let jp = &data.j_prime[i];
        let col = |c: usize| Vec6::from_column_slice(&jp.as_slice()[6 * c..6 * c + 6]);
        let gmax = (0..range.len()).map(|c| col(c).dot(&inp.y).abs()).fold(0.0, f64::max);
        for (c, j) in range.clone().enumerate() {
            let gj = col(c).dot(&inp.y);
            let lim = effort[j];
            if !lim.is_finite() || gj.abs() <= 1e-12 * gmax || gj == 0.0 {
                continue;
            }
            let a = a_col_multi(data, m, j);
            let eps: f64 = (0..m).map(|r| a[r] * (inp.eps_ref[r] + inp.ki_int[r])).sum();
            let pre = inp.tau_base[j] - cs[i] * gj + eps;
            let room = (lim - gj.signum() * pre) / gj.abs();
            s = s.min(room.max(0.0));
        }
        cap[i] = s;
    }
    let unlimited = cap.iter().filter(|s| !s.is_finite()).count();
    if unlimited > 0 {
        let weight: f64 = (0..k).filter(|&i| !cap[i].is_finite()).map(|i| cs[i]).sum();
        for i in 0..k {
            shares[i] = match (cap[i].is_finite(), weight > 0.0) {
                (true, _) => 0.0,
                (false, true) => cs[i] / weight,
                (false, false) => 1.0 / unlimited as f64,
            };
        }
        return;
    }
    let total: f64 = cap.iter().sum();
    for i in 0..k {
        shares[i] = if total > 0.0 { cap[i] / total } else { 1.0 / k as f64 };
    }
}

/// The row `Eᵀ E_iᵀ a` over the program's variables for a 6-vector `a` applied to grasp i's
/// `φ_i`: `E_i` maps the star-basis ε to grasp i's internal wrench (`−Σ_j ε_j` for grasp 0,
/// `ε_i` for grasp i ≥ 1), `E` the variables to ε (with the shares: `ε_p,j += c_j Y`).
fn grasp_row(i: usize, a: &Vec6, m: usize, y: &Vec6, optimal: bool, row: &mut [f64; WIDE_VARS]) {
    *row = [0.0; WIDE_VARS];
    let blocks = m / 6;
    let ay = a.dot(y);
    if i == 0 {
        for b in 0..blocks {
            for c in 0..6 {
                row[6 * b + c] = -a[c];
            }
            if optimal {
                row[m + b] = -ay;
            }
        }
    } else {
        for c in 0..6 {
            row[6 * (i - 1) + c] = a[c];
        }
        if optimal {
            row[m + i - 1] = ay;
        }
    }
}

/// The program of the module notes for k ≥ 3 grasps ([`MAX_POLICY_ARMS`] at most): the plan
/// goes to the workspace (`tau1s`, `eps_e`, `eps`, `shares`) and the report is returned.
/// Allocates nothing.
///
/// The controller's model has the shares `c^s` (its parametrisation of ε); a plan with shares
/// `c` and internal wrench `ε_d` gives the same grasp wrenches as `(c^s, ε_e)` with
/// `ε_e,j = ε_d,j + (c_j − c^s_j) Y` (j = 2…k; arm 1's follows), so the controller commands
/// `τ₁ˢ = ε_p = ε_e + K_i∫`, and grasp i's wrench about the centre of mass is
/// `φ_i = c^s_i Y + E_i ε_p`. Variables: `x = ε_d` (6(k − 1)), with
/// [`LoadDistribution::Optimal`] also `c_2 … c_k` (`c_1 = 1 − Σ_j c_j`), on the simplex
/// (`c_j ≥ 0`, `Σ_j c_j ≤ 1`). `ε_p = E x + e₀`: `e₀,j = (c_j − c^s_j) Y + K_i∫_j` for fixed
/// shares, `e₀,j = −c^s_j Y + K_i∫_j` (and `E` adds `c_j Y`) for the optimal ones. Rows in the
/// two-arm order: every grasp's cone rows with the margin, the torque limits, the simplex, the
/// preloads last.
pub(crate) fn choose_multi(ws: &mut PolicyWorkspace, policy: &ForcePolicy, inp: &InputsMulti<'_>) -> ForceReport {
    // invariant: the controller builds the wide workspace for 3 ≤ k ≤ MAX_POLICY_ARMS and calls
    // this only then (set_force_policy refuses a non-default policy beyond the bound).
    let mw = ws.multi.as_deref_mut().expect("k-grasp workspace");
    mw.y = inp.y;
    mw.eps_ref.copy_from_slice(inp.eps_ref);
    mw.ki_int.copy_from_slice(inp.ki_int);
    mw.has_inputs = true;
    ws.tau_base.copy_from_slice(inp.tau_base);
    choose_multi_again(mw, &ws.effort, policy, inp)
}

fn choose_multi_again(mw: &mut MultiWorkspace, effort: &[f64], policy: &ForcePolicy, inp: &InputsMulti<'_>) -> ForceReport {
    let (model, data, y) = (inp.model, inp.data, inp.y);
    let k = mw.k;
    let m = 6 * (k - 1);
    let cs = model.c();
    match policy.load {
        LoadDistribution::Schedule | LoadDistribution::Optimal => mw.shares.copy_from_slice(cs),
        LoadDistribution::Capacity => capacity_shares(inp, effort, &mut mw.cap, &mut mw.shares),
    }
    // The plan with ε_d = ε_ref at the current shares.
    let fixed = |mw: &mut MultiWorkspace, status: PolicyStatus, violation: f64| {
        for j in 1..k {
            for c in 0..6 {
                let r = 6 * (j - 1) + c;
                mw.eps[r] = inp.eps_ref[r];
                mw.eps_e[r] = inp.eps_ref[r] + (mw.shares[j] - cs[j]) * y[c];
                mw.tau1s[r] = mw.eps_e[r] + inp.ki_int[r];
            }
        }
        ForceReport { status, violation, c1: mw.shares[0], eps: Vec6::from_column_slice(&mw.eps[..6]), y, iterations: 0 }
    };
    let (margin, objective, weight) = match policy.internal {
        InternalForcePolicy::Fixed if policy.load != LoadDistribution::Optimal => return fixed(mw, PolicyStatus::Fixed, 0.0),
        InternalForcePolicy::Fixed => (0.0, ForceObjective::Torque, 0.0),
        InternalForcePolicy::Friction { margin, objective, reference_weight } => (margin, objective, reference_weight),
    };
    let cones = !matches!(policy.internal, InternalForcePolicy::Fixed);
    let optimal = policy.load == LoadDistribution::Optimal;
    let nv = if optimal { m + k - 1 } else { m };
    for j in 1..k {
        let shift = if optimal { -cs[j] } else { mw.shares[j] - cs[j] };
        for c in 0..6 {
            let r = 6 * (j - 1) + c;
            mw.e0[r] = shift * y[c] + inp.ki_int[r];
        }
    }
    // φ_i = c^s_i Y + E_i e₀ + (the variables' part).
    for i in 0..k {
        let mut e = Vec6::zeros();
        if i == 0 {
            for b in mw.e0.chunks_exact(6) {
                e -= Vec6::from_column_slice(b);
            }
        } else {
            e = Vec6::from_column_slice(&mw.e0[6 * (i - 1)..6 * i]);
        }
        mw.phi0[i] = y * cs[i] + e;
        mw.maps[i] = contact_map(model, data, i);
    }
    let qp = &mut mw.qp;
    // invariant: 6 ≤ nv ≤ 7 (MAX_POLICY_ARMS − 1) < WIDE_VARS (the const assertion above).
    qp.reset(nv).expect("fits the wide workspace");
    let mut row = [0.0; WIDE_VARS];
    let mut g = [0.0; WIDE_VARS];
    let mut squeeze_g = [0.0; WIDE_VARS];
    for i in 0..k {
        let contact = policy.contacts[i];
        let mt = mw.maps[i].transpose();
        if contact != GraspContact::Rigid {
            let mz: Vec6 = mw.maps[i].row(2).transpose();
            grasp_row(i, &mz, m, &y, optimal, &mut row);
            for v in 0..nv {
                squeeze_g[v] += row[v];
            }
        }
        if !cones {
            continue;
        }
        let rows = contact.rows();
        for r in 0..rows.len {
            let mut a = Vec6::from_column_slice(&rows.a[r]);
            a[2] += margin * rows.cap_fz[r];
            let b = rows.b[r] - margin * rows.cap_0[r];
            let coef: Vec6 = mt * a;
            grasp_row(i, &coef, m, &y, optimal, &mut row);
            // invariant: the workspace holds max_rows_multi(k, n) rows, the most a program
            // pushes (k contacts' rows and preloads, two per joint, k for the simplex).
            qp.push_row(&row[..nv], b - coef.dot(&mw.phi0[i])).expect("rows fit");
        }
    }
    let n = model.dof();
    let finite_max = effort.iter().copied().filter(|l| l.is_finite()).fold(0.0, f64::max);
    let mut hh = [[0.0; WIDE_VARS]; WIDE_VARS];
    for j in 0..n {
        let a = a_col_multi(data, m, j);
        row = [0.0; WIDE_VARS];
        row[..m].copy_from_slice(a);
        if optimal {
            for b in 0..k - 1 {
                row[m + b] = dot(&a[6 * b..6 * b + 6], y.as_slice());
            }
        }
        let tj = inp.tau_base[j] + dot(a, &mw.e0);
        let lim = effort[j];
        if lim.is_finite() {
            // invariant: within max_rows_multi(k, n), as above.
            qp.push_row(&row[..nv], lim - tj).expect("rows fit");
            let mut neg = [0.0; WIDE_VARS];
            for c in 0..nv {
                neg[c] = -row[c];
            }
            // invariant: within max_rows_multi(k, n), as above.
            qp.push_row(&neg[..nv], lim + tj).expect("rows fit");
        }
        if objective == ForceObjective::Torque {
            let w = if lim.is_finite() && lim > 0.0 { 1.0 / (lim * lim) } else if finite_max > 0.0 { 1.0 / (finite_max * finite_max) } else { 1.0 };
            for r in 0..nv {
                g[r] += w * tj * row[r];
                for c in 0..nv {
                    hh[r][c] += w * row[r] * row[c];
                }
            }
        }
    }
    if optimal {
        // −c_j ≤ 0 (j = 2…k) and Σ_j c_j ≤ 1 (c_1 ≥ 0).
        for j in 0..k - 1 {
            row = [0.0; WIDE_VARS];
            row[m + j] = -1.0;
            // invariant: within max_rows_multi(k, n), as above (the k simplex rows).
            qp.push_row(&row[..nv], 0.0).expect("rows fit");
        }
        row = [0.0; WIDE_VARS];
        for j in 0..k - 1 {
            row[m + j] = 1.0;
        }
        // invariant: within max_rows_multi(k, n), as above.
        qp.push_row(&row[..nv], 1.0).expect("rows fit");
    }
    if cones {
        for i in 0..k {
            let pull = match policy.contacts[i] {
                GraspContact::Rigid => None,
                GraspContact::Patch { .. } | GraspContact::Point { .. } => Some(0.0),
                GraspContact::Suction { pull_off, .. } => Some(pull_off),
            };
            if let Some(f) = pull {
                // −f_z ≤ F − MIN_PRELOAD.
                let coef: Vec6 = -mw.maps[i].row(2).transpose();
                grasp_row(i, &coef, m, &y, optimal, &mut row);
                // invariant: within max_rows_multi(k, n), as above (the k preload rows).
                qp.push_row(&row[..nv], f - MIN_PRELOAD - coef.dot(&mw.phi0[i])).expect("rows fit");
            }
        }
    }
    let delta = match objective {
        ForceObjective::Squeeze => {
            g = squeeze_g;
            SQUEEZE_REGULARISATION
        }
        ForceObjective::Torque => TORQUE_REGULARISATION,
    };
    let wr = weight + delta;
    for v in 0..m {
        hh[v][v] += wr;
        g[v] -= wr * inp.eps_ref[v];
    }
    if optimal {
        let dc = delta * (1.0 + y.norm_squared());
        for j in 0..k - 1 {
            hh[m + j][m + j] += dc;
            g[m + j] -= dc * cs[j + 1];
        }
    }
    *qp.h_mut() = hh;
    *qp.g_mut() = g;
    let (status, violation) = match qp.solve() {
        QpStatus::Optimal => (PolicyStatus::Solved, 0.0),
        QpStatus::Infeasible { violation } => (PolicyStatus::Fallback, violation),
        QpStatus::NotConvex => return fixed(mw, PolicyStatus::Fallback, f64::NAN),
    };
    let iterations = qp.iterations();
    let x = mw.qp.x();
    if optimal {
        let mut rest = 0.0;
        for j in 1..k {
            mw.shares[j] = x[m + j - 1];
            rest += x[m + j - 1];
        }
        mw.shares[0] = 1.0 - rest;
    }
    for j in 1..k {
        let cj = if optimal { x[m + j - 1] } else { 0.0 };
        for c in 0..6 {
            let r = 6 * (j - 1) + c;
            mw.eps[r] = x[r];
            mw.tau1s[r] = x[r] + mw.e0[r] + cj * y[c];
            mw.eps_e[r] = mw.tau1s[r] - inp.ki_int[r];
        }
    }
    ForceReport { status, violation, c1: mw.shares[0], eps: Vec6::from_column_slice(&mw.eps[..6]), y, iterations }
}

/// [`resolve`] for k ≥ 3 arms: the program again with the inputs [`choose_multi`] kept.
pub(crate) fn resolve_multi(ws: &mut PolicyWorkspace, policy: &ForcePolicy, model: &DualArmModel, data: &DualArmData) -> Option<ForceReport> {
    let mw = ws.multi.as_deref_mut()?;
    if !mw.has_inputs {
        return None;
    }
    let eps_ref = std::mem::take(&mut mw.eps_ref);
    let ki_int = std::mem::take(&mut mw.ki_int);
    let inp = InputsMulti { model, data, y: mw.y, tau_base: &ws.tau_base, eps_ref: &eps_ref, ki_int: &ki_int };
    let report = choose_multi_again(mw, &ws.effort, policy, &inp);
    mw.eps_ref = eps_ref;
    mw.ki_int = ki_int;
    Some(report)
}

#[cfg(test)]
mod option_tests {
    use super::*;

    #[test]
    fn load_kinds_are_the_schedules_then_the_policies() {
        let policies = LoadDistribution::NAMES.iter().filter(|n| **n != LoadDistribution::Schedule.name());
        let expected: Vec<&str> = super::super::Schedule::NAMES.iter().copied().chain(policies.copied()).collect();
        assert_eq!(LOAD_KINDS, expected.as_slice());
    }

    #[test]
    fn internal_force_arguments() {
        let none = InternalForceArgs::default();
        assert_eq!(InternalForcePolicy::new(InternalForceKind::Fixed, none), Ok(InternalForcePolicy::Fixed));
        let friction = InternalForcePolicy::new(InternalForceKind::Friction, none).unwrap();
        assert_eq!(friction, InternalForcePolicy::Friction { margin: DEFAULT_MARGIN, objective: ForceObjective::Squeeze, reference_weight: DEFAULT_REFERENCE_WEIGHT });
        assert_eq!(friction.kind(), InternalForceKind::Friction);
        for (args, key) in [
            (InternalForceArgs { margin: Some(0.1), ..none }, "margin"),
            (InternalForceArgs { objective: Some("squeeze"), ..none }, "objective"),
            (InternalForceArgs { reference_weight: Some(0.0), ..none }, "reference_weight"),
        ] {
            assert_eq!(InternalForcePolicy::new(InternalForceKind::Fixed, args), Err(InternalForceArgError::OnlyWithFriction { key }));
        }
        for m in [0.0, MIN_MARGIN * 0.9, 1.0, f64::NAN, f64::INFINITY] {
            let e = InternalForcePolicy::new(InternalForceKind::Friction, InternalForceArgs { margin: Some(m), ..none }).unwrap_err();
            assert_eq!(e.key(), "margin");
            assert_eq!(e.to_string(), format!("expected a number in [1e-4, 1), got {m}"));
        }
        let e = InternalForcePolicy::new(InternalForceKind::Friction, InternalForceArgs { objective: Some("least"), ..none }).unwrap_err();
        assert_eq!(e.to_string(), "expected \"squeeze\" or \"torque\", got \"least\"");
        let e = InternalForcePolicy::new(InternalForceKind::Friction, InternalForceArgs { reference_weight: Some(-1.0), ..none }).unwrap_err();
        assert_eq!(e, InternalForceArgError::ReferenceWeight { value: -1.0 });
        // Checked in the order margin, objective, reference weight.
        let all_bad = InternalForceArgs { margin: Some(2.0), objective: Some("x"), reference_weight: Some(-1.0) };
        assert_eq!(InternalForcePolicy::new(InternalForceKind::Friction, all_bad).unwrap_err().key(), "margin");
    }
}
