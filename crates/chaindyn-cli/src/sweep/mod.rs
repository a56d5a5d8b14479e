//! `chaindyn sweep SWEEP.toml --out DIR`: many variants of one two-arm scenario, each run as
//! `chaindyn simulate` runs it, one row of figures per variant in `DIR/results.parquet`.
//!
//! The pieces, for any backend (the local one here: threads over the machine's cores):
//! - [`SweepPlan`]: the sweep file read ([`spec`]), its base scenario, the variants (index →
//!   axis values → scenario text, validated by the scenario loader itself);
//! - [`SweepPlan::run_variant`] / [`run_chunk`]: run variants into rows ([`table::Cell`]s in
//!   the order of [`SweepPlan::columns`]);
//! - [`SweepDir`]: the output folder — the sweep's copy, the append-only parts, the rows
//!   already done (to resume), the merge into `results.parquet`.

pub mod spec;
pub mod table;

use crate::scenario::{self, Built};
use crate::{Outcome, Stop, Target, INTERRUPTED};
pub use spec::{KeepLogs, Mode};
use spec::{AxisKind, Base, Spec, Value};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::{Duration, Instant};
use table::{Cell, Columns, Kind};

/// A sweep ready to run: the sweep file, its base scenario and its variants.
#[derive(Debug)]
pub struct SweepPlan {
    /// The sweep file's name in errors.
    pub file: String,
    /// The sweep file's text (copied to `DIR/sweep.toml`).
    pub text: String,
    /// The base scenario's text (copied to `DIR/base.toml`): the file's, or the inline
    /// `[base]` table written out.
    pub base_text: String,
    /// The base as a table, the sweep's `set` overrides applied.
    base: toml::Table,
    /// The folder that the scenario's relative paths (URDF files) are relative to.
    dir: PathBuf,
    /// The parsed sweep file.
    pub spec: Spec,
}

/// How a sweep's runs ended, counted.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Rows in the table.
    pub rows: usize,
    /// Variants of the sweep.
    pub variants: usize,
    /// Rows with status `ok`.
    pub ok: usize,
    /// Rows with status `failed`.
    pub failed: usize,
    /// Rows with status `diverged`.
    pub diverged: usize,
    /// Rows with status `limit`.
    pub limit: usize,
    /// Rows with status `slip` (stopped at a lost grasp by `simulation.on_slip = "stop"`).
    pub slip: usize,
}

impl SweepPlan {
    /// Read a sweep file: a regular file of at most [`crate::MAX_SCENARIO_BYTES`]; the base
    /// scenario is relative to its folder.
    pub fn from_file(path: &Path) -> Result<SweepPlan, String> {
        let text = chaindyn::model::read_text_file(path, "sweep file", crate::MAX_SCENARIO_BYTES).map_err(|e| e.to_string())?;
        let dir = path.parent().map(Path::to_path_buf).filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| PathBuf::from("."));
        SweepPlan::from_text(&text, &path.display().to_string(), &dir)
    }

    /// A sweep from its text; `file` names it in errors, `dir` is the folder a `base` path
    /// and an inline base's URDF paths are relative to.
    pub fn from_text(text: &str, file: &str, dir: &Path) -> Result<SweepPlan, String> {
        let err = |m: String| format!("{}: {m}", scenario::one_line(file));
        let spec = spec::parse(text).map_err(err)?;
        let (base_text, base_dir) = match &spec.base {
            Base::File(p) => {
                let path = dir.join(p);
                let text = crate::read_scenario(&path).map_err(|e| err(format!("base: {e}")))?;
                (text, path.parent().map(Path::to_path_buf).unwrap_or_else(|| dir.to_path_buf()))
            }
            Base::Inline(t) => (toml::to_string(t).map_err(|e| err(format!("base: {e}")))?, dir.to_path_buf()),
        };
        SweepPlan::with_base(spec, text, file, base_text, base_dir)
    }

    /// A plan again from what [`SweepPlan::from_text`] read: the sweep file's text, its name in
    /// errors, the base scenario's text and the folder the base's relative paths are relative
    /// to (`plan.text`, `plan.file`, `plan.base_text`, [`SweepPlan::dir`]). A backend ships these
    /// to a worker, which then needs neither the sweep file nor the base scenario's file.
    pub fn from_texts(text: &str, file: &str, base_text: &str, dir: &Path) -> Result<SweepPlan, String> {
        let err = |m: String| format!("{}: {m}", scenario::one_line(file));
        let spec = spec::parse(text).map_err(err)?;
        SweepPlan::with_base(spec, text, file, base_text.to_string(), dir.to_path_buf())
    }

    /// The folder the base scenario's relative paths (URDF files) are relative to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn with_base(spec: Spec, text: &str, file: &str, base_text: String, base_dir: PathBuf) -> Result<SweepPlan, String> {
        let err = |m: String| format!("{}: {m}", scenario::one_line(file));
        let mut base: toml::Table = toml::from_str(&base_text).map_err(|e| err(format!("base: {}", scenario::toml_message(&base_text, &e))))?;
        if base.contains_key("robot") {
            return Err(err("base: a contact scenario (it has a [robot] table); sweeps run two-arm scenarios".into()));
        }
        for (key, v) in &spec.set {
            key.set(&mut base, v.clone()).map_err(|e| err(format!("set: {e}")))?;
        }
        Ok(SweepPlan { file: scenario::one_line(file), text: text.to_string(), base_text, base, dir: base_dir, spec })
    }

    /// A sweep given as JSON (the Python API's dict): the same keys as a sweep file; `dir` is
    /// the folder a `base` path is relative to. Its text (copied to `DIR/sweep.toml`) is the
    /// TOML it converts to.
    pub fn from_json(json: &str, dir: &Path) -> Result<SweepPlan, String> {
        let file = "<sweep spec>";
        let value: toml::Value = serde_json::from_str(json).map_err(|e| format!("{file}: {e} (a sweep spec holds tables, lists, strings, numbers and booleans; no None)"))?;
        let text = toml::to_string(&value).map_err(|e| format!("{file}: {e}"))?;
        SweepPlan::from_text(&text, file, dir)
    }

    /// The number of variants.
    pub fn len(&self) -> usize {
        self.spec.len
    }

    /// Whether the sweep has no variant (never: without axes it has one, the base).
    pub fn is_empty(&self) -> bool {
        self.spec.len == 0
    }

    /// The axis values of variant `i` (`i < len`), in the axes' order. Grid: the first axis
    /// varies slowest; random: the `i`-th value of each axis.
    pub fn values(&self, i: usize) -> Vec<&Value> {
        match self.spec.mode {
            Mode::Random => self.spec.axes.iter().map(|a| &a.values[i]).collect(),
            Mode::Grid => {
                let mut rest = i;
                let mut out = Vec::with_capacity(self.spec.axes.len());
                for a in self.spec.axes.iter().rev() {
                    out.push(&a.values[rest % a.values.len()]);
                    rest /= a.values.len();
                }
                out.reverse();
                out
            }
        }
    }

    /// `object.mass = 2.5, load_distribution.c1 = 0.3` for variant `i`.
    pub fn describe(&self, i: usize) -> String {
        let v = self.values(i);
        if v.is_empty() {
            return "the base scenario".to_string();
        }
        self.spec.axes.iter().zip(v).map(|(a, v)| format!("{} = {v}", a.key.text)).collect::<Vec<_>>().join(", ")
    }

    /// The scenario text of variant `i`: the base with the `set` overrides and the variant's
    /// axis values.
    pub fn variant_text(&self, i: usize) -> Result<String, String> {
        let mut t = self.base.clone();
        for (a, v) in self.spec.axes.iter().zip(self.values(i)) {
            a.key.set(&mut t, v.toml())?;
        }
        toml::to_string(&t).map_err(|e| e.to_string())
    }

    /// Variant `i` built by the scenario loader: the error is one line naming the sweep file,
    /// the variant, its axis values and the key.
    pub fn load(&self, i: usize) -> Result<Built, String> {
        let label = format!("{}: variant {i} ({})", self.file, self.describe(i));
        let text = self.variant_text(i).map_err(|e| format!("{label}: {e}"))?;
        scenario::load(&text, &label, &self.dir).map_err(|e| e.to_string())
    }

    /// Build every variant (on `threads` threads) and return the error of the first that
    /// fails to build, if any.
    pub fn validate(&self, threads: usize) -> Result<(), String> {
        let next = AtomicUsize::new(0);
        let first_bad = AtomicUsize::new(usize::MAX);
        let error = Mutex::new(None::<(usize, String)>);
        std::thread::scope(|s| {
            for _ in 0..threads.clamp(1, self.len().max(1)) {
                s.spawn(|| loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= self.len() || i > first_bad.load(Ordering::SeqCst) {
                        break;
                    }
                    if let Err(e) = self.load(i) {
                        first_bad.fetch_min(i, Ordering::SeqCst);
                        let mut g = error.lock().unwrap_or_else(|p| p.into_inner());
                        if g.as_ref().is_none_or(|(j, _)| i < *j) {
                            *g = Some((i, e));
                        }
                    }
                });
            }
        });
        match error.into_inner().unwrap_or_else(|p| p.into_inner()) {
            Some((_, e)) => Err(e),
            None => Ok(()),
        }
    }

    /// The table's columns: `variant`, one per axis (named by its key), the run's summary
    /// ([`table::SUMMARY_COLUMNS`]), `status`, `error`, `wall_time`.
    pub fn columns(&self) -> Columns {
        let mut c: Columns = vec![("variant".to_string(), Kind::Int)];
        for a in &self.spec.axes {
            let kind = match a.kind {
                AxisKind::Number => Kind::Float,
                AxisKind::Str => Kind::Str,
                AxisKind::Bool => Kind::Bool,
            };
            c.push((a.key.text.clone(), kind));
        }
        c.extend(table::SUMMARY_COLUMNS.iter().chain(table::TAIL_COLUMNS).map(|(n, k)| (n.to_string(), *k)));
        c
    }

    /// Run variant `i` as `chaindyn simulate` would (the same code, every step summarised),
    /// its log written to `log` if given, and return its row; `None` if the run was
    /// interrupted (SIGINT), which leaves no row. A run that fails, diverges or stops at a limit
    /// is a row with that status.
    pub fn run_variant(&self, i: usize, log: Option<&Path>) -> Option<Vec<Cell>> {
        let start = Instant::now();
        let ran = self.load(i).and_then(|built| {
            let mut meta = crate::metadata(&built.text, None);
            meta.insert("scenario_file".into(), format!("{} variant {i} ({})", self.file, self.describe(i)));
            crate::run_dual_with(built, log.map(Target::File), meta, true)
        });
        let wall = start.elapsed().as_secs_f64();
        let mut row = vec![Cell::Int(i as i64)];
        for v in self.values(i) {
            row.push(match v {
                Value::Float(x) => Cell::Float(*x),
                Value::Int(k) => Cell::Float(*k as f64),
                Value::Str(s) => Cell::Str(s.clone()),
                Value::Bool(b) => Cell::Bool(*b),
            });
        }
        let (status, error) = match ran {
            Err(e) => {
                row.extend(empty_summary());
                ("failed", e)
            }
            Ok(run) => {
                let status = match (&run.outcome, run.stop) {
                    (Outcome::Interrupted, _) => return None,
                    (Outcome::Done, _) => ("ok", String::new()),
                    (Outcome::Failed(e), Stop::Diverged) => ("diverged", e.clone()),
                    (Outcome::Failed(e), Stop::Limit) => ("limit", e.clone()),
                    (Outcome::Failed(e), Stop::Slip) => ("slip", e.clone()),
                    (Outcome::Failed(e), Stop::Failed) => ("failed", e.clone()),
                };
                row.extend(summary_cells(&run.summary, &run.names, run.policy_rows, run.report.failures.len(), run.t_end / wall.max(1e-9)));
                status
            }
        };
        row.push(Cell::Str(status.to_string()));
        row.push(Cell::Str(scenario::one_line(&error)));
        row.push(Cell::Float(wall));
        Some(row)
    }

    /// The status of a row of this sweep's table.
    pub fn status_of(&self, row: &[Cell]) -> String {
        match &row[row.len() - 3] {
            Cell::Str(s) => s.clone(),
            _ => String::new(),
        }
    }
}

fn empty_summary() -> Vec<Cell> {
    table::SUMMARY_COLUMNS
        .iter()
        .map(|(_, k)| match k {
            Kind::Int => Cell::Int(0),
            Kind::Float => Cell::Float(f64::NAN),
            Kind::Str => Cell::Str(String::new()),
            Kind::Bool => Cell::Bool(false),
        })
        .collect()
}

/// The summary cells of a run, in the order of [`table::SUMMARY_COLUMNS`]: NaN for the
/// figures of a run without a recorded row.
fn summary_cells(s: &chaindyn::sim::RunSummary, names: &[String; 2], policy_rows: [usize; 4], checks_failed: usize, real_time: f64) -> Vec<Cell> {
    if s.steps == 0 {
        return empty_summary();
    }
    let f = Cell::Float;
    let n = |k: usize| Cell::Int(k as i64);
    let name = |j: Option<String>| Cell::Str(j.unwrap_or_default());
    let arm_names = [names[0].as_str(), names[1].as_str()];
    let worst = |r: &chaindyn::sim::summary::LimitReport| (name(r.worst.as_ref().map(|w| w.label(&arm_names))), f(r.worst.as_ref().map_or(0.0, |w| w.excess)));
    let (pj, pe) = worst(&s.position_limit);
    let (vj, ve) = worst(&s.velocity_limit);
    vec![
        n(s.steps),
        f(s.final_time_s),
        f(s.max_pose_error_m),
        f(s.rms_pose_error_m),
        f(s.final_pose_error_m),
        f(s.max_orientation_error_deg),
        f(s.rms_orientation_error_deg),
        f(s.final_orientation_error_deg),
        f(s.max_eps_force_error_n),
        f(s.rms_eps_force_error_n),
        f(s.final_eps_force_error_n),
        f(s.max_eps_moment_error_nm),
        f(s.rms_eps_moment_error_nm),
        f(s.final_eps_moment_error_nm),
        f(s.max_eps_ref_force_n),
        f(s.max_closure_error_m),
        f(s.max_closure_error_rad),
        n(s.saturated_steps),
        name(s.saturated_joint.as_ref().map(|j| j.label(&arm_names))),
        n(s.position_limit.steps),
        pj,
        pe,
        n(s.velocity_limit.steps),
        vj,
        ve,
        f(s.grasps[0].min_margin),
        n(s.grasps[0].slip_steps),
        f(s.grasps[0].first_slip_s.unwrap_or(f64::NAN)),
        f(s.grasps[1].min_margin),
        n(s.grasps[1].slip_steps),
        f(s.grasps[1].first_slip_s.unwrap_or(f64::NAN)),
        n(policy_rows[1]),
        n(policy_rows[2]),
        n(policy_rows[3]),
        n(checks_failed),
        f(real_time),
    ]
}

/// Run the variants `indices` one after the other into rows (`logs`: the folder of their
/// logs, `<variant>.mcap`, kept as the sweep's `keep_logs` says); the variants interrupted
/// give no row. What a backend's task does with a chunk of the sweep.
pub fn run_chunk(plan: &SweepPlan, indices: &[usize], logs: Option<&Path>) -> Vec<Vec<Cell>> {
    indices.iter().map_while(|&i| if INTERRUPTED.load(Ordering::SeqCst) { None } else { Some(i) }).filter_map(|i| run_logged(plan, i, logs)).collect()
}

/// One variant with its log handled as `keep_logs` says: written to `<logs>/<i>.mcap.partial`,
/// renamed to `<i>.mcap` if kept, removed if not.
fn run_logged(plan: &SweepPlan, i: usize, logs: Option<&Path>) -> Option<Vec<Cell>> {
    let keep = plan.spec.keep_logs;
    let Some(dir) = logs.filter(|_| keep != KeepLogs::None) else { return plan.run_variant(i, None) };
    let log = dir.join(format!("{i}.mcap"));
    let partial = dir.join(format!("{i}.mcap.partial"));
    let row = plan.run_variant(i, Some(&partial));
    let kept = match &row {
        Some(r) => keep == KeepLogs::All || plan.status_of(r) != "ok",
        None => false,
    };
    if kept && partial.exists() {
        if let Err(e) = std::fs::rename(&partial, &log) {
            eprintln!("warning: cannot keep the log of variant {i}: {e}");
        }
    } else {
        let _ = std::fs::remove_file(&partial);
    }
    row
}

/// The output folder of a sweep: `sweep.toml` and `base.toml` (copies of the sweep file and
/// of its base scenario), `parts/` (append-only Parquet parts of finished rows),
/// `results.parquet` (every row, sorted by variant) and `runs/` (the kept logs).
pub struct SweepDir {
    /// The folder.
    pub path: PathBuf,
    columns: Columns,
    next_part: usize,
}

fn write_atomic(path: &Path, text: &str) -> Result<(), String> {
    let tmp = path.with_extension("toml.tmp");
    std::fs::write(&tmp, text).map_err(|e| format!("cannot write '{}': {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("cannot write '{}': {e}", path.display()))
}

impl SweepDir {
    /// Check `out` for `plan` without writing: absent (its parent an existing folder), or a
    /// folder holding this very sweep (same sweep file and base), or an empty folder.
    pub fn check(out: &Path, plan: &SweepPlan) -> Result<(), String> {
        let name = out.display();
        match std::fs::metadata(out) {
            Err(_) => {
                let parent = match out.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                    _ => PathBuf::from("."),
                };
                match std::fs::metadata(&parent) {
                    Ok(m) if m.is_dir() => Ok(()),
                    _ => Err(format!("--out '{name}': its parent '{}' is not an existing folder", parent.display())),
                }
            }
            Ok(m) if !m.is_dir() => Err(format!("--out '{name}': not a folder (a sweep writes a folder of results)")),
            Ok(_) => {
                let sweep = out.join("sweep.toml");
                if !sweep.exists() {
                    let empty = std::fs::read_dir(out).map_err(|e| format!("--out '{name}': {e}"))?.next().is_none();
                    return if empty { Ok(()) } else { Err(format!("--out '{name}': a folder that holds no sweep (no sweep.toml) and is not empty; choose another --out")) };
                }
                let same = |file: &str, text: &str| std::fs::read_to_string(out.join(file)).is_ok_and(|t| t == text);
                if !same("sweep.toml", &plan.text) {
                    return Err(format!("--out '{name}': holds another sweep (its sweep.toml differs from '{}'); choose another --out", plan.file));
                }
                if !same("base.toml", &plan.base_text) {
                    return Err(format!("--out '{name}': holds this sweep file run on another base scenario (its base.toml differs); choose another --out"));
                }
                Ok(())
            }
        }
    }

    /// Create (or reopen, after [`SweepDir::check`]) the folder of `plan`.
    pub fn open(out: &Path, plan: &SweepPlan) -> Result<SweepDir, String> {
        let mk = |p: &Path| std::fs::create_dir_all(p).map_err(|e| format!("cannot create '{}': {e}", p.display()));
        mk(out)?;
        mk(&out.join("parts"))?;
        if plan.spec.keep_logs != KeepLogs::None {
            mk(&out.join("runs"))?;
        }
        if !out.join("sweep.toml").exists() {
            write_atomic(&out.join("base.toml"), &plan.base_text)?;
            write_atomic(&out.join("sweep.toml"), &plan.text)?;
        }
        let mut dir = SweepDir { path: out.to_path_buf(), columns: plan.columns(), next_part: 0 };
        for (n, _) in dir.parts()? {
            dir.next_part = dir.next_part.max(n + 1);
        }
        Ok(dir)
    }

    /// The finished parts, numbered (`parts/part-000012.parquet`); unfinished ones (a killed
    /// write's `.tmp`) are removed.
    fn parts(&self) -> Result<Vec<(usize, PathBuf)>, String> {
        let dir = self.path.join("parts");
        let mut out = Vec::new();
        for e in std::fs::read_dir(&dir).map_err(|e| format!("cannot read '{}': {e}", dir.display()))? {
            let p = e.map_err(|e| e.to_string())?.path();
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if name.ends_with(".tmp") {
                let _ = std::fs::remove_file(&p);
            } else if let Some(n) = name.strip_prefix("part-").and_then(|r| r.strip_suffix(".parquet")).and_then(|n| n.parse().ok()) {
                out.push((n, p));
            }
        }
        out.sort();
        Ok(out)
    }

    /// Every row on disk: `results.parquet`'s and the parts', first of each variant kept.
    pub fn rows(&self) -> Result<Vec<Vec<Cell>>, String> {
        let mut rows = Vec::new();
        let results = self.path.join("results.parquet");
        if results.exists() {
            rows.extend(table::read(&results, &self.columns)?);
        }
        for (_, p) in self.parts()? {
            rows.extend(table::read(&p, &self.columns)?);
        }
        let mut seen = BTreeSet::new();
        rows.retain(|r| seen.insert(variant_of(r)));
        Ok(rows)
    }

    /// Append `rows` as a new part (written under a temporary name, then renamed).
    pub fn append(&mut self, rows: &[Vec<Cell>]) -> Result<(), String> {
        if rows.is_empty() {
            return Ok(());
        }
        let path = self.path.join("parts").join(format!("part-{:06}.parquet", self.next_part));
        let tmp = path.with_extension("parquet.tmp");
        table::write(&tmp, &self.columns, rows)?;
        std::fs::rename(&tmp, &path).map_err(|e| format!("cannot write '{}': {e}", path.display()))?;
        self.next_part += 1;
        Ok(())
    }

    /// Merge every row on disk into `results.parquet` (sorted by variant) and remove the
    /// parts; returns the rows.
    pub fn merge(&mut self) -> Result<Vec<Vec<Cell>>, String> {
        let mut rows = self.rows()?;
        rows.sort_by_key(|r| variant_of(r));
        let results = self.path.join("results.parquet");
        let tmp = self.path.join("results.parquet.tmp");
        table::write(&tmp, &self.columns, &rows)?;
        std::fs::rename(&tmp, &results).map_err(|e| format!("cannot write '{}': {e}", results.display()))?;
        for (_, p) in self.parts()? {
            let _ = std::fs::remove_file(p);
        }
        self.next_part = 0;
        Ok(rows)
    }
}

fn variant_of(row: &[Cell]) -> i64 {
    match row.first() {
        Some(Cell::Int(v)) => *v,
        _ => -1,
    }
}

/// Options of the local backend.
#[derive(Clone, Debug, Default)]
pub struct LocalOptions {
    /// Worker threads (default: the machine's available parallelism).
    pub threads: Option<usize>,
    /// No progress display and no summary line.
    pub quiet: bool,
}

/// What a finished (or interrupted) local sweep did.
#[derive(Clone, Debug)]
pub struct SweepDone {
    /// The rows' statuses counted.
    pub counts: Counts,
    /// Rows found done on disk when it started (a resumed sweep).
    pub resumed: usize,
    /// Whether SIGINT stopped it before every row was done (no `results.parquet` then).
    pub interrupted: bool,
    /// Its wall time (s), validation included.
    pub wall: f64,
}

/// Rows written as a part at most this often …
const PART_PERIOD: Duration = Duration::from_secs(1);
/// … or once this many are waiting.
const PART_ROWS: usize = 256;

/// The statuses of `rows` (rows of `plan`'s table) counted.
pub fn count(plan: &SweepPlan, rows: &[Vec<Cell>]) -> Counts {
    let mut c = Counts { rows: rows.len(), variants: plan.len(), ..Counts::default() };
    for r in rows {
        match plan.status_of(r).as_str() {
            "ok" => c.ok += 1,
            "diverged" => c.diverged += 1,
            "limit" => c.limit += 1,
            "slip" => c.slip += 1,
            _ => c.failed += 1,
        }
    }
    c
}

/// Run `plan` on this machine's cores into the folder `out`: check the folder, validate
/// every variant (nothing is written if one is bad), skip the rows already on disk, run the
/// rest on a work queue of threads writing parts as rows finish, and merge them into
/// `results.parquet`. SIGINT (and SIGTERM, SIGHUP) stops it: the finished rows stay on disk
/// and the same call later completes the table.
pub fn run_local(plan: &SweepPlan, out: &Path, opts: &LocalOptions) -> Result<SweepDone, String> {
    let start = Instant::now();
    let threads = opts.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    SweepDir::check(out, plan)?;
    crate::install_interrupt_handler();
    INTERRUPTED.store(false, Ordering::SeqCst);
    plan.validate(threads)?;
    let mut dir = SweepDir::open(out, plan)?;
    let done = dir.rows()?;
    let resumed = done.len();
    let finished: BTreeSet<i64> = done.iter().map(|r| variant_of(r)).collect();
    let todo: Vec<usize> = (0..plan.len()).filter(|i| !finished.contains(&(*i as i64))).collect();
    let mut counts = count(plan, &done);
    let logs = (plan.spec.keep_logs != KeepLogs::None).then(|| out.join("runs"));
    let bar = progress(plan.len(), resumed, opts.quiet);
    let lines = bar.is_none() && !opts.quiet && crate::progress_lines();
    let (tx, rx) = mpsc::channel::<Vec<Cell>>();
    let next = AtomicUsize::new(0);
    let mut write_error = None;
    std::thread::scope(|s| {
        for _ in 0..threads.min(todo.len()) {
            let tx = tx.clone();
            let (todo, next, logs) = (&todo, &next, logs.as_deref());
            s.spawn(move || loop {
                if INTERRUPTED.load(Ordering::SeqCst) {
                    break;
                }
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&i) = todo.get(k) else { break };
                match run_logged(plan, i, logs) {
                    Some(row) => {
                        if tx.send(row).is_err() {
                            break;
                        }
                    }
                    None => break,
                }
            });
        }
        drop(tx);
        let mut pending = Vec::new();
        let mut last = Instant::now();
        loop {
            let got = rx.recv_timeout(Duration::from_millis(200));
            let closed = matches!(got, Err(mpsc::RecvTimeoutError::Disconnected));
            if let Ok(row) = got {
                let c = count(plan, std::slice::from_ref(&row));
                counts.rows += 1;
                counts.ok += c.ok;
                counts.failed += c.failed;
                counts.diverged += c.diverged;
                counts.limit += c.limit;
                counts.slip += c.slip;
                pending.push(row);
                let bad = counts.failed + counts.diverged + counts.limit + counts.slip;
                if let Some(bar) = &bar {
                    bar.set_position(counts.rows as u64);
                    bar.set_message(format!("{bad} not ok"));
                } else if lines {
                    eprintln!("runs: {} of {}, {bad} not ok", counts.rows, plan.len());
                }
            }
            if write_error.is_none() && !pending.is_empty() && (closed || pending.len() >= PART_ROWS || last.elapsed() >= PART_PERIOD) {
                if let Err(e) = dir.append(&pending) {
                    // Stop the workers: nothing more could be kept.
                    write_error = Some(e);
                    INTERRUPTED.store(true, Ordering::SeqCst);
                }
                pending.clear();
                last = Instant::now();
            }
            if closed {
                break;
            }
        }
    });
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    if let Some(e) = write_error {
        return Err(e);
    }
    let interrupted = counts.rows < plan.len();
    if !interrupted {
        let rows = dir.merge()?;
        counts = count(plan, &rows);
        if rows.len() != plan.len() {
            return Err(format!("'{}': {} rows for {} variants", out.join("results.parquet").display(), rows.len(), plan.len()));
        }
    }
    Ok(SweepDone { counts, resumed, interrupted, wall: start.elapsed().as_secs_f64() })
}

fn progress(total: usize, done: usize, quiet: bool) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(total as u64);
    let style = indicatif::ProgressStyle::with_template("{spinner} [{bar:30}] {pos}/{len} runs, {msg}, {elapsed} elapsed, ETA {eta}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_position(done as u64);
    bar.reset_eta();
    bar.set_message("0 not ok");
    Some(bar)
}

/// `chaindyn sweep SWEEP.toml --out DIR`: the exit status (0 done, 130 interrupted) or the
/// one-line error.
pub fn command(path: &Path, out: &Path, opts: &LocalOptions) -> Result<i32, String> {
    let plan = SweepPlan::from_file(path)?;
    let done = run_local(&plan, out, opts)?;
    let c = &done.counts;
    if done.interrupted {
        eprintln!("interrupted: {} of {} rows done and kept in '{}'; run the same command again to finish", c.rows, c.variants, out.display());
        return Ok(130);
    }
    if !opts.quiet {
        let resumed = if done.resumed > 0 { format!(" ({} found done)", done.resumed) } else { String::new() };
        println!(
            "{} variants in {:.2} s{resumed}: {} ok, {} failed, {} diverged, {} stopped at a limit, {} at a lost grasp; results: {}",
            c.variants,
            done.wall,
            c.ok,
            c.failed,
            c.diverged,
            c.limit,
            c.slip,
            out.join("results.parquet").display()
        );
    }
    Ok(0)
}
