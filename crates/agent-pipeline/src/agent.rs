use messages::{AgentOutput, AgentState, AgentStep, CHANNELS, MAX_ANCHORS, Measurements, Vec3};
use rigidity::PotentialParams;
use rigidity::weights::WeightParams;
use scenario::{Consensus, EigenGains, EstimatorMode, Scenario};

use crate::anchors::AnchorChoice;
use crate::consensus::{channels, consensus_inputs, consensus_rates};
use crate::controller::{collision_factor, command, edge_weight};
use crate::eigen::{eigenvector_rate, lambda7_hat};
use crate::neighbours::sensed_neighbours;
use crate::position::position_rate;

/// What one agent needs to know of the scenario: its identity, the team size, and the
/// parameters. No positions, no world.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentConfig {
    pub id: usize,
    pub n: usize,
    pub special: usize,
    pub weights: WeightParams,
    pub potential: PotentialParams,
    pub mode: EstimatorMode,
    pub gains: EigenGains,
    pub position_gain: f64,
    pub anchor_gain: f64,
    pub consensus: Consensus,
    pub max_speed: f64,
    pub warmup: f64,
}

impl AgentConfig {
    pub fn from_scenario(scenario: &Scenario, id: usize) -> Self {
        Self {
            id,
            n: scenario.n(),
            special: scenario.agents.special,
            weights: scenario.weights,
            potential: scenario.potential,
            mode: scenario.estimator.mode,
            gains: scenario.estimator.gains(),
            position_gain: scenario.estimator.position_gain,
            anchor_gain: scenario.estimator.anchor_gain,
            consensus: scenario.consensus,
            max_speed: scenario.controller.max_speed,
            warmup: scenario.controller.warmup,
        }
    }

    pub fn is_special(&self) -> bool {
        self.id == self.special
    }
}

/// One robot's estimator-controller pipeline.
#[derive(Debug, Clone)]
pub struct Agent {
    config: AgentConfig,
    state: AgentState,
    anchors: AnchorChoice,
}

impl Agent {
    /// A fresh agent with an initial guess of its position in the common frame and an
    /// initial eigenvector estimate (random, so that it is not orthogonal to v).
    pub fn new(config: AgentConfig, position_guess: Vec3, eigenvector_guess: Vec3) -> Self {
        let z = consensus_inputs(&position_guess, &eigenvector_guess);
        let mut state = AgentState {
            id: config.id,
            tick: 0,
            position: position_guess,
            eigenvector: eigenvector_guess,
            consensus_z: z,
            consensus_w: [0.0; CHANNELS],
            lambda7_hat: 0.0,
            collision_factor: 1.0,
            anchors: [None; MAX_ANCHORS],
        };
        state.lambda7_hat = lambda7_hat(&config.gains, &state.consensus_z);
        Self {
            config,
            state,
            anchors: AnchorChoice::default(),
        }
    }

    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// The state to broadcast (before the first step: the initial one).
    pub fn state(&self) -> &AgentState {
        &self.state
    }

    /// One tick: uses this agent's measurements and the states its neighbours broadcast at
    /// the previous tick (any list; only sensed partners are read). Every filter reads the
    /// state of the previous tick and is integrated by one explicit Euler step of `dt`;
    /// returns the command to apply and the state to broadcast.
    pub fn step(
        &mut self,
        dt: f64,
        measurements: &Measurements,
        broadcasts: &[AgentState],
    ) -> AgentOutput {
        let cfg = &self.config;
        let own = self.state;
        let neighbours = sensed_neighbours(cfg.id, &own, &cfg.weights, measurements, broadcasts);
        let (c_i, grad_c_i) = collision_factor(&cfg.weights, &neighbours, measurements);
        let weights: Vec<(f64, Vec3)> = neighbours
            .iter()
            .map(|nb| edge_weight(&cfg.weights, nb, c_i, &grad_c_i))
            .collect();
        let z = &own.consensus_z;
        let v_rate = eigenvector_rate(
            cfg,
            &own.position,
            &own.eigenvector,
            z,
            &neighbours,
            &weights,
        );
        let command = command(
            cfg,
            own.lambda7_hat,
            &own.eigenvector,
            z,
            &neighbours,
            &weights,
            measurements,
        );
        let p_rate = position_rate(cfg, &own.position, &neighbours, &command);
        let (dz, dw) = consensus_rates(cfg, &own, &neighbours);

        let mut next = own;
        next.tick = measurements.tick;
        next.position += dt * p_rate;
        next.eigenvector += dt * v_rate;
        for k in 0..channels(cfg.mode) {
            next.consensus_z[k] += dt * dz[k];
            next.consensus_w[k] += dt * dw[k];
        }
        next.lambda7_hat = lambda7_hat(&cfg.gains, &next.consensus_z);
        next.collision_factor = c_i;
        next.anchors = if cfg.is_special() {
            self.anchors.choose(measurements)
        } else {
            [None; MAX_ANCHORS]
        };
        self.state = next;
        AgentOutput {
            command,
            state: next,
        }
    }
}

impl AgentStep for Agent {
    fn state(&self) -> &AgentState {
        Agent::state(self)
    }

    fn step(
        &mut self,
        dt: f64,
        measurements: &Measurements,
        broadcasts: &[AgentState],
    ) -> AgentOutput {
        Agent::step(self, dt, measurements, broadcasts)
    }
}
