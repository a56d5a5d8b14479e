//! Environments with their true dynamics (the simulator's knowledge; the controller never
//! sees them): `aᵉ = Φᵉ fᶜ + bᵉ` (Featherstone eq. (2)) at the contact point P, spatial,
//! world-aligned, `[linear; angular]`, with `fᶜ` the wrench the robot exerts on the
//! environment's contact body at P.
//!
//! - [`Environment::Fixed`]: a fixed body, `Φᵉ = 0`, `bᵉ = 0`, `vᵉ = 0`.
//! - [`Environment::FreeBody`]: one free rigid body under gravity ([`RigidBody`]).
//! - [`Environment::Passive`]: a passive articulated mechanism loaded from URDF (a [`Model`],
//!   whose tool frame is the contact body) with joint springs and dampers,
//!   `τ_p = −K (q − q_rest) − B q̇`:
//!   `Φᵉ = X Jₑ Dₑ⁻¹ Jₑᵀ Xᵀ`, `bᵉ = X [(J̇ₑq̇ₑ)_spatial + Jₑ Dₑ⁻¹ (τ_p − Cₑ)]`, where `Jₑ` is
//!   the world-aligned Jacobian at the mechanism's tool origin E and
//!   `X = [[1, −S(P − E)], [0, 1]]` moves motion vectors from E to P.
//!
//! State layout (`q` positions, `v` velocities): fixed — none; free body — `q = [o; quaternion
//! (w, x, y, z)]` (7), `v = [ȯ; ω]` (6, world); passive — joint positions and rates.

use super::rigid_body::RigidBody;
use crate::algorithms::dynamics::solve_in_place;
use crate::algorithms::op_space;
use crate::data::Data;
use crate::contact::ContactError;
use crate::model::Model;
use crate::spatial::{ang, lin, skew, vec6, Vec6, SE3};
use faer::{MatMut, MatRef, Par};
use nalgebra::{DVector, Matrix3, Matrix6, Quaternion, UnitQuaternion, Vector3};

/// A passive articulated mechanism: joint springs (stiffness, rest position) and viscous
/// dampers on every joint of `model`.
#[derive(Clone, Debug, PartialEq)]
pub struct PassiveMechanism {
    model: Model,
    stiffness: Vec<f64>,
    rest: Vec<f64>,
    damping: Vec<f64>,
}

impl PassiveMechanism {
    /// `stiffness` and `rest` (one per joint; URDF has no springs) and `damping` (one per
    /// joint, or `None` for the URDF's `<dynamics damping>`). Stiffness and damping must be
    /// finite and ≥ 0 ([`ContactError::Negative`]), rest positions finite.
    pub fn new(model: Model, stiffness: Vec<f64>, rest: Vec<f64>, damping: Option<Vec<f64>>) -> Result<Self, ContactError> {
        let n = model.dof();
        let damping = damping.unwrap_or_else(|| model.joints().iter().map(|j| j.damping).collect());
        for (what, v) in [("stiffness", &stiffness), ("rest", &rest), ("damping", &damping)] {
            if v.len() != n {
                return Err(ContactError::OptionLength { what, expected: n, got: v.len() });
            }
        }
        for (what, v) in [("stiffness", &stiffness), ("damping", &damping)] {
            if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !(x.is_finite() && **x >= 0.0)) {
                return Err(ContactError::Negative { what, index, value });
            }
        }
        if let Some((index, &value)) = rest.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(ContactError::NotFinite { what: "rest", index, value });
        }
        Ok(Self { model, stiffness, rest, damping })
    }
    /// The mechanism's model.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// Joint spring stiffnesses `K` (one per joint).
    pub fn stiffness(&self) -> &[f64] {
        &self.stiffness
    }
    /// Spring rest positions `q_rest` (one per joint).
    pub fn rest(&self) -> &[f64] {
        &self.rest
    }
    /// Viscous joint damping `B` (one per joint).
    pub fn damping(&self) -> &[f64] {
        &self.damping
    }
    /// The same mechanism with other springs/rest positions (checked as in `new`).
    pub fn with_springs(&self, stiffness: Vec<f64>, rest: Vec<f64>) -> Result<Self, ContactError> {
        Self::new(self.model.clone(), stiffness, rest, Some(self.damping.clone()))
    }
    /// Passive torques `τ_p = −K (q − q_rest) − B q̇` into `out`.
    pub fn passive_torques(&self, q: &[f64], qd: &[f64], out: &mut [f64]) {
        for i in 0..self.model.dof() {
            out[i] = -self.stiffness[i] * (q[i] - self.rest[i]) - self.damping[i] * qd[i];
        }
    }
}

/// An environment body and the mechanism it belongs to.
#[derive(Clone, Debug, PartialEq)]
pub enum Environment {
    /// A fixed body at the given world pose.
    Fixed {
        /// World pose of the body.
        pose: SE3,
    },
    /// One free rigid body under gravity `gravity`.
    FreeBody {
        /// The body.
        body: RigidBody,
        /// Gravity (world, m/s²).
        gravity: Vector3<f64>,
    },
    /// A passive mechanism; its tool frame is the contact body.
    Passive(PassiveMechanism),
}

/// Results and scratch of [`Environment::terms`].
pub struct EnvironmentData {
    /// World pose of the contact body (the free body's frame, the mechanism's tool frame).
    pub body_pose: SE3,
    /// The point P of the last evaluation, the contact body's twist there, `Φᵉ`, `bᵉ`.
    pub p: Vector3<f64>,
    /// Twist of the contact body at P (world).
    pub v: Vec6,
    /// `Φᵉ` at P.
    pub phi: Matrix6<f64>,
    /// `bᵉ` at P.
    pub b: Vec6,
    /// The mechanism's workspace.
    pub arm: Option<Data>,
    tau_p: DVector<f64>,
    rhs: DVector<f64>,
}

/// `X = [[1, −S(r)], [0, 1]]`: a motion vector at E expressed at P = E + r.
fn shift(r: &Vector3<f64>) -> Matrix6<f64> {
    let mut x = Matrix6::identity();
    x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(r)));
    x
}

fn quat(q: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[4], q[5], q[6]))
}

crate::names::kinds!(Environment { Environment::Fixed { .. } => "fixed", Environment::FreeBody { .. } => "free_body", Environment::Passive(_) => "passive" });

impl Environment {
    /// Lengths of the position and velocity state.
    pub fn state_len(&self) -> (usize, usize) {
        match self {
            Environment::Fixed { .. } => (0, 0),
            Environment::FreeBody { .. } => (7, 6),
            Environment::Passive(m) => (m.model.dof(), m.model.dof()),
        }
    }

    /// Check a position state `q` given from outside (its length is the caller's to check):
    /// a free body's quaternion must be finite and nonzero ([`RigidBody::check_quaternion`]);
    /// `what` names the state in the error. For boundaries; the algorithms do not check.
    pub fn check_state(&self, what: &'static str, q: &[f64]) -> Result<(), ContactError> {
        match self {
            Environment::FreeBody { .. } => RigidBody::check_quaternion(what, q.get(3..7).unwrap_or(&[])),
            _ => Ok(()),
        }
    }

    /// Position state of a free body at `pose` (`[o; w, x, y, z]`).
    pub fn free_body_state(pose: &SE3) -> Vec<f64> {
        let r = UnitQuaternion::from_matrix(&pose.rotation);
        vec![pose.translation.x, pose.translation.y, pose.translation.z, r.w, r.i, r.j, r.k]
    }

    /// A workspace for [`Environment::terms`].
    pub fn new_data(&self) -> EnvironmentData {
        let n = self.state_len().1;
        EnvironmentData {
            body_pose: SE3::identity(),
            p: Vector3::zeros(),
            v: Vec6::zeros(),
            phi: Matrix6::zeros(),
            b: Vec6::zeros(),
            arm: match self {
                Environment::Passive(m) => Some(Data::new(&m.model)),
                _ => None,
            },
            tau_p: DVector::zeros(n),
            rhs: DVector::zeros(n),
        }
    }

    /// World pose of the contact body at position state `q`. Allocates nothing.
    #[track_caller]
    pub fn body_pose(&self, data: &mut EnvironmentData, q: &[f64]) -> SE3 {
        self.check(q, None);
        match self {
            Environment::Fixed { pose } => *pose,
            Environment::FreeBody { .. } => SE3::new(*quat(q).to_rotation_matrix().matrix(), Vector3::new(q[0], q[1], q[2])),
            Environment::Passive(m) => {
                // invariant: `data` is `self.new_data()` (the documented precondition), which holds the arm workspace of a passive environment.
                let d = data.arm.as_mut().expect("passive data");
                crate::algorithms::forward_kinematics(&m.model, d, q);
                d.tool_pose
            }
        }
    }

    #[track_caller]
    fn check(&self, q: &[f64], v: Option<&[f64]>) {
        let (nq, nv) = self.state_len();
        crate::algorithms::check_len("environment q", nq, q.len());
        if let Some(v) = v {
            crate::algorithms::check_len("environment v", nv, v.len());
        }
    }

    /// `Φᵉ`, `bᵉ`, the contact body's twist `vᵉ` at P and its pose, at state `(q, v)`.
    /// Writes `data`. Allocates nothing.
    #[track_caller]
    pub fn terms(&self, data: &mut EnvironmentData, q: &[f64], v: &[f64], p: &Vector3<f64>) -> Result<(), ContactError> {
        self.check(q, Some(v));
        data.p = *p;
        match self {
            Environment::Fixed { pose } => {
                data.body_pose = *pose;
                data.v = Vec6::zeros();
                data.phi = Matrix6::zeros();
                data.b = Vec6::zeros();
            }
            Environment::FreeBody { body, gravity } => {
                let pose = self.body_pose(data, q);
                let twist = Vec6::from_column_slice(v);
                let r = body.at_point(&pose, &twist, p, gravity);
                data.body_pose = pose;
                (data.phi, data.b, data.v) = (r.phi, r.b, r.v);
            }
            Environment::Passive(m) => {
                let n = m.model.dof();
                // invariant: `data` is `self.new_data()` (the documented precondition), which holds the arm workspace of a passive environment.
                let d = data.arm.as_mut().expect("passive data");
                op_space(&m.model, d, q, v).map_err(ContactError::Environment)?;
                // bᵉ at E += J D⁻¹ τ_p = Wᵀ (L⁻¹ τ_p), W = L⁻¹ Jᵀ from op_space.
                m.passive_torques(q, v, data.tau_p.as_mut_slice());
                let l = MatRef::from_column_major_slice(d.llt.as_slice(), n, n);
                faer::linalg::triangular_solve::solve_lower_triangular_in_place(
                    l,
                    MatMut::from_column_major_slice_mut(data.tau_p.as_mut_slice(), n, 1),
                    Par::Seq,
                );
                let mut b_e = d.b;
                for r in 0..6 {
                    b_e[r] += d.w.column(r).dot(&data.tau_p);
                }
                let mut v_e = Vec6::zeros();
                for i in 0..n {
                    v_e += d.jacobian.fixed_view::<6, 1>(0, i) * v[i];
                }
                let x = shift(&(p - d.tool_pose.translation));
                data.body_pose = d.tool_pose;
                data.phi = x * d.phi * x.transpose();
                data.phi = (data.phi + data.phi.transpose()) * 0.5;
                data.b = x * b_e;
                data.v = x * v_e;
            }
        }
        Ok(())
    }

    /// State derivatives `(q̇, v̇)` under the contact wrench `fc` at P, after [`Environment::terms`]
    /// at the same state and point. Allocates nothing.
    #[track_caller]
    pub fn derivative(&self, data: &mut EnvironmentData, q: &[f64], v: &[f64], fc: &Vec6, qdot: &mut [f64], vdot: &mut [f64]) {
        self.check(q, Some(v));
        match self {
            Environment::Fixed { .. } => {}
            Environment::FreeBody { .. } => {
                let a = data.phi * fc + data.b;
                let pose = data.body_pose;
                let twist = Vec6::from_column_slice(v);
                let rate = RigidBody::twist_rate(&pose, &twist, &data.p, &a);
                vdot.copy_from_slice(rate.as_slice());
                // ȯ, and q̇ = ½ [0; ω] ⊗ q for the quaternion (ω in world axes).
                qdot[..3].copy_from_slice(&v[..3]);
                let w = Quaternion::new(0.0, v[3], v[4], v[5]);
                let qq = Quaternion::new(q[3], q[4], q[5], q[6]);
                let dq = w * qq * 0.5;
                qdot[3..7].copy_from_slice(&[dq.w, dq.i, dq.j, dq.k]);
            }
            Environment::Passive(m) => {
                // q̈ = D⁻¹ (τ_p − C + Jₑᵀ f_E), f_E = [f; n + (P − E) × f].
                let n = m.model.dof();
                // invariant: `data` is `self.new_data()` (the documented precondition), which holds the arm workspace of a passive environment.
                let d = data.arm.as_mut().expect("passive data");
                let r = data.p - d.tool_pose.translation;
                let f_e = vec6(&lin(fc), &(ang(fc) + r.cross(&lin(fc))));
                m.passive_torques(q, v, data.rhs.as_mut_slice());
                for i in 0..n {
                    data.rhs[i] += d.jacobian.fixed_view::<6, 1>(0, i).dot(&f_e) - d.nle[i];
                }
                solve_in_place(d, &mut data.rhs);
                qdot.copy_from_slice(v);
                vdot.copy_from_slice(data.rhs.as_slice());
            }
        }
    }

    /// Position-state rates `q̇` for velocities `v` (kinematics only: `q̇ = v` for a mechanism,
    /// `[ȯ; ½ [0; ω] ⊗ quaternion]` for a free body). Allocates nothing.
    #[track_caller]
    pub fn position_rate(&self, q: &[f64], v: &[f64], qdot: &mut [f64]) {
        self.check(q, Some(v));
        match self {
            Environment::Fixed { .. } => {}
            Environment::FreeBody { .. } => RigidBody::position_rate(q, v, qdot),
            Environment::Passive(_) => qdot.copy_from_slice(v),
        }
    }

    /// Renormalise the free body's quaternion after an integration step.
    pub fn normalize(&self, q: &mut [f64]) {
        if let Environment::FreeBody { .. } = self {
            let n = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
            for x in &mut q[3..7] {
                *x /= n;
            }
        }
    }

    /// Rotation of a free body's state (for tests and logs).
    pub fn free_body_rotation(q: &[f64]) -> Matrix3<f64> {
        *quat(q).to_rotation_matrix().matrix()
    }
}
