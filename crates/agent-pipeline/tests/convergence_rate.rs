//! The power iteration's convergence rate on fixed frameworks of 12, 24 and 48 robots,
//! decentralized (every agent its own pipeline, perfect ranges, the derived gains with
//! their momentum), against the rate derived from the centralized spectrum.
//!
//! The derivation (docs/design/estimation.md): about its equilibrium `v̂ = a·v7` the whole
//! network — every agent's eigenvector estimate, momentum, and the PI consensus states of
//! the channels the estimator reads (the null-space coordinates and the squared
//! components) — is one linear map per step; its slowest decaying mode is the estimate's
//! component along `v8`, at `−ln|μ| / dt` per second. Without the consensus in the loop
//! that would be the heavy-ball root of `k2 (λ8 − λ7)`; the projection and normalisation
//! read their averages through the consensus, which slows it (by about 30 % on these teams).

mod common;

use agent_pipeline::{Agent, AgentConfig, AgentState};
use nalgebra::{DMatrix, Matrix6};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rigidity::weights::{NoObstacles, pair_weights, weighted_framework};
use rigidity::{Vec3, null_space_block};
use scenario::generate::{Family, Motion, Room, Spec, generate};

/// The channels the linearised model carries per agent: the six null-space coordinates and
/// the three squared components of v̂ (the position channels are constant on a fixed
/// framework, so the Gram matrix is exact).
const MODEL_CHANNELS: usize = 9;
/// Per agent: δv̂ (3), the momentum (3), δz and δw of the model's channels.
const PER_AGENT: usize = 6 + 2 * MODEL_CHANNELS;

/// The one-step map of the linearised network about `v̂ = a·v7`, in the order of the
/// agent's explicit Euler step (every update reads the state of the previous step).
fn network_map(
    scenario: &scenario::Scenario,
    positions: &[Vec3],
    r: &DMatrix<f64>,
    v7: &[Vec3],
) -> DMatrix<f64> {
    let n = positions.len();
    let g = scenario.estimator.gains();
    let c = scenario.consensus;
    let dt = 1.0 / scenario.rates.agent_hz;
    let beta = g.momentum;
    let special = scenario.agents.special;
    let lambda7 = {
        let v = rigidity::from_blocks(v7);
        (v.transpose() * r * &v)[(0, 0)] / v.norm_squared()
    };
    let v2_star = 1.0 - g.k2 * lambda7 / g.k3;
    let norm7: f64 = v7.iter().map(|x| x.norm_squared()).sum::<f64>().sqrt();
    let a = (3.0 * n as f64 * v2_star).sqrt() / norm7;
    let blocks: Vec<_> = positions
        .iter()
        .map(|p| null_space_block(&(p - positions[special])))
        .collect();
    let gram: Matrix6<f64> = blocks
        .iter()
        .map(|b| b.transpose() * b)
        .sum::<Matrix6<f64>>()
        / n as f64;
    let gram_inv = gram.try_inverse().expect("an invertible Gram matrix");
    let neighbours: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            (0..n)
                .filter(|&j| j != i && (positions[i] - positions[j]).norm() < 6.0)
                .collect()
        })
        .collect();
    let (v, m, z, w) = (0, 3, 6, 6 + MODEL_CHANNELS);
    let at = |i: usize, k: usize| i * PER_AGENT + k;
    let mut map = DMatrix::zeros(n * PER_AGENT, n * PER_AGENT);
    for i in 0..n {
        // Consensus: z' = z + dt (γ (u − z) − k_P Σ (z_i − z_j) + k_I Σ (w_i − w_j)),
        // w' = w − dt k_I Σ (z_i − z_j); u = Bᵢᵀ δv, then 2 a v7ᵢ ⊙ δv.
        for ch in 0..MODEL_CHANNELS {
            let (zi, wi) = (at(i, z + ch), at(i, w + ch));
            let degree = neighbours[i].len() as f64;
            map[(zi, zi)] += 1.0 - dt * c.gamma - dt * c.k_p * degree;
            map[(zi, wi)] += dt * c.k_i * degree;
            map[(wi, wi)] += 1.0;
            map[(wi, zi)] += -dt * c.k_i * degree;
            for &j in &neighbours[i] {
                map[(zi, at(j, z + ch))] += dt * c.k_p;
                map[(zi, at(j, w + ch))] += -dt * c.k_i;
                map[(wi, at(j, z + ch))] += dt * c.k_i;
            }
            for d in 0..3 {
                let input = if ch < 6 {
                    blocks[i][(d, ch)]
                } else if ch - 6 == d {
                    2.0 * a * v7[i][d]
                } else {
                    0.0
                };
                map[(zi, at(i, v + d))] += dt * c.gamma * input;
            }
        }
        // Momentum: m' = β m − (1 − β) dt k2 (𝓡 δv)ᵢ; with β = 0 it is the power term.
        for d in 0..3 {
            let mi = at(i, m + d);
            map[(mi, mi)] += beta;
            for j in 0..n {
                for e in 0..3 {
                    map[(mi, at(j, v + e))] +=
                        -(1.0 - beta) * dt * g.k2 * r[(3 * i + d, 3 * j + e)];
                }
            }
        }
        // δv' = δv + m' + dt (−k1 Bᵢ G⁻¹ δzᵢ[0..6] − k3 (v̄2* − 1) δv − k3 δv̄2ᵢ a v7ᵢ).
        let projection = blocks[i] * gram_inv;
        for d in 0..3 {
            let vi = at(i, v + d);
            map[(vi, vi)] += 1.0 - dt * g.k3 * (v2_star - 1.0);
            let row = map.row(at(i, m + d)).into_owned();
            let mut target = map.row_mut(vi);
            target += &row;
            for ch in 0..6 {
                map[(vi, at(i, z + ch))] += -dt * g.k1 * projection[(d, ch)];
            }
            for ch in 6..9 {
                map[(vi, at(i, z + ch))] += -dt * g.k3 * a * v7[i][d] / 3.0;
            }
        }
    }
    map
}

/// The decay rate, 1/s, of the slowest mode of the linearised network whose v̂ part lies
/// mostly along `v8` (real or a complex pair: the PI consensus's integral makes some modes
/// oscillate; slower modes with little of v8 exist on large teams, consensus disagreement
/// that barely reaches v̂; the modes at 1 are the integrators' conserved sums).
fn network_rate(map: &DMatrix<f64>, dt: f64, v8: &[Vec3]) -> f64 {
    use nalgebra::Complex;
    let mut modes: Vec<Complex<f64>> = nalgebra::Schur::try_new(map.clone(), 1e-13, 100_000)
        .expect("the real Schur form converges")
        .complex_eigenvalues()
        .iter()
        .copied()
        .filter(|mu| mu.norm() < 1.0 - 1e-9 && mu.im >= 0.0)
        .collect();
    modes.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    let size = map.nrows();
    let complex_map = map.map(|x| Complex::new(x, 0.0));
    let v8_norm: f64 = v8.iter().map(|e| e.norm_squared()).sum::<f64>().sqrt();
    for &mu in modes.iter().take(16) {
        // Inverse iteration just off the eigenvalue.
        let shift = mu * (1.0 + 1e-9);
        let shifted = &complex_map - DMatrix::<Complex<f64>>::identity(size, size) * shift;
        let lu = shifted.lu();
        let mut x =
            nalgebra::DVector::from_fn(size, |k, _| Complex::new(1.0 + (k % 7) as f64, 0.0));
        for _ in 0..4 {
            x = lu.solve(&x).expect("a regular shifted map");
            let norm = x.norm();
            x /= Complex::new(norm, 0.0);
        }
        let (mut along, mut norm) = (Complex::new(0.0, 0.0), 0.0);
        for (i, e) in v8.iter().enumerate() {
            for d in 0..3 {
                let component = x[i * PER_AGENT + d];
                along += component * e[d];
                norm += component.norm_sqr();
            }
        }
        if norm > 0.0 && along.norm() / (norm.sqrt() * v8_norm) > 0.5 {
            return -mu.norm().ln() / dt;
        }
    }
    panic!("no mode of the linearised network lies along v8");
}

/// What one fixed-framework run measured.
struct Run {
    /// Decay rate of `|c8 / c7|`, 1/s, measured and derived from the linearised network.
    measured: f64,
    derived: f64,
    /// `k2 (λ8 − λ7)` and the momentum in use.
    plain: f64,
    momentum: f64,
    /// Over every agent and tick from 0.5 s on: how often `|λ̂7_i − λ7| ≤ b_i`, and
    /// `b_i / |λ̂7_i − λ7|` where the error is above rounding.
    certified: (usize, usize),
    looseness: Vec<f64>,
}

/// How the agents receive each other's states.
#[derive(Clone, Copy, PartialEq)]
enum Exchange {
    /// Exactly as each agent computed them.
    Exact,
    /// Through the wire's layout (`StateCodec::sent`), as every runtime hands them over,
    /// with the certificate told of the rounding.
    Wire,
}

fn run(n: usize, family: Family, exchange: Exchange) -> Run {
    let spec = Spec {
        family,
        room: Room::None,
        motion: Motion::East,
        n,
        seed: 1,
        duration: 40.0,
        operator_speed: 0.3,
    };
    let mut scenario = generate(&spec).expect("the generator's scenario").scenario;
    // A fixed framework: the controller never leaves its warm-up.
    scenario.controller.warmup = f64::INFINITY;
    let positions = scenario.start_positions();
    let special = scenario.agents.special;
    let pairs = pair_weights(&scenario.weights, &positions, &NoObstacles);
    let spectrum = weighted_framework(positions.clone(), &pairs)
        .expect("a framework")
        .spectrum();
    let lambda = spectrum.eigenvalues();
    let (lambda7, lambda8) = (lambda[6], lambda[7]);
    assert!(
        lambda[8] - lambda8 > 0.05 * lambda8,
        "n = {n}: lambda8 is apart from lambda9: {:?}",
        &lambda[6..9]
    );
    let v7 = rigidity::to_blocks(&spectrum.eigenvectors().column(6).into_owned());
    let v8 = rigidity::to_blocks(&spectrum.eigenvectors().column(7).into_owned());

    let gains = scenario.estimator.gains();
    let dt = 1.0 / scenario.rates.agent_hz;
    let plain = gains.k2 * (lambda8 - lambda7);
    let r = spectrum_matrix(&positions, &pairs);
    let derived = network_rate(&network_map(&scenario, &positions, &r, &v7), dt, &v8);

    let mut rng = StdRng::seed_from_u64(7);
    let mut guess = || Vec3::from_fn(|_, _| rng.random_range(-1.0..1.0));
    let mut agents: Vec<Agent> = (0..n)
        .map(|i| {
            Agent::new(
                // Exchanged exactly, the certificate has no rounding to allow for.
                AgentConfig {
                    wire_rounding: match exchange {
                        Exchange::Exact => 0.0,
                        Exchange::Wire => messages::compact::F16_UNIT_ROUNDOFF,
                    },
                    ..AgentConfig::from_scenario(&scenario, i)
                },
                positions[i] - positions[special],
                guess(),
                guess(),
            )
        })
        .collect();
    let mut states: Vec<AgentState> = agents.iter().map(|a| *a.state()).collect();
    let codec = scenario.state_codec();
    let ratio = |states: &[AgentState]| {
        let along = |v: &[Vec3]| -> f64 {
            states
                .iter()
                .zip(v)
                .map(|(s, e)| s.eigenvector.dot(e))
                .sum()
        };
        (along(&v8) / along(&v7)).abs().ln()
    };
    // The slope of ln|c8/c7|, least squares, from the ratio's last time above 1e-4 (the
    // faster modes gone; c8 may cross zero on the way) over the next 5 decades, or as far
    // as 12 s go.
    let mut samples: Vec<(f64, f64)> = Vec::new();
    let (mut certified, mut looseness) = ((0, 0), Vec::new());
    for tick in 0..(12.0 / dt) as u64 {
        let previous = states.clone();
        for (i, agent) in agents.iter_mut().enumerate() {
            let m = common::measurements(&positions, i, tick, dt, special, |_, _| true);
            states[i] = agent.step(dt, &m, &previous).state;
            if exchange == Exchange::Wire {
                states[i] = codec.sent(&states[i]);
            }
        }
        let t = (tick + 1) as f64 * dt;
        if t >= 0.5 {
            for s in &states {
                let error = (s.estimates.lambda7_hat - lambda7).abs();
                certified.0 += 1;
                certified.1 += usize::from(error <= s.estimates.lambda7_bound);
                if error > 1e-9 * lambda7 {
                    looseness.push(s.estimates.lambda7_bound / error);
                }
            }
        }
        if tick % 10 == 0 {
            samples.push((t, ratio(&states)));
        }
    }
    let last_above = samples
        .iter()
        .rposition(|&(_, r)| r >= (1e-4f64).ln())
        .expect("the ratio starts above 1e-4");
    let r0 = samples[last_above].1;
    let window: Vec<(f64, f64)> = samples[last_above..]
        .iter()
        .copied()
        .take_while(|&(_, r)| r > r0 - 5.0 * std::f64::consts::LN_10 && r.is_finite())
        .collect();
    // On the wire the ratio may floor at the layout's rounding before 20 samples.
    assert!(
        window.len() > 20 || exchange == Exchange::Wire,
        "n = {n}: a window of {} samples",
        window.len()
    );
    let count = window.len() as f64;
    let (mean_t, mean_r) = window
        .iter()
        .fold((0.0, 0.0), |(a, b), &(t, r)| (a + t / count, b + r / count));
    let slope = window
        .iter()
        .map(|&(t, r)| (t - mean_t) * (r - mean_r))
        .sum::<f64>()
        / window
            .iter()
            .map(|&(t, _)| (t - mean_t).powi(2))
            .sum::<f64>();
    Run {
        measured: -slope,
        derived,
        plain,
        momentum: gains.momentum,
        certified,
        looseness,
    }
}

fn spectrum_matrix(positions: &[Vec3], pairs: &[rigidity::weights::PairWeight]) -> DMatrix<f64> {
    weighted_framework(positions.to_vec(), pairs)
        .expect("a framework")
        .symmetric_rigidity_matrix()
}

#[test]
fn power_iteration_converges_at_the_derived_rate_and_its_certificate_holds() {
    let cases = [
        (12, Family::Lattice),
        (12, Family::Ring),
        (24, Family::Blob),
        (24, Family::Ring),
        (48, Family::Lattice),
        (48, Family::Sphere),
    ];
    for (n, family) in cases {
        let Run {
            measured,
            derived,
            plain,
            momentum,
            certified: (count, held),
            mut looseness,
        } = run(n, family, Exchange::Exact);
        looseness.sort_by(f64::total_cmp);
        let median = looseness
            .get(looseness.len() / 2)
            .copied()
            .unwrap_or(f64::NAN);
        eprintln!(
            "n = {n} ({family}): measured {measured:.3} 1/s, derived {derived:.3} 1/s (k2 (lambda8 - lambda7) = {plain:.3}), momentum {momentum:.3}; certificate held at {held} of {count} agent-ticks, median bound / error {median:.2}"
        );
        // The certificate on the convergence transient of a fixed framework (the position
        // estimate exact, so 𝓡̂ = 𝓡): it bounds the true error and is not loose.
        assert!(
            held as f64 >= 0.99 * count as f64,
            "n = {n}: the certificate held at {held} of {count}"
        );
        assert!(median <= 3.0, "n = {n}: median bound / error {median}");
        assert!(
            (measured - derived).abs() <= 0.2 * derived,
            "n = {n}: |c8/c7| decays at {measured:.3} 1/s, the derivation says {derived:.3} 1/s"
        );
    }
}

/// The same convergence with every state handed over as the wire carries it: the
/// Rayleigh channel's `f16` holds θ to its rounding, and the certificate allows for it.
/// Without that allowance it held at 94.8 % of the 24-robot blob's agent-ticks (99.6 % of
/// the 12-robot lattice's). Once converged the error is the wire's, far under the
/// allowance: no looseness bound here.
#[test]
fn on_the_wire_the_certificate_holds_through_its_rounding() {
    for (n, family) in [(12, Family::Lattice), (24, Family::Blob)] {
        let Run {
            certified: (count, held),
            mut looseness,
            ..
        } = run(n, family, Exchange::Wire);
        looseness.sort_by(f64::total_cmp);
        let median = looseness[looseness.len() / 2];
        eprintln!(
            "n = {n} ({family}) on the wire: certificate held at {held} of {count} agent-ticks, median bound / error {median:.2}"
        );
        assert!(
            held as f64 >= 0.99 * count as f64,
            "n = {n}: the certificate held at {held} of {count}"
        );
    }
}
