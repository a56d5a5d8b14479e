//! The robot side of a contact: the compliant wrist (`CompliantWrist`, the core's
//! `control::wrist`) and the hybrid controller with its trajectories (`Circle`,
//! `HybridController`, the core's `control::hybrid`).

use super::args::{change_of_basis, head, mat3, mat6, padded, sc_t2};
use crate::control::PoseReference;
use crate::convert::{checked_matrix, checked_pose, checked_vector, checked_vectors};
use crate::convert::{finite, named, non_negative, out_vector, pose as pose_arg, vec3, vec6, vector, Mat2, Vec1};
use crate::errors::{guard, guard_ok};
use crate::pickle;
use pyo3::types::{PyBytes, PyType};
use chaindyn::state::SizedHybridController;
use chaindyn::contact as ct;
use chaindyn::control::{self as ctl, Trajectory};
use chaindyn::{ContactError, Vec6, SE3};
use nalgebra::{Matrix3, Vector3};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

// --- compliant wrist --------------------------------------------------------------------

/// An end effector on a 6-axis compliant wrist (the paper's Fig. 3(b)): the robot body is
/// the end effector alone (frame E, P = E's origin), joined to the arm's flange F by a
/// spring-damper fʳ = K [p_R − p_E; log(R_R R_Eᵀ)] + B (v_R − v_E), R = F ∘ rest.
///
/// mass, com (3,), inertia (3, 3) of the end effector (frame E); stiffness (6, 6) SPD and
/// damping (6, 6), world-aligned at E; rest (4, 4) the rest frame in the flange frame.
///
/// Pickles as the core's state: the copy is made again by the same constructors, the same
/// numbers bit for bit.
#[pyclass(module = "chaindyn", frozen, name = "CompliantWrist")]
pub(crate) struct PyCompliantWrist {
    pub(super) inner: ct::CompliantWrist,
}

#[pymethods]
impl PyCompliantWrist {
    /// End effector `mass`, `com` (3,), `inertia` (3, 3) about its centre of mass (body frame
    /// E); `stiffness`, `damping` (6, 6) world-aligned at E; `rest` (4, 4) the rest frame in the
    /// flange frame; `gravity` (3,).
    #[new]
    #[pyo3(signature = (mass, com, inertia, stiffness, damping, rest=None, gravity=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        mass: f64,
        com: &Bound<'_, PyAny>,
        inertia: &Bound<'_, PyAny>,
        stiffness: &Bound<'_, PyAny>,
        damping: &Bound<'_, PyAny>,
        rest: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let (com, inertia) = (vec3(com, "com")?, mat3(inertia, "inertia")?);
        let stiffness = mat6(stiffness, "stiffness")?;
        let damping = mat6(damping, "damping")?;
        let rest = match rest {
            Some(r) if !r.is_none() => pose_arg(r, "rest")?,
            _ => SE3::identity(),
        };
        let gravity = gravity.map(|g| vec3(g, "gravity")).transpose()?.unwrap_or(Vector3::new(0.0, 0.0, -9.81));
        let body = guard(py, || ct::RigidBody::new(mass, com, inertia))?;
        let inner = guard(py, || ct::CompliantWrist::new(body, stiffness, damping, rest, gravity))?;
        Ok(Self { inner })
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.get().inner)
    }
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { inner: pickle::restore::<ct::CompliantWrist>("CompliantWrist", state)? })
    }
    /// (Phi_r (6, 6) = I_E⁻¹, b_r (6,)) of the end effector at pose with twist [ṗ_E; ω].
    fn terms<'py>(&self, py: Python<'py>, pose: &Bound<'py, PyAny>, twist: &Bound<'py, PyAny>) -> PyResult<(Mat2<'py>, Vec1<'py>)> {
        let t = self.inner.terms(&pose_arg(pose, "pose")?, &vec6(twist, "twist")?);
        Ok((checked_matrix(py, "phi", &t.phi)?, checked_vector(py, "b", t.b.as_slice())?))
    }
    /// (6,) the spring-damper wrench on the end effector at E.
    fn wrench<'py>(&self, py: Python<'py>, flange: &Bound<'py, PyAny>, flange_twist: &Bound<'py, PyAny>, ee: &Bound<'py, PyAny>, ee_twist: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        let f = self.inner.wrench(&pose_arg(flange, "flange")?, &vec6(flange_twist, "flange_twist")?, &pose_arg(ee, "ee")?, &vec6(ee_twist, "ee_twist")?);
        checked_vector(py, "wrench", f.as_slice())
    }
    /// (4, 4) the flange pose at which the spring alone transmits f_cmd (6,) to the end
    /// effector at ee.
    fn flange_target<'py>(&self, py: Python<'py>, f_cmd: &Bound<'py, PyAny>, ee: &Bound<'py, PyAny>) -> PyResult<Mat2<'py>> {
        let x = self.inner.flange_target(&vec6(f_cmd, "f_cmd")?, &pose_arg(ee, "ee")?);
        checked_pose(py, "flange_target", &x)
    }
}

// --- trajectories and the hybrid controller ---------------------------------------------

/// Constant speed along a circle of `radius` about `center` (3,) in the plane normal to
/// `axis` (3,, default z), starting at center + radius u (u (3,) ⟂ axis, default x), turning
/// positively about axis, period (s); a fixed orientation `rotation` (3, 3).
///
/// Pickles as the core's state: the copy gives the same poses bit for bit.
#[pyclass(module = "chaindyn", frozen, name = "Circle")]
#[derive(Clone)]
pub(crate) struct PyCircle {
    pub(super) inner: ctl::Circle,
}

#[pymethods]
impl PyCircle {
    #[new]
    #[pyo3(signature = (center, radius, period, rotation=None, axis=None, u=None))]
    fn new(py: Python<'_>, center: &Bound<'_, PyAny>, radius: f64, period: f64, rotation: Option<&Bound<'_, PyAny>>, axis: Option<&Bound<'_, PyAny>>, u: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let center = vec3(center, "center")?;
        let axis = axis.map(|a| vec3(a, "axis")).transpose()?.unwrap_or(Vector3::z());
        let u = u.map(|a| vec3(a, "u")).transpose()?.unwrap_or(Vector3::x());
        let rotation = rotation.map(|r| mat3(r, "rotation")).transpose()?.unwrap_or(Matrix3::identity());
        let inner = guard(py, || ctl::Circle::new(center, axis, u, radius, period, rotation))?;
        Ok(Self { inner })
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.get().inner)
    }
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { inner: pickle::restore::<ctl::Circle>("Circle", state)? })
    }
    /// (pose (4, 4), twist [ṗ; ω] (6,), classical acceleration [p̈; ω̇] (6,)).
    fn sample<'py>(&self, py: Python<'py>, t: f64) -> PyResult<(Mat2<'py>, Vec1<'py>, Vec1<'py>)> {
        let s = self.inner.sample(finite(t, "t")?);
        Ok((checked_pose(py, "pose", &s.pose)?, checked_vector(py, "twist", s.twist.as_slice())?, checked_vector(py, "acc", s.acc.as_slice())?))
    }
}

/// The trajectories a Python hybrid controller can follow: the core's circle or pose
/// reference.
pub(crate) type Traj = ctl::AnyTrajectory;

fn trajectory_arg(obj: &Bound<'_, PyAny>) -> PyResult<Traj> {
    if let Ok(c) = obj.cast::<PyCircle>() {
        Ok(Traj::Circle(c.get().inner))
    } else if let Ok(r) = obj.cast::<PoseReference>() {
        Ok(Traj::Pose(r.get().inner.clone()))
    } else {
        match pose_arg(obj, "trajectory") {
            Ok(x) => Ok(Traj::Pose(chaindyn::control::PoseReference::Hold(x))),
            Err(_) => Err(PyTypeError::new_err("trajectory: expected a chaindyn.Circle, a chaindyn.PoseReference or a 4x4 pose")),
        }
    }
}

/// The hybrid controller, eq. (13), using only the robot's model and the contact geometry.
/// Motion channel: a_des = [p̈_d + kd ė + kp e − ω × ṗ; ω̇_d + kd_rot ė_ω + kp_rot e_ω] from the
/// pose error e = [p_d − p; log(R_d Rᵀ)], u_m = S_cᵀ a_des (errors in the constrained
/// directions are left to the contact). Force channel: u_f = f2_d(t) + ki_force ∫ (f2_d − f₂ᶜ) dt
/// with f2_d(t) = force + force_rate t (d,); ki_force = 0 regulates f₂ᶜ + Φ₂₂ʳ⁻¹a₂ʳ exactly
/// (eq. (15)); the integral is the optional slow outer loop on f₂ᶜ (must be slow: see the core's
/// stability bound).
///
/// frame="surface": the trajectory is the robot body's pose relative to the contact frame C
/// (fixed in the environment body, e.g. a circle drawn on a plate), tracked in C's coordinates;
/// with constraint_feedforward=True the robot's constrained acceleration a₂ʳ = Φ₂₂ʳ(u_f − f₂ᶜ),
/// from the f₂ᶜ measured by update_integral, is fed forward so that the relative motion obeys
/// α̇ = α̇_des − S₁ᵀaᵉ (only the environment's own motion within the freedoms remains).
///
/// trajectory: a Circle, a PoseReference or a fixed pose (4, 4); force (d,) the desired
/// f₂ᶜ (its length is the contact's d); gains ≥ 0 (kp_rot, kd_rot default kp, kd); frame
/// "world" or "surface"; constraint_feedforward needs frame="surface".
///
/// Pickles as the core's state, with its run state (integral, measured_f2c,
/// measured_transmission): the copy computes the same torques bit for bit.
#[pyclass(module = "chaindyn", name = "HybridController")]
#[derive(Clone)]
pub(crate) struct PyHybridController {
    pub(crate) inner: ctl::HybridController<Traj>,
    /// d, the length of the force reference.
    pub(crate) d: usize,
}

#[pymethods]
impl PyHybridController {
    #[new]
    #[pyo3(signature = (trajectory, force, kp, kd, kp_rot=None, kd_rot=None, ki_force=0.0, force_rate=None, frame=ctl::MotionFrame::default().name(), constraint_feedforward=false), text_signature = "(trajectory, force, kp, kd, kp_rot=None, kd_rot=None, ki_force=0.0, force_rate=None, frame=\"world\", constraint_feedforward=False)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        trajectory: &Bound<'_, PyAny>,
        force: &Bound<'_, PyAny>,
        kp: f64,
        kd: f64,
        kp_rot: Option<f64>,
        kd_rot: Option<f64>,
        ki_force: f64,
        force_rate: Option<&Bound<'_, PyAny>>,
        frame: &str,
        constraint_feedforward: bool,
    ) -> PyResult<Self> {
        let frame = named(ctl::MotionFrame::parse(frame), "frame")?;
        let traj = trajectory_arg(trajectory)?;
        let f: Vec<f64> = {
            let n = force.len().map_err(|_| PyTypeError::new_err("force: expected a 1-D array of length d"))?;
            if n > 6 {
                return Err(PyValueError::new_err(format!("force: expected length d ≤ 6, got {n}")));
            }
            vector(force, "force", n)?
        };
        let d = f.len();
        let mut profile = ctl::ForceProfile::constant(&f);
        if let Some(r) = force_rate {
            profile.rate = padded(r, "force_rate", d)?;
        }
        let gains = ctl::HybridGains { kp, kd, kp_rot: kp_rot.unwrap_or(kp), kd_rot: kd_rot.unwrap_or(kd), ki_force };
        gains.check().map_err(|e| PyValueError::new_err(e.to_string()))?;
        let inner = ctl::HybridController::new(traj, profile, gains).in_frame(frame).with_constraint_feedforward(constraint_feedforward).map_err(|e| match e {
            ContactError::FeedforwardNeedsSurfaceFrame => PyValueError::new_err("constraint_feedforward: needs frame=\"surface\" (the trajectory relative to the contact frame)"),
            e => PyValueError::new_err(e.to_string()),
        })?;
        Ok(Self { inner, d })
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let c = slf.try_borrow()?;
        let sized = SizedHybridController { controller: c.inner.clone(), d: c.d };
        drop(c);
        pickle::reduce_saved(slf, &sized)
    }
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let s = pickle::restore::<SizedHybridController<Traj>>("HybridController", state)?;
        Ok(Self { inner: s.controller, d: s.d })
    }
    /// "world" or "surface": where the trajectory is expressed.
    #[getter]
    fn frame(&self) -> &'static str {
        self.inner.frame.name()
    }
    /// Whether the constraint-motion feedforward is on.
    #[getter]
    fn constraint_feedforward(&self) -> bool {
        self.inner.constraint_feedforward
    }
    /// (d,) the last f₂ᶜ given to update_integral, or None.
    #[getter]
    fn measured_f2c<'py>(&self, py: Python<'py>) -> Option<Vec1<'py>> {
        self.inner.measured_f2c.as_ref().map(|f| out_vector(py, head(f, self.d)))
    }
    /// (6,) the last measured f_w − fʳ (zero for a rigid arm; the simulator sets it for a
    /// compliant wrist).
    #[getter]
    fn measured_transmission<'py>(&self, py: Python<'py>) -> Vec1<'py> {
        out_vector(py, self.inner.measured_transmission.as_slice())
    }
    /// Sets the measured transmission error `f_w − fʳ` (6,) used by the feedforward.
    #[setter]
    fn set_measured_transmission(&mut self, value: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.measured_transmission = vec6(value, "measured_transmission")?;
        Ok(())
    }
    /// d, the number of force coordinates it regulates.
    #[getter]
    fn d(&self) -> usize {
        self.d
    }
    /// (d,) the outer loop's integral.
    #[getter]
    fn integral<'py>(&self, py: Python<'py>) -> Vec1<'py> {
        out_vector(py, head(&self.inner.integral, self.d))
    }
    /// The gains by name: kp, kd, kp_rot, kd_rot, ki_force.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = &self.inner.gains;
        let out = PyDict::new(py);
        for (k, v) in [("kp", g.kp), ("kd", g.kd), ("kp_rot", g.kp_rot), ("kd_rot", g.kd_rot), ("ki_force", g.ki_force)] {
            out.set_item(k, v)?;
        }
        Ok(out)
    }
    /// (d,) f2_d(t).
    fn force_reference<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Vec1<'py>> {
        checked_vector(py, "force", head(&self.inner.force.at(finite(t, "t")?), self.d))
    }
    /// Eq. (13) at time ``t`` for the robot body's ``Phi_r`` (6, 6), ``b_r`` (6,), ``pose`` (4, 4) and
    /// twist ``[ṗ; ω]`` (6,) at P, and the contact's world ``S_c`` (6, 6 − d) and ``T2`` (6, d) (default:
    /// the fixed rule). For frame="surface": the contact frame's world pose ``contact_frame``
    /// (4, 4, default identity) and the environment body's twist ``v_e`` (6,) at P (default 0).
    /// Returns a dict: u_m (6 − d,), u_f (d,), f_r (6,), motion_error (6 − d,).
    #[pyo3(signature = (t, Phi_r, b_r, pose, twist, S_c, T2=None, contact_frame=None, v_e=None))]
    #[allow(clippy::too_many_arguments, non_snake_case)]
    fn control<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        Phi_r: &Bound<'py, PyAny>,
        b_r: &Bound<'py, PyAny>,
        pose: &Bound<'py, PyAny>,
        twist: &Bound<'py, PyAny>,
        S_c: &Bound<'py, PyAny>,
        T2: Option<&Bound<'py, PyAny>>,
        contact_frame: Option<&Bound<'py, PyAny>>,
        v_e: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = finite(t, "t")?;
        let phi = mat6(Phi_r, "Phi_r")?;
        let robot = ct::RobotTerms { phi, b: vec6(b_r, "b_r")?, pose: pose_arg(pose, "pose")?, v: vec6(twist, "twist")? };
        let (sc, t2) = sc_t2(S_c, T2)?;
        if 6 - sc.cols() != self.d {
            return Err(PyValueError::new_err(format!("S_c: the controller regulates d = {} force coordinates, S_c has {} columns (expected {})", self.d, sc.cols(), 6 - self.d)));
        }
        let cb = change_of_basis(py, &phi, &sc, t2.as_ref())?;
        let frame = match contact_frame {
            Some(x) => pose_arg(x, "contact_frame")?,
            None => SE3::identity(),
        };
        let v_e = match v_e {
            Some(v) => vec6(v, "v_e")?,
            None => Vec6::zeros(),
        };
        let geom = ct::ContactGeometry { frame, sc, t2: ct::Subspace::from_column_major(cb.t2().clone_owned().as_slice()) };
        let out = guard_ok(py, || self.inner.control_moving(t, &robot, &geom, &v_e, &cb))?;
        let k = 6 - self.d;
        checked_vectors(py, &[
            ("u_m", head(&out.u_m, k)),
            ("u_f", head(&out.u_f, self.d)),
            ("f_r", out.f_r.as_slice()),
            ("motion_error", head(&out.motion_error, k)),
        ])
    }
    /// ∫ += dt (f2_d(t) − f2c) for a measured f2c (d,), which is also kept for the
    /// constraint-motion feedforward.
    fn update_integral(&mut self, t: f64, dt: f64, f2c: &Bound<'_, PyAny>) -> PyResult<()> {
        let f = padded(f2c, "f2c", self.d)?;
        self.inner.update_integral(finite(t, "t")?, non_negative(dt, "dt")?, &f, self.d);
        Ok(())
    }
    fn __repr__(&self) -> String {
        let g = &self.inner.gains;
        format!("HybridController(d={}, kp={}, kd={}, ki_force={})", self.d, g.kp, g.kd, g.ki_force)
    }
}

