//! Pickling. A class whose object the core saves (`chaindyn::state`) pickles as
//! `(Class._from_state, (bytes,))`, `bytes` the core's versioned state ([`reduce_saved`]), and
//! `_from_state` hands them back to the core ([`restore`]), which refuses bytes of another
//! version or kind, damaged bytes and states that do not fit with a `StateError`, raised as a
//! ValueError naming the class; nothing else is done here.
//!
//! The record objects pickle as the core's state of their record with its summary
//! (`chaindyn::state::RecordWithSummary`), the same way. The objects the core does not own
//! keep a state dict of plain Python objects and numpy arrays (with the [`FORMAT`] number and
//! the class name): the contact model's objects keep their constructor's arguments ([`Ctor`])
//! and are made again by the same constructor; the other result containers (terms) keep their
//! arrays, whose claimed sizes are checked against `MAX_RECORD_BYTES` before they are copied.

use chaindyn::state::Saved;
use numpy::{PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::fmt::Display;
use std::sync::Arc;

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

/// The entry `key` of a state of `class` as an optional `T` (None allowed).
pub(crate) fn get_opt<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, class: &str, key: &str) -> PyResult<Option<T>> {
    let x = item(d, class, key)?;
    if x.is_none() {
        return Ok(None);
    }
    x.extract::<T>().map(Some).map_err(|_| state_error(class, format!("'{key}' has the wrong type")))
}

/// The entry `key`, a numpy array of element type `T` with `len` elements in all (any shape),
/// its elements in C order. Values are not checked (a record may hold anything). The size
/// the array claims is checked before its elements are copied (at most
/// [`chaindyn::MAX_RECORD_BYTES`], a ValueError), and a copy that cannot be allocated is a
/// MemoryError: a strided view may claim far more elements than the memory it occupies.
pub(crate) fn array_values<'py, T: numpy::Element + Copy>(d: &Bound<'py, PyDict>, class: &str, key: &str, len: usize) -> PyResult<Vec<T>> {
    let x = item(d, class, key)?;
    let a = x
        .cast::<PyArrayDyn<T>>()
        .map_err(|_| state_error(class, format!("'{key}': expected a numpy array of {}", std::any::type_name::<T>())))?;
    if a.len() != len {
        return Err(state_error(class, format!("'{key}': expected {len} values, got {} (shape {:?})", a.len(), a.shape())));
    }
    check_bytes(class, key, a.len() as u128 * std::mem::size_of::<T>() as u128)?;
    let mut out = crate::convert::try_with_capacity::<T>(len, 1, &format!("{class}: cannot unpickle: cannot allocate '{key}'"))?;
    out.extend(a.readonly().as_array().iter().copied());
    Ok(out)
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

/// The arguments a contact-model object was made with, for pickling: a dict of keyword
/// arguments of its constructor (the arrays copied as float64, so that later edits of the
/// caller's arrays change nothing). The copy is made again by the same constructor from the
/// same numbers, with its checks, so it is the same bit for bit.
pub(crate) type Ctor = Arc<Py<PyDict>>;

/// `obj` kept for a [`Ctor`]: None stays None, anything else becomes a float64 numpy copy.
/// Only called once the constructor has accepted `obj`.
pub(crate) fn kept<'py>(py: Python<'py>, obj: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyAny>> {
    match obj {
        Some(o) if !o.is_none() => {
            let kw = PyDict::new(py);
            kw.set_item("dtype", "float64")?;
            kw.set_item("copy", true)?;
            py.import("numpy")?.getattr("array")?.call((o,), Some(&kw))
        }
        _ => Ok(py.None().into_bound(py)),
    }
}

/// A [`Ctor`] of the keyword arguments `entries`.
pub(crate) fn ctor<'py>(py: Python<'py>, entries: Vec<(&str, Bound<'py, PyAny>)>) -> PyResult<Ctor> {
    let d = PyDict::new(py);
    for (k, v) in entries {
        d.set_item(k, v)?;
    }
    Ok(Arc::new(d.unbind()))
}

/// The state of a `class` object made by its constructor `kind` (a static method's name,
/// or "new" for the class itself) with the arguments `ctor`.
pub(crate) fn ctor_state<'py>(py: Python<'py>, class: &str, kind: &str, ctor: &Ctor) -> PyResult<Bound<'py, PyDict>> {
    let d = new_state(py, class)?;
    d.set_item("kind", kind)?;
    d.set_item("args", ctor.bind(py).copy()?)?;
    Ok(d)
}

/// The object of a state from [`ctor_state`]: `kinds` lists each constructor with its
/// keyword names (all of which the state must hold, and no other). A wrong argument type
/// raises ValueError; the constructor's own errors are raised as they are.
pub(crate) fn ctor_from_state<'py>(cls: &Bound<'py, pyo3::types::PyType>, class: &str, state: &Bound<'py, PyAny>, kinds: &[(&str, &[&str])]) -> PyResult<Bound<'py, PyAny>> {
    let d = open_state(state, class)?;
    let kind: String = get(&d, class, "kind")?;
    let Some((_, names)) = kinds.iter().find(|(k, _)| *k == kind) else {
        let known: Vec<&str> = kinds.iter().map(|(k, _)| *k).collect();
        return Err(state_error(class, format!("unknown kind '{kind}' (expected one of {known:?})")));
    };
    let args = item(&d, class, "args")?;
    let args = args.cast::<PyDict>().map_err(|_| state_error(class, "'args' is not a dict"))?;
    for name in names.iter() {
        if !args.contains(*name)? {
            return Err(state_error(class, format!("'args' has no '{name}'")));
        }
    }
    for key in args.keys() {
        let key: String = key.extract().map_err(|_| state_error(class, "'args' has a key that is not a str"))?;
        if !names.contains(&key.as_str()) {
            return Err(state_error(class, format!("'args' has an unknown '{key}'")));
        }
    }
    let f = if kind == "new" { cls.clone().into_any() } else { cls.getattr(kind.as_str())? };
    f.call((), Some(args)).map_err(|e| {
        if e.is_instance_of::<pyo3::exceptions::PyTypeError>(cls.py()) || e.is_instance_of::<pyo3::exceptions::PyOverflowError>(cls.py()) {
            state_error(class, format!("bad 'args': {e}"))
        } else {
            e
        }
    })
}
