//! # chaindyn
//!
//! Dynamics, simulation and control of robot arms that share a load or touch the world.
//!
//! The core follows the Model/Data split: a [`Model`] is an immutable arm description built
//! from URDF ([`Model::from_urdf_file`]); a [`Data`] made from it holds every per-call buffer.
//! Algorithms in [`algorithms`] read `&Model`, write `&mut Data` and allocate nothing.
//!
//! Conventions (docs/theory.md §1): 6-vectors are `[linear; angular]`; Jacobians are world-aligned
//! at the frame origin; `J̇q̇` is the classical acceleration bias.
//!
//! ```no_run
//! use chaindyn::{algorithms, ArmOptions, Data, Model};
//! let opts = ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.0).lock("panda_finger_joint2", 0.0);
//! let model = Model::from_urdf_file("panda.urdf", &opts).unwrap();
//! let mut data = Data::new(&model);
//! let q = model.neutral();
//! let d = algorithms::crba(&model, &mut data, &q);
//! println!("{d}");
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod algorithms;
pub mod batch;
pub mod closed_chain;
pub mod control;
pub mod contact;
pub mod data;
pub mod error;
mod linalg;
pub mod model;
pub mod names;
pub mod scenarios;
pub mod sim;
pub mod spatial;
mod trig;

/// The nalgebra this crate is built with, so that users need not pin the same version.
pub use nalgebra;
pub use data::Data;
pub use closed_chain::{DualArmData, DualArmModel, RigidObject};
pub use error::{ClosedChainError, ContactError, DynamicsError, ModelError, RunLengthError, MAX_RECORD_BYTES, MAX_RUN_STEPS};
pub use model::{ArmOptions, BodyRef, Frame, Joint, JointKind, Model};
pub use spatial::{Inertia, SpatialInertia, Vec6, SE3};
