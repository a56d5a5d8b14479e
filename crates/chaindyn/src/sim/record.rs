//! What a simulation records per step: flat row-major channels, one row per recorded step.

/// Channels of a closed-chain run. Row `k` of a channel of width `w` is `data[k*w..(k+1)*w]`.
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
}

impl Record {
    /// An empty record for `dof` joints.
    pub fn new(dof: usize) -> Self {
        Record { dof, ..Default::default() }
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
        let n = self.dof;
        self.t.reserve(steps);
        for (v, w) in [(&mut self.q, n), (&mut self.qd, n), (&mut self.tau, n), (&mut self.object_pose, 16)] {
            v.reserve(steps * w);
        }
        for v in [&mut self.object_twist, &mut self.eps, &mut self.eps_ref, &mut self.f1, &mut self.f2, &mut self.y, &mut self.closure_error, &mut self.pose_error] {
            v.reserve(steps * 6);
        }
        self.c1.reserve(steps);
        self.energy.reserve(steps);
        self.saturated.reserve(steps);
    }
    /// Drop every row, keeping the channels' capacity (so that recording on allocates nothing).
    pub fn clear(&mut self) {
        for v in [&mut self.t, &mut self.q, &mut self.qd, &mut self.tau, &mut self.object_pose, &mut self.object_twist, &mut self.eps, &mut self.eps_ref, &mut self.f1, &mut self.f2, &mut self.y, &mut self.c1, &mut self.closure_error, &mut self.energy, &mut self.pose_error] {
            v.clear();
        }
        self.saturated.clear();
    }
    /// Bytes of one row of every channel (`dof` joints).
    pub fn row_bytes(dof: usize) -> usize {
        // t, c1, energy; q, qd, tau; the pose; eight 6-wide channels; and the saturation count.
        (3 + 3 * dof + 16 + 8 * 6) * std::mem::size_of::<f64>() + std::mem::size_of::<u32>()
    }
    /// [`Self::reserve`], refused (before anything is allocated) if the record would grow
    /// past [`crate::error::MAX_RECORD_BYTES`], or if the memory cannot be had.
    pub fn try_reserve(&mut self, steps: usize) -> Result<(), crate::error::RunLengthError> {
        use crate::error::RunLengthError;
        let row_bytes = Self::row_bytes(self.dof);
        RunLengthError::check_record(self.len(), steps, row_bytes)?;
        let oom = |_| RunLengthError::OutOfMemory { rows: steps, bytes: steps.saturating_mul(row_bytes) };
        let n = self.dof;
        self.t.try_reserve(steps).map_err(oom)?;
        for (v, w) in [(&mut self.q, n), (&mut self.qd, n), (&mut self.tau, n), (&mut self.object_pose, 16)] {
            v.try_reserve(steps * w).map_err(oom)?;
        }
        for v in [&mut self.object_twist, &mut self.eps, &mut self.eps_ref, &mut self.f1, &mut self.f2, &mut self.y, &mut self.closure_error, &mut self.pose_error] {
            v.try_reserve(steps * 6).map_err(oom)?;
        }
        self.c1.try_reserve(steps).map_err(oom)?;
        self.energy.try_reserve(steps).map_err(oom)?;
        self.saturated.try_reserve(steps).map_err(oom)?;
        Ok(())
    }
    /// Row `k` of a 6-wide channel.
    pub fn row6(channel: &[f64], k: usize) -> &[f64] {
        &channel[6 * k..6 * k + 6]
    }
}
