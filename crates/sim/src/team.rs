//! The team as the drive loop sees it, and the in-process team: every agent's `step`
//! called directly, on its measurements of tick k and the broadcasts of tick k − 1.

use std::sync::atomic::AtomicBool;

use agent_pipeline::{Agent, AgentState, Measurements, boot_agent};
use rigidity::Vec3;
use rundir::MessageStats;
use scenario::Scenario;

/// How one tick's exchange with the team ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exchange {
    /// Every live agent's command for the tick is in.
    Commands,
    /// The stop flag was raised while waiting.
    Stopped,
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
    /// Agents whose process died since the last call (never any for in-process teams).
    fn take_deaths(&mut self) -> Vec<usize> {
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
