//! PI average consensus (eqs. 26–33, vectorized over the channels of [`CHANNELS`]).

use messages::compact::channel_as_sent;
use messages::{
    AgentState, GRADIENT_SQ, MODEL_ERROR, OPERATED, OPERATOR_RATE, POSITION, RAYLEIGH, RESIDUAL_SQ,
    STEER, U_NULL_SPACE, U_SQ, V_DOT_U, Vec3,
};
pub use messages::{CHANNELS, PAPER_CHANNELS};
use scenario::EstimatorMode;
use std::ops::Range;

use crate::AgentConfig;
use crate::neighbours::Neighbour;

/// The local inputs `u_i` of the consensus filters for position estimate `q = p̂_i` and
/// eigenvector estimate `v = v̂_i`, the barrier law's `m_i ‖ĝ_i‖²` and `ĝ_i·ξ*_i`, and
/// λ8-eigenvector estimate `u = û_i`, and for team steering the operator input `steer`
/// (`ξ*_i`) and whether an operator steers the robot. Channels 3..6 equal the paper's
/// `z^xy`, `z^xz` and `−z^yz` (the sign matches column 6 of `T`); 11..17 are the same
/// six for û.
#[allow(clippy::too_many_arguments)]
pub fn consensus_inputs(
    q: &Vec3,
    v: &Vec3,
    gradient_sq: f64,
    operator_rate: f64,
    u: &Vec3,
    steer: &Vec3,
    operated: bool,
) -> [f64; CHANNELS] {
    let mut inputs = [0.0; CHANNELS];
    inputs[0..6].copy_from_slice(&null_space_coordinates(q, v));
    inputs[6..9].copy_from_slice(&[v.x * v.x, v.y * v.y, v.z * v.z]);
    inputs[GRADIENT_SQ] = gradient_sq;
    inputs[OPERATOR_RATE] = operator_rate;
    inputs[U_NULL_SPACE..U_NULL_SPACE + 6].copy_from_slice(&null_space_coordinates(q, u));
    inputs[U_SQ] = u.norm_squared();
    inputs[V_DOT_U] = v.dot(u);
    inputs[STEER..STEER + 3].copy_from_slice(steer.as_slice());
    inputs[OPERATED] = f64::from(u8::from(operated));
    inputs[POSITION..POSITION + 9].copy_from_slice(&[
        q.x,
        q.y,
        q.z,
        q.x * q.x,
        q.y * q.y,
        q.z * q.z,
        q.x * q.y,
        q.x * q.z,
        q.y * q.z,
    ]);
    inputs
}

/// `T_iᵀ x_i` at `q = p̂_i`: the three translations, then the rotations' coordinates.
fn null_space_coordinates(q: &Vec3, x: &Vec3) -> [f64; 6] {
    [
        x.x,
        x.y,
        x.z,
        q.y * x.x - q.x * x.y,
        q.z * x.x - q.x * x.z,
        q.z * x.y - q.y * x.z,
    ]
}

/// PI average consensus (Freeman et al. 2006), channel by channel, for the first
/// `channels` channels:
/// `ż_i = γ(u_i − z_i) − K_P Σ_j (z_i − z_j) + K_I Σ_j (w_i − w_j)`,
/// `ẇ_i = −K_I Σ_j (z_i − z_j)`.
/// `neighbours` yields each neighbour's `(z_j, w_j)`. On the channels of `as_sent` both
/// values of every difference are taken as the wire carries them
/// ([`messages::compact::channel_as_sent`]; a value already decoded stays as it is).
/// Returns `(ż_i, ẇ_i)`.
#[allow(clippy::too_many_arguments)]
pub fn pi_consensus_derivative<'a>(
    gamma: f64,
    k_p: f64,
    k_i: f64,
    channels: usize,
    u: &[f64; CHANNELS],
    (z, w): (&[f64; CHANNELS], &[f64; CHANNELS]),
    as_sent: Range<usize>,
    neighbours: impl Iterator<Item = (&'a [f64; CHANNELS], &'a [f64; CHANNELS])> + Clone,
) -> ([f64; CHANNELS], [f64; CHANNELS]) {
    // Over all CHANNELS, a constant bound the compiler unrolls into vector lanes, then
    // the unused channels cleared: cheaper than a loop to the run-time `channels`.
    let mut z_diff = [0.0; CHANNELS];
    let mut w_diff = [0.0; CHANNELS];
    for (zj, wj) in neighbours.clone() {
        for c in 0..CHANNELS {
            z_diff[c] += z[c] - zj[c];
            w_diff[c] += w[c] - wj[c];
        }
    }
    for c in as_sent.start.min(CHANNELS)..as_sent.end.min(CHANNELS) {
        let (zi, wi) = (channel_as_sent(c, z[c]), channel_as_sent(c, w[c]));
        z_diff[c] = 0.0;
        w_diff[c] = 0.0;
        for (zj, wj) in neighbours.clone() {
            z_diff[c] += zi - channel_as_sent(c, zj[c]);
            w_diff[c] += wi - channel_as_sent(c, wj[c]);
        }
    }
    let mut dz = [0.0; CHANNELS];
    let mut dw = [0.0; CHANNELS];
    for c in 0..CHANNELS {
        dz[c] = gamma * (u[c] - z[c]) - k_p * z_diff[c] + k_i * w_diff[c];
        dw[c] = -k_i * z_diff[c];
    }
    dz[channels.min(CHANNELS)..].fill(0.0);
    dw[channels.min(CHANNELS)..].fill(0.0);
    (dz, dw)
}

/// This agent's share of the first-order change of `v̂ᵀ𝓡̂v̂` that the position estimate's
/// distortion makes: per edge `δ(Δvᵀ o oᵀ Δv) = 2 (o·Δv)(δo·Δv)` with `|δo|` taken as √2 times
/// the range residual `|‖p̂_i − p̂_j‖ − ℓ_ij|` (the residual sees the error along the edge,
/// the two directions across it are of the same order; a rigid shift or rotation of the
/// whole estimate leaves both the residuals and the spectrum alone). Each edge is counted
/// at both ends, which gives the factor 2.
fn model_error(own: &AgentState, neighbours: &[Neighbour], weights: &[(f64, Vec3)]) -> f64 {
    neighbours
        .iter()
        .zip(weights)
        .map(|(nb, &(w, _))| {
            let dv = own.eigenvector - nb.state.eigenvector;
            w * nb.offset.dot(&dv).abs() * dv.norm() * std::f64::consts::SQRT_2 * nb.range_residual
        })
        .sum()
}

/// The certificate's non-negative channels (its squared residual and model error), which
/// every agent differences as the wire carries them at both ends of a link.
///
/// Differenced exactly against the values its neighbours' messages carry, each link's
/// rounding is one-sided, so the team's sum of `w` drifts: a start's transient, whose
/// squared residuals saturate `f16`, leaves a common part of thousands in the integral
/// states, and its rounding (8 apart at 1e4) then biases every average of these small
/// channels for ever. Rounded at both ends, each link's term is exactly antisymmetric and
/// the sum is kept. Not so for the others: rounding at both ends leaves a dead zone of
/// about an `ulp · K_P·deg/γ`, in which each agent's average drifts towards its own
/// input. On these channels that is an ulp of a small number; on [`RAYLEIGH`] (of order
/// λ7 ‖v̂_i‖²) it would hold θ to a few 1e-4 of λ7, and λ̂7 reads the normalisation
/// channels (`v̂_i²`) through `k3/k2` (30 on the ideal channel, over 700 on a radio:
/// measured there, e_λ 4.8 → 7.1 %).
const CERTIFICATE_CHANNELS: Range<usize> = RESIDUAL_SQ..CHANNELS;

/// How many channels an estimator mode needs: the paper's twenty-three, or all of them
/// (the projected form's Gram matrix and certificate).
pub(crate) fn channels(mode: EstimatorMode) -> usize {
    match mode {
        EstimatorMode::Paper => PAPER_CHANNELS,
        EstimatorMode::Projected | EstimatorMode::Oracle => CHANNELS,
    }
}

/// `(ż_i, ẇ_i)` of this agent's consensus filters on its inputs of this tick: `intent` is
/// the velocity the robot is asked for (its operator's, or with team steering the
/// operators' mean), `operator_input` what it tells the team its own operator asks
/// ([`crate::controller::broadcast_intent`]), `[rayleigh, residual_sq]` its inputs to the
/// certificate's channels ([`crate::reading::certificate_inputs`]) and `weights` the `W_ij`
/// of `neighbours`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn consensus_rates(
    cfg: &AgentConfig,
    own: &AgentState,
    gradient: &Vec3,
    operator_input: &Vec3,
    intent: &Vec3,
    [rayleigh, residual_sq]: [f64; 2],
    neighbours: &[Neighbour],
    weights: &[(f64, Vec3)],
) -> ([f64; CHANNELS], [f64; CHANNELS]) {
    let c = cfg.consensus;
    let mut inputs = consensus_inputs(
        &own.position,
        &own.eigenvector,
        cfg.barrier_share() * gradient.norm_squared(),
        gradient.dot(intent),
        &own.eigenvector8,
        operator_input,
        cfg.steered,
    );
    // The certificate's channels: the paper's form carries none.
    if channels(cfg.mode) > MODEL_ERROR {
        inputs[RAYLEIGH] = rayleigh;
        inputs[RESIDUAL_SQ] = residual_sq;
        inputs[MODEL_ERROR] = model_error(own, neighbours, weights);
    }
    pi_consensus_derivative(
        c.gamma,
        c.k_p,
        c.k_i,
        channels(cfg.mode),
        &inputs,
        (&own.estimates.consensus_z, &own.estimates.consensus_w),
        CERTIFICATE_CHANNELS,
        neighbours.iter().map(|nb| {
            (
                &nb.state.estimates.consensus_z,
                &nb.state.estimates.consensus_w,
            )
        }),
    )
}
