//! An agent's side of a run, for any [`AgentStep`]: the boot handshake, then one step per
//! measurement message (lockstep) or, in realtime, on each measurement one of its own
//! steps newer than the last as soon as it arrives, and on its own clock with the latest
//! data otherwise.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use messages::compact::StateCodec;
use messages::{AgentState, AgentStep, StepInputs};

use crate::ports::AgentPorts;
use crate::run::{WireError, ipc_error, wait};
use crate::{BOOT_TICK, CmdMsg, End, Mode, SenseMsg, StateMsg};

/// How this agent takes part in the run.
#[derive(Debug, Clone, Copy)]
pub struct AgentRun {
    pub mode: Mode,
    /// The step of a lockstep tick, seconds (1 / `rates.agent_hz`).
    pub dt: f64,
    /// Step rate in realtime mode, Hz.
    pub rate_hz: f64,
    /// Hash of the resolved config this agent loaded; world-sim refuses a mismatch.
    pub config_hash: u64,
    /// How the run's states go on the wire (the scenario's `state_codec()`).
    pub codec: StateCodec,
    /// How long to wait for world-sim to start the run (its first measurements); `None`:
    /// for ever.
    pub startup_timeout: Option<Duration>,
}

/// The latest few states of one neighbour (decoded on arrival) with the tick each was
/// sent at, so that the one of an exact tick can be found.
#[derive(Default)]
struct History(Vec<(i64, AgentState)>);

impl History {
    fn push(&mut self, tick: i64, s: AgentState) {
        if self.0.len() == 8 {
            self.0.remove(0);
        }
        self.0.push((tick, s));
    }
    fn at(&self, tick: i64) -> Option<&AgentState> {
        self.0
            .iter()
            .rev()
            .find(|(t, _)| *t == tick)
            .map(|(_, s)| s)
    }
    fn latest(&self) -> Option<(i64, &AgentState)> {
        self.0.last().map(|(t, s)| (*t, s))
    }
}

/// How an agent's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentExit {
    /// World-sim ended the run.
    RunEnded,
    /// The stop flag was raised (SIGINT/SIGTERM).
    Stopped,
}

/// How often an agent checks that world-sim's node is still alive.
const WORLD_CHECK_PERIOD: Duration = Duration::from_millis(300);

/// Realtime: a neighbour's broadcast older than this (in ticks of the world's clock, at the
/// agent's rate) is left out of the step, so an agent never mixes a stalled or dead
/// neighbour's frozen estimates into its consensus ([`messages::STATE_MAX_AGE_S`]).
pub const STATE_MAX_AGE: Duration =
    Duration::from_millis((messages::STATE_MAX_AGE_S * 1000.0) as u64);

/// Realtime: an agent that steps this late (it was stopped or starved of CPU) says so; it
/// never runs the missed steps back to back on one measurement: world-sim held its robot
/// meanwhile, so there is no motion to catch up on.
pub const RESYNC_AFTER: Duration = Duration::from_millis(50);

struct Session<'a> {
    ports: &'a AgentPorts,
    config: &'a iceoryx2::config::Config,
    run: AgentRun,
    histories: Vec<History>,
    world_seen: bool,
    last_world_check: Instant,
    /// Received messages refused as malformed.
    malformed: u64,
}

impl Session<'_> {
    /// Fails once world-sim's node, seen alive before, is gone (killed, crashed): the
    /// agent then leaves instead of waiting for measurements that never come.
    fn check_world(&mut self) -> Result<(), WireError> {
        if self.last_world_check.elapsed() < WORLD_CHECK_PERIOD {
            return Ok(());
        }
        self.last_world_check = Instant::now();
        let alive = crate::run::list_nodes(self.config)?
            .iter()
            .any(|n| n.alive && n.role() == Some(crate::NodeRole::WorldSim));
        if alive {
            self.world_seen = true;
            Ok(())
        } else if self.world_seen {
            Err(WireError::WorldGone)
        } else {
            Ok(())
        }
    }

    /// Every new broadcast of the team into its sender's history (this agent's own and
    /// any id outside the team left out).
    fn drain_states(&mut self) -> Result<(), WireError> {
        let own = self.ports.id;
        while let Some(sample) = self
            .ports
            .states
            .receive()
            .map_err(ipc_error("receive state"))?
        {
            let state = match sample.to_state(&self.run.codec) {
                Ok(state) => state,
                Err(e) => {
                    self.refuse(&e);
                    continue;
                }
            };
            if state.id != own
                && let Some(history) = self.histories.get_mut(state.id)
            {
                history.push(sample.tick, state);
            }
        }
        Ok(())
    }

    /// The histories of the other agents of the team.
    fn others(&self) -> impl Iterator<Item = &History> {
        let own = self.ports.id;
        self.histories
            .iter()
            .enumerate()
            .filter(move |(j, _)| *j != own)
            .map(|(_, h)| h)
    }

    fn publish(
        &self,
        state: &AgentState,
        tick: i64,
        command: &messages::Vec3,
    ) -> Result<(), WireError> {
        self.ports
            .send_state(StateMsg::from_state(state, tick, &self.run.codec))?;
        self.ports.send_command(CmdMsg::new(
            self.ports.id,
            tick,
            command,
            self.run.mode,
            self.run.config_hash,
        ))
    }

    fn next_sense(&mut self) -> Result<Option<SenseMsg>, WireError> {
        while let Some(sample) = self
            .ports
            .sense
            .receive()
            .map_err(ipc_error("receive sense"))?
        {
            match sample.check() {
                Ok(()) => return Ok(Some(*sample)),
                Err(e) => self.refuse(&e),
            }
        }
        Ok(None)
    }

    /// Counts a malformed message, saying so at the first and every thousandth.
    fn refuse(&mut self, error: &dyn std::fmt::Display) {
        self.malformed += 1;
        if self.malformed % 1000 == 1 {
            tracing::warn!("{error}: refused ({} so far)", self.malformed);
        }
    }
}

/// What an ending message means for this agent: the run's end, or a refusal.
fn ended(msg: &SenseMsg) -> Result<Option<AgentExit>, WireError> {
    match msg.end_reason() {
        None => Ok(None),
        Some(End::RunEnded) => Ok(Some(AgentExit::RunEnded)),
        Some(reason) => Err(WireError::Refused(reason)),
    }
}

/// Takes part in the run until world-sim ends it or `stop` is raised.
/// The latest broadcast of each neighbour, unless it is more than `max_age_ticks` older
/// than the measurements of `tick`.
fn fresh_states(histories: &[History], tick: i64, max_age_ticks: i64) -> Vec<AgentState> {
    histories
        .iter()
        .filter_map(|h| h.latest())
        .filter(|(sent, _)| *sent >= tick.saturating_sub(max_age_ticks))
        .map(|(_, s)| *s)
        .collect()
}

pub fn serve(
    world: &crate::Run,
    ports: &AgentPorts,
    agent: &mut dyn AgentStep,
    run: AgentRun,
    stop: &AtomicBool,
) -> Result<AgentExit, WireError> {
    let mut session = Session {
        ports,
        config: world.config(),
        run,
        // Per agent id; this agent's own stays empty.
        histories: (0..ports.n).map(|_| History::default()).collect(),
        world_seen: false,
        last_world_check: Instant::now() - WORLD_CHECK_PERIOD,
        malformed: 0,
    };
    // Boot handshake. Messages sent before a subscriber exists are lost, so the boot
    // state (what every neighbour uses at tick 0) is re-published until the first
    // measurements arrive, and "ready" (a command for BOOT_TICK with this agent's mode
    // and config hash) is sent only once this agent holds every neighbour's boot state.
    // World-sim checks both and starts when all are ready.
    // A neighbour already past its boot means the run is under way (this process is a
    // restart): its boot states will not come, so "ready" goes out at once and world-sim
    // admits it at its next tick (or a scripted restart's), saying so in the first
    // measurements.
    // A restart joins a run under way: its first measurements are those world-sim flags
    // as a rejoin. Any other is left out: world-sim may still be serving the id's dead
    // process for a tick or two (it notices the death within its liveness period), and a
    // new process that took those as its own would step in the run without ever being
    // admitted.
    // Decided before the first "ready": once it is out, the others may start stepping at
    // the run's start (world-sim starts when every agent is ready), which is no rejoin.
    let mut joining = false;
    let mut said_ready = false;
    let started = Instant::now();
    let first = loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(AgentExit::Stopped);
        }
        if let Some(timeout) = run.startup_timeout
            && started.elapsed() > timeout
        {
            return Err(WireError::WorldNeverStarted { timeout });
        }
        ports.send_state(StateMsg::from_state(agent.state(), BOOT_TICK, &run.codec))?;
        session.drain_states()?;
        joining |= !said_ready
            && session
                .others()
                .any(|h| h.latest().is_some_and(|(tick, _)| tick >= 0));
        if joining || said_ready || session.others().all(|h| h.at(BOOT_TICK).is_some()) {
            ports.send_command(CmdMsg::ready(ports.id, run.mode, run.config_hash))?;
            said_ready = true;
        }
        wait(&ports.wake, Duration::from_millis(50))?;
        let mut first = None;
        // World-sim sends the first measurements only after this agent's "ready": any
        // before it are the dead process's.
        while let Some(msg) = session.next_sense()? {
            let own = said_ready && (!joining || msg.rejoin == 1);
            if own || msg.end_reason().is_some() {
                first = Some(msg);
                break;
            }
        }
        if let Some(msg) = first {
            break msg;
        }
        session.check_world()?;
    };
    if let Some(exit) = ended(&first)? {
        return Ok(exit);
    }
    if first.rejoin == 1 {
        tracing::info!(
            id = ports.id,
            "admitted into the run under way: joining in flight"
        );
        agent.join_in_flight();
    }
    tracing::info!(id = ports.id, "agent booted");
    match run.mode {
        Mode::Lockstep => lockstep(&mut session, agent, first, stop),
        Mode::Realtime => realtime(&mut session, agent, first, stop),
    }
}

fn lockstep(
    session: &mut Session,
    agent: &mut dyn AgentStep,
    first: SenseMsg,
    stop: &AtomicBool,
) -> Result<AgentExit, WireError> {
    let mut pending = Some(first);
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(AgentExit::Stopped);
        }
        // Event-driven: wakes when world-sim signals new measurements; the timeout
        // only bounds how long a stop request waits.
        if pending.is_none() {
            wait(&session.ports.wake, Duration::from_millis(200))?;
            session.check_world()?;
        }
        loop {
            let msg = match pending.take() {
                Some(m) => m,
                None => match session.next_sense()? {
                    Some(m) => m,
                    None => break,
                },
            };
            if let Some(exit) = ended(&msg)? {
                return Ok(exit);
            }
            session.drain_states()?;
            let previous = msg.tick - 1;
            let states: Vec<AgentState> = session
                .histories
                .iter()
                .filter_map(|h| h.at(previous).copied())
                .collect();
            let was_holding = agent.state().holding;
            let out = agent.step(StepInputs {
                dt: session.run.dt,
                measurements: &msg.to_measurements(),
                broadcasts: &states,
            });
            say_hold(session.ports.id, was_holding, &out.state);
            session.publish(&out.state, msg.tick, &out.command)?;
        }
    }
}

/// An agent that gives up restoring rigidity, or moves again, says so in its log.
fn say_hold(id: usize, was_holding: bool, state: &AgentState) {
    if state.holding && !was_holding {
        tracing::warn!(
            id,
            lambda7_hat = state.estimates.lambda7_hat,
            "rigidity not restored within controller.recovery_timeout: holding position"
        );
    } else if was_holding && !state.holding {
        tracing::warn!(
            id,
            lambda7_hat = state.estimates.lambda7_hat,
            "moving again"
        );
    }
}

fn realtime(
    session: &mut Session,
    agent: &mut dyn AgentStep,
    first: SenseMsg,
    stop: &AtomicBool,
) -> Result<AgentExit, WireError> {
    let rate = session.run.rate_hz;
    if !(rate.is_finite() && rate > 0.0) {
        return Err(WireError::Rate(rate));
    }
    let period = Duration::from_secs_f64(1.0 / rate);
    // Ticks are world-sim's (1 / dt); this agent may step at a rate of its own.
    let world_hz = 1.0 / session.run.dt;
    let ticks_per_step = ((world_hz / rate).round() as i64).max(1);
    let max_age_ticks = (STATE_MAX_AGE.as_secs_f64() * world_hz).ceil() as i64;
    let mut latest = first;
    // The first measurement is fresh: step on it at once.
    let mut stepped_tick = i64::MIN;
    let mut last_step = Instant::now() - period;
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(AgentExit::Stopped);
        }
        while let Some(msg) = session.next_sense()? {
            if let Some(exit) = ended(&msg)? {
                return Ok(exit);
            }
            latest = msg;
        }
        let now = Instant::now();
        let since = now - last_step;
        // A measurement one step of this agent newer than the last it stepped on is
        // stepped on as soon as it is here (world-sim wakes the agents every tick), so
        // that its command reaches world-sim within the tick; without one, the agent
        // steps on its own clock with the latest it has. No wall-clock throttle on fresh
        // measurements: a timed wait of a fraction of a tick wakes up to a tick late on a
        // loaded machine, and the command then misses its tick (docs/reference/processes.md, `agent`).
        let fresh = latest.tick >= stepped_tick.saturating_add(ticks_per_step);
        if fresh || since >= period {
            if since > RESYNC_AFTER + period {
                tracing::warn!(
                    id = session.ports.id,
                    behind_s = since.as_secs_f64(),
                    "agent stepped late (stopped or starved): the steps it missed are skipped"
                );
            }
            session.check_world()?;
            session.drain_states()?;
            let states = fresh_states(&session.histories, latest.tick, max_age_ticks);
            let was_holding = agent.state().holding;
            let out = agent.step(StepInputs {
                dt: 1.0 / rate,
                measurements: &latest.to_measurements(),
                broadcasts: &states,
            });
            say_hold(session.ports.id, was_holding, &out.state);
            session.publish(&out.state, latest.tick, &out.command)?;
            stepped_tick = latest.tick;
            last_step = now;
            continue;
        }
        wait(&session.ports.wake, period - since)?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::Vec3;

    fn state(id: usize) -> AgentState {
        AgentState {
            position: Vec3::new(id as f64, 0.0, 0.0),
            estimates: messages::Estimates {
                lambda7_hat: 1.0,
                lambda8_hat: 2.0,
                ..messages::Estimates::BOOT
            },
            ..AgentState::blank(id, messages::MAX_TEAM)
        }
    }

    /// A neighbour whose broadcasts stopped (stalled or dead) drops out of the step once
    /// its latest is more than the age limit behind; a fresh one, or one exactly at the
    /// limit, stays.
    #[test]
    fn stale_neighbour_states_are_left_out() {
        let mut histories = vec![History::default(), History::default(), History::default()];
        for tick in 0..=1000 {
            histories[0].push(tick, state(1));
        }
        histories[1].push(900, state(2));
        histories[2].push(899, state(3));
        let ids = |v: Vec<AgentState>| v.iter().map(|s| s.id).collect::<Vec<_>>();
        assert_eq!(ids(fresh_states(&histories, 1000, 100)), [1, 2]);
        assert_eq!(ids(fresh_states(&histories, 1000, 200)), [1, 2, 3]);
        // At boot every broadcast is the boot state: all fresh for the first measurements.
        let mut boot = vec![History::default(), History::default()];
        for (k, h) in boot.iter_mut().enumerate() {
            h.push(BOOT_TICK, state(k));
        }
        assert_eq!(ids(fresh_states(&boot, 0, 100)), [0, 1]);
    }
}
