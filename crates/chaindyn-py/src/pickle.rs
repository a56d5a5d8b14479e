//! Pickling. A picklable class's `__reduce__` returns `(Class._from_state, (state,))`: `state`
//! is a dict of plain Python objects (str, int, float, None, lists, dicts) and numpy arrays,
//! exact in every float (pickle writes a float's 8 bytes, never decimal text), with the
//! [`FORMAT`] number and the class name; `_from_state` rebuilds the object through the checks of
//! its constructor, so that a corrupted or foreign state raises ValueError (or the chaindyn
//! error the constructor raises), never a panic.
//!
//! Each class has one function building its state and one rebuilding it, next to the class,
//! with the list of its fields in one place (`*_state` / `*_from_state`). An arm keeps the URDF
//! text and the options it was cut with ([`ArmSource`]): it is rebuilt from them, the same
//! computation, so the same numbers bit for bit; the closed-chain objects carry the sources of
//! their two arms ([`ArmSources`]).

use chaindyn::ArmOptions;
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::fmt::Display;
use std::sync::Arc;

/// The state format this version writes and reads.
pub(crate) const FORMAT: i64 = 1;

/// What an arm was cut from: the URDF text and the options.
#[derive(Clone, Debug)]
pub(crate) struct ArmSource {
    pub(crate) xml: Arc<str>,
    pub(crate) opts: ArmOptions,
}

/// The sources of a closed chain's two arms.
pub(crate) type ArmSources = Arc<[ArmSource; 2]>;

/// A `ValueError` for a state of `class` that cannot be used.
pub(crate) fn state_error(class: &str, msg: impl Display) -> PyErr {
    PyValueError::new_err(format!("{class}: cannot unpickle: {msg}"))
}

/// A new state of `class`: `{"format": FORMAT, "class": class}`.
pub(crate) fn new_state<'py>(py: Python<'py>, class: &str) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("format", FORMAT)?;
    d.set_item("class", class)?;
    Ok(d)
}

/// `state` as a state of `class`: a dict of this format for this class.
pub(crate) fn open_state<'py>(state: &Bound<'py, PyAny>, class: &str) -> PyResult<Bound<'py, PyDict>> {
    let d = state.cast::<PyDict>().map_err(|_| {
        let kind = state.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        state_error(class, format!("expected a state dict, got {kind}"))
    })?;
    let format: i64 = get(d, class, "format")?;
    if format != FORMAT {
        return Err(state_error(
            class,
            format!("state format {format}, this chaindyn ({}) reads format {FORMAT} (pickled by another version?)", env!("CARGO_PKG_VERSION")),
        ));
    }
    let c: String = get(d, class, "class")?;
    if c != class {
        return Err(state_error(class, format!("the state is a {c}'s")));
    }
    Ok(d.clone())
}

/// The entry `key` of a state of `class`.
pub(crate) fn item<'py>(d: &Bound<'py, PyDict>, class: &str, key: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(key)?.ok_or_else(|| state_error(class, format!("the state has no '{key}'")))
}

/// The entry `key` of a state of `class` as a `T`.
pub(crate) fn get<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, class: &str, key: &str) -> PyResult<T> {
    item(d, class, key)?.extract::<T>().map_err(|_| state_error(class, format!("'{key}' has the wrong type")))
}

/// The entry `key` of a state of `class` as an optional `T` (None allowed).
pub(crate) fn get_opt<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, class: &str, key: &str) -> PyResult<Option<T>> {
    let x = item(d, class, key)?;
    if x.is_none() {
        return Ok(None);
    }
    x.extract::<T>().map(Some).map_err(|_| state_error(class, format!("'{key}' has the wrong type")))
}

/// The entry `key`, a numpy array of element type `T` with `len` elements in all (any shape),
/// its elements in C order. Values are not checked (a record may hold anything).
pub(crate) fn array_values<'py, T: numpy::Element + Copy>(d: &Bound<'py, PyDict>, class: &str, key: &str, len: usize) -> PyResult<Vec<T>> {
    let x = item(d, class, key)?;
    let a = x
        .cast::<PyArrayDyn<T>>()
        .map_err(|_| state_error(class, format!("'{key}': expected a numpy array of {}", std::any::type_name::<T>())))?;
    if a.len() != len {
        return Err(state_error(class, format!("'{key}': expected {len} values, got {} (shape {:?})", a.len(), a.shape())));
    }
    Ok(a.to_owned_array().iter().copied().collect())
}

/// `(Class._from_state, (state,))`, the value of `__reduce__`.
pub(crate) fn reduce<'py, T: pyo3::PyClass>(slf: &Bound<'py, T>, state: Bound<'py, PyDict>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
    Ok((slf.as_any().get_type().into_any().getattr("_from_state")?, (state,)))
}
