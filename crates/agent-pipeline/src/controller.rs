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

#[cfg(test)]
mod tests {
    //! The controller path against `rigidity`'s centralized functions (whose gradients
    //! are tested against finite differences there): fed the truth, agent i's `W_ij`,
    //! `∂W_ij/∂p_i`, normalised λ7 gradient and command must equal them.

    use messages::{AgentState, LinkMeasurement, MAX_ANCHORS};
    use rigidity::weights::{
        Obstacles, PointClearance, SegmentClearance, pair_weights, weighted_framework,
    };
    use rigidity::{PotentialParams, lambda7_gradient_weighted};
    use scenario::{Consensus, EigenGains, EstimatorMode};

    use super::*;
    use crate::neighbours::sensed_neighbours;

    /// Spheres, so that line-of-sight and obstacle-clearance terms are exercised.
    struct Spheres(Vec<(Vec3, f64)>);

    impl Obstacles for Spheres {
        fn point_clearance(&self, p: &Vec3) -> Option<PointClearance> {
            self.0
                .iter()
                .map(|(center, radius)| {
                    let d = p - center;
                    PointClearance {
                        distance: d.norm() - radius,
                        gradient: d.normalize(),
                    }
                })
                .min_by(|a, b| a.distance.total_cmp(&b.distance))
        }
        fn segment_clearance(&self, a: &Vec3, b: &Vec3) -> Option<SegmentClearance> {
            self.0
                .iter()
                .map(|(center, radius)| {
                    let ab = b - a;
                    let t = ((center - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
                    let closest = a + t * ab;
                    let unit = (closest - center).normalize();
                    SegmentClearance {
                        distance: (closest - center).norm() - radius,
                        gradient_a: (1.0 - t) * unit,
                        gradient_b: t * unit,
                    }
                })
                .min_by(|a, b| a.distance.total_cmp(&b.distance))
        }
    }

    /// A jittered octahedron (edge 4 m): one sphere grazes the 0–2 line of sight
    /// (clearance ≈ 1.3 m, between ℓ_min and ℓ_safe), another sits 1.3 m from agent 4
    /// (its collision factor c_4 < 1); agent 6 is 1.3 m from agent 1.
    fn placement() -> Vec<Vec3> {
        vec![
            Vec3::new(2.83, 0.1, 3.5),
            Vec3::new(-2.8, -0.1, 3.6),
            Vec3::new(0.1, 2.83, 3.4),
            Vec3::new(-0.1, -2.9, 3.5),
            Vec3::new(0.05, 0.1, 6.33),
            Vec3::new(0.1, -0.05, 0.7),
            // 1.3 m below agent 1: both collision factors depend on the 1–6 distance.
            Vec3::new(-2.8, -0.2, 2.3),
        ]
    }

    fn sphere() -> Spheres {
        Spheres(vec![
            (Vec3::new(2.5, 2.5, 3.45), 0.3),
            (Vec3::new(0.05, 0.1, 7.93), 0.3),
        ])
    }

    fn config(id: usize, n: usize) -> AgentConfig {
        AgentConfig {
            id,
            n,
            special: 0,
            weights: WeightParams::default(),
            potential: PotentialParams::default(),
            mode: EstimatorMode::Projected,
            gains: EigenGains {
                k1: 150.0,
                k2: 5.0,
                k3: 150.0,
            },
            position_gain: 0.2,
            anchor_gain: 10.0,
            consensus: Consensus {
                gamma: 100.0,
                k_p: 100.0,
                k_i: 40.0,
            },
            max_speed: 100.0,
            warmup: 2.0,
        }
    }

    /// What agent i measures: exact ranges, the sphere's clearances.
    fn measurements(positions: &[Vec3], i: usize, time: f64) -> Measurements {
        let params = WeightParams::default();
        let obstacle = sphere();
        let links = (0..positions.len())
            .filter(|&j| j != i)
            .filter_map(|j| {
                let range = (positions[i] - positions[j]).norm();
                let los = obstacle.segment_clearance(&positions[i], &positions[j])?;
                params
                    .link_sensed(range, Some(los.distance))
                    .then_some(LinkMeasurement {
                        partner: j,
                        range,
                        los_clearance: Some(los.distance),
                        los_gradient: los.gradient_a,
                    })
            })
            .collect();
        let point = obstacle.point_clearance(&positions[i]).unwrap();
        Measurements {
            tick: 1,
            time,
            links,
            obstacle_clearance: Some((point.distance, point.gradient)),
            ..Measurements::default()
        }
    }

    fn state(id: usize, position: Vec3, eigenvector: Vec3, c: f64) -> AgentState {
        AgentState {
            id,
            tick: 0,
            position,
            eigenvector,
            consensus_z: [0.0; messages::CHANNELS],
            consensus_w: [0.0; messages::CHANNELS],
            lambda7_hat: 0.0,
            collision_factor: c,
            anchors: [None; MAX_ANCHORS],
        }
    }

    /// Every agent's broadcast as the truth gives it: position, the unit rigidity
    /// eigenvector, and its own collision factor from its own measurements.
    fn truth_broadcasts(positions: &[Vec3], eigenvector: &[Vec3]) -> Vec<AgentState> {
        let n = positions.len();
        let params = WeightParams::default();
        let bare: Vec<AgentState> = (0..n)
            .map(|j| state(j, positions[j], eigenvector[j], 1.0))
            .collect();
        (0..n)
            .map(|j| {
                let m = measurements(positions, j, 0.0);
                let nbs = sensed_neighbours(j, &bare[j], &params, &m, &bare);
                let (c, _) = collision_factor(&params, &nbs, &m);
                state(j, positions[j], eigenvector[j], c)
            })
            .collect()
    }

    #[test]
    fn agent_weights_and_their_gradient_equal_the_centralized_ones() {
        let positions = placement();
        let n = positions.len();
        let params = WeightParams::default();
        let pairs = pair_weights(&params, &positions, &sphere());
        let broadcasts = truth_broadcasts(&positions, &vec![Vec3::zeros(); n]);
        let (mut checked_alpha, mut checked_two_hop) = (false, false);
        for i in 0..n {
            let m = measurements(&positions, i, 3.0);
            let nbs = sensed_neighbours(i, &broadcasts[i], &params, &m, &broadcasts);
            let (c_i, grad_c_i) = collision_factor(&params, &nbs, &m);
            assert!((c_i - broadcasts[i].collision_factor).abs() < 1e-15);
            for nb in &nbs {
                let j = nb.state.id;
                let (w, dw) = edge_weight(&params, nb, c_i, &grad_c_i);
                let pair = pairs
                    .iter()
                    .find(|p| (p.u, p.v) == (i.min(j), i.max(j)))
                    .unwrap();
                assert!(
                    (w - pair.weight).abs() < 1e-12,
                    "W_{i}{j}: {w} vs {}",
                    pair.weight
                );
                let expected = pair.gradient[i];
                assert!(
                    (dw - expected).norm() < 1e-10 * (1.0 + expected.norm()),
                    "dW_{i}{j}/dp_{i}: {dw} vs {expected}"
                );
                checked_alpha |= pair.factors.alpha < 0.999 && expected.norm() > 1e-3;
                checked_two_hop |= nb.link.range < params.safe_clearance;
            }
        }
        assert!(
            checked_alpha,
            "the placement exercises the collision factor"
        );
        assert!(
            checked_two_hop,
            "the placement exercises c_j's dependence on p_i"
        );
    }

    #[test]
    fn agent_gradient_and_command_equal_the_centralized_one_hop_gradient() {
        let positions = placement();
        let n = positions.len();
        let params = WeightParams::default();
        let pairs = pair_weights(&params, &positions, &sphere());
        let spectrum = weighted_framework(positions.clone(), &pairs)
            .unwrap()
            .spectrum();
        assert!(
            spectrum.lambda7_is_simple(),
            "{:?}",
            &spectrum.eigenvalues()[..9]
        );
        let v = spectrum.rigidity_eigenvector_blocks();
        let broadcasts = truth_broadcasts(&positions, &v);
        // ‖v‖ = 1, so the estimator's norm 3n·v̄2 is 1 at v̄2 = 1/(3n).
        let v2_bar = 1.0 / (3.0 * n as f64);
        let mut z = [0.0; messages::CHANNELS];
        z[6..9].fill(v2_bar);
        let lambda7_hat = 9.0;
        for i in 0..n {
            let cfg = config(i, n);
            let m = measurements(&positions, i, 3.0);
            let nbs = sensed_neighbours(i, &broadcasts[i], &params, &m, &broadcasts);
            let (c_i, grad_c_i) = collision_factor(&params, &nbs, &m);
            let weights: Vec<(f64, Vec3)> = nbs
                .iter()
                .map(|nb| edge_weight(&params, nb, c_i, &grad_c_i))
                .collect();
            let g = lambda7_gradient(n, &v[i], v2_bar, &nbs, &weights);
            // The paper's 1-hop controller: the terms of the pairs touching i.
            let touching: Vec<_> = pairs
                .iter()
                .filter(|p| p.u == i || p.v == i)
                .cloned()
                .collect();
            let expected = lambda7_gradient_weighted(&positions, &touching, &v)[i];
            assert!(
                (g - expected).norm() < 1e-9 * (1.0 + expected.norm()),
                "agent {i}: {g} vs {expected}"
            );
            let command = command(&cfg, lambda7_hat, &v[i], &z, &nbs, &weights, &m);
            let want = -cfg.potential.derivative(lambda7_hat) * expected;
            assert!(
                (command - want).norm() < 1e-9 * (1.0 + want.norm()),
                "agent {i}"
            );
            assert!(want.norm() > 1e-6, "a command that tests something");
            // During the warm-up the command is held at zero.
            let early = measurements(&positions, i, 1.0);
            assert_eq!(
                super::command(&cfg, lambda7_hat, &v[i], &z, &nbs, &weights, &early),
                Vec3::zeros()
            );
        }
    }
}
