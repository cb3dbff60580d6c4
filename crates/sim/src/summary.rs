use serde::{Deserialize, Serialize};

/// The run's figures, written as `summary.json`. Estimator figures (e_λ, position error)
/// are over logged instants after the warm-up; the rest over the whole run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub seed: u64,
    pub estimator: String,
    pub completed: bool,
    /// `completed`, `stopped` (Ctrl-C) or `diverged at t = … s`.
    pub exit_reason: String,
    pub lambda_min: f64,
    /// Smallest true λ7 at the logged instants.
    pub lambda7_min: f64,
    /// Fraction of logged instants with true λ7 ≤ λmin.
    pub lambda7_below_min_fraction: f64,
    /// Smallest λ8 − λ7.
    pub lambda_gap_min: f64,
    /// Mean of `e_λ = mean_i |λ7 − λ̂7_i|` (eq. 35).
    pub e_lambda_mean: f64,
    pub e_lambda_p95: f64,
    /// `e_λ / λ7`, mean and 95th percentile.
    pub e_lambda_rel_mean: f64,
    pub e_lambda_rel_p95: f64,
    /// `‖(p̂_i − p̂_c) − (p_i − p_c)‖` over agents i ≠ c (c the special agent), metres.
    pub position_error_mean: f64,
    pub position_error_max: f64,
    /// `mean_i ‖p_i − p_i,real‖` (eq. 36), metres.
    pub tracking_error_mean: f64,
    pub tracking_error_max: f64,
    /// Smallest distance between two robots at any tick, metres.
    pub min_pair_distance: f64,
    pub collisions: u64,
    pub edges_min: u64,
    pub edges_max: u64,
    pub edge_losses: u64,
    pub edge_gains: u64,
    /// Simulated seconds.
    pub duration_s: f64,
    pub wall_s: f64,
    pub realtime_factor: f64,
}

/// Mean of the values (NaN for none).
pub(crate) fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

/// Nearest-rank percentile `q ∈ (0, 1]` (NaN for none).
pub(crate) fn percentile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

pub(crate) fn max(values: &[f64]) -> f64 {
    values.iter().copied().fold(f64::NAN, f64::max)
}
