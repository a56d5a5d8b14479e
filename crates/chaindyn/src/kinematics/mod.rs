//! Kinematics problems above the forward recursions of [`crate::algorithms`]: inverse
//! kinematics of one arm ([`inverse()`]).
//!
//! The Model/Data split holds here too: an [`IkWorkspace`] made once from a [`Model`] holds
//! every buffer (an arm [`Data`], the current, trial and best configurations, the error
//! Jacobian), so that [`inverse()`] allocates nothing after it is built (except the error it
//! returns when nothing is found).
//!
//! ```no_run
//! use chaindyn::kinematics::{inverse, IkOptions, IkWorkspace};
//! use chaindyn::{algorithms, ArmOptions, Data, Model};
//! let model = Model::from_urdf_file("ur5.urdf", &ArmOptions::new("tool0")).unwrap();
//! let mut data = Data::new(&model);
//! algorithms::forward_kinematics(&model, &mut data, &[0.3, -1.2, 1.5, -0.4, 1.1, 0.2]);
//! let target = data.tool_pose; // a reachable world pose of the tool frame
//! let mut ws = IkWorkspace::new(&model);
//! let q = inverse(&model, &mut ws, &target, None, &IkOptions::default()).unwrap();
//! assert_eq!(q.len(), 6);
//! ```
//!
//! [`Model`]: crate::Model
//! [`Data`]: crate::Data

mod error;
pub mod inverse;

pub use error::IkError;
pub use inverse::{inverse, inverse_cancellable, pose_error, pose_error_jacobian, so3_left_jacobian_inverse, IkOptions, IkStats, IkWorkspace, DEFAULT_IK_SEED, MAX_IK_ITERATIONS, MAX_IK_RESTARTS};
