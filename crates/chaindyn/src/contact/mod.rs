//! Contact between a robot body and an environment body of unknown dynamics: Featherstone's
//! model and hybrid motion/force control (docs/theory.md §6, after R. Featherstone, "A dynamic
//! model of contact between a robot and an environment with unknown dynamics").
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
//! - [`robot`]: rigid arm and compliant-wrist robot bodies;
//! - [`control`]: the hybrid law eq. (13) and its motion and force channels;
//! - [`wrist`]: the arm behind a compliant wrist (operational-space flange tracking);
//! - [`sim`]: RK4 / semi-implicit Euler simulation of a rigid arm or a compliant-wrist robot,
//!   with projection and separation and tipping detection.

pub mod change_of_basis;
pub mod constraint;
pub mod control;
pub mod dynamics;
pub mod environment;
pub mod rigid_body;
pub mod robot;
pub mod sim;
pub mod subspace;
pub mod wrist;

pub use change_of_basis::{reciprocal_complement, ChangeOfBasis};
pub use constraint::{Contact, ContactGeometry, ContactKind, UnilateralState};
pub use control::{hybrid_force, Circle, ControlOutput, ForceProfile, Gains, HybridController, MotionFrame, MotionTarget, Posture, relative_acceleration_bias, Trajectory};
pub use dynamics::{contact_dynamics, ContactSolution};
pub use environment::{Environment, EnvironmentData, PassiveMechanism};
pub use rigid_body::{BodyAtPoint, RigidBody};
pub use robot::{arm_acceleration, arm_terms, arm_torque, CompliantWrist, RobotTerms};
pub use sim::{Integrator, OnSeparation, Record, SimOptions, Simulation, StepInfo};
pub use subspace::{BasisView, Subspace};
pub use wrist::{wrench_at, FlangeGains, WristRobot};
