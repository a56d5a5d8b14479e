//! The frictional grasp plant: a free rigid object held by tools through unilateral contacts
//! with Coulomb friction (and welds), stepped at the velocity level with exact contact
//! conditions (docs/frictional_plant.md).
//!
//! - [`lcp`]: a dense Lemke solver with the lexicographic anti-cycling rule;
//! - [`stepper`]: one step of a generic system (`v`, `M`, contact and weld rows): the
//!   Stewart–Trinkle LCP with a four-generator friction pyramid, solved and checked;
//! - [`plant`]: the free object and kinematic tools, their grasps turned into those rows;
//! - [`arms`]: the two arms of a [`crate::closed_chain::DualArmModel`] coupled to the object.

pub mod arms;
pub mod error;
pub mod lcp;
pub mod plant;
pub mod stepper;

pub use arms::ArmsPlant;
pub use error::{FrictionalError, LcpError};
pub use lcp::Lemke;
pub use plant::{FrictionalPlant, Grasp, ObjectState, PlantStep, Tool};
pub use stepper::{ContactImpulse, ContactState, ContactStepper, NormalLaw, SolveReport};
