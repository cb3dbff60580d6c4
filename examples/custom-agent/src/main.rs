//! A minimal custom agent: a range-keeping "spring" controller instead of the paper's
//! rigidity-maintenance law, run as a rigidswarm agent process on the same ports, the
//! same handshake and the same world-sim. Start it with
//! `swarm launch --agent-bin target/release/custom-agent`.
//!
//! All a controller has to provide is [`AgentStep`]: its state to broadcast and one
//! `step` from this tick's measurements and the neighbours' broadcasts of the previous
//! tick to a velocity command. Everything else (flags, iceoryx2 ports, boot handshake,
//! lockstep or realtime pacing, shutdown, cleanup) is [`cli_args::run_agent`], the one
//! entry every agent process goes through.

use std::process::ExitCode;

use clap::Parser;
use cli_args::AgentArgs;
use messages::{AgentOutput, AgentState, AgentStep, StepInputs};
use scenario::Scenario;

/// Keeps every sensed range near `rest_length`: each neighbour pulls or pushes along the
/// direction between the two position estimates, with gain `stiffness`. The position
/// estimate is dead reckoning from the deployment plan (the agent integrates its own
/// command), which is all a spring law needs for a demonstration.
struct SpringAgent {
    state: AgentState,
    rest_length: f64,
    stiffness: f64,
    max_speed: f64,
    warmup: f64,
}

impl SpringAgent {
    fn new(scenario: &Scenario, id: usize) -> Self {
        let start = scenario.start_positions();
        let position = start[id] - start[scenario.agents.special];
        Self {
            state: AgentState {
                position,
                ..AgentState::blank(id, scenario.n())
            },
            rest_length: scenario.weights.formation_distance,
            stiffness: 0.3,
            max_speed: scenario.controller.max_speed,
            warmup: scenario.controller.warmup,
        }
    }
}

impl AgentStep for SpringAgent {
    fn state(&self) -> &AgentState {
        &self.state
    }

    fn step(&mut self, inputs: StepInputs<'_>) -> AgentOutput {
        let StepInputs {
            dt,
            measurements: m,
            broadcasts,
        } = inputs;
        let mut command = m.operator_input;
        if m.time >= self.warmup {
            for link in &m.links {
                let Some(other) = broadcasts.iter().find(|s| s.id == link.partner) else {
                    continue;
                };
                let towards = other.position - self.state.position;
                if towards.norm() > 1e-9 {
                    command +=
                        self.stiffness * (link.range - self.rest_length) * towards.normalize();
                }
            }
        }
        let speed = command.norm();
        if speed > self.max_speed {
            command *= self.max_speed / speed;
        }
        self.state.tick = m.tick;
        self.state.position += dt * command;
        AgentOutput {
            command,
            state: self.state,
        }
    }
}

/// The same flags as the built-in `agent`, so `swarm launch` can start it.
#[derive(Parser)]
#[command(
    name = "custom-agent",
    version,
    about = "Example: a range-keeping spring controller as a rigidswarm agent process"
)]
struct Args {
    #[command(flatten)]
    agent: AgentArgs,
}

fn main() -> ExitCode {
    let args = Args::parse().agent;
    cli_args::run_agent("custom-agent", &args, |scenario, id| {
        Ok(SpringAgent::new(scenario, id))
    })
}
