//! chaindyn's command-line simulator: `chaindyn simulate [SCENARIO.toml] --out run.mcap`.
//!
//! Kept out of the core crate so that `cargo add chaindyn` users compile no CLI or logging
//! dependencies. The Python package exposes [`main`] as its `chaindyn` console command.

pub mod log;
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

fn simulate(scenario_path: Option<&Path>, out: &Path, quiet: bool) -> Result<i32, String> {
    let built = match scenario_path {
        Some(p) => scenario::load_file(p),
        None => scenario::load(scenario::DEFAULT_SCENARIO, "<default scenario>", Path::new(".")),
    }
    .map_err(|e| e.to_string())?;
    let n = built.plant.dof();
    let names = built.names.clone();
    let mut sim = Simulation::new(built.plant.clone(), built.controller, built.options.clone(), &built.q0, &vec![0.0; n]).map_err(|e| e.to_string())?;
    let mut metadata = BTreeMap::new();
    metadata.insert("scenario".to_string(), built.text.clone());
    metadata.insert("scenario_file".to_string(), scenario_path.map(|p| p.display().to_string()).unwrap_or_else(|| "<default>".into()));
    metadata.insert("chaindyn_version".to_string(), env!("CARGO_PKG_VERSION").to_string());
    metadata.insert("git_revision".to_string(), env!("CHAINDYN_GIT_REVISION").to_string());
    let tmp = partial_path(out);
    let mut log = log::RunLog::create(&tmp, &built.plant, &names, built.box_size, metadata)?;
    install_interrupt_handler();
    INTERRUPTED.store(false, Ordering::SeqCst);
    let steps = (built.duration / built.options.dt).round() as usize;
    sim.reserve(steps);
    let progress = if !quiet && std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(steps as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} t = {msg} [{bar:30}] {per_sec} steps/s, ETA {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(bar)
    } else {
        None
    };
    let wall = Instant::now();
    let mut logged = 0usize;
    let mut failure = None;
    let mut interrupted = false;
    let mut result = log.scene(0.0);
    for k in 0..steps {
        if INTERRUPTED.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let step = sim.step();
        while result.is_ok() && logged < sim.record().len() {
            result = log.row(sim.record(), logged);
            logged += 1;
        }
        if let Err(e) = step {
            failure = Some(e);
            break;
        }
        if result.is_err() {
            break;
        }
        if let Some(bar) = &progress {
            if k % 50 == 0 {
                bar.set_position(k as u64);
                bar.set_message(format!("{:.3} s", sim.time()));
            }
        }
    }
    if let Some(bar) = &progress {
        bar.finish_and_clear();
    }
    let wall = wall.elapsed().as_secs_f64();
    // Finish the file on every path, then move it into place.
    let finished = log.finish();
    result?;
    finished?;
    std::fs::rename(&tmp, out).map_err(|e| format!("cannot move the log to '{}': {e}", out.display()))?;
    if !quiet {
        println!("{}", summary(sim.record(), sim.time(), wall, out));
    }
    if let Some(e) = failure {
        eprintln!("error: {e} (the log holds every step up to it)");
        return Ok(1);
    }
    if interrupted {
        eprintln!("interrupted at t = {:.3} s; the log holds every step up to it", sim.time());
        return Ok(130);
    }
    Ok(0)
}

fn summary(rec: &Record, t: f64, wall: f64, out: &Path) -> String {
    if rec.is_empty() {
        return format!("no step simulated; log written to {}", out.display());
    }
    let k = rec.len() - 1;
    let row = |ch: &[f64], k: usize| Vec6::from_column_slice(Record::row6(ch, k));
    let e = row(&rec.pose_error, k);
    let eps_err = (row(&rec.eps, k) - row(&rec.eps_ref, k)).norm();
    let closure = (0..rec.len()).map(|k| row(&rec.closure_error, k).norm()).fold(0.0, f64::max);
    format!(
        "simulated {t:.3} s in {wall:.2} s ({:.0}× real time): final pose error {:.2e} m, {:.2e} deg; internal-wrench error {:.2e}; max closure error {:.1e}; log: {}",
        t / wall.max(1e-9),
        e.fixed_rows::<3>(0).norm(),
        e.fixed_rows::<3>(3).norm().to_degrees(),
        eps_err,
        closure,
        out.display()
    )
}
