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

/// k ≥ 2 arms, the object they hold and the load shares `c_i ≥ 0`, `Σ c_i = 1` (two arms:
/// `c₁` and `c₂ = 1 − c₁`).
///
/// The joint vector is `q = [q₁; …; q_k]` (`N = Σ N_i`, written N12 for two arms); arm i's
/// tool frame is grasp frame i.
#[derive(Clone, Debug, PartialEq)]
pub struct DualArmModel {
    arms: Vec<Model>,
    object: RigidObject,
    c: Vec<f64>,
    /// Where each arm's joints start in `q`, and N at the end (k + 1 entries).
    starts: Vec<usize>,
}

impl DualArmModel {
    /// The load distribution `c₁` when none is given: equal shares.
    pub const DEFAULT_C1: f64 = 0.5;

    /// How far the shares of [`Self::from_arms`] may sum from 1: `|Σ c_i − 1| ≤ 1e-12`.
    pub const SHARE_SUM_TOL: f64 = 1e-12;

    /// Check a load distribution: `c₁` in `[0, 1]` (arm 1 carries the share `c₁` of the object
    /// wrench, arm 2 the rest).
    pub fn check_c1(c1: f64) -> Result<(), ClosedChainError> {
        if (0.0..=1.0).contains(&c1) {
            Ok(())
        } else {
            Err(ClosedChainError::LoadDistribution { c1 })
        }
    }

    /// Check the load shares of k arms: k entries, each in `[0, 1]`, summing to 1 within
    /// [`Self::SHARE_SUM_TOL`].
    pub fn check_shares(k: usize, c: &[f64]) -> Result<(), ClosedChainError> {
        if c.len() != k {
            return Err(ClosedChainError::SharesLength { expected: k, got: c.len() });
        }
        if let Some((i, &value)) = c.iter().enumerate().find(|(_, x)| !(0.0..=1.0).contains(*x)) {
            return Err(ClosedChainError::Share { index: i + 1, value });
        }
        let sum: f64 = c.iter().sum();
        if !((sum - 1.0).abs() <= Self::SHARE_SUM_TOL) {
            return Err(ClosedChainError::ShareSum { sum, tol: Self::SHARE_SUM_TOL });
        }
        Ok(())
    }

    /// Both arms must live under the same gravity (the object's weight uses it), and together
    /// have at least the 6 joints that holding the object takes. The two-arm form of
    /// [`Self::from_arms`], with shares `[c₁, 1 − c₁]`.
    pub fn new(arm1: Model, arm2: Model, object: RigidObject, c1: f64) -> Result<Self, ClosedChainError> {
        Self::check_c1(c1)?;
        let n = arm1.dof() + arm2.dof();
        if n < 6 {
            return Err(ClosedChainError::TooFewJoints { dof: n });
        }
        if arm1.gravity() != arm2.gravity() {
            return Err(ClosedChainError::GravityMismatch { arm1: (*arm1.gravity()).into(), arm2: (*arm2.gravity()).into() });
        }
        if object.grasp_count() != 2 {
            return Err(ClosedChainError::GraspCount { grasps: object.grasp_count(), arms: 2 });
        }
        Ok(Self::build(vec![arm1, arm2], object, vec![c1, 1.0 - c1]))
    }

    /// k ≥ 2 arms holding `object` (whose grasp i arm i holds) with load shares `c`
    /// ([`Self::check_shares`]). The arms must share one gravity vector and have together at
    /// least the `6(k − 1)` joints that the closure constraints take (6 for two arms). With
    /// two arms the same model as [`Self::new`]`(arm1, arm2, object, c[0])` when
    /// `c[1] = 1 − c[0]`.
    pub fn from_arms(arms: Vec<Model>, object: RigidObject, c: Vec<f64>) -> Result<Self, ClosedChainError> {
        let k = arms.len();
        if k < 2 {
            return Err(ClosedChainError::TooFewArms { got: k });
        }
        Self::check_shares(k, &c)?;
        if object.grasp_count() != k {
            return Err(ClosedChainError::GraspCount { grasps: object.grasp_count(), arms: k });
        }
        let n: usize = arms.iter().map(Model::dof).sum();
        if k == 2 && n < 6 {
            return Err(ClosedChainError::TooFewJoints { dof: n });
        }
        if n < 6 * (k - 1) {
            return Err(ClosedChainError::TooFewJointsArms { arms: k, needed: 6 * (k - 1), dof: n });
        }
        for (i, arm) in arms.iter().enumerate().skip(1) {
            if arm.gravity() != arms[0].gravity() {
                let (arm1, other) = ((*arms[0].gravity()).into(), (*arm.gravity()).into());
                return Err(if k == 2 { ClosedChainError::GravityMismatch { arm1, arm2: other } } else { ClosedChainError::GravityMismatchArm { arm: i + 1, arm1, other } });
            }
        }
        Ok(Self::build(arms, object, c))
    }

    fn build(arms: Vec<Model>, object: RigidObject, c: Vec<f64>) -> Self {
        let mut starts = Vec::with_capacity(arms.len() + 1);
        starts.push(0);
        for a in &arms {
            starts.push(starts[starts.len() - 1] + a.dof());
        }
        Self { arms, object, c, starts }
    }

    /// The number of arms, k.
    pub fn arm_count(&self) -> usize {
        self.arms.len()
    }
    /// `Ok` for a chain of two arms, else [`ClosedChainError::NeedsTwoArms`] naming `what`
    /// (for the parts that exist only for two arms: the derivatives, a saved simulation, `c₁`).
    pub fn require_two_arms(&self, what: &'static str) -> Result<(), ClosedChainError> {
        if self.arms.len() == 2 {
            Ok(())
        } else {
            Err(ClosedChainError::NeedsTwoArms { what, got: self.arms.len() })
        }
    }
    /// The number of internal-wrench components, `6(k − 1)` (the rows of `A*`).
    pub fn constraint_dim(&self) -> usize {
        6 * (self.arms.len() - 1)
    }
    /// `N = Σ N_i` (N12 for two arms).
    pub fn dof(&self) -> usize {
        self.starts[self.arms.len()]
    }
    /// Degrees of freedom of the closed chain, `N − 6(k − 1)` (N12 − 6 for two arms).
    pub fn chain_dof(&self) -> usize {
        self.dof() - self.constraint_dim()
    }
    /// Arm `i` (0-based, below k).
    pub fn arm(&self, i: usize) -> &Model {
        &self.arms[i]
    }
    /// Every arm, in order.
    pub fn arms(&self) -> &[Model] {
        &self.arms
    }
    /// The held object.
    pub fn object(&self) -> &RigidObject {
        &self.object
    }
    /// Gravity (world, m/s²), the same for every arm.
    pub fn gravity(&self) -> &Vector3<f64> {
        self.arms[0].gravity()
    }
    /// Arm 1's load share `c₁` (two arms: `c₂ = 1 − c₁`).
    pub fn c1(&self) -> f64 {
        self.c[0]
    }
    /// The load shares `[c₁, …, c_k]`.
    pub fn c(&self) -> &[f64] {
        &self.c
    }
    /// Change the load distribution of two arms; `c₁ ∈ [0, 1]`. A chain of k ≠ 2 arms:
    /// [`ClosedChainError::NeedsTwoArms`] (use [`Self::set_shares`]).
    pub fn set_c1(&mut self, c1: f64) -> Result<(), ClosedChainError> {
        self.require_two_arms("set_c1")?;
        Self::check_c1(c1)?;
        self.c[0] = c1;
        self.c[1] = 1.0 - c1;
        Ok(())
    }
    /// Change the load shares ([`Self::check_shares`]); nothing changes on an error.
    pub fn set_shares(&mut self, c: &[f64]) -> Result<(), ClosedChainError> {
        Self::check_shares(self.arms.len(), c)?;
        self.c.copy_from_slice(c);
        Ok(())
    }
    /// The same arms holding another object (e.g. a controller's imperfect model of it).
    ///
    /// # Panics
    /// If the object's grasp count is not the arm count.
    pub fn with_object(&self, object: RigidObject) -> Self {
        assert_eq!(object.grasp_count(), self.arms.len(), "with_object: one grasp per arm");
        Self { object, ..self.clone() }
    }
    /// Index range of arm i's joints in `q`.
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.starts[i]..self.starts[i + 1]
    }
    /// Where each arm's joints start in `q`, and N at the end (k + 1 entries): arm i's range
    /// is `starts[i]..starts[i + 1]`.
    pub(crate) fn starts(&self) -> &[usize] {
        &self.starts
    }
}

/// `$fixed::<K>(args)` with the arm count `$k` as a compile-time constant for two to four
/// arms, `$general($k, args)` above. `$fixed::<K>` is `$general(K, args)` inlined
/// (`#[inline(always)]` on `$general`): one body for every count, whose per-arm loops get
/// fixed trip counts for the common counts (unrolled, their per-arm slices' bounds checks
/// folded away), as `linalg::by_size` does for an arm's joints.
macro_rules! by_arm_count {
    ($k:expr, $fixed:ident, $general:ident ( $($arg:expr),* )) => {
        match $k {
            2 => $fixed::<2>($($arg),*),
            3 => $fixed::<3>($($arg),*),
            4 => $fixed::<4>($($arg),*),
            k => $general(k, $($arg),*),
        }
    };
}
pub(crate) use by_arm_count;

/// Workspace and results of the closed-chain algorithms. Spatial 6-vectors are
/// `[linear; angular]`, world coordinates; object quantities are about its centre of mass.
/// The per-arm entries have one element per arm (k), sized by [`DualArmData::new`].
pub struct DualArmData {
    /// Each arm's own workspace (tool pose, J, J̇q̇, D, C after [`super::kinematic_terms`]).
    pub arms: Vec<Data>,
    /// Object pose (from arm 1) and twist `[ṗ_c; ω_c] = J'₁ q̇₁`.
    pub object_pose: SE3,
    /// Object twist `[ṗ_c; ω_c]` (world, at the centre of mass).
    pub object_twist: Vec6,
    /// `r_i = p_Ei − p_c` with the object carried by arm i (equal views on the manifold).
    pub r: Vec<Vector3<f64>>,
    /// `L_i = [[1, 0], [S(r_i), 1]]`.
    pub l: Vec<Matrix6<f64>>,
    /// Object Jacobian through arm i, `J'_i = L_i⁻ᵀ J_i` (6 × N_i).
    pub j_prime: Vec<DMatrix<f64>>,
    /// `β_i = J̇'_i q̇_i`.
    pub beta: Vec<Vec6>,
    /// `Λ = diag(m_c 1, K_c)` and `h_c = [−m_c g; ω_c × K_c ω_c]` (ω_c from `G q̇`).
    pub lambda: Matrix6<f64>,
    /// The object's bias wrench `h_c`.
    pub h_c: Vec6,
    /// `G = [c₁ J'₁, …, c_k J'_k]` (6 × N).
    pub object_jacobian: DMatrix<f64>,
    /// `A*` (6(k − 1) × N): block row j − 1 (j = 2…k) is `[−J'₁, 0, …, J'_j, …, 0]`
    /// (two arms: `[−J'₁, J'₂]`).
    pub a_star: DMatrix<f64>,
    /// `Ȧ* q̇` (6(k − 1)): block j − 1 is `β_j − β₁`.
    pub a_star_dot_qd: DVector<f64>,
    /// Eq. (8) with `d = c`, `C = [C₁; …]`, eq. (10) `H_A*`, eq. (11) `H_B* q̇` (after [`super::terms()`]).
    pub d_star: DMatrix<f64>,
    /// `C = [C₁; …; C_k]`, the arms' nonlinear effects (N).
    pub c: DVector<f64>,
    /// `H_A*` (N).
    pub h_a: DVector<f64>,
    /// `H_B* q̇` (N).
    pub h_b_qd: DVector<f64>,
    /// Forward-dynamics results: `q̈`, internal wrench `ε`, object wrench `Y`, and the wrench
    /// `f_i` that arm i's tool exerts on the object at E_i.
    pub qdd: DVector<f64>,
    /// Internal wrench ε (6(k − 1), world, at the centre of mass), in the star basis of
    /// docs/theory.md §3: block j − 1 is `ε_j = L_j f_j − c_j Y` (j = 2…k).
    pub eps: DVector<f64>,
    /// Object wrench Y (world, at the centre of mass).
    pub y: Vec6,
    /// `[f₁, …, f_k]` (world, at each tool's origin).
    pub f: Vec<Vec6>,
    /// Derivatives of the forward dynamics (after
    /// [`super::derivatives::forward_dynamics_derivatives`]).
    pub derivatives: ChainDerivatives,
    // Scratch.
    /// Forward dynamics, per arm: `τ_i − C_i`, the rows `w_k` of `W_i = L_i⁻¹ J'_iᵀ` and
    /// `y_i = L_i⁻¹ (τ_i − C_i)`.
    pub(crate) u: Vec<DVector<f64>>,
    pub(crate) w_arm: Vec<Vec<Vec6>>,
    /// `Λ G`, column by column (for `D*`).
    pub(crate) lambda_g: Vec<Vec6>,
    pub(crate) y_arm: Vec<DVector<f64>>,
    pub(crate) rhs: DVector<f64>,
    pub(crate) d_llt: DMatrix<f64>,
    pub(crate) w: DMatrix<f64>,
    pub(crate) mem: MemBuffer,
    /// Forward dynamics, per arm: `P_i`, `a_i`; per constraint block: `X_j = L_M⁻¹ Q_j`.
    pub(crate) p: Vec<Matrix6<f64>>,
    pub(crate) a: Vec<Vec6>,
    pub(crate) x_blocks: Vec<Matrix6<f64>>,
    /// The Schur complement `A* D*⁻¹ A*ᵀ` (6(k − 1) square; its factor in place) for k > 2
    /// (two arms keep it on the stack), and its right-hand side (6(k − 1)).
    pub(crate) schur: DMatrix<f64>,
    pub(crate) schur_rhs: DVector<f64>,
}

impl DualArmData {
    /// A workspace sized for `model`.
    pub fn new(model: &DualArmModel) -> Self {
        let n = model.dof();
        let k = model.arm_count();
        let m = model.constraint_dim();
        let ns: Vec<usize> = model.arms().iter().map(Model::dof).collect();
        let req = StackReq::any_of(&[
            faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(n, faer::Par::Seq, Default::default()),
            faer::linalg::cholesky::llt::solve::solve_in_place_scratch::<f64>(n, m, faer::Par::Seq),
        ]);
        Self {
            arms: model.arms().iter().map(Data::new).collect(),
            object_pose: SE3::identity(),
            object_twist: Vec6::zeros(),
            r: vec![Vector3::zeros(); k],
            l: vec![Matrix6::identity(); k],
            j_prime: ns.iter().map(|&ni| DMatrix::zeros(6, ni)).collect(),
            beta: vec![Vec6::zeros(); k],
            lambda: Matrix6::zeros(),
            h_c: Vec6::zeros(),
            object_jacobian: DMatrix::zeros(6, n),
            a_star: DMatrix::zeros(m, n),
            a_star_dot_qd: DVector::zeros(m),
            d_star: DMatrix::zeros(n, n),
            c: DVector::zeros(n),
            h_a: DVector::zeros(n),
            h_b_qd: DVector::zeros(n),
            qdd: DVector::zeros(n),
            eps: DVector::zeros(m),
            y: Vec6::zeros(),
            f: vec![Vec6::zeros(); k],
            derivatives: ChainDerivatives::new((0..k).map(|i| model.arm(i))),
            u: ns.iter().map(|&ni| DVector::zeros(ni)).collect(),
            w_arm: ns.iter().map(|&ni| vec![Vec6::zeros(); ni]).collect(),
            lambda_g: vec![Vec6::zeros(); n],
            y_arm: ns.iter().map(|&ni| DVector::zeros(ni)).collect(),
            rhs: DVector::zeros(n),
            d_llt: DMatrix::zeros(n, n),
            w: DMatrix::zeros(n, m),
            mem: MemBuffer::new(req),
            p: vec![Matrix6::zeros(); k],
            a: vec![Vec6::zeros(); k],
            x_blocks: vec![Matrix6::zeros(); k - 1],
            schur: DMatrix::zeros(if k > 2 { m } else { 0 }, if k > 2 { m } else { 0 }),
            schur_rhs: DVector::zeros(m),
        }
    }

    /// The internal wrench of arm j (1-based, 2…k) in the star basis: `ε_j`, block j − 2 of
    /// [`Self::eps`].
    pub fn eps_block(&self, j: usize) -> Vec6 {
        Vec6::from_column_slice(&self.eps.as_slice()[6 * (j - 2)..6 * (j - 1)])
    }
}

impl std::fmt::Debug for DualArmData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DualArmData").field("object_pose", &self.object_pose).field("eps", &self.eps).finish_non_exhaustive()
    }
}
