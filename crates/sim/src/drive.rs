//! The one drive loop of every run, in-process or multi-process: log, sense, exchange
//! with the team, step the world. Lockstep multi-process runs equal `swarm sim` because
//! both go through this function with the same world and recorder.

use std::sync::atomic::{AtomicBool, Ordering};

use agent_pipeline::{AgentState, Measurements};
use rundir::{ExitReason, RunDirError};

use crate::Recorder;
use world::World;

use crate::team::{Exchange, Team, TeamError, TickInputs};

/// What to do when an agent process dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnAgentDeath {
    /// End the run (logs flushed).
    #[default]
    Stop,
    /// Go on without it; its robot hovers.
    Continue,
}

/// How a run is driven.
pub struct DriveOptions<'a> {
    /// Raised (e.g. by a Ctrl-C handler) to end the run early; the files are still written.
    pub stop: &'a AtomicBool,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
    pub on_agent_death: OnAgentDeath,
    /// Simulated seconds, the agent rate and the log rate (the scenario's).
    pub duration: f64,
    pub agent_hz: f64,
    pub log_hz: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    #[error(transparent)]
    Record(#[from] RunDirError),
    #[error("team: {0}")]
    Team(#[from] TeamError),
}

/// Whether every robot and every agent state is finite; a run that diverged is not.
pub fn all_finite(world: &World, states: &[AgentState]) -> bool {
    let finite = |v: &rigidity::Vec3| v.iter().all(|x| x.is_finite());
    world.positions().iter().all(finite) && states.iter().all(AgentState::is_finite)
}

/// Runs the world with `team` until the scenario's duration, a stop request, a
/// divergence or (with [`OnAgentDeath::Stop`]) an agent's death. At tick k every agent
/// steps on its measurements of tick k and its neighbours' broadcasts of tick k − 1;
/// the world then applies all commands for one agent period. The caller finishes the
/// recorder with the returned reason. `observe` sees the world at every logged instant
/// (world-sim publishes the truth topic there).
pub fn drive(
    world: &mut World,
    recorder: &mut Recorder,
    team: &mut dyn Team,
    options: &DriveOptions,
    observe: &mut dyn FnMut(&World),
) -> Result<ExitReason, DriveError> {
    let ticks = (options.duration * options.agent_hz).round() as u64;
    let log_every = (options.agent_hz / options.log_hz).round() as u64;
    let bar = if options.progress {
        indicatif::ProgressBar::new(ticks)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut exit = ExitReason::Completed;
    let windowed = recorder.heartbeats_windowed();
    for k in 0..ticks {
        if options.stop.load(Ordering::Relaxed) {
            exit = ExitReason::Stopped;
            break;
        }
        if windowed && k % log_every != 0 {
            recorder.merge_heartbeats(&team.broadcasts());
        }
        if k % log_every == 0 {
            let states = team.broadcasts();
            if !all_finite(world, &states) {
                exit = ExitReason::Diverged(world.time());
                break;
            }
            recorder.log(world, &states, team.commands())?;
            observe(world);
        }
        let (exchanged, measurements) = exchange(world, team, k, options.stop)?;
        world.recycle(measurements);
        let changes = team.take_changes();
        for stall in changes.stalls {
            recorder.commands_stalled(world, stall.agent, stall.held, stall.missed_ticks)?;
            if stall.held {
                tracing::warn!(
                    "agent {} sent no command for {} ticks: its robot is held at hover (t = {:.3} s)",
                    stall.agent,
                    stall.missed_ticks,
                    world.time()
                );
            } else {
                tracing::warn!(
                    "agent {}'s commands are back (t = {:.3} s)",
                    stall.agent,
                    world.time()
                );
            }
        }
        for agent in changes.deaths {
            recorder.agent_died(world, agent)?;
            tracing::warn!("agent {agent} died at t = {:.3} s", world.time());
            if options.on_agent_death == OnAgentDeath::Stop {
                exit = ExitReason::AgentDied {
                    agent,
                    time: world.time(),
                };
            }
        }
        for agent in changes.rejoins {
            recorder.agent_rejoined(world, agent)?;
            tracing::warn!("agent {agent} rejoined at t = {:.3} s", world.time());
        }
        match exchanged {
            Exchange::Stopped => exit = ExitReason::Stopped,
            Exchange::Stalled { agent, waited_s } => {
                exit = ExitReason::AgentStalled {
                    agent,
                    time: world.time(),
                    waited_s,
                };
            }
            Exchange::Commands => {}
        }
        if exit != ExitReason::Completed {
            break;
        }
        world.step(team.commands());
        recorder.after_tick(world);
        if k % 500 == 0 {
            bar.set_position(k);
        }
    }
    bar.finish_and_clear();
    Ok(exit)
}

/// The first half of a tick: the world senses, the team steps on it (the caller then
/// applies `team.commands()` with `world.step`). Returns what every agent measured too.
pub fn exchange(
    world: &mut World,
    team: &mut dyn Team,
    tick: u64,
    stop: &AtomicBool,
) -> Result<(Exchange, Vec<Measurements>), TeamError> {
    team.observe_truth(world);
    let measurements = world.sense();
    let inputs = TickInputs {
        tick,
        measurements: &measurements,
        stop,
    };
    Ok((team.exchange(inputs)?, measurements))
}
