//! Pickling. A class whose object the core saves (`chaindyn::state`) pickles as
//! `(Class._from_state, (bytes,))`, `bytes` the core's versioned state ([`reduce_saved`]), and
//! `_from_state` hands them back to the core ([`restore`]), which refuses bytes of another
//! version or kind, damaged bytes and states that do not fit with a `StateError`, raised as a
//! ValueError naming the class; nothing else is done here.

use chaindyn::state::Saved;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use std::fmt::Display;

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
