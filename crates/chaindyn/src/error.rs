//! Typed errors. Each names the offending element so that a CLI can show it as one line.

use crate::spatial::PoseError;

/// A number as the error messages print it: as `{}` does (the shortest text that reads back as
/// the same number) for magnitudes in [1e-5, 1e16) and for zero, infinities and NaN; in
/// exponent form (`1e-300`, `2.5e20`) outside, where `{}` would write hundreds of digits. The
/// CLI's scenario messages print their numbers through it too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// Why an arm model could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The URDF file could not be read.
    #[error("cannot read URDF file '{path}': {reason}")]
    Io {
        /// The path as given.
        path: String,
        /// Why it could not be read.
        reason: ReadFailure,
    },
    /// The URDF parser rejected the text.
    #[error("URDF does not parse: {message}")]
    Parse {
        /// The parser's own message.
        message: String,
    },
    /// Every link is the child of some joint, so the tree has no root.
    #[error("URDF has no root link (every link is a child of a joint)")]
    NoRoot,
    /// More than one link is the child of no joint.
    #[error("URDF has several root links: {names:?}")]
    SeveralRoots {
        /// The root links.
        names: Vec<String>,
    },
    /// Two links share a name.
    #[error("link '{name}' appears more than once")]
    DuplicateLink {
        /// The link's name.
        name: String,
    },
    /// A joint names a parent or child link that does not exist.
    #[error("joint '{joint}' refers to unknown link '{link}'")]
    DanglingJoint {
        /// The joint's name.
        joint: String,
        /// The missing link's name.
        link: String,
    },
    /// A link named in the options (base or tip) is not in the URDF.
    #[error("unknown {role} link '{name}'")]
    UnknownLink {
        /// `"base"` or `"tip"`.
        role: &'static str,
        /// The name given.
        name: String,
    },
    /// A joint named among the locked joints is not in the URDF.
    #[error("unknown joint '{name}' given in locked joints")]
    UnknownJoint {
        /// The name given.
        name: String,
    },
    /// A joint that cannot be locked (fixed, floating, planar) is among the locked joints.
    #[error("joint '{name}' is {kind} and cannot be locked (only revolute, continuous and prismatic joints can)")]
    NotLockable {
        /// The joint's name.
        name: String,
        /// Its URDF type.
        kind: String,
    },
    /// A locked joint's value is NaN or infinite.
    #[error("locked value {} of joint '{name}' is not finite", Num(*.value))]
    NonFiniteLockedValue {
        /// The joint's name.
        name: String,
        /// The value given.
        value: f64,
    },
    /// The same joint is locked twice (the options keep every `lock`, so which value was
    /// meant is unclear).
    #[error("joint '{name}' is locked twice, at {} and at {}", Num(*.first), Num(*.second))]
    LockedTwice {
        /// The joint's name.
        name: String,
        /// The first value given.
        first: f64,
        /// The second value given.
        second: f64,
    },
    /// The tip link is not a descendant of the base link.
    #[error("tip link '{tip}' is not below base link '{base}'")]
    TipNotBelowBase {
        /// The tip link's name.
        tip: String,
        /// The base link's name.
        base: String,
    },
    /// A floating or planar joint lies on the path from base to tip.
    #[error("joint '{name}' is {kind}, which chaindyn does not support inside an arm")]
    UnsupportedJoint {
        /// The joint's name.
        name: String,
        /// Its URDF type.
        kind: String,
    },
    /// Movable joints branch off the chain's moving bodies and are not locked.
    #[error("movable joints hang from moving bodies of the chain and are not locked: {}", names.join(", "))]
    UnlockedBranch {
        /// The unlocked joints.
        names: Vec<String>,
    },
    /// A movable joint's axis is the zero vector.
    #[error("joint '{name}' has a zero axis")]
    ZeroAxis {
        /// The joint's name.
        name: String,
    },
    /// The URDF text is longer than the size limit.
    #[error("URDF text is {bytes} bytes long, more than the limit of {limit} bytes")]
    TooLarge {
        /// The text's length in bytes.
        bytes: u64,
        /// The limit in bytes.
        limit: u64,
    },
    /// URDF elements nest deeper than the limit.
    #[error("URDF elements nest deeper than {limit} levels (line {line})")]
    TooDeep {
        /// The nesting limit.
        limit: usize,
        /// The line (1-based) where it is exceeded.
        line: usize,
    },
    /// The URDF has more elements than the limit.
    #[error("URDF has more than {limit} elements (line {line})")]
    TooManyElements {
        /// The element limit.
        limit: usize,
        /// The line (1-based) where it is exceeded.
        line: usize,
    },
    /// A vector attribute (`xyz`, `rpy`, `quat_xyzw`) is malformed.
    #[error("{element}: {what} \"{value}\" (line {line}): {reason}")]
    BadVector {
        /// The link or joint holding it.
        element: String,
        /// The element and attribute (`origin xyz`, …).
        what: String,
        /// The attribute's text.
        value: String,
        /// What is wrong with it.
        reason: VectorProblem,
        /// Its line (1-based).
        line: usize,
    },
    /// Two joints share a name.
    #[error("joint '{name}' appears more than once")]
    DuplicateJoint {
        /// The joint's name.
        name: String,
    },
    /// A link or joint name contains a control character.
    #[error("{kind} name '{name}' contains a control character")]
    BadName {
        /// `"link"` or `"joint"`.
        kind: &'static str,
        /// The name, control characters escaped.
        name: String,
    },
    /// A link is the child of more than one joint.
    #[error("link '{link}' is the child of several joints: {}", joints.join(", "))]
    SeveralParents {
        /// The link's name.
        link: String,
        /// The joints that have it as child.
        joints: Vec<String>,
    },
    /// The joints form a cycle through a link.
    #[error("link '{link}' is its own ancestor: {} (the links of a URDF must form a tree)", path.join(" → "))]
    Cycle {
        /// A link on the cycle.
        link: String,
        /// The links of the cycle, in order.
        path: Vec<String>,
    },
    /// A number outside the load-time rule (see the model module's documentation).
    #[error("{element}: {what} = {value:?} {rule}")]
    BadNumber {
        /// The link, joint or option holding it.
        element: String,
        /// Which number (`mass`, `origin xyz[1]`, …).
        what: String,
        /// The number.
        value: f64,
        /// The rule it breaks.
        rule: NumberRule,
    },
    /// A joint's lower position limit is above its upper limit.
    #[error("joint '{name}': lower position limit {lower:?} is above the upper limit {upper:?}")]
    LimitsReversed {
        /// The joint's name.
        name: String,
        /// The lower limit (m or rad).
        lower: f64,
        /// The upper limit (m or rad).
        upper: f64,
    },
    /// A link's mass is negative.
    #[error("link '{link}' has negative mass {}", Num(*.mass))]
    NegativeMass {
        /// The link's name.
        link: String,
        /// Its mass (kg).
        mass: f64,
    },
    /// A link's rotational inertia has a negative principal moment.
    #[error("link '{link}': rotational inertia is not positive semi-definite (principal moments {moments:?})")]
    InertiaNotPositive {
        /// The link's name.
        link: String,
        /// Its principal moments (kg m²).
        moments: [f64; 3],
    },
    /// A link's principal moments are not physical (one exceeds the sum of the others).
    #[error("link '{link}': principal moments {moments:?} violate the triangle inequality")]
    TriangleInequality {
        /// The link's name.
        link: String,
        /// Its principal moments (kg m²).
        moments: [f64; 3],
    },
    /// The chain has more degrees of freedom than supported.
    #[error("the chain has {dof} degrees of freedom, more than the limit of {limit}")]
    TooManyJoints {
        /// The chain's degrees of freedom.
        dof: usize,
        /// The most supported.
        limit: usize,
    },
    /// The path from base to tip has no movable joint.
    #[error("the chain from '{base}' to '{tip}' has no movable joint")]
    NoJoints {
        /// The base link's name.
        base: String,
        /// The tip link's name.
        tip: String,
    },
    /// The mass matrix at the neutral configuration is singular: a joint moves no mass.
    #[error("the mass matrix is singular: joint '{joint}' moves no mass (a massless chain?)")]
    SingularMassMatrix {
        /// The joint whose pivot vanished.
        joint: String,
    },
    /// A pose given in the options is not a rigid transform.
    #[error("{what} is not a rigid transform: {source}")]
    BadPose {
        /// Which pose (`base_pose`, `tool_pose`).
        what: &'static str,
        /// Why it is not a rigid transform.
        source: PoseError,
    },
    /// The gravity vector in the options is not finite.
    #[error("gravity is not finite")]
    NonFiniteGravity,
    /// A name that is not one of [`crate::models::NAMES`].
    #[error("unknown shipped model \"{name}\", expected one of {}", known.iter().map(|k| format!("\"{k}\"")).collect::<Vec<_>>().join(", "))]
    UnknownShippedModel {
        /// The name asked for.
        name: String,
        /// The shipped names.
        known: &'static [&'static str],
    },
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
    TooLarge {
        /// The largest magnitude allowed.
        limit: f64,
    },
    /// Below zero where only values ≥ 0 make sense (damping, friction, effort and velocity limits).
    #[error("is negative")]
    Negative,
    /// Zero or below where only values > 0 make sense (a contact's size, friction or limits).
    #[error("is not positive")]
    NotPositive,
    /// A nonzero mass below `min` kg.
    #[error("is below {min:e} kg (use 0 for a massless link)")]
    BelowMinMass {
        /// The smallest nonzero mass allowed (kg).
        min: f64,
    },
    /// Below the smallest value `min` at which the figure is still meaningful (a grasp
    /// contact's friction or size; the reason is the bound's documentation).
    #[error("is below {min:e}")]
    BelowMinimum {
        /// The smallest value allowed.
        min: f64,
    },
    /// Above the largest value `max` at which the figure is still meaningful (a grasp
    /// contact's friction; the reason is the bound's documentation).
    #[error("is above {max}")]
    AboveMaximum {
        /// The largest value allowed.
        max: f64,
    },
}

/// A figure of a grasp contact model that cannot be used
/// ([`crate::closed_chain::grasp_contact::GraspContact`]).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("grasp contact: {what} {} {rule}", Num(*.value))]
pub struct GraspContactError {
    /// The figure (e.g. "friction", "patch size a").
    pub what: &'static str,
    /// The value given.
    pub value: f64,
    /// The rule it breaks.
    pub rule: NumberRule,
}

/// What is wrong with a vector attribute (`xyz`, `rpy`, `quat_xyzw`) found by the pre-scan
/// ([`ModelError::BadVector`]).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum VectorProblem {
    /// Not `count` numbers separated by white space.
    #[error("expected {count} numbers separated by spaces")]
    Count {
        /// The number of components expected.
        count: usize,
    },
    /// A component is NaN or infinite.
    #[error("a component is not finite")]
    NotFinite,
    /// A component is larger than `limit` in absolute value.
    #[error("a component exceeds {limit:e} in magnitude")]
    TooLarge {
        /// The largest magnitude allowed.
        limit: f64,
    },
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

impl FileKind {
    /// The kind as a noun phrase for messages: "a directory", "a character device", "a block
    /// device", "a FIFO (named pipe)", "a socket", "a special file".
    pub fn noun(self) -> &'static str {
        match self {
            FileKind::Directory => "a directory",
            FileKind::CharDevice => "a character device",
            FileKind::BlockDevice => "a block device",
            FileKind::Fifo => "a FIFO (named pipe)",
            FileKind::Socket => "a socket",
            FileKind::Other => "a special file",
        }
    }
}

/// Why a text file could not be read ([`crate::model::read_text_file`]); the message reads
/// after "cannot read … 'path': ".
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ReadFailure {
    /// The operating system refused: `kind` is its error kind, `message` its own text.
    #[error("{message}")]
    Io {
        /// The operating system's error kind.
        kind: std::io::ErrorKind,
        /// Its message.
        message: String,
    },
    /// The path is not a regular file.
    #[error("{}", match kind {
        FileKind::Directory => "it is a directory",
        FileKind::CharDevice => "it is a character device, not a regular file",
        FileKind::BlockDevice => "it is a block device, not a regular file",
        FileKind::Fifo => "it is a FIFO (named pipe), not a regular file",
        FileKind::Socket => "it is a socket, not a regular file",
        FileKind::Other => "it is not a regular file",
    })]
    NotRegular {
        /// What the path is.
        kind: FileKind,
    },
    /// The file is longer than `limit` bytes.
    #[error("it is larger than the limit of {limit} bytes")]
    TooLarge {
        /// The limit in bytes.
        limit: u64,
    },
    /// The bytes are not UTF-8; `offset` is the first invalid byte.
    #[error("it is not UTF-8 text (invalid byte at offset {offset})")]
    NotUtf8 {
        /// The byte offset of the first invalid byte.
        offset: usize,
    },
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
    /// The Cholesky factorisation of the mass matrix failed at this state.
    #[error("mass matrix not positive definite at joint '{joint}' (pivot {index})")]
    SingularMassMatrix {
        /// The joint whose pivot is not positive.
        joint: String,
        /// Its index (0-based).
        index: usize,
    },
}

/// Which joint limit a value crosses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitKind {
    /// The position limits `[lower, upper]` (m or rad).
    Position,
    /// The velocity limit, on `|q̇|` (m/s or rad/s).
    Velocity,
    /// The effort limit, on the commanded torque (N or N m): the torque was clipped.
    Torque,
}

crate::names::named!(LimitKind { Position => "position", Velocity => "velocity", Torque => "torque" });

impl LimitKind {
    /// The flag bit of this kind in a record's `limits` channel (`crate::sim::limits`).
    pub fn flag(self) -> u8 {
        match self {
            LimitKind::Position => 1,
            LimitKind::Velocity => 2,
            LimitKind::Torque => 4,
        }
    }
}

/// A joint beyond one of its limits: which arm and joint, which limit, the value and the limit.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}joint '{joint}' {}", arm_text(*arm, arm_name), limit_text(*kind, *value, *limit))]
pub struct JointLimitViolation {
    /// Which arm of a closed chain (1 or 2); 0 for the single robot of a contact simulation.
    pub arm: usize,
    /// The arm's name (`base_link → tip_link`).
    pub arm_name: String,
    /// The joint's name.
    pub joint: String,
    /// The joint's index in the whole state (0-based; over both arms in a closed chain).
    pub index: usize,
    /// Which limit.
    pub kind: LimitKind,
    /// The value: the position, the velocity, or the commanded torque before clipping.
    pub value: f64,
    /// The limit crossed: the lower or upper position limit, the velocity limit, the effort limit.
    pub limit: f64,
}

fn arm_text(arm: usize, name: &str) -> String {
    if arm == 0 {
        format!("robot '{name}': ")
    } else {
        format!("arm {arm} ('{name}'): ")
    }
}

fn limit_text(kind: LimitKind, value: f64, limit: f64) -> String {
    match kind {
        LimitKind::Position if value < limit => format!("position {value} is below its lower limit {limit}"),
        LimitKind::Position => format!("position {value} is above its upper limit {limit}"),
        LimitKind::Velocity => format!("velocity {value} exceeds its velocity limit {limit} in magnitude"),
        LimitKind::Torque => format!("commanded torque {value} was clipped to its effort limit {limit}"),
    }
}

/// Why a two-arm closed chain cannot be built or evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ClosedChainError {
    /// The object's mass is not positive and finite.
    #[error("object mass must be positive and finite, got {}", Num(*.mass))]
    ObjectMass {
        /// The mass given (kg).
        mass: f64,
    },
    /// The object's rotational inertia is not positive definite.
    #[error("object inertia is not symmetric positive definite (eigenvalues {eigenvalues:?})")]
    ObjectInertiaNotSpd {
        /// Its eigenvalues (kg m²).
        eigenvalues: [f64; 3],
    },
    /// The object's rotational inertia has a NaN or infinite entry.
    #[error("object inertia has a non-finite entry (NaN or infinite)")]
    ObjectInertiaNotFinite,
    /// The object's rotational inertia is not symmetric.
    #[error("object inertia is not symmetric (asymmetry {asymmetry:.3e})")]
    ObjectInertiaAsymmetric {
        /// The largest `|I − Iᵀ|` entry.
        asymmetry: f64,
    },
    /// The object's principal moments are not physical.
    #[error("object principal moments {moments:?} violate the triangle inequality")]
    ObjectTriangleInequality {
        /// Its principal moments (kg m²).
        moments: [f64; 3],
    },
    /// A grasp pose given as a 4 × 4 matrix is not a rigid transform.
    #[error("grasp pose {index} is not a rigid transform: {source}")]
    GraspPose {
        /// Which grasp (1 or 2).
        index: usize,
        /// Why it is not a rigid transform.
        source: PoseError,
    },
    /// A grasp contact model has a figure that cannot be used.
    #[error("grasp {index}: {source}")]
    GraspContact {
        /// Which grasp (1 or 2).
        index: usize,
        /// The figure and the rule it breaks.
        source: GraspContactError,
    },
    /// The load distribution `c1` is outside [0, 1].
    #[error("load distribution c1 must lie in [0, 1], got {}", Num(*.c1))]
    LoadDistribution {
        /// The value given.
        c1: f64,
    },
    /// The two arms together have fewer than 6 joints.
    #[error("a closed chain needs at least 6 joints in its two arms, these have {dof}")]
    TooFewJoints {
        /// The joints of both arms, N12.
        dof: usize,
    },
    /// `A*` has rank below 6 at this state (both arms singular in a common direction).
    #[error("the internal-force matrix A* has rank {rank} < 6 (an arm is at a singularity)")]
    RankDeficient {
        /// The rank of `A*` (at most 5).
        rank: usize,
    },
    /// An arm's own dynamics failed at this state.
    #[error("arm {arm}: {source}")]
    Arm {
        /// Which arm (1 or 2).
        arm: usize,
        /// The arm's error.
        source: DynamicsError,
    },
    /// The two arms were built with different gravity vectors.
    #[error("the two arms have different gravity vectors ({arm1:?} and {arm2:?} m/s²)")]
    GravityMismatch {
        /// Arm 1's gravity (world, m/s²).
        arm1: [f64; 3],
        /// Arm 2's gravity (world, m/s²).
        arm2: [f64; 3],
    },
    /// A joint selection of pseudovelocities has the wrong number of indices.
    #[error("reduction: {what}: expected {expected} joint indices, got {got}")]
    SelectionLength {
        /// Which selection (`"independent joints"`, `"redundancy joints"`).
        what: &'static str,
        /// The number of indices needed (N12 − 6 or N12 − 12).
        expected: usize,
        /// The number given.
        got: usize,
    },
    /// A joint selection names a joint index that does not exist.
    #[error("reduction: {what}: joint index {joint} out of range 0..{dof}")]
    SelectionOutOfRange {
        /// Which selection.
        what: &'static str,
        /// The index given.
        joint: usize,
        /// N12: indices must be below it.
        dof: usize,
    },
    /// A joint selection names a joint twice.
    #[error("reduction: {what}: joint index {joint} repeated")]
    SelectionRepeated {
        /// Which selection.
        what: &'static str,
        /// The repeated index.
        joint: usize,
    },
    /// The object-twist pseudovelocities need at least 12 joints in all.
    #[error("reduction: object-twist pseudovelocities need N12 ≥ 12 joints, the arms have {dof}")]
    ObjectTwistTooFewJoints {
        /// N12.
        dof: usize,
    },
    /// `[A*; G]` has rank below 12 at this state, so the object twist cannot be a pseudovelocity.
    #[error("reduction: [A*; G] has rank {rank} < 12: the object twist cannot serve as pseudovelocity here (an arm with fewer than 6 joints, or singular)")]
    ObjectTwistRank {
        /// The rank found by the pivoted QR of `[A*; G]`.
        rank: usize,
    },
    /// A given B does not have N12 − 6 rows and N12 columns.
    #[error("reduction: B must be {} × {}, got {} × {}", expected.0, expected.1, got.0, got.1)]
    BShape {
        /// (rows, columns) needed: (N12 − 6, N12).
        expected: (usize, usize),
        /// (rows, columns) given.
        got: (usize, usize),
    },
    /// A given `Ḃ q̇` does not have N12 − 6 entries.
    #[error("reduction: Ḃq̇ must have length {expected}, got {got}")]
    BDotQdLength {
        /// N12 − 6.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A given B or `Ḃ q̇` has a NaN or infinite entry.
    #[error("reduction: B or Ḃq̇ has a non-finite entry")]
    BNotFinite,
    /// `T = [A*; B]` is singular at this state: B does not complement `A*`.
    #[error("reduction: T = [A*; B] is singular (smallest LU pivot {min_pivot:.3e}): B does not complement A*")]
    TSingular {
        /// The smallest pivot of T's LU factorisation.
        min_pivot: f64,
    },
    /// A matrix that must be positive definite is not, at this state.
    #[error("{what} is not positive definite at this state (non-finite or ill-conditioned numbers)")]
    NotSpd {
        /// The matrix (`"D*"`, `"Σᵀ D* Σ"`, …).
        what: &'static str,
    },
    /// The Newton projection onto the closure constraint did not converge.
    #[error("projection onto the closed chain did not converge: closure error {error:.3e} after {iterations} iterations")]
    ProjectionFailed {
        /// The norm of the closure error left (m and rad).
        error: f64,
        /// The Newton iterations done.
        iterations: usize,
    },
    /// No configuration closing the chain within the joint limits was found
    /// ([`crate::DualArmModel::project_within_limits`]).
    #[error("no configuration closing the chain within the joint limits{}; the arms' inverse kinematics left a residual of at best {position_error:.3e} m, {orientation_error:.3e} rad", match violation { Some(v) => format!(" (the projection leaves {v})"), None => String::new() })]
    NoClosureWithinLimits {
        /// The joint the projection moves (or leaves) outside its limits, if it converged.
        violation: Option<Box<JointLimitViolation>>,
        /// The smallest inverse-kinematics position residual (m; ∞ if none was tried).
        position_error: f64,
        /// Its orientation residual (rad).
        orientation_error: f64,
    },
}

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
    /// The projection onto the contact constraint did not converge.
    #[error("projection onto the contact did not converge: constraint error {error:.3e} after {iterations} iterations")]
    ProjectionFailed {
        /// The norm of the constraint error left.
        error: f64,
        /// The iterations done.
        iterations: usize,
    },
    /// The unilateral contact separates: keeping it would need a pulling force.
    #[error("contact separates at t = {time:.6} s (step {step}): the normal contact force would be {force:.6e} N, so the robot would have to pull on the surface")]
    Separation {
        /// Simulated time of the step (s).
        time: f64,
        /// The step's index.
        step: usize,
        /// The (negative) normal force coordinate (N).
        force: f64,
    },
    /// A face contact tips over: its centre of pressure leaves the face.
    #[error("contact tips over at t = {time:.6} s (step {step}): the centre of pressure ({cop_x:.6e}, {cop_y:.6e}) m in the face's axes leaves the face (half-extents {half_x:.6e}, {half_y:.6e}) m")]
    Tipping {
        /// Simulated time of the step (s).
        time: f64,
        /// The step's index.
        step: usize,
        /// Centre of pressure along the face's x axis (m).
        cop_x: f64,
        /// Centre of pressure along the face's y axis (m).
        cop_y: f64,
        /// The face's half-extent along x (m).
        half_x: f64,
        /// The face's half-extent along y (m).
        half_y: f64,
    },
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
    /// A count above its bound (`projection_iterations` above
    /// [`crate::sim::MAX_PROJECTION_ITERATIONS`]).
    #[error("{what}: expected at most {max}, got {value}")]
    TooLarge {
        /// The argument.
        what: &'static str,
        /// The value given.
        value: usize,
        /// Its bound.
        max: usize,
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
    /// A joint of the robot's initial state (or of a state given to `set_arm_state`) is
    /// outside its position limits or beyond its velocity limit: as given, or (`projected`)
    /// once projected onto the contact.
    #[error("initial state{}: {violation}", if *projected { " (projected onto the contact)" } else { "" })]
    OutsideLimits {
        /// The state that was checked is the projected one, not the one given.
        projected: bool,
        /// The joint, the value and the limit.
        violation: JointLimitViolation,
    },
    /// A run with the limit policy "stop" reached a recorded row with a joint beyond a limit
    /// (the row is recorded).
    #[error("joint limit reached at t = {time:.6} s (step {step}): {violation}")]
    Limit {
        /// Simulated time of the row (s).
        time: f64,
        /// The step's index (the row's state is the one after that many steps).
        step: usize,
        /// The first joint beyond a limit (lowest index; position before velocity).
        violation: JointLimitViolation,
    },
    /// The run was refused before it started because of its length.
    #[error("{0}")]
    RunLength(#[from] RunLengthError),
}

/// Why a closed-chain simulation diverged ([`crate::sim::SimError::Diverged`]).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum Divergence {
    /// The controller returned a non-finite torque for joint `joint` (0-based over N12).
    #[error("controller torque {joint} is not finite")]
    TorqueNotFinite {
        /// The joint (0-based over both arms).
        joint: usize,
        /// The torque returned.
        value: f64,
    },
    /// After the integration step, entry `index` of `quantity` (`"q"` or `"qd"`) is not finite.
    #[error("the state is not finite ({quantity}[{index}] = {})", Num(*.value))]
    StateNotFinite {
        /// `"q"` or `"qd"`.
        quantity: &'static str,
        /// The entry (0-based over both arms).
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The closure error after the step (before projection), `error` (the norm of the 6-vector
    /// [m; rad]), is above the option `max_closure_error` (or NaN).
    #[error("closure error {error:.3e} exceeds {max:.1e}")]
    ClosureError {
        /// The norm of the closure error (m and rad).
        error: f64,
        /// The option `max_closure_error`.
        max: f64,
    },
}

/// A closed-chain simulation option or initial state that cannot be used
/// ([`crate::sim::SimError::Options`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimOptionsError {
    /// The initial `q` and `q̇` must both have the chain's `expected` (N12) entries.
    #[error("initial state: expected {expected} joints, got q {q} and qd {qd}")]
    StateLength {
        /// N12.
        expected: usize,
        /// The length of `q`.
        q: usize,
        /// The length of `q̇`.
        qd: usize,
    },
    /// `dt` must be finite and positive.
    #[error("dt must be positive, got {}", Num(*.dt))]
    Dt {
        /// The step given (s).
        dt: f64,
    },
    /// `record_every` must be at least 1.
    #[error("record_every must be at least 1")]
    RecordEvery,
    /// The projections' iteration counts must be at least 1.
    #[error("initial_projection_iterations and projection_iterations must be at least 1")]
    ProjectionIterations,
    /// A projection's iteration count above [`crate::sim::MAX_PROJECTION_ITERATIONS`].
    #[error("{what}: expected at most {max}, got {value}")]
    TooManyIterations {
        /// The option's name.
        what: &'static str,
        /// The value given.
        value: usize,
        /// [`crate::sim::MAX_PROJECTION_ITERATIONS`].
        max: usize,
    },
    /// `damping` must have one value per joint (N12).
    #[error("damping: expected {expected} values, got {got}")]
    DampingLength {
        /// N12.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// `damping[joint]` is negative or not finite.
    #[error("damping must be finite and non-negative, got {} for joint {joint}", Num(*.value))]
    Damping {
        /// The joint (0-based over both arms).
        joint: usize,
        /// The value given (N m s/rad or N s/m).
        value: f64,
    },
    /// `projection_tol` or `max_closure_error` is not finite and positive.
    #[error("{what}: expected a finite value > 0, got {value}")]
    NotPositive {
        /// The option's name.
        what: &'static str,
        /// The value given.
        value: f64,
    },
}

impl SimOptionsError {
    /// Check a time step: finite and > 0 (the rule of [`crate::sim::SimOptions::dt`], which a
    /// front end may check before it builds the rest of the options).
    pub fn check_dt(dt: f64) -> Result<(), SimOptionsError> {
        if dt.is_finite() && dt > 0.0 {
            Ok(())
        } else {
            Err(SimOptionsError::Dt { dt })
        }
    }

    /// Check a viscous joint damping for `dof` joints: one finite value ≥ 0 per joint (the
    /// rule of [`crate::sim::SimOptions::damping`] and of the decoupled controller's damping
    /// compensation).
    pub fn check_damping(damping: &[f64], dof: usize) -> Result<(), SimOptionsError> {
        if damping.len() != dof {
            return Err(SimOptionsError::DampingLength { expected: dof, got: damping.len() });
        }
        match damping.iter().enumerate().find(|(_, x)| !(x.is_finite() && **x >= 0.0)) {
            Some((joint, &value)) => Err(SimOptionsError::Damping { joint, value }),
            None => Ok(()),
        }
    }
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
    /// The duration is negative or not finite.
    #[error("duration: expected a finite value ≥ 0, got {}", Num(*.duration))]
    Duration {
        /// The duration given (s).
        duration: f64,
    },
    /// The run would take more than the maximum number of steps.
    #[error("duration {} s at dt = {} s is {steps:.3e} steps, more than the maximum of {max} steps per run", Num(*.duration), Num(*.dt))]
    TooManySteps {
        /// The duration (s).
        duration: f64,
        /// The time step (s).
        dt: f64,
        /// `duration / dt`, rounded.
        steps: f64,
        /// [`MAX_RUN_STEPS`].
        max: u64,
    },
    /// The record would exceed [`MAX_RECORD_BYTES`].
    #[error("the record would hold {rows} rows of {row_bytes} bytes ({bytes} bytes in all), more than the maximum of {max} bytes: record every k-th step (record_every) or run in shorter pieces")]
    RecordTooLarge {
        /// Rows the record would hold.
        rows: u128,
        /// Bytes per row.
        row_bytes: usize,
        /// `rows × row_bytes`.
        bytes: u128,
        /// [`MAX_RECORD_BYTES`].
        max: usize,
    },
    /// The record could not be allocated.
    #[error("cannot allocate the record of {rows} rows ({bytes} bytes): out of memory")]
    OutOfMemory {
        /// Rows asked for.
        rows: usize,
        /// Bytes asked for.
        bytes: usize,
    },
}

impl RunLengthError {
    /// The number of steps of a run of `duration` seconds at time step `dt` (rounded to whole
    /// steps), or why it is refused: a non-finite or negative duration, more than
    /// [`MAX_RUN_STEPS`] steps.
    pub fn steps(duration: f64, dt: f64) -> Result<usize, RunLengthError> {
        Self::steps_within(duration, dt, MAX_RUN_STEPS)
    }

    /// [`Self::steps`] with a smaller bound than [`MAX_RUN_STEPS`] (a front end's own limit,
    /// such as a scenario's `max_steps`): more than `max.min(MAX_RUN_STEPS)` steps is
    /// [`RunLengthError::TooManySteps`] with that bound.
    pub fn steps_within(duration: f64, dt: f64, max: u64) -> Result<usize, RunLengthError> {
        let max = max.min(MAX_RUN_STEPS);
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(RunLengthError::Duration { duration });
        }
        let steps = (duration / dt).round();
        if !steps.is_finite() || steps > max as f64 {
            return Err(RunLengthError::TooManySteps { duration, dt, steps, max });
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
        assert_eq!(RunLengthError::steps_within(1.0, 1e-3, 1000), Ok(1000));
        assert!(matches!(RunLengthError::steps_within(1.0, 1e-3, 999), Err(RunLengthError::TooManySteps { steps, max: 999, .. }) if steps == 1000.0));
        assert!(matches!(RunLengthError::steps_within(1e10, 1e-3, u64::MAX), Err(RunLengthError::TooManySteps { max: MAX_RUN_STEPS, .. })));
        assert!(RunLengthError::check_record(0, 1000, 1000).is_ok());
        let e = RunLengthError::check_record(10, usize::MAX, 1000).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("rows") && text.contains("bytes") && text.contains("record_every"), "{text}");
    }
}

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

/// Why [`crate::DualArmModel::grasp`] cannot close the chain at an object pose.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GraspError {
    /// The object pose is not a rigid transform.
    #[error("object pose is not a rigid transform: {source}")]
    BadObjectPose {
        /// What is wrong with the pose.
        source: PoseError,
    },
    /// The seed does not have N12 values.
    #[error("grasp seed has length {got}, expected {expected} (N12, both arms' joints)")]
    SeedLength {
        /// N12, the two arms' degrees of freedom together.
        expected: usize,
        /// The seed's length.
        got: usize,
    },
    /// Arm `arm` (1 or 2) cannot put its tool on its grasp frame.
    #[error("arm {arm} cannot reach its grasp frame: {source}")]
    Unreachable {
        /// Which arm: 1 or 2.
        arm: usize,
        /// Why its inverse kinematics failed.
        source: IkError,
    },
}
