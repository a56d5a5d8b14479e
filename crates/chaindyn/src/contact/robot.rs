//! Robot bodies (Featherstone §4, Fig. 3): the robot body's `Φʳ`, `bʳ` and twist at the
//! contact point P, and how the robot produces the commanded `fʳ`.
//!
//! (a) **Rigid arm** whose tool is the robot body, P = the tool origin:
//! `Φʳ = J D⁻¹ Jᵀ`, `bʳ = (J̇q̇)_spatial − J D⁻¹ C` ([`crate::algorithms::op_space`]), and the
//! arm applies `τ = Jᵀ fʳ + (1 − Jᵀ Λ J D⁻¹) τ₀`, `Λ = Φʳ⁻¹`; the null-space term (for
//! redundant arms, e.g. a posture task `τ₀`) does not change `aʳ`, since `J D⁻¹ (1 − Jᵀ Λ J
//! D⁻¹) = 0`.
//!
//! (b) **End effector on a compliant wrist**: a rigid body joined to the arm's flange F by a
//! 6-axis spring-damper. The robot body is the end effector alone, P its frame's origin E:
//! `Φʳ = I_P⁻¹`, `bʳ` its gravity and velocity-product acceleration ([`RigidBody::at_point`]),
//! `fʳ` the spring-damper wrench at E:
//! `fʳ = K [p_R − p_E; log(R_R R_Eᵀ)] + B (v_R − v_E)` with R the wrist's rest frame
//! (F ∘ `rest`), twists `[ṗ; ω]` of the two frames' origins (world). The arm behind is
//! torque-controlled to move its flange so that the spring transmits the commanded `fʳ`
//! ([`CompliantWrist::flange_target`]).

use super::rigid_body::{BodyAtPoint, RigidBody};
use crate::algorithms::op_space;
use crate::data::Data;
use crate::contact::ContactError;
use crate::model::Model;
use crate::spatial::{ang, lin, log3, vec6, Vec6, SE3};
use faer::{MatMut, MatRef, Par};
use nalgebra::{Matrix6, Vector3};

/// The robot body at P: `Φʳ`, `bʳ`, its pose (P is the translation) and twist `[ṗ_P; ω]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotTerms {
    /// `Φʳ`.
    pub phi: Matrix6<f64>,
    /// `bʳ`.
    pub b: Vec6,
    /// Pose of the body frame at P (world).
    pub pose: SE3,
    /// Twist at P (world).
    pub v: Vec6,
}

/// Rigid arm (a): `Φʳ`, `bʳ` at the tool origin and the tool twist `J q̇`. Leaves the arm's
/// `data` ready for [`arm_torque`] and [`arm_acceleration`]. Allocates nothing.
#[track_caller]
pub fn arm_terms(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Result<RobotTerms, ContactError> {
    op_space(model, data, q, qd).map_err(ContactError::Robot)?;
    let mut v = Vec6::zeros();
    for i in 0..model.dof() {
        v += data.jacobian.fixed_view::<6, 1>(0, i) * qd[i];
    }
    Ok(RobotTerms { phi: data.phi, b: data.b, pose: data.tool_pose, v })
}

/// Joint torques `τ = Jᵀ fʳ + (1 − Jᵀ Λ J D⁻¹) τ₀` (τ₀ = `None`: no null-space term), after
/// [`arm_terms`] at the same state. `tau` has length n. Allocates nothing.
#[track_caller]
pub fn arm_torque(model: &Model, data: &mut Data, f_r: &Vec6, tau0: Option<&[f64]>, tau: &mut [f64]) {
    let n = model.dof();
    crate::algorithms::check_len("tau", n, tau.len());
    let mut g = *f_r;
    if let Some(tau0) = tau0 {
        crate::algorithms::check_len("tau0", n, tau0.len());
        // J D⁻¹ τ₀ = Wᵀ (L⁻¹ τ₀), W = L⁻¹ Jᵀ; then τ₀ − Jᵀ Λ (J D⁻¹ τ₀).
        data.y.copy_from_slice(tau0);
        let l = MatRef::from_column_major_slice(data.llt.as_slice(), n, n);
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            l,
            MatMut::from_column_major_slice_mut(data.y.as_mut_slice(), n, 1),
            Par::Seq,
        );
        let mut jdt = Vec6::zeros();
        for r in 0..6 {
            jdt[r] = data.w.column(r).dot(&data.y);
        }
        let lam = data.phi.cholesky().map(|c| c.solve(&jdt)).unwrap_or_else(Vec6::zeros);
        g -= lam;
    }
    for i in 0..n {
        tau[i] = data.jacobian.fixed_view::<6, 1>(0, i).dot(&g) + tau0.map_or(0.0, |t| t[i]);
    }
}

/// Joint accelerations `q̈ = D⁻¹ (τ − C − Jᵀ fᶜ)` of the arm under torques `τ` and the contact
/// wrench `fᶜ` that its tool exerts at P, after [`arm_terms`] at the same state. Writes `qdd`
/// (length n). Allocates nothing.
#[track_caller]
pub fn arm_acceleration(model: &Model, data: &mut Data, tau: &[f64], fc: &Vec6, qdd: &mut [f64]) {
    let n = model.dof();
    crate::algorithms::check_len("tau", n, tau.len());
    let mut rhs = std::mem::take(&mut data.qdd);
    for i in 0..n {
        rhs[i] = tau[i] - data.nle[i] - data.jacobian.fixed_view::<6, 1>(0, i).dot(fc);
    }
    crate::algorithms::dynamics::solve_in_place(data, &mut rhs);
    qdd.copy_from_slice(rhs.as_slice());
    data.qdd = rhs;
}

/// An end effector on a 6-axis compliant wrist (b).
#[derive(Clone, Debug, PartialEq)]
pub struct CompliantWrist {
    /// The end effector (its frame E; P = E's origin).
    pub body: RigidBody,
    /// Stiffness and damping (6 × 6, world-aligned `[linear; angular]` at E).
    pub stiffness: Matrix6<f64>,
    /// Damping (6 × 6, same axes as `stiffness`).
    pub damping: Matrix6<f64>,
    /// Pose of the wrist's rest frame R in the flange frame (E = R at zero deflection).
    pub rest: SE3,
    /// Gravity (world, m/s²).
    pub gravity: Vector3<f64>,
}

impl CompliantWrist {
    /// The wrist carrying `body`. Refused: a `stiffness` that is not symmetric positive
    /// definite, a `damping` that is not symmetric positive semi-definite (symmetric within
    /// 1e-12 of the largest entry; damping eigenvalues ≥ −1e-12 times the largest entry), or
    /// a gravity that is not finite.
    pub fn new(body: RigidBody, stiffness: Matrix6<f64>, damping: Matrix6<f64>, rest: SE3, gravity: Vector3<f64>) -> Result<Self, ContactError> {
        let symmetric = |m: &Matrix6<f64>| m.iter().all(|x| x.is_finite()) && (m - m.transpose()).abs().max() <= 1e-12 * m.abs().max();
        if !symmetric(&stiffness) || stiffness.cholesky().is_none() {
            return Err(ContactError::WristMatrix { what: "stiffness", definiteness: "definite" });
        }
        if !symmetric(&damping) || damping.symmetric_eigen().eigenvalues.min() < -1e-12 * damping.abs().max() {
            return Err(ContactError::WristMatrix { what: "damping", definiteness: "semi-definite" });
        }
        if let Some((index, &value)) = gravity.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(ContactError::NotFinite { what: "gravity", index, value });
        }
        Ok(Self { body, stiffness, damping, rest, gravity })
    }

    /// `Φʳ`, `bʳ` and the twist at E for the end effector at `pose` with twist `[ṗ_E; ω]`.
    /// Allocates nothing.
    pub fn terms(&self, pose: &SE3, twist: &Vec6) -> RobotTerms {
        let BodyAtPoint { phi, b, v } = self.body.at_point(pose, twist, &pose.translation, &self.gravity);
        RobotTerms { phi, b, pose: *pose, v }
    }

    /// The spring-damper wrench on the end effector at E (the module's formula) for flange
    /// pose and twist `[ṗ_F; ω_F]` and end-effector pose and twist. Allocates nothing.
    pub fn wrench(&self, flange: &SE3, flange_twist: &Vec6, ee: &SE3, ee_twist: &Vec6) -> Vec6 {
        let r = *flange * self.rest;
        let e = vec6(&(r.translation - ee.translation), &log3(&(r.rotation * ee.rotation.transpose())));
        let wf = ang(flange_twist);
        let v_r = vec6(&(lin(flange_twist) + wf.cross(&(r.translation - flange.translation))), &wf);
        self.stiffness * e + self.damping * (v_r - ee_twist)
    }

    /// The flange pose at which the spring alone (no damping) transmits `f_cmd` to the end
    /// effector at `ee`: rest frame `R = (p_E + e_lin, exp(e_ang) R_E)`, `e = K⁻¹ f_cmd`,
    /// flange `= R ∘ rest⁻¹`. The arm tracks it (e.g. by operational-space control of the
    /// flange). Allocates nothing.
    pub fn flange_target(&self, f_cmd: &Vec6, ee: &SE3) -> SE3 {
        // A stiffness that is not SPD (a field set by hand) gives NaN, reported downstream as a
        // divergence rather than a panic.
        let e = match self.stiffness.cholesky() {
            Some(k) => k.solve(f_cmd),
            None => Vec6::repeat(f64::NAN),
        };
        let th = ang(&e);
        let angle = th.norm();
        let rot = if angle > 0.0 { crate::spatial::axis_angle(&(th / angle), angle) } else { nalgebra::Matrix3::identity() };
        let r = SE3::new(rot * ee.rotation, ee.translation + lin(&e));
        r * self.rest.inverse()
    }
}
