//! `SimulationRecord.summary()` / `ContactRecord.summary()`: the core's run summaries
//! (`chaindyn::sim::summary`) as dicts with flat keys, units in their names or in the stubs.

use chaindyn::sim::summary::{ClippedJoint, LimitReport, SummaryError};
use chaindyn::sim::{ContactRunSummary, RunSummary};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A summary error (a record that does not fit its model: not reached from a simulation).
pub(crate) fn summary_error(e: SummaryError) -> PyErr {
    PyValueError::new_err(format!("summary: {e}"))
}

/// `{prefix}_steps`, `{prefix}_joint` (column or None), `{prefix}_joint_name` (str or None),
/// `{prefix}_joint_steps`, `{prefix}_excess` (0 without a joint beyond).
fn limits(d: &Bound<'_, PyDict>, prefix: &str, r: &LimitReport) -> PyResult<()> {
    d.set_item(format!("{prefix}_steps"), r.steps)?;
    d.set_item(format!("{prefix}_joint"), r.worst.as_ref().map(|w| w.index))?;
    d.set_item(format!("{prefix}_joint_name"), r.worst.as_ref().map(|w| w.name.clone()))?;
    d.set_item(format!("{prefix}_joint_steps"), r.worst.as_ref().map_or(0, |w| w.steps))?;
    d.set_item(format!("{prefix}_excess"), r.worst.as_ref().map_or(0.0, |w| w.excess))?;
    Ok(())
}

fn clipped(d: &Bound<'_, PyDict>, c: &Option<ClippedJoint>) -> PyResult<()> {
    d.set_item("saturated_joint", c.as_ref().map(|c| c.index))?;
    d.set_item("saturated_joint_name", c.as_ref().map(|c| c.name.clone()))?;
    d.set_item("saturated_joint_steps", c.as_ref().map_or(0, |c| c.steps))?;
    Ok(())
}

/// The dict of a closed-chain summary.
pub(crate) fn run_summary<'py>(py: Python<'py>, s: &RunSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("steps", s.steps)?;
    for (k, v) in [
        ("final_time_s", s.final_time_s),
        ("max_pose_error_m", s.max_pose_error_m),
        ("rms_pose_error_m", s.rms_pose_error_m),
        ("final_pose_error_m", s.final_pose_error_m),
        ("max_orientation_error_deg", s.max_orientation_error_deg),
        ("rms_orientation_error_deg", s.rms_orientation_error_deg),
        ("final_orientation_error_deg", s.final_orientation_error_deg),
        ("max_eps_force_error_n", s.max_eps_force_error_n),
        ("rms_eps_force_error_n", s.rms_eps_force_error_n),
        ("final_eps_force_error_n", s.final_eps_force_error_n),
        ("max_eps_moment_error_nm", s.max_eps_moment_error_nm),
        ("rms_eps_moment_error_nm", s.rms_eps_moment_error_nm),
        ("final_eps_moment_error_nm", s.final_eps_moment_error_nm),
        ("max_eps_ref_force_n", s.max_eps_ref_force_n),
        ("max_closure_error_m", s.max_closure_error_m),
        ("max_closure_error_rad", s.max_closure_error_rad),
    ] {
        d.set_item(k, v)?;
    }
    d.set_item("saturated_steps", s.saturated_steps)?;
    clipped(&d, &s.saturated_joint)?;
    limits(&d, "position_limit", &s.position_limit)?;
    limits(&d, "velocity_limit", &s.velocity_limit)?;
    for (i, g) in s.grasps.iter().enumerate() {
        let key = |k: &str| format!("grasp{}_{k}", i + 1);
        d.set_item(key("contact"), g.contact)?;
        d.set_item(key("min_margin"), g.min_margin)?;
        d.set_item(key("min_margin_time_s"), g.min_margin_time_s)?;
        d.set_item(key("min_margin_binding"), g.min_margin_binding.name())?;
        d.set_item(key("slip_steps"), g.slip_steps)?;
        d.set_item(key("first_slip_s"), g.first_slip_s)?;
        d.set_item(key("first_slip_binding"), g.first_slip_binding.name())?;
    }
    Ok(d)
}

/// The dict of a contact summary.
pub(crate) fn contact_summary<'py>(py: Python<'py>, s: &ContactRunSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("steps", s.steps)?;
    for (k, v) in [
        ("final_time_s", s.final_time_s),
        ("max_motion_error", s.max_motion_error),
        ("rms_motion_error", s.rms_motion_error),
        ("final_motion_error", s.final_motion_error),
        ("max_force_error", s.max_force_error),
        ("rms_force_error", s.rms_force_error),
        ("final_force_error", s.final_force_error),
        ("max_force_ref", s.max_force_ref),
        ("max_drift", s.max_drift),
    ] {
        d.set_item(k, v)?;
    }
    d.set_item("separated_steps", s.separated_steps)?;
    d.set_item("tipped_steps", s.tipped_steps)?;
    d.set_item("first_separation_s", s.first_separation_s)?;
    limits(&d, "position_limit", &s.position_limit)?;
    limits(&d, "velocity_limit", &s.velocity_limit)?;
    Ok(d)
}
