//! `chaindyn.Simulation`: the controlled two-arm closed chain in time (the core `sim` module,
//! docs/theory.md §7), and `SimulationRecord`, its record as numpy arrays.
//!
//! The simulation owns a copy of the controller it was given (the core's `Simulation<C>` owns
//! `C`); `Simulation.controller` reads and replaces that copy. A run releases the GIL.

use crate::contact::ContactSimulation;
use crate::control::{DecoupledController, TorqueReplay, ZeroTorque};
use crate::convert::{batch_args, channel_index, channel_shape, checked_matrix, checked_rows, column_array, named, out_vector, try_zeros, vector};
use crate::dual_arm::DualArm;
use crate::errors::{contact_run_error, detached, guard, indexed, pool_error, run_length_error, sim_options_error, simulation_error, IntoPyErr};
use crate::pickle;
use chaindyn::batch;
use chaindyn::sim as csim;
use chaindyn::{DualArmModel, RunLengthError};
use chaindyn::sim::{self, ChainController, Integrator, Record, SimOptions};
use chaindyn::sim::schema::{FieldValue, OwnedFieldValue};
use chaindyn::state::{RecordWithSummary, Saved};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyType};


/// A copy of a Python controller for a simulation of `dof` joints and step `dt` (a torque
/// schedule's must be the same).
fn controller_arg(obj: &Bound<'_, PyAny>, dof: usize, dt: f64) -> PyResult<ChainController> {
    let (ctrl, n) = if let Ok(c) = obj.cast::<DecoupledController>() {
        let c = c.try_borrow()?;
        (ChainController::Decoupled(c.inner.clone()), c.inner.model().dof())
    } else if let Ok(z) = obj.cast::<ZeroTorque>() {
        // Its size is checked before anything of that size is allocated.
        let n = z.get().dof;
        if n != dof {
            return Err(PyValueError::new_err(format!("controller: it drives {n} joints, the plant has {dof}")));
        }
        (ChainController::Zero(sim::ZeroTorque::new(n)), n)
    } else if let Ok(r) = obj.cast::<TorqueReplay>() {
        let r = &r.get().inner;
        if r.dt() != dt {
            return Err(PyValueError::new_err(format!("controller: a torque schedule of dt = {:?} s for a simulation of dt = {dt:?} s", r.dt())));
        }
        (ChainController::Replay(r.clone()), r.dof())
    } else {
        return Err(PyTypeError::new_err("controller: expected a chaindyn.DecoupledController, a chaindyn.ZeroTorque or a chaindyn.TorqueReplay"));
    };
    if n != dof {
        return Err(PyValueError::new_err(format!("controller: it drives {n} joints, the plant has {dof}")));
    }
    Ok(ctrl)
}

// --- the record -------------------------------------------------------------------------

/// What a simulation recorded: a run of S steps has S + 1 rows (with record_every = 1),
/// the state at the **start** of each step with what was applied during it, then the final
/// state with the torque the controller commands there (which the next step applies). With
/// record_every = k, the states after 0, k, 2k, … steps. K below is the number of rows.
/// Frozen; world coordinates, 6-vectors [linear; angular], float64 arrays except
/// ``saturated``, ``limits``, ``grasp_binding`` and ``force_policy``.
///
/// Pickles with every channel and the summary, bit for bit.
#[pyclass(module = "chaindyn", frozen)]
pub struct SimulationRecord {
    /// N12.
    #[pyo3(get)]
    dof: usize,
    /// The number of arms k (E = 6(k − 1) internal-wrench entries).
    #[pyo3(get)]
    arms: usize,
    /// K.
    rows: usize,
    /// The run's summary (the values of the dict of ``summary()``), computed with the plant's
    /// joints when the record is made.
    summary: Vec<OwnedFieldValue>,
    /// Every channel's array, in the order of the core's schema (`Record::CHANNELS`).
    arrays: Vec<Py<PyAny>>,
}

/// The values of a closed-chain record's summary (the core's `RunSummary`, with the force
/// policy's row counts).
fn record_summary(r: &Record, plant: &DualArmModel) -> PyResult<Vec<OwnedFieldValue>> {
    Ok(csim::RunSummary::of(r, plant).map_err(crate::summary::summary_error)?.values().iter().map(FieldValue::to_owned_value).collect())
}

impl SimulationRecord {
    /// Every channel copied into a fresh numpy array of its schema's shape and dtype; a
    /// `MemoryError` naming the channel if numpy cannot allocate one (a record may be gigabytes).
    pub(crate) fn from_core(py: Python<'_>, r: &Record, plant: &DualArmModel) -> PyResult<Self> {
        let summary = record_summary(r, plant)?;
        Self::from_parts(py, r, summary)
    }

    /// The record object of a core record and its summary's values.
    fn from_parts(py: Python<'_>, r: &Record, summary: Vec<OwnedFieldValue>) -> PyResult<Self> {
        let k = r.len();
        let mut arrays = Vec::with_capacity(Record::CHANNELS.len());
        for (c, col) in Record::CHANNELS.iter().zip(r.columns()) {
            let what = format!("SimulationRecord: cannot allocate channel '{}' of {k} rows", c.name);
            arrays.push(column_array(py, &what, channel_shape(c, &[k], |s| r.size(s)), c.dtype, &[col])?.unbind());
        }
        Ok(SimulationRecord { dof: r.dof, arms: r.arms, rows: k, summary, arrays })
    }
}

record_methods! { SimulationRecord, Record::CHANNELS, [
    /// (K,) time (s).
    t => F64;
    /// (K, N12) joint positions (rad or m).
    q => F64;
    /// (K, N12) joint velocities (rad/s or m/s).
    qd => F64;
    /// (K, N12) applied torque (N·m or N): the command after saturation, minus joint damping.
    tau => F64;
    /// (K, 4, 4) object (centre-of-mass frame) pose, translation in m.
    object_pose => F64;
    /// (K, 6) [ṗ_c; ω_c] (m/s, rad/s).
    object_twist => F64;
    /// (K, E) internal wrench ε (N, N·m) of the plant with the controller's load distribution,
    /// E = 6(k − 1): one 6-block per arm after the first (the star basis; (K, 6) for two arms).
    eps => F64;
    /// (K, E) the controller's ε_d (N, N·m; world, the blocks of ``eps``); zeros with
    /// ZeroTorque.
    eps_ref => F64;
    /// (K, k, 6) wrench (N, N·m) each arm's tool exerts on the object, at the tool origin
    /// (``f[:, i]``: arm i + 1; ``f1`` and ``f2`` are arms 1 and 2).
    f => F64;
    /// (K, 6) the object's wrench Y = Σ L_i f_i (N, N·m).
    y => F64;
    /// (K,) load distribution c1 in force (arm 1's share).
    c1 => F64;
    /// (K, k) each arm's load share c_i in force (two arms: c1, 1 − c1).
    c => F64;
    /// (K, E) closure error (m, rad) the projection at the end of the previous step removed
    /// (zero at the first step), the blocks of ``eps``.
    closure_error => F64;
    /// (K,) kinetic + potential energy of arms and object (J).
    energy => F64;
    /// (K, 6) the controller's object pose error [p_d − p; log(R_d Rᵀ)] (m, rad); zeros with
    /// ZeroTorque.
    pose_error => F64;
    /// (K,) number of joints whose command was clipped to its effort limit.
    saturated => U32;
    /// (K, N12) per-joint limit flags, bits 1 = position outside [lower, upper], 2 = |q̇|
    /// beyond the velocity limit, 4 = the commanded torque clipped to the effort limit.
    limits => U8;
    /// (K,) how the controller chose ε_d: 0 fixed (the reference, or not a
    /// DecoupledController), 1 solved (the force policy's program, every grasp's margin in
    /// ``grasp_margin`` within 1e-4 of the policy's or above), 2 fallback (infeasible: its
    /// least-violating point), 3 violated (solved, but a grasp's margin fell more than 1e-4 below
    /// the policy's).
    force_policy => U8;
    /// (K, k) each grasp's margin against its contact model (one per arm, in order): in
    /// [-1, 1], below 0 where the grasp cannot hold the wrench its tool exerts; +inf for a rigid
    /// grasp.
    grasp_margin => F64;
    /// (K, k) what binds at each grasp, the index into ``chaindyn.GRASP_BINDINGS``: 0 none (a rigid grasp),
    /// 1 slip, 2 tilt, 3 yaw, 4 separation.
    grasp_binding => U8;
    /// (K, k) each grasp's normal force f_z (N, contact frame; > 0 presses).
    grasp_normal => F64;
    /// (K, k, 2) each grasp's centre of pressure (x, y) = (−τ_y / f_z, τ_x / f_z) (m, contact
    /// frame); zeros where f_z ≤ 0.
    grasp_cop => F64;
    /// (K, k) each grasp's slip since t = 0 on the frictional plant: the distance (m) its
    /// grasp frame's origin has moved in the tool frame; zeros on the welded plant.
    grasp_slip_distance => F64;
    /// (K, k) each grasp's slip angle since t = 0 on the frictional plant: the angle (rad) its
    /// grasp frame has turned in the tool frame; zeros on the welded plant.
    grasp_slip_angle => F64;
    /// (K, k, 6) each grasp's relative twist [v; ω] (m/s, rad/s) on the frictional plant: the
    /// object's grasp origin and rotation relative to the tool, tool axes; zeros on the welded
    /// plant.
    grasp_relative_twist => F64;
    /// (K, k, 4) each grasp's contact modes in the last step: 0 stick, 1 slip, 2 open, 3 no
    /// such contact (a patch has 4 corners, a point or a cup 1, a rigid grasp none); stick on
    /// the welded plant.
    grasp_contact_mode => U8;
], {
    /// (K, 6) wrench (N, N·m) arm 1's tool exerts on the object, at the tool origin: a view of
    /// ``f[:, 0]``.
    #[getter]
    fn f1<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.arm_wrench(py, 0)
    }
    /// (K, 6) the same for arm 2 (N, N·m): a view of ``f[:, 1]``.
    #[getter]
    fn f2<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.arm_wrench(py, 1)
    }
    /// The run in figures: a dict of peaks, RMS (sqrt of the mean square over the K rows) and
    /// final values, the same numbers as the core's ``RunSummary`` and the summary that
    /// ``chaindyn simulate`` prints. Errors are norms of the rows: ``pose_error`` and
    /// ``closure_error`` split into translation and rotation, ``eps - eps_ref`` into force and
    /// moment.
    ///
    /// - ``steps`` (int): K, the rows summarised; ``final_time_s`` (s): the last row's time.
    /// - ``max_pose_error_m``, ``rms_pose_error_m``, ``final_pose_error_m`` (m): |p_d − p|.
    /// - ``max_orientation_error_deg``, ``rms_orientation_error_deg``,
    ///   ``final_orientation_error_deg`` (deg): |log(R_d Rᵀ)|.
    /// - ``max_eps_force_error_n``, ``rms_eps_force_error_n``, ``final_eps_force_error_n`` (N):
    ///   the force part of |ε − ε_ref|.
    /// - ``max_eps_moment_error_nm``, ``rms_eps_moment_error_nm``, ``final_eps_moment_error_nm``
    ///   (N·m): its moment part.
    /// - ``max_eps_ref_force_n`` (N): the peak commanded squeeze, force part of |ε_ref|.
    /// - ``max_closure_error_m`` (m), ``max_closure_error_rad`` (rad): the peak closure error.
    /// - ``saturated_steps`` (int): rows with a torque clipped at its effort limit;
    ///   ``saturated_joint`` (int or None): the column of the joint clipped at the most rows,
    ///   ``saturated_joint_name`` (str or None), ``saturated_joint_steps`` (int).
    /// - for ``X`` in ``position_limit``, ``velocity_limit``: ``X_steps`` (int): rows with a joint
    ///   beyond that limit (the ``limits`` flags); ``X_joint`` (int or None): the column of the
    ///   joint furthest beyond it, ``X_joint_name`` (str or None), ``X_joint_steps`` (int): its rows
    ///   beyond, ``X_excess``: its largest excess (rad or m for a position, rad/s or m/s for a
    ///   velocity; 0.0 when no joint was beyond).
    /// - for ``G`` in ``grasp1``, ``grasp2`` (the grasps of arm 1 and arm 2, against their
    ///   contact models; the ``grasp_margin`` and ``grasp_binding`` channels): ``G_contact``
    ///   (str): "rigid", "patch", "point" or "suction"; ``G_min_margin``: the smallest margin
    ///   (inf for a rigid grasp, which has none); ``G_min_margin_time_s`` (s, or None for a
    ///   rigid grasp): the first row with it; ``G_min_margin_binding`` (str): what binds there
    ///   ("none" for a rigid grasp); ``G_slip_steps`` (int): rows with a negative margin (the
    ///   grasp cannot hold its wrench); ``G_first_slip_s`` (s, or None): the first such row;
    ///   ``G_first_slip_binding`` (str, "none" without one): what binds there;
    ///   ``G_final_slip_m`` (m): on the frictional plant the distance the grasp frame slid in
    ///   its tool by the last row (0.0 on the welded plant).
    /// - ``force_policy_solved_steps``, ``force_policy_fallback_steps``,
    ///   ``force_policy_violated_steps`` (int): rows whose ε_d the force policy's program
    ///   chose, rows where it was infeasible, and rows where its plan was solved but the
    ///   plant's wrenches missed its margin (``force_policy`` 1, 2 and 3).
    /// - for ``A`` in ``arm1``, ``arm2``, how close the arm came to its limits (also when it
    ///   stayed inside them), over its joints with a finite limit of each kind (None when it
    ///   has none): ``A_peak_torque_pct`` (%) and ``A_peak_torque_joint`` (str): the peak |τ|
    ///   (``tau``: the clipped command minus the joint damping, so that it may pass 100 % a little)
    ///   as a percentage of the effort limit and the joint where it was highest;
    ///   ``A_peak_velocity_pct`` (%) and ``A_peak_velocity_joint``: the same for |q̇| and the
    ///   velocity limit; ``A_min_position_margin`` (rad or m, negative beyond the limit),
    ///   ``A_min_position_margin_joint`` and ``A_min_position_margin_unit`` (``"rad"`` or
    ///   ``"m"``): the smallest distance to a position limit, ``min(q − lower, upper − q)``.
    ///
    /// ``chaindyn.format_summary(record.summary())`` turns the dict into the text ``chaindyn
    /// simulate`` prints.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::summary::fields_dict(py, csim::RunSummary::fields_for(self.arms), &self.summary)
    }
    /// Per-joint counts of the rows with each limit flag: a dict with the keys ``position``,
    /// ``velocity`` and ``torque``, each an (N12,) int64 array.
    fn limit_counts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let limits = self.arrays[channel_index(Record::CHANNELS, "limits")].bind(py);
        crate::summary::limit_counts(py, limits.cast::<PyArray2<u8>>()?)
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let r = slf.get();
        let mut record = Record::with_arms(r.dof, r.arms);
        crate::convert::fill_columns(slf.py(), "SimulationRecord", Record::CHANNELS, &r.arrays, record.columns_mut())?;
        pickle::reduce_saved(slf, &RecordWithSummary { record, summary: r.summary.clone() })
    }
    /// The record of ``__reduce__``'s state, restored by the core.
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let s = pickle::restore::<RecordWithSummary<Record>>("SimulationRecord", state)?;
        Self::from_parts(py, &s.record, s.summary)
    }
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let t = self.arrays[0].bind(py).cast::<PyArray1<f64>>()?.to_vec()?;
        let span = match (t.first(), t.last()) {
            (Some(a), Some(b)) => format!(", t=[{a:.4}, {b:.4}]"),
            _ => String::new(),
        };
        Ok(format!("SimulationRecord(steps={}, dof={}{span})", t.len(), self.dof))
    }
}}

impl SimulationRecord {
    /// Arm `i`'s tool wrenches, `f[:, i]` (a view of the channel `f`).
    fn arm_wrench<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        let f = self.arrays[channel_index(Record::CHANNELS, "f")].bind(py);
        f.get_item((pyo3::types::PySlice::full(py), i))
    }
}

// --- the simulation ---------------------------------------------------------------------

/// Two arms holding an object (``plant``, the true model) driven by a controller,
/// integrated at a fixed step dt; after every step the state is projected back onto the
/// closed chain (docs/theory.md §7). The controller's measured wrenches are the plant's contact
/// wrenches of the previous step. A plant of k > 2 arms (``DualArm.from_arms``) runs the same
/// way: its record holds every arm (``f`` (K, k, 6), ``eps`` (K, 6(k − 1)), ...), its summary
/// a ``graspI_*`` and an ``armI_*`` group per arm, and it pickles bit for bit.
///
/// The simulation takes a **copy** of the controller at construction (and of the plant):
/// changing ``controller`` afterwards does not affect it; ``sim.controller`` gives a copy of
/// the simulation's own (its integral, its ``last`` diagnostics) and setting
/// ``sim.controller = c`` installs a copy of ``c`` from the next step on.
///
/// ``run`` releases the GIL, so other Python threads run meanwhile; touching the same
/// Simulation from another thread during a run (any method, ``run_batch`` included) raises
/// RuntimeError ("Already borrowed").
///
/// dt > 0 (s). integrator: "rk4" (classical Runge–Kutta, torque held over the step) or
/// "euler" (semi-implicit: q̇ += h q̈; q += h q̇). q0 (N12,): default the controller's q0
/// (required with ZeroTorque and TorqueReplay); qd0 (N12,): default zeros; both are projected onto the
/// closed chain first. damping (N12,) ≥ 0: viscous joint damping (default: the URDF's
/// ``<dynamics damping>``). torque_limits: clip commands to the URDF effort limits.
/// record_every: record every k-th step (1 to 10¹²). max_closure_error: a closure error before
/// projection above this stops the run. projection_tol: closure tolerance of the
/// projection. limits: "report" (flag the rows with a joint beyond a limit in
/// ``record.limits``) or "stop" (end the run at the first such row, raising LimitError).
/// on_slip: "report" (record each grasp's margin against the plant object's contacts in
/// ``record.grasp_margin``) or "stop" (end the run at the first row with a negative margin,
/// raising SlipError). grasp_plant: "welded" (every grasp a weld: the closed chain) or
/// "frictional" (the object a free rigid body held by its grasps' contacts with Coulomb
/// friction, docs/frictional_plant.md; two arms; ``integrator`` applies to the welded plant
/// only); the record's ``grasp_slip_distance``, ``grasp_slip_angle``,
/// ``grasp_relative_twist`` and ``grasp_contact_mode`` then say how each grasp slips.
/// on_drop: on the frictional plant, once the object has dropped out of the hands, "stop"
/// (raise DropError at that row) or "continue" (let it fall 0.5 s more, then raise DropError).
///
/// ValueError naming the argument for a bad option or a controller for another number of
/// joints; ModelError naming the arm, joint, value and limit if q0 or qd0 (as given, or
/// projected) is outside a position limit or beyond a velocity limit; DynamicsError if q0
/// cannot be brought onto the closed chain.
///
/// Pickles at any point of a run (plant, controller with its state, options, the current
/// state with its evaluation, the record, and what ``run_batch`` starts from): the copy
/// continues bit for bit as the original, e.g. in a ``multiprocessing`` worker. A simulation
/// on the frictional plant refuses to pickle (ValueError): its state does not hold the free
/// object's.
#[pyclass(module = "chaindyn")]
pub struct Simulation {
    inner: sim::Simulation<ChainController>,
    /// The plant and the controller as given (before any step), for `run_batch`.
    start: (DualArmModel, ChainController),
}

impl Simulation {
    fn record_object<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, SimulationRecord>> {
        Bound::new(py, SimulationRecord::from_core(py, self.inner.record(), self.inner.plant())?)
    }
}

#[pymethods]
impl Simulation {
    #[new]
    // The defaults are the core's (`SimOptions::DEFAULT`); the text signature shows them to
    // Python (tests/python/test_stubs_docs.py compares it, and the stub, with `_defaults()`).
    #[pyo3(signature = (plant, controller, dt=SimOptions::DEFAULT.dt, integrator=SimOptions::DEFAULT.integrator.name(), q0=None, qd0=None, damping=None, torque_limits=SimOptions::DEFAULT.torque_limits, record_every=crate::convert::Count::of(SimOptions::DEFAULT.record_every as i64), max_closure_error=SimOptions::DEFAULT.max_closure_error, projection_tol=SimOptions::DEFAULT.projection_tol, limits=SimOptions::DEFAULT.limits.name(), on_slip=SimOptions::DEFAULT.on_slip.name(), grasp_plant=SimOptions::DEFAULT.plant.name(), on_drop=SimOptions::DEFAULT.on_drop.name()), text_signature = "(plant, controller, dt=1e-3, integrator=\"rk4\", q0=None, qd0=None, damping=None, torque_limits=True, record_every=1, max_closure_error=1e-3, projection_tol=1e-12, limits=\"report\", on_slip=\"report\", grasp_plant=\"welded\", on_drop=\"stop\")")]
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
        record_every: crate::convert::Count,
        max_closure_error: f64,
        projection_tol: f64,
        limits: &str,
        on_slip: &str,
        grasp_plant: &str,
        on_drop: &str,
    ) -> PyResult<Self> {
        let model = plant.model().clone();
        let n = model.dof();
        let ctrl = controller_arg(controller, n, dt)?;
        let integrator = named(Integrator::parse(integrator), "integrator")?;
        let record_every = record_every.within("record_every", 1, chaindyn::MAX_RUN_STEPS as usize)?;
        let damping = damping.map(|d| vector(d, "damping", n)).transpose()?;
        let options = SimOptions {
            dt,
            integrator,
            damping,
            torque_limits,
            projection_tol,
            max_closure_error,
            record_every,
            limits: named(csim::LimitPolicy::parse(limits), "limits")?,
            on_slip: named(csim::SlipPolicy::parse(on_slip), "on_slip")?,
            plant: named(csim::GraspPlant::parse(grasp_plant), "grasp_plant")?,
            on_drop: named(csim::DropPolicy::parse(on_drop), "on_drop")?,
            ..SimOptions::DEFAULT
        };
        options.check(n).map_err(sim_options_error)?;
        let q0 = match (q0, &ctrl) {
            (Some(q), _) => vector(q, "q0", n)?,
            (None, ChainController::Decoupled(c)) => c.q0().to_vec(),
            (None, ChainController::Zero(_)) => return Err(PyValueError::new_err("q0: required with a ZeroTorque controller (it has no q0)")),
            (None, ChainController::Replay(_)) => return Err(PyValueError::new_err("q0: required with a TorqueReplay controller (it has no q0)")),
        };
        let qd0 = match qd0 {
            Some(v) => vector(v, "qd0", n)?,
            None => vec![0.0; n],
        };
        let start = (model.clone(), ctrl.clone());
        let inner = guard(py, || sim::Simulation::new(model, ctrl, options, &q0, &qd0))?;
        Ok(Simulation { inner, start })
    }

    /// The core's state of the simulation, with what ``run_batch`` starts from: the state of
    /// the controller last given and the plant's shares as given (c1, a float, for two arms;
    /// the list of every arm's share for more).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>, Bound<'py, PyBytes>, Bound<'py, PyAny>))> {
        let py = slf.py();
        let s = slf.try_borrow()?;
        if s.inner.frictional().is_some() {
            return Err(PyValueError::new_err(
                "Simulation: a run on the frictional plant (grasp_plant=\"frictional\") cannot be pickled: its state does not hold the free object's pose, velocity and stick anchors, so a copy would not continue as the original",
            ));
        }
        let f = slf.as_any().get_type().into_any().getattr("_from_state")?;
        let plant = &s.start.0;
        let shares = if plant.arm_count() == 2 { plant.c1().into_pyobject(py)?.into_any() } else { PyList::new(py, plant.c())?.into_any() };
        Ok((f, (PyBytes::new(py, &s.inner.to_bytes()), PyBytes::new(py, &s.start.1.to_bytes()), shares)))
    }

    /// The simulation of ``__reduce__``'s state, restored by the core.
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, py: Python<'_>, state: &Bound<'_, PyAny>, start_controller: &Bound<'_, PyAny>, start_c: &Bound<'_, PyAny>) -> PyResult<Self> {
        const C: &str = "Simulation";
        let inner = pickle::restore::<sim::Simulation<ChainController>>(C, state)?;
        let start_ctrl = pickle::restore::<ChainController>(C, start_controller)?;
        let n = inner.plant().dof();
        if start_ctrl.dof() != n {
            return Err(pickle::state_error(C, format!("a starting controller of {} joints for a plant of {n}", start_ctrl.dof())));
        }
        let mut start_plant = inner.plant().clone();
        // Two arms: c₁ (c₂ = 1 − c₁, as the plant was built); more: every arm's share.
        if start_plant.arm_count() == 2 {
            let c1: f64 = start_c.extract()?;
            guard(py, || start_plant.set_c1(c1))?;
        } else {
            let c: Vec<f64> = start_c.extract()?;
            if c.len() != start_plant.arm_count() {
                return Err(pickle::state_error(C, format!("{} starting shares for a plant of {} arms", c.len(), start_plant.arm_count())));
            }
            guard(py, || start_plant.set_shares(&c))?;
        }
        Ok(Simulation { inner, start: (start_plant, start_ctrl) })
    }

    /// Advance by round(duration / dt) steps, with the GIL released; returns the whole
    /// record so far (a new SimulationRecord). Raises SimulationError, whose ``record`` holds
    /// everything up to the failing step, if the run diverges; the simulation should then be
    /// discarded. Refused before any step: ValueError for a duration that is not finite or
    /// is negative, or more than 10¹² steps, or for a TorqueReplay controller whose schedule
    /// has no row for the run's last state; MemoryError (naming the rows and bytes) if the
    /// record would grow past 8 GiB (``chaindyn.MAX_RECORD_BYTES``) or cannot be allocated
    /// — pass ``record_every`` to the constructor or run in shorter pieces. After the run,
    /// MemoryError (naming the channel and the bytes) if numpy cannot allocate the returned
    /// record's arrays; the simulation has then advanced and keeps its record.
    fn run<'py>(&mut self, py: Python<'py>, duration: f64) -> PyResult<Bound<'py, SimulationRecord>> {
        if let ChainController::Replay(r) = &self.inner.controller {
            // A schedule too short for the run is refused before any step (the core would stop
            // at the first state without a row).
            let dt = self.inner.options().dt;
            if let Ok(steps) = RunLengthError::steps(duration, dt) {
                let first = (self.inner.time() / dt).round() as usize;
                if first.saturating_add(steps) >= r.rows() {
                    return Err(PyValueError::new_err(format!(
                        "duration: a run of {steps} steps from row {first} of the torque schedule needs rows up to {}; it has {} (t = 0 to {:?} s)",
                        first.saturating_add(steps),
                        r.rows(),
                        (r.rows() - 1) as f64 * dt
                    )));
                }
            }
        }
        let sim = &mut self.inner;
        let result = detached(py, || sim.run(duration))?;
        if let Err(sim::SimError::RunLength(e)) = result {
            return Err(run_length_error(e));
        }
        let record = self.record_object(py)?;
        match result {
            Ok(()) => Ok(record),
            Err(e) => Err(simulation_error(py, e, record.into_any())),
        }
    }

    /// B copies of this simulation started from q0 (B, N12) (and qd0 (B, N12), default
    /// zeros; projected onto the closed chain like ``q0``), run for ``duration`` seconds in
    /// parallel with the GIL released. Each copy has this simulation's plant and options and
    /// a fresh copy of the controller it was given (at construction, or the last one set
    /// through ``controller``), and starts at t = 0: run b is exactly ``Simulation(plant,
    /// controller, q0=q0[b], qd0=qd0[b], ...).run(duration)``. This simulation does not move.
    ///
    /// Returns the channels of ``SimulationRecord`` stacked over the runs: ``t``, ``c1``,
    /// ``energy``, ``saturated``, ``force_policy`` (B, K); ``q``, ``qd``, ``tau``,
    /// ``limits`` (B, K, N12); ``object_pose`` (B, K, 4, 4); ``object_twist``, ``eps``,
    /// ``eps_ref``, ``y``, ``closure_error``, ``pose_error`` (B, K, 6); ``f`` (B, K, 2, 6)
    /// (the record's ``f1``, ``f2`` are ``f[:, :, 0]``, ``f[:, :, 1]``); ``c``,
    /// ``grasp_margin``, ``grasp_binding``, ``grasp_normal``, ``grasp_slip_distance``,
    /// ``grasp_slip_angle`` (B, K, 2); ``grasp_cop`` (B, K, 2, 2); ``grasp_relative_twist``
    /// (B, K, 2, 6); ``grasp_contact_mode`` (B, K, 2, 4). The first failing run raises (its
    /// message starts with ``"run b: "``,
    /// attribute ``index``): SimulationError with that run's ``record`` if it diverged,
    /// DynamicsError if its q0 cannot be closed; MemoryError if the stacked records cannot
    /// be allocated.
    #[pyo3(signature = (q0, duration, qd0=None, threads=None))]
    fn run_batch<'py>(
        slf: &Bound<'py, Self>,
        q0: &Bound<'py, PyAny>,
        duration: f64,
        qd0: Option<&Bound<'py, PyAny>>,
        threads: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let ((plant, ctrl), options) = {
            let s = slf.try_borrow()?;
            (s.start.clone(), s.inner.options().clone())
        };
        let n = plant.dof();
        let steps = RunLengthError::steps(duration, options.dt).map_err(run_length_error)?;
        let (threads, b, q0, qd0) = match qd0 {
            Some(qd0) => {
                let (threads, b, [q0, qd0]) = batch_args(threads, [(q0, "q0"), (qd0, "qd0")], n)?;
                (threads, b, q0, qd0)
            }
            None => {
                let (threads, b, [q0]) = batch_args(threads, [(q0, "q0")], n)?;
                (threads, b, q0, try_zeros(b, n, &format!("qd0: cannot allocate the default zeros of {b} rows"))?)
            }
        };
        // The B records, held at once and stacked, must fit together.
        let rows = (steps / options.record_every + 2).saturating_mul(b);
        RunLengthError::check_record(0, rows, Record::for_plant(&plant).bytes_per_row()).map_err(run_length_error)?;
        let runs: Vec<usize> = (0..b).collect();
        // A failed run: its error and its record (none if it could not start).
        let run = |&i: &usize| -> Result<Record, Box<(sim::SimError, Option<Record>)>> {
            let r = i * n..(i + 1) * n;
            let mut s = sim::Simulation::new(plant.clone(), ctrl.clone(), options.clone(), &q0[r.clone()], &qd0[r]).map_err(|e| Box::new((e, None)))?;
            match s.run(duration) {
                Ok(()) => Ok(s.take_record()),
                Err(e) => Err(Box::new((e, Some(s.take_record())))),
            }
        };
        let results = detached(py, || batch::with_threads(threads, || batch::map(&runs, run)))?.map_err(pool_error)?;
        let mut records = Vec::with_capacity(b);
        for (i, result) in results.into_iter().enumerate() {
            match result.map_err(|e| *e) {
                Ok(record) => records.push(record),
                Err((e, None)) => return Err(indexed(py, e.into_py_err(py), "run", "index", i)),
                Err((e, Some(record))) => {
                    let record = Bound::new(py, SimulationRecord::from_core(py, &record, &plant)?)?;
                    return Err(indexed(py, simulation_error(py, e, record.into_any()), "run", "index", i));
                }
            }
        }
        stacked(py, &records, n, plant.arm_count())
    }

    /// One step of dt: the current state is recorded (unless it already is) and integrated.
    /// Raises SimulationError (with `.record`) if it diverges, LimitError with limits="stop",
    /// SlipError with on_slip="stop".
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

    /// The Jacobians of one step of this simulation (docs/derivatives.md §8) with the torque
    /// ``tau`` (N12,) held over it, from the state ``(q, qd)`` (N12 each, taken as given: not
    /// projected; by default the simulation's current state). The step is the simulator's own
    /// (its integrator, dt, plant with its current c1, damping, effort limits, projections),
    /// open loop: the controller is not called, and nothing of the simulation changes. A dict:
    /// ``q``, ``qd`` (N12,), the state x₊ = (q₊, q̇₊) the step reaches (bit for bit what
    /// ``step`` reaches from that state when the controller commands ``tau``); ``dx_dx``
    /// (2·N12, 2·N12), ∂x₊/∂x with x = (q, q̇) stacked, and ``dx_du`` (2·N12, N12), ∂x₊/∂u
    /// (iLQR's f_x and f_u; row = output entry, column = input entry, as Pinocchio; a column
    /// of a torque the effort limit clips is zero). Raises ValueError for a bad argument,
    /// SimulationError (with `.record`) if the step diverges or its projection fails.
    #[pyo3(signature = (tau, q=None, qd=None))]
    fn step_derivatives<'py>(&self, py: Python<'py>, tau: &Bound<'py, PyAny>, q: Option<&Bound<'py, PyAny>>, qd: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.plant().dof();
        let tau = vector(tau, "tau", n)?;
        let q = q.map(|v| vector(v, "q", n)).transpose()?.unwrap_or_else(|| self.inner.q().to_vec());
        let qd = qd.map(|v| vector(v, "qd", n)).transpose()?.unwrap_or_else(|| self.inner.qd().to_vec());
        let sim = &self.inner;
        let mut ws = sim::StepDerivatives::new(sim.plant());
        let result = {
            let ws = &mut ws;
            detached(py, || sim.step_derivatives_at(&q, &qd, &tau, ws))?
        };
        if let Err(e) = result {
            let record = self.record_object(py)?;
            return Err(simulation_error(py, e, record.into_any()));
        }
        let out = PyDict::new(py);
        out.set_item("q", out_vector(py, &ws.q))?;
        out.set_item("qd", out_vector(py, &ws.qd))?;
        out.set_item("dx_dx", checked_matrix(py, "dx_dx", &ws.dx_dx)?)?;
        out.set_item("dx_du", checked_matrix(py, "dx_du", &ws.dx_du)?)?;
        Ok(out)
    }

    /// The Jacobians of one closed-loop step with the simulation's decoupled controller
    /// attached (docs/derivatives.md §11): the controller is called once, at the step's start,
    /// and its torque held over the step, so x₊ = Φ(x, τ(x, r)). From the state ``(q, qd)``
    /// (N12 each, taken as given; by default the simulation's current state), at the
    /// simulation's time, with the controller's run state (its internal-force integral) and
    /// the wrist wrenches the next step's call is given (held fixed). A dict: ``q``, ``qd``
    /// (N12,), the state the step reaches; ``tau`` (N12,), the torque the controller commands
    /// there; ``dx_dx`` (2·N12, 2·N12), ∂x₊/∂x with the controller in the loop; ``dx_dref``
    /// (2·N12, 24), ∂x₊/∂r for the references of the call, columns p_d (3), the orientation
    /// as a world rotation vector δθ with R_d ← exp([δθ]×) R_d (3), v_d (6), a_d (6) of the
    /// pose sample, then eps_ref (6, object frame); ``dx_dintegral`` (2·N12, 6), ∂x₊/∂I for
    /// the integral ∫(ε_d − ε_m)dt the call starts from; ``dtau_dx`` (N12, 2·N12),
    /// ``dtau_dref`` (N12, 24), ``dtau_dintegral`` (N12, 6), the controller's; ``dx_dx_open``
    /// and ``dx_du``, the open-loop step's Φ_x and Φ_u. Nothing of the simulation changes.
    /// Raises ValueError for a bad argument; SimulationError (with `.record`) for a
    /// controller other than the decoupled one, a force policy other than the default, a
    /// state already evaluated with measured wrenches (after ``run`` or ``record_state``:
    /// ``step`` first), or a step that diverges or whose projection fails.
    #[pyo3(signature = (q=None, qd=None))]
    fn controlled_step_derivatives<'py>(&self, py: Python<'py>, q: Option<&Bound<'py, PyAny>>, qd: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
        use chaindyn::sim::Controller as _;
        let n = self.inner.plant().dof();
        let q = q.map(|v| vector(v, "q", n)).transpose()?.unwrap_or_else(|| self.inner.q().to_vec());
        let qd = qd.map(|v| vector(v, "qd", n)).transpose()?.unwrap_or_else(|| self.inner.qd().to_vec());
        let sim = &self.inner;
        let Some(controller) = sim.controller.decoupled() else {
            let e = sim::SimError::ClosedChain { time: sim.time(), source: chaindyn::ClosedChainError::NoDerivatives { what: "a controller other than the decoupled one" } };
            let record = self.record_object(py)?;
            return Err(simulation_error(py, e, record.into_any()));
        };
        let mut ws = sim::ControlledStepDerivatives::new(sim.plant(), controller);
        let result = {
            let ws = &mut ws;
            detached(py, || sim.controlled_step_derivatives_from(&q, &qd, ws))?
        };
        if let Err(e) = result {
            let record = self.record_object(py)?;
            return Err(simulation_error(py, e, record.into_any()));
        }
        let out = PyDict::new(py);
        out.set_item("q", out_vector(py, &ws.step.q))?;
        out.set_item("qd", out_vector(py, &ws.step.qd))?;
        out.set_item("tau", out_vector(py, ws.control.tau.as_slice()))?;
        out.set_item("dx_dx", checked_matrix(py, "dx_dx", &ws.dx_dx)?)?;
        out.set_item("dx_dref", checked_matrix(py, "dx_dref", &ws.dx_dref)?)?;
        out.set_item("dx_dintegral", checked_matrix(py, "dx_dintegral", &ws.dx_dintegral)?)?;
        out.set_item("dtau_dx", checked_matrix(py, "dtau_dx", ws.dtau_dx())?)?;
        out.set_item("dtau_dref", checked_matrix(py, "dtau_dref", &ws.control.dtau_dref)?)?;
        out.set_item("dtau_dintegral", checked_matrix(py, "dtau_dintegral", &ws.control.dtau_dintegral)?)?;
        out.set_item("dx_dx_open", checked_matrix(py, "dx_dx_open", &ws.step.dx_dx)?)?;
        out.set_item("dx_du", checked_matrix(py, "dx_du", &ws.step.dx_du)?)?;
        Ok(out)
    }

    /// ``step_derivatives`` of B states with B torques: tau, q, qd (B, N12) → a dict of ``q``,
    /// ``qd`` (B, N12), ``dx_dx`` (B, 2·N12, 2·N12) and ``dx_du`` (B, 2·N12, N12); row b is
    /// exactly ``step_derivatives(tau[b], q=q[b], qd=qd[b])`` (e.g. a whole trajectory
    /// linearised in one call). Runs over ``threads`` threads (None: every core) with the GIL
    /// released. Raises ValueError for a bad shape or a non-finite entry (naming its row),
    /// and, as ``step_derivatives`` raises it, SimulationError (with `.record`) if a row's step
    /// diverges or its projection fails, naming the first failing row (message ``row b: ...``,
    /// attribute ``.row``); MemoryError if an output cannot be allocated.
    #[pyo3(signature = (tau, q, qd, threads=None))]
    fn step_derivatives_batch<'py>(&self, py: Python<'py>, tau: &Bound<'py, PyAny>, q: &Bound<'py, PyAny>, qd: &Bound<'py, PyAny>, threads: Option<&Bound<'_, PyAny>>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.plant().dof();
        let (threads, b, [tau, q, qd]) = batch_args(threads, [(tau, "tau"), (q, "q"), (qd, "qd")], n)?;
        let zeros = |name: &str, w: usize| try_zeros(b, w, &format!("{name}: cannot allocate the output of {b} rows"));
        let (mut oq, mut oqd, mut ox, mut ou) = (zeros("q", n)?, zeros("qd", n)?, zeros("dx_dx", 4 * n * n)?, zeros("dx_du", 2 * n * n)?);
        let sim = &self.inner;
        let result = detached(py, || {
            batch::with_threads(threads, || {
                let out = batch::StepDerivativesOut { q: &mut oq, qd: &mut oqd, dx_dx: &mut ox, dx_du: &mut ou };
                batch::step_derivatives(sim, &q, &qd, &tau, out)
            })
        })?;
        match result {
            Ok(Ok(())) => {}
            // The failing row's error as the single call raises it (`SimulationError` with the
            // record, a closed-chain failure as its cause), named by its row.
            Ok(Err(e)) => {
                let record = self.record_object(py)?;
                return Err(indexed(py, simulation_error(py, e.source, record.into_any()), "row", "row", e.row));
            }
            Err(e) => return Err(pool_error(e)),
        }
        let d = PyDict::new(py);
        d.set_item("q", checked_rows(py, "q", oq, b, [b, n])?)?;
        d.set_item("qd", checked_rows(py, "qd", oqd, b, [b, n])?)?;
        d.set_item("dx_dx", checked_rows(py, "dx_dx", ox, b, [b, 2 * n, 2 * n])?)?;
        d.set_item("dx_du", checked_rows(py, "dx_du", ou, b, [b, 2 * n, n])?)?;
        Ok(d)
    }

    /// Record the current state as a run's final row (what `run` ends with): the controller
    /// is evaluated there once, and the next step applies that torque. After S calls of
    /// `step`, this gives the record its (S + 1)-th row. Raises LimitError with limits="stop",
    /// SlipError with on_slip="stop".
    fn record_state(&mut self, py: Python<'_>) -> PyResult<()> {
        let sim = &mut self.inner;
        match detached(py, || sim.record_state())? {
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

    /// (N12,) current joint positions.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        out_vector(py, self.inner.q())
    }

    /// (N12,) current joint velocities.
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
            ChainController::Decoupled(c) => Ok(Py::new(py, DecoupledController { inner: c.clone() })?.into_any()),
            ChainController::Zero(z) => Ok(Py::new(py, ZeroTorque { dof: z.0.len() })?.into_any()),
            ChainController::Replay(r) => Ok(Py::new(py, TorqueReplay { inner: r.clone() })?.into_any()),
        }
    }
    #[setter]
    fn set_controller(&mut self, controller: &Bound<'_, PyAny>) -> PyResult<()> {
        let ctrl = controller_arg(controller, self.inner.plant().dof(), self.inner.options().dt)?;
        self.start.1 = ctrl.clone();
        self.inner.set_controller(ctrl);
        Ok(())
    }

    /// A copy of the plant's model.
    #[getter]
    fn plant(&self) -> DualArm {
        DualArm::from_model(self.inner.plant().clone())
    }

    /// The time step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.options().dt
    }

    /// "rk4" or "euler".
    #[getter]
    fn integrator(&self) -> &'static str {
        self.inner.options().integrator.name()
    }

    fn __repr__(&self) -> String {
        let kind = match self.inner.controller {
            ChainController::Decoupled(_) => "DecoupledController",
            ChainController::Zero(_) => "ZeroTorque",
            ChainController::Replay(_) => "TorqueReplay",
        };
        format!(
            "Simulation(time={:.4}, dt={:?}, integrator='{}', controller={kind}, recorded={})",
            self.inner.time(),
            self.inner.options().dt,
            self.integrator(),
            self.inner.record().len()
        )
    }
}

/// The channels of `records` (B runs of K recorded steps each) stacked along a leading batch
/// axis, by the names, shapes and dtypes of the core's schema (those of `SimulationRecord`).
fn stacked<'py>(py: Python<'py>, records: &[Record], n: usize, arms: usize) -> PyResult<Bound<'py, PyDict>> {
    let (b, k) = (records.len(), records.first().map_or(0, Record::len));
    // Each channel is copied straight into a fresh numpy array (a `MemoryError` naming it if
    // numpy cannot allocate it), with no intermediate Rust buffer.
    let columns: Vec<_> = records.iter().map(Record::columns).collect();
    let shape = Record::with_arms(n, arms);
    let size = |s: &str| shape.size(s);
    let d = PyDict::new(py);
    for (i, c) in Record::CHANNELS.iter().enumerate() {
        let what = format!("run_batch: cannot allocate channel '{}' of {b} runs of {k} rows", c.name);
        let of_channel: Vec<_> = columns.iter().map(|cols| cols[i]).collect();
        d.set_item(c.name, column_array(py, &what, channel_shape(c, &[b, k], size), c.dtype, &of_channel)?)?;
    }
    Ok(d)
}

/// The channels of ``SimulationRecord`` (and of the dicts of ``to_dict()`` and
/// ``Simulation.run_batch``), in order, as the core describes them once: a list of dicts with
/// the keys ``name``, ``shape`` (a row's shape after the leading K: a tuple of ints and of the
/// size names ``"N12"``; ``()`` for a scalar per row), ``dtype`` (numpy's name: ``"float64"``,
/// ``"uint8"``, ``"int64"``), ``unit`` and ``doc`` (one line).
#[pyfunction]
pub fn record_schema(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    schema_list(py, Record::CHANNELS, false)
}

/// The channels of ``ContactRecord`` (and of its ``to_dict()``), in order, as the core
/// describes them once: dicts as those of ``record_schema()``, the sizes ``"n"`` (the robot's
/// joints), ``"nq_e"``, ``"nv_e"`` (the environment's coordinates), ``"d"`` and ``"6-d"`` in the
/// shapes, ``"bool"`` among the dtypes, and the key ``optional``: True for the channels only a
/// compliant wrist fills (a rigid arm's record has rows of no entries there).
#[pyfunction]
pub fn contact_record_schema(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    schema_list(py, csim::ContactRecord::CHANNELS, true)
}

/// A schema's channels as a list of dicts (`optional`: with that key).
fn schema_list<'py>(py: Python<'py>, channels: &[chaindyn::sim::schema::ChannelInfo], optional: bool) -> PyResult<Bound<'py, PyList>> {
    use chaindyn::sim::schema::{Dim, Dtype};
    let out = PyList::empty(py);
    for c in channels {
        let mut dims = Vec::with_capacity(c.shape.len());
        for d in c.shape {
            dims.push(match *d {
                Dim::Fixed(k) => k.into_pyobject(py)?.into_any(),
                Dim::Size(s) => s.into_pyobject(py)?.into_any(),
                Dim::Less(k, s) => format!("{k}-{s}").into_pyobject(py)?.into_any(),
            });
        }
        let shape = pyo3::types::PyTuple::new(py, dims)?;
        let dtype = match c.dtype {
            Dtype::F64 => "float64",
            Dtype::U8 => "uint8",
            Dtype::U32 => "int64",
            Dtype::Bool => "bool",
        };
        let d = PyDict::new(py);
        d.set_item("name", c.name)?;
        d.set_item("shape", shape)?;
        d.set_item("dtype", dtype)?;
        d.set_item("unit", c.unit)?;
        d.set_item("doc", c.doc)?;
        if optional {
            d.set_item("optional", c.optional)?;
        }
        out.append(d)?;
    }
    Ok(out)
}

// --- many simulations at once -------------------------------------------------------------

/// Run every simulation (closed-chain and contact ones, mixed as needed: other scenarios,
/// gains, masses, initial states) for ``duration`` seconds, in parallel over ``threads``
/// threads with the GIL released; each advances exactly as ``sim.run(duration)`` would and
/// its record comes back in the input order. A run that stops: ``on_error="raise"`` raises
/// the first failing run's exception (as its ``run`` raises it, message prefixed
/// ``"run i: "``, attribute ``index``) after every run is done; ``on_error="return"`` puts
/// that exception object in the run's place. ValueError if a simulation is listed twice,
/// RuntimeError if one is running in another thread; TypeError for anything else than a
/// simulation. Durations and record sizes are refused as ``Simulation.run`` refuses them.
#[pyfunction]
#[pyo3(signature = (simulations, duration, threads=None, on_error="raise"))]
pub fn run_simulations<'py>(
    py: Python<'py>,
    simulations: &Bound<'py, PyAny>,
    duration: f64,
    threads: Option<&Bound<'_, PyAny>>,
    on_error: &str,
) -> PyResult<Bound<'py, PyList>> {
    RunLengthError::check_duration(duration).map_err(run_length_error)?;
    let threads = crate::convert::threads(threads)?;
    let raise = match on_error {
        "raise" => true,
        "return" => false,
        other => return Err(PyValueError::new_err(format!("on_error: expected 'raise' or 'return', got '{other}'"))),
    };
    let items = simulations
        .try_iter()
        .map_err(|_| PyTypeError::new_err("simulations: expected a sequence of chaindyn.Simulation or chaindyn.ContactSimulation"))?;
    // The closed-chain and the contact simulations, each with its index in the list.
    let mut chains: Vec<(usize, PyRefMut<'py, Simulation>)> = Vec::new();
    let mut contacts: Vec<(usize, PyRefMut<'py, ContactSimulation>)> = Vec::new();
    let mut seen: Vec<usize> = Vec::new();
    for (i, item) in items.enumerate() {
        let item = item?;
        let ptr = item.as_ptr() as usize;
        let twice = seen.contains(&ptr);
        seen.push(ptr);
        // Listed twice: the caller's mistake (ValueError); borrowed elsewhere: a run or another
        // call in progress in another thread (RuntimeError, as for the methods themselves).
        let busy = || {
            if twice {
                PyValueError::new_err(format!("simulations[{i}]: already in use (listed twice)"))
            } else {
                PyRuntimeError::new_err(format!("simulations[{i}]: already in use (running in another thread)"))
            }
        };
        if let Ok(s) = item.cast::<Simulation>() {
            chains.push((i, s.try_borrow_mut().map_err(|_| busy())?));
        } else if let Ok(s) = item.cast::<ContactSimulation>() {
            contacts.push((i, s.try_borrow_mut().map_err(|_| busy())?));
        } else {
            let kind = item.get_type().name().map(|n| n.to_string()).unwrap_or_default();
            return Err(PyTypeError::new_err(format!("simulations[{i}]: expected a chaindyn.Simulation or chaindyn.ContactSimulation, got {kind}")));
        }
    }
    // Every run is refused before any starts, as `sim.run` would refuse it (in the list's
    // order: the closed-chain ones are refused by their own run, after the checks above).
    for (_, s) in &contacts {
        RunLengthError::steps(duration, s.inner_dt()).map_err(run_length_error)?;
    }
    // Both kinds at once, each through the core's one batch runner.
    let (chain_results, contact_results) = {
        let mut c: Vec<&mut sim::Simulation<ChainController>> = chains.iter_mut().map(|(_, s)| &mut s.inner).collect();
        let mut k: Vec<&mut csim::ContactSimulation<crate::contact::Traj>> = contacts.iter_mut().map(|(_, s)| &mut s.inner).collect();
        detached(py, || batch::with_threads(threads, || batch::join(|| batch::run_simulators(&mut c, duration), || batch::run_simulators(&mut k, duration))))?
            .map_err(pool_error)?
    };
    let out = PyList::empty(py);
    let (mut chains, mut contacts) = (chains.iter().zip(chain_results).peekable(), contacts.iter().zip(contact_results).peekable());
    for i in 0..seen.len() {
        // Run i is the next closed-chain one or the next contact one, in the list's order.
        let (record, err) = match chains.next_if(|((j, _), _)| *j == i) {
            Some(((_, s), result)) => {
                let record = s.record_object(py)?.into_any();
                let err = result.err().map(|e| simulation_error(py, e, record.clone()));
                (record, err)
            }
            None => {
                // invariant: every index of the list is a closed-chain or a contact simulation.
                let ((_, s), result) = contacts.next().expect("each run is of one of the two kinds");
                let record = s.record_object(py)?.into_any();
                let err = result.err().map(|e| contact_run_error(py, e, record.clone(), s.inner.time()));
                (record, err)
            }
        };
        match err {
            None => out.append(record)?,
            Some(e) if raise => return Err(indexed(py, e, "run", "index", i)),
            Some(e) => out.append(indexed(py, e, "run", "index", i).value(py))?,
        }
    }
    Ok(out)
}

// --- scenarios --------------------------------------------------------------------------

/// The simulation that ``chaindyn simulate path`` runs, built by the command's own scenario
/// loader (the same checks, start configuration — solved from ``object.pose`` if given —,
/// controller, gains, references and options), and the scenario's duration (s):
/// ``sim, duration = chaindyn.load_scenario("examples/lift.toml"); rec = sim.run(duration)``.
///
/// The simulation records one row every ``1 / simulation.log_rate`` seconds of simulated
/// time, the rows the command logs: ``rec.q`` of that run holds, row for row and bit for bit,
/// the positions of the log's ``/<arm>/joint_states`` (arm 1's joints, then arm 2's), ``rec.qd``
/// their velocities and ``rec.tau`` their efforts. A relative URDF path is read from the
/// scenario's folder. The scenario's warnings (a step too large for the gains, a reference
/// that leaves an arm's reach) are issued as ``UserWarning``. Two-arm scenarios only (``[[arm]]``
/// tables); a contact scenario (a ``[robot]`` table) is refused.
///
/// ValueError with the command's one-line message (without its ``error: ``) for a file that
/// cannot be read or a scenario it refuses, naming the file and the key.
#[pyfunction]
pub fn load_scenario(py: Python<'_>, path: std::path::PathBuf) -> PyResult<(Simulation, f64)> {
    let loaded = detached(py, move || -> Result<chaindyn_cli::scenario::Built, String> {
        let text = chaindyn_cli::read_scenario(&path)?;
        let file = path.display().to_string();
        if chaindyn_cli::is_contact_scenario(&text) {
            return Err(format!(
                "{}: a contact scenario (it has a [robot] table): load_scenario builds the two-arm Simulation of [[arm]] scenarios; run this one with `chaindyn simulate`",
                chaindyn_cli::scenario::one_line(&file)
            ));
        }
        let dir = path.parent().map(std::path::Path::to_path_buf).unwrap_or_else(|| std::path::PathBuf::from("."));
        chaindyn_cli::scenario::load(&text, &file, &dir).map_err(|e| e.to_string())
    })?;
    let built = loaded.map_err(PyValueError::new_err)?;
    // The CLI prints these as `warning:` lines; here they are Python warnings.
    for w in built.warnings.iter().cloned().chain(built.reach.as_ref().map(|m| m.to_string())) {
        let message = std::ffi::CString::new(w.replace('\0', "\\0")).map_err(|e| PyValueError::new_err(e.to_string()))?;
        PyErr::warn(py, &py.get_type::<pyo3::exceptions::PyUserWarning>(), &message, 1)?;
    }
    let n = built.plant.dof();
    let ctrl = ChainController::Decoupled(built.controller);
    let start = (built.plant.clone(), ctrl.clone());
    let (plant, options, q0) = (built.plant, built.options, built.q0);
    let inner = guard(py, || sim::Simulation::new(plant, ctrl, options, &q0, &vec![0.0; n]))?;
    Ok((Simulation { inner, start }, built.duration))
}
