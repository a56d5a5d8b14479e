//! The arm behind a compliant wrist (Featherstone Fig. 3(b)): a torque-controlled arm whose
//! flange F carries the end effector E through a 6-axis spring-damper ([`CompliantWrist`]).
//! The hybrid law (13) commands the wrench `fʳ` on E; the arm produces it by moving its flange
//! to [`CompliantWrist::flange_target`], where the spring transmits `fʳ`, with a stiff
//! operational-space controller of the flange.
//!
//! **Flange reference.** Pose `F* = flange_target(fʳ, E)`; twist and classical acceleration
//! of the point F* moving rigidly with E under the feedforward spatial acceleration `a_ff` of E
//! at its origin (the motion channel's `S₁ u_m`; the constrained part is unknown to the
//! controller), with `r = p_F* − p_E`:
//! ```text
//! ω_F* = ω_E,               ṗ_F* = ṗ_E + ω_E × r
//! ω̇_F* = α,                p̈_F* = a_ff,lin + ω_E × ṗ_E + α × r + ω_E × (ω_E × r)
//! ```
//! **Flange control** (op space, the wrist's force sensor measured): desired classical
//! acceleration `ā = p̈_F* + K_d (v_F* − v_F) + K_p [p_F* − p_F; log(R_F* R_Fᵀ)]`, spatial
//! `a_F = [ā_lin − ω_F × ṗ_F; ā_ang]`, and
//! `τ = Jᵀ (Λ_F (a_F − b_F) + f_w@F) + (1 − Jᵀ Λ_F J D⁻¹) τ₀`, `Λ_F = Φ_F⁻¹`, where
//! `f_w@F = [f_w; n_w + (p_E − p_F) × f_w]` is the spring-damper wrench the flange exerts on E,
//! moved to F: the flange then accelerates exactly as `a_F`. For a flange that tracks `F*`
//! exactly the spring transmits `fʳ` and the closed loop is eqs. (14)–(15); the lag of the
//! flange loop (`K_p`, `K_d`) is what remains.

use super::hybrid::MotionTarget;
use crate::linalg::llt::{block_cholesky, block_solve_vec};
use crate::contact::robot::{CompliantWrist, RobotTerms};
use crate::contact::ContactError;
use crate::spatial::{ang, lin, log3, vec6, Vec6, SE3};

/// PD gains of the flange's operational-space controller (translation, rotation).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FlangeGains {
    /// Translational stiffness gain (1/s²).
    pub kp: f64,
    /// Translational damping gain (1/s).
    pub kd: f64,
    /// Rotational stiffness gain (1/s²).
    pub kp_rot: f64,
    /// Rotational damping gain (1/s).
    pub kd_rot: f64,
}

impl FlangeGains {
    /// The bandwidth (rad/s) of [`Self::critical`] a front end uses when none is given.
    pub const DEFAULT_BANDWIDTH: f64 = 100.0;

    /// Critically damped gains of bandwidth `omega` (rad/s) for translation and rotation.
    pub fn critical(omega: f64) -> Self {
        Self { kp: omega * omega, kd: 2.0 * omega, kp_rot: omega * omega, kd_rot: 2.0 * omega }
    }
}

/// A torque-controlled arm (its tool frame is the flange F) with an end effector on a compliant
/// wrist: the wrist and the flange controller's gains.
#[derive(Clone, Debug, PartialEq)]
pub struct WristRobot {
    /// The wrist and its end effector.
    pub wrist: CompliantWrist,
    /// The flange controller's gains.
    pub gains: FlangeGains,
}

/// The wrench `f` at E moved to F: `[f; n + (p_E − p_F) × f]`.
pub fn wrench_at(f: &Vec6, from: &nalgebra::Vector3<f64>, to: &nalgebra::Vector3<f64>) -> Vec6 {
    let fl = lin(f);
    vec6(&fl, &(ang(f) + (from - to).cross(&fl)))
}

impl WristRobot {
    /// The flange reference (module notes) for the commanded `f_cmd` at the end effector's
    /// pose `ee`, twist `[ṗ_E; ω_E]` and feedforward spatial acceleration `a_ff` at E.
    /// Allocates nothing.
    pub fn flange_reference(&self, f_cmd: &Vec6, ee: &SE3, ee_twist: &Vec6, a_ff: &Vec6) -> MotionTarget {
        let pose = self.wrist.flange_target(f_cmd, ee);
        let r = pose.translation - ee.translation;
        let (pd, w, alpha) = (lin(ee_twist), ang(ee_twist), ang(a_ff));
        let twist = vec6(&(pd + w.cross(&r)), &w);
        let acc = vec6(&(lin(a_ff) + w.cross(&pd) + alpha.cross(&r) + w.cross(&w.cross(&r))), &alpha);
        MotionTarget { pose, twist, acc }
    }

    /// `g = Λ_F (a_F − b_F) + f_w@F` (module notes), so that the arm applies `τ = Jᵀ g` (+ the
    /// null-space term), for the flange's `terms` (`Φ_F`, `b_F`, pose, twist at F), the
    /// reference and the measured wrist wrench `f_w_at_f` at F. Allocates nothing.
    pub fn flange_wrench(&self, flange: &RobotTerms, reference: &MotionTarget, f_w_at_f: &Vec6) -> Result<Vec6, ContactError> {
        let g = &self.gains;
        let (p, rot) = (flange.pose.translation, flange.pose.rotation);
        let e = vec6(&(reference.pose.translation - p), &log3(&(reference.pose.rotation * rot.transpose())));
        let ed = reference.twist - flange.v;
        let a_lin = lin(&reference.acc) + lin(&ed) * g.kd + lin(&e) * g.kp - ang(&flange.v).cross(&lin(&flange.v));
        let a_ang = ang(&reference.acc) + ang(&ed) * g.kd_rot + ang(&e) * g.kp_rot;
        let l = block_cholesky(&flange.phi, 6).map_err(|index| ContactError::FlangeNotSpd { index })?;
        let mut y = vec6(&a_lin, &a_ang) - flange.b;
        block_solve_vec(&l, 6, &mut y);
        Ok(y + f_w_at_f)
    }
}
