//! The run driver, below the command line and the sweeps: load a scenario, make the checks
//! known before the run, step the simulation with the log written on its own thread
//! ([`pipe::Pipeline`]) while every recorded row feeds the summary, and say how it ended
//! ([`Outcome`], [`Stop`]) with its summary block ([`Report`]). `chaindyn simulate`, the sweeps
//! (local and Ray) and the bindings' `format_summary` all run this code.

use crate::files::{float_list, is_contact_scenario};
use crate::terminal::{progress_lines, Bar, INTERRUPTED};
use crate::{contact_log, contact_scenario, log, pipe, scenario};
use chaindyn::sim::summary::{ContactRunTally, RunTally};
use chaindyn::sim::{CheckReport, CheckResult, ContactRunSummary, Observer, Progress, Record, RunSummary, SimOptions, Simulation, Simulator, Streamed};
use std::collections::BTreeMap;
use std::ops::{ControlFlow, Range};
use std::path::Path;
use std::sync::atomic::Ordering;

/// The log's metadata of a run of the scenario `text` (read from `scenario_path`, `None`:
/// the embedded default or a text given directly): the scenario, its file, the version and
/// the git revision of this build.
pub(crate) fn metadata(text: &str, scenario_path: Option<&Path>) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("scenario".to_string(), text.to_string());
    m.insert("scenario_file".to_string(), scenario_path.map(|p| p.display().to_string()).unwrap_or_else(|| "<default>".into()));
    m.insert("chaindyn_version".to_string(), env!("CARGO_PKG_VERSION").to_string());
    m.insert("git_revision".to_string(), env!("CHAINDYN_GIT_REVISION").to_string());
    m
}

/// The logged chains, as the log's `chains` metadata entry (JSON), so that a reader can plot
/// joints against their limits and draw the robots without the URDF. An object keyed by the
/// chain's name (the prefix of its topics and `/tf` frames: `arm1`, `robot`, `environment`):
/// - `joint_states`: its joint-state topic;
/// - `joints`: the joint `name`s, `kind`s (`revolute`, `prismatic`) and their `lower`/`upper` position limits (rad or m),
///   `velocity` (rad/s or m/s) and `effort` (N·m or N) limits, in the order of the topic's
///   `position` arrays; `null` where the URDF gives no limit;
/// - `frames`: the chain's `/tf` frames in order, and `frame_body`, the body each is attached to
///   (−1 for the fixed base, else the index of the joint that moves it); the last frame is the
///   tool frame, on the last body.
/// The `boxes` entry lists the boxes of the scene: `frame` (a `/tf` frame), `center` and `size` (m).
fn chains(chains: &[(&str, &chaindyn::Model)]) -> String {
    let finite = |x: f64| if x.is_finite() { serde_json::json!(x) } else { serde_json::Value::Null };
    let mut all = serde_json::Map::new();
    for (name, model) in chains {
        let joints = model.joints();
        let bodies: Vec<i64> = model
            .frames()
            .iter()
            .map(|f| match f.body {
                chaindyn::BodyRef::Base => -1,
                chaindyn::BodyRef::Body(i) => i as i64,
            })
            .chain(std::iter::once(joints.len() as i64 - 1))
            .collect();
        all.insert(
            name.to_string(),
            serde_json::json!({
                "joint_states": format!("/{name}/joint_states"),
                "joints": {
                    "name": model.joint_names(),
                    "kind": joints.iter().map(|j| match j.kind {
                        chaindyn::JointKind::Revolute => "revolute",
                        chaindyn::JointKind::Prismatic => "prismatic",
                    }).collect::<Vec<_>>(),
                    "lower": joints.iter().map(|j| finite(j.lower)).collect::<Vec<_>>(),
                    "upper": joints.iter().map(|j| finite(j.upper)).collect::<Vec<_>>(),
                    "velocity": joints.iter().map(|j| finite(j.velocity_limit)).collect::<Vec<_>>(),
                    "effort": joints.iter().map(|j| finite(j.effort_limit)).collect::<Vec<_>>(),
                },
                "frames": log::frame_names(model, name),
                "frame_body": bodies,
            }),
        );
    }
    serde_json::Value::Object(all).to_string()
}

/// How a run ended.
#[derive(Debug)]
pub(crate) enum Outcome {
    Done,
    Failed(String),
    Interrupted,
}

/// Exit status of `chaindyn simulate --strict` when the run broke a check.
pub const EXIT_CHECK_FAILED: i32 = 3;

/// The checks made before a run, from what the loader found: its load warnings (`dt` too
/// coarse for the gains, …) as the check `scenario_warnings` unless `warnings_allowed`, and, for
/// a two-arm run, the pre-flight reach check `reach` (`Some((on, miss))`: the check switched on
/// or off, and the text of the first miss, if any). Each check known before the run is one
/// more result here.
pub fn pre_run_checks(warnings: &[String], warnings_allowed: bool, reach: Option<(bool, Option<String>)>) -> Vec<CheckResult> {
    let mut out: Vec<CheckResult> = CheckResult::before_run("scenario_warnings", warnings_allowed, warnings.to_vec()).into_iter().collect();
    if let Some((on, miss)) = reach {
        out.extend(CheckResult::before_run("reach", !on, miss.into_iter().collect()));
    }
    out
}

/// The checks made before a two-arm run ([`pre_run_checks`]) of a loaded scenario.
pub fn before_run(built: &scenario::Built) -> Vec<CheckResult> {
    pre_run_checks(&built.warnings, built.checks.scenario_warnings, Some((built.checks.reach, built.reach.as_ref().map(|m| m.to_string()))))
}

/// The checks made before a contact run: its load warnings (see [`before_run`]).
pub fn contact_before_run(built: &contact_scenario::BuiltContact) -> Vec<CheckResult> {
    pre_run_checks(&built.warnings, built.checks.scenario_warnings, None)
}

/// The failed checks of `before`, one `warning: ...` line each on stderr (a load warning
/// names the scenario file: it is about one of its keys).
fn warn(file: &str, before: &[CheckResult]) {
    for r in before.iter().filter(|r| !r.passed) {
        for w in &r.messages {
            if r.key == "scenario_warnings" {
                eprintln!("warning: {file}: {w}");
            } else {
                eprintln!("warning: {w}");
            }
        }
    }
}

/// Where a run's log goes.
pub(crate) enum Target<'a> {
    /// A file created at this path.
    File(&'a Path),
    /// An open sink, named by the path in errors.
    Sink(Box<dyn log::LogSink>, &'a Path),
}

/// Run the scenario `text` quietly with its log written to `sink` (`name` names it in
/// errors), as `chaindyn simulate` does to its file: the exit code of the run, or the one-line
/// error (a failed write names `name` and its cause). For tests of write failures and for
/// embedding.
pub fn simulate_to(text: &str, sink: Box<dyn log::LogSink>, name: &Path) -> Result<i32, String> {
    let (outcome, _report, _) = run_scenario(text, "<scenario>", Path::new("."), Target::Sink(sink, name), metadata(text, None), true, false)?;
    Ok(match outcome {
        Outcome::Done => 0,
        Outcome::Failed(_) => 1,
        Outcome::Interrupted => 130,
    })
}

/// What the command line says about a finished run: the summary block (one line per topic,
/// with units, ending with the `checks:` line) and the evaluated checks.
pub struct Report {
    /// The summary block, one line per topic (printed indented on stdout).
    pub lines: Vec<String>,
    /// Every check evaluated; each failed one's messages are printed as `warning: …` lines
    /// on stderr.
    pub checks: CheckReport,
    /// The first `before` results of `checks` were made before the run (and printed then).
    pub before: usize,
}

/// Load and run a scenario; `warnings`: print the failed pre-run checks before it runs
/// (whatever `quiet` says).
pub(crate) fn run_scenario(text: &str, file: &str, dir: &Path, target: Target<'_>, meta: BTreeMap<String, String>, quiet: bool, warnings: bool) -> Result<(Outcome, Report, f64), String> {
    if is_contact_scenario(text) {
        let built = contact_scenario::load(text, file, dir).map_err(|e| e.to_string())?;
        let before = contact_before_run(&built);
        if warnings {
            warn(file, &before);
        }
        run_contact(built, target, meta, quiet, before)
    } else {
        let built = scenario::load(text, file, dir).map_err(|e| e.to_string())?;
        let before = before_run(&built);
        if warnings {
            warn(file, &before);
        }
        run_dual(built, target, meta, quiet, before)
    }
}

/// Rows queued to the log writer at most: [`log::CHUNK_PERIOD`] of simulated time at the log
/// interval `every` (s), so that a killed run loses little more than a second.
fn queue_rows(every: f64) -> usize {
    let rows = log::CHUNK_PERIOD / every;
    if rows.is_finite() && rows >= 1.0 {
        (rows as usize).min(1 << 16)
    } else {
        1
    }
}

/// Why the command line ends a streamed run before its last step.
enum Cut {
    /// The stop flag was set ([`INTERRUPTED`]).
    Interrupted,
    /// A row could not be written (the summary or the log).
    Write(String),
}

/// The observer of a run streamed by the core ([`Simulator::stream`]): the rows each step
/// recorded go into the running statistics (`add`: the whole record, which holds only them)
/// and every `log_every`-th recorded row, and the last row of a run that stopped, out to the
/// log (`send`, which copies row `k` of the record); the progress is shown every 50 steps and
/// the stop flag read before each step.
struct Rows<A, S> {
    add: A,
    send: S,
    log_every: usize,
    recorded: usize,
    bar: Option<Bar>,
    lines: bool,
}

impl<A, S> Rows<A, S> {
    fn new(steps: usize, quiet: bool, log_every: usize, add: A, send: S) -> Self {
        let bar = Bar::run(steps, quiet);
        let lines = !quiet && bar.is_none() && progress_lines();
        Rows { add, send, log_every, recorded: 0, bar, lines }
    }
    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}

impl<R, A: FnMut(&R) -> Result<(), String>, S: FnMut(&R, usize) -> Result<(), String>> Observer<R> for Rows<A, S> {
    type Break = Cut;
    fn before_step(&mut self, _: usize, _: f64) -> ControlFlow<Cut> {
        if INTERRUPTED.load(Ordering::SeqCst) {
            ControlFlow::Break(Cut::Interrupted)
        } else {
            ControlFlow::Continue(())
        }
    }
    fn rows(&mut self, rec: &R, new: Range<usize>, at: Progress) -> ControlFlow<Cut> {
        let mut written = (self.add)(rec);
        for k in new.clone() {
            // The last row of a run that stopped (a limit, a slip, a separation) is logged too.
            let last = at.stopped && k + 1 == new.end;
            if written.is_ok() && (self.recorded.is_multiple_of(self.log_every) || last) {
                written = (self.send)(rec, k);
            }
            self.recorded += 1;
        }
        if let Err(e) = written {
            return ControlFlow::Break(Cut::Write(e));
        }
        if let (Some(k), false) = (at.step, at.stopped) {
            if k % 50 == 0 {
                if let Some(bar) = &self.bar {
                    bar.show(k as u64, format!("{:.3} s", at.time));
                } else if self.lines {
                    eprintln!("t = {:.3} s", at.time);
                }
            }
        }
        ControlFlow::Continue(())
    }
}

/// How a streamed run ended, for the command line: a write error is an error; `stop` is told
/// the error of a run that stopped.
fn outcome_of<E: std::fmt::Display>(streamed: Streamed<Cut, E>, stop: impl FnOnce(&E)) -> Result<Outcome, String> {
    match streamed {
        Streamed::Done => Ok(Outcome::Done),
        Streamed::Stopped(e) => {
            stop(&e);
            Ok(Outcome::Failed(e.to_string()))
        }
        Streamed::Broke(Cut::Interrupted) => Ok(Outcome::Interrupted),
        Streamed::Broke(Cut::Write(e)) => Err(e),
    }
}

/// Hands rows to a [`pipe::Pipeline`] and, every [`log::CHUNK_PERIOD`] of simulated time,
/// the partly filled batch too (so that rows never wait long on the simulation's side).
struct Feed<R> {
    pipe: pipe::Pipeline<R>,
    next: f64,
}

impl<R: Default + Send + 'static> Feed<R> {
    fn new(pipe: pipe::Pipeline<R>) -> Self {
        Feed { pipe, next: log::CHUNK_PERIOD }
    }
    fn send(&mut self, t: f64, fill: impl FnOnce(&mut R)) -> Result<(), String> {
        self.pipe.send(fill)?;
        if t >= self.next {
            self.next = t + log::CHUNK_PERIOD;
            self.pipe.hand_over_partial()?;
        }
        Ok(())
    }
}

/// The summary block of a two-arm run, one line per topic (without the indentation the
/// command line prints it with), the arms named `names`: the errors, limits, grasps, the
/// force policy's line when `policy` is given and not the default, how close each arm came to its
/// limits, and the closing `checks:` line of `checks`. The one text of a summary: `chaindyn
/// simulate` prints it, and the Python package's `format_summary` returns it.
pub fn summary_lines(s: &RunSummary, names: &[&str; 2], policy: Option<&chaindyn::control::ForcePolicy>, checks: &CheckReport) -> Vec<String> {
    if s.steps == 0 {
        return vec!["no step simulated".to_string(), checks.line()];
    }
    let mut lines = vec![
        format!(
            "pose error:       max {:.3e} m, {:.3e} deg; RMS {:.3e} m, {:.3e} deg; final {:.3e} m, {:.3e} deg",
            s.max_pose_error_m, s.max_orientation_error_deg, s.rms_pose_error_m, s.rms_orientation_error_deg, s.final_pose_error_m, s.final_orientation_error_deg
        ),
        format!(
            "internal wrench:  max |ε − ε_ref| {:.3e} N, {:.3e} N·m; RMS {:.3e} N, {:.3e} N·m; final {:.3e} N, {:.3e} N·m (squeeze asked: at most {:.3} N)",
            s.max_eps_force_error_n, s.max_eps_moment_error_nm, s.rms_eps_force_error_n, s.rms_eps_moment_error_nm, s.final_eps_force_error_n, s.final_eps_moment_error_nm, s.max_eps_ref_force_n
        ),
        format!("closure:          max closure error {:.1e} m, {:.1e} rad", s.max_closure_error_m, s.max_closure_error_rad),
        format!(
            "limits:           {} of {} steps with a clipped torque, {} beyond a position limit, {} beyond a velocity limit",
            s.saturated_steps, s.steps, s.position_limit.steps, s.velocity_limit.steps
        ),
        format!("grasps:           {} {}; {} {}", names[0], s.grasps[0].describe(), names[1], s.grasps[1].describe()),
    ];
    if let Some(policy) = policy.filter(|p| !p.is_default()) {
        lines.push(policy_line(policy, s.policy_steps, s.steps));
    }
    for (name, h) in names.iter().zip(&s.headroom) {
        lines.push(format!("{:<18}{}", format!("{name} peaks:"), h.describe(true)));
    }
    lines.push(checks.line());
    lines
}

/// One `q0 (solved):` line per arm of `arms` (name, solved start configuration), put before
/// the checks' line that ends the summary block `lines`.
fn solved_q0_lines(lines: &mut Vec<String>, arms: &[(&str, &[f64])]) {
    let at = lines.len().saturating_sub(1);
    lines.splice(at..at, arms.iter().map(|(name, q)| format!("q0 (solved):      {name} {}", float_list(q))));
}

/// The log's `q0_solved` metadata entry: a JSON object of each arm's solved start
/// configuration by name, `{"arm1": [..], "arm2": [..]}` (shortest round-trip numbers).
fn q0_json(arms: &[(&str, &[f64])]) -> String {
    serde_json::Value::Object(arms.iter().map(|(name, q)| (name.to_string(), serde_json::json!(q))).collect()).to_string()
}

/// The summary line of a non-default force policy: what it is and how many steps its program
/// solved, fell back on, or solved with a plan the plant's wrenches then violated (`rows` per
/// code: fixed, solved, fallback, violated).
fn policy_line(policy: &chaindyn::control::ForcePolicy, rows: [usize; 4], steps: usize) -> String {
    use chaindyn::control::InternalForcePolicy;
    let kind = policy.internal.kind().name();
    let internal = match policy.internal {
        InternalForcePolicy::Fixed => kind.to_string(),
        InternalForcePolicy::Friction { margin, objective, .. } => format!("{kind} (margin {margin}, {})", objective.name()),
    };
    let load = policy.load.name();
    format!("force policy:     {internal}, load {load}; {} of {steps} steps solved, {} fallback, {} violated", rows[1], rows[2], rows[3])
}

/// Run a two-arm scenario into the log at `target` (finished on every path). The log is
/// written on its own thread ([`pipe::Pipeline`]): the simulation copies out each recorded row
/// and drops it, so that memory stays the same however long the run.
fn run_dual(built: scenario::Built, target: Target<'_>, meta: BTreeMap<String, String>, quiet: bool, before: Vec<CheckResult>) -> Result<(Outcome, Report, f64), String> {
    let run = run_dual_with(built, Some(target), meta, quiet, before)?;
    Ok((run.outcome, run.report, run.t_end))
}

/// How a two-arm run that was not refused ended, with its summary.
pub(crate) struct DualRun {
    pub(crate) outcome: Outcome,
    /// What stopped a failed run.
    pub(crate) stop: Stop,
    pub(crate) report: Report,
    pub(crate) summary: RunSummary,
    pub(crate) t_end: f64,
    /// The arms' names.
    pub(crate) names: [String; 2],
}

/// What stopped a run that did not finish.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Stop {
    /// The state blew up.
    Diverged,
    /// A joint limit under `simulation.limits = "stop"`.
    Limit,
    /// A grasp's margin below zero under `simulation.on_slip = "stop"`.
    Slip,
    /// The object dropped out of the hands on the frictional plant (`simulation.on_drop`).
    Lost,
    /// Anything else.
    Failed,
}

impl Stop {
    fn of(e: &chaindyn::sim::SimError) -> Stop {
        match e {
            chaindyn::sim::SimError::Diverged { .. } => Stop::Diverged,
            chaindyn::sim::SimError::Limit { .. } => Stop::Limit,
            chaindyn::sim::SimError::Slip { .. } => Stop::Slip,
            chaindyn::sim::SimError::Dropped { .. } => Stop::Lost,
            _ => Stop::Failed,
        }
    }
}

/// [`run_dual`] with the log optional (`None`: no log is written, the summary is the same);
/// `before`: the results of the checks made before the run ([`before_run`]).
pub(crate) fn run_dual_with(built: scenario::Built, target: Option<Target<'_>>, mut meta: BTreeMap<String, String>, quiet: bool, before: Vec<CheckResult>) -> Result<DualRun, String> {
    let n = built.plant.dof();
    let arms = built.plant.arms();
    meta.insert("chains".into(), chains(&[(&built.names[0], &arms[0]), (&built.names[1], &arms[1])]));
    // The object as the scene draws it (a 0.1 m cube when its inertia is given instead of a size).
    meta.insert("boxes".into(), serde_json::json!([{"frame": "object", "center": [0.0, 0.0, 0.0], "size": built.box_size.unwrap_or([0.1; 3])}]).to_string());
    if built.q0_solved {
        meta.insert("q0_solved".into(), q0_json(&built.arm_q0()));
    }
    // Every step is recorded, so that the summary sees every step (a clipped torque or a
    // joint beyond its limit between two logged rows counts); every `log_every`-th row is
    // logged, the rows the simulation would have recorded with `record_every = log_every`.
    let log_every = built.options.record_every;
    let policy = built.controller.force_policy().clone();
    let options = SimOptions { record_every: 1, ..built.options.clone() };
    let mut sim = Simulation::new(built.plant.clone(), built.controller, options, &built.q0, &vec![0.0; n]).map_err(|e| e.to_string())?;
    let log = match target {
        Some(Target::File(path)) => Some(log::RunLog::create(path, &built.plant, &built.names, built.box_size, meta)?),
        Some(Target::Sink(sink, name)) => Some(log::RunLog::on(sink, name, &built.plant, &built.names, built.box_size, meta)?),
        None => None,
    }
    .map(|l| l.frictional(built.options.plant == chaindyn::sim::GraspPlant::Frictional));
    let steps = built.steps;
    // Room for one row: the record is emptied after each step.
    sim.reserve(1);
    let mut log = log;
    let scene = log.as_mut().map_or(Ok(()), |l| l.scene(0.0));
    let every = built.options.dt * built.options.record_every as f64;
    let mut log = log.map(|l| pipe::Pipeline::spawn(l, queue_rows(every))).transpose()?.map(Feed::new);
    let mut stop = Stop::Failed;
    let mut stats = RunTally::new(&built.plant);
    let outcome = scene.and_then(|_| {
        // Every step's rows into the summary and every `log_every`-th of them, and the row a
        // failed step left last, out to the log; the core drops them after each step. K steps
        // give K + 1 rows: the run ends with the final state's.
        let mut rows = Rows::new(
            steps,
            quiet,
            log_every,
            |rec: &Record| stats.add(rec).map_err(|e| format!("summary: {e}")),
            |rec: &Record, k: usize| log.as_mut().map_or(Ok(()), |log| log.send(rec.t[k], |row: &mut log::DualRow| row.copy_from(rec, k))),
        );
        let streamed = sim.stream(steps, &mut rows);
        rows.finish();
        outcome_of(streamed, |e| stop = Stop::of(e))
    });
    let finished = log.map_or(Ok(()), |l| l.pipe.finish());
    let outcome = outcome?;
    finished?;
    let summary = stats.summary();
    let names = [built.names[0].as_str(), built.names[1].as_str()];
    let n_before = before.len();
    let checks = summary.check(&built.checks, &names, before);
    let mut lines = summary_lines(&summary, &names, Some(&policy), &checks);
    if built.q0_solved {
        // (`Built::arm_q0` is out of reach: the controller has moved into the simulation.)
        solved_q0_lines(&mut lines, &[0, 1].map(|i| (names[i], &built.q0[built.plant.range(i)])));
    }
    let report = Report { lines, checks, before: n_before };
    Ok(DualRun { outcome, stop, report, summary, t_end: sim.time(), names: built.names.clone() })
}

/// The summary block of a contact run.
fn contact_lines(s: &ContactRunSummary, checks: &CheckReport) -> Vec<String> {
    if s.steps == 0 {
        return vec!["no step simulated".to_string(), checks.line()];
    }
    vec![
        format!("motion error:     max {:.3e}, RMS {:.3e}, final {:.3e} (m, rad: within the contact's freedoms)", s.max_motion_error, s.rms_motion_error, s.final_motion_error),
        format!("force error:      max {:.3e}, RMS {:.3e}, final {:.3e} (N, N·m; commanded at most {:.3})", s.max_force_error, s.rms_force_error, s.final_force_error, s.max_force_ref),
        format!("contact:          max contact drift {:.1e} (m, rad); {} of {} steps separated, {} tipped", s.max_drift, s.separated_steps, s.steps, s.tipped_steps),
        format!("limits:           {} steps beyond a position limit, {} beyond a velocity limit", s.position_limit.steps, s.velocity_limit.steps),
        format!("robot peaks:      {}", s.headroom.describe(false)),
        checks.line(),
    ]
}

/// Run a contact scenario into the log at `target` (finished on every path), written on its
/// own thread and streamed as in [`run_dual`].
fn run_contact(mut built: contact_scenario::BuiltContact, target: Target<'_>, mut meta: BTreeMap<String, String>, quiet: bool, before: Vec<CheckResult>) -> Result<(Outcome, Report, f64), String> {
    let mut limbs: Vec<(&str, &chaindyn::Model)> = vec![("robot", built.sim.robot())];
    if let chaindyn::contact::Environment::Passive(m) = built.sim.environment() {
        limbs.push(("environment", m.model()));
    }
    meta.insert("chains".into(), chains(&limbs));
    // The contact surface as the scene draws it: a 0.3 m square slab under the contact frame.
    meta.insert("boxes".into(), serde_json::json!([{"frame": "contact", "center": [0.0, 0.0, -0.005], "size": [0.3, 0.3, 0.01]}]).to_string());
    if built.q0_solved {
        meta.insert("q0_solved".into(), q0_json(&[("robot", &built.q0)]));
    }
    let mut log = match target {
        Target::File(path) => contact_log::ContactLog::create(path, &built.sim, built.surface, &built.f2_ref, meta)?,
        Target::Sink(sink, name) => contact_log::ContactLog::on(sink, name, &built.sim, built.surface, &built.f2_ref, meta)?,
    };
    let steps = built.steps;
    let scene = log.scene(0.0);
    let every = built.dt * built.log_every as f64;
    let mut log = Feed::new(pipe::Pipeline::spawn(log, queue_rows(every))?);
    let mut stats = ContactRunTally::new(built.sim.robot());
    let (sim, log_every) = (&mut built.sim, built.log_every);
    let outcome = scene.and_then(|_| {
        // Each step records the initial state first (the first step) and the state after it;
        // log every `log_every`-th recorded row (row 0 is the initial state). A run of no
        // step records nothing.
        let mut rows = Rows::new(
            steps,
            quiet,
            log_every,
            |rec: &chaindyn::sim::ContactRecord| stats.add(rec).map_err(|e| format!("summary: {e}")),
            |rec: &chaindyn::sim::ContactRecord, k: usize| log.send(rec.t[k], |row| row.copy_from(rec, k)),
        );
        let streamed = if steps == 0 { Streamed::Done } else { sim.stream(steps, &mut rows) };
        rows.finish();
        outcome_of(streamed, |_| ())
    });
    let finished = log.pipe.finish();
    let outcome = outcome?;
    finished?;
    let summary = stats.summary();
    let n_before = before.len();
    let checks = summary.check(&built.checks, before);
    let mut lines = contact_lines(&summary, &checks);
    if built.q0_solved {
        solved_q0_lines(&mut lines, &[("robot", &built.q0)]);
    }
    let report = Report { lines, checks, before: n_before };
    Ok((outcome, report, built.sim.time()))
}
