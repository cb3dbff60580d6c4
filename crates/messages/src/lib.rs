//! What crosses between an agent and the rest of a run, in the pipeline's own types: the
//! measurements an agent receives each tick ([`Measurements`]) and the state it broadcasts
//! to its neighbours ([`AgentState`]). The world produces the first, the pipeline both,
//! the wire converts them to fixed-capacity messages. Vectors are world-aligned, SI units.

/// What happens during a run (links gained and lost, agents dying and rejoining, ...):
/// the world records them, the run directory holds them.
pub mod channel;
pub mod compact;
pub mod events;

/// A 3-vector in the world-aligned frame (the same type as `rigidity::Vec3`).
pub type Vec3 = nalgebra::Vector3<f64>;

/// Seconds without a new command from an agent that is alive (stopped, starved of CPU)
/// after which its robot is held at hover instead of flying on its last command: ~50
/// ticks at 1 kHz, far more than the isolated misses of a busy machine.
pub const HOLD_AFTER_S: f64 = 0.05;

/// Seconds after which a neighbour's broadcast is too old to use (a stalled or dead
/// neighbour's frozen estimates are left out of the step).
pub const STATE_MAX_AGE_S: f64 = 0.1;

/// Largest team a run supports: the fixed capacity of every per-robot array that crosses
/// between processes.
pub const MAX_TEAM: usize = 64;

/// Seconds without news of a robot (its own heartbeat, relayed hop by hop) after which its
/// team mates count it gone: a dead or stalled agent leaves the team's normalisations.
/// Far above the relay delay (one agent tick per hop), just above [`STATE_MAX_AGE_S`]
/// (after which its broadcast is out of every step already).
pub const MEMBER_TIMEOUT_S: f64 = 0.15;

/// Fewest robots that can be rigid in 3-D with a λ7 to hold: two robots have a 6×6
/// rigidity matrix of rank 1 (3n − 6 = 0 non-trivial modes). An agent that counts fewer
/// alive holds position (ignoring its operator) until its team is back.
pub const MIN_RIGID_TEAM: usize = 3;

/// Consensus channels, each tracking the team average of one local quantity:
/// `0..6` `T_iᵀ v̂_i` (the six null-space coordinates), `6..9` `v̂_i ∘ v̂_i`,
/// [`GRADIENT_SQ`] `‖ĝ_i‖²` and [`OPERATOR_RATE`] `ĝ_i·ξ*_i` (the barrier controller's
/// team sums), `11..17` `T_iᵀ û_i` and [`U_SQ`] `‖û_i‖²`, [`V_DOT_U`] `v̂_i·û_i` (the
/// deflated iteration for λ8's eigenvector `û`), [`STEER`] `19..22` the operator input
/// `ξ*_i` (zero for a robot nobody steers) and [`OPERATED`] 1 for an operated robot
/// (team steering: their ratio is the operators' mean intent), `23..26` `p̂_i`, `26..32`
/// the second moments `p̂x², p̂y², p̂z², p̂x p̂y, p̂x p̂z, p̂y p̂z`. The paper's estimator
/// needs the first twenty-three; the projected one all thirty-four, `23..32` giving the
/// Gram matrix `TᵀT/n`, [`RAYLEIGH`], [`RESIDUAL_SQ`] and [`MODEL_ERROR`] the certificate
/// of λ̂7.
pub const CHANNELS: usize = 35;
pub const PAPER_CHANNELS: usize = 23;
/// Channel of `‖ĝ_i‖²`, agent i's squared gradient estimate of the controlled level.
pub const GRADIENT_SQ: usize = 9;
/// Channel of `ĝ_i·ξ*_i`, the rate at which agent i's operator input moves that level.
pub const OPERATOR_RATE: usize = 10;
/// First of the six channels `T_iᵀ û_i`.
pub const U_NULL_SPACE: usize = 11;
/// Channel of `‖û_i‖²`.
pub const U_SQ: usize = 17;
/// Channel of `v̂_i·û_i`, what deflation removes from û.
pub const V_DOT_U: usize = 18;
/// First of the three channels `ξ*_i`, the operator input (team steering).
pub const STEER: usize = 19;
/// Channel of 1 for an operated robot, 0 for the others (team steering).
pub const OPERATED: usize = 22;
/// First of the three channels `p̂_i`; the six second moments follow.
pub const POSITION: usize = 23;
/// Channel of `v̂_i·(𝓡̂ v̂)_i`: its average is `v̂ᵀ𝓡̂v̂ / n`, the Rayleigh quotient's numerator.
pub const RAYLEIGH: usize = 32;
/// Channel of `‖(𝓡̂ w)_i − θ w_i‖²`, θ the agent's Rayleigh quotient: its
/// average over `‖w‖²/n` is the square of the residual of λ̂7's eigenpair.
pub const RESIDUAL_SQ: usize = 33;
/// Channel of `Σ_j W_ij |o_ij·Δv_ij| ‖Δv_ij‖ √2 |‖p̂_i − p̂_j‖ − ℓ_ij|`: to first order, how far
/// the position estimate's distortion moves λ7 of the agents' 𝓡̂ from that of the truth.
pub const MODEL_ERROR: usize = 34;

/// The special agent anchors two neighbours (ι, κ).
pub const MAX_ANCHORS: usize = 2;

/// The numbers of an agent's broadcast that its neighbours' consensus and power iterations
/// read: the PI consensus state, the spectrum estimates and the collision terms. Plain
/// `f64`s in `repr(C)`, so the wire carries the block as it is.
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Estimates {
    /// `(z_i, w_i)` of the PI average consensus, one entry per channel.
    pub consensus_z: [f64; CHANNELS],
    pub consensus_w: [f64; CHANNELS],
    /// `λ̂7_i` (Corollary V.4).
    pub lambda7_hat: f64,
    /// `λ̂8_i`, from û as λ̂7 from v̂.
    pub lambda8_hat: f64,
    /// `b_i`, the certificate: agent i's bound on `|λ̂7_i − λ7|` from the residual of its
    /// eigenpair and the gap to λ̂8 (Kato–Temple), all through consensus; NaN where it has
    /// none (the paper's estimator, an unconverged Gram matrix).
    pub lambda7_bound: f64,
    /// `c_i`, the collision factor (α is 2-hop information).
    pub collision_factor: f64,
    /// `E_i = Σ_j W_ij s_ij²` over this agent's edges, for v̂ and for û: each of those
    /// weights carries `c_i`, so a neighbour k whose distance enters `c_i` moves all of
    /// them; with `E_i` it has the exact gradient instead of the 1-hop part alone.
    pub edge_energy: [f64; 2],
}

impl Estimates {
    /// Every estimate zero, no certificate, no collision penalty.
    pub const BOOT: Self = Self {
        consensus_z: [0.0; CHANNELS],
        consensus_w: [0.0; CHANNELS],
        lambda7_hat: 0.0,
        lambda8_hat: 0.0,
        lambda7_bound: f64::NAN,
        collision_factor: 1.0,
        edge_energy: [0.0; 2],
    };
}

/// What an agent broadcasts to its neighbours after each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentState {
    pub id: usize,
    /// The tick this state was computed at (neighbours use it at tick + 1).
    pub tick: u64,
    /// `p̂_i`: estimated position relative to the common origin.
    pub position: Vec3,
    /// `v̂_i`: this agent's block of the rigidity eigenvector estimate.
    pub eigenvector: Vec3,
    /// `û_i`: this agent's block of the estimate of λ8's eigenvector (a second power
    /// iteration, deflated by v̂).
    pub eigenvector8: Vec3,
    /// The consensus variables and the estimates they carry (one block, as the wire
    /// carries it).
    pub estimates: Estimates,
    /// Special agent only: `(ι, m_ι)`, `(κ, m_κ)` with `m = p − p_ic` measured.
    pub anchors: [Option<(usize, Vec3)>; MAX_ANCHORS],
    /// Membership without a centre: per robot id, the simulated time of the newest
    /// heartbeat of it this agent knows (its own, or relayed by a neighbour: a
    /// max-consensus); negative = never heard of.
    pub heard: [f64; MAX_TEAM],
    /// `false` while a (re)started agent has not yet booted its estimates from its
    /// neighbours: its broadcast is not to be used.
    pub joined: bool,
    /// `true` while this agent holds position because its λ̂7 stayed at or below λmin
    /// longer than `controller.recovery_timeout`: it concluded that the team cannot
    /// restore rigidity.
    pub holding: bool,
}

impl AgentState {
    /// Agent `id` of a team of `n` at the origin with every estimate zero, joined, every
    /// team mate heard of at t = 0: the base of a boot state (struct update syntax).
    pub fn blank(id: usize, n: usize) -> Self {
        Self {
            id,
            tick: 0,
            position: Vec3::zeros(),
            eigenvector: Vec3::zeros(),
            eigenvector8: Vec3::zeros(),
            estimates: Estimates::BOOT,
            anchors: [None; MAX_ANCHORS],
            heard: boot_heard(n),
            joined: true,
            holding: false,
        }
    }

    /// Whether every number a neighbour or the recorder reads is finite.
    pub fn is_finite(&self) -> bool {
        all_finite(self.position.as_slice())
            & all_finite(self.eigenvector.as_slice())
            & all_finite(self.eigenvector8.as_slice())
            & all_finite(&[self.estimates.lambda7_hat, self.estimates.lambda8_hat])
    }

    /// The robots this agent counts alive at simulated time `time` among ids `0..n`, heard
    /// of within `timeout` s ([`alive_in`] of its heartbeats).
    pub fn alive(&self, time: f64, n: usize, timeout: f64) -> impl Iterator<Item = usize> + '_ {
        alive_in(&self.heard, time, n, timeout)
    }

    /// How many robots this agent counts alive at `time` (at least itself).
    pub fn live_count(&self, time: f64, n: usize, timeout: f64) -> usize {
        self.alive(time, n, timeout).count().max(1)
    }
}

/// Whether every one of `xs` is finite. `x · 0` is 0 for a finite x and NaN for an
/// infinite or NaN one, so the sum of them all is 0 exactly when every x is finite: four
/// sums side by side, without a branch, in vector lanes (every agent checks every
/// neighbour's broadcast, some sixty numbers, at every tick).
#[inline]
pub fn all_finite(xs: &[f64]) -> bool {
    let mut lanes = [0.0f64; 4];
    let chunks = xs.chunks_exact(4);
    let rest = chunks.remainder();
    for chunk in chunks {
        for (lane, x) in lanes.iter_mut().zip(chunk) {
            *lane += x * 0.0;
        }
    }
    let mut total = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    for x in rest {
        total += x * 0.0;
    }
    total == 0.0
}

/// The robots among ids `0..n` that heartbeats `heard` count alive at `time`: those
/// heard of within `timeout` s ([`MEMBER_TIMEOUT_S`] on the ideal channel; the scenario
/// derives a longer one for a radio that delays and loses).
pub fn alive_in(
    heard: &[f64; MAX_TEAM],
    time: f64,
    n: usize,
    timeout: f64,
) -> impl Iterator<Item = usize> + '_ {
    (0..n.min(MAX_TEAM)).filter(move |&k| heard[k] >= 0.0 && time - heard[k] <= timeout)
}

/// The heartbeats of a team booted together at t = 0: every configured robot counts as
/// heard of at the start.
pub fn boot_heard(n: usize) -> [f64; MAX_TEAM] {
    let mut heard = [-1.0; MAX_TEAM];
    for h in heard.iter_mut().take(n) {
        *h = 0.0;
    }
    heard
}

/// One step's result: the velocity command and the state to broadcast.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentOutput {
    pub command: Vec3,
    pub state: AgentState,
}

/// One sensed link `i–j` as agent i sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkMeasurement {
    pub partner: usize,
    /// Measured range `ℓ_ij`, metres (noisy).
    pub range: f64,
    /// Line-of-sight clearance `ℓ_ijo` of the segment to the nearest obstacle, metres;
    /// `None` when no obstacle is near enough to matter (≥ ℓ_safe).
    pub los_clearance: Option<f64>,
    /// `∂ℓ_ijo/∂p_i` (zero when `los_clearance` is `None`).
    pub los_gradient: Vec3,
}

/// Everything agent i measures at one tick.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Measurements {
    pub tick: u64,
    /// Simulated time, seconds.
    pub time: f64,
    /// Sensed links, by partner id ascending.
    pub links: Vec<LinkMeasurement>,
    /// Own clearance to the nearest obstacle and its gradient w.r.t. `p_i`; `None` when
    /// no obstacle is within ℓ_safe.
    pub obstacle_clearance: Option<(f64, Vec3)>,
    /// Special agent only: measured relative positions `p_j − p_i` (range + bearing) of
    /// its sensed neighbours.
    pub relative_positions: Vec<(usize, Vec3)>,
    /// The operator's bounded velocity input `ξ*_i` (zero for agents nobody steers).
    pub operator_input: Vec3,
}

/// What one tick gives an agent.
#[derive(Debug, Clone, Copy)]
pub struct StepInputs<'a> {
    /// The tick's length, seconds.
    pub dt: f64,
    /// This agent's measurements of the tick.
    pub measurements: &'a Measurements,
    /// The states the agent holds of others (the previous tick's); they may be any
    /// agents' (only sensed partners' are to be read).
    pub broadcasts: &'a [AgentState],
}

/// An agent's algorithm as every runtime drives it: a pure step from this tick's
/// measurements and the neighbours' broadcasts of the previous tick to a command and the
/// state to broadcast. The pipeline's `Agent` is one; a researcher's controller is another.
pub trait AgentStep {
    /// The state to broadcast now (before the first step: the boot state).
    fn state(&self) -> &AgentState;
    /// One tick: this tick's measurements and the broadcasts it holds to a command and
    /// the state to broadcast.
    fn step(&mut self, inputs: StepInputs<'_>) -> AgentOutput;
    /// Called once, before the first step, on an agent (re)started into a run already
    /// under way: it has no boot state its neighbours share and should take its
    /// estimates from them. The default does nothing (the boot guesses stand).
    fn join_in_flight(&mut self) {}
}

// What a team (the agents, in this process or as processes over IPC) tells the drive
// loop of one tick's exchange: one vocabulary for both runtimes.

/// How one tick's exchange with the team ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Exchange {
    /// Every live agent's command for the tick is in.
    Commands,
    /// The stop flag was raised while waiting.
    Stopped,
    /// Lockstep: a live agent sent no command for the tick within the stall timeout.
    Stalled { agent: usize, waited_s: f64 },
}

/// An agent whose commands stopped coming (it is alive but silent) or came back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stall {
    pub agent: usize,
    /// `true`: its robot is now held at hover; `false`: its commands are back.
    pub held: bool,
    /// Ticks without a new command when the hold began (0 on resuming).
    pub missed_ticks: u64,
}

/// What a team noticed during its exchanges, for the drive loop to record.
#[derive(Debug, Default)]
pub struct TeamChanges {
    /// Agents whose commands stopped (held at hover) or came back.
    pub stalls: Vec<Stall>,
    pub deaths: Vec<usize>,
    pub rejoins: Vec<usize>,
}

/// What one tick gives the team.
#[derive(Debug, Clone, Copy)]
pub struct TickInputs<'a> {
    pub tick: u64,
    /// `measurements[i]`: agent i's.
    pub measurements: &'a [Measurements],
    /// Raised (Ctrl-C) to give up a wait for the agents.
    pub stop: &'a std::sync::atomic::AtomicBool,
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn any_value() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => -1e6..1e6f64,
            1 => Just(f64::MAX),
            1 => Just(-f64::MAX),
            1 => Just(f64::MIN_POSITIVE),
            1 => Just(-0.0),
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => Just(f64::NEG_INFINITY),
        ]
    }

    proptest! {
        /// The branch-free check answers as `is_finite` on every element, for any length
        /// (the lanes' remainder too) and at the extremes (MAX · 0 is 0, no overflow).
        #[test]
        fn all_finite_is_every_element_finite(
            xs in prop::collection::vec(any_value(), 0..70),
        ) {
            prop_assert_eq!(all_finite(&xs), xs.iter().all(|x| x.is_finite()));
        }
    }
}
