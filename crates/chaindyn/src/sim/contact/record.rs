//! What a contact simulation records per step.

use crate::contact::constraint::{ContactGeometry, UnilateralState};
use crate::contact::dynamics::ContactSolution;
use crate::contact::rigid_body::RigidBody;
use crate::control::hybrid::ControlOutput;
use crate::sim::RunLengthError;
use crate::sim::Channel;
use crate::spatial::{Vec6, SE3};

/// The state of the robot and the environment after one step, and what happened in it.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepInfo {
    /// Step index.
    pub step: usize,
    /// Time (s).
    pub t: f64,
    /// Contact geometry.
    pub geometry: ContactGeometry,
    /// Contact solution.
    pub solution: ContactSolution,
    /// Controller output.
    pub control: ControlOutput,
    /// The wrench that acts on the robot body at P: the commanded `fʳ` for the rigid arm, the
    /// wrist's spring-damper wrench for the compliant wrist.
    pub applied: Vec6,
    /// `f₂ᶜ − f₂_d(t)` (first d entries).
    pub force_error: Vec6,
    /// Norm of the position-level constraint error before the projection.
    pub drift: f64,
    /// The unilateral condition at this state.
    pub unilateral: UnilateralState,
    /// The unilateral condition fails at this state (pulls or tips).
    pub separated: bool,
}

/// Everything recorded: after K steps, K + 1 rows, the initial state then the state after each
/// step (the convention of both records, [`crate::sim`]). Per-step vectors are stored flat:
/// `q(k)` is `q[k n .. (k + 1) n]`.
#[derive(Clone, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ContactRecord {
    /// Robot joints.
    pub n: usize,
    /// Environment position coordinates.
    pub nqe: usize,
    /// Environment velocity coordinates.
    pub nve: usize,
    /// Constraint count d.
    pub d: usize,
    /// Time (s).
    pub t: Vec<f64>,
    /// Robot positions, n per step.
    pub q: Vec<f64>,
    /// Robot velocities, n per step.
    pub qd: Vec<f64>,
    /// Environment positions, nqe per step.
    pub env_q: Vec<f64>,
    /// Environment velocities, nve per step.
    pub env_v: Vec<f64>,
    /// Compliant wrist only (empty otherwise): the end effector's `[p_E; w, x, y, z]` (7 per
    /// step) and twist `[ṗ_E; ω_E]` (6 per step).
    pub ee_q: Vec<f64>,
    /// End-effector twist (6 per step).
    pub ee_v: Vec<f64>,
    /// `fᶜ` (wrench of the robot on the environment at P, world).
    pub fc: Vec<Vec6>,
    /// `f₂ᶜ` (first d entries).
    pub f2c: Vec<Vec6>,
    /// The commanded `fʳ` (eq. (13)) and the wrench that acts on the robot body (equal for the
    /// rigid arm; the wrist's spring-damper wrench for the compliant wrist).
    pub f_r: Vec<Vec6>,
    /// Wrench on the robot body.
    pub applied: Vec<Vec6>,
    /// Pose error within the freedoms `S₁ᵀ e` (first 6 − d entries).
    pub motion_error: Vec<Vec6>,
    /// `f₂ᶜ − f₂_d`.
    pub force_error: Vec<Vec6>,
    /// Constraint error before projection.
    pub drift: Vec<f64>,
    /// The unilateral condition fails (pulls or tips); `tipped`: a face tips over.
    pub separated: Vec<bool>,
    /// A face tips over.
    pub tipped: Vec<bool>,
    /// Per-joint limit flags, n per step: bits [`crate::sim::limits::POSITION`] and
    /// [`crate::sim::limits::VELOCITY`] (this simulator does not clip torques, so
    /// [`crate::sim::limits::TORQUE`] is never set).
    pub limits: Vec<u8>,
}

impl ContactRecord {
    /// Number of recorded steps.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Nothing recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Robot positions at row `k`.
    pub fn q(&self, k: usize) -> &[f64] {
        &self.q[k * self.n..(k + 1) * self.n]
    }
    /// Environment positions at row `k`.
    pub fn env_q(&self, k: usize) -> &[f64] {
        &self.env_q[k * self.nqe..(k + 1) * self.nqe]
    }
    /// The end effector's pose at step k (compliant wrist only).
    pub fn ee_pose(&self, k: usize) -> SE3 {
        RigidBody::pose_of_state(&self.ee_q[7 * k..7 * k + 7])
    }
    /// Limit flags at row `k` (n wide).
    pub fn limits_row(&self, k: usize) -> &[u8] {
        &self.limits[k * self.n..(k + 1) * self.n]
    }
    /// Per-joint counts of the rows with each limit flag.
    pub fn limit_counts(&self) -> crate::sim::limits::LimitCounts {
        crate::sim::limits::LimitCounts::from_flags(&self.limits, self.n)
    }
    /// Every channel with its row width (the end effector's only with a compliant wrist): the
    /// one list that `clear`, `row_bytes` and `try_reserve` go through.
    fn channels(&mut self, wrist: bool) -> [(&mut dyn Channel, usize); 17] {
        let (n, e) = (self.n, usize::from(wrist));
        [
            (&mut self.t, 1),
            (&mut self.q, n),
            (&mut self.qd, n),
            (&mut self.env_q, self.nqe),
            (&mut self.env_v, self.nve),
            (&mut self.ee_q, 7 * e),
            (&mut self.ee_v, 6 * e),
            (&mut self.fc, 1),
            (&mut self.f2c, 1),
            (&mut self.f_r, 1),
            (&mut self.applied, 1),
            (&mut self.motion_error, 1),
            (&mut self.force_error, 1),
            (&mut self.drift, 1),
            (&mut self.separated, 1),
            (&mut self.tipped, 1),
            (&mut self.limits, n),
        ]
    }
    /// Drop every row, keeping the capacity.
    pub(super) fn clear(&mut self) {
        for (c, _) in self.channels(true) {
            c.clear_elements();
        }
    }
    /// Bytes of one row of every channel.
    fn row_bytes(&self, wrist: bool) -> usize {
        let mut shape = ContactRecord { n: self.n, nqe: self.nqe, nve: self.nve, d: self.d, ..Default::default() };
        shape.channels(wrist).iter().map(|(c, w)| w * c.element_bytes()).sum()
    }
    /// Make room for `steps` more rows, so that recording allocates nothing; refused (before
    /// anything is allocated) if the record would grow past [`crate::error::MAX_RECORD_BYTES`],
    /// or if the memory cannot be had.
    pub(super) fn try_reserve(&mut self, steps: usize, wrist: bool) -> Result<(), RunLengthError> {
        let row_bytes = self.row_bytes(wrist);
        RunLengthError::check_record(self.len(), steps, row_bytes)?;
        let oom = |_| RunLengthError::OutOfMemory { rows: steps, bytes: steps.saturating_mul(row_bytes) };
        for (c, w) in self.channels(wrist) {
            c.try_reserve_elements(steps * w).map_err(oom)?;
        }
        Ok(())
    }
}
