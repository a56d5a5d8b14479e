//! Typed errors. Each names the offending element so that a CLI can show it as one line.

use crate::spatial::PoseError;

/// Why an arm model could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read URDF file '{path}': {message}")]
    Io { path: String, message: String },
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
    BadVector { element: String, what: String, value: String, reason: String, line: usize },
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
    BadNumber { element: String, what: String, value: f64, rule: String },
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
    /// A name that is not one of [`crate::models::NAMES`].
    #[error("unknown shipped model \"{name}\", expected one of {}", known.iter().map(|k| format!("\"{k}\"")).collect::<Vec<_>>().join(", "))]
    UnknownShippedModel { name: String, known: &'static [&'static str] },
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
    #[error("reduction: {message}")]
    Reduction { message: String },
    #[error("{what} is not positive definite at this state (non-finite numbers?)")]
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

/// Why inverse kinematics ([`crate::kinematics::inverse`]) returned no configuration. `arm`
/// is the name the workspace was given ([`crate::kinematics::IkWorkspace::set_arm_name`]),
/// by default the chain `base_link → tip_link`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    /// No run (from the seed, then from random configurations within the limits) brought the
    /// residual to the tolerance. The residuals are those of the best configuration found,
    /// `best`, which is within the joint limits.
    #[error("inverse kinematics of arm '{arm}': no configuration within the joint limits reaches the target; best residual {position_error:.3e} m, {orientation_error:.3e} rad after {runs} runs (is the target out of reach?)")]
    NotFound { arm: String, position_error: f64, orientation_error: f64, runs: usize, best: Vec<f64> },
    #[error("inverse kinematics of arm '{arm}': the target pose is not a rigid transform: {source}")]
    BadTarget { arm: String, source: PoseError },
    #[error("inverse kinematics of arm '{arm}': the seed has length {got}, expected {expected} (one value per joint)")]
    SeedLength { arm: String, expected: usize, got: usize },
    #[error("inverse kinematics of arm '{arm}': seed value {value} of joint '{joint}' is not finite")]
    SeedNotFinite { arm: String, joint: String, value: f64 },
    #[error("inverse kinematics option {what}: expected {rule}, got {value}")]
    BadOption { what: &'static str, rule: &'static str, value: f64 },
}

impl IkError {
    /// The same error naming the arm `name` (a front end's own name for it).
    pub fn with_arm(mut self, name: &str) -> IkError {
        match &mut self {
            IkError::NotFound { arm, .. } | IkError::BadTarget { arm, .. } | IkError::SeedLength { arm, .. } | IkError::SeedNotFinite { arm, .. } => {
                *arm = name.to_string();
            }
            IkError::BadOption { .. } => {}
        }
        self
    }
}

/// Why [`crate::DualArmModel::grasp`] cannot close the chain at an object pose.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GraspError {
    #[error("object pose is not a rigid transform: {source}")]
    BadObjectPose { source: PoseError },
    #[error("grasp seed has length {got}, expected {expected} (N12, both arms' joints)")]
    SeedLength { expected: usize, got: usize },
    /// Arm `arm` (1 or 2) cannot put its tool on its grasp frame.
    #[error("arm {arm} cannot reach its grasp frame: {source}")]
    Unreachable { arm: usize, source: IkError },
}
