//! The inverse-kinematics bindings' shared pieces: the options from keyword arguments and the
//! mapping of the core's `IkError` and `GraspError` (`Arm.inverse_kinematics`,
//! `DualArm.grasp`).

use crate::errors::{dynamics_message, IntoPyErr};
use crate::convert::{out_vector, Count};
use chaindyn::kinematics::IkOptions;
use chaindyn::{GraspError, IkError};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The core options from the keyword arguments (ValueError for a bad value, naming the
/// argument and its range: `max_iterations` from 1 to `MAX_IK_ITERATIONS`, `restarts` from 0
/// to `MAX_IK_RESTARTS`, the core's bounds).
pub fn options(tol: f64, max_iterations: &Count, restarts: &Count) -> PyResult<IkOptions> {
    use chaindyn::kinematics::{MAX_IK_ITERATIONS, MAX_IK_RESTARTS};
    let max_iterations = max_iterations.within("max_iterations", 1, MAX_IK_ITERATIONS)?;
    let restarts = restarts.within("restarts", 0, MAX_IK_RESTARTS)?;
    let options = IkOptions { tol, max_iterations, restarts, ..IkOptions::default() };
    options.check().map_err(|e| match e {
        // The keyword, the rule and the value, as the other arguments' errors read.
        chaindyn::IkError::BadOption { what, rule, value } => PyValueError::new_err(format!("{what}: expected {rule}, got {value}")),
        e => PyValueError::new_err(e.to_string()),
    })?;
    Ok(options)
}

/// A cancellation hook for the core's inverse kinematics that checks for a pending Python
/// signal (Ctrl-C) at each call: `PyErr_CheckSignals` runs the signal's Python
/// handler, and its exception (KeyboardInterrupt) is kept in `error`, to be raised in place of
/// the core's `Cancelled`. The GIL is held throughout (Python runs handlers only there).
pub struct Interrupt<'py> {
    py: Python<'py>,
    /// The exception a signal handler raised.
    pub error: Option<PyErr>,
}

impl<'py> Interrupt<'py> {
    /// A hook that has seen no signal.
    pub fn new(py: Python<'py>) -> Self {
        Interrupt { py, error: None }
    }

    /// Whether to stop: a signal handler has raised. The check costs a few nanoseconds when
    /// no signal is pending, and the core calls it once per run (at most `max_iterations`
    /// iterations, a few milliseconds).
    pub fn stop(&mut self) -> bool {
        if self.error.is_none() {
            if let Err(e) = self.py.check_signals() {
                self.error = Some(e);
            }
        }
        self.error.is_some()
    }

    /// `result` with a cancellation replaced by the handler's exception.
    pub fn result<T, E: IntoPyErr>(self, result: Result<T, E>) -> PyResult<T> {
        match (result, self.error) {
            (Ok(v), _) => Ok(v),
            (Err(_), Some(e)) => Err(e),
            (Err(e), None) => Err(e.into_py_err(self.py)),
        }
    }
}

/// `DynamicsError` with `.arm`, `.position_error`, `.orientation_error`, `.runs` and `.best`
/// (the best configuration found) for an IK that found nothing; `ValueError` for bad
/// arguments. `arm_index` (grasps) is set as `.arm_index`.
fn ik_error(py: Python<'_>, e: IkError, message: String, arm_index: Option<usize>) -> PyErr {
    match e {
        IkError::NotFound { arm, position_error, orientation_error, runs, best } => {
            let err = dynamics_message(py, message);
            let v = err.value(py);
            let ok = v
                .setattr("arm", arm)
                .and(v.setattr("position_error", position_error))
                .and(v.setattr("orientation_error", orientation_error))
                .and(v.setattr("runs", runs))
                .and(v.setattr("best", out_vector(py, &best)))
                .and(v.setattr("arm_index", arm_index));
            match ok {
                Ok(()) => err,
                Err(e) => e,
            }
        }
        IkError::BadTarget { .. } | IkError::SeedLength { .. } | IkError::SeedNotFinite { .. } | IkError::BadOption { .. } | IkError::OptionTooLarge { .. } => PyValueError::new_err(message),
        // Only raised when the hook said stop, which `Interrupt::result` replaces by the
        // handler's exception; a hook of another kind gets a KeyboardInterrupt.
        IkError::Cancelled { .. } => pyo3::exceptions::PyKeyboardInterrupt::new_err(message),
    }
}

impl IntoPyErr for IkError {
    fn into_py_err(self, py: Python<'_>) -> PyErr {
        let message = self.to_string();
        ik_error(py, self, message, None)
    }
}

impl IntoPyErr for GraspError {
    fn into_py_err(self, py: Python<'_>) -> PyErr {
        let message = self.to_string();
        match self {
            GraspError::Unreachable { arm, source } => ik_error(py, source, message, Some(arm)),
            GraspError::BadObjectPose { .. } | GraspError::SeedLength { .. } => PyValueError::new_err(message),
        }
    }
}
