//! Unseren's decoupled position / internal-force controller (Part 2 eqs. (22)–(25),
//! docs/theory.md §5): `τ = τᵖ + τˢ` with
//!
//! - `τᵖ = −D* (Π Ȧ* q̇ + Σ Ḃ q̇) + H_B* q̇ + C + H_A*` (22),
//! - `τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ` (23),
//!
//! so that with a perfect model `ν̇ = τ₂ˢ` (24) and `ε = τ₁ˢ` (25). Everything is computed from
//! the controller's own [`DualArmModel`], which may differ from the simulated plant.
//!
//! Any k ≥ 2 arms: ε and `τ₁ˢ` have the 6(k − 1) components of the star basis (block j − 2 is
//! arm j's internal wrench, docs/theory.md §3.6), `τ₂ˢ` the `N − 6(k − 1)` pseudo-accelerations.
//! One body for every k, compiled with k fixed for two to four arms, as the model's.

use super::internal_force::{self, ForcePolicy, ForcePolicyError, ForceReport, InternalForcePolicy, LoadDistribution, PolicyWorkspace};
use super::reference::{PoseReference, PoseSample, Schedule, WrenchReference};
use crate::closed_chain::reduction::reduce_after_terms;
use crate::closed_chain::terms::{bias_terms, d_star_mul, inertia_matrix_into, object_terms};
use crate::data::Data;
use crate::closed_chain::{kinematic_terms, reduce, BChoice, DualArmData, DualArmModel, Reduction};
use crate::closed_chain::ClosedChainError;
use crate::closed_chain::model::by_arm_count;
use super::damping::{check_damping, DampingError};
use crate::spatial::{log3, vec6, Vec6, SE3};
use nalgebra::{DVector, DVectorView};

// Saving and restoring a controller's run state (a separate impl block).
mod state;
// The exact derivatives of the law's torque (a separate impl block).
pub mod derivatives;

/// Which pseudovelocities the motion channel servos.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum MotionReduction {
    /// `ν = [v_c; R q̇]`: object pose tracking plus a posture hold of the redundancy joints
    /// (the default).
    #[default]
    Object,
    /// `ν` = independent joint velocities (coordinate partitioning): a joint posture hold.
    Joints,
}

crate::names::named!(MotionReduction { Object => "object", Joints => "joints" });

/// Gains of the two channels (diagonal, per axis; [linear; angular]).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Gains {
    /// Object pose: `ν̇ = a_d + K_d (v_d − v) + K_p e`.
    pub kp: Vec6,
    /// Object pose: the damping gains `K_d` (1/s).
    pub kd: Vec6,
    /// Internal wrench: `τ₁ˢ = ε_d + K_i ∫ (ε_d − ε_m) dt` (per axis, the same for every arm
    /// j ≥ 2's block of ε).
    pub ki: Vec6,
    /// Posture of the redundancy (or independent) joints: `K_p,q (q_ref − q) − K_d,q q̇`.
    pub posture_kp: f64,
    /// Posture: the damping gain `K_d,q`.
    pub posture_kd: f64,
}

impl Default for Gains {
    /// 10 rad/s critically damped pose servo, 5 rad/s posture servo, integral gain 5 /s.
    fn default() -> Self {
        Gains {
            kp: Vec6::repeat(100.0),
            kd: Vec6::repeat(20.0),
            ki: Vec6::repeat(5.0),
            posture_kp: 25.0,
            posture_kd: 10.0,
        }
    }
}

/// A gain of [`Gains`] that is negative or not finite.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("{what}: gains must be finite and ≥ 0, got {value} at index {index}")]
pub struct GainError {
    /// The gain: `kp`, `kd`, `ki`, `posture_kp` or `posture_kd`.
    pub what: &'static str,
    /// The axis (0 for a posture gain).
    pub index: usize,
    /// The value given.
    pub value: f64,
}

impl Gains {
    /// Check one gain (of [`Self::kp`], [`Self::kd`], [`Self::ki`] per axis, or a posture gain):
    /// every entry finite and ≥ 0.
    pub fn check_gain(what: &'static str, gain: &[f64]) -> Result<(), GainError> {
        match gain.iter().position(|k| !(k.is_finite() && *k >= 0.0)) {
            None => Ok(()),
            Some(index) => Err(GainError { what, index, value: gain[index] }),
        }
    }

    /// Check every gain, in the order `kp`, `kd`, `ki`, `posture_kp`, `posture_kd`.
    pub fn check(&self) -> Result<(), GainError> {
        Self::check_gain("kp", self.kp.as_slice())?;
        Self::check_gain("kd", self.kd.as_slice())?;
        Self::check_gain("ki", self.ki.as_slice())?;
        Self::check_gain("posture_kp", &[self.posture_kp])?;
        Self::check_gain("posture_kd", &[self.posture_kd])
    }
}

/// What the last [`DecoupledController::torque`] call saw and commanded.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Diagnostics {
    /// Time of the call (s).
    pub time: f64,
    /// The load distribution `c₁` used.
    pub c1: f64,
    /// The reference and the object pose error `e = [p_d − p; log(R_d Rᵀ)]`.
    pub reference: PoseSample,
    /// The object's pose.
    pub object_pose: SE3,
    /// The object pose error `e`.
    pub pose_error: Vec6,
    /// `ε_d` (world) and the `ε_m` computed from the measured wrenches, if any. With k > 2 arms
    /// these three are arm 2's block; every block: [`DecoupledController::eps_desired`],
    /// [`DecoupledController::eps_measured`], [`DecoupledController::integral`].
    pub eps_desired: Vec6,
    /// `ε_m`, if wrenches were measured.
    pub eps_measured: Option<Vec6>,
    /// The integral `∫ (ε_d − ε_m) dt` (world).
    pub integral: Vec6,
    /// What the force policy chose ([`ForcePolicy`]; with the default policy its status is
    /// `Fixed`, its `c1` the schedule's and its `eps` the reference).
    pub force: ForceReport,
}

/// The decoupled controller with its references, gains and load-distribution schedule.
#[derive(Debug)]
pub struct DecoupledController {
    model: DualArmModel,
    data: DualArmData,
    red: Reduction,
    choice: BChoice,
    kind: MotionReduction,
    /// Gains of both channels.
    pub gains: Gains,
    /// The object pose trajectory.
    pub pose: PoseReference,
    /// The internal-wrench reference `ε_d` (object frame): arm 2's block `ε_2,d` (all of it for
    /// two arms).
    pub eps_ref: WrenchReference,
    /// The references of arms 3…k's blocks `ε_j,d` (k − 2 entries; none for two arms), by
    /// default zero ([`Self::set_eps_ref`]).
    eps_ref_arms: Vec<WrenchReference>,
    /// The load distribution `c₁` over time (two arms; with k > 2 the model's shares are kept
    /// and only their constant `c₁` is accepted).
    pub c1: Schedule,
    /// Targets of the joints B selects (their values at construction).
    pub posture: Vec<f64>,
    /// `∫ (ε_d − ε_m) dt` (6(k − 1), world).
    integral: DVector<f64>,
    last_time: Option<f64>,
    /// The last call's `ε_d` (world) and `ε_m` (6(k − 1) each; `ε_m` valid when `measured`),
    /// and `τ₁ˢ`.
    eps_d: DVector<f64>,
    eps_m: DVector<f64>,
    measured: bool,
    tau1s: DVector<f64>,
    tau_p: DVector<f64>,
    tau_s: DVector<f64>,
    tau: DVector<f64>,
    tau2s: DVector<f64>,
    /// `[a; b]` (N, `a` of 6(k − 1)) and `T⁻¹ [a; b]`: the law needs only products with T⁻¹,
    /// never Π, Σ.
    t_rhs: DVector<f64>,
    t_sol: DVector<f64>,
    /// What the last call saw and commanded.
    pub last: Option<Diagnostics>,
    /// `data.d_star` is at the last evaluated state (the law itself only multiplies by D*,
    /// blockwise).
    d_star: bool,
    policy: ForcePolicy,
    policy_ws: PolicyWorkspace,
    /// The `ε_d` (schedule's parametrisation) commanded at the last call of a non-default
    /// policy: the integral's `ε_d` at the next call.
    last_eps_e: Option<Vec6>,
    /// The viscous joint damping the law cancels (N12; `None`: none).
    damping: Option<Vec<f64>>,
    /// The configuration the pseudovelocities were picked at ([`Self::q0`]).
    q0: Vec<f64>,
}

impl Clone for DecoupledController {
    /// The same controller (model, pseudovelocity choice, gains, references, posture targets,
    /// force policy with its warm start, damping compensation and integral state) with fresh
    /// workspaces.
    fn clone(&self) -> Self {
        let n = self.model.dof();
        Self {
            model: self.model.clone(),
            data: DualArmData::new(&self.model),
            red: {
                let mut red = Reduction::new(&self.model);
                red.kind = self.red.kind;
                red.selection = self.red.selection.clone();
                red
            },
            choice: self.choice.clone(),
            kind: self.kind,
            gains: self.gains.clone(),
            pose: self.pose.clone(),
            eps_ref: self.eps_ref.clone(),
            eps_ref_arms: self.eps_ref_arms.clone(),
            c1: self.c1.clone(),
            posture: self.posture.clone(),
            integral: self.integral.clone(),
            last_time: self.last_time,
            eps_d: self.eps_d.clone(),
            eps_m: self.eps_m.clone(),
            measured: self.measured,
            tau1s: DVector::zeros(self.model.constraint_dim()),
            tau_p: DVector::zeros(n),
            tau_s: DVector::zeros(n),
            tau: DVector::zeros(n),
            tau2s: DVector::zeros(n - self.model.constraint_dim()),
            t_rhs: DVector::zeros(n),
            t_sol: DVector::zeros(n),
            last: self.last.clone(),
            d_star: false,
            policy: self.policy.clone(),
            policy_ws: self.policy_ws.clone(),
            last_eps_e: self.last_eps_e,
            damping: self.damping.clone(),
            q0: self.q0.clone(),
        }
    }
}

impl DecoupledController {
    /// A controller for the closed chain `model` (its own model of the plant), with the
    /// pseudovelocities picked at the configuration `q0` and kept fixed. By default it holds
    /// the object where it is at `q0`, commands no internal wrench and keeps `model.c1()` (the
    /// model's shares with k > 2 arms). Any k ≥ 2.
    pub fn new(model: DualArmModel, kind: MotionReduction, q0: &[f64]) -> Result<Self, ClosedChainError> {
        let n = model.dof();
        let m = model.constraint_dim();
        let mut data = DualArmData::new(&model);
        let mut red = Reduction::new(&model);
        let zero = vec![0.0; n];
        let pick = match kind {
            MotionReduction::Object => BChoice::Object(None),
            MotionReduction::Joints => BChoice::Joints(None),
        };
        reduce(&model, &mut data, q0, &zero, &pick, &mut red)?;
        let choice = red.choice();
        let posture = red.selection.iter().map(|&j| q0[j]).collect();
        let hold = PoseReference::Hold(data.object_pose);
        let c1 = Schedule::Constant(model.c1());
        Ok(Self {
            data,
            red,
            choice,
            kind,
            gains: Gains::default(),
            pose: hold,
            eps_ref: WrenchReference::Constant(Vec6::zeros()),
            eps_ref_arms: vec![WrenchReference::Constant(Vec6::zeros()); model.arm_count() - 2],
            c1,
            posture,
            integral: DVector::zeros(m),
            last_time: None,
            eps_d: DVector::zeros(m),
            eps_m: DVector::zeros(m),
            measured: false,
            tau1s: DVector::zeros(m),
            tau_p: DVector::zeros(n),
            tau_s: DVector::zeros(n),
            tau: DVector::zeros(n),
            tau2s: DVector::zeros(n - m),
            t_rhs: DVector::zeros(n),
            t_sol: DVector::zeros(n),
            last: None,
            d_star: true,
            policy: ForcePolicy::for_model(&model, InternalForcePolicy::Fixed, LoadDistribution::Schedule),
            policy_ws: PolicyWorkspace::new(&model),
            last_eps_e: None,
            damping: None,
            q0: q0.to_vec(),
            model,
        })
    }

    /// The controller's own model of the plant.
    pub fn model(&self) -> &DualArmModel {
        &self.model
    }
    /// The configuration given to [`Self::new`], at which the pseudovelocities were picked
    /// (and [`Self::selection`] checked).
    pub fn q0(&self) -> &[f64] {
        &self.q0
    }
    /// Which pseudovelocities the controller uses.
    pub fn kind(&self) -> MotionReduction {
        self.kind
    }
    /// The joints whose velocities complete ν (redundancy joints for `Object`, independent
    /// joints for `Joints`).
    pub fn selection(&self) -> &[usize] {
        &self.red.selection
    }
    /// The reduction at the last evaluated state: B, `Ḃ q̇`, T, ν and `T⁻¹ = [Π, Σ]`. The control
    /// law itself only solves with T's factorisation; `T⁻¹` is formed here, on the first request
    /// after each evaluation (hence `&mut self`).
    pub fn reduction(&mut self) -> &Reduction {
        self.red.form_inverse();
        &self.red
    }
    /// The controller's closed-chain terms at the last evaluated state. The law only multiplies
    /// by `D*` (blockwise, eq. (8)); `D*` itself is formed here, on the first request after each
    /// evaluation (hence `&mut self`).
    pub fn data(&mut self) -> &DualArmData {
        if !self.d_star {
            inertia_matrix_into(&self.model, &mut self.data);
            self.d_star = true;
        }
        &self.data
    }
    /// Forget the integral of the internal-wrench error.
    pub fn reset(&mut self) {
        self.integral.fill(0.0);
        self.measured = false;
        self.last_time = None;
        self.last = None;
        self.last_eps_e = None;
        self.policy_ws.cold();
        if let Some(mw) = self.policy_ws.multi.as_mut() {
            mw.has_plan = false;
        }
    }

    /// The force policy (how `ε_d` and `c₁` are chosen; [`internal_force`]).
    pub fn force_policy(&self) -> &ForcePolicy {
        &self.policy
    }
    /// Solve the force policy's program again at the state of the last [`Self::torque`] call
    /// (warm-started from that solve; the same answer): what one step's policy costs, for
    /// benchmarks. `None` before a call with a non-default policy. Allocates nothing.
    pub fn resolve_force_policy(&mut self) -> Option<ForceReport> {
        if self.model.arm_count() == 2 {
            internal_force::resolve(&mut self.policy_ws, &self.policy, &self.model, &self.data)
        } else {
            internal_force::resolve_multi(&mut self.policy_ws, &self.policy, &self.model, &self.data)
        }
    }
    /// The last plan of a non-default force policy with k ≥ 3 arms: the shares `c_i` (k, on the
    /// simplex) and the internal wrench `ε_d` (6(k − 1), world, star basis) in the
    /// parametrisation of those shares. `None` for two arms (their plan is the report's `c1` and
    /// `eps`, [`Diagnostics::force`]) and before the first such call.
    pub fn force_plan(&self) -> Option<(&[f64], &[f64])> {
        let mw = self.policy_ws.multi.as_deref()?;
        mw.has_plan.then_some((mw.shares.as_slice(), mw.eps.as_slice()))
    }
    /// The last plan's `ε_d` in the controller model's shares' parametrisation (6(k − 1), world;
    /// what the law commands before the integral; k ≥ 3 arms, as [`Self::force_plan`]).
    pub fn force_plan_eps_commanded(&self) -> Option<&[f64]> {
        let mw = self.policy_ws.multi.as_deref()?;
        mw.has_plan.then_some(mw.eps_e.as_slice())
    }
    /// Check the last call's plan against the margins the plant realised at that call's state
    /// (`realised[i]`: grasp i's margin, one per arm, +∞ for a rigid grasp; [`internal_force::verify`]): a
    /// solved plan of the friction policy that a grasp missed by more than
    /// [`internal_force::MARGIN_TOLERANCE`] is reported [`internal_force::PolicyStatus::Violated`]
    /// from then on (`last`, the record). The simulator calls it at every evaluated state;
    /// returns whether the report changed. Allocates nothing.
    pub fn verify_force_policy(&mut self, realised: &[f64]) -> bool {
        match self.last.as_mut() {
            Some(d) => internal_force::verify(&mut d.force, &self.policy, realised),
            None => false,
        }
    }
    /// Set the force policy, after checking its figures. The default ([`ForcePolicy::default`])
    /// is the fixed reference with the `c1` schedule: the law of eqs. (22)–(23) unchanged. The
    /// policy's contacts are one per arm (empty: every grasp rigid, filled in here; another
    /// length is [`ForcePolicyError::ContactCount`]). The other policies plan any k up to
    /// [`internal_force::MAX_POLICY_ARMS`] grasps ([`ForcePolicyError::TooManyArms`] beyond).
    /// The error leaves the policy unchanged.
    pub fn set_force_policy(&mut self, mut policy: ForcePolicy) -> Result<(), ForcePolicyError> {
        policy.check()?;
        let k = self.model.arm_count();
        if policy.contacts.is_empty() {
            policy.contacts = vec![crate::closed_chain::GraspContact::Rigid; k];
        }
        if policy.contacts.len() != k {
            return Err(ForcePolicyError::ContactCount { expected: k, got: policy.contacts.len() });
        }
        if !policy.is_default() && k > internal_force::MAX_POLICY_ARMS {
            return Err(ForcePolicyError::TooManyArms { got: k, max: internal_force::MAX_POLICY_ARMS });
        }
        self.policy = policy;
        self.policy_ws.qp.cold();
        Ok(())
    }

    /// The viscous joint damping the law cancels ([`Self::set_damping_compensation`]).
    pub fn damping_compensation(&self) -> Option<&[f64]> {
        self.damping.as_deref()
    }

    /// Cancel a viscous joint damping `D` (N·m·s/rad or N·s/m, one value per joint, N12, each
    /// finite and ≥ 0): the law adds `D q̇` to its torque. A plant whose joints have this
    /// damping ([`crate::sim::SimOptions::damping`]; by default the URDF's) then moves, and
    /// its grasps are loaded, as an undamped plant under the law without it: with a perfect
    /// model the motion is decoupled and the internal wrench and the force policy's margins
    /// are those planned. `None` (the default) is the law of eqs. (22)–(23) as written, which
    /// leaves the damping to the feedback. The error leaves the compensation unchanged.
    pub fn set_damping_compensation(&mut self, damping: Option<Vec<f64>>) -> Result<(), DampingError> {
        if let Some(d) = &damping {
            check_damping(d, self.model.dof())?;
        }
        self.damping = damping;
        Ok(())
    }

    /// `τ += D q̇` with the compensated damping, if any.
    fn add_damping(damping: &Option<Vec<f64>>, qd: &[f64], tau: &mut DVector<f64>) {
        if let Some(d) = damping {
            for ((x, d), v) in tau.iter_mut().zip(d).zip(qd) {
                *x += d * v;
            }
        }
    }

    /// The terms and the factored reduction at `(q, q̇)` (no `T⁻¹`).
    fn evaluate(&mut self, q: &[f64], qd: &[f64]) -> Result<(), ClosedChainError> {
        kinematic_terms(&self.model, &mut self.data, q, qd);
        self.after_kinematic_terms(qd)
    }

    /// [`Self::evaluate`] after [`kinematic_terms`]: C, `H_A*`, `H_B* q̇` (not `D*`), then B, T,
    /// T's factorisation and ν.
    fn after_kinematic_terms(&mut self, qd: &[f64]) -> Result<(), ClosedChainError> {
        bias_terms(&self.model, &mut self.data);
        self.d_star = false;
        reduce_after_terms(&self.model, &self.data, qd, &self.choice, &mut self.red)
    }

    /// `t_sol = T⁻¹ [a; b]` for `a = t_rhs[..6(k − 1)]`, `b` the rest.
    fn solve_t(&mut self) {
        self.red.solve(self.t_rhs.as_slice(), self.t_sol.as_mut_slice());
    }

    /// `D* u + C + H_A* + H_B* q̇ + A*ᵀ τ₁ˢ` into `out` (`D* u` blockwise, [`d_star_mul`];
    /// `τ₁ˢ` of 6(k − 1)). With `u = T⁻¹ [−Ȧ* q̇; τ₂ˢ − Ḃ q̇]` this is the whole law `τᵖ + τˢ`;
    /// with `τ₁ˢ = 0` and `u = −(Π Ȧ* q̇ + Σ Ḃ q̇)` it is τᵖ. One body for every k, compiled
    /// with k fixed for two to four arms ([`by_arm_count`]).
    fn law(model: &DualArmModel, data: &DualArmData, u: &DVector<f64>, bias: bool, tau1s: &[f64], out: &mut DVector<f64>) {
        by_arm_count!(model.arm_count(), law_fixed, law_n(model, data, u, bias, tau1s, out))
    }

    /// `-Ȧ* q̇` into `t_rhs[..6(k − 1)]`.
    fn minus_a_dot_qd(&mut self) {
        let m = self.model.constraint_dim();
        for (x, &v) in self.t_rhs.as_mut_slice()[..m].iter_mut().zip(&self.data.a_star_dot_qd.as_slice()[..m]) {
            *x = -v;
        }
    }

    /// τᵖ of eq. (22) into `self.tau_p`, after [`Self::evaluate`]:
    /// `−D* T⁻¹ [Ȧ* q̇; Ḃ q̇] + H_B* q̇ + C + H_A*`.
    fn primary(&mut self) {
        let m = self.model.constraint_dim();
        self.minus_a_dot_qd();
        for (x, b) in self.t_rhs.as_mut_slice()[m..].iter_mut().zip(self.red.b_dot_qd.iter()) {
            *x = -b;
        }
        self.solve_t();
        self.tau1s.fill(0.0);
        Self::law(&self.model, &self.data, &self.t_sol, true, self.tau1s.as_slice(), &mut self.tau_p);
    }

    /// τˢ of eq. (23) into `self.tau_s`, after [`Self::evaluate`]: `Σ τ₂ˢ = T⁻¹ [0; τ₂ˢ]`, then
    /// `D* (Σ τ₂ˢ) + A*ᵀ τ₁ˢ`.
    fn secondary(&mut self) {
        let m = self.model.constraint_dim();
        self.t_rhs.rows_mut(0, m).fill(0.0);
        self.t_rhs.rows_mut(m, self.tau2s.len()).copy_from(&self.tau2s);
        self.solve_t();
        Self::law(&self.model, &self.data, &self.t_sol, false, self.tau1s.as_slice(), &mut self.tau_s);
    }

    /// `τᵖ` (eq. (22)) at `(q, q̇)`. Allocates nothing.
    pub fn tau_p(&mut self, q: &[f64], qd: &[f64]) -> Result<&DVector<f64>, ClosedChainError> {
        self.evaluate(q, qd)?;
        self.primary();
        Ok(&self.tau_p)
    }

    /// `τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ` (eq. (23)) at `(q, q̇)`; `tau1s` (6), `tau2s` (N12 − 6): two
    /// arms' form of [`Self::tau_s_blocks`]. Allocates nothing.
    #[track_caller]
    pub fn tau_s(&mut self, q: &[f64], qd: &[f64], tau1s: &Vec6, tau2s: &[f64]) -> Result<&DVector<f64>, ClosedChainError> {
        self.tau_s_blocks(q, qd, tau1s.as_slice(), tau2s)
    }

    /// `τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ` (eq. (23)) at `(q, q̇)` for any k: `tau1s` (6(k − 1), the star
    /// basis), `tau2s` (N − 6(k − 1)). Allocates nothing.
    #[track_caller]
    pub fn tau_s_blocks(&mut self, q: &[f64], qd: &[f64], tau1s: &[f64], tau2s: &[f64]) -> Result<&DVector<f64>, ClosedChainError> {
        let m = self.model.constraint_dim();
        crate::algorithms::check_len("tau1s", m, tau1s.len());
        crate::algorithms::check_len("tau2s", self.model.dof() - m, tau2s.len());
        self.evaluate(q, qd)?;
        self.tau2s.copy_from_slice(tau2s);
        self.tau1s.copy_from_slice(tau1s);
        self.secondary();
        Ok(&self.tau_s)
    }

    /// The full law at time `t`: references, gains, schedule. `measured` are the wrenches the
    /// arms' wrist sensors report (`f_i`, exerted on the object at the tool, world); without
    /// them the internal-force integral is not updated. Two arms' form of
    /// [`Self::torque_measured`]. Allocates nothing.
    pub fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], measured: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        self.control_law(t, q, qd, measured.map(|m| &m[..]), None)
    }

    /// [`Self::torque`] for any k: `measured` holds one wrench per arm (k of them; another
    /// length panics, as a state of the wrong length does). Allocates nothing.
    #[track_caller]
    pub fn torque_measured(&mut self, t: f64, q: &[f64], qd: &[f64], measured: Option<&[Vec6]>) -> Result<&DVector<f64>, ClosedChainError> {
        self.control_law(t, q, qd, measured, None)
    }

    /// [`Self::torque`] with each arm's own terms at `(q, q̇)` ([`crate::algorithms::compute_all_terms`])
    /// taken from `arms` instead of recomputed: the caller guarantees that they are those of arms
    /// with this model's dynamics ([`crate::Model::same_dynamics`]). The same torque, bit for bit.
    pub(crate) fn torque_from_arm_terms(&mut self, t: f64, q: &[f64], qd: &[f64], measured: Option<&[Vec6]>, arms: &[Data]) -> Result<&DVector<f64>, ClosedChainError> {
        self.control_law(t, q, qd, measured, Some(arms))
    }

    fn control_law(&mut self, t: f64, q: &[f64], qd: &[f64], measured: Option<&[Vec6]>, arms: Option<&[Data]>) -> Result<&DVector<f64>, ClosedChainError> {
        let k = self.model.arm_count();
        let c1 = self.c1.sample(t);
        if k == 2 {
            self.model.set_c1(c1)?;
        } else if c1 != self.model.c1() {
            return Err(ClosedChainError::NeedsTwoArms { what: "a load-distribution schedule", got: k });
        }
        if let Some(f) = measured {
            crate::algorithms::check_len("measured", k, f.len());
        }
        match arms {
            Some(arms) => {
                crate::algorithms::check_len("q", self.model.dof(), q.len());
                crate::algorithms::check_len("qd", self.model.dof(), qd.len());
                for (own, given) in self.data.arms.iter_mut().zip(arms) {
                    own.copy_terms_from(given);
                }
                object_terms(&self.model, &mut self.data, qd);
                self.after_kinematic_terms(qd)?;
            }
            None => self.evaluate(q, qd)?,
        }
        let n = self.model.dof();
        let m = self.model.constraint_dim();
        let reference = self.pose.sample(t);
        let x = self.data.object_pose;
        let nu = &self.red.nu;
        let g = &self.gains;
        let pose_error = vec6(&(reference.pose.translation - x.translation), &log3(&(reference.pose.rotation * x.rotation.transpose())));
        let offset = match self.kind {
            MotionReduction::Object => {
                for k in 0..6 {
                    self.tau2s[k] = reference.accel[k] + g.kd[k] * (reference.twist[k] - nu[k]) + g.kp[k] * pose_error[k];
                }
                6
            }
            MotionReduction::Joints => 0,
        };
        for (k, &j) in self.red.selection.iter().enumerate() {
            self.tau2s[offset + k] = g.posture_kp * (self.posture[k] - q[j]) - g.posture_kd * nu[offset + k];
        }
        // Internal-force channel, per arm j ≥ 2: ε_j,d from its reference, and
        // ε_j,m = L_j f_j − c_j Σ_i L_i f_i = (Σ_{i≠j} c_i) L_j f_j − c_j Σ_{i≠j} L_i f_i
        // (two arms: c₁L₂f₂ − c₂L₁f₁).
        self.measured = measured.is_some();
        let block = |v: &DVector<f64>| Vec6::from_column_slice(&v.as_slice()[..6]);
        let (eps_desired, eps_measured) = if k == 2 {
            // Two arms: ε is one 6-vector, kept on the stack through the law.
            let ed = self.eps_ref.sample_world(t, &x.rotation);
            let c = self.model.c();
            let em = measured.map(|f| self.data.l[1] * f[1] * c[0] - self.data.l[0] * f[0] * c[1]);
            self.eps_d.as_mut_slice().copy_from_slice(ed.as_slice());
            if let Some(em) = &em {
                self.eps_m.as_mut_slice().copy_from_slice(em.as_slice());
            }
            (ed, em)
        } else {
            by_arm_count!(k, internal_wrenches_fixed, internal_wrenches_n(&self.model, &self.data, &self.eps_ref, &self.eps_ref_arms, t, &x.rotation, measured, &mut self.eps_d, &mut self.eps_m));
            (block(&self.eps_d), measured.map(|_| block(&self.eps_m)))
        };
        if !self.policy.is_default() {
            if k != 2 {
                return self.policy_law_multi(t, qd, c1, reference, pose_error, eps_measured);
            }
            return self.policy_law(t, qd, c1, reference, pose_error, eps_desired, eps_measured);
        }
        let integral = if k == 2 {
            self.two_arm_law(t, eps_desired, eps_measured)
        } else {
            if let (true, Some(t0)) = (self.measured, self.last_time) {
                for ((s, &d), &e) in self.integral.iter_mut().zip(self.eps_d.iter()).zip(self.eps_m.iter()) {
                    *s += (d - e) * (t - t0);
                }
            }
            if self.measured {
                self.last_time = Some(t);
            }
            for ((t1, d), s) in self.tau1s.as_mut_slice().chunks_exact_mut(6).zip(self.eps_d.as_slice().chunks_exact(6)).zip(self.integral.as_slice().chunks_exact(6)) {
                for a in 0..6 {
                    t1[a] = d[a] + g.ki[a] * s[a];
                }
            }
            // τᵖ + τˢ in one solve with T and one product with D*:
            // −D* (Π Ȧ* q̇ + Σ Ḃ q̇) + D* Σ τ₂ˢ = D* T⁻¹ [−Ȧ* q̇; τ₂ˢ − Ḃ q̇].
            self.minus_a_dot_qd();
            for k in 0..n - m {
                self.t_rhs[m + k] = self.tau2s[k] - self.red.b_dot_qd[k];
            }
            self.solve_t();
            Self::law(&self.model, &self.data, &self.t_sol, true, self.tau1s.as_slice(), &mut self.tau);
            block(&self.integral)
        };
        Self::add_damping(&self.damping, qd, &mut self.tau);
        self.last = Some(Diagnostics {
            time: t,
            c1,
            reference,
            object_pose: x,
            pose_error,
            eps_desired,
            eps_measured,
            integral,
            force: ForceReport { c1, eps: eps_desired, ..ForceReport::default() },
        });
        Ok(&self.tau)
    }

    /// The default policy's law for two arms into `self.tau` (without the damping
    /// compensation), after the motion channel's `τ₂ˢ`: the integral (returned), `τ₁ˢ` and the
    /// law's products on 6-vectors (the general body's arithmetic at k = 2).
    #[inline(always)]
    fn two_arm_law(&mut self, t: f64, eps_desired: Vec6, eps_measured: Option<Vec6>) -> Vec6 {
        let n = self.model.dof();
        let mut integral = Vec6::from_column_slice(self.integral.as_slice());
        if let (Some(em), Some(t0)) = (eps_measured, self.last_time) {
            integral += (eps_desired - em) * (t - t0);
            self.integral.as_mut_slice().copy_from_slice(integral.as_slice());
        }
        if eps_measured.is_some() {
            self.last_time = Some(t);
        }
        let tau1s = eps_desired + self.gains.ki.component_mul(&integral);
        // τᵖ + τˢ in one solve with T and one product with D*:
        // −D* (Π Ȧ* q̇ + Σ Ḃ q̇) + D* Σ τ₂ˢ = D* T⁻¹ [−Ȧ* q̇; τ₂ˢ − Ḃ q̇].
        for (x, &v) in self.t_rhs.as_mut_slice()[..6].iter_mut().zip(&self.data.a_star_dot_qd.as_slice()[..6]) {
            *x = -v;
        }
        for k in 0..n - 6 {
            self.t_rhs[6 + k] = self.tau2s[k] - self.red.b_dot_qd[k];
        }
        self.solve_t();
        law_two(&self.model, &self.data, &self.t_sol, true, &tau1s, &mut self.tau);
        integral
    }

    /// The internal-wrench reference of arm `j`'s block `ε_j,d` (1-based, 2…k; arm 2's is
    /// [`Self::eps_ref`]), `None` for another `j`.
    pub fn eps_ref_of(&self, j: usize) -> Option<&WrenchReference> {
        match j {
            2 => Some(&self.eps_ref),
            _ => self.eps_ref_arms.get(j.checked_sub(3)?),
        }
    }
    /// Set arm `j`'s internal-wrench reference (1-based, 2…k; object frame): arm 2's is the
    /// field [`Self::eps_ref`]. Another `j` is [`ClosedChainError::ArmIndex`], and nothing
    /// changes.
    pub fn set_eps_ref(&mut self, j: usize, reference: WrenchReference) -> Result<(), ClosedChainError> {
        let k = self.model.arm_count();
        match j {
            2 => self.eps_ref = reference,
            _ if (3..=k).contains(&j) => self.eps_ref_arms[j - 3] = reference,
            _ => return Err(ClosedChainError::ArmIndex { index: j, arms: k }),
        }
        Ok(())
    }

    /// The last call's internal-wrench reference `ε_d` (6(k − 1), world, the star basis; zeros
    /// before a call).
    pub fn eps_desired(&self) -> &[f64] {
        self.eps_d.as_slice()
    }
    /// The last call's `ε_m` from the measured wrenches (6(k − 1)), `None` if none were given.
    pub fn eps_measured(&self) -> Option<&[f64]> {
        self.measured.then_some(self.eps_m.as_slice())
    }
    /// The integral `∫ (ε_d − ε_m) dt` so far (6(k − 1), world; arm 2's block is
    /// [`Self::integral_state`]'s).
    pub fn integral(&self) -> &[f64] {
        self.integral.as_slice()
    }

    /// The law with a non-default force policy, after the motion channel's `τ₂ˢ`: the commanded
    /// joint accelerations `q̈ = T⁻¹ [−Ȧ* q̇; τ₂ˢ − Ḃ q̇]` give the object wrench
    /// `Y = Λ (J'₁ q̈₁ + β₁) + h_c` and the torque with `τ₁ˢ = 0`; the policy chooses `τ₁ˢ`
    /// (docs/theory.md §10). The integral uses the `ε_d` commanded at the previous call, the
    /// one the measured wrenches answer.
    #[allow(clippy::too_many_arguments)]
    fn policy_law(&mut self, t: f64, qd: &[f64], c1: f64, reference: PoseSample, pose_error: Vec6, eps_ref: Vec6, eps_measured: Option<Vec6>) -> Result<&DVector<f64>, ClosedChainError> {
        let n = self.model.dof();
        // Two arms only (`set_force_policy`): ε and the integral are one 6-vector.
        let mut integral = Vec6::from_column_slice(self.integral.as_slice());
        if let (Some(em), Some(t0)) = (eps_measured, self.last_time) {
            let ed = self.last_eps_e.unwrap_or(eps_ref);
            integral += (ed - em) * (t - t0);
            self.integral.copy_from_slice(integral.as_slice());
        }
        if eps_measured.is_some() {
            self.last_time = Some(t);
        }
        self.minus_a_dot_qd();
        for k in 0..n - 6 {
            self.t_rhs[6 + k] = self.tau2s[k] - self.red.b_dot_qd[k];
        }
        self.solve_t();
        self.tau1s.fill(0.0);
        Self::law(&self.model, &self.data, &self.t_sol, true, self.tau1s.as_slice(), &mut self.tau);
        // The damping compensation is part of the torque the program's effort limits see.
        Self::add_damping(&self.damping, qd, &mut self.tau);
        let n1 = self.model.arm(0).dof();
        let mut v = self.data.beta[0];
        for k in 0..n1 {
            v += Vec6::from_column_slice(&self.data.j_prime[0].as_slice()[6 * k..6 * k + 6]) * self.t_sol[k];
        }
        let y = self.data.lambda * v + self.data.h_c;
        let ki_int = self.gains.ki.component_mul(&integral);
        let out = internal_force::choose(
            &mut self.policy_ws,
            &self.policy,
            &internal_force::Inputs { model: &self.model, data: &self.data, y, tau_base: self.tau.as_slice(), c1e: c1, eps_ref, ki_int },
        );
        for (x, a) in self.tau.iter_mut().zip(self.data.a_star.as_slice().chunks_exact(6)) {
            *x += Vec6::from_column_slice(a).dot(&out.tau1s);
        }
        self.last_eps_e = Some(out.eps_e);
        self.last = Some(Diagnostics {
            time: t,
            c1,
            reference,
            object_pose: self.data.object_pose,
            pose_error,
            eps_desired: out.eps_e,
            eps_measured,
            integral,
            force: out.report,
        });
        Ok(&self.tau)
    }
}

impl DecoupledController {
    /// [`Self::policy_law`] for k ≥ 3 arms (`set_force_policy` bounds k): ε, `ε_m`, the
    /// integral and `τ₁ˢ` have 6(k − 1) components, the plan's shares are k
    /// ([`internal_force::choose_multi`]). `self.eps_d` holds the reference, `self.eps_m` the
    /// measured ε of this call.
    fn policy_law_multi(&mut self, t: f64, qd: &[f64], c1: f64, reference: PoseSample, pose_error: Vec6, eps_measured: Option<Vec6>) -> Result<&DVector<f64>, ClosedChainError> {
        let n = self.model.dof();
        let m = self.model.constraint_dim();
        // invariant: set_force_policy admits a non-default policy for 3 ≤ k ≤ MAX_POLICY_ARMS
        // only, for which PolicyWorkspace::new built the k-grasp workspace.
        let has_plan = self.policy_ws.multi.as_deref().expect("k-grasp workspace").has_plan;
        if let (true, Some(t0)) = (self.measured, self.last_time) {
            // invariant: as above, the k-grasp workspace exists.
            let mw = self.policy_ws.multi.as_deref().expect("k-grasp workspace");
            let prev = if has_plan { mw.eps_e.as_slice() } else { self.eps_d.as_slice() };
            for ((s, &d), &e) in self.integral.iter_mut().zip(prev.iter()).zip(self.eps_m.iter()) {
                *s += (d - e) * (t - t0);
            }
        }
        if self.measured {
            self.last_time = Some(t);
        }
        self.minus_a_dot_qd();
        for k in 0..n - m {
            self.t_rhs[m + k] = self.tau2s[k] - self.red.b_dot_qd[k];
        }
        self.solve_t();
        self.tau1s.fill(0.0);
        Self::law(&self.model, &self.data, &self.t_sol, true, self.tau1s.as_slice(), &mut self.tau);
        Self::add_damping(&self.damping, qd, &mut self.tau);
        let n1 = self.model.arm(0).dof();
        let mut v = self.data.beta[0];
        for k in 0..n1 {
            v += Vec6::from_column_slice(&self.data.j_prime[0].as_slice()[6 * k..6 * k + 6]) * self.t_sol[k];
        }
        let y = self.data.lambda * v + self.data.h_c;
        // τ₁ˢ's buffer holds K_i ∫ while the policy plans.
        for (r, (x, s)) in self.tau1s.iter_mut().zip(self.integral.iter()).enumerate() {
            *x = self.gains.ki[r % 6] * s;
        }
        let report = internal_force::choose_multi(
            &mut self.policy_ws,
            &self.policy,
            &internal_force::InputsMulti { model: &self.model, data: &self.data, y, tau_base: self.tau.as_slice(), eps_ref: self.eps_d.as_slice(), ki_int: self.tau1s.as_slice() },
        );
        // invariant: `choose_multi` ran on the k-grasp workspace, which therefore exists.
        let mw = self.policy_ws.multi.as_deref_mut().expect("k-grasp workspace");
        mw.has_plan = true;
        self.tau1s.copy_from_slice(&mw.tau1s);
        for (x, a) in self.tau.iter_mut().zip(self.data.a_star.as_slice().chunks_exact(m)) {
            *x += DVectorView::from_slice(a, m).dot(&self.tau1s);
        }
        let block = |v: &[f64]| Vec6::from_column_slice(&v[..6]);
        self.last = Some(Diagnostics {
            time: t,
            c1,
            reference,
            object_pose: self.data.object_pose,
            pose_error,
            eps_desired: block(&mw.eps_e),
            eps_measured,
            integral: block(self.integral.as_slice()),
            force: report,
        });
        Ok(&self.tau)
    }
}

fn law_fixed<const K: usize>(model: &DualArmModel, data: &DualArmData, u: &DVector<f64>, bias: bool, tau1s: &[f64], out: &mut DVector<f64>) {
    if K == 2 {
        law_two(model, data, u, bias, &Vec6::from_column_slice(&tau1s[..6]), out)
    } else {
        law_n(K, model, data, u, bias, tau1s, out)
    }
}

/// [`DecoupledController::law`] for two arms: `A*ᵀ τ₁ˢ` by 6-vector products.
fn law_two(model: &DualArmModel, data: &DualArmData, u: &DVector<f64>, bias: bool, tau1s: &Vec6, out: &mut DVector<f64>) {
    d_star_mul(model, data, u.as_slice(), out.as_mut_slice());
    for (i, (x, a)) in out.iter_mut().zip(data.a_star.as_slice().chunks_exact(6)).enumerate() {
        *x += Vec6::from_column_slice(a).dot(tau1s);
        if bias {
            *x += data.h_b_qd[i] + data.c[i] + data.h_a[i];
        }
    }
}

/// [`DecoupledController::law`] for k arms (`A*` of 6(k − 1) rows).
#[inline(always)]
fn law_n(k: usize, model: &DualArmModel, data: &DualArmData, u: &DVector<f64>, bias: bool, tau1s: &[f64], out: &mut DVector<f64>) {
    let m = 6 * (k - 1);
    d_star_mul(model, data, u.as_slice(), out.as_mut_slice());
    let t1 = DVectorView::from_slice(&tau1s[..m], m);
    for (i, (x, a)) in out.iter_mut().zip(data.a_star.as_slice().chunks_exact(m)).enumerate() {
        *x += DVectorView::from_slice(a, m).dot(&t1);
        if bias {
            *x += data.h_b_qd[i] + data.c[i] + data.h_a[i];
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn internal_wrenches_fixed<const K: usize>(model: &DualArmModel, data: &DualArmData, eps_ref: &WrenchReference, eps_ref_arms: &[WrenchReference], t: f64, r: &nalgebra::Matrix3<f64>, measured: Option<&[Vec6]>, eps_d: &mut DVector<f64>, eps_m: &mut DVector<f64>) {
    internal_wrenches_n(K, model, data, eps_ref, eps_ref_arms, t, r, measured, eps_d, eps_m)
}

/// `ε_d` (world) of every arm j ≥ 2 from its reference, and `ε_m` from the measured wrenches:
/// `ε_j,m = (Σ_{i≠j} c_i) L_j f_j − c_j Σ_{i≠j} L_i f_i`, each sum started at its first term.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn internal_wrenches_n(k: usize, model: &DualArmModel, data: &DualArmData, eps_ref: &WrenchReference, eps_ref_arms: &[WrenchReference], t: f64, r: &nalgebra::Matrix3<f64>, measured: Option<&[Vec6]>, eps_d: &mut DVector<f64>, eps_m: &mut DVector<f64>) {
    for j in 1..k {
        let w = if j == 1 { eps_ref } else { &eps_ref_arms[j - 2] };
        eps_d.as_mut_slice()[6 * (j - 1)..6 * j].copy_from_slice(w.sample_world(t, r).as_slice());
    }
    if let Some(f) = measured {
        let c = model.c();
        for j in 1..k {
            // Arm 1 (i = 0) is never j: the sums start with it.
            let (mut share, mut wrench) = (c[0], data.l[0] * f[0]);
            for i in 1..k {
                if i != j {
                    share += c[i];
                    wrench += data.l[i] * f[i];
                }
            }
            let e = data.l[j] * f[j] * share - wrench * c[j];
            eps_m.as_mut_slice()[6 * (j - 1)..6 * j].copy_from_slice(e.as_slice());
        }
    }
}
