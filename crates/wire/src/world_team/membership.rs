//! Who is in the run: the boot handshake, liveness, rejoins after a restart, the end.

use super::*;

impl WorldTeam {
    /// Admits new processes of dead agents that said "ready" with this run's config and
    /// mode: at once, or at their scripted restart. In lockstep a due scripted restart
    /// is waited for (bounded), so that the run replays as `swarm sim` does.
    pub(super) fn admit_rejoins(&mut self, stop: &AtomicBool) -> Result<(), WireError> {
        let time = self.time;
        for i in 0..self.links.len() {
            let Some(died_at) = self.links[i].died_at else {
                continue;
            };
            let scripted = (self.restarts)(i, died_at);
            if scripted.is_some_and(|at| time < at - 1e-9) {
                // Not due yet: its new process waits, ready, for its time.
                continue;
            }
            let deadline = Instant::now() + REJOIN_WAIT;
            loop {
                let link = &mut self.links[i];
                link.drain()?;
                if let Some(ready) = link.ready {
                    let Some((reason, why)) = crate::refusal(&ready, self.config_hash, self.mode)
                    else {
                        break;
                    };
                    link.end(BOOT_TICK, reason);
                    tracing::warn!("a restarted agent {i} {why}: refused");
                    link.ready = None;
                }
                let due = scripted.is_some() && self.mode == Mode::Lockstep;
                if !due || Instant::now() > deadline || stop.load(Ordering::Relaxed) {
                    if due {
                        tracing::warn!(
                            "agent {i}'s scripted restart did not come within {REJOIN_WAIT:?}: going on without it"
                        );
                        // Not waited for again.
                        self.links[i].died_at = Some(f64::INFINITY);
                    }
                    break;
                }
                crate::wait(&self.ports.listener, Duration::from_millis(20))?;
            }
            let link = &mut self.links[i];
            if link.ready.is_some() && link.died_at.is_some_and(f64::is_finite) {
                link.readmit();
                self.changes.rejoins.push(i);
            }
        }
        Ok(())
    }

    /// Waits until every agent has broadcast its boot state and said "ready" with this
    /// run's mode and config hash. An agent that disagrees is refused (told why) and the
    /// whole run with it ([`WireError::AgentRefused`]).
    pub fn boot(
        &mut self,
        config_hash: u64,
        timeout: Duration,
        stop: &AtomicBool,
    ) -> Result<(), WireError> {
        let deadline = Instant::now() + timeout;
        loop {
            for link in &mut self.links {
                link.drain()?;
            }
            self.drain_states()?;
            for (i, link) in self.links.iter().enumerate() {
                let Some(ready) = link.ready else { continue };
                if let Some((reason, why)) = crate::refusal(&ready, config_hash, self.mode) {
                    let message = format!("agent {i} {why}");
                    link.end(BOOT_TICK, reason);
                    self.shutdown(BOOT_TICK);
                    self.wait_for_agents_to_leave(Duration::from_secs(2));
                    return Err(WireError::AgentRefused(message));
                }
            }
            if self
                .links
                .iter()
                .all(|l| l.ready.is_some() && l.latest.is_some())
            {
                // Which process each agent is: another one under its name later is a
                // restart.
                self.check_liveness(true)?;
                return Ok(());
            }
            if stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            // A bridge killed as the run starts must still be named as the cause.
            let nodes = crate::list_nodes(self.run.config())?;
            self.note_processes(&nodes, true);
            if let Some((bridge, pid)) = self
                .bridges
                .iter()
                .find(|(_, pid)| !nodes.iter().any(|n| n.alive && n.pid == Some(*pid)))
            {
                let message = format!(
                    "{bridge} (pid {pid}), the bridge to the other host, is gone before the run began: the agents behind it cannot join"
                );
                self.shutdown(BOOT_TICK);
                self.wait_for_agents_to_leave(Duration::from_secs(2));
                return Err(WireError::Boot(message));
            }
            if Instant::now() > deadline {
                let unseen: Vec<usize> = (0..self.links.len())
                    .filter(|&i| self.links[i].latest.is_none())
                    .collect();
                let waiting: Vec<usize> = (0..self.links.len())
                    .filter(|&i| self.links[i].latest.is_some() && self.links[i].ready.is_none())
                    .collect();
                // A run across hosts: the others' processes come through a bridge.
                let bridged = crate::list_nodes(self.run.config())?
                    .iter()
                    .any(|n| n.alive && n.role().is_some_and(|r| r.is_bridge()));
                self.shutdown(BOOT_TICK);
                self.wait_for_agents_to_leave(Duration::from_secs(2));
                let mut reason = format!("agents did not boot within {timeout:?}:");
                if !unseen.is_empty() {
                    reason += &format!(" {unseen:?} never appeared (no boot state");
                    if bridged {
                        reason += "; is the bridge on their host up and connected?";
                    }
                    reason += ")";
                }
                if !waiting.is_empty() {
                    reason += &format!(
                        "{} {waiting:?} started but wait for every other agent's boot state",
                        if unseen.is_empty() { "" } else { ";" }
                    );
                }
                return Err(WireError::Boot(reason));
            }
            crate::wait(&self.ports.listener, Duration::from_millis(100))?;
        }
    }

    /// Waits (bounded) until no agent node of the run is alive, so that the ending
    /// messages are read before world-sim's publishers go away.
    pub fn wait_for_agents_to_leave(&self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            let Ok(nodes) = crate::list_nodes(self.run.config()) else {
                return;
            };
            if !nodes
                .iter()
                .any(|n| n.alive && matches!(n.role(), Some(crate::NodeRole::Agent(_))))
            {
                return;
            }
            let _ = crate::wait(&self.ports.listener, Duration::from_millis(20));
        }
    }

    /// Tells every live agent that the run is over.
    pub fn shutdown(&self, tick: i64) {
        for link in self.links.iter().filter(|l| l.alive) {
            link.end(tick, End::RunEnded);
        }
    }

    /// Remembers this host's bridges and the process of every live agent not yet known
    /// (`booting`: the current one, as a process restarted before the run began is no
    /// death): what names a death later, also one right at the start of the run.
    pub(super) fn note_processes(&mut self, nodes: &[crate::NodeInfo], booting: bool) {
        for node in nodes
            .iter()
            .filter(|n| n.alive && n.role().is_some_and(|r| r.is_bridge()))
        {
            if let Some(pid) = node.pid
                && !self.bridges.iter().any(|(_, p)| *p == pid)
            {
                self.bridges.push((node.name.clone(), pid));
            }
        }
        for (i, link) in self.links.iter_mut().enumerate() {
            if link.alive && (link.pid.is_none() || booting) {
                let current = nodes
                    .iter()
                    .find(|node| node.alive && node.role() == Some(crate::NodeRole::Agent(i)))
                    .and_then(|n| n.pid);
                // While booting, a process that is gone keeps its pid: it names the death.
                link.pid = current.or(if booting { link.pid } else { None });
            }
        }
    }

    /// Marks agents whose process is gone (node dead or absent, or a new process with
    /// its id said "ready"); their stale resources are removed through iceoryx2.
    /// `booting`: the last check of the boot ([`WorldTeam::note_processes`]).
    pub(super) fn check_liveness(&mut self, booting: bool) -> Result<(), WireError> {
        self.last_liveness = Instant::now();
        let nodes = crate::list_nodes(self.run.config())?;
        self.read_bridge_stats()?;
        self.note_processes(&nodes, booting);
        let mut any = false;
        for (i, link) in self.links.iter_mut().enumerate() {
            let node = nodes.iter().find(|node| {
                node.alive
                    && node.role() == Some(crate::NodeRole::Agent(i))
                    && (link.pid.is_none() || node.pid == link.pid)
            });
            let gone = node.is_none();
            if link.alive && (gone || link.rebooted) {
                let died_pid = link.pid.take();
                link.alive = false;
                link.died_at = Some(self.time);
                // A new process must say "ready" (again, if it already did).
                if !std::mem::take(&mut link.rebooted) {
                    link.ready = None;
                }
                link.latest = None;
                link.command = Vec3::zeros();
                // A remote agent's node here is its bridge's proxy (same process id).
                if let Some((bridge, pid)) =
                    self.bridges.iter().find(|(_, pid)| died_pid == Some(*pid))
                {
                    let alive = nodes.iter().any(|n| n.alive && n.pid == Some(*pid));
                    eprintln!(
                        "world-sim: agent {i} ran on another host, behind {bridge} (pid {pid}), which {}",
                        if alive {
                            "dropped its proxy: the agent ended there, or the link to that host broke"
                        } else {
                            "is gone (it ended or was killed)"
                        }
                    );
                }
                self.changes.deaths.push(i);
                any = true;
            }
        }
        if any {
            crate::remove_dead_nodes(self.run.config())?;
        }
        Ok(())
    }

    /// Keeps the latest figures of this host's bridge, if any.
    pub fn read_bridge_stats(&mut self) -> Result<(), WireError> {
        while let Some(sample) = self
            .ports
            .bridge_stats
            .receive()
            .map_err(crate::ipc_error("receive bridge stats"))?
        {
            self.bridge_links = sample.links().to_vec();
        }
        Ok(())
    }
}
