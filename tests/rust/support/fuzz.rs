//! The fuzzers' shared harness: one case on its own thread, under a timeout and a cap on the
//! live bytes it allocates (through [`super::alloc::Tracking`], which the test binary must
//! install as its global allocator), with its input kept in a file so that even a crash of the
//! whole process leaves it behind; and the count rule of every fuzzer ([`cases`]: a small
//! default count, `CHAINDYN_LONG=1` for the long one, `CHAINDYN_FUZZ_CASES=<n>` for any) and
//! `CHAINDYN_FUZZ_SEED`. The test binaries of both crates (`tests/rust/main.rs`,
//! `crates/chaindyn-cli/tests/main.rs`) include it next to the allocator:
//!
//! ```ignore
//! #[path = "support/alloc.rs"]
//! mod alloc;
//! #[path = "support/fuzz.rs"]
//! mod fuzz;
//! ```
#![allow(dead_code)]

use super::alloc;
use proptest::test_runner::{RngAlgorithm, TestRng};
use std::path::PathBuf;
use std::sync::{mpsc, Mutex};
use std::time::{Duration, Instant};

/// What a case may use.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Wall time.
    pub timeout: Duration,
    /// Live bytes allocated by the case thread.
    pub memory: isize,
    /// Stack of the case thread (bytes).
    pub stack: usize,
}

/// Cases run one at a time (the live-byte counter is shared).
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Where the input of the case being run is kept: `$TMPDIR/chaindyn-fuzz-<name>`.
pub fn case_file(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("chaindyn-fuzz-{name}"))
}

/// The text of a panic payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload.downcast_ref::<String>().cloned().or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default()
}

/// Run `case` on its own thread under `limits`, after writing `input` to
/// [`case_file`]`(file_name)`. `Err` says what went wrong: a panic (with its message), a hang
/// past the timeout, or memory past the cap; the peak of live bytes is in [`alloc::peak`].
pub fn run_case<T: Send + 'static>(file_name: &str, input: &str, limits: Limits, case: impl FnOnce() -> T + Send + 'static) -> Result<T, String> {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    // A new file each time rather than overwriting the last one: rewriting pages that are
    // still being written back would wait for the disk.
    let path = case_file(file_name);
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::write(&path, input);
    alloc::begin_case(limits.memory);
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::Builder::new()
        .name("fuzz case".into())
        .stack_size(limits.stack)
        .spawn(move || {
            alloc::set_capped(true);
            let r = case();
            alloc::set_capped(false);
            // The result's own memory was charged to the case; sending it is not.
            let _ = tx.send(r);
        })
        .map_err(|e| format!("cannot start the case thread: {e}"))?;
    let start = Instant::now();
    loop {
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(r) => {
                let _ = handle.join();
                return Ok(r);
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(match handle.join() {
                    Err(p) => format!("panicked: {}", panic_message(p.as_ref())),
                    Ok(()) => "the case thread ended without a result".into(),
                });
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if alloc::over_cap() {
                    return Err(format!("allocated more than {} MiB of live memory", limits.memory >> 20));
                }
                if start.elapsed() > limits.timeout {
                    return Err(format!("did not finish within {:?} (a hang)", limits.timeout));
                }
            }
        }
    }
}

/// An unsigned integer from the environment.
pub fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().and_then(|v| v.trim().parse().ok())
}

/// `CHAINDYN_LONG=1` is set: the fuzzers and the other counted tests run their long counts.
pub fn long() -> bool {
    std::env::var("CHAINDYN_LONG").is_ok_and(|v| v.trim() == "1")
}

/// The number of cases of a fuzzer: `CHAINDYN_FUZZ_CASES` if set, else `long` with
/// `CHAINDYN_LONG=1`, else `default` (the normal suite's count: every kind of case, fewer of
/// each). Every fuzzer takes its count from here.
pub fn cases(default: u32, long: u32) -> u32 {
    count("CHAINDYN_FUZZ_CASES", default, long)
}

/// The count rule of [`cases`] with another variable in place of `CHAINDYN_FUZZ_CASES` (for a
/// counted test that is not a fuzzer, such as the damaged logs' `CHAINDYN_DAMAGED_LOG_CASES`).
pub fn count(var: &str, default: u32, long: u32) -> u32 {
    env_u64(var).map_or(if self::long() { long } else { default }, |c| c.min(u32::MAX as u64) as u32)
}

/// The fixed sequence, or the one `CHAINDYN_FUZZ_SEED` names.
pub fn rng() -> TestRng {
    match env_u64("CHAINDYN_FUZZ_SEED") {
        Some(seed) => {
            let mut bytes = [0u8; 32];
            bytes[..8].copy_from_slice(&seed.to_le_bytes());
            TestRng::from_seed(RngAlgorithm::ChaCha, &bytes)
        }
        None => TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    }
}
