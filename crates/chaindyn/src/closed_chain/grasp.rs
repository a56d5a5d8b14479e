//! Closing the chain at an object pose: each arm's inverse kinematics for the tool pose that
//! puts its tool frame on its grasp frame.

use super::model::DualArmModel;
use crate::closed_chain::GraspError;
use crate::kinematics::{inverse_cancellable, IkOptions, IkWorkspace};
use crate::spatial::SE3;

/// The buffers of [`DualArmModel::grasp`]: one inverse-kinematics workspace per arm and the
/// joint vector `[q₁; …; q_k]`.
#[derive(Debug)]
pub struct GraspWorkspace {
    /// Each arm's inverse-kinematics workspace (name them with `set_arm_name`).
    pub arms: Vec<IkWorkspace>,
    q: Vec<f64>,
}

impl GraspWorkspace {
    /// The workspace of `model`; errors name the arms "arm 1", "arm 2", … and their chains.
    pub fn new(model: &DualArmModel) -> Self {
        let mut arms: Vec<IkWorkspace> = model.arms().iter().map(IkWorkspace::new).collect();
        for (i, ws) in arms.iter_mut().enumerate() {
            let name = format!("{} ({})", i + 1, ws.arm_name());
            ws.set_arm_name(&name);
        }
        GraspWorkspace { arms, q: vec![0.0; model.dof()] }
    }
    /// The last joint vector returned.
    pub fn solution(&self) -> &[f64] {
        &self.q
    }
}

impl DualArmModel {
    /// The joint vector `q = [q₁; q₂]` (N12) that closes the chain with the object frame at
    /// `object_pose` (world): arm i's tool frame on `object_pose ∘ G_i`, by
    /// [`crate::kinematics::inverse()`] for each arm (within its joint limits, nearest its part
    /// of `q_seed`, each arm's neutral configuration by default). With the residual tolerance
    /// `options.tol` on each arm, the closure error is at most about twice it.
    ///
    /// Errors: [`GraspError::Unreachable`] naming the first arm (1 or 2) that cannot reach its
    /// grasp frame, with its best residual; a bad object pose or seed. Allocates nothing but
    /// the error.
    pub fn grasp<'w>(&self, ws: &'w mut GraspWorkspace, object_pose: &SE3, q_seed: Option<&[f64]>, options: &IkOptions) -> Result<&'w [f64], GraspError> {
        self.grasp_cancellable(ws, object_pose, q_seed, options, &mut || false)
    }

    /// [`Self::grasp`] whose inverse kinematics asks `cancel` before each run whether to
    /// stop ([`crate::kinematics::inverse_cancellable`]); a stop is
    /// [`GraspError::Unreachable`] with [`crate::IkError::Cancelled`] as its source.
    pub fn grasp_cancellable<'w>(
        &self,
        ws: &'w mut GraspWorkspace,
        object_pose: &SE3,
        q_seed: Option<&[f64]>,
        options: &IkOptions,
        cancel: &mut dyn FnMut() -> bool,
    ) -> Result<&'w [f64], GraspError> {
        SE3::from_homogeneous(&object_pose.to_homogeneous()).map_err(|source| GraspError::BadObjectPose { source })?;
        if let Some(s) = q_seed {
            if s.len() != self.dof() {
                return Err(GraspError::SeedLength { expected: self.dof(), got: s.len() });
            }
        }
        for i in 0..self.arm_count() {
            let target = *object_pose * *self.object().grasp(i);
            let seed = q_seed.map(|s| &s[self.range(i)]);
            let q = inverse_cancellable(self.arm(i), &mut ws.arms[i], &target, seed, options, cancel).map_err(|source| GraspError::Unreachable { arm: i + 1, source })?;
            ws.q[self.range(i)].copy_from_slice(q);
        }
        Ok(&ws.q)
    }
}
