//! `_defaults()`: the core's defaults of every keyword argument whose default the Python
//! signatures show, by callable and keyword. The signatures take their defaults from the core
//! (`SimOptions::DEFAULT`, …); their text signatures and the stub write them as literals for
//! `help()` and type checkers, and tests/python/test_stubs_docs.py checks those literals
//! against this table.

use chaindyn::control::{self as ctl, internal_force};
use chaindyn::kinematics::IkOptions;
use chaindyn::sim::{ContactSimOptions, SimOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The core's defaults of the keyword arguments, by callable (``"Simulation"``,
/// ``"DualArm.grasp"``, …) and keyword: the values the signatures take when a keyword is
/// left out (and, under ``"force_policy"``, what ``set_force_policy`` takes for an absent
/// figure).
#[pyfunction]
#[pyo3(name = "_defaults")]
pub fn defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    let add = |name: &str, items: &[(&str, Bound<'_, PyAny>)]| -> PyResult<()> {
        let d = PyDict::new(py);
        for (k, v) in items {
            d.set_item(*k, v)?;
        }
        out.set_item(name, d)
    };
    let v = |x: &dyn ToPy| x.to(py);
    let s = SimOptions::DEFAULT;
    add("Simulation", &[
        ("dt", v(&s.dt)),
        ("integrator", v(&s.integrator.name())),
        ("torque_limits", v(&s.torque_limits)),
        ("record_every", v(&s.record_every)),
        ("max_closure_error", v(&s.max_closure_error)),
        ("projection_tol", v(&s.projection_tol)),
        ("limits", v(&s.limits.name())),
        ("on_slip", v(&s.on_slip.name())),
        ("grasp_plant", v(&s.plant.name())),
        ("on_drop", v(&s.on_drop.name())),
    ])?;
    let c = ContactSimOptions::DEFAULT;
    let contact = [
        ("dt", v(&c.dt)),
        ("on_separation", v(&c.on_separation.name())),
        ("project", v(&c.project)),
        ("projection_tol", v(&c.projection_tol)),
        ("projection_iterations", v(&c.projection_iterations)),
        ("integrator", v(&c.integrator.name())),
        ("limits", v(&c.limits.name())),
    ];
    add("ContactSimulation", &contact)?;
    let mut wrist = contact.to_vec();
    wrist.push(("flange_bandwidth", v(&ctl::FlangeGains::DEFAULT_BANDWIDTH)));
    add("ContactSimulation.with_wrist", &wrist)?;
    let ik = IkOptions::DEFAULT;
    let ik = [("tol", v(&ik.tol)), ("max_iterations", v(&ik.max_iterations)), ("restarts", v(&ik.restarts))];
    add("Arm.inverse_kinematics", &ik)?;
    add("DualArm.grasp", &ik)?;
    add("DualArm.project", &[("tol", v(&s.projection_tol)), ("max_iterations", v(&s.initial_projection_iterations))])?;
    add("DualArm", &[("c1", v(&chaindyn::DualArmModel::DEFAULT_C1))])?;
    add("DecoupledController", &[("reduction", v(&ctl::MotionReduction::default().name()))])?;
    add("HybridController", &[("frame", v(&ctl::MotionFrame::default().name()))])?;
    add("DecoupledController.set_force_policy", &[("internal", v(&ctl::InternalForceKind::default().name())), ("load", v(&ctl::LoadDistribution::default().name()))])?;
    // Not signature defaults: what `set_force_policy` takes for an absent keyword, which its
    // docstring states.
    add("force_policy", &[
        ("margin", v(&internal_force::DEFAULT_MARGIN)),
        ("min_margin", v(&internal_force::MIN_MARGIN)),
        ("objective", v(&ctl::ForceObjective::default().name())),
        ("reference_weight", v(&internal_force::DEFAULT_REFERENCE_WEIGHT)),
    ])?;
    Ok(out)
}

/// A value of the table as a Python object.
trait ToPy {
    fn to<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny>;
}

impl ToPy for f64 {
    fn to<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        pyo3::types::PyFloat::new(py, *self).into_any()
    }
}

impl ToPy for usize {
    fn to<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        pyo3::types::PyInt::new(py, *self).into_any()
    }
}

impl ToPy for bool {
    fn to<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        pyo3::types::PyBool::new(py, *self).to_owned().into_any()
    }
}

impl ToPy for &str {
    fn to<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        pyo3::types::PyString::new(py, self).into_any()
    }
}
