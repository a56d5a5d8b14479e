//! The exception types and the one place where core errors and panics become Python
//! exceptions.
//!
//! - `ChaindynError(Exception)`: base of every chaindyn error;
//! - `ModelError(ChaindynError, ValueError)`: a URDF or model option that cannot be honoured;
//!   also the closed chain's input errors (object mass or inertia, grasp pose or contact, `c1`, arms with
//!   different gravity, a selection of joints of the wrong length, out of range or repeated, a
//!   B of the wrong shape or non-finite, a choice of pseudovelocities B that does not
//!   complement A*) and the contact model's (a basis, body, option or reference that cannot
//!   be used);
//! - `DynamicsError(ChaindynError)`: a numerical failure at a given state (singular mass
//!   matrix; a rank-deficient A* or `[A*; G]`; a matrix that is not positive definite at the
//!   state, such as D*, Σᵀ D* Σ or Φʳ; a projection that does not converge).
//!
//! The rule: what the caller chose (a model, an option, an argument) that cannot be honoured
//! at any state is a `ModelError`; what goes wrong at the given state is a `DynamicsError`.
//! (A B that does not complement A* is the caller's choice, so a `ModelError`.) Options of a
//! simulation, and a pool of too many threads, are a plain `ValueError`.
//! - `SimulationError(ChaindynError)`: a simulation run that stopped (diverged, or a
//!   closed-chain failure on the way); `.record` holds the record up to the failing step,
//!   `.time` the time the core names, `__cause__` the closed-chain error if there was one.
//!
//! - `SeparationError(SimulationError)`: a contact simulation stopped because the unilateral
//!   contact separates: the robot would have to pull (`.tipping` is `False`, `.force` the
//!   negative force coordinate), or a face contact tips over because its centre of pressure
//!   leaves the face (`.tipping` is `True`, `.force` is `None`, `.center_of_pressure` the
//!   `(x, y)` point in the face's axes, m, set only in this case); always `.record`, `.time`,
//!   `.step`.
//!
//! - `LimitError(SimulationError)`: a run with `limits="stop"` reached a recorded row with a
//!   joint beyond a limit: `.record` (up to and including that row), `.time`, `.step`,
//!   `.arm` (1 or 2; 0 for the robot of a contact simulation), `.joint` (name), `.kind`
//!   ("position", "velocity" or "torque"), `.value`, `.limit`.
//!
//! - `SlipError(SimulationError)`: a closed-chain run with `on_slip="stop"` reached a recorded
//!   row where a grasp's wrench is outside what its contact model can hold (a negative
//!   margin): `.record` (up to and including that row), `.time`, `.step`, `.arm` (1 or 2),
//!   `.margin`, `.binding` ("slip", "tilt", "yaw" or "separation").
//!
//! - `DropError(SimulationError)`: a closed-chain run on the frictional plant
//!   (`grasp_plant="frictional"`) whose object dropped out of the hands: `.record` (up to and
//!   including the last row), `.time` (the run's end), `.step`, `.dropped` (when it dropped, s).
//!
//! An initial state with a joint outside its position limits or beyond its velocity limit is
//! the caller's choice, so a `ModelError`.
//!
//! `ModelError` has two bases, which `create_exception!` cannot express, so the three classes
//! are made with Python's `type(name, bases, namespace)` when the module is initialised.

use chaindyn::batch::{BatchError, PoolError, PoolFailure};
use chaindyn::sim::SimError;
use chaindyn::sim::{ContactSimError, ContactSimOptionsError};
use chaindyn::{ClosedChainError, ContactError, DynamicsError, ModelError, RunLengthError};
use pyo3::exceptions::{PyException, PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use std::any::Any;
use std::convert::Infallible;
use std::num::NonZeroUsize;
use std::panic::{catch_unwind, AssertUnwindSafe};

static CHAINDYN_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static MODEL_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static DYNAMICS_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static SIMULATION_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static SEPARATION_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static LIMIT_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static SLIP_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static DROP_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// A class `name(*bases)` of module `chaindyn` with docstring `doc` (the text of the type
/// stubs, which `tests/python/test_stubs_docs.py` compares). The attributes an exception
/// carries (`record`, `time`, ...) are set on the instance where it is raised, and are not
/// class attributes: a class-level `None` would contradict their types in the stubs.
fn new_class<'py>(py: Python<'py>, name: &str, bases: Bound<'py, PyTuple>, doc: &str) -> PyResult<Py<PyType>> {
    let ns = PyDict::new(py);
    ns.set_item("__module__", "chaindyn")?;
    ns.set_item("__doc__", doc)?;
    let ty = py.get_type::<PyType>().call1((name, bases, ns))?;
    Ok(ty.cast_into::<PyType>()?.unbind())
}

/// Create the exception classes and add them to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let base = CHAINDYN_ERROR.get_or_try_init(py, || {
        new_class(py, "ChaindynError", PyTuple::new(py, [py.get_type::<PyException>()])?,
                  "Base class of every error raised by chaindyn.")
    })?;
    let model = MODEL_ERROR.get_or_try_init(py, || {
        let bases = PyTuple::new(py, [base.bind(py).clone(), py.get_type::<PyValueError>()])?;
        new_class(py, "ModelError", bases,
                  "A URDF or a model option that cannot be honoured: unreadable file, unknown link or\n\
                   joint, non-physical inertia (negative mass, inertia not positive semi-definite or\n\
                   breaking the triangle inequality), floating/planar joint in the chain, tip not below the\n\
                   base, a movable joint hanging from the chain that is not locked, a singular mass matrix\n\
                   (massless chain). The message names the offending element.\n\
                   \n\
                   Also every closed-chain input the core rejects: object mass not positive, object inertia\n\
                   asymmetric / not positive definite / breaking the triangle inequality, a grasp pose that\n\
                   is not a rigid transform, c1 outside [0, 1], arms under different gravity, a joint\n\
                   selection of the wrong size or with repeated / out-of-range indices, pseudovelocities B\n\
                   with T = [A*; B] singular.")
    })?;
    let dynamics = DYNAMICS_ERROR.get_or_try_init(py, || {
        new_class(py, "DynamicsError", PyTuple::new(py, [base.bind(py).clone()])?,
                  "A numerical failure at a given state: a mass matrix that is not positive definite; for\n\
                   a ``DualArm``, a constraint matrix A* of rank < 6 (the message names the rank; both arms\n\
                   singular in a common direction), an ``[A*; G]`` of rank < 12 for the object-twist\n\
                   pseudovelocities (an arm singular), a matrix of the state that is not positive definite\n\
                   (D*, or the reduced Σᵀ D* Σ of an ill-conditioned B), or a projection onto the closed\n\
                   chain that does not converge (the message gives the closure error and the iterations); a\n\
                   result that is not finite (the message names the quantity, e.g.\n\
                   ``\"qdd: the result is not finite ...\"``).\n\
                   \n\
                   When inverse kinematics (``Arm.inverse_kinematics``, ``DualArm.grasp``) finds nothing, the\n\
                   exception has the attributes arm (str, the arm's name), position_error (m) and\n\
                   orientation_error (rad) of the best attempt, runs (int, the attempts made), best (the\n\
                   best q found) and arm_index (``DualArm.grasp``: 0 or 1; None for one arm). In a batch,\n\
                   the attribute row (int) names the failing row.")
    })?;
    let simulation = SIMULATION_ERROR.get_or_try_init(py, || {
        new_class(py, "SimulationError", PyTuple::new(py, [base.bind(py).clone()])?,
                  "A simulation run that stopped (``Simulation.run`` / ``step``): the state became\n\
                   non-finite, the closure error before projection exceeded ``max_closure_error``, or a\n\
                   closed-chain computation failed on the way (A* lost rank, the projection did not\n\
                   converge; then ``__cause__`` is that DynamicsError). The message is the core's and names\n\
                   the time (``\"simulation diverged at t = 0.0100 s: closure error 3.3e0 exceeds 1.0e-3\"``).\n\
                   \n\
                   Attributes: record, everything recorded up to (and including) the failing step (a\n\
                   SimulationRecord from a closed-chain ``Simulation``, a ContactRecord from a\n\
                   ``ContactSimulation``); time (float, s), the time the core names; index (int), from\n\
                   ``Simulation.run_batch`` / ``run_simulations`` only, which run stopped (the message then\n\
                   starts with ``\"run i: \"``).")
    })?;
    let separation = SEPARATION_ERROR.get_or_try_init(py, || {
        new_class(py, "SeparationError", PyTuple::new(py, [simulation.bind(py).clone()])?,
                  "A contact simulation stopped because the unilateral contact separates: the f₂ᶜ\n\
                   coordinate that must stay ≥ 0 (the normal force) became negative, so the robot would have\n\
                   to pull on the surface, or a face with half-extents tips over (its centre of pressure\n\
                   leaves the face). The message names the time and the step.\n\
                   \n\
                   Attributes: record (ContactRecord up to and including that step), time (float, s),\n\
                   step (int), force (float, the negative force coordinate; None when tipping), tipping\n\
                   (bool), center_of_pressure ((x, y) in the face's axes, m; None unless tipping). Raised\n\
                   outside a run (a contact computation on its own), it carries none of these attributes.")
    })?;
    let limit = LIMIT_ERROR.get_or_try_init(py, || {
        new_class(py, "LimitError", PyTuple::new(py, [simulation.bind(py).clone()])?,
                  "A simulation run with limits=\"stop\" ended at the first recorded row with a joint\n\
                   beyond a limit (position outside [lower, upper], |q̇| beyond the velocity limit, or the\n\
                   commanded torque clipped to the effort limit). The message names the time, step, arm,\n\
                   joint, value and limit. Attributes: record (up to and including that row), time (float),\n\
                   step (int), arm (1 or 2; 0 for a contact simulation's robot), joint (str), kind\n\
                   (\"position\", \"velocity\" or \"torque\"), value (float), limit (float).")
    })?;
    let slip = SLIP_ERROR.get_or_try_init(py, || {
        new_class(py, "SlipError", PyTuple::new(py, [simulation.bind(py).clone()])?,
                  "A closed-chain simulation run with on_slip=\"stop\" ended at the first recorded row where\n\
                   a grasp cannot hold the wrench its tool exerts (its margin against the grasp's contact\n\
                   model is below 0). The message names the time, step, arm, margin and what binds.\n\
                   Attributes: record (up to and including that row), time (float), step (int), arm (1 or\n\
                   2; 1 when both grasps are lost at that row), margin (float, in [-1, 0)), binding\n\
                   (\"slip\", \"tilt\", \"yaw\" or \"separation\").")
    })?;
    m.add("ChaindynError", base.clone_ref(py))?;
    m.add("ModelError", model.clone_ref(py))?;
    m.add("DynamicsError", dynamics.clone_ref(py))?;
    m.add("SimulationError", simulation.clone_ref(py))?;
    m.add("SeparationError", separation.clone_ref(py))?;
    m.add("LimitError", limit.clone_ref(py))?;
    m.add("SlipError", slip.clone_ref(py))?;
    let dropped = DROP_ERROR.get_or_try_init(py, || {
        new_class(py, "DropError", PyTuple::new(py, [simulation.bind(py).clone()])?,
                  "A closed-chain simulation on the frictional plant (grasp_plant=\"frictional\") ended because\n\
                   its object dropped out of the hands (every contact open by more than 1 mm, or a grasp frame\n\
                   moved more than 0.1 m in its tool since t = 0): at that row with on_drop=\"stop\", 0.5 s of\n\
                   fall later with on_drop=\"continue\". Attributes: record (up to and including the last row),\n\
                   time (float, the run's end), step (int), dropped (float, when it dropped).")
    })?;
    m.add("DropError", dropped.clone_ref(py))?;
    Ok(())
}

fn raise(py: Python<'_>, cell: &PyOnceLock<Py<PyType>>, message: String) -> PyErr {
    match cell.get(py) {
        Some(ty) => PyErr::from_type(ty.bind(py).clone(), message),
        None => PyException::new_err(message), // unreachable once the module is initialised
    }
}

/// The core's model error as `chaindyn.ModelError`, with the core's message.
pub fn model_error(py: Python<'_>, e: ModelError) -> PyErr {
    raise(py, &MODEL_ERROR, e.to_string())
}

/// The core's dynamics error as `chaindyn.DynamicsError`, with the core's message.
pub fn dynamics_error(py: Python<'_>, e: DynamicsError) -> PyErr {
    raise(py, &DYNAMICS_ERROR, e.to_string())
}

/// A `chaindyn.DynamicsError` with a message of the bindings' own (a result that is not
/// finite).
pub fn dynamics_message(py: Python<'_>, message: String) -> PyErr {
    raise(py, &DYNAMICS_ERROR, message)
}

/// Errors the core can return, mapped to their Python exception.
pub trait IntoPyErr {
    fn into_py_err(self, py: Python<'_>) -> PyErr;
}

impl IntoPyErr for ModelError {
    fn into_py_err(self, py: Python<'_>) -> PyErr {
        model_error(py, self)
    }
}

impl IntoPyErr for DynamicsError {
    fn into_py_err(self, py: Python<'_>) -> PyErr {
        dynamics_error(py, self)
    }
}

/// Closed-chain errors: a bad description or argument is a `ModelError` (a `ValueError`); a
/// failure at the given state is a `DynamicsError`.
impl IntoPyErr for ClosedChainError {
    fn into_py_err(self, py: Python<'_>) -> PyErr {
        use ClosedChainError as E;
        match self {
            E::RankDeficient { .. } | E::RankDeficientRows { .. } | E::Arm { .. } | E::ProjectionFailed { .. } | E::NotSpd { .. } | E::ObjectTwistRank { .. } | E::NoClosureWithinLimits { .. } => {
                raise(py, &DYNAMICS_ERROR, self.to_string())
            }
            E::ObjectMass { .. }
            | E::BoxSide { .. }
            | E::BoxInertia { .. }
            | E::ObjectInertiaNotSpd { .. }
            | E::ObjectInertiaNotFinite
            | E::ObjectInertiaAsymmetric { .. }
            | E::ObjectTriangleInequality { .. }
            | E::GraspPose { .. }
            | E::GraspContact { .. }
            | E::LoadDistribution { .. }
            | E::TooFewJoints { .. }
            | E::TooFewArms { .. }
            | E::SharesLength { .. }
            | E::ArmIndex { .. }
            | E::Share { .. }
            | E::ShareSum { .. }
            | E::GraspCount { .. }
            | E::TooFewGrasps { .. }
            | E::ContactCount { .. }
            | E::GravityMismatchArm { .. }
            | E::TooFewJointsArms { .. }
            | E::NeedsTwoArms { .. }
            | E::NoDerivatives { .. }
            | E::GravityMismatch { .. }
            | E::SelectionLength { .. }
            | E::SelectionOutOfRange { .. }
            | E::SelectionRepeated { .. }
            | E::ObjectTwistTooFewJoints { .. }
            | E::BShape { .. }
            | E::BDotQdLength { .. }
            | E::BNotFinite
            | E::TSingular { .. }
            | E::ScheduleEnded { .. } => raise(py, &MODEL_ERROR, self.to_string()),
        }
    }
}

/// A simulation that cannot be set up: a bad option is a `ValueError` (the binding checks the
/// options first, so this is a fallback), an initial state that cannot be closed is the
/// closed-chain error.
impl IntoPyErr for SimError {
    fn into_py_err(self, py: Python<'_>) -> PyErr {
        match self {
            SimError::OutsideLimits { .. } => raise(py, &MODEL_ERROR, self.to_string()),
            SimError::Options(_) => PyValueError::new_err(self.to_string()),
            SimError::ClosedChain { source, .. } => source.into_py_err(py),
            SimError::Diverged { .. } | SimError::Frictional { .. } => raise(py, &SIMULATION_ERROR, self.to_string()),
            SimError::Dropped { dropped, time, step } => drop_error(py, self.to_string(), dropped, time, step, None),
            SimError::Limit { ref violation, time, step } => limit_error(py, self.to_string(), violation, time, step, None),
            SimError::Slip { time, step, arm, margin, binding } => slip_error(py, self.to_string(), time, step, arm, margin, binding.name(), None),
            SimError::RunLength(e) => run_length_error(e),
        }
    }
}

/// A run that stopped: `chaindyn.SimulationError` with the core's message (which names the
/// time), `.record` and `.time`; a closed-chain failure on the way becomes its `__cause__`.
pub fn simulation_error(py: Python<'_>, e: SimError, record: Bound<'_, PyAny>) -> PyErr {
    let time = match &e {
        SimError::Diverged { time, .. } | SimError::ClosedChain { time, .. } | SimError::Frictional { time, .. } => *time,
        SimError::Dropped { dropped, time, step } => return drop_error(py, e.to_string(), *dropped, *time, *step, Some(record)),
        SimError::Limit { violation, time, step } => return limit_error(py, e.to_string(), violation, *time, *step, Some(record)),
        SimError::Slip { time, step, arm, margin, binding } => return slip_error(py, e.to_string(), *time, *step, *arm, *margin, binding.name(), Some(record)),
        SimError::Options(_) | SimError::OutsideLimits { .. } | SimError::RunLength(_) => return e.into_py_err(py),
    };
    let err = raise(py, &SIMULATION_ERROR, e.to_string());
    let value = err.value(py);
    let attached = value.setattr("record", record).and(value.setattr("time", time));
    if attached.is_ok() {
        if let SimError::ClosedChain { source, .. } = e {
            err.set_cause(py, Some(source.into_py_err(py)));
        }
    }
    with_attributes(py, err, attached)
}

/// `err` once its attributes are set (`attached`: the result of setting them), else the
/// internal error saying they could not be.
fn with_attributes(py: Python<'_>, err: PyErr, attached: PyResult<()>) -> PyErr {
    match attached {
        Ok(()) => err,
        Err(_) => raise(py, &CHAINDYN_ERROR, "internal error in chaindyn: cannot attach the record".into()),
    }
}

/// Set the attributes every stopped run's exception has: `record` (None if not given),
/// `time` and `step`.
fn set_stop(py: Python<'_>, value: &Bound<'_, PyAny>, record: Option<Bound<'_, PyAny>>, time: f64, step: usize) -> PyResult<()> {
    let record = record.unwrap_or_else(|| py.None().into_bound(py));
    value.setattr("record", record).and(value.setattr("time", time)).and(value.setattr("step", step))
}

/// Contact errors: a bad description or argument (a basis with dependent columns, a T₂ that is
/// not reciprocal, an asymmetric Φʳ, a bad body or option) is a `ModelError` (a `ValueError`);
/// a failure at the given state (Φʳ not positive definite, a singular contact problem, a
/// robot or environment dynamics failure, a projection that does not converge) is a
/// `DynamicsError`; a separation outside a run is a `SeparationError` without a record.
impl IntoPyErr for ContactError {
    fn into_py_err(self, py: Python<'_>) -> PyErr {
        use ContactError as E;
        match self {
            E::NotSpd { .. } | E::FlangeNotSpd { .. } | E::ContactSingular { .. } | E::Robot(_) | E::Environment(_) => {
                raise(py, &DYNAMICS_ERROR, self.to_string())
            }
            E::NotSymmetric { .. }
            | E::SubspaceRankDeficient { .. }
            | E::WrongT2Size { .. }
            | E::NotReciprocal { .. }
            | E::BadUnilateralIndex { .. }
            | E::OptionLength { .. }
            | E::BodyMass { .. }
            | E::BodyInertia
            | E::BadFaceExtent { .. }
            | E::WrongContactKind { .. }
            | E::BadQuaternion { .. }
            | E::NotPositive { .. }
            | E::NotNonNegative { .. }
            | E::Negative { .. }
            | E::NotFinite { .. }
            | E::CircleAxes { .. }
            | E::NotRotation { .. }
            | E::WristMatrix { .. }
            | E::FeedforwardNeedsSurfaceFrame => raise(py, &MODEL_ERROR, self.to_string()),
        }
    }
}

/// Contact simulation errors: the contact model's as above; an option is a `ModelError`; a
/// projection that does not converge is a `DynamicsError`; a separation outside a run is a
/// `SeparationError` without a record.
impl IntoPyErr for ContactSimError {
    fn into_py_err(self, py: Python<'_>) -> PyErr {
        use ContactSimError as E;
        match self {
            E::Contact(e) => e.into_py_err(py),
            E::Options(_) => raise(py, &MODEL_ERROR, self.to_string()),
            E::ProjectionFailed { .. } => raise(py, &DYNAMICS_ERROR, self.to_string()),
            E::Separation { .. } | E::Tipping { .. } => raise(py, &SEPARATION_ERROR, self.to_string()),
            E::OutsideLimits { .. } => raise(py, &MODEL_ERROR, self.to_string()),
            E::Limit { ref violation, time, step } => limit_error(py, self.to_string(), violation, time, step, None),
            E::RunLength(e) => run_length_error(e),
        }
    }
}

/// A contact run that stopped at time `time`: a separation or a tipping-over is a
/// `chaindyn.SeparationError` (`.record`, `.time`, `.step`, `.force`, `.tipping`, and
/// `.center_of_pressure` when tipping); any other contact error is a
/// `chaindyn.SimulationError` (`.record`, `.time`) whose `__cause__` is the mapped error.
pub fn contact_run_error(py: Python<'_>, e: ContactSimError, record: Bound<'_, PyAny>, time: f64) -> PyErr {
    let (err, ok) = match e {
        // Refused before it started: nothing to attach.
        ContactSimError::RunLength(e) => return run_length_error(e),
        ContactSimError::Limit { ref violation, time, step } => return limit_error(py, e.to_string(), violation, time, step, Some(record)),
        ContactSimError::Separation { time, step, force } => {
            let err = raise(py, &SEPARATION_ERROR, e.to_string());
            let v = err.value(py);
            let ok = v.setattr("record", record).and(v.setattr("time", time)).and(v.setattr("step", step)).and(v.setattr("force", force)).and(v.setattr("tipping", false)).and(v.setattr("center_of_pressure", py.None()));
            (err, ok)
        }
        ContactSimError::Tipping { time, step, cop_x, cop_y, .. } => {
            let err = raise(py, &SEPARATION_ERROR, e.to_string());
            let v = err.value(py);
            let ok = v
                .setattr("record", record)
                .and(v.setattr("time", time))
                .and(v.setattr("step", step))
                .and(v.setattr("force", py.None()))
                .and(v.setattr("tipping", true))
                .and(v.setattr("center_of_pressure", (cop_x, cop_y)));
            (err, ok)
        }
        other => {
            let err = raise(py, &SIMULATION_ERROR, format!("contact simulation stopped at t = {time:.6} s: {other}"));
            let v = err.value(py);
            let ok = v.setattr("record", record).and(v.setattr("time", time));
            err.set_cause(py, Some(other.into_py_err(py)));
            (err, ok)
        }
    };
    with_attributes(py, err, ok)
}

/// `chaindyn.LimitError` with `message` and the attributes of the violation (`record` if given).
fn limit_error(py: Python<'_>, message: String, v: &chaindyn::error::JointLimitViolation, time: f64, step: usize, record: Option<Bound<'_, PyAny>>) -> PyErr {
    let err = raise(py, &LIMIT_ERROR, message);
    let value = err.value(py);
    let ok = set_stop(py, value, record, time, step)
        .and(value.setattr("arm", v.arm))
        .and(value.setattr("joint", v.joint.as_str()))
        .and(value.setattr("kind", v.kind.name()))
        .and(value.setattr("value", v.value))
        .and(value.setattr("limit", v.limit));
    with_attributes(py, err, ok)
}

/// `chaindyn.SlipError` with `message` and the attributes of the lost grasp (`record` if given).
#[allow(clippy::too_many_arguments)]
fn slip_error(py: Python<'_>, message: String, time: f64, step: usize, arm: usize, margin: f64, binding: &str, record: Option<Bound<'_, PyAny>>) -> PyErr {
    let err = raise(py, &SLIP_ERROR, message);
    let value = err.value(py);
    let ok = set_stop(py, value, record, time, step).and(value.setattr("arm", arm)).and(value.setattr("margin", margin)).and(value.setattr("binding", binding));
    with_attributes(py, err, ok)
}

/// `chaindyn.DropError` with `message`, when the object dropped and when the run ended
/// (`record` if given).
fn drop_error(py: Python<'_>, message: String, dropped: f64, time: f64, step: usize, record: Option<Bound<'_, PyAny>>) -> PyErr {
    let err = raise(py, &DROP_ERROR, message);
    let value = err.value(py);
    let ok = set_stop(py, value, record, time, step).and(value.setattr("dropped", dropped));
    with_attributes(py, err, ok)
}

/// A run refused for its length: a record that does not fit is a `MemoryError` (naming its
/// rows and bytes), a bad duration or too many steps a `ValueError`.
pub fn run_length_error(e: RunLengthError) -> PyErr {
    match e {
        RunLengthError::RecordTooLarge { .. } | RunLengthError::OutOfMemory { .. } => PyMemoryError::new_err(e.to_string()),
        RunLengthError::Duration { .. } | RunLengthError::TooManySteps { .. } => PyValueError::new_err(e.to_string()),
    }
}

/// `err` with its message prefixed by `{label} {index}: ` and the attribute `{attr}` set to
/// `index` (which row of a batch, which run of a list of simulations).
pub fn indexed(py: Python<'_>, err: PyErr, label: &str, attr: &str, index: usize) -> PyErr {
    let value = err.value(py);
    let message = value.str().map(|s| s.to_string()).unwrap_or_default();
    match value.setattr("args", (format!("{label} {index}: {message}"),)).and(value.setattr(attr, index)) {
        Ok(()) => err,
        Err(_) => raise(py, &CHAINDYN_ERROR, format!("internal error in chaindyn: cannot name {label} {index}")),
    }
}

/// A failed row of a batch: the exception of the row's own error (as the single-state call
/// raises it), its message prefixed by `row {row}: `, with the attribute `row`.
impl<E: IntoPyErr + std::error::Error + 'static> IntoPyErr for BatchError<E> {
    fn into_py_err(self, py: Python<'_>) -> PyErr {
        let row = self.row;
        indexed(py, self.source.into_py_err(py), "row", "row", row)
    }
}

/// A torque schedule that cannot be replayed (lengths, values, step): the caller's arrays, a
/// plain `ValueError`.
impl IntoPyErr for chaindyn::sim::ReplayError {
    fn into_py_err(self, _py: Python<'_>) -> PyErr {
        PyValueError::new_err(self.to_string())
    }
}

impl IntoPyErr for Infallible {
    fn into_py_err(self, _py: Python<'_>) -> PyErr {
        match self {}
    }
}

/// Run a batch with the GIL released, in a pool of `threads` (`None`: the global pool, every
/// core). A panic becomes a `ChaindynError` as in [`guard`], a pool that cannot start a
/// `RuntimeError`; the batch's own error is mapped.
pub fn batch<T: Send, E: IntoPyErr + Send>(py: Python<'_>, threads: Option<NonZeroUsize>, f: impl Send + FnOnce() -> Result<T, E>) -> PyResult<T> {
    match detached(py, || chaindyn::batch::with_threads(threads, f))? {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(e.into_py_err(py)),
        Err(e) => Err(pool_error(e)),
    }
}

/// A thread pool that cannot start: too many threads asked for is a `ValueError` (the
/// bindings check `threads` first, so this is a fallback), a pool the system refuses a
/// `RuntimeError`.
pub fn pool_error(e: PoolError) -> PyErr {
    match e.reason {
        PoolFailure::TooMany { .. } => PyValueError::new_err(e.to_string()),
        PoolFailure::Build { .. } => PyRuntimeError::new_err(e.to_string()),
    }
}

impl IntoPyErr for PyErr {
    fn into_py_err(self, _py: Python<'_>) -> PyErr {
        self
    }
}

/// Run a core call. Arguments are checked before every call, so the core does not panic; if
/// it did anyway (a bug), the panic becomes a `ChaindynError` rather than crossing into Python
/// as `PanicException`.
pub fn guard<T, E: IntoPyErr>(py: Python<'_>, f: impl FnOnce() -> Result<T, E>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(e.into_py_err(py)),
        Err(payload) => Err(panic_error(py, payload)),
    }
}

fn panic_error(py: Python<'_>, payload: Box<dyn Any + Send>) -> PyErr {
    let msg = payload
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| payload.downcast_ref::<&str>().copied())
        .unwrap_or("unknown panic");
    raise(py, &CHAINDYN_ERROR, format!("internal error in chaindyn (please report): {msg}"))
}

/// Run a long core call with the GIL released (other Python threads run meanwhile). A panic
/// becomes a `ChaindynError` as in [`guard`]; the call's own result is returned for the caller
/// to map (a simulation error needs the record).
pub fn detached<T: Send>(py: Python<'_>, f: impl Send + FnOnce() -> T) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(f))).map_err(|payload| panic_error(py, payload))
}

/// [`guard`] for core calls that cannot fail.
pub fn guard_ok<T>(py: Python<'_>, f: impl FnOnce() -> T) -> PyResult<T> {
    guard::<T, PyErr>(py, || Ok(f()))
}

/// A simulation option the core's `SimOptions::check` refused, as a ValueError naming the
/// argument (the keyword of `Simulation`), the rule and the value.
pub fn sim_options_error(e: chaindyn::error::SimOptionsError) -> PyErr {
    use chaindyn::error::SimOptionsError as E;
    PyValueError::new_err(match e {
        E::Dt { dt } => format!("dt: expected a finite value > 0, got {dt}"),
        E::Damping { joint, value } => format!("damping: expected values ≥ 0, got {value} at index {joint}"),
        // The core's own text for the rest (`NotPositive` reads as the argument did before).
        e => e.to_string(),
    })
}

/// A contact-simulation option the core's `ContactSimOptions::check` refused, as a ValueError
/// naming the argument, the rule and the value.
pub fn contact_options_error(e: ContactSimOptionsError) -> PyErr {
    PyValueError::new_err(match e {
        ContactSimOptionsError::NotPositive { what, value } => format!("{what}: expected a finite value > 0, got {value}"),
        e => e.to_string(),
    })
}
