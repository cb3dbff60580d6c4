//! The sending side of a bridge (its main thread): waits on the host's wake-ups, forwards
//! what the local processes publish for remote ones, announces the host's live processes.

use std::collections::BTreeSet;
use std::sync::atomic::Ordering;
use std::time::Instant;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use wire::{BridgeLinkWire, BridgeStatsMsg, CmdMsg, Ipc, Plain, SenseMsg, StateMsg};

use crate::admission::RunNode;
use crate::keys::Topic;
use crate::net::{Net, Presence};
use crate::{BridgeEnd, BridgeError, BridgeOptions, HEARTBEAT, LINGER, Shared, ipc};

/// A remote agent's measurements and the wake-up that announces them (world here).
type SenseIn = (usize, Subscriber<Ipc, SenseMsg, ()>, Listener<Ipc>);

/// This host's ports that feed the bridge (iceoryx2 → Zenoh).
struct OutPorts {
    /// World here: each remote agent's measurements and the wake-up that announces them.
    senses: Vec<SenseIn>,
    /// World elsewhere: each local agent's commands.
    cmds: Vec<(usize, Subscriber<Ipc, CmdMsg, ()>)>,
    /// The agents' wake-ups of world-sim (a command is out): the local agents' states
    /// and commands are forwarded at once.
    world_wake: Listener<Ipc>,
    states: Subscriber<Ipc, StateMsg, ()>,
    /// World here: the bridge statistics for world-sim's summary.
    stats: Option<Publisher<Ipc, BridgeStatsMsg, ()>>,
    /// Owns the ports' node (dropped after them).
    _node: Node<Ipc>,
}

fn open_out_ports(options: &BridgeOptions) -> Result<OutPorts, BridgeError> {
    let run = &options.run;
    let node = run.node(&wire::NodeRole::Bridge(options.host.clone()))?;
    let local = |i: &usize| options.agents.contains(i);
    let mut senses = Vec::new();
    let mut cmds = Vec::new();
    for i in 0..options.n {
        if options.world_here && !local(&i) {
            let sense = run
                .sense(&node, i)?
                .subscriber_builder()
                .create()
                .map_err(ipc(format!("sense subscriber {i}")))?;
            let wake = run
                .agent_wake(&node, i)?
                .listener_builder()
                .create()
                .map_err(ipc(format!("wake listener {i}")))?;
            senses.push((i, sense, wake));
        } else if !options.world_here && local(&i) {
            let cmd = run
                .cmd(&node, i)?
                .subscriber_builder()
                .create()
                .map_err(ipc(format!("cmd subscriber {i}")))?;
            cmds.push((i, cmd));
        }
    }
    let world_wake = run
        .world_wake(&node)?
        .listener_builder()
        .create()
        .map_err(ipc("world wake listener"))?;
    let states = run
        .states(&node)?
        .subscriber_builder()
        .create()
        .map_err(ipc("state subscriber"))?;
    let stats = if options.world_here {
        Some(
            run.bridge_stats(&node)?
                .publisher_builder()
                .create()
                .map_err(ipc("bridge stats publisher"))?,
        )
    } else {
        None
    };
    Ok(OutPorts {
        senses,
        cmds,
        world_wake,
        states,
        stats,
        _node: node,
    })
}

/// The sending side (this thread): waits on the local wake-ups, forwards, announces.
pub(crate) fn send(
    options: &BridgeOptions,
    net: &Net,
    shared: &Shared,
) -> Result<BridgeEnd, BridgeError> {
    let ports = open_out_ports(options)?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(ipc("waitset"))?;
    let mut guards = Vec::new();
    for (_, _, wake) in &ports.senses {
        guards.push(waitset.attach_notification(wake).map_err(ipc("attach"))?);
    }
    guards.push(
        waitset
            .attach_notification(&ports.world_wake)
            .map_err(ipc("attach"))?,
    );
    let expected: BTreeSet<RunNode> = options.share().nodes();
    let mut last_presence = Instant::now() - HEARTBEAT;
    let mut ended_at: Option<Instant> = None;
    let mut announced: BTreeSet<RunNode> = BTreeSet::new();
    let forward = |announced: &BTreeSet<RunNode>| -> Result<(), BridgeError> {
        for (_, _, wake) in &ports.senses {
            wake.try_wait(|_| {}).map_err(ipc("drain wake"))?;
        }
        ports
            .world_wake
            .try_wait(|_| {})
            .map_err(ipc("drain wake"))?;
        // Measurements and commands first, then the states published before them.
        let mut due: Vec<(Topic, Vec<u8>)> = Vec::new();
        for (i, sense, _) in &ports.senses {
            while let Some(sample) = sense.receive().map_err(ipc("receive sense"))? {
                if announced.contains(&RunNode::WorldSim) {
                    due.push((Topic::Sense(*i), sample.as_bytes().to_vec()));
                }
            }
        }
        for (i, cmd) in &ports.cmds {
            while let Some(sample) = cmd.receive().map_err(ipc("receive cmd"))? {
                if announced.contains(&RunNode::Agent(*i)) {
                    due.push((Topic::Cmd(*i), sample.as_bytes().to_vec()));
                }
            }
        }
        while let Some(sample) = ports.states.receive().map_err(ipc("receive state"))? {
            let id = sample.id as usize;
            // Only this host's agents' states: the remote ones are those this bridge
            // published itself. An agent's messages go out once its node is announced,
            // so that the other side holds its proxy before its first message.
            if announced.contains(&RunNode::Agent(id)) {
                net.put(&Topic::State(id), sample.compact_bytes())?;
            }
        }
        for (topic, body) in &due {
            net.put(topic, body)?;
        }
        Ok(())
    };
    loop {
        if shared.stop.load(Ordering::Relaxed) {
            let _ = announce(net, &BTreeSet::new(), true, shared);
            return Ok(ended_at.map_or(BridgeEnd::Stopped, |_| BridgeEnd::RunEnded));
        }
        if last_presence.elapsed() >= HEARTBEAT {
            last_presence = Instant::now();
            let alive: BTreeSet<RunNode> = wire::list_nodes(options.run.config())?
                .into_iter()
                .filter(|n| n.alive)
                .filter_map(|n| RunNode::parse(&n.name, options.n))
                .filter(|node| expected.contains(node))
                .collect();
            // Announced before the first message of a new node goes out; a node gone
            // is announced after its last one.
            forward(&announced)?;
            announced = alive;
            announce(net, &announced, false, shared)?;
            if let Some(stats) = &ports.stats {
                let links = shared.links.lock().expect("not poisoned");
                let links: Vec<BridgeLinkWire> = links.values().copied().collect();
                let _ = stats.send_copy(BridgeStatsMsg::new(&links));
            }
            let world_alive = announced.contains(&RunNode::WorldSim)
                || shared
                    .remote_nodes
                    .lock()
                    .expect("not poisoned")
                    .values()
                    .any(|nodes| nodes.contains(&RunNode::WorldSim));
            if world_alive {
                shared.world_seen.store(true, Ordering::Relaxed);
            }
            let local_agents = announced.iter().any(|n| matches!(n, RunNode::Agent(_)));
            let over = shared.world_seen.load(Ordering::Relaxed) && !world_alive && !local_agents;
            match ended_at {
                None if over => ended_at = Some(Instant::now()),
                Some(at) if at.elapsed() >= LINGER => {
                    forward(&announced)?;
                    announce(net, &announced, true, shared)?;
                    return Ok(BridgeEnd::RunEnded);
                }
                Some(_) if !over => ended_at = None,
                _ => {}
            }
        }
        waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, HEARTBEAT)
            .map_err(ipc("wait"))?;
        forward(&announced)?;
    }
}

fn announce(
    net: &Net,
    nodes: &BTreeSet<RunNode>,
    bye: bool,
    shared: &Shared,
) -> Result<(), BridgeError> {
    let presence = Presence {
        nodes: nodes.iter().map(|node| node.name()).collect(),
        bye,
        refused: shared.refusals.lock().expect("not poisoned").clone(),
    };
    let body = serde_json::to_vec(&presence).expect("serializable");
    net.put(&Topic::Nodes(net.host.clone()), &body)
}
