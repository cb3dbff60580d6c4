use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::Vec3;

/// Relative tolerance under which an eigenvalue counts as zero:
/// `λ ≤ ZERO_TOLERANCE · max(1, λmax)`.
pub const ZERO_TOLERANCE: f64 = 1e-8;

/// Relative gap `λ8 − λ7` under which λ7 is treated as repeated (its eigenvector, and so
/// its gradient, is then not defined).
pub const SIMPLE_GAP_TOLERANCE: f64 = 1e-7;

/// Eigenvalues (ascending) and unit eigenvectors of a symmetric rigidity matrix.
#[derive(Debug, Clone)]
pub struct Spectrum {
    eigenvalues: Vec<f64>,
    /// Column k is the unit eigenvector of `eigenvalues[k]`.
    eigenvectors: DMatrix<f64>,
}

impl Spectrum {
    /// Decomposes a symmetric 3n × 3n matrix (n ≥ 3). Eigenvectors are given a
    /// deterministic sign: their largest-magnitude entry is positive.
    pub fn of_symmetric(matrix: DMatrix<f64>) -> Self {
        assert!(
            matrix.is_square() && matrix.nrows() >= 9 && matrix.nrows().is_multiple_of(3),
            "a symmetric rigidity matrix is 3n x 3n with n >= 3"
        );
        let eig = SymmetricEigen::new(matrix);
        let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let eigenvalues: Vec<f64> = order.iter().map(|&k| eig.eigenvalues[k]).collect();
        let mut eigenvectors = DMatrix::zeros(eig.eigenvectors.nrows(), order.len());
        for (dst, &src) in order.iter().enumerate() {
            let mut column = eig.eigenvectors.column(src).into_owned();
            let pivot = column.iamax();
            if column[pivot] < 0.0 {
                column.neg_mut();
            }
            eigenvectors.set_column(dst, &column);
        }
        Self {
            eigenvalues,
            eigenvectors,
        }
    }

    /// All eigenvalues, ascending.
    pub fn eigenvalues(&self) -> &[f64] {
        &self.eigenvalues
    }

    pub fn eigenvectors(&self) -> &DMatrix<f64> {
        &self.eigenvectors
    }

    /// The rigidity eigenvalue λ7 (7th smallest).
    pub fn lambda7(&self) -> f64 {
        self.eigenvalues[6]
    }

    /// λ8, when the matrix has an 8th eigenvalue (always for n ≥ 3).
    pub fn lambda8(&self) -> Option<f64> {
        self.eigenvalues.get(7).copied()
    }

    /// The largest eigenvalue, the scale for the relative tolerances.
    pub fn lambda_max(&self) -> f64 {
        *self.eigenvalues.last().expect("non-empty")
    }

    fn zero_threshold(&self) -> f64 {
        ZERO_TOLERANCE * self.lambda_max().max(1.0)
    }

    /// Rank of the weighted rigidity matrix: the number of eigenvalues of `RᵀWR` above
    /// the relative zero threshold.
    pub fn rank(&self) -> usize {
        let threshold = self.zero_threshold();
        self.eigenvalues.iter().filter(|&&l| l > threshold).count()
    }

    /// Infinitesimal rigidity (Theorem II.18): λ7 > 0 under the relative tolerance, which
    /// for n ≥ 3 is the same as rank = 3n − 6.
    pub fn is_infinitesimally_rigid(&self) -> bool {
        self.lambda7() > self.zero_threshold()
    }

    /// λ7 is positive and separated from λ8, so its eigenvector and gradient exist.
    pub fn lambda7_is_simple(&self) -> bool {
        self.is_infinitesimally_rigid()
            && self.lambda8().is_none_or(|l8| {
                l8 - self.lambda7() > SIMPLE_GAP_TOLERANCE * self.lambda_max().max(1.0)
            })
    }

    /// The unit rigidity eigenvector (eigenvector of λ7), interleaved layout.
    pub fn rigidity_eigenvector(&self) -> DVector<f64> {
        self.eigenvectors.column(6).into_owned()
    }

    /// The rigidity eigenvector as one 3-vector per agent.
    pub fn rigidity_eigenvector_blocks(&self) -> Vec<Vec3> {
        to_blocks(&self.rigidity_eigenvector())
    }
}

/// Splits an interleaved 3n-vector into n 3-vectors.
pub fn to_blocks(x: &DVector<f64>) -> Vec<Vec3> {
    assert!(x.len().is_multiple_of(3));
    x.as_slice()
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect()
}

/// Joins n 3-vectors into an interleaved 3n-vector.
pub fn from_blocks(blocks: &[Vec3]) -> DVector<f64> {
    DVector::from_iterator(
        3 * blocks.len(),
        blocks.iter().flat_map(|b| b.iter().copied()),
    )
}
