//! The oracle baseline: the same controller (eq. 34, the agents' weights and ∂W/∂p_i)
//! fed the truth instead of the estimates — true relative positions, true λ7 and unit
//! eigenvector, noise-free ranges. Centralized by construction; it tells what the control
//! law does apart from what estimation adds. Never run by an agent process.

use messages::{AgentOutput, AgentState, CHANNELS, MAX_ANCHORS, Measurements, Vec3};
use rigidity::weights::PairWeight;
use rigidity::weights::{Clearances, pair_weights_from, weighted_framework};
use rigidity::{Spectrum, to_blocks};

use crate::AgentConfig;
use crate::controller::{
    TeamSums, broadcast_intent, collision_factor, command, controlled_level, edge_energy,
    edge_weight, eigenvalue_gradient, intent, lambda7_gradient, soft_minimum,
};
use crate::neighbours::sensed_neighbours;
use scenario::ControlLaw;

/// The true λ7, its unit eigenvector, λ8 and its eigenvector (per robot blocks); with the
/// pairs and the spectrum they came from where a wider cluster needs more of them.
struct TrueSpectrum {
    lambda7: f64,
    v: Vec<Vec3>,
    lambda8: f64,
    u: Vec<Vec3>,
    pairs: Vec<PairWeight>,
    /// None where the framework is not rigid.
    spectrum: Option<Spectrum>,
}

impl TrueSpectrum {
    /// `gradients`: the pairs with their weights' gradients too (for [`cluster_levels`]).
    fn of(
        params: &rigidity::weights::WeightParams,
        positions: &[Vec3],
        clearances: &Clearances,
        gradients: bool,
    ) -> Self {
        let n = positions.len();
        let pairs = pair_weights_from(params, positions, clearances, gradients);
        let spectrum = weighted_framework(positions.to_vec(), &pairs)
            .map(|f| f.spectrum())
            .ok()
            .filter(Spectrum::is_infinitesimally_rigid);
        match &spectrum {
            Some(s) => Self {
                lambda7: s.lambda7(),
                v: s.rigidity_eigenvector_blocks(),
                lambda8: s.lambda8().unwrap_or(f64::INFINITY),
                u: to_blocks(&s.eigenvectors().column(7).into_owned()),
                pairs,
                spectrum,
            },
            // Not rigid (or degenerate): no rigidity term, the operators alone move the team.
            None => Self {
                lambda7: 0.0,
                v: vec![Vec3::zeros(); n],
                lambda8: 0.0,
                u: vec![Vec3::zeros(); n],
                pairs,
                spectrum,
            },
        }
    }
}

/// The consensus averages the estimator would converge to, exact: the normalisations of
/// the unit eigenvectors, the operators' mean input and who is operated.
fn exact_averages(
    configs: &[AgentConfig],
    measurements: &[Measurements],
    n: usize,
) -> [f64; CHANNELS] {
    // ‖v‖ = 1, so the estimator's normalisation 3n·v̄2 is 1 at v̄2 = 1/(3n).
    let v2_bar = 1.0 / (3.0 * n as f64);
    let mut z = [0.0; CHANNELS];
    z[6..9].fill(v2_bar);
    z[messages::U_SQ] = 3.0 * v2_bar;
    for (cfg, m) in configs.iter().zip(measurements) {
        if cfg.steered {
            let steer = broadcast_intent(cfg, m);
            for k in 0..3 {
                z[messages::STEER + k] += steer[k] / n as f64;
            }
            z[messages::OPERATED] += 1.0 / n as f64;
        }
    }
    z
}

/// Every agent's state from the truth, with the collision factors and edge energies its
/// neighbours would broadcast (each needs the one before: two passes).
fn truth_states(
    configs: &[AgentConfig],
    measurements: &[Measurements],
    truthful: &[Measurements],
    positions: &[Vec3],
    truth: &TrueSpectrum,
    z: &[f64; CHANNELS],
) -> Vec<AgentState> {
    let n = positions.len();
    let params = configs[0].weights;
    let origin = positions[configs[0].special];
    let state = |i: usize, c: f64, energy: [f64; 2]| AgentState {
        id: i,
        tick: measurements[i].tick,
        position: positions[i] - origin,
        eigenvector: truth.v[i],
        eigenvector8: truth.u[i],
        estimates: messages::Estimates {
            consensus_z: *z,
            consensus_w: [0.0; CHANNELS],
            lambda7_hat: truth.lambda7,
            lambda8_hat: truth.lambda8,
            // Truth: no error to bound.
            lambda7_bound: 0.0,
            collision_factor: c,
            edge_energy: energy,
        },
        anchors: [None; MAX_ANCHORS],
        heard: messages::boot_heard(messages::MAX_TEAM),
        joined: true,
        holding: false,
    };
    // The collision factors first: c_j is what neighbour j would broadcast.
    let bare: Vec<AgentState> = (0..n).map(|i| state(i, 1.0, [0.0; 2])).collect();
    let bare_refs: Vec<&AgentState> = bare.iter().collect();
    let factors: Vec<f64> = (0..n)
        .map(|i| {
            let nbs = sensed_neighbours(i, &bare[i], &params, &truthful[i], &bare_refs);
            collision_factor(&params, &nbs, &truthful[i]).0
        })
        .collect();
    // Then the edge energies, which need the neighbours' collision factors in the weights.
    let weighted: Vec<AgentState> = (0..n).map(|i| state(i, factors[i], [0.0; 2])).collect();
    let weighted_refs: Vec<&AgentState> = weighted.iter().collect();
    let energies: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let (nbs, weights) =
                weights_of(&configs[i], i, &weighted[i], &truthful[i], &weighted_refs);
            edge_energy(&truth.v[i], &truth.u[i], &nbs, &weights)
        })
        .collect();
    (0..n).map(|i| state(i, factors[i], energies[i])).collect()
}

/// Every agent's command and state from the truth: `positions` (real, every robot) and
/// `clearances` (the world's, at the same instant); `measurements[i]` gives agent i's
/// sensed links and operator input (its ranges are replaced by the true distances).
pub fn oracle_outputs(
    configs: &[AgentConfig],
    measurements: &[Measurements],
    positions: &[Vec3],
    clearances: &Clearances,
) -> Vec<AgentOutput> {
    let n = positions.len();
    let Some(first) = configs.first() else {
        return Vec::new();
    };
    let controller = &first.controller;
    let cluster = controller.law == ControlLaw::Barrier && controller.cluster_size > 2;
    let truth = TrueSpectrum::of(&first.weights, positions, clearances, cluster);
    let truthful: Vec<Measurements> = measurements
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let mut m = m.clone();
            for link in &mut m.links {
                link.range = (positions[i] - positions[link.partner]).norm();
            }
            m
        })
        .collect();
    let z = exact_averages(configs, measurements, n);
    // The unit eigenvector's normalisation, as in the averages.
    let v2_bar = 1.0 / (3.0 * n as f64);
    let states = truth_states(configs, measurements, &truthful, positions, &truth, &z);
    let state_refs: Vec<&AgentState> = states.iter().collect();
    let neighbours: Vec<_> = configs
        .iter()
        .enumerate()
        .map(|(i, cfg)| weights_of(cfg, i, &states[i], &truthful[i], &state_refs))
        .collect();
    let (v, u) = (&truth.v, &truth.u);
    let one_hop = || -> Vec<(f64, Vec3)> {
        configs
            .iter()
            .zip(&neighbours)
            .enumerate()
            .map(|(i, (cfg, (nbs, weights)))| {
                controlled_level(
                    cfg,
                    (
                        truth.lambda7,
                        lambda7_gradient(n, &v[i], v2_bar, nbs, weights),
                    ),
                    Some((
                        truth.lambda8,
                        eigenvalue_gradient(n, &u[i], v2_bar, nbs, weights, |s| {
                            (s.eigenvector8, s.estimates.edge_energy[1])
                        }),
                    )),
                )
            })
            .collect()
    };
    let levels = cluster
        .then(|| {
            cluster_levels(
                controller.cluster_width,
                controller.cluster_size,
                positions,
                &truth,
            )
        })
        .flatten()
        .unwrap_or_else(one_hop);
    let intents: Vec<Vec3> = configs
        .iter()
        .zip(&truthful)
        .map(|(cfg, m)| intent(cfg, &z, m))
        .collect();
    // The sums the agents' consensus estimates, exact.
    let team = TeamSums {
        gradient_sq: configs
            .iter()
            .zip(&levels)
            .map(|(cfg, (_, g))| cfg.barrier_share() * g.norm_squared())
            .sum(),
        operator_rate: levels
            .iter()
            .zip(&intents)
            .map(|((_, g), intent)| g.dot(intent))
            .sum(),
    };
    configs
        .iter()
        .zip(&levels)
        .enumerate()
        .map(|(i, (cfg, (level, gradient)))| AgentOutput {
            command: command(
                cfg,
                *level,
                gradient,
                &team,
                &truthful[i],
                &neighbours[i].0,
                &intents[i],
            ),
            state: states[i],
        })
        .collect()
}

/// Every robot's controlled level and its block of the gradient for a soft minimum over
/// the `size` lowest non-trivial eigenvalues (`controller.cluster_size` > 2), centrally
/// from the true spectrum and its pairs (with their gradients): each eigenvalue's gradient
/// with the weights' own dependence on every position ([`rigidity::lambda7_gradient_weighted`],
/// which holds for any simple eigenvalue and its unit eigenvector). None where the
/// framework is not rigid or has too few eigenvalues.
fn cluster_levels(
    width: f64,
    size: usize,
    positions: &[Vec3],
    truth: &TrueSpectrum,
) -> Option<Vec<(f64, Vec3)>> {
    let spectrum = truth.spectrum.as_ref()?;
    if spectrum.eigenvalues().len() < 6 + size {
        return None;
    }
    let gradients: Vec<(f64, Vec<Vec3>)> = (6..6 + size)
        .map(|k| {
            let vector = to_blocks(&spectrum.eigenvectors().column(k).into_owned());
            let lambda = spectrum.eigenvalues()[k];
            (
                lambda,
                rigidity::lambda7_gradient_weighted(positions, &truth.pairs, &vector),
            )
        })
        .collect();
    Some(
        (0..positions.len())
            .map(|i| {
                let terms: Vec<(f64, Vec3)> = gradients
                    .iter()
                    .map(|(lambda, g)| (*lambda, g[i]))
                    .collect();
                soft_minimum(width, &terms)
            })
            .collect(),
    )
}

/// Agent i's sensed neighbours and its `(W_ij, ∂W_ij/∂p_i)` from the truthful states.
fn weights_of<'a>(
    cfg: &AgentConfig,
    i: usize,
    own: &AgentState,
    m: &'a Measurements,
    states: &[&'a AgentState],
) -> (crate::neighbours::Neighbours<'a>, Vec<(f64, Vec3)>) {
    let nbs = sensed_neighbours(i, own, &cfg.weights, m, states);
    let (c_i, grad_c_i) = collision_factor(&cfg.weights, &nbs, m);
    let weights = nbs
        .iter()
        .map(|nb| edge_weight(&cfg.weights, nb, c_i, &grad_c_i))
        .collect();
    (nbs, weights)
}

#[cfg(test)]
mod tests;
