//! The exact derivatives of the decoupled law's torque (docs/derivatives.md §11) with respect
//! to the state `(q, q̇)`, the references of the call (the object pose sample and `ε_d`) and the
//! internal-force integral it starts from, for the default force policy and two arms.
//!
//! With its own model the law is the closed chain's inverse dynamics at the commanded motion:
//! `τ = ID(q, q̇, u, τ₁ˢ) + D q̇`, `ID = D* q̈ + C + H_A* + H_B* q̇ + A*ᵀ ε` (the first KKT row of
//! the forward dynamics plus τ), `u = T⁻¹ [−Ȧ* q̇; τ₂ˢ − Ḃ q̇]`. So
//! `dτ = ∂ID/∂x|_(q̈, ε) + D* du + A*ᵀ dτ₁ˢ`, with `∂ID/∂x` the KKT residual's partials the
//! forward-dynamics derivatives already form, and `du` from differentiating `T u = [−Ȧ* q̇;
//! τ₂ˢ − Ḃ q̇]`, whose rows are the object's acceleration as each arm carries it at `q̈ = u`
//! (§6's point derivatives). Allocates nothing after [`ControllerDerivatives::new`].

use super::{law_two, DecoupledController, MotionReduction};
use crate::closed_chain::derivatives::{kkt_partials, mul_into};
use crate::closed_chain::terms::d_star_mul;
use crate::closed_chain::{reduce, ClosedChainError, DualArmData, DualArmModel, Reduction};
use crate::control::reference::PoseSample;
use crate::kinematics::so3_left_jacobian_inverse;
use crate::spatial::{ang, lin, log3, vec6, Vec6};
use nalgebra::{DMatrix, DVector, Vector3};

/// The pose sample's columns among the reference inputs ([`ControllerDerivatives::dtau_dref`]):
/// the object position `p_d` (3), its orientation as a world rotation vector `δθ` applied as
/// `R_d ← exp([δθ]×) R_d` (3), the twist `v_d` (6) and the acceleration `a_d` (6). The
/// internal-wrench reference `ε_d` in the object frame (6(k − 1), the
/// [`crate::control::WrenchReference`]s' values) follows them.
pub const POSE_INPUTS: usize = 18;

/// The decoupled law's torque at one call and its derivatives
/// ([`DecoupledController::torque_derivatives`]), with the buffers that compute them. Row =
/// torque entry (N12), column = input entry, as Pinocchio's derivatives. Allocates only in
/// [`Self::new`].
#[derive(Debug)]
pub struct ControllerDerivatives {
    /// The torque the call commands (N12): bit for bit [`DecoupledController::torque`]'s at the
    /// same time, state, sensor reading and run state.
    pub tau: DVector<f64>,
    /// `∂τ/∂q` (N12 × N12).
    pub dtau_dq: DMatrix<f64>,
    /// `∂τ/∂q̇` (N12 × N12).
    pub dtau_dqd: DMatrix<f64>,
    /// `∂τ/∂r` (N12 × ([`POSE_INPUTS`] + 6(k − 1))): the pose sample's columns, then `ε_d`'s.
    pub dtau_dref: DMatrix<f64>,
    /// `∂τ/∂I` (N12 × 6): the integral `∫ (ε_d − ε_m) dt` (world) the call starts from, held
    /// as an extra state (the call adds `(ε_d − ε_m) Δt` to it when wrenches are measured).
    pub dtau_dintegral: DMatrix<f64>,
    /// The commanded joint acceleration `u = T⁻¹ [−Ȧ* q̇; τ₂ˢ − Ḃ q̇]` (N12).
    pub u: DVector<f64>,
    /// `τ₁ˢ = ε_d + K_i I` (6, world) with the integral after this call's update.
    pub tau1s: Vec6,
    model: DualArmModel,
    data: DualArmData,
    red: Reduction,
    tau_law: DVector<f64>,
    t_rhs: DVector<f64>,
    /// `∂u/∂z` (N12 × (2·N12 + 18)), z = (q, q̇, the pose sample), its right-hand side, and
    /// `∂τ₁ˢ/∂q`, `∂τ₁ˢ/∂ε_ref` (6 × N12, 6 × 6).
    du: DMatrix<f64>,
    rhs: DMatrix<f64>,
    dt1_dq: DMatrix<f64>,
    dt1_deps: DMatrix<f64>,
    col: Vec<f64>,
    out_col: Vec<f64>,
    /// `A*ᵀ ∂τ₁ˢ/∂q` (N12 × N12) and `A*ᵀ ∂τ₁ˢ/∂ε_ref` (N12 × 6).
    at_dq: DMatrix<f64>,
    at_deps: DMatrix<f64>,
}

impl ControllerDerivatives {
    /// Buffers for `controller` (a copy of its model, whose load distribution each call sets
    /// from the schedule, and workspaces of its sizes).
    pub fn new(controller: &DecoupledController) -> Self {
        let model = controller.model.clone();
        let n = model.dof();
        let m = model.constraint_dim();
        let cols = 2 * n + 18;
        let mut red = Reduction::new(&model);
        red.kind = controller.red.kind;
        red.selection = controller.red.selection.clone();
        Self {
            tau: DVector::zeros(n),
            dtau_dq: DMatrix::zeros(n, n),
            dtau_dqd: DMatrix::zeros(n, n),
            dtau_dref: DMatrix::zeros(n, 18 + m),
            dtau_dintegral: DMatrix::zeros(n, m),
            u: DVector::zeros(n),
            tau1s: Vec6::zeros(),
            data: DualArmData::new(&model),
            red,
            tau_law: DVector::zeros(n),
            t_rhs: DVector::zeros(n),
            du: DMatrix::zeros(n, cols),
            rhs: DMatrix::zeros(n, cols),
            dt1_dq: DMatrix::zeros(m, n),
            dt1_deps: DMatrix::zeros(m, m),
            col: vec![0.0; n],
            out_col: vec![0.0; n],
            at_dq: DMatrix::zeros(n, n),
            at_deps: DMatrix::zeros(n, m),
            model,
        }
    }

    /// The joint count N12 the buffers are sized for.
    pub fn dof(&self) -> usize {
        self.tau.len()
    }
}

impl DecoupledController {
    /// The torque this controller would command at time `t`, state `(q, q̇)` (N12 each) with
    /// the wrist wrenches `measured` (one per arm, as [`Self::torque_measured`]) and its
    /// current run state (integral, time of the last measured call), and the exact
    /// derivatives of that torque with respect to q, q̇, the references of the call and the
    /// integral it starts from (docs/derivatives.md §11), into `ws` (made for this
    /// controller). The controller does not change. Errors: a chain of k ≠ 2 arms
    /// ([`ClosedChainError::NeedsTwoArms`]), a force policy other than the default (its `ε_d`
    /// is a program's solution: [`ClosedChainError::NoDerivatives`]), and the law's own (a
    /// singular T, a `c₁` schedule value outside (0, 1)). The measured wrenches are held fixed
    /// (they are the previous step's). Allocates nothing. Wrong lengths panic, as in
    /// [`Self::torque`].
    #[track_caller]
    pub fn torque_derivatives<'w>(&self, t: f64, q: &[f64], qd: &[f64], measured: Option<&[Vec6]>, ws: &'w mut ControllerDerivatives) -> Result<&'w ControllerDerivatives, ClosedChainError> {
        let reference = self.pose.sample(t);
        let eps_ref = self.eps_ref.sample(t);
        self.torque_derivatives_with(t, q, qd, measured, &reference, &eps_ref, ws)
    }

    /// [`Self::torque_derivatives`] with the references of the call given instead of sampled
    /// at `t`: the object pose sample and arm 2's internal-wrench reference `ε_d` (object
    /// frame). With the samples of `t` it is the same call, bit for bit.
    #[allow(clippy::too_many_arguments)]
    #[track_caller]
    pub fn torque_derivatives_with<'w>(&self, t: f64, q: &[f64], qd: &[f64], measured: Option<&[Vec6]>, reference: &PoseSample, eps_ref: &Vec6, ws: &'w mut ControllerDerivatives) -> Result<&'w ControllerDerivatives, ClosedChainError> {
        let k = self.model.arm_count();
        if k != 2 {
            return Err(ClosedChainError::NeedsTwoArms { what: "the decoupled controller's torque derivatives", got: k });
        }
        if !self.policy.is_default() {
            return Err(ClosedChainError::NoDerivatives { what: "a force policy that solves a program (only the fixed reference and schedule)" });
        }
        let n = self.model.dof();
        crate::algorithms::check_len("q", n, q.len());
        crate::algorithms::check_len("qd", n, qd.len());
        crate::algorithms::check_len("ws", n, ws.dof());
        if let Some(f) = measured {
            crate::algorithms::check_len("measured", k, f.len());
        }
        let c1 = self.c1.sample(t);
        ws.model.set_c1(c1)?;
        let ControllerDerivatives { tau, dtau_dq, dtau_dqd, dtau_dref, dtau_dintegral, u, tau1s, model, data, red, tau_law, t_rhs, du, rhs, dt1_dq, dt1_deps, col, out_col, at_dq, at_deps } = &mut *ws;
        let model = &*model;
        // The law, as `control_law` computes it at k = 2 (the same operations in the same order).
        reduce(model, data, q, qd, &self.choice, red)?;
        let x = data.object_pose;
        let g = &self.gains;
        let e_rot = reference.pose.rotation * x.rotation.transpose();
        let pose_error = vec6(&(reference.pose.translation - x.translation), &log3(&e_rot));
        let offset = match self.kind {
            MotionReduction::Object => 6,
            MotionReduction::Joints => 0,
        };
        // τ₂ˢ − Ḃ q̇ into the lower rows of T's right-hand side.
        for kk in 0..offset {
            let v = reference.accel[kk] + g.kd[kk] * (reference.twist[kk] - red.nu[kk]) + g.kp[kk] * pose_error[kk];
            t_rhs[6 + kk] = v - red.b_dot_qd[kk];
        }
        for (kk, &j) in red.selection.iter().enumerate() {
            let v = g.posture_kp * (self.posture[kk] - q[j]) - g.posture_kd * red.nu[offset + kk];
            t_rhs[6 + offset + kk] = v - red.b_dot_qd[offset + kk];
        }
        for kk in 0..6 {
            t_rhs[kk] = -data.a_star_dot_qd[kk];
        }
        let rot = x.rotation;
        let ed = vec6(&(rot * lin(eps_ref)), &(rot * ang(eps_ref)));
        let c = [model.c()[0], model.c()[1]];
        let em = measured.map(|f| data.l[1] * f[1] * c[0] - data.l[0] * f[0] * c[1]);
        let mut integral = Vec6::from_column_slice(self.integral.as_slice());
        let mut dt = 0.0;
        if let (Some(em), Some(t0)) = (em, self.last_time) {
            integral += (ed - em) * (t - t0);
            dt = t - t0;
        }
        *tau1s = ed + g.ki.component_mul(&integral);
        red.solve(t_rhs.as_slice(), u.as_mut_slice());
        law_two(model, data, u, true, tau1s, tau_law);
        tau.copy_from(tau_law);
        Self::add_damping(&self.damping, qd, tau);

        // ∂u/∂z, z = (q, q̇, p_d, δθ, v_d, a_d): T du = [−∂(A* u + Ȧ* q̇); ∂τ₂ˢ − ∂(B u + Ḃ q̇)]
        // at fixed u, the constraint rows from the KKT partials at q̈ = u.
        kkt_partials(model, data, q, qd, tau_law.as_slice())?;
        let d = &data.derivatives;
        rhs.fill(0.0);
        for j in 0..n {
            for r in 0..6 {
                rhs[(r, j)] = -d.r2_dq[(r, j)];
                rhs[(r, n + j)] = -d.r2_dqd[(r, j)];
            }
        }
        let jl = so3_left_jacobian_inverse(&ang(&pose_error));
        if self.kind == MotionReduction::Object {
            // Rows of ν_c = G q̇ = Σ c_i v_i with rate Σ c_i a_i (the object's centre of mass as
            // arm i carries it), e = [p_d − p; log(R_d Rᵀ)] with the pose carried by arm 1.
            for i in 0..2 {
                let range = model.range(i);
                let pt = &d.points[i];
                for jj in 0..range.len() {
                    let j = range.start + jj;
                    let (mut de_l, mut de_a) = (Vector3::zeros(), Vector3::zeros());
                    if i == 0 {
                        let jp = &data.j_prime[0];
                        de_l = -Vector3::new(jp[(0, jj)], jp[(1, jj)], jp[(2, jj)]);
                        de_a = -(jl * (e_rot * Vector3::new(jp[(3, jj)], jp[(4, jj)], jp[(5, jj)])));
                    }
                    let de = vec6(&de_l, &de_a);
                    for r in 0..6 {
                        rhs[(6 + r, j)] += -c[i] * g.kd[r] * pt.dvel_dq[(r, jj)] + g.kp[r] * de[r] - c[i] * pt.dacc_dq[(r, jj)];
                        rhs[(6 + r, n + j)] += -c[i] * pt.dacc_dqd[(r, jj)];
                    }
                }
            }
            for j in 0..n {
                for r in 0..6 {
                    rhs[(6 + r, n + j)] += -g.kd[r] * data.object_jacobian[(r, j)];
                }
            }
            let z = 2 * n;
            for r in 0..3 {
                rhs[(6 + r, z + r)] = g.kp[r];
                for s in 0..3 {
                    rhs[(9 + r, z + 3 + s)] = g.kp[3 + r] * jl[(r, s)];
                }
            }
            for r in 0..6 {
                rhs[(6 + r, z + 6 + r)] = g.kd[r];
                rhs[(6 + r, z + 12 + r)] = 1.0;
            }
        }
        for (kk, &j) in red.selection.iter().enumerate() {
            rhs[(6 + offset + kk, j)] -= g.posture_kp;
            rhs[(6 + offset + kk, n + j)] -= g.posture_kd;
        }
        for cc in 0..rhs.ncols() {
            col.copy_from_slice(&rhs.as_slice()[cc * n..(cc + 1) * n]);
            red.solve(col, out_col);
            du.as_mut_slice()[cc * n..(cc + 1) * n].copy_from_slice(out_col);
        }
        // τ₁ˢ = ε_d + K_i (I + Δt (ε_d − ε_m)): ε_d = blockdiag(R, R) ε_ref turns with arm 1's
        // tool; ε_m = c₁ L₂ f₂ − c₂ L₁ f₁ with L_i f = [f; m + r_i × f], r_i turning with tool i.
        dt1_dq.fill(0.0);
        let gain = Vec6::from_fn(|a, _| 1.0 + g.ki[a] * dt);
        for i in 0..2 {
            let range = model.range(i);
            let jp = &data.j_prime[i];
            for jj in 0..range.len() {
                let w = Vector3::new(jp[(3, jj)], jp[(4, jj)], jp[(5, jj)]);
                let mut dcol = Vec6::zeros();
                if i == 0 {
                    dcol += vec6(&w.cross(&lin(&ed)), &w.cross(&ang(&ed))).component_mul(&gain);
                }
                if let (Some(f), true) = (measured, dt != 0.0) {
                    let share = if i == 0 { -c[1] } else { c[0] };
                    let dm = w.cross(&data.r[i]).cross(&lin(&f[i])) * share;
                    dcol -= vec6(&Vector3::zeros(), &dm).component_mul(&g.ki) * dt;
                }
                dt1_dq.set_column(range.start + jj, &dcol);
            }
        }
        dt1_deps.fill(0.0);
        for a in 0..3 {
            for b in 0..3 {
                dt1_deps[(a, b)] = gain[a] * rot[(a, b)];
                dt1_deps[(3 + a, 3 + b)] = gain[3 + a] * rot[(a, b)];
            }
        }
        // dτ = ∂ID/∂x + D* du + A*ᵀ dτ₁ˢ (+ the damping compensation's D in ∂τ/∂q̇).
        mul_into(at_dq, 1.0, &data.a_star, true, dt1_dq, 0.0);
        mul_into(at_deps, 1.0, &data.a_star, true, dt1_deps, 0.0);
        for cc in 0..rhs.ncols() {
            d_star_mul(model, data, &du.as_slice()[cc * n..(cc + 1) * n], out_col);
            let target = if cc < n {
                &mut dtau_dq.as_mut_slice()[cc * n..(cc + 1) * n]
            } else if cc < 2 * n {
                &mut dtau_dqd.as_mut_slice()[(cc - n) * n..(cc - n + 1) * n]
            } else {
                &mut dtau_dref.as_mut_slice()[(cc - 2 * n) * n..(cc - 2 * n + 1) * n]
            };
            target.copy_from_slice(out_col);
        }
        let d = &data.derivatives;
        for j in 0..n {
            for r in 0..n {
                dtau_dq[(r, j)] += d.r1_dq[(r, j)] + at_dq[(r, j)];
                dtau_dqd[(r, j)] += d.r1_dqd[(r, j)];
            }
        }
        if let Some(damp) = &self.damping {
            for (j, &dj) in damp.iter().enumerate() {
                dtau_dqd[(j, j)] += dj;
            }
        }
        for j in 0..6 {
            for r in 0..n {
                dtau_dref[(r, 18 + j)] = at_deps[(r, j)];
                dtau_dintegral[(r, j)] = data.a_star[(j, r)] * g.ki[j];
            }
        }
        Ok(ws)
    }
}
