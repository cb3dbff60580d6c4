//! The gradient controller (eq. 34): the weights `W_ij` and `∂W_ij/∂p_i` of the edges
//! touching i as agent i estimates them, the normalised λ7 gradient estimate, the
//! potential's gain and the speed saturation.

use messages::{
    CHANNELS, GRADIENT_SQ, LinkMeasurement, Measurements, OPERATED, OPERATOR_RATE, STEER, Vec3,
};
use rigidity::weights::{WeightParams, product_rule_of};
use scenario::{ControlLaw, Steering};

use crate::AgentConfig;
use crate::neighbours::Neighbour;

/// `c_i = Π_k s(ℓ_ik) · s(o_i)` and `∂c_i/∂p_i`, from the measured ranges and obstacle
/// clearance.
pub(crate) fn collision_factor(
    params: &WeightParams,
    neighbours: &[Neighbour],
    measurements: &Measurements,
) -> (f64, Vec3) {
    let obstacle = measurements
        .obstacle_clearance
        .map(|(clearance, gradient)| {
            let (value, derivative) = params.clearance_factor(clearance);
            (value, derivative, gradient)
        });
    let factors = neighbours
        .iter()
        .map(|nb| (nb.proximity.0, nb.proximity.1, nb.unit))
        .chain(obstacle);
    let (value, contributions) = product_rule_of(factors);
    (value, contributions.sum())
}

/// `W_ij = α β γa γb` and `∂W_ij/∂p_i` as agent i estimates them: ranges measured, the
/// direction from the position estimates, line-of-sight clearance from sensing, `c_j`
/// from j's broadcast. Pairs not touching i are left out (the paper's 1-hop controller).
pub(crate) fn edge_weight(
    params: &WeightParams,
    nb: &Neighbour,
    c_i: f64,
    grad_c_i: &Vec3,
) -> (f64, Vec3) {
    let range = nb.link.range;
    let (gamma_range, d_gamma_range) = params.gamma_range(range);
    let (beta, d_beta) = params.beta(range);
    let (gamma_los, d_gamma_los) = match nb.link.los_clearance {
        Some(clearance) => {
            let (value, derivative) = params.los_factor(clearance);
            (value, derivative * nb.link.los_gradient)
        }
        None => (1.0, Vec3::zeros()),
    };
    let c_j = nb.state.estimates.collision_factor;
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

/// `ĝ_i`: agent i's estimate of `∂λ7/∂p_i` (eq. 13 corrected), normalised by the
/// estimated `‖v̂‖² = 3n·v̄2_i`; zero while that norm is not yet known.
pub(crate) fn lambda7_gradient(
    n: usize,
    eigenvector: &Vec3,
    v2_bar: f64,
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
) -> Vec3 {
    eigenvalue_gradient(n, eigenvector, v2_bar, neighbours, weights, |s| {
        (s.eigenvector, s.estimates.edge_energy[0])
    })
}

/// `∂λ/∂p_i` for the eigenvector x whose blocks and edge energies `pick` reads from the
/// broadcasts (v̂ and `E_j[0]` for λ7, û and `E_j[1]` for λ8), normalised by
/// `‖x‖² = 3n·x̄2`:
///
/// `Σ_j 2 W_ij s_ij (x_i − x_j) + s_ij² ∂W_ij/∂p_i + (E_j − W_ij s_ij²) s'(ℓ_ij)/s(ℓ_ij) ∂ℓ_ij/∂p_i`,
///
/// `s_ij = d_ij·(x_i − x_j)`. The last term is the part the paper's 1-hop controller
/// leaves out: every weight `W_jk` of neighbour j carries `c_j`, and `c_j` carries the
/// proximity factor `s(ℓ_ij)`; `E_j = Σ_k W_jk s_jk²` (j's broadcast) less the pair's own
/// term is what those other edges weigh. Near a collision it dominates: a robot pressed
/// against j takes every link of j down at once.
pub(crate) fn eigenvalue_gradient(
    n: usize,
    eigenvector: &Vec3,
    x2_bar: f64,
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
    pick: impl Fn(&messages::AgentState) -> (Vec3, f64),
) -> Vec3 {
    let normalisation = 3.0 * n as f64 * x2_bar;
    let mut gradient = Vec3::zeros();
    if normalisation > NORM_FLOOR {
        for (nb, &(w, dw)) in neighbours.iter().zip(weights) {
            let (x_j, energy_j) = pick(nb.state);
            let dv = eigenvector - x_j;
            let s = nb.offset.dot(&dv);
            gradient += 2.0 * w * s * dv + s * s * dw;
            let (proximity, d_proximity) = nb.proximity;
            if d_proximity != 0.0 && proximity > 1e-12 {
                let others = (energy_j - w * s * s).max(0.0);
                gradient += others * d_proximity / proximity * nb.unit;
            }
        }
        gradient /= normalisation;
    }
    gradient
}

/// `E_i = Σ_j W_ij s_ij²` for v̂ and û (unnormalised, as the neighbours' gradients use
/// it): what agent i broadcasts for its neighbours' two-hop term.
pub(crate) fn edge_energy(
    eigenvector: &Vec3,
    eigenvector8: &Vec3,
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
) -> [f64; 2] {
    let mut energy = [0.0; 2];
    for (nb, &(w, _)) in neighbours.iter().zip(weights) {
        let s7 = nb.offset.dot(&(eigenvector - nb.state.eigenvector));
        let s8 = nb.offset.dot(&(eigenvector8 - nb.state.eigenvector8));
        energy[0] += w * s7 * s7;
        energy[1] += w * s8 * s8;
    }
    energy
}

/// Below this estimated `‖x‖²` an eigenvector estimate has collapsed (for û: λ8 above
/// `k3/k2`, where the iteration has no equilibrium but zero) and gives no gradient.
pub(crate) const NORM_FLOOR: f64 = 1e-3;

/// The quantity the controller acts on and agent i's block of its gradient: λ̂7 and ĝ_i
/// for the paper's law; for the barrier law the soft minimum
/// `μ = −δ ln(e^{−λ7/δ} + e^{−λ8/δ})` of the two lowest non-trivial eigenvalues
/// (δ = `controller.cluster_width`), whose gradient `w7 ∇λ7 + w8 ∇λ8` (softmax weights)
/// stays continuous where λ7 and λ8 cross and their own gradients swap. `μ ≤ λ7`, so a
/// barrier that holds μ holds λ7. Without a λ8 estimate, μ = λ7.
pub(crate) fn controlled_level(
    cfg: &AgentConfig,
    lambda7: (f64, Vec3),
    lambda8: Option<(f64, Vec3)>,
) -> (f64, Vec3) {
    match (cfg.controller.law, lambda8) {
        (ControlLaw::Barrier, Some(lambda8)) => {
            soft_minimum(cfg.controller.cluster_width, &[lambda7, lambda8])
        }
        _ => lambda7,
    }
}

/// `μ = −δ ln Σ_k e^{−λ_k/δ}` over the eigenvalues given, with the gradient block
/// `Σ_k w_k ∇λ_k` (softmax weights `w_k ∝ e^{−λ_k/δ}`): at most `δ ln K` below the lowest,
/// and smooth wherever two of them cross. Where a further eigenvalue left out comes as
/// close, its crossing with the last one taken is a kink again.
pub(crate) fn soft_minimum(width: f64, terms: &[(f64, Vec3)]) -> (f64, Vec3) {
    // Shifted by the lowest one so that the exponentials cannot underflow.
    let low = terms.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
    let mut total = 0.0;
    let mut gradient = Vec3::zeros();
    for &(lambda, g) in terms {
        let e = (-(lambda - low) / width).exp();
        total += e;
        gradient += e * g;
    }
    (low - width * total.ln(), gradient / total)
}

/// What agent i knows, through the consensus, of two team sums the barrier law needs:
/// `Ŝ = Σ_j m_j ‖ĝ_j‖²` (`m_j` the share of the correction robot j takes) and
/// `ρ̂ = Σ_j ĝ_j·ξ*_j` (how fast the operators move the controlled level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TeamSums {
    pub gradient_sq: f64,
    pub operator_rate: f64,
}

impl TeamSums {
    /// `n` times the consensus averages of the channels [`GRADIENT_SQ`] and
    /// [`OPERATOR_RATE`].
    pub fn from_consensus(n: usize, z: &[f64; CHANNELS]) -> Self {
        Self {
            gradient_sq: n as f64 * z[GRADIENT_SQ],
            operator_rate: n as f64 * z[OPERATOR_RATE],
        }
    }
}

/// The velocity robot i is asked for: its operator's input; with team steering, for a
/// robot nobody steers, the operators' mean input `ξ̄ = avg(ξ*) / avg(o)` from the
/// consensus (channels [`STEER`] and [`OPERATED`]), bounded by the operators' speed, and
/// nothing until the consensus has heard of half an operator; less its part into a near
/// obstacle ([`clear_of_obstacles`]) and into the lines of sight of its links
/// ([`clear_of_sight_lines`]).
pub(crate) fn intent(cfg: &AgentConfig, z: &[f64; CHANNELS], measurements: &Measurements) -> Vec3 {
    if cfg.steered || cfg.controller.steering == Steering::Individual {
        return measurements.operator_input;
    }
    let operated = z[OPERATED];
    if operated * cfg.n as f64 <= 0.5 {
        return Vec3::zeros();
    }
    let mean = Vec3::new(z[STEER], z[STEER + 1], z[STEER + 2]) / operated;
    let clear = clear_of_obstacles(
        cfg,
        saturate(mean, cfg.operator_speed),
        measurements.obstacle_clearance,
    );
    clear_of_sight_lines(cfg, clear, &measurements.links)
}

/// A follower's share of the team intent without what would carry the lines of sight of
/// its links into an obstacle: for each link whose sight line is in the line-of-sight
/// band, the component along that line's inward normal scaled by `s²`, `s` the link's
/// line-of-sight factor (1 above the band, 0 at its `ℓ_min`), link by link in partner
/// order. The team's intent moves both ends of a link alike, and for a segment and a
/// convex obstacle the clearance's gradients at both ends lie along the same normal (at
/// `(1 − t)` and `t` of it, `t` where on the segment the nearest point lies), so robot i's
/// own `∂ℓ_ijo/∂p_i` tells the direction in which the team's motion closes the line on
/// the obstacle. A follower carried that way would lower the link's weight, which the
/// rigidity term and the level condition then win back: held against each other the two
/// pulse, and the robot stays behind while the operators stretch the team. Only a
/// component towards the obstacle is taken away, so no safety condition is weakened.
pub(crate) fn clear_of_sight_lines(
    cfg: &AgentConfig,
    intent: Vec3,
    links: &[LinkMeasurement],
) -> Vec3 {
    links
        .iter()
        .fold(intent, |v, link| match link.los_clearance {
            Some(clearance) => {
                let keep = cfg.weights.los_factor(clearance).0.powi(2);
                without_part_into(v, link.los_gradient, keep)
            }
            None => v,
        })
}

/// What a steered robot tells the team it is asked for (the consensus input of channels
/// [`STEER`]): with team steering, its operator's input less the part into a near obstacle
/// (or the floor), faded out by ℓ_stop (`controller.clearance_stop`), where the safety
/// filter stops the robot itself. An operator who presses its robot into the floor asks
/// for a motion the robot cannot make; told of it, the followers would go on pressing
/// towards the robot, against the rigidity term that holds the team, and the two pulse.
/// Faded at the source, the team is asked for what the operated robots can do. The fade
/// runs from ℓ_safe (whole) to ℓ_stop (none) with the smooth step of the weights, over
/// the collision band if `clearance_stop` is set at or beyond ℓ_safe. With individual
/// steering nobody reads the channel and it carries the input as it is.
pub(crate) fn broadcast_intent(cfg: &AgentConfig, measurements: &Measurements) -> Vec3 {
    let input = measurements.operator_input;
    if !cfg.steered || cfg.controller.steering == Steering::Individual {
        return input;
    }
    let Some((clearance, normal)) = measurements.obstacle_clearance else {
        return input;
    };
    let stop = cfg.clearance_stop();
    let safe = cfg.weights.safe_clearance;
    let band = if safe > stop {
        safe - stop
    } else {
        safe - cfg.weights.min_clearance
    };
    let keep = rigidity::smoothstep((clearance - stop) / band).0;
    without_part_into(input, normal, keep)
}

/// A follower's share of the team intent without what would press it into an obstacle
/// (or the floor): the component along the obstacle's inward normal, scaled by `s²`, the
/// square of the clearance factor `s` that fades the robot's links in the collision band
/// (1 above ℓ_safe, 0 at ℓ_min). Nobody asked for this robot to go there, and what it
/// would cost is its links' weights, which the rigidity term then has to win back: held
/// against each other the two pulse. With `s²` the intent's pull is gone before the
/// weights are, so the robot settles where the rigidity term holds it. Only a component
/// towards the obstacle is taken away, so no safety condition is weakened.
pub(crate) fn clear_of_obstacles(
    cfg: &AgentConfig,
    intent: Vec3,
    obstacle_clearance: Option<(f64, Vec3)>,
) -> Vec3 {
    let Some((clearance, normal)) = obstacle_clearance else {
        return intent;
    };
    let keep = cfg.weights.clearance_factor(clearance).0.powi(2);
    without_part_into(intent, normal, keep)
}

/// `velocity` with its component against `normal` (an obstacle's outward clearance
/// gradient, of any length) scaled by `keep`; a component away from it stays whole.
fn without_part_into(velocity: Vec3, normal: Vec3, keep: f64) -> Vec3 {
    let norm_sq = normal.norm_squared();
    let along = velocity.dot(&normal);
    if along >= 0.0 || norm_sq < 1e-18 {
        return velocity;
    }
    velocity - (1.0 - keep) * along / norm_sq * normal
}

/// Below this `Ŝ` ((λ/m)²) the gradient carries no usable direction: the barrier law
/// holds the robot's own term at zero instead of dividing by it.
const GRADIENT_SQ_FLOOR: f64 = 1e-6;

/// The rate `u` (λ units per second) at which the barrier law asks the team's own motion
/// to move the controlled level μ: the recovery towards λsafe, or more where the
/// operators' pull `ρ` would take μ towards the barrier level faster than `α (μ − λb)`.
///
/// `distrust` (≥ 0) is how far below `level` the barrier acts ([`crate::trust`]): the
/// barrier term sees `level − distrust`, the recovery, which is not a safety condition,
/// the level itself, so that an unsure estimate does not make the team move more.
pub(crate) fn barrier_rate_demand(
    controller: &scenario::Controller,
    potential: &rigidity::PotentialParams,
    level: f64,
    distrust: f64,
    operator_rate: f64,
) -> f64 {
    let recovery = controller.recovery_rate * (potential.lambda_safe - level).max(0.0);
    let barrier_level = potential.lambda_min + controller.barrier_margin;
    let barrier = -controller.barrier_rate * (level - distrust - barrier_level) - operator_rate;
    recovery.max(barrier)
}

/// The controlled level and how far below it the safety conditions act: a bare level is
/// trusted whole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Trusted {
    pub level: f64,
    /// [`crate::trust::Trust::excess`]: the barrier term, the safety filter's level
    /// condition and the fade of the operator's input see `level − distrust`.
    pub distrust: f64,
}

impl From<f64> for Trusted {
    fn from(level: f64) -> Self {
        Self {
            level,
            distrust: 0.0,
        }
    }
}

/// `ξ_i`, saturated at `max_speed`, zero during the warm-up, for the controlled `level`
/// and agent i's block `gradient` of its gradient ([`controlled_level`]): the paper's
/// `−V'(λ̂7_i) ĝ_i + ξ*_i` (`law = "gradient"`) or the barrier law's
/// `ξ*_i + u m_i ĝ_i / Ŝ`, under which the team moves μ at `Σ_i ĝ_i·ξ_i = u + ρ̂`.
///
/// With `controller.safety_filter` (barrier law only) the sum is filtered through the
/// robot's own safety conditions first ([`crate::safety`]), the operator's input faded
/// out below λb; a [`Trusted`] level's distrust lowers what those conditions and the
/// barrier term see.
pub(crate) fn command(
    cfg: &AgentConfig,
    level: impl Into<Trusted>,
    gradient: &Vec3,
    team: &TeamSums,
    measurements: &Measurements,
    neighbours: &[Neighbour],
    intent: &Vec3,
) -> Vec3 {
    let Trusted { level, distrust } = level.into();
    let controller = &cfg.controller;
    if measurements.time < controller.warmup {
        return Vec3::zeros();
    }
    let own = match controller.law {
        ControlLaw::Gradient => -cfg.potential.derivative(level) * gradient,
        ControlLaw::Barrier if team.gradient_sq > GRADIENT_SQ_FLOOR => {
            let demand = barrier_rate_demand(
                controller,
                &cfg.potential,
                level,
                distrust,
                team.operator_rate,
            );
            demand * cfg.barrier_share() / team.gradient_sq * gradient
        }
        ControlLaw::Barrier => Vec3::zeros(),
    };
    let filtered = controller.law == ControlLaw::Barrier && controller.safety_filter;
    let wanted = if filtered {
        let safe_level = level - distrust;
        let intent = crate::safety::intent_scale(cfg, safe_level) * intent;
        crate::safety::filter(
            cfg,
            own + intent,
            safe_level,
            gradient,
            neighbours,
            measurements,
        )
    } else {
        own + intent
    };
    saturate(wanted, controller.max_speed)
}

fn saturate(v: Vec3, max: f64) -> Vec3 {
    let speed = v.norm();
    if speed > max { v * (max / speed) } else { v }
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod steering_tests;
