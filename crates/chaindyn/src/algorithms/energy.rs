//! Kinetic and potential energy.

use super::kinematics::{body_inertias, forward_kinematics, velocities_accelerations};
use crate::data::Data;
use crate::model::Model;
use crate::spatial::Vec6;

/// Kinetic energy `Σ ½ vᵢᵀ Iᵢ vᵢ` from the bodies' spatial velocities (equals `½ q̇ᵀ D q̇`).
/// Allocates nothing.
#[track_caller]
pub fn kinetic_energy(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> f64 {
    forward_kinematics(model, data, q);
    body_inertias(model, data);
    velocities_accelerations(model, data, qd, None, Vec6::zeros());
    kinetic_energy_from_kinematics(model, data)
}

/// [`kinetic_energy`] from the body velocities and inertias already in `data` (after any pass
/// that computed them at the state, e.g. [`crate::algorithms::compute_all_terms`]).
pub(crate) fn kinetic_energy_from_kinematics(model: &Model, data: &Data) -> f64 {
    (0..model.dof()).map(|i| 0.5 * data.v[i].dot(&data.inertia[i].mul_motion(&data.v[i]))).sum()
}

/// Potential energy `−Σ mᵢ gᵀ cᵢ` (zero at the world origin). Allocates nothing.
#[track_caller]
pub fn potential_energy(model: &Model, data: &mut Data, q: &[f64]) -> f64 {
    forward_kinematics(model, data, q);
    body_inertias(model, data);
    potential_energy_from_kinematics(model, data)
}

/// [`potential_energy`] from the body centres of mass already in `data`.
pub(crate) fn potential_energy_from_kinematics(model: &Model, data: &Data) -> f64 {
    let g = model.gravity();
    -(0..model.dof()).map(|i| model.inertias()[i].mass * g.dot(&data.com[i])).sum::<f64>()
}
