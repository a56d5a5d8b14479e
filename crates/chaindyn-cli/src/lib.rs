//! chaindyn's command-line simulator: `chaindyn simulate [SCENARIO.toml] --out run.mcap`.
//!
//! Kept out of the core crate so that `cargo add chaindyn` users compile no CLI or logging
//! dependencies. The Python package exposes [`main`] as its `chaindyn` console command.
#![forbid(unsafe_code)]

pub mod contact_log;
pub mod contact_scenario;
pub mod log;
pub mod pipe;
pub mod reach;
pub mod read;
pub mod resolve;
pub mod scenario;
pub mod sweep;

use chaindyn::sim::summary::{ContactRunTally, RunTally};
use chaindyn::sim::{CheckReport, CheckResult, ContactRunSummary, RunSummary, SimOptions, Simulation};
use clap::{Parser, Subcommand};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(name = "chaindyn", version, about = "Dynamics, simulation and control of robot arms that share a load or touch the world")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario (the embedded default without one) and write an MCAP log.
    Simulate {
        /// Scenario file (TOML); see examples/ and the README.
        scenario: Option<PathBuf>,
        /// Output MCAP file.
        #[arg(short, long, default_value = "run.mcap")]
        out: PathBuf,
        /// No progress display and no summary; `warning:` and `error:` lines are still printed.
        #[arg(short, long)]
        quiet: bool,
        /// Exit with status 3 when the run fails a check (every `warning:` line is a failed
        /// check; the scenario's `[checks]` table sets the bounds or switches checks off), once
        /// the log is complete.
        #[arg(long)]
        strict: bool,
    },
    /// Run every variant of a sweep file (a base scenario and axes of values) on this
    /// machine's cores, one row of figures per variant in DIR/results.parquet. Run again with
    /// the same --out to finish an interrupted sweep.
    Sweep {
        /// Sweep file (TOML); see examples/sweeps/mass.toml and the README.
        sweep: PathBuf,
        /// Output folder (created): results.parquet, sweep.toml, base.toml, parts/, runs/.
        #[arg(short, long)]
        out: PathBuf,
        /// Worker threads (default: the machine's cores).
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
        threads: Option<u16>,
        /// No progress display and no summary line.
        #[arg(short, long)]
        quiet: bool,
        /// Run on a Ray cluster instead (the Python package's `chaindyn` command, with the
        /// `ray` extra): no ADDRESS starts a local cluster, `auto` joins the running one,
        /// HOST:PORT the one there (given up after 30 s without an answer;
        /// CHAINDYN_RAY_CONNECT_TIMEOUT sets the seconds).
        #[arg(long, num_args = 0..=1, default_missing_value = "", value_name = "ADDRESS", conflicts_with = "threads")]
        ray: Option<String>,
        /// With --ray: variants per Ray task (default: about four tasks per CPU).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..), requires = "ray")]
        chunk: Option<u32>,
        /// With --ray: print the whole Python traceback of a failure, not only its one line.
        #[arg(short, long, requires = "ray")]
        verbose: bool,
    },
    /// Print the embedded default scenario (a starting point for your own).
    DefaultScenario,
    /// Print SCENARIO with every start configuration that it has solved by inverse kinematics
    /// (from `object.pose`, or a contact scenario's `robot.start_pose`) written in as `q0`, to
    /// freeze it: comments and layout kept, each number exact. The result runs as the original,
    /// message for message. A scenario that solves nothing is printed unchanged.
    Resolve {
        /// Scenario file (TOML).
        scenario: PathBuf,
    },
    /// Turn an unfinished log (a killed run's `.partial`) into a finished, indexed MCAP file
    /// holding every message of its complete chunks.
    Recover {
        /// The unfinished log, e.g. `run.mcap.partial`.
        partial: PathBuf,
        /// Output MCAP file (default: the input without `.partial`, else `<input>.recovered.mcap`).
        #[arg(short, long)]
        out: Option<PathBuf>,
    },
    /// PNG plots of a log (joints against their limits, errors, wrenches, 3-D snapshots). The
    /// plots are drawn by the Python package with matplotlib: this binary only says so; the
    /// `chaindyn` command that `pip install '.[plot]'` installs runs them.
    Plot {
        /// The log (an MCAP file written by `chaindyn simulate`).
        log: PathBuf,
        /// Folder for the PNGs (default `<log stem>_plots/` beside the log).
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// Comma-separated times (s) of the 3-D snapshots.
        #[arg(long)]
        times: Option<String>,
    },
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// SIGINT, SIGTERM and SIGHUP (ctrlc's `termination` feature) all stop a run gracefully: the
/// log is finished and renamed, exit 130.
fn install_interrupt_handler() {
    static INSTALLED: AtomicBool = AtomicBool::new(false);
    if !INSTALLED.swap(true, Ordering::SeqCst) {
        // Failing to install (another handler owns the signals) only loses the graceful stop.
        let _ = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst));
    }
}

/// Largest scenario file read (bytes): a scenario is a few kilobytes.
pub const MAX_SCENARIO_BYTES: u64 = 16 << 20;

/// What a path that is not a regular file is, for errors: "a directory", "a FIFO (named
/// pipe)", … (the core's [`chaindyn::model::special_kind`]).
pub(crate) fn kind_of(ft: &std::fs::FileType) -> &'static str {
    chaindyn::model::special_kind(*ft).map(chaindyn::error::FileKind::noun).unwrap_or("a regular file")
}

/// Read a scenario file with the core's bounded reader: a regular file (directories,
/// devices, FIFOs and sockets are refused by name, before and after opening) of at most
/// [`MAX_SCENARIO_BYTES`], as UTF-8.
pub fn read_scenario(path: &Path) -> Result<String, String> {
    chaindyn::model::read_text_file(path, "scenario file", MAX_SCENARIO_BYTES).map_err(|e| e.to_string())
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    false
}

/// Check an output path before anything runs: not ending in a separator, in an existing
/// directory, and — where it or the temporary file `tmp` exists — a regular file that is none
/// of `inputs` (for a run: the scenario and the URDF files it names, `inputs_are` says so in
/// the error). Nothing is written.
pub fn check_output(out: &Path, tmp: &Path, inputs: &[PathBuf], inputs_are: &str) -> Result<(), String> {
    let name = out.display();
    let text = out.as_os_str().to_string_lossy();
    if text.is_empty() {
        return Err("--out: an empty path".to_string());
    }
    if text.ends_with('/') || text.ends_with(std::path::MAIN_SEPARATOR) || out.file_name().is_none() {
        return Err(format!("--out '{name}': a directory path, not a file name"));
    }
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    match std::fs::metadata(&parent) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(format!("--out '{name}': '{}' is not a directory", parent.display())),
        Err(e) => return Err(format!("--out '{name}': cannot use the directory '{}': {e}", parent.display())),
    }
    // The same file by device and inode (any path, symbolic or hard link), or by canonical path.
    let inputs: Vec<(std::fs::Metadata, Option<PathBuf>)> = inputs.iter().filter_map(|p| Some((std::fs::metadata(p).ok()?, std::fs::canonicalize(p).ok()))).collect();
    // The temporary log is created in place: a symbolic link there would have its target
    // overwritten (and then be moved onto `out`).
    if std::fs::symlink_metadata(tmp).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(format!("the temporary log '{}' is a symbolic link; remove it or choose another output", tmp.display()));
    }
    for (path, what) in [(out, "--out"), (tmp, "the temporary log")] {
        let Ok(meta) = std::fs::metadata(path) else { continue };
        if !meta.is_file() {
            return Err(format!("{what} '{}' is {}, not a log file", path.display(), kind_of(&meta.file_type())));
        }
        let canonical = std::fs::canonicalize(path).ok();
        if inputs.iter().any(|(m, c)| same_file(m, &meta) || (c.is_some() && *c == canonical)) {
            return Err(format!("{what} '{}' is {inputs_are}; choose another output", path.display()));
        }
    }
    Ok(())
}

/// The files a scenario reads: every string under a `urdf` key, relative to `dir`.
fn urdf_paths(text: &str, dir: &Path) -> Vec<PathBuf> {
    fn walk(v: &toml::Value, dir: &Path, out: &mut Vec<PathBuf>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    match x {
                        toml::Value::String(s) if k == "urdf" => out.push(dir.join(s)),
                        _ => walk(x, dir, out),
                    }
                }
            }
            toml::Value::Array(a) => a.iter().for_each(|x| walk(x, dir, out)),
            _ => {}
        }
    }
    let mut out = Vec::new();
    if let Ok(t) = toml::from_str::<toml::Table>(text) {
        walk(&toml::Value::Table(t), dir, &mut out);
    }
    out
}

/// The options of `chaindyn sweep … --ray`, which the Python package's `chaindyn` command runs
/// on its Ray backend, as this binary's parser reads them (one parser for both).
#[derive(Clone, Debug, PartialEq)]
pub struct RaySweepArgs {
    pub sweep: PathBuf,
    pub out: PathBuf,
    /// `""`: start a local cluster.
    pub address: String,
    pub chunk: Option<u32>,
    pub quiet: bool,
    pub verbose: bool,
}

/// Parse the command line `args` (including the program name): `Ok(Some(..))` for a `sweep`
/// with `--ray`, `Ok(None)` for any other command line that parses (for [`main`] to run), and
/// `Err((exit code, text))` for a usage error, `--help` or `--version`: the text to print
/// (on stderr for a non-zero code) and the code to exit with.
pub fn ray_sweep_args<I, T>(args: I) -> Result<Option<RaySweepArgs>, (i32, String)>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    match Cli::try_parse_from(args) {
        Ok(Cli { command: Command::Sweep { sweep, out, quiet, ray: Some(address), chunk, verbose, .. } }) => Ok(Some(RaySweepArgs { sweep, out, address, chunk, quiet, verbose })),
        Ok(_) => Ok(None),
        Err(e) => Err((if e.use_stderr() { 2 } else { 0 }, e.render().to_string())),
    }
}

/// Run the command line `args` (including the program name); returns the exit code.
pub fn main<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match cli.command {
        Command::DefaultScenario => {
            print!("{}", scenario::DEFAULT_SCENARIO);
            0
        }
        Command::Resolve { scenario } => match resolve_command(&scenario) {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("error: {e}");
                1
            }
        },
        Command::Simulate { scenario, out, quiet, strict } => match simulate(scenario.as_deref(), &out, quiet, strict) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e}");
                1
            }
        },
        Command::Sweep { ray: Some(_), .. } => {
            eprintln!("error: --ray: the Ray backend runs from the Python package's `chaindyn` command (pip install 'chaindyn[ray]'), or chaindyn.sweep(..., backend=\"ray\"); this binary runs sweeps on the local cores");
            2
        }
        Command::Sweep { sweep: file, out, threads, quiet, .. } => match sweep::command(&file, &out, &sweep::LocalOptions { threads: threads.map(usize::from), quiet, ..Default::default() }) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e}");
                1
            }
        },
        Command::Recover { partial, out } => match recover(&partial, out.as_deref()) {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("error: {e}");
                1
            }
        },
        Command::Plot { .. } => {
            eprintln!("error: plots are drawn by chaindyn's Python package (matplotlib): `pip install '.[plot]'`, then `chaindyn plot LOG` with the command it installs, or `python -m chaindyn.plot LOG`");
            2
        }
    }
}

/// `chaindyn recover`: the finished file beside the unfinished one.
fn recover(partial: &Path, out: Option<&Path>) -> Result<(), String> {
    let out = match out {
        Some(o) => o.to_path_buf(),
        None => match partial.to_str().and_then(|s| s.strip_suffix(".partial")) {
            Some(stem) if !stem.is_empty() && !stem.ends_with('/') => PathBuf::from(stem),
            _ => {
                let mut name = partial.as_os_str().to_os_string();
                name.push(".recovered.mcap");
                PathBuf::from(name)
            }
        },
    };
    let meta = std::fs::metadata(partial).map_err(|e| format!("cannot read '{}': {e}", partial.display()))?;
    if !meta.is_file() {
        return Err(format!("'{}' is {}, not a log file", partial.display(), kind_of(&meta.file_type())));
    }
    let mut tmp = out.as_os_str().to_os_string();
    tmp.push(".recovering");
    let tmp = PathBuf::from(tmp);
    check_output(&out, &tmp, &[partial.to_path_buf()], "the log being recovered")?;
    let done = read::recover(partial, &tmp);
    let done = match done {
        Ok(d) => d,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    std::fs::rename(&tmp, &out).map_err(|e| format!("cannot move the log to '{}': {e}", out.display()))?;
    let until = done.last_time.map(|t| format!(" up to t = {t:.3} s")).unwrap_or_default();
    let state = if done.truncated.is_some() { "recovered" } else { "copied (the input was complete)" };
    let why = done.truncated.map(|w| format!(" (the input stops there: {w})")).unwrap_or_default();
    println!("{state} {} messages{until} from '{}' into '{}'{why}", done.messages, partial.display(), out.display());
    Ok(())
}

fn partial_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    out.with_file_name(name)
}

/// A contact scenario has a `[robot]` table; a two-arm scenario has `[[arm]]` tables.
pub fn is_contact_scenario(text: &str) -> bool {
    toml::from_str::<toml::Table>(text).map(|t| t.contains_key("robot")).unwrap_or(false)
}

fn metadata(text: &str, scenario_path: Option<&Path>) -> BTreeMap<String, String> {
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

/// Progress on a terminal: simulated time, steps per second, ETA.
fn progress(steps: usize, quiet: bool) -> Option<indicatif::ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(steps as u64);
    let style = indicatif::ProgressStyle::with_template("{spinner} t = {msg} [{bar:30}] {rate}, ETA {eta}")
        .map(|s| s.with_key("rate", |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = w.write_str(&rate_text(state.per_sec()));
        }))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    Some(bar)
}

/// A step rate as the progress line shows it: whole steps per second with thousands separators
/// (`63,847 steps/s`).
fn rate_text(per_sec: f64) -> String {
    if !per_sec.is_finite() || per_sec < 0.0 {
        return "— steps/s".to_string();
    }
    let digits = format!("{:.0}", per_sec);
    let mut out = String::with_capacity(digits.len() + digits.len() / 3 + 8);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out.push_str(" steps/s");
    out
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

fn simulate(scenario_path: Option<&Path>, out: &Path, quiet: bool, strict: bool) -> Result<i32, String> {
    let (text, file, dir) = match scenario_path {
        Some(p) => (read_scenario(p)?, p.display().to_string(), p.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."))),
        None => (scenario::DEFAULT_SCENARIO.to_string(), "<default scenario>".to_string(), PathBuf::from(".")),
    };
    let mut inputs: Vec<PathBuf> = scenario_path.map(Path::to_path_buf).into_iter().collect();
    inputs.extend(urdf_paths(&text, &dir));
    check_output(out, &partial_path(out), &inputs, "an input of the run (the scenario or a URDF it names)")?;
    install_interrupt_handler();
    INTERRUPTED.store(false, Ordering::SeqCst);
    let tmp = partial_path(out);
    let wall = Instant::now();
    let ran = run_scenario(&text, &file, &dir, Target::File(&tmp), metadata(&text, scenario_path), quiet, true);
    let (outcome, report, t_end) = match ran {
        Ok(r) => r,
        Err(e) => {
            // A failed write (a full disk …) or a refused scenario: no log is left behind.
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    let wall = wall.elapsed().as_secs_f64();
    std::fs::rename(&tmp, out).map_err(|e| format!("cannot move the log to '{}': {e}", out.display()))?;
    if !quiet {
        // A closed stdout (`| head`) loses the summary, not the run's exit status.
        use std::io::Write;
        let mut stdout = std::io::stdout().lock();
        let _ = writeln!(stdout, "simulated {t_end:.3} s in {wall:.2} s ({} real time); log: {}", real_time(t_end, wall), out.display());
        for line in &report.lines {
            let _ = writeln!(stdout, "  {line}");
        }
    }
    // Every failed check is a warning, whatever --quiet says; those made before the run were
    // printed then.
    for r in report.checks.results.iter().skip(report.before).filter(|r| !r.passed) {
        for m in &r.messages {
            eprintln!("warning: {m}");
        }
    }
    match outcome {
        Outcome::Done if strict && !report.checks.passed() => {
            let c = &report.checks;
            eprintln!("error: {} of {} checks failed ({}) (--strict); the log is complete", c.failed().count(), c.evaluated(), c.failed_keys().join(", "));
            Ok(EXIT_CHECK_FAILED)
        }
        Outcome::Done => Ok(0),
        Outcome::Failed(e) => {
            eprintln!("error: {e} (the log holds every step up to it)");
            Ok(1)
        }
        Outcome::Interrupted => {
            eprintln!("interrupted at t = {t_end:.3} s; the log holds every step up to it");
            Ok(130)
        }
    }
}

/// `chaindyn resolve SCENARIO`: the resolved text on stdout; a note on stderr when nothing
/// was solved.
fn resolve_command(path: &Path) -> Result<(), String> {
    let text = read_scenario(path)?;
    let file = path.display().to_string();
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    let resolved = resolve::resolve(&text, &file, &dir).map_err(|e| e.to_string())?;
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    stdout.write_all(resolved.text.as_bytes()).and_then(|_| stdout.flush()).map_err(|e| format!("cannot write the resolved scenario: {e}"))?;
    if resolved.tables.is_empty() {
        eprintln!("note: {}: no start configuration is solved in this scenario (no object.pose or robot.start_pose); printed unchanged", scenario::one_line(&file));
    }
    Ok(())
}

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

/// `12×` / `0.52×` / `—`: simulated over wall-clock time.
fn real_time(simulated: f64, wall: f64) -> String {
    let f = simulated / wall.max(1e-9);
    if !f.is_finite() {
        "—".to_string()
    } else if f >= 10.0 {
        format!("{f:.0}×")
    } else {
        format!("{f:.2}×")
    }
}

/// Load and run a scenario; `warnings`: print the failed pre-run checks before it runs
/// (whatever `quiet` says).
fn run_scenario(text: &str, file: &str, dir: &Path, target: Target<'_>, meta: BTreeMap<String, String>, quiet: bool, warnings: bool) -> Result<(Outcome, Report, f64), String> {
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

/// Set `CHAINDYN_PROGRESS_LINES=1` for plain `t = … s` progress lines on stderr when it is
/// not a terminal (scripts and tests that watch a run).
fn progress_lines() -> bool {
    std::env::var_os("CHAINDYN_PROGRESS_LINES").is_some_and(|v| v == "1")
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

/// Step a run `steps` times with progress until it ends, fails, is interrupted, or a log write
/// fails. `step` advances one step and logs what it recorded, returning the step's result, the
/// logging result and the simulated time.
fn drive(steps: usize, quiet: bool, mut step: impl FnMut() -> (Result<(), String>, Result<(), String>, f64)) -> Result<Outcome, String> {
    let bar = progress(steps, quiet);
    let lines = !quiet && bar.is_none() && progress_lines();
    let mut outcome = Ok(Outcome::Done);
    for k in 0..steps {
        if INTERRUPTED.load(Ordering::SeqCst) {
            outcome = Ok(Outcome::Interrupted);
            break;
        }
        let (stepped, logged, t) = step();
        if let Err(e) = logged {
            outcome = Err(e);
            break;
        }
        if let Err(e) = stepped {
            outcome = Ok(Outcome::Failed(e));
            break;
        }
        if k % 50 == 0 {
            if let Some(bar) = &bar {
                bar.set_position(k as u64);
                bar.set_message(format!("{t:.3} s"));
            } else if lines {
                eprintln!("t = {t:.3} s");
            }
        }
    }
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    outcome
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

/// `[a, b, …]`, each number in its shortest form that reads back as the same `f64` (`0.0`,
/// `1e-7`, `-2.149647`): a start configuration to paste into a scenario.
pub fn float_list(q: &[f64]) -> String {
    format!("[{}]", q.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", "))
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
    outcome: Outcome,
    /// What stopped a failed run.
    stop: Stop,
    report: Report,
    summary: RunSummary,
    t_end: f64,
    /// The arms' names.
    names: [String; 2],
    /// Rows per force-policy code (fixed, solved, fallback, violated).
    policy_rows: [usize; 4],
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
    /// Anything else.
    Failed,
}

impl Stop {
    fn of(e: &chaindyn::sim::SimError) -> Stop {
        match e {
            chaindyn::sim::SimError::Diverged { .. } => Stop::Diverged,
            chaindyn::sim::SimError::Limit { .. } => Stop::Limit,
            chaindyn::sim::SimError::Slip { .. } => Stop::Slip,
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
    };
    let steps = built.steps;
    // Room for one row: the record is emptied after each step.
    sim.reserve(1);
    let mut log = log;
    let scene = log.as_mut().map_or(Ok(()), |l| l.scene(0.0));
    let every = built.options.dt * built.options.record_every as f64;
    let mut log = log.map(|l| pipe::Pipeline::spawn(l, queue_rows(every))).transpose()?.map(Feed::new);
    let mut stop = Stop::Failed;
    let mut stats = RunTally::new(&built.plant);
    let mut recorded = 0usize;
    // Stream the rows the simulation recorded (every step's) into the summary and every
    // `log_every`-th of them, and the row a failed step left last, out to the log; then drop
    // them.
    let mut stream = |sim: &mut Simulation<_>, log: &mut Option<Feed<_>>, failed: bool| {
        let rec = sim.record();
        let mut written = stats.add(rec).map_err(|e| format!("summary: {e}"));
        for k in 0..rec.len() {
            let last = failed && k + 1 == rec.len();
            if let (true, Some(log)) = (written.is_ok() && (recorded.is_multiple_of(log_every) || last), log.as_mut()) {
                written = log.send(rec.t[k], |row: &mut log::DualRow| row.copy_from(rec, k));
            }
            recorded += 1;
        }
        sim.clear_record();
        written
    };
    let outcome = scene.and_then(|_| {
        let outcome = drive(steps, quiet, || {
            let stepped = sim.step().map_err(|e| {
                stop = Stop::of(&e);
                e.to_string()
            });
            let written = stream(&mut sim, &mut log, stepped.is_err());
            (stepped, written, sim.time())
        })?;
        if !matches!(outcome, Outcome::Done) {
            return Ok(outcome);
        }
        // The final state: K steps give K + 1 rows.
        let last = sim.record_state().map_err(|e| {
            stop = Stop::of(&e);
            e.to_string()
        });
        stream(&mut sim, &mut log, last.is_err())?;
        Ok(match last {
            Ok(()) => Outcome::Done,
            Err(e) => Outcome::Failed(e),
        })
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
    let policy_rows = summary.policy_steps;
    Ok(DualRun { outcome, stop, report, summary, t_end: sim.time(), names: built.names.clone(), policy_rows })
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
    let mut recorded = 0usize;
    let (sim, log_every, dt) = (&mut built.sim, built.log_every, built.dt);
    let outcome = scene.and_then(|_| {
        drive(steps, quiet, || {
            // One step: `run` records it (after the initial state) and checks the separation.
            let stepped = sim.run(dt).map_err(|e| e.to_string());
            // Log every `log_every`-th recorded row (row 0 is the initial state).
            let rec = sim.record();
            let mut written = stats.add(rec).map_err(|e| format!("summary: {e}"));
            for k in 0..rec.len() {
                // The last row of a run that stopped (a limit, a separation) is logged too.
                let last = stepped.is_err() && k + 1 == rec.len();
                if written.is_ok() && (recorded.is_multiple_of(log_every) || last) {
                    written = log.send(rec.t[k], |row| row.copy_from(rec, k));
                }
                recorded += 1;
            }
            sim.clear_record();
            (stepped, written, sim.time())
        })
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

#[cfg(test)]
mod tests {
    use super::rate_text;

    #[test]
    fn the_progress_rate_has_one_unit() {
        assert_eq!(rate_text(63847.2739), "63,847 steps/s");
        assert_eq!(rate_text(999.6), "1,000 steps/s");
        assert_eq!(rate_text(12.0), "12 steps/s");
        assert_eq!(rate_text(1234567.0), "1,234,567 steps/s");
        assert_eq!(rate_text(0.0), "0 steps/s");
        assert_eq!(rate_text(f64::NAN), "— steps/s");
    }
}
