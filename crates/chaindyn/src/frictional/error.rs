//! The errors of the frictional plant: its LCP solver's and its stepper's.

use crate::closed_chain::GraspContactError;
use crate::num::Num;

/// Why the Lemke solver ([`super::lcp::Lemke`]) gave no solution.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LcpError {
    /// The problem has more rows than the solver's workspace.
    #[error("LCP of {size} rows exceeds the solver's capacity of {capacity}")]
    TooLarge {
        /// Rows asked for.
        size: usize,
        /// Rows the workspace holds.
        capacity: usize,
    },
    /// An entry of the matrix or of the vector is NaN or infinite.
    #[error("LCP {what} entry {index} is not finite: {}", Num(*.value))]
    NotFinite {
        /// `"matrix"` or `"vector"`.
        what: &'static str,
        /// Its index (row-major for the matrix).
        index: usize,
        /// The value.
        value: f64,
    },
    /// The pivot limit was reached before a solution (cycling or a very hard problem).
    #[error("LCP solver stopped after {pivots} pivots without a solution (the limit)")]
    PivotLimit {
        /// Pivots made.
        pivots: usize,
    },
    /// Lemke's path ended on a secondary ray: no positive entry in the entering column (for a
    /// copositive-plus matrix, the LCP has no solution).
    #[error("LCP solver ended on a ray after {pivots} pivots: no solution found")]
    Ray {
        /// Pivots made.
        pivots: usize,
    },
}

/// Why a step of the frictional plant failed. The state is left as it was before the step.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FrictionalError {
    /// The contact LCP could not be solved.
    #[error("contact impulses: {0}")]
    Lcp(#[from] LcpError),
    /// The solver's result failed the check of its conditions (see [`super::stepper::LCP_TOLERANCE`]).
    #[error("contact impulses unverified: {what} residual {} exceeds {}", Num(*.residual), Num(*.tolerance))]
    Unverified {
        /// Which condition: `"complementarity"`, `"cone"`, `"penetration"` or `"sign"`.
        what: &'static str,
        /// Its largest normalised residual.
        residual: f64,
        /// The tolerance.
        tolerance: f64,
    },
    /// The mass matrix is not symmetric positive definite (a Cholesky pivot ≤ 0 or not finite).
    #[error("mass matrix is not positive definite: pivot {index} is {}", Num(*.pivot))]
    MassNotSpd {
        /// The pivot's row.
        index: usize,
        /// Its value.
        pivot: f64,
    },
    /// The bilateral (weld) rows are dependent: `G M⁻¹ Gᵀ` is singular.
    #[error("weld rows are dependent: pivot {index} of G M⁻¹ Gᵀ is {}", Num(*.pivot))]
    WeldsDependent {
        /// The pivot's row.
        index: usize,
        /// Its value.
        pivot: f64,
    },
    /// More contacts, weld rows or coordinates than the stepper was built for, or a row of the
    /// wrong length.
    #[error("{what}: {requested} exceeds the capacity {capacity}")]
    Capacity {
        /// What overflowed.
        what: &'static str,
        /// Asked for.
        requested: usize,
        /// Available.
        capacity: usize,
    },
    /// An input number is NaN or infinite, or out of its range.
    #[error("{what} must be {rule}, got {}", Num(*.value))]
    BadNumber {
        /// Which input.
        what: &'static str,
        /// The rule it breaks (`"finite"`, `"finite and > 0"`, …).
        rule: &'static str,
        /// The value.
        value: f64,
    },
    /// A grasp's contact model is invalid.
    #[error("grasp {index}: {source}")]
    Contact {
        /// The grasp's index.
        index: usize,
        /// The model's error.
        source: GraspContactError,
    },
    /// A grasp names a tool that does not exist.
    #[error("grasp {index} names tool {tool}, but there are {tools} tools")]
    NoSuchTool {
        /// The grasp's index.
        index: usize,
        /// The tool it names.
        tool: usize,
        /// The number of tools.
        tools: usize,
    },
    /// The closed chain cannot be coupled: the arms' plant is written for two arms
    /// ([`crate::closed_chain::ClosedChainError::NeedsTwoArms`] for another count).
    #[error("{0}")]
    ClosedChain(#[from] crate::closed_chain::ClosedChainError),
}
