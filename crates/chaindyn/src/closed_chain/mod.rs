//! k ≥ 2 arms rigidly holding one rigid object:
//! Unseren's closed-chain model (docs/theory.md §2–§4, Unseren Part 2).
//!
//! - [`object`]: the held object and its grasp frames;
//! - [`model`]: the description ([`DualArmModel`]) and its workspace ([`DualArmData`]);
//! - [`terms()`]: `D*`, `C`, `H_A*`, `H_B* q̇`, `A*`, `Ȧ* q̇`, `G`, `Λ`, `L_i`, `J'_i`, `β_i`;
//! - [`derivatives`]: analytic derivatives of the forward dynamics (docs/derivatives.md §7);
//! - [`dynamics`]: forward dynamics by the Schur complement (eq. (21) with eq. (7));
//! - [`internal`]: the internal wrench ε read as grasp wrenches and tensions between grasps;
//! - [`reduction`]: pseudovelocities and the reduced-order model (eqs. (14)–(21));
//! - [`reduced_derivatives`]: analytic derivatives of the reduced-order model
//!   (docs/derivatives.md §9);
//! - [`closure`]: closure error and projection onto the constraint manifold (docs/theory.md §7);
//! - [`grasp`]: the configuration that closes the chain at a given object pose;
//! - [`grasp_contact`]: what a grasp can transmit (rigid, friction patch, point, suction) and
//!   the margin of a wrench against it.

pub mod closure;
mod derivative_data;
pub mod derivatives;
pub mod dynamics;
mod error;
pub mod grasp;
pub mod grasp_contact;
pub mod internal;
pub mod model;
pub mod object;
pub mod reduced_derivatives;
pub mod reduction;
pub mod terms;

pub use closure::{closure_error, closure_errors, project_configuration, project_velocity};
pub use derivative_data::ChainDerivatives;
pub use derivatives::forward_dynamics_derivatives;
pub use dynamics::forward_dynamics;
pub use error::{ClosedChainError, GraspContactError, GraspError};
pub use grasp::GraspWorkspace;
pub use grasp_contact::{grasp_load, Binding, ContactMargin, GraspContact, GraspLoad};
pub use internal::{eps_from_internal_grasp_wrenches, eps_from_pair_tensions, internal_grasp_wrenches, pair_tensions, squeeze_towards_centre, PairTension, SqueezeError};
pub use model::{DualArmData, DualArmModel};
pub use object::RigidObject;
pub use reduced_derivatives::{reduced_forward_dynamics_derivatives, ReducedDerivatives};
pub use reduction::{reduce, reduced_forward_dynamics, BChoice, Reduction};
pub use terms::{inertia_matrix_general, kinematic_terms, terms};
