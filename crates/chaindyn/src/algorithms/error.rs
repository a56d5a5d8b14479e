//! Why a dynamics algorithm fails at a state.

/// A numerical failure of a dynamics algorithm at a given state.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// The Cholesky factorisation of the mass matrix failed at this state.
    #[error("mass matrix not positive definite at joint '{joint}' (pivot {index})")]
    SingularMassMatrix {
        /// The joint whose pivot is not positive.
        joint: String,
        /// Its index (0-based).
        index: usize,
    },
}
