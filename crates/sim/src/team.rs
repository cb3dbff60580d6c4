//! The team as the drive loop sees it, and the in-process team: every agent's `step`
//! called directly, on its measurements of tick k and the broadcasts of tick k − 1.

use std::sync::atomic::AtomicBool;

use agent_pipeline::{Agent, AgentConfig, AgentState, Measurements, boot_agent};
use rigidity::Vec3;
use rigidity::weights::Clearances;
use rundir::MessageStats;
use scenario::Scenario;
use world::World;

/// How one tick's exchange with the team ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exchange {
    /// Every live agent's command for the tick is in.
    Commands,
    /// The stop flag was raised while waiting.
    Stopped,
}

/// An agent whose commands stopped coming (it is alive but silent) or came back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stall {
    pub agent: usize,
    /// `true`: its robot is now held at hover; `false`: its commands are back.
    pub held: bool,
    /// Ticks without a new command when the hold began (0 on resuming).
    pub missed_ticks: u64,
}

/// Why a team could not exchange a tick (an IPC failure, for a multi-process team).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct TeamError(pub String);

/// The agents of a run, however they run: in this process, or as processes over IPC.
/// The drive loop hands each tick's measurements over and applies the commands; the
/// team never sees the world.
pub trait Team {
    /// The states the agents broadcast last (one per live agent, any order).
    fn broadcasts(&self) -> Vec<AgentState>;
    /// The commands of the last exchange, by agent id (zero for a dead agent).
    fn commands(&self) -> &[Vec3];
    /// Tick `tick`: every live agent gets its measurements (`measurements[i]` for agent
    /// i), steps, and its command is collected.
    fn exchange(
        &mut self,
        tick: u64,
        measurements: &[Measurements],
        stop: &AtomicBool,
    ) -> Result<Exchange, TeamError>;
    /// The truth before a tick's exchange. Only the oracle baseline reads it; every real
    /// team ignores it (agents never see truth).
    fn observe_truth(&mut self, _world: &World) {}
    /// Agents whose process died since the last call (never any for in-process teams).
    fn take_deaths(&mut self) -> Vec<usize> {
        Vec::new()
    }
    /// Agents whose commands stalled or resumed since the last call (realtime
    /// multi-process teams only).
    fn take_stalls(&mut self) -> Vec<Stall> {
        Vec::new()
    }
    /// Message figures for `summary.json` (multi-process teams).
    fn message_stats(&self) -> Option<MessageStats> {
        None
    }
}

/// Every agent in this process: lockstep, no IPC.
pub struct InProcessTeam {
    agents: Vec<Agent>,
    broadcasts: Vec<AgentState>,
    commands: Vec<Vec3>,
    dt: f64,
}

impl InProcessTeam {
    pub fn new(scenario: &Scenario) -> Self {
        let agents: Vec<Agent> = (0..scenario.n())
            .map(|id| boot_agent(scenario, id))
            .collect();
        Self {
            broadcasts: agents.iter().map(|a| *a.state()).collect(),
            commands: vec![Vec3::zeros(); scenario.n()],
            agents,
            dt: 1.0 / scenario.rates.agent_hz,
        }
    }

    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// The states every agent broadcast at the end of the last tick, by id.
    pub fn states(&self) -> &[AgentState] {
        &self.broadcasts
    }
}

impl Team for InProcessTeam {
    fn broadcasts(&self) -> Vec<AgentState> {
        self.broadcasts.clone()
    }

    fn commands(&self) -> &[Vec3] {
        &self.commands
    }

    fn exchange(
        &mut self,
        _tick: u64,
        measurements: &[Measurements],
        _stop: &AtomicBool,
    ) -> Result<Exchange, TeamError> {
        let previous = std::mem::take(&mut self.broadcasts);
        for ((agent, m), command) in self
            .agents
            .iter_mut()
            .zip(measurements)
            .zip(&mut self.commands)
        {
            let out = agent.step(self.dt, m, &previous);
            *command = out.command;
            self.broadcasts.push(out.state);
        }
        Ok(Exchange::Commands)
    }
}

/// The oracle baseline (`estimator.mode = "oracle"`): the agents' controller fed the true
/// positions, λ7, eigenvector and weights, centrally ([`agent_pipeline::oracle_outputs`]).
pub struct OracleTeam {
    configs: Vec<AgentConfig>,
    positions: Vec<Vec3>,
    clearances: Clearances,
    broadcasts: Vec<AgentState>,
    commands: Vec<Vec3>,
}

impl OracleTeam {
    pub fn new(scenario: &Scenario) -> Self {
        let n = scenario.n();
        Self {
            configs: (0..n)
                .map(|id| AgentConfig::from_scenario(scenario, id))
                .collect(),
            positions: Vec::new(),
            clearances: Clearances::default(),
            // Before the first tick: what the in-process team would broadcast at boot.
            broadcasts: (0..n).map(|id| *boot_agent(scenario, id).state()).collect(),
            commands: vec![Vec3::zeros(); n],
        }
    }
}

impl Team for OracleTeam {
    fn broadcasts(&self) -> Vec<AgentState> {
        self.broadcasts.clone()
    }

    fn commands(&self) -> &[Vec3] {
        &self.commands
    }

    fn observe_truth(&mut self, world: &World) {
        self.positions = world.positions();
        self.clearances = world.clearances();
    }

    fn exchange(
        &mut self,
        _tick: u64,
        measurements: &[Measurements],
        _stop: &AtomicBool,
    ) -> Result<Exchange, TeamError> {
        if self.positions.len() != measurements.len() {
            return Err(TeamError(
                "the oracle team was not shown the truth".to_owned(),
            ));
        }
        let outputs = agent_pipeline::oracle_outputs(
            &self.configs,
            measurements,
            &self.positions,
            &self.clearances,
        );
        self.broadcasts = outputs.iter().map(|o| o.state).collect();
        self.commands = outputs.iter().map(|o| o.command).collect();
        Ok(Exchange::Commands)
    }
}
