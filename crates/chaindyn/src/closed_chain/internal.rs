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
