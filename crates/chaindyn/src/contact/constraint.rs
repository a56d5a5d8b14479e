//! Contact types: the motion freedoms `Sᶜ`, the constraint basis `T₂`, `Ṡᶜ α` and the
//! position-level constraint error (Featherstone §4, eqs. (3)–(4)).
//!
//! **Frames and points.** A contact frame C is fixed in the environment's contact body: its
//! origin lies on the surface and its z-axis `n` is the surface's outward normal (pointing from
//! the environment towards the robot); `t₁, t₂` are its x- and y-axes. The contact point P is
//! the robot body's reference point (the arm's tool origin, or the end effector's origin),
//! fixed in the **robot** body and kept on the surface. All 6-vectors are spatial,
//! world-aligned at P, `[linear; angular]`.
//!
//! | kind | d | `Sᶜ` (motion freedoms) | `T₂` (constraint wrenches) |
//! | --- | --- | --- | --- |
//! | point (frictionless) | 1 | `[t₁;0] [t₂;0] [0;t₁] [0;t₂] [0;n]` | `[−n;0]` |
//! | flat face on plane | 3 | `[t₁;0] [t₂;0] [0;n]` | `[−n;0] [0;t₁] [0;t₂]` |
//! | custom | d | user's, orthonormalised, in C's axes | user's or [`reciprocal_complement`] in C's axes |
//!
//! With `fᶜ = T₂ f₂ᶜ` the wrench the robot exerts on the environment, `f₂ᶜ[0]` is the normal
//! pressing force for the point and face contacts (≥ 0 while the unilateral contact holds) and
//! `f₂ᶜ[1..3]` of the face are the moments about `t₁, t₂` at P that the robot exerts on the
//! environment. `Sᶜ` has orthonormal columns, so `α = Sᶜᵀ (vʳ − vᵉ)`.
//!
//! **`Ṡᶜ α` (the moving reference point).** The columns of `Sᶜ` have fixed components in the
//! environment body's axes, but their reference point is P, which moves with the robot body.
//! A motion vector fixed in a body moving with twist `vᵉ` changes at the rate `vᵉ ×ₘ s`
//! (spatial, fixed frame); moving its reference point at the velocity `u = ṗ_P − ṗᵉ(P)`
//! relative to the environment's material point at P adds `[u × s_ang; 0]`. With
//! `vʳ − vᵉ = Sᶜ α` (so `u = (vʳ − vᵉ)_lin`):
//!
//! `Ṡᶜ α = vᵉ ×ₘ (Sᶜ α) + [u × (Sᶜ α)_ang; 0]`.
//!
//! For the face contact `T₂ᵀ` of the second term vanishes (`u ⟂ n`, `(Sᶜα)_ang ∥ n`), so
//! the paper's `Ṡᶜ = (vᵉ×) Sᶜ` is exact; for a point sliding while rolling it is not, and the
//! second term is needed (checked by finite differences of `nᵀ(p − p_C)` in the tests).

use super::change_of_basis::reciprocal_complement;
use super::subspace::Subspace;
use crate::contact::ContactError;
use crate::spatial::{ang, cross_motion, lin, log3, skew, vec6, Vec6, SE3};
use nalgebra::{Matrix3, Matrix6, Vector3};

/// Which relative motions the contact allows.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ContactKind {
    /// Frictionless point contact: a point of the robot body on a plane of the environment
    /// body (d = 1).
    Point,
    /// A flat face of the robot body on a plane of the environment body (d = 3).
    Face,
    /// User-given freedoms `sc` (6 × k, in the contact frame's axes at P) and optionally the
    /// constraint basis `t2` (6 × (6 − k)); `unilateral`: the index of the `f₂ᶜ` coordinate
    /// that must stay ≥ 0, if the contact is unilateral. Position-level constraint (and
    /// projection) only with a [reference](Contact::with_reference).
    Custom {
        /// The freedoms `Sᶜ`.
        sc: Subspace,
        /// The constraint basis `T₂`; `None` takes the fixed rule.
        t2: Option<Subspace>,
        /// The unilateral coordinate, if any.
        unilateral: Option<usize>,
    },
}

impl ContactKind {
    /// The names [`from_name`](Self::from_name) accepts (the kinds that need no data), in the
    /// order error messages list them.
    pub const NAMES: &'static [&'static str] = &["point", "face"];

    /// The name front ends use: `"point"`, `"face"` or `"custom"`.
    pub fn name(&self) -> &'static str {
        match self {
            ContactKind::Point => "point",
            ContactKind::Face => "face",
            ContactKind::Custom { .. } => "custom",
        }
    }

    /// The kind of that [`name`](Self::name), for the kinds that need no data (a custom
    /// contact needs its subspaces, so `"custom"` gives `None`).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "point" => Some(ContactKind::Point),
            "face" => Some(ContactKind::Face),
            _ => None,
        }
    }

    /// [`from_name`](Self::from_name), or an error listing [`NAMES`](Self::NAMES).
    pub fn parse(name: &str) -> Result<Self, crate::names::UnknownName> {
        Self::from_name(name).ok_or_else(|| crate::names::UnknownName::new(Self::NAMES, name))
    }
}

/// A contact: its kind and the pose of the contact frame C in the environment's contact body.
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    kind: ContactKind,
    surface: SE3,
    /// `Sᶜ` and `T₂` in C's axes.
    sc_local: Subspace,
    t2_local: Subspace,
    unilateral: Option<usize>,
    /// Face contact: half-extents of the robot's face along its x- and y-axes (None: unbounded).
    face_extent: Option<[f64; 2]>,
    /// Custom contact: the robot body's pose in C at which the position error is zero.
    reference: Option<SE3>,
}

/// Whether the unilateral contact holds at one instant ([`Contact::unilateral_state`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum UnilateralState {
    /// Bilateral contact, or the unilateral condition holds.
    #[default]
    Holds,
    /// The normal force `f₂ᶜ[i]` is negative: the robot would have to pull.
    Pulls {
        /// The negative force coordinate (N).
        force: f64,
    },
    /// Face contact: the centre of pressure `cop` (face axes, m) lies outside the face.
    Tips {
        /// `(x, y)` in the face's axes (m).
        cop: [f64; 2],
    },
}

/// The contact's geometry at one instant, world-aligned at P.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactGeometry {
    /// World pose of the contact frame C.
    pub frame: SE3,
    /// `Sᶜ` (6 × (6 − d)) and `T₂` (6 × d), world axes at P.
    pub sc: Subspace,
    /// `T₂`.
    pub t2: Subspace,
}

impl ContactGeometry {
    /// The outward surface normal `n` (world).
    pub fn normal(&self) -> Vector3<f64> {
        self.frame.rotation.column(2).into_owned()
    }
}

fn orthonormalise(s: &Subspace) -> Result<Subspace, ContactError> {
    let mut m = *s.padded();
    for j in 0..s.cols() {
        for i in 0..j {
            let c = m.column(i).into_owned();
            let p = c.dot(&m.column(j));
            let mut col = m.column_mut(j);
            col -= c * p;
        }
        let nrm = m.column(j).norm();
        if !(nrm > 1e-9 * s.padded().column(j).norm().max(f64::MIN_POSITIVE)) {
            return Err(ContactError::SubspaceRankDeficient { what: "Sᶜ", index: j });
        }
        let mut col = m.column_mut(j);
        col /= nrm;
    }
    Ok(Subspace::from_leading_columns(&m, s.cols()))
}

impl Contact {
    /// A contact of the given kind with contact frame `surface` (pose in the environment's
    /// contact body). A custom `Sᶜ` is orthonormalised (Gram–Schmidt, column order kept: this
    /// changes only the coordinates `α`); its `T₂` is checked or made by the fixed rule, in C's
    /// axes, so that `u_f` means the same coordinates whatever C's pose. Allocates.
    pub fn new(kind: ContactKind, surface: SE3) -> Result<Self, ContactError> {
        let (tx, ty, tz) = (Vector3::x(), Vector3::y(), Vector3::z());
        let z = Vector3::zeros();
        let (sc_local, t2_local, unilateral) = match &kind {
            ContactKind::Point => (
                Subspace::from_columns(&[vec6(&tx, &z), vec6(&ty, &z), vec6(&z, &tx), vec6(&z, &ty), vec6(&z, &tz)]),
                Subspace::from_columns(&[vec6(&-tz, &z)]),
                Some(0),
            ),
            ContactKind::Face => (
                Subspace::from_columns(&[vec6(&tx, &z), vec6(&ty, &z), vec6(&z, &tz)]),
                Subspace::from_columns(&[vec6(&-tz, &z), vec6(&z, &tx), vec6(&z, &ty)]),
                Some(0),
            ),
            ContactKind::Custom { sc, t2, unilateral } => {
                let sc = orthonormalise(sc)?;
                let t2 = match t2 {
                    Some(t2) => {
                        // Reuse the change of basis's checks with Φ = 1.
                        super::ChangeOfBasis::from(&Matrix6::identity(), &sc, Some(t2))?;
                        *t2
                    }
                    None => reciprocal_complement(&sc)?,
                };
                if let Some(i) = unilateral {
                    if *i >= t2.cols() {
                        return Err(ContactError::BadUnilateralIndex { index: *i, d: t2.cols() });
                    }
                }
                (sc, t2, *unilateral)
            }
        };
        Ok(Self { kind, surface, sc_local, t2_local, unilateral, face_extent: None, reference: None })
    }

    /// The same face contact with a rectangular face of half-extents `half` (along the robot
    /// face's x- and y-axes, centred on P): it then tips over when the centre of pressure leaves
    /// the face ([`Contact::unilateral_state`]). Error for other kinds or non-positive sizes.
    pub fn with_face_extent(mut self, half: [f64; 2]) -> Result<Self, ContactError> {
        if self.kind != ContactKind::Face {
            return Err(ContactError::WrongContactKind { what: "a face extent", expected: "face" });
        }
        if !half.iter().all(|h| h.is_finite() && *h > 0.0) {
            return Err(ContactError::BadFaceExtent { x: half[0], y: half[1] });
        }
        self.face_extent = Some(half);
        Ok(self)
    }
    /// The face's half-extents, if given.
    pub fn face_extent(&self) -> Option<[f64; 2]> {
        self.face_extent
    }

    /// The same custom contact with a position-level constraint: `reference` is the robot
    /// body's pose in the contact frame C at which the constraint error is zero (see
    /// [`Contact::position_error`]). Error for other kinds.
    pub fn with_reference(mut self, reference: SE3) -> Result<Self, ContactError> {
        if !matches!(self.kind, ContactKind::Custom { .. }) {
            return Err(ContactError::WrongContactKind { what: "a position reference", expected: "custom" });
        }
        self.reference = Some(reference);
        Ok(self)
    }
    /// The custom contact's position reference, if given.
    pub fn reference(&self) -> Option<&SE3> {
        self.reference.as_ref()
    }

    /// The unilateral condition at `f₂ᶜ` (first d entries) for the robot body's rotation
    /// `tool` (world): the normal force must be ≥ 0, and for a face with an extent the centre
    /// of pressure must lie on the face. The robot's wrench on the environment is `−N n` with
    /// moments `m₁ t₁ + m₂ t₂` at P (`N = f₂ᶜ[0]`, `mᵢ = f₂ᶜ[i]`), i.e. `−N n` acting at
    /// `P + r` with `r = (m₂ t₁ − m₁ t₂) / N`; its components along the face's axes `x, y`
    /// must satisfy `|r_x| ≤ h_x`, `|r_y| ≤ h_y`. Allocates nothing.
    pub fn unilateral_state(&self, geom: &ContactGeometry, f2c: &Vec6, tool: &nalgebra::Matrix3<f64>) -> UnilateralState {
        let Some(i) = self.unilateral else { return UnilateralState::Holds };
        let force = f2c[i];
        if force < 0.0 {
            return UnilateralState::Pulls { force };
        }
        if let Some([hx, hy]) = self.face_extent {
            let (t1, t2) = (geom.frame.rotation.column(0).into_owned(), geom.frame.rotation.column(1).into_owned());
            let moment_arm = t1 * f2c[2] - t2 * f2c[1];
            let (rx, ry) = (tool.column(0).dot(&moment_arm), tool.column(1).dot(&moment_arm));
            // |r| ≤ h ⇔ |N r| ≤ N h (N ≥ 0): no division by a vanishing normal force.
            if rx.abs() > hx * force || ry.abs() > hy * force {
                let cop = if force > 0.0 { [rx / force, ry / force] } else { [f64::INFINITY * rx.signum(), f64::INFINITY * ry.signum()] };
                return UnilateralState::Tips { cop };
            }
        }
        UnilateralState::Holds
    }

    /// The kind of contact.
    pub fn kind(&self) -> &ContactKind {
        &self.kind
    }
    /// Pose of the contact frame in the environment's contact body.
    pub fn surface(&self) -> &SE3 {
        &self.surface
    }
    /// Number of constraints d.
    pub fn d(&self) -> usize {
        self.t2_local.cols()
    }
    /// Index of the `f₂ᶜ` coordinate that must stay ≥ 0 (None: bilateral).
    pub fn unilateral_index(&self) -> Option<usize> {
        self.unilateral
    }

    /// `Sᶜ`, `T₂` and the contact frame in the world, given the world pose of the
    /// environment's contact body. Allocates nothing.
    pub fn geometry(&self, body_pose: &SE3) -> ContactGeometry {
        let frame = *body_pose * self.surface;
        ContactGeometry { frame, sc: self.sc_local.rotated(&frame.rotation), t2: self.t2_local.rotated(&frame.rotation) }
    }

    /// `Ṡᶜ α` from the two bodies' twists at P (see the module notes):
    /// `vᵉ ×ₘ (Sᶜ α) + [u × (Sᶜ α)_ang; 0]`, `α = Sᶜᵀ (vʳ − vᵉ)`, `u = (vʳ − vᵉ)_lin`.
    /// Allocates nothing.
    pub fn sdot_alpha(&self, geom: &ContactGeometry, v_r: &Vec6, v_e: &Vec6) -> Vec6 {
        let dv = v_r - v_e;
        let s = geom.sc.padded();
        let w = s * (s.tr_mul(&dv)); // Sᶜ α
        cross_motion(v_e, &w) + vec6(&lin(&dv).cross(&ang(&w)), &Vector3::zeros())
    }

    /// Position-level constraint error `c` (d entries, first d of the result), zero on the
    /// contact: `c = T₂ᵀ [p − p_C; θ]` with `p` the robot's contact point, `p_C` C's origin and
    /// `θ = (−n) × z_tool` (the tilt of the robot's face normal `z_tool` away from `−n`; only
    /// its components along `t₁, t₂` enter, for the face).
    ///
    /// Custom contacts with a [reference](Contact::with_reference) `X_ref` (robot pose in C):
    /// `c = T₂ᵀ [p − p_ref; log(R R_refᵀ)]`, `(R_ref, p_ref)` = world pose of `C ∘ X_ref`. It
    /// vanishes along finite motions within the freedoms when they are translations and
    /// rotations about axes through P (to first order otherwise); `None` without a reference.
    /// Allocates nothing.
    pub fn position_error(&self, geom: &ContactGeometry, tool: &SE3) -> Option<Vec6> {
        let delta = match (&self.kind, &self.reference) {
            (ContactKind::Custom { .. }, None) => return None,
            (ContactKind::Custom { .. }, Some(x_ref)) => {
                let r = geom.frame * *x_ref;
                vec6(&(tool.translation - r.translation), &log3(&(tool.rotation * r.rotation.transpose())))
            }
            _ => {
                let n = geom.normal();
                vec6(&(tool.translation - geom.frame.translation), &(-n).cross(&tool.rotation.column(2).into_owned()))
            }
        };
        Some(geom.t2.padded().tr_mul(&delta))
    }

    /// `M` in `ċ = T₂ᵀ [ṗ; M ω]` (the rate of the rotational part of the position error) as
    /// the Newton projection uses it: the identity for point and face contacts (exact on the
    /// contact, where `(−n) × z_tool = 0`), and the inverse left Jacobian of SO(3) at
    /// `θ = log(R R_refᵀ)` for custom contacts, `J_l⁻¹(θ) = 1 − ½ S(θ) + (1/θ² − (1 + cos θ) /
    /// (2 θ sin θ)) S(θ)²`, exact everywhere. Allocates nothing.
    pub fn rotation_error_rate(&self, geom: &ContactGeometry, tool: &SE3) -> Matrix3<f64> {
        let (ContactKind::Custom { .. }, Some(x_ref)) = (&self.kind, &self.reference) else { return Matrix3::identity() };
        let r = geom.frame * *x_ref;
        let th = log3(&(tool.rotation * r.rotation.transpose()));
        let a = th.norm();
        let s = skew(&th);
        let k = if a < 1e-4 { 1.0 / 12.0 + a * a / 720.0 } else { 1.0 / (a * a) - (1.0 + a.cos()) / (2.0 * a * a.sin()) };
        Matrix3::identity() - s * 0.5 + s * s * k
    }
}
