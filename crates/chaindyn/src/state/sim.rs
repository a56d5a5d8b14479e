//! The states of the closed-chain simulator: its options, its [`Record`] and a whole
//! [`Simulation`] (plant, controller, options, run state and record), which continues bit for
//! bit once restored.

use super::model::{dual_arm_from_state, dual_arm_state, DualArmModelState};
use super::{length, Saved, StateError, StateKind};
use crate::control::DecoupledController;
use crate::sim::closed_chain::SimState;
use crate::sim::{ChainController, Controller, Record, SimOptions, Simulation, ZeroTorque};
use serde::{Deserialize, Serialize};

impl Saved for SimOptions {
    const KIND: StateKind = StateKind::SimOptions;
    type State = SimOptions;

    fn to_state(&self) -> SimOptions {
        self.clone()
    }

    /// [`SimOptions::check`] (the damping's length is checked against a plant by
    /// [`Simulation`]'s state).
    fn from_state(s: SimOptions) -> Result<Self, StateError> {
        s.check(s.damping.as_ref().map_or(0, Vec::len)).map_err(|source| StateError::Options { kind: Self::KIND, source })?;
        Ok(s)
    }
}

pub(crate) fn check_record(kind: StateKind, r: &mut Record) -> Result<(), StateError> {
    r.check_rows().map_err(|(channel, expected, got)| StateError::Length { kind, what: format!("record channel {channel} (in the order of the fields, from 0)"), expected, got })
}

impl Saved for Record {
    const KIND: StateKind = StateKind::Record;
    type State = Record;

    fn to_state(&self) -> Record {
        self.clone()
    }

    /// At most two arms' joints, and every channel holds the record's rows.
    fn from_state(mut r: Record) -> Result<Self, StateError> {
        let limit = 2 * crate::model::MAX_DOF;
        if r.dof > limit {
            return Err(StateError::TooLarge { kind: Self::KIND, what: "record dof".into(), limit, got: r.dof });
        }
        check_record(Self::KIND, &mut r)?;
        Ok(r)
    }
}

/// A controller a saved [`Simulation`] can hold: saved, with its joint count.
pub trait SavedController: Saved + Controller {
    /// The number of joints it commands.
    fn dof(&self) -> usize;
}

impl SavedController for DecoupledController {
    fn dof(&self) -> usize {
        self.model().dof()
    }
}

impl SavedController for ZeroTorque {
    fn dof(&self) -> usize {
        self.0.len()
    }
}

impl SavedController for ChainController {
    fn dof(&self) -> usize {
        ChainController::dof(self)
    }
}

/// The state of a [`Simulation`] of a controller whose state is `S`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulationState<S> {
    /// The kind of the controller's state ([`super::StateKind::code`]; first, so that it is
    /// read before the rest).
    pub controller_kind: u16,
    /// The plant (with the load distribution in force).
    pub plant: DualArmModelState,
    /// The controller's state.
    pub controller: S,
    /// The options.
    pub options: SimOptions,
    /// Time, steps, state, the evaluation of the current state and the record.
    pub run: SimState,
}

fn check_controller_kind<C: SavedController>(code: u16) -> Result<(), StateError> {
    if code == C::KIND.code() {
        return Ok(());
    }
    let found = StateKind::from_code(code).map_or_else(|| format!("kind code {code}"), |k| k.name().to_string());
    Err(StateError::Kind { found: format!("simulation of a {found}"), expected: C::KIND })
}

impl<C: SavedController> Saved for Simulation<C> {
    const KIND: StateKind = StateKind::Simulation;
    type State = SimulationState<C::State>;

    fn to_state(&self) -> Self::State {
        SimulationState {
            controller_kind: C::KIND.code(),
            plant: dual_arm_state(self.plant()),
            controller: self.controller.to_state(),
            options: self.options().clone(),
            run: self.state(),
        }
    }

    /// The controller's kind checked first, then [`Self::from_state`].
    fn from_bytes(bytes: &[u8]) -> Result<Self, StateError> {
        let code: u16 = super::decode_first(Self::KIND, bytes)?;
        check_controller_kind::<C>(code)?;
        Self::from_state(super::decode(Self::KIND, bytes)?)
    }

    /// The plant and the controller restored as their own states are, the controller's
    /// joint count checked against the plant's, then [`Simulation::restore`] (the options'
    /// checks, the run state's lengths, finite time and state).
    fn from_state(s: Self::State) -> Result<Self, StateError> {
        let kind = Self::KIND;
        check_controller_kind::<C>(s.controller_kind)?;
        let plant = dual_arm_from_state(kind, s.plant)?;
        let controller = C::from_state(s.controller)?;
        length(kind, "controller joints", plant.dof(), controller.dof())?;
        Simulation::restore(plant, controller, s.options, s.run).map_err(|source| StateError::Restore { kind, source })
    }
}
