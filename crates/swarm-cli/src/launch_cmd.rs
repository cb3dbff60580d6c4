//! `swarm launch`: a multi-process run. Resolves the scenario once (file, every `--set`,
//! `--seed`, `--duration`), writes it into the run directory, starts world-sim and one
//! agent process per robot on that resolved file, supervises them by PID, forwards
//! Ctrl-C/SIGTERM, reports deaths by signal, and removes the run's shared memory.

mod commands;
mod supervise;

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result};
use clap::Args;
use cli_args::{LogArgs, RunArgs, ScenarioOverrides};

use commands::{Launcher, Programs};
use supervise::{Process, Role, describe, spawn_all, supervise};

#[derive(Args)]
#[command(
    about = "Run a scenario as world-sim plus one agent process per robot over iceoryx2 (the main job)",
    long_about = "Runs a scenario the way it is deployed: world-sim and one `agent` process per robot, \
talking over iceoryx2 shared memory under a run id of their own. The scenario is resolved once (the \
file, every --set, --seed and --duration), written to the run directory's config.toml, and every \
process loads that file; world-sim refuses an agent whose resolved config or mode differs. Prints \
the PIDs and the run directory, waits, and exits with world-sim's status (0 completed, 1 failed, 2 \
bad input, 3 an agent died, 4 stopped by a signal, 5 completed unsound: rigidity lost, a \
collision or a diverged estimate, named on a FAILED line). Ctrl-C or SIGTERM stops every process it \
started, by PID; the logs are flushed; the run's shared-memory files are removed. When an agent \
dies by a signal, says which and how. The world-sim and agent binaries are taken from the directory \
of this executable (or --bin-dir); --agent-bin starts another agent program (e.g. \
examples/custom-agent) for every robot."
)]
pub struct LaunchArgs {
    /// Scenario TOML file.
    #[arg(default_value = "configs/paper-six-quadrotors.toml")]
    config: PathBuf,
    #[command(flatten)]
    scenario: ScenarioOverrides,
    #[command(flatten)]
    run: RunArgs,
    /// Directory holding the world-sim and agent binaries (default: this executable's).
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
    /// The agent executable to start for every robot (default: `agent` in the binary
    /// directory); any program with the agent's flags, e.g. examples/custom-agent.
    #[arg(long, value_name = "PATH")]
    agent_bin: Option<PathBuf>,
    /// Replace an earlier run in an existing non-empty --out (refused without it, and
    /// refused for a directory that is not a run directory).
    #[arg(long)]
    force: bool,
    /// `--live [ADDR]` is handed to world-sim, which serves the live view.
    #[command(flatten)]
    live: cli_args::LiveArgs,
    /// `--ros2 …` is handed to world-sim, which publishes the run to ROS 2.
    #[command(flatten)]
    ros2: cli_args::Ros2Args,
    /// Start only these robots' agents (comma-separated ids, e.g. 0,1,2; default every
    /// robot). Another `swarm launch --no-world --agents …` under the same --run-id starts
    /// the others: two launchers split one run (world-sim waits for every agent).
    #[arg(long, value_name = "IDS", value_delimiter = ',')]
    agents: Option<Vec<usize>>,
    /// Start no world-sim: the agents of --agents join the run of --run-id (required),
    /// which another launcher's world-sim serves and records; this launch ends when that
    /// world-sim ends the run. Give it the same CONFIG, --set, --seed and --duration (the
    /// handshake refuses a different resolved config). Writes no run directory.
    #[arg(long, requires = "run_id", conflicts_with_all = ["out", "live", "force", "ros2"])]
    no_world: bool,
    /// Also start `swarm-bridge` for this launch's share of the run, listening for the other
    /// hosts' bridges on this Zenoh endpoint (e.g. tcp/0.0.0.0:7447): a run across hosts
    /// (docs/guide/multi-host.md). Needs the bridge built: `cargo build --release -p bridge`.
    #[arg(
        long,
        value_name = "ENDPOINT",
        conflicts_with = "bridge_connect",
        value_parser = cli_args::zenoh_endpoint
    )]
    bridge_listen: Option<String>,
    /// Also start `swarm-bridge`, connecting to the bridge listening at this endpoint (e.g.
    /// tcp/10.0.0.1:7447).
    #[arg(long, value_name = "ENDPOINT", value_parser = cli_args::zenoh_endpoint)]
    bridge_connect: Option<String>,
    /// Handed to the bridge as --peer: another host of the run and its share (e.g.
    /// b=3,4,5); once per other host. Only these hosts and shares are then admitted.
    #[arg(long, value_name = "HOST=SHARE")]
    bridge_peer: Vec<String>,
    /// Handed to the bridge as --tls: the directory of the run's certificates (ca.pem,
    /// <host>.pem, <host>.key; `swarm bridge certs`); the endpoint is then quic/HOST:PORT.
    #[arg(long, value_name = "DIR")]
    bridge_tls: Option<PathBuf>,
    /// Handed to the bridge as --host: this host's name among the run's bridges (default:
    /// --domain, else the machine's host name).
    #[arg(long, value_name = "NAME")]
    bridge_host: Option<String>,
    #[command(flatten)]
    log: LogArgs,
}

/// Runs the launch; returns the exit status.
pub fn run(args: &LaunchArgs) -> Result<u8> {
    let (scenario, _) = sim::load_checked(&args.config, &args.scenario.assignments())?;
    scenario.refuse_oracle("swarm launch")?;
    for warning in scenario.warnings() {
        eprintln!("launch: warning: {warning}");
    }
    let run_id = args.run.run_id.clone().unwrap_or_else(wire::default_run_id);
    let run = wire::Run::in_domain(&run_id, args.run.domain.as_deref(), scenario.n())?;
    let n = scenario.n();
    let ids = match &args.agents {
        None => (0..n).collect::<Vec<usize>>(),
        Some(list) => cli_args::agent_ids(list, n)?,
    };
    if args.no_world && ids.is_empty() {
        return Err(cli_args::BadInput("--no-world with no --agents starts nothing".into()).into());
    }
    let whole = !args.no_world && ids.len() == n;
    // Before anything starts: a second launch under a live run's id would join it. A
    // launch of part of a run joins on purpose; then only its own processes must be free.
    if whole {
        wire::ensure_unused(run.config(), &run_id, None)?;
    } else {
        if !args.no_world {
            wire::ensure_unused(run.config(), &run_id, Some(&wire::NodeRole::WorldSim))?;
        }
        for i in &ids {
            wire::ensure_unused(run.config(), &run_id, Some(&wire::NodeRole::Agent(*i)))?;
        }
    }
    // The one resolved scenario of the run: every process loads this file. A launch with
    // no world-sim has no run directory; its agents load a private copy, removed at its end.
    let (out, resolved) = if args.no_world {
        let resolved = std::env::temp_dir().join(format!(
            "rigidswarm-{run_id}-agents-{}.toml",
            std::process::id()
        ));
        (None, resolved)
    } else {
        let out = args
            .run
            .out
            .clone()
            .unwrap_or_else(|| rundir::default_run_dir(&scenario.name, Some(&run_id)));
        rundir::claim_run_dir(&out, args.force)?;
        std::fs::create_dir_all(&out).with_context(|| format!("create {}", out.display()))?;
        let resolved = out.join(rundir::schema::CONFIG_TOML);
        (Some(out), resolved)
    };
    std::fs::write(&resolved, scenario.to_toml())
        .with_context(|| format!("write {}", resolved.display()))?;
    let result = launch(args, &scenario, &run_id, &ids, out.as_deref(), &resolved);
    if args.no_world {
        let _ = std::fs::remove_file(&resolved);
    }
    result
}

/// Starts and supervises the processes of a launch (world-sim unless `out` is `None`).
fn launch(
    args: &LaunchArgs,
    scenario: &scenario::Scenario,
    run_id: &str,
    ids: &[usize],
    out: Option<&Path>,
    resolved: &Path,
) -> Result<u8> {
    let run_key = wire::Run::in_domain(run_id, args.run.domain.as_deref(), 0)?.key();
    let programs = Programs::find(args, out.is_some())?;
    // Resources of earlier runs whose processes died (e.g. kill -9), through iceoryx2.
    if let Err(e) = wire::cleanup(None) {
        eprintln!("launch: cleanup of earlier runs failed: {e}");
    }
    let stop = cli_args::stop_flag()?;
    let launcher = Launcher {
        args,
        programs: &programs,
        run_id,
        resolved,
        mode: wire::Mode::from(args.run.mode).as_str(),
        pid: std::process::id() as libc::pid_t,
    };
    let mut processes = spawn_all(launcher.all(ids, out))?;
    announce(&processes, run_id, ids, out);
    // A scripted restart: the killed agent's new process is started as soon as the old
    // one is gone; world-sim admits it at the scripted time.
    let mut restarts: Vec<usize> = (0..scenario.n())
        .map(|i| {
            if !ids.contains(&i) {
                return 0;
            }
            scenario
                .faults
                .iter()
                .filter(|f| matches!(f, scenario::Fault::Restart { agent, .. } if *agent == i))
                .count()
        })
        .collect();
    let mut respawn = |i: usize| -> Option<Command> {
        let left = restarts.get_mut(i)?;
        if *left == 0 {
            return None;
        }
        *left -= 1;
        Some(launcher.agent(i))
    };
    let status = supervise(&mut processes, out.is_some(), &stop, &mut respawn);
    if let Err(e) = wire::cleanup(Some(&run_key)) {
        eprintln!("launch: cleanup of run {run_id} failed: {e}");
    }
    match out {
        Some(out) => finish(&processes, out),
        None => eprintln!("launch: the agents of this launch ended (status {status})"),
    }
    Ok(status)
}

/// The PIDs of what started, and where the run directory is.
fn announce(processes: &[Process], run_id: &str, ids: &[usize], out: Option<&Path>) {
    let agent_pids: Vec<String> = processes
        .iter()
        .filter(|p| matches!(p.role, Role::Agent(_)))
        .map(|p| p.pid.to_string())
        .collect();
    if let Some(bridge) = processes.iter().find(|p| p.role == Role::Bridge) {
        eprintln!("launch: run {run_id}: swarm-bridge (pid {})", bridge.pid);
    }
    match out {
        Some(out) => eprintln!(
            "launch: run {run_id}: world-sim (pid {}) and {} agents (pids {}); run directory {}",
            processes[0].pid,
            ids.len(),
            agent_pids.join(" "),
            out.display()
        ),
        None => eprintln!(
            "launch: run {run_id}: no world-sim here; {} agents (ids {}, pids {}) join the run",
            ids.len(),
            ids.iter()
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join(","),
            agent_pids.join(" "),
        ),
    }
}

/// After world-sim's end: how it ended, the report page, and the summary rebuilt from the
/// flushed files when world-sim died before writing it.
fn finish(processes: &[Process], out: &Path) {
    eprintln!(
        "launch: world-sim {}; run directory {}",
        processes[0]
            .status
            .as_ref()
            .map_or_else(|| "did not end".to_owned(), describe),
        out.display()
    );
    let page = out.join(report::REPORT_HTML);
    if page.is_file() {
        eprintln!("launch: report page {}", page.display());
    }
    // World-sim died (a crash, a kill): nobody wrote the summary. Rebuild it from the
    // flushed files, as `swarm report` does.
    let world_killed = processes[0].status.is_some_and(|s| s.code().is_none());
    if world_killed && !out.join(rundir::schema::SUMMARY_JSON).is_file() {
        eprintln!("launch: rebuilding the summary from the run directory (swarm report)");
        if let Err(e) = crate::sim_cmd::report_dir(out) {
            eprintln!("launch: swarm report {}: {e:#}", out.display());
        }
    }
}
