//! Range-only position estimator (eq. 25) with the special agent's anchors.

use messages::Vec3;

use crate::AgentConfig;
use crate::neighbours::Neighbour;

/// Largest speed of the position estimator's correction (range and anchor terms), m/s;
/// far above what convergence from a good guess needs.
const MAX_POSITION_CORRECTION: f64 = 100.0;

/// `ṗ̂_i` of eq. 25 with own-velocity feed-forward `command`. ι and κ anchor to the
/// special agent's broadcast estimate plus the measured offset, so the origin may drift
/// with the special agent without distorting relative positions.
pub(crate) fn position_rate(
    cfg: &AgentConfig,
    own_position: &Vec3,
    neighbours: &[Neighbour],
    command: &Vec3,
) -> Vec3 {
    let mut rate = Vec3::zeros();
    for nb in neighbours {
        let towards = nb.state.position - own_position;
        rate +=
            cfg.position_gain * (towards.norm_squared() - nb.link.range * nb.link.range) * towards;
    }
    if cfg.is_special() {
        rate -= cfg.anchor_gain * own_position;
    } else if let Some(nb) = neighbours.iter().find(|nb| nb.state.id == cfg.special) {
        for (id, offset) in nb.state.anchors.iter().flatten() {
            if *id == cfg.id {
                rate -= cfg.anchor_gain * (own_position - (nb.state.position + offset));
            }
        }
    }
    // The range term is cubic in the estimates: bound it, so that estimates far off
    // (a lost neighbour, a wild transient) slow down instead of blowing up.
    let correction = rate.norm();
    if correction > MAX_POSITION_CORRECTION {
        rate *= MAX_POSITION_CORRECTION / correction;
    }
    rate + command
}
