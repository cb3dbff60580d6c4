//! The state on the wire: what a neighbour needs of an [`AgentState`], at the precision it
//! needs, within [`STATE_BYTES_BUDGET`] bytes (a radio packet, not a kilobyte of `f64`s).
//!
//! One layout, little-endian, for the shared-memory wire, the bridge across hosts and the
//! in-process runtime (which passes every broadcast through [`StateCodec::round_trip`],
//! so that every runtime's agents read the same numbers):
//!
//! | bytes | field |
//! |---|---|
//! | 1 | sender id |
//! | 1 | flags: bit 0 joined, bit 1 holding, bits 2–3 anchor count, bit 4 the team-steering channels carried, bit 5 the projected estimator's |
//! | 4 | tick, `u32` (`u32::MAX`: the boot state) |
//! | 36 | `p̂`, `v̂`, `û`: 9 × `f32` |
//! | 4 | `λ̂7`, `f32` |
//! | 10 | `λ̂8`, certificate bound, collision factor, edge energies: 5 × `f16` |
//! | 7 per anchor | partner id `u8`, offset 3 × `i16` in units of [`StateCodec::anchor_unit_m`] |
//! | 4 or 8 per channel | each carried consensus channel in ascending order: `z` then `w`, `f32` for the nine position channels ([`POSITION`]`..+9`, whose averages give the Gram matrix by a difference of second moments), `f16` for every other |
//! | 1 | the sender's own heartbeat age |
//! | `K` | heartbeat ages of robots `first, first + 1, … (mod n)` |
//!
//! `K` and `first` are not sent: both follow from the run's codec, the anchor count and
//! the tick ([`StateCodec::heartbeat_window`]).
//!
//! Why these precisions: `f32` keeps positions, eigenvector blocks, λ̂7 and the position
//! moments to 1e-7 relative, far below range noise and the estimator's error. λ̂8 and
//! the certificate are only logged (no neighbour reads them), to 5e-4. An anchor offset
//! is a measured relative position within sensing range: fixed point to a quarter of a
//! millimetre at a 6 m range, below any range sensor's noise. Every other
//! consensus channel is an average whose neighbours' values enter as differences through
//! a filter that itself averages: `f16`'s 5e-4 relative rounding shifts the averages by
//! that order, well under the 2 % the λ7 estimate is held to (measured in the docs'
//! results). `f16` saturates at ±65 504 (larger values are sent as that).
//!
//! Heartbeats: an age in whole units of [`StateCodec::beat_unit_ticks`] before the
//! state's tick, one byte, [`UNHEARD`] for a robot not heard of within the membership
//! timeout. Ages round up, so a relayed heartbeat never comes back younger than it was
//! (a dead robot cannot be kept alive by rounding round a cycle). When the team is larger
//! than the window, each message carries the next `K` robots' ages (by broadcast slot):
//! membership is a max-consensus, so a robot missing from one message is news deferred,
//! never news lost; the scenario lengthens the membership timeout by the deferral. The
//! decoded state holds [`NOT_CARRIED`] for such a robot.

use half::f16;

use crate::{AgentState, CHANNELS, Estimates, MAX_ANCHORS, MAX_TEAM, POSITION, STEER, Vec3};

/// The bytes a state message is held to: heartbeats fill what the other fields leave.
/// Every estimator and steering mode fits at every team size, with at least
/// [`MIN_HEARTBEATS`] heartbeats.
pub const STATE_BYTES_BUDGET: usize = 256;

/// The most bytes a state message takes (the wire's fixed capacity): the budget.
pub const MAX_STATE_BYTES: usize = STATE_BYTES_BUDGET;

/// The fewest heartbeats a message carries besides the sender's own, even where the
/// other fields leave less room within [`STATE_BYTES_BUDGET`]: fewer would defer
/// membership news for many slots.
pub const MIN_HEARTBEATS: usize = 8;

/// The heartbeat age that says "not heard of within the membership timeout, or never".
pub const UNHEARD: u8 = u8::MAX;

/// A decoded heartbeat of a robot outside the message's window: no news (NaN). The
/// max-consensus and the alive test pass over it; a reader that keeps a sender's view
/// (the recorder) keeps what it had.
pub const NOT_CARRIED: f64 = f64::NAN;

/// Bytes before the anchors: id, flags, tick, three vectors, one `f32` and five `f16`
/// scalars.
const HEAD_BYTES: usize = 2 + 4 + 36 + 4 + 10;
const ANCHOR_BYTES: usize = 1 + 6;
/// Largest anchor offset component, in units: beyond it an offset saturates.
const ANCHOR_UNITS: f64 = i16::MAX as f64;
/// The anchor unit covers this many sensing ranges: a measured offset past the range
/// (a range outlier) saturates rather than wraps.
const ANCHOR_SPAN_RANGES: f64 = 1.25;
/// First channel past the ones every estimator uses; the team-steering ones follow.
const BASE_CHANNELS: usize = STEER;
const STEER_END: usize = POSITION;
const POSITION_END: usize = POSITION + 9;

/// Which consensus channels a run's agents read, so which a message carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSet {
    /// Team steering: the operator-input channels ([`STEER`]`..`[`POSITION`]).
    pub team_steering: bool,
    /// The projected estimator (or the oracle): the position moments and certificate
    /// channels ([`POSITION`]`..`[`CHANNELS`]).
    pub projected: bool,
}

impl ChannelSet {
    /// The carried channels, ascending.
    pub fn channels(self) -> impl Iterator<Item = usize> {
        let steer = if self.team_steering {
            BASE_CHANNELS..STEER_END
        } else {
            0..0
        };
        let projected = if self.projected {
            POSITION..CHANNELS
        } else {
            0..0
        };
        (0..BASE_CHANNELS).chain(steer).chain(projected)
    }

    fn bytes(self) -> usize {
        self.channels().map(channel_bytes).sum()
    }

    fn flags(self) -> u8 {
        (u8::from(self.team_steering) << 4) | (u8::from(self.projected) << 5)
    }
}

/// `z` and `w` of one channel.
fn channel_bytes(c: usize) -> usize {
    if is_wide(c) { 8 } else { 4 }
}

/// Consensus channel `channel`'s `z` or `w` value `x` as every neighbour decodes it: `f32`
/// for the position channels, `f16` (saturating) for every other, as [`StateCodec`] writes
/// them.
pub fn channel_as_sent(channel: usize, x: f64) -> f64 {
    if is_wide(channel) {
        f64::from(x as f32)
    } else if is_f16_value(x) {
        // A neighbour's value, decoded already: the round trip leaves it as it is, and
        // the consensus asks for it per neighbour and channel every step.
        x
    } else {
        saturating_f16(x).to_f64()
    }
}

/// Whether `x` is a finite `f16` value exactly (so that `f16` carries it unchanged).
fn is_f16_value(x: f64) -> bool {
    const F64_MANTISSA_BITS: i64 = 52;
    const F16_MANTISSA_BITS: i64 = 10;
    let bits = x.to_bits();
    let exponent = ((bits >> F64_MANTISSA_BITS) & 0x7ff) as i64 - 1023;
    let mantissa = bits & ((1 << F64_MANTISSA_BITS) - 1);
    // Mantissa bits past those f16 keeps at this exponent: 10 for its normal range,
    // fewer below it (subnormal, multiples of 2^-24).
    let kept = match exponent {
        -14..=15 => F16_MANTISSA_BITS,
        -24..=-15 => exponent + 24,
        _ => return x == 0.0,
    };
    mantissa & ((1 << (F64_MANTISSA_BITS - kept)) - 1) == 0
}

/// The relative rounding of a value the wire carries in `f16` (within its range): half
/// its 2^-10 ulp.
pub const F16_UNIT_ROUNDOFF: f64 = 1.0 / 2048.0;

/// `x` in `f16`, ±65 504 beyond its range.
fn saturating_f16(x: f64) -> f16 {
    let max = f16::MAX.to_f64();
    f16::from_f64(x.clamp(-max, max))
}

fn is_wide(c: usize) -> bool {
    (POSITION..POSITION_END).contains(&c)
}

/// A message that does not decode: the bridge and the wire refuse it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("state message of {got} bytes, expected {expected}")]
    Length { got: usize, expected: usize },
    #[error("state message from robot {id}, outside the team of {n}")]
    Sender { id: usize, n: usize },
    #[error("state message with {count} anchors, at most {MAX_ANCHORS}")]
    Anchors { count: usize },
    #[error("state message anchoring robot {partner}, outside the team of {n}")]
    AnchorPartner { partner: usize, n: usize },
    #[error("state message carries channels {got:?}, this run's agents use {expected:?}")]
    Channels {
        got: ChannelSet,
        expected: ChannelSet,
    },
}

/// The run's encoding of states: what it carries depends on the team size, the agent
/// step, the broadcast period, the membership timeout and the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateCodec {
    /// Team size (ids `0..n`).
    pub n: usize,
    /// Agent step, s: heartbeats are times of agent steps, `tick · dt`.
    pub dt: f64,
    /// Agent steps between broadcasts (1 on the ideal channel): the heartbeat window
    /// moves on once per broadcast.
    pub period_steps: u64,
    /// Agent steps per unit of a heartbeat age.
    pub beat_unit_ticks: u64,
    /// Metres per unit of an anchor offset ([`StateCodec::anchor_unit_for`]).
    pub anchor_unit_m: f64,
    pub channels: ChannelSet,
}

impl StateCodec {
    /// The layout of a team of `n` stepping at `agent_hz` and sensing to
    /// `sensing_range_m` on the ideal channel with the projected estimator and individual
    /// steering (the defaults), the membership timeout within heartbeat ages of whole
    /// steps.
    pub fn ideal(n: usize, agent_hz: f64, sensing_range_m: f64) -> Self {
        Self {
            n,
            dt: 1.0 / agent_hz,
            period_steps: 1,
            beat_unit_ticks: 1,
            anchor_unit_m: Self::anchor_unit_for(sensing_range_m),
            channels: ChannelSet {
                team_steering: false,
                projected: true,
            },
        }
    }

    /// The anchor unit of a team sensing to `sensing_range_m`: 32 767 units span
    /// 1.25 ranges (0.23 mm per unit at 6 m).
    pub fn anchor_unit_for(sensing_range_m: f64) -> f64 {
        ANCHOR_SPAN_RANGES * sensing_range_m / ANCHOR_UNITS
    }

    /// The heartbeat window of a message sent at `tick` (`None`: the boot state) with
    /// `anchors` anchors: its first robot and its length `K`. Both follow from what the
    /// message carries, so neither is sent.
    pub fn heartbeat_window(&self, anchors: usize, tick: Option<u64>) -> (usize, usize) {
        let k = self.heartbeats_per_message(anchors);
        let n = self.n.min(MAX_TEAM);
        let first = match tick {
            Some(t) if k < n => ((t / self.period_steps.max(1)) as usize * k) % n,
            _ => 0,
        };
        (first, k)
    }

    /// Heartbeats (besides the sender's own) a message with `anchors` anchors carries:
    /// the whole team when it fits, else what fills [`STATE_BYTES_BUDGET`], at least
    /// [`MIN_HEARTBEATS`].
    pub fn heartbeats_per_message(&self, anchors: usize) -> usize {
        let fixed = HEAD_BYTES + anchors * ANCHOR_BYTES + self.channels.bytes() + 1;
        STATE_BYTES_BUDGET
            .saturating_sub(fixed)
            .max(MIN_HEARTBEATS)
            .min(self.n.min(MAX_TEAM))
    }

    /// Bytes of a message with `anchors` anchors.
    pub fn message_bytes(&self, anchors: usize) -> usize {
        HEAD_BYTES
            + anchors * ANCHOR_BYTES
            + self.channels.bytes()
            + 1
            + self.heartbeats_per_message(anchors)
    }

    /// Broadcasts it takes every robot's heartbeat to be carried once by a sender with
    /// the fewest heartbeats per message (the special agent's two anchors).
    pub fn heartbeat_cycle(&self) -> usize {
        self.n
            .max(1)
            .div_ceil(self.heartbeats_per_message(MAX_ANCHORS).max(1))
    }

    /// `s` as the wire carries it, sent at `tick` (`None`: the boot state), into `out`;
    /// returns the bytes written.
    pub fn encode(
        &self,
        s: &AgentState,
        tick: Option<u64>,
        out: &mut [u8; MAX_STATE_BYTES],
    ) -> usize {
        let anchor_count = s.anchors.iter().flatten().count();
        let (first, k) = self.heartbeat_window(anchor_count, tick);
        let n = self.n.min(MAX_TEAM);
        let reference = tick.unwrap_or(0);
        let mut w = Writer { out, at: 0 };
        w.u8(s.id as u8);
        w.u8(u8::from(s.joined)
            | (u8::from(s.holding) << 1)
            | ((anchor_count as u8) << 2)
            | self.channels.flags());
        w.bytes(
            &tick
                .map_or(u32::MAX, |t| t.min(u64::from(u32::MAX - 1)) as u32)
                .to_le_bytes(),
        );
        for v in [&s.position, &s.eigenvector, &s.eigenvector8] {
            for x in v.iter() {
                w.f32(*x);
            }
        }
        let e = &s.estimates;
        w.f32(e.lambda7_hat);
        for x in [
            e.lambda8_hat,
            e.lambda7_bound,
            e.collision_factor,
            e.edge_energy[0],
            e.edge_energy[1],
        ] {
            w.f16(x);
        }
        for (partner, offset) in s.anchors.iter().flatten() {
            w.u8(*partner as u8);
            for x in offset.iter() {
                w.i16(*x / self.anchor_unit_m);
            }
        }
        for c in self.channels.channels() {
            for x in [e.consensus_z[c], e.consensus_w[c]] {
                if is_wide(c) { w.f32(x) } else { w.f16(x) }
            }
        }
        let age = |heard: f64| self.encode_age(heard, reference);
        w.u8(age(s.heard.get(s.id).copied().unwrap_or(-1.0)));
        for j in 0..k {
            w.u8(age(s.heard[(first + j) % n]));
        }
        w.at
    }

    /// The state `bytes` carry (every number as the sender rounded it), and the tick it
    /// was sent at (`None`: the boot state).
    pub fn decode(&self, bytes: &[u8]) -> Result<(AgentState, Option<u64>), DecodeError> {
        let mut state = AgentState::blank(0, self.n.min(MAX_TEAM));
        let tick = self.decode_into(bytes, &mut state)?;
        Ok((state, tick))
    }

    /// [`StateCodec::decode`] into `out`, every field of it written (the in-process team
    /// decodes a whole team's states every tick, a kilobyte each: in place, not moved).
    /// On an error `out` is left part written.
    fn decode_into(&self, bytes: &[u8], out: &mut AgentState) -> Result<Option<u64>, DecodeError> {
        let too_short = || DecodeError::Length {
            got: bytes.len(),
            expected: HEAD_BYTES,
        };
        if bytes.len() < HEAD_BYTES {
            return Err(too_short());
        }
        let mut r = Reader { bytes, at: 0 };
        let id = r.u8() as usize;
        let n = self.n.min(MAX_TEAM);
        if id >= n {
            return Err(DecodeError::Sender { id, n });
        }
        let flags = r.u8();
        let anchor_count = usize::from((flags >> 2) & 0b11);
        if anchor_count > MAX_ANCHORS {
            return Err(DecodeError::Anchors {
                count: anchor_count,
            });
        }
        let got = ChannelSet {
            team_steering: flags & (1 << 4) != 0,
            projected: flags & (1 << 5) != 0,
        };
        if got != self.channels {
            return Err(DecodeError::Channels {
                got,
                expected: self.channels,
            });
        }
        let expected = self.message_bytes(anchor_count);
        if bytes.len() != expected {
            return Err(DecodeError::Length {
                got: bytes.len(),
                expected,
            });
        }
        let raw_tick = u32::from_le_bytes(r.array());
        let tick = (raw_tick != u32::MAX).then_some(u64::from(raw_tick));
        let (first, k) = self.heartbeat_window(anchor_count, tick);
        let reference = tick.unwrap_or(0);
        let [position, eigenvector, eigenvector8] =
            [(); 3].map(|()| Vec3::new(r.f32(), r.f32(), r.f32()));
        let estimates = &mut out.estimates;
        *estimates = Estimates::BOOT;
        estimates.lambda7_hat = r.f32();
        estimates.lambda8_hat = r.f16();
        estimates.lambda7_bound = r.f16();
        estimates.collision_factor = r.f16();
        estimates.edge_energy = [r.f16(), r.f16()];
        let anchors = &mut out.anchors;
        *anchors = [None; MAX_ANCHORS];
        for slot in anchors.iter_mut().take(anchor_count) {
            let partner = usize::from(r.u8());
            if partner >= n {
                return Err(DecodeError::AnchorPartner { partner, n });
            }
            let [x, y, z] = [(); 3].map(|()| f64::from(r.i16()) * self.anchor_unit_m);
            *slot = Some((partner, Vec3::new(x, y, z)));
        }
        for c in self.channels.channels() {
            let mut read = || if is_wide(c) { r.f32() } else { r.f16() };
            estimates.consensus_z[c] = read();
            estimates.consensus_w[c] = read();
        }
        // Robots of the team outside this message's window: not carried (NaN, which every
        // comparison of the max-consensus passes over), unlike "unheard" (negative).
        let heard = &mut out.heard;
        heard.fill(-1.0);
        heard[..n].fill(NOT_CARRIED);
        heard[id] = self.decode_age(r.u8(), reference);
        for j in 0..k {
            let robot = (first + j) % n;
            if robot != id {
                heard[robot] = self.decode_age(r.u8(), reference);
            } else {
                r.u8();
            }
        }
        out.id = id;
        out.tick = reference;
        out.position = position;
        out.eigenvector = eigenvector;
        out.eigenvector8 = eigenvector8;
        out.joined = flags & 1 != 0;
        out.holding = flags & 2 != 0;
        Ok(tick)
    }

    /// `s` as a neighbour reads it after the wire: what the in-process runtime hands
    /// over, so that it equals the multi-process one.
    pub fn round_trip(&self, s: &AgentState, tick: Option<u64>) -> AgentState {
        let mut out = *s;
        self.round_trip_into(s, tick, &mut out);
        out
    }

    /// [`StateCodec::round_trip`] into `out`, every field of it written.
    fn round_trip_into(&self, s: &AgentState, tick: Option<u64>, out: &mut AgentState) {
        let mut bytes = [0; MAX_STATE_BYTES];
        let len = self.encode(s, tick, &mut bytes);
        if self.decode_into(&bytes[..len], out).is_err() {
            // Only a sender outside the team (a state no runtime makes) fails.
            *out = *s;
        }
    }

    /// A step's broadcast `s` (sent at its own tick) as a neighbour reads it.
    pub fn sent(&self, s: &AgentState) -> AgentState {
        self.round_trip(s, Some(s.tick))
    }

    /// [`StateCodec::sent`] into `out`.
    pub fn sent_into(&self, s: &AgentState, out: &mut AgentState) {
        self.round_trip_into(s, Some(s.tick), out);
    }

    /// Age of heartbeat time `heard` before tick `reference`, in units, rounded up.
    fn encode_age(&self, heard: f64, reference: u64) -> u8 {
        if heard < 0.0 || !heard.is_finite() {
            return UNHEARD;
        }
        let beat = (heard / self.dt).round().max(0.0) as u64;
        let age_ticks = reference.saturating_sub(beat);
        let units = age_ticks.div_ceil(self.beat_unit_ticks.max(1));
        if units >= u64::from(UNHEARD) {
            UNHEARD
        } else {
            units as u8
        }
    }

    fn decode_age(&self, age: u8, reference: u64) -> f64 {
        if age == UNHEARD {
            return -1.0;
        }
        let back = u64::from(age) * self.beat_unit_ticks.max(1);
        reference.saturating_sub(back) as f64 * self.dt
    }
}

struct Writer<'a> {
    out: &'a mut [u8; MAX_STATE_BYTES],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        // A layout past capacity is a bug of this module (sizes are fixed per run): the
        // tests cover every mode at every team size.
        self.out[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn u8(&mut self, x: u8) {
        self.bytes(&[x]);
    }
    fn f32(&mut self, x: f64) {
        self.bytes(&(x as f32).to_le_bytes());
    }
    /// Rounded to the nearest unit, saturating.
    fn i16(&mut self, units: f64) {
        let units = units.round().clamp(-ANCHOR_UNITS, ANCHOR_UNITS);
        self.bytes(&(units as i16).to_le_bytes());
    }
    fn f16(&mut self, x: f64) {
        self.bytes(&saturating_f16(x).to_le_bytes());
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn array<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0; N];
        a.copy_from_slice(&self.bytes[self.at..self.at + N]);
        self.at += N;
        a
    }
    fn u8(&mut self) -> u8 {
        self.array::<1>()[0]
    }
    fn f32(&mut self) -> f64 {
        f64::from(f32::from_le_bytes(self.array()))
    }
    fn f16(&mut self) -> f64 {
        f16::from_le_bytes(self.array()).to_f64()
    }
    fn i16(&mut self) -> i16 {
        i16::from_le_bytes(self.array())
    }
}

#[cfg(test)]
mod tests;
