//! The in-process lockstep driver: the world and every agent in one process, no IPC.
//! At tick k every agent steps on its own measurements of tick k and its neighbours'
//! broadcasts of tick k − 1, then the world applies all commands for one agent period.
//! The multi-process runtime follows the same schedule, so both give the same numbers.

mod mcap_log;
mod recorder;
mod summary;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use agent_pipeline::{Agent, AgentState, Measurements, boot_agent};
use rigidity::Vec3;
use scenario::{ConfigError, Scenario, StartReport, start_report};
use world::{ObstacleMap, World};

pub use mcap_log::MCAP_CHANNELS;
pub use recorder::{
    AGENT_QUANTITIES, RIGIDITY_COLUMNS, Recorder, TRUTH_QUANTITIES, WEIGHT_QUANTITIES,
};
pub use summary::{MessageStats, Summary, percentile};

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Csv { path: PathBuf, source: csv::Error },
    #[error("{path}: {reason}")]
    Mcap { path: PathBuf, reason: String },
    #[error("the run diverged (non-finite state) at t = {time:.3} s; files written to {dir}")]
    Diverged { time: f64, dir: PathBuf },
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
    let obstacles = ObstacleMap::new(&scenario.world, scenario.weights.safe_clearance);
    start_report(scenario, &obstacles)
}

/// World and agents in lockstep.
pub struct Simulation {
    world: World,
    agents: Vec<Agent>,
    broadcasts: Vec<AgentState>,
    commands: Vec<Vec3>,
    measurements: Vec<Measurements>,
    dt: f64,
}

impl Simulation {
    pub fn new(scenario: &Scenario) -> Self {
        let agents: Vec<Agent> = (0..scenario.n())
            .map(|id| boot_agent(scenario, id))
            .collect();
        Self {
            world: World::new(scenario),
            broadcasts: agents.iter().map(|a| *a.state()).collect(),
            commands: vec![Vec3::zeros(); scenario.n()],
            measurements: Vec::new(),
            agents,
            dt: 1.0 / scenario.rates.agent_hz,
        }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The states every agent broadcast at the end of the last tick.
    pub fn broadcasts(&self) -> &[AgentState] {
        &self.broadcasts
    }

    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// What every agent measured at the last tick.
    pub fn measurements(&self) -> &[Measurements] {
        &self.measurements
    }

    /// The commands of the last tick.
    pub fn commands(&self) -> &[Vec3] {
        &self.commands
    }

    /// Whether every robot and every broadcast state is finite (a run that diverged is not).
    pub fn is_finite(&self) -> bool {
        all_finite(&self.world, &self.broadcasts)
    }

    /// One agent period: sense, step every agent on the previous tick's broadcasts,
    /// apply the commands.
    pub fn tick(&mut self) {
        self.measurements = self.world.sense();
        let previous = std::mem::take(&mut self.broadcasts);
        for ((agent, m), command) in self
            .agents
            .iter_mut()
            .zip(&self.measurements)
            .zip(&mut self.commands)
        {
            let out = agent.step(self.dt, m, &previous);
            *command = out.command;
            self.broadcasts.push(out.state);
        }
        self.world.step(&self.commands);
    }
}

/// Whether every robot and every agent state is finite; a run that diverged is not.
pub fn all_finite(world: &World, states: &[AgentState]) -> bool {
    let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
    world.positions().iter().all(finite)
        && states
            .iter()
            .all(|s| finite(&s.position) && finite(&s.eigenvector) && s.lambda7_hat.is_finite())
}

/// Where a run's files go and how it reports progress.
pub struct RunOptions<'a> {
    pub out_dir: &'a Path,
    pub progress: bool,
    /// Set (e.g. by a Ctrl-C handler) to end the run early; the files are still written.
    pub stop: &'a AtomicBool,
}

/// Runs a checked scenario to its end (or until `stop`), writing the run directory.
pub fn run(scenario: &Scenario, options: &RunOptions) -> Result<Summary, SimError> {
    let started = Instant::now();
    std::fs::create_dir_all(options.out_dir).map_err(|source| SimError::Io {
        path: options.out_dir.to_owned(),
        source,
    })?;
    let mut sim = Simulation::new(scenario);
    let mut recorder = Recorder::create(scenario, options.out_dir, "in-process", None)?;
    let ticks = (scenario.duration * scenario.rates.agent_hz).round() as u64;
    let log_every = (scenario.rates.agent_hz / scenario.rates.log_hz).round() as u64;
    let bar = if options.progress {
        indicatif::ProgressBar::new(ticks)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut exit = ExitReason::Completed;
    for k in 0..ticks {
        if options.stop.load(Ordering::Relaxed) {
            exit = ExitReason::Stopped;
            break;
        }
        if k % log_every == 0 {
            if !sim.is_finite() {
                exit = ExitReason::Diverged(sim.world().time());
                break;
            }
            recorder.log(sim.world(), sim.broadcasts(), sim.commands())?;
        }
        sim.tick();
        recorder.after_tick(sim.world());
        if k % 500 == 0 {
            bar.set_position(k);
        }
    }
    bar.finish_and_clear();
    let summary = recorder.finish(sim.world(), started.elapsed().as_secs_f64(), &exit, None)?;
    match exit {
        ExitReason::Diverged(time) => Err(SimError::Diverged {
            time,
            dir: options.out_dir.to_owned(),
        }),
        _ => Ok(summary),
    }
}

/// UTC date and time of now: (year, month, day, hour, minute, second).
fn utc_now() -> (i64, i64, i64, i64, i64, i64) {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day, rem / 3600, rem % 3600 / 60, rem % 60)
}

/// `YYYYMMDDTHHMMSSZ` of now, for run directory names.
pub fn utc_stamp() -> String {
    let (y, mo, d, h, mi, s) = utc_now();
    format!("{y:04}{mo:02}{d:02}T{h:02}{mi:02}{s:02}Z")
}

/// `YYYY-MM-DDTHH:MM:SSZ` of now.
pub fn utc_iso() -> String {
    let (y, mo, d, h, mi, s) = utc_now();
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}Z")
}

/// `runs/<scenario>-<UTC timestamp>[-<run id>]/`.
pub fn default_run_dir(scenario: &str, run_id: Option<&str>) -> PathBuf {
    let mut name = format!("{scenario}-{}", utc_stamp());
    if let Some(id) = run_id {
        name.push('-');
        name.push_str(id);
    }
    Path::new("runs").join(name)
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExitReason {
    Completed,
    /// Stopped early on request (Ctrl-C).
    Stopped,
    /// A non-finite state appeared at this time.
    Diverged(f64),
    /// An agent process died and the run was ended (multi-process runs).
    AgentDied {
        agent: usize,
        time: f64,
    },
}

impl ExitReason {
    pub fn describe(&self) -> String {
        match self {
            Self::Completed => "completed".to_owned(),
            Self::Stopped => "stopped".to_owned(),
            Self::Diverged(t) => format!("diverged at t = {t:.3} s"),
            Self::AgentDied { agent, time } => format!("agent {agent} died at t = {time:.3} s"),
        }
    }
}
