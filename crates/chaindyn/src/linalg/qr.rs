//! Column-pivoted Householder QR, for picking independent columns.
//!
//! Hand-written, not nalgebra's `ColPivQR` or faer's: only the pivot order is used (it decides
//! which joints become pseudovelocities, an observable choice), and the libraries pivot
//! differently: nalgebra's on the largest *entry* of the trailing block (`icamax_full`, read in
//! nalgebra 0.35), so the selected joints, and everything computed from them, would change;
//! faer's keeps down-dated column norms instead of recomputing them, so it can break near-ties
//! differently (not tried: no measurement says this QR costs anything — it runs only when a
//! selection is picked automatically, not per step with a fixed selection). Here every remaining column's norm below
//! row k is recomputed at each step and the lowest index wins a tie.

use super::QR_RANK_TOL;
use nalgebra::DMatrix;

/// Column-pivoted Householder QR of the `rows × n` matrix in `a` (overwritten): the first
/// `rows` pivot columns go to `pivots`. `Err(k)` (the numerical rank) if the next pivot
/// column's norm is at most `QR_RANK_TOL ·` the largest column norm of the input.
pub(crate) fn pivot_columns(a: &mut DMatrix<f64>, rows: usize, pivots: &mut Vec<usize>) -> Result<(), usize> {
    let n = a.ncols();
    pivots.clear();
    pivots.extend(0..n);
    let scale = (0..n).map(|j| a.view((0, j), (rows, 1)).norm()).fold(0.0, f64::max);
    for k in 0..rows {
        // Pick the remaining column with the largest norm below row k.
        let (best, norm) = (k..n).map(|j| (j, a.view((k, j), (rows - k, 1)).norm())).fold((k, -1.0), |m, x| if x.1 > m.1 { x } else { m });
        if !(norm > QR_RANK_TOL * scale) {
            return Err(k);
        }
        a.swap_columns(k, best);
        pivots.swap(k, best);
        // Householder reflector on column k, rows k..rows.
        let alpha = if a[(k, k)] > 0.0 { -norm } else { norm };
        a[(k, k)] -= alpha;
        let vnorm2: f64 = (k..rows).map(|r| a[(r, k)] * a[(r, k)]).sum();
        if vnorm2 > 0.0 {
            for j in k + 1..n {
                let dot: f64 = (k..rows).map(|r| a[(r, k)] * a[(r, j)]).sum();
                let s = 2.0 * dot / vnorm2;
                for r in k..rows {
                    let v = a[(r, k)];
                    a[(r, j)] -= s * v;
                }
            }
        }
        a[(k, k)] = alpha;
        for r in k + 1..rows {
            a[(r, k)] = 0.0;
        }
    }
    pivots.truncate(rows);
    Ok(())
}
