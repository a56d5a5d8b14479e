//! Recursive Newton–Euler inverse dynamics, in world coordinates.

use super::kinematics::{body_inertias, forward_kinematics, velocities_accelerations};
use crate::data::Data;
use crate::model::Model;
use crate::spatial::{cross_force, vec6, Vec6};
use nalgebra::{DVector, Vector3};

/// Which output vector of [`Data`] a pass writes.
#[derive(Clone, Copy)]
enum Out {
    Tau,
    Nle,
    Gravity,
}

/// The two passes, after kinematics and body inertias:
///
/// forward: `vᵢ, aᵢ` from `a₋₁ = [−g; 0]` (gravity as a base acceleration),
/// `fᵢ = Iᵢ aᵢ + vᵢ ×_f Iᵢ vᵢ`; backward: `τᵢ = Sᵢᵀ fᵢ`, `fᵢ₋₁ += fᵢ`.
fn passes(model: &Model, data: &mut Data, qd: Option<&[f64]>, qdd: Option<&[f64]>, gravity: bool, out: Out) {
    let n = model.dof();
    let g = if gravity { *model.gravity() } else { Vector3::zeros() };
    let a_base = vec6(&-g, &Vector3::zeros());
    match qd {
        Some(qd) => velocities_accelerations(model, data, qd, qdd, a_base),
        None => {
            for i in 0..n {
                data.v[i] = Vec6::zeros();
                data.a[i] = a_base;
            }
            if let Some(qdd) = qdd {
                super::check_len("qdd", n, qdd.len());
                let mut a = a_base;
                for i in 0..n {
                    a += data.s[i] * qdd[i];
                    data.a[i] = a;
                }
            }
        }
    }
    for i in 0..n {
        let inertia = &data.inertia[i];
        let v = data.v[i];
        data.f[i] = inertia.mul_motion(&data.a[i]) + cross_force(&v, &inertia.mul_motion(&v));
    }
    let tau: &mut DVector<f64> = match out {
        Out::Tau => &mut data.tau,
        Out::Nle => &mut data.nle,
        Out::Gravity => &mut data.g,
    };
    for i in (0..n).rev() {
        tau[i] = data.s[i].dot(&data.f[i]);
        if i > 0 {
            let fi = data.f[i];
            data.f[i - 1] += fi;
        }
    }
}

/// Inverse dynamics `τ = D(q) q̈ + C(q, q̇)` (gravity included). Writes and returns `data.tau`;
/// also leaves kinematics, velocities and accelerations in `data`. Allocates nothing.
#[track_caller]
pub fn rnea<'d>(model: &Model, data: &'d mut Data, q: &[f64], qd: &[f64], qdd: &[f64]) -> &'d DVector<f64> {
    forward_kinematics(model, data, q);
    body_inertias(model, data);
    passes(model, data, Some(qd), Some(qdd), true, Out::Tau);
    &data.tau
}

/// Nonlinear effects `C(q, q̇) = RNEA(q, q̇, 0)`: Coriolis, centrifugal and gravity torques.
/// Writes and returns `data.nle`. Allocates nothing.
#[track_caller]
pub fn nonlinear_effects<'d>(model: &Model, data: &'d mut Data, q: &[f64], qd: &[f64]) -> &'d DVector<f64> {
    forward_kinematics(model, data, q);
    body_inertias(model, data);
    passes(model, data, Some(qd), None, true, Out::Nle);
    &data.nle
}

/// Gravity torques `RNEA(q, 0, 0)`. Writes and returns `data.g`. Allocates nothing.
#[track_caller]
pub fn gravity_torques<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d DVector<f64> {
    forward_kinematics(model, data, q);
    body_inertias(model, data);
    passes(model, data, None, None, true, Out::Gravity);
    &data.g
}

/// `C(q, q̇)` into `data.nle` when kinematics and body inertias are already current.
pub(crate) fn nonlinear_effects_from_kinematics(model: &Model, data: &mut Data, qd: &[f64]) {
    passes(model, data, Some(qd), None, true, Out::Nle);
}

/// `τ = RNEA(q, q̇, q̈)` into `data.tau` when kinematics and body inertias are already current
/// (the passes of [`rnea`]; `data.f` is left holding each body's subtree force).
pub(crate) fn rnea_from_kinematics(model: &Model, data: &mut Data, qd: &[f64], qdd: &[f64]) {
    passes(model, data, Some(qd), Some(qdd), true, Out::Tau);
}
