use super::*;
use messages::channel::Channel;
use messages::compact::{ChannelSet, StateCodec};

/// The radio between the agents (`[comms]`): how often each broadcasts its state, and how
/// the link between two robots loses and delays what it carries. Absent: the ideal
/// channel, every state delivered to every neighbour at the next agent step.
///
/// Applied where a message is received ([`messages::channel::Receiver`]), per directed link, seeded from the
/// run's seed: the in-process and the multi-process runtimes deliver the same messages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Comms {
    /// The state broadcast rate, Hz: a divisor of `rates.agent_hz` (agents still step at
    /// `agent_hz`, on the newest states they hold). Absent: every agent step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// Share of the messages lost on each directed link, in [0, 1).
    pub loss: f64,
    /// Mean length of a run of lost messages (a Gilbert–Elliott channel), in messages,
    /// ≥ 1; 1 with a small `loss` is close to independent losses.
    pub burst: f64,
    /// Seconds from a broadcast to its arrival (rounded to whole agent steps).
    pub delay: f64,
    /// Each message's delay is `delay` plus a uniform draw in [0, `jitter`) seconds; a
    /// message overtaken by a newer one is dropped on arrival.
    pub jitter: f64,
    /// Largest distance a message crosses, m, judged on the receiver's measured range.
    /// Absent: `weights.sensing_range` (every sensed neighbour is in radio range).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range: Option<f64>,
}

impl Default for Comms {
    fn default() -> Self {
        Self {
            rate_hz: None,
            loss: 0.0,
            burst: 1.0,
            delay: 0.0,
            jitter: 0.0,
            range: None,
        }
    }
}

impl Scenario {
    /// Agent `id`'s receiver; `None` on the ideal channel, where every runtime hands the
    /// broadcasts over as they are.
    pub fn receiver(&self, id: usize) -> Option<messages::channel::Receiver> {
        let channel = self.channel();
        (!channel.is_ideal()).then(|| {
            messages::channel::Receiver::new(channel, id, self.n(), self.state_max_age_s())
        })
    }

    /// The channel every receiver of the run applies ([`Comms`] resolved).
    pub fn channel(&self) -> Channel {
        let dt = 1.0 / self.rates.agent_hz;
        let comms = self.comms.unwrap_or_default();
        let period_steps = comms
            .rate_hz
            .map_or(1, |hz| (self.rates.agent_hz / hz).round().max(1.0) as u64);
        Channel {
            period_steps,
            loss: comms.loss,
            burst: comms.burst,
            delay: comms.delay,
            jitter: comms.jitter,
            range: comms.range.filter(|&r| r < self.weights.sensing_range),
            dt,
            seed: self.seed,
        }
    }

    /// Seconds after which an agent leaves a neighbour's latest state out of its step:
    /// [`messages::STATE_MAX_AGE_S`] on the ideal channel, plus a hop's latency on another.
    pub fn state_max_age_s(&self) -> f64 {
        let channel = self.channel();
        if channel.is_ideal() {
            messages::STATE_MAX_AGE_S
        } else {
            messages::STATE_MAX_AGE_S + channel.hop_latency_s()
        }
    }

    /// Seconds without news of a robot after which its team mates count it gone:
    /// [`messages::MEMBER_TIMEOUT_S`], plus for every hop a heartbeat may need to cross the
    /// team (n − 1, the longest path) what the hop adds beyond an agent step: on a radio
    /// its latency, and where the team is larger than a message's heartbeat window the
    /// broadcasts a heartbeat may wait for its turn ([`messages::compact`]). Where ages
    /// go on the wire in units coarser than a step, each hop may round one unit older.
    pub fn member_timeout_s(&self) -> f64 {
        self.membership().0
    }

    /// The encoding of every state message of the run.
    pub fn state_codec(&self) -> StateCodec {
        let (_, beat_unit_ticks) = self.membership();
        StateCodec {
            beat_unit_ticks,
            ..self.codec_layout()
        }
    }

    /// Bytes of the largest state message of the run (the special agent's, with its two
    /// anchors).
    pub fn state_message_bytes(&self) -> usize {
        self.codec_layout().message_bytes(messages::MAX_ANCHORS)
    }

    /// The codec without its heartbeat unit, which the membership timeout decides.
    fn codec_layout(&self) -> StateCodec {
        StateCodec {
            n: self.n(),
            dt: 1.0 / self.rates.agent_hz,
            period_steps: self.channel().period_steps,
            beat_unit_ticks: 1,
            anchor_unit_m: StateCodec::anchor_unit_for(self.weights.sensing_range),
            channels: ChannelSet {
                team_steering: self.controller.steering == Steering::Team,
                projected: self.estimator.mode != EstimatorMode::Paper,
            },
        }
    }

    /// The membership timeout, s, and the agent steps per unit of a heartbeat age on the
    /// wire: ages up to the timeout fit the age byte with room for the rounding.
    fn membership(&self) -> (f64, u64) {
        let channel = self.channel();
        let layout = self.codec_layout();
        let hops = self.n().saturating_sub(1) as f64;
        let hop_latency = if channel.is_ideal() {
            0.0
        } else {
            channel.hop_latency_s()
        };
        let turn = (layout.heartbeat_cycle() - 1) as f64 * channel.period_s();
        let timeout = messages::MEMBER_TIMEOUT_S + hops * (hop_latency + turn);
        let ticks = (timeout / layout.dt).ceil();
        // 190 units for the timeout leaves 64 for a unit's rounding at each of up to 63
        // hops, all within the 254 ages below `UNHEARD`.
        let unit = (ticks / 190.0).ceil().max(1.0) as u64;
        if unit == 1 {
            (timeout, 1)
        } else {
            (timeout + hops * unit as f64 * layout.dt, unit)
        }
    }
}
