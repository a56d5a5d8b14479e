//! Controllers built on the models: Unseren's decoupled position / internal-force control of
//! the two-arm closed chain (docs/theory.md §5), with its references and schedules.

pub mod decoupled;
pub mod reference;

pub use decoupled::{DecoupledController, Gains, MotionReduction};
pub use reference::{min_jerk, PoseReference, PoseSample, Schedule, WrenchReference};
