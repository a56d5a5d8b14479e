//! Inverse kinematics of one arm: a joint configuration within the limits whose tool frame
//! is at a given world pose.
//!
//! # Method
//!
//! The residual is the 6-D pose error of the tool frame against the target, in the crate's
//! `[linear; angular]` order and world coordinates (as the closure error of the closed
//! chain, docs/theory.md §7):
//!
//! `e(q) = [p(q) − p_t; log(R(q) R_tᵀ)]`,
//!
//! and a configuration is a solution when `‖e‖ ≤ tol` (metres and radians together). Its
//! Jacobian is `E = [J_v; J_l⁻¹(φ) J_ω]` ([`pose_error_jacobian`]), with `J` the tool
//! Jacobian (world-aligned at the tool origin) and `J_l⁻¹(φ)` the inverse left Jacobian of
//! SO(3) at `φ = log(R R_tᵀ)` ([`so3_left_jacobian_inverse`]), so that the Newton step is
//! exact to first order even far from the target.
//!
//! Each run is a Levenberg–Marquardt iteration on `e`:
//!
//! - step `Δq = z − E_aᵀ (E_a E_aᵀ + λ 1)⁻¹ (e + E_a z)` on the *active* joints `a` (a 6 × 6
//!   solve for arms of six joints or more; `(E_aᵀ E_a + λ 1) Δq = −E_aᵀ e`, n × n, for
//!   fewer), with `λ = μ ‖e‖² + λ_min`, so that the damping vanishes at a solution and the
//!   last iterations converge quadratically;
//! - `z = k (q_seed − q)` pulls a redundant arm (more than six joints) towards the seed in
//!   the null space of `E` (the term `E_a z` cancels its first-order effect on the error)
//!   while the residual is above [`NULL_SPACE_OFF`] and the previous step was accepted; below
//!   it the iteration is plain Gauss–Newton on the task;
//! - joint limits by projection: a joint at a limit whose step would leave it is made
//!   inactive and the step recomputed (at most [`ACTIVE_SET_PASSES`] times); the step is
//!   shortened to [`MAX_STEP`] per joint; the new configuration is clamped into the limits.
//!   Continuous joints have no limits;
//! - a step that does not lower `‖e‖` is refused and `μ` multiplied by 10; an accepted step
//!   halves `μ` (not below [`MU_MIN`]).
//!
//! A run ends when it converges, when it has taken `max_iterations` steps, or when it stalls:
//! its best residual has not dropped by 1 % over [`STALL_ITERATIONS`] iterations, or `μ` has
//! grown past [`MU_MAX`]. The first run starts from the seed (the model's neutral
//! configuration by default, clamped into the limits); after a run that did not converge,
//! the next one starts from a random configuration within the limits (a joint without
//! limits: the seed ± π rad, or ± 1 m if prismatic), drawn from a SplitMix64 generator
//! seeded with [`IkOptions::seed`] ([`DEFAULT_IK_SEED`] by default) at the start of every
//! call, so that the same call always gives the same answer. The null-space pull of every
//! run is towards the caller's seed.
//!
//! # Which solution
//!
//! A run from the seed that converges is returned at once: the iteration moves the least
//! from where it starts, and a redundant arm is pulled towards the seed. When it does not,
//! the restarts go on until [`IkOptions::candidates`] of them have converged (or the
//! restarts are used up), and the one nearest the seed (Euclidean distance in joint space)
//! is returned. In every case, each revolute joint is finally moved by the multiple of
//! 2π that brings it nearest the seed while staying within its limits (the same tool pose).

use crate::algorithms::jacobian::jacobian_from_kinematics;
use crate::algorithms::{check_len, forward_kinematics};
use crate::data::Data;
use crate::kinematics::IkError;
use crate::model::{JointKind, Model};
use crate::spatial::{ang, lin, log3, skew, vec6, Vec6, SE3};
use nalgebra::{DMatrix, Matrix3, Matrix6};
use std::f64::consts::{PI, TAU};

/// The seed of the restarts' random generator used unless [`IkOptions::seed`] says
/// otherwise (a fixed value, so that results are reproducible).
pub const DEFAULT_IK_SEED: u64 = 0x5EED_0F1C_2026_0001;

/// The largest change of one joint in one step, rad or m.
pub const MAX_STEP: f64 = 0.5;
/// The smallest damping factor μ.
pub const MU_MIN: f64 = 1e-3;
/// A run whose damping factor μ grows past this is stalled.
pub const MU_MAX: f64 = 1e8;
/// The damping that remains at a zero residual, `λ_min`.
pub const LAMBDA_MIN: f64 = 1e-14;
/// A run whose best residual has not dropped by 1 % in this many iterations is stalled.
pub const STALL_ITERATIONS: usize = 12;
/// Gain `k` of the null-space pull towards the seed (redundant arms).
pub const NULL_SPACE_GAIN: f64 = 0.2;
/// Below this residual the null-space pull is off.
pub const NULL_SPACE_OFF: f64 = 1e-4;
/// How many times a step is recomputed with the joints that would leave a limit made inactive.
pub const ACTIVE_SET_PASSES: usize = 3;

/// The most iterations one run may take ([`IkOptions::max_iterations`]). A run that has not
/// converged in a few hundred iterations stalls (see the [module documentation](self)), so this
/// only bounds the work of a call: about 10 ms per run for a seven-joint arm.
pub const MAX_IK_ITERATIONS: usize = 10_000;
/// The most restarts one call may make ([`IkOptions::restarts`]): about 2 s of searching for
/// an unreachable target with a seven-joint arm at the default iterations (a few tens of µs
/// per run).
pub const MAX_IK_RESTARTS: usize = 100_000;

/// Options of [`inverse`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkOptions {
    /// Tolerance on the residual `‖e‖` (m and rad together), > 0. Default 1e-12.
    pub tol: f64,
    /// The most iterations of one run, from 1 to [`MAX_IK_ITERATIONS`]. Default 100.
    pub max_iterations: usize,
    /// The most runs from random configurations after the run from the seed, at most
    /// [`MAX_IK_RESTARTS`]. Default 50.
    pub restarts: usize,
    /// How many converged restarts are compared (the nearest to the seed is returned) when
    /// the run from the seed does not converge, ≥ 1. Default 2.
    pub candidates: usize,
    /// Seed of the restarts' random generator. Default [`DEFAULT_IK_SEED`].
    pub seed: u64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl IkOptions {
    /// The defaults, the one place they are written (the bindings' keyword arguments take
    /// theirs from here).
    pub const DEFAULT: IkOptions = IkOptions { tol: 1e-12, max_iterations: 100, restarts: 50, candidates: 2, seed: DEFAULT_IK_SEED };

    /// Check the options: `tol` finite and > 0, `max_iterations` from 1 to
    /// [`MAX_IK_ITERATIONS`], `restarts` at most [`MAX_IK_RESTARTS`], `candidates` ≥ 1.
    pub fn check(&self) -> Result<(), IkError> {
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return Err(IkError::BadOption { what: "tol", rule: "a finite value > 0", value: self.tol });
        }
        if self.max_iterations == 0 {
            return Err(IkError::BadOption { what: "max_iterations", rule: "at least 1", value: 0.0 });
        }
        if self.max_iterations > MAX_IK_ITERATIONS {
            return Err(IkError::OptionTooLarge { what: "max_iterations", value: self.max_iterations, max: MAX_IK_ITERATIONS });
        }
        if self.restarts > MAX_IK_RESTARTS {
            return Err(IkError::OptionTooLarge { what: "restarts", value: self.restarts, max: MAX_IK_RESTARTS });
        }
        if self.candidates == 0 {
            return Err(IkError::BadOption { what: "candidates", rule: "at least 1", value: 0.0 });
        }
        Ok(())
    }
}

/// What the last call of [`inverse`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IkStats {
    /// Runs started (1 + restarts used).
    pub runs: usize,
    /// Iterations over all runs.
    pub iterations: usize,
    /// Residual of the returned configuration (or of the best one, on failure): `‖p − p_t‖`
    /// in m and `‖log(R R_tᵀ)‖` in rad.
    pub position_error: f64,
    /// See `position_error`.
    pub orientation_error: f64,
}

/// Every buffer of [`inverse`] for one model; [`inverse`] allocates nothing after this is
/// built (except the error it returns when nothing is found).
pub struct IkWorkspace {
    /// The arm workspace (after a call: the kinematics at the returned configuration).
    pub data: Data,
    arm: String,
    neutral: Vec<f64>,
    seed: Vec<f64>,
    q: Vec<f64>,
    trial: Vec<f64>,
    best: Vec<f64>,
    chosen: Vec<f64>,
    dq: Vec<f64>,
    z: Vec<f64>,
    active: Vec<bool>,
    /// Error Jacobian `E` (6 × n).
    jac: DMatrix<f64>,
    /// Normal matrix of arms with fewer than six joints (n × n).
    h: DMatrix<f64>,
    stats: IkStats,
}

impl IkWorkspace {
    /// Every buffer of [`inverse()`] for `model` (the arm named `base_link → tip_link`).
    pub fn new(model: &Model) -> Self {
        let n = model.dof();
        let small = if n < 6 { n } else { 0 };
        IkWorkspace {
            data: Data::new(model),
            arm: format!("{} → {}", model.base_link(), model.tip_link()),
            neutral: model.neutral(),
            seed: vec![0.0; n],
            q: vec![0.0; n],
            trial: vec![0.0; n],
            best: vec![0.0; n],
            chosen: vec![0.0; n],
            dq: vec![0.0; n],
            z: vec![0.0; n],
            active: vec![true; n],
            jac: DMatrix::zeros(6, n),
            h: DMatrix::zeros(small, small),
            stats: IkStats::default(),
        }
    }
    /// The name errors give the arm (by default `base_link → tip_link`).
    pub fn set_arm_name(&mut self, name: &str) {
        self.arm = name.to_string();
    }
    /// The name errors give the arm.
    pub fn arm_name(&self) -> &str {
        &self.arm
    }
    /// What the last call did.
    pub fn stats(&self) -> &IkStats {
        &self.stats
    }
    /// The last configuration returned.
    pub fn solution(&self) -> &[f64] {
        &self.chosen
    }
}

impl std::fmt::Debug for IkWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IkWorkspace").field("arm", &self.arm).field("stats", &self.stats).finish_non_exhaustive()
    }
}

/// SplitMix64 (Steele, Lea and Flood): a small, fixed generator for the restart seeds.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The pose error of the tool frame against `target` from the kinematics in `data` (after
/// [`forward_kinematics`]): `[p − p_t; log(R R_tᵀ)]`.
pub fn pose_error(data: &Data, target: &SE3) -> Vec6 {
    let x = &data.tool_pose;
    vec6(&(x.translation - target.translation), &log3(&(x.rotation * target.rotation.transpose())))
}

/// The inverse left Jacobian of SO(3) at `φ`: `J_l⁻¹(φ) = 1 − ½ [φ]× + c(θ) [φ]×²`,
/// `c(θ) = 1/θ² − cot(θ/2)/(2θ)`, `θ = ‖φ‖` (its series `1/12 + θ²/720` near 0). A world
/// rotation `δθ` applied to `R` changes `log(R R_tᵀ)` by `J_l⁻¹(φ) δθ` to first order.
pub fn so3_left_jacobian_inverse(phi: &nalgebra::Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let c = if theta < 1e-4 {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        let half = 0.5 * theta;
        1.0 / (theta * theta) - half.cos() / (2.0 * theta * half.sin())
    };
    let s = skew(phi);
    Matrix3::identity() - s * 0.5 + s * s * c
}

/// The Jacobian of [`pose_error`] with respect to q, `E = [J_v; J_l⁻¹(φ) J_ω]` (6 × n), at the
/// kinematics in `data` (after [`forward_kinematics`]); `e` is the pose error there. Writes
/// `data.jacobian` (the tool Jacobian) and `out`. Allocates nothing.
#[track_caller]
pub fn pose_error_jacobian(model: &Model, data: &mut Data, e: &Vec6, out: &mut DMatrix<f64>) {
    let n = model.dof();
    assert!(out.nrows() == 6 && out.ncols() == n, "pose_error_jacobian: out must be 6 × {n}, got {} × {}", out.nrows(), out.ncols());
    jacobian_from_kinematics(model, data);
    let m = so3_left_jacobian_inverse(&ang(e));
    for j in 0..n {
        let col = data.jacobian.fixed_view::<6, 1>(0, j);
        let w = m * col.fixed_rows::<3>(3);
        let mut o = out.fixed_view_mut::<6, 1>(0, j);
        o.fixed_rows_mut::<3>(0).copy_from(&col.fixed_rows::<3>(0));
        o.fixed_rows_mut::<3>(3).copy_from(&w);
    }
}

/// Solve the damped step into `ws.dq` from `ws.jac`, `e`, `ws.z` and `ws.active`. False if
/// the damped system is not positive definite (then the step is refused).
fn damped_step(ws: &mut IkWorkspace, e: &Vec6, lambda: f64) -> bool {
    let n = ws.q.len();
    if n >= 6 {
        let mut a = Matrix6::<f64>::identity() * lambda;
        let mut rhs = *e;
        for j in 0..n {
            if !ws.active[j] {
                continue;
            }
            let col = ws.jac.fixed_view::<6, 1>(0, j);
            for c in 0..6 {
                for r in c..6 {
                    a[(r, c)] += col[r] * col[c];
                }
            }
            rhs += col * ws.z[j];
        }
        for c in 0..6 {
            for r in c + 1..6 {
                a[(c, r)] = a[(r, c)];
            }
        }
        let Some(ch) = a.cholesky() else { return false };
        let y = ch.solve(&rhs);
        for j in 0..n {
            ws.dq[j] = if ws.active[j] { ws.z[j] - ws.jac.fixed_view::<6, 1>(0, j).dot(&y) } else { 0.0 };
        }
        true
    } else {
        // (E_aᵀ E_a + λ 1) Δq = −E_aᵀ e, inactive joints held (row and column of the identity).
        for c in 0..n {
            for r in 0..n {
                let v = if ws.active[r] && ws.active[c] { ws.jac.column(r).dot(&ws.jac.column(c)) } else { 0.0 };
                ws.h[(r, c)] = v + if r == c { if ws.active[r] { lambda } else { 1.0 } } else { 0.0 };
            }
            ws.dq[c] = if ws.active[c] { -ws.jac.fixed_view::<6, 1>(0, c).dot(e) } else { 0.0 };
        }
        crate::linalg::llt::damped_normal_solve(&mut ws.h, &mut ws.dq)
    }
}

/// One Levenberg–Marquardt run from `ws.q`. Returns (converged, residual); `ws.q` holds the
/// run's best configuration and the kinematics in `ws.data` are at `ws.q` when it converged.
fn run(model: &Model, ws: &mut IkWorkspace, target: &SE3, options: &IkOptions) -> (bool, f64) {
    let n = model.dof();
    let redundant = n > 6;
    forward_kinematics(model, &mut ws.data, &ws.q);
    let mut e = pose_error(&ws.data, target);
    let mut err = e.norm();
    let mut kinematics_at_q = true;
    let mut mu = 1.0;
    let mut marker = err;
    let mut since = 0;
    let mut accepted = true;
    for _ in 0..options.max_iterations {
        if err <= options.tol {
            if !kinematics_at_q {
                forward_kinematics(model, &mut ws.data, &ws.q);
            }
            return (true, err);
        }
        if !err.is_finite() {
            return (false, err);
        }
        ws.stats.iterations += 1;
        if !kinematics_at_q {
            forward_kinematics(model, &mut ws.data, &ws.q);
            kinematics_at_q = true;
        }
        pose_error_jacobian(model, &mut ws.data, &e, &mut ws.jac);
        // The pull moves the arm along the (curved) self-motion manifold, which raises the
        // error at second order: it is dropped for the step after a refused one.
        let pull = redundant && err > NULL_SPACE_OFF && accepted;
        for j in 0..n {
            ws.z[j] = if pull { NULL_SPACE_GAIN * (ws.seed[j] - ws.q[j]) } else { 0.0 };
            ws.active[j] = true;
        }
        let lambda = mu * err * err + LAMBDA_MIN;
        let mut solved = false;
        for _ in 0..ACTIVE_SET_PASSES {
            solved = damped_step(ws, &e, lambda);
            if !solved {
                break;
            }
            let mut changed = false;
            for (j, joint) in model.joints().iter().enumerate() {
                let d = ws.dq[j];
                if ws.active[j] && ((ws.q[j] <= joint.lower && d < 0.0) || (ws.q[j] >= joint.upper && d > 0.0)) {
                    ws.active[j] = false;
                    ws.z[j] = 0.0;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        if solved {
            let largest = ws.dq.iter().fold(0.0f64, |m, d| m.max(d.abs()));
            let scale = if largest > MAX_STEP { MAX_STEP / largest } else { 1.0 };
            for (j, joint) in model.joints().iter().enumerate() {
                let step = if ws.active[j] { scale * ws.dq[j] } else { 0.0 };
                ws.trial[j] = (ws.q[j] + step).clamp(joint.lower, joint.upper);
            }
            forward_kinematics(model, &mut ws.data, &ws.trial);
            kinematics_at_q = false;
            let et = pose_error(&ws.data, target);
            let errt = et.norm();
            if errt < err {
                ws.q.copy_from_slice(&ws.trial);
                kinematics_at_q = true;
                e = et;
                err = errt;
                mu = (mu * 0.5).max(MU_MIN);
                accepted = true;
            } else {
                mu *= 10.0;
                accepted = false;
            }
        } else {
            mu *= 10.0;
            accepted = false;
        }
        if err < 0.99 * marker {
            marker = err;
            since = 0;
        } else {
            since += 1;
            if since >= STALL_ITERATIONS || mu > MU_MAX {
                return (false, err);
            }
        }
    }
    if err <= options.tol {
        if !kinematics_at_q {
            forward_kinematics(model, &mut ws.data, &ws.q);
        }
        return (true, err);
    }
    (false, err)
}

/// Move each revolute joint of `ws.q` by the multiple of 2π that brings it nearest the seed
/// while staying within its limits.
fn nearest_turn(model: &Model, ws: &mut IkWorkspace) {
    for (j, joint) in model.joints().iter().enumerate() {
        if joint.kind != JointKind::Revolute {
            continue;
        }
        let mut k = ((ws.seed[j] - ws.q[j]) / TAU).round();
        while k != 0.0 {
            let moved = ws.q[j] + TAU * k;
            if moved >= joint.lower && moved <= joint.upper {
                ws.q[j] = moved;
                break;
            }
            k -= k.signum();
        }
    }
}

fn distance2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// A joint configuration within the joint limits that puts the arm's tool frame at `target`
/// (its world pose), to `‖e‖ ≤ options.tol` (see the [module documentation](self)).
///
/// `q_seed` (n, default: [`Model::neutral`]) is where the search starts and what it prefers;
/// a seed outside the limits is clamped into them. Returns the solution, also kept in the
/// workspace ([`IkWorkspace::solution`]); afterwards `ws.data` holds the kinematics at it and
/// [`IkWorkspace::stats`] what the call did.
///
/// Errors: [`IkError::NotFound`] with the best residual and configuration when no run
/// converged; [`IkError::BadTarget`], [`IkError::SeedLength`], [`IkError::SeedNotFinite`] and
/// [`IkError::BadOption`] / [`IkError::OptionTooLarge`] for bad arguments. Allocates nothing
/// but the error.
pub fn inverse<'w>(model: &Model, ws: &'w mut IkWorkspace, target: &SE3, q_seed: Option<&[f64]>, options: &IkOptions) -> Result<&'w [f64], IkError> {
    inverse_cancellable(model, ws, target, q_seed, options, &mut || false)
}

/// [`inverse`] that asks `cancel` before each run (the run from the seed and every restart, a
/// run taking at most [`IkOptions::max_iterations`] iterations) whether to stop, and returns
/// [`IkError::Cancelled`] when it says so: a front end's hook for an interrupt (Python's
/// Ctrl-C). Otherwise the same call, with the same result.
pub fn inverse_cancellable<'w>(
    model: &Model,
    ws: &'w mut IkWorkspace,
    target: &SE3,
    q_seed: Option<&[f64]>,
    options: &IkOptions,
    cancel: &mut dyn FnMut() -> bool,
) -> Result<&'w [f64], IkError> {
    let n = model.dof();
    check_len("IkWorkspace", n, ws.q.len());
    options.check()?;
    SE3::from_homogeneous(&target.to_homogeneous()).map_err(|source| IkError::BadTarget { arm: ws.arm.clone(), source })?;
    if let Some(s) = q_seed {
        if s.len() != n {
            return Err(IkError::SeedLength { arm: ws.arm.clone(), expected: n, got: s.len() });
        }
        if let Some(j) = s.iter().position(|v| !v.is_finite()) {
            return Err(IkError::SeedNotFinite { arm: ws.arm.clone(), joint: model.joint_names()[j].clone(), value: s[j] });
        }
    }
    for (j, joint) in model.joints().iter().enumerate() {
        let s = q_seed.map_or(ws.neutral[j], |s| s[j]);
        ws.seed[j] = s.clamp(joint.lower, joint.upper);
    }
    ws.stats = IkStats::default();
    let mut rng = SplitMix64(options.seed);
    let mut best_err = f64::INFINITY;
    let mut found = 0;
    let mut chosen_distance = f64::INFINITY;
    for r in 0..=options.restarts {
        if cancel() {
            return Err(IkError::Cancelled { arm: ws.arm.clone(), runs: ws.stats.runs });
        }
        ws.stats.runs += 1;
        if r == 0 {
            ws.q.copy_from_slice(&ws.seed);
        } else {
            for (j, joint) in model.joints().iter().enumerate() {
                let half = if joint.kind == JointKind::Revolute { PI } else { 1.0 };
                let lo = if joint.lower.is_finite() { joint.lower } else { ws.seed[j] - half };
                let hi = if joint.upper.is_finite() { joint.upper } else { ws.seed[j] + half };
                ws.q[j] = (lo + (hi - lo) * rng.uniform()).clamp(joint.lower, joint.upper);
            }
        }
        let (converged, err) = run(model, ws, target, options);
        if converged {
            nearest_turn(model, ws);
            let d = distance2(&ws.q, &ws.seed);
            if d < chosen_distance {
                chosen_distance = d;
                ws.chosen.copy_from_slice(&ws.q);
            }
            found += 1;
            if r == 0 || found >= options.candidates {
                break;
            }
        } else if found == 0 && err < best_err {
            best_err = err;
            ws.best.copy_from_slice(&ws.q);
        }
    }
    if found == 0 {
        forward_kinematics(model, &mut ws.data, &ws.best);
        let e = pose_error(&ws.data, target);
        ws.stats.position_error = lin(&e).norm();
        ws.stats.orientation_error = ang(&e).norm();
        return Err(IkError::NotFound {
            arm: ws.arm.clone(),
            position_error: ws.stats.position_error,
            orientation_error: ws.stats.orientation_error,
            runs: ws.stats.runs,
            best: ws.best.clone(),
        });
    }
    forward_kinematics(model, &mut ws.data, &ws.chosen);
    let e = pose_error(&ws.data, target);
    ws.stats.position_error = lin(&e).norm();
    ws.stats.orientation_error = ang(&e).norm();
    Ok(&ws.chosen)
}
