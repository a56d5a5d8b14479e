//! Forward kinematics: body poses, joint axes in the world, tool and link frames, velocities.

use super::check_len;
use crate::data::Data;
use crate::model::{BodyRef, JointKind, Model};
use crate::spatial::{cross_motion, mul3_shaped, mul3v, vec6, Vec6, SE3};
use nalgebra::{Matrix3, Vector3};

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
    let joints = model.joints().iter().zip(model.placement_shapes());
    for ((((joint, &shape), &qi), omi_out), s_out) in joints.zip(q).zip(data.omi.iter_mut()).zip(data.s.iter_mut()) {
        // parent ∘ placement (the same numbers as `parent * joint.placement`).
        let pp = SE3::new(
            mul3_shaped(&parent.rotation, &joint.placement.rotation, shape),
            mul3v(&parent.rotation, &joint.placement.translation) + parent.translation,
        );
        let (omi, z) = match joint.kind {
            // A revolute joint about the joint frame's z axis (most URDFs): rotate the first
            // two columns in place instead of composing with the full Rodrigues matrix; the
            // world axis is the unchanged third column.
            JointKind::Revolute if joint.axis == nalgebra::Vector3::z() => {
                let (s, c) = crate::trig::sin_cos(qi);
                let r = pp.rotation.as_slice();
                let z = Vector3::new(r[6], r[7], r[8]);
                let rot = Matrix3::new(
                    r[0] * c + r[3] * s,
                    r[3] * c - r[0] * s,
                    r[6],
                    r[1] * c + r[4] * s,
                    r[4] * c - r[1] * s,
                    r[7],
                    r[2] * c + r[5] * s,
                    r[5] * c - r[2] * s,
                    r[8],
                );
                (SE3::new(rot, pp.translation), z)
            }
            // No translation in a revolute joint's motion: the translation is the parent's.
            JointKind::Revolute => {
                let omi = SE3::new(pp.rotation * joint.motion(qi).rotation, pp.translation);
                let z = omi.rotation * joint.axis;
                (omi, z)
            }
            JointKind::Prismatic => {
                let omi = pp * joint.motion(qi);
                let z = omi.rotation * joint.axis;
                (omi, z)
            }
        };
        *s_out = match joint.kind {
            JointKind::Revolute => vec6(&omi.translation.cross(&z), &z),
            JointKind::Prismatic => vec6(&z, &Vector3::zeros()),
        };
        *omi_out = omi;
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
    let outs = data.com.iter_mut().zip(data.inertia.iter_mut());
    for ((inertia, omi), (com, out)) in model.inertias().iter().zip(&data.omi).zip(outs) {
        (*com, *out) = inertia.spatial_moved(omi);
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
