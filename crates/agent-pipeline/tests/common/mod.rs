//! What the agent-pipeline tests share: the start framework and its perfect measurements.

use agent_pipeline::{Agent, AgentConfig, LinkMeasurement, Measurements};
use rigidity::Vec3;
use scenario::Scenario;

// Each test binary compiles this module and uses a part of it.
#[allow(dead_code)]
/// The `[agents]` positions line of a jittered octahedron (docs/design/math.md's validated start).
pub const OCTAHEDRON: &str = "positions = [[2.84, -1.36, 5.26], [-2.4, 0.46, 1.8], [-1.2, 2.16, 4.87], [1.59, -2.16, 1.76], [-1.72, -1.83, 4.82], [1.52, 1.78, 1.8]]";

/// Agent i's measurements at `tick` on a fixed framework: perfect ranges of every pair
/// within 6 m that `sensed(i, j)` keeps, no obstacles, and the special agent's relative
/// positions.
pub fn measurements(
    positions: &[Vec3],
    i: usize,
    tick: u64,
    dt: f64,
    special: usize,
    sensed: impl Fn(usize, usize) -> bool,
) -> Measurements {
    let mut m = Measurements {
        tick,
        time: tick as f64 * dt,
        ..Measurements::default()
    };
    for (j, pj) in positions.iter().enumerate() {
        let range = (positions[i] - pj).norm();
        if j != i && range < 6.0 && sensed(i, j) {
            m.links.push(LinkMeasurement {
                partner: j,
                range,
                los_clearance: None,
                los_gradient: Vec3::zeros(),
            });
            if i == special {
                m.relative_positions.push((j, pj - positions[i]));
            }
        }
    }
    m
}

#[allow(dead_code)]
/// Agent `i` of `scenario` from the position guess `guess`, with eigenvector guesses that
/// differ from agent to agent and from each other (none an eigenvector).
pub fn agent(scenario: &Scenario, i: usize, guess: Vec3) -> Agent {
    let v = Vec3::new(
        1.0 + 0.3 * i as f64,
        -0.7 + 0.2 * i as f64,
        0.4 - 0.5 * i as f64,
    );
    Agent::new(
        AgentConfig::from_scenario(scenario, i),
        guess,
        v,
        Vec3::new(v.z, -v.x, 0.5 * v.y),
    )
}
