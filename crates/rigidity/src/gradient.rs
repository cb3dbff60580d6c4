use crate::weights::PairWeight;
use crate::{Framework, Vec3};

/// `∂λ7/∂p_i` with the weights held fixed (eq. 13 corrected):
/// `Σ_{j∈N_i} 2 W_ij s_ij (v_i − v_j)`, `s_ij = (p_i − p_j)·(v_i − v_j)`, for the unit
/// eigenvector `v` of a simple λ7 (one 3-vector per agent).
pub fn lambda7_gradient_fixed(framework: &Framework, eigenvector: &[Vec3]) -> Vec<Vec3> {
    let p = framework.positions();
    let mut grad = vec![Vec3::zeros(); framework.n()];
    for e in framework.edges() {
        let dv = eigenvector[e.i] - eigenvector[e.j];
        let s = (p[e.i] - p[e.j]).dot(&dv);
        let term = 2.0 * e.weight * s * dv;
        grad[e.i] += term;
        grad[e.j] -= term;
    }
    grad
}

/// `∂λ7/∂p_k` with state-dependent weights `W_uv(p)` over the pairs given: the fixed-weight
/// part plus `Σ_uv S_uv ∂W_uv/∂p_k`, `S_uv = s_uv²`, including pairs that do not touch k
/// but whose weight depends on `p_k` (the collision factor α).
pub fn lambda7_gradient_weighted(
    positions: &[Vec3],
    pairs: &[PairWeight],
    eigenvector: &[Vec3],
) -> Vec<Vec3> {
    let mut grad = vec![Vec3::zeros(); positions.len()];
    for pair in pairs {
        let (u, v) = (pair.u, pair.v);
        let dv = eigenvector[u] - eigenvector[v];
        let s = (positions[u] - positions[v]).dot(&dv);
        let term = 2.0 * pair.weight * s * dv;
        grad[u] += term;
        grad[v] -= term;
        for (g, dw) in grad.iter_mut().zip(&pair.gradient) {
            *g += s * s * dw;
        }
    }
    grad
}
