//! The rule of a viscous joint damping `D`: one finite value ≥ 0 per joint. It is the rule of
//! the damping a closed-chain simulation gives its joints ([`crate::sim::SimOptions::damping`],
//! whose error carries it as [`crate::sim::SimOptionsError::Damping`] and
//! [`crate::sim::SimOptionsError::DampingLength`]) and of the damping the decoupled controller
//! cancels ([`super::DecoupledController::set_damping_compensation`]); it sits here, below both.

use crate::num::Num;

/// A viscous joint damping that cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DampingError {
    /// Not one value per joint.
    #[error("damping: expected {expected} values, got {got}")]
    Length {
        /// The number of joints.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// `damping[joint]` is negative or not finite.
    #[error("damping must be finite and non-negative, got {} for joint {joint}", Num(*.value))]
    Value {
        /// The joint (0-based).
        joint: usize,
        /// The value given (N m s/rad or N s/m).
        value: f64,
    },
}

/// Check a viscous joint damping for `dof` joints: one finite value ≥ 0 per joint (the first
/// joint that is not, by index).
pub fn check_damping(damping: &[f64], dof: usize) -> Result<(), DampingError> {
    if damping.len() != dof {
        return Err(DampingError::Length { expected: dof, got: damping.len() });
    }
    match damping.iter().enumerate().find(|(_, x)| !(x.is_finite() && **x >= 0.0)) {
        Some((joint, &value)) => Err(DampingError::Value { joint, value }),
        None => Ok(()),
    }
}
