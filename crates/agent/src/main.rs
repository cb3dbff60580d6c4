//! `agent`: one robot's estimator-controller pipeline as its own process. Thin wiring:
//! this robot's [`agent_pipeline::Agent`] (with its scripted faults) handed to
//! [`cli_args::run_agent`], which takes part in the run (handshake, lockstep or realtime
//! steps, cleanup).

mod scripted;

use std::process::ExitCode;

use clap::Parser;
use cli_args::AgentArgs;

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
    cli_args::run_agent("agent", &args, |scenario, id| {
        Ok(scripted::Scripted::new(
            agent_pipeline::boot_agent(scenario, id),
            id,
            &scenario.faults,
        ))
    })
}
