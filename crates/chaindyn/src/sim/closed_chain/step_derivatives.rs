//! The Jacobians of one step of the closed-chain simulator (docs/derivatives.md §8): for the
//! state `x = (q, q̇)` and a torque `u` held over the step, `x_{k+1} = Φ(x_k, u)` and its
//! derivatives `∂x_{k+1}/∂x_k`, `∂x_{k+1}/∂u`, by the chain rule through the integrator's stages
//! (each stage's `∂q̈/∂(q, q̇, τ)` from [`forward_dynamics_derivatives`]) and through the
//! configuration and velocity projections that end the step.

use super::{Controller, Divergence, SimError, Simulation};
use crate::algorithms::frame_derivatives::point_derivatives_after_motion;
use crate::algorithms::kinematics::velocities_accelerations;
use crate::algorithms::PointDerivatives;
use crate::algorithms::check_len;
use crate::algorithms::jacobian::jacobian_from_kinematics;
use crate::closed_chain::closure::{a_star_gram, project_configuration_from, project_velocity_from_kinematics};
use crate::closed_chain::terms::constraint_jacobians;
use crate::closed_chain::{closure_error, forward_dynamics_derivatives, ClosedChainError, DualArmData, DualArmModel};
use crate::linalg::llt::gram6;
use crate::sim::Integrator;
use crate::spatial::{ang, cross_force, lin, skew, vec6, Vec6};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// One step's Jacobians and the state it reaches, with the buffers that compute them
/// ([`Simulation::step_derivatives`]). `x = (q, q̇)` stacks the joint positions and velocities
/// (2·N12 entries) and `u` is the torque held over the step (N12, before the effort limits);
/// every matrix has one row per entry of `x_{k+1}` and one column per entry of the input, as
/// Pinocchio's derivatives (iLQR's `f_x`, `f_u`). Allocates only in [`Self::new`].
#[derive(Debug)]
pub struct StepDerivatives {
    /// `q_{k+1}` (N12): the configuration the step reaches, bit for bit the one of
    /// [`Simulation::step`] under the same torque.
    pub q: Vec<f64>,
    /// `q̇_{k+1}` (N12).
    pub qd: Vec<f64>,
    /// `∂x_{k+1}/∂x_k` (2·N12 × 2·N12; blocks `[[∂q/∂q, ∂q/∂q̇], [∂q̇/∂q, ∂q̇/∂q̇]]`).
    pub dx_dx: DMatrix<f64>,
    /// `∂x_{k+1}/∂u` (2·N12 × N12): zero in the column of a joint whose torque the effort
    /// limit clips.
    pub dx_du: DMatrix<f64>,
    /// The Newton iterations the configuration projection took (0: the step ended within the
    /// closure tolerance).
    pub projection_iterations: usize,
    /// The norm of the closure error before the projection (m and rad).
    pub closure_error: f64,
    data: DualArmData,
    points: Vec<PointDerivatives>,
    // Values of the stages (as the simulator computes them).
    k_q: [Vec<f64>; 4],
    k_v: [Vec<f64>; 4],
    x_q: Vec<f64>,
    x_v: Vec<f64>,
    tau: Vec<f64>,
    tau_applied: Vec<f64>,
    mask: Vec<f64>,
    damping: Vec<f64>,
    v_raw: Vec<f64>,
    // Derivatives with respect to z = (q, q̇, u) (N12 × 3·N12): the stage's point, its
    // acceleration, the weighted sums of the stages, and scratch.
    xq: DMatrix<f64>,
    xv: DMatrix<f64>,
    kv: DMatrix<f64>,
    sum_q: DMatrix<f64>,
    sum_v: DMatrix<f64>,
    fv: DMatrix<f64>,
    g: DMatrix<f64>,
    c: DMatrix<f64>,
    w: DMatrix<f64>,
    a6: DMatrix<f64>,
    b6: DMatrix<f64>,
}

impl StepDerivatives {
    /// Buffers for a simulation of `plant` (any of its simulations: the sizes are the plant's).
    pub fn new(plant: &DualArmModel) -> Self {
        let n = plant.dof();
        let z = vec![0.0; n];
        let m = || DMatrix::zeros(n, 3 * n);
        Self {
            q: z.clone(),
            qd: z.clone(),
            dx_dx: DMatrix::zeros(2 * n, 2 * n),
            dx_du: DMatrix::zeros(2 * n, n),
            projection_iterations: 0,
            closure_error: 0.0,
            data: DualArmData::new(plant),
            points: plant.arms().iter().map(PointDerivatives::new).collect(),
            k_q: [z.clone(), z.clone(), z.clone(), z.clone()],
            k_v: [z.clone(), z.clone(), z.clone(), z.clone()],
            x_q: z.clone(),
            x_v: z.clone(),
            tau: z.clone(),
            tau_applied: z.clone(),
            mask: z.clone(),
            damping: z.clone(),
            v_raw: z,
            xq: m(),
            xv: m(),
            kv: m(),
            sum_q: m(),
            sum_v: m(),
            fv: DMatrix::zeros(n, n),
            g: DMatrix::zeros(n, n),
            c: DMatrix::zeros(n, n),
            w: m(),
            a6: DMatrix::zeros(6, 3 * n),
            b6: DMatrix::zeros(6, n),
        }
    }

    /// The joint count N12 the buffers are sized for.
    pub fn dof(&self) -> usize {
        self.q.len()
    }
}

impl<C: Controller> Simulation<C> {
    /// The Jacobians of one step from the current state with the torque `tau` (N12) held over
    /// it: [`Self::step_derivatives_at`] at [`Self::q`], [`Self::qd`] and [`Self::time`].
    /// Nothing of the simulation changes (the controller is not called).
    #[track_caller]
    pub fn step_derivatives(&self, tau: &[f64], ws: &mut StepDerivatives) -> Result<(), SimError> {
        self.step_derivatives_at(&self.q, &self.qd, tau, ws)
    }

    /// The Jacobians of one step of this simulation's integrator, options and plant (its
    /// current load distribution `c₁`) from the state `(q, q̇)` (N12 each, taken as given: not
    /// projected) with the torque `tau` (N12) held over the step: the torque is clipped to the
    /// effort limits and the joint damping subtracted at every stage, as [`Self::step`] does
    /// with a controller's torque. Into `ws` ([`StepDerivatives`], made for this plant):
    /// `x_{k+1}` — bit for bit the state [`Self::step`] reaches from `(q, q̇)` when the
    /// controller returns `tau` — and `∂x_{k+1}/∂x_k`, `∂x_{k+1}/∂u` (docs/derivatives.md §8).
    /// The errors are the step's (a non-finite torque or state, the closure error beyond
    /// `max_closure_error`, a failed projection, the forward dynamics' errors), at the
    /// simulation's time. Nothing of the simulation changes; allocates nothing. Wrong lengths
    /// panic, as in the core's other calls.
    #[track_caller]
    pub fn step_derivatives_at(&self, q: &[f64], qd: &[f64], tau: &[f64], ws: &mut StepDerivatives) -> Result<(), SimError> {
        let n = self.plant.dof();
        check_len("q", n, q.len());
        check_len("qd", n, qd.len());
        check_len("tau", n, tau.len());
        check_len("ws", n, ws.dof());
        for i in 0..2 {
            check_len("ws (an arm's joints)", self.plant.arm(i).dof(), ws.points[i].jacobian.ncols());
        }
        let (t, h) = (self.t, self.options.dt);
        let at = |source| SimError::ClosedChain { time: t, source };
        for i in 0..n {
            let (v, lim) = (tau[i], self.effort[i]);
            if !v.is_finite() {
                return Err(SimError::Diverged { time: t, cause: Divergence::TorqueNotFinite { joint: i, value: v } });
            }
            ws.tau[i] = v.clamp(-lim, lim);
            ws.mask[i] = if ws.tau[i] == v { 1.0 } else { 0.0 };
        }
        ws.damping.copy_from_slice(&self.damping);
        // z = (q, q̇, u): the stage's point starts at (q, q̇).
        ws.xq.fill(0.0);
        ws.xv.fill(0.0);
        for i in 0..n {
            ws.xq[(i, i)] = 1.0;
            ws.xv[(i, n + i)] = 1.0;
        }
        ws.x_q.copy_from_slice(q);
        ws.x_v.copy_from_slice(qd);
        stage(&self.plant, ws, 0).map_err(at)?;
        match self.options.integrator {
            Integrator::SemiImplicitEuler => {
                for i in 0..n {
                    ws.qd[i] = qd[i] + h * ws.k_v[0][i];
                    ws.q[i] = q[i] + h * ws.qd[i];
                }
                // Ṽ = Xv₁ + h Kv₁, Q̃ = Xq₁ + h Ṽ.
                ws.sum_v.copy_from(&ws.kv);
                ws.sum_v *= h;
                for i in 0..n {
                    ws.sum_v[(i, n + i)] += 1.0;
                }
                ws.sum_q.copy_from(&ws.sum_v);
                ws.sum_q *= h;
                for i in 0..n {
                    ws.sum_q[(i, i)] += 1.0;
                }
            }
            Integrator::Rk4 => {
                // Σ w_s Xv_s and Σ w_s Kv_s (weights 1, 2, 2, 1).
                ws.sum_q.copy_from(&ws.xv);
                ws.sum_v.copy_from(&ws.kv);
                for (s, frac) in [(1usize, 0.5), (2, 0.5), (3, 1.0)] {
                    for i in 0..n {
                        ws.x_q[i] = q[i] + frac * h * ws.k_q[s - 1][i];
                        ws.x_v[i] = qd[i] + frac * h * ws.k_v[s - 1][i];
                    }
                    // Xq_s = Xq₁ + frac h Xv_{s−1}, Xv_s = Xv₁ + frac h Kv_{s−1}.
                    let StepDerivatives { xq, xv, kv, .. } = ws;
                    xq.copy_from(xv);
                    *xq *= frac * h;
                    xv.copy_from(kv);
                    *xv *= frac * h;
                    for i in 0..n {
                        xq[(i, i)] += 1.0;
                        xv[(i, n + i)] += 1.0;
                    }
                    stage(&self.plant, ws, s).map_err(at)?;
                    let weight = if s == 3 { 1.0 } else { 2.0 };
                    let StepDerivatives { xv, kv, sum_q, sum_v, .. } = ws;
                    for (o, x) in sum_q.as_mut_slice().iter_mut().zip(xv.as_slice()) {
                        *o += weight * x;
                    }
                    for (o, x) in sum_v.as_mut_slice().iter_mut().zip(kv.as_slice()) {
                        *o += weight * x;
                    }
                }
                for i in 0..n {
                    ws.q[i] = q[i] + h / 6.0 * (ws.k_q[0][i] + 2.0 * ws.k_q[1][i] + 2.0 * ws.k_q[2][i] + ws.k_q[3][i]);
                    ws.qd[i] = qd[i] + h / 6.0 * (ws.k_v[0][i] + 2.0 * ws.k_v[1][i] + 2.0 * ws.k_v[2][i] + ws.k_v[3][i]);
                }
                ws.sum_q *= h / 6.0;
                ws.sum_v *= h / 6.0;
                for i in 0..n {
                    ws.sum_q[(i, i)] += 1.0;
                    ws.sum_v[(i, n + i)] += 1.0;
                }
            }
        }
        // The projections, as the step makes them.
        let t1 = t + h;
        for (quantity, v) in [("q", &ws.q), ("qd", &ws.qd)] {
            if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(SimError::Diverged { time: t1, cause: Divergence::StateNotFinite { quantity, index, value } });
            }
        }
        let e = closure_error(&self.plant, &mut ws.data, &ws.q);
        ws.closure_error = e.norm();
        if !(e.norm() <= self.options.max_closure_error) {
            return Err(SimError::Diverged { time: t1, cause: Divergence::ClosureError { error: e.norm(), max: self.options.max_closure_error } });
        }
        let at1 = |source| SimError::ClosedChain { time: t1, source };
        newton_step_derivative(&self.plant, ws, &e);
        ws.projection_iterations = project_configuration_from(&self.plant, &mut ws.data, &mut ws.q, e.as_slice(), self.options.projection_tol, self.options.projection_iterations).map_err(at1)?;
        ws.v_raw.copy_from_slice(&ws.qd);
        project_velocity_from_kinematics(&self.plant, &mut ws.data, &mut ws.qd).map_err(at1)?;
        projections(&self.plant, ws).map_err(at1)
    }
}

/// One stage at `(ws.x_q, ws.x_v)` with the held torque: its acceleration into `k_v[s]`
/// (`k_q[s]` = the stage's velocity), and `Kv = ∂q̈/∂z` from the stage point's derivatives
/// `Xq`, `Xv` into `ws.kv`: `Kv = F_q Xq + (F_q̇ − Ψ D) Xv + [0 0 Ψ M]` (D the damping, M the
/// clipping mask).
fn stage(plant: &DualArmModel, ws: &mut StepDerivatives, s: usize) -> Result<(), ClosedChainError> {
    let n = plant.dof();
    for i in 0..n {
        ws.tau_applied[i] = ws.tau[i] - ws.damping[i] * ws.x_v[i];
    }
    forward_dynamics_derivatives(plant, &mut ws.data, &ws.x_q, &ws.x_v, &ws.tau_applied)?;
    ws.k_v[s].copy_from_slice(ws.data.qdd.as_slice());
    ws.k_q[s].copy_from_slice(&ws.x_v);
    let d = &ws.data.derivatives;
    for j in 0..n {
        for i in 0..n {
            ws.fv[(i, j)] = d.dqdd_dqd[(i, j)] - d.dqdd_dtau[(i, j)] * ws.damping[j];
        }
    }
    ws.kv.fill(0.0);
    mul_add(&mut ws.kv, &ws.data.derivatives.dqdd_dq, &ws.xq);
    mul_add(&mut ws.kv, &ws.fv, &ws.xv);
    for j in 0..n {
        let m = ws.mask[j];
        if m != 0.0 {
            for i in 0..n {
                ws.kv[(i, 2 * n + j)] += ws.data.derivatives.dqdd_dtau[(i, j)] * m;
            }
        }
    }
    Ok(())
}

/// The projections' derivatives at the projected point (docs/derivatives.md §8.2), from the
/// integrated `Q̃ = ∂q̃/∂z` (`ws.sum_q`) and `Ṽ = ∂q̃̇/∂z` (`ws.sum_v`), with `A*` at `q_{k+1}`
/// as the velocity projection left it:
///
/// - configuration: `Q⁺ = N Q̃`, `N = 1 − A*ᵀ (A* A*ᵀ)⁻¹ A*` (the converged Newton projection);
/// - velocity: `q̇⁺ = N q̃̇`, so `V⁺ = W − A*ᵀ (A* A*ᵀ)⁻¹ (A* W + B Q⁺)`, `W = Ṽ − G Q⁺`, with
///   `B = ∂(A* w)/∂q` at `w = q̇⁺` and `G = ∂(A*ᵀ y)/∂q` at `y = (A* A*ᵀ)⁻¹ A* q̃̇`.
fn projections(plant: &DualArmModel, ws: &mut StepDerivatives) -> Result<(), ClosedChainError> {
    let n = plant.dof();
    let sign = [-1.0, 1.0];
    let StepDerivatives { q: _, qd, dx_dx, dx_du, data, points, v_raw, sum_q, sum_v, g, c, w, a6, b6, .. } = ws;
    // The velocity projection factored the same matrix.
    let ch = gram(&data.a_star)?;
    let mut aq = Vec6::zeros();
    for j in 0..n {
        aq += data.a_star.fixed_view::<6, 1>(0, j) * v_raw[j];
    }
    let y = ch.solve(&aq);
    // B per arm, from the point fixed on tool i at the object's centre of mass; then G.
    let zero = Vec6::zeros();
    for i in 0..2 {
        let range = plant.range(i);
        let (arm, ad) = (plant.arm(i), &mut data.arms[i]);
        velocities_accelerations(arm, ad, &qd[range.clone()], None, zero);
        let p = ad.tool_pose.translation - data.r[i];
        let pt = &mut points[i];
        point_derivatives_after_motion(arm, ad, &p, &zero, pt);
        for j in 0..range.len() {
            let col = pt.dvel_dq.fixed_view::<6, 1>(0, j) * sign[i];
            b6.set_column(range.start + j, &col);
        }
    }
    constraint_force_derivative(plant, data, &y, g);
    // Q⁺ = N C Q̃.
    let cols = 3 * n;
    w.fill(0.0);
    mul_add(w, c, sum_q);
    sum_q.copy_from(w);
    project_columns(&data.a_star, &ch, sum_q, a6, false);
    // W = Ṽ − G Q⁺, then V⁺ = W − A*ᵀ M⁻¹ (A* W + B Q⁺).
    w.copy_from(sum_v);
    mul_sub(w, g, sum_q);
    a6.fill(0.0);
    mul_add(a6, b6, sum_q);
    project_columns(&data.a_star, &ch, w, a6, true);
    for col in 0..cols {
        for r in 0..n {
            let (dq, dv) = (sum_q[(r, col)], w[(r, col)]);
            if col < 2 * n {
                dx_dx[(r, col)] = dq;
                dx_dx[(n + r, col)] = dv;
            } else {
                dx_du[(r, col - 2 * n)] = dq;
                dx_du[(n + r, col - 2 * n)] = dv;
            }
        }
    }
    Ok(())
}

/// `A* A*ᵀ` factored, formed as the projections form it (lower triangle over the columns of
/// `A*`, mirrored), so that it factors exactly when theirs did.
fn gram(a_star: &DMatrix<f64>) -> Result<nalgebra::Cholesky<f64, nalgebra::U6>, ClosedChainError> {
    // The projection just factored the same matrix: a failure here is its own error.
    gram6(a_star_gram(a_star)).ok_or(ClosedChainError::RankDeficient { rank: 5 })
}

/// `G = ∂(A*ᵀ y)/∂q` at a fixed `y` (N12 × N12, block-diagonal per arm): arm i's columns of
/// `A*ᵀ y` are `J'_iᵀ φ` with `φ = ±y` a wrench at the object's centre of mass as tool i
/// carries it; `∂(J'ₖᵀφ)/∂qⱼ = −[k > j] Sₖᵀ (Sⱼ ×_f φ_O) + σₖ · (J'ⱼ,lin × φ_F)`
/// (docs/derivatives.md §7.2), from the arms' kinematics and `J'_i` in `data`.
fn constraint_force_derivative(plant: &DualArmModel, data: &DualArmData, y: &Vec6, g: &mut DMatrix<f64>) {
    let sign = [-1.0, 1.0];
    g.fill(0.0);
    for i in 0..2 {
        let range = plant.range(i);
        let ad = &data.arms[i];
        let phi = y * sign[i];
        let pc = ad.tool_pose.translation - data.r[i];
        let phi_o = vec6(&lin(&phi), &(ang(&phi) + pc.cross(&lin(&phi))));
        let jp = &data.j_prime[i];
        for j in 0..range.len() {
            let chi = cross_force(&ad.s[j], &phi_o);
            let mu = Vector3::new(jp[(0, j)], jp[(1, j)], jp[(2, j)]).cross(&lin(&phi));
            for k in 0..range.len() {
                let sk = &ad.s[k];
                let mut v = ang(sk).dot(&mu);
                if k > j {
                    v -= sk.dot(&chi);
                }
                g[(range.start + k, range.start + j)] = v;
            }
        }
    }
}

/// `J_l⁻¹(θ)`, the inverse left Jacobian of SO(3): `log(exp(δ) R) = log R + J_l⁻¹(log R) δ`.
fn left_jacobian_inverse(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = theta.norm_squared();
    let t = t2.sqrt();
    let k = if t < 1e-4 { 1.0 / 12.0 + t2 / 720.0 } else { 1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin()) };
    let s = skew(theta);
    Matrix3::identity() - s * 0.5 + s * s * k
}

/// `C = ∂T/∂q` at `q̃` modulo `range(A*ᵀ)`, `T(q) = q − A*ᵀ (A* A*ᵀ)⁻¹ L̃ e(q)` the Newton step
/// of the projection (docs/derivatives.md §8.2): `C = 1 − A*ᵀ (A* A*ᵀ)⁻¹ L̃ ∂e/∂q − G(y_e)`,
/// `y_e = (A* A*ᵀ)⁻¹ L̃ e`, everything at `q̃` (the arms' kinematics in `ws.data`, as the closure
/// error left them). The converged projection's derivative is `N C` to O(‖e‖²), with N at
/// the projected point. Into `ws.c`. Allocates nothing.
fn newton_step_derivative(plant: &DualArmModel, ws: &mut StepDerivatives, e: &Vec6) {
    let n = plant.dof();
    let StepDerivatives { data, c, g, .. } = ws;
    for i in 0..2 {
        jacobian_from_kinematics(plant.arm(i), &mut data.arms[i]);
    }
    constraint_jacobians(plant, data);
    let Ok(ch) = gram(&data.a_star) else {
        // A* A*ᵀ singular at q̃: the projections that follow fail on the same matrix, with
        // their own error (the rank of A*); C is not used.
        c.fill_with_identity();
        return;
    };
    let r2 = data.r[1];
    let el = vec6(&(lin(e) + r2.cross(&ang(e))), &ang(e));
    let ye = ch.solve(&el);
    constraint_force_derivative(plant, data, &ye, g);
    // ∂e/∂q: e = [p₂ − p_d; log(R₂ R_dᵀ)], X_d = X_E1 G₁⁻¹ G₂ carried by tool 1.
    let obj = plant.object();
    let xd = data.arms[0].tool_pose * obj.grasp(0).inverse() * *obj.grasp(1);
    let rot = data.arms[1].tool_pose.rotation * xd.rotation.transpose();
    let jl = left_jacobian_inverse(&ang(e));
    let lever = xd.translation - data.arms[0].tool_pose.translation;
    for i in 0..2 {
        let range = plant.range(i);
        let jac = &data.arms[i].jacobian;
        for j in 0..range.len() {
            let (jl_j, ja_j) = (Vector3::new(jac[(0, j)], jac[(1, j)], jac[(2, j)]), Vector3::new(jac[(3, j)], jac[(4, j)], jac[(5, j)]));
            let (de_lin, de_ang) = if i == 0 { (-(jl_j + ja_j.cross(&lever)), -(jl * (rot * ja_j))) } else { (jl_j, jl * ja_j) };
            let col = ch.solve(&vec6(&(de_lin + r2.cross(&de_ang)), &de_ang));
            let g_col = range.start + j;
            for k in 0..n {
                let v = if k == g_col { 1.0 } else { 0.0 };
                c[(k, g_col)] = v - data.a_star.fixed_view::<6, 1>(0, k).dot(&col) - g[(k, g_col)];
            }
        }
    }
}

/// `x ← x − A*ᵀ M⁻¹ (A* x + extra)` for every column of `x` (M = A* A*ᵀ factored by `ch`);
/// `extra` is `scratch`'s column when `add`, zero otherwise (`scratch`: 6 × cols).
fn project_columns(a: &DMatrix<f64>, ch: &nalgebra::Cholesky<f64, nalgebra::U6>, x: &mut DMatrix<f64>, scratch: &DMatrix<f64>, add: bool) {
    let n = x.nrows();
    for c in 0..x.ncols() {
        let mut ax = if add { scratch.fixed_view::<6, 1>(0, c).into_owned() } else { Vec6::zeros() };
        for j in 0..n {
            let v = x[(j, c)];
            if v != 0.0 {
                ax += a.fixed_view::<6, 1>(0, j) * v;
            }
        }
        let z = ch.solve(&ax);
        for j in 0..n {
            x[(j, c)] -= a.fixed_view::<6, 1>(0, j).dot(&z);
        }
    }
}

/// `out += a b` (column-major loops, zeros of `b` skipped: nalgebra's `gemm` may allocate
/// packing buffers).
fn mul_add(out: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    mul_scaled(out, a, b, 1.0);
}

/// `out −= a b`.
fn mul_sub(out: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    mul_scaled(out, a, b, -1.0);
}

/// `out += α a b`.
fn mul_scaled(out: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>, alpha: f64) {
    let (rows, inner) = (a.nrows(), a.ncols());
    let (a, b) = (a.as_slice(), b.as_slice());
    for (oc, bc) in out.as_mut_slice().chunks_exact_mut(rows).zip(b.chunks_exact(inner)) {
        for (k, &bk) in bc.iter().enumerate() {
            if bk != 0.0 {
                let t = alpha * bk;
                for (o, &x) in oc.iter_mut().zip(&a[k * rows..(k + 1) * rows]) {
                    *o += x * t;
                }
            }
        }
    }
}
