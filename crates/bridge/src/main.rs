//! `swarm-bridge` (also `swarm bridge`): one host's share of a run, joined to the other
//! hosts' over Zenoh. Thin wiring around [`bridge::serve`].

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use bridge::admission::{Roster, Share};
use bridge::tls::HostSpec;
use clap::{ArgGroup, Parser, Subcommand};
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
Who may join: a remote host's process is admitted only if nobody holds it yet (not this host, \
not another admitted host) and, with --peer, only from the hosts and shares given there. A \
refused host is named in the log, its messages are left out and the run goes on; the refused \
bridge ends with status 1, saying why. A host that holds none of the run's processes cannot end \
the run. With --tls DIR and quic/ endpoints (TLS 1.3) the link is encrypted and both ends authenticate with \
certificates of the run's authority (`swarm bridge certs` makes them); without TLS, listening \
beyond loopback is warned about.\n\n\
Exit status: 0 when the run ended (or on SIGINT/SIGTERM), 1 on a failure (a lost remote bridge, an \
IPC or Zenoh error), 2 on bad flags or config.",
    group(ArgGroup::new("endpoint").required(true).args(["listen", "connect"])),
    subcommand_negates_reqs = true,
    args_conflicts_with_subcommands = true
)]
struct Args {
    #[command(subcommand)]
    command: Option<Tool>,
    /// The run's resolved scenario (the run directory's config.toml, copied to every host).
    #[arg(long, required = true)]
    config: Option<PathBuf>,
    /// The run id, the same on every host.
    #[arg(long, required = true)]
    run_id: Option<String>,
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
    /// Another host of the run and what it runs, e.g. `b=3,4,5` or `a=world,0,1,2`; once
    /// per other host. Given, only these hosts and shares are admitted.
    #[arg(long, value_name = "HOST=SHARE", value_parser = parse_peer)]
    peer: Vec<(String, Share)>,
    /// TLS with mutual authentication: DIR holds ca.pem, <host>.pem and <host>.key (made
    /// by `swarm bridge certs`); the endpoints are then quic/HOST:PORT.
    #[arg(long, value_name = "DIR")]
    tls: Option<PathBuf>,
    #[command(flatten)]
    log: LogArgs,
}

#[derive(Subcommand)]
enum Tool {
    /// Make the run's certificate authority (DIR/ca.pem, DIR/ca.key) unless it exists, and
    /// a certificate and key for each host (DIR/<host>.pem, DIR/<host>.key), signed by it.
    /// Copy ca.pem and a host's own pair to that host; ca.key stays where certificates are
    /// made. Keys are written readable by their owner only.
    Certs {
        /// Where the files go (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Replace a host's existing certificate and key.
        #[arg(long)]
        force: bool,
        /// The hosts: their --host names, each with the addresses the other hosts reach it
        /// by (`a=10.0.0.1,a.lab`); the name and loopback are always in the certificate.
        #[arg(required = true, value_name = "HOST[=ADDR,…]", value_parser = HostSpec::parse)]
        hosts: Vec<HostSpec>,
    },
}

fn parse_peer(text: &str) -> Result<(String, Share), String> {
    let (host, share) = text
        .split_once('=')
        .ok_or_else(|| format!("{text:?}: not HOST=SHARE (e.g. b=3,4,5 or a=world,0,1,2)"))?;
    bridge::check_host_name(host).map_err(|e| format!("{text:?}: host {host:?}: {e}"))?;
    Ok((
        host.to_owned(),
        Share::parse(share).map_err(|e| format!("{text:?}: {e}"))?,
    ))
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

fn certs(out: &std::path::Path, hosts: &[HostSpec], force: bool) -> Result<u8> {
    let generated = bridge::tls::generate(out, hosts, force)?;
    if !generated.new_authority {
        eprintln!(
            "swarm-bridge certs: signed with the authority in {}",
            out.display()
        );
    }
    for file in &generated.files {
        println!("{}", file.display());
    }
    Ok(0)
}

fn run(args: &Args) -> Result<u8> {
    if let Some(Tool::Certs { out, force, hosts }) = &args.command {
        return certs(out, hosts, *force);
    }
    let (Some(config), Some(run_id)) = (&args.config, &args.run_id) else {
        unreachable!("clap requires --config and --run-id without a subcommand");
    };
    let scenario = scenario::Scenario::load(config, &[])?;
    let n = scenario.n();
    let run = wire::Run::in_domain(run_id, args.domain.as_deref(), n)?;
    let host = args
        .host
        .clone()
        .or_else(|| args.domain.clone())
        .unwrap_or_else(hostname);
    let agents = cli_args::agent_ids(&args.agents, n)?;
    let mut roster = Roster::default();
    for (peer, share) in &args.peer {
        if roster.hosts.insert(peer.clone(), share.clone()).is_some() {
            anyhow::bail!(bridge::BridgeError::Input(format!(
                "--peer {peer}=…: given twice"
            )));
        }
    }
    let tls = args
        .tls
        .as_deref()
        .map(|dir| bridge::TlsFiles::in_dir(dir, &host))
        .transpose()?;
    let options = bridge::BridgeOptions {
        run: run.clone(),
        n,
        codec: scenario.state_codec(),
        host: host.clone(),
        agents,
        world_here: !args.no_world,
        endpoint: match (&args.listen, &args.connect) {
            (Some(at), _) => bridge::Endpoint::Listen(at.clone()),
            (None, Some(to)) => bridge::Endpoint::Connect(to.clone()),
            (None, None) => unreachable!("clap requires one"),
        },
        roster: (!roster.hosts.is_empty()).then_some(roster),
        tls,
    };
    bridge::check_options(&options)?;
    wire::ensure_unused(
        run.config(),
        run_id,
        Some(&wire::NodeRole::Bridge(host.clone())),
    )?;
    let stop = cli_args::stop_flag()?;
    eprintln!(
        "swarm-bridge: run {run_id}, host {host}, agents {:?}{}, {}{}",
        options.agents,
        if args.no_world { "" } else { " and world-sim" },
        match &options.endpoint {
            bridge::Endpoint::Listen(at) => format!("listening on {at}"),
            bridge::Endpoint::Connect(to) => format!("connecting to {to}"),
        },
        match &options.roster {
            Some(roster) => format!(
                ", admitting {}",
                roster
                    .hosts
                    .iter()
                    .map(|(h, s)| format!("{h}={s}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
            None => String::new(),
        }
    );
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
