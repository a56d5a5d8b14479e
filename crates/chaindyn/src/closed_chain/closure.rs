//! Closure of the chain (docs/theory.md §7): the closure error, Newton projection of a configuration
//! onto the constraint manifold and projection of velocities onto `A* q̇ = 0`.

use super::dynamics::{dyn_cholesky, dyn_llt_solve, rank_of_a_star};
use super::model::{by_arm_count, DualArmData, DualArmModel};
use super::terms::constraint_jacobians;
use crate::algorithms::jacobian::jacobian_from_kinematics;
use crate::algorithms::{check_len, forward_kinematics};
use super::grasp::GraspWorkspace;
use crate::closed_chain::ClosedChainError;
use crate::model::{JointLimitViolation, LimitKind};
use crate::kinematics::IkOptions;
use crate::linalg::llt::gram6;
use crate::linalg::GRAM_PIVOT_TOL;
use crate::spatial::{ang, lin, log3, vec6, Vec6};
use nalgebra::{DMatrix, DVector, Matrix6};

/// Closure error: arm 2's tool pose against its grasp frame on the object carried by arm 1,
/// `X_d = X_E1 G₁⁻¹ G₂`: `e = [p_E2 − p_d; log(R_E2 R_dᵀ)]` (world coordinates). Zero on the
/// closed chain. With k > 2 arms this is arm 2's block; [`closure_errors`] gives every arm's.
/// Allocates nothing.
#[track_caller]
pub fn closure_error(model: &DualArmModel, data: &mut DualArmData, q: &[f64]) -> Vec6 {
    check_len("q", model.dof(), q.len());
    for i in 0..model.arm_count() {
        forward_kinematics(model.arm(i), &mut data.arms[i], &q[model.range(i)]);
    }
    arm_closure_error(model, data, 1)
}

/// The closure error of every arm j = 2…k against arm 1 (as [`closure_error`] for arm 2) into
/// `out` (6(k − 1), block j − 2 is arm j's). Allocates nothing.
#[track_caller]
pub fn closure_errors(model: &DualArmModel, data: &mut DualArmData, q: &[f64], out: &mut [f64]) {
    check_len("q", model.dof(), q.len());
    check_len("out", model.constraint_dim(), out.len());
    for i in 0..model.arm_count() {
        forward_kinematics(model.arm(i), &mut data.arms[i], &q[model.range(i)]);
    }
    for j in 1..model.arm_count() {
        out[6 * (j - 1)..6 * j].copy_from_slice(arm_closure_error(model, data, j).as_slice());
    }
}

/// Arm `j`'s (0-based, ≥ 1) closure error from the arms' current kinematics.
fn arm_closure_error(model: &DualArmModel, data: &DualArmData, j: usize) -> Vec6 {
    let obj = model.object();
    let xd = data.arms[0].tool_pose * obj.grasp(0).inverse() * *obj.grasp(j);
    let xj = data.arms[j].tool_pose;
    vec6(&(xj.translation - xd.translation), &log3(&(xj.rotation * xd.rotation.transpose())))
}

/// `A* A*ᵀ` of a two-arm `A*` (6 rows) as the projections form it: `Σ_j a_j a_jᵀ` over its
/// (contiguous) columns, lower triangle only, then mirrored (so that another factorisation of
/// it factors exactly when theirs did).
#[inline]
pub(crate) fn a_star_gram(a_star: &DMatrix<f64>) -> Matrix6<f64> {
    let mut m = Matrix6::<f64>::zeros();
    for a in a_star.as_slice().chunks_exact(6) {
        for c in 0..6 {
            for r in c..6 {
                m[(r, c)] += a[r] * a[c];
            }
        }
    }
    for c in 0..6 {
        for r in c + 1..6 {
            m[(c, r)] = m[(r, c)];
        }
    }
    m
}

/// `A* A*ᵀ`, Cholesky-factored, or the rank of A*. `A* A*ᵀ = Σ_j a_j a_jᵀ` over the
/// (contiguous) columns of A*, lower triangle only, then mirrored.
fn aat(data: &DualArmData) -> Result<nalgebra::Cholesky<f64, nalgebra::U6>, ClosedChainError> {
    gram6(a_star_gram(&data.a_star)).ok_or_else(|| ClosedChainError::RankDeficient { rank: rank_of_a_star(data).min(5) })
}

/// `y ← (A* A*ᵀ)⁻¹ y` (6(k − 1) rows). Two arms' 6 rows factor the Gram matrix on the stack
/// ([`aat`]); more arms form it in `data.schur` and factor it by the right-looking kernel,
/// with the same pivot rule (`L_kk² > GRAM_PIVOT_TOL · max diag`).
#[inline(always)]
fn aat_solve(data: &mut DualArmData, y: &mut [f64]) -> Result<(), ClosedChainError> {
    let m = data.a_star.nrows();
    if m == 6 {
        let solved = aat(data)?.solve(&Vec6::from_column_slice(y));
        y.copy_from_slice(solved.as_slice());
        return Ok(());
    }
    let g = &mut data.schur;
    g.fill(0.0);
    for a in data.a_star.as_slice().chunks_exact(m) {
        for c in 0..m {
            for r in c..m {
                g[(r, c)] += a[r] * a[c];
            }
        }
    }
    let scale = (0..m).map(|k| g[(k, k)]).fold(f64::NEG_INFINITY, f64::max);
    let ok = dyn_cholesky(g.as_mut_slice(), m).is_ok() && (0..m).all(|k| g[(k, k)] * g[(k, k)] > GRAM_PIVOT_TOL * scale);
    if !ok {
        return Err(ClosedChainError::RankDeficientRows { rank: rank_of_a_star(data).min(m - 1), rows: m });
    }
    dyn_llt_solve(data.schur.as_slice(), m, y);
    Ok(())
}

/// Largest joint change of one projection step.
const MAX_STEP: f64 = 0.3;

/// Newton projection of `q` onto the closed chain: `Δq = −A*ᵀ (A* A*ᵀ)⁻¹ L̃ e` with
/// `L̃ e = [e_lin + r_j × e_ang; e_ang]` per arm j ≥ 2 (the closure error of every arm j ≥ 2
/// against its grasp on the object carried by arm 1, [`closure_errors`], moved to the
/// object's centre of mass), the minimum-norm step (shortened to at most 0.3 per joint far
/// from the manifold), until `‖e‖ ≤ tol` (the norm over every arm's block). Any k ≥ 2.
/// Returns the iterations used. Allocates nothing.
#[track_caller]
pub fn project_configuration(model: &DualArmModel, data: &mut DualArmData, q: &mut [f64], tol: f64, max_iterations: usize) -> Result<usize, ClosedChainError> {
    check_len("q", model.dof(), q.len());
    let mut e = std::mem::take(&mut data.schur_rhs);
    closure_errors(model, data, q, e.as_mut_slice());
    let result = project_errors(model, data, q, &mut e, tol, max_iterations);
    data.schur_rhs = e;
    result
}

/// [`project_configuration`] when the arms' kinematics in `data` are at `q` and `e` is the
/// closure error of every arm there (6(k − 1), as after [`closure_errors`]). On success the
/// kinematics in `data` are at the projected `q`.
pub(crate) fn project_configuration_from(model: &DualArmModel, data: &mut DualArmData, q: &mut [f64], e: &[f64], tol: f64, max_iterations: usize) -> Result<usize, ClosedChainError> {
    check_len("q", model.dof(), q.len());
    check_len("e", model.constraint_dim(), e.len());
    let mut buf = std::mem::take(&mut data.schur_rhs);
    buf.copy_from_slice(e);
    let result = project_errors(model, data, q, &mut buf, tol, max_iterations);
    data.schur_rhs = buf;
    result
}

/// The Newton iteration of [`project_configuration`] from the closure errors `e` at `q`
/// (kinematics in `data` at `q`); `e` is its scratch. One body for every k, compiled with k
/// fixed for two to four arms ([`by_arm_count`]).
fn project_errors(model: &DualArmModel, data: &mut DualArmData, q: &mut [f64], e: &mut DVector<f64>, tol: f64, max_iterations: usize) -> Result<usize, ClosedChainError> {
    by_arm_count!(model.arm_count(), project_errors_fixed, project_errors_n(model, data, q, e, tol, max_iterations))
}

fn project_errors_fixed<const K: usize>(model: &DualArmModel, data: &mut DualArmData, q: &mut [f64], e: &mut DVector<f64>, tol: f64, max_iterations: usize) -> Result<usize, ClosedChainError> {
    project_errors_n(K, model, data, q, e, tol, max_iterations)
}

#[inline(always)]
fn project_errors_n(k: usize, model: &DualArmModel, data: &mut DualArmData, q: &mut [f64], e: &mut DVector<f64>, tol: f64, max_iterations: usize) -> Result<usize, ClosedChainError> {
    let n = model.dof();
    for it in 0..=max_iterations {
        if it > 0 {
            closure_errors(model, data, q, e.as_mut_slice());
        }
        let norm = e.norm();
        if !norm.is_finite() {
            return Err(ClosedChainError::ProjectionFailed { error: norm, iterations: it });
        }
        if norm <= tol {
            return Ok(it);
        }
        if it == max_iterations {
            return Err(ClosedChainError::ProjectionFailed { error: norm, iterations: it });
        }
        jacobian_terms(model, data);
        for j in 1..k {
            let block = &mut e.as_mut_slice()[6 * (j - 1)..6 * j];
            let b = Vec6::from_column_slice(block);
            let el = vec6(&(lin(&b) + data.r[j].cross(&ang(&b))), &ang(&b));
            block.copy_from_slice(el.as_slice());
        }
        aat_solve(data, e.as_mut_slice())?;
        // Newton step, shortened to at most MAX_STEP (rad or m) per joint far from the manifold.
        let largest = (0..n).map(|j| data.a_star.column(j).dot(e).abs()).fold(0.0, f64::max);
        let scale = if largest > MAX_STEP { MAX_STEP / largest } else { 1.0 };
        for j in 0..n {
            q[j] -= scale * data.a_star.column(j).dot(e);
        }
    }
    // invariant: the loop returns at `it == max_iterations` at the latest.
    unreachable!()
}

/// `A*` (with `r_i`, `J'_i`, `G`) from the arms' current kinematics: only the Jacobians, no
/// dynamics terms.
fn jacobian_terms(model: &DualArmModel, data: &mut DualArmData) {
    for i in 0..model.arm_count() {
        jacobian_from_kinematics(model.arm(i), &mut data.arms[i]);
    }
    constraint_jacobians(model, data);
}

/// Minimum-norm projection of `q̇` onto `A* q̇ = 0` at `q`: `q̇ ← q̇ − A*ᵀ (A* A*ᵀ)⁻¹ A* q̇`
/// (every arm j ≥ 2's tool moving with its grasp on the object carried by arm 1). Any k ≥ 2.
/// Allocates nothing.
#[track_caller]
pub fn project_velocity(model: &DualArmModel, data: &mut DualArmData, q: &[f64], qd: &mut [f64]) -> Result<(), ClosedChainError> {
    check_len("q", model.dof(), q.len());
    for i in 0..model.arm_count() {
        forward_kinematics(model.arm(i), &mut data.arms[i], &q[model.range(i)]);
    }
    project_velocity_from_kinematics(model, data, qd)
}

/// [`project_velocity`] when the arms' kinematics in `data` are current (as after
/// [`project_configuration_from`]).
pub(crate) fn project_velocity_from_kinematics(model: &DualArmModel, data: &mut DualArmData, qd: &mut [f64]) -> Result<(), ClosedChainError> {
    by_arm_count!(model.arm_count(), project_velocity_fixed, project_velocity_n(model, data, qd))
}

fn project_velocity_fixed<const K: usize>(model: &DualArmModel, data: &mut DualArmData, qd: &mut [f64]) -> Result<(), ClosedChainError> {
    project_velocity_n(K, model, data, qd)
}

/// [`project_velocity_from_kinematics`] for k arms (6(k − 1) rows of A*).
#[inline(always)]
fn project_velocity_n(k: usize, model: &DualArmModel, data: &mut DualArmData, qd: &mut [f64]) -> Result<(), ClosedChainError> {
    let n = model.dof();
    check_len("qd", n, qd.len());
    jacobian_terms(model, data);
    let m = 6 * (k - 1);
    let mut y = std::mem::take(&mut data.schur_rhs);
    y.fill(0.0);
    for (col, &v) in data.a_star.as_slice().chunks_exact(m).zip(qd.iter()) {
        for (x, &a) in y.iter_mut().zip(col) {
            *x += a * v;
        }
    }
    let solved = aat_solve(data, y.as_mut_slice());
    if solved.is_ok() {
        for j in 0..n {
            qd[j] -= data.a_star.column(j).dot(&y);
        }
    }
    data.schur_rhs = y;
    solved
}

/// A joint outside its position limits ([`DualArmModel::joints_outside_limits`]).
#[derive(Clone, Debug, PartialEq)]
pub struct OutsideLimits {
    /// Which arm (1-based).
    pub arm: usize,
    /// The joint's name.
    pub joint: String,
    /// The joint's index in `q` (0-based over both arms).
    pub index: usize,
    /// Its value (rad or m).
    pub value: f64,
    /// Its lower position limit.
    pub lower: f64,
    /// Its upper position limit.
    pub upper: f64,
}

impl DualArmModel {
    /// Every joint of `q` (N12) outside its position limits `[lower, upper]`, in the order of
    /// `q` (continuous joints have none). Allocates the list.
    #[track_caller]
    pub fn joints_outside_limits(&self, q: &[f64]) -> Vec<OutsideLimits> {
        check_len("q", self.dof(), q.len());
        let mut out = Vec::new();
        for i in 0..self.arm_count() {
            let r = self.range(i);
            for (j, joint) in self.arm(i).joints().iter().enumerate() {
                let value = q[r.start + j];
                if value < joint.lower || value > joint.upper {
                    out.push(OutsideLimits { arm: i + 1, joint: joint.name.clone(), index: r.start + j, value, lower: joint.lower, upper: joint.upper });
                }
            }
        }
        out
    }

    /// The first joint of `q` outside its position limits, as a [`JointLimitViolation`].
    fn first_outside(&self, q: &[f64]) -> Option<JointLimitViolation> {
        self.joints_outside_limits(q).into_iter().next().map(|o| {
            let model = self.arm(o.arm - 1);
            let limit = if o.value < o.lower { o.lower } else { o.upper };
            JointLimitViolation { arm: o.arm, arm_name: format!("{} → {}", model.base_link(), model.tip_link()), joint: o.joint, index: o.index, kind: LimitKind::Position, value: o.value, limit }
        })
    }

    /// [`project_configuration`] keeping every joint within its position limits. In order,
    /// the first that closes the chain (`‖e‖ ≤ tol`) within the limits is taken:
    ///
    /// 1. the Newton projection of `q`, if it ends within the limits (then the same result as
    ///    [`project_configuration`]);
    /// 2. the Newton projection of `q` clamped into the limits, if it ends within them;
    /// 3. [`DualArmModel::grasp`] (each arm's inverse kinematics, which keeps joints within
    ///    their limits, seeded at `q` clamped into the limits) at an object pose: the one of
    ///    the projection of `q` (1.), of the clamped `q` (2.), then the one where arm 1's tool
    ///    holds the object at the clamped `q`, then arm 2's.
    ///
    /// `ws` holds the arms' inverse-kinematics buffers ([`GraspWorkspace::new`]). Returns
    /// which step gave the result (1, 2 or 3). Error:
    /// [`ClosedChainError::NoClosureWithinLimits`] naming the joint that the projection of
    /// `q` moves (or leaves) outside its limits, with the best inverse-kinematics residual;
    /// a rank-deficient A* on the way. Allocates (copies of `q`, the error).
    #[track_caller]
    pub fn project_within_limits(&self, data: &mut DualArmData, ws: &mut GraspWorkspace, q: &mut [f64], tol: f64, max_iterations: usize) -> Result<usize, ClosedChainError> {
        check_len("q", self.dof(), q.len());
        let clamped: Vec<f64> = self.arms().iter().flat_map(|a| a.joints().iter()).zip(q.iter()).map(|(j, &v)| v.clamp(j.lower, j.upper)).collect();
        let given = q.to_vec();
        // Object poses to try with the inverse kinematics, best first.
        let mut poses = Vec::with_capacity(4);
        // The joint to name if nothing works: where the plain projection takes q.
        let mut culprit = None;
        for (attempt, start) in [(1, &given[..]), (2, &clamped[..])] {
            let mut trial = start.to_vec();
            match project_configuration(self, data, &mut trial, tol, max_iterations) {
                Ok(_) => match self.first_outside(&trial) {
                    None => {
                        q.copy_from_slice(&trial);
                        return Ok(attempt);
                    }
                    Some(v) => {
                        culprit.get_or_insert(v);
                        // The kinematics in `data` are at the projected configuration.
                        poses.push(data.arms[0].tool_pose * self.object().grasp(0).inverse());
                    }
                },
                Err(ClosedChainError::ProjectionFailed { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        for held in 0..self.arm_count() {
            crate::algorithms::forward_kinematics(self.arm(held), &mut data.arms[held], &clamped[self.range(held)]);
            poses.push(data.arms[held].tool_pose * self.object().grasp(held).inverse());
        }
        let options = IkOptions { tol: tol.max(1e-14) / 2.0, ..IkOptions::default() };
        let mut best = (f64::INFINITY, f64::INFINITY);
        for pose in &poses {
            match self.grasp(ws, pose, Some(&clamped), &options) {
                Ok(sol) => {
                    let sol = sol.to_vec();
                    if closure_error(self, data, &sol).norm() <= tol.max(1e-14) && self.first_outside(&sol).is_none() {
                        q.copy_from_slice(&sol);
                        return Ok(3);
                    }
                }
                Err(crate::closed_chain::GraspError::Unreachable { source: crate::kinematics::IkError::NotFound { position_error, orientation_error, .. }, .. }) => {
                    if position_error + orientation_error < best.0 + best.1 {
                        best = (position_error, orientation_error);
                    }
                }
                Err(_) => {}
            }
        }
        let violation = culprit.or_else(|| self.first_outside(q));
        Err(ClosedChainError::NoClosureWithinLimits { violation: violation.map(Box::new), position_error: best.0, orientation_error: best.1 })
    }
}
