//! A small dense convex quadratic program, solved by the dual active-set method of Goldfarb and
//! Idnani ("A numerically stable dual method for solving strictly convex quadratic programs",
//! Mathematical Programming 27, 1983), warm-started from the previous solve's active set.
//!
//! The program is
//!
//! ```text
//! minimise   ½ xᵀ H x + gᵀ x
//! subject to a_iᵀ x ≤ b_i,   i = 1 … m
//! ```
//!
//! with `H` symmetric positive definite (strictly convex: a caller whose objective is linear adds
//! a small regularisation, see `control::internal_force`) and at most `N − 1` variables for a
//! workspace [`Qp<N>`] ([`MAX_VARS`] − 1 by default).
//! Each row is scaled to `‖a_i‖ = 1` when it is pushed, so that the tolerances and the
//! violations are distances in the variables' units.
//!
//! # The method
//!
//! The dual method starts at the unconstrained minimiser `x = −H⁻¹ g`, which is dual feasible
//! (no active row, no multiplier), and adds one violated row at a time, keeping the
//! multipliers non-negative: a step along the new row's direction in the null space of the
//! active rows (`z`) reaches its boundary (a full step, the row joins the active set), or a
//! multiplier of an active row reaches zero first (a partial step, that row leaves). The
//! active rows' normals are kept in the factorisation `J = L⁻ᵀ Q` with `H = L Lᵀ` and the upper
//! triangle `R` of `Q`'s QR of `J⁻¹ N`, updated by Givens rotations on each addition and
//! deletion, as in the paper. It ends when no row is violated (optimal), or when a violated
//! row can neither be reached nor be made reachable by dropping rows (`z = 0` and no
//! multiplier to trade): then the program is infeasible.
//!
//! # Warm start
//!
//! Any violated row may be the next to add; the solver first adds, among the rows of the
//! previous solve's active set (by index), the most violated one, and only when none of them is
//! violated picks the most violated row of all. In a control loop the rows are built in the
//! same order at every step and the active set changes rarely, so the solve adds the right rows
//! at once and no partial step (deletion) is needed; the result is the same optimum as a cold
//! start (the program's minimiser is unique).
//!
//! # Infeasible programs
//!
//! When the rows cannot all hold, [`Qp::solve`] returns [`QpStatus::Infeasible`] with the
//! least-violating point: a first program in `(x, s)` minimises the largest violation `s ≥ 0`
//! of the scaled rows, `a_iᵀ x − s ≤ b_i`, with objective `½ s² + ½ δ ‖x‖²`
//! (`δ =` [`PHASE1_REGULARISATION`], so that it is strictly convex); a second one then minimises
//! the caller's objective over the rows relaxed by that `s`. The reported violation is the
//! largest `a_iᵀ x − b_i` (scaled rows) at the returned point.
//!
//! Everything lives in the [`Qp`] workspace, sized at construction: solving allocates nothing.

/// Most variables of a program (one is kept for the slack of the least-violation program).
pub const MAX_VARS: usize = 8;

/// The weight `δ` of `½ δ ‖x‖²` in the least-violation program.
pub const PHASE1_REGULARISATION: f64 = 1e-10;

/// A row is violated when `a_iᵀ x − b_i` exceeds `FEASIBILITY_TOL · (1 + |b_i|)` (scaled rows).
pub const FEASIBILITY_TOL: f64 = 1e-11;

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QpStatus {
    /// Every row holds: `x` is the minimiser.
    Optimal,
    /// The rows cannot all hold: `x` minimises the objective over the rows relaxed by the least
    /// achievable largest violation, `violation` (the scaled rows' units).
    Infeasible {
        /// The largest `a_iᵀ x − b_i` of the scaled rows at `x`.
        violation: f64,
    },
    /// `H` is not (numerically) positive definite.
    NotConvex,
}

/// Why a row could not be pushed or the objective set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum QpSizeError {
    /// More rows than the workspace holds.
    #[error("the program holds at most {max} rows")]
    TooManyRows {
        /// The workspace's capacity.
        max: usize,
    },
    /// More variables than the workspace's `N` − 1 ([`MAX_VARS`] − 1 by default), or a row of
    /// another length than the program's.
    #[error("the program has {n} variables; at most {max} are allowed, and every row must have that many")]
    Variables {
        /// Variables asked for.
        n: usize,
        /// The workspace's `N` − 1.
        max: usize,
    },
    /// A warm start of more than `N` rows (the workspace's [`Qp`] size), a repeated row or a row past the
    /// workspace's capacity.
    #[error("a warm start holds at most {max} distinct rows of the workspace, got {len}")]
    WarmStart {
        /// Rows given.
        len: usize,
        /// The workspace's `N`.
        max: usize,
    },
}

type Vn<const N: usize> = [f64; N];
type Mn<const N: usize> = [[f64; N]; N];

/// One program and the solver's workspace (see the module notes). Fill the objective with
/// [`Self::reset`] / [`Self::h_mut`] / [`Self::g_mut`], push the rows with [`Self::push_row`],
/// then [`Self::solve`]. Allocation-free after [`Self::new`]. `N` bounds the variables (`N − 1`
/// of a program, one kept for the least-violation slack); the default, [`MAX_VARS`], is the
/// two-grasp programs' size.
#[derive(Clone, Debug)]
pub struct Qp<const N: usize = MAX_VARS> {
    n: usize,
    h: Mn<N>,
    g: Vn<N>,
    a: Vec<Vn<N>>,
    b: Vec<f64>,
    /// The norm each pushed row was divided by.
    scale: Vec<f64>,
    m: usize,
    max_rows: usize,
    x: Vn<N>,
    /// Multipliers of the scaled rows (0 for inactive rows).
    u_row: Vec<f64>,
    /// The active rows of the last solve, in the order they were added, and their count.
    active: Vec<usize>,
    n_active: usize,
    prev: Vec<usize>,
    n_prev: usize,
    iterations: usize,
    // Working storage of the dual method.
    j: Mn<N>,
    r: Mn<N>,
    u: Vec<f64>,
    is_active: Vec<bool>,
    // The least-violation program (n + 1 variables, m + 1 rows) and a saved copy of the
    // caller's objective and bounds.
    h_save: Mn<N>,
    g_save: Vn<N>,
    b_save: Vec<f64>,
}

impl Qp {
    /// A workspace for programs of up to `max_rows` rows and [`MAX_VARS`] − 1 variables.
    pub fn new(max_rows: usize) -> Self {
        Self::with_rows(max_rows)
    }
}

impl<const N: usize> Qp<N> {
    /// A workspace for programs of up to `max_rows` rows and `N − 1` variables (`N` =
    /// [`MAX_VARS`] for [`Qp::new`]; the programs of more than two grasps use a wider one).
    pub fn with_rows(max_rows: usize) -> Self {
        let rows = max_rows + 1;
        Qp {
            n: 0,
            h: [[0.0; N]; N],
            g: [0.0; N],
            a: vec![[0.0; N]; rows],
            b: vec![0.0; rows],
            scale: vec![1.0; rows],
            m: 0,
            max_rows,
            x: [0.0; N],
            u_row: vec![0.0; rows],
            active: vec![0; N],
            n_active: 0,
            prev: vec![0; N],
            n_prev: 0,
            iterations: 0,
            j: [[0.0; N]; N],
            r: [[0.0; N]; N],
            u: vec![0.0; N + 1],
            is_active: vec![false; rows],
            h_save: [[0.0; N]; N],
            g_save: [0.0; N],
            b_save: vec![0.0; rows],
        }
    }

    /// Start a new program of `n` variables (at most `N` − 1): `H = 0`, `g = 0`, no
    /// rows. The previous solve's active set is kept for the warm start.
    pub fn reset(&mut self, n: usize) -> Result<(), QpSizeError> {
        if n == 0 || n >= N {
            return Err(QpSizeError::Variables { n, max: N - 1 });
        }
        if n != self.n {
            self.n_prev = 0;
        }
        self.n = n;
        self.h = [[0.0; N]; N];
        self.g = [0.0; N];
        self.m = 0;
        Ok(())
    }

    /// Variables of the current program.
    pub fn vars(&self) -> usize {
        self.n
    }
    /// Rows of the current program.
    pub fn rows(&self) -> usize {
        self.m
    }
    /// The Hessian `H` (row-major, the leading `n × n` block is used; keep it symmetric).
    pub fn h_mut(&mut self) -> &mut [[f64; N]; N] {
        &mut self.h
    }
    /// The linear term `g` (the leading `n` entries are used).
    pub fn g_mut(&mut self) -> &mut [f64; N] {
        &mut self.g
    }

    /// Add the row `aᵀ x ≤ b` (`a` of length `n`). A zero row `0 ≤ b` is kept as it is.
    pub fn push_row(&mut self, a: &[f64], b: f64) -> Result<(), QpSizeError> {
        if a.len() != self.n {
            return Err(QpSizeError::Variables { n: a.len(), max: N - 1 });
        }
        if self.m >= self.max_rows {
            return Err(QpSizeError::TooManyRows { max: self.max_rows });
        }
        let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        let s = if norm > 0.0 { 1.0 / norm } else { 1.0 };
        let row = &mut self.a[self.m];
        *row = [0.0; N];
        for (r, v) in row.iter_mut().zip(a) {
            *r = v * s;
        }
        self.b[self.m] = b * s;
        self.scale[self.m] = s;
        self.m += 1;
        Ok(())
    }

    /// The solution of the last [`Self::solve`] (length `n`).
    pub fn x(&self) -> &[f64] {
        &self.x[..self.n]
    }
    /// The multiplier of row `i` (for the row as pushed, unscaled) at the last solve: `H x + g +
    /// Σ u_i a_i = 0`, `u_i ≥ 0`, `u_i (a_iᵀ x − b_i) = 0` at an optimum.
    pub fn multiplier(&self, i: usize) -> f64 {
        self.u_row[i] * self.scale[i]
    }
    /// The rows active at the last solve's end, in the order they were added.
    pub fn active(&self) -> &[usize] {
        &self.active[..self.n_active]
    }
    /// Dual iterations (additions and deletions) of the last solve.
    pub fn iterations(&self) -> usize {
        self.iterations
    }
    /// Set the warm start to `rows`, as [`Self::active`] returned them (a saved run's): the
    /// next solve tries them first, as it would after the solve that ended with them. At most
    /// `N` distinct rows, each below the workspace's capacity; else
    /// [`QpSizeError::WarmStart`], and the warm start is unchanged.
    pub fn set_warm_start(&mut self, rows: &[usize]) -> Result<(), QpSizeError> {
        let bad = rows.len() > N || rows.iter().any(|&i| i > self.max_rows) || rows.iter().enumerate().any(|(k, i)| rows[..k].contains(i));
        if bad {
            return Err(QpSizeError::WarmStart { len: rows.len(), max: N });
        }
        self.active[..rows.len()].copy_from_slice(rows);
        self.n_active = rows.len();
        Ok(())
    }
    /// Forget the warm start.
    pub fn cold(&mut self) {
        self.n_prev = 0;
    }
    /// The largest violation `a_iᵀ x − b_i` of the scaled rows at `x` (≤ 0 when all hold; −∞
    /// without rows).
    pub fn violation_at(&self, x: &[f64]) -> f64 {
        (0..self.m).map(|i| dot(&self.a[i], x) - self.b[i]).fold(f64::NEG_INFINITY, f64::max)
    }

    /// Solve the program (see the module notes). Allocates nothing.
    pub fn solve(&mut self) -> QpStatus {
        let n = self.n;
        if n == 0 {
            return QpStatus::NotConvex;
        }
        self.n_prev = self.n_active.min(N);
        self.prev[..self.n_prev].copy_from_slice(&self.active[..self.n_prev]);
        match self.dual(n, self.m) {
            Some(true) => QpStatus::Optimal,
            None => QpStatus::NotConvex,
            Some(false) => self.least_violation(),
        }
    }

    /// The two programs of an infeasible solve (module notes).
    fn least_violation(&mut self) -> QpStatus {
        let (n, m) = (self.n, self.m);
        let iterations = self.iterations;
        self.h_save = self.h;
        self.g_save = self.g;
        self.b_save[..m].copy_from_slice(&self.b[..m]);
        // Phase 1 in (x, s): ½ s² + ½ δ ‖x‖², rows a_iᵀ x − s ≤ b_i and −s ≤ 0.
        self.h = [[0.0; N]; N];
        self.g = [0.0; N];
        for k in 0..n {
            self.h[k][k] = PHASE1_REGULARISATION;
        }
        self.h[n][n] = 1.0;
        for i in 0..m {
            self.a[i][n] = -1.0;
        }
        self.a[m] = [0.0; N];
        self.a[m][n] = -1.0;
        self.b[m] = 0.0;
        self.n_prev = 0;
        let phase1 = self.dual(n + 1, m + 1);
        let s = self.x[n].max(0.0);
        for i in 0..=m {
            self.a[i][n] = 0.0;
        }
        self.h = self.h_save;
        self.g = self.g_save;
        let total = iterations + self.iterations;
        if phase1 != Some(true) {
            self.iterations = total;
            return QpStatus::NotConvex;
        }
        // Phase 2: the caller's objective over the rows relaxed by s (and a hair, so that the
        // phase-1 point is strictly inside).
        let relax = s * (1.0 + 1e-9) + FEASIBILITY_TOL;
        for i in 0..m {
            self.b[i] = self.b_save[i] + relax;
        }
        self.n_prev = 0;
        let phase2 = self.dual(n, m);
        self.b[..m].copy_from_slice(&self.b_save[..m]);
        self.iterations += total;
        if phase2.is_none() {
            return QpStatus::NotConvex;
        }
        let violation = self.violation_at(&self.x[..n]);
        QpStatus::Infeasible { violation }
    }

    /// The dual method on the leading `n` variables and `m` rows. `Some(true)`: optimal;
    /// `Some(false)`: infeasible; `None`: H not positive definite.
    fn dual(&mut self, n: usize, m: usize) -> Option<bool> {
        self.iterations = 0;
        // H = L Lᵀ; J = L⁻ᵀ.
        let mut l: Mn<N> = [[0.0; N]; N];
        for i in 0..n {
            for k in 0..=i {
                let mut s = self.h[i][k];
                for p in 0..k {
                    s -= l[i][p] * l[k][p];
                }
                if i == k {
                    if !(s > 0.0) || !s.is_finite() {
                        return None;
                    }
                    l[i][i] = s.sqrt();
                } else {
                    l[i][k] = s / l[k][k];
                }
            }
        }
        // Linv = L⁻¹ (lower), J = Linvᵀ.
        let mut linv: Mn<N> = [[0.0; N]; N];
        for c in 0..n {
            for i in c..n {
                let mut s = if i == c { 1.0 } else { 0.0 };
                for p in c..i {
                    s -= l[i][p] * linv[p][c];
                }
                linv[i][c] = s / l[i][i];
            }
        }
        self.j = [[0.0; N]; N];
        for i in 0..n {
            for c in 0..n {
                self.j[i][c] = linv[c][i];
            }
        }
        // x = −H⁻¹ g = −J Jᵀ g.
        let mut jtg = [0.0; N];
        for c in 0..n {
            jtg[c] = (0..n).map(|i| self.j[i][c] * self.g[i]).sum();
        }
        for i in 0..n {
            self.x[i] = -(0..n).map(|c| self.j[i][c] * jtg[c]).sum::<f64>();
        }
        for k in n..N {
            self.x[k] = 0.0;
        }
        self.r = [[0.0; N]; N];
        self.u.fill(0.0);
        self.is_active[..m].fill(false);
        self.u_row[..m].fill(0.0);
        let mut iq = 0usize;
        let mut r_norm = 1.0f64;
        let max_iter = 10 * (m + n) + 20;
        let tol = |b: f64| FEASIBILITY_TOL * (1.0 + b.abs());
        loop {
            // Step 1: the row to add (warm start: the previous active rows first).
            let mut p = usize::MAX;
            let mut worst = 0.0;
            for k in 0..self.n_prev {
                let i = self.prev[k];
                if i < m && !self.is_active[i] {
                    let v = dot(&self.a[i][..n], &self.x[..n]) - self.b[i];
                    if v > tol(self.b[i]) && v > worst {
                        worst = v;
                        p = i;
                    }
                }
            }
            if p == usize::MAX {
                for i in 0..m {
                    if self.is_active[i] {
                        continue;
                    }
                    let v = dot(&self.a[i][..n], &self.x[..n]) - self.b[i];
                    if v > tol(self.b[i]) && v > worst {
                        worst = v;
                        p = i;
                    }
                }
            }
            if p == usize::MAX {
                self.finish(iq, m);
                return Some(true);
            }
            // n_p = −a_p (the row as n_pᵀ x ≥ −b_p); slack s_p = b_p − a_pᵀ x < 0.
            let mut np = [0.0; N];
            for k in 0..n {
                np[k] = -self.a[p][k];
            }
            self.u[iq] = 0.0;
            // Step 2: add p, possibly after partial steps that drop rows.
            loop {
                self.iterations += 1;
                if self.iterations > max_iter {
                    self.finish(iq, m);
                    return Some(false);
                }
                let sp = self.b[p] - dot(&self.a[p][..n], &self.x[..n]);
                // d = Jᵀ n_p, z = J₂ d₂, r = R⁻¹ d₁.
                let mut d = [0.0; N];
                for c in 0..n {
                    d[c] = (0..n).map(|i| self.j[i][c] * np[i]).sum();
                }
                let mut z = [0.0; N];
                for i in 0..n {
                    z[i] = (iq..n).map(|c| self.j[i][c] * d[c]).sum();
                }
                let mut rr = [0.0; N];
                for i in (0..iq).rev() {
                    let mut s = d[i];
                    for c in i + 1..iq {
                        s -= self.r[i][c] * rr[c];
                    }
                    rr[i] = s / self.r[i][i];
                }
                // Partial step length t1 (a multiplier reaches 0) and full step t2.
                let mut t1 = f64::INFINITY;
                let mut drop = usize::MAX;
                for k in 0..iq {
                    if rr[k] > 0.0 {
                        let t = self.u[k] / rr[k];
                        if t < t1 {
                            t1 = t;
                            drop = k;
                        }
                    }
                }
                // zᵀ n_p = ‖d₂‖²: numerically zero (n_p in the span of the active normals) when
                // it is a rounding error's worth of ‖d‖².
                let d2: f64 = d[iq..n].iter().map(|v| v * v).sum();
                let dd: f64 = d[..n].iter().map(|v| v * v).sum();
                let t2 = if d2 > 1e-14 * dd { -sp / d2 } else { f64::INFINITY };
                let t = t1.min(t2);
                if !t.is_finite() {
                    self.finish(iq, m);
                    return Some(false);
                }
                if !t2.is_finite() {
                    // Dual step only: trade multipliers, drop the row that reached zero.
                    for k in 0..iq {
                        self.u[k] -= t * rr[k];
                    }
                    self.u[iq] += t;
                    self.delete(n, &mut iq, drop);
                    continue;
                }
                for i in 0..n {
                    self.x[i] += t * z[i];
                }
                for k in 0..iq {
                    self.u[k] -= t * rr[k];
                }
                self.u[iq] += t;
                if t == t2 {
                    if !self.add(n, &mut iq, &mut d, &mut r_norm) {
                        // Dependent normal: cannot happen with z ≠ 0; treat as infeasible.
                        self.finish(iq, m);
                        return Some(false);
                    }
                    self.active[iq - 1] = p;
                    self.is_active[p] = true;
                    break;
                }
                self.delete(n, &mut iq, drop);
            }
        }
    }

    /// Record the active set and the multipliers.
    fn finish(&mut self, iq: usize, m: usize) {
        self.n_active = iq;
        self.u_row[..m].fill(0.0);
        for k in 0..iq {
            self.u_row[self.active[k]] = self.u[k];
        }
    }

    /// Add the row whose `d = Jᵀ n_p` is given: rotate `d`'s tail into its entry `iq`, then
    /// append it to R.
    fn add(&mut self, n: usize, iq: &mut usize, d: &mut Vn<N>, r_norm: &mut f64) -> bool {
        let mut jj = n;
        while jj > *iq + 1 {
            jj -= 1;
            let (mut cc, mut ss) = (d[jj - 1], d[jj]);
            let h = cc.hypot(ss);
            if h == 0.0 {
                continue;
            }
            d[jj] = 0.0;
            ss /= h;
            cc /= h;
            if cc < 0.0 {
                cc = -cc;
                ss = -ss;
                d[jj - 1] = -h;
            } else {
                d[jj - 1] = h;
            }
            let xny = ss / (1.0 + cc);
            for k in 0..n {
                let t1 = self.j[k][jj - 1];
                let t2 = self.j[k][jj];
                self.j[k][jj - 1] = t1 * cc + t2 * ss;
                self.j[k][jj] = xny * (t1 + self.j[k][jj - 1]) - t2;
            }
        }
        *iq += 1;
        for i in 0..*iq {
            self.r[i][*iq - 1] = d[i];
        }
        if d[*iq - 1].abs() <= f64::EPSILON * *r_norm {
            *iq -= 1;
            return false;
        }
        *r_norm = r_norm.max(d[*iq - 1].abs());
        true
    }

    /// Drop the active row at position `l` (its multiplier is zero), moving the later ones (and
    /// the tentative multiplier at `iq`) down, and restore R's triangle by Givens rotations,
    /// applied to J's columns too.
    fn delete(&mut self, n: usize, iq: &mut usize, l: usize) {
        let row = self.active[l];
        self.is_active[row] = false;
        for i in l..*iq - 1 {
            self.active[i] = self.active[i + 1];
            self.u[i] = self.u[i + 1];
            for j in 0..n {
                self.r[j][i] = self.r[j][i + 1];
            }
        }
        self.u[*iq - 1] = self.u[*iq];
        self.u[*iq] = 0.0;
        for j in 0..*iq {
            self.r[j][*iq - 1] = 0.0;
        }
        *iq -= 1;
        if *iq == 0 {
            return;
        }
        for j in l..*iq {
            let (mut cc, mut ss) = (self.r[j][j], self.r[j + 1][j]);
            let h = cc.hypot(ss);
            if h == 0.0 {
                continue;
            }
            cc /= h;
            ss /= h;
            self.r[j + 1][j] = 0.0;
            if cc < 0.0 {
                self.r[j][j] = -h;
                cc = -cc;
                ss = -ss;
            } else {
                self.r[j][j] = h;
            }
            let xny = ss / (1.0 + cc);
            for k in j + 1..*iq {
                let t1 = self.r[j][k];
                let t2 = self.r[j + 1][k];
                self.r[j][k] = t1 * cc + t2 * ss;
                self.r[j + 1][k] = xny * (t1 + self.r[j][k]) - t2;
            }
            for k in 0..n {
                let t1 = self.j[k][j];
                let t2 = self.j[k][j + 1];
                self.j[k][j] = t1 * cc + t2 * ss;
                self.j[k][j + 1] = xny * (self.j[k][j] + t1) - t2;
            }
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
