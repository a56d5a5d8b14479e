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
