//! The internal wrench ε in physical terms (docs/theory.md §3, "reading ε").
//!
//! ε (6(k − 1)) is stored in the star basis: `ε_j = L_j f_j − c_j Y` for j = 2…k, arm 1
//! balancing them all. Two physical readings are given here, both from the grasp points of
//! the last evaluation (`data.r`, `data.l`):
//!
//! - [`internal_grasp_wrenches`]: each grasp's internal wrench `w_i = L_i⁻¹ E_i ε`, what arm
//!   i's tool exerts on the object (world, at the tool origin) beyond its share `c_i` of the
//!   object wrench: `f_i = L_i⁻¹ c_i Y + w_i`. They balance, `Σ_i L_i w_i = 0`, and
//!   [`eps_from_internal_grasp_wrenches`] is the inverse map (ε_j = L_j w_j).
//! - [`pair_tensions`]: the tensions along the lines between grasp points (the virtual
//!   linkage's, Williams & Khatib 1993) that best reproduce the internal grasp forces, with
//!   what they leave: a pure squeeze or stretch of the object between its grasps has no
//!   residual and its tensions are recovered exactly (k = 3, or k = 4 grasps not in a plane).
//!
//! And two ways to state a squeeze and get its ε, for the controller's references: a force per
//! grasp towards the object's centre ([`squeeze_towards_centre`], which must balance), or a
//! tension per pair of grasps ([`eps_from_pair_tensions`], which always does).

use super::model::{DualArmData, DualArmModel};
use crate::spatial::{ang, lin, vec6, Vec6};
use nalgebra::{DMatrix, DVector, Vector3};

/// The internal wrench of grasp `i` (0-based) for the star-basis `eps`: `E_i ε`, at the
/// object's centre of mass (arm 1: `−Σ_j ε_j`; arm j ≥ 2: `ε_j`).
fn star_block(eps: &[f64], i: usize) -> Vec6 {
    if i == 0 {
        let mut s = Vec6::zeros();
        for b in eps.chunks_exact(6) {
            s += Vec6::from_column_slice(b);
        }
        -s
    } else {
        Vec6::from_column_slice(&eps[6 * (i - 1)..6 * i])
    }
}

/// Each grasp's internal wrench `w_i = L_i⁻¹ E_i ε` (world, at tool i's origin) into `out`
/// (k entries), for the star-basis `eps` (6(k − 1)) and the grasp points of the last
/// evaluation in `data`. Allocates nothing.
///
/// # Panics
/// If `eps` does not have 6(k − 1) entries or `out` k.
pub fn internal_grasp_wrenches(model: &DualArmModel, data: &DualArmData, eps: &[f64], out: &mut [Vec6]) {
    let k = model.arm_count();
    assert_eq!(eps.len(), model.constraint_dim(), "internal_grasp_wrenches: eps has 6(k − 1) entries");
    assert_eq!(out.len(), k, "internal_grasp_wrenches: one wrench per grasp");
    for (i, o) in out.iter_mut().enumerate() {
        let w = star_block(eps, i);
        // L⁻¹ [f; n] = [f; n − r × f].
        *o = vec6(&lin(&w), &(ang(&w) - data.r[i].cross(&lin(&w))));
    }
}

/// The star-basis ε of internal grasp wrenches `w` (k, world, at each tool's origin):
/// `ε_j = L_j w_j` for j = 2…k, into `eps` (6(k − 1)). The inverse of
/// [`internal_grasp_wrenches`] for wrenches that balance (`Σ_i L_i w_i = 0`); arm 1's is
/// implied by the others. Allocates nothing.
///
/// # Panics
/// If `w` does not have k entries or `eps` 6(k − 1).
pub fn eps_from_internal_grasp_wrenches(model: &DualArmModel, data: &DualArmData, w: &[Vec6], eps: &mut [f64]) {
    assert_eq!(w.len(), model.arm_count(), "eps_from_internal_grasp_wrenches: one wrench per grasp");
    assert_eq!(eps.len(), model.constraint_dim(), "eps_from_internal_grasp_wrenches: eps has 6(k − 1) entries");
    for j in 1..w.len() {
        let l = data.l[j] * w[j];
        eps[6 * (j - 1)..6 * j].copy_from_slice(l.as_slice());
    }
}

/// The tension along the line between two grasp points ([`pair_tensions`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairTension {
    /// The first grasp (0-based).
    pub i: usize,
    /// The second grasp (0-based, above `i`).
    pub j: usize,
    /// The tension (N): > 0 stretches the object between the two grasps (each tool pulls its
    /// grasp point away from the other), < 0 squeezes it.
    pub tension: f64,
}

/// The tensions along the lines between every pair of grasp points (k(k − 1)/2 of them, in
/// the order (1, 2), (1, 3), …, (2, 3), …) that reproduce the linear parts of the internal
/// grasp wrenches `w` ([`internal_grasp_wrenches`]) best in the least-squares sense, and the
/// largest force (N) they leave unexplained: the internal grasp forces are
/// `Σ_pairs t_ij (±u_ij) + residual`, `u_ij` the unit vector from grasp point i to j. The
/// moments of `w` (and a residual) are what the grasps hold beyond the tensions. Pairs of
/// coincident grasp points get no tension. Allocates the result.
pub fn pair_tensions(model: &DualArmModel, data: &DualArmData, w: &[Vec6]) -> (Vec<PairTension>, f64) {
    let k = model.arm_count();
    assert_eq!(w.len(), k, "pair_tensions: one wrench per grasp");
    let pairs: Vec<(usize, usize)> = (0..k).flat_map(|i| (i + 1..k).map(move |j| (i, j))).collect();
    let mut a = DMatrix::zeros(3 * k, pairs.len());
    for (col, &(i, j)) in pairs.iter().enumerate() {
        let d: Vector3<f64> = data.r[j] - data.r[i];
        let len = d.norm();
        if !(len > 1e-12) {
            continue;
        }
        let u = d / len;
        for c in 0..3 {
            a[(3 * i + c, col)] = -u[c];
            a[(3 * j + c, col)] = u[c];
        }
    }
    let mut b = DVector::zeros(3 * k);
    for (i, wi) in w.iter().enumerate() {
        b.rows_mut(3 * i, 3).copy_from(&lin(wi));
    }
    let svd = a.clone().svd(true, true);
    let t = svd.solve(&b, 1e-12 * svd.singular_values.max().max(1.0)).unwrap_or_else(|_| DVector::zeros(pairs.len()));
    let residual = (&a * &t - &b).amax();
    (pairs.iter().zip(t.iter()).map(|(&(i, j), &tension)| PairTension { i, j, tension }).collect(), residual)
}

/// Why a squeeze could not be turned into an internal wrench ([`squeeze_towards_centre`],
/// [`eps_from_pair_tensions`]).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum SqueezeError {
    /// The squeezes towards the centre do not balance: their forces sum to `residual` (N, the
    /// norm), more than `1e-9` of the sum of their magnitudes. An internal wrench exerts no net
    /// wrench on the object, so only balanced squeezes are one.
    #[error("the squeezes towards the centre do not balance: their forces sum to {residual:e} N (at most 1e-9 of the {total} N they total)")]
    Unbalanced {
        /// `‖Σ_i m_i u_i‖` (N).
        residual: f64,
        /// `Σ_i |m_i|` (N).
        total: f64,
    },
    /// Grasp `grasp` (0-based) is at the centre of mass, so it has no direction towards it.
    #[error("grasp {grasp} is at the object's centre of mass: no direction to squeeze it towards")]
    AtCentre {
        /// The grasp (0-based).
        grasp: usize,
    },
    /// A tension between two grasps whose points coincide (no line between them).
    #[error("grasps {i} and {j} are at the same point: no line to squeeze along")]
    Coincident {
        /// The first grasp (0-based).
        i: usize,
        /// The second grasp (0-based).
        j: usize,
    },
    /// A pair names a grasp the chain does not have, or a grasp with itself.
    #[error("pair ({i}, {j}): expected two different grasps in 0..{grasps}")]
    Pair {
        /// The first grasp given.
        i: usize,
        /// The second grasp given.
        j: usize,
        /// The chain's grasp count, k.
        grasps: usize,
    },
}

/// The unit vector from grasp point `i` towards the object's centre of mass.
fn inward(data: &DualArmData, i: usize) -> Result<Vector3<f64>, SqueezeError> {
    let r = data.r[i];
    let len = r.norm();
    if !(len > 1e-12) {
        return Err(SqueezeError::AtCentre { grasp: i });
    }
    Ok(-r / len)
}

/// The star-basis ε (6(k − 1), world, into `eps`) of a squeeze of every grasp towards the
/// object's centre of mass: grasp i's tool pushes its grasp point with the force
/// `magnitudes[i]` (N; < 0 pulls it outwards) along the line to the centre, `w_i = [m_i u_i; 0]`
/// at the tool's origin, `u_i` the unit vector from grasp point i to the centre at the last
/// evaluation in `data` (`data.r`). Forces along lines through the centre have no moment about
/// it, so the squeeze is an internal wrench when its forces balance, `Σ_i m_i u_i = 0`
/// ([`SqueezeError::Unbalanced`] otherwise): two opposite grasps with equal magnitudes, three
/// grasps at 120° with equal magnitudes, or in general any null vector of the 3 × k matrix of
/// the `u_i`. Then [`internal_grasp_wrenches`] of the result gives back the `w_i`.
///
/// The controller's references are in the object frame
/// ([`crate::control::DecoupledController::set_eps_ref`]): block j − 2 of `eps` is arm j's
/// reference `ε_j,d` once rotated by `diag(Rᵀ, Rᵀ)`, `R` the object's orientation
/// (`data.object_pose.rotation`); for a squeeze that keeps its directions in the object, as
/// here, that reference is constant. Allocates nothing.
///
/// # Panics
/// If `magnitudes` does not have k entries or `eps` 6(k − 1).
pub fn squeeze_towards_centre(model: &DualArmModel, data: &DualArmData, magnitudes: &[f64], eps: &mut [f64]) -> Result<(), SqueezeError> {
    let k = model.arm_count();
    assert_eq!(magnitudes.len(), k, "squeeze_towards_centre: one magnitude per grasp");
    assert_eq!(eps.len(), model.constraint_dim(), "squeeze_towards_centre: eps has 6(k − 1) entries");
    let mut sum = Vector3::zeros();
    let mut total = 0.0;
    for (i, m) in magnitudes.iter().enumerate() {
        sum += inward(data, i)? * *m;
        total += m.abs();
    }
    let residual = sum.norm();
    if !(residual <= 1e-9 * total) && residual > 0.0 {
        return Err(SqueezeError::Unbalanced { residual, total });
    }
    for j in 1..k {
        let w = vec6(&(inward(data, j)? * magnitudes[j]), &Vector3::zeros());
        eps[6 * (j - 1)..6 * j].copy_from_slice((data.l[j] * w).as_slice());
    }
    Ok(())
}

/// The star-basis ε (6(k − 1), world, into `eps`) of tensions along the lines between grasp
/// points, the inverse of [`pair_tensions`]: each [`PairTension`] `(i, j, t)` pulls grasp point
/// i with `−t u_ij` and grasp point j with `t u_ij` (`u_ij` the unit vector from i to j at the
/// last evaluation in `data`): `t < 0` squeezes the object between the two grasps, `t > 0`
/// stretches it. Equal and opposite forces on one line always balance, so any list is an
/// internal wrench; pairs may repeat (their tensions add). Allocates nothing.
///
/// # Panics
/// If `eps` does not have 6(k − 1) entries.
pub fn eps_from_pair_tensions(model: &DualArmModel, data: &DualArmData, tensions: &[PairTension], eps: &mut [f64]) -> Result<(), SqueezeError> {
    let k = model.arm_count();
    assert_eq!(eps.len(), model.constraint_dim(), "eps_from_pair_tensions: eps has 6(k − 1) entries");
    for p in tensions {
        if p.i >= k || p.j >= k || p.i == p.j {
            return Err(SqueezeError::Pair { i: p.i, j: p.j, grasps: k });
        }
        if !((data.r[p.j] - data.r[p.i]).norm() > 1e-12) {
            return Err(SqueezeError::Coincident { i: p.i, j: p.j });
        }
    }
    eps.fill(0.0);
    for p in tensions {
        let d: Vector3<f64> = data.r[p.j] - data.r[p.i];
        let u = d / d.norm();
        for (g, f) in [(p.i, -u * p.tension), (p.j, u * p.tension)] {
            if g > 0 {
                let l = data.l[g] * vec6(&f, &Vector3::zeros());
                for (e, v) in eps[6 * (g - 1)..6 * g].iter_mut().zip(l.iter()) {
                    *e += v;
                }
            }
        }
    }
    Ok(())
}
