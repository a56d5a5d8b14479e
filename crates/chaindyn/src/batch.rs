//! Batches for sweeps: the same computation on B states, or B simulations, spread over the
//! cores (rayon's thread pool, with the default-on `parallel` feature; without it everything
//! here runs serially on the calling thread, with the same results).
//!
//! - Row batches ([`forward_dynamics`], [`rnea`], [`crba`], [`dual_arm_forward_dynamics`],
//!   [`dual_arm_forward_dynamics_derivatives`], [`dual_arm_reduced_forward_dynamics_derivatives`]):
//!   inputs and outputs are row-major slices of B rows (`q[b*n..(b+1)*n]` is row b). The rows
//!   are cut into contiguous blocks that the pool's threads share out; each thread builds its
//!   workspace (`Data`, `DualArmData`) once, at its first block, and runs the single-state
//!   algorithm on the rows of its blocks in order, allocating nothing more. Each row is exactly
//!   the single-state call, so the results are bit-identical to a loop, for any number of
//!   threads.
//! - Run batches ([`map`], [`map_mut`], [`run_simulations`], [`run_contact_simulations`]):
//!   one task per item, results in the input order.
//!
//! Every function runs in the current rayon pool (the global one, by default all cores, or the
//! pool of an enclosing `ThreadPool::install`); [`with_threads`] runs a closure in a pool of a
//! given size (shared; the last few sizes kept). A wrong slice length is a caller bug and panics naming the argument; a numerical
//! failure is a [`BatchError`] naming the first failing row (on error, the output rows of that
//! row's block from that row on are left as they were).

use crate::algorithms as alg;
use crate::closed_chain::{self as cc, DualArmData, DualArmModel};
use crate::control::Trajectory;
use crate::data::Data;
use crate::algorithms::DynamicsError;
use crate::closed_chain::ClosedChainError;
use crate::sim::ContactSimError;
use crate::model::Model;
use crate::sim::{ContactSimulation, Controller, SimError, Simulation, Simulator};
use std::convert::Infallible;
use std::num::NonZeroUsize;

/// Row `row` of a batch failed with `source`; the lowest failing row is reported.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("row {row}: {source}")]
pub struct BatchError<E: std::error::Error + 'static> {
    /// The first failing row (0-based).
    pub row: usize,
    /// The row's own error.
    #[source]
    pub source: E,
}

/// A thread pool of the requested size could not be started (more threads than
/// [`max_threads`], or the system refused them).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("cannot start a pool of {threads} threads: {reason}")]
pub struct PoolError {
    /// The pool size asked for.
    pub threads: usize,
    /// Why it could not be started.
    pub reason: PoolFailure,
}

/// Why a thread pool could not be started ([`PoolError`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PoolFailure {
    /// More threads than [`max_threads`] (`max`) were asked for.
    #[error("at most {max} threads ({THREADS_PER_CORE} per available core) may be asked for")]
    TooMany {
        /// The largest pool allowed.
        max: usize,
    },
    /// The thread-pool library refused; `message` is its own text.
    #[error("{message}")]
    Build {
        /// Its message.
        message: String,
    },
}

/// Pool threads per available core that a batch may ask for ([`max_threads`]).
pub const THREADS_PER_CORE: usize = 4;

/// Pools of distinct sizes kept for later batches. The least recently used one beyond these
/// is released (its threads end once no batch runs on it any more).
pub const KEPT_POOLS: usize = 4;

/// The largest pool a batch may ask for: [`THREADS_PER_CORE`] × the cores available to the
/// process (`std::thread::available_parallelism`, 1 if unknown).
pub fn max_threads() -> usize {
    THREADS_PER_CORE * std::thread::available_parallelism().map_or(1, NonZeroUsize::get)
}

/// Run `f` with `threads` pool threads: `None` runs it in the current pool (by default
/// rayon's global pool of one thread per core), `Some(k)` in chaindyn's pool of `k` threads
/// (`k ≤` [`max_threads`], else a [`PoolError`]). Pools are shared: at most one pool of each
/// size is alive at a time, and the [`KEPT_POOLS`] most recently used sizes are kept between
/// calls. Without the `parallel` feature `f` runs on the calling thread either way (the size
/// is still checked).
pub fn with_threads<R: Send>(threads: Option<NonZeroUsize>, f: impl FnOnce() -> R + Send) -> Result<R, PoolError> {
    if let Some(k) = threads {
        let cap = max_threads();
        if k.get() > cap {
            return Err(PoolError { threads: k.get(), reason: PoolFailure::TooMany { max: cap } });
        }
        #[cfg(feature = "parallel")]
        return Ok(pool(k)?.install(f));
    }
    Ok(f())
}

/// The pools of chaindyn: the kept ones, least recently used first, and the released ones
/// that batches may still be running on.
#[cfg(feature = "parallel")]
#[derive(Default)]
struct Pools {
    kept: Vec<(NonZeroUsize, std::sync::Arc<rayon::ThreadPool>)>,
    released: Vec<(NonZeroUsize, std::sync::Weak<rayon::ThreadPool>)>,
}

/// The pool of `k` threads: the kept or still running one of that size, else a new one.
#[cfg(feature = "parallel")]
fn pool(k: NonZeroUsize) -> Result<std::sync::Arc<rayon::ThreadPool>, PoolError> {
    use std::sync::{Arc, Mutex, OnceLock, PoisonError};
    static POOLS: OnceLock<Mutex<Pools>> = OnceLock::new();
    let mut pools = POOLS.get_or_init(Default::default).lock().unwrap_or_else(PoisonError::into_inner);
    let pools = &mut *pools;
    pools.released.retain(|(_, w)| w.strong_count() > 0);
    let p = if let Some(i) = pools.kept.iter().position(|(n, _)| *n == k) {
        pools.kept.remove(i).1
    } else if let Some(p) = pools.released.iter().find(|(n, _)| *n == k).and_then(|(_, w)| w.upgrade()) {
        pools.released.retain(|(n, _)| *n != k);
        p
    } else {
        let p = rayon::ThreadPoolBuilder::new()
            .num_threads(k.get())
            .thread_name(move |i| format!("chaindyn-{k}-{i}"))
            .build()
            .map_err(|e| PoolError { threads: k.get(), reason: PoolFailure::Build { message: e.to_string() } })?;
        Arc::new(p)
    };
    pools.kept.push((k, Arc::clone(&p)));
    if pools.kept.len() > KEPT_POOLS {
        let (n, old) = pools.kept.remove(0);
        if Arc::strong_count(&old) > 1 {
            // A batch still runs on it: remember it so that its size is not started twice.
            pools.released.push((n, Arc::downgrade(&old)));
        }
    }
    Ok(p)
}

/// Threads of the current pool (1 without the `parallel` feature).
pub fn current_threads() -> usize {
    #[cfg(feature = "parallel")]
    return rayon::current_num_threads();
    #[cfg(not(feature = "parallel"))]
    1
}

// --- row batches -----------------------------------------------------------------------

/// Number of rows of a batch argument of `width` values per row, or a panic naming it.
#[track_caller]
fn rows_of(what: &str, width: usize, len: usize) -> usize {
    if width == 0 || len % width != 0 {
        // invariant: whole rows are a documented precondition of the batch functions; the
        // bindings pass arrays of shape (B, n).
        panic!("{what}: expected whole rows of {width} values, got {len} values");
    }
    len / width
}

/// Check that a batch argument has `rows` rows of `width` values.
#[track_caller]
fn check_rows(what: &str, rows: usize, width: usize, len: usize) {
    if len != rows * width {
        // invariant: as in `rows_of` (the bindings check the shapes first).
        panic!("{what}: expected {rows} rows of {width} values ({} values), got {len}", rows * width);
    }
}

/// `K` row-major output buffers of a block of rows, buffer k holding `widths[k]` values per
/// row (an unwanted output is an empty buffer of width 0).
struct Rows<'a, const K: usize> {
    bufs: [&'a mut [f64]; K],
    widths: [usize; K],
}

impl<'a, const K: usize> Rows<'a, K> {
    /// The first `r` rows and the rest.
    #[cfg(feature = "parallel")]
    fn split(self, r: usize) -> (Self, Self) {
        let mut lo: [&'a mut [f64]; K] = std::array::from_fn(|_| Default::default());
        let mut hi: [&'a mut [f64]; K] = std::array::from_fn(|_| Default::default());
        for (k, buf) in self.bufs.into_iter().enumerate() {
            let (a, b) = buf.split_at_mut(r * self.widths[k]);
            lo[k] = a;
            hi[k] = b;
        }
        (Rows { bufs: lo, widths: self.widths }, Rows { bufs: hi, widths: self.widths })
    }
    /// Row `i` (within the block) of every buffer.
    fn row(&mut self, i: usize) -> [&mut [f64]; K] {
        let mut k = 0;
        self.bufs.each_mut().map(|b| {
            let w = self.widths[k];
            k += 1;
            &mut b[i * w..(i + 1) * w]
        })
    }
}

/// Blocks of rows per pool thread: enough for an idle thread to take over the blocks of a
/// busy one (another program, another batch), few enough to cost nothing (a block is a
/// `rayon::join` and an uncontended lock).
#[cfg(feature = "parallel")]
const BLOCKS_PER_THREAD: usize = 8;

/// Run `row(workspace, b, outputs of row b)` for the `rows` rows, in order within contiguous
/// blocks of rows that the pool's threads share out (about [`BLOCKS_PER_THREAD`] per thread,
/// one block on the calling thread if the pool has one thread or there is one row). Each
/// thread builds one workspace with `init`, at its first block, and keeps it for its later
/// blocks. A block stops at its first error; the error of the lowest block, hence of the
/// lowest failing row, is returned.
fn for_rows<const K: usize, W, E, I, F>(rows: usize, out: Rows<'_, K>, init: I, row: F) -> Result<(), BatchError<E>>
where
    W: Send,
    E: std::error::Error + Send + 'static,
    I: Fn() -> W + Sync,
    F: Fn(&mut W, usize, [&mut [f64]; K]) -> Result<(), E> + Sync,
{
    let run = |work: &mut W, start: usize, len: usize, mut out: Rows<'_, K>| -> Result<(), BatchError<E>> {
        for i in 0..len {
            row(work, start + i, out.row(i)).map_err(|source| BatchError { row: start + i, source })?;
        }
        Ok(())
    };
    #[cfg(feature = "parallel")]
    {
        let threads = current_threads();
        if threads > 1 && rows > 1 {
            // One workspace slot per pool thread. A block holds its thread's slot only while it
            // runs its rows, which call no rayon function, so a thread never waits for itself.
            let slots: Vec<std::sync::Mutex<Option<W>>> = (0..threads).map(|_| Default::default()).collect();
            let block = |start: usize, len: usize, out: Rows<'_, K>| {
                let slot = &slots[rayon::current_thread_index().unwrap_or(0) % threads];
                let mut work = slot.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                run(work.get_or_insert_with(&init), start, len, out)
            };
            return split_blocks(0, rows, out, (threads * BLOCKS_PER_THREAD).min(rows), &block);
        }
    }
    if rows == 0 {
        return Ok(());
    }
    run(&mut init(), 0, rows, out)
}

/// `block(start, len, out)` for `blocks` contiguous blocks of the `len` rows from `start`,
/// by recursive halving with `rayon::join`; the lower half's error first.
#[cfg(feature = "parallel")]
fn split_blocks<const K: usize, E, B>(start: usize, len: usize, out: Rows<'_, K>, blocks: usize, block: &B) -> Result<(), BatchError<E>>
where
    E: std::error::Error + Send + 'static,
    B: Fn(usize, usize, Rows<'_, K>) -> Result<(), BatchError<E>> + Sync,
{
    if blocks <= 1 {
        return block(start, len, out);
    }
    let left = blocks / 2;
    let mid = len * left / blocks;
    let (lo, hi) = out.split(mid);
    let (a, b) = rayon::join(|| split_blocks(start, mid, lo, left, block), || split_blocks(start + mid, len - mid, hi, blocks - left, block));
    a.and(b)
}

/// A row batch that cannot fail.
fn infallible(r: Result<(), BatchError<Infallible>>) {
    if let Err(e) = r {
        match e.source {}
    }
}

/// Forward dynamics `q̈ = D⁻¹ (τ − C(q, q̇))` ([`alg::forward_dynamics`]) of B states:
/// `q`, `qd`, `tau` and `qdd` are B × n row-major (`n = model.dof()`), `qdd` is written. One
/// [`Data`] per thread; allocates nothing per row. A singular mass matrix is a [`BatchError`]
/// naming the first such row.
#[track_caller]
pub fn forward_dynamics(model: &Model, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) -> Result<(), BatchError<DynamicsError>> {
    let n = model.dof();
    let b = rows_of("q", n, q.len());
    check_rows("qd", b, n, qd.len());
    check_rows("tau", b, n, tau.len());
    check_rows("qdd", b, n, qdd.len());
    let r = |i: usize| i * n..(i + 1) * n;
    for_rows(b, Rows { bufs: [qdd], widths: [n] }, || Data::new(model), |data, i, [out]| {
        out.copy_from_slice(alg::forward_dynamics(model, data, &q[r(i)], &qd[r(i)], &tau[r(i)])?.as_slice());
        Ok(())
    })
}

/// Inverse dynamics `τ = D(q) q̈ + C(q, q̇)` ([`alg::rnea()`]) of B states: `q`, `qd`, `qdd`,
/// `tau` are B × n row-major, `tau` is written. One [`Data`] per thread; allocates nothing per
/// row.
#[track_caller]
pub fn rnea(model: &Model, q: &[f64], qd: &[f64], qdd: &[f64], tau: &mut [f64]) {
    let n = model.dof();
    let b = rows_of("q", n, q.len());
    check_rows("qd", b, n, qd.len());
    check_rows("qdd", b, n, qdd.len());
    check_rows("tau", b, n, tau.len());
    let r = |i: usize| i * n..(i + 1) * n;
    infallible(for_rows(b, Rows { bufs: [tau], widths: [n] }, || Data::new(model), |data, i, [out]| {
        out.copy_from_slice(alg::rnea(model, data, &q[r(i)], &qd[r(i)], &qdd[r(i)]).as_slice());
        Ok(())
    }))
}

/// Mass matrices `D(q)` ([`alg::crba()`]) of B configurations: `q` is B × n row-major, `mass`
/// is B × n × n (row b is `D(q_b)`, symmetric, so row- and column-major alike) and is
/// written. One [`Data`] per thread; allocates nothing per row.
#[track_caller]
pub fn crba(model: &Model, q: &[f64], mass: &mut [f64]) {
    let n = model.dof();
    let b = rows_of("q", n, q.len());
    check_rows("mass", b, n * n, mass.len());
    infallible(for_rows(b, Rows { bufs: [mass], widths: [n * n] }, || Data::new(model), |data, i, [out]| {
        out.copy_from_slice(alg::crba(model, data, &q[i * n..(i + 1) * n]).as_slice());
        Ok(())
    }))
}

/// An n × n matrix into `out` row-major (row r, column c at `r n + c`).
fn copy_row_major(out: &mut [f64], m: &nalgebra::DMatrix<f64>) {
    let n = m.nrows();
    for (r, row) in out.chunks_exact_mut(n.max(1)).enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = m[(r, c)];
        }
    }
}

/// Inverse-dynamics derivatives ([`alg::rnea_derivatives`]) of B states: `q`, `qd`, `qdd` are
/// B × n row-major; `dtau_dq`, `dtau_dqd` and `mass` are B × n × n, row b holding `∂τ/∂q`,
/// `∂τ/∂q̇` and `D = ∂τ/∂q̈` at state b as row-major n × n matrices (NumPy's layout), and are
/// written. One [`Data`] per thread; allocates nothing per row.
#[track_caller]
pub fn rnea_derivatives(model: &Model, q: &[f64], qd: &[f64], qdd: &[f64], dtau_dq: &mut [f64], dtau_dqd: &mut [f64], mass: &mut [f64]) {
    let n = model.dof();
    let b = rows_of("q", n, q.len());
    check_rows("qd", b, n, qd.len());
    check_rows("qdd", b, n, qdd.len());
    check_rows("dtau_dq", b, n * n, dtau_dq.len());
    check_rows("dtau_dqd", b, n * n, dtau_dqd.len());
    check_rows("mass", b, n * n, mass.len());
    let r = |i: usize| i * n..(i + 1) * n;
    let out = Rows { bufs: [dtau_dq, dtau_dqd, mass], widths: [n * n; 3] };
    infallible(for_rows(b, out, || Data::new(model), |data, i, [dq, dqd, m]| {
        alg::rnea_derivatives(model, data, &q[r(i)], &qd[r(i)], &qdd[r(i)]);
        copy_row_major(dq, &data.dtau_dq);
        copy_row_major(dqd, &data.dtau_dqd);
        copy_row_major(m, &data.mass);
        Ok(())
    }))
}

/// Forward-dynamics derivatives ([`alg::forward_dynamics_derivatives`]) of B states: `q`,
/// `qd`, `tau` are B × n row-major; `dqdd_dq`, `dqdd_dqd` and `minv` are B × n × n, row b
/// holding `∂q̈/∂q`, `∂q̈/∂q̇` and `D⁻¹ = ∂q̈/∂τ` at state b as row-major n × n matrices, and
/// are written. One [`Data`] per thread; allocates nothing per row. A singular mass matrix is
/// a [`BatchError`] naming the first such row.
#[track_caller]
pub fn forward_dynamics_derivatives(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    dqdd_dq: &mut [f64],
    dqdd_dqd: &mut [f64],
    minv: &mut [f64],
) -> Result<(), BatchError<DynamicsError>> {
    let n = model.dof();
    let b = rows_of("q", n, q.len());
    check_rows("qd", b, n, qd.len());
    check_rows("tau", b, n, tau.len());
    check_rows("dqdd_dq", b, n * n, dqdd_dq.len());
    check_rows("dqdd_dqd", b, n * n, dqdd_dqd.len());
    check_rows("minv", b, n * n, minv.len());
    let r = |i: usize| i * n..(i + 1) * n;
    let out = Rows { bufs: [dqdd_dq, dqdd_dqd, minv], widths: [n * n; 3] };
    for_rows(b, out, || Data::new(model), |data, i, [dq, dqd, mi]| {
        alg::forward_dynamics_derivatives(model, data, &q[r(i)], &qd[r(i)], &tau[r(i)])?;
        copy_row_major(dq, &data.dqdd_dq);
        copy_row_major(dqd, &data.dqdd_dqd);
        copy_row_major(mi, &data.minv);
        Ok(())
    })
}

/// An optional output of `rows` rows of `*width` values: the buffer, or an empty one of width 0.
#[track_caller]
fn optional_rows<'a>(what: &str, buf: Option<&'a mut [f64]>, rows: usize, width: &mut usize) -> &'a mut [f64] {
    match buf {
        Some(buf) => {
            check_rows(what, rows, *width, buf.len());
            buf
        }
        None => {
            *width = 0;
            Default::default()
        }
    }
}

/// Where [`dual_arm_forward_dynamics`] writes, row-major: `qdd` (B × N12) and, where given,
/// the internal wrench ε, the object wrench Y and the wrenches f₁, f₂ the tools exert on the
/// object (B × 6 each; see [`cc::forward_dynamics`]).
#[derive(Debug, Default)]
pub struct DualArmOut<'a> {
    /// q̈, B × N12.
    pub qdd: &'a mut [f64],
    /// ε, B × 6 (world, at the object's centre of mass).
    pub eps: Option<&'a mut [f64]>,
    /// Y, B × 6 (world, at the object's centre of mass).
    pub y: Option<&'a mut [f64]>,
    /// f₁, B × 6 (world, at tool 1's origin).
    pub f1: Option<&'a mut [f64]>,
    /// f₂, B × 6 (world, at tool 2's origin).
    pub f2: Option<&'a mut [f64]>,
}

/// Closed-chain forward dynamics ([`cc::forward_dynamics`]) of B states: `q`, `qd`, `tau` are
/// B × N12 row-major (states on the constraint manifold, as for the single-state call);
/// results go to `out`. One [`DualArmData`] per thread; allocates nothing per row. A failure
/// (an arm's singular mass matrix, a rank-deficient A*) is a [`BatchError`] naming the first
/// failing row.
#[track_caller]
pub fn dual_arm_forward_dynamics(model: &DualArmModel, q: &[f64], qd: &[f64], tau: &[f64], out: DualArmOut<'_>) -> Result<(), BatchError<ClosedChainError>> {
    let n = model.dof();
    let b = rows_of("q", n, q.len());
    check_rows("qd", b, n, qd.len());
    check_rows("tau", b, n, tau.len());
    check_rows("qdd", b, n, out.qdd.len());
    // The outputs are those of two arms (f₁, f₂, a 6-vector ε): another k is refused (row 0).
    model.require_two_arms("the batch forward dynamics").map_err(|source| BatchError { row: 0, source })?;
    let mut widths = [n, 6, 6, 6, 6];
    let eps = optional_rows("eps", out.eps, b, &mut widths[1]);
    let y = optional_rows("y", out.y, b, &mut widths[2]);
    let f1 = optional_rows("f1", out.f1, b, &mut widths[3]);
    let f2 = optional_rows("f2", out.f2, b, &mut widths[4]);
    let bufs = [out.qdd, eps, y, f1, f2];
    let r = |i: usize| i * n..(i + 1) * n;
    for_rows(b, Rows { bufs, widths }, || DualArmData::new(model), |data, i, [qdd, eps, y, f1, f2]| {
        cc::forward_dynamics(model, data, &q[r(i)], &qd[r(i)], &tau[r(i)])?;
        qdd.copy_from_slice(data.qdd.as_slice());
        for (o, v) in [(eps, data.eps.as_slice()), (y, data.y.as_slice()), (f1, data.f[0].as_slice()), (f2, data.f[1].as_slice())] {
            if !o.is_empty() {
                o.copy_from_slice(v);
            }
        }
        Ok(())
    })
}

/// Where [`dual_arm_forward_dynamics_derivatives`] writes, each a row-major B × rows × N12
/// block (row b holding the matrix at state b in NumPy's layout, as
/// [`cc::ChainDerivatives`]): `[∂/∂q, ∂/∂q̇, ∂/∂τ]` of q̈ (N12 rows) and, where given, of ε,
/// Y, f₁ and f₂ (6 rows each).
#[derive(Debug, Default)]
pub struct DualArmDerivativesOut<'a> {
    /// `[∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂τ]`, B × N12 × N12 each.
    pub qdd: [&'a mut [f64]; 3],
    /// `[∂ε/∂q, ∂ε/∂q̇, ∂ε/∂τ]`, B × 6 × N12 each.
    pub eps: Option<[&'a mut [f64]; 3]>,
    /// `[∂Y/∂q, ∂Y/∂q̇, ∂Y/∂τ]`, B × 6 × N12 each.
    pub y: Option<[&'a mut [f64]; 3]>,
    /// `[∂f₁/∂q, ∂f₁/∂q̇, ∂f₁/∂τ]`, B × 6 × N12 each.
    pub f1: Option<[&'a mut [f64]; 3]>,
    /// `[∂f₂/∂q, ∂f₂/∂q̇, ∂f₂/∂τ]`, B × 6 × N12 each.
    pub f2: Option<[&'a mut [f64]; 3]>,
}

/// `m` (any shape) into `out` row-major.
fn copy_rows(out: &mut [f64], m: &nalgebra::DMatrix<f64>) {
    let c = m.ncols();
    for (r, row) in out.chunks_exact_mut(c.max(1)).enumerate() {
        for (k, x) in row.iter_mut().enumerate() {
            *x = m[(r, k)];
        }
    }
}

/// Closed-chain forward-dynamics derivatives ([`cc::forward_dynamics_derivatives`]) of B
/// states: `q`, `qd`, `tau` are B × N12 row-major; results go to `out`. One [`DualArmData`]
/// per thread; allocates nothing per row. A failure is a [`BatchError`] naming the first
/// failing row, as in [`dual_arm_forward_dynamics`].
#[track_caller]
pub fn dual_arm_forward_dynamics_derivatives(model: &DualArmModel, q: &[f64], qd: &[f64], tau: &[f64], out: DualArmDerivativesOut<'_>) -> Result<(), BatchError<ClosedChainError>> {
    let n = model.dof();
    let b = rows_of("q", n, q.len());
    check_rows("qd", b, n, qd.len());
    check_rows("tau", b, n, tau.len());
    let [a0, a1, a2] = out.qdd;
    for (what, buf) in [("qdd_dq", &*a0), ("qdd_dqd", &*a1), ("qdd_dtau", &*a2)] {
        check_rows(what, b, n * n, buf.len());
    }
    let mut widths = [n * n; 15];
    let mut bufs: [&mut [f64]; 15] = std::array::from_fn(|_| Default::default());
    [bufs[0], bufs[1], bufs[2]] = [a0, a1, a2];
    for (k, (name, group)) in [("eps", out.eps), ("y", out.y), ("f1", out.f1), ("f2", out.f2)].into_iter().enumerate() {
        let names = [format!("{name}_dq"), format!("{name}_dqd"), format!("{name}_dtau")];
        let mut group = group.map(|g| g.map(Some)).unwrap_or([None, None, None]);
        for (m, buf) in group.iter_mut().enumerate() {
            let slot = 3 + 3 * k + m;
            widths[slot] = 6 * n;
            bufs[slot] = optional_rows(&names[m], buf.take(), b, &mut widths[slot]);
        }
    }
    let r = |i: usize| i * n..(i + 1) * n;
    for_rows(b, Rows { bufs, widths }, || DualArmData::new(model), |data, i, outs| {
        let d = cc::forward_dynamics_derivatives(model, data, &q[r(i)], &qd[r(i)], &tau[r(i)])?;
        let mats = [
            &d.dqdd_dq, &d.dqdd_dqd, &d.dqdd_dtau, &d.deps_dq, &d.deps_dqd, &d.deps_dtau, &d.dy_dq, &d.dy_dqd, &d.dy_dtau,
            &d.df_dq[0], &d.df_dqd[0], &d.df_dtau[0], &d.df_dq[1], &d.df_dqd[1], &d.df_dtau[1],
        ];
        for (o, m) in outs.into_iter().zip(mats) {
            if !o.is_empty() {
                copy_rows(o, m);
            }
        }
        Ok(())
    })
}

/// Where [`dual_arm_reduced_forward_dynamics_derivatives`] writes, row-major (each matrix in
/// NumPy's layout, as [`cc::ReducedDerivatives`]; k = N12 − 6 pseudovelocities).
#[derive(Debug, Default)]
pub struct ReducedDerivativesOut<'a> {
    /// ν̇, B × k (the reduced model's own, [`cc::Reduction::nu_dot`]).
    pub nu_dot: &'a mut [f64],
    /// ε, B × 6 ([`cc::Reduction::eps`]).
    pub eps: &'a mut [f64],
    /// `[∂ν̇/∂q, ∂ν̇/∂ν, ∂ν̇/∂τ]`: B × k × N12, B × k × k, B × k × N12.
    pub dnu_dot: [&'a mut [f64]; 3],
    /// `[∂ε/∂q, ∂ε/∂ν, ∂ε/∂τ]` where given: B × 6 × N12, B × 6 × k, B × 6 × N12.
    pub deps: Option<[&'a mut [f64]; 3]>,
    /// `∂q̇/∂q` at fixed ν where given, B × N12 × N12.
    pub dqd_dq: Option<&'a mut [f64]>,
}

/// The reduced-order model's derivatives ([`cc::reduced_forward_dynamics_derivatives`]) of B
/// states with the pseudovelocities of `choice` (the same for every row; an automatic
/// selection is picked at each row's state, as the single call does): `q`, `qd`, `tau` are
/// B × N12 row-major; results go to `out`. One `DualArmData`, `Reduction` and
/// `ReducedDerivatives` per thread; allocates nothing per row when the choice holds its
/// selection or B; each row the single call, bit for bit. A failure is a [`BatchError`]
/// naming the first failing row.
#[track_caller]
pub fn dual_arm_reduced_forward_dynamics_derivatives(model: &DualArmModel, q: &[f64], qd: &[f64], tau: &[f64], choice: &cc::BChoice, out: ReducedDerivativesOut<'_>) -> Result<(), BatchError<ClosedChainError>> {
    let n = model.dof();
    let b = rows_of("q", n, q.len());
    check_rows("qd", b, n, qd.len());
    check_rows("tau", b, n, tau.len());
    model.require_two_arms("the batch reduced-model derivatives").map_err(|source| BatchError { row: 0, source })?;
    let k = n - model.constraint_dim();
    let [a0, a1, a2] = out.dnu_dot;
    for (what, buf, w) in [("nu_dot", &*out.nu_dot, k), ("eps", &*out.eps, 6), ("dnu_dot_dq", &*a0, k * n), ("dnu_dot_dnu", &*a1, k * k), ("dnu_dot_dtau", &*a2, k * n)] {
        check_rows(what, b, w, buf.len());
    }
    let mut widths = [k, 6, k * n, k * k, k * n, 6 * n, 6 * k, 6 * n, n * n];
    let mut bufs: [&mut [f64]; 9] = std::array::from_fn(|_| Default::default());
    [bufs[0], bufs[1], bufs[2], bufs[3], bufs[4]] = [out.nu_dot, out.eps, a0, a1, a2];
    let mut deps = out.deps.map(|g| g.map(Some)).unwrap_or([None, None, None]);
    for (m, (name, buf)) in ["deps_dq", "deps_dnu", "deps_dtau"].into_iter().zip(deps.iter_mut()).enumerate() {
        bufs[5 + m] = optional_rows(name, buf.take(), b, &mut widths[5 + m]);
    }
    bufs[8] = optional_rows("dqd_dq", out.dqd_dq, b, &mut widths[8]);
    let r = |i: usize| i * n..(i + 1) * n;
    let init = || (DualArmData::new(model), cc::Reduction::new(model), cc::ReducedDerivatives::new(model));
    for_rows(b, Rows { bufs, widths }, init, |(data, red, ws), i, outs| {
        let d = cc::reduced_forward_dynamics_derivatives(model, data, &q[r(i)], &qd[r(i)], &tau[r(i)], choice, red, ws)?;
        let [nu_dot, eps, rest @ ..] = outs;
        nu_dot.copy_from_slice(red.nu_dot.as_slice());
        eps.copy_from_slice(red.eps.as_slice());
        let mats = [&d.dnu_dot_dq, &d.dnu_dot_dnu, &d.dnu_dot_dtau, &d.deps_dq, &d.deps_dnu, &d.deps_dtau, &d.dqd_dq];
        for (o, m) in rest.into_iter().zip(mats) {
            if !o.is_empty() {
                copy_rows(o, m);
            }
        }
        Ok(())
    })
}

/// Where [`step_derivatives`] writes, row-major: the state each step reaches and its
/// Jacobians ([`crate::sim::StepDerivatives`]; each matrix row-major, row = output entry).
#[derive(Debug, Default)]
pub struct StepDerivativesOut<'a> {
    /// `q_{k+1}`, B × N12.
    pub q: &'a mut [f64],
    /// `q̇_{k+1}`, B × N12.
    pub qd: &'a mut [f64],
    /// `∂x_{k+1}/∂x_k`, B × 2·N12 × 2·N12.
    pub dx_dx: &'a mut [f64],
    /// `∂x_{k+1}/∂u`, B × 2·N12 × N12.
    pub dx_du: &'a mut [f64],
}

/// The step Jacobians ([`Simulation::step_derivatives_at`]) of `sim` from B states with B
/// torques: `q`, `qd`, `tau` are B × N12 row-major; results go to `out`. One
/// [`crate::sim::StepDerivatives`] per thread; allocates nothing per row; each row the single
/// call, bit for bit. A failure is a [`BatchError`] naming the first failing row.
#[track_caller]
pub fn step_derivatives<C: Controller + Sync>(sim: &Simulation<C>, q: &[f64], qd: &[f64], tau: &[f64], out: StepDerivativesOut<'_>) -> Result<(), BatchError<SimError>> {
    let n = sim.plant().dof();
    let b = rows_of("q", n, q.len());
    check_rows("qd", b, n, qd.len());
    check_rows("tau", b, n, tau.len());
    let widths = [n, n, 4 * n * n, 2 * n * n];
    for (what, len, w) in [("out.q", out.q.len(), widths[0]), ("out.qd", out.qd.len(), widths[1]), ("out.dx_dx", out.dx_dx.len(), widths[2]), ("out.dx_du", out.dx_du.len(), widths[3])] {
        check_rows(what, b, w, len);
    }
    let r = |i: usize| i * n..(i + 1) * n;
    let bufs = [out.q, out.qd, out.dx_dx, out.dx_du];
    for_rows(b, Rows { bufs, widths }, || crate::sim::StepDerivatives::new(sim.plant()), |ws, i, outs| {
        sim.step_derivatives_at(&q[r(i)], &qd[r(i)], &tau[r(i)], ws)?;
        let [oq, oqd, ox, ou] = outs;
        oq.copy_from_slice(&ws.q);
        oqd.copy_from_slice(&ws.qd);
        copy_rows(ox, &ws.dx_dx);
        copy_rows(ou, &ws.dx_du);
        Ok(())
    })
}

// --- run batches -----------------------------------------------------------------------

/// `f` of every item, in parallel (one task per item), results in the input order. For
/// sweeps whose items build their own runs (e.g. a simulation per initial state).
pub fn map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.par_iter().with_max_len(1).map(&f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    items.iter().map(f).collect()
}

/// `f` of every item, mutably, in parallel (one task per item), results in the input order.
pub fn map_mut<T: Send, R: Send>(items: &mut [T], f: impl Fn(&mut T) -> R + Sync) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.par_iter_mut().with_max_len(1).map(&f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    items.iter_mut().map(f).collect()
}

/// `a()` and `b()`, in parallel when the pool has room (one after the other without the
/// feature `parallel`): two batches of different kinds run together.
pub fn join<A: Send, B: Send>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B + Send) -> (A, B) {
    #[cfg(feature = "parallel")]
    {
        rayon::join(a, b)
    }
    #[cfg(not(feature = "parallel"))]
    (a(), b())
}

/// Run every simulation for `duration` seconds ([`Simulator::run`]: closed-chain
/// [`Simulation`]s, [`ContactSimulation`]s, or borrows of either), in parallel; each keeps
/// its record and state as if run alone. Returns each run's result in the input order (a
/// failed run keeps its record up to the failing step).
pub fn run_simulators<S: Simulator + Send>(sims: &mut [S], duration: f64) -> Vec<Result<(), S::Error>>
where
    S::Error: Send,
{
    map_mut(sims, |s| s.run(duration))
}

/// [`run_simulators`] of closed-chain simulations.
pub fn run_simulations<C: Controller + Send>(sims: &mut [Simulation<C>], duration: f64) -> Vec<Result<(), SimError>> {
    run_simulators(sims, duration)
}

/// [`run_simulators`] of contact simulations.
pub fn run_contact_simulations<T: Trajectory + Send>(sims: &mut [ContactSimulation<T>], duration: f64) -> Vec<Result<(), ContactSimError>> {
    run_simulators(sims, duration)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A size asked for again gets the same pool; only the last [`KEPT_POOLS`] sizes are kept;
    /// a pool still in use when it is released is handed out again rather than doubled; more
    /// than [`max_threads`] is refused.
    #[cfg(feature = "parallel")]
    #[test]
    fn pools_are_shared_and_bounded() {
        let k = |n| NonZeroUsize::new(n).unwrap();
        let a = pool(k(2)).unwrap();
        assert!(std::sync::Arc::ptr_eq(&a, &pool(k(2)).unwrap()));
        // Four other sizes push size 2 out of the kept ones, but `a` still holds it: the same
        // pool comes back.
        for n in 3..3 + KEPT_POOLS {
            pool(k(n)).unwrap();
        }
        assert!(std::sync::Arc::ptr_eq(&a, &pool(k(2)).unwrap()));
        drop(a);
        let too_many = max_threads() + 1;
        let err = with_threads(NonZeroUsize::new(too_many), || ()).unwrap_err();
        assert_eq!(err.threads, too_many);
        assert_eq!(err.reason, PoolFailure::TooMany { max: max_threads() });
        assert!(err.to_string().contains("at most"), "{err}");
    }

    /// Each pool thread builds at most one workspace, however many blocks it runs; rows are
    /// written in place.
    #[test]
    fn one_workspace_per_thread() {
        for threads in [1, 2, 3, 5] {
            for rows in [0, 1, 2, 7, 1000] {
                let built = AtomicUsize::new(0);
                let mut out = vec![0.0; rows * 2];
                with_threads(NonZeroUsize::new(threads), || {
                    for_rows(rows, Rows { bufs: [&mut out[..]], widths: [2] }, || built.fetch_add(1, Ordering::Relaxed), |_, b, [o]| {
                        o.copy_from_slice(&[b as f64, -(b as f64)]);
                        Ok::<(), Infallible>(())
                    })
                })
                .unwrap()
                .unwrap();
                let n = built.load(Ordering::Relaxed);
                let most = if cfg!(feature = "parallel") { threads.min(rows) } else { rows.min(1) };
                assert!(n <= most && (n > 0) == (rows > 0), "{threads} threads, {rows} rows: {n} workspaces");
                assert!(out.chunks(2).enumerate().all(|(b, o)| o == [b as f64, -(b as f64)]));
            }
        }
    }
}
