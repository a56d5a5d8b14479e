//! chaindyn's command-line simulator: `chaindyn simulate [SCENARIO.toml] --out run.mcap`.
//!
//! Kept out of the core crate so that `cargo add chaindyn` users compile no CLI or logging
//! dependencies. The Python package exposes [`main`] as its `chaindyn` console command.
//!
//! The library (scenarios, the run driver, logs, sweeps, Parquet) builds without its default
//! feature `cli`; that feature adds the command line on top ([`cli`]: clap's parser, the
//! progress bars of indicatif and ctrlc's signal handler, in [`terminal`]), which the
//! `chaindyn` binary requires. The modules, each importing only from those listed before it:
//! [`limits`]; [`files`], [`pipe`], [`reach`], [`terminal`]; [`log`], [`contact_log`];
//! [`read`]; [`scenario`], [`contact_scenario`]; [`resolve`], [`run`]; [`sweep`]
//! (`table`, `spec`, then `mod.rs`); [`cli`].
#![forbid(unsafe_code)]

pub mod limits;

pub mod files;
pub mod pipe;
pub mod reach;
pub mod terminal;

pub mod contact_log;
pub mod log;
pub mod read;

pub mod contact_scenario;
pub mod scenario;

pub mod resolve;
pub mod run;

pub mod sweep;

#[cfg(feature = "cli")]
pub mod cli;

#[cfg(feature = "cli")]
pub use cli::{main, main_with, ray_sweep_args, RaySweepArgs};
pub use files::{check_output, float_list, is_contact_scenario, read_scenario};
pub use limits::MAX_SCENARIO_BYTES;
pub use run::{before_run, contact_before_run, pre_run_checks, simulate_to, summary_lines, Report, EXIT_CHECK_FAILED};
pub use terminal::interrupt;
