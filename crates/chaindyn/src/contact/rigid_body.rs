//! One free rigid body's articulated-body equation at a point P (Featherstone eq. (1)/(2) for
//! a single body): used for the free-body environment and for the compliant wrist's end
//! effector.
//!
//! State: body frame B with world pose `(R, o)`, twist `[ȯ; ω]` (classical velocity of B's
//! origin, world). At P (world-aligned, spatial):
//! ```text
//! v_P = [ȯ + ω × (P − o); ω]
//! I_P = spatial inertia about P          (mass m, centre c, I_c = R I_body Rᵀ)
//! Φ = I_P⁻¹,   b = I_P⁻¹ (f_g − v_P ×_f I_P v_P),   f_g = [m g; m (c − P) × g]
//! ```
//! so that the body's spatial acceleration at P under a wrench `f` at P is `a = Φ f + b`.
//! `Φ` in closed form (no factorisation, so it exists at every finite state): with
//! `r = c − P`, `v_P = X v_C`, `X = [[1, S(r)], [0, 1]]`, and `Φ = X Φ_C Xᵀ`,
//! `Φ_C = diag(1/m, I_c⁻¹)`:
//! `Φ = [[1/m + S(r) I_c⁻¹ S(r)ᵀ, S(r) I_c⁻¹], [I_c⁻¹ S(r)ᵀ, I_c⁻¹]]`.
//! Back to the state: `ω̇ = a_ang`, `ö = a_lin + ω̇ × (o − P) + ω × ȯ` (spatial → classical).

use crate::contact::ContactError;
use crate::spatial::{ang, cross_force, lin, skew, vec6, Inertia, Vec6, SE3};
use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector3};

/// A rigid body: mass, centre of mass and rotational inertia about it, in the body frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBody {
    inertia: Inertia,
    /// `I_body⁻¹` (about the centre of mass, body axes).
    inv_inertia_com: Matrix3<f64>,
}

/// `Φ`, `b` and the twist of a rigid body at a point P.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyAtPoint {
    /// `Φ` at P.
    pub phi: Matrix6<f64>,
    /// `b` at P.
    pub b: Vec6,
    /// Twist at P (world).
    pub v: Vec6,
}

impl RigidBody {
    /// Checked: positive mass, symmetric positive definite rotational inertia.
    pub fn new(mass: f64, com: Vector3<f64>, inertia_com: Matrix3<f64>) -> Result<Self, ContactError> {
        if !(mass.is_finite() && mass > 0.0) {
            return Err(ContactError::BodyMass { mass });
        }
        let sym = (inertia_com - inertia_com.transpose()).abs().max();
        let ev = SymmetricEigen::new(inertia_com).eigenvalues;
        if !(sym <= 1e-12 * inertia_com.abs().max()) || !(ev.min() > 0.0) || !com.iter().all(|x| x.is_finite()) {
            return Err(ContactError::BodyInertia);
        }
        let inv_inertia_com = inertia_com.try_inverse().ok_or(ContactError::BodyInertia)?;
        Ok(Self { inertia: Inertia { mass, com, inertia_com }, inv_inertia_com: (inv_inertia_com + inv_inertia_com.transpose()) * 0.5 })
    }
    /// A solid box of the given mass and side lengths, centred on the body frame.
    pub fn solid_box(mass: f64, size: [f64; 3]) -> Result<Self, ContactError> {
        let [a, b, c] = size;
        let k = mass / 12.0;
        Self::new(mass, Vector3::zeros(), Matrix3::from_diagonal(&Vector3::new(k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b))))
    }
    /// Mass, centre of mass and rotational inertia (body frame).
    pub fn inertia(&self) -> &Inertia {
        &self.inertia
    }
    /// The same body with its mass and inertia scaled by `factor`.
    pub fn scaled(&self, factor: f64) -> Result<Self, ContactError> {
        Self::new(self.inertia.mass * factor, self.inertia.com, self.inertia.inertia_com * factor)
    }

    /// Spatial inertia about P, world-aligned (6 × 6).
    pub fn inertia_at(&self, pose: &SE3, p: &Vector3<f64>) -> Matrix6<f64> {
        let world = self.inertia.transformed(pose);
        Inertia { com: world.com - p, ..world }.spatial().matrix()
    }

    /// `Φ`, `b` (gravity `g`) and `v_P` at P for the body at `pose` with twist `[ȯ; ω]`.
    /// Allocates nothing.
    pub fn at_point(&self, pose: &SE3, twist: &Vec6, p: &Vector3<f64>, g: &Vector3<f64>) -> BodyAtPoint {
        let world = self.inertia.transformed(pose);
        let w = ang(twist);
        let v = vec6(&(lin(twist) + w.cross(&(p - pose.translation))), &w);
        let ip = Inertia { com: world.com - p, ..world }.spatial();
        let rot = &pose.rotation;
        let ic_inv = rot * self.inv_inertia_com * rot.transpose();
        let sr = skew(&(world.com - p));
        let upper = sr * ic_inv;
        let mut phi = Matrix6::zeros();
        phi.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() / world.mass + upper * sr.transpose()));
        phi.fixed_view_mut::<3, 3>(0, 3).copy_from(&upper);
        phi.fixed_view_mut::<3, 3>(3, 0).copy_from(&upper.transpose());
        phi.fixed_view_mut::<3, 3>(3, 3).copy_from(&ic_inv);
        let phi = (phi + phi.transpose()) * 0.5;
        let h = ip.h;
        let fg = vec6(&(g * world.mass), &h.cross(g));
        let b = phi * (fg - cross_force(&v, &ip.mul_motion(&v)));
        BodyAtPoint { phi, b, v }
    }

    /// Check the quaternion `[w, x, y, z]` of a position state given from outside: finite and
    /// of norm ≥ 1e-6 (it is normalised on use, so its scale does not matter, but a zero or
    /// non-finite one is no rotation). `what` names it in the error.
    pub fn check_quaternion(what: &'static str, wxyz: &[f64]) -> Result<(), crate::contact::ContactError> {
        let (w, x, y, z) = match wxyz {
            &[w, x, y, z] => (w, x, y, z),
            _ => (f64::NAN, f64::NAN, f64::NAN, f64::NAN),
        };
        let norm = (w * w + x * x + y * y + z * z).sqrt();
        if norm.is_finite() && norm >= 1e-6 {
            Ok(())
        } else {
            Err(crate::contact::ContactError::BadQuaternion { what, w, x, y, z })
        }
    }

    /// World pose of a position state `[o; w, x, y, z]` (unit quaternion). Allocates nothing.
    pub fn pose_of_state(q: &[f64]) -> SE3 {
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]));
        SE3::new(*r.to_rotation_matrix().matrix(), Vector3::new(q[0], q[1], q[2]))
    }

    /// Rate of the position state `[o; w, x, y, z]` for the twist `v = [ȯ; ω]` (world):
    /// `ȯ`, and `½ [0; ω] ⊗ q` for the quaternion. Allocates nothing.
    pub fn position_rate(q: &[f64], v: &[f64], qdot: &mut [f64]) {
        qdot[..3].copy_from_slice(&v[..3]);
        let w = nalgebra::Quaternion::new(0.0, v[3], v[4], v[5]);
        let dq = w * nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]) * 0.5;
        qdot[3..7].copy_from_slice(&[dq.w, dq.i, dq.j, dq.k]);
    }

    /// Renormalise the quaternion of a position state `[o; w, x, y, z]`.
    pub fn normalize_state(q: &mut [f64]) {
        let n = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
        for x in &mut q[3..7] {
            *x /= n;
        }
    }

    /// The state's time derivative `[ö; ω̇]` from the body's spatial acceleration `a` at P.
    pub fn twist_rate(pose: &SE3, twist: &Vec6, p: &Vector3<f64>, a: &Vec6) -> Vec6 {
        let (odot, w, alpha) = (lin(twist), ang(twist), ang(a));
        vec6(&(lin(a) + alpha.cross(&(pose.translation - p)) + w.cross(&odot)), &alpha)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quaternion given from outside: any finite scale passes, zero or non-finite does not.
    #[test]
    fn quaternions_from_outside_are_checked() {
        for (q, ok) in [
            ([1.0, 0.0, 0.0, 0.0], true),
            ([0.0, 0.0, 0.0, 2.0], true),
            ([0.0; 4], false),
            ([f64::NAN, 0.0, 0.0, 1.0], false),
            ([1e-9, 0.0, 0.0, 0.0], false),
            ([f64::INFINITY, 0.0, 0.0, 0.0], false),
        ] {
            assert_eq!(RigidBody::check_quaternion("q", &q).is_ok(), ok, "{q:?}");
        }
        assert!(RigidBody::check_quaternion("q", &[1.0, 0.0]).is_err());
    }

    /// The closed-form `Φ` is the inverse of the spatial inertia at P.
    #[test]
    fn closed_form_phi_inverts_the_spatial_inertia() {
        let body = RigidBody::new(1.7, Vector3::new(0.03, -0.02, 0.05), Matrix3::new(0.04, 0.003, -0.002, 0.003, 0.05, 0.001, -0.002, 0.001, 0.03)).unwrap();
        let twist = Vec6::new(0.1, -0.2, 0.3, 0.5, -0.4, 0.2);
        let g = Vector3::new(0.0, 0.0, -9.81);
        for (k, p) in [Vector3::zeros(), Vector3::new(0.4, -0.3, 0.2), Vector3::new(-2.0, 1.0, 3.0)].iter().enumerate() {
            let pose = SE3::from_xyz_rpy([0.1 * k as f64, 0.2, -0.1], [0.3, -0.2 + k as f64, 0.5]);
            let at = body.at_point(&pose, &twist, p, &g);
            let err = (at.phi * body.inertia_at(&pose, p) - Matrix6::identity()).abs().max();
            assert!(err < 1e-12, "Φ I_P − 1 = {err:.3e}");
            assert!((at.phi - at.phi.transpose()).abs().max() == 0.0);
        }
    }
}
