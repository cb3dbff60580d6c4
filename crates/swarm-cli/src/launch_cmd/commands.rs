//! The command lines of a launch's processes: world-sim, the agents and the bridge, each
//! tied to the launcher's life.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, anyhow};

use super::{LaunchArgs, Role};

/// Nice value of the agent processes in realtime mode (world-sim keeps 0).
const REALTIME_AGENT_NICE: libc::c_int = 5;

/// Where the launch's programs are, each checked to exist.
pub(super) struct Programs {
    pub world_sim: PathBuf,
    pub agent: PathBuf,
    /// With its endpoint flag (`--listen`/`--connect`) and address, when a bridge runs.
    pub bridge: Option<(PathBuf, &'static str, String)>,
}

impl Programs {
    /// The world-sim and agent binaries from `--bin-dir` (or beside this executable) and
    /// `--agent-bin`; the bridge's when a bridge flag asks for one. Refuses bridge flags
    /// without a bridge endpoint, and a program that is not there.
    pub(super) fn find(args: &LaunchArgs, with_world: bool) -> Result<Self> {
        let bin_dir = match &args.bin_dir {
            Some(dir) => dir.clone(),
            None => std::env::current_exe()
                .context("locate the swarm executable")?
                .parent()
                .map(Path::to_owned)
                .ok_or_else(|| anyhow!("the swarm executable has no directory"))?,
        };
        let agent = args
            .agent_bin
            .clone()
            .unwrap_or_else(|| bin_dir.join("agent"));
        let world_sim = bin_dir.join("world-sim");
        let needed = if with_world {
            vec![world_sim.clone(), agent.clone()]
        } else {
            vec![agent.clone()]
        };
        for path in needed {
            if !path.is_file() {
                return Err(cli_args::BadInput(format!(
                    "{} not found (build it with `cargo build --release -p world-sim -p agent`, or pass --bin-dir / --agent-bin)",
                    path.display()
                ))
                .into());
            }
        }
        let endpoint = match (&args.bridge_listen, &args.bridge_connect) {
            (Some(at), _) => Some(("--listen", at.clone())),
            (None, Some(to)) => Some(("--connect", to.clone())),
            (None, None) => None,
        };
        let Some((flag, address)) = endpoint else {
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
            return Ok(Self {
                world_sim,
                agent,
                bridge: None,
            });
        };
        let bridge = bin_dir.join("swarm-bridge");
        if !bridge.is_file() {
            return Err(cli_args::BadInput(format!(
                "{} not found (the bridge is a package of its own: `cargo build --release -p bridge`)",
                bridge.display()
            ))
            .into());
        }
        Ok(Self {
            world_sim,
            agent,
            bridge: Some((bridge, flag, address)),
        })
    }
}

/// What every command of one launch shares.
pub(super) struct Launcher<'a> {
    pub args: &'a LaunchArgs,
    pub programs: &'a Programs,
    pub run_id: &'a str,
    /// The resolved scenario every process loads.
    pub resolved: &'a Path,
    pub mode: &'static str,
    pub pid: libc::pid_t,
}

impl Launcher<'_> {
    fn base(&self, program: &Path) -> Command {
        let mut command = Command::new(program);
        if let Some(domain) = &self.args.run.domain {
            command.env(cli_args::DOMAIN_ENV, domain);
        }
        command.arg("--config").arg(self.resolved);
        command
    }

    fn level(&self) -> &str {
        self.args.log.log_level.as_str()
    }

    pub(super) fn world_sim(&self, out: &Path) -> Command {
        let run = &self.args.run;
        let mut world_sim = self.base(&self.programs.world_sim);
        world_sim
            .args(["--run-id", self.run_id, "--mode", self.mode])
            .args(["--log-level", self.level()])
            .arg("--out")
            .arg(out)
            .args([
                "--on-agent-death",
                run.on_agent_death.as_str(),
                "--startup-timeout",
                &run.startup_timeout.to_string(),
                "--stall-timeout",
                &run.stall_timeout.to_string(),
            ]);
        if let Some(addr) = &self.args.live.live {
            world_sim.arg("--live").arg(addr.to_string());
        }
        world_sim.args(self.args.ros2.to_args());
        die_with(&mut world_sim, self.pid);
        world_sim
    }

    pub(super) fn agent(&self, i: usize) -> Command {
        let mut agent = self.base(&self.programs.agent);
        agent
            .args([
                "--id",
                &i.to_string(),
                "--run-id",
                self.run_id,
                "--mode",
                self.mode,
            ])
            .args(["--log-level", self.level()]);
        die_with(&mut agent, self.pid);
        if self.mode == "realtime" {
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
    }

    /// The bridge of this host's share (`ids`), when the launch runs one.
    pub(super) fn bridge(&self, ids: &[usize], with_world: bool) -> Option<Command> {
        let (program, flag, address) = self.programs.bridge.as_ref()?;
        let args = self.args;
        let mut bridge = self.base(program);
        bridge.args([
            "--run-id",
            self.run_id,
            flag,
            address,
            "--log-level",
            self.level(),
        ]);
        if !ids.is_empty() {
            let list: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
            bridge.args(["--agents", &list.join(",")]);
        }
        if !with_world {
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
        die_with(&mut bridge, self.pid);
        Some(bridge)
    }

    /// Every process of this launch in start order: world-sim (with `out`), the agents
    /// of `ids`, the bridge.
    pub(super) fn all(&self, ids: &[usize], out: Option<&Path>) -> Vec<(Role, Command)> {
        let mut commands: Vec<(Role, Command)> = out
            .map(|out| (Role::WorldSim, self.world_sim(out)))
            .into_iter()
            .collect();
        commands.extend(ids.iter().map(|&i| (Role::Agent(i), self.agent(i))));
        commands.extend(
            self.bridge(ids, out.is_some())
                .map(|bridge| (Role::Bridge, bridge)),
        );
        commands
    }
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
