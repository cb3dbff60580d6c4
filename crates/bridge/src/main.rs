//! `swarm-bridge` (also `swarm bridge`): one host's share of a run, joined to the other
//! hosts' over Zenoh. Thin wiring around [`bridge::serve`].

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{ArgGroup, Parser};
use cli_args::LogArgs;

#[derive(Parser)]
#[command(
    name = "swarm-bridge",
    version,
    about = "Join one host's share of a rigidswarm run to the other hosts' over Zenoh",
    long_about = "Runs on every host of a run that spans hosts, next to that host's processes \
(world-sim and/or some agents, started by `swarm launch --agents … [--no-world]`). It forwards what \
they publish for the other hosts' processes to Zenoh key expressions \
(rigidswarm/<run>/agent/<i>/{sense,cmd,state}, rigidswarm/<run>/bridge/<host>/{nodes,stats}) and \
publishes what arrives into the host's iceoryx2 services, so world-sim and the agents run unchanged \
and zero-copy on their own host. It holds a proxy node for every remote process, so that world-sim \
notices a remote agent's death (and the agents world-sim's) as on one host; a remote bridge silent \
for 1.5 s is lost: its proxies go, and this bridge ends with status 1. One bridge listens \
(--listen), the others connect to it (--connect; retried until it is up).\n\n\
Exit status: 0 when the run ended (or on SIGINT/SIGTERM), 1 on a failure (a lost remote bridge, an \
IPC or Zenoh error), 2 on bad flags or config.",
    group(ArgGroup::new("endpoint").required(true).args(["listen", "connect"]))
)]
struct Args {
    /// The run's resolved scenario (the run directory's config.toml, copied to every host).
    #[arg(long)]
    config: PathBuf,
    /// The run id, the same on every host.
    #[arg(long)]
    run_id: String,
    /// This host's iceoryx2 domain (as given to `swarm launch --domain`; default none).
    #[arg(long, value_name = "NAME", env = cli_args::DOMAIN_ENV)]
    domain: Option<String>,
    /// This host's name among the run's bridges, unique per run ([A-Za-z0-9.-], at most
    /// 32 characters; default: --domain, else the machine's host name).
    #[arg(long, value_name = "NAME")]
    host: Option<String>,
    /// The robots whose agents run on this host (comma-separated ids; default none).
    #[arg(long, value_name = "IDS", value_delimiter = ',')]
    agents: Vec<usize>,
    /// World-sim does not run on this host.
    #[arg(long)]
    no_world: bool,
    /// Wait for the other bridges on this Zenoh endpoint, e.g. tcp/0.0.0.0:7447.
    #[arg(long, value_name = "ENDPOINT", value_parser = cli_args::zenoh_endpoint)]
    listen: Option<String>,
    /// Connect to the bridge listening at this Zenoh endpoint, e.g. tcp/10.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINT", value_parser = cli_args::zenoh_endpoint)]
    connect: Option<String>,
    #[command(flatten)]
    log: LogArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.log.init();
    match run(&args) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("swarm-bridge: error: {e:#}");
            let bad_input = e.chain().any(|c| {
                c.downcast_ref::<bridge::BridgeError>()
                    .is_some_and(bridge::BridgeError::is_bad_input)
            }) || cli_args::exit_status(&e) == cli_args::EXIT_BAD_INPUT;
            ExitCode::from(if bad_input {
                cli_args::EXIT_BAD_INPUT
            } else {
                cli_args::EXIT_FAILED
            })
        }
    }
}

/// The machine's host name, for the default `--host`.
fn hostname() -> String {
    let mut buffer = [0u8; 256];
    // SAFETY: gethostname writes at most the buffer's length.
    let ok = unsafe { libc::gethostname(buffer.as_mut_ptr().cast(), buffer.len()) } == 0;
    let end = buffer.iter().position(|&b| b == 0).unwrap_or(0);
    if ok && end > 0 {
        String::from_utf8_lossy(&buffer[..end]).into_owned()
    } else {
        "host".to_owned()
    }
}

fn run(args: &Args) -> Result<u8> {
    let scenario = scenario::Scenario::load(&args.config, &[])?;
    let n = scenario.n();
    let run = wire::Run::in_domain(&args.run_id, args.domain.as_deref(), n)?;
    let host = args
        .host
        .clone()
        .or_else(|| args.domain.clone())
        .unwrap_or_else(hostname);
    let agents = cli_args::agent_ids(&args.agents, n)?;
    wire::ensure_unused(run.config(), &args.run_id, Some(&format!("bridge-{host}")))?;
    let endpoint = match (&args.listen, &args.connect) {
        (Some(at), _) => bridge::Endpoint::Listen(at.clone()),
        (None, Some(to)) => bridge::Endpoint::Connect(to.clone()),
        (None, None) => unreachable!("clap requires one"),
    };
    let stop = cli_args::stop_flag()?;
    eprintln!(
        "swarm-bridge: run {}, host {host}, agents {agents:?}{}, {}",
        args.run_id,
        if args.no_world { "" } else { " and world-sim" },
        match &endpoint {
            bridge::Endpoint::Listen(at) => format!("listening on {at}"),
            bridge::Endpoint::Connect(to) => format!("connecting to {to}"),
        }
    );
    let options = bridge::BridgeOptions {
        run: run.clone(),
        n,
        host,
        agents,
        world_here: !args.no_world,
        endpoint,
    };
    let result = bridge::serve(&options, stop);
    if let Err(e) = wire::close_run(run.config(), &run.prefix()) {
        tracing::warn!("cleanup of run {}: {e}", run.key());
    }
    match result? {
        bridge::BridgeEnd::RunEnded => eprintln!("swarm-bridge: the run ended"),
        bridge::BridgeEnd::Stopped => eprintln!("swarm-bridge: stopped"),
    }
    Ok(0)
}
