//! Why a contact computation (the contact model, its bodies and the hybrid controller built on
//! it) cannot be done; why a contact simulation stops is [`crate::sim::ContactSimError`].

use crate::algorithms::DynamicsError;
use crate::num::Num;

/// Why a contact computation (Featherstone's model, docs/theory.md §6) cannot be done or continued.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ContactError {
    /// `Φʳ` is not positive definite at this state.
    #[error("Φʳ is not positive definite (Cholesky pivot {index}): the robot body has fewer than 6 degrees of motion freedom at the contact point, or is at a singularity; the change of basis does not apply")]
    NotSpd {
        /// The Cholesky pivot that failed (0-based).
        index: usize,
    },
    /// A given `Φʳ` is not symmetric.
    #[error("Φʳ is not symmetric (asymmetry {asymmetry:.3e})")]
    NotSymmetric {
        /// The largest `|Φʳ − Φʳᵀ|` entry.
        asymmetry: f64,
    },
    /// The columns of a basis are linearly dependent.
    #[error("the columns of {what} are linearly dependent (pivot {index})")]
    SubspaceRankDeficient {
        /// The basis (`"Sᶜ"`, `"T₂"`, …).
        what: &'static str,
        /// The column at which the rank is lost (0-based).
        index: usize,
    },
    /// A given `T₂` has the wrong number of columns.
    #[error("T₂ has {got} columns, expected 6 − (columns of Sᶜ) = {expected}")]
    WrongT2Size {
        /// 6 − the columns of `Sᶜ`.
        expected: usize,
        /// The columns given.
        got: usize,
    },
    /// A given `T₂` is not reciprocal to `Sᶜ`.
    #[error("T₂ is not reciprocal to Sᶜ: max |T₂ᵀ Sᶜ| = {residual:.3e}")]
    NotReciprocal {
        /// `max |T₂ᵀ Sᶜ|`.
        residual: f64,
    },
    /// `Φ₂₂ʳ + Φ₂₂ᵉ` is singular at this state.
    #[error("Φ₂₂ʳ + Φ₂₂ᵉ is singular (pivot {index})")]
    ContactSingular {
        /// The pivot that failed (0-based).
        index: usize,
    },
    /// The unilateral constraint index is not one of the contact's constraints.
    #[error("unilateral index {index} out of range for a contact with {d} constraints")]
    BadUnilateralIndex {
        /// The index given.
        index: usize,
        /// The contact's number of constraints.
        d: usize,
    },
    /// The robot's dynamics failed at this state.
    #[error("robot: {0}")]
    Robot(DynamicsError),
    /// The environment's dynamics failed at this state.
    #[error("environment: {0}")]
    Environment(DynamicsError),
    /// A per-joint environment option has the wrong length.
    #[error("environment option '{what}' has length {got}, expected {expected} (one per joint)")]
    OptionLength {
        /// The option's name.
        what: &'static str,
        /// The mechanism's joints.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A free body's mass is not positive and finite.
    #[error("free body: mass must be positive and finite, got {}", Num(*.mass))]
    BodyMass {
        /// The mass given (kg).
        mass: f64,
    },
    /// A free body's rotational inertia is not symmetric positive definite.
    #[error("free body: rotational inertia is not symmetric positive definite")]
    BodyInertia,
    /// The flange's operational-space inverse inertia is not positive definite at this state.
    #[error("the arm's flange operational-space inverse inertia Φ_F is not positive definite (Cholesky pivot {index}): the arm behind the wrist has fewer than 6 degrees of freedom at its flange, or is at a singularity")]
    FlangeNotSpd {
        /// The Cholesky pivot that failed (0-based).
        index: usize,
    },
    /// A face's half-extents are not positive and finite.
    #[error("face half-extents must be positive and finite, got ({}, {})", Num(*.x), Num(*.y))]
    BadFaceExtent {
        /// Half-extent given along x (m).
        x: f64,
        /// Half-extent given along y (m).
        y: f64,
    },
    /// An option was given for a kind of contact it does not apply to.
    #[error("{what} applies to {expected} contacts only")]
    WrongContactKind {
        /// The option.
        what: &'static str,
        /// The kind of contact it applies to.
        expected: &'static str,
    },
    /// A quaternion is not finite or too close to zero to be a rotation.
    #[error("{what}: the quaternion (w, x, y, z) = ({}, {}, {}, {}) is not a rotation (it must be finite with a norm of at least 1e-6; it is normalised on use)", Num(*.w), Num(*.x), Num(*.y), Num(*.z))]
    BadQuaternion {
        /// The argument.
        what: &'static str,
        /// Scalar part.
        w: f64,
        /// x component.
        x: f64,
        /// y component.
        y: f64,
        /// z component.
        z: f64,
    },
    /// A value that must be positive and finite is not.
    #[error("{what}: expected a finite value > 0, got {}", Num(*.value))]
    NotPositive {
        /// The argument.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// A value that must be finite and non-negative is not (a posture gain).
    #[error("{what}: expected a finite value ≥ 0, got {value}")]
    NotNonNegative {
        /// The argument.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// An entry that must be finite and non-negative is not.
    #[error("{what}[{index}]: expected a finite value ≥ 0, got {}", Num(*.value))]
    Negative {
        /// The argument.
        what: &'static str,
        /// The entry (0-based).
        index: usize,
        /// The value given.
        value: f64,
    },
    /// An entry that must be finite is NaN or infinite.
    #[error("{what}: expected finite values, got {} at index {index}", Num(*.value))]
    NotFinite {
        /// The argument.
        what: &'static str,
        /// The entry (0-based).
        index: usize,
        /// The value given.
        value: f64,
    },
    /// A circle's axis and start direction are zero or not perpendicular.
    #[error("circle: axis and u must be non-zero and perpendicular (|axis · u| = {dot:.3e} for the normalised vectors, at most 1e-9)")]
    CircleAxes {
        /// `|axis · u|` of the normalised vectors.
        dot: f64,
    },
    /// A matrix that must be a rotation is not.
    #[error("{what}: expected a rotation matrix (orthonormal within 1e-9, determinant +1)")]
    NotRotation {
        /// The argument.
        what: &'static str,
    },
    /// A compliant wrist's stiffness or damping matrix is not symmetric positive (semi-)definite.
    #[error("compliant wrist {what}: expected a symmetric positive {definiteness} (6, 6) matrix")]
    WristMatrix {
        /// `"stiffness"` or `"damping"`.
        what: &'static str,
        /// `"definite"` or `"semi-definite"`.
        definiteness: &'static str,
    },
    /// The constraint-motion feedforward was asked for with a trajectory not in the surface frame.
    #[error("the constraint-motion feedforward needs the trajectory in the surface frame (MotionFrame::Surface)")]
    FeedforwardNeedsSurfaceFrame,
}
