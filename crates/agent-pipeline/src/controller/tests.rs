//! The controller path against `rigidity`'s centralized functions (whose gradients
//! are tested against finite differences there): fed the truth, agent i's `W_ij`,
//! `∂W_ij/∂p_i`, normalised λ7 gradient and command must equal them.

use messages::{AgentState, LinkMeasurement, MAX_ANCHORS};
use rigidity::weights::{
    Obstacles, PointClearance, SegmentClearance, pair_weights, weighted_framework,
};
use rigidity::{PotentialParams, lambda7_gradient_weighted};
use scenario::{Consensus, Controller, EigenGains, EstimatorMode, PositionScaling};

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
            momentum: 0.0,
        },
        position_gain: 0.2,
        anchor_gain: 10.0,
        position_momentum: 0.0,
        position_scaling: PositionScaling::Uniform,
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
        operators: 0,
        operator_speed: 0.4,
        member_timeout: messages::MEMBER_TIMEOUT_S,
        wire_rounding: messages::compact::F16_UNIT_ROUNDOFF,
        reading: crate::agent::Lambda7Reading::Interval,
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
        estimates: messages::Estimates {
            collision_factor: c,
            ..messages::Estimates::BOOT
        },
        anchors: [None; MAX_ANCHORS],
        heard: messages::boot_heard(messages::MAX_TEAM),
        joined: true,
        holding: false,
    }
}

/// Every agent's broadcast as the truth gives it: position, the unit rigidity
/// eigenvector (and `eigenvector8` for û), its own collision factor from its own
/// measurements, then its edge energies from the weights those factors give.
fn truth_broadcasts_with(
    positions: &[Vec3],
    eigenvector: &[Vec3],
    eigenvector8: &[Vec3],
) -> Vec<AgentState> {
    let n = positions.len();
    let params = WeightParams::default();
    let mut states: Vec<AgentState> = (0..n)
        .map(|j| {
            let mut s = state(j, positions[j], eigenvector[j], 1.0);
            s.eigenvector8 = eigenvector8[j];
            s
        })
        .collect();
    let factors: Vec<f64> = (0..n)
        .map(|j| {
            let m = measurements(positions, j, 0.0);
            let refs: Vec<&AgentState> = states.iter().collect();
            let nbs = sensed_neighbours(j, &states[j], &params, &m, &refs);
            collision_factor(&params, &nbs, &m).0
        })
        .collect();
    for (s, c) in states.iter_mut().zip(&factors) {
        s.estimates.collision_factor = *c;
    }
    let energies: Vec<[f64; 2]> = (0..n)
        .map(|j| {
            let m = measurements(positions, j, 0.0);
            let (nbs, weights) = agent_weights(j, &states, &m);
            edge_energy(&eigenvector[j], &eigenvector8[j], &nbs, &weights)
        })
        .collect();
    for (s, e) in states.iter_mut().zip(energies) {
        s.estimates.edge_energy = e;
    }
    states
}

fn truth_broadcasts(positions: &[Vec3], eigenvector: &[Vec3]) -> Vec<AgentState> {
    truth_broadcasts_with(
        positions,
        eigenvector,
        &vec![Vec3::zeros(); positions.len()],
    )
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
        assert!((c_i - own.estimates.collision_factor).abs() < 1e-15);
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

/// With the neighbours' edge energies the agent's gradient is the whole
/// `∂λ7/∂p_i`, every pair's weight derivative included (the centralized gradient is
/// tested against finite differences in `rigidity`); the paper's 1-hop part alone
/// misses the pairs of a neighbour whose collision factor the agent's distance sets.
#[test]
fn agent_gradient_and_command_equal_the_centralized_gradient() {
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
    let mut two_hop_mattered = false;
    for i in 0..n {
        let cfg = config(i, n);
        let m = measurements(&positions, i, 3.0);
        let (nbs, weights) = agent_weights(i, &broadcasts, &m);
        let g = lambda7_gradient(n, &v[i], v2_bar, &nbs, &weights);
        let expected = lambda7_gradient_weighted(&positions, &pairs, &v)[i];
        assert!(
            (g - expected).norm() < 1e-9 * (1.0 + expected.norm()),
            "agent {i}: {g} vs {expected}"
        );
        let touching: Vec<_> = pairs
            .iter()
            .filter(|p| p.u == i || p.v == i)
            .cloned()
            .collect();
        let one_hop = lambda7_gradient_weighted(&positions, &touching, &v)[i];
        two_hop_mattered |= (one_hop - expected).norm() > 1e-3 * (1.0 + expected.norm());
        let command = command(&cfg, lambda7_hat, &g, &team, &m, &nbs, &m.operator_input);
        let want = -cfg.potential.derivative(lambda7_hat) * expected;
        assert!(
            (command - want).norm() < 1e-9 * (1.0 + want.norm()),
            "agent {i}"
        );
        assert!(want.norm() > 1e-6, "a command that tests something");
        // During the warm-up the command is held at zero.
        let early = measurements(&positions, i, 1.0);
        assert_eq!(
            super::command(
                &cfg,
                lambda7_hat,
                &g,
                &team,
                &early,
                &nbs,
                &early.operator_input
            ),
            Vec3::zeros()
        );
    }
    assert!(
        two_hop_mattered,
        "the placement has a pair inside the collision band (agents 1 and 6)"
    );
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
/// λ7, λ8, their eigenvectors (per robot) and every agent's broadcast of them: what the
/// agents hold when the estimation is exact.
struct Truth {
    l7: f64,
    l8: f64,
    v: Vec<Vec3>,
    u: Vec<Vec3>,
    broadcasts: Vec<AgentState>,
}

fn truth(positions: &[Vec3]) -> Truth {
    let (_, spectrum) = centralized(positions);
    let v = spectrum.rigidity_eigenvector_blocks();
    let u = rigidity::to_blocks(&spectrum.eigenvectors().column(7).into_owned());
    Truth {
        l7: spectrum.lambda7(),
        l8: spectrum.lambda8().unwrap(),
        broadcasts: truth_broadcasts_with(positions, &v, &u),
        v,
        u,
    }
}

/// Agent i's controlled level and its gradient from the truth and its measurements.
fn level_of(cfg: &AgentConfig, t: &Truth, i: usize, m: &Measurements) -> (f64, Vec3) {
    let n = t.v.len();
    let (nbs, weights) = agent_weights(i, &t.broadcasts, m);
    let unit = 1.0 / (3.0 * n as f64);
    let g7 = lambda7_gradient(n, &t.v[i], unit, &nbs, &weights);
    let g8 = eigenvalue_gradient(n, &t.u[i], unit, &nbs, &weights, |s| {
        (s.eigenvector8, s.estimates.edge_energy[1])
    });
    controlled_level(cfg, (t.l7, g7), Some((t.l8, g8)))
}

fn soft_min(positions: &[Vec3], width: f64) -> f64 {
    let (_, spectrum) = centralized(positions);
    let (l7, l8) = (spectrum.lambda7(), spectrum.lambda8().unwrap());
    -width * ((-l7 / width).exp() + (-l8 / width).exp()).ln()
}

/// `dμ/dt` of the centralized soft minimum when every robot moves at its command
/// (forward difference over 1e-6 s).
fn soft_min_rate(positions: &[Vec3], commands: &[Vec3], width: f64) -> f64 {
    let step = 1e-6;
    let moved: Vec<Vec3> = positions
        .iter()
        .zip(commands)
        .map(|(p, c)| p + step * c)
        .collect();
    (soft_min(&moved, width) - soft_min(positions, width)) / step
}

/// The barrier law moves the controlled level at exactly the rate it designs:
/// fed the truth (λ7, λ8, their eigenvectors, the team sums), the commands give
/// `Σ_i ∇μ_i·ξ_i = ρ + u`, and moving every robot by `h ξ_i` changes the centralized
/// soft minimum by `h (ρ + u)` (finite differences).
#[test]
fn barrier_commands_move_the_soft_minimum_at_the_designed_rate() {
    let positions: Vec<Vec3> = placement()[..6].to_vec();
    let n = positions.len();
    let truth = truth(&positions);
    let broadcasts = &truth.broadcasts;
    let width = 2.0;
    let mu = soft_min(&positions, width);
    let operator = [Vec3::new(0.3, -0.2, 0.1), Vec3::new(-0.1, 0.25, 0.0)];
    for (lambda_min, branch) in [(mu - 0.3, "barrier"), (mu - 8.0, "recovery")] {
        let mut cfg = config(0, n);
        cfg.controller.law = ControlLaw::Barrier;
        cfg.controller.cluster_width = width;
        cfg.controller.barrier_margin = 0.0;
        // The rate-shaped law alone: the safety filter has its own test.
        cfg.controller.safety_filter = false;
        cfg.potential.lambda_min = lambda_min;
        cfg.potential.lambda_safe = mu + 1.0;
        let ms: Vec<Measurements> = (0..n)
            .map(|i| {
                let mut m = measurements(&positions, i, 3.0);
                if let Some(input) = operator.get(i) {
                    m.operator_input = *input;
                }
                m
            })
            .collect();
        let levels: Vec<(f64, Vec3)> = (0..n).map(|i| level_of(&cfg, &truth, i, &ms[i])).collect();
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
            barrier_rate_demand(&cfg.controller, &cfg.potential, mu, 0.0, team.operator_rate);
        let commands: Vec<Vec3> = levels
            .iter()
            .zip(&ms)
            .enumerate()
            .map(|(i, ((level, g), m))| {
                let nbs = agent_weights(i, broadcasts, m).0;
                command(&cfg, *level, g, &team, m, &nbs, &m.operator_input)
            })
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
        let finite_difference = soft_min_rate(&positions, &commands, width);
        assert!(
            (finite_difference - want).abs() < 1e-4 * (1.0 + want.abs()),
            "{branch}: d mu/dt {finite_difference} vs designed {want}"
        );
    }
}

/// The safety filter against operators that push the controlled level down as hard
/// as they can (robot 6 into robot 1, inside the collision band, robot 0 down its
/// gradient) while the followers do not make up for them: with the truth, every
/// robot's command keeps its own conditions, the
/// team's `Σ_i ∇μ_i·u_i` stays at or above `−α_f (μ − λb)`, and moving every robot by
/// `h u_i` changes the centralized soft minimum accordingly (finite differences).
#[test]
fn filtered_commands_never_lower_the_level_faster_than_the_filter_allows() {
    let positions = placement();
    let n = positions.len();
    let truth = truth(&positions);
    let broadcasts = &truth.broadcasts;
    let width = 0.5;
    let mu = soft_min(&positions, width);
    for gap in [0.05, 0.5] {
        let mut cfg = config(0, n);
        cfg.controller.law = ControlLaw::Barrier;
        cfg.controller.cluster_width = width;
        cfg.controller.max_speed = 1.0;
        cfg.controller.barrier_margin = 0.5;
        cfg.potential.lambda_min = mu - gap - 0.5;
        cfg.potential.lambda_safe = mu + 1.0;
        cfg.operators = 2;
        let levels: Vec<(f64, Vec3)> = (0..n)
            .map(|i| level_of(&cfg, &truth, i, &measurements(&positions, i, 3.0)))
            .collect();
        let ms: Vec<Measurements> = (0..n)
            .map(|i| {
                let mut m = measurements(&positions, i, 3.0);
                m.operator_input = match i {
                    0 => -0.3 * levels[0].1.normalize(),
                    6 => 0.3 * (positions[1] - positions[6]).normalize(),
                    _ => Vec3::zeros(),
                };
                m
            })
            .collect();
        // The consensus has not yet heard of the operators' pull (ρ̂ = 0): the followers
        // do not make up for it, so only the filter stands between the operators and λb.
        let team = TeamSums {
            gradient_sq: levels.iter().map(|(_, g)| g.norm_squared()).sum(),
            operator_rate: 0.0,
        };
        let mut rate = 0.0;
        let mut commands = Vec::new();
        for i in 0..n {
            let mut cfg_i = cfg.clone();
            cfg_i.id = i;
            cfg_i.steered = i == 0 || i == 6;
            let (nbs, _) = agent_weights(i, broadcasts, &ms[i]);
            let (level, g) = levels[i];
            let c = command(
                &cfg_i,
                level,
                &g,
                &team,
                &ms[i],
                &nbs,
                &ms[i].operator_input,
            );
            let h = level - cfg_i.barrier_level();
            assert!(
                g.dot(&c) >= -cfg_i.level_share() * cfg.controller.filter_rate * h - 1e-9,
                "robot {i}: level condition"
            );
            for nb in &nbs {
                let bound =
                    -0.5 * cfg.controller.clearance_rate * (nb.link.range - cfg.clearance_stop());
                assert!(nb.unit.dot(&c) >= bound - 1e-9, "robot {i}: pair condition");
            }
            rate += g.dot(&c);
            commands.push(c);
        }
        let h = mu - cfg.barrier_level();
        let floor = -cfg.controller.filter_rate * h;
        assert!(
            rate >= floor - 1e-9,
            "gap {gap}: team rate {rate} below {floor}"
        );
        // The operators did push: without the filter the team rate is lower.
        let mut open = cfg.clone();
        open.controller.safety_filter = false;
        let unfiltered: f64 = (0..n)
            .map(|i| {
                let (nbs, _) = agent_weights(i, broadcasts, &ms[i]);
                let mut c = open.clone();
                c.id = i;
                c.steered = i == 0 || i == 6;
                levels[i].1.dot(&command(
                    &c,
                    levels[i].0,
                    &levels[i].1,
                    &team,
                    &ms[i],
                    &nbs,
                    &ms[i].operator_input,
                ))
            })
            .sum();
        if gap < 0.1 {
            assert!(
                unfiltered < floor,
                "gap {gap}: the test pushes ({unfiltered} vs {floor})"
            );
        }
        let finite_difference = soft_min_rate(&positions, &commands, width);
        assert!(
            (finite_difference - rate).abs() < 1e-3 * (1.0 + rate.abs()),
            "gap {gap}: d mu/dt {finite_difference} vs the gradients' {rate}"
        );
    }
}

#[test]
fn distrust_lowers_the_level_the_barrier_sees_and_not_the_recovery() {
    let mut cfg = config(0, 6);
    cfg.controller.law = ControlLaw::Barrier;
    let (c, p) = (&cfg.controller, &cfg.potential);
    let barrier_level = p.lambda_min + c.barrier_margin;
    let recovery = |level: f64| c.recovery_rate * (p.lambda_safe - level).max(0.0);
    for level in [
        barrier_level + 0.05,
        barrier_level + 0.4,
        p.lambda_safe + 1.0,
    ] {
        for distrust in [0.0, 0.2, 0.5] {
            let demand = barrier_rate_demand(c, p, level, distrust, 0.0);
            let barrier = c.barrier_rate * (barrier_level - (level - distrust));
            // The barrier term as if the level were `distrust` lower; the recovery on the
            // level itself, so distrust never asks for more than the barrier does.
            assert_eq!(demand, recovery(level).max(barrier), "{level} {distrust}");
            assert!(demand >= barrier_rate_demand(c, p, level, 0.0, 0.0));
        }
    }
    // Above λsafe and far above λb the distrusted barrier is inactive: no demand at all.
    assert_eq!(
        barrier_rate_demand(c, p, p.lambda_safe + 1.0, 0.5, 0.0),
        0.0
    );
}
