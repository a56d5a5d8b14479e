//! The arm model: an immutable description of a serial chain (Pinocchio's `Model`).
//!
//! Bodies are numbered from the base outwards: body `i` moves with joint `i` and its frame is
//! joint `i`'s frame (the URDF child-link frame). Body `i`'s parent is body `i − 1`, or the fixed
//! base for `i = 0`, so every recursive pass is a plain forward or reverse loop. Everything
//! rigidly attached to a body (fixed joints, locked joints, a hand below the tip) is folded into
//! it; frames of the folded links are kept so that every link's pose can be computed.

mod error;
mod file;
mod rules;
mod scan;
pub(crate) mod urdf;

pub use error::{FileKind, JointLimitViolation, LimitKind, ModelError, NumberRule, ReadFailure, VectorProblem};
pub use file::{read_text_file, special_kind, ReadError};
pub(crate) use rules::printable;
pub use rules::MAX_MAGNITUDE;
pub use scan::{MAX_URDF_BYTES, MAX_URDF_DEPTH, MAX_URDF_ELEMENTS};
pub use urdf::ArmOptions;

/// The most degrees of freedom an arm may have: its `Data` holds dense n × n matrices (8 MB
/// each at this size), so a URDF chain of many thousand joints is refused at load.
pub const MAX_DOF: usize = 1000;

/// The smallest non-zero link mass accepted, in kg (a mass of exactly 0 is a massless link).
pub const MIN_MASS: f64 = 1e-12;

use crate::spatial::{Inertia, RotationShape, SE3};
use nalgebra::Vector3;
use std::sync::Arc;

/// The motion a joint allows. Continuous joints are revolute joints without limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum JointKind {
    /// Rotation about the axis (rad).
    Revolute,
    /// Translation along the axis (m).
    Prismatic,
}

/// One degree of freedom of the chain.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Joint {
    /// The URDF joint's name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// True for a URDF `continuous` joint (revolute without position limits).
    pub continuous: bool,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Pose of the joint frame at `q = 0` in the parent body's frame (the base for joint 0).
    pub placement: SE3,
    /// Position limits (−∞, ∞ when absent or continuous).
    pub lower: f64,
    /// Upper position limit (∞ when absent or continuous).
    pub upper: f64,
    /// Velocity and effort limits (∞ when absent).
    pub velocity_limit: f64,
    /// Effort limit (N m or N; ∞ when absent).
    pub effort_limit: f64,
    /// Viscous damping and Coulomb friction from URDF `<dynamics>` (0 when absent).
    pub damping: f64,
    /// Coulomb friction (0 when absent).
    pub friction: f64,
}

impl Joint {
    /// Joint transform `X_J(q)`: pose of the moved frame in the joint frame at `q = 0`.
    #[inline]
    pub fn motion(&self, q: f64) -> SE3 {
        match self.kind {
            JointKind::Revolute => SE3::new(crate::spatial::axis_angle(&self.axis, q), Vector3::zeros()),
            JointKind::Prismatic => SE3::from_translation(self.axis * q),
        }
    }
}

/// Which body a frame is fixed to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum BodyRef {
    /// The fixed base (its pose in the world is the model's base pose).
    Base,
    /// Moving body `i` (the body of joint `i`).
    Body(usize),
}

/// A named frame rigidly attached to a body: every URDF link the arm carries has one.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Frame {
    /// The URDF link's name.
    pub name: String,
    /// The body it is fixed to.
    pub body: BodyRef,
    /// Pose of the frame in the body's frame.
    pub placement: SE3,
}

/// An immutable serial-chain model; build it once, then make a [`crate::Data`] from it.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Shared (immutable) between clones, so that [`Model::same_dynamics`] of a model and its
    /// clone is a pointer comparison.
    joints: Arc<[Joint]>,
    /// Inertia of each moving body in its own frame (all folded links combined exactly);
    /// shared between clones as `joints`.
    inertias: Arc<[Inertia]>,
    frames: Vec<Frame>,
    /// Tool frame: its pose in the last body's frame.
    tool: SE3,
    /// Pose of the tip link in the last body's frame (tool = tip ∘ tool offset).
    tip_placement: SE3,
    tool_offset: SE3,
    base_pose: SE3,
    gravity: Vector3<f64>,
    base_link: String,
    tip_link: String,
    joint_names: Vec<String>,
    /// Shape of each joint placement's rotation (forward kinematics skips its exact zeros).
    placement_shapes: Vec<RotationShape>,
}

impl Model {
    /// True if `compute_all_terms` gives the same results for both models at every state: same
    /// joints (kind, axis, placement), body inertias, tool placement, base pose and gravity
    /// (names, limits and frames may differ). Allocates nothing.
    pub fn same_dynamics(&self, other: &Model) -> bool {
        // Clones share `joints` and `inertias` (immutable): the same allocation, the same values.
        (Arc::ptr_eq(&self.joints, &other.joints)
            || (self.joints.len() == other.joints.len()
                && self.joints.iter().zip(other.joints.iter()).all(|(a, b)| a.kind == b.kind && a.axis == b.axis && a.placement == b.placement)))
            && (Arc::ptr_eq(&self.inertias, &other.inertias) || self.inertias == other.inertias)
            && self.tool == other.tool
            && self.base_pose == other.base_pose
            && self.gravity == other.gravity
    }
    /// Number of degrees of freedom (`nq = nv`).
    #[inline]
    pub fn dof(&self) -> usize {
        self.joints.len()
    }
    /// The joints, base to tip.
    #[inline]
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }
    /// Shape of each joint placement's rotation, in joint order.
    #[inline]
    pub(crate) fn placement_shapes(&self) -> &[RotationShape] {
        &self.placement_shapes
    }
    /// The joints' names, base to tip.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }
    /// Inertia of body `i` in its own frame.
    #[inline]
    pub fn inertias(&self) -> &[Inertia] {
        &self.inertias
    }
    /// Every frame the arm carries: the base's links, then each body's links in chain order.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }
    /// Index in [`Self::frames`] of the frame called `name`.
    pub fn frame_index(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }
    /// Tool frame pose in the last body's frame.
    #[inline]
    pub fn tool_placement(&self) -> &SE3 {
        &self.tool
    }
    /// The tool offset on the tip link given when the model was built.
    pub fn tool_pose(&self) -> &SE3 {
        &self.tool_offset
    }
    /// Pose of the base link in the world.
    #[inline]
    pub fn base_pose(&self) -> &SE3 {
        &self.base_pose
    }
    /// Gravity (world, m/s²).
    #[inline]
    pub fn gravity(&self) -> &Vector3<f64> {
        &self.gravity
    }
    /// The base link's name.
    pub fn base_link(&self) -> &str {
        &self.base_link
    }
    /// The tip link's name.
    pub fn tip_link(&self) -> &str {
        &self.tip_link
    }
    /// Total mass of the moving bodies.
    pub fn mass(&self) -> f64 {
        self.inertias.iter().map(|i| i.mass).sum()
    }

    /// The same arm with another base pose (checked as [`ArmOptions::base_pose`]: a rigid
    /// transform whose translation passes the magnitude rule).
    pub fn with_base_pose(&self, base_pose: SE3) -> Result<Model, ModelError> {
        rules::check_pose("base_pose", &base_pose)?;
        Ok(Model { base_pose, ..self.clone() })
    }

    /// The same arm with another tool offset on the tip link (checked as
    /// [`ArmOptions::tool_pose`]).
    pub fn with_tool_pose(&self, tool_pose: SE3) -> Result<Model, ModelError> {
        rules::check_pose("tool_pose", &tool_pose)?;
        Ok(Model { tool: self.tip_placement * tool_pose, tool_offset: tool_pose, ..self.clone() })
    }

    /// The same arm under another gravity vector.
    pub fn with_gravity(&self, gravity: Vector3<f64>) -> Result<Model, ModelError> {
        if !gravity.iter().all(|g| g.is_finite()) {
            return Err(ModelError::NonFiniteGravity);
        }
        Ok(Model { gravity, ..self.clone() })
    }

    /// Pose of the tip link in the last body's frame (the tool placement is this followed by
    /// [`Self::tool_pose`]).
    pub fn tip_placement(&self) -> &SE3 {
        &self.tip_placement
    }

    /// A model from its parts, with what follows from them derived here, once, for the URDF
    /// cut and a restored state alike (the tool placement `tip ∘ tool offset`, the joint
    /// names, the placement shapes). Nothing is checked here: the callers (`urdf::cut`,
    /// `crate::state`) have checked the parts.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_parts(
        joints: Vec<Joint>,
        inertias: Vec<Inertia>,
        frames: Vec<Frame>,
        tip_placement: SE3,
        tool_offset: SE3,
        base_pose: SE3,
        gravity: Vector3<f64>,
        base_link: String,
        tip_link: String,
    ) -> Model {
        let joint_names = joints.iter().map(|j| j.name.clone()).collect();
        let placement_shapes = joints.iter().map(|j| RotationShape::of(&j.placement.rotation)).collect();
        Model {
            joints: joints.into(),
            inertias: inertias.into(),
            frames,
            tool: tip_placement * tool_offset,
            tip_placement,
            tool_offset,
            base_pose,
            gravity,
            base_link,
            tip_link,
            joint_names,
            placement_shapes,
        }
    }

    /// A configuration inside the joint limits, close to zero: `clamp(0, lower, upper)`.
    pub fn neutral(&self) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| if j.lower <= j.upper { 0f64.clamp(j.lower, j.upper) } else { 0.0 })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::RotationShape::{About, Identity};

    /// The shipped arms' placements are the identity or single-axis rotations (URDF `rpy` with
    /// one angle), so forward kinematics takes the short products for every joint.
    #[test]
    fn shipped_placements_have_short_shapes() {
        let panda = ArmOptions::new("panda_hand").lock("panda_finger_joint1", 0.0).lock("panda_finger_joint2", 0.0);
        let m = Model::from_urdf_str(include_str!("../../models/panda.urdf"), &panda).unwrap();
        assert_eq!(m.placement_shapes(), &[Identity, About(0), About(0), About(0), About(0), About(0), About(0)]);
        let m = Model::from_urdf_str(include_str!("../../models/ur5.urdf"), &ArmOptions::new("ee_link")).unwrap();
        assert_eq!(m.placement_shapes(), &[Identity, About(1), Identity, About(1), Identity, Identity]);
    }
}
