//! [`ChainController`]: the controllers of this crate that a closed-chain simulation can hold,
//! as one type (a front end's simulation of either; the states of `crate::state` save it).

use super::{Controller, ZeroTorque};
use crate::closed_chain::DualArmModel;
use crate::control::DecoupledController;
use crate::data::Data;
use crate::error::ClosedChainError;
use crate::spatial::Vec6;
use nalgebra::DVector;

/// A decoupled controller or zero torque: each call goes to the controller held.
// One per simulation, so the size difference of the variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum ChainController {
    /// Unseren's decoupled controller.
    Decoupled(DecoupledController),
    /// No torque.
    Zero(ZeroTorque),
}

impl ChainController {
    /// The number of joints it commands (N12).
    pub fn dof(&self) -> usize {
        match self {
            ChainController::Decoupled(c) => c.model().dof(),
            ChainController::Zero(z) => z.0.len(),
        }
    }
}

impl Clone for ChainController {
    /// The same controller ([`DecoupledController`]'s clone: fresh workspaces).
    fn clone(&self) -> Self {
        match self {
            ChainController::Decoupled(c) => ChainController::Decoupled(c.clone()),
            ChainController::Zero(z) => ChainController::Zero(ZeroTorque(z.0.clone())),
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

impl Controller for ChainController {
    fn torque(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6; 2]>) -> Result<&DVector<f64>, ClosedChainError> {
        match self {
            ChainController::Decoupled(c) => Controller::torque(c, t, q, qd, sensors),
            ChainController::Zero(c) => c.torque(t, q, qd, sensors),
        }
    }
    fn c1(&self, t: f64) -> Option<f64> {
        match self {
            ChainController::Decoupled(c) => Controller::c1(c, t),
            ChainController::Zero(c) => c.c1(t),
        }
    }
    fn report(&self) -> (Vec6, Vec6) {
        match self {
            ChainController::Decoupled(c) => c.report(),
            ChainController::Zero(c) => c.report(),
        }
    }
    fn force_policy(&self) -> u8 {
        match self {
            ChainController::Decoupled(c) => Controller::force_policy(c),
            ChainController::Zero(c) => c.force_policy(),
        }
    }
    fn verify_force_policy(&mut self, realised: &[f64; 2]) {
        match self {
            ChainController::Decoupled(c) => Controller::verify_force_policy(c, realised),
            ChainController::Zero(c) => c.verify_force_policy(realised),
        }
    }
    fn torque_given_arm_terms(&mut self, t: f64, q: &[f64], qd: &[f64], sensors: Option<&[Vec6]>, plant: &DualArmModel, arms: &[Data]) -> Result<&DVector<f64>, ClosedChainError> {
        match self {
            ChainController::Decoupled(c) => c.torque_given_arm_terms(t, q, qd, sensors, plant, arms),
            ChainController::Zero(c) => c.torque_given_arm_terms(t, q, qd, sensors, plant, arms),
        }
    }
}
