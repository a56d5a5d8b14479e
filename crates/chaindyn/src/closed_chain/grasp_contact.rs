//! What a grasp can transmit: contact models of a tool on the object, their wrench
//! constraints as linear rows, and the margin of a wrench against them (docs/theory.md §9).
//!
//! The closed-chain model welds each tool to the object: the arms may exert any wrench on
//! it. A real grasp is held by friction, so only some wrenches are admissible. Each model
//! here describes them in the **contact frame**: the tool frame of the grasp, its origin at
//! the centre of the contact and its z axis along the inward normal (into the object), so
//! that a positive `f_z` presses the tool onto the object. The wrench `w = [f; τ]` is the one
//! the tool exerts on the object, at the contact origin, in the contact frame.
//!
//! - [`GraspContact::Rigid`]: the weld, any wrench (no rows).
//! - [`GraspContact::Patch`]: a rectangular patch of side lengths `a` (along x) and `b`
//!   (along y) with Coulomb friction μ, linearised as a four-sided pyramid at each corner.
//!   Its admissible wrenches form the contact wrench cone, in the closed form of Caron, Pham and
//!   Nakamura, "Stability of surface contacts for humanoid robots: closed-form formulae of the
//!   contact wrench cone for rectangular support areas" (ICRA 2015): with half-lengths
//!   `X = a/2`, `Y = b/2`, sixteen rows
//!   - slip: `|f_x| ≤ μ f_z`, `|f_y| ≤ μ f_z`;
//!   - tilt (the centre of pressure inside the patch): `|τ_x| ≤ Y f_z`, `|τ_y| ≤ X f_z`;
//!   - yaw: `τ_min ≤ τ_z ≤ τ_max`, with
//!     `τ_min = −μ(X+Y) f_z + |Y f_x − μ τ_x| + |X f_y − μ τ_y|` and
//!     `τ_max = μ(X+Y) f_z − |Y f_x + μ τ_x| − |X f_y + μ τ_y|`, each absolute value
//!     opened into two rows (eight rows in all).
//!
//!   `f_z ≥ 0` follows from the slip rows.
//! - [`GraspContact::Point`]: a point contact with friction: the slip rows, and no moment
//!   (`|τ_x|, |τ_y|, |τ_z| ≤ ℓ f_z` with the lever [`POINT_LEVER`] `ℓ` = 1 µm, so that rounding
//!   noise in a moment that should vanish is not a violation).
//! - [`GraspContact::Suction`]: a suction cup: it may pull up to its pull-off force `F`
//!   (`f_z ≥ −F`), holds by friction on the preload (`|f_x|, |f_y| ≤ μ (f_z + F)`), and bears
//!   bending moments up to `M` (`|τ_x|, |τ_y| ≤ M`) and a torsion up to `T` (`|τ_z| ≤ T`).
//!
//! # Bounds
//!
//! The figures are positive and at most [`MAX_FIGURE`]; friction lies in
//! [[`MIN_FRICTION`], [`MAX_FRICTION`]], a patch's sides are at least [`MIN_PATCH_SIDE`] and a
//! cup's moment and torsion limits at least [`MIN_CUP_MOMENT`]. Beyond
//! those bounds the rows lose their numerical meaning (each constant says why), and the
//! constructors and [`GraspContact::check`] refuse them.
//!
//! # Margin
//!
//! Every row reads `slack = b − a·w ≥ 0` with a **capacity** `c(w) = c_z f_z + c_0` that
//! measures how much the row could carry: `μ f_z` for a slip row, `Y f_z` for a tilt row,
//! `μ(X+Y) f_z` for a yaw row, the limits `F`, `M`, `T` (and `μ(f_z + F)`) of the cup. The
//! row's normalised slack is `slack / c(w)`: 1 when the row carries nothing (a pure push),
//! 0 on the boundary, below 0 outside. The grasp's **margin** is the smallest normalised slack
//! of its rows, clipped below at −1, and the row it comes from says what binds: slip, tilt,
//! yaw or separation (on a tie, the row listed first above). A margin of at least `m` means that
//! every row holds with its capacity reduced by the fraction `m`, `a·w + m c(w) ≤ b`
//! ([`WrenchRows`]), which is linear in `w`; for the slip and tilt rows of a patch it is the
//! same as the wrench being admissible with μ and the patch shrunk by the factor `1 − m`.
//! A wrench that does not press (`f_z ≤ 0` for a patch or a point, `f_z ≤ −F` for a cup) has
//! margin −1 and separation binds.
//!
//! # At a state
//!
//! [`grasp_load`] (and [`RigidObject::grasp_loads`] for both grasps) turns the world wrench a
//! tool exerts on the object at the tool origin (a simulation record's `f1`, `f2`) into the
//! contact-frame wrench `w = [Rᵀ f; Rᵀ τ]`, `R` the tool frame's world rotation (the object's
//! pose composed with the grasp frame's placement), and gives its [`ContactMargin`], the
//! normal force `f_z` and the centre of pressure `(−τ_y / f_z, τ_x / f_z)` in the contact
//! frame (`[0, 0]` when `f_z ≤ 0`: no pressure, and the margin says separation). The normal
//! force and the centre of pressure are given for every model, rigid grasps included.

#[cfg(doc)]
use super::object::RigidObject;
use crate::closed_chain::GraspContactError;
use crate::model::NumberRule;
use crate::spatial::Vec6;
use nalgebra::Matrix3;

/// Most rows of a contact model ([`GraspContact::Patch`] has sixteen).
pub const MAX_ROWS: usize = 16;

/// The lever arm ℓ (m) of a point contact's moment rows `|τ_k| ≤ ℓ f_z`: a moment of
/// `POINT_LEVER · f_z` is where such a row's margin reaches 0.
pub const POINT_LEVER: f64 = 1e-6;

/// The smallest side length (m) of a [`GraspContact::Patch`]: twice [`POINT_LEVER`], so that
/// a patch's half-sides, the levers of its tilt rows `|τ_x| ≤ (b/2) f_z`, are never shorter
/// than the point contact's. A smaller patch is a point contact: its tilt and yaw capacities
/// `(b/2) f_z`, `μ (a+b)/2 f_z` fall to the rounding of the moments the plant realises (about
/// 1e-16 of the forces times the object's lever), so its margins would measure that rounding
/// (a 1e-12 m patch: the yaw rows "lost" at a third of the steps of a plan solved at 0.1).
pub const MIN_PATCH_SIDE: f64 = 2.0 * POINT_LEVER;

/// The smallest friction coefficient μ of a contact model. The slip rows' capacity `μ f_z`
/// must stay far above the rounding of the tangential force the plant realises, or a margin
/// measures that rounding; 1e-3 is below any pair of dry surfaces (PTFE on steel is about
/// 0.04) and keeps the capacity at the smallest pressing force the friction program plans
/// ([`crate::control::internal_force::MIN_PRELOAD`], 1 N) at 1e-3 N, nine orders of magnitude above
/// the rounding of a 100 N wrench.
pub const MIN_FRICTION: f64 = 1e-3;

/// The largest friction coefficient μ of a contact model. The patch's yaw rows carry μ on its
/// moment terms (`τ_z ≤ μ(X+Y) f_z − |Y f_x + μ τ_x| − …`): as μ grows they turn into the sum
/// of two tilt rows, the angle between them closes like 1/μ and the friction program's active
/// rows, scaled to unit norm, become nearly dependent, so that its solution loses about
/// log₁₀ μ digits (μ = 1e12: the tilt rows lost at 89 % of the steps of a plan solved at 0.1).
/// No pair of surfaces grips with μ above a few (rubber on dry concrete is about 1); 10 keeps
/// the program's conditioning within a factor 10 of μ = 1's.
pub const MAX_FRICTION: f64 = 10.0;

/// The smallest bending moment or torsion limit (N·m) of a [`GraspContact::Suction`]. Those
/// rows, `|τ| ≤ M`, do not grow with the preload: the friction program keeps them to its
/// solver's feasibility tolerance, 1e-11 N·m on a row of unit norm, which a limit `M` turns
/// into a margin error of `1e-11 / M`; at 1e-5 N·m that is 1e-6, a hundredth of the tolerance
/// to which plans are checked against the plant
/// ([`crate::control::internal_force::MARGIN_TOLERANCE`]). Below it (the fuzz test of the force
/// policy found cups of 1e-12 and 4e-6 N·m whose plans, solved, the plant missed) a cup that
/// bears no moment is modelled as such only up to rounding.
pub const MIN_CUP_MOMENT: f64 = 1e-5;

/// The largest figure of a contact model (m, N, N·m): the magnitude rule of the model loader
/// ([`crate::model::MAX_MAGNITUDE`]), so that the rows' products and norms stay finite.
pub const MAX_FIGURE: f64 = crate::model::MAX_MAGNITUDE;

/// How a tool holds the object (see the module notes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum GraspContact {
    /// A weld: any wrench (the default).
    #[default]
    Rigid,
    /// A rectangular patch with Coulomb friction.
    Patch {
        /// Side lengths `[a, b]` (m) along the contact frame's x and y.
        size: [f64; 2],
        /// Friction coefficient μ.
        friction: f64,
    },
    /// A point contact with Coulomb friction, transmitting no moment.
    Point {
        /// Friction coefficient μ.
        friction: f64,
    },
    /// A suction cup.
    Suction {
        /// Friction coefficient μ on the preload.
        friction: f64,
        /// Largest pull `F` (N) before the cup lets go.
        pull_off: f64,
        /// Largest bending moment `M` (N·m) about x or y.
        moment: f64,
        /// Largest torsion `T` (N·m) about z.
        torsion: f64,
    },
}

/// Which kind of constraint binds at a wrench (the row of the smallest normalised slack).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Binding {
    /// Nothing can bind (a rigid grasp).
    None,
    /// A friction row: the tool would slide.
    Slip,
    /// A centre-of-pressure or bending row: the tool would tip on the patch edge.
    Tilt,
    /// A torsion row: the tool would turn about the normal.
    Yaw,
    /// The normal force (or the cup's pull-off): the tool would lift off.
    Separation,
}

impl Binding {
    /// Every binding, in the order of their [`Self::index`].
    pub const ALL: [Binding; 5] = [Binding::None, Binding::Slip, Binding::Tilt, Binding::Yaw, Binding::Separation];

    /// The lower-case name (`"none"`, `"slip"`, `"tilt"`, `"yaw"`, `"separation"`).
    pub fn name(self) -> &'static str {
        match self {
            Binding::None => "none",
            Binding::Slip => "slip",
            Binding::Tilt => "tilt",
            Binding::Yaw => "yaw",
            Binding::Separation => "separation",
        }
    }

    /// The binding of a [`Self::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|b| b.name() == name)
    }

    /// A small code (0 to 4, the order of [`Self::ALL`]) for records.
    pub fn index(self) -> u8 {
        self as u8
    }
}

/// The margin of a wrench against a contact model and what binds (see the module notes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactMargin {
    /// The smallest normalised slack, in [−1, 1]; +∞ for a rigid grasp.
    pub margin: f64,
    /// The kind of row it comes from ([`Binding::None`] for a rigid grasp).
    pub binding: Binding,
}

/// A contact model's constraints as linear rows `a·w ≤ b` on the contact-frame wrench
/// `w = [f; τ]`, each with its capacity `c_z f_z + c_0` and its kind. Row `i` is admissible
/// with margin `m` when `a_i·w + m (c_z,i f_z + c_0,i) ≤ b_i`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WrenchRows {
    /// Number of rows in use.
    pub len: usize,
    /// The row vectors `a_i`.
    pub a: [[f64; 6]; MAX_ROWS],
    /// The bounds `b_i`.
    pub b: [f64; MAX_ROWS],
    /// The capacity's coefficient of `f_z`.
    pub cap_fz: [f64; MAX_ROWS],
    /// The capacity's constant part.
    pub cap_0: [f64; MAX_ROWS],
    /// What the row guards.
    pub kind: [Binding; MAX_ROWS],
}

impl WrenchRows {
    fn empty() -> Self {
        WrenchRows { len: 0, a: [[0.0; 6]; MAX_ROWS], b: [0.0; MAX_ROWS], cap_fz: [0.0; MAX_ROWS], cap_0: [0.0; MAX_ROWS], kind: [Binding::None; MAX_ROWS] }
    }

    fn push(&mut self, a: [f64; 6], b: f64, cap_fz: f64, cap_0: f64, kind: Binding) {
        let i = self.len;
        self.a[i] = a;
        self.b[i] = b;
        self.cap_fz[i] = cap_fz;
        self.cap_0[i] = cap_0;
        self.kind[i] = kind;
        self.len += 1;
    }

    /// `b_i − a_i·w` of row `i`.
    pub fn slack(&self, i: usize, w: &Vec6) -> f64 {
        let a = &self.a[i];
        self.b[i] - (0..6).map(|k| a[k] * w[k]).sum::<f64>()
    }

    /// The capacity `c_z,i f_z + c_0,i` of row `i` at `w`.
    pub fn capacity(&self, i: usize, w: &Vec6) -> f64 {
        self.cap_fz[i] * w[2] + self.cap_0[i]
    }
}

/// The first rule of every figure of a contact model: a finite number > 0
/// ([`NumberRule::NotFinite`], [`NumberRule::NotPositive`]); its range is the model's (the
/// constructors, [`GraspContact::check`]). A front end that checks each figure as it reads it
/// takes this rule.
pub fn check_figure(value: f64) -> Result<f64, NumberRule> {
    if !value.is_finite() {
        Err(NumberRule::NotFinite)
    } else if !(value > 0.0) {
        Err(NumberRule::NotPositive)
    } else {
        Ok(value)
    }
}

fn positive(what: &'static str, value: f64) -> Result<f64, GraspContactError> {
    check_figure(value).map_err(|rule| GraspContactError { what, value, rule })?;
    if value > MAX_FIGURE {
        return Err(GraspContactError { what, value, rule: NumberRule::TooLarge { limit: MAX_FIGURE } });
    }
    Ok(value)
}

/// A friction coefficient in [[`MIN_FRICTION`], [`MAX_FRICTION`]].
fn friction(value: f64) -> Result<f64, GraspContactError> {
    let what = "friction";
    positive(what, value)?;
    if value < MIN_FRICTION {
        return Err(GraspContactError { what, value, rule: NumberRule::BelowMinimum { min: MIN_FRICTION } });
    }
    if value > MAX_FRICTION {
        return Err(GraspContactError { what, value, rule: NumberRule::AboveMaximum { max: MAX_FRICTION } });
    }
    Ok(value)
}

/// A cup's moment or torsion limit of at least [`MIN_CUP_MOMENT`].
fn cup_moment(what: &'static str, value: f64) -> Result<f64, GraspContactError> {
    positive(what, value)?;
    if value < MIN_CUP_MOMENT {
        return Err(GraspContactError { what, value, rule: NumberRule::BelowMinimum { min: MIN_CUP_MOMENT } });
    }
    Ok(value)
}

/// A patch side of at least [`MIN_PATCH_SIDE`].
fn side(what: &'static str, value: f64) -> Result<f64, GraspContactError> {
    positive(what, value)?;
    if value < MIN_PATCH_SIDE {
        return Err(GraspContactError { what, value, rule: NumberRule::BelowMinimum { min: MIN_PATCH_SIDE } });
    }
    Ok(value)
}

impl GraspContact {
    /// A patch of side lengths `size = [a, b]` (m, in [[`MIN_PATCH_SIDE`], [`MAX_FIGURE`]])
    /// with friction `friction` (in [[`MIN_FRICTION`], [`MAX_FRICTION`]]).
    pub fn patch(size: [f64; 2], friction: f64) -> Result<Self, GraspContactError> {
        side("patch size a", size[0])?;
        side("patch size b", size[1])?;
        self::friction(friction)?;
        Ok(GraspContact::Patch { size, friction })
    }

    /// A point contact with friction `friction` (in [[`MIN_FRICTION`], [`MAX_FRICTION`]]).
    pub fn point(friction: f64) -> Result<Self, GraspContactError> {
        self::friction(friction)?;
        Ok(GraspContact::Point { friction })
    }

    /// A suction cup: friction μ (in [[`MIN_FRICTION`], [`MAX_FRICTION`]]), pull-off force (N,
    /// > 0), bending moment and torsion limits (N·m, at least [`MIN_CUP_MOMENT`]), each at most
    /// [`MAX_FIGURE`].
    pub fn suction(friction: f64, pull_off: f64, moment: f64, torsion: f64) -> Result<Self, GraspContactError> {
        self::friction(friction)?;
        positive("pull-off force", pull_off)?;
        cup_moment("moment limit", moment)?;
        cup_moment("torsion limit", torsion)?;
        Ok(GraspContact::Suction { friction, pull_off, moment, torsion })
    }

    /// Check the figures of a model built by hand (the constructors above check theirs).
    pub fn check(&self) -> Result<(), GraspContactError> {
        match *self {
            GraspContact::Rigid => Ok(()),
            GraspContact::Patch { size, friction } => Self::patch(size, friction).map(|_| ()),
            GraspContact::Point { friction } => Self::point(friction).map(|_| ()),
            GraspContact::Suction { friction, pull_off, moment, torsion } => Self::suction(friction, pull_off, moment, torsion).map(|_| ()),
        }
    }

    /// The model's name: `"rigid"`, `"patch"`, `"point"` or `"suction"`.
    pub fn name(&self) -> &'static str {
        match self {
            GraspContact::Rigid => "rigid",
            GraspContact::Patch { .. } => "patch",
            GraspContact::Point { .. } => "point",
            GraspContact::Suction { .. } => "suction",
        }
    }

    /// The names of the models, in the order of [`Self::name`].
    pub const NAMES: [&'static str; 4] = ["rigid", "patch", "point", "suction"];

    /// The names of each model's figures (its fields, a front end's keys), in the order of
    /// [`Self::NAMES`]: none for a rigid grasp, `size` and `friction` for a patch, `friction`
    /// for a point, `friction`, `pull_off`, `moment` and `torsion` for a suction cup.
    pub const FIGURES: [&'static [&'static str]; 4] = [&[], &["size", "friction"], &["friction"], &["friction", "pull_off", "moment", "torsion"]];

    /// The figures of the model named `kind` ([`Self::FIGURES`]), or `None` for a name that is
    /// not one of [`Self::NAMES`].
    pub fn figures(kind: &str) -> Option<&'static [&'static str]> {
        Self::NAMES.iter().position(|n| *n == kind).map(|i| Self::FIGURES[i])
    }

    /// The model's rows (none for [`GraspContact::Rigid`]).
    pub fn rows(&self) -> WrenchRows {
        let mut r = WrenchRows::empty();
        let e = |k: usize, s: f64| {
            let mut a = [0.0; 6];
            a[k] = s;
            a
        };
        match *self {
            GraspContact::Rigid => {}
            GraspContact::Patch { size, friction: mu } => {
                let (x, y) = (0.5 * size[0], 0.5 * size[1]);
                for s in [1.0, -1.0] {
                    r.push([s, 0.0, -mu, 0.0, 0.0, 0.0], 0.0, mu, 0.0, Binding::Slip);
                    r.push([0.0, s, -mu, 0.0, 0.0, 0.0], 0.0, mu, 0.0, Binding::Slip);
                }
                for s in [1.0, -1.0] {
                    r.push([0.0, 0.0, -y, s, 0.0, 0.0], 0.0, y, 0.0, Binding::Tilt);
                    r.push([0.0, 0.0, -x, 0.0, s, 0.0], 0.0, x, 0.0, Binding::Tilt);
                }
                let c = mu * (x + y);
                for s1 in [1.0, -1.0] {
                    for s2 in [1.0, -1.0] {
                        // τ_min ≤ τ_z: −τ_z − μ(X+Y) f_z + s1 (Y f_x − μ τ_x) + s2 (X f_y − μ τ_y) ≤ 0.
                        r.push([s1 * y, s2 * x, -c, -s1 * mu, -s2 * mu, -1.0], 0.0, c, 0.0, Binding::Yaw);
                        // τ_z ≤ τ_max: τ_z − μ(X+Y) f_z + s1 (Y f_x + μ τ_x) + s2 (X f_y + μ τ_y) ≤ 0.
                        r.push([s1 * y, s2 * x, -c, s1 * mu, s2 * mu, 1.0], 0.0, c, 0.0, Binding::Yaw);
                    }
                }
            }
            GraspContact::Point { friction: mu } => {
                for s in [1.0, -1.0] {
                    r.push([s, 0.0, -mu, 0.0, 0.0, 0.0], 0.0, mu, 0.0, Binding::Slip);
                    r.push([0.0, s, -mu, 0.0, 0.0, 0.0], 0.0, mu, 0.0, Binding::Slip);
                }
                // |τ_k| ≤ POINT_LEVER · f_z: no moment, up to rounding.
                let l = POINT_LEVER;
                for s in [1.0, -1.0] {
                    r.push([0.0, 0.0, -l, s, 0.0, 0.0], 0.0, l, 0.0, Binding::Tilt);
                    r.push([0.0, 0.0, -l, 0.0, s, 0.0], 0.0, l, 0.0, Binding::Tilt);
                    r.push([0.0, 0.0, -l, 0.0, 0.0, s], 0.0, l, 0.0, Binding::Yaw);
                }
            }
            GraspContact::Suction { friction: mu, pull_off, moment, torsion } => {
                r.push(e(2, -1.0), pull_off, 0.0, pull_off, Binding::Separation);
                for s in [1.0, -1.0] {
                    r.push([s, 0.0, -mu, 0.0, 0.0, 0.0], mu * pull_off, mu, mu * pull_off, Binding::Slip);
                    r.push([0.0, s, -mu, 0.0, 0.0, 0.0], mu * pull_off, mu, mu * pull_off, Binding::Slip);
                }
                for s in [1.0, -1.0] {
                    r.push(e(3, s), moment, 0.0, moment, Binding::Tilt);
                    r.push(e(4, s), moment, 0.0, moment, Binding::Tilt);
                    r.push(e(5, s), torsion, 0.0, torsion, Binding::Yaw);
                }
            }
        }
        r
    }

    /// The margin of the contact-frame wrench `w` and what binds (see the module notes).
    /// Allocates nothing.
    pub fn margin(&self, w: &Vec6) -> ContactMargin {
        let pressing = match *self {
            GraspContact::Rigid => return ContactMargin { margin: f64::INFINITY, binding: Binding::None },
            GraspContact::Patch { .. } | GraspContact::Point { .. } => w[2] > 0.0,
            GraspContact::Suction { pull_off, .. } => w[2] + pull_off > 0.0,
        };
        if !pressing || !w.iter().all(|v| v.is_finite()) {
            return ContactMargin { margin: -1.0, binding: Binding::Separation };
        }
        let rows = self.rows();
        let mut best = ContactMargin { margin: f64::INFINITY, binding: Binding::None };
        for i in 0..rows.len {
            // Every capacity is positive here: f_z > 0 (or f_z + F > 0 for the cup).
            let m = rows.slack(i, w) / rows.capacity(i, w);
            if m < best.margin {
                best = ContactMargin { margin: m, binding: rows.kind[i] };
            }
        }
        best.margin = best.margin.max(-1.0);
        best
    }
}

/// What a grasp transmits at one state (the module notes, "At a state").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspLoad {
    /// The contact-frame wrench `w = [Rᵀ f; Rᵀ τ]` the tool exerts on the object.
    pub wrench: Vec6,
    /// Its margin against the grasp's model and what binds.
    pub margin: ContactMargin,
    /// The normal force `f_z = w[2]` (N; positive presses the tool onto the object).
    pub normal: f64,
    /// The centre of pressure `[x, y] = [−τ_y / f_z, τ_x / f_z]` (m, contact frame); `[0, 0]`
    /// when `f_z ≤ 0`.
    pub cop: [f64; 2],
}

/// The [`GraspLoad`] of `contact` for the world wrench `f = [f; τ]` the tool exerts on the
/// object at the tool origin, `tool_rotation` the tool frame's world rotation. Allocates
/// nothing.
pub fn grasp_load(contact: &GraspContact, tool_rotation: &Matrix3<f64>, f: &Vec6) -> GraspLoad {
    let rt = tool_rotation.transpose();
    let force = rt * f.fixed_rows::<3>(0);
    let torque = rt * f.fixed_rows::<3>(3);
    let wrench = Vec6::new(force.x, force.y, force.z, torque.x, torque.y, torque.z);
    let fz = wrench[2];
    let cop = if fz > 0.0 { [-wrench[4] / fz, wrench[3] / fz] } else { [0.0, 0.0] };
    GraspLoad { wrench, margin: contact.margin(&wrench), normal: fz, cop }
}

#[cfg(test)]
mod figure_tests {
    use super::GraspContact;

    #[test]
    fn each_model_names_its_own_fields() {
        let models = [
            GraspContact::Rigid,
            GraspContact::Patch { size: [0.1, 0.1], friction: 0.5 },
            GraspContact::Point { friction: 0.5 },
            GraspContact::Suction { friction: 0.5, pull_off: 10.0, moment: 1.0, torsion: 1.0 },
        ];
        for m in models {
            // The Debug text lists the fields by name, in declaration order.
            let debug = format!("{m:?}");
            let fields: Vec<&str> = debug.split(['{', ',']).skip(1).filter(|f| f.contains(':')).filter_map(|f| f.split(':').next()).map(str::trim).collect();
            assert_eq!(GraspContact::figures(m.name()), Some(fields.as_slice()), "{debug}");
        }
        assert_eq!(GraspContact::figures("weld"), None);
    }
}
