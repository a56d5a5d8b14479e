//! The argument helpers of the contact classes (`model`, `hybrid`, `sim`): 6×6 and 3×3
//! matrices, bases as core subspaces, zero-padded vectors, and the change of basis built
//! under the panic guard.

use crate::convert::{columns, matrix, vector};
use crate::errors::guard;
use chaindyn::contact as ct;
use chaindyn::Vec6;
use nalgebra::{DMatrix, Matrix3, Matrix6};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

pub(super) fn mat6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix6<f64>> {
    let m = matrix(obj, name, 6, 6)?;
    Ok(Matrix6::from_column_slice(m.as_slice()))
}

pub(super) fn mat3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3<f64>> {
    let m = matrix(obj, name, 3, 3)?;
    Ok(Matrix3::from_column_slice(m.as_slice()))
}

/// A `(6, k)` basis as a core `Subspace`.
pub(super) fn basis(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<ct::Subspace> {
    let m: DMatrix<f64> = columns(obj, name, 6, 6)?;
    Ok(ct::Subspace::from_column_major(m.as_slice()))
}

/// `S_c` and an optional `T2` with the column counts checked (`T2` has 6 − k columns).
pub(super) fn sc_t2(sc: &Bound<'_, PyAny>, t2: Option<&Bound<'_, PyAny>>) -> PyResult<(ct::Subspace, Option<ct::Subspace>)> {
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
pub(super) fn head(v: &Vec6, n: usize) -> &[f64] {
    &v.as_slice()[..n]
}

/// A length-`n` vector zero-padded to 6.
pub(super) fn padded(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec6> {
    let v = vector(obj, name, n)?;
    let mut out = Vec6::zeros();
    out.as_mut_slice()[..n].copy_from_slice(&v);
    Ok(out)
}

pub(super) fn change_of_basis(py: Python<'_>, phi_r: &Matrix6<f64>, sc: &ct::Subspace, t2: Option<&ct::Subspace>) -> PyResult<ct::ChangeOfBasis> {
    guard(py, || ct::ChangeOfBasis::from(phi_r, sc, t2))
}
