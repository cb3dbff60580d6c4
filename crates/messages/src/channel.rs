//! The radio as a receiver meets it (`[comms]`): which of a neighbour's broadcasts reach
//! this agent, and when. Applied where the message is received, so that the in-process
//! team and an agent process, handed the same broadcasts, hold the same states.
//!
//! Each directed link `j → i` is its own channel:
//! - agent j broadcasts once per `period_steps` agent steps (at the first state it
//!   computes in each period: the one for step `m · period_steps`, in lockstep);
//! - a two-state Gilbert–Elliott chain, stepped once per broadcast period, loses every
//!   message while it is bad: it turns bad with probability `loss / (burst (1 − loss))`
//!   and good again with `1 / burst`, so that a share `loss` of the messages is lost, in
//!   runs of `burst` on average;
//! - a message that gets through arrives `delay + U[0, jitter)` seconds after it was
//!   sent, rounded to whole steps; one older than the state held already is dropped;
//! - with a `comms.range` below the sensing range, it arrives only while the receiver
//!   measures its sender within that range.
//!
//! The draws are a hash of the run's seed, the link and the broadcast period's index:
//! no stream to keep in step, the same whichever runtime asks and in whatever order.

use crate::{AgentOutput, AgentState, AgentStep, MAX_TEAM, Measurements, StepInputs};

/// The channel of a run (a `[comms]` table resolved against its scenario): what a
/// receiver applies, in agent steps where the runtimes count steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Channel {
    /// Agent steps between two broadcasts of one agent.
    pub period_steps: u64,
    /// Share of the messages lost on each directed link.
    pub loss: f64,
    /// Mean length of a run of lost messages, in messages.
    pub burst: f64,
    /// Seconds from a broadcast to its arrival.
    pub delay: f64,
    /// Spread of the delay above `delay`, seconds.
    pub jitter: f64,
    /// Metres; `None`: no limit beyond sensing.
    pub range: Option<f64>,
    /// One agent step, seconds.
    pub dt: f64,
    /// The run's seed: each directed link's losses and delays derive from it.
    pub seed: u64,
}

impl Channel {
    /// The broadcast period, seconds.
    pub fn period_s(&self) -> f64 {
        self.period_steps as f64 * self.dt
    }

    /// The ideal channel (no `[comms]`): nothing held back, nothing lost.
    pub fn is_ideal(&self) -> bool {
        self.period_steps == 1
            && self.loss == 0.0
            && self.delay == 0.0
            && self.jitter == 0.0
            && self.range.is_none()
    }

    /// How long a message of one hop may take, s: a period between broadcasts, the
    /// delay and its jitter, and with losses three mean bursts of lost broadcasts (a
    /// Gilbert–Elliott burst is geometric: three means leave e⁻³ ≈ 5 % of the bursts
    /// longer). A neighbour's state and a relayed heartbeat age out only beyond it.
    pub fn hop_latency_s(&self) -> f64 {
        let bursts = if self.loss > 0.0 {
            3.0 * self.burst
        } else {
            0.0
        };
        self.delay + self.jitter + self.period_s() * (1.0 + bursts)
    }

    /// `h`, how old a neighbour's state can be when an agent steps on it, s: a broadcast
    /// period plus the delay and its jitter (one agent step on the ideal channel). The
    /// power iteration's stiff modes, coupled through the neighbours' states, see it as
    /// their step: their gain `k2 λmax` must stay under the bound of a step of `h`
    /// (docs/design/radio.md).
    pub fn coupling_step_s(&self) -> f64 {
        self.period_s() + self.delay + self.jitter
    }

    /// Whether a neighbour's state can be older than one agent step when read (`h > dt`):
    /// the power iteration's gain is then bound by `h` ([`Channel::coupling_step_s`]).
    pub fn states_are_late(&self) -> bool {
        self.coupling_step_s() > self.dt
    }

    /// Bytes per second one robot sends with `message_bytes` per broadcast.
    pub fn bytes_per_s(&self, message_bytes: usize) -> f64 {
        message_bytes as f64 / self.period_s()
    }
}

/// What agent `id` holds of its team mates through the channel.
#[derive(Debug, Clone)]
pub struct Receiver {
    channel: Channel,
    id: usize,
    n: usize,
    /// A held state older than this many steps (from the step it was meant for) is left
    /// out.
    max_age_steps: u64,
    /// Per sender: the first step whose state is the next broadcast.
    next_slot: [u64; MAX_TEAM],
    /// Per sender: the last broadcast period its link's chain was stepped to, and
    /// whether the link is in its bad state.
    chain: [(u64, bool); MAX_TEAM],
    /// Per sender: the newest of its states to have arrived.
    held: Vec<Option<AgentState>>,
    /// States on their way: (arrival step, state).
    in_flight: Vec<(u64, AgentState)>,
    /// The states handed to the step.
    out: Vec<AgentState>,
    stats: ReceiverStats,
}

/// What a receiver's channel did with the broadcasts it was sent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReceiverStats {
    /// Broadcasts sent to this receiver (one per sender and broadcast period).
    pub sent: u64,
    /// Of those, lost on the link.
    pub lost: u64,
    /// Arrived after a newer one of the same sender (dropped).
    pub overtaken: u64,
    /// Arrived while the sender was beyond `comms.range`.
    pub out_of_range: u64,
}

impl Receiver {
    /// Agent `id`'s receiver in a team of `n`, leaving out states older than
    /// `max_age_s` (the scenario's `state_max_age_s`).
    pub fn new(channel: Channel, id: usize, n: usize, max_age_s: f64) -> Self {
        Self {
            channel,
            id,
            n: n.min(MAX_TEAM),
            max_age_steps: (max_age_s / channel.dt + 1e-9).floor() as u64,
            // The boot states are period 0's.
            next_slot: [channel.period_steps; MAX_TEAM],
            chain: [(0, false); MAX_TEAM],
            held: vec![None; n.min(MAX_TEAM)],
            in_flight: Vec::new(),
            out: Vec::new(),
            stats: ReceiverStats::default(),
        }
    }

    pub fn stats(&self) -> ReceiverStats {
        self.stats
    }

    /// The states this agent holds at `step`, given the broadcasts the runtime has for it
    /// (each sender's newest: computed at `step − 1` in lockstep, at any recent tick in
    /// realtime, or an older one of a silent sender) and its measurements of the step.
    /// At step 0 the boot states pass as they are: every agent boots from the same plan,
    /// nothing is sent.
    pub fn receive(
        &mut self,
        step: u64,
        measurements: &Measurements,
        broadcasts: &[AgentState],
    ) -> &[AgentState] {
        if step == 0 {
            for s in broadcasts {
                if s.id < self.n && s.id != self.id {
                    self.held[s.id] = Some(*s);
                }
            }
        } else {
            for s in broadcasts {
                self.send(s);
            }
        }
        self.deliver(step, measurements);
        self.out.clear();
        for link in &measurements.links {
            if let Some(s) = self.held.get(link.partner).copied().flatten()
                && step.saturating_sub(s.tick + 1) <= self.max_age_steps
            {
                self.out.push(s);
            }
        }
        &self.out
    }

    /// A broadcast of sender `s.id`, meant for step `s.tick + 1`: through the link's
    /// chain and onto its way, if it is the sender's next broadcast.
    fn send(&mut self, s: &AgentState) {
        let j = s.id;
        if j >= self.n || j == self.id {
            return;
        }
        // In realtime a neighbour may have stepped on a tick as new as this agent's (or
        // newer): its state is then on its way like any other, not in the future.
        let meant_for = s.tick + 1;
        if meant_for < self.next_slot[j] {
            return;
        }
        let period = self.channel.period_steps;
        let slot = meant_for / period;
        self.next_slot[j] = (slot + 1) * period;
        self.stats.sent += 1;
        if self.lost(j, slot) {
            self.stats.lost += 1;
            return;
        }
        let c = &self.channel;
        let delay_s = c.delay + c.jitter * self.uniform(j, slot, 1);
        let arrival = meant_for + (delay_s / c.dt).round() as u64;
        self.in_flight.push((arrival, *s));
    }

    /// Whether link `j → id` loses its broadcast of period `slot`: its chain stepped
    /// through every period since it was last asked.
    fn lost(&mut self, j: usize, slot: u64) -> bool {
        let c = self.channel;
        if c.loss <= 0.0 {
            return false;
        }
        let to_bad = c.loss / (c.burst * (1.0 - c.loss));
        let to_good = 1.0 / c.burst;
        let (mut at, mut bad) = self.chain[j];
        while at < slot {
            at += 1;
            let u = self.uniform(j, at, 0);
            bad = if bad { u >= to_good } else { u < to_bad };
        }
        self.chain[j] = (at, bad);
        bad
    }

    /// The states whose arrival step has come, into what this agent holds.
    fn deliver(&mut self, step: u64, measurements: &Measurements) {
        let range = self.channel.range;
        let mut k = 0;
        while k < self.in_flight.len() {
            if self.in_flight[k].0 > step {
                k += 1;
                continue;
            }
            let (_, s) = self.in_flight.swap_remove(k);
            let in_range = range.is_none_or(|limit| {
                measurements
                    .links
                    .iter()
                    .any(|l| l.partner == s.id && l.range <= limit)
            });
            if !in_range {
                self.stats.out_of_range += 1;
                continue;
            }
            let slot = &mut self.held[s.id];
            if slot.is_some_and(|h| h.tick >= s.tick) {
                self.stats.overtaken += 1;
            } else {
                *slot = Some(s);
            }
        }
    }

    /// A uniform draw in [0, 1) of link `j → id` for broadcast period `slot`; `lane`
    /// tells the draws of one period apart.
    fn uniform(&self, j: usize, slot: u64, lane: u64) -> f64 {
        let mut x = self.channel.seed ^ 0xC033_5EED_0000_0000;
        for word in [j as u64, self.id as u64, slot, lane] {
            x = splitmix64(x ^ word);
        }
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// SplitMix64's finalizer: a bijective mix of 64 bits, so that neighbouring inputs give
/// unrelated outputs.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// An agent behind its radio: every step's broadcasts go through its [`Receiver`] first
/// (none on the ideal channel: they pass as they are). How an agent process applies
/// `[comms]` to what it receives, whatever its algorithm.
pub struct Channelled<A> {
    inner: A,
    receiver: Option<Receiver>,
}

impl<A: AgentStep> Channelled<A> {
    pub fn new(inner: A, receiver: Option<Receiver>) -> Self {
        Self { inner, receiver }
    }
}

impl<A: AgentStep> AgentStep for Channelled<A> {
    fn state(&self) -> &AgentState {
        self.inner.state()
    }

    fn step(&mut self, inputs: StepInputs<'_>) -> AgentOutput {
        let Some(receiver) = &mut self.receiver else {
            return self.inner.step(inputs);
        };
        let m = inputs.measurements;
        let held = receiver.receive(m.tick, m, inputs.broadcasts);
        self.inner.step(StepInputs {
            broadcasts: held,
            ..inputs
        })
    }

    fn join_in_flight(&mut self) {
        self.inner.join_in_flight();
    }
}

#[cfg(test)]
mod tests;
