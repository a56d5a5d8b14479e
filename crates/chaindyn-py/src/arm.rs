//! `chaindyn.Arm`: one serial arm cut out of a URDF (the core `Model`) and its workspace
//! (the core `Data`).

use crate::convert::{checked_matrix, checked_pose, checked_rows, checked_scalar, checked_vector};
use crate::convert::{batch_args, out_pose, out_vector, pose, try_zeros, vector, vector_into, Count, Mat2, Vec1};
use crate::errors::{batch, guard, guard_ok, IntoPyErr};
use crate::pickle;
use chaindyn::algorithms as alg;
use chaindyn::{ArmOptions, Data, Model};
use nalgebra::Vector3;
use numpy::ndarray::IntoDimension;
use numpy::{PyArray, PyArray3};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyMapping, PyType};
use std::convert::Infallible;
use std::path::PathBuf;
use std::sync::Arc;

/// A serial chain from a base link to a tip link of a URDF: revolute, continuous and
/// prismatic joints; fixed and locked joints folded into their parent body; everything
/// rigidly attached to a moving body (a hand, locked fingers) carried along.
///
/// Holds the immutable model and its workspace; methods are not re-entrant.
///
/// Pickles (multiprocessing, Ray, Dask) as the core's state of its model (joints, inertias,
/// frames, poses, not the URDF text): the copy gives the same numbers bit for bit.
#[pyclass(module = "chaindyn")]
pub struct Arm {
    /// Shared with the batch calls in flight, which run without a borrow of the `Arm`.
    model: Arc<Model>,
    data: Data,
    /// The checked arguments of the current call (q, then the velocity-like ones), reused
    /// so that a call allocates nothing but its outputs.
    args: [Vec<f64>; 3],
    /// The inverse-kinematics workspace, made at the first `inverse_kinematics`.
    ik: Option<Box<chaindyn::kinematics::IkWorkspace>>,
}

/// Build the core options from the Python keyword arguments.
fn options(
    tip_link: String,
    base_link: Option<String>,
    base_pose: Option<&Bound<'_, PyAny>>,
    tool_pose: Option<&Bound<'_, PyAny>>,
    locked: Option<&Bound<'_, PyAny>>,
    gravity: Option<&Bound<'_, PyAny>>,
) -> PyResult<ArmOptions> {
    let mut opts = ArmOptions::new(tip_link);
    opts.base_link = base_link;
    if let Some(p) = base_pose {
        opts.base_pose = pose(p, "base_pose")?;
    }
    if let Some(p) = tool_pose {
        opts.tool_pose = pose(p, "tool_pose")?;
    }
    if let Some(g) = gravity {
        let g = vector(g, "gravity", 3)?;
        opts.gravity = Vector3::new(g[0], g[1], g[2]);
    }
    if let Some(locked) = locked {
        let map = locked.cast::<PyMapping>().map_err(|_| {
            PyTypeError::new_err(format!(
                "locked: expected a mapping of joint names to values, got {}",
                locked.get_type().name().map(|n| n.to_string()).unwrap_or_default()
            ))
        })?;
        for item in map.items()?.iter() {
            let (name, value): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
            let name: String = name
                .extract()
                .map_err(|_| PyTypeError::new_err("locked: joint names must be strings"))?;
            let value: f64 = value.extract().map_err(|_| {
                PyTypeError::new_err(format!("locked['{name}']: expected a float"))
            })?;
            if !value.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "locked['{name}'] is not finite ({value})"
                )));
            }
            opts.locked.push((name, value));
        }
    }
    Ok(opts)
}

/// Forward kinematics and the placement of every carried frame.
fn link_placements(m: &Model, d: &mut Data, [q, ..]: &[Vec<f64>; 3]) {
    alg::forward_kinematics(m, d, q);
    alg::frame_placements(m, d);
}

impl Arm {
    fn new(model: Model) -> Arm {
        let data = Data::new(&model);
        let n = model.dof();
        Arm { model: Arc::new(model), data, args: [vec![0.0; n], vec![0.0; n], vec![0.0; n]], ik: None }
    }

    /// Cut an arm out of URDF text.
    fn build(py: Python<'_>, xml: &str, opts: ArmOptions) -> PyResult<Arm> {
        let model = guard(py, || Model::from_urdf_str(xml, &opts))?;
        Ok(Arm::new(model))
    }

    /// The core model (copied into a `DualArm`).
    pub(crate) fn model(&self) -> &Model {
        &self.model
    }

    /// Check and convert the arguments `(object, name)` of a call into `self.args[..K]`
    /// (each of length n), in order.
    #[inline(always)]
    fn load<const K: usize>(&mut self, objs: [(&Bound<'_, PyAny>, &str); K]) -> PyResult<()> {
        for (buf, (obj, name)) in self.args.iter_mut().zip(&objs) {
            vector_into(obj, name, buf)?;
        }
        Ok(())
    }

    /// One single-state call: the arguments checked into `self.args[..K]`, then `f` on the
    /// model, the workspace and the arguments (a panic becomes a `ChaindynError`).
    #[inline(always)]
    fn call<const K: usize, T>(&mut self, py: Python<'_>, objs: [(&Bound<'_, PyAny>, &str); K], f: impl FnOnce(&Model, &mut Data, &[Vec<f64>; 3]) -> T) -> PyResult<T> {
        self.load(objs)?;
        let (m, d, args) = (&*self.model, &mut self.data, &self.args);
        guard_ok(py, || f(m, d, args))
    }

    /// [`Arm::call`] for a core call that can fail (its error mapped as [`guard`] maps it).
    #[inline(always)]
    fn try_call<const K: usize, T, E: IntoPyErr>(&mut self, py: Python<'_>, objs: [(&Bound<'_, PyAny>, &str); K], f: impl FnOnce(&Model, &mut Data, &[Vec<f64>; 3]) -> Result<T, E>) -> PyResult<T> {
        self.load(objs)?;
        let (m, d, args) = (&*self.model, &mut self.data, &self.args);
        guard(py, || f(m, d, args))
    }

    /// One batch call of `K` (B, n) arrays with the GIL released: `f(model, arguments, out)`
    /// fills `out` (B · `width` values), returned as an array of `shape(B)` (a non-finite
    /// entry a `DynamicsError` naming `name` and the row).
    fn batch_call<'py, const K: usize, D: IntoDimension, E: IntoPyErr + Send>(
        slf: &Bound<'py, Self>,
        threads: Option<&Bound<'_, PyAny>>,
        args: [(&Bound<'py, PyAny>, &str); K],
        (name, width, shape): (&str, usize, impl FnOnce(usize) -> D),
        f: impl Send + FnOnce(&Model, &[Vec<f64>; K], &mut [f64]) -> Result<(), E>,
    ) -> PyResult<Bound<'py, PyArray<f64, D::Dim>>> {
        let (py, model) = (slf.py(), Arc::clone(&slf.try_borrow()?.model));
        let (threads, b, args) = batch_args(threads, args, model.dof())?;
        let mut out = try_zeros(b, width, &format!("{name}: cannot allocate the output of {b} rows"))?;
        batch(py, threads, || f(&model, &args, &mut out))?;
        checked_rows(py, name, out, b, shape(b))
    }
}

#[pymethods]
impl Arm {
    /// Load an arm from a URDF file.
    ///
    /// path: the URDF file. tip_link: last link of the chain (carries the tool frame).
    /// base_link: first link (fixed in the world); default the URDF root.
    /// base_pose: (4, 4) pose of the base link in the world; default identity.
    /// tool_pose: (4, 4) pose of the tool frame in the tip link's frame; default identity.
    /// Both must be rigid transforms (orthonormal rotation, det +1 to 1e-9, last row
    /// 0 0 0 1), else ValueError.
    /// locked: joint name -> value (rad or m) for joints held fixed, e.g. a Panda's fingers.
    /// gravity: (3,) in the world frame; default (0, 0, -9.81).
    ///
    /// Raises ModelError (a ValueError) when the URDF or the options cannot be honoured.
    #[classmethod]
    #[pyo3(signature = (path, tip_link, base_link=None, base_pose=None, tool_pose=None, locked=None, gravity=None))]
    #[allow(clippy::too_many_arguments)]
    fn from_urdf(
        _cls: &Bound<'_, PyType>,
        py: Python<'_>,
        path: PathBuf,
        tip_link: String,
        base_link: Option<String>,
        base_pose: Option<&Bound<'_, PyAny>>,
        tool_pose: Option<&Bound<'_, PyAny>>,
        locked: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Arm> {
        let opts = options(tip_link, base_link, base_pose, tool_pose, locked, gravity)?;
        // As `Model::from_urdf_file`, keeping the text for pickling.
        let xml = guard(py, || {
            chaindyn::model::read_text_file(&path, "URDF file", chaindyn::model::MAX_URDF_BYTES)
                .map_err(|e| chaindyn::ModelError::Io { path: e.path, reason: e.reason })
        })?;
        Arm::build(py, &xml, opts)
    }

    /// Load an arm from URDF text; arguments as ``from_urdf``.
    #[classmethod]
    #[pyo3(signature = (xml, tip_link, base_link=None, base_pose=None, tool_pose=None, locked=None, gravity=None))]
    #[allow(clippy::too_many_arguments)]
    fn from_urdf_string(
        _cls: &Bound<'_, PyType>,
        py: Python<'_>,
        xml: &str,
        tip_link: String,
        base_link: Option<String>,
        base_pose: Option<&Bound<'_, PyAny>>,
        tool_pose: Option<&Bound<'_, PyAny>>,
        locked: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Arm> {
        let opts = options(tip_link, base_link, base_pose, tool_pose, locked, gravity)?;
        Arm::build(py, xml, opts)
    }

    /// Number of degrees of freedom n.
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// The n movable joints, base to tip (the order of q).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joint_names().to_vec()
    }

    /// Every URDF link the arm carries (the keys of ``link_poses``).
    #[getter]
    fn link_names(&self) -> Vec<String> {
        self.model.frames().iter().map(|f| f.name.clone()).collect()
    }

    /// (lower (n,), upper (n,)) position limits; ±inf where the URDF gives none.
    #[getter]
    fn joint_limits<'py>(&self, py: Python<'py>) -> (Vec1<'py>, Vec1<'py>) {
        let lower: Vec<f64> = self.model.joints().iter().map(|j| j.lower).collect();
        let upper: Vec<f64> = self.model.joints().iter().map(|j| j.upper).collect();
        (out_vector(py, &lower), out_vector(py, &upper))
    }

    /// Name of the base link, the first link of the chain (fixed in the world).
    #[getter]
    fn base_link(&self) -> String {
        self.model.base_link().to_string()
    }

    /// Name of the tip link, the last link of the chain (it carries the tool frame).
    #[getter]
    fn tip_link(&self) -> String {
        self.model.tip_link().to_string()
    }

    /// (4, 4) pose of the base link in the world.
    #[getter]
    fn base_pose<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_pose(py, self.model.base_pose())
    }

    /// (4, 4) pose of the tool frame in the tip link's frame.
    #[getter]
    fn tool_pose<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_pose(py, self.model.tool_pose())
    }

    /// (3,) gravity in the world frame.
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Vec1<'py> {
        out_vector(py, self.model.gravity().as_slice())
    }

    /// (4, 4) tool pose in the world. q: (n,).
    fn fk<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Mat2<'py>> {
        self.call(py, [(q, "q")], |m, d, [q, ..]| alg::forward_kinematics(m, d, q))?;
        checked_pose(py, "tool_pose", &self.data.tool_pose)
    }

    /// World pose (4, 4) of every link the arm carries, by name. q: (n,).
    fn link_poses<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        self.call(py, [(q, "q")], link_placements)?;
        let out = PyDict::new(py);
        for (frame, x) in self.model.frames().iter().zip(&self.data.frame_poses) {
            out.set_item(&frame.name, out_pose(py, x))?;
        }
        Ok(out)
    }

    /// World pose (4, 4) of link ``name`` (ValueError if the arm does not carry it).
    fn link_pose<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, name: &str) -> PyResult<Mat2<'py>> {
        self.load([(q, "q")])?;
        let k = self
            .model
            .frame_index(name)
            .ok_or_else(|| PyValueError::new_err(format!("unknown link '{name}' (not carried by this arm)")))?;
        self.call(py, [], link_placements)?;
        checked_pose(py, "link pose", &self.data.frame_poses[k])
    }

    /// (6, n) tool Jacobian, world-aligned at the tool origin: J q̇ = [ṗ; ω].
    fn jacobian<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Mat2<'py>> {
        self.call(py, [(q, "q")], |m, d, [q, ..]| {
            alg::tool_jacobian(m, d, q);
        })?;
        checked_matrix(py, "jacobian", &self.data.jacobian)
    }

    /// (6,) classical bias of the tool origin: [p̈; ω̇] = J q̈ + J̇q̇.
    fn jdot_qdot<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, qd: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        let a = self.call(py, [(q, "q"), (qd, "qd")], |m, d, [q, qd, _]| alg::jdot_qdot(m, d, q, qd))?;
        checked_vector(py, "jdot_qdot", a.as_slice())
    }

    /// Spatial acceleration bias (6,) at the tool origin, world-aligned: [p̈ − ω × ṗ; ω̇]
    /// for q̈ = 0 (docs/theory.md §6).
    fn jdot_qdot_spatial<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, qd: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        let a = self.call(py, [(q, "q"), (qd, "qd")], |m, d, [q, qd, _]| alg::jdot_qdot_spatial(m, d, q, qd))?;
        checked_vector(py, "jdot_qdot_spatial", a.as_slice())
    }

    /// (n,) inverse dynamics τ = D(q) q̈ + C(q, q̇).
    fn rnea<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
    ) -> PyResult<Vec1<'py>> {
        self.call(py, [(q, "q"), (qd, "qd"), (qdd, "qdd")], |m, d, [q, qd, qdd]| {
            alg::rnea(m, d, q, qd, qdd);
        })?;
        checked_vector(py, "tau", self.data.tau.as_slice())
    }

    /// (n, n) joint-space mass matrix D(q), full and symmetric.
    fn mass_matrix<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Mat2<'py>> {
        self.call(py, [(q, "q")], |m, d, [q, ..]| {
            alg::crba(m, d, q);
        })?;
        checked_matrix(py, "mass_matrix", &self.data.mass)
    }

    /// (n,) C(q, q̇) = RNEA(q, q̇, 0): Coriolis, centrifugal and gravity terms.
    fn nonlinear_effects<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, qd: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        self.call(py, [(q, "q"), (qd, "qd")], |m, d, [q, qd, _]| {
            alg::nonlinear_effects(m, d, q, qd);
        })?;
        checked_vector(py, "nonlinear_effects", self.data.nle.as_slice())
    }

    /// (n,) gravity torques RNEA(q, 0, 0).
    fn gravity_torques<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        self.call(py, [(q, "q")], |m, d, [q, ..]| {
            alg::gravity_torques(m, d, q);
        })?;
        checked_vector(py, "gravity_torques", self.data.g.as_slice())
    }

    /// (n,) q̈ = D⁻¹ (τ − C(q, q̇)). Raises DynamicsError if D is singular.
    fn forward_dynamics<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> PyResult<Vec1<'py>> {
        self.try_call(py, [(q, "q"), (qd, "qd"), (tau, "tau")], |m, d, [q, qd, tau]| alg::forward_dynamics(m, d, q, qd, tau).map(|_| ()))?;
        checked_vector(py, "qdd", self.data.qdd.as_slice())
    }

    /// Analytic derivatives of the inverse dynamics (docs/derivatives.md) as three (n, n)
    /// arrays ``(dtau_dq, dtau_dqd, M)``: ∂τ/∂q, ∂τ/∂q̇ and ∂τ/∂q̈ = D(q) (full), row i for τᵢ
    /// (Pinocchio's ``computeRNEADerivatives`` layout).
    fn rnea_derivatives<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
    ) -> PyResult<(Mat2<'py>, Mat2<'py>, Mat2<'py>)> {
        self.call(py, [(q, "q"), (qd, "qd"), (qdd, "qdd")], |m, d, [q, qd, qdd]| {
            alg::rnea_derivatives(m, d, q, qd, qdd);
        })?;
        let d = &self.data;
        Ok((checked_matrix(py, "dtau_dq", &d.dtau_dq)?, checked_matrix(py, "dtau_dqd", &d.dtau_dqd)?, checked_matrix(py, "mass_matrix", &d.mass)?))
    }

    /// Analytic derivatives of the forward dynamics q̈ = D⁻¹ (τ − C(q, q̇)) (docs/derivatives.md)
    /// as three (n, n) arrays ``(dqdd_dq, dqdd_dqd, Minv)``: ∂q̈/∂q, ∂q̈/∂q̇ and ∂q̈/∂τ = D⁻¹
    /// (full), row i for q̈ᵢ (Pinocchio's ``computeABADerivatives`` layout). Raises
    /// DynamicsError if D is singular.
    fn forward_dynamics_derivatives<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> PyResult<(Mat2<'py>, Mat2<'py>, Mat2<'py>)> {
        self.try_call(py, [(q, "q"), (qd, "qd"), (tau, "tau")], |m, d, [q, qd, tau]| {
            alg::forward_dynamics_derivatives(m, d, q, qd, tau).map(|_| ())
        })?;
        let d = &self.data;
        Ok((checked_matrix(py, "dqdd_dq", &d.dqdd_dq)?, checked_matrix(py, "dqdd_dqd", &d.dqdd_dqd)?, checked_matrix(py, "minv", &d.minv)?))
    }

    /// Operational space at the tool origin (docs/theory.md §6, spatial, world-aligned):
    /// Φ = J D⁻¹ Jᵀ (6, 6) and b = (J̇q̇)_spatial − J D⁻¹ C (6,), so that the tool's spatial
    /// acceleration under τ = C + Jᵀ f is Φ f + b. Raises DynamicsError if D is singular.
    fn op_space<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, qd: &Bound<'py, PyAny>) -> PyResult<(Mat2<'py>, Vec1<'py>)> {
        let (phi, b) = self.try_call(py, [(q, "q"), (qd, "qd")], |m, d, [q, qd, _]| alg::op_space(m, d, q, qd).map(|(phi, b)| (*phi, *b)))?;
        Ok((checked_matrix(py, "phi", &phi)?, checked_vector(py, "b", b.as_slice())?))
    }

    /// Kinetic energy ½ q̇ᵀ D q̇ (float).
    fn kinetic_energy(&mut self, py: Python<'_>, q: &Bound<'_, PyAny>, qd: &Bound<'_, PyAny>) -> PyResult<f64> {
        let e = self.call(py, [(q, "q"), (qd, "qd")], |m, d, [q, qd, _]| alg::kinetic_energy(m, d, q, qd))?;
        checked_scalar(py, "kinetic_energy", e)
    }

    /// Potential energy −Σ mᵢ gᵀ cᵢ of the moving bodies (float), zero at the world origin.
    fn potential_energy(&mut self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<f64> {
        let e = self.call(py, [(q, "q")], |m, d, [q, ..]| alg::potential_energy(m, d, q))?;
        checked_scalar(py, "potential_energy", e)
    }

    /// Forward dynamics of B states: q, qd, tau (B, n) → q̈ (B, n); row b is exactly
    /// ``forward_dynamics(q[b], qd[b], tau[b])``. Runs over ``threads`` threads (None: every
    /// core) with the GIL released. Raises ValueError for a bad shape or a non-finite entry
    /// (naming its row), DynamicsError naming the first row whose mass matrix is singular
    /// (message ``row b: ...``, attribute ``.row``), MemoryError (naming what and the bytes)
    /// if the copy of an input or the output cannot be allocated.
    #[pyo3(signature = (q, qd, tau, threads=None))]
    fn forward_dynamics_batch<'py>(
        slf: &Bound<'py, Self>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        threads: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Mat2<'py>> {
        let n = slf.try_borrow()?.model.dof();
        Self::batch_call(slf, threads, [(q, "q"), (qd, "qd"), (tau, "tau")], ("qdd", n, |b| [b, n]), |model, [q, qd, tau], qdd| {
            chaindyn::batch::forward_dynamics(model, q, qd, tau, qdd)
        })
    }

    /// Inverse dynamics of B states: q, qd, qdd (B, n) → τ (B, n); row b is exactly
    /// ``rnea(q[b], qd[b], qdd[b])``. Threads and errors as for ``forward_dynamics_batch``.
    #[pyo3(signature = (q, qd, qdd, threads=None))]
    fn rnea_batch<'py>(
        slf: &Bound<'py, Self>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
        threads: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Mat2<'py>> {
        let n = slf.try_borrow()?.model.dof();
        Self::batch_call(slf, threads, [(q, "q"), (qd, "qd"), (qdd, "qdd")], ("tau", n, |b| [b, n]), |model, [q, qd, qdd], tau| {
            chaindyn::batch::rnea(model, q, qd, qdd, tau);
            Ok::<_, Infallible>(())
        })
    }

    /// Mass matrices of B configurations: q (B, n) → D (B, n, n), each full and symmetric;
    /// ``D[b]`` is exactly ``mass_matrix(q[b])``. Threads and errors as for
    /// ``forward_dynamics_batch``.
    #[pyo3(signature = (q, threads=None))]
    fn mass_matrix_batch<'py>(slf: &Bound<'py, Self>, q: &Bound<'py, PyAny>, threads: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let n = slf.try_borrow()?.model.dof();
        Self::batch_call(slf, threads, [(q, "q")], ("mass_matrix", n * n, |b| [b, n, n]), |model, [q], mass| {
            chaindyn::batch::crba(model, q, mass);
            Ok::<_, Infallible>(())
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        pickle::reduce_saved(slf, &*slf.try_borrow()?.model)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Arm> {
        Ok(Arm::new(pickle::restore::<Model>("Arm", state)?))
    }

    fn __repr__(&self) -> String {
        format!(
            "Arm(base_link='{}', tip_link='{}', dof={}, joint_names={:?})",
            self.model.base_link(),
            self.model.tip_link(),
            self.model.dof(),
            self.model.joint_names()
        )
    }

    /// Inverse kinematics: a joint configuration q (n,) within the joint limits whose tool
    /// frame is at `target`, a (4, 4) homogeneous world pose of the tool frame.
    ///
    /// The search is a Levenberg–Marquardt iteration on the pose error
    /// e = [p − p_target; log(R R_targetᵀ)] (m and rad; the rotation error by its log map),
    /// with the joint limits enforced by projection (continuous joints have none) and a pull
    /// towards the seed in the null space of a redundant arm (more than six joints). It
    /// starts from `q_seed` (n,) (default: the neutral configuration, 0 clamped into the
    /// limits; a seed outside the limits is clamped into them) and stops when
    /// ‖e‖ ≤ `tol`. A run that stalls or takes `max_iterations` iterations is followed by up to
    /// `restarts` runs from random configurations within the limits, drawn from a generator
    /// with a fixed seed (0x5EED0F1C20260001, the Rust crate's DEFAULT_IK_SEED), so that
    /// the same call always returns the same q. A converged run from the seed is returned at
    /// once; otherwise the nearer to the seed of the first two converged restarts. Revolute
    /// joints are finally moved by the multiple of 2π nearest the seed that keeps them within
    /// their limits.
    ///
    /// Raises DynamicsError when no run converges: the message names the arm (its base and
    /// tip links) and the best residual; attributes `arm` (str), `position_error` (m),
    /// `orientation_error` (rad), `runs` (int), `best` (the best configuration found, (n,),
    /// within the limits). ValueError for a target that is not a rigid transform, a seed of
    /// the wrong length or with a non-finite entry, tol ≤ 0 or not finite, max_iterations
    /// outside 1 to 10000 or restarts outside 0 to 100000 (the message names the argument,
    /// however large the value). Ctrl-C stops the search between two runs
    /// (KeyboardInterrupt).
    #[pyo3(signature = (target, q_seed=None, *, tol=chaindyn::kinematics::IkOptions::DEFAULT.tol, max_iterations=Count::of(chaindyn::kinematics::IkOptions::DEFAULT.max_iterations as i64), restarts=Count::of(chaindyn::kinematics::IkOptions::DEFAULT.restarts as i64)), text_signature = "($self, target, q_seed=None, *, tol=1e-12, max_iterations=100, restarts=50)")]
    fn inverse_kinematics<'py>(
        &mut self,
        py: Python<'py>,
        target: &Bound<'py, PyAny>,
        q_seed: Option<&Bound<'py, PyAny>>,
        tol: f64,
        max_iterations: Count,
        restarts: Count,
    ) -> PyResult<Vec1<'py>> {
        let target = pose(target, "target")?;
        let options = crate::ik::options(tol, &max_iterations, &restarts)?;
        let seeded = match q_seed {
            Some(s) => {
                self.load([(s, "q_seed")])?;
                true
            }
            None => false,
        };
        let model = &self.model;
        let ws = self.ik.get_or_insert_with(|| Box::new(chaindyn::kinematics::IkWorkspace::new(model)));
        let seed = if seeded { Some(&self.args[0][..]) } else { None };
        let mut hook = crate::ik::Interrupt::new(py);
        let found = guard(py, || Ok::<_, PyErr>(chaindyn::kinematics::inverse_cancellable(model, ws, &target, seed, &options, &mut || hook.stop()).map(<[f64]>::to_vec)))?;
        let q = hook.result(found)?;
        checked_vector(py, "q", &q)
    }
}
