//! Each filter of the pipeline against a centralized computation.

mod common;

use agent_pipeline::{Agent, AgentConfig, AgentState, CHANNELS, pi_consensus_derivative};
use rigidity::weights::{NoObstacles, pair_weights, weighted_framework};
use rigidity::{Vec3, null_space_basis};
use scenario::{EstimatorMode, Scenario};

/// Ring of 6 with two chords: connected, not complete.
const GRAPH: [(usize, usize); 8] = [
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (4, 5),
    (5, 0),
    (0, 3),
    (1, 4),
];

fn neighbours(i: usize) -> Vec<usize> {
    GRAPH
        .iter()
        .filter_map(|&(a, b)| {
            if a == i {
                Some(b)
            } else if b == i {
                Some(a)
            } else {
                None
            }
        })
        .collect()
}

/// Runs the PI filter of every node for `t_end` seconds on input `u(i, t)` (first
/// channel only) and returns (z, w) per node.
fn run_consensus(u: impl Fn(usize, f64) -> f64, t_end: f64) -> (Vec<f64>, Vec<f64>) {
    run_consensus_through(u, t_end, Wire::Exact)
}

/// How the nodes of [`run_consensus_through`] read each other's filter states.
#[derive(Clone, Copy)]
enum Wire {
    Exact,
    /// As the wire carries them (`f16`), each node differencing its own values as sent
    /// too, or (`own_exact`) its exact ones.
    Rounded {
        own_exact: bool,
    },
}

fn run_consensus_through(
    u: impl Fn(usize, f64) -> f64,
    t_end: f64,
    wire: Wire,
) -> (Vec<f64>, Vec<f64>) {
    use messages::compact::channel_as_sent;
    let (gamma, k_p, k_i, dt) = (100.0, 100.0, 40.0, 1e-3);
    let n = 6;
    let mut z: Vec<[f64; CHANNELS]> = (0..n)
        .map(|i| {
            let mut c = [0.0; CHANNELS];
            c[0] = u(i, 0.0);
            c
        })
        .collect();
    let mut w = vec![[0.0; CHANNELS]; n];
    let as_sent = match wire {
        Wire::Rounded { own_exact: false } => 0..1,
        _ => 0..0,
    };
    let steps = (t_end / dt).round() as usize;
    for k in 0..steps {
        let t = k as f64 * dt;
        let read: Vec<([f64; CHANNELS], [f64; CHANNELS])> = match wire {
            Wire::Exact => z.iter().copied().zip(w.iter().copied()).collect(),
            Wire::Rounded { .. } => (0..n)
                .map(|i| {
                    (
                        std::array::from_fn(|c| channel_as_sent(0, z[i][c])),
                        std::array::from_fn(|c| channel_as_sent(0, w[i][c])),
                    )
                })
                .collect(),
        };
        let mut next = (z.clone(), w.clone());
        for i in 0..n {
            let mut input = [0.0; CHANNELS];
            input[0] = u(i, t);
            let (dz, dw) = pi_consensus_derivative(
                gamma,
                k_p,
                k_i,
                1,
                &input,
                (&z[i], &w[i]),
                as_sent.clone(),
                neighbours(i).into_iter().map(|j| (&read[j].0, &read[j].1)),
            );
            next.0[i][0] += dt * dz[0];
            next.1[i][0] += dt * dw[0];
        }
        (z, w) = next;
    }
    (
        z.iter().map(|c| c[0]).collect(),
        w.iter().map(|c| c[0]).collect(),
    )
}

#[test]
fn pi_consensus_tracks_the_average_of_a_constant_input() {
    let inputs = [3.0, -1.0, 7.5, 0.25, 2.0, -4.0];
    let average = inputs.iter().sum::<f64>() / 6.0;
    let (z, w) = run_consensus(|i, _| inputs[i], 2.0);
    for (i, zi) in z.iter().enumerate() {
        assert!(
            (zi - average).abs() < 1e-6,
            "node {i}: z = {zi}, average {average}"
        );
    }
    // The integrator state is its own: it sums to zero and holds the disagreement of the
    // inputs (γ(u_i − z_i) = −K_I Σ_j (w_i − w_j) at equilibrium), so it is not z.
    assert!(w.iter().sum::<f64>().abs() < 1e-9);
    for i in 0..6 {
        let lw: f64 = neighbours(i).iter().map(|&j| w[i] - w[j]).sum();
        assert!(
            (100.0 * (inputs[i] - z[i]) + 40.0 * lw).abs() < 1e-4,
            "node {i}: equilibrium of w"
        );
        assert!((w[i] - z[i]).abs() > 1e-3, "w must not be a copy of z");
    }
}

#[test]
fn pi_consensus_on_a_rounding_wire_keeps_the_average() {
    // A start's transient far beyond f16's range (a random eigenvector's residual), then
    // small inputs (a converged one's).
    let small = [0.004, 0.001, 0.02, 0.0, 0.007, 0.003];
    let u = |i: usize, t: f64| {
        if t < 0.05 {
            2e4 * (1 + 3 * i) as f64
        } else {
            small[i]
        }
    };
    let average = small.iter().sum::<f64>() / 6.0;
    let worst = |z: &[f64]| z.iter().map(|zi| (zi - average).abs()).fold(0.0, f64::max);
    let (as_sent, _) = run_consensus_through(u, 2.0, Wire::Rounded { own_exact: false });
    assert!(
        worst(&as_sent) < 0.02 * average,
        "own values as sent: z {as_sent:?}, average {average}"
    );
    // Against its own exact values each link's rounding (and saturation) is one-sided:
    // the integral states take up a common part, whose rounding then biases every node's
    // average by about K_I·deg·ulp/γ, for ever.
    let (exact, _) = run_consensus_through(u, 2.0, Wire::Rounded { own_exact: true });
    assert!(
        worst(&exact) > 0.5 * average,
        "own exact values: z {exact:?}, average {average}"
    );
}

#[test]
fn pi_consensus_tracks_the_average_of_a_ramp() {
    let offsets = [1.0, -2.0, 0.5, 4.0, -1.5, 3.0];
    let slopes = [0.5, -0.2, 1.0, 0.3, 0.0, 0.6];
    let t_end = 3.0;
    let (z, _) = run_consensus(|i, t| offsets[i] + slopes[i] * t, t_end);
    let average = (0..6).map(|i| offsets[i] + slopes[i] * t_end).sum::<f64>() / 6.0;
    // A ramp is tracked with an error proportional to the slopes over γ (a lag of the
    // common mode plus a residual from the slopes' disagreement), not of order one.
    let max_slope = slopes.iter().fold(0.0_f64, |m, s| m.max(s.abs()));
    let bound = 2.0 * max_slope / 100.0;
    for (i, zi) in z.iter().enumerate() {
        assert!(
            (zi - average).abs() < bound,
            "node {i}: z = {zi}, average {average}, bound {bound}"
        );
    }
}

/// A static framework: jittered octahedron, no obstacles, perfect ranges, all pairs
/// within range sensed.
fn static_scenario(mode: &str, extra: &str) -> Scenario {
    let text = format!(
        r#"
name = "static"
duration = 20.0
[agents]
{positions}
special = 0
[estimator]
mode = "{mode}"
# docs/design/math.md's fixed gains, which these closed-form checks were written against.
gains = "explicit"
[controller]
warmup = 19.0
{extra}
"#,
        positions = common::OCTAHEDRON
    );
    Scenario::from_toml_str(&text, "static", &[]).expect("valid")
}

/// Steps every agent in lockstep on the static framework.
fn run_agents(
    scenario: &Scenario,
    guesses: &[Vec3],
    eigen_guesses: &[Vec3],
    seconds: f64,
) -> Vec<AgentState> {
    let eigen8_guesses: Vec<Vec3> = eigen_guesses
        .iter()
        .enumerate()
        .map(|(i, v)| Vec3::new(v.z, -v.x, 0.5 * v.y + 0.1 * i as f64))
        .collect();
    let positions = scenario.start_positions();
    let mut agents: Vec<Agent> = (0..6)
        .map(|i| {
            Agent::new(
                AgentConfig::from_scenario(scenario, i),
                guesses[i],
                eigen_guesses[i],
                eigen8_guesses[i],
            )
        })
        .collect();
    let dt = 1.0 / scenario.rates.agent_hz;
    let mut states: Vec<AgentState> = agents.iter().map(|a| *a.state()).collect();
    for tick in 0..(seconds / dt) as u64 {
        let previous = states.clone();
        for (i, agent) in agents.iter_mut().enumerate() {
            let out = agent.step(
                dt,
                &common::measurements(&positions, i, tick, dt, scenario.agents.special, |_, _| {
                    true
                }),
                &previous,
            );
            assert_eq!(
                out.command,
                Vec3::zeros(),
                "warm-up holds the command at zero"
            );
            states[i] = out.state;
        }
    }
    states
}

fn truth_relative(scenario: &Scenario) -> Vec<Vec3> {
    let p = scenario.start_positions();
    p.iter().map(|q| q - p[scenario.agents.special]).collect()
}

fn eigen_guesses() -> Vec<Vec3> {
    (0..6)
        .map(|i| {
            Vec3::new(
                1.0 + 0.3 * i as f64,
                -0.7 + 0.2 * i as f64,
                0.4 - 0.5 * i as f64,
            )
        })
        .collect()
}

#[test]
fn position_estimator_recovers_a_rigid_placement_from_a_perturbed_start() {
    let scenario = static_scenario("projected", "");
    let truth = truth_relative(&scenario);
    let offsets = [
        Vec3::new(0.2, -0.1, 0.15),
        Vec3::new(-0.25, 0.2, 0.1),
        Vec3::new(0.1, 0.3, -0.2),
        Vec3::new(-0.15, -0.2, 0.25),
        Vec3::new(0.3, 0.05, -0.1),
        Vec3::new(-0.1, -0.25, -0.2),
    ];
    let guesses: Vec<Vec3> = truth.iter().zip(offsets).map(|(t, o)| t + o).collect();
    let states = run_agents(&scenario, &guesses, &eigen_guesses(), 8.0);
    for (i, s) in states.iter().enumerate() {
        let error = ((s.position - states[0].position) - truth[i]).norm();
        assert!(error < 1e-4, "agent {i}: relative position error {error} m");
    }
}

/// λ7 and the eigenvector of `swarm rigidity`'s math for the static framework's weights.
fn central_spectrum(scenario: &Scenario) -> (f64, Vec<Vec3>) {
    let spectrum = central_full_spectrum(scenario);
    assert!(spectrum.lambda7_is_simple());
    (spectrum.lambda7(), spectrum.rigidity_eigenvector_blocks())
}

fn central_full_spectrum(scenario: &Scenario) -> rigidity::Spectrum {
    let p = scenario.start_positions();
    let pairs = pair_weights(&scenario.weights, &p, &NoObstacles);
    weighted_framework(p, &pairs).unwrap().spectrum()
}

/// `|cos|` between an agent-by-agent estimate and a centralized eigenvector, and the
/// estimate's norm.
fn alignment(estimate: &[Vec3], truth: &[Vec3]) -> (f64, f64) {
    let dot: f64 = estimate.iter().zip(truth).map(|(a, b)| a.dot(b)).sum();
    let norm = estimate
        .iter()
        .map(|a| a.norm_squared())
        .sum::<f64>()
        .sqrt();
    let truth_norm = truth.iter().map(|a| a.norm_squared()).sum::<f64>().sqrt();
    ((dot / (norm * truth_norm)).abs(), norm)
}

/// Every agent's eigenvalue estimate within `tolerance` (relative) of `lambda`, the
/// stacked eigenvector estimate aligned with `truth`, and its norm at Theorem V.1's
/// `sqrt(3n (1 − k2 λ / k3))`.
fn check_eigenpair(
    scenario: &Scenario,
    what: &str,
    lambda: f64,
    hats: &[f64],
    estimate: &[Vec3],
    truth: &[Vec3],
    tolerance: f64,
) {
    for (i, hat) in hats.iter().enumerate() {
        let rel = (hat - lambda).abs() / lambda;
        assert!(rel < tolerance, "agent {i}: {what}_hat {hat} vs {lambda}");
    }
    let (cos, norm) = alignment(estimate, truth);
    assert!(
        cos > 1.0 - tolerance,
        "{what} eigenvector direction: |cos| = {cos}"
    );
    let g = scenario.estimator.gains();
    let expected_norm = (18.0 * (1.0 - g.k2 * lambda / g.k3)).sqrt();
    assert!(
        (norm - expected_norm).abs() / expected_norm < tolerance,
        "{what} eigenvector norm {norm} vs {expected_norm}"
    );
}

/// The deflated second iteration against the centralized λ8 and its eigenvector: λ̂8 at
/// every agent, û's direction, and its norm `sqrt(3n (1 − k2 λ8 / k3))`.
fn check_lambda8_estimate(scenario: &Scenario, seconds: f64, tolerance: f64) {
    let spectrum = central_full_spectrum(scenario);
    let lambda8 = spectrum.lambda8().unwrap();
    let eigenvalues = spectrum.eigenvalues();
    assert!(
        eigenvalues[7] - eigenvalues[6] > 0.5 && eigenvalues[8] - eigenvalues[7] > 0.5,
        "lambda8 is simple and apart from lambda7: {:?}",
        &eigenvalues[6..9]
    );
    let u = rigidity::to_blocks(&spectrum.eigenvectors().column(7).into_owned());
    let states = run_agents(
        scenario,
        &truth_relative(scenario),
        &eigen_guesses(),
        seconds,
    );
    let hats: Vec<f64> = states.iter().map(|s| s.estimates.lambda8_hat).collect();
    let estimate: Vec<Vec3> = states.iter().map(|s| s.eigenvector8).collect();
    check_eigenpair(
        scenario, "lambda8", lambda8, &hats, &estimate, &u, tolerance,
    );
}

#[test]
fn projected_lambda8_estimator_converges_to_lambda8_and_its_eigenvector() {
    check_lambda8_estimate(&static_scenario("projected", ""), 12.0, 1e-3);
}

#[test]
fn paper_lambda8_estimator_converges_to_lambda8_and_its_eigenvector() {
    let scenario = static_scenario("paper", "[rates]\nagent_hz = 1000.0\n");
    check_lambda8_estimate(&scenario, 18.0, 1e-3);
}

fn check_eigen_estimate(scenario: &Scenario, seconds: f64, tolerance: f64) {
    let (lambda7, v) = central_spectrum(scenario);
    let states = run_agents(
        scenario,
        &truth_relative(scenario),
        &eigen_guesses(),
        seconds,
    );
    let hats: Vec<f64> = states.iter().map(|s| s.estimates.lambda7_hat).collect();
    let estimate: Vec<Vec3> = states.iter().map(|s| s.eigenvector).collect();
    check_eigenpair(
        scenario, "lambda7", lambda7, &hats, &estimate, &v, tolerance,
    );
}

#[test]
fn projected_eigen_estimator_converges_to_lambda7_and_its_eigenvector() {
    check_eigen_estimate(&static_scenario("projected", ""), 6.0, 1e-4);
}

#[test]
fn paper_eigen_estimator_converges_to_lambda7_and_its_eigenvector() {
    let scenario = static_scenario("paper", "[rates]\nagent_hz = 1000.0\n");
    check_eigen_estimate(&scenario, 18.0, 1e-4);
}

#[test]
fn paper_gain_condition_failure_of_math_md_is_reproduced() {
    // k1·μmin(TᵀT) < k2·λ7: λ̂7 then converges to k1·μmin/k2 instead of λ7 (docs/design/math.md).
    let extra = "[rates]\nagent_hz = 1000.0\n";
    let mut scenario = static_scenario("paper", extra);
    let (lambda7, _) = central_spectrum(&scenario);
    let p = scenario.start_positions();
    let t = null_space_basis(&p, &p[scenario.agents.special]);
    let mu_min = (t.transpose() * &t).symmetric_eigenvalues().min();
    scenario.estimator.paper.k1 = 0.5 * lambda7 / mu_min; // half of what λ7 needs
    assert_eq!(scenario.estimator.mode, EstimatorMode::Paper);
    let wrong = scenario.estimator.paper.k1 * mu_min / scenario.estimator.paper.k2;
    let states = run_agents(
        &scenario,
        &truth_relative(&scenario),
        &eigen_guesses(),
        18.0,
    );
    for s in &states {
        assert!(
            (s.estimates.lambda7_hat - wrong).abs() / wrong < 2e-3,
            "agent {}: {} should sit at k1*mu_min/k2 = {wrong}, not lambda7 = {lambda7}",
            s.id,
            s.estimates.lambda7_hat
        );
    }
}
