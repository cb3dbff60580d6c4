//! The agent processes of a run as the drive loop's [`Team`]: wire's [`WorldTeam`] (the
//! boot handshake, pacing, liveness and rejoins, beside the agent's half of the protocol)
//! with the run directory's message figures and this binary's exit statuses.

use std::borrow::Cow;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{Result, anyhow};
use messages::AgentState;
use rigidity::Vec3;
use rundir::{BridgeLinkStats, MessageStats, percentile};
use scenario::FaultScript;
use sim::{Exchange, Team, TeamChanges, TeamError, TickInputs};
use wire::{Mode, Run, WireError, WorldPorts, WorldTeam};

/// The agent processes of a run, over iceoryx2.
pub struct IpcTeam(WorldTeam);

impl IpcTeam {
    pub fn new(
        run: Run,
        ports: WorldPorts,
        mode: Mode,
        agent_hz: f64,
        faults: Vec<scenario::Fault>,
        config_hash: u64,
        codec: wire::StateCodec,
    ) -> Self {
        let restarts =
            Box::new(move |agent, died_at| faults.as_slice().restart_after(agent, died_at));
        Self(WorldTeam::new(
            run,
            ports,
            mode,
            agent_hz,
            restarts,
            config_hash,
            codec,
        ))
    }

    /// Lockstep: end the run when a live agent's command keeps a tick waiting this long.
    pub fn with_stall_timeout(self, timeout: Option<Duration>) -> Self {
        Self(self.0.with_stall_timeout(timeout))
    }

    /// Waits until every agent has booted with this run's mode and config; an agent that
    /// disagrees is the user's input (exit status 2).
    pub fn boot(&mut self, config_hash: u64, timeout: Duration, stop: &AtomicBool) -> Result<()> {
        self.0
            .boot(config_hash, timeout, stop)
            .map_err(|e| match e {
                WireError::AgentRefused(message) => anyhow!(cli_args::BadInput(message)),
                WireError::Boot(message) => anyhow!(message),
                other => other.into(),
            })
    }

    pub fn wait_for_agents_to_leave(&self, timeout: Duration) {
        self.0.wait_for_agents_to_leave(timeout);
    }

    /// Tells every live agent that the run is over.
    pub fn shutdown(&self, tick: i64) {
        self.0.shutdown(tick);
    }

    /// Keeps the latest figures of this host's bridge, if any.
    pub fn read_bridge_stats(&mut self) -> Result<(), WireError> {
        self.0.read_bridge_stats()
    }
}

impl Team for IpcTeam {
    fn broadcasts(&self) -> Cow<'_, [AgentState]> {
        Cow::Owned(self.0.broadcasts())
    }

    fn commands(&self) -> &[Vec3] {
        self.0.commands()
    }

    fn exchange(&mut self, inputs: TickInputs<'_>) -> Result<Exchange, TeamError> {
        self.0
            .exchange(inputs)
            .map_err(|e| TeamError(e.to_string()))
    }

    fn take_changes(&mut self) -> TeamChanges {
        self.0.take_changes()
    }

    fn message_stats(&self) -> Option<MessageStats> {
        let jitter_us = self.0.loop_jitter_us();
        let quantile = |q| {
            if jitter_us.is_empty() {
                0.0
            } else {
                percentile(jitter_us, q)
            }
        };
        let bridge_links = self.0.bridge_links().iter().map(|l| BridgeLinkStats {
            from: l.from_name(),
            to: l.to_name(),
            messages: l.messages,
            lost: l.lost,
            latency_p50_us: l.latency_p50_us,
            latency_p99_us: l.latency_p99_us,
            latency_max_us: l.latency_max_us,
        });
        Some(MessageStats {
            messages_dropped: self.0.messages_dropped(),
            messages_late: self.0.messages_late(),
            loop_jitter_p50_us: quantile(0.5),
            bridge_links: bridge_links.collect(),
            loop_jitter_p99_us: quantile(0.99),
        })
    }
}
