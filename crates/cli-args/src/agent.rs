//! The one entry of an agent process: the built-in `agent`, `examples/custom-agent` and a
//! user's own controller all go through [`run_agent`], so that each takes part in a run
//! the same way (flags, the handshake, pacing, cleanup).

use std::process::ExitCode;

use anyhow::Result;
use messages::AgentStep;
use messages::channel::Channelled;
use scenario::Scenario;
use wire::{AgentExit, AgentPorts, AgentRun, NodeRole};

use crate::AgentArgs;

/// The whole life of an agent process, after its flags are parsed: logging, the resolved
/// scenario (`--config`, refused for the oracle baseline, which no process runs), the id
/// checked against the team, this robot's node free in the run, the ports, the agent
/// `make` builds for this robot, [`wire::serve`] (handshake with world-sim, lockstep or
/// realtime steps, shutdown), and the run's shared memory removed when this process is
/// the last of it. `program` names the process in its messages. Returns the exit code:
/// 0 when world-sim ended the run or on SIGINT/SIGTERM, else as [`crate::exit`] maps it.
pub fn run_agent<S, F>(program: &str, args: &AgentArgs, make: F) -> ExitCode
where
    S: AgentStep,
    F: FnOnce(&Scenario, usize) -> Result<S>,
{
    args.log.init();
    crate::exit(
        &format!("{program} {}", args.id),
        serve_agent(program, args, make).map(|()| 0),
    )
}

fn serve_agent<S, F>(program: &str, args: &AgentArgs, make: F) -> Result<()>
where
    S: AgentStep,
    F: FnOnce(&Scenario, usize) -> Result<S>,
{
    let scenario = Scenario::load(&args.config, &[])?;
    scenario.refuse_oracle(program)?;
    let n = scenario.n();
    args.check_id(n)?;
    let rate_hz = args.rate_hz(scenario.rates.agent_hz)?;
    let stop = crate::stop_flag()?;
    let run = args.run(n)?;
    wire::ensure_unused(run.config(), &args.run_id, Some(&NodeRole::Agent(args.id)))?;
    let result = (|| -> Result<()> {
        let ports = AgentPorts::open(&run, args.id, n)?;
        // `[comms]`: this process applies the radio to what it receives, as `swarm sim`
        // applies it to each agent.
        let mut agent = Channelled::new(make(&scenario, args.id)?, scenario.receiver(args.id));
        let exit = wire::serve(
            &run,
            &ports,
            &mut agent,
            AgentRun {
                mode: args.mode.into(),
                dt: 1.0 / scenario.rates.agent_hz,
                rate_hz,
                config_hash: scenario.config_hash(),
                codec: scenario.state_codec(),
                startup_timeout: args.startup_timeout()?,
            },
            &stop,
        )?;
        if exit == AgentExit::RunEnded {
            tracing::info!(id = args.id, "world-sim ended the run");
        }
        Ok(())
    })();
    // Its node is gone with the ports; the last process of the run out also removes the
    // run's management segment (a hand-run agent leaves nothing in /dev/shm).
    if let Err(e) = wire::close_run(run.config(), &run.prefix()) {
        tracing::warn!("cleanup of run {}: {e}", run.id());
    }
    result
}
