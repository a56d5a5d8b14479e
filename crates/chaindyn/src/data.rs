//! Per-call workspace of the arm algorithms (Pinocchio's `Data`).
//!
//! Made once from a [`Model`]; every algorithm writes its results here and allocates nothing.
//! Spatial quantities are Plücker coordinates with world axes at the world origin.

use crate::model::Model;
use crate::spatial::{SpatialInertia, Vec6, SE3};
use faer::dyn_stack::{MemBuffer, StackReq};
use nalgebra::{DMatrix, DVector, Matrix6, Vector3};

/// Results and scratch space for one [`Model`].
pub struct Data {
    /// World pose of each moving body (joint frame).
    pub omi: Vec<SE3>,
    /// World pose of every frame of [`Model::frames`].
    pub frame_poses: Vec<SE3>,
    /// World pose of the tool frame.
    pub tool_pose: SE3,
    /// Joint motion subspace `Sᵢ` in world Plücker coordinates.
    pub s: Vec<Vec6>,
    /// Body spatial velocities `vᵢ`, accelerations `aᵢ` and forces `fᵢ`.
    pub v: Vec<Vec6>,
    /// Body accelerations `aᵢ`.
    pub a: Vec<Vec6>,
    /// Body forces `fᵢ`.
    pub f: Vec<Vec6>,
    /// Body spatial inertias in world coordinates at the world origin.
    pub inertia: Vec<SpatialInertia>,
    /// Composite inertias (CRBA).
    pub composite: Vec<SpatialInertia>,
    /// World centre of mass of each body.
    pub com: Vec<Vector3<f64>>,
    /// RNEA output τ.
    pub tau: DVector<f64>,
    /// Nonlinear effects `C(q, q̇)` (Coriolis, centrifugal, gravity).
    pub nle: DVector<f64>,
    /// Gravity torques.
    pub g: DVector<f64>,
    /// Joint-space mass matrix `D(q)`, full and symmetric.
    pub mass: DMatrix<f64>,
    /// Forward-dynamics output q̈.
    pub qdd: DVector<f64>,
    /// Tool Jacobian, world-aligned at the tool origin, 6 × n.
    pub jacobian: DMatrix<f64>,
    /// Classical acceleration bias `J̇q̇` of the tool origin (after [`crate::algorithms::compute_all_terms`]).
    pub tool_bias: Vec6,
    /// Operational-space inverse inertia Φ = J D⁻¹ Jᵀ and bias b at the tool (docs/theory.md §6).
    pub phi: Matrix6<f64>,
    /// Operational-space bias `b`.
    pub b: Vec6,
    /// Cholesky factor of `mass` (lower triangle), valid after a factorisation.
    pub llt: DMatrix<f64>,
    /// `∂τ/∂q` of inverse dynamics, n × n (row i: τᵢ), after
    /// [`crate::algorithms::rnea_derivatives`] or [`crate::algorithms::forward_dynamics_derivatives`].
    pub dtau_dq: DMatrix<f64>,
    /// `∂τ/∂q̇` of inverse dynamics, n × n.
    pub dtau_dqd: DMatrix<f64>,
    /// `∂q̈/∂q` of forward dynamics, n × n (row i: q̈ᵢ), after
    /// [`crate::algorithms::forward_dynamics_derivatives`].
    pub dqdd_dq: DMatrix<f64>,
    /// `∂q̈/∂q̇` of forward dynamics, n × n.
    pub dqdd_dqd: DMatrix<f64>,
    /// `∂q̈/∂τ = D⁻¹`, full and symmetric, n × n.
    pub minv: DMatrix<f64>,
    /// Scratch of the derivative recursions, one entry per body (docs/derivatives.md).
    pub(crate) deriv: Vec<DerivBody>,
    /// Scratch: `L⁻¹ Jᵀ` (n × 6) and an n-vector.
    pub(crate) w: DMatrix<f64>,
    pub(crate) y: DVector<f64>,
    pub(crate) mem: MemBuffer,
}

/// The per-body vectors of the derivative recursions (docs/derivatives.md): for body `i`,
/// `α = Iᶜᵢ Sᵢ`, `β = İᶜᵢ Sᵢ − Sᵢ ×_f Pᵢ`, `ψ = vᵢ₋₁ ×ₘ Sᵢ`, `c = aᵢ₋₁ ×ₘ Sᵢ + vᵢ₋₁ ×ₘ ψ`,
/// and the columns `γ`, `η` that joint `i` gives the rows of the bodies before it.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct DerivBody {
    pub(crate) alpha: Vec6,
    pub(crate) beta: Vec6,
    pub(crate) psi: Vec6,
    pub(crate) c: Vec6,
    pub(crate) gamma: Vec6,
    pub(crate) eta: Vec6,
}

impl Data {
    /// A workspace sized for `model`.
    pub fn new(model: &Model) -> Data {
        let n = model.dof();
        let z = Vec6::zeros();
        let req: StackReq = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            n,
            faer::Par::Seq,
            Default::default(),
        )
        .or(faer::linalg::cholesky::llt::solve::solve_in_place_scratch::<f64>(n, 6, faer::Par::Seq));
        Data {
            omi: vec![SE3::identity(); n],
            frame_poses: vec![SE3::identity(); model.frames().len()],
            tool_pose: SE3::identity(),
            s: vec![z; n],
            v: vec![z; n],
            a: vec![z; n],
            f: vec![z; n],
            inertia: vec![SpatialInertia::zero(); n],
            composite: vec![SpatialInertia::zero(); n],
            com: vec![Vector3::zeros(); n],
            tau: DVector::zeros(n),
            nle: DVector::zeros(n),
            g: DVector::zeros(n),
            mass: DMatrix::zeros(n, n),
            qdd: DVector::zeros(n),
            jacobian: DMatrix::zeros(6, n),
            tool_bias: z,
            phi: Matrix6::zeros(),
            b: z,
            llt: DMatrix::zeros(n, n),
            dtau_dq: DMatrix::zeros(n, n),
            dtau_dqd: DMatrix::zeros(n, n),
            dqdd_dq: DMatrix::zeros(n, n),
            dqdd_dqd: DMatrix::zeros(n, n),
            minv: DMatrix::zeros(n, n),
            deriv: vec![DerivBody::default(); n],
            w: DMatrix::zeros(n, 6),
            y: DVector::zeros(n),
            mem: MemBuffer::new(req),
        }
    }
}

impl Data {
    /// Copy the results of [`crate::algorithms::compute_all_terms`] (tool pose, `J`, `J̇q̇`,
    /// `D`, `C`) from another workspace of a model with the same dynamics
    /// ([`Model::same_dynamics`]); the per-body buffers it passed through (poses, velocities,
    /// inertias) are not copied. Allocates nothing.
    #[track_caller]
    pub(crate) fn copy_terms_from(&mut self, other: &Data) {
        self.tool_pose = other.tool_pose;
        self.nle.copy_from_slice(other.nle.as_slice());
        self.mass.as_mut_slice().copy_from_slice(other.mass.as_slice());
        self.jacobian.as_mut_slice().copy_from_slice(other.jacobian.as_slice());
        self.tool_bias = other.tool_bias;
    }
}

impl std::fmt::Debug for Data {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Data").field("dof", &self.tau.len()).field("tool_pose", &self.tool_pose).finish_non_exhaustive()
    }
}
