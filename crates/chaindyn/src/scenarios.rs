//! Ready-made systems used by the examples, benchmarks and the default simulation.

use crate::closed_chain::{project_configuration, DualArmData, DualArmModel, RigidObject};
use crate::control::{DecoupledController, MotionReduction, PoseReference, WrenchReference};
use crate::closed_chain::ClosedChainError;
use crate::model::ModelError;
use crate::model::{ArmOptions, Model};
use crate::spatial::{axis_angle, SE3};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::FRAC_PI_2;

/// Why a scenario could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// An arm could not be built.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The closed chain could not be built.
    #[error(transparent)]
    ClosedChain(#[from] ClosedChainError),
}

/// A Panda with its fingers locked at 2 cm and a tool frame 10 cm beyond the hand.
pub fn panda(urdf: &str, base: SE3) -> Result<Model, ModelError> {
    let opts = ArmOptions::new("panda_hand")
        .lock("panda_finger_joint1", 0.02)
        .lock("panda_finger_joint2", 0.02)
        .base_pose(base)
        .tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0; 3]));
    Model::from_urdf_str(urdf, &opts)
}

/// Two Pandas 1.5 m apart, facing each other along the world y axis, holding a 2 kg box of
/// 0.2 × 0.3 × 0.15 m level between their horizontal hands (tool z into the box, tool x up), its
/// centre 0.7 m above the floor midway between the bases. Returns the system and a closed
/// configuration (both arms at the same joint angles). `urdf` is the Panda description
/// (`models/panda.urdf`).
pub fn two_pandas_box(urdf: &str, c1: f64) -> Result<(DualArmModel, Vec<f64>), ScenarioError> {
    let arm1 = panda(urdf, SE3::from_xyz_rpy([0.0, -0.75, 0.0], [0.0, 0.0, FRAC_PI_2]))?;
    let arm2 = panda(urdf, SE3::from_xyz_rpy([0.0, 0.75, 0.0], [0.0, 0.0, -FRAC_PI_2]))?;
    let cols = |x: [f64; 3], y: [f64; 3], z: [f64; 3]| Matrix3::from_columns(&[x.into(), y.into(), z.into()]);
    let g1 = SE3::new(cols([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), Vector3::new(0.0, -0.15, 0.0));
    let g2 = SE3::new(cols([0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]), Vector3::new(0.0, 0.15, 0.0));
    let object = RigidObject::solid_box(2.0, [0.2, 0.3, 0.15], [g1, g2])?;
    let model = DualArmModel::new(arm1, arm2, object, c1)?;
    // The symmetric grasp (found by inverse kinematics), closed to machine precision.
    let mut q = [0.000403, -0.245792, -0.000250, -2.149647, 0.000492, 3.474652, 0.784872].repeat(2);
    project_configuration(&model, &mut DualArmData::new(&model), &mut q, 1e-13, 50)?;
    Ok((model, q))
}

/// The default task: lift the box of [`two_pandas_box`] by 0.2 m while turning it 30° about the
/// vertical in 2 s (minimum jerk), then hold, squeezing it with 20 N throughout.
pub fn lift_controller(model: &DualArmModel, q: &[f64]) -> Result<DecoupledController, ClosedChainError> {
    let mut ctrl = DecoupledController::new(model.clone(), MotionReduction::Object, q)?;
    let start = ctrl.data().object_pose;
    let to = SE3::new(axis_angle(&Vector3::z(), 30f64.to_radians()) * start.rotation, start.translation + Vector3::new(0.0, 0.0, 0.2));
    ctrl.pose = PoseReference::MinimumJerk { from: start, to, start: 0.0, duration: 2.0 };
    let g = model.object().grasps();
    ctrl.eps_ref = WrenchReference::Constant(WrenchReference::squeeze(&g[0].translation, &g[1].translation, 20.0));
    Ok(ctrl)
}
