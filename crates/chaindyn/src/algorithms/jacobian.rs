//! Tool-frame Jacobian and acceleration bias.

use super::kinematics::{forward_kinematics, velocities_accelerations};
use crate::data::Data;
use crate::model::Model;
use crate::spatial::{ang, lin, vec6, Vec6};
use nalgebra::DMatrix;

/// Tool Jacobian, world-aligned at the tool origin p (Pinocchio's `LOCAL_WORLD_ALIGNED`):
/// `J q̇ = [ṗ; ω]`, column `i` = `[Sᵢ,lin + Sᵢ,ang × p; Sᵢ,ang]`. It is also the spatial
/// Jacobian at p of docs/theory.md §6 (velocities coincide; accelerations do not, see
/// [`jdot_qdot_spatial`]). Writes and returns `data.jacobian` (6 × n). Allocates nothing.
#[track_caller]
pub fn tool_jacobian<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d DMatrix<f64> {
    forward_kinematics(model, data, q);
    jacobian_from_kinematics(model, data);
    &data.jacobian
}

pub(crate) fn jacobian_from_kinematics(model: &Model, data: &mut Data) {
    let p = data.tool_pose.translation;
    for i in 0..model.dof() {
        let s = &data.s[i];
        let w = ang(s);
        let col = vec6(&(lin(s) + w.cross(&p)), &w);
        data.jacobian.fixed_view_mut::<6, 1>(0, i).copy_from(&col);
    }
}

/// Tool velocity `[ṗ; ω]` and spatial acceleration at the world origin for q̈ = 0, after
/// [`forward_kinematics`].
fn tool_motion(model: &Model, data: &mut Data, qd: &[f64]) -> (Vec6, Vec6) {
    velocities_accelerations(model, data, qd, None, Vec6::zeros());
    let n = model.dof();
    (data.v[n - 1], data.a[n - 1])
}

/// Classical acceleration bias of the tool origin p: `[p̈; ω̇] = J q̈ + J̇q̇` (docs/theory.md §1).
///
/// From the tip body's spatial velocity `[v_O; ω]` and acceleration `[a_O; α]` at the world
/// origin with q̈ = 0: `ṗ = v_O + ω × p`, `p̈ = a_O + α × p + ω × ṗ`. Allocates nothing.
#[track_caller]
pub fn jdot_qdot(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Vec6 {
    forward_kinematics(model, data, q);
    classical_bias_from_kinematics(model, data, qd)
}

pub(crate) fn classical_bias_from_kinematics(model: &Model, data: &mut Data, qd: &[f64]) -> Vec6 {
    let (v, a) = tool_motion(model, data, qd);
    classical_bias_from_motion(data, &v, &a)
}

/// The tip body's velocity and its acceleration for q̈ = 0 *without gravity*, read from the
/// buffers of a gravity-including q̈ = 0 pass (the nonlinear effects): in world coordinates
/// the base acceleration `[−g; 0]` is added once and carried unchanged to every body, so
/// `a_i(no gravity) = a_i(gravity) − [−g; 0]`. Saves a second velocity/acceleration pass.
pub(crate) fn tool_motion_after_nle(model: &Model, data: &Data) -> (Vec6, Vec6) {
    let n = model.dof();
    let a_base = vec6(&-*model.gravity(), &nalgebra::Vector3::zeros());
    (data.v[n - 1], data.a[n - 1] - a_base)
}

/// [`classical_bias_from_kinematics`] from the tip body's velocity `v` and q̈ = 0
/// acceleration `a` (no gravity), both at the world origin.
pub(crate) fn classical_bias_from_motion(data: &Data, v: &Vec6, a: &Vec6) -> Vec6 {
    let p = data.tool_pose.translation;
    let (w, alpha) = (ang(v), ang(a));
    let pdot = lin(v) + w.cross(&p);
    vec6(&(lin(a) + alpha.cross(&p) + w.cross(&pdot)), &alpha)
}

/// Spatial acceleration bias at the tool origin p, world-aligned (docs/theory.md §6):
/// `[p̈ − ω × ṗ; ω̇]` for q̈ = 0, i.e. `[a_O + α × p; α]`. Allocates nothing.
#[track_caller]
pub fn jdot_qdot_spatial(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Vec6 {
    forward_kinematics(model, data, q);
    spatial_bias_from_kinematics(model, data, qd)
}

pub(crate) fn spatial_bias_from_kinematics(model: &Model, data: &mut Data, qd: &[f64]) -> Vec6 {
    let (_, a) = tool_motion(model, data, qd);
    spatial_bias_from_motion(data, &a)
}

/// [`spatial_bias_from_kinematics`] from the tip body's q̈ = 0 acceleration `a` (no gravity)
/// at the world origin.
pub(crate) fn spatial_bias_from_motion(data: &Data, a: &Vec6) -> Vec6 {
    let p = data.tool_pose.translation;
    let alpha = ang(a);
    vec6(&(lin(a) + alpha.cross(&p)), &alpha)
}
