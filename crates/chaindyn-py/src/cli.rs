//! The command line and the log reader: `cli_main` runs `chaindyn …` (the `chaindyn` console
//! command of the Python package), `_read_log` reads an MCAP log back as numeric columns.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Run the command line ``argv`` (including the program name) and return its exit code. The
/// GIL is released while it runs.
#[pyfunction]
pub fn cli_main(py: Python<'_>, argv: Vec<String>) -> PyResult<i32> {
    crate::errors::detached(py, move || chaindyn_cli::main(argv))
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

/// `(topics, schemas, metadata, recovered)`: per topic a dict of field → float64 array of shape
/// `(K,)` or `(K, width)`, `log_time` (s) included; per topic its schema name; per metadata
/// record its string map; for an unfinished log read up to its last complete chunk, why it
/// stopped (else `None`).
#[pyfunction]
#[pyo3(name = "_read_log")]
#[allow(clippy::type_complexity)]
pub fn read_log<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>, Option<String>)> {
    let log = crate::errors::detached(py, move || chaindyn_cli::read::read_log(&path))?.map_err(PyValueError::new_err)?;
    let topics = PyDict::new(py);
    for (topic, fields) in &log.topics {
        let d = PyDict::new(py);
        for (name, col) in fields {
            let a = PyArray1::from_slice(py, &col.data);
            let rows = if col.width == 0 { 0 } else { col.data.len() / col.width };
            if col.width == 1 {
                d.set_item(name, a)?;
            } else {
                d.set_item(name, a.reshape([rows, col.width])?)?;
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
        run_local(&plan, &out, &LocalOptions { threads, quiet, ..Default::default() })
    })?
    .map_err(PyValueError::new_err)?;
    let d = PyDict::new(py);
    let c = &done.counts;
    for (k, v) in [("rows", c.rows), ("variants", c.variants), ("ok", c.ok), ("checks", c.checks), ("failed", c.failed), ("diverged", c.diverged), ("limit", c.limit), ("slip", c.slip), ("resumed", done.resumed)] {
        d.set_item(k, v)?;
    }
    d.set_item("interrupted", done.interrupted)?;
    d.set_item("wall_time", done.wall)?;
    Ok(d)
}
