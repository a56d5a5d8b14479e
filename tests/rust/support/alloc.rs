//! The test suites' global allocator: it counts the allocations each thread makes (for the
//! "allocates nothing" tests) and caps the live bytes of a thread marked as a fuzz case (for
//! the fuzzers). One test binary installs it with
//!
//! ```ignore
//! #[path = "support/alloc.rs"]
//! mod alloc;
//! #[global_allocator]
//! static GLOBAL: alloc::Tracking = alloc::Tracking;
//! ```
//!
//! A capped thread that would pass its cap is frozen before the allocation (sleeping
//! allocates nothing), so that the thread watching it ([`super::fuzz::run_case`]) can report
//! the input instead of the whole process aborting on a failed allocation.
#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicIsize, Ordering::SeqCst};
use std::time::Duration;

/// The allocator; see the module notes.
pub struct Tracking;

thread_local! {
    static COUNT: Cell<usize> = const { Cell::new(0) };
    static CAPPED: Cell<bool> = const { Cell::new(false) };
}

/// Live bytes allocated by capped threads, their peak, the cap, and whether it was passed.
static LIVE: AtomicIsize = AtomicIsize::new(0);
static PEAK: AtomicIsize = AtomicIsize::new(0);
static CAP: AtomicIsize = AtomicIsize::new(isize::MAX);
static OVER_CAP: AtomicBool = AtomicBool::new(false);

fn count() {
    let _ = COUNT.try_with(|c| c.set(c.get() + 1));
}

fn capped() -> bool {
    CAPPED.try_with(|c| c.get()).unwrap_or(false)
}

/// Count `delta` bytes against the capped threads; past the cap, freeze this thread.
fn charge(delta: isize) {
    let now = LIVE.fetch_add(delta, SeqCst) + delta;
    PEAK.fetch_max(now, SeqCst);
    if now > CAP.load(SeqCst) {
        OVER_CAP.store(true, SeqCst);
        loop {
            std::thread::sleep(Duration::from_secs(3600));
        }
    }
}

unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        if capped() {
            charge(l.size() as isize);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        count();
        if capped() {
            charge(l.size() as isize);
        }
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        if capped() {
            LIVE.fetch_sub(l.size() as isize, SeqCst);
        }
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        if capped() {
            charge(n as isize - l.size() as isize);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

/// Allocations (and reallocations) made on this thread while running `f`.
pub fn allocations(f: impl FnOnce()) -> usize {
    let before = COUNT.with(|c| c.get());
    f();
    COUNT.with(|c| c.get()) - before
}

/// Start a capped case: zero the live and peak counters and set the cap (bytes).
pub fn begin_case(cap: isize) {
    LIVE.store(0, SeqCst);
    PEAK.store(0, SeqCst);
    OVER_CAP.store(false, SeqCst);
    CAP.store(cap, SeqCst);
}

/// Mark (or unmark) the current thread as the capped case.
pub fn set_capped(on: bool) {
    CAPPED.with(|c| c.set(on));
}

/// The capped case tried to pass its cap (and is frozen).
pub fn over_cap() -> bool {
    OVER_CAP.load(SeqCst)
}

/// The most live bytes the current case held.
pub fn peak() -> isize {
    PEAK.load(SeqCst)
}
