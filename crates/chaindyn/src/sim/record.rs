//! What a simulation records per step: flat row-major channels, one row per recorded step.
//!
//! A run of K steps records K + 1 rows (with `record_every = 1`): the state at the start of
//! each step, then the final state (the module notes of [`crate::sim`]).

/// Channels of a closed-chain run. Row `k` of a channel of width `w` is `data[k*w..(k+1)*w]`.
/// Row `k` is the state at step `k · record_every` with what the controller commands there
/// (the torque of a row is the one the next step applies).
#[derive(Clone, Debug, Default, PartialEq)]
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
    /// Per-joint limit flags, N12 wide: bits [`super::limits::POSITION`], [`super::limits::VELOCITY`]
    /// and [`super::limits::TORQUE`] (the module notes of [`super::limits`]).
    pub limits: Vec<u8>,
    /// How the controller chose its internal wrench at the row
    /// ([`crate::control::PolicyStatus::code`]): 0 the fixed reference, 1 the program solved,
    /// 2 the program infeasible and its least-violating point used.
    pub force_policy: Vec<u8>,
}

/// A channel of a record: a vector of rows of one element type.
pub(crate) trait Channel {
    /// Bytes of one element.
    fn element_bytes(&self) -> usize;
    /// Reserve `additional` elements.
    fn reserve_elements(&mut self, additional: usize);
    /// Reserve `additional` elements, or report that the memory cannot be had.
    fn try_reserve_elements(&mut self, additional: usize) -> Result<(), std::collections::TryReserveError>;
    /// Drop every element, keeping the capacity.
    fn clear_elements(&mut self);
    /// Keep the first `len` elements.
    fn truncate_elements(&mut self, len: usize);
}

impl<T> Channel for Vec<T> {
    fn element_bytes(&self) -> usize {
        std::mem::size_of::<T>()
    }
    fn reserve_elements(&mut self, additional: usize) {
        self.reserve(additional);
    }
    fn try_reserve_elements(&mut self, additional: usize) -> Result<(), std::collections::TryReserveError> {
        self.try_reserve(additional)
    }
    fn clear_elements(&mut self) {
        self.clear();
    }
    fn truncate_elements(&mut self, len: usize) {
        self.truncate(len);
    }
}

impl Record {
    /// An empty record for `dof` joints.
    pub fn new(dof: usize) -> Self {
        Record { dof, ..Default::default() }
    }
    /// Every channel with its row width: the one list that `reserve`, `try_reserve`, `clear`
    /// and `row_bytes` go through.
    fn channels(&mut self) -> [(&mut dyn Channel, usize); 18] {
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
    pub fn try_reserve(&mut self, steps: usize) -> Result<(), crate::error::RunLengthError> {
        use crate::error::RunLengthError;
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
    /// Per-joint counts of the rows with each limit flag.
    pub fn limit_counts(&self) -> super::limits::LimitCounts {
        super::limits::LimitCounts::from_flags(&self.limits, self.dof)
    }
}
