//! `chaindyn.RigidObject` and `chaindyn.DualArm`: two arms rigidly holding one object (the
//! core `closed_chain` module, docs/theory.md §2–§4 and §7), and the frozen result classes of its
//! methods (`DualArmTerms`, `DualArmDynamics`, `DualArmReduction`).

use crate::arm::Arm;
use crate::convert::{checked_matrix, checked_pose, checked_rows, checked_vector, Arr1, Arr2, Vec1};
use crate::convert::{batch_args, indices, matrix, named, out_matrix, out_pose, try_zeros, vec6, vector};
use crate::errors::{batch, guard, guard_ok};
use crate::pickle;
use chaindyn::closed_chain::reduction::ReductionKind;
use chaindyn::closed_chain::{self as cc, BChoice, Reduction};
use chaindyn::state::{ChainDynamics, ChainReduction, ChainTerms, Dense};
use chaindyn::{DualArmData, DualArmModel};
use nalgebra::{DVector, Matrix3, Matrix4};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyList, PyType};
use std::sync::Arc;

type ArrD = Py<PyArrayDyn<f64>>;

/// `Name(field=..., ...)`: 1-D arrays by value (4 significant digits), larger arrays by shape,
/// lists of arrays element-wise.
fn repr_fields(py: Python<'_>, class: &str, fields: &[(&str, Bound<'_, PyAny>)]) -> PyResult<String> {
    let np = py.import("numpy")?;
    let show = |a: &Bound<'_, PyAny>| -> PyResult<String> {
        if let Ok(arr) = a.cast::<PyArray1<f64>>() {
            let kwargs = pyo3::types::PyDict::new(py);
            kwargs.set_item("precision", 4)?;
            kwargs.set_item("separator", ", ")?;
            kwargs.set_item("max_line_width", 1_000_000)?;
            return np.call_method("array2string", (arr,), Some(&kwargs))?.extract();
        }
        if let Ok(arr) = a.cast::<PyArray2<f64>>() {
            let s = arr.shape();
            return Ok(format!("<array {}x{}>", s[0], s[1]));
        }
        Ok(a.repr()?.to_string())
    };
    let mut parts = Vec::with_capacity(fields.len());
    for (name, value) in fields {
        let text = if let Ok(list) = value.cast::<PyList>() {
            let items: PyResult<Vec<String>> = list.iter().map(|x| show(&x)).collect();
            format!("[{}]", items?.join(", "))
        } else {
            show(value)?
        };
        parts.push(format!("{name}={text}"));
    }
    Ok(format!("{class}({})", parts.join(", ")))
}

// --- grasp contacts ---------------------------------------------------------------------

/// How a tool holds the object (docs/theory.md §9): the wrenches its grasp can transmit, as
/// linear rows on the contact-frame wrench w = [f; τ] (6,), the one the tool exerts on the
/// object at the contact origin in the contact frame (the grasp's tool frame, z into the
/// object). Frozen; made by the static constructors, each figure > 0 and finite (else
/// ValueError naming it).
#[pyclass(module = "chaindyn", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct GraspContact {
    pub(crate) inner: cc::GraspContact,
}

/// A figure as the core's rule takes it (finite and > 0), else ValueError naming it.
fn contact_figure(x: f64, name: &str) -> PyResult<f64> {
    cc::grasp_contact::check_figure(x).map_err(|_| PyValueError::new_err(format!("{name}: expected a finite value > 0, got {x}")))
}

#[pymethods]
impl GraspContact {
    /// A weld: any wrench (the default of every grasp); no rows, margin +inf.
    #[staticmethod]
    fn rigid() -> Self {
        GraspContact { inner: cc::GraspContact::Rigid }
    }

    /// A rectangular patch of side lengths ``size`` = (a, b) (m, along the contact frame's x
    /// and y; each at least 2e-6 and at most 1e12) with Coulomb friction ``friction`` (in
    /// [1e-3, 10]): sixteen rows (slip, tilt, yaw). ValueError names a figure beyond its
    /// bound.
    #[staticmethod]
    fn patch(size: &Bound<'_, PyAny>, friction: f64) -> PyResult<Self> {
        let v = vector(size, "size", 2)?;
        let size = [contact_figure(v[0], "size[0]")?, contact_figure(v[1], "size[1]")?];
        let friction = contact_figure(friction, "friction")?;
        Ok(GraspContact { inner: cc::GraspContact::patch(size, friction).map_err(|e| PyValueError::new_err(e.to_string()))? })
    }

    /// A point contact with friction ``friction`` (in [1e-3, 10]), transmitting no moment.
    #[staticmethod]
    fn point(friction: f64) -> PyResult<Self> {
        let friction = contact_figure(friction, "friction")?;
        Ok(GraspContact { inner: cc::GraspContact::point(friction).map_err(|e| PyValueError::new_err(e.to_string()))? })
    }

    /// A suction cup: friction μ on the preload (in [1e-3, 10]), pull-off force (N), bending
    /// moment and torsion limits (N·m, each at least 1e-5), each > 0 and at most 1e12.
    #[staticmethod]
    fn suction(friction: f64, pull_off: f64, moment: f64, torsion: f64) -> PyResult<Self> {
        let (friction, pull_off) = (contact_figure(friction, "friction")?, contact_figure(pull_off, "pull_off")?);
        let (moment, torsion) = (contact_figure(moment, "moment")?, contact_figure(torsion, "torsion")?);
        Ok(GraspContact { inner: cc::GraspContact::suction(friction, pull_off, moment, torsion).map_err(|e| PyValueError::new_err(e.to_string()))? })
    }

    /// "rigid", "patch", "point" or "suction".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.name()
    }

    /// The model's figures by name: {} for a rigid grasp, {"size": (a, b), "friction": μ} for a
    /// patch, {"friction": μ} for a point, {"friction", "pull_off", "moment", "torsion"} for a
    /// cup.
    #[getter]
    fn figures<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        match self.inner {
            cc::GraspContact::Rigid => {}
            cc::GraspContact::Patch { size, friction } => {
                d.set_item("size", (size[0], size[1]))?;
                d.set_item("friction", friction)?;
            }
            cc::GraspContact::Point { friction } => d.set_item("friction", friction)?,
            cc::GraspContact::Suction { friction, pull_off, moment, torsion } => {
                d.set_item("friction", friction)?;
                d.set_item("pull_off", pull_off)?;
                d.set_item("moment", moment)?;
                d.set_item("torsion", torsion)?;
            }
        }
        Ok(d)
    }

    /// The rows as (A (m, 6), b (m,)): w is admissible when A w ≤ b (m = 0 for a rigid
    /// grasp, 16 for a patch, 10 for a point, 11 for a cup).
    fn rows<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>)> {
        let r = self.inner.rows();
        let a: Vec<f64> = r.a[..r.len].iter().flat_map(|row| row.iter().copied()).collect();
        Ok((PyArray1::from_vec(py, a).reshape([r.len, 6])?, PyArray1::from_slice(py, &r.b[..r.len])))
    }

    /// (margin, binding) of the contact-frame wrench ``w`` (6,): the smallest normalised slack of
    /// the rows, in [-1, 1] (1 a pure push, 0 on the edge, below 0 outside; +inf for a rigid
    /// grasp), and what binds there ("slip", "tilt", "yaw", "separation"; "none" for a rigid
    /// grasp). A wrench that does not press has margin -1, binding "separation".
    fn margin(&self, w: &Bound<'_, PyAny>) -> PyResult<(f64, &'static str)> {
        let w = vec6(w, "w")?;
        let m = self.inner.margin(&w);
        Ok((m.margin, m.binding.name()))
    }

    /// Pickles as a call of its static constructor with its figures.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, pyo3::types::PyTuple>)> {
        let py = slf.py();
        let ctor = slf.get_type().getattr(slf.get().inner.name())?;
        let args = match slf.get().inner {
            cc::GraspContact::Rigid => pyo3::types::PyTuple::empty(py),
            cc::GraspContact::Patch { size, friction } => ((size[0], size[1]), friction).into_pyobject(py)?,
            cc::GraspContact::Point { friction } => (friction,).into_pyobject(py)?,
            cc::GraspContact::Suction { friction, pull_off, moment, torsion } => (friction, pull_off, moment, torsion).into_pyobject(py)?,
        };
        Ok((ctor, args))
    }

    fn __repr__(&self) -> String {
        match self.inner {
            cc::GraspContact::Rigid => "GraspContact.rigid()".to_string(),
            cc::GraspContact::Patch { size, friction } => format!("GraspContact.patch(size=({:?}, {:?}), friction={friction:?})", size[0], size[1]),
            cc::GraspContact::Point { friction } => format!("GraspContact.point(friction={friction:?})"),
            cc::GraspContact::Suction { friction, pull_off, moment, torsion } => {
                format!("GraspContact.suction(friction={friction:?}, pull_off={pull_off:?}, moment={moment:?}, torsion={torsion:?})")
            }
        }
    }
}

/// The grasp contacts of a k-grasp object: a sequence of k GraspContact.
fn contacts_arg_k(obj: &Bound<'_, PyAny>, k: usize) -> PyResult<Vec<cc::GraspContact>> {
    let n = obj.len().map_err(|_| PyTypeError::new_err(format!("contacts: expected a sequence of {k} chaindyn.GraspContact")))?;
    if n != k {
        return Err(PyValueError::new_err(format!("contacts: expected {k} grasp contacts (one per grasp pose), got {n}")));
    }
    (0..n)
        .map(|i| {
            let item = obj.get_item(i)?;
            let c = item.cast::<GraspContact>().map_err(|_| PyTypeError::new_err(format!("contacts[{i}]: expected a chaindyn.GraspContact")))?;
            Ok(c.get().inner)
        })
        .collect()
}

/// The two grasp contacts: a sequence of two GraspContact.
fn contacts_arg(obj: &Bound<'_, PyAny>) -> PyResult<[cc::GraspContact; 2]> {
    let n = obj.len().map_err(|_| PyTypeError::new_err("contacts: expected a sequence of two chaindyn.GraspContact"))?;
    if n != 2 {
        return Err(PyValueError::new_err(format!("contacts: expected 2 grasp contacts, got {n}")));
    }
    let one = |i: usize| -> PyResult<cc::GraspContact> {
        let item = obj.get_item(i)?;
        let c = item.cast::<GraspContact>().map_err(|_| PyTypeError::new_err(format!("contacts[{i}]: expected a chaindyn.GraspContact")))?;
        Ok(c.get().inner)
    };
    Ok([one(0)?, one(1)?])
}

// --- the object -------------------------------------------------------------------------

/// A rigid object held by two arms. Frozen.
///
/// mass: kg, > 0. inertia: (3, 3) rotational inertia about the centre of mass in the object
/// frame (whose origin is the centre of mass): symmetric positive definite, principal
/// moments satisfying the triangle inequality. grasp_poses: a sequence of two (4, 4) poses
/// of the grasp frames in the object frame; arm i's tool frame coincides with grasp frame i.
/// contacts: a sequence of two GraspContact, how each grasp holds the object (default: both
/// rigid). The plant stays welded whatever they are; a simulation records each grasp's
/// margin against its contact (``SimulationRecord.grasp_margin``).
///
/// A wrong shape or a non-finite entry raises ValueError naming the argument
/// (``inertia``, ``grasp_poses[1]``); a non-physical mass or inertia, or a grasp pose that
/// is not a rigid transform, raises ModelError (a ValueError) with the core's message.
///
/// Pickles to an object with the same numbers, bit for bit.
#[pyclass(module = "chaindyn", frozen)]
pub struct RigidObject {
    inner: chaindyn::RigidObject,
}

/// The two grasp poses: a sequence of two (4, 4) finite arrays (rigidity is checked by the core).
fn grasp_matrices(obj: &Bound<'_, PyAny>) -> PyResult<[Matrix4<f64>; 2]> {
    let name = "grasp_poses";
    let n = obj.len().map_err(|_| {
        PyTypeError::new_err(format!("{name}: expected a sequence of two (4, 4) poses"))
    })?;
    if n != 2 {
        return Err(PyValueError::new_err(format!("{name}: expected 2 poses, got {n}")));
    }
    let one = |i: usize| -> PyResult<Matrix4<f64>> {
        let m = matrix(&obj.get_item(i)?, &format!("{name}[{i}]"), 4, 4)?;
        Ok(Matrix4::from_fn(|r, c| m[(r, c)]))
    };
    Ok([one(0)?, one(1)?])
}

/// The grasp poses of a k-grasp object: a sequence of at least two (4, 4) finite arrays.
fn grasp_matrices_k(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Matrix4<f64>>> {
    let name = "grasp_poses";
    let n = obj.len().map_err(|_| PyTypeError::new_err(format!("{name}: expected a sequence of (4, 4) poses")))?;
    if n < 2 {
        return Err(PyValueError::new_err(format!("{name}: expected at least 2 poses, got {n}")));
    }
    (0..n)
        .map(|i| {
            let m = matrix(&obj.get_item(i)?, &format!("{name}[{i}]"), 4, 4)?;
            Ok(Matrix4::from_fn(|r, c| m[(r, c)]))
        })
        .collect()
}

#[pymethods]
impl RigidObject {
    /// An object held by k ≥ 2 arms: as the constructor, with ``grasp_poses`` a sequence of k
    /// (4, 4) poses (grasp i for arm i) and ``contacts`` one GraspContact per grasp (default:
    /// all rigid). Fewer than two poses, or a contact count other than k, raises ValueError.
    #[staticmethod]
    #[pyo3(signature = (mass, inertia, grasp_poses, contacts=None))]
    fn for_arms(py: Python<'_>, mass: f64, inertia: &Bound<'_, PyAny>, grasp_poses: &Bound<'_, PyAny>, contacts: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let k = matrix(inertia, "inertia", 3, 3)?;
        let k = Matrix3::from_fn(|r, c| k[(r, c)]);
        let grasps = grasp_matrices_k(grasp_poses)?;
        let contacts = match contacts {
            Some(c) => contacts_arg_k(c, grasps.len())?,
            None => vec![cc::GraspContact::Rigid; grasps.len()],
        };
        let inner = guard(py, || chaindyn::RigidObject::from_homogeneous(mass, k, &grasps)?.with_contacts(&contacts))?;
        Ok(RigidObject { inner })
    }

    #[new]
    #[pyo3(signature = (mass, inertia, grasp_poses, contacts=None))]
    fn new(py: Python<'_>, mass: f64, inertia: &Bound<'_, PyAny>, grasp_poses: &Bound<'_, PyAny>, contacts: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let k = matrix(inertia, "inertia", 3, 3)?;
        let k = Matrix3::from_fn(|r, c| k[(r, c)]);
        let grasps = grasp_matrices(grasp_poses)?;
        let contacts = match contacts {
            Some(c) => contacts_arg(c)?,
            None => [cc::GraspContact::Rigid; 2],
        };
        let inner = guard(py, || chaindyn::RigidObject::from_homogeneous(mass, k, grasps)?.with_contacts(contacts))?;
        Ok(RigidObject { inner })
    }

    /// A solid box of uniform density: ``mass`` (kg, > 0) and side lengths ``size`` = (a, b, c)
    /// (m along the object frame's x, y, z, each > 0), centred on the object frame's origin,
    /// so that its inertia about the centre of mass is m/12 · diag(b² + c², a² + c², a² + b²).
    /// ``grasp_poses`` and ``contacts`` as for the constructor.
    ///
    /// A non-positive or non-finite mass or side, or a ``size`` that is not three numbers,
    /// raises ValueError naming the argument (``mass``, ``size``, ``grasp_poses[0]``).
    #[staticmethod]
    #[pyo3(name = "box", signature = (mass, size, grasp_poses, contacts=None))]
    fn solid_box(py: Python<'_>, mass: f64, size: &Bound<'_, PyAny>, grasp_poses: &Bound<'_, PyAny>, contacts: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let mass = chaindyn::RigidObject::check_mass(mass).map_err(|_| PyValueError::new_err(format!("mass: expected a finite value > 0, got {mass}")))?;
        let sides = vector(size, "size", 3)?;
        chaindyn::RigidObject::check_box(mass, [sides[0], sides[1], sides[2]]).map_err(|e| match e {
            chaindyn::ClosedChainError::BoxSide { value, .. } => PyValueError::new_err(format!("size: expected three side lengths > 0 (m), got {value}")),
            e => PyValueError::new_err(format!("size: {e}")),
        })?;
        let grasps = grasp_matrices(grasp_poses)?;
        let contacts = match contacts {
            Some(c) => contacts_arg(c)?,
            None => [cc::GraspContact::Rigid; 2],
        };
        let inner = guard(py, || -> Result<_, chaindyn::ClosedChainError> {
            let pose = |index: usize| chaindyn::SE3::from_homogeneous(&grasps[index]).map_err(|source| chaindyn::ClosedChainError::GraspPose { index: index + 1, source });
            chaindyn::RigidObject::solid_box(mass, [sides[0], sides[1], sides[2]], [pose(0)?, pose(1)?])?.with_contacts(contacts)
        })?;
        Ok(RigidObject { inner })
    }

    /// How each grasp holds the object: [GraspContact, GraspContact].
    #[getter]
    fn contacts(&self) -> Vec<GraspContact> {
        self.inner.contacts().iter().map(|&inner| GraspContact { inner }).collect()
    }

    /// Mass (kg).
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass()
    }

    /// (3, 3) about the centre of mass, object frame.
    #[getter]
    fn inertia<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        out_matrix(py, self.inner.inertia())
    }

    /// The two (4, 4) grasp poses in the object frame.
    #[getter]
    fn grasp_poses<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray2<f64>>> {
        self.inner.grasps().iter().map(|g| out_pose(py, g)).collect()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        pickle::reduce_saved(slf, &slf.get().inner)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(RigidObject { inner: pickle::restore::<chaindyn::RigidObject>("RigidObject", state)? })
    }

    fn __repr__(&self) -> String {
        let k = self.inner.inertia();
        let p = |i: usize| {
            let t = self.inner.grasp(i).translation;
            format!("[{:.4}, {:.4}, {:.4}]", t[0], t[1], t[2])
        };
        format!(
            "RigidObject(mass={:?}, inertia=[[{:.4e}, {:.4e}, {:.4e}], [{:.4e}, {:.4e}, {:.4e}], [{:.4e}, {:.4e}, {:.4e}]], grasp_positions=[{}, {}])",
            self.inner.mass(),
            k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(1, 0)], k[(1, 1)], k[(1, 2)], k[(2, 0)], k[(2, 1)], k[(2, 2)],
            p(0),
            p(1)
        )
    }
}

// --- result classes ---------------------------------------------------------------------

/// The closed-chain terms at a state (``DualArm.terms``). Frozen; world coordinates,
/// 6-vectors [linear; angular], object quantities about its centre of mass. Pickles, bit for bit.
#[pyclass(module = "chaindyn", frozen)]
pub struct DualArmTerms {
    /// (N12, N12) eq. (8) with d = c: diag(D1, D2) + Gᵀ Λ G, symmetric positive definite.
    #[pyo3(get, name = "D_star")]
    d_star: Arr2,
    /// (6, N12) eq. (3): [−J'1, J'2].
    #[pyo3(get, name = "A_star")]
    a_star: Arr2,
    /// (N12,) [C1; C2], Cᵢ = RNEA(qᵢ, q̇ᵢ, 0).
    #[pyo3(get, name = "C")]
    c: Arr1,
    /// (N12,) eq. (10): Gᵀ h_c.
    #[pyo3(get, name = "H_A")]
    h_a: Arr1,
    /// (N12,) eq. (11): Gᵀ Λ (c1 β1 + c2 β2).
    #[pyo3(get, name = "H_B_qd")]
    h_b_qd: Arr1,
    /// (6,) Ȧ* q̇ = β2 − β1.
    #[pyo3(get, name = "A_star_dot_qd")]
    a_star_dot_qd: Arr1,
    /// (6, N12) [c1 J'1, c2 J'2].
    #[pyo3(get, name = "G")]
    g: Arr2,
    /// (6, 6) diag(m I, K_c), K_c in world coordinates.
    #[pyo3(get, name = "Lambda")]
    lambda: Arr2,
    /// (4, 4) object (centre-of-mass frame) pose, carried by arm 1.
    #[pyo3(get)]
    object_pose: Arr2,
    /// (6,) [ṗ_c; ω_c] = J'1 q̇1.
    #[pyo3(get)]
    object_twist: Arr1,
    l: [Arr2; 2],
    j_prime: [Arr2; 2],
    beta: [Arr1; 2],
    r: [Arr1; 2],
    /// (6,) [−m g; ω_c × K_c ω_c].
    #[pyo3(get)]
    h_c: Arr1,
}

/// A held array as a Python object (for `repr_fields`).
fn any<'py, T>(py: Python<'py>, a: &Py<T>) -> Bound<'py, PyAny> {
    a.bind(py).clone().into_any()
}

fn pair<'py, T>(py: Python<'py>, x: &[Py<T>; 2]) -> Vec<Bound<'py, T>> {
    x.iter().map(|a| a.bind(py).clone()).collect()
}

impl DualArmTerms {
    /// The terms as arrays; a term that is not finite is a `DynamicsError` naming it.
    fn from_data(py: Python<'_>, d: &DualArmData) -> PyResult<Self> {
        let m = |name: &str, x: &nalgebra::DMatrix<f64>| -> PyResult<_> { Ok(checked_matrix(py, name, x)?.unbind()) };
        let m6 = |name: &str, x: &nalgebra::Matrix6<f64>| -> PyResult<_> { Ok(checked_matrix(py, name, x)?.unbind()) };
        let v = |name: &str, x: &[f64]| -> PyResult<_> { Ok(checked_vector(py, name, x)?.unbind()) };
        Ok(DualArmTerms {
            d_star: m("d_star", &d.d_star)?,
            a_star: m("a_star", &d.a_star)?,
            c: v("c", d.c.as_slice())?,
            h_a: v("h_a", d.h_a.as_slice())?,
            h_b_qd: v("h_b_qd", d.h_b_qd.as_slice())?,
            a_star_dot_qd: v("a_star_dot_qd", d.a_star_dot_qd.as_slice())?,
            g: m("g", &d.object_jacobian)?,
            lambda: m6("lambda", &d.lambda)?,
            object_pose: checked_pose(py, "object_pose", &d.object_pose)?.unbind(),
            object_twist: v("object_twist", d.object_twist.as_slice())?,
            l: [m6("l[0]", &d.l[0])?, m6("l[1]", &d.l[1])?],
            j_prime: [m("j_prime[0]", &d.j_prime[0])?, m("j_prime[1]", &d.j_prime[1])?],
            beta: [v("beta[0]", d.beta[0].as_slice())?, v("beta[1]", d.beta[1].as_slice())?],
            r: [v("r[0]", d.r[0].as_slice())?, v("r[1]", d.r[1].as_slice())?],
            h_c: v("h_c", d.h_c.as_slice())?,
        })
    }
}

#[pymethods]
impl DualArmTerms {
    /// [L1, L2], each (6, 6): Lᵢ = [[I, 0], [S(rᵢ), I]].
    #[getter(L)]
    fn get_l<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray2<f64>>> {
        pair(py, &self.l)
    }
    /// [J'1 (6, N1), J'2 (6, N2)]: object Jacobian through arm i, Lᵢ⁻ᵀ Jᵢ.
    #[getter(J_prime)]
    fn get_j_prime<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray2<f64>>> {
        pair(py, &self.j_prime)
    }
    /// [β1, β2], each (6,): βᵢ = J̇'ᵢ q̇ᵢ, so v̇_c = J'ᵢ q̈ᵢ + βᵢ.
    #[getter]
    fn beta<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray1<f64>>> {
        pair(py, &self.beta)
    }
    /// [r1, r2], each (3,): rᵢ = p_Eᵢ − p_c.
    #[getter]
    fn r<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray1<f64>>> {
        pair(py, &self.r)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let (py, r) = (slf.py(), slf.get());
        const C: &str = "DualArmTerms";
        let core = ChainTerms {
            d_star: dense_of(py, &r.d_star),
            a_star: dense_of(py, &r.a_star),
            c: values(py, &r.c),
            h_a: values(py, &r.h_a),
            h_b_qd: values(py, &r.h_b_qd),
            a_star_dot_qd: fixed(C, "A_star_dot_qd", &values(py, &r.a_star_dot_qd))?,
            g: dense_of(py, &r.g),
            lambda: fixed(C, "Lambda", &dense_of(py, &r.lambda).data)?,
            object_pose: fixed(C, "object_pose", &dense_of(py, &r.object_pose).data)?,
            object_twist: fixed(C, "object_twist", &values(py, &r.object_twist))?,
            l: [fixed(C, "L[0]", &dense_of(py, &r.l[0]).data)?, fixed(C, "L[1]", &dense_of(py, &r.l[1]).data)?],
            j_prime: [dense_of(py, &r.j_prime[0]), dense_of(py, &r.j_prime[1])],
            beta: [fixed(C, "beta[0]", &values(py, &r.beta[0]))?, fixed(C, "beta[1]", &values(py, &r.beta[1]))?],
            r: [fixed(C, "r[0]", &values(py, &r.r[0]))?, fixed(C, "r[1]", &values(py, &r.r[1]))?],
            h_c: fixed(C, "h_c", &values(py, &r.h_c))?,
        };
        pickle::reduce_saved(slf, &core)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let s = pickle::restore::<ChainTerms>("DualArmTerms", state)?;
        let m = |name: &str, x: &Dense| -> PyResult<Arr2> { Ok(checked_matrix(py, name, &to_matrix(x))?.unbind()) };
        let m6 = |name: &str, x: &nalgebra::Matrix6<f64>| -> PyResult<Arr2> { Ok(checked_matrix(py, name, x)?.unbind()) };
        let v = |name: &str, x: &[f64]| -> PyResult<Arr1> { Ok(checked_vector(py, name, x)?.unbind()) };
        Ok(DualArmTerms {
            d_star: m("d_star", &s.d_star)?,
            a_star: m("a_star", &s.a_star)?,
            c: v("c", &s.c)?,
            h_a: v("h_a", &s.h_a)?,
            h_b_qd: v("h_b_qd", &s.h_b_qd)?,
            a_star_dot_qd: v("a_star_dot_qd", s.a_star_dot_qd.as_slice())?,
            g: m("g", &s.g)?,
            lambda: m6("lambda", &s.lambda)?,
            object_pose: checked_matrix(py, "object_pose", &s.object_pose)?.unbind(),
            object_twist: v("object_twist", s.object_twist.as_slice())?,
            l: [m6("l[0]", &s.l[0])?, m6("l[1]", &s.l[1])?],
            j_prime: [m("j_prime[0]", &s.j_prime[0])?, m("j_prime[1]", &s.j_prime[1])?],
            beta: [v("beta[0]", s.beta[0].as_slice())?, v("beta[1]", s.beta[1].as_slice())?],
            r: [v("r[0]", s.r[0].as_slice())?, v("r[1]", s.r[1].as_slice())?],
            h_c: v("h_c", s.h_c.as_slice())?,
        })
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let (b, v) = (|a: &Arr2| any(py, a), |a: &Arr1| any(py, a));
        let l2 = |x: &[Arr2; 2]| PyList::new(py, pair(py, x)).map(|l| l.into_any());
        let l1 = |x: &[Arr1; 2]| PyList::new(py, pair(py, x)).map(|l| l.into_any());
        repr_fields(py, "DualArmTerms", &[
            ("D_star", b(&self.d_star)),
            ("A_star", b(&self.a_star)),
            ("C", v(&self.c)),
            ("H_A", v(&self.h_a)),
            ("H_B_qd", v(&self.h_b_qd)),
            ("A_star_dot_qd", v(&self.a_star_dot_qd)),
            ("G", b(&self.g)),
            ("Lambda", b(&self.lambda)),
            ("object_pose", b(&self.object_pose)),
            ("object_twist", v(&self.object_twist)),
            ("L", l2(&self.l)?),
            ("J_prime", l2(&self.j_prime)?),
            ("beta", l1(&self.beta)?),
            ("r", l1(&self.r)?),
            ("h_c", v(&self.h_c)),
        ])
    }
}

/// Closed-chain forward dynamics at a state (``DualArm.forward_dynamics``). Frozen. From
/// ``DualArm.forward_dynamics_batch``, of B states: every array below has a leading batch
/// axis (qdd (B, N12), the wrenches (B, 6)). Pickles, bit for bit.
#[pyclass(module = "chaindyn", frozen)]
pub struct DualArmDynamics {
    /// (N12,) joint accelerations.
    #[pyo3(get)]
    qdd: ArrD,
    /// (6,) internal wrench ε at the centre of mass: ε = L2 f2 − c2 Y. With k arms
    /// (``DualArm.from_arms``), (6(k − 1),): block j − 2 is ε_j = L_j f_j − c_j Y.
    #[pyo3(get)]
    eps: ArrD,
    /// (6,) object wrench Λ v̇_c + h_c = L1 f1 + L2 f2.
    #[pyo3(get, name = "Y")]
    y: ArrD,
    /// (6,) wrench arm 1's tool exerts on the object, at the tool origin, world
    /// coordinates [force; torque]: f1 = L1⁻¹ (c1 Y − ε).
    #[pyo3(get)]
    f1: ArrD,
    /// Wrench (6,) arm 2's tool exerts on the object at its origin, world coordinates.
    #[pyo3(get)]
    f2: ArrD,
    /// (k, 6) every arm's tool wrench on the object (rows f1, f2, …; (B, 2, 6) from
    /// ``forward_dynamics_batch``).
    #[pyo3(get)]
    f: ArrD,
}

/// `[f1; f2]` stacked as (2, 6), or (B, 2, 6) for B rows each.
fn stack_pair(py: Python<'_>, f1: &[f64], f2: &[f64], batch: Option<usize>) -> PyResult<ArrD> {
    let rows = batch.unwrap_or(1);
    let mut all = Vec::with_capacity(12 * rows);
    for r in 0..rows {
        all.extend_from_slice(&f1[6 * r..6 * r + 6]);
        all.extend_from_slice(&f2[6 * r..6 * r + 6]);
    }
    let shape = match batch {
        Some(b) => vec![b, 2, 6],
        None => vec![2, 6],
    };
    let a = numpy::ndarray::ArrayD::from_shape_vec(numpy::ndarray::IxDyn(&shape), all).map_err(|e| PyValueError::new_err(format!("f: {e}")))?;
    Ok(a.into_pyarray(py).unbind())
}

#[pymethods]
impl DualArmDynamics {
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let (py, r) = (slf.py(), slf.get());
        let flat = |a: &ArrD| -> Vec<f64> { a.bind(py).readonly().as_array().iter().copied().collect() };
        let shape = r.qdd.bind(py).shape().to_vec();
        let (batch, dof) = match shape[..] {
            [b, n] => (Some(b), n),
            _ => (None, shape.last().copied().unwrap_or(0)),
        };
        let arms = r.f.bind(py).shape().iter().rev().nth(1).copied().unwrap_or(2);
        if arms != 2 {
            return Err(PyValueError::new_err(format!("DualArmDynamics: pickling needs exactly 2 arms, got {arms}")));
        }
        let core = ChainDynamics { batch, dof, qdd: flat(&r.qdd), eps: flat(&r.eps), y: flat(&r.y), f1: flat(&r.f1), f2: flat(&r.f2) };
        pickle::reduce_saved(slf, &core)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        const C: &str = "DualArmDynamics";
        let s = pickle::restore::<ChainDynamics>(C, state)?;
        let array = |v: &[f64], width: usize| -> PyResult<ArrD> {
            let shape = s.batch.map_or(vec![width], |b| vec![b, width]);
            let a = numpy::ndarray::ArrayD::from_shape_vec(numpy::ndarray::IxDyn(&shape), v.to_vec()).map_err(|e| pickle::state_error(C, e))?;
            Ok(a.into_pyarray(py).unbind())
        };
        let f = stack_pair(py, &s.f1, &s.f2, s.batch)?;
        Ok(DualArmDynamics { qdd: array(&s.qdd, s.dof)?, eps: array(&s.eps, 6)?, y: array(&s.y, 6)?, f1: array(&s.f1, 6)?, f2: array(&s.f2, 6)?, f })
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let v = |a: &ArrD| any(py, a);
        repr_fields(py, "DualArmDynamics", &[
            ("qdd", v(&self.qdd)),
            ("eps", v(&self.eps)),
            ("Y", v(&self.y)),
            ("f1", v(&self.f1)),
            ("f2", v(&self.f2)),
        ])
    }
}

/// A choice of pseudovelocities ν = B q̇ evaluated at a state (``DualArm.reduction``),
/// docs/theory.md §4. Frozen. Pass it to ``DualArm.reduced_forward_dynamics``. Pickles, bit for bit.
#[pyclass(module = "chaindyn", frozen)]
pub struct DualArmReduction {
    /// (N12, 6) Π: first 6 columns of T⁻¹.
    #[pyo3(get, name = "Pi")]
    pi: Arr2,
    /// (N12, k) Σ: last k columns of T⁻¹; q̇ = Σ ν on the closed chain.
    #[pyo3(get, name = "Sigma")]
    sigma: Arr2,
    /// (k, N12).
    #[pyo3(get, name = "B")]
    b: Arr2,
    /// (k,) Ḃ q̇.
    #[pyo3(get, name = "B_dot_qd")]
    b_dot_qd: Arr1,
    /// (k,) ν = B q̇.
    #[pyo3(get)]
    nu: Arr1,
    /// (N12, N12) [A*; B].
    #[pyo3(get, name = "T")]
    t: Arr2,
    /// "joints", "object" or "given".
    #[pyo3(get)]
    kind: &'static str,
    selection: Vec<usize>,
    /// The choice, with its selection fixed, for `DualArm.reduced_forward_dynamics`.
    choice: BChoice,
}

impl DualArmReduction {
    /// The reduction as arrays; a term that is not finite is a `DynamicsError` naming it.
    fn from_core(py: Python<'_>, red: &Reduction) -> PyResult<Self> {
        Ok(DualArmReduction {
            pi: checked_matrix(py, "Pi", &red.pi())?.unbind(),
            sigma: checked_matrix(py, "Sigma", &red.sigma())?.unbind(),
            b: checked_matrix(py, "B", &red.b)?.unbind(),
            b_dot_qd: checked_vector(py, "B_dot_qd", red.b_dot_qd.as_slice())?.unbind(),
            nu: checked_vector(py, "nu", red.nu.as_slice())?.unbind(),
            t: checked_matrix(py, "T", &red.t)?.unbind(),
            kind: red.kind.name(),
            selection: red.selection.clone(),
            choice: red.choice(),
        })
    }
}

#[pymethods]
impl DualArmReduction {
    /// The joints B selects: the k independent joints ("joints"), the N12 − 12 redundancy
    /// joints R ("object"), [] ("given").
    #[getter]
    fn selection(&self) -> Vec<usize> {
        self.selection.clone()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let (py, r) = (slf.py(), slf.get());
        let given = match &r.choice {
            BChoice::Given { b, b_dot_qd } => Some((Dense::new(b.nrows(), b.ncols(), b.as_slice().to_vec()), b_dot_qd.as_slice().to_vec())),
            _ => None,
        };
        let core = ChainReduction {
            kind: named(ReductionKind::parse(r.kind), "kind")?,
            selection: r.selection.clone(),
            pi: dense_of(py, &r.pi),
            sigma: dense_of(py, &r.sigma),
            b: dense_of(py, &r.b),
            b_dot_qd: values(py, &r.b_dot_qd),
            nu: values(py, &r.nu),
            t: dense_of(py, &r.t),
            given,
        };
        pickle::reduce_saved(slf, &core)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        let s = pickle::restore::<ChainReduction>("DualArmReduction", state)?;
        let m = |name: &str, x: &Dense| -> PyResult<Arr2> { Ok(checked_matrix(py, name, &to_matrix(x))?.unbind()) };
        let choice = match (s.kind, &s.given) {
            (ReductionKind::Joints, _) => BChoice::Joints(Some(s.selection.clone())),
            (ReductionKind::Object, _) => BChoice::Object(Some(s.selection.clone())),
            (ReductionKind::Given, Some((b, b_dot_qd))) => BChoice::Given { b: to_matrix(b), b_dot_qd: DVector::from_column_slice(b_dot_qd) },
            // invariant: the core refuses a given kind without its B (ChainReduction::from_state).
            (ReductionKind::Given, None) => unreachable!("a given reduction restored without its B"),
        };
        Ok(DualArmReduction {
            pi: m("Pi", &s.pi)?,
            sigma: m("Sigma", &s.sigma)?,
            b: m("B", &s.b)?,
            b_dot_qd: checked_vector(py, "B_dot_qd", &s.b_dot_qd)?.unbind(),
            nu: checked_vector(py, "nu", &s.nu)?.unbind(),
            t: m("T", &s.t)?,
            kind: s.kind.name(),
            selection: s.selection,
            choice,
        })
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let (b, v) = (|a: &Arr2| any(py, a), |a: &Arr1| any(py, a));
        repr_fields(py, "DualArmReduction", &[
            ("kind", self.kind.into_pyobject(py)?.into_any()),
            ("selection", PyList::new(py, &self.selection)?.into_any()),
            ("nu", v(&self.nu)),
            ("B_dot_qd", v(&self.b_dot_qd)),
            ("B", b(&self.b)),
            ("T", b(&self.t)),
            ("Pi", b(&self.pi)),
            ("Sigma", b(&self.sigma)),
        ])
    }
}

// --- the closed chain -------------------------------------------------------------------

/// Two arms rigidly holding one rigid object (Unseren's closed chain, docs/theory.md §2–§4):
/// q = [q1; q2] (N12,), load distribution c1 ∈ [0, 1], c2 = 1 − c1. Holds copies of both
/// arms' models and of the object; methods are not re-entrant.
///
/// Array arguments are checked as for ``Arm`` (ValueError naming the argument). Errors of
/// the core: ModelError (a ValueError) for a bad description or input (c1 outside [0, 1],
/// arms with different gravity, a B that does not complement A*), DynamicsError at a state
/// where A* has rank < 6 (message names the rank), an arm's mass matrix is singular, or the
/// projection does not converge.
///
/// arm1, arm2: their tool frames are the object's grasp frames 1 and 2 (both arms
/// must have the same gravity). Raises ModelError if c1 is outside [0, 1].
///
/// Pickles with both arms (as ``Arm`` pickles), the object and c1: the copy computes the
/// same numbers, bit for bit.
#[pyclass(module = "chaindyn")]
pub struct DualArm {
    /// Shared with the batch calls in flight, which run without a borrow of the `DualArm`.
    model: Arc<DualArmModel>,
    data: DualArmData,
    red: Reduction,
    /// The grasp workspace, made at the first `grasp`.
    grasp: Option<Box<chaindyn::closed_chain::GraspWorkspace>>,
}

impl DualArm {
    /// A `DualArm` around a copy of a core model (e.g. a controller's or a simulation's).
    pub(crate) fn from_model(model: DualArmModel) -> Self {
        let (data, red) = (DualArmData::new(&model), Reduction::new(&model));
        DualArm { model: Arc::new(model), data, red, grasp: None }
    }

    /// The core model (copied into a controller or a simulation).
    pub(crate) fn model(&self) -> &DualArmModel {
        &self.model
    }

    fn q(&self, q: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        vector(q, "q", self.model.dof())
    }

    fn v(&self, v: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
        vector(v, name, self.model.dof())
    }

    /// A ValueError for what exists only for two arms, on a chain of k ≠ 2.
    fn two(&self, what: &str) -> PyResult<()> {
        let k = self.model.arm_count();
        if k == 2 {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!("DualArm: {what} needs exactly 2 arms, got {k}")))
        }
    }

    /// The choice of B from the keyword arguments of `reduction`.
    fn choice(
        &self,
        kind: Option<&str>,
        b: Option<&Bound<'_, PyAny>>,
        b_dot_qd: Option<&Bound<'_, PyAny>>,
        selection: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<BChoice> {
        let n = self.model.dof();
        let k = n.saturating_sub(self.model.constraint_dim());
        let kind = match kind {
            Some(k) => named(ReductionKind::parse(k), "kind")?,
            None if b.is_some() => ReductionKind::Given,
            None => ReductionKind::Object,
        };
        let selection = selection.map(|s| indices(s, "selection")).transpose()?;
        match kind {
            ReductionKind::Joints | ReductionKind::Object => {
                if b.is_some() {
                    return Err(PyValueError::new_err(format!("B: given with kind='{}' (pass B alone, or kind='given')", kind.name())));
                }
                if b_dot_qd.is_some() {
                    return Err(PyValueError::new_err("B_dot_qd: given without B"));
                }
                Ok(if kind == ReductionKind::Joints { BChoice::Joints(selection) } else { BChoice::Object(selection) })
            }
            ReductionKind::Given => {
                let b = b.ok_or_else(|| PyValueError::new_err("B: kind='given' needs B"))?;
                if selection.is_some() {
                    return Err(PyValueError::new_err("selection: not used with a given B"));
                }
                let b = matrix(b, "B", k, n)?;
                let b_dot_qd = match b_dot_qd {
                    Some(x) => DVector::from_vec(vector(x, "B_dot_qd", k)?),
                    None => DVector::zeros(k),
                };
                Ok(BChoice::Given { b, b_dot_qd })
            }
        }
    }
}

#[pymethods]
impl DualArm {
    #[new]
    #[pyo3(signature = (arm1, arm2, obj, c1=DualArmModel::DEFAULT_C1), text_signature = "(arm1, arm2, obj, c1=0.5)")]
    fn new(py: Python<'_>, arm1: PyRef<'_, Arm>, arm2: PyRef<'_, Arm>, obj: PyRef<'_, RigidObject>, c1: f64) -> PyResult<Self> {
        let (m1, m2, o) = (arm1.model().clone(), arm2.model().clone(), obj.inner.clone());
        let model = guard(py, || DualArmModel::new(m1, m2, o, c1))?;
        let (data, red) = guard_ok(py, || (DualArmData::new(&model), Reduction::new(&model)))?;
        Ok(DualArm { model: Arc::new(model), data, red, grasp: None })
    }

    /// k ≥ 2 arms holding ``obj`` (a RigidObject with k grasp poses, ``RigidObject.for_arms``),
    /// arm i at grasp i, with load shares ``c`` (k values in [0, 1] summing to 1 within
    /// 1e-12; default: equal shares). Two arms give the model of ``DualArm(arm1, arm2, obj,
    /// c[0])``. Raises ModelError for a bad count, share, grasp count or gravity mismatch.
    #[staticmethod]
    #[pyo3(signature = (arms, obj, c=None))]
    fn from_arms(py: Python<'_>, arms: Vec<PyRef<'_, Arm>>, obj: PyRef<'_, RigidObject>, c: Option<Vec<f64>>) -> PyResult<Self> {
        let models: Vec<chaindyn::Model> = arms.iter().map(|a| a.model().clone()).collect();
        let k = models.len();
        let c = c.unwrap_or_else(|| vec![1.0 / k.max(1) as f64; k]);
        let o = obj.inner.clone();
        let model = guard(py, || DualArmModel::from_arms(models, o, c))?;
        let (data, red) = guard_ok(py, || (DualArmData::new(&model), Reduction::new(&model)))?;
        Ok(DualArm { model: Arc::new(model), data, red, grasp: None })
    }

    /// k, the number of arms.
    #[getter]
    fn arm_count(&self) -> usize {
        self.model.arm_count()
    }

    /// The load shares [c1, …, ck].
    #[getter]
    fn c(&self) -> Vec<f64> {
        self.model.c().to_vec()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        let me = slf.try_borrow()?;
        pickle::reduce_saved(slf, &*me.model)
    }

    #[classmethod]
    fn _from_state(_cls: &Bound<'_, PyType>, state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(DualArm::from_model(pickle::restore::<DualArmModel>("DualArm", state)?))
    }

    /// N12 = arm1.dof + arm2.dof.
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// k = N12 − 6, the closed chain's degrees of freedom.
    #[getter]
    fn chain_dof(&self) -> usize {
        self.model.chain_dof()
    }

    /// Settable; outside [0, 1] (or nan) raises ModelError.
    #[getter]
    fn c1(&self) -> f64 {
        self.model.c1()
    }

    #[setter]
    fn set_c1(&mut self, py: Python<'_>, c1: f64) -> PyResult<()> {
        let model = Arc::make_mut(&mut self.model);
        guard(py, || model.set_c1(c1))
    }

    /// 1 − c1.
    #[getter]
    fn c2(&self) -> f64 {
        self.model.c()[1]
    }

    /// The held object (a copy).
    #[getter]
    fn object(&self) -> RigidObject {
        RigidObject { inner: self.model.object().clone() }
    }

    /// All terms of eq. (7) at (q, q̇); q, qd: (N12,).
    fn terms(&mut self, py: Python<'_>, q: &Bound<'_, PyAny>, qd: &Bound<'_, PyAny>) -> PyResult<DualArmTerms> {
        self.two("terms")?;
        let (q, qd) = (self.q(q)?, self.v(qd, "qd")?);
        let (m, d) = (&self.model, &mut self.data);
        guard_ok(py, || cc::terms(m, d, &q, &qd))?;
        DualArmTerms::from_data(py, &self.data)
    }

    /// (N12, N12) eq. (8) for weights d = (d1, d2) (normally d1 + d2 = 1): block (i, j)
    /// = Dᵢ δᵢⱼ + cᵢ dⱼ J'ᵢᵀ Λ J'ⱼ. Symmetric only for d = (c1, c2) (then D_star); the default
    /// d = (1, 0) is the asymmetric matrix of eq. (4).
    #[pyo3(signature = (q, qd, d=None))]
    fn inertia_matrix<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        d: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.two("inertia_matrix")?;
        let (q, qd) = (self.q(q)?, self.v(qd, "qd")?);
        let w = match d {
            Some(d) => {
                let d = vector(d, "d", 2)?;
                [d[0], d[1]]
            }
            None => [1.0, 0.0],
        };
        let (m, data) = (&self.model, &mut self.data);
        let dm = guard_ok(py, || {
            cc::kinematic_terms(m, data, &q, &qd);
            cc::inertia_matrix_general(m, data, w)
        })?;
        checked_matrix(py, "mass_matrix", &dm)
    }

    /// Given τ (N12,), q̈ and ε from the KKT system of docs/theory.md §3 (Schur complement), and
    /// Y, f1, f2. The state should be consistent (closed chain, A* q̇ = 0). Raises
    /// DynamicsError if A* has rank < 6 or an arm's mass matrix is singular.
    fn forward_dynamics(
        &mut self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        tau: &Bound<'_, PyAny>,
    ) -> PyResult<DualArmDynamics> {
        let (q, qd, tau) = (self.q(q)?, self.v(qd, "qd")?, self.v(tau, "tau")?);
        let (m, d) = (&self.model, &mut self.data);
        guard(py, || cc::forward_dynamics(m, d, &q, &qd, &tau))?;
        let d = &self.data;
        let v = |name: &str, x: &[f64]| -> PyResult<ArrD> { Ok(checked_vector(py, name, x)?.to_dyn().clone().unbind()) };
        Ok(DualArmDynamics {
            qdd: v("qdd", d.qdd.as_slice())?,
            eps: v("eps", d.eps.as_slice())?,
            y: v("y", d.y.as_slice())?,
            f1: v("f1", d.f[0].as_slice())?,
            f2: v("f2", d.f[1].as_slice())?,
            f: {
                let all: Vec<f64> = d.f.iter().flat_map(|w| w.iter().copied()).collect();
                let a = numpy::ndarray::ArrayD::from_shape_vec(numpy::ndarray::IxDyn(&[d.f.len(), 6]), all).map_err(|e| PyValueError::new_err(format!("f: {e}")))?;
                a.into_pyarray(py).unbind()
            },
        })
    }

    /// Closed-chain forward dynamics of B states: q, qd, tau (B, N12) (states on the closed
    /// chain, as for ``forward_dynamics``) → a DualArmDynamics whose qdd is (B, N12) and eps,
    /// Y, f1, f2 are (B, 6); row b is exactly ``forward_dynamics(q[b], qd[b], tau[b])``. Runs
    /// over ``threads`` threads (None: every core) with the GIL released. Raises ValueError
    /// for a bad shape or a non-finite entry (naming its row), DynamicsError naming the first
    /// failing row (message ``row b: ...``, attribute ``.row``), MemoryError (naming what and
    /// the bytes) if the copy of an input or an output cannot be allocated.
    #[pyo3(signature = (q, qd, tau, threads=None))]
    fn forward_dynamics_batch<'py>(
        slf: &Bound<'py, Self>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        threads: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<DualArmDynamics> {
        let (py, model) = (slf.py(), Arc::clone(&slf.try_borrow()?.model));
        let n = model.dof();
        let (threads, b, [q, qd, tau]) = batch_args(threads, [(q, "q"), (qd, "qd"), (tau, "tau")], n)?;
        let zeros = |name: &str, w: usize| try_zeros(b, w, &format!("{name}: cannot allocate the output of {b} rows"));
        let (mut qdd, mut eps, mut y, mut f1, mut f2) = (zeros("qdd", n)?, zeros("eps", 6)?, zeros("y", 6)?, zeros("f1", 6)?, zeros("f2", 6)?);
        batch(py, threads, || {
            let out = chaindyn::batch::DualArmOut { qdd: &mut qdd, eps: Some(&mut eps), y: Some(&mut y), f1: Some(&mut f1), f2: Some(&mut f2) };
            chaindyn::batch::dual_arm_forward_dynamics(&model, &q, &qd, &tau, out)
        })?;
        let v = |name: &str, x: Vec<f64>, w: usize| -> PyResult<ArrD> { Ok(checked_rows(py, name, x, b, [b, w])?.to_dyn().clone().unbind()) };
        let f = stack_pair(py, &f1, &f2, Some(b))?;
        Ok(DualArmDynamics { qdd: v("qdd", qdd, n)?, eps: v("eps", eps, 6)?, y: v("y", y, 6)?, f1: v("f1", f1, 6)?, f2: v("f2", f2, 6)?, f })
    }

    /// Analytic derivatives of the closed chain's forward dynamics (docs/derivatives.md §7) at
    /// (q, q̇, τ), in full joint coordinates (N12 columns per input; the object's pose is arm
    /// 1's): a dict of arrays, row = output entry, column = input entry (Pinocchio's layout),
    /// keys ``dqdd_dq``, ``dqdd_dqd``, ``dqdd_dtau`` (N12, N12) and, (6, N12) each,
    /// ``deps_dq``, ``deps_dqd``, ``deps_dtau`` (ε), ``dY_dq``, ``dY_dqd``, ``dY_dtau``,
    /// ``df1_dq``, ``df1_dqd``, ``df1_dtau``, ``df2_dq``, ``df2_dqd``, ``df2_dtau``. Along
    /// directions tangent to the closed chain (A* δq = 0) they do not depend on how the object
    /// is eliminated. Raises as ``forward_dynamics``.
    fn forward_dynamics_derivatives<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let (q, qd, tau) = (self.q(q)?, self.v(qd, "qd")?, self.v(tau, "tau")?);
        let (m, d) = (&self.model, &mut self.data);
        guard(py, || cc::forward_dynamics_derivatives(m, d, &q, &qd, &tau).map(|_| ()))?;
        let d = &self.data.derivatives;
        let out = pyo3::types::PyDict::new(py);
        let entries = [
            ("dqdd_dq", &d.dqdd_dq), ("dqdd_dqd", &d.dqdd_dqd), ("dqdd_dtau", &d.dqdd_dtau),
            ("deps_dq", &d.deps_dq), ("deps_dqd", &d.deps_dqd), ("deps_dtau", &d.deps_dtau),
            ("dY_dq", &d.dy_dq), ("dY_dqd", &d.dy_dqd), ("dY_dtau", &d.dy_dtau),
            ("df1_dq", &d.df_dq[0]), ("df1_dqd", &d.df_dqd[0]), ("df1_dtau", &d.df_dtau[0]),
            ("df2_dq", &d.df_dq[1]), ("df2_dqd", &d.df_dqd[1]), ("df2_dtau", &d.df_dtau[1]),
        ];
        for (name, m) in entries {
            out.set_item(name, checked_matrix(py, name, m)?)?;
        }
        Ok(out)
    }

    /// Pseudovelocities at (q, q̇) (docs/theory.md §4):
    ///
    /// - ``kind="object"`` (the default without B): B = [G; R], ν = [v_c; R q̇], R selecting
    ///   N12 − 12 redundancy joints (needs N12 ≥ 12);
    /// - ``kind="joints"``: B selects k independent joints, Ḃ = 0;
    /// - ``B=`` (k, N12) array (kind "given"), with ``B_dot_qd=`` (k,) Ḃq̇ (default zeros).
    ///
    /// ``selection``: fix the joints B selects ("joints": k indices; "object": N12 − 12);
    /// by default they are picked from a column-pivoted QR of A* (or [A*; G]) at q.
    /// Raises ValueError for a bad argument (naming it), ModelError for a selection of the
    /// wrong size / repeated / out of range, or a B with T = [A*; B] singular, and
    /// DynamicsError if A* has rank < 6.
    #[pyo3(signature = (q, qd, kind=None, B=None, B_dot_qd=None, selection=None))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn reduction(
        &mut self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        kind: Option<&str>,
        B: Option<&Bound<'_, PyAny>>,
        B_dot_qd: Option<&Bound<'_, PyAny>>,
        selection: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<DualArmReduction> {
        let (q, qd) = (self.q(q)?, self.v(qd, "qd")?);
        let choice = self.choice(kind, B, B_dot_qd, selection)?;
        let (m, d, r) = (&self.model, &mut self.data, &mut self.red);
        guard(py, || cc::reduce(m, d, &q, &qd, &choice, r))?;
        DualArmReduction::from_core(py, &self.red)
    }

    /// (ν̇ (k,), ε (6,)) from eqs. (20) and (21) at (q, q̇), with ``red``'s choice of B
    /// re-evaluated there (same kind and selection, or the same B and Ḃq̇). Then
    /// q̈ = Σ ν̇ − Π Ȧ*q̇ − Σ Ḃq̇ (eq. (19)).
    fn reduced_forward_dynamics<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        red: PyRef<'py, DualArmReduction>,
    ) -> PyResult<(Vec1<'py>, Vec1<'py>)> {
        let (q, qd, tau) = (self.q(q)?, self.v(qd, "qd")?, self.v(tau, "tau")?);
        let (m, d, r) = (&self.model, &mut self.data, &mut self.red);
        guard(py, || {
            cc::reduce(m, d, &q, &qd, &red.choice, r)?;
            cc::reduced_forward_dynamics(m, d, &tau, r)
        })?;
        Ok((checked_vector(py, "nu_dot", self.red.nu_dot.as_slice())?, checked_vector(py, "eps", self.red.eps.as_slice())?))
    }

    /// Analytic derivatives of the reduced-order model (docs/derivatives.md §9) at (q, q̇, τ)
    /// with ``red``'s choice of B re-evaluated there (as ``reduced_forward_dynamics``): the
    /// reduced state is (q, ν), ν = B q̇ (k = N12 − 6 entries), with q̇ = Σ ν on the closed
    /// chain. A dict of arrays, row = output entry, column = input entry (Pinocchio's layout):
    /// ``nu_dot`` (k,) and ``eps`` (6,), the values of ``reduced_forward_dynamics`` (the same
    /// bits); ``dnu_dot_dq`` (k, N12) at fixed ν, ``dnu_dot_dnu`` (k, k), ``dnu_dot_dtau``
    /// (k, N12); ``deps_dq`` (6, N12), ``deps_dnu`` (6, k), ``deps_dtau`` (6, N12); and
    /// ``dqd_dq`` (N12, N12), how q̇ = T⁻¹ [A* q̇; ν] moves with q at fixed ν. q is in full
    /// joint coordinates: the directions tangent to the closed chain are the columns of
    /// ``red.Sigma`` (A* Σ = 0). For kind "object" B = [G(q); R] and Ḃq̇ are differentiated;
    /// "joints" has a constant B; a given B and its Ḃq̇ are constants. Raises as
    /// ``reduced_forward_dynamics``.
    fn reduced_forward_dynamics_derivatives<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        red: PyRef<'py, DualArmReduction>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let (q, qd, tau) = (self.q(q)?, self.v(qd, "qd")?, self.v(tau, "tau")?);
        let (m, d, r) = (&self.model, &mut self.data, &mut self.red);
        let mut ws = cc::ReducedDerivatives::new(m);
        guard(py, || cc::reduced_forward_dynamics_derivatives(m, d, &q, &qd, &tau, &red.choice, r, &mut ws).map(|_| ()))?;
        let out = pyo3::types::PyDict::new(py);
        out.set_item("nu_dot", checked_vector(py, "nu_dot", self.red.nu_dot.as_slice())?)?;
        out.set_item("eps", checked_vector(py, "eps", self.red.eps.as_slice())?)?;
        let entries = [
            ("dnu_dot_dq", &ws.dnu_dot_dq), ("dnu_dot_dnu", &ws.dnu_dot_dnu), ("dnu_dot_dtau", &ws.dnu_dot_dtau),
            ("deps_dq", &ws.deps_dq), ("deps_dnu", &ws.deps_dnu), ("deps_dtau", &ws.deps_dtau), ("dqd_dq", &ws.dqd_dq),
        ];
        for (name, m) in entries {
            out.set_item(name, checked_matrix(py, name, m)?)?;
        }
        Ok(out)
    }

    /// (6,) arm 2's tool pose against its grasp frame on the object carried by arm 1:
    /// [p_E2 − p_d; log(R_E2 R_dᵀ)], world coordinates. Zero on the closed chain. With k
    /// arms (``DualArm.from_arms``), (6(k − 1),): block j − 2 is arm j's.
    fn closure_error<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        let q = self.q(q)?;
        let (m, d) = (&self.model, &mut self.data);
        let e = guard_ok(py, || {
            let mut out = vec![0.0; m.constraint_dim()];
            cc::closure_errors(m, d, &q, &mut out);
            out
        })?;
        checked_vector(py, "closure_error", &e)
    }

    /// (N12,) q moved onto the closed chain by Newton iterations (minimum-norm steps)
    /// until ‖closure_error‖ ≤ tol; a new array (q is not modified). Raises DynamicsError if
    /// it does not converge in max_iterations (0 to 10000, else ValueError) or A* loses rank
    /// on the way.
    ///
    /// With `within_limits=True`, every joint of the result is within its position limits:
    /// the Newton projection of q if it ends within them, else that of q clamped into the
    /// limits, else q clamped with one arm held and the other's tool put on its grasp frame by
    /// inverse kinematics (arm 1 held first, then arm 2). Raises DynamicsError naming the
    /// joint the projection leaves outside its limits when none of these closes the chain.
    // The defaults of the simulator's initial projection (`SimOptions::DEFAULT`).
    #[pyo3(signature = (q, tol=chaindyn::sim::SimOptions::DEFAULT.projection_tol, max_iterations=crate::convert::Count::of(chaindyn::sim::SimOptions::DEFAULT.initial_projection_iterations as i64), within_limits=false), text_signature = "($self, q, tol=1e-12, max_iterations=50, within_limits=False)")]
    fn project<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, tol: f64, max_iterations: crate::convert::Count, within_limits: bool) -> PyResult<Vec1<'py>> {
        let mut q = self.q(q)?;
        if !(tol.is_finite() && tol >= 0.0) {
            return Err(PyValueError::new_err(format!("tol: expected a finite value ≥ 0, got {tol}")));
        }
        let max_iterations = max_iterations.within("max_iterations", 0, chaindyn::sim::MAX_PROJECTION_ITERATIONS)?;
        if within_limits {
            let model = &*self.model;
            let ws = self.grasp.get_or_insert_with(|| Box::new(chaindyn::closed_chain::GraspWorkspace::new(model)));
            let d = &mut self.data;
            guard(py, || model.project_within_limits(d, ws, &mut q, tol, max_iterations))?;
        } else {
            let (m, d) = (&self.model, &mut self.data);
            guard(py, || cc::project_configuration(m, d, &mut q, tol, max_iterations))?;
        }
        checked_vector(py, "q", &q)
    }

    /// The joints of q (N12,) outside their position limits, in the order of q: a list of
    /// (arm, joint name, value, lower, upper) with arm 1 or 2 (continuous joints have no
    /// limits). Empty when every joint is within its limits.
    fn joints_outside_limits(&self, q: &Bound<'_, PyAny>) -> PyResult<Vec<(usize, String, f64, f64, f64)>> {
        let q = self.q(q)?;
        Ok(self.model.joints_outside_limits(&q).into_iter().map(|o| (o.arm, o.joint, o.value, o.lower, o.upper)).collect())
    }

    /// (N12,) minimum-norm projection of q̇ onto A* q̇ = 0 at q; a new array. Raises
    /// DynamicsError if A* has rank < 6.
    fn project_velocity<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, qd: &Bound<'py, PyAny>) -> PyResult<Vec1<'py>> {
        let (q, mut qd) = (self.q(q)?, self.v(qd, "qd")?);
        let (m, d) = (&self.model, &mut self.data);
        guard(py, || cc::project_velocity(m, d, &q, &mut qd))?;
        checked_vector(py, "qd", &qd)
    }

    fn __repr__(&self) -> String {
        let a = self.model.arms();
        format!(
            "DualArm(arm1='{}'→'{}' ({} dof), arm2='{}'→'{}' ({} dof), object mass={:?}, c1={:?})",
            a[0].base_link(),
            a[0].tip_link(),
            a[0].dof(),
            a[1].base_link(),
            a[1].tip_link(),
            a[1].dof(),
            self.model.object().mass(),
            self.model.c1()
        )
    }

    /// The joint vector q (N12,) that closes the chain with the object frame at
    /// `object_pose`, a (4, 4) homogeneous world pose: each arm's `inverse_kinematics` for the
    /// tool pose object_pose · grasp_pose[i], so that both tools land on their grasp frames
    /// (closure error at most about 2·tol), every joint within its limits. `q_seed` (N12,)
    /// seeds both searches (default: each arm's neutral configuration); keyword arguments as
    /// for `Arm.inverse_kinematics`.
    ///
    /// Raises DynamicsError naming the first arm that cannot reach its grasp frame ("arm 1"
    /// or "arm 2", with its base and tip links) with the attributes of
    /// `Arm.inverse_kinematics`' error and `arm_index` (1 or 2); ValueError for an object
    /// pose that is not a rigid transform, a bad seed or bad options.
    #[pyo3(signature = (object_pose, q_seed=None, *, tol=chaindyn::kinematics::IkOptions::DEFAULT.tol, max_iterations=crate::convert::Count::of(chaindyn::kinematics::IkOptions::DEFAULT.max_iterations as i64), restarts=crate::convert::Count::of(chaindyn::kinematics::IkOptions::DEFAULT.restarts as i64)), text_signature = "($self, object_pose, q_seed=None, *, tol=1e-12, max_iterations=100, restarts=50)")]
    fn grasp<'py>(
        &mut self,
        py: Python<'py>,
        object_pose: &Bound<'py, PyAny>,
        q_seed: Option<&Bound<'py, PyAny>>,
        tol: f64,
        max_iterations: crate::convert::Count,
        restarts: crate::convert::Count,
    ) -> PyResult<Vec1<'py>> {
        let object_pose = crate::convert::pose(object_pose, "object_pose")?;
        let options = crate::ik::options(tol, &max_iterations, &restarts)?;
        let seed = match q_seed {
            Some(s) => Some(vector(s, "q_seed", self.model.dof())?),
            None => None,
        };
        let model = &self.model;
        let ws = self.grasp.get_or_insert_with(|| Box::new(chaindyn::closed_chain::GraspWorkspace::new(model)));
        let mut hook = crate::ik::Interrupt::new(py);
        let found = guard(py, || Ok::<_, PyErr>(model.grasp_cancellable(ws, &object_pose, seed.as_deref(), &options, &mut || hook.stop()).map(<[f64]>::to_vec)))?;
        let q = hook.result(found)?;
        checked_vector(py, "q", &q)
    }
}

// --- pickling ---------------------------------------------------------------------------

/// A held 2-D array as the core's dense matrix (its entries column-major).
fn dense_of(py: Python<'_>, a: &Arr2) -> Dense {
    let a = a.bind(py).readonly();
    let v = a.as_array();
    let (rows, cols) = v.dim();
    Dense::new(rows, cols, v.t().iter().copied().collect())
}

/// A held 1-D array's entries.
fn values(py: Python<'_>, a: &Arr1) -> Vec<f64> {
    a.bind(py).readonly().as_array().iter().copied().collect()
}

/// A core dense matrix (of checked shape) as a matrix.
fn to_matrix(d: &Dense) -> nalgebra::DMatrix<f64> {
    nalgebra::DMatrix::from_column_slice(d.rows, d.cols, &d.data)
}

/// A fixed-size matrix or vector of the column-major `v` (a ValueError naming the field of
/// `class` when the held array has another size).
fn fixed<R: nalgebra::DimName, Cc: nalgebra::DimName>(class: &str, what: &str, v: &[f64]) -> PyResult<nalgebra::OMatrix<f64, R, Cc>>
where
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<R, Cc>,
{
    if v.len() != R::DIM * Cc::DIM {
        return Err(PyValueError::new_err(format!("{class}: cannot pickle: '{what}' holds {} values, expected {}", v.len(), R::DIM * Cc::DIM)));
    }
    Ok(nalgebra::OMatrix::<f64, R, Cc>::from_column_slice(v))
}
