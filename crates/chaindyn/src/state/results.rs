//! The states of the closed chain's results as the front ends hand them out: its terms at a
//! state ([`ChainTerms`]), its forward dynamics at one state or a batch of them
//! ([`ChainDynamics`]) and a choice of pseudovelocities evaluated at a state
//! ([`ChainReduction`]): plain numbers, whose shapes are checked against each other.

use super::{finite, length, Saved, StateError, StateKind};
use crate::closed_chain::reduction::ReductionKind;
use crate::model::MAX_DOF;
use crate::spatial::Vec6;
use nalgebra::{Matrix4, Matrix6, Vector3};
use serde::{Deserialize, Serialize};

/// A dense matrix: its shape and its entries, column-major.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dense {
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// The entries, column by column.
    pub data: Vec<f64>,
}

impl Dense {
    /// A `rows × cols` matrix of the column-major `data` (its length is checked on restore).
    pub fn new(rows: usize, cols: usize, data: Vec<f64>) -> Self {
        Self { rows, cols, data }
    }
}

/// `m` is `rows × cols`, holds as many finite entries.
fn dense(kind: StateKind, what: &str, m: &Dense, rows: usize, cols: usize) -> Result<(), StateError> {
    length(kind, &format!("{what} rows"), rows, m.rows)?;
    length(kind, &format!("{what} columns"), cols, m.cols)?;
    length(kind, &format!("{what} entries"), rows * cols, m.data.len())?;
    finite(kind, what, &m.data)
}

fn vector(kind: StateKind, what: &str, v: &[f64], len: usize) -> Result<(), StateError> {
    length(kind, what, len, v.len())?;
    finite(kind, what, v)
}

fn at_most(kind: StateKind, what: &str, got: usize, limit: usize) -> Result<(), StateError> {
    if got > limit {
        return Err(StateError::TooLarge { kind, what: what.into(), limit, got });
    }
    Ok(())
}

/// The closed chain's terms at a state (docs/theory.md §2–§3), N12 = N1 + N2 joints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChainTerms {
    /// `D*` (N12 × N12).
    pub d_star: Dense,
    /// `A*` (6 × N12).
    pub a_star: Dense,
    /// `C` (N12).
    pub c: Vec<f64>,
    /// `H_A` (N12).
    pub h_a: Vec<f64>,
    /// `H_B q̇` (N12).
    pub h_b_qd: Vec<f64>,
    /// `Ȧ* q̇`.
    pub a_star_dot_qd: Vec6,
    /// `G` (6 × N12).
    pub g: Dense,
    /// `Λ`.
    pub lambda: Matrix6<f64>,
    /// The object's pose, homogeneous.
    pub object_pose: Matrix4<f64>,
    /// The object's twist.
    pub object_twist: Vec6,
    /// `L₁`, `L₂`.
    pub l: [Matrix6<f64>; 2],
    /// `J'₁` (6 × N1), `J'₂` (6 × N2).
    pub j_prime: [Dense; 2],
    /// `β₁`, `β₂`.
    pub beta: [Vec6; 2],
    /// `r₁`, `r₂`.
    pub r: [Vector3<f64>; 2],
    /// `h_c`.
    pub h_c: Vec6,
}

impl Saved for ChainTerms {
    const KIND: StateKind = StateKind::ChainTerms;
    type State = ChainTerms;

    fn to_state(&self) -> ChainTerms {
        self.clone()
    }

    /// Each arm at most [`MAX_DOF`] joints (the columns of its `J'`), every shape that of
    /// N12 = N1 + N2 joints, every number finite.
    fn from_state(s: ChainTerms) -> Result<Self, StateError> {
        let kind = Self::KIND;
        let (n1, n2) = (s.j_prime[0].cols, s.j_prime[1].cols);
        at_most(kind, "terms J_prime[0] columns", n1, MAX_DOF)?;
        at_most(kind, "terms J_prime[1] columns", n2, MAX_DOF)?;
        let n = n1 + n2;
        dense(kind, "terms J_prime[0]", &s.j_prime[0], 6, n1)?;
        dense(kind, "terms J_prime[1]", &s.j_prime[1], 6, n2)?;
        dense(kind, "terms D_star", &s.d_star, n, n)?;
        dense(kind, "terms A_star", &s.a_star, 6, n)?;
        dense(kind, "terms G", &s.g, 6, n)?;
        for (what, v) in [("terms C", &s.c), ("terms H_A", &s.h_a), ("terms H_B_qd", &s.h_b_qd)] {
            vector(kind, what, v, n)?;
        }
        finite(kind, "terms Lambda", s.lambda.as_slice())?;
        finite(kind, "terms object_pose", s.object_pose.as_slice())?;
        for (what, v) in [("terms A_star_dot_qd", &s.a_star_dot_qd), ("terms object_twist", &s.object_twist), ("terms beta[0]", &s.beta[0]), ("terms beta[1]", &s.beta[1]), ("terms h_c", &s.h_c)] {
            finite(kind, what, v.as_slice())?;
        }
        for i in 0..2 {
            finite(kind, &format!("terms L[{i}]"), s.l[i].as_slice())?;
            finite(kind, &format!("terms r[{i}]"), s.r[i].as_slice())?;
        }
        Ok(s)
    }
}

/// The closed chain's forward dynamics at one state, or at a batch of them (each quantity
/// then one row per state, row-major).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChainDynamics {
    /// The number of states of a batch; `None` for one state.
    pub batch: Option<usize>,
    /// N12, the joints.
    pub dof: usize,
    /// The joint accelerations (N12 a state).
    pub qdd: Vec<f64>,
    /// The internal wrench `ε` (6 a state).
    pub eps: Vec<f64>,
    /// The object wrench `Y` (6 a state).
    pub y: Vec<f64>,
    /// Arm 1's wrench on the object (6 a state).
    pub f1: Vec<f64>,
    /// Arm 2's wrench on the object (6 a state).
    pub f2: Vec<f64>,
}

impl Saved for ChainDynamics {
    const KIND: StateKind = StateKind::ChainDynamics;
    type State = ChainDynamics;

    fn to_state(&self) -> ChainDynamics {
        self.clone()
    }

    /// At most two arms' joints, each quantity of its length for the states, every number
    /// finite.
    fn from_state(s: ChainDynamics) -> Result<Self, StateError> {
        let kind = Self::KIND;
        at_most(kind, "dynamics dof", s.dof, 2 * MAX_DOF)?;
        let rows = s.batch.unwrap_or(1);
        // The rows are bounded by the bytes that hold the wrenches (8 bytes a number).
        length(kind, "dynamics eps", rows.saturating_mul(6), s.eps.len())?;
        vector(kind, "dynamics qdd", &s.qdd, rows * s.dof)?;
        for (what, v) in [("dynamics eps", &s.eps), ("dynamics Y", &s.y), ("dynamics f1", &s.f1), ("dynamics f2", &s.f2)] {
            vector(kind, what, v, rows * 6)?;
        }
        Ok(s)
    }
}

/// A choice of pseudovelocities `ν = B q̇` evaluated at a state (docs/theory.md §4):
/// N12 joints, k = N12 − 6 pseudovelocities.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChainReduction {
    /// Which kind of B.
    pub kind: ReductionKind,
    /// The joints B selects.
    pub selection: Vec<usize>,
    /// `Π` (N12 × 6).
    pub pi: Dense,
    /// `Σ` (N12 × k).
    pub sigma: Dense,
    /// `B` (k × N12).
    pub b: Dense,
    /// `Ḃ q̇` (k).
    pub b_dot_qd: Vec<f64>,
    /// `ν` (k).
    pub nu: Vec<f64>,
    /// `T = [A*; B]` (N12 × N12).
    pub t: Dense,
    /// A given B and its `Ḃ q̇`, as the caller gave them (for [`ReductionKind::Given`]).
    pub given: Option<(Dense, Vec<f64>)>,
}

impl Saved for ChainReduction {
    const KIND: StateKind = StateKind::ChainReduction;
    type State = ChainReduction;

    fn to_state(&self) -> ChainReduction {
        self.clone()
    }

    /// At most two arms' joints (the rows of `T`), more than 6; every shape that of N12
    /// joints; selected joints below N12; a given B (of N12 columns) exactly for the given
    /// kind; every number finite.
    fn from_state(s: ChainReduction) -> Result<Self, StateError> {
        let kind = Self::KIND;
        let n = s.t.rows;
        at_most(kind, "reduction T rows", n, 2 * MAX_DOF)?;
        if n <= 6 {
            return Err(StateError::OutOfRange { kind, what: "reduction T rows".into(), value: n as f64, rule: "more than 6" });
        }
        let k = n - 6;
        dense(kind, "reduction T", &s.t, n, n)?;
        dense(kind, "reduction Pi", &s.pi, n, 6)?;
        dense(kind, "reduction Sigma", &s.sigma, n, k)?;
        dense(kind, "reduction B", &s.b, k, n)?;
        vector(kind, "reduction B_dot_qd", &s.b_dot_qd, k)?;
        vector(kind, "reduction nu", &s.nu, k)?;
        if let Some(&j) = s.selection.iter().find(|&&j| j >= n) {
            return Err(StateError::TooLarge { kind, what: "reduction selected joint".into(), limit: n - 1, got: j });
        }
        at_most(kind, "reduction selection length", s.selection.len(), n)?;
        match (&s.given, s.kind) {
            (Some((b, b_dot_qd)), ReductionKind::Given) => {
                dense(kind, "reduction given B", b, k, n)?;
                vector(kind, "reduction given B_dot_qd", b_dot_qd, k)?;
            }
            (None, ReductionKind::Joints | ReductionKind::Object) => {}
            (given, _) => {
                return Err(StateError::Length { kind, what: "reduction given B (1 for the given kind, else 0)".into(), expected: usize::from(s.kind == ReductionKind::Given), got: usize::from(given.is_some()) });
            }
        }
        Ok(s)
    }
}
