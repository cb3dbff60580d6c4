//! Driving a run: the one drive loop ([`drive`]) over a [`Team`], and the in-process team
//! (every agent's `step` called directly, no IPC). The multi-process runtime implements
//! [`Team`] over iceoryx2 and goes through the same loop, so both give the same numbers.

pub mod batch;
pub mod check;
mod drive;
mod recorder;
mod team;

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use rundir::{ExitReason, RunDirError, Summary};
use scenario::{ConfigError, Scenario, StartReport, start_report};
use world::{ObstacleMap, World};

pub use drive::{DriveError, DriveOptions, OnAgentDeath, all_finite, drive};
pub use recorder::Recorder;
pub use team::{
    Exchange, InProcessTeam, OracleTeam, Stall, Team, TeamChanges, TeamError, TickInputs,
};

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Record(#[from] RunDirError),
    #[error(transparent)]
    Drive(#[from] DriveError),
}

/// Loads a scenario (with `--set` overrides) and runs every check, including those that
/// need the obstacles: what `swarm check` does.
pub fn load_checked(
    path: &Path,
    overrides: &[String],
) -> Result<(Scenario, StartReport), ConfigError> {
    let scenario = Scenario::load(path, overrides)?;
    let report = check_start(&scenario)?;
    Ok((scenario, report))
}

/// The start checks of [`start_report`] against this scenario's obstacles.
pub fn check_start(scenario: &Scenario) -> Result<StartReport, ConfigError> {
    let obstacles = ObstacleMap::new(&scenario.world, scenario.weights.obstacle_reach());
    start_report(scenario, &obstacles)
}

/// World and the in-process team, stepped one tick at a time (benchmarks, tests).
pub struct Simulation {
    world: World,
    team: InProcessTeam,
    never: AtomicBool,
}

impl Simulation {
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            world: World::new(scenario),
            team: InProcessTeam::new(scenario),
            never: AtomicBool::new(false),
        }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn team(&self) -> &InProcessTeam {
        &self.team
    }

    /// Whether every robot and every broadcast state is finite.
    pub fn is_finite(&self) -> bool {
        all_finite(&self.world, self.team.states())
    }

    /// One agent period, as the drive loop does it (without logging): sense, step every
    /// agent on the previous tick's broadcasts, apply the commands. Returns what every
    /// agent measured.
    pub fn tick(&mut self) -> Vec<agent_pipeline::Measurements> {
        let tick = self.world.tick();
        let (_, measurements) = drive::exchange(&mut self.world, &mut self.team, tick, &self.never)
            .expect("the in-process team never fails");
        self.world.step(self.team.commands());
        measurements
    }
}

/// Where a run's files go and how it reports progress.
pub struct RunOptions<'a> {
    pub out_dir: &'a Path,
    pub progress: bool,
    /// Set (e.g. by a Ctrl-C handler) to end the run early; the files are still written.
    pub stop: &'a AtomicBool,
    /// Where every message of `run.mcap` is mirrored as it is written (the live view).
    pub live: Option<Arc<dyn rundir::LiveSink>>,
    /// Simulated seconds per wall-clock second, at most (`Some(1.0)`: real time, for a live
    /// view); `None` runs as fast as the machine allows. The numbers do not depend on it.
    pub pace: Option<f64>,
}

impl<'a> RunOptions<'a> {
    /// A run into `out_dir` with no progress bar, no live view and no pacing (a batch, a
    /// test, a binding): only `stop` ends it early.
    pub fn quiet(out_dir: &'a Path, stop: &'a AtomicBool) -> Self {
        Self {
            out_dir,
            progress: false,
            stop,
            live: None,
            pace: None,
        }
    }
}

/// Runs a checked scenario in this process to its end (or until `stop`), writing the
/// run directory.
pub fn run(scenario: &Scenario, options: &RunOptions) -> Result<Summary, SimError> {
    scenario.refuse_world_kill("swarm sim")?;
    let started = Instant::now();
    let mut recorder = Recorder::create(
        scenario,
        options.out_dir,
        rundir::RunMode::InProcess,
        None,
        options.live.clone(),
    )?;
    let mut world = World::new(scenario);
    let mut team: Box<dyn Team> = if scenario.estimator.mode == scenario::EstimatorMode::Oracle {
        Box::new(OracleTeam::new(scenario))
    } else {
        Box::new(InProcessTeam::new(scenario))
    };
    let exit = drive(
        &mut world,
        &mut recorder,
        team.as_mut(),
        &DriveOptions {
            stop: options.stop,
            progress: options.progress,
            // A scripted kill is meant: the run goes on with the others.
            on_agent_death: if scenario::FaultScript::scripts_a_kill(scenario.faults.as_slice()) {
                OnAgentDeath::Continue
            } else {
                OnAgentDeath::Stop
            },
            duration: scenario.duration,
            agent_hz: scenario.rates.agent_hz,
            log_hz: scenario.rates.log_hz,
        },
        &mut |world| {
            if let Some(speed) = options.pace {
                let due = started + Duration::from_secs_f64(world.time() / speed);
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
            }
        },
    )?;
    let summary = recorder.finish(&world, started.elapsed().as_secs_f64(), &exit, None)?;
    match exit {
        ExitReason::Diverged(time) => Err(SimError::Record(RunDirError::Diverged {
            time,
            dir: options.out_dir.to_owned(),
        })),
        _ => Ok(summary),
    }
}
