//! The scenario's scripted faults that belong to this agent's process (`[[faults]]` of
//! kind `stall` and `kill`), carried out by the process itself at the simulated time of
//! its measurements, so that multi-process runs replay them as `swarm sim` does.

use messages::{AgentOutput, AgentState, AgentStep, StepInputs};
use scenario::Fault;

/// An agent that freezes (`stall`) or dies by SIGKILL (`kill`) when its script says.
pub struct Scripted<A> {
    inner: A,
    /// `(at, seconds)` of each stall not yet carried out, and the kill times.
    stalls: Vec<(f64, f64)>,
    kill_at: Vec<f64>,
    /// The time of this process's first measurements: a restarted process carries out
    /// only the faults scripted after it started.
    started: Option<f64>,
}

impl<A: AgentStep> Scripted<A> {
    pub fn new(inner: A, id: usize, faults: &[Fault]) -> Self {
        let stalls = faults
            .iter()
            .filter_map(|f| match *f {
                Fault::Stall {
                    agent,
                    at,
                    duration,
                } if agent == id => Some((at, duration)),
                _ => None,
            })
            .collect();
        let kill_at = faults
            .iter()
            .filter_map(|f| match *f {
                Fault::Kill { agent, at } if agent == id => Some(at),
                _ => None,
            })
            .collect();
        Self {
            inner,
            stalls,
            kill_at,
            started: None,
        }
    }
}

impl<A: AgentStep> AgentStep for Scripted<A> {
    fn state(&self) -> &AgentState {
        self.inner.state()
    }

    fn step(&mut self, inputs: StepInputs<'_>) -> AgentOutput {
        let time = inputs.measurements.time;
        let started = *self.started.get_or_insert(time);
        if self.kill_at.iter().any(|&at| time >= at && at >= started) {
            tracing::warn!("scripted fault: killing this agent (SIGKILL) at t = {time:.3} s");
            // As a crash does: no clean-up, no goodbye; world-sim notices the dead node.
            // SAFETY: raise only sends a signal to this process.
            unsafe {
                libc::raise(libc::SIGKILL);
            }
        }
        self.stalls.retain(|&(at, _)| at >= started);
        if let Some(k) = self.stalls.iter().position(|&(at, _)| time >= at) {
            let (_, seconds) = self.stalls.swap_remove(k);
            tracing::warn!(
                "scripted fault: stalling this agent for {seconds} s at t = {time:.3} s"
            );
            std::thread::sleep(std::time::Duration::from_secs_f64(seconds));
        }
        self.inner.step(inputs)
    }

    fn join_in_flight(&mut self) {
        self.inner.join_in_flight();
    }
}
