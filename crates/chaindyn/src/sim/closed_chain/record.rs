//! What a simulation records per step: flat row-major channels, one row per recorded step.
//!
//! A run of K steps records K + 1 rows (with `record_every = 1`): the state at the start of
//! each step, then the final state (the module notes of [`crate::sim`]).

use crate::sim::Channel;

/// Channels of a closed-chain run. Row `k` of a channel of width `w` is `data[k*w..(k+1)*w]`.
/// Row `k` is the state at step `k · record_every` with what the controller commands there
/// (the torque of a row is the one the next step applies).
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Record {
    /// Joint count N12.
    pub dof: usize,
    /// Simulated time.
    pub t: Vec<f64>,
    /// Joint positions, velocities and applied torques (after saturation and damping), N12 wide.
    pub q: Vec<f64>,
    /// Joint velocities, N12 wide.
    pub qd: Vec<f64>,
    /// Applied torques, N12 wide.
    pub tau: Vec<f64>,
    /// Object pose as a row-major 4 × 4 matrix (16 wide) and twist `[ṗ_c; ω_c]` (6 wide).
    pub object_pose: Vec<f64>,
    /// Object twist, 6 wide.
    pub object_twist: Vec<f64>,
    /// Internal wrench ε (plant, with the controller's load distribution) and its reference,
    /// world coordinates at the centre of mass.
    pub eps: Vec<f64>,
    /// The controller's internal-wrench reference, 6 wide.
    pub eps_ref: Vec<f64>,
    /// Wrench each arm's tool exerts on the object, at the tool origin, world.
    pub f1: Vec<f64>,
    /// Arm 2's wrench, 6 wide.
    pub f2: Vec<f64>,
    /// The object's required wrench `Y` (6 wide) and the load distribution `c₁` in force.
    pub y: Vec<f64>,
    /// The load distribution `c₁` in force.
    pub c1: Vec<f64>,
    /// Closure error that the projection at the end of the previous step removed (6 wide; zero
    /// at the first step) and total energy (kinetic + potential).
    pub closure_error: Vec<f64>,
    /// Total energy (J).
    pub energy: Vec<f64>,
    /// Object pose error `[p_d − p; log(R_d Rᵀ)]` reported by the controller (zeros without one).
    pub pose_error: Vec<f64>,
    /// Number of joints whose command was saturated at that step.
    pub saturated: Vec<u32>,
    /// Per-joint limit flags, N12 wide: bits [`crate::sim::limits::POSITION`], [`crate::sim::limits::VELOCITY`]
    /// and [`crate::sim::limits::TORQUE`] (the module notes of [`crate::sim::limits`]).
    pub limits: Vec<u8>,
    /// How the controller chose its internal wrench at the row
    /// ([`crate::control::PolicyStatus::code`]): 0 the fixed reference, 1 the program solved,
    /// 2 the program infeasible and its least-violating point used.
    pub force_policy: Vec<u8>,
    /// Each grasp's margin against its contact model, 2 wide (arm 1, arm 2): the smallest
    /// normalised slack of the wrench the tool exerts, in [−1, 1], negative when the wrench is
    /// outside what the grasp can hold; +∞ for a rigid grasp ([`crate::closed_chain::grasp_contact`]).
    pub grasp_margin: Vec<f64>,
    /// What binds at each grasp, 2 wide: [`Binding::index`](crate::closed_chain::Binding::index)
    /// (0 none — a rigid grasp —, 1 slip, 2 tilt, 3 yaw, 4 separation).
    pub grasp_binding: Vec<u8>,
    /// Each grasp's normal force `f_z` (N, contact frame; positive presses), 2 wide.
    pub grasp_normal: Vec<f64>,
    /// Each grasp's centre of pressure (m, contact frame), 4 wide `[x₁, y₁, x₂, y₂]`; zeros
    /// where `f_z ≤ 0`.
    pub grasp_cop: Vec<f64>,
}

impl Record {
    /// An empty record for `dof` joints.
    pub fn new(dof: usize) -> Self {
        Record { dof, ..Default::default() }
    }
    /// Every channel with its row width: the one list that `reserve`, `try_reserve`, `clear`
    /// and `row_bytes` go through.
    fn channels(&mut self) -> [(&mut dyn Channel, usize); 22] {
        let n = self.dof;
        [
            (&mut self.t, 1),
            (&mut self.q, n),
            (&mut self.qd, n),
            (&mut self.tau, n),
            (&mut self.object_pose, 16),
            (&mut self.object_twist, 6),
            (&mut self.eps, 6),
            (&mut self.eps_ref, 6),
            (&mut self.f1, 6),
            (&mut self.f2, 6),
            (&mut self.y, 6),
            (&mut self.c1, 1),
            (&mut self.closure_error, 6),
            (&mut self.energy, 1),
            (&mut self.pose_error, 6),
            (&mut self.saturated, 1),
            (&mut self.limits, n),
            (&mut self.force_policy, 1),
            (&mut self.grasp_margin, 2),
            (&mut self.grasp_binding, 2),
            (&mut self.grasp_normal, 2),
            (&mut self.grasp_cop, 4),
        ]
    }
    /// Number of recorded steps.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Nothing recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Reserve room for `steps` more rows, so that recording allocates nothing.
    pub fn reserve(&mut self, steps: usize) {
        for (c, w) in self.channels() {
            c.reserve_elements(steps * w);
        }
    }
    /// Drop every row, keeping the channels' capacity (so that recording on allocates nothing).
    pub fn clear(&mut self) {
        for (c, _) in self.channels() {
            c.clear_elements();
        }
    }
    /// Bytes of one row of every channel (`dof` joints).
    pub fn row_bytes(dof: usize) -> usize {
        Record::new(dof).channels().iter().map(|(c, w)| w * c.element_bytes()).sum()
    }
    /// [`Self::reserve`], refused (before anything is allocated) if the record would grow
    /// past [`crate::error::MAX_RECORD_BYTES`], or if the memory cannot be had.
    pub fn try_reserve(&mut self, steps: usize) -> Result<(), crate::sim::RunLengthError> {
        use crate::sim::RunLengthError;
        let row_bytes = Self::row_bytes(self.dof);
        RunLengthError::check_record(self.len(), steps, row_bytes)?;
        let oom = |_| RunLengthError::OutOfMemory { rows: steps, bytes: steps.saturating_mul(row_bytes) };
        for (c, w) in self.channels() {
            c.try_reserve_elements(steps * w).map_err(oom)?;
        }
        Ok(())
    }
    /// Keep the first `rows` rows (fewer rows only).
    pub fn truncate(&mut self, rows: usize) {
        for (c, w) in self.channels() {
            c.truncate_elements(rows * w);
        }
    }
    /// Row `k` of a 6-wide channel.
    pub fn row6(channel: &[f64], k: usize) -> &[f64] {
        &channel[6 * k..6 * k + 6]
    }
    /// Row `k` of the limit flags (N12 wide).
    pub fn limits_row(&self, k: usize) -> &[u8] {
        &self.limits[k * self.dof..(k + 1) * self.dof]
    }
    /// Row `k` of the grasp margins, `[arm 1, arm 2]`.
    pub fn grasp_margin_row(&self, k: usize) -> [f64; 2] {
        [self.grasp_margin[2 * k], self.grasp_margin[2 * k + 1]]
    }
    /// Per-joint counts of the rows with each limit flag.
    pub fn limit_counts(&self) -> crate::sim::limits::LimitCounts {
        crate::sim::limits::LimitCounts::from_flags(&self.limits, self.dof)
    }
}

// Checking a record built from parts (e.g. a restored simulation's).
impl Record {
    /// `Ok` when every channel holds `len()` rows of its width, else the first channel that
    /// does not: (its index in the order of the fields, from 0 for `t`; the length it should
    /// have; its length).
    pub fn check_rows(&mut self) -> Result<(), (usize, usize, usize)> {
        let rows = self.len();
        for (k, (c, w)) in self.channels().into_iter().enumerate() {
            if c.element_count() != rows * w {
                return Err((k, rows * w, c.element_count()));
            }
        }
        Ok(())
    }
}
