//! A crossing of λ7 and λ8, made exactly: on a fixed framework both estimators converge,
//! then every agent's two estimators trade their states, as if the two modes had swapped
//! eigenvalues in an instant. v̂ then sits on λ8's eigenvector, whose λ7 part it takes
//! seconds to grow; λ̂7 must follow λ7 meanwhile, and the certificate cover its error.

use messages::{LinkMeasurement, U_NULL_SPACE, U_SQ};
use rigidity::weights::{NoObstacles, pair_weights, weighted_framework};

use crate::reading::lambda7_hat;

use super::*;

/// docs/design/math.md's jittered octahedron, every pair within range.
const OCTAHEDRON: &str = "positions = [[2.84, -1.36, 5.26], [-2.4, 0.46, 1.8], [-1.2, 2.16, 4.87], [1.59, -2.16, 1.76], [-1.72, -1.83, 4.82], [1.52, 1.78, 1.8]]";

/// With docs/design/math.md's fixed gains, under which û converges to λ8's eigenvector
/// (the derived ones put `k1/k2` under this framework's λ8, where û's reading saturates).
fn octahedron() -> Scenario {
    let text = format!(
        "name = \"crossing\"\nduration = 20.0\n[agents]\n{}\nspecial = 0\n\
         [estimator]\nmode = \"projected\"\ngains = \"explicit\"\n[controller]\nwarmup = 19.0\n",
        OCTAHEDRON
    );
    Scenario::from_toml_str(&text, "crossing", &[]).expect("valid")
}

/// v̂ ↔ û in one agent: the blocks, the momenta, the edge energies neighbours read, and the
/// consensus states of the channels each estimator reads (v̂'s three squared components
/// from û's one squared norm in thirds: λ̂7 reads their sum only).
fn trade_estimators(agent: &mut Agent) {
    let s = &mut agent.state;
    std::mem::swap(&mut s.eigenvector, &mut s.eigenvector8);
    agent.momentum.swap(0, 1);
    let e = &mut s.estimates;
    e.edge_energy.swap(0, 1);
    for x in [&mut e.consensus_z, &mut e.consensus_w] {
        for c in 0..6 {
            x.swap(c, U_NULL_SPACE + c);
        }
        let v_sq = x[6] + x[7] + x[8];
        let u_third = x[U_SQ] / 3.0;
        x[6..9].fill(u_third);
        x[U_SQ] = v_sq;
    }
}

fn step_all(agents: &mut [Agent], positions: &[Vec3], tick: u64, dt: f64) {
    let previous: Vec<AgentState> = agents.iter().map(|a| *a.state()).collect();
    for (i, agent) in agents.iter_mut().enumerate() {
        // Perfect ranges of every pair, and the special agent's (0) relative positions.
        let mut m = Measurements {
            tick,
            time: tick as f64 * dt,
            ..Measurements::default()
        };
        for (j, pj) in positions.iter().enumerate().filter(|&(j, _)| j != i) {
            m.links.push(LinkMeasurement {
                partner: j,
                range: (positions[i] - pj).norm(),
                los_clearance: None,
                los_gradient: Vec3::zeros(),
            });
            if i == 0 {
                m.relative_positions.push((j, pj - positions[i]));
            }
        }
        agent.step(dt, &m, &previous);
    }
}

fn cos(a: &[Vec3], b: &[Vec3]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x.dot(y)).sum();
    let norm = |v: &[Vec3]| v.iter().map(|x| x.norm_squared()).sum::<f64>().sqrt();
    (dot / (norm(a) * norm(b))).abs()
}

#[test]
fn after_a_crossing_lambda7_hat_follows_the_lower_mode_and_stays_certified() {
    let scenario = octahedron();
    let positions = scenario.start_positions();
    let pairs = pair_weights(&scenario.weights, &positions, &NoObstacles);
    let spectrum = weighted_framework(positions.clone(), &pairs)
        .unwrap()
        .spectrum();
    let lambda = spectrum.eigenvalues();
    let (lambda7, lambda8) = (lambda[6], lambda[7]);
    let v8 = rigidity::to_blocks(&spectrum.eigenvectors().column(7).into_owned());
    let truth: Vec<Vec3> = positions.iter().map(|p| p - positions[0]).collect();
    let mut agents: Vec<Agent> = (0..6)
        .map(|i| {
            let k = i as f64;
            Agent::new(
                AgentConfig::from_scenario(&scenario, i),
                truth[i],
                Vec3::new(1.0 + 0.3 * k, -0.7 + 0.2 * k, 0.4 - 0.5 * k),
                Vec3::new(0.4 - 0.5 * k, -1.0 - 0.3 * k, -0.35 + 0.1 * k),
            )
        })
        .collect();
    let dt = 1.0 / scenario.rates.agent_hz;
    let converged = (12.0 / dt) as u64;
    for tick in 0..converged {
        step_all(&mut agents, &positions, tick, dt);
    }
    agents.iter_mut().for_each(trade_estimators);
    for tick in converged..converged + (0.3 / dt) as u64 {
        step_all(&mut agents, &positions, tick, dt);
    }
    let v: Vec<Vec3> = agents.iter().map(|a| a.state().eigenvector).collect();
    assert!(
        cos(&v, &v8) > 0.99,
        "v_hat has left lambda8's mode: |cos| = {}",
        cos(&v, &v8)
    );
    for (i, a) in agents.iter().enumerate() {
        let e = &a.state().estimates;
        let g = &a.config().gains;
        // v̂'s own reading is λ8's: ordered, λ̂7 is û's.
        let reading = lambda7_hat(g, &e.consensus_z);
        assert!(
            (reading - lambda8).abs() < 1e-2 * lambda8,
            "agent {i}: v_hat reads {reading}"
        );
        let error = (e.lambda7_hat - lambda7).abs();
        assert!(
            error < 1e-3 * lambda7,
            "agent {i}: lambda7_hat {} vs {lambda7}",
            e.lambda7_hat
        );
        assert!(
            (e.lambda8_hat - lambda8).abs() < 1e-2 * lambda8,
            "agent {i}: lambda8_hat {} vs {lambda8}",
            e.lambda8_hat
        );
        assert!(
            error <= e.lambda7_bound,
            "agent {i}: error {error} over bound {}",
            e.lambda7_bound
        );
    }
}
