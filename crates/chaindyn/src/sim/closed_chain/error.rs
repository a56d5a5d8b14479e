//! Why a closed-chain simulation cannot use its options ([`SimOptionsError`]) or stops
//! ([`SimError`], which carries a [`ClosedChainError`] of the model with the time).

use crate::closed_chain::grasp_contact::Binding;
use crate::closed_chain::ClosedChainError;
use crate::control::DampingError;
use crate::model::JointLimitViolation;
use crate::num::Num;
use crate::sim::RunLengthError;
#[cfg(doc)]
use super::Simulation;
#[cfg(doc)]
use crate::sim::{LimitPolicy, SlipPolicy};

/// Why a run stopped early. The record up to the failing step is kept.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The state blew up.
    #[error("simulation diverged at t = {time:.4} s: {cause}")]
    Diverged {
        /// Time at which it was found (s).
        time: f64,
        /// What was found.
        cause: Divergence,
    },
    /// A closed-chain computation failed on the way.
    #[error("at t = {time:.4} s: {source}")]
    ClosedChain {
        /// Time of the step (s).
        time: f64,
        /// The failure.
        source: ClosedChainError,
    },
    /// With the limit policy [`LimitPolicy::Stop`]: the row of step `step` (recorded) has a
    /// joint beyond a limit.
    #[error("joint limit reached at t = {time:.4} s (step {step}): {violation}")]
    Limit {
        /// Time of the row (s).
        time: f64,
        /// Steps taken before that state.
        step: usize,
        /// The first joint beyond a limit (lowest index; position, then velocity, then torque).
        violation: JointLimitViolation,
    },
    /// With the slip policy [`SlipPolicy::Stop`]: at the row of step `step` (recorded), the
    /// wrench of arm `arm`'s tool is outside what its grasp can hold (a negative margin).
    #[error("grasp of arm {arm} lost at t = {time:.4} s (step {step}): margin {margin:.4}, {} binds", binding.name())]
    Slip {
        /// Time of the row (s).
        time: f64,
        /// Steps taken before that state.
        step: usize,
        /// The arm (1 or 2; arm 1 when both grasps are lost at that row).
        arm: usize,
        /// Its grasp's margin there (below 0).
        margin: f64,
        /// What binds there.
        binding: Binding,
    },
    /// A joint of the initial state is outside its position limits or beyond its velocity
    /// limit (from [`Simulation::new`]): as given, or (`projected`) once projected onto the
    /// closed chain.
    #[error("initial state{}: {violation}", if *projected { " (projected onto the closed chain)" } else { "" })]
    OutsideLimits {
        /// The state that was checked is the projected one, not the one given.
        projected: bool,
        /// The arm, the joint, the value and the limit.
        violation: JointLimitViolation,
    },
    /// An option or the initial state cannot be used (from [`Simulation::new`]).
    #[error("invalid simulation option: {0}")]
    Options(SimOptionsError),
    /// A step of the frictional plant failed (its contact solve; the state is the one before
    /// the step).
    #[error("at t = {time:.4} s: frictional plant: {source}")]
    Frictional {
        /// Time of the step (s).
        time: f64,
        /// The failure.
        source: crate::frictional::FrictionalError,
    },
    /// On the frictional plant: the object dropped out of the hands at `dropped` (s; every
    /// contact open, or a grasp slid away, [`crate::sim::DROP_GAP`],
    /// [`crate::sim::DROP_DISTANCE`]); the run ended at the row of step `step` (recorded), at
    /// once or after [`crate::sim::DROP_FALL_TIME`] of fall ([`crate::sim::DropPolicy`]).
    #[error("object dropped at t = {dropped:.4} s; run ended at t = {time:.4} s (step {step})")]
    Dropped {
        /// When the drop was found (s).
        dropped: f64,
        /// Time of the last row (s).
        time: f64,
        /// Steps taken before that state.
        step: usize,
    },
    /// A run refused before it starts: a bad duration, too many steps, a record too large.
    #[error("{0}")]
    RunLength(#[from] RunLengthError),
}

/// Why a closed-chain simulation diverged ([`crate::sim::SimError::Diverged`]).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum Divergence {
    /// The controller returned a non-finite torque for joint `joint` (0-based over N12).
    #[error("controller torque {joint} is not finite")]
    TorqueNotFinite {
        /// The joint (0-based over both arms).
        joint: usize,
        /// The torque returned.
        value: f64,
    },
    /// After the integration step, entry `index` of `quantity` (`"q"` or `"qd"`) is not finite.
    #[error("the state is not finite ({quantity}[{index}] = {})", Num(*.value))]
    StateNotFinite {
        /// `"q"` or `"qd"`.
        quantity: &'static str,
        /// The entry (0-based over both arms).
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The closure error after the step (before projection), `error` (the norm of the 6-vector
    /// [m; rad]), is above the option `max_closure_error` (or NaN).
    #[error("closure error {error:.3e} exceeds {max:.1e}")]
    ClosureError {
        /// The norm of the closure error (m and rad).
        error: f64,
        /// The option `max_closure_error`.
        max: f64,
    },
}

/// A closed-chain simulation option or initial state that cannot be used
/// ([`crate::sim::SimError::Options`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimOptionsError {
    /// The initial `q` and `q̇` must both have the chain's `expected` (N12) entries.
    #[error("initial state: expected {expected} joints, got q {q} and qd {qd}")]
    StateLength {
        /// N12.
        expected: usize,
        /// The length of `q`.
        q: usize,
        /// The length of `q̇`.
        qd: usize,
    },
    /// `dt` must be finite and positive.
    #[error("dt must be positive, got {}", Num(*.dt))]
    Dt {
        /// The step given (s).
        dt: f64,
    },
    /// `record_every` must be at least 1.
    #[error("record_every must be at least 1")]
    RecordEvery,
    /// The projections' iteration counts must be at least 1.
    #[error("initial_projection_iterations and projection_iterations must be at least 1")]
    ProjectionIterations,
    /// A projection's iteration count above [`crate::sim::MAX_PROJECTION_ITERATIONS`].
    #[error("{what}: expected at most {max}, got {value}")]
    TooManyIterations {
        /// The option's name.
        what: &'static str,
        /// The value given.
        value: usize,
        /// [`crate::sim::MAX_PROJECTION_ITERATIONS`].
        max: usize,
    },
    /// `damping` must have one value per joint (N12).
    #[error("damping: expected {expected} values, got {got}")]
    DampingLength {
        /// N12.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// `damping[joint]` is negative or not finite.
    #[error("damping must be finite and non-negative, got {} for joint {joint}", Num(*.value))]
    Damping {
        /// The joint (0-based over both arms).
        joint: usize,
        /// The value given (N m s/rad or N s/m).
        value: f64,
    },
    /// `projection_tol` or `max_closure_error` is not finite and positive.
    #[error("{what}: expected a finite value > 0, got {value}")]
    NotPositive {
        /// The option's name.
        what: &'static str,
        /// The value given.
        value: f64,
    },
}

impl SimOptionsError {
    /// Check a time step: finite and > 0 (the rule of [`crate::sim::SimOptions::dt`], which a
    /// front end may check before it builds the rest of the options).
    pub fn check_dt(dt: f64) -> Result<(), SimOptionsError> {
        if dt.is_finite() && dt > 0.0 {
            Ok(())
        } else {
            Err(SimOptionsError::Dt { dt })
        }
    }

    /// Check a viscous joint damping for `dof` joints: one finite value ≥ 0 per joint (the
    /// rule of [`crate::sim::SimOptions::damping`] and of the decoupled controller's damping
    /// compensation).
    pub fn check_damping(damping: &[f64], dof: usize) -> Result<(), SimOptionsError> {
        crate::control::check_damping(damping, dof).map_err(SimOptionsError::from)
    }
}

impl From<DampingError> for SimOptionsError {
    fn from(e: DampingError) -> Self {
        match e {
            DampingError::Length { expected, got } => SimOptionsError::DampingLength { expected, got },
            DampingError::Value { joint, value } => SimOptionsError::Damping { joint, value },
        }
    }
}

/// Why a torque schedule cannot be replayed ([`crate::sim::TorqueReplay::new`],
/// [`crate::sim::TorqueReplay::with_feedback`], [`crate::sim::TorqueReplay::with_internal_wrench`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// The number of joints is 0 or more than two arms of [`crate::model::MAX_DOF`].
    #[error("torque schedule: dof must be 1 to {max}, got {dof}")]
    Dof {
        /// The number given.
        dof: usize,
        /// Two arms of [`crate::model::MAX_DOF`].
        max: usize,
    },
    /// The step is not finite and positive.
    #[error("torque schedule: dt must be positive, got {}", Num(*.dt))]
    Dt {
        /// The step given (s).
        dt: f64,
    },
    /// An array does not hold a whole number of rows, or holds none.
    #[error("torque schedule: {what} has {got} values, expected a positive multiple of {per_row} (one row per state){}", match rows { Some(r) => format!(" for {r} rows"), None => String::new() })]
    Length {
        /// `"tau"`, `"gains"`, `"states"` or `"eps_ref"`.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The values of one row (dof, 2·dof·dof, 2·dof or 6).
        per_row: usize,
        /// The rows the torques have (for the gains and states), `None` for the torques.
        rows: Option<usize>,
    },
    /// A row beyond the schedule's.
    #[error("torque schedule: row {row} is beyond its {rows} rows")]
    Row {
        /// The row given.
        row: usize,
        /// The schedule's rows.
        rows: usize,
    },
    /// An entry is NaN or infinite.
    #[error("torque schedule: {what}[{row}][{index}] is not finite ({})", Num(*.value))]
    NotFinite {
        /// `"tau"`, `"gains"`, `"states"` or `"eps_ref"`.
        what: &'static str,
        /// Its row.
        row: usize,
        /// The entry within the row.
        index: usize,
        /// The value.
        value: f64,
    },
}
