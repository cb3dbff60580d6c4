use std::path::PathBuf;

use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::{BridgeStatsMsg, CmdMsg, SenseMsg, StateMsg, TruthMsg};
use messages::MAX_TEAM;

/// The iceoryx2 configuration every process of a run uses, shipped with the project
/// (so no process looks for one on the machine and warns when there is none). Each run
/// sets its own `global.prefix` on top of it.
pub const ICEORYX2_CONFIG: &str = include_str!("../../../configs/iceoryx2.toml");

/// Prefix of every shared-memory and file resource of a run: `rsw_<run id>_`.
pub const PREFIX_BASE: &str = "rsw_";

/// Longest run id (the prefix must stay a short file name).
pub const MAX_RUN_ID_LEN: usize = 40;

/// Longest iceoryx2 domain name ([`Run::in_domain`]).
pub const MAX_DOMAIN_LEN: usize = 16;

/// Separates a run id from its domain in a run's key and prefix (`rsw_<id>.<domain>_`);
/// never part of a run id, so the two cannot be confused.
pub const DOMAIN_SEPARATOR: char = '.';

#[derive(Debug, thiserror::Error)]
pub enum WireError {
    #[error("run id {0:?}: use 1 to {MAX_RUN_ID_LEN} characters from [A-Za-z0-9-]")]
    RunId(String),
    #[error("domain {0:?}: use 1 to {MAX_DOMAIN_LEN} characters from [A-Za-z0-9-]")]
    Domain(String),
    #[error("{agents} agents: this runtime supports at most {MAX_TEAM}")]
    TooManyAgents { agents: usize },
    #[error("iceoryx2: {what}: {detail}")]
    Ipc { what: String, detail: String },
    #[error("refused by world-sim: {}", match .0 {
        crate::End::ConfigMismatch => "this agent's resolved config differs from the run's (start every process with the run directory's config.toml)",
        crate::End::ModeMismatch => "this agent's --mode differs from world-sim's",
        crate::End::RunEnded => "the run ended",
    })]
    Refused(crate::End),
    #[error("--rate-hz {0}: must be a positive number")]
    Rate(f64),
    #[error(
        "world-sim is gone (its process, or the bridge that carried it from another host, ended without ending the run)"
    )]
    WorldGone,
    #[error(
        "world-sim did not start the run within {timeout:?} (--startup-timeout): is it running, on this host or behind a bridge to the host it runs on?"
    )]
    WorldNeverStarted { timeout: std::time::Duration },
    #[error(
        "run id {run:?} is in use: {node} is running (pid {pid}); choose another --run-id, or end that run first"
    )]
    InUse { run: String, node: String, pid: i32 },
    /// World-sim's boot: an agent disagrees with the run (its config or its mode).
    #[error("{0}")]
    AgentRefused(String),
    /// World-sim's boot: the agents did not all boot, or a bridge they need is gone.
    #[error("{0}")]
    Boot(String),
}

impl WireError {
    /// Whether the error is the user's input (a bad run id, team size, rate, or a
    /// refused handshake) rather than an IPC failure: exit status 2, not 1.
    pub fn is_bad_input(&self) -> bool {
        !matches!(
            self,
            Self::Ipc { .. } | Self::WorldGone | Self::WorldNeverStarted { .. } | Self::Boot(_)
        )
    }
}

/// Maps an iceoryx2 error to [`WireError::Ipc`], saying what failed.
pub fn ipc_error<E: core::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> WireError {
    let what = what.into();
    move |e| WireError::Ipc {
        what,
        detail: format!("{e:?}"),
    }
}

pub type Ipc = ipc::Service;
pub type PubSub<T> = publish_subscribe::PortFactory<Ipc, T, ()>;
pub type Event = event::PortFactory<Ipc>;

/// Sizes of a publish-subscribe service: subscribers, nodes (room is left for a recorder
/// or an inspecting tool), and each subscriber's buffer in samples.
#[derive(Debug, Clone, Copy)]
struct PubSubQos {
    publishers: usize,
    subscribers: usize,
    nodes: usize,
    buffer: usize,
}

/// One run: its id, its iceoryx2 configuration (with the run's prefix) and the QoS of its
/// services, sized from the team.
#[derive(Debug, Clone)]
pub struct Run {
    id: String,
    /// The iceoryx2 domain of this host's processes of the run (`None`: the default one).
    /// Processes in different domains never see each other's shared memory, as on two
    /// hosts; `swarm bridge` joins them.
    domain: Option<String>,
    agents: usize,
    config: Config,
}

/// A unique run id for a launch: process id and wall-clock milliseconds.
pub fn default_run_id() -> String {
    let millis = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis());
    format!("{}-{}", std::process::id(), millis % 1_000_000_000)
}

/// The shipped configuration with `prefix` as `global.prefix`.
pub fn config_with_prefix(prefix: &str) -> Result<Config, WireError> {
    let mut config: Config =
        toml::from_str(ICEORYX2_CONFIG).map_err(ipc_error("configs/iceoryx2.toml"))?;
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(ipc_error(format!("prefix {prefix}")))?;
    Ok(config)
}

fn valid_name(name: &str, max_len: usize) -> bool {
    !name.is_empty()
        && name.len() <= max_len
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
}

impl Run {
    /// Run `id` in the default domain.
    pub fn new(id: &str, agents: usize) -> Result<Self, WireError> {
        Self::in_domain(id, None, agents)
    }

    /// Run `id` in iceoryx2 domain `domain` (`None`: the default one).
    pub fn in_domain(id: &str, domain: Option<&str>, agents: usize) -> Result<Self, WireError> {
        if !valid_name(id, MAX_RUN_ID_LEN) {
            return Err(WireError::RunId(id.to_owned()));
        }
        if let Some(domain) = domain.filter(|d| !valid_name(d, MAX_DOMAIN_LEN)) {
            return Err(WireError::Domain(domain.to_owned()));
        }
        if agents > MAX_TEAM {
            return Err(WireError::TooManyAgents { agents });
        }
        let mut run = Self {
            id: id.to_owned(),
            domain: domain.map(str::to_owned),
            agents,
            config: Config::default(),
        };
        run.config = config_with_prefix(&run.prefix())?;
        Ok(run)
    }

    /// The run of a [`Run::key`] (`<id>` or `<id>.<domain>`).
    pub fn from_key(key: &str, agents: usize) -> Result<Self, WireError> {
        match key.split_once(DOMAIN_SEPARATOR) {
            Some((id, domain)) => Self::in_domain(id, Some(domain), agents),
            None => Self::new(key, agents),
        }
    }

    pub fn id(&self) -> &str {
        &self.id
    }

    pub fn domain(&self) -> Option<&str> {
        self.domain.as_deref()
    }

    /// The run id and, if any, its domain: `<id>` or `<id>.<domain>` (what
    /// [`cleanup`] takes).
    pub fn key(&self) -> String {
        match &self.domain {
            Some(domain) => format!("{}{DOMAIN_SEPARATOR}{domain}", self.id),
            None => self.id.clone(),
        }
    }

    pub fn prefix(&self) -> String {
        format!("{PREFIX_BASE}{}_", self.key())
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// A node of this run. Signal handling is left to the process (it flushes its logs).
    /// Then no file of the run is writable by other users ([`restrict_run_files`]).
    pub fn node(&self, role: &crate::NodeRole) -> Result<Node<Ipc>, WireError> {
        let name = role.to_string();
        let node_name = NodeName::new(&name).map_err(ipc_error(format!("node name {name}")))?;
        let node = NodeBuilder::new()
            .config(&self.config)
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(ipc_error(format!("create node {name}")))?;
        restrict_run_files(&self.config, &self.prefix())?;
        Ok(node)
    }

    fn name(&self, topic: &str) -> Result<ServiceName, WireError> {
        let full = format!("rigidswarm/{}/{topic}", self.id);
        ServiceName::new(&full).map_err(ipc_error(format!("service name {full}")))
    }

    // QoS, in one place. Every process opens every service with these numbers; a
    // mismatch would make iceoryx2 refuse to open the service. "+ 2" leaves room for a
    // recorder or an inspecting tool.

    /// A publish-subscribe service of this run.
    fn pubsub<T: core::fmt::Debug + ZeroCopySend>(
        &self,
        node: &Node<Ipc>,
        topic: &str,
        qos: PubSubQos,
    ) -> Result<PubSub<T>, WireError> {
        node.service_builder(&self.name(topic)?)
            .publish_subscribe::<T>()
            .max_publishers(qos.publishers)
            .max_subscribers(qos.subscribers)
            .max_nodes(qos.nodes)
            .subscriber_max_buffer_size(qos.buffer)
            .history_size(0)
            .open_or_create()
            .map_err(ipc_error(topic))
    }

    /// `agent/<i>/sense`: world-sim → agent i.
    pub fn sense(&self, node: &Node<Ipc>, agent: usize) -> Result<PubSub<SenseMsg>, WireError> {
        self.pubsub(
            node,
            &format!("agent/{agent}/sense"),
            PubSubQos {
                publishers: 1,
                subscribers: 2,
                nodes: 4,
                buffer: 4,
            },
        )
    }

    /// `agents/state`: every agent publishes its state here and reads its sensed
    /// neighbours' from it (a message names its sender); world-sim reads all. One
    /// service with n publishers and n + 1 subscribers instead of a service per agent
    /// that every other agent subscribes to (n services, n² subscriber ports). Room for
    /// two more of each: a restarted agent's new process, a recorder or an inspecting
    /// tool. A buffer of several ticks per publisher: a fast neighbour may publish tick
    /// k before a slow one reads tick k − 1.
    pub fn states(&self, node: &Node<Ipc>) -> Result<PubSub<StateMsg>, WireError> {
        let qos = PubSubQos {
            publishers: self.agents + 2,
            subscribers: self.agents + 3,
            nodes: self.agents + 3,
            buffer: 8,
        };
        self.pubsub(node, "agents/state", qos)
    }

    /// `agent/<i>/cmd`: agent i → world-sim.
    pub fn cmd(&self, node: &Node<Ipc>, agent: usize) -> Result<PubSub<CmdMsg>, WireError> {
        self.pubsub(
            node,
            &format!("agent/{agent}/cmd"),
            PubSubQos {
                publishers: 1,
                subscribers: 2,
                nodes: 4,
                buffer: 8,
            },
        )
    }

    /// `world/truth`: world-sim → recorders. Agents never open it.
    pub fn truth(&self, node: &Node<Ipc>) -> Result<PubSub<TruthMsg>, WireError> {
        self.pubsub(
            node,
            "world/truth",
            PubSubQos {
                publishers: 1,
                subscribers: 2,
                nodes: 4,
                buffer: 4,
            },
        )
    }

    /// `bridge/stats`: the bridge on world-sim's host → world-sim (`summary.json`).
    pub fn bridge_stats(&self, node: &Node<Ipc>) -> Result<PubSub<BridgeStatsMsg>, WireError> {
        self.pubsub(
            node,
            "bridge/stats",
            PubSubQos {
                publishers: 2,
                subscribers: 2,
                nodes: 4,
                buffer: 2,
            },
        )
    }

    /// `agent/<i>/wake`: world-sim tells agent i that its measurements are out.
    pub fn agent_wake(&self, node: &Node<Ipc>, agent: usize) -> Result<Event, WireError> {
        let topic = format!("agent/{agent}/wake");
        node.service_builder(&self.name(&topic)?)
            .event()
            .max_notifiers(2)
            .max_listeners(2)
            .max_nodes(4)
            .open_or_create()
            .map_err(ipc_error(topic))
    }

    /// `world/wake`: agents tell world-sim that a command is out (event id = agent id).
    pub fn world_wake(&self, node: &Node<Ipc>) -> Result<Event, WireError> {
        node.service_builder(&self.name("world/wake")?)
            .event()
            .max_notifiers(self.agents + 2)
            .max_listeners(2)
            .max_nodes(self.agents + 3)
            .event_id_max_value(MAX_TEAM + 1)
            .open_or_create()
            .map_err(ipc_error("world/wake"))
    }
}

/// A node seen in a run: its name, process, and whether its process is alive.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// The node's name as iceoryx2 holds it.
    pub name: String,
    pub pid: Option<i32>,
    pub alive: bool,
}

impl NodeInfo {
    /// What holds the node, if it is a process of a run.
    pub fn role(&self) -> Option<crate::NodeRole> {
        crate::NodeRole::parse(&self.name)
    }
}

/// Refuses when a live process already holds `node` in the run of `config` (`None`:
/// any node at all), naming it: a second world-sim or a second agent with the same id
/// would otherwise join (and corrupt) a running run.
pub fn ensure_unused(
    config: &Config,
    run: &str,
    node: Option<&crate::NodeRole>,
) -> Result<(), WireError> {
    let taken = list_nodes(config)?
        .into_iter()
        .find(|n| n.alive && node.is_none_or(|role| n.role().as_ref() == Some(role)));
    match taken {
        Some(n) => Err(WireError::InUse {
            run: run.to_owned(),
            node: if n.name.is_empty() {
                "a process".to_owned()
            } else {
                n.name
            },
            pid: n.pid.unwrap_or(-1),
        }),
        None => Ok(()),
    }
}

/// Every node registered under a configuration (a run's prefix).
pub fn list_nodes(config: &Config) -> Result<Vec<NodeInfo>, WireError> {
    let mut nodes = Vec::new();
    Node::<Ipc>::list(config, |state| {
        let (details, alive) = match &state {
            NodeState::Alive(view) => (view.details().clone(), true),
            NodeState::Dead(view) => (view.details().clone(), false),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => (None, false),
        };
        nodes.push(NodeInfo {
            name: details
                .as_ref()
                .map_or_else(String::new, |d| d.name().to_string()),
            pid: details.as_ref().map(|d| d.process_id().value()),
            alive,
        });
        CallbackProgression::Continue
    })
    .map_err(ipc_error("list nodes"))?;
    Ok(nodes)
}

/// Removes the stale resources of every dead node under a configuration, through the
/// iceoryx2 API (the dead node's services are cleaned with it). Returns how many were
/// removed.
pub fn remove_dead_nodes(config: &Config) -> Result<usize, WireError> {
    let mut dead = Vec::new();
    Node::<Ipc>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(ipc_error("list nodes"))?;
    let mut removed = 0;
    for view in dead {
        if view.try_remove_stale_resources().is_ok() {
            removed += 1;
        }
    }
    Ok(removed)
}

/// Ends a run's iceoryx2 domain once its processes are gone: removes the resources of
/// dead nodes and then, when no node of the run is left at all, the domain's persistent
/// node-counter segment. Returns the files still left.
pub fn close_run(config: &Config, prefix: &str) -> Result<Vec<PathBuf>, WireError> {
    remove_dead_nodes(config)?;
    if list_nodes(config)?.is_empty() {
        remove_management_segment(config, prefix)?;
    }
    Ok(leftover_files(config, prefix))
}

/// iceoryx2 keeps a domain's node counter (a segment named by the configuration's
/// `global.node.global_mgmt_suffix`) for as long as the domain may be used, and has no
/// public call that removes it. A run's domain is its own (its prefix), so once no node
/// of it exists nothing uses the segment any more: its file (one this user owns) goes.
fn remove_management_segment(config: &Config, prefix: &str) -> Result<(), WireError> {
    use std::os::unix::fs::MetadataExt;
    let suffix = config.global.node.global_mgmt_suffix.to_string();
    let uid = this_user();
    for (path, meta) in run_files(config, prefix) {
        let named = path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().ends_with(&suffix));
        if named && meta.uid() == uid {
            match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(ipc_error(format!(
                        "remove the run's management segment {}",
                        path.display()
                    ))(e));
                }
                _ => {}
            }
        }
    }
    Ok(())
}

/// The regular files of a run (`prefix`) that are still there, with their metadata (a
/// file removed meanwhile, by a node that ended, is left out).
fn run_files(config: &Config, prefix: &str) -> impl Iterator<Item = (PathBuf, std::fs::Metadata)> {
    leftover_files(config, prefix)
        .into_iter()
        .filter_map(|path| {
            let meta = std::fs::symlink_metadata(&path).ok()?;
            meta.file_type().is_file().then_some((path, meta))
        })
}

fn this_user() -> u32 {
    // Safety: getuid has no preconditions and cannot fail.
    unsafe { libc::getuid() }
}

/// Takes group and other write access off every file of the run (`prefix`) this user
/// owns. iceoryx2 creates its node-counter segment (`…global_mgmt`) writable by every user,
/// so that users can share a domain; a run's domain is its own, and another user writing
/// into the counter breaks the run's next node (`UnableToGenerateUniqueNodeId`). A file of
/// the run that another user owns is refused: it was not made by this run.
pub fn restrict_run_files(config: &Config, prefix: &str) -> Result<(), WireError> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let uid = this_user();
    for (path, meta) in run_files(config, prefix) {
        if meta.uid() != uid {
            return Err(WireError::Ipc {
                what: format!("{}", path.display()),
                detail: format!(
                    "belongs to user {} (this run's processes run as {uid}): another user made a file under this run's prefix",
                    meta.uid()
                ),
            });
        }
        let mode = meta.permissions().mode();
        if mode & 0o022 != 0 {
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode & !0o022))
                .map_err(ipc_error(format!("restrict {}", path.display())))?;
        }
    }
    Ok(())
}

/// Directories where iceoryx2 keeps a run's resources: shared memory and its root path.
fn resource_dirs(config: &Config) -> Vec<PathBuf> {
    vec![
        PathBuf::from("/dev/shm"),
        PathBuf::from(config.global.root_path().to_string()),
    ]
}

/// Files of the given prefix that remain on the machine (empty after a clean shutdown).
pub fn leftover_files(config: &Config, prefix: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for dir in resource_dirs(config) {
        walk(&dir, prefix, &mut found, 0);
    }
    found
}

fn walk(dir: &std::path::Path, prefix: &str, found: &mut Vec<PathBuf>, depth: usize) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if entry.file_name().to_string_lossy().starts_with(prefix) {
            found.push(path.clone());
        }
        if depth < 3 && entry.file_type().is_ok_and(|t| t.is_dir()) {
            walk(&path, prefix, found, depth + 1);
        }
    }
}

/// Runs (keys: `<id>` or `<id>.<domain>`) that left resources behind (found by their file
/// prefix), for cleanup after a crash. Only the discovery reads file names; the removal
/// goes through iceoryx2.
pub fn runs_with_leftovers() -> Result<Vec<String>, WireError> {
    let config = config_with_prefix(PREFIX_BASE)?;
    let mut ids: Vec<String> = leftover_files(&config, PREFIX_BASE)
        .iter()
        .filter_map(|p| {
            let name = p.file_name()?.to_string_lossy().into_owned();
            let rest = name.strip_prefix(PREFIX_BASE)?;
            Some(rest.split('_').next()?.to_owned())
        })
        .filter(|id| !id.is_empty())
        .collect();
    ids.sort();
    ids.dedup();
    Ok(ids)
}

/// Waits for a wake-up event on `listener`, or for `timeout`. A signal interrupting the
/// wait is no error: the caller checks its own stop flag.
pub fn wait(
    listener: &iceoryx2::port::listener::Listener<Ipc>,
    timeout: std::time::Duration,
) -> Result<(), WireError> {
    match listener.timed_wait(|_| {}, timeout) {
        Ok(_) => Ok(()),
        Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(()),
        Err(e) => Err(WireError::Ipc {
            what: "wait".to_owned(),
            detail: format!("{e:?}"),
        }),
    }
}

/// What [`cleanup`] found of one run: its id, how many of its nodes are alive, and the
/// files still left after removing the dead nodes' resources.
#[derive(Debug, Clone)]
pub struct RunLeftovers {
    pub id: String,
    pub alive_nodes: usize,
    pub files_left: Vec<PathBuf>,
}

/// Removes, through iceoryx2, the resources of the dead nodes of one run (`run_key`,
/// [`Run::key`]) or of every run that left files behind, and closes the runs none of whose
/// nodes is alive.
pub fn cleanup(run_key: Option<&str>) -> Result<Vec<RunLeftovers>, WireError> {
    let ids = match run_key {
        Some(id) => vec![id.to_owned()],
        None => runs_with_leftovers()?,
    };
    let mut found = Vec::new();
    for id in ids {
        let run = Run::from_key(&id, 0)?;
        let alive_nodes = list_nodes(run.config())?.iter().filter(|n| n.alive).count();
        let files_left = close_run(run.config(), &run.prefix())?;
        found.push(RunLeftovers {
            id,
            alive_nodes,
            files_left,
        });
    }
    Ok(found)
}
