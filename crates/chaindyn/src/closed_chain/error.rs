//! Why a closed chain cannot be built or evaluated, a grasp contact's figures cannot be used,
//! or the chain cannot be closed at an object pose.

use crate::algorithms::DynamicsError;
use crate::kinematics::IkError;
use crate::model::{JointLimitViolation, NumberRule};
use crate::num::Num;
use crate::spatial::PoseError;

/// Why a two-arm closed chain cannot be built or evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ClosedChainError {
    /// The object's mass is not positive and finite.
    #[error("object mass must be positive and finite, got {}", Num(*.mass))]
    ObjectMass {
        /// The mass given (kg).
        mass: f64,
    },
    /// A side of a solid box is not > 0.
    #[error("box side {index} must be > 0, got {value}")]
    BoxSide {
        /// The side (0: along x, 1: y, 2: z).
        index: usize,
        /// The length given (m).
        value: f64,
    },
    /// A solid box whose inertia is beyond the floating-point range.
    #[error("a box of {mass} kg with a side of {side} m has an inertia beyond the floating-point range")]
    BoxInertia {
        /// The mass given (kg).
        mass: f64,
        /// Its largest side (m).
        side: f64,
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
    /// A torque schedule replayed by a simulation (`crate::sim::TorqueReplay`) was asked
    /// for the torque of a state after the one its last row drives.
    #[error("the torque schedule has {rows} rows (one per evaluated state, t = 0 to {last_time} s): none for the state at row {row}", last_time = Num((*.rows as f64 - 1.0) * *.dt))]
    ScheduleEnded {
        /// The time asked for (s).
        time: f64,
        /// The row it falls on, `round(time / dt)`.
        row: u64,
        /// The schedule's rows.
        rows: usize,
        /// The schedule's step (s).
        dt: f64,
    },
    /// A closed chain of k arms was given fewer than two arms.
    #[error("a closed chain needs at least 2 arms, got {got}")]
    TooFewArms {
        /// The number of arms given.
        got: usize,
    },
    /// An arm index (1-based) that names no arm j ≥ 2 of the chain (arm j ≥ 2's internal
    /// wrench reference).
    #[error("arm {index}: the internal wrench has a block for arms 2 to {arms}")]
    ArmIndex {
        /// The index given.
        index: usize,
        /// The chain's arm count, k.
        arms: usize,
    },
    /// The load shares do not match the arms: one share per arm.
    #[error("load shares: expected {expected} (one per arm), got {got}")]
    SharesLength {
        /// The number of arms, k.
        expected: usize,
        /// The number of shares given.
        got: usize,
    },
    /// A load share `c_i` is outside [0, 1].
    #[error("load share c{index} must lie in [0, 1], got {}", Num(*.value))]
    Share {
        /// Which arm (1-based).
        index: usize,
        /// The value given.
        value: f64,
    },
    /// The load shares do not sum to 1 within [`crate::DualArmModel::SHARE_SUM_TOL`].
    #[error("load shares must sum to 1 (within {tol:e}), they sum to {}", Num(*.sum))]
    ShareSum {
        /// Their sum.
        sum: f64,
        /// The tolerance.
        tol: f64,
    },
    /// The object's grasp count differs from the arm count (arm i holds grasp i).
    #[error("the object has {grasps} grasp frames, the chain has {arms} arms (one grasp per arm)")]
    GraspCount {
        /// The object's grasp frames.
        grasps: usize,
        /// The arms, k.
        arms: usize,
    },
    /// An object needs at least two grasp frames.
    #[error("an object needs at least 2 grasp frames, got {got}")]
    TooFewGrasps {
        /// The number given.
        got: usize,
    },
    /// A grasp contact list differs in length from the object's grasps.
    #[error("grasp contacts: expected {expected} (one per grasp), got {got}")]
    ContactCount {
        /// The object's grasp count.
        expected: usize,
        /// The number given.
        got: usize,
    },
    /// The arms' gravity vectors differ (arm 1 against arm `arm`), in a chain of more than two.
    #[error("arm {arm} has a gravity vector ({other:?} m/s²) different from arm 1's ({arm1:?} m/s²)")]
    GravityMismatchArm {
        /// The arm that differs from arm 1 (1-based, ≥ 3).
        arm: usize,
        /// Arm 1's gravity.
        arm1: [f64; 3],
        /// Its gravity.
        other: [f64; 3],
    },
    /// The k arms together have fewer joints than the `6(k − 1)` closure constraints (k > 2).
    #[error("a closed chain of {arms} arms needs at least {needed} joints, these have {dof}")]
    TooFewJointsArms {
        /// The arms, k.
        arms: usize,
        /// `6(k − 1)`.
        needed: usize,
        /// Their joints together.
        dof: usize,
    },
    /// Something that only exists for two arms (the controller, the simulator, `c1`, ...) was
    /// asked of a chain of k ≠ 2 arms.
    #[error("{what} needs exactly 2 arms, got {got}")]
    NeedsTwoArms {
        /// What was asked.
        what: &'static str,
        /// The chain's arm count, k.
        got: usize,
    },
    /// Analytic derivatives were asked of something that has none here: a controller other
    /// than the decoupled one, a force policy that solves a program, a state whose evaluation
    /// already changed the controller's run state.
    #[error("no analytic derivatives for {what}")]
    NoDerivatives {
        /// What was asked.
        what: &'static str,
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
    /// `A*` of a chain of more than two arms has rank below its 6(k − 1) rows at this state.
    #[error("the internal-force matrix A* has rank {rank} < {rows} (an arm is at a singularity)")]
    RankDeficientRows {
        /// The rank of `A*`.
        rank: usize,
        /// Its rows, 6(k − 1).
        rows: usize,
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
