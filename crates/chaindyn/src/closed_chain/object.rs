//! The rigid object held by both arms.

use super::grasp_contact::{grasp_load, GraspContact, GraspLoad};
use crate::closed_chain::ClosedChainError;
use crate::spatial::{Vec6, SE3};
use nalgebra::{Matrix3, Matrix4, SymmetricEigen};

/// A rigid object: mass `m_c`, rotational inertia `K` about its centre of mass in the object
/// frame (whose origin is the centre of mass), the pose of each grasp frame in the object
/// frame, and how each grasp holds it ([`GraspContact`], [`GraspContact::Rigid`] unless set).
/// Arm i's tool frame coincides with grasp frame i.
///
/// The contacts change nothing in the dynamics (the plant stays welded): they say which
/// wrenches each grasp could transmit, so that a simulation reports the grasps' margins
/// ([`crate::sim::record::Record::grasp_margin`]) and a controller may plan within them.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidObject {
    mass: f64,
    inertia: Matrix3<f64>,
    grasps: Vec<SE3>,
    contacts: Vec<GraspContact>,
}

impl RigidObject {
    /// Check and build. The mass must be positive; the inertia symmetric positive definite and
    /// physical (principal moments satisfy the triangle inequality); at least two grasps
    /// (one per arm that will hold it: `[G₁, G₂]` for two arms, a `Vec` for k).
    pub fn new(mass: f64, inertia: Matrix3<f64>, grasps: impl Into<Vec<SE3>>) -> Result<Self, ClosedChainError> {
        let grasps = grasps.into();
        Self::check_mass(mass)?;
        if grasps.len() < 2 {
            return Err(ClosedChainError::TooFewGrasps { got: grasps.len() });
        }
        if inertia.iter().any(|x| !x.is_finite()) {
            return Err(ClosedChainError::ObjectInertiaNotFinite);
        }
        let scale = inertia.abs().max();
        let asymmetry = (inertia - inertia.transpose()).abs().max();
        if !scale.is_finite() || asymmetry > 1e-12 * scale {
            return Err(ClosedChainError::ObjectInertiaAsymmetric { asymmetry });
        }
        let mut ev = SymmetricEigen::new(inertia).eigenvalues;
        // The entries are finite (checked above), so are the eigenvalues; a NaN would compare equal.
        ev.as_mut_slice().sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        let moments = [ev[0], ev[1], ev[2]];
        if !(ev[0] > 1e-12 * ev[2].abs()) {
            return Err(ClosedChainError::ObjectInertiaNotSpd { eigenvalues: moments });
        }
        if ev[0] + ev[1] < ev[2] * (1.0 - 1e-9) {
            return Err(ClosedChainError::ObjectTriangleInequality { moments });
        }
        let contacts = vec![GraspContact::Rigid; grasps.len()];
        Ok(Self { mass, inertia, grasps, contacts })
    }

    /// As [`RigidObject::new`], with the grasp poses as 4×4 homogeneous matrices (checked).
    pub fn from_homogeneous(mass: f64, inertia: Matrix3<f64>, grasps: impl AsRef<[Matrix4<f64>]>) -> Result<Self, ClosedChainError> {
        let poses = grasps
            .as_ref()
            .iter()
            .enumerate()
            .map(|(index, g)| SE3::from_homogeneous(g).map_err(|source| ClosedChainError::GraspPose { index: index + 1, source }))
            .collect::<Result<Vec<_>, _>>()?;
        Self::new(mass, inertia, poses)
    }

    /// The rule of an object's mass: finite and > 0 ([`ClosedChainError::ObjectMass`]); the
    /// constructors apply it, a front end may check a mass with it as it reads one.
    pub fn check_mass(mass: f64) -> Result<f64, ClosedChainError> {
        if mass.is_finite() && mass > 0.0 {
            Ok(mass)
        } else {
            Err(ClosedChainError::ObjectMass { mass })
        }
    }

    /// The rule of a solid box's sides ([`Self::solid_box`]): each one > 0
    /// ([`ClosedChainError::BoxSide`], the first by index), and the box's inertia within the
    /// floating-point range, `m / 6 · s²` finite for its largest side `s`
    /// ([`ClosedChainError::BoxInertia`]).
    pub fn check_box(mass: f64, size: [f64; 3]) -> Result<(), ClosedChainError> {
        if let Some((index, &value)) = size.iter().enumerate().find(|(_, x)| !(**x > 0.0)) {
            return Err(ClosedChainError::BoxSide { index, value });
        }
        let side = size.iter().fold(0.0_f64, |a, &x| a.max(x));
        if !(mass / 6.0 * side * side).is_finite() {
            return Err(ClosedChainError::BoxInertia { mass, side });
        }
        Ok(())
    }

    /// A solid box of the given mass and side lengths, grasped at the given poses: the mass
    /// and the sides checked ([`Self::check_mass`], [`Self::check_box`]), then the inertia as
    /// by [`Self::new`].
    pub fn solid_box(mass: f64, size: [f64; 3], grasps: impl Into<Vec<SE3>>) -> Result<Self, ClosedChainError> {
        Self::check_mass(mass)?;
        Self::check_box(mass, size)?;
        let [a, b, c] = size;
        let k = mass / 12.0;
        Self::new(mass, Matrix3::from_diagonal(&nalgebra::Vector3::new(k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b))), grasps)
    }

    /// Mass (kg).
    pub fn mass(&self) -> f64 {
        self.mass
    }
    /// Rotational inertia about the centre of mass, object frame.
    pub fn inertia(&self) -> &Matrix3<f64> {
        &self.inertia
    }
    /// The number of grasp frames (one per arm that holds the object).
    pub fn grasp_count(&self) -> usize {
        self.grasps.len()
    }
    /// Pose of grasp frame `i` (0-based) in the object frame.
    pub fn grasp(&self, i: usize) -> &SE3 {
        &self.grasps[i]
    }
    /// Every grasp frame's pose in the object frame.
    pub fn grasps(&self) -> &[SE3] {
        &self.grasps
    }
    /// How grasp `i` (0-based) holds the object.
    pub fn contact(&self, i: usize) -> &GraspContact {
        &self.contacts[i]
    }
    /// How every grasp holds the object.
    pub fn contacts(&self) -> &[GraspContact] {
        &self.contacts
    }
    /// The first two grasps' contacts (those of a two-arm chain).
    pub fn contact_pair(&self) -> [GraspContact; 2] {
        [self.contacts[0], self.contacts[1]]
    }
    /// The same object with these grasp contacts (one per grasp,
    /// [`ClosedChainError::ContactCount`]), each checked ([`GraspContact::check`]).
    pub fn with_contacts(mut self, contacts: impl AsRef<[GraspContact]>) -> Result<Self, ClosedChainError> {
        let contacts = contacts.as_ref();
        if contacts.len() != self.contacts.len() {
            return Err(ClosedChainError::ContactCount { expected: self.contacts.len(), got: contacts.len() });
        }
        for (i, c) in contacts.iter().enumerate() {
            self.set_contact(i, *c)?;
        }
        Ok(self)
    }
    /// Set how grasp `i` (0-based) holds the object, checked: [`ClosedChainError::GraspContact`]
    /// names the grasp (1-based) of a model with a bad figure, and nothing changes.
    ///
    /// # Panics
    /// If `i` is not below the grasp count.
    pub fn set_contact(&mut self, i: usize, contact: GraspContact) -> Result<(), ClosedChainError> {
        let k = self.contacts.len();
        assert!(i < k, "grasp index {i} out of range 0..{k}");
        contact.check().map_err(|source| ClosedChainError::GraspContact { index: i + 1, source })?;
        self.contacts[i] = contact;
        Ok(())
    }
}

impl RigidObject {
    /// The first two grasps' [`GraspLoad`]s with the object frame at `object_pose` (world) and
    /// the tools' world wrenches `f` at their origins: grasp `i`'s tool frame is
    /// `object_pose ∘ grasp(i)`. Allocates nothing.
    pub fn grasp_loads(&self, object_pose: &SE3, f: &[Vec6; 2]) -> [GraspLoad; 2] {
        std::array::from_fn(|i| grasp_load(self.contact(i), &(object_pose.rotation * self.grasp(i).rotation), &f[i]))
    }
}
