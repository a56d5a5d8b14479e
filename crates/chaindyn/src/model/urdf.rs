//! Building a [`Model`] from a URDF: one serial chain from a base link to a tip link.
//!
//! Rules:
//! - joints on the path base → tip: revolute, continuous and prismatic joints are degrees of
//!   freedom unless locked; fixed and locked joints are folded into their parent body;
//!   floating, planar and spherical joints are an error;
//! - subtrees hanging off the path: below the fixed base they are ignored when they start with
//!   a movable joint (kept as base frames when fixed); below a moving body they are folded in,
//!   and every movable joint there must be locked;
//! - links without `<inertial>` are massless; inertias are checked for physical validity;
//! - the mass matrix at the neutral configuration must be positive definite.
//!
//! Before the tree is walked, the text passes the pre-scan of [`super::scan`] (size, depth,
//! well-formedness, one root element, quaternions), the links and joints must form a tree
//! (unique names, one parent per link, no cycle: each checked with a message naming the
//! links), and every number chaindyn reads passes the magnitude rule of [`check_numbers`].
//! Every traversal is a loop over explicit stacks, linear in the number of links.

use super::rules::out_of_range;
pub(crate) use super::rules::{bounded, bounded_all, check_pose};
#[cfg(doc)]
use super::MAX_MAGNITUDE;
use super::{BodyRef, Frame, Joint, JointKind, Model, MIN_MASS};
use crate::model::{ModelError, NumberRule};
use crate::spatial::{Inertia, SE3};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::collections::HashMap;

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
    /// Options for a chain ending at `tip_link`, from the URDF root, at the world origin, with no tool offset, no locked joint and gravity (0, 0, −9.81) m/s².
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
    /// Start the chain at link `name`.
    pub fn base_link(mut self, name: impl Into<String>) -> Self {
        self.base_link = Some(name.into());
        self
    }
    /// Place the base link at `pose` in the world.
    pub fn base_pose(mut self, pose: SE3) -> Self {
        self.base_pose = pose;
        self
    }
    /// Put the tool frame at `pose` in the tip link's frame.
    pub fn tool_pose(mut self, pose: SE3) -> Self {
        self.tool_pose = pose;
        self
    }
    /// Lock `joint` at `value` (rad or m).
    pub fn lock(mut self, joint: impl Into<String>, value: f64) -> Self {
        self.locked.push((joint.into(), value));
        self
    }
    /// Gravity `g` in the world frame (m/s²).
    pub fn gravity(mut self, g: Vector3<f64>) -> Self {
        self.gravity = g;
        self
    }
}

/// URDF text → the arm described by `opts`: the pre-scan, the parse and the cut, with every
/// check that needs no algorithm. [`Model::from_urdf_str`] adds the mass-matrix check (in
/// `crate::load`, above `algorithms`).
pub(crate) fn cut(xml: &str, opts: &ArmOptions) -> Result<Model, ModelError> {
    super::scan::prescan(xml)?;
    // urdf-rs rejects an empty `<texture/>` element, which some published URDFs carry.
    let cleaned = xml.replace("<texture/>", "").replace("<texture />", "");
    let robot = urdf_rs::read_from_string(&cleaned).map_err(|e| ModelError::Parse { message: super::printable(&e.to_string()) })?;
    build(&robot, opts)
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

fn pose_numbers(element: &dyn Fn() -> String, what: &str, p: &urdf_rs::Pose) -> Result<(), ModelError> {
    bounded_all(element, &format!("{what} xyz"), &p.xyz.0)?;
    bounded_all(element, &format!("{what} rpy"), &p.rpy.0)
}

/// A value that must not be negative (and passes the magnitude rule).
pub(crate) fn non_negative(element: &dyn Fn() -> String, what: &str, value: f64) -> Result<(), ModelError> {
    bounded(element, what, value)?;
    if value < 0.0 {
        return Err(out_of_range(element, what, value, NumberRule::Negative));
    }
    Ok(())
}

/// The load-time rule for every number chaindyn reads from a URDF, applied to every link and
/// joint of the file (used by the arm or not):
/// - every number is finite and at most [`MAX_MAGNITUDE`] (1e12, SI units) in magnitude:
///   origins (m, rad), axes, inertia entries (kg m²), damping and friction;
/// - a mass is 0 (a massless link, as a link without `<inertial>`) or in
///   [[`MIN_MASS`], [`MAX_MAGNITUDE`]] kg; a negative mass is its own error;
/// - damping and friction are not negative;
/// - joint limits are not NaN; an infinite limit means no limit (as URDF 1.2's defaults);
///   effort and velocity limits are not negative.
fn check_numbers(robot: &urdf_rs::Robot) -> Result<(), ModelError> {
    for link in &robot.links {
        let el = || format!("link '{}'", link.name);
        let i = &link.inertial;
        let m = i.mass.value;
        bounded(&el, "mass", m)?;
        if m < 0.0 {
            return Err(ModelError::NegativeMass { link: link.name.clone(), mass: m });
        }
        if m != 0.0 && m < MIN_MASS {
            return Err(out_of_range(&el, "mass", m, NumberRule::BelowMinMass { min: MIN_MASS }));
        }
        let t = &i.inertia;
        for (what, v) in [("ixx", t.ixx), ("ixy", t.ixy), ("ixz", t.ixz), ("iyy", t.iyy), ("iyz", t.iyz), ("izz", t.izz)] {
            bounded(&el, &format!("inertia {what}"), v)?;
        }
        pose_numbers(&el, "inertial origin", &i.origin)?;
    }
    for j in &robot.joints {
        let el = || format!("joint '{}'", j.name);
        pose_numbers(&el, "origin", &j.origin)?;
        bounded_all(&el, "axis", &j.axis.xyz.0)?;
        let lim = &j.limit;
        for (what, v) in [("limit lower", lim.lower), ("limit upper", lim.upper), ("limit effort", lim.effort), ("limit velocity", lim.velocity)] {
            if v.is_nan() {
                return Err(out_of_range(&el, what, v, NumberRule::NotANumber));
            }
        }
        for (what, v) in [("limit effort", lim.effort), ("limit velocity", lim.velocity)] {
            if v < 0.0 {
                return Err(out_of_range(&el, what, v, NumberRule::Negative));
            }
        }
        if let Some(d) = &j.dynamics {
            non_negative(&el, "dynamics damping", d.damping)?;
            non_negative(&el, "dynamics friction", d.friction)?;
        }
    }
    Ok(())
}

/// The link's inertia in its own frame, checked for physical validity. Its numbers have passed
/// [`check_numbers`], so nothing below overflows.
fn link_inertia(link: &urdf_rs::Link) -> Result<Inertia, ModelError> {
    let i = &link.inertial;
    let name = || link.name.clone();
    let m = i.mass.value;
    let t = &i.inertia;
    let o = &i.origin;
    let ic = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let mut ev = SymmetricEigen::new(ic).eigenvalues;
    // The entries are finite, so are the eigenvalues; `Equal` for NaN only keeps sort total.
    ev.as_mut_slice().sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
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
    /// Parent and child link of each joint.
    joint_parent: Vec<usize>,
    joint_child: Vec<usize>,
    /// Joint whose child is link `l`.
    parent_joint: Vec<Option<usize>>,
    /// Joints whose parent is link `l`.
    child_joints: Vec<Vec<usize>>,
}

impl<'a> Tree<'a> {
    /// Index the links and joints and check that they form a tree: unique link and joint
    /// names, joints between known links, one parent per link, no cycle.
    fn new(robot: &'a urdf_rs::Robot) -> Result<Self, ModelError> {
        // Names are quoted by every later error: none may hold a control character.
        let names = robot.links.iter().map(|l| ("link", &l.name)).chain(robot.joints.iter().flat_map(|j| {
            [("joint", &j.name), ("parent link of a joint", &j.parent.link), ("child link of a joint", &j.child.link)]
        }));
        for (kind, name) in names {
            if name.chars().any(char::is_control) {
                return Err(ModelError::BadName { kind, name: super::printable(name) });
            }
        }
        let mut link_index = HashMap::with_capacity(robot.links.len());
        for (k, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), k).is_some() {
                return Err(ModelError::DuplicateLink { name: l.name.clone() });
            }
        }
        let mut joint_names = std::collections::HashSet::with_capacity(robot.joints.len());
        for j in &robot.joints {
            if !joint_names.insert(j.name.as_str()) {
                return Err(ModelError::DuplicateJoint { name: j.name.clone() });
            }
        }
        let n = robot.links.len();
        let mut parent_joint: Vec<Option<usize>> = vec![None; n];
        let mut child_joints = vec![Vec::new(); n];
        let mut joint_parent = Vec::with_capacity(robot.joints.len());
        let mut joint_child = Vec::with_capacity(robot.joints.len());
        for (k, j) in robot.joints.iter().enumerate() {
            let get = |name: &str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| ModelError::DanglingJoint { joint: j.name.clone(), link: name.to_string() })
            };
            let (p, c) = (get(&j.parent.link)?, get(&j.child.link)?);
            if let Some(other) = parent_joint[c] {
                return Err(ModelError::SeveralParents { link: j.child.link.clone(), joints: vec![robot.joints[other].name.clone(), j.name.clone()] });
            }
            parent_joint[c] = Some(k);
            child_joints[p].push(k);
            joint_parent.push(p);
            joint_child.push(c);
        }
        let tree = Self { robot, link_index, joint_parent, joint_child, parent_joint, child_joints };
        tree.check_acyclic()?;
        Ok(tree)
    }

    /// Follow every link's parents up to a root, each link once (linear time): a walk that
    /// meets a link of its own walk has found a cycle, which the error lists parent first.
    fn check_acyclic(&self) -> Result<(), ModelError> {
        const UNSEEN: u8 = 0;
        const ON_WALK: u8 = 1;
        const DONE: u8 = 2;
        let mut state = vec![UNSEEN; self.robot.links.len()];
        let mut walk: Vec<usize> = Vec::new();
        for start in 0..state.len() {
            walk.clear();
            let mut l = start;
            loop {
                match state[l] {
                    DONE => break,
                    ON_WALK => {
                        // `l` was pushed on this walk; the cycle is the walk from there.
                        let from = walk.iter().position(|&w| w == l).unwrap_or(0);
                        let mut path: Vec<String> = walk[from..].iter().rev().map(|&w| self.robot.links[w].name.clone()).collect();
                        let name = self.robot.links[l].name.clone();
                        path.insert(0, name.clone());
                        return Err(ModelError::Cycle { link: name, path });
                    }
                    _ => {}
                }
                state[l] = ON_WALK;
                walk.push(l);
                match self.parent_joint[l] {
                    Some(j) => l = self.joint_parent[j],
                    None => break,
                }
            }
            for &w in &walk {
                state[w] = DONE;
            }
        }
        Ok(())
    }

    fn link(&self, role: &'static str, name: &str) -> Result<usize, ModelError> {
        self.link_index.get(name).copied().ok_or_else(|| ModelError::UnknownLink { role, name: super::printable(name) })
    }

    fn root(&self) -> Result<usize, ModelError> {
        let roots: Vec<usize> = (0..self.robot.links.len()).filter(|&l| self.parent_joint[l].is_none()).collect();
        match roots.len() {
            0 => Err(ModelError::NoRoot),
            1 => Ok(roots[0]),
            _ => Err(ModelError::SeveralRoots { names: roots.iter().map(|&l| self.robot.links[l].name.clone()).collect() }),
        }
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

    /// Fold the subtree hanging from a link by joint `jk` (not on the path) into `body`: a
    /// depth-first walk over an explicit stack, in the order of the joints in the file (the
    /// order of the frames and of the inertia sums).
    fn fold_subtree(&mut self, jk: usize, body: BodyRef, parent_placement: SE3) -> Result<(), ModelError> {
        let tree = self.tree;
        let mut stack = vec![(jk, parent_placement)];
        while let Some((jk, parent_placement)) = stack.pop() {
            let x = match self.rigid_transform(jk)? {
                Some(x) => x,
                None => {
                    // Movable joints hanging from the fixed base are not part of the arm.
                    if let BodyRef::Body(_) = body {
                        self.unlocked_branch.push(tree.robot.joints[jk].name.clone());
                    }
                    continue;
                }
            };
            let child = tree.joint_child[jk];
            let placement = parent_placement * x;
            self.add_link(child, body, placement)?;
            stack.extend(tree.child_joints[child].iter().rev().map(|&c| (c, placement)));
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
    // The axis components passed `check_numbers` (finite, at most 1e12), so the norm is finite.
    let a = Vector3::from(j.axis.xyz.0);
    let norm = a.norm();
    if !(norm.is_finite() && norm > 1e-12) {
        return Err(ModelError::ZeroAxis { name: j.name.clone() });
    }
    let continuous = j.joint_type == Continuous;
    let lim = &j.limit;
    if !continuous && lim.lower > lim.upper {
        return Err(ModelError::LimitsReversed { name: j.name.clone(), lower: lim.lower, upper: lim.upper });
    }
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
    check_numbers(robot)?;
    if !opts.gravity.iter().all(|g| g.is_finite()) {
        return Err(ModelError::NonFiniteGravity);
    }
    bounded_all(&|| "ArmOptions".to_string(), "gravity", opts.gravity.as_slice())?;
    check_pose("base_pose", &opts.base_pose)?;
    check_pose("tool_pose", &opts.tool_pose)?;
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
            .ok_or_else(|| ModelError::UnknownJoint { name: super::printable(name) })?;
        if !is_movable(&j.joint_type) {
            return Err(ModelError::NotLockable { name: name.clone(), kind: kind_name(&j.joint_type).into() });
        }
        if !value.is_finite() {
            return Err(ModelError::NonFiniteLockedValue { name: name.clone(), value: *value });
        }
        bounded(&|| format!("locked joint '{name}'"), "value", *value)?;
        if let Some(first) = locked.insert(j.name.as_str(), *value) {
            return Err(ModelError::LockedTwice { name: name.clone(), first, second: *value });
        }
    }

    // The path of joints from base to tip, base first. The tree has no cycle, so the walk up
    // from the tip reaches a root within as many steps as there are links.
    let mut path = Vec::new();
    let mut on_path = vec![false; robot.joints.len()];
    let mut l = tip;
    while l != base {
        match tree.parent_joint[l] {
            Some(jk) if path.len() < robot.links.len() => {
                path.push(jk);
                on_path[jk] = true;
                l = tree.joint_parent[jk];
            }
            _ => return Err(ModelError::TipNotBelowBase { tip: opts.tip_link.clone(), base: robot.links[base].name.clone() }),
        }
    }
    path.reverse();

    let mut b = Builder { tree: &tree, locked, joints: Vec::new(), inertias: Vec::new(), frames: Vec::new(), unlocked_branch: Vec::new() };
    // Walk down the path, keeping the body the current link is fixed to and its placement there.
    let mut body = BodyRef::Base;
    let mut placement = SE3::identity();
    let mut link = base;
    for step in 0..=path.len() {
        b.add_link(link, body, placement)?;
        let next = path.get(step).copied();
        for &c in &tree.child_joints[link] {
            if Some(c) != next && !on_path[c] {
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
        link = tree.joint_child[jk];
    }
    if !b.unlocked_branch.is_empty() {
        return Err(ModelError::UnlockedBranch { names: b.unlocked_branch });
    }
    let n = b.joints.len();
    if n > super::MAX_DOF {
        // `Data` holds dense n × n matrices: refuse before allocating them.
        return Err(ModelError::TooManyJoints { dof: n, limit: super::MAX_DOF });
    }
    if n == 0 {
        return Err(ModelError::NoJoints { base: robot.links[base].name.clone(), tip: opts.tip_link.clone() });
    }
    Ok(Model::from_parts(
        b.joints,
        b.inertias,
        b.frames,
        placement,
        opts.tool_pose,
        opts.base_pose,
        opts.gravity,
        robot.links[base].name.clone(),
        opts.tip_link.clone(),
    ))
}
