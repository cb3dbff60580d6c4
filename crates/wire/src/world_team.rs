//! World-sim's half of a run, beside the agent's ([`crate::serve`]): the boot handshake,
//! the pacing of both time models, liveness and rejoins. In lockstep, tick k's
//! measurements go out and world-sim waits (event-driven) for every live agent's command
//! for k; in realtime, tick k goes out at its wall-clock time and the latest commands are
//! applied, counting the dropped and late ones.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use messages::compact::StateCodec;
use messages::{AgentState, Exchange, Measurements, Stall, TeamChanges, TickInputs, Vec3};

use crate::{
    AgentLink, BOOT_TICK, BridgeLinkWire, End, Mode, Run, SenseMsg, WireError, WorldPorts,
};

mod membership;

/// How often a waiting world-sim checks that the agent processes are alive; well under
/// the 1 s in which a dead agent must be noticed.
const LIVENESS_PERIOD: Duration = Duration::from_millis(200);
/// Lockstep: after this long waiting for a live agent's command, world-sim says which
/// agents it waits for, and again every [`STALL_REPORT_EVERY`].
const STALL_FIRST_REPORT: Duration = Duration::from_secs(2);
const STALL_REPORT_EVERY: Duration = Duration::from_secs(10);

/// How long a lockstep world-sim waits for a scripted restart's new process.
const REJOIN_WAIT: Duration = Duration::from_secs(30);

/// How long past a realtime tick's due time world-sim waits for a command still missing,
/// as a share of the agent period (docs/reference/processes.md, `agent`).
const COMMAND_GRACE: f64 = 0.9;

/// Realtime: [`messages::HOLD_AFTER_S`].
const HOLD_AFTER: Duration = Duration::from_millis((messages::HOLD_AFTER_S * 1000.0) as u64);

/// The agent processes of a run as world-sim drives them, over iceoryx2.
pub struct WorldTeam {
    run: Run,
    ports: WorldPorts,
    links: Vec<AgentLink>,
    mode: Mode,
    commands: Vec<Vec3>,
    /// Deaths, rejoins and stalls for the drive loop, since it last asked.
    changes: TeamChanges,
    last_liveness: Instant,
    // Realtime: the wall clock of tick 0, wake-ups and message counts.
    period: Duration,
    start: Option<Instant>,
    last_wake: Option<Instant>,
    jitter_us: Vec<f64>,
    dropped: u64,
    late: u64,
    /// Realtime: missed ticks after which a robot is held ([`HOLD_AFTER`]).
    hold_after_ticks: u64,
    /// When a dead agent's scripted restart is due ([`RestartScript`]), and the run's
    /// config hash (a restarted agent must agree with it).
    restarts: RestartScript,
    config_hash: u64,
    /// How the agents' states go on the wire.
    codec: StateCodec,
    /// Simulated time of the tick being exchanged.
    time: f64,
    /// A run across hosts: the latest link figures of this host's bridge.
    bridge_links: Vec<BridgeLinkWire>,
    /// The bridges seen on this host (node name, process id): a remote agent's node is
    /// its bridge's proxy.
    bridges: Vec<(String, i32)>,
    /// Lockstep: how long a live agent's command may keep the tick waiting before the
    /// run ends naming it (`None`: for ever).
    stall_timeout: Option<Duration>,
}

/// When agent `i`, dead since `t`, is scripted to restart (`None`: not scripted).
pub type RestartScript = Box<dyn Fn(usize, f64) -> Option<f64> + Send>;

impl WorldTeam {
    /// Lockstep: end the run when a live agent's command keeps a tick waiting this long.
    pub fn with_stall_timeout(mut self, timeout: Option<Duration>) -> Self {
        self.stall_timeout = timeout;
        self
    }

    pub fn new(
        run: Run,
        mut ports: WorldPorts,
        mode: Mode,
        agent_hz: f64,
        restarts: RestartScript,
        config_hash: u64,
        codec: StateCodec,
    ) -> Self {
        let links = std::mem::take(&mut ports.agents)
            .into_iter()
            .map(AgentLink::new)
            .collect::<Vec<_>>();
        Self {
            commands: vec![Vec3::zeros(); links.len()],
            links,
            run,
            ports,
            mode,
            changes: TeamChanges::default(),
            last_liveness: Instant::now(),
            period: Duration::from_secs_f64(1.0 / agent_hz),
            start: None,
            last_wake: None,
            jitter_us: Vec::new(),
            dropped: 0,
            late: 0,
            hold_after_ticks: ((HOLD_AFTER.as_secs_f64() * agent_hz).ceil() as u64).max(2),
            restarts,
            config_hash,
            codec,
            time: 0.0,
            bridge_links: Vec::new(),
            bridges: Vec::new(),
            stall_timeout: None,
        }
    }

    /// Every new broadcast on `agents/state` as its sender's latest; a dead agent's (its
    /// old process's leftovers, or a new process not yet admitted) is left out.
    fn drain_states(&mut self) -> Result<(), WireError> {
        while let Some(sample) = self
            .ports
            .states
            .receive()
            .map_err(crate::ipc_error("receive state"))?
        {
            // A malformed state (a bridge can carry any bytes of the right size) is
            // refused and counted with the dropped messages.
            let state = match sample.to_state(&self.codec) {
                Ok(state) => state,
                Err(e) => {
                    self.dropped += 1;
                    tracing::warn!("{e}: refused");
                    continue;
                }
            };
            if let Some(link) = self.links.get_mut(state.id).filter(|l| l.died_at.is_none()) {
                link.latest = Some(state);
            }
        }
        Ok(())
    }

    fn publish(&mut self, measurements: &[Measurements], notify: bool) -> Result<(), WireError> {
        for (link, m) in self.links.iter_mut().zip(measurements) {
            if link.alive {
                let mut msg = SenseMsg::from_measurements(m);
                msg.rejoin = u32::from(link.rejoin_pending);
                link.ports
                    .sense
                    .send_copy(msg)
                    .map_err(crate::ipc_error("send sense"))?;
                if notify {
                    link.ports
                        .wake
                        .notify()
                        .map_err(crate::ipc_error("notify agent"))?;
                }
            }
        }
        Ok(())
    }

    fn collect_commands(&mut self) {
        for (command, link) in self.commands.iter_mut().zip(&self.links) {
            *command = if link.alive && !link.held {
                link.command
            } else {
                Vec3::zeros()
            };
        }
    }

    fn lockstep(
        &mut self,
        tick: u64,
        measurements: &[Measurements],
        stop: &AtomicBool,
    ) -> Result<Exchange, WireError> {
        self.publish(measurements, true)?;
        let tick = tick as i64;
        let waiting_since = Instant::now();
        let mut next_report = STALL_FIRST_REPORT;
        // Every live agent's command for this tick, event-driven; a periodic liveness
        // check notices a dead agent within LIVENESS_PERIOD.
        loop {
            let mut waiting = false;
            for link in self.links.iter_mut().filter(|l| l.alive) {
                link.drain()?;
                waiting |= link.command_tick < tick;
                if link.command_tick > tick {
                    self.late += 1;
                }
            }
            // An agent publishes its state before its command: every state of this tick
            // is in by the time its command is.
            self.drain_states()?;
            if !waiting {
                break;
            }
            if stop.load(Ordering::Relaxed) {
                return Ok(Exchange::Stopped);
            }
            // A live agent that sends nothing (stopped, hung) keeps the tick waiting: say
            // so, and end the run past the stall timeout.
            let waited = waiting_since.elapsed();
            if waited >= next_report || self.stall_timeout.is_some_and(|t| waited >= t) {
                let late: Vec<usize> = (0..self.links.len())
                    .filter(|&i| self.links[i].alive && self.links[i].command_tick < tick)
                    .collect();
                if let Some(&agent) = late.first()
                    && self.stall_timeout.is_some_and(|t| waited >= t)
                {
                    tracing::error!(
                        "no command from agent {agent} for {:.1} s (--stall-timeout): ending the run",
                        waited.as_secs_f64()
                    );
                    return Ok(Exchange::Stalled {
                        agent,
                        waited_s: waited.as_secs_f64(),
                    });
                }
                if waited >= next_report {
                    eprintln!(
                        "world-sim: tick {tick} (t = {:.3} s) waits for the commands of agents {late:?} for {:.1} s",
                        self.time,
                        waited.as_secs_f64()
                    );
                    next_report += STALL_REPORT_EVERY;
                }
            }
            if self.last_liveness.elapsed() >= LIVENESS_PERIOD
                || self.links.iter().any(|l| l.alive && l.rebooted)
            {
                self.check_liveness(false)?;
                continue;
            }
            crate::wait(&self.ports.listener, LIVENESS_PERIOD)?;
        }
        self.last_liveness = Instant::now();
        self.collect_commands();
        Ok(Exchange::Commands)
    }

    fn realtime(
        &mut self,
        tick: u64,
        measurements: &[Measurements],
    ) -> Result<Exchange, WireError> {
        // The world ticks on the wall clock: a tick waits for its time; a late one runs
        // at once (catching up instead of slowing simulated time). Loop jitter: how far
        // the time between two wake-ups is from the period.
        let start = *self.start.get_or_insert_with(Instant::now);
        let due = start + self.period * tick as u32;
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
            let woke = Instant::now();
            if let Some(previous) = self.last_wake.replace(woke) {
                let interval = woke.duration_since(previous).as_secs_f64();
                self.jitter_us
                    .push((interval - self.period.as_secs_f64()).abs() * 1e6);
            }
        }
        let tick = tick as i64;
        // A command answering the previous tick's measurements that is not in at the due
        // time is waited for up to COMMAND_GRACE of a period: an agent woken a little late
        // (the scheduler of two shared cores) still makes its tick. The ticks stay on the
        // wall-clock grid (`due` above), so the grace never accumulates.
        let deadline = Instant::now() + self.period.mul_f64(COMMAND_GRACE);
        for link in &mut self.links {
            link.fresh = false;
        }
        loop {
            let mut waiting = false;
            for link in self.links.iter_mut().filter(|l| l.alive) {
                link.fresh |= link.drain()?;
                // A held (stalled) agent is not waited for: its robot hovers meanwhile.
                waiting |= tick > 0 && !link.held && link.command_tick < tick - 1;
            }
            let now = Instant::now();
            if !waiting || now >= deadline {
                break;
            }
            crate::wait(&self.ports.listener, deadline - now)?;
        }
        for (agent, link) in self.links.iter_mut().enumerate().filter(|(_, l)| l.alive) {
            let newer = link.fresh;
            // A command is due for the previous tick's measurements: none new at all is a
            // dropped message, one answering an older tick a late one.
            if tick > 0 {
                if !newer {
                    self.dropped += 1;
                } else if link.command_tick < tick - 1 {
                    self.late += 1;
                }
            }
            if newer {
                link.missed = 0;
                if link.held {
                    link.held = false;
                    self.changes.stalls.push(Stall {
                        agent,
                        held: false,
                        missed_ticks: 0,
                    });
                }
            } else if tick > 0 {
                link.missed += 1;
                if !link.held && link.missed >= self.hold_after_ticks {
                    link.held = true;
                    self.changes.stalls.push(Stall {
                        agent,
                        held: true,
                        missed_ticks: link.missed,
                    });
                }
            }
        }
        self.drain_states()?;
        if self.last_liveness.elapsed() >= LIVENESS_PERIOD
            || self.links.iter().any(|l| l.alive && l.rebooted)
        {
            self.check_liveness(false)?;
        }
        // Every tick wakes the agents: each steps on the measurements as they arrive, so
        // its command is in before the next tick.
        self.publish(measurements, true)?;
        self.collect_commands();
        Ok(Exchange::Commands)
    }
}

/// What the drive loop asks of the team ([`messages::Exchange`] and the rest: the same
/// vocabulary as the in-process team's).
impl WorldTeam {
    /// The states the agents broadcast last (one per live agent).
    pub fn broadcasts(&self) -> Vec<AgentState> {
        self.links.iter().filter_map(|l| l.latest).collect()
    }

    /// The commands of the last exchange, by agent id (zero for a dead or held agent).
    pub fn commands(&self) -> &[Vec3] {
        &self.commands
    }

    /// One tick: every live agent gets its measurements, and its command is collected,
    /// paced by the run's mode.
    pub fn exchange(&mut self, inputs: TickInputs<'_>) -> Result<Exchange, WireError> {
        let TickInputs {
            tick,
            measurements,
            stop,
        } = inputs;
        self.time = measurements.first().map_or(self.time, |m| m.time);
        if self.links.iter().any(|l| l.died_at.is_some()) {
            self.admit_rejoins(stop)?;
        }
        match self.mode {
            Mode::Lockstep => self.lockstep(tick, measurements, stop),
            Mode::Realtime => self.realtime(tick, measurements),
        }
    }

    /// Deaths, rejoins and stalls since the last call, each once.
    pub fn take_changes(&mut self) -> TeamChanges {
        std::mem::take(&mut self.changes)
    }

    /// Messages refused, dropped (realtime: no command by a tick's grace) and late.
    pub fn messages_dropped(&self) -> u64 {
        self.dropped
    }

    pub fn messages_late(&self) -> u64 {
        self.late
    }

    /// Realtime: how far each interval between two wake-ups was from the period, µs.
    pub fn loop_jitter_us(&self) -> &[f64] {
        &self.jitter_us
    }

    /// A run across hosts: the latest link figures of this host's bridge.
    pub fn bridge_links(&self) -> &[BridgeLinkWire] {
        &self.bridge_links
    }
}
