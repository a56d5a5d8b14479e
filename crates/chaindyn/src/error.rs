//! Typed errors. Each names the offending element so that a CLI can show it as one line.
//!
//! Each layer's errors sit beside it (the model's in [`crate::model`], the dynamics
//! algorithms' in [`crate::algorithms`], inverse kinematics' in [`crate::kinematics`], the
//! closed chain's in [`crate::closed_chain`], the contact model's in [`crate::contact`], the
//! simulators' in [`crate::sim`]); this module gathers them under one path.

pub use crate::algorithms::DynamicsError;
pub use crate::closed_chain::{ClosedChainError, GraspContactError, GraspError};
pub use crate::contact::ContactError;
pub use crate::frictional::{FrictionalError, LcpError};
pub use crate::kinematics::IkError;
pub use crate::model::{FileKind, JointLimitViolation, LimitKind, ModelError, NumberRule, ReadFailure, VectorProblem};
pub use crate::num::Num;
pub use crate::sim::ReplayError;
pub use crate::sim::{ContactSimError, ContactSimOptionsError, Divergence, RunLengthError, SimError, SimOptionsError, MAX_RECORD_BYTES, MAX_RUN_STEPS};
