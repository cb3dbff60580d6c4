//! `agent`: one robot's estimator-controller pipeline as its own process. Thin wiring:
//! the resolved scenario, this robot's [`agent_pipeline::Agent`], its iceoryx2 ports, and
//! [`wire::serve`], which takes part in the run (handshake, lockstep or realtime steps).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};
use clap::Parser;
use cli_args::{BadInput, LogArgs, ModeArg};
use scenario::Scenario;
use wire::{AgentExit, AgentPorts, AgentRun, Run};

#[derive(Parser)]
#[command(
    name = "agent",
    version,
    about = "One rigidswarm robot: position estimator, PI consensus, eigenvector estimator and controller, over iceoryx2",
    long_about = "One rigidswarm robot as its own process. It subscribes to its measurements \
(rigidswarm/<run>/agent/<id>/sense) and to the other agents' states, publishes its state and its \
velocity command, and uses a neighbour's state only while the link to it is sensed. It never opens \
the truth topic. Normally started by `swarm launch` (scripts/launch.sh) with the run directory's \
resolved config.toml; world-sim refuses an agent whose config or mode differs from its own.\n\n\
Exit status: 0 when world-sim ends the run (or on SIGINT/SIGTERM), 2 on bad flags or config or a \
refused handshake, 1 on an IPC failure."
)]
struct Args {
    /// The run's resolved scenario (the run directory's config.toml).
    #[arg(long)]
    config: PathBuf,
    /// This agent's index in the scenario's agent list.
    #[arg(long)]
    id: usize,
    /// Run id shared by every process of the run (names the iceoryx2 prefix and services).
    #[arg(long)]
    run_id: String,
    /// Lockstep or realtime; must match world-sim's --mode (checked at the handshake).
    #[arg(long, value_enum, default_value = "lockstep")]
    mode: ModeArg,
    /// This robot's step rate in realtime mode, Hz (default rates.agent_hz); in lockstep
    /// the world's tick sets the pace and the step is 1/rates.agent_hz.
    #[arg(long, value_name = "HZ")]
    rate_hz: Option<f64>,
    #[command(flatten)]
    log: LogArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.log.init();
    cli_args::exit(&format!("agent {}", args.id), run(&args).map(|()| 0))
}

fn run(args: &Args) -> Result<()> {
    let scenario = Scenario::load(&args.config, &[])?;
    scenario.refuse_oracle("agent")?;
    let n = scenario.n();
    if args.id >= n {
        return Err(BadInput(format!(
            "--id {} is not an agent of a {n}-agent scenario",
            args.id
        ))
        .into());
    }
    let rate_hz = args.rate_hz.unwrap_or(scenario.rates.agent_hz);
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(BadInput(format!("--rate-hz {rate_hz}: must be a positive number")).into());
    }
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("install signal handler")?;
    }
    let run = Run::new(&args.run_id, n)?;
    let ports = AgentPorts::open(&run, args.id, n)?;
    let mut agent = agent_pipeline::boot_agent(&scenario, args.id);
    let exit = wire::serve(
        &run,
        &ports,
        &mut agent,
        AgentRun {
            mode: args.mode.into(),
            dt: 1.0 / scenario.rates.agent_hz,
            rate_hz,
            config_hash: scenario.config_hash(),
        },
        &stop,
    )?;
    if exit == AgentExit::RunEnded {
        tracing::info!(id = args.id, "world-sim ended the run");
    }
    Ok(())
}
