//! The Jacobians of one closed-loop step with the decoupled controller attached
//! (docs/derivatives.md §11): the controller is called once per step and its torque held over
//! it, so `x_{k+1} = Φ(x_k, τ(x_k, r))` and
//! `∂x_{k+1}/∂x_k = Φ_x + Φ_u ∂τ/∂x`, `∂x_{k+1}/∂r = Φ_u ∂τ/∂r`, `∂x_{k+1}/∂I = Φ_u ∂τ/∂I`,
//! from the open-loop step's Jacobians ([`StepDerivatives`]) and the law's
//! ([`ControllerDerivatives`]).

use super::{Controller, SimError, Simulation, StepDerivatives};
use crate::algorithms::check_len;
use crate::closed_chain::derivatives::mul_into;
use crate::closed_chain::{ClosedChainError, DualArmModel};
use crate::control::{ControllerDerivatives, DecoupledController};
use crate::spatial::Vec6;
use nalgebra::DMatrix;

/// One closed-loop step's Jacobians and the state it reaches
/// ([`Simulation::controlled_step_derivatives`]), with the open-loop step's and the law's
/// own. `x = (q, q̇)` (2·N12); `r` the references of the call
/// (the pose sample's [`crate::control::POSE_INPUTS`] `p_d`, `δθ_d`, `v_d`, `a_d`, then `ε_d`); `I` the
/// internal-force integral the call starts from (6, world). Row = entry of `x_{k+1}`, column
/// = input entry. Allocates only in [`Self::new`].
#[derive(Debug)]
pub struct ControlledStepDerivatives {
    /// The open-loop step under the controller's torque: `x_{k+1}` (`step.q`, `step.qd`),
    /// `Φ_x` (`step.dx_dx`) and `Φ_u` (`step.dx_du`).
    pub step: StepDerivatives,
    /// The controller's torque and its derivatives at `x_k`.
    pub control: ControllerDerivatives,
    /// `∂x_{k+1}/∂x_k` with the controller in the loop (2·N12 × 2·N12).
    pub dx_dx: DMatrix<f64>,
    /// `∂x_{k+1}/∂r` (2·N12 × 24).
    pub dx_dref: DMatrix<f64>,
    /// `∂x_{k+1}/∂I` (2·N12 × 6).
    pub dx_dintegral: DMatrix<f64>,
    dtau_dx: DMatrix<f64>,
}

impl ControlledStepDerivatives {
    /// Buffers for a simulation of `plant` driven by `controller` (the sizes are theirs).
    pub fn new(plant: &DualArmModel, controller: &DecoupledController) -> Self {
        let n = plant.dof();
        let control = ControllerDerivatives::new(controller);
        Self {
            step: StepDerivatives::new(plant),
            dx_dx: DMatrix::zeros(2 * n, 2 * n),
            dx_dref: DMatrix::zeros(2 * n, control.dtau_dref.ncols()),
            dx_dintegral: DMatrix::zeros(2 * n, control.dtau_dintegral.ncols()),
            dtau_dx: DMatrix::zeros(n, 2 * n),
            control,
        }
    }

    /// `∂τ/∂x = [∂τ/∂q, ∂τ/∂q̇]` (N12 × 2·N12) of the last call.
    pub fn dtau_dx(&self) -> &DMatrix<f64> {
        &self.dtau_dx
    }
}

impl<C: Controller> Simulation<C> {
    /// The closed-loop Jacobians of the next step from the current state with the
    /// simulation's own controller, which must be the decoupled one with the default force
    /// policy: [`Self::controlled_step_derivatives_at`] at [`Self::q`], [`Self::qd`],
    /// [`Self::time`] with the wrist wrenches the next evaluation is given. The state must not
    /// be evaluated yet with measured wrenches (as after [`Self::record_state`] or the end of
    /// [`Self::run`], when the controller's integral already holds this state's increment):
    /// that is [`ClosedChainError::NoDerivatives`]; after [`Self::step`] it never is. Another
    /// controller is [`ClosedChainError::NoDerivatives`]. Nothing of the simulation changes.
    pub fn controlled_step_derivatives(&self, ws: &mut ControlledStepDerivatives) -> Result<(), SimError> {
        self.controlled_step_derivatives_from(&self.q, &self.qd, ws)
    }

    /// [`Self::controlled_step_derivatives`] from the state `(q, q̇)` (N12 each, taken as
    /// given) instead of the current one: the simulation's own controller with its run state,
    /// at the simulation's time, with the wrist wrenches the next evaluation is given. The
    /// same refusals.
    #[track_caller]
    pub fn controlled_step_derivatives_from(&self, q: &[f64], qd: &[f64], ws: &mut ControlledStepDerivatives) -> Result<(), SimError> {
        let at = |source| SimError::ClosedChain { time: self.t, source };
        let Some(controller) = self.controller.decoupled() else {
            return Err(at(ClosedChainError::NoDerivatives { what: "a controller other than the decoupled one" }));
        };
        if self.evaluated && self.sensed_evaluated {
            return Err(at(ClosedChainError::NoDerivatives { what: "a state already evaluated with measured wrenches (its integral increment is taken): step first" }));
        }
        let sensors = self.sensed.then_some(&self.sensors[..]);
        self.controlled_step_derivatives_at(controller, q, qd, sensors, ws)
    }

    /// The closed-loop Jacobians of one step of this simulation (its integrator, options,
    /// plant) from `(q, q̇)` (N12 each, taken as given) at the simulation's time, with
    /// `controller` called once at the step's start with the wrist wrenches `sensors` (one per
    /// arm, held fixed: the previous step's) and its torque held over the step, as
    /// [`Self::step`] does: the law's torque and derivatives
    /// ([`DecoupledController::torque_derivatives`], into `ws.control`), the open-loop step
    /// under that torque ([`Self::step_derivatives_at`], into `ws.step`: `x_{k+1}`, `Φ_x`,
    /// `Φ_u`), then `∂x_{k+1}/∂x_k = Φ_x + Φ_u ∂τ/∂x`, `∂x_{k+1}/∂r = Φ_u ∂τ/∂r` and
    /// `∂x_{k+1}/∂I = Φ_u ∂τ/∂I` (docs/derivatives.md §11). The errors are the law's (two arms,
    /// the default force policy) and the step's. Nothing changes; allocates nothing. Wrong
    /// lengths panic.
    #[track_caller]
    pub fn controlled_step_derivatives_at(&self, controller: &DecoupledController, q: &[f64], qd: &[f64], sensors: Option<&[Vec6]>, ws: &mut ControlledStepDerivatives) -> Result<(), SimError> {
        let n = self.plant.dof();
        check_len("controller", n, controller.model().dof());
        check_len("ws", n, ws.control.dof());
        let at = |source| SimError::ClosedChain { time: self.t, source };
        controller.torque_derivatives(self.t, q, qd, sensors, &mut ws.control).map_err(at)?;
        let ControlledStepDerivatives { step, control, dx_dx, dx_dref, dx_dintegral, dtau_dx } = ws;
        self.step_derivatives_at(q, qd, control.tau.as_slice(), step)?;
        dtau_dx.columns_mut(0, n).copy_from(&control.dtau_dq);
        dtau_dx.columns_mut(n, n).copy_from(&control.dtau_dqd);
        dx_dx.copy_from(&step.dx_dx);
        mul_into(dx_dx, 1.0, &step.dx_du, false, dtau_dx, 1.0);
        mul_into(dx_dref, 1.0, &step.dx_du, false, &control.dtau_dref, 0.0);
        mul_into(dx_dintegral, 1.0, &step.dx_du, false, &control.dtau_dintegral, 0.0);
        Ok(())
    }
}
