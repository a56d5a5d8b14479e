//! The buffers of the closed chain's forward-dynamics derivatives
//! ([`super::derivatives::forward_dynamics_derivatives`]), held by [`super::DualArmData`].

use crate::algorithms::PointDerivatives;
use crate::model::Model;
use nalgebra::{DMatrix, DVector};

/// Derivatives of the closed chain's constrained forward dynamics at a state, in full joint
/// coordinates `q ∈ ℝ^N12` (docs/derivatives.md §7): every matrix has one row per output entry
/// and one column per input entry (`q`, `q̇` or `τ`, N12 columns each), as Pinocchio's
/// `computeConstraintDynamicsDerivatives`. Wrenches are world coordinates: ε and Y about the
/// object's centre of mass, `f_i` at tool i's origin (as [`super::forward_dynamics`]).
#[derive(Clone, Debug, Default)]
pub struct ChainDerivatives {
    /// `∂q̈/∂q` (N12 × N12).
    pub dqdd_dq: DMatrix<f64>,
    /// `∂q̈/∂q̇` (N12 × N12).
    pub dqdd_dqd: DMatrix<f64>,
    /// `∂q̈/∂τ` (N12 × N12, symmetric to rounding).
    pub dqdd_dtau: DMatrix<f64>,
    /// `∂ε/∂q` (6 × N12).
    pub deps_dq: DMatrix<f64>,
    /// `∂ε/∂q̇` (6 × N12).
    pub deps_dqd: DMatrix<f64>,
    /// `∂ε/∂τ` (6 × N12).
    pub deps_dtau: DMatrix<f64>,
    /// `∂Y/∂q` (6 × N12), the object wrench.
    pub dy_dq: DMatrix<f64>,
    /// `∂Y/∂q̇` (6 × N12).
    pub dy_dqd: DMatrix<f64>,
    /// `∂Y/∂τ` (6 × N12).
    pub dy_dtau: DMatrix<f64>,
    /// `∂f_i/∂q` per arm (6 × N12 each).
    pub df_dq: Vec<DMatrix<f64>>,
    /// `∂f_i/∂q̇` per arm.
    pub df_dqd: Vec<DMatrix<f64>>,
    /// `∂f_i/∂τ` per arm.
    pub df_dtau: Vec<DMatrix<f64>>,
    // Scratch: each arm's object point (its derivatives), the partial derivatives of the
    // KKT residuals at fixed (q̈, ε) and of Y, and one arm vector per arm.
    pub(crate) points: Vec<PointDerivatives>,
    pub(crate) r1_dq: DMatrix<f64>,
    pub(crate) r1_dqd: DMatrix<f64>,
    pub(crate) r2_dq: DMatrix<f64>,
    pub(crate) r2_dqd: DMatrix<f64>,
    pub(crate) y_dq: DMatrix<f64>,
    pub(crate) y_dqd: DMatrix<f64>,
    pub(crate) arm_vec: Vec<DVector<f64>>,
}

impl ChainDerivatives {
    /// Buffers for the arms `arms` (in the chain's order).
    pub(crate) fn new<'a>(arms: impl Iterator<Item = &'a Model> + Clone) -> Self {
        let n: usize = arms.clone().map(Model::dof).sum();
        let k = arms.clone().count();
        let sq = || DMatrix::zeros(n, n);
        let w = || DMatrix::zeros(6, n);
        let per_arm = || (0..k).map(|_| DMatrix::zeros(6, n)).collect::<Vec<_>>();
        Self {
            dqdd_dq: sq(),
            dqdd_dqd: sq(),
            dqdd_dtau: sq(),
            deps_dq: w(),
            deps_dqd: w(),
            deps_dtau: w(),
            dy_dq: w(),
            dy_dqd: w(),
            dy_dtau: w(),
            df_dq: per_arm(),
            df_dqd: per_arm(),
            df_dtau: per_arm(),
            points: arms.clone().map(PointDerivatives::new).collect(),
            r1_dq: sq(),
            r1_dqd: sq(),
            r2_dq: w(),
            r2_dqd: w(),
            y_dq: w(),
            y_dqd: w(),
            arm_vec: arms.map(|m| DVector::zeros(m.dof())).collect(),
        }
    }
}
