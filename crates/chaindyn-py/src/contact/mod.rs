//! Featherstone's contact model and hybrid motion/force control (the core `contact` module,
//! docs/theory.md §6): the building blocks (`ChangeOfBasis`, `reciprocal_complement`,
//! `contact_dynamics`, `contact_force`, `hybrid_force`), contact types (`Contact`),
//! environments (`Environment`), the compliant-wrist robot body (`CompliantWrist`), the
//! hybrid controller (`HybridController`, `Circle`) and the simulation of a rigid arm in
//! contact (`ContactSimulation`, `ContactRecord`).
//!
//! All 6-vectors are spatial, world-aligned at the contact point P, `[linear; angular]`. A
//! basis is a `(6, k)` array of columns. Without `T2`, the fixed rule of the core's
//! `reciprocal_complement` picks the basis of `(Sᶜ)^⊥`, everywhere.
//!
//! The modules follow the core's layout:
//! - [`model`]: the contact model's building blocks (the core's `contact`: change of basis,
//!   eq. (12), eq. (13)'s force, contact types, environments);
//! - [`hybrid`]: the compliant wrist and the hybrid controller with its trajectories (the
//!   core's `control::hybrid` and `control::wrist`);
//! - [`sim`]: the contact simulation and its record (the core's `sim::contact`);
//!
//! all three on [`args`], the argument helpers they share. This file only declares them and
//! registers their classes.

mod args;
mod hybrid;
mod model;
mod sim;

pub(crate) use hybrid::Traj;
pub(crate) use sim::ContactSimulation;

use pyo3::prelude::*;

/// Register the contact classes and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    register!(m, classes: [
        model::PyChangeOfBasis,
        model::ContactSolution,
        model::PyContact,
        model::PyEnvironment,
        hybrid::PyCompliantWrist,
        hybrid::PyCircle,
        hybrid::PyHybridController,
        sim::ContactSimulation,
        sim::ContactRecord,
    ], functions: [model::reciprocal_complement, model::contact_dynamics, model::contact_force, model::hybrid_force]);
    Ok(())
}
