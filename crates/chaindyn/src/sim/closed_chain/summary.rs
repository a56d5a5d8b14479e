//! The summary of a closed-chain run (the notes of [`crate::sim::summary`]).

use super::record::Record;
use crate::closed_chain::grasp_contact::Binding;
use crate::closed_chain::DualArmModel;
use crate::sim::summary::{check_len, joint_infos, norm3, ClippedJoint, Headroom, LimitReport, Limits, Series, SummaryError};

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
