//! Typed errors. Each names the offending element so that a CLI can show it as one line.

use crate::spatial::PoseError;

/// Why an arm model could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read URDF file '{path}': {reason}")]
    Io { path: String, reason: ReadFailure },
    #[error("URDF does not parse: {message}")]
    Parse { message: String },
    #[error("URDF has no root link (every link is a child of a joint)")]
    NoRoot,
    #[error("URDF has several root links: {names:?}")]
    SeveralRoots { names: Vec<String> },
    #[error("link '{name}' appears more than once")]
    DuplicateLink { name: String },
    #[error("joint '{joint}' refers to unknown link '{link}'")]
    DanglingJoint { joint: String, link: String },
    #[error("unknown {role} link '{name}'")]
    UnknownLink { role: &'static str, name: String },
    #[error("unknown joint '{name}' given in locked joints")]
    UnknownJoint { name: String },
    #[error("joint '{name}' is {kind} and cannot be locked (only revolute, continuous and prismatic joints can)")]
    NotLockable { name: String, kind: String },
    #[error("locked value {value} of joint '{name}' is not finite")]
    NonFiniteLockedValue { name: String, value: f64 },
    #[error("tip link '{tip}' is not below base link '{base}'")]
    TipNotBelowBase { tip: String, base: String },
    #[error("joint '{name}' is {kind}, which chaindyn does not support inside an arm")]
    UnsupportedJoint { name: String, kind: String },
    #[error("movable joints hang from moving bodies of the chain and are not locked: {}", names.join(", "))]
    UnlockedBranch { names: Vec<String> },
    #[error("joint '{name}' has a zero axis")]
    ZeroAxis { name: String },
    #[error("URDF text is {bytes} bytes long, more than the limit of {limit} bytes")]
    TooLarge { bytes: u64, limit: u64 },
    #[error("URDF elements nest deeper than {limit} levels (line {line})")]
    TooDeep { limit: usize, line: usize },
    #[error("URDF has more than {limit} elements (line {line})")]
    TooManyElements { limit: usize, line: usize },
    #[error("{element}: {what} \"{value}\" (line {line}): {reason}")]
    BadVector { element: String, what: String, value: String, reason: VectorProblem, line: usize },
    #[error("joint '{name}' appears more than once")]
    DuplicateJoint { name: String },
    #[error("{kind} name '{name}' contains a control character")]
    BadName { kind: &'static str, name: String },
    #[error("link '{link}' is the child of several joints: {}", joints.join(", "))]
    SeveralParents { link: String, joints: Vec<String> },
    #[error("link '{link}' is its own ancestor: {} (the links of a URDF must form a tree)", path.join(" → "))]
    Cycle { link: String, path: Vec<String> },
    /// A number outside the load-time rule (see the model module's documentation).
    #[error("{element}: {what} = {value:?} {rule}")]
    BadNumber { element: String, what: String, value: f64, rule: NumberRule },
    #[error("joint '{name}': lower position limit {lower:?} is above the upper limit {upper:?}")]
    LimitsReversed { name: String, lower: f64, upper: f64 },
    #[error("link '{link}' has negative mass {mass}")]
    NegativeMass { link: String, mass: f64 },
    #[error("link '{link}': rotational inertia is not positive semi-definite (principal moments {moments:?})")]
    InertiaNotPositive { link: String, moments: [f64; 3] },
    #[error("link '{link}': principal moments {moments:?} violate the triangle inequality")]
    TriangleInequality { link: String, moments: [f64; 3] },
    #[error("the chain has {dof} degrees of freedom, more than the limit of {limit}")]
    TooManyJoints { dof: usize, limit: usize },
    #[error("the chain from '{base}' to '{tip}' has no movable joint")]
    NoJoints { base: String, tip: String },
    #[error("the mass matrix is singular: joint '{joint}' moves no mass (a massless chain?)")]
    SingularMassMatrix { joint: String },
    #[error("{what} is not a rigid transform: {source}")]
    BadPose { what: &'static str, source: PoseError },
    #[error("gravity is not finite")]
    NonFiniteGravity,
}

/// Which load-time rule a URDF number breaks ([`ModelError::BadNumber`]); the message reads
/// after the number ("mass = 1e-9 is below 1e-6 kg …").
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum NumberRule {
    /// NaN or infinite where a finite number is required.
    #[error("is not finite")]
    NotFinite,
    /// NaN where an infinite value would be allowed (a joint limit).
    #[error("is not a number")]
    NotANumber,
    /// Larger than `limit` in absolute value (the magnitude rule).
    #[error("exceeds {limit:e} in magnitude")]
    TooLarge { limit: f64 },
    /// Below zero where only values ≥ 0 make sense (damping, friction, effort and velocity limits).
    #[error("is negative")]
    Negative,
    /// A nonzero mass below `min` kg.
    #[error("is below {min:e} kg (use 0 for a massless link)")]
    BelowMinMass { min: f64 },
}

/// What is wrong with a vector attribute (`xyz`, `rpy`, `quat_xyzw`) found by the pre-scan
/// ([`ModelError::BadVector`]).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum VectorProblem {
    /// Not `count` numbers separated by white space.
    #[error("expected {count} numbers separated by spaces")]
    Count { count: usize },
    /// A component is NaN or infinite.
    #[error("a component is not finite")]
    NotFinite,
    /// A component is larger than `limit` in absolute value.
    #[error("a component exceeds {limit:e} in magnitude")]
    TooLarge { limit: f64 },
    /// A quaternion whose largest component is below 1e-12.
    #[error("the quaternion is zero (or smaller than 1e-12)")]
    ZeroQuaternion,
}

/// The kind of a path that is not a regular file ([`ReadFailure::NotRegular`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// A directory.
    Directory,
    /// A character device (`/dev/zero`, a terminal, …).
    CharDevice,
    /// A block device.
    BlockDevice,
    /// A FIFO (named pipe).
    Fifo,
    /// A Unix socket.
    Socket,
    /// Anything else that is not a regular file.
    Other,
}

/// Why a text file could not be read ([`crate::model::read_text_file`]); the message reads
/// after "cannot read … 'path': ".
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ReadFailure {
    /// The operating system refused: `kind` is its error kind, `message` its own text.
    #[error("{message}")]
    Io { kind: std::io::ErrorKind, message: String },
    /// The path is not a regular file.
    #[error("{}", match kind {
        FileKind::Directory => "it is a directory",
        FileKind::CharDevice => "it is a character device, not a regular file",
        FileKind::BlockDevice => "it is a block device, not a regular file",
        FileKind::Fifo => "it is a FIFO (named pipe), not a regular file",
        FileKind::Socket => "it is a socket, not a regular file",
        FileKind::Other => "it is not a regular file",
    })]
    NotRegular { kind: FileKind },
    /// The file is longer than `limit` bytes.
    #[error("it is larger than the limit of {limit} bytes")]
    TooLarge { limit: u64 },
    /// The bytes are not UTF-8; `offset` is the first invalid byte.
    #[error("it is not UTF-8 text (invalid byte at offset {offset})")]
    NotUtf8 { offset: usize },
}

impl ReadFailure {
    /// The failure of an I/O call, keeping its kind and message.
    pub fn io(e: &std::io::Error) -> Self {
        ReadFailure::Io { kind: e.kind(), message: e.to_string() }
    }
}

/// A numerical failure of a dynamics algorithm at a given state.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    #[error("mass matrix not positive definite at joint '{joint}' (pivot {index})")]
    SingularMassMatrix { joint: String, index: usize },
}

/// Why a two-arm closed chain cannot be built or evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ClosedChainError {
    #[error("object mass must be positive and finite, got {mass}")]
    ObjectMass { mass: f64 },
    #[error("object inertia is not symmetric positive definite (eigenvalues {eigenvalues:?})")]
    ObjectInertiaNotSpd { eigenvalues: [f64; 3] },
    #[error("object inertia has a non-finite entry (NaN or infinite)")]
    ObjectInertiaNotFinite,
    #[error("object inertia is not symmetric (asymmetry {asymmetry:.3e})")]
    ObjectInertiaAsymmetric { asymmetry: f64 },
    #[error("object principal moments {moments:?} violate the triangle inequality")]
    ObjectTriangleInequality { moments: [f64; 3] },
    #[error("grasp pose {index} is not a rigid transform: {source}")]
    GraspPose { index: usize, source: PoseError },
    #[error("load distribution c1 must lie in [0, 1], got {c1}")]
    LoadDistribution { c1: f64 },
    #[error("a closed chain needs at least 6 joints in its two arms, these have {dof}")]
    TooFewJoints { dof: usize },
    #[error("the internal-force matrix A* has rank {rank} < 6 (an arm is at a singularity)")]
    RankDeficient { rank: usize },
    #[error("arm {arm}: {source}")]
    Arm { arm: usize, source: DynamicsError },
    #[error("the two arms have different gravity vectors ({arm1:?} and {arm2:?} m/s²)")]
    GravityMismatch { arm1: [f64; 3], arm2: [f64; 3] },
    #[error("reduction: {what}: expected {expected} joint indices, got {got}")]
    SelectionLength { what: &'static str, expected: usize, got: usize },
    #[error("reduction: {what}: joint index {joint} out of range 0..{dof}")]
    SelectionOutOfRange { what: &'static str, joint: usize, dof: usize },
    #[error("reduction: {what}: joint index {joint} repeated")]
    SelectionRepeated { what: &'static str, joint: usize },
    #[error("reduction: object-twist pseudovelocities need N12 ≥ 12 joints, the arms have {dof}")]
    ObjectTwistTooFewJoints { dof: usize },
    #[error("reduction: [A*; G] has rank {rank} < 12: the object twist cannot serve as pseudovelocity here (an arm with fewer than 6 joints, or singular)")]
    ObjectTwistRank { rank: usize },
    #[error("reduction: B must be {} × {}, got {} × {}", expected.0, expected.1, got.0, got.1)]
    BShape { expected: (usize, usize), got: (usize, usize) },
    #[error("reduction: Ḃq̇ must have length {expected}, got {got}")]
    BDotQdLength { expected: usize, got: usize },
    #[error("reduction: B or Ḃq̇ has a non-finite entry")]
    BNotFinite,
    #[error("reduction: T = [A*; B] is singular (smallest LU pivot {min_pivot:.3e}): B does not complement A*")]
    TSingular { min_pivot: f64 },
    #[error("{what} is not positive definite at this state (non-finite or ill-conditioned numbers)")]
    NotSpd { what: &'static str },
    #[error("projection onto the closed chain did not converge: closure error {error:.3e} after {iterations} iterations")]
    ProjectionFailed { error: f64, iterations: usize },
}

/// Why a contact computation (Featherstone's model, docs/theory.md §6) cannot be done or continued.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ContactError {
    #[error("Φʳ is not positive definite (Cholesky pivot {index}): the robot body has fewer than 6 degrees of motion freedom at the contact point, or is at a singularity; the change of basis does not apply")]
    NotSpd { index: usize },
    #[error("Φʳ is not symmetric (asymmetry {asymmetry:.3e})")]
    NotSymmetric { asymmetry: f64 },
    #[error("the columns of {what} are linearly dependent (pivot {index})")]
    SubspaceRankDeficient { what: &'static str, index: usize },
    #[error("T₂ has {got} columns, expected 6 − (columns of Sᶜ) = {expected}")]
    WrongT2Size { expected: usize, got: usize },
    #[error("T₂ is not reciprocal to Sᶜ: max |T₂ᵀ Sᶜ| = {residual:.3e}")]
    NotReciprocal { residual: f64 },
    #[error("Φ₂₂ʳ + Φ₂₂ᵉ is singular (pivot {index})")]
    ContactSingular { index: usize },
    #[error("unilateral index {index} out of range for a contact with {d} constraints")]
    BadUnilateralIndex { index: usize, d: usize },
    #[error("robot: {0}")]
    Robot(DynamicsError),
    #[error("environment: {0}")]
    Environment(DynamicsError),
    #[error("environment option '{what}' has length {got}, expected {expected} (one per joint)")]
    OptionLength { what: &'static str, expected: usize, got: usize },
    #[error("free body: mass must be positive and finite, got {mass}")]
    BodyMass { mass: f64 },
    #[error("free body: rotational inertia is not symmetric positive definite")]
    BodyInertia,
    #[error("projection onto the contact did not converge: constraint error {error:.3e} after {iterations} iterations")]
    ProjectionFailed { error: f64, iterations: usize },
    #[error("contact separates at t = {time:.6} s (step {step}): the normal contact force would be {force:.6e} N, so the robot would have to pull on the surface")]
    Separation { time: f64, step: usize, force: f64 },
    #[error("contact tips over at t = {time:.6} s (step {step}): the centre of pressure ({cop_x:.6e}, {cop_y:.6e}) m in the face's axes leaves the face (half-extents {half_x:.6e}, {half_y:.6e}) m")]
    Tipping { time: f64, step: usize, cop_x: f64, cop_y: f64, half_x: f64, half_y: f64 },
    #[error("the arm's flange operational-space inverse inertia Φ_F is not positive definite (Cholesky pivot {index}): the arm behind the wrist has fewer than 6 degrees of freedom at its flange, or is at a singularity")]
    FlangeNotSpd { index: usize },
    #[error("face half-extents must be positive and finite, got ({x}, {y})")]
    BadFaceExtent { x: f64, y: f64 },
    #[error("{what} applies to {expected} contacts only")]
    WrongContactKind { what: &'static str, expected: &'static str },
    #[error("{what}: the quaternion (w, x, y, z) = ({w}, {x}, {y}, {z}) is not a rotation (it must be finite with a norm of at least 1e-6; it is normalised on use)")]
    BadQuaternion { what: &'static str, w: f64, x: f64, y: f64, z: f64 },
    #[error("{what}: expected a finite value > 0, got {value}")]
    NotPositive { what: &'static str, value: f64 },
    #[error("{what}[{index}]: expected a finite value ≥ 0, got {value}")]
    Negative { what: &'static str, index: usize, value: f64 },
    #[error("{what}: expected finite values, got {value} at index {index}")]
    NotFinite { what: &'static str, index: usize, value: f64 },
    #[error("circle: axis and u must be non-zero and perpendicular (|axis · u| = {dot:.3e} for the normalised vectors, at most 1e-9)")]
    CircleAxes { dot: f64 },
    #[error("{what}: expected a rotation matrix (orthonormal within 1e-9, determinant +1)")]
    NotRotation { what: &'static str },
    #[error("compliant wrist {what}: expected a symmetric positive {definiteness} (6, 6) matrix")]
    WristMatrix { what: &'static str, definiteness: &'static str },
    #[error("the constraint-motion feedforward needs the trajectory in the surface frame (MotionFrame::Surface)")]
    FeedforwardNeedsSurfaceFrame,
    #[error("{0}")]
    RunLength(#[from] RunLengthError),
}

/// Why a closed-chain simulation diverged ([`crate::sim::SimError::Diverged`]).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum Divergence {
    /// The controller returned a non-finite torque for joint `joint` (0-based over N12).
    #[error("controller torque {joint} is not finite")]
    TorqueNotFinite { joint: usize, value: f64 },
    /// After the integration step, entry `index` of `quantity` (`"q"` or `"qd"`) is not finite.
    #[error("the state is not finite ({quantity}[{index}] = {value})")]
    StateNotFinite { quantity: &'static str, index: usize, value: f64 },
    /// The closure error after the step (before projection), `error` (the norm of the 6-vector
    /// [m; rad]), is above the option `max_closure_error` (or NaN).
    #[error("closure error {error:.3e} exceeds {max:.1e}")]
    ClosureError { error: f64, max: f64 },
}

/// A closed-chain simulation option or initial state that cannot be used
/// ([`crate::sim::SimError::Options`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimOptionsError {
    /// The initial `q` and `q̇` must both have the chain's `expected` (N12) entries.
    #[error("initial state: expected {expected} joints, got q {q} and qd {qd}")]
    StateLength { expected: usize, q: usize, qd: usize },
    /// `dt` must be finite and positive.
    #[error("dt must be positive, got {dt}")]
    Dt { dt: f64 },
    /// `record_every` must be at least 1.
    #[error("record_every must be at least 1")]
    RecordEvery,
    /// `damping` must have one value per joint (N12).
    #[error("damping: expected {expected} values, got {got}")]
    DampingLength { expected: usize, got: usize },
    /// `damping[joint]` is negative or not finite.
    #[error("damping must be finite and non-negative, got {value} for joint {joint}")]
    Damping { joint: usize, value: f64 },
}

/// The most a simulation's in-memory record may take (8 GiB). A run whose record would grow
/// past it is refused before it starts, with a [`RunLengthError::RecordTooLarge`]; record
/// every k-th step (`record_every`) or run in shorter pieces and keep what is needed.
pub const MAX_RECORD_BYTES: usize = 8 << 30;

/// The most steps one run may take (10¹², days of computing at a few µs per step).
pub const MAX_RUN_STEPS: u64 = 1_000_000_000_000;

/// A run that is refused before it starts, because of its length.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RunLengthError {
    #[error("duration: expected a finite value ≥ 0, got {duration}")]
    Duration { duration: f64 },
    #[error("duration {duration} s at dt = {dt} s is {steps:.3e} steps, more than the maximum of {max} steps per run")]
    TooManySteps { duration: f64, dt: f64, steps: f64, max: u64 },
    #[error("the record would hold {rows} rows of {row_bytes} bytes ({bytes} bytes in all), more than the maximum of {max} bytes: record every k-th step (record_every) or run in shorter pieces")]
    RecordTooLarge { rows: u128, row_bytes: usize, bytes: u128, max: usize },
    #[error("cannot allocate the record of {rows} rows ({bytes} bytes): out of memory")]
    OutOfMemory { rows: usize, bytes: usize },
}

impl RunLengthError {
    /// The number of steps of a run of `duration` seconds at time step `dt` (rounded to whole
    /// steps), or why it is refused: a non-finite or negative duration, more than
    /// [`MAX_RUN_STEPS`] steps.
    pub fn steps(duration: f64, dt: f64) -> Result<usize, RunLengthError> {
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(RunLengthError::Duration { duration });
        }
        let steps = (duration / dt).round();
        if !steps.is_finite() || steps > MAX_RUN_STEPS as f64 {
            return Err(RunLengthError::TooManySteps { duration, dt, steps, max: MAX_RUN_STEPS });
        }
        Ok(steps as usize)
    }

    /// Check that a record of `len` rows can take `more` rows of `row_bytes` bytes within
    /// [`MAX_RECORD_BYTES`].
    pub fn check_record(len: usize, more: usize, row_bytes: usize) -> Result<(), RunLengthError> {
        let rows = len as u128 + more as u128;
        let bytes = rows * row_bytes as u128;
        if bytes > MAX_RECORD_BYTES as u128 {
            return Err(RunLengthError::RecordTooLarge { rows, row_bytes, bytes, max: MAX_RECORD_BYTES });
        }
        Ok(())
    }
}

#[cfg(test)]
mod run_length_tests {
    use super::*;

    #[test]
    fn durations_and_record_sizes_are_checked() {
        assert_eq!(RunLengthError::steps(1.0, 1e-3), Ok(1000));
        assert_eq!(RunLengthError::steps(0.0, 1e-3), Ok(0));
        for bad in [f64::NAN, f64::INFINITY, -1.0, -0.0 - 1e-300] {
            assert!(matches!(RunLengthError::steps(bad, 1e-3), Err(RunLengthError::Duration { .. })), "{bad}");
        }
        assert!(matches!(RunLengthError::steps(1e308, 1e-3), Err(RunLengthError::TooManySteps { .. })));
        assert!(matches!(RunLengthError::steps(1e10, 1e-3), Err(RunLengthError::TooManySteps { .. })));
        assert!(RunLengthError::check_record(0, 1000, 1000).is_ok());
        let e = RunLengthError::check_record(10, usize::MAX, 1000).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("rows") && text.contains("bytes") && text.contains("record_every"), "{text}");
    }
}
