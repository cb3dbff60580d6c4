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
//!
//! **Who may join.** A remote host's processes are admitted by [`admission`]; what is not
//! admitted is dropped, and only a member's silence ends the run. [`tls`] makes the
//! certificates for QUIC with mutual authentication.
//!
//! The modules: `keys` (the key expressions), `net` (session, header, announcement),
//! `outbound` (the sending thread), `inbound` (the receiving thread), `stats` (the
//! per-sender counts).

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use wire::{BridgeLinkWire, Run, WireError};
use zenoh::Wait;
use zenoh::sample::Locality;

pub mod admission;
mod inbound;
mod keys;
mod net;
mod outbound;
mod stats;
pub mod tls;

use admission::{Roster, RunNode, Share};
use net::Net;
pub use tls::TlsFiles;

/// How often a bridge announces its host's live nodes.
pub const HEARTBEAT: Duration = Duration::from_millis(100);
/// A remote bridge silent this long is gone (killed, or its link broke): its proxies are
/// dropped and this bridge ends with an error.
pub const HEARTBEAT_TIMEOUT: Duration = Duration::from_millis(1500);
/// How long a bridge goes on forwarding after the run ended (the last messages out).
pub(crate) const LINGER: Duration = Duration::from_millis(300);
/// Most messages a bridge keeps in its receive queue before Zenoh waits for it.
pub(crate) const RECEIVE_QUEUE: usize = 8192;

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

pub(crate) fn zenoh_error<E: std::fmt::Display>(
    what: impl Into<String>,
) -> impl FnOnce(E) -> BridgeError {
    let what = what.into();
    move |e| BridgeError::Zenoh {
        what,
        detail: e.to_string(),
    }
}

pub(crate) fn ipc<E: std::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> BridgeError {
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
    /// How the run's states go on the wire: the bridge carries their compact payload and
    /// refuses one that does not decode.
    pub codec: wire::StateCodec,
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

/// What the two threads share.
pub(crate) struct Shared {
    pub stop: Arc<AtomicBool>,
    /// Set by the receiving thread: a remote bridge went silent.
    pub lost: Mutex<Option<String>>,
    /// Remote hosts and the nodes they announced last.
    pub remote_nodes: Mutex<BTreeMap<String, BTreeSet<RunNode>>>,
    /// World-sim was seen alive (here or on a remote host).
    pub world_seen: AtomicBool,
    /// Per link direction: what this host's bridge and the remote ones counted.
    pub links: Mutex<BTreeMap<(String, String), BridgeLinkWire>>,
    /// What the receiving side refused (host, reason), for the announcements.
    pub refusals: Mutex<Vec<(String, String)>>,
}

/// Refuses a host name that is not 1 to [`wire::BRIDGE_NAME_LEN`] characters of
/// `[A-Za-z0-9.-]` (it is part of key expressions, node and file names).
pub fn check_host_name(host: &str) -> Result<(), String> {
    if host.is_empty()
        || host.len() > wire::BRIDGE_NAME_LEN
        || !host
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '.')
        || host.ends_with(wire::BRIDGE_IN_SUFFIX)
    {
        return Err(format!(
            "use 1 to {} characters from [A-Za-z0-9.-], not ending in {:?} (the suffix of the \
             bridge's receiving node)",
            wire::BRIDGE_NAME_LEN,
            wire::BRIDGE_IN_SUFFIX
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
        && net::beyond_loopback(at)
    {
        tracing::warn!(
            "listening on {at} without TLS: any machine that reaches it can join the run and read \
             its traffic (give --tls DIR and a quic/ endpoint; docs/guide/multi-host.md)"
        );
    }
    let session = net::open_session(&options.endpoint, options.tls.as_ref())?;
    let net = Arc::new(Net::new(
        session,
        keys::run_prefix(options.run.id()),
        options.host.clone(),
    ));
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
        .declare_subscriber(keys::every_topic(&net.prefix))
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
            .spawn(move || inbound::receive(&options, &net, &shared, &subscriber))
            .map_err(|e| BridgeError::Thread(format!("start the receiving thread: {e}")))?
    };
    let sent = outbound::send(options, &net, &shared);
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
