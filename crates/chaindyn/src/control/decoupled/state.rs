//! Saving and restoring a [`DecoupledController`]: its run state (the internal-force integral)
//! and a constructor with the pseudovelocity selection given, so that a controller rebuilt from
//! its parts (the Python bindings' pickling) continues bit for bit as the one it was taken from.

use super::{DecoupledController, MotionReduction};
use crate::closed_chain::{reduce, BChoice, DualArmModel};
use crate::error::ClosedChainError;
use crate::spatial::Vec6;

impl DecoupledController {
    /// The run state [`Self::reset`] forgets, besides [`Self::last`]: the integral
    /// `∫ (ε_d − ε_m) dt` so far (world) and the time of the last call that was given measured
    /// wrenches (`None` before the first).
    pub fn integral_state(&self) -> (Vec6, Option<f64>) {
        (self.integral, self.last_time)
    }

    /// Set the run state read by [`Self::integral_state`].
    pub fn set_integral_state(&mut self, integral: Vec6, last_time: Option<f64>) {
        self.integral = integral;
        self.last_time = last_time;
    }

    /// [`Self::new`] with the joints that complete ν given (as [`Self::selection`] returns them)
    /// instead of picked at `q0`: they are checked at `q0` (count, range, repetition, and a
    /// nonsingular `T = [A*; B]`), and the controller is [`Self::new`]'s otherwise (defaults
    /// from `q0`). Its workspaces are fresh, as those of a clone.
    pub fn with_selection(model: DualArmModel, kind: MotionReduction, q0: &[f64], selection: &[usize]) -> Result<Self, ClosedChainError> {
        let mut c = Self::new(model, kind, q0)?;
        let pick = match kind {
            MotionReduction::Object => BChoice::Object(Some(selection.to_vec())),
            MotionReduction::Joints => BChoice::Joints(Some(selection.to_vec())),
        };
        let zero = vec![0.0; c.model.dof()];
        reduce(&c.model, &mut c.data, q0, &zero, &pick, &mut c.red)?;
        c.choice = c.red.choice();
        c.posture = c.red.selection.iter().map(|&j| q0[j]).collect();
        Ok(c.clone())
    }
}
