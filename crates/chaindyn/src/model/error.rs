//! Why an arm model cannot be built or read, and a joint beyond its limits (the model's
//! limits, which the closed chain and both simulators check).

use crate::num::Num;
use crate::spatial::PoseError;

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
