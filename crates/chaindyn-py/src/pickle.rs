//! Pickling. A class whose object the core saves (`chaindyn::state`) pickles as
//! `(Class._from_state, (bytes,))`, `bytes` the core's versioned state ([`reduce_saved`]), and
//! `_from_state` hands them back to the core ([`restore`]), which refuses bytes of another
//! version or kind, damaged bytes and states that do not fit with a `StateError`, raised as a
//! ValueError naming the class; nothing else is done here.
//!
//! The records keep a state dict of numpy arrays (with the [`FORMAT`] number and the class
//! name), whose claimed sizes are checked against `MAX_RECORD_BYTES` before they are copied.

use chaindyn::state::Saved;
use numpy::{PyArrayDescrMethods, PyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::fmt::Display;

/// The state format this version writes and reads.
pub(crate) const FORMAT: i64 = 1;

/// `(Class._from_state, (bytes,))`, the value of `__reduce__` of a class whose object the
/// core saves: `bytes` is `obj`'s state ([`Saved::to_bytes`]).
pub(crate) fn reduce_saved<'py, T: pyo3::PyClass, S: Saved>(slf: &Bound<'py, T>, obj: &S) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
    Ok((slf.as_any().get_type().into_any().getattr("_from_state")?, (PyBytes::new(slf.py(), &obj.to_bytes()),)))
}

/// The object of `class` saved in `state` (the bytes of [`reduce_saved`]), restored by the
/// core ([`Saved::from_bytes`]); its `StateError` is a ValueError with the class's name.
pub(crate) fn restore<S: Saved>(class: &str, state: &Bound<'_, PyAny>) -> PyResult<S> {
    let bytes = state.cast::<PyBytes>().map_err(|_| {
        let kind = state.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        state_error(class, format!("expected the state's bytes, got {kind}"))
    })?;
    S::from_bytes(bytes.as_bytes()).map_err(|e| state_error(class, e))
}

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

/// A fresh copy of the numpy array `a` (entry `key` of a state of `class`): ValueError when
/// it claims more than [`chaindyn::MAX_RECORD_BYTES`], MemoryError (numpy's) when the copy
/// cannot be allocated.
pub(crate) fn copy_array<'py, T: numpy::Element>(class: &str, key: &str, a: &Bound<'py, PyArrayDyn<T>>) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let bytes = a.len() as u128 * std::mem::size_of::<T>() as u128;
    check_bytes(class, key, bytes)?;
    let py = a.py();
    let copy = a.call_method0("copy").map_err(|e| {
        if e.is_instance_of::<pyo3::exceptions::PyMemoryError>(py) {
            crate::convert::alloc_error(&format!("{class}: cannot unpickle: cannot allocate '{key}'"), bytes as f64)
        } else {
            e
        }
    })?;
    Ok(copy.cast_into::<PyArrayDyn<T>>()?)
}

fn check_bytes(class: &str, key: &str, bytes: u128) -> PyResult<()> {
    if bytes > chaindyn::MAX_RECORD_BYTES as u128 {
        return Err(state_error(class, format!("'{key}' claims {bytes} bytes, more than a record may hold ({} bytes)", chaindyn::MAX_RECORD_BYTES)));
    }
    Ok(())
}

/// The sizes that the numpy arrays under `keys` of `d` claim, checked together before any of
/// them is copied: at most [`chaindyn::MAX_RECORD_BYTES`] in all (a ValueError naming the
/// total), so that a state of arrays that each pass cannot add up to more than a record
/// may hold. Entries that are missing or not arrays are left to the readers that follow.
pub(crate) fn check_claims(d: &Bound<'_, PyDict>, class: &str, keys: &[&str]) -> PyResult<()> {
    let mut total: u128 = 0;
    for key in keys {
        let Some(x) = d.get_item(*key)? else { continue };
        let Ok(a) = x.cast::<numpy::PyUntypedArray>() else { continue };
        total += a.len() as u128 * a.dtype().itemsize() as u128;
    }
    if total > chaindyn::MAX_RECORD_BYTES as u128 {
        return Err(state_error(class, format!("its arrays claim {total} bytes, more than a record may hold ({} bytes)", chaindyn::MAX_RECORD_BYTES)));
    }
    Ok(())
}

/// `(Class._from_state, (state,))`, the value of `__reduce__`.
pub(crate) fn reduce<'py, T: pyo3::PyClass>(slf: &Bound<'py, T>, state: Bound<'py, PyDict>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
    Ok((slf.as_any().get_type().into_any().getattr("_from_state")?, (state,)))
}
