//! The command line on top of the library (the `cli` feature): clap's parser of every
//! command and option (one parser, which the Python package's `chaindyn` command uses too,
//! through [`main`] and [`ray_sweep_args`]), and the commands that print to the terminal:
//! `simulate`, `recover`, `resolve`.

use crate::files::{check_output, kind_of, partial_path, read_scenario, urdf_paths};
use crate::run::{metadata, run_scenario, Outcome, Target, EXIT_CHECK_FAILED};
use crate::terminal::{install_interrupt_handler, INTERRUPTED};
use crate::{read, resolve, scenario, sweep};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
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
        /// Scenario file (TOML); see examples/ and docs/cli.md.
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
        /// Sweep file (TOML); see examples/sweeps/mass.toml and docs/sweeps.md.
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

/// Run the command line `args` (including the program name); returns the exit code. A sweep
/// writes its tables with this crate's Parquet writer.
pub fn main<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    main_with(args, &sweep::table::PARQUET)
}

/// [`main`] with a sweep's tables written and read by `format` (the Python extension's
/// pyarrow tables).
pub fn main_with<I, T>(args: I, format: &'static dyn sweep::table::TableFormat) -> i32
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
        Command::Sweep { sweep: file, out, threads, quiet, .. } => match sweep::command(&file, &out, &sweep::LocalOptions { threads: threads.map(usize::from), quiet, open_log: None, format }) {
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
