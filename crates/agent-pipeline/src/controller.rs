//! The gradient controller (eq. 34): the weights `W_ij` and `∂W_ij/∂p_i` of the edges
//! touching i as agent i estimates them, the normalised λ7 gradient estimate, the
//! potential's gain and the speed saturation.

use messages::{Measurements, Vec3};
use rigidity::weights::{WeightParams, product_rule};

use crate::AgentConfig;
use crate::eigen::v2_bar;
use crate::neighbours::Neighbour;

/// `c_i = Π_k s(ℓ_ik) · s(o_i)` and `∂c_i/∂p_i`, from the measured ranges and obstacle
/// clearance.
pub(crate) fn collision_factor(
    params: &WeightParams,
    neighbours: &[Neighbour],
    measurements: &Measurements,
) -> (f64, Vec3) {
    let mut factors: Vec<(f64, f64, Vec3)> = neighbours
        .iter()
        .map(|nb| (nb.proximity.0, nb.proximity.1, nb.unit))
        .collect();
    if let Some((clearance, gradient)) = measurements.obstacle_clearance {
        let (value, derivative) = params.clearance_factor(clearance);
        factors.push((value, derivative, gradient));
    }
    let (value, contributions) = product_rule(&factors);
    (value, contributions.iter().sum())
}

/// `W_ij = α β γa γb` and `∂W_ij/∂p_i` as agent i estimates them: ranges measured, the
/// direction from the position estimates, line-of-sight clearance from sensing, `c_j`
/// from j's broadcast. Pairs not touching i are left out (the paper's 1-hop controller).
pub(crate) fn edge_weight(
    params: &WeightParams,
    nb: &Neighbour,
    c_i: f64,
    grad_c_i: &Vec3,
) -> (f64, Vec3) {
    let range = nb.link.range;
    let (gamma_range, d_gamma_range) = params.gamma_range(range);
    let (beta, d_beta) = params.beta(range);
    let (gamma_los, d_gamma_los) = match nb.link.los_clearance {
        Some(clearance) => {
            let (value, derivative) = params.clearance_factor(clearance);
            (value, derivative * nb.link.los_gradient)
        }
        None => (1.0, Vec3::zeros()),
    };
    let c_j = nb.state.collision_factor;
    // c_j contains the factor s(ℓ_ij) too; its derivative w.r.t. p_i is c_j / s · s'.
    let (s_ij, ds_ij) = nb.proximity;
    let grad_c_j = if s_ij > 1e-12 {
        c_j / s_ij * ds_ij * nb.unit
    } else {
        Vec3::zeros()
    };
    let alpha = c_i * c_j;
    let weight = alpha * beta * gamma_range * gamma_los;
    let gradient = beta * gamma_range * gamma_los * (c_j * grad_c_i + c_i * grad_c_j)
        + alpha * gamma_los * (d_beta * gamma_range + beta * d_gamma_range) * nb.unit
        + alpha * beta * gamma_range * d_gamma_los;
    (weight, gradient)
}

/// `ĝ_i`: agent i's estimate of `∂λ7/∂p_i` (eq. 13 corrected, 1-hop terms), normalised by
/// the estimated `‖v̂‖² = 3n·v̄2_i`; zero while that norm is not yet known.
pub(crate) fn lambda7_gradient(
    n: usize,
    eigenvector: &Vec3,
    v2_bar: f64,
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
) -> Vec3 {
    let normalisation = 3.0 * n as f64 * v2_bar;
    let mut gradient = Vec3::zeros();
    if normalisation > 1e-9 {
        for (nb, &(w, dw)) in neighbours.iter().zip(weights) {
            let dv = eigenvector - nb.state.eigenvector;
            let s = nb.offset.dot(&dv);
            gradient += 2.0 * w * s * dv + s * s * dw;
        }
        gradient /= normalisation;
    }
    gradient
}

/// `ξ_i = −V'(λ̂7_i) ĝ_i + ξ*_i`, saturated at `max_speed`; zero during the warm-up.
pub(crate) fn command(
    cfg: &AgentConfig,
    lambda7_hat: f64,
    eigenvector: &Vec3,
    z: &[f64; messages::CHANNELS],
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
    measurements: &Measurements,
) -> Vec3 {
    if measurements.time < cfg.warmup {
        return Vec3::zeros();
    }
    let gradient = lambda7_gradient(cfg.n, eigenvector, v2_bar(z), neighbours, weights);
    let rigidity_velocity = -cfg.potential.derivative(lambda7_hat) * gradient;
    saturate(
        rigidity_velocity + measurements.operator_input,
        cfg.max_speed,
    )
}

fn saturate(v: Vec3, max: f64) -> Vec3 {
    let speed = v.norm();
    if speed > max { v * (max / speed) } else { v }
}
