//! Gains that follow the team: with `estimator.gains = "auto"` (the default) every gain of
//! the consensus, the projected eigenvector estimator and the position estimator that the
//! config does not give is derived from the team size `n`, the agent step `dt` and the
//! start framework, so that each explicit Euler step keeps the same share of its stability
//! bound and the time scales stay in the order the loop needs (docs/reference/check-and-gains.md):
//!
//! 1. consensus (fastest): `γ = k_P = 1.4 / ((1 + n)·dt)`, so that its stiffest mode,
//!    `(γ + k_P·λmax(L))·dt ≤ (γ + k_P·n)·dt`, is 1.4 of the bound 2; `k_I = 0.7·k_P` on
//!    the ideal channel (0.4 on a radio), its integral's step
//!    `(k_I·n·dt)² / ((γ + k_P·n)·dt)` under 0.69 (0.23) of its bound 1;
//! 2. the estimator's projection and normalisation read consensus averages, so they run
//!    slower than the consensus forgets: `k1 = 0.75·γ`, `k3 = 2·k1`;
//! 3. the power iteration (slowest): `k2 = min(0.75 / (λmax·dt), k1 / (1.25·λ7))` — its
//!    step at 0.75 of the 1.5 margin, and `k1`, `k3` at least 1.25× `k2·λ7` (docs/design/math.md's
//!    convergence condition with margin); where the step bound is the smaller, a momentum
//!    `β` (at most 0.8) raises `k2` towards `k1 / (1.25·max(2·λ7, λ8))` — room for λ7 to
//!    double, or to reach the start's λ8 — while `(1 − β)·k2·λmax·dt` stays 0.75: the slow modes converge at
//!    `k2·(λ_k − λ7)` with less dependence on `λmax / λ7` (docs/design/estimation.md);
//! 4. position estimator: `k_pos = 0.57 / ((1 − β_pos)·(2·D²·(n − 1) + 20)·dt)`,
//!    `k_anc = 20·k_pos`, each agent's range term scaled to its own links
//!    (`estimator.position_scaling = "local"`; `"uniform"` on a radio): the stiff modes'
//!    step `(1 − β_pos)·(2·k_pos·D²·(n − 1) + k_anc)·dt` at 0.57 (stable below 2). No
//!    momentum `β_pos` is derived (`β_pos = 0`, see [`derive`]); a given one keeps that step.
//!
//! `λ7` and `λmax` are those of the start framework weighted without obstacles: obstacles
//! only lower weights, so both are upper bounds of the real ones and the derived `k2` is
//! on the safe side; [`crate::start_report`] then checks the conditions with obstacles.
//! At n = 6 and 1 kHz the rules give the default scenario's hand-tuned gains within 3 %.
//! The paper's estimator form (`estimator.mode = "paper"`) is stiffer and slower to
//! converge (docs/design/math.md); it keeps its own explicit gains, consensus and position estimator
//! included: "auto" derives nothing there.

use rigidity::weights::{NoObstacles, pair_weights, weighted_framework};

use crate::{EstimatorMode, GainsMode, PositionScaling, Scenario};

/// Share of the consensus step's stability bound (2) that the derived gains use.
pub const CONSENSUS_STEP: f64 = 1.4;
/// `k_I / k_P` of the derived consensus on the ideal channel. The slow graph modes go as
/// `s ≈ −k_I² λ² / (γ + k_P λ)` for a small Laplacian eigenvalue λ, and the estimator with
/// them: 0.7 (inside the integral's step bound, `< 0.845` at λmax = n) converges 1.2–1.9×
/// faster than 0.4 on fixed 12–48-robot frameworks, and on the generated suite meets the
/// e_λ aims in more scenarios (docs/results/2026-12-24-integral-ratio.md).
pub const INTEGRAL_OVER_PROPORTIONAL: f64 = 0.7;
/// `k_I / k_P` where a `[comms]` table changes anything: on the radio the integral of late
/// and held states diverged at 0.6–0.8 on the default scenario
/// (docs/results/2026-12-24-radio-null-space.md).
pub const RADIO_INTEGRAL_OVER_PROPORTIONAL: f64 = 0.4;
/// `k1 / γ`: the projection slower than the consensus it reads.
pub const PROJECTION_OVER_CONSENSUS: f64 = 0.75;
/// `k3 / k1`.
pub const NORMALISATION_OVER_PROJECTION: f64 = 2.0;
/// `k2·λmax·dt` of the derived power iteration (the check refuses 1.5).
pub const POWER_STEP: f64 = 0.75;
/// `k2·λmax·h` of the derived power iteration on a radio whose states are up to `h` old
/// (a broadcast period plus delay and jitter): the stiff modes then see the neighbours' part
/// of `𝓡̂ v̂` late, as `ẋ = −a x(t − τ)` does, stable while `a τ < π/2`; measured at the
/// edge near 1.5 (the default scenario and a 12-robot lattice, docs/results/2026-12-22-radio.md),
/// so 1.2 leaves a fifth of it. The momentum does not help there: it lowers the gain only of
/// modes faster than an agent step, and a late state's modes are slower than that.
pub const COUPLING_STEP: f64 = 1.2;
/// Least `k1 / (k2·λ7)` (docs/design/math.md needs > 1).
pub const CONVERGENCE_MARGIN: f64 = 1.25;
/// Largest derived momentum `β`: the stiff modes ring at `√β` per step.
pub const MAX_MOMENTUM: f64 = 0.8;
/// How far above the start's λ7 the true λ7 may rise before a momentum-raised `k2` makes
/// the estimate saturate near `k1 / k2`, below the truth (a team pressed together gains
/// rigidity: up to 3.5× its start in the generated suite). More room is a slower
/// iteration: 2 measured best of 1, 2 and 4 (docs/results/2026-12-17-estimation.md).
pub const LAMBDA7_HEADROOM: f64 = 2.0;
/// Share of the position estimator's step bound (2) that the derived gains use.
pub const POSITION_STEP: f64 = 0.57;
/// `k_anc / k_pos`.
pub const ANCHOR_OVER_RANGE: f64 = 20.0;

/// The gain keys that `"auto"` derives, as config paths.
pub const DERIVED_KEYS: [&str; 10] = [
    "consensus.gamma",
    "consensus.k_p",
    "consensus.k_i",
    "estimator.position_gain",
    "estimator.anchor_gain",
    "estimator.position_momentum",
    "estimator.projected.k1",
    "estimator.projected.k2",
    "estimator.projected.k3",
    "estimator.projected.momentum",
];

/// The keys that `"auto"` chooses that are not gains: the position estimator's scaling
/// (`"local"` unless given).
pub const DERIVED_CHOICES: [&str; 1] = ["estimator.position_scaling"];

/// What the rules give for one scenario, and what they assumed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derivation {
    pub n: usize,
    pub dt: f64,
    /// `h`, the step the power iteration's coupling sees: `dt` on the ideal channel, the
    /// broadcast period plus delay and jitter on another
    /// ([`messages::channel::Channel::coupling_step_s`]).
    pub coupling_step: f64,
    /// Of the start framework weighted without obstacles.
    pub lambda7: f64,
    pub lambda_max: f64,
    /// Of the same framework (λ7 when it has no eighth eigenvalue).
    pub lambda8: f64,
    pub gamma: f64,
    pub k_p: f64,
    pub k_i: f64,
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub momentum: f64,
    /// Which bound set `k2`.
    pub k2_set_by: K2Rule,
    /// Without momentum: a config that gives `estimator.position_momentum` β has both
    /// divided by `1 − β`.
    pub position_gain: f64,
    pub anchor_gain: f64,
    /// `"local"` on the ideal channel; `"uniform"` on a radio.
    pub position_scaling: PositionScaling,
}

impl Derivation {
    /// The derived value of one of [`DERIVED_KEYS`].
    pub fn value(&self, key: &str) -> Option<f64> {
        Some(match key {
            "consensus.gamma" => self.gamma,
            "consensus.k_p" => self.k_p,
            "consensus.k_i" => self.k_i,
            "estimator.position_gain" => self.position_gain,
            "estimator.anchor_gain" => self.anchor_gain,
            // A momentum makes a nearly flexible team's soft deformations converge at the
            // plain rate over 1 − β (on the generated suite 0.8 cut the position error
            // 3–5×), but the estimate it feeds the controller lags: on
            // `configs/lattice-12.toml` 0.8 and 0.5 doubled the oscillation (0.05 → 0.10
            // median, 0.22 → 0.33 worst robot) and e_λ (0.64 → 1.4 %)
            // (docs/results/2026-12-25-position-soft-modes.md). None is derived.
            "estimator.position_momentum" => 0.0,
            "estimator.projected.k1" => self.k1,
            "estimator.projected.k2" => self.k2,
            "estimator.projected.k3" => self.k3,
            "estimator.projected.momentum" => self.momentum,
            _ => return None,
        })
    }

    /// Which bound set `k2`, in words for `swarm check`.
    pub fn k2_rule(&self) -> &'static str {
        self.k2_set_by.describe()
    }
}

/// Which bound of [`power_iteration`] set `k2`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum K2Rule {
    /// The plain iteration, `k1 / (1.25 λ7)`.
    ConvergenceMargin,
    /// The plain iteration, `0.75 / (λmax dt)`.
    StepBound,
    /// With momentum, the margin over twice the start's λ7 ...
    RoomToDouble,
    /// ... or over the start's λ8, the larger.
    RoomToLambda8,
    /// With momentum at [`MAX_MOMENTUM`]: the step bound over `1 − β`.
    MomentumCap,
    /// The radio's coupling bound `1.2 / (λmax h)`, no momentum.
    CouplingBound,
}

impl K2Rule {
    pub fn describe(self) -> &'static str {
        match self {
            Self::ConvergenceMargin => "the convergence margin over k1",
            Self::StepBound => "its step bound",
            Self::RoomToDouble => {
                "the margin over k1 with room for lambda7 to double, the momentum keeping its step"
            }
            Self::RoomToLambda8 => {
                "the margin over k1 with room for lambda7 to rise to the start's lambda8, the momentum keeping its step"
            }
            Self::MomentumCap => "its step bound with the largest momentum",
            Self::CouplingBound => {
                "the radio's coupling bound (states up to h old), without momentum"
            }
        }
    }
}

/// What [`power_iteration`] derives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerIteration {
    pub k2: f64,
    pub momentum: f64,
    pub set_by: K2Rule,
}

/// The derived gains of `scenario`, or `None` when it derives none (`estimator.gains =
/// "explicit"`, or the paper's form) or its start has no rigidity spectrum to derive them
/// from (fewer than three robots, coincident ones, a start that is not infinitesimally
/// rigid, a non-positive rate: the validation then says why).
pub fn derive(scenario: &Scenario) -> Option<Derivation> {
    let e = &scenario.estimator;
    if e.gains != GainsMode::Auto || e.mode == EstimatorMode::Paper {
        return None;
    }
    let n = scenario.n();
    let dt = 1.0 / scenario.rates.agent_hz;
    if n < 3 || !(dt.is_finite() && dt > 0.0) {
        return None;
    }
    let positions = scenario.start_positions();
    let pairs = pair_weights(&scenario.weights, &positions, &NoObstacles);
    let spectrum = weighted_framework(positions, &pairs).ok()?.spectrum();
    if !spectrum.is_infinitesimally_rigid() {
        return None;
    }
    let (lambda7, lambda_max) = (spectrum.lambda7(), spectrum.lambda_max());
    let lambda8 = spectrum.lambda8().unwrap_or(lambda7);
    // The consensus is an average of the neighbours' states, whose own part steps at dt:
    // held or late states slow it, never destabilise it. The power iteration's stiff
    // modes are not averages: their step is the coupling's.
    let coupling_step = scenario.channel().coupling_step_s().max(dt);
    let integral_ratio = if scenario.channel().is_ideal() {
        INTEGRAL_OVER_PROPORTIONAL
    } else {
        RADIO_INTEGRAL_OVER_PROPORTIONAL
    };
    let gamma = CONSENSUS_STEP / ((1.0 + n as f64) * dt);
    let k1 = PROJECTION_OVER_CONSENSUS * gamma;
    let PowerIteration {
        k2,
        momentum,
        set_by: k2_set_by,
    } = power_iteration(k1, [lambda7, lambda8, lambda_max], dt, coupling_step);
    let range = scenario.weights.sensing_range;
    let position_gain =
        POSITION_STEP / ((2.0 * range * range * (n - 1) as f64 + ANCHOR_OVER_RANGE) * dt);
    // On a radio the neighbours' estimates arrive late, and a larger gain on the late
    // part is a larger `a τ` (the power iteration's coupling bound): the local scaling is
    // not derived there (docs/results/2026-12-25-position-soft-modes.md).
    let position_scaling = if scenario.channel().is_ideal() {
        PositionScaling::Local
    } else {
        PositionScaling::Uniform
    };
    Some(Derivation {
        n,
        dt,
        coupling_step,
        lambda7,
        lambda_max,
        lambda8,
        gamma,
        k_p: gamma,
        k_i: integral_ratio * gamma,
        k1,
        k2,
        k3: NORMALISATION_OVER_PROJECTION * k1,
        momentum,
        k2_set_by,
        position_gain,
        anchor_gain: ANCHOR_OVER_RANGE * position_gain,
        position_scaling,
    })
}

/// `(k2, β)` of the heavy-ball power iteration from the start's `[λ7, λ8, λmax]`, the
/// agent step `dt` and the coupling's step `h` (`dt` on the ideal channel; longer on a radio,
/// which then sets `k2` by [`COUPLING_STEP`] without momentum). The
/// plain iteration's `k2` is the smaller of the step bound and the convergence margin; the
/// momentum raises it, at most to the margin over the larger of [`LAMBDA7_HEADROOM`] times
/// λ7 and λ8 (past `k1 / k2` the estimate saturates there, below the truth; a weak start
/// far under its λ8 is one that can stiffen most) and to [`MAX_MOMENTUM`]; never lowers it.
pub fn power_iteration(
    k1: f64,
    [lambda7, lambda8, lambda_max]: [f64; 3],
    dt: f64,
    coupling_step: f64,
) -> PowerIteration {
    let k2_margin = k1 / (CONVERGENCE_MARGIN * lambda7);
    if coupling_step > dt {
        let k2_coupled = COUPLING_STEP / (lambda_max * coupling_step);
        let (k2, set_by) = if k2_margin <= k2_coupled {
            (k2_margin, K2Rule::ConvergenceMargin)
        } else {
            (k2_coupled, K2Rule::CouplingBound)
        };
        return PowerIteration {
            k2,
            momentum: 0.0,
            set_by,
        };
    }
    let k2_step = POWER_STEP / (lambda_max * dt);
    let room = (LAMBDA7_HEADROOM * lambda7).max(lambda8);
    let k2_room = k1 / (CONVERGENCE_MARGIN * room);
    let k2_capped = k2_step / (1.0 - MAX_MOMENTUM);
    let (k2_plain, plain_rule) = if k2_margin <= k2_step {
        (k2_margin, K2Rule::ConvergenceMargin)
    } else {
        (k2_step, K2Rule::StepBound)
    };
    let (k2_fast, fast_rule) = match (k2_room <= k2_capped, LAMBDA7_HEADROOM * lambda7 >= lambda8) {
        (true, true) => (k2_room, K2Rule::RoomToDouble),
        (true, false) => (k2_room, K2Rule::RoomToLambda8),
        (false, _) => (k2_capped, K2Rule::MomentumCap),
    };
    if k2_fast <= k2_plain {
        return PowerIteration {
            k2: k2_plain,
            momentum: 0.0,
            set_by: plain_rule,
        };
    }
    PowerIteration {
        k2: k2_fast,
        momentum: 1.0 - k2_step / k2_fast,
        set_by: fast_rule,
    }
}

/// Sets every derived key that `given` says the config does not give.
pub(crate) fn apply(scenario: &mut Scenario, given: impl Fn(&str) -> bool) {
    let Some(d) = derive(scenario) else {
        return;
    };
    let set = |key: &str, slot: &mut f64| {
        if !given(key) {
            *slot = d.value(key).expect("a derived key");
        }
    };
    let c = &mut scenario.consensus;
    set("consensus.gamma", &mut c.gamma);
    set("consensus.k_p", &mut c.k_p);
    set("consensus.k_i", &mut c.k_i);
    let e = &mut scenario.estimator;
    // No momentum is derived (a given gain keeps its plain meaning); a given one divides
    // the derived gains by 1 − β, which keeps the stiff modes' step.
    let position_gain = d.position_gain / (1.0 - e.position_momentum);
    if !given("estimator.position_gain") {
        e.position_gain = position_gain;
    }
    if !given("estimator.anchor_gain") {
        e.anchor_gain = ANCHOR_OVER_RANGE * position_gain;
    }
    if !given("estimator.position_scaling") {
        e.position_scaling = d.position_scaling;
    }
    set("estimator.projected.k1", &mut e.projected.k1);
    set("estimator.projected.k2", &mut e.projected.k2);
    set("estimator.projected.k3", &mut e.projected.k3);
    set("estimator.projected.momentum", &mut e.projected.momentum);
    if given("estimator.projected.k2") && !given("estimator.projected.momentum") {
        // The momentum a given k2 needs for the derived step share, not the derived k2's
        // (none on a radio: it would not lower the late states' gain).
        let k2_step = POWER_STEP / (d.lambda_max * d.dt);
        e.projected.momentum = if d.coupling_step > d.dt {
            0.0
        } else {
            (1.0 - k2_step / e.projected.k2).clamp(0.0, MAX_MOMENTUM)
        };
    }
}

/// Whether the dotted `key` is present in the config tree.
pub(crate) fn given(tree: &toml::Table, key: &str) -> bool {
    let mut parts = key.split('.');
    let Some(first) = parts.next() else {
        return false;
    };
    let mut node = tree.get(first);
    for part in parts {
        node = node.and_then(|v| v.as_table()).and_then(|t| t.get(part));
    }
    node.is_some()
}
