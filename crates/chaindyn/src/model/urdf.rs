//! Building a [`Model`] from a URDF: one serial chain from a base link to a tip link.
//!
//! Rules (issue #2):
//! - joints on the path base → tip: revolute, continuous and prismatic joints are degrees of
//!   freedom unless locked; fixed and locked joints are folded into their parent body;
//!   floating, planar and spherical joints are an error;
//! - subtrees hanging off the path: below the fixed base they are ignored when they start with
//!   a movable joint (kept as base frames when fixed); below a moving body they are folded in,
//!   and every movable joint there must be locked;
//! - links without `<inertial>` are massless; inertias are checked for physical validity;
//! - the mass matrix at the neutral configuration must be positive definite.

use super::{BodyRef, Frame, Joint, JointKind, Model};
use crate::error::ModelError;
use crate::spatial::{Inertia, RotationShape, SE3};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::collections::HashMap;
use std::path::Path;

/// How to cut an arm out of a URDF.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmOptions {
    /// Last link of the chain (the tool frame is attached to it).
    pub tip_link: String,
    /// First link of the chain (fixed in the world); the URDF root when `None`.
    pub base_link: Option<String>,
    /// Pose of the base link in the world.
    pub base_pose: SE3,
    /// Pose of the tool frame in the tip link's frame.
    pub tool_pose: SE3,
    /// Joints held at a fixed value, folded into their parent body.
    pub locked: Vec<(String, f64)>,
    /// Gravity in the world frame.
    pub gravity: Vector3<f64>,
}

impl ArmOptions {
    pub fn new(tip_link: impl Into<String>) -> Self {
        Self {
            tip_link: tip_link.into(),
            base_link: None,
            base_pose: SE3::identity(),
            tool_pose: SE3::identity(),
            locked: Vec::new(),
            gravity: Vector3::new(0.0, 0.0, -9.81),
        }
    }
    pub fn base_link(mut self, name: impl Into<String>) -> Self {
        self.base_link = Some(name.into());
        self
    }
    pub fn base_pose(mut self, pose: SE3) -> Self {
        self.base_pose = pose;
        self
    }
    pub fn tool_pose(mut self, pose: SE3) -> Self {
        self.tool_pose = pose;
        self
    }
    pub fn lock(mut self, joint: impl Into<String>, value: f64) -> Self {
        self.locked.push((joint.into(), value));
        self
    }
    pub fn gravity(mut self, g: Vector3<f64>) -> Self {
        self.gravity = g;
        self
    }
}

impl Model {
    /// Read a URDF file and cut the arm described by `opts` out of it.
    pub fn from_urdf_file(path: impl AsRef<Path>, opts: &ArmOptions) -> Result<Model, ModelError> {
        let path = path.as_ref();
        let xml = std::fs::read_to_string(path)
            .map_err(|e| ModelError::Io { path: path.display().to_string(), message: e.to_string() })?;
        Self::from_urdf_str(&xml, opts)
    }

    /// Parse URDF text and cut the arm described by `opts` out of it.
    pub fn from_urdf_str(xml: &str, opts: &ArmOptions) -> Result<Model, ModelError> {
        // urdf-rs rejects an empty `<texture/>` element, which some published URDFs carry.
        let cleaned = xml.replace("<texture/>", "").replace("<texture />", "");
        let robot = urdf_rs::read_from_string(&cleaned).map_err(|e| ModelError::Parse { message: e.to_string() })?;
        build(&robot, opts)
    }
}

fn kind_name(t: &urdf_rs::JointType) -> &'static str {
    use urdf_rs::JointType::*;
    match t {
        Revolute => "revolute",
        Continuous => "continuous",
        Prismatic => "prismatic",
        Fixed => "fixed",
        Floating => "floating",
        Planar => "planar",
        Spherical => "spherical",
    }
}

fn is_movable(t: &urdf_rs::JointType) -> bool {
    use urdf_rs::JointType::*;
    matches!(t, Revolute | Continuous | Prismatic)
}

fn pose_of(p: &urdf_rs::Pose) -> SE3 {
    SE3::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

/// The link's inertia in its own frame, checked for physical validity.
fn link_inertia(link: &urdf_rs::Link) -> Result<Inertia, ModelError> {
    let i = &link.inertial;
    let name = || link.name.clone();
    let m = i.mass.value;
    let t = &i.inertia;
    let vals = [m, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    if vals.iter().any(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite { link: name(), what: "inertial" });
    }
    let o = &i.origin;
    if o.xyz.0.iter().chain(o.rpy.0.iter()).any(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite { link: name(), what: "inertial origin" });
    }
    if m < 0.0 {
        return Err(ModelError::NegativeMass { link: name(), mass: m });
    }
    let ic = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let mut ev = SymmetricEigen::new(ic).eigenvalues;
    ev.as_mut_slice().sort_by(|a, b| a.partial_cmp(b).unwrap());
    let moments = [ev[0], ev[1], ev[2]];
    // Relative tolerance for rounding in published figures.
    let tol = 1e-9 * (ev[2].abs() + f64::MIN_POSITIVE);
    if ev[0] < -tol {
        return Err(ModelError::InertiaNotPositive { link: name(), moments });
    }
    if ev[0] + ev[1] < ev[2] - tol {
        return Err(ModelError::TriangleInequality { link: name(), moments });
    }
    let com_frame = pose_of(o);
    Ok(Inertia { mass: m, com: Vector3::zeros(), inertia_com: ic }.transformed(&com_frame))
}

struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    link_index: HashMap<&'a str, usize>,
    /// Joint whose child is link `l`.
    parent_joint: Vec<Option<usize>>,
    /// Joints whose parent is link `l`.
    child_joints: Vec<Vec<usize>>,
}

impl<'a> Tree<'a> {
    fn new(robot: &'a urdf_rs::Robot) -> Result<Self, ModelError> {
        let mut link_index = HashMap::new();
        for (k, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), k).is_some() {
                return Err(ModelError::DuplicateLink { name: l.name.clone() });
            }
        }
        let n = robot.links.len();
        let mut parent_joint = vec![None; n];
        let mut child_joints = vec![Vec::new(); n];
        for (k, j) in robot.joints.iter().enumerate() {
            let get = |name: &str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| ModelError::DanglingJoint { joint: j.name.clone(), link: name.to_string() })
            };
            let (p, c) = (get(&j.parent.link)?, get(&j.child.link)?);
            parent_joint[c] = Some(k);
            child_joints[p].push(k);
        }
        Ok(Self { robot, link_index, parent_joint, child_joints })
    }

    fn link(&self, role: &'static str, name: &str) -> Result<usize, ModelError> {
        self.link_index.get(name).copied().ok_or_else(|| ModelError::UnknownLink { role, name: name.to_string() })
    }

    fn root(&self) -> Result<usize, ModelError> {
        let roots: Vec<usize> = (0..self.robot.links.len()).filter(|&l| self.parent_joint[l].is_none()).collect();
        match roots.len() {
            0 => Err(ModelError::NoRoot),
            1 => Ok(roots[0]),
            _ => Err(ModelError::SeveralRoots { names: roots.iter().map(|&l| self.robot.links[l].name.clone()).collect() }),
        }
    }

    fn child_link(&self, joint: usize) -> usize {
        self.link_index[self.robot.joints[joint].child.link.as_str()]
    }
}

/// Accumulates bodies and frames while walking the tree.
struct Builder<'a> {
    tree: &'a Tree<'a>,
    locked: HashMap<&'a str, f64>,
    joints: Vec<Joint>,
    inertias: Vec<Inertia>,
    frames: Vec<Frame>,
    unlocked_branch: Vec<String>,
}

impl<'a> Builder<'a> {
    /// Register link `l`, rigidly attached to `body` at `placement`; fold its inertia in.
    fn add_link(&mut self, l: usize, body: BodyRef, placement: SE3) -> Result<(), ModelError> {
        let link = &self.tree.robot.links[l];
        let inertia = link_inertia(link)?;
        if let BodyRef::Body(b) = body {
            self.inertias[b] = self.inertias[b].combined(&inertia.transformed(&placement));
        }
        self.frames.push(Frame { name: link.name.clone(), body, placement });
        Ok(())
    }

    /// The transform across a fixed or locked joint.
    fn rigid_transform(&self, jk: usize) -> Result<Option<SE3>, ModelError> {
        let j = &self.tree.robot.joints[jk];
        let origin = pose_of(&j.origin);
        if j.joint_type == urdf_rs::JointType::Fixed {
            return Ok(Some(origin));
        }
        match self.locked.get(j.name.as_str()) {
            Some(&value) if is_movable(&j.joint_type) => {
                let joint = make_joint(j)?;
                Ok(Some(origin * joint.motion(value)))
            }
            _ => Ok(None),
        }
    }

    /// Fold the subtree hanging from link `l` by joint `jk` (not on the path) into `body`.
    fn fold_subtree(&mut self, jk: usize, body: BodyRef, parent_placement: SE3) -> Result<(), ModelError> {
        let j = &self.tree.robot.joints[jk];
        let x = match self.rigid_transform(jk)? {
            Some(x) => x,
            None => {
                match body {
                    // Movable joints hanging from the fixed base are not part of the arm.
                    BodyRef::Base => return Ok(()),
                    BodyRef::Body(_) => {
                        self.unlocked_branch.push(j.name.clone());
                        return Ok(());
                    }
                }
            }
        };
        let child = self.tree.child_link(jk);
        let placement = parent_placement * x;
        self.add_link(child, body, placement)?;
        for &c in &self.tree.child_joints[child] {
            self.fold_subtree(c, body, placement)?;
        }
        Ok(())
    }
}

fn make_joint(j: &urdf_rs::Joint) -> Result<Joint, ModelError> {
    use urdf_rs::JointType::*;
    let kind = match j.joint_type {
        Revolute | Continuous => JointKind::Revolute,
        Prismatic => JointKind::Prismatic,
        ref t => return Err(ModelError::UnsupportedJoint { name: j.name.clone(), kind: kind_name(t).into() }),
    };
    let a = Vector3::from(j.axis.xyz.0);
    let norm = a.norm();
    if !(norm.is_finite() && norm > 1e-12) {
        return Err(ModelError::ZeroAxis { name: j.name.clone() });
    }
    if j.origin.xyz.0.iter().chain(j.origin.rpy.0.iter()).any(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite { link: j.child.link.clone(), what: "joint origin" });
    }
    let continuous = j.joint_type == Continuous;
    let lim = &j.limit;
    let (lower, upper) = if continuous || !(lim.lower < lim.upper) || (lim.lower == 0.0 && lim.upper == 0.0) {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        (lim.lower, lim.upper)
    };
    let pos_or_inf = |v: f64| if v.is_finite() && v > 0.0 { v } else { f64::INFINITY };
    let (damping, friction) = j.dynamics.as_ref().map(|d| (d.damping, d.friction)).unwrap_or((0.0, 0.0));
    Ok(Joint {
        name: j.name.clone(),
        kind,
        continuous,
        axis: a / norm,
        placement: pose_of(&j.origin),
        lower,
        upper,
        velocity_limit: pos_or_inf(lim.velocity),
        effort_limit: pos_or_inf(lim.effort),
        damping,
        friction,
    })
}

fn build(robot: &urdf_rs::Robot, opts: &ArmOptions) -> Result<Model, ModelError> {
    let tree = Tree::new(robot)?;
    if !opts.gravity.iter().all(|g| g.is_finite()) {
        return Err(ModelError::NonFiniteGravity);
    }
    let tip = tree.link("tip", &opts.tip_link)?;
    let base = match &opts.base_link {
        Some(name) => tree.link("base", name)?,
        None => tree.root()?,
    };
    let mut locked = HashMap::new();
    for (name, value) in &opts.locked {
        let j = robot
            .joints
            .iter()
            .find(|j| &j.name == name)
            .ok_or_else(|| ModelError::UnknownJoint { name: name.clone() })?;
        if !is_movable(&j.joint_type) {
            return Err(ModelError::NotLockable { name: name.clone(), kind: kind_name(&j.joint_type).into() });
        }
        if !value.is_finite() {
            return Err(ModelError::NonFiniteLockedValue { name: name.clone(), value: *value });
        }
        locked.insert(j.name.as_str(), *value);
    }

    // The path of joints from base to tip, base first.
    let mut path = Vec::new();
    let mut l = tip;
    while l != base {
        match tree.parent_joint[l] {
            Some(jk) => {
                path.push(jk);
                l = tree.link_index[robot.joints[jk].parent.link.as_str()];
            }
            None => return Err(ModelError::TipNotBelowBase { tip: opts.tip_link.clone(), base: robot.links[base].name.clone() }),
        }
    }
    path.reverse();
    let on_path: Vec<usize> = path.clone();

    let mut b = Builder { tree: &tree, locked, joints: Vec::new(), inertias: Vec::new(), frames: Vec::new(), unlocked_branch: Vec::new() };
    // Walk down the path, keeping the body the current link is fixed to and its placement there.
    let mut body = BodyRef::Base;
    let mut placement = SE3::identity();
    let mut link = base;
    for step in 0..=path.len() {
        b.add_link(link, body, placement)?;
        let next = path.get(step).copied();
        for &c in &tree.child_joints[link] {
            if Some(c) != next && !on_path.contains(&c) {
                b.fold_subtree(c, body, placement)?;
            }
        }
        let Some(jk) = next else { break };
        let j = &robot.joints[jk];
        match b.rigid_transform(jk)? {
            Some(x) => placement = placement * x,
            None => {
                let mut joint = make_joint(j)?;
                joint.placement = placement * joint.placement;
                b.joints.push(joint);
                b.inertias.push(Inertia::zero());
                body = BodyRef::Body(b.joints.len() - 1);
                placement = SE3::identity();
            }
        }
        link = tree.child_link(jk);
    }
    if !b.unlocked_branch.is_empty() {
        return Err(ModelError::UnlockedBranch { names: b.unlocked_branch });
    }
    let n = b.joints.len();
    if n == 0 {
        return Err(ModelError::NoJoints { base: robot.links[base].name.clone(), tip: opts.tip_link.clone() });
    }
    let tip_placement = placement;
    let joint_names = b.joints.iter().map(|j| j.name.clone()).collect();
    let placement_shapes = b.joints.iter().map(|j| RotationShape::of(&j.placement.rotation)).collect();
    let model = Model {
        joints: b.joints.into(),
        inertias: b.inertias.into(),
        frames: b.frames,
        tool: tip_placement * opts.tool_pose,
        tip_placement,
        tool_offset: opts.tool_pose,
        base_pose: opts.base_pose,
        gravity: opts.gravity,
        base_link: robot.links[base].name.clone(),
        tip_link: opts.tip_link.clone(),
        joint_names,
        placement_shapes,
    };
    check_mass_matrix(&model)?;
    Ok(model)
}

/// A chain whose mass matrix is singular at the neutral configuration has a joint that moves
/// no mass: forward dynamics is undefined there. Name the first such joint.
fn check_mass_matrix(model: &Model) -> Result<(), ModelError> {
    let mut data = crate::Data::new(model);
    let q = model.neutral();
    crate::algorithms::crba(model, &mut data, &q);
    match crate::algorithms::dynamics::factor_mass_matrix(model, &mut data) {
        Ok(()) => Ok(()),
        Err(crate::DynamicsError::SingularMassMatrix { joint, .. }) => Err(ModelError::SingularMassMatrix { joint }),
    }
}
