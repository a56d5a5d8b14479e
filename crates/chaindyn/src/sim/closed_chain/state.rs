//! Saving and restoring a [`Simulation`]: everything it carries from one step to the next
//! besides its plant, controller and options ([`SimState`]), so that a simulation rebuilt from
//! its parts (the Python bindings' pickling) continues bit for bit as the one it was taken from.

use super::{Controller, SimError, SimOptions, Simulation};
use crate::closed_chain::{DualArmData, DualArmModel};
use crate::sim::record::Record;
use crate::spatial::Vec6;

/// The evaluation of the current state that the next step uses (the controller is called once
/// per state): present after [`Simulation::run`] or [`Simulation::record_state`].
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Evaluation {
    /// The torque the next step holds: the command clipped to the effort limits (N12).
    pub tau: Vec<f64>,
    /// The controller's command before clipping (N12).
    pub tau_commanded: Vec<f64>,
    /// The limit flags of the state (N12).
    pub flags: Vec<u8>,
    /// The number of joints clipped.
    pub saturated: u32,
    /// The plant's joint accelerations at the state under `tau` (minus damping), the first RK4
    /// stage (N12).
    pub qdd: Vec<f64>,
    /// The sensor reading the evaluation was given (one wrench per arm).
    pub sensors_evaluated: Option<Vec<Vec6>>,
}

/// A simulation's state besides its plant, controller and options ([`Simulation::state`]).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SimState {
    /// Simulated time (s).
    pub t: f64,
    /// Steps taken.
    pub steps: usize,
    /// Joint positions (N12).
    pub q: Vec<f64>,
    /// Joint velocities (N12).
    pub qd: Vec<f64>,
    /// The sensor reading the next evaluation is given (the wrenches of the last one, one per
    /// arm).
    pub sensors: Option<Vec<Vec6>>,
    /// The closure error the last projection removed (6(k − 1): one 6-block per arm after
    /// the first).
    pub closure: Vec<f64>,
    /// The step count of the last recorded row.
    pub last_recorded: Option<usize>,
    /// The evaluation of the current state, if it is evaluated.
    pub evaluation: Option<Evaluation>,
    /// The record so far.
    pub record: Record,
}

/// Why [`Simulation::restore`] refused a state.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RestoreError {
    /// An option cannot be used (as [`Simulation::new`] refuses it).
    #[error("{0}")]
    Options(SimError),
    /// A vector of the state has the wrong length for the plant.
    #[error("simulation state: {what} has {got} entries, expected {expected}")]
    Length {
        /// The vector.
        what: &'static str,
        /// Its length for the plant.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A channel of the record does not hold the record's rows.
    #[error("simulation state: record channel {channel} (in the order of the fields, from 0) has {got} entries, expected {expected}")]
    Record {
        /// The channel's index in the order of the record's fields (0: `t`).
        channel: usize,
        /// Its length for the record's rows.
        expected: usize,
        /// Its length.
        got: usize,
    },
    /// The state's time or positions are not finite.
    #[error("simulation state: {what} is not finite")]
    NotFinite {
        /// The quantity.
        what: &'static str,
    },
}

impl<C: Controller> Simulation<C> {
    /// The simulation's state: with the plant, the controller and the options,
    /// [`Self::restore`] makes a simulation that continues as this one, bit for bit.
    pub fn state(&self) -> SimState {
        SimState {
            t: self.t,
            steps: self.steps,
            q: self.q.clone(),
            qd: self.qd.clone(),
            sensors: self.sensed.then(|| self.sensors.clone()),
            closure: self.closure_all.clone(),
            last_recorded: self.last_recorded,
            evaluation: self.evaluated.then(|| Evaluation {
                tau: self.tau.clone(),
                tau_commanded: self.tau_commanded.clone(),
                flags: self.flags.clone(),
                saturated: self.saturated,
                qdd: self.k_v[0].clone(),
                sensors_evaluated: self.sensed_evaluated.then(|| self.sensors_evaluated.clone()),
            }),
            record: self.record.clone(),
        }
    }

    /// A simulation of `plant` under `controller` with `options` at `state` (from
    /// [`Self::state`] of a simulation with this plant, controller state and options). The
    /// options are checked as by [`Self::new`] (the frictional plant takes two arms), the
    /// state's lengths against the plant (its joints, its k arms' sensed wrenches and record,
    /// its 6(k − 1) closure error); the state is taken as it is (not projected, no limit check).
    pub fn restore(plant: DualArmModel, controller: C, options: SimOptions, state: SimState) -> Result<Self, RestoreError> {
        let n = plant.dof();
        let (k, e) = (plant.arm_count(), plant.constraint_dim());
        let opt = |e| RestoreError::Options(SimError::Options(e));
        options.check(n).map_err(opt)?;
        let sized = |what, expected: usize, got: usize| if got == expected { Ok(()) } else { Err(RestoreError::Length { what, expected, got }) };
        let len = |what, got: usize| sized(what, n, got);
        len("q", state.q.len())?;
        len("qd", state.qd.len())?;
        len("record.dof", state.record.dof)?;
        sized("record.arms", k, state.record.arms)?;
        sized("record.internal", e, state.record.internal)?;
        sized("closure", e, state.closure.len())?;
        if let Some(f) = &state.sensors {
            sized("sensors", k, f.len())?;
        }
        if let Some(ev) = &state.evaluation {
            len("tau", ev.tau.len())?;
            len("tau_commanded", ev.tau_commanded.len())?;
            len("flags", ev.flags.len())?;
            len("qdd", ev.qdd.len())?;
            if let Some(f) = &ev.sensors_evaluated {
                sized("sensors_evaluated", k, f.len())?;
            }
        }
        let mut record = state.record;
        if let Err((channel, expected, got)) = record.check_rows() {
            return Err(RestoreError::Record { channel, expected, got });
        }
        if !state.t.is_finite() {
            return Err(RestoreError::NotFinite { what: "t" });
        }
        if state.q.iter().chain(&state.qd).any(|x| !x.is_finite()) {
            return Err(RestoreError::NotFinite { what: "q, qd" });
        }
        let data = DualArmData::new(&plant);
        // The arms' kinematics are recomputed at q by the next evaluation.
        let mut sim = Simulation::assemble(plant, data, controller, options, state.q, state.qd, false);
        sim.t = state.t;
        // The frictional plant's object is not part of the state: it starts again held at
        // arm 1's grasp.
        sim.frictional = sim.frictional_plant().map_err(RestoreError::Options)?;
        sim.steps = state.steps;
        sim.record = record;
        if let Some(f) = &state.sensors {
            sim.sensors.copy_from_slice(f);
            sim.sensed = true;
        }
        sim.closure_all.copy_from_slice(&state.closure);
        sim.last_recorded = state.last_recorded;
        if let Some(e) = state.evaluation {
            for i in 0..n {
                sim.tau_applied[i] = e.tau[i] - sim.damping[i] * sim.qd[i];
            }
            sim.k_q[0].copy_from_slice(&sim.qd);
            sim.k_v[0] = e.qdd;
            sim.tau = e.tau;
            sim.tau_commanded = e.tau_commanded;
            sim.flags = e.flags;
            sim.saturated = e.saturated;
            if let Some(f) = e.sensors_evaluated {
                sim.sensors_evaluated.copy_from_slice(&f);
                sim.sensed_evaluated = true;
            }
            sim.evaluated = true;
            // The grasp loads of the evaluated state (what a stop on a slip reads): its wrenches
            // are the sensor reading the evaluation left, at the object pose of q.
            if let Some(f) = &state.sensors {
                crate::closed_chain::kinematic_terms(&sim.plant, &mut sim.data, &sim.q, &sim.qd);
                let (object, pose) = (sim.plant.object(), &sim.data.object_pose);
                for (i, (load, fi)) in sim.loads.iter_mut().zip(f).enumerate() {
                    *load = crate::closed_chain::grasp_contact::grasp_load(object.contact(i), &(pose.rotation * object.grasp(i).rotation), fi);
                }
                sim.kinematics_at_q = false;
            }
        }
        Ok(sim)
    }
}
