//! What an agent receives each tick: its own measurements, its neighbours' broadcasts of
//! the previous tick, and nothing else. Vectors are world-aligned (compass), SI units.

use rigidity::Vec3;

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
