//! `agent`: one robot's estimator-controller pipeline as its own process. Thin wiring:
//! the resolved scenario, this robot's [`agent_pipeline::Agent`], its iceoryx2 ports, and
//! [`wire::serve`], which takes part in the run (handshake, lockstep or realtime steps).

mod scripted;

use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;
use cli_args::AgentArgs;
use scenario::Scenario;
use wire::{AgentExit, AgentPorts, AgentRun, Run};

#[derive(Parser)]
#[command(
    name = "agent",
    version,
    about = "One rigidswarm robot: position estimator, PI consensus, eigenvector estimator and controller, over iceoryx2",
    long_about = "One rigidswarm robot as its own process. It subscribes to its measurements \
(rigidswarm/<run>/agent/<id>/sense) and to the team's states (rigidswarm/<run>/agents/state, one \
service for all agents), publishes its state there and its velocity command, and uses a \
neighbour's state only while the link to it is sensed. It never opens \
the truth topic. Normally started by `swarm launch` (scripts/launch.sh) with the run directory's \
resolved config.toml; world-sim refuses an agent whose config or mode differs from its own.\n\n\
Exit status: 0 when world-sim ends the run (or on SIGINT/SIGTERM), 2 on bad flags or config or a \
refused handshake, 1 on an IPC failure, when world-sim is gone, or when it never starts the run \
within --startup-timeout."
)]
struct Args {
    #[command(flatten)]
    agent: AgentArgs,
}

fn main() -> ExitCode {
    let args = Args::parse().agent;
    args.log.init();
    cli_args::exit(&format!("agent {}", args.id), run(&args).map(|()| 0))
}

fn run(args: &AgentArgs) -> Result<()> {
    let scenario = Scenario::load(&args.config, &[])?;
    scenario.refuse_oracle("agent")?;
    let n = scenario.n();
    args.check_id(n)?;
    let rate_hz = args.rate_hz(scenario.rates.agent_hz)?;
    let stop = cli_args::stop_flag()?;
    let run = args.run(n)?;
    wire::ensure_unused(
        run.config(),
        &args.run_id,
        Some(&wire::NodeRole::Agent(args.id)),
    )?;
    let result = serve(args, &scenario, &run, rate_hz, &stop);
    // Its node is gone with the ports; the last process of the run out also removes the
    // run's management segment (a hand-run agent leaves nothing in /dev/shm).
    if let Err(e) = wire::close_run(run.config(), &run.prefix()) {
        tracing::warn!("cleanup of run {}: {e}", run.id());
    }
    result
}

fn serve(
    args: &AgentArgs,
    scenario: &Scenario,
    run: &Run,
    rate_hz: f64,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<()> {
    let n = scenario.n();
    let ports = AgentPorts::open(run, args.id, n)?;
    let mut agent = scripted::Scripted::new(
        agent_pipeline::boot_agent(scenario, args.id),
        args.id,
        &scenario.faults,
    );
    let exit = wire::serve(
        run,
        &ports,
        &mut agent,
        AgentRun {
            mode: args.mode.into(),
            dt: 1.0 / scenario.rates.agent_hz,
            rate_hz,
            config_hash: scenario.config_hash(),
            startup_timeout: args.startup_timeout()?,
        },
        stop,
    )?;
    if exit == AgentExit::RunEnded {
        tracing::info!(id = args.id, "world-sim ended the run");
    }
    Ok(())
}
