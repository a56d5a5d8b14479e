//! Hybrid motion/force control, Featherstone §6:
//!
//! ```text
//! fʳ = Φʳ⁻¹ (S₁ u_m − bʳ) + T₂ u_f        (13)
//! a₁ʳ = u_m                               (14)   closed loop, for any environment
//! f₂ᶜ + Φ₂₂ʳ⁻¹ a₂ʳ = u_f                  (15)
//! ```
//! The controller uses only the robot's model (`Φʳ`, `bʳ`, its pose and twist) and the
//! contact's geometry (`Sᶜ`, `T₂`: the paper assumes the constraints are known), never the
//! environment's dynamics.
//!
//! **Motion channel** (trajectory tracking within the freedoms): a desired spatial
//! acceleration from a PD on the pose error, `e = [p_d − p; log(R_d Rᵀ)]`,
//! `ẽ = [ṗ_d − ṗ; ω_d − ω]`,
//! `a_des = [p̈_d + K_d ẽ_lin + K_p e_lin − ω × ṗ;  ω̇_d + K_dr ẽ_ang + K_pr e_ang]` (classical
//! to spatial at P), then `u_m = S₁ᵀ a_des`: the coordinates, in the basis S₁, of the part of
//! `a_des` within the freedoms (S₁ has orthonormal columns), since `T₁ᵀ S₁ = 1`. Errors in the
//! constrained directions are ignored (the contact decides them).
//!
//! **Force channel**: `u_f = f₂_d(t) + k_i ∫ (f₂_d − f₂ᶜ) dt`; with `k_i = 0` it regulates
//! `f₂ᶜ + Φ₂₂ʳ⁻¹ a₂ʳ` exactly (eq. (15)); the integral is the slower outer loop on the
//! measured `f₂ᶜ` itself ([`HybridController::update_integral`], once per control period).
//! It must be slow: `f₂ᶜ` contains the robot's inertial term `−Φ₂₂ʳ⁻¹ a₂ʳ`, so the loop feeds
//! back acceleration. For robot effective mass `m_r` on an environment of mass `m_e`,
//! stiffness `k` and damping `b` in one constrained direction, the loop is stable iff
//! `b k + k_i b² + k_i² m_e b > k_i m_r k` (Routh); e.g. `k_i = 5 s⁻¹` destabilises the
//! Panda pressing on the shipped spring plate, `k_i = 0.5 s⁻¹` does not.

use super::change_of_basis::ChangeOfBasis;
use super::constraint::ContactGeometry;
use super::robot::RobotTerms;
use crate::spatial::{ang, lin, log3, vec6, Vec6, SE3};
use nalgebra::{Matrix3, Vector3};

/// Eq. (13): `fʳ = Φʳ⁻¹ (S₁ u_m − bʳ) + T₂ u_f` (`u_m`: first 6 − d entries used, `u_f`: first d).
/// Allocates nothing.
pub fn hybrid_force(cb: &ChangeOfBasis, b_r: &Vec6, u_m: &Vec6, u_f: &Vec6) -> Vec6 {
    let k = cb.freedoms();
    let d = cb.d();
    let mut s1u = -b_r;
    for j in 0..k {
        s1u += cb.s1().column(j) * u_m[j];
    }
    let mut f = cb.phi_r_solve(&s1u);
    for j in 0..d {
        f += cb.t2().column(j) * u_f[j];
    }
    f
}

/// A desired pose, twist `[ṗ; ω]` and classical acceleration `[p̈; ω̇]`, world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionTarget {
    pub pose: SE3,
    pub twist: Vec6,
    pub acc: Vec6,
}

/// A desired motion of the robot body's frame.
pub trait Trajectory {
    fn sample(&self, t: f64) -> MotionTarget;
}

/// Constant angular speed along a circle of `radius` about `center` in the plane normal to
/// `axis` (starting at `center + radius · u`, `u` ⟂ `axis`, turning positively about `axis`),
/// with a fixed orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    pub center: Vector3<f64>,
    pub axis: Vector3<f64>,
    pub u: Vector3<f64>,
    pub radius: f64,
    pub period: f64,
    pub rotation: Matrix3<f64>,
}

impl Trajectory for Circle {
    fn sample(&self, t: f64) -> MotionTarget {
        let w = 2.0 * std::f64::consts::PI / self.period;
        let (u, v) = (self.u, self.axis.cross(&self.u));
        let (s, c) = (w * t).sin_cos();
        let r = self.radius;
        let p = self.center + (u * c + v * s) * r;
        let pd = (-u * s + v * c) * (r * w);
        let pdd = -(u * c + v * s) * (r * w * w);
        let z = Vector3::zeros();
        MotionTarget { pose: SE3::new(self.rotation, p), twist: vec6(&pd, &z), acc: vec6(&pdd, &z) }
    }
}

/// Holding one pose.
impl Trajectory for SE3 {
    fn sample(&self, _t: f64) -> MotionTarget {
        MotionTarget { pose: *self, twist: Vec6::zeros(), acc: Vec6::zeros() }
    }
}

/// Desired `f₂ᶜ`: `start + rate · t` (first d entries).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ForceProfile {
    pub start: Vec6,
    pub rate: Vec6,
}

impl ForceProfile {
    pub fn constant(f2: &[f64]) -> Self {
        let mut start = Vec6::zeros();
        start.as_mut_slice()[..f2.len()].copy_from_slice(f2);
        Self { start, rate: Vec6::zeros() }
    }
    pub fn at(&self, t: f64) -> Vec6 {
        self.start + self.rate * t
    }
}

/// Gains of [`HybridController`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Translational and rotational PD gains of the motion channel.
    pub kp: f64,
    pub kd: f64,
    pub kp_rot: f64,
    pub kd_rot: f64,
    /// Integral gain of the outer force loop on `f₂ᶜ` (0: off).
    pub ki_force: f64,
}

/// What the controller computed at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    pub u_m: Vec6,
    pub u_f: Vec6,
    pub f_r: Vec6,
    /// Pose error `e` within the freedoms, `S₁ᵀ e` (first 6 − d entries).
    pub motion_error: Vec6,
}

/// The hybrid controller: motion PD within the freedoms, force feedforward on eq. (15) with an
/// optional integral outer loop, combined by eq. (13).
#[derive(Clone, Debug)]
pub struct HybridController<T: Trajectory> {
    pub trajectory: T,
    pub force: ForceProfile,
    pub gains: Gains,
    /// `∫ (f₂_d − f₂ᶜ) dt` (first d entries).
    pub integral: Vec6,
}

impl<T: Trajectory> HybridController<T> {
    pub fn new(trajectory: T, force: ForceProfile, gains: Gains) -> Self {
        Self { trajectory, force, gains, integral: Vec6::zeros() }
    }

    /// `u_m`, `u_f` and `fʳ` (eq. (13)) at time `t` for the robot body's `robot` terms, the
    /// contact geometry and the special basis `cb` of `(Φʳ, Sᶜ)`. Allocates nothing.
    pub fn control(&self, t: f64, robot: &RobotTerms, geom: &ContactGeometry, cb: &ChangeOfBasis) -> ControlOutput {
        let g = &self.gains;
        let target = self.trajectory.sample(t);
        let (p, r) = (robot.pose.translation, robot.pose.rotation);
        let e = vec6(&(target.pose.translation - p), &log3(&(target.pose.rotation * r.transpose())));
        let ed = target.twist - robot.v;
        let w = ang(&robot.v);
        let a_lin = lin(&target.acc) + lin(&ed) * g.kd + lin(&e) * g.kp - w.cross(&lin(&robot.v));
        let a_ang = ang(&target.acc) + ang(&ed) * g.kd_rot + ang(&e) * g.kp_rot;
        let a_des = vec6(&a_lin, &a_ang);
        let s1 = geom.sc.padded();
        let u_m = s1.tr_mul(&a_des);
        let mut u_f = self.force.at(t) + self.integral * g.ki_force;
        for i in cb.d()..6 {
            u_f[i] = 0.0;
        }
        let f_r = hybrid_force(cb, &robot.b, &u_m, &u_f);
        ControlOutput { u_m, u_f, f_r, motion_error: s1.tr_mul(&e) }
    }

    /// Outer loop: `∫ += dt (f₂_d(t) − f₂ᶜ)` for a measured `f₂ᶜ` (first d entries).
    pub fn update_integral(&mut self, t: f64, dt: f64, f2c: &Vec6, d: usize) {
        let fd = self.force.at(t);
        for i in 0..d {
            self.integral[i] += dt * (fd[i] - f2c[i]);
        }
    }
}

/// A null-space posture task for a redundant arm: `τ₀ = −k_p (q − q_rest) − k_d q̇`, applied
/// through `1 − Jᵀ Λ J D⁻¹` so that it does not change `aʳ`.
#[derive(Clone, Debug, PartialEq)]
pub struct Posture {
    pub q_rest: Vec<f64>,
    pub kp: f64,
    pub kd: f64,
}

impl Posture {
    /// `τ₀` into `out` (length n). Allocates nothing.
    pub fn torque(&self, q: &[f64], qd: &[f64], out: &mut [f64]) {
        for i in 0..out.len() {
            out[i] = -self.kp * (q[i] - self.q_rest[i]) - self.kd * qd[i];
        }
    }
}
