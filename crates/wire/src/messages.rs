use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::*;
use messages::Vec3;
pub use messages::compact::StateCodec;
use messages::compact::{DecodeError, MAX_STATE_BYTES};
use messages::{AgentState, LinkMeasurement, MAX_TEAM, Measurements};

/// Largest number of sensed partners one agent's message carries.
pub const MAX_NEIGHBOURS: usize = MAX_TEAM - 1;
/// The tick of the state every agent broadcasts before the first step.
pub const BOOT_TICK: i64 = -1;

/// How world-sim and the agents keep time; every process of a run must agree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Mode {
    /// Tick k's measurements go out only after every live agent's command for k − 1.
    Lockstep = 0,
    /// World-sim ticks on the wall clock and wakes the agents; each steps on a new
    /// measurement as it arrives, on its own clock with the latest data otherwise.
    Realtime = 1,
}

impl Mode {
    /// The mode of its code on the wire (`mode as u32`).
    pub fn from_code(code: u32) -> Option<Self> {
        [Self::Lockstep, Self::Realtime]
            .into_iter()
            .find(|mode| *mode as u32 == code)
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }
}

/// Why world-sim ends the run for an agent ([`SenseMsg::shutdown`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum End {
    /// The run is over.
    RunEnded = 1,
    /// The agent's resolved config differs from world-sim's.
    ConfigMismatch = 2,
    /// The agent's mode differs from world-sim's.
    ModeMismatch = 3,
}

impl End {
    /// The reason of its code on the wire (`end as u32`).
    pub fn from_code(code: u32) -> Option<Self> {
        [Self::RunEnded, Self::ConfigMismatch, Self::ModeMismatch]
            .into_iter()
            .find(|end| *end as u32 == code)
    }
}

fn arr(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn vec3(a: &[f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
pub struct WireLink {
    pub partner: u32,
    /// 1 when `los_clearance` holds a value (an obstacle within reach).
    pub has_los: u32,
    pub range: f64,
    pub los_clearance: f64,
    pub los_gradient: [f64; 3],
}

#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
pub struct WireOffset {
    pub partner: u32,
    pub _pad: u32,
    pub offset: [f64; 3],
}

/// `agent/<i>/sense`: what agent i measures at one tick.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("rigidswarm::SenseMsg")]
pub struct SenseMsg {
    pub tick: i64,
    pub time: f64,
    pub link_count: u32,
    pub relative_count: u32,
    pub has_obstacle: u32,
    /// Non-zero when world-sim ends the run for this agent: an [`End`] code.
    pub shutdown: u32,
    /// 1 on the first measurements world-sim sends a new process of a dead agent it
    /// admitted into the run under way: the agent joins in flight.
    pub rejoin: u32,
    pub _pad: u32,
    pub links: [WireLink; MAX_NEIGHBOURS],
    pub obstacle_clearance: f64,
    pub obstacle_gradient: [f64; 3],
    pub relative: [WireOffset; MAX_NEIGHBOURS],
    pub operator_input: [f64; 3],
}

impl SenseMsg {
    pub fn from_measurements(m: &Measurements) -> Self {
        let mut msg = Self {
            tick: m.tick as i64,
            time: m.time,
            link_count: m.links.len().min(MAX_NEIGHBOURS) as u32,
            relative_count: m.relative_positions.len().min(MAX_NEIGHBOURS) as u32,
            has_obstacle: u32::from(m.obstacle_clearance.is_some()),
            shutdown: 0,
            rejoin: 0,
            _pad: 0,
            links: [WireLink::default(); MAX_NEIGHBOURS],
            obstacle_clearance: m.obstacle_clearance.map_or(0.0, |c| c.0),
            obstacle_gradient: m.obstacle_clearance.map_or([0.0; 3], |c| arr(&c.1)),
            relative: [WireOffset::default(); MAX_NEIGHBOURS],
            operator_input: arr(&m.operator_input),
        };
        for (slot, l) in msg.links.iter_mut().zip(&m.links) {
            *slot = WireLink {
                partner: l.partner as u32,
                has_los: u32::from(l.los_clearance.is_some()),
                range: l.range,
                los_clearance: l.los_clearance.unwrap_or(0.0),
                los_gradient: arr(&l.los_gradient),
            };
        }
        for (slot, (id, offset)) in msg.relative.iter_mut().zip(&m.relative_positions) {
            *slot = WireOffset {
                partner: *id as u32,
                _pad: 0,
                offset: arr(offset),
            };
        }
        msg
    }

    /// The last message of a run for an agent: the run ended, or the agent was refused.
    pub fn end(tick: i64, reason: End) -> Self {
        let mut msg = Self::from_measurements(&Measurements::default());
        msg.tick = tick;
        msg.shutdown = reason as u32;
        msg
    }

    /// Why world-sim ended the run for this agent, if it did.
    pub fn end_reason(&self) -> Option<End> {
        End::from_code(self.shutdown)
    }

    /// Refuses a message whose counts exceed its arrays (a bridge can carry any bytes of
    /// the right size): receivers drop and count it instead of decoding it.
    pub fn check(&self) -> Result<(), Malformed> {
        Malformed::count("sense", "link_count", self.link_count, MAX_NEIGHBOURS)?;
        Malformed::count(
            "sense",
            "relative_count",
            self.relative_count,
            MAX_NEIGHBOURS,
        )
    }

    /// The measurements (counts beyond the arrays are cut to them: [`SenseMsg::check`]
    /// says whether the message is whole).
    pub fn to_measurements(&self) -> Measurements {
        let links = (self.link_count as usize).min(MAX_NEIGHBOURS);
        let relative = (self.relative_count as usize).min(MAX_NEIGHBOURS);
        Measurements {
            tick: self.tick.max(0) as u64,
            time: self.time,
            links: self.links[..links]
                .iter()
                .map(|l| LinkMeasurement {
                    partner: l.partner as usize,
                    range: l.range,
                    los_clearance: (l.has_los == 1).then_some(l.los_clearance),
                    los_gradient: vec3(&l.los_gradient),
                })
                .collect(),
            obstacle_clearance: (self.has_obstacle == 1)
                .then(|| (self.obstacle_clearance, vec3(&self.obstacle_gradient))),
            relative_positions: self.relative[..relative]
                .iter()
                .map(|r| (r.partner as usize, vec3(&r.offset)))
                .collect(),
            operator_input: vec3(&self.operator_input),
        }
    }
}

/// On `agents/state`: what agent `id` broadcasts after a step, as the radio would carry
/// it ([`messages::compact`]: at most [`MAX_STATE_BYTES`] bytes in `payload`), behind the
/// sender and tick the receivers sort by.
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
#[type_name("rigidswarm::StateMsg")]
pub struct StateMsg {
    pub id: u32,
    /// Bytes of `payload` in use.
    pub len: u32,
    /// The tick the state was computed at; [`BOOT_TICK`] before the first step.
    pub tick: i64,
    pub payload: [u8; MAX_STATE_BYTES],
}

/// A state message that is not one of this run's.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    #[error("state message of {len} bytes, at most {MAX_STATE_BYTES}")]
    TooLong { len: usize },
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error(
        "state message headed from robot {header} at tick {tick}, its payload says robot {payload} at tick {payload_tick}"
    )]
    Header {
        header: u32,
        tick: i64,
        payload: usize,
        payload_tick: i64,
    },
}

impl StateMsg {
    /// `s` encoded by `codec`, sent at `tick` ([`BOOT_TICK`]: the boot state).
    pub fn from_state(s: &AgentState, tick: i64, codec: &StateCodec) -> Self {
        let mut payload = [0; MAX_STATE_BYTES];
        let len = codec.encode(s, u64::try_from(tick).ok(), &mut payload);
        Self {
            id: s.id as u32,
            len: len as u32,
            tick,
            payload,
        }
    }

    /// The bytes a radio or the bridge carries.
    pub fn compact_bytes(&self) -> &[u8] {
        &self.payload[..(self.len as usize).min(MAX_STATE_BYTES)]
    }

    /// The message of payload `bytes` (what the bridge carried), once they decode.
    pub fn from_payload(bytes: &[u8], codec: &StateCodec) -> Result<Self, StateError> {
        if bytes.len() > MAX_STATE_BYTES {
            return Err(StateError::TooLong { len: bytes.len() });
        }
        let (state, tick) = codec.decode(bytes)?;
        let mut payload = [0; MAX_STATE_BYTES];
        payload[..bytes.len()].copy_from_slice(bytes);
        Ok(Self {
            id: state.id as u32,
            len: bytes.len() as u32,
            tick: tick.map_or(BOOT_TICK, |t| t as i64),
            payload,
        })
    }

    /// The state, once the payload decodes and agrees with the header (a bridge or a
    /// stranger's process can publish any bytes of the right size).
    pub fn to_state(&self, codec: &StateCodec) -> Result<AgentState, StateError> {
        if self.len as usize > MAX_STATE_BYTES {
            return Err(StateError::TooLong {
                len: self.len as usize,
            });
        }
        let (state, tick) = codec.decode(self.compact_bytes())?;
        let payload_tick = tick.map_or(BOOT_TICK, |t| t as i64);
        if state.id as u32 != self.id || payload_tick != self.tick.max(BOOT_TICK) {
            return Err(StateError::Header {
                header: self.id,
                tick: self.tick,
                payload: state.id,
                payload_tick,
            });
        }
        Ok(state)
    }
}

/// `agent/<i>/cmd`: agent i's velocity command for one tick.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("rigidswarm::CmdMsg")]
pub struct CmdMsg {
    pub id: u32,
    /// The agent's [`Mode`] (handshake: world-sim refuses a mismatch).
    pub mode: u32,
    /// The tick of the measurements it answers; [`BOOT_TICK`] says "booted, ready".
    pub tick: i64,
    /// The hash of the resolved config the agent loaded (handshake).
    pub config_hash: u64,
    pub velocity: [f64; 3],
}

impl CmdMsg {
    pub fn new(id: usize, tick: i64, velocity: &Vec3, mode: Mode, config_hash: u64) -> Self {
        Self {
            id: id as u32,
            mode: mode as u32,
            tick,
            config_hash,
            velocity: arr(velocity),
        }
    }

    /// "Booted and holding every neighbour's boot state": the handshake.
    pub fn ready(id: usize, mode: Mode, config_hash: u64) -> Self {
        Self::new(id, BOOT_TICK, &Vec3::zeros(), mode, config_hash)
    }

    pub fn velocity(&self) -> Vec3 {
        vec3(&self.velocity)
    }
}

/// `world/truth`: ground truth, for recorders only.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("rigidswarm::TruthMsg")]
pub struct TruthMsg {
    pub tick: i64,
    pub time: f64,
    pub count: u32,
    pub _pad: u32,
    pub positions: [[f64; 3]; MAX_TEAM],
    pub references: [[f64; 3]; MAX_TEAM],
}

impl TruthMsg {
    pub fn new(tick: i64, time: f64, positions: &[Vec3], references: &[Vec3]) -> Self {
        let mut msg = Self {
            tick,
            time,
            count: positions.len().min(MAX_TEAM) as u32,
            _pad: 0,
            positions: [[0.0; 3]; MAX_TEAM],
            references: [[0.0; 3]; MAX_TEAM],
        };
        for (slot, p) in msg.positions.iter_mut().zip(positions) {
            *slot = arr(p);
        }
        for (slot, r) in msg.references.iter_mut().zip(references) {
            *slot = arr(r);
        }
        msg
    }
}

/// A received message whose count field exceeds what its arrays hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("malformed {message} message: {field} = {value}, at most {max}")]
pub struct Malformed {
    pub message: &'static str,
    pub field: &'static str,
    pub value: u32,
    pub max: usize,
}

impl Malformed {
    fn count(
        message: &'static str,
        field: &'static str,
        value: u32,
        max: usize,
    ) -> Result<(), Self> {
        if value as usize <= max {
            Ok(())
        } else {
            Err(Self {
                message,
                field,
                value,
                max,
            })
        }
    }
}

/// A wire message as the bytes it is made of, for carrying it off the host (the bridge):
/// every `Pod` type, whose derive checks at compile time that it has no padding byte and
/// that every bit pattern is a value.
pub trait Plain: Pod {
    /// The message's bytes (native byte order: both ends of a bridge must share it).
    fn as_bytes(&self) -> &[u8] {
        bytemuck::bytes_of(self)
    }

    /// The message of exactly `size_of::<Self>()` bytes; `None` for any other length.
    fn from_bytes(bytes: &[u8]) -> Option<Self> {
        bytemuck::try_pod_read_unaligned(bytes).ok()
    }
}

impl<T: Pod> Plain for T {}

/// Longest host name a [`BridgeLinkWire`] carries, bytes.
pub const BRIDGE_NAME_LEN: usize = 32;
/// Most link directions one [`BridgeStatsMsg`] carries.
pub const MAX_BRIDGE_LINKS: usize = 16;

/// One direction of a bridge link: what the receiving bridge counted.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
pub struct BridgeLinkWire {
    /// Sending and receiving host names, UTF-8, zero-padded.
    pub from: [u64; BRIDGE_NAME_LEN / 8],
    pub to: [u64; BRIDGE_NAME_LEN / 8],
    pub messages: u64,
    /// Messages whose sequence number never arrived.
    pub lost: u64,
    pub latency_p50_us: f64,
    pub latency_p99_us: f64,
    pub latency_max_us: f64,
}

fn name_words(name: &str) -> [u64; BRIDGE_NAME_LEN / 8] {
    let mut bytes = [0u8; BRIDGE_NAME_LEN];
    for (slot, b) in bytes.iter_mut().zip(name.as_bytes()) {
        *slot = *b;
    }
    let mut words = [0u64; BRIDGE_NAME_LEN / 8];
    for (k, word) in words.iter_mut().enumerate() {
        *word = u64::from_le_bytes(bytes[8 * k..8 * k + 8].try_into().expect("8 bytes"));
    }
    words
}

fn words_name(words: &[u64; BRIDGE_NAME_LEN / 8]) -> String {
    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

impl BridgeLinkWire {
    pub fn new(from: &str, to: &str) -> Self {
        Self {
            from: name_words(from),
            to: name_words(to),
            ..Self::default()
        }
    }

    pub fn from_name(&self) -> String {
        words_name(&self.from)
    }

    pub fn to_name(&self) -> String {
        words_name(&self.to)
    }
}

/// `bridge/stats`: the bridge on world-sim's host → world-sim, for `summary.json`: every
/// link direction of the run's bridges.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[repr(C)]
#[type_name("rigidswarm::BridgeStatsMsg")]
pub struct BridgeStatsMsg {
    pub count: u32,
    pub _pad: u32,
    pub links: [BridgeLinkWire; MAX_BRIDGE_LINKS],
}

impl BridgeStatsMsg {
    pub fn new(links: &[BridgeLinkWire]) -> Self {
        let mut msg = Self {
            count: links.len().min(MAX_BRIDGE_LINKS) as u32,
            _pad: 0,
            links: [BridgeLinkWire::default(); MAX_BRIDGE_LINKS],
        };
        for (slot, link) in msg.links.iter_mut().zip(links) {
            *slot = *link;
        }
        msg
    }

    pub fn links(&self) -> &[BridgeLinkWire] {
        &self.links[..(self.count as usize).min(MAX_BRIDGE_LINKS)]
    }
}
