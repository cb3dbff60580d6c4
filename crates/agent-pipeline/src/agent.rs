use nalgebra::{Matrix3, Matrix6, Vector6};
use rigidity::weights::{WeightParams, product_rule};
use rigidity::{PotentialParams, Vec3, null_space_block};
use scenario::{Consensus, EigenGains, EstimatorMode, Scenario};

use crate::consensus::{CHANNELS, PAPER_CHANNELS, consensus_inputs, pi_consensus_derivative};
use crate::inputs::{LinkMeasurement, Measurements};

/// The special agent anchors two neighbours (ι, κ).
pub const MAX_ANCHORS: usize = 2;

/// Switch to another anchor pair only when its |sin| beats the current one's by this
/// much, so that ι and κ do not chatter between near-equal choices.
const ANCHOR_HYSTERESIS: f64 = 0.1;

/// Largest speed of the position estimator's correction (range and anchor terms), m/s;
/// far above what convergence from a good guess needs.
const MAX_POSITION_CORRECTION: f64 = 100.0;

/// Smallest `(min pivot / max pivot)²` of the Gram estimate's Cholesky factor that the
/// projected estimator inverts.
const GRAM_MIN_CONDITION: f64 = 1e-4;

/// What one agent needs to know of the scenario: its identity, the team size, and the
/// parameters. No positions, no world.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentConfig {
    pub id: usize,
    pub n: usize,
    pub special: usize,
    pub weights: WeightParams,
    pub potential: PotentialParams,
    pub mode: EstimatorMode,
    pub gains: EigenGains,
    pub position_gain: f64,
    pub anchor_gain: f64,
    pub consensus: Consensus,
    pub max_speed: f64,
    pub warmup: f64,
}

impl AgentConfig {
    pub fn from_scenario(scenario: &Scenario, id: usize) -> Self {
        Self {
            id,
            n: scenario.n(),
            special: scenario.agents.special,
            weights: scenario.weights,
            potential: scenario.potential,
            mode: scenario.estimator.mode,
            gains: scenario.estimator.gains(),
            position_gain: scenario.estimator.position_gain,
            anchor_gain: scenario.estimator.anchor_gain,
            consensus: scenario.consensus,
            max_speed: scenario.controller.max_speed,
            warmup: scenario.controller.warmup,
        }
    }

    pub fn is_special(&self) -> bool {
        self.id == self.special
    }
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
    pub consensus_z: [f64; CHANNELS],
    pub consensus_w: [f64; CHANNELS],
    /// `λ̂7_i` (Corollary V.4).
    pub lambda7_hat: f64,
    /// `c_i`, the collision factor (α is 2-hop information).
    pub collision_factor: f64,
    /// Special agent only: `(ι, m_ι)`, `(κ, m_κ)` with `m = p − p_ic` measured.
    pub anchors: [Option<(usize, Vec3)>; MAX_ANCHORS],
}

/// One step's result: the velocity command and the state to broadcast.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentOutput {
    pub command: Vec3,
    pub state: AgentState,
}

/// One robot's estimator-controller pipeline.
#[derive(Debug, Clone)]
pub struct Agent {
    config: AgentConfig,
    state: AgentState,
    anchor_pair: Option<(usize, usize)>,
}

/// Per-neighbour quantities of one step.
struct Neighbour<'a> {
    link: &'a LinkMeasurement,
    state: &'a AgentState,
    /// `p̂_i − p̂_j` scaled to the measured range `ℓ_ij`.
    offset: Vec3,
    /// Unit vector of `offset`.
    unit: Vec3,
    /// Collision factor term `s(ℓ_ij)` and its derivative.
    proximity: (f64, f64),
}

impl Agent {
    /// A fresh agent with an initial guess of its position in the common frame and an
    /// initial eigenvector estimate (random, so that it is not orthogonal to v).
    pub fn new(config: AgentConfig, position_guess: Vec3, eigenvector_guess: Vec3) -> Self {
        let z = consensus_inputs(&position_guess, &eigenvector_guess);
        let mut state = AgentState {
            id: config.id,
            tick: 0,
            position: position_guess,
            eigenvector: eigenvector_guess,
            consensus_z: z,
            consensus_w: [0.0; CHANNELS],
            lambda7_hat: 0.0,
            collision_factor: 1.0,
            anchors: [None; MAX_ANCHORS],
        };
        state.lambda7_hat = lambda7_hat(&config.gains, &state.consensus_z);
        Self {
            config,
            state,
            anchor_pair: None,
        }
    }

    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// The state to broadcast (before the first step: the initial one).
    pub fn state(&self) -> &AgentState {
        &self.state
    }

    /// One tick: uses this agent's measurements and the states its neighbours broadcast at
    /// the previous tick (any list; only sensed partners are read). Integrates every
    /// filter by one explicit Euler step of `dt` and returns the command to apply.
    pub fn step(
        &mut self,
        dt: f64,
        measurements: &Measurements,
        broadcasts: &[AgentState],
    ) -> AgentOutput {
        let cfg = &self.config;
        let own = self.state;
        let neighbours: Vec<Neighbour> = measurements
            .links
            .iter()
            .filter_map(|link| {
                let state = broadcasts
                    .iter()
                    .find(|s| s.id == link.partner && s.id != cfg.id)?;
                let offset = own.position - state.position;
                let norm = offset.norm();
                let unit = if norm > 1e-9 {
                    offset / norm
                } else {
                    Vec3::zeros()
                };
                Some(Neighbour {
                    link,
                    state,
                    // Direction from the estimates, length from the measured range: the
                    // same at convergence, and 𝓡̂ (so the explicit step's stiffness) stays
                    // bounded by the sensing range while the estimates are off.
                    offset: unit * link.range,
                    unit,
                    proximity: cfg.weights.clearance_factor(link.range),
                })
            })
            .collect();

        // Collision factor c_i = Π_k s(ℓ_ik) · s(o_i) and ∂c_i/∂p_i.
        let mut factors: Vec<(f64, f64, Vec3)> = neighbours
            .iter()
            .map(|nb| (nb.proximity.0, nb.proximity.1, nb.unit))
            .collect();
        if let Some((clearance, gradient)) = measurements.obstacle_clearance {
            let (value, derivative) = cfg.weights.clearance_factor(clearance);
            factors.push((value, derivative, gradient));
        }
        let (collision_factor, contributions) = product_rule(&factors);
        let collision_gradient: Vec3 = contributions.iter().sum();

        // Weights W_ij and ∂W_ij/∂p_i of the edges touching i (the 1-hop controller).
        let weights: Vec<(f64, Vec3)> = neighbours
            .iter()
            .map(|nb| edge_weight(&cfg.weights, nb, collision_factor, &collision_gradient))
            .collect();

        // Eigenvector estimator (eq. 17/24 corrected) from the consensus outputs.
        let z = &own.consensus_z;
        let v2_bar = (z[6] + z[7] + z[8]) / 3.0;
        let averages = Vector6::new(z[0], z[1], z[2], z[3], z[4], z[5]);
        let block = null_space_block(&own.position);
        let projection: Vec3 = match cfg.mode {
            EstimatorMode::Paper => cfg.n as f64 * (block * averages),
            EstimatorMode::Projected => block * gram_solve(z, &averages),
        };
        let mut rigidity_product = Vec3::zeros();
        for (nb, &(w, _)) in neighbours.iter().zip(&weights) {
            rigidity_product +=
                w * nb.offset * nb.offset.dot(&(own.eigenvector - nb.state.eigenvector));
        }
        let g = cfg.gains;
        let eigenvector_rate =
            -g.k1 * projection - g.k2 * rigidity_product - g.k3 * (v2_bar - 1.0) * own.eigenvector;

        // Controller (eq. 34): normalized gradient estimate, potential gain, saturation.
        let command = if measurements.time < cfg.warmup {
            Vec3::zeros()
        } else {
            let normalisation = 3.0 * cfg.n as f64 * v2_bar;
            let mut gradient = Vec3::zeros();
            if normalisation > 1e-9 {
                for (nb, &(w, dw)) in neighbours.iter().zip(&weights) {
                    let dv = own.eigenvector - nb.state.eigenvector;
                    let s = nb.offset.dot(&dv);
                    gradient += 2.0 * w * s * dv + s * s * dw;
                }
                gradient /= normalisation;
            }
            let rigidity_velocity = -cfg.potential.derivative(own.lambda7_hat) * gradient;
            saturate(
                rigidity_velocity + measurements.operator_input,
                cfg.max_speed,
            )
        };

        // Position estimator (eq. 25) with own-velocity feed-forward. ι and κ anchor to
        // the special agent's broadcast estimate plus the measured offset, so the origin
        // may drift with the special agent without distorting relative positions.
        let mut position_rate = Vec3::zeros();
        for nb in &neighbours {
            let towards = nb.state.position - own.position;
            position_rate += cfg.position_gain
                * (towards.norm_squared() - nb.link.range * nb.link.range)
                * towards;
        }
        if cfg.is_special() {
            position_rate -= cfg.anchor_gain * own.position;
        } else if let Some(nb) = neighbours.iter().find(|nb| nb.state.id == cfg.special) {
            for (id, offset) in nb.state.anchors.iter().flatten() {
                if *id == cfg.id {
                    position_rate -=
                        cfg.anchor_gain * (own.position - (nb.state.position + offset));
                }
            }
        }
        // The range term is cubic in the estimates: bound it, so that estimates far off
        // (a lost neighbour, a wild transient) slow down instead of blowing up.
        let correction = position_rate.norm();
        if correction > MAX_POSITION_CORRECTION {
            position_rate *= MAX_POSITION_CORRECTION / correction;
        }
        position_rate += command;

        // PI consensus on the local inputs of this tick.
        let channels = match cfg.mode {
            EstimatorMode::Paper => PAPER_CHANNELS,
            EstimatorMode::Projected => CHANNELS,
        };
        let u = consensus_inputs(&own.position, &own.eigenvector);
        let c = cfg.consensus;
        let (dz, dw) = pi_consensus_derivative(
            c.gamma,
            c.k_p,
            c.k_i,
            channels,
            &u,
            &own.consensus_z,
            &own.consensus_w,
            neighbours
                .iter()
                .map(|nb| (&nb.state.consensus_z, &nb.state.consensus_w)),
        );

        let anchors = if cfg.is_special() {
            self.choose_anchors(measurements)
        } else {
            [None; MAX_ANCHORS]
        };
        let mut next = own;
        next.tick = measurements.tick;
        next.position += dt * position_rate;
        next.eigenvector += dt * eigenvector_rate;
        for k in 0..channels {
            next.consensus_z[k] += dt * dz[k];
            next.consensus_w[k] += dt * dw[k];
        }
        next.lambda7_hat = lambda7_hat(&self.config.gains, &next.consensus_z);
        next.collision_factor = collision_factor;
        next.anchors = anchors;
        self.state = next;
        AgentOutput {
            command,
            state: next,
        }
    }

    /// ι, κ: the pair of measured neighbours whose offsets are farthest from collinear
    /// (largest |sin| of their angle), with hysteresis.
    fn choose_anchors(
        &mut self,
        measurements: &Measurements,
    ) -> [Option<(usize, Vec3)>; MAX_ANCHORS] {
        let rel = &measurements.relative_positions;
        let sine = |a: &Vec3, b: &Vec3| a.cross(b).norm() / (a.norm() * b.norm()).max(1e-12);
        let find = |id: usize| rel.iter().find(|r| r.0 == id).map(|r| r.1);
        let current = self
            .anchor_pair
            .and_then(|(a, b)| Some((a, b, sine(&find(a)?, &find(b)?))));
        let mut best: Option<(usize, usize, f64)> = None;
        for (k, a) in rel.iter().enumerate() {
            for b in &rel[k + 1..] {
                let s = sine(&a.1, &b.1);
                if best.is_none_or(|x| s > x.2) {
                    best = Some((a.0, b.0, s));
                }
            }
        }
        let chosen = match (current, best) {
            (Some(c), Some(b)) if b.2 <= c.2 + ANCHOR_HYSTERESIS => Some(c),
            (_, b) => b,
        };
        self.anchor_pair = chosen.map(|(a, b, _)| (a, b));
        match chosen {
            Some((a, b, _)) => [
                Some((a, find(a).expect("measured"))),
                Some((b, find(b).expect("measured"))),
            ],
            None => [None; MAX_ANCHORS],
        }
    }
}

/// `λ̂7 = (k3/k2)(1 − v̄2)` with `v̄2` the mean of the three squared-component channels.
fn lambda7_hat(gains: &EigenGains, z: &[f64; CHANNELS]) -> f64 {
    let v2_bar = (z[6] + z[7] + z[8]) / 3.0;
    gains.k3 / gains.k2 * (1.0 - v2_bar)
}

/// `(TᵀT/n)⁻¹ a` with the Gram matrix built from the consensus averages of `p̂` and its
/// second moments: `[[I, A(p̄)], [A(p̄)ᵀ, avg(AᵀA)]]`.
fn gram_solve(z: &[f64; CHANNELS], a: &Vector6<f64>) -> Vector6<f64> {
    let (px, py, pz) = (z[9], z[10], z[11]);
    let (xx, yy, zz, xy, xz, yz) = (z[12], z[13], z[14], z[15], z[16], z[17]);
    #[rustfmt::skip]
    let rotation = Matrix3::new(
        py,  pz,  0.0,
        -px, 0.0, pz,
        0.0, -px, -py,
    );
    #[rustfmt::skip]
    let second = Matrix3::new(
        xx + yy, yz,      -xz,
        yz,      xx + zz, xy,
        -xz,     xy,      yy + zz,
    );
    let mut gram = Matrix6::identity();
    gram.fixed_view_mut::<3, 3>(0, 3).copy_from(&rotation);
    gram.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&rotation.transpose());
    gram.fixed_view_mut::<3, 3>(3, 3).copy_from(&second);
    // Until consensus has converged, the channels hold local (rank-3) moments and the
    // "Gram matrix" is singular or indefinite. Then the deflation term is left out: the
    // unscaled TTᵀ direction instead would have gain k1·μmax/n, far too stiff for the
    // step. The true Gram's conditioning is far above the threshold (μmin/μmax ≈ 0.02
    // for the octahedron), and consensus reaches it within a few time constants 1/γ.
    match gram.cholesky() {
        Some(c) => {
            let pivots = c.l_dirty().diagonal();
            let (lo, hi) = (pivots.min(), pivots.max());
            if lo * lo > GRAM_MIN_CONDITION * hi * hi {
                c.solve(a)
            } else {
                Vector6::zeros()
            }
        }
        None => Vector6::zeros(),
    }
}

/// `W_ij = α β γa γb` and `∂W_ij/∂p_i` as agent i estimates them: ranges measured, the
/// direction from the position estimates, line-of-sight clearance from sensing, `c_j`
/// from j's broadcast. Pairs not touching i are left out (the paper's 1-hop controller).
fn edge_weight(params: &WeightParams, nb: &Neighbour, c_i: f64, grad_c_i: &Vec3) -> (f64, Vec3) {
    let range = nb.link.range;
    let (gamma_range, d_gamma_range) = params.gamma_range(range);
    let (beta, d_beta) = params.beta(range);
    let (gamma_los, d_gamma_los) = match nb.link.los_clearance {
        Some(clearance) => {
            let (value, derivative) = params.clearance_factor(clearance);
            (value, derivative * nb.link.los_gradient)
        }
        None => (1.0, Vec3::zeros()),
    };
    let c_j = nb.state.collision_factor;
    // c_j contains the factor s(ℓ_ij) too; its derivative w.r.t. p_i is c_j / s · s'.
    let (s_ij, ds_ij) = nb.proximity;
    let grad_c_j = if s_ij > 1e-12 {
        c_j / s_ij * ds_ij * nb.unit
    } else {
        Vec3::zeros()
    };
    let alpha = c_i * c_j;
    let weight = alpha * beta * gamma_range * gamma_los;
    let gradient = beta * gamma_range * gamma_los * (c_j * grad_c_i + c_i * grad_c_j)
        + alpha * gamma_los * (d_beta * gamma_range + beta * d_gamma_range) * nb.unit
        + alpha * beta * gamma_range * d_gamma_los;
    (weight, gradient)
}

fn saturate(v: Vec3, max: f64) -> Vec3 {
    let speed = v.norm();
    if speed > max { v * (max / speed) } else { v }
}
