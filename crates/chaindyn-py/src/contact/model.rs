//! The contact model's building blocks (the core's `contact` module, docs/theory.md §6):
//! `ChangeOfBasis`, `reciprocal_complement`, `contact_dynamics`, `contact_force`,
//! `hybrid_force`, the contact types (`Contact`) and the environments (`Environment`).

use super::args::{basis, change_of_basis, head, mat3, mat6, padded, sc_t2};
use crate::arm::Arm;
use crate::convert::{checked_matrix, checked_pose, checked_vector};
use crate::convert::{out_matrix, out_pose, out_vector, pose as pose_arg, vec3, vec6, vector, Arr1, Mat2, Vec1};
use crate::errors::{guard, guard_ok};
use crate::pickle;
use pyo3::types::{PyBytes, PyType};
use chaindyn::contact as ct;
use chaindyn::control as ctl;
use chaindyn::{ContactError, Vec6, SE3};
use nalgebra::Vector3;
use numpy::{PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

// --- change of basis and the building blocks --------------------------------------------

/// Featherstone's special basis for (Φʳ, S_c) (§5): S1 = S_c, T2 a basis of (S_c)^⊥
/// (given, or by the fixed rule), T1 = Φʳ⁻¹ S1 (S1ᵀ Φʳ⁻¹ S1)⁻¹, S2 = Φʳ T2 (T2ᵀ Φʳ T2)⁻¹;
/// then [S1 S2]ᵀ [T1 T2] = I and [T1 T2]ᵀ Φʳ [T1 T2] = diag(Phi11, Phi22). Motion coordinates
/// [a1; a2] = Xm a, force coordinates [f1; f2] = Xf f.
///
/// Phi_r (6, 6) symmetric positive definite; S_c (6, 6 − d) with independent columns;
/// T2 (6, d) with T2ᵀ S_c = 0 (relative 1e-9), or None for the fixed rule.
///
/// DynamicsError if Φʳ is not positive definite (the robot body has fewer than 6 DMF at P,
/// or is at a singularity: the method does not apply); ModelError (a ValueError) if Φʳ is
/// not symmetric, S_c's or T2's columns are dependent, or T2 is not reciprocal to S_c;
/// ValueError for a wrong shape or a non-finite entry.
///
/// Pickles as the core's state of the basis as computed: the copy gives the same numbers
/// bit for bit.
#[pyclass(module = "chaindyn", frozen, name = "ChangeOfBasis")]
pub(crate) struct PyChangeOfBasis {
    pub(super) inner: ct::ChangeOfBasis,
}

/// The `#[pymethods]` block of `ChangeOfBasis`: a read-only property `Name` for each
/// `Name => method;` (the core matrix `inner.method()` as a fresh array), then the other
/// methods as written. (pyo3 takes one `#[pymethods]` block per class, and does not look
/// into macros inside it, so the block is written by the macro as a whole.)
macro_rules! change_of_basis_methods {
    ($($(#[doc = $doc:literal])* $name:ident => $method:ident;)* { $($rest:tt)* }) => {
        #[pymethods]
        impl PyChangeOfBasis {
            $(
                $(#[doc = $doc])*
                #[getter($name)]
                fn $method<'py>(&self, py: Python<'py>) -> Mat2<'py> {
                    out_matrix(py, &self.inner.$method())
                }
            )*
            $($rest)*
        }
    };
}

change_of_basis_methods! {
    /// (6, 6 − d) = S_c.
    S1 => s1;
    /// (6, d) ``S2 = Φʳ T2 (T2ᵀ Φʳ T2)⁻¹``.
    S2 => s2;
    /// (6, 6 − d) ``T1 = Φʳ⁻¹ S1 (S1ᵀ Φʳ⁻¹ S1)⁻¹``.
    T1 => t1;
    /// (6, d) ``T2``, the basis of ``(S_c)^⊥``.
    T2 => t2;
    /// (6 − d, 6 − d) = T1ᵀ Φʳ T1 = (S1ᵀ Φʳ⁻¹ S1)⁻¹.
    Phi11 => phi11;
    /// (d, d) = T2ᵀ Φʳ T2.
    Phi22 => phi22;
    /// (6, 6) ``X_m = [T1 T2]ᵀ``: a motion vector to its coordinates ``[a1; a2]``.
    Xm => xm;
    /// (6, 6) ``X_f = [S1 S2]ᵀ``: a force vector to its coordinates ``[f1; f2]``.
    Xf => xf;
{
    #[new]
    #[pyo3(signature = (Phi_r, S_c, T2=None))]
    #[allow(non_snake_case)]
    fn new(py: Python<'_>, Phi_r: &Bound<'_, PyAny>, S_c: &Bound<'_, PyAny>, T2: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let phi = mat6(Phi_r, "Phi_r")?;
        let (sc, t2) = sc_t2(S_c, T2)?;
        let inner = change_of_basis(py, &phi, &sc, t2.as_ref())?;
        Ok(Self { inner })
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.get().inner)
    }
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { inner: pickle::restore::<ct::ChangeOfBasis>("ChangeOfBasis", state)? })
    }
    /// Number of constraints d (the columns of T2; S_c has 6 − d).
    #[getter]
    fn d(&self) -> usize {
        self.inner.d()
    }
    /// (6,) [a1; a2] = Xm a.
    fn motion_coords<'py>(&self, py: Python<'py>, a: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        checked_vector(py, "motion_coords", self.inner.motion_coords(&vec6(a, "a")?).as_slice())
    }
    /// (6,) [f1; f2] = Xf f.
    fn force_coords<'py>(&self, py: Python<'py>, f: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        checked_vector(py, "force_coords", self.inner.force_coords(&vec6(f, "f")?).as_slice())
    }
    fn __repr__(&self) -> String {
        format!("ChangeOfBasis(d={})", self.inner.d())
    }
}
}

/// (6, 6 − k): the basis of (S_c)^⊥ by the fixed rule above, for S_c (6, k).
/// ModelError if S_c's columns are dependent.
#[pyfunction]
#[allow(non_snake_case)]
pub(super) fn reciprocal_complement<'py>(py: Python<'py>, S_c: &Bound<'py, PyAny>) -> PyResult<Mat2<'py>> {
    let sc = basis(S_c, "S_c")?;
    let t2 = guard(py, || ct::reciprocal_complement(&sc))?;
    checked_matrix(py, "t2", &t2.matrix())
}

/// The contact problem's solution at one instant: ``f2c`` (d,), ``fc`` (6,), ``a_r`` (6,),
/// ``a_e`` (6,).
///
/// Pickles (its four arrays, exact).
#[pyclass(module = "chaindyn", frozen)]
pub(crate) struct ContactSolution {
    /// (d,) f₂ᶜ, the contact force in the coordinates of T2.
    #[pyo3(get)]
    f2c: Arr1,
    /// (6,) fᶜ = T2 f₂ᶜ, the wrench the robot body exerts on the environment body at P.
    #[pyo3(get)]
    fc: Arr1,
    /// (6,) aʳ = Φʳ (fʳ − fᶜ) + bʳ.
    #[pyo3(get)]
    a_r: Arr1,
    /// (6,) aᵉ = Φᵉ fᶜ + bᵉ.
    #[pyo3(get)]
    a_e: Arr1,
}

#[pymethods]
impl ContactSolution {
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let (py, s) = (slf.py(), slf.get());
        let six = |a: &Arr1| -> PyResult<Vec6> {
            let v = a.bind(py).to_vec()?;
            let mut out = Vec6::zeros();
            out.as_mut_slice()[..v.len()].copy_from_slice(&v);
            Ok(out)
        };
        let core = ct::ContactSolution { d: s.f2c.bind(py).len(), f2c: six(&s.f2c)?, fc: six(&s.fc)?, a_r: six(&s.a_r)?, a_e: six(&s.a_e)? };
        pickle::reduce_saved(slf, &core)
    }
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let s = pickle::restore::<ct::ContactSolution>("ContactSolution", state)?;
        Self::from_core(py, &s)
    }
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!("ContactSolution(f2c={:?})", self.f2c.bind(py).to_vec()?))
    }
}

/// A `#[pyfunction]` of the contact problem `(Phi_r, b_r, f_r, Phi_e, b_e, S_c, sdot_alpha,
/// T2=None)` (every argument checked, then eq. (12) solved): `|py, s| result` maps the core's
/// solution `s` to the function's result. The functions differ only in what they return.
macro_rules! contact_problem_function {
    ($(#[doc = $doc:literal])* $name:ident<$py:lifetime> -> $ret:ty, |$gil:ident, $s:ident| $result:expr) => {
        $(#[doc = $doc])*
        #[pyfunction]
        #[pyo3(signature = (Phi_r, b_r, f_r, Phi_e, b_e, S_c, sdot_alpha, T2=None))]
        #[allow(clippy::too_many_arguments, non_snake_case)]
        pub(super) fn $name<$py>(
            $gil: Python<$py>,
            Phi_r: &Bound<$py, PyAny>,
            b_r: &Bound<$py, PyAny>,
            f_r: &Bound<$py, PyAny>,
            Phi_e: &Bound<$py, PyAny>,
            b_e: &Bound<$py, PyAny>,
            S_c: &Bound<$py, PyAny>,
            sdot_alpha: &Bound<$py, PyAny>,
            T2: Option<&Bound<$py, PyAny>>,
        ) -> PyResult<$ret> {
            let phi_r = mat6(Phi_r, "Phi_r")?;
            let (b_r, f_r) = (vec6(b_r, "b_r")?, vec6(f_r, "f_r")?);
            let phi_e = mat6(Phi_e, "Phi_e")?;
            let b_e = vec6(b_e, "b_e")?;
            let (sc, t2) = sc_t2(S_c, T2)?;
            let sa = vec6(sdot_alpha, "sdot_alpha")?;
            let cb = change_of_basis($gil, &phi_r, &sc, t2.as_ref())?;
            let $s = guard($gil, || ct::contact_dynamics(&cb, &phi_r, &b_r, &f_r, &phi_e, &b_e, &sa))?;
            $result
        }
    };
}

impl ContactSolution {
    /// The solution's arrays (a number that is not finite is refused, naming the array).
    fn from_core(py: Python<'_>, s: &ct::ContactSolution) -> PyResult<Self> {
        Ok(ContactSolution {
            f2c: checked_vector(py, "f2c", head(&s.f2c, s.d))?.unbind(),
            fc: checked_vector(py, "fc", s.fc.as_slice())?.unbind(),
            a_r: checked_vector(py, "a_r", s.a_r.as_slice())?.unbind(),
            a_e: checked_vector(py, "a_e", s.a_e.as_slice())?.unbind(),
        })
    }
}

contact_problem_function! {
    /// Eq. (12): f₂ᶜ = (Φ₂₂ʳ + Φ₂₂ᵉ)⁻¹ (Φ₂₂ʳ f₂ʳ + b₂ʳ − b₂ᵉ − b₂ᶜ), b₂ᶜ = T2ᵀ (Ṡᶜα), fᶜ = T2 f₂ᶜ,
    /// and both accelerations. Phi_r (6, 6) SPD, b_r (6,), f_r (6,), Phi_e (6, 6) SPSD (zero for a
    /// fixed environment), b_e (6,), S_c (6, 6 − d), sdot_alpha (6,) = Ṡᶜα (see
    /// Contact.sdot_alpha), T2 (6, d) or None (fixed rule). Errors as ChangeOfBasis.
    contact_dynamics<'py> -> ContactSolution,
    |py, s| ContactSolution::from_core(py, &s)
}

contact_problem_function! {
    /// (6,) fᶜ = T2 f₂ᶜ by eq. (12) (see contact_dynamics); independent of the choice of T2.
    contact_force<'py> -> Vec1<'py>,
    |py, s| checked_vector(py, "fc", s.fc.as_slice())
}

/// (6,) eq. (13): fʳ = Φʳ⁻¹ (S1 u_m − bʳ) + T2 u_f, with u_m (6 − d,) and u_f (d,) (u_f in
/// the coordinates of T2: given, or by the fixed rule). In closed loop, for any environment:
/// a₁ʳ = u_m (14) and f₂ᶜ + Φ₂₂ʳ⁻¹ a₂ʳ = u_f (15).
#[pyfunction]
#[pyo3(signature = (Phi_r, b_r, S_c, u_m, u_f, T2=None))]
#[allow(non_snake_case)]
pub(super) fn hybrid_force<'py>(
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

/// A contact between the robot body's point P and the environment's contact body. The
/// contact frame C (``surface``: its pose in the contact body) has its origin on the surface
/// and its z-axis n along the outward normal (towards the robot); t1, t2 are its x, y axes.
///
/// ============  ===  ==================================  ========================
/// kind          d    S_c (freedoms)                      T2 (constraint wrenches)
/// ============  ===  ==================================  ========================
/// point         1    [t1;0] [t2;0] [0;t1] [0;t2] [0;n]   [−n;0]
/// face          3    [t1;0] [t2;0] [0;n]                 [−n;0] [0;t1] [0;t2]
/// custom        d    the user's, orthonormalised, C axes the user's or the fixed rule
/// ============  ===  ==================================  ========================
///
/// For point and face, f₂ᶜ[0] is the normal pressing force (≥ 0 while the unilateral contact
/// holds); for the face f₂ᶜ[1:3] are the moments about t1, t2 the robot exerts.
///
/// Pickles as the core's state (its kind with a custom S_c as given, not orthonormalised, the
/// surface, the face's extent, the reference): the copy is made again by the same
/// constructors, the same numbers bit for bit.
#[pyclass(module = "chaindyn", frozen, name = "Contact")]
#[derive(Clone)]
pub(crate) struct PyContact {
    pub(super) inner: ct::Contact,
}

fn surface_arg(surface: Option<&Bound<'_, PyAny>>) -> PyResult<SE3> {
    match surface {
        Some(s) if !s.is_none() => pose_arg(s, "surface"),
        _ => Ok(SE3::identity()),
    }
}

#[pymethods]
impl PyContact {
    /// A point contact (d = 1, unilateral: the normal force f₂ᶜ[0] must stay ≥ 0);
    /// surface: (4, 4) pose of C in the contact body, default identity.
    #[staticmethod]
    #[pyo3(signature = (surface=None))]
    fn point(py: Python<'_>, surface: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let s = surface_arg(surface)?;
        let inner = guard(py, || ct::Contact::new(ct::ContactKind::Point, s))?;
        Ok(Self { inner })
    }
    /// half_extents (2,): the robot face's half-sizes along its x, y axes (centred on P);
    /// the contact then also fails when the centre of pressure r = (m₂ t1 − m₁ t2) / N leaves
    /// the face (tipping over).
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
    /// S_c (6, k) in C's axes (orthonormalised, column order kept), T2 (6, 6 − k) or None;
    /// unilateral: index of the f₂ᶜ coordinate that must stay ≥ 0 (None: bilateral);
    /// reference (4, 4): the robot body's pose in C where the position-level error
    /// T2ᵀ [p − p_ref; log(R R_refᵀ)] vanishes (a simulation projects positions onto it; None:
    /// the simulation takes the initial relative pose).
    #[staticmethod]
    #[pyo3(signature = (S_c, T2=None, unilateral=None, surface=None, reference=None))]
    #[allow(non_snake_case)]
    fn custom(
        py: Python<'_>,
        S_c: &Bound<'_, PyAny>,
        T2: Option<&Bound<'_, PyAny>>,
        unilateral: Option<crate::convert::Count>,
        surface: Option<&Bound<'_, PyAny>>,
        reference: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        // An index of f₂ᶜ, which has at most 6 coordinates (the core checks it against d).
        let unilateral = unilateral.map(|u| u.within("unilateral", 0, 5)).transpose()?;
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
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.get().inner)
    }
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { inner: pickle::restore::<ct::Contact>("Contact", state)? })
    }
    /// The face's half-extents (2,) (m), or None.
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
    /// d, the number of constraints (force coordinates f₂ᶜ).
    #[getter]
    fn d(&self) -> usize {
        self.inner.d()
    }
    /// Index of the f₂ᶜ coordinate that must stay ≥ 0, or None (bilateral).
    #[getter]
    fn unilateral_index(&self) -> Option<usize> {
        self.inner.unilateral_index()
    }
    /// (4, 4) pose of C in the contact body.
    #[getter]
    fn surface<'py>(&self, py: Python<'py>) -> Mat2<'py> {
        out_pose(py, self.inner.surface())
    }
    /// (frame (4, 4), S_c (6, 6 − d), T2 (6, d)) in world axes for the contact body at
    /// body_pose.
    fn geometry<'py>(&self, py: Python<'py>, body_pose: &Bound<'py, PyAny>) -> PyResult<(Mat2<'py>, Mat2<'py>, Mat2<'py>)> {
        let g = self.inner.geometry(&pose_arg(body_pose, "body_pose")?);
        Ok((checked_pose(py, "frame", &g.frame)?, checked_matrix(py, "sc", &g.sc.matrix())?, checked_matrix(py, "t2", &g.t2.matrix())?))
    }
    /// (6,) Ṡᶜα = vᵉ ×ₘ (Sᶜα) + [u × (Sᶜα)_ang; 0], α = Sᶜᵀ(vʳ − vᵉ), u = (vʳ − vᵉ)_lin,
    /// from the twists v_r, v_e (6,) of the two bodies at P (spatial).
    fn sdot_alpha<'py>(&self, py: Python<'py>, body_pose: &Bound<'py, PyAny>, v_r: &Bound<'py, PyAny>, v_e: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        let g = self.inner.geometry(&pose_arg(body_pose, "body_pose")?);
        let (v_r, v_e) = (vec6(v_r, "v_r")?, vec6(v_e, "v_e")?);
        checked_vector(py, "sdot_alpha", self.inner.sdot_alpha(&g, &v_r, &v_e).as_slice())
    }
    /// Position-level constraint error (d,) of the robot body at ``tool_pose`` (zero on the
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

/// An environment body with its true dynamics aᵉ = Φᵉ fᶜ + bᵉ at P (the simulator's
/// knowledge; the controller never sees it). State: fixed — none; free body — q = [o; w, x, y,
/// z] (7,), v = [ȯ; ω] (6,) (world); passive — the mechanism's joint positions and rates.
///
/// Pickles as the core's state (a passive mechanism with its model, as ``Arm`` pickles, so no
/// file is needed): the copy is made again by the same constructors, bit for bit.
#[pyclass(module = "chaindyn", name = "Environment")]
pub(crate) struct PyEnvironment {
    pub(super) inner: ct::Environment,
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
    /// A fixed body at pose (4, 4): Φᵉ = 0, bᵉ = 0.
    #[staticmethod]
    fn fixed(pose: &Bound<'_, PyAny>) -> PyResult<Self> {
        let inner = ct::Environment::Fixed { pose: pose_arg(pose, "pose")? };
        Ok(Self::new(inner))
    }
    /// One free rigid body: mass > 0, com (3,) and inertia (3, 3) SPD about the centre of
    /// mass (body frame), gravity (3,) (default [0, 0, −9.81]). ModelError for a bad body.
    #[staticmethod]
    #[pyo3(signature = (mass, com, inertia, gravity=None))]
    fn free_body(py: Python<'_>, mass: f64, com: &Bound<'_, PyAny>, inertia: &Bound<'_, PyAny>, gravity: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let (com, inertia) = (vec3(com, "com")?, mat3(inertia, "inertia")?);
        let g = gravity.map(|g| vec3(g, "gravity")).transpose()?.unwrap_or(Vector3::new(0.0, 0.0, -9.81));
        let body = guard(py, || ct::RigidBody::new(mass, com, inertia))?;
        Ok(Self::new(ct::Environment::FreeBody { body, gravity: g }))
    }
    /// A passive URDF mechanism (its tool frame is the contact body) with joint springs
    /// τ = −K (q − rest) − B q̇: stiffness (n,) ≥ 0, rest (n,), damping (n,) ≥ 0 (default the
    /// URDF's <dynamics damping>). Φᵉ = X Jₑ Dₑ⁻¹ Jₑᵀ Xᵀ at P.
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
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.try_borrow()?.inner)
    }
    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self::new(pickle::restore::<ct::Environment>("Environment", state)?))
    }
    /// The free body's position state (7,) ``[o; w, x, y, z]`` for a pose (4, 4).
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
    /// (4, 4) world pose of the contact body at position state q.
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
    /// ``(Phi_e (6, 6), b_e (6,), v_e (6,), body_pose (4, 4))`` at state ``(q, v)`` and the point
    /// ``p`` (3,): ``aᵉ = Φᵉ fᶜ + bᵉ`` at P, ``vᵉ`` the contact body's twist at P.
    fn terms<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, v: &Bound<'py, PyAny>, p: &Bound<'py, PyAny>) -> PyResult<(Mat2<'py>, Vec1<'py>, Vec1<'py>, Mat2<'py>)> {
        let (q, v) = self.state(q, Some(v))?;
        let p = vec3(p, "p")?;
        let (e, d) = (&self.inner, &mut self.data);
        guard(py, || e.terms(d, &q, &v, &p))?;
        let d = &self.data;
        Ok((checked_matrix(py, "phi", &d.phi)?, checked_vector(py, "b", d.b.as_slice())?, checked_vector(py, "v", d.v.as_slice())?, checked_pose(py, "body_pose", &d.body_pose)?))
    }
    /// State rates ``(q̇ (nq,), v̇ (nv,))`` under the wrench ``fc`` (6,) that the robot exerts at
    /// the point ``p`` (3,).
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

