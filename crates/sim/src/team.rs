//! The team as the drive loop sees it, and the in-process team: every agent's `step`
//! called directly, on its measurements of tick k and the broadcasts of tick k − 1.

use std::borrow::Cow;

use agent_pipeline::{Agent, AgentConfig, AgentState, boot_agent};
use messages::channel::Receiver;
use messages::compact::StateCodec;
use rigidity::Vec3;
use rigidity::weights::Clearances;
use rundir::MessageStats;
use scenario::{Fault, FaultScript, Scenario};

pub use messages::{Exchange, Stall, TeamChanges, TickInputs};
use world::World;

/// Why a team could not exchange a tick (an IPC failure, for a multi-process team).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct TeamError(pub String);

/// The agents of a run, however they run: in this process, or as processes over IPC.
/// The drive loop hands each tick's measurements over and applies the commands; the
/// team never sees the world.
pub trait Team {
    /// The states the agents broadcast last (one per live agent, any order): borrowed
    /// where the team holds them as a slice (read every tick at 48 robots, tens of
    /// kilobytes).
    fn broadcasts(&self) -> Cow<'_, [AgentState]>;
    /// The commands of the last exchange, by agent id (zero for a dead agent).
    fn commands(&self) -> &[Vec3];
    /// One tick: every live agent gets its measurements, steps, and its command is
    /// collected.
    fn exchange(&mut self, inputs: TickInputs<'_>) -> Result<Exchange, TeamError>;
    /// The truth before a tick's exchange. Only the oracle baseline reads it; every real
    /// team ignores it (agents never see truth).
    fn observe_truth(&mut self, _world: &World) {}
    /// What the team noticed since the last call (stalls and recoveries, deaths,
    /// rejoins), each once; none by default.
    fn take_changes(&mut self) -> TeamChanges {
        TeamChanges::default()
    }

    fn message_stats(&self) -> Option<MessageStats> {
        None
    }
}

/// Every agent in this process: lockstep, no IPC. Replays the scenario's scripted
/// `stall`, `kill` and `restart` faults as the multi-process runtime meets them: a
/// stalled agent does not step, its robot is held at hover after
/// [`messages::HOLD_AFTER_S`] and its frozen broadcast is left out after
/// [`messages::STATE_MAX_AGE_S`]; a killed one is gone; a restarted one is a fresh agent
/// that joins in flight (boots from its neighbours' broadcasts of the previous tick).
pub struct InProcessTeam {
    scenario: Scenario,
    /// Every broadcast passes through the wire's encoding, as between processes.
    codec: StateCodec,
    agents: Vec<Agent>,
    /// Per agent: its radio (`[comms]`); `None` on the ideal channel.
    receivers: Vec<Option<Receiver>>,
    broadcasts: Vec<AgentState>,
    commands: Vec<Vec3>,
    dt: f64,
    faults: Vec<Fault>,
    /// Per agent: the time of the measurements its last broadcast (the agent's state)
    /// answered; `None` while it is dead.
    latest: Vec<Option<f64>>,
    dead: Vec<bool>,
    /// Per agent: when its current stall began, and whether its robot is held.
    stalled_since: Vec<Option<f64>>,
    held: Vec<bool>,
    changes: TeamChanges,
}

impl InProcessTeam {
    pub fn new(scenario: &Scenario) -> Self {
        let n = scenario.n();
        let agents: Vec<Agent> = (0..n).map(|id| boot_agent(scenario, id)).collect();
        let codec = scenario.state_codec();
        Self {
            scenario: scenario.clone(),
            broadcasts: agents
                .iter()
                .map(|a| codec.round_trip(a.state(), None))
                .collect(),
            codec,
            latest: vec![Some(0.0); n],
            receivers: (0..n).map(|id| scenario.receiver(id)).collect(),
            commands: vec![Vec3::zeros(); n],
            agents,
            dt: 1.0 / scenario.rates.agent_hz,
            faults: scenario.faults.clone(),
            dead: vec![false; n],
            stalled_since: vec![None; n],
            held: vec![false; n],
            changes: TeamChanges::default(),
        }
    }

    fn stalled(&self, agent: usize, time: f64) -> bool {
        self.faults
            .iter()
            .any(|f| matches!(*f, Fault::Stall { agent: a, .. } if a == agent) && f.active(time))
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
    fn broadcasts(&self) -> Cow<'_, [AgentState]> {
        Cow::Borrowed(&self.broadcasts)
    }

    fn commands(&self) -> &[Vec3] {
        &self.commands
    }

    fn exchange(&mut self, inputs: TickInputs<'_>) -> Result<Exchange, TeamError> {
        let measurements = inputs.measurements;
        let time = measurements.first().map_or(0.0, |m| m.time);
        // What the agents hold of each other: the broadcasts of the previous tick, a
        // stalled agent's frozen one until it is too old (then a filtered copy).
        let fresh = |t: &f64| time - t <= messages::STATE_MAX_AGE_S + 1e-9;
        let mut previous = std::mem::take(&mut self.broadcasts);
        if !self.latest.iter().flatten().all(fresh) {
            previous.clear();
            previous.extend(
                self.agents
                    .iter()
                    .zip(&self.latest)
                    .filter(|(_, t)| t.as_ref().is_some_and(fresh))
                    .map(|(agent, _)| self.codec.sent(agent.state())),
            );
        }
        // Each broadcast checked once here, as a receiver would, for every agent that
        // reads it; one that is not usable is left out (almost never: then a copy).
        let filtered: Vec<AgentState>;
        let usable: &[AgentState] = if previous.iter().all(agent_pipeline::usable) {
            &previous
        } else {
            filtered = previous
                .iter()
                .filter(|s| agent_pipeline::usable(s))
                .copied()
                .collect();
            &filtered
        };
        for (i, m) in measurements.iter().enumerate().take(self.agents.len()) {
            let down = self.faults.as_slice().agent_down(i, time);
            if !self.dead[i] && down {
                self.dead[i] = true;
                self.changes.deaths.push(i);
                self.latest[i] = None;
            } else if self.dead[i] && !down {
                // A new process: nothing of the old one survives.
                let mut fresh = boot_agent(&self.scenario, i);
                fresh.join_in_flight();
                self.agents[i] = fresh;
                self.receivers[i] = self.scenario.receiver(i);
                self.dead[i] = false;
                self.changes.rejoins.push(i);
            }
            if self.dead[i] {
                self.commands[i] = Vec3::zeros();
                continue;
            }
            if self.stalled(i, time) {
                let since = *self.stalled_since[i].get_or_insert(time);
                if !self.held[i] && time - since >= messages::HOLD_AFTER_S - 1e-9 {
                    self.held[i] = true;
                    self.commands[i] = Vec3::zeros();
                    self.changes.stalls.push(Stall {
                        agent: i,
                        held: true,
                        missed_ticks: ((time - since) / self.dt).round() as u64,
                    });
                }
                continue;
            }
            self.stalled_since[i] = None;
            if std::mem::take(&mut self.held[i]) {
                self.changes.stalls.push(Stall {
                    agent: i,
                    held: false,
                    missed_ticks: 0,
                });
            }
            let held = match &mut self.receivers[i] {
                Some(receiver) => receiver.receive(m.tick, m, usable),
                None => usable,
            };
            self.commands[i] = self.agents[i].step_command_on_usable(self.dt, m, held);
            self.latest[i] = Some(time);
        }
        self.broadcasts = previous;
        if self.broadcasts.len() == self.agents.len() && self.latest.iter().all(Option::is_some) {
            // Every agent live, as almost always: each state copied once, in place.
            for (broadcast, agent) in self.broadcasts.iter_mut().zip(&self.agents) {
                self.codec.sent_into(agent.state(), broadcast);
            }
        } else {
            self.broadcasts.clear();
            self.broadcasts.extend(
                self.agents
                    .iter()
                    .zip(&self.latest)
                    .filter_map(|(agent, t)| t.map(|_| self.codec.sent(agent.state()))),
            );
        }
        Ok(Exchange::Commands)
    }

    fn take_changes(&mut self) -> TeamChanges {
        std::mem::take(&mut self.changes)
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
    fn broadcasts(&self) -> Cow<'_, [AgentState]> {
        Cow::Borrowed(&self.broadcasts)
    }

    fn commands(&self) -> &[Vec3] {
        &self.commands
    }

    fn observe_truth(&mut self, world: &World) {
        self.positions = world.positions();
        self.clearances = world.clearances();
    }

    fn exchange(&mut self, inputs: TickInputs<'_>) -> Result<Exchange, TeamError> {
        let measurements = inputs.measurements;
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
