//! Conversion and checking of arguments and results.
//!
//! Inputs are any float64-convertible array-like (lists, tuples, float32 or integer arrays,
//! strided views). A wrong shape or length, or a non-finite entry, is a `ValueError` that
//! names the argument: `q: expected length 7, got 6`, `qd contains a non-finite value (nan
//! at index 3)`. Outputs are fresh C-ordered float64 numpy arrays.

use chaindyn::{Vec6, SE3};
use nalgebra::{DMatrix, Dim, Matrix, Matrix4, Storage, Vector3};
use numpy::npyffi::{npy_intp, PyArrayObject, PyArray_Descr, NPY_BYTEORDER_CHAR, NPY_TYPES, PY_ARRAY_API};
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayDescr, PyArrayDescrMethods, PyArrayLikeDyn, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;

/// A fresh 1-D float64 array (a binding's return value).
pub type Vec1<'py> = Bound<'py, PyArray1<f64>>;
/// A fresh 2-D float64 array (a binding's return value).
pub type Mat2<'py> = Bound<'py, PyArray2<f64>>;
/// A 1-D float64 array held by a result class.
pub type Arr1 = Py<PyArray1<f64>>;
/// A 2-D float64 array held by a result class.
pub type Arr2 = Py<PyArray2<f64>>;

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [] => "() (a scalar)".to_string(),
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// Refuse a numpy array whose dtype cannot stand for real numbers: complex (numpy's cast
/// would silently keep the real part), object (arbitrary Python objects), dates, durations
/// and structured records. Booleans, integers and floats of any width pass (they convert
/// exactly or by rounding to float64), and so do strings, which numpy's conversion parses as
/// numbers or refuses with a `ValueError`.
fn check_real_dtype(a: &Bound<'_, PyUntypedArray>, name: &str) -> PyResult<()> {
    let dtype = a.dtype();
    let kind = dtype.kind();
    if matches!(kind, b'b' | b'i' | b'u' | b'f' | b'U' | b'S') {
        return Ok(());
    }
    let what = match kind {
        b'c' => "complex",
        b'O' => "object",
        _ => "non-numeric",
    };
    let text = dtype.str().map(|s| s.to_string()).unwrap_or_else(|_| "?".into());
    Err(PyTypeError::new_err(format!("{name}: expected an array of real numbers, got a {what} array (dtype {text})")))
}

static ASARRAY: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// Any array-like as a float64 array, or an error naming the argument. An array-like that is
/// not an ndarray goes through `numpy.asarray` first, so that its dtype is checked as an
/// ndarray's is (a list of complex numbers is refused like a complex array).
fn array<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<PyArrayLikeDyn<'py, f64, AllowTypeChange>> {
    let py = obj.py();
    let converted;
    let obj = match obj.cast::<PyUntypedArray>() {
        Ok(a) => {
            check_real_dtype(a, name)?;
            obj
        }
        Err(_) => {
            let asarray = ASARRAY.get_or_try_init(py, || -> PyResult<Py<PyAny>> { Ok(py.import("numpy")?.getattr("asarray")?.unbind()) })?;
            converted = asarray.bind(py).call1((obj,)).map_err(|e| {
                let msg = format!("{name}: expected an array of floats ({})", e.value(py));
                if e.is_instance_of::<PyTypeError>(py) {
                    PyTypeError::new_err(msg)
                } else {
                    PyValueError::new_err(msg)
                }
            })?;
            let a = converted.cast::<PyUntypedArray>().map_err(|_| PyTypeError::new_err(format!("{name}: expected an array of floats")))?;
            check_real_dtype(a, name)?;
            &converted
        }
    };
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

/// What the fast paths need of numpy, looked up once: the type object `numpy.ndarray` and the
/// float64 descriptor (the generic routes go through numpy's API table, and for the descriptor
/// through `PyArray_DescrFromType`, on every call).
struct Numpy {
    /// `numpy.ndarray` (`PyArray_Type`), a static type object of numpy's extension module.
    ndarray: usize,
    /// The float64 descriptor: a strong reference held for the lifetime of the process.
    float64: Py<PyArrayDescr>,
}

static NUMPY: PyOnceLock<Numpy> = PyOnceLock::new();

fn numpy_cache(py: Python<'_>) -> &'static Numpy {
    NUMPY.get_or_init(py, || Numpy {
        ndarray: <PyUntypedArray as pyo3::type_object::PyTypeInfo>::type_object_raw(py) as usize,
        float64: numpy::dtype::<f64>(py).unbind(),
    })
}

/// The fast path of [`vector_into`]: `obj` is a 1-D native-endian float64 ndarray (any
/// strides) of length `out.len()`; its entries are copied into `out` and the result is whether
/// they are all finite. `None` (and `out` left alone) for anything else, which the generic
/// conversion then handles (and reports). No numpy borrow is taken: the entries are read once
/// under the GIL, before any Python code can run, and never aliased.
#[inline(always)]
fn copy_float64_array(obj: &Bound<'_, PyAny>, out: &mut [f64]) -> Option<bool> {
    let np = numpy_cache(obj.py());
    // Exactly numpy.ndarray: one pointer comparison; subclasses take the checked path.
    // SAFETY: `obj` is a live object; reading its type pointer is always valid.
    let exact = unsafe { pyo3::ffi::Py_TYPE(obj.as_ptr()) } as usize == np.ndarray;
    if !exact && obj.cast::<PyUntypedArray>().is_err() {
        return None;
    }
    let a = obj.as_ptr() as *const PyArrayObject;
    // SAFETY: `obj` is a numpy array (checked above), so it is laid out as a `PyArrayObject`
    // whose `dimensions` and `strides` hold `nd` entries each and whose `descr` is a live
    // descriptor; `type_num` and `byteorder` sit at the same place in numpy 1.x and 2.x
    // descriptors (the common prefix `PyArray_Descr_fields` describes).
    let (data, stride) = unsafe {
        let f = &(*a).fields;
        if f.nd != 1 || *f.dimensions != out.len() as npy_intp {
            return None;
        }
        let d = &(*f.descr).fields;
        // Native byte order: '=' or the native character ('|', not applicable, cannot occur
        // for float64 but is accepted as numpy's `PyArray_ISNBO` does).
        let native = matches!(d.byteorder as u8, b'=' | b'|') || d.byteorder as u8 == NPY_BYTEORDER_CHAR::NPY_NATBYTE as u8;
        if d.type_num != NPY_TYPES::NPY_DOUBLE as std::os::raw::c_int || !native {
            return None;
        }
        (f.data as *const u8, *f.strides)
    };
    // The finiteness of every entry is folded into the copy (no branch per entry).
    let mut finite = true;
    if stride == std::mem::size_of::<f64>() as npy_intp {
        // Contiguous (the usual case): a plain copy the compiler can unroll.
        let src = data as *const f64;
        for (i, o) in out.iter_mut().enumerate() {
            // SAFETY: a contiguous 1-D float64 array of `out.len()` entries from its data
            // pointer; unaligned reads since numpy allows unaligned arrays.
            let v = unsafe { std::ptr::read_unaligned(src.add(i)) };
            finite &= v.is_finite();
            *o = v;
        }
    } else {
        for (i, o) in out.iter_mut().enumerate() {
            // SAFETY: a 1-D float64 array of `out.len()` entries at byte stride `stride` from
            // its data pointer (numpy's layout); unaligned reads as above.
            let v = unsafe { std::ptr::read_unaligned(data.offset(i as isize * stride) as *const f64) };
            finite &= v.is_finite();
            *o = v;
        }
    }
    Some(finite)
}

/// A fresh, C-ordered, uninitialised float64 array of shape `dims` and a pointer to its
/// `dims.iter().product()` contiguous values, which the caller must all write before the
/// array is handed to Python code.
///
/// If numpy cannot allocate it, the exception numpy set (a `MemoryError`) is returned.
fn new_float64<'py>(py: Python<'py>, dims: &mut [npy_intp]) -> PyResult<(Bound<'py, PyAny>, *mut f64)> {
    let np = numpy_cache(py);
    let descr = np.float64.as_ptr() as *mut PyArray_Descr;
    // SAFETY: numpy's `PyArray_NewFromDescr` with the cached `numpy.ndarray` type object, the
    // cached float64 descriptor, `dims.len()` dimensions read from `dims` (numpy copies them),
    // no strides, data or flags (a fresh C-ordered array that owns its data) and no base object.
    // It steals a reference to the descriptor (also on failure), hence the `Py_INCREF`: the
    // cache keeps its own. The result is a new reference or NULL with an exception set, which
    // `from_owned_ptr_or_err` returns as the error.
    unsafe {
        pyo3::ffi::Py_INCREF(descr as *mut pyo3::ffi::PyObject);
        let ptr = PY_ARRAY_API.PyArray_NewFromDescr(
            py,
            np.ndarray as *mut pyo3::ffi::PyTypeObject,
            descr,
            dims.len() as std::os::raw::c_int,
            dims.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            0,
            std::ptr::null_mut(),
        );
        let out = Bound::from_owned_ptr_or_err(py, ptr)?;
        let data = (*(ptr as *const PyArrayObject)).fields.data as *mut f64;
        Ok((out, data))
    }
}

// --- allocations sized by the caller's input ---------------------------------------------

/// The `MemoryError` of an allocation of `bytes` bytes that failed (or whose size does not
/// fit in memory at all): `what` says what could not be allocated, and the bytes follow it,
/// e.g. `mass_matrix: cannot allocate the output of 2000000 rows (7.8e8 bytes)`.
pub fn alloc_error(what: &str, bytes: f64) -> PyErr {
    pyo3::exceptions::PyMemoryError::new_err(format!("{what} ({bytes:.1e} bytes)"))
}

/// The size in bytes of `count` values of `T` (as a float, for messages; never overflows).
fn bytes_of<T>(count: f64) -> f64 {
    count * std::mem::size_of::<T>() as f64
}

/// An empty vector with room for exactly `rows · width` values of `T`, or a `MemoryError`
/// naming `what` and the bytes if they cannot be allocated (also when `rows · width`
/// overflows).
pub fn try_with_capacity<T>(rows: usize, width: usize, what: &str) -> PyResult<Vec<T>> {
    let bytes = bytes_of::<T>(rows as f64 * width as f64);
    let n = rows.checked_mul(width).ok_or_else(|| alloc_error(what, bytes))?;
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| alloc_error(what, bytes))?;
    Ok(v)
}

/// `rows · width` zeros, or a `MemoryError` as [`try_with_capacity`] (a batch's output
/// buffer). Allocated zeroed, as `vec![0.0; n]` is (the pages are not written here).
pub fn try_zeros(rows: usize, width: usize, what: &str) -> PyResult<Vec<f64>> {
    let err = || alloc_error(what, bytes_of::<f64>(rows as f64 * width as f64));
    let n = rows.checked_mul(width).ok_or_else(err)?;
    if n == 0 {
        return Ok(Vec::new());
    }
    let layout = std::alloc::Layout::array::<f64>(n).map_err(|_| err())?;
    // SAFETY: `layout` has a non-zero size (n > 0 values of 8 bytes).
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) } as *mut f64;
    if ptr.is_null() {
        return Err(err());
    }
    // SAFETY: `ptr` was allocated by the global allocator with the layout of `n` f64 values,
    // all zero bits (0.0), as `Vec::from_raw_parts` requires for a length and capacity of n.
    Ok(unsafe { Vec::from_raw_parts(ptr, n, n) })
}

/// A fresh, C-ordered array of element type `T` and shape `shape` filled with `values` (in
/// order, exactly as many as the shape holds), allocated by numpy so that it owns its data as
/// `PyArray::from_slice` makes it. If numpy cannot allocate it: a `MemoryError` naming `what`
/// and the bytes (numpy's own error as its cause).
pub fn try_array<'py, T: numpy::Element + Copy, Sh: numpy::ndarray::IntoDimension>(
    py: Python<'py>,
    what: &str,
    shape: Sh,
    values: impl IntoIterator<Item = T>,
) -> PyResult<Bound<'py, numpy::PyArray<T, Sh::Dim>>> {
    use numpy::ndarray::Dimension;
    let dim = shape.into_dimension();
    let mut dims: Vec<npy_intp> = dim.slice().iter().map(|&d| d as npy_intp).collect();
    let len: usize = dim.slice().iter().product();
    let descr = T::get_dtype(py);
    // SAFETY: numpy's `PyArray_NewFromDescr` with the cached `numpy.ndarray` type object,
    // `T`'s descriptor (whose reference it steals, hence `into_ptr`), `dims.len()` dimensions
    // read from `dims`, no strides, data or flags (a fresh C-ordered array that owns its data)
    // and no base object; a new reference or NULL with an exception set.
    let out = unsafe {
        let ptr = PY_ARRAY_API.PyArray_NewFromDescr(
            py,
            numpy_cache(py).ndarray as *mut pyo3::ffi::PyTypeObject,
            descr.into_ptr() as *mut PyArray_Descr,
            dims.len() as std::os::raw::c_int,
            dims.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            0,
            std::ptr::null_mut(),
        );
        Bound::from_owned_ptr_or_err(py, ptr)
    };
    let out = out.map_err(|e| {
        if e.is_instance_of::<pyo3::exceptions::PyMemoryError>(py) {
            let err = alloc_error(what, bytes_of::<T>(len as f64));
            err.set_cause(py, Some(e));
            err
        } else {
            e
        }
    })?;
    // SAFETY: `out` is a fresh C-ordered array of `len` contiguous values of `T` that nothing
    // else refers to yet; each write below is of one of them, in order, and never past `len`.
    let data = unsafe { (*(out.as_ptr() as *const PyArrayObject)).fields.data as *mut T };
    let (mut values, mut written) = (values.into_iter(), 0);
    for v in values.by_ref().take(len) {
        // SAFETY: as above, `written < len`.
        unsafe { data.add(written).write(v) };
        written += 1;
    }
    if written != len || values.next().is_some() {
        return Err(PyValueError::new_err(format!("{what}: the values do not fill shape {}", shape_text(dim.slice()))));
    }
    // SAFETY: an array of element type `T` with the dimensions of `Sh::Dim`, every value written.
    Ok(unsafe { out.cast_into_unchecked() })
}

/// A 1-D array of length `out.len()` with finite entries, written into `out` (no allocation
/// for a float64 ndarray of the right length).
#[inline]
pub fn vector_into(obj: &Bound<'_, PyAny>, name: &str, out: &mut [f64]) -> PyResult<()> {
    match copy_float64_array(obj, out) {
        Some(true) => Ok(()),
        _ => vector_into_slow(obj, name, out),
    }
}

/// [`vector_into`] for anything but a finite float64 ndarray of the right length: the generic
/// conversion, or only the message of the non-finite entry the fast path copied.
#[cold]
#[inline(never)]
fn vector_into_slow(obj: &Bound<'_, PyAny>, name: &str, out: &mut [f64]) -> PyResult<()> {
    if copy_float64_array(obj, out).is_none() {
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

/// A name of one of the core's enums (`T::parse(name)`), or a `ValueError` naming `what` and
/// listing the accepted names (the core's list, in Python's quotes).
pub fn named<T>(parsed: Result<T, chaindyn::names::UnknownName>, what: &str) -> PyResult<T> {
    parsed.map_err(|e| PyValueError::new_err(format!("{what}: {}", e.message('\''))))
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

/// A 1-D float64 numpy array (a small result: panics if numpy cannot allocate it; see
/// [`try_out_vector`]).
pub fn out_vector<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    // invariant: a small output (one call's result); numpy fails to allocate it only when the
    // interpreter itself is out of memory.
    try_out_vector(py, v).expect("numpy could not allocate a small float64 array")
}

/// [`out_vector`], the error numpy set (a `MemoryError`) if it cannot allocate the array.
pub fn try_out_vector<'py>(py: Python<'py>, v: &[f64]) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (out, data) = new_float64(py, &mut [v.len() as npy_intp])?;
    // SAFETY: `data` points to the `v.len()` values of the new array, which nothing else
    // refers to yet; all are written here. The array is a float64 ndarray of one dimension.
    unsafe {
        std::ptr::copy_nonoverlapping(v.as_ptr(), data, v.len());
        Ok(out.cast_into_unchecked())
    }
}

/// The first non-finite value of `values` and its index, if any. One pass that the compiler
/// vectorises; for the (n,) and (6, n) outputs of a call it costs a few nanoseconds.
#[inline]
fn first_non_finite(values: &[f64]) -> Option<(usize, f64)> {
    if values.iter().fold(true, |ok, v| ok & v.is_finite()) {
        None
    } else {
        values.iter().copied().enumerate().find(|(_, v)| !v.is_finite())
    }
}

/// An output that overflowed (finite inputs whose result is not finite, e.g. velocities of
/// 1e200): a `chaindyn.DynamicsError` naming the quantity and where.
#[cold]
fn non_finite_output(py: Python<'_>, name: &str, value: f64, at: String) -> PyErr {
    crate::errors::dynamics_message(py, format!("{name}: the result is not finite ({value} at {at}); the inputs are too large for double precision"))
}

/// [`out_vector`] of a computed result: a `DynamicsError` naming `name` if an entry is not
/// finite.
#[inline]
pub fn checked_vector<'py>(py: Python<'py>, name: &str, v: &[f64]) -> PyResult<Bound<'py, PyArray1<f64>>> {
    match first_non_finite(v) {
        None => try_out_vector(py, v),
        Some((i, x)) => Err(non_finite_output(py, name, x, format!("index {i}"))),
    }
}

/// A computed scalar: a `DynamicsError` naming `name` if it is not finite.
#[inline]
pub fn checked_scalar(py: Python<'_>, name: &str, x: f64) -> PyResult<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(non_finite_output(py, name, x, "the value".into()))
    }
}

/// [`out_matrix`] of a computed result: a `DynamicsError` naming `name` if an entry is not
/// finite.
#[inline]
pub fn checked_matrix<'py, R: Dim, C: Dim, S: Storage<f64, R, C>>(py: Python<'py>, name: &str, m: &Matrix<f64, R, C, S>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if let Some((i, j)) = (0..m.ncols()).flat_map(|j| (0..m.nrows()).map(move |i| (i, j))).find(|&(i, j)| !m[(i, j)].is_finite()) {
        return Err(non_finite_output(py, name, m[(i, j)], format!("({i}, {j})")));
    }
    try_out_matrix(py, m)
}

/// [`out_pose`] of a computed result: a `DynamicsError` naming `name` if an entry is not
/// finite.
pub fn checked_pose<'py>(py: Python<'py>, name: &str, x: &SE3) -> PyResult<Bound<'py, PyArray2<f64>>> {
    checked_matrix(py, name, &x.to_homogeneous())
}

/// A C-ordered 2-D float64 numpy array (a small result: panics if numpy cannot allocate it;
/// see [`try_out_matrix`]).
pub fn out_matrix<'py, R: Dim, C: Dim, S: Storage<f64, R, C>>(
    py: Python<'py>,
    m: &Matrix<f64, R, C, S>,
) -> Bound<'py, PyArray2<f64>> {
    // invariant: a small output (one call's result); numpy fails to allocate it only when the
    // interpreter itself is out of memory.
    try_out_matrix(py, m).expect("numpy could not allocate a small float64 array")
}

/// [`out_matrix`], the error numpy set (a `MemoryError`) if it cannot allocate the array.
pub fn try_out_matrix<'py, R: Dim, C: Dim, S: Storage<f64, R, C>>(
    py: Python<'py>,
    m: &Matrix<f64, R, C, S>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (rows, cols) = (m.nrows(), m.ncols());
    // A fresh C-ordered array filled in place (no intermediate Rust buffer).
    let (out, data) = new_float64(py, &mut [rows as npy_intp, cols as npy_intp])?;
    // Two rows at a time, each written in order, the source read at its column stride
    // (element (i, j) of any nalgebra storage is at `i · rstride + j · cstride` from its start).
    let (rstride, cstride) = m.strides();
    let src = m.as_ptr();
    // SAFETY: every read is of an element (i, j) with i < rows and j < cols of `m`; every write
    // is of value i · cols + j of the `rows · cols` contiguous values of the new C-ordered
    // (rows, cols) array, which nothing else refers to yet; each of them is written once here.
    unsafe {
        let mut i = 0;
        while i + 1 < rows {
            let (s, d) = (src.add(i * rstride), data.add(i * cols));
            for j in 0..cols {
                let k = j * cstride;
                *d.add(j) = *s.add(k);
                *d.add(cols + j) = *s.add(rstride + k);
            }
            i += 2;
        }
        if i < rows {
            let (s, d) = (src.add(i * rstride), data.add(i * cols));
            for j in 0..cols {
                *d.add(j) = *s.add(j * cstride);
            }
        }
    }
    // SAFETY: a float64 ndarray of two dimensions.
    Ok(unsafe { out.cast_into_unchecked() })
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
    // A fallible copy: B comes from the caller (a broadcast view of 10¹¹ rows takes no memory).
    let mut values = try_with_capacity(shape[0], n, &format!("{name}: cannot allocate a copy of the {} input", shape_text(shape)))?;
    match view.as_slice() {
        Some(s) => values.extend_from_slice(s),
        None => values.extend(view.iter().copied()),
    }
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

/// An array of `ndim` dimensions (any layout, any float64-convertible array-like) copied into
/// row-major values: its shape and the values, whose finiteness the caller's core check
/// judges. A wrong number of dimensions, or dimensions after the first other than `tail`
/// when it is given, is a `ValueError` naming `expected` (checked before the copy); a copy
/// that cannot be allocated a `MemoryError`.
pub fn stacked(obj: &Bound<'_, PyAny>, name: &str, ndim: usize, tail: Option<&[usize]>, expected: &str) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let a = array(obj, name)?;
    let shape = a.shape().to_vec();
    if shape.len() != ndim || tail.is_some_and(|t| t != &shape[1..]) {
        return Err(PyValueError::new_err(format!("{name}: expected shape {expected}, got {}", shape_text(&shape))));
    }
    let view = a.as_array();
    let width = shape[1..].iter().try_fold(1usize, |w, &d| w.checked_mul(d));
    let width = width.ok_or_else(|| alloc_error(&format!("{name}: cannot allocate a copy of the {} input", shape_text(&shape)), f64::INFINITY))?;
    let mut values = try_with_capacity(shape[0], width, &format!("{name}: cannot allocate a copy of the {} input", shape_text(&shape)))?;
    match view.as_slice() {
        Some(s) => values.extend_from_slice(s),
        None => values.extend(view.iter().copied()),
    }
    Ok((shape, values))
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

/// The checked arguments of a batch call: its `threads` (as [`threads`]), then its `K` (B, n)
/// arrays (as [`batch_rows`]); returns `(threads, B, values)`.
pub fn batch_args<const K: usize>(threads: Option<&Bound<'_, PyAny>>, args: [(&Bound<'_, PyAny>, &str); K], n: usize) -> PyResult<(Option<std::num::NonZeroUsize>, usize, [Vec<f64>; K])> {
    let threads = self::threads(threads)?;
    let (b, values) = batch_rows(args, n)?;
    Ok((threads, b, values))
}

/// The `threads` argument of a batch: `None` (every core) or an integer from 1 to
/// `chaindyn::batch::max_threads()` (4 × the available cores); an integer too large for 64
/// bits is refused like any other beyond the cap.
pub fn threads(threads: Option<&Bound<'_, PyAny>>) -> PyResult<Option<std::num::NonZeroUsize>> {
    let Some(obj) = threads else { return Ok(None) };
    if obj.is_none() {
        return Ok(None);
    }
    let cap = chaindyn::batch::max_threads();
    let too_many = |k: &dyn std::fmt::Display| {
        PyValueError::new_err(format!("threads: expected at most {cap} ({} per available core), got {k}", chaindyn::batch::THREADS_PER_CORE))
    };
    let k: i64 = match obj.extract() {
        Ok(k) => k,
        // An int beyond 64 bits: its sign decides which bound it breaks.
        Err(_) if obj.cast::<pyo3::types::PyInt>().is_ok() => {
            let negative = obj.lt(0).unwrap_or(false);
            let text = obj.str().map(|s| s.to_string()).unwrap_or_default();
            return Err(if negative { PyValueError::new_err(format!("threads: expected an integer ≥ 1 or None, got {text}")) } else { too_many(&text) });
        }
        Err(_) => {
            let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
            return Err(PyTypeError::new_err(format!("threads: expected an integer or None, got {kind}")));
        }
    };
    match usize::try_from(k).ok().and_then(std::num::NonZeroUsize::new) {
        Some(n) if n.get() <= cap => Ok(Some(n)),
        Some(_) => Err(too_many(&k)),
        None => Err(PyValueError::new_err(format!("threads: expected an integer ≥ 1 or None, got {k}"))),
    }
}

/// [`out_rows`] of computed batch results: a `DynamicsError` naming `name` and the row
/// (attribute `.row`) of the first entry that is not finite.
pub fn checked_rows<'py, D: numpy::ndarray::IntoDimension>(py: Python<'py>, name: &str, values: Vec<f64>, rows: usize, shape: D) -> PyResult<Bound<'py, numpy::PyArray<f64, D::Dim>>> {
    if let Some((i, x)) = first_non_finite(&values) {
        let width = values.len() / rows.max(1);
        let row = i / width.max(1);
        let err = non_finite_output(py, name, x, format!("entry {}", i % width.max(1)));
        return Err(crate::errors::indexed(py, err, "row", "row", row));
    }
    out_rows(py, values, shape)
}

/// Named computed vectors as a dict of (n,) arrays, each checked as [`checked_vector`].
pub fn checked_vectors<'py>(py: Python<'py>, entries: &[(&str, &[f64])]) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let d = pyo3::types::PyDict::new(py);
    for (name, values) in entries {
        d.set_item(name, checked_vector(py, name, values)?)?;
    }
    Ok(d)
}

/// Row-major values as a C-ordered float64 array of `shape` (the values are moved, not copied).
pub fn out_rows<'py, D: numpy::ndarray::IntoDimension>(py: Python<'py>, values: Vec<f64>, shape: D) -> PyResult<Bound<'py, numpy::PyArray<f64, D::Dim>>> {
    use numpy::PyArrayMethods;
    numpy::PyArray1::from_vec(py, values).reshape(shape)
}

/// An integer argument as Python gave it, kept whole: every Python `int` converts (its value
/// when it fits in 64 bits, else only its sign and text), so that a value of any size is
/// refused by [`Count::within`] naming the argument, rather than by pyo3's unnamed
/// `OverflowError`. Anything else is a `TypeError` (which pyo3 prefixes with the argument's
/// name). Booleans are ints in Python and pass as 0 and 1.
#[derive(Clone, Debug)]
pub struct Count {
    value: Result<i64, (bool, String)>,
}

impl Count {
    /// The default value `v` of an argument.
    pub const fn of(v: i64) -> Count {
        Count { value: Ok(v) }
    }

    /// The value as a `usize` from `min` to `max`, or a `ValueError` naming `name`, the range
    /// and the value given (in full, however large).
    pub fn within(&self, name: &str, min: usize, max: usize) -> PyResult<usize> {
        let bad = |text: &dyn std::fmt::Display| PyValueError::new_err(format!("{name}: expected an integer from {min} to {max}, got {text}"));
        match &self.value {
            Ok(v) => match usize::try_from(*v) {
                Ok(u) if (min..=max).contains(&u) => Ok(u),
                _ => Err(bad(v)),
            },
            Err((_, text)) => Err(bad(text)),
        }
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Count {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let int = obj.cast::<pyo3::types::PyInt>().map_err(|_| {
            let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
            PyTypeError::new_err(format!("expected an integer, got {kind}"))
        })?;
        match int.extract::<i64>() {
            Ok(v) => Ok(Count { value: Ok(v) }),
            Err(_) => {
                let negative = int.lt(0).unwrap_or(false);
                let text = int.str().map(|s| s.to_string()).unwrap_or_default();
                Ok(Count { value: Err((negative, text)) })
            }
        }
    }
}

// --- records by their schema (the core's `ChannelInfo` tables) ----------------------------

/// Two names alike (a `const fn`, for the record classes' checks of their getters).
pub const fn same_name(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// The index of the channel `name` in `schema` (`schema.len()` when it has none; the record
/// classes' getters are checked against their schema when they build).
pub fn channel_index(schema: &[chaindyn::sim::schema::ChannelInfo], name: &str) -> usize {
    schema.iter().position(|c| c.name == name).unwrap_or(schema.len())
}

/// The numpy shape of channel `c`: the leading axes `lead` (rows; runs and rows), then its row's
/// dimensions, each named size given by `size`.
pub fn channel_shape(c: &chaindyn::sim::schema::ChannelInfo, lead: &[usize], size: impl Fn(&str) -> usize) -> Vec<usize> {
    lead.iter().copied().chain(c.shape.iter().map(|d| d.len(&size))).collect()
}

/// The columns of one channel (of one or several records, in order) copied into one fresh numpy
/// array of `shape`: float64 (of a channel of 6-vectors, the first entries of each, as many as
/// the last axis of `shape`), uint8, bool, and the 32-bit counts as int64. A `MemoryError`
/// with `what` if numpy cannot allocate it.
pub fn column_array<'py>(py: Python<'py>, what: &str, shape: Vec<usize>, dtype: chaindyn::sim::schema::Dtype, columns: &[chaindyn::sim::schema::Column<'_>]) -> PyResult<Bound<'py, PyAny>> {
    use chaindyn::sim::schema::{Column, Dtype};
    // A channel of 6-vectors gives the first entries of each, as many as its (1-D) row holds.
    let w = if shape.len() > 1 { shape[shape.len() - 1].min(6) } else { 0 };
    Ok(match dtype {
        Dtype::F64 => try_array(py, what, shape, columns.iter().flat_map(|c| {
            let (flat, sixes): (&[f64], &[chaindyn::Vec6]) = match c {
                Column::F64(v) => (v, &[]),
                Column::Vec6(v) => (&[], v),
                _ => (&[], &[]),
            };
            flat.iter().copied().chain(sixes.iter().flat_map(move |x| x.as_slice()[..w].iter().copied()))
        }))?.into_any(),
        Dtype::U8 => try_array(py, what, shape, columns.iter().flat_map(|c| if let Column::U8(v) = c { v.iter().copied() } else { [].iter().copied() }))?.into_any(),
        Dtype::U32 => try_array(py, what, shape, columns.iter().flat_map(|c| if let Column::U32(v) = c { v.iter() } else { [].iter() }).map(|&x| i64::from(x)))?.into_any(),
        Dtype::Bool => try_array(py, what, shape, columns.iter().flat_map(|c| if let Column::Bool(v) = c { v.iter().copied() } else { [].iter().copied() }))?.into_any(),
    })
}

/// The arrays of a record object (`arrays`, in the order of its schema) copied into the empty
/// `columns` of a core record of the object's sizes (its `columns_mut()`), for its state: each
/// array read in C order, a channel of 6-vectors a row to each (zeros after the row's entries),
/// the int64 counts as the core's 32-bit ones. A `MemoryError` naming the channel if the copy
/// cannot be allocated, a `ValueError` for a count an edit of the array put out of range.
pub fn fill_columns<'a>(py: Python<'_>, class: &str, schema: &[chaindyn::sim::schema::ChannelInfo], arrays: &[Py<PyAny>], columns: impl IntoIterator<Item = chaindyn::sim::schema::ColumnMut<'a>>) -> PyResult<()> {
    use chaindyn::sim::schema::ColumnMut;
    use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
    fn values<'py, T: numpy::Element + Copy>(a: &Bound<'py, PyAny>, name: &str, class: &str) -> PyResult<Vec<T>> {
        let a = a.cast::<PyArrayDyn<T>>().map_err(|_| PyTypeError::new_err(format!("{class}: channel '{name}' is not an array of {}", std::any::type_name::<T>())))?;
        let mut out = try_with_capacity::<T>(a.len(), 1, &format!("{class}: cannot allocate channel '{name}' for its state"))?;
        out.extend(a.readonly().as_array().iter().copied());
        Ok(out)
    }
    for ((c, a), col) in schema.iter().zip(arrays).zip(columns) {
        let a = a.bind(py);
        match col {
            ColumnMut::F64(v) => *v = values::<f64>(a, c.name, class)?,
            ColumnMut::U8(v) => *v = values::<u8>(a, c.name, class)?,
            ColumnMut::Bool(v) => *v = values::<bool>(a, c.name, class)?,
            ColumnMut::U32(v) => {
                let wide = values::<i64>(a, c.name, class)?;
                let mut out = try_with_capacity::<u32>(wide.len(), 1, &format!("{class}: cannot allocate channel '{}' for its state", c.name))?;
                for x in wide {
                    out.push(u32::try_from(x).map_err(|_| PyValueError::new_err(format!("{class}: channel '{}' holds {x}, not a count", c.name)))?);
                }
                *v = out;
            }
            ColumnMut::Vec6(v) => {
                let shape = a.cast::<numpy::PyUntypedArray>()?.shape().to_vec();
                let w = shape.last().copied().unwrap_or(0).min(6);
                let flat = values::<f64>(a, c.name, class)?;
                let rows = shape.first().copied().unwrap_or(0);
                if shape.len() != 2 || flat.len() != rows * w {
                    return Err(PyValueError::new_err(format!("{class}: channel '{}' has the shape {shape:?}, not (rows, entries)", c.name)));
                }
                let mut out = try_with_capacity::<chaindyn::Vec6>(rows, 1, &format!("{class}: cannot allocate channel '{}' for its state", c.name))?;
                for k in 0..rows {
                    let mut x = chaindyn::Vec6::zeros();
                    x.as_mut_slice()[..w].copy_from_slice(&flat[k * w..(k + 1) * w]);
                    out.push(x);
                }
                *v = out;
            }
        }
    }
    Ok(())
}
