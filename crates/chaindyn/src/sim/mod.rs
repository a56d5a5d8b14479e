//! Time simulation (docs/theory.md §7).
//!
//! - [`closed_chain`]: two arms holding an object, driven by a [`Controller`], with RK4 or
//!   semi-implicit Euler, projection onto the constraint manifold after every step, joint
//!   damping and torque limits, and a per-step [`Record`];
//! - [`contact`]: a rigid arm or a compliant-wrist robot in contact with an environment, under
//!   the hybrid controller, with RK4 or semi-implicit Euler, projection onto the contact, and
//!   separation and tipping detection (docs/theory.md §6–§7).

//!
//! Both simulators share one vocabulary: an [`Integrator`], a fixed step `dt`, and
//! `run(duration)` in seconds. A run of `duration` seconds takes `round(duration / dt)` steps
//! ([`crate::RunLengthError::steps`]), so it ends within `dt / 2` of the requested time, a
//! duration of a whole number of steps gives exactly that number whatever the rounding of
//! `duration / dt`, and `run(dt)` is one step.
//!
//! **One row convention.** Both records ([`Record`], [`ContactRecord`]) hold K + 1 rows after
//! K steps: row k is the state after k steps (row 0 the initial state, row K the final one).
//! In the closed chain's record a row also holds what the controller commands at that state
//! and the plant's response to it (the torque of row k is the one step k + 1 applies); the
//! final state is evaluated once, recorded at the end of `run`, and that evaluation is reused
//! by the next step, so the controller is called once per state and a run in pieces records
//! the same rows as one run. With `record_every = k` (closed chain) the rows are the states
//! after 0, k, 2k, … steps. Every row carries per-joint limit flags ([`limits`]); a closed
//! chain's rows also carry each grasp's margin against its contact model ([`slip`]).

pub mod closed_chain;
pub mod contact;

/// The most iterations one projection onto the constraints may take, in both simulators
/// (the closed chain's `initial_projection_iterations` and `projection_iterations`, the
/// contact simulator's `projection_iterations`). Newton's method converges in a handful;
/// the bound keeps a projection that cannot reach its tolerance to a fraction of a second.
pub const MAX_PROJECTION_ITERATIONS: usize = 10_000;
pub mod checks;
mod error;
pub mod limits;
pub mod schema;
mod simulator;
pub mod slip;
pub mod summary;
mod summary_parts;
// The closed chain's record, also at its former path.
pub use closed_chain::record;

/// Fixed-step integrators of both simulators.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta (the torque or the commanded wrench held over the
    /// step).
    #[default]
    Rk4,
    /// Velocities first, then positions from the new velocities: `v += h v̇(x)`,
    /// `q += h q̇(q, v_new)` (one evaluation per step).
    SemiImplicitEuler,
}

crate::names::named!(Integrator { Rk4 => "rk4", SemiImplicitEuler => "euler" });

pub use closed_chain::{ChainController, ControlledStepDerivatives, Controller, Divergence, SimError, SimOptions, SimOptionsError, Simulation, StepDerivatives, ZeroTorque};
pub use closed_chain::{ReplayError, TorqueReplay};
pub use contact::{ContactRecord, ContactRestoreError, ContactSimError, ContactSimOptions, ContactSimOptionsError, ContactSimState, ContactSimulation, OnSeparation, StepInfo};
pub use error::{RunLengthError, MAX_RECORD_BYTES, MAX_RUN_STEPS};
pub use simulator::{Observer, Progress, Simulator, Streamed};
pub use limits::{LimitCounts, LimitKind, LimitPolicy};
pub use closed_chain::record::Record;
pub use slip::{DropPolicy, GraspPlant, SlipPolicy, DROP_DISTANCE, DROP_FALL_TIME, DROP_GAP};
pub use checks::{CheckReport, CheckResult, Checks, ContactChecks, ForceBound};
pub use summary::{ContactRunSummary, RunSummary};

/// A channel of a record: a vector of rows of one element type.
pub(crate) trait Channel {
    /// Bytes of one element.
    fn element_bytes(&self) -> usize;
    /// Reserve `additional` elements.
    fn reserve_elements(&mut self, additional: usize);
    /// Reserve `additional` elements, or report that the memory cannot be had.
    fn try_reserve_elements(&mut self, additional: usize) -> Result<(), std::collections::TryReserveError>;
    /// Drop every element, keeping the capacity.
    fn clear_elements(&mut self);
    /// Keep the first `len` elements.
    fn truncate_elements(&mut self, len: usize);
    /// The number of elements.
    fn element_count(&self) -> usize;
}

impl<T> Channel for Vec<T> {
    fn element_bytes(&self) -> usize {
        std::mem::size_of::<T>()
    }
    fn reserve_elements(&mut self, additional: usize) {
        self.reserve(additional);
    }
    fn try_reserve_elements(&mut self, additional: usize) -> Result<(), std::collections::TryReserveError> {
        self.try_reserve(additional)
    }
    fn clear_elements(&mut self) {
        self.clear();
    }
    fn truncate_elements(&mut self, len: usize) {
        self.truncate(len);
    }
    fn element_count(&self) -> usize {
        self.len()
    }
}
