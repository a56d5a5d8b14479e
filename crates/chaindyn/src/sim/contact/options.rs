//! The contact simulator's options.

#[cfg(doc)]
use super::ContactSimulation;
use crate::control::hybrid::Posture;
use super::ContactSimOptionsError;
use crate::sim::{Integrator, LimitPolicy};

/// What to do when the unilateral condition fails.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum OnSeparation {
    /// Stop the run with an error.
    Stop,
    /// Keep the contact as a bilateral one.
    ContinueBilateral,
}

crate::names::named!(OnSeparation { Stop => "stop", ContinueBilateral => "bilateral" });

/// ContactSimulation options.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ContactSimOptions {
    /// Fixed step (s).
    pub dt: f64,
    /// What a separation does.
    pub on_separation: OnSeparation,
    /// Project onto the contact after each step.
    pub project: bool,
    /// Tolerance on the position error norm and maximum Newton iterations (at least 1) of the
    /// projection.
    pub projection_tol: f64,
    /// Most Newton iterations of the projection, from 1 to [`crate::sim::MAX_PROJECTION_ITERATIONS`].
    pub projection_iterations: usize,
    /// Null-space posture task (redundant arms).
    pub posture: Option<Posture>,
    /// Integrator.
    pub integrator: Integrator,
    /// What a recorded row with a joint beyond a limit does ([`LimitPolicy`]).
    pub limits: LimitPolicy,
}

impl ContactSimOptions {
    /// The defaults, the one place they are written (the CLI's scenario keys and the
    /// bindings' keyword arguments take theirs from here): a step of 1 ms, a separation stops
    /// the run, projection on with tolerance 1e-12 and at most 10 iterations, no posture task,
    /// RK4, limits reported.
    pub const DEFAULT: ContactSimOptions =
        ContactSimOptions { dt: 1e-3, on_separation: OnSeparation::Stop, project: true, projection_tol: 1e-12, projection_iterations: 10, posture: None, integrator: Integrator::Rk4, limits: LimitPolicy::Report };

    /// Check the options: `dt` and `projection_tol` finite and > 0, `projection_iterations`
    /// from 1 to [`crate::sim::MAX_PROJECTION_ITERATIONS`], the posture gains (if any) finite and
    /// ≥ 0. [`ContactSimulation::new`] calls it (and checks the posture's length against the
    /// arm); front ends call it to refuse bad options before building anything.
    pub fn check(&self) -> Result<(), ContactSimOptionsError> {
        for (what, value) in [("dt", self.dt), ("projection_tol", self.projection_tol)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ContactSimOptionsError::NotPositive { what, value });
            }
        }
        if self.projection_iterations == 0 {
            return Err(ContactSimOptionsError::NotPositive { what: "projection_iterations", value: 0.0 });
        }
        if self.projection_iterations > crate::sim::MAX_PROJECTION_ITERATIONS {
            return Err(ContactSimOptionsError::TooLarge { what: "projection_iterations", value: self.projection_iterations, max: crate::sim::MAX_PROJECTION_ITERATIONS });
        }
        if let Some(p) = &self.posture {
            for (what, value) in [("posture kp", p.kp), ("posture kd", p.kd)] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(ContactSimOptionsError::NotNonNegative { what, value });
                }
            }
        }
        Ok(())
    }
}

impl Default for ContactSimOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}
