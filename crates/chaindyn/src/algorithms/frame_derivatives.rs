//! Derivatives of the motion of a point carried by the arm's last body (the tool frame's origin
//! or any point fixed on the tool, e.g. a held object's centre of mass) with respect to the
//! joint state: its velocity `[ṗ; ω]` and classical acceleration `[p̈; ω̇]`, world-aligned
//! (docs/derivatives.md §6). With respect to `q̇` (velocity) and `q̈` (acceleration) the
//! derivative is the point's Jacobian; with respect to `q` the pose itself moves by the same
//! Jacobian (`δp = J_lin δq`, `δR = S(J_ang δq) R`), and the rest is computed here. Allocates
//! nothing.

use super::check_len;
use super::kinematics::{forward_kinematics, velocities_accelerations};
use crate::data::Data;
use crate::model::Model;
use crate::spatial::{ang, cross_motion, lin, vec6, Vec6};
use nalgebra::{DMatrix, Vector3};

/// The results of [`point_derivatives`] for one arm (6 × n matrices, row = output entry,
/// column = joint, world-aligned at the point).
#[derive(Clone, Debug)]
pub struct PointDerivatives {
    /// The point in world coordinates.
    pub position: Vector3<f64>,
    /// `[ṗ; ω]`.
    pub velocity: Vec6,
    /// `[p̈; ω̇]` (classical: the acceleration of the point, and the body's angular
    /// acceleration).
    pub acceleration: Vec6,
    /// The point's Jacobian `J = ∂[ṗ; ω]/∂q̇ = ∂[p̈; ω̇]/∂q̈`; also the pose's derivative:
    /// `∂p/∂q = J_lin`, `∂R/∂qⱼ = S(J_ang,j) R`.
    pub jacobian: DMatrix<f64>,
    /// `∂[ṗ; ω]/∂q` (the Jacobian's derivative applied to `q̇`).
    pub dvel_dq: DMatrix<f64>,
    /// `∂[p̈; ω̇]/∂q` (of `J q̈ + J̇ q̇`).
    pub dacc_dq: DMatrix<f64>,
    /// `∂[p̈; ω̇]/∂q̇` (of `J̇ q̇`).
    pub dacc_dqd: DMatrix<f64>,
}

impl PointDerivatives {
    /// Buffers sized for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.dof();
        Self {
            position: Vector3::zeros(),
            velocity: Vec6::zeros(),
            acceleration: Vec6::zeros(),
            jacobian: DMatrix::zeros(6, n),
            dvel_dq: DMatrix::zeros(6, n),
            dacc_dq: DMatrix::zeros(6, n),
            dacc_dqd: DMatrix::zeros(6, n),
        }
    }
}

/// Derivatives of the velocity and classical acceleration of the point at `offset` in the
/// tool frame (`offset = 0`: the tool origin) at `(q, q̇, q̈)`, into `out`
/// (docs/derivatives.md §6). Also leaves the kinematics, velocities and accelerations (without
/// gravity) in `data`. Allocates nothing. `out` must be sized for `model`
/// ([`PointDerivatives::new`]); a wrong size panics, as a wrong length of `q` does.
#[track_caller]
pub fn point_derivatives(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], qdd: &[f64], offset: &Vector3<f64>, out: &mut PointDerivatives) {
    check_len("qdd", model.dof(), qdd.len());
    check_len("out", model.dof(), out.jacobian.ncols());
    forward_kinematics(model, data, q);
    velocities_accelerations(model, data, qd, Some(qdd), Vec6::zeros());
    let p = data.tool_pose.act_point(offset);
    point_derivatives_after_motion(model, data, &p, &Vec6::zeros(), out);
}

/// [`point_derivatives`] for the world point `p` fixed on the last body, after the kinematics
/// and a velocity/acceleration pass (`data.v`, `data.a`) whose base acceleration was `a_base`
/// (e.g. RNEA's `[−g; 0]`, subtracted here: the derivatives are of the true acceleration).
pub(crate) fn point_derivatives_after_motion(model: &Model, data: &Data, p: &Vector3<f64>, a_base: &Vec6, out: &mut PointDerivatives) {
    let n = model.dof();
    let (v, a) = (data.v[n - 1], data.a[n - 1] - a_base);
    let (w, alpha) = (ang(&v), ang(&a));
    let pdot = lin(&v) + w.cross(p);
    let pddot = lin(&a) + alpha.cross(p) + w.cross(&pdot);
    out.position = *p;
    out.velocity = vec6(&pdot, &w);
    out.acceleration = vec6(&pddot, &alpha);
    // The classical velocity and acceleration of p when the tip body's spatial velocity and
    // acceleration (at the world origin) change by dv, da with p held.
    let motion = |dv: &Vec6, da: &Vec6| {
        let dpdot = lin(dv) + ang(dv).cross(p);
        let dpddot = lin(da) + ang(da).cross(p) + ang(dv).cross(&pdot) + w.cross(&dpdot);
        (dpdot, dpddot)
    };
    let (mut v_prev, mut a_prev) = (Vec6::zeros(), Vec6::zeros());
    for j in 0..n {
        let s = data.s[j];
        let sigma = ang(&s);
        // Seen from body j, the parent's motion turns by −Sⱼ: δv = ψ, δa = c + ψ ×ₘ v
        // (docs/derivatives.md §2); then the whole subtree turns back by Sⱼ.
        let psi = cross_motion(&v_prev, &s);
        let c = cross_motion(&a_prev, &s) + cross_motion(&v_prev, &psi);
        let (dpdot, dpddot) = motion(&psi, &(c + cross_motion(&psi, &v)));
        let dvel = vec6(&(sigma.cross(&pdot) + dpdot), &(sigma.cross(&w) + ang(&psi)));
        let da_ang = ang(&c) + ang(&cross_motion(&psi, &v));
        let dacc = vec6(&(sigma.cross(&pddot) + dpddot), &(sigma.cross(&alpha) + da_ang));
        // q̇ⱼ: δv = Sⱼ, δa = Sⱼ ×ₘ v + 2ψ, nothing turns.
        let da = cross_motion(&s, &v) + psi * 2.0;
        let (jv, dpddot_qd) = motion(&s, &da);
        let jcol = vec6(&jv, &sigma);
        let dacc_qd = vec6(&dpddot_qd, &ang(&da));
        out.jacobian.fixed_view_mut::<6, 1>(0, j).copy_from(&jcol);
        out.dvel_dq.fixed_view_mut::<6, 1>(0, j).copy_from(&dvel);
        out.dacc_dq.fixed_view_mut::<6, 1>(0, j).copy_from(&dacc);
        out.dacc_dqd.fixed_view_mut::<6, 1>(0, j).copy_from(&dacc_qd);
        v_prev = data.v[j];
        a_prev = data.a[j] - a_base;
    }
}
