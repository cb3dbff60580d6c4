//! One host's share of a rigidswarm run, carried to the run's other hosts over Zenoh.
//!
//! World-sim and the agents stay unchanged, zero-copy on their own host: the bridge is
//! one more process in the host's iceoryx2 domain. It forwards what the local processes
//! publish for remote ones to Zenoh key expressions, and publishes what arrives for
//! local ones into the local services:
//!
//! | key expression                  | from the host of | iceoryx2 service (both ends) |
//! |---------------------------------|------------------|------------------------------|
//! | `rigidswarm/R/agent/<i>/sense`  | world-sim        | `agent/<i>/sense` + wake     |
//! | `rigidswarm/R/agent/<i>/cmd`    | agent i          | `agent/<i>/cmd` + world wake |
//! | `rigidswarm/R/agent/<i>/state`  | agent i          | `agents/state`               |
//! | `rigidswarm/R/bridge/<h>/nodes` | bridge `h`       | proxy nodes (liveness)       |
//! | `rigidswarm/R/bridge/<h>/stats` | bridge `h`       | `bridge/stats` → world-sim   |
//!
//! **Liveness.** World-sim knows an agent is alive by its iceoryx2 node, and an agent
//! knows world-sim by its node. Each bridge announces the live nodes of its host's share
//! every [`HEARTBEAT`] (`…/nodes`); the bridge on the other side holds a proxy node of
//! the same name for each, and drops it when the node is gone there, or when the
//! announcements stop (the remote bridge or the link died) for [`HEARTBEAT_TIMEOUT`].
//! Killing a bridge therefore looks, on every host, like the death of the remote
//! processes: world-sim ends the run (or goes on without them, `--on-agent-death
//! continue`), the agents leave.
//!
//! **Order.** One Zenoh session per bridge, reliable and blocking, one priority: what a
//! bridge puts arrives in order, and the receiving bridge publishes it locally in that
//! order from one thread. Per wake-up a bridge first takes the measurements or commands
//! due, then the states, and puts the states first: an agent publishes its state before
//! its command, and world-sim sends tick k's measurements only after every command of
//! tick k − 1, so every state of k − 1 reaches a host before the measurements (or
//! commands) that depend on it. Lockstep stays deterministic across hosts.
//!
//! **Latency and loss.** Every payload is the message's bytes behind a header: the
//! sending bridge's sequence number and its wall clock (Unix ns). The receiving bridge
//! counts gaps (lost) and the one-way latency (its clock minus the sender's: exact on one
//! machine, as good as the hosts' clock synchronisation otherwise).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};
use wire::{
    BridgeLinkWire, BridgeStatsMsg, CmdMsg, Ipc, Plain, Run, SenseMsg, StateMsg, WireError,
};
use zenoh::Wait;

pub mod admission;
pub mod tls;

use admission::{Admission, Roster, RunNode, Share};
pub use tls::TlsFiles;
use zenoh::qos::CongestionControl;
use zenoh::sample::Locality;

/// How often a bridge announces its host's live nodes.
pub const HEARTBEAT: Duration = Duration::from_millis(100);
/// A remote bridge silent this long is gone (killed, or its link broke): its proxies are
/// dropped and this bridge ends with an error.
pub const HEARTBEAT_TIMEOUT: Duration = Duration::from_millis(1500);
/// How long a bridge goes on forwarding after the run ended (the last messages out).
const LINGER: Duration = Duration::from_millis(300);
/// Most messages a bridge keeps in its receive queue before Zenoh waits for it.
const RECEIVE_QUEUE: usize = 8192;
/// Bytes of the header in front of every forwarded message: sequence number, send time,
/// sender ([`host_tag`]).
const HEADER: usize = 24;

/// A host name as a number for the header (FNV-1a): which bridge sent a message.
fn host_tag(host: &str) -> u64 {
    host.bytes().fold(0xcbf2_9ce4_8422_2325, |hash, b| {
        (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Wire(#[from] WireError),
    #[error("zenoh: {what}: {detail}")]
    Zenoh { what: String, detail: String },
    #[error(
        "lost the bridge of host {host:?}: nothing from it for {HEARTBEAT_TIMEOUT:?} (killed, or the link broke); its processes are gone from this host"
    )]
    RemoteLost { host: String },
    #[error("{0}")]
    Input(String),
    /// A member of the run refused this host (its share is held elsewhere, or it is not
    /// one of the run's hosts).
    #[error("host {by} refused this host ({host}): {reason}")]
    Refused {
        by: String,
        host: String,
        reason: String,
    },
    /// The bridge's receiving thread could not start, or panicked.
    #[error("{0}")]
    Thread(String),
}

impl BridgeError {
    pub fn is_bad_input(&self) -> bool {
        match self {
            Self::Wire(e) => e.is_bad_input(),
            Self::Input(_) => true,
            _ => false,
        }
    }
}

fn zenoh_error<E: std::fmt::Display>(what: impl Into<String>) -> impl FnOnce(E) -> BridgeError {
    let what = what.into();
    move |e| BridgeError::Zenoh {
        what,
        detail: e.to_string(),
    }
}

fn ipc<E: std::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> BridgeError {
    let what = what.into();
    move |e| {
        BridgeError::Wire(WireError::Ipc {
            what,
            detail: format!("{e:?}"),
        })
    }
}

/// How this bridge reaches the others.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// Wait for the other bridges on a Zenoh endpoint (e.g. `tcp/0.0.0.0:7447`).
    Listen(String),
    /// Connect to another bridge's endpoint (retried until it is up).
    Connect(String),
}

/// What one bridge serves.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    /// The run in this host's iceoryx2 domain, sized for the whole team.
    pub run: Run,
    /// Team size.
    pub n: usize,
    /// This host's name among the run's bridges (unique per run).
    pub host: String,
    /// The agents that run on this host.
    pub agents: Vec<usize>,
    /// Whether world-sim runs on this host.
    pub world_here: bool,
    pub endpoint: Endpoint,
    /// The run's other hosts and their shares; `None` admits any host that claims what
    /// nobody holds yet.
    pub roster: Option<Roster>,
    /// TLS with mutual authentication (required by a `quic/` endpoint, which carries it).
    pub tls: Option<TlsFiles>,
}

impl BridgeOptions {
    /// This host's share of the run.
    pub fn share(&self) -> Share {
        Share {
            world: self.world_here,
            agents: self.agents.iter().copied().collect(),
        }
    }
}

/// How a bridge ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BridgeEnd {
    /// The run ended (world-sim gone, this host's agents gone).
    RunEnded,
    /// SIGINT or SIGTERM.
    Stopped,
}

/// What a bridge announces every [`HEARTBEAT`].
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Presence {
    /// Live nodes of this host's share of the run (`world-sim`, `agent-<i>`).
    nodes: Vec<String>,
    /// The bridge is leaving on purpose (the run ended, or it was stopped).
    bye: bool,
    /// What this bridge refused: (host, reason).
    #[serde(default)]
    refused: Vec<(String, String)>,
}

/// Latency histogram bins: logarithmic, [`BIN_RATIO`] apart from 1 µs up (≈ 2 % resolution;
/// the last bin holds everything beyond ~50 s), so that percentiles of a long run cost
/// nothing to keep.
const BINS: usize = 900;
const BIN_RATIO: f64 = 1.02;

/// One sender as this bridge receives it.
struct Inbound {
    next_seq: Option<u64>,
    messages: u64,
    lost: u64,
    latency_bins: Vec<u64>,
    latency_max_us: f64,
}

impl Default for Inbound {
    fn default() -> Self {
        Self {
            next_seq: None,
            messages: 0,
            lost: 0,
            latency_bins: vec![0; BINS],
            latency_max_us: 0.0,
        }
    }
}

impl Inbound {
    fn receive(&mut self, seq: u64, sent_ns: u64) {
        if let Some(expected) = self.next_seq
            && seq > expected
        {
            self.lost += seq - expected;
        }
        self.next_seq = Some(seq + 1);
        self.messages += 1;
        let latency_us = unix_ns().saturating_sub(sent_ns) as f64 / 1000.0;
        self.latency_max_us = self.latency_max_us.max(latency_us);
        let bin = if latency_us <= 1.0 {
            0
        } else {
            ((latency_us.ln() / BIN_RATIO.ln()) as usize + 1).min(BINS - 1)
        };
        self.latency_bins[bin] += 1;
    }

    /// The latency below which a share `q` of the messages came (the upper edge of the
    /// bin that holds it, capped by the largest seen).
    fn quantile_us(&self, q: f64) -> f64 {
        let total: u64 = self.latency_bins.iter().sum();
        if total == 0 {
            return 0.0;
        }
        let rank = (q * total as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (bin, &count) in self.latency_bins.iter().enumerate() {
            seen += count;
            if seen >= rank {
                return BIN_RATIO.powi(bin as i32).min(self.latency_max_us);
            }
        }
        self.latency_max_us
    }

    fn stats(&self, from: &str, to: &str) -> BridgeLinkWire {
        BridgeLinkWire {
            messages: self.messages,
            lost: self.lost,
            latency_p50_us: self.quantile_us(0.5),
            latency_p99_us: self.quantile_us(0.99),
            latency_max_us: self.latency_max_us,
            ..BridgeLinkWire::new(from, to)
        }
    }
}

fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// The Zenoh side, shared by both threads of a bridge.
struct Net {
    session: zenoh::Session,
    prefix: String,
    host: String,
    publishers: Mutex<HashMap<String, zenoh::pubsub::Publisher<'static>>>,
    seq: Mutex<u64>,
}

impl Net {
    /// Puts `body` under `rigidswarm/R/<topic>` behind the header.
    fn put(&self, topic: &str, body: &[u8]) -> Result<(), BridgeError> {
        let key = format!("{}/{topic}", self.prefix);
        let mut publishers = self.publishers.lock().expect("not poisoned");
        if !publishers.contains_key(&key) {
            let publisher = self
                .session
                .declare_publisher(key.clone())
                .congestion_control(CongestionControl::Block)
                .allowed_destination(Locality::Remote)
                .wait()
                .map_err(zenoh_error(format!("declare publisher {key}")))?;
            publishers.insert(key.clone(), publisher);
        }
        // The sequence number is taken under the publishers' lock: numbers go out in order.
        let mut seq = self.seq.lock().expect("not poisoned");
        let mut payload = Vec::with_capacity(HEADER + body.len());
        payload.extend_from_slice(&seq.to_le_bytes());
        payload.extend_from_slice(&unix_ns().to_le_bytes());
        payload.extend_from_slice(&host_tag(&self.host).to_le_bytes());
        payload.extend_from_slice(body);
        *seq += 1;
        publishers[&key]
            .put(payload)
            .wait()
            .map_err(zenoh_error(format!("put {key}")))
    }
}

/// Whether an endpoint is reachable from other machines (not a loopback address).
fn beyond_loopback(endpoint: &str) -> bool {
    let address = endpoint.split_once('/').map_or(endpoint, |(_, a)| a);
    let host = address.rsplit_once(':').map_or(address, |(h, _)| h);
    let host = host.trim_start_matches('[').trim_end_matches(']');
    !(host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback()))
}

/// Opens the Zenoh session: peer mode, TCP or QUIC (TLS 1.3, mutual authentication), no
/// multicast scouting (the endpoints are given), the low-latency transport.
fn open_session(
    endpoint: &Endpoint,
    tls: Option<&TlsFiles>,
) -> Result<zenoh::Session, BridgeError> {
    let mut config = zenoh::Config::default();
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(zenoh_error(format!("config {key} = {value}")))
    };
    set("mode", "\"peer\"".to_owned())?;
    set("scouting/multicast/enabled", "false".to_owned())?;
    // Zenoh's low-latency transport (no batching, one priority: all this bridge uses).
    // Measured on two domains of one 2-core machine, lockstep default scenario, 10 s:
    // one-way p99 0.39–0.51 ms against 0.73–1.30 ms with the default transport, p50
    // 114–123 µs against 131–159 µs.
    set("transport/unicast/lowlatency", "true".to_owned())?;
    set("transport/unicast/qos/enabled", "false".to_owned())?;
    if let Some(tls) = tls {
        let path = |p: &std::path::Path| format!("{:?}", p.display().to_string());
        set("transport/link/tls/root_ca_certificate", path(&tls.ca))?;
        set(
            "transport/link/tls/listen_certificate",
            path(&tls.certificate),
        )?;
        set("transport/link/tls/listen_private_key", path(&tls.key))?;
        set(
            "transport/link/tls/connect_certificate",
            path(&tls.certificate),
        )?;
        set("transport/link/tls/connect_private_key", path(&tls.key))?;
        // Both ends present a certificate of the run's authority.
        set("transport/link/tls/enable_mtls", "true".to_owned())?;
        set(
            "transport/link/tls/verify_name_on_connect",
            "true".to_owned(),
        )?;
    }
    match endpoint {
        Endpoint::Listen(at) => set("listen/endpoints", format!("[{at:?}]"))?,
        Endpoint::Connect(to) => {
            set("listen/endpoints", "[]".to_owned())?;
            set("connect/endpoints", format!("[{to:?}]"))?;
        }
    }
    zenoh::open(config)
        .wait()
        .map_err(zenoh_error(format!("open a session ({endpoint:?})")))
}

/// The topic of a key expression under the run's prefix.
fn topic<'a>(prefix: &str, key: &'a str) -> Option<&'a str> {
    key.strip_prefix(prefix)?.strip_prefix('/')
}

/// `agent/<i>/<what>` → `(i, what)`.
fn agent_topic(topic: &str) -> Option<(usize, &str)> {
    let rest = topic.strip_prefix("agent/")?;
    let (id, what) = rest.split_once('/')?;
    Some((id.parse().ok()?, what))
}

/// What the two threads share.
struct Shared {
    stop: Arc<AtomicBool>,
    /// Set by the receiving thread: a remote bridge went silent.
    lost: Mutex<Option<String>>,
    /// Remote hosts and the nodes they announced last.
    remote_nodes: Mutex<BTreeMap<String, BTreeSet<String>>>,
    /// World-sim was seen alive (here or on a remote host).
    world_seen: AtomicBool,
    /// Per link direction: what this host's bridge and the remote ones counted.
    links: Mutex<BTreeMap<(String, String), BridgeLinkWire>>,
    /// What the receiving side refused (host, reason), for the announcements.
    refusals: Mutex<Vec<(String, String)>>,
}

/// Refuses a host name that is not 1 to [`wire::BRIDGE_NAME_LEN`] characters of
/// `[A-Za-z0-9.-]` (it is part of key expressions, node and file names).
pub fn check_host_name(host: &str) -> Result<(), String> {
    if host.is_empty()
        || host.len() > wire::BRIDGE_NAME_LEN
        || !host
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '.')
    {
        return Err(format!(
            "use 1 to {} characters from [A-Za-z0-9.-]",
            wire::BRIDGE_NAME_LEN
        ));
    }
    Ok(())
}

/// Refuses options that cannot make a bridge: a bad host name, robots beyond the team,
/// a roster that overlaps, a `quic/` endpoint without certificates or the reverse.
pub fn check_options(options: &BridgeOptions) -> Result<(), BridgeError> {
    check_host_name(&options.host)
        .map_err(|e| BridgeError::Input(format!("--host {:?}: {e}", options.host)))?;
    if let Some(bad) = options.agents.iter().find(|&&i| i >= options.n) {
        return Err(BridgeError::Input(format!(
            "--agents {bad}: the scenario has {} robots",
            options.n
        )));
    }
    if let Some(roster) = &options.roster {
        for host in roster.hosts.keys() {
            check_host_name(host)
                .map_err(|e| BridgeError::Input(format!("--peer {host}=…: {e}")))?;
        }
        roster
            .check(&options.host, &options.share(), options.n)
            .map_err(BridgeError::Input)?;
    }
    let (flag, at) = match &options.endpoint {
        Endpoint::Listen(at) => ("--listen", at),
        Endpoint::Connect(to) => ("--connect", to),
    };
    match (at.starts_with("quic/"), options.tls.is_some()) {
        (true, false) => Err(BridgeError::Input(format!(
            "{flag} {at}: a quic/ endpoint needs --tls DIR (the run's certificates)"
        ))),
        (false, true) => Err(BridgeError::Input(format!(
            "{flag} {at}: --tls is given, so use the quic/ endpoint (quic/{})",
            at.split_once('/').map_or(at.as_str(), |(_, a)| a)
        ))),
        _ => Ok(()),
    }
}

/// Runs the bridge until the run ends, `stop` is raised, or a remote bridge is lost.
pub fn serve(options: &BridgeOptions, stop: Arc<AtomicBool>) -> Result<BridgeEnd, BridgeError> {
    check_options(options)?;
    if let Endpoint::Listen(at) = &options.endpoint
        && options.tls.is_none()
        && beyond_loopback(at)
    {
        tracing::warn!(
            "listening on {at} without TLS: any machine that reaches it can join the run and read \
             its traffic (give --tls DIR and a quic/ endpoint; docs/guide/multi-host.md)"
        );
    }
    let session = open_session(&options.endpoint, options.tls.as_ref())?;
    let net = Arc::new(Net {
        session,
        prefix: format!("rigidswarm/{}", options.run.id()),
        host: options.host.clone(),
        publishers: Mutex::new(HashMap::new()),
        seq: Mutex::new(0),
    });
    let shared = Arc::new(Shared {
        stop,
        lost: Mutex::new(None),
        remote_nodes: Mutex::new(BTreeMap::new()),
        world_seen: AtomicBool::new(false),
        links: Mutex::new(BTreeMap::new()),
        refusals: Mutex::new(Vec::new()),
    });
    let subscriber = net
        .session
        .declare_subscriber(format!("{}/**", net.prefix))
        .with(zenoh::handlers::FifoChannel::new(RECEIVE_QUEUE))
        .allowed_origin(Locality::Remote)
        .wait()
        .map_err(zenoh_error("declare the subscriber"))?;
    let inbound = {
        let options = options.clone();
        let net = net.clone();
        let shared = shared.clone();
        std::thread::Builder::new()
            .name("bridge-in".to_owned())
            .spawn(move || receive(&options, &net, &shared, &subscriber))
            .map_err(|e| BridgeError::Thread(format!("start the receiving thread: {e}")))?
    };
    let sent = send(options, &net, &shared);
    // Whatever ended the sending side ends the receiving one.
    shared.stop.store(true, Ordering::Relaxed);
    let received = inbound.join().unwrap_or_else(|_| {
        Err(BridgeError::Thread(
            "the receiving thread panicked".to_owned(),
        ))
    });
    let lost = shared.lost.lock().expect("not poisoned").take();
    if let Some(host) = lost {
        return Err(BridgeError::RemoteLost { host });
    }
    received?;
    let end = sent?;
    // Close the session: the other bridges see it leave at once.
    let net = Arc::try_unwrap(net).ok();
    if let Some(net) = net {
        drop(net.publishers);
        let _ = net.session.close().wait();
    }
    Ok(end)
}

/// A remote agent's measurements and the wake-up that announces them (world here).
type SenseIn = (usize, Subscriber<Ipc, SenseMsg, ()>, Listener<Ipc>);
/// A local agent's measurements and its wake-up (world elsewhere).
type SenseOut = (Publisher<Ipc, SenseMsg, ()>, Notifier<Ipc>);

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
    let node = run.node(&format!("bridge-{}", options.host))?;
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
fn send(options: &BridgeOptions, net: &Net, shared: &Shared) -> Result<BridgeEnd, BridgeError> {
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
    let expected: BTreeSet<String> = options
        .agents
        .iter()
        .map(|i| format!("agent-{i}"))
        .chain(options.world_here.then(|| "world-sim".to_owned()))
        .collect();
    let mut last_presence = Instant::now() - HEARTBEAT;
    let mut ended_at: Option<Instant> = None;
    let mut announced: BTreeSet<String> = BTreeSet::new();
    let forward = |announced: &BTreeSet<String>| -> Result<(), BridgeError> {
        for (_, _, wake) in &ports.senses {
            wake.try_wait(|_| {}).map_err(ipc("drain wake"))?;
        }
        ports
            .world_wake
            .try_wait(|_| {})
            .map_err(ipc("drain wake"))?;
        // Measurements and commands first, then the states published before them.
        let mut due: Vec<(String, Vec<u8>)> = Vec::new();
        for (i, sense, _) in &ports.senses {
            while let Some(sample) = sense.receive().map_err(ipc("receive sense"))? {
                if announced.contains("world-sim") {
                    due.push((format!("agent/{i}/sense"), sample.as_bytes().to_vec()));
                }
            }
        }
        for (i, cmd) in &ports.cmds {
            while let Some(sample) = cmd.receive().map_err(ipc("receive cmd"))? {
                if announced.contains(&format!("agent-{i}")) {
                    due.push((format!("agent/{i}/cmd"), sample.as_bytes().to_vec()));
                }
            }
        }
        while let Some(sample) = ports.states.receive().map_err(ipc("receive state"))? {
            let id = sample.id as usize;
            // Only this host's agents' states: the remote ones are those this bridge
            // published itself. An agent's messages go out once its node is announced,
            // so that the other side holds its proxy before its first message.
            if announced.contains(&format!("agent-{id}")) {
                net.put(&format!("agent/{id}/state"), sample.as_bytes())?;
            }
        }
        for (topic, body) in due {
            net.put(&topic, &body)?;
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
            let alive: BTreeSet<String> = wire::list_nodes(options.run.config())?
                .into_iter()
                .filter(|n| n.alive && expected.contains(&n.name))
                .map(|n| n.name)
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
            let world_alive = announced.contains("world-sim")
                || shared
                    .remote_nodes
                    .lock()
                    .expect("not poisoned")
                    .values()
                    .any(|nodes| nodes.contains("world-sim"));
            if world_alive {
                shared.world_seen.store(true, Ordering::Relaxed);
            }
            let local_agents = announced.iter().any(|n| n.starts_with("agent-"));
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
    nodes: &BTreeSet<String>,
    bye: bool,
    shared: &Shared,
) -> Result<(), BridgeError> {
    let presence = Presence {
        nodes: nodes.iter().cloned().collect(),
        bye,
        refused: shared.refusals.lock().expect("not poisoned").clone(),
    };
    let body = serde_json::to_vec(&presence).expect("serializable");
    net.put(&format!("bridge/{}/nodes", net.host), &body)
}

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
    let node = run.node(&format!("bridge-{}-in", options.host))?;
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

/// The receiving side (its own thread, its own node): publishes what arrives, holds the
/// proxies of the remote nodes, watches the remote bridges' heartbeats.
fn receive(
    options: &BridgeOptions,
    net: &Net,
    shared: &Shared,
    subscriber: &zenoh::pubsub::Subscriber<
        zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>,
    >,
) -> Result<(), BridgeError> {
    let result = receive_loop(options, net, shared, subscriber);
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
    fn refuse(&mut self, topic: &str) {
        self.0 += 1;
        if self.0 % 1000 == 1 {
            tracing::warn!(
                topic,
                "a message from the network left out: malformed, or not from the host that \
                 holds its process ({} so far)",
                self.0
            );
        }
    }
}

fn receive_loop(
    options: &BridgeOptions,
    net: &Net,
    shared: &Shared,
    subscriber: &zenoh::pubsub::Subscriber<
        zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>,
    >,
) -> Result<(), BridgeError> {
    let ports = open_in_ports(options)?;
    // Proxy nodes by remote host and node name.
    let mut proxies: BTreeMap<String, BTreeMap<String, Node<Ipc>>> = BTreeMap::new();
    let mut heard: BTreeMap<String, Instant> = BTreeMap::new();
    // Per sending bridge (its header tag) what arrived, and its name once announced.
    let mut inbound: BTreeMap<u64, Inbound> = BTreeMap::new();
    let mut names: BTreeMap<u64, String> = BTreeMap::new();
    // Messages of senders not yet announced, in arrival order.
    let mut pending: BTreeMap<u64, Vec<(String, Vec<u8>)>> = BTreeMap::new();
    // Senders whose announcement of their nodes was taken.
    let mut announced_by: BTreeSet<u64> = BTreeSet::new();
    let mut admission = Admission::new(
        options.n,
        &options.host,
        options.share(),
        options.roster.clone(),
    );
    let mut last_stats = Instant::now();
    let mut dropped = Dropped::default();
    loop {
        if shared.stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        let sample = subscriber
            .recv_timeout(HEARTBEAT)
            .map_err(zenoh_error("receive"))?;
        if let Some(sample) = sample {
            let key = sample.key_expr().as_str().to_owned();
            let payload = sample.payload().to_bytes();
            let Some(topic) = topic(&net.prefix, &key) else {
                continue;
            };
            if payload.len() < HEADER {
                tracing::warn!(key, "a message without its header: left out");
                continue;
            }
            let seq = u64::from_le_bytes(payload[0..8].try_into().expect("8 bytes"));
            let sent_ns = u64::from_le_bytes(payload[8..16].try_into().expect("8 bytes"));
            let sender = u64::from_le_bytes(payload[16..24].try_into().expect("8 bytes"));
            if sender == host_tag(&options.host) {
                continue;
            }
            inbound.entry(sender).or_default().receive(seq, sent_ns);
            let body = &payload[HEADER..];
            if let Some(rest) = topic.strip_prefix("bridge/") {
                let Some((host, what)) = rest.split_once('/') else {
                    continue;
                };
                // A bridge speaks only for itself: its name is its header's tag.
                if host == options.host || host_tag(host) != sender {
                    dropped.refuse(topic);
                    continue;
                }
                heard.insert(host.to_owned(), Instant::now());
                names.insert(sender, host.to_owned());
                match what {
                    "nodes" => {
                        let Ok(presence) = serde_json::from_slice::<Presence>(body) else {
                            tracing::warn!(host, "an unreadable announcement: left out");
                            continue;
                        };
                        if presence.bye {
                            admission.leave(host);
                            shared
                                .remote_nodes
                                .lock()
                                .expect("not poisoned")
                                .remove(host);
                            heard.remove(host);
                            proxies.remove(host);
                            continue;
                        }
                        let admitted = admission.announce(host, &presence.nodes);
                        announced_by.insert(sender);
                        for refusal in &admitted.new_refusals {
                            tracing::error!(
                                "refused host {host}: {refusal}; its messages are left out, the run goes on"
                            );
                        }
                        if !admitted.new_refusals.is_empty() {
                            *shared.refusals.lock().expect("not poisoned") = admission.refusals();
                        }
                        // A member of the run that refused this host: this host's share
                        // is not the run's, so this bridge ends (by name).
                        if admission.is_member(host)
                            && let Some((_, reason)) =
                                presence.refused.iter().find(|(h, _)| *h == options.host)
                        {
                            shared.stop.store(true, Ordering::Relaxed);
                            return Err(BridgeError::Refused {
                                by: host.to_owned(),
                                host: options.host.clone(),
                                reason: reason.clone(),
                            });
                        }
                        let admitted: BTreeSet<String> =
                            admitted.nodes.iter().map(|node| node.name()).collect();
                        update_proxies(options, &mut proxies, host, &admitted)?;
                        if admitted.contains("world-sim") {
                            shared.world_seen.store(true, Ordering::Relaxed);
                        }
                        shared
                            .remote_nodes
                            .lock()
                            .expect("not poisoned")
                            .insert(host.to_owned(), admitted);
                        for (topic, body) in pending.remove(&sender).unwrap_or_default() {
                            deliver(
                                options,
                                &ports,
                                &admission,
                                &mut dropped,
                                &topic,
                                &body,
                                sender,
                            )?;
                        }
                    }
                    "stats" if admission.is_member(host) => {
                        if let Some(stats) = BridgeStatsMsg::from_bytes(body) {
                            let mut links = shared.links.lock().expect("not poisoned");
                            for link in stats.links().iter().filter(|l| l.to_name() == host) {
                                links.insert((link.from_name(), link.to_name()), *link);
                            }
                        }
                    }
                    _ => {}
                }
                continue;
            }
            if !announced_by.contains(&sender) {
                // Sent before its host's first announcement reached this bridge (this
                // bridge subscribed in between): held until it does, then taken in order.
                let held = pending.entry(sender).or_default();
                if held.len() < RECEIVE_QUEUE {
                    held.push((topic.to_owned(), body.to_vec()));
                } else {
                    dropped.refuse(topic);
                }
                continue;
            }
            deliver(
                options,
                &ports,
                &admission,
                &mut dropped,
                topic,
                body,
                sender,
            )?;
        }
        // A remote bridge gone silent: its proxies go, and this bridge ends if the run
        // depended on it; one that never held an admitted node is forgotten.
        let silent: Vec<String> = heard
            .iter()
            .filter(|(_, at)| at.elapsed() > HEARTBEAT_TIMEOUT)
            .map(|(host, _)| host.clone())
            .collect();
        let (silent, bystanders): (Vec<String>, Vec<String>) = silent
            .into_iter()
            .partition(|host| admission.is_member(host));
        for host in bystanders {
            tracing::info!(
                host,
                "a bridge that held none of the run's processes went silent"
            );
            heard.remove(&host);
            proxies.remove(&host);
            admission.leave(&host);
        }
        if let Some(host) = silent.into_iter().next() {
            proxies.remove(&host);
            shared
                .remote_nodes
                .lock()
                .expect("not poisoned")
                .remove(&host);
            tracing::error!(host, "a remote bridge went silent");
            *shared.lost.lock().expect("not poisoned") = Some(host);
            shared.stop.store(true, Ordering::Relaxed);
            return Ok(());
        }
        if last_stats.elapsed() >= HEARTBEAT {
            last_stats = Instant::now();
            let stats: Vec<BridgeLinkWire> = inbound
                .iter()
                .filter_map(|(tag, counts)| {
                    let host = names.get(tag).filter(|h| admission.is_member(h))?;
                    Some(counts.stats(host, &options.host))
                })
                .collect();
            {
                let mut links = shared.links.lock().expect("not poisoned");
                for link in &stats {
                    links.insert((link.from_name(), link.to_name()), *link);
                }
            }
            net.put(
                &format!("bridge/{}/stats", options.host),
                BridgeStatsMsg::new(&stats).as_bytes(),
            )?;
        }
    }
}

/// Publishes a remote process's message into the local services, if it comes from the
/// host admitted to hold that process and is well formed; else it is dropped (counted).
fn deliver(
    options: &BridgeOptions,
    ports: &InPorts,
    admission: &Admission,
    dropped: &mut Dropped,
    topic: &str,
    body: &[u8],
    sender: u64,
) -> Result<(), BridgeError> {
    let from_holder = |node: RunNode| {
        admission
            .holder(node)
            .is_some_and(|host| host_tag(host) == sender)
    };
    let local_agent = |i: usize| options.agents.contains(&i);
    let Some((i, what)) = agent_topic(topic) else {
        return Ok(());
    };
    if i >= options.n {
        dropped.refuse(topic);
        return Ok(());
    }
    match what {
        "state" if !local_agent(i) => match StateMsg::from_bytes(body).map(|m| (m.check(), m)) {
            Some((Ok(()), msg)) if msg.id as usize == i && from_holder(RunNode::Agent(i)) => {
                ports.state.send_copy(msg).map_err(ipc("send state"))?;
            }
            _ => dropped.refuse(topic),
        },
        "sense" if local_agent(i) && !options.world_here => {
            let msg = SenseMsg::from_bytes(body)
                .filter(|m| m.check().is_ok() && from_holder(RunNode::WorldSim));
            if msg.is_none() {
                dropped.refuse(topic);
            }
            if let (Some(msg), Some((sense, wake))) = (msg, ports.senses.get(&i)) {
                sense.send_copy(msg).map_err(ipc("send sense"))?;
                wake.notify().map_err(ipc("notify agent"))?;
            }
        }
        "cmd" if !local_agent(i) && options.world_here => {
            if !from_holder(RunNode::Agent(i)) {
                dropped.refuse(topic);
                return Ok(());
            }
            if let (Some(msg), Some(cmd)) = (CmdMsg::from_bytes(body), ports.cmds.get(&i)) {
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

/// Holds a proxy node for every node a remote host announced (and none for a node of
/// the same name that is this host's own), and drops those it no longer announces.
fn update_proxies(
    options: &BridgeOptions,
    proxies: &mut BTreeMap<String, BTreeMap<String, Node<Ipc>>>,
    host: &str,
    announced: &BTreeSet<String>,
) -> Result<(), BridgeError> {
    let held = proxies.entry(host.to_owned()).or_default();
    held.retain(|name, _| announced.contains(name));
    for name in announced {
        let own = (name == "world-sim" && options.world_here)
            || name
                .strip_prefix("agent-")
                .and_then(|i| i.parse::<usize>().ok())
                .is_some_and(|i| options.agents.contains(&i));
        if !own && !held.contains_key(name) {
            tracing::info!(host, name, "remote node: holding its proxy");
            held.insert(name.clone(), options.run.node(name)?);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Percentiles from the histogram against the sorted latencies, within a bin.
    #[test]
    fn latency_quantiles_match_the_sorted_samples_within_a_bin() {
        let mut inbound = Inbound::default();
        let mut samples: Vec<f64> = (0..5000)
            .map(|k| 20.0 + (k * 37 % 4999) as f64 * 0.7)
            .collect();
        for &us in &samples {
            // Pretend the message was sent `us` ago.
            inbound.receive(inbound.messages, unix_ns() - (us * 1000.0) as u64);
        }
        samples.sort_by(f64::total_cmp);
        for q in [0.5, 0.99] {
            let exact = samples[(q * samples.len() as f64).ceil() as usize - 1];
            let got = inbound.quantile_us(q);
            // Up to one bin above (the clock moved on meanwhile: a few µs).
            assert!(
                got >= exact * 0.999 && got <= exact * BIN_RATIO * BIN_RATIO + 5.0,
                "q {q}: {got} vs {exact}"
            );
        }
    }

    #[test]
    fn inbound_counts_gaps_as_lost() {
        let mut inbound = Inbound::default();
        for seq in [0, 1, 2, 5, 6, 9] {
            inbound.receive(seq, unix_ns());
        }
        let stats = inbound.stats("a", "b");
        assert_eq!(stats.messages, 6);
        assert_eq!(stats.lost, 4);
        assert!(stats.latency_max_us >= stats.latency_p50_us);
    }

    #[test]
    fn topics_parse() {
        assert_eq!(
            topic("rigidswarm/R", "rigidswarm/R/agent/3/cmd"),
            Some("agent/3/cmd")
        );
        assert_eq!(topic("rigidswarm/R", "rigidswarm/S/agent/3/cmd"), None);
        assert_eq!(agent_topic("agent/12/state"), Some((12, "state")));
        assert_eq!(agent_topic("agent/x/state"), None);
        assert_eq!(agent_topic("bridge/a/nodes"), None);
    }
}
