//! What every rigidswarm binary shares on its command line: the scenario overrides
//! (`--duration`, `--seed`, `--set`), `--log-level`, `--mode`, `--run-id`, and one mapping
//! from an error to an exit status. Each binary flattens the structs it needs
//! (`#[command(flatten)]`), so a flag means the same everywhere.

mod agent;

pub use agent::run_agent;

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Args, ValueEnum};

/// Exit status: the command refused its input (flags, config, run id, a handshake).
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit status: the run started but failed (IPC error, diverged, files not written).
pub const EXIT_FAILED: u8 = 1;

pub const OVERRIDE_HELP: &str = "Override a config key by its dotted path, validated like the \
file (repeatable): e.g. --set estimator.mode=paper --set rates.agent_hz=1000 --set \
sensing.range_noise=0.02; VALUE is TOML, a bare word is a string";

/// Changes to the scenario file, resolved once per run.
#[derive(Args, Debug, Clone, Default)]
pub struct ScenarioOverrides {
    /// Simulated seconds (same as --set duration=S).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Seed of every random source (same as --set seed=N).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    #[arg(long = "set", value_name = "KEY=VALUE", help = OVERRIDE_HELP)]
    pub overrides: Vec<String>,
}

impl ScenarioOverrides {
    /// Every override as `KEY=VALUE`, `--duration` and `--seed` last (they win).
    pub fn assignments(&self) -> Vec<String> {
        scenario::with_run_flags(&self.overrides, self.duration, self.seed)
    }
}

/// `--live [ADDR]`: the live view (crate `live`).
#[derive(Args, Debug, Clone, Default)]
pub struct LiveArgs {
    /// Serve the run as it goes on the Foxglove WebSocket protocol at ADDR (HOST:PORT;
    /// without a value 127.0.0.1:8765; port 0 picks a free one, printed at the start): in
    /// Foxglove, "Open connection" → "Foxglove WebSocket" → ws://ADDR. The channels and
    /// schemas of run.mcap: the 3D scene (/scene), /rigidity (λ7, every λ̂7, e_λ, edges),
    /// /truth, /agents, /weights, /events.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = "127.0.0.1:8765",
        value_parser = host_port
    )]
    pub live: Option<LiveAddr>,
}

/// `--ros2 …`: the run's robots as ROS 2 topics over Zenoh, in rmw_zenoh's format (crate
/// `ros2`).
#[derive(Args, Debug, Clone)]
pub struct Ros2Args {
    /// Publish the run as ROS 2 topics the way ROS 2's Zenoh middleware (rmw_zenoh) does:
    /// per robot /NS/robot_<i>/pose (true position), velocity_command and lambda7_hat;
    /// /NS/lambda7, /NS/edges (markers for RViz), /tf, and /clock on simulated time. ROS 2
    /// nodes with RMW_IMPLEMENTATION=rmw_zenoh_cpp see them through the router of
    /// --ros2-router. Nothing of ROS is needed here; the run's numbers do not change.
    #[arg(long)]
    pub ros2: bool,
    /// The ROS 2 distribution: jazzy (type hashes in the keys) or humble.
    #[arg(long, value_name = "DISTRO", default_value = "jazzy", value_parser = ["jazzy", "humble"], requires = "ros2")]
    pub ros2_distro: String,
    /// The namespace of the run's topics (one ROS 2 name: letters, digits, '_').
    #[arg(
        long,
        value_name = "NS",
        default_value = "rigidswarm",
        value_parser = ros2_name,
        requires = "ros2"
    )]
    pub ros2_namespace: String,
    /// The ROS domain id (ROS_DOMAIN_ID of the nodes that should see the run), 0-232.
    #[arg(long, value_name = "ID", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=232), requires = "ros2")]
    pub ros2_domain: u32,
    /// The Zenoh router the ROS 2 nodes use (rmw_zenoh's default), any Zenoh endpoint.
    #[arg(
        long,
        value_name = "ENDPOINT",
        default_value = "tcp/localhost:7447",
        requires = "ros2"
    )]
    pub ros2_router: String,
}

/// One ROS 2 name token: letters, digits and `_`, not starting with a digit.
pub fn valid_ros2_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn ros2_name(text: &str) -> Result<String, String> {
    if valid_ros2_name(text) {
        Ok(text.to_owned())
    } else {
        Err("a ROS 2 name: letters, digits and '_', not starting with a digit".to_owned())
    }
}

impl Ros2Args {
    /// The flags as given, for a child process (world-sim from `swarm launch`).
    pub fn to_args(&self) -> Vec<String> {
        if !self.ros2 {
            return Vec::new();
        }
        vec![
            "--ros2".to_owned(),
            "--ros2-distro".to_owned(),
            self.ros2_distro.clone(),
            "--ros2-namespace".to_owned(),
            self.ros2_namespace.clone(),
            "--ros2-domain".to_owned(),
            self.ros2_domain.to_string(),
            "--ros2-router".to_owned(),
            self.ros2_router.clone(),
        ]
    }
}

/// `HOST:PORT` of `--live`, checked by clap (status 2) before anything starts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveAddr {
    pub host: String,
    pub port: u16,
}

impl std::fmt::Display for LiveAddr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.host, self.port)
    }
}

impl LiveArgs {
    /// `(host, port)` when `--live` was given.
    pub fn address(&self) -> Option<(&str, u16)> {
        self.live.as_ref().map(|a| (a.host.as_str(), a.port))
    }
}

fn host_port(text: &str) -> Result<LiveAddr, String> {
    match text.rsplit_once(':') {
        Some((host, port)) if !host.is_empty() => match port.parse::<u16>() {
            Ok(port) => Ok(LiveAddr {
                host: host.to_owned(),
                port,
            }),
            Err(_) => Err(HOST_PORT.to_owned()),
        },
        _ => Err(HOST_PORT.to_owned()),
    }
}

/// A bridge's Zenoh endpoint, `tcp/HOST:PORT` or `quic/HOST:PORT` (the transports the
/// bridge carries; QUIC is TLS 1.3 with mutual authentication), checked by clap (status
/// 2) before anything starts.
pub fn zenoh_endpoint(text: &str) -> Result<String, String> {
    if text.starts_with("tls/") {
        return Err(format!(
            "{text:?}: use quic/… for an encrypted, authenticated link (TLS 1.3 over QUIC, with \
             --tls); Zenoh's TLS-over-TCP link is not offered: it is unsound when both \
             directions carry traffic (eclipse-zenoh/zenoh#2557), as a run's always do"
        ));
    }
    let Some(address) = text
        .strip_prefix("tcp/")
        .or_else(|| text.strip_prefix("quic/"))
    else {
        return Err(format!(
            "{text:?}: not tcp/HOST:PORT or quic/HOST:PORT (e.g. quic/0.0.0.0:7447; the bridge speaks Zenoh over TCP or QUIC only)"
        ));
    };
    host_port(address)
        .map(|_| text.to_owned())
        .map_err(|e| format!("{text:?}: {e}"))
}

const HOST_PORT: &str = "not HOST:PORT (e.g. 127.0.0.1:8765; port 0 picks a free one)";

/// `--log-level`.
#[derive(Args, Debug, Clone)]
pub struct LogArgs {
    /// Log level of the messages on stderr: error, warn, info, debug or trace.
    #[arg(long, value_enum, default_value = "warn")]
    pub log_level: LogLevel,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    Error,
    Warn,
    Info,
    Debug,
    Trace,
}

impl LogArgs {
    /// Logs to stderr at the level; colours only on a terminal (never in log files).
    pub fn init(&self) {
        let _ = tracing_subscriber::fmt()
            .with_env_filter(tracing_subscriber::EnvFilter::new(self.log_level.as_str()))
            .with_ansi(std::io::stderr().is_terminal())
            .with_writer(std::io::stderr)
            .try_init();
    }
}

/// `--mode`.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeArg {
    /// Tick k's measurements go out only after every live agent's command for k − 1:
    /// deterministic, as fast as the machine allows, the same numbers as `swarm sim`.
    Lockstep,
    /// World-sim ticks on the wall clock and wakes the agents; each steps on a new
    /// measurement as it arrives, on its own clock with the latest data otherwise.
    Realtime,
}

impl From<ModeArg> for wire::Mode {
    fn from(mode: ModeArg) -> Self {
        match mode {
            ModeArg::Lockstep => wire::Mode::Lockstep,
            ModeArg::Realtime => wire::Mode::Realtime,
        }
    }
}

/// The exit status for an error: [`EXIT_BAD_INPUT`] for what the user gave (a refused
/// config, a bad run id or rate, a refused handshake), [`EXIT_FAILED`] for the rest.
pub fn exit_status(error: &anyhow::Error) -> u8 {
    let bad_input = error.chain().any(|cause| {
        cause.downcast_ref::<scenario::ConfigError>().is_some()
            || cause
                .downcast_ref::<wire::WireError>()
                .is_some_and(wire::WireError::is_bad_input)
            || cause.downcast_ref::<BadInput>().is_some()
    });
    if bad_input {
        EXIT_BAD_INPUT
    } else {
        EXIT_FAILED
    }
}

/// An error in what the user gave that is none of the library errors (e.g. `--id` out of
/// range); maps to [`EXIT_BAD_INPUT`].
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// The environment variable that `--domain` falls back on (so that a launcher's children
/// inherit it).
pub const DOMAIN_ENV: &str = "RIGIDSWARM_DOMAIN";

/// The flags of a multi-process run that `swarm launch` and world-sim share.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Run id shared by every process (names the iceoryx2 prefix `rsw_<ID>_`; [A-Za-z0-9-],
    /// at most 40 characters). Default: unique per launch.
    #[arg(long)]
    pub run_id: Option<String>,
    /// The iceoryx2 domain of this host's processes of the run (prefix `rsw_<ID>.<NAME>_`;
    /// [A-Za-z0-9-], at most 16 characters; default none). Processes in different domains
    /// never see each other's shared memory, as on two hosts: two domains on one machine
    /// emulate two hosts, which `swarm bridge` joins. Every process of a host's share of the
    /// run must name the same domain (children started by `swarm launch` inherit it).
    #[arg(long, value_name = "NAME", env = DOMAIN_ENV)]
    pub domain: Option<String>,
    /// How world-sim and the agents keep time (every process of the run must agree).
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: ModeArg,
    /// Run directory (default runs/<scenario>-<UTC time>-<run id>/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// What world-sim does when an agent process dies.
    #[arg(long, value_enum, default_value = "stop")]
    pub on_agent_death: OnAgentDeathArg,
    /// How long world-sim waits for every agent to boot, seconds.
    #[arg(long, default_value_t = 60.0)]
    pub startup_timeout: f64,
    /// Lockstep: how long world-sim waits for a live agent's command before it ends the
    /// run (status 3) naming the agent, seconds; it says which agents it waits for after
    /// 2 s and every 10 s after that. 0: wait for ever.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    pub stall_timeout: f64,
}

impl RunArgs {
    /// The run's key for `wire::cleanup` (`<id>` or `<id>.<domain>`), when `--run-id` was
    /// given.
    pub fn run_key(&self) -> Option<String> {
        let id = self.run_id.as_deref()?;
        Some(match &self.domain {
            Some(domain) => format!("{id}{}{domain}", wire::DOMAIN_SEPARATOR),
            None => id.to_owned(),
        })
    }
}

/// `--on-agent-death`.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnAgentDeathArg {
    /// End the run (logs flushed, exit status 3).
    Stop,
    /// Keep going without it; its robot hovers.
    Continue,
}

impl OnAgentDeathArg {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Stop => "stop",
            Self::Continue => "continue",
        }
    }
}

impl LogLevel {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Error => "error",
            Self::Warn => "warn",
            Self::Info => "info",
            Self::Debug => "debug",
            Self::Trace => "trace",
        }
    }
}

/// A binary's `main` after parsing: the result as its exit status; an error is printed
/// as one line `<name>: error: <causes>` and mapped by [`exit_status`].
pub fn exit(name: &str, result: anyhow::Result<u8>) -> ExitCode {
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            ExitCode::from(exit_status(&e))
        }
    }
}

/// The robots of an `--agents IDS` list, sorted, each once; an id a team of `n` does not
/// have is refused by name.
pub fn agent_ids(list: &[usize], n: usize) -> Result<Vec<usize>, BadInput> {
    let mut ids = list.to_vec();
    ids.sort_unstable();
    ids.dedup();
    match ids.iter().find(|&&i| i >= n) {
        Some(bad) => Err(BadInput(format!(
            "--agents {bad}: the scenario has {n} robots (ids 0..{})",
            n.saturating_sub(1)
        ))),
        None => Ok(ids),
    }
}

/// The flags of an agent process (the built-in `agent` and any custom one), so that
/// `swarm launch` can start either.
#[derive(Args, Debug, Clone)]
pub struct AgentArgs {
    /// The run's resolved scenario (the run directory's config.toml).
    #[arg(long)]
    pub config: PathBuf,
    /// This agent's index in the scenario's agent list.
    #[arg(long)]
    pub id: usize,
    /// Run id shared by every process of the run (names the iceoryx2 prefix and services).
    #[arg(long)]
    pub run_id: String,
    /// The iceoryx2 domain of this host's processes of the run (prefix `rsw_<ID>.<NAME>_`;
    /// [A-Za-z0-9-], at most 16 characters; default none). Processes in different domains
    /// never see each other's shared memory, as on two hosts: two domains on one machine
    /// emulate two hosts, which `swarm bridge` joins. Every process of a host's share of the
    /// run must name the same domain (children started by `swarm launch` inherit it).
    #[arg(long, value_name = "NAME", env = DOMAIN_ENV)]
    pub domain: Option<String>,
    /// Lockstep or realtime; must match world-sim's --mode (checked at the handshake).
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: ModeArg,
    /// This robot's step rate in realtime mode, Hz (default rates.agent_hz); in lockstep
    /// the world's tick sets the pace and the step is 1/rates.agent_hz.
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// How long to wait for world-sim to start the run, seconds (0: for ever); then exit 1
    /// saying so. Longer than world-sim's own --startup-timeout (60 s), so that a run whose
    /// agents do not all boot is reported by world-sim.
    #[arg(long, value_name = "S", default_value_t = 120.0)]
    pub startup_timeout: f64,
    #[command(flatten)]
    pub log: LogArgs,
}

impl AgentArgs {
    /// This agent's run: `--run-id` in `--domain`, sized for a team of `n`.
    pub fn run(&self, n: usize) -> Result<wire::Run, wire::WireError> {
        wire::Run::in_domain(&self.run_id, self.domain.as_deref(), n)
    }

    /// `--startup-timeout` (`None`: wait for ever), refused unless finite and ≥ 0.
    pub fn startup_timeout(&self) -> Result<Option<std::time::Duration>, BadInput> {
        match self.startup_timeout {
            0.0 => Ok(None),
            t if t.is_finite() && t > 0.0 => Ok(Some(std::time::Duration::from_secs_f64(t))),
            t => Err(BadInput(format!(
                "--startup-timeout {t}: must be a number of seconds, 0 or more"
            ))),
        }
    }

    /// The realtime step rate: `--rate-hz` or the scenario's, refused unless positive.
    pub fn rate_hz(&self, scenario_hz: f64) -> Result<f64, BadInput> {
        let rate = self.rate_hz.unwrap_or(scenario_hz);
        if rate.is_finite() && rate > 0.0 {
            Ok(rate)
        } else {
            Err(BadInput(format!(
                "--rate-hz {rate}: must be a positive number"
            )))
        }
    }

    /// Refuses an `--id` outside a team of `n`.
    pub fn check_id(&self, n: usize) -> Result<(), BadInput> {
        if self.id < n {
            Ok(())
        } else {
            Err(BadInput(format!(
                "--id {} is not an agent of a {n}-agent scenario",
                self.id
            )))
        }
    }
}

/// A flag raised by SIGINT or SIGTERM: every process ends its run cleanly on it.
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let raised = stop.clone();
    ctrlc::set_handler(move || raised.store(true, Ordering::Relaxed))
        .map_err(|e| anyhow::anyhow!("install the signal handler: {e}"))?;
    Ok(stop)
}
