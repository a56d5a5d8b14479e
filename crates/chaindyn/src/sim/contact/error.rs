//! Why a contact simulation cannot use its options ([`ContactSimOptionsError`]) or stops
//! ([`ContactSimError`]); the contact model's own failures are [`ContactError`], which a run
//! error carries unchanged.

use crate::contact::ContactError;
use crate::model::JointLimitViolation;
use crate::num::Num;
use crate::sim::RunLengthError;
#[cfg(doc)]
use super::{ContactSimOptions, ContactSimulation};

/// A contact simulation option that cannot be used ([`ContactSimOptions::check`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ContactSimOptionsError {
    /// A value that must be positive and finite is not.
    #[error("{what}: expected a finite value > 0, got {}", Num(*.value))]
    NotPositive {
        /// The argument.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// A count above its bound (`projection_iterations` above
    /// [`crate::sim::MAX_PROJECTION_ITERATIONS`]).
    #[error("{what}: expected at most {max}, got {value}")]
    TooLarge {
        /// The argument.
        what: &'static str,
        /// The value given.
        value: usize,
        /// Its bound.
        max: usize,
    },
    /// A value that must be finite and non-negative is not (a posture gain).
    #[error("{what}: expected a finite value ≥ 0, got {value}")]
    NotNonNegative {
        /// The argument.
        what: &'static str,
        /// The value given.
        value: f64,
    },
}

/// Why a contact simulation cannot be built or a step or run stopped. The record up to the
/// failing step is kept. A failure of the contact model and an option that cannot be used read
/// as their own errors.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ContactSimError {
    /// A contact computation failed (the robot's or the environment's dynamics, the change of
    /// basis, the contact problem, the controller).
    #[error(transparent)]
    Contact(#[from] ContactError),
    /// An option cannot be used (from [`ContactSimulation::new`]).
    #[error(transparent)]
    Options(#[from] ContactSimOptionsError),
    /// The projection onto the contact constraint did not converge.
    #[error("projection onto the contact did not converge: constraint error {error:.3e} after {iterations} iterations")]
    ProjectionFailed {
        /// The norm of the constraint error left.
        error: f64,
        /// The iterations done.
        iterations: usize,
    },
    /// The unilateral contact separates: keeping it would need a pulling force.
    #[error("contact separates at t = {time:.6} s (step {step}): the normal contact force would be {force:.6e} N, so the robot would have to pull on the surface")]
    Separation {
        /// Simulated time of the step (s).
        time: f64,
        /// The step's index.
        step: usize,
        /// The (negative) normal force coordinate (N).
        force: f64,
    },
    /// A face contact tips over: its centre of pressure leaves the face.
    #[error("contact tips over at t = {time:.6} s (step {step}): the centre of pressure ({cop_x:.6e}, {cop_y:.6e}) m in the face's axes leaves the face (half-extents {half_x:.6e}, {half_y:.6e}) m")]
    Tipping {
        /// Simulated time of the step (s).
        time: f64,
        /// The step's index.
        step: usize,
        /// Centre of pressure along the face's x axis (m).
        cop_x: f64,
        /// Centre of pressure along the face's y axis (m).
        cop_y: f64,
        /// The face's half-extent along x (m).
        half_x: f64,
        /// The face's half-extent along y (m).
        half_y: f64,
    },
    /// A joint of the robot's initial state (or of a state given to `set_arm_state`) is
    /// outside its position limits or beyond its velocity limit: as given, or (`projected`)
    /// once projected onto the contact.
    #[error("initial state{}: {violation}", if *projected { " (projected onto the contact)" } else { "" })]
    OutsideLimits {
        /// The state that was checked is the projected one, not the one given.
        projected: bool,
        /// The joint, the value and the limit.
        violation: JointLimitViolation,
    },
    /// A run with the limit policy "stop" reached a recorded row with a joint beyond a limit
    /// (the row is recorded).
    #[error("joint limit reached at t = {time:.6} s (step {step}): {violation}")]
    Limit {
        /// Simulated time of the row (s).
        time: f64,
        /// The step's index (the row's state is the one after that many steps).
        step: usize,
        /// The first joint beyond a limit (lowest index; position before velocity).
        violation: JointLimitViolation,
    },
    /// The run was refused before it started because of its length.
    #[error("{0}")]
    RunLength(#[from] RunLengthError),
}
