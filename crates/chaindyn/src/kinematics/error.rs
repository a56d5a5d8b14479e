//! Why inverse kinematics returns no configuration.

use crate::num::Num;
use crate::spatial::PoseError;

/// Why inverse kinematics ([`crate::kinematics::inverse()`]) returned no configuration. `arm`
/// is the name the workspace was given ([`crate::kinematics::IkWorkspace::set_arm_name`]),
/// by default the chain `base_link → tip_link`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    /// No run (from the seed, then from random configurations within the limits) brought the
    /// residual to the tolerance. The residuals are those of the best configuration found,
    /// `best`, which is within the joint limits.
    #[error("inverse kinematics of arm '{arm}': no configuration within the joint limits reaches the target; best residual {position_error:.3e} m, {orientation_error:.3e} rad after {runs} runs (is the target out of reach?)")]
    NotFound {
        /// The arm's name.
        arm: String,
        /// Position residual of the best configuration (m).
        position_error: f64,
        /// Orientation residual of the best configuration (rad).
        orientation_error: f64,
        /// Runs made: the one from the seed and the restarts.
        runs: usize,
        /// The best configuration found (within the joint limits).
        best: Vec<f64>,
    },
    /// The target is not a rigid transform.
    #[error("inverse kinematics of arm '{arm}': the target pose is not a rigid transform: {source}")]
    BadTarget {
        /// The arm's name.
        arm: String,
        /// What is wrong with the pose.
        source: PoseError,
    },
    /// The seed does not have one value per joint.
    #[error("inverse kinematics of arm '{arm}': the seed has length {got}, expected {expected} (one value per joint)")]
    SeedLength {
        /// The arm's name.
        arm: String,
        /// The arm's degrees of freedom.
        expected: usize,
        /// The seed's length.
        got: usize,
    },
    /// A seed value is NaN or infinite.
    #[error("inverse kinematics of arm '{arm}': seed value {} of joint '{joint}' is not finite", Num(*.value))]
    SeedNotFinite {
        /// The arm's name.
        arm: String,
        /// The joint's name.
        joint: String,
        /// The value given.
        value: f64,
    },
    /// An option outside its range ([`crate::kinematics::IkOptions`]).
    #[error("inverse kinematics option {what}: expected {rule}, got {}", Num(*.value))]
    BadOption {
        /// The option's name.
        what: &'static str,
        /// What it must be.
        rule: &'static str,
        /// The value given.
        value: f64,
    },
    /// An iteration or restart count above its bound
    /// ([`crate::kinematics::MAX_IK_ITERATIONS`], [`crate::kinematics::MAX_IK_RESTARTS`]),
    /// which keeps one call within seconds.
    #[error("inverse kinematics option {what}: expected at most {max}, got {value}")]
    OptionTooLarge {
        /// The option's name.
        what: &'static str,
        /// The value given.
        value: usize,
        /// Its bound.
        max: usize,
    },
    /// The caller's cancellation hook stopped the search
    /// ([`crate::kinematics::inverse_cancellable`]).
    #[error("inverse kinematics of arm '{arm}': cancelled after {runs} runs")]
    Cancelled {
        /// The arm's name.
        arm: String,
        /// Runs finished before it stopped.
        runs: usize,
    },
}

impl IkError {
    /// The same error naming the arm `name` (a front end's own name for it).
    pub fn with_arm(mut self, name: &str) -> IkError {
        match &mut self {
            IkError::NotFound { arm, .. } | IkError::BadTarget { arm, .. } | IkError::SeedLength { arm, .. } | IkError::SeedNotFinite { arm, .. } | IkError::Cancelled { arm, .. } => {
                *arm = name.to_string();
            }
            IkError::BadOption { .. } | IkError::OptionTooLarge { .. } => {}
        }
        self
    }
}
