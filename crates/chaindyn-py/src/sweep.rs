//! The pieces of a sweep for a backend written in Python (`chaindyn.sweep(...,
//! backend="ray")`): `_SweepPlan` (the variants; runs a chunk of them into rows; pickles to
//! the texts it was read from, so that a worker needs no file of the driver) and `_SweepDir`
//! (the output folder: the rows done, the append-only parts, the merge). The local backend
//! (`_sweep`, in `cli`) runs the same `run_chunk`, so both give the same rows.
//!
//! The tables themselves are written and read by [`PYARROW`], which hands the rows to
//! `chaindyn._tables` (pyarrow), not by the command line's Parquet writer and reader: the
//! extension links none of the `parquet` crate (docs/python.md gives the sizes).

use chaindyn_cli::sweep::table::{shown, Cell, Columns, Kind, TableFormat};
use chaindyn_cli::sweep::{count, run_chunk, SweepDir, SweepPlan};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use numpy::IntoPyArray;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// A sweep's variants, validated on request, run chunk by chunk into rows.
#[pyclass(name = "_SweepPlan", module = "chaindyn._chaindyn", frozen)]
pub struct PySweepPlan {
    plan: Arc<SweepPlan>,
}

/// A row as a tuple of int, float, str and bool, in the order of the plan's columns.
fn row_to_py<'py>(py: Python<'py>, row: &[Cell]) -> PyResult<Bound<'py, PyTuple>> {
    let cells: Vec<Bound<'py, PyAny>> = row
        .iter()
        .map(|c| match c {
            Cell::Int(v) => v.into_pyobject(py).map(|o| o.into_any()),
            Cell::Float(v) => v.into_pyobject(py).map(|o| o.into_any()),
            Cell::Str(v) => v.into_pyobject(py).map(|o| o.into_any()),
            Cell::Bool(v) => v.into_pyobject(py).map(|o| o.to_owned().into_any()),
        })
        .collect::<Result<_, _>>()?;
    PyTuple::new(py, cells)
}

/// A row back from its tuple, each cell checked against its column's type.
fn row_from_py(plan: &SweepPlan, row: &Bound<'_, PyAny>, r: usize) -> PyResult<Vec<Cell>> {
    cells_from_py(&plan.columns(), row, r)
}

/// A row of `columns` back from its tuple, each cell checked against its column's type.
fn cells_from_py(columns: &Columns, row: &Bound<'_, PyAny>, r: usize) -> PyResult<Vec<Cell>> {
    let cells: Vec<Bound<'_, PyAny>> = row.try_iter()?.collect::<PyResult<_>>()?;
    if cells.len() != columns.len() {
        return Err(PyValueError::new_err(format!("row {r}: expected {} cells, got {}", columns.len(), cells.len())));
    }
    cells
        .iter()
        .zip(columns)
        .map(|(c, (name, kind))| {
            let bad = |_| PyValueError::new_err(format!("row {r}: column '{name}' expects a {kind:?} cell"));
            Ok(match kind {
                Kind::Int => Cell::Int(c.extract().map_err(bad)?),
                Kind::Float => Cell::Float(c.extract().map_err(bad)?),
                Kind::Str => Cell::Str(c.extract().map_err(bad)?),
                Kind::Bool => Cell::Bool(c.extract().map_err(bad)?),
            })
        })
        .collect()
}

/// A kind's name in `chaindyn._tables` and in `_SweepPlan.columns()`.
fn kind_name(k: Kind) -> &'static str {
    match k {
        Kind::Int => "int",
        Kind::Float => "float",
        Kind::Str => "str",
        Kind::Bool => "bool",
    }
}

/// The sweeps' tables written and read with pyarrow (`chaindyn._tables`): the same Parquet
/// table as the command line's writer gives (its columns, their types and order, one row
/// group, zstd pages), read with the same checks of what the file claims. A Python exception
/// (pyarrow missing, a damaged file) is the one-line error naming the table.
#[derive(Debug)]
pub struct PyArrowTables;

/// The extension's table format.
pub static PYARROW: PyArrowTables = PyArrowTables;

impl PyArrowTables {
    fn call<T>(path: &std::path::Path, f: impl for<'py> FnOnce(Python<'py>, Bound<'py, PyModule>) -> PyResult<T>) -> Result<T, String> {
        Python::attach(|py| {
            let done = py.import("chaindyn._tables").and_then(|m| f(py, m));
            done.map_err(|e| format!("{}: {}", shown(path), chaindyn_cli::scenario::one_line(&e.value(py).to_string())))
        })
    }
}

impl TableFormat for PyArrowTables {
    fn encode(&self, path: &std::path::Path, columns: &Columns, rows: &[Vec<Cell>]) -> Result<Vec<u8>, String> {
        PyArrowTables::call(path, |py, m| {
            let cols: Vec<(&str, &str)> = columns.iter().map(|(n, k)| (n.as_str(), kind_name(*k))).collect();
            let rows = rows.iter().map(|r| row_to_py(py, r)).collect::<PyResult<Vec<_>>>()?;
            m.call_method1("encode", (cols, rows))?.extract::<Vec<u8>>()
        })
    }

    fn read(&self, path: &std::path::Path, columns: Option<&Columns>, max_rows: usize) -> Result<(Columns, Vec<Vec<Cell>>), String> {
        // pyarrow trusts the footer (a damaged one can abort the process): what the file claims
        // is checked first, by the command line's own walk of the footer and the pages.
        chaindyn_cli::sweep::table::check_file(path, max_rows)?;
        PyArrowTables::call(path, |_py, m| {
            let want: Option<Vec<(&str, &str)>> = columns.map(|c| c.iter().map(|(n, k)| (n.as_str(), kind_name(*k))).collect());
            let (found, rows): (Vec<(String, String)>, Vec<Bound<'_, PyAny>>) = m.call_method1("read", (path, want, max_rows))?.extract()?;
            let found: Columns = found
                .into_iter()
                .map(|(n, k)| {
                    let kind = match k.as_str() {
                        "int" => Kind::Int,
                        "float" => Kind::Float,
                        "str" => Kind::Str,
                        "bool" => Kind::Bool,
                        other => return Err(PyValueError::new_err(format!("column '{n}': an unknown kind {other:?}"))),
                    };
                    Ok((n, kind))
                })
                .collect::<PyResult<_>>()?;
            let rows = rows.iter().enumerate().map(|(r, row)| cells_from_py(&found, row, r)).collect::<PyResult<_>>()?;
            Ok((found, rows))
        })
    }
}

#[pymethods]
impl PySweepPlan {
    /// The sweep file ``path``, or the JSON text ``spec_json`` whose ``base`` path is relative
    /// to ``base_dir``. ``ValueError`` for a bad sweep (its variants are built by
    /// ``validate``).
    #[staticmethod]
    #[pyo3(signature = (path, spec_json, base_dir))]
    fn load(path: Option<PathBuf>, spec_json: Option<String>, base_dir: PathBuf) -> PyResult<Self> {
        let plan = match (path, spec_json) {
            (Some(p), None) => SweepPlan::from_file(&p),
            (None, Some(j)) => SweepPlan::from_json(&j, &base_dir),
            _ => Err("give a sweep file or a sweep spec".to_string()),
        }
        .map_err(PyValueError::new_err)?;
        Ok(Self { plan: Arc::new(plan) })
    }

    /// The plan from the texts it was read from (what ``__reduce__`` ships).
    #[staticmethod]
    fn _from_texts(text: &str, file: &str, base_text: &str, dir: PathBuf) -> PyResult<Self> {
        let plan = SweepPlan::from_texts(text, file, base_text, &dir).map_err(PyValueError::new_err)?;
        Ok(Self { plan: Arc::new(plan) })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String, String, String, PathBuf))> {
        let p = &slf.get().plan;
        Ok((slf.getattr("_from_texts")?, (p.text.clone(), p.file.clone(), p.base_text.clone(), p.dir().to_path_buf())))
    }

    fn __len__(&self) -> usize {
        self.plan.len()
    }

    /// ``"none"``, ``"failed"`` or ``"all"``: which runs keep their log.
    #[getter]
    fn keep_logs(&self) -> &'static str {
        self.plan.spec.keep_logs.name()
    }

    /// The table's columns as ``(name, kind)``, kind ``"int"``, ``"float"``, ``"str"`` or
    /// ``"bool"``.
    fn columns(&self) -> Vec<(String, &'static str)> {
        self.plan.columns().into_iter().map(|(n, k)| (n, kind_name(k))).collect()
    }

    /// Build every variant on ``threads`` threads (GIL released; at most ``MAX_THREADS``);
    /// ``ValueError`` naming the first bad one, or for too many threads.
    fn validate(&self, py: Python<'_>, threads: usize) -> PyResult<()> {
        let plan = self.plan.clone();
        crate::errors::detached(py, move || plan.validate(threads.max(1)))?.map_err(PyValueError::new_err)
    }

    /// Run the variants ``indices`` one after the other (GIL released) and return their rows
    /// (tuples in the order of ``columns()``); with ``logs``, a folder, their logs are written
    /// there as ``<variant>.mcap`` as the sweep's ``keep_logs`` says; ``OSError`` if a log
    /// cannot be written (it is removed, never left unfinished).
    #[pyo3(signature = (indices, logs=None))]
    fn run_chunk<'py>(&self, py: Python<'py>, indices: Vec<usize>, logs: Option<PathBuf>) -> PyResult<Vec<Bound<'py, PyTuple>>> {
        if let Some(&i) = indices.iter().find(|&&i| i >= self.plan.len()) {
            return Err(PyValueError::new_err(format!("variant {i}: the sweep has {} variants", self.plan.len())));
        }
        let plan = self.plan.clone();
        let rows = crate::errors::detached(py, move || run_chunk(&plan, &indices, logs.as_deref()))?.map_err(pyo3::exceptions::PyOSError::new_err)?;
        rows.iter().map(|r| row_to_py(py, r)).collect()
    }
}

/// A sweep's output folder, opened for one plan.
#[pyclass(name = "_SweepDir", module = "chaindyn._chaindyn", frozen)]
pub struct PySweepDir {
    plan: Arc<SweepPlan>,
    dir: Mutex<SweepDir>,
}

impl PySweepDir {
    fn with<T>(&self, f: impl FnOnce(&mut SweepDir) -> Result<T, String>) -> PyResult<T> {
        let mut d = self.dir.try_lock().map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("the sweep folder is in use by another thread"))?;
        f(&mut d).map_err(PyValueError::new_err)
    }
}

#[pymethods]
impl PySweepDir {
    /// Check ``out`` for ``plan`` (absent, empty, or holding this very sweep) and create or
    /// reopen it, locked for this sweep until ``close()`` (or until the object is freed, or
    /// the process ends); ``ValueError`` otherwise, and for a folder another sweep holds.
    #[staticmethod]
    fn open(out: PathBuf, plan: &PySweepPlan) -> PyResult<Self> {
        let dir = SweepDir::open_with(&out, &plan.plan, &PYARROW).map_err(PyValueError::new_err)?;
        Ok(Self { plan: plan.plan.clone(), dir: Mutex::new(dir) })
    }

    /// Release the folder's lock; the object is not used after.
    fn close(&self) -> PyResult<()> {
        self.with(|d| {
            d.close();
            Ok(())
        })
    }

    /// The variants whose rows are on disk (parts and ``results.parquet``), sorted.
    fn done(&self) -> PyResult<Vec<i64>> {
        let rows = self.with(|d| d.rows())?;
        let mut v: Vec<i64> = rows.iter().map(|r| if let Some(Cell::Int(i)) = r.first() { *i } else { -1 }).collect();
        v.sort_unstable();
        Ok(v)
    }

    /// Append ``rows`` (tuples as ``_SweepPlan.run_chunk`` returns them) as a new part.
    fn append(&self, py: Python<'_>, rows: Vec<Bound<'_, PyAny>>) -> PyResult<()> {
        let rows: Vec<Vec<Cell>> = rows.iter().enumerate().map(|(r, row)| row_from_py(&self.plan, row, r)).collect::<PyResult<_>>()?;
        py.detach(|| self.with(|d| d.append(&rows)))
    }

    /// Merge every row on disk into ``results.parquet`` (sorted by variant), remove the parts,
    /// and return the statuses counted: ``rows``, ``variants``, ``ok``, ``checks``, ``failed``,
    /// ``diverged``, ``limit``, ``slip``.
    fn merge<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rows = py.detach(|| self.with(|d| d.merge()))?;
        let c = count(&self.plan, &rows);
        let d = PyDict::new(py);
        for (k, v) in [("rows", c.rows), ("variants", c.variants), ("ok", c.ok), ("checks", c.checks), ("failed", c.failed), ("diverged", c.diverged), ("limit", c.limit), ("slip", c.slip), ("lost", c.lost)] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }
}

/// A sweep's table (``results.parquet``, or a part) read back: the column names in order and
/// a dict of name → column (int64, float64 or bool arrays of shape ``(rows,)``; a list of str
/// for a string column). Read with pyarrow (``chaindyn._tables``, the ``sweep`` extra), after
/// checking what the file claims; reads the tables that chaindyn, pandas and pyarrow write (a
/// null float is NaN). ``ValueError`` for a file that is not such a table (damaged, truncated,
/// or claiming more than it holds) and when pyarrow is not installed.
#[pyfunction]
#[pyo3(name = "_read_results")]
pub fn read_results<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(Vec<String>, Bound<'py, PyDict>)> {
    let (columns, rows) = py.detach(|| PYARROW.read(&path, None, chaindyn_cli::sweep::table::MAX_ROWS)).map_err(PyValueError::new_err)?;
    let d = PyDict::new(py);
    for (c, (name, kind)) in columns.iter().enumerate() {
        let cells = rows.iter().map(|r| &r[c]);
        match kind {
            Kind::Int => d.set_item(name, cells.map(|x| if let Cell::Int(v) = x { *v } else { 0 }).collect::<Vec<i64>>().into_pyarray(py))?,
            Kind::Float => d.set_item(name, cells.map(|x| if let Cell::Float(v) = x { *v } else { f64::NAN }).collect::<Vec<f64>>().into_pyarray(py))?,
            Kind::Bool => d.set_item(name, cells.map(|x| matches!(x, Cell::Bool(true))).collect::<Vec<bool>>().into_pyarray(py))?,
            Kind::Str => d.set_item(name, PyList::new(py, cells.map(|x| if let Cell::Str(v) = x { v.as_str() } else { "" }))?)?,
        }
    }
    Ok((columns.into_iter().map(|(n, _)| n).collect(), d))
}
