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

use crate::log::LogSink;
use crate::scenario::{self, Built};
use crate::run::{self, Outcome, Stop, Target};
use crate::terminal::{self, Bar, INTERRUPTED};
pub use spec::{KeepLogs, Mode};
use spec::{AxisKind, Base, Spec, Value};
use std::collections::BTreeSet;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};
pub use table::shown;
use table::{Cell, Columns, Kind, TableFormat};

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
    /// Rows with status `checks` (completed, but a check failed).
    pub checks: usize,
    /// Rows with status `failed`.
    pub failed: usize,
    /// Rows with status `diverged`.
    pub diverged: usize,
    /// Rows with status `limit`.
    pub limit: usize,
    /// Rows with status `slip` (stopped at a lost grasp by `simulation.on_slip = "stop"`).
    pub slip: usize,
    /// Rows with status `lost` (the frictional plant's object dropped out of the hands).
    pub lost: usize,
}

impl SweepPlan {
    /// Read a sweep file: a regular file of at most [`spec::MAX_SWEEP_BYTES`]; the base
    /// scenario is relative to its folder.
    pub fn from_file(path: &Path) -> Result<SweepPlan, String> {
        let text = chaindyn::model::read_text_file(path, "sweep file", spec::MAX_SWEEP_BYTES as u64).map_err(|e| scenario::one_line(&e.to_string()))?;
        let dir = path.parent().map(Path::to_path_buf).filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| PathBuf::from("."));
        SweepPlan::from_text(&text, &path.display().to_string(), &dir)
    }

    /// A sweep from its text; `file` names it in errors, `dir` is the folder a `base` path
    /// and an inline base's URDF paths are relative to.
    pub fn from_text(text: &str, file: &str, dir: &Path) -> Result<SweepPlan, String> {
        let err = |m: String| format!("{}: {}", scenario::one_line(file), scenario::one_line(&m));
        let spec = spec::parse(text).map_err(err)?;
        let (base_text, base_dir) = match &spec.base {
            Base::File(p) => {
                let path = dir.join(p);
                let text = crate::files::read_scenario(&path).map_err(|e| err(format!("base: {e}")))?;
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
        let err = |m: String| format!("{}: {}", scenario::one_line(file), scenario::one_line(&m));
        let spec = spec::parse(text).map_err(err)?;
        SweepPlan::with_base(spec, text, file, base_text.to_string(), dir.to_path_buf())
    }

    /// The folder the base scenario's relative paths (URDF files) are relative to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn with_base(spec: Spec, text: &str, file: &str, base_text: String, base_dir: PathBuf) -> Result<SweepPlan, String> {
        let err = |m: String| format!("{}: {}", scenario::one_line(file), scenario::one_line(&m));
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

    /// Build every variant (on `threads` threads, at most [`max_threads`]) and return the
    /// error of the first that fails to build, if any.
    pub fn validate(&self, threads: usize) -> Result<(), String> {
        self.check_variants(threads, false).map(|_| ())
    }

    /// [`SweepPlan::validate`]; with `signals`, `Ok(false)` if SIGINT, SIGTERM or SIGHUP
    /// stopped it: the workers check the flag before each variant, so that a stop takes
    /// effect within a variant's build.
    fn check_variants(&self, threads: usize, signals: bool) -> Result<bool, String> {
        let threads = worker_threads(Some(threads))?;
        let next = AtomicUsize::new(0);
        let first_bad = AtomicUsize::new(usize::MAX);
        let error = Mutex::new(None::<(usize, String)>);
        let spawn_error = std::thread::scope(|s| {
            for k in 0..threads.clamp(1, self.len().max(1)) {
                let work = || loop {
                    if signals && INTERRUPTED.load(Ordering::SeqCst) {
                        break;
                    }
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
                };
                if let Err(e) = std::thread::Builder::new().name(format!("validate-{k}")).spawn_scoped(s, work) {
                    // Stop the workers started: the validation cannot be what was asked.
                    next.store(usize::MAX / 2, Ordering::SeqCst);
                    return Some(spawn_failed(k, threads, &e));
                }
            }
            None
        });
        if let Some(e) = spawn_error {
            return Err(e);
        }
        match error.into_inner().unwrap_or_else(|p| p.into_inner()) {
            Some((_, e)) => Err(e),
            None => Ok(!(signals && INTERRUPTED.load(Ordering::SeqCst))),
        }
    }

    /// The table's columns: `variant`, one per axis (named by its key), the run's summary
    /// ([`table::summary_columns`]), `status`, `error`, `wall_time`.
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
        c.extend(table::summary_columns().iter().chain(table::TAIL_COLUMNS).map(|(n, k)| (n.to_string(), *k)));
        c
    }

    /// Run variant `i` as `chaindyn simulate` would (the same code, every step summarised),
    /// its log written to `log` if given, and return its row; `None` if the run was
    /// interrupted (SIGINT), which leaves no row. A run that fails, diverges or stops at a limit
    /// is a row with that status.
    pub fn run_variant(&self, i: usize, log: Option<&Path>) -> Option<Vec<Cell>> {
        self.run_into(i, log.map(Target::File)).0
    }

    /// [`SweepPlan::run_variant`] into a log target; also whether the run was refused or
    /// stopped by an error of its own (the log, if one was started, is then unfinished).
    fn run_into(&self, i: usize, log: Option<Target<'_>>) -> (Option<Vec<Cell>>, bool) {
        let start = Instant::now();
        let ran = self.load(i).and_then(|built| {
            let mut meta = run::metadata(&built.text, None);
            meta.insert("scenario_file".into(), format!("{} variant {i} ({})", self.file, self.describe(i)));
            let before = run::before_run(&built);
            run::run_dual_with(built, log, meta, true, before)
        });
        let errored = ran.is_err();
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
                    (Outcome::Interrupted, _) => return (None, false),
                    (Outcome::Done, _) if run.report.checks.passed() => ("ok", String::new()),
                    (Outcome::Done, _) => ("checks", String::new()),
                    (Outcome::Failed(e), Stop::Diverged) => ("diverged", e.clone()),
                    (Outcome::Failed(e), Stop::Limit) => ("limit", e.clone()),
                    (Outcome::Failed(e), Stop::Slip) => ("slip", e.clone()),
                    (Outcome::Failed(e), Stop::Lost) => ("lost", e.clone()),
                    (Outcome::Failed(e), Stop::Failed) => ("failed", e.clone()),
                };
                row.extend(summary_cells(&run.summary, &run.names, &run.report.checks, run.t_end / wall.max(1e-9)));
                status
            }
        };
        row.push(Cell::Str(status.to_string()));
        row.push(Cell::Str(scenario::one_line(&error)));
        row.push(Cell::Float(wall));
        (Some(row), errored)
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
    table::summary_columns()
        .iter()
        .map(|(_, k)| match k {
            Kind::Int => Cell::Int(0),
            Kind::Float => Cell::Float(f64::NAN),
            Kind::Str => Cell::Str(String::new()),
            Kind::Bool => Cell::Bool(false),
        })
        .collect()
}

/// The summary cells of a run, in the order of [`table::summary_columns`]: each field's value
/// (NaN for a missing figure, the empty string for a missing name), the joints' labels, then
/// the checks and the speed; NaN for the figures of a run without a recorded row.
fn summary_cells(s: &chaindyn::sim::RunSummary, names: &[String; 2], checks: &chaindyn::sim::CheckReport, real_time: f64) -> Vec<Cell> {
    use chaindyn::sim::schema::FieldValue;
    if s.steps == 0 {
        return empty_summary();
    }
    let arm_names = [names[0].as_str(), names[1].as_str()];
    let label = |name: &str| -> Option<String> {
        match name {
            "saturated_joint" => s.saturated_joint.as_ref().map(|j| j.label(&arm_names)),
            "position_limit_joint" => s.position_limit.worst.as_ref().map(|w| w.label(&arm_names)),
            _ => s.velocity_limit.worst.as_ref().map(|w| w.label(&arm_names)),
        }
    };
    let mut cells = Vec::with_capacity(table::summary_columns().len());
    for (f, v) in s.fields().iter().zip(s.values()) {
        if table::LEFT_OUT.iter().any(|(n, _)| *n == f.name) {
            continue;
        }
        if table::JOINT_LABELS.contains(&f.name) {
            cells.push(Cell::Str(label(f.name).unwrap_or_default()));
            continue;
        }
        cells.push(match v {
            FieldValue::Int(x) => Cell::Int(x as i64),
            FieldValue::OptInt(x) => Cell::Int(x.map_or(0, |x| x as i64)),
            FieldValue::Float(x) => Cell::Float(x),
            FieldValue::OptFloat(x) => Cell::Float(x.unwrap_or(f64::NAN)),
            FieldValue::Str(x) => Cell::Str(x.to_string()),
            FieldValue::OptStr(x) => Cell::Str(x.unwrap_or_default().to_string()),
        });
    }
    cells.extend([Cell::Int(checks.failed().count() as i64), Cell::Str(checks.failed_keys().join(",")), Cell::Float(real_time)]);
    cells
}

/// The worker threads a sweep may use: `threads` if given (the core's rule for a batch's pool,
/// [`chaindyn::batch::max_threads`], bounds it), else the available cores.
pub fn worker_threads(threads: Option<usize>) -> Result<usize, String> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match threads {
        None => Ok(cores),
        Some(0) => Err("threads: expected at least 1".to_string()),
        Some(k) => {
            let max = max_threads();
            if k > max {
                let e = chaindyn::batch::PoolError { threads: k, reason: chaindyn::batch::PoolFailure::TooMany { max } };
                return Err(format!("threads = {k}: {e}"));
            }
            Ok(k)
        }
    }
}

/// The most worker threads of a sweep: the core's bound on a batch's pool.
pub fn max_threads() -> usize {
    chaindyn::batch::max_threads()
}

fn spawn_failed(k: usize, threads: usize, e: &std::io::Error) -> String {
    format!("cannot start worker thread {} of {threads}: {e} (ask for fewer threads)", k + 1)
}

/// How a run's log file is created: the path of the unfinished log (`<variant>.mcap.partial`)
/// in, the open sink out. The default, [`create_log`], creates a new file exclusively.
pub type OpenLog = fn(&Path) -> std::io::Result<Box<dyn LogSink>>;

/// Create a run's log exclusively: a file left at `path` (a killed run's, or anything
/// planted there, a symbolic link included) is removed first, never written through.
pub fn create_log(path: &Path) -> std::io::Result<Box<dyn LogSink>> {
    remove_stale(path)?;
    Ok(Box::new(std::fs::OpenOptions::new().write(true).create_new(true).open(path)?))
}

/// Remove what is at `path` (a file or a symbolic link, not followed), if anything; a folder
/// there is an error.
fn remove_stale(path: &Path) -> std::io::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

/// A log sink that remembers whether a write to it failed (a full disk …).
struct Watched {
    sink: Box<dyn LogSink>,
    failed: Arc<AtomicBool>,
}

impl Watched {
    fn note<T>(&self, r: std::io::Result<T>) -> std::io::Result<T> {
        if r.is_err() {
            self.failed.store(true, Ordering::SeqCst);
        }
        r
    }
}

impl std::io::Write for Watched {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let r = self.sink.write(buf);
        self.note(r)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let r = self.sink.flush();
        self.note(r)
    }
}

impl std::io::Seek for Watched {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        let r = self.sink.seek(pos);
        self.note(r)
    }
}

/// How one variant of a chunk ended.
enum Ran {
    /// Its row.
    Row(Vec<Cell>),
    /// Interrupted: no row.
    Interrupted,
    /// Its log could not be written (the log is removed): the sweep stops with this error.
    LogFailed(String),
}

/// Run the variants `indices` one after the other into rows (`logs`: the folder of their
/// logs, `<variant>.mcap`, kept as the sweep's `keep_logs` says); the variants interrupted
/// give no row. What a backend's task does with a chunk of the sweep. A log that cannot be
/// written (a full disk) stops the chunk with its error; no log is left unfinished.
pub fn run_chunk(plan: &SweepPlan, indices: &[usize], logs: Option<&Path>) -> Result<Vec<Vec<Cell>>, String> {
    let mut rows = Vec::new();
    for &i in indices {
        if INTERRUPTED.load(Ordering::SeqCst) {
            break;
        }
        match run_logged(plan, i, logs, create_log) {
            Ran::Row(r) => rows.push(r),
            Ran::Interrupted => break,
            Ran::LogFailed(e) => return Err(e),
        }
    }
    Ok(rows)
}

/// One variant with its log handled as `keep_logs` says: written to `<logs>/<i>.mcap.partial`
/// (created by `open`), renamed to `<i>.mcap` if kept and finished, removed otherwise.
fn run_logged(plan: &SweepPlan, i: usize, logs: Option<&Path>, open: OpenLog) -> Ran {
    let keep = plan.spec.keep_logs;
    let Some(dir) = logs.filter(|_| keep != KeepLogs::None) else {
        return plan.run_variant(i, None).map_or(Ran::Interrupted, Ran::Row);
    };
    let log = dir.join(format!("{i}.mcap"));
    let partial = dir.join(format!("{i}.mcap.partial"));
    let sink = match open(&partial) {
        Ok(s) => s,
        Err(e) => return Ran::LogFailed(crate::log::write_error(&partial, &e)),
    };
    let failed = Arc::new(AtomicBool::new(false));
    let watched = Box::new(Watched { sink, failed: failed.clone() });
    let (row, errored) = plan.run_into(i, Some(Target::Sink(watched, &partial)));
    let write_failed = failed.load(Ordering::SeqCst);
    let kept = match &row {
        // An error of the run itself (a refused variant, a failed write) leaves the log
        // unfinished: it is never kept.
        Some(r) => !errored && (keep == KeepLogs::All || plan.status_of(r) != "ok"),
        None => false,
    };
    if kept {
        if let Err(e) = std::fs::rename(&partial, &log) {
            let _ = std::fs::remove_file(&partial);
            return Ran::LogFailed(format!("cannot keep the log of variant {i} as {}: {e}", shown(&log)));
        }
    } else {
        let _ = std::fs::remove_file(&partial);
    }
    match row {
        _ if write_failed => {
            let why = row.as_ref().map(|r| match &r[r.len() - 2] {
                Cell::Str(e) if !e.is_empty() => e.clone(),
                _ => String::new(),
            });
            Ran::LogFailed(match why {
                Some(e) if !e.is_empty() => format!("variant {i}: {e}"),
                _ => format!("variant {i}: cannot write its log {}", shown(&partial)),
            })
        }
        Some(r) => Ran::Row(r),
        None => Ran::Interrupted,
    }
}

/// The output folder of a sweep: `sweep.toml` and `base.toml` (copies of the sweep file and
/// of its base scenario), `parts/` (append-only Parquet parts of finished rows, each with its
/// content hash beside it, `part-000012.parquet.xxh3`), `results.parquet` (every row, sorted
/// by variant, and its hash `results.parquet.xxh3`), `runs/` (the kept logs) and `sweep.lock`.
///
/// One sweep at a time: opening the folder takes an advisory lock (`flock`) on `sweep.lock`,
/// held while the `SweepDir` lives and released by the system when the process ends, however
/// it ends; a second sweep into the folder is refused, naming the process that holds it.
/// A part or table whose content does not match its hash is reported (one warning line),
/// set aside as `….damaged`, and its variants are run again: nothing damaged is merged.
pub struct SweepDir {
    /// The folder.
    pub path: PathBuf,
    columns: Columns,
    next_part: usize,
    /// The most rows a table of this sweep holds: its variants.
    max_rows: usize,
    /// The locked `sweep.lock`; dropping it releases the folder.
    lock: Option<File>,
    /// How its tables are written and read.
    format: &'static dyn TableFormat,
}

/// The lock file of a sweep's folder.
pub const LOCK_FILE: &str = "sweep.lock";
/// The suffix of a table's content hash file.
const HASH_SUFFIX: &str = ".xxh3";

/// `path` with `suffix` appended to its file name.
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.as_os_str().to_os_string();
    name.push(suffix);
    PathBuf::from(name)
}

/// Write `bytes` to `path` through a temporary file created exclusively beside it (a file or
/// link left there is removed first, never followed), then renamed over `path`.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let tmp = with_suffix(path, ".tmp");
    remove_stale(&tmp).map_err(|e| format!("cannot remove {}: {e}", shown(&tmp)))?;
    table::write_new(&tmp, bytes)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot write {}: {e}", shown(path))
    })
}

/// A table with its content hash: the hash is written (atomically) first, then the table
/// (atomically), so that a table on disk always has the hash it was written with.
fn write_table(path: &Path, bytes: &[u8]) -> Result<(), String> {
    write_atomic(&with_suffix(path, HASH_SUFFIX), format!("{}\n", table::hash(bytes)).as_bytes())?;
    write_atomic(path, bytes)
}

/// Whether the table at `path` matches the hash beside it: `Ok(None)` if it does, else why
/// not. Reading it at all failing is an error.
fn verify(path: &Path) -> Result<Option<String>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", shown(path)))?;
    let want = match std::fs::read(with_suffix(path, HASH_SUFFIX)) {
        Ok(h) if h.len() <= 64 => String::from_utf8_lossy(&h).trim().to_string(),
        Ok(_) => return Ok(Some("its content hash file is not one".into())),
        Err(_) => return Ok(Some("it has no content hash beside it".into())),
    };
    Ok((table::hash(&bytes) != want).then(|| "its content does not match its hash".to_string()))
}

impl SweepDir {
    /// Check `out` for `plan` without writing: absent (its parent an existing folder), or a
    /// folder holding this very sweep (same sweep file and base), or an empty folder.
    pub fn check(out: &Path, plan: &SweepPlan) -> Result<(), String> {
        let name = shown(out);
        match std::fs::metadata(out) {
            Err(_) => {
                let parent = match out.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                    _ => PathBuf::from("."),
                };
                match std::fs::metadata(&parent) {
                    Ok(m) if m.is_dir() => Ok(()),
                    _ => Err(format!("--out {name}: its parent {} is not an existing folder", shown(&parent))),
                }
            }
            Ok(m) if !m.is_dir() => Err(format!("--out {name}: not a folder (a sweep writes a folder of results)")),
            Ok(_) => {
                let sweep = out.join("sweep.toml");
                if !sweep.exists() {
                    // A folder that only a sweep stopped at its start left (its lock file) is
                    // as good as empty.
                    let mut entries = std::fs::read_dir(out).map_err(|e| format!("--out {name}: {e}"))?;
                    let empty = entries.all(|e| e.is_ok_and(|e| e.file_name() == LOCK_FILE));
                    return if empty { Ok(()) } else { Err(format!("--out {name}: a folder that holds no sweep (no sweep.toml) and is not empty; choose another --out")) };
                }
                let same = |file: &str, text: &str| std::fs::read_to_string(out.join(file)).is_ok_and(|t| t == text);
                if !same("sweep.toml", &plan.text) {
                    return Err(format!("--out {name}: holds another sweep (its sweep.toml differs from '{}'); choose another --out", plan.file));
                }
                if !same("base.toml", &plan.base_text) {
                    return Err(format!("--out {name}: holds this sweep file run on another base scenario (its base.toml differs); choose another --out"));
                }
                Ok(())
            }
        }
    }

    /// Create (or reopen) the folder of `plan`, locked for this sweep: [`SweepDir::check`]ed
    /// again once the lock is held. Its tables are Parquet files of this crate's writer
    /// ([`table::PARQUET`]); [`SweepDir::open_with`] takes another format.
    pub fn open(out: &Path, plan: &SweepPlan) -> Result<SweepDir, String> {
        SweepDir::open_with(out, plan, &table::PARQUET)
    }

    /// [`SweepDir::open`] with its tables written and read by `format`.
    pub fn open_with(out: &Path, plan: &SweepPlan, format: &'static dyn TableFormat) -> Result<SweepDir, String> {
        SweepDir::check(out, plan)?;
        let mk = |p: &Path| std::fs::create_dir_all(p).map_err(|e| format!("cannot create {}: {e}", shown(p)));
        mk(out)?;
        let lock = lock(out)?;
        // Another sweep may have written the folder between the first check and the lock.
        SweepDir::check(out, plan)?;
        if !out.join("sweep.toml").exists() {
            write_atomic(&out.join("base.toml"), plan.base_text.as_bytes())?;
            write_atomic(&out.join("sweep.toml"), plan.text.as_bytes())?;
        }
        mk(&out.join("parts"))?;
        if plan.spec.keep_logs != KeepLogs::None {
            mk(&out.join("runs"))?;
        }
        let mut dir = SweepDir { path: out.to_path_buf(), columns: plan.columns(), next_part: 0, max_rows: plan.len(), lock: Some(lock), format };
        for (n, _) in dir.parts()? {
            dir.next_part = dir.next_part.max(n + 1);
        }
        Ok(dir)
    }

    /// Release the folder's lock (also done when the `SweepDir` is dropped); the folder is
    /// not used after.
    pub fn close(&mut self) {
        self.lock = None;
    }

    fn locked(&self) -> Result<(), String> {
        match self.lock {
            Some(_) => Ok(()),
            None => Err(format!("the sweep folder {} was closed", shown(&self.path))),
        }
    }

    /// The finished parts, numbered (`parts/part-000012.parquet`); unfinished ones (a killed
    /// write's `.tmp`) and hashes without their part are removed.
    fn parts(&self) -> Result<Vec<(usize, PathBuf)>, String> {
        let dir = self.path.join("parts");
        let mut out = Vec::new();
        let mut hashes = Vec::new();
        for e in std::fs::read_dir(&dir).map_err(|e| format!("cannot read {}: {e}", shown(&dir)))? {
            let p = e.map_err(|e| e.to_string())?.path();
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if name.ends_with(".tmp") {
                let _ = std::fs::remove_file(&p);
            } else if name.ends_with(HASH_SUFFIX) {
                hashes.push(p);
            } else if let Some(n) = name.strip_prefix("part-").and_then(|r| r.strip_suffix(".parquet")).and_then(|n| n.parse().ok()) {
                out.push((n, p));
            }
        }
        for h in hashes {
            let part = h.with_extension("");
            if !part.exists() && !with_suffix(&part, ".damaged").exists() {
                let _ = std::fs::remove_file(&h);
            }
        }
        out.sort();
        Ok(out)
    }

    /// The rows of the table at `path`, if it is sound: a table whose content does not match
    /// its hash, or that does not read as this sweep's, is reported on stderr (one line), set
    /// aside as `<name>.damaged` and gives no row (its variants are run again).
    fn sound_rows(&self, path: &Path) -> Result<Vec<Vec<Cell>>, String> {
        let why = match verify(path)? {
            None => match self.format.read(path, Some(&self.columns), self.max_rows) {
                Ok((_, rows)) => match rows.iter().map(|r| variant_of(r)).find(|v| *v < 0 || *v as u64 >= self.max_rows as u64) {
                    None => return Ok(rows),
                    Some(v) => format!("it holds a row of variant {v}, not one of this sweep's {}", self.max_rows),
                },
                Err(e) => e,
            },
            Some(why) => why,
        };
        let aside = with_suffix(path, ".damaged");
        std::fs::rename(path, &aside).map_err(|e| format!("cannot set aside the damaged {}: {e}", shown(path)))?;
        eprintln!("warning: {} is damaged ({why}); set aside as {}, its variants will be run again", shown(path), shown(&aside));
        Ok(Vec::new())
    }

    /// Every row on disk: `results.parquet`'s and the parts', first of each variant kept;
    /// damaged tables are set aside ([`SweepDir`]).
    pub fn rows(&self) -> Result<Vec<Vec<Cell>>, String> {
        self.locked()?;
        let mut rows = Vec::new();
        let results = self.path.join("results.parquet");
        if results.exists() {
            rows.extend(self.sound_rows(&results)?);
        }
        for (_, p) in self.parts()? {
            rows.extend(self.sound_rows(&p)?);
        }
        let mut seen = BTreeSet::new();
        rows.retain(|r| seen.insert(variant_of(r)));
        Ok(rows)
    }

    /// Append `rows` as a new part, with its content hash (each written under a temporary
    /// name, then renamed).
    pub fn append(&mut self, rows: &[Vec<Cell>]) -> Result<(), String> {
        self.locked()?;
        if rows.is_empty() {
            return Ok(());
        }
        let path = self.path.join("parts").join(format!("part-{:06}.parquet", self.next_part));
        table::check_rows(&path, &self.columns, rows)?;
        write_table(&path, &self.format.encode(&path, &self.columns, rows)?)?;
        self.next_part += 1;
        Ok(())
    }

    /// Merge every row on disk into `results.parquet` (sorted by variant) and remove the
    /// parts; returns the rows.
    pub fn merge(&mut self) -> Result<Vec<Vec<Cell>>, String> {
        let mut rows = self.rows()?;
        rows.sort_by_key(|r| variant_of(r));
        let results = self.path.join("results.parquet");
        table::check_rows(&results, &self.columns, &rows)?;
        write_table(&results, &self.format.encode(&results, &self.columns, &rows)?)?;
        for (_, p) in self.parts()? {
            let _ = std::fs::remove_file(&p);
            let _ = std::fs::remove_file(with_suffix(&p, HASH_SUFFIX));
        }
        self.next_part = 0;
        Ok(rows)
    }
}

/// Take the folder's lock: `sweep.lock` opened (created if need be, never through a symbolic
/// link) and locked exclusively without waiting; it then holds this process's id, which a
/// refused sweep names.
fn lock(out: &Path) -> Result<File, String> {
    use std::io::{Read, Seek, Write};
    let path = out.join(LOCK_FILE);
    let mut opts = std::fs::OpenOptions::new();
    opts.read(true).write(true).create(true).truncate(false);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // O_NOFOLLOW: a symbolic link planted there is refused, not followed.
        opts.custom_flags(libc::O_NOFOLLOW);
    }
    let mut file = opts.open(&path).map_err(|e| format!("cannot open the lock file {}: {e}", shown(&path)))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut pid = String::new();
            let _ = (&mut file).take(32).read_to_string(&mut pid);
            let pid = pid.trim();
            let by = if !pid.is_empty() && pid.chars().all(|c| c.is_ascii_digit()) { format!(" (pid {pid})") } else { String::new() };
            return Err(format!("--out {} is in use by another sweep{by}; wait for it to end, or choose another --out", shown(out)));
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(format!("cannot lock {}: {e}", shown(&path))),
    }
    let written = file.set_len(0).and_then(|_| file.seek(std::io::SeekFrom::Start(0))).and_then(|_| writeln!(file, "{}", std::process::id())).and_then(|_| file.flush());
    written.map_err(|e| format!("cannot write the lock file {}: {e}", shown(&path)))?;
    Ok(file)
}

fn variant_of(row: &[Cell]) -> i64 {
    match row.first() {
        Some(Cell::Int(v)) => *v,
        _ => -1,
    }
}

/// Options of the local backend.
#[derive(Clone, Debug)]
pub struct LocalOptions {
    /// Worker threads (default: the machine's available parallelism; at most
    /// [`max_threads`]).
    pub threads: Option<usize>,
    /// No progress display and no summary line.
    pub quiet: bool,
    /// How the runs' logs are created (default: [`create_log`]); for tests of failing writes.
    pub open_log: Option<OpenLog>,
    /// How the tables are written and read (default: [`table::PARQUET`]).
    pub format: &'static dyn TableFormat,
}

impl Default for LocalOptions {
    fn default() -> Self {
        LocalOptions { threads: None, quiet: false, open_log: None, format: &table::PARQUET }
    }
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
    /// Whether it was stopped while its variants were being validated: nothing was written.
    pub before_start: bool,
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
            "checks" => c.checks += 1,
            "diverged" => c.diverged += 1,
            "limit" => c.limit += 1,
            "slip" => c.slip += 1,
            "lost" => c.lost += 1,
            _ => c.failed += 1,
        }
    }
    c
}

/// What a worker of [`run_local`] hands to the writer.
enum Msg {
    Row(Vec<Cell>),
    Failed(String),
}

/// Run `plan` on this machine's cores into the folder `out`: check the folder, validate
/// every variant (nothing is written if one is bad), lock the folder, skip the rows already
/// on disk, run the rest on a work queue of threads writing parts as rows finish, and merge
/// them into `results.parquet`. SIGINT (and SIGTERM, SIGHUP) stops it, during the validation
/// too: the finished rows stay on disk and the same call later completes the table.
pub fn run_local(plan: &SweepPlan, out: &Path, opts: &LocalOptions) -> Result<SweepDone, String> {
    let start = Instant::now();
    let threads = worker_threads(opts.threads)?;
    SweepDir::check(out, plan)?;
    terminal::install_interrupt_handler();
    INTERRUPTED.store(false, Ordering::SeqCst);
    if !plan.check_variants(threads, true)? {
        let counts = Counts { variants: plan.len(), ..Counts::default() };
        return Ok(SweepDone { counts, resumed: 0, interrupted: true, before_start: true, wall: start.elapsed().as_secs_f64() });
    }
    let mut dir = SweepDir::open_with(out, plan, opts.format)?;
    let done = dir.rows()?;
    let resumed = done.len();
    let finished: BTreeSet<i64> = done.iter().map(|r| variant_of(r)).collect();
    let todo: Vec<usize> = (0..plan.len()).filter(|i| !finished.contains(&(*i as i64))).collect();
    let mut counts = count(plan, &done);
    let logs = (plan.spec.keep_logs != KeepLogs::None).then(|| out.join("runs"));
    let open_log = opts.open_log.unwrap_or(create_log);
    let bar = Bar::sweep(plan.len(), resumed, opts.quiet);
    let lines = bar.is_none() && !opts.quiet && terminal::progress_lines();
    let (tx, rx) = mpsc::channel::<Msg>();
    let next = AtomicUsize::new(0);
    // Set to stop the workers (an error), apart from the interruption.
    let stop = AtomicBool::new(false);
    let mut error = None;
    std::thread::scope(|s| {
        for k in 0..threads.min(todo.len()) {
            let tx = tx.clone();
            let (todo, next, logs, stop) = (&todo, &next, logs.as_deref(), &stop);
            let work = move || loop {
                if INTERRUPTED.load(Ordering::SeqCst) || stop.load(Ordering::SeqCst) {
                    break;
                }
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&i) = todo.get(k) else { break };
                let msg = match run_logged(plan, i, logs, open_log) {
                    Ran::Row(row) => Msg::Row(row),
                    Ran::Interrupted => break,
                    Ran::LogFailed(e) => Msg::Failed(e),
                };
                if tx.send(msg).is_err() {
                    break;
                }
            };
            if let Err(e) = std::thread::Builder::new().name(format!("sweep-{k}")).spawn_scoped(s, work) {
                stop.store(true, Ordering::SeqCst);
                error = Some(spawn_failed(k, threads.min(todo.len()), &e));
                break;
            }
        }
        drop(tx);
        let mut pending = Vec::new();
        let mut last = Instant::now();
        loop {
            let got = rx.recv_timeout(Duration::from_millis(200));
            let closed = matches!(got, Err(mpsc::RecvTimeoutError::Disconnected));
            match got {
                Ok(Msg::Row(row)) => {
                    let c = count(plan, std::slice::from_ref(&row));
                    counts.rows += 1;
                    counts.ok += c.ok;
                    counts.failed += c.failed;
                    counts.diverged += c.diverged;
                    counts.limit += c.limit;
                    counts.slip += c.slip;
                    counts.lost += c.lost;
                    pending.push(row);
                    let bad = counts.failed + counts.diverged + counts.limit + counts.slip + counts.lost;
                    if let Some(bar) = &bar {
                        bar.show(counts.rows as u64, format!("{bad} not ok"));
                    } else if lines {
                        eprintln!("runs: {} of {}, {bad} not ok", counts.rows, plan.len());
                    }
                }
                Ok(Msg::Failed(e)) => {
                    // Stop the workers; the rows finished are still written.
                    stop.store(true, Ordering::SeqCst);
                    error.get_or_insert(e);
                }
                Err(_) => {}
            }
            if !pending.is_empty() && (closed || pending.len() >= PART_ROWS || last.elapsed() >= PART_PERIOD) {
                if let Err(e) = dir.append(&pending) {
                    // Stop the workers: nothing more could be kept.
                    stop.store(true, Ordering::SeqCst);
                    counts.rows -= pending.len();
                    error = Some(e);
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
        bar.finish();
    }
    if let Some(e) = error {
        return Err(e);
    }
    let interrupted = counts.rows < plan.len();
    if !interrupted {
        let rows = dir.merge()?;
        counts = count(plan, &rows);
        if rows.len() != plan.len() {
            return Err(format!("{}: {} rows for {} variants", shown(&out.join("results.parquet")), rows.len(), plan.len()));
        }
    }
    Ok(SweepDone { counts, resumed, interrupted, before_start: false, wall: start.elapsed().as_secs_f64() })
}

/// `chaindyn sweep SWEEP.toml --out DIR`: the exit status (0 done, 130 interrupted) or the
/// one-line error.
pub fn command(path: &Path, out: &Path, opts: &LocalOptions) -> Result<i32, String> {
    let plan = SweepPlan::from_file(path)?;
    let done = run_local(&plan, out, opts)?;
    let c = &done.counts;
    if done.before_start {
        eprintln!("interrupted while the variants were being validated; nothing was written");
        return Ok(130);
    }
    if done.interrupted {
        eprintln!("interrupted: {} of {} rows done and kept in {}; run the same command again to finish", c.rows, c.variants, shown(out));
        return Ok(130);
    }
    if !opts.quiet {
        let resumed = if done.resumed > 0 { format!(" ({} found done)", done.resumed) } else { String::new() };
        println!(
            "{} variants in {:.2} s{resumed}: {} ok, {} checks, {} failed, {} diverged, {} stopped at a limit, {} at a lost grasp, {} dropped; results: {}",
            c.variants,
            done.wall,
            c.ok,
            c.checks,
            c.failed,
            c.diverged,
            c.limit,
            c.slip,
            c.lost,
            scenario::one_line(&out.join("results.parquet").display().to_string())
        );
    }
    Ok(0)
}
