//! Range-only position estimator (eq. 25) with the special agent's anchors, each agent's
//! range term scaled to its own links, and stepped through a heavy-ball momentum where the
//! config gives one (docs/design/estimation.md, "The position estimator's soft modes").

use messages::Vec3;
use scenario::PositionScaling;

use crate::AgentConfig;
use crate::neighbours::Neighbour;

/// Largest speed of the position estimator's correction (range and anchor terms), m/s;
/// far above what convergence from a good guess needs.
const MAX_POSITION_CORRECTION: f64 = 100.0;

/// The correction of `ṗ̂_i` in eq. 25 (its range and anchor terms; the own-velocity
/// feed-forward is added by [`position_increment`]). ι and κ anchor to the special agent's
/// broadcast estimate plus the measured offset, so the origin may drift with the special
/// agent without distorting relative positions.
pub(crate) fn position_correction(
    cfg: &AgentConfig,
    own_position: &Vec3,
    neighbours: &[Neighbour],
) -> Vec3 {
    let gain = range_gain(cfg, own_position, neighbours);
    let mut rate = Vec3::zeros();
    for nb in neighbours {
        let towards = nb.state.position - own_position;
        rate += gain * (towards.norm_squared() - nb.link.range * nb.link.range) * towards;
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
    rate
}

/// The gain of this agent's range term. `Uniform`: `position_gain`, whose step bound
/// assumes `n − 1` links at the sensing range `D`. `Local`: scaled by
/// `D²·(n − 1) / (2·Σ_j s_ij)`, so that this agent's Gershgorin row of the linearised
/// step, `k_i·4·Σ_j s_ij` (plus the anchor gain), is the uniform bound's
/// `k·2·D²·(n − 1)` whatever its neighbourhood: [`link_stiffness`] bounds each link's
/// Jacobian by `2·s_ij`, at and away from a solution. An agent without links keeps
/// `position_gain` (it has no range term then).
fn range_gain(cfg: &AgentConfig, own_position: &Vec3, neighbours: &[Neighbour]) -> f64 {
    match cfg.position_scaling {
        PositionScaling::Uniform => cfg.position_gain,
        PositionScaling::Local => {
            let stiffness: f64 = neighbours
                .iter()
                .map(|nb| link_stiffness(&(nb.state.position - own_position), nb.link.range))
                .sum();
            let range = cfg.weights.sensing_range;
            let worst = range * range * cfg.n.saturating_sub(1) as f64;
            if stiffness > 0.0 {
                cfg.position_gain * worst / (2.0 * stiffness)
            } else {
                cfg.position_gain
            }
        }
    }
}

/// `s` with `‖J‖ ≤ 2 s` for the Jacobian `J = 2 o oᵀ + (‖o‖² − ℓ²) I` of one link's range
/// term `(‖o‖² − ℓ²) o` in the offset `o` to a neighbour at measured range `ℓ`: its
/// eigenvalues are `3‖o‖² − ℓ²` (along `o`) and `‖o‖² − ℓ²` (twice, across), so
/// `‖J‖ = max(3‖o‖² − ℓ², ℓ² − ‖o‖²)`, and `s = max(ℓ², (3‖o‖² − ℓ²)/2)` covers both
/// (`ℓ² − ‖o‖² ≤ ℓ² ≤ 2 s`). At a solution (`‖o‖ = ℓ`) `s = ℓ²`.
pub(crate) fn link_stiffness(offset: &Vec3, range: f64) -> f64 {
    let (o2, l2) = (offset.norm_squared(), range * range);
    l2.max(0.5 * (3.0 * o2 - l2))
}

/// One step of `dt` of the position estimate: the `correction` through the heavy-ball
/// `momentum` state (`β = momentum_factor`), `m ← β m + (1 − β)·dt·correction`, and the
/// velocity `command` fed forward straight. A mode of the correction's linearisation with
/// rate `s` then has the step `x ← (1 + β − a) x − β x_prev`, `a = (1 − β)·s·dt`: stable
/// for `a < 2(1 + β)`, decaying at about `s` where `a ≪ (1 − √β)²` (a soft mode) and
/// ringing at `√β` per step above (a stiff one). β = 0 is the plain Euler step.
pub(crate) fn position_increment(
    momentum_factor: f64,
    dt: f64,
    correction: &Vec3,
    command: &Vec3,
    momentum: &mut Vec3,
) -> Vec3 {
    if momentum_factor == 0.0 {
        return dt * (correction + command);
    }
    *momentum = momentum_factor * *momentum + ((1.0 - momentum_factor) * dt) * correction;
    *momentum + dt * command
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Jacobian of `(‖o‖² − ℓ²) o` by central differences.
    fn jacobian(o: &Vec3, l: f64) -> nalgebra::Matrix3<f64> {
        let f = |o: &Vec3| (o.norm_squared() - l * l) * o;
        let h = 1e-6;
        let mut j = nalgebra::Matrix3::zeros();
        for k in 0..3 {
            let mut e = Vec3::zeros();
            e[k] = h;
            j.set_column(k, &((f(&(o + e)) - f(&(o - e))) / (2.0 * h)));
        }
        j
    }

    #[test]
    fn link_stiffness_bounds_the_range_terms_jacobian_and_is_tight() {
        // Offsets from a tenth to three times the range, in many directions.
        let mut tight = 0usize;
        for i in 0..400 {
            let t = i as f64;
            let direction = Vec3::new((1.3 * t).sin(), (0.7 * t).cos(), (2.1 * t).sin() + 0.1);
            let length = 0.1 + 2.9 * ((0.37 * t).sin() * 0.5 + 0.5);
            let range = 0.5 + 4.0 * ((0.23 * t).cos() * 0.5 + 0.5);
            let offset = direction.normalize() * (length * range);
            let norm = jacobian(&offset, range).symmetric_eigenvalues().amax();
            let s = link_stiffness(&offset, range);
            assert!(
                norm <= 2.0 * s * (1.0 + 1e-6),
                "‖J‖ {norm} > 2 s = {}",
                2.0 * s
            );
            if norm >= 2.0 * s * (1.0 - 1e-6) {
                tight += 1;
            }
        }
        assert!(tight > 100, "the bound is reached ({tight} of 400)");
        // At a solution it is the squared range.
        let at = Vec3::new(1.0, 2.0, 2.0);
        assert!((link_stiffness(&at, 3.0) - 9.0).abs() < 1e-12);
    }

    #[test]
    fn without_momentum_the_increment_is_the_euler_step() {
        let mut m = Vec3::new(5.0, 5.0, 5.0);
        let step = position_increment(
            0.0,
            0.01,
            &Vec3::new(1.0, -2.0, 3.0),
            &Vec3::new(0.5, 0.0, 0.0),
            &mut m,
        );
        assert_eq!(step, 0.01 * Vec3::new(1.5, -2.0, 3.0));
        assert_eq!(m, Vec3::new(5.0, 5.0, 5.0), "no momentum state is kept");
    }

    /// The scalar mode `ẋ = −s x` through [`position_increment`]: the closed form's roots
    /// of `r² − (1 + β − a) r + β`.
    #[test]
    fn a_mode_decays_at_the_characteristic_root() {
        let (beta, dt): (f64, f64) = (0.8, 1e-3);
        for s in [0.5, 5.0, 50.0, 2000.0, 8000.0] {
            let a = (1.0 - beta) * s * dt;
            let b = 1.0 + beta - a;
            let disc = b * b - 4.0 * beta;
            // The spectral radius of the two-step recursion.
            let radius = if disc >= 0.0 {
                0.5 * (b.abs() + disc.sqrt())
            } else {
                beta.sqrt()
            };
            let (mut x, mut m) = (1.0, Vec3::zeros());
            let steps = 4000;
            let mut late = [0.0; 2];
            for k in 0..steps {
                let correction = Vec3::new(-s * x, 0.0, 0.0);
                x += position_increment(beta, dt, &correction, &Vec3::zeros(), &mut m).x;
                if k == steps - 101 {
                    late[0] = x.abs().max(m.x.abs());
                }
                if k == steps - 1 {
                    late[1] = x.abs().max(m.x.abs());
                }
            }
            if late[0] > 1e-250 {
                let measured = (late[1] / late[0]).powf(1.0 / 100.0);
                // A complex pair's envelope: compare over whole cycles only loosely.
                let tolerance = if disc < 0.0 { 0.02 } else { 1e-3 };
                assert!(
                    (measured - radius).abs() < tolerance,
                    "s {s}: measured {measured}, closed form {radius}"
                );
            }
            assert!(radius < 1.0, "s {s}: stable (a = {a} < 2(1 + β))");
            if a < 0.01 * (1.0 - beta.sqrt()).powi(2) {
                // A soft mode moves at the full gain: 1 − r ≈ s·dt.
                assert!(((1.0 - radius) / (s * dt) - 1.0).abs() < 0.05, "s {s}");
            }
        }
    }
}
