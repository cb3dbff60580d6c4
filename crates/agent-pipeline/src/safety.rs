//! The barrier law's safety filter: each robot's command is the velocity closest to what
//! the law and its operator ask for that keeps, to first order, three conditions with the
//! robot's own measurements and gradient block only (docs/design/safety.md):
//!
//! - **level**: `ĝ_i·u_i ≥ −β_i max(μ̂_i − λb, 0)`, with `Σ_i β_i = α` (the operated robots
//!   share `α = controller.barrier_rate`, every other robot has `β_i = 0`): then
//!   `μ̇ = Σ_i g_i·u_i ≥ −α (μ − λb)` for the team, whatever the operators ask, so μ cannot
//!   cross λb; a follower never lowers μ, an operator only as fast as its share allows;
//! - **pairs**: for every sensed neighbour j, `(∂ℓ_ij/∂p_i)·u_i ≥ −½ κ (ℓ_ij − ℓ_stop)`:
//!   each of the two takes half, so `ℓ̇_ij ≥ −κ (ℓ_ij − ℓ_stop)` and no pair closes below
//!   `ℓ_stop` (`controller.clearance_stop`);
//! - **obstacles**: `(∂o_i/∂p_i)·u_i ≥ −κ (o_i − ℓ_stop)` for the robot's obstacle (and
//!   floor) clearance `o_i`.
//!
//! Inside the safe set every bound is ≤ 0, so `u = 0` satisfies all of them: the filter's
//! problem is always feasible there, and scaling its answer down (the speed saturation)
//! keeps every condition. It is a small quadratic program, `min ‖u − u₀‖²` over half
//! spaces, solved by Hildreth's dual coordinate ascent, which converges to its solution
//! for any feasible set of half spaces.

use messages::{Measurements, Vec3};
use smallvec::SmallVec;

use crate::AgentConfig;
use crate::neighbours::Neighbour;

/// `normal·u ≥ bound`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HalfSpace {
    pub normal: Vec3,
    pub bound: f64,
}

/// Sweeps of the dual coordinate ascent at most; a handful of active conditions converge
/// in far fewer.
const MAX_SWEEPS: usize = 200;
/// Violation (in the condition's units) below which the filter's answer is taken.
const TOLERANCE: f64 = 1e-10;
/// Normals shorter than this (squared) carry no direction: the condition is left out.
const NORMAL_FLOOR: f64 = 1e-18;

/// The point of `{u : normal_k·u ≥ bound_k ∀k}` nearest `target` (Hildreth). Where every
/// bound is ≤ 0 (the safe set) the answer always keeps every condition; on an infeasible
/// set (outside the safe set, the conditions at odds) it stops after [`MAX_SWEEPS`] with a
/// compromise.
pub(crate) fn project(target: Vec3, half_spaces: &[HalfSpace]) -> Vec3 {
    let violation = |u: &Vec3| {
        half_spaces
            .iter()
            .filter(|c| c.normal.norm_squared() >= NORMAL_FLOOR)
            .map(|c| c.bound - c.normal.dot(u))
            .fold(0.0_f64, f64::max)
    };
    let mut u = target;
    if violation(&u) <= TOLERANCE {
        return u;
    }
    let mut multipliers: SmallVec<[f64; 24]> = SmallVec::from_elem(0.0, half_spaces.len());
    for _ in 0..MAX_SWEEPS {
        // Converged when a whole sweep moves u no more than the tolerance (the
        // multipliers settled: feasible, and every condition with a multiplier active)
        // and u keeps every condition.
        let mut moved: f64 = 0.0;
        for (c, multiplier) in half_spaces.iter().zip(multipliers.iter_mut()) {
            let norm_sq = c.normal.norm_squared();
            if norm_sq < NORMAL_FLOOR {
                continue;
            }
            let next = (*multiplier + (c.bound - c.normal.dot(&u)) / norm_sq).max(0.0);
            let delta = next - *multiplier;
            if delta != 0.0 {
                u += delta * c.normal;
                *multiplier = next;
                moved = moved.max(delta.abs() * norm_sq.sqrt());
            }
        }
        if moved <= TOLERANCE && violation(&u) <= TOLERANCE {
            return u;
        }
    }
    // Not converged (near-parallel conditions converge slowly). Inside the safe set every
    // bound is ≤ 0 and 0 is feasible: the largest t ≤ 1 with t·u feasible keeps every
    // condition exactly, a little short of the optimum.
    let mut t: f64 = 1.0;
    for c in half_spaces {
        let along = c.normal.dot(&u);
        if c.bound <= 0.0 && along < c.bound {
            t = t.min(c.bound / along);
        }
    }
    t.max(0.0) * u
}

/// The operator's input scaled by how far μ̂ is below λb: whole at and above it, fading
/// to nothing over `barrier_margin / 2` below it, so that a team the estimate or the
/// dynamics took under the barrier recovers before anyone steers it on.
pub(crate) fn intent_scale(cfg: &AgentConfig, level: f64) -> f64 {
    let h = level - cfg.barrier_level();
    let fade = 0.5 * cfg.controller.barrier_margin;
    if h >= 0.0 {
        1.0
    } else if fade > 0.0 {
        (1.0 + h / fade).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// The filtered command (before the speed saturation) for the law's `target`.
pub(crate) fn filter(
    cfg: &AgentConfig,
    target: Vec3,
    level: f64,
    gradient: &Vec3,
    neighbours: &[Neighbour],
    measurements: &Measurements,
) -> Vec3 {
    let c = &cfg.controller;
    let stop = cfg.clearance_stop();
    let rate = c.clearance_rate;
    // A condition whose bound is below −(speed reach) cannot bind a command of that speed.
    let reach = -2.0 * (target.norm() + c.max_speed);
    let mut half_spaces: SmallVec<[HalfSpace; 24]> = SmallVec::new();
    let h = (level - cfg.barrier_level()).max(0.0);
    half_spaces.push(HalfSpace {
        normal: *gradient,
        bound: -cfg.level_share() * c.filter_rate * h,
    });
    for nb in neighbours {
        let bound = -0.5 * rate * (nb.link.range - stop);
        if bound > reach {
            half_spaces.push(HalfSpace {
                normal: nb.unit,
                bound,
            });
        }
    }
    // Obstacles (and the floor) stop a robot at `ℓ_stop` too, the middle of the collision
    // band, before the steep end of its links' fade: held only by the level condition
    // there, a robot driven at the floor bounced on its own lagging level.
    if let Some((clearance, normal)) = measurements.obstacle_clearance {
        let bound = -rate * (clearance - stop);
        if bound > reach {
            half_spaces.push(HalfSpace { normal, bound });
        }
    }
    project(target, &half_spaces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    #[test]
    fn one_half_space_is_the_closed_form_projection() {
        let target = v(1.0, 2.0, -0.5);
        let normal = v(0.3, -1.0, 0.2);
        let bound = 0.4;
        let u = project(target, &[HalfSpace { normal, bound }]);
        let expected = target + (bound - normal.dot(&target)) / normal.norm_squared() * normal;
        assert!((u - expected).norm() < 1e-12, "{u} vs {expected}");
        // A target already inside is left alone.
        let inside = project(
            target,
            &[HalfSpace {
                normal,
                bound: -10.0,
            }],
        );
        assert_eq!(inside, target);
    }

    #[test]
    fn two_half_spaces_meet_at_their_edge() {
        // u_x ≥ 1 and u_y ≥ 1 from the origin: the corner (1, 1, 0).
        let u = project(
            Vec3::zeros(),
            &[
                HalfSpace {
                    normal: v(1.0, 0.0, 0.0),
                    bound: 1.0,
                },
                HalfSpace {
                    normal: v(0.0, 1.0, 0.0),
                    bound: 1.0,
                },
            ],
        );
        assert!((u - v(1.0, 1.0, 0.0)).norm() < 1e-9, "{u}");
    }

    proptest! {
        /// Against the optimality conditions of the projection (KKT), for random feasible
        /// sets of up to six half spaces that all hold at the origin (the safe set's case):
        /// the answer satisfies every condition, and no feasible point of a brute-force
        /// sample is nearer the target.
        #[test]
        fn the_projection_is_feasible_and_nearest(
            target in prop::array::uniform3(-3.0..3.0f64),
            normals in prop::collection::vec(prop::array::uniform3(-2.0..2.0f64), 1..6),
            slack in prop::collection::vec(0.0..1.5f64, 6),
            samples in prop::collection::vec(prop::array::uniform3(-4.0..4.0f64), 300),
        ) {
            let target = v(target[0], target[1], target[2]);
            let cs: Vec<HalfSpace> = normals
                .iter()
                .zip(&slack)
                .map(|(n, s)| HalfSpace { normal: v(n[0], n[1], n[2]), bound: -s })
                .collect();
            let u = project(target, &cs);
            for c in &cs {
                prop_assert!(c.normal.dot(&u) >= c.bound - 1e-7, "{u} violates {c:?}");
            }
            let best = (u - target).norm();
            for p in samples {
                let p = v(p[0], p[1], p[2]);
                if cs.iter().all(|c| c.normal.dot(&p) >= c.bound) {
                    prop_assert!((p - target).norm() >= best - 1e-6, "{p} is nearer than {u}");
                }
            }
            // Scaling the answer towards 0 keeps every condition (bounds ≤ 0).
            for c in &cs {
                prop_assert!(c.normal.dot(&(0.3 * u)) >= c.bound - 1e-7);
            }
        }
    }
}
