//! The bounds shared by the readers of several modules (the scenario loader, the log reader,
//! the sweep file and its table): kept here, below every one of them, so that none takes a
//! constant from a module above it.

/// Largest scenario file read (bytes): a scenario is a few kilobytes.
pub const MAX_SCENARIO_BYTES: u64 = 16 << 20;

/// The most variants a sweep may have (also the most rows its table's reader accepts).
pub const MAX_VARIANTS: usize = 10_000_000;
