//! The summary of a contact run (the notes of [`crate::sim::summary`]).

use super::record::ContactRecord;
use crate::model::Model;
use crate::sim::summary::{check_len, joint_infos, norm, Headroom, LimitReport, Limits, Series, SummaryError};
use crate::sim::schema::summary_fields;
use crate::sim::summary::{figure_joint, figure_unit, figure_value, worst_excess, worst_index, worst_name, worst_steps};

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

// The summary's fields, each once: name, type, unit, doc and value (`crate::sim::schema`).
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
