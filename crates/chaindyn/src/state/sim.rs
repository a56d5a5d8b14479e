//! The states of the closed-chain simulator: its options, its [`Record`] and a whole
//! [`Simulation`] (plant, controller, options, run state and record), which continues bit for
//! bit once restored.

use super::model::{chain_plant_from_state, chain_plant_state, ChainPlantState};
use super::{length, Saved, StateError, StateKind};
use crate::control::DecoupledController;
use crate::sim::closed_chain::SimState;
use crate::sim::{ChainController, Controller, Record, SimOptions, Simulation, TorqueReplay, ZeroTorque};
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

    /// At least two and at most [`MAX_RECORD_ARMS`] arms, 6(k − 1) internal-wrench entries,
    /// at most k arms' joints, and every channel holds the record's rows.
    fn from_state(mut r: Record) -> Result<Self, StateError> {
        let kind = Self::KIND;
        if r.arms > MAX_RECORD_ARMS {
            return Err(StateError::TooLarge { kind, what: "record arms".into(), limit: MAX_RECORD_ARMS, got: r.arms });
        }
        if r.arms < 2 {
            return Err(StateError::Length { kind, what: "record arms (at least two)".into(), expected: 2, got: r.arms });
        }
        length(kind, "record internal-wrench entries", 6 * (r.arms - 1), r.internal)?;
        let limit = r.arms * crate::model::MAX_DOF;
        if r.dof > limit {
            return Err(StateError::TooLarge { kind, what: "record dof".into(), limit, got: r.dof });
        }
        check_record(Self::KIND, &mut r)?;
        Ok(r)
    }
}

/// The most arms a saved closed-chain record may hold.
pub const MAX_RECORD_ARMS: usize = 64;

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

impl SavedController for TorqueReplay {
    fn dof(&self) -> usize {
        TorqueReplay::dof(self)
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
    /// The plant (with the load distribution in force; any arm count).
    pub plant: ChainPlantState,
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
            plant: chain_plant_state(self.plant()),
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
        let plant = chain_plant_from_state(kind, s.plant)?;
        let controller = C::from_state(s.controller)?;
        length(kind, "controller joints", plant.dof(), controller.dof())?;
        Simulation::restore(plant, controller, s.options, s.run).map_err(|source| StateError::Restore { kind, source })
    }
}

impl Saved for crate::sim::ContactSimOptions {
    const KIND: StateKind = StateKind::ContactSimOptions;
    type State = crate::sim::ContactSimOptions;

    fn to_state(&self) -> Self::State {
        self.clone()
    }

    /// [`crate::sim::ContactSimOptions::check`] (the posture's length is checked against a
    /// robot by the simulation).
    fn from_state(s: Self::State) -> Result<Self, StateError> {
        s.check().map_err(|source| StateError::ContactOptions { kind: Self::KIND, source })?;
        if let Some(p) = &s.posture {
            super::finite(Self::KIND, "posture q_rest", &p.q_rest)?;
        }
        Ok(s)
    }
}

impl Saved for crate::sim::ContactRecord {
    const KIND: StateKind = StateKind::ContactRecord;
    type State = crate::sim::ContactRecord;

    fn to_state(&self) -> Self::State {
        self.clone()
    }

    /// At most [`crate::model::MAX_DOF`] joints and six force coordinates, and every channel
    /// holds the record's rows (the end-effector channels all of them or none, for an arm
    /// without a compliant wrist).
    fn from_state(mut r: Self::State) -> Result<Self, StateError> {
        let kind = Self::KIND;
        for (what, got, limit) in [("record n", r.n, crate::model::MAX_DOF), ("record nqe", r.nqe, crate::model::MAX_DOF + 7), ("record nve", r.nve, crate::model::MAX_DOF + 6), ("record d", r.d, 6)] {
            if got > limit {
                return Err(StateError::TooLarge { kind, what: what.into(), limit, got });
            }
        }
        // Every channel but the time, whose rows the record counts, in the order of the fields.
        r.check_rows().map_err(|(channel, expected, got)| {
            let what = format!("record {}", crate::sim::ContactRecord::CHANNELS[channel].name);
            StateError::Length { kind, what, expected, got }
        })?;
        Ok(r)
    }
}

/// A record with the values of its summary ([`crate::sim::RunSummary::values`],
/// [`crate::sim::ContactRunSummary::values`]), saved together: a summary is computed from the
/// record and its model (the joints' names and limits), which the record alone does not hold,
/// so a record kept with its summary (the bindings' record objects) is saved with it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordWithSummary<R> {
    /// The record.
    pub record: R,
    /// Its summary's values, in the order of the summary's `FIELDS`.
    pub summary: Vec<crate::sim::schema::OwnedFieldValue>,
}

/// The summary's values, one per field of `fields` and of its type.
fn check_summary(kind: StateKind, fields: &[crate::sim::schema::FieldInfo], values: &[crate::sim::schema::OwnedFieldValue]) -> Result<(), StateError> {
    length(kind, "summary", fields.len(), values.len())?;
    for (f, v) in fields.iter().zip(values) {
        if v.as_value().field_type() != f.dtype {
            return Err(StateError::Payload { kind, reason: format!("summary field '{}' holds a {:?}, expected a {:?}", f.name, v.as_value().field_type(), f.dtype) });
        }
    }
    Ok(())
}

impl Saved for RecordWithSummary<Record> {
    const KIND: StateKind = StateKind::RecordWithSummary;
    type State = RecordWithSummary<Record>;

    fn to_state(&self) -> Self::State {
        self.clone()
    }

    /// The record's checks ([`Record`]'s state), and one value of its type per summary field.
    fn from_state(s: Self::State) -> Result<Self, StateError> {
        check_summary(Self::KIND, crate::sim::RunSummary::fields_for(s.record.arms), &s.summary)?;
        Ok(RecordWithSummary { record: Record::from_state(s.record)?, summary: s.summary })
    }
}

impl Saved for RecordWithSummary<crate::sim::ContactRecord> {
    const KIND: StateKind = StateKind::ContactRecordWithSummary;
    type State = RecordWithSummary<crate::sim::ContactRecord>;

    fn to_state(&self) -> Self::State {
        self.clone()
    }

    /// The record's checks ([`crate::sim::ContactRecord`]'s state), and one value of its type
    /// per summary field.
    fn from_state(s: Self::State) -> Result<Self, StateError> {
        check_summary(Self::KIND, crate::sim::ContactRunSummary::FIELDS, &s.summary)?;
        Ok(RecordWithSummary { record: crate::sim::ContactRecord::from_state(s.record)?, summary: s.summary })
    }
}
