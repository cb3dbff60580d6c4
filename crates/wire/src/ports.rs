//! Every port a process of a run opens, built in one place: world-sim's [`WorldPorts`]
//! and an agent's [`AgentPorts`].

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::run::{Ipc, Run, WireError, ipc_error};
use crate::{BridgeStatsMsg, CmdMsg, SenseMsg, StateMsg, TruthMsg};

/// World-sim's side of one agent.
pub struct AgentLinkPorts {
    pub sense: Publisher<Ipc, SenseMsg, ()>,
    pub cmd: Subscriber<Ipc, CmdMsg, ()>,
    pub wake: Notifier<Ipc>,
}

/// World-sim's ports: per agent its sense, cmd and wake; every agent's state; the world's
/// wake-up listener and the truth publisher.
pub struct WorldPorts {
    pub agents: Vec<AgentLinkPorts>,
    /// `agents/state`: every agent's broadcasts (for the recorder).
    pub states: Subscriber<Ipc, StateMsg, ()>,
    pub listener: Listener<Ipc>,
    /// The truth publisher (the recorder side takes it out: `Option::take`).
    pub truth: Option<Publisher<Ipc, TruthMsg, ()>>,
    /// `bridge/stats`: what the bridge on this host counted of a run across hosts.
    pub bridge_stats: Subscriber<Ipc, BridgeStatsMsg, ()>,
    /// Owns the ports' node; dropped last.
    pub node: Node<Ipc>,
}

impl WorldPorts {
    pub fn open(run: &Run, n: usize) -> Result<Self, WireError> {
        let node = run.node(&crate::NodeRole::WorldSim)?;
        let mut agents = Vec::with_capacity(n);
        for i in 0..n {
            agents.push(AgentLinkPorts {
                sense: run
                    .sense(&node, i)?
                    .publisher_builder()
                    .create()
                    .map_err(ipc_error(format!("sense publisher {i}")))?,
                cmd: run
                    .cmd(&node, i)?
                    .subscriber_builder()
                    .create()
                    .map_err(ipc_error(format!("cmd subscriber {i}")))?,
                wake: run
                    .agent_wake(&node, i)?
                    .notifier_builder()
                    .create()
                    .map_err(ipc_error(format!("wake notifier {i}")))?,
            });
        }
        let states = run
            .states(&node)?
            .subscriber_builder()
            .create()
            .map_err(ipc_error("state subscriber"))?;
        let listener = run
            .world_wake(&node)?
            .listener_builder()
            .create()
            .map_err(ipc_error("world listener"))?;
        let truth = run
            .truth(&node)?
            .publisher_builder()
            .create()
            .map_err(ipc_error("truth publisher"))?;
        let bridge_stats = run
            .bridge_stats(&node)?
            .subscriber_builder()
            .create()
            .map_err(ipc_error("bridge stats subscriber"))?;
        Ok(Self {
            agents,
            states,
            listener,
            truth: Some(truth),
            bridge_stats,
            node,
        })
    }
}

/// One agent's ports: its measurements, its command, its state out and the team's states
/// in, its wake-up listener and the world's wake-up notifier. Never the truth topic.
pub struct AgentPorts {
    pub id: usize,
    /// The team size n (agent ids are `0..n`).
    pub n: usize,
    pub sense: Subscriber<Ipc, SenseMsg, ()>,
    pub cmd: Publisher<Ipc, CmdMsg, ()>,
    pub state: Publisher<Ipc, StateMsg, ()>,
    /// `agents/state`: every agent's broadcasts, this one's own included (left out by id).
    pub states: Subscriber<Ipc, StateMsg, ()>,
    pub wake: Listener<Ipc>,
    pub world: Notifier<Ipc>,
    pub node: Node<Ipc>,
}

impl AgentPorts {
    pub fn open(run: &Run, id: usize, n: usize) -> Result<Self, WireError> {
        let node = run.node(&crate::NodeRole::Agent(id))?;
        let sense = run
            .sense(&node, id)?
            .subscriber_builder()
            .create()
            .map_err(ipc_error("sense subscriber"))?;
        let cmd = run
            .cmd(&node, id)?
            .publisher_builder()
            .create()
            .map_err(ipc_error("cmd publisher"))?;
        let service = run.states(&node)?;
        let state = service
            .publisher_builder()
            .create()
            .map_err(ipc_error("state publisher"))?;
        let states = service
            .subscriber_builder()
            .create()
            .map_err(ipc_error("state subscriber"))?;
        let wake = run
            .agent_wake(&node, id)?
            .listener_builder()
            .create()
            .map_err(ipc_error("wake listener"))?;
        let world = run
            .world_wake(&node)?
            .notifier_builder()
            .create()
            .map_err(ipc_error("world notifier"))?;
        Ok(Self {
            id,
            n,
            sense,
            cmd,
            state,
            states,
            wake,
            world,
            node,
        })
    }

    /// Publishes this agent's command and tells world-sim.
    pub fn send_command(&self, msg: CmdMsg) -> Result<(), WireError> {
        self.cmd.send_copy(msg).map_err(ipc_error("send cmd"))?;
        self.world
            .notify_with_custom_event_id(EventId::new(self.id))
            .map_err(ipc_error("notify world"))?;
        Ok(())
    }

    pub fn send_state(&self, msg: StateMsg) -> Result<(), WireError> {
        self.state
            .send_copy(msg)
            .map(|_| ())
            .map_err(ipc_error("send state"))
    }
}
