//! What a contact simulation records per step.

use crate::contact::constraint::{ContactGeometry, UnilateralState};
use crate::contact::dynamics::ContactSolution;
use crate::contact::rigid_body::RigidBody;
use crate::control::hybrid::ControlOutput;
use crate::sim::RunLengthError;
use crate::sim::schema::record;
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

record! {
    /// Everything recorded: after K steps, K + 1 rows, the initial state then the state after
    /// each step (the convention of both records, [`crate::sim`]). Per-step vectors are stored
    /// flat: `q(k)` is `q[k n .. (k + 1) n]`; the wrenches one [`Vec6`] per row, of which the
    /// schema's first entries count (`f₂ᶜ`: d).
    #[derive(Clone, Debug, Default)]
    #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
    pub struct ContactRecord {
        sizes {
            /// Robot joints.
            pub n: usize => n,
            /// Environment position coordinates.
            pub nqe: usize => nq_e,
            /// Environment velocity coordinates.
            pub nve: usize => nv_e,
            /// Constraint count d.
            pub d: usize => d,
        }
        channels {
            /// Simulated time.
            pub t: f64 [] "s",
            /// Robot joint positions.
            pub q: f64 [n] "rad or m",
            /// Robot joint velocities.
            pub qd: f64 [n] "rad/s or m/s",
            /// Environment positions: a free body's `[p; w, x, y, z]`, a passive mechanism's
            /// joints (none for a fixed environment).
            pub env_q: f64 [nq_e] "m, 1 or rad or m",
            /// Environment velocities: a free body's twist `[v; ω]`, a passive mechanism's
            /// joint velocities.
            pub env_v: f64 [nv_e] "m/s, rad/s or rad/s or m/s",
            /// The compliant wrist's end-effector pose `[p_E; w, x, y, z]` (no rows for a
            /// rigid arm).
            pub ee_q: f64 [7] "m, 1" optional,
            /// The compliant wrist's end-effector twist `[ṗ_E; ω_E]` (no rows for a rigid arm).
            pub ee_v: f64 [6] "m/s, rad/s" optional,
            /// Contact wrench `fᶜ` of the robot on the environment at P (world).
            pub fc: Vec6 [6] "N, N·m",
            /// The contact's force coordinates `f₂ᶜ`.
            pub f2c: Vec6 [d] "N or N·m",
            /// The commanded wrench `fʳ` (eq. (13)).
            pub f_r: Vec6 [6] "N, N·m",
            /// The wrench that acts on the robot body: `fʳ` for the rigid arm, the wrist's
            /// spring-damper wrench for the compliant wrist.
            pub applied: Vec6 [6] "N, N·m",
            /// Pose error within the freedoms `S₁ᵀ e`.
            pub motion_error: Vec6 [(6 - d)] "m or rad",
            /// Force error `f₂ᶜ − f₂_d`.
            pub force_error: Vec6 [d] "N or N·m",
            /// Norm of the position-level constraint error before the step's projection.
            pub drift: f64 [] "m, rad",
            /// The unilateral condition fails: the contact pulls or a face tips.
            pub separated: bool [] "1",
            /// A face tips over.
            pub tipped: bool [] "1",
            /// Per-joint limit flags: bit 1 the position outside its limits, 2 the speed beyond
            /// the velocity limit (this simulator does not clip torques: 4 is never set).
            pub limits: u8 [n] "flags",
        }
    }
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
    /// Drop every row, keeping the capacity.
    pub(super) fn clear(&mut self) {
        for (c, _) in self.channels_with(true) {
            c.clear_elements();
        }
    }
    /// Bytes of one row of every channel.
    fn row_bytes(&self, wrist: bool) -> usize {
        let mut shape = ContactRecord { n: self.n, nqe: self.nqe, nve: self.nve, d: self.d, ..Default::default() };
        shape.channels_with(wrist).iter().map(|(c, w)| w * c.element_bytes()).sum()
    }
    /// Make room for `steps` more rows, so that recording allocates nothing; refused (before
    /// anything is allocated) if the record would grow past [`crate::error::MAX_RECORD_BYTES`],
    /// or if the memory cannot be had.
    pub(super) fn try_reserve(&mut self, steps: usize, wrist: bool) -> Result<(), RunLengthError> {
        let row_bytes = self.row_bytes(wrist);
        RunLengthError::check_record(self.len(), steps, row_bytes)?;
        let oom = |_| RunLengthError::OutOfMemory { rows: steps, bytes: steps.saturating_mul(row_bytes) };
        for (c, w) in self.channels_with(wrist) {
            c.try_reserve_elements(steps * w).map_err(oom)?;
        }
        Ok(())
    }
}
