//! The CLI's integration tests, built as one test binary: each file of this directory is a
//! module of it (the core's `registered` test fails on a file that is not), and the helpers
//! they share are the modules below. The binary installs the tracking allocator of the core's
//! `tests/rust/support/alloc.rs`: it counts allocations per thread and caps the live bytes of
//! the thread running a fuzz case, so the tests of the other modules, running beside them,
//! disturb neither count. The tests that run the `chaindyn` binary find it through
//! `CARGO_BIN_EXE_chaindyn`.

#[path = "../../../tests/rust/support/alloc.rs"]
mod alloc;
#[path = "support/files.rs"]
mod files;
#[path = "../../../tests/rust/support/fuzz.rs"]
mod fuzz;
#[path = "support/mcapgen.rs"]
mod mcapgen;
#[path = "support/patch.rs"]
mod patch;

#[global_allocator]
static GLOBAL: alloc::Tracking = alloc::Tracking;

mod cli;
mod fuzz_policy;
mod fuzz_scenario;
mod fuzz_sweep;
mod limits;
mod log_fuzz;
mod logs;
mod object_pose;
mod policy;
mod reach;
mod resolve;
mod scenarios;
mod schema;
mod slip;
mod strict;
mod sweep;
mod sweep_faults;
mod tasks;
