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
//! **Motion frame.** With [`MotionFrame::World`] the trajectory is a motion of the robot body
//! in the world, as above. A world-fixed path on a moving surface asks the robot, in the
//! constrained directions, for what the contact decides instead; as the surface turns, its
//! freedoms turn with it and mix that constrained error into the tracked one. With
//! [`MotionFrame::Surface`] the trajectory is the robot body's pose *relative to the contact
//! frame C* (fixed in the environment body: "a circle drawn on the plate"), which a contact
//! keeps within the freedoms. For C's pose `(R_s, o_s)` and the environment's twist
//! `vᵉ = [u_e; ω_s]` at P (measured kinematics, not dynamics):
//! `p_rel = R_sᵀ (p − o_s)`, `R_rel = R_sᵀ R`, `v_rel = R_sᵀ [ṗ − u_e; ω − ω_s]`, the PD gives
//! the desired relative classical acceleration `ā` (C's axes), and with
//! `c = [ω × ṗ − ω_s × u_e − 2 ω_s × (ṗ − u_e); −ω_s × ω]` (so that `[R_s ā] = aʳ − aᵉ + c`
//! for the spatial accelerations at P; exact for point and face contacts, whose relative
//! acceleration in C lies in the freedoms):
//! `u_m = S₁ᵀ [R_s ā] − T₁ᵀ c`. The relative motion then obeys `α̇ = α̇_des − T₁ᵀ aᵉ`
//! (`α̇ = S₁ᵀ (aʳ − aᵉ + c)`, the rates of the relative coordinates within the freedoms).
//!
//! **Constraint-motion feedforward** (Surface frame, optional). `T₁ᵀ aᵉ` is not small when the
//! surface itself accelerates in the constrained directions (a plate tilting under the tool):
//! the special basis is oblique, `S₂ = Φʳ T₂ (…)`, so the robot, made to follow the surface by
//! `a₂ʳ`, also slides relative to it. Splitting `aᵉ` orthogonally, `aᵉ = S₁ S₁ᵀ aᵉ + T₂ G⁻¹
//! T₂ᵀ aᵉ` (`G = T₂ᵀ T₂`, span T₂ = span S₁^⊥), the constrained part is known from the robot
//! alone: the contact gives `T₂ᵀ aᵉ = a₂ʳ + T₂ᵀ c`, and eq. (15) gives `a₂ʳ = Φ₂₂ʳ (u_f − f₂ᶜ)`
//! from the measured contact force (the wrist sensor, sampled once per control period by
//! [`HybridController::update_integral`]). Adding `T₁ᵀ T₂ G⁻¹ (a₂ʳ + T₂ᵀ c)` to `u_m` leaves
//! `α̇ = α̇_des − S₁ᵀ aᵉ`: only the environment's own acceleration *within* the freedoms
//! (the surface sliding or spinning under the tool, second order for a tilting plate) remains.
//! Since `f₂ᶜ` does not depend on `u_m` (eq. (12) with (13)), there is no algebraic loop; with
//! the force of the previous sample the error is the change of `a₂ʳ` over one period. When
//! the wrench applied to the robot body is not exactly `fʳ` (the compliant wrist transmits
//! `f_w`), eq. (15) reads `f₂ᶜ + Φ₂₂ʳ⁻¹ a₂ʳ = u_f + S₂ᵀ (f_w − fʳ)`, and the measured
//! transmission error ([`HybridController::measured_transmission`]) enters likewise.
//!
//! **Force channel**: `u_f = f₂_d(t) + k_i ∫ (f₂_d − f₂ᶜ) dt`; with `k_i = 0` it regulates
//! `f₂ᶜ + Φ₂₂ʳ⁻¹ a₂ʳ` exactly (eq. (15)); the integral is the slower outer loop on the
//! measured `f₂ᶜ` itself ([`HybridController::update_integral`], once per control period).
//! It must be slow: `f₂ᶜ` contains the robot's inertial term `−Φ₂₂ʳ⁻¹ a₂ʳ`, so the loop feeds
//! back acceleration. For robot effective mass `m_r` on an environment of mass `m_e`,
//! stiffness `k` and damping `b` in one constrained direction, the loop is stable iff
//! `b k + k_i b² + k_i² m_e b > k_i m_r k` (Routh); e.g. `k_i = 5 s⁻¹` destabilises the
//! Panda pressing on the shipped spring plate, `k_i = 0.5 s⁻¹` does not.

use crate::contact::change_of_basis::ChangeOfBasis;
use crate::contact::constraint::ContactGeometry;
use crate::linalg::llt::{block_cholesky, block_solve_vec};
use crate::contact::robot::RobotTerms;
use crate::contact::ContactError;
use crate::spatial::{ang, lin, log3, vec6, Vec6, SE3};
use super::reference::PoseReference;
use nalgebra::{Matrix3, Matrix6, Vector3};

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

/// `c` of the module notes: for the robot body's twist `v_r = [ṗ; ω]` and the environment
/// body's twist `v_e = [u_e; ω_s]` at P (world), `[R_s ā] = aʳ − aᵉ + c`, where `ā` is the
/// classical acceleration of the robot's point P and frame relative to a frame fixed in the
/// environment body (in that frame's axes) and `aʳ, aᵉ` the spatial accelerations at P:
/// `c = [ω × ṗ − ω_s × u_e − 2 ω_s × (ṗ − u_e); −ω_s × ω]`. Allocates nothing.
pub fn relative_acceleration_bias(v_r: &Vec6, v_e: &Vec6) -> Vec6 {
    let (pd, w, ue, ws) = (lin(v_r), ang(v_r), lin(v_e), ang(v_e));
    vec6(&(w.cross(&pd) - ws.cross(&ue) - ws.cross(&(pd - ue)) * 2.0), &(-ws.cross(&w)))
}

/// The environment's acceleration at P orthogonal to the freedoms, `T₂ G⁻¹ (a₂ʳ + T₂ᵀ c)`
/// with `a₂ʳ = Φ₂₂ʳ du`, `du = u_f − f₂ᶜ` (first d entries), `G = T₂ᵀ T₂` (module notes).
fn constrained_part(cb: &ChangeOfBasis, du: &Vec6, c: &Vec6) -> Vec6 {
    let d = cb.d();
    let t2 = cb.t2();
    let phi22 = cb.phi22();
    let mut y = Vec6::zeros();
    let mut gram = Matrix6::zeros();
    for i in 0..d {
        y[i] = t2.column(i).dot(c);
        for j in 0..d {
            y[i] += phi22[(i, j)] * du[j];
            gram[(i, j)] = t2.column(i).dot(&t2.column(j));
        }
    }
    // T₂ has full column rank (ChangeOfBasis checked it), so G is SPD for finite numbers;
    // non-finite ones give NaN, which the simulator reports as a divergence.
    let Ok(l) = block_cholesky(&gram, d) else {
        return Vec6::repeat(f64::NAN);
    };
    block_solve_vec(&l, d, &mut y);
    let mut out = Vec6::zeros();
    for i in 0..d {
        out += t2.column(i) * y[i];
    }
    out
}

/// A desired pose, twist `[ṗ; ω]` and classical acceleration `[p̈; ω̇]`, world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionTarget {
    /// Pose.
    pub pose: SE3,
    /// Twist.
    pub twist: Vec6,
    /// Classical acceleration.
    pub acc: Vec6,
}

/// A desired motion of the robot body's frame.
pub trait Trajectory {
    /// The target at time `t` (s).
    fn sample(&self, t: f64) -> MotionTarget;
}

/// Constant angular speed along a circle of `radius` about `center` in the plane normal to
/// `axis` (starting at `center + radius · u`, `u` ⟂ `axis`, turning positively about `axis`),
/// with a fixed orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Circle {
    /// Centre (m, world).
    pub center: Vector3<f64>,
    /// Normal of the circle's plane.
    pub axis: Vector3<f64>,
    /// Direction of the start point from the centre.
    pub u: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
    /// Time of one turn (s).
    pub period: f64,
    /// The fixed orientation (world).
    pub rotation: Matrix3<f64>,
}

impl Circle {
    /// The circle of `radius` about `center` in the plane normal to `axis`, starting at
    /// `center + radius · u`; `axis` and `u` are normalised here. Refused: a radius or period
    /// that is not finite and > 0, a centre that is not finite, an `axis` or `u` that is zero,
    /// not finite or not perpendicular to the other (|axis · u| > 1e-9 once normalised), a
    /// `rotation` that is not a rotation matrix.
    pub fn new(center: Vector3<f64>, axis: Vector3<f64>, u: Vector3<f64>, radius: f64, period: f64, rotation: Matrix3<f64>) -> Result<Self, ContactError> {
        for (what, value) in [("radius", radius), ("period", period)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ContactError::NotPositive { what, value });
            }
        }
        if let Some((index, &value)) = center.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(ContactError::NotFinite { what: "center", index, value });
        }
        let dot = axis.normalize().dot(&u.normalize()).abs();
        if !(axis.norm() > 0.0) || !(u.norm() > 0.0) || !(dot <= 1e-9) {
            return Err(ContactError::CircleAxes { dot });
        }
        if !((rotation.transpose() * rotation - Matrix3::identity()).abs().max() <= 1e-9 && rotation.determinant() > 0.0) {
            return Err(ContactError::NotRotation { what: "rotation" });
        }
        Ok(Self { center, axis: axis.normalize(), u: u.normalize(), radius, period, rotation })
    }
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

/// A circle or a pose reference: the trajectories a front end offers, as one type (the
/// reference's pose, twist and acceleration as its [`PoseReference::sample`] gives them).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum AnyTrajectory {
    /// A [`Circle`].
    Circle(Circle),
    /// A [`PoseReference`].
    Pose(PoseReference),
}

impl Trajectory for AnyTrajectory {
    fn sample(&self, t: f64) -> MotionTarget {
        match self {
            AnyTrajectory::Circle(c) => c.sample(t),
            AnyTrajectory::Pose(r) => {
                let s = r.sample(t);
                MotionTarget { pose: s.pose, twist: s.twist, acc: s.accel }
            }
        }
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
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ForceProfile {
    /// `f₂_d` at `t = 0`.
    pub start: Vec6,
    /// Rate of change of `f₂_d` (per s).
    pub rate: Vec6,
}

impl ForceProfile {
    /// A constant `f₂_d` (its length is d).
    pub fn constant(f2: &[f64]) -> Self {
        let mut start = Vec6::zeros();
        start.as_mut_slice()[..f2.len()].copy_from_slice(f2);
        Self { start, rate: Vec6::zeros() }
    }
    /// `f₂_d` at time `t` (s).
    pub fn at(&self, t: f64) -> Vec6 {
        self.start + self.rate * t
    }
}

/// Where a [`Trajectory`] is expressed (module notes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum MotionFrame {
    /// The robot body's motion in the world.
    #[default]
    World,
    /// The robot body's motion relative to the contact frame C, in C's coordinates.
    Surface,
}

crate::names::named!(MotionFrame { World => "world", Surface => "surface" });

/// HybridGains of [`HybridController`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct HybridGains {
    /// Translational and rotational PD gains of the motion channel.
    pub kp: f64,
    /// Translational damping gain.
    pub kd: f64,
    /// Rotational stiffness gain.
    pub kp_rot: f64,
    /// Rotational damping gain.
    pub kd_rot: f64,
    /// Integral gain of the outer force loop on `f₂ᶜ` (0: off).
    pub ki_force: f64,
}

impl HybridGains {
    /// The gains a front end uses for those not given (a contact scenario's `[controller]`):
    /// 400 and 40 for both motion channels, a force integral gain of 0.5 s⁻¹.
    pub const DEFAULT: HybridGains = HybridGains { kp: 400.0, kd: 40.0, kp_rot: 400.0, kd_rot: 40.0, ki_force: 0.5 };

    /// Check the gains: each finite and ≥ 0, in the order `kp`, `kd`, `kp_rot`, `kd_rot`,
    /// `ki_force` ([`ContactError::NotNonNegative`] naming the first that is not).
    pub fn check(&self) -> Result<(), ContactError> {
        for (what, value) in [("kp", self.kp), ("kd", self.kd), ("kp_rot", self.kp_rot), ("kd_rot", self.kd_rot), ("ki_force", self.ki_force)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ContactError::NotNonNegative { what, value });
            }
        }
        Ok(())
    }
}

/// What the controller computed at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    /// Motion-channel command.
    pub u_m: Vec6,
    /// Force-channel command.
    pub u_f: Vec6,
    /// The commanded wrench `fʳ` (eq. (13)).
    pub f_r: Vec6,
    /// Pose error `e` within the freedoms, `S₁ᵀ e` (first 6 − d entries).
    pub motion_error: Vec6,
}

/// The hybrid controller: motion PD within the freedoms, force feedforward on eq. (15) with an
/// optional integral outer loop, combined by eq. (13).
#[derive(Clone, Debug)]
pub struct HybridController<T: Trajectory> {
    /// Desired motion.
    pub trajectory: T,
    /// Desired `f₂ᶜ`.
    pub force: ForceProfile,
    /// Gains.
    pub gains: HybridGains,
    /// `∫ (f₂_d − f₂ᶜ) dt` (first d entries).
    pub integral: Vec6,
    /// Where the trajectory is expressed (default: the world).
    pub frame: MotionFrame,
    /// Constraint-motion feedforward (module notes; Surface frame only, default off).
    pub constraint_feedforward: bool,
    /// The last measured `f₂ᶜ` (first d entries), from [`update_integral`](Self::update_integral).
    pub measured_f2c: Option<Vec6>,
    /// The last measured `f_w − fʳ`, the wrench applied to the robot body minus the commanded
    /// one (zero for a rigid arm; the wrist's force sensor for a compliant wrist).
    pub measured_transmission: Vec6,
}

impl<T: Trajectory> HybridController<T> {
    /// A controller with the trajectory in the world frame and no feedforward.
    pub fn new(trajectory: T, force: ForceProfile, gains: HybridGains) -> Self {
        Self { trajectory, force, gains, integral: Vec6::zeros(), frame: MotionFrame::World, constraint_feedforward: false, measured_f2c: None, measured_transmission: Vec6::zeros() }
    }

    /// The same controller with the constraint-motion feedforward on or off (module notes).
    /// The feedforward needs the trajectory in the surface frame: set the frame first with
    /// [`in_frame`](Self::in_frame); turning it on for [`MotionFrame::World`] is a
    /// [`ContactError::FeedforwardNeedsSurfaceFrame`].
    pub fn with_constraint_feedforward(mut self, on: bool) -> Result<Self, ContactError> {
        if on && self.frame != MotionFrame::Surface {
            return Err(ContactError::FeedforwardNeedsSurfaceFrame);
        }
        self.constraint_feedforward = on;
        Ok(self)
    }

    /// The same controller with the trajectory expressed in `frame`.
    pub fn in_frame(mut self, frame: MotionFrame) -> Self {
        self.frame = frame;
        self
    }

    /// `u_m`, `u_f` and `fʳ` (eq. (13)) at time `t` for the robot body's `robot` terms, the
    /// contact geometry and the special basis `cb` of `(Φʳ, Sᶜ)`, for an environment at rest
    /// at P (see [`control_moving`](Self::control_moving)). Allocates nothing.
    pub fn control(&self, t: f64, robot: &RobotTerms, geom: &ContactGeometry, cb: &ChangeOfBasis) -> ControlOutput {
        self.control_moving(t, robot, geom, &Vec6::zeros(), cb)
    }

    /// [`control`](Self::control) for an environment whose body moves with twist `v_e`
    /// (world-aligned at P, `[u_e; ω_s]`); `v_e` enters only with [`MotionFrame::Surface`].
    /// Allocates nothing.
    pub fn control_moving(&self, t: f64, robot: &RobotTerms, geom: &ContactGeometry, v_e: &Vec6, cb: &ChangeOfBasis) -> ControlOutput {
        let g = &self.gains;
        let target = self.trajectory.sample(t);
        let (p, r) = (robot.pose.translation, robot.pose.rotation);
        let (pd, w) = (lin(&robot.v), ang(&robot.v));
        let s1 = geom.sc.padded();
        let pd_gains = |e: &Vec6, ed: &Vec6| vec6(&(lin(e) * g.kp + lin(ed) * g.kd), &(ang(e) * g.kp_rot + ang(ed) * g.kd_rot));
        let mut u_f = self.force.at(t) + self.integral * g.ki_force;
        for i in cb.d()..6 {
            u_f[i] = 0.0;
        }
        let (u_m, e_world) = match self.frame {
            MotionFrame::World => {
                let e = vec6(&(target.pose.translation - p), &log3(&(target.pose.rotation * r.transpose())));
                let ed = target.twist - robot.v;
                let a_des = target.acc + pd_gains(&e, &ed) - vec6(&w.cross(&pd), &Vector3::zeros());
                (s1.tr_mul(&a_des), e)
            }
            MotionFrame::Surface => {
                let rs = geom.frame.rotation;
                let (ue, ws) = (lin(v_e), ang(v_e));
                let slip = pd - ue;
                let p_rel = rs.tr_mul(&(p - geom.frame.translation));
                let r_rel = rs.tr_mul(&r);
                let v_rel = vec6(&rs.tr_mul(&slip), &rs.tr_mul(&(w - ws)));
                let e = vec6(&(target.pose.translation - p_rel), &log3(&(target.pose.rotation * r_rel.transpose())));
                let a_rel = target.acc + pd_gains(&e, &(target.twist - v_rel));
                let a_world = vec6(&(rs * lin(&a_rel)), &(rs * ang(&a_rel)));
                let c = relative_acceleration_bias(&robot.v, v_e);
                let mut u_m = s1.tr_mul(&a_world);
                // −T₁ᵀ c, and the feedforward T₁ᵀ T₂ G⁻¹ (a₂ʳ + T₂ᵀ c) with a₂ʳ = Φ₂₂ (u_f − f₂ᶜ).
                let mut corr = -c;
                if let (true, Some(f2c)) = (self.constraint_feedforward, self.measured_f2c.as_ref()) {
                    let mut du = u_f - f2c;
                    for i in 0..cb.d() {
                        du[i] += cb.s2().column(i).dot(&self.measured_transmission);
                    }
                    corr += constrained_part(cb, &du, &c);
                }
                for j in 0..cb.freedoms() {
                    u_m[j] += cb.t1().column(j).dot(&corr);
                }
                (u_m, vec6(&(rs * lin(&e)), &(rs * ang(&e))))
            }
        };
        let f_r = hybrid_force(cb, &robot.b, &u_m, &u_f);
        ControlOutput { u_m, u_f, f_r, motion_error: s1.tr_mul(&e_world) }
    }

    /// Once per control period, for a measured `f₂ᶜ` (first d entries): the outer loop's
    /// `∫ += dt (f₂_d(t) − f₂ᶜ)`, and `f₂ᶜ` kept for the constraint-motion feedforward.
    pub fn update_integral(&mut self, t: f64, dt: f64, f2c: &Vec6, d: usize) {
        let mut m = Vec6::zeros();
        m.rows_mut(0, d).copy_from(&f2c.rows(0, d));
        self.measured_f2c = Some(m);
        let fd = self.force.at(t);
        for i in 0..d {
            self.integral[i] += dt * (fd[i] - f2c[i]);
        }
    }
}

/// A null-space posture task for a redundant arm: `τ₀ = −k_p (q − q_rest) − k_d q̇`, applied
/// through `1 − Jᵀ Λ J D⁻¹` so that it does not change `aʳ`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Posture {
    /// Rest configuration.
    pub q_rest: Vec<f64>,
    /// Stiffness gain.
    pub kp: f64,
    /// Damping gain.
    pub kd: f64,
}

impl Posture {
    /// The stiffness gain a front end uses when none is given (a contact scenario's
    /// `robot.posture_kp`).
    pub const DEFAULT_KP: f64 = 20.0;
    /// The damping gain a front end uses when none is given (`robot.posture_kd`).
    pub const DEFAULT_KD: f64 = 5.0;

    /// `τ₀` into `out` (length n). Allocates nothing.
    pub fn torque(&self, q: &[f64], qd: &[f64], out: &mut [f64]) {
        for i in 0..out.len() {
            out[i] = -self.kp * (q[i] - self.q_rest[i]) - self.kd * qd[i];
        }
    }
}
