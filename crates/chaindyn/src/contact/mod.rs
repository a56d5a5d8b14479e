//! Contact between a robot body and an environment body of unknown dynamics: Featherstone's
//! model (docs/theory.md §6, after R. Featherstone, "A dynamic model of contact between a robot
//! and an environment with unknown dynamics"). The hybrid controller built on it is in
//! [`crate::control::hybrid`] and [`crate::control::wrist`], its simulation in
//! [`crate::sim::contact`].
//!
//! All 6-vectors are spatial, world-aligned at the contact point P, `[linear; angular]`; the
//! scalar product of a motion and a force is `mᵀ f`.
//!
//! - [`subspace`]: a basis of k ≤ 6 columns in fixed-size storage;
//! - [`change_of_basis`]: `S₁, S₂, T₁, T₂`, `Φ₁₁ʳ, Φ₂₂ʳ`, `X_m, X_f` and the fixed rule for T₂;
//! - [`dynamics`]: eq. (12), `fᶜ = T₂ f₂ᶜ`, and both bodies' accelerations (eqs. (1)–(2));
//! - [`constraint`]: point, face and custom contacts, `Ṡᶜ α`, position-level error;
//! - [`rigid_body`]: one free rigid body's `Φ`, `b` at a point;
//! - [`environment`]: fixed, free-body and passive-mechanism environments (true dynamics);
//! - [`robot`]: rigid arm and compliant-wrist robot bodies.

pub mod change_of_basis;
pub mod constraint;
pub mod dynamics;
pub mod environment;
mod error;
pub mod rigid_body;
pub mod robot;
pub mod subspace;

pub use change_of_basis::{reciprocal_complement, ChangeOfBasis};
pub use constraint::{Contact, ContactGeometry, ContactKind, UnilateralState};
pub use dynamics::{contact_dynamics, ContactSolution};
pub use error::ContactError;
pub use environment::{Environment, EnvironmentData, PassiveMechanism};
pub use rigid_body::{BodyAtPoint, RigidBody};
pub use robot::{arm_acceleration, arm_terms, arm_torque, CompliantWrist, RobotTerms};
pub use subspace::{BasisView, Subspace};
