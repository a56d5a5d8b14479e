//! Simulation of the controlled closed chain of k ≥ 2 arms.
//!
//! The record holds every arm: `eps`, `eps_ref` and `closure_error` carry the 6(k − 1)
//! entries of the star basis (one 6-block per arm after the first), `f` one tool wrench per
//! arm, `c` the k load shares and the `grasp_*` channels one entry per grasp ([`Record`]).

use super::limits::{arm_name, first_violation, JointBounds, JointLimitViolation, LimitKind, LimitPolicy, POSITION, TORQUE, VELOCITY};
use record::Record;
use super::slip::SlipPolicy;
use crate::closed_chain::grasp_contact::{grasp_load, Binding, GraspLoad};
use super::simulator::Simulator;
use super::Integrator;
use crate::algorithms::energy::{kinetic_energy_from_kinematics, potential_energy_from_kinematics};
use crate::closed_chain::closure::{project_configuration_from, project_velocity_from_kinematics};
use crate::closed_chain::dynamics::forward_dynamics_from_arm_terms;
use crate::algorithms::dynamics::terms_after_jacobian;
use crate::algorithms::forward_kinematics;
use crate::algorithms::jacobian::jacobian_from_kinematics;
use crate::closed_chain::{closure_errors, forward_dynamics, project_configuration, project_velocity, DualArmData, DualArmModel};
use crate::control::DecoupledController;
use crate::data::Data;
use crate::closed_chain::ClosedChainError;
use crate::sim::RunLengthError;
use crate::sim::{DropPolicy, GraspPlant, DROP_DISTANCE, DROP_FALL_TIME, DROP_GAP};
use crate::frictional::ArmsPlant;
use crate::spatial::Vec6;
use nalgebra::DVector;

// Saving and restoring a simulation's state (a separate impl block).
mod state;
pub use state::{Evaluation, RestoreError, SimState};
// The Jacobians of one step (a separate impl block).
mod step_derivatives;
pub use step_derivatives::StepDerivatives;
// The Jacobians of one step with the decoupled controller attached (closed loop).
mod controlled_step_derivatives;
pub use controlled_step_derivatives::ControlledStepDerivatives;
// The controllers of this crate as one type.
mod chain_controller;
pub use chain_controller::{ChainController, TorqueReplay};
// The options, the run's errors, the record and the summary, each in its file (the same
// split as the contact simulator's).
mod error;
mod options;
pub mod record;
pub mod summary;
pub use error::{Divergence, ReplayError, SimError, SimOptionsError};
pub use options::SimOptions;

/// Joint torques for the closed chain from the state and the wrist sensors.
pub trait Controller {
    /// τ (N12) at time `t`. `sensors` are the wrenches the tools exerted on the object at the
    /// previous step (what wrist force/torque sensors report), `None` at the first step.
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError>;
    /// The load distribution the controller uses at `t`, so that the recorded ε means what
    /// the controller regulates. `None`: keep the plant's.
    fn c1(&self, _t: f64) -> Option<f64> {
        None
    }
    /// The internal-wrench reference (world) and pose error of the last call, for the record.
    fn report(&self) -> (Vec6, Vec6) {
        (Vec6::zeros(), Vec6::zeros())
    }
    /// With k > 2 arms, the whole internal-wrench reference of the last call (6(k − 1), world,
    /// the star basis), for the record's `eps_ref`; `None` (the default): zeros. Two arms
    /// record [`Self::report`]'s block.
    fn internal_reference(&self) -> Option<&[f64]> {
        None
    }
    /// How the last call chose its internal wrench, for the record
    /// ([`crate::control::PolicyStatus::code`]: 0 fixed, 1 solved, 2 fallback, 3 violated).
    fn force_policy(&self) -> u8 {
        0
    }
    /// Told, once the simulator has evaluated the state of the last call, the margin of each
    /// grasp's wrench that the plant realises there (`realised[i]`, the record's
    /// `grasp_margin`: from the plant object's contacts, +∞ for a rigid grasp), so that a
    /// controller that planned its wrenches can check the plan against them (the decoupled
    /// controller's force policy: [`crate::control::internal_force::verify`]); what
    /// [`Self::force_policy`] then reports is recorded. One margin per arm (k). The default
    /// ignores them.
    fn verify_force_policy(&mut self, realised: &[f64]) {
        let _ = realised;
    }
    /// [`Self::torque`] when the plant's arms' own terms at `(q, q̇)` are at hand: `arms[i]` holds
    /// [`crate::algorithms::compute_all_terms`] of `plant.arm(i)` at its part of the state. A
    /// model-based controller whose arms have the plant's dynamics
    /// ([`crate::Model::same_dynamics`]; its object may differ) may use them instead of computing
    /// them again; the torque must be the one [`Self::torque`] returns. The simulation calls this,
    /// with one sensed wrench per arm (k); the default gives [`Self::torque`] those of two arms
    /// and `None` with k ≠ 2.
    // Hidden rather than sealed: it is a speed hook of the simulation, not part of what a
    // controller must provide (the default forwards to `torque`), but a wrapper around a
    // controller of this crate in another crate (the Python bindings' controller enum) must
    // still be able to forward it, which a sealed method would forbid.
    #[doc(hidden)]
    fn torque_given_arm_terms(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6]>, plant: &DualArmModel, arms: &[Data]) -> Result<&DVector<f64>, ClosedChainError> {
        let _ = (plant, arms);
        self.torque(t, q, qd, sensors.and_then(|s| s.try_into().ok()))
    }
    /// The decoupled controller this controller is, if it is one: what
    /// [`Simulation::controlled_step_derivatives`] differentiates. The default is `None`.
    #[doc(hidden)]
    fn decoupled(&self) -> Option<&DecoupledController> {
        None
    }
}

impl Controller for DecoupledController {
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        DecoupledController::torque(self, t, q, qd, sensors)
    }
    fn c1(&self, t: f64) -> Option<f64> {
        // With k > 2 arms the controller keeps its model's shares (no schedule).
        (self.model().arm_count() == 2).then(|| self.c1.sample(t))
    }
    fn report(&self) -> (Vec6, Vec6) {
        self.last.as_ref().map(|d| (d.eps_desired, d.pose_error)).unwrap_or((Vec6::zeros(), Vec6::zeros()))
    }
    fn internal_reference(&self) -> Option<&[f64]> {
        self.last.is_some().then(|| self.eps_desired())
    }
    fn force_policy(&self) -> u8 {
        self.last.as_ref().map_or(0, |d| d.force.status.code())
    }
    fn verify_force_policy(&mut self, realised: &[f64]) {
        DecoupledController::verify_force_policy(self, realised);
    }
    fn torque_given_arm_terms(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6]>, plant: &DualArmModel, arms: &[Data]) -> Result<&DVector<f64>, ClosedChainError> {
        if (0..self.model().arm_count()).all(|i| self.model().arm(i).same_dynamics(plant.arm(i))) {
            self.torque_from_arm_terms(t, q, qd, sensors, arms)
        } else {
            DecoupledController::torque_measured(self, t, q, qd, sensors)
        }
    }
    fn decoupled(&self) -> Option<&DecoupledController> {
        Some(self)
    }
}

/// No torque at all (free motion; with zero gravity and damping the energy is conserved).
#[derive(Debug)]
pub struct ZeroTorque(pub DVector<f64>);

impl ZeroTorque {
    /// Zero torque for `dof` joints.
    pub fn new(dof: usize) -> Self {
        ZeroTorque(DVector::zeros(dof))
    }
}

impl Controller for ZeroTorque {
    fn torque(&mut self, _: f64, _: &[f64], _: &[f64], _: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        Ok(&self.0)
    }
}

/// A controlled closed-chain simulation: the plant's true model, a controller, the state.
///
/// The options are fixed at [`Simulation::new`], which checks them and derives the damping
/// and torque limits from them ([`Simulation::options`] reads them; the integrator may be
/// switched with [`Simulation::set_integrator`]).
pub struct Simulation<C: Controller> {
    plant: DualArmModel,
    data: DualArmData,
    /// The controller.
    pub controller: C,
    /// The options (fixed at construction; read them with `options()`).
    options: SimOptions,
    t: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    damping: Vec<f64>,
    effort: Vec<f64>,
    /// The joints' position and velocity limits.
    bounds: JointBounds,
    /// The limit flags of the current state (valid once it is evaluated).
    flags: Vec<u8>,
    /// The controller's commanded torque at the current state, before clipping (valid once
    /// it is evaluated).
    tau_commanded: Vec<f64>,
    /// The current state has been evaluated (controller, clipping, flags, first RK4 stage):
    /// the next step, or the final row of a run, uses that evaluation.
    evaluated: bool,
    /// The sensor reading the current state's evaluation was given (restored if the
    /// evaluation is dropped by [`Simulation::set_controller`]): one wrench per arm, valid
    /// when `sensed_evaluated`.
    sensors_evaluated: Vec<Vec6>,
    sensed_evaluated: bool,
    /// The step count of the last recorded row, so that no state is recorded twice.
    last_recorded: Option<usize>,
    /// The number of joints clipped at the current state (valid once it is evaluated).
    saturated: u32,
    /// What each grasp transmits at the current state (valid once it is evaluated; k).
    loads: Vec<GraspLoad>,
    tau: Vec<f64>,
    tau_applied: Vec<f64>,
    /// The wrenches the next evaluation is given (one per arm; valid when `sensed`).
    sensors: Vec<Vec6>,
    sensed: bool,
    /// Closure error the last projection removed, every arm's block (6(k − 1)).
    closure_all: Vec<f64>,
    /// The arms' kinematics and tool Jacobians in `data` are at `q` (as the projection leaves them).
    kinematics_at_q: bool,
    steps: usize,
    record: Record,
    // RK4 stages: positions, velocities and accelerations.
    k_q: [Vec<f64>; 4],
    k_v: [Vec<f64>; 4],
    x_q: Vec<f64>,
    x_v: Vec<f64>,
    /// The frictional plant, with [`GraspPlant::Frictional`] (the arms' state is mirrored in
    /// `q`, `qd`).
    frictional: Option<Box<ArmsPlant>>,
    /// When the frictional plant's object dropped.
    dropped: Option<f64>,
}

impl<C: Controller> Simulation<C> {
    /// Start from `(q, q̇)`, projected onto the closed chain first (a configuration that
    /// cannot be closed is an error). Any k ≥ 2 arms on the welded plant; the frictional plant
    /// ([`GraspPlant::Frictional`]) takes two ([`ClosedChainError::NeedsTwoArms`] otherwise).
    pub fn new(plant: DualArmModel, controller: C, options: SimOptions, q: &[f64], qd: &[f64]) -> Result<Self, SimError> {
        let n = plant.dof();
        if q.len() != n || qd.len() != n {
            return Err(SimError::Options(SimOptionsError::StateLength { expected: n, q: q.len(), qd: qd.len() }));
        }
        options.check(n).map_err(SimError::Options)?;
        if options.plant == GraspPlant::Frictional {
            // The frictional arms' plant is written for two arms.
            plant.require_two_arms("the frictional plant").map_err(|source| SimError::ClosedChain { time: 0.0, source })?;
        }
        check_initial_limits(&plant, q, qd, false)?;
        let mut data = DualArmData::new(&plant);
        let mut q = q.to_vec();
        let mut qd = qd.to_vec();
        project_configuration(&plant, &mut data, &mut q, options.projection_tol, options.initial_projection_iterations)
            .map_err(|source| SimError::ClosedChain { time: 0.0, source })?;
        project_velocity(&plant, &mut data, &q, &mut qd).map_err(|source| SimError::ClosedChain { time: 0.0, source })?;
        check_initial_limits(&plant, &q, &qd, true)?;
        let mut sim = Self::assemble(plant, data, controller, options, q, qd, true);
        sim.frictional = sim.frictional_plant()?;
        Ok(sim)
    }

    /// With [`GraspPlant::Frictional`], the frictional plant at the current `(q, q̇)`, the
    /// object at arm 1's grasp and moving with it.
    pub(super) fn frictional_plant(&self) -> Result<Option<Box<ArmsPlant>>, SimError> {
        if self.options.plant != GraspPlant::Frictional {
            return Ok(None);
        }
        let object = ArmsPlant::object_moving_with_grasp(&self.plant, &self.q, &self.qd);
        let arms = ArmsPlant::new(self.plant.clone(), &self.q, &self.qd, object).map_err(|source| SimError::Frictional { time: self.t, source })?;
        Ok(Some(Box::new(arms)))
    }

    /// The frictional plant, with [`GraspPlant::Frictional`]: the object's state, each
    /// grasp's slip and contacts.
    pub fn frictional(&self) -> Option<&ArmsPlant> {
        self.frictional.as_deref()
    }

    /// The one constructor of [`Self::new`] and [`Self::restore`], which check their parts
    /// first (`options` for the plant, `q` and `qd` of its length): the simulation at
    /// `(q, q̇)` at t = 0, nothing recorded and nothing evaluated, its damping and effort
    /// limits taken from the options and the plant's joints, and its step buffers made.
    /// `kinematics_at_q`: whether `data` holds the arms' kinematics at `q`.
    fn assemble(plant: DualArmModel, data: DualArmData, controller: C, options: SimOptions, q: Vec<f64>, qd: Vec<f64>, kinematics_at_q: bool) -> Self {
        let n = plant.dof();
        let joints = || plant.arms().iter().flat_map(|a| a.joints().iter());
        let damping = match &options.damping {
            Some(d) => d.clone(),
            None => joints().map(|j| j.damping).collect(),
        };
        let effort = joints().map(|j| if options.torque_limits { j.effort_limit } else { f64::INFINITY }).collect();
        let z = vec![0.0; n];
        let k = plant.arm_count();
        let no_load = GraspLoad { wrench: Vec6::zeros(), margin: crate::closed_chain::ContactMargin { margin: f64::INFINITY, binding: Binding::None }, normal: 0.0, cop: [0.0; 2] };
        Self {
            data,
            controller,
            options,
            t: 0.0,
            q,
            qd,
            damping,
            effort,
            bounds: JointBounds::new(&plant.arms().iter().collect::<Vec<_>>()),
            flags: vec![0; n],
            tau_commanded: z.clone(),
            evaluated: false,
            sensors_evaluated: vec![Vec6::zeros(); k],
            sensed_evaluated: false,
            last_recorded: None,
            saturated: 0,
            loads: vec![no_load; k],
            tau: z.clone(),
            tau_applied: z.clone(),
            sensors: vec![Vec6::zeros(); k],
            sensed: false,
            closure_all: vec![0.0; plant.constraint_dim()],
            kinematics_at_q,
            steps: 0,
            record: Record::with_arms(n, k),
            k_q: [z.clone(), z.clone(), z.clone(), z.clone()],
            k_v: [z.clone(), z.clone(), z.clone(), z.clone()],
            x_q: z.clone(),
            x_v: z,
            frictional: None,
            dropped: None,
            plant,
        }
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Joint positions (N12).
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    /// Joint velocities (N12).
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }
    /// The plant's model.
    pub fn plant(&self) -> &DualArmModel {
        &self.plant
    }
    /// The options the simulation was built with (fixed after [`Self::new`]).
    pub fn options(&self) -> &SimOptions {
        &self.options
    }
    /// Switch the integrator for the following steps.
    pub fn set_integrator(&mut self, integrator: Integrator) {
        self.options.integrator = integrator;
    }
    /// Install another controller from the current state on: an evaluation of the current
    /// state by the previous controller (after [`Self::run`] or [`Self::record_state`]) is
    /// dropped, and so is its row if it is the record's last, so that the next step evaluates
    /// and records the state with the new controller (each state is recorded once, with the
    /// torque the next step applies). Assigning the public field `controller` instead keeps
    /// that evaluation for the next step.
    pub fn set_controller(&mut self, controller: C) {
        self.controller = controller;
        if self.evaluated {
            self.evaluated = false;
            self.sensors.copy_from_slice(&self.sensors_evaluated);
            self.sensed = self.sensed_evaluated;
            if self.last_recorded == Some(self.steps) && self.record.t.last() == Some(&self.t) {
                let rows = self.record.len() - 1;
                self.record.truncate(rows);
                self.last_recorded = None;
            }
        }
    }
    /// The plant's closed-chain workspace: after a step, the arms' kinematics are at the
    /// projected state and the dynamics results (contact wrenches, ε, …) those of the last RK4
    /// stage.
    pub fn plant_data(&self) -> &DualArmData {
        &self.data
    }
    /// The record so far.
    pub fn record(&self) -> &Record {
        &self.record
    }
    /// Make room in the record for `steps` more steps and the final row, so that stepping
    /// allocates nothing.
    pub fn reserve(&mut self, steps: usize) {
        self.record.reserve(steps / self.options.record_every + 2);
    }
    /// Drop the recorded rows, keeping their capacity: a caller that streams the rows out
    /// (the CLI's log) keeps the record at a few rows however long the run.
    pub fn clear_record(&mut self) {
        self.record.clear();
    }
    /// Take the record out, leaving an empty one.
    pub fn take_record(&mut self) -> Record {
        std::mem::replace(&mut self.record, Record::for_plant(&self.plant))
    }

    /// Total energy of arms and object: kinetic + potential (zero at the world origin), from
    /// the terms of the last forward-dynamics call (at the current state).
    fn energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 0..self.plant.arm_count() {
            let (arm, ad) = (self.plant.arm(i), &self.data.arms[i]);
            e += kinetic_energy_from_kinematics(arm, ad);
            e += potential_energy_from_kinematics(arm, ad);
        }
        // The object's share.
        let v = self.data.object_twist;
        let lambda = self.data.lambda;
        e + 0.5 * v.dot(&(lambda * v)) - self.plant.object().mass() * self.plant.gravity().dot(&self.data.object_pose.translation)
    }

    /// q̈ at `(q, q̇)` for the held torque (minus damping), into `acc`.
    /// `arm_terms`: the arms' own terms at the state are already in `self.data`.
    fn acceleration(&mut self, stage: usize, from_x: bool, arm_terms: bool) -> Result<(), ClosedChainError> {
        let n = self.plant.dof();
        let (q, qd) = if from_x { (&self.x_q, &self.x_v) } else { (&self.q, &self.qd) };
        for i in 0..n {
            self.tau_applied[i] = self.tau[i] - self.damping[i] * qd[i];
        }
        if arm_terms {
            forward_dynamics_from_arm_terms(&self.plant, &mut self.data, qd, &self.tau_applied)?;
        } else {
            forward_dynamics(&self.plant, &mut self.data, q, qd, &self.tau_applied)?;
        }
        self.k_v[stage].copy_from_slice(self.data.qdd.as_slice());
        self.k_q[stage].copy_from_slice(qd);
        Ok(())
    }

    /// Evaluate the current state once: the controller's torque (clipped to the effort
    /// limits), the limit flags, the first RK4 stage (the plant's accelerations, contact
    /// wrenches and ε at the state) and the sensor reading of the next call. The next step
    /// uses this evaluation, so the controller is called once per state.
    fn evaluate(&mut self) -> Result<(), SimError> {
        if self.evaluated {
            return Ok(());
        }
        let n = self.plant.dof();
        let t = self.t;
        let at = |source| SimError::ClosedChain { time: t, source };
        if let Some(c1) = self.controller.c1(t) {
            self.plant.set_c1(c1).map_err(at)?;
        }
        // The arms' own terms at the current state, from the kinematics the projection left:
        // the controller may take them (same arms), and they serve the first RK4 stage.
        for i in 0..self.plant.arm_count() {
            let (arm, ad) = (self.plant.arm(i), &mut self.data.arms[i]);
            if !self.kinematics_at_q {
                forward_kinematics(arm, ad, &self.q[self.plant.range(i)]);
                jacobian_from_kinematics(arm, ad);
            }
            terms_after_jacobian(arm, ad, &self.qd[self.plant.range(i)]);
        }
        self.kinematics_at_q = false;
        self.sensors_evaluated.copy_from_slice(&self.sensors);
        self.sensed_evaluated = self.sensed;
        let sensors = self.sensed.then_some(&self.sensors[..]);
        let tau = self.controller.torque_given_arm_terms(t, &self.q, &self.qd, sensors, &self.plant, &self.data.arms[..]).map_err(at)?;
        let mut saturated = 0u32;
        for i in 0..n {
            let lim = self.effort[i];
            let v = tau[i];
            if !v.is_finite() {
                return Err(SimError::Diverged { time: t, cause: Divergence::TorqueNotFinite { joint: i, value: v } });
            }
            self.tau_commanded[i] = v;
            self.tau[i] = v.clamp(-lim, lim);
            let clipped = self.tau[i] != v;
            saturated += u32::from(clipped);
            self.flags[i] = if clipped { TORQUE } else { 0 };
        }
        self.saturated = saturated;
        self.bounds.flag(&self.q, &self.qd, &mut self.flags);
        match self.frictional.as_deref() {
            // The frictional plant's loads: the tools' wrenches over the step into this state
            // (which the step also gave the sensors); at its start, the welded plant's below
            // (the two start alike).
            Some(fr) if fr.time() > 0.0 => {
                for i in 0..n {
                    self.tau_applied[i] = self.tau[i] - self.damping[i] * self.qd[i];
                }
                self.loads.clone_from_slice(&self.plant.object().grasp_loads(&fr.object().pose, fr.tool_wrenches()));
            }
            _ => {
                // Stage 1 at the current state: also the sensor reading and the record.
                self.acceleration(0, false, true).map_err(at)?;
                self.sensors.copy_from_slice(&self.data.f);
                self.sensed = true;
                let (object, pose) = (self.plant.object(), &self.data.object_pose);
                for (i, (load, f)) in self.loads.iter_mut().zip(&self.data.f).enumerate() {
                    *load = grasp_load(object.contact(i), &(pose.rotation * object.grasp(i).rotation), f);
                }
            }
        }
        // The plan of this state's controller call against the wrenches the plant realises at
        // the same state (stage 1 above): what the record's `force_policy` says.
        if self.loads.len() == 2 {
            self.controller.verify_force_policy(&[self.loads[0].margin.margin, self.loads[1].margin.margin]);
        } else {
            // The policies plan at most MAX_POLICY_ARMS grasps; beyond, the controller runs the
            // default policy, which plans no margin, and the margins are not asked for.
            const MAX: usize = crate::control::internal_force::MAX_POLICY_ARMS;
            let mut margins = [f64::INFINITY; MAX];
            let k = self.loads.len().min(MAX);
            for (m, load) in margins.iter_mut().zip(&self.loads) {
                *m = load.margin.margin;
            }
            self.controller.verify_force_policy(&margins[..k]);
        }
        self.evaluated = true;
        Ok(())
    }

    /// Record the evaluated current state as a row (once per state).
    fn push_row(&mut self) {
        if self.last_recorded == Some(self.steps) {
            return;
        }
        self.last_recorded = Some(self.steps);
        let frictional = self.frictional.as_deref().filter(|fr| fr.time() > 0.0);
        let energy = match frictional {
            Some(fr) => {
                let arms: f64 = (0..2).map(|i| kinetic_energy_from_kinematics(self.plant.arm(i), &self.data.arms[i]) + potential_energy_from_kinematics(self.plant.arm(i), &self.data.arms[i])).sum();
                arms + fr.object_energy()
            }
            None => self.energy(),
        };
        let (eps_ref, pose_error) = self.controller.report();
        // Two arms: the report's block; more: the controller's whole reference, or zeros.
        let eps_ref_all = if self.plant.arm_count() == 2 { None } else { Some(self.controller.internal_reference()) };
        let force_policy = self.controller.force_policy();
        let r = &mut self.record;
        r.t.push(self.t);
        r.q.extend_from_slice(&self.q);
        r.qd.extend_from_slice(&self.qd);
        r.tau.extend_from_slice(&self.tau_applied);
        if let Some(fr) = frictional {
            // The frictional plant's object and tool wrenches; ε is not defined there (zeros),
            // Y is the wrenches' sum at the centre.
            let o = fr.object();
            r.object_pose.extend(o.pose.to_homogeneous().transpose().iter());
            let w = o.pose.rotation * o.omega;
            r.object_twist.extend_from_slice(&[o.velocity.x, o.velocity.y, o.velocity.z, w.x, w.y, w.z]);
            // invariant: the frictional plant has two arms (`Simulation::new`), one 6-block.
            r.eps.extend_from_slice(&[0.0; 6]);
            r.eps_ref.extend_from_slice(eps_ref.as_slice());
            let f = fr.tool_wrenches();
            for fi in f {
                r.f.extend_from_slice(fi.as_slice());
            }
            let mut y = Vec6::zeros();
            for (i, fi) in f.iter().enumerate() {
                let lever = fr.relative_tool_origin(i);
                let force = fi.fixed_rows::<3>(0).into_owned();
                let torque = fi.fixed_rows::<3>(3) + lever.cross(&force);
                y += Vec6::new(force.x, force.y, force.z, torque.x, torque.y, torque.z);
            }
            r.y.extend_from_slice(y.as_slice());
        } else {
            let m = self.data.object_pose.to_homogeneous();
            r.object_pose.extend(m.transpose().iter());
            r.object_twist.extend_from_slice(self.data.object_twist.as_slice());
            r.eps.extend_from_slice(self.data.eps.as_slice());
            match eps_ref_all {
                None => r.eps_ref.extend_from_slice(eps_ref.as_slice()),
                Some(Some(all)) => r.eps_ref.extend_from_slice(all),
                Some(None) => r.eps_ref.resize(r.eps_ref.len() + self.closure_all.len(), 0.0),
            }
            for fi in &self.data.f {
                r.f.extend_from_slice(fi.as_slice());
            }
            r.y.extend_from_slice(self.data.y.as_slice());
        }
        r.c1.push(self.plant.c1());
        r.c.extend_from_slice(self.plant.c());
        r.energy.push(energy);
        r.pose_error.extend_from_slice(pose_error.as_slice());
        r.closure_error.extend_from_slice(&self.closure_all);
        r.saturated.push(self.saturated);
        r.limits.extend_from_slice(&self.flags);
        r.force_policy.push(force_policy);
        for l in &self.loads {
            r.grasp_margin.push(l.margin.margin);
            r.grasp_binding.push(l.margin.binding.index());
            r.grasp_normal.push(l.normal);
            r.grasp_cop.extend_from_slice(&l.cop);
        }
        // The slip channels: the frictional plant's after its first step, else the welded
        // plant's (no slip, every contact sticking; the two plants start alike). (The frictional
        // plant has two arms; the welded one k.)
        for i in 0..self.plant.arm_count() {
            let count = crate::frictional::arms::contact_count(self.plant.object().contact(i));
            let (modes, (distance, angle), twist) = match frictional {
                Some(fr) => (fr.contact_modes(i).0, fr.slip(i), fr.relative_twist(i)),
                None => ([record::CONTACT_STICK; record::CONTACTS_PER_GRASP], (0.0, 0.0), Vec6::zeros()),
            };
            r.grasp_slip_distance.push(distance);
            r.grasp_slip_angle.push(angle);
            r.grasp_relative_twist.extend_from_slice(twist.as_slice());
            for (k, &m) in modes.iter().enumerate() {
                r.grasp_contact_mode.push(if k < count { m } else { record::CONTACT_NONE });
            }
        }
    }

    /// Evaluate the current state (once) and record it if it falls on the `record_every`
    /// grid; with [`LimitPolicy::Stop`] and a joint beyond a limit, record it in any case and
    /// stop with [`SimError::Limit`]; likewise with [`SlipPolicy::Stop`] and a grasp's margin
    /// below zero, [`SimError::Slip`] (a limit is reported first).
    fn evaluate_and_record(&mut self) -> Result<(), SimError> {
        self.evaluate()?;
        let on_grid = self.steps % self.options.record_every == 0;
        let stop = self.options.limits == LimitPolicy::Stop && self.flags.iter().any(|&f| f != 0);
        let slip = if self.options.on_slip == SlipPolicy::Stop { self.loads.iter().position(|l| l.margin.margin < 0.0) } else { None };
        if on_grid || stop || slip.is_some() {
            self.push_row();
        }
        if stop {
            return Err(self.limit_error());
        }
        if let Some(i) = slip {
            let m = self.loads[i].margin;
            return Err(SimError::Slip { time: self.t, step: self.steps, arm: i + 1, margin: m.margin, binding: m.binding });
        }
        if let Some(dropped) = self.dropped {
            if self.options.on_drop == DropPolicy::Stop || self.t - dropped >= DROP_FALL_TIME * (1.0 - 1e-12) {
                self.push_row();
                return Err(SimError::Dropped { dropped, time: self.t, step: self.steps });
            }
        }
        Ok(())
    }

    /// The [`SimError::Limit`] of the current state's first flagged joint (only called when
    /// one is flagged).
    #[cold]
    fn limit_error(&self) -> SimError {
        // invariant: the caller found a flagged joint; joint 0 is a placeholder never used.
        let i = self.flags.iter().position(|&f| f != 0).unwrap_or(0);
        let arm = (0..self.plant.arm_count()).rposition(|a| self.plant.range(a).start <= i).unwrap_or(0);
        let j = i - self.plant.range(arm).start;
        let model = self.plant.arm(arm);
        let joint = &model.joints()[j];
        let f = self.flags[i];
        let (kind, value, limit) = if f & POSITION != 0 {
            let limit = if self.q[i] < joint.lower { joint.lower } else { joint.upper };
            (LimitKind::Position, self.q[i], limit)
        } else if f & VELOCITY != 0 {
            (LimitKind::Velocity, self.qd[i], joint.velocity_limit)
        } else {
            (LimitKind::Torque, self.tau_commanded[i], self.effort[i])
        };
        let violation = JointLimitViolation { arm: arm + 1, arm_name: arm_name(model), joint: joint.name.clone(), index: i, kind, value, limit };
        SimError::Limit { time: self.t, step: self.steps, violation }
    }

    /// Record the current state as the final row of a run: the controller is evaluated
    /// there (once: the next [`Self::step`] applies that torque) and the row recorded if it
    /// falls on the `record_every` grid and is not recorded yet. [`Self::run`] ends with it;
    /// a caller that drives [`Self::step`] itself calls it after its last step, so that a
    /// run of K steps has K + 1 rows (with `record_every = 1`). Allocates nothing once the
    /// record has room.
    pub fn record_state(&mut self) -> Result<(), SimError> {
        self.evaluate_and_record()
    }

    /// One step of `options.dt`: the current state is evaluated (unless it already is, as
    /// after [`Self::record_state`]) and recorded (on the `record_every` grid), then
    /// integrated and projected. Allocates nothing once the record has room
    /// ([`Record::reserve`]).
    pub fn step(&mut self) -> Result<(), SimError> {
        let n = self.plant.dof();
        let (t, h) = (self.t, self.options.dt);
        let at = |source| SimError::ClosedChain { time: t, source };
        self.evaluate_and_record()?;
        self.evaluated = false;
        if self.frictional.is_some() {
            return self.step_frictional();
        }
        match self.options.integrator {
            Integrator::SemiImplicitEuler => {
                for i in 0..n {
                    self.qd[i] += h * self.k_v[0][i];
                    self.q[i] += h * self.qd[i];
                }
            }
            Integrator::Rk4 => {
                for (stage, frac) in [(1usize, 0.5), (2, 0.5), (3, 1.0)] {
                    for i in 0..n {
                        self.x_q[i] = self.q[i] + frac * h * self.k_q[stage - 1][i];
                        self.x_v[i] = self.qd[i] + frac * h * self.k_v[stage - 1][i];
                    }
                    self.acceleration(stage, true, false).map_err(at)?;
                }
                for i in 0..n {
                    self.q[i] += h / 6.0 * (self.k_q[0][i] + 2.0 * self.k_q[1][i] + 2.0 * self.k_q[2][i] + self.k_q[3][i]);
                    self.qd[i] += h / 6.0 * (self.k_v[0][i] + 2.0 * self.k_v[1][i] + 2.0 * self.k_v[2][i] + self.k_v[3][i]);
                }
            }
        }
        let t1 = t + h;
        if self.q.iter().chain(self.qd.iter()).any(|x| !x.is_finite()) {
            return Err(SimError::Diverged { time: t1, cause: self.non_finite_state() });
        }
        closure_errors(&self.plant, &mut self.data, &self.q, &mut self.closure_all);
        let norm = nalgebra::DVectorView::from_slice(&self.closure_all, self.closure_all.len()).norm();
        if !(norm <= self.options.max_closure_error) {
            return Err(SimError::Diverged { time: t1, cause: Divergence::ClosureError { error: norm, max: self.options.max_closure_error } });
        }
        let at1 = |source| SimError::ClosedChain { time: t1, source };
        // The kinematics of the closure error are reused by the projections.
        project_configuration_from(&self.plant, &mut self.data, &mut self.q, &self.closure_all, self.options.projection_tol, self.options.projection_iterations).map_err(at1)?;
        project_velocity_from_kinematics(&self.plant, &mut self.data, &mut self.qd).map_err(at1)?;
        self.kinematics_at_q = true;
        self.t = t1;
        self.steps += 1;
        Ok(())
    }

    /// [`Self::step`] on the frictional plant, after the evaluation: the held torque less the
    /// damping over one step of the plant, its arms' state mirrored, a drop noted.
    fn step_frictional(&mut self) -> Result<(), SimError> {
        let (t, h) = (self.t, self.options.dt);
        let t1 = t + h;
        // invariant: only called when the frictional plant exists.
        let fr = self.frictional.as_deref_mut().expect("the frictional plant");
        fr.step(h, &self.tau_applied).map_err(|source| SimError::Frictional { time: t, source })?;
        self.q.copy_from_slice(fr.q());
        self.qd.copy_from_slice(fr.qd());
        self.sensors.copy_from_slice(fr.tool_wrenches());
        self.sensed = true;
        let slid = (0..2).any(|i| fr.slip(i).0 > DROP_DISTANCE);
        if self.dropped.is_none() && (fr.separated(DROP_GAP) || slid) {
            self.dropped = Some(t1);
        }
        if self.q.iter().chain(self.qd.iter()).any(|x| !x.is_finite()) {
            return Err(SimError::Diverged { time: t1, cause: self.non_finite_state() });
        }
        self.kinematics_at_q = false;
        self.t = t1;
        self.steps += 1;
        Ok(())
    }

    /// The first non-finite entry of the state (`q` before `q̇`), for a divergence (only
    /// called once one is known to exist).
    #[cold]
    fn non_finite_state(&self) -> Divergence {
        for (quantity, v) in [("q", &self.q), ("qd", &self.qd)] {
            if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Divergence::StateNotFinite { quantity, index, value };
            }
        }
        // invariant: not reached, the caller found a non-finite entry; NaN names no entry.
        Divergence::StateNotFinite { quantity: "q", index: 0, value: f64::NAN }
    }

    /// Run for `duration` seconds (rounded to whole steps), then record the final state
    /// ([`Self::record_state`]): K steps give K + 1 rows (the state at the start of each
    /// step, then the final one; with `record_every = k`, the states after 0, k, 2k, … steps).
    /// A following run starts from that state and reuses its evaluation. On failure the
    /// record keeps every row up to the failing step; with [`LimitPolicy::Stop`], up to and
    /// including the row with the joint beyond its limit (with [`SlipPolicy::Stop`], the row
    /// with the grasp lost).
    ///
    /// Refused before any step ([`SimError::RunLength`]): a non-finite or negative duration,
    /// more than [`crate::error::MAX_RUN_STEPS`] steps, or a record that would grow past
    /// [`crate::error::MAX_RECORD_BYTES`] or cannot be allocated.
    pub fn run(&mut self, duration: f64) -> Result<(), SimError> {
        Simulator::run(self, duration)
    }
}

/// [`Simulation::step`] records the state before it, a run ends with [`Simulation::record_state`].
impl<C: Controller> Simulator for Simulation<C> {
    type Record = Record;
    type Error = SimError;
    fn time(&self) -> f64 {
        self.t
    }
    fn dt(&self) -> f64 {
        self.options.dt
    }
    fn record(&self) -> &Record {
        &self.record
    }
    fn recorded_rows(&self) -> usize {
        self.record.len()
    }
    fn take_record(&mut self) -> Record {
        Simulation::take_record(self)
    }
    fn clear_record(&mut self) {
        Simulation::clear_record(self)
    }
    fn prepare_run(&mut self, duration: f64) -> Result<usize, SimError> {
        let steps = RunLengthError::steps(duration, self.options.dt)?;
        self.record.try_reserve(steps / self.options.record_every + 2)?;
        Ok(steps)
    }
    #[inline]
    fn record_step(&mut self) -> Result<(), SimError> {
        self.step()
    }
    fn record_end(&mut self) -> Result<(), SimError> {
        self.record_state()
    }
}

/// The first joint of the closed chain's state `(q, q̇)` outside its position limits or beyond
/// its velocity limit, as [`SimError::OutsideLimits`].
fn check_initial_limits(plant: &DualArmModel, q: &[f64], qd: &[f64], projected: bool) -> Result<(), SimError> {
    for i in 0..plant.arm_count() {
        let (arm, r) = (plant.arm(i), plant.range(i));
        if let Some(violation) = first_violation(arm, i + 1, &arm_name(arm), r.start, &q[r.clone()], Some(&qd[r])) {
            return Err(SimError::OutsideLimits { projected, violation });
        }
    }
    Ok(())
}
