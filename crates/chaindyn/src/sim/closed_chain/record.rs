//! What a simulation records per step: flat row-major channels, one row per recorded step.
//!
//! A run of K steps records K + 1 rows (with `record_every = 1`): the state at the start of
//! each step, then the final state (the module notes of [`crate::sim`]).

use crate::sim::schema::record;

/// `grasp_contact_mode`: the contact sticks (or the grasp is welded).
pub const CONTACT_STICK: u8 = 0;
/// `grasp_contact_mode`: the contact slips.
pub const CONTACT_SLIP: u8 = 1;
/// `grasp_contact_mode`: the contact is open (separated).
pub const CONTACT_OPEN: u8 = 2;
/// `grasp_contact_mode`: no such contact (past the grasp's contact count).
pub const CONTACT_NONE: u8 = 3;
/// Contacts recorded per grasp in `grasp_contact_mode` (a patch's four corners).
pub const CONTACTS_PER_GRASP: usize = 4;

record! {
    /// Channels of a closed-chain run. Row `k` of a channel of width `w` is `data[k*w..(k+1)*w]`.
    /// Row `k` is the state at step `k · record_every` with what the controller commands there
    /// (the torque of a row is the one the next step applies).
    #[derive(Clone, Debug, Default, PartialEq)]
    #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
    pub struct Record {
        sizes {
            /// Joint count N12 (N = Σ N_i for k arms).
            pub dof: usize => N12,
            /// Arm count k (k ≥ 2).
            pub arms: usize => k,
            /// Internal-wrench components E = 6(k − 1).
            pub internal: usize => E,
        }
        channels {
            /// Simulated time.
            pub t: f64 [] "s",
            /// Joint positions.
            pub q: f64 [N12] "rad or m",
            /// Joint velocities.
            pub qd: f64 [N12] "rad/s or m/s",
            /// Applied torques: the command after saturation, minus joint damping.
            pub tau: f64 [N12] "N·m or N",
            /// Object (centre-of-mass frame) pose, a row-major 4 × 4 matrix.
            pub object_pose: f64 [4, 4] "m",
            /// Object twist `[ṗ_c; ω_c]`.
            pub object_twist: f64 [6] "m/s, rad/s",
            /// Internal wrench ε of the plant with the controller's load distribution, world
            /// coordinates at the centre of mass: one 6-block per arm after the first (the star
            /// basis; two arms: one block).
            pub eps: f64 [E] "N, N·m",
            /// The controller's internal-wrench reference ε_d (world, the blocks of `eps`); zeros
            /// without one.
            pub eps_ref: f64 [E] "N, N·m",
            /// Wrench each arm's tool exerts on the object, at the tool origin, world (row i:
            /// arm i + 1).
            pub f: f64 [k, 6] "N, N·m",
            /// The object's required wrench `Y = Σ L_i f_i`.
            pub y: f64 [6] "N, N·m",
            /// The load distribution `c₁` in force (arm 1's share).
            pub c1: f64 [] "1",
            /// The load shares `c_i` in force, one per arm (two arms: `c₁`, `1 − c₁`).
            pub c: f64 [k] "1",
            /// Closure error that the projection at the end of the previous step removed (zero
            /// at the first step): one 6-block per arm after the first, as `eps`.
            pub closure_error: f64 [E] "m, rad",
            /// Total energy (kinetic + potential) of arms and object.
            pub energy: f64 [] "J",
            /// Object pose error `[p_d − p; log(R_d Rᵀ)]` reported by the controller (zeros
            /// without one).
            pub pose_error: f64 [6] "m, rad",
            /// Number of joints whose command was saturated at that step.
            pub saturated: u32 [] "joints",
            /// Per-joint limit flags: bit 1 the position outside its limits, 2 the speed beyond
            /// the velocity limit, 4 the command clipped at the effort limit (`sim::limits`).
            pub limits: u8 [N12] "flags",
            /// How the controller chose its internal wrench at the row (`PolicyStatus::code`): 0
            /// the fixed reference, 1 the program solved, 2 the program infeasible and its
            /// least-violating point used, 3 solved but missed by the plant's margins.
            pub force_policy: u8 [] "code",
            /// Each grasp's margin against its contact model (one per arm, in order): the
            /// smallest normalised slack of the wrench the tool exerts, in [−1, 1], negative
            /// when the wrench is outside what the grasp can hold; +∞ for a rigid grasp.
            pub grasp_margin: f64 [k] "1",
            /// What binds at each grasp (`Binding::index`): 0 none (a rigid grasp), 1 slip, 2
            /// tilt, 3 yaw, 4 separation.
            pub grasp_binding: u8 [k] "code",
            /// Each grasp's normal force `f_z` (contact frame; positive presses).
            pub grasp_normal: f64 [k] "N",
            /// Each grasp's centre of pressure `(x, y)` (contact frame); zeros where `f_z ≤ 0`.
            pub grasp_cop: f64 [k, 2] "m",
            /// Each grasp's slip since t = 0 on the frictional plant: the distance its grasp
            /// frame's origin has moved in the tool frame (zeros on the welded plant).
            pub grasp_slip_distance: f64 [k] "m",
            /// Each grasp's slip angle since t = 0 on the frictional plant: the angle its grasp
            /// frame has turned in the tool frame (zeros on the welded plant).
            pub grasp_slip_angle: f64 [k] "rad",
            /// Each grasp's relative twist `[v; ω]` on the frictional plant: the velocity of the
            /// object's grasp origin relative to the tool's point there and the relative
            /// angular velocity, tool axes (zeros on the welded plant).
            pub grasp_relative_twist: f64 [k, 6] "m/s, rad/s",
            /// Each grasp's contact modes in the last step, 4 per grasp (`CONTACT_STICK` 0,
            /// `CONTACT_SLIP` 1, `CONTACT_OPEN` 2, and `CONTACT_NONE` 3 past the grasp's
            /// contacts: a patch has its 4 corners, a point or a cup 1, a rigid grasp none);
            /// stick on the welded plant.
            pub grasp_contact_mode: u8 [k, 4] "code",
        }
    }
}

impl Record {
    /// An empty record for `dof` joints of two arms.
    pub fn new(dof: usize) -> Self {
        Self::with_arms(dof, 2)
    }
    /// An empty record for `dof` joints of `arms` arms (k ≥ 2: E = 6(k − 1) internal-wrench
    /// components; fewer arms are taken as two).
    pub fn with_arms(dof: usize, arms: usize) -> Self {
        let arms = arms.max(2);
        Record { dof, arms, internal: 6 * (arms - 1), ..Default::default() }
    }
    /// An empty record for the runs of `plant`.
    pub fn for_plant(plant: &crate::closed_chain::DualArmModel) -> Self {
        Self::with_arms(plant.dof(), plant.arm_count())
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
    /// Bytes of one row of every channel (`dof` joints of two arms).
    pub fn row_bytes(dof: usize) -> usize {
        Record::new(dof).bytes_per_row()
    }
    /// Bytes of one row of every channel of this record's sizes.
    pub fn bytes_per_row(&self) -> usize {
        Record::with_arms(self.dof, self.arms).channels().iter().map(|(c, w)| w * c.element_bytes()).sum()
    }
    /// [`Self::reserve`], refused (before anything is allocated) if the record would grow
    /// past [`crate::error::MAX_RECORD_BYTES`], or if the memory cannot be had.
    pub fn try_reserve(&mut self, steps: usize) -> Result<(), crate::sim::RunLengthError> {
        use crate::sim::RunLengthError;
        let row_bytes = self.bytes_per_row();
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
    /// Row `k` of the internal wrench ε (E wide).
    pub fn eps_row(&self, k: usize) -> &[f64] {
        &self.eps[k * self.internal..(k + 1) * self.internal]
    }
    /// Row `k` of the internal-wrench reference ε_d (E wide).
    pub fn eps_ref_row(&self, k: usize) -> &[f64] {
        &self.eps_ref[k * self.internal..(k + 1) * self.internal]
    }
    /// Row `k` of the closure error (E wide).
    pub fn closure_error_row(&self, k: usize) -> &[f64] {
        &self.closure_error[k * self.internal..(k + 1) * self.internal]
    }
    /// Row `k` of arm `arm`'s tool wrench `f_i` (0-based arm; 6 wide).
    pub fn f_row(&self, k: usize, arm: usize) -> &[f64] {
        let at = 6 * (k * self.arms + arm);
        &self.f[at..at + 6]
    }
    /// Row `k` of the load shares (k wide).
    pub fn c_row(&self, k: usize) -> &[f64] {
        &self.c[k * self.arms..(k + 1) * self.arms]
    }
    /// Row `k` of the grasp margins, one per arm (k wide).
    pub fn grasp_margin_row(&self, k: usize) -> &[f64] {
        &self.grasp_margin[k * self.arms..(k + 1) * self.arms]
    }
    /// Row `k` of the slip distances, one per arm (k wide, m).
    pub fn grasp_slip_distance_row(&self, k: usize) -> &[f64] {
        &self.grasp_slip_distance[k * self.arms..(k + 1) * self.arms]
    }
    /// Per-joint counts of the rows with each limit flag.
    pub fn limit_counts(&self) -> crate::sim::limits::LimitCounts {
        crate::sim::limits::LimitCounts::from_flags(&self.limits, self.dof)
    }
}
