//! `chaindyn.ContactSimulation`: a rigid arm or a compliant-wrist robot in contact with an
//! environment under a hybrid controller (the core's contact simulator), and
//! `ContactRecord`, its record as numpy arrays.

use super::args::head;
use super::hybrid::{PyCompliantWrist, PyHybridController, Traj};
use super::model::{PyContact, PyEnvironment};
use crate::arm::Arm;
use crate::convert::{channel_shape, checked_vectors, column_array};
use crate::convert::{named, non_negative, out_pose, out_vector, pose as pose_arg, positive, vec6, vector, Mat2, Vec1};
use crate::errors::{contact_options_error, contact_run_error, detached, guard, run_length_error};
use chaindyn::contact as ct;
use chaindyn::control as ctl;
use chaindyn::sim as csim;
use chaindyn::sim::schema::{FieldValue, OwnedFieldValue};
use chaindyn::state::RecordWithSummary;
use chaindyn::{RunLengthError, Vec6};
use numpy::PyArray2;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

// --- the simulation ---------------------------------------------------------------------

/// What a ContactSimulation recorded: a run of S steps has S + 1 rows, the initial state
/// then the state after each step (the same convention as SimulationRecord); K below is the
/// number of rows. Frozen; world coordinates, spatial 6-vectors at P.
///
/// Pickles with every channel and its summary (kept as computed when the record was made),
/// bit for bit.
#[pyclass(module = "chaindyn", frozen)]
pub(crate) struct ContactRecord {
    /// d, the number of force coordinates f₂ᶜ.
    #[pyo3(get)]
    d: usize,
    /// The robot's joints n and the environment's coordinates nq_e, nv_e.
    n: usize,
    nqe: usize,
    nve: usize,
    /// K.
    rows: usize,
    /// The run's summary (the values of the dict of ``summary()``), computed with the robot's
    /// joints when the record is made.
    summary: Vec<OwnedFieldValue>,
    /// Every channel's array, in the order of the core's schema (`ContactRecord::CHANNELS`).
    arrays: Vec<Py<PyAny>>,
}

impl ContactRecord {
    fn from_core(py: Python<'_>, r: &csim::ContactRecord, robot: &chaindyn::Model) -> PyResult<Self> {
        let summary = csim::ContactRunSummary::of(r, robot).map_err(crate::summary::summary_error)?;
        Self::from_parts(py, r, summary.values().iter().map(FieldValue::to_owned_value).collect())
    }

    /// The record object of a core record and its summary's values: every channel copied into
    /// a fresh numpy array of its schema's shape and dtype (an optional channel the record does
    /// not fill: no entries per row), a `MemoryError` naming the channel if numpy cannot
    /// allocate one.
    fn from_parts(py: Python<'_>, r: &csim::ContactRecord, summary: Vec<OwnedFieldValue>) -> PyResult<Self> {
        let k = r.len();
        let mut arrays = Vec::with_capacity(csim::ContactRecord::CHANNELS.len());
        for (c, col) in csim::ContactRecord::CHANNELS.iter().zip(r.columns()) {
            let what = format!("ContactRecord: cannot allocate channel '{}' of {k} rows", c.name);
            let mut shape = channel_shape(c, &[k], |s| r.size(s));
            if !r.has(c) {
                shape[1..].iter_mut().for_each(|x| *x = 0);
            }
            arrays.push(column_array(py, &what, shape, c.dtype, &[col])?.unbind());
        }
        Ok(ContactRecord { d: r.d, n: r.n, nqe: r.nqe, nve: r.nve, rows: k, summary, arrays })
    }
}

record_methods! { ContactRecord, csim::ContactRecord::CHANNELS, [
    /// (K,) time (s).
    t => F64;
    /// (K, n) robot joint positions (rad or m).
    q => F64;
    /// (K, n) robot joint velocities (rad/s or m/s).
    qd => F64;
    /// (K, nq_e) environment positions: a free body's [p; quaternion w, x, y, z] (m, 1), a
    /// passive mechanism's joints (rad or m); none for a fixed environment.
    env_q => F64;
    /// (K, nv_e) environment velocities: a free body's twist [v; ω] (m/s, rad/s), a passive
    /// mechanism's joint velocities (rad/s or m/s).
    env_v => F64;
    /// (K, 7) compliant wrist: the end effector's [p_E; quaternion w, x, y, z] (m, 1); (K, 0)
    /// otherwise.
    ee_q => F64;
    /// (K, 6) compliant wrist: the end effector's twist [ṗ_E; ω_E] (m/s, rad/s); (K, 0)
    /// otherwise.
    ee_v => F64;
    /// (K, 6) fᶜ, the wrench of the robot on the environment at P (N, N·m; world).
    fc => F64;
    /// (K, d) f₂ᶜ, the contact's force coordinates (N or N·m).
    f2c => F64;
    /// (K, 6) the commanded fʳ (eq. (13)) (N, N·m).
    f_r => F64;
    /// (K, 6) the wrench acting on the robot body (N, N·m): fʳ for a rigid arm, the wrist's
    /// spring-damper wrench for the compliant wrist.
    applied => F64;
    /// (K, 6 − d) the pose error within the freedoms, S_cᵀ e (m or rad).
    motion_error => F64;
    /// (K, d) f₂ᶜ − f2_d (N or N·m).
    force_error => F64;
    /// (K,) norm of the position-level contact error before each step's projection (m, rad).
    drift => F64;
    /// (K,) the unilateral condition fails at this step (pulls or tips).
    separated => Bool;
    /// (K,) a face with half-extents tips over at this step.
    tipped => Bool;
    /// (K, n) per-joint limit flags, bits 1 = position outside [lower, upper], 2 = |q̇|
    /// beyond the velocity limit (4, torque clipped, is never set here).
    limits => U8;
], {
    /// The run in figures: a dict of peaks, RMS (sqrt of the mean square over the K rows) and
    /// final values, the same numbers as the core's ``ContactRunSummary`` and the summary that
    /// ``chaindyn simulate`` prints. The motion error is the norm of a row of ``motion_error``
    /// (m along translational freedoms, rad about rotational ones), the force error that of
    /// ``force_error`` (N, or N·m for moment coordinates).
    ///
    /// - ``steps`` (int): K, the rows summarised (row 0 the initial state); ``final_time_s`` (s).
    /// - ``max_motion_error``, ``rms_motion_error``, ``final_motion_error`` (m, rad).
    /// - ``max_force_error``, ``rms_force_error``, ``final_force_error`` (N, N·m).
    /// - ``max_force_ref`` (N, N·m): the peak commanded |f₂_d| (``f2c - force_error``).
    /// - ``max_drift`` (m, rad): the peak constraint error before projection.
    /// - ``separated_steps``, ``tipped_steps`` (int): rows with the contact separated / a face
    ///   tipped; ``first_separation_s`` (s, or None): the time of the first separated row.
    /// - for ``X`` in ``position_limit``, ``velocity_limit``: ``X_steps`` (int): rows with a joint
    ///   beyond that limit (the ``limits`` flags); ``X_joint`` (int or None): the column of the
    ///   joint furthest beyond it, ``X_joint_name`` (str or None), ``X_joint_steps`` (int): its rows
    ///   beyond, ``X_excess``: its largest excess (rad or m for a position, rad/s or m/s for a
    ///   velocity; 0.0 when no joint was beyond).
    /// - ``robot_peak_velocity_pct`` (%), ``robot_peak_velocity_joint``,
    ///   ``robot_min_position_margin`` (rad or m), ``robot_min_position_margin_joint``,
    ///   ``robot_min_position_margin_unit``: how close the robot came to its limits, as
    ///   ``SimulationRecord.summary()``'s ``arm1_…`` keys (no torque keys: the record holds no
    ///   torque).
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::summary::fields_dict(py, csim::ContactRunSummary::FIELDS, &self.summary)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        let r = slf.get();
        let mut record = csim::ContactRecord { n: r.n, nqe: r.nqe, nve: r.nve, d: r.d, ..Default::default() };
        crate::convert::fill_columns(slf.py(), "ContactRecord", csim::ContactRecord::CHANNELS, &r.arrays, record.columns_mut())?;
        crate::pickle::reduce_saved(slf, &RecordWithSummary { record, summary: r.summary.clone() })
    }
    /// The record of ``__reduce__``'s state, restored by the core.
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, pyo3::types::PyType>, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let s = crate::pickle::restore::<RecordWithSummary<csim::ContactRecord>>("ContactRecord", state)?;
        Self::from_parts(py, &s.record, s.summary)
    }
    /// Per-joint counts of the rows with each limit flag: a dict with the keys ``position``,
    /// ``velocity`` and ``torque``, each an (n,) int64 array (``torque`` stays zero: this
    /// simulator does not clip torques).
    fn limit_counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let limits = self.arrays[crate::convert::channel_index(csim::ContactRecord::CHANNELS, "limits")].bind(py);
        crate::summary::limit_counts(py, limits.cast::<PyArray2<u8>>()?)
    }
    fn __repr__(&self) -> String {
        format!("ContactRecord(steps={}, d={})", self.rows, self.d)
    }
}}

/// A rigid arm (its tool origin is P), or with `with_wrist` an arm carrying an end effector
/// on a compliant wrist, in contact with an environment under a hybrid controller:
/// fixed-step RK4 (or semi-implicit Euler) on [q; q̇; q_e; v_e], the robot body projected back
/// onto the contact after each step (positions by Newton steps for point/face contacts and
/// custom ones with a reference, velocities always).
/// The simulation runs its own copy of the controller.
///
/// q0, qd0 (n,); env_q0 (nq_e,) (required for a free body), env_v0 (nv_e,);
/// integrator: "rk4" or "euler" (semi-implicit: v += h v̇, then q += h q̇(v));
/// on_separation: "stop" (raise SeparationError) or "bilateral" (continue, marking the
/// steps); posture: (q_rest (n,), kp, kd) null-space task for a redundant arm; limits:
/// "report" (flag the rows with a joint beyond a limit in ``record.limits``) or "stop" (end
/// the run at the first such row, raising LimitError); projection_iterations: the most
/// Newton iterations of a projection, 1 to 10000. ValueError naming the argument;
/// ModelError naming the joint, value and limit if q0 or qd0 (as given, or projected) is
/// outside a position limit or beyond a velocity limit; DynamicsError if the initial state
/// cannot be projected.
///
/// Pickles, also mid-run, as the core's state: the arm, the wrist and its flange gains, the
/// environment, the contact (with the reference a custom one was given here), the controller
/// with its run state, the options, the state and the record; the copy continues bit for bit.
#[pyclass(module = "chaindyn")]
pub(crate) struct ContactSimulation {
    pub(crate) inner: csim::ContactSimulation<Traj>,
    d: usize,
}

impl ContactSimulation {
    pub(crate) fn record_object<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, ContactRecord>> {
        Bound::new(py, ContactRecord::from_core(py, self.inner.record(), self.inner.robot())?)
    }
}

/// What both robots' simulations start from: copies of the arm's model (n joints) and of the
/// environment, d (the contact's, which the controller's must match) and the arm's q0, qd0.
struct Start {
    model: chaindyn::Model,
    n: usize,
    env: ct::Environment,
    d: usize,
    q0: Vec<f64>,
    qd0: Vec<f64>,
}

fn start(arm: &Arm, environment: &PyEnvironment, contact: &PyContact, controller: &PyHybridController, q0: &Bound<'_, PyAny>, qd0: Option<&Bound<'_, PyAny>>) -> PyResult<Start> {
    let model = arm.model().clone();
    let n = model.dof();
    let env = environment.inner.clone();
    let d = contact.inner.d();
    if controller.d != d {
        return Err(PyValueError::new_err(format!("controller: it regulates d = {} force coordinates, the contact has d = {d}", controller.d)));
    }
    let q0 = vector(q0, "q0", n)?;
    let qd0 = qd0.map(|v| vector(v, "qd0", n)).transpose()?.unwrap_or(vec![0.0; n]);
    Ok(Start { model, n, env, d, q0, qd0 })
}

/// The simulation options and the environment's initial state, checked.
#[allow(clippy::too_many_arguments)]
fn sim_setup(
    n: usize,
    env: &ct::Environment,
    env_q0: Option<&Bound<'_, PyAny>>,
    env_v0: Option<&Bound<'_, PyAny>>,
    dt: f64,
    on_separation: &str,
    project: bool,
    posture: Option<&Bound<'_, PyAny>>,
    projection_tol: f64,
    projection_iterations: &crate::convert::Count,
    integrator: &str,
    limits: &str,
) -> PyResult<(csim::ContactSimOptions, Vec<f64>, Vec<f64>)> {
    let (nqe, nve) = env.state_len();
    let qe0 = match env_q0 {
        Some(v) => {
            let q = vector(v, "env_q0", nqe)?;
            env.check_state("env_q0", &q).map_err(|e| PyValueError::new_err(e.to_string()))?;
            q
        }
        None if matches!(env, ct::Environment::FreeBody { .. }) => return Err(PyValueError::new_err("env_q0: required for a free-body environment")),
        None => vec![0.0; nqe],
    };
    let ve0 = env_v0.map(|v| vector(v, "env_v0", nve)).transpose()?.unwrap_or(vec![0.0; nve]);
    let on_separation = named(csim::OnSeparation::parse(on_separation), "on_separation")?;
    let integrator = named(csim::Integrator::parse(integrator), "integrator")?;
    let posture = match posture {
        None => None,
        Some(p) => {
            let (q_rest, kp, kd): (Bound<'_, PyAny>, f64, f64) =
                p.extract().map_err(|_| PyTypeError::new_err("posture: expected a tuple (q_rest (n,), kp, kd)"))?;
            Some(ctl::Posture { q_rest: vector(&q_rest, "posture q_rest", n)?, kp, kd })
        }
    };
    let limits = named(csim::LimitPolicy::parse(limits), "limits")?;
    let projection_iterations = projection_iterations.within("projection_iterations", 1, csim::MAX_PROJECTION_ITERATIONS)?;
    let options = csim::ContactSimOptions { dt, on_separation, project, projection_tol, projection_iterations, posture, integrator, limits };
    options.check().map_err(contact_options_error)?;
    Ok((options, qe0, ve0))
}

#[pymethods]
impl ContactSimulation {
    #[new]
    #[pyo3(signature = (arm, environment, contact, controller, q0, qd0=None, env_q0=None, env_v0=None, dt=csim::ContactSimOptions::DEFAULT.dt, on_separation=csim::ContactSimOptions::DEFAULT.on_separation.name(), project=csim::ContactSimOptions::DEFAULT.project, posture=None, projection_tol=csim::ContactSimOptions::DEFAULT.projection_tol, projection_iterations=crate::convert::Count::of(csim::ContactSimOptions::DEFAULT.projection_iterations as i64), integrator=csim::ContactSimOptions::DEFAULT.integrator.name(), limits=csim::ContactSimOptions::DEFAULT.limits.name()), text_signature = "(arm, environment, contact, controller, q0, qd0=None, env_q0=None, env_v0=None, dt=1e-3, on_separation=\"stop\", project=True, posture=None, projection_tol=1e-12, projection_iterations=10, integrator=\"rk4\", limits=\"report\")")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        arm: PyRef<'_, Arm>,
        environment: PyRef<'_, PyEnvironment>,
        contact: PyRef<'_, PyContact>,
        controller: PyRef<'_, PyHybridController>,
        q0: &Bound<'_, PyAny>,
        qd0: Option<&Bound<'_, PyAny>>,
        env_q0: Option<&Bound<'_, PyAny>>,
        env_v0: Option<&Bound<'_, PyAny>>,
        dt: f64,
        on_separation: &str,
        project: bool,
        posture: Option<&Bound<'_, PyAny>>,
        projection_tol: f64,
        projection_iterations: crate::convert::Count,
        integrator: &str,
        limits: &str,
    ) -> PyResult<Self> {
        let Start { model, n, env, d, q0, qd0 } = start(&arm, &environment, &contact, &controller, q0, qd0)?;
        let (options, qe0, ve0) = sim_setup(n, &env, env_q0, env_v0, dt, on_separation, project, posture, projection_tol, &projection_iterations, integrator, limits)?;
        let ctrl = controller.inner.clone();
        let contact = contact.inner.clone();
        let inner = guard(py, || csim::ContactSimulation::new(model, env, contact, ctrl, options, &q0, &qd0, &qe0, &ve0))?;
        Ok(Self { inner, d })
    }

    /// An arm (its tool frame is the flange F) carrying an end effector on the compliant
    /// ``wrist``; the end effector (pose ``ee_pose`` (4, 4), twist ``ee_twist`` [ṗ_E; ω_E] (6,)) is
    /// the contacting body. The hybrid law commands the wrench on the end effector; the arm
    /// produces it with an operational-space controller of its flange tracking the wrist's
    /// flange target (critically damped, bandwidth ``flange_bandwidth`` rad/s, or
    /// ``flange_gains`` = (kp, kd, kp_rot, kd_rot)), measuring the wrist wrench. State
    /// [q; q̇; p_E; quaternion (w, x, y, z); v_E; q_e; v_e]. The arm starts at ``q0``, ``qd0``;
    /// use ``flange_reference()`` and ``set_arm_state()`` to start it at the flange target.
    /// Other arguments as for the rigid arm.
    #[staticmethod]
    #[pyo3(signature = (arm, wrist, environment, contact, controller, q0, ee_pose, qd0=None, ee_twist=None, env_q0=None, env_v0=None, flange_bandwidth=ctl::FlangeGains::DEFAULT_BANDWIDTH, flange_gains=None, dt=csim::ContactSimOptions::DEFAULT.dt, on_separation=csim::ContactSimOptions::DEFAULT.on_separation.name(), project=csim::ContactSimOptions::DEFAULT.project, posture=None, projection_tol=csim::ContactSimOptions::DEFAULT.projection_tol, projection_iterations=crate::convert::Count::of(csim::ContactSimOptions::DEFAULT.projection_iterations as i64), integrator=csim::ContactSimOptions::DEFAULT.integrator.name(), limits=csim::ContactSimOptions::DEFAULT.limits.name()), text_signature = "(arm, wrist, environment, contact, controller, q0, ee_pose, qd0=None, ee_twist=None, env_q0=None, env_v0=None, flange_bandwidth=100.0, flange_gains=None, dt=1e-3, on_separation=\"stop\", project=True, posture=None, projection_tol=1e-12, projection_iterations=10, integrator=\"rk4\", limits=\"report\")")]
    #[allow(clippy::too_many_arguments)]
    fn with_wrist(
        py: Python<'_>,
        arm: PyRef<'_, Arm>,
        wrist: PyRef<'_, PyCompliantWrist>,
        environment: PyRef<'_, PyEnvironment>,
        contact: PyRef<'_, PyContact>,
        controller: PyRef<'_, PyHybridController>,
        q0: &Bound<'_, PyAny>,
        ee_pose: &Bound<'_, PyAny>,
        qd0: Option<&Bound<'_, PyAny>>,
        ee_twist: Option<&Bound<'_, PyAny>>,
        env_q0: Option<&Bound<'_, PyAny>>,
        env_v0: Option<&Bound<'_, PyAny>>,
        flange_bandwidth: f64,
        flange_gains: Option<&Bound<'_, PyAny>>,
        dt: f64,
        on_separation: &str,
        project: bool,
        posture: Option<&Bound<'_, PyAny>>,
        projection_tol: f64,
        projection_iterations: crate::convert::Count,
        integrator: &str,
        limits: &str,
    ) -> PyResult<Self> {
        let Start { model, n, env, d, q0, qd0 } = start(&arm, &environment, &contact, &controller, q0, qd0)?;
        let ee = pose_arg(ee_pose, "ee_pose")?;
        let ee_v = ee_twist.filter(|v| !v.is_none()).map(|v| vec6(v, "ee_twist")).transpose()?.unwrap_or_else(Vec6::zeros);
        let gains = match flange_gains.filter(|g| !g.is_none()) {
            Some(g) => {
                let g = vector(g, "flange_gains", 4)?;
                ctl::FlangeGains { kp: non_negative(g[0], "flange_gains kp")?, kd: non_negative(g[1], "flange_gains kd")?, kp_rot: non_negative(g[2], "flange_gains kp_rot")?, kd_rot: non_negative(g[3], "flange_gains kd_rot")? }
            }
            None => ctl::FlangeGains::critical(positive(flange_bandwidth, "flange_bandwidth")?),
        };
        let (options, qe0, ve0) = sim_setup(n, &env, env_q0, env_v0, dt, on_separation, project, posture, projection_tol, &projection_iterations, integrator, limits)?;
        let robot = ctl::WristRobot { wrist: wrist.inner.clone(), gains };
        let ctrl = controller.inner.clone();
        let contact = contact.inner.clone();
        let inner = guard(py, || csim::ContactSimulation::with_wrist(model, robot, env, contact, ctrl, options, &q0, &qd0, &ee, &ee_v, &qe0, &ve0))?;
        Ok(Self { inner, d })
    }

    /// The flange reference the arm behind the wrist tracks at the current state: (pose (4, 4),
    /// twist [ṗ; ω] (6,), classical acceleration (6,)); None for a rigid arm.
    fn flange_reference<'py>(&mut self, py: Python<'py>) -> PyResult<Option<(Mat2<'py>, Vec1<'py>, Vec1<'py>)>> {
        let sim = &mut self.inner;
        let r = guard(py, || sim.flange_reference())?;
        Ok(r.map(|m| (out_pose(py, &m.pose), out_vector(py, m.twist.as_slice()), out_vector(py, m.acc.as_slice()))))
    }

    /// Replace the arm's q, q̇ (n,) (a rigid arm is projected onto the contact); records nothing.
    #[pyo3(signature = (q, qd=None))]
    fn set_arm_state(&mut self, py: Python<'_>, q: &Bound<'_, PyAny>, qd: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let n = self.inner.robot().dof();
        let q = vector(q, "q", n)?;
        let qd = qd.filter(|v| !v.is_none()).map(|v| vector(v, "qd", n)).transpose()?.unwrap_or(vec![0.0; n]);
        let sim = &mut self.inner;
        guard(py, || sim.set_arm_state(&q, &qd))
    }

    /// "rk4" or "euler" (semi-implicit).
    #[getter]
    fn integrator(&self) -> &'static str {
        self.inner.options().integrator.name()
    }

    /// True for the compliant-wrist robot (``with_wrist``).
    #[getter]
    fn has_wrist(&self) -> bool {
        self.inner.wrist().is_some()
    }

    /// Advance round(duration / dt) steps with the GIL released; returns the whole record.
    /// SeparationError (with .record, .time, .step, .force) when the contact separates;
    /// SimulationError (with .record, .time, the cause chained) on another failure. Refused
    /// before any step as ``Simulation.run`` refuses it: ValueError for a bad duration or
    /// more than 10¹² steps, MemoryError if the record would pass 8 GiB (run in shorter
    /// pieces, keeping what is needed of each record).
    fn run<'py>(&mut self, py: Python<'py>, duration: f64) -> PyResult<Bound<'py, ContactRecord>> {
        // Refused here as `Simulation.run` refuses it (the same exception), before any step.
        RunLengthError::steps(duration, self.inner_dt()).map_err(run_length_error)?;
        let sim = &mut self.inner;
        let result = detached(py, || sim.run(duration))?;
        let record = self.record_object(py)?;
        match result {
            Ok(()) => Ok(record),
            Err(e) => Err(contact_run_error(py, e, record.into_any(), self.inner.time())),
        }
    }

    /// Evaluate the current state without stepping: a dict with f2c (d,), fc (6,), a_r (6,),
    /// a_e (6,), u_m (6 − d,), u_f (d,), f_r (6,), motion_error (6 − d,), force_error (d,).
    fn evaluate<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let sim = &mut self.inner;
        let info = guard(py, || sim.evaluate())?;
        let (d, k) = (self.d, 6 - self.d);
        let (solution, control) = (&info.solution, &info.control);
        checked_vectors(py, &[
            ("f2c", head(&solution.f2c, d)),
            ("fc", solution.fc.as_slice()),
            ("a_r", solution.a_r.as_slice()),
            ("a_e", solution.a_e.as_slice()),
            ("u_m", head(&control.u_m, k)),
            ("u_f", head(&control.u_f, d)),
            ("f_r", control.f_r.as_slice()),
            ("motion_error", head(&control.motion_error, k)),
            ("force_error", head(&info.force_error, d)),
            ("applied", info.applied.as_slice()),
        ])
    }

    /// Simulated time (s).
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }
    /// Steps taken.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }
    /// The time step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner_dt()
    }
    /// (2n + nq_e + nv_e,) [q; q̇; q_e; v_e]; with a wrist (2n + 13 + nq_e + nv_e,)
    /// [q; q̇; p_E; quaternion; v_E; q_e; v_e].
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Vec1<'py> {
        out_vector(py, self.inner.state().as_slice())
    }
    /// The record so far (copied out on each access).
    #[getter]
    fn record<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, ContactRecord>> {
        self.record_object(py)
    }
    /// A copy of the simulation's controller (with its integral).
    #[getter]
    fn controller(&self) -> PyHybridController {
        PyHybridController { inner: self.inner.controller().clone(), d: self.d }
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        crate::pickle::reduce_saved(slf, &slf.try_borrow()?.inner)
    }
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, pyo3::types::PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let inner = crate::pickle::restore::<csim::ContactSimulation<Traj>>("ContactSimulation", state)?;
        let d = inner.contact().d();
        Ok(Self { inner, d })
    }
    fn __repr__(&self) -> String {
        format!("ContactSimulation(time={:.4}, dt={:?}, d={}, recorded={})", self.inner.time(), self.inner_dt(), self.d, self.inner.record().len())
    }
}

impl ContactSimulation {
    pub(crate) fn inner_dt(&self) -> f64 {
        self.inner.options().dt
    }
}
