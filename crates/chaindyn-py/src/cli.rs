//! The command line and the log reader: `cli_main` runs `chaindyn …` (the `chaindyn` console
//! command of the Python package), `_read_log` reads an MCAP log back as columns of numbers and strings.

use numpy::PyArrayMethods;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Run the command line ``argv`` (including the program name) and return its exit code. The
/// GIL is released while it runs.
#[pyfunction]
pub fn cli_main(py: Python<'_>, argv: Vec<String>) -> PyResult<i32> {
    crate::errors::detached(py, move || chaindyn_cli::main_with(argv, &crate::sweep::PYARROW))
}

/// The command line ``argv`` (including the program name) read by the command's one parser:
/// ``None`` unless it is ``chaindyn sweep … --ray``; for that, a dict of its options (``sweep``,
/// ``out``, ``address``, ``chunk``, ``quiet``, ``verbose``); for a usage error, ``--help`` or
/// ``--version``, ``(exit code, text to print)``.
#[pyfunction]
#[pyo3(name = "_ray_sweep_args")]
pub fn ray_sweep_args<'py>(py: Python<'py>, argv: Vec<String>) -> PyResult<Option<Bound<'py, PyAny>>> {
    match chaindyn_cli::ray_sweep_args(argv) {
        Ok(None) => Ok(None),
        Ok(Some(a)) => {
            let d = PyDict::new(py);
            d.set_item("sweep", a.sweep)?;
            d.set_item("out", a.out)?;
            d.set_item("address", a.address)?;
            d.set_item("chunk", a.chunk)?;
            d.set_item("quiet", a.quiet)?;
            d.set_item("verbose", a.verbose)?;
            Ok(Some(d.into_any()))
        }
        Err((code, text)) => Ok(Some((code, text).into_pyobject(py)?.into_any())),
    }
}

/// A fixed-width string array may hold at most this many characters per character of text
/// (plus one per string), else a text column comes back as an object array.
const FIXED_WIDTH_FACTOR: usize = 4;

/// `s` as a Python string, or the error Python raised (a `MemoryError`) rather than a panic.
fn py_str<'py>(py: Python<'py>, s: &str) -> PyResult<Bound<'py, PyAny>> {
    let len = pyo3::ffi::Py_ssize_t::try_from(s.len()).map_err(|_| crate::convert::alloc_error("read_log: a string too long", s.len() as f64))?;
    // SAFETY: `s` is valid UTF-8 of `len` bytes; the call returns a new reference or NULL with
    // an exception set.
    unsafe { Bound::from_owned_ptr_or_err(py, pyo3::ffi::PyUnicode_FromStringAndSize(s.as_ptr().cast(), len)) }
}

/// A text column as a numpy array of shape `(rows,)` (one string per message) or
/// `(rows, width)`: a fixed-width `<U{m}` array, `m` the longest string's characters (at
/// least 1), unless that would take more than [`FIXED_WIDTH_FACTOR`] times the text (strings
/// of very different lengths: one huge string among short ones) or a string ends in NUL
/// (which `<U` drops); then an object array of `str`, each distinct string one object.
fn text_array<'py>(py: Python<'py>, what: &str, col: &chaindyn_cli::read::TextColumn) -> PyResult<Bound<'py, PyAny>> {
    let n = col.len();
    let rows = n / col.width.max(1);
    let shape: Vec<usize> = if col.width == 1 { vec![rows] } else { vec![rows, col.width] };
    let (mut longest, mut chars, mut nul) = (0usize, 0usize, false);
    for s in col.iter() {
        let c = s.chars().count();
        longest = longest.max(c);
        chars += c;
        nul |= s.ends_with('\0');
    }
    let m = longest.max(1);
    if !nul && (n as f64) * (m as f64) <= (FIXED_WIDTH_FACTOR as f64) * ((chars + n) as f64) {
        let codes = col.iter().flat_map(|s| s.chars().map(u32::from).chain(std::iter::repeat_n(0, m - s.chars().count())));
        let a = crate::convert::try_array::<u32, _>(py, what, [n * m], codes)?;
        return a.call_method1("view", (format!("<U{m}"),))?.call_method1("reshape", (shape,));
    }
    let mut seen: std::collections::HashMap<&str, Bound<'py, PyAny>> = std::collections::HashMap::new();
    let list = pyo3::types::PyList::empty(py);
    for s in col.iter() {
        let obj = match seen.get(s) {
            Some(o) => o.clone(),
            None => {
                let o = py_str(py, s)?;
                seen.insert(s, o.clone());
                o
            }
        };
        list.append(obj)?;
    }
    let kw = PyDict::new(py);
    kw.set_item("dtype", "O")?;
    py.import("numpy")?.call_method("array", (list,), Some(&kw))?.call_method1("reshape", (shape,))
}

/// `(topics, schemas, metadata, recovered)`: per topic a dict of field → array of shape `(K,)`
/// or `(K, width)` (float64 for numbers, `log_time` (s) included; strings as `<U…` or object
/// arrays, see [`text_array`]); per topic its schema name; per metadata record its string
/// map; for an unfinished log read up to its last complete chunk, why it stopped (else
/// `None`). An array numpy cannot allocate is a `MemoryError`.
#[pyfunction]
#[pyo3(name = "_read_log")]
#[allow(clippy::type_complexity)]
pub fn read_log<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>, Option<String>)> {
    let log = crate::errors::detached(py, move || chaindyn_cli::read::read_log(&path))?.map_err(PyValueError::new_err)?;
    let topics = PyDict::new(py);
    let mut text = log.text;
    for (topic, fields) in &log.topics {
        let d = PyDict::new(py);
        let strings = text.remove(topic).unwrap_or_default();
        let mut names: Vec<&String> = fields.keys().chain(strings.keys()).collect();
        names.sort();
        for name in names {
            let what = format!("read_log: {topic} {name}");
            if let Some(col) = fields.get(name) {
                let rows = if col.width == 0 { 0 } else { col.data.len() / col.width };
                let a = crate::convert::try_array::<f64, _>(py, &what, [col.data.len()], col.data.iter().copied())?;
                if col.width == 1 {
                    d.set_item(name, a)?;
                } else {
                    d.set_item(name, a.reshape([rows, col.width])?)?;
                }
            } else if let Some(col) = strings.get(name) {
                d.set_item(name, text_array(py, &what, col)?)?;
            }
        }
        topics.set_item(topic, d)?;
    }
    let schemas = PyDict::new(py);
    for (topic, s) in &log.schemas {
        schemas.set_item(topic, s)?;
    }
    let metadata = PyDict::new(py);
    for (name, m) in &log.metadata {
        let d = PyDict::new(py);
        for (k, v) in m {
            d.set_item(k, v)?;
        }
        metadata.set_item(name, d)?;
    }
    Ok((topics, schemas, metadata, log.recovered))
}

/// Raw runner behind :func:`chaindyn.sweep`: the sweep file ``path`` or the JSON text
/// ``spec_json`` (a ``base`` path relative to ``base_dir``) run on the local cores into
/// ``out``; returns the counts of the rows' statuses and whether it was interrupted.
#[pyfunction]
#[pyo3(name = "_sweep", signature = (path, spec_json, base_dir, out, threads, quiet))]
pub fn sweep<'py>(py: Python<'py>, path: Option<std::path::PathBuf>, spec_json: Option<String>, base_dir: std::path::PathBuf, out: std::path::PathBuf, threads: Option<usize>, quiet: bool) -> PyResult<Bound<'py, PyDict>> {
    use chaindyn_cli::sweep::{run_local, LocalOptions, SweepPlan};
    if threads == Some(0) {
        return Err(PyValueError::new_err("threads: expected at least 1 (or None for every core)"));
    }
    let done = crate::errors::detached(py, move || {
        let plan = match (path, spec_json) {
            (Some(p), None) => SweepPlan::from_file(&p)?,
            (None, Some(j)) => SweepPlan::from_json(&j, &base_dir)?,
            _ => return Err("give a sweep file or a sweep spec".to_string()),
        };
        run_local(&plan, &out, &LocalOptions { threads, quiet, open_log: None, format: &crate::sweep::PYARROW })
    })?
    .map_err(PyValueError::new_err)?;
    let d = PyDict::new(py);
    let c = &done.counts;
    for (k, v) in [("rows", c.rows), ("variants", c.variants), ("ok", c.ok), ("checks", c.checks), ("failed", c.failed), ("diverged", c.diverged), ("limit", c.limit), ("slip", c.slip), ("lost", c.lost), ("resumed", done.resumed)] {
        d.set_item(k, v)?;
    }
    d.set_item("interrupted", done.interrupted)?;
    d.set_item("wall_time", done.wall)?;
    Ok(d)
}
