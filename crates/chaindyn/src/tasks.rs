//! Ready-to-run tasks: the README's default two-Panda lift, built through the public API.
//!
//! [`two_panda_lift`] is the task of the command-line simulator's default scenario
//! (`examples/lift.toml`): the same arms, object, grasps, start configuration, controller,
//! gains, references and simulator options, down to the last bit, so that a program can start
//! from it and change what it needs.
//!
//! ```
//! let (mut sim, task) = chaindyn::tasks::two_panda_lift()?;
//! sim.run(0.1)?; // the first 100 ms of the task's 4 s (`task.duration`)
//! let rec = sim.record();
//! let e = chaindyn::sim::Record::row6(&rec.pose_error, rec.len() - 1);
//! let position_error = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
//! assert!(position_error < 1e-3, "{position_error} m");
//! # assert_eq!(task.q0.len(), 14);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::closed_chain::{project_configuration, DualArmData, DualArmModel, GraspContact, RigidObject};
use crate::control::{DecoupledController, ForcePolicy, ForcePolicyError, Gains, InternalForcePolicy, LoadDistribution, MotionReduction, PoseReference, Schedule, WrenchReference};
use crate::closed_chain::ClosedChainError;
use crate::model::ModelError;
use crate::model::{ArmOptions, Model};
use crate::sim::{Integrator, LimitPolicy, SimError, SimOptions, Simulation, SlipPolicy};
use crate::spatial::{axis_angle, SE3};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

/// Why a task could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TaskError {
    /// An arm could not be built from its description.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The closed chain (object, grasps, start configuration, controller) could not be built.
    #[error(transparent)]
    ClosedChain(#[from] ClosedChainError),
    /// The controller's force policy was refused.
    #[error(transparent)]
    ForcePolicy(#[from] ForcePolicyError),
    /// The simulator refused the start state or the options.
    #[error(transparent)]
    Simulation(#[from] SimError),
}

/// The parts of a task, as a simulation is made of them: change any of them and call
/// [`Task::simulation`] for a new run.
#[derive(Clone, Debug)]
pub struct Task {
    /// The two arms holding the object.
    pub plant: DualArmModel,
    /// The controller (with its own copy of the plant's model), before its first step.
    pub controller: DecoupledController,
    /// The simulator's options.
    pub options: SimOptions,
    /// The start configuration `[q₁; q₂]` (at rest), closed onto the chain.
    pub q0: Vec<f64>,
    /// The task's length (s).
    pub duration: f64,
}

impl Task {
    /// A simulation of this task from `q0` at rest, at t = 0.
    pub fn simulation(&self) -> Result<Simulation<DecoupledController>, SimError> {
        Simulation::new(self.plant.clone(), self.controller.clone(), self.options.clone(), &self.q0, &vec![0.0; self.q0.len()])
    }
}

/// The start configuration of each Panda of [`two_panda_lift`] before it is closed onto the
/// chain (rad): the symmetric grasp, rounded to six digits.
pub const TWO_PANDA_Q0: [f64; 7] = [0.000403, -0.245792, -0.000250, -2.149647, 0.000492, 3.474652, 0.784872];

/// A shipped Panda (`chaindyn::models`) with its fingers locked at 2 cm, the tool frame 10 cm
/// beyond the hand, and its base at `xyz` turned by `yaw` (rad) about the vertical.
fn lift_panda(xyz: [f64; 3], yaw: f64) -> Result<Model, ModelError> {
    let opts = ArmOptions::new("panda_hand")
        .base_pose(SE3::from_xyz_rpy(xyz, [0.0, 0.0, yaw]))
        .tool_pose(SE3::from_xyz_rpy([0.0, 0.0, 0.1], [0.0; 3]))
        .lock("panda_finger_joint1", 0.02)
        .lock("panda_finger_joint2", 0.02);
    Model::from_urdf_str(crate::models::PANDA_URDF, &opts)
}

/// The default task of the command-line simulator (`chaindyn simulate` without a scenario,
/// `examples/lift.toml`), ready to run: two Pandas 1.5 m apart, facing each other along the
/// world y axis, hold a 2 kg box of 0.2 × 0.3 × 0.15 m between their hands (rigid grasps, tool
/// z into the box, tool x up), lift it by 0.2 m while turning it 30° about the vertical in 2 s
/// (minimum jerk), and hold it, squeezing it with 20 N all along; Unseren's decoupled
/// controller (object-twist reduction, the default [`Gains`], equal load shares `c₁ = 0.5`,
/// the fixed internal-wrench policy), RK4 at 1 kHz with the effort limits, one recorded row
/// every 10 steps (100 Hz), for [`Task::duration`] = 4 s.
///
/// Returns the simulation at t = 0 and the parts it was made of. Errors only if the shipped
/// description or the library changed so that the task no longer builds.
pub fn two_panda_lift() -> Result<(Simulation<DecoupledController>, Task), TaskError> {
    let task = two_panda_lift_task()?;
    Ok((task.simulation()?, task))
}

/// The parts of [`two_panda_lift`] without the simulation.
pub fn two_panda_lift_task() -> Result<Task, TaskError> {
    let arm1 = lift_panda([0.0, -0.75, 0.0], FRAC_PI_2)?;
    let arm2 = lift_panda([0.0, 0.75, 0.0], -FRAC_PI_2)?;
    let grasps = [SE3::from_xyz_rpy([0.0, -0.15, 0.0], [0.0, -FRAC_PI_2, -FRAC_PI_2]), SE3::from_xyz_rpy([0.0, 0.15, 0.0], [0.0, -FRAC_PI_2, FRAC_PI_2])];
    let object = RigidObject::solid_box(2.0, [0.2, 0.3, 0.15], grasps)?.with_contacts([GraspContact::Rigid; 2])?;
    let c1 = Schedule::Constant(0.5);
    let plant = DualArmModel::new(arm1, arm2, object.clone(), c1.sample(0.0))?;
    // The given configuration closed onto the chain (it moves each joint by less than 1e-5).
    let mut q0 = TWO_PANDA_Q0.repeat(2);
    project_configuration(&plant, &mut DualArmData::new(&plant), &mut q0, 1e-12, 100)?;
    let options = SimOptions { dt: 1e-3, integrator: Integrator::Rk4, damping: None, torque_limits: true, record_every: 10, limits: LimitPolicy::Report, on_slip: SlipPolicy::Report, ..SimOptions::default() };
    let mut ctrl = DecoupledController::new(plant.with_object(object), MotionReduction::Object, &q0)?;
    ctrl.gains = Gains::default();
    ctrl.c1 = c1;
    ctrl.set_force_policy(ForcePolicy { internal: InternalForcePolicy::Fixed, load: LoadDistribution::Schedule, contacts: plant.object().contacts().to_vec() })?;
    let start = ctrl.data().object_pose;
    // 30° about the world z axis (a rotation vector given in degrees).
    let rv = Vector3::new(0.0, 0.0, 30.0) * PI / 180.0;
    let rot: Matrix3<f64> = axis_angle(&rv.normalize(), rv.norm());
    let to = SE3::new(rot * start.rotation, start.translation + Vector3::new(0.0, 0.0, 0.2));
    ctrl.pose = PoseReference::MinimumJerk { from: start, to, start: 0.0, duration: 2.0 };
    let g = plant.object().grasps();
    ctrl.eps_ref = WrenchReference::Constant(WrenchReference::squeeze(&g[0].translation, &g[1].translation, 20.0));
    Ok(Task { plant, controller: ctrl, options, q0, duration: 4.0 })
}
