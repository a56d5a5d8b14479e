//! What both run summaries are made of (the notes of [`super::summary`], which re-exports the
//! public items): the limit reports, the headroom, the series and the figures' readers. Each
//! simulator's summary sits beside its simulator and takes these from here.

use super::limits::{POSITION, TORQUE, VELOCITY};
use crate::model::{JointKind, Model};

/// The default bound of the `max_pose_error` check ([`super::checks::Checks`]) (m).
pub const WARN_POSE_ERROR_M: f64 = 0.01;
/// The default bound of the `max_orientation_error` check (deg).
pub const WARN_ORIENTATION_ERROR_DEG: f64 = 5.0;
/// The default `max_eps_error` check: an internal-force error `|ε − ε_ref|` is "far beyond
/// what was asked" above this many newtons plus [`WARN_WRENCH_RELATIVE`] times the peak
/// commanded force (N); the same rule is the contact runs' default `max_force_error`.
pub const WARN_FORCE_ERROR_N: f64 = 5.0;
/// The relative part of the force-error warning (see [`WARN_FORCE_ERROR_N`]).
pub const WARN_WRENCH_RELATIVE: f64 = 0.5;

/// A record that does not fit the model it is summarised with, or whose channels disagree in
/// length.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SummaryError {
    /// The record's joint count is not the model's.
    #[error("the record has {record} joints, the model {model}")]
    Joints {
        /// The record's joint count.
        record: usize,
        /// The model's.
        model: usize,
    },
    /// A channel does not hold `rows × width` numbers.
    #[error("record channel `{channel}` holds {len} values, expected {expected} ({rows} rows)")]
    Channel {
        /// The channel's name.
        channel: &'static str,
        /// Its length.
        len: usize,
        /// `rows × width`.
        expected: usize,
        /// The record's row count.
        rows: usize,
    },
}

pub(crate) fn check_len(channel: &'static str, len: usize, rows: usize, width: usize) -> Result<(), SummaryError> {
    if len == rows * width {
        Ok(())
    } else {
        Err(SummaryError::Channel { channel, len, expected: rows * width, rows })
    }
}

/// The joint that went furthest beyond one kind of limit.
#[derive(Clone, Debug, PartialEq)]
pub struct WorstJoint {
    /// The arm: 0 or 1 in a closed chain, 0 for a contact robot.
    pub arm: usize,
    /// Its column in the record's joint channels (of N12 in a closed chain, n for a contact robot).
    pub index: usize,
    /// The joint's URDF name.
    pub name: String,
    /// Revolute (rad, rad/s) or prismatic (m, m/s).
    pub kind: JointKind,
    /// Rows at which this joint was beyond the limit.
    pub steps: usize,
    /// Its largest excess beyond the limit: rad or m for a position limit, rad/s or m/s for a
    /// velocity limit.
    pub excess: f64,
}

impl WorstJoint {
    /// `arm1 joint "shoulder_lift_joint"`, with the arm named by `arm_names` (`arm 1` when it
    /// has no entry for it).
    pub fn label(&self, arm_names: &[&str]) -> String {
        match arm_names.get(self.arm) {
            Some(a) => format!("{a} joint \"{}\"", self.name),
            None => format!("arm {} joint \"{}\"", self.arm + 1, self.name),
        }
    }
}

/// One kind of joint limit over a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LimitReport {
    /// Rows at which at least one joint was beyond the limit.
    pub steps: usize,
    /// The joint with the largest excess, if any joint was beyond.
    pub worst: Option<WorstJoint>,
}

/// Per-joint counts of one kind of limit.
#[derive(Clone, Debug)]
pub(crate) struct LimitTally {
    rows: usize,
    steps: Vec<usize>,
    excess: Vec<f64>,
}

impl LimitTally {
    fn new(n: usize) -> Self {
        LimitTally { rows: 0, steps: vec![0; n], excess: vec![0.0; n] }
    }
    /// One row: joint i is beyond the limit where `flags[i] & bit` is set, by `excess(i)`.
    fn add(&mut self, flags: &[u8], bit: u8, excess: impl Fn(usize) -> f64) {
        let mut any = false;
        for i in 0..self.steps.len() {
            if flags[i] & bit != 0 {
                any = true;
                self.steps[i] += 1;
                self.excess[i] = self.excess[i].max(excess(i));
            }
        }
        self.rows += usize::from(any);
    }
    pub(crate) fn report(&self, joints: &[JointInfo]) -> LimitReport {
        let mut worst: Option<usize> = None;
        for i in 0..self.steps.len() {
            if self.steps[i] > 0 && worst.map_or(true, |w| self.excess[i] > self.excess[w]) {
                worst = Some(i);
            }
        }
        LimitReport {
            steps: self.rows,
            worst: worst.map(|i| {
                let j = &joints[i];
                WorstJoint { arm: j.arm, index: i, name: j.name.clone(), kind: j.kind, steps: self.steps[i], excess: self.excess[i] }
            }),
        }
    }
    /// The joint flagged at the most rows (the first of equals), if any.
    pub(crate) fn most_flagged(&self, joints: &[JointInfo]) -> Option<ClippedJoint> {
        let mut best: Option<usize> = None;
        for i in 0..self.steps.len() {
            if self.steps[i] > 0 && best.map_or(true, |b| self.steps[i] > self.steps[b]) {
                best = Some(i);
            }
        }
        best.map(|i| ClippedJoint { arm: joints[i].arm, index: i, name: joints[i].name.clone(), steps: self.steps[i] })
    }
}

/// The joint whose torque was clipped at its effort limit most often.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClippedJoint {
    /// The arm: 0 or 1 in a closed chain.
    pub arm: usize,
    /// Its column in the record's joint channels.
    pub index: usize,
    /// The joint's URDF name.
    pub name: String,
    /// Rows at which its torque was clipped.
    pub steps: usize,
}

impl ClippedJoint {
    /// `arm1 joint "elbow_joint"` (see [`WorstJoint::label`]).
    pub fn label(&self, arm_names: &[&str]) -> String {
        match arm_names.get(self.arm) {
            Some(a) => format!("{a} joint \"{}\"", self.name),
            None => format!("arm {} joint \"{}\"", self.arm + 1, self.name),
        }
    }
}

/// A joint's name and limits, read once from the model.
#[derive(Clone, Debug)]
pub(crate) struct JointInfo {
    arm: usize,
    name: String,
    kind: JointKind,
    lower: f64,
    upper: f64,
    velocity: f64,
    effort: f64,
}

pub(crate) fn joint_infos<'a>(arms: impl IntoIterator<Item = &'a Model>) -> Vec<JointInfo> {
    let mut out = Vec::new();
    for (arm, model) in arms.into_iter().enumerate() {
        for j in model.joints() {
            out.push(JointInfo { arm, name: j.name.clone(), kind: j.kind, lower: j.lower, upper: j.upper, velocity: j.velocity_limit, effort: j.effort_limit });
        }
    }
    out
}

/// Position, velocity and torque limits of a set of joints, counted row by row from the
/// record's limit flags ([`super::limits`]); the excesses from the positions and velocities;
/// and how close each joint came to its finite limits (the peak |τ| and |q̇| as percentages
/// of their limits, the smallest distance to a position limit).
#[derive(Clone, Debug)]
pub(crate) struct Limits {
    pub(crate) joints: Vec<JointInfo>,
    pub(crate) position: LimitTally,
    pub(crate) velocity: LimitTally,
    pub(crate) torque: LimitTally,
    /// Per joint: peak 100 |τ| / effort limit (−∞ until a row, or without a finite limit).
    torque_pct: Vec<f64>,
    /// Per joint: peak 100 |q̇| / velocity limit.
    velocity_pct: Vec<f64>,
    /// Per joint: smallest `min(q − lower, upper − q)` (+∞ until a row, or without a finite limit).
    position_margin: Vec<f64>,
}

/// `peak = max(peak, x)`, a NaN kept once it is in (a run whose figure is not a number must
/// not look fine).
fn raise(peak: &mut f64, x: f64) {
    if !peak.is_nan() && (x.is_nan() || x > *peak) {
        *peak = x;
    }
}

/// `low = min(low, x)`, a NaN kept once it is in.
fn lower_to(low: &mut f64, x: f64) {
    if !low.is_nan() && (x.is_nan() || x < *low) {
        *low = x;
    }
}

/// A limit that bounds a figure: finite and positive.
fn bounded(limit: f64) -> bool {
    limit.is_finite() && limit > 0.0
}

impl Limits {
    pub(crate) fn new(joints: Vec<JointInfo>) -> Self {
        let n = joints.len();
        Limits {
            joints,
            position: LimitTally::new(n),
            velocity: LimitTally::new(n),
            torque: LimitTally::new(n),
            torque_pct: vec![f64::NEG_INFINITY; n],
            velocity_pct: vec![f64::NEG_INFINITY; n],
            position_margin: vec![f64::INFINITY; n],
        }
    }
    /// One row; `tau` is the applied torque where the record holds one.
    pub(crate) fn add(&mut self, q: &[f64], qd: &[f64], tau: Option<&[f64]>, flags: &[u8]) {
        let joints = &self.joints;
        self.position.add(flags, POSITION, |i| f64::max(q[i] - joints[i].upper, joints[i].lower - q[i]));
        self.velocity.add(flags, VELOCITY, |i| qd[i].abs() - joints[i].velocity);
        self.torque.add(flags, TORQUE, |_| 0.0);
        for (i, j) in joints.iter().enumerate() {
            if let Some(tau) = tau {
                if bounded(j.effort) {
                    raise(&mut self.torque_pct[i], 100.0 * tau[i].abs() / j.effort);
                }
            }
            if bounded(j.velocity) {
                raise(&mut self.velocity_pct[i], 100.0 * qd[i].abs() / j.velocity);
            }
            if j.lower.is_finite() || j.upper.is_finite() {
                lower_to(&mut self.position_margin[i], f64::min(q[i] - j.lower, j.upper - q[i]));
            }
        }
    }
    /// How close arm `arm`'s joints came to their limits.
    pub(crate) fn headroom(&self, arm: usize) -> Headroom {
        // The joint of `arm` with the largest (`max`) or smallest figure of `v`, NaN first;
        // joints whose figure stayed at its start (±∞: no finite limit, or no row) left out.
        let pick = |v: &[f64], max: bool| -> Option<JointFigure> {
            let mut best: Option<usize> = None;
            for (i, j) in self.joints.iter().enumerate() {
                if j.arm != arm || v[i].is_infinite() {
                    continue;
                }
                let better = match best {
                    None => true,
                    Some(b) => !v[b].is_nan() && (v[i].is_nan() || if max { v[i] > v[b] } else { v[i] < v[b] }),
                };
                if better {
                    best = Some(i);
                }
            }
            best.map(|i| JointFigure { index: i, name: self.joints[i].name.clone(), kind: self.joints[i].kind, value: v[i] })
        };
        Headroom { torque_pct: pick(&self.torque_pct, true), velocity_pct: pick(&self.velocity_pct, true), position_margin: pick(&self.position_margin, false) }
    }
}

/// One joint's figure against its limit (see [`Headroom`]).
#[derive(Clone, Debug, PartialEq)]
pub struct JointFigure {
    /// Its column in the record's joint channels.
    pub index: usize,
    /// The joint's URDF name.
    pub name: String,
    /// Revolute (rad) or prismatic (m).
    pub kind: JointKind,
    /// The figure: a percentage of the limit, or a distance to it (rad or m).
    pub value: f64,
}

/// How close one arm came to its joint limits over a run (also when it stayed inside them),
/// over the joints with a finite limit of each kind (`None`: the arm has no such joint, the
/// channel is not recorded, or there was no row).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Headroom {
    /// The peak |τ| (the record's applied torque: the clipped command minus the joint
    /// damping, so that it may pass 100 % a little) as a percentage of the effort limit, at the
    /// joint where that percentage was highest.
    pub torque_pct: Option<JointFigure>,
    /// The peak |q̇| as a percentage of the velocity limit, at the joint where it was highest.
    pub velocity_pct: Option<JointFigure>,
    /// The smallest distance to a position limit, `min(q − lower, upper − q)` (rad or m;
    /// negative beyond the limit), at the joint where it was smallest.
    pub position_margin: Option<JointFigure>,
}

impl Headroom {
    /// `|τ| 97.1 % of its limit at "wrist_3_joint"; |q̇| 40.2 % at "elbow_joint"; 0.1234 rad
    /// from a position limit at "shoulder_lift_joint"` (`… beyond a position limit …` for a
    /// joint that went past it; `no finite … limit` for a kind the arm
    /// lacks, `not recorded` for a torque the record does not hold).
    pub fn describe(&self, torque_recorded: bool) -> String {
        let torque = match (&self.torque_pct, torque_recorded) {
            (Some(f), _) => format!("|τ| {:.1} % of its limit at \"{}\"", f.value, f.name),
            (None, true) => "|τ| no finite effort limit".to_string(),
            (None, false) => "|τ| not recorded".to_string(),
        };
        let velocity = match &self.velocity_pct {
            Some(f) => format!("|q̇| {:.1} % at \"{}\"", f.value, f.name),
            None => "|q̇| no finite velocity limit".to_string(),
        };
        let position = match &self.position_margin {
            Some(f) if f.value < 0.0 => format!("{:.4} {} beyond a position limit at \"{}\"", -f.value, unit(f.kind, true), f.name),
            Some(f) => format!("{:.4} {} from a position limit at \"{}\"", f.value, unit(f.kind, true), f.name),
            None => "no finite position limit".to_string(),
        };
        format!("{torque}; {velocity}; {position}")
    }
}

pub(crate) fn norm3(v: &[f64]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

pub(crate) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Peak, sum of squares and last value of a non-negative series.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Series {
    pub(crate) max: f64,
    sum_sq: f64,
    pub(crate) last: f64,
}

impl Series {
    pub(crate) fn add(&mut self, x: f64) {
        // NaN propagates into the peak (a run whose error is not a number must not look fine).
        self.max = if x.is_nan() || self.max.is_nan() { f64::NAN } else { self.max.max(x) };
        self.sum_sq += x * x;
        self.last = x;
    }
    pub(crate) fn rms(&self, rows: usize) -> f64 {
        if rows == 0 {
            0.0
        } else {
            (self.sum_sq / rows as f64).sqrt()
        }
    }
}

/// Arm `i` (0 or 1) as `arm_names` names it (`arm 1` when it has no entry for it).
pub(crate) fn arm_label(arm_names: &[&str], i: usize) -> String {
    arm_names.get(i).map(|a| a.to_string()).unwrap_or_else(|| format!("arm {}", i + 1))
}

/// The unit of a position (`pos`) or velocity excess of a joint of `kind`.
pub(crate) fn unit(kind: JointKind, pos: bool) -> &'static str {
    match (kind, pos) {
        (JointKind::Revolute, true) => "rad",
        (JointKind::Revolute, false) => "rad/s",
        (JointKind::Prismatic, true) => "m",
        (JointKind::Prismatic, false) => "m/s",
    }
}

// --- reading the fields of the summaries' schemas (`crate::sim::schema`) ------------------

pub(crate) fn worst_index(r: &LimitReport) -> Option<usize> {
    r.worst.as_ref().map(|w| w.index)
}
pub(crate) fn worst_name(r: &LimitReport) -> Option<&str> {
    r.worst.as_ref().map(|w| w.name.as_str())
}
pub(crate) fn worst_steps(r: &LimitReport) -> usize {
    r.worst.as_ref().map_or(0, |w| w.steps)
}
pub(crate) fn worst_excess(r: &LimitReport) -> f64 {
    r.worst.as_ref().map_or(0.0, |w| w.excess)
}
pub(crate) fn figure_value(f: &Option<JointFigure>) -> Option<f64> {
    f.as_ref().map(|f| f.value)
}
pub(crate) fn figure_joint(f: &Option<JointFigure>) -> Option<&str> {
    f.as_ref().map(|f| f.name.as_str())
}
pub(crate) fn figure_unit(f: &Option<JointFigure>) -> Option<&'static str> {
    f.as_ref().map(|f| unit(f.kind, true))
}
