//! The main types in one import, for applications and examples:
//!
//! ```
//! use chaindyn::prelude::*;
//!
//! let arm: Model = chaindyn::models::panda();
//! let mut data = Data::new(&arm);
//! let q = vec![0.0; arm.dof()];
//! let tau = chaindyn::algorithms::rnea(&arm, &mut data, &q, &q, &q);
//! assert_eq!(tau.len(), 7);
//!
//! let options = SimOptions { dt: 5e-4, ..SimOptions::DEFAULT };
//! assert!(options.check(14).is_ok());
//! ```
//!
//! It holds the models and their data, the spatial types, the closed chain (model, data,
//! object, grasp contacts), the controllers and their references and policies, both
//! simulators with their options, records, summaries and checks, inverse kinematics' options,
//! and the error types a caller handles. Algorithms stay in their modules
//! ([`crate::algorithms`], [`crate::closed_chain`], [`crate::contact`]), which name what
//! they compute.

pub use crate::closed_chain::{DualArmData, DualArmModel, GraspContact, RigidObject};
pub use crate::control::{
    DecoupledController, ForcePolicy, Gains, HybridController, HybridGains, InternalForcePolicy, LoadDistribution, PoseReference, Schedule,
    WrenchReference,
};
pub use crate::contact::{Contact, Environment};
pub use crate::kinematics::IkOptions;
pub use crate::model::{ArmOptions, Model};
pub use crate::sim::{
    CheckReport, Checks, ContactChecks, ContactRecord, ContactRunSummary, ContactSimError, ContactSimOptions, ContactSimulation, Controller, Integrator,
    Record, RunSummary, SimError, SimOptions, Simulation, Simulator, ZeroTorque,
};
pub use crate::spatial::{Vec6, SE3};
pub use crate::{ClosedChainError, ContactError, Data, DynamicsError, GraspError, IkError, ModelError};
