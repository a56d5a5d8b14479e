//! A subspace of M⁶ or F⁶ given by a basis of `k ≤ 6` columns, stored in a zero-padded
//! `Matrix6` (Featherstone §3.3: the matrix "serves to define both a subspace and a basis").

use crate::spatial::Vec6;
use nalgebra::{Dyn, Matrix6, MatrixView, U1, U6};

/// A view of the `6 × k` basis matrix.
pub type BasisView<'a> = MatrixView<'a, f64, U6, Dyn, U1, U6>;

/// `k` basis columns (6-vectors, `[linear; angular]`); columns `k..6` of the storage are zero.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Subspace {
    m: Matrix6<f64>,
    cols: usize,
}

impl Default for Subspace {
    fn default() -> Self {
        Self::empty()
    }
}

impl Subspace {
    /// At most six columns, and the storage beyond them zero (what a restored state must
    /// hold before it is used).
    #[cfg(feature = "serde")]
    pub(crate) fn well_formed(&self) -> bool {
        self.cols <= 6 && self.m.columns(self.cols, 6 - self.cols).iter().all(|x| *x == 0.0)
    }

    /// The zero-dimensional subspace.
    pub fn empty() -> Self {
        Self { m: Matrix6::zeros(), cols: 0 }
    }

    /// From up to six columns. Panics on more than six.
    #[track_caller]
    pub fn from_columns(cols: &[Vec6]) -> Self {
        assert!(cols.len() <= 6, "a subspace of a 6-space has at most 6 basis columns, got {}", cols.len());
        let mut m = Matrix6::zeros();
        for (j, c) in cols.iter().enumerate() {
            m.set_column(j, c);
        }
        Self { m, cols: cols.len() }
    }

    /// From a `6 × k` matrix given column-major (`data.len() = 6 k`, `k ≤ 6`). Panics otherwise.
    #[track_caller]
    pub fn from_column_major(data: &[f64]) -> Self {
        assert!(data.len() % 6 == 0 && data.len() <= 36, "expected a 6 × k matrix (k ≤ 6) column-major, got {} entries", data.len());
        let mut m = Matrix6::zeros();
        m.as_mut_slice()[..data.len()].copy_from_slice(data);
        Self { m, cols: data.len() / 6 }
    }

    /// From the first `cols` columns of a 6 × 6 matrix (the rest is ignored).
    #[track_caller]
    pub fn from_leading_columns(m: &Matrix6<f64>, cols: usize) -> Self {
        assert!(cols <= 6, "at most 6 columns, got {cols}");
        let mut s = Self { m: *m, cols };
        s.m.columns_mut(cols, 6 - cols).fill(0.0);
        s
    }

    /// Number of basis columns `k`.
    #[inline]
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The `6 × k` basis matrix (a view; no allocation).
    #[inline]
    pub fn matrix(&self) -> BasisView<'_> {
        self.m.columns(0, self.cols)
    }

    /// The zero-padded 6 × 6 storage.
    #[inline]
    pub fn padded(&self) -> &Matrix6<f64> {
        &self.m
    }

    /// Column `j` (panics if `j` is not below the column count).
    #[inline]
    #[track_caller]
    pub fn column(&self, j: usize) -> Vec6 {
        assert!(j < self.cols, "column {j} of a {}-column basis", self.cols);
        self.m.column(j).into_owned()
    }

    /// Each column `[l; a]` rotated to `[R l; R a]` (same reference point, new axes).
    pub fn rotated(&self, r: &nalgebra::Matrix3<f64>) -> Subspace {
        let mut out = *self;
        for j in 0..self.cols {
            let c = self.m.column(j);
            let l = r * nalgebra::Vector3::new(c[0], c[1], c[2]);
            let a = r * nalgebra::Vector3::new(c[3], c[4], c[5]);
            out.m.set_column(j, &crate::spatial::vec6(&l, &a));
        }
        out
    }
}
