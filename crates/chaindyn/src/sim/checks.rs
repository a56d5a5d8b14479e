//! The checks of a run: every condition worth a warning is a check with a key and a default
//! bound, and a run passes when every check that is on passes.
//!
//! [`RunSummary::check`] (closed chain) and [`ContactRunSummary::check`] (contact) evaluate the
//! checks of a [`Checks`] / [`ContactChecks`] on a summary into a [`CheckReport`]: one
//! [`CheckResult`] per check that is on (a check switched off is not evaluated and not
//! counted), each with its key, whether it passed, and — when it failed — the warning lines
//! that say why (without a `warning: ` prefix). Checks known before the run (the scenario's
//! load warnings, …) enter as results made with [`CheckResult::before_run`], passed to the
//! evaluation so that the report holds them first: a new pre-run check is one more result
//! there.
//!
//! The closed chain's checks, in the report's order after the pre-run ones: `limits`,
//! `saturation`, `max_pose_error`, `max_orientation_error`, `max_eps_error`,
//! `max_eps_moment_error`, `max_closure_error`, `max_closure_rotation`, `min_grasp_margin`,
//! `policy_fallback`, `policy_violated`; the contact runs': `limits`, `separation`,
//! `max_motion_error`, `max_force_error`, `max_drift`. Their defaults are those of
//! [`Checks::default`] and [`ContactChecks::default`].

use super::summary::{arm_label, unit, LimitReport, WARN_FORCE_ERROR_N, WARN_ORIENTATION_ERROR_DEG, WARN_POSE_ERROR_M, WARN_WRENCH_RELATIVE};
use super::{ContactRunSummary, RunSummary};
use crate::control::internal_force::MARGIN_TOLERANCE;

/// A bound on a peak force error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ForceBound {
    /// Not checked.
    Off,
    /// The default rule: [`WARN_FORCE_ERROR_N`] + [`WARN_WRENCH_RELATIVE`] × the peak
    /// commanded force.
    Relative,
    /// At most this many newtons.
    Max(f64),
}

impl ForceBound {
    /// The bound for a peak commanded force `asked` (N), `None` when off.
    pub fn bound(self, asked: f64) -> Option<f64> {
        match self {
            ForceBound::Off => None,
            ForceBound::Relative => Some(WARN_FORCE_ERROR_N + WARN_WRENCH_RELATIVE * asked),
            ForceBound::Max(x) => Some(x),
        }
    }
}

/// The checks of a closed-chain run. `None` / [`ForceBound::Off`] switches a bound off; for
/// the flags, see each field.
#[derive(Clone, Debug, PartialEq)]
pub struct Checks {
    /// Largest peak translational pose error (m); default [`WARN_POSE_ERROR_M`].
    pub max_pose_error: Option<f64>,
    /// Largest peak orientation error (deg); default [`WARN_ORIENTATION_ERROR_DEG`].
    pub max_orientation_error: Option<f64>,
    /// Largest peak force part of |ε − ε_ref| (N); default [`ForceBound::Relative`].
    pub max_eps_error: ForceBound,
    /// Largest peak moment part of |ε − ε_ref| (N·m); default off.
    pub max_eps_moment_error: Option<f64>,
    /// Largest peak translational closure error (m); default off.
    pub max_closure_error: Option<f64>,
    /// Largest peak rotational closure error (rad); default off.
    pub max_closure_rotation: Option<f64>,
    /// `true` (default): no joint beyond a position or velocity limit at any row.
    pub limits: bool,
    /// `true` allows torques clipped at their effort limits; `false` (default) fails a run
    /// with any clipped torque.
    pub saturation: bool,
    /// Smallest grasp margin allowed at any row (rigid grasps have none and pass); default
    /// 0: a grasp that could not hold its wrench at some row fails.
    pub min_grasp_margin: Option<f64>,
    /// `true` allows rows at which the force policy's program was infeasible (default false).
    pub policy_fallback: bool,
    /// `true` allows rows at which the plant's margins missed the force policy's solved plan
    /// (default false).
    pub policy_violated: bool,
    /// `true` allows the scenario's load warnings (a `dt` too coarse for the gains, …;
    /// default false).
    pub scenario_warnings: bool,
    /// `true` (default): the pose reference stays within every arm's reach, as the
    /// pre-flight check before the run finds it (the caller's; a check made before the run).
    pub reach: bool,
}

impl Default for Checks {
    fn default() -> Self {
        Checks {
            max_pose_error: Some(WARN_POSE_ERROR_M),
            max_orientation_error: Some(WARN_ORIENTATION_ERROR_DEG),
            max_eps_error: ForceBound::Relative,
            max_eps_moment_error: None,
            max_closure_error: None,
            max_closure_rotation: None,
            limits: true,
            saturation: false,
            min_grasp_margin: Some(0.0),
            policy_fallback: false,
            policy_violated: false,
            scenario_warnings: false,
            reach: true,
        }
    }
}

impl Checks {
    /// Every check off.
    pub fn none() -> Self {
        Checks {
            max_pose_error: None,
            max_orientation_error: None,
            max_eps_error: ForceBound::Off,
            max_eps_moment_error: None,
            max_closure_error: None,
            max_closure_rotation: None,
            limits: false,
            saturation: true,
            min_grasp_margin: None,
            policy_fallback: true,
            policy_violated: true,
            scenario_warnings: true,
            reach: false,
        }
    }
}

/// The checks of a contact run (see [`Checks`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactChecks {
    /// Largest peak |S₁ᵀ e| (m, rad); default off.
    pub max_motion_error: Option<f64>,
    /// Largest peak |f₂ᶜ − f₂_d| (N, N·m); default [`ForceBound::Relative`].
    pub max_force_error: ForceBound,
    /// Largest peak constraint drift before projection (m, rad); default off.
    pub max_drift: Option<f64>,
    /// `true` (default): no robot joint beyond a position or velocity limit.
    pub limits: bool,
    /// `true` allows the contact to separate or tip (a run that goes on bilaterally);
    /// `false` (default) fails a run with any separated or tipped row.
    pub separation: bool,
    /// `true` allows the scenario's load warnings (default false).
    pub scenario_warnings: bool,
}

impl Default for ContactChecks {
    fn default() -> Self {
        ContactChecks { max_motion_error: None, max_force_error: ForceBound::Relative, max_drift: None, limits: true, separation: false, scenario_warnings: false }
    }
}

impl ContactChecks {
    /// Every check off.
    pub fn none() -> Self {
        ContactChecks { max_motion_error: None, max_force_error: ForceBound::Off, max_drift: None, limits: false, separation: true, scenario_warnings: true }
    }
}

/// One evaluated check.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CheckResult {
    /// The check's key, as in a scenario's `[checks]` table.
    pub key: &'static str,
    /// Whether the run passed it.
    pub passed: bool,
    /// Why it failed: one warning line or more (empty when it passed).
    pub messages: Vec<String>,
}

impl CheckResult {
    /// A check whose failure is `messages` (none: passed).
    pub fn new(key: &'static str, messages: Vec<String>) -> Self {
        CheckResult { key, passed: messages.is_empty(), messages }
    }

    /// A check evaluated before the run: `None` when `allowed` (the check is off), else the
    /// check failed by `messages` (none: passed). For the CLI's `scenario_warnings` and any
    /// other check a scenario can fail before it runs.
    pub fn before_run(key: &'static str, allowed: bool, messages: Vec<String>) -> Option<Self> {
        (!allowed).then(|| CheckResult::new(key, messages))
    }
}

/// The checks of a run, evaluated.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CheckReport {
    /// Every check evaluated, pre-run ones first.
    pub results: Vec<CheckResult>,
}

impl CheckReport {
    /// Checks evaluated.
    pub fn evaluated(&self) -> usize {
        self.results.len()
    }

    /// The failed checks, in order.
    pub fn failed(&self) -> impl Iterator<Item = &CheckResult> {
        self.results.iter().filter(|r| !r.passed)
    }

    /// The failed checks' keys, in order.
    pub fn failed_keys(&self) -> Vec<&'static str> {
        self.failed().map(|r| r.key).collect()
    }

    /// Whether every check passed.
    pub fn passed(&self) -> bool {
        self.results.iter().all(|r| r.passed)
    }

    /// `all 9 passed`, `2 of 9 failed (saturation, max_pose_error)`, or `none evaluated`.
    pub fn describe(&self) -> String {
        let n = self.evaluated();
        let failed = self.failed_keys();
        if n == 0 {
            "none evaluated".to_string()
        } else if failed.is_empty() {
            format!("all {n} passed")
        } else {
            format!("{} of {n} failed ({})", failed.len(), failed.join(", "))
        }
    }

    /// The summary's closing line: `checks: all 9 passed` (see [`CheckReport::describe`]).
    pub fn line(&self) -> String {
        format!("checks: {}", self.describe())
    }
}

/// Results of the checks, pushed in order.
struct Eval {
    results: Vec<CheckResult>,
}

impl Eval {
    fn new(before: Vec<CheckResult>) -> Self {
        Eval { results: before }
    }
    /// A check that is on when `on`: failed by the lines `fail` gives (none: passed).
    fn check(&mut self, key: &'static str, on: bool, fail: impl FnOnce() -> Vec<String>) {
        if on {
            self.results.push(CheckResult::new(key, fail()));
        }
    }
    /// A bound `max` (if on) on a peak `value`, failed (with `line(max)`) above it or when the
    /// peak is not a number.
    fn bound(&mut self, key: &'static str, value: f64, max: Option<f64>, line: impl FnOnce(f64) -> String) {
        if let Some(max) = max {
            self.results.push(CheckResult::new(key, if value <= max { Vec::new() } else { vec![line(max)] }));
        }
    }
    fn report(self) -> CheckReport {
        CheckReport { results: self.results }
    }
}

/// The warning lines of joints beyond their position or velocity limits.
fn limit_lines(position: &LimitReport, velocity: &LimitReport, rows: usize, arm_names: &[&str]) -> Vec<String> {
    let mut out = Vec::new();
    for (report, what, pos) in [(position, "position", true), (velocity, "velocity", false)] {
        if let Some(w) = &report.worst {
            out.push(format!(
                "joints beyond their {what} limits at {} of {rows} steps; worst: {} by {:.4} {} ({} steps)",
                report.steps,
                w.label(arm_names),
                w.excess,
                unit(w.kind, pos),
                w.steps
            ));
        }
    }
    out
}

/// How a force bound is written in a warning: the rule with its numbers, or the key's value.
fn force_bound_text(key: &str, b: ForceBound, bound: f64) -> String {
    match b {
        ForceBound::Relative => format!("{key}: {bound:.3} N = {WARN_FORCE_ERROR_N} N + {WARN_WRENCH_RELATIVE} × the peak asked"),
        _ => format!("{key} = {bound} N"),
    }
}

impl RunSummary {
    /// Evaluate `checks` on this run, after the results `before` of the checks made before it
    /// ran; arms and worst joints named with `arm_names`.
    pub fn check(&self, checks: &Checks, arm_names: &[&str], before: Vec<CheckResult>) -> CheckReport {
        let mut e = Eval::new(before);
        e.check("limits", checks.limits, || limit_lines(&self.position_limit, &self.velocity_limit, self.steps, arm_names));
        e.check("saturation", !checks.saturation, || {
            if self.saturated_steps == 0 {
                return Vec::new();
            }
            let most = self.saturated_joint.as_ref().map(|j| format!("; most often {} ({} steps)", j.label(arm_names), j.steps)).unwrap_or_default();
            vec![format!("torque clipped at the effort limit at {} of {} steps{most}", self.saturated_steps, self.steps)]
        });
        e.bound("max_pose_error", self.max_pose_error_m, checks.max_pose_error, |max| format!("pose tracking error peaked at {:.3e} m (max_pose_error = {max} m)", self.max_pose_error_m));
        e.bound("max_orientation_error", self.max_orientation_error_deg, checks.max_orientation_error, |max| {
            format!("orientation tracking error peaked at {:.3} deg (max_orientation_error = {max} deg)", self.max_orientation_error_deg)
        });
        e.bound("max_eps_error", self.max_eps_force_error_n, checks.max_eps_error.bound(self.max_eps_ref_force_n), |max| {
            format!(
                "internal-force error |ε − ε_ref| peaked at {:.3} N against a commanded squeeze of at most {:.3} N ({})",
                self.max_eps_force_error_n,
                self.max_eps_ref_force_n,
                force_bound_text("max_eps_error", checks.max_eps_error, max)
            )
        });
        e.bound("max_eps_moment_error", self.max_eps_moment_error_nm, checks.max_eps_moment_error, |max| {
            format!("internal-moment error |ε − ε_ref| peaked at {:.3e} N·m (max_eps_moment_error = {max} N·m)", self.max_eps_moment_error_nm)
        });
        e.bound("max_closure_error", self.max_closure_error_m, checks.max_closure_error, |max| format!("closure error peaked at {:.3e} m (max_closure_error = {max} m)", self.max_closure_error_m));
        e.bound("max_closure_rotation", self.max_closure_error_rad, checks.max_closure_rotation, |max| {
            format!("closure rotation error peaked at {:.3e} rad (max_closure_rotation = {max} rad)", self.max_closure_error_rad)
        });
        if let Some(min) = checks.min_grasp_margin {
            let mut lines = Vec::new();
            for (i, g) in self.grasps.iter().enumerate() {
                // A rigid grasp has no margin (+∞) and passes.
                if g.min_margin >= min {
                    continue;
                }
                let t_min = g.min_margin_time_s.unwrap_or(f64::NAN);
                lines.push(match g.first_slip_s {
                    Some(t) => format!(
                        "the grasp of {} ({}) could not hold its wrench at {} of {} steps, first at t = {t:.4} s ({} binds); min margin {:.4} at t = {t_min:.4} s",
                        arm_label(arm_names, i),
                        g.contact,
                        g.slip_steps,
                        self.steps,
                        g.first_slip_binding.name(),
                        g.min_margin,
                    ),
                    None => format!(
                        "the grasp of {} ({}) came within a margin of {:.4} at t = {t_min:.4} s ({} binds), below min_grasp_margin = {min}",
                        arm_label(arm_names, i),
                        g.contact,
                        g.min_margin,
                        g.min_margin_binding.name()
                    ),
                });
            }
            e.results.push(CheckResult::new("min_grasp_margin", lines));
        }
        let [_, _, fallback, violated] = self.policy_steps;
        e.check("policy_fallback", !checks.policy_fallback, || {
            if fallback == 0 {
                return Vec::new();
            }
            vec![format!("force policy: the program was infeasible at {fallback} of {} steps (least-violating ε used)", self.steps)]
        });
        e.check("policy_violated", !checks.policy_violated, || {
            if violated == 0 {
                return Vec::new();
            }
            vec![format!(
                "force policy: the plant's wrenches missed the planned margin by more than {MARGIN_TOLERANCE:e} at {violated} of {} steps (the plan was solved, the plant differs from the controller's model)",
                self.steps
            )]
        });
        e.report()
    }
}

impl ContactRunSummary {
    /// Evaluate `checks` on this run, after the results `before` of the checks made before it
    /// ran (the robot named `robot`).
    pub fn check(&self, checks: &ContactChecks, before: Vec<CheckResult>) -> CheckReport {
        let mut e = Eval::new(before);
        e.check("limits", checks.limits, || limit_lines(&self.position_limit, &self.velocity_limit, self.steps, &["robot"]));
        e.check("separation", !checks.separation, || {
            if self.separated_steps == 0 && self.tipped_steps == 0 {
                return Vec::new();
            }
            let first = self.first_separation_s.map(|t| format!(" (first at t = {t:.4} s)")).unwrap_or_default();
            vec![format!("the contact separated at {} of {} steps{first}, {} of them tipping", self.separated_steps, self.steps, self.tipped_steps)]
        });
        e.bound("max_motion_error", self.max_motion_error, checks.max_motion_error, |max| format!("motion error peaked at {:.3e} (m, rad) (max_motion_error = {max})", self.max_motion_error));
        e.bound("max_force_error", self.max_force_error, checks.max_force_error.bound(self.max_force_ref), |max| {
            format!(
                "contact force error peaked at {:.3} N against a commanded force of at most {:.3} N ({})",
                self.max_force_error,
                self.max_force_ref,
                force_bound_text("max_force_error", checks.max_force_error, max)
            )
        });
        e.bound("max_drift", self.max_drift, checks.max_drift, |max| format!("contact drift peaked at {:.3e} (m, rad) (max_drift = {max})", self.max_drift));
        e.report()
    }
}
