//! `chaindyn.Simulation`: the controlled two-arm closed chain in time (the core `sim` module,
//! MODEL.md §7), and `SimulationRecord`, its record as numpy arrays.
//!
//! The simulation owns a copy of the controller it was given (the core's `Simulation<C>` owns
//! `C`); `Simulation.controller` reads and replaces that copy. A run releases the GIL.

use crate::control::{DecoupledController, ZeroTorque};
use crate::convert::{non_negative, out_vector, positive, vector};
use crate::dual_arm::DualArm;
use crate::errors::{detached, guard, simulation_error};
use chaindyn::ClosedChainError;
use chaindyn::control::DecoupledController as CoreDecoupled;
use chaindyn::sim::{self, Controller, Integrator, Record, SimOptions};
use chaindyn::Vec6;
use nalgebra::DVector;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

type Arr1 = Py<PyArray1<f64>>;
type Arr2 = Py<PyArray2<f64>>;

/// The controllers a Python simulation can run: a dispatch to the core's, nothing more.
/// (One per simulation, so the size difference of the variants does not matter.)
#[allow(clippy::large_enum_variant)]
pub(crate) enum Ctrl {
    Decoupled(CoreDecoupled),
    Zero(sim::ZeroTorque),
}

impl Controller for Ctrl {
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        match self {
            Ctrl::Decoupled(c) => Controller::torque(c, t, q, qd, sensors),
            Ctrl::Zero(c) => c.torque(t, q, qd, sensors),
        }
    }
    fn c1(&self, t: f64) -> Option<f64> {
        match self {
            Ctrl::Decoupled(c) => Controller::c1(c, t),
            Ctrl::Zero(c) => c.c1(t),
        }
    }
    fn report(&self) -> (Vec6, Vec6) {
        match self {
            Ctrl::Decoupled(c) => c.report(),
            Ctrl::Zero(c) => c.report(),
        }
    }
}

/// A copy of a Python controller for a simulation of `dof` joints, and its q0 (if it has one).
fn controller_arg(obj: &Bound<'_, PyAny>, dof: usize) -> PyResult<(Ctrl, Option<Vec<f64>>)> {
    let (ctrl, q0, n) = if let Ok(c) = obj.cast::<DecoupledController>() {
        let c = c.borrow();
        (Ctrl::Decoupled(c.inner.clone()), Some(c.q0.clone()), c.inner.model().dof())
    } else if let Ok(z) = obj.cast::<ZeroTorque>() {
        let n = z.get().dof;
        (Ctrl::Zero(sim::ZeroTorque::new(n)), None, n)
    } else {
        return Err(PyTypeError::new_err("controller: expected a chaindyn.DecoupledController or a chaindyn.ZeroTorque"));
    };
    if n != dof {
        return Err(PyValueError::new_err(format!("controller: it drives {n} joints, the plant has {dof}")));
    }
    Ok((ctrl, q0))
}

// --- the record -------------------------------------------------------------------------

/// What a simulation recorded, one row per recorded step (K rows). Frozen; world
/// coordinates, 6-vectors [linear; angular].
#[pyclass(module = "chaindyn", frozen)]
pub struct SimulationRecord {
    #[pyo3(get)]
    dof: usize,
    #[pyo3(get)]
    t: Arr1,
    #[pyo3(get)]
    q: Arr2,
    #[pyo3(get)]
    qd: Arr2,
    #[pyo3(get)]
    tau: Arr2,
    #[pyo3(get)]
    object_pose: Py<PyArray3<f64>>,
    #[pyo3(get)]
    object_twist: Arr2,
    #[pyo3(get)]
    eps: Arr2,
    #[pyo3(get)]
    eps_ref: Arr2,
    #[pyo3(get)]
    f1: Arr2,
    #[pyo3(get)]
    f2: Arr2,
    #[pyo3(get)]
    y: Arr2,
    #[pyo3(get)]
    c1: Arr1,
    #[pyo3(get)]
    closure_error: Arr2,
    #[pyo3(get)]
    energy: Arr1,
    #[pyo3(get)]
    pose_error: Arr2,
    #[pyo3(get)]
    saturated: Py<PyArray1<i64>>,
}

const CHANNELS: [&str; 16] = [
    "t", "q", "qd", "tau", "object_pose", "object_twist", "eps", "eps_ref", "f1", "f2", "y", "c1",
    "closure_error", "energy", "pose_error", "saturated",
];

impl SimulationRecord {
    pub(crate) fn from_core(py: Python<'_>, r: &Record) -> PyResult<Self> {
        let k = r.len();
        let rows = |v: &[f64], w: usize| -> PyResult<Arr2> { Ok(PyArray1::from_slice(py, v).reshape([k, w])?.unbind()) };
        let col = |v: &[f64]| out_vector(py, v).unbind();
        Ok(SimulationRecord {
            dof: r.dof,
            t: col(&r.t),
            q: rows(&r.q, r.dof)?,
            qd: rows(&r.qd, r.dof)?,
            tau: rows(&r.tau, r.dof)?,
            object_pose: PyArray1::from_slice(py, &r.object_pose).reshape([k, 4, 4])?.unbind(),
            object_twist: rows(&r.object_twist, 6)?,
            eps: rows(&r.eps, 6)?,
            eps_ref: rows(&r.eps_ref, 6)?,
            f1: rows(&r.f1, 6)?,
            f2: rows(&r.f2, 6)?,
            y: rows(&r.y, 6)?,
            c1: col(&r.c1),
            closure_error: rows(&r.closure_error, 6)?,
            energy: col(&r.energy),
            pose_error: rows(&r.pose_error, 6)?,
            saturated: PyArray1::from_iter(py, r.saturated.iter().map(|&s| i64::from(s))).unbind(),
        })
    }
}

#[pymethods]
impl SimulationRecord {
    /// K, the number of recorded steps.
    fn __len__(&self, py: Python<'_>) -> usize {
        self.t.bind(py).shape()[0]
    }

    /// Every channel by name (the arrays themselves, not copies).
    fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(slf.py());
        for name in CHANNELS {
            d.set_item(name, slf.getattr(name)?)?;
        }
        Ok(d)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let t = self.t.bind(py).to_vec()?;
        let span = match (t.first(), t.last()) {
            (Some(a), Some(b)) => format!(", t=[{a:.4}, {b:.4}]"),
            _ => String::new(),
        };
        Ok(format!("SimulationRecord(steps={}, dof={}{span})", t.len(), self.dof))
    }
}

// --- the simulation ---------------------------------------------------------------------

/// Two arms holding an object (the plant, its true model), driven by a controller, integrated
/// at a fixed step with projection onto the closed chain after every step.
#[pyclass(module = "chaindyn")]
pub struct Simulation {
    inner: sim::Simulation<Ctrl>,
    /// q0 of the simulation's decoupled controller, for the `controller` getter.
    ctrl_q0: Option<Vec<f64>>,
}

impl Simulation {
    fn record_object<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, SimulationRecord>> {
        Bound::new(py, SimulationRecord::from_core(py, self.inner.record())?)
    }
}

#[pymethods]
impl Simulation {
    #[new]
    #[pyo3(signature = (plant, controller, dt=1e-3, integrator="rk4", q0=None, qd0=None, damping=None, torque_limits=true, record_every=1, max_closure_error=1e-3, projection_tol=1e-12))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        plant: PyRef<'_, DualArm>,
        controller: &Bound<'_, PyAny>,
        dt: f64,
        integrator: &str,
        q0: Option<&Bound<'_, PyAny>>,
        qd0: Option<&Bound<'_, PyAny>>,
        damping: Option<&Bound<'_, PyAny>>,
        torque_limits: bool,
        record_every: i64,
        max_closure_error: f64,
        projection_tol: f64,
    ) -> PyResult<Self> {
        let model = plant.model().clone();
        let n = model.dof();
        let (ctrl, ctrl_q0) = controller_arg(controller, n)?;
        let integrator = match integrator {
            "rk4" => Integrator::Rk4,
            "euler" => Integrator::SemiImplicitEuler,
            other => return Err(PyValueError::new_err(format!("integrator: expected 'rk4' or 'euler', got '{other}'"))),
        };
        if record_every < 1 {
            return Err(PyValueError::new_err(format!("record_every: expected a value ≥ 1, got {record_every}")));
        }
        let damping = damping.map(|d| vector(d, "damping", n)).transpose()?;
        if let Some(i) = damping.as_ref().and_then(|d| d.iter().position(|&x| x < 0.0)) {
            return Err(PyValueError::new_err(format!("damping: expected values ≥ 0, got {} at index {i}", damping.as_ref().unwrap()[i])));
        }
        let options = SimOptions {
            dt: positive(dt, "dt")?,
            integrator,
            damping,
            torque_limits,
            projection_tol: positive(projection_tol, "projection_tol")?,
            max_closure_error: positive(max_closure_error, "max_closure_error")?,
            record_every: record_every as usize,
        };
        let q0 = match (q0, &ctrl_q0) {
            (Some(q), _) => vector(q, "q0", n)?,
            (None, Some(q)) => q.clone(),
            (None, None) => return Err(PyValueError::new_err("q0: required with a ZeroTorque controller (it has no q0)")),
        };
        let qd0 = match qd0 {
            Some(v) => vector(v, "qd0", n)?,
            None => vec![0.0; n],
        };
        let inner = guard(py, || sim::Simulation::new(model, ctrl, options, &q0, &qd0))?;
        Ok(Simulation { inner, ctrl_q0 })
    }

    /// Run for `duration` seconds (round(duration / dt) steps) with the GIL released; returns
    /// the whole record so far. Raises SimulationError (with `.record`) if the run diverges.
    fn run<'py>(&mut self, py: Python<'py>, duration: f64) -> PyResult<Bound<'py, SimulationRecord>> {
        let duration = non_negative(duration, "duration")?;
        let sim = &mut self.inner;
        let result = detached(py, || sim.run(duration))?;
        let record = self.record_object(py)?;
        match result {
            Ok(()) => Ok(record),
            Err(e) => Err(simulation_error(py, e, record.into_any())),
        }
    }

    /// One step of dt. Raises SimulationError (with `.record`) if it diverges.
    fn step(&mut self, py: Python<'_>) -> PyResult<()> {
        let sim = &mut self.inner;
        match detached(py, || sim.step())? {
            Ok(()) => Ok(()),
            Err(e) => {
                let record = self.record_object(py)?;
                Err(simulation_error(py, e, record.into_any()))
            }
        }
    }

    /// Simulated time (s).
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    /// Current joint positions (N12,).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        out_vector(py, self.inner.q())
    }

    /// Current joint velocities (N12,).
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        out_vector(py, self.inner.qd())
    }

    /// The record so far (a new SimulationRecord, copied from the simulation's).
    #[getter]
    fn record<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, SimulationRecord>> {
        self.record_object(py)
    }

    /// A copy of the simulation's own controller (its integral state, last diagnostics, ...).
    /// Setting it installs a copy of the given controller (same number of joints) from the
    /// next step on.
    #[getter]
    fn controller(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        match &self.inner.controller {
            Ctrl::Decoupled(c) => {
                let q0 = self.ctrl_q0.clone().unwrap_or_default();
                Ok(Py::new(py, DecoupledController { inner: c.clone(), q0 })?.into_any())
            }
            Ctrl::Zero(z) => Ok(Py::new(py, ZeroTorque { dof: z.0.len() })?.into_any()),
        }
    }
    #[setter]
    fn set_controller(&mut self, controller: &Bound<'_, PyAny>) -> PyResult<()> {
        let (ctrl, q0) = controller_arg(controller, self.inner.plant().dof())?;
        self.inner.controller = ctrl;
        self.ctrl_q0 = q0;
        Ok(())
    }

    /// The plant's model (a copy).
    #[getter]
    fn plant(&self) -> DualArm {
        DualArm::from_model(self.inner.plant().clone())
    }

    /// The time step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.options.dt
    }

    /// "rk4" or "euler".
    #[getter]
    fn integrator(&self) -> &'static str {
        match self.inner.options.integrator {
            Integrator::Rk4 => "rk4",
            Integrator::SemiImplicitEuler => "euler",
        }
    }

    fn __repr__(&self) -> String {
        let kind = match self.inner.controller {
            Ctrl::Decoupled(_) => "DecoupledController",
            Ctrl::Zero(_) => "ZeroTorque",
        };
        format!(
            "Simulation(time={:.4}, dt={:?}, integrator='{}', controller={kind}, recorded={})",
            self.inner.time(),
            self.inner.options.dt,
            self.integrator(),
            self.inner.record().len()
        )
    }
}
