//! World-sim's half of the run protocol; the agent's half is [`crate::serve`]. What
//! world-sim knows of one agent's process from the commands it reads (its "ready", its
//! latest command, whether a new process took the id), the handshake's verdict on a
//! "ready", and the ending message that tells an agent why its part is over.

use messages::Vec3;

use crate::{AgentLinkPorts, BOOT_TICK, CmdMsg, End, Mode, SenseMsg, WireError};

/// One agent as world-sim sees it.
pub struct AgentLink {
    pub ports: AgentLinkPorts,
    pub alive: bool,
    /// Latest command and the tick it answers.
    pub command: Vec3,
    pub command_tick: i64,
    /// The latest "ready" of the handshake: its mode and config hash.
    pub ready: Option<CmdMsg>,
    /// Latest state broadcast, decoded.
    pub latest: Option<messages::AgentState>,
    /// Realtime: consecutive ticks without a new command, and whether the robot is held.
    pub missed: u64,
    pub held: bool,
    /// When it died (simulated time of the tick that noticed), while dead.
    pub died_at: Option<f64>,
    /// A "ready" came after the run began: a new process has the id (the old one died,
    /// perhaps before the liveness check saw it).
    pub rebooted: bool,
    /// The process id of its node, once seen: another process under its name is a
    /// restart (the old one died).
    pub pid: Option<i32>,
    /// Admitted into the run under way: its measurements say so until its first command
    /// (whichever of them it reads first).
    pub rejoin_pending: bool,
    /// Realtime: a newer command came during the tick being exchanged.
    pub fresh: bool,
}

impl AgentLink {
    /// An agent not heard from yet.
    pub fn new(ports: AgentLinkPorts) -> Self {
        Self {
            ports,
            alive: true,
            command: Vec3::zeros(),
            command_tick: i64::MIN,
            ready: None,
            latest: None,
            missed: 0,
            held: false,
            died_at: None,
            rebooted: false,
            pid: None,
            rejoin_pending: false,
            fresh: false,
        }
    }

    /// Reads every new command; returns whether a newer command came.
    pub fn drain(&mut self) -> Result<bool, WireError> {
        let mut newer = false;
        while let Some(sample) = self
            .ports
            .cmd
            .receive()
            .map_err(crate::ipc_error("receive cmd"))?
        {
            if sample.tick == BOOT_TICK {
                self.ready = Some(*sample);
                self.rebooted |= self.command_tick >= 0;
            }
            if sample.tick >= 0 {
                self.rejoin_pending = false;
            }
            if sample.tick > self.command_tick {
                self.command = sample.velocity();
                self.command_tick = sample.tick;
                newer = true;
            }
        }
        Ok(newer)
    }

    /// Ends the agent's part of the run at `tick`, saying why, and wakes it to read it.
    /// Best effort: an agent already gone cannot be told.
    pub fn end(&self, tick: i64, why: End) {
        let _ = self.ports.sense.send_copy(SenseMsg::end(tick, why));
        let _ = self.ports.wake.notify();
    }

    /// A new process of a dead agent takes its place: alive again, heard from anew, and
    /// told that it rejoins until its first command.
    pub fn readmit(&mut self) {
        self.alive = true;
        self.died_at = None;
        self.command = Vec3::zeros();
        self.command_tick = BOOT_TICK;
        self.missed = 0;
        self.held = false;
        self.rebooted = false;
        self.pid = None;
        self.rejoin_pending = true;
    }
}

/// Why world-sim refuses an agent's "ready" — another config or another mode than the
/// run's — in words that say what to do; `None` when it agrees.
pub fn refusal(ready: &CmdMsg, config_hash: u64, mode: Mode) -> Option<(End, String)> {
    if ready.config_hash != config_hash {
        return Some((
            End::ConfigMismatch,
            format!(
                "loaded a different config (hash {:016x}, the run's is {config_hash:016x}): start every process with the run directory's config.toml",
                ready.config_hash
            ),
        ));
    }
    match Mode::from_code(ready.mode) {
        Some(m) if m == mode => None,
        other => Some((
            End::ModeMismatch,
            format!(
                "runs in another mode ({}), world-sim in {}",
                other.map_or("unknown", Mode::as_str),
                mode.as_str()
            ),
        )),
    }
}
