//! Forward kinematics: body poses, joint axes in the world, tool and link frames, velocities.

use super::check_len;
use crate::data::Data;
use crate::model::{BodyRef, JointKind, Model};
use crate::spatial::{cross_motion, vec6, Vec6, SE3};

/// Poses of every body and the tool, and each joint's motion subspace in world coordinates:
///
/// `oMᵢ = oMᵢ₋₁ · Xᵢ · X_J(qᵢ)` (oM₋₁ = base pose); revolute `Sᵢ = [pᵢ × zᵢ; zᵢ]`,
/// prismatic `Sᵢ = [zᵢ; 0]` with `zᵢ = Rᵢ aᵢ` the world axis through the joint origin `pᵢ`.
///
/// Writes `data.omi`, `data.s`, `data.tool_pose`. Allocates nothing.
#[track_caller]
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    let n = model.dof();
    check_len("q", n, q.len());
    let mut parent = *model.base_pose();
    for (i, joint) in model.joints().iter().enumerate() {
        let pp = parent * joint.placement;
        let omi = match joint.kind {
            // A revolute joint about the joint frame's z axis (most URDFs): rotate the first
            // two columns in place instead of composing with the full Rodrigues matrix.
            JointKind::Revolute if joint.axis == nalgebra::Vector3::z() => {
                let (s, c) = q[i].sin_cos();
                let (c0, c1) = (pp.rotation.column(0).into_owned(), pp.rotation.column(1).into_owned());
                let mut r = pp.rotation;
                r.set_column(0, &(c0 * c + c1 * s));
                r.set_column(1, &(c1 * c - c0 * s));
                SE3::new(r, pp.translation)
            }
            // No translation in a revolute joint's motion: the translation is the parent's.
            JointKind::Revolute => SE3::new(pp.rotation * joint.motion(q[i]).rotation, pp.translation),
            JointKind::Prismatic => pp * joint.motion(q[i]),
        };
        let z = omi.rotation * joint.axis;
        data.s[i] = match joint.kind {
            JointKind::Revolute => vec6(&omi.translation.cross(&z), &z),
            JointKind::Prismatic => vec6(&z, &nalgebra::Vector3::zeros()),
        };
        data.omi[i] = omi;
        parent = omi;
    }
    data.tool_pose = data.omi[n - 1] * *model.tool_placement();
}

/// World poses of every frame the arm carries (all its URDF links), after
/// [`forward_kinematics`]. Writes `data.frame_poses`.
pub fn frame_placements(model: &Model, data: &mut Data) {
    for (k, frame) in model.frames().iter().enumerate() {
        let body = match frame.body {
            BodyRef::Base => *model.base_pose(),
            BodyRef::Body(i) => data.omi[i],
        };
        data.frame_poses[k] = body * frame.placement;
    }
}

/// World centre of mass and spatial inertia (at the world origin) of every body, after
/// [`forward_kinematics`]. Writes `data.com`, `data.inertia`.
pub(crate) fn body_inertias(model: &Model, data: &mut Data) {
    for (i, inertia) in model.inertias().iter().enumerate() {
        (data.com[i], data.inertia[i]) = inertia.spatial_moved(&data.omi[i]);
    }
}

/// Body velocities `vᵢ = vᵢ₋₁ + Sᵢ q̇ᵢ` and accelerations
/// `aᵢ = aᵢ₋₁ + Sᵢ q̈ᵢ + (vᵢ ×ₘ Sᵢ) q̇ᵢ` from `a₋₁ = a_base` (world Plücker coordinates), after
/// [`forward_kinematics`]. `qdd = None` means q̈ = 0. Writes `data.v`, `data.a`.
#[track_caller]
pub(crate) fn velocities_accelerations(model: &Model, data: &mut Data, qd: &[f64], qdd: Option<&[f64]>, a_base: Vec6) {
    let n = model.dof();
    check_len("qd", n, qd.len());
    if let Some(qdd) = qdd {
        check_len("qdd", n, qdd.len());
    }
    let mut v = Vec6::zeros();
    let mut a = a_base;
    for i in 0..n {
        let s = data.s[i];
        v += s * qd[i];
        a += cross_motion(&v, &s) * qd[i];
        if let Some(qdd) = qdd {
            a += s * qdd[i];
        }
        data.v[i] = v;
        data.a[i] = a;
    }
}
