//! The receiving side of a bridge (its own thread, its own node): publishes what arrives
//! into the host's services, holds the proxies of the remote processes, admits or refuses
//! remote hosts ([`Admission`]) and watches their heartbeats.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::atomic::Ordering;
use std::time::Instant;

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use wire::{BridgeLinkWire, BridgeStatsMsg, CmdMsg, Ipc, Plain, SenseMsg, StateMsg};

use crate::admission::{Admission, RunNode};
use crate::keys::Topic;
use crate::net::{Header, Net, Presence, host_tag};
use crate::stats::Inbound;
use crate::{
    BridgeError, BridgeOptions, HEARTBEAT, HEARTBEAT_TIMEOUT, RECEIVE_QUEUE, Shared, ipc,
    zenoh_error,
};

/// A local agent's measurements and its wake-up (world elsewhere).
type SenseOut = (Publisher<Ipc, SenseMsg, ()>, Notifier<Ipc>);

type ZenohSubscriber =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// This host's ports that the bridge feeds (Zenoh → iceoryx2).
struct InPorts {
    /// World elsewhere: each local agent's measurements and its wake-up.
    senses: HashMap<usize, SenseOut>,
    /// World here: each remote agent's commands.
    cmds: HashMap<usize, Publisher<Ipc, CmdMsg, ()>>,
    world_wake: Option<Notifier<Ipc>>,
    state: Publisher<Ipc, StateMsg, ()>,
    /// Owns the ports' node (dropped after them).
    _node: Node<Ipc>,
}

fn open_in_ports(options: &BridgeOptions) -> Result<InPorts, BridgeError> {
    let run = &options.run;
    let node = run.node(&wire::NodeRole::BridgeIn(options.host.clone()))?;
    let local = |i: &usize| options.agents.contains(i);
    let mut senses = HashMap::new();
    let mut cmds = HashMap::new();
    for i in 0..options.n {
        if !options.world_here && local(&i) {
            let sense = run
                .sense(&node, i)?
                .publisher_builder()
                .create()
                .map_err(ipc(format!("sense publisher {i}")))?;
            let wake = run
                .agent_wake(&node, i)?
                .notifier_builder()
                .create()
                .map_err(ipc(format!("wake notifier {i}")))?;
            senses.insert(i, (sense, wake));
        } else if options.world_here && !local(&i) {
            let cmd = run
                .cmd(&node, i)?
                .publisher_builder()
                .create()
                .map_err(ipc(format!("cmd publisher {i}")))?;
            cmds.insert(i, cmd);
        }
    }
    let world_wake = if options.world_here {
        Some(
            run.world_wake(&node)?
                .notifier_builder()
                .create()
                .map_err(ipc("world notifier"))?,
        )
    } else {
        None
    };
    let state = run
        .states(&node)?
        .publisher_builder()
        .create()
        .map_err(ipc("state publisher"))?;
    Ok(InPorts {
        senses,
        cmds,
        world_wake,
        state,
        _node: node,
    })
}

/// Runs the receiving side until the bridge stops, a remote member goes silent, or a
/// member of the run refuses this host. Any end stops the sending side too.
pub(crate) fn receive(
    options: &BridgeOptions,
    net: &Net,
    shared: &Shared,
    subscriber: &ZenohSubscriber,
) -> Result<(), BridgeError> {
    let result = Receiver::new(options, net, shared).and_then(|mut receiver| {
        while !shared.stop.load(Ordering::Relaxed) {
            let sample = subscriber
                .recv_timeout(HEARTBEAT)
                .map_err(zenoh_error("receive"))?;
            if let Some(sample) = sample {
                receiver.take(&sample)?;
            }
            if receiver.a_member_went_silent() {
                return Ok(());
            }
            receiver.share_stats()?;
        }
        Ok(())
    });
    if result.is_err() {
        shared.stop.store(true, Ordering::Relaxed);
    }
    result
}

/// Messages from the network dropped before they reach a local process: of the wrong
/// size, with counts beyond their arrays ([`wire::Malformed`]), a state whose sender id is
/// not its topic's, or a message not from the host admitted to hold its process.
#[derive(Debug, Default)]
struct Dropped(u64);

impl Dropped {
    fn refuse(&mut self, topic: &Topic) {
        self.0 += 1;
        if self.0 % 1000 == 1 {
            tracing::warn!(
                %topic,
                "a message from the network left out: malformed, or not from the host that \
                 holds its process ({} so far)",
                self.0
            );
        }
    }
}

/// What the receiving side keeps.
struct Receiver<'a> {
    options: &'a BridgeOptions,
    net: &'a Net,
    shared: &'a Shared,
    ports: InPorts,
    /// Proxy nodes by remote host and process.
    proxies: BTreeMap<String, BTreeMap<RunNode, Node<Ipc>>>,
    /// When each remote bridge was last heard.
    heard: BTreeMap<String, Instant>,
    /// Per sending bridge (its header tag) what arrived, and its name once heard.
    counts: BTreeMap<u64, Inbound>,
    names: BTreeMap<u64, String>,
    /// Messages of senders not yet announced, in arrival order.
    pending: BTreeMap<u64, Vec<(Topic, Vec<u8>)>>,
    /// Senders whose announcement of their nodes was taken.
    announced_by: BTreeSet<u64>,
    admission: Admission,
    dropped: Dropped,
    last_stats: Instant,
}

impl<'a> Receiver<'a> {
    fn new(
        options: &'a BridgeOptions,
        net: &'a Net,
        shared: &'a Shared,
    ) -> Result<Self, BridgeError> {
        Ok(Self {
            options,
            net,
            shared,
            ports: open_in_ports(options)?,
            proxies: BTreeMap::new(),
            heard: BTreeMap::new(),
            counts: BTreeMap::new(),
            names: BTreeMap::new(),
            pending: BTreeMap::new(),
            announced_by: BTreeSet::new(),
            admission: Admission::new(
                options.n,
                &options.host,
                options.share(),
                options.roster.clone(),
            ),
            dropped: Dropped::default(),
            last_stats: Instant::now(),
        })
    }

    /// Takes one message from the network.
    fn take(&mut self, sample: &zenoh::sample::Sample) -> Result<(), BridgeError> {
        let key = sample.key_expr().as_str();
        let Some(topic) = Topic::parse(&self.net.prefix, key) else {
            return Ok(());
        };
        let payload = sample.payload().to_bytes();
        let Some((header, body)) = Header::split(&payload) else {
            tracing::warn!(key, "a message without its header: left out");
            return Ok(());
        };
        if header.sender == host_tag(&self.options.host) {
            return Ok(());
        }
        self.counts
            .entry(header.sender)
            .or_default()
            .receive(header.seq, header.sent_ns);
        match &topic {
            Topic::Nodes(host) | Topic::Stats(host) => {
                // A bridge speaks only for itself: its name is its header's tag.
                if *host == self.options.host || host_tag(host) != header.sender {
                    self.dropped.refuse(&topic);
                    return Ok(());
                }
                self.heard.insert(host.clone(), Instant::now());
                self.names.insert(header.sender, host.clone());
                if matches!(topic, Topic::Nodes(_)) {
                    self.take_announcement(host, header.sender, body)
                } else {
                    self.take_stats(host, body);
                    Ok(())
                }
            }
            _ if !self.announced_by.contains(&header.sender) => {
                // Sent before its host's first announcement reached this bridge (this
                // bridge subscribed in between): held until it does, then taken in order.
                let held = self.pending.entry(header.sender).or_default();
                if held.len() < RECEIVE_QUEUE {
                    held.push((topic, body.to_vec()));
                } else {
                    self.dropped.refuse(&topic);
                }
                Ok(())
            }
            _ => self.deliver(&topic, body, header.sender),
        }
    }

    /// A remote bridge's announcement of its live processes: admits what it may hold,
    /// holds their proxies, and ends this bridge if a member of the run refused it.
    fn take_announcement(
        &mut self,
        host: &str,
        sender: u64,
        body: &[u8],
    ) -> Result<(), BridgeError> {
        let Ok(presence) = serde_json::from_slice::<Presence>(body) else {
            tracing::warn!(host, "an unreadable announcement: left out");
            return Ok(());
        };
        if presence.bye {
            self.forget(host);
            return Ok(());
        }
        let admitted = self.admission.announce(host, &presence.nodes);
        self.announced_by.insert(sender);
        for refusal in &admitted.new_refusals {
            tracing::error!(
                "refused host {host}: {refusal}; its messages are left out, the run goes on"
            );
        }
        if !admitted.new_refusals.is_empty() {
            *self.shared.refusals.lock().expect("not poisoned") = self.admission.refusals();
        }
        // A member of the run that refused this host: this host's share is not the run's,
        // so this bridge ends (by name).
        if self.admission.is_member(host)
            && let Some((_, reason)) = presence
                .refused
                .iter()
                .find(|(h, _)| *h == self.options.host)
        {
            return Err(BridgeError::Refused {
                by: host.to_owned(),
                host: self.options.host.clone(),
                reason: reason.clone(),
            });
        }
        self.update_proxies(host, &admitted.nodes)?;
        if admitted.nodes.contains(&RunNode::WorldSim) {
            self.shared.world_seen.store(true, Ordering::Relaxed);
        }
        self.shared
            .remote_nodes
            .lock()
            .expect("not poisoned")
            .insert(host.to_owned(), admitted.nodes);
        for (topic, body) in self.pending.remove(&sender).unwrap_or_default() {
            self.deliver(&topic, &body, sender)?;
        }
        Ok(())
    }

    /// A member's counts of what it received, for world-sim's summary.
    fn take_stats(&mut self, host: &str, body: &[u8]) {
        if !self.admission.is_member(host) {
            return;
        }
        if let Some(stats) = BridgeStatsMsg::from_bytes(body) {
            let mut links = self.shared.links.lock().expect("not poisoned");
            for link in stats.links().iter().filter(|l| l.to_name() == host) {
                links.insert((link.from_name(), link.to_name()), *link);
            }
        }
    }

    /// A host gone: its processes released, its proxies dropped.
    fn forget(&mut self, host: &str) {
        self.admission.leave(host);
        self.shared
            .remote_nodes
            .lock()
            .expect("not poisoned")
            .remove(host);
        self.heard.remove(host);
        self.proxies.remove(host);
    }

    /// A remote bridge gone silent: forgotten if it held nothing of the run; a member's
    /// silence ends this bridge (its proxies go, as its processes would).
    fn a_member_went_silent(&mut self) -> bool {
        let silent: Vec<String> = self
            .heard
            .iter()
            .filter(|(_, at)| at.elapsed() > HEARTBEAT_TIMEOUT)
            .map(|(host, _)| host.clone())
            .collect();
        for host in silent {
            self.forget(&host);
            if self.admission.is_member(&host) {
                tracing::error!(host, "a remote bridge went silent");
                *self.shared.lost.lock().expect("not poisoned") = Some(host);
                self.shared.stop.store(true, Ordering::Relaxed);
                return true;
            }
            tracing::info!(
                host,
                "a bridge that held none of the run's processes went silent"
            );
        }
        false
    }

    /// Every [`HEARTBEAT`]: what this bridge received from each member, to the others
    /// and to world-sim.
    fn share_stats(&mut self) -> Result<(), BridgeError> {
        if self.last_stats.elapsed() < HEARTBEAT {
            return Ok(());
        }
        self.last_stats = Instant::now();
        let stats: Vec<BridgeLinkWire> = self
            .counts
            .iter()
            .filter_map(|(tag, counts)| {
                let host = self
                    .names
                    .get(tag)
                    .filter(|h| self.admission.is_member(h))?;
                Some(counts.stats(host, &self.options.host))
            })
            .collect();
        {
            let mut links = self.shared.links.lock().expect("not poisoned");
            for link in &stats {
                links.insert((link.from_name(), link.to_name()), *link);
            }
        }
        self.net.put(
            &Topic::Stats(self.options.host.clone()),
            BridgeStatsMsg::new(&stats).as_bytes(),
        )
    }

    /// Publishes a remote process's message into the local services, if it comes from
    /// the host admitted to hold that process and is well formed; else it is dropped
    /// (counted).
    fn deliver(&mut self, topic: &Topic, body: &[u8], sender: u64) -> Result<(), BridgeError> {
        let from_holder = |node: RunNode| {
            self.admission
                .holder(node)
                .is_some_and(|host| host_tag(host) == sender)
        };
        let options = self.options;
        let local_agent = |i: usize| options.agents.contains(&i);
        let ports = &self.ports;
        match *topic {
            Topic::State(i) | Topic::Sense(i) | Topic::Cmd(i) if i >= options.n => {
                self.dropped.refuse(topic);
            }
            Topic::State(i) if !local_agent(i) => {
                match StateMsg::from_payload(body, &options.codec) {
                    Ok(msg) if msg.id as usize == i && from_holder(RunNode::Agent(i)) => {
                        ports.state.send_copy(msg).map_err(ipc("send state"))?;
                    }
                    _ => self.dropped.refuse(topic),
                }
            }
            Topic::Sense(i) if local_agent(i) && !options.world_here => {
                let msg = SenseMsg::from_bytes(body)
                    .filter(|m| m.check().is_ok() && from_holder(RunNode::WorldSim));
                match (msg, ports.senses.get(&i)) {
                    (Some(msg), Some((sense, wake))) => {
                        sense.send_copy(msg).map_err(ipc("send sense"))?;
                        wake.notify().map_err(ipc("notify agent"))?;
                    }
                    (None, _) => self.dropped.refuse(topic),
                    (Some(_), None) => {}
                }
            }
            Topic::Cmd(i) if !local_agent(i) && options.world_here => {
                if !from_holder(RunNode::Agent(i)) {
                    self.dropped.refuse(topic);
                } else if let (Some(msg), Some(cmd)) =
                    (CmdMsg::from_bytes(body), ports.cmds.get(&i))
                {
                    cmd.send_copy(msg).map_err(ipc("send cmd"))?;
                    if let Some(world) = &ports.world_wake {
                        world
                            .notify_with_custom_event_id(EventId::new(i))
                            .map_err(ipc("notify world"))?;
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Holds a proxy node for every process of `host` admitted here, and drops those it
    /// no longer holds.
    fn update_proxies(
        &mut self,
        host: &str,
        admitted: &BTreeSet<RunNode>,
    ) -> Result<(), BridgeError> {
        let held = self.proxies.entry(host.to_owned()).or_default();
        held.retain(|node, _| admitted.contains(node));
        for &node in admitted {
            if let std::collections::btree_map::Entry::Vacant(slot) = held.entry(node) {
                tracing::info!(host, name = %node.name(), "remote node: holding its proxy");
                slot.insert(self.options.run.node(&node.role())?);
            }
        }
        Ok(())
    }
}
