//! The inverse-kinematics bindings' shared pieces: the options from keyword arguments and the
//! mapping of the core's `IkError` and `GraspError` (`Arm.inverse_kinematics`,
//! `DualArm.grasp`).

use crate::errors::{dynamics_message, IntoPyErr};
use crate::convert::out_vector;
use chaindyn::kinematics::IkOptions;
use chaindyn::{GraspError, IkError};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The core options from the keyword arguments (ValueError for a bad value).
pub fn options(tol: f64, max_iterations: i64, restarts: i64) -> PyResult<IkOptions> {
    if !(tol.is_finite() && tol > 0.0) {
        return Err(PyValueError::new_err(format!("tol: expected a finite value > 0, got {tol}")));
    }
    if max_iterations < 1 {
        return Err(PyValueError::new_err(format!("max_iterations: expected a value ≥ 1, got {max_iterations}")));
    }
    if restarts < 0 {
        return Err(PyValueError::new_err(format!("restarts: expected a value ≥ 0, got {restarts}")));
    }
    Ok(IkOptions { tol, max_iterations: max_iterations as usize, restarts: restarts as usize, ..IkOptions::default() })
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
        IkError::BadTarget { .. } | IkError::SeedLength { .. } | IkError::SeedNotFinite { .. } | IkError::BadOption { .. } => PyValueError::new_err(message),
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
