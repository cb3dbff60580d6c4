//! `agent`: one robot's estimator-controller pipeline as its own process. It subscribes
//! to its own measurements and to the other agents' state topics, uses a neighbour's
//! broadcast only while the link to it is sensed (the pipeline's rule), publishes its state
//! and its command, and never opens the truth topic.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use agent_pipeline::{Agent, AgentState, boot_agent};
use anyhow::{Context, Result, bail};
use clap::{Parser, ValueEnum};
use iceoryx2::prelude::*;
use scenario::Scenario;
use wire::{BOOT_TICK, CmdMsg, Run, StateMsg};

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Step once per measurement message, on the neighbours' states of the previous tick.
    Lockstep,
    /// Step at `--rate-hz` on the latest measurements and states, as a robot does.
    Realtime,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum EstimatorArg {
    Paper,
    Projected,
}

#[derive(Parser)]
#[command(
    name = "agent",
    version,
    about = "One rigidswarm robot: position estimator, PI consensus, eigenvector estimator and controller, over iceoryx2",
    long_about = "One rigidswarm robot as its own process. It subscribes to its measurements \
(rigidswarm/<run>/agent/<id>/sense) and to the other agents' states, publishes its state and its \
velocity command, and uses a neighbour's state only while the link to it is sensed. It never opens \
the truth topic. Normally started by scripts/launch.sh, with world-sim running under the same \
--run-id. Exits 0 when world-sim ends the run, 2 on bad flags or config, 1 on an IPC failure."
)]
struct Args {
    /// Scenario TOML (the same file world-sim runs).
    #[arg(long)]
    config: PathBuf,
    /// This agent's index in the scenario's agent list.
    #[arg(long)]
    id: usize,
    /// Run id shared by every process of the run (names the iceoryx2 prefix and services).
    #[arg(long)]
    run_id: String,
    /// Lockstep or realtime; must match world-sim's --mode.
    #[arg(long, value_enum, default_value = "lockstep")]
    mode: Mode,
    /// Override agents.special (every process of the run must agree).
    #[arg(long, value_name = "ID")]
    special: Option<usize>,
    /// Apply the operator's velocity input ξ* from the measurements (default: when the
    /// scenario lists an operator for this agent).
    #[arg(long, conflicts_with = "no_operator")]
    operator: bool,
    /// Ignore any operator input.
    #[arg(long)]
    no_operator: bool,
    /// Step rate in realtime mode (default rates.agent_hz); in lockstep the world's tick
    /// sets the pace and the step is 1/rates.agent_hz.
    #[arg(long, value_name = "HZ")]
    rate_hz: Option<f64>,
    /// Override estimator.mode.
    #[arg(long, value_enum)]
    estimator: Option<EstimatorArg>,
    /// Override any config key (as `swarm sim --set`), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Log level: error, warn, info, debug, trace.
    #[arg(long, default_value = "warn")]
    log_level: String,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    wire::init_logging(&args.log_level);
    match run(&args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent {}: error: {e:#}", args.id);
            let bad_input = e.downcast_ref::<scenario::ConfigError>().is_some()
                || e.to_string().contains("run id");
            std::process::ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}

fn load(args: &Args) -> Result<Scenario> {
    let mut overrides = args.overrides.clone();
    if let Some(s) = args.special {
        overrides.push(format!("agents.special={s}"));
    }
    if let Some(e) = args.estimator {
        overrides.push(format!(
            "estimator.mode={}",
            if e == EstimatorArg::Paper {
                "paper"
            } else {
                "projected"
            }
        ));
    }
    let scenario = Scenario::load(&args.config, &overrides)?;
    if args.id >= scenario.n() {
        bail!(
            "--id {} is not an agent of a {}-agent scenario",
            args.id,
            scenario.n()
        );
    }
    Ok(scenario)
}

/// The latest few states of one neighbour, so that the one of an exact tick can be found.
#[derive(Default)]
struct History(Vec<StateMsg>);

impl History {
    fn push(&mut self, s: StateMsg) {
        if self.0.len() == 8 {
            self.0.remove(0);
        }
        self.0.push(s);
    }
    fn at(&self, tick: i64) -> Option<&StateMsg> {
        self.0.iter().rev().find(|s| s.tick == tick)
    }
    fn latest(&self) -> Option<&StateMsg> {
        self.0.last()
    }
}

fn run(args: &Args) -> Result<()> {
    let scenario = load(args)?;
    let n = scenario.n();
    let id = args.id;
    let applies_operator = if args.operator {
        true
    } else if args.no_operator {
        false
    } else {
        scenario.is_operator(id)
    };
    let dt = 1.0 / scenario.rates.agent_hz;

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("install signal handler")?;
    }

    let run = Run::new(&args.run_id, n)?;
    let node = run.node(&format!("agent-{id}"))?;
    let sense = run
        .sense(&node, id)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("sense subscriber: {e:?}"))?;
    let cmd = run
        .cmd(&node, id)?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("cmd publisher: {e:?}"))?;
    let state_pub = run
        .state(&node, id)?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("state publisher: {e:?}"))?;
    let mut neighbours = Vec::new();
    for j in (0..n).filter(|&j| j != id) {
        let sub = run
            .state(&node, j)?
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("state subscriber {j}: {e:?}"))?;
        neighbours.push((j, sub, History::default()));
    }
    let wake = run
        .agent_wake(&node, id)?
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("wake listener: {e:?}"))?;
    let world = run
        .world_wake(&node)?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("world notifier: {e:?}"))?;

    let mut agent = boot_agent(&scenario, id);
    let publish = |state: &AgentState, tick: i64, command: &rigidity::Vec3| -> Result<()> {
        state_pub
            .send_copy(StateMsg::from_state(state, tick))
            .map_err(|e| anyhow::anyhow!("send state: {e:?}"))?;
        cmd.send_copy(CmdMsg::new(id, tick, command))
            .map_err(|e| anyhow::anyhow!("send cmd: {e:?}"))?;
        world
            .notify_with_custom_event_id(EventId::new(id))
            .map_err(|e| anyhow::anyhow!("notify world: {e:?}"))?;
        Ok(())
    };
    let drain_states = |neighbours: &mut Vec<(
        usize,
        iceoryx2::port::subscriber::Subscriber<wire::Ipc, StateMsg, ()>,
        History,
    )>|
     -> Result<()> {
        for (_, sub, history) in neighbours.iter_mut() {
            while let Some(sample) = sub
                .receive()
                .map_err(|e| anyhow::anyhow!("receive state: {e:?}"))?
            {
                history.push(*sample);
            }
        }
        Ok(())
    };
    let step = |agent: &mut Agent, sense: &wire::SenseMsg, states: Vec<AgentState>, dt: f64| {
        let mut m = sense.to_measurements();
        if !applies_operator {
            m.operator_input = rigidity::Vec3::zeros();
        }
        agent.step(dt, &m, &states)
    };

    // Boot handshake. Messages sent before a subscriber exists are lost, so the boot
    // state (what every neighbour uses at tick 0) is re-published until the first
    // measurements arrive, and "ready" (a command for BOOT_TICK) is sent only once this
    // agent holds every neighbour's boot state. World-sim starts when all are ready.
    let boot_state = *agent.state();
    let mut first: Option<wire::SenseMsg> = None;
    while first.is_none() {
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        state_pub
            .send_copy(StateMsg::from_state(&boot_state, BOOT_TICK))
            .map_err(|e| anyhow::anyhow!("send state: {e:?}"))?;
        drain_states(&mut neighbours)?;
        if neighbours.iter().all(|(_, _, h)| h.at(BOOT_TICK).is_some()) {
            cmd.send_copy(CmdMsg::new(id, BOOT_TICK, &rigidity::Vec3::zeros()))
                .map_err(|e| anyhow::anyhow!("send cmd: {e:?}"))?;
            world
                .notify_with_custom_event_id(EventId::new(id))
                .map_err(|e| anyhow::anyhow!("notify world: {e:?}"))?;
        }
        wire::wait(&wake, Duration::from_millis(50))?;
        if let Some(sample) = sense
            .receive()
            .map_err(|e| anyhow::anyhow!("receive sense: {e:?}"))?
        {
            first = Some(*sample);
        }
    }
    tracing::info!(id, run = args.run_id, "agent booted");
    let mut pending = first;

    match args.mode {
        Mode::Lockstep => loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            // Event-driven: wakes when world-sim signals new measurements; the timeout
            // only bounds how long a stop request waits.
            if pending.is_none() {
                wire::wait(&wake, Duration::from_millis(200))?;
            }
            loop {
                let msg = match pending.take() {
                    Some(m) => m,
                    None => match sense
                        .receive()
                        .map_err(|e| anyhow::anyhow!("receive sense: {e:?}"))?
                    {
                        Some(sample) => *sample,
                        None => break,
                    },
                };
                if msg.shutdown == 1 {
                    tracing::info!(id, "world-sim ended the run");
                    return Ok(());
                }
                drain_states(&mut neighbours)?;
                let previous = msg.tick - 1;
                let states: Vec<AgentState> = neighbours
                    .iter()
                    .filter_map(|(_, _, h)| h.at(previous).map(StateMsg::to_state))
                    .collect();
                let out = step(&mut agent, &msg, states, dt);
                publish(&out.state, msg.tick, &out.command)?;
            }
        },
        Mode::Realtime => {
            let rate = args.rate_hz.unwrap_or(scenario.rates.agent_hz);
            if !(rate.is_finite() && rate > 0.0) {
                bail!("--rate-hz {rate}: must be a positive number");
            }
            let period = Duration::from_secs_f64(1.0 / rate);
            let waitset = WaitSetBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<wire::Ipc>()
                .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
            let interval = waitset
                .attach_interval(period)
                .map_err(|e| anyhow::anyhow!("interval: {e:?}"))?;
            let mut latest: Option<wire::SenseMsg> = pending.take();
            let mut failure: Option<anyhow::Error> = None;
            let mut finished = false;
            waitset
                .wait_and_process(|attachment| {
                    if stop.load(Ordering::Relaxed) || finished {
                        return CallbackProgression::Stop;
                    }
                    if !attachment.has_event_from(&interval) {
                        return CallbackProgression::Continue;
                    }
                    let result = (|| -> Result<bool> {
                        while let Some(sample) = sense
                            .receive()
                            .map_err(|e| anyhow::anyhow!("receive sense: {e:?}"))?
                        {
                            if sample.shutdown == 1 {
                                return Ok(true);
                            }
                            latest = Some(*sample);
                        }
                        let _ = wake.try_wait(|_| {});
                        drain_states(&mut neighbours)?;
                        if let Some(msg) = &latest {
                            let states: Vec<AgentState> = neighbours
                                .iter()
                                .filter_map(|(_, _, h)| h.latest().map(StateMsg::to_state))
                                .collect();
                            let out = step(&mut agent, msg, states, 1.0 / rate);
                            publish(&out.state, msg.tick, &out.command)?;
                        }
                        Ok(false)
                    })();
                    match result {
                        Ok(true) => {
                            finished = true;
                            CallbackProgression::Stop
                        }
                        Ok(false) => CallbackProgression::Continue,
                        Err(e) => {
                            failure = Some(e);
                            CallbackProgression::Stop
                        }
                    }
                })
                .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
            match failure {
                Some(e) => Err(e),
                None => Ok(()),
            }
        }
    }
}
