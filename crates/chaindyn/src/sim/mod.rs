//! Time simulation (docs/theory.md §7).
//!
//! - [`closed_chain`]: two arms holding an object, driven by a [`Controller`], with RK4 or
//!   semi-implicit Euler, projection onto the constraint manifold after every step, joint
//!   damping and torque limits, and a per-step [`Record`].

pub mod closed_chain;
pub mod record;

pub use closed_chain::{Controller, Integrator, SimError, SimOptions, Simulation, ZeroTorque};
pub use record::Record;
