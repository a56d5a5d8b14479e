//! Time simulation (docs/theory.md §7).
//!
//! - [`closed_chain`]: two arms holding an object, driven by a [`Controller`], with RK4 or
//!   semi-implicit Euler, projection onto the constraint manifold after every step, joint
//!   damping and torque limits, and a per-step [`Record`];
//! - [`contact`]: a rigid arm or a compliant-wrist robot in contact with an environment, under
//!   the hybrid controller, with RK4 or semi-implicit Euler, projection onto the contact, and
//!   separation and tipping detection (docs/theory.md §6–§7).

pub mod closed_chain;
pub mod contact;
pub mod record;

pub use closed_chain::{Controller, Integrator, SimError, SimOptions, Simulation, ZeroTorque};
pub use contact::{OnSeparation, StepInfo};
pub use record::Record;
