//! Run summaries: what a run did, in a few numbers with units — peaks, RMS and final values of
//! the tracking errors, the joint limits crossed (naming the worst joint), the torques clipped
//! — and how close the arms came to their limits ([`Headroom`]). The checks of a run are
//! [`super::checks`].
//!
//! A summary is computed from a record and the plant's model (for the joints' names and
//! limits): [`RunSummary::of`] for a closed-chain [`Record`], [`ContactRunSummary::of`] for a
//! [`ContactRecord`]. A caller that streams the rows out of the simulation instead of keeping
//! them (the command line's log) feeds them to a [`RunTally`] / [`ContactRunTally`] as they
//! come: the same arithmetic, row by row, so both give the same numbers.
//!
//! A closed-chain summary reports each grasp against its contact model
//! ([`GraspReport`]: the smallest margin, when and what bound there, the first row with a
//! negative margin); a rigid grasp has no margin (+∞) and never slips.
//!
//! Joints beyond a limit are those of the record's limit flags ([`super::limits`]); the
//! excess of a joint beyond its limit is computed from the recorded position or velocity.
//!
//! Every figure is over the recorded rows (a run recording every k-th step sees every k-th
//! step); "steps" below counts rows. RMS values are `sqrt(Σ x² / rows)` over the rows in order.
//! The wall-clock real-time factor is not here: it is the caller's (the command line prints
//! it).

use super::contact::ContactRecord;
use super::limits::{POSITION, TORQUE, VELOCITY};
use super::record::Record;
use crate::closed_chain::grasp_contact::Binding;
use crate::closed_chain::DualArmModel;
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

fn check_len(channel: &'static str, len: usize, rows: usize, width: usize) -> Result<(), SummaryError> {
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
struct LimitTally {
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
    fn report(&self, joints: &[JointInfo]) -> LimitReport {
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
    fn most_flagged(&self, joints: &[JointInfo]) -> Option<ClippedJoint> {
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
struct JointInfo {
    arm: usize,
    name: String,
    kind: JointKind,
    lower: f64,
    upper: f64,
    velocity: f64,
    effort: f64,
}

fn joint_infos<'a>(arms: impl IntoIterator<Item = &'a Model>) -> Vec<JointInfo> {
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
struct Limits {
    joints: Vec<JointInfo>,
    position: LimitTally,
    velocity: LimitTally,
    torque: LimitTally,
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
    fn new(joints: Vec<JointInfo>) -> Self {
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
    fn add(&mut self, q: &[f64], qd: &[f64], tau: Option<&[f64]>, flags: &[u8]) {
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
    fn headroom(&self, arm: usize) -> Headroom {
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

fn norm3(v: &[f64]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Peak, sum of squares and last value of a non-negative series.
#[derive(Clone, Copy, Debug, Default)]
struct Series {
    max: f64,
    sum_sq: f64,
    last: f64,
}

impl Series {
    fn add(&mut self, x: f64) {
        // NaN propagates into the peak (a run whose error is not a number must not look fine).
        self.max = if x.is_nan() || self.max.is_nan() { f64::NAN } else { self.max.max(x) };
        self.sum_sq += x * x;
        self.last = x;
    }
    fn rms(&self, rows: usize) -> f64 {
        if rows == 0 {
            0.0
        } else {
            (self.sum_sq / rows as f64).sqrt()
        }
    }
}

/// What a closed-chain run did. Errors are those of the record: the controller's object pose
/// error `[p_d − p; log(R_d Rᵀ)]`, the internal wrench `ε − ε_ref` (world, at the centre of
/// mass), the closure error the projection removed after each step.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Rows summarised (recorded steps).
    pub steps: usize,
    /// Time of the last row (s); 0 without rows.
    pub final_time_s: f64,
    /// Peak translational pose error |p_d − p| (m).
    pub max_pose_error_m: f64,
    /// RMS translational pose error (m).
    pub rms_pose_error_m: f64,
    /// Translational pose error at the last row (m).
    pub final_pose_error_m: f64,
    /// Peak orientation error |log(R_d Rᵀ)| (deg).
    pub max_orientation_error_deg: f64,
    /// RMS orientation error (deg).
    pub rms_orientation_error_deg: f64,
    /// Orientation error at the last row (deg).
    pub final_orientation_error_deg: f64,
    /// Peak force part of |ε − ε_ref| (N).
    pub max_eps_force_error_n: f64,
    /// RMS force part of |ε − ε_ref| (N).
    pub rms_eps_force_error_n: f64,
    /// Force part of |ε − ε_ref| at the last row (N).
    pub final_eps_force_error_n: f64,
    /// Peak moment part of |ε − ε_ref| (N·m).
    pub max_eps_moment_error_nm: f64,
    /// RMS moment part of |ε − ε_ref| (N·m).
    pub rms_eps_moment_error_nm: f64,
    /// Moment part of |ε − ε_ref| at the last row (N·m).
    pub final_eps_moment_error_nm: f64,
    /// Peak force part of the commanded internal wrench |ε_ref| (N): what the controller was
    /// asked to squeeze with.
    pub max_eps_ref_force_n: f64,
    /// Peak translational closure error (m).
    pub max_closure_error_m: f64,
    /// Peak rotational closure error (rad).
    pub max_closure_error_rad: f64,
    /// Rows at which at least one commanded torque was clipped at its effort limit.
    pub saturated_steps: usize,
    /// The joint clipped at the most rows, if any was.
    pub saturated_joint: Option<ClippedJoint>,
    /// Joint positions beyond their URDF limits.
    pub position_limit: LimitReport,
    /// Joint speeds beyond their URDF velocity limits.
    pub velocity_limit: LimitReport,
    /// Each grasp (arm 1, arm 2) against its contact model.
    pub grasps: [GraspReport; 2],
    /// How close each arm (arm 1, arm 2) came to its joint limits.
    pub headroom: [Headroom; 2],
    /// Rows per force-policy code of the record's `force_policy` channel: fixed, solved,
    /// fallback (the program was infeasible), violated (solved, but the plant's margins missed
    /// the plan) ([`crate::control::PolicyStatus`]); codes above 3 count as violated.
    pub policy_steps: [usize; 4],
}

/// One grasp over a run: its margins against its contact model (the record's
/// `grasp_margin` and `grasp_binding`; [`crate::closed_chain::grasp_contact`]).
#[derive(Clone, Debug, PartialEq)]
pub struct GraspReport {
    /// The contact model's name (`"rigid"`, `"patch"`, `"point"`, `"suction"`).
    pub contact: &'static str,
    /// The smallest margin over the rows: +∞ for a rigid grasp (no margin) or without rows.
    pub min_margin: f64,
    /// Time of the first row with that margin (s); `None` for a rigid grasp or without rows.
    pub min_margin_time_s: Option<f64>,
    /// What binds at that row ([`Binding::None`] for a rigid grasp).
    pub min_margin_binding: Binding,
    /// Rows with a negative margin (the wrench outside what the grasp can hold).
    pub slip_steps: usize,
    /// Time of the first row with a negative margin (s), if any.
    pub first_slip_s: Option<f64>,
    /// What binds at that row ([`Binding::None`] if there is none).
    pub first_slip_binding: Binding,
}

impl GraspReport {
    fn new(contact: &'static str) -> Self {
        GraspReport { contact, min_margin: f64::INFINITY, min_margin_time_s: None, min_margin_binding: Binding::None, slip_steps: 0, first_slip_s: None, first_slip_binding: Binding::None }
    }
    /// One row at time `t`.
    fn add(&mut self, t: f64, margin: f64, binding: u8) {
        let binding = Binding::ALL.get(usize::from(binding)).copied().unwrap_or(Binding::None);
        // A NaN margin (never recorded by the simulator) counts as the worst.
        let margin = if margin.is_nan() { -1.0 } else { margin };
        if margin < self.min_margin {
            self.min_margin = margin;
            self.min_margin_time_s = Some(t);
            self.min_margin_binding = binding;
        }
        if margin < 0.0 {
            self.slip_steps += 1;
            if self.first_slip_s.is_none() {
                self.first_slip_s = Some(t);
                self.first_slip_binding = binding;
            }
        }
    }
    /// `rigid, no margin`, or `min margin 0.412 at t = 1.2340 s (slip)` and, if the grasp was
    /// lost, `; lost at 120 steps, first at t = 0.5120 s (slip)`.
    pub fn describe(&self) -> String {
        if self.contact == "rigid" {
            return "rigid, no margin".to_string();
        }
        let Some(t) = self.min_margin_time_s else { return format!("{}, no row", self.contact) };
        let mut out = format!("{}: min margin {:.4} at t = {t:.4} s ({})", self.contact, self.min_margin, self.min_margin_binding.name());
        match self.first_slip_s {
            Some(t) => out.push_str(&format!("; lost at {} steps, first at t = {t:.4} s ({})", self.slip_steps, self.first_slip_binding.name())),
            None => out.push_str("; never lost"),
        }
        out
    }
}

/// A [`RunSummary`] built row by row (for rows streamed out of a simulation).
#[derive(Clone, Debug)]
pub struct RunTally {
    dof: usize,
    rows: usize,
    t: f64,
    pose: Series,
    orientation: Series,
    eps_force: Series,
    eps_moment: Series,
    eps_ref_force: f64,
    closure_m: f64,
    closure_rad: f64,
    saturated: usize,
    limits: Limits,
    grasps: [GraspReport; 2],
    policy: [usize; 4],
}

impl RunTally {
    /// An empty tally for runs of `model`.
    pub fn new(model: &DualArmModel) -> Self {
        RunTally {
            dof: model.dof(),
            rows: 0,
            t: 0.0,
            pose: Series::default(),
            orientation: Series::default(),
            eps_force: Series::default(),
            eps_moment: Series::default(),
            eps_ref_force: 0.0,
            closure_m: 0.0,
            closure_rad: 0.0,
            saturated: 0,
            limits: Limits::new(joint_infos(model.arms())),
            grasps: [GraspReport::new(model.object().contact(0).name()), GraspReport::new(model.object().contact(1).name())],
            policy: [0; 4],
        }
    }

    /// Add every row of `record` (its channels checked against the model first).
    pub fn add(&mut self, record: &Record) -> Result<(), SummaryError> {
        let rows = record.len();
        if record.dof != self.dof {
            return Err(SummaryError::Joints { record: record.dof, model: self.dof });
        }
        let n = self.dof;
        check_len("q", record.q.len(), rows, n)?;
        check_len("qd", record.qd.len(), rows, n)?;
        check_len("pose_error", record.pose_error.len(), rows, 6)?;
        check_len("eps", record.eps.len(), rows, 6)?;
        check_len("eps_ref", record.eps_ref.len(), rows, 6)?;
        check_len("closure_error", record.closure_error.len(), rows, 6)?;
        check_len("saturated", record.saturated.len(), rows, 1)?;
        check_len("limits", record.limits.len(), rows, n)?;
        check_len("grasp_margin", record.grasp_margin.len(), rows, 2)?;
        check_len("grasp_binding", record.grasp_binding.len(), rows, 2)?;
        check_len("tau", record.tau.len(), rows, n)?;
        check_len("force_policy", record.force_policy.len(), rows, 1)?;
        for k in 0..rows {
            let e = Record::row6(&record.pose_error, k);
            self.pose.add(norm3(&e[..3]));
            self.orientation.add(norm3(&e[3..]).to_degrees());
            let (eps, eps_ref) = (Record::row6(&record.eps, k), Record::row6(&record.eps_ref, k));
            let d: [f64; 6] = std::array::from_fn(|i| eps[i] - eps_ref[i]);
            self.eps_force.add(norm3(&d[..3]));
            self.eps_moment.add(norm3(&d[3..]));
            self.eps_ref_force = self.eps_ref_force.max(norm3(&eps_ref[..3]));
            let c = Record::row6(&record.closure_error, k);
            self.closure_m = self.closure_m.max(norm3(&c[..3]));
            self.closure_rad = self.closure_rad.max(norm3(&c[3..]));
            self.saturated += usize::from(record.saturated[k] > 0);
            let j = k * n..(k + 1) * n;
            self.limits.add(&record.q[j.clone()], &record.qd[j.clone()], Some(&record.tau[j.clone()]), &record.limits[j]);
            self.policy[usize::from(record.force_policy[k]).min(3)] += 1;
            for (i, g) in self.grasps.iter_mut().enumerate() {
                g.add(record.t[k], record.grasp_margin[2 * k + i], record.grasp_binding[2 * k + i]);
            }
            self.t = record.t[k];
            self.rows += 1;
        }
        Ok(())
    }

    /// The summary of the rows added so far.
    pub fn summary(&self) -> RunSummary {
        let r = self.rows;
        RunSummary {
            steps: r,
            final_time_s: self.t,
            max_pose_error_m: self.pose.max,
            rms_pose_error_m: self.pose.rms(r),
            final_pose_error_m: self.pose.last,
            max_orientation_error_deg: self.orientation.max,
            rms_orientation_error_deg: self.orientation.rms(r),
            final_orientation_error_deg: self.orientation.last,
            max_eps_force_error_n: self.eps_force.max,
            rms_eps_force_error_n: self.eps_force.rms(r),
            final_eps_force_error_n: self.eps_force.last,
            max_eps_moment_error_nm: self.eps_moment.max,
            rms_eps_moment_error_nm: self.eps_moment.rms(r),
            final_eps_moment_error_nm: self.eps_moment.last,
            max_eps_ref_force_n: self.eps_ref_force,
            max_closure_error_m: self.closure_m,
            max_closure_error_rad: self.closure_rad,
            saturated_steps: self.saturated,
            saturated_joint: self.limits.torque.most_flagged(&self.limits.joints),
            position_limit: self.limits.position.report(&self.limits.joints),
            velocity_limit: self.limits.velocity.report(&self.limits.joints),
            grasps: self.grasps.clone(),
            headroom: [self.limits.headroom(0), self.limits.headroom(1)],
            policy_steps: self.policy,
        }
    }
}

impl RunSummary {
    /// The summary of `record`, a run of `model`.
    pub fn of(record: &Record, model: &DualArmModel) -> Result<Self, SummaryError> {
        let mut tally = RunTally::new(model);
        tally.add(record)?;
        Ok(tally.summary())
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

/// What a contact run did. The motion error is the pose error within the contact's freedoms
/// `S₁ᵀ e` (6 − d coordinates: m along translational freedoms, rad about rotational ones), the
/// force error `f₂ᶜ − f₂_d` (d coordinates: N, or N·m for moment coordinates); both enter as
/// Euclidean norms over their coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactRunSummary {
    /// Rows summarised (row 0 is the initial state).
    pub steps: usize,
    /// Time of the last row (s); 0 without rows.
    pub final_time_s: f64,
    /// Peak |S₁ᵀ e| (m, rad).
    pub max_motion_error: f64,
    /// RMS |S₁ᵀ e| (m, rad).
    pub rms_motion_error: f64,
    /// |S₁ᵀ e| at the last row (m, rad).
    pub final_motion_error: f64,
    /// Peak |f₂ᶜ − f₂_d| (N, N·m).
    pub max_force_error: f64,
    /// RMS |f₂ᶜ − f₂_d| (N, N·m).
    pub rms_force_error: f64,
    /// |f₂ᶜ − f₂_d| at the last row (N, N·m).
    pub final_force_error: f64,
    /// Peak commanded |f₂_d| (N, N·m).
    pub max_force_ref: f64,
    /// Peak constraint error before projection (m, rad).
    pub max_drift: f64,
    /// Rows at which the unilateral contact failed (the robot pulls, or a face tips).
    pub separated_steps: usize,
    /// Rows at which a face tipped over.
    pub tipped_steps: usize,
    /// Time of the first separated row (s), if any.
    pub first_separation_s: Option<f64>,
    /// Robot joint positions beyond their URDF limits.
    pub position_limit: LimitReport,
    /// Robot joint speeds beyond their URDF velocity limits.
    pub velocity_limit: LimitReport,
    /// How close the robot came to its joint limits (the record holds no torque, so
    /// `torque_pct` is `None`).
    pub headroom: Headroom,
}

/// A [`ContactRunSummary`] built row by row.
#[derive(Clone, Debug)]
pub struct ContactRunTally {
    n: usize,
    rows: usize,
    t: f64,
    motion: Series,
    force: Series,
    force_ref: f64,
    drift: f64,
    separated: usize,
    tipped: usize,
    first_separation: Option<f64>,
    limits: Limits,
}

impl ContactRunTally {
    /// An empty tally for runs of the robot `robot`.
    pub fn new(robot: &Model) -> Self {
        ContactRunTally {
            n: robot.dof(),
            rows: 0,
            t: 0.0,
            motion: Series::default(),
            force: Series::default(),
            force_ref: 0.0,
            drift: 0.0,
            separated: 0,
            tipped: 0,
            first_separation: None,
            limits: Limits::new(joint_infos([robot])),
        }
    }

    /// Add every row of `record` (its channels checked against the robot first).
    pub fn add(&mut self, record: &ContactRecord) -> Result<(), SummaryError> {
        let rows = record.len();
        if record.n != self.n {
            return Err(SummaryError::Joints { record: record.n, model: self.n });
        }
        let (n, d) = (self.n, record.d.min(6));
        check_len("q", record.q.len(), rows, n)?;
        check_len("qd", record.qd.len(), rows, n)?;
        check_len("limits", record.limits.len(), rows, n)?;
        for (channel, len) in [("motion_error", record.motion_error.len()), ("force_error", record.force_error.len()), ("f2c", record.f2c.len()), ("drift", record.drift.len()), ("separated", record.separated.len()), ("tipped", record.tipped.len())] {
            check_len(channel, len, rows, 1)?;
        }
        for k in 0..rows {
            self.motion.add(norm(&record.motion_error[k].as_slice()[..6 - d]));
            let fe = &record.force_error[k].as_slice()[..d];
            self.force.add(norm(fe));
            let f2c = &record.f2c[k].as_slice()[..d];
            let f_ref: [f64; 6] = std::array::from_fn(|i| if i < d { f2c[i] - fe[i] } else { 0.0 });
            self.force_ref = self.force_ref.max(norm(&f_ref));
            self.drift = if record.drift[k].is_nan() { f64::NAN } else { self.drift.max(record.drift[k]) };
            if record.separated[k] {
                self.separated += 1;
                self.first_separation.get_or_insert(record.t[k]);
            }
            self.tipped += usize::from(record.tipped[k]);
            let j = k * n..(k + 1) * n;
            self.limits.add(&record.q[j.clone()], &record.qd[j.clone()], None, &record.limits[j]);
            self.t = record.t[k];
            self.rows += 1;
        }
        Ok(())
    }

    /// The summary of the rows added so far.
    pub fn summary(&self) -> ContactRunSummary {
        let r = self.rows;
        ContactRunSummary {
            steps: r,
            final_time_s: self.t,
            max_motion_error: self.motion.max,
            rms_motion_error: self.motion.rms(r),
            final_motion_error: self.motion.last,
            max_force_error: self.force.max,
            rms_force_error: self.force.rms(r),
            final_force_error: self.force.last,
            max_force_ref: self.force_ref,
            max_drift: self.drift,
            separated_steps: self.separated,
            tipped_steps: self.tipped,
            first_separation_s: self.first_separation,
            position_limit: self.limits.position.report(&self.limits.joints),
            velocity_limit: self.limits.velocity.report(&self.limits.joints),
            headroom: self.limits.headroom(0),
        }
    }
}

impl ContactRunSummary {
    /// The summary of `record`, a run of the robot `robot`.
    pub fn of(record: &ContactRecord, robot: &Model) -> Result<Self, SummaryError> {
        let mut tally = ContactRunTally::new(robot);
        tally.add(record)?;
        Ok(tally.summary())
    }
}

// --- the schema of the summaries ------------------------------------------------------------

/// The type of a summary field's value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldType {
    /// A count.
    Int,
    /// A figure.
    Float,
    /// A name.
    Str,
    /// A count, or none (e.g. the column of a joint when no joint was beyond).
    OptInt,
    /// A figure, or none.
    OptFloat,
    /// A name, or none.
    OptStr,
}

/// A summary field's value ([`RunSummary::values`], [`ContactRunSummary::values`]).
#[derive(Clone, Debug, PartialEq)]
pub enum FieldValue<'a> {
    /// A count.
    Int(usize),
    /// A figure.
    Float(f64),
    /// A name.
    Str(&'a str),
    /// A count, or none.
    OptInt(Option<usize>),
    /// A figure, or none.
    OptFloat(Option<f64>),
    /// A name, or none.
    OptStr(Option<&'a str>),
}

/// The description of one field of a summary, flattened to one value (the keys of the
/// bindings' summary dicts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FieldInfo {
    /// The flat name (`grasp1_min_margin`: the first grasp's `min_margin`).
    pub name: &'static str,
    /// The type of its value.
    pub dtype: FieldType,
    /// The unit (`"rows"` for a count of rows, `""` for a name, `"rad or m"` where it depends
    /// on the joint).
    pub unit: &'static str,
    /// One line of documentation.
    pub doc: &'static str,
}

/// The flat fields of a summary type, each written once: name, type, unit, doc and how the
/// value is read from the summary `$s`. Makes `FIELDS` and `values()`.
macro_rules! summary_fields {
    ($ty:ident, $s:ident, { $($name:ident: $kind:ident $unit:literal $doc:literal => $val:expr,)* }) => {
        impl $ty {
            /// Every field of the summary flattened to one value each, in the order of the
            /// bindings' dicts: name, type, unit, one line of doc.
            pub const FIELDS: &'static [FieldInfo] = &[$(FieldInfo { name: stringify!($name), dtype: FieldType::$kind, unit: $unit, doc: $doc }),*];
            /// The value of each field of [`Self::FIELDS`], in its order.
            pub fn values(&self) -> [FieldValue<'_>; $ty::FIELDS.len()] {
                let $s = self;
                [$(FieldValue::$kind($val)),*]
            }
        }
    };
}

fn worst_index(r: &LimitReport) -> Option<usize> {
    r.worst.as_ref().map(|w| w.index)
}
fn worst_name(r: &LimitReport) -> Option<&str> {
    r.worst.as_ref().map(|w| w.name.as_str())
}
fn worst_steps(r: &LimitReport) -> usize {
    r.worst.as_ref().map_or(0, |w| w.steps)
}
fn worst_excess(r: &LimitReport) -> f64 {
    r.worst.as_ref().map_or(0.0, |w| w.excess)
}
fn figure_value(f: &Option<JointFigure>) -> Option<f64> {
    f.as_ref().map(|f| f.value)
}
fn figure_joint(f: &Option<JointFigure>) -> Option<&str> {
    f.as_ref().map(|f| f.name.as_str())
}
fn figure_unit(f: &Option<JointFigure>) -> Option<&'static str> {
    f.as_ref().map(|f| unit(f.kind, true))
}

summary_fields!(RunSummary, s, {
    steps: Int "rows" "K, the rows summarised" => s.steps,
    final_time_s: Float "s" "the last row's time" => s.final_time_s,
    max_pose_error_m: Float "m" "peak |p_d − p|" => s.max_pose_error_m,
    rms_pose_error_m: Float "m" "RMS |p_d − p|" => s.rms_pose_error_m,
    final_pose_error_m: Float "m" "|p_d − p| at the last row" => s.final_pose_error_m,
    max_orientation_error_deg: Float "deg" "peak |log(R_d Rᵀ)|" => s.max_orientation_error_deg,
    rms_orientation_error_deg: Float "deg" "RMS |log(R_d Rᵀ)|" => s.rms_orientation_error_deg,
    final_orientation_error_deg: Float "deg" "|log(R_d Rᵀ)| at the last row" => s.final_orientation_error_deg,
    max_eps_force_error_n: Float "N" "peak force part of |ε − ε_ref|" => s.max_eps_force_error_n,
    rms_eps_force_error_n: Float "N" "RMS force part of |ε − ε_ref|" => s.rms_eps_force_error_n,
    final_eps_force_error_n: Float "N" "force part of |ε − ε_ref| at the last row" => s.final_eps_force_error_n,
    max_eps_moment_error_nm: Float "N·m" "peak moment part of |ε − ε_ref|" => s.max_eps_moment_error_nm,
    rms_eps_moment_error_nm: Float "N·m" "RMS moment part of |ε − ε_ref|" => s.rms_eps_moment_error_nm,
    final_eps_moment_error_nm: Float "N·m" "moment part of |ε − ε_ref| at the last row" => s.final_eps_moment_error_nm,
    max_eps_ref_force_n: Float "N" "peak commanded squeeze, force part of |ε_ref|" => s.max_eps_ref_force_n,
    max_closure_error_m: Float "m" "peak translational closure error" => s.max_closure_error_m,
    max_closure_error_rad: Float "rad" "peak rotational closure error" => s.max_closure_error_rad,
    saturated_steps: Int "rows" "rows with a torque clipped at its effort limit" => s.saturated_steps,
    saturated_joint: OptInt "" "the column of the joint clipped at the most rows" => s.saturated_joint.as_ref().map(|c| c.index),
    saturated_joint_name: OptStr "" "its name" => s.saturated_joint.as_ref().map(|c| c.name.as_str()),
    saturated_joint_steps: Int "rows" "its rows clipped" => s.saturated_joint.as_ref().map_or(0, |c| c.steps),
    position_limit_steps: Int "rows" "rows with a joint beyond its position limit" => s.position_limit.steps,
    position_limit_joint: OptInt "" "the column of the joint furthest beyond it" => worst_index(&s.position_limit),
    position_limit_joint_name: OptStr "" "its name" => worst_name(&s.position_limit),
    position_limit_joint_steps: Int "rows" "its rows beyond" => worst_steps(&s.position_limit),
    position_limit_excess: Float "rad or m" "its largest excess (0 when no joint was beyond)" => worst_excess(&s.position_limit),
    velocity_limit_steps: Int "rows" "rows with a joint beyond its velocity limit" => s.velocity_limit.steps,
    velocity_limit_joint: OptInt "" "the column of the joint furthest beyond it" => worst_index(&s.velocity_limit),
    velocity_limit_joint_name: OptStr "" "its name" => worst_name(&s.velocity_limit),
    velocity_limit_joint_steps: Int "rows" "its rows beyond" => worst_steps(&s.velocity_limit),
    velocity_limit_excess: Float "rad/s or m/s" "its largest excess (0 when no joint was beyond)" => worst_excess(&s.velocity_limit),
    grasp1_contact: Str "" "arm 1's contact model" => s.grasps[0].contact,
    grasp1_min_margin: Float "1" "its smallest margin (+inf for a rigid grasp)" => s.grasps[0].min_margin,
    grasp1_min_margin_time_s: OptFloat "s" "the first row with it" => s.grasps[0].min_margin_time_s,
    grasp1_min_margin_binding: Str "" "what binds there" => s.grasps[0].min_margin_binding.name(),
    grasp1_slip_steps: Int "rows" "rows with a negative margin" => s.grasps[0].slip_steps,
    grasp1_first_slip_s: OptFloat "s" "the first such row" => s.grasps[0].first_slip_s,
    grasp1_first_slip_binding: Str "" "what binds there" => s.grasps[0].first_slip_binding.name(),
    grasp2_contact: Str "" "arm 2's contact model" => s.grasps[1].contact,
    grasp2_min_margin: Float "1" "its smallest margin (+inf for a rigid grasp)" => s.grasps[1].min_margin,
    grasp2_min_margin_time_s: OptFloat "s" "the first row with it" => s.grasps[1].min_margin_time_s,
    grasp2_min_margin_binding: Str "" "what binds there" => s.grasps[1].min_margin_binding.name(),
    grasp2_slip_steps: Int "rows" "rows with a negative margin" => s.grasps[1].slip_steps,
    grasp2_first_slip_s: OptFloat "s" "the first such row" => s.grasps[1].first_slip_s,
    grasp2_first_slip_binding: Str "" "what binds there" => s.grasps[1].first_slip_binding.name(),
    arm1_peak_torque_pct: OptFloat "%" "arm 1's peak |τ| as a percentage of its effort limit" => figure_value(&s.headroom[0].torque_pct),
    arm1_peak_torque_joint: OptStr "" "the joint where it was highest" => figure_joint(&s.headroom[0].torque_pct),
    arm1_peak_velocity_pct: OptFloat "%" "arm 1's peak |q̇| as a percentage of its velocity limit" => figure_value(&s.headroom[0].velocity_pct),
    arm1_peak_velocity_joint: OptStr "" "the joint where it was highest" => figure_joint(&s.headroom[0].velocity_pct),
    arm1_min_position_margin: OptFloat "rad or m" "arm 1's smallest distance to a position limit" => figure_value(&s.headroom[0].position_margin),
    arm1_min_position_margin_joint: OptStr "" "the joint where it was smallest" => figure_joint(&s.headroom[0].position_margin),
    arm1_min_position_margin_unit: OptStr "" "its unit, rad or m" => figure_unit(&s.headroom[0].position_margin),
    arm2_peak_torque_pct: OptFloat "%" "arm 2's peak |τ| as a percentage of its effort limit" => figure_value(&s.headroom[1].torque_pct),
    arm2_peak_torque_joint: OptStr "" "the joint where it was highest" => figure_joint(&s.headroom[1].torque_pct),
    arm2_peak_velocity_pct: OptFloat "%" "arm 2's peak |q̇| as a percentage of its velocity limit" => figure_value(&s.headroom[1].velocity_pct),
    arm2_peak_velocity_joint: OptStr "" "the joint where it was highest" => figure_joint(&s.headroom[1].velocity_pct),
    arm2_min_position_margin: OptFloat "rad or m" "arm 2's smallest distance to a position limit" => figure_value(&s.headroom[1].position_margin),
    arm2_min_position_margin_joint: OptStr "" "the joint where it was smallest" => figure_joint(&s.headroom[1].position_margin),
    arm2_min_position_margin_unit: OptStr "" "its unit, rad or m" => figure_unit(&s.headroom[1].position_margin),
    force_policy_solved_steps: Int "rows" "rows whose ε_d the force policy's program chose" => s.policy_steps[1],
    force_policy_fallback_steps: Int "rows" "rows where the program was infeasible" => s.policy_steps[2],
    force_policy_violated_steps: Int "rows" "rows whose solved plan the plant's wrenches missed" => s.policy_steps[3],
});

summary_fields!(ContactRunSummary, s, {
    steps: Int "rows" "K, the rows summarised" => s.steps,
    final_time_s: Float "s" "the last row's time" => s.final_time_s,
    max_motion_error: Float "m, rad" "peak |S₁ᵀ e|" => s.max_motion_error,
    rms_motion_error: Float "m, rad" "RMS |S₁ᵀ e|" => s.rms_motion_error,
    final_motion_error: Float "m, rad" "|S₁ᵀ e| at the last row" => s.final_motion_error,
    max_force_error: Float "N, N·m" "peak |f₂ᶜ − f₂_d|" => s.max_force_error,
    rms_force_error: Float "N, N·m" "RMS |f₂ᶜ − f₂_d|" => s.rms_force_error,
    final_force_error: Float "N, N·m" "|f₂ᶜ − f₂_d| at the last row" => s.final_force_error,
    max_force_ref: Float "N, N·m" "peak commanded |f₂_d|" => s.max_force_ref,
    max_drift: Float "m, rad" "peak constraint error before projection" => s.max_drift,
    separated_steps: Int "rows" "rows at which the unilateral contact failed" => s.separated_steps,
    tipped_steps: Int "rows" "rows at which a face tipped over" => s.tipped_steps,
    first_separation_s: OptFloat "s" "the first separated row" => s.first_separation_s,
    position_limit_steps: Int "rows" "rows with a joint beyond its position limit" => s.position_limit.steps,
    position_limit_joint: OptInt "" "the column of the joint furthest beyond it" => worst_index(&s.position_limit),
    position_limit_joint_name: OptStr "" "its name" => worst_name(&s.position_limit),
    position_limit_joint_steps: Int "rows" "its rows beyond" => worst_steps(&s.position_limit),
    position_limit_excess: Float "rad or m" "its largest excess (0 when no joint was beyond)" => worst_excess(&s.position_limit),
    velocity_limit_steps: Int "rows" "rows with a joint beyond its velocity limit" => s.velocity_limit.steps,
    velocity_limit_joint: OptInt "" "the column of the joint furthest beyond it" => worst_index(&s.velocity_limit),
    velocity_limit_joint_name: OptStr "" "its name" => worst_name(&s.velocity_limit),
    velocity_limit_joint_steps: Int "rows" "its rows beyond" => worst_steps(&s.velocity_limit),
    velocity_limit_excess: Float "rad/s or m/s" "its largest excess (0 when no joint was beyond)" => worst_excess(&s.velocity_limit),
    robot_peak_velocity_pct: OptFloat "%" "the robot's peak |q̇| as a percentage of its velocity limit" => figure_value(&s.headroom.velocity_pct),
    robot_peak_velocity_joint: OptStr "" "the joint where it was highest" => figure_joint(&s.headroom.velocity_pct),
    robot_min_position_margin: OptFloat "rad or m" "the robot's smallest distance to a position limit" => figure_value(&s.headroom.position_margin),
    robot_min_position_margin_joint: OptStr "" "the joint where it was smallest" => figure_joint(&s.headroom.position_margin),
    robot_min_position_margin_unit: OptStr "" "its unit, rad or m" => figure_unit(&s.headroom.position_margin),
});
