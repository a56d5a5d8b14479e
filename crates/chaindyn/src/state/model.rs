//! The states of the models: an arm ([`Model`]), the held object ([`RigidObject`]) and the
//! closed chain ([`DualArmModel`]).

use super::{finite, length, rigid, Saved, StateError, StateKind};
use crate::closed_chain::{DualArmModel, GraspContact, RigidObject};
use crate::model::{BodyRef, Frame, Joint, Model, MAX_DOF, MIN_MASS};
use crate::spatial::{Inertia, SE3};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The stored parts of a [`Model`] (the module notes of [`crate::state`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelState {
    /// The joints, base to tip.
    pub joints: Vec<Joint>,
    /// Each body's inertia in its own frame.
    pub inertias: Vec<Inertia>,
    /// Every frame the arm carries.
    pub frames: Vec<Frame>,
    /// The tip link's pose in the last body's frame.
    pub tip_placement: SE3,
    /// The tool offset on the tip link.
    pub tool_pose: SE3,
    /// The base link's pose in the world.
    pub base_pose: SE3,
    /// Gravity (world, m/s²).
    pub gravity: Vector3<f64>,
    /// The base link's name.
    pub base_link: String,
    /// The tip link's name.
    pub tip_link: String,
}

const M: StateKind = StateKind::Model;

fn model_err(source: crate::error::ModelError) -> StateError {
    StateError::Model { kind: M, source }
}

/// A placement of the chain (a product of the URDF's placements when links were folded): a
/// finite rigid transform.
fn placement(what: &str, pose: &SE3) -> Result<(), StateError> {
    rigid(M, what, pose)
}

fn joint(j: &Joint) -> Result<(), StateError> {
    let element = || format!("model state joint '{}'", crate::model::printable(&j.name));
    placement(&format!("joint '{}' placement", crate::model::printable(&j.name)), &j.placement)?;
    finite(M, &format!("joint '{}' axis", crate::model::printable(&j.name)), j.axis.as_slice())?;
    let norm = j.axis.norm();
    if !((norm - 1.0).abs() <= 1e-9) {
        return Err(StateError::OutOfRange { kind: M, what: format!("joint '{}' axis norm", crate::model::printable(&j.name)), value: norm, rule: "1 (a unit axis)" });
    }
    if j.lower.is_nan() || j.upper.is_nan() || j.lower > j.upper {
        return Err(model_err(crate::error::ModelError::LimitsReversed { name: j.name.clone(), lower: j.lower, upper: j.upper }));
    }
    for (what, v) in [("velocity limit", j.velocity_limit), ("effort limit", j.effort_limit)] {
        if !(v > 0.0) {
            return Err(StateError::OutOfRange { kind: M, what: format!("joint '{}' {what}", crate::model::printable(&j.name)), value: v, rule: "> 0 (∞ for none)" });
        }
    }
    crate::model::urdf::non_negative(&element, "damping", j.damping).map_err(model_err)?;
    crate::model::urdf::non_negative(&element, "friction", j.friction).map_err(model_err)
}

fn inertia(i: usize, b: &Inertia) -> Result<(), StateError> {
    let element = || format!("model state body {i}");
    let m = b.mass;
    crate::model::urdf::non_negative(&element, "mass", m).map_err(model_err)?;
    if m != 0.0 && m < MIN_MASS {
        return Err(StateError::OutOfRange { kind: M, what: format!("body {i} mass"), value: m, rule: "0 or at least 1e-12 kg" });
    }
    // A body's inertia combines its folded links': finite, not bounded as each link's is.
    finite(M, &format!("body {i} centre of mass"), b.com.as_slice())?;
    finite(M, &format!("body {i} inertia"), b.inertia_com.as_slice())
}

impl Saved for Model {
    const KIND: StateKind = M;
    type State = ModelState;

    fn to_state(&self) -> ModelState {
        ModelState {
            joints: self.joints().to_vec(),
            inertias: self.inertias().to_vec(),
            frames: self.frames().to_vec(),
            tip_placement: *self.tip_placement(),
            tool_pose: *self.tool_pose(),
            base_pose: *self.base_pose(),
            gravity: *self.gravity(),
            base_link: self.base_link().to_string(),
            tip_link: self.tip_link().to_string(),
        }
    }

    /// The parts checked with the URDF path's rules, the derived values computed as it does,
    /// then its check of the mass matrix at the neutral configuration.
    fn from_state(s: ModelState) -> Result<Model, StateError> {
        let n = s.joints.len();
        if n == 0 {
            return Err(model_err(crate::error::ModelError::NoJoints { base: s.base_link, tip: s.tip_link }));
        }
        if n > MAX_DOF {
            return Err(model_err(crate::error::ModelError::TooManyJoints { dof: n, limit: MAX_DOF }));
        }
        length(M, "inertias", n, s.inertias.len())?;
        s.joints.iter().try_for_each(joint)?;
        s.inertias.iter().enumerate().try_for_each(|(i, b)| inertia(i, b))?;
        for f in &s.frames {
            if let BodyRef::Body(b) = f.body {
                if b >= n {
                    return Err(StateError::Length { kind: M, what: format!("frame '{}' body index", crate::model::printable(&f.name)), expected: n, got: b });
                }
            }
            placement(&format!("frame '{}' placement", crate::model::printable(&f.name)), &f.placement)?;
        }
        placement("tip placement", &s.tip_placement)?;
        crate::model::urdf::check_pose("tool_pose", &s.tool_pose).map_err(model_err)?;
        crate::model::urdf::check_pose("base_pose", &s.base_pose).map_err(model_err)?;
        if !s.gravity.iter().all(|g| g.is_finite()) {
            return Err(model_err(crate::error::ModelError::NonFiniteGravity));
        }
        crate::model::urdf::bounded_all(&|| "model state".to_string(), "gravity", s.gravity.as_slice()).map_err(model_err)?;
        let model = Model::from_parts(s.joints, s.inertias, s.frames, s.tip_placement, s.tool_pose, s.base_pose, s.gravity, s.base_link, s.tip_link);
        crate::load::check_mass_matrix(&model).map_err(model_err)?;
        Ok(model)
    }
}

/// The state of a [`RigidObject`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RigidObjectState {
    /// Mass (kg).
    pub mass: f64,
    /// Rotational inertia about the centre of mass, object frame.
    pub inertia: Matrix3<f64>,
    /// The grasp frames' poses in the object frame.
    pub grasps: [SE3; 2],
    /// How each grasp holds the object.
    pub contacts: [GraspContact; 2],
}

pub(crate) fn object_from_state(kind: StateKind, s: RigidObjectState) -> Result<RigidObject, StateError> {
    let cc = |source| StateError::ClosedChain { kind, source };
    for (i, g) in s.grasps.iter().enumerate() {
        SE3::from_homogeneous(&g.to_homogeneous()).map_err(|source| cc(crate::error::ClosedChainError::GraspPose { index: i + 1, source }))?;
    }
    RigidObject::new(s.mass, s.inertia, s.grasps).and_then(|o| o.with_contacts(s.contacts)).map_err(cc)
}

pub(crate) fn object_state(o: &RigidObject) -> RigidObjectState {
    RigidObjectState { mass: o.mass(), inertia: *o.inertia(), grasps: [*o.grasp(0), *o.grasp(1)], contacts: o.contact_pair() }
}

impl Saved for RigidObject {
    const KIND: StateKind = StateKind::RigidObject;
    type State = RigidObjectState;

    /// The first two grasps' (the whole object's for two grasps; [`Saved::to_bytes`] saves an
    /// object of more grasps as a [`MultiGraspObjectState`]).
    fn to_state(&self) -> RigidObjectState {
        object_state(self)
    }

    /// Through [`RigidObject::new`] and [`RigidObject::with_contacts`] (the grasp poses checked
    /// as [`RigidObject::from_homogeneous`] checks them).
    fn from_state(s: RigidObjectState) -> Result<Self, StateError> {
        object_from_state(Self::KIND, s)
    }

    /// Two grasps: [`RigidObjectState`] (kind `RigidObject`); more: [`MultiGraspObjectState`]
    /// (kind `RigidObject (k grasps)`).
    fn to_bytes(&self) -> Vec<u8> {
        if self.grasp_count() == 2 {
            super::encode(Self::KIND, &self.to_state())
        } else {
            super::encode(StateKind::MultiGraspObject, &multi_object_state(self))
        }
    }

    /// Either kind of [`Self::to_bytes`].
    fn from_bytes(bytes: &[u8]) -> Result<Self, StateError> {
        if super::peek_kind(bytes)? == Ok(StateKind::MultiGraspObject) {
            multi_object_from_state(StateKind::MultiGraspObject, super::decode(StateKind::MultiGraspObject, bytes)?)
        } else {
            Self::from_state(super::decode(Self::KIND, bytes)?)
        }
    }
}

/// The state of a [`RigidObject`] of any number of grasps (saved so when it has more than two).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MultiGraspObjectState {
    /// Mass (kg).
    pub mass: f64,
    /// Rotational inertia about the centre of mass, object frame.
    pub inertia: Matrix3<f64>,
    /// The grasp frames' poses in the object frame.
    pub grasps: Vec<SE3>,
    /// How each grasp holds the object (one per grasp).
    pub contacts: Vec<GraspContact>,
}

fn multi_object_state(o: &RigidObject) -> MultiGraspObjectState {
    MultiGraspObjectState { mass: o.mass(), inertia: *o.inertia(), grasps: o.grasps().to_vec(), contacts: o.contacts().to_vec() }
}

fn multi_object_from_state(kind: StateKind, s: MultiGraspObjectState) -> Result<RigidObject, StateError> {
    let cc = |source| StateError::ClosedChain { kind, source };
    for (i, g) in s.grasps.iter().enumerate() {
        SE3::from_homogeneous(&g.to_homogeneous()).map_err(|source| cc(crate::error::ClosedChainError::GraspPose { index: i + 1, source }))?;
    }
    RigidObject::new(s.mass, s.inertia, s.grasps).and_then(|o| o.with_contacts(&s.contacts)).map_err(cc)
}

/// The state of a [`DualArmModel`] of any number of arms (saved so when it has more than two).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MultiArmModelState {
    /// Every arm, in order.
    pub arms: Vec<ModelState>,
    /// The held object.
    pub object: MultiGraspObjectState,
    /// The load shares.
    pub c: Vec<f64>,
}

/// The state of a [`DualArmModel`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DualArmModelState {
    /// Both arms.
    pub arms: [ModelState; 2],
    /// The held object.
    pub object: RigidObjectState,
    /// The load distribution `c₁`.
    pub c1: f64,
}

pub(crate) fn dual_arm_state(m: &DualArmModel) -> DualArmModelState {
    DualArmModelState { arms: [m.arm(0).to_state(), m.arm(1).to_state()], object: object_state(m.object()), c1: m.c1() }
}

pub(crate) fn dual_arm_from_state(kind: StateKind, s: DualArmModelState) -> Result<DualArmModel, StateError> {
    let [a, b] = s.arms;
    let arm = |m| Model::from_state(m).map_err(|e| match e {
        StateError::Model { source, .. } => StateError::Model { kind, source },
        other => other,
    });
    let (a, b) = (arm(a)?, arm(b)?);
    let object = object_from_state(kind, s.object)?;
    DualArmModel::new(a, b, object, s.c1).map_err(|source| StateError::ClosedChain { kind, source })
}

impl Saved for DualArmModel {
    const KIND: StateKind = StateKind::DualArmModel;
    type State = DualArmModelState;

    fn to_state(&self) -> DualArmModelState {
        dual_arm_state(self)
    }

    /// Each arm as [`Model`]'s state, the object as [`RigidObject`]'s, then
    /// [`DualArmModel::new`].
    fn from_state(s: DualArmModelState) -> Result<Self, StateError> {
        dual_arm_from_state(Self::KIND, s)
    }

    /// Two arms: [`DualArmModelState`] (kind `DualArmModel`, as before k arms); more:
    /// [`MultiArmModelState`] (kind `DualArmModel (k arms)`).
    fn to_bytes(&self) -> Vec<u8> {
        if self.arm_count() == 2 {
            super::encode(Self::KIND, &self.to_state())
        } else {
            super::encode(StateKind::MultiArmModel, &multi_arm_state(self))
        }
    }

    /// Either kind of [`Self::to_bytes`]: the arms and the object as for two, then
    /// [`DualArmModel::from_arms`].
    fn from_bytes(bytes: &[u8]) -> Result<Self, StateError> {
        let kind = StateKind::MultiArmModel;
        if super::peek_kind(bytes)? != Ok(kind) {
            return Self::from_state(super::decode(Self::KIND, bytes)?);
        }
        multi_arm_from_state(kind, super::decode(kind, bytes)?)
    }
}

fn multi_arm_state(m: &DualArmModel) -> MultiArmModelState {
    MultiArmModelState { arms: m.arms().iter().map(Model::to_state).collect(), object: multi_object_state(m.object()), c: m.c().to_vec() }
}

fn multi_arm_from_state(kind: StateKind, s: MultiArmModelState) -> Result<DualArmModel, StateError> {
    let arms = s
        .arms
        .into_iter()
        .map(|m| {
            Model::from_state(m).map_err(|e| match e {
                StateError::Model { source, .. } => StateError::Model { kind, source },
                other => other,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let object = multi_object_from_state(kind, s.object)?;
    DualArmModel::from_arms(arms, object, s.c).map_err(|source| StateError::ClosedChain { kind, source })
}

/// The plant of a saved closed-chain simulation: two arms as [`DualArmModelState`], more as
/// [`MultiArmModelState`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ChainPlantState {
    /// Two arms.
    Two(DualArmModelState),
    /// k > 2 arms.
    Many(MultiArmModelState),
}

/// The state of a plant of any arm count ([`ChainPlantState`]).
pub(crate) fn chain_plant_state(m: &DualArmModel) -> ChainPlantState {
    if m.arm_count() == 2 {
        ChainPlantState::Two(dual_arm_state(m))
    } else {
        ChainPlantState::Many(multi_arm_state(m))
    }
}

/// The plant of a [`ChainPlantState`], through the checks of its kind's constructor.
pub(crate) fn chain_plant_from_state(kind: StateKind, s: ChainPlantState) -> Result<DualArmModel, StateError> {
    match s {
        ChainPlantState::Two(s) => dual_arm_from_state(kind, s),
        ChainPlantState::Many(s) => multi_arm_from_state(kind, s),
    }
}
