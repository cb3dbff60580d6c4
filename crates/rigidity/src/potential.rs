use serde::{Deserialize, Serialize};

use crate::RigidityError;

/// The shape of the rigidity potential.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PotentialShape {
    /// `V = k_V / g`, `g = λ − λmin`: its force never vanishes, so the team maximizes λ7
    /// everywhere.
    #[default]
    Inverse,
    /// `V = k_V h² / ((λsafe − λmin) g)`, `h = λsafe − λ`, for λ < λsafe and 0 above
    /// (docs/design/math.md): no force while λ7 is safe, C¹ at λsafe, unbounded at λmin.
    Safe,
}

impl PotentialShape {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Inverse => "inverse",
            Self::Safe => "safe",
        }
    }
}

/// The rigidity potential `V(λ)`, unbounded at λmin, of the [`PotentialShape`] chosen.
/// Because an estimate λ̂ can dip below λmin, the gap `λ − λmin` is clamped from below at
/// `gap_floor`, which keeps the control gain bounded and repulsive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PotentialParams {
    /// λ7 must stay above this (λmin of Assumption III.4).
    pub lambda_min: f64,
    /// Potential gain `k_V`.
    pub gain: f64,
    /// Smallest gap `λ − λmin` used in the potential and its derivative.
    pub gap_floor: f64,
    pub shape: PotentialShape,
    /// Safe shape: no force at or above this λ; must exceed `lambda_min`. The margin
    /// `lambda_safe − lambda_min` is what the estimate's error must stay inside.
    pub lambda_safe: f64,
}

impl Default for PotentialParams {
    fn default() -> Self {
        Self {
            lambda_min: 5.0,
            gain: 5.0,
            gap_floor: 0.25,
            shape: PotentialShape::Inverse,
            lambda_safe: 10.0,
        }
    }
}

impl PotentialParams {
    pub fn validate(&self) -> Result<(), RigidityError> {
        positive("lambda_min", self.lambda_min)?;
        positive("gain", self.gain)?;
        positive("gap_floor", self.gap_floor)?;
        positive("lambda_safe", self.lambda_safe)?;
        if self.shape == PotentialShape::Safe && self.lambda_safe <= self.lambda_min {
            return Err(RigidityError::InvalidParameter {
                key: "lambda_safe",
                value: self.lambda_safe,
                reason: "must exceed lambda_min with shape = \"safe\"",
            });
        }
        Ok(())
    }

    /// The margin an estimate's error must stay inside: `λsafe − λmin` for the safe
    /// shape (below λsafe the team is pushed back up), none for the inverse one.
    pub fn margin(&self) -> Option<f64> {
        (self.shape == PotentialShape::Safe).then_some(self.lambda_safe - self.lambda_min)
    }

    fn gap(&self, lambda: f64) -> f64 {
        (lambda - self.lambda_min).max(self.gap_floor)
    }

    /// λ raised to `λmin + gap_floor`, where the clamp holds the gain.
    fn clamped(&self, lambda: f64) -> f64 {
        lambda.max(self.lambda_min + self.gap_floor)
    }

    /// `V(λ)` with the clamped gap.
    pub fn value(&self, lambda: f64) -> f64 {
        let g = self.gap(lambda);
        match self.shape {
            PotentialShape::Inverse => self.gain / g,
            PotentialShape::Safe if lambda >= self.lambda_safe => 0.0,
            PotentialShape::Safe => {
                let h = self.lambda_safe - self.clamped(lambda);
                self.gain * h * h / ((self.lambda_safe - self.lambda_min) * g)
            }
        }
    }

    /// `∂V/∂λ`: `−k_V / g²` (inverse) or `−k_V h (2g + h) / ((λsafe − λmin) g²)` below
    /// λsafe and 0 above (safe); below the floor this is the (bounded) gain the controller
    /// uses, not the derivative of the clamped value.
    pub fn derivative(&self, lambda: f64) -> f64 {
        let g = self.gap(lambda);
        match self.shape {
            PotentialShape::Inverse => -self.gain / (g * g),
            PotentialShape::Safe if lambda >= self.lambda_safe => 0.0,
            PotentialShape::Safe => {
                let h = self.lambda_safe - self.clamped(lambda);
                -self.gain * h * (2.0 * g + h) / ((self.lambda_safe - self.lambda_min) * g * g)
            }
        }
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
