//! Conversion and checking of arguments and results.
//!
//! Inputs are any float64-convertible array-like (lists, tuples, float32 or integer arrays,
//! strided views). A wrong shape or length, or a non-finite entry, is a `ValueError` that
//! names the argument: `q: expected length 7, got 6`, `qd contains a non-finite value (nan
//! at index 3)`. Outputs are fresh C-ordered float64 numpy arrays.

use chaindyn::{Vec6, SE3};
use nalgebra::{DMatrix, Dim, Matrix, Matrix4, Storage, Vector3};
use numpy::{
    AllowTypeChange, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayLikeDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [] => "() (a scalar)".to_string(),
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// Any array-like as a float64 array, or an error naming the argument.
fn array<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<PyArrayLikeDyn<'py, f64, AllowTypeChange>> {
    obj.extract::<PyArrayLikeDyn<'py, f64, AllowTypeChange>>().map_err(|e| {
        let py = obj.py();
        let msg = format!("{name}: expected an array of floats ({})", e.value(py));
        if e.is_instance_of::<PyValueError>(py) {
            PyValueError::new_err(msg)
        } else {
            PyTypeError::new_err(msg)
        }
    })
}

fn check_finite(values: &[f64], name: &str) -> PyResult<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(PyValueError::new_err(format!(
            "{name} contains a non-finite value ({} at index {i})",
            values[i]
        ))),
    }
}

/// `NPY_DOUBLE`, numpy's type number of float64.
const NPY_DOUBLE: std::os::raw::c_int = 12;

/// The fast path of [`vector_into`]: `obj` is a 1-D native-endian float64 ndarray (any
/// strides) of length `out.len()`; its entries are copied into `out`. Returns `false` (and
/// leaves `out` alone) for anything else, which the generic conversion then handles (and
/// reports). No numpy borrow is taken: the entries are read once under the GIL, before any
/// Python code can run, and never aliased.
fn copy_float64_array(obj: &Bound<'_, PyAny>, out: &mut [f64]) -> bool {
    // Exactly numpy.ndarray: one pointer comparison with the type object looked up once
    // (the generic check goes through numpy's API table on every call); subclasses take the
    // checked path.
    static NDARRAY: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    let ndarray = *NDARRAY.get_or_init(|| <PyUntypedArray as pyo3::type_object::PyTypeInfo>::type_object_raw(obj.py()) as usize);
    // SAFETY: `obj` is a live object; reading its type pointer is always valid.
    let exact = unsafe { pyo3::ffi::Py_TYPE(obj.as_ptr()) } as usize == ndarray;
    let a = if exact {
        // SAFETY: its type is exactly numpy.ndarray.
        unsafe { obj.cast_unchecked::<PyUntypedArray>() }
    } else {
        match obj.cast::<PyUntypedArray>() {
            Ok(a) => a,
            Err(_) => return false,
        }
    };
    if a.ndim() != 1 || a.shape()[0] != out.len() {
        return false;
    }
    let dtype = a.dtype();
    if dtype.num() != NPY_DOUBLE || dtype.is_native_byteorder() == Some(false) {
        return false;
    }
    let stride = a.strides()[0];
    // SAFETY: a 1-D float64 array of `out.len()` entries at byte stride `stride` from its data
    // pointer (numpy's layout); unaligned reads since numpy allows unaligned arrays.
    unsafe {
        let data = (*a.as_array_ptr()).fields.data as *const u8;
        for (i, o) in out.iter_mut().enumerate() {
            *o = std::ptr::read_unaligned(data.offset(i as isize * stride) as *const f64);
        }
    }
    true
}

/// A 1-D array of length `out.len()` with finite entries, written into `out` (no allocation
/// for a float64 ndarray of the right length).
pub fn vector_into(obj: &Bound<'_, PyAny>, name: &str, out: &mut [f64]) -> PyResult<()> {
    if !copy_float64_array(obj, out) {
        let v = vector_generic(obj, name, out.len())?;
        out.copy_from_slice(&v);
    }
    check_finite(out, name)
}

/// A 1-D array of length `n` with finite entries.
pub fn vector(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let mut v = vec![0.0; n];
    vector_into(obj, name, &mut v)?;
    Ok(v)
}

/// [`vector`] through numpy's generic conversion (any array-like), finiteness not checked.
fn vector_generic(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let a = array(obj, name)?;
    let shape = a.shape();
    if shape.len() != 1 {
        return Err(PyValueError::new_err(format!(
            "{name}: expected a 1-D array of length {n}, got shape {}",
            shape_text(shape)
        )));
    }
    if shape[0] != n {
        return Err(PyValueError::new_err(format!("{name}: expected length {n}, got {}", shape[0])));
    }
    Ok(a.as_array().iter().copied().collect())
}

/// A (6,) vector ([linear; angular]) with finite entries.
pub fn vec6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec6> {
    Ok(Vec6::from_column_slice(&vector(obj, name, 6)?))
}

/// A (3,) vector with finite entries.
pub fn vec3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector3<f64>> {
    Ok(Vector3::from_column_slice(&vector(obj, name, 3)?))
}

/// A finite scalar.
pub fn finite(x: f64, name: &str) -> PyResult<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(PyValueError::new_err(format!("{name}: expected a finite value, got {x}")))
    }
}

/// A finite scalar > 0.
pub fn positive(x: f64, name: &str) -> PyResult<f64> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(PyValueError::new_err(format!("{name}: expected a finite value > 0, got {x}")))
    }
}

/// A finite scalar ≥ 0.
pub fn non_negative(x: f64, name: &str) -> PyResult<f64> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(PyValueError::new_err(format!("{name}: expected a finite value ≥ 0, got {x}")))
    }
}

/// A 2-D array of shape `(rows, cols)` with finite entries.
pub fn matrix(obj: &Bound<'_, PyAny>, name: &str, rows: usize, cols: usize) -> PyResult<DMatrix<f64>> {
    let a = array(obj, name)?;
    let shape = a.shape();
    if shape != [rows, cols] {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape ({rows}, {cols}), got {}",
            shape_text(shape)
        )));
    }
    let view = a.as_array();
    let m = DMatrix::from_fn(rows, cols, |i, j| view[[i, j]]);
    check_finite(m.as_slice(), name)?;
    Ok(m)
}

/// Non-negative integer indices (any iterable of ints, e.g. a list or an integer array).
pub fn indices(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<usize>> {
    let iter = obj.try_iter().map_err(|_| {
        PyTypeError::new_err(format!("{name}: expected a sequence of joint indices"))
    })?;
    let mut out = Vec::new();
    for item in iter {
        let item = item?;
        let k: i64 = item
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("{name}: joint indices must be integers")))?;
        if k < 0 {
            return Err(PyValueError::new_err(format!("{name}: joint index {k} is negative")));
        }
        out.push(k as usize);
    }
    Ok(out)
}

/// A 4×4 homogeneous matrix that is a rigid transform (orthonormal rotation with
/// determinant +1 to 1e-9, last row `[0, 0, 0, 1]`).
pub fn pose(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<SE3> {
    let a = array(obj, name)?;
    let shape = a.shape();
    if shape != [4, 4] {
        return Err(PyValueError::new_err(format!(
            "{name}: expected a 4x4 homogeneous matrix, got shape {}",
            shape_text(shape)
        )));
    }
    let view = a.as_array();
    let m = Matrix4::from_fn(|i, j| view[[i, j]]);
    check_finite(m.as_slice(), name)?;
    SE3::from_homogeneous(&m)
        .map_err(|e| PyValueError::new_err(format!("{name}: not a rigid transform: {e}")))
}

/// A 1-D float64 numpy array.
pub fn out_vector<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// A C-ordered 2-D float64 numpy array.
pub fn out_matrix<'py, R: Dim, C: Dim, S: Storage<f64, R, C>>(
    py: Python<'py>,
    m: &Matrix<f64, R, C, S>,
) -> Bound<'py, PyArray2<f64>> {
    let (rows, cols) = (m.nrows(), m.ncols());
    // A fresh C-ordered array filled in place (no intermediate Rust buffer).
    // SAFETY: a new C-ordered (rows, cols) float64 array: `rows · cols` contiguous values that
    // nothing else refers to yet; every one is written below before the array is returned.
    let out = unsafe { PyArray2::<f64>::new(py, [rows, cols], false) };
    let dst = unsafe { std::slice::from_raw_parts_mut(numpy::PyArrayMethods::data(&out), rows * cols) };
    for j in 0..cols {
        for i in 0..rows {
            // SAFETY: i < rows, j < cols for both the source and the (rows, cols) destination.
            unsafe { *dst.get_unchecked_mut(i * cols + j) = *m.get_unchecked((i, j)) };
        }
    }
    out
}

/// A pose as a 4×4 homogeneous matrix.
pub fn out_pose<'py>(py: Python<'py>, x: &SE3) -> Bound<'py, PyArray2<f64>> {
    out_matrix(py, &x.to_homogeneous())
}

/// A 2-D array of shape `(rows, k)` with `k ≤ max_cols` and finite entries (a basis of columns,
/// e.g. `S_c` (6, k)).
pub fn columns(obj: &Bound<'_, PyAny>, name: &str, rows: usize, max_cols: usize) -> PyResult<DMatrix<f64>> {
    let a = array(obj, name)?;
    let shape = a.shape();
    if shape.len() != 2 || shape[0] != rows || shape[1] > max_cols {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape ({rows}, k) with k ≤ {max_cols}, got {}",
            shape_text(shape)
        )));
    }
    let view = a.as_array();
    let m = DMatrix::from_fn(rows, shape[1], |i, j| view[[i, j]]);
    check_finite(m.as_slice(), name)?;
    Ok(m)
}

// --- batches ----------------------------------------------------------------------------

/// A 2-D array of shape `(B, n)` (any B ≥ 0, any layout, any float64-convertible array-like)
/// with finite entries, copied into B·n row-major values; returns `(B, values)`. A non-finite
/// entry is a `ValueError` naming its row and column.
pub fn rows(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<(usize, Vec<f64>)> {
    let a = array(obj, name)?;
    let shape = a.shape();
    if shape.len() != 2 || shape[1] != n {
        return Err(PyValueError::new_err(format!("{name}: expected shape (B, {n}), got {}", shape_text(shape))));
    }
    let view = a.as_array();
    let values: Vec<f64> = match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    };
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok((shape[0], values)),
        Some(i) => Err(PyValueError::new_err(format!(
            "{name} contains a non-finite value ({} at row {}, column {})",
            values[i],
            i / n,
            i % n
        ))),
    }
}

/// [`rows`] for the `K` arguments of one batch call, which must all have the same B.
pub fn batch_rows<const K: usize>(args: [(&Bound<'_, PyAny>, &str); K], n: usize) -> PyResult<(usize, [Vec<f64>; K])> {
    let mut b = None;
    let mut out: [Vec<f64>; K] = std::array::from_fn(|_| Vec::new());
    for (k, (obj, name)) in args.into_iter().enumerate() {
        let (rows_k, values) = rows(obj, name, n)?;
        match b {
            None => b = Some((rows_k, name)),
            Some((b0, first)) if b0 != rows_k => {
                return Err(PyValueError::new_err(format!("{name}: expected {b0} rows like {first}, got {rows_k}")));
            }
            Some(_) => {}
        }
        out[k] = values;
    }
    Ok((b.map_or(0, |(b, _)| b), out))
}

/// The `threads` argument of a batch: `None` (every core) or an integer ≥ 1.
pub fn threads(threads: Option<i64>) -> PyResult<Option<std::num::NonZeroUsize>> {
    match threads {
        None => Ok(None),
        Some(k) => usize::try_from(k)
            .ok()
            .and_then(std::num::NonZeroUsize::new)
            .map(Some)
            .ok_or_else(|| PyValueError::new_err(format!("threads: expected an integer ≥ 1 or None, got {k}"))),
    }
}

/// Row-major values as a C-ordered float64 array of `shape` (the values are moved, not copied).
pub fn out_rows<'py, D: numpy::ndarray::IntoDimension>(py: Python<'py>, values: Vec<f64>, shape: D) -> PyResult<Bound<'py, numpy::PyArray<f64, D::Dim>>> {
    use numpy::PyArrayMethods;
    numpy::PyArray1::from_vec(py, values).reshape(shape)
}
