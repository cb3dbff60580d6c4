//! `world-sim`: the only holder of ground truth in a multi-process run. Thin wiring: the
//! resolved scenario, the recorder, the world, the agent processes as an [`IpcTeam`], and
//! the one drive loop ([`sim::drive`]) that `swarm sim` runs too.

mod ipc_team;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::Result;
use clap::Parser;
use cli_args::{LiveArgs, LogArgs, RunArgs, ScenarioOverrides};
use rundir::ExitReason;
use sim::DriveOptions;
use sim::Recorder;
use wire::{Run, TruthMsg, WorldPorts};
use world::World;

use crate::ipc_team::IpcTeam;

#[derive(Parser)]
#[command(
    name = "world-sim",
    version,
    about = "The rigidswarm world: quadrotor physics, range/bearing/line-of-sight sensing and the run recorder, over iceoryx2",
    long_about = "The world of a multi-process rigidswarm run: integrates the quadrotors (RK4), publishes \
each agent's measurements gated by range and line of sight, applies each agent's command, notices \
within 1 s when an agent process dies (its robot then hovers), and writes the run directory. \
Normally started by `swarm launch` (scripts/launch.sh) with the run directory's resolved \
config.toml; every agent must load the same resolved config and use the same --mode, or the \
handshake refuses it.\n\n\
Exit status: 0 completed, 1 failed (IPC error, diverged, agents never ready), 2 bad flags or \
config or a refused handshake, 3 ended because an agent died (--on-agent-death stop), 4 stopped \
by SIGINT/SIGTERM (files written), 5 completed unsound (rigidity lost, a collision or a \
diverged estimate; a FAILED line on stderr names it)."
)]
struct Args {
    /// Scenario TOML (normally the run directory's resolved config.toml).
    #[arg(long, required_unless_present = "cleanup")]
    config: Option<PathBuf>,
    #[command(flatten)]
    scenario: ScenarioOverrides,
    #[command(flatten)]
    run: RunArgs,
    /// Remove the resources of dead nodes of earlier runs (all runs, or --run-id) through
    /// iceoryx2, report what is left, and exit.
    #[arg(long)]
    cleanup: bool,
    #[command(flatten)]
    live: LiveArgs,
    #[command(flatten)]
    ros2: cli_args::Ros2Args,
    #[command(flatten)]
    log: LogArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.log.init();
    cli_args::exit("world-sim", run(&args))
}

fn cleanup(run_id: Option<&str>) -> Result<u8> {
    for run in wire::cleanup(run_id)? {
        println!(
            "run {}: {} node(s) alive; {} file(s) left",
            run.id,
            run.alive_nodes,
            run.files_left.len()
        );
        for path in run.files_left {
            println!("  {}", path.display());
        }
    }
    Ok(0)
}

fn run(args: &Args) -> Result<u8> {
    if args.cleanup {
        return cleanup(args.run.run_key().as_deref());
    }
    let config = args.config.as_ref().expect("clap requires --config");
    let (scenario, _) = sim::load_checked(config, &args.scenario.assignments())?;
    scenario.refuse_oracle("world-sim")?;
    let run_id = args.run.run_id.clone().unwrap_or_else(wire::default_run_id);
    let run = Run::in_domain(&run_id, args.run.domain.as_deref(), scenario.n())?;
    wire::ensure_unused(run.config(), &run_id, Some(&wire::NodeRole::WorldSim))?;
    let out = args
        .run
        .out
        .clone()
        .unwrap_or_else(|| rundir::default_run_dir(&scenario.name, Some(&run_id)));
    let mode: wire::Mode = args.run.mode.into();
    let result = serve(args, &scenario, &run, &run_id, &out, mode);
    // Its node is gone with the ports; the last process of the run out also removes the
    // run's management segment, so a hand-run world-sim leaves nothing in /dev/shm.
    close_own_run(&run);
    result
}

/// Removes what this process's run left, once no node of it is alive (otherwise the last
/// process out does it, or the launcher).
pub fn close_own_run(run: &Run) {
    match wire::close_run(run.config(), &run.prefix()) {
        Ok(left) if !left.is_empty() => {
            tracing::debug!(
                "{} file(s) of run {} left to its other processes",
                left.len(),
                run.id()
            )
        }
        Ok(_) => {}
        Err(e) => tracing::warn!("cleanup of run {}: {e}", run.id()),
    }
}

fn serve(
    args: &Args,
    scenario: &scenario::Scenario,
    run: &Run,
    run_id: &str,
    out: &std::path::Path,
    mode: wire::Mode,
) -> Result<u8> {
    let scenario = scenario.clone();
    let out = out.to_path_buf();
    let stop = cli_args::stop_flag()?;
    let mut ports = WorldPorts::open(run, scenario.n())?;
    let truth = ports.truth.take().expect("opened with the ports");
    eprintln!(
        "world-sim: run {run_id}, {} agents, {} mode, run directory {}",
        scenario.n(),
        mode.as_str(),
        out.display()
    );
    let live = live::serve(args.live.address(), &scenario.name, "world-sim")?;
    let operated: Vec<usize> = scenario.operators.iter().map(|op| op.agent).collect();
    let ros2 = ros2::serve(
        &args.ros2,
        scenario.n(),
        &operated,
        mode == wire::Mode::Lockstep,
        "world-sim",
    )?;
    // On the wall clock the operators may steer from ROS 2.
    let ros2_operators = ros2
        .as_ref()
        .filter(|_| mode == wire::Mode::Realtime)
        .map(|p| RosOperators(p.operator_inputs()));
    let live = rundir::combine_sinks([live, ros2.map(|p| p as Arc<dyn rundir::LiveSink>)]);
    let mut team = IpcTeam::new(
        run.clone(),
        ports,
        mode,
        scenario.rates.agent_hz,
        scenario.faults.clone(),
        scenario.config_hash(),
        scenario.state_codec(),
    )
    .with_stall_timeout(stall_timeout(args.run.stall_timeout)?);
    team.boot(
        scenario.config_hash(),
        Duration::from_secs_f64(args.run.startup_timeout.max(0.1)),
        &stop,
    )?;
    if stop.load(Ordering::Relaxed) {
        team.shutdown(0);
        team.wait_for_agents_to_leave(Duration::from_secs(2));
        return Ok(4);
    }
    let world_kill_at = scenario::FaultScript::world_kill_at(scenario.faults.as_slice());
    let started = Instant::now();
    let run_mode = match mode {
        wire::Mode::Lockstep => rundir::RunMode::Lockstep,
        wire::Mode::Realtime => rundir::RunMode::Realtime,
    };
    let mut recorder = Recorder::create(&scenario, &out, run_mode, Some(run_id), live)?;
    let mut world = World::new(&scenario);
    if let Some(operators) = ros2_operators {
        world.set_operator_inputs(Arc::new(operators));
    }
    let outcome = sim::drive(
        &mut world,
        &mut recorder,
        &mut team,
        &DriveOptions {
            stop: &stop,
            progress: false,
            on_agent_death: on_agent_death(args, &scenario),
            duration: scenario.duration,
            agent_hz: scenario.rates.agent_hz,
            log_hz: scenario.rates.log_hz,
        },
        &mut |world| {
            if world_kill_at.is_some_and(|at| world.time() >= at) {
                tracing::warn!(
                    "scripted fault: killing world-sim (SIGKILL) at t = {:.3} s",
                    world.time()
                );
                // As a crash does: no summary, no goodbye; the agents notice the dead node.
                // SAFETY: raise only sends a signal to this process.
                unsafe {
                    libc::raise(libc::SIGKILL);
                }
            }
            let _ = truth.send_copy(TruthMsg::new(
                world.tick() as i64,
                world.time(),
                &world.positions(),
                world.references(),
            ));
        },
    );
    team.shutdown(world.tick() as i64);
    if let Err(e) = team.read_bridge_stats() {
        tracing::warn!("bridge figures not read: {e}");
    }
    let exit = outcome?;
    let summary = recorder.finish(
        &world,
        started.elapsed().as_secs_f64(),
        &exit,
        sim::Team::message_stats(&team),
    )?;
    if let Err(e) = report::report(&out) {
        eprintln!("world-sim: plots not written: {e}");
    }
    team.wait_for_agents_to_leave(Duration::from_secs(2));
    Ok(finish(&summary, &exit, &out))
}

/// What happens when an agent dies: a scripted kill is meant (the run goes on with the
/// others), else `--on-agent-death`.
fn on_agent_death(args: &Args, scenario: &scenario::Scenario) -> sim::OnAgentDeath {
    if scenario::FaultScript::scripts_a_kill(scenario.faults.as_slice()) {
        return sim::OnAgentDeath::Continue;
    }
    match args.run.on_agent_death {
        cli_args::OnAgentDeathArg::Stop => sim::OnAgentDeath::Stop,
        cli_args::OnAgentDeathArg::Continue => sim::OnAgentDeath::Continue,
    }
}

/// The run's line on stdout, its failure on stderr, and world-sim's exit status.
fn finish(summary: &rundir::Summary, exit: &ExitReason, out: &std::path::Path) -> u8 {
    println!(
        "{}: {:.1} s simulated in {:.2} s ({:.1}x real time); lambda7 min {:.3}; e_lambda rel mean {:.2}%; collisions {}; run directory {}",
        summary.exit_reason,
        summary.duration_s,
        summary.wall_s,
        summary.realtime_factor,
        summary.lambda7_min,
        100.0 * summary.e_lambda_rel_mean,
        summary.collisions,
        out.display()
    );
    if let Some(line) = summary.failure_line() {
        eprintln!("world-sim: FAILED: {line}");
    }
    match exit {
        ExitReason::Completed if !summary.failures.is_empty() => rundir::EXIT_RUN_UNSOUND,
        ExitReason::Completed => 0,
        ExitReason::Diverged(_) => 1,
        ExitReason::AgentDied { .. } | ExitReason::AgentStalled { .. } => 3,
        ExitReason::Stopped => 4,
    }
}

/// `--stall-timeout` (0: wait for ever), refused unless finite and ≥ 0.
fn stall_timeout(seconds: f64) -> Result<Option<Duration>> {
    match seconds {
        0.0 => Ok(None),
        t if t.is_finite() && t > 0.0 => Ok(Some(Duration::from_secs_f64(t))),
        t => Err(
            cli_args::BadInput(format!("--stall-timeout {t}: must be finite and >= 0 s")).into(),
        ),
    }
}

/// The operators' `Twist`s received over ROS 2, as the world takes outside inputs.
struct RosOperators(Arc<ros2::OperatorTwists>);

impl world::OperatorInputs for RosOperators {
    fn input(&self, agent: usize) -> Option<[f64; 3]> {
        self.0.input(agent)
    }
}
