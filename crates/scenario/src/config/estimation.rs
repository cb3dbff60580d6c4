use super::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorMode {
    /// The paper's eq. (17)/(24) with `T Tᵀ`.
    Paper,
    /// The orthogonal projector `T (TᵀT)⁻¹ Tᵀ` with the Gram matrix from consensus.
    Projected,
    /// A centralized baseline, not an estimator: the same controller fed the true
    /// positions, λ7, eigenvector and weights. In-process only (`swarm sim`); agents never
    /// see truth, so `agent`, `world-sim` and `swarm launch` refuse it.
    Oracle,
}

impl EstimatorMode {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Projected => "projected",
            Self::Oracle => "oracle",
        }
    }
}

/// Gains of the power-iteration eigenvector estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EigenGains {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    /// `β` of the heavy-ball power iteration: the `k2` term enters each step through a
    /// momentum `m ← β m − (1 − β)·dt·k2·𝓡̂ v̂`, so that slow modes move at `k2` while
    /// the stiff ones see only `(1 − β)·k2` (docs/design/estimation.md). 0: the plain
    /// iteration.
    #[serde(default)]
    pub momentum: f64,
}

/// How each agent scales the position estimator's range term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PositionScaling {
    /// Every agent at `position_gain`: its step bound assumes `n − 1` links at the sensing
    /// range, which a real neighbourhood seldom has.
    Uniform,
    /// Each agent at `position_gain` times `D²·(n − 1) / (2·Σ_j s_ij)`, its own share of
    /// that worst case (`s_ij` the larger of `ℓ_ij²` and `(3‖p̂_i − p̂_j‖² − ℓ_ij²)/2`): a
    /// diagonal (Jacobi) preconditioner that keeps every Gershgorin row of the linearised
    /// step at the uniform bound (docs/design/estimation.md).
    Local,
}

impl PositionScaling {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Uniform => "uniform",
            Self::Local => "local",
        }
    }
}

/// Where the consensus, projected-estimator and position-estimator gains come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GainsMode {
    /// Each of those gains the config does not give is derived from the team size, the
    /// agent rate and the start framework ([`crate::gains`]).
    Auto,
    /// Those not given take the fixed defaults (docs/design/math.md's validated set).
    Explicit,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Estimator {
    pub mode: EstimatorMode,
    pub gains: GainsMode,
    /// `k_pos`: gain of the range term of the position estimator (1/(m²·s)).
    pub position_gain: f64,
    /// `k_anc`: gain of the anchor terms of the position estimator (1/s).
    pub anchor_gain: f64,
    /// `β` of the heavy-ball position estimator: its correction (range and anchor terms)
    /// enters each step through `m ← β m + (1 − β)·dt·correction`, so slow modes move at
    /// the full gain while the stiff ones see `(1 − β)` of it; the velocity feed-forward
    /// goes straight in. 0: the plain estimator.
    pub position_momentum: f64,
    /// How each agent scales the range term ([`PositionScaling`]).
    pub position_scaling: PositionScaling,
    /// Gains used when `mode = "projected"`; a table may give any of them.
    #[serde(deserialize_with = "projected_gains")]
    pub projected: EigenGains,
    /// Gains used when `mode = "paper"` (needs a shorter step: `rates.agent_hz = 1000`).
    #[serde(deserialize_with = "paper_gains")]
    pub paper: EigenGains,
    /// A range that jumps by more than this many metres from the link's last accepted one
    /// is an outlier: the last accepted measurement stands in for it (0: no gate). Never
    /// tighter than 8 `sensing.range_noise` ([`Estimator::effective_range_gate`]).
    pub range_gate: f64,
    /// Seconds a link missing from the measurements (a dropout) or gated out is held at
    /// its last accepted measurement; a link whose weight had faded to ~0 (a real loss
    /// through range or occlusion) is never held.
    pub link_hold: f64,
}

impl Default for Estimator {
    fn default() -> Self {
        Self {
            mode: EstimatorMode::Projected,
            gains: GainsMode::Auto,
            position_gain: 0.2,
            anchor_gain: 10.0,
            position_momentum: 0.0,
            position_scaling: PositionScaling::Uniform,
            projected: EigenGains {
                k1: 150.0,
                k2: 5.0,
                k3: 150.0,
                momentum: 0.0,
            },
            paper: EigenGains {
                k1: 15.0,
                k2: 1.0,
                k3: 30.0,
                momentum: 0.0,
            },
            range_gate: 0.3,
            link_hold: 0.05,
        }
    }
}

/// An `[estimator.projected]` or `[estimator.paper]` table as written: any of its keys.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct GivenGains {
    k1: Option<f64>,
    k2: Option<f64>,
    k3: Option<f64>,
    momentum: Option<f64>,
}

impl GivenGains {
    /// The given keys over `defaults` (under `gains = "auto"` the derivation then replaces
    /// the ones not given).
    fn over(self, defaults: EigenGains) -> EigenGains {
        EigenGains {
            k1: self.k1.unwrap_or(defaults.k1),
            k2: self.k2.unwrap_or(defaults.k2),
            k3: self.k3.unwrap_or(defaults.k3),
            momentum: self.momentum.unwrap_or(defaults.momentum),
        }
    }
}

pub(super) fn projected_gains<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<EigenGains, D::Error> {
    Ok(GivenGains::deserialize(d)?.over(Estimator::default().projected))
}

pub(super) fn paper_gains<'de, D: serde::Deserializer<'de>>(d: D) -> Result<EigenGains, D::Error> {
    Ok(GivenGains::deserialize(d)?.over(Estimator::default().paper))
}

impl Estimator {
    /// The gate the agents apply: `range_gate`, widened to 8 σ of the range noise (the
    /// sensor's datasheet figure, which an agent knows) so that it never throws good
    /// ranges away; 0 stays off.
    pub fn effective_range_gate(&self, sensing: &Sensing) -> f64 {
        if self.range_gate == 0.0 {
            0.0
        } else {
            self.range_gate.max(8.0 * sensing.range_noise)
        }
    }

    /// The gains of the selected mode (the oracle estimates nothing: the projected ones,
    /// unused).
    pub fn gains(&self) -> EigenGains {
        match self.mode {
            EstimatorMode::Paper => self.paper,
            EstimatorMode::Projected | EstimatorMode::Oracle => self.projected,
        }
    }
}

/// PI average consensus (Freeman et al.).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Consensus {
    pub gamma: f64,
    pub k_p: f64,
    pub k_i: f64,
}

impl Default for Consensus {
    fn default() -> Self {
        Self {
            gamma: 100.0,
            k_p: 100.0,
            k_i: 40.0,
        }
    }
}
