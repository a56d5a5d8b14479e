//! [`ChainController`]: the controllers of this crate that a closed-chain simulation can hold,
//! as one type (a front end's simulation of any; the states of `crate::state` save it), and
//! [`TorqueReplay`], the replay of a torque schedule.

use super::error::ReplayError;
use super::{Controller, ZeroTorque};
use crate::closed_chain::DualArmModel;
use crate::control::DecoupledController;
use crate::data::Data;
use crate::error::ClosedChainError;
use crate::spatial::Vec6;
use nalgebra::DVector;

/// A decoupled controller, zero torque or a torque replay: each call goes to the controller held.
// One per simulation, so the size difference of the variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum ChainController {
    /// Unseren's decoupled controller.
    Decoupled(DecoupledController),
    /// No torque.
    Zero(ZeroTorque),
    /// A torque schedule replayed.
    Replay(TorqueReplay),
}

impl ChainController {
    /// The number of joints it commands (N12).
    pub fn dof(&self) -> usize {
        match self {
            ChainController::Decoupled(c) => c.model().dof(),
            ChainController::Zero(z) => z.0.len(),
            ChainController::Replay(r) => r.dof(),
        }
    }
}

impl Clone for ChainController {
    /// The same controller ([`DecoupledController`]'s clone: fresh workspaces).
    fn clone(&self) -> Self {
        match self {
            ChainController::Decoupled(c) => ChainController::Decoupled(c.clone()),
            ChainController::Zero(z) => ChainController::Zero(ZeroTorque(z.0.clone())),
            ChainController::Replay(r) => ChainController::Replay(r.clone()),
        }
    }
}

impl From<DecoupledController> for ChainController {
    fn from(c: DecoupledController) -> Self {
        ChainController::Decoupled(c)
    }
}

impl From<ZeroTorque> for ChainController {
    fn from(z: ZeroTorque) -> Self {
        ChainController::Zero(z)
    }
}

impl From<TorqueReplay> for ChainController {
    fn from(r: TorqueReplay) -> Self {
        ChainController::Replay(r)
    }
}

impl Controller for ChainController {
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        match self {
            ChainController::Decoupled(c) => Controller::torque(c, t, q, qd, sensors),
            ChainController::Zero(c) => c.torque(t, q, qd, sensors),
            ChainController::Replay(c) => c.torque(t, q, qd, sensors),
        }
    }
    fn c1(&self, t: f64) -> Option<f64> {
        match self {
            ChainController::Decoupled(c) => Controller::c1(c, t),
            ChainController::Zero(c) => c.c1(t),
            ChainController::Replay(c) => c.c1(t),
        }
    }
    fn report(&self) -> (Vec6, Vec6) {
        match self {
            ChainController::Decoupled(c) => c.report(),
            ChainController::Zero(c) => c.report(),
            ChainController::Replay(c) => c.report(),
        }
    }
    fn internal_reference(&self) -> Option<&[f64]> {
        match self {
            ChainController::Decoupled(c) => c.internal_reference(),
            ChainController::Zero(c) => c.internal_reference(),
            ChainController::Replay(c) => c.internal_reference(),
        }
    }
    fn force_policy(&self) -> u8 {
        match self {
            ChainController::Decoupled(c) => Controller::force_policy(c),
            ChainController::Zero(c) => c.force_policy(),
            ChainController::Replay(c) => c.force_policy(),
        }
    }
    fn verify_force_policy(&mut self, realised: &[f64]) {
        match self {
            ChainController::Decoupled(c) => Controller::verify_force_policy(c, realised),
            ChainController::Zero(c) => c.verify_force_policy(realised),
            ChainController::Replay(c) => c.verify_force_policy(realised),
        }
    }
    fn torque_given_arm_terms(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6]>, plant: &DualArmModel, arms: &[Data]) -> Result<&DVector<f64>, ClosedChainError> {
        match self {
            ChainController::Decoupled(c) => c.torque_given_arm_terms(t, q, qd, sensors, plant, arms),
            ChainController::Zero(c) => c.torque_given_arm_terms(t, q, qd, sensors, plant, arms),
            ChainController::Replay(c) => c.torque_given_arm_terms(t, q, qd, sensors, plant, arms),
        }
    }
    fn decoupled(&self) -> Option<&DecoupledController> {
        match self {
            ChainController::Decoupled(c) => Some(c),
            _ => None,
        }
    }
}

/// The most joints a schedule may drive: two arms of [`crate::model::MAX_DOF`].
const MAX_REPLAY_DOF: usize = 2 * crate::model::MAX_DOF;

/// A torque schedule replayed: one torque vector per evaluated state, held over the step that
/// follows it (zero-order hold), optionally with a time-varying linear feedback on the state,
/// `τ = τ̄_k + K_k (x − x̄_k)` with `x = (q, q̇)` (2·dof entries, q first), as iLQR's policy.
///
/// Row `k` is the torque of the state at `t = k·dt`, the row `round(t / dt)` of the time the
/// simulation asks at (`dt` should be the simulation's). A run of K steps evaluates K + 1
/// states (the last one for the record's final row), so it needs K + 1 rows; a state after
/// the last row is refused with [`ClosedChainError::ScheduleEnded`] (the run stops with it).
/// The simulation clips the torque to the effort limits as any controller's. It keeps the
/// plant's load distribution and reports no pose error (zeros) and, as its internal-wrench
/// reference ε_d, the row's of [`Self::with_internal_wrench`] (zeros without one).
///
/// Replaying the torques another controller commanded, state by state, reproduces its run bit
/// for bit (the recorded channels of the controller's own report aside).
#[derive(Clone, Debug)]
pub struct TorqueReplay {
    dt: f64,
    dof: usize,
    rows: usize,
    /// rows × dof, row-major.
    tau: Vec<f64>,
    /// The gains (rows × dof × 2·dof, each row's matrix row-major) and the states
    /// (rows × 2·dof) of the feedback.
    feedback: Option<(Vec<f64>, Vec<f64>)>,
    /// The internal wrench expected at each row (rows × 6), reported as ε_d.
    eps_ref: Option<Vec<f64>>,
    /// The row of the last torque asked for (what [`Controller::report`] reports).
    last_row: usize,
    out: DVector<f64>,
}

/// `values`, `per_row` entries a row, with `rows` rows if given (else a positive whole number
/// of them), every entry finite: the number of rows.
fn check_rows(what: &'static str, values: &[f64], per_row: usize, rows: Option<usize>) -> Result<usize, ReplayError> {
    let bad = || ReplayError::Length { what, got: values.len(), per_row, rows };
    let count = values.len() / per_row;
    if values.is_empty() || values.len() % per_row != 0 || rows.is_some_and(|r| r != count) {
        return Err(bad());
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(ReplayError::NotFinite { what, row: i / per_row, index: i % per_row, value: values[i] });
    }
    Ok(count)
}

impl TorqueReplay {
    /// Replay `tau` (rows × `dof`, row-major: row k the torque of the state at t = k·dt),
    /// open loop. Refused: `dof` 0 or more than two arms of [`crate::model::MAX_DOF`], a `dt`
    /// not finite and positive, a `tau` that is empty or not a whole number of rows, a
    /// non-finite entry (named by row and index).
    pub fn new(dt: f64, dof: usize, tau: Vec<f64>) -> Result<Self, ReplayError> {
        if dof == 0 || dof > MAX_REPLAY_DOF {
            return Err(ReplayError::Dof { dof, max: MAX_REPLAY_DOF });
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ReplayError::Dt { dt });
        }
        let rows = check_rows("tau", &tau, dof, None)?;
        Ok(TorqueReplay { dt, dof, rows, tau, feedback: None, eps_ref: None, last_row: 0, out: DVector::zeros(dof) })
    }

    /// Add the feedback `K_k (x − x̄_k)`: `gains` (rows × dof × 2·dof: row k's matrix
    /// `K_k`, row-major) and `states` (rows × 2·dof: `x̄_k = (q̄_k, q̄̇_k)`), as many rows as
    /// the torques, every entry finite.
    pub fn with_feedback(mut self, gains: Vec<f64>, states: Vec<f64>) -> Result<Self, ReplayError> {
        let n = self.dof;
        check_rows("gains", &gains, 2 * n * n, Some(self.rows))?;
        check_rows("states", &states, 2 * n, Some(self.rows))?;
        self.feedback = Some((gains, states));
        Ok(self)
    }

    /// Report `eps_ref` (rows × 6: row k the internal wrench ε, world, at the centre of mass,
    /// that the schedule expects at the state of row k, e.g. a plan's) as the internal-wrench
    /// reference ε_d of each state, so that the record's `eps − eps_ref` is how far the run's
    /// internal wrench is from the plan's. As many rows as the torques, every entry finite.
    pub fn with_internal_wrench(mut self, eps_ref: Vec<f64>) -> Result<Self, ReplayError> {
        check_rows("eps_ref", &eps_ref, 6, Some(self.rows))?;
        self.eps_ref = Some(eps_ref);
        Ok(self)
    }

    /// The expected internal wrenches (rows × 6), if given.
    pub fn internal_wrench(&self) -> Option<&[f64]> {
        self.eps_ref.as_deref()
    }

    /// The row of the last torque it returned (0 before any).
    pub fn last_row(&self) -> usize {
        self.last_row
    }

    /// Set the row [`Controller::report`] reports (a restored run's; refused beyond the
    /// schedule).
    pub fn set_last_row(&mut self, row: usize) -> Result<(), ReplayError> {
        if row >= self.rows {
            return Err(ReplayError::Row { row, rows: self.rows });
        }
        self.last_row = row;
        Ok(())
    }

    /// The step of the schedule (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// The number of joints it commands.
    pub fn dof(&self) -> usize {
        self.dof
    }
    /// The number of rows (evaluated states it covers: t = 0 to (rows − 1)·dt).
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// The torques (rows × dof, row-major).
    pub fn tau(&self) -> &[f64] {
        &self.tau
    }
    /// The feedback's gains (rows × dof × 2·dof) and states (rows × 2·dof), if it has one.
    pub fn feedback(&self) -> Option<(&[f64], &[f64])> {
        self.feedback.as_ref().map(|(g, x)| (g.as_slice(), x.as_slice()))
    }
}

impl Controller for TorqueReplay {
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], _: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        let r = (t / self.dt).round();
        if !(r >= 0.0 && r < self.rows as f64) {
            // A NaN or negative time saturates to row 0, a time beyond the schedule to u64::MAX at most.
            return Err(ClosedChainError::ScheduleEnded { time: t, row: r as u64, rows: self.rows, dt: self.dt });
        }
        let (k, n) = (r as usize, self.dof);
        self.last_row = k;
        self.out.as_mut_slice().copy_from_slice(&self.tau[k * n..(k + 1) * n]);
        if let Some((gains, states)) = &self.feedback {
            let xbar = &states[k * 2 * n..(k + 1) * 2 * n];
            let (qbar, qdbar) = xbar.split_at(n);
            for (i, out) in self.out.iter_mut().enumerate() {
                let g = &gains[(k * n + i) * 2 * n..(k * n + i + 1) * 2 * n];
                let (gq, gv) = g.split_at(n);
                let mut s = 0.0;
                for ((g, x), xb) in gq.iter().zip(q).zip(qbar) {
                    s += g * (x - xb);
                }
                for ((g, x), xb) in gv.iter().zip(qd).zip(qdbar) {
                    s += g * (x - xb);
                }
                *out += s;
            }
        }
        Ok(&self.out)
    }
    fn report(&self) -> (Vec6, Vec6) {
        let k = self.last_row;
        let eps = self.eps_ref.as_ref().map_or_else(Vec6::zeros, |e| Vec6::from_column_slice(&e[k * 6..(k + 1) * 6]));
        (eps, Vec6::zeros())
    }
}
