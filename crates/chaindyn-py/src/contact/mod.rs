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
//! - [`sim`]: the contact simulation and its record (the core's `sim::contact`).

mod hybrid;
mod model;
mod sim;

pub(crate) use hybrid::Traj;
pub(crate) use sim::ContactSimulation;

use crate::convert::{columns, matrix, vector};
use crate::errors::guard;
use chaindyn::contact as ct;
use chaindyn::Vec6;
use nalgebra::{DMatrix, Matrix3, Matrix6};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

// --- argument helpers -------------------------------------------------------------------

fn mat6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix6<f64>> {
    let m = matrix(obj, name, 6, 6)?;
    Ok(Matrix6::from_column_slice(m.as_slice()))
}

fn mat3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3<f64>> {
    let m = matrix(obj, name, 3, 3)?;
    Ok(Matrix3::from_column_slice(m.as_slice()))
}

/// A `(6, k)` basis as a core `Subspace`.
fn basis(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<ct::Subspace> {
    let m: DMatrix<f64> = columns(obj, name, 6, 6)?;
    Ok(ct::Subspace::from_column_major(m.as_slice()))
}

/// `S_c` and an optional `T2` with the column counts checked (`T2` has 6 − k columns).
fn sc_t2(sc: &Bound<'_, PyAny>, t2: Option<&Bound<'_, PyAny>>) -> PyResult<(ct::Subspace, Option<ct::Subspace>)> {
    let sc = basis(sc, "S_c")?;
    let t2 = match t2 {
        Some(t) if !t.is_none() => {
            let t = basis(t, "T2")?;
            if t.cols() != 6 - sc.cols() {
                return Err(PyValueError::new_err(format!("T2: expected shape (6, {}) (6 − columns of S_c), got (6, {})", 6 - sc.cols(), t.cols())));
            }
            Some(t)
        }
        _ => None,
    };
    Ok((sc, t2))
}

/// The first `n` entries of a 6-vector.
fn head(v: &Vec6, n: usize) -> &[f64] {
    &v.as_slice()[..n]
}

/// A length-`n` vector zero-padded to 6.
fn padded(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec6> {
    let v = vector(obj, name, n)?;
    let mut out = Vec6::zeros();
    out.as_mut_slice()[..n].copy_from_slice(&v);
    Ok(out)
}

fn change_of_basis(py: Python<'_>, phi_r: &Matrix6<f64>, sc: &ct::Subspace, t2: Option<&ct::Subspace>) -> PyResult<ct::ChangeOfBasis> {
    guard(py, || ct::ChangeOfBasis::from(phi_r, sc, t2))
}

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
