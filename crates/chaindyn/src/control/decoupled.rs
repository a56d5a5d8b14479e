//! Unseren's decoupled position / internal-force controller (Part 2 eqs. (22)–(25),
//! MODEL.md §5): `τ = τᵖ + τˢ` with
//!
//! - `τᵖ = −D* (Π Ȧ* q̇ + Σ Ḃ q̇) + H_B* q̇ + C + H_A*` (22),
//! - `τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ` (23),
//!
//! so that with a perfect model `ν̇ = τ₂ˢ` (24) and `ε = τ₁ˢ` (25). Everything is computed from
//! the controller's own [`DualArmModel`], which may differ from the simulated plant.

use super::reference::{PoseReference, PoseSample, Schedule, WrenchReference};
use crate::closed_chain::reduction::pseudo_bias;
use crate::closed_chain::{reduce, BChoice, DualArmData, DualArmModel, Reduction};
use crate::error::ClosedChainError;
use crate::spatial::{log3, vec6, Vec6, SE3};
use nalgebra::DVector;

/// Which pseudovelocities the motion channel servos.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotionReduction {
    /// `ν = [v_c; R q̇]`: object pose tracking plus a posture hold of the redundancy joints.
    Object,
    /// `ν` = independent joint velocities (coordinate partitioning): a joint posture hold.
    Joints,
}

/// Gains of the two channels (diagonal, per axis; [linear; angular]).
#[derive(Clone, Debug, PartialEq)]
pub struct Gains {
    /// Object pose: `ν̇ = a_d + K_d (v_d − v) + K_p e`.
    pub kp: Vec6,
    pub kd: Vec6,
    /// Internal wrench: `τ₁ˢ = ε_d + K_i ∫ (ε_d − ε_m) dt`.
    pub ki: Vec6,
    /// Posture of the redundancy (or independent) joints: `K_p,q (q_ref − q) − K_d,q q̇`.
    pub posture_kp: f64,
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

/// What the last [`DecoupledController::torque`] call saw and commanded.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostics {
    pub time: f64,
    pub c1: f64,
    /// The reference and the object pose error `e = [p_d − p; log(R_d Rᵀ)]`.
    pub reference: PoseSample,
    pub object_pose: SE3,
    pub pose_error: Vec6,
    /// `ε_d` (world) and the `ε_m` computed from the measured wrenches, if any.
    pub eps_desired: Vec6,
    pub eps_measured: Option<Vec6>,
    pub integral: Vec6,
}

/// The decoupled controller with its references, gains and load-distribution schedule.
#[derive(Debug)]
pub struct DecoupledController {
    model: DualArmModel,
    data: DualArmData,
    red: Reduction,
    choice: BChoice,
    kind: MotionReduction,
    pub gains: Gains,
    pub pose: PoseReference,
    pub eps: WrenchReference,
    pub c1: Schedule,
    /// Targets of the joints B selects (their values at construction).
    pub posture: Vec<f64>,
    integral: Vec6,
    last_time: Option<f64>,
    tau_p: DVector<f64>,
    tau_s: DVector<f64>,
    tau: DVector<f64>,
    tau2s: DVector<f64>,
    sigma_tau2s: DVector<f64>,
    pub last: Option<Diagnostics>,
    /// `data` holds the terms at the state of the last `torque` call (not of `tau_p`/`tau_s`).
    torque_terms: bool,
}

impl Clone for DecoupledController {
    /// The same controller (model, pseudovelocity choice, gains, references, posture targets and
    /// integral state) with fresh workspaces.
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
            eps: self.eps.clone(),
            c1: self.c1.clone(),
            posture: self.posture.clone(),
            integral: self.integral,
            last_time: self.last_time,
            tau_p: DVector::zeros(n),
            tau_s: DVector::zeros(n),
            tau: DVector::zeros(n),
            tau2s: DVector::zeros(n - 6),
            sigma_tau2s: DVector::zeros(n),
            last: self.last.clone(),
            torque_terms: false,
        }
    }
}

impl DecoupledController {
    /// A controller for the closed chain `model` (its own model of the plant), with the
    /// pseudovelocities picked at the configuration `q0` and kept fixed. By default it holds
    /// the object where it is at `q0`, commands no internal wrench and keeps `model.c1()`.
    pub fn new(model: DualArmModel, kind: MotionReduction, q0: &[f64]) -> Result<Self, ClosedChainError> {
        let n = model.dof();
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
            eps: WrenchReference::Constant(Vec6::zeros()),
            c1,
            posture,
            integral: Vec6::zeros(),
            last_time: None,
            tau_p: DVector::zeros(n),
            tau_s: DVector::zeros(n),
            tau: DVector::zeros(n),
            tau2s: DVector::zeros(n - 6),
            sigma_tau2s: DVector::zeros(n),
            last: None,
            torque_terms: false,
            model,
        })
    }

    pub fn model(&self) -> &DualArmModel {
        &self.model
    }
    pub fn kind(&self) -> MotionReduction {
        self.kind
    }
    /// The joints whose velocities complete ν (redundancy joints for `Object`, independent
    /// joints for `Joints`).
    pub fn selection(&self) -> &[usize] {
        &self.red.selection
    }
    /// The reduction at the last evaluated state.
    pub fn reduction(&self) -> &Reduction {
        &self.red
    }
    /// The controller's closed-chain terms at the last evaluated state.
    pub fn data(&self) -> &DualArmData {
        &self.data
    }
    /// [`Self::data`] if it holds the terms at the state of the last [`Self::torque`] call
    /// (no `tau_p`/`tau_s` call since, not a fresh clone).
    pub(crate) fn torque_data(&self) -> Option<&DualArmData> {
        self.torque_terms.then_some(&self.data)
    }
    /// Forget the integral of the internal-wrench error.
    pub fn reset(&mut self) {
        self.integral = Vec6::zeros();
        self.last_time = None;
        self.last = None;
    }

    fn evaluate(&mut self, q: &[f64], qd: &[f64]) -> Result<(), ClosedChainError> {
        reduce(&self.model, &mut self.data, q, qd, &self.choice, &mut self.red)
    }

    /// τᵖ of eq. (22) into `self.tau_p`, after [`Self::evaluate`].
    fn primary(&mut self) {
        pseudo_bias(&self.data, &mut self.red);
        let n = self.model.dof();
        let d = &self.data;
        let v = self.red.pseudo_bias_vector();
        // D* is exactly symmetric: row i is column i (contiguous).
        for i in 0..n {
            self.tau_p[i] = -d.d_star.column(i).dot(v) + d.h_b_qd[i] + d.c[i] + d.h_a[i];
        }
    }

    /// τˢ of eq. (23) into `self.tau_s`, after [`Self::evaluate`].
    fn secondary(&mut self, tau1s: &Vec6) {
        let n = self.model.dof();
        let k = n - 6;
        // Σ τ₂ˢ (column by column), then D* (Σ τ₂ˢ) + A*ᵀ τ₁ˢ (D* symmetric: row i = column i).
        let sigma = &self.red.t_inv.as_slice()[6 * n..];
        let st = self.sigma_tau2s.as_mut_slice();
        st.fill(0.0);
        for (col, &v) in sigma.chunks_exact(n).zip(self.tau2s.iter()) {
            for (x, &s) in st.iter_mut().zip(col) {
                *x += s * v;
            }
        }
        debug_assert_eq!(self.tau2s.len(), k);
        for i in 0..n {
            self.tau_s[i] = self.data.d_star.column(i).dot(&self.sigma_tau2s) + self.data.a_star.fixed_view::<6, 1>(0, i).dot(tau1s);
        }
    }

    /// `τᵖ` (eq. (22)) at `(q, q̇)`. Allocates nothing.
    pub fn tau_p(&mut self, q: &[f64], qd: &[f64]) -> Result<&DVector<f64>, ClosedChainError> {
        self.torque_terms = false;
        self.evaluate(q, qd)?;
        self.primary();
        Ok(&self.tau_p)
    }

    /// `τˢ = A*ᵀ τ₁ˢ + D* Σ τ₂ˢ` (eq. (23)) at `(q, q̇)`; `tau1s` (6), `tau2s` (N12 − 6).
    /// Allocates nothing.
    #[track_caller]
    pub fn tau_s(&mut self, q: &[f64], qd: &[f64], tau1s: &Vec6, tau2s: &[f64]) -> Result<&DVector<f64>, ClosedChainError> {
        crate::algorithms::check_len("tau2s", self.model.dof() - 6, tau2s.len());
        self.torque_terms = false;
        self.evaluate(q, qd)?;
        self.tau2s.copy_from_slice(tau2s);
        self.secondary(tau1s);
        Ok(&self.tau_s)
    }

    /// The full law at time `t`: references, gains, schedule. `measured` are the wrenches the
    /// arms' wrist sensors report (`f_i`, exerted on the object at the tool, world); without
    /// them the internal-force integral is not updated. Allocates nothing.
    pub fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], measured: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        let c1 = self.c1.sample(t);
        self.model.set_c1(c1)?;
        self.torque_terms = false;
        self.evaluate(q, qd)?;
        self.torque_terms = true;
        self.primary();
        let n = self.model.dof();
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
        // Internal-force channel: ε_m = L₂f₂ − c₂(L₁f₁ + L₂f₂) = c₁L₂f₂ − c₂L₁f₁.
        let eps_desired = self.eps.sample_world(t, &x.rotation);
        let c = self.model.c();
        let eps_measured = measured.map(|f| self.data.l[1] * f[1] * c[0] - self.data.l[0] * f[0] * c[1]);
        if let (Some(em), Some(t0)) = (eps_measured, self.last_time) {
            self.integral += (eps_desired - em) * (t - t0);
        }
        if eps_measured.is_some() {
            self.last_time = Some(t);
        }
        let tau1s = eps_desired + g.ki.component_mul(&self.integral);
        self.secondary(&tau1s);
        for i in 0..n {
            self.tau[i] = self.tau_p[i] + self.tau_s[i];
        }
        self.last = Some(Diagnostics {
            time: t,
            c1,
            reference,
            object_pose: x,
            pose_error,
            eps_desired,
            eps_measured,
            integral: self.integral,
        });
        Ok(&self.tau)
    }
}
