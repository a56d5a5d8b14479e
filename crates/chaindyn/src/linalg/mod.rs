//! The crate's dense factorisations, in one private place: Cholesky ([`llt`]), LU with
//! partial pivoting ([`lu`]) and column-pivoted QR ([`qr`]).
//!
//! Hand-written kernels are kept only where they pay or where a library routine would change
//! the results: each says why next to its definition. Everything else calls faer or nalgebra.
//!
//! # Tolerance policy
//!
//! Every threshold a factorisation is judged by is one of the constants below. Each is
//! relative (to the scale named with it), so that they do not depend on units. A factorisation
//! that fails its test is reported as an error by the caller (a singular mass matrix, a
//! rank-deficient chain, a singular `T`, a subspace that is not positive definite); none of
//! them changes a result that passes.

pub(crate) mod llt;
pub(crate) mod lu;
pub(crate) mod qr;

/// Arm mass matrix `D = L Lᵀ`: a pivot counts as zero unless `L_kk² > MASS_PIVOT_TOL · |D_kk|`
/// (guards the forward dynamics and the operational-space inertia of one arm against a
/// singular or indefinite `D`).
pub(crate) const MASS_PIVOT_TOL: f64 = 1e-12;

/// Contact subspace blocks (leading `n × n` of a 6 × 6, `n ≤ 6`): pivot `j` counts as zero
/// unless the reduced pivot `d_j = a_jj − Σ_k l_jk² > CONTACT_PIVOT_TOL · |a_jj|` (guards the
/// inverse inertias `Φ`, `Φ₂₂` and the contact Schur complements against losing definiteness).
pub(crate) const CONTACT_PIVOT_TOL: f64 = 1e-12;

/// Closed-chain 6 × 6 Schur complement `A* D*⁻¹ A*ᵀ`: singular unless every
/// `L_kk² > SCHUR_PIVOT_TOL · max diag` (guards the internal wrench ε against a chain that lost
/// rank at a singular configuration).
pub(crate) const SCHUR_PIVOT_TOL: f64 = 1e-12;

/// The Gram matrix `A* A*ᵀ` of the closure projections: singular unless every
/// `L_kk² > GRAM_PIVOT_TOL · max diag` (guards the Newton and velocity projections).
pub(crate) const GRAM_PIVOT_TOL: f64 = 1e-12;

/// Numerical rank of `A*` for error reports: eigenvalues of `A* A*ᵀ` above
/// `RANK_EIGEN_TOL · λ_max`, i.e. singular values above `1e-6 σ_max`.
pub(crate) const RANK_EIGEN_TOL: f64 = 1e-12;

/// `T = [A*; B]`: singular unless its smallest LU pivot exceeds `LU_PIVOT_TOL · max |T_ij|`
/// (guards the pseudovelocity inverse `T⁻¹ = [Π, Σ]` against a B that does not complement A*).
pub(crate) const LU_PIVOT_TOL: f64 = 1e-10;

/// Column-pivoted QR picking independent joints: rank-deficient when the next pivot column's
/// norm below the diagonal is at most `QR_RANK_TOL ·` the largest column norm of the input
/// (guards the automatic choice of pseudovelocities).
pub(crate) const QR_RANK_TOL: f64 = 1e-9;

/// Up to this size the dense Cholesky kernels are the hand-written loops of [`llt`] rather
/// than faer's: for a 7 × 7 mass matrix faer's per-call dispatch costs ~2 000 instructions per
/// factorization or solve (measured with callgrind), about 5–10× the arithmetic itself.
/// Larger systems go to faer's in-place routines.
pub(crate) const SMALL: usize = 12;

/// Calls `$f::<N>($args)` for the runtime size `$n` in `1..=SMALL` (the kernels are
/// monomorphised per size so that their loops unroll and lose their bounds checks).
macro_rules! by_size {
    ($n:expr, $f:ident ( $($arg:expr),* )) => {
        match $n {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            6 => $f::<6>($($arg),*),
            7 => $f::<7>($($arg),*),
            8 => $f::<8>($($arg),*),
            9 => $f::<9>($($arg),*),
            10 => $f::<10>($($arg),*),
            11 => $f::<11>($($arg),*),
            12 => $f::<12>($($arg),*),
            // invariant: every caller checks `(1..=SMALL).contains(&n)` first.
            _ => unreachable!("by_size: n = {} is not in 1..=SMALL", $n),
        }
    };
}
pub(crate) use by_size;
