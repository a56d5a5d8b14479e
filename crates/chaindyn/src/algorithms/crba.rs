//! Composite-rigid-body algorithm: the joint-space mass matrix.

use super::kinematics::{body_inertias, forward_kinematics};
use crate::data::Data;
use crate::model::Model;
use nalgebra::DMatrix;

/// Mass matrix `D(q)`, full and symmetric. Writes and returns `data.mass`. Allocates nothing.
///
/// Serial chain, world coordinates: composite inertias `Iᶜⱼ = Σ_{k ≥ j} I_k`, then
/// `D_ij = D_ji = Sᵢᵀ (Iᶜⱼ Sⱼ)` for `i ≤ j`.
#[track_caller]
pub fn crba<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d DMatrix<f64> {
    forward_kinematics(model, data, q);
    body_inertias(model, data);
    crba_from_kinematics(model, data);
    &data.mass
}

/// [`crba`] when kinematics and body inertias are already current.
pub(crate) fn crba_from_kinematics(model: &Model, data: &mut Data) {
    let n = model.dof();
    let mut composite = crate::spatial::SpatialInertia::zero();
    // D is n × n column-major: entry (i, j) at j n + i.
    let mass = data.mass.as_mut_slice();
    for j in (0..n).rev() {
        composite.add_assign(&data.inertia[j]);
        data.composite[j] = composite;
        let f = composite.mul_motion(&data.s[j]);
        for (i, s) in data.s[..=j].iter().enumerate() {
            let dij = s.dot(&f);
            mass[j * n + i] = dij;
            mass[i * n + j] = dij;
        }
    }
}
