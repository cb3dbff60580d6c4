//! One agent's decentralized pipeline (paper Sections IV–VI with the corrections of
//! docs/design/math.md): range-only position estimator (eq. 25), PI average consensus (eqs. 26–33,
//! vectorized), power-iteration rigidity eigenvector estimator in the paper's `TTᵀ` form
//! or the projected form, λ̂7 (Corollary V.4), and the gradient controller (eq. 34).
//!
//! An [`Agent`] owns its state privately. Its one entry point, [`Agent::step`], takes its
//! own measurements and the broadcasts of the previous tick; it reads a neighbour's
//! broadcast only while the link to it is sensed. The same code runs in the in-process
//! simulation and in the per-robot processes.

//!
//! Reading order, as the paper: [`Agent::step`] (`agent.rs`) calls, in turn,
//! `neighbours.rs` (who is sensed), `controller.rs` (collision factor, weights, eq. 34),
//! `eigen.rs` (power iteration, λ̂7), `position.rs` (eq. 25), `consensus.rs` (26–33) and
//! `anchors.rs` (ι, κ).

mod agent;
mod anchors;
mod consensus;
mod controller;
mod eigen;
mod link_filter;
mod membership;
mod neighbours;
mod oracle;
mod position;
mod reading;
mod safety;
mod trust;

pub use agent::{Agent, AgentConfig, Lambda7Reading, usable};
pub use consensus::{CHANNELS, PAPER_CHANNELS, consensus_inputs, pi_consensus_derivative};
pub use membership::MIN_BOOT_NEIGHBOURS;
pub use messages::{
    AgentOutput, AgentState, AgentStep, LinkMeasurement, MAX_ANCHORS, Measurements, StepInputs,
};
pub use oracle::oracle_outputs;

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rigidity::Vec3;

/// Seed offset of agent `id`'s own random stream (initial guesses), derived from the
/// scenario seed so that every run is reproducible and every agent draws its own numbers.
fn agent_seed(seed: u64, id: usize) -> u64 {
    seed ^ 0xA6E7_0000_0000 ^ (id as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Agent `id` as it boots: its position guess is the deployment plan (the scenario's
/// start, relative to the special agent) plus Gaussian error of
/// `agents.initial_guess_noise`; its eigenvector guess is standard normal.
pub fn boot_agent(scenario: &scenario::Scenario, id: usize) -> Agent {
    let mut rng = rand::rngs::StdRng::seed_from_u64(agent_seed(scenario.seed, id));
    let mut normal3 = || {
        Vec3::new(
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        )
    };
    let start = scenario.start_positions();
    let plan = start[id] - start[scenario.agents.special];
    let guess = plan + scenario.agents.initial_guess_noise * normal3();
    let eigenvector = normal3();
    let eigenvector8 = normal3();
    Agent::new(
        AgentConfig::from_scenario(scenario, id),
        guess,
        eigenvector,
        eigenvector8,
    )
}
