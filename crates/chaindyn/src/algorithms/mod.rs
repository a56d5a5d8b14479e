//! Rigid-body algorithms for one arm. Each reads `&Model`, writes `&mut Data` and allocates
//! nothing. Inputs are slices of length `model.dof()`; a wrong length is a caller bug and
//! panics with a message naming the argument and both sizes.

pub mod crba;
pub mod derivatives;
pub mod dynamics;
pub mod energy;
mod error;
pub mod frame_derivatives;
pub mod jacobian;
pub mod kinematics;
pub mod rnea;

pub use crba::crba;
pub use derivatives::{forward_dynamics_derivatives, rnea_derivatives};
pub use dynamics::{compute_all_terms, forward_dynamics, op_space};
pub use error::DynamicsError;
pub use energy::{kinetic_energy, potential_energy};
pub use frame_derivatives::{point_derivatives, PointDerivatives};
pub use jacobian::{jdot_qdot, jdot_qdot_spatial, tool_jacobian};
pub use kinematics::{forward_kinematics, frame_placements};
pub use rnea::{gravity_torques, nonlinear_effects, rnea};

#[track_caller]
#[inline]
pub(crate) fn check_len(what: &str, expected: usize, got: usize) {
    if expected != got {
        // invariant: a length is a documented precondition of the Rust functions (a caller's
        // bug, as in nalgebra); the bindings and the CLI check every length before calling.
        panic!("{what}: expected length {expected}, got {got}");
    }
}
