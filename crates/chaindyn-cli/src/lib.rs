//! chaindyn's command-line simulator: `chaindyn simulate [SCENARIO.toml] --out run.mcap`.
//!
//! Kept out of the core crate so that `cargo add chaindyn` users compile no CLI or logging
//! dependencies. The Python package exposes [`main`] as its `chaindyn` console command.

pub mod contact_log;
pub mod contact_scenario;
pub mod log;
pub mod pipe;
pub mod read;
pub mod scenario;

use chaindyn::sim::{Record, Simulation};
use chaindyn::Vec6;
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
        /// No progress display and no summary.
        #[arg(short, long)]
        quiet: bool,
    },
    /// Print the embedded default scenario (a starting point for your own).
    DefaultScenario,
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn install_interrupt_handler() {
    static INSTALLED: AtomicBool = AtomicBool::new(false);
    if !INSTALLED.swap(true, Ordering::SeqCst) {
        // Failing to install (another handler owns SIGINT) only loses the graceful stop.
        let _ = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst));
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
        Command::Simulate { scenario, out, quiet } => match simulate(scenario.as_deref(), &out, quiet) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e}");
                1
            }
        },
    }
}

fn partial_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    out.with_file_name(name)
}

/// A contact scenario has a `[robot]` table; a two-arm scenario has `[[arm]]` tables.
fn is_contact_scenario(text: &str) -> bool {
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

/// Progress on a terminal: simulated time, steps per second, ETA.
fn progress(steps: usize, quiet: bool) -> Option<indicatif::ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(steps as u64);
    bar.set_style(indicatif::ProgressStyle::with_template("{spinner} t = {msg} [{bar:30}] {per_sec} steps/s, ETA {eta}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()));
    Some(bar)
}

/// How a run ended.
enum Outcome {
    Done,
    Failed(String),
    Interrupted,
}

fn simulate(scenario_path: Option<&Path>, out: &Path, quiet: bool) -> Result<i32, String> {
    let (text, file, dir) = match scenario_path {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: cannot read: {e}", p.display()))?;
            (text, p.display().to_string(), p.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from(".")))
        }
        None => (scenario::DEFAULT_SCENARIO.to_string(), "<default scenario>".to_string(), PathBuf::from(".")),
    };
    install_interrupt_handler();
    INTERRUPTED.store(false, Ordering::SeqCst);
    let tmp = partial_path(out);
    let wall = Instant::now();
    let (outcome, line, t_end) = if is_contact_scenario(&text) {
        let built = contact_scenario::load(&text, &file, &dir).map_err(|e| e.to_string())?;
        warn(&file, &built.warnings, quiet);
        run_contact(built, &tmp, metadata(&text, scenario_path), quiet)?
    } else {
        let built = scenario::load(&text, &file, &dir).map_err(|e| e.to_string())?;
        warn(&file, &built.warnings, quiet);
        run_dual(built, &tmp, metadata(&text, scenario_path), quiet)?
    };
    let wall = wall.elapsed().as_secs_f64();
    std::fs::rename(&tmp, out).map_err(|e| format!("cannot move the log to '{}': {e}", out.display()))?;
    if !quiet {
        println!("simulated {t_end:.3} s in {wall:.2} s ({:.0}× real time): {line}; log: {}", t_end / wall.max(1e-9), out.display());
    }
    match outcome {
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

/// The scenario's warnings, one `warning: ...` line each on stderr (none with --quiet).
fn warn(file: &str, warnings: &[String], quiet: bool) {
    if !quiet {
        for w in warnings {
            eprintln!("warning: {file}: {w}");
        }
    }
}

/// Step a run `steps` times with progress until it ends, fails, is interrupted, or a log write
/// fails. `step` advances one step and logs what it recorded, returning the step's result, the
/// logging result and the simulated time.
fn drive(steps: usize, quiet: bool, mut step: impl FnMut() -> (Result<(), String>, Result<(), String>, f64)) -> Result<Outcome, String> {
    let bar = progress(steps, quiet);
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
        if let Some(bar) = &bar {
            if k % 50 == 0 {
                bar.set_position(k as u64);
                bar.set_message(format!("{t:.3} s"));
            }
        }
    }
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    outcome
}

/// Run a two-arm scenario into the log at `tmp` (finished on every path). The log is written
/// on its own thread ([`pipe::Pipeline`]): the simulation only copies out each recorded row.
fn run_dual(built: scenario::Built, tmp: &Path, meta: BTreeMap<String, String>, quiet: bool) -> Result<(Outcome, String, f64), String> {
    let n = built.plant.dof();
    let mut sim = Simulation::new(built.plant.clone(), built.controller, built.options.clone(), &built.q0, &vec![0.0; n]).map_err(|e| e.to_string())?;
    let mut log = log::RunLog::create(tmp, &built.plant, &built.names, built.box_size, meta)?;
    let steps = built.steps;
    sim.reserve(steps);
    let scene = log.scene(0.0);
    let mut log = pipe::Pipeline::spawn(log)?;
    let mut logged = 0usize;
    let outcome = scene.and_then(|_| {
        drive(steps, quiet, || {
            let stepped = sim.step().map_err(|e| e.to_string());
            let mut written = Ok(());
            while written.is_ok() && logged < sim.record().len() {
                written = log.send(|row| row.copy_from(sim.record(), logged));
                logged += 1;
            }
            (stepped, written, sim.time())
        })
    });
    let finished = log.finish();
    let outcome = outcome?;
    finished?;
    Ok((outcome, summary(sim.record()), sim.time()))
}

/// Run a contact scenario into the log at `tmp` (finished on every path), written on its own
/// thread as in [`run_dual`].
fn run_contact(mut built: contact_scenario::BuiltContact, tmp: &Path, meta: BTreeMap<String, String>, quiet: bool) -> Result<(Outcome, String, f64), String> {
    let mut log = contact_log::ContactLog::create(tmp, &built.sim, built.surface, &built.f2_ref, meta)?;
    let steps = built.steps;
    let scene = log.scene(0.0);
    let mut log = pipe::Pipeline::spawn(log)?;
    let mut logged = 0usize;
    let (sim, log_every) = (&mut built.sim, built.log_every);
    let outcome = scene.and_then(|_| {
        drive(steps, quiet, || {
            let stepped = sim.run(1).map_err(|e| e.to_string());
            // Log every `log_every`-th recorded row (row 0 is the initial state).
            let mut written = Ok(());
            while written.is_ok() && logged < sim.record().len() {
                if logged % log_every == 0 {
                    written = log.send(|row| row.copy_from(sim.record(), logged));
                }
                logged += 1;
            }
            (stepped, written, sim.time())
        })
    });
    let finished = log.finish();
    let outcome = outcome?;
    finished?;
    let rec = built.sim.record();
    let d = rec.d;
    let (mut worst_motion, mut worst_force) = (0.0f64, 0.0f64);
    for k in 0..rec.len() {
        worst_motion = worst_motion.max(rec.motion_error[k].as_slice()[..6 - d].iter().map(|x| x * x).sum::<f64>().sqrt());
        worst_force = worst_force.max(rec.force_error[k].as_slice()[..d].iter().map(|x| x.abs()).fold(0.0, f64::max));
    }
    let last = rec.len().saturating_sub(1);
    let line = if rec.is_empty() {
        "no step simulated".to_string()
    } else {
        format!(
            "final motion error {:.2e}, force error {:.2e} N (largest {:.2e}, {:.2e} N); max contact drift {:.1e}",
            rec.motion_error[last].as_slice()[..6 - d].iter().map(|x| x * x).sum::<f64>().sqrt(),
            rec.force_error[last].as_slice()[..d].iter().map(|x| x.abs()).fold(0.0, f64::max),
            worst_motion,
            worst_force,
            rec.drift.iter().copied().fold(0.0, f64::max)
        )
    };
    Ok((outcome, line, built.sim.time()))
}

fn summary(rec: &Record) -> String {
    if rec.is_empty() {
        return "no step simulated".to_string();
    }
    let k = rec.len() - 1;
    let row = |ch: &[f64], k: usize| Vec6::from_column_slice(Record::row6(ch, k));
    let e = row(&rec.pose_error, k);
    let eps_err = (row(&rec.eps, k) - row(&rec.eps_ref, k)).norm();
    let closure = (0..rec.len()).map(|k| row(&rec.closure_error, k).norm()).fold(0.0, f64::max);
    format!(
        "final pose error {:.2e} m, {:.2e} deg; internal-wrench error {:.2e}; max closure error {:.1e}",
        e.fixed_rows::<3>(0).norm(),
        e.fixed_rows::<3>(3).norm().to_degrees(),
        eps_err,
        closure,
    )
}
