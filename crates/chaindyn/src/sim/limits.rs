//! Joint limits in the simulators: the per-row flags of both records, their counts, and the
//! policy of a run that crosses a limit.
//!
//! Every recorded row carries one byte per joint (`Record::limits`, `ContactRecord::limits`),
//! a set of the bits below:
//!
//! - [`POSITION`]: `q` is outside `[lower, upper]` (joints with position limits only;
//!   continuous joints and joints without `<limit>` have none);
//! - [`VELOCITY`]: `|q̇|` exceeds the URDF velocity limit (when the URDF gives one > 0);
//! - [`TORQUE`]: the commanded torque was clipped to the effort limit (the closed chain with
//!   its `torque_limits` option; the contact simulator applies the controller's torque as it
//!   is, so it never sets this bit).
//!
//! The initial state is checked when a simulator is built: a position or velocity beyond a
//! limit is refused there ([`crate::error::JointLimitViolation`]).

pub use crate::model::{JointLimitViolation, LimitKind};
use crate::model::Model;

/// Bit of a joint whose position is outside its limits.
pub const POSITION: u8 = 1;
/// Bit of a joint whose speed exceeds its velocity limit.
pub const VELOCITY: u8 = 2;
/// Bit of a joint whose commanded torque was clipped to its effort limit.
pub const TORQUE: u8 = 4;

/// What a run does when a recorded row has a joint beyond a limit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum LimitPolicy {
    /// Flag the row and go on (the flags and their counts are in the record).
    #[default]
    Report,
    /// End the run at the first row with a flag of any kind (position, velocity or torque
    /// clipping), after that row is recorded, with a limit error.
    Stop,
}

crate::names::named!(LimitPolicy { Report => "report", Stop => "stop" });

/// Per-joint counts of the rows with each flag.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LimitCounts {
    /// Rows with the joint outside its position limits.
    pub position: Vec<usize>,
    /// Rows with the joint beyond its velocity limit.
    pub velocity: Vec<usize>,
    /// Rows with the joint's torque clipped.
    pub torque: Vec<usize>,
}

impl LimitCounts {
    /// The counts of flags stored row-major, `width` per row.
    pub fn from_flags(flags: &[u8], width: usize) -> Self {
        let mut c = LimitCounts { position: vec![0; width], velocity: vec![0; width], torque: vec![0; width] };
        if width == 0 {
            return c;
        }
        for row in flags.chunks_exact(width) {
            for (j, &f) in row.iter().enumerate() {
                c.position[j] += usize::from(f & POSITION != 0);
                c.velocity[j] += usize::from(f & VELOCITY != 0);
                c.torque[j] += usize::from(f & TORQUE != 0);
            }
        }
        c
    }
    /// Rows with this kind of flag at joint `j`.
    pub fn get(&self, kind: LimitKind, j: usize) -> usize {
        match kind {
            LimitKind::Position => self.position[j],
            LimitKind::Velocity => self.velocity[j],
            LimitKind::Torque => self.torque[j],
        }
    }
}

/// The position and velocity limits of the joints of one or two arms, read once when a
/// simulator is built, so that flagging a row is a few comparisons per joint.
#[derive(Clone, Debug, Default)]
pub(crate) struct JointBounds {
    lower: Vec<f64>,
    upper: Vec<f64>,
    velocity: Vec<f64>,
}

impl JointBounds {
    /// The limits of these arms' joints, in state order.
    pub(crate) fn new(arms: &[&Model]) -> Self {
        let joints = || arms.iter().flat_map(|a| a.joints().iter());
        JointBounds {
            lower: joints().map(|j| j.lower).collect(),
            upper: joints().map(|j| j.upper).collect(),
            velocity: joints().map(|j| j.velocity_limit).collect(),
        }
    }
    /// Set the position and velocity bits of `flags` (one per joint; other bits kept).
    /// A NaN compares false and is flagged by neither (the simulators stop on a non-finite
    /// state on their own).
    #[inline]
    pub(crate) fn flag(&self, q: &[f64], qd: &[f64], flags: &mut [u8]) {
        for i in 0..flags.len() {
            if q[i] < self.lower[i] || q[i] > self.upper[i] {
                flags[i] |= POSITION;
            }
            if qd[i].abs() > self.velocity[i] {
                flags[i] |= VELOCITY;
            }
        }
    }
}
/// The first joint of `model` (its name given as `arm_name`, `arm` 1 or 2 in a closed chain,
/// 0 for a single robot) whose position or velocity in `(q, qd)` is beyond its limit,
/// positions first; `offset` is the index of the arm's first joint in the whole state.
pub(crate) fn first_violation(model: &Model, arm: usize, arm_name: &str, offset: usize, q: &[f64], qd: Option<&[f64]>) -> Option<JointLimitViolation> {
    let make = |i: usize, kind, value, limit| JointLimitViolation { arm, arm_name: arm_name.to_string(), joint: model.joints()[i].name.clone(), index: offset + i, kind, value, limit };
    for (i, j) in model.joints().iter().enumerate() {
        if q[i] < j.lower {
            return Some(make(i, LimitKind::Position, q[i], j.lower));
        }
        if q[i] > j.upper {
            return Some(make(i, LimitKind::Position, q[i], j.upper));
        }
    }
    let qd = qd?;
    for (i, j) in model.joints().iter().enumerate() {
        if qd[i].abs() > j.velocity_limit {
            return Some(make(i, LimitKind::Velocity, qd[i], j.velocity_limit));
        }
    }
    None
}

/// The first joint of `model` whose position in `q` (or velocity in `qd`) is beyond its limit,
/// as the simulators' constructors report it; `arm` is 1 or 2 for an arm of a closed chain, 0
/// for a single robot. For front ends that check a state before building a simulation.
pub fn outside_limits(model: &Model, arm: usize, q: &[f64], qd: Option<&[f64]>) -> Option<JointLimitViolation> {
    crate::algorithms::check_len("q", model.dof(), q.len());
    if let Some(qd) = qd {
        crate::algorithms::check_len("qd", model.dof(), qd.len());
    }
    first_violation(model, arm, &arm_name(model), 0, q, qd)
}

/// The name a limit error gives an arm: `base_link → tip_link` (as inverse kinematics does).
pub(crate) fn arm_name(model: &Model) -> String {
    format!("{} → {}", model.base_link(), model.tip_link())
}
