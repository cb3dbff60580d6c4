use serde::{Deserialize, Serialize};

use crate::RigidityError;

/// The rigidity potential `V(λ) = k_V / (λ − λmin)` (unbounded at λmin, vanishing with its
/// derivative as λ → ∞). Because an estimate λ̂ can dip below λmin, the gap `λ − λmin` is
/// clamped from below at `gap_floor`, which keeps the control gain bounded and repulsive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PotentialParams {
    /// λ7 must stay above this (λmin of Assumption III.4).
    pub lambda_min: f64,
    /// Potential gain `k_V`.
    pub gain: f64,
    /// Smallest gap `λ − λmin` used in the potential and its derivative.
    pub gap_floor: f64,
}

impl Default for PotentialParams {
    fn default() -> Self {
        Self {
            lambda_min: 5.0,
            gain: 5.0,
            gap_floor: 0.25,
        }
    }
}

impl PotentialParams {
    pub fn validate(&self) -> Result<(), RigidityError> {
        positive("lambda_min", self.lambda_min)?;
        positive("gain", self.gain)?;
        positive("gap_floor", self.gap_floor)
    }

    fn gap(&self, lambda: f64) -> f64 {
        (lambda - self.lambda_min).max(self.gap_floor)
    }

    /// `V(λ)` with the clamped gap.
    pub fn value(&self, lambda: f64) -> f64 {
        self.gain / self.gap(lambda)
    }

    /// `∂V/∂λ = −k_V / gap²`; below the floor this is the (bounded) gain the controller
    /// uses, not the derivative of the flat clamped value.
    pub fn derivative(&self, lambda: f64) -> f64 {
        let gap = self.gap(lambda);
        -self.gain / (gap * gap)
    }
}

/// Refuses a non-finite or non-positive parameter, naming it.
pub(crate) fn positive(key: &'static str, value: f64) -> Result<(), RigidityError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(RigidityError::InvalidParameter {
            key,
            value,
            reason: "must be a finite number > 0",
        })
    }
}
