//! Controllers built on the models:
//!
//! - [`decoupled`], [`reference`](mod@reference): Unseren's decoupled position / internal-force control of the
//!   two-arm closed chain (docs/theory.md §5), with its references and schedules;
//! - [`hybrid`]: Featherstone's hybrid motion/force law of a robot in contact, eq. (13), with
//!   its motion and force channels (docs/theory.md §6);
//! - [`wrist`]: the arm behind a compliant wrist (operational-space flange tracking);
//! - [`internal_force`]: friction- and limit-aware choice of the decoupled controller's
//!   internal wrench and load distribution, on the small quadratic-program solver [`qp`].

mod damping;
pub mod decoupled;
pub mod hybrid;
pub mod internal_force;
pub mod qp;
pub mod reference;
pub mod wrist;

pub use damping::{check_damping, DampingError};
pub use decoupled::derivatives::{ControllerDerivatives, POSE_INPUTS};
pub use decoupled::{DecoupledController, GainError, Gains, MotionReduction};
pub use internal_force::{ForceObjective, ForcePolicy, ForcePolicyError, ForceReport, InternalForceArgError, InternalForceArgs, InternalForceKind, InternalForcePolicy, LoadDistribution, PolicyStatus};
pub use hybrid::{hybrid_force, AnyTrajectory, Circle, ControlOutput, ForceProfile, HybridController, HybridGains, MotionFrame, MotionTarget, Posture, relative_acceleration_bias, Trajectory};
pub use reference::{min_jerk, PoseReference, PoseSample, Schedule, WrenchReference};
pub use wrist::{wrench_at, FlangeGains, WristRobot};
