//! Saving and restoring a [`DecoupledController`]: its run state (the internal-force integral)
//! and a constructor with the pseudovelocity selection given, so that a controller rebuilt from
//! its parts (the Python bindings' pickling) continues bit for bit as the one it was taken from.

use super::{DecoupledController, MotionReduction};
use crate::closed_chain::{reduce, BChoice, DualArmModel};
use crate::closed_chain::ClosedChainError;
use crate::control::qp::QpSizeError;
use crate::spatial::Vec6;

impl DecoupledController {
    /// The run state [`Self::reset`] forgets, besides [`Self::last`]: the integral
    /// `∫ (ε_d − ε_m) dt` so far (world; with k > 2 arms arm 2's block, every block is
    /// [`Self::integral`]) and the time of the last call that was given measured wrenches
    /// (`None` before the first).
    pub fn integral_state(&self) -> (Vec6, Option<f64>) {
        (Vec6::from_column_slice(&self.integral.as_slice()[..6]), self.last_time)
    }

    /// Set the run state read by [`Self::integral_state`] (arm 2's block of the integral with
    /// k > 2 arms; every block: [`Self::set_integral`]).
    pub fn set_integral_state(&mut self, integral: Vec6, last_time: Option<f64>) {
        self.integral.as_mut_slice()[..6].copy_from_slice(integral.as_slice());
        self.last_time = last_time;
    }

    /// Set the whole integral (6(k − 1), as [`Self::integral`] reads it) and the time of the
    /// last measured call.
    #[track_caller]
    pub fn set_integral(&mut self, integral: &[f64], last_time: Option<f64>) {
        crate::algorithms::check_len("integral", self.integral.len(), integral.len());
        self.integral.copy_from_slice(integral);
        self.last_time = last_time;
    }

    /// Set what the last call reports besides [`Self::last`]: its internal-wrench reference
    /// `ε_d` (6(k − 1), as [`Self::eps_desired`] reads it) and its `ε_m`, if it was given
    /// measured wrenches ([`Self::eps_measured`]).
    #[track_caller]
    pub fn set_last_internal(&mut self, eps_desired: &[f64], eps_measured: Option<&[f64]>) {
        crate::algorithms::check_len("eps_desired", self.eps_d.len(), eps_desired.len());
        self.eps_d.copy_from_slice(eps_desired);
        match eps_measured {
            Some(m) => {
                crate::algorithms::check_len("eps_measured", self.eps_m.len(), m.len());
                self.eps_m.copy_from_slice(m);
                self.measured = true;
            }
            None => self.measured = false,
        }
    }

    /// The force policy's run state: the `ε_d` it commanded at the last call (the integral's
    /// `ε_d` at the next; `None` before the first call with a non-default policy) and its
    /// program's warm start (the rows active at the last solve's end, in order).
    pub fn policy_state(&self) -> (Option<Vec6>, &[usize]) {
        (self.last_eps_e, self.policy_ws.qp.active())
    }

    /// Set the run state read by [`Self::policy_state`] (after [`Self::set_force_policy`], which
    /// forgets the warm start). A warm start that no program of this policy could have ended
    /// with is [`QpSizeError::WarmStart`], and nothing is changed.
    pub fn set_policy_state(&mut self, eps: Option<Vec6>, warm_start: &[usize]) -> Result<(), QpSizeError> {
        self.policy_ws.qp.set_warm_start(warm_start)?;
        self.last_eps_e = eps;
        Ok(())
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
