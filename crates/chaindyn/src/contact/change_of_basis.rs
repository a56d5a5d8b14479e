//! The change of basis of Featherstone §5: from the robot body's articulated-body inverse
//! inertia `Φʳ` (SPD) and the contact's motion freedoms `Sᶜ`, the reciprocal basis
//! `S₁, S₂ ⊂ M⁶`, `T₁, T₂ ⊂ F⁶` in which `Φʳ` is block diagonal.
//!
//! ```text
//! S₁ = Sᶜ,  T₂ = a basis of (Sᶜ)^⊥  (T₂ᵀ Sᶜ = 0)
//! T₁ = Φʳ⁻¹ S₁ (S₁ᵀ Φʳ⁻¹ S₁)⁻¹,   S₂ = Φʳ T₂ (T₂ᵀ Φʳ T₂)⁻¹
//! [S₁ S₂]ᵀ [T₁ T₂] = 1,   Φ₁₁ʳ = T₁ᵀ Φʳ T₁ = (S₁ᵀ Φʳ⁻¹ S₁)⁻¹,   Φ₂₂ʳ = T₂ᵀ Φʳ T₂
//! X_m = [T₁ T₂]ᵀ, X_m⁻¹ = [S₁ S₂];   X_f = [S₁ S₂]ᵀ, X_f⁻¹ = [T₁ T₂]
//! ```
//! Motion coordinates `[a₁; a₂] = X_m a = [T₁ᵀ a; T₂ᵀ a]`, force coordinates
//! `[f₁; f₂] = X_f f = [S₁ᵀ f; S₂ᵀ f]`; `a = S₁ a₁ + S₂ a₂`, `f = T₁ f₁ + T₂ f₂` (the paper's
//! definitions, §5).
//!
//! Sizes: `k = 6 − d` freedoms (columns of S₁, T₁), `d` constraints (columns of S₂, T₂),
//! `0 ≤ d ≤ 6`.

use crate::linalg::llt::{block_cholesky, block_solve_cols, block_solve_vec};
use super::subspace::{BasisView, Subspace};
use crate::contact::ContactError;
use crate::spatial::Vec6;
use nalgebra::{Dyn, Matrix6, MatrixView, U1, U6};

/// Relative tolerance for `‖T₂ᵀ Sᶜ‖` when `T₂` is given, and for `Φʳ`'s symmetry.
pub const RECIPROCITY_TOL: f64 = 1e-9;

/// The default basis of the reciprocal complement `(Sᶜ)^⊥` — the one fixed rule used
/// whenever `T₂` is not given, so that `u_f` always means the same coordinates.
///
/// Rule: form the orthogonal projector `P = 1 − Sᶜ (SᶜᵀSᶜ)⁻¹ Sᶜᵀ` onto `{f : Sᶜᵀ f = 0}` (in
/// the coordinates `[linear; angular]`, no metric is implied beyond them), then run
/// column-pivoted Gram–Schmidt on the columns of `P`: at each step take the remaining column of
/// largest norm (the lowest index among norms within `1e-9` relative of the largest), normalise
/// it, and remove it from the others. The result has orthonormal columns, depends only on the
/// span of `Sᶜ` (not on its basis), and each column's entry at its pivot index is positive.
/// Example: for `Sᶜ = [[t₁;0], [t₂;0], [0;z]]` with `z` the world z-axis it gives
/// `[[z;0], [0;x], [0;y]]`.
///
/// Errors: [`ContactError::SubspaceRankDeficient`] when the columns of `Sᶜ` are dependent.
/// Allocates nothing.
pub fn reciprocal_complement(sc: &Subspace) -> Result<Subspace, ContactError> {
    let k = sc.cols();
    let s = sc.padded();
    let g = s.transpose() * s;
    let l = block_cholesky(&g, k).map_err(|index| ContactError::SubspaceRankDeficient { what: "Sᶜ", index })?;
    // P = 1 − S G⁻¹ Sᵀ.
    let mut gis = s.transpose(); // rows 0..k hold Sᵀ
    block_solve_cols(&l, k, &mut gis, 6);
    let mut p = Matrix6::identity() - s * gis;
    let d = 6 - k;
    let mut out = Matrix6::zeros();
    let mut used = [false; 6];
    for j in 0..d {
        let norms: [f64; 6] = std::array::from_fn(|c| if used[c] { -1.0 } else { p.column(c).norm() });
        let max = norms.iter().cloned().fold(0.0, f64::max);
        // A column always remains for finite P; non-finite norms leave none.
        let pivot = (0..6).find(|&c| !used[c] && norms[c] >= max * (1.0 - 1e-9)).ok_or(ContactError::SubspaceRankDeficient { what: "T₂", index: j })?;
        used[pivot] = true;
        let t: Vec6 = p.column(pivot) / norms[pivot];
        for c in 0..6 {
            if !used[c] {
                let proj = t.dot(&p.column(c));
                let mut col = p.column_mut(c);
                col -= t * proj;
            }
        }
        out.set_column(j, &t);
    }
    Ok(Subspace::from_leading_columns(&out, d))
}

/// The special basis for one `(Φʳ, Sᶜ)` (Featherstone §5). Make once with
/// [`ChangeOfBasis::new`], then [`ChangeOfBasis::compute`] per state; allocation-free.
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ChangeOfBasis {
    k: usize,
    /// `X_m⁻¹ = [S₁ S₂]` (columns `0..k` are S₁, `k..6` are S₂).
    s: Matrix6<f64>,
    /// `X_f⁻¹ = [T₁ T₂]`.
    t: Matrix6<f64>,
    /// `Φ₁₁ʳ` in the leading `k × k` block, `Φ₂₂ʳ` in the leading `d × d` block.
    phi11: Matrix6<f64>,
    phi22: Matrix6<f64>,
    /// Cholesky factors of `Φʳ` and of `Φ₂₂ʳ` (leading `d × d`).
    phi_llt: Matrix6<f64>,
    phi22_llt: Matrix6<f64>,
}

impl Default for ChangeOfBasis {
    fn default() -> Self {
        Self::new()
    }
}

impl ChangeOfBasis {
    /// An empty basis (`d = 0`); fill it with [`ChangeOfBasis::compute`].
    pub fn new() -> Self {
        Self {
            k: 6,
            s: Matrix6::identity(),
            t: Matrix6::identity(),
            phi11: Matrix6::zeros(),
            phi22: Matrix6::zeros(),
            phi_llt: Matrix6::identity(),
            phi22_llt: Matrix6::zeros(),
        }
    }

    /// Build and compute in one call.
    pub fn from(phi_r: &Matrix6<f64>, sc: &Subspace, t2: Option<&Subspace>) -> Result<Self, ContactError> {
        let mut cb = Self::new();
        cb.compute(phi_r, sc, t2)?;
        Ok(cb)
    }

    /// Compute the special basis for `Φʳ` (6 × 6, SPD) and `Sᶜ` (6 × k). `T₂` (6 × (6 − k)) is
    /// taken as given (checked: `T₂ᵀ Sᶜ = 0`, full rank) or, when `None`, from
    /// [`reciprocal_complement`]. Errors: [`ContactError::NotSymmetric`],
    /// [`ContactError::NotSpd`] (the robot body has fewer than 6 DMF at P, or is at a
    /// singularity: the method does not apply), [`ContactError::SubspaceRankDeficient`],
    /// [`ContactError::WrongT2Size`], [`ContactError::NotReciprocal`]. Allocates nothing.
    pub fn compute(&mut self, phi_r: &Matrix6<f64>, sc: &Subspace, t2: Option<&Subspace>) -> Result<(), ContactError> {
        let scale = phi_r.abs().max();
        let asymmetry = (phi_r - phi_r.transpose()).abs().max();
        if !scale.is_finite() || asymmetry > RECIPROCITY_TOL * scale {
            return Err(ContactError::NotSymmetric { asymmetry });
        }
        let phi_llt = block_cholesky(phi_r, 6).map_err(|index| ContactError::NotSpd { index })?;
        let k = sc.cols();
        let d = 6 - k;
        let t2 = match t2 {
            Some(t2) => {
                if t2.cols() != d {
                    return Err(ContactError::WrongT2Size { expected: d, got: t2.cols() });
                }
                let residual = (t2.padded().transpose() * sc.padded()).abs().max();
                let size = t2.padded().abs().max() * sc.padded().abs().max();
                if !(residual <= RECIPROCITY_TOL * size) {
                    return Err(ContactError::NotReciprocal { residual });
                }
                *t2
            }
            None => reciprocal_complement(sc)?,
        };
        let s1 = sc.padded();
        let t2m = t2.padded();
        // T₁ = Y M⁻¹ with Y = Φʳ⁻¹ S₁, M = S₁ᵀ Y  (so Φ₁₁ʳ = T₁ᵀ Φʳ T₁ = M⁻¹).
        let mut y = *s1;
        block_solve_cols(&phi_llt, 6, &mut y, k);
        let m = s1.transpose() * y;
        let m_llt = block_cholesky(&m, k).map_err(|index| ContactError::SubspaceRankDeficient { what: "Sᶜ", index })?;
        let mut t1t = y.transpose(); // rows 0..k: Yᵀ, solve M T₁ᵀ = Yᵀ
        block_solve_cols(&m_llt, k, &mut t1t, 6);
        let mut phi11 = Matrix6::identity();
        phi11.view_mut((k, k), (d, d)).fill(0.0);
        block_solve_cols(&m_llt, k, &mut phi11, k);
        // S₂ = Z N⁻¹ with Z = Φʳ T₂, N = T₂ᵀ Z = Φ₂₂ʳ.
        let z = phi_r * t2m;
        let n = t2m.transpose() * z;
        let n_llt = block_cholesky(&n, d).map_err(|index| ContactError::SubspaceRankDeficient { what: "T₂", index })?;
        let mut s2t = z.transpose();
        block_solve_cols(&n_llt, d, &mut s2t, 6);
        for j in 0..k {
            self.s.set_column(j, &s1.column(j));
            for r in 0..6 {
                self.t[(r, j)] = t1t[(j, r)];
            }
        }
        for j in 0..d {
            self.t.set_column(k + j, &t2m.column(j));
            for r in 0..6 {
                self.s[(r, k + j)] = s2t[(j, r)];
            }
        }
        self.k = k;
        self.phi11 = phi11;
        self.phi22 = n;
        self.phi_llt = phi_llt;
        self.phi22_llt = n_llt;
        Ok(())
    }

    /// Why a restored basis cannot be used, if it cannot: more than six freedoms, a number
    /// that is not finite, or `[S₁ S₂]ᵀ [T₁ T₂]` further than 1e-6 (relative) from the
    /// identity.
    #[cfg(feature = "serde")]
    pub(crate) fn misfit(&self) -> Option<&'static str> {
        if self.k > 6 {
            return Some("more than 6 freedoms");
        }
        let parts = [&self.s, &self.t, &self.phi11, &self.phi22, &self.phi_llt, &self.phi22_llt];
        if !parts.iter().all(|m| m.iter().all(|x| x.is_finite())) {
            return Some("a number that is not finite");
        }
        let scale = self.s.abs().max() * self.t.abs().max();
        if !((self.s.transpose() * self.t - Matrix6::identity()).abs().max() <= 1e-6 * scale.max(1.0)) {
            return Some("[S1 S2]ᵀ [T1 T2] is not the identity");
        }
        None
    }

    /// Number of constraints `d` (columns of S₂, T₂).
    #[inline]
    pub fn d(&self) -> usize {
        6 - self.k
    }
    /// Number of motion freedoms `6 − d` (columns of S₁, T₁).
    #[inline]
    pub fn freedoms(&self) -> usize {
        self.k
    }
    /// `S₁ = Sᶜ` (6 × (6 − d)).
    pub fn s1(&self) -> BasisView<'_> {
        self.s.columns(0, self.k)
    }
    /// `S₂ = Φʳ T₂ (T₂ᵀ Φʳ T₂)⁻¹` (6 × d).
    pub fn s2(&self) -> BasisView<'_> {
        self.s.columns(self.k, 6 - self.k)
    }
    /// `T₁ = Φʳ⁻¹ S₁ (S₁ᵀ Φʳ⁻¹ S₁)⁻¹` (6 × (6 − d)).
    pub fn t1(&self) -> BasisView<'_> {
        self.t.columns(0, self.k)
    }
    /// `T₂`, the basis of `(Sᶜ)^⊥` (6 × d).
    pub fn t2(&self) -> BasisView<'_> {
        self.t.columns(self.k, 6 - self.k)
    }
    /// `Φ₁₁ʳ = T₁ᵀ Φʳ T₁` ((6 − d) × (6 − d)).
    pub fn phi11(&self) -> MatrixView<'_, f64, Dyn, Dyn, U1, U6> {
        self.phi11.view((0, 0), (self.k, self.k))
    }
    /// `Φ₂₂ʳ = T₂ᵀ Φʳ T₂` (d × d).
    pub fn phi22(&self) -> MatrixView<'_, f64, Dyn, Dyn, U1, U6> {
        let d = self.d();
        self.phi22.view((0, 0), (d, d))
    }
    /// `Φ₂₂ʳ` zero-padded to 6 × 6.
    pub fn phi22_padded(&self) -> &Matrix6<f64> {
        &self.phi22
    }
    /// `X_m = [T₁ T₂]ᵀ`: motion vector → special-basis motion coordinates `[a₁; a₂]`.
    pub fn xm(&self) -> Matrix6<f64> {
        self.t.transpose()
    }
    /// `X_m⁻¹ = [S₁ S₂]`.
    pub fn xm_inv(&self) -> &Matrix6<f64> {
        &self.s
    }
    /// `X_f = [S₁ S₂]ᵀ`: force vector → special-basis force coordinates `[f₁; f₂]`.
    pub fn xf(&self) -> Matrix6<f64> {
        self.s.transpose()
    }
    /// `X_f⁻¹ = [T₁ T₂]`.
    pub fn xf_inv(&self) -> &Matrix6<f64> {
        &self.t
    }
    /// `[a₁; a₂] = X_m a` (first 6 − d entries a₁, last d entries a₂).
    pub fn motion_coords(&self, a: &Vec6) -> Vec6 {
        self.t.tr_mul(a)
    }
    /// `[f₁; f₂] = X_f f`.
    pub fn force_coords(&self, f: &Vec6) -> Vec6 {
        self.s.tr_mul(f)
    }
    /// `Φʳ⁻¹ x` with the stored factor.
    pub fn phi_r_solve(&self, x: &Vec6) -> Vec6 {
        let mut y = *x;
        block_solve_vec(&self.phi_llt, 6, &mut y);
        y
    }
    /// `Φ₂₂ʳ⁻¹ x` on the first d entries of `x` (the rest is returned as zero).
    pub fn phi22_solve(&self, x: &Vec6) -> Vec6 {
        let d = self.d();
        let mut y = *x;
        for i in d..6 {
            y[i] = 0.0;
        }
        block_solve_vec(&self.phi22_llt, d, &mut y);
        y
    }
}
