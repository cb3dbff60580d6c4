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
    #[serde(deserialize_with = "nan_if_null")]
    pub lambda_min: f64,
    /// Smallest true λ7 at the logged instants.
    #[serde(deserialize_with = "nan_if_null")]
    pub lambda7_min: f64,
    /// Fraction of logged instants with true λ7 ≤ λmin.
    #[serde(deserialize_with = "nan_if_null")]
    pub lambda7_below_min_fraction: f64,
    /// Smallest λ8 − λ7.
    #[serde(deserialize_with = "nan_if_null")]
    pub lambda_gap_min: f64,
    /// Mean of `e_λ = mean_i |λ7 − λ̂7_i|` (eq. 35).
    #[serde(deserialize_with = "nan_if_null")]
    pub e_lambda_mean: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub e_lambda_p95: f64,
    /// `e_λ / λ7`, mean and 95th percentile.
    #[serde(deserialize_with = "nan_if_null")]
    pub e_lambda_rel_mean: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub e_lambda_rel_p95: f64,
    /// `‖(p̂_i − p̂_c) − (p_i − p_c)‖` over agents i ≠ c (c the special agent), metres.
    #[serde(deserialize_with = "nan_if_null")]
    pub position_error_mean: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub position_error_max: f64,
    /// `mean_i ‖p_i − p_i,real‖` (eq. 36), metres.
    #[serde(deserialize_with = "nan_if_null")]
    pub tracking_error_mean: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub tracking_error_max: f64,
    /// Smallest distance between two robots at any tick, metres.
    #[serde(deserialize_with = "nan_if_null")]
    pub min_pair_distance: f64,
    pub collisions: u64,
    pub edges_min: u64,
    pub edges_max: u64,
    pub edge_losses: u64,
    pub edge_gains: u64,
    /// Simulated seconds.
    #[serde(deserialize_with = "nan_if_null")]
    pub duration_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub wall_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub realtime_factor: f64,
    /// Only for multi-process runs.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub messages: Option<MessageStats>,
}

/// Message figures of a multi-process run (world-sim's view).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MessageStats {
    /// Agent ticks for which a command never arrived (realtime; lockstep waits).
    pub messages_dropped: u64,
    /// Commands that arrived after the tick they belong to had been applied.
    pub messages_late: u64,
    /// 99th percentile of |Δt − period| between world-sim's loop wake-ups, µs (realtime;
    /// 0 in lockstep).
    pub loop_jitter_p99_us: f64,
    pub loop_jitter_p50_us: f64,
}

/// A figure with no samples (e.g. a run stopped during the warm-up) is NaN, which JSON
/// writes as `null`; read it back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(deserializer)?.unwrap_or(f64::NAN))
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
pub fn percentile(values: &[f64], q: f64) -> f64 {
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
