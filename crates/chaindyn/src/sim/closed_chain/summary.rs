//! The summary of a closed-chain run (the notes of [`crate::sim::summary`]).

use super::record::Record;
use crate::closed_chain::grasp_contact::Binding;
use crate::closed_chain::DualArmModel;
use crate::sim::summary::{check_len, joint_infos, norm3, ClippedJoint, Headroom, LimitReport, Limits, Series, SummaryError};
use crate::sim::schema::summary_fields_per_item;
use crate::sim::summary::{figure_joint, figure_unit, figure_value, worst_excess, worst_index, worst_name, worst_steps};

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
    /// Each grasp (one per arm, in order) against its contact model.
    pub grasps: Vec<GraspReport>,
    /// How close each arm (in order) came to its joint limits (as many as `grasps`).
    pub headroom: Vec<Headroom>,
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
    /// The grasp frame's slip distance in the tool at the last row (m; the record's
    /// `grasp_slip_distance`): 0 on the welded plant and without rows.
    pub final_slip_m: f64,
}

impl GraspReport {
    fn new(contact: &'static str) -> Self {
        GraspReport { contact, min_margin: f64::INFINITY, min_margin_time_s: None, min_margin_binding: Binding::None, slip_steps: 0, first_slip_s: None, first_slip_binding: Binding::None, final_slip_m: 0.0 }
    }
    /// One row at time `t` with the grasp's slip distance `slip` there.
    fn add(&mut self, t: f64, margin: f64, binding: u8, slip: f64) {
        self.final_slip_m = slip;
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
    arms: usize,
    internal: usize,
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
    grasps: Vec<GraspReport>,
    policy: [usize; 4],
}

impl RunTally {
    /// An empty tally for runs of `model`.
    pub fn new(model: &DualArmModel) -> Self {
        RunTally {
            dof: model.dof(),
            arms: model.arm_count(),
            internal: model.constraint_dim(),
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
            grasps: (0..model.arm_count()).map(|i| GraspReport::new(model.object().contact(i).name())).collect(),
            policy: [0; 4],
        }
    }

    /// Add every row of `record` (its channels checked against the model first).
    pub fn add(&mut self, record: &Record) -> Result<(), SummaryError> {
        let rows = record.len();
        if record.dof != self.dof {
            return Err(SummaryError::Joints { record: record.dof, model: self.dof });
        }
        let (n, k, e) = (self.dof, self.arms, self.internal);
        check_len("q", record.q.len(), rows, n)?;
        check_len("qd", record.qd.len(), rows, n)?;
        check_len("pose_error", record.pose_error.len(), rows, 6)?;
        check_len("eps", record.eps.len(), rows, e)?;
        check_len("eps_ref", record.eps_ref.len(), rows, e)?;
        check_len("closure_error", record.closure_error.len(), rows, e)?;
        check_len("saturated", record.saturated.len(), rows, 1)?;
        check_len("limits", record.limits.len(), rows, n)?;
        check_len("grasp_margin", record.grasp_margin.len(), rows, k)?;
        check_len("grasp_binding", record.grasp_binding.len(), rows, k)?;
        check_len("grasp_slip_distance", record.grasp_slip_distance.len(), rows, k)?;
        check_len("tau", record.tau.len(), rows, n)?;
        check_len("force_policy", record.force_policy.len(), rows, 1)?;
        for k in 0..rows {
            let pe = Record::row6(&record.pose_error, k);
            self.pose.add(norm3(&pe[..3]));
            self.orientation.add(norm3(&pe[3..]).to_degrees());
            let r = k * e..(k + 1) * e;
            let (eps, eps_ref) = (&record.eps[r.clone()], &record.eps_ref[r.clone()]);
            // With k > 2 arms a part's norm is that of every block's part together.
            let (mut force, mut moment) = (0.0, 0.0);
            for (b, r) in eps.chunks_exact(6).zip(eps_ref.chunks_exact(6)) {
                let d: [f64; 6] = std::array::from_fn(|i| b[i] - r[i]);
                force = block_norm(force, norm3(&d[..3]));
                moment = block_norm(moment, norm3(&d[3..]));
            }
            self.eps_force.add(force);
            self.eps_moment.add(moment);
            let ref_force = eps_ref.chunks_exact(6).fold(0.0, |a, r| block_norm(a, norm3(&r[..3])));
            self.eps_ref_force = self.eps_ref_force.max(ref_force);
            let c = &record.closure_error[r];
            let (m, rad) = c.chunks_exact(6).fold((0.0, 0.0), |(m, rad), c| (block_norm(m, norm3(&c[..3])), block_norm(rad, norm3(&c[3..]))));
            self.closure_m = self.closure_m.max(m);
            self.closure_rad = self.closure_rad.max(rad);
            self.saturated += usize::from(record.saturated[k] > 0);
            let j = k * n..(k + 1) * n;
            self.limits.add(&record.q[j.clone()], &record.qd[j.clone()], Some(&record.tau[j.clone()]), &record.limits[j]);
            self.policy[usize::from(record.force_policy[k]).min(3)] += 1;
            for (i, g) in self.grasps.iter_mut().enumerate() {
                g.add(record.t[k], record.grasp_margin[self.arms * k + i], record.grasp_binding[self.arms * k + i], record.grasp_slip_distance[self.arms * k + i]);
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
            headroom: (0..self.arms).map(|i| self.limits.headroom(i)).collect(),
            policy_steps: self.policy,
        }
    }
}

/// The norm of blocks whose norms so far is `acc` and the next block's is `next`:
/// `sqrt(acc² + next²)`, exactly `next` for the first block (`acc` = 0), so that two arms' one
/// block keeps its norm bit for bit.
fn block_norm(acc: f64, next: f64) -> f64 {
    if acc == 0.0 {
        next
    } else {
        acc.hypot(next)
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

// The summary's fields, each once: name, type, unit, doc and value (`crate::sim::schema`).
// invariant: `headroom` has as many entries as `grasps` (one per arm; `RunTally::summary`
// builds both from the model's arm count), so the arm group reads k headroom reports.
summary_fields_per_item!(RunSummary, s, s.grasps.len(), {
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
} per "grasp" g {
    contact: Str "" "arm {}'s contact model" => s.grasps[g].contact,
    min_margin: Float "1" "its smallest margin (+inf for a rigid grasp)" => s.grasps[g].min_margin,
    min_margin_time_s: OptFloat "s" "the first row with it" => s.grasps[g].min_margin_time_s,
    min_margin_binding: Str "" "what binds there" => s.grasps[g].min_margin_binding.name(),
    slip_steps: Int "rows" "rows with a negative margin" => s.grasps[g].slip_steps,
    first_slip_s: OptFloat "s" "the first such row" => s.grasps[g].first_slip_s,
    first_slip_binding: Str "" "what binds there" => s.grasps[g].first_slip_binding.name(),
    final_slip_m: Float "m" "its slip distance in the tool at the last row (frictional plant; 0 welded)" => s.grasps[g].final_slip_m,
} per "arm" a {
    peak_torque_pct: OptFloat "%" "arm {}'s peak |τ| as a percentage of its effort limit" => figure_value(&s.headroom[a].torque_pct),
    peak_torque_joint: OptStr "" "the joint where it was highest" => figure_joint(&s.headroom[a].torque_pct),
    peak_velocity_pct: OptFloat "%" "arm {}'s peak |q̇| as a percentage of its velocity limit" => figure_value(&s.headroom[a].velocity_pct),
    peak_velocity_joint: OptStr "" "the joint where it was highest" => figure_joint(&s.headroom[a].velocity_pct),
    min_position_margin: OptFloat "rad or m" "arm {}'s smallest distance to a position limit" => figure_value(&s.headroom[a].position_margin),
    min_position_margin_joint: OptStr "" "the joint where it was smallest" => figure_joint(&s.headroom[a].position_margin),
    min_position_margin_unit: OptStr "" "its unit, rad or m" => figure_unit(&s.headroom[a].position_margin),
} after {
    force_policy_solved_steps: Int "rows" "rows whose ε_d the force policy's program chose" => s.policy_steps[1],
    force_policy_fallback_steps: Int "rows" "rows where the program was infeasible" => s.policy_steps[2],
    force_policy_violated_steps: Int "rows" "rows whose solved plan the plant's wrenches missed" => s.policy_steps[3],
});
