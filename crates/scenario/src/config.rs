use rigidity::PotentialParams;
use rigidity::weights::WeightParams;
use serde::{Deserialize, Serialize};

mod comms;
mod estimation;
mod world;

pub use comms::*;
pub use estimation::*;
pub use world::*;

pub type Point = [f64; 3];

/// A whole run. Every table has defaults except `agents.positions`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in the run directory's name.
    #[serde(default = "default_name")]
    pub name: String,
    /// Seed of every random source of the run (noise, initial guesses).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Simulated duration, seconds.
    #[serde(default = "default_duration")]
    pub duration: f64,
    pub agents: Agents,
    #[serde(default)]
    pub world: WorldConfig,
    #[serde(default)]
    pub sensing: Sensing,
    #[serde(default)]
    pub weights: WeightParams,
    #[serde(default)]
    pub potential: PotentialParams,
    #[serde(default)]
    pub estimator: Estimator,
    #[serde(default)]
    pub consensus: Consensus,
    #[serde(default)]
    pub controller: Controller,
    #[serde(default)]
    pub quadrotor: Quadrotor,
    #[serde(default)]
    pub rates: Rates,
    /// The radio between the agents; absent: the ideal channel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub comms: Option<Comms>,
    /// Operator input profiles, one per operator-steered agent.
    #[serde(default)]
    pub operators: Vec<Operator>,
    /// Scripted faults, replayed at their simulated times.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<Fault>,
}

/// A fault scripted in the scenario (`[[faults]]`, `kind = …`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Fault {
    /// Agent `agent` stops stepping for `duration` s from `at` (a frozen process): its
    /// robot is held at hover, its neighbours age its broadcast out; then it resumes.
    Stall {
        agent: usize,
        at: f64,
        duration: f64,
    },
    /// Agent `agent` dies at `at`: its robot hovers, the run goes on with the others.
    Kill { agent: usize, at: f64 },
    /// A new process of agent `agent` (killed before) joins the run at `at`: it boots its
    /// estimates from its neighbours and the team counts it again.
    Restart { agent: usize, at: f64 },
    /// World-sim dies at `at` (SIGKILL; multi-process runs): the agents leave within 1 s,
    /// the launcher cleans up and `swarm report` rebuilds the summary. `swarm sim` ends
    /// the run there as a kill would.
    KillWorld { at: f64 },
    /// Link `link[0]–link[1]` is not measured for `duration` s from `at` (a radio or
    /// ranging failure: at both ends, whatever the geometry).
    DropLink {
        link: [usize; 2],
        at: f64,
        duration: f64,
    },
}

/// What the scripted faults say of one agent's process at a time, for every runtime.
pub trait FaultScript {
    /// Whether agent `agent` is dead at `time`: killed at or before it, and not restarted
    /// since.
    fn agent_down(&self, agent: usize, time: f64) -> bool;
    /// The time of the first scripted restart of `agent` after `after`.
    fn restart_after(&self, agent: usize, after: f64) -> Option<f64>;
    /// Whether any agent is scripted to die: the run then goes on without it.
    fn scripts_a_kill(&self) -> bool;
    /// When world-sim is scripted to die.
    fn world_kill_at(&self) -> Option<f64>;
}

impl FaultScript for [Fault] {
    fn agent_down(&self, agent: usize, time: f64) -> bool {
        let last = |pick: fn(&Fault) -> Option<(usize, f64)>| {
            self.iter()
                .filter_map(pick)
                .filter(|&(a, at)| a == agent && at <= time)
                .map(|(_, at)| at)
                .reduce(f64::max)
        };
        let killed = last(|f| match *f {
            Fault::Kill { agent, at } => Some((agent, at)),
            _ => None,
        });
        let restarted = last(|f| match *f {
            Fault::Restart { agent, at } => Some((agent, at)),
            _ => None,
        });
        match (killed, restarted) {
            (Some(k), Some(r)) => k > r,
            (Some(_), None) => true,
            (None, _) => false,
        }
    }

    fn restart_after(&self, agent: usize, after: f64) -> Option<f64> {
        self.iter()
            .filter_map(|f| match *f {
                Fault::Restart { agent: a, at } if a == agent && at > after => Some(at),
                _ => None,
            })
            .reduce(f64::min)
    }

    fn scripts_a_kill(&self) -> bool {
        self.iter().any(|f| matches!(f, Fault::Kill { .. }))
    }

    fn world_kill_at(&self) -> Option<f64> {
        self.iter()
            .filter_map(|f| match *f {
                Fault::KillWorld { at } => Some(at),
                _ => None,
            })
            .reduce(f64::min)
    }
}

impl Fault {
    pub fn at(&self) -> f64 {
        match *self {
            Self::Stall { at, .. }
            | Self::Kill { at, .. }
            | Self::Restart { at, .. }
            | Self::KillWorld { at }
            | Self::DropLink { at, .. } => at,
        }
    }

    /// When it ends (`None`: never, a kill).
    pub fn until(&self) -> Option<f64> {
        match *self {
            Self::Stall { at, duration, .. } | Self::DropLink { at, duration, .. } => {
                Some(at + duration)
            }
            Self::Kill { .. } | Self::Restart { .. } | Self::KillWorld { .. } => None,
        }
    }

    /// Whether it is in effect at `time`.
    pub fn active(&self, time: f64) -> bool {
        time >= self.at() && self.until().is_none_or(|end| time < end)
    }

    /// For events and messages: `stall agent 2`, `kill agent 3`, `drop link 0-1`.
    pub fn describe(&self) -> String {
        match *self {
            Self::Stall {
                agent, duration, ..
            } => format!("stall agent {agent} for {duration} s"),
            Self::Kill { agent, .. } => format!("kill agent {agent}"),
            Self::Restart { agent, .. } => format!("restart agent {agent}"),
            Self::KillWorld { .. } => "kill world-sim".to_owned(),
            Self::DropLink { link, duration, .. } => {
                format!("drop link {}-{} for {duration} s", link[0], link[1])
            }
        }
    }
}

fn default_name() -> String {
    "scenario".to_owned()
}
fn default_seed() -> u64 {
    1
}
fn default_duration() -> f64 {
    30.0
}

/// How an agent turns its λ7 estimates into a velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControlLaw {
    /// Rate-shaped barrier (beyond the paper, the default): the team moves λ7 at a
    /// chosen rate, `ξ_i = ξ*_i + u ĝ_i / Ŝ` with `Ŝ = Σ_j ‖ĝ_j‖²` and
    /// `u = max(β (λsafe − λ̂7)⁺, −α (λ̂7 − λb) − ρ̂)`, `ρ̂ = Σ_j ĝ_j·ξ*_j`, both sums from
    /// the consensus. The loop's stiffness is α or β, whatever the framework's gradient.
    Barrier,
    /// The paper's eq. (34): `ξ_i = −V'(λ̂7) ĝ_i + ξ*_i` with the `[potential]`.
    Gradient,
}

impl ControlLaw {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Barrier => "barrier",
            Self::Gradient => "gradient",
        }
    }
}

/// Who the operators steer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Steering {
    /// The whole team: every robot learns the operators' mean input through the consensus
    /// and adds it to its own command (an operated robot keeps its own operator's); the
    /// rigidity law shapes the team around that motion.
    Team,
    /// Only the operated robots (the paper's): the others follow as far as λ7 needs, so
    /// the centroid moves at `Σ ξ* / n`.
    Individual,
}

impl Steering {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Team => "team",
            Self::Individual => "individual",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Controller {
    /// Saturation of each agent's commanded speed, m/s.
    pub max_speed: f64,
    /// `"individual"` (default, the paper's): only the operated robots move with their
    /// operators; `"team"`: every robot moves with the operators' mean input.
    pub steering: Steering,
    /// Commands are held at zero for this long so the estimators settle first, seconds.
    pub warmup: f64,
    /// After `warmup`, each robot goes on holding still until its certificate bounds its
    /// λ̂7's error within this share of λ̂7 (`AgentState::lambda7_bound`), or until
    /// `warmup_cap`; 0 = the warm-up ends at `warmup` whatever the estimate.
    pub warmup_tolerance: f64,
    /// The longest warm-up, s (`warmup` if that is longer): a robot whose estimate is not
    /// certified by then starts anyway.
    pub warmup_cap: f64,
    /// `"barrier"` (default) or `"gradient"` (the paper's eq. 34).
    pub law: ControlLaw,
    /// Barrier law: where the certificate bounds λ̂7's error by more than
    /// `barrier_margin`, the robot acts on λ̂7 lowered by the excess (at most another
    /// `barrier_margin`), so that it never trusts its estimate more than the certificate
    /// allows. Off: the margin alone.
    pub certified_margin: bool,
    /// Barrier law: `α`, the fastest the team lets λ7 fall towards the barrier level,
    /// as a rate: `dλ7/dt ≥ −α (λ7 − λb)`, 1/s.
    pub barrier_rate: f64,
    /// Barrier law: `λb − λmin`, the margin above `potential.lambda_min` at which the
    /// barrier holds the estimate λ̂7; it must cover the estimate's error.
    pub barrier_margin: f64,
    /// Barrier law: `β`, the rate at which a team left alone brings λ7 back up to
    /// `potential.lambda_safe`, 1/s.
    pub recovery_rate: f64,
    /// Barrier law: `δ`, how close λ7 and λ8 must come (in λ units) before the barrier
    /// acts on both: the law holds the soft minimum `−δ ln(e^{−λ7/δ} + e^{−λ8/δ})`,
    /// which lies at most `δ ln 2` below λ7.
    pub cluster_width: f64,
    /// Barrier law: how many of the lowest non-trivial eigenvalues (λ7, λ8, …) the soft
    /// minimum takes. 2, λ7 and λ8, is what the agents estimate; 3 to 6 only with
    /// `estimator.mode = "oracle"`, to measure what a law over a wider cluster does where
    /// λ9 comes as close as λ8 (a symmetric team), before anyone estimates it.
    pub cluster_size: usize,
    /// Barrier law: the share of the correction an operator-steered robot takes, against
    /// 1 for the others (in (0, 1]): below 1 the followers, not the operators, do most of
    /// the work of holding λ7, so that the team follows instead of holding its operators
    /// back.
    pub operator_share: f64,
    /// Seconds an agent hovers (operator input included) after the number of robots it
    /// counts alive changes (a team mate died, stalled, came back or joined), so that its
    /// estimates settle on the new team before it moves on them; 0 = never hold.
    pub settle_time: f64,
    /// Seconds an agent's λ̂7 may stay at or below `potential.lambda_min` (after the
    /// warm-up, or after the team last changed) before it concludes that the team cannot
    /// restore rigidity and holds position (operator input included), saying so, until its
    /// λ̂7 is above λmin again or the team changes; 0 = never give up.
    pub recovery_timeout: f64,
    /// Barrier law: filter every robot's command through its own safety conditions
    /// (the level, each sensed neighbour's distance, the obstacle clearance; docs/design/
    /// safety.md), so that no operator input can take the team under λb or a pair
    /// closer than `clearance_stop`. Off: the rate-shaped law alone.
    pub safety_filter: bool,
    /// Safety filter: the distance (m) below which no pair of robots and no robot and
    /// obstacle close; 0 = the middle of the collision band,
    /// `(weights.min_clearance + weights.safe_clearance) / 2`.
    pub clearance_stop: f64,
    /// Safety filter: `κ`, the fastest a distance may close towards `clearance_stop`,
    /// as a rate (1/s): `ℓ̇ ≥ −κ (ℓ − ℓ_stop)`.
    pub clearance_rate: f64,
    /// Safety filter: `α_f`, the fastest the operators may take μ towards λb whatever
    /// the followers do, as a rate (1/s): `Σ_i ĝ_i·u_i ≥ −α_f (μ̂ − λb)`. At or above
    /// `barrier_rate`, so that it bites only where the followers cannot make up for the
    /// operators (saturated, the estimate of the operators' pull late).
    pub filter_rate: f64,
}

impl Controller {
    /// When the warm-up ends at the latest, s.
    pub fn warmup_end_cap(&self) -> f64 {
        self.warmup.max(self.warmup_cap)
    }
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            max_speed: 1.0,
            steering: Steering::Individual,
            warmup: 2.0,
            warmup_tolerance: 0.05,
            warmup_cap: 10.0,
            law: ControlLaw::Barrier,
            certified_margin: true,
            barrier_rate: 1.0,
            barrier_margin: 1.5,
            recovery_rate: 0.3,
            cluster_width: 0.5,
            cluster_size: 2,
            operator_share: 1.0,
            settle_time: 0.5,
            recovery_timeout: 10.0,
            safety_filter: true,
            clearance_stop: 0.0,
            clearance_rate: 1.0,
            filter_rate: 3.0,
        }
    }
}

/// Quadrotor translational model tracking a reference point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Quadrotor {
    /// Linear drag per unit mass, 1/s.
    pub drag: f64,
    /// Largest thrust per unit mass, m/s².
    pub max_thrust: f64,
    /// Largest tilt of the thrust from vertical, degrees.
    pub max_tilt_deg: f64,
    /// Time constant of the first-order attitude (thrust direction) response, seconds.
    pub attitude_time_constant: f64,
    /// Position gain of the tracking controller, 1/s².
    pub kp: f64,
    /// Velocity gain of the tracking controller, 1/s.
    pub kd: f64,
}

impl Default for Quadrotor {
    fn default() -> Self {
        Self {
            drag: 0.3,
            max_thrust: 20.0,
            max_tilt_deg: 35.0,
            attitude_time_constant: 0.05,
            kp: 16.0,
            kd: 8.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rates {
    /// Agent step rate (estimators and controller), Hz.
    pub agent_hz: f64,
    /// Physics (RK4) rate, Hz; a whole multiple of `agent_hz`.
    pub physics_hz: f64,
    /// Time-series logging rate, Hz; `agent_hz` is a whole multiple of it.
    pub log_hz: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            agent_hz: 500.0,
            physics_hz: 1000.0,
            log_hz: 50.0,
        }
    }
}

/// How a person steers one robot: a bounded velocity `ξ*` added to its command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Operator {
    pub agent: usize,
    /// Bound on the operator's velocity input, m/s.
    pub max_speed: f64,
    /// Scripted waypoints `[t_start, x, y, z]`: from `t_start` on, the operator steers the
    /// robot towards the point (proportionally, gain 1/s, bounded by `max_speed`).
    #[serde(default)]
    pub waypoints: Vec<[f64; 4]>,
    /// Velocity segments `[t_start, t_end, vx, vy, vz]` (m/s), clipped to `max_speed`.
    #[serde(default)]
    pub segments: Vec<[f64; 5]>,
}
