//! The closed-chain description and its workspace (the Model/Data split of the arm, applied
//! to the closed chain as Pinocchio does with `RigidConstraintModel`/`RigidConstraintData`).

use super::derivative_data::ChainDerivatives;
use super::object::RigidObject;
use crate::data::Data;
use crate::closed_chain::ClosedChainError;
use crate::model::Model;
use crate::spatial::{Vec6, SE3};
use faer::dyn_stack::{MemBuffer, StackReq};
use nalgebra::{DMatrix, DVector, Matrix6, Vector3};

/// Two arms, the object they hold and the load distribution `c₁` (`c₂ = 1 − c₁`).
///
/// The joint vector is `q = [q₁; q₂]` (`N12 = N₁ + N₂`); arm i's tool frame is grasp frame i.
#[derive(Clone, Debug, PartialEq)]
pub struct DualArmModel {
    arms: [Model; 2],
    object: RigidObject,
    c1: f64,
}

impl DualArmModel {
    /// The load distribution `c₁` when none is given: equal shares.
    pub const DEFAULT_C1: f64 = 0.5;

    /// Check a load distribution: `c₁` in `[0, 1]` (arm 1 carries the share `c₁` of the object
    /// wrench, arm 2 the rest).
    pub fn check_c1(c1: f64) -> Result<(), ClosedChainError> {
        if (0.0..=1.0).contains(&c1) {
            Ok(())
        } else {
            Err(ClosedChainError::LoadDistribution { c1 })
        }
    }

    /// Both arms must live under the same gravity (the object's weight uses it), and together
    /// have at least the 6 joints that holding the object takes.
    pub fn new(arm1: Model, arm2: Model, object: RigidObject, c1: f64) -> Result<Self, ClosedChainError> {
        Self::check_c1(c1)?;
        let n = arm1.dof() + arm2.dof();
        if n < 6 {
            return Err(ClosedChainError::TooFewJoints { dof: n });
        }
        if arm1.gravity() != arm2.gravity() {
            return Err(ClosedChainError::GravityMismatch { arm1: (*arm1.gravity()).into(), arm2: (*arm2.gravity()).into() });
        }
        Ok(Self { arms: [arm1, arm2], object, c1 })
    }
    /// `N12 = N₁ + N₂`.
    pub fn dof(&self) -> usize {
        self.arms[0].dof() + self.arms[1].dof()
    }
    /// Degrees of freedom of the closed chain, `N12 − 6`.
    pub fn chain_dof(&self) -> usize {
        self.dof() - 6
    }
    /// Arm `i` (0 or 1).
    pub fn arm(&self, i: usize) -> &Model {
        &self.arms[i]
    }
    /// Both arms.
    pub fn arms(&self) -> &[Model; 2] {
        &self.arms
    }
    /// The held object.
    pub fn object(&self) -> &RigidObject {
        &self.object
    }
    /// Gravity (world, m/s²), the same for both arms.
    pub fn gravity(&self) -> &Vector3<f64> {
        self.arms[0].gravity()
    }
    /// The load distribution `c₁` (`c₂ = 1 − c₁`).
    pub fn c1(&self) -> f64 {
        self.c1
    }
    /// `[c₁, c₂]`.
    pub fn c(&self) -> [f64; 2] {
        [self.c1, 1.0 - self.c1]
    }
    /// Change the load distribution; `c₁ ∈ [0, 1]`.
    pub fn set_c1(&mut self, c1: f64) -> Result<(), ClosedChainError> {
        Self::check_c1(c1)?;
        self.c1 = c1;
        Ok(())
    }
    /// The same arms holding another object (e.g. a controller's imperfect model of it).
    pub fn with_object(&self, object: RigidObject) -> Self {
        Self { object, ..self.clone() }
    }
    /// Index range of arm i's joints in `q`.
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        let n1 = self.arms[0].dof();
        if i == 0 {
            0..n1
        } else {
            n1..self.dof()
        }
    }
}

/// Workspace and results of the closed-chain algorithms. Spatial 6-vectors are
/// `[linear; angular]`, world coordinates; object quantities are about its centre of mass.
pub struct DualArmData {
    /// Each arm's own workspace (tool pose, J, J̇q̇, D, C after [`super::kinematic_terms`]).
    pub arms: [Data; 2],
    /// Object pose (from arm 1) and twist `[ṗ_c; ω_c] = J'₁ q̇₁`.
    pub object_pose: SE3,
    /// Object twist `[ṗ_c; ω_c]` (world, at the centre of mass).
    pub object_twist: Vec6,
    /// `r_i = p_Ei − p_c` with the object carried by arm i (equal views on the manifold).
    pub r: [Vector3<f64>; 2],
    /// `L_i = [[1, 0], [S(r_i), 1]]`.
    pub l: [Matrix6<f64>; 2],
    /// Object Jacobian through arm i, `J'_i = L_i⁻ᵀ J_i` (6 × N_i).
    pub j_prime: [DMatrix<f64>; 2],
    /// `β_i = J̇'_i q̇_i`.
    pub beta: [Vec6; 2],
    /// `Λ = diag(m_c 1, K_c)` and `h_c = [−m_c g; ω_c × K_c ω_c]` (ω_c from `G q̇`).
    pub lambda: Matrix6<f64>,
    /// The object's bias wrench `h_c`.
    pub h_c: Vec6,
    /// `G = [c₁ J'₁, c₂ J'₂]`, `A* = [−J'₁, J'₂]` (6 × N12), `Ȧ* q̇ = β₂ − β₁`.
    pub object_jacobian: DMatrix<f64>,
    /// `A*`.
    pub a_star: DMatrix<f64>,
    /// `Ȧ* q̇`.
    pub a_star_dot_qd: Vec6,
    /// Eq. (8) with `d = c`, `C = [C₁; C₂]`, eq. (10) `H_A*`, eq. (11) `H_B* q̇` (after [`super::terms()`]).
    pub d_star: DMatrix<f64>,
    /// `C = [C₁; C₂]`, the arms' nonlinear effects (N12).
    pub c: DVector<f64>,
    /// `H_A*` (N12).
    pub h_a: DVector<f64>,
    /// `H_B* q̇` (N12).
    pub h_b_qd: DVector<f64>,
    /// Forward-dynamics results: `q̈`, internal wrench `ε`, object wrench `Y`, and the wrench
    /// `f_i` that arm i's tool exerts on the object at E_i.
    pub qdd: DVector<f64>,
    /// Internal wrench ε (world, at the centre of mass).
    pub eps: Vec6,
    /// Object wrench Y (world, at the centre of mass).
    pub y: Vec6,
    /// `[f₁, f₂]` (world, at each tool's origin).
    pub f: [Vec6; 2],
    /// Derivatives of the forward dynamics (after
    /// [`super::derivatives::forward_dynamics_derivatives`]).
    pub derivatives: ChainDerivatives,
    // Scratch.
    /// Forward dynamics, per arm: `τ_i − C_i`, the rows `w_k` of `W_i = L_i⁻¹ J'_iᵀ` and
    /// `y_i = L_i⁻¹ (τ_i − C_i)`.
    pub(crate) u: [DVector<f64>; 2],
    pub(crate) w_arm: [Vec<Vec6>; 2],
    /// `Λ G`, column by column (for `D*`).
    pub(crate) lambda_g: Vec<Vec6>,
    pub(crate) y_arm: [DVector<f64>; 2],
    pub(crate) rhs: DVector<f64>,
    pub(crate) d_llt: DMatrix<f64>,
    pub(crate) w: DMatrix<f64>,
    pub(crate) mem: MemBuffer,
}

impl DualArmData {
    /// A workspace sized for `model`.
    pub fn new(model: &DualArmModel) -> Self {
        let n = model.dof();
        let ns = [model.arm(0).dof(), model.arm(1).dof()];
        let req = StackReq::any_of(&[
            faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(n, faer::Par::Seq, Default::default()),
            faer::linalg::cholesky::llt::solve::solve_in_place_scratch::<f64>(n, 6, faer::Par::Seq),
        ]);
        Self {
            arms: [Data::new(model.arm(0)), Data::new(model.arm(1))],
            object_pose: SE3::identity(),
            object_twist: Vec6::zeros(),
            r: [Vector3::zeros(); 2],
            l: [Matrix6::identity(); 2],
            j_prime: [DMatrix::zeros(6, ns[0]), DMatrix::zeros(6, ns[1])],
            beta: [Vec6::zeros(); 2],
            lambda: Matrix6::zeros(),
            h_c: Vec6::zeros(),
            object_jacobian: DMatrix::zeros(6, n),
            a_star: DMatrix::zeros(6, n),
            a_star_dot_qd: Vec6::zeros(),
            d_star: DMatrix::zeros(n, n),
            c: DVector::zeros(n),
            h_a: DVector::zeros(n),
            h_b_qd: DVector::zeros(n),
            qdd: DVector::zeros(n),
            eps: Vec6::zeros(),
            y: Vec6::zeros(),
            f: [Vec6::zeros(); 2],
            derivatives: ChainDerivatives::new((0..2).map(|i| model.arm(i))),
            u: [DVector::zeros(ns[0]), DVector::zeros(ns[1])],
            w_arm: [vec![Vec6::zeros(); ns[0]], vec![Vec6::zeros(); ns[1]]],
            lambda_g: vec![Vec6::zeros(); n],
            y_arm: [DVector::zeros(ns[0]), DVector::zeros(ns[1])],
            rhs: DVector::zeros(n),
            d_llt: DMatrix::zeros(n, n),
            w: DMatrix::zeros(n, 6),
            mem: MemBuffer::new(req),
        }
    }
}

impl std::fmt::Debug for DualArmData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DualArmData").field("object_pose", &self.object_pose).field("eps", &self.eps).finish_non_exhaustive()
    }
}
