//! `swarm launch`: a multi-process run. Resolves the scenario once (file, every `--set`,
//! `--seed`, `--duration`), writes it into the run directory, starts world-sim and one
//! agent process per robot on that resolved file, supervises them by PID, forwards
//! Ctrl-C/SIGTERM, reports deaths by signal, and removes the run's shared memory.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use clap::Args;
use cli_args::{LogArgs, RunArgs, ScenarioOverrides};

/// How long agents may take to leave after world-sim has ended the run.
const AGENT_GRACE: Duration = Duration::from_secs(5);
/// When agents still running after world-sim's end (and a SIGTERM) are killed.
const KILL_AFTER: Duration = Duration::from_millis(5500);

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
    /// Start only these robots' agents (comma-separated ids, e.g. 0,1,2; default every
    /// robot). Another `swarm launch --no-world --agents …` under the same --run-id starts
    /// the others: two launchers split one run (world-sim waits for every agent).
    #[arg(long, value_name = "IDS", value_delimiter = ',')]
    agents: Option<Vec<usize>>,
    /// Start no world-sim: the agents of --agents join the run of --run-id (required),
    /// which another launcher's world-sim serves and records; this launch ends when that
    /// world-sim ends the run. Give it the same CONFIG, --set, --seed and --duration (the
    /// handshake refuses a different resolved config). Writes no run directory.
    #[arg(long, requires = "run_id", conflicts_with_all = ["out", "live", "force"])]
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

/// A started process and its role.
struct Process {
    role: String,
    child: Option<Child>,
    pid: u32,
    status: Option<ExitStatus>,
}

fn signal_name(signal: i32) -> &'static str {
    match signal {
        libc::SIGHUP => "HUP",
        libc::SIGINT => "INT",
        libc::SIGQUIT => "QUIT",
        libc::SIGABRT => "ABRT",
        libc::SIGKILL => "KILL",
        libc::SIGSEGV => "SEGV",
        libc::SIGPIPE => "PIPE",
        libc::SIGTERM => "TERM",
        libc::SIGBUS => "BUS",
        libc::SIGSTOP => "STOP",
        _ => "?",
    }
}

fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with status {code}"),
        (None, Some(signal)) => {
            format!("was killed by signal {signal} ({})", signal_name(signal))
        }
        _ => "ended".to_owned(),
    }
}

/// Sends `signal` to a child by its PID (never by name), if it is still running.
fn send(process: &Process, signal: i32) {
    if process.status.is_none() {
        // Safety: kill(2) on a PID this process spawned, while its exit is not yet
        // recorded. The waiter thread may have reaped it just now (the status is on its way
        // through the channel); Linux hands out PIDs in sequence, so reuse within that
        // moment is practically excluded.
        unsafe {
            libc::kill(process.pid as libc::pid_t, signal);
        }
    }
}

/// The role of the bridge process of a launch.
const BRIDGE_ROLE: &str = "swarm-bridge";

/// Nice value of the agent processes in realtime mode (world-sim keeps 0).
const REALTIME_AGENT_NICE: libc::c_int = 5;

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
    let run_id = run_id.to_owned();
    let run_key = wire::Run::in_domain(&run_id, args.run.domain.as_deref(), 0)?.key();
    let bin_dir = match &args.bin_dir {
        Some(dir) => dir.clone(),
        None => std::env::current_exe()
            .context("locate the swarm executable")?
            .parent()
            .map(Path::to_owned)
            .ok_or_else(|| anyhow!("the swarm executable has no directory"))?,
    };
    let agent_bin = args
        .agent_bin
        .clone()
        .unwrap_or_else(|| bin_dir.join("agent"));
    let needed = if out.is_some() {
        vec![bin_dir.join("world-sim"), agent_bin.clone()]
    } else {
        vec![agent_bin.clone()]
    };
    for path in needed {
        if !path.is_file() {
            return Err(cli_args::BadInput(format!(
                "{} not found (build it with `cargo build --release -p world-sim -p agents`, or pass --bin-dir / --agent-bin)",
                path.display()
            ))
            .into());
        }
    }
    let bridge_endpoint = match (&args.bridge_listen, &args.bridge_connect) {
        (Some(at), _) => Some(("--listen", at.as_str())),
        (None, Some(to)) => Some(("--connect", to.as_str())),
        (None, None) => None,
    };
    if bridge_endpoint.is_none() {
        let given = [
            (!args.bridge_peer.is_empty(), "--bridge-peer"),
            (args.bridge_tls.is_some(), "--bridge-tls"),
            (args.bridge_host.is_some(), "--bridge-host"),
        ];
        if let Some((_, flag)) = given.iter().find(|(given, _)| *given) {
            return Err(cli_args::BadInput(format!(
                "{flag} is for the bridge: give --bridge-listen or --bridge-connect too"
            ))
            .into());
        }
    }
    let bridge_bin = bin_dir.join("swarm-bridge");
    if bridge_endpoint.is_some() && !bridge_bin.is_file() {
        return Err(cli_args::BadInput(format!(
            "{} not found (the bridge is a package of its own: `cargo build --release -p bridge`)",
            bridge_bin.display()
        ))
        .into());
    }
    // Resources of earlier runs whose processes died (e.g. kill -9), through iceoryx2.
    if let Err(e) = wire::cleanup(None) {
        eprintln!("launch: cleanup of earlier runs failed: {e}");
    }

    let stop = cli_args::stop_flag()?;
    let launcher = std::process::id() as libc::pid_t;
    let level = args.log.log_level.as_str();
    let mode = wire::Mode::from(args.run.mode).as_str();
    let world_sim = out.map(|out| {
        let mut world_sim = Command::new(bin_dir.join("world-sim"));
        if let Some(domain) = &args.run.domain {
            world_sim.env(cli_args::DOMAIN_ENV, domain);
        }
        world_sim
            .arg("--config")
            .arg(resolved)
            .args(["--run-id", &run_id, "--mode", mode, "--log-level", level])
            .arg("--out")
            .arg(out)
            .args([
                "--on-agent-death",
                args.run.on_agent_death.as_str(),
                "--startup-timeout",
                &args.run.startup_timeout.to_string(),
                "--stall-timeout",
                &args.run.stall_timeout.to_string(),
            ]);
        if let Some(addr) = &args.live.live {
            world_sim.arg("--live").arg(addr.to_string());
        }
        die_with(&mut world_sim, launcher);
        world_sim
    });
    let agent_command = |i: usize| {
        let mut agent = Command::new(&agent_bin);
        if let Some(domain) = &args.run.domain {
            agent.env(cli_args::DOMAIN_ENV, domain);
        }
        agent
            .arg("--config")
            .arg(resolved)
            .args(["--id", &i.to_string(), "--run-id", &run_id, "--mode", mode])
            .args(["--log-level", level]);
        die_with(&mut agent, launcher);
        if mode == "realtime" {
            // World-sim's tick comes first on a busy machine: when it wakes late it runs
            // ticks back to back and every agent misses one. The agents, each a short
            // step per tick, still get the CPU they need.
            use std::os::unix::process::CommandExt;
            // SAFETY: only setpriority between fork and exec (async-signal-safe).
            unsafe {
                agent.pre_exec(|| {
                    libc::setpriority(libc::PRIO_PROCESS, 0, REALTIME_AGENT_NICE);
                    Ok(())
                });
            }
        }
        agent
    };
    let has_world = world_sim.is_some();
    let mut commands: Vec<(String, Command)> = world_sim
        .into_iter()
        .map(|c| ("world-sim".to_owned(), c))
        .collect();
    for &i in ids {
        commands.push((format!("agent {i}"), agent_command(i)));
    }
    if let Some((flag, endpoint)) = bridge_endpoint {
        let mut bridge = Command::new(&bridge_bin);
        if let Some(domain) = &args.run.domain {
            bridge.env(cli_args::DOMAIN_ENV, domain);
        }
        let list = ids
            .iter()
            .map(|i| i.to_string())
            .collect::<Vec<_>>()
            .join(",");
        bridge.arg("--config").arg(resolved).args([
            "--run-id",
            &run_id,
            flag,
            endpoint,
            "--log-level",
            level,
        ]);
        if !list.is_empty() {
            bridge.args(["--agents", &list]);
        }
        if !has_world {
            bridge.arg("--no-world");
        }
        for peer in &args.bridge_peer {
            bridge.args(["--peer", peer]);
        }
        if let Some(dir) = &args.bridge_tls {
            bridge.arg("--tls").arg(dir);
        }
        if let Some(host) = &args.bridge_host {
            bridge.args(["--host", host]);
        }
        die_with(&mut bridge, launcher);
        commands.push((BRIDGE_ROLE.to_owned(), bridge));
    }
    let mut processes = Vec::with_capacity(commands.len());
    for (role, mut command) in commands {
        match command.spawn() {
            Ok(child) => processes.push(Process {
                role,
                pid: child.id(),
                child: Some(child),
                status: None,
            }),
            Err(e) => {
                for p in &processes {
                    send(p, libc::SIGKILL);
                }
                reap_all(&mut processes);
                return Err(anyhow!("start {role}: {e}"));
            }
        }
    }
    let first_agent = usize::from(has_world);
    let agent_pids: Vec<String> = processes[first_agent..]
        .iter()
        .filter(|p| p.role != BRIDGE_ROLE)
        .map(|p| p.pid.to_string())
        .collect();
    if let Some(bridge) = processes.iter().find(|p| p.role == BRIDGE_ROLE) {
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
        Some(agent_command(i))
    };
    let status = supervise(&mut processes, has_world, &stop, &mut respawn);
    if let Err(e) = wire::cleanup(Some(&run_key)) {
        eprintln!("launch: cleanup of run {run_id} failed: {e}");
    }
    let Some(out) = out else {
        eprintln!("launch: the agents of this launch ended (status {status})");
        return Ok(status);
    };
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
    Ok(status)
}

/// Waits for every process (a thread per child blocks in wait(2)), forwards a stop
/// request, reports agents that end abnormally, and ends the agents once world-sim (when
/// `has_world`, `processes[0]`) is done. Returns the launch's exit status: world-sim's, or
/// without it 0 when every agent ended well, else the first failure's (3 for a death by a
/// signal, as world-sim says when an agent died).
fn supervise(
    processes: &mut Vec<Process>,
    has_world: bool,
    stop: &AtomicBool,
    respawn: &mut dyn FnMut(usize) -> Option<Command>,
) -> u8 {
    let (done, exits) = mpsc::channel();
    let watch = |k: usize, p: &mut Process| {
        let mut child = p.child.take().expect("spawned");
        let done = done.clone();
        std::thread::spawn(move || {
            let status = child.wait();
            let _ = done.send((k, status));
        });
    };
    for (k, p) in processes.iter_mut().enumerate() {
        watch(k, p);
    }
    let mut stopping = false;
    let mut agent_failure: Option<u8> = None;
    let mut world_done_at: Option<Instant> = None;
    // Without world-sim here, the bridge is the only way to it: once it failed, the
    // agents cannot reach the run (those that had seen world-sim notice at once).
    let mut bridge_failed_at: Option<Instant> = None;
    let mut terminated = false;
    loop {
        if processes.iter().all(|p| p.status.is_some()) {
            break;
        }
        if stop.load(Ordering::Relaxed) && !stopping {
            stopping = true;
            for p in processes.iter() {
                send(p, libc::SIGTERM);
            }
        }
        if let Some(at) = bridge_failed_at
            && !stopping
            && at.elapsed() > AGENT_GRACE
        {
            eprintln!(
                "launch: the agents cannot reach world-sim without the bridge: stopping them"
            );
            agent_failure.get_or_insert(1);
            stopping = true;
            for p in processes.iter() {
                send(p, libc::SIGTERM);
            }
        }
        // World-sim is done: the agents have its shutdown; those still running after the
        // grace period are ended by PID.
        if let Some(at) = world_done_at {
            if !terminated && at.elapsed() > AGENT_GRACE {
                terminated = true;
                for p in processes.iter() {
                    send(p, libc::SIGTERM);
                }
            } else if terminated && at.elapsed() > KILL_AFTER {
                for p in processes.iter() {
                    send(p, libc::SIGKILL);
                }
            }
        }
        match exits.recv_timeout(Duration::from_millis(100)) {
            Ok((k, status)) => {
                let status = status.unwrap_or_else(|_| {
                    use std::os::unix::process::ExitStatusExt;
                    ExitStatus::from_raw(1 << 8)
                });
                processes[k].status = Some(status);
                if has_world && k == 0 {
                    world_done_at = Some(Instant::now());
                    // A failed world-sim sent no shutdown the agents can rely on.
                    if !status.success() && !terminated {
                        terminated = true;
                        for p in processes.iter() {
                            send(p, libc::SIGTERM);
                        }
                    }
                } else if let Some(mut command) =
                    (!stopping && world_done_at.is_none() && status.code().is_none())
                        .then(|| agent_id(&processes[k].role).and_then(&mut *respawn))
                        .flatten()
                {
                    let role = processes[k].role.clone();
                    eprintln!(
                        "launch: {role} (pid {}) {}: starting it again (scripted restart)",
                        processes[k].pid,
                        describe(&status)
                    );
                    match command.spawn() {
                        Ok(child) => {
                            let mut p = Process {
                                role,
                                pid: child.id(),
                                child: Some(child),
                                status: None,
                            };
                            watch(processes.len(), &mut p);
                            eprintln!("launch: {} restarted (pid {})", p.role, p.pid);
                            processes.push(p);
                        }
                        Err(e) => eprintln!("launch: restart {role}: {e}"),
                    }
                } else if !stopping && !status.success() && processes[k].role == BRIDGE_ROLE {
                    // World-sim and the agents notice the remote processes gone (the
                    // bridge's proxies) and end the run themselves, with its reason; agents
                    // that never saw world-sim are stopped after a grace period.
                    if !has_world {
                        bridge_failed_at = Some(Instant::now());
                    }
                    eprintln!(
                        "launch: {} (pid {}) {}",
                        processes[k].role,
                        processes[k].pid,
                        describe(&status)
                    );
                } else if !stopping && !status.success() {
                    eprintln!(
                        "launch: {} (pid {}) {}",
                        processes[k].role,
                        processes[k].pid,
                        describe(&status)
                    );
                    // An agent that refused its input or failed ends the run: world-sim
                    // would otherwise wait for it.
                    if let Some(code) = status.code()
                        && world_done_at.is_none()
                    {
                        agent_failure.get_or_insert(code.clamp(1, 255) as u8);
                        stopping = true;
                        for p in processes.iter() {
                            send(p, libc::SIGTERM);
                        }
                    }
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    if let Some(at) = world_done_at {
        eprintln!(
            "launch: every process gone {:.2} s after world-sim ended",
            at.elapsed().as_secs_f64()
        );
    }
    if !has_world {
        let died = processes
            .iter()
            .any(|p| p.status.is_some_and(|s| s.code().is_none()));
        return agent_failure.unwrap_or(if stop.load(Ordering::Relaxed) {
            4
        } else if died {
            3
        } else {
            0
        });
    }
    let world = processes[0].status;
    match (agent_failure, world.and_then(|s| s.code())) {
        (Some(code), _) => code,
        (None, Some(code)) => code.clamp(0, 255) as u8,
        // World-sim killed by a signal: the run failed.
        (None, None) => 1,
    }
}

/// The id of an "agent N" role.
fn agent_id(role: &str) -> Option<usize> {
    role.strip_prefix("agent ")?.parse().ok()
}

/// The child gets SIGTERM when the launcher dies, however it dies (`kill -9`
/// included): it ends the run as on Ctrl-C, writing its files, instead of flying on
/// unsupervised. Every child is spawned from the launcher's main thread, which lives as
/// long as the launcher (the signal follows the thread that forked).
fn die_with(command: &mut Command, launcher: libc::pid_t) {
    use std::os::unix::process::CommandExt;
    // SAFETY: only prctl, getppid and raise between fork and exec (async-signal-safe).
    unsafe {
        command.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The launcher may have died between fork and prctl.
            if libc::getppid() != launcher {
                libc::raise(libc::SIGTERM);
            }
            Ok(())
        });
    }
}

/// Reaps processes that were started before a failed spawn.
fn reap_all(processes: &mut [Process]) {
    for p in processes.iter_mut() {
        if let Some(child) = p.child.as_mut() {
            let _ = child.wait();
        }
    }
}
