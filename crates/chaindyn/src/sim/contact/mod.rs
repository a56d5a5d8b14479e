//! ContactSimulation of a robot in contact with an environment (docs/theory.md §6–§7): fixed-step RK4 (or
//! semi-implicit Euler), the contact kept by projection after each step, and a record of every
//! step. Two robot bodies (Featherstone Fig. 3):
//!
//! - a **rigid arm** ([`ContactSimulation::new`]) whose tool is the contacting body, state
//!   `x = [q; q̇; qₑ; vₑ]`;
//! - an **end effector on a compliant wrist** ([`ContactSimulation::with_wrist`]), state
//!   `x = [q; q̇; x_E; v_E; qₑ; vₑ]` with `x_E = [p_E; quaternion (w, x, y, z)]` and
//!   `v_E = [ṗ_E; ω_E]` (world); the arm's tool frame is the flange.
//!
//! At every stage: the robot body's `Φʳ, bʳ` at P (the arm's tool origin via [`arm_terms`], or
//! the end effector's via [`CompliantWrist::terms`](crate::contact::CompliantWrist::terms)); the environment's true `Φᵉ, bᵉ, vᵉ` at P;
//! the contact geometry and `Ṡᶜα`; the special basis; the controller's `fʳ` (eq. (13), robot
//! model only); `f₂ᶜ` by eq. (12) for the wrench that actually acts on the robot body; then
//!
//! - rigid arm: `q̈ = D⁻¹(Jᵀ fʳ + N τ₀ − C − Jᵀ fᶜ)` (the commanded `fʳ` acts exactly);
//! - wrist: the spring-damper wrench `f_w` acts on the end effector,
//!   `aʳ = Φʳ (f_w − fᶜ) + bʳ`, and the arm tracks the flange target of the commanded `fʳ`
//!   ([`crate::control::wrist`]): `q̈ = D⁻¹(τ − C − Jᵀ f_w@F)`.
//!
//! and the environment's rates under `fᶜ`. The outer force loop's integral is updated once per
//! step (zero-order hold).
//!
//! After each step the robot body is projected back onto the contact: for the rigid arm,
//! positions by Newton steps `Δq = −Aᵀ (A Aᵀ)⁻¹ c` on the position error `c` of
//! [`Contact::position_error`] with `A = T₂ᵀ J`, velocities by
//! `q̇ ← q̇ − Aᵀ (A Aᵀ)⁻¹ T₂ᵀ (J q̇ − vᵉ)`; for the wrist, the end effector alone, the same with
//! `J = 1` on `[δp; δφ]` (`p ← p + δp`, `R ← exp(δφ) R`). Custom contacts are projected on
//! positions only when they have a reference ([`Contact::with_reference`]); without one,
//! [`ContactSimulation::new`] takes the initial relative pose as the reference.
//!
//! Unilateral contact ([`Contact::unilateral_state`]): when the recorded normal force is
//! negative (the robot would have to pull), [`ContactSimulation::run`] stops with
//! [`ContactSimError::Separation`] naming the time and step; when a face with an extent tips over
//! (the centre of pressure leaves the face), with [`ContactSimError::Tipping`]. The record keeps
//! every step up to and including that one. With [`OnSeparation::ContinueBilateral`] it goes on
//! treating the contact as bilateral and marks the steps.

use crate::contact::change_of_basis::ChangeOfBasis;
use crate::contact::constraint::{Contact, ContactGeometry, ContactKind, UnilateralState};
use crate::control::hybrid::{ControlOutput, HybridController, MotionTarget, Trajectory};
use crate::contact::dynamics::{contact_dynamics, ContactSolution};
use crate::contact::environment::{Environment, EnvironmentData};
use crate::linalg::llt::{block_cholesky, block_solve_vec};
use super::limits::{arm_name, first_violation, JointBounds, LimitKind, LimitPolicy, POSITION};
use super::simulator::Simulator;
use super::Integrator;
use crate::contact::rigid_body::RigidBody;
use crate::contact::robot::{arm_acceleration, arm_terms, arm_torque};
use crate::control::wrist::{wrench_at, WristRobot};
use crate::algorithms::tool_jacobian;
use crate::data::Data;
use crate::contact::ContactError;
use crate::sim::RunLengthError;
use crate::model::Model;
use crate::spatial::{ang, lin, vec6, Vec6, SE3};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, UnitQuaternion};
use std::ops::Range;

mod state;
pub use state::{ContactRestoreError, ContactSimState};
// The options, the record and the summary, each in its file (the same split as the closed
// chain's).
mod error;
mod options;
pub mod record;
pub mod summary;
pub use error::{ContactSimError, ContactSimOptionsError};
pub use options::{ContactSimOptions, OnSeparation};
pub use record::{ContactRecord, StepInfo};

/// Where each part of the state lives.
#[derive(Clone, Copy, Debug)]
struct Layout {
    n: usize,
    /// 13 with a compliant wrist (`x_E`, `v_E`), else 0.
    ne: usize,
    nqe: usize,
    nve: usize,
}

impl Layout {
    fn len(&self) -> usize {
        2 * self.n + self.ne + self.nqe + self.nve
    }
    fn q(&self) -> Range<usize> {
        0..self.n
    }
    fn qd(&self) -> Range<usize> {
        self.n..2 * self.n
    }
    fn ee_q(&self) -> Range<usize> {
        2 * self.n..2 * self.n + 7
    }
    fn ee_v(&self) -> Range<usize> {
        2 * self.n + 7..2 * self.n + 13
    }
    fn env_q(&self) -> Range<usize> {
        let s = 2 * self.n + self.ne;
        s..s + self.nqe
    }
    fn env_v(&self) -> Range<usize> {
        let s = 2 * self.n + self.ne + self.nqe;
        s..s + self.nve
    }
    /// The end effector's pose and twist in `x` (wrist only).
    fn ee(&self, x: &[f64]) -> (SE3, Vec6) {
        (RigidBody::pose_of_state(&x[self.ee_q()]), Vec6::from_column_slice(&x[self.ee_v()]))
    }
}

/// The robot, the environment, the contact and the controller (read-only during a stage).
struct Plant<T: Trajectory> {
    robot: Model,
    wrist: Option<WristRobot>,
    env: Environment,
    contact: Contact,
    controller: HybridController<T>,
    options: ContactSimOptions,
    layout: Layout,
}

/// Per-stage workspace.
struct Work {
    robot: Data,
    env: EnvironmentData,
    cb: ChangeOfBasis,
    tau: DVector<f64>,
    tau0: DVector<f64>,
    qdd: DVector<f64>,
    a: DMatrix<f64>,
}

impl Work {
    /// The buffers of a simulation of `robot` against `env`, for a new or a restored one.
    fn new(robot: &Model, env: &Environment) -> Self {
        let n = robot.dof();
        Work {
            robot: Data::new(robot),
            env: env.new_data(),
            cb: ChangeOfBasis::new(),
            tau: DVector::zeros(n),
            tau0: DVector::zeros(n),
            qdd: DVector::zeros(n),
            a: DMatrix::zeros(6, n),
        }
    }
}

/// What one stage computed besides the state derivative.
#[derive(Clone, Copy, Debug)]
struct Stage {
    geometry: ContactGeometry,
    solution: ContactSolution,
    control: ControlOutput,
    applied: Vec6,
    /// The robot body's pose at P.
    body: SE3,
    /// The flange reference (wrist only).
    flange: Option<MotionTarget>,
}

/// A robot (rigid arm or arm with a compliant wrist) in contact with an environment, under a
/// hybrid controller.
pub struct ContactSimulation<T: Trajectory> {
    plant: Plant<T>,
    work: Work,
    /// Time, step count and state (module notes).
    t: f64,
    step: usize,
    x: DVector<f64>,
    k: [DVector<f64>; 4],
    xs: DVector<f64>,
    record: ContactRecord,
    /// The initial state has been recorded (rows may have been cleared since).
    record_started: bool,
    /// The robot's position and velocity limits.
    bounds: JointBounds,
}

impl<T: Trajectory> ContactSimulation<T> {
    /// A rigid arm: a simulation from `(q, q̇)` of the arm and `(qₑ, vₑ)` of the environment,
    /// which should be consistent with the contact (it is projected onto it if
    /// `options.project`). A custom contact without a reference gets the initial relative pose
    /// as its reference. Allocates.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        robot: Model,
        env: Environment,
        contact: Contact,
        controller: HybridController<T>,
        options: ContactSimOptions,
        q: &[f64],
        qd: &[f64],
        qe: &[f64],
        ve: &[f64],
    ) -> Result<Self, ContactSimError> {
        Self::build(robot, None, env, contact, controller, options, q, qd, None, qe, ve)
    }

    /// An arm whose flange carries an end effector on a compliant wrist (the end effector is the
    /// contacting body, P its frame's origin): from `(q, q̇)` of the arm, the end effector's
    /// pose `ee` and twist `[ṗ_E; ω_E]`, and `(qₑ, vₑ)` of the environment. `robot`'s tool
    /// frame is the flange. The end effector is projected onto the contact if
    /// `options.project`; the arm is not (see [`ContactSimulation::flange_reference`] and
    /// [`ContactSimulation::set_arm_state`] to start it at the flange target). Allocates.
    #[allow(clippy::too_many_arguments)]
    pub fn with_wrist(
        robot: Model,
        wrist: WristRobot,
        env: Environment,
        contact: Contact,
        controller: HybridController<T>,
        options: ContactSimOptions,
        q: &[f64],
        qd: &[f64],
        ee: &SE3,
        ee_twist: &Vec6,
        qe: &[f64],
        ve: &[f64],
    ) -> Result<Self, ContactSimError> {
        Self::build(robot, Some(wrist), env, contact, controller, options, q, qd, Some((ee, ee_twist)), qe, ve)
    }

    #[allow(clippy::too_many_arguments)]
    fn build(
        robot: Model,
        wrist: Option<WristRobot>,
        env: Environment,
        mut contact: Contact,
        controller: HybridController<T>,
        options: ContactSimOptions,
        q: &[f64],
        qd: &[f64],
        ee: Option<(&SE3, &Vec6)>,
        qe: &[f64],
        ve: &[f64],
    ) -> Result<Self, ContactSimError> {
        let n = robot.dof();
        let (nqe, nve) = env.state_len();
        crate::algorithms::check_len("q", n, q.len());
        crate::algorithms::check_len("qd", n, qd.len());
        crate::algorithms::check_len("environment q", nqe, qe.len());
        crate::algorithms::check_len("environment v", nve, ve.len());
        options.check()?;
        if let Some(p) = &options.posture {
            crate::algorithms::check_len("posture q_rest", n, p.q_rest.len());
        }
        check_robot_limits(&robot, q, qd, false)?;
        let layout = Layout { n, ne: if wrist.is_some() { 13 } else { 0 }, nqe, nve };
        let len = layout.len();
        let mut x = DVector::zeros(len);
        x.as_mut_slice()[layout.q()].copy_from_slice(q);
        x.as_mut_slice()[layout.qd()].copy_from_slice(qd);
        if let Some((pose, twist)) = ee {
            let r = UnitQuaternion::from_matrix(&pose.rotation);
            let t = pose.translation;
            x.as_mut_slice()[layout.ee_q()].copy_from_slice(&[t.x, t.y, t.z, r.w, r.i, r.j, r.k]);
            x.as_mut_slice()[layout.ee_v()].copy_from_slice(twist.as_slice());
        }
        x.as_mut_slice()[layout.env_q()].copy_from_slice(qe);
        x.as_mut_slice()[layout.env_v()].copy_from_slice(ve);
        let mut work = Work::new(&robot, &env);
        if matches!(contact.kind(), ContactKind::Custom { .. }) && contact.reference().is_none() {
            // The initial relative pose of the robot body in C.
            let body = match ee {
                Some((pose, _)) => *pose,
                None => {
                    tool_jacobian(&robot, &mut work.robot, q);
                    work.robot.tool_pose
                }
            };
            let frame = (env.body_pose(&mut work.env, qe) * *contact.surface()).inverse();
            contact = contact.with_reference(frame * body)?;
        }
        let d = contact.d();
        let record = ContactRecord { n, nqe, nve, d, ..Default::default() };
        let bounds = JointBounds::new(&[&robot]);
        let mut sim = Self {
            plant: Plant { robot, wrist, env, contact, controller, options, layout },
            work,
            t: 0.0,
            step: 0,
            x,
            k: std::array::from_fn(|_| DVector::zeros(len)),
            xs: DVector::zeros(len),
            record,
            record_started: false,
            bounds,
        };
        if sim.plant.options.project {
            project(&sim.plant, &mut sim.work, &mut sim.x)?;
            sim.check_arm_limits(true)?;
        }
        Ok(sim)
    }

    /// Time (s).
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Steps taken.
    pub fn steps(&self) -> usize {
        self.step
    }
    /// The state (module notes: `[q; q̇; qₑ; vₑ]`, or `[q; q̇; x_E; v_E; qₑ; vₑ]` with a wrist).
    pub fn state(&self) -> &DVector<f64> {
        &self.x
    }
    /// The record.
    pub fn record(&self) -> &ContactRecord {
        &self.record
    }
    /// Drop the recorded rows, keeping their capacity (a caller streaming the rows out keeps
    /// the record at a few rows). The initial state is not recorded again by [`Self::run`].
    pub fn clear_record(&mut self) {
        self.record.clear();
        self.record_started = true;
    }
    /// The controller.
    pub fn controller(&self) -> &HybridController<T> {
        &self.plant.controller
    }
    /// The robot's model.
    pub fn robot(&self) -> &Model {
        &self.plant.robot
    }
    /// The compliant wrist and its flange controller, if any.
    pub fn wrist(&self) -> Option<&WristRobot> {
        self.plant.wrist.as_ref()
    }
    /// The environment.
    pub fn environment(&self) -> &Environment {
        &self.plant.env
    }
    /// The contact.
    pub fn contact(&self) -> &Contact {
        &self.plant.contact
    }
    /// The options.
    pub fn options(&self) -> &ContactSimOptions {
        &self.plant.options
    }

    /// Switch the integrator for the following steps.
    pub fn set_integrator(&mut self, integrator: Integrator) {
        self.plant.options.integrator = integrator;
    }

    /// Replace the arm's `(q, q̇)` (e.g. to start it at [`ContactSimulation::flange_reference`]);
    /// the rigid arm is projected onto the contact if `options.project`. Records nothing.
    #[track_caller]
    pub fn set_arm_state(&mut self, q: &[f64], qd: &[f64]) -> Result<(), ContactSimError> {
        let l = self.plant.layout;
        crate::algorithms::check_len("q", l.n, q.len());
        crate::algorithms::check_len("qd", l.n, qd.len());
        check_robot_limits(&self.plant.robot, q, qd, false)?;
        let before = self.x.clone();
        self.x.as_mut_slice()[l.q()].copy_from_slice(q);
        self.x.as_mut_slice()[l.qd()].copy_from_slice(qd);
        if self.plant.options.project && self.plant.wrist.is_none() {
            let checked = project(&self.plant, &mut self.work, &mut self.x).and_then(|_| self.check_arm_limits(true));
            if let Err(e) = checked {
                self.x = before;
                return Err(e);
            }
        }
        Ok(())
    }

    /// [`check_robot_limits`] of the arm's part of the state.
    fn check_arm_limits(&self, projected: bool) -> Result<(), ContactSimError> {
        let (l, x) = (self.plant.layout, self.x.as_slice());
        check_robot_limits(&self.plant.robot, &x[l.q()], &x[l.qd()], projected)
    }

    /// The flange reference (pose, twist, classical acceleration) that the arm behind the wrist
    /// tracks at the current state; `None` for a rigid arm. Allocates nothing.
    pub fn flange_reference(&mut self) -> Result<Option<MotionTarget>, ContactSimError> {
        Ok(eval(&self.plant, &mut self.work, self.t, &self.x, &mut self.xs)?.flange)
    }

    /// Evaluate the current state without stepping (contact force, control, errors).
    /// Allocates nothing.
    pub fn evaluate(&mut self) -> Result<StepInfo, ContactSimError> {
        let stage = eval(&self.plant, &mut self.work, self.t, &self.x, &mut self.xs)?;
        Ok(self.info(&stage, 0.0))
    }

    fn info(&self, s: &Stage, drift: f64) -> StepInfo {
        let d = s.solution.d;
        let mut force_error = s.solution.f2c - self.plant.controller.force.at(self.t);
        for i in d..6 {
            force_error[i] = 0.0;
        }
        let unilateral = self.plant.contact.unilateral_state(&s.geometry, &s.solution.f2c, &s.body.rotation);
        StepInfo {
            step: self.step,
            t: self.t,
            geometry: s.geometry,
            solution: s.solution,
            control: s.control,
            applied: s.applied,
            force_error,
            drift,
            unilateral,
            separated: unilateral != UnilateralState::Holds,
        }
    }

    /// One integrator step, the projection, the evaluation of the new state and the outer-loop
    /// update. Does not record. Allocates nothing.
    pub fn step(&mut self) -> Result<StepInfo, ContactSimError> {
        let h = self.plant.options.dt;
        let t = self.t;
        match self.plant.options.integrator {
            Integrator::Rk4 => self.rk4(t, h)?,
            Integrator::SemiImplicitEuler => self.semi_implicit_euler(t, h)?,
        }
        let l = self.plant.layout;
        self.plant.env.normalize(&mut self.x.as_mut_slice()[l.env_q()]);
        if self.plant.wrist.is_some() {
            RigidBody::normalize_state(&mut self.x.as_mut_slice()[l.ee_q()]);
        }
        self.t = t + h;
        self.step += 1;
        let drift = if self.plant.options.project { project(&self.plant, &mut self.work, &mut self.x)? } else { position_error_norm(&self.plant, &mut self.work, &self.x) };
        let stage = eval(&self.plant, &mut self.work, self.t, &self.x, &mut self.xs)?;
        let info = self.info(&stage, drift);
        let d = info.solution.d;
        self.plant.controller.update_integral(self.t, h, &info.solution.f2c, d);
        self.plant.controller.measured_transmission = info.applied - info.control.f_r;
        Ok(info)
    }

    fn rk4(&mut self, t: f64, h: f64) -> Result<(), ContactError> {
        let c = [0.0, 0.5, 0.5, 1.0];
        for s in 0..4 {
            self.xs.copy_from(&self.x);
            if s > 0 {
                let (prev, _) = self.k.split_at_mut(s);
                self.xs.axpy(c[s] * h, &prev[s - 1], 1.0);
            }
            let xs = std::mem::take(&mut self.xs);
            let r = eval(&self.plant, &mut self.work, t + c[s] * h, &xs, &mut self.k[s]);
            self.xs = xs;
            r?;
        }
        for i in 0..self.x.len() {
            self.x[i] += h / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
        }
        Ok(())
    }

    /// `v += h v̇(x)`, then `q += h q̇(q, v)` with the new velocities.
    fn semi_implicit_euler(&mut self, t: f64, h: f64) -> Result<(), ContactError> {
        let l = self.plant.layout;
        eval(&self.plant, &mut self.work, t, &self.x, &mut self.k[0])?;
        self.advance(h, [l.qd(), l.env_v()], l.ee_v());
        let (x, k) = (self.x.as_slice(), self.k[0].as_mut_slice());
        k[l.q()].copy_from_slice(&x[l.qd()]);
        if self.plant.wrist.is_some() {
            RigidBody::position_rate(&x[l.ee_q()], &x[l.ee_v()], &mut k[l.ee_q()]);
        }
        self.plant.env.position_rate(&x[l.env_q()], &x[l.env_v()], &mut k[l.env_q()]);
        self.advance(h, [l.q(), l.env_q()], l.ee_q());
        Ok(())
    }

    /// `x += h k₀` over `ranges`, and over `ee` with a compliant wrist.
    fn advance(&mut self, h: f64, ranges: [Range<usize>; 2], ee: Range<usize>) {
        let ee = if self.plant.wrist.is_some() { ee } else { 0..0 };
        for i in ranges.into_iter().chain(std::iter::once(ee)).flatten() {
            self.x[i] += h * self.k[0][i];
        }
    }

    fn push(&mut self, info: &StepInfo) {
        let l = self.plant.layout;
        let x = self.x.as_slice();
        let r = &mut self.record;
        r.t.push(info.t);
        r.q.extend_from_slice(&x[l.q()]);
        r.qd.extend_from_slice(&x[l.qd()]);
        r.env_q.extend_from_slice(&x[l.env_q()]);
        r.env_v.extend_from_slice(&x[l.env_v()]);
        if self.plant.wrist.is_some() {
            r.ee_q.extend_from_slice(&x[l.ee_q()]);
            r.ee_v.extend_from_slice(&x[l.ee_v()]);
        }
        r.fc.push(info.solution.fc);
        r.f2c.push(info.solution.f2c);
        r.f_r.push(info.control.f_r);
        r.applied.push(info.applied);
        r.motion_error.push(info.control.motion_error);
        r.force_error.push(info.force_error);
        r.drift.push(info.drift);
        r.separated.push(info.separated);
        r.tipped.push(matches!(info.unilateral, UnilateralState::Tips { .. }));
        let start = r.limits.len();
        r.limits.resize(start + l.n, 0);
        self.bounds.flag(&x[l.q()], &x[l.qd()], &mut r.limits[start..]);
    }

    fn check_separation(&self, info: &StepInfo) -> Result<(), ContactSimError> {
        if self.plant.options.on_separation == OnSeparation::ContinueBilateral {
            return Ok(());
        }
        match info.unilateral {
            UnilateralState::Holds => Ok(()),
            UnilateralState::Pulls { force } => Err(ContactSimError::Separation { time: info.t, step: info.step, force }),
            UnilateralState::Tips { cop } => {
                // invariant: the tipping state is only computed for faces with an extent.
                let [half_x, half_y] = self.plant.contact.face_extent().expect("tipping implies a face extent");
                Err(ContactSimError::Tipping { time: info.t, step: info.step, cop_x: cop[0], cop_y: cop[1], half_x, half_y })
            }
        }
    }

    /// With [`LimitPolicy::Stop`]: the [`ContactSimError::Limit`] of the last recorded row if it
    /// has a joint beyond a limit.
    fn check_limits(&self, info: &StepInfo) -> Result<(), ContactSimError> {
        if self.plant.options.limits != LimitPolicy::Stop {
            return Ok(());
        }
        let flags = &self.record.limits[self.record.limits.len() - self.plant.layout.n..];
        match flags.iter().position(|&f| f != 0) {
            None => Ok(()),
            Some(i) => Err(self.limit_error(info, i, flags[i])),
        }
    }

    #[cold]
    fn limit_error(&self, info: &StepInfo, i: usize, flag: u8) -> ContactSimError {
        let (l, x) = (self.plant.layout, self.x.as_slice());
        let robot = &self.plant.robot;
        let joint = &robot.joints()[i];
        let (q, qd) = (x[l.q()][i], x[l.qd()][i]);
        let (kind, value, limit) = if flag & POSITION != 0 {
            (LimitKind::Position, q, if q < joint.lower { joint.lower } else { joint.upper })
        } else {
            (LimitKind::Velocity, qd, joint.velocity_limit)
        };
        let violation = crate::model::JointLimitViolation { arm: 0, arm_name: arm_name(robot), joint: joint.name.clone(), index: i, kind, value, limit };
        ContactSimError::Limit { time: info.t, step: info.step, violation }
    }

    /// Run for `duration` seconds, `round(duration / dt)` steps as in
    /// [`crate::sim::Simulation::run`] (the module notes of [`crate::sim`]), recording the
    /// initial state first if the record is empty. Stops at a separation (see the module notes)
    /// or any other error; the record keeps what was done.
    ///
    /// Refused before any step ([`ContactSimError::RunLength`]): a non-finite or negative
    /// duration, more than [`crate::error::MAX_RUN_STEPS`] steps, or a record that would grow
    /// past [`crate::error::MAX_RECORD_BYTES`] or cannot be allocated.
    pub fn run(&mut self, duration: f64) -> Result<(), ContactSimError> {
        Simulator::run(self, duration)
    }

    /// Record the initial state if nothing is recorded yet (and the record was never
    /// cleared), checking the separation and the limits there.
    fn record_start(&mut self) -> Result<(), ContactSimError> {
        if self.record.is_empty() && !self.record_started {
            let info = self.evaluate()?;
            self.push(&info);
            self.check_separation(&info)?;
            self.check_limits(&info)?;
        }
        Ok(())
    }

    /// Take the record out, leaving an empty one; the initial state is not recorded again.
    pub fn take_record(&mut self) -> ContactRecord {
        let empty = ContactRecord { n: self.record.n, nqe: self.record.nqe, nve: self.record.nve, d: self.record.d, ..Default::default() };
        self.record_started = true;
        std::mem::replace(&mut self.record, empty)
    }
}

/// A step records the initial state first if nothing is recorded yet, then the state after
/// it; a run has nothing to add at its end but the initial state of a run of no step.
impl<T: Trajectory> Simulator for ContactSimulation<T> {
    type Record = ContactRecord;
    type Error = ContactSimError;
    fn time(&self) -> f64 {
        self.t
    }
    fn dt(&self) -> f64 {
        self.plant.options.dt
    }
    fn record(&self) -> &ContactRecord {
        &self.record
    }
    fn recorded_rows(&self) -> usize {
        self.record.len()
    }
    fn take_record(&mut self) -> ContactRecord {
        ContactSimulation::take_record(self)
    }
    fn clear_record(&mut self) {
        ContactSimulation::clear_record(self)
    }
    fn prepare_run(&mut self, duration: f64) -> Result<usize, ContactSimError> {
        let steps = RunLengthError::steps(duration, self.plant.options.dt)?;
        self.record.try_reserve(steps + 1, self.plant.wrist.is_some())?;
        Ok(steps)
    }
    fn record_step(&mut self) -> Result<(), ContactSimError> {
        self.record_start()?;
        let info = self.step()?;
        self.push(&info);
        self.check_separation(&info)?;
        self.check_limits(&info)
    }
    fn record_end(&mut self) -> Result<(), ContactSimError> {
        self.record_start()
    }
}

/// The robot's state `(q, q̇)` with a joint outside its position limits or beyond its velocity
/// limit, as [`ContactSimError::OutsideLimits`].
fn check_robot_limits(robot: &Model, q: &[f64], qd: &[f64], projected: bool) -> Result<(), ContactSimError> {
    match first_violation(robot, 0, &arm_name(robot), 0, q, Some(qd)) {
        Some(violation) => Err(ContactSimError::OutsideLimits { projected, violation }),
        None => Ok(()),
    }
}

/// One stage: the state derivative `dx` at `(t, x)`.
fn eval<T: Trajectory>(p: &Plant<T>, w: &mut Work, t: f64, x: &DVector<f64>, dx: &mut DVector<f64>) -> Result<Stage, ContactError> {
    let l = p.layout;
    let xs = x.as_slice();
    let (q, qd) = (&xs[l.q()], &xs[l.qd()]);
    let (qe, ve) = (&xs[l.env_q()], &xs[l.env_v()]);
    let arm = arm_terms(&p.robot, &mut w.robot, q, qd)?;
    // The robot body at P and the wrench acting on it (the wrist's; the commanded one below).
    let (body, f_wrist) = match &p.wrist {
        None => (arm, None),
        Some(wr) => {
            let (pose, twist) = l.ee(xs);
            (wr.wrist.terms(&pose, &twist), Some(wr.wrist.wrench(&arm.pose, &arm.v, &pose, &twist)))
        }
    };
    p.env.terms(&mut w.env, qe, ve, &body.pose.translation)?;
    let geom = p.contact.geometry(&w.env.body_pose);
    let sdot_alpha = p.contact.sdot_alpha(&geom, &body.v, &w.env.v);
    w.cb.compute(&body.phi, &geom.sc, Some(&geom.t2))?;
    let out = p.controller.control_moving(t, &body, &geom, &w.env.v, &w.cb);
    let applied = f_wrist.unwrap_or(out.f_r);
    let sol = contact_dynamics(&w.cb, &body.phi, &body.b, &applied, &w.env.phi, &w.env.b, &sdot_alpha)?;
    let tau0 = match &p.options.posture {
        Some(post) => {
            post.torque(q, qd, w.tau0.as_mut_slice());
            Some(w.tau0.as_slice())
        }
        None => None,
    };
    let d = dx.as_mut_slice();
    let mut flange = None;
    match &p.wrist {
        None => {
            arm_torque(&p.robot, &mut w.robot, &out.f_r, tau0, w.tau.as_mut_slice());
            arm_acceleration(&p.robot, &mut w.robot, w.tau.as_slice(), &sol.fc, w.qdd.as_mut_slice());
        }
        Some(wr) => {
            // The arm tracks the flange target of the commanded fʳ (crate::control::wrist), with the
            // motion channel's S₁ u_m as the end effector's feedforward acceleration.
            let mut a_ff = Vec6::zeros();
            for j in 0..w.cb.freedoms() {
                a_ff += w.cb.s1().column(j) * out.u_m[j];
            }
            let reference = wr.flange_reference(&out.f_r, &body.pose, &body.v, &a_ff);
            let f_at_flange = wrench_at(&applied, &body.pose.translation, &arm.pose.translation);
            let g = wr.flange_wrench(&arm, &reference, &f_at_flange)?;
            arm_torque(&p.robot, &mut w.robot, &g, tau0, w.tau.as_mut_slice());
            arm_acceleration(&p.robot, &mut w.robot, w.tau.as_slice(), &f_at_flange, w.qdd.as_mut_slice());
            let ee_q = &xs[l.ee_q()];
            RigidBody::position_rate(ee_q, &xs[l.ee_v()], &mut d[l.ee_q()]);
            let rate = RigidBody::twist_rate(&body.pose, &body.v, &body.pose.translation, &sol.a_r);
            d[l.ee_v()].copy_from_slice(rate.as_slice());
            flange = Some(reference);
        }
    }
    d[l.q()].copy_from_slice(qd);
    d[l.qd()].copy_from_slice(w.qdd.as_slice());
    let (eq, ev) = (l.env_q(), l.env_v());
    let (de_q, de_v) = d[eq.start..].split_at_mut(eq.len());
    p.env.derivative(&mut w.env, qe, ve, &sol.fc, de_q, &mut de_v[..ev.len()]);
    Ok(Stage { geometry: geom, solution: sol, control: out, applied, body: body.pose, flange })
}

/// `A = T₂ᵀ E J` into `w.a` (rows 0..d), `E = diag(1, M)` with `M` the rotation-error rate
/// ([`Contact::rotation_error_rate`]; 1 for the velocity constraint), and the Cholesky factor
/// of `A Aᵀ`, after `tool_jacobian`.
fn constraint_jacobian(w: &mut Work, geom: &ContactGeometry, m: &Matrix3<f64>, n: usize) -> Result<(Matrix6<f64>, usize), ContactError> {
    let d = geom.t2.cols();
    let t2 = geom.t2.padded();
    for j in 0..n {
        let jj = w.robot.jacobian.fixed_view::<6, 1>(0, j).into_owned();
        let col = t2.tr_mul(&vec6(&lin(&jj), &(m * ang(&jj))));
        w.a.set_column(j, &col);
    }
    let mut aat = Matrix6::zeros();
    for r in 0..d {
        for c in 0..d {
            aat[(r, c)] = w.a.row(r).dot(&w.a.row(c));
        }
    }
    let l = block_cholesky(&aat, d).map_err(|index| ContactError::SubspaceRankDeficient { what: "T₂ᵀ J (the arm cannot move against the constraint)", index })?;
    Ok((l, d))
}

/// The robot body's pose at P in state `x` (the arm's tool via forward kinematics, or the end
/// effector) and the environment's contact geometry. Leaves `w.robot.jacobian` at `q`.
fn body_and_geometry<T: Trajectory>(p: &Plant<T>, w: &mut Work, x: &[f64]) -> (SE3, ContactGeometry) {
    let l = p.layout;
    let body = match &p.wrist {
        None => {
            tool_jacobian(&p.robot, &mut w.robot, &x[l.q()]);
            w.robot.tool_pose
        }
        Some(_) => l.ee(x).0,
    };
    let env_pose = p.env.body_pose(&mut w.env, &x[l.env_q()]);
    (body, p.contact.geometry(&env_pose))
}

fn position_error_norm<T: Trajectory>(p: &Plant<T>, w: &mut Work, x: &DVector<f64>) -> f64 {
    let (body, geom) = body_and_geometry(p, w, x.as_slice());
    p.contact.position_error(&geom, &body).map_or(0.0, |c| c.norm())
}

/// Project the robot body onto the contact (module notes). Returns the position error norm
/// before.
fn project<T: Trajectory>(p: &Plant<T>, w: &mut Work, x: &mut DVector<f64>) -> Result<f64, ContactSimError> {
    let l = p.layout;
    let n = l.n;
    let wrist = p.wrist.is_some();
    let mut first = None;
    let iterations = p.options.projection_iterations;
    for it in 0..=iterations {
        let (body, geom) = body_and_geometry(p, w, x.as_slice());
        let Some(c) = p.contact.position_error(&geom, &body) else { break };
        let norm = c.norm();
        first.get_or_insert(norm);
        if norm <= p.options.projection_tol {
            break;
        }
        if it == iterations || !norm.is_finite() {
            return Err(ContactSimError::ProjectionFailed { error: norm, iterations: it });
        }
        let m = p.contact.rotation_error_rate(&geom, &body);
        if wrist {
            // J = 1 on [δp; δφ]: δ = −Aᵀ (A Aᵀ)⁻¹ c, A = T₂ᵀ E.
            let mut e = Matrix6::identity();
            e.fixed_view_mut::<3, 3>(3, 3).copy_from(&m);
            let delta = -pinv_t(&(geom.t2.padded().transpose() * e), geom.t2.cols(), &c)?;
            let xs = x.as_mut_slice();
            for i in 0..3 {
                xs[l.ee_q().start + i] += delta[i];
            }
            let qq = &mut xs[l.ee_q()][3..7];
            let r = UnitQuaternion::from_scaled_axis(ang(&delta)) * UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qq[0], qq[1], qq[2], qq[3]));
            qq.copy_from_slice(&[r.w, r.i, r.j, r.k]);
            continue;
        }
        let (lf, d) = constraint_jacobian(w, &geom, &m, n)?;
        let mut y = c;
        block_solve_vec(&lf, d, &mut y);
        for j in 0..n {
            let mut s = 0.0;
            for r in 0..d {
                s += w.a[(r, j)] * y[r];
            }
            x[j] -= s;
        }
    }
    // Velocities: T₂ᵀ (vʳ − vᵉ) = 0 at the projected configuration.
    let xs = x.as_slice();
    let (body, v_r) = match &p.wrist {
        None => {
            let qd = &xs[l.qd()];
            tool_jacobian(&p.robot, &mut w.robot, &xs[l.q()]);
            let mut v_r = Vec6::zeros();
            for j in 0..n {
                v_r += w.robot.jacobian.fixed_view::<6, 1>(0, j) * qd[j];
            }
            (w.robot.tool_pose, v_r)
        }
        Some(_) => l.ee(xs),
    };
    p.env.terms(&mut w.env, &xs[l.env_q()], &xs[l.env_v()], &body.translation)?;
    let geom = p.contact.geometry(&w.env.body_pose);
    let mut y = geom.t2.padded().tr_mul(&(v_r - w.env.v));
    for i in geom.t2.cols()..6 {
        y[i] = 0.0;
    }
    if wrist {
        let dv = pinv_t(&geom.t2.padded().transpose(), geom.t2.cols(), &y)?;
        for (i, k) in l.ee_v().enumerate() {
            x[k] -= dv[i];
        }
        return Ok(first.unwrap_or(0.0));
    }
    let (lf, d) = constraint_jacobian(w, &geom, &Matrix3::identity(), n)?;
    block_solve_vec(&lf, d, &mut y);
    for j in 0..n {
        let mut s = 0.0;
        for r in 0..d {
            s += w.a[(r, j)] * y[r];
        }
        x[n + j] -= s;
    }
    Ok(first.unwrap_or(0.0))
}

/// `Aᵀ (A Aᵀ)⁻¹ c` for the first d rows of `a` and entries of `c`.
fn pinv_t(a: &Matrix6<f64>, d: usize, c: &Vec6) -> Result<Vec6, ContactError> {
    let mut a = *a;
    for r in d..6 {
        a.row_mut(r).fill(0.0);
    }
    let lf = block_cholesky(&(a * a.transpose()), d).map_err(|index| ContactError::SubspaceRankDeficient { what: "T₂", index })?;
    let mut y = *c;
    for i in d..6 {
        y[i] = 0.0;
    }
    block_solve_vec(&lf, d, &mut y);
    Ok(a.tr_mul(&y))
}
