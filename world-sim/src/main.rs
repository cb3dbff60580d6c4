//! `world-sim`: the only holder of ground truth in a multi-process run. It integrates the
//! quadrotors, publishes each agent's measurements, applies each agent's command, watches
//! that every agent process is alive, and records the run directory.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use agent_pipeline::AgentState;
use anyhow::{Context, Result, anyhow, bail};
use clap::{Parser, ValueEnum};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rigidity::Vec3;
use scenario::Scenario;
use sim::{ExitReason, MessageStats, Recorder};
use wire::{BOOT_TICK, CmdMsg, Ipc, Run, SenseMsg, StateMsg, TruthMsg};
use world::World;

/// How often a waiting world-sim checks that the agent processes are alive; well under
/// the 1 s in which a dead agent must be noticed.
const LIVENESS_PERIOD: Duration = Duration::from_millis(200);

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Tick k's measurements go out only after every live agent's command for k − 1:
    /// deterministic, as fast as the machine allows, same numbers as `swarm sim`.
    Lockstep,
    /// Tick on the wall clock; agents step at their own rate on the latest data.
    Realtime,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum OnAgentDeath {
    /// End the run (logs flushed, exit status 3).
    Stop,
    /// Keep going without it; its robot hovers.
    Continue,
}

#[derive(Parser)]
#[command(
    name = "world-sim",
    version,
    about = "The rigidswarm world: quadrotor physics, range/bearing/line-of-sight sensing and the run recorder, over iceoryx2",
    long_about = "The world of a multi-process rigidswarm run: integrates the quadrotors (RK4), publishes \
each agent's measurements gated by range and line of sight, applies each agent's command, notices \
within 1 s when an agent process dies (its robot then hovers), and writes the run directory \
(config.toml, rigidity.csv, events.csv, summary.json with messages_dropped, messages_late, \
loop_jitter_p50_us/p99_us). Normally started by scripts/launch.sh.\n\n\
Exit status: 0 completed, 1 failed (IPC error, diverged, agents never ready), 2 bad flags or \
config, 3 ended because an agent died (--on-agent-death stop), 4 stopped by SIGINT/SIGTERM \
(files written)."
)]
struct Args {
    /// Scenario TOML.
    #[arg(long, required_unless_present = "cleanup")]
    config: Option<PathBuf>,
    /// Run id shared by every process of the run (default: unique per launch).
    #[arg(long)]
    run_id: Option<String>,
    #[arg(long, value_enum, default_value = "lockstep")]
    mode: Mode,
    /// Simulated seconds (same as --set duration=S).
    #[arg(long)]
    duration: Option<f64>,
    /// Seed of every random source (same as --set seed=N).
    #[arg(long)]
    seed: Option<u64>,
    /// Run directory (default runs/<scenario>-<UTC time>-<run id>/).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Override any config key by its dotted path, repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// What to do when an agent process dies.
    #[arg(long, value_enum, default_value = "stop")]
    on_agent_death: OnAgentDeath,
    /// How long to wait for every agent to boot, seconds.
    #[arg(long, default_value_t = 60.0)]
    startup_timeout: f64,
    /// Print the number of agents of --config and exit (for launchers).
    #[arg(long)]
    print_agents: bool,
    /// Remove the resources of dead nodes of earlier runs (all runs, or --run-id) through
    /// iceoryx2, report what is left, and exit.
    #[arg(long)]
    cleanup: bool,
    /// Log level: error, warn, info, debug, trace.
    #[arg(long, default_value = "warn")]
    log_level: String,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    wire::init_logging(&args.log_level);
    match run(&args) {
        Ok(code) => std::process::ExitCode::from(code),
        Err(e) => {
            eprintln!("world-sim: error: {e:#}");
            let bad_input = e.downcast_ref::<scenario::ConfigError>().is_some()
                || e.downcast_ref::<wire::WireError>().is_some_and(|w| {
                    matches!(
                        w,
                        wire::WireError::RunId(_) | wire::WireError::TooManyAgents { .. }
                    )
                });
            std::process::ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}

fn cleanup(run_id: Option<&str>) -> Result<u8> {
    let ids = match run_id {
        Some(id) => vec![id.to_owned()],
        None => wire::runs_with_leftovers()?,
    };

    for id in ids {
        let run = Run::new(&id, 0)?;
        let alive = wire::list_nodes(run.config())?
            .iter()
            .filter(|n| n.alive)
            .count();
        let left = wire::close_run(run.config(), &run.prefix())?;

        println!(
            "run {id}: {alive} node(s) alive; {} file(s) left",
            left.len()
        );
        for path in left {
            println!("  {}", path.display());
        }
    }
    Ok(0)
}

/// One agent as world-sim sees it.
struct AgentLink {
    sense: Publisher<Ipc, SenseMsg, ()>,
    cmd: Subscriber<Ipc, CmdMsg, ()>,
    state: Subscriber<Ipc, StateMsg, ()>,
    wake: Notifier<Ipc>,
    alive: bool,
    /// Latest command and the tick it answers.
    command: Vec3,
    command_tick: i64,
    /// Latest state broadcast.
    latest: Option<StateMsg>,
}

impl AgentLink {
    fn drain(&mut self) -> Result<(u64, bool)> {
        let (mut count, mut newer) = (0, false);
        while let Some(sample) = self
            .cmd
            .receive()
            .map_err(|e| anyhow!("receive cmd: {e:?}"))?
        {
            if sample.tick > self.command_tick {
                self.command = sample.velocity();
                self.command_tick = sample.tick;
                newer = true;
            }
            count += 1;
        }
        while let Some(sample) = self
            .state
            .receive()
            .map_err(|e| anyhow!("receive state: {e:?}"))?
        {
            self.latest = Some(*sample);
        }
        Ok((count, newer))
    }
}

struct Runtime {
    /// Owns the ports' node; kept for the whole run.
    _node: Node<Ipc>,
    run: Run,
    agents: Vec<AgentLink>,
    listener: Listener<Ipc>,
    truth: Publisher<Ipc, TruthMsg, ()>,
    last_liveness: Instant,
}

impl Runtime {
    /// Agents whose process is gone (node dead or never there any more); their stale
    /// resources are removed through iceoryx2.
    fn newly_dead(&mut self) -> Result<Vec<usize>> {
        self.last_liveness = Instant::now();
        let nodes = wire::list_nodes(self.run.config())?;
        let mut dead = Vec::new();
        for (i, a) in self.agents.iter_mut().enumerate() {
            let name = format!("agent-{i}");
            if a.alive && !nodes.iter().any(|node| node.alive && node.name == name) {
                a.alive = false;
                a.command = Vec3::zeros();
                dead.push(i);
            }
        }
        if !dead.is_empty() {
            let removed = wire::remove_dead_nodes(self.run.config())?;
            tracing::warn!(?dead, removed, "agent process(es) died");
        }
        Ok(dead)
    }

    fn states(&self) -> Vec<AgentState> {
        self.agents
            .iter()
            .filter_map(|a| a.latest.map(|s| s.to_state()))
            .collect()
    }

    fn shutdown(&self, tick: i64) {
        for a in self.agents.iter().filter(|a| a.alive) {
            let _ = a.sense.send_copy(SenseMsg::shutdown(tick));
            let _ = a.wake.notify();
        }
    }
}

fn open(run: Run, n: usize) -> Result<Runtime> {
    let owned_node = run.node("world-sim")?;
    let node = &owned_node;
    let mut agents = Vec::with_capacity(n);
    for i in 0..n {
        agents.push(AgentLink {
            sense: run
                .sense(node, i)?
                .publisher_builder()
                .create()
                .map_err(|e| anyhow!("sense publisher {i}: {e:?}"))?,
            cmd: run
                .cmd(node, i)?
                .subscriber_builder()
                .create()
                .map_err(|e| anyhow!("cmd subscriber {i}: {e:?}"))?,
            state: run
                .state(node, i)?
                .subscriber_builder()
                .create()
                .map_err(|e| anyhow!("state subscriber {i}: {e:?}"))?,
            wake: run
                .agent_wake(node, i)?
                .notifier_builder()
                .create()
                .map_err(|e| anyhow!("wake notifier {i}: {e:?}"))?,
            alive: true,
            command: Vec3::zeros(),
            command_tick: i64::MIN,
            latest: None,
        });
    }
    let listener = run
        .world_wake(node)?
        .listener_builder()
        .create()
        .map_err(|e| anyhow!("world listener: {e:?}"))?;
    let truth = run
        .truth(node)?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow!("truth publisher: {e:?}"))?;
    Ok(Runtime {
        _node: owned_node,
        run,
        agents,
        listener,
        truth,
        last_liveness: Instant::now(),
    })
}

fn run(args: &Args) -> Result<u8> {
    if args.cleanup {
        return cleanup(args.run_id.as_deref());
    }
    let config = args.config.as_ref().expect("clap requires --config");
    let overrides = scenario::with_run_flags(&args.overrides, args.duration, args.seed);
    let (scenario, _) = sim::load_checked(config, &overrides)?;
    if args.print_agents {
        println!("{}", scenario.n());
        return Ok(0);
    }
    let run_id = args.run_id.clone().unwrap_or_else(wire::default_run_id);
    let run = Run::new(&run_id, scenario.n())?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| sim::default_run_dir(&scenario.name, Some(&run_id)));

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("install signal handler")?;
    }
    std::fs::create_dir_all(&out).with_context(|| format!("create {}", out.display()))?;
    let mut rt = open(run, scenario.n())?;
    eprintln!(
        "world-sim: run {run_id}, {} agents, {} mode, run directory {}",
        scenario.n(),
        if args.mode == Mode::Lockstep {
            "lockstep"
        } else {
            "realtime"
        },
        out.display()
    );

    wait_for_boot(&mut rt, args, &stop)?;
    if stop.load(Ordering::Relaxed) {
        rt.shutdown(0);
        return Ok(4);
    }
    let started = Instant::now();
    let mode = if args.mode == Mode::Lockstep {
        "lockstep"
    } else {
        "realtime"
    };
    let mut recorder = Recorder::create(&scenario, &out, mode, Some(&run_id))?;
    let mut world = World::new(&scenario);
    let outcome = match args.mode {
        Mode::Lockstep => lockstep(&mut rt, &scenario, &mut world, &mut recorder, args, &stop),
        Mode::Realtime => realtime(&mut rt, &scenario, &mut world, &mut recorder, args, &stop),
    };
    rt.shutdown(world.tick() as i64);
    let (exit, stats) = outcome?;
    let summary = recorder.finish(&world, started.elapsed().as_secs_f64(), &exit, Some(stats))?;
    if let Err(e) = report::report(&out) {
        eprintln!("world-sim: plots not written: {e}");
    }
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
    Ok(match exit {
        ExitReason::Completed => 0,
        ExitReason::Diverged(_) => 1,
        ExitReason::AgentDied { .. } => 3,
        ExitReason::Stopped => 4,
    })
}

/// Waits until every agent has broadcast its boot state and said "ready".
fn wait_for_boot(rt: &mut Runtime, args: &Args, stop: &AtomicBool) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs_f64(args.startup_timeout.max(0.1));
    loop {
        for a in rt.agents.iter_mut() {
            a.drain()?;
        }
        if rt
            .agents
            .iter()
            .all(|a| a.command_tick == BOOT_TICK && a.latest.is_some())
        {
            return Ok(());
        }
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        if Instant::now() > deadline {
            let missing: Vec<usize> = (0..rt.agents.len())
                .filter(|&i| rt.agents[i].command_tick != BOOT_TICK)
                .collect();
            bail!(
                "agents {missing:?} did not boot within {} s",
                args.startup_timeout
            );
        }
        wire::wait(&rt.listener, Duration::from_millis(100))?;
    }
}

fn publish_tick(rt: &mut Runtime, world: &mut World, notify: bool) -> Result<()> {
    let measurements = world.sense();
    for (a, m) in rt.agents.iter().zip(&measurements) {
        if a.alive {
            a.sense
                .send_copy(SenseMsg::from_measurements(m))
                .map_err(|e| anyhow!("send sense: {e:?}"))?;
            if notify {
                a.wake
                    .notify()
                    .map_err(|e| anyhow!("notify agent: {e:?}"))?;
            }
        }
    }
    Ok(())
}

fn handle_deaths(
    rt: &mut Runtime,
    recorder: &mut Recorder,
    world: &World,
    args: &Args,
) -> Result<Option<ExitReason>> {
    for agent in rt.newly_dead()? {
        recorder.event(
            world.time(),
            "agent crash",
            format!("agent {agent} process died; its robot hovers"),
        );
        recorder.agent_died(agent);
        eprintln!("world-sim: agent {agent} died at t = {:.3} s", world.time());
        if args.on_agent_death == OnAgentDeath::Stop {
            return Ok(Some(ExitReason::AgentDied {
                agent,
                time: world.time(),
            }));
        }
    }
    Ok(None)
}

/// Logs at the log rate; a non-finite state ends the run as diverged (files still written).
fn log_if_due(
    rt: &Runtime,
    world: &World,
    recorder: &mut Recorder,
    log_every: u64,
) -> Result<Option<ExitReason>> {
    if world.tick().is_multiple_of(log_every) {
        let states = rt.states();
        if !sim::all_finite(world, &states) {
            return Ok(Some(ExitReason::Diverged(world.time())));
        }
        let commands: Vec<Vec3> = rt.agents.iter().map(|a| a.command).collect();
        recorder.log(world, &states, &commands)?;
        let _ = rt.truth.send_copy(TruthMsg::new(
            world.tick() as i64,
            world.time(),
            &world.positions(),
            world.references(),
        ));
    }
    Ok(None)
}

fn lockstep(
    rt: &mut Runtime,
    scenario: &Scenario,
    world: &mut World,
    recorder: &mut Recorder,
    args: &Args,
    stop: &AtomicBool,
) -> Result<(ExitReason, MessageStats)> {
    let ticks = (scenario.duration * scenario.rates.agent_hz).round() as u64;
    let log_every = (scenario.rates.agent_hz / scenario.rates.log_hz).round() as u64;
    let mut late = 0;
    for k in 0..ticks {
        if stop.load(Ordering::Relaxed) {
            return Ok((ExitReason::Stopped, stats(0, late, &[])));
        }
        if let Some(exit) = log_if_due(rt, world, recorder, log_every)? {
            return Ok((exit, stats(0, late, &[])));
        }
        publish_tick(rt, world, true)?;
        let tick = k as i64;
        // Every live agent's command for tick k, event-driven; a periodic liveness check
        // notices a dead agent within LIVENESS_PERIOD.
        loop {
            let mut waiting = false;
            for a in rt.agents.iter_mut().filter(|a| a.alive) {
                a.drain()?;
                waiting |= a.command_tick < tick;
                if a.command_tick > tick {
                    late += 1;
                }
            }
            if !waiting {
                break;
            }
            if stop.load(Ordering::Relaxed) {
                return Ok((ExitReason::Stopped, stats(0, late, &[])));
            }
            if rt.last_liveness.elapsed() >= LIVENESS_PERIOD
                && let Some(exit) = handle_deaths(rt, recorder, world, args)?
            {
                return Ok((exit, stats(0, late, &[])));
            }
            wire::wait(&rt.listener, LIVENESS_PERIOD)?;
        }
        rt.last_liveness = Instant::now();
        let commands: Vec<Vec3> = rt
            .agents
            .iter()
            .map(|a| if a.alive { a.command } else { Vec3::zeros() })
            .collect();
        world.step(&commands);
        recorder.after_tick(world);
    }
    Ok((ExitReason::Completed, stats(0, late, &[])))
}

fn realtime(
    rt: &mut Runtime,
    scenario: &Scenario,
    world: &mut World,
    recorder: &mut Recorder,
    args: &Args,
    stop: &AtomicBool,
) -> Result<(ExitReason, MessageStats)> {
    let ticks = (scenario.duration * scenario.rates.agent_hz).round() as u64;
    let log_every = (scenario.rates.agent_hz / scenario.rates.log_hz).round() as u64;
    let period = Duration::from_secs_f64(1.0 / scenario.rates.agent_hz);
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| anyhow!("waitset: {e:?}"))?;
    let interval = waitset
        .attach_interval(period)
        .map_err(|e| anyhow!("interval: {e:?}"))?;
    let mut counters = (0u64, 0u64);
    let mut jitter_us: Vec<f64> = Vec::with_capacity(ticks as usize);
    let start = Instant::now();
    let mut last_wake: Option<f64> = None;
    let mut result: Result<ExitReason> = Ok(ExitReason::Completed);
    let mut k = 0u64;
    waitset
        .wait_and_process(|attachment| {
            if !attachment.has_event_from(&interval) {
                return CallbackProgression::Continue;
            }
            if stop.load(Ordering::Relaxed) {
                result = Ok(ExitReason::Stopped);
                return CallbackProgression::Stop;
            }
            // The world ticks on the wall clock: every tick due by now runs (a late
            // wake-up catches up instead of slowing simulated time). Loop jitter: how far
            // the time between two wake-ups is from the period.
            let now = start.elapsed().as_secs_f64();
            if let Some(previous) = last_wake.replace(now) {
                jitter_us.push(((now - previous) - period.as_secs_f64()).abs() * 1e6);
            }
            let due = ((now / period.as_secs_f64()).floor() as u64 + 1).min(ticks);
            while k < due {
                match realtime_tick(rt, world, recorder, args, k, log_every, &mut counters) {
                    Ok(None) => k += 1,
                    Ok(Some(exit)) => {
                        result = Ok(exit);
                        return CallbackProgression::Stop;
                    }
                    Err(e) => {
                        result = Err(e);
                        return CallbackProgression::Stop;
                    }
                }
            }
            if k >= ticks {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        })
        .map_err(|e| anyhow!("waitset: {e:?}"))?;
    Ok((result?, stats(counters.0, counters.1, &jitter_us)))
}

/// One realtime tick: apply the latest commands (counting dropped and late ones), check
/// liveness, log, publish the measurements, step the world.
fn realtime_tick(
    rt: &mut Runtime,
    world: &mut World,
    recorder: &mut Recorder,
    args: &Args,
    k: u64,
    log_every: u64,
    (dropped, late): &mut (u64, u64),
) -> Result<Option<ExitReason>> {
    let tick = k as i64;
    for a in rt.agents.iter_mut().filter(|a| a.alive) {
        let (_, newer) = a.drain()?;
        // A command is due for the previous tick's measurements: none new at all is a
        // dropped message, one answering an older tick a late one.
        if tick > 0 {
            if !newer {
                *dropped += 1;
            } else if a.command_tick < tick - 1 {
                *late += 1;
            }
        }
    }
    if rt.last_liveness.elapsed() >= LIVENESS_PERIOD
        && let Some(exit) = handle_deaths(rt, recorder, world, args)?
    {
        return Ok(Some(exit));
    }
    if let Some(exit) = log_if_due(rt, world, recorder, log_every)? {
        return Ok(Some(exit));
    }
    publish_tick(rt, world, false)?;
    let commands: Vec<Vec3> = rt
        .agents
        .iter()
        .map(|a| if a.alive { a.command } else { Vec3::zeros() })
        .collect();
    world.step(&commands);
    recorder.after_tick(world);
    Ok(None)
}

fn stats(dropped: u64, late: u64, jitter_us: &[f64]) -> MessageStats {
    MessageStats {
        messages_dropped: dropped,
        messages_late: late,
        loop_jitter_p50_us: if jitter_us.is_empty() {
            0.0
        } else {
            sim::percentile(jitter_us, 0.5)
        },
        loop_jitter_p99_us: if jitter_us.is_empty() {
            0.0
        } else {
            sim::percentile(jitter_us, 0.99)
        },
    }
}
