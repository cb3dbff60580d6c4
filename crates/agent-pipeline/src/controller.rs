//! The gradient controller (eq. 34): the weights `W_ij` and `∂W_ij/∂p_i` of the edges
//! touching i as agent i estimates them, the normalised λ7 gradient estimate, the
//! potential's gain and the speed saturation.

use messages::{CHANNELS, GRADIENT_SQ, Measurements, OPERATOR_RATE, Vec3};
use rigidity::weights::{WeightParams, product_rule_of};
use scenario::ControlLaw;

use crate::AgentConfig;
use crate::neighbours::Neighbour;

/// `c_i = Π_k s(ℓ_ik) · s(o_i)` and `∂c_i/∂p_i`, from the measured ranges and obstacle
/// clearance.
pub(crate) fn collision_factor(
    params: &WeightParams,
    neighbours: &[Neighbour],
    measurements: &Measurements,
) -> (f64, Vec3) {
    let obstacle = measurements
        .obstacle_clearance
        .map(|(clearance, gradient)| {
            let (value, derivative) = params.clearance_factor(clearance);
            (value, derivative, gradient)
        });
    let factors = neighbours
        .iter()
        .map(|nb| (nb.proximity.0, nb.proximity.1, nb.unit))
        .chain(obstacle);
    let (value, contributions) = product_rule_of(factors);
    (value, contributions.sum())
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
            let (value, derivative) = params.los_factor(clearance);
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
    eigenvalue_gradient(n, eigenvector, v2_bar, neighbours, weights, |s| {
        s.eigenvector
    })
}

/// The same 1-hop gradient `Σ_j 2 W_ij s_ij (x_i − x_j) + s_ij² ∂W_ij/∂p_i`,
/// `s_ij = d_ij·(x_i − x_j)`, normalised by `‖x‖² = 3n·x̄2`, for the eigenvector x whose
/// blocks `pick` reads from the broadcasts (v̂ for λ7, û for λ8).
pub(crate) fn eigenvalue_gradient(
    n: usize,
    eigenvector: &Vec3,
    x2_bar: f64,
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
    pick: impl Fn(&messages::AgentState) -> Vec3,
) -> Vec3 {
    let normalisation = 3.0 * n as f64 * x2_bar;
    let mut gradient = Vec3::zeros();
    if normalisation > NORM_FLOOR {
        for (nb, &(w, dw)) in neighbours.iter().zip(weights) {
            let dv = eigenvector - pick(nb.state);
            let s = nb.offset.dot(&dv);
            gradient += 2.0 * w * s * dv + s * s * dw;
        }
        gradient /= normalisation;
    }
    gradient
}

/// Below this estimated `‖x‖²` an eigenvector estimate has collapsed (for û: λ8 above
/// `k3/k2`, where the iteration has no equilibrium but zero) and gives no gradient.
pub(crate) const NORM_FLOOR: f64 = 1e-3;

/// The quantity the controller acts on and agent i's block of its gradient: λ̂7 and ĝ_i
/// for the paper's law; for the barrier law the soft minimum
/// `μ = −δ ln(e^{−λ7/δ} + e^{−λ8/δ})` of the two lowest non-trivial eigenvalues
/// (δ = `controller.cluster_width`), whose gradient `w7 ∇λ7 + w8 ∇λ8` (softmax weights)
/// stays continuous where λ7 and λ8 cross and their own gradients swap. `μ ≤ λ7`, so a
/// barrier that holds μ holds λ7. Without a λ8 estimate, μ = λ7.
pub(crate) fn controlled_level(
    cfg: &AgentConfig,
    lambda7: (f64, Vec3),
    lambda8: Option<(f64, Vec3)>,
) -> (f64, Vec3) {
    match (cfg.controller.law, lambda8) {
        (ControlLaw::Barrier, Some((lambda8, gradient8))) => {
            let width = cfg.controller.cluster_width;
            let (lambda7, gradient7) = lambda7;
            let low = lambda7.min(lambda8);
            // Shifted by the smaller one so that the exponentials cannot underflow.
            let e7 = (-(lambda7 - low) / width).exp();
            let e8 = (-(lambda8 - low) / width).exp();
            let total = e7 + e8;
            let mu = low - width * total.ln();
            (mu, (e7 * gradient7 + e8 * gradient8) / total)
        }
        _ => lambda7,
    }
}

/// What agent i knows, through the consensus, of two team sums the barrier law needs:
/// `Ŝ = Σ_j m_j ‖ĝ_j‖²` (`m_j` the share of the correction robot j takes) and
/// `ρ̂ = Σ_j ĝ_j·ξ*_j` (how fast the operators move the controlled level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TeamSums {
    pub gradient_sq: f64,
    pub operator_rate: f64,
}

impl TeamSums {
    /// `n` times the consensus averages of the channels [`GRADIENT_SQ`] and
    /// [`OPERATOR_RATE`].
    pub fn from_consensus(n: usize, z: &[f64; CHANNELS]) -> Self {
        Self {
            gradient_sq: n as f64 * z[GRADIENT_SQ],
            operator_rate: n as f64 * z[OPERATOR_RATE],
        }
    }
}

/// Below this `Ŝ` ((λ/m)²) the gradient carries no usable direction: the barrier law
/// holds the robot's own term at zero instead of dividing by it.
const GRADIENT_SQ_FLOOR: f64 = 1e-6;

/// The rate `u` (λ units per second) at which the barrier law asks the team's own motion
/// to move the controlled level μ: the recovery towards λsafe, or more where the
/// operators' pull `ρ` would take μ towards the barrier level faster than `α (μ − λb)`.
pub(crate) fn barrier_rate_demand(
    controller: &scenario::Controller,
    potential: &rigidity::PotentialParams,
    level: f64,
    operator_rate: f64,
) -> f64 {
    let recovery = controller.recovery_rate * (potential.lambda_safe - level).max(0.0);
    let barrier_level = potential.lambda_min + controller.barrier_margin;
    let barrier = -controller.barrier_rate * (level - barrier_level) - operator_rate;
    recovery.max(barrier)
}

/// `ξ_i`, saturated at `max_speed`, zero during the warm-up, for the controlled `level`
/// and agent i's block `gradient` of its gradient ([`controlled_level`]): the paper's
/// `−V'(λ̂7_i) ĝ_i + ξ*_i` (`law = "gradient"`) or the barrier law's
/// `ξ*_i + u m_i ĝ_i / Ŝ`, under which the team moves μ at `Σ_i ĝ_i·ξ_i = u + ρ̂`.
pub(crate) fn command(
    cfg: &AgentConfig,
    level: f64,
    gradient: &Vec3,
    team: &TeamSums,
    measurements: &Measurements,
) -> Vec3 {
    let controller = &cfg.controller;
    if measurements.time < controller.warmup {
        return Vec3::zeros();
    }
    let own = match controller.law {
        ControlLaw::Gradient => -cfg.potential.derivative(level) * gradient,
        ControlLaw::Barrier if team.gradient_sq > GRADIENT_SQ_FLOOR => {
            let demand = barrier_rate_demand(controller, &cfg.potential, level, team.operator_rate);
            demand * cfg.barrier_share() / team.gradient_sq * gradient
        }
        ControlLaw::Barrier => Vec3::zeros(),
    };
    saturate(own + measurements.operator_input, controller.max_speed)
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
    use scenario::{Consensus, Controller, EigenGains, EstimatorMode};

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
            range_gate: 0.0,
            link_hold: 0.0,
            consensus: Consensus {
                gamma: 100.0,
                k_p: 100.0,
                k_i: 40.0,
            },
            controller: Controller {
                max_speed: 100.0,
                law: ControlLaw::Gradient,
                ..Controller::default()
            },
            steered: false,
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
            eigenvector8: Vec3::zeros(),
            consensus_z: [0.0; messages::CHANNELS],
            consensus_w: [0.0; messages::CHANNELS],
            lambda7_hat: 0.0,
            lambda8_hat: 0.0,
            collision_factor: c,
            anchors: [None; MAX_ANCHORS],
            heard: messages::boot_heard(messages::MAX_TEAM),
            joined: true,
            holding: false,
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
                let refs: Vec<&AgentState> = bare.iter().collect();
                let nbs = sensed_neighbours(j, &bare[j], &params, &m, &refs);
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
        let refs: Vec<&AgentState> = broadcasts.iter().collect();
        let (mut checked_alpha, mut checked_two_hop) = (false, false);
        for (i, own) in broadcasts.iter().enumerate() {
            let m = measurements(&positions, i, 3.0);
            let nbs = sensed_neighbours(i, own, &params, &m, &refs);
            let (c_i, grad_c_i) = collision_factor(&params, &nbs, &m);
            assert!((c_i - own.collision_factor).abs() < 1e-15);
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
        let (pairs, spectrum) = centralized(&positions);
        assert!(
            spectrum.lambda7_is_simple(),
            "{:?}",
            &spectrum.eigenvalues()[..9]
        );
        let v = spectrum.rigidity_eigenvector_blocks();
        let broadcasts = truth_broadcasts(&positions, &v);
        // ‖v‖ = 1, so the estimator's norm 3n·v̄2 is 1 at v̄2 = 1/(3n).
        let v2_bar = 1.0 / (3.0 * n as f64);
        let team = TeamSums {
            gradient_sq: 1.0,
            operator_rate: 0.0,
        };
        let lambda7_hat = 9.0;
        for i in 0..n {
            let cfg = config(i, n);
            let m = measurements(&positions, i, 3.0);
            let (nbs, weights) = agent_weights(i, &broadcasts, &m);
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
            let command = command(&cfg, lambda7_hat, &g, &team, &m);
            let want = -cfg.potential.derivative(lambda7_hat) * expected;
            assert!(
                (command - want).norm() < 1e-9 * (1.0 + want.norm()),
                "agent {i}"
            );
            assert!(want.norm() > 1e-6, "a command that tests something");
            // During the warm-up the command is held at zero.
            let early = measurements(&positions, i, 1.0);
            assert_eq!(
                super::command(&cfg, lambda7_hat, &g, &team, &early),
                Vec3::zeros()
            );
        }
    }

    /// The pair weights and the spectrum of the placement, centralized.
    fn centralized(positions: &[Vec3]) -> (Vec<rigidity::weights::PairWeight>, rigidity::Spectrum) {
        let pairs = pair_weights(&WeightParams::default(), positions, &sphere());
        let spectrum = weighted_framework(positions.to_vec(), &pairs)
            .unwrap()
            .spectrum();
        (pairs, spectrum)
    }

    /// Agent i's sensed neighbours and its `(W_ij, ∂W_ij/∂p_i)`, from its measurements and
    /// the broadcasts.
    fn agent_weights<'a>(
        i: usize,
        broadcasts: &'a [AgentState],
        m: &'a Measurements,
    ) -> (Vec<Neighbour<'a>>, Vec<(f64, Vec3)>) {
        let params = WeightParams::default();
        let refs: Vec<&'a AgentState> = broadcasts.iter().collect();
        let nbs = sensed_neighbours(i, &broadcasts[i], &params, m, &refs);
        let (c_i, grad_c_i) = collision_factor(&params, &nbs, m);
        let weights = nbs
            .iter()
            .map(|nb| edge_weight(&params, nb, c_i, &grad_c_i))
            .collect();
        (nbs.into_vec(), weights)
    }

    /// The soft minimum of the two lowest eigenvalues, centralized, at `positions`.
    fn soft_min(positions: &[Vec3], width: f64) -> f64 {
        let (_, spectrum) = centralized(positions);
        let (l7, l8) = (spectrum.lambda7(), spectrum.lambda8().unwrap());
        -width * ((-l7 / width).exp() + (-l8 / width).exp()).ln()
    }

    /// The barrier law moves the controlled level at exactly the rate it designs:
    /// fed the truth (λ7, λ8, their eigenvectors, the team sums), the commands give
    /// `Σ_i ∇μ_i·ξ_i = ρ + u`, and moving every robot by `h ξ_i` changes the centralized
    /// soft minimum by `h (ρ + u)` (finite differences).
    #[test]
    fn barrier_commands_move_the_soft_minimum_at_the_designed_rate() {
        let positions: Vec<Vec3> = placement()[..6].to_vec();
        let n = positions.len();
        let (_, spectrum) = centralized(&positions);
        let (l7, l8) = (spectrum.lambda7(), spectrum.lambda8().unwrap());
        let v = spectrum.rigidity_eigenvector_blocks();
        let u = rigidity::to_blocks(&spectrum.eigenvectors().column(7).into_owned());
        let mut broadcasts = truth_broadcasts(&positions, &v);
        for (b, u_j) in broadcasts.iter_mut().zip(&u) {
            b.eigenvector8 = *u_j;
        }
        let width = 2.0;
        let mu = soft_min(&positions, width);
        let operator = [Vec3::new(0.3, -0.2, 0.1), Vec3::new(-0.1, 0.25, 0.0)];
        for (lambda_min, branch) in [(mu - 0.3, "barrier"), (mu - 8.0, "recovery")] {
            let mut cfg = config(0, n);
            cfg.controller.law = ControlLaw::Barrier;
            cfg.controller.cluster_width = width;
            cfg.controller.barrier_margin = 0.0;
            cfg.potential.lambda_min = lambda_min;
            cfg.potential.lambda_safe = mu + 1.0;
            let mut levels = Vec::new();
            let mut ms = Vec::new();
            for i in 0..n {
                let mut m = measurements(&positions, i, 3.0);
                if i < 2 {
                    m.operator_input = operator[i];
                }
                let (nbs, weights) = agent_weights(i, &broadcasts, &m);
                let unit = 1.0 / (3.0 * n as f64);
                let g7 = lambda7_gradient(n, &v[i], unit, &nbs, &weights);
                let g8 = eigenvalue_gradient(n, &u[i], unit, &nbs, &weights, |s| s.eigenvector8);
                levels.push(controlled_level(&cfg, (l7, g7), Some((l8, g8))));
                ms.push(m);
            }
            assert!((levels[0].0 - mu).abs() < 1e-9, "{} vs {mu}", levels[0].0);
            let team = TeamSums {
                gradient_sq: levels.iter().map(|(_, g)| g.norm_squared()).sum(),
                operator_rate: levels
                    .iter()
                    .zip(&ms)
                    .map(|((_, g), m)| g.dot(&m.operator_input))
                    .sum(),
            };
            let demand =
                barrier_rate_demand(&cfg.controller, &cfg.potential, mu, team.operator_rate);
            let commands: Vec<Vec3> = levels
                .iter()
                .zip(&ms)
                .map(|((level, g), m)| command(&cfg, *level, g, &team, m))
                .collect();
            let rate: f64 = levels
                .iter()
                .zip(&commands)
                .map(|((_, g), c)| g.dot(c))
                .sum();
            let want = team.operator_rate + demand;
            assert!(
                (rate - want).abs() < 1e-9 * (1.0 + want.abs()),
                "{branch}: {rate} vs {want}"
            );
            let recovery = cfg.controller.recovery_rate * (cfg.potential.lambda_safe - mu);
            match branch {
                "barrier" => assert!(demand > recovery + 0.1, "the barrier acts: {demand}"),
                _ => assert!((demand - recovery).abs() < 1e-12, "only the recovery acts"),
            }
            let h = 1e-6;
            let moved: Vec<Vec3> = positions
                .iter()
                .zip(&commands)
                .map(|(p, c)| p + h * c)
                .collect();
            let finite_difference = (soft_min(&moved, width) - mu) / h;
            assert!(
                (finite_difference - want).abs() < 1e-4 * (1.0 + want.abs()),
                "{branch}: d mu/dt {finite_difference} vs designed {want}"
            );
        }
    }
}
