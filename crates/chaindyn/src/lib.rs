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
//! ```
//! use chaindyn::{algorithms, models, ArmOptions, Data, Model};
//! // A shipped model (chaindyn::models), or your own URDF with Model::from_urdf_file:
//! let model: Model = models::panda();             // tip panda_hand, fingers locked at 0.02 m
//! let same = Model::from_urdf_str(
//!     models::PANDA_URDF,
//!     &ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.02).lock("panda_finger_joint2", 0.02),
//! )?;
//! assert_eq!(same.dof(), 7);
//! let mut data = Data::new(&model);                // every buffer, once
//! let q = model.neutral();
//! let m = algorithms::crba(&model, &mut data, &q).clone(); // no allocation inside
//! let tau = algorithms::rnea(&model, &mut data, &q, &[0.0; 7], &[1.0; 7]);
//! // τ = M q̈ + C + g: with q̇ = 0 and q̈ = 1, τ − g equals M·1.
//! let g = algorithms::gravity_torques(&model, &mut Data::new(&model), &q).clone();
//! for i in 0..7 {
//!     let row_sum: f64 = (0..7).map(|j| m[(i, j)]).sum();
//!     assert!((tau[i] - g[i] - row_sum).abs() < 1e-12);
//! }
//! # Ok::<(), chaindyn::ModelError>(())
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

/// The Rust examples of README.md, compiled and run by `cargo test` so that they stay true.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeExamples;

/// The Rust examples of docs/rust.md, compiled and run by `cargo test` like the README's.
#[cfg(doctest)]
#[doc = include_str!("../../../docs/rust.md")]
pub struct RustDocExamples;

pub mod algorithms;
pub mod batch;
pub mod closed_chain;
pub mod control;
pub mod contact;
pub mod data;
pub mod error;
pub mod frictional;
mod load;
pub mod kinematics;
mod linalg;
pub mod model;
pub mod models;
pub mod names;
mod num;
pub mod prelude;
// Test fixtures, behind the non-default `fixtures` feature that this repository's tests,
// benches and examples turn on: not part of the API of a `cargo add chaindyn`.
#[cfg(feature = "fixtures")]
#[doc(hidden)]
pub mod scenarios;
pub mod sim;
pub mod spatial;
// Saving and restoring as versioned bytes, behind the non-default `serde` feature.
#[cfg(feature = "serde")]
pub mod state;
pub mod tasks;
mod trig;

/// The nalgebra this crate is built with, so that users need not pin the same version.
pub use nalgebra;
pub use data::Data;
pub use closed_chain::{DualArmData, DualArmModel, RigidObject};
pub use error::{ClosedChainError, ContactError, DynamicsError, ModelError, RunLengthError, MAX_RECORD_BYTES, MAX_RUN_STEPS};
pub use error::{GraspError, IkError};
pub use model::{ArmOptions, BodyRef, Frame, Joint, JointKind, Model};
pub use spatial::{Inertia, SpatialInertia, Vec6, SE3};
