//! The states of the controllers and of their parts: references, schedules, the force policy,
//! the diagnostics, [`DecoupledController`] (with its run state and the program's warm start),
//! [`ZeroTorque`], [`TorqueReplay`] and [`ChainController`].

use super::model::{chain_plant_from_state, chain_plant_state, ChainPlantState};
use super::{finite, length, rigid, Saved, StateError, StateKind};
use crate::control::decoupled::Diagnostics;
use crate::control::{DecoupledController, ForcePolicy, Gains, MotionReduction, PoseReference, Schedule, WrenchReference};
use crate::sim::{ChainController, TorqueReplay, ZeroTorque};
use crate::spatial::Vec6;
use serde::{Deserialize, Serialize};

pub(crate) fn check_pose_reference(kind: StateKind, r: &PoseReference) -> Result<(), StateError> {
    match r {
        PoseReference::Hold(x) => rigid(kind, "pose reference pose", x),
        PoseReference::MinimumJerk { from, to, start, duration } => {
            rigid(kind, "pose reference from_pose", from)?;
            rigid(kind, "pose reference to_pose", to)?;
            finite(kind, "pose reference start", &[*start])?;
            if !(duration.is_finite() && *duration > 0.0) {
                return Err(StateError::OutOfRange { kind, what: "pose reference duration".into(), value: *duration, rule: "finite and > 0" });
            }
            Ok(())
        }
        PoseReference::Sinusoid { center, amplitude, frequency, phase } => {
            rigid(kind, "pose reference center", center)?;
            finite(kind, "pose reference amplitude", amplitude.as_slice())?;
            finite(kind, "pose reference frequency, phase", &[*frequency, *phase])
        }
    }
}

pub(crate) fn check_wrench_reference(kind: StateKind, r: &WrenchReference) -> Result<(), StateError> {
    match r {
        WrenchReference::Constant(w) => finite(kind, "wrench reference", w.as_slice()),
        WrenchReference::Step { before, after, at } => {
            finite(kind, "wrench reference before", before.as_slice())?;
            finite(kind, "wrench reference after", after.as_slice())?;
            finite(kind, "wrench reference at", &[*at])
        }
    }
}

pub(crate) fn check_schedule(kind: StateKind, s: &Schedule) -> Result<(), StateError> {
    match *s {
        Schedule::Constant(c) => finite(kind, "schedule value", &[c]),
        Schedule::Step { before, after, at } => finite(kind, "schedule before, after, at", &[before, after, at]),
        Schedule::Ramp { from, to, start, duration } => {
            finite(kind, "schedule from, to, start", &[from, to, start])?;
            if !(duration.is_finite() && duration > 0.0) {
                return Err(StateError::OutOfRange { kind, what: "schedule duration".into(), value: duration, rule: "finite and > 0" });
            }
            Ok(())
        }
    }
}

macro_rules! plain_state {
    ($ty:ty, $kind:ident, $check:expr, $doc:literal) => {
        impl Saved for $ty {
            const KIND: StateKind = StateKind::$kind;
            type State = $ty;
            fn to_state(&self) -> $ty {
                self.clone()
            }
            #[doc = $doc]
            fn from_state(s: $ty) -> Result<Self, StateError> {
                let check: fn(StateKind, &$ty) -> Result<(), StateError> = $check;
                check(StateKind::$kind, &s)?;
                Ok(s)
            }
        }
    };
}

plain_state!(PoseReference, PoseReference, check_pose_reference, "Rigid poses, finite numbers and a positive duration, as the bindings' constructors check.");
plain_state!(WrenchReference, WrenchReference, check_wrench_reference, "Finite wrenches and switching time.");
plain_state!(Schedule, Schedule, check_schedule, "Finite values and times, a positive ramp duration.");
plain_state!(
    ForcePolicy,
    ForcePolicy,
    |kind, p: &ForcePolicy| p.check().map_err(|source| StateError::ForcePolicy { kind, source }),
    "[`ForcePolicy::check`]."
);
plain_state!(Diagnostics, Diagnostics, check_diagnostics, "Every number finite.");

fn check_diagnostics(kind: StateKind, d: &Diagnostics) -> Result<(), StateError> {
    finite(kind, "diagnostics time, c1", &[d.time, d.c1])?;
    rigid(kind, "diagnostics reference pose", &d.reference.pose)?;
    rigid(kind, "diagnostics object pose", &d.object_pose)?;
    for (what, v) in [
        ("reference twist", &d.reference.twist),
        ("reference accel", &d.reference.accel),
        ("pose error", &d.pose_error),
        ("eps desired", &d.eps_desired),
        ("integral", &d.integral),
        ("force eps", &d.force.eps),
        ("force y", &d.force.y),
    ] {
        finite(kind, &format!("diagnostics {what}"), v.as_slice())?;
    }
    if let Some(m) = &d.eps_measured {
        finite(kind, "diagnostics eps measured", m.as_slice())?;
    }
    finite(kind, "diagnostics force violation, c1", &[d.force.violation, d.force.c1])
}

/// The state of a [`DecoupledController`]: what it was made from (its model, the choice of
/// ν, `q0` and the selected joints), what may be set on it (gains, references, schedule,
/// posture targets, force policy, damping compensation) and its run state (the integral, the
/// last diagnostics, the policy's last `ε_d` and its program's warm start).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DecoupledControllerState {
    /// The controller's model of the plant (with the load distribution last applied; any arm
    /// count).
    pub model: ChainPlantState,
    /// Which pseudovelocities it servos.
    pub kind: MotionReduction,
    /// The configuration the pseudovelocities were picked at.
    pub q0: Vec<f64>,
    /// The joints that complete ν.
    pub selection: Vec<usize>,
    /// The gains.
    pub gains: Gains,
    /// The object pose trajectory.
    pub pose: PoseReference,
    /// The internal-wrench reference (arm 2's block).
    pub eps_ref: WrenchReference,
    /// The references of arms 3…k's blocks (k − 2; none for two arms).
    pub eps_ref_arms: Vec<WrenchReference>,
    /// The load distribution over time.
    pub c1: Schedule,
    /// The posture targets of the selected joints.
    pub posture: Vec<f64>,
    /// The integral `∫ (ε_d − ε_m) dt` so far (6(k − 1)).
    pub integral: Vec<f64>,
    /// The last call's `ε_d` (6(k − 1), world; zeros before a call).
    pub eps_desired: Vec<f64>,
    /// The last call's `ε_m` (6(k − 1)), if it was given measured wrenches.
    pub eps_measured: Option<Vec<f64>>,
    /// The time of the last call given measured wrenches.
    pub last_time: Option<f64>,
    /// What the last call saw and commanded.
    pub last: Option<Diagnostics>,
    /// The force policy.
    pub policy: ForcePolicy,
    /// The `ε_d` the policy commanded at the last call.
    pub policy_eps: Option<Vec6>,
    /// The rows active at the end of the program's last solve.
    pub warm_start: Vec<usize>,
    /// The joint damping the law cancels.
    pub damping: Option<Vec<f64>>,
}

pub(crate) fn decoupled_from_state(kind: StateKind, s: DecoupledControllerState) -> Result<DecoupledController, StateError> {
    let model = chain_plant_from_state(kind, s.model)?;
    let n = model.dof();
    let e = model.constraint_dim();
    length(kind, "eps_ref_arms", model.arm_count() - 2, s.eps_ref_arms.len())?;
    length(kind, "integral", e, s.integral.len())?;
    length(kind, "eps_desired", e, s.eps_desired.len())?;
    finite(kind, "eps_desired", &s.eps_desired)?;
    if let Some(m) = &s.eps_measured {
        length(kind, "eps_measured", e, m.len())?;
        finite(kind, "eps_measured", m)?;
    }
    for r in &s.eps_ref_arms {
        check_wrench_reference(kind, r)?;
    }
    length(kind, "q0", n, s.q0.len())?;
    finite(kind, "q0", &s.q0)?;
    let cc = |source| StateError::ClosedChain { kind, source };
    let mut c = DecoupledController::with_selection(model, s.kind, &s.q0, &s.selection).map_err(cc)?;
    s.gains.check().map_err(|source| StateError::Gain { kind, source })?;
    length(kind, "posture", c.posture.len(), s.posture.len())?;
    finite(kind, "posture", &s.posture)?;
    check_pose_reference(kind, &s.pose)?;
    check_wrench_reference(kind, &s.eps_ref)?;
    check_schedule(kind, &s.c1)?;
    s.c1.check_load_distribution().map_err(cc)?;
    finite(kind, "integral", &s.integral)?;
    if let Some(t) = s.last_time {
        finite(kind, "last_time", &[t])?;
    }
    if let Some(d) = &s.last {
        check_diagnostics(kind, d)?;
    }
    if let Some(e) = &s.policy_eps {
        finite(kind, "policy eps", e.as_slice())?;
    }
    c.gains = s.gains;
    c.posture = s.posture;
    c.pose = s.pose;
    c.eps_ref = s.eps_ref;
    for (j, r) in s.eps_ref_arms.into_iter().enumerate() {
        c.set_eps_ref(j + 3, r).map_err(cc)?;
    }
    c.c1 = s.c1;
    c.set_integral(&s.integral, s.last_time);
    c.set_last_internal(&s.eps_desired, s.eps_measured.as_deref());
    c.last = s.last;
    c.set_force_policy(s.policy).map_err(|source| StateError::ForcePolicy { kind, source })?;
    c.set_policy_state(s.policy_eps, &s.warm_start).map_err(|source| StateError::WarmStart { kind, source })?;
    if let Some(d) = &s.damping {
        length(kind, "damping", n, d.len())?;
    }
    c.set_damping_compensation(s.damping).map_err(|e| StateError::Options { kind, source: e.into() })?;
    Ok(c)
}

pub(crate) fn decoupled_state(c: &DecoupledController) -> DecoupledControllerState {
    let (_, last_time) = c.integral_state();
    let (policy_eps, warm) = c.policy_state();
    let k = c.model().arm_count();
    DecoupledControllerState {
        model: chain_plant_state(c.model()),
        kind: c.kind(),
        q0: c.q0().to_vec(),
        selection: c.selection().to_vec(),
        gains: c.gains.clone(),
        pose: c.pose.clone(),
        eps_ref: c.eps_ref.clone(),
        eps_ref_arms: (3..=k).filter_map(|j| c.eps_ref_of(j).cloned()).collect(),
        c1: c.c1.clone(),
        posture: c.posture.clone(),
        integral: c.integral().to_vec(),
        eps_desired: c.eps_desired().to_vec(),
        eps_measured: c.eps_measured().map(<[f64]>::to_vec),
        last_time,
        last: c.last.clone(),
        policy: c.force_policy().clone(),
        policy_eps,
        warm_start: warm.to_vec(),
        damping: c.damping_compensation().map(<[f64]>::to_vec),
    }
}

impl Saved for DecoupledController {
    const KIND: StateKind = StateKind::DecoupledController;
    type State = DecoupledControllerState;

    fn to_state(&self) -> DecoupledControllerState {
        decoupled_state(self)
    }

    /// The model restored, then [`DecoupledController::with_selection`] at `q0` (which checks
    /// the selection), and each part set through its check (gains, references, schedule,
    /// force policy, warm start, damping compensation).
    fn from_state(s: DecoupledControllerState) -> Result<Self, StateError> {
        decoupled_from_state(Self::KIND, s)
    }
}

/// The most joints a [`ZeroTorque`] state may claim: two arms of [`crate::model::MAX_DOF`].
const MAX_ZERO_DOF: usize = 2 * crate::model::MAX_DOF;

fn zero_from_state(kind: StateKind, dof: usize) -> Result<ZeroTorque, StateError> {
    if dof == 0 {
        return Err(StateError::OutOfRange { kind, what: "zero-torque dof".into(), value: 0.0, rule: "at least 1" });
    }
    if dof > MAX_ZERO_DOF {
        return Err(StateError::TooLarge { kind, what: "zero-torque dof".into(), limit: MAX_ZERO_DOF, got: dof });
    }
    Ok(ZeroTorque::new(dof))
}

impl Saved for ZeroTorque {
    const KIND: StateKind = StateKind::ZeroTorque;
    /// The number of joints.
    type State = usize;

    fn to_state(&self) -> usize {
        self.0.len()
    }

    /// At least 1 joint, at most two arms' worth.
    fn from_state(dof: usize) -> Result<Self, StateError> {
        zero_from_state(Self::KIND, dof)
    }
}

/// The state of a [`ChainController`]: the state of the controller it holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// One per simulation, so the size difference of the variants does not matter.
#[allow(clippy::large_enum_variant)]
pub enum ChainControllerState {
    /// A decoupled controller.
    Decoupled(DecoupledControllerState),
    /// Zero torque for this many joints.
    Zero(usize),
    /// A torque schedule.
    Replay(TorqueReplayState),
}

/// The state of a [`TorqueReplay`]: its parts as given to its constructors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TorqueReplayState {
    /// The step (s).
    pub dt: f64,
    /// The number of joints.
    pub dof: usize,
    /// The torques (rows × dof).
    pub tau: Vec<f64>,
    /// The feedback's gains (rows × dof × 2·dof) and states (rows × 2·dof), if any.
    pub feedback: Option<(Vec<f64>, Vec<f64>)>,
    /// The expected internal wrenches (rows × 6), if any.
    pub eps_ref: Option<Vec<f64>>,
    /// The row of the last torque returned.
    pub last_row: usize,
}

fn replay_state(r: &TorqueReplay) -> TorqueReplayState {
    TorqueReplayState {
        dt: r.dt(),
        dof: r.dof(),
        tau: r.tau().to_vec(),
        feedback: r.feedback().map(|(g, x)| (g.to_vec(), x.to_vec())),
        eps_ref: r.internal_wrench().map(<[f64]>::to_vec),
        last_row: r.last_row(),
    }
}

fn replay_from_state(kind: StateKind, s: TorqueReplayState) -> Result<TorqueReplay, StateError> {
    let err = |source| StateError::Replay { kind, source };
    let mut r = TorqueReplay::new(s.dt, s.dof, s.tau).map_err(err)?;
    if let Some((gains, states)) = s.feedback {
        r = r.with_feedback(gains, states).map_err(err)?;
    }
    if let Some(eps) = s.eps_ref {
        r = r.with_internal_wrench(eps).map_err(err)?;
    }
    r.set_last_row(s.last_row).map_err(err)?;
    Ok(r)
}

impl Saved for TorqueReplay {
    const KIND: StateKind = StateKind::TorqueReplay;
    type State = TorqueReplayState;

    fn to_state(&self) -> TorqueReplayState {
        replay_state(self)
    }

    /// Through [`TorqueReplay::new`], [`TorqueReplay::with_feedback`],
    /// [`TorqueReplay::with_internal_wrench`] and [`TorqueReplay::set_last_row`], which check it.
    fn from_state(s: TorqueReplayState) -> Result<Self, StateError> {
        replay_from_state(Self::KIND, s)
    }
}

pub(crate) fn chain_state(c: &ChainController) -> ChainControllerState {
    match c {
        ChainController::Decoupled(c) => ChainControllerState::Decoupled(decoupled_state(c)),
        ChainController::Zero(z) => ChainControllerState::Zero(z.0.len()),
        ChainController::Replay(r) => ChainControllerState::Replay(replay_state(r)),
    }
}

pub(crate) fn chain_from_state(kind: StateKind, s: ChainControllerState) -> Result<ChainController, StateError> {
    Ok(match s {
        ChainControllerState::Decoupled(d) => ChainController::Decoupled(decoupled_from_state(kind, d)?),
        ChainControllerState::Zero(n) => ChainController::Zero(zero_from_state(kind, n)?),
        ChainControllerState::Replay(r) => ChainController::Replay(replay_from_state(kind, r)?),
    })
}

impl Saved for ChainController {
    const KIND: StateKind = StateKind::ChainController;
    type State = ChainControllerState;

    fn to_state(&self) -> ChainControllerState {
        chain_state(self)
    }

    /// The controller held, restored as its own state is.
    fn from_state(s: ChainControllerState) -> Result<Self, StateError> {
        chain_from_state(Self::KIND, s)
    }
}
