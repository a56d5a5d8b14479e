//! One velocity-level time step of a generic system with frictional contacts and welds
//! (Stewart–Trinkle / Anitescu–Potra; docs/frictional_plant.md).
//!
//! The system: generalized velocity `v` (n), mass matrix `M` (n × n, symmetric positive
//! definite), and a free velocity `v*` (the velocity after the step without contacts,
//! `v + h M⁻¹(τ − b)`, which the caller forms). Its constraints:
//!
//! - **contacts** `k`: three rows `J_k` (t₁, t₂, n in the contact frame) with an offset `c_k`,
//!   so that the relative velocity at the contact is `u_k = J_k v + c_k`, a gap `φ_k` (> 0 open),
//!   a friction coefficient `μ_k` and a normal law ([`NormalLaw`]);
//! - **welds**: bilateral rows `G` with offsets `g`, held exactly: `G v⁺ + g = 0`.
//!
//! The step solves for the contact impulses `p_k = [p_t; p_n]` and the weld impulses `ν`:
//! `M (v⁺ − v*) = Σ J_kᵀ p_k + Gᵀ ν`. The welds are eliminated first (`S = G M⁻¹ Gᵀ`, which
//! must be nonsingular: [`FrictionalError::WeldsDependent`]), leaving the Delassus operator
//! `W = J P Jᵀ` with `P = M⁻¹ − M⁻¹Gᵀ S⁻¹ G M⁻¹`. Each contact's friction set is the square
//! `|p_t1|, |p_t2| ≤ μ p_n` (the slip rows of [`crate::closed_chain::GraspContact`]), written with
//! its four vertex generators `d_j = (±1, ±1)`, `p_t = Σ_j β_j d_j`, `Σ_j β_j ≤ μ p_n`. The LCP
//! (6 unknowns per contact, `z = [p_n; β; λ]`):
//!
//! - `0 ≤ p_n ⊥ u_n + φ⁺/h ≥ 0` (non-penetration at the end of the step; `φ⁺ = max(φ, 0)`, so
//!   an open contact closes exactly and a penetrated one is never pushed out by velocity);
//! - `0 ≤ β_j ⊥ λ + d_j·u_t ≥ 0` (maximal dissipation: only the generators most opposed to the
//!   slip carry impulse, and `λ` is the slip's size in their measure);
//! - `0 ≤ λ ⊥ μ p_n − Σ_j β_j ≥ 0` (slip only on the pyramid's boundary; stick `u_t = 0`).
//!
//! The result is checked in the same step ([`LCP_TOLERANCE`]) before `v⁺` is formed.
//! Every buffer is sized by [`ContactStepper::new`]; a step allocates nothing.

use super::error::FrictionalError;
use super::lcp::{row_residual, Lemke, Scratch};
use crate::linalg::llt::{dense_scratch, factor_spd, llt_solve_in_place};
use faer::dyn_stack::StackReq;

/// The tolerance of the check of each step's LCP solution: the natural residual
/// ([`row_residual`]) — for every row `|min(z_i, w_i)|`, relative to the largest magnitude
/// `|q_i| + Σ_j |M_ij z_j| + |z_i|` among the rows of its physical quantity (velocities: the
/// non-penetration and maximal-dissipation rows; impulses: the pyramid rows) — must be at most
/// this. The solution is then exact for a problem whose velocity rows differ from the true
/// ones by at most 1e-9 of the problem's velocities and whose pyramid rows by at most 1e-9 of
/// its impulses. A verified solve usually ends at a few 1e-16 (the polish
/// removes what the pivots leave); 1e-9 is far above that and far below any physical effect.
pub const LCP_TOLERANCE: f64 = 1e-9;

/// Penetration left alone by the position projection (m): the rounding of positions of order
/// 1 m is about 1e-16 m, and a projection of such noise would only solve for noise.
pub const PENETRATION_SLOP: f64 = 1e-12;

/// A suction cup pulls only while its gap is at most this (m): beyond it, it has let go.
pub const SUCTION_REACH: f64 = 1e-9;

/// The friction generators `d_j`: the vertices of the square `|x|, |y| ≤ 1`.
pub const GENERATORS: [[f64; 2]; 4] = [[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]];

/// How a contact's normal impulse is set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NormalLaw {
    /// Unilateral: `p_n ≥ 0`, complementary to the gap.
    Unilateral,
    /// A suction cup's pull-off force `F` (N): while closed (gap ≤ [`SUCTION_REACH`]),
    /// `p_n ≥ −F h` complementary to the gap, friction on the preload `μ (p_n + F h)`; open, as
    /// [`NormalLaw::Unilateral`].
    Suction {
        /// Pull-off force (N).
        pull_off: f64,
    },
    /// A force-controlled pad: the normal force is prescribed, `p_n = N h` (the pad follows the
    /// object along its normal), and friction is bounded by `μ N h`.
    Pressed {
        /// The normal force (N).
        force: f64,
    },
}

/// The state of a contact after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactState {
    /// No normal impulse.
    Open,
    /// Pressing, tangential velocity zero.
    Stick,
    /// Pressing and sliding, friction on the pyramid's boundary.
    Slip,
}

/// What a contact carried in the last step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactImpulse {
    /// Normal impulse `p_n` (N·s).
    pub normal: f64,
    /// Friction impulse `[p_t1, p_t2]` (N·s).
    pub friction: [f64; 2],
    /// Relative velocity at the end of the step `[u_t1, u_t2, u_n]` (m/s).
    pub velocity: [f64; 3],
    /// Its state.
    pub state: ContactState,
}

/// What the last solve verified.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SolveReport {
    /// The LCP's rows (6 per contact).
    pub rows: usize,
    /// Lemke pivots.
    pub pivots: usize,
    /// Its componentwise natural residual ([`row_residual`], ≤ [`LCP_TOLERANCE`]).
    pub residual: f64,
    /// The regularisation the active set was found with, relative to the largest diagonal
    /// entry (0: the exact problem; see [`REGULARIZATION`]).
    pub regularization: f64,
    /// Whether the solution needed [`Lemke::polish`] to pass the check.
    pub polished: bool,
    /// The velocity resolution of the check: [`LCP_TOLERANCE`] times the largest magnitude
    /// of the LCP's vector (m/s for contact rows). A contact slips when its slip speed
    /// exceeds it; a relative velocity within it is zero to the check.
    pub speed_floor: f64,
}

/// The stepper and its workspace (see the module notes).
#[derive(Clone, Debug)]
pub struct ContactStepper {
    n: usize,
    max_contacts: usize,
    max_welds: usize,
    mass: Vec<f64>,
    chol: Vec<f64>,
    scratch: Scratch,
    contacts: usize,
    welds: usize,
    jac: Vec<f64>,
    offset: Vec<f64>,
    gap: Vec<f64>,
    mu: Vec<f64>,
    law: Vec<NormalLaw>,
    weld: Vec<f64>,
    weld_offset: Vec<f64>,
    // Workspace.
    y: Vec<f64>,
    s: Vec<f64>,
    s_factor: Vec<f64>,
    t: Vec<f64>,
    delassus: Vec<f64>,
    v0: Vec<f64>,
    u0: Vec<f64>,
    pn_offset: Vec<f64>,
    pc: Vec<f64>,
    m: Vec<f64>,
    q: Vec<f64>,
    lemke: Lemke,
    diag: Vec<f64>,
    impulses: Vec<ContactImpulse>,
    weld_impulse: Vec<f64>,
    // The contacts and weld rows of the last solve (rows added since may differ).
    solved: (usize, usize),
    report: SolveReport,
}

fn finite(what: &'static str, x: &[f64]) -> Result<(), FrictionalError> {
    match x.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(FrictionalError::BadNumber { what, rule: "finite", value }),
        None => Ok(()),
    }
}

/// The regularisations tried, relative to the largest diagonal entry of the LCP's matrix,
/// after the exact problem: the contact LCPs are degenerate (a patch's four corners on one
/// rigid body make the Delassus operator singular, rank 6 for 12 rows; the four generators
/// tie), and on a singular tableau Lemke's pivots may end on a numerical ray or leave a
/// residual of 1e-8. The problem `M + ε 1` is then solved instead, for each ε in turn; its
/// solution is taken if it passes the check against the **unregularised** problem, or else
/// after [`Lemke::polish`] on the unregularised problem has made it exact there (the
/// regularised problem then only served to find the active set). Either way the check is made
/// on the unregularised problem, so no accepted result depends on ε beyond the tolerance.
pub const REGULARIZATION: [f64; 10] = [1e-14, 1e-13, 1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-4];

/// Solve the LCP `(m, q)` of `size` rows (`split`: its first impulse row, see
/// [`row_residual`]) and check it ([`LCP_TOLERANCE`]): Lemke on the exact problem, then on each
/// regularisation of [`REGULARIZATION`] in turn; each solution is checked on the exact problem
/// as it is, and if it fails, after [`Lemke::polish`]. Returns the residual, the
/// regularisation and whether it was polished. `diag` is scratch for the diagonal.
fn solve_checked(lemke: &mut Lemke, m: &mut [f64], q: &[f64], size: usize, split: usize, diag: &mut [f64]) -> Result<(f64, f64, bool), FrictionalError> {
    let scale = (0..size).map(|i| m[i * size + i].abs()).fold(0.0_f64, f64::max);
    for i in 0..size {
        diag[i] = m[i * size + i];
    }
    let mut last = None;
    for eps in std::iter::once(0.0).chain(REGULARIZATION) {
        if eps > 0.0 {
            for i in 0..size {
                m[i * size + i] = diag[i] + eps * scale;
            }
        }
        let outcome = lemke.solve(m, q);
        if eps > 0.0 {
            for i in 0..size {
                m[i * size + i] = diag[i];
            }
        }
        match outcome {
            Ok(()) => {
                let r = row_residual(m, q, lemke.z(), split);
                if r <= LCP_TOLERANCE {
                    return Ok((r, eps, false));
                }
                lemke.polish(m, q);
                let polished = row_residual(m, q, lemke.z(), split);
                if polished <= LCP_TOLERANCE {
                    return Ok((polished, eps, true));
                }
                last = Some(FrictionalError::Unverified { what: "complementarity", residual: r.min(polished), tolerance: LCP_TOLERANCE });
            }
            Err(e @ super::error::LcpError::NotFinite { .. }) => return Err(e.into()),
            Err(e) => last = Some(e.into()),
        }
    }
    // invariant: the loop runs at least once (the exact problem) and sets `last` or returns.
    Err(last.expect("one attempt"))
}

impl ContactStepper {
    /// A stepper for `n` coordinates, at most `max_contacts` contacts and `max_weld_rows`
    /// weld rows; the mass matrix is the identity until [`Self::set_mass`].
    pub fn new(n: usize, max_contacts: usize, max_weld_rows: usize) -> Self {
        let rows = 3 * max_contacts;
        let cols = rows + max_weld_rows;
        let lcp = 6 * max_contacts;
        let mut mass = vec![0.0; n * n];
        for i in 0..n {
            mass[i * n + i] = 1.0;
        }
        let chol = mass.clone();
        let scratch = Scratch::new(StackReq::any_of(&[dense_scratch(n, cols), dense_scratch(max_weld_rows, 1)]));
        ContactStepper {
            n,
            max_contacts,
            max_welds: max_weld_rows,
            mass,
            chol,
            scratch,
            contacts: 0,
            welds: 0,
            jac: vec![0.0; rows * n],
            offset: vec![0.0; rows],
            gap: vec![0.0; max_contacts],
            mu: vec![0.0; max_contacts],
            law: vec![NormalLaw::Unilateral; max_contacts],
            weld: vec![0.0; max_weld_rows * n],
            weld_offset: vec![0.0; max_weld_rows],
            y: vec![0.0; cols * n],
            s: vec![0.0; max_weld_rows * max_weld_rows],
            s_factor: vec![0.0; max_weld_rows * max_weld_rows],
            t: vec![0.0; max_weld_rows.max(n)],
            delassus: vec![0.0; rows * rows],
            v0: vec![0.0; n],
            u0: vec![0.0; rows],
            pn_offset: vec![0.0; max_contacts],
            pc: vec![0.0; rows],
            m: vec![0.0; lcp * lcp],
            q: vec![0.0; lcp],
            lemke: Lemke::new(lcp),
            diag: vec![0.0; lcp],
            impulses: vec![ContactImpulse { normal: 0.0, friction: [0.0; 2], velocity: [0.0; 3], state: ContactState::Open }; max_contacts],
            weld_impulse: vec![0.0; max_weld_rows],
            solved: (0, 0),
            report: SolveReport::default(),
        }
    }

    /// The number of coordinates.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// Set the mass matrix (row-major `n × n`, symmetric positive definite) and factor it
    /// (the crate's Cholesky: a pivot counts as zero unless `L_kk² > 1e-12 |M_kk|`).
    pub fn set_mass(&mut self, mass: &[f64]) -> Result<(), FrictionalError> {
        let n = self.n;
        if mass.len() != n * n {
            return Err(FrictionalError::Capacity { what: "mass matrix entries", requested: mass.len(), capacity: n * n });
        }
        finite("mass matrix entry", mass)?;
        self.mass.copy_from_slice(mass);
        factor_spd(&self.mass, &mut self.chol, n, &mut self.scratch.mem).map_err(|index| FrictionalError::MassNotSpd { index, pivot: self.chol[index * n + index] })
    }

    /// `x ← M⁻¹ x` with the factor of [`Self::set_mass`] (`n` entries).
    pub fn solve_mass(&mut self, x: &mut [f64]) -> Result<(), FrictionalError> {
        if x.len() != self.n {
            return Err(FrictionalError::Capacity { what: "velocity entries", requested: x.len(), capacity: self.n });
        }
        llt_solve_in_place(&self.chol, self.n, x, &mut self.scratch.mem);
        Ok(())
    }

    /// Remove every contact and weld row.
    pub fn clear(&mut self) {
        self.contacts = 0;
        self.welds = 0;
    }

    /// The contacts added since [`Self::clear`].
    pub fn contacts(&self) -> usize {
        self.contacts
    }

    /// Add a contact: its rows `[t₁; t₂; n]` (`3 n` numbers, row-major), offsets `c`, gap `φ`,
    /// friction `μ` and normal law. Returns its index.
    pub fn add_contact(&mut self, rows: &[f64], offset: [f64; 3], gap: f64, mu: f64, law: NormalLaw) -> Result<usize, FrictionalError> {
        let n = self.n;
        if self.contacts >= self.max_contacts {
            return Err(FrictionalError::Capacity { what: "contacts", requested: self.contacts + 1, capacity: self.max_contacts });
        }
        if rows.len() != 3 * n {
            return Err(FrictionalError::Capacity { what: "contact row entries", requested: rows.len(), capacity: 3 * n });
        }
        finite("contact Jacobian entry", rows)?;
        finite("contact velocity offset", &offset)?;
        finite("contact gap", &[gap])?;
        if !(mu >= 0.0) || !mu.is_finite() {
            return Err(FrictionalError::BadNumber { what: "friction coefficient", rule: "finite and ≥ 0", value: mu });
        }
        match law {
            NormalLaw::Unilateral => {}
            NormalLaw::Suction { pull_off: f } | NormalLaw::Pressed { force: f } => {
                if !(f >= 0.0) || !f.is_finite() {
                    return Err(FrictionalError::BadNumber { what: "contact force", rule: "finite and ≥ 0", value: f });
                }
            }
        }
        let k = self.contacts;
        self.jac[3 * k * n..3 * (k + 1) * n].copy_from_slice(rows);
        self.offset[3 * k..3 * k + 3].copy_from_slice(&offset);
        self.gap[k] = gap;
        self.mu[k] = mu;
        self.law[k] = law;
        self.contacts += 1;
        Ok(k)
    }

    /// Add a weld row `g·v + c = 0` (`n` numbers). Returns its index.
    pub fn add_weld_row(&mut self, row: &[f64], offset: f64) -> Result<usize, FrictionalError> {
        let n = self.n;
        if self.welds >= self.max_welds {
            return Err(FrictionalError::Capacity { what: "weld rows", requested: self.welds + 1, capacity: self.max_welds });
        }
        if row.len() != n {
            return Err(FrictionalError::Capacity { what: "weld row entries", requested: row.len(), capacity: n });
        }
        finite("weld row entry", row)?;
        finite("weld velocity offset", &[offset])?;
        let i = self.welds;
        self.weld[i * n..(i + 1) * n].copy_from_slice(row);
        self.weld_offset[i] = offset;
        self.welds += 1;
        Ok(i)
    }

    /// The contacts' impulses and velocities of the last solve.
    pub fn impulses(&self) -> &[ContactImpulse] {
        &self.impulses[..self.solved.0]
    }

    /// The contacts' gaps `φ` as added (m, > 0 open).
    pub fn gaps(&self) -> &[f64] {
        &self.gap[..self.contacts]
    }

    /// The weld rows' impulses `ν` of the last solve.
    pub fn weld_impulses(&self) -> &[f64] {
        &self.weld_impulse[..self.solved.1]
    }

    /// What the last solve verified.
    pub fn report(&self) -> SolveReport {
        self.report
    }

    /// The LCP solver (its pivot limit may be set).
    pub fn lemke_mut(&mut self) -> &mut Lemke {
        &mut self.lemke
    }

    /// Columns `M⁻¹ Jᵀ` (contacts) and `M⁻¹ Gᵀ` (welds) into `y` (column c at `y[c n..]`), then
    /// eliminate the welds: `S = G M⁻¹ Gᵀ` factored, the contact columns made `P Jᵀ`, and
    /// `v0 = v* − M⁻¹Gᵀ S⁻¹ (G v* + g)`.
    fn eliminate(&mut self, v_free: Option<&[f64]>) -> Result<(), FrictionalError> {
        let n = self.n;
        let (nc, nw) = (3 * self.contacts, self.welds);
        self.y[..nc * n].copy_from_slice(&self.jac[..nc * n]);
        self.y[nc * n..(nc + nw) * n].copy_from_slice(&self.weld[..nw * n]);
        if nc + nw > 0 {
            llt_solve_in_place(&self.chol, n, &mut self.y[..(nc + nw) * n], &mut self.scratch.mem);
        }
        match v_free {
            Some(v) => self.v0[..n].copy_from_slice(v),
            None => self.v0[..n].fill(0.0),
        }
        if nw == 0 {
            return Ok(());
        }
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        for i in 0..nw {
            for j in 0..nw {
                self.s[i * nw + j] = dot(&self.weld[i * n..(i + 1) * n], &self.y[(nc + j) * n..(nc + j + 1) * n]);
            }
        }
        factor_spd(&self.s[..nw * nw], &mut self.s_factor[..nw * nw], nw, &mut self.scratch.mem)
            .map_err(|index| FrictionalError::WeldsDependent { index, pivot: self.s_factor[index * nw + index] })?;
        // v0 = v* − Y_G S⁻¹ (G v* + g).
        if let Some(v) = v_free {
            for i in 0..nw {
                self.t[i] = dot(&self.weld[i * n..(i + 1) * n], v) + self.weld_offset[i];
            }
            llt_solve_in_place(&self.s_factor[..nw * nw], nw, &mut self.t[..nw], &mut self.scratch.mem);
            for i in 0..nw {
                let a = self.t[i];
                for r in 0..n {
                    self.v0[r] -= self.y[(nc + i) * n + r] * a;
                }
            }
        }
        // Each contact column y_c ← y_c − Y_G S⁻¹ (G y_c).
        for c in 0..nc {
            for i in 0..nw {
                self.t[i] = dot(&self.weld[i * n..(i + 1) * n], &self.y[c * n..(c + 1) * n]);
            }
            llt_solve_in_place(&self.s_factor[..nw * nw], nw, &mut self.t[..nw], &mut self.scratch.mem);
            for i in 0..nw {
                let a = self.t[i];
                for r in 0..n {
                    self.y[c * n + r] -= self.y[(nc + i) * n + r] * a;
                }
            }
        }
        Ok(())
    }

    /// One step of length `h` from the free velocity `v_free`: the impulses, checked, and the
    /// velocity after the step into `v_out`. On an error `v_out` is untouched.
    pub fn solve(&mut self, h: f64, v_free: &[f64], v_out: &mut [f64]) -> Result<SolveReport, FrictionalError> {
        let n = self.n;
        if !(h > 0.0) || !h.is_finite() {
            return Err(FrictionalError::BadNumber { what: "time step", rule: "finite and > 0", value: h });
        }
        if v_free.len() != n || v_out.len() != n {
            return Err(FrictionalError::Capacity { what: "velocity entries", requested: v_free.len().max(v_out.len()), capacity: n });
        }
        finite("free velocity", v_free)?;
        self.eliminate(Some(v_free))?;
        let k = self.contacts;
        let nc = 3 * k;
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        for r in 0..nc {
            self.u0[r] = dot(&self.jac[r * n..(r + 1) * n], &self.v0[..n]) + self.offset[r];
            for c in 0..nc {
                self.delassus[r * nc + c] = dot(&self.jac[r * n..(r + 1) * n], &self.y[c * n..(c + 1) * n]);
            }
        }
        // The normal impulse is p_n = p'_n + a h; friction is bounded by μ (p'_n + b h).
        for i in 0..k {
            self.pn_offset[i] = match self.law[i] {
                NormalLaw::Suction { pull_off } if self.gap[i] <= SUCTION_REACH => -pull_off * h,
                NormalLaw::Pressed { force } => force * h,
                _ => 0.0,
            };
        }
        let size = 6 * k;
        let (m, q) = (&mut self.m[..size * size], &mut self.q[..size]);
        m.fill(0.0);
        let w = &self.delassus;
        // q̃_r = u0_r + Σ_l W_{r, n_l} a_l h.
        for r in 0..nc {
            self.pc[r] = self.u0[r] + (0..k).map(|l| w[r * nc + 3 * l + 2] * self.pn_offset[l]).sum::<f64>();
        }
        let pn = |i: usize| i;
        let beta = |i: usize, j: usize| k + 4 * i + j;
        let lam = |i: usize| 5 * k + i;
        for i in 0..k {
            let ni = 3 * i + 2;
            if let NormalLaw::Pressed { .. } = self.law[i] {
                m[pn(i) * size + pn(i)] = 1.0;
                q[pn(i)] = 0.0;
            } else {
                for l in 0..k {
                    m[pn(i) * size + pn(l)] = w[ni * nc + 3 * l + 2];
                    for (j, d) in GENERATORS.iter().enumerate() {
                        m[pn(i) * size + beta(l, j)] = w[ni * nc + 3 * l] * d[0] + w[ni * nc + 3 * l + 1] * d[1];
                    }
                }
                q[pn(i)] = self.pc[ni] + self.gap[i].max(0.0) / h;
            }
            for (j, d) in GENERATORS.iter().enumerate() {
                let row = beta(i, j) * size;
                let (t1, t2) = (3 * i, 3 * i + 1);
                for l in 0..k {
                    m[row + pn(l)] = d[0] * w[t1 * nc + 3 * l + 2] + d[1] * w[t2 * nc + 3 * l + 2];
                    for (jj, e) in GENERATORS.iter().enumerate() {
                        m[row + beta(l, jj)] = d[0] * (w[t1 * nc + 3 * l] * e[0] + w[t1 * nc + 3 * l + 1] * e[1])
                            + d[1] * (w[t2 * nc + 3 * l] * e[0] + w[t2 * nc + 3 * l + 1] * e[1]);
                    }
                }
                m[row + lam(i)] = 1.0;
                q[beta(i, j)] = d[0] * self.pc[t1] + d[1] * self.pc[t2];
            }
            let row = lam(i) * size;
            m[row + pn(i)] = self.mu[i];
            for j in 0..4 {
                m[row + beta(i, j)] = -1.0;
            }
            let cap_offset = match self.law[i] {
                NormalLaw::Pressed { force } => force * h,
                _ => 0.0,
            };
            q[lam(i)] = self.mu[i] * cap_offset;
        }
        let (residual, regularization, polished) = solve_checked(&mut self.lemke, m, q, size, 5 * k, &mut self.diag)?;
        let z = self.lemke.z();
        // A contact slips when its λ (the slip speed in the generators' measure) is above the
        // check's tolerance of the problem's velocities.
        let slip_floor = LCP_TOLERANCE * q.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
        // Contact impulses in their rows, then v⁺ = v0 + P Jᵀ p.
        for i in 0..k {
            // The pyramid holds to the check's tolerance; its rounding is cleared by scaling the
            // weights onto the cap, so that a contact with no cap carries no friction.
            let cap = self.mu[i] * (z[pn(i)] + if let NormalLaw::Pressed { force } = self.law[i] { force * h } else { 0.0 });
            let sum: f64 = (0..4).map(|j| z[beta(i, j)]).sum();
            let shrink = if sum > cap { if cap > 0.0 { cap / sum } else { 0.0 } } else { 1.0 };
            let mut ft = [0.0; 2];
            for (j, d) in GENERATORS.iter().enumerate() {
                ft[0] += shrink * z[beta(i, j)] * d[0];
                ft[1] += shrink * z[beta(i, j)] * d[1];
            }
            let normal = if let NormalLaw::Pressed { .. } = self.law[i] { self.pn_offset[i] } else { z[pn(i)] + self.pn_offset[i] };
            self.pc[3 * i] = ft[0];
            self.pc[3 * i + 1] = ft[1];
            self.pc[3 * i + 2] = normal;
        }
        for r in 0..n {
            self.t[r] = self.v0[r] + (0..nc).map(|c| self.y[c * n + r] * self.pc[c]).sum::<f64>();
        }
        for i in 0..k {
            let mut u = [0.0; 3];
            for (c, uc) in u.iter_mut().enumerate() {
                *uc = dot(&self.jac[(3 * i + c) * n..(3 * i + c + 1) * n], &self.t[..n]) + self.offset[3 * i + c];
            }
            let (normal, friction) = (self.pc[3 * i + 2], [self.pc[3 * i], self.pc[3 * i + 1]]);
            let state = if normal == 0.0 && friction == [0.0, 0.0] {
                ContactState::Open
            } else if z[lam(i)] > slip_floor {
                ContactState::Slip
            } else {
                ContactState::Stick
            };
            self.impulses[i] = ContactImpulse { normal, friction, velocity: u, state };
        }
        // Weld impulses, from M (v⁺ − v*) = Jᵀp + Gᵀν: with r = v⁺ − v* − M⁻¹Jᵀp = M⁻¹Gᵀν,
        // G r = S ν.
        let nw = self.welds;
        if nw > 0 {
            for c in 0..n {
                self.v0[c] = (0..nc).map(|row| self.jac[row * n + c] * self.pc[row]).sum::<f64>();
            }
            llt_solve_in_place(&self.chol, n, &mut self.v0[..n], &mut self.scratch.mem);
            for c in 0..n {
                self.v0[c] = self.t[c] - v_free[c] - self.v0[c];
            }
            for i in 0..nw {
                self.weld_impulse[i] = dot(&self.weld[i * n..(i + 1) * n], &self.v0[..n]);
            }
            llt_solve_in_place(&self.s_factor[..nw * nw], nw, &mut self.weld_impulse[..nw], &mut self.scratch.mem);
        }
        v_out.copy_from_slice(&self.t[..n]);
        self.solved = (k, nw);
        self.report = SolveReport { rows: size, pivots: self.lemke.pivots(), residual, regularization, polished, speed_floor: slip_floor };
        Ok(self.report)
    }

    /// The position correction of the contacts that penetrate: the smallest displacement `δ`
    /// in the metric of `M` (welds held, `G δ = 0`) with `φ_k + n_k·δ ≥ 0` for every
    /// non-pressed contact, from the current rows and gaps (an LCP on the normal block of the
    /// Delassus operator). Into `delta`; `false` (and `δ = 0`) when no contact penetrates by
    /// more than [`PENETRATION_SLOP`].
    /// Velocities are not touched: the correction adds no kinetic energy.
    pub fn projection(&mut self, delta: &mut [f64]) -> Result<bool, FrictionalError> {
        let n = self.n;
        if delta.len() != n {
            return Err(FrictionalError::Capacity { what: "displacement entries", requested: delta.len(), capacity: n });
        }
        delta.fill(0.0);
        let k = self.contacts;
        let penetrates = (0..k).any(|i| self.gap[i] < -PENETRATION_SLOP && !matches!(self.law[i], NormalLaw::Pressed { .. }));
        if !penetrates {
            return Ok(false);
        }
        self.eliminate(None)?;
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let (m, q) = (&mut self.m[..k * k], &mut self.q[..k]);
        for i in 0..k {
            let ni = 3 * i + 2;
            let pressed = matches!(self.law[i], NormalLaw::Pressed { .. });
            for l in 0..k {
                m[i * k + l] = if pressed { if i == l { 1.0 } else { 0.0 } } else { dot(&self.jac[ni * n..(ni + 1) * n], &self.y[(3 * l + 2) * n..(3 * l + 3) * n]) };
            }
            q[i] = if pressed { 0.0 } else { self.gap[i] };
        }
        solve_checked(&mut self.lemke, m, q, k, k, &mut self.diag)?;
        let z = self.lemke.z();
        for r in 0..n {
            delta[r] = (0..k).map(|l| self.y[(3 * l + 2) * n + r] * z[l]).sum::<f64>();
        }
        Ok(true)
    }

    /// The position correction that also closes the welds' position errors: the smallest
    /// displacement `δ` in the metric of `M` with `G δ + e = 0` (`e` each weld row's offset,
    /// read here as its position error: the held anchors of a sticking grasp, and 0 for a weld
    /// held as it is) and `φ_k + n_k·δ ≥ 0` for every non-pressed contact. With `δ₀ =
    /// −M⁻¹Gᵀ S⁻¹ e`, the contacts that `δ₀` leaves deeper than [`PENETRATION_SLOP`] are
    /// pushed out by an LCP on the normal block of the Delassus operator (the welds held), as
    /// in [`Self::projection`]. Into `delta`; velocities are not touched. One linearised
    /// (Gauss–Newton) step: the caller rebuilds the rows at the moved positions and repeats
    /// until the errors are within its tolerance.
    pub fn projection_welded(&mut self, delta: &mut [f64]) -> Result<(), FrictionalError> {
        let n = self.n;
        if delta.len() != n {
            return Err(FrictionalError::Capacity { what: "displacement entries", requested: delta.len(), capacity: n });
        }
        delta.fill(0.0);
        // v0 = −Y_G S⁻¹ e (the free "velocity" zero).
        self.eliminate(Some(delta))?;
        let k = self.contacts;
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let mut penetrates = false;
        for i in 0..k {
            let ni = 3 * i + 2;
            self.pc[i] = self.gap[i] + dot(&self.jac[ni * n..(ni + 1) * n], &self.v0[..n]);
            penetrates |= self.pc[i] < -PENETRATION_SLOP && !matches!(self.law[i], NormalLaw::Pressed { .. });
        }
        delta.copy_from_slice(&self.v0[..n]);
        if !penetrates {
            return Ok(());
        }
        let (m, q) = (&mut self.m[..k * k], &mut self.q[..k]);
        for i in 0..k {
            let ni = 3 * i + 2;
            let pressed = matches!(self.law[i], NormalLaw::Pressed { .. });
            for l in 0..k {
                m[i * k + l] = if pressed { if i == l { 1.0 } else { 0.0 } } else { dot(&self.jac[ni * n..(ni + 1) * n], &self.y[(3 * l + 2) * n..(3 * l + 3) * n]) };
            }
            q[i] = if pressed { 0.0 } else { self.pc[i] };
        }
        solve_checked(&mut self.lemke, m, q, k, k, &mut self.diag)?;
        let z = self.lemke.z();
        for r in 0..n {
            delta[r] += (0..k).map(|l| self.y[(3 * l + 2) * n + r] * z[l]).sum::<f64>();
        }
        Ok(())
    }
}
