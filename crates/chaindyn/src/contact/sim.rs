//! Simulation of a rigid arm in contact with an environment (MODEL.md §6–§7): fixed-step RK4
//! on `x = [q; q̇; qₑ; vₑ]`, the contact kept by projection after each step, and a record of
//! every step.
//!
//! At every RK4 stage: the arm's `Φʳ, bʳ` at its tool origin P ([`arm_terms`]); the
//! environment's true `Φᵉ, bᵉ, vᵉ` at P; the contact geometry and `Ṡᶜα`; the special basis;
//! the controller's `fʳ` (eq. (13), robot model only); `f₂ᶜ` by eq. (12); then
//! `q̈ = D⁻¹(Jᵀ fʳ + N τ₀ − C − Jᵀ fᶜ)` and the environment's rates under `fᶜ`. The outer force
//! loop's integral is updated once per step (zero-order hold).
//!
//! After each step the arm alone is projected back onto the contact: positions by Newton
//! steps `Δq = −Aᵀ (A Aᵀ)⁻¹ c` on the position error `c` of
//! [`Contact::position_error`] with `A = T₂ᵀ J`, velocities by
//! `q̇ ← q̇ − Aᵀ (A Aᵀ)⁻¹ T₂ᵀ (J q̇ − vᵉ)`.
//!
//! Unilateral contact: when the recorded `f₂ᶜ` coordinate of
//! [`Contact::unilateral_index`] is negative (the robot would have to pull),
//! [`Simulation::run`] stops with [`ContactError::Separation`] naming the time and step (the
//! record keeps every step up to and including that one), or, with
//! [`OnSeparation::ContinueBilateral`], goes on treating the contact as bilateral and marks
//! the steps.

use super::change_of_basis::ChangeOfBasis;
use super::constraint::{Contact, ContactGeometry};
use super::control::{ControlOutput, HybridController, Posture, Trajectory};
use super::dynamics::{contact_dynamics, ContactSolution};
use super::environment::{Environment, EnvironmentData};
use super::linalg::{cholesky, solve_vec};
use super::robot::{arm_acceleration, arm_terms, arm_torque};
use crate::algorithms::tool_jacobian;
use crate::data::Data;
use crate::error::ContactError;
use crate::model::Model;
use crate::spatial::Vec6;
use nalgebra::{DMatrix, DVector, Matrix6};

/// What to do when the unilateral condition fails.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnSeparation {
    Stop,
    ContinueBilateral,
}

/// Simulation options.
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    /// Fixed step (s).
    pub dt: f64,
    pub on_separation: OnSeparation,
    /// Project onto the contact after each step.
    pub project: bool,
    /// Tolerance on the position error norm and maximum Newton iterations of the projection.
    pub projection_tol: f64,
    pub projection_iterations: usize,
    /// Null-space posture task (redundant arms).
    pub posture: Option<Posture>,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self { dt: 1e-3, on_separation: OnSeparation::Stop, project: true, projection_tol: 1e-12, projection_iterations: 10, posture: None }
    }
}

/// The state of the arm and the environment after one step, and what happened in it.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepInfo {
    pub step: usize,
    pub t: f64,
    pub geometry: ContactGeometry,
    pub solution: ContactSolution,
    pub control: ControlOutput,
    /// `f₂ᶜ − f₂_d(t)` (first d entries).
    pub force_error: Vec6,
    /// Norm of the position-level constraint error before the projection.
    pub drift: f64,
    /// The unilateral condition fails at this state.
    pub separated: bool,
}

/// Everything recorded, one entry per step (entry 0 is the initial state). Per-step vectors are
/// stored flat: `q(k)` is `q[k n .. (k + 1) n]`.
#[derive(Clone, Debug, Default)]
pub struct Record {
    pub n: usize,
    pub nqe: usize,
    pub nve: usize,
    pub d: usize,
    pub t: Vec<f64>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub env_q: Vec<f64>,
    pub env_v: Vec<f64>,
    /// `fᶜ` (wrench of the robot on the environment at P, world).
    pub fc: Vec<Vec6>,
    /// `f₂ᶜ` (first d entries).
    pub f2c: Vec<Vec6>,
    /// Pose error within the freedoms `S₁ᵀ e` (first 6 − d entries).
    pub motion_error: Vec<Vec6>,
    /// `f₂ᶜ − f₂_d`.
    pub force_error: Vec<Vec6>,
    pub drift: Vec<f64>,
    pub separated: Vec<bool>,
}

impl Record {
    pub fn len(&self) -> usize {
        self.t.len()
    }
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    pub fn q(&self, k: usize) -> &[f64] {
        &self.q[k * self.n..(k + 1) * self.n]
    }
    pub fn env_q(&self, k: usize) -> &[f64] {
        &self.env_q[k * self.nqe..(k + 1) * self.nqe]
    }
    fn reserve(&mut self, steps: usize) {
        self.t.reserve(steps);
        self.q.reserve(steps * self.n);
        self.qd.reserve(steps * self.n);
        self.env_q.reserve(steps * self.nqe);
        self.env_v.reserve(steps * self.nve);
        for v in [&mut self.fc, &mut self.f2c, &mut self.motion_error, &mut self.force_error] {
            v.reserve(steps);
        }
        self.drift.reserve(steps);
        self.separated.reserve(steps);
    }
}

/// The arm, the environment, the contact and the controller (read-only during a stage).
struct Plant<T: Trajectory> {
    robot: Model,
    env: Environment,
    contact: Contact,
    controller: HybridController<T>,
    options: SimOptions,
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

/// A rigid arm in contact with an environment, under a hybrid controller.
pub struct Simulation<T: Trajectory> {
    plant: Plant<T>,
    work: Work,
    /// Time, step count and state `x = [q; q̇; qₑ; vₑ]`.
    t: f64,
    step: usize,
    x: DVector<f64>,
    k: [DVector<f64>; 4],
    xs: DVector<f64>,
    record: Record,
}

impl<T: Trajectory> Simulation<T> {
    /// A simulation from `(q, q̇)` of the arm and `(qₑ, vₑ)` of the environment, which should be
    /// consistent with the contact (it is projected onto it if `options.project`). Allocates.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        robot: Model,
        env: Environment,
        contact: Contact,
        controller: HybridController<T>,
        options: SimOptions,
        q: &[f64],
        qd: &[f64],
        qe: &[f64],
        ve: &[f64],
    ) -> Result<Self, ContactError> {
        let n = robot.dof();
        let (nqe, nve) = env.state_len();
        crate::algorithms::check_len("q", n, q.len());
        crate::algorithms::check_len("qd", n, qd.len());
        crate::algorithms::check_len("environment q", nqe, qe.len());
        crate::algorithms::check_len("environment v", nve, ve.len());
        if let Some(p) = &options.posture {
            crate::algorithms::check_len("posture q_rest", n, p.q_rest.len());
        }
        let len = 2 * n + nqe + nve;
        let mut x = DVector::zeros(len);
        x.as_mut_slice()[..n].copy_from_slice(q);
        x.as_mut_slice()[n..2 * n].copy_from_slice(qd);
        x.as_mut_slice()[2 * n..2 * n + nqe].copy_from_slice(qe);
        x.as_mut_slice()[2 * n + nqe..].copy_from_slice(ve);
        let work = Work {
            robot: Data::new(&robot),
            env: env.new_data(),
            cb: ChangeOfBasis::new(),
            tau: DVector::zeros(n),
            tau0: DVector::zeros(n),
            qdd: DVector::zeros(n),
            a: DMatrix::zeros(6, n),
        };
        let d = contact.d();
        let record = Record { n, nqe, nve, d, ..Default::default() };
        let mut sim = Self {
            plant: Plant { robot, env, contact, controller, options },
            work,
            t: 0.0,
            step: 0,
            x,
            k: std::array::from_fn(|_| DVector::zeros(len)),
            xs: DVector::zeros(len),
            record,
        };
        if sim.plant.options.project {
            project(&sim.plant, &mut sim.work, &mut sim.x)?;
        }
        Ok(sim)
    }

    pub fn time(&self) -> f64 {
        self.t
    }
    pub fn steps(&self) -> usize {
        self.step
    }
    /// The state `[q; q̇; qₑ; vₑ]`.
    pub fn state(&self) -> &DVector<f64> {
        &self.x
    }
    pub fn record(&self) -> &Record {
        &self.record
    }
    pub fn controller(&self) -> &HybridController<T> {
        &self.plant.controller
    }
    pub fn robot(&self) -> &Model {
        &self.plant.robot
    }
    pub fn environment(&self) -> &Environment {
        &self.plant.env
    }
    pub fn options(&self) -> &SimOptions {
        &self.plant.options
    }

    /// Evaluate the current state without stepping (contact force, control, errors).
    /// Allocates nothing.
    pub fn evaluate(&mut self) -> Result<StepInfo, ContactError> {
        let info = eval(&self.plant, &mut self.work, self.t, &self.x, &mut self.xs)?;
        Ok(self.info(info, 0.0))
    }

    fn info(&self, (geometry, solution, control): (ContactGeometry, ContactSolution, ControlOutput), drift: f64) -> StepInfo {
        let d = solution.d;
        let mut force_error = solution.f2c - self.plant.controller.force.at(self.t);
        for i in d..6 {
            force_error[i] = 0.0;
        }
        let separated = self.plant.contact.unilateral_index().is_some_and(|i| solution.f2c[i] < 0.0);
        StepInfo { step: self.step, t: self.t, geometry, solution, control, force_error, drift, separated }
    }

    /// One RK4 step, the projection, the evaluation of the new state and the outer-loop update.
    /// Does not record. Allocates nothing.
    pub fn step(&mut self) -> Result<StepInfo, ContactError> {
        let h = self.plant.options.dt;
        let t = self.t;
        let len = self.x.len();
        let c = [0.0, 0.5, 0.5, 1.0];
        for s in 0..4 {
            self.xs.copy_from(&self.x);
            if s > 0 {
                let (prev, rest) = self.k.split_at_mut(s);
                let _ = rest;
                self.xs.axpy(c[s] * h, &prev[s - 1], 1.0);
            }
            let xs = std::mem::take(&mut self.xs);
            let r = eval(&self.plant, &mut self.work, t + c[s] * h, &xs, &mut self.k[s]);
            self.xs = xs;
            r?;
        }
        for i in 0..len {
            self.x[i] += h / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
        }
        let n = self.plant.robot.dof();
        let nqe = self.plant.env.state_len().0;
        self.plant.env.normalize(&mut self.x.as_mut_slice()[2 * n..2 * n + nqe]);
        self.t = t + h;
        self.step += 1;
        let drift = if self.plant.options.project { project(&self.plant, &mut self.work, &mut self.x)? } else { position_error_norm(&self.plant, &mut self.work, &self.x) };
        let raw = eval(&self.plant, &mut self.work, self.t, &self.x, &mut self.xs)?;
        let info = self.info(raw, drift);
        let d = info.solution.d;
        self.plant.controller.update_integral(self.t, h, &info.solution.f2c, d);
        Ok(info)
    }

    fn push(&mut self, info: &StepInfo) {
        let n = self.plant.robot.dof();
        let (nqe, nve) = self.plant.env.state_len();
        let x = self.x.as_slice();
        let r = &mut self.record;
        r.t.push(info.t);
        r.q.extend_from_slice(&x[..n]);
        r.qd.extend_from_slice(&x[n..2 * n]);
        r.env_q.extend_from_slice(&x[2 * n..2 * n + nqe]);
        r.env_v.extend_from_slice(&x[2 * n + nqe..2 * n + nqe + nve]);
        r.fc.push(info.solution.fc);
        r.f2c.push(info.solution.f2c);
        r.motion_error.push(info.control.motion_error);
        r.force_error.push(info.force_error);
        r.drift.push(info.drift);
        r.separated.push(info.separated);
    }

    fn check_separation(&self, info: &StepInfo) -> Result<(), ContactError> {
        if info.separated && self.plant.options.on_separation == OnSeparation::Stop {
            let i = self.plant.contact.unilateral_index().expect("separated implies unilateral");
            return Err(ContactError::Separation { time: info.t, step: info.step, force: info.solution.f2c[i] });
        }
        Ok(())
    }

    /// Run `steps` steps, recording the initial state first if the record is empty. Stops at a
    /// separation (see the module notes) or any other error; the record keeps what was done.
    pub fn run(&mut self, steps: usize) -> Result<(), ContactError> {
        self.record.reserve(steps + 1);
        if self.record.is_empty() {
            let info = self.evaluate()?;
            self.push(&info);
            self.check_separation(&info)?;
        }
        for _ in 0..steps {
            let info = self.step()?;
            self.push(&info);
            self.check_separation(&info)?;
        }
        Ok(())
    }
}

/// One stage: the state derivative `dx` at `(t, x)`.
fn eval<T: Trajectory>(p: &Plant<T>, w: &mut Work, t: f64, x: &DVector<f64>, dx: &mut DVector<f64>) -> Result<(ContactGeometry, ContactSolution, ControlOutput), ContactError> {
    let n = p.robot.dof();
    let (nqe, nve) = p.env.state_len();
    let xs = x.as_slice();
    let (q, qd) = (&xs[..n], &xs[n..2 * n]);
    let (qe, ve) = (&xs[2 * n..2 * n + nqe], &xs[2 * n + nqe..]);
    let robot = arm_terms(&p.robot, &mut w.robot, q, qd)?;
    p.env.terms(&mut w.env, qe, ve, &robot.pose.translation)?;
    let geom = p.contact.geometry(&w.env.body_pose);
    let sdot_alpha = p.contact.sdot_alpha(&geom, &robot.v, &w.env.v);
    w.cb.compute(&robot.phi, &geom.sc, Some(&geom.t2))?;
    let out = p.controller.control(t, &robot, &geom, &w.cb);
    let sol = contact_dynamics(&w.cb, &robot.phi, &robot.b, &out.f_r, &w.env.phi, &w.env.b, &sdot_alpha)?;
    let tau0 = match &p.options.posture {
        Some(post) => {
            post.torque(q, qd, w.tau0.as_mut_slice());
            Some(w.tau0.as_slice())
        }
        None => None,
    };
    arm_torque(&p.robot, &mut w.robot, &out.f_r, tau0, w.tau.as_mut_slice());
    arm_acceleration(&p.robot, &mut w.robot, w.tau.as_slice(), &sol.fc, w.qdd.as_mut_slice());
    let d = dx.as_mut_slice();
    d[..n].copy_from_slice(qd);
    d[n..2 * n].copy_from_slice(w.qdd.as_slice());
    let (de_q, de_v) = d[2 * n..].split_at_mut(nqe);
    p.env.derivative(&mut w.env, qe, ve, &sol.fc, de_q, &mut de_v[..nve]);
    Ok((geom, sol, out))
}

/// `A = T₂ᵀ J` into `w.a` (rows 0..d) and the Cholesky factor of `A Aᵀ`, after `tool_jacobian`.
fn constraint_jacobian(w: &mut Work, geom: &ContactGeometry, n: usize) -> Result<(Matrix6<f64>, usize), ContactError> {
    let d = geom.t2.cols();
    let t2 = geom.t2.padded();
    for j in 0..n {
        let col = t2.tr_mul(&w.robot.jacobian.fixed_view::<6, 1>(0, j).into_owned());
        w.a.set_column(j, &col);
    }
    let mut aat = Matrix6::zeros();
    for r in 0..d {
        for c in 0..d {
            aat[(r, c)] = w.a.row(r).dot(&w.a.row(c));
        }
    }
    let l = cholesky(&aat, d).map_err(|index| ContactError::SubspaceRankDeficient { what: "T₂ᵀ J (the arm cannot move against the constraint)", index })?;
    Ok((l, d))
}

fn position_error_norm<T: Trajectory>(p: &Plant<T>, w: &mut Work, x: &DVector<f64>) -> f64 {
    let n = p.robot.dof();
    let nqe = p.env.state_len().0;
    tool_jacobian(&p.robot, &mut w.robot, &x.as_slice()[..n]);
    let body = p.env.body_pose(&mut w.env, &x.as_slice()[2 * n..2 * n + nqe]);
    let geom = p.contact.geometry(&body);
    p.contact.position_error(&geom, &w.robot.tool_pose).map_or(0.0, |c| c.norm())
}

/// Project the arm onto the contact (module notes). Returns the position error norm before.
fn project<T: Trajectory>(p: &Plant<T>, w: &mut Work, x: &mut DVector<f64>) -> Result<f64, ContactError> {
    let n = p.robot.dof();
    let (nqe, nve) = p.env.state_len();
    let mut first = None;
    let iterations = p.options.projection_iterations;
    for it in 0..=iterations {
        let xs = x.as_slice();
        tool_jacobian(&p.robot, &mut w.robot, &xs[..n]);
        let body = p.env.body_pose(&mut w.env, &xs[2 * n..2 * n + nqe]);
        let geom = p.contact.geometry(&body);
        let Some(c) = p.contact.position_error(&geom, &w.robot.tool_pose) else { break };
        let norm = c.norm();
        first.get_or_insert(norm);
        if norm <= p.options.projection_tol {
            break;
        }
        if it == iterations || !norm.is_finite() {
            return Err(ContactError::ProjectionFailed { error: norm, iterations: it });
        }
        let (l, d) = constraint_jacobian(w, &geom, n)?;
        let mut y = c;
        solve_vec(&l, d, &mut y);
        for j in 0..n {
            let mut s = 0.0;
            for r in 0..d {
                s += w.a[(r, j)] * y[r];
            }
            x[j] -= s;
        }
    }
    // Velocities: T₂ᵀ (J q̇ − vᵉ) = 0 at the projected configuration.
    let xs = x.as_slice();
    let (q, qd) = (&xs[..n], &xs[n..2 * n]);
    tool_jacobian(&p.robot, &mut w.robot, q);
    let mut v_r = Vec6::zeros();
    for j in 0..n {
        v_r += w.robot.jacobian.fixed_view::<6, 1>(0, j) * qd[j];
    }
    let (qe, ve) = (&xs[2 * n..2 * n + nqe], &xs[2 * n + nqe..2 * n + nqe + nve]);
    let pt = w.robot.tool_pose.translation;
    p.env.terms(&mut w.env, qe, ve, &pt)?;
    let geom = p.contact.geometry(&w.env.body_pose);
    tool_jacobian(&p.robot, &mut w.robot, q);
    let (l, d) = constraint_jacobian(w, &geom, n)?;
    let mut y = geom.t2.padded().tr_mul(&(v_r - w.env.v));
    for i in d..6 {
        y[i] = 0.0;
    }
    solve_vec(&l, d, &mut y);
    for j in 0..n {
        let mut s = 0.0;
        for r in 0..d {
            s += w.a[(r, j)] * y[r];
        }
        x[n + j] -= s;
    }
    Ok(first.unwrap_or(0.0))
}
