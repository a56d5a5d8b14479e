//! Saving and restoring a [`ContactSimulation`]: what it carries from one step to the next
//! besides its robot, environment, contact, controller and options ([`ContactSimState`]), so
//! that a simulation rebuilt from its parts (the Python bindings' pickling) continues bit for
//! bit as the one it was taken from. The controller's run state (integral, last measurements)
//! is part of the [`HybridController`] given to [`ContactSimulation::restore`].

use super::{ContactRecord, ContactSimOptions, ContactSimulation, Layout, Plant, Work};
use crate::contact::constraint::Contact;
use crate::contact::environment::Environment;
use crate::control::hybrid::{HybridController, Trajectory};
use crate::control::wrist::WristRobot;
use super::ContactSimError;
use crate::model::Model;
use crate::sim::limits::JointBounds;
use crate::spatial::SE3;
use nalgebra::DVector;

/// A contact simulation's state besides its parts ([`ContactSimulation::save_state`]).
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ContactSimState {
    /// Simulated time (s).
    pub t: f64,
    /// Steps taken.
    pub steps: usize,
    /// The state vector ([`ContactSimulation::state`]).
    pub x: Vec<f64>,
    /// The record so far.
    pub record: ContactRecord,
    /// The initial state has been recorded (rows may have been cleared since).
    pub record_started: bool,
    /// The contact's position reference (a custom contact made without one gets the initial
    /// relative pose from [`ContactSimulation::new`]).
    pub contact_reference: Option<SE3>,
}

/// Why [`ContactSimulation::restore`] refused a state.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ContactRestoreError {
    /// An option or the contact cannot be used (as [`ContactSimulation::new`] refuses it).
    #[error("{0}")]
    Contact(ContactSimError),
    /// A vector or size of the state does not fit the parts.
    #[error("contact simulation state: {what} has {got} entries, expected {expected}")]
    Length {
        /// The vector or size.
        what: &'static str,
        /// Its length for the parts.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// The state's time or state vector is not finite.
    #[error("contact simulation state: {what} is not finite")]
    NotFinite {
        /// The quantity.
        what: &'static str,
    },
}

impl<T: Trajectory> ContactSimulation<T> {
    /// The simulation's state: with its parts (robot, wrist, environment, contact, controller
    /// with its run state, options), [`Self::restore`] makes a simulation that continues as
    /// this one, bit for bit.
    pub fn save_state(&self) -> ContactSimState {
        ContactSimState {
            t: self.t,
            steps: self.step,
            x: self.x.as_slice().to_vec(),
            record: self.record.clone(),
            record_started: self.record_started,
            contact_reference: self.plant.contact.reference().copied(),
        }
    }

    /// A simulation of these parts at `state` (from [`Self::save_state`] of a simulation with
    /// these parts). The options are checked as by [`Self::new`], the state's sizes against the
    /// parts; the state is taken as it is (not projected, no limit check). `wrist` is `None`
    /// for a rigid arm.
    #[allow(clippy::too_many_arguments)]
    pub fn restore(
        robot: Model,
        wrist: Option<WristRobot>,
        env: Environment,
        mut contact: Contact,
        controller: HybridController<T>,
        options: ContactSimOptions,
        state: ContactSimState,
    ) -> Result<Self, ContactRestoreError> {
        let n = robot.dof();
        let (nqe, nve) = env.state_len();
        options.check().map_err(|e| ContactRestoreError::Contact(e.into()))?;
        let len = |what, expected: usize, got: usize| if got == expected { Ok(()) } else { Err(ContactRestoreError::Length { what, expected, got }) };
        if let Some(p) = &options.posture {
            len("posture q_rest", n, p.q_rest.len())?;
        }
        if let Some(r) = state.contact_reference {
            contact = contact.with_reference(r).map_err(|e| ContactRestoreError::Contact(e.into()))?;
        }
        let layout = Layout { n, ne: if wrist.is_some() { 13 } else { 0 }, nqe, nve };
        let size = layout.len();
        len("x", size, state.x.len())?;
        let r = &state.record;
        len("record n", n, r.n)?;
        len("record nqe", nqe, r.nqe)?;
        len("record nve", nve, r.nve)?;
        len("record d", contact.d(), r.d)?;
        let k = r.t.len();
        let ee = if wrist.is_some() { k } else { 0 };
        len("record q", k * n, r.q.len())?;
        len("record qd", k * n, r.qd.len())?;
        len("record env_q", k * nqe, r.env_q.len())?;
        len("record env_v", k * nve, r.env_v.len())?;
        len("record ee_q", ee * 7, r.ee_q.len())?;
        len("record ee_v", ee * 6, r.ee_v.len())?;
        for (what, got) in [("record fc", r.fc.len()), ("record f2c", r.f2c.len()), ("record f_r", r.f_r.len()), ("record applied", r.applied.len())] {
            len(what, k, got)?;
        }
        for (what, got) in [("record motion_error", r.motion_error.len()), ("record force_error", r.force_error.len()), ("record drift", r.drift.len())] {
            len(what, k, got)?;
        }
        len("record separated", k, r.separated.len())?;
        len("record tipped", k, r.tipped.len())?;
        len("record limits", k * n, r.limits.len())?;
        if !state.t.is_finite() {
            return Err(ContactRestoreError::NotFinite { what: "t" });
        }
        if state.x.iter().any(|v| !v.is_finite()) {
            return Err(ContactRestoreError::NotFinite { what: "x" });
        }
        let work = Work::new(&robot, &env);
        let bounds = JointBounds::new(&[&robot]);
        Ok(Self {
            plant: Plant { robot, wrist, env, contact, controller, options, layout },
            work,
            t: state.t,
            step: state.steps,
            x: DVector::from_vec(state.x),
            k: std::array::from_fn(|_| DVector::zeros(size)),
            xs: DVector::zeros(size),
            record: state.record,
            record_started: state.record_started,
            bounds,
        })
    }
}
