//! Contact dynamics, Featherstone §4–§5: the contact force and the accelerations of both bodies.
//!
//! ```text
//! aʳ = Φʳ (fʳ − fᶜ) + bʳ          (1)   robot body
//! aᵉ = Φᵉ fᶜ + bᵉ                 (2)   environment body
//! aʳ − aᵉ = Sᶜ α̇ + Ṡᶜ α           (3)
//! Sᶜᵀ fᶜ = 0                      (4)
//! f₁ᶜ = 0                          (8)
//! f₂ᶜ = (Φ₂₂ʳ + Φ₂₂ᵉ)⁻¹ (Φ₂₂ʳ f₂ʳ + b₂ʳ − b₂ᵉ − b₂ᶜ)    (12)
//! ```
//! with `f₂ʳ = S₂ᵀ fʳ`, `b₂ʳ = T₂ᵀ bʳ`, `b₂ᵉ = T₂ᵀ bᵉ`, `Φ₂₂ᵉ = T₂ᵀ Φᵉ T₂`,
//! `b₂ᶜ = T₂ᵀ Ṡᶜ α`, and `fᶜ = T₂ f₂ᶜ` (the force the robot body exerts on the environment body).
//! All 6-vectors are spatial, world-aligned at the contact point P, `[linear; angular]`.

use super::change_of_basis::ChangeOfBasis;
use crate::linalg::llt::{block_cholesky, block_solve_vec};
use crate::contact::ContactError;
use crate::spatial::Vec6;
use nalgebra::Matrix6;

/// The solution of the contact problem at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ContactSolution {
    /// `d`, the number of constraints.
    pub d: usize,
    /// `f₂ᶜ` in the first `d` entries (force coordinates in the special basis; zero beyond `d`).
    pub f2c: Vec6,
    /// `fᶜ = T₂ f₂ᶜ`, the wrench the robot body exerts on the environment body at P.
    pub fc: Vec6,
    /// Spatial accelerations `aʳ` (eq. (1)) and `aᵉ` (eq. (2)) at P.
    pub a_r: Vec6,
    /// `aᵉ`.
    pub a_e: Vec6,
}

impl ContactSolution {
    /// `f₂ᶜ` as a slice of length d.
    pub fn f2c(&self) -> &[f64] {
        &self.f2c.as_slice()[..self.d]
    }
}

/// Eq. (12) and eqs. (1)–(2): the contact force and both accelerations.
///
/// Arguments: the special basis `cb` of `(Φʳ, Sᶜ)`; `phi_r` `Φʳ` (6 × 6, the one `cb` was
/// computed from); `b_r` `bʳ`; `f_r` `fʳ`; `phi_e` `Φᵉ` (6 × 6 SPSD); `b_e` `bᵉ`;
/// `sdot_alpha` `Ṡᶜ α` (6, a motion vector). Error [`ContactError::ContactSingular`] only if
/// `Φ₂₂ʳ + Φ₂₂ᵉ` is numerically singular (not possible for SPD Φʳ and SPSD Φᵉ unless
/// ill-conditioned). Allocates nothing.
#[allow(clippy::too_many_arguments)]
pub fn contact_dynamics(
    cb: &ChangeOfBasis,
    phi_r: &Matrix6<f64>,
    b_r: &Vec6,
    f_r: &Vec6,
    phi_e: &Matrix6<f64>,
    b_e: &Vec6,
    sdot_alpha: &Vec6,
) -> Result<ContactSolution, ContactError> {
    let d = cb.d();
    let t = cb.xf_inv(); // [T₁ T₂]
    let k = 6 - d;
    // Motion coordinates of the biases and force coordinates of fʳ, padded to 6.
    let m_r = cb.motion_coords(b_r);
    let m_e = cb.motion_coords(b_e);
    let m_c = cb.motion_coords(sdot_alpha);
    let f_coords = cb.force_coords(f_r);
    let mut rhs = Vec6::zeros();
    let mut a = Matrix6::zeros();
    let phi22 = cb.phi22_padded();
    for i in 0..d {
        // Φ₂₂ʳ f₂ʳ + b₂ʳ − b₂ᵉ − b₂ᶜ
        let mut s = m_r[k + i] - m_e[k + i] - m_c[k + i];
        for j in 0..d {
            s += phi22[(i, j)] * f_coords[k + j];
        }
        rhs[i] = s;
        // Φ₂₂ʳ + T₂ᵀ Φᵉ T₂
        for j in 0..d {
            let phi_e_ij = t.column(k + i).dot(&(phi_e * t.column(k + j)));
            a[(i, j)] = phi22[(i, j)] + phi_e_ij;
        }
    }
    let l = block_cholesky(&a, d).map_err(|index| ContactError::ContactSingular { index })?;
    block_solve_vec(&l, d, &mut rhs);
    let mut fc = Vec6::zeros();
    for i in 0..d {
        fc += t.column(k + i) * rhs[i];
    }
    Ok(ContactSolution { d, f2c: rhs, fc, a_r: phi_r * (f_r - fc) + b_r, a_e: phi_e * fc + b_e })
}
