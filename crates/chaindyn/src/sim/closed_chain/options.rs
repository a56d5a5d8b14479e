//! The closed-chain simulator's options.

#[cfg(doc)]
use super::Simulation;
use crate::sim::SimOptionsError;
use crate::sim::{DropPolicy, GraspPlant, Integrator, LimitPolicy, SlipPolicy};

/// Simulation settings.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SimOptions {
    /// Time step (s).
    pub dt: f64,
    /// The integrator.
    pub integrator: Integrator,
    /// Viscous joint damping (N12); `None` takes each joint's URDF `<dynamics damping>`.
    pub damping: Option<Vec<f64>>,
    /// Clip commanded torques to the URDF effort limits.
    pub torque_limits: bool,
    /// Closure tolerance of the projections.
    pub projection_tol: f64,
    /// Most Newton iterations of the projection of the initial configuration (from 1 to [`crate::sim::MAX_PROJECTION_ITERATIONS`]).
    pub initial_projection_iterations: usize,
    /// Most Newton iterations of the projection after each step (from 1 to [`crate::sim::MAX_PROJECTION_ITERATIONS`]).
    pub projection_iterations: usize,
    /// A closure error (before projection) above this means the run diverged.
    pub max_closure_error: f64,
    /// Record every k-th step (1 = every step): the rows are the states after 0, k, 2k, …
    /// steps (a run's final state included when its step count is a multiple of k).
    pub record_every: usize,
    /// What a recorded row with a joint beyond a limit does ([`LimitPolicy`]).
    pub limits: LimitPolicy,
    /// What a recorded row with a grasp's margin below zero does ([`SlipPolicy`]; the grasps'
    /// contact models are the plant object's, [`crate::RigidObject::contacts`]).
    pub on_slip: SlipPolicy,
    /// The grasps' plant: welded (the closed chain) or frictional ([`GraspPlant`]).
    pub plant: GraspPlant,
    /// What a frictional run does once the object has dropped ([`DropPolicy`]).
    pub on_drop: DropPolicy,
}

impl SimOptions {
    /// The defaults, the one place they are written (the CLI's scenario keys and the
    /// bindings' keyword arguments take theirs from here): a step of 1 ms, RK4, the URDF's
    /// damping, torque limits on, closure tolerance 1e-12, 50 and 20 projection iterations,
    /// divergence past a closure error of 1e-3, every step recorded, limits and slips reported,
    /// the welded plant, a drop ending the run.
    pub const DEFAULT: SimOptions = SimOptions {
        dt: 1e-3,
        integrator: Integrator::Rk4,
        damping: None,
        torque_limits: true,
        projection_tol: 1e-12,
        initial_projection_iterations: 50,
        projection_iterations: 20,
        max_closure_error: 1e-3,
        record_every: 1,
        limits: LimitPolicy::Report,
        on_slip: SlipPolicy::Report,
        plant: GraspPlant::Welded,
        on_drop: DropPolicy::Stop,
    };

    /// Check the options for a chain of `dof` (N12) joints: `dt`, `projection_tol` and
    /// `max_closure_error` finite and > 0, `record_every` ≥ 1, both projection iteration
    /// counts from 1 to [`crate::sim::MAX_PROJECTION_ITERATIONS`], `damping` (if given) one finite
    /// value ≥ 0 per joint. [`Simulation::new`] calls it; front ends call it to refuse bad
    /// options before building anything.
    pub fn check(&self, dof: usize) -> Result<(), SimOptionsError> {
        SimOptionsError::check_dt(self.dt)?;
        if self.record_every == 0 {
            return Err(SimOptionsError::RecordEvery);
        }
        if self.initial_projection_iterations == 0 || self.projection_iterations == 0 {
            return Err(SimOptionsError::ProjectionIterations);
        }
        for (what, value) in [("initial_projection_iterations", self.initial_projection_iterations), ("projection_iterations", self.projection_iterations)] {
            if value > crate::sim::MAX_PROJECTION_ITERATIONS {
                return Err(SimOptionsError::TooManyIterations { what, value, max: crate::sim::MAX_PROJECTION_ITERATIONS });
            }
        }
        if let Some(d) = &self.damping {
            SimOptionsError::check_damping(d, dof)?;
        }
        for (what, value) in [("projection_tol", self.projection_tol), ("max_closure_error", self.max_closure_error)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimOptionsError::NotPositive { what, value });
            }
        }
        Ok(())
    }
}

impl Default for SimOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}
