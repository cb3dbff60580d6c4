//! Power-iteration estimator of the rigidity eigenvector (eq. 17/24 corrected, math.md)
//! and λ̂7 (Corollary V.4), fed by the consensus outputs.

use messages::{CHANNELS, Vec3};
use nalgebra::{Matrix3, Matrix6, Vector6};
use rigidity::null_space_block;
use scenario::{EigenGains, EstimatorMode};

use crate::AgentConfig;
use crate::neighbours::Neighbour;

/// Smallest `(min pivot / max pivot)²` of the Gram estimate's Cholesky factor that the
/// projected estimator inverts.
const GRAM_MIN_CONDITION: f64 = 1e-4;

/// `v̄2_i`: the mean of the three squared-component channels (eq. 24 corrected).
pub(crate) fn v2_bar(z: &[f64; CHANNELS]) -> f64 {
    (z[6] + z[7] + z[8]) / 3.0
}

/// `λ̂7 = (k3/k2)(1 − v̄2)`.
pub(crate) fn lambda7_hat(gains: &EigenGains, z: &[f64; CHANNELS]) -> f64 {
    gains.k3 / gains.k2 * (1.0 - v2_bar(z))
}

/// `v̂̇_i = −k1 (P v̂)_i − k2 (𝓡̂ v̂)_i − k3 (v̄2_i − 1) v̂_i`, with `P` the paper's `TTᵀ`
/// or the orthogonal projector onto the null space, both from consensus; `weights` are
/// the `W_ij` of `neighbours`, in order.
pub(crate) fn eigenvector_rate(
    cfg: &AgentConfig,
    position: &Vec3,
    eigenvector: &Vec3,
    z: &[f64; CHANNELS],
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
) -> Vec3 {
    let averages = Vector6::new(z[0], z[1], z[2], z[3], z[4], z[5]);
    let block = null_space_block(position);
    let projection: Vec3 = match cfg.mode {
        EstimatorMode::Paper => cfg.n as f64 * (block * averages),
        EstimatorMode::Projected | EstimatorMode::Oracle => block * gram_solve(z, &averages),
    };
    let mut rigidity_product = Vec3::zeros();
    for (nb, &(w, _)) in neighbours.iter().zip(weights) {
        rigidity_product += w * nb.offset * nb.offset.dot(&(eigenvector - nb.state.eigenvector));
    }
    let g = cfg.gains;
    -g.k1 * projection - g.k2 * rigidity_product - g.k3 * (v2_bar(z) - 1.0) * eigenvector
}

/// `(TᵀT/n)⁻¹ a` with the Gram matrix built from the consensus averages of `p̂` and its
/// second moments: `[[I, A(p̄)], [A(p̄)ᵀ, avg(AᵀA)]]`.
fn gram_solve(z: &[f64; CHANNELS], a: &Vector6<f64>) -> Vector6<f64> {
    let (px, py, pz) = (z[9], z[10], z[11]);
    let (xx, yy, zz, xy, xz, yz) = (z[12], z[13], z[14], z[15], z[16], z[17]);
    #[rustfmt::skip]
    let rotation = Matrix3::new(
        py,  pz,  0.0,
        -px, 0.0, pz,
        0.0, -px, -py,
    );
    #[rustfmt::skip]
    let second = Matrix3::new(
        xx + yy, yz,      -xz,
        yz,      xx + zz, xy,
        -xz,     xy,      yy + zz,
    );
    let mut gram = Matrix6::identity();
    gram.fixed_view_mut::<3, 3>(0, 3).copy_from(&rotation);
    gram.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&rotation.transpose());
    gram.fixed_view_mut::<3, 3>(3, 3).copy_from(&second);
    // Until consensus has converged, the channels hold local (rank-3) moments and the
    // "Gram matrix" is singular or indefinite. Then the deflation term is left out: the
    // unscaled TTᵀ direction instead would have gain k1·μmax/n, far too stiff for the
    // step. The true Gram's conditioning is far above the threshold (μmin/μmax ≈ 0.02
    // for the octahedron), and consensus reaches it within a few time constants 1/γ.
    match gram.cholesky() {
        Some(c) => {
            let pivots = c.l_dirty().diagonal();
            let (lo, hi) = (pivots.min(), pivots.max());
            if lo * lo > GRAM_MIN_CONDITION * hi * hi {
                c.solve(a)
            } else {
                Vector6::zeros()
            }
        }
        None => Vector6::zeros(),
    }
}
