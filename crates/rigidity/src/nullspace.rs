use nalgebra::{DMatrix, Matrix3x6};

use crate::Vec3;

/// Agent i's 3 × 6 block of the null-space basis `T` of Theorem II.16, for its position
/// `q = p_i − p_ref` relative to a reference point: three translations, then the three
/// rotations `(q_y, −q_x, 0)`, `(q_z, 0, −q_x)`, `(0, q_z, −q_y)`.
pub fn null_space_block(q: &Vec3) -> Matrix3x6<f64> {
    #[rustfmt::skip]
    let block = Matrix3x6::new(
        1.0, 0.0, 0.0, q.y,  q.z,  0.0,
        0.0, 1.0, 0.0, -q.x, 0.0,  q.z,
        0.0, 0.0, 1.0, 0.0,  -q.x, -q.y,
    );
    block
}

/// The 3n × 6 null-space basis `T` about `reference` (any point: Remark II.17). Its
/// columns span the kernel of `RᵀWR` for every connected framework with positive weights.
/// They are not orthonormal; see [`null_space_projector`].
pub fn null_space_basis(positions: &[Vec3], reference: &Vec3) -> DMatrix<f64> {
    let mut t = DMatrix::zeros(3 * positions.len(), 6);
    for (i, p) in positions.iter().enumerate() {
        t.fixed_view_mut::<3, 6>(3 * i, 0)
            .copy_from(&null_space_block(&(p - reference)));
    }
    t
}

/// The orthogonal projector `T (TᵀT)⁻¹ Tᵀ` onto the span of `T`, or `None` when `TᵀT` is
/// singular (all agents collinear, where the rotation about the line is no motion).
pub fn null_space_projector(basis: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let gram = basis.transpose() * basis;
    let cholesky = gram.clone().cholesky()?;
    let scale = gram.diagonal().max().max(1.0);
    // Cholesky succeeds on nearly singular Gram matrices too; a tiny pivot means collinear.
    if cholesky.l().diagonal().min().powi(2) < 1e-12 * scale {
        return None;
    }
    let solved = cholesky.solve(&basis.transpose());
    Some(basis * solved)
}
