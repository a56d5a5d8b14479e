//! Featherstone's contact model and hybrid motion/force control (the core `contact` module,
//! docs/theory.md §6): the building blocks (`ChangeOfBasis`, `reciprocal_complement`,
//! `contact_dynamics`, `contact_force`, `hybrid_force`), contact types (`Contact`),
//! environments (`Environment`), the compliant-wrist robot body (`CompliantWrist`), the
//! hybrid controller (`HybridController`, `Circle`) and the simulation of a rigid arm in
//! contact (`ContactSimulation`, `ContactRecord`).
//!
//! All 6-vectors are spatial, world-aligned at the contact point P, `[linear; angular]`. A
//! basis is a `(6, k)` array of columns. Without `T2`, the fixed rule of the core's
//! `reciprocal_complement` picks the basis of `(Sᶜ)^⊥`, everywhere.

use crate::arm::Arm;
use crate::control::PoseReference;
use crate::convert::{checked_matrix, checked_pose, checked_vector};
use crate::convert::{columns, finite, matrix, named, non_negative, out_matrix, out_pose, out_vector, pose as pose_arg, positive, vec3, vec6, vector};
use crate::errors::{contact_run_error, detached, guard, guard_ok, run_length_error};
use chaindyn::contact as ct;
use chaindyn::control::{self as ctl, Trajectory};
use chaindyn::sim as csim;
use chaindyn::{ContactError, RunLengthError, Vec6, SE3};
use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

type Vec1<'py> = Bound<'py, PyArray1<f64>>;
type Mat2<'py> = Bound<'py, PyArray2<f64>>;
type Arr1 = Py<PyArray1<f64>>;
type Arr2 = Py<PyArray2<f64>>;

// --- argument helpers -------------------------------------------------------------------

fn mat6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix6<f64>> {
    let m = matrix(obj, name, 6, 6)?;
    Ok(Matrix6::from_column_slice(m.as_slice()))
}

fn mat3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3<f64>> {
    let m = matrix(obj, name, 3, 3)?;
    Ok(Matrix3::from_column_slice(m.as_slice()))
}

/// A `(6, k)` basis as a core `Subspace`.
fn basis(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<ct::Subspace> {
    let m: DMatrix<f64> = columns(obj, name, 6, 6)?;
    Ok(ct::Subspace::from_column_major(m.as_slice()))
}

/// `S_c` and an optional `T2` with the column counts checked (`T2` has 6 − k columns).
fn sc_t2(sc: &Bound<'_, PyAny>, t2: Option<&Bound<'_, PyAny>>) -> PyResult<(ct::Subspace, Option<ct::Subspace>)> {
    let sc = basis(sc, "S_c")?;
    let t2 = match t2 {
        Some(t) if !t.is_none() => {
            let t = basis(t, "T2")?;
            if t.cols() != 6 - sc.cols() {
                return Err(PyValueError::new_err(format!("T2: expected shape (6, {}) (6 − columns of S_c), got (6, {})", 6 - sc.cols(), t.cols())));
            }
            Some(t)
        }
        _ => None,
    };
    Ok((sc, t2))
}

/// The first `n` entries of a 6-vector.
fn head(v: &Vec6, n: usize) -> &[f64] {
    &v.as_slice()[..n]
}

/// A length-`n` vector zero-padded to 6.
fn padded(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec6> {
    let v = vector(obj, name, n)?;
    let mut out = Vec6::zeros();
    out.as_mut_slice()[..n].copy_from_slice(&v);
    Ok(out)
}

fn change_of_basis(py: Python<'_>, phi_r: &Matrix6<f64>, sc: &ct::Subspace, t2: Option<&ct::Subspace>) -> PyResult<ct::ChangeOfBasis> {
    guard(py, || ct::ChangeOfBasis::from(phi_r, sc, t2))
}

// --- change of basis and the building blocks --------------------------------------------

/// Featherstone's special basis for `(Φʳ, Sᶜ)` (§5): `S1 = S_c`, `T2` (given, or by the fixed
/// rule), `T1 = Φʳ⁻¹ S1 (S1ᵀ Φʳ⁻¹ S1)⁻¹`, `S2 = Φʳ T2 (T2ᵀ Φʳ T2)⁻¹`, with
/// `[S1 S2]ᵀ [T1 T2] = I` and `Φʳ` block diagonal in it. Frozen.
#[pyclass(module = "chaindyn", frozen, name = "ChangeOfBasis")]
pub struct PyChangeOfBasis {
    inner: ct::ChangeOfBasis,
}

#[pymethods]
impl PyChangeOfBasis {
    #[new]
    #[pyo3(signature = (Phi_r, S_c, T2=None))]
    #[allow(non_snake_case)]
    fn new(py: Python<'_>, Phi_r: &Bound<'_, PyAny>, S_c: &Bound<'_, PyAny>, T2: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let phi = mat6(Phi_r, "Phi_r")?;
        let (sc, t2) = sc_t2(S_c, T2)?;
        Ok(Self { inner: change_of_basis(py, &phi, &sc, t2.as_ref())? })
    }
    /// Number of constraints d.
    #[getter]
    fn d(&self) -> usize {
        self.inner.d()
    }
    /// (6, 6 − d) `S1 = S_c`.
    #[getter(S1)]
    fn s1<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_matrix(py, &self.inner.s1())
    }
    /// (6, d) `S2 = Φʳ T2 (T2ᵀ Φʳ T2)⁻¹`.
    #[getter(S2)]
    fn s2<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_matrix(py, &self.inner.s2())
    }
    /// (6, 6 − d) `T1 = Φʳ⁻¹ S1 (S1ᵀ Φʳ⁻¹ S1)⁻¹`.
    #[getter(T1)]
    fn t1<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_matrix(py, &self.inner.t1())
    }
    /// (6, d) `T2`, the basis of `(S_c)^⊥`.
    #[getter(T2)]
    fn t2<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_matrix(py, &self.inner.t2())
    }
    /// (6 − d, 6 − d) `Φ₁₁ʳ = T1ᵀ Φʳ T1`.
    #[getter(Phi11)]
    fn phi11<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_matrix(py, &self.inner.phi11())
    }
    /// (d, d) `Φ₂₂ʳ = T2ᵀ Φʳ T2`.
    #[getter(Phi22)]
    fn phi22<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_matrix(py, &self.inner.phi22())
    }
    /// (6, 6) `X_m = [T1 T2]ᵀ`: a motion vector to its coordinates `[a1; a2]`.
    #[getter(Xm)]
    fn xm<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_matrix(py, &self.inner.xm())
    }
    /// (6, 6) `X_f = [S1 S2]ᵀ`: a force vector to its coordinates `[f1; f2]`.
    #[getter(Xf)]
    fn xf<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_matrix(py, &self.inner.xf())
    }
    /// `[a1; a2] = X_m a` (6,).
    fn motion_coords<'py>(&self, py: Python<'py>, a: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        checked_vector(py, "motion_coords", self.inner.motion_coords(&vec6(a, "a")?).as_slice())
    }
    /// `[f1; f2] = X_f f` (6,).
    fn force_coords<'py>(&self, py: Python<'py>, f: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        checked_vector(py, "force_coords", self.inner.force_coords(&vec6(f, "f")?).as_slice())
    }
    fn __repr__(&self) -> String {
        format!("ChangeOfBasis(d={})", self.inner.d())
    }
}

/// The default basis (6, 6 − k) of `(S_c)^⊥` by the fixed rule (see the stubs).
#[pyfunction]
#[allow(non_snake_case)]
pub fn reciprocal_complement<'py>(py: Python<'py>, S_c: &Bound<'py, PyAny>) -> PyResult<Mat2<'py>> {
    let sc = basis(S_c, "S_c")?;
    let t2 = guard(py, || ct::reciprocal_complement(&sc))?;
    checked_matrix(py, "t2", &t2.matrix())
}

/// The contact problem's solution at one instant: `f2c` (d,), `fc` (6,), `a_r` (6,), `a_e` (6,).
#[pyclass(module = "chaindyn", frozen)]
pub struct ContactSolution {
    #[pyo3(get)]
    f2c: Arr1,
    #[pyo3(get)]
    fc: Arr1,
    #[pyo3(get)]
    a_r: Arr1,
    #[pyo3(get)]
    a_e: Arr1,
}

#[pymethods]
impl ContactSolution {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("ContactSolution(f2c={:?})", self.f2c.bind(py).to_vec()?))
    }
}

#[allow(clippy::too_many_arguments, non_snake_case)]
fn solve(
    py: Python<'_>,
    Phi_r: &Bound<'_, PyAny>,
    b_r: &Bound<'_, PyAny>,
    f_r: &Bound<'_, PyAny>,
    Phi_e: &Bound<'_, PyAny>,
    b_e: &Bound<'_, PyAny>,
    S_c: &Bound<'_, PyAny>,
    sdot_alpha: &Bound<'_, PyAny>,
    T2: Option<&Bound<'_, PyAny>>,
) -> PyResult<ct::ContactSolution> {
    let phi_r = mat6(Phi_r, "Phi_r")?;
    let (b_r, f_r) = (vec6(b_r, "b_r")?, vec6(f_r, "f_r")?);
    let phi_e = mat6(Phi_e, "Phi_e")?;
    let b_e = vec6(b_e, "b_e")?;
    let (sc, t2) = sc_t2(S_c, T2)?;
    let sa = vec6(sdot_alpha, "sdot_alpha")?;
    let cb = change_of_basis(py, &phi_r, &sc, t2.as_ref())?;
    guard(py, || ct::contact_dynamics(&cb, &phi_r, &b_r, &f_r, &phi_e, &b_e, &sa))
}

/// Eq. (12) and eqs. (1)–(2): `f₂ᶜ`, `fᶜ = T2 f₂ᶜ` and both bodies' accelerations.
#[pyfunction]
#[pyo3(signature = (Phi_r, b_r, f_r, Phi_e, b_e, S_c, sdot_alpha, T2=None))]
#[allow(clippy::too_many_arguments, non_snake_case)]
pub fn contact_dynamics(
    py: Python<'_>,
    Phi_r: &Bound<'_, PyAny>,
    b_r: &Bound<'_, PyAny>,
    f_r: &Bound<'_, PyAny>,
    Phi_e: &Bound<'_, PyAny>,
    b_e: &Bound<'_, PyAny>,
    S_c: &Bound<'_, PyAny>,
    sdot_alpha: &Bound<'_, PyAny>,
    T2: Option<&Bound<'_, PyAny>>,
) -> PyResult<ContactSolution> {
    let s = solve(py, Phi_r, b_r, f_r, Phi_e, b_e, S_c, sdot_alpha, T2)?;
    Ok(ContactSolution {
        f2c: checked_vector(py, "f2c", head(&s.f2c, s.d))?.unbind(),
        fc: checked_vector(py, "fc", s.fc.as_slice())?.unbind(),
        a_r: checked_vector(py, "a_r", s.a_r.as_slice())?.unbind(),
        a_e: checked_vector(py, "a_e", s.a_e.as_slice())?.unbind(),
    })
}

/// `fᶜ = T2 f₂ᶜ` (6,) with `f₂ᶜ` by eq. (12).
#[pyfunction]
#[pyo3(signature = (Phi_r, b_r, f_r, Phi_e, b_e, S_c, sdot_alpha, T2=None))]
#[allow(clippy::too_many_arguments, non_snake_case)]
pub fn contact_force<'py>(
    py: Python<'py>,
    Phi_r: &Bound<'py, PyAny>,
    b_r: &Bound<'py, PyAny>,
    f_r: &Bound<'py, PyAny>,
    Phi_e: &Bound<'py, PyAny>,
    b_e: &Bound<'py, PyAny>,
    S_c: &Bound<'py, PyAny>,
    sdot_alpha: &Bound<'py, PyAny>,
    T2: Option<&Bound<'py, PyAny>>,
) -> PyResult<Vec1<'py>> {
    let s = solve(py, Phi_r, b_r, f_r, Phi_e, b_e, S_c, sdot_alpha, T2)?;
    checked_vector(py, "fc", s.fc.as_slice())
}

/// Eq. (13): `fʳ = Φʳ⁻¹ (S1 u_m − bʳ) + T2 u_f` (6,), `u_m` (6 − d,), `u_f` (d,).
#[pyfunction]
#[pyo3(signature = (Phi_r, b_r, S_c, u_m, u_f, T2=None))]
#[allow(non_snake_case)]
pub fn hybrid_force<'py>(
    py: Python<'py>,
    Phi_r: &Bound<'py, PyAny>,
    b_r: &Bound<'py, PyAny>,
    S_c: &Bound<'py, PyAny>,
    u_m: &Bound<'py, PyAny>,
    u_f: &Bound<'py, PyAny>,
    T2: Option<&Bound<'py, PyAny>>,
) -> PyResult<Vec1<'py>> {
    let phi_r = mat6(Phi_r, "Phi_r")?;
    let b_r = vec6(b_r, "b_r")?;
    let (sc, t2) = sc_t2(S_c, T2)?;
    let k = sc.cols();
    let (u_m, u_f) = (padded(u_m, "u_m", k)?, padded(u_f, "u_f", 6 - k)?);
    let cb = change_of_basis(py, &phi_r, &sc, t2.as_ref())?;
    let f = guard_ok(py, || ctl::hybrid_force(&cb, &b_r, &u_m, &u_f))?;
    checked_vector(py, "hybrid_force", f.as_slice())
}

// --- contact types ----------------------------------------------------------------------

/// A contact between the robot body's point P and a plane (or a custom freedom set) of the
/// environment's contact body; the contact frame C (`surface`, its pose in the contact body)
/// has its z-axis along the outward normal. Frozen; made by `point`, `face` or `custom`.
#[pyclass(module = "chaindyn", frozen, name = "Contact")]
#[derive(Clone)]
pub struct PyContact {
    inner: ct::Contact,
}

fn surface_arg(surface: Option<&Bound<'_, PyAny>>) -> PyResult<SE3> {
    match surface {
        Some(s) if !s.is_none() => pose_arg(s, "surface"),
        _ => Ok(SE3::identity()),
    }
}

#[pymethods]
impl PyContact {
    /// Frictionless point contact (d = 1).
    #[staticmethod]
    #[pyo3(signature = (surface=None))]
    fn point(py: Python<'_>, surface: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let s = surface_arg(surface)?;
        Ok(Self { inner: guard(py, || ct::Contact::new(ct::ContactKind::Point, s))? })
    }
    /// A flat face on a plane (d = 3); `half_extents` (2,): the robot face's half-sizes along
    /// its x, y axes (then the contact also separates by tipping over when the centre of
    /// pressure leaves the face).
    #[staticmethod]
    #[pyo3(signature = (surface=None, half_extents=None))]
    fn face(py: Python<'_>, surface: Option<&Bound<'_, PyAny>>, half_extents: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let s = surface_arg(surface)?;
        let half = half_extents.filter(|h| !h.is_none()).map(|h| vector(h, "half_extents", 2)).transpose()?;
        let c = guard(py, || ct::Contact::new(ct::ContactKind::Face, s))?;
        let inner = match half {
            Some(h) => guard(py, || c.with_face_extent([h[0], h[1]]))?,
            None => c,
        };
        Ok(Self { inner })
    }
    /// User-given freedoms `S_c` (6, k) in C's axes, optional `T2` (6, 6 − k), and the index
    /// of the `f₂ᶜ` coordinate that must stay ≥ 0 (`unilateral`, None: bilateral);
    /// `reference` (4, 4): the robot body's pose in C at which the position-level error
    /// `T2ᵀ [p − p_ref; log(R R_refᵀ)]` vanishes (a simulation takes the initial relative pose
    /// when it is None).
    #[staticmethod]
    #[pyo3(signature = (S_c, T2=None, unilateral=None, surface=None, reference=None))]
    #[allow(non_snake_case)]
    fn custom(
        py: Python<'_>,
        S_c: &Bound<'_, PyAny>,
        T2: Option<&Bound<'_, PyAny>>,
        unilateral: Option<usize>,
        surface: Option<&Bound<'_, PyAny>>,
        reference: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let (sc, t2) = sc_t2(S_c, T2)?;
        let s = surface_arg(surface)?;
        let reference = reference.filter(|r| !r.is_none()).map(|r| pose_arg(r, "reference")).transpose()?;
        let c = guard(py, || ct::Contact::new(ct::ContactKind::Custom { sc, t2, unilateral }, s))?;
        let inner = match reference {
            Some(r) => guard(py, || c.with_reference(r))?,
            None => c,
        };
        Ok(Self { inner })
    }
    /// The face's half-extents (2,), or None.
    #[getter]
    fn half_extents<'py>(&self, py: Python<'py>) -> Option<Vec1<'py>> {
        self.inner.face_extent().map(|h| out_vector(py, &h))
    }
    /// A custom contact's position reference (4, 4), or None.
    #[getter]
    fn reference<'py>(&self, py: Python<'py>) -> Option<Mat2<'py>> {
        self.inner.reference().map(|r| out_pose(py, r))
    }
    /// "point", "face" or "custom".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind().name()
    }
    #[getter]
    fn d(&self) -> usize {
        self.inner.d()
    }
    #[getter]
    fn unilateral_index(&self) -> Option<usize> {
        self.inner.unilateral_index()
    }
    /// Pose (4, 4) of C in the contact body.
    #[getter]
    fn surface<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_pose(py, self.inner.surface())
    }
    /// `(frame (4, 4), S_c (6, 6 − d), T2 (6, d))` in the world for the contact body at
    /// `body_pose`.
    fn geometry<'py>(&self, py: Python<'py>, body_pose: &Bound<'py, PyAny>) -> PyResult<(Mat2<'py>, Mat2<'py>, Mat2<'py>)> {
        let g = self.inner.geometry(&pose_arg(body_pose, "body_pose")?);
        Ok((checked_pose(py, "frame", &g.frame)?, checked_matrix(py, "sc", &g.sc.matrix())?, checked_matrix(py, "t2", &g.t2.matrix())?))
    }
    /// `Ṡᶜ α` (6,) from the robot body's and the contact body's twists at P (spatial).
    fn sdot_alpha<'py>(&self, py: Python<'py>, body_pose: &Bound<'py, PyAny>, v_r: &Bound<'py, PyAny>, v_e: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        let g = self.inner.geometry(&pose_arg(body_pose, "body_pose")?);
        let (v_r, v_e) = (vec6(v_r, "v_r")?, vec6(v_e, "v_e")?);
        checked_vector(py, "sdot_alpha", self.inner.sdot_alpha(&g, &v_r, &v_e).as_slice())
    }
    /// Position-level constraint error (d,) of the robot body at `tool_pose` (zero on the
    /// contact); None for a custom contact.
    fn position_error<'py>(&self, py: Python<'py>, body_pose: &Bound<'py, PyAny>, tool_pose: &Bound<'py, PyAny>) -> PyResult<Option<Vec1<'py>>> {
        let g = self.inner.geometry(&pose_arg(body_pose, "body_pose")?);
        let tool = pose_arg(tool_pose, "tool_pose")?;
        Ok(self.inner.position_error(&g, &tool).map(|c| out_vector(py, head(&c, self.inner.d()))))
    }
    fn __repr__(&self) -> String {
        format!("Contact(kind='{}', d={})", self.kind(), self.inner.d())
    }
}

// --- environments -----------------------------------------------------------------------

/// An environment body with its true dynamics `aᵉ = Φᵉ fᶜ + bᵉ` at P: `fixed`, `free_body`
/// or `passive` (a URDF mechanism with joint springs and dampers). State: fixed — none;
/// free body — q = [o; w, x, y, z] (7,), v = [ȯ; ω] (6,); passive — joint positions and rates.
#[pyclass(module = "chaindyn", name = "Environment")]
pub struct PyEnvironment {
    inner: ct::Environment,
    data: ct::EnvironmentData,
}

impl PyEnvironment {
    fn new(inner: ct::Environment) -> Self {
        let data = inner.new_data();
        Self { inner, data }
    }
    fn state(&self, q: &Bound<'_, PyAny>, v: Option<&Bound<'_, PyAny>>) -> PyResult<(Vec<f64>, Vec<f64>)> {
        let (nq, nv) = self.inner.state_len();
        let q = vector(q, "q", nq)?;
        self.inner.check_state("q", &q).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let v = match v {
            Some(v) => vector(v, "v", nv)?,
            None => vec![0.0; nv],
        };
        Ok((q, v))
    }
}

#[pymethods]
impl PyEnvironment {
    /// A fixed body at `pose` (4, 4).
    #[staticmethod]
    fn fixed(pose: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self::new(ct::Environment::Fixed { pose: pose_arg(pose, "pose")? }))
    }
    /// One free rigid body: `mass` > 0, `com` (3,) and `inertia` (3, 3) about the centre of
    /// mass in the body frame, `gravity` (3,) (default [0, 0, −9.81]).
    #[staticmethod]
    #[pyo3(signature = (mass, com, inertia, gravity=None))]
    fn free_body(py: Python<'_>, mass: f64, com: &Bound<'_, PyAny>, inertia: &Bound<'_, PyAny>, gravity: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let (com, inertia) = (vec3(com, "com")?, mat3(inertia, "inertia")?);
        let gravity = gravity.map(|g| vec3(g, "gravity")).transpose()?.unwrap_or(Vector3::new(0.0, 0.0, -9.81));
        let body = guard(py, || ct::RigidBody::new(mass, com, inertia))?;
        Ok(Self::new(ct::Environment::FreeBody { body, gravity }))
    }
    /// A passive mechanism: the arm `arm` (its tool frame is the contact body) with joint
    /// springs `stiffness` (n,) ≥ 0 about `rest` (n,) and dampers `damping` (n,) ≥ 0 (default:
    /// the URDF's `<dynamics damping>`); `τ = −K (q − rest) − B q̇`.
    #[staticmethod]
    #[pyo3(signature = (arm, stiffness, rest, damping=None))]
    fn passive(py: Python<'_>, arm: PyRef<'_, Arm>, stiffness: &Bound<'_, PyAny>, rest: &Bound<'_, PyAny>, damping: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let model = arm.model().clone();
        let n = model.dof();
        let stiffness = vector(stiffness, "stiffness", n)?;
        let rest = vector(rest, "rest", n)?;
        let damping = damping.map(|d| vector(d, "damping", n)).transpose()?;
        let mech = guard(py, || ct::PassiveMechanism::new(model, stiffness, rest, damping))?;
        Ok(Self::new(ct::Environment::Passive(mech)))
    }
    /// The free body's position state (7,) `[o; w, x, y, z]` for a pose (4, 4).
    #[staticmethod]
    fn free_body_state<'py>(py: Python<'py>, pose: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        checked_vector(py, "state", &ct::Environment::free_body_state(&pose_arg(pose, "pose")?))
    }
    /// "fixed", "free_body" or "passive".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.name()
    }
    /// Length of the position state q.
    #[getter]
    fn nq(&self) -> usize {
        self.inner.state_len().0
    }
    /// Length of the velocity state v.
    #[getter]
    fn nv(&self) -> usize {
        self.inner.state_len().1
    }
    /// World pose (4, 4) of the contact body at position state `q`.
    #[pyo3(signature = (q=None))]
    fn body_pose<'py>(&mut self, py: Python<'py>, q: Option<&Bound<'py, PyAny>>) -> PyResult<Mat2<'py>> {
        let q = match q {
            Some(q) => self.state(q, None)?.0,
            None => vec![0.0; self.inner.state_len().0],
        };
        let (e, d) = (&self.inner, &mut self.data);
        let x = guard_ok(py, || e.body_pose(d, &q))?;
        checked_pose(py, "body_pose", &x)
    }
    /// `(Phi_e (6, 6), b_e (6,), v_e (6,), body_pose (4, 4))` at state `(q, v)` and the point
    /// `p` (3,): `aᵉ = Φᵉ fᶜ + bᵉ` at P, `vᵉ` the contact body's twist at P.
    fn terms<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, v: &Bound<'py, PyAny>, p: &Bound<'py, PyAny>) -> PyResult<(Mat2<'py>, Vec1<'py>, Vec1<'py>, Mat2<'py>)> {
        let (q, v) = self.state(q, Some(v))?;
        let p = vec3(p, "p")?;
        let (e, d) = (&self.inner, &mut self.data);
        guard(py, || e.terms(d, &q, &v, &p))?;
        let d = &self.data;
        Ok((checked_matrix(py, "phi", &d.phi)?, checked_vector(py, "b", d.b.as_slice())?, checked_vector(py, "v", d.v.as_slice())?, checked_pose(py, "body_pose", &d.body_pose)?))
    }
    /// State rates `(q̇ (nq,), v̇ (nv,))` under the wrench `fc` (6,) that the robot exerts at
    /// the point `p` (3,).
    fn derivative<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, v: &Bound<'py, PyAny>, p: &Bound<'py, PyAny>, fc: &Bound<'py, PyAny>) -> PyResult<(Vec1<'py>, Vec1<'py>)> {
        let (q, v) = self.state(q, Some(v))?;
        let (p, fc) = (vec3(p, "p")?, vec6(fc, "fc")?);
        let (nq, nv) = self.inner.state_len();
        let (mut qdot, mut vdot) = (vec![0.0; nq], vec![0.0; nv]);
        let (e, d) = (&self.inner, &mut self.data);
        guard(py, || {
            e.terms(d, &q, &v, &p)?;
            e.derivative(d, &q, &v, &fc, &mut qdot, &mut vdot);
            Ok::<(), ContactError>(())
        })?;
        Ok((checked_vector(py, "qdot", &qdot)?, checked_vector(py, "vdot", &vdot)?))
    }
    fn __repr__(&self) -> String {
        let (nq, nv) = self.inner.state_len();
        format!("Environment(kind='{}', nq={nq}, nv={nv})", self.kind())
    }
}

// --- compliant wrist --------------------------------------------------------------------

/// An end effector on a 6-axis compliant wrist (the paper's Fig. 3(b)): a rigid body joined to
/// the arm's flange by a spring-damper. Frozen.
#[pyclass(module = "chaindyn", frozen, name = "CompliantWrist")]
pub struct PyCompliantWrist {
    inner: ct::CompliantWrist,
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
        Ok(Self { inner: guard(py, || ct::CompliantWrist::new(body, stiffness, damping, rest, gravity))? })
    }
    /// `(Phi_r (6, 6), b_r (6,))` of the end effector at `pose` (4, 4) with twist `[ṗ_E; ω]`.
    fn terms<'py>(&self, py: Python<'py>, pose: &Bound<'py, PyAny>, twist: &Bound<'py, PyAny>) -> PyResult<(Mat2<'py>, Vec1<'py>)> {
        let t = self.inner.terms(&pose_arg(pose, "pose")?, &vec6(twist, "twist")?);
        Ok((checked_matrix(py, "phi", &t.phi)?, checked_vector(py, "b", t.b.as_slice())?))
    }
    /// The spring-damper wrench (6,) on the end effector at E.
    fn wrench<'py>(&self, py: Python<'py>, flange: &Bound<'py, PyAny>, flange_twist: &Bound<'py, PyAny>, ee: &Bound<'py, PyAny>, ee_twist: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        let f = self.inner.wrench(&pose_arg(flange, "flange")?, &vec6(flange_twist, "flange_twist")?, &pose_arg(ee, "ee")?, &vec6(ee_twist, "ee_twist")?);
        checked_vector(py, "wrench", f.as_slice())
    }
    /// The flange pose (4, 4) at which the spring alone transmits `f_cmd` (6,) to the end
    /// effector at `ee` (4, 4).
    fn flange_target<'py>(&self, py: Python<'py>, f_cmd: &Bound<'py, PyAny>, ee: &Bound<'py, PyAny>) -> PyResult<Mat2<'py>> {
        let x = self.inner.flange_target(&vec6(f_cmd, "f_cmd")?, &pose_arg(ee, "ee")?);
        checked_pose(py, "flange_target", &x)
    }
}

// --- trajectories and the hybrid controller ---------------------------------------------

/// A circle at constant speed with a fixed orientation: `center` (3,), `radius` > 0,
/// `period` > 0, in the plane normal to `axis` (3,), starting at `center + radius u`
/// (`u` (3,) ⟂ `axis`), turning positively about `axis`; `rotation` (3, 3).
#[pyclass(module = "chaindyn", frozen, name = "Circle")]
#[derive(Clone)]
pub struct PyCircle {
    inner: ctl::Circle,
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
        Ok(Self { inner: guard(py, || ctl::Circle::new(center, axis, u, radius, period, rotation))? })
    }
    /// `(pose (4, 4), twist (6,), acc (6,))` at time `t`: twist `[ṗ; ω]`, classical `[p̈; ω̇]`.
    fn sample<'py>(&self, py: Python<'py>, t: f64) -> PyResult<(Mat2<'py>, Vec1<'py>, Vec1<'py>)> {
        let s = self.inner.sample(finite(t, "t")?);
        Ok((checked_pose(py, "pose", &s.pose)?, checked_vector(py, "twist", s.twist.as_slice())?, checked_vector(py, "acc", s.acc.as_slice())?))
    }
}

/// The trajectories a Python hybrid controller can follow: a dispatch to the core's.
#[derive(Clone, Debug)]
pub(crate) enum Traj {
    Circle(ctl::Circle),
    Pose(chaindyn::control::PoseReference),
}

impl Trajectory for Traj {
    fn sample(&self, t: f64) -> ctl::MotionTarget {
        match self {
            Traj::Circle(c) => c.sample(t),
            Traj::Pose(r) => {
                let s = r.sample(t);
                ctl::MotionTarget { pose: s.pose, twist: s.twist, acc: s.accel }
            }
        }
    }
}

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

/// The hybrid controller (eq. (13)): PD motion tracking within the contact's freedoms and the
/// force channel `u_f = f2_d + force_rate t + ki_force ∫ (f2_d − f₂ᶜ) dt` (eq. (15), with the
/// optional slow outer loop on `f₂ᶜ`). Uses only the robot's model and the contact geometry.
/// `frame="surface"`: the trajectory relative to the contact frame; `constraint_feedforward`:
/// the robot's constrained acceleration from eq. (15) and the measured f₂ᶜ fed forward.
#[pyclass(module = "chaindyn", name = "HybridController")]
#[derive(Clone)]
pub struct PyHybridController {
    pub(crate) inner: ctl::HybridController<Traj>,
    /// d, the length of the force reference.
    pub(crate) d: usize,
}

#[pymethods]
impl PyHybridController {
    #[new]
    #[pyo3(signature = (trajectory, force, kp, kd, kp_rot=None, kd_rot=None, ki_force=0.0, force_rate=None, frame="world", constraint_feedforward=false))]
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
        let gains = ctl::HybridGains {
            kp: non_negative(kp, "kp")?,
            kd: non_negative(kd, "kd")?,
            kp_rot: non_negative(kp_rot.unwrap_or(kp), "kp_rot")?,
            kd_rot: non_negative(kd_rot.unwrap_or(kd), "kd_rot")?,
            ki_force: non_negative(ki_force, "ki_force")?,
        };
        let inner = ctl::HybridController::new(traj, profile, gains).in_frame(frame).with_constraint_feedforward(constraint_feedforward).map_err(|e| match e {
            ContactError::FeedforwardNeedsSurfaceFrame => PyValueError::new_err("constraint_feedforward: needs frame=\"surface\" (the trajectory relative to the contact frame)"),
            e => PyValueError::new_err(e.to_string()),
        })?;
        Ok(Self { inner, d })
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
    /// The last measured f₂ᶜ (d,) given to `update_integral`, or None.
    #[getter]
    fn measured_f2c<'py>(&self, py: Python<'py>) -> Option<Vec1<'py>> {
        self.inner.measured_f2c.as_ref().map(|f| out_vector(py, head(f, self.d)))
    }
    /// The last measured transmission error `f_w − fʳ` (6,) (zero for a rigid arm).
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
    /// The outer loop's integral `∫ (f2_d − f₂ᶜ) dt` (d,).
    #[getter]
    fn integral<'py>(&self, py: Python<'py>) -> Vec1<'py> {
        out_vector(py, head(&self.inner.integral, self.d))
    }
    /// Gains as a dict (kp, kd, kp_rot, kd_rot, ki_force).
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = &self.inner.gains;
        let out = PyDict::new(py);
        for (k, v) in [("kp", g.kp), ("kd", g.kd), ("kp_rot", g.kp_rot), ("kd_rot", g.kd_rot), ("ki_force", g.ki_force)] {
            out.set_item(k, v)?;
        }
        Ok(out)
    }
    /// The desired f₂ᶜ at time t (d,).
    fn force_reference<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Vec1<'py>> {
        checked_vector(py, "force", head(&self.inner.force.at(finite(t, "t")?), self.d))
    }
    /// Eq. (13) at time `t` for the robot body's `Phi_r` (6, 6), `b_r` (6,), `pose` (4, 4) and
    /// twist `[ṗ; ω]` (6,) at P, and the contact's world `S_c` (6, 6 − d) and `T2` (6, d) (default:
    /// the fixed rule). For frame="surface": the contact frame's world pose `contact_frame`
    /// (4, 4, default identity) and the environment body's twist `v_e` (6,) at P (default 0).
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
        let d = PyDict::new(py);
        d.set_item("u_m", checked_vector(py, "u_m", head(&out.u_m, k))?)?;
        d.set_item("u_f", checked_vector(py, "u_f", head(&out.u_f, self.d))?)?;
        d.set_item("f_r", checked_vector(py, "f_r", out.f_r.as_slice())?)?;
        d.set_item("motion_error", checked_vector(py, "motion_error", head(&out.motion_error, k))?)?;
        Ok(d)
    }
    /// Outer loop: `∫ += dt (f2_d(t) − f2c)` for a measured `f2c` (d,).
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

// --- the simulation ---------------------------------------------------------------------

/// What a contact simulation recorded, one row per step (K rows; row 0 the initial state).
/// Frozen; world coordinates, spatial 6-vectors at P.
#[pyclass(module = "chaindyn", frozen)]
pub struct ContactRecord {
    #[pyo3(get)]
    d: usize,
    #[pyo3(get)]
    t: Arr1,
    #[pyo3(get)]
    q: Arr2,
    #[pyo3(get)]
    qd: Arr2,
    #[pyo3(get)]
    env_q: Arr2,
    #[pyo3(get)]
    env_v: Arr2,
    #[pyo3(get)]
    fc: Arr2,
    #[pyo3(get)]
    f2c: Arr2,
    #[pyo3(get)]
    motion_error: Arr2,
    #[pyo3(get)]
    force_error: Arr2,
    #[pyo3(get)]
    drift: Arr1,
    #[pyo3(get)]
    separated: Py<PyArray1<bool>>,
    #[pyo3(get)]
    ee_q: Arr2,
    #[pyo3(get)]
    ee_v: Arr2,
    #[pyo3(get)]
    f_r: Arr2,
    #[pyo3(get)]
    applied: Arr2,
    #[pyo3(get)]
    tipped: Py<PyArray1<bool>>,
}

const CONTACT_CHANNELS: [&str; 16] =
    ["t", "q", "qd", "env_q", "env_v", "ee_q", "ee_v", "fc", "f2c", "f_r", "applied", "motion_error", "force_error", "drift", "separated", "tipped"];

impl ContactRecord {
    fn from_core(py: Python<'_>, r: &csim::ContactRecord) -> PyResult<Self> {
        let k = r.len();
        let rows = |v: &[f64], w: usize| -> PyResult<Arr2> { Ok(PyArray1::from_slice(py, v).reshape([k, w])?.unbind()) };
        let six = |v: &[Vec6], from: usize, w: usize| -> PyResult<Arr2> {
            let flat: Vec<f64> = v.iter().flat_map(|x| x.as_slice()[from..from + w].to_vec()).collect();
            rows(&flat, w)
        };
        let d = r.d;
        Ok(ContactRecord {
            d,
            t: out_vector(py, &r.t).unbind(),
            q: rows(&r.q, r.n)?,
            qd: rows(&r.qd, r.n)?,
            env_q: rows(&r.env_q, r.nqe)?,
            env_v: rows(&r.env_v, r.nve)?,
            fc: six(&r.fc, 0, 6)?,
            f2c: six(&r.f2c, 0, d)?,
            motion_error: six(&r.motion_error, 0, 6 - d)?,
            force_error: six(&r.force_error, 0, d)?,
            drift: out_vector(py, &r.drift).unbind(),
            separated: PyArray1::from_slice(py, &r.separated).unbind(),
            ee_q: rows(&r.ee_q, if r.ee_q.is_empty() { 0 } else { 7 })?,
            ee_v: rows(&r.ee_v, if r.ee_v.is_empty() { 0 } else { 6 })?,
            f_r: six(&r.f_r, 0, 6)?,
            applied: six(&r.applied, 0, 6)?,
            tipped: PyArray1::from_slice(py, &r.tipped).unbind(),
        })
    }
}

#[pymethods]
impl ContactRecord {
    fn __len__(&self, py: Python<'_>) -> usize {
        self.t.bind(py).shape()[0]
    }
    /// Every channel by name.
    fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(slf.py());
        for name in CONTACT_CHANNELS {
            d.set_item(name, slf.getattr(name)?)?;
        }
        Ok(d)
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        format!("ContactRecord(steps={}, d={})", self.__len__(py), self.d)
    }
}

/// A rigid arm (its tool origin is the contact point P) in contact with an environment under a
/// hybrid controller, integrated with fixed-step RK4 and projected back onto the contact after
/// every step. The simulation owns a copy of the controller.
#[pyclass(module = "chaindyn")]
pub struct ContactSimulation {
    pub(crate) inner: csim::ContactSimulation<Traj>,
    d: usize,
}

impl ContactSimulation {
    pub(crate) fn record_object<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, ContactRecord>> {
        Bound::new(py, ContactRecord::from_core(py, self.inner.record())?)
    }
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
    projection_iterations: usize,
    integrator: &str,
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
            Some(ctl::Posture { q_rest: vector(&q_rest, "posture q_rest", n)?, kp: non_negative(kp, "posture kp")?, kd: non_negative(kd, "posture kd")? })
        }
    };
    let options = csim::ContactSimOptions { dt: positive(dt, "dt")?, on_separation, project, projection_tol: positive(projection_tol, "projection_tol")?, projection_iterations, posture, integrator };
    Ok((options, qe0, ve0))
}

#[pymethods]
impl ContactSimulation {
    #[new]
    #[pyo3(signature = (arm, environment, contact, controller, q0, qd0=None, env_q0=None, env_v0=None, dt=1e-3, on_separation="stop", project=true, posture=None, projection_tol=1e-12, projection_iterations=10, integrator="rk4"))]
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
        projection_iterations: usize,
        integrator: &str,
    ) -> PyResult<Self> {
        let model = arm.model().clone();
        let n = model.dof();
        let env = environment.inner.clone();
        let d = contact.inner.d();
        if controller.d != d {
            return Err(PyValueError::new_err(format!("controller: it regulates d = {} force coordinates, the contact has d = {d}", controller.d)));
        }
        let q0 = vector(q0, "q0", n)?;
        let qd0 = qd0.map(|v| vector(v, "qd0", n)).transpose()?.unwrap_or(vec![0.0; n]);
        let (options, qe0, ve0) = sim_setup(n, &env, env_q0, env_v0, dt, on_separation, project, posture, projection_tol, projection_iterations, integrator)?;
        let ctrl = controller.inner.clone();
        let contact = contact.inner.clone();
        let inner = guard(py, || csim::ContactSimulation::new(model, env, contact, ctrl, options, &q0, &qd0, &qe0, &ve0))?;
        Ok(Self { inner, d })
    }

    /// An arm (its tool frame is the flange F) carrying an end effector on the compliant
    /// `wrist`; the end effector (pose `ee_pose` (4, 4), twist `ee_twist` [ṗ_E; ω_E] (6,)) is
    /// the contacting body. The hybrid law commands the wrench on the end effector; the arm
    /// produces it with an operational-space controller of its flange tracking the wrist's
    /// flange target (critically damped, bandwidth `flange_bandwidth` rad/s, or
    /// `flange_gains` = (kp, kd, kp_rot, kd_rot)), measuring the wrist wrench. State
    /// [q; q̇; p_E; quaternion (w, x, y, z); v_E; q_e; v_e]. The arm starts at `q0`, `qd0`; use `flange_reference()` and `set_arm_state()` to start it at the flange
    /// target. Other arguments as for the rigid arm.
    #[staticmethod]
    #[pyo3(signature = (arm, wrist, environment, contact, controller, q0, ee_pose, qd0=None, ee_twist=None, env_q0=None, env_v0=None, flange_bandwidth=100.0, flange_gains=None, dt=1e-3, on_separation="stop", project=true, posture=None, projection_tol=1e-12, projection_iterations=10, integrator="rk4"))]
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
        projection_iterations: usize,
        integrator: &str,
    ) -> PyResult<Self> {
        let model = arm.model().clone();
        let n = model.dof();
        let env = environment.inner.clone();
        let d = contact.inner.d();
        if controller.d != d {
            return Err(PyValueError::new_err(format!("controller: it regulates d = {} force coordinates, the contact has d = {d}", controller.d)));
        }
        let q0 = vector(q0, "q0", n)?;
        let qd0 = qd0.map(|v| vector(v, "qd0", n)).transpose()?.unwrap_or(vec![0.0; n]);
        let ee = pose_arg(ee_pose, "ee_pose")?;
        let ee_v = ee_twist.filter(|v| !v.is_none()).map(|v| vec6(v, "ee_twist")).transpose()?.unwrap_or_else(Vec6::zeros);
        let gains = match flange_gains.filter(|g| !g.is_none()) {
            Some(g) => {
                let g = vector(g, "flange_gains", 4)?;
                ctl::FlangeGains { kp: non_negative(g[0], "flange_gains kp")?, kd: non_negative(g[1], "flange_gains kd")?, kp_rot: non_negative(g[2], "flange_gains kp_rot")?, kd_rot: non_negative(g[3], "flange_gains kd_rot")? }
            }
            None => ctl::FlangeGains::critical(positive(flange_bandwidth, "flange_bandwidth")?),
        };
        let (options, qe0, ve0) = sim_setup(n, &env, env_q0, env_v0, dt, on_separation, project, posture, projection_tol, projection_iterations, integrator)?;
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

    /// Replace the arm's q (n,) and q̇ (n,, default zero); records nothing.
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

    /// True for the compliant-wrist robot.
    #[getter]
    fn has_wrist(&self) -> bool {
        self.inner.wrist().is_some()
    }

    /// Run round(duration / dt) steps with the GIL released (the initial state is recorded
    /// first); returns the whole record. Raises SeparationError (with `.record`, `.time`,
    /// `.step`, `.force`) when the unilateral contact separates (on_separation="stop"), or
    /// SimulationError (with `.record`, `.time`, the cause chained) on another failure.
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
        let out = PyDict::new(py);
        out.set_item("f2c", checked_vector(py, "f2c", head(&info.solution.f2c, d))?)?;
        out.set_item("fc", checked_vector(py, "fc", info.solution.fc.as_slice())?)?;
        out.set_item("a_r", checked_vector(py, "a_r", info.solution.a_r.as_slice())?)?;
        out.set_item("a_e", checked_vector(py, "a_e", info.solution.a_e.as_slice())?)?;
        out.set_item("u_m", checked_vector(py, "u_m", head(&info.control.u_m, k))?)?;
        out.set_item("u_f", checked_vector(py, "u_f", head(&info.control.u_f, d))?)?;
        out.set_item("f_r", checked_vector(py, "f_r", info.control.f_r.as_slice())?)?;
        out.set_item("motion_error", checked_vector(py, "motion_error", head(&info.control.motion_error, k))?)?;
        out.set_item("force_error", checked_vector(py, "force_error", head(&info.force_error, d))?)?;
        out.set_item("applied", checked_vector(py, "applied", info.applied.as_slice())?)?;
        Ok(out)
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
    #[getter]
    fn dt(&self) -> f64 {
        self.inner_dt()
    }
    /// The state `[q; q̇; q_e; v_e]` (2n + nq_e + nv_e,).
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
    fn __repr__(&self) -> String {
        format!("ContactSimulation(time={:.4}, dt={:?}, d={}, recorded={})", self.inner.time(), self.inner_dt(), self.d, self.inner.record().len())
    }
}

impl ContactSimulation {
    pub(crate) fn inner_dt(&self) -> f64 {
        self.inner.options().dt
    }
}

/// Register the contact classes and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyChangeOfBasis>()?;
    m.add_class::<ContactSolution>()?;
    m.add_class::<PyContact>()?;
    m.add_class::<PyEnvironment>()?;
    m.add_class::<PyCompliantWrist>()?;
    m.add_class::<PyCircle>()?;
    m.add_class::<PyHybridController>()?;
    m.add_class::<ContactSimulation>()?;
    m.add_class::<ContactRecord>()?;
    m.add_function(wrap_pyfunction!(reciprocal_complement, m)?)?;
    m.add_function(wrap_pyfunction!(contact_dynamics, m)?)?;
    m.add_function(wrap_pyfunction!(contact_force, m)?)?;
    m.add_function(wrap_pyfunction!(hybrid_force, m)?)?;
    Ok(())
}
