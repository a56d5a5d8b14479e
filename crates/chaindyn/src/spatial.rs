//! Spatial algebra on fixed-size nalgebra types.
//!
//! Every 6-vector is ordered **[linear; angular]** (docs/theory.md §1): a motion vector (twist) is
//! `[v; ω]`, a force vector (wrench) is `[f; n]`. Unless stated otherwise, spatial vectors in the
//! algorithms are Plücker coordinates with world-aligned axes at the world origin.

use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6};

/// A 6-vector: twist `[v; ω]`, acceleration, or wrench `[f; n]`.
pub type Vec6 = Vector6<f64>;

/// The skew matrix `S(r)` with `S(r) x = r × x`.
#[inline]
pub fn skew(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// Linear part `[0..3]` of a 6-vector.
#[inline]
pub fn lin(x: &Vec6) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}

/// Angular part `[3..6]` of a 6-vector.
#[inline]
pub fn ang(x: &Vec6) -> Vector3<f64> {
    Vector3::new(x[3], x[4], x[5])
}

/// Assemble `[l; a]`.
#[inline]
pub fn vec6(l: &Vector3<f64>, a: &Vector3<f64>) -> Vec6 {
    Vec6::new(l.x, l.y, l.z, a.x, a.y, a.z)
}

/// Motion cross product `v ×ₘ m` for `v = [v; ω]`, `m = [m_v; m_ω]`:
/// `[ω × m_v + v × m_ω; ω × m_ω]`.
#[inline]
pub fn cross_motion(v: &Vec6, m: &Vec6) -> Vec6 {
    let (vl, va) = (lin(v), ang(v));
    let (ml, ma) = (lin(m), ang(m));
    vec6(&(va.cross(&ml) + vl.cross(&ma)), &va.cross(&ma))
}

/// Force cross product `v ×_f f` for `v = [v; ω]`, `f = [f; n]`:
/// `[ω × f; ω × n + v × f]`.
#[inline]
pub fn cross_force(v: &Vec6, f: &Vec6) -> Vec6 {
    let (vl, va) = (lin(v), ang(v));
    let (fl, fa) = (lin(f), ang(f));
    vec6(&va.cross(&fl), &(va.cross(&fa) + vl.cross(&fl)))
}

/// A rigid transform `x ↦ R x + p`, stored as a rotation matrix and a translation
/// (Pinocchio's `SE3`). As a pose `oMb` it maps body coordinates to world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SE3 {
    /// Rotation `R`.
    pub rotation: Matrix3<f64>,
    /// Translation `p`.
    pub translation: Vector3<f64>,
}

impl Default for SE3 {
    fn default() -> Self {
        Self::identity()
    }
}

/// Why a 4×4 matrix is not a rigid transform.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// NaN or infinite entries.
    #[error("contains a non-finite entry")]
    NonFinite,
    /// The last row is not `[0, 0, 0, 1]`.
    #[error("last row is not [0, 0, 0, 1]")]
    BadLastRow,
    /// The rotation block is not orthonormal within [`SE3::ORTHONORMAL_TOL`]; the field is `‖RᵀR − I‖`.
    #[error("rotation block is not orthonormal (‖RᵀR − I‖ = {0:.3e})")]
    NotOrthonormal(f64),
    /// The rotation block has a negative determinant (the field).
    #[error("rotation block has determinant {0:.6} (a reflection, not a rotation)")]
    Reflection(f64),
}

impl SE3 {
    /// Tolerance for accepting a user-given rotation block as orthonormal.
    pub const ORTHONORMAL_TOL: f64 = 1e-9;

    /// The identity.
    #[inline]
    pub fn identity() -> Self {
        Self { rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }

    /// `(R, p)`.
    #[inline]
    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self { rotation, translation }
    }

    /// URDF `<origin xyz rpy>`: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        Self { rotation: *r.matrix(), translation: Vector3::from(xyz) }
    }

    /// A pure translation.
    pub fn from_translation(p: Vector3<f64>) -> Self {
        Self { rotation: Matrix3::identity(), translation: p }
    }

    /// From nalgebra's isometry.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        Self { rotation: *iso.rotation.to_rotation_matrix().matrix(), translation: iso.translation.vector }
    }

    /// As nalgebra's isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_matrix(&self.rotation);
        Isometry3::from_parts(Translation3::from(self.translation), rot)
    }

    /// Validate and convert a 4×4 homogeneous matrix. The rotation block must be orthonormal
    /// with determinant +1 to [`SE3::ORTHONORMAL_TOL`]; it is then used as given.
    pub fn from_homogeneous(m: &Matrix4<f64>) -> Result<Self, PoseError> {
        if m.iter().any(|x| !x.is_finite()) {
            return Err(PoseError::NonFinite);
        }
        if m[(3, 0)] != 0.0 || m[(3, 1)] != 0.0 || m[(3, 2)] != 0.0 || m[(3, 3)] != 1.0 {
            return Err(PoseError::BadLastRow);
        }
        let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
        let err = (r.transpose() * r - Matrix3::identity()).norm();
        if err > Self::ORTHONORMAL_TOL {
            return Err(PoseError::NotOrthonormal(err));
        }
        let det = r.determinant();
        if det < 0.0 {
            return Err(PoseError::Reflection(det));
        }
        Ok(Self { rotation: r, translation: m.fixed_view::<3, 1>(0, 3).into_owned() })
    }

    /// As a 4 × 4 homogeneous matrix.
    pub fn to_homogeneous(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// `self ∘ other`: `(R₁R₂, R₁p₂ + p₁)`.
    #[inline]
    pub fn compose(&self, other: &SE3) -> SE3 {
        SE3 { rotation: mul3(&self.rotation, &other.rotation), translation: mul3v(&self.rotation, &other.translation) + self.translation }
    }

    /// The inverse `(Rᵀ, −Rᵀ p)`.
    #[inline]
    pub fn inverse(&self) -> SE3 {
        let rt = self.rotation.transpose();
        SE3 { rotation: rt, translation: -(rt * self.translation) }
    }

    /// Map a point: `R x + p`.
    #[inline]
    pub fn act_point(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * x + self.translation
    }
}

impl std::ops::Mul for SE3 {
    type Output = SE3;
    #[inline]
    fn mul(self, rhs: SE3) -> SE3 {
        self.compose(&rhs)
    }
}

/// The shape of a constant rotation (a joint placement's), read from its exact zeros once so
/// that composing with it costs 12 instead of 45 flops. Most URDF placements are the identity
/// or a rotation about one coordinate axis (`rpy` with one non-zero angle).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RotationShape {
    /// The identity.
    Identity,
    /// Column/row `k` is the unit vector `e_k`: a rotation about axis `k` (0 = x, 1 = y, 2 = z).
    About(usize),
    /// Any other rotation.
    General,
}

impl RotationShape {
    /// The shape of `r`, from its exact zeros and ones.
    pub fn of(r: &Matrix3<f64>) -> Self {
        if *r == Matrix3::identity() {
            return RotationShape::Identity;
        }
        for k in 0..3 {
            let unit = (0..3).all(|i| r[(i, k)] == if i == k { 1.0 } else { 0.0 } && r[(k, i)] == if i == k { 1.0 } else { 0.0 });
            if unit {
                return RotationShape::About(k);
            }
        }
        RotationShape::General
    }
}

/// `a b` where `b` has the given shape. The same floating-point operations as [`mul3`] minus
/// the products with the exact zeros and ones of `b`, so the same result.
#[inline(always)]
pub fn mul3_shaped(a: &Matrix3<f64>, b: &Matrix3<f64>, shape: RotationShape) -> Matrix3<f64> {
    match shape {
        RotationShape::Identity => *a,
        RotationShape::About(0) => mul3_about::<1, 2>(a, b),
        RotationShape::About(1) => mul3_about::<0, 2>(a, b),
        RotationShape::About(2) => mul3_about::<0, 1>(a, b),
        _ => mul3(a, b),
    }
}

/// `a b` for `b` a rotation about the axis other than `I < J`: columns `I`, `J` of the product
/// mix columns `I`, `J` of `a` (summed in [`mul3`]'s order), the third is `a`'s.
#[inline(always)]
fn mul3_about<const I: usize, const J: usize>(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3<f64> {
    let (a, b) = (a.as_slice(), b.as_slice());
    let mut out = [0.0; 9];
    out.copy_from_slice(a);
    for m in [I, J] {
        let (bi, bj) = (b[3 * m + I], b[3 * m + J]);
        for r in 0..3 {
            out[3 * m + r] = a[3 * I + r] * bi + a[3 * J + r] * bj;
        }
    }
    Matrix3::from_column_slice(&out)
}

/// `a b` for 3 × 3 matrices, written out (column j of the product is `a b_j`): the generic
/// product costs about twice the instructions on this hot path (forward kinematics).
#[inline(always)]
pub fn mul3(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3<f64> {
    let (a, b) = (a.as_slice(), b.as_slice());
    let mut out = [0.0; 9];
    for j in 0..3 {
        let (b0, b1, b2) = (b[3 * j], b[3 * j + 1], b[3 * j + 2]);
        for i in 0..3 {
            out[3 * j + i] = a[i] * b0 + a[3 + i] * b1 + a[6 + i] * b2;
        }
    }
    Matrix3::from_column_slice(&out)
}

/// `a v` for a 3 × 3 matrix, written out.
#[inline(always)]
pub fn mul3v(a: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let a = a.as_slice();
    Vector3::new(a[0] * v[0] + a[3] * v[1] + a[6] * v[2], a[1] * v[0] + a[4] * v[1] + a[7] * v[2], a[2] * v[0] + a[5] * v[1] + a[8] * v[2])
}

/// Rotation by `angle` about the unit axis `a` (Rodrigues).
#[inline]
pub fn axis_angle(a: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = crate::trig::sin_cos(angle);
    let t = 1.0 - c;
    let (x, y, z) = (a.x, a.y, a.z);
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// Rotation vector `θ a` of a rotation matrix (the SO(3) logarithm), accurate at small angles
/// (no `acos` of a number near 1) and near π.
pub fn log3(r: &Matrix3<f64>) -> Vector3<f64> {
    let vee = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]);
    let s = 0.5 * vee.norm(); // sin θ
    let c = 0.5 * (r.trace() - 1.0); // cos θ
    let theta = s.atan2(c);
    if theta < 1e-4 {
        // θ / sin θ = 1 + θ²/6 + …
        return vee * (0.5 * (1.0 + theta * theta / 6.0));
    }
    if theta < std::f64::consts::PI - 1e-4 {
        return vee * (0.5 * theta / s);
    }
    // Near π: (R + Rᵀ)/2 = cos θ 1 + (1 − cos θ) a aᵀ; take the axis from the largest diagonal
    // entry of a aᵀ, and its sign from the antisymmetric part.
    let b = ((r + r.transpose()) * 0.5 - Matrix3::identity() * c) / (1.0 - c);
    // A NaN entry (a non-finite input rotation) compares equal, so that the result is NaN
    // rather than a panic; finite entries are ordered as before.
    let k = (0..3).max_by(|&i, &j| b[(i, i)].partial_cmp(&b[(j, j)]).unwrap_or(std::cmp::Ordering::Equal)).unwrap_or(0);
    let mut a = Vector3::new(b[(0, k)], b[(1, k)], b[(2, k)]) / b[(k, k)].max(0.0).sqrt();
    a.normalize_mut();
    if a.dot(&vee) < 0.0 {
        a = -a;
    }
    a * theta
}

/// Rigid-body inertia: mass `m`, centre of mass `c` and rotational inertia `I_c` about the
/// centre of mass, all in one frame's coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Inertia {
    /// Mass `m` (kg).
    pub mass: f64,
    /// Centre of mass `c` (m).
    pub com: Vector3<f64>,
    /// Rotational inertia `I_c` about the centre of mass (kg m²).
    pub inertia_com: Matrix3<f64>,
}

impl Inertia {
    /// No mass.
    pub fn zero() -> Self {
        Self { mass: 0.0, com: Vector3::zeros(), inertia_com: Matrix3::zeros() }
    }

    /// The same body seen from a frame in which the current frame has pose `x`.
    pub fn transformed(&self, x: &SE3) -> Inertia {
        Inertia {
            mass: self.mass,
            com: x.act_point(&self.com),
            inertia_com: x.rotation * self.inertia_com * x.rotation.transpose(),
        }
    }

    /// Exact combination of two rigid bodies expressed in the same frame (parallel-axis theorem).
    pub fn combined(&self, other: &Inertia) -> Inertia {
        let m = self.mass + other.mass;
        if m == 0.0 {
            return Inertia { mass: 0.0, com: Vector3::zeros(), inertia_com: self.inertia_com + other.inertia_com };
        }
        let c = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |i: &Inertia| {
            let d = i.com - c;
            i.inertia_com + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * i.mass
        };
        Inertia { mass: m, com: c, inertia_com: shift(self) + shift(other) }
    }

    /// The body moved by `x` (its world centre of mass) and its spatial inertia about the world
    /// origin: `[transformed(x).com, transformed(x).spatial()]` in one pass, using the symmetry
    /// of `R I_c Rᵀ` (6 of its 9 entries computed). Allocates nothing.
    #[inline]
    pub fn spatial_moved(&self, x: &SE3) -> (Vector3<f64>, SpatialInertia) {
        let r = &x.rotation;
        let c = mul3v(r, &self.com) + x.translation;
        let a = mul3(r, &self.inertia_com);
        let m = self.mass;
        let cc = c.norm_squared();
        let mut ibar = Matrix3::zeros();
        for i in 0..3 {
            for j in i..3 {
                let rot = a[(i, 0)] * r[(j, 0)] + a[(i, 1)] * r[(j, 1)] + a[(i, 2)] * r[(j, 2)];
                let v = rot - m * c[i] * c[j] + if i == j { m * cc } else { 0.0 };
                ibar[(i, j)] = v;
                ibar[(j, i)] = v;
            }
        }
        (c, SpatialInertia { mass: m, h: c * m, ibar })
    }

    /// The spatial inertia about the origin of this frame.
    pub fn spatial(&self) -> SpatialInertia {
        let h = self.com * self.mass;
        let ibar = self.inertia_com
            + (Matrix3::identity() * self.com.norm_squared() - self.com * self.com.transpose()) * self.mass;
        SpatialInertia { mass: self.mass, h, ibar }
    }
}

/// Spatial inertia about a frame's origin in compact form: mass `m`, first moment `h = m c`, and
/// rotational inertia about the origin `Ī = I_c − m S(c) S(c)`. As a 6×6 matrix acting on
/// `[v; ω]` it is `[[m 1, −S(h)], [S(h), Ī]]`. Sums of these are sums of bodies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialInertia {
    /// Mass `m` (kg).
    pub mass: f64,
    /// First moment `h = m c` (kg m).
    pub h: Vector3<f64>,
    /// Rotational inertia `Ī` about the origin (kg m²).
    pub ibar: Matrix3<f64>,
}

impl SpatialInertia {
    /// No mass.
    pub fn zero() -> Self {
        Self { mass: 0.0, h: Vector3::zeros(), ibar: Matrix3::zeros() }
    }

    /// `I v` for a motion vector `v = [v; ω]`: `[m v − h × ω; h × v + Ī ω]`.
    #[inline]
    pub fn mul_motion(&self, v: &Vec6) -> Vec6 {
        let (vl, va) = (lin(v), ang(v));
        vec6(&(vl * self.mass - self.h.cross(&va)), &(self.h.cross(&vl) + self.ibar * va))
    }

    /// Add another body's inertia (same frame).
    #[inline]
    pub fn add_assign(&mut self, o: &SpatialInertia) {
        self.mass += o.mass;
        self.h += o.h;
        self.ibar += o.ibar;
    }

    /// The 6×6 matrix.
    pub fn matrix(&self) -> nalgebra::Matrix6<f64> {
        let mut m = nalgebra::Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * self.mass));
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&self.h)));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(&self.h));
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.ibar);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shaped_products_are_the_general_product_bit_for_bit() {
        let a = axis_angle(&Vector3::new(0.3, -0.5, 0.8).normalize(), 1.1);
        for angle in [0.7, -2.4, std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
            // URDF-style single-axis rotations: exact zeros and ones off the rotated block.
            for (k, r) in [rot_x(angle), rot_y(angle), rot_z(angle)].into_iter().enumerate() {
                assert_eq!(RotationShape::of(&r), RotationShape::About(k));
                let (x, y) = (mul3_shaped(&a, &r, RotationShape::of(&r)), mul3(&a, &r));
                assert!(x.iter().zip(y.iter()).all(|(p, q)| p.to_bits() == q.to_bits()), "axis {k}, angle {angle}");
            }
        }
        assert_eq!(RotationShape::of(&Matrix3::identity()), RotationShape::Identity);
        assert_eq!(mul3_shaped(&a, &Matrix3::identity(), RotationShape::Identity), mul3(&a, &Matrix3::identity()));
        let general = axis_angle(&Vector3::new(1.0, 1.0, 0.0).normalize(), 0.4);
        assert_eq!(RotationShape::of(&general), RotationShape::General);
    }

    fn rot_x(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
    }
    fn rot_y(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    }
    fn rot_z(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    }

    #[test]
    fn cross_products_are_dual() {
        // (v ×ₘ m)ᵀ f = −mᵀ (v ×_f f)
        let v = Vec6::new(0.3, -1.0, 0.2, 0.7, 0.1, -0.4);
        let m = Vec6::new(-0.5, 0.8, 1.1, 0.2, -0.3, 0.9);
        let f = Vec6::new(1.5, 0.4, -0.6, -0.2, 0.5, 0.3);
        let lhs = cross_motion(&v, &m).dot(&f);
        let rhs = -m.dot(&cross_force(&v, &f));
        assert!((lhs - rhs).abs() < 1e-14);
    }

    #[test]
    fn log3_inverts_rodrigues() {
        let a = Vector3::new(0.3, -2.0, 0.7).normalize();
        for theta in [0.0, 1e-9, 1e-5, 1e-3, 0.5, 2.0, 3.1, std::f64::consts::PI - 1e-6, std::f64::consts::PI - 1e-3] {
            let w = log3(&axis_angle(&a, theta));
            assert!((w - a * theta).norm() < 1e-12 * theta.max(1.0) + 1e-15, "θ = {theta}: {w:?}");
        }
    }

    #[test]
    fn rodrigues_is_rotation() {
        let a = Vector3::new(1.0, 2.0, -0.5).normalize();
        let r = axis_angle(&a, 0.7);
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
        assert!((r * a - a).norm() < 1e-14);
        let r2 = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), 0.7);
        assert!((r - r2.matrix()).norm() < 1e-14);
    }

    #[test]
    fn combined_inertia_matches_spatial_sum() {
        let a = Inertia { mass: 2.0, com: Vector3::new(0.1, 0.2, 0.3), inertia_com: Matrix3::from_diagonal(&Vector3::new(0.1, 0.2, 0.25)) };
        let x = SE3::from_xyz_rpy([0.3, -0.2, 0.5], [0.4, -0.3, 1.2]);
        let b = Inertia { mass: 0.5, com: Vector3::new(-0.2, 0.0, 0.1), inertia_com: Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.02)) }.transformed(&x);
        let c = a.combined(&b);
        let mut s = a.spatial();
        s.add_assign(&b.spatial());
        assert!((c.spatial().matrix() - s.matrix()).norm() < 1e-13);
    }

    #[test]
    fn homogeneous_roundtrip_and_rejection() {
        let x = SE3::from_xyz_rpy([0.3, -0.2, 0.5], [0.4, -0.3, 1.2]);
        let y = SE3::from_homogeneous(&x.to_homogeneous()).unwrap();
        assert!((x.rotation - y.rotation).norm() < 1e-15);
        let mut bad = x.to_homogeneous();
        bad[(0, 0)] *= 1.01;
        assert!(matches!(SE3::from_homogeneous(&bad), Err(PoseError::NotOrthonormal(_))));
        let mut refl = x.to_homogeneous();
        for j in 0..3 {
            refl[(0, j)] = -refl[(0, j)];
        }
        assert!(matches!(SE3::from_homogeneous(&refl), Err(PoseError::Reflection(_))));
        let iso = x.to_isometry();
        assert!((SE3::from_isometry(&iso).rotation - x.rotation).norm() < 1e-14);
    }
}
