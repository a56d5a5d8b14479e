//! `chaindyn.DecoupledController`: Unseren's decoupled position / internal-force controller of
//! the two-arm closed chain (the core `control` module, docs/theory.md §5, eqs. (22)–(25)); its
//! references `PoseReference`, `WrenchReference` and `Schedule`; its diagnostics
//! `ControllerDiagnostics`; and `ZeroTorque`, the controller that commands nothing.

use crate::convert::{checked_pose, checked_vector, Arr1, Arr2, Mat2, Vec1};
use crate::convert::{finite, named, out_pose, out_vector, pose as pose_arg, positive, vec3, vec6, vector};
use crate::dual_arm::DualArm;
use crate::errors::{guard, guard_ok};
use crate::pickle;
use chaindyn::control::{self as ctl, Gains, MotionReduction};
use chaindyn::Vec6;
use numpy::PyArrayMethods;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};


fn fmt6(v: &Vec6) -> String {
    format!("[{}]", v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", "))
}

fn fmt_xyz(x: &chaindyn::SE3) -> String {
    let p = x.translation;
    format!("[{:.4}, {:.4}, {:.4}]", p[0], p[1], p[2])
}

// --- references -------------------------------------------------------------------------

/// An object pose trajectory in the world frame: at each time a pose (4, 4), a twist
/// [ṗ; ω] (6,) and a classical acceleration [p̈; ω̇] (6,). Frozen; made by the static
/// constructors. Poses must be rigid transforms (else ValueError naming the argument).
///
/// Pickles to a reference with the same parameters, bit for bit.
#[pyclass(module = "chaindyn", frozen)]
#[derive(Clone)]
pub struct PoseReference {
    pub(crate) inner: ctl::PoseReference,
}

#[pymethods]
impl PoseReference {
    /// Stay at ``pose`` (4, 4).
    #[staticmethod]
    fn hold(pose: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(PoseReference { inner: ctl::PoseReference::Hold(pose_arg(pose, "pose")?) })
    }

    /// Minimum-jerk move (s(τ) = 10τ³ − 15τ⁴ + 6τ⁵) from ``from_pose`` to ``to_pose`` (4, 4)
    /// over [start, start + duration] (duration > 0), then hold: the position along the
    /// straight line, the orientation about the fixed axis of R_fromᵀ R_to.
    #[staticmethod]
    fn minimum_jerk(from_pose: &Bound<'_, PyAny>, to_pose: &Bound<'_, PyAny>, start: f64, duration: f64) -> PyResult<Self> {
        Ok(PoseReference {
            inner: ctl::PoseReference::MinimumJerk {
                from: pose_arg(from_pose, "from_pose")?,
                to: pose_arg(to_pose, "to_pose")?,
                start: finite(start, "start")?,
                duration: positive(duration, "duration")?,
            },
        })
    }

    /// p = p₀ + a_lin sin(2π f t + φ), R = exp(S(a_ang) sin(2π f t + φ)) R₀ with
    /// ``amplitude`` = [a_lin; a_ang] (6,) (m; rad, about the fixed world axis a_ang).
    #[staticmethod]
    #[pyo3(signature = (center, amplitude, frequency, phase=0.0))]
    fn sinusoid(center: &Bound<'_, PyAny>, amplitude: &Bound<'_, PyAny>, frequency: f64, phase: f64) -> PyResult<Self> {
        Ok(PoseReference {
            inner: ctl::PoseReference::Sinusoid {
                center: pose_arg(center, "center")?,
                amplitude: vec6(amplitude, "amplitude")?,
                frequency: finite(frequency, "frequency")?,
                phase: finite(phase, "phase")?,
            },
        })
    }

    /// "hold", "minimum_jerk" or "sinusoid".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.name()
    }

    /// (pose (4, 4), twist (6,), accel (6,)) at time t.
    fn sample<'py>(&self, py: Python<'py>, t: f64) -> PyResult<(Mat2<'py>, Vec1<'py>, Vec1<'py>)> {
        let t = finite(t, "t")?;
        let s = guard_ok(py, || self.inner.sample(t))?;
        Ok((checked_pose(py, "pose", &s.pose)?, checked_vector(py, "twist", s.twist.as_slice())?, checked_vector(py, "accel", s.accel.as_slice())?))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.get().inner)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(PoseReference { inner: pickle::restore::<ctl::PoseReference>("PoseReference", state)? })
    }

    fn __repr__(&self) -> String {
        match &self.inner {
            ctl::PoseReference::Hold(x) => format!("PoseReference.hold(position={})", fmt_xyz(x)),
            ctl::PoseReference::MinimumJerk { from, to, start, duration } => format!(
                "PoseReference.minimum_jerk(from_position={}, to_position={}, start={start:?}, duration={duration:?})",
                fmt_xyz(from),
                fmt_xyz(to)
            ),
            ctl::PoseReference::Sinusoid { center, amplitude, frequency, phase } => format!(
                "PoseReference.sinusoid(center_position={}, amplitude={}, frequency={frequency:?}, phase={phase:?})",
                fmt_xyz(center),
                fmt6(amplitude)
            ),
        }
    }
}

/// An internal-wrench reference ε_d (6,) [force; torque] about the object's centre of
/// mass, in the **object frame** (the controller turns it with the object). Frozen.
///
/// Pickles to a reference with the same parameters, bit for bit.
#[pyclass(module = "chaindyn", frozen)]
#[derive(Clone)]
pub struct WrenchReference {
    pub(crate) inner: ctl::WrenchReference,
}

#[pymethods]
impl WrenchReference {
    /// Always ``wrench`` (6,).
    #[staticmethod]
    fn constant(wrench: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(WrenchReference { inner: ctl::WrenchReference::Constant(vec6(wrench, "wrench")?) })
    }

    /// ``before`` (6,) for t < at, then ``after`` (6,).
    #[staticmethod]
    fn step(before: &Bound<'_, PyAny>, after: &Bound<'_, PyAny>, at: f64) -> PyResult<Self> {
        Ok(WrenchReference {
            inner: ctl::WrenchReference::Step { before: vec6(before, "before")?, after: vec6(after, "after")?, at: finite(at, "at")? },
        })
    }

    /// The (6,) internal wrench of a squeeze of ``newtons`` along the line from grasp
    /// point 2 towards grasp point 1 (each (3,), object frame, e.g.
    /// ``obj.grasp_poses[i][:3, 3]``): each arm pushes towards the other by that much beyond
    /// its load share. A vector, not a reference: pass it to ``constant``, ``step`` or a
    /// controller's ``eps`` directly. ValueError if the points coincide.
    #[staticmethod]
    fn squeeze<'py>(py: Python<'py>, grasp1: &Bound<'py, PyAny>, grasp2: &Bound<'py, PyAny>, newtons: f64) -> PyResult<Vec1<'py>> {
        let (g1, g2) = (vec3(grasp1, "grasp1")?, vec3(grasp2, "grasp2")?);
        let newtons = finite(newtons, "newtons")?;
        if g1 == g2 {
            return Err(PyValueError::new_err("grasp1, grasp2: the grasp points coincide (no squeeze direction)"));
        }
        let w = guard_ok(py, || ctl::WrenchReference::squeeze(&g1, &g2, newtons))?;
        checked_vector(py, "squeeze", w.as_slice())
    }

    /// "constant" or "step".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.name()
    }

    /// ε_d (6,) at time t, object frame.
    fn sample<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Vec1<'py>> {
        let t = finite(t, "t")?;
        checked_vector(py, "sample", self.inner.sample(t).as_slice())
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.get().inner)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(WrenchReference { inner: pickle::restore::<ctl::WrenchReference>("WrenchReference", state)? })
    }

    fn __repr__(&self) -> String {
        match &self.inner {
            ctl::WrenchReference::Constant(w) => format!("WrenchReference.constant({})", fmt6(w)),
            ctl::WrenchReference::Step { before, after, at } => {
                format!("WrenchReference.step(before={}, after={}, at={at:?})", fmt6(before), fmt6(after))
            }
        }
    }
}

/// A scalar over time: the load distribution c1 of a controller. Frozen. Values are not
/// range-checked here; a controller rejects a schedule that leaves [0, 1].
///
/// Pickles to a schedule with the same parameters, bit for bit.
#[pyclass(module = "chaindyn", frozen)]
#[derive(Clone)]
pub struct Schedule {
    pub(crate) inner: ctl::Schedule,
}

#[pymethods]
impl Schedule {
    /// ``value`` at every time.
    #[staticmethod]
    fn constant(value: f64) -> PyResult<Self> {
        Ok(Schedule { inner: ctl::Schedule::Constant(finite(value, "value")?) })
    }

    /// ``before`` for t < at, then ``after``.
    #[staticmethod]
    fn step(before: f64, after: f64, at: f64) -> PyResult<Self> {
        Ok(Schedule { inner: ctl::Schedule::Step { before: finite(before, "before")?, after: finite(after, "after")?, at: finite(at, "at")? } })
    }

    /// Linear from ``from_value`` to ``to_value`` over [start, start + duration]
    /// (duration > 0), constant outside.
    #[staticmethod]
    fn ramp(from_value: f64, to_value: f64, start: f64, duration: f64) -> PyResult<Self> {
        Ok(Schedule {
            inner: ctl::Schedule::Ramp {
                from: finite(from_value, "from_value")?,
                to: finite(to_value, "to_value")?,
                start: finite(start, "start")?,
                duration: positive(duration, "duration")?,
            },
        })
    }

    /// "constant", "step" or "ramp".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.name()
    }

    /// The value at time t (s).
    fn sample(&self, t: f64) -> PyResult<f64> {
        Ok(self.inner.sample(finite(t, "t")?))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.get().inner)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Schedule { inner: pickle::restore::<ctl::Schedule>("Schedule", state)? })
    }

    fn __repr__(&self) -> String {
        match self.inner {
            ctl::Schedule::Constant(c) => format!("Schedule.constant({c:?})"),
            ctl::Schedule::Step { before, after, at } => format!("Schedule.step(before={before:?}, after={after:?}, at={at:?})"),
            ctl::Schedule::Ramp { from, to, start, duration } => {
                format!("Schedule.ramp(from_value={from:?}, to_value={to:?}, start={start:?}, duration={duration:?})")
            }
        }
    }
}

/// A load-distribution schedule from a float (constant) or a `Schedule`; every value it takes
/// must lie in [0, 1] (else the core's `LoadDistribution` error, a `ModelError`).
fn c1_schedule(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<ctl::Schedule> {
    let s = if let Ok(s) = obj.cast::<Schedule>() {
        s.get().inner.clone()
    } else if let Ok(c) = obj.extract::<f64>() {
        ctl::Schedule::Constant(finite(c, "c1")?)
    } else {
        return Err(PyTypeError::new_err("c1: expected a float or a chaindyn.Schedule"));
    };
    checked_c1_schedule(py, s)
}

/// `s` if every value it takes lies in [0, 1] (else the core's `LoadDistribution` error).
fn checked_c1_schedule(py: Python<'_>, s: ctl::Schedule) -> PyResult<ctl::Schedule> {
    guard(py, || s.check_load_distribution())?;
    Ok(s)
}

/// An internal-wrench reference from a `WrenchReference` or a (6,) array-like (constant).
fn eps_reference(obj: &Bound<'_, PyAny>) -> PyResult<ctl::WrenchReference> {
    match obj.cast::<WrenchReference>() {
        Ok(w) => Ok(w.get().inner.clone()),
        Err(_) => Ok(ctl::WrenchReference::Constant(vec6(obj, "eps")?)),
    }
}

fn pose_reference(obj: &Bound<'_, PyAny>) -> PyResult<ctl::PoseReference> {
    obj.cast::<PoseReference>()
        .map(|p| p.get().inner.clone())
        .map_err(|_| PyTypeError::new_err("pose: expected a chaindyn.PoseReference"))
}

/// A gain: a float (the same on all six axes) or a (6,) array, [linear; angular], ≥ 0.
fn gain6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec6> {
    let g = match obj.extract::<f64>() {
        Ok(k) => Vec6::repeat(k),
        Err(_) => vec6(obj, name)?,
    };
    // The core's rule and message (`GainError`), under the argument's name.
    match Gains::check_gain("", g.as_slice()) {
        Ok(()) => Ok(g),
        Err(e) => Err(PyValueError::new_err(format!("{name}{e}"))),
    }
}

/// A posture gain: the core's rule (`Gains::check_gain`), with the message of a scalar argument.
fn posture_gain(k: f64, name: &str) -> PyResult<f64> {
    Gains::check_gain("", &[k]).map(|_| k).map_err(|e| PyValueError::new_err(format!("{name}: expected a finite value ≥ 0, got {}", e.value)))
}

// --- diagnostics ------------------------------------------------------------------------

/// What the last ``DecoupledController.torque`` call saw and commanded. Frozen; world
/// coordinates, 6-vectors [linear; angular].
///
/// Pickles with every field, bit for bit.
#[pyclass(module = "chaindyn", frozen)]
pub struct ControllerDiagnostics {
    /// The time t of the call (s).
    #[pyo3(get)]
    time: f64,
    /// The load distribution in force (the schedule at ``time``).
    #[pyo3(get)]
    c1: f64,
    /// (4, 4) the pose reference at ``time``.
    #[pyo3(get)]
    reference_pose: Arr2,
    /// (6,)
    #[pyo3(get)]
    reference_twist: Arr1,
    /// (6,)
    #[pyo3(get)]
    reference_accel: Arr1,
    /// (4, 4) the object pose from the controller's model at the given q.
    #[pyo3(get)]
    object_pose: Arr2,
    /// (6,) e = [p_d − p; log(R_d Rᵀ)].
    #[pyo3(get)]
    pose_error: Arr1,
    /// (6,) ε_d turned into the world.
    #[pyo3(get)]
    eps_desired: Arr1,
    /// (6,) ε_m = c1 L2 f2 − c2 L1 f1 from the measured wrenches; None without them.
    #[pyo3(get)]
    eps_measured: Option<Arr1>,
    /// (6,) ∫ (ε_d − ε_m) dt so far.
    #[pyo3(get)]
    integral: Arr1,
    /// How the force policy chose ε_d: "fixed" (the reference, no program), "solved" (the
    /// program's optimum), "fallback" (the program was infeasible: its least-violating point) or
    /// "violated" (solved, but in a simulation the plant's wrenches at that state missed the
    /// policy's margin by more than 1e-4).
    #[pyo3(get)]
    force_status: &'static str,
    /// The program's largest row violation with "fallback" (rows scaled to unit norm); with
    /// "violated", the largest shortfall of a realised margin below the policy's; 0.0
    /// otherwise.
    #[pyo3(get)]
    force_violation: f64,
    /// The policy's load distribution c1 (the schedule's with load = "schedule").
    #[pyo3(get)]
    force_c1: f64,
    /// (6,) the policy's ε_d (world, at the centre of mass), in the parametrisation of its
    /// ``force_c1``.
    #[pyo3(get)]
    force_eps: Arr1,
    /// (6,) the object wrench Y the motion channel commands (world, at the centre of mass);
    /// zeros with the default policy ("fixed", "schedule"), which does not form it.
    #[pyo3(get)]
    force_y: Arr1,
    /// The solver's iterations (kept for pickling; not a Python attribute).
    force_iterations: usize,
}

impl ControllerDiagnostics {
    fn from_core(py: Python<'_>, d: &ctl::decoupled::Diagnostics) -> Self {
        let v = |x: &Vec6| out_vector(py, x.as_slice()).unbind();
        ControllerDiagnostics {
            time: d.time,
            c1: d.c1,
            reference_pose: out_pose(py, &d.reference.pose).unbind(),
            reference_twist: v(&d.reference.twist),
            reference_accel: v(&d.reference.accel),
            object_pose: out_pose(py, &d.object_pose).unbind(),
            pose_error: v(&d.pose_error),
            eps_desired: v(&d.eps_desired),
            eps_measured: d.eps_measured.as_ref().map(v),
            integral: v(&d.integral),
            force_status: status_name(d.force.status),
            force_violation: d.force.violation,
            force_c1: d.force.c1,
            force_eps: v(&d.force.eps),
            force_y: v(&d.force.y),
            force_iterations: d.force.iterations,
        }
    }

    /// The core diagnostics these arrays hold (checked as a state: finite, rigid poses).
    fn to_core(&self, py: Python<'_>) -> PyResult<ctl::decoupled::Diagnostics> {
        let v = |a: &Arr1, name: &str| vec6(a.bind(py).as_any(), name);
        let p = |a: &Arr2, name: &str| pose_arg(a.bind(py).as_any(), name);
        Ok(ctl::decoupled::Diagnostics {
            time: self.time,
            c1: self.c1,
            reference: ctl::reference::PoseSample {
                pose: p(&self.reference_pose, "reference_pose")?,
                twist: v(&self.reference_twist, "reference_twist")?,
                accel: v(&self.reference_accel, "reference_accel")?,
            },
            object_pose: p(&self.object_pose, "object_pose")?,
            pose_error: v(&self.pose_error, "pose_error")?,
            eps_desired: v(&self.eps_desired, "eps_desired")?,
            eps_measured: self.eps_measured.as_ref().map(|a| v(a, "eps_measured")).transpose()?,
            integral: v(&self.integral, "integral")?,
            force: ctl::ForceReport {
                status: status_code(self.force_status)?,
                violation: self.force_violation,
                c1: self.force_c1,
                eps: v(&self.force_eps, "force_eps")?,
                y: v(&self.force_y, "force_y")?,
                iterations: self.force_iterations,
            },
        })
    }
}

#[pymethods]
impl ControllerDiagnostics {
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        let core = slf.get().to_core(slf.py())?;
        pickle::reduce_saved(slf, &core)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(ControllerDiagnostics::from_core(py, &pickle::restore::<ctl::decoupled::Diagnostics>("ControllerDiagnostics", state)?))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let s = |a: &Arr1| a.bind(py).to_vec().map(|v| fmt6(&Vec6::from_column_slice(&v))).unwrap_or_default();
        format!(
            "ControllerDiagnostics(time={:?}, c1={:?}, pose_error={}, eps_desired={}, eps_measured={}, integral={})",
            self.time,
            self.c1,
            s(&self.pose_error),
            s(&self.eps_desired),
            self.eps_measured.as_ref().map(s).unwrap_or_else(|| "None".into()),
            s(&self.integral)
        )
    }
}

/// The Python name of a force policy's status (the core's name).
fn status_name(s: ctl::PolicyStatus) -> &'static str {
    s.name()
}


/// A force policy's status from its Python name.
fn status_code(name: &str) -> PyResult<ctl::PolicyStatus> {
    ctl::PolicyStatus::from_name(name)
        .ok_or_else(|| PyValueError::new_err(format!("force_status: expected {}, got {name:?}", chaindyn::names::list(ctl::PolicyStatus::NAMES, '"'))))
}

/// The force policy of `set_force_policy`'s arguments.
fn force_policy(
    model: &chaindyn::DualArmModel,
    internal: &str,
    margin: Option<f64>,
    objective: Option<&str>,
    reference_weight: Option<f64>,
    load: &str,
) -> PyResult<ctl::ForcePolicy> {
    let quoted = |names: &[&str]| chaindyn::names::list(names, '"');
    let kind = ctl::InternalForceKind::from_name(internal)
        .ok_or_else(|| PyValueError::new_err(format!("internal: expected {}, got {internal:?}", quoted(ctl::InternalForceKind::NAMES))))?;
    let args = ctl::InternalForceArgs { margin, objective, reference_weight };
    let internal = ctl::InternalForcePolicy::new(kind, args).map_err(|e| match e {
        ctl::InternalForceArgError::OnlyWithFriction { key } => PyValueError::new_err(format!("{key}: only with internal=\"{}\"", ctl::InternalForceKind::Friction.name())),
        ctl::InternalForceArgError::Objective(u) => PyValueError::new_err(format!("objective: {}", u.message('\''))),
        ctl::InternalForceArgError::ReferenceWeight { value } => PyValueError::new_err(format!("reference_weight: expected a finite value ≥ 0, got {value}")),
        e => PyValueError::new_err(format!("{}: {e}", e.key())),
    })?;
    let load = ctl::LoadDistribution::from_name(load)
        .ok_or_else(|| PyValueError::new_err(format!("load: expected {}, got {load:?}", quoted(ctl::LoadDistribution::NAMES))))?;
    Ok(ctl::ForcePolicy::for_model(model, internal, load))
}

// --- the controllers --------------------------------------------------------------------

/// Unseren's decoupled position / internal-force controller (docs/theory.md §5, eqs.
/// (22)–(25)): τ = τᵖ + τˢ with τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ, so that with a perfect model
/// ν̇ = τ₂ˢ and ε = τ₁ˢ. Everything is computed from the controller's **own** copy of
/// ``model``, which may differ from a simulated plant (e.g. a DualArm built with a heavier
/// RigidObject).
///
/// - motion channel: τ₂ˢ = [a_d + K_d (v_d − v_c) + K_p e; K_p,q (q_ref − q_R) − K_d,q q̇_R]
///   ("object") or the posture term alone on the independent joints ("joints");
/// - force channel: τ₁ˢ = ε_d + K_i ∫ (ε_d − ε_m) dt.
///
/// Holds state (the integral, the last call) and workspaces; methods are not re-entrant.
/// ``copy()`` / ``copy.copy`` / ``copy.deepcopy`` give an independent controller with the
/// same configuration and state. A ``Simulation`` runs its own copy.
///
/// model: the controller's model (copied), of k ≥ 2 arms (``DualArm.from_arms``; with
/// k > 2 ``eps`` is arm 2's block of ε_d, arms 3…k's are zero, and c1 stays the model's
/// shares). reduction: "object" (ν = [v_c; R q̇], R the
/// N12 − 12 redundancy joints; needs N12 ≥ 12) or "joints" (ν = N12 − 6 independent joint
/// velocities). q0 (N12,), required: the configuration at which the pseudovelocities
/// (the selection) are picked, kept fixed afterwards, and the default posture targets
/// and pose reference; it should be on the closed chain (``DualArm.project``).
///
/// kp, kd, ki: a float (all axes) or (6,) [linear; angular], ≥ 0; defaults 100, 20, 5.
/// posture_kp, posture_kd: floats ≥ 0; defaults 25, 10.
/// pose: default ``PoseReference.hold`` of the object pose at q0.
/// eps: a WrenchReference or a (6,) vector (constant), object frame; default zero.
/// c1: a float (constant) or a Schedule; default model.c1. Every value must lie in
/// [0, 1], else ModelError (a ValueError).
///
/// ValueError naming the argument for a bad one; DynamicsError if A* has rank < 6 at q0.
///
/// Pickles with its model, choice of ν, gains, posture targets, references, schedule,
/// force policy (with its warm start), damping compensation, integral state and ``last``
/// diagnostics: the copy continues bit for bit as the original.
#[pyclass(module = "chaindyn")]
pub struct DecoupledController {
    pub(crate) inner: ctl::DecoupledController,
}

impl Clone for DecoupledController {
    fn clone(&self) -> Self {
        DecoupledController { inner: self.inner.clone() }
    }
}

impl DecoupledController {
    fn n(&self) -> usize {
        self.inner.model().dof()
    }

    fn state(&self, q: &Bound<'_, PyAny>, qd: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<f64>)> {
        let n = self.n();
        Ok((vector(q, "q", n)?, vector(qd, "qd", n)?))
    }
}

/// The measured wrist wrenches of `k` arms, each (6,) (`(f1, f2)` for two arms, or a (k, 6)
/// array).
fn wrenches(obj: &Bound<'_, PyAny>, k: usize) -> PyResult<Vec<Vec6>> {
    let what = if k == 2 { "a pair (f1, f2) of (6,) wrenches".to_string() } else { format!("{k} (6,) wrenches (f1, …, f{k})") };
    let n = obj.len().map_err(|_| PyTypeError::new_err(format!("f: expected {what}")))?;
    if n != k {
        return Err(PyValueError::new_err(format!("f: expected {what}, got {n} items")));
    }
    (0..k).map(|i| vec6(&obj.get_item(i)?, &format!("f{}", i + 1))).collect()
}

/// The `#[pymethods]` block of `DecoupledController`: for each `name, set_name;` of `vector`
/// a (6,) gain property `name` of the controller's gains (set with a float or a (6,) array,
/// finite and ≥ 0), for each of `scalar` a float gain (finite and ≥ 0), then the other
/// methods as written. (pyo3 takes one `#[pymethods]` block per class, and does not look
/// into macros inside it, so the block is written by the macro as a whole.)
macro_rules! decoupled_controller_methods {
    (
        vector: [$($(#[doc = $vdoc:literal])* $v:ident, $set_v:ident;)*]
        scalar: [$($(#[doc = $sdoc:literal])* $s:ident, $set_s:ident;)*]
        { $($rest:tt)* }
    ) => {
        #[pymethods]
        impl DecoupledController {
            $(
                $(#[doc = $vdoc])*
                #[getter]
                fn $v<'py>(&self, py: Python<'py>) -> Vec1<'py> {
                    out_vector(py, self.inner.gains.$v.as_slice())
                }
                #[setter]
                fn $set_v(&mut self, k: &Bound<'_, PyAny>) -> PyResult<()> {
                    self.inner.gains.$v = gain6(k, stringify!($v))?;
                    Ok(())
                }
            )*
            $(
                $(#[doc = $sdoc])*
                #[getter]
                fn $s(&self) -> f64 {
                    self.inner.gains.$s
                }
                #[setter]
                fn $set_s(&mut self, k: f64) -> PyResult<()> {
                    self.inner.gains.$s = posture_gain(k, stringify!($s))?;
                    Ok(())
                }
            )*
            $($rest)*
        }
    };
}

decoupled_controller_methods! {
vector: [
    /// Pose gain (6,), [linear; angular]. Set with a float or a (6,) array.
    kp, set_kp;
    /// (6,) twist gain; settable with a float or (6,).
    kd, set_kd;
    /// (6,) internal-wrench integral gain; settable with a float or (6,).
    ki, set_ki;
]
scalar: [
    /// Posture stiffness gain of the selected joints, ≥ 0. Settable.
    posture_kp, set_posture_kp;
    /// Posture damping gain of the selected joints, ≥ 0. Settable.
    posture_kd, set_posture_kd;
]
{
    #[new]
    #[pyo3(signature = (model, reduction=MotionReduction::default().name(), *, q0, kp=None, kd=None, ki=None, posture_kp=None, posture_kd=None, pose=None, eps=None, c1=None), text_signature = "(model, reduction=\"object\", *, q0, kp=None, kd=None, ki=None, posture_kp=None, posture_kd=None, pose=None, eps=None, c1=None)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: PyRef<'_, DualArm>,
        reduction: &str,
        q0: &Bound<'_, PyAny>,
        kp: Option<&Bound<'_, PyAny>>,
        kd: Option<&Bound<'_, PyAny>>,
        ki: Option<&Bound<'_, PyAny>>,
        posture_kp: Option<f64>,
        posture_kd: Option<f64>,
        pose: Option<&Bound<'_, PyAny>>,
        eps: Option<&Bound<'_, PyAny>>,
        c1: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let kind = named(MotionReduction::parse(reduction), "reduction")?;
        let m = model.model().clone();
        let q0 = vector(q0, "q0", m.dof())?;
        let mut gains = Gains::default();
        if let Some(k) = kp {
            gains.kp = gain6(k, "kp")?;
        }
        if let Some(k) = kd {
            gains.kd = gain6(k, "kd")?;
        }
        if let Some(k) = ki {
            gains.ki = gain6(k, "ki")?;
        }
        if let Some(k) = posture_kp {
            gains.posture_kp = posture_gain(k, "posture_kp")?;
        }
        if let Some(k) = posture_kd {
            gains.posture_kd = posture_gain(k, "posture_kd")?;
        }
        let pose = pose.map(pose_reference).transpose()?;
        let eps = eps.map(eps_reference).transpose()?;
        let c1 = c1.map(|c| c1_schedule(py, c)).transpose()?;
        let mut inner = guard(py, || ctl::DecoupledController::new(m, kind, &q0))?;
        inner.gains = gains;
        if let Some(p) = pose {
            inner.pose = p;
        }
        if let Some(e) = eps {
            inner.eps_ref = e;
        }
        if let Some(c) = c1 {
            inner.c1 = c;
        }
        Ok(DecoupledController { inner })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        let me = slf.try_borrow()?;
        pickle::reduce_saved(slf, &me.inner)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(DecoupledController { inner: pickle::restore::<ctl::DecoupledController>("DecoupledController", state)? })
    }

    /// N12, the length of q and of τ.
    #[getter]
    fn dof(&self) -> usize {
        self.n()
    }

    /// "object" or "joints".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind().name()
    }

    /// The joints whose velocities complete ν: N12 − 12 redundancy joints ("object") or
    /// N12 − 6 independent joints ("joints"). Pass to ``DualArm.reduction(...,
    /// kind=ctrl.kind, selection=ctrl.selection)`` for the same ν.
    #[getter]
    fn selection(&self) -> Vec<usize> {
        self.inner.selection().to_vec()
    }

    /// (N12,) as given (a simulation's default start).
    #[getter]
    fn q0<'py>(&self, py: Python<'py>) -> Vec1<'py> {
        out_vector(py, self.inner.q0())
    }

    /// A copy of the controller's model (its c1 is the last one ``torque`` applied).
    #[getter]
    fn model(&self) -> DualArm {
        DualArm::from_model(self.inner.model().clone())
    }

    /// (len(selection),) posture targets of the selected joints; q0's values by default.
    /// Settable.
    #[getter]
    fn posture<'py>(&self, py: Python<'py>) -> Vec1<'py> {
        out_vector(py, &self.inner.posture)
    }
    #[setter]
    fn set_posture(&mut self, p: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.posture = vector(p, "posture", self.inner.posture.len())?;
        Ok(())
    }

    /// The object pose reference. Settable with a ``PoseReference``.
    #[getter]
    fn pose(&self) -> PoseReference {
        PoseReference { inner: self.inner.pose.clone() }
    }
    #[setter]
    fn set_pose(&mut self, p: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.pose = pose_reference(p)?;
        Ok(())
    }

    /// The internal-wrench reference (object frame). Set with a ``WrenchReference`` or a (6,)
    /// array (constant).
    #[getter]
    fn eps(&self) -> WrenchReference {
        WrenchReference { inner: self.inner.eps_ref.clone() }
    }
    #[setter]
    fn set_eps(&mut self, e: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.eps_ref = eps_reference(e)?;
        Ok(())
    }

    /// The load-distribution schedule. Set with a float (constant) or a ``Schedule``, every
    /// value in [0, 1] (else ModelError).
    #[getter]
    fn c1(&self) -> Schedule {
        Schedule { inner: self.inner.c1.clone() }
    }
    #[setter]
    fn set_c1(&mut self, py: Python<'_>, c: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.c1 = c1_schedule(py, c)?;
        Ok(())
    }

    /// The last ``torque`` call's diagnostics; None before the first or after ``reset``.
    #[getter]
    fn last(&self, py: Python<'_>) -> Option<ControllerDiagnostics> {
        self.inner.last.as_ref().map(|d| ControllerDiagnostics::from_core(py, d))
    }

    /// Choose how ε_d and c1 are chosen at each ``torque`` call (docs/theory.md §10).
    ///
    /// internal: "fixed" (ε_d is the reference ``eps``, the default) or "friction" (ε_d from a
    /// small convex program keeping every grasp inside its contact cone with ``margin`` and
    /// every joint torque inside its effort limit, and every grasp with a contact model
    /// pressed with at least 1 N). margin in [1e-4, 1) (1e-4 is the tolerance to which a
    /// simulation checks each solved plan against the plant's wrenches), default 0.1; objective
    /// "squeeze" (the sum of the contacts' normal forces, default) or "torque" (Σ (τ_j /
    /// τ_max,j)²); reference_weight ≥ 0 (default 0): the weight of ½ w ‖ε_d − ε_ref‖². These
    /// three only with "friction". load: "schedule" (the ``c1`` schedule, default),
    /// "capacity" (c1 from the arms' remaining torque capacity) or "optimal" (c1 a variable
    /// of the program). The cone rows are the contact models of the controller model's
    /// object (``RigidObject.contacts``; a rigid grasp has none). The defaults give the
    /// controller's law unchanged. ValueError naming the argument for a bad value;
    /// the policy is unchanged then.
    // The defaults are the core's (the default policy's kind and load distribution).
    #[pyo3(signature = (internal=ctl::InternalForceKind::default().name(), *, margin=None, objective=None, reference_weight=None, load=ctl::LoadDistribution::default().name()), text_signature = "($self, internal=\"fixed\", *, margin=None, objective=None, reference_weight=None, load=\"schedule\")")]
    fn set_force_policy(&mut self, internal: &str, margin: Option<f64>, objective: Option<&str>, reference_weight: Option<f64>, load: &str) -> PyResult<()> {
        let p = force_policy(self.inner.model(), internal, margin, objective, reference_weight, load)?;
        self.inner.set_force_policy(p).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The force policy as the keyword arguments of ``set_force_policy``: a dict with
    /// ``internal``, ``margin``, ``objective``, ``reference_weight`` (None with "fixed") and
    /// ``load``.
    #[getter(force_policy)]
    fn get_force_policy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.force_policy();
        let d = PyDict::new(py);
        d.set_item("internal", p.internal.kind().name())?;
        match p.internal {
            ctl::InternalForcePolicy::Fixed => {
                d.set_item("margin", py.None())?;
                d.set_item("objective", py.None())?;
                d.set_item("reference_weight", py.None())?;
            }
            ctl::InternalForcePolicy::Friction { margin, objective, reference_weight } => {
                d.set_item("margin", margin)?;
                d.set_item("objective", objective.name())?;
                d.set_item("reference_weight", reference_weight)?;
            }
        }
        d.set_item("load", p.load.name())?;
        Ok(d)
    }

    /// (N12,) the viscous joint damping the law cancels (N·m·s/rad, or N·s/m for a
    /// prismatic joint), or None (the default): with it the torque is the law's plus D q̇,
    /// so that on a plant whose joints have this damping (``Simulation(damping=...)``, by
    /// default the URDF's ``<dynamics damping>``) the motion and the grasp loads are those the
    /// law plans, as with an undamped plant: the force policy's margins then hold on the
    /// plant as planned. Settable with None or an (N12,) array of finite values ≥ 0 (else
    /// ValueError, and the compensation is unchanged).
    #[getter]
    fn damping_compensation<'py>(&self, py: Python<'py>) -> Option<Vec1<'py>> {
        self.inner.damping_compensation().map(|d| out_vector(py, d))
    }

    #[setter]
    fn set_damping_compensation(&mut self, damping: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let d = damping.filter(|d| !d.is_none()).map(|d| vector(d, "damping_compensation", self.n())).transpose()?;
        self.inner.set_damping_compensation(d).map_err(|e| PyValueError::new_err(format!("damping_compensation: {e}")))
    }

    /// Forget the internal-wrench integral and the last call.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// (N12,) τᵖ = −D* (Π Ȧ*q̇ + Σ Ḃq̇) + H_B*q̇ + C + H_A* (eq. (22)) at (q (N12,), q̇ (N12,)),
    /// with the load distribution of the controller's model (``model.c1``: the DualArm's, or
    /// the last one ``torque`` applied).
    fn tau_p<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, qd: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        let (q, qd) = self.state(q, qd)?;
        let c = &mut self.inner;
        let tau = guard(py, || c.tau_p(&q, &qd).cloned())?;
        checked_vector(py, "tau", tau.as_slice())
    }

    /// (N12,) τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ (eq. (23)); tau1s (6,), tau2s (N12 − 6,) (with k arms
    /// tau1s (6(k − 1),), tau2s (N − 6(k − 1),)). With a perfect model, τᵖ + τˢ gives ν̇ = τ₂ˢ
    /// and ε = τ₁ˢ.
    fn tau_s<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau1s: &Bound<'py, PyAny>,
        tau2s: &Bound<'py, PyAny>,
    ) -> PyResult<Vec1<'py>> {
        let (q, qd) = self.state(q, qd)?;
        let e = self.inner.model().constraint_dim();
        let tau1s = if e == 6 { vec6(tau1s, "tau1s")?.as_slice().to_vec() } else { vector(tau1s, "tau1s", e)? };
        let tau2s = vector(tau2s, "tau2s", self.n() - e)?;
        let c = &mut self.inner;
        let tau = guard(py, || c.tau_s_blocks(&q, &qd, &tau1s, &tau2s).cloned())?;
        checked_vector(py, "tau", tau.as_slice())
    }

    /// (N12,) the full law at time t: c1 from its schedule, τ₂ˢ from the pose reference and
    /// the gains, τ₁ˢ from the wrench reference and the integral. f = (f1, f2): the measured
    /// wrist wrenches (each (6,), exerted on the object at the tool origin, world; or a
    /// (2, 6) array; with k arms k of them, or a (k, 6) array); without them the integral is
    /// not updated. Updates ``last``.
    #[pyo3(signature = (q, qd, t, f=None))]
    fn torque<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        t: f64,
        f: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Vec1<'py>> {
        let (q, qd) = self.state(q, qd)?;
        let t = finite(t, "t")?;
        let k = self.inner.model().arm_count();
        let f = f.map(|f| wrenches(f, k)).transpose()?;
        let c = &mut self.inner;
        let tau = guard(py, || c.torque_measured(t, &q, &qd, f.as_deref()).cloned())?;
        checked_vector(py, "tau", tau.as_slice())
    }

    /// A copy with the same model, choice of ν, gains, references and integral state.
    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "DecoupledController(kind='{}', dof={}, selection={:?}, pose={}, eps={}, c1={})",
            self.kind(),
            self.n(),
            self.inner.selection(),
            self.pose().__repr__(),
            self.eps().__repr__(),
            self.c1().__repr__()
        )
    }
}
}

/// τ = 0, a controller for a simulation of the free closed chain (a zero-gain
/// DecoupledController is not one: it still compensates the dynamics).
///
/// dof: N12 of the plant (1 to 2000).
///
/// Pickles.
#[pyclass(module = "chaindyn", frozen)]
pub struct ZeroTorque {
    pub(crate) dof: usize,
}

#[pymethods]
impl ZeroTorque {
    #[new]
    fn new(dof: crate::convert::Count) -> PyResult<Self> {
        // Two arms of at most `MAX_DOF` joints each.
        Ok(ZeroTorque { dof: dof.within("dof", 1, 2 * chaindyn::model::MAX_DOF)? })
    }

    /// N12, the length of the torque it returns.
    #[getter]
    fn dof(&self) -> usize {
        self.dof
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        pickle::reduce_saved(slf, &chaindyn::sim::ZeroTorque::new(slf.get().dof))
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(ZeroTorque { dof: pickle::restore::<chaindyn::sim::ZeroTorque>("ZeroTorque", state)?.0.len() })
    }

    fn __repr__(&self) -> String {
        format!("ZeroTorque(dof={})", self.dof)
    }
}

/// A torque schedule replayed (docs/derivatives.md §10): row k of ``tau`` is the torque of
/// the state at t = k·dt, held over the step that follows it (zero-order hold), plus, with
/// ``gains`` and ``states``, the feedback K_k (x − x̄_k) on x = (q, q̇) (2·N12,), as iLQR's
/// policy u = ū_k + K_k (x − x̄_k). The simulation asks for row round(t / dt) (its ``dt`` must
/// be this one) and clips the torque to the effort limits as any controller's; a run of S
/// steps evaluates S + 1 states (the record's final row), so it needs S + 1 rows. It keeps
/// the plant's c1 and reports no pose error (zeros) and, as ε_d, row k of ``eps_ref`` (the
/// internal wrench a plan expects at that state; zeros without it), so that the record's
/// ``eps - eps_ref`` and the run's checks measure how far the run is from the plan's.
///
/// tau: (R, N12) torques (R ≥ 1); dt > 0 (s); gains: (R, N12, 2·N12), states: (R, 2·N12),
/// both or neither; eps_ref: (R, 6) (N, N·m; world, at the centre of mass). ValueError for a
/// bad shape, a non-finite entry (naming its row) or a bad dt; MemoryError if a copy cannot
/// be allocated.
///
/// Replaying the torques another controller commanded (``Simulation.step`` and the record's
/// states) reproduces its run bit for bit. Pickles.
#[pyclass(module = "chaindyn", frozen)]
pub struct TorqueReplay {
    pub(crate) inner: chaindyn::sim::TorqueReplay,
}

#[pymethods]
impl TorqueReplay {
    #[new]
    #[pyo3(signature = (tau, dt, gains=None, states=None, eps_ref=None))]
    fn new(py: Python<'_>, tau: &Bound<'_, PyAny>, dt: f64, gains: Option<&Bound<'_, PyAny>>, states: Option<&Bound<'_, PyAny>>, eps_ref: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let (shape, tau) = crate::convert::stacked(tau, "tau", 2, None, "(R, N12)")?;
        let (rows, n) = (shape[0], shape[1]);
        let replay = guard(py, || chaindyn::sim::TorqueReplay::new(dt, n, tau))?;
        let inner = match (gains, states) {
            (None, None) => replay,
            (Some(g), Some(x)) => {
                let (_, g) = crate::convert::stacked(g, "gains", 3, Some(&[n, 2 * n]), &format!("({rows}, {n}, {})", 2 * n))?;
                let (_, x) = crate::convert::stacked(x, "states", 2, Some(&[2 * n]), &format!("({rows}, {})", 2 * n))?;
                guard(py, || replay.with_feedback(g, x))?
            }
            _ => return Err(PyValueError::new_err("gains, states: give both (the feedback K_k (x - x̄_k)) or neither")),
        };
        let inner = match eps_ref {
            None => inner,
            Some(e) => {
                let (_, e) = crate::convert::stacked(e, "eps_ref", 2, Some(&[6]), &format!("({rows}, 6)"))?;
                guard(py, || inner.with_internal_wrench(e))?
            }
        };
        Ok(TorqueReplay { inner })
    }

    /// N12, the length of the torque it returns.
    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    /// R, the number of rows (states t = 0 to (R − 1)·dt).
    #[getter]
    fn rows(&self) -> usize {
        self.inner.rows()
    }

    /// The step of the schedule (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt()
    }

    /// (R, N12) the torques (a copy).
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        crate::convert::out_rows(py, self.inner.tau().to_vec(), (self.inner.rows(), self.inner.dof()))
    }

    /// (R, N12, 2·N12) the feedback gains (a copy), or None without a feedback.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, numpy::PyArray3<f64>>>> {
        let (r, n) = (self.inner.rows(), self.inner.dof());
        self.inner.feedback().map(|(g, _)| crate::convert::out_rows(py, g.to_vec(), (r, n, 2 * n))).transpose()
    }

    /// (R, 2·N12) the feedback's reference states x̄_k = (q̄_k, q̄̇_k) (a copy), or None.
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, numpy::PyArray2<f64>>>> {
        let (r, n) = (self.inner.rows(), self.inner.dof());
        self.inner.feedback().map(|(_, x)| crate::convert::out_rows(py, x.to_vec(), (r, 2 * n))).transpose()
    }

    /// (R, 6) the internal wrenches reported as ε_d (a copy), or None.
    #[getter]
    fn eps_ref<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, numpy::PyArray2<f64>>>> {
        self.inner.internal_wrench().map(|e| crate::convert::out_rows(py, e.to_vec(), (self.inner.rows(), 6))).transpose()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.get().inner)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(TorqueReplay { inner: pickle::restore::<chaindyn::sim::TorqueReplay>("TorqueReplay", state)? })
    }

    fn __repr__(&self) -> String {
        format!("TorqueReplay(rows={}, dof={}, dt={:?}, feedback={})", self.inner.rows(), self.inner.dof(), self.inner.dt(), if self.inner.feedback().is_some() { "True" } else { "False" })
    }
}
