//! `SimulationRecord.summary()` / `ContactRecord.summary()`: the core's run summaries
//! (`chaindyn::sim::summary`) as dicts with flat keys, units in their names or in the stubs;
//! and both records' `limit_counts()`. Below both simulations' modules (`sim`, `contact::sim`),
//! which take these from here.

use chaindyn::closed_chain::grasp_contact::Binding;
use chaindyn::model::JointKind;
use chaindyn::sim::schema::{FieldInfo, FieldValue, OwnedFieldValue};
use chaindyn::sim::summary::{ClippedJoint, GraspReport, Headroom, JointFigure, LimitReport, SummaryError, WorstJoint};
use chaindyn::sim::{Checks, ContactRunSummary, LimitCounts, RunSummary};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A summary error (a record that does not fit its model: not reached from a simulation).
pub(crate) fn summary_error(e: SummaryError) -> PyErr {
    PyValueError::new_err(format!("summary: {e}"))
}

/// Per-joint counts of the rows of a (K, n) array of limit flags with each flag, as the dict
/// of `limit_counts()` (keys `position`, `velocity`, `torque`).
pub(crate) fn limit_counts<'py>(py: Python<'py>, flags: &Bound<'py, PyArray2<u8>>) -> PyResult<Bound<'py, PyDict>> {
    let n = flags.shape()[1];
    let c = LimitCounts::from_flags(&flags.to_vec()?, n);
    let d = PyDict::new(py);
    for (name, v) in [("position", &c.position), ("velocity", &c.velocity), ("torque", &c.torque)] {
        d.set_item(name, PyArray1::from_iter(py, v.iter().map(|&x| x as i64)))?;
    }
    Ok(d)
}

/// A dict of a summary's flat fields, in the order of its schema (`FIELDS`), `None` for a
/// field without a value.
pub(crate) fn fields_dict<'py>(py: Python<'py>, fields: &[FieldInfo], values: &[OwnedFieldValue]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (f, v) in fields.iter().zip(values) {
        match v.as_value() {
            FieldValue::Int(x) => d.set_item(f.name, x)?,
            FieldValue::Float(x) => d.set_item(f.name, x)?,
            FieldValue::Str(x) => d.set_item(f.name, x)?,
            FieldValue::OptInt(x) => d.set_item(f.name, x)?,
            FieldValue::OptFloat(x) => d.set_item(f.name, x)?,
            FieldValue::OptStr(x) => d.set_item(f.name, x)?,
        }
    }
    Ok(d)
}

/// A summary dict's value under `key`, with its type named in the error.
fn get<'py, T: pyo3::conversion::FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<T> {
    let v = d.get_item(key)?.ok_or_else(|| PyValueError::new_err(format!("format_summary: the summary has no key '{key}' (give the dict of SimulationRecord.summary())")))?;
    v.extract::<T>().map_err(|_| PyValueError::new_err(format!("format_summary: summary['{key}'] has the wrong type ({})", v.get_type().name().map(|n| n.to_string()).unwrap_or_default())))
}

/// A closed-chain summary from the dict of `SimulationRecord.summary()`: the figures the
/// summary's text and its default checks read (the joints' arms, which only warnings name,
/// are not in the dict and are left at arm 1).
fn run_summary_from_dict(d: &Bound<'_, PyDict>) -> PyResult<RunSummary> {
    let f = |k: &str| get::<f64>(d, k);
    let u = |k: &str| get::<usize>(d, k);
    let limit = |prefix: &str| -> PyResult<LimitReport> {
        let name: Option<String> = get(d, &format!("{prefix}_joint_name"))?;
        let index: Option<usize> = get(d, &format!("{prefix}_joint"))?;
        Ok(LimitReport {
            steps: u(&format!("{prefix}_steps"))?,
            worst: match (index, name) {
                (Some(index), Some(name)) => Some(WorstJoint { arm: 0, index, name, kind: JointKind::Revolute, steps: u(&format!("{prefix}_joint_steps"))?, excess: f(&format!("{prefix}_excess"))? }),
                _ => None,
            },
        })
    };
    let binding = |k: &str| -> PyResult<Binding> {
        let name: String = get(d, k)?;
        Binding::ALL.iter().copied().find(|b| b.name() == name).ok_or_else(|| PyValueError::new_err(format!("format_summary: summary['{k}'] = {name:?} is no binding")))
    };
    let grasp = |i: usize| -> PyResult<GraspReport> {
        let key = |k: &str| format!("grasp{i}_{k}");
        let contact: String = get(d, &key("contact"))?;
        let contact = chaindyn::closed_chain::GraspContact::NAMES.into_iter().find(|c| *c == contact).ok_or_else(|| PyValueError::new_err(format!("format_summary: summary['{}'] = {contact:?} is no contact model", key("contact"))))?;
        Ok(GraspReport {
            contact,
            min_margin: f(&key("min_margin"))?,
            min_margin_time_s: get(d, &key("min_margin_time_s"))?,
            min_margin_binding: binding(&key("min_margin_binding"))?,
            slip_steps: u(&key("slip_steps"))?,
            first_slip_s: get(d, &key("first_slip_s"))?,
            first_slip_binding: binding(&key("first_slip_binding"))?,
            final_slip_m: f(&key("final_slip_m"))?,
        })
    };
    let figure = |value: &str, joint: &str, unit: Option<&str>| -> PyResult<Option<JointFigure>> {
        let (v, name): (Option<f64>, Option<String>) = (get(d, value)?, get(d, joint)?);
        let kind = match unit.map(|k| get::<Option<String>>(d, k)).transpose()?.flatten().as_deref() {
            Some("m") => JointKind::Prismatic,
            _ => JointKind::Revolute,
        };
        Ok(v.zip(name).map(|(value, name)| JointFigure { index: 0, name, kind, value }))
    };
    let arm = |i: usize| -> PyResult<Headroom> {
        let k = |x: &str| format!("arm{i}_{x}");
        Ok(Headroom {
            torque_pct: figure(&k("peak_torque_pct"), &k("peak_torque_joint"), None)?,
            velocity_pct: figure(&k("peak_velocity_pct"), &k("peak_velocity_joint"), None)?,
            position_margin: figure(&k("min_position_margin"), &k("min_position_margin_joint"), Some(&k("min_position_margin_unit")))?,
        })
    };
    // Two arms, or as many as the dict has grasp groups (`grasp3_contact`, …).
    let mut arms = 2;
    while d.contains(format!("grasp{}_contact", arms + 1))? {
        arms += 1;
    }
    let steps = u("steps")?;
    let (solved, fallback, violated) = (u("force_policy_solved_steps")?, u("force_policy_fallback_steps")?, u("force_policy_violated_steps")?);
    let saturated_joint = match (get::<Option<usize>>(d, "saturated_joint")?, get::<Option<String>>(d, "saturated_joint_name")?) {
        (Some(index), Some(name)) => Some(ClippedJoint { arm: 0, index, name, steps: u("saturated_joint_steps")? }),
        _ => None,
    };
    Ok(RunSummary {
        steps,
        final_time_s: f("final_time_s")?,
        max_pose_error_m: f("max_pose_error_m")?,
        rms_pose_error_m: f("rms_pose_error_m")?,
        final_pose_error_m: f("final_pose_error_m")?,
        max_orientation_error_deg: f("max_orientation_error_deg")?,
        rms_orientation_error_deg: f("rms_orientation_error_deg")?,
        final_orientation_error_deg: f("final_orientation_error_deg")?,
        max_eps_force_error_n: f("max_eps_force_error_n")?,
        rms_eps_force_error_n: f("rms_eps_force_error_n")?,
        final_eps_force_error_n: f("final_eps_force_error_n")?,
        max_eps_moment_error_nm: f("max_eps_moment_error_nm")?,
        rms_eps_moment_error_nm: f("rms_eps_moment_error_nm")?,
        final_eps_moment_error_nm: f("final_eps_moment_error_nm")?,
        max_eps_ref_force_n: f("max_eps_ref_force_n")?,
        max_closure_error_m: f("max_closure_error_m")?,
        max_closure_error_rad: f("max_closure_error_rad")?,
        saturated_steps: u("saturated_steps")?,
        saturated_joint,
        position_limit: limit("position_limit")?,
        velocity_limit: limit("velocity_limit")?,
        grasps: (1..=arms).map(grasp).collect::<PyResult<_>>()?,
        headroom: (1..=arms).map(arm).collect::<PyResult<_>>()?,
        policy_steps: [steps.saturating_sub(solved + fallback + violated), solved, fallback, violated],
    })
}

/// The summary text ``chaindyn simulate`` prints after its first line (the same function
/// writes both), for the dict of a two-arm ``SimulationRecord.summary()``: one line per topic,
/// each indented by two spaces, the arms named ``arm_names`` (default ``("arm1", "arm2")``),
/// ending with the ``checks:`` line of the default checks (a ``[checks]`` table is the CLI's).
/// ``load_warnings``: a scenario's load warnings, which make the ``scenario_warnings`` check
/// (a list, empty or not, counts it, as the CLI does; None leaves it out). ``reach``: whether
/// the pre-flight reach check passed (``True`` or ``False`` count it, as a scenario run does;
/// None leaves it out). The force policy's line of a non-default policy is the CLI's only. ``ValueError`` for a dict that is not such
/// a summary (a key missing or of the wrong type, a contact run's).
#[pyfunction]
#[pyo3(signature = (summary, arm_names = None, load_warnings = None, reach = None))]
pub fn format_summary(summary: &Bound<'_, PyDict>, arm_names: Option<(String, String)>, load_warnings: Option<Vec<String>>, reach: Option<bool>) -> PyResult<String> {
    if summary.contains("max_motion_error")? {
        return Err(PyValueError::new_err("format_summary: a contact run's summary; give the dict of SimulationRecord.summary() (a two-arm run)"));
    }
    let s = run_summary_from_dict(summary)?;
    let (a, b) = arm_names.unwrap_or_else(|| ("arm1".to_string(), "arm2".to_string()));
    let names = [a.as_str(), b.as_str()];
    let mut before = load_warnings.map(|w| chaindyn_cli::pre_run_checks(&w, false, None)).unwrap_or_default();
    if let Some(reached) = reach {
        let miss = (!reached).then(|| "the reference leaves an arm's reach".to_string());
        before.extend(chaindyn_cli::pre_run_checks(&[], true, Some((true, miss))));
    }
    let checks = s.check(&Checks::default(), &names, before);
    let lines = chaindyn_cli::summary_lines(&s, &names, None, &checks);
    Ok(lines.iter().map(|l| format!("  {l}")).collect::<Vec<_>>().join("\n"))
}

/// A summary's fields as the list of dicts of `summary_schema()`.
fn fields_list<'py>(py: Python<'py>, fields: &[FieldInfo]) -> PyResult<Bound<'py, pyo3::types::PyList>> {
    use chaindyn::sim::schema::FieldType;
    let out = pyo3::types::PyList::empty(py);
    for f in fields {
        let dtype = match f.dtype {
            FieldType::Int => "int",
            FieldType::Float => "float",
            FieldType::Str => "str",
            FieldType::OptInt => "int or None",
            FieldType::OptFloat => "float or None",
            FieldType::OptStr => "str or None",
        };
        let d = PyDict::new(py);
        d.set_item("name", f.name)?;
        d.set_item("dtype", dtype)?;
        d.set_item("unit", f.unit)?;
        d.set_item("doc", f.doc)?;
        out.append(d)?;
    }
    Ok(out)
}

/// The fields of ``SimulationRecord.summary()``, in the dict's order, as the core describes
/// them once: a list of dicts with the keys ``name``, ``dtype`` (``"int"``, ``"float"``,
/// ``"str"``, or one of them ``" or None"``), ``unit`` (``""`` for a name) and ``doc`` (one
/// line). ``arms``: the run's arm count k, default two (each grasp's and each arm's fields
/// once per arm, ``grasp3_*`` and ``arm3_*`` after those of arms 1 and 2); ValueError below 2
/// or above 64.
#[pyfunction]
#[pyo3(signature = (arms=None))]
pub fn summary_schema(py: Python<'_>, arms: Option<usize>) -> PyResult<Bound<'_, pyo3::types::PyList>> {
    // Two arms unless told (the fields as they were before k arms).
    let arms = arms.unwrap_or(2);
    if !(2..=chaindyn::state::MAX_RECORD_ARMS).contains(&arms) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!("arms: expected 2 to {} arms, got {arms}", chaindyn::state::MAX_RECORD_ARMS)));
    }
    fields_list(py, RunSummary::fields_for(arms))
}

/// The fields of ``ContactRecord.summary()``, as ``summary_schema()`` gives those of a
/// closed-chain run.
#[pyfunction]
pub fn contact_summary_schema(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyList>> {
    fields_list(py, ContactRunSummary::FIELDS)
}
