//! Why a closed-chain run stops.

use crate::closed_chain::grasp_contact::Binding;
use crate::error::{ClosedChainError, Divergence, RunLengthError, SimOptionsError};
use crate::sim::limits::JointLimitViolation;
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
    /// A run refused before it starts: a bad duration, too many steps, a record too large.
    #[error("{0}")]
    RunLength(#[from] RunLengthError),
}
