//! `chaindyn.ContactSimulation`: a rigid arm or a compliant-wrist robot in contact with an
//! environment under a hybrid controller (the core's contact simulator), and
//! `ContactRecord`, its record as numpy arrays.

use super::args::head;
use super::hybrid::{PyCompliantWrist, PyHybridController, Traj};
use super::model::{PyContact, PyEnvironment};
use crate::arm::Arm;
use crate::convert::{checked_vectors, record_rows, try_array};
use crate::convert::{named, non_negative, out_pose, out_vector, pose as pose_arg, positive, vec6, vector, Arr1, Arr2, Mat2, Vec1};
use crate::errors::{contact_options_error, contact_run_error, detached, guard, run_length_error};
use chaindyn::contact as ct;
use chaindyn::control as ctl;
use chaindyn::sim as csim;
use chaindyn::{RunLengthError, Vec6};
use numpy::{PyArray1, PyArray2};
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
    /// The run's summary, computed with the robot's joints when the record is made.
    summary: Py<PyDict>,
    /// (K,)
    #[pyo3(get)]
    t: Arr1,
    /// (K, n)
    #[pyo3(get)]
    q: Arr2,
    /// (K, n)
    #[pyo3(get)]
    qd: Arr2,
    /// (K, nq_e)
    #[pyo3(get)]
    env_q: Arr2,
    /// (K, nv_e)
    #[pyo3(get)]
    env_v: Arr2,
    /// (K, 6) fᶜ, the wrench of the robot on the environment at P (world).
    #[pyo3(get)]
    fc: Arr2,
    /// (K, d)
    #[pyo3(get)]
    f2c: Arr2,
    /// (K, 6 − d) the pose error within the freedoms, S_cᵀ e.
    #[pyo3(get)]
    motion_error: Arr2,
    /// (K, d) f₂ᶜ − f2_d.
    #[pyo3(get)]
    force_error: Arr2,
    /// (K,) norm of the position-level contact error before each step's projection.
    #[pyo3(get)]
    drift: Arr1,
    /// (K,) the unilateral condition fails at this step (pulls or tips).
    #[pyo3(get)]
    separated: Py<PyArray1<bool>>,
    /// (K, 7) compliant wrist: the end effector's [p_E; quaternion w, x, y, z] ((K, 0) otherwise).
    #[pyo3(get)]
    ee_q: Arr2,
    /// (K, 6) compliant wrist: the end effector's twist [ṗ_E; ω_E] ((K, 0) otherwise).
    #[pyo3(get)]
    ee_v: Arr2,
    /// (K, 6) the commanded fʳ (eq. (13)).
    #[pyo3(get)]
    f_r: Arr2,
    /// (K, 6) the wrench acting on the robot body: fʳ for a rigid arm, the wrist's
    /// spring-damper wrench for the compliant wrist.
    #[pyo3(get)]
    applied: Arr2,
    /// (K,) a face with half-extents tips over at this step.
    #[pyo3(get)]
    tipped: Py<PyArray1<bool>>,
    /// (K, n) per-joint limit flags, bits 1 = position outside [lower, upper], 2 = |q̇|
    /// beyond the velocity limit (4, torque clipped, is never set here).
    #[pyo3(get)]
    limits: Py<PyArray2<u8>>,
}

const CONTACT_CHANNELS: [&str; 17] =
    ["t", "q", "qd", "env_q", "env_v", "ee_q", "ee_v", "fc", "f2c", "f_r", "applied", "motion_error", "force_error", "drift", "separated", "tipped", "limits"];

impl ContactRecord {
    fn from_core(py: Python<'_>, r: &csim::ContactRecord, robot: &chaindyn::Model) -> PyResult<Self> {
        let k = r.len();
        let what = |name: &str| format!("ContactRecord: cannot allocate channel '{name}' of {k} rows");
        let rows = |name: &str, v: &[f64], w: usize| record_rows(py, &what(name), v, k, w);
        let six = |name: &str, v: &[Vec6], from: usize, w: usize| -> PyResult<Arr2> {
            let flat = v.iter().flat_map(|x| x.as_slice()[from..from + w].iter().copied());
            Ok(try_array(py, &what(name), [k, w], flat)?.unbind())
        };
        let col = |name: &str, v: &[f64]| -> PyResult<Arr1> { Ok(try_array(py, &what(name), [v.len()], v.iter().copied())?.unbind()) };
        let d = r.d;
        Ok(ContactRecord {
            d,
            summary: crate::summary::contact_summary(py, &csim::ContactRunSummary::of(r, robot).map_err(crate::summary::summary_error)?)?.unbind(),
            t: col("t", &r.t)?,
            q: rows("q", &r.q, r.n)?,
            qd: rows("qd", &r.qd, r.n)?,
            env_q: rows("env_q", &r.env_q, r.nqe)?,
            env_v: rows("env_v", &r.env_v, r.nve)?,
            fc: six("fc", &r.fc, 0, 6)?,
            f2c: six("f2c", &r.f2c, 0, d)?,
            motion_error: six("motion_error", &r.motion_error, 0, 6 - d)?,
            force_error: six("force_error", &r.force_error, 0, d)?,
            drift: col("drift", &r.drift)?,
            separated: try_array(py, &what("separated"), [r.separated.len()], r.separated.iter().copied())?.unbind(),
            ee_q: rows("ee_q", &r.ee_q, if r.ee_q.is_empty() { 0 } else { 7 })?,
            ee_v: rows("ee_v", &r.ee_v, if r.ee_v.is_empty() { 0 } else { 6 })?,
            f_r: six("f_r", &r.f_r, 0, 6)?,
            applied: six("applied", &r.applied, 0, 6)?,
            tipped: try_array(py, &what("tipped"), [r.tipped.len()], r.tipped.iter().copied())?.unbind(),
            limits: try_array(py, &what("limits"), [k, r.n], r.limits.iter().copied())?.unbind(),
        })
    }
}

record_methods! { ContactRecord, CONTACT_CHANNELS, {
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
        self.summary.bind(py).copy()
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
        let (py, r) = (slf.py(), slf.get());
        let d = crate::pickle::new_state(py, "ContactRecord")?;
        d.set_item("d", r.d)?;
        d.set_item("summary", r.summary.bind(py).copy()?)?;
        d.set_item("channels", crate::convert::channels(slf, &CONTACT_CHANNELS)?)?;
        crate::pickle::reduce(slf, d)
    }
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, pyo3::types::PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        contact_record_from_state(state)
    }
    /// Per-joint counts of the rows with each limit flag: a dict with the keys ``position``,
    /// ``velocity`` and ``torque``, each an (n,) int64 array (``torque`` stays zero: this
    /// simulator does not clip torques).
    fn limit_counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::summary::limit_counts(py, self.limits.bind(py))
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        format!("ContactRecord(steps={}, d={})", self.__len__(py), self.d)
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


/// Channel `name` of a contact record's state: a numpy array of element type `T` of `shape`
/// (a copy: the record's arrays are its own).
fn contact_channel<'py, T: numpy::Element>(ch: &Bound<'py, PyDict>, name: &str, shape: &[usize]) -> PyResult<Bound<'py, numpy::PyArrayDyn<T>>> {
    use numpy::PyUntypedArrayMethods;
    const C: &str = "ContactRecord";
    let a = crate::pickle::item(ch, C, name)?;
    let a = a
        .cast_into::<numpy::PyArrayDyn<T>>()
        .map_err(|_| crate::pickle::state_error(C, format!("channel '{name}': expected a numpy array of {}", std::any::type_name::<T>())))?;
    if a.shape() != shape {
        return Err(crate::pickle::state_error(C, format!("channel '{name}': expected shape {shape:?}, got {:?}", a.shape())));
    }
    crate::pickle::copy_array(C, name, &a)
}

/// The width of the 2-D float64 channel `name` of a contact record's state.
fn contact_width(ch: &Bound<'_, PyDict>, name: &str) -> PyResult<usize> {
    use numpy::PyUntypedArrayMethods;
    const C: &str = "ContactRecord";
    let a = crate::pickle::item(ch, C, name)?;
    let a = a.cast::<PyArray2<f64>>().map_err(|_| crate::pickle::state_error(C, format!("channel '{name}': expected a 2-D numpy array of float64")))?;
    Ok(a.shape()[1])
}

/// A contact record from its state: every channel of the right type and shape.
fn contact_record_from_state(state: &Bound<'_, PyAny>) -> PyResult<ContactRecord> {
    use numpy::PyUntypedArrayMethods;
    const C: &str = "ContactRecord";
    let st = crate::pickle::open_state(state, C)?;
    let d: usize = crate::pickle::get(&st, C, "d")?;
    if !(1..=6).contains(&d) {
        return Err(crate::pickle::state_error(C, format!("d = {d}, expected 1 to 6")));
    }
    let summary = crate::pickle::item(&st, C, "summary")?.cast_into::<PyDict>().map_err(|_| crate::pickle::state_error(C, "'summary' has the wrong type"))?.copy()?;
    let ch = crate::pickle::item(&st, C, "channels")?.cast_into::<PyDict>().map_err(|_| crate::pickle::state_error(C, "'channels' has the wrong type"))?;
    let t = crate::pickle::item(&ch, C, "t")?;
    let k = t.cast::<PyArray1<f64>>().map_err(|_| crate::pickle::state_error(C, "channel 't': expected a 1-D numpy array of float64"))?.len();
    // The rows claimed, against the record limit, before any channel is copied.
    crate::pickle::check_claims(&ch, C, &CONTACT_CHANNELS)?;
    let (n, nqe, nve, ee) = (contact_width(&ch, "q")?, contact_width(&ch, "env_q")?, contact_width(&ch, "env_v")?, contact_width(&ch, "ee_q")?);
    if ee != 0 && ee != 7 {
        return Err(crate::pickle::state_error(C, format!("channel 'ee_q': expected 0 or 7 columns, got {ee}")));
    }
    let ee_v = if ee == 0 { 0 } else { 6 };
    let f1 = |name: &str| -> PyResult<Arr1> { Ok(contact_channel::<f64>(&ch, name, &[k])?.cast_into::<PyArray1<f64>>()?.unbind()) };
    let f2 = |name: &str, w: usize| -> PyResult<Arr2> { Ok(contact_channel::<f64>(&ch, name, &[k, w])?.cast_into::<PyArray2<f64>>()?.unbind()) };
    let b1 = |name: &str| -> PyResult<Py<PyArray1<bool>>> { Ok(contact_channel::<bool>(&ch, name, &[k])?.cast_into::<PyArray1<bool>>()?.unbind()) };
    Ok(ContactRecord {
        d,
        summary: summary.unbind(),
        t: f1("t")?,
        q: f2("q", n)?,
        qd: f2("qd", n)?,
        env_q: f2("env_q", nqe)?,
        env_v: f2("env_v", nve)?,
        fc: f2("fc", 6)?,
        f2c: f2("f2c", d)?,
        motion_error: f2("motion_error", 6 - d)?,
        force_error: f2("force_error", d)?,
        drift: f1("drift")?,
        separated: b1("separated")?,
        ee_q: f2("ee_q", ee)?,
        ee_v: f2("ee_v", ee_v)?,
        f_r: f2("f_r", 6)?,
        applied: f2("applied", 6)?,
        tipped: b1("tipped")?,
        limits: contact_channel::<u8>(&ch, "limits", &[k, n])?.cast_into::<PyArray2<u8>>()?.unbind(),
    })
}
